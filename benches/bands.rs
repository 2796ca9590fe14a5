//! What the band-pass filters of the built-in 20-DOF band family cost per run, on each CPU
//! engine: 16 full runs (20-DOF with per-wheel inputs, m = 6, as the default study; 2 km at
//! 137 km/h, dt = 1/2048 s, 20 s windows), one shared system; best of 5 interleaved trials (3 for
//! the reference engine), one thread. The GPU engine has no filters yet (it leaves the band
//! features out), so it has no row.
//!
//! Rows: each engine with the window covariance (what a sweep runs without band features), then
//! with the band sets the built-in features need (`sweep::features::FeaturePlan`: one set, 4–9
//! Hz, the front bogie's 8 points, 36 pairs). The covariance is the same bits in both rows; the
//! time is all that differs.
//!
//! `cargo bench --bench bands` (about a minute).

use std::sync::Arc;
use std::time::Instant;

use railfault::engine::band::BandSet;
use railfault::engine::batched::BatchedBackend;
use railfault::engine::{self, reference, Backend, DiscreteSystem, GridSpec, RunJob, TimeGrid};
use railfault::model::{self, DampingFactors, Inputs, ModelKind, VehicleParams};
use railfault::scenario::features;
use railfault::sweep::features::FeaturePlan;
use railfault::track::{self, TrackSpec};

const RUNS: usize = 16;

fn jobs(system: &Arc<DiscreteSystem>) -> Vec<RunJob> {
    let p = VehicleParams::default();
    let speed_mps = 137.0 / 3.6;
    let spec = TrackSpec {
        jitter: true,
        cross_level_ratio: 0.275,
        ..TrackSpec::paper(1.6)
    };
    let grid = TimeGrid::new(&GridSpec {
        length_m: 2000.0,
        speed_mps,
        dt_s: system.dt_s,
        ramp_m: spec.ramp_m,
        delay_max_m: p.wheelset_delays_m()[3],
        settle_s: 2.0,
        window_s: 20.0,
    })
    .expect("a 2 km grid");
    (0..RUNS)
        .map(|r| RunJob {
            system: system.clone(),
            track: Arc::new(track::realization(&spec, 1, r as u64)),
            speed_mps,
            delays_m: p.wheelset_delays_m(),
            grid,
            eccentricity: None,
        })
        .collect()
}

fn main() {
    let p = VehicleParams {
        secondary_lateral_base: 2.0,
        ..VehicleParams::default()
    };
    let ss = model::assemble_with(
        ModelKind::Dof20,
        &p,
        &DampingFactors::HEALTHY,
        Inputs::PerWheel,
    )
    .state_space();
    let dt = 1.0 / 2048.0;
    let sys = Arc::new(engine::discretize(&ss, dt));
    let j = jobs(&sys);
    let plan = FeaturePlan::new(
        features::builtin(ModelKind::Dof20, None).expect("built-ins resolve"),
        dt,
    );
    let bands: Vec<BandSet> = plan.bands().to_vec();
    let pairs: usize = bands
        .iter()
        .map(|b| engine::pair_count(b.points.len()))
        .sum();
    let batched = BatchedBackend::new().with_threads(1);
    type Case<'a> = (&'a str, usize, Box<dyn Fn() + 'a>);
    let cases: Vec<Case> = vec![
        (
            "batched, covariance",
            15,
            Box::new(|| {
                batched.run(&j).unwrap();
            }),
        ),
        (
            "batched, covariance + built-in band sets",
            15,
            Box::new(|| {
                batched.run_bands(&j, &bands).unwrap();
            }),
        ),
        (
            "reference, covariance",
            3,
            Box::new(|| {
                for (i, x) in j.iter().enumerate() {
                    reference::simulate(x, i, false).unwrap();
                }
            }),
        ),
        (
            "reference, covariance + built-in band sets",
            3,
            Box::new(|| {
                for (i, x) in j.iter().enumerate() {
                    reference::simulate_bands(x, i, &bands).unwrap();
                }
            }),
        ),
    ];
    let mut best = vec![f64::INFINITY; cases.len()];
    for trial in 0..15 {
        for (k, (_, trials, f)) in cases.iter().enumerate() {
            if trial < *trials {
                let t0 = Instant::now();
                f();
                best[k] = best[k].min(t0.elapsed().as_secs_f64());
            }
        }
    }
    println!(
        "built-in band sets: {} ({} points, {pairs} pairs)",
        bands.len(),
        bands.iter().map(|b| b.points.len()).sum::<usize>()
    );
    println!("| engine, accumulation | ms per run (1 thread) | × without bands |");
    println!("|---|---:|---:|");
    for (k, (name, _, _)) in cases.iter().enumerate() {
        let base = best[k / 2 * 2];
        println!(
            "| {name} | {:.2} | {:.3} |",
            1e3 * best[k] / RUNS as f64,
            best[k] / base
        );
    }
}
