//! `railfault bench`: every engine and peer on the same full-length runs, in one table.
//!
//! The runs are the scenario's `[run]` configuration (by default the 20-DOF model on QN2 track
//! at 137 km/h, 2 km at dt = 1/2048 s) over realizations 0..N, with the lines on the common
//! wavenumber grid (jitter off) so the NumPy peer can synthesise its input as one complex matrix
//! product per chunk — the peer's best case. Timed: the CPU f64 reference engine, the batched
//! CPU engine, the GPU engine (its adapter named; a software adapter is labelled as such, never
//! as GPU speed), and the peers in benches/peers/ (NumPy batched, scipy.signal.lsim, NumPy's
//! GEMM ceiling) on the same matrices and inputs, exported with [`super::export`]. Then the
//! batched engine on runs of many systems ([`sharing`]): the setup of one system (assembly,
//! discretisation, kernel preparation) and the per-run cost of sweeps with 8 runs per system and
//! with a system per run, against a sweep that shares one system, for the centreline inputs
//! (m = 4) and the per-wheel ones (m = 6, cross-level). Last, the peak RSS of the default
//! study's sweep at two realization counts shows memory flat in the number of realizations.
//!
//! Throughput is given as system-steps per second and as dense-equivalent GFLOP/s: the flops of
//! one dense step (2 (n² + 2mn + pn + 2mp), 4.6 kflop for 40 states) whatever the kernel does, so
//! engines compare on the same work; the fraction is of the measured GEMM ceiling (f64 for CPU
//! engines, f32 for the GPU).
//!
//! # Rooms
//! * `peers.rs`: the peer scripts in benches/peers/ (NumPy, scipy, the GEMM ceiling).
//! * `rss.rs`: the default study's peak RSS.
//! * `study.rs`: the default study's time by stage against its budget ([`StudyTimes`]).
//! * `sharing.rs`: the batched engine on runs of many systems ([`sharing`]).
//! * `render.rs`: the main table's markdown.
//! * `gpu.rs`: the GPU kernel section ([`gpu_kernels`]).
//! * `host.rs`: the host's share of a sweep at GPU rates ([`host_share`]).

#[cfg(feature = "gpu")]
mod gpu;
#[cfg(not(feature = "gpu"))]
#[path = "no_gpu.rs"]
mod gpu;
mod host;
mod peers;
mod render;
mod rss;
mod sharing;
mod study;

pub use gpu::gpu_kernels;
#[cfg(feature = "gpu")]
pub use gpu::GPU_TRIALS;
pub use host::{host_share, render_host_share, HostShare, HostStage};
pub use sharing::{
    render_sharing, sharing, SetupRow, Sharing, SharingRow, RUNS_PER_SYSTEM, SHARING_TRIALS,
};
pub use study::{render_study_time, StudyTimes, STUDY_BUDGET_S};

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use rayon::prelude::*;

use crate::backend::BackendChoice;
use crate::engine::batched::{self, BatchedBackend};
use crate::engine::reference::ReferenceBackend;
use crate::engine::{discretize, Backend, DiscreteSystem, RunJob, RunOutput};
use crate::gpu::GpuOptions;
use crate::model::{self, Inputs, ModelKind, VehicleParams};
use crate::scenario::{Scenario, STUDY_TOML};
use crate::track;

use peers::{num, peer, peers_dir};
use render::{render, MainTable};
use rss::study_peak_rss;
use sharing::fleet_systems;

/// The bench's default scenario text: the paper's `[run]` with the 20-DOF model.
pub const BENCH_TOML: &str = "[run]\nmodel = \"20\"\n";

/// Which engine or peer a row measures.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Reference,
    Batched,
    /// The batched engine with the window covariance, as a CPU sweep runs it.
    BatchedCovariance,
    #[cfg_attr(not(feature = "gpu"), allow(dead_code))]
    Gpu,
    NumPy,
    Lsim,
}

