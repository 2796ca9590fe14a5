//! The nuisances of the realistic study: the Gaussian track (Rayleigh line amplitudes), the
//! spectrum's shape, a rough rail, per-section cross-level, drift of sensors and dampers
//! between a vehicle's sections, and the per-vehicle baseline from earlier sections.

use std::sync::Arc;

use railfault::engine::batched::BatchedBackend;
use railfault::engine::{spectral, Backend};
use railfault::jobs;
use railfault::model::VehicleParams;
use railfault::track::{self, Amplitudes, RoughRail, TrackSpec};

use crate::cli::{scratch, sweep, text};
use crate::common::{assert_rel, job, per_wheel, track_spec};

/// A short synthesis (40 lines over 3–120 m) for the window statistics.
fn short_spec(amplitudes: Amplitudes) -> TrackSpec {
    TrackSpec {
        components: 40,
        amplitudes,
        ..TrackSpec::paper(1.6)
    }
}

/// The window mean square m = (1/L)∫₀ᴸ η² dx of the unramped profile, by the trapezoid rule on
/// a grid 20 times finer than the shortest wavelength.
fn window_mean_square(r: &track::Realization, length_m: f64) -> f64 {
    let n = (length_m / 0.15).ceil() as usize;
    let dx = length_m / n as f64;
    let mut sum = 0.0;
    for i in 0..=n {
        let e = r.raw(i as f64 * dx).0;
        let w = if i == 0 || i == n { 0.5 } else { 1.0 };
        sum += w * e * e;
    }
    sum * dx / length_m
}

/// Var m of a window mean square over the lines' random coefficients. With Z_k = a_k + i b_k,
/// η = Σ a_k cos Ω_k x − b_k sin Ω_k x is a quadratic form m = zᵀQz in z = (a, b),
/// Q_ij = (1/L)∫ f_i f_j dx. For a Gaussian track (Rayleigh amplitudes, uniform phases) a and
/// b are independent N(0, U²/2), so Var m = 2 tr((QΣ)²) = 2 Σ_ij Q_ij² Σ_i Σ_j. For fixed
/// amplitudes only the phases are random: Var m = Σ_k (U_k²/2)²·(c_kk − s_kk)²/2-type terms;
/// it is computed here by the same quadratic form with the fourth moments of a point on a
/// circle, E[a⁴] = 3U⁴/8 instead of the Gaussian 3U⁴/4.
fn window_variance(lines: &track::Lines, length_m: f64, gaussian: bool) -> f64 {
    let w = &lines.omega_rad_m;
    let m = w.len();
    let l = length_m;
    // ∫₀ᴸ cos(αx) dx / L and ∫₀ᴸ sin(αx) dx / L, α ≠ 0 (α = 0 gives 1 and 0).
    let c = |a: f64| {
        if a == 0.0 {
            1.0
        } else {
            (a * l).sin() / (a * l)
        }
    };
    let s = |a: f64| {
        if a == 0.0 {
            0.0
        } else {
            (1.0 - (a * l).cos()) / (a * l)
        }
    };
    // f_i = cos Ω_i x (i < m), f_{m+i} = −sin Ω_i x; products by the sum formulas.
    let q = |i: usize, j: usize| -> f64 {
        let (ki, ci) = (i % m, i < m);
        let (kj, cj) = (j % m, j < m);
        let (p, d) = (w[ki] + w[kj], w[ki] - w[kj]);
        match (ci, cj) {
            (true, true) => 0.5 * (c(d) + c(p)),
            (false, false) => 0.5 * (c(d) - c(p)),
            // cos Ω_i x · (−sin Ω_j x) = −½ (sin(Ω_i + Ω_j)x − sin(Ω_i − Ω_j)x)
            (true, false) => -0.5 * (s(p) - s(d)),
            (false, true) => -0.5 * (s(p) + s(d)),
        }
    };
    let var = |i: usize| 0.5 * lines.amp_m[i % m].powi(2);
    let mut total = 0.0;
    for i in 0..2 * m {
        for j in 0..2 * m {
            total += 2.0 * q(i, j).powi(2) * var(i) * var(j);
        }
    }
    if gaussian {
        return total;
    }
    // Fixed amplitudes: z_k = U_k (cos φ, sin φ) on a circle. Its covariance is that of the
    // Gaussian, but |z_k|² = U_k² is constant, so the Gaussian's within-line fourth-moment
    // terms (Var |z_k|²-driven) drop: subtract Var(zᵀ_k Q_kk z_k) of each line and add back
    // its value on the circle.
    for k in 0..m {
        let (a, b, cab) = (q(k, k), q(k + m, k + m), q(k, k + m));
        let v = var(k);
        // Gaussian: Var(a x² + b y² + 2c xy) with x, y ~ N(0, v) = 2v²(a² + b² + 2c²).
        let gauss = 2.0 * v * v * (a * a + b * b + 2.0 * cab * cab);
        // Circle of radius² 2v: x = r cos φ, y = r sin φ: the form is v[(a + b) + (a − b)cos 2φ
        // + 2c sin 2φ], of variance v²[(a − b)² + 4c²]/2.
        let circle = v * v * ((a - b).powi(2) + 4.0 * cab * cab) / 2.0;
        total += circle - gauss;
    }
    total
}

