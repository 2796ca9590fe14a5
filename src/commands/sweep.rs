//! `railfault sweep`: the Monte Carlo sweep of a scenario into a folder.

use std::path::Path;

use crate::backend::BackendChoice;
use crate::scenario::Scenario;
use crate::sweep::{self, Shard, SweepOptions, SweepSummary};

/// Runs (or resumes) the sweep of `sc` into `out`, printing progress and a summary line unless
/// `quiet`; `inputs` are the files the command read (the scenario), which it must not replace.
pub fn run(
    sc: &Scenario,
    out: &Path,
    b: BackendChoice,
    shard: Shard,
    resume: bool,
    quiet: bool,
    inputs: &[&Path],
) -> anyhow::Result<SweepSummary> {
    crate::jobs::check_sweep(sc)?;
    let backend = super::backend(b, quiet, sc.sweep.model, sc.inputs())?;
    let progress = super::progress_fn(quiet);
    let t0 = std::time::Instant::now();
    let res = sweep::run_sweep(
        sc,
        backend.as_ref(),
        &SweepOptions {
            out_dir: out,
            shard,
            resume,
            progress: progress.as_ref(),
            inputs,
        },
    );
    // An interrupted sweep's error says what was kept and how to resume.
    let summary = res?;
    if !quiet {
        for note in &summary.notes {
            eprintln!("sweep: {note}");
        }
        let rss = super::peak_rss_mib()
            .map(|m| format!(", peak RSS {m:.1} MiB"))
            .unwrap_or_default();
        eprintln!(
            "sweep: {} runs ({} resumed), {} rows in {} ({:.1} s{rss})",
            summary.runs,
            summary.resumed_from,
            summary.rows,
            summary.runs_csv.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(summary)
}
