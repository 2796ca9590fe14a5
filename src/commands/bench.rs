//! `railfault bench`: every engine and peer on the same runs, one markdown table.

use std::path::Path;

use super::print_stdout;
use crate::backend::BackendChoice;
use crate::scenario::Scenario;

/// Prints the bench table (and writes it to `out`).
pub fn run(
    sc: &Scenario,
    runs: usize,
    b: BackendChoice,
    gpu_only: bool,
    out: Option<&Path>,
) -> anyhow::Result<()> {
    let table = crate::bench::run(sc, runs, b, gpu_only)?;
    print_stdout(&table)?;
    if let Some(p) = out {
        crate::files::write_atomic(p, table.as_bytes())?;
    }
    Ok(())
}
