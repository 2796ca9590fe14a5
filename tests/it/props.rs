//! Property tests: no input makes the scenario parser or the CSV readers panic; what they accept
//! round-trips (a scenario written back as TOML reads as the same scenario) or holds the table's
//! invariants, and what they refuse is named (the origin or file in the message).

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
        check_scenario(&text)?;
    }

    #[test]
    fn scenario_parser_survives_byte_noise(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let text = String::from_utf8_lossy(&bytes);
        check_scenario(&text)?;
    }

    #[test]
    fn set_overrides_never_panic(key in "[a-z_.]{0,24}", value in "[-0-9a-zA-Z_.\\[\\]{}=\", ]{0,24}") {
        let arg = format!("{key}={value}");
        match Scenario::defaults_with(std::slice::from_ref(&arg)) {
            Ok(sc) => round_trips(&sc)?,
            Err(e) => {
                let msg = format!("{e:#}");
                prop_assert!(msg.contains("--set") || msg.contains(" = "), "{}: {}", arg, msg);
            }
        }
    }

    #[test]
    fn mutated_study_scenario_never_panics(pos in 0usize..2000, byte in any::<u8>()) {
        let mut b = STUDY_TOML.as_bytes().to_vec();
        if !b.is_empty() {
            let p = pos % b.len();
            b[p] = byte;
        }
        check_scenario(&String::from_utf8_lossy(&b))?;
    }

    #[test]
    fn runs_csv_reader_never_panics(lines in proptest::collection::vec("[-0-9a-zA-Z_.,n ]{0,60}", 0..8)) {
        let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("props");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("runs-{}.csv", std::process::id()));
        let mut text = String::from("config,realization,window,c11,c12,c21,c22,sigma_mm,speed_kmh,B1\n");
        text.push_str(&lines.join("\n"));
        std::fs::write(&path, text).unwrap();
        match railfault::detect::read_runs(&path) {
            Ok(t) => {
                for r in &t.rows {
                    prop_assert_eq!(r.rms.len(), t.points.len());
                    prop_assert!(r.rms.iter().all(|x| x.is_finite() && *x >= 0.0), "{:?}", r.rms);
                    prop_assert!(r.damping.iter().all(|d| (0.0..=1.0).contains(d)), "{:?}", r.damping);
                }
            }
            Err(e) => {
                let msg = format!("{e:#}");
                prop_assert!(msg.contains("runs-") || msg.contains("run table"), "{msg}");
            }
        }
    }
}

/// A parsed scenario written back as TOML reads as the same scenario; a refusal names its origin,
/// its key or its `--set`.
fn check_scenario(text: &str) -> Result<(), TestCaseError> {
    match Scenario::from_toml(text, "prop", &[]) {
        Ok(sc) => round_trips(&sc)?,
        Err(e) => {
            let msg = format!("{e:#}");
            prop_assert!(!msg.trim().is_empty());
            prop_assert!(msg.contains("prop") || msg.contains(" = "), "{}", msg);
        }
    }
    Ok(())
}

/// `sc` written back as TOML reads as the same scenario.
fn round_trips(sc: &Scenario) -> Result<(), TestCaseError> {
    let written = toml::to_string(sc).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let again = Scenario::from_toml(&written, "written back", &[])
        .map_err(|e| TestCaseError::fail(format!("{e:#}\n{written}")))?;
    prop_assert_eq!(&again, sc);
    Ok(())
}
