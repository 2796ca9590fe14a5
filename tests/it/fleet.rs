//! The realistic fleet against independent truths: the cross-level process against its
//! spectrum, the time engine with per-wheel inputs against the closed form, the spectral mean
//! square against the Monte Carlo mean, the paper's model as the special case, vehicle draws
//! that any shard or batch rebuilds alike, and sensors that act as g²·ms + n².

use std::sync::Arc;

use railfault::engine::{self, reference, spectral};
use railfault::model::{self, DampingFactors, Inputs, ModelKind, VehicleParams};
use railfault::scenario::Scenario;
use railfault::track;
use rustfft::{num_complex::Complex, FftPlanner};

use crate::cli::{run, scratch, sweep, text};
use crate::common::{self, assert_rel, job, simpson, track_spec, DT_S};

#[test]
fn cross_level_integral_and_amplitude_match_quadrature() {
    let (w1, w2) = (track::wavenumber(25.0), track::wavenumber(3.0));
    let (r2, c2, s2) = (
        track::OMEGA_R.powi(2),
        track::OMEGA_C.powi(2),
        track::OMEGA_S.powi(2),
    );
    let fh = |w: f64| w * w / ((w * w + r2) * (w * w + c2) * (w * w + s2));
    let f0 = |w: f64| 1.0 / ((w * w + r2) * (w * w + c2));
    let ih = simpson(fh, w1, w2, 200_000);
    assert_rel(track::i_cross(w1, w2), ih, 1e-10, "I_h closed form");
    // Equal σ over 3–25 m: A_h / A = I_0 / I_h (≈ 2.07).
    let sigma = 1.7e-3;
    let ratio = track::cross_level_constant(sigma, [3.0, 25.0])
        / track::quality_constant(sigma, [3.0, 25.0]);
    assert_rel(ratio, simpson(f0, w1, w2, 200_000) / ih, 1e-9, "A_h / A");
    assert!((ratio - 2.07).abs() < 0.005, "A_h / A = {ratio}");
}