/// Guards the Gaussian track: the variance of a window's mean square over 1,500 realizations
/// with Rayleigh amplitudes (jitter off) lies within 3 standard errors of the exact
/// quadratic-form variance 2 tr((QΣ)²) of the line model, and the same for fixed amplitudes
/// with its own (smaller) exact variance — so the test fails if the amplitudes are not
/// Rayleigh. The mean is the spectral value Σ U²/2 in both (the standard error of a variance
/// estimate from its sample fourth moment).
#[test]
fn rayleigh_window_mean_squares_have_the_gaussian_variance() {
    let length_m = 200.0;
    for (amplitudes, gaussian) in [(Amplitudes::Rayleigh, true), (Amplitudes::Fixed, false)] {
        let spec = short_spec(amplitudes);
        let lines = track::lines(&spec);
        let want_mean: f64 = lines.amp_m.iter().map(|u| 0.5 * u * u).sum();
        let want_var = window_variance(&lines, length_m, gaussian);
        let n = 1500;
        let x: Vec<f64> = (0..n)
            .map(|r| window_mean_square(&track::realization(&spec, 5, r), length_m))
            .collect();
        let nf = n as f64;
        let mean = x.iter().sum::<f64>() / nf;
        let var = x.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (nf - 1.0);
        let m4 = x.iter().map(|a| (a - mean).powi(4)).sum::<f64>() / nf;
        let se_var = ((m4 - var * var) / nf).sqrt();
        let se_mean = (var / nf).sqrt();
        assert!(
            (mean - want_mean).abs() <= 3.0 * se_mean,
            "{amplitudes:?}: mean {mean} vs Σ U²/2 = {want_mean} (SE {se_mean})"
        );
        assert!(
            (var - want_var).abs() <= 3.0 * se_var,
            "{amplitudes:?}: Var m {var} vs the line model's {want_var} (SE {se_var})"
        );
    }
    // The two exact variances differ by far more than the test's resolution.
    let g = window_variance(
        &track::lines(&short_spec(Amplitudes::Rayleigh)),
        200.0,
        true,
    );
    let f = window_variance(&track::lines(&short_spec(Amplitudes::Fixed)), 200.0, false);
    assert!(g > 1.5 * f, "Gaussian {g} vs fixed {f}");
}

/// Guards the phases: Rayleigh amplitudes come from a stream of their own, so a Gaussian
/// track has the fixed-amplitude track's wavenumbers and phases bit for bit, only its
/// amplitudes scaled.
#[test]
fn rayleigh_amplitudes_keep_the_phases_and_jitter() {
    let base = TrackSpec {
        jitter: true,
        cross_level_ratio: 0.3,
        ..TrackSpec::paper(1.6)
    };
    let fixed = track::realization(&base, 8, 3);
    let gauss = track::realization(
        &TrackSpec {
            amplitudes: Amplitudes::Rayleigh,
            ..base.clone()
        },
        8,
        3,
    );
    assert_eq!(fixed.omega_rad_m, gauss.omega_rad_m);
    assert_eq!(fixed.phase_rad, gauss.phase_rad);
    let (fh, gh) = (fixed.cross_level.unwrap(), gauss.cross_level.unwrap());
    assert_eq!(fh.omega_rad_m, gh.omega_rad_m);
    assert_eq!(fh.phase_rad, gh.phase_rad);
    assert!(fixed.amp_m.iter().zip(&gauss.amp_m).any(|(a, b)| a != b));
}

