//! `sweep.direction`: which way a sweep's runs go (left out of a written scenario when forward,
//! so a scenario without it writes its scenario.toml as before).

use serde::{Deserialize, Serialize};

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