/// One row of the table.
struct Row {
    kind: Kind,
    engine: String,
    runs: usize,
    seconds: f64,
    system_steps: f64,
    /// f64 or f32 ceiling (GFLOP/s) the row is compared with, and its name.
    ceiling: Option<(f64, &'static str)>,
    /// Worst relative RMS difference from the f64 reference engine.
    accuracy: Option<f64>,
    note: String,
}

impl Row {
    fn per_run_ms(&self) -> f64 {
        1e3 * self.seconds / self.runs as f64
    }
    fn steps_per_s(&self) -> f64 {
        self.system_steps / self.seconds
    }
}

/// Flops of one dense step of the shifted-state recursion (state, input, output).
fn dense_flops_per_step(job: &RunJob) -> f64 {
    let s = &job.system;
    let (n, w, p) = (
        s.n_states() as f64,
        2.0 * s.n_inputs() as f64,
        s.n_outputs() as f64,
    );
    2.0 * (n * n + n * w + p * n + p * w)
}

/// The N bench jobs: one discrete system shared by all, realizations 0..N, one window.
fn jobs(sc: &Scenario, runs: usize) -> anyhow::Result<Vec<RunJob>> {
    let ss = crate::jobs::run_state_space(sc)?;
    let mut s = sc.clone();
    s.run.window_s = 0.0;
    crate::jobs::run_jobs(&s, &ss, 0..runs as u64)
}

fn worst_rel(got: &[RunOutput], want: &[RunOutput]) -> f64 {
    let mut worst = 0.0f64;
    for (g, w) in got.iter().zip(want) {
        for (gw, ww) in g.rms().iter().zip(w.rms()) {
            for (a, b) in gw.iter().zip(ww) {
                worst = worst.max((a - b).abs() / b.abs());
            }
        }
    }
    worst
}

fn time_backend(b: &dyn Backend, jobs: &[RunJob]) -> anyhow::Result<(f64, Vec<RunOutput>)> {
    let t0 = Instant::now();
    let out = b.run(jobs)?;
    Ok((t0.elapsed().as_secs_f64(), out))
}

/// Most runs a bench takes.
pub const MAX_RUNS: usize = 100_000;

/// Runs the benchmark and returns the markdown table; with `gpu_only`, only the GPU kernel
/// section ([`gpu_kernels`]).
///
/// `gpu` opens the GPU engine's contexts ([`crate::backend::gpu_options`]: a software adapter
/// is refused unless it says otherwise).
pub fn run(
    sc: &Scenario,
    runs: usize,
    b: BackendChoice,
    gpu_only: bool,
    gpu: &GpuOptions,
) -> anyhow::Result<String> {
    if !(1..=MAX_RUNS).contains(&runs) {
        anyhow::bail!("{runs} runs: a bench takes 1 to {MAX_RUNS}");
    }
    let mut sc = sc.clone();
    sc.track.jitter = false;
    sc.run.window_s = 0.0;
    if gpu_only {
        if b == BackendChoice::Cpu {
            anyhow::bail!("the GPU kernels' bench needs the GPU engine, not the CPU one");
        }
        return gpu_kernels(&sc, runs, gpu);
    }
    let jobs = jobs(&sc, runs)?;
    let steps = jobs[0].grid.n_steps as f64;
    let flops = dense_flops_per_step(&jobs[0]);
    let threads = rayon::current_num_threads();
    let mut rows = Vec::new();
    let mut notes = Vec::new();

    // Peers first (a temporary export of the same runs), for the GEMM ceiling.
    let tmp = std::env::temp_dir().join(format!("railfault-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut gemm = (None, None);
    let ceil64 = |g: Option<f64>| g.map(|g| (g, "f64 GEMM"));
    let mut peer_rows = Vec::new();
    // The peers take at most 256 runs (per-run figures do not depend on it beyond that).
    let peer_runs = runs.min(256);
    let has_numpy = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    match peers_dir() {
        None => notes.push("peers not run: benches/peers/ not found".to_string()),
        Some(_) if !has_numpy => {
            notes.push("peers not run: python3 with numpy not found".to_string())
        }
        Some(dir) => {
            let export = tmp.join("export");
            crate::export::export(&sc, peer_runs, &export)?;
            let ex = export.to_string_lossy().to_string();
            match peer(&dir.join("gemm_ceiling.py"), &[]) {
                Ok(v) => gemm = (num(&v, "gflops_f64"), num(&v, "gflops_f32")),
                Err(e) => notes.push(format!("GEMM ceiling not measured: {e}")),
            }
            let lsim_runs = runs.min(2).to_string();
            let runs_s = peer_runs.to_string();
            for (kind, script, label, args) in [
                (
                    Kind::NumPy,
                    "numpy_peer.py",
                    "NumPy peer (batched, one matrix product per step)",
                    vec![ex.as_str(), "--runs", runs_s.as_str()],
                ),
                (
                    Kind::Lsim,
                    "scipy_lsim.py",
                    "scipy.signal.lsim per run (FOH)",
                    vec![ex.as_str(), "--runs", lsim_runs.as_str()],
                ),
            ] {
                match peer(&dir.join(script), &args) {
                    Ok(v) => {
                        let (Some(s), Some(r)) = (num(&v, "seconds"), num(&v, "runs")) else {
                            notes.push(format!("{script}: incomplete JSON {v}"));
                            continue;
                        };
                        let mut note = String::new();
                        if let Some(np) = v.get("numpy").and_then(|x| x.as_str()) {
                            note = format!("numpy {np}");
                        }
                        if let Some(sp) = v.get("scipy").and_then(|x| x.as_str()) {
                            note += &format!(", scipy {sp}");
                        }
                        peer_rows.push(Row {
                            kind,
                            engine: label.to_string(),
                            runs: r as usize,
                            seconds: s,
                            system_steps: r * num(&v, "n_steps").unwrap_or(steps),
                            ceiling: ceil64(gemm.0),
                            accuracy: num(&v, "worst_rel_rms_diff"),
                            note,
                        });
                    }
                    Err(e) => notes.push(format!("{script} not run: {e}")),
                }
            }
        }
    }
    // The reference on a few runs (it is the slow one).
    let n_ref = runs.min(2 * threads);
    let (t_ref, reference) = time_backend(&ReferenceBackend, &jobs[..n_ref])?;
    rows.push(Row {
        kind: Kind::Reference,
        engine: format!("railfault CPU f64 reference ({threads} threads)"),
        runs: n_ref,
        seconds: t_ref,
        system_steps: n_ref as f64 * steps,
        ceiling: ceil64(gemm.0),
        accuracy: None,
        note: "exact discretisation, phasor input".into(),
    });
    // The engine against the peers computes what they compute (mean squares per point); a
    // sweep also accumulates the window covariance, measured in the next row.
    let batch = BatchedBackend::new().with_covariance(false);
    // Warm-up.
    time_backend(&batch, &jobs[..1])?;
    // At most 4096 runs: a few hundred blocks per thread already give the per-run figure,
    // and a GPU-sized N (tens of thousands) would make the CPU rows dominate the bench.
    let n_batch = runs.min(4096);
    let (t_batch, out_batch) = time_backend(&batch, &jobs[..n_batch])?;
    rows.push(Row {
        kind: Kind::Batched,
        engine: format!("railfault CPU f64 batched ({threads} threads)"),
        runs: n_batch,
        seconds: t_batch,
        system_steps: n_batch as f64 * steps,
        ceiling: ceil64(gemm.0),
        accuracy: Some(worst_rel(&out_batch[..n_ref], &reference)),
        note: format!("{}; mean squares only, as the peers", batch.describe()),
    });
    let with_cov = BatchedBackend::new();
    let (t_cov, out_cov) = time_backend(&with_cov, &jobs[..n_batch])?;
    rows.push(Row {
        kind: Kind::BatchedCovariance,
        engine: format!("railfault CPU f64 batched + window covariance ({threads} threads)"),
        runs: n_batch,
        seconds: t_cov,
        system_steps: n_batch as f64 * steps,
        ceiling: ceil64(gemm.0),
        accuracy: Some(worst_rel(&out_cov[..n_ref], &reference)),
        note: "as a CPU sweep runs it: also the mean of y_i·y_j for every pair of points".into(),
    });

    // The GPU engine: any adapter for the bench, labelled.
    let gpu_row = match b {
        BackendChoice::Cpu => None,
        _ => match gpu::engine_row(gpu, &jobs, &reference, steps, &mut notes)? {
            Ok(row) => Some(row),
            Err(e) if b == BackendChoice::Gpu => return Err(e.into()),
            Err(e) => {
                notes.push(format!("GPU engine not run: {e}"));
                None
            }
        },
    };
    let gpu_ran = gpu_row.is_some();
    rows.extend(gpu_row);
    rows.extend(peer_rows);

    // Runs of many systems: a few blocks per thread give the per-run figures.
    let sharing_runs = (16 * threads).max(32);
    let sharing = sharing(&sc, sharing_runs)?;

    // Memory: the default study's sweep at two sizes.
    let mut rss = Vec::new();
    for r in [32usize, 256] {
        match study_peak_rss(&tmp, r) {
            Ok(v) => rss.push((r, v)),
            Err(e) => {
                notes.push(format!("peak RSS not measured: {e}"));
                break;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);

    let mut table = render(&MainTable {
        sc: &sc,
        job: &jobs[0],
        runs,
        steps,
        flops,
        threads,
        rows: &rows,
        gemm,
        rss: &rss,
        notes: &notes,
    });
    table.push('\n');
    table.push_str(&render_sharing(&sharing, threads));
    if gpu_ran {
        match gpu_kernels(&sc, runs, gpu) {
            Ok(t) => {
                table.push('\n');
                table.push_str(&t);
            }
            Err(e) => table.push_str(&format!("\n- GPU kernel rows not measured: {e}\n")),
        }
    }
    Ok(table)
}
