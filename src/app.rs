//! The commands, as library functions taking validated values (the CLI is glue around these).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;

use anyhow::Context;

use crate::engine::{self, batched::BatchedBackend, Backend, GridSpec, RunJob, TimeGrid};
use crate::model::{self, modes::spectral_radius, ModelKind, StateSpace};
use crate::scenario::Scenario;
use crate::sweep::{self, Shard, SweepError, SweepOptions, SweepSummary};
use crate::track;

/// Which engine integrates time-domain runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendChoice {
    /// A hardware GPU if one is present, else the CPU engine.
    Auto,
    Cpu,
    Gpu,
}

/// Output format of `rms` and `modes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Table,
    Csv,
    Json,
}

/// How `rms` computes the RMS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Exact stationary RMS over the synthesis lines.
    Spectral,
    /// One simulated realization.
    Time,
}

/// Exit code for an error: 130 interrupted, 1 a device failure mid-run, 2 everything the user
/// can fix (bad input, conflicting folders, a missing device).
pub fn exit_code(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if let Some(SweepError::Interrupted { .. }) = cause.downcast_ref::<SweepError>() {
            return 130;
        }
    }
    match gpu_glue::is_user_error(e) {
        Some(false) => 1,
        _ => 2,
    }
}

/// SIGINT: the first stops the sweep after the batch in flight (every finished row is kept),
/// the second exits at once with 130.
pub fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        if sweep::INTERRUPTED.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: finishing the batch in flight (press Ctrl-C again to abort)");
    });
}

/// Picks the backend and says which on stderr (unless `quiet`).
pub fn select_backend(choice: BackendChoice, quiet: bool) -> anyhow::Result<Box<dyn Backend>> {
    let say = |s: &str| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    let b: Box<dyn Backend> = match choice {
        BackendChoice::Cpu => Box::new(BatchedBackend::new()),
        BackendChoice::Gpu => gpu_glue::gpu_backend(false)?,
        BackendChoice::Auto => match gpu_glue::hardware_gpu() {
            Some(name) => {
                say(&format!("backend: auto found a hardware GPU ({name})"));
                gpu_glue::gpu_backend(true)?
            }
            None => {
                say("backend: auto found no hardware GPU; using the CPU engine");
                Box::new(BatchedBackend::new())
            }
        },
    };
    say(&format!("backend: {}", b.describe()));
    Ok(b)
}

mod gpu_glue {
    use crate::engine::{Backend, EngineError};
    use crate::gpu::{self, AdapterChoice, GpuBackend, GpuError, GpuOptions};

    /// The name of a hardware (non-software) adapter, if one is present.
    pub fn hardware_gpu() -> Option<String> {
        gpu::probe()
            .filter(|a| !a.is_software)
            .map(|a| a.name.clone())
    }

    /// The GPU backend (`require_hardware`: refuse a software adapter).
    pub fn gpu_backend(require_hardware: bool) -> anyhow::Result<Box<dyn Backend>> {
        let options = GpuOptions {
            adapter: if require_hardware {
                AdapterChoice::RequireHardware
            } else {
                AdapterChoice::AllowSoftware
            },
            ..GpuOptions::default()
        };
        Ok(Box::new(GpuBackend::new(options)?))
    }

    /// Whether a GPU error is the user's to fix (exit 2: no device, a job the GPU cannot take)
    /// rather than a device failure mid-run (exit 1); `None` when the error is not the GPU's.
    pub fn is_user_error(e: &anyhow::Error) -> Option<bool> {
        for cause in e.chain() {
            if let Some(g) = cause.downcast_ref::<GpuError>() {
                return Some(matches!(
                    g,
                    GpuError::NoAdapter { .. } | GpuError::Unsupported { .. }
                ));
            }
            match cause.downcast_ref::<EngineError>() {
                Some(EngineError::Gpu(_)) => return Some(false),
                Some(EngineError::Unsupported { .. }) => return Some(true),
                _ => {}
            }
        }
        None
    }
}

/// Refuses a 15-DOF model with unequal dampers on one wheelset (it cannot represent them).
fn check_model_damping(sc: &Scenario, kind: ModelKind) -> anyhow::Result<()> {
    let d = &sc.damping;
    if kind == ModelKind::Dof15 && (d.c11 != d.c12 || d.c21 != d.c22) {
        anyhow::bail!(
            "--model 15 has one damper pair per wheelset: damping c11 = {}, c12 = {}, c21 = {}, \
             c22 = {} needs c11 = c12 and c21 = c22; use --model 20 for a single-damper fault",
            d.c11,
            d.c12,
            d.c21,
            d.c22
        );
    }
    Ok(())
}

