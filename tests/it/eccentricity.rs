//! Wheel eccentricity (docs/model.md §10) in every engine, each against an independent truth:
//! the reference engine against the closed-form steady state of the given phases, the batched
//! engine against the reference engine, the spectral expectation against a Monte Carlo mean
//! over the phases, the GPU (and its f32 mirror) against the f64 engine; and a sweep without
//! eccentricity against the rows the code wrote before eccentricity existed.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use railfault::engine::batched::{BatchedBackend, Isa, NodeInput};
use railfault::engine::input::InputGen;
use railfault::engine::reference::ReferenceBackend;
use railfault::engine::{self, spectral, Backend, DiscreteSystem, Eccentricity, RunJob};
use railfault::gpu::{layout, mirror, GpuOptions};
use railfault::jobs;
use railfault::model::VehicleParams;
use railfault::model::{self, DampingFactors, Direction, Inputs, ModelKind, StateSpace};
use railfault::scenario::Scenario;
use railfault::track::{self, Realization, TrackSpec};

use crate::cli::{run, scratch, text};
use crate::common::{job, per_wheel, track_spec, DT_S};
use crate::gpu::{
    assert_cov_close, assert_rms_close, compare_sweep_rows, cpu, own_context, shared_context,
    MIRROR_AXLE_BOX_RTOL, MIRROR_FRAME_RTOL, RMS_RTOL,
};

const SPEED_KMH: f64 = 137.0;

/// 0.1 mm on 920 mm wheels, left–right offset 0.4 (left 0.06 mm, right 0.14 mm), the phases of
/// realization `r` of seed 5.
fn eccentricity(r: u64) -> Eccentricity {
    Eccentricity::from_wheels(1e-4, 0.4, 0.92, track::wheel_phases(5, r)).unwrap()
}

/// A track whose every line (centreline and, with `cross`, cross-level) has amplitude 0: the
/// input is the eccentricity alone, exactly.
fn flat_track(cross: bool) -> Arc<Realization> {
    let spec = TrackSpec {
        cross_level_ratio: if cross { 0.3 } else { 0.0 },
        ..track_spec(1.6)
    };
    let mut t = track::realization(&spec, 1, 0);
    t.amp_m.fill(0.0);
    if let Some(h) = &mut t.cross_level {
        h.amp_m.fill(0.0);
    }
    Arc::new(t)
}

/// A track with cross-level lines (ratio 0.3, jittered).
fn rough_track(seed: u64, index: u64) -> Arc<Realization> {
    let spec = TrackSpec {
        cross_level_ratio: 0.3,
        jitter: true,
        ..track_spec(1.6)
    };
    Arc::new(track::realization(&spec, seed, index))
}

/// The realistic vehicle of the default study (secondary springs and dampers at ±1 m).
fn realistic() -> VehicleParams {
    VehicleParams {
        secondary_lateral_base: 2.0,
        secondary_damper_lateral_base: 2.0,
        ..VehicleParams::default()
    }
}

/// The 15-DOF model (centreline inputs) and its discrete system.
fn dof15(damping: [f64; 4]) -> (StateSpace, Arc<DiscreteSystem>) {
    let ss = model::assemble(
        ModelKind::Dof15,
        &VehicleParams::default(),
        &DampingFactors::from_array(damping),
    )
    .state_space();
    let sys = Arc::new(engine::discretize(&ss, DT_S));
    (ss, sys)
}

fn with(mut j: RunJob, e: Option<Eccentricity>) -> RunJob {
    j.eccentricity = e;
    j
}

/// The window mean squares of the closed-form steady state of `ecc` alone, over each window's
/// own samples (the windows are not whole periods).
fn closed_form(ss: &StateSpace, ecc: &Eccentricity, j: &RunJob) -> Vec<Vec<f64>> {
    (0..j.grid.n_windows)
        .map(|w| {
            let y =
                spectral::eccentricity_steady_state(ss, ecc, j.speed_mps, DT_S, j.grid.window(w));
            let mut ms = vec![0.0; ss.n_outputs()];
            for s in &y {
                for (m, v) in ms.iter_mut().zip(s) {
                    *m += v * v;
                }
            }
            ms.iter().map(|m| m / y.len() as f64).collect()
        })
        .collect()
}

/// The largest relative difference of two sets of window mean squares.
fn worst_rel(got: &[Vec<f64>], want: &[Vec<f64>]) -> f64 {
    got.iter()
        .flatten()
        .zip(want.iter().flatten())
        .map(|(a, b)| (a / b - 1.0).abs())
        .fold(0.0, f64::max)
}

