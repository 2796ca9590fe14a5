//! Frequency-domain truths: the frequency response H(iω), the closed-form steady state of a given
//! realization, and the exact stationary RMS over the synthesis lines.
//!
//! For η_j(t) = Σ_k U_k cos(Ω_k(Vt − d_j) + φ_k) the steady state is
//! y(t) = Re Σ_k U_k e^{iφ_k} [Σ_j H_j(iΩ_kV) e^{−iΩ_k d_j}] e^{iΩ_kVt}; its mean square over
//! random phases is Σ_k U_k² |Σ_j H_j e^{−iΩ_k d_j}|² / 2 — what the Monte Carlo mean of the
//! time-domain mean square converges to. Where the rails differ, the cross-level h enters the
//! inputs 4 and 5 (under wheelsets 1 and 2, [`crate::model::Inputs::PerWheel`]; 4–7 under all
//! four with [`crate::model::Inputs::BothBogies`]); being
//! independent of η, its lines add their own mean square. The same sums over products of two
//! points' phasors give the stationary covariance ([`stationary_covariance`]). A wheel
//! eccentricity is one more harmonic per wheelset, at ω = V/R with a uniform phase of its own,
//! independent of the track and of the other wheelsets: its mean square adds
//! ([`eccentricity_mean_square`]).

use nalgebra::{Complex, DMatrix, DVector};

use super::Eccentricity;
use crate::model::{StateSpace, N_INPUTS};
use crate::track::Realization;

/// H(iω) = C (iωI − A)⁻¹ B + D, p × m.
pub fn frequency_response(ss: &StateSpace, omega_rad_s: f64) -> DMatrix<Complex<f64>> {
    let n = ss.n_states();
    let mut m: DMatrix<Complex<f64>> = ss.a.map(|v| Complex::new(-v, 0.0));
    for i in 0..n {
        m[(i, i)] += Complex::new(0.0, omega_rad_s);
    }
    let b = ss.b.map(|v| Complex::new(v, 0.0));
    let x = m
        .lu()
        .solve(&b)
        .expect("iωI − A is singular only on an undamped mode");
    ss.c.map(|v| Complex::new(v, 0.0)) * x + ss.d.map(|v| Complex::new(v, 0.0))
}

/// Σ_j H_{first+j}(iΩ_kV) e^{−iΩ_k d_j} per line over the inputs `first..first + delays.len()`
/// (none past the system's inputs), p entries each.
fn gains(
    ss: &StateSpace,
    omega_rad_m: &[f64],
    speed_mps: f64,
    first: usize,
    delays_m: &[f64],
) -> Vec<DVector<Complex<f64>>> {
    let inputs = ss.b.ncols().saturating_sub(first).min(delays_m.len());
    omega_rad_m
        .iter()
        .map(|&w| {
            let mut g = DVector::zeros(ss.n_outputs());
            if inputs == 0 {
                return g;
            }
            let h = frequency_response(ss, w * speed_mps);
            for (j, &d) in delays_m.iter().take(inputs).enumerate() {
                let e = Complex::from_polar(1.0, -w * d);
                for p in 0..ss.n_outputs() {
                    g[p] += h[(p, first + j)] * e;
                }
            }
            g
        })
        .collect()
}

/// Complex output phasor per line (without U_k e^{iφ_k}): Σ_j H_j(iΩ_kV) e^{−iΩ_k d_j}, p entries.
pub fn line_gains(
    ss: &StateSpace,
    omega_rad_m: &[f64],
    speed_mps: f64,
    delays_m: &[f64; 4],
) -> Vec<DVector<Complex<f64>>> {
    gains(ss, omega_rad_m, speed_mps, 0, delays_m)
}

/// Complex output phasor per cross-level line: Σ_j H_{4+j}(iΩ_kV) e^{−iΩ_k d_j} over the
/// wheelsets the system has a cross-level input for (1, 2 with 6 inputs; 1–4 with 8); zero for
/// a system without cross-level inputs.
pub fn cross_level_gains(
    ss: &StateSpace,
    omega_rad_m: &[f64],
    speed_mps: f64,
    delays_m: &[f64; 4],
) -> Vec<DVector<Complex<f64>>> {
    gains(ss, omega_rad_m, speed_mps, N_INPUTS, &delays_m[..])
}

