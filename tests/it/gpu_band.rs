//! The GPU engine's band filters: the f32 algorithm (its CPU mirror) against the f64 reference
//! engine, the GPU against the mirror at f32 rounding and against the CPU engine, a GPU sweep's
//! band feature columns against a CPU sweep's, and the band plans the kernels refuse.
//!
//! The runs: the 20-DOF model with per-wheel inputs on rails that differ (cross-level ratio
//! 0.3, the secondary at ±2 m so that the roll is real, c12 at half its damping), short tracks
//! (llvmpipe runs ~1e6 system-steps/s), 2 s windows. The band sets: the built-in family's
//! (4–9 Hz on the front bogie's eight frame points and axle boxes, `sweep::features`) and a
//! 5–8 Hz set on B11 and B12, whose band RMS of B11 − B12 is the left-minus-right feature.
//!
//! Tolerances (band RMS, relative, every window, every point of a set and every left-minus-right
//! difference):
//! * mirror (f32) vs reference (f64): [`BAND_RTOL`] = 1e-3, the and the broadband
//!   engine's (tests/it/gpu.rs `RMS_RTOL`): the f32 blocks of Φ − I perturb the outputs by ~1e-4
//!   at most (the axle boxes), ~1e-6 on the frame, and the filters in their A − I form add
//!   ≤ 2e-7 to the band RMS (src/gpu/band.rs; the direct form in f32 would add 9e-5 to 4e-4 on
//!   its own).
//! * GPU vs mirror: [`MIRROR_BAND_RTOL`] = 2e-4 per window (the frame points' tolerance of the
//!   broadband mirror test, tests/it/gpu.rs `MIRROR_FRAME_RTOL`): the two do the same f32
//!   operations and differ only by the device compiler's FMA contraction, which the lightly
//!   damped modes amplify. The broadband axle boxes are held only over the whole run (their
//!   per-window spread, 2.7e-3 emulated, comes from the axle-box cancellation at high
//!   frequencies); in 4–9 Hz the band keeps little of it: measured on llvmpipe, 2.3e-6 at the
//!   frame points and 6.7e-5 at the axle boxes per window, so one per-window tolerance holds
//!   every channel with a margin of 3.
//! * GPU vs reference: [`BAND_RTOL`], both kernels (dense and modal).

use std::sync::Arc;

use railfault::engine::band::BandSet;
use railfault::engine::reference::ReferenceBackend;
use railfault::engine::{combination_mean_square, Backend, DiscreteSystem, RunJob, RunOutput};
use railfault::gpu::{mirror, Chunks, GpuError, GpuOptions};
use railfault::model::{ModelKind, VehicleParams};
use railfault::scenario::features;
use railfault::sweep::features::FeaturePlan;
use railfault::track::{self, TrackSpec};

use crate::cli::{run, scratch, text};
use crate::common::{job, per_wheel, track_spec, DT_S};
use crate::gpu::{compare_sweep_rows, own_context};

/// Band RMS of the f32 engine (mirror or GPU) against the f64 reference engine (module docs).
const BAND_RTOL: f64 = 1e-3;
/// Band RMS of the GPU against its f32 mirror (module docs).
const MIRROR_BAND_RTOL: f64 = 2e-4;

fn rails_system() -> Arc<DiscreteSystem> {
    let p = VehicleParams {
        secondary_lateral_base: 2.0,
        ..VehicleParams::default()
    };
    per_wheel(&p, [1.0, 0.5, 1.0, 1.0]).1
}

fn rails_track(index: u64) -> Arc<track::Realization> {
    let spec = TrackSpec {
        cross_level_ratio: 0.3,
        ..track_spec(1.55)
    };
    Arc::new(track::realization(&spec, 23, index))
}

/// The runs of the comparisons: three tracks, two speeds, `length_m` each, 2 s windows.
fn rails_jobs(length_m: f64) -> Vec<RunJob> {
    let sys = rails_system();
    [(0, 137.0), (1, 137.0), (2, 120.0)]
        .iter()
        .map(|&(i, kmh)| job(&sys, &rails_track(i), kmh, length_m, 2.0))
        .collect()
}

