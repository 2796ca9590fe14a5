//! The GPU engine: the f32 algorithm (its CPU mirror) and the GPU itself against the f64 CPU
//! engine on full-length runs, and the GPU against the mirror at f32 rounding. The shaders'
//! validity and host/GPU layouts are checked without a GPU in gpu_shaders.rs.
//!
//! GPU tests need a Vulkan device; without one they print why and pass, unless
//! RAILFAULT_REQUIRE_GPU=1, which makes a missing device a failure. On a machine without a GPU,
//! `apt-get install mesa-vulkan-drivers libvulkan1` gives a CPU Vulkan device (llvmpipe).
//!
//! Tolerance, GPU (f32) vs CPU (f64): rounding the blocks of Φ − I, Γ, C̃, D̃ to f32 perturbs
//! the response by ~6e-8 relative times the amplification of the lightly damped modes and of
//! the cancellation in the axle-box accelerations (kH(η − z) terms, ~1e3), i.e. ~1e-4; the
//! state's own rounding, the input (phase ≤ 3e-8 rad, interpolation ~3e-7) and the Kahan sums
//! add far less. Measured: ≤ ~1e-4 at the axle boxes, ~1e-6 on the frame. A truncated loop, a
//! lost chunk, a wrong delay or phase gives errors of 1e-2 and more. So every point, window and
//! run must agree within 1e-3 relative.

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use railfault::engine::input::InputGen;
use railfault::engine::reference::ReferenceBackend;
use railfault::engine::{Backend, EngineError, RunJob, RunOutput};
use railfault::gpu::schedule::{Kernel, KernelLayout, Op, Schedule};
use railfault::gpu::{
    self, layout, mirror, AdapterChoice, Chunks, GpuBackend, GpuContext, GpuError, GpuOptions,
};
use railfault::model::{Inputs, ModelKind, VehicleParams};
use railfault::track::{self, TrackSpec};

use crate::common::{job, per_wheel, system, track_spec, DT_S};

/// Relative RMS tolerance of the f32 GPU engine against the f64 CPU engine (module docs).
pub(crate) const RMS_RTOL: f64 = 1e-3;
const SPEED_KMH: f64 = 137.0;

// ---------------------------------------------------------------------------------------------
// Scenarios and checks.

fn spec(sigma_mm: f64, jitter: bool) -> TrackSpec {
    TrackSpec {
        jitter,
        ..track_spec(sigma_mm)
    }
}

fn track(sigma_mm: f64, jitter: bool, seed: u64, index: u64) -> Arc<track::Realization> {
    Arc::new(track::realization(&spec(sigma_mm, jitter), seed, index))
}

/// Every window and point of `got` within `rtol` of `want` (RMS); returns the worst difference.
#[track_caller]
pub(crate) fn assert_rms_close(got: &RunOutput, want: &RunOutput, rtol: f64, what: &str) -> f64 {
    let (g, w) = (got.rms(), want.rms());
    assert_eq!(g.len(), w.len(), "{what}: window count");
    let mut worst = 0.0f64;
    for (win, (gw, ww)) in g.iter().zip(&w).enumerate() {
        assert_eq!(gw.len(), ww.len(), "{what}: point count");
        for (pt, (a, b)) in gw.iter().zip(ww).enumerate() {
            let rel = (a / b - 1.0).abs();
            assert!(
                rel <= rtol,
                "{what}, window {win}, point {pt}: RMS {a} vs {b} m/s² (relative {rel:.3e} > \
                 {rtol:.0e})"
            );
            worst = worst.max(rel);
        }
    }
    worst
}

/// Every window's covariance entry of `got` within 2·RMS_RTOL·√(C_ii C_jj) of `want`'s (what a
/// 1e-3 relative error in each point's RMS allows); returns the worst, in units of √(C_ii C_jj).
#[track_caller]
pub(crate) fn assert_cov_close(got: &RunOutput, want: &RunOutput, what: &str) -> f64 {
    let (g, w) = (
        got.covariance.as_ref().expect("GPU covariance"),
        want.covariance.as_ref().expect("CPU covariance"),
    );
    assert_eq!(g.len(), w.len(), "{what}: window count");
    let p = got.mean_square[0].len();
    g.iter()
        .zip(w)
        .enumerate()
        .fold(0.0, |worst, (win, (gw, ww))| {
            worst.max(assert_packed_cov_close(
                gw,
                ww,
                p,
                &format!("{what}, window {win}"),
            ))
        })
}

/// One packed covariance (`engine::pairs` order, `p` points) within 2·RMS_RTOL·√(C_ii C_jj) of
/// `want`'s, entry by entry; returns the worst, in units of √(C_ii C_jj).
#[track_caller]
fn assert_packed_cov_close(got: &[f64], want: &[f64], p: usize, what: &str) -> f64 {
    assert_eq!(
        railfault::engine::pair_count(p),
        want.len(),
        "{what}: entries"
    );
    let diag = |a: usize| want[railfault::engine::pair_index(p, a, a)];
    let mut worst = 0.0f64;
    for (k, (i, j)) in railfault::engine::pairs(p).enumerate() {
        let rel = (got[k] - want[k]).abs() / (diag(i) * diag(j)).sqrt();
        assert!(
            rel <= 2.0 * RMS_RTOL,
            "{what}, pair ({i}, {j}): GPU {} vs CPU {} ({rel:.2e} of √(C_ii C_jj))",
            got[k],
            want[k]
        );
        worst = worst.max(rel);
    }
    worst
}

pub(crate) fn cpu(jobs: &[RunJob]) -> Vec<RunOutput> {
    ReferenceBackend.run(jobs).expect("CPU engine")
}

// ---------------------------------------------------------------------------------------------
// The f32 algorithm on the CPU (no GPU needed).

/// Guards the polynomial sin/cos of u32 turns the node kernel uses (Vulkan's built-ins only
/// promise 2^-11): within 2e-7 of f64 over the whole circle.
#[test]
fn sincos_of_fixed_point_turns_is_accurate() {
    let mut worst = 0.0f64;
    for k in 0..200_003u64 {
        let theta = (k.wrapping_mul(0x9E37_79B9) % (1u64 << 32)) as u32;
        let a = theta as f64 / 4_294_967_296.0 * std::f64::consts::TAU;
        let (s, c) = mirror::sincos_turns(theta);
        worst = worst
            .max((s as f64 - a.sin()).abs())
            .max((c as f64 - a.cos()).abs());
    }
    assert!(worst < 2e-7, "worst sin/cos error {worst:e}");
}

/// Guards the GPU's input (fixed-point phases, node synthesis, quintic Hermite, delays, ramp):
/// η and η̇ under every wheelset over a full 2 km run agree with the f64 reference input, η
/// within 1e-5 of its RMS (interpolation alone is ~3e-7 of the fastest line), η̇ within 3e-4 of
/// its RMS. η̇ is the interpolant's derivative, whose coefficients difference f32 node values:
/// its floor is ~30 ulp(|η|) · V / Δx_node ≈ 30 · 6e-10 m · 38 m/s / 0.22 m ≈ 3e-6 m/s, i.e.
/// ~1e-4 of its RMS (measured 1.6e-4 at the worst step). A wrong phase, delay or node gives
/// errors of 1e-2 and more.
#[test]
fn input_nodes_reproduce_the_reference_input() {
    for (jitter, speed_kmh) in [(false, SPEED_KMH), (true, 90.0)] {
        let tr = track(1.7, jitter, 5, 2);
        let j = job(
            &system(ModelKind::Dof15, [1.0; 4]),
            &tr,
            speed_kmh,
            2000.0,
            0.0,
        );
        let ps = layout::pack_track_input(&tr, j.speed_mps, DT_S, j.delays_m);
        let n_steps = j.grid.n_steps as u32;
        let n_nodes = (layout::node_hi(&ps.params, n_steps) + 1) as u32;
        let nodes: Vec<[f32; 3]> = (0..n_nodes).map(|i| mirror::input_node(&ps, i)).collect();
        let node = |i: u32| nodes[i as usize];
        let mut gen = InputGen::new(&tr, j.speed_mps, DT_S, j.delays_m);
        let mut w = [0.0; 8];
        let (mut err, mut ms) = ([0.0f64; 2], [0.0f64; 2]);
        for n in 0..n_steps {
            gen.next_into(&mut w);
            for wheel in 0..4 {
                let (e, de) = mirror::wheel_input(&ps.params, &node, n, wheel);
                err[0] = err[0].max((e as f64 - w[wheel]).abs());
                err[1] = err[1].max((de as f64 - w[4 + wheel]).abs());
                ms[0] += w[wheel] * w[wheel];
                ms[1] += w[4 + wheel] * w[4 + wheel];
            }
        }
        for (q, tol) in [(0, 1e-5), (1, 3e-4)] {
            let rms = (ms[q] / (4 * n_steps) as f64).sqrt();
            eprintln!(
                "jitter {jitter}, {speed_kmh} km/h, {}: worst error {:.2e} of the RMS",
                ["η", "η̇"][q],
                err[q] / rms
            );
            assert!(
                err[q] < tol * rms,
                "jitter {jitter}, {speed_kmh} km/h, {}: worst error {:e} vs RMS {rms:e}",
                ["η", "η̇"][q],
                err[q]
            );
        }
    }
}

