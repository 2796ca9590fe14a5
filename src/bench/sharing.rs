//! The batched engine on runs of many systems: the setup of one system and the per-run cost
//! of sweeps with shared, grouped and per-run systems.

use super::*;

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
pub(super) fn fleet_vehicle(sc: &Scenario, k: usize) -> VehicleParams {
    let mut v = sc.vehicle.clone();
    v.primary_damping *= 1.0 + 1e-3 * k as f64;
    v
}

/// The discrete systems of vehicles `0..count`, built in parallel.
pub(super) fn fleet_systems(
    sc: &Scenario,
    inputs: Inputs,
    count: usize,
) -> Vec<Arc<DiscreteSystem>> {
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
pub(super) fn setup_row(sc: &Scenario, inputs: Inputs, count: usize) -> SetupRow {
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
            Inputs::PerWheel | Inputs::BothBogies if sc.track.cross_level_ratio > 0.0 => {
                sc.track.cross_level_ratio
            }
            Inputs::PerWheel | Inputs::BothBogies => 0.3,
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
                eccentricity: None,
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

pub(super) fn inputs_label(i: Inputs) -> &'static str {
    match i {
        Inputs::Centreline => "m = 4 (centreline)",
        Inputs::PerWheel => "m = 6 (cross-level)",
        Inputs::BothBogies => "m = 8 (cross-level, both bogies)",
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