/// The built-in 20-DOF band set (4–9 Hz, eight points) and a 5–8 Hz set on B11 and B12.
fn band_sets() -> Vec<BandSet> {
    let builtin = features::builtin(ModelKind::Dof20, None).expect("built-ins resolve");
    let mut sets = FeaturePlan::new(builtin, DT_S).bands().to_vec();
    assert_eq!(sets.len(), 1, "the built-in family has one band");
    sets.push(BandSet {
        band_hz: [5.0, 8.0],
        points: vec![0, 4],
    });
    sets
}

/// A compared quantity: its name and its terms over a set's points.
type Quantity = (String, Vec<(usize, f64)>);

/// The quantities compared, per set: each point alone and the left-minus-right differences the
/// set holds.
fn quantities(sets: &[BandSet]) -> Vec<Vec<Quantity>> {
    let names = ModelKind::Dof20.point_names();
    sets.iter()
        .map(|s| {
            let at = |q: usize| s.points.iter().position(|&x| x == q);
            let mut out: Vec<Quantity> = s
                .points
                .iter()
                .enumerate()
                .map(|(k, &q)| (names[q].to_string(), vec![(k, 1.0)]))
                .collect();
            for &(l, r) in ModelKind::Dof20.mirror_pairs() {
                if let (Some(a), Some(b)) = (at(l), at(r)) {
                    out.push((
                        format!("{} - {}", names[l], names[r]),
                        vec![(a, 1.0), (b, -1.0)],
                    ));
                }
            }
            out
        })
        .collect()
}

/// The band RMS of `terms` in set `set`, window `w`.
fn band_rms(out: &RunOutput, sets: &[BandSet], set: usize, w: usize, t: &[(usize, f64)]) -> f64 {
    let cov = &out.band_covariance[set][w];
    combination_mean_square(cov, sets[set].points.len(), t)
        .max(0.0)
        .sqrt()
}

/// Every band quantity of `got` within `rtol` of `want`'s, every run, set and window; checks the
/// layout (sets, windows, packed pairs) on the way and returns the worst relative difference,
/// printing the worst of each set's frame points, axle boxes and differences.
#[track_caller]
fn assert_bands_close(
    got: &[RunOutput],
    want: &[RunOutput],
    sets: &[BandSet],
    rtol: f64,
    what: &str,
) -> f64 {
    let qs = quantities(sets);
    let mut worst = 0.0f64;
    // Per set: frame points, axle boxes, left-minus-right differences.
    let mut by_kind = vec![[0.0f64; 3]; sets.len()];
    for (run, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(
            g.band_covariance.len(),
            sets.len(),
            "{what} run {run}: sets"
        );
        for (set, s) in sets.iter().enumerate() {
            let (gs, ws) = (&g.band_covariance[set], &w.band_covariance[set]);
            assert_eq!(gs.len(), ws.len(), "{what} run {run} set {set}: windows");
            assert_eq!(
                gs.len(),
                g.mean_square.len(),
                "{what}: a band row per window"
            );
            for (win, row) in gs.iter().enumerate() {
                assert_eq!(
                    row.len(),
                    railfault::engine::pair_count(s.points.len()),
                    "{what}: packed pairs"
                );
                for (name, t) in &qs[set] {
                    let (a, b) = (
                        band_rms(g, sets, set, win, t),
                        band_rms(w, sets, set, win, t),
                    );
                    let rel = (a / b - 1.0).abs();
                    assert!(
                        rel <= rtol,
                        "{what}, run {run}, [{}, {}] Hz, window {win}, {name}: {a:e} vs {b:e} \
                         m/s² ({rel:.2e} relative > {rtol:.0e})",
                        s.band_hz[0],
                        s.band_hz[1]
                    );
                    worst = worst.max(rel);
                    let kind = if name.contains(" - ") {
                        2
                    } else {
                        name.starts_with("Bw") as usize
                    };
                    by_kind[set][kind] = by_kind[set][kind].max(rel);
                }
            }
        }
    }
    for (s, [frame, boxes, diff]) in sets.iter().zip(&by_kind) {
        eprintln!(
            "{what}, [{}, {}] Hz: worst relative band RMS difference {frame:.2e} (frame points), \
             {boxes:.2e} (axle boxes), {diff:.2e} (left minus right)",
            s.band_hz[0], s.band_hz[1]
        );
    }
    worst
}