/// The state space of the scenario's `[run]` model and damping, with the step checked.
pub fn run_state_space(sc: &Scenario) -> anyhow::Result<StateSpace> {
    let kind = sc.run.model;
    check_model_damping(sc, kind)?;
    let ss = model::assemble(kind, &sc.vehicle, &sc.damping).state_space();
    let max_exc = track::wavenumber(sc.track.wavelength_m[0]) * sc.run.speed_kmh / 3.6;
    engine::check_step(sc.run.dt_s, spectral_radius(&ss), max_exc)?;
    Ok(ss)
}

/// One run of the scenario's `[run]` section (realization `run.realization` of `run.seed`).
pub fn single_job(sc: &Scenario, ss: &StateSpace) -> anyhow::Result<RunJob> {
    let r = sc.run.realization;
    let mut jobs = run_jobs(sc, ss, r..r + 1)?;
    Ok(jobs.pop().expect("one realization asked, one job built"))
}

/// Runs of the scenario's `[run]` section for `realizations` of `run.seed`: one discrete system
/// shared by all, the same speed, σ and grid; only the track (phases, jittered lines) differs.
pub fn run_jobs(
    sc: &Scenario,
    ss: &StateSpace,
    realizations: std::ops::Range<u64>,
) -> anyhow::Result<Vec<RunJob>> {
    let spec = sc.track_spec(sc.sigma_mm());
    let speed_mps = sc.run.speed_kmh / 3.6;
    let delays = sc.vehicle.wheelset_delays_m();
    let grid = TimeGrid::new(&GridSpec {
        length_m: sc.track.length_m,
        speed_mps,
        dt_s: sc.run.dt_s,
        ramp_m: sc.track.ramp_m,
        delay_max_m: delays[3],
        settle_s: sc.run.settle_s,
        window_s: sc.run.window_s,
    })?;
    let system = Arc::new(engine::discretize(ss, sc.run.dt_s));
    Ok(realizations
        .map(|r| RunJob {
            system: system.clone(),
            track: Arc::new(track::realization(&spec, sc.run.seed, r)),
            speed_mps,
            delays_m: delays,
            grid,
        })
        .collect())
}

/// Exact stationary RMS of the `[run]` configuration [m/s²], in point order.
pub fn spectral_rms(sc: &Scenario, ss: &StateSpace) -> Vec<f64> {
    let l = track::lines(&sc.track_spec(sc.sigma_mm()));
    engine::spectral::stationary_rms(
        ss,
        &l.omega_rad_m,
        &l.amp_m,
        sc.run.speed_kmh / 3.6,
        &sc.vehicle.wheelset_delays_m(),
    )
}

/// `railfault modes`.
pub fn modes(sc: &Scenario, format: Format) -> anyhow::Result<()> {
    check_model_damping(sc, sc.run.model)?;
    let m = model::assemble(sc.run.model, &sc.vehicle, &sc.damping);
    let modes = model::modes::modes(&m);
    let mut out = String::new();
    match format {
        Format::Table => {
            out += &format!(
                "{}-DOF model: {} modes\n{:>4} {:>10} {:>10} {:>8}  dominant DOFs (kinetic-energy share)\n",
                sc.run.model.label(),
                modes.len(),
                "#",
                "f_n [Hz]",
                "f_d [Hz]",
                "zeta"
            );
            for (i, md) in modes.iter().enumerate() {
                let dom: Vec<String> = md
                    .participation
                    .iter()
                    .take(3)
                    .filter(|(_, s)| *s >= 0.05)
                    .map(|(n, s)| format!("{n} {:.0}%", 100.0 * s))
                    .collect();
                out += &format!(
                    "{:>4} {:>10.3} {:>10.3} {:>8.4}  {}\n",
                    i + 1,
                    md.frequency_hz,
                    md.damped_frequency_hz,
                    md.damping_ratio,
                    dom.join(", ")
                );
            }
        }
        Format::Csv => {
            out += "mode,frequency_hz,damped_frequency_hz,damping_ratio,dominant_dof,share\n";
            for (i, md) in modes.iter().enumerate() {
                let (n, s) = md.participation[0];
                out += &format!(
                    "{},{},{},{},{},{}\n",
                    i + 1,
                    md.frequency_hz,
                    md.damped_frequency_hz,
                    md.damping_ratio,
                    n,
                    s
                );
            }
        }
        Format::Json => {
            let v: Vec<serde_json::Value> = modes
                .iter()
                .map(|md| {
                    serde_json::json!({
                        "frequency_hz": md.frequency_hz,
                        "damped_frequency_hz": md.damped_frequency_hz,
                        "damping_ratio": md.damping_ratio,
                        "dominant": md.participation.iter().take(3)
                            .map(|(n, s)| serde_json::json!({"dof": n, "share": s}))
                            .collect::<Vec<_>>(),
                    })
                })
                .collect();
            out = serde_json::to_string_pretty(&serde_json::json!({
                "model": sc.run.model.label(), "modes": v }))?
                + "\n";
        }
    }
    print_stdout(&out)
}