/// The test: eccentricity alone on a flat track; the reference engine's window mean
/// square at every point (the axle boxes Bw11 … and the frame points B11 … among them) equals
/// the closed-form steady state's mean square over the same samples, for the given phases
/// (20-DOF with per-wheel inputs, δ = 0.4 and one damper at half; 15-DOF; 5 s windows, which
/// are not whole periods of the 13.2 Hz harmonic).
///
/// Tolerance 1e-5 relative: the cubic-Hermite hold errs by O((ωΔt)⁴) ≈ (2π·13.2/2048)⁴ ≈ 3e-6
/// of the response (docs/model.md §4), and the start-up transient, after the 50 m ramp and 2 s
/// of settling, is far below that (the ramped 13 Hz harmonic has next to nothing at the body's
/// 1–8 Hz modes). Measured: 2.8e-6 (20-DOF) and 2.5e-6 (15-DOF) at the worst point and window,
/// the hold's error.
/// Against it, the closed form with the cross-level part left out, or with the phases delayed
/// by the wheelset distances as a track input would be, misses by > 1e-2: the test sees both.
#[test]
fn reference_engine_matches_the_closed_form_steady_state() {
    let (ss20, sys20) = per_wheel(&realistic(), [1.0, 0.5, 1.0, 1.0]);
    let (ss15, sys15) = dof15([1.0; 4]);
    let cases = [
        ("20-DOF", &ss20, &sys20, flat_track(true), 5.0),
        ("15-DOF", &ss15, &sys15, flat_track(false), 0.0),
    ];
    for (name, ss, sys, tr, window_s) in cases {
        let e = eccentricity(0);
        let j = with(job(sys, &tr, SPEED_KMH, 1500.0, window_s), Some(e));
        let got = ReferenceBackend.run(std::slice::from_ref(&j)).unwrap();
        let want = closed_form(ss, &e, &j);
        let worst = worst_rel(&got[0].mean_square, &want);
        eprintln!(
            "{name}: reference engine vs closed form, worst relative mean-square difference \
             {worst:.2e} over {} windows × {} points (Bw11 {:.4} m/s² RMS, B11 {:.4})",
            want.len(),
            want[0].len(),
            want[0][2].sqrt(),
            want[0][0].sqrt()
        );
        assert!(worst < 1e-5, "{name}: {worst:e}");
        assert!(want[0][2] > 1e-2, "{name}: the axle box is excited");
        // What the comparison would catch: no delay in the harmonic, and (20-DOF) its
        // cross-level part.
        let d = j.delays_m;
        let delayed = Eccentricity {
            phase_rad: std::array::from_fn(|k| e.phase_rad[k] - e.wavenumber_rad_m * d[k]),
            ..e
        };
        let miss = worst_rel(&got[0].mean_square, &closed_form(ss, &delayed, &j));
        assert!(miss > 1e-2, "{name}: delayed phases: {miss:e}");
        if name == "20-DOF" {
            let centre_only = Eccentricity { cross_m: 0.0, ..e };
            let miss = worst_rel(&got[0].mean_square, &closed_form(ss, &centre_only, &j));
            assert!(
                miss > 1e-2,
                "{name}: without the cross-level part: {miss:e}"
            );
        }
    }
}

/// The runs of the engine tests: 20-DOF per-wheel (modal kernel) on a cross-level track; the
/// same with every primary damper at 0 (the dense kernel) on identical rails (the cross-level
/// input is the eccentricity's alone); 15-DOF; 20-DOF in reverse; and a run without
/// eccentricity among them.
fn engine_jobs(length_m: f64) -> Vec<(StateSpace, RunJob)> {
    let (ss_a, a) = per_wheel(&realistic(), [1.0; 4]);
    let (ss_z, z) = per_wheel(&VehicleParams::default(), [0.0; 4]);
    let (ss_f, f) = per_wheel(&realistic(), [1.0, 1.0, 0.5, 1.0]);
    let (ss_c, c) = dof15([1.0; 4]);
    let identical = Arc::new(track::realization(&track_spec(1.6), 9, 4));
    let mut reverse = job(&f, &rough_track(9, 3), 144.0, length_m, 5.0);
    reverse.delays_m = VehicleParams::default().delays_m(Direction::Reverse);
    vec![
        (
            ss_a.clone(),
            with(
                job(&a, &rough_track(9, 0), SPEED_KMH, length_m, 5.0),
                Some(eccentricity(0)),
            ),
        ),
        (
            ss_z,
            with(
                job(&z, &identical, 120.0, length_m, 5.0),
                Some(eccentricity(1)),
            ),
        ),
        (
            ss_c,
            with(
                job(&c, &rough_track(9, 2), 160.0, length_m, 0.0),
                Some(eccentricity(2)),
            ),
        ),
        (ss_f, with(reverse, Some(eccentricity(3)))),
        (ss_a, job(&a, &rough_track(9, 0), SPEED_KMH, length_m, 5.0)),
    ]
}