/// Guards the f32 algorithm of the band filters without a GPU: the mirror of the dense kernel
/// (outputs in the half-sum/difference basis the GPU uses with the covariance, the filters in
/// their A − I form, the Kahan sums of z² and (z_i − z_j)², the host's forming) against the f64
/// reference engine's scipy-form filters, within [`BAND_RTOL`] (module docs) on every point
/// and left-minus-right difference of both sets, every window of three 600 m runs; the
/// broadband outputs on the way within the same; and again on the points themselves (no mirror
/// pairs: what the kernels filter without the window covariance, `GpuOptions::skip_covariance`).
#[test]
fn mirror_band_covariance_matches_the_f64_engine() {
    let jobs = rails_jobs(600.0);
    let sets = band_sets();
    let want = ReferenceBackend
        .run_bands(&jobs, &sets)
        .expect("CPU engine");
    let mut worst = [0.0f64; 2];
    for (k, covariance) in [true, false].into_iter().enumerate() {
        let got: Vec<RunOutput> = jobs
            .iter()
            .map(|j| mirror::simulate_bands(j, &sets, covariance).expect("mirror"))
            .collect();
        assert!(got[0].mean_square.len() >= 5, "windows");
        assert_eq!(got[0].covariance.is_some(), covariance);
        let what = format!("mirror vs CPU f64 (covariance {covariance})");
        worst[k] = assert_bands_close(&got, &want, &sets, BAND_RTOL, &what);
        for (g, w) in got.iter().zip(&want) {
            crate::gpu::assert_rms_close(g, w, BAND_RTOL, "mirror broadband");
        }
    }
    eprintln!(
        "mirror (f32) vs CPU f64: worst relative band RMS difference {:.2e} (half-sums and \
         differences, as with the covariance), {:.2e} (the points)",
        worst[0], worst[1]
    );
}