/// The spatial variance of rail `k`'s profile η + s_k h (s = −1 under wheel 1) over the lines
/// whose wavelength lies in `band_m`: lines at one wavenumber add as phasors (η's and the rough
/// rail's share them), different wavenumbers are orthogonal over an infinite track.
fn rail_variance(r: &track::Realization, rail: usize, band_m: [f64; 2]) -> f64 {
    let s = if rail == 0 { -1.0 } else { 1.0 };
    let (w1, w2) = (track::wavenumber(band_m[1]), track::wavenumber(band_m[0]));
    let mut phasors: Vec<(f64, nalgebra::Complex<f64>)> = Vec::new();
    let mut add = |w: f64, u: f64, p: f64| {
        let z = nalgebra::Complex::from_polar(u, p);
        match phasors.iter_mut().find(|(x, _)| *x == w) {
            Some((_, acc)) => *acc += z,
            None => phasors.push((w, z)),
        }
    };
    for k in 0..r.omega_rad_m.len() {
        add(r.omega_rad_m[k], r.amp_m[k], r.phase_rad[k]);
    }
    if let Some(h) = &r.cross_level {
        for k in 0..h.omega_rad_m.len() {
            add(h.omega_rad_m[k], s * h.amp_m[k], h.phase_rad[k]);
        }
    }
    phasors
        .iter()
        .filter(|(w, _)| *w >= w1 && *w <= w2)
        .map(|(_, z)| 0.5 * z.norm_sqr())
        .sum()
}

/// Guards the per-section cross-level ratio and the rough rail: over 400 synthesized profiles,
/// the mean spatial variance (3–25 m) of each rail and of their difference is within 3 standard
/// errors of what the drawn values say — σ_rail² (1 + f²) on the rough rail, σ_rail² on the
/// other, (2 σ_h)² + f² σ_rail² for the difference with σ_h = ratio · σ_rail / √(1 + ratio²) —
/// so the ratio and the fraction are reproduced in the profiles, and the extra process sits on
/// the drawn rail alone.
#[test]
fn cross_level_ratio_and_rough_rail_reproduce_in_the_rails() {
    let (sigma_mm, ratio, fraction) = (1.6, 0.3, 0.4);
    let band = [3.0, 25.0];
    for rail in [0, 1] {
        let spec = TrackSpec {
            cross_level_ratio: ratio,
            rough_rail: Some(RoughRail { rail, fraction }),
            jitter: true,
            ..TrackSpec::paper(sigma_mm)
        };
        let sr2 = (sigma_mm * 1e-3f64).powi(2);
        let sh2 = sr2 * ratio * ratio / (1.0 + ratio * ratio);
        let want = [
            sr2 * if rail == 0 {
                1.0 + fraction * fraction
            } else {
                1.0
            },
            sr2 * if rail == 1 {
                1.0 + fraction * fraction
            } else {
                1.0
            },
        ];
        let want_diff = 4.0 * sh2 + fraction * fraction * sr2;
        let n = 400;
        let mut v = [Vec::new(), Vec::new(), Vec::new()];
        for r in 0..n {
            let t = track::realization(&spec, 21, r);
            v[0].push(rail_variance(&t, 0, band));
            v[1].push(rail_variance(&t, 1, band));
            // The difference rail 2 − rail 1 = 2h (+ or − e): its lines are h's doubled.
            let mut d = t.clone();
            d.omega_rad_m.clear();
            d.amp_m.clear();
            d.phase_rad.clear();
            if let Some(h) = &mut d.cross_level {
                h.amp_m.iter_mut().for_each(|u| *u *= 2.0);
            }
            v[2].push(rail_variance(&d, 1, band));
        }
        for (k, target) in [want[0], want[1], want_diff].iter().enumerate() {
            let x = &v[k];
            let nf = x.len() as f64;
            let mean = x.iter().sum::<f64>() / nf;
            let sd = (x.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (nf - 1.0)).sqrt();
            let se = sd / nf.sqrt();
            // +0.5 %: the discrete lines' sum of Φ ΔΩ against σ's integral over the band.
            assert!(
                (mean - target).abs() <= 3.0 * se + 5e-3 * target,
                "rough rail {rail}, {}: mean variance {mean} vs {target} (SE {se})",
                ["rail 1", "rail 2", "difference"][k]
            );
        }
    }
}

