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
    let b = band_backend(sc, b, quiet)?;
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

/// The engine for a scenario whose own `[features]` hold band-limited ones: only the CPU engines
/// have the band-pass filters, so `--backend gpu` is refused (exit 2, naming the feature) and
/// `auto` takes the CPU engine, saying why. The built-in band-limited features are left out by
/// an engine without filters (`sweep::run_sweep`).
fn band_backend(sc: &Scenario, b: BackendChoice, quiet: bool) -> anyhow::Result<BackendChoice> {
    if !sc.has_own_features() {
        return Ok(b);
    }
    let Some(f) = sc.features()?.into_iter().find(|f| f.band_hz.is_some()) else {
        return Ok(b);
    };
    match b {
        BackendChoice::Gpu => anyhow::bail!(
            "features.{}: the GPU engine has no band-pass filters for a band-limited feature; use \
             --backend cpu (or auto)",
            f.name
        ),
        BackendChoice::Auto => {
            if !quiet {
                eprintln!(
                    "backend: auto takes the CPU engine: features.{} is band-limited and the GPU \
                     engine has no band-pass filters",
                    f.name
                );
            }
            Ok(BackendChoice::Cpu)
        }
        BackendChoice::Cpu => Ok(b),
    }
}
