//! The batched CPU engine against the f64 reference engine (`ReferenceBackend`), the direct track sum,
//! and itself under other block compositions, job orders and thread counts; with the centreline
//! inputs (m = 4) and the per-wheel ones (m = 6, cross-level h), and blocks of one system or of
//! several.
//!
//! Tolerance against the reference: both integrate the same exact discrete system in f64; they
//! differ by the summation order, the modal transform (its rounding, amplified by its condition
//! number, ~1e-13) and the node input (≤ ~3e-11 of the fastest line at that line's frequency,
//! `batched::NODE_PHASE_RAD`). Measured: ≤ ~1e-12 relative on every point and window. A wrong
//! delay, phase, window or ramp gives errors of 1e-3 and more. So 1e-9 relative.

use std::sync::Arc;

use railfault::engine::batched::{self, BatchedBackend, Isa, KernelChoice, KernelKind, NodeInput};
use railfault::engine::input::InputGen;
use railfault::engine::reference::ReferenceBackend;
use railfault::engine::{Backend, DiscreteSystem, EngineError, RunJob, RunOutput};
use railfault::model::{self, DampingFactors, Inputs, ModelKind, VehicleParams};
use railfault::track;

use crate::common::{self, system, track_spec, DT_S};

/// Relative tolerance against the reference engine (module docs).
const RTOL: f64 = 1e-9;

/// A run of `sys` on realization `realization` (seed 21) of a σ = 1.7 mm track.
fn job(
    sys: &Arc<DiscreteSystem>,
    speed_kmh: f64,
    jitter: bool,
    window_s: f64,
    realization: u64,
    length_m: f64,
) -> RunJob {
    let mut spec = track_spec(1.7);
    spec.jitter = jitter;
    let tr = Arc::new(track::realization(&spec, 21, realization));
    common::job(sys, &tr, speed_kmh, length_m, window_s)
}

#[track_caller]
fn assert_close(got: &[RunOutput], want: &[RunOutput], rtol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: number of runs");
    for (r, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(
            g.mean_square.len(),
            w.mean_square.len(),
            "{what}: run {r} windows"
        );
        for (win, (gw, ww)) in g.mean_square.iter().zip(&w.mean_square).enumerate() {
            assert_eq!(gw.len(), ww.len(), "{what}: run {r} points");
            for (p, (a, b)) in gw.iter().zip(ww).enumerate() {
                let rel = (a / b - 1.0).abs();
                assert!(
                    rel <= rtol,
                    "{what}: run {r} window {win} point {p}: {a} vs reference {b} \
                     (relative {rel:.3e} > {rtol:.0e})"
                );
            }
        }
    }
}

/// The worst relative difference over every run, window and point.
fn worst_rel(got: &[RunOutput], want: &[RunOutput]) -> f64 {
    got.iter()
        .zip(want)
        .flat_map(|(g, w)| {
            g.mean_square
                .iter()
                .flatten()
                .zip(w.mean_square.iter().flatten())
        })
        .map(|(a, b)| (a / b - 1.0).abs())
        .fold(0.0, f64::max)
}

fn bits(out: &[RunOutput]) -> Vec<Vec<Vec<u64>>> {
    out.iter()
        .map(|o| {
            o.mean_square
                .iter()
                .map(|w| w.iter().map(|v| v.to_bits()).collect())
                .collect()
        })
        .collect()
}

/// Full 2 km runs over several systems (dampers at 0 included), speeds, jitter and windows.
fn mixed_jobs() -> Vec<RunJob> {
    let s15 = system(ModelKind::Dof15, [1.0; 4]);
    let s20 = system(ModelKind::Dof20, [1.0; 4]);
    let s20f = system(ModelKind::Dof20, [0.0, 1.0, 1.0, 0.5]);
    let s20z = system(ModelKind::Dof20, [0.0; 4]);
    vec![
        job(&s20, 137.0, false, 0.0, 0, 2000.0),
        job(&s15, 90.0, true, 0.0, 1, 2000.0),
        job(&s20f, 160.0, true, 10.0, 2, 2000.0),
        job(&s20, 120.0, true, 5.0, 3, 2000.0),
        job(&s20z, 137.0, false, 0.0, 4, 2000.0),
        job(&s15, 160.0, false, 8.0, 5, 2000.0),
        job(&s20f, 90.0, false, 0.0, 6, 2000.0),
        job(&s20, 150.0, false, 0.0, 7, 2000.0),
        job(&s20z, 100.0, true, 20.0, 8, 2000.0),
    ]
}

