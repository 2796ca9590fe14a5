//! Band-pass filters of the band-limited features: the digital Butterworth band-pass that
//! `scipy.signal.butter(2, [f1, f2], btype="bandpass", fs=1/dt, output="sos")` designs, its
//! frequency response and noise gain, and the filter step the CPU engines share.
//!
//! Owns the design (the analog prototype, the band transform, the bilinear transform with
//! scipy's prewarping, scipy's pairing of poles and zeros into two second-order sections) and
//! [`BandSet`], what an engine is asked to filter: a band and the points whose band-passed
//! signals' window covariance it accumulates. Must not know features, sensors or files.
//!
//! The filter runs over a run's output samples from its first sample with zero initial state,
//! section by section in scipy's direct form II transposed (`sosfilt`), so a feature can be
//! reproduced from `simulate`'s time series.

use nalgebra::Complex;
use std::f64::consts::PI;

/// One second-order section, a₀ = 1: y = b₀x + s₀, s₀ ← b₁x − a₁y + s₁, s₁ ← b₂x − a₂y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    pub b: [f64; 3],
    /// a₁, a₂ (a₀ = 1).
    pub a: [f64; 2],
}

/// Two second-order sections in cascade (scipy's `sos` rows [b₀, b₁, b₂, 1, a₁, a₂]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sos {
    pub sections: [Section; 2],
}

/// A band (Hz) and the points (output indices, ascending) whose band-passed signals' window
/// covariance an engine accumulates: per window, the mean of z_i·z_j for every pair of the
/// set's points, packed as [`super::pair_index`] over the set.
#[derive(Debug, Clone, PartialEq)]
pub struct BandSet {
    pub band_hz: [f64; 2],
    pub points: Vec<usize>,
}

impl BandSet {
    /// The filter of this band at step `dt_s`.
    pub fn sos(&self, dt_s: f64) -> Sos {
        butter_bandpass(self.band_hz[0], self.band_hz[1], dt_s)
    }
}

/// What makes a band unusable at step `dt_s` for windows of `window_s` seconds, or `None`:
/// edges not positive, not increasing, at or above the Nyquist frequency, or a band too narrow
/// (or a lower edge too low) for a window to resolve (less than 1/window_s).
pub fn band_problem(band_hz: [f64; 2], dt_s: f64, window_s: f64) -> Option<String> {
    let [f1, f2] = band_hz;
    let nyquist = 0.5 / dt_s;
    if !(f1.is_finite() && f2.is_finite()) || f1 <= 0.0 {
        return Some(format!(
            "the band's edges must be finite and > 0 Hz (got [{f1}, {f2}])"
        ));
    }
    if f2 <= f1 {
        return Some(format!(
            "the band's upper edge must exceed its lower edge (got [{f1}, {f2}])"
        ));
    }
    if f2 >= nyquist {
        return Some(format!(
            "the band's upper edge {f2} Hz is not below the Nyquist frequency {nyquist} Hz \
             (1/(2·run.dt_s))"
        ));
    }
    let resolution = 1.0 / window_s;
    if f1 < resolution || f2 - f1 < resolution {
        return Some(format!(
            "a window of {window_s} s resolves bands whose lower edge and width are at least \
             1/window = {resolution:.4} Hz (got [{f1}, {f2}])"
        ));
    }
    None
}

