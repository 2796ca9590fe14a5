//! What the band-pass filters of the built-in 20-DOF band family cost per run, on each engine:
//! 16 full runs (20-DOF with per-wheel inputs, m = 6, as the default study; 2 km at 137 km/h,
//! dt = 1/2048 s, 20 s windows), one shared system; best of 5 interleaved trials (3 for the
//! reference engine), one thread.
//!
//! Rows: each engine with the window covariance (what a sweep runs without band features), then
//! with the band sets the built-in features need (`sweep::features::FeaturePlan`: one set, 4–9
//! Hz, the front bogie's 8 points, 36 pairs). The covariance is the same bits in both rows; the
//! time is all that differs.
//!
//! Then, where a Vulkan device opens (a software one with RAILFAULT_ALLOW_SOFTWARE_GPU=1, the
//! adapter named), the GPU engine's two step kernels the same way: the device's time on the
//! dispatches alone (`GpuContext::kernel_seconds`) and end to end, best of 5 interleaved trials
//! (the dense kernel 4 runs to a workgroup, so that a software adapter spreads them over cores),
//! with the worst relative band RMS difference from the batched CPU engine over the first 4 runs
//! (every point of the set and the two left-minus-right differences, every window).
//!
//! `cargo bench --bench bands` (about a minute for the CPU rows); `cargo bench --bench bands --
//! gpu` for the GPU rows alone.

use std::sync::Arc;
use std::time::Instant;

use railfault::engine::band::BandSet;
use railfault::engine::batched::BatchedBackend;
use railfault::engine::RunOutput;
use railfault::engine::{self, reference, Backend, DiscreteSystem, GridSpec, RunJob, TimeGrid};
use railfault::gpu::{GpuContext, GpuOptions};
use railfault::model::{self, DampingFactors, Inputs, ModelKind, VehicleParams};
use railfault::scenario::features;
use railfault::sweep::features::FeaturePlan;
use railfault::track::{self, TrackSpec};

const RUNS: usize = 16;
/// Trials of each GPU case (with and without bands alternating first).
const GPU_TRIALS: usize = 5;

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
    println!(
        "built-in band sets: {} ({} points, {pairs} pairs)",
        bands.len(),
        bands.iter().map(|b| b.points.len()).sum::<usize>()
    );
    if std::env::args().skip(1).any(|a| a == "gpu") {
        gpu_rows(&j, &bands);
        return;
    }
    cpu_rows(&j, &bands);
    gpu_rows(&j, &bands);
}