/// Guards the rough rail in the dynamics: the Monte Carlo mean of 12 full runs' mean squares on
/// the 20-DOF model with a rough rail under wheel 2 lies within 3 standard errors of the
/// spectral sum, whose rough-rail part is Σ U_e² |(G_η + G_h)/2|² / 2; and the rough rail makes
/// its own side's axle box rougher than the other side's.
#[test]
fn rough_rail_monte_carlo_is_the_spectral_sum() {
    let (ss, sys) = per_wheel(
        &VehicleParams {
            secondary_lateral_base: 2.0,
            secondary_damper_lateral_base: 2.0,
            ..VehicleParams::default()
        },
        [1.0; 4],
    );
    let spec = TrackSpec {
        cross_level_ratio: 0.25,
        rough_rail: Some(RoughRail {
            rail: 1,
            fraction: 0.5,
        }),
        amplitudes: Amplitudes::Rayleigh,
        jitter: true,
        ..track_spec(1.55)
    };
    let jobs: Vec<_> = (0..12)
        .map(|r| {
            let tr = Arc::new(track::realization(&spec, 13, r));
            job(&sys, &tr, 137.0, 2000.0, 0.0)
        })
        .collect();
    let outs = BatchedBackend::new().run(&jobs).unwrap();
    let delays = VehicleParams::default().wheelset_delays_m();
    let want = jobs::spectral_mean_square(&ss, &spec, None, 137.0 / 3.6, &delays);
    let smooth = jobs::spectral_mean_square(
        &ss,
        &TrackSpec {
            rough_rail: None,
            ..spec.clone()
        },
        None,
        137.0 / 3.6,
        &delays,
    );
    // Bw11 (side 1) and Bw12 (side 2), points 2 and 6 of the 20-DOF model: the axle box above
    // the rough rail gains more.
    assert!(
        want[6] - smooth[6] > want[2] - smooth[2],
        "the rough rail under wheel 2 acts on side 2 most: Bw12 +{} vs Bw11 +{}",
        want[6] - smooth[6],
        want[2] - smooth[2]
    );
    for (q, target) in want.iter().enumerate() {
        let x: Vec<f64> = outs.iter().map(|o| o.mean_square[0][q]).collect();
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let se = sd / n.sqrt();
        assert!(
            (mean - target).abs() <= 3.0 * se + 1e-4 * target,
            "point {q}: MC mean square {mean} vs spectral {target} (SE {se})"
        );
    }
    // The rough rail's part alone against its closed form at one line: a unit line on rail 2
    // is half a unit on η and half on h.
    let w = [0.9];
    let one = spectral::rough_rail_mean_square(&ss, 1, (&w, &[1.0]), 137.0 / 3.6, &delays);
    let g = spectral::line_gains(&ss, &w, 137.0 / 3.6, &delays);
    let h = spectral::cross_level_gains(&ss, &w, 137.0 / 3.6, &delays);
    for q in 0..one.len() {
        let z = (g[0][q] + h[0][q]) * 0.5;
        assert_rel(one[q], 0.5 * z.norm_sqr(), 1e-12, "one rough-rail line");
    }
}

/// Reads a CSV file into its header and rows of fields.
fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let body = std::fs::read_to_string(path).unwrap();
    let mut l = body.lines();
    let head = l.next().unwrap().split(',').map(str::to_string).collect();
    let rows = l
        .map(|r| r.split(',').map(str::to_string).collect())
        .collect();
    (head, rows)
}