/// Guards the f32 algorithm itself (the CPU mirror of the shaders, loop for loop) against the
/// f64 engine on full 2 km runs: dampers at 0 (the least damped system) and a healthy 15-DOF.
#[test]
fn mirror_of_the_shaders_matches_the_f64_engine() {
    let jobs = vec![
        job(
            &system(ModelKind::Dof20, [0.0; 4]),
            &track(1.7, false, 3, 0),
            SPEED_KMH,
            2000.0,
            20.0,
        ),
        job(
            &system(ModelKind::Dof15, [1.0; 4]),
            &track(1.4, true, 3, 1),
            SPEED_KMH,
            2000.0,
            0.0,
        ),
    ];
    let want = cpu(&jobs);
    for (i, (j, w)) in jobs.iter().zip(&want).enumerate() {
        let got = mirror::simulate(j).unwrap();
        let worst = assert_rms_close(&got, w, RMS_RTOL, &format!("mirror run {i}"));
        eprintln!("mirror run {i}: worst relative RMS difference {worst:.2e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Batch planning (no GPU needed).

/// Guards grouping: runs of one `Arc` system, and of equal systems behind different `Arc`s,
/// share one matrix upload and one workgroup; distinct systems get their own workgroups; runs
/// of one track, speed and delays share one track input.
#[test]
fn batch_groups_runs_by_system_and_track() {
    // The paper's points of each model (4 and 8 outputs: one and two output blocks).
    let paper = |kind: ModelKind, f: [f64; 4]| {
        let mut s = (*system(kind, f)).clone();
        let p = kind.front_bogie_points();
        s.c = s.c.rows(0, p).into_owned();
        s.d = s.d.rows(0, p).into_owned();
        Arc::new(s)
    };
    let a = paper(ModelKind::Dof20, [1.0; 4]);
    let a2 = paper(ModelKind::Dof20, [1.0; 4]);
    let b = paper(ModelKind::Dof20, [0.5, 1.0, 1.0, 1.0]);
    let c = paper(ModelKind::Dof15, [1.0; 4]);
    let t0 = track(1.4, false, 1, 0);
    let t1 = track(1.4, false, 1, 1);
    let jobs = vec![
        job(&a, &t0, SPEED_KMH, 300.0, 0.0),
        job(&b, &t0, SPEED_KMH, 300.0, 0.0),
        job(&a2, &t1, SPEED_KMH, 300.0, 0.0),
        job(&c, &t1, SPEED_KMH, 300.0, 0.0),
        job(&a, &t1, 120.0, 300.0, 0.0),
    ];
    let plan = Schedule::new(&jobs, 0, 4, None).unwrap();
    // Blocks: 20-DOF systems a and b (144 each), 15-DOF c (8·8 + 16 + 8 + 2 = 90).
    assert_eq!(plan.matrices.len(), 2 * 144 + 90);
    // Track inputs: (t0, 137), (t1, 137), (t1, 120).
    assert_eq!(plan.track_inputs.len(), 3);
    assert_eq!(plan.line_phase.len(), 3 * 300);
    // Classes (8, 1) then (10, 2); the 20-DOF class has a's 3 runs and b's 1, each group padded.
    assert_eq!(plan.classes.len(), 2);
    assert_eq!(
        (
            plan.classes[0].state_blocks(),
            plan.classes[0].output_blocks(),
            plan.classes[0].wg_count
        ),
        (8, 1, 1)
    );
    assert_eq!(
        (
            plan.classes[1].state_blocks(),
            plan.classes[1].output_blocks(),
            plan.classes[1].wg_count
        ),
        (10, 2, 2)
    );
    let slot = |i: usize| plan.slot_of_job[i] as usize;
    assert_eq!(slot(0) / 4, slot(2) / 4, "equal systems share a workgroup");
    assert_eq!(slot(0) / 4, slot(4) / 4);
    assert_ne!(slot(0) / 4, slot(1) / 4);
    assert_eq!(plan.runs[slot(0)].mat_offset, plan.runs[slot(2)].mat_offset);
    assert_eq!(
        plan.runs[slot(0)].track_input,
        plan.runs[slot(1)].track_input
    );
    assert_ne!(
        plan.runs[slot(2)].track_input,
        plan.runs[slot(4)].track_input
    );
    assert_eq!(plan.runs.iter().filter(|r| r.live == 1).count(), 5);
    // A chunk's dispatches: all at the chunk's steps, and every workgroup of each class once,
    // in order.
    let d = plan.chunk_dispatches(7, 300);
    assert_eq!(d.len(), plan.ops.len());
    assert!(d.iter().all(|d| (d.step0, d.step1) == (7, 300)));
    for (ci, c) in plan.classes.iter().enumerate() {
        let mut next = c.wg_first;
        for op in &plan.ops {
            if let Op::Step {
                entry,
                class,
                workgroups,
            } = *op
            {
                if class as usize == ci {
                    assert_eq!(d[entry as usize].wg_first, next, "class {ci}");
                    next += workgroups;
                }
            }
        }
        assert_eq!(next, c.wg_first + c.wg_count, "class {ci}");
    }
}

/// Guards the node ring: for every chunk of a run, the nodes its steps read were computed by
/// this or an earlier chunk and not yet overwritten (ring slot i mod R holds node i), for short
/// and long delays and several node spacings.
#[test]
fn node_ring_holds_every_node_a_chunk_reads() {
    for (speed_kmh, delays) in [
        (137.0, [0.0, 2.5, 17.2, 19.7]),
        (40.0, [0.0, 2.5, 17.2, 19.7]),
        (200.0, [0.0, 0.3, 0.6, 0.9]),
    ] {
        let tr = track(1.4, false, 1, 0);
        let speed = speed_kmh / 3.6;
        let ps = layout::pack_track_input(&tr, speed, DT_S, delays);
        let s = ps.params;
        for chunk in [1u32, 7, 290, 1000] {
            let ring = layout::node_ring(&s, chunk) as i64;
            let new = layout::node_new(&s, chunk) as i64;
            let total = 30_000u32;
            let mut holder = vec![-1i64; ring as usize]; // node held by each ring slot
            let mut step0 = 0u32;
            while step0 < total {
                let step1 = (step0 + chunk).min(total);
                let first = if step0 == 0 {
                    0
                } else {
                    layout::node_hi(&s, step0) + 1
                };
                let last = layout::node_hi(&s, step1);
                assert!(last - first < new, "chunk adds more nodes than node_new");
                for i in first..=last {
                    holder[(i % ring) as usize] = i;
                }
                for n in step0..step1 {
                    for j in 0..4 {
                        let m = n as i64 - s.delay_steps[j] as i64;
                        if m < 0 {
                            continue;
                        }
                        let i = m / s.node_g as i64;
                        for k in [i, i + 1] {
                            assert_eq!(
                                holder[(k % ring) as usize],
                                k,
                                "{speed_kmh} km/h, chunk {chunk}, step {n}, wheelset {j}"
                            );
                        }
                    }
                }
                step0 = step1;
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// On the GPU.

/// The shared context (result and buffer poisoning on). Without a Vulkan device the test that
/// asks is skipped (see [`skip`]); any other failure to open one fails it.
pub(crate) fn shared_context() -> Option<&'static GpuContext> {
    // (no adapter?, message): GpuError itself need not be Sync to live in a static.
    static CTX: OnceLock<Result<GpuContext, (bool, String)>> = OnceLock::new();
    let ctx = CTX.get_or_init(|| {
        GpuContext::new(GpuOptions {
            poison_outputs: true,
            ..GpuOptions::default()
        })
        .map_err(|e| (matches!(e, GpuError::NoAdapter { .. }), e.to_string()))
    });
    match ctx {
        Ok(c) => Some(c),
        Err((true, why)) => skip(why),
        Err((false, why)) => panic!("GPU context: {why}"),
    }
}

/// A context of its own, with `options`; skipped or failed as [`shared_context`].
pub(crate) fn own_context(options: GpuOptions) -> Option<GpuContext> {
    match GpuContext::new(options) {
        Ok(c) => Some(c),
        Err(e @ GpuError::NoAdapter { .. }) => skip(&e.to_string()),
        Err(e) => panic!("GPU context: {e}"),
    }
}

/// The one way a GPU test skips for want of a device: under RAILFAULT_REQUIRE_GPU=1 (CI) that
/// is a failure; otherwise the test says so on stderr, uncaptured, since it then passes having
/// checked nothing. Callers return early on `None`.
fn skip<T>(why: &str) -> Option<T> {
    crate::common::skip("RAILFAULT_REQUIRE_GPU", "the GPU engine", why)
}

/// Guards the whole GPU path on full 2 km runs at 137 km/h, dt = 1/2048 s (107,622 steps, far
/// beyond one dispatch, so a truncated loop or a lost chunk fails): a batch mixing the 20-DOF
/// model with all dampers at 0, a healthy 15-DOF, and a 20-DOF with one damper out and 20 s
/// windows, on different tracks (one jittered) and σ. Outputs are poisoned before the batch, so
/// any window the GPU does not write fails.
#[test]
fn gpu_matches_cpu_on_full_runs_of_mixed_systems() {
    let Some(ctx) = shared_context() else { return };
    eprintln!("GPU adapter: {}", ctx.adapter_info());
    let jobs = vec![
        job(
            &system(ModelKind::Dof20, [0.0; 4]),
            &track(1.7, false, 9, 0),
            SPEED_KMH,
            2000.0,
            0.0,
        ),
        job(
            &system(ModelKind::Dof15, [1.0; 4]),
            &track(1.4, true, 9, 1),
            SPEED_KMH,
            2000.0,
            0.0,
        ),
        job(
            &system(ModelKind::Dof20, [1.0, 0.0, 1.0, 1.0]),
            &track(1.55, false, 9, 2),
            SPEED_KMH,
            2000.0,
            20.0,
        ),
        job(
            &system(ModelKind::Dof20, [0.0; 4]),
            &track(1.4, true, 9, 3),
            SPEED_KMH,
            2000.0,
            20.0,
        ),
    ];
    assert!(jobs[0].grid.n_steps > 100_000);
    assert!(jobs[2].grid.n_windows >= 2);
    let got = ctx.run(&jobs).unwrap_or_else(|e| panic!("GPU: {e}"));
    let want = cpu(&jobs);
    let mut worst = 0.0f64;
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        worst = worst.max(assert_rms_close(g, w, RMS_RTOL, &format!("GPU run {i}")));
    }
    eprintln!("GPU vs CPU f64: worst relative RMS difference {worst:.2e}");
}

/// Guards slots, workgroups and batches: more runs than one workgroup (2 runs per workgroup
/// here), two systems interleaved in job order, several batches (4 runs per batch), results in
/// job order, and the `Backend` trait path.
#[test]
fn gpu_runs_many_workgroups_and_batches_in_job_order() {
    let Some(ctx) = own_context(GpuOptions {
        runs_per_workgroup: Some(2),
        max_runs_per_batch: Some(4),
        poison_outputs: true,
        ..GpuOptions::default()
    }) else {
        return;
    };
    let healthy = system(ModelKind::Dof20, [1.0; 4]);
    let faulty = system(ModelKind::Dof20, [1.0, 1.0, 0.0, 1.0]);
    let jobs: Vec<RunJob> = (0..6)
        .map(|i| {
            let sys = if i % 2 == 0 { &healthy } else { &faulty };
            job(sys, &track(1.4, false, 21, i / 2), SPEED_KMH, 2000.0, 20.0)
        })
        .collect();
    let backend = GpuBackend::from_context(Arc::new(ctx));
    assert!(backend.describe().contains("GPU"));
    let got = backend.run(&jobs).unwrap_or_else(|e| panic!("GPU: {e}"));
    let want = cpu(&jobs);
    assert_eq!(got.len(), jobs.len());
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_rms_close(g, w, RMS_RTOL, &format!("GPU run {i}"));
    }
}

/// Guards error handling: a diverging run in the second batch leaves the first batch's result
/// intact and is reported as divergence of that run, as the CPU engine reports it.
#[test]
fn gpu_keeps_finished_batches_when_a_later_run_diverges() {
    let Some(ctx) = own_context(GpuOptions {
        max_runs_per_batch: Some(1),
        ..GpuOptions::default()
    }) else {
        return;
    };
    let good = system(ModelKind::Dof15, [1.0; 4]);
    let mut unstable = (*good).clone();
    unstable.phi *= 1.01;
    let tr = track(1.4, false, 2, 0);
    let jobs = vec![
        job(&good, &tr, SPEED_KMH, 300.0, 0.0),
        job(&Arc::new(unstable), &tr, SPEED_KMH, 300.0, 0.0),
    ];
    let err = ctx.run(&jobs).expect_err("the second run diverges");
    assert_eq!(err.finished.len(), 1);
    assert!(
        matches!(*err.error, GpuError::Diverged { run: 1, .. }),
        "{err}"
    );
    assert_rms_close(
        &err.finished[0],
        &cpu(&jobs[..1])[0],
        RMS_RTOL,
        "finished run",
    );
    assert!(matches!(
        ReferenceBackend.run(&jobs),
        Err(EngineError::Diverged { run: 1, .. })
    ));
    assert!(matches!(
        EngineError::from(err),
        EngineError::Diverged { run: 1, .. }
    ));
}

/// Guards the truncation guard: on llvmpipe, a dispatch longer than the loop budget allows
/// (5,461 steps at most) must be reported as truncated, never returned as numbers. A hardware
/// GPU has no such budget and must simply get the run right.
#[test]
fn gpu_reports_loops_cut_short_by_the_budget() {
    let Some(ctx) = own_context(GpuOptions {
        chunks: Chunks::Steps(100_000),
        ..GpuOptions::default()
    }) else {
        return;
    };
    let j = job(
        &system(ModelKind::Dof20, [1.0; 4]),
        &track(1.4, false, 4, 0),
        SPEED_KMH,
        400.0,
        0.0,
    );
    assert!(j.grid.n_steps > 20_000);
    match ctx.run(std::slice::from_ref(&j)) {
        Err(e) => {
            assert!(ctx.adapter_info().is_software, "hardware GPU failed: {e}");
            assert!(
                matches!(*e.error, GpuError::Truncated { run: 0, .. }),
                "{e}"
            );
        }
        Ok(got) => {
            assert!(
                !ctx.adapter_info().is_software,
                "llvmpipe ran 20k steps in one invocation: its loop budget is gone; the chunk \
                 sizing in loops::steps_per_dispatch may be relaxed"
            );
            assert_rms_close(
                &got[0],
                &cpu(std::slice::from_ref(&j))[0],
                RMS_RTOL,
                "one dispatch",
            );
        }
    }
}

/// Guards adapter choice: a missing device is an error naming Vulkan and how to get a CPU one;
/// requiring hardware where only a software adapter exists is refused the same way.
#[test]
fn missing_adapter_errors_say_how_to_get_one() {
    let e = GpuError::NoAdapter {
        wanted: "hardware",
        found: "none".into(),
        hint: "",
    };
    let msg = e.to_string();
    assert!(
        msg.contains("Vulkan") && msg.contains("mesa-vulkan-drivers libvulkan1"),
        "{msg}"
    );
    match gpu::probe() {
        Some(a) if a.is_software => {
            let r = GpuContext::new(GpuOptions {
                adapter: AdapterChoice::RequireHardware,
                ..GpuOptions::default()
            });
            match r {
                Err(GpuError::SoftwareAdapter { adapters }) => {
                    assert!(adapters.contains(&a.name), "{adapters}");
                }
                Err(e) => panic!("unexpected error {e}"),
                Ok(_) => panic!("a software adapter was accepted as hardware"),
            }
        }
        Some(a) => eprintln!("hardware adapter present: {a}"),
        None => {
            let _ = skip::<()>("no Vulkan adapter");
        }
    }
}

/// Guards "hardware or a clear no": on a machine whose only adapter is software (llvmpipe),
/// `--backend gpu` without RAILFAULT_ALLOW_SOFTWARE_GPU is refused with the typed error naming
/// the adapter (exit 2, in-process and from the binary), with the option it opens, and `auto`
/// takes the CPU engine. The variable is read once into the options: here they are passed in.
#[test]
fn a_software_adapter_is_refused_without_the_option() {
    use railfault::backend::{self, BackendChoice, ALLOW_SOFTWARE_GPU};
    fn env(v: Option<&'static str>) -> impl Fn(&str) -> Option<String> {
        move |k| v.filter(|_| k == ALLOW_SOFTWARE_GPU).map(str::to_string)
    }
    let refuse = backend::gpu_options_from(BackendChoice::Gpu, env(None)).unwrap();
    let allow = backend::gpu_options_from(BackendChoice::Gpu, env(Some("1"))).unwrap();
    let auto = backend::gpu_options_from(BackendChoice::Auto, env(Some("1"))).unwrap();
    assert_eq!(refuse.adapter, AdapterChoice::RequireHardware);
    assert_eq!(allow.adapter, AdapterChoice::AllowSoftware);
    assert_eq!(
        auto.adapter,
        AdapterChoice::RequireHardware,
        "auto never takes software"
    );
    let bad = backend::gpu_options_from(BackendChoice::Gpu, env(Some("yes"))).unwrap_err();
    assert!(bad.to_string().contains(ALLOW_SOFTWARE_GPU), "{bad}");
    let a = match gpu::probe() {
        Some(a) if a.is_software => a,
        Some(a) => {
            eprintln!("a hardware adapter is present ({a}): nothing to refuse");
            return;
        }
        None => {
            let _ = skip::<()>("no Vulkan adapter");
            return;
        }
    };
    let e = match backend::select_with(BackendChoice::Gpu, refuse) {
        Err(e) => e,
        Ok(s) => panic!("a software adapter was accepted: {}", s.backend.describe()),
    };
    assert!(
        matches!(
            e.downcast_ref::<GpuError>(),
            Some(GpuError::SoftwareAdapter { .. })
        ),
        "{e:#}"
    );
    assert_eq!(railfault::commands::exit_code(&e), 2, "{e:#}");
    assert!(e.to_string().contains(&a.name), "{e}");
    let s = backend::select_with(BackendChoice::Gpu, allow).expect("allowed on request");
    assert!(s.backend.describe().contains(&a.name));
    let s = backend::select_with(BackendChoice::Auto, auto).unwrap();
    assert!(
        s.backend.describe().contains("CPU"),
        "{}",
        s.backend.describe()
    );
    // The binary reads the variable itself.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_railfault"))
        .args(["rms", "--method", "time", "--backend", "gpu"])
        .args(["--set", "track.length_m=300"])
        .env_remove(ALLOW_SOFTWARE_GPU)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("railfault runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no hardware GPU")
            && err.contains(&a.name)
            && err.contains(ALLOW_SOFTWARE_GPU),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// The binary: `railfault sweep --backend gpu` against `--backend cpu`.

/// Runs `railfault sweep --quiet --backend <backend> --out <out>` with `args`, a software
/// adapter allowed (these tests compare the engines' numbers, on llvmpipe where that is all).
fn sweep_cli(backend: &str, out: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_railfault"))
        .args(["sweep", "--quiet", "--backend", backend, "--out"])
        .arg(out)
        .args(args)
        .env(railfault::backend::ALLOW_SOFTWARE_GPU, "1")
        .stdin(std::process::Stdio::null())
        .output()
        .expect("railfault runs")
}

/// The acceptance test: the same sweep on both engines gives the same rows — keys
/// (configuration, realization, window, damping, σ, speed) exactly, every point's RMS within
/// 1e-3 relative — on full 2 km runs with failed dampers (c11 and c22 at 50 % and 100 % loss),
/// random σ (lognormal), speeds (uniform 120–150 km/h) and jittered lines, 20 s windows.
#[test]
fn gpu_sweep_rows_equal_cpu_sweep_rows() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gpu_vs_cpu_sweep");
    let _ = std::fs::remove_dir_all(&dir);
    let args = [
        "--set",
        "sweep.realizations=3",
        "--set",
        "sweep.dampers=[\"c11\",\"c22\"]",
        "--set",
        "sweep.reductions=[0.5,1.0]",
        "--set",
        "sweep.window_s=20",
        "--set",
        "sweep.seed=77",
        "--set",
        "track.jitter=true",
        "--set",
        "sweep.speed_kmh={dist=\"uniform\", min=120, max=150}",
        "--set",
        "sweep.sigma_mm={dist=\"lognormal\", median=1.55, cv=0.12}",
    ];
    let rows = compare_sweep_rows(&dir, &args, "sweep");
    if let Some(rows) = rows {
        assert_eq!(
            rows,
            5 * 3 * 2,
            "5 configurations × 3 realizations × 2 windows"
        );
    }
}

/// Runs the sweep `args` on both engines into `dir` and compares the rows: headers and keys
/// exactly, every point's and feature's RMS within 1e-3 relative (a feature also within 1e-6 of
/// the row's largest point RMS: a left-minus-right feature of an idealized vehicle is zero, and
/// the CPU engine's f64 floor for it is ~1e-7 of the points' RMS, docs/engines.md), every entry of the window
/// covariance (covariance.csv) within 2e-3 of √(C_ii C_jj), what a 1e-3 relative error in each
/// point's RMS allows. Returns the number of rows, or `None` when skipped.
pub(crate) fn compare_sweep_rows(dir: &Path, args: &[&str], what: &str) -> Option<usize> {
    let gpu_out = sweep_cli("gpu", &dir.join("gpu"), args);
    if !gpu_out.status.success() {
        let msg = String::from_utf8_lossy(&gpu_out.stderr).into_owned();
        assert_eq!(gpu_out.status.code(), Some(2), "GPU sweep failed: {msg}");
        assert!(msg.contains("Vulkan"), "unexpected GPU sweep error: {msg}");
        return skip(&msg);
    }
    let cpu_out = sweep_cli("cpu", &dir.join("cpu"), args);
    assert!(
        cpu_out.status.success(),
        "{}",
        String::from_utf8_lossy(&cpu_out.stderr)
    );
    let read = |d: &str| std::fs::read_to_string(dir.join(d).join("runs.csv")).unwrap();
    let (g, c) = (read("gpu"), read("cpu"));
    // The band-limited features (the manifest's `bands_hz`), whose worst is reported apart.
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("cpu").join("manifest.json")).unwrap(),
    )
    .unwrap();
    let banded: Vec<String> = manifest["bands_hz"]
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    let (g, c): (Vec<&str>, Vec<&str>) = (g.lines().collect(), c.lines().collect());
    assert_eq!(
        g[0], c[0],
        "runs.csv headers (the GPU writes every feature column, the band-limited ones too)"
    );
    assert_eq!(g.len(), c.len(), "row counts differ");
    let n_keys = railfault::runs_csv::LEADING_COLUMNS.len();
    let names: Vec<&str> = g[0].split(',').collect();
    let is_point = |k: usize| ModelKind::Dof20.point_names().contains(&names[n_keys + k]);
    let is_band = |k: usize| banded.iter().any(|b| b == names[n_keys + k]);
    let (mut worst, mut worst_band) = (0.0f64, 0.0f64);
    for (row, (gl, cl)) in g.iter().zip(&c).enumerate().skip(1) {
        let gf: Vec<&str> = gl.split(',').collect();
        let cf: Vec<&str> = cl.split(',').collect();
        assert_eq!(gf[..n_keys], cf[..n_keys], "row {row}: keys differ");
        let values: Vec<f64> = cf[n_keys..].iter().map(|v| v.parse().unwrap()).collect();
        let largest_point = (0..values.len())
            .filter(|&k| is_point(k))
            .map(|k| values[k])
            .fold(0.0, f64::max);
        for (k, (a, b)) in gf[n_keys..].iter().zip(&cf[n_keys..]).enumerate() {
            let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
            let floor = if is_point(k) {
                0.0
            } else {
                1e-6 * largest_point
            };
            let rel = ((a - b).abs() - floor).max(0.0) / b.abs().max(f64::MIN_POSITIVE);
            assert!(
                rel <= RMS_RTOL,
                "row {row}, {}: GPU {a} vs CPU {b} ({rel:.2e} relative)",
                g[0].split(',').nth(n_keys + k).unwrap()
            );
            worst = worst.max(rel);
            if is_band(k) {
                worst_band = worst_band.max(rel);
            }
        }
    }
    eprintln!(
        "{what} GPU vs CPU: worst relative RMS difference {worst:.2e} (points and features); \
         band-limited features ({}): {worst_band:.2e}",
        banded.len()
    );
    let cov = |d: &str| {
        std::fs::read_to_string(dir.join(d).join(railfault::runs_csv::COVARIANCE_FILE))
            .unwrap_or_else(|e| panic!("{d} sweep: covariance.csv: {e}"))
    };
    let (g, c) = (cov("gpu"), cov("cpu"));
    let (g, c): (Vec<&str>, Vec<&str>) = (g.lines().collect(), c.lines().collect());
    assert_eq!(g[0], c[0], "covariance.csv headers");
    assert_eq!(g.len(), c.len(), "covariance.csv row counts differ");
    let n_keys = railfault::runs_csv::COVARIANCE_KEY_COLUMNS.len();
    let mut worst = 0.0f64;
    for (row, (gl, cl)) in g.iter().zip(&c).enumerate().skip(1) {
        let parse = |l: &str| -> Vec<f64> {
            l.split(',')
                .skip(n_keys)
                .map(|v| v.parse().unwrap())
                .collect()
        };
        assert_eq!(
            gl.split(',').take(n_keys).collect::<Vec<_>>(),
            cl.split(',').take(n_keys).collect::<Vec<_>>(),
            "covariance row {row}: keys differ"
        );
        let (gv, cv) = (parse(gl), parse(cl));
        let p = ((8.0 * cv.len() as f64 + 1.0).sqrt() as usize - 1) / 2;
        let what = format!("covariance row {row}");
        worst = worst.max(assert_packed_cov_close(&gv, &cv, p, &what));
    }
    eprintln!("{what} GPU vs CPU: worst covariance difference {worst:.2e} of √(C_ii C_jj)");
    Some(g.len() - 1)
}

/// Guards the message for a missing device, whatever this machine has: with the Vulkan loader
/// pointed at no driver, `--backend gpu` exits 2 naming the missing Vulkan device and how to
/// get one, and `--backend auto` says it found none and runs on the CPU engine.
#[test]
fn no_vulkan_device_is_exit_2_and_auto_falls_back_to_the_cpu() {
    let rms = |backend: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_railfault"))
            .args(["rms", "--method", "time", "--backend", backend])
            .args(["--set", "track.length_m=300"])
            .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
            .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
            .stdin(std::process::Stdio::null())
            .output()
            .expect("railfault runs")
    };
    let o = rms("gpu");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("Vulkan device found (adapters seen: none)")
            && err.contains("mesa-vulkan-drivers")
            && err.contains("--backend cpu"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let o = rms("auto");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("found no hardware GPU; using the CPU engine"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("B1"));
}

// ---------------------------------------------------------------------------------------------
// A device failure in the middle of a sweep.

/// The CPU engine that fails like a lost GPU on its `fail_at`-th call.
struct FailingDevice {
    calls: std::sync::atomic::AtomicUsize,
    fail_at: usize,
}

impl Backend for FailingDevice {
    fn describe(&self) -> String {
        "CPU engine that loses its device".into()
    }
    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        let n = self.calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        if n == self.fail_at {
            return Err(EngineError::from(GpuError::DeviceLost {
                what: "stepping".into(),
                reason: "simulated".into(),
                message: "the device went away".into(),
            }));
        }
        ReferenceBackend.run(jobs)
    }
    fn bands(&self) -> bool {
        true
    }
    fn run_bands(
        &self,
        jobs: &[RunJob],
        bands: &[railfault::engine::band::BandSet],
    ) -> Result<Vec<RunOutput>, EngineError> {
        if bands.is_empty() {
            return self.run(jobs);
        }
        let n = self.calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        if n == self.fail_at {
            return Err(EngineError::from(GpuError::DeviceLost {
                what: "stepping".into(),
                reason: "simulated".into(),
                message: "the device went away".into(),
            }));
        }
        ReferenceBackend.run_bands(jobs, bands)
    }
}

/// Guards the contract for device failures: a sweep whose device is lost in its third batch
/// stops with the typed error, keeps exactly the rows of the two finished batches (whole rows,
/// equal to the uninterrupted sweep's first rows), and `--resume` on the CPU engine completes
/// it to the uninterrupted sweep's rows.
#[test]
fn a_device_lost_mid_sweep_keeps_finished_rows_and_resumes_on_the_cpu() {
    use railfault::scenario::Scenario;
    use railfault::sweep::{run_sweep, Shard, SweepError, SweepOptions};
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("device_lost");
    let _ = std::fs::remove_dir_all(&dir);
    let sets: Vec<String> = [
        "sweep.realizations=3",
        "sweep.reductions=[1.0]",
        "sweep.dampers=[\"c11\"]",
        "track.length_m=300",
        "sweep.window_s=0",
        "sweep.batch=2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let sc = Scenario::defaults_with(&sets).unwrap();
    let no_progress = |_: u64, _: u64| {};
    fn opts<'a>(
        out: &'a Path,
        resume: bool,
        progress: &'a (dyn Fn(u64, u64) + Sync),
    ) -> SweepOptions<'a> {
        SweepOptions {
            out_dir: out,
            shard: Shard::ALL,
            resume,
            progress,
            inputs: &[],
        }
    }
    let whole = dir.join("whole");
    run_sweep(&sc, &ReferenceBackend, &opts(&whole, false, &no_progress)).unwrap();
    let want = std::fs::read_to_string(whole.join("runs.csv")).unwrap();

    let broken = dir.join("broken");
    let dev = FailingDevice {
        calls: 0.into(),
        fail_at: 2,
    };
    let err = run_sweep(&sc, &dev, &opts(&broken, false, &no_progress)).unwrap_err();
    assert!(
        matches!(&err, SweepError::Engine(EngineError::Gpu(m)) if m.to_string().contains("lost")),
        "{err}"
    );
    let kept = std::fs::read_to_string(broken.join("runs.csv")).unwrap();
    let want_lines: Vec<&str> = want.lines().collect();
    assert_eq!(want_lines.len(), 1 + 6, "2 configurations × 3 realizations");
    assert_eq!(
        kept.lines().collect::<Vec<_>>(),
        want_lines[..1 + 4],
        "the two finished batches' rows, whole"
    );
    run_sweep(&sc, &ReferenceBackend, &opts(&broken, true, &no_progress)).unwrap();
    assert_eq!(
        std::fs::read_to_string(broken.join("runs.csv")).unwrap(),
        want
    );
}

