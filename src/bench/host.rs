//! The host's share of a sweep at GPU rates: what one run costs the CPU besides the kernels,
//! measured stage by stage on one core (a one-thread pool, so the figures are core-time and
//! scale with the cores wherever the stage runs in parallel), and a whole sweep with a backend
//! that returns at once ([`Instant`]) on every core. At a few ×10⁴ runs/s a stage that costs
//! c core-µs a run binds a host of k cores at k·10⁶/c runs/s.
//!
//! Must not: print (the command prints the table).

use super::*;
use crate::engine::{EngineError, TimeGrid};
use crate::gpu::schedule::{KernelLayout, Schedule};
use crate::gpu::{layout, modal};
use crate::runs_csv::{CovarianceRow, RunRow};

/// Cores of the host the table extrapolates to (a GPU machine's).
pub const HOST_CORES: usize = 16;
/// The rate the host must sustain on [`HOST_CORES`] cores (runs/s).
pub const TARGET_RUNS_PER_S: f64 = 5e4;

/// One stage of the host's work.
#[derive(Debug, Clone)]
pub struct HostStage {
    pub name: &'static str,
    /// Core-µs per run (per system for the system setup, which a fleet pays per run).
    pub core_us: f64,
    /// Whether the stage runs over the cores (else it binds at 10⁶ / `core_us` runs/s).
    pub parallel: bool,
    pub note: &'static str,
}

impl HostStage {
    /// Runs/s this stage sustains on `cores` cores.
    pub fn runs_per_s(&self, cores: usize) -> f64 {
        let k = if self.parallel { cores as f64 } else { 1.0 };
        k * 1e6 / self.core_us
    }
}

/// What [`host_share`] measured.
#[derive(Debug, Clone)]
pub struct HostShare {
    pub runs: usize,
    pub threads: usize,
    pub points: usize,
    pub windows: usize,
    pub steps: usize,
    pub stages: Vec<HostStage>,
    /// A whole sweep of `sweep_runs` runs with `Instant` (the instant backend) on all threads: wall µs per run with
    /// the covariance (covariance.csv, the feature columns) and with mean squares only.
    pub sweep_runs: u64,
    pub sweep_us: (f64, f64),
}

/// A backend that returns at once: every window's mean squares 1e-2 (m/s²)² and a covariance
/// of correlation 0.5, the shapes a GPU's would have; for timing the host around it.
pub struct Instant {
    pub covariance: bool,
}

impl Backend for Instant {
    fn describe(&self) -> String {
        "instant (no integration: the host's share alone)".into()
    }
    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        Ok(jobs.iter().map(|j| self.output(j)).collect())
    }
    fn batch_hint(&self) -> usize {
        4096
    }
    fn covariance(&self) -> bool {
        self.covariance
    }
}

impl Instant {
    fn output(&self, job: &RunJob) -> RunOutput {
        let p = job.system.n_outputs();
        let ms = vec![1e-2; p];
        let cov: Vec<f64> = crate::engine::pairs(p)
            .map(|(i, j)| if i == j { 1e-2 } else { 5e-3 })
            .collect();
        RunOutput {
            mean_square: vec![ms; job.grid.n_windows],
            covariance: self.covariance.then(|| vec![cov; job.grid.n_windows]),
            band_covariance: Vec::new(),
        }
    }
}

