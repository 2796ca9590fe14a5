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

use std::path::{Path, PathBuf};
use std::process::Command;

use std::time::Instant;

use anyhow::Context;

use std::sync::Arc;

use rayon::prelude::*;

use crate::backend::BackendChoice;
use crate::engine::batched::{self, BatchedBackend};
use crate::engine::reference::ReferenceBackend;
use crate::engine::{discretize, Backend, DiscreteSystem, RunJob, RunOutput};
use crate::gpu::GpuOptions;
use crate::model::{self, Inputs, ModelKind, VehicleParams};
use crate::scenario::{Scenario, STUDY_TOML};
use crate::track;

/// The bench's default scenario text: the paper's `[run]` with the 20-DOF model.
pub const BENCH_TOML: &str = "[run]\nmodel = \"20\"\n";

/// Which engine or peer a row measures.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Reference,
    Batched,
    /// The batched engine with the window covariance, as a CPU sweep runs it.
    BatchedCovariance,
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

/// The repository's benches/peers folder (next to the sources this binary was built from, or
/// under the current folder).
fn peers_dir() -> Option<PathBuf> {
    [
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/peers"),
        PathBuf::from("benches/peers"),
    ]
    .into_iter()
    .find(|p| p.join("numpy_peer.py").is_file())
}