// ---------------------------------------------------------------------------------------------
// The GPU against its CPU mirror.

/// Relative mean-square tolerances of the GPU against `gpu::mirror` (see the test below):
/// frame points per window, axle boxes over the whole run.
pub(crate) const MIRROR_FRAME_RTOL: f64 = 2e-4;
pub(crate) const MIRROR_AXLE_BOX_RTOL: f64 = 1e-3;

/// Guards the window sums' Kahan compensation on the device: its shader compiler may
/// reassociate float additions (naga's SPIR-V has no NoContraction) and drop the compensation
/// as (t − s) − y = 0. The kernels' own `kahan1`, `kahan2` and `kahan4` (shaders/common.wgsl,
/// the new sum through an XOR with a zero read at run time) sum 60,000 values of 0.1 to 0.16 in
/// one invocation; sum − compensation must be within 4u·Σx of the exact sum (u = 2⁻²⁴: the
/// compensated sum's bound 2u·Σx plus the O(n u²) term), where the plain f32 sum, rounded on
/// the host, is off by more than 100 times that (so a dropped compensation fails). The same
/// sum with a literal zero, which the compiler can see through, is reported, not asserted.
#[test]
fn kahan_sums_keep_their_compensation_on_the_device() {
    let Some(ctx) = shared_context() else {
        return;
    };
    let values = gpu::numerics::check_values();
    assert_eq!(values.len(), 60_000);
    let exact: f64 = values.iter().map(|&v| v as f64).sum();
    let bound = 4.0 * f64::powi(2.0, -24) * exact;
    let host_plain = values.iter().fold(0.0f32, |s, &v| s + v) as f64;
    assert!(
        (host_plain - exact).abs() > 100.0 * bound,
        "the plain f32 sum is off by {:.3e}, not > 100 × {bound:.3e}: the case cannot tell",
        host_plain - exact
    );
    let got = gpu::numerics::kahan_sums(ctx, &values).unwrap_or_else(|e| panic!("GPU: {e}"));
    let err = |(s, c): (f32, f32)| (s as f64 - c as f64) - exact;
    for (name, k) in [
        ("kahan1", got.kahan1),
        ("kahan2", got.kahan2),
        ("kahan4", got.kahan4),
    ] {
        assert!(
            err(k).abs() <= bound,
            "{name} on {}: sum − compensation off by {:.3e} (bound {bound:.3e}; the plain f32 sum \
             is off by {:.3e}): the compiler dropped the compensation",
            ctx.adapter_info(),
            err(k),
            got.plain as f64 - exact
        );
    }
    eprintln!(
        "Kahan sums on {}: exact {exact:.6}; plain f32 off by {:.3e} (host {:.3e}); kahan1/2/4 \
         off by {:.1e}/{:.1e}/{:.1e} (bound {bound:.1e}); with a literal zero off by {:.3e} \
         (compensation {:.3e}{})",
        ctx.adapter_info(),
        got.plain as f64 - exact,
        host_plain - exact,
        err(got.kahan1),
        err(got.kahan2),
        err(got.kahan4),
        err(got.literal_zero),
        got.literal_zero.1,
        if got.literal_zero.1 == 0.0 {
            ": dropped by the compiler"
        } else {
            ""
        }
    );
}