fn cpu_rows(j: &[RunJob], bands: &[BandSet]) {
    let batched = BatchedBackend::new().with_threads(1);
    type Case<'a> = (&'a str, usize, Box<dyn Fn() + 'a>);
    let cases: Vec<Case> = vec![
        (
            "batched, covariance",
            15,
            Box::new(|| {
                batched.run(j).unwrap();
            }),
        ),
        (
            "batched, covariance + built-in band sets",
            15,
            Box::new(|| {
                batched.run_bands(j, bands).unwrap();
            }),
        ),
        (
            "reference, covariance",
            3,
            Box::new(|| {
                for (i, x) in j.iter().enumerate() {
                    reference::simulate(x, i).unwrap();
                }
            }),
        ),
        (
            "reference, covariance + built-in band sets",
            3,
            Box::new(|| {
                for (i, x) in j.iter().enumerate() {
                    reference::simulate_bands(x, i, bands).unwrap();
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

/// The worst relative band RMS difference of `got` from `want` over every window: each point of
/// every set, and the left-minus-right differences B11 − B12 and B21 − B22 of the built-in set.
fn worst_band(got: &[RunOutput], want: &[RunOutput], bands: &[BandSet]) -> f64 {
    let mut worst = 0.0f64;
    for (g, w) in got.iter().zip(want) {
        for (set, b) in bands.iter().enumerate() {
            let n = b.points.len();
            let at = |q: usize| b.points.iter().position(|&x| x == q);
            let mut terms: Vec<Vec<(usize, f64)>> = (0..n).map(|k| vec![(k, 1.0)]).collect();
            for (l, r) in [(0, 4), (1, 5)] {
                if let (Some(a), Some(c)) = (at(l), at(r)) {
                    terms.push(vec![(a, 1.0), (c, -1.0)]);
                }
            }
            for (gw, ww) in g.band_covariance[set].iter().zip(&w.band_covariance[set]) {
                for t in &terms {
                    let a = engine::combination_mean_square(gw, n, t).max(0.0).sqrt();
                    let c = engine::combination_mean_square(ww, n, t).max(0.0).sqrt();
                    worst = worst.max((a / c - 1.0).abs());
                }
            }
        }
    }
    worst
}

/// The GPU rows: both step kernels with the covariance, without and with the band sets.
fn gpu_rows(j: &[RunJob], bands: &[BandSet]) {
    let options = match railfault::backend::gpu_options(railfault::backend::BackendChoice::Gpu) {
        Ok(o) => o,
        Err(e) => {
            println!("\nGPU rows skipped: {e}");
            return;
        }
    };
    // The dense kernel at 4 runs a workgroup (a software adapter's default is 16: the 16 runs
    // would be one workgroup, one CPU thread of llvmpipe's).
    let open = |dense_only: bool| {
        GpuContext::new(GpuOptions {
            dense_only,
            runs_per_workgroup: dense_only.then_some(4).or(options.runs_per_workgroup),
            ..options.clone()
        })
    };
    let (modal, dense) = match (open(false), open(true)) {
        (Ok(m), Ok(d)) => (m, d),
        (Err(e), _) | (_, Err(e)) => {
            println!("\nGPU rows skipped: {e}");
            return;
        }
    };
    let info = modal.adapter_info().clone();
    let kind = |ctx: &GpuContext| {
        let plan = railfault::gpu::schedule::Schedule::with_layout(
            &j[..1],
            0,
            &ctx.kernel_layout(),
            u16::MAX as u32,
        )
        .expect("plans");
        format!("{:?}", plan.kernel_of_job[0]).to_lowercase()
    };
    let ctxs = [(&dense, kind(&dense)), (&modal, kind(&modal))];
    // Warm-up: every pipeline, with and without bands.
    let mut short = j[0].clone();
    short.grid = short.grid.truncated(short.grid.eval_start + 2);
    for (c, _) in &ctxs {
        c.run(std::slice::from_ref(&short)).expect("GPU");
        c.run_with_bands(std::slice::from_ref(&short), bands)
            .expect("GPU");
    }
    let want = BatchedBackend::new().run_bands(&j[..4], bands).unwrap();
    // (kernel, with bands) → (best end to end, best kernel only, accuracy).
    let mut best = [[(f64::INFINITY, f64::INFINITY, 0.0f64); 2]; 2];
    for trial in 0..GPU_TRIALS {
        for (c, (ctx, _)) in ctxs.iter().enumerate() {
            for with in [trial % 2 == 0, trial % 2 != 0] {
                let use_bands: &[BandSet] = if with { bands } else { &[] };
                let k0 = ctx.kernel_seconds();
                let t0 = Instant::now();
                let out = ctx.run_with_bands(j, use_bands).expect("GPU");
                let t = t0.elapsed().as_secs_f64();
                let e = &mut best[c][with as usize];
                e.0 = e.0.min(t);
                e.1 = e.1.min(ctx.kernel_seconds() - k0);
                if with && trial == 0 {
                    e.2 = worst_band(&out[..4], &want, bands);
                }
            }
        }
    }
    let adapter = if info.is_software {
        format!("{info} — CPU speed, not GPU speed")
    } else {
        info.to_string()
    };
    println!(
        "\nGPU engine on {adapter}; {} runs (the dense kernel 4 to a workgroup), best of \
         {GPU_TRIALS} interleaved trials.",
        j.len()
    );
    println!(
        "| kernel, accumulation | kernel-only ms per run | end-to-end ms per run | × without \
         bands (kernel only) | worst rel. band RMS diff vs CPU f64 |"
    );
    println!("|---|---:|---:|---:|---:|");
    for (c, (_, name)) in ctxs.iter().enumerate() {
        for with in [false, true] {
            let (e2e, kern, acc) = best[c][with as usize];
            let what = if with {
                "covariance + built-in band sets"
            } else {
                "covariance"
            };
            let accuracy = if with {
                format!("{acc:.1e}")
            } else {
                "—".into()
            };
            println!(
                "| {name}, {what} | {:.2} | {:.2} | {:.3} | {accuracy} |",
                1e3 * kern / j.len() as f64,
                1e3 * e2e / j.len() as f64,
                kern / best[c][0].1
            );
        }
    }
}