/// Exact stationary RMS of every output point for lines with amplitudes `amp_m` (m/s²).
pub fn stationary_rms(
    ss: &StateSpace,
    omega_rad_m: &[f64],
    amp_m: &[f64],
    speed_mps: f64,
    delays_m: &[f64; 4],
) -> Vec<f64> {
    stationary_mean_square(ss, (omega_rad_m, amp_m), None, speed_mps, delays_m)
        .into_iter()
        .map(f64::sqrt)
        .collect()
}

/// Exact stationary mean square of every output point ((m/s²)²): the centreline lines
/// (wavenumbers, amplitudes) plus, if given, the cross-level lines — the sum of the two parts.
pub fn stationary_mean_square(
    ss: &StateSpace,
    centreline: (&[f64], &[f64]),
    cross_level: Option<(&[f64], &[f64])>,
    speed_mps: f64,
    delays_m: &[f64; 4],
) -> Vec<f64> {
    let mut ms = vec![0.0; ss.n_outputs()];
    let mut add = |gains: Vec<DVector<Complex<f64>>>, amp: &[f64]| {
        for (g, u) in gains.iter().zip(amp) {
            for (p, v) in ms.iter_mut().enumerate() {
                *v += 0.5 * u * u * g[p].norm_sqr();
            }
        }
    };
    add(
        line_gains(ss, centreline.0, speed_mps, delays_m),
        centreline.1,
    );
    if let Some((w, u)) = cross_level {
        add(cross_level_gains(ss, w, speed_mps, delays_m), u);
    }
    ms
}

/// Exact stationary mean square ((m/s²)²) of an extra process e on rail `rail` alone (0 = under
/// wheel 1, s = −1; 1 = under wheel 2, s = +1), with lines (wavenumbers, amplitudes): e enters as
/// η + e/2 and h + s e/2, so its phasor per line is (G_η + s G_h)/2 (G_h = 0 for a system
/// without cross-level inputs, which sees e/2 on the centreline as the time-domain engines do).
pub fn rough_rail_mean_square(
    ss: &StateSpace,
    rail: usize,
    lines: (&[f64], &[f64]),
    speed_mps: f64,
    delays_m: &[f64; 4],
) -> Vec<f64> {
    let mut ms = vec![0.0; ss.n_outputs()];
    let s = if rail == 0 { -1.0 } else { 1.0 };
    let centre = line_gains(ss, lines.0, speed_mps, delays_m);
    let cross = cross_level_gains(ss, lines.0, speed_mps, delays_m);
    for ((g, h), u) in centre.iter().zip(&cross).zip(lines.1) {
        for (p, v) in ms.iter_mut().enumerate() {
            *v += 0.5 * u * u * (0.5 * (g[p] + h[p] * s)).norm_sqr();
        }
    }
    ms
}

/// Exact stationary covariance E[y_i y_j] of every pair of points i ≤ j ((m/s²)², packed as
/// [`super::pair_index`]): Σ_k U_k² Re(g_ik conj(g_jk)) / 2 over the centreline lines plus, if
/// given, the cross-level lines — what the Monte Carlo mean of the window covariance converges
/// to. Its diagonal is [`stationary_mean_square`] bit for bit, so the expected mean square of a
/// combination wᵀy is [`super::combination_mean_square`] of it.
pub fn stationary_covariance(
    ss: &StateSpace,
    centreline: (&[f64], &[f64]),
    cross_level: Option<(&[f64], &[f64])>,
    speed_mps: f64,
    delays_m: &[f64; 4],
) -> Vec<f64> {
    let p = ss.n_outputs();
    let mut cov = vec![0.0; super::pair_count(p)];
    let mut add = |gains: Vec<DVector<Complex<f64>>>, amp: &[f64]| {
        for (g, u) in gains.iter().zip(amp) {
            for ((i, j), v) in super::pairs(p).zip(cov.iter_mut()) {
                *v += if i == j {
                    0.5 * u * u * g[i].norm_sqr()
                } else {
                    0.5 * u * u * (g[i] * g[j].conj()).re
                };
            }
        }
    };
    add(
        line_gains(ss, centreline.0, speed_mps, delays_m),
        centreline.1,
    );
    if let Some((w, u)) = cross_level {
        add(cross_level_gains(ss, w, speed_mps, delays_m), u);
    }
    cov
}