#[test]
fn cross_level_periodogram_follows_its_spectrum_and_sigma() {
    // Three envelope periods put every default line on its own DFT bin, so the periodogram of
    // h is exact; grouped, it must follow Φ_h ΔΩ / 2π, and over 3–25 m it must carry ratio × the
    // centreline σ, with the centreline σ = σ per rail / √(1 + ratio²).
    let ratio = 0.4;
    let mut spec = track_spec(1.7);
    spec.cross_level_ratio = ratio;
    assert_rel(
        spec.centreline_sigma_mm(),
        1.7 / (1.0f64 + ratio * ratio).sqrt(),
        1e-15,
        "centreline σ",
    );
    let lines = track::lines(&spec);
    let r = track::realization(&spec, 5, 9);
    let h = r
        .cross_level
        .as_ref()
        .expect("ratio > 0 gives cross-level lines");
    assert_ne!(h.phase_rad, r.phase_rad, "its own phases");
    let period = 3.0 * 2.0 * std::f64::consts::PI / lines.d_omega;
    let n = 1 << 16;
    let dx = period / n as f64;
    let mut buf: Vec<Complex<f64>> = (0..n)
        .map(|i| {
            let x = i as f64 * dx;
            let v: f64 = (0..h.omega_rad_m.len())
                .map(|k| h.amp_m[k] * (h.omega_rad_m[k] * x + h.phase_rad[k]).cos())
                .sum();
            Complex::new(v, 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let d_bin = 2.0 * std::f64::consts::PI / period;
    let bins: Vec<(f64, f64)> = (0..n / 2)
        .map(|m| {
            (
                m as f64 * d_bin,
                2.0 * buf[m].norm_sqr() / (n as f64).powi(2),
            )
        })
        .filter(|(_, p)| *p > 1e-22)
        .collect();
    assert_eq!(bins.len(), 300, "every line on its own bin");
    let a_h = track::cross_level_constant(spec.cross_level_sigma_mm() * 1e-3, [3.0, 25.0]);
    for g in bins.chunks(15) {
        let measured = g.iter().map(|x| x.1).sum::<f64>();
        let expected = g
            .iter()
            .map(|x| track::psd_cross(x.0, a_h) * lines.d_omega / (2.0 * std::f64::consts::PI))
            .sum::<f64>();
        assert_rel(
            measured,
            expected,
            1e-6,
            &format!("Φ_h near Ω = {:.3}", g[7].0),
        );
    }
    let (w1, w2) = (track::wavenumber(25.0), track::wavenumber(3.0));
    let var: f64 = bins
        .iter()
        .filter(|(w, _)| *w >= w1 && *w <= w2)
        .map(|x| x.1)
        .sum();
    // 300 lines approximate the band integral to ~1 % (as for the vertical level).
    assert_rel(
        var.sqrt(),
        ratio * spec.centreline_sigma_mm() * 1e-3,
        0.015,
        "σ_h over 3–25 m",
    );
}

/// The 20-DOF system with per-wheel inputs and the secondary springs and dampers at ±`base`/2.
fn per_wheel(damping: [f64; 4], base: f64) -> (model::StateSpace, Arc<engine::DiscreteSystem>) {
    let p = VehicleParams {
        secondary_lateral_base: base,
        secondary_damper_lateral_base: base,
        ..VehicleParams::default()
    };
    common::per_wheel(&p, damping)
}

#[test]
fn time_engine_with_cross_level_matches_closed_form_at_every_point() {
    // A full 2 km run with independent rails (ratio 0.35), the secondary at ±1 m and c11
    // removed: the reference engine within 0.1 % RMS of the closed-form steady state at all
    // eight points (left and right differ now).
    let (ss, sys) = per_wheel([0.0, 1.0, 1.0, 1.0], 2.0);
    let mut spec = track_spec(1.7);
    spec.cross_level_ratio = 0.35;
    let tr = Arc::new(track::realization(&spec, 11, 3));
    let j = job(&sys, &tr, 137.0, 2000.0, 0.0);
    let out = reference::simulate(&j, 0).unwrap();
    let y = spectral::steady_state(&ss, &tr, j.speed_mps, &j.delays_m, DT_S, j.grid.window(0));
    let rms = out.rms()[0].clone();
    for (p, name) in ModelKind::Dof20.point_names().iter().enumerate() {
        let cf = (y.iter().map(|v| v[p] * v[p]).sum::<f64>() / y.len() as f64).sqrt();
        eprintln!(
            "{name}: time {:.6} vs closed form {cf:.6} ({:.1e})",
            rms[p],
            (rms[p] / cf - 1.0).abs()
        );
        assert_rel(rms[p], cf, 1e-3, &format!("{name} time vs closed form"));
    }
    // Left and right frame points now differ by more than rounding.
    assert!(
        (rms[0] / rms[4] - 1.0).abs() > 1e-3,
        "B11 {} vs B12 {}",
        rms[0],
        rms[4]
    );
}

#[test]
fn monte_carlo_mean_square_with_cross_level_is_the_spectral_sum() {
    // A fixed vehicle at fixed σ and speed: the mean of 12 full runs' mean squares within 3
    // standard errors of the spectral value, which is the centreline part (equal to the
    // identical-rail model's, to rounding) plus the cross-level part.
    let (ss, sys) = per_wheel([1.0, 1.0, 0.5, 1.0], 2.0);
    let mut spec = track_spec(1.55);
    spec.cross_level_ratio = 0.3;
    let runs: Vec<Vec<f64>> = (0..12)
        .map(|r| {
            let tr = Arc::new(track::realization(&spec, 7, 40 + r));
            let j = job(&sys, &tr, 137.0, 2000.0, 0.0);
            reference::simulate(&j, 0).unwrap().mean_square[0].clone()
        })
        .collect();
    let delays = VehicleParams::default().wheelset_delays_m();
    let v = 137.0 / 3.6;
    let l = track::lines(&spec);
    let h = track::cross_lines(&spec).expect("ratio > 0");
    let total = spectral::stationary_mean_square(
        &ss,
        (&l.omega_rad_m, &l.amp_m),
        Some((&h.omega_rad_m, &h.amp_m)),
        v,
        &delays,
    );
    let centre =
        spectral::stationary_mean_square(&ss, (&l.omega_rad_m, &l.amp_m), None, v, &delays);
    // The centreline part of the per-wheel model is the identical-rail model.
    let p = VehicleParams {
        secondary_lateral_base: 2.0,
        secondary_damper_lateral_base: 2.0,
        ..VehicleParams::default()
    };
    let ss4 = model::assemble(
        ModelKind::Dof20,
        &p,
        &DampingFactors::from_array([1.0, 1.0, 0.5, 1.0]),
    )
    .state_space();
    let centre4 =
        spectral::stationary_mean_square(&ss4, (&l.omega_rad_m, &l.amp_m), None, v, &delays);
    for q in 0..8 {
        assert_rel(centre[q], centre4[q], 1e-12, "centreline part");
        assert!(
            total[q] > centre[q],
            "the cross-level part adds at point {q}"
        );
        let x: Vec<f64> = runs.iter().map(|r| r[q]).collect();
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let se = sd / n.sqrt();
        assert!(
            (mean - total[q]).abs() <= 3.0 * se + 1e-4 * total[q],
            "point {q}: MC mean square {mean} vs spectral {} (SE {se})",
            total[q]
        );
    }
}

#[test]
fn ratio_zero_and_base_zero_are_the_papers_model() {
    // The per-wheel model's matrices with the secondary on the centre line equal the paper's
    // model bit for bit (its centreline input columns too), and a run of it on identical rails
    // gives the identical-rail model's RMS to 1e-12.
    let p = VehicleParams::default();
    let d = DampingFactors::from_array([0.5, 1.0, 1.0, 0.25]);
    let a = model::assemble(ModelKind::Dof20, &p, &d);
    let b = model::assemble_with(ModelKind::Dof20, &p, &d, Inputs::PerWheel);
    assert_eq!((&a.m, &a.c, &a.k, &a.s), (&b.m, &b.c, &b.k, &b.s));
    assert_eq!(a.f, b.f.columns(0, 4).into_owned());
    let ss_a = a.state_space();
    let ss_b = b.state_space();
    let sys_a = Arc::new(engine::discretize(&ss_a, DT_S));
    let sys_b = Arc::new(engine::discretize(&ss_b, DT_S));
    let tr = Arc::new(track::realization(&track_spec(1.7), 3, 1));
    assert!(tr.cross_level.is_none());
    let ra = reference::simulate(&job(&sys_a, &tr, 137.0, 600.0, 0.0), 0).unwrap();
    let rb = reference::simulate(&job(&sys_b, &tr, 137.0, 600.0, 0.0), 0).unwrap();
    for (x, y) in ra.mean_square[0].iter().zip(&rb.mean_square[0]) {
        assert_rel(*y, *x, 1e-12, "per-wheel model on identical rails");
    }
    // The springs' lateral base adds only roll stiffness 2·k_c·b_s² on φ_b1, the dampers' only
    // roll damping 2·c_c·b_d².
    let p2 = VehicleParams {
        secondary_lateral_base: 2.0,
        secondary_damper_lateral_base: 1.6,
        ..p.clone()
    };
    let c = model::assemble(ModelKind::Dof20, &p2, &d);
    let dk = &c.k - &a.k;
    let dc = &c.c - &a.c;
    let roll = 5;
    // Two springs of k_c = 2k_c/2 at ±b_s = ±1 m: 2·k_c·b_s² = 2k_c · 1 m²; two dampers of c_c
    // at ±0.8 m: 2·c_c·b_d² = 2c_c · 0.64 m².
    assert_rel(
        dk[(roll, roll)],
        p.secondary_stiffness,
        1e-14,
        "roll stiffness",
    );
    assert_rel(
        dc[(roll, roll)],
        0.64 * p.secondary_damping,
        1e-14,
        "roll damping",
    );
    for (m, what) in [(&dk, "stiffness"), (&dc, "damping")] {
        let off = m
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != roll * 20 + roll)
            .map(|(_, v)| v.abs())
            .fold(0.0, f64::max);
        assert!(
            off < 1e-6,
            "the secondary's {what} changed off φ_b1 by {off}"
        );
    }
}

#[test]
fn ideal_scenario_ships_and_is_the_idealized_study() {
    let study = Scenario::from_toml(railfault::scenario::STUDY_TOML, "study", &[]).unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ideal.toml");
    let ideal = Scenario::from_toml(&std::fs::read_to_string(path).unwrap(), path, &[]).unwrap();
    assert!(ideal.is_idealized());
    assert!(!study.is_idealized());
    // The same plan (configurations, tracks, speeds); σ differs: the study's is per rail, fitted
    // with the cross-level ratio.
    let (a, b) = (&ideal.sweep, &study.sweep);
    assert_eq!(
        (
            a.seed,
            a.realizations,
            &a.dampers,
            &a.reductions,
            &a.speed_kmh,
            a.window_s
        ),
        (
            b.seed,
            b.realizations,
            &b.dampers,
            &b.reductions,
            &b.speed_kmh,
            b.window_s
        )
    );
    assert_eq!(ideal.track.length_m, study.track.length_m);
    assert!(
        study.fleet.vehicles >= 32,
        "intervals over vehicles need enough of them"
    );
    assert!(
        b.realizations / study.fleet.vehicles >= 4,
        "several track sections per vehicle"
    );
}

/// A short fleet sweep: 3 vehicles, tolerances, payload, sensors, cross-level and the secondary
/// at ±1 m.
const FLEET: &[&str] = &[
    "--set",
    "fleet.vehicles=3",
    "--set",
    "fleet.primary_damping={dist=\"lognormal\", median=1.0, cv=0.1}",
    "--set",
    "fleet.secondary_stiffness={dist=\"uniform\", min=0.95, max=1.05}",
    "--set",
    "fleet.payload_kg={dist=\"uniform\", min=0, max=6400}",
    "--set",
    "sensors.gain={dist=\"lognormal\", median=1.0, cv=0.03}",
    "--set",
    "sensors.noise_m_s2=0.05",
    "--set",
    "track.cross_level_ratio=0.3",
    "--set",
    "vehicle.secondary_lateral_base=2.0",
    "--set",
    "vehicle.secondary_damper_lateral_base=2.0",
];

fn csv_rows(path: &std::path::Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn fleet_draws_are_the_same_in_any_shard_and_batch() {
    let d = scratch("fleet-shards");
    let whole = d.join("whole");
    let o = sweep(&whole, FLEET);
    assert!(o.status.success(), "{}", text(&o));
    let mut extra = FLEET.to_vec();
    extra.extend(["--set", "sweep.batch=7"]);
    let rebatched = d.join("rebatched");
    let o = sweep(&rebatched, &extra);
    assert!(o.status.success(), "{}", text(&o));
    let mut shards = Vec::new();
    for k in ["1/2", "2/2"] {
        let dir = d.join(k.replace('/', "of"));
        let mut e = FLEET.to_vec();
        e.extend(["--shard", k]);
        let o = sweep(&dir, &e);
        assert!(o.status.success(), "{}", text(&o));
        shards.push(dir);
    }
    let vehicles = csv_rows(&whole.join("vehicles.csv"));
    assert_eq!(vehicles.len(), 4, "a header and 3 vehicles");
    for other in [&rebatched, &shards[0], &shards[1]] {
        assert_eq!(csv_rows(&other.join("vehicles.csv")), vehicles);
    }
    let key = |r: &Vec<String>| (r[0].clone(), r[1].clone(), r[3].clone());
    let whole_rows = csv_rows(&whole.join("runs.csv"));
    let header = &whole_rows[0];
    assert_eq!(&header[..4], ["config", "realization", "vehicle", "window"]);
    let index: std::collections::HashMap<_, _> = whole_rows[1..]
        .iter()
        .map(|r| (key(r), r.clone()))
        .collect();
    let mut seen = 0;
    for dir in [&rebatched, &shards[0], &shards[1]] {
        for r in &csv_rows(&dir.join("runs.csv"))[1..] {
            assert_eq!(
                Some(r),
                index.get(&key(r)),
                "row {:?} of {}",
                key(r),
                dir.display()
            );
            seen += 1;
        }
    }
    assert_eq!(seen, 2 * (whole_rows.len() - 1));
    // Realization r runs on vehicle r mod 3.
    for r in &whole_rows[1..] {
        let real: u64 = r[1].parse().unwrap();
        assert_eq!(r[2], (real % 3).to_string());
    }
}

#[test]
fn sensors_measure_gain_squared_times_mean_square_plus_noise_squared() {
    // The same fleet with perfect sensors gives the true RMS; the measured rows must be
    // √(g² ms + n²) with g and n of that vehicle and point in vehicles.csv.
    let d = scratch("fleet-sensors");
    let measured = d.join("measured");
    let o = sweep(&measured, FLEET);
    assert!(o.status.success(), "{}", text(&o));
    let mut perfect_args = FLEET.to_vec();
    perfect_args.extend(["--set", "sensors.gain=1", "--set", "sensors.noise_m_s2=0"]);
    let perfect = d.join("perfect");
    let o = sweep(&perfect, &perfect_args);
    assert!(o.status.success(), "{}", text(&o));
    let veh = csv_rows(&measured.join("vehicles.csv"));
    let vh = &veh[0];
    let m = csv_rows(&measured.join("runs.csv"));
    let t = csv_rows(&perfect.join("runs.csv"));
    // The point columns; the named features after them are checked in tests/it/explorer.rs.
    let n_points = ModelKind::Dof20.point_names().len();
    let points: Vec<String> = m[0][11..11 + n_points].to_vec();
    assert_eq!(points, ModelKind::Dof20.point_names());
    for (rm, rt) in m[1..].iter().zip(&t[1..]) {
        assert_eq!(rm[..11], rt[..11]);
        let v: usize = rm[2].parse().unwrap();
        for (q, name) in points.iter().enumerate() {
            let col = |c: &str| vh.iter().position(|h| h == c).unwrap();
            let g: f64 = veh[1 + v][col(&format!("gain_{name}"))].parse().unwrap();
            let n: f64 = veh[1 + v][col(&format!("noise_{name}_m_s2"))]
                .parse()
                .unwrap();
            let truth: f64 = rt[11 + q].parse().unwrap();
            let got: f64 = rm[11 + q].parse().unwrap();
            assert_rel(got, (g * g * truth * truth + n * n).sqrt(), 1e-12, name);
        }
    }
}

/// Guards the backend choice for a fleet with cross-level input: the GPU engine takes it (or,
/// on a machine without a Vulkan device, exits 2 saying so), and `auto` runs it. That the GPU's
/// rows agree with the CPU's is tests/it/gpu.rs `gpu_fleet_sweep_rows_equal_cpu_sweep_rows`.
#[test]
fn the_gpu_engine_takes_fleets_and_auto_runs_them() {
    let d = scratch("fleet-gpu");
    let out = d.join("s");
    let mut args = vec!["sweep", "--backend", "gpu", "--out", out.to_str().unwrap()];
    args.extend_from_slice(crate::cli::SMALL);
    args.extend_from_slice(FLEET);
    let o = run(&args);
    if o.status.success() {
        assert!(out.join("runs.csv").exists(), "{}", text(&o));
    } else {
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains("Vulkan"), "{}", text(&o));
    }
    let out2 = d.join("a");
    args[2] = "auto";
    args[4] = out2.to_str().unwrap();
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!text(&o).contains("lacks"), "{}", text(&o));
}

#[test]
fn bad_fleet_values_name_the_key_and_range() {
    for (set, key) in [
        ("fleet.vehicles=0", "fleet.vehicles"),
        (
            "fleet.primary_damping={dist=\"lognormal\", median=-1, cv=0.1}",
            "fleet.primary_damping.median",
        ),
        ("fleet.payload_kg=-5", "fleet.payload_kg"),
        (
            "sensors.noise_m_s2={dist=\"uniform\", min=0, max=500}",
            "sensors.noise_m_s2.max",
        ),
        ("track.cross_level_ratio=3", "track.cross_level_ratio"),
        (
            "vehicle.secondary_lateral_base=-1",
            "vehicle.secondary_lateral_base",
        ),
    ] {
        let o = run(&["rms", "--set", set]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", text(&o));
        let msg = text(&o);
        assert!(msg.contains(key) && msg.contains("allowed"), "{set}: {msg}");
    }
}

#[test]
fn the_study_track_is_the_calibrated_one() {
    // The default study's cross-level ratio and mean σ per rail are where the healthy vehicle's
    // RMS at the paper's four points best fits the measured means of Table 2.
    let sc = Scenario::from_toml(railfault::scenario::STUDY_TOML, "study", &[]).unwrap();
    let best = railfault::jobs::calibration::best_fit(&sc).unwrap();
    assert!(
        (best.ratio - sc.track.cross_level_ratio).abs() <= 0.0125,
        "best ratio {} vs the study's {}",
        best.ratio,
        sc.track.cross_level_ratio
    );
    assert_rel(
        sc.sweep.sigma_mm.mean(),
        best.sigma_mm,
        0.01,
        "mean σ per rail",
    );
    assert!(best.misfit < 0.02, "misfit {}", best.misfit);
    // The paper's model (ratio 0) and the literature's amplitude (0.69) fit worse.
    let ends = railfault::jobs::calibration::calibrate(&sc, &[0.0, 0.69]).unwrap();
    assert!(ends.iter().all(|r| r.misfit > 2.0 * best.misfit));
}

#[test]
fn cross_level_rms_agrees_with_an_independent_implementation() {
    // Stationary healthy RMS at B11, B21, Bw11, Bw21 (m/s²) of an independent implementation of
    // the same model: centreline σ 1.7 mm over 3–25 m, centre-line secondary, 137 km/h, 300
    // lines. Ours within 0.5 % (the cross-level part's line quadrature differs slightly).
    let cases = [
        (0.2, [1.702, 1.854, 1.510, 1.515]),
        (0.35, [1.742, 1.892, 1.673, 1.676]),
        (0.5, [1.803, 1.948, 1.898, 1.898]),
    ];
    for (ratio, theirs) in cases {
        let sets = [
            "run.model=\"20\"".to_string(),
            format!("track.cross_level_ratio={ratio}"),
            format!("track.sigma_mm={}", 1.7 * (1.0f64 + ratio * ratio).sqrt()),
        ];
        let sc = Scenario::defaults_with(&sets).unwrap();
        let ss = railfault::jobs::run_state_space(&sc).unwrap();
        let rms = railfault::jobs::spectral_rms(&sc, &ss);
        for p in 0..4 {
            assert_rel(
                rms[p],
                theirs[p],
                5e-3,
                &format!("ratio {ratio}, point {p}"),
            );
        }
    }
}