/// Runs a peer script with `--json`; its last stdout line is a JSON object.
fn peer(script: &Path, args: &[&str]) -> Result<serde_json::Value, String> {
    let out = Command::new("python3")
        .arg(script)
        .args(args)
        .arg("--json")
        .output()
        .map_err(|e| format!("python3 not runnable: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(err.lines().last().unwrap_or("failed").trim().to_string());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().rev().find(|l| l.trim_start().starts_with('{'));
    line.and_then(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| format!("{} printed no JSON", script.display()))
}

fn num(v: &serde_json::Value, k: &str) -> Option<f64> {
    v.get(k).and_then(|x| x.as_f64())
}

/// Peak RSS (MiB) of this process while it runs the default study's sweep with
/// `realizations` per configuration on the CPU engine, in-process: the kernel's high-water mark
/// is reset first (Linux `clear_refs` 5), so the figure is the sweep's peak over the bench's own
/// baseline memory, not the bench's earlier peak.
fn study_peak_rss(tmp: &Path, realizations: usize) -> Result<(u64, f64), String> {
    let text = format!("{STUDY_TOML}\n");
    let sc = Scenario::from_toml(
        &text,
        "the default study",
        &[format!("sweep.realizations={realizations}")],
    )
    .map_err(|e| e.to_string())?;
    std::fs::write("/proc/self/clear_refs", "5")
        .map_err(|e| format!("cannot reset the peak RSS (/proc/self/clear_refs): {e}"))?;
    let out_dir = tmp.join(format!("study_{realizations}"));
    let summary = crate::sweep::run_sweep(
        &sc,
        &BatchedBackend::new(),
        &crate::sweep::SweepOptions {
            out_dir: &out_dir,
            shard: crate::sweep::Shard::ALL,
            resume: false,
            progress: &|_, _| {},
            inputs: &[],
        },
    )
    .map_err(|e| e.to_string())?;
    let status = std::fs::read_to_string("/proc/self/status").map_err(|e| e.to_string())?;
    let kib: f64 = status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .ok_or("no VmHWM in /proc/self/status (Linux only)")?;
    Ok((summary.runs, kib / 1024.0))
}

/// Setup cost of one system, averaged over several (ms, one thread).
#[derive(Debug, Clone)]
pub struct SetupRow {
    pub inputs: Inputs,
    pub systems: usize,
    /// `model::assemble_with` and the state-space form.
    pub assembly_ms: f64,
    /// `engine::discretize`.
    pub discretize_ms: f64,
    /// The batched engine's kernel preparation (modal transform and its conditioning check).
    pub kernel_ms: f64,
}

impl SetupRow {
    pub fn total_ms(&self) -> f64 {
        self.assembly_ms + self.discretize_ms + self.kernel_ms
    }
}

/// One sweep of the sharing rows: `runs` runs over `systems` systems, setup included.
#[derive(Debug, Clone)]
pub struct SharingRow {
    pub inputs: Inputs,
    pub runs: usize,
    pub systems: usize,
    /// Best wall time per run over the trials (ms): the systems' assembly and discretisation
    /// (in parallel, as a sweep plan builds them) and the batched engine's run.
    pub per_run_ms: f64,
    /// The setup part of `per_run_ms`.
    pub setup_per_run_ms: f64,
    /// Worst relative RMS difference from the reference engine on the first runs.
    pub accuracy: Option<f64>,
}

/// What [`sharing`] measured.
#[derive(Debug, Clone, Default)]
pub struct Sharing {
    pub setup: Vec<SetupRow>,
    pub sweeps: Vec<SharingRow>,
    pub notes: Vec<String>,
}

impl Sharing {
    /// Per-run cost of a sweep relative to the shared-system sweep of the same inputs.
    pub fn ratio(&self, row: &SharingRow) -> Option<f64> {
        self.sweeps
            .iter()
            .find(|r| r.inputs == row.inputs && r.systems == 1)
            .map(|b| row.per_run_ms / b.per_run_ms)
    }
}

/// Trials of each sharing sweep (interleaved, the best kept: the machine's speed drifts).
pub const SHARING_TRIALS: usize = 5;
/// Runs per system of the middle sharing sweep.
pub const RUNS_PER_SYSTEM: usize = 8;

/// The vehicle of system `k`: the scenario's with its primary dampers' base value perturbed
/// (a fleet with its own vehicle per system).
fn fleet_vehicle(sc: &Scenario, k: usize) -> VehicleParams {
    let mut v = sc.vehicle.clone();
    v.primary_damping *= 1.0 + 1e-3 * k as f64;
    v
}

/// The discrete systems of vehicles `0..count`, built in parallel.
fn fleet_systems(sc: &Scenario, inputs: Inputs, count: usize) -> Vec<Arc<DiscreteSystem>> {
    (0..count)
        .into_par_iter()
        .map(|k| {
            let ss = model::assemble_with(sc.run.model, &fleet_vehicle(sc, k), &sc.damping, inputs)
                .state_space();
            Arc::new(discretize(&ss, sc.run.dt_s))
        })
        .collect()
}

/// Setup of `count` systems, one after another on this thread; each part's mean per system,
/// the best of [`SHARING_TRIALS`] passes.
fn setup_row(sc: &Scenario, inputs: Inputs, count: usize) -> SetupRow {
    let mut best = [f64::INFINITY; 3];
    for _ in 0..SHARING_TRIALS {
        let mut t = [0.0; 3];
        for k in 0..count {
            let t0 = Instant::now();
            let ss = model::assemble_with(sc.run.model, &fleet_vehicle(sc, k), &sc.damping, inputs)
                .state_space();
            let t1 = Instant::now();
            let sys = discretize(&ss, sc.run.dt_s);
            let t2 = Instant::now();
            std::hint::black_box(batched::kernel_report(&sys));
            let t3 = Instant::now();
            t[0] += (t1 - t0).as_secs_f64();
            t[1] += (t2 - t1).as_secs_f64();
            t[2] += (t3 - t2).as_secs_f64();
        }
        for (b, v) in best.iter_mut().zip(t) {
            *b = b.min(1e3 * v / count as f64);
        }
    }
    SetupRow {
        inputs,
        systems: count,
        assembly_ms: best[0],
        discretize_ms: best[1],
        kernel_ms: best[2],
    }
}

/// The batched engine on runs of many systems: the setup of one system, and `runs` runs (full
/// length, realizations 0..runs, one window) with one system for all, [`RUNS_PER_SYSTEM`] runs
/// per system and a system per run (vehicles with perturbed primary dampers), setup included,
/// for m = 4 and, on the 20-DOF model, m = 6 (the scenario's cross-level ratio, 0.3 if it has
/// none).
pub fn sharing(sc: &Scenario, runs: usize) -> anyhow::Result<Sharing> {
    let mut out = Sharing::default();
    let mut inputs = vec![Inputs::Centreline];
    if sc.run.model == ModelKind::Dof20 {
        inputs.push(Inputs::PerWheel);
    } else {
        out.notes.push(format!(
            "m = 6 rows not run: the {}-DOF model has no roll and takes the centreline inputs only",
            sc.run.model.label()
        ));
    }
    let speed_mps = sc.run.speed_kmh / 3.6;
    let delays = sc.vehicle.wheelset_delays_m();
    let grid = crate::jobs::grid(sc, speed_mps, &delays, 0.0)?;
    let backend = BatchedBackend::new();
    // Tracks per input kind, and the sweeps to run: (inputs, runs per system).
    let mut cases = Vec::new();
    for &inp in &inputs {
        let mut spec = sc.track_spec(sc.sigma_mm());
        spec.jitter = false;
        spec.cross_level_ratio = match inp {
            Inputs::Centreline => 0.0,
            Inputs::PerWheel if sc.track.cross_level_ratio > 0.0 => sc.track.cross_level_ratio,
            Inputs::PerWheel => 0.3,
        };
        let tracks: Vec<_> = (0..runs as u64)
            .into_par_iter()
            .map(|r| Arc::new(track::realization(&spec, sc.run.seed, r)))
            .collect();
        out.setup.push(setup_row(sc, inp, 16));
        for per in [runs, RUNS_PER_SYSTEM.min(runs), 1] {
            cases.push((inp, per, tracks.clone(), f64::INFINITY, f64::INFINITY, None));
        }
    }
    let build = |inp: Inputs, per: usize, tracks: &[Arc<track::Realization>]| {
        let systems = fleet_systems(sc, inp, runs.div_ceil(per));
        let jobs: Vec<RunJob> = tracks
            .iter()
            .enumerate()
            .map(|(r, tr)| RunJob {
                system: systems[r / per].clone(),
                track: tr.clone(),
                speed_mps,
                delays_m: delays,
                grid,
            })
            .collect();
        jobs
    };
    // Warm-up (thread pool, caches).
    for (inp, _, tracks, ..) in cases.iter().step_by(3) {
        backend.run(&build(*inp, runs, &tracks[..1]))?;
    }
    for trial in 0..SHARING_TRIALS {
        for (inp, per, tracks, best, best_setup, acc) in &mut cases {
            let t0 = Instant::now();
            let jobs = build(*inp, *per, tracks);
            let t1 = Instant::now();
            let res = backend.run(&jobs)?;
            let t = t0.elapsed().as_secs_f64();
            if t < *best {
                *best = t;
                *best_setup = (t1 - t0).as_secs_f64();
            }
            if trial == 0 && *per == 1 {
                let n = runs.min(2);
                let want = ReferenceBackend.run(&jobs[..n])?;
                *acc = Some(worst_rel(&res[..n], &want));
            }
        }
    }
    for (inp, per, _, best, best_setup, acc) in cases {
        out.sweeps.push(SharingRow {
            inputs: inp,
            runs,
            systems: runs.div_ceil(per),
            per_run_ms: 1e3 * best / runs as f64,
            setup_per_run_ms: 1e3 * best_setup / runs as f64,
            accuracy: acc,
        });
    }
    Ok(out)
}

fn inputs_label(i: Inputs) -> &'static str {
    match i {
        Inputs::Centreline => "m = 4 (centreline)",
        Inputs::PerWheel => "m = 6 (cross-level)",
    }
}

/// The markdown of [`sharing`]'s measurements.
pub fn render_sharing(sh: &Sharing, threads: usize) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "## Runs of many systems (CPU f64 batched)\n");
    let _ = writeln!(
        s,
        "Setup of one system, one thread (ms, mean over the systems of a fleet, best of \
         {SHARING_TRIALS} passes):\n"
    );
    let _ = writeln!(
        s,
        "| inputs | systems | assembly | discretize | kernel preparation | total |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    for r in &sh.setup {
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            inputs_label(r.inputs),
            r.systems,
            r.assembly_ms,
            r.discretize_ms,
            r.kernel_ms,
            r.total_ms()
        );
    }
    let _ = writeln!(
        s,
        "\nSweeps on {threads} threads, setup included (the systems' assembly and \
         discretisation in parallel, then the engine, whose kernel preparation is parallel per \
         system); best of {SHARING_TRIALS} interleaved trials:\n"
    );
    let _ = writeln!(
        s,
        "| inputs | runs | systems | ms per run | of which setup | × shared-system sweep | \
         worst rel. RMS diff vs reference |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|");
    for r in &sh.sweeps {
        let ratio = sh
            .ratio(r)
            .map(|x| format!("{x:.2}"))
            .unwrap_or_else(|| "—".into());
        let acc = r
            .accuracy
            .map(|a| format!("{a:.1e} (first {} runs)", r.runs.min(2)))
            .unwrap_or_else(|| "—".into());
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.2} | {:.2} | {} | {} |",
            inputs_label(r.inputs),
            r.runs,
            r.systems,
            r.per_run_ms,
            r.setup_per_run_ms,
            ratio,
            acc
        );
    }
    let _ = writeln!(s);
    let shared = |i: Inputs| sh.sweeps.iter().find(|r| r.inputs == i && r.systems == 1);
    if let (Some(a), Some(b)) = (shared(Inputs::Centreline), shared(Inputs::PerWheel)) {
        let _ = writeln!(
            s,
            "- m = 6 costs {:.2}× per run what m = 4 costs (shared system).",
            b.per_run_ms / a.per_run_ms
        );
    }
    for r in &sh.sweeps {
        let target = match r.runs / r.systems {
            1 => 2.0,
            RUNS_PER_SYSTEM => 1.2,
            _ => continue,
        };
        if let Some(x) = sh.ratio(r) {
            let _ = writeln!(
                s,
                "- {}, {} run(s) per system: {x:.2}× the shared-system sweep per run (target ≤ \
                 {target}×).",
                inputs_label(r.inputs),
                r.runs / r.systems
            );
        }
    }
    if let Some(worst) = sh.setup.iter().map(SetupRow::total_ms).reduce(f64::max) {
        let _ = writeln!(
            s,
            "- Setting up one system takes at most {worst:.2} ms (target ≤ 3 ms)."
        );
    }
    for n in &sh.notes {
        let _ = writeln!(s, "- {n}");
    }
    s
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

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
    if runs == 0 || runs > 100_000 {
        anyhow::bail!("--runs {runs}: allowed 1..=100000");
    }
    let mut sc = sc.clone();
    sc.track.jitter = false;
    sc.run.window_s = 0.0;
    if gpu_only {
        if b == BackendChoice::Cpu {
            anyhow::bail!("--gpu-only measures the GPU engine: use --backend gpu or auto");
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
    let mut gpu_ran = false;
    if b != BackendChoice::Cpu {
        match crate::gpu::GpuBackend::new(gpu.clone()) {
            Ok(g) => {
                let info = g.context().adapter_info().clone();
                let mut warm = jobs[0].clone();
                warm.grid.n_steps = warm.grid.n_steps.min(4 * warm.grid.eval_start.max(1));
                warm.grid.n_steps = warm.grid.n_steps.max(warm.grid.eval_start + 2);
                warm.grid.window_steps = warm.grid.n_steps - warm.grid.eval_start;
                let _ = g.run(std::slice::from_ref(&warm));
                let (t, out) = time_backend(&g, &jobs)?;
                let label = if info.is_software {
                    format!(
                        "railfault GPU f32 engine on a SOFTWARE adapter ({}) — CPU speed, not GPU speed",
                        info.name
                    )
                } else {
                    format!("railfault GPU f32 engine on {}", info.name)
                };
                rows.push(Row {
                    kind: Kind::Gpu,
                    engine: label,
                    runs,
                    seconds: t,
                    system_steps: runs as f64 * steps,
                    ceiling: match g.context().fma_ceiling_gflops() {
                        Ok(c) => Some((c, "the adapter's measured FP32 FMA peak")),
                        Err(e) => {
                            notes.push(format!("GPU FP32 ceiling not measured: {e}"));
                            None
                        }
                    },
                    accuracy: Some(worst_rel(&out[..n_ref], &reference)),
                    note: info.to_string(),
                });
                gpu_ran = true;
            }
            Err(e) if b == BackendChoice::Gpu => return Err(e.into()),
            Err(e) => notes.push(format!("GPU engine not run: {e}")),
        }
    }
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

    let mut table = render(
        &sc, &jobs[0], runs, steps, flops, threads, &rows, gemm, &rss, &notes,
    );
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

#[allow(clippy::too_many_arguments)]
fn render(
    sc: &Scenario,
    job: &RunJob,
    runs: usize,
    steps: f64,
    flops: f64,
    threads: usize,
    rows: &[Row],
    gemm: (Option<f64>, Option<f64>),
    rss: &[(usize, (u64, f64))],
    notes: &[String],
) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "# railfault bench\n");
    let _ = writeln!(
        s,
        "Machine: {} ({threads} threads). Runs: {runs} × {}-DOF, {} m at {} km/h, σ = {} mm, \
         dt = {:.6} s ({} steps per run, {} states), lines on the common grid (jitter off). \
         Dense-equivalent work: {:.2} kflop per system-step.\n",
        cpu_model(),
        sc.run.model.label(),
        sc.track.length_m,
        sc.run.speed_kmh,
        sc.sigma_mm(),
        sc.run.dt_s,
        steps,
        job.system.n_states(),
        flops / 1e3
    );
    match gemm {
        (Some(a), Some(b)) => {
            let _ = writeln!(
                s,
                "Measured GEMM ceiling (NumPy BLAS, all cores): {a:.1} GFLOP/s f64, {b:.1} \
                 GFLOP/s f32.\n"
            );
        }
        _ => {
            let _ = writeln!(s, "GEMM ceiling: not measured (see notes).\n");
        }
    }
    let base = rows
        .iter()
        .find(|r| r.kind == Kind::Batched)
        .map(|r| r.per_run_ms());
    let _ = writeln!(
        s,
        "| engine | runs | ms per run | system-steps/s | GFLOP/s (dense-eq.) | % of ceiling | \
         × slower than railfault CPU batched | worst rel. RMS diff vs reference |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let gf = r.steps_per_s() * flops / 1e9;
        let pct = r
            .ceiling
            .map(|(c, name)| format!("{:.0} % of {name}", 100.0 * gf / c))
            .unwrap_or_else(|| "—".into());
        let ratio = base
            .map(|b| format!("{:.2}", r.per_run_ms() / b))
            .unwrap_or_else(|| "—".into());
        let acc = match r.accuracy {
            _ if r.kind == Kind::Reference => "(reference)".to_string(),
            Some(a) => format!("{a:.1e}"),
            None => "—".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.3e} | {:.2} | {} | {} | {} |",
            r.engine,
            r.runs,
            r.per_run_ms(),
            r.steps_per_s(),
            gf,
            pct,
            ratio,
            acc
        );
    }
    let _ = writeln!(s);
    for r in rows.iter().filter(|r| !r.note.is_empty()) {
        let _ = writeln!(s, "- {}: {}", r.engine, r.note);
    }
    let _ = writeln!(
        s,
        "- GFLOP/s are dense-equivalent (the same {:.2} kflop per system-step for every engine): \
         the batched CPU engine's modal kernel does a fraction of those flops, so its \
         dense-equivalent rate measures speed against the dense GEMM ceiling, not arithmetic \
         efficiency.",
        flops / 1e3
    );
    if let (Some(np), Some(b)) = (rows.iter().find(|r| r.kind == Kind::NumPy), base) {
        let _ = writeln!(
            s,
            "- railfault CPU batched is {:.1}× faster than the NumPy peer per run (target ≥ 5×).",
            np.per_run_ms() / b
        );
    }
    if let (Some(ls), Some(b)) = (rows.iter().find(|r| r.kind == Kind::Lsim), base) {
        let _ = writeln!(
            s,
            "- railfault CPU batched is {:.0}× faster than scipy.signal.lsim per run (target ≥ 100×).",
            ls.per_run_ms() / b
        );
    }
    if !rss.is_empty() {
        let parts: Vec<String> = rss
            .iter()
            .map(|(r, (runs, mib))| format!("{r} realizations ({runs} runs): {mib:.1} MiB"))
            .collect();
        let _ = writeln!(
            s,
            "- Peak RSS of the default study's sweep (CPU engine): {}.",
            parts.join("; ")
        );
    }
    for n in notes {
        let _ = writeln!(s, "- {n}");
    }
    s
}