/// Guards the band filters on the GPU, both step kernels, on the runs of the mirror test (600 m,
/// so ~30,000 steps: a hundred and more dispatches carry the filter states and window sums
/// across chunk boundaries), outputs poisoned: the dense kernel against its CPU mirror within
/// [`MIRROR_BAND_RTOL`] per window, both kernels against the f64 reference engine within
/// [`BAND_RTOL`], and the broadband mean squares and covariance bit for bit those of the same
/// batch without band sets (the bands add work, they change none of the recursion's); and
/// both kernels' results bit for bit the same in irregular chunks.
#[test]
fn gpu_band_covariance_matches_the_mirror_and_the_cpu() {
    let Some(dense) = own_context(GpuOptions {
        poison_outputs: true,
        dense_only: true,
        ..GpuOptions::default()
    }) else {
        return;
    };
    let Some(modal) = own_context(GpuOptions {
        poison_outputs: true,
        ..GpuOptions::default()
    }) else {
        return;
    };
    eprintln!("GPU adapter: {}", dense.adapter_info());
    let jobs = rails_jobs(600.0);
    let sets = band_sets();
    let want = ReferenceBackend
        .run_bands(&jobs, &sets)
        .expect("CPU engine");
    let mirrored: Vec<RunOutput> = jobs
        .iter()
        .map(|j| mirror::simulate_bands(j, &sets, true).expect("mirror"))
        .collect();
    let got = dense
        .run_with_bands(&jobs, &sets)
        .unwrap_or_else(|e| panic!("GPU dense: {e}"));
    let vs_mirror = assert_bands_close(&got, &mirrored, &sets, MIRROR_BAND_RTOL, "dense vs mirror");
    let dense_cpu = assert_bands_close(&got, &want, &sets, BAND_RTOL, "dense GPU vs CPU f64");
    let dense_got = got.clone();
    let plain = dense
        .run(&jobs)
        .unwrap_or_else(|e| panic!("GPU dense: {e}"));
    for (g, p) in got.iter().zip(&plain) {
        assert_eq!(
            g.mean_square, p.mean_square,
            "the bands leave the mean squares alone"
        );
        assert_eq!(g.covariance, p.covariance, "and the covariance");
    }
    let plan = railfault::gpu::schedule::Schedule::with_bands(
        &jobs,
        0,
        &modal.kernel_layout(),
        &sets,
        65_535,
    )
    .unwrap();
    let kernel = plan.kernel_of_job[0];
    let got = modal
        .run_with_bands(&jobs, &sets)
        .unwrap_or_else(|e| panic!("GPU {kernel:?}: {e}"));
    let modal_cpu = assert_bands_close(&got, &want, &sets, BAND_RTOL, "modal GPU vs CPU f64");
    // The band states cross chunk boundaries exactly: chunks of 1, 29, 122, 3 and 90 steps in
    // turn give both kernels' results bit for bit.
    for (dense_only, default) in [(false, &got), (true, &dense_got)] {
        let Some(cycled) = own_context(GpuOptions {
            poison_outputs: true,
            dense_only,
            chunks: Chunks::Cycle(vec![1, 29, 122, 3, 90]),
            ..GpuOptions::default()
        }) else {
            return;
        };
        let again = cycled
            .run_with_bands(&jobs, &sets)
            .unwrap_or_else(|e| panic!("GPU, cycled chunks: {e}"));
        assert!(
            again == *default,
            "dense only {dense_only}: cycled chunks changed a run's bits"
        );
    }
    eprintln!(
        "band RMS, worst relative difference: dense GPU vs mirror {vs_mirror:.2e}, dense GPU vs \
         CPU f64 {dense_cpu:.2e}, {kernel:?} kernel GPU vs CPU f64 {modal_cpu:.2e}"
    );
}

/// Guards the sweep path on the GPU: the same small sweep of the 20-DOF model on rails that
/// differ (cross-level 0.3, the secondary at ±2 m; healthy and c11 out, 2 realizations of 500 m,
/// 2 s windows) on both engines writes the same runs.csv, the built-in band-limited features
/// (band RMS of the points and of the left-minus-right differences, correlations,
/// transmissibility ratios) included, every column within the GPU tolerance of
/// `compare_sweep_rows` (1e-3 relative).
#[test]
fn gpu_sweep_band_features_equal_cpu_sweep() {
    let dir = scratch("gpu_vs_cpu_band_sweep");
    let args = [
        "--set",
        "sweep.realizations=2",
        "--set",
        "sweep.dampers=[\"c11\"]",
        "--set",
        "sweep.reductions=[1.0]",
        "--set",
        "sweep.window_s=2",
        "--set",
        "sweep.seed=19",
        "--set",
        "track.length_m=500",
        "--set",
        "track.cross_level_ratio=0.3",
        "--set",
        "vehicle.secondary_lateral_base=2.0",
    ];
    if let Some(rows) = compare_sweep_rows(&dir, &args, "band sweep") {
        let header = std::fs::read_to_string(dir.join("gpu").join("runs.csv")).unwrap();
        let header = header.lines().next().unwrap().to_string();
        for f in ["band_B11", "band_roll1", "corr_left", "trans22"] {
            assert!(header.split(',').any(|c| c == f), "{f} in {header}");
        }
        assert!(rows >= 2 * 2 * 3, "{rows} rows");
    }
}

