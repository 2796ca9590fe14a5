//! `run.direction`, `sweep.direction` and the rear bogie's dampers `damping.c31`…`c42`: keys the
//! serialised defaults leave out (a scenario without them writes its scenario.toml as before),
//! so their types and values are checked here by name.

use serde::{Deserialize, Serialize};

use super::ScenarioError;

/// `sweep.direction`: every run forward, every run reverse, or both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SweepDirection {
    #[default]
    Forward,
    Reverse,
    /// Alternating by track section: realization r runs on vehicle r mod V over section r div V,
    /// forward on even sections and reverse on odd ones, so every vehicle runs both ways.
    Both,
}

impl SweepDirection {
    pub(super) fn is_forward(&self) -> bool {
        *self == SweepDirection::Forward
    }
}

/// The keys of this module (known to `--set` though absent from the serialised defaults).
pub(super) const EXTRA_KEYS: [&str; 6] = [
    "run.direction",
    "sweep.direction",
    "damping.c31",
    "damping.c32",
    "damping.c41",
    "damping.c42",
];

/// The value types `full` takes, if it is one of [`EXTRA_KEYS`].
pub(super) fn expected_type(full: &str) -> Option<&'static [&'static str]> {
    match full {
        "run.direction" | "sweep.direction" => Some(&["a string"]),
        "damping.c31" | "damping.c32" | "damping.c41" | "damping.c42" => Some(&["a number"]),
        _ => None,
    }
}

/// Refuses a direction other than those its key allows, naming them.
pub(super) fn check_value(full: &str, val: &toml::Value) -> Result<(), ScenarioError> {
    let allowed: &[&str] = match full {
        "run.direction" => &["forward", "reverse"],
        "sweep.direction" => &["forward", "reverse", "both"],
        _ => return Ok(()),
    };
    if allowed.contains(&val.as_str().unwrap_or_default()) {
        return Ok(());
    }
    Err(ScenarioError::Range {
        key: full.to_string(),
        value: val.to_string(),
        allowed: format!("allowed: \"{}\"", allowed.join("\", \"")),
    })
}