/// The stationary covariance of the band-passed points `points` (packed over them, as
/// [`super::band::BandSet`]): each line's share of [`stationary_covariance`] weighted by the
/// filter's |H(e^{iωΔt})|² at the line's frequency ω = Ω_k V (a sampled sinusoid through the
/// filter keeps its frequency and is scaled by |H|), what the Monte Carlo mean of an engine's
/// band covariance converges to (past the filter's transient).
#[allow(clippy::too_many_arguments)]
pub fn stationary_band_covariance(
    ss: &StateSpace,
    centreline: (&[f64], &[f64]),
    cross_level: Option<(&[f64], &[f64])>,
    speed_mps: f64,
    delays_m: &[f64; 4],
    sos: &super::band::Sos,
    dt_s: f64,
    points: &[usize],
) -> Vec<f64> {
    let n = points.len();
    let mut cov = vec![0.0; super::pair_count(n)];
    let mut add = |omega: &[f64], gains: Vec<DVector<Complex<f64>>>, amp: &[f64]| {
        for ((g, u), w) in gains.iter().zip(amp).zip(omega) {
            let weight = sos.response(w * speed_mps * dt_s).norm_sqr();
            for ((i, j), v) in super::pairs(n).zip(cov.iter_mut()) {
                let (a, b) = (points[i], points[j]);
                *v += 0.5 * u * u * weight * (g[a] * g[b].conj()).re;
            }
        }
    };
    add(
        centreline.0,
        line_gains(ss, centreline.0, speed_mps, delays_m),
        centreline.1,
    );
    if let Some((w, u)) = cross_level {
        add(w, cross_level_gains(ss, w, speed_mps, delays_m), u);
    }
    cov
}

/// The closed-form steady state of one realization (ramp ignored), sampled at t = n·dt for n in
/// `range`; returns `y[sample][point]`.
pub fn steady_state(
    ss: &StateSpace,
    track: &Realization,
    speed_mps: f64,
    delays_m: &[f64; 4],
    dt_s: f64,
    range: std::ops::Range<usize>,
) -> Vec<Vec<f64>> {
    let mut gains = line_gains(ss, &track.omega_rad_m, speed_mps, delays_m);
    let mut omega = track.omega_rad_m.clone();
    let mut amp = track.amp_m.clone();
    let mut phase = track.phase_rad.clone();
    if let Some(h) = &track.cross_level {
        gains.extend(cross_level_gains(ss, &h.omega_rad_m, speed_mps, delays_m));
        omega.extend(&h.omega_rad_m);
        amp.extend(&h.amp_m);
        phase.extend(&h.phase_rad);
    }
    let p = ss.n_outputs();
    let k = gains.len();
    // Phasors Y_k e^{iω_k t}, advanced by rotation and re-anchored every 256 samples.
    let y0: Vec<Vec<Complex<f64>>> = (0..k)
        .map(|i| {
            let a = Complex::from_polar(amp[i], phase[i]);
            (0..p).map(|q| gains[i][q] * a).collect()
        })
        .collect();
    let omega_t: Vec<f64> = omega.iter().map(|w| w * speed_mps).collect();
    let rot: Vec<Complex<f64>> = omega_t
        .iter()
        .map(|w| Complex::from_polar(1.0, w * dt_s))
        .collect();
    let mut phasor = vec![Complex::new(0.0, 0.0); k];
    let mut out = Vec::with_capacity(range.len());
    for (count, n) in range.enumerate() {
        if count % 256 == 0 {
            for i in 0..k {
                phasor[i] = Complex::from_polar(1.0, omega_t[i] * dt_s * n as f64);
            }
        }
        let mut y = vec![0.0; p];
        for i in 0..k {
            for q in 0..p {
                y[q] += (y0[i][q] * phasor[i]).re;
            }
            phasor[i] *= rot[i];
        }
        out.push(y);
    }
    out
}