/// Guards the batched engine's eccentricity: on a flat track its input is the reference
/// engine's bit for bit (the same harmonic added in the same arithmetic), sample by sample and
/// at samples reached by a jump.
#[test]
fn batched_input_adds_the_reference_engines_harmonic_bit_for_bit() {
    let tr = flat_track(true);
    let e = eccentricity(4);
    let delays = VehicleParams::default().wheelset_delays_m();
    let v = SPEED_KMH / 3.6;
    let n = 9000;
    let mut ws = vec![[0.0f64; 12]; n];
    NodeInput::with_inputs(&tr, v, DT_S, delays, Inputs::PerWheel)
        .with_eccentricity(Some(&e))
        .chunk_into(Isa::detect(), 0, &mut ws);
    let mut gen =
        InputGen::with_inputs(&tr, v, DT_S, delays, Inputs::PerWheel).with_eccentricity(Some(&e));
    let mut w = [0.0f64; 12];
    let mut jumps =
        NodeInput::with_inputs(&tr, v, DT_S, delays, Inputs::PerWheel).with_eccentricity(Some(&e));
    let mut nonzero = 0;
    for (k, wb) in ws.iter().enumerate() {
        gen.next_into(&mut w);
        assert_eq!(wb, &w, "sample {k}");
        nonzero += usize::from(w[5] != 0.0);
        if k % 997 == 3 {
            let mut wj = [0.0f64; 12];
            jumps.sample_into(k, &mut wj);
            assert_eq!(wj, w, "sample {k} reached by a jump");
        }
    }
    assert!(nonzero > n / 2, "the cross-level input carries the offset");
}

/// Guards the batched engine against the reference engine with eccentricity on: every window
/// and point within 1e-9 relative (the tolerance of tests/it/batched.rs; measured ~1e-11),
/// modal and dense kernels, m = 4 and 6, forward and reverse; and each run's result in the
/// mixed batch is its result alone, bit for bit.
#[test]
fn batched_engine_matches_the_reference_engine_with_eccentricity() {
    let jobs: Vec<RunJob> = engine_jobs(800.0).into_iter().map(|(_, j)| j).collect();
    let want = ReferenceBackend.run(&jobs).unwrap();
    let got = BatchedBackend::new().run(&jobs).unwrap();
    let mut worst = 0.0f64;
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        let rel = worst_rel(&g.mean_square, &w.mean_square);
        assert!(rel < 1e-9, "run {i}: {rel:e}");
        worst = worst.max(rel);
        let alone = BatchedBackend::new()
            .run(std::slice::from_ref(&jobs[i]))
            .unwrap();
        assert_eq!(alone[0], *g, "run {i} alone vs in the batch");
    }
    eprintln!("batched vs reference with eccentricity: worst relative difference {worst:.2e}");
}

