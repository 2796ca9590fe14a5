//! Small helpers shared by the integration tests.

use std::sync::Arc;

use railfault::engine::{self, PlanSpec, RunJob, RunPlan};
use railfault::model::{self, DampingFactors, ModelKind, StateSpace, VehicleParams};
use railfault::track::{self, TrackSpec};

/// The default track at σ [mm].
pub fn track_spec(sigma_mm: f64) -> TrackSpec {
    TrackSpec {
        sigma_mm,
        sigma_band_m: [3.0, 25.0],
        wavelength_m: [3.0, 120.0],
        components: 300,
        ramp_m: 50.0,
        jitter: false,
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
    let p = VehicleParams::default();
    let ss = model::assemble(kind, &p, &damping).state_space();
    let dt = 1.0 / 2048.0;
    let speed = 137.0 / 3.6;
    let delays = p.wheelset_delays_m();
    let plan = RunPlan::new(&PlanSpec {
        length_m,
        speed_mps: speed,
        dt_s: dt,
        ramp_m: 50.0,
        delay_max_m: delays[3],
        settle_s: 2.0,
        window_s,
    })
    .unwrap();
    let tr = track::realization(&track_spec(sigma_mm), 11, realization);
    let job = RunJob {
        system: Arc::new(engine::discretize(&ss, dt)),
        track: Arc::new(tr),
        speed_mps: speed,
        delays_m: delays,
        plan,
    };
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