/// Output phasor of the eccentricity on each wheelset j: H_{:,j}(iω) c + H_{:,4+j}(iω) x at
/// ω = V/R, with c and x its centreline and cross-level amplitudes (the cross-level part only
/// where the system has wheelset j's cross-level input), without the phase e^{iφ_j}: p
/// entries each.
pub fn eccentricity_gains(
    ss: &StateSpace,
    ecc: &Eccentricity,
    speed_mps: f64,
) -> [DVector<Complex<f64>>; 4] {
    let h = frequency_response(ss, ecc.frequency_rad_s(speed_mps));
    let m = ss.b.ncols();
    std::array::from_fn(|j| {
        DVector::from_fn(ss.n_outputs(), |p, _| {
            let mut g = h[(p, j)] * ecc.centre_m;
            if N_INPUTS + j < m {
                g += h[(p, N_INPUTS + j)] * ecc.cross_m;
            }
            g
        })
    })
}

/// Stationary mean square ((m/s²)²) of the eccentricity's response: its expectation over the
/// wheelsets' independent uniform phases, Σ_j |H_{η_j} c + H_{h_j} x|² / 2 (one phase per
/// wheelset, the same for its centreline and cross-level inputs), at ω = V/R.
pub fn eccentricity_mean_square(ss: &StateSpace, ecc: &Eccentricity, speed_mps: f64) -> Vec<f64> {
    let g = eccentricity_gains(ss, ecc, speed_mps);
    (0..ss.n_outputs())
        .map(|p| g.iter().map(|gj| 0.5 * gj[p].norm_sqr()).sum())
        .collect()
}

/// Stationary covariance of the eccentricity's response (packed as [`super::pair_index`]):
/// Σ_j Re(g_ja conj(g_jb)) / 2; its diagonal is [`eccentricity_mean_square`].
pub fn eccentricity_covariance(ss: &StateSpace, ecc: &Eccentricity, speed_mps: f64) -> Vec<f64> {
    let g = eccentricity_gains(ss, ecc, speed_mps);
    super::pairs(ss.n_outputs())
        .map(|(a, b)| {
            g.iter()
                .map(|gj| {
                    if a == b {
                        0.5 * gj[a].norm_sqr()
                    } else {
                        0.5 * (gj[a] * gj[b].conj()).re
                    }
                })
                .sum()
        })
        .collect()
}

/// The closed-form steady state of the eccentricity alone for its phases (ramp ignored),
/// y(t_n) = Re Σ_j g_j e^{iφ_j} e^{iΩ x_n} with x_n = n V dt, sampled for n in `range`;
/// `y[sample][point]`.
pub fn eccentricity_steady_state(
    ss: &StateSpace,
    ecc: &Eccentricity,
    speed_mps: f64,
    dt_s: f64,
    range: std::ops::Range<usize>,
) -> Vec<Vec<f64>> {
    let g = eccentricity_gains(ss, ecc, speed_mps);
    let p = ss.n_outputs();
    let y0: Vec<Complex<f64>> = (0..p)
        .map(|q| {
            (0..4)
                .map(|j| g[j][q] * Complex::from_polar(1.0, ecc.phase_rad[j]))
                .sum()
        })
        .collect();
    let step_m = speed_mps * dt_s;
    range
        .map(|n| {
            let e = Complex::from_polar(1.0, ecc.wavenumber_rad_m * (step_m * n as f64));
            y0.iter().map(|y| (y * e).re).collect()
        })
        .collect()
}