/// The mean of `x` and its standard error.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Guards the spectral expectation: over the phases (uniform, one per wheelset, drawn per run
/// from `Stream::WheelPhase`) the mean of 32 runs' mean squares on a flat track lies within 3
/// standard errors (+1e-4 relative) of `spectral::eccentricity_mean_square` at every point of
/// the 20-DOF model with δ = 0.4, and so does the mean square of the left-minus-right
/// combinations (B11 − B12, Bw11 − Bw12) against `eccentricity_covariance`; and the `[run]`'s
/// spectral RMS (`jobs::spectral_rms`) adds exactly that mean square to the track's.
#[test]
fn spectral_expectation_matches_a_monte_carlo_mean_over_the_phases() {
    let (ss, sys) = per_wheel(&realistic(), [1.0; 4]);
    let tr = flat_track(true);
    let jobs: Vec<RunJob> = (0..32)
        .map(|r| {
            let e = Eccentricity::from_wheels(1e-4, 0.4, 0.92, track::wheel_phases(7, r));
            with(job(&sys, &tr, SPEED_KMH, 700.0, 0.0), e)
        })
        .collect();
    let outs = BatchedBackend::new().run(&jobs).unwrap();
    let e = jobs[0].eccentricity.unwrap();
    let v = SPEED_KMH / 3.6;
    let want = spectral::eccentricity_mean_square(&ss, &e, v);
    let cov = spectral::eccentricity_covariance(&ss, &e, v);
    let p = ss.n_outputs();
    let mut worst = 0.0f64;
    let check = |name: &str, x: Vec<f64>, w: f64, worst: &mut f64| {
        let (m, se) = mean_se(&x);
        let z = (m - w).abs() / se;
        eprintln!("{name}: Monte Carlo {m:.5e} ± {se:.1e}, spectral {w:.5e} ({z:.2} SE)");
        assert!((m - w).abs() <= 3.0 * se + 1e-4 * w, "{name}: {m} vs {w}");
        *worst = worst.max(z);
    };
    for (q, name) in ModelKind::Dof20.point_names().iter().enumerate() {
        let x = outs.iter().map(|o| o.mean_square[0][q]).collect();
        check(name, x, want[q], &mut worst);
        assert_eq!(cov[engine::pair_index(p, q, q)], want[q]);
    }
    for (name, a, b) in [("B11 − B12", 0, 4), ("Bw11 − Bw12", 2, 6)] {
        let terms = [(a, 1.0), (b, -1.0)];
        let x = outs
            .iter()
            .map(|o| engine::combination_mean_square(&o.covariance.as_ref().unwrap()[0], p, &terms))
            .collect();
        let w = engine::combination_mean_square(&cov, p, &terms);
        assert!(w > 1e-4, "{name}: the offset excites the roll");
        check(name, x, w, &mut worst);
    }
    eprintln!("worst: {worst:.2} standard errors");

    let plain = Scenario::defaults_with(&["run.model=20".into()]).unwrap();
    let eccentric = Scenario::defaults_with(&[
        "run.model=20".into(),
        "run.wheel_eccentricity_mm=0.1".into(),
        "run.wheel_eccentricity_offset=0.4".into(),
    ])
    .unwrap();
    let ss = jobs::run_state_space(&eccentric).unwrap();
    let (a, b) = (
        jobs::spectral_rms(&plain, &ss),
        jobs::spectral_rms(&eccentric, &ss),
    );
    let extra = spectral::eccentricity_mean_square(&ss, &e, v);
    for q in 0..p {
        let got = b[q] * b[q] - a[q] * a[q];
        assert!((got / extra[q] - 1.0).abs() < 1e-9, "point {q}");
    }
    eprintln!(
        "spectral RMS at Bw11, 137 km/h, QN2, identical rails: {:.4} → {:.4} m/s² with 0.1 mm, \
         δ = 0.4 (0.06 mm on wheel 11; +{:.1} %)",
        a[2],
        b[2],
        100.0 * (b[2] / a[2] - 1.0)
    );
}

// ---------------------------------------------------------------------------------------------
// The GPU engine.

/// Guards the f32 input (the mirror of shaders/input.wgsl, fixed-point angles, no delay, the
/// ramp): on a flat track the eccentric input under every wheelset, centreline and cross-level,
/// over a 1.5 km run agrees with the f64 reference input within 1e-5 of its RMS (the angle is
/// exact to a few units of 2^-32 turn, sin/cos to 2e-7; measured below).
#[test]
fn gpu_input_reproduces_the_f64_eccentric_input() {
    let tr = flat_track(true);
    let (_, sys) = per_wheel(&VehicleParams::default(), [1.0; 4]);
    let e = eccentricity(6);
    let j = with(job(&sys, &tr, SPEED_KMH, 1500.0, 0.0), Some(e));
    let mut ps = layout::pack_track_input_with(&tr, j.speed_mps, DT_S, j.delays_m, true);
    layout::set_eccentricity(&mut ps.params, Some(&e), j.speed_mps, DT_S);
    let n_steps = j.grid.n_steps as u32;
    let n_nodes = (layout::node_hi(&ps.params, n_steps) + 1) as u32;
    let nodes: Vec<[[f32; 3]; 2]> = (0..n_nodes)
        .map(|i| {
            [
                mirror::input_node_of(&ps, i, 0),
                mirror::input_node_of(&ps, i, 1),
            ]
        })
        .collect();
    let mut gen = InputGen::with_inputs(&tr, j.speed_mps, DT_S, j.delays_m, Inputs::PerWheel)
        .with_eccentricity(Some(&e));
    let mut w = [0.0; 12];
    let (mut err, mut ms) = ([0.0f64; 4], [0.0f64; 4]);
    for n in 0..n_steps {
        gen.next_into(&mut w);
        for ch in 0..6 {
            let (wheel, p) = if ch < 4 { (ch, 0) } else { (ch - 4, 1) };
            let node = |i: u32| nodes[i as usize][p];
            let (u, du) = mirror::wheel_input_of(&ps.params, &node, n, wheel, p);
            let k = 2 * p;
            err[k] = err[k].max((u as f64 - w[ch]).abs());
            err[k + 1] = err[k + 1].max((du as f64 - w[6 + ch]).abs());
            ms[k] += w[ch] * w[ch];
            ms[k + 1] += w[6 + ch] * w[6 + ch];
        }
    }
    for (q, (name, count)) in [("η", 4.0), ("η̇", 4.0), ("h", 2.0), ("ḣ", 2.0)]
        .into_iter()
        .enumerate()
    {
        let rms = (ms[q] / (count * n_steps as f64)).sqrt();
        eprintln!("{name}: worst error {:.2e} of the RMS", err[q] / rms);
        assert!(err[q] < 1e-5 * rms, "{name}: {:e} vs RMS {rms:e}", err[q]);
    }
}