/// One row of the GPU kernel section.
struct GpuRow {
    kernel: &'static str,
    case: String,
    runs: usize,
    systems: usize,
    /// Best wall time over the trials, setup of the systems included (s).
    seconds: f64,
    /// The assembly and discretisation part of `seconds` (the modal transform is in the rest).
    setup_s: f64,
    system_steps: f64,
    /// Arithmetic the kernel executes per system-step, padding lanes included (flops).
    flops_per_step: f64,
    accuracy: f64,
}

/// Trials of each GPU kernel case (interleaved, the best kept).
pub const GPU_TRIALS: usize = 3;

/// Flops the dense kernel executes per system-step: the padded 4×4 blocks of Φ − I, Γ, C̃, D̃.
fn dense_kernel_flops(sys: &DiscreteSystem) -> f64 {
    let n4 = 4.0 * sys.n_states().div_ceil(4) as f64;
    let p4 = 4.0 * sys.n_outputs().div_ceil(4) as f64;
    let w = if sys.n_inputs() == 6 { 12.0 } else { 8.0 };
    2.0 * (n4 * n4 + n4 * w + p4 * n4 + p4 * w)
}

/// Flops of the window covariance per system-step: a difference and a square per pair of
/// outputs, over the pair slots the kernel runs (⌈pairs / L⌉ · L on the fleet kernel).
fn pair_flops(sys: &DiscreteSystem, lanes: Option<usize>) -> f64 {
    let p = sys.n_outputs();
    let pairs = p * p.saturating_sub(1) / 2;
    let slots = lanes.map_or(pairs, |l| pairs.div_ceil(l) * l);
    2.0 * slots as f64
}