/// Guards the GPU against its CPU mirror at f32 rounding. The mirror does the kernels'
/// arithmetic in the same order (the same f32 blocks, fixed-point phases, polynomial sin/cos —
/// no transcendental built-ins —, node interpolation, state recursion and Kahan sums), so the
/// two differ only where the device's compiler rounds differently: contraction of a·b + c into
/// one FMA, and the ramp's division; each ≤ 1 ulp of one operation. The response amplifies
/// those: the state's rounding accumulates in the lightly damped modes over thousands of steps,
/// and the axle-box accelerations cancel ~1e3-fold (kH(η − z)). The size of that, emulated on
/// the CPU by the mirror with every multiply-add fused against the plain mirror, on these runs:
/// ≤ 8.9e-5 per window at the frame points, ≈ 2.9e-4 over the run at the axle boxes (2.7e-3
/// per 0.25 s window, too noisy to hold per window). Measured on llvmpipe (Mesa 22.3.6, LLVM
/// 15): frame points 1.3e-5 worst, axle boxes 6.7e-5 worst. The tolerances leave a hardware GPU
/// that contracts everything 2-3× the emulated spread. A wrong offset, binding, window restore,
/// chunk boundary or ring slot gives 1e-3 and more at every point.
///
/// Short runs keep it cheap on llvmpipe (~1e6 system-steps/s): four 300 m runs of ~16,000 steps
/// (56 dispatches, so chunk boundaries and the node ring are crossed many times) in 0.25 s
/// windows (512 steps, so window ends fall inside and across dispatches), 20-DOF and 15-DOF,
/// dampers at 0 (the least damped systems), one damper out, healthy, two speeds.
#[test]
fn gpu_matches_its_cpu_mirror_to_f32_rounding() {
    // The mirror is the dense kernel's.
    let Some(ctx) = own_context(GpuOptions {
        poison_outputs: true,
        dense_only: true,
        ..GpuOptions::default()
    }) else {
        return;
    };
    let cases = [
        (
            ModelKind::Dof20,
            [0.0; 4],
            track(1.7, false, 31, 0),
            SPEED_KMH,
        ),
        (
            ModelKind::Dof20,
            [1.0, 0.0, 1.0, 1.0],
            track(1.4, true, 31, 1),
            SPEED_KMH,
        ),
        (
            ModelKind::Dof15,
            [1.0; 4],
            track(1.55, false, 31, 2),
            SPEED_KMH,
        ),
        (ModelKind::Dof15, [0.0; 4], track(1.7, false, 31, 0), 120.0),
    ];
    let jobs: Vec<RunJob> = cases
        .iter()
        .map(|(kind, damping, tr, kmh)| job(&system(*kind, *damping), tr, *kmh, 300.0, 0.25))
        .collect();
    let got = ctx.run(&jobs).unwrap_or_else(|e| panic!("GPU: {e}"));
    let (mut worst_frame, mut worst_axle_box) = (0.0f64, 0.0f64);
    for (i, ((j, g), (kind, ..))) in jobs.iter().zip(&got).zip(&cases).enumerate() {
        let want = mirror::simulate(j).unwrap();
        let (gw, mw) = (&g.mean_square, &want.mean_square);
        assert_eq!(gw.len(), mw.len(), "run {i}: windows");
        assert!(gw.len() >= 16, "run {i}: {} windows", gw.len());
        for (pt, name) in kind.point_names().iter().enumerate() {
            let rel = |a: f64, b: f64| (a / b - 1.0).abs();
            if name.starts_with("Bw") {
                // Windows of equal length: the run's mean square is the windows' mean.
                let mean = |w: &Vec<Vec<f64>>| w.iter().map(|r| r[pt]).sum::<f64>();
                let (a, b) = (mean(gw), mean(mw));
                let r = rel(a, b);
                assert!(
                    r <= MIRROR_AXLE_BOX_RTOL,
                    "run {i}, {name} over the run: GPU {a:e} vs mirror {b:e} (relative {r:.2e} \
                     > {MIRROR_AXLE_BOX_RTOL:.0e})"
                );
                worst_axle_box = worst_axle_box.max(r);
            } else {
                for (w, (a, b)) in gw.iter().zip(mw).map(|(a, b)| (a[pt], b[pt])).enumerate() {
                    let r = rel(a, b);
                    assert!(
                        r <= MIRROR_FRAME_RTOL,
                        "run {i}, window {w}, {name}: GPU {a:e} vs mirror {b:e} (relative \
                         {r:.2e} > {MIRROR_FRAME_RTOL:.0e})"
                    );
                    worst_frame = worst_frame.max(r);
                }
            }
        }
    }
    eprintln!(
        "GPU vs mirror, worst relative mean-square difference: frame points {worst_frame:.2e} \
         per window, axle boxes {worst_axle_box:.2e} over the run"
    );
}