/// Guards the f32 algorithm with eccentricity (the CPU mirror of the dense kernel) against the
/// f64 engine: every window and point within 1e-3 relative.
#[test]
fn mirror_of_the_shaders_matches_the_f64_engine_with_eccentricity() {
    let cases = engine_jobs(1000.0);
    let jobs: Vec<RunJob> = cases[..3].iter().map(|(_, j)| j.clone()).collect();
    let want = cpu(&jobs);
    for (i, (j, w)) in jobs.iter().zip(&want).enumerate() {
        let got = mirror::simulate(j).unwrap();
        let worst = assert_rms_close(&got, w, RMS_RTOL, &format!("mirror run {i}"));
        eprintln!("mirror run {i} with eccentricity: worst relative RMS difference {worst:.2e}");
    }
}

/// Guards the GPU engine with eccentricity against the f64 engine (within 1e-3 relative at
/// every point and window, the covariance within 2e-3 of √(C_ii C_jj)), with the fleet (modal)
/// kernel and the dense kernel, on 1 km runs: modal and dense systems, m = 4 and 6, forward and
/// reverse, and a run without eccentricity on the same track as one with it (two track inputs).
#[test]
fn gpu_matches_the_f64_engine_with_eccentricity() {
    let jobs: Vec<RunJob> = engine_jobs(1000.0).into_iter().map(|(_, j)| j).collect();
    let want = cpu(&jobs);
    let Some(ctx) = shared_context() else { return };
    let Some(dense) = own_context(GpuOptions {
        poison_outputs: true,
        dense_only: true,
        ..GpuOptions::default()
    }) else {
        return;
    };
    for (name, got) in [("shared", ctx.run(&jobs)), ("dense", dense.run(&jobs))] {
        let got = got.unwrap_or_else(|e| panic!("GPU ({name}): {e}"));
        let (mut worst, mut worst_cov) = (0.0f64, 0.0f64);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            let what = format!("{name} kernel layout, run {i}");
            worst = worst.max(assert_rms_close(g, w, RMS_RTOL, &what));
            worst_cov = worst_cov.max(assert_cov_close(g, w, &what));
        }
        eprintln!(
            "GPU ({name}, {}) vs CPU f64 with eccentricity: worst relative RMS difference \
             {worst:.2e}, covariance {worst_cov:.2e} of √(C_ii C_jj)",
            ctx.adapter_info()
        );
    }
}

