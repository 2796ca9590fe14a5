//! `railfault reproduce`: the paper's Table 2 and Figs 13, 16–20 beside hers, with a report.

use std::path::Path;

use crate::files::OutputSet;
use crate::scenario::Scenario;

/// Writes the reproduction into `out`, replaced as a set.
pub fn run(sc: &Scenario, out: &Path, inputs: &[&Path]) -> anyhow::Result<()> {
    let set = OutputSet::begin(out, "reproduce", inputs, &[])?;
    let found = crate::reproduce::reproduce(sc)?;
    crate::report::paper::write(&found, set.dir())?;
    set.commit()?;
    eprintln!("wrote {}", out.join("report.md").display());
    Ok(())
}
