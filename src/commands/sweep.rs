//! `railfault sweep`: the Monte Carlo sweep of a scenario into a folder.

use std::path::Path;

use crate::backend::BackendChoice;
use crate::scenario::Scenario;
use crate::sweep::{self, Shard, SweepOptions, SweepSummary};

/// Runs (or, as `mode` says, resumes) the sweep of `sc` into `out`, printing progress and a
/// summary line unless quiet; `inputs` are the files the command read (the scenario), which it
/// must not replace.
pub fn run(
    sc: &Scenario,
    out: &Path,
    b: BackendChoice,
    shard: Shard,
    mode: super::RunMode,
    inputs: &[&Path],
) -> anyhow::Result<SweepSummary> {
    let super::RunMode { resume, quiet } = mode;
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

/// The engine for a scenario whose band-limited features the GPU kernels cannot filter (more
/// band channels or pairs than `gpu::band` takes, a point counted with its mirror partner):
/// `--backend gpu` is refused (exit 2, naming the band plan) and `auto` takes the CPU engine,
/// saying why. Every other band plan runs on either engine.
fn band_backend(sc: &Scenario, b: BackendChoice, quiet: bool) -> anyhow::Result<BackendChoice> {
    if b == BackendChoice::Cpu {
        return Ok(b);
    }
    let plan = crate::sweep::features::FeaturePlan::new(sc.features()?, sc.run.dt_s);
    let model = sc.sweep.model;
    let p = model.point_names().len();
    let Err(why) = crate::gpu::band::BandChannels::new(plan.bands(), p, model.mirror_pairs())
    else {
        return Ok(b);
    };
    match b {
        BackendChoice::Gpu => anyhow::bail!(crate::remedy::Refusal::new(
            format!("features: {why}"),
            crate::remedy::Remedy::CpuEngine
        )),
        BackendChoice::Auto => {
            if !quiet {
                eprintln!("backend: auto takes the CPU engine: {why}");
            }
            Ok(BackendChoice::Cpu)
        }
        BackendChoice::Cpu => Ok(b),
    }
}
