//! The study report (placeholder until detect lands).
use std::path::Path;

/// What the study adds to a plain `roc` run.
pub struct StudyContext {
    pub scenario: crate::scenario::Scenario,
    pub sweep_seconds: f64,
    pub runs: u64,
}

/// Detection statistics and figures of `runs` into `out`; returns a headline summary.
pub fn roc_and_figures(_runs: &Path, _out: &Path, _ctx: Option<StudyContext>) -> anyhow::Result<String> {
    anyhow::bail!("not yet")
}
