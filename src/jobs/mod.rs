//! Scenario → state spaces, discrete systems, time grids and runs, in one place.
//!
//! Owns: the checks a model and step must pass before anything is integrated, the time grid of
//! a run ([`grid`]), the runs of the scenario's `[run]` section ([`run_jobs`], [`single_job`],
//! its exact [`spectral_rms`]) and, in [`plan`], the sweep's Monte Carlo plan (configurations ×
//! realizations, each realization's draws) and the runs built from it ([`plan::SweepJobs`]).
//! Every command that integrates anything builds its runs here.
//!
//! Must not: print, touch files, or know which engine runs the jobs.

pub mod calibration;
pub mod fleet;
pub mod plan;

use std::sync::Arc;

use crate::engine::{self, EngineError, GridSpec, RunJob, TimeGrid};
use crate::model::{self, modes::spectral_radius, ModelKind, StateSpace};
use crate::remedy::{Refusal, Remedy};
use crate::scenario::Scenario;
use crate::track;

pub use plan::{
    configurations, direction_of, draw, run_index, run_parts, section_draw, Config, Draw,
    PlannedRun, SectionDraw, SweepJobs, RUN_ORDER,
};

/// The time grid of one run of `sc` at `speed_mps` for a vehicle with wheelset `delays_m`,
/// cut into windows of `window_s` (0: one window over the whole evaluation interval).
pub fn grid(
    sc: &Scenario,
    speed_mps: f64,
    delays_m: &[f64; 4],
    window_s: f64,
) -> Result<TimeGrid, EngineError> {
    TimeGrid::new(&GridSpec {
        length_m: sc.track.length_m,
        speed_mps,
        dt_s: sc.run.dt_s,
        ramp_m: sc.track.ramp_m,
        delay_max_m: delays_m.iter().fold(0.0, |a, &d| a.max(d)),
        settle_s: sc.run.settle_s,
        window_s,
    })
}

/// Refuses a 15-DOF model with unequal dampers on one wheelset, and a 15- or 20-DOF model with a
/// rear-bogie damper off c_b (they cannot represent them).
fn check_model_damping(sc: &Scenario, kind: ModelKind) -> anyhow::Result<()> {
    let d = &sc.damping;
    if kind != ModelKind::Dof25 && d.rear_differs() {
        anyhow::bail!(Refusal::new(
            format!(
                "the {}-DOF model has one rear-bogie damping factor: damping c31 = {}, c32 = {}, \
                 c41 = {}, c42 = {} needs every rear damper at 1",
                kind.label(),
                d.c31,
                d.c32,
                d.c41,
                d.c42
            ),
            Remedy::Model(25),
        ));
    }
    if kind == ModelKind::Dof15 && (d.c11 != d.c12 || d.c21 != d.c22) {
        anyhow::bail!(Refusal::new(
            format!(
                "the 15-DOF model has one damper pair per wheelset: damping c11 = {}, c12 = {}, \
                 c21 = {}, c22 = {} needs c11 = c12 and c21 = c22",
                d.c11, d.c12, d.c21, d.c22
            ),
            Remedy::Model(20),
        ));
    }
    Ok(())
}

/// The model of the scenario's `[run]` section, refused when its damping cannot be represented.
pub fn run_model(sc: &Scenario) -> anyhow::Result<model::Model> {
    check_model_damping(sc, sc.run.model)?;
    Ok(model::assemble_with(
        sc.run.model,
        &sc.vehicle,
        &sc.damping,
        sc.inputs(),
    ))
}

/// The state space of the scenario's `[run]` model and damping, with the step checked.
pub fn run_state_space(sc: &Scenario) -> anyhow::Result<StateSpace> {
    let ss = run_model(sc)?.state_space();
    let eccentric = sc.run.wheel_eccentricity_mm > 0.0;
    let max_exc = max_excitation_rad_s(sc, sc.run.speed_kmh / 3.6, eccentric);
    engine::check_step(sc.run.dt_s, spectral_radius(&ss), max_exc)?;
    Ok(ss)
}

/// The fastest excitation at `speed_mps` (rad/s): the track's shortest wavelength and, with
/// `eccentric` wheels, their rotation V/R (a 920 mm wheel turns 4 % faster than a 3 m
/// wavelength passes).
fn max_excitation_rad_s(sc: &Scenario, speed_mps: f64, eccentric: bool) -> f64 {
    let track = track::wavenumber(sc.track.wavelength_m[0]);
    let wheel = if eccentric {
        2.0 / sc.vehicle.wheel_diameter_m
    } else {
        0.0
    };
    track.max(wheel) * speed_mps
}

