//! `railfault export` (placeholder): matrices and inputs for the peer benchmarks.
use std::path::Path;

use crate::scenario::Scenario;

/// Writes the discrete system and the run inputs of `runs` realizations into `out`.
pub fn export(_sc: &Scenario, _runs: usize, _out: &Path) -> anyhow::Result<()> {
    anyhow::bail!("not yet")
}