// ---------------------------------------------------------------------------------------------
// Fleets: per-wheel inputs (m = 6) and per-vehicle systems.

/// A track with cross-level lines (ratio 0.35).
fn cross_track(sigma_mm: f64, seed: u64, index: u64) -> Arc<track::Realization> {
    let s = TrackSpec {
        cross_level_ratio: 0.35,
        jitter: true,
        ..track_spec(sigma_mm)
    };
    Arc::new(track::realization(&s, seed, index))
}

/// Vehicle `v` of a small fleet: masses, stiffnesses and dampers spread by a few percent.
fn fleet_vehicle(v: usize) -> VehicleParams {
    let p = VehicleParams::default();
    let f = |k: usize| 1.0 + 0.04 * ((v as f64 * 0.618_034 + k as f64 * 0.29).fract() - 0.5);
    VehicleParams {
        carbody_mass: p.carbody_mass * f(0),
        bogie_mass: p.bogie_mass * f(1),
        secondary_stiffness: p.secondary_stiffness * f(2),
        secondary_damping: p.secondary_damping * f(3),
        primary_stiffness: p.primary_stiffness * f(4),
        primary_damping: p.primary_damping * f(5),
        ..p
    }
}

/// Guards the cross-level input of the GPU (the second node sequence, its lines after the
/// centreline's, the delays of wheelsets 1 and 2): h and ḣ under both front wheelsets over a
/// 1 km run agree with the f64 reference input (`InputGen` with per-wheel inputs) as closely
/// as the centreline does, and the centreline is unchanged by the cross-level lines' presence.
#[test]
fn cross_level_nodes_reproduce_the_reference_input() {
    let tr = cross_track(1.6, 8, 1);
    let (_, sys) = per_wheel(&VehicleParams::default(), [1.0; 4]);
    let j = job(&sys, &tr, SPEED_KMH, 1000.0, 0.0);
    let ps = layout::pack_track_input_with(&tr, j.speed_mps, DT_S, j.delays_m, true);
    assert!(ps.params.cross_count > 0);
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
    let mut gen = InputGen::with_inputs(&tr, j.speed_mps, DT_S, j.delays_m, Inputs::PerWheel);
    let mut w = [0.0; 12];
    let (mut err, mut ms) = ([0.0f64; 4], [0.0f64; 4]);
    for n in 0..n_steps {
        gen.next_into(&mut w);
        for ch in 0..6 {
            let (wheel, p) = if ch < 4 { (ch, 0) } else { (ch - 4, 1) };
            let node = |i: u32| nodes[i as usize][p];
            let (e, de) = mirror::wheel_input(&ps.params, &node, n, wheel);
            let k = 2 * p;
            err[k] = err[k].max((e as f64 - w[ch]).abs());
            err[k + 1] = err[k + 1].max((de as f64 - w[6 + ch]).abs());
            ms[k] += w[ch] * w[ch];
            ms[k + 1] += w[6 + ch] * w[6 + ch];
        }
    }
    for (q, (name, tol, count)) in [
        ("η", 1e-5, 4.0),
        ("η̇", 3e-4, 4.0),
        ("h", 1e-5, 2.0),
        ("ḣ", 3e-4, 2.0),
    ]
    .into_iter()
    .enumerate()
    {
        let rms = (ms[q] / (count * n_steps as f64)).sqrt();
        eprintln!("{name}: worst error {:.2e} of the RMS", err[q] / rms);
        assert!(
            err[q] < tol * rms,
            "{name}: worst error {:e} vs RMS {rms:e}",
            err[q]
        );
    }
}

