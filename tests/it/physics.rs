//! Physics against independent truths: the track spectrum, the time engine against the closed
//! form, the Monte Carlo mean against the spectral RMS, and the paper's Table 2.

use railfault::engine::{reference, spectral};
use railfault::model::{DampingFactors, ModelKind};
use railfault::track::{self, Quality};
use rustfft::{num_complex::Complex, FftPlanner};

use crate::common::{assert_rel, case, simpson, track_spec};

#[test]
fn quality_constant_integral_matches_quadrature() {
    // I_0 in closed form against composite Simpson with 200 000 panels.
    let (w1, w2) = (track::wavenumber(25.0), track::wavenumber(3.0));
    let f = |w: f64| 1.0 / ((w * w + track::OMEGA_R.powi(2)) * (w * w + track::OMEGA_C.powi(2)));
    assert_rel(track::i0(w1, w2), simpson(f, w1, w2, 200_000), 1e-10, "I0");
    assert_eq!(Quality::QN1.sigma_mm(), 1.4);
    assert_eq!(Quality::QN2.sigma_mm(), 1.7);
}

/// The synthesized track sampled over 3 envelope periods, where every default line falls on a
/// DFT bin (Ω_k = (ΔΩ/3)(23 + 3k) for 300 lines over 3–120 m), so the periodogram is exact.
fn periodogram(sigma_mm: f64) -> (Vec<f64>, Vec<f64>, f64) {
    let spec = track_spec(sigma_mm);
    let lines = track::lines(&spec);
    let period = 3.0 * 2.0 * std::f64::consts::PI / lines.d_omega;
    let n = 1 << 16;
    let dx = period / n as f64;
    let r = track::realization(&spec, 5, 9);
    let mut buf: Vec<Complex<f64>> = (0..n)
        .map(|i| Complex::new(r.raw(i as f64 * dx).0, 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let d_bin = 2.0 * std::f64::consts::PI / period;
    let omega: Vec<f64> = (0..n / 2).map(|m| m as f64 * d_bin).collect();
    // One-sided power per bin: |X_m|²·2/n² is the variance carried by bin m.
    let power: Vec<f64> = (0..n / 2)
        .map(|m| 2.0 * buf[m].norm_sqr() / (n as f64).powi(2))
        .collect();
    (omega, power, d_bin)
}

#[test]
fn synthesized_sigma_over_3_to_25_m_is_the_requested_sigma() {
    for sigma in [1.4, 1.7] {
        let (omega, power, _) = periodogram(sigma);
        let (w1, w2) = (track::wavenumber(25.0), track::wavenumber(3.0));
        let var: f64 = omega
            .iter()
            .zip(&power)
            .filter(|(w, _)| **w >= w1 && **w <= w2)
            .map(|(_, p)| p)
            .sum();
        // 300 lines approximate ∫Φ over the band to 0.8 % (endpoint weights of the line sum).
        assert_rel(
            var.sqrt(),
            sigma * 1e-3,
            0.01,
            "σ over 3–25 m from the periodogram",
        );
    }
    // With 3000 lines the quadrature error vanishes: σ within 0.1 %.
    let mut spec = track_spec(1.7);
    spec.components = 3000;
    let r = track::realization(&spec, 1, 0);
    assert_rel(
        r.band_variance([3.0, 25.0]).sqrt(),
        1.7e-3,
        1e-3,
        "σ with 3000 lines",
    );
}

#[test]
fn periodogram_follows_the_ore_b176_psd() {
    let sigma = 1.7;
    let (omega, power, _) = periodogram(sigma);
    let a = track::quality_constant(sigma * 1e-3, [3.0, 25.0]);
    let d_omega = track::lines(&track_spec(sigma)).d_omega;
    // Average the periodogram over groups of 15 lines; each line carries Φ(Ω)ΔΩ/(2π).
    let lines: Vec<(f64, f64)> = omega
        .iter()
        .zip(&power)
        .filter(|(_, p)| **p > 1e-20)
        .map(|(w, p)| (*w, *p))
        .collect();
    assert_eq!(lines.len(), 300, "every line on its own bin");
    for g in lines.chunks(15) {
        let w_mid = g.iter().map(|x| x.0).sum::<f64>() / g.len() as f64;
        let measured: f64 = g.iter().map(|x| x.1).sum::<f64>() / g.len() as f64;
        let expected = g
            .iter()
            .map(|x| track::psd(x.0, a) * d_omega / (2.0 * std::f64::consts::PI))
            .sum::<f64>()
            / g.len() as f64;
        assert_rel(
            measured,
            expected,
            1e-6,
            &format!("periodogram near Ω = {w_mid:.3} rad/m"),
        );
    }
}

#[test]
fn phases_are_reproducible_uniform_and_independent() {
    let spec = track_spec(1.7);
    let a = track::realization(&spec, 3, 17);
    let b = track::realization(&spec, 3, 17);
    let c = track::realization(&spec, 3, 18);
    assert_eq!(a.phase_rad, b.phase_rad);
    assert_ne!(a.phase_rad, c.phase_rad);
    let all: Vec<f64> = (0..200)
        .flat_map(|r| track::realization(&spec, 3, r).phase_rad)
        .collect();
    let n = all.len() as f64;
    let mean = all.iter().sum::<f64>() / n;
    let var = all.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / n;
    let pi = std::f64::consts::PI;
    assert!(all.iter().all(|p| (-pi..pi).contains(p)));
    // Uniform on [−π, π): mean 0 (σ/√n = 0.0074), variance π²/3.
    assert!(mean.abs() < 0.03, "mean phase {mean}");
    assert_rel(var, pi * pi / 3.0, 0.02, "phase variance");
}

#[test]
fn ramp_is_c2_smooth() {
    let l0 = 50.0;
    assert_eq!(track::ramp(0.0, l0), (0.0, 0.0));
    assert_eq!(track::ramp(l0, l0), (1.0, 0.0));
    let h = 1e-5;
    let mut last = 0.0;
    for i in 1..100 {
        let x = i as f64 * l0 / 100.0;
        let (f, df) = track::ramp(x, l0);
        assert!(f >= last);
        last = f;
        let fd = (track::ramp(x + h, l0).0 - track::ramp(x - h, l0).0) / (2.0 * h);
        assert!((df - fd).abs() < 1e-8, "f'({x}) = {df} vs {fd}");
    }
}

#[test]
fn time_engine_matches_closed_form_at_every_point() {
    // Full 2 km runs, healthy 15-DOF and 20-DOF with a removed damper: the exact discrete system
    // with the cubic-Hermite input must stay within 0.1 % RMS of the closed-form steady state at
    // every point, axle boxes included (measured: ~1e-6).
    let cases = [
        (ModelKind::Dof15, DampingFactors::HEALTHY),
        (
            ModelKind::Dof20,
            DampingFactors::from_array([0.0, 1.0, 1.0, 0.5]),
        ),
    ];
    for (kind, d) in cases {
        let c = case(kind, d, 1.7, 2, 2000.0, 0.0);
        let out = reference::simulate(&c.job, 0).unwrap();
        let w = c.job.grid.window(0);
        let y = spectral::steady_state(
            &c.ss,
            &c.job.track,
            c.job.speed_mps,
            &c.job.delays_m,
            c.job.system.dt_s,
            w,
        );
        for (p, name) in kind.point_names().iter().enumerate() {
            let cf = (y.iter().map(|v| v[p] * v[p]).sum::<f64>() / y.len() as f64).sqrt();
            eprintln!(
                "{kind:?} {name}: time {:.6} vs closed form {cf:.6} ({:.1e} relative)",
                out.rms()[0][p],
                (out.rms()[0][p] - cf).abs() / cf
            );
            assert_rel(
                out.rms()[0][p],
                cf,
                1e-3,
                &format!("{kind:?} {name} time vs closed form"),
            );
        }
    }
}

#[test]
fn monte_carlo_mean_converges_to_spectral_rms() {
    // E[mean square] over random phases equals the spectral line sum exactly; the sample mean of
    // 16 full runs must lie within 3 standard errors of it.
    let n = 16;
    let kind = ModelKind::Dof15;
    let runs: Vec<Vec<f64>> = (0..n)
        .map(|r| {
            let c = case(kind, DampingFactors::HEALTHY, 1.4, 100 + r, 2000.0, 0.0);
            reference::simulate(&c.job, 0).unwrap().mean_square[0].clone()
        })
        .collect();
    let c = case(kind, DampingFactors::HEALTHY, 1.4, 0, 2000.0, 0.0);
    let lines = track::lines(&track_spec(1.4));
    let rms = spectral::stationary_rms(
        &c.ss,
        &lines.omega_rad_m,
        &lines.amp_m,
        c.job.speed_mps,
        &c.job.delays_m,
    );
    for p in 0..4 {
        let v: Vec<f64> = runs.iter().map(|r| r[p]).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let se = sd / (n as f64).sqrt();
        let target = rms[p] * rms[p];
        assert!(
            (mean - target).abs() <= 3.0 * se + 1e-4 * target,
            "point {p}: MC mean square {mean} vs spectral {target} (SE {se})"
        );
        // And the scatter is the small one random phases give over 2 km (≈ ±0.4 % RMS).
        assert!(
            sd / target < 0.03,
            "point {p}: relative SD of mean square {}",
            sd / target
        );
    }
}

#[test]
fn paper_table2_within_one_percentage_point() {
    // Dumitriu Table 2: |simulated − measured mean| / measured mean, 15-DOF, 137 km/h.
    let measured = [1.56, 1.69, 1.44, 1.48];
    let table = [
        (1.4, [11.54, 10.65, 18.75, 20.27]),
        (1.7, [7.69, 8.87, 1.39, 3.38]),
    ];
    for (sigma, printed) in table {
        let c = case(
            ModelKind::Dof15,
            DampingFactors::HEALTHY,
            sigma,
            0,
            2000.0,
            0.0,
        );
        let lines = track::lines(&track_spec(sigma));
        let rms = spectral::stationary_rms(
            &c.ss,
            &lines.omega_rad_m,
            &lines.amp_m,
            c.job.speed_mps,
            &c.job.delays_m,
        );
        for p in 0..4 {
            let pct = 100.0 * (rms[p] - measured[p]).abs() / measured[p];
            assert!(
                (pct - printed[p]).abs() <= 1.0,
                "σ = {sigma} mm, point {p}: {pct:.2} % vs the paper's {:.2} %",
                printed[p]
            );
        }
    }
}

#[test]
fn windows_partition_the_evaluation_interval() {
    // The mean of the window mean-squares (equal lengths) equals the mean square over their union.
    let c = case(
        ModelKind::Dof15,
        DampingFactors::HEALTHY,
        1.7,
        4,
        2000.0,
        20.0,
    );
    assert_eq!(c.job.grid.n_windows, 2);
    let (out, hist) = reference::simulate_history(&c.job, 0).unwrap();
    for w in 0..2 {
        let r = c.job.grid.window(w);
        let ms: f64 = hist.y[r.clone()].iter().map(|y| y[0] * y[0]).sum::<f64>() / r.len() as f64;
        assert_rel(out.mean_square[w][0], ms, 1e-12, "window mean square");
    }
}

#[test]
fn a_diverging_run_is_reported_not_written() {
    // An unstable discrete system (Φ scaled beyond the unit circle) must end in Diverged with the
    // run index and time, never in numbers.
    let mut c = case(
        ModelKind::Dof15,
        DampingFactors::HEALTHY,
        1.7,
        0,
        400.0,
        0.0,
    );
    let mut sys = (*c.job.system).clone();
    sys.phi *= 1.01;
    c.job.system = std::sync::Arc::new(sys);
    match reference::simulate(&c.job, 7) {
        Err(railfault::engine::EngineError::Diverged { run, t_s }) => {
            assert_eq!(run, 7);
            assert!(t_s > 0.0);
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
}

#[test]
fn too_coarse_a_step_is_refused_with_the_limit() {
    let c = case(
        ModelKind::Dof20,
        DampingFactors::HEALTHY,
        1.7,
        0,
        400.0,
        0.0,
    );
    let radius = railfault::model::modes::spectral_radius(&c.ss);
    let max_exc = track::wavenumber(3.0) * 137.0 / 3.6;
    assert!(railfault::engine::check_step(1.0 / 2048.0, radius, max_exc).is_ok());
    // π/|λ|max ≈ 7.0e-4 s: 1/1000 s puts the 711 Hz rail mode above Nyquist.
    let e = railfault::engine::check_step(1.0 / 1000.0, radius, max_exc).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("Nyquist") && msg.contains("7.0"), "{msg}");
}