fn print_stdout(s: &str) -> anyhow::Result<()> {
    let mut o = std::io::stdout().lock();
    match o.write_all(s.as_bytes()).and_then(|_| o.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("writing to stdout"),
    }
}

/// `railfault rms`.
pub fn rms(sc: &Scenario, method: Method, format: Format, b: BackendChoice) -> anyhow::Result<()> {
    let ss = run_state_space(sc)?;
    let names = sc.run.model.point_names();
    let values = match method {
        Method::Spectral => spectral_rms(sc, &ss),
        Method::Time => {
            let mut s = sc.clone();
            s.run.window_s = 0.0;
            let job = single_job(&s, &ss)?;
            let backend = select_backend(b, format == Format::Json || format == Format::Csv)?;
            let out = backend.run(std::slice::from_ref(&job))?;
            out[0].rms()[0].clone()
        }
    };
    let method_name = match method {
        Method::Spectral => "spectral",
        Method::Time => "time",
    };
    let out = match format {
        Format::Table => {
            let mut s = format!(
                "RMS acceleration [m/s²], {}-DOF, σ = {} mm, {} km/h, {} method\n",
                sc.run.model.label(),
                sc.sigma_mm(),
                sc.run.speed_kmh,
                method_name
            );
            for (n, v) in names.iter().zip(&values) {
                s += &format!("{n:>6} {v:>9.4}\n");
            }
            s
        }
        Format::Csv => {
            let mut s = String::from("point,rms_m_s2\n");
            for (n, v) in names.iter().zip(&values) {
                s += &format!("{n},{v}\n");
            }
            s
        }
        Format::Json => {
            let points: serde_json::Map<String, serde_json::Value> = names
                .iter()
                .zip(&values)
                .map(|(n, v)| (n.to_string(), serde_json::json!(v)))
                .collect();
            serde_json::to_string_pretty(&serde_json::json!({
                "points": points,
                "units": "m/s^2",
                "model": sc.run.model.label(),
                "method": method_name,
                "sigma_mm": sc.sigma_mm(),
                "speed_kmh": sc.run.speed_kmh,
                "damping": sc.damping,
            }))? + "\n"
        }
    };
    print_stdout(&out)
}

/// `railfault simulate`: one run's time histories to CSV (and SVG).
pub fn simulate(sc: &Scenario, out: &Path, svg: Option<&Path>) -> anyhow::Result<()> {
    let ss = run_state_space(sc)?;
    let mut s = sc.clone();
    s.run.window_s = 0.0;
    let job = single_job(&s, &ss)?;
    let (res, hist) = engine::reference::simulate(&job, 0, true)?;
    let names = sc.run.model.point_names();
    let mut text = String::from("t_s,eta1_m,eta2_m,eta3_m,eta4_m");
    for n in names {
        text += &format!(",{n}_m_s2");
    }
    text.push('\n');
    for i in 0..hist.t_s.len() {
        use std::fmt::Write as _;
        let e = hist.eta[i];
        let _ = write!(text, "{},{},{},{},{}", hist.t_s[i], e[0], e[1], e[2], e[3]);
        for v in &hist.y[i] {
            let _ = write!(text, ",{v}");
        }
        text.push('\n');
    }
    sweep::store::write_atomic(out, text.as_bytes())?;
    if let Some(p) = svg {
        let chart = crate::report::figures::time_history(sc, &hist, names);
        sweep::store::write_atomic(p, chart.as_bytes())?;
    }
    let rms = res.rms()[0].clone();
    let summary: Vec<String> = names
        .iter()
        .zip(&rms)
        .map(|(n, v)| format!("{n} {v:.4}"))
        .collect();
    eprintln!(
        "wrote {} ({} samples); RMS after the ramp [m/s²]: {}",
        out.display(),
        hist.t_s.len(),
        summary.join(", ")
    );
    Ok(())
}