/// Guards the fleet layout's planning (no GPU needed): runs of distinct systems that pass the
/// f32 modal gate share workgroups (8 lanes per run, 8 runs per 64-invocation workgroup: 21
/// runs of 21 systems take 24 slots, not 21 workgroups), a system that fails it (all primary
/// dampers at 0) runs dense in a workgroup of its own, and the dense-only layout puts every
/// system in its own workgroup.
#[test]
fn fleet_layout_packs_runs_of_distinct_systems() {
    let mut jobs: Vec<RunJob> = (0..21)
        .map(|v| {
            let (_, sys) = per_wheel(&fleet_vehicle(v), [1.0; 4]);
            job(&sys, &cross_track(1.5, 4, v as u64), SPEED_KMH, 300.0, 0.0)
        })
        .collect();
    let (_, zero) = per_wheel(&VehicleParams::default(), [0.0; 4]);
    jobs.push(job(&zero, &cross_track(1.5, 4, 99), SPEED_KMH, 300.0, 0.0));
    let kl = KernelLayout {
        step_wg: 16,
        fleet: Some((8, 64)),
        loop_budget: true,
        chunk_steps: None,
        force_dense: false,
        covariance: true,
    };
    let plan = Schedule::with_layout(&jobs, 0, &kl, 65_535).unwrap();
    assert_eq!(plan.classes.len(), 2, "{:?}", plan.classes);
    for (i, k) in plan.kernel_of_job.iter().enumerate() {
        let want = if i < 21 { Kernel::Modal } else { Kernel::Dense };
        assert_eq!(*k, want, "run {i}");
    }
    let modal = plan
        .classes
        .iter()
        .find(|c| c.kernel == Kernel::Modal)
        .unwrap();
    assert_eq!(modal.class.state_blocks, 20, "40 states in 20 modal blocks");
    assert_eq!(modal.class.input_blocks, 3, "m = 6: three input blocks");
    assert_eq!(modal.wg_count, 3, "21 runs in workgroups of 8");
    assert_eq!(
        plan.slots(),
        16 + 24,
        "one dense workgroup, three fleet workgroups"
    );
    // The dense class with its 91 pair sums per step sets the chunk (the fleet kernel's alone
    // would be ~440 steps): ~150 steps, still far from a launch per step.
    assert!(plan.chunk_steps >= 100, "chunk {}", plan.chunk_steps);

    let dense = Schedule::with_layout(&jobs, 0, &KernelLayout::dense(16, None), 65_535).unwrap();
    assert!(dense.kernel_of_job.iter().all(|k| *k == Kernel::Dense));
    assert_eq!(dense.slots(), 22 * 16, "a workgroup per system");
}