/// Flops the fleet kernel executes per system-step with `lanes` lanes per run: per block slot
/// (⌈blocks / L⌉ · L, padding included) the 2×2 block, two Ĝ rows and its Ĉ columns; D̃ w of
/// the owned outputs; the butterfly's adds.
fn fleet_kernel_flops(sys: &DiscreteSystem, lanes: usize) -> f64 {
    let blocks = sys.n_states().div_ceil(2);
    let slots = blocks.div_ceil(lanes) * lanes;
    let w = if sys.n_inputs() == 6 { 12.0 } else { 8.0 };
    let p4 = 4.0 * sys.n_outputs().div_ceil(4) as f64;
    let per_block = 2.0 * (4.0 + 2.0 * w + 2.0 * p4);
    slots as f64 * per_block + 2.0 * p4 * w + p4 * lanes.trailing_zeros() as f64 * lanes as f64
}

/// The GPU kernels on the scenario's runs with the per-wheel inputs (m = 6, the scenario's
/// cross-level ratio or 0.35; m = 4 on the 15-DOF model): the dense kernel and the modal
/// kernel on one system shared by all runs, and the fleet layout with a system per run and with
/// [`RUNS_PER_SYSTEM`] runs per system (vehicles with perturbed primary dampers, their assembly
/// and discretisation included in the time). Each row's accuracy is its worst relative RMS
/// difference from the batched CPU f64 engine over its first runs.
pub fn gpu_kernels(sc: &Scenario, runs: usize, gpu: &GpuOptions) -> anyhow::Result<String> {
    use crate::gpu::GpuContext;
    use std::fmt::Write as _;
    let modal_ctx = GpuContext::new(gpu.clone())?;
    let dense_ctx = GpuContext::new(GpuOptions {
        dense_only: true,
        ..gpu.clone()
    })?;
    let squares_ctx = GpuContext::new(GpuOptions {
        skip_covariance: true,
        ..gpu.clone()
    })?;
    let info = modal_ctx.adapter_info().clone();
    let peak = modal_ctx.fma_ceiling_gflops().ok();
    let lanes = modal_ctx.fleet_layout().map(|(l, _)| l as usize);
    let inputs = if sc.run.model == ModelKind::Dof20 {
        Inputs::PerWheel
    } else {
        Inputs::Centreline
    };
    let mut spec = sc.track_spec(sc.sigma_mm());
    spec.jitter = false;
    spec.cross_level_ratio = match inputs {
        Inputs::Centreline => 0.0,
        Inputs::PerWheel if sc.track.cross_level_ratio > 0.0 => sc.track.cross_level_ratio,
        Inputs::PerWheel => 0.35,
    };
    let speed_mps = sc.run.speed_kmh / 3.6;
    let delays = sc.vehicle.wheelset_delays_m();
    let grid = crate::jobs::grid(sc, speed_mps, &delays, 0.0)?;
    let tracks: Vec<_> = (0..runs as u64)
        .into_par_iter()
        .map(|r| Arc::new(track::realization(&spec, sc.run.seed, r)))
        .collect();
    // `per` runs per system; `per` = 0: one system and one track for all runs (the node
    // kernel then evaluates one track input, so the difference from the shared-system row is
    // the cost of the track input).
    let build = |per: usize| {
        let count = if per == 0 { 1 } else { runs.div_ceil(per) };
        let systems = fleet_systems(sc, inputs, count);
        tracks
            .iter()
            .enumerate()
            .map(|(r, tr)| RunJob {
                system: systems[r.checked_div(per).unwrap_or(0)].clone(),
                track: if per == 0 {
                    tracks[0].clone()
                } else {
                    tr.clone()
                },
                speed_mps,
                delays_m: delays,
                grid,
            })
            .collect::<Vec<_>>()
    };
    let n_acc = runs.min(8);
    let cpu = BatchedBackend::new();
    // (kernel, case, context, runs per system)
    let cases: Vec<(&'static str, String, &GpuContext, usize)> = vec![
        (
            "dense",
            "one system shared by all runs".into(),
            &dense_ctx,
            runs,
        ),
        (
            "modal",
            "one system shared by all runs".into(),
            &modal_ctx,
            runs,
        ),
        (
            "modal",
            "one system shared by all runs, mean squares only (no covariance)".into(),
            &squares_ctx,
            runs,
        ),
        (
            "modal",
            "one system and one track for all runs".into(),
            &modal_ctx,
            0,
        ),
        (
            "fleet layout (modal)",
            format!("{RUNS_PER_SYSTEM} runs per system"),
            &modal_ctx,
            RUNS_PER_SYSTEM.min(runs),
        ),
        (
            "fleet layout (modal)",
            "a system per run".into(),
            &modal_ctx,
            1,
        ),
    ];
    // Warm-up: pipelines of both contexts.
    let warm = build(runs);
    let mut short = warm[0].clone();
    short.grid.n_steps = short.grid.eval_start + 2;
    short.grid.window_steps = 2;
    for c in [&modal_ctx, &dense_ctx, &squares_ctx] {
        c.run(std::slice::from_ref(&short))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let mut best = vec![f64::INFINITY; cases.len()];
    let mut acc = vec![0.0f64; cases.len()];
    let mut flops = vec![0.0f64; cases.len()];
    let mut setup = vec![0.0f64; cases.len()];
    for trial in 0..GPU_TRIALS {
        // Each trial starts at another case, so a burst of load elsewhere on the machine does
        // not always fall on the same one.
        for i in (0..cases.len()).map(|k| (k + trial) % cases.len()) {
            let (_, _, ctx, per) = &cases[i];
            let t0 = Instant::now();
            let jobs = build(*per);
            let t1 = Instant::now();
            let out = ctx.run(&jobs).map_err(|e| anyhow::anyhow!("{e}"))?;
            let t = t0.elapsed().as_secs_f64();
            if t < best[i] {
                best[i] = t;
                setup[i] = (t1 - t0).as_secs_f64();
            }
            if trial == 0 {
                let want = cpu.run(&jobs[..n_acc])?;
                acc[i] = worst_rel(&out[..n_acc], &want);
                let plan = crate::gpu::schedule::Schedule::with_layout(
                    &jobs[..1],
                    0,
                    &ctx.kernel_layout(),
                    u16::MAX as u32,
                )?;
                let sys = &jobs[0].system;
                // The kernel's own flops, and its lanes per run (None: one invocation a run).
                let (step, per_run) = match (plan.kernel_of_job[0], lanes) {
                    (crate::gpu::schedule::Kernel::Modal, Some(l)) => {
                        (fleet_kernel_flops(sys, l), Some(l))
                    }
                    _ => (dense_kernel_flops(sys), None),
                };
                let pairs = ctx.kernel_layout().covariance;
                flops[i] = step + if pairs { pair_flops(sys, per_run) } else { 0.0 };
            }
        }
    }
    let steps = crate::gpu::layout::job_steps(&warm[0]) as f64;
    let rows: Vec<GpuRow> = cases
        .iter()
        .enumerate()
        .map(|(i, (kernel, case, _, per))| GpuRow {
            kernel,
            case: case.clone(),
            runs,
            systems: if *per == 0 { 1 } else { runs.div_ceil(*per) },
            seconds: best[i],
            setup_s: setup[i],
            system_steps: runs as f64 * steps,
            flops_per_step: flops[i],
            accuracy: acc[i],
        })
        .collect();

    let mut s = String::new();
    let _ = writeln!(s, "## GPU kernels\n");
    let adapter = if info.is_software {
        format!("{info} — CPU speed, not GPU speed")
    } else {
        info.to_string()
    };
    let _ = writeln!(
        s,
        "Adapter: {adapter}. Runs: {runs} × {}-DOF with {}, {} m at {} km/h, dt = {:.6} s \
         ({steps} steps per run); fleet lanes per run: {}. Time from building the systems \
         (assembly, discretisation, in parallel) to the results read back, best of \
         {GPU_TRIALS} interleaved trials. Measured FP32 FMA peak: {}.\n",
        sc.run.model.label(),
        inputs_label(inputs),
        sc.track.length_m,
        sc.run.speed_kmh,
        sc.run.dt_s,
        lanes.map_or(
            "— (no subgroup operations: the dense kernel runs everything)".into(),
            |l| l.to_string()
        ),
        peak.map_or("not measured".into(), |p| format!("{p:.1} GFLOP/s")),
    );
    let _ = writeln!(
        s,
        "| kernel | runs | systems | ms per run | of which assembly + discretisation | \
         system-steps/s | kernel flops per step | GFLOP/s | % of FMA peak | × shared-system \
         modal | worst rel. RMS diff vs CPU f64 |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let modal_ms = 1e3 * rows[1].seconds / runs as f64;
    for r in &rows {
        let rate = r.system_steps / r.seconds;
        let gf = rate * r.flops_per_step / 1e9;
        let pct = peak.map_or("—".into(), |p| format!("{:.1} %", 100.0 * gf / p));
        let ms = 1e3 * r.seconds / r.runs as f64;
        let _ = writeln!(
            s,
            "| {}, {} | {} | {} | {:.2} | {:.2} | {:.3e} | {:.0} | {:.2} | {} | {:.2} | {:.1e} |",
            r.kernel,
            r.case,
            r.runs,
            r.systems,
            ms,
            1e3 * r.setup_s / r.runs as f64,
            rate,
            r.flops_per_step,
            gf,
            pct,
            ms / modal_ms,
            r.accuracy
        );
    }
    let _ = writeln!(s);
    let ms = |i: usize| rows[i].seconds;
    let _ = writeln!(
        s,
        "- modal / dense, shared system, per run: {:.2} (the modal kernel is {:.2}× faster).",
        ms(1) / ms(0),
        ms(0) / ms(1)
    );
    let _ = writeln!(
        s,
        "- fleet sweep (a system per run) / shared-system sweep, per run: {:.2} against the \
         modal kernel, {:.2} against the faster shared-system kernel (target ≤ 1.5); \
         {RUNS_PER_SYSTEM} runs per system: {:.2}.",
        ms(5) / ms(1),
        ms(5) / ms(0).min(ms(1)),
        ms(4) / ms(1)
    );
    let _ = writeln!(
        s,
        "- The window covariance (the pair sums of every two points, for the feature columns) \
         costs {:.0} % of the shared-system modal sweep's time (against the same sweep with mean \
         squares only).",
        100.0 * (ms(1) / ms(2) - 1.0)
    );
    let _ = writeln!(
        s,
        "- The track input (a track per run: the node kernel over both processes' lines, and \
         the interpolation under each wheelset) costs {:.0} % of the shared-system modal \
         sweep's time: the row with one track for all runs has the node kernel evaluate one \
         track input instead of {runs}, the interpolation unchanged.",
        100.0 * (1.0 - ms(3) / ms(1))
    );
    let _ = writeln!(
        s,
        "- Kernel flops count the step kernel's own arithmetic (the fleet kernel's padding lanes \
         included); the track input (node kernel, interpolation) is extra work, not counted."
    );
    Ok(s)
}