/// `railfault reproduce`.
pub fn reproduce(sc: &Scenario, out: &Path) -> anyhow::Result<()> {
    crate::report::paper::reproduce(sc, out)?;
    eprintln!("wrote {}", out.join("report.md").display());
    Ok(())
}

fn progress_fn(quiet: bool) -> Box<dyn Fn(u64, u64) + Sync> {
    if quiet || !std::io::stderr().is_terminal() {
        return Box::new(|_, _| {});
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}  {elapsed}",
        )
        .expect("template"),
    );
    Box::new(move |done, total| {
        bar.set_length(total);
        bar.set_position(done);
        if done == total {
            bar.finish();
        }
    })
}

/// `railfault sweep`.
pub fn sweep(
    sc: &Scenario,
    out: &Path,
    b: BackendChoice,
    shard: Shard,
    resume: bool,
    quiet: bool,
) -> anyhow::Result<SweepSummary> {
    check_sweep_model(sc)?;
    let ss = model::assemble(sc.sweep.model, &sc.vehicle, &sc.damping).state_space();
    let vmax_mps = sc.sweep.speed_kmh.upper_bound().min(600.0) / 3.6;
    let max_exc = track::wavenumber(sc.track.wavelength_m[0]) * vmax_mps;
    engine::check_step(sc.run.dt_s, spectral_radius(&ss), max_exc)?;
    let backend = select_backend(b, quiet)?;
    let progress = progress_fn(quiet);
    let t0 = std::time::Instant::now();
    let summary = sweep::run_sweep(
        sc,
        backend.as_ref(),
        &SweepOptions {
            out_dir: out,
            shard,
            resume,
            progress: progress.as_ref(),
        },
    )?;
    if !quiet {
        let rss = peak_rss_mib()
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

/// This process's peak resident set size [MiB] (Linux: VmHWM), if known.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn check_sweep_model(sc: &Scenario) -> anyhow::Result<()> {
    if sc.sweep.model == ModelKind::Dof15 {
        for c in sweep::configurations(sc) {
            let d = c.damping;
            if d.c11 != d.c12 || d.c21 != d.c22 {
                anyhow::bail!(
                    "sweep.model = \"15\" cannot represent the configuration c11 = {}, c12 = {}, \
                     c21 = {}, c22 = {} (one damper pair per wheelset); use sweep.model = \"20\"",
                    d.c11,
                    d.c12,
                    d.c21,
                    d.c22
                );
            }
        }
    }
    Ok(())
}

/// `railfault roc`.
pub fn roc(runs: &Path, out: &Path) -> anyhow::Result<()> {
    let results = crate::report::study::roc_and_figures(runs, out, None)?;
    eprintln!("{results}");
    Ok(())
}

/// `railfault merge`.
pub fn merge(inputs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let s = sweep::merge(inputs, out)?;
    eprintln!(
        "merged {} files: {} rows into {}",
        inputs.len(),
        s.rows,
        s.runs_csv.display()
    );
    Ok(())
}

/// `railfault study`: sweep into OUT/sweep, statistics and report into OUT.
pub fn study(
    sc: &Scenario,
    out: &Path,
    b: BackendChoice,
    resume: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let sweep_dir = out.join("sweep");
    let summary = sweep(sc, &sweep_dir, b, Shard::ALL, resume, quiet)?;
    let sweep_s = t0.elapsed().as_secs_f64();
    let headline = crate::report::study::roc_and_figures(
        &summary.runs_csv,
        out,
        Some(crate::report::study::StudyContext {
            scenario: sc.clone(),
            sweep_seconds: sweep_s,
            runs: summary.runs,
            backend: summary.backend.clone(),
        }),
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

/// `railfault bench`.
pub fn bench(
    sc: &Scenario,
    runs: usize,
    b: BackendChoice,
    out: Option<&Path>,
) -> anyhow::Result<()> {
    let table = crate::report::bench::run(sc, runs, b)?;
    print_stdout(&table)?;
    if let Some(p) = out {
        sweep::store::write_atomic(p, table.as_bytes())?;
    }
    Ok(())
}