/// scipy's digital Butterworth band-pass of order 2 per edge for edges `f1_hz` < `f2_hz` and
/// step `dt_s`: the analog prototype's poles −e^{∓iπ/4}, the low-pass to band-pass transform at
/// the prewarped edges 4·tan(π f/fs), the bilinear transform at fs = 2, and scipy's `zpk2sos`
/// pairing ("nearest": the pole pair nearest the unit circle last, with its nearest zeros; the
/// gain on the first section). Edges must pass [`band_problem`].
pub fn butter_bandpass(f1_hz: f64, f2_hz: f64, dt_s: f64) -> Sos {
    let fs = 1.0 / dt_s;
    // scipy: Wn = f/(fs/2), warped = 2·fs_pre·tan(π Wn / fs_pre) with fs_pre = 2.
    let warp = |f: f64| 2.0 * 2.0 * (PI * (f / (fs / 2.0)) / 2.0).tan();
    let (w1, w2) = (warp(f1_hz), warp(f2_hz));
    let bw = w2 - w1;
    let wo = (w1 * w2).sqrt();
    // buttap(2): p = −exp(iπm/4), m = −1, 1; k = 1.
    let proto = [-1.0, 1.0].map(|m: f64| -Complex::new(0.0, PI * m / 4.0).exp());
    // lp2bp_zpk: p_lp ± √(p_lp² − ωo²), two zeros at s = 0, gain bw².
    let p_lp = proto.map(|p| p * (bw / 2.0));
    let root = p_lp.map(|p| (p * p - Complex::new(wo * wo, 0.0)).sqrt());
    let analog = [
        p_lp[0] + root[0],
        p_lp[1] + root[1],
        p_lp[0] - root[0],
        p_lp[1] - root[1],
    ];
    // bilinear_zpk at fs = 2 (fs2 = 4): zeros at 1 (from s = 0) and −1 (the excess poles).
    let fs2 = Complex::new(4.0, 0.0);
    let poles = analog.map(|p| (fs2 + p) / (fs2 - p));
    let den = analog
        .iter()
        .fold(Complex::new(1.0, 0.0), |acc, p| acc * (fs2 - p));
    let k = bw * bw * (Complex::new(16.0, 0.0) / den).re;
    // zpk2sos: one pole of each conjugate pair (positive imaginary part); the worst (nearest
    // the unit circle) goes last with the two zeros nearest it.
    let mut upper: Vec<Complex<f64>> = poles.iter().copied().filter(|p| p.im > 0.0).collect();
    upper.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    assert_eq!(
        upper.len(),
        2,
        "a band-pass of order 2 has two complex pole pairs"
    );
    let worst = if (1.0 - upper[0].norm()).abs() <= (1.0 - upper[1].norm()).abs() {
        0
    } else {
        1
    };
    let (last, first) = (upper[worst], upper[1 - worst]);
    let last_zero = if (last - 1.0).norm() <= (last + 1.0).norm() {
        1.0
    } else {
        -1.0
    };
    let section = |p: Complex<f64>, zero: f64, gain: f64| Section {
        // poly([z, z]) = [1, −2z, z²]; poly([p, p̄]) = [1, −2 Re p, |p|²].
        b: [gain, gain * (-2.0 * zero), gain * (zero * zero)],
        a: [-p.re - p.re, p.re * p.re + p.im * p.im],
    };
    Sos {
        sections: [section(first, -last_zero, k), section(last, last_zero, 1.0)],
    }
}

impl Sos {
    /// One sample `x` through both sections with states `s` (two per section), scipy's
    /// `sosfilt` arithmetic; returns the filtered sample.
    #[inline(always)]
    pub fn step(&self, s: &mut [f64; 4], x: f64) -> f64 {
        let mut v = x;
        for (sec, st) in self.sections.iter().zip(s.chunks_exact_mut(2)) {
            let y = sec.b[0] * v + st[0];
            st[0] = sec.b[1] * v - sec.a[0] * y + st[1];
            st[1] = sec.b[2] * v - sec.a[1] * y;
            v = y;
        }
        v
    }

    /// H(e^{iωΔt}) at `omega_dt` = ωΔt (rad per sample).
    pub fn response(&self, omega_dt: f64) -> Complex<f64> {
        let z1 = Complex::from_polar(1.0, -omega_dt);
        let z2 = z1 * z1;
        self.sections.iter().fold(Complex::new(1.0, 0.0), |h, s| {
            h * (s.b[0] + z1 * s.b[1] + z2 * s.b[2]) / (1.0 + z1 * s.a[0] + z2 * s.a[1])
        })
    }

    /// Σ h_n² over the impulse response: the variance a unit white sequence keeps through the
    /// filter (what a sensor's white noise floor contributes to a band's mean square).
    pub fn noise_gain(&self) -> f64 {
        let mut s = [0.0; 4];
        let mut sum = self.step(&mut s, 1.0).powi(2);
        // The poles lie inside the unit circle: the tail decays geometrically; stop once the
        // state holds nothing the sum could still see.
        for n in 1..10_000_000usize {
            let h = self.step(&mut s, 0.0);
            sum += h * h;
            if n % 1024 == 0 && s.iter().map(|v| v * v).sum::<f64>() < 1e-34 * sum {
                break;
            }
        }
        sum
    }
}