/// Best of three passes of `f`, seconds.
fn best_of(mut f: impl FnMut()) -> f64 {
    (0..3)
        .map(|_| {
            let t0 = std::time::Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Measures the host's stages on `runs` runs of the scenario's configuration (20-DOF, per-wheel
/// inputs with cross-level, a track per run, 20 s windows as a sweep has them) and a sweep of
/// about `runs` runs with `Instant`.
pub fn host_share(sc: &Scenario, runs: usize) -> anyhow::Result<HostShare> {
    let runs = runs.max(8);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let inputs = if sc.run.model == ModelKind::Dof20 {
        Inputs::PerWheel
    } else {
        Inputs::Centreline
    };
    let mut spec = sc.track_spec(sc.sigma_mm());
    spec.cross_level_ratio = if inputs == Inputs::PerWheel {
        0.35
    } else {
        0.0
    };
    let speed_mps = sc.run.speed_kmh / 3.6;
    let delays = sc.vehicle.wheelset_delays_m();
    let grid: TimeGrid = crate::jobs::grid(sc, speed_mps, &delays, 20.0)?;
    let n_sys = runs.min(64);
    let mut stages = Vec::new();

    let mut tracks = Vec::new();
    let t = one.install(|| {
        best_of(|| {
            tracks = (0..runs as u64)
                .map(|r| Arc::new(track::realization(&spec, sc.run.seed, r)))
                .collect();
        })
    });
    stages.push(HostStage {
        name: "track realization (the lines' draws)",
        core_us: 1e6 * t / runs as f64,
        parallel: true,
        note: "per run (a track per run); the sweep draws them in parallel",
    });

    let mut systems = Vec::new();
    let t = one.install(|| best_of(|| systems = fleet_systems(sc, inputs, n_sys)));
    stages.push(HostStage {
        name: "system assembly + discretisation",
        core_us: 1e6 * t / n_sys as f64,
        parallel: true,
        note: "per system: a fleet sweep with a system per run pays it per run, R runs per \
               system 1/R of it",
    });
    let t = one.install(|| {
        best_of(|| {
            for s in &systems {
                let f = modal::modal_form(s).expect("the bench's systems pass the modal gate");
                let pairs = layout::output_pairs(s, true);
                std::hint::black_box(layout::pack_modal(&f, s, pairs).expect("packs"));
            }
        })
    });
    stages.push(HostStage {
        name: "GPU system setup (modal transform + packing)",
        core_us: 1e6 * t / n_sys as f64,
        parallel: true,
        note: "per system, as above; the batch plan runs it over the cores",
    });

    let jobs: Vec<RunJob> = tracks
        .iter()
        .map(|tr| RunJob {
            system: systems[0].clone(),
            track: tr.clone(),
            speed_mps,
            delays_m: delays,
            grid,
            eccentricity: None,
        })
        .collect();
    let t = one.install(|| {
        best_of(|| {
            for j in &jobs {
                std::hint::black_box(layout::pack_track_input_with(
                    &j.track,
                    j.speed_mps,
                    j.system.dt_s,
                    j.delays_m,
                    true,
                ));
            }
        })
    });
    let pack_us = 1e6 * t / runs as f64;
    stages.push(HostStage {
        name: "track packing (lines to u32 phases and amplitudes)",
        core_us: pack_us,
        parallel: true,
        note: "per run; once per track input, over the cores (it was twice, on one core)",
    });
    let kl = KernelLayout {
        step_wg: 64,
        fleet: Some((8, 64)),
        loop_budget: false,
        chunk_steps: None,
        force_dense: false,
        covariance: true,
    };
    let mut plan = None;
    let t = one.install(|| {
        best_of(|| plan = Some(Schedule::with_layout(&jobs, 0, &kl, 65_535).expect("plans")))
    });
    stages.push(HostStage {
        name: "batch plan, less the packing (grouping, slots, dispatches)",
        core_us: (1e6 * t / runs as f64 - pack_us).max(0.0),
        parallel: false,
        note: "per run, one system shared; serial",
    });
    let plan = plan.expect("planned");
    let (sums, status) = fake_readback(&plan);
    let t = one.install(|| {
        best_of(|| {
            std::hint::black_box(
                crate::gpu::readback::collect_outputs(&jobs, 0, &plan, &sums, &status)
                    .expect("converts"),
            );
        })
    });
    stages.push(HostStage {
        name: "readback conversion (Kahan pairs to mean squares, covariance to the points)",
        core_us: 1e6 * t / runs as f64,
        parallel: true,
        note: "per run, over the cores",
    });

    let p = systems[0].n_outputs();
    let windows = grid.n_windows;
    let row = RunRow {
        config: 3,
        realization: 12_345,
        vehicle: 17,
        window: 1,
        damping: [1.0, 0.5, 1.0, 1.0],
        rear: [1.0; 4],
        direction: crate::model::Direction::Forward,
        sigma_mm: 1.553_217_8,
        speed_kmh: 137.123_456,
        payload_kg: 3_210.5,
        rms: (0..p).map(|q| 0.123_456_789 * (q + 1) as f64).collect(),
    };
    let cov = CovarianceRow {
        config: 3,
        realization: 12_345,
        vehicle: 17,
        window: 1,
        cov: (0..crate::engine::pair_count(p))
            .map(|k| 1.234_567e-3 * (k + 1) as f64)
            .collect(),
    };
    let reps = runs * windows;
    let mut buf = String::new();
    let t = best_of(|| {
        buf.clear();
        for _ in 0..reps {
            row.write_to(&mut buf);
        }
    });
    stages.push(HostStage {
        name: "runs.csv row formatting (points)",
        core_us: 1e6 * t / runs as f64,
        parallel: true,
        note: "per run (its windows' rows); the sweep formats a batch's runs in parallel",
    });
    let t = best_of(|| {
        buf.clear();
        for _ in 0..reps {
            cov.write_to(&mut buf);
        }
    });
    stages.push(HostStage {
        name: "covariance.csv row formatting",
        core_us: 1e6 * t / runs as f64,
        parallel: true,
        note: "per run (its windows' rows), in parallel as above",
    });

    // A whole sweep at infinite GPU speed, every core: configurations × realizations ≈ runs.
    let tmp = std::env::temp_dir().join(format!("railfault-host-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let mut ssc = sc.clone();
    ssc.sweep.realizations = runs.div_ceil(9).max(1);
    ssc.sweep.window_s = 20.0;
    let mut sweep_us = (0.0, 0.0);
    let mut sweep_runs = 0;
    for (k, covariance) in [true, false].into_iter().enumerate() {
        let dir = tmp.join(format!("s{k}"));
        let t0 = std::time::Instant::now();
        let s = crate::sweep::run_sweep(
            &ssc,
            &Instant { covariance },
            &crate::sweep::SweepOptions {
                out_dir: &dir,
                shard: crate::sweep::Shard::ALL,
                resume: false,
                progress: &|_, _| {},
                inputs: &[],
            },
        )?;
        let us = 1e6 * t0.elapsed().as_secs_f64() / s.runs as f64;
        sweep_runs = s.runs;
        if covariance {
            sweep_us.0 = us;
        } else {
            sweep_us.1 = us;
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(HostShare {
        runs,
        threads: rayon::current_num_threads(),
        points: p,
        windows,
        steps: grid.n_steps,
        stages,
        sweep_runs,
        sweep_us,
    })
}

/// Sums and status as a finished batch reads them back: every window's sums 1.0, no
/// compensation, every run's steps done.
fn fake_readback(plan: &Schedule) -> (Vec<u32>, Vec<u32>) {
    let mut sums = vec![0u32; 4 * plan.sums_len as usize];
    for (k, v) in sums.iter_mut().enumerate() {
        // vec4 pairs (sum, compensation) alternate.
        if (k / 4) % 2 == 0 {
            *v = 1.0f32.to_bits();
        }
    }
    let mut status = vec![0u32; 2 * plan.slots()];
    for (s, r) in plan.runs.iter().enumerate() {
        status[2 * s] = r.eval_end;
    }
    (sums, status)
}

/// The markdown of [`host_share`]'s measurements.
pub fn render_host_share(h: &HostShare) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "## The host's share at GPU rates\n");
    let _ = writeln!(
        s,
        "Machine: {} ({} threads). Per run: {}-point system, {} windows of 20 s, {} steps; a \
         track per run with cross-level. Stages on one core (a one-thread pool: core-µs), best \
         of 3; a stage that runs over the cores binds a {HOST_CORES}-core host at \
         {HOST_CORES}·10⁶ / core-µs runs/s, a serial one at 10⁶ / core-µs. The GPU rate at \
         which a stage binds is that rate × {} steps. Target: {:.0e} runs/s on \
         {HOST_CORES} cores.\n",
        super::render::cpu_model(),
        h.threads,
        h.points,
        h.windows,
        h.steps,
        h.steps,
        TARGET_RUNS_PER_S,
    );
    let _ = writeln!(
        s,
        "| stage | core-µs per run | over the cores | binds {HOST_CORES} cores at (runs/s) | \
         = GPU system-steps/s | under the target? | note |"
    );
    let _ = writeln!(s, "|---|---:|:-:|---:|---:|:-:|---|");
    for st in &h.stages {
        let r = st.runs_per_s(HOST_CORES);
        let _ = writeln!(
            s,
            "| {} | {:.1} | {} | {:.2e} | {:.2e} | {} | {} |",
            st.name,
            st.core_us,
            if st.parallel { "yes" } else { "no" },
            r,
            r * h.steps as f64,
            if r < TARGET_RUNS_PER_S {
                "**binds**"
            } else {
                "no"
            },
            st.note
        );
    }
    let _ = writeln!(s);
    let k = HOST_CORES as f64 / h.threads as f64;
    for (what, us) in [
        (
            "with the covariance (covariance.csv, features)",
            h.sweep_us.0,
        ),
        ("mean squares only", h.sweep_us.1),
    ] {
        let _ = writeln!(
            s,
            "- A whole sweep with a backend that returns at once, {what}: {} runs, {us:.1} µs \
             wall per run on {} threads ({:.2e} runs/s here; ×{k:.0} cores if it all scaled: \
             {:.2e} runs/s).",
            h.sweep_runs,
            h.threads,
            1e6 / us,
            k * 1e6 / us
        );
    }
    s
}
