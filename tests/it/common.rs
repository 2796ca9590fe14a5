//! Small helpers shared by the integration tests.

use std::sync::Arc;

use railfault::engine::{self, GridSpec, RunJob, TimeGrid};
use railfault::model::{self, DampingFactors, ModelKind, StateSpace, VehicleParams};
use railfault::track::{self, TrackSpec};

/// The default track at σ (mm).
pub fn track_spec(sigma_mm: f64) -> TrackSpec {
    TrackSpec::paper(sigma_mm)
}

/// The default step of the tests (s).
pub const DT_S: f64 = 1.0 / 2048.0;

/// The discrete system of `kind` with damping factors `damping` (c11, c12, c21, c22) at `DT_S`.
pub fn system(kind: ModelKind, damping: [f64; 4]) -> Arc<engine::DiscreteSystem> {
    let p = VehicleParams::default();
    let ss = model::assemble(kind, &p, &DampingFactors::from_array(damping)).state_space();
    Arc::new(engine::discretize(&ss, DT_S))
}

/// The 20-DOF state space with per-wheel inputs (m = 6) of vehicle `p` with damping factors
/// `damping`, and its discrete system at `DT_S`.
pub fn per_wheel(
    p: &VehicleParams,
    damping: [f64; 4],
) -> (StateSpace, Arc<engine::DiscreteSystem>) {
    let ss = model::assemble_with(
        ModelKind::Dof20,
        p,
        &DampingFactors::from_array(damping),
        model::Inputs::PerWheel,
    )
    .state_space();
    let sys = Arc::new(engine::discretize(&ss, DT_S));
    (ss, sys)
}

/// Composite Simpson's rule for `f` over [a, b] with `n` (even) panels.
pub fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// A run of `sys` on `track` over `length_m` at `speed_kmh` (settling 2 s, windows of
/// `window_s`, 0 = one window), with the default wheelset delays.
pub fn job(
    sys: &Arc<engine::DiscreteSystem>,
    track: &Arc<track::Realization>,
    speed_kmh: f64,
    length_m: f64,
    window_s: f64,
) -> RunJob {
    let delays = VehicleParams::default().wheelset_delays_m();
    let speed_mps = speed_kmh / 3.6;
    let grid = TimeGrid::new(&GridSpec {
        length_m,
        speed_mps,
        dt_s: sys.dt_s,
        ramp_m: track.ramp_m,
        delay_max_m: delays[3],
        settle_s: 2.0,
        window_s,
    })
    .unwrap();
    RunJob {
        system: sys.clone(),
        track: track.clone(),
        speed_mps,
        delays_m: delays,
        grid,
        eccentricity: None,
    }
}

/// A full-length run (2 km at 137 km/h, dt = 1/2048 s unless changed).
pub struct Case {
    pub ss: StateSpace,
    pub job: RunJob,
}

pub fn case(
    kind: ModelKind,
    damping: DampingFactors,
    sigma_mm: f64,
    realization: u64,
    length_m: f64,
    window_s: f64,
) -> Case {
    let ss = model::assemble(kind, &VehicleParams::default(), &damping).state_space();
    let sys = Arc::new(engine::discretize(&ss, DT_S));
    let tr = Arc::new(track::realization(&track_spec(sigma_mm), 11, realization));
    let job = job(&sys, &tr, 137.0, length_m, window_s);
    Case { ss, job }
}

/// |a/b − 1| ≤ rtol, with a message that shows both numbers.
#[track_caller]
pub fn assert_rel(a: f64, b: f64, rtol: f64, what: &str) {
    let rel = (a / b - 1.0).abs();
    assert!(
        rel <= rtol,
        "{what}: {a} vs {b} (relative {rel:.3e} > {rtol:.1e})"
    );
}

/// A test whose facility (a GPU, a Slurm cluster) `what` is missing here: says why on stderr,
/// past the test harness's output capture so that the skip shows in the run's log, and returns
/// `None` for the test to return early, unless `require_var`=1 (as `.ci/run` sets), which makes
/// the missing facility a failure.
pub fn skip<T>(require_var: &str, what: &str, why: &str) -> Option<T> {
    use std::io::Write;
    if std::env::var(require_var).is_ok_and(|v| v == "1") {
        panic!("{require_var}=1 but {what} is unavailable: {why}");
    }
    // Straight to the process's stderr (libtest captures eprintln! of a passing test), with
    // the test's name: it passes having checked nothing, and that must be seen.
    let test = std::thread::current()
        .name()
        .unwrap_or("a test")
        .to_string();
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test}: {what} is unavailable ({require_var}=1 makes this a failure): {why}"
    );
    None
}