/// Guards batch sizing: 65,537 runs with a 65,536-run cap become two even batches, not
/// 65,536 + 1, and a cap the runs fit in gives one batch.
#[test]
fn batches_are_even_without_a_tiny_tail() {
    let j = job(
        &system(ModelKind::Dof15, [1.0; 4]),
        &track(1.5, false, 1, 0),
        SPEED_KMH,
        300.0,
        0.0,
    );
    let jobs = vec![j; 65_537];
    // A device whose buffers and bindings may reach 2 GiB.
    let split = |jobs: &[RunJob]| {
        railfault::gpu::schedule::split_batches(jobs, 65_536, 400, true, &[], 1 << 31).unwrap()
    };
    let b = split(&jobs);
    assert_eq!(b, vec![0..32_769, 32_769..65_537]);
    let b = split(&jobs[..1000]);
    assert_eq!(b, vec![0..1000]);
}

/// Guards the fleet kernel on the GPU against the f64 reference engine (an independent method:
/// dense f64 stepping of the physical state, exact input): 20 vehicles, each its own 20-DOF
/// system with per-wheel inputs on its own cross-level track (ratio 0.35), 1 km at 137 km/h in
/// 2 s windows, at speeds from 120 to 158 km/h (so the runs of a workgroup end in different
/// dispatches: a run that has ended must not write into its neighbour's sums), plus one
/// dense-kernel system (primary dampers at 0) in the same batch; every window and point within
/// 1e-3, outputs poisoned. It runs with the adapter's lanes per run, again with 4 (on llvmpipe's
/// 8-wide subgroups: two runs per subgroup, 5 blocks and 2 outputs per lane, the layout of a
/// 4-wide adapter), so the layout is exercised whatever the CI adapter's subgroup, and with
/// 300-step dispatches.
#[test]
fn gpu_fleet_of_per_vehicle_systems_matches_cpu() {
    let mut jobs: Vec<RunJob> = (0..20)
        .map(|v| {
            let damping = if v % 5 == 3 {
                [1.0, 0.5, 1.0, 1.0]
            } else {
                [1.0; 4]
            };
            let (_, sys) = per_wheel(&fleet_vehicle(v), damping);
            // Speeds differ, so runs of one workgroup end in different dispatches.
            let kmh = 120.0 + 2.0 * v as f64;
            job(&sys, &cross_track(1.55, 12, v as u64), kmh, 1000.0, 2.0)
        })
        .collect();
    let (_, zero) = per_wheel(&VehicleParams::default(), [0.0; 4]);
    jobs.push(job(
        &zero,
        &cross_track(1.55, 12, 50),
        SPEED_KMH,
        1000.0,
        2.0,
    ));
    let want = cpu(&jobs);
    // 16 lanes where the subgroup holds them (not llvmpipe's 8), never more than it does.
    assert_eq!(layout::fleet_lanes_up_to(16, 32), 16);
    assert_eq!(layout::fleet_lanes_up_to(16, 8), 8);
    assert_eq!(layout::fleet_lanes_up_to(12, 32), 8);
    // The toggles: lanes, chunk, and the trusted modules (no runtime checks) agree alike. The
    // chunking changes no run's arithmetic: 300-step chunks, chunks of 1, 37, 300, 5 and 250
    // steps in turn (every boundary of the default's moved, one-step chunks included) and chunks
    // paced to 2 ms of device time give the default's results bit for bit.
    let mut default: Option<Vec<RunOutput>> = None;
    for (lanes, chunks, trusted) in [
        (None, Chunks::Auto, false),
        (Some(4), Chunks::Auto, false),
        (None, Chunks::Steps(300), false),
        (None, Chunks::Cycle(vec![1, 37, 300, 5, 250]), false),
        (None, Chunks::PacedMs(2.0), false),
        (Some(16), Chunks::Auto, true),
    ] {
        let Some(ctx) = own_context(GpuOptions {
            poison_outputs: true,
            fleet_lanes: lanes,
            chunks: chunks.clone(),
            trusted_shaders: trusted,
            ..GpuOptions::default()
        }) else {
            return;
        };
        let chunk = &chunks;
        let kl = ctx.kernel_layout();
        let Some((l, _)) = kl.fleet else {
            eprintln!(
                "no subgroup operations on {}: every run is dense",
                ctx.adapter_info()
            );
            let got = ctx.run(&jobs).unwrap_or_else(|e| panic!("GPU: {e}"));
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_rms_close(g, w, RMS_RTOL, &format!("dense run {i}"));
            }
            return;
        };
        // The 14-point systems of the 20 vehicles run modal, the last system dense.
        let plan = Schedule::with_layout(&jobs, 0, &kl, 65_535).unwrap();
        for (k, kernel) in plan.kernel_of_job.iter().enumerate() {
            let want = if k < 20 { Kernel::Modal } else { Kernel::Dense };
            assert_eq!(*kernel, want, "job {k}");
        }
        let got = ctx
            .run(&jobs)
            .unwrap_or_else(|e| panic!("GPU, {l} lanes per run: {e}"));
        let ran = ctx.last_batch_chunks();
        assert_eq!(
            ran.iter().map(|&n| n as u64).sum::<u64>(),
            plan.total_steps as u64,
            "{chunk:?}: the chunks cover the batch"
        );
        if let Chunks::Cycle(c) = chunk {
            let want: Vec<u32> = c.iter().cycle().take(ran.len() - 1).copied().collect();
            assert_eq!(&ran[..ran.len() - 1], &want[..], "the cycle's lengths");
        }
        if lanes.is_none() && !trusted {
            match &default {
                None => default = Some(got.clone()),
                Some(d) => assert!(
                    got == *d,
                    "{chunk:?} ({} chunks) changed a run's bits",
                    ran.len()
                ),
            }
        }
        let (mut worst, mut worst_cov) = (0.0f64, 0.0f64);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            let what =
                format!("fleet run {i}, {l} lanes per run, chunk {chunk:?}, trusted {trusted}");
            worst = worst.max(assert_rms_close(g, w, RMS_RTOL, &what));
            worst_cov = worst_cov.max(assert_cov_close(g, w, &what));
        }
        eprintln!(
            "fleet GPU ({l} lanes per run, chunks {chunk:?}: {} of {} to {} steps, trusted {trusted}, {}) vs \
             CPU f64: worst relative RMS difference {worst:.2e}, covariance {worst_cov:.2e} of \
             √(C_ii C_jj)",
            ran.len(),
            ran.iter().min().unwrap_or(&0),
            ran.iter().max().unwrap_or(&0),
            ctx.adapter_info()
        );
    }
}

