//! Fuzzes the scenario parser: any text (and any `--set` override built from it) is either
//! accepted or rejected with an error, never a panic; an accepted scenario survives a round
//! trip through its resolved TOML unchanged.
#![no_main]

use libfuzzer_sys::fuzz_target;
use railfault::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // The whole input as a file, and its first line as a `--set` override of the defaults.
    let (first, rest) = text.split_once('\n').unwrap_or((text, ""));
    let _ = Scenario::defaults_with(&[first.to_string()]);
    if let Ok(sc) = Scenario::from_toml(rest, "fuzz", &[]) {
        let again = Scenario::from_toml(&sc.to_toml(), "round trip", &[])
            .expect("a resolved scenario parses again");
        assert_eq!(sc.to_toml(), again.to_toml(), "round trip changed the scenario");
    }
});