/// Checks that the sweep's model can represent every configuration and that the step resolves
/// the model and the fastest excitation at the highest speed the sweep can draw.
pub fn check_sweep(sc: &Scenario) -> anyhow::Result<()> {
    if sc.sweep.model == ModelKind::Dof15 {
        for c in configurations(sc) {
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
    let ss =
        model::assemble_with(sc.sweep.model, &sc.vehicle, &sc.damping, sc.inputs()).state_space();
    let vmax_mps = sc.sweep.speed_kmh.upper_bound().min(600.0) / 3.6;
    let max_exc = max_excitation_rad_s(sc, vmax_mps, sc.fleet_eccentric());
    engine::check_step(sc.run.dt_s, spectral_radius(&ss), max_exc)?;
    Ok(())
}

/// One run of the scenario's `[run]` section (realization `run.realization` of `run.seed`).
pub fn single_job(sc: &Scenario, ss: &StateSpace) -> anyhow::Result<RunJob> {
    let r = sc.run.realization;
    let mut jobs = run_jobs(sc, ss, r..r + 1)?;
    Ok(jobs.pop().expect("one realization asked, one job built"))
}

/// Runs of the scenario's `[run]` section for `realizations` of `run.seed`: one discrete system
/// shared by all, the same speed, σ and grid; only the track (phases, jittered lines) and the
/// wheels' eccentricity phases differ.
pub fn run_jobs(
    sc: &Scenario,
    ss: &StateSpace,
    realizations: std::ops::Range<u64>,
) -> anyhow::Result<Vec<RunJob>> {
    let spec = sc.track_spec(sc.sigma_mm());
    let speed_mps = sc.run.speed_kmh / 3.6;
    let delays = sc.vehicle.delays_m(sc.run.direction);
    let grid = grid(sc, speed_mps, &delays, sc.run.window_s)?;
    let system = Arc::new(engine::discretize(ss, sc.run.dt_s));
    Ok(realizations
        .map(|r| RunJob {
            system: system.clone(),
            track: Arc::new(track::realization(&spec, sc.run.seed, r)),
            speed_mps,
            delays_m: delays,
            grid,
            eccentricity: run_eccentricity(sc, r),
        })
        .collect())
}

/// The wheels' eccentricity of realization `r` of the `[run]` section (`run.wheel_eccentricity_mm`
/// and `_offset`, phases from (run.seed, r)); `None` for round wheels.
pub fn run_eccentricity(sc: &Scenario, r: u64) -> Option<engine::Eccentricity> {
    fleet::eccentricity(
        sc.run.wheel_eccentricity_mm,
        sc.run.wheel_eccentricity_offset,
        sc.vehicle.wheel_diameter_m,
        sc.run.seed,
        r,
    )
}

/// Exact stationary RMS of the `[run]` configuration (m/s²), in point order.
pub fn spectral_rms(sc: &Scenario, ss: &StateSpace) -> Vec<f64> {
    let spec = sc.track_spec(sc.sigma_mm());
    spectral_mean_square(
        ss,
        &spec,
        run_eccentricity(sc, sc.run.realization).as_ref(),
        sc.run.speed_kmh / 3.6,
        &sc.vehicle.delays_m(sc.run.direction),
    )
    .into_iter()
    .map(f64::sqrt)
    .collect()
}

/// Exact stationary mean square of every point ((m/s²)²) on the track of `spec` with the
/// wheels' eccentricity `ecc`: the centreline, the cross-level and a rough rail's extra
/// process, each at its nominal lines, and the eccentricity's harmonics — the expectation of a
/// window's mean square over phases (and Rayleigh amplitudes); the eccentricity's phases do
/// not enter it.
pub fn spectral_mean_square(
    ss: &StateSpace,
    spec: &track::TrackSpec,
    ecc: Option<&engine::Eccentricity>,
    speed_mps: f64,
    delays_m: &[f64; 4],
) -> Vec<f64> {
    let l = track::lines(spec);
    let h = track::cross_lines(spec);
    let mut ms = engine::spectral::stationary_mean_square(
        ss,
        (&l.omega_rad_m, &l.amp_m),
        h.as_ref().map(|h| (&h.omega_rad_m[..], &h.amp_m[..])),
        speed_mps,
        delays_m,
    );
    if let Some((rail, e)) = track::rough_rail_lines(spec) {
        let extra = engine::spectral::rough_rail_mean_square(
            ss,
            rail,
            (&e.omega_rad_m, &e.amp_m),
            speed_mps,
            delays_m,
        );
        for (m, x) in ms.iter_mut().zip(extra) {
            *m += x;
        }
    }
    if let Some(e) = ecc {
        let extra = engine::spectral::eccentricity_mean_square(ss, e, speed_mps);
        for (m, x) in ms.iter_mut().zip(extra) {
            *m += x;
        }
    }
    ms
}
