//! What the window covariance and the appended points cost per run, on each CPU engine: 16 full
//! runs (20-DOF with per-wheel inputs, m = 6, as the default study; 2 km at 137 km/h, dt =
//! 1/2048 s), one shared system; best of 5 interleaved trials, one thread, so the machine's other
//! load disturbs the comparison as little as it can.
//!
//! Rows: the paper's 8 points (mean squares only: what the engines did before), 14 points
//! mean squares only, 14 points with the covariance (105 pairs). The mean squares are the same
//! bits in every row that has them; the time is all that differs.
//!
//! `cargo bench --bench covariance` (about a minute).

use std::sync::Arc;
use std::time::Instant;

use railfault::engine::batched::BatchedBackend;
use railfault::engine::{self, reference, Backend, DiscreteSystem, GridSpec, RunJob, TimeGrid};
use railfault::model::{self, DampingFactors, Inputs, ModelKind, VehicleParams};
use railfault::track::{self, TrackSpec};

const RUNS: usize = 16;
const TRIALS: usize = 5;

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
    let all = Arc::new(engine::discretize(&ss, 1.0 / 2048.0));
    let mut paper = (*all).clone();
    let n8 = ModelKind::Dof20.front_bogie_points();
    paper.c = paper.c.rows(0, n8).into_owned();
    paper.d = paper.d.rows(0, n8).into_owned();
    let paper = Arc::new(paper);
    let (j8, j14) = (jobs(&paper), jobs(&all));

    let batched = |cov: bool| BatchedBackend::new().with_threads(1).with_covariance(cov);
    type Case<'a> = (&'a str, Box<dyn Fn() + 'a>);
    let cases: Vec<Case> = vec![
        (
            "batched, 8 points, mean squares",
            Box::new(|| {
                batched(false).run(&j8).unwrap();
            }),
        ),
        (
            "batched, 14 points, mean squares",
            Box::new(|| {
                batched(false).run(&j14).unwrap();
            }),
        ),
        (
            "batched, 14 points, covariance",
            Box::new(|| {
                batched(true).run(&j14).unwrap();
            }),
        ),
        (
            "reference, 8 points, mean squares",
            Box::new(|| {
                for (i, j) in j8.iter().enumerate() {
                    reference::simulate_mean_squares(j, i).unwrap();
                }
            }),
        ),
        (
            "reference, 14 points, mean squares",
            Box::new(|| {
                for (i, j) in j14.iter().enumerate() {
                    reference::simulate_mean_squares(j, i).unwrap();
                }
            }),
        ),
        (
            "reference, 14 points, covariance",
            Box::new(|| {
                for (i, j) in j14.iter().enumerate() {
                    reference::simulate(j, i).unwrap();
                }
            }),
        ),
    ];
    let mut best = vec![f64::INFINITY; cases.len()];
    for _ in 0..TRIALS {
        for (k, (_, f)) in cases.iter().enumerate() {
            let t0 = Instant::now();
            f();
            best[k] = best[k].min(t0.elapsed().as_secs_f64());
        }
    }
    println!(
        "| engine, outputs, accumulation | ms per run (1 thread) | × the 8-point mean squares |"
    );
    println!("|---|---:|---:|");
    for (k, (name, _)) in cases.iter().enumerate() {
        let base = if k < 3 { best[0] } else { best[3] };
        println!(
            "| {name} | {:.2} | {:.2} |",
            1e3 * best[k] / RUNS as f64,
            best[k] / base
        );
    }
}
