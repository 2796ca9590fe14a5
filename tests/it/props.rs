//! Property tests: no input makes the scenario parser or the CSV readers panic.

use proptest::prelude::*;
use railfault::scenario::{Scenario, STUDY_TOML};

const SNIPPETS: &[&str] = &[
    "[track]\n",
    "[run]\n",
    "[sweep]\n",
    "[vehicle]\n",
    "[damping]\n",
    "sigma_mm = ",
    "speed_kmh = ",
    "components = ",
    "length_m = ",
    "c11 = ",
    "1.7",
    "-3",
    "nan",
    "inf",
    "1e308",
    "0",
    "\"QN1\"",
    "[3, 25]",
    "[25, 3]",
    "{dist = \"uniform\", min = 1, max = 2}",
    "{dist = \"lognormal\", median = 1, cv = 9}",
    "model = \"20\"",
    "realizations = 3",
    "dampers = [\"c11\"]",
    "reductions = [0.5]",
    "\n",
    "=",
    "[",
    "]",
    "spread = {bogie_mass = 0.1}",
    "window_s = 20",
    "quality = \"QN2\"",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn scenario_parser_never_panics(parts in proptest::collection::vec(0..SNIPPETS.len(), 0..24)) {
        let text: String = parts.iter().map(|&i| SNIPPETS[i]).collect();
        let _ = Scenario::from_toml(&text, "prop", &[]);
    }

    #[test]
    fn scenario_parser_survives_byte_noise(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = Scenario::from_toml(&text, "prop", &[]);
    }

    #[test]
    fn set_overrides_never_panic(key in "[a-z_.]{0,24}", value in "[-0-9a-zA-Z_.\\[\\]{}=\", ]{0,24}") {
        let _ = Scenario::defaults_with(&[format!("{key}={value}")]);
    }

    #[test]
    fn mutated_study_scenario_never_panics(pos in 0usize..2000, byte in any::<u8>()) {
        let mut b = STUDY_TOML.as_bytes().to_vec();
        if !b.is_empty() {
            let p = pos % b.len();
            b[p] = byte;
        }
        let _ = Scenario::from_toml(&String::from_utf8_lossy(&b), "prop", &[]);
    }

    #[test]
    fn runs_csv_reader_never_panics(lines in proptest::collection::vec("[-0-9a-zA-Z_.,n ]{0,60}", 0..8)) {
        let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("props");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("runs-{}.csv", std::process::id()));
        let mut text = String::from("config,realization,window,c11,c12,c21,c22,sigma_mm,speed_kmh,B1\n");
        text.push_str(&lines.join("\n"));
        std::fs::write(&path, text).unwrap();
        let _ = railfault::detect::read_runs(&path);
    }
}
