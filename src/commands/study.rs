//! `railfault study`: the main job — the scenario's sweep into OUT/sweep, then the detection
//! statistics, figures and report into OUT (replaced as a set, the sweep kept).

use std::path::Path;

use crate::backend::BackendChoice;
use crate::files::DirLock;
use crate::report::study::StudyContext;
use crate::scenario::Scenario;
use crate::sweep::Shard;

/// Runs the study of `sc` into `out`. Without `resume`, an earlier study of the same scenario in
/// `out` is run again from the start and replaced; with it, its sweep is completed.
pub fn run(
    sc: &Scenario,
    out: &Path,
    b: BackendChoice,
    resume: bool,
    quiet: bool,
    inputs: &[&Path],
) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let keep = ["sweep", crate::files::LOCK_FILE];
    // Put back what a study killed mid-swap left, before looking for its sweep.
    crate::files::recover(out, &keep)?;
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("--out {}: cannot create it: {e}", out.display()))?;
    // One study at a time in a folder: the sweep and the analysis both write here.
    let _lock = DirLock::acquire(out)?;
    let sweep_dir = out.join("sweep");
    let fresh = !resume && crate::sweep::is_sweep_of(&sweep_dir, sc)?;
    if fresh {
        // The study regenerates its own earlier output of this scenario (e.g. the committed
        // example) instead of refusing it.
        crate::sweep::retire(&sweep_dir)?;
    }
    let summary = super::sweep::run(sc, &sweep_dir, b, Shard::ALL, resume, quiet, inputs)?;
    let ctx = StudyContext {
        scenario: sc.clone(),
        sweep_seconds: t0.elapsed().as_secs_f64(),
        runs: summary.runs,
        backend: summary.backend.clone(),
    };
    let headline = super::roc::analyse(
        &summary.runs_csv,
        out,
        false,
        "study",
        Some(&ctx),
        &keep,
        inputs,
    )?;
    if !quiet {
        eprintln!("{headline}");
        eprintln!(
            "study: report in {} ({:.1} s in all)",
            out.join("report.md").display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