/// Guards the record of drift: with noise off, a sweep with sensor drift and one without (the
/// same seed: the same tracks, vehicles and dynamics) differ in each row's RMS at every point by
/// exactly the gain drift factor sections.csv states for that realization and point (1 on each
/// vehicle's first section); and the common damping factor sections.csv states is the one the
/// run's system was built with: the sweep with it drawn per section equals, row for row, a
/// sweep whose vehicles carry that factor on every damper by hand (the fleet's factors).
#[test]
fn drift_and_common_damping_are_recorded_as_used() {
    let d = scratch("nuisance-drift");
    let base = [
        "--set",
        "sweep.model=\"20\"",
        "--set",
        "fleet.vehicles=2",
        "--set",
        "sweep.dampers=[\"c11\"]",
    ];
    let with = |extra: &[&str]| -> Vec<String> {
        base.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let run_into = |name: &str, args: &[String]| -> std::path::PathBuf {
        let out = d.join(name);
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = sweep(&out, &a);
        assert!(o.status.success(), "{}", text(&o));
        out
    };
    let plain = run_into("plain", &with(&[]));
    let drift = run_into("drift", &with(&["--set", "sensors.gain_drift=0.05"]));
    let (head, a) = read_csv(&plain.join("runs.csv"));
    let (_, b) = read_csv(&drift.join("runs.csv"));
    let (shead, sections) = read_csv(&drift.join("sections.csv"));
    let col = |h: &[String], n: &str| h.iter().position(|c| c == n).unwrap();
    let points = railfault::model::ModelKind::Dof20.point_names();
    assert_eq!(a.len(), b.len());
    let mut moved = 0;
    for (ra, rb) in a.iter().zip(&b) {
        let r: usize = ra[col(&head, "realization")].parse().unwrap();
        let sec = &sections[r];
        assert_eq!(sec[0].parse::<usize>().unwrap(), r);
        let first = sec[col(&shead, "section")] == "0";
        for p in points {
            let g: f64 = sec[col(&shead, &format!("gain_drift_{p}"))]
                .parse()
                .unwrap();
            let (x, y): (f64, f64) = (
                ra[col(&head, p)].parse().unwrap(),
                rb[col(&head, p)].parse().unwrap(),
            );
            assert_rel(y, g * x, 1e-12, "drifted RMS = factor × RMS");
            if first {
                assert_eq!(g, 1.0, "realization {r}: no drift on a first section");
            } else if (g - 1.0).abs() > 1e-3 {
                moved += 1;
            }
        }
    }
    assert!(moved > 0, "the gains drift after the first section");

    // Common damping: drawn per section, against the same factor given by hand.
    let drawn = run_into(
        "common",
        &with(&[
            "--set",
            "sweep.common_damping={dist=\"uniform\", min=0.7, max=1.3}",
            "--set",
            "sweep.reductions=[]",
            "--set",
            "sweep.realizations=2",
        ]),
    );
    let (ch, crow) = read_csv(&drawn.join("runs.csv"));
    let (sh, srow) = read_csv(&drawn.join("sections.csv"));
    for (r, sec) in srow.iter().enumerate() {
        let f: f64 = sec[col(&sh, "common_damping")].parse().unwrap();
        assert!(f != 1.0 && (0.7..=1.3).contains(&f), "drawn factor {f}");
        let by_hand = run_into(
            &format!("hand{r}"),
            &with(&[
                "--set",
                "sweep.reductions=[]",
                "--set",
                "sweep.realizations=2",
                "--set",
                &format!("fleet.secondary_damping={f}"),
                "--set",
                &format!("fleet.rear_primary_damping={f}"),
                "--set",
                &format!("fleet.primary_damping={f}"),
            ]),
        );
        let (_, hrow) = read_csv(&by_hand.join("runs.csv"));
        let rows_of = |rows: &[Vec<String>]| -> Vec<Vec<String>> {
            rows.iter()
                .filter(|x| x[col(&ch, "realization")] == r.to_string() && x[0] == "0")
                .cloned()
                .collect()
        };
        let (x, y) = (rows_of(&crow), rows_of(&hrow));
        assert!(!x.is_empty());
        for (u, v) in x.iter().zip(&y) {
            for p in points {
                let (a, b): (f64, f64) = (
                    u[col(&ch, p)].parse().unwrap(),
                    v[col(&ch, p)].parse().unwrap(),
                );
                assert_rel(a, b, 1e-9, "common damping as drawn = as given by hand");
            }
        }
    }
}

/// Guards the history of the per-vehicle baseline: with drift, a section's baseline is the mean
/// of its vehicle's healthy rows on earlier sections only (none for its first), and without it
/// the mean over all its other sections; checked against the means computed by hand.
#[test]
fn earlier_sections_baseline_is_the_mean_of_the_past() {
    use railfault::detect::History;
    // One point, one vehicle, sections (realizations) 0, 2, 5 with two rows each.
    let x = [1.0, 3.0, 10.0, 14.0, 100.0, 104.0];
    let section = [0u64, 0, 2, 2, 5, 5];
    let vehicle = [7u32; 6];
    let rows: Vec<usize> = (0..6).collect();
    let base =
        |h| railfault::detect::section_baselines(&x, 1, &rows, &vehicle, &section, &|_| true, h);
    let earlier = base(History::EarlierSections);
    assert_eq!(earlier[0], None);
    assert_eq!(earlier[1], None);
    assert_eq!(earlier[2], Some((vec![2.0], 1)));
    assert_eq!(earlier[4], Some((vec![7.0], 2)));
    let other = base(History::OtherSections);
    assert_eq!(other[0], Some((vec![57.0], 2)));
    assert_eq!(other[2], Some((vec![52.0], 2)));
    assert_eq!(other[5], Some((vec![7.0], 2)));
}
