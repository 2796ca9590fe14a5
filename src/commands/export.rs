//! `railfault export`: the discrete matrices, track lines and reference mean squares of N runs
//! as `.npy` + `meta.json`, for the peer benchmarks.

use std::path::Path;

use crate::scenario::Scenario;

/// Exports realizations 0..`runs` of the `[run]` configuration into `out`.
pub fn run(sc: &Scenario, runs: usize, out: &Path) -> anyhow::Result<()> {
    if runs == 0 {
        anyhow::bail!("--runs 0: an export needs at least one run (realizations 0..N of run.seed)");
    }
    let grid = crate::export::export(sc, runs, out)?;
    eprintln!(
        "exported {runs} runs ({}-DOF, {} steps, {} windows) to {} (reference mean squares by \
         the CPU f64 reference engine)",
        sc.run.model.label(),
        grid.n_steps,
        grid.n_windows,
        out.display()
    );
    Ok(())
}