/// Four band sets whose channels (each point with its mirror partner) come to 17, one past
/// `gpu::band::BAND_CHANNELS_MAX`.
const TOO_MANY_CHANNELS: &[&str] = &[
    "--set",
    "features.a={ expr = \"B11 - B12 + B21 - B22 + Bw11\", band_hz = [4.0, 9.0] }",
    "--set",
    "features.b={ expr = \"B21 + Bw21\", band_hz = [5.0, 8.0] }",
    "--set",
    "features.c={ expr = \"B11 + B3 + B4\", band_hz = [3.0, 10.0] }",
    "--set",
    "features.d={ expr = \"Bw11 + C1\", band_hz = [2.0, 12.0] }",
];

/// Guards the limits: a band plan past the kernels' (more than 16 channels over all sets, a
/// point counted with its mirror partner, or more than 120 pairs) is refused with the typed
/// error naming the plan: by the GPU context before any batch runs (`GpuError::Unsupported`,
/// and `EngineError::Unsupported` through the backend), and by `railfault sweep --backend gpu`
/// before a device is opened (exit 2, naming the band plan and the CPU engine); `auto` takes the
/// CPU engine and says why. The context part needs a Vulkan device; the command's does not.
#[test]
fn band_plans_past_the_kernels_limits_are_refused() {
    let d = scratch("gpu-band-limits");
    let mut args = vec!["sweep", "--backend", "gpu", "--quiet", "--out"];
    let out = d.join("gpu");
    args.push(out.to_str().unwrap());
    args.extend_from_slice(TOO_MANY_CHANNELS);
    let o = run(&args);
    let msg = text(&o);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("17 channels") && msg.contains("at most 16") && msg.contains("--backend cpu"),
        "{msg}"
    );
    assert!(!msg.contains("panicked"), "{msg}");
    let auto = d.join("auto");
    let o = run(&[
        "sweep",
        "--backend",
        "auto",
        "--out",
        auto.to_str().unwrap(),
        "--set",
        "sweep.realizations=1",
        "--set",
        "sweep.dampers=[\"c11\"]",
        "--set",
        "sweep.reductions=[1.0]",
        "--set",
        "track.length_m=300",
        "--set",
        "sweep.window_s=2",
        TOO_MANY_CHANNELS[0],
        TOO_MANY_CHANNELS[1],
        TOO_MANY_CHANNELS[2],
        TOO_MANY_CHANNELS[3],
        TOO_MANY_CHANNELS[4],
        TOO_MANY_CHANNELS[5],
        TOO_MANY_CHANNELS[6],
        TOO_MANY_CHANNELS[7],
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("auto takes the CPU engine") && text(&o).contains("17 channels"),
        "{}",
        text(&o)
    );

    let Some(ctx) = own_context(GpuOptions::default()) else {
        return;
    };
    let jobs = rails_jobs(300.0);
    let all: Vec<usize> = (0..ModelKind::Dof20.point_names().len()).collect();
    let one = BandSet {
        band_hz: [4.0, 9.0],
        points: all,
    };
    assert!(
        railfault::gpu::band::BandChannels::new(std::slice::from_ref(&one), 14, &[]).is_ok(),
        "14 channels and 91 pairs fit"
    );
    let two = [
        one.clone(),
        BandSet {
            band_hz: [5.0, 8.0],
            ..one
        },
    ];
    match ctx.run_with_bands(&jobs, &two) {
        Err(p) => match *p.error {
            GpuError::Unsupported { run, ref why } => {
                assert_eq!(run, 0);
                assert!(p.finished.is_empty(), "refused before any batch");
                assert!(
                    why.contains("28 channels")
                        && why.contains("182 pairs")
                        && why.contains("[5, 8] Hz on 14 points"),
                    "{why}"
                );
            }
            ref other => panic!("expected Unsupported, got {other}"),
        },
        Ok(_) => panic!("a 28-channel band plan ran"),
    }
    let backend = railfault::gpu::GpuBackend::from_context(Arc::new(ctx));
    assert!(backend.bands());
    match backend.run_bands(&jobs, &two) {
        Err(railfault::engine::EngineError::Unsupported { why, .. }) => {
            assert!(why.contains("28 channels"), "{why}")
        }
        other => panic!("expected EngineError::Unsupported, got {other:?}"),
    }
}
