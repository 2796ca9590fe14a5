//! The bench table (placeholder).
use crate::app::BackendChoice;
use crate::scenario::Scenario;

/// Runs the benchmark and returns the markdown table.
pub fn run(_sc: &Scenario, _runs: usize, _b: BackendChoice) -> anyhow::Result<String> {
    anyhow::bail!("not yet")
}