/// Guards: every point and window of full runs within 1e-9 of the reference engine.
#[test]
fn batch_matches_the_reference_engine_on_mixed_jobs() {
    let jobs = mixed_jobs();
    let want = ReferenceBackend.run(&jobs).unwrap();
    let got = BatchedBackend::new().run(&jobs).unwrap();
    assert_close(&got, &want, RTOL, "batch (auto kernel) vs CPU");
}

/// Guards: the model systems get the modal kernel, except where all primary dampers are at 0:
/// there the bogie modes are so lightly damped that eigenvalue rounding would show (~1e-9), and
/// the check sends the system to the dense kernel.
#[test]
fn model_systems_get_the_modal_kernel_unless_too_lightly_damped() {
    for (kind, d, want) in [
        (ModelKind::Dof15, [1.0; 4], KernelKind::Modal),
        (ModelKind::Dof20, [1.0; 4], KernelKind::Modal),
        (ModelKind::Dof20, [0.0, 1.0, 1.0, 0.5], KernelKind::Modal),
        (ModelKind::Dof20, [0.0, 0.0, 1.0, 1.0], KernelKind::Modal),
        (ModelKind::Dof20, [0.0; 4], KernelKind::Dense),
    ] {
        let r = batched::kernel_report(&system(kind, d));
        assert_eq!(r.kind, want, "{kind:?} {d:?}: {r:?}");
        if want == KernelKind::Modal {
            assert!(
                r.kappa <= batched::MODAL_KAPPA_MAX && r.residual <= batched::MODAL_RESIDUAL_MAX
            );
        }
    }
}

/// A defective Φ (a Jordan block) has no eigenvector basis: the check must refuse the modal
/// form, and the dense kernel it falls back to must match the reference.
#[test]
fn defective_system_falls_back_to_the_dense_kernel() {
    let base = system(ModelKind::Dof15, [1.0; 4]);
    let n = 6;
    let mut phi = nalgebra::DMatrix::zeros(n, n);
    // A Jordan block at 0.999, a damped rotation and a real mode.
    phi[(0, 0)] = 0.999;
    phi[(0, 1)] = 1e-3;
    phi[(1, 1)] = 0.999;
    let (c, s) = (0.05f64.cos() * 0.998, 0.05f64.sin() * 0.998);
    phi[(2, 2)] = c;
    phi[(2, 3)] = -s;
    phi[(3, 2)] = s;
    phi[(3, 3)] = c;
    phi[(4, 4)] = 0.99;
    phi[(5, 5)] = 0.5;
    let gamma = nalgebra::DMatrix::from_fn(n, 8, |i, k| ((i * 8 + k) as f64 * 0.7).sin());
    let cm = nalgebra::DMatrix::from_fn(4, n, |q, i| ((q * n + i) as f64 * 1.3).cos());
    let dm = nalgebra::DMatrix::from_fn(4, 8, |q, k| ((q * 8 + k) as f64 * 0.4).sin());
    let sys = Arc::new(DiscreteSystem {
        dt_s: DT_S,
        phi,
        gamma,
        c: cm,
        d: dm,
        g1: base.g1.rows(0, n).into_owned(),
        h1: base.h1.rows(0, n).into_owned(),
        mirror: Vec::new(),
    });
    let r = batched::kernel_report(&sys);
    assert_eq!(r.kind, KernelKind::Dense, "κ = {:.3e}", r.kappa);
    let jobs: Vec<RunJob> = (0..3)
        .map(|i| job(&sys, 120.0 + 10.0 * i as f64, i == 1, 5.0, 30 + i, 500.0))
        .collect();
    let want = ReferenceBackend.run(&jobs).unwrap();
    assert_close(
        &BatchedBackend::new().run(&jobs).unwrap(),
        &want,
        RTOL,
        "defective system, auto kernel",
    );
}

