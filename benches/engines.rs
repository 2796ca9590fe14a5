//! Per-run time of the CPU engines: 16 full runs (20-DOF, 2 km, 137 km/h, dt = 1/2048 s, 16
//! track realizations). With one system shared by all runs: the f64 reference against the
//! batched engine, with the centreline inputs (m = 4) and the per-wheel ones (m = 6, cross-level
//! ratio 0.3). With a system per run (vehicles with perturbed primary dampers, blocks of several
//! systems): the batched engine, kernel preparation included (the systems are built outside the
//! timing). Throughput is reported per run; a run is ~107,600 system-steps.
//!
//! `cargo bench --bench engines` (about a minute and a half; sample counts are kept at
//! criterion's minimum).

use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use railfault::engine::batched::BatchedBackend;
use railfault::engine::reference::ReferenceBackend;
use railfault::engine::{self, Backend, GridSpec, RunJob, TimeGrid};
use railfault::model::{self, DampingFactors, Inputs, ModelKind, VehicleParams};
use railfault::track::{self, TrackSpec};

const RUNS: usize = 16;

/// The bench runs: `inputs`, one system for all runs or (`own_systems`) one per run.
fn jobs(inputs: Inputs, own_systems: bool) -> Vec<RunJob> {
    let dt_s = 1.0 / 2048.0;
    let speed_mps = 137.0 / 3.6;
    let p = VehicleParams::default();
    let delays_m = p.wheelset_delays_m();
    let system = |k: usize| {
        let mut v = p.clone();
        v.primary_damping *= 1.0 + 1e-3 * k as f64;
        let ss = model::assemble_with(ModelKind::Dof20, &v, &DampingFactors::HEALTHY, inputs)
            .state_space();
        Arc::new(engine::discretize(&ss, dt_s))
    };
    let shared = system(0);
    let spec = TrackSpec {
        cross_level_ratio: if inputs == Inputs::PerWheel { 0.3 } else { 0.0 },
        ..TrackSpec::paper(1.7)
    };
    let grid = TimeGrid::new(&GridSpec {
        length_m: 2000.0,
        speed_mps,
        dt_s,
        ramp_m: spec.ramp_m,
        delay_max_m: delays_m[3],
        settle_s: 2.0,
        window_s: 0.0,
    })
    .expect("a 2 km grid");
    (0..RUNS)
        .map(|r| RunJob {
            system: if own_systems {
                system(r)
            } else {
                shared.clone()
            },
            track: Arc::new(track::realization(&spec, 1, r as u64)),
            speed_mps,
            delays_m,
            grid,
            eccentricity: None,
        })
        .collect()
}

fn engines(c: &mut Criterion) {
    let jobs4 = jobs(Inputs::Centreline, false);
    let mut g = c.benchmark_group("engines_20dof_2km");
    g.throughput(Throughput::Elements(RUNS as u64));
    g.sample_size(10);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(5));
    let batch = BatchedBackend::new();
    println!("batch: {}", batch.describe());
    g.bench_function("batch", |b| {
        b.iter(|| batch.run(&jobs4).expect("batch runs"))
    });
    let own4 = jobs(Inputs::Centreline, true);
    g.bench_function("batch_system_per_run", |b| {
        b.iter(|| batch.run(&own4).expect("batch runs"))
    });
    let jobs6 = jobs(Inputs::PerWheel, false);
    g.bench_function("batch_cross_level", |b| {
        b.iter(|| batch.run(&jobs6).expect("batch runs"))
    });
    let own6 = jobs(Inputs::PerWheel, true);
    g.bench_function("batch_cross_level_system_per_run", |b| {
        b.iter(|| batch.run(&own6).expect("batch runs"))
    });
    g.measurement_time(Duration::from_secs(20));
    println!("reference: {}", ReferenceBackend.describe());
    g.bench_function("reference", |b| {
        b.iter(|| ReferenceBackend.run(&jobs4).expect("reference runs"))
    });
    g.finish();
}

criterion_group!(benches, engines);
criterion_main!(benches);