/// Guards the GPU's eccentric input against its CPU mirror at f32 rounding, as
/// tests/it/gpu.rs does for the track (`gpu_matches_its_cpu_mirror_to_f32_rounding`, whose
/// tolerances and reasons these are): the dense kernel and the mirror on 300 m runs in 0.25 s
/// windows (chunk boundaries and window ends crossed many times), 20-DOF with every damper at
/// 0 (m = 4), 20-DOF with per-wheel inputs (m = 6, the cross-level's harmonic), 15-DOF; frame
/// points per window within 2e-4, axle boxes over the run within 1e-3.
#[test]
fn gpu_matches_its_cpu_mirror_with_eccentricity() {
    let Some(ctx) = own_context(GpuOptions {
        poison_outputs: true,
        dense_only: true,
        ..GpuOptions::default()
    }) else {
        return;
    };
    let (_, m6) = per_wheel(&realistic(), [1.0, 0.0, 1.0, 1.0]);
    let (_, c15) = dof15([1.0; 4]);
    let zero = crate::common::system(ModelKind::Dof20, [0.0; 4]);
    let cases = [
        (ModelKind::Dof20, &zero, rough_track(31, 0), SPEED_KMH),
        (ModelKind::Dof20, &m6, rough_track(31, 1), SPEED_KMH),
        (ModelKind::Dof15, &c15, rough_track(31, 2), 120.0),
    ];
    let jobs: Vec<RunJob> = cases
        .iter()
        .enumerate()
        .map(|(i, (_, sys, tr, kmh))| {
            with(
                job(sys, tr, *kmh, 300.0, 0.25),
                Some(eccentricity(10 + i as u64)),
            )
        })
        .collect();
    let got = ctx.run(&jobs).unwrap_or_else(|e| panic!("GPU: {e}"));
    let (mut worst_frame, mut worst_axle_box) = (0.0f64, 0.0f64);
    for (i, ((j, g), (kind, ..))) in jobs.iter().zip(&got).zip(&cases).enumerate() {
        let want = mirror::simulate(j).unwrap();
        let (gw, mw) = (&g.mean_square, &want.mean_square);
        assert_eq!(gw.len(), mw.len(), "run {i}: windows");
        for (pt, name) in kind.point_names().iter().enumerate() {
            let rel = |a: f64, b: f64| (a / b - 1.0).abs();
            if name.starts_with("Bw") {
                let sum = |w: &Vec<Vec<f64>>| w.iter().map(|r| r[pt]).sum::<f64>();
                let r = rel(sum(gw), sum(mw));
                assert!(r <= MIRROR_AXLE_BOX_RTOL, "run {i}, {name}: {r:e}");
                worst_axle_box = worst_axle_box.max(r);
            } else {
                for (w, (a, b)) in gw.iter().zip(mw).map(|(a, b)| (a[pt], b[pt])).enumerate() {
                    let r = rel(a, b);
                    assert!(r <= MIRROR_FRAME_RTOL, "run {i}, window {w}, {name}: {r:e}");
                    worst_frame = worst_frame.max(r);
                }
            }
        }
    }
    eprintln!(
        "GPU vs mirror with eccentricity, worst relative mean-square difference: frame points \
         {worst_frame:.2e} per window, axle boxes {worst_axle_box:.2e} over the run"
    );
}