/// Guards: the dense kernel (forced) and the portable instruction set on the model systems.
#[test]
fn dense_kernel_and_portable_isa_match_the_reference() {
    let s15 = system(ModelKind::Dof15, [1.0; 4]);
    let s20 = system(ModelKind::Dof20, [0.0, 1.0, 1.0, 0.5]);
    let jobs = vec![
        job(&s20, 137.0, false, 5.0, 40, 700.0),
        job(&s15, 110.0, true, 0.0, 41, 700.0),
        job(&s20, 160.0, true, 0.0, 42, 700.0),
    ];
    let want = ReferenceBackend.run(&jobs).unwrap();
    let dense = BatchedBackend::new().with_kernel(KernelChoice::Dense);
    assert_close(&dense.run(&jobs).unwrap(), &want, RTOL, "dense kernel");
    let portable = BatchedBackend::new().with_isa(Isa::Portable);
    assert_close(&portable.run(&jobs).unwrap(), &want, RTOL, "portable modal");
    let portable_dense = portable.with_kernel(KernelChoice::Dense).with_lanes(8);
    assert_close(
        &portable_dense.run(&jobs).unwrap(),
        &want,
        RTOL,
        "portable dense",
    );
}

/// Guards: a run's result does not depend on its block mates, the block size, the job order or
/// the thread count (bit for bit).
#[test]
fn results_are_bit_identical_across_blocks_orders_and_threads() {
    let s15 = system(ModelKind::Dof15, [1.0; 4]);
    let s20 = system(ModelKind::Dof20, [1.0; 4]);
    let s20f = system(ModelKind::Dof20, [1.0, 0.0, 1.0, 1.0]);
    // An equal system in another Arc must join the same group.
    let s20b = system(ModelKind::Dof20, [1.0; 4]);
    let jobs: Vec<RunJob> = (0..11)
        .map(|i| {
            let sys = [&s20, &s15, &s20f, &s20b][i % 4];
            job(
                sys,
                90.0 + 7.0 * i as f64,
                i % 3 == 0,
                4.0,
                50 + i as u64,
                500.0,
            )
        })
        .collect();
    let base = bits(&BatchedBackend::new().run(&jobs).unwrap());
    let one = BatchedBackend::new().with_threads(1);
    assert_eq!(bits(&one.run(&jobs).unwrap()), base, "1 thread");
    let pool2 = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let eight = pool2.install(|| BatchedBackend::new().with_lanes(8).run(&jobs).unwrap());
    assert_eq!(bits(&eight), base, "8 lanes, 2 threads");
    let reversed: Vec<RunJob> = jobs.iter().rev().cloned().collect();
    let mut rev = bits(&BatchedBackend::new().run(&reversed).unwrap());
    rev.reverse();
    assert_eq!(rev, base, "reversed job order");
    // Each run alone (its block padded with copies of itself).
    for (i, j) in jobs.iter().enumerate().step_by(3) {
        let alone = bits(&BatchedBackend::new().run(std::slice::from_ref(j)).unwrap());
        assert_eq!(alone[0], base[i], "run {i} alone");
    }
}