/// The analog Butterworth band-pass prototype's |H(iΩ)|² = 1 / (1 + ((Ω² − Ω₀²)/(B Ω))⁴) at
/// the prewarped frequency Ω = (2/Δt) tan(ωΔt/2) for edges f1, f2: what the digital design
/// must equal at every frequency (−3 dB, 1/2, at the edges themselves).
pub fn prototype_power(f1_hz: f64, f2_hz: f64, dt_s: f64, f_hz: f64) -> f64 {
    let warp = |f: f64| 2.0 / dt_s * (PI * f * dt_s).tan();
    let (w1, w2, w) = (warp(f1_hz), warp(f2_hz), warp(f_hz));
    let q = (w * w - w1 * w2) / ((w2 - w1) * w);
    1.0 / (1.0 + q.powi(4))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Guards the design against the analog prototype it is the bilinear image of: at the
    /// edges the power gain is 1/2 (−3 dB) within 1 %, and at every frequency of a grid from
    /// 0.1 Hz to near Nyquist it equals the prototype at the prewarped frequency (to 1e-7:
    /// the bilinear transform with prewarping maps the prototype exactly; what is left is
    /// rounding, largest far below a low band, where evaluating 1 − 2z⁻¹ + z⁻² at ωΔt ≈ 3e-4
    /// cancels to ε/(ωΔt)² ≈ 1e-9).
    #[test]
    fn response_is_the_prewarped_analog_prototype() {
        let dt = 1.0 / 2048.0;
        for [f1, f2] in [
            [4.0, 9.0],
            [5.0, 8.0],
            [0.5, 2.0],
            [50.0, 400.0],
            [300.0, 1000.0],
        ] {
            let sos = butter_bandpass(f1, f2, dt);
            let power = |f: f64| sos.response(2.0 * PI * f * dt).norm_sqr();
            for f in [f1, f2] {
                let db = 10.0 * power(f).log10();
                assert!(
                    (db / -3.0103 - 1.0).abs() < 0.01,
                    "[{f1}, {f2}] at {f} Hz: {db} dB"
                );
            }
            for i in 1..400 {
                let f = 0.1 * (1023.0f64 / 0.1).powf(i as f64 / 400.0);
                let want = prototype_power(f1, f2, dt, f);
                let got = power(f);
                assert!(
                    (got - want).abs() <= 1e-7 * want.max(1e-6),
                    "[{f1}, {f2}] at {f} Hz: {got} vs {want}"
                );
            }
        }
    }

    /// Guards the noise gain: Σ h² is (1/2π)∫|H|² over a period (Parseval), here by the
    /// trapezoid rule on a fine grid (periodic integrand: spectrally accurate).
    #[test]
    fn noise_gain_is_parseval() {
        let dt = 1.0 / 2048.0;
        let sos = butter_bandpass(4.0, 9.0, dt);
        let n = 1 << 22;
        let integral: f64 = (0..n)
            .map(|k| sos.response(2.0 * PI * k as f64 / n as f64).norm_sqr())
            .sum::<f64>()
            / n as f64;
        let g = sos.noise_gain();
        assert!((g / integral - 1.0).abs() < 1e-6, "{g} vs {integral}");
    }

    #[test]
    fn bad_bands_say_why() {
        let dt = 1.0 / 2048.0;
        for (b, why) in [
            ([0.0, 9.0], "> 0"),
            ([-1.0, 9.0], "> 0"),
            ([9.0, 4.0], "upper edge must exceed"),
            ([4.0, 1024.0], "Nyquist"),
            ([4.0, 4.01], "resolves"),
            ([0.01, 9.0], "resolves"),
        ] {
            let e = band_problem(b, dt, 20.0).expect("refused");
            assert!(e.contains(why), "{b:?}: {e}");
        }
        assert_eq!(band_problem([4.0, 9.0], dt, 20.0), None);
    }
}