/// The sweep with a fleet's eccentricity (lognormal amplitude per vehicle, uniform offset) on
/// both engines: the same rows (keys exactly, points and features within 1e-3, covariance.csv
/// within 2e-3 of √(C_ii C_jj)).
#[test]
fn gpu_sweep_with_eccentric_wheels_equals_the_cpu_sweep() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gpu_vs_cpu_eccentric_sweep");
    let _ = std::fs::remove_dir_all(&dir);
    let args = [
        "--set",
        "sweep.realizations=4",
        "--set",
        "sweep.dampers=[\"c11\"]",
        "--set",
        "sweep.reductions=[0.5]",
        "--set",
        "sweep.window_s=5",
        "--set",
        "track.length_m=800",
        "--set",
        "track.cross_level_ratio=0.3",
        "--set",
        "fleet.vehicles=2",
        "--set",
        "fleet.wheel_eccentricity_mm={dist=\"lognormal\", median=0.08, cv=0.5}",
        "--set",
        "fleet.wheel_eccentricity_offset={dist=\"uniform\", min=-0.3, max=0.3}",
        "--set",
        "sweep.speed_kmh={dist=\"uniform\", min=130, max=144}",
    ];
    if let Some(rows) = compare_sweep_rows(&dir, &args, "eccentric sweep") {
        assert_eq!(
            rows,
            2 * 4 * 3,
            "2 configurations × 4 realizations × 3 windows"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Sweeps and scenarios.

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn sweep_into(out: &Path, extra: &[&str]) {
    let scenario = data("no_eccentricity.toml");
    let mut args = vec![
        "sweep",
        "--backend",
        "cpu",
        "--quiet",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
}

/// The bit-identity test: a sweep without eccentricity (none given, or an amplitude of
/// 0 with an offset) writes the runs.csv the code wrote before eccentricity existed, byte for
/// byte (tests/data/no_eccentricity_runs.csv, written by commit a4d7936 on the CPU engine: a
/// fleet with cross-level, rough rails, Rayleigh amplitudes, payload and sensor drift), its
/// rows taken in today's realization-major order (that commit wrote them configuration-major).
#[test]
fn a_sweep_without_eccentricity_writes_the_rows_it_wrote_before() {
    let stored = std::fs::read_to_string(data("no_eccentricity_runs.csv")).unwrap();
    let mut lines: Vec<&str> = stored.lines().collect();
    let key = |l: &str| -> (u64, u64, u64) {
        let f: Vec<u64> = l.split(',').take(4).map(|v| v.parse().unwrap()).collect();
        (f[1], f[0], f[3])
    };
    lines[1..].sort_by_key(|l| key(l));
    let want = (lines.join("\n") + "\n").into_bytes();
    let dir = scratch("eccentricity_absent");
    for (name, extra) in [
        ("absent", &[][..]),
        (
            "zero",
            &[
                "--set",
                "fleet.wheel_eccentricity_mm=0",
                "--set",
                "fleet.wheel_eccentricity_offset=0.3",
            ][..],
        ),
    ] {
        let out = dir.join(name);
        sweep_into(&out, extra);
        let got = std::fs::read(out.join("runs.csv")).unwrap();
        assert!(got == want, "{name}: runs.csv differs from the stored rows");
        let vehicles = std::fs::read_to_string(out.join("vehicles.csv")).unwrap();
        assert!(!vehicles.contains("eccentricity"), "{name}: {vehicles}");
    }
}

/// Guards what a fleet's eccentricity changes and records: vehicles.csv gains each vehicle's
/// amplitude and offset (as drawn, in range) and nothing else, sections.csv is unchanged (no
/// other draw moves), the rows change, and every configuration of a realization carries the
/// same phases, those of (seed, realization) (common random numbers).
#[test]
fn a_fleets_eccentricity_is_recorded_and_shared_by_the_configurations() {
    let dir = scratch("eccentricity_fleet");
    let sets = [
        "--set",
        "fleet.wheel_eccentricity_mm={dist=\"lognormal\", median=0.05, cv=0.6}",
        "--set",
        "fleet.wheel_eccentricity_offset={dist=\"uniform\", min=-0.3, max=0.3}",
    ];
    sweep_into(&dir.join("plain"), &[]);
    sweep_into(&dir.join("eccentric"), &sets);
    let read = |d: &str, f: &str| std::fs::read_to_string(dir.join(d).join(f)).unwrap();
    assert_eq!(
        read("plain", "sections.csv"),
        read("eccentric", "sections.csv")
    );
    assert_ne!(read("plain", "runs.csv"), read("eccentric", "runs.csv"));
    let (plain, eccentric) = (
        read("plain", "vehicles.csv"),
        read("eccentric", "vehicles.csv"),
    );
    for (p, e) in plain.lines().zip(eccentric.lines()) {
        let (head, tail) = e.split_at(p.len());
        assert_eq!(head, p);
        let tail: Vec<&str> = tail.split(',').skip(1).collect();
        assert_eq!(tail.len(), 2, "{e}");
        if let (Ok(a), Ok(d)) = (tail[0].parse::<f64>(), tail[1].parse::<f64>()) {
            assert!(a > 0.0 && a < 0.5 && (-0.3..=0.3).contains(&d), "{e}");
        } else {
            assert_eq!(tail, ["wheel_eccentricity_mm", "wheel_eccentricity_offset"]);
        }
    }
    let scenario = std::fs::read_to_string(data("no_eccentricity.toml")).unwrap();
    let sets: Vec<String> = sets
        .iter()
        .skip(1)
        .step_by(2)
        .map(|s| s.to_string())
        .collect();
    let sc = Scenario::from_toml(&scenario, "no_eccentricity.toml", &sets).unwrap();
    let mut plan = jobs::SweepJobs::new(&sc);
    let (nr, nc) = (sc.sweep.realizations as u64, plan.configs().len());
    for r in 0..nr {
        let e: Vec<Eccentricity> = (0..nc)
            .map(|c| {
                let i = jobs::run_index(c, r, nc);
                plan.run(i).unwrap().job.eccentricity.unwrap()
            })
            .collect();
        assert!(e.iter().all(|x| *x == e[0]), "realization {r}");
        assert_eq!(e[0].phase_rad, track::wheel_phases(sc.sweep.seed, r));
        let v = &plan.vehicles()[jobs::fleet::vehicle_of(&sc, r) as usize];
        assert_eq!(e[0].centre_m, v.wheel_eccentricity_mm * 1e-3);
        assert_eq!(e[0].cross_m, e[0].centre_m * v.wheel_eccentricity_offset);
        assert_eq!(e[0].wavenumber_rad_m, 2.0 / 0.92);
    }
}

/// Guards the keys: out-of-range amplitudes, offsets and diameters, a distribution whose draws
/// leave the range, a misspelt key and a spread diameter are exit 2 with a message naming the
/// key and what is allowed; the default study has eccentric wheels, the idealized population and
/// the paper's defaults none (and their written scenarios no eccentricity key).
#[test]
fn eccentricity_keys_are_checked_and_named() {
    for (set, want) in [
        (
            "run.wheel_eccentricity_mm=2.5",
            "run.wheel_eccentricity_mm = 2.5: allowed: 0 <= value <= 2",
        ),
        (
            "run.wheel_eccentricity_offset=-1.5",
            "run.wheel_eccentricity_offset = -1.5: allowed: -1 <= value <= 1",
        ),
        (
            "vehicle.wheel_diameter_m=0.5",
            "vehicle.wheel_diameter_m = 0.5: allowed: 0.6 < value <= 1.3",
        ),
        (
            "fleet.wheel_eccentricity_mm=-0.1",
            "fleet.wheel_eccentricity_mm = -0.1: allowed: 0 <= value <= 2",
        ),
        (
            "fleet.wheel_eccentricity_offset={dist=\"uniform\", min=-0.5, max=1.2}",
            "fleet.wheel_eccentricity_offset.max = 1.2: allowed: -1 <= value <= 1",
        ),
        (
            "fleet.wheel_eccentricity_mm={dist=\"lognormal\", median=0.5, cv=0.6}",
            "draws at most 2",
        ),
        (
            "fleet.wheel_eccentricity=0.1",
            "did you mean `fleet.wheel_eccentricity_mm`?",
        ),
        ("run.wheel_eccentricity_mm=\"0.1\"", "expected a number"),
        (
            "sweep.spread.wheel_diameter_m=0.1",
            "sweep.spread.wheel_diameter_m",
        ),
    ] {
        let o = run(&["rms", "--set", set]);
        let msg = text(&o);
        assert_eq!(o.status.code(), Some(2), "--set {set}: {msg}");
        assert!(msg.contains(want), "--set {set}: {msg}");
    }
    let study = Scenario::from_toml(railfault::scenario::STUDY_TOML, "study", &[]).unwrap();
    assert!(study.fleet_eccentric());
    assert!(study.to_toml().contains("wheel_eccentricity_mm"));
    for sc in [study.idealized(), Scenario::default()] {
        assert!(!sc.fleet_eccentric());
        assert_eq!(sc.run.wheel_eccentricity_mm, 0.0);
        assert!(!sc.to_toml().contains("eccentricity"), "{}", sc.to_toml());
        assert!(!sc.to_toml().contains("wheel_diameter"));
    }
}

/// Guards the step check: it includes the eccentricity's frequency at the highest speed. A
/// 650 mm wheel at 600 km/h turns at 81.6 Hz, faster than the 3 m wavelength passes (55.6 Hz):
/// dt = 0.7 ms resolves the track (and the stiffest mode) but not the wheel, and the error
/// says so; without eccentricity the same scenario passes.
#[test]
fn the_step_check_includes_the_eccentricitys_frequency() {
    let base = [
        "run.dt_s=0.0007".to_string(),
        "sweep.speed_kmh=600".into(),
        "vehicle.wheel_diameter_m=0.65".into(),
    ];
    let plain = Scenario::defaults_with(&base).unwrap();
    jobs::check_sweep(&plain).unwrap();
    let mut sets = base.to_vec();
    sets.push("fleet.wheel_eccentricity_mm=0.1".into());
    let eccentric = Scenario::defaults_with(&sets).unwrap();
    let err = jobs::check_sweep(&eccentric).unwrap_err().to_string();
    assert!(err.contains("81.62 Hz"), "{err}");
    let mut sets = base.to_vec();
    sets.push("run.wheel_eccentricity_mm=0.1".into());
    sets.push("run.speed_kmh=600".into());
    let single = Scenario::defaults_with(&sets).unwrap();
    let err = jobs::run_state_space(&single).unwrap_err().to_string();
    assert!(err.contains("81.62 Hz"), "{err}");
}