/// Guards: divergence is reported for the lowest failing run index, at the reference's time.
#[test]
fn divergence_names_the_run_and_time() {
    let s20 = system(ModelKind::Dof20, [1.0; 4]);
    let mut unstable = (*s20).clone();
    unstable.phi *= 1.01;
    let bad = Arc::new(unstable);
    // Unstable but well conditioned: the modal kernel's guard is the one tested first.
    assert_eq!(batched::kernel_report(&bad).kind, KernelKind::Modal);
    let jobs = vec![
        job(&s20, 137.0, false, 0.0, 60, 1500.0),
        job(&s20, 120.0, false, 0.0, 61, 1500.0),
        job(&bad, 137.0, false, 0.0, 62, 1500.0),
        job(&s20, 150.0, false, 0.0, 63, 1500.0),
        job(&bad, 100.0, false, 0.0, 64, 1500.0),
    ];
    let want_t = match ReferenceBackend.run(&jobs[2..3]) {
        Err(EngineError::Diverged { run: 0, t_s }) => t_s,
        other => panic!("the reference must diverge: {other:?}"),
    };
    match BatchedBackend::new().run(&jobs) {
        Err(EngineError::Diverged { run, t_s }) => {
            assert_eq!(run, 2, "lowest diverging run");
            assert_eq!(t_s, want_t, "divergence time");
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
    for b in [
        BatchedBackend::new().with_kernel(KernelChoice::Dense),
        BatchedBackend::new().with_lanes(8),
    ] {
        assert!(matches!(
            b.run(&jobs[3..]),
            Err(EngineError::Diverged { run: 1, .. })
        ));
    }
}

/// Guards: the node + septic-Hermite input, generated the way the engine does (chunks, four
/// samples of a wheelset per vector) with each instruction set, against the direct track sum
/// (exact sin/cos) and the reference's phasor input, at every tenth sample of full runs; within
/// 1e-10 of the input RMS. The portable chunked path must also equal the one-sample path bit for
/// bit (the vector Hermite repeats the scalar arithmetic lane by lane).
#[test]
fn node_input_matches_the_direct_track_sum() {
    let delays = VehicleParams::default().wheelset_delays_m();
    let cases = [(90.0, false, 70), (137.0, true, 71), (160.0, true, 72)];
    for ((speed_kmh, jitter, real), isa) in cases
        .into_iter()
        .flat_map(|c| [(c, Isa::Portable), (c, Isa::detect())])
    {
        let mut spec = track_spec(1.7);
        spec.jitter = jitter;
        let tr = track::realization(&spec, 5, real);
        let v = speed_kmh / 3.6;
        let rms_eta = (tr.amp_m.iter().map(|u| u * u / 2.0).sum::<f64>()).sqrt();
        let rms_deta = v
            * (tr
                .amp_m
                .iter()
                .zip(&tr.omega_rad_m)
                .map(|(u, w)| (u * w).powi(2) / 2.0)
                .sum::<f64>())
            .sqrt();
        let mut node = NodeInput::new(&tr, v, DT_S, delays);
        let mut gen = InputGen::new(&tr, v, DT_S, delays);
        let n_steps = (2000.0 / (v * DT_S)) as usize;
        let mut ws = vec![[0.0; 8]; n_steps];
        node.chunk_into(isa, 0, &mut ws);
        if isa == Isa::Portable {
            let mut one = NodeInput::new(&tr, v, DT_S, delays);
            let mut w1 = [0.0; 8];
            for (n, w) in ws.iter().enumerate() {
                one.sample_into(n, &mut w1);
                assert_eq!(w.map(f64::to_bits), w1.map(f64::to_bits), "sample {n}");
            }
        }
        let mut r = [0.0; 8];
        let (mut e_eta, mut e_deta, mut e_gen) = (0.0f64, 0.0f64, 0.0f64);
        for (n, w) in ws.iter().enumerate() {
            gen.next_into(&mut r);
            for j in 0..4 {
                e_gen = e_gen.max((w[j] - r[j]).abs() / rms_eta);
                e_gen = e_gen.max((w[4 + j] - r[4 + j]).abs() / rms_deta);
            }
            if n % 10 != 0 {
                continue;
            }
            let x = v * DT_S * n as f64;
            for j in 0..4 {
                let (eta, deta) = tr.eta(x - delays[j]);
                e_eta = e_eta.max((w[j] - eta).abs() / rms_eta);
                e_deta = e_deta.max((w[4 + j] - v * deta).abs() / rms_deta);
            }
        }
        let what = format!("{speed_kmh} km/h, jitter {jitter}, {isa:?}");
        eprintln!("{what}: η {e_eta:.2e}, η̇ {e_deta:.2e}, vs InputGen {e_gen:.2e} of the RMS");
        assert!(e_eta <= 1e-10, "{what}: η error {e_eta:.2e} of its RMS");
        assert!(e_deta <= 1e-10, "{what}: η̇ error {e_deta:.2e} of its RMS");
        assert!(e_gen <= 1e-10, "{what}: vs InputGen {e_gen:.2e} of the RMS");
    }
}

/// The 20-DOF system with per-wheel inputs (m = 6), damping factors `damping`, the primary
/// dampers' base value scaled by `primary_scale` (a vehicle of its own), at `DT_S`.
fn per_wheel_system(damping: [f64; 4], primary_scale: f64) -> Arc<DiscreteSystem> {
    let mut p = VehicleParams::default();
    p.primary_damping *= primary_scale;
    common::per_wheel(&p, damping).1
}

/// The centreline system (m = 4) of a vehicle with its primary dampers scaled by `primary_scale`.
fn centreline_system(kind: ModelKind, primary_scale: f64) -> Arc<DiscreteSystem> {
    let mut p = VehicleParams::default();
    p.primary_damping *= primary_scale;
    let ss = model::assemble(kind, &p, &DampingFactors::HEALTHY).state_space();
    Arc::new(railfault::engine::discretize(&ss, DT_S))
}

/// A run of `sys` on realization `realization` (seed 23) of a σ = 1.7 mm track whose rails
/// differ (cross-level ratio 0.3).
fn cross_job(
    sys: &Arc<DiscreteSystem>,
    speed_kmh: f64,
    jitter: bool,
    window_s: f64,
    realization: u64,
    length_m: f64,
) -> RunJob {
    let mut spec = track_spec(1.7);
    spec.jitter = jitter;
    spec.cross_level_ratio = 0.3;
    let tr = Arc::new(track::realization(&spec, 23, realization));
    common::job(sys, &tr, speed_kmh, length_m, window_s)
}

/// Guards: with the per-wheel inputs (m = 6: η under four wheelsets, the cross-level h under
/// wheelsets 1 and 2) every point and window is within 1e-9 of the reference engine, for the
/// modal and the dense kernel, both instruction sets and both block sizes, jitter on and off, a
/// track with identical rails (h = 0) included.
#[test]
fn per_wheel_inputs_match_the_reference_engine() {
    let healthy = per_wheel_system([1.0; 4], 1.0);
    let faulty = per_wheel_system([0.0, 1.0, 1.0, 0.5], 1.0);
    assert_eq!(healthy.n_inputs(), 6);
    assert_eq!(batched::kernel_report(&healthy).kind, KernelKind::Modal);
    assert_eq!(batched::kernel_report(&faulty).kind, KernelKind::Modal);
    let mut jobs = vec![
        cross_job(&healthy, 137.0, false, 0.0, 0, 800.0),
        cross_job(&faulty, 120.0, true, 4.0, 1, 800.0),
        cross_job(&healthy, 160.0, true, 0.0, 2, 800.0),
        cross_job(&faulty, 90.0, false, 5.0, 3, 600.0),
        cross_job(&healthy, 110.0, true, 3.0, 4, 600.0),
    ];
    // Identical rails: the cross-level inputs are 0 in both engines.
    jobs.push(job(&healthy, 137.0, true, 0.0, 5, 600.0));
    let want = ReferenceBackend.run(&jobs).unwrap();
    for (b, what) in [
        (BatchedBackend::new(), "auto kernel"),
        (BatchedBackend::new().with_lanes(8), "auto kernel, 8 lanes"),
        (BatchedBackend::new().with_isa(Isa::Portable), "portable"),
        (
            BatchedBackend::new().with_kernel(KernelChoice::Dense),
            "dense kernel",
        ),
        (
            BatchedBackend::new()
                .with_kernel(KernelChoice::Dense)
                .with_isa(Isa::Portable)
                .with_lanes(8),
            "portable dense, 8 lanes",
        ),
    ] {
        let got = b.run(&jobs).unwrap();
        eprintln!(
            "m = 6, {what}: worst relative {:.2e}",
            worst_rel(&got, &want)
        );
        assert_close(&got, &want, RTOL, &format!("m = 6, {what}"));
    }
    // The cross-level reaches the outputs: without it (identical rails, same phases of η) the
    // front bogie's points differ.
    let mut no_cross = jobs[0].clone();
    let mut flat = (*no_cross.track).clone();
    flat.cross_level = None;
    no_cross.track = Arc::new(flat);
    let a = &BatchedBackend::new().run(&jobs[..1]).unwrap()[0];
    let b = &BatchedBackend::new().run(&[no_cross]).unwrap()[0];
    assert!(
        (a.mean_square[0][0] / b.mean_square[0][0] - 1.0).abs() > 1e-3,
        "the cross-level changes B11: {} vs {}",
        a.mean_square[0][0],
        b.mean_square[0][0]
    );
}

/// Guards: the node input's cross-level entries (m = 6) against the reference's phasor input
/// (`InputGen::with_inputs`) sample by sample and the direct cross-level sum every tenth sample,
/// within 1e-10 of each input's RMS, generated the way the engine does with each instruction
/// set; its centreline entries equal the m = 4 node input bit for bit, the portable chunked path
/// equals the one-sample path bit for bit, and a track with identical rails gives h = 0.
#[test]
fn node_input_cross_level_matches_the_reference_input() {
    let delays = VehicleParams::default().wheelset_delays_m();
    let cases = [(90.0, false, 80), (137.0, true, 81), (160.0, true, 82)];
    for ((speed_kmh, jitter, real), isa) in cases
        .into_iter()
        .flat_map(|c| [(c, Isa::Portable), (c, Isa::detect())])
    {
        let mut spec = track_spec(1.7);
        spec.jitter = jitter;
        spec.cross_level_ratio = 0.3;
        let tr = track::realization(&spec, 5, real);
        let h = tr.cross_level.as_ref().expect("cross-level lines");
        let v = speed_kmh / 3.6;
        let rms = |amp: &[f64], omega: &[f64], rate: bool| {
            amp.iter()
                .zip(omega)
                .map(|(u, w)| if rate { (u * w * v).powi(2) } else { u * u } / 2.0)
                .sum::<f64>()
                .sqrt()
        };
        let scale = [
            rms(&tr.amp_m, &tr.omega_rad_m, false),
            rms(&h.amp_m, &h.omega_rad_m, false),
            rms(&tr.amp_m, &tr.omega_rad_m, true),
            rms(&h.amp_m, &h.omega_rad_m, true),
        ];
        // Entry k of w: which process (0 centreline, 1 cross-level) and whether a rate.
        let scale_of = |k: usize| {
            let (cross, rate) = ((k % 6) >= 4, k >= 6);
            scale[cross as usize + 2 * rate as usize]
        };
        let mut node = NodeInput::with_inputs(&tr, v, DT_S, delays, Inputs::PerWheel);
        assert_eq!(node.n_inputs(), 6);
        let mut gen = InputGen::with_inputs(&tr, v, DT_S, delays, Inputs::PerWheel);
        let n_steps = (1500.0 / (v * DT_S)) as usize;
        let mut ws = vec![[0.0; 12]; n_steps];
        node.chunk_into(isa, 0, &mut ws);
        let mut centre = vec![[0.0; 8]; n_steps];
        NodeInput::new(&tr, v, DT_S, delays).chunk_into(isa, 0, &mut centre);
        for (n, (w, c)) in ws.iter().zip(&centre).enumerate() {
            let mine = [&w[..4], &w[6..10]].concat();
            assert_eq!(
                mine.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                c.map(f64::to_bits).to_vec(),
                "centreline entries at sample {n}"
            );
        }
        if isa == Isa::Portable {
            let mut one = NodeInput::with_inputs(&tr, v, DT_S, delays, Inputs::PerWheel);
            let mut w1 = [0.0; 12];
            for (n, w) in ws.iter().enumerate() {
                one.sample_into(n, &mut w1);
                assert_eq!(w.map(f64::to_bits), w1.map(f64::to_bits), "sample {n}");
            }
        }
        let mut r = [0.0; 12];
        let (mut e_gen, mut e_direct) = (0.0f64, 0.0f64);
        for (n, w) in ws.iter().enumerate() {
            gen.next_into(&mut r);
            for k in 0..12 {
                e_gen = e_gen.max((w[k] - r[k]).abs() / scale_of(k));
            }
            if n % 10 != 0 {
                continue;
            }
            let x = v * DT_S * n as f64;
            for j in 0..2 {
                let (hx, dhx) = tr.cross_eta(x - delays[j]);
                e_direct = e_direct.max((w[4 + j] - hx).abs() / scale[1]);
                e_direct = e_direct.max((w[10 + j] - v * dhx).abs() / scale[3]);
            }
        }
        let what = format!("{speed_kmh} km/h, jitter {jitter}, {isa:?}");
        eprintln!("{what}: vs InputGen {e_gen:.2e}, h vs direct sum {e_direct:.2e} of the RMS");
        assert!(e_gen <= 1e-10, "{what}: vs InputGen {e_gen:.2e} of the RMS");
        assert!(
            e_direct <= 1e-10,
            "{what}: h vs direct sum {e_direct:.2e} of the RMS"
        );
        // The cross-level is there (not all zeros) and reaches the front wheelsets only.
        assert!(ws.iter().any(|w| w[4] != 0.0 && w[5] != 0.0));
    }
    // Identical rails: h = 0 at every sample.
    let tr = track::realization(&track_spec(1.7), 5, 83);
    let mut node = NodeInput::with_inputs(&tr, 38.0, DT_S, delays, Inputs::PerWheel);
    let mut ws = vec![[1.0; 12]; 20_000];
    node.chunk_into(Isa::detect(), 0, &mut ws);
    assert!(ws
        .iter()
        .all(|w| w[4] == 0.0 && w[5] == 0.0 && w[10] == 0.0 && w[11] == 0.0));
}

/// Guards: runs whose systems differ (a vehicle each, primary dampers perturbed) but share a
/// shape are stepped together in blocks of several systems; each run's result is bit for bit
/// the one it gets stepped alone (a block of copies of itself), whatever the block size,
/// instruction set, kernel, thread count or job order, and within 1e-9 of the reference.
/// Systems with several runs, 15-DOF, m = 4 and m = 6 and a dense-only system are mixed in, so
/// that blocks of one system, blocks of several and every kernel shape occur in one call.
#[test]
fn runs_of_different_systems_share_blocks_bit_identically() {
    let mut jobs = Vec::new();
    for i in 0..7u64 {
        let scale = 1.0 + 0.01 * i as f64;
        let s4 = centreline_system(ModelKind::Dof20, scale);
        let s6 = per_wheel_system([1.0, 1.0, 0.8, 1.0], scale);
        jobs.push(job(
            &s4,
            100.0 + 5.0 * i as f64,
            i % 2 == 0,
            3.0,
            90 + i,
            400.0,
        ));
        jobs.push(cross_job(
            &s6,
            130.0 - 4.0 * i as f64,
            i % 3 == 0,
            0.0,
            100 + i,
            400.0,
        ));
        if i < 3 {
            let s15 = centreline_system(ModelKind::Dof15, scale);
            jobs.push(job(&s15, 120.0, false, 0.0, 110 + i, 400.0));
        }
    }
    // A system with five runs (one whole block and one run to share) and the dense-only one.
    let shared = centreline_system(ModelKind::Dof20, 1.0);
    for i in 0..5 {
        jobs.push(job(
            &shared,
            95.0 + 9.0 * i as f64,
            true,
            0.0,
            120 + i,
            400.0,
        ));
    }
    let dense_only = system(ModelKind::Dof20, [0.0; 4]);
    assert_eq!(batched::kernel_report(&dense_only).kind, KernelKind::Dense);
    let mut dense_scaled = (*dense_only).clone();
    dense_scaled.gamma *= 1.0 + 1e-9;
    let dense_scaled = Arc::new(dense_scaled);
    jobs.push(job(&dense_only, 137.0, false, 0.0, 130, 400.0));
    jobs.push(job(&dense_scaled, 120.0, true, 0.0, 131, 400.0));

    let want = ReferenceBackend.run(&jobs).unwrap();
    for b in [
        BatchedBackend::new(),
        BatchedBackend::new().with_isa(Isa::Portable).with_lanes(8),
        BatchedBackend::new().with_kernel(KernelChoice::Dense),
    ] {
        let what = b.describe();
        let together = b.run(&jobs).unwrap();
        eprintln!("{what}: worst relative {:.2e}", worst_rel(&together, &want));
        assert_close(&together, &want, RTOL, &what);
        let base = bits(&together);
        for (i, j) in jobs.iter().enumerate() {
            let alone = bits(&b.run(std::slice::from_ref(j)).unwrap());
            assert_eq!(alone[0], base[i], "{what}: run {i} alone");
        }
        let other_lanes = if what.contains("8 runs") { 4 } else { 8 };
        let pool1 = b.clone().with_threads(1).with_lanes(other_lanes);
        let reversed: Vec<RunJob> = jobs.iter().rev().cloned().collect();
        let mut rev = bits(&pool1.run(&reversed).unwrap());
        rev.reverse();
        assert_eq!(rev, base, "{what}: reversed, 1 thread, {other_lanes} lanes");
    }
}

/// Guards: the runs of one realization under several dampings (one track, speed, delays and
/// eccentricity: a sweep's common random numbers) share their blocks' track input, synthesised
/// once per block and input. Given in configuration-major order (the realizations
/// interleaved), 16 runs of two realizations get 4 syntheses, not 16 (one a run) nor 8 (blocks
/// in job order); every run is bit for bit its result alone and within 1e-9 of the reference.
/// Which inputs count as the same: a value-equal track in another `Arc` does; one ulp of speed
/// or another wheel phase does not.
#[test]
fn runs_of_one_realization_share_their_blocks_input() {
    let eccentric =
        railfault::engine::Eccentricity::from_wheels(0.1e-3, 0.2, 0.92, [0.3, 1.1, 2.0, -0.7]);
    let mut jobs = Vec::new();
    for k in 0..8 {
        let sys = per_wheel_system([1.0 - 0.1 * k as f64, 1.0, 1.0, 1.0], 1.0);
        for r in 0..2u64 {
            let mut j = cross_job(&sys, 120.0 + 10.0 * r as f64, true, 0.0, 40 + r, 300.0);
            j.eccentricity = eccentric;
            jobs.push(j);
        }
    }
    // One Arc per realization, as the sweep's plan hands them out.
    let (ta, tb) = (jobs[0].track.clone(), jobs[1].track.clone());
    for (i, j) in jobs.iter_mut().enumerate() {
        j.track = if i % 2 == 0 { ta.clone() } else { tb.clone() };
    }
    assert!(jobs[0].same_input(&jobs[2]) && !jobs[0].same_input(&jobs[1]));
    let mut copy = jobs[0].clone();
    copy.track = Arc::new((*ta).clone());
    assert!(
        copy.same_input(&jobs[0]),
        "a value-equal track in another Arc"
    );
    let mut faster = jobs[0].clone();
    faster.speed_mps = f64::from_bits(faster.speed_mps.to_bits() + 1);
    assert!(!faster.same_input(&jobs[0]), "one ulp of speed");
    let mut turned = jobs[0].clone();
    turned.eccentricity.as_mut().expect("eccentric").phase_rad[2] += 1e-9;
    assert!(!turned.same_input(&jobs[0]), "another wheel phase");
    assert_eq!(batched::input_syntheses(&jobs, 4), 4);
    assert_eq!(batched::input_syntheses(&jobs, 8), 2);

    let want = ReferenceBackend.run(&jobs).unwrap();
    for b in [
        BatchedBackend::new(),
        BatchedBackend::new().with_isa(Isa::Portable).with_lanes(8),
    ] {
        let what = b.describe();
        let together = b.run(&jobs).unwrap();
        assert_close(&together, &want, RTOL, &what);
        let base = bits(&together);
        for (i, j) in jobs.iter().enumerate() {
            let alone = bits(&b.run(std::slice::from_ref(j)).unwrap());
            assert_eq!(alone[0], base[i], "{what}: run {i} alone");
        }
    }
}

/// Guards: a system whose input count is neither 4 nor 6 is refused with the run named.
#[test]
fn other_input_counts_are_refused() {
    let base = system(ModelKind::Dof15, [1.0; 4]);
    let mut odd = (*base).clone();
    let (n, p) = (odd.n_states(), odd.n_outputs());
    odd.gamma = nalgebra::DMatrix::zeros(n, 10);
    odd.d = nalgebra::DMatrix::zeros(p, 10);
    let odd = Arc::new(odd);
    let jobs = vec![
        job(&base, 120.0, false, 0.0, 140, 400.0),
        job(&odd, 120.0, false, 0.0, 141, 400.0),
    ];
    match BatchedBackend::new().run(&jobs) {
        Err(EngineError::Unsupported { run: 1, .. }) => {}
        other => panic!("expected the run with 5 inputs refused, got {other:?}"),
    }
}