/// The acceptance test for fleets: the same fleet sweep (per-vehicle primary dampers, secondary
/// stiffness and payload, cross-level ratio 0.35, damper faults) on both engines gives the same
/// rows — keys exactly, every point's RMS within 1e-3.
#[test]
fn gpu_fleet_sweep_rows_equal_cpu_sweep_rows() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("gpu_vs_cpu_fleet_sweep");
    let _ = std::fs::remove_dir_all(&dir);
    let args = [
        "--set",
        "sweep.realizations=4",
        "--set",
        "sweep.dampers=[\"c11\",\"c22\"]",
        "--set",
        "sweep.reductions=[0.5,1.0]",
        "--set",
        "sweep.window_s=5",
        "--set",
        "sweep.seed=5",
        "--set",
        "track.length_m=800",
        "--set",
        "track.jitter=true",
        "--set",
        "track.cross_level_ratio=0.35",
        "--set",
        "fleet.vehicles=4",
        "--set",
        "fleet.primary_damping={dist=\"lognormal\", median=1.0, cv=0.1}",
        "--set",
        "fleet.secondary_stiffness={dist=\"uniform\", min=0.95, max=1.05}",
        "--set",
        "fleet.payload_kg={dist=\"uniform\", min=0, max=6400}",
        "--set",
        "sweep.speed_kmh={dist=\"uniform\", min=120, max=150}",
        "--set",
        "sweep.sigma_mm={dist=\"lognormal\", median=1.55, cv=0.12}",
    ];
    compare_sweep_rows(&dir, &args, "fleet sweep");
}

/// Guards the window covariance's left-minus-right features on the GPU against the f64
/// reference engine. With rails that differ only slightly (cross-level ratio 0.01, so the roll
/// of the frame and the axle boxes is a few percent of their vertical motion), roll1 (B11 −
/// B12), box_roll1 (Bw11 − Bw12) and the twist (Bw11 − Bw12 − Bw21 + Bw22) keep 1e-3 in every
/// window: the kernels output the mirror pairs' half-sums and half-differences (their rows
/// formed in f64) and accumulate (y_i − y_j)², so nothing cancels in f32. With identical rails
/// (an idealized healthy vehicle, whose roll is zero) the features stay below 1e-6 of B11's RMS,
/// as the CPU engine's do. The same runs with the basis switched off (no mirror pairs) are
/// printed for comparison: what f32 cancellation would leave.
#[test]
fn gpu_left_minus_right_features_keep_their_digits() {
    let Some(ctx) = shared_context() else {
        return;
    };
    let features: [(&str, &[(usize, f64)]); 3] = [
        ("roll1", &[(0, 1.0), (4, -1.0)]),
        ("box_roll1", &[(2, 1.0), (6, -1.0)]),
        ("twist", &[(2, 1.0), (6, -1.0), (3, -1.0), (7, 1.0)]),
    ];
    let rms_of = |out: &RunOutput, w: usize, terms: &[(usize, f64)]| {
        let cov = &out.covariance.as_ref().expect("covariance")[w];
        // wᵀCw of a zero feature may round below zero; a sweep clamps it the same way.
        railfault::engine::combination_mean_square(cov, out.mean_square[w].len(), terms)
            .max(0.0)
            .sqrt()
    };
    let (_, sys) = per_wheel(&VehicleParams::default(), [1.0; 4]);
    let mut plain = (*sys).clone();
    plain.mirror.clear();
    let plain = Arc::new(plain);
    let slight = |index: u64| {
        let s = TrackSpec {
            cross_level_ratio: 0.01,
            ..track_spec(1.5)
        };
        Arc::new(track::realization(&s, 41, index))
    };
    let jobs: Vec<RunJob> = (0..2)
        .map(|i| job(&sys, &slight(i), SPEED_KMH, 1000.0, 2.0))
        .chain((0..2).map(|i| job(&sys, &track(1.5, false, 41, i), SPEED_KMH, 1000.0, 2.0)))
        .collect();
    let want = cpu(&jobs);
    let got = ctx.run(&jobs).unwrap_or_else(|e| panic!("GPU: {e}"));
    let plain_jobs: Vec<RunJob> = jobs
        .iter()
        .map(|j| RunJob {
            system: plain.clone(),
            ..j.clone()
        })
        .collect();
    let without = ctx.run(&plain_jobs).unwrap_or_else(|e| panic!("GPU: {e}"));
    for (name, terms) in features {
        let (mut worst, mut worst_plain, mut ideal) = (0.0f64, 0.0f64, 0.0f64);
        for (i, ((g, w), p)) in got.iter().zip(&want).zip(&without).enumerate() {
            for win in 0..w.mean_square.len() {
                let b11 = w.mean_square[win][0].sqrt();
                let (a, b, c) = (
                    rms_of(g, win, terms),
                    rms_of(w, win, terms),
                    rms_of(p, win, terms),
                );
                if i < 2 {
                    assert!(
                        b > 1e-3 * b11,
                        "{name}: the rails differ, so it is not zero ({b:e})"
                    );
                    let rel = (a / b - 1.0).abs();
                    assert!(
                        rel <= RMS_RTOL,
                        "run {i}, window {win}, {name}: GPU {a:e} vs CPU {b:e} ({rel:.2e} relative)"
                    );
                    worst = worst.max(rel);
                    worst_plain = worst_plain.max((c / b - 1.0).abs());
                } else {
                    assert!(
                        a <= 1e-6 * b11 && b <= 1e-6 * b11,
                        "run {i}, window {win}, {name} of an idealized vehicle: GPU {a:e}, CPU \
                         {b:e}, B11 {b11:e}"
                    );
                    ideal = ideal.max(c / b11);
                }
            }
        }
        eprintln!(
            "{name}: GPU vs CPU f64 at cross-level ratio 0.01: worst {worst:.2e} relative \
             ({worst_plain:.2e} without the half-sum/difference outputs); identical rails: \
             without them {ideal:.2e} of B11's RMS"
        );
    }
}

/// Guards the host's back-transform of the window covariance (no GPU needed): the covariance
/// of the half-sums and half-differences of the mirror pairs, T Σ Tᵀ of a random positive
/// definite Σ of 14 points, comes back to Σ (to 1e-12), whatever the pairs.
#[test]
fn covariance_of_half_sums_and_differences_comes_back_to_the_points() {
    use nalgebra::DMatrix;
    let p = 14;
    let a = DMatrix::from_fn(p, p, |i, j| ((i * p + j) as f64 * 0.731).sin());
    let sigma = &a * a.transpose() + DMatrix::identity(p, p);
    for pairs in [vec![], vec![(0, 4), (1, 5), (2, 6), (3, 7)], vec![(13, 2)]] {
        let t = railfault::gpu::layout::output_rows(&DMatrix::identity(p, p), &pairs);
        let prime = &t * &sigma * t.transpose();
        let packed: Vec<f64> = railfault::engine::pairs(p)
            .map(|(i, j)| prime[(i, j)])
            .collect();
        let back = railfault::gpu::layout::PointsBasis::new(p, &pairs).covariance(&packed);
        for (k, (i, j)) in railfault::engine::pairs(p).enumerate() {
            assert!(
                (back[k] - sigma[(i, j)]).abs() <= 1e-12 * sigma[(i, i)].max(sigma[(j, j)]),
                "pairs {pairs:?}, ({i}, {j}): {} vs {}",
                back[k],
                sigma[(i, j)]
            );
        }
    }
}
