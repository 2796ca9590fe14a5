//! Track irregularities: the ORE B176 vertical-level spectrum and its cross-level companion, the
//! quality constants from σ (UIC 518, EN 13848), spectral synthesis with counter-based random
//! phases, the smoothing ramp.
//!
//! Each rail k of a wheelset at x carries η(x) + s_k h(x) (s = −1 for wheel 1, +1 for wheel 2):
//! η is the centreline vertical level, h half the height difference between the rails, two
//! independent processes with their own phases.
//!
//! Pure functions: a realization is rebuilt from (seed, realization index) alone, anywhere, on
//! any backend. No I/O, no GPU.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Ω_c of ORE B176 (rad/m).
pub const OMEGA_C: f64 = 0.8246;
/// Ω_r of ORE B176 (rad/m).
pub const OMEGA_R: f64 = 0.0206;
/// Ω_s of the ORE B176 cross-level spectrum (rad/m).
pub const OMEGA_S: f64 = 0.4380;

/// UIC 518 track quality levels at 120–160 km/h.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Quality {
    QN1,
    QN2,
}

impl Quality {
    /// σ of the vertical irregularities over 3–25 m (mm).
    pub fn sigma_mm(self) -> f64 {
        match self {
            Quality::QN1 => 1.4,
            Quality::QN2 => 1.7,
        }
    }
    /// Parses "QN1"/"QN2" (case-insensitive).
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_uppercase().as_str() {
            "QN1" => Some(Quality::QN1),
            "QN2" => Some(Quality::QN2),
            _ => None,
        }
    }
}

/// What the synthesis needs to know about the track (the `[track]` section, resolved).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackSpec {
    /// σ over `sigma_band_m` (mm).
    pub sigma_mm: f64,
    /// Wavelength band over which σ is defined (m; min, max).
    pub sigma_band_m: [f64; 2],
    /// Wavelength band of the synthesis (m; min, max).
    pub wavelength_m: [f64; 2],
    /// Number of spectral lines N + 1.
    pub components: usize,
    /// Length of the smoothing ramp L_0 (m).
    pub ramp_m: f64,
    /// Jitter each line uniformly within its bin (breaks the 2π/ΔΩ periodicity).
    pub jitter: bool,
    /// σ of the cross-level h over σ of the centreline level, both over `sigma_band_m`
    /// (0 = identical rails, the paper's model). `sigma_mm` is then per rail.
    pub cross_level_ratio: f64,
}

impl TrackSpec {
    /// σ of the centreline vertical level (mm): σ per rail / √(1 + ratio²).
    pub fn centreline_sigma_mm(&self) -> f64 {
        if self.cross_level_ratio == 0.0 {
            self.sigma_mm
        } else {
            self.sigma_mm / (1.0 + self.cross_level_ratio * self.cross_level_ratio).sqrt()
        }
    }
    /// σ of the cross-level h (mm).
    pub fn cross_level_sigma_mm(&self) -> f64 {
        self.cross_level_ratio * self.centreline_sigma_mm()
    }
}

/// ORE B176 PSD Φ(Ω) = A Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)), in m²/(rad/m).
pub fn psd(omega_rad_m: f64, a: f64) -> f64 {
    let w2 = omega_rad_m * omega_rad_m;
    a * OMEGA_C * OMEGA_C / ((w2 + OMEGA_R * OMEGA_R) * (w2 + OMEGA_C * OMEGA_C))
}

/// I_0 = ∫ dΩ / ((Ω² + Ω_r²)(Ω² + Ω_c²)) over [Ω_1, Ω_2], in closed form.
pub fn i0(omega1: f64, omega2: f64) -> f64 {
    let (a, b) = (OMEGA_R, OMEGA_C);
    let prim = |w: f64| ((w / a).atan() / a - (w / b).atan() / b) / (b * b - a * a);
    prim(omega2) - prim(omega1)
}

/// ORE B176 cross-level PSD Φ_h(Ω) = A_h Ω_c² Ω² / ((Ω² + Ω_r²)(Ω² + Ω_c²)(Ω² + Ω_s²)),
/// in m²/(rad/m).
pub fn psd_cross(omega_rad_m: f64, a_h: f64) -> f64 {
    let w2 = omega_rad_m * omega_rad_m;
    a_h * OMEGA_C * OMEGA_C * w2
        / ((w2 + OMEGA_R * OMEGA_R) * (w2 + OMEGA_C * OMEGA_C) * (w2 + OMEGA_S * OMEGA_S))
}

/// I_h = ∫ Ω² dΩ / ((Ω² + Ω_r²)(Ω² + Ω_c²)(Ω² + Ω_s²)) over [Ω_1, Ω_2], in closed form (partial
/// fractions in Ω²: Σ_i α_i / (Ω² + a_i²) with α_i = −a_i² / Π_{j≠i}(a_j² − a_i²)).
pub fn i_cross(omega1: f64, omega2: f64) -> f64 {
    let a = [OMEGA_R, OMEGA_C, OMEGA_S];
    let mut total = 0.0;
    for i in 0..3 {
        let ai2 = a[i] * a[i];
        let mut den = 1.0;
        for (j, aj) in a.iter().enumerate() {
            if j != i {
                den *= aj * aj - ai2;
            }
        }
        let alpha = -ai2 / den;
        total += alpha * ((omega2 / a[i]).atan() - (omega1 / a[i]).atan()) / a[i];
    }
    total
}

/// Cross-level constant A_h from σ_h over a wavelength band, with the convention of the paper's
/// Eq. 4: σ_h² = (1/2π) ∫ Φ_h dΩ, so A_h = 2π σ_h² / (Ω_c² I_h). `sigma_m` in metres.
pub fn cross_level_constant(sigma_m: f64, band_m: [f64; 2]) -> f64 {
    let (w1, w2) = (wavenumber(band_m[1]), wavenumber(band_m[0]));
    2.0 * PI * sigma_m * sigma_m / (OMEGA_C * OMEGA_C * i_cross(w1, w2))
}

/// Wavenumber 2π/Λ (rad/m) of a wavelength (m).
pub fn wavenumber(wavelength_m: f64) -> f64 {
    2.0 * PI / wavelength_m
}

/// Quality constant A from σ over a wavelength band: σ² = (1/2π) ∫ Φ dΩ, so
/// A = 2π σ² / (Ω_c² I_0) (the paper's Eq. 4). `sigma_m` in metres.
pub fn quality_constant(sigma_m: f64, band_m: [f64; 2]) -> f64 {
    let (w1, w2) = (wavenumber(band_m[1]), wavenumber(band_m[0]));
    2.0 * PI * sigma_m * sigma_m / (OMEGA_C * OMEGA_C * i0(w1, w2))
}

/// The deterministic part of a realization: line wavenumbers and amplitudes.
#[derive(Debug, Clone)]
pub struct Lines {
    /// Ω_k (rad/m).
    pub omega_rad_m: Vec<f64>,
    /// U_k = sqrt(Φ(Ω_k) ΔΩ / π), in m.
    pub amp_m: Vec<f64>,
    /// ΔΩ (rad/m).
    pub d_omega: f64,
}

/// Nominal (unjittered) lines Ω_k = Ω_0 + kΔΩ, k = 0..N, ΔΩ = (Ω_N − Ω_0)/N.
pub fn lines(spec: &TrackSpec) -> Lines {
    let a = quality_constant(spec.centreline_sigma_mm() * 1e-3, spec.sigma_band_m);
    let w0 = wavenumber(spec.wavelength_m[1]);
    let wn = wavenumber(spec.wavelength_m[0]);
    let n = spec.components;
    let d_omega = if n > 1 {
        (wn - w0) / (n - 1) as f64
    } else {
        wn - w0
    };
    let omega: Vec<f64> = (0..n).map(|k| w0 + k as f64 * d_omega).collect();
    let amp = omega
        .iter()
        .map(|&w| (psd(w, a) * d_omega / PI).sqrt())
        .collect();
    Lines {
        omega_rad_m: omega,
        amp_m: amp,
        d_omega,
    }
}

/// Nominal (unjittered) cross-level lines on the grid of [`lines`]; `None` for identical rails.
pub fn cross_lines(spec: &TrackSpec) -> Option<Lines> {
    (spec.cross_level_ratio > 0.0).then(|| {
        let a_h = cross_level_constant(spec.cross_level_sigma_mm() * 1e-3, spec.sigma_band_m);
        let mut l = lines(spec);
        for (u, &w) in l.amp_m.iter_mut().zip(&l.omega_rad_m) {
            *u = (psd_cross(w, a_h) * l.d_omega / PI).sqrt();
        }
        l
    })
}

/// SplitMix64 finaliser: a bijective 64-bit mix.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Random streams drawn from the counter-based generator.
#[derive(Debug, Clone, Copy)]
pub enum Stream {
    Phase = 1,
    Jitter = 2,
    Sigma = 3,
    Speed = 4,
    Parameter = 5,
    CrossPhase = 6,
    CrossJitter = 7,
    /// Per-vehicle draws of a fleet (keyed by vehicle index, not realization).
    Vehicle = 8,
    /// Per-run payload.
    Payload = 9,
    /// Per-vehicle sensor gains and noise floors.
    Sensor = 10,
    /// Per-run damper reductions (`sweep.reduction_range`).
    Reduction = 11,
}

/// A uniform number in [0, 1) keyed by (seed, realization, stream, index): the same on every
/// machine and backend, and any key can be drawn alone.
pub fn uniform(seed: u64, realization: u64, stream: Stream, index: u64) -> f64 {
    let h = mix64(seed ^ mix64(realization ^ mix64((stream as u64) << 48 ^ index)));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Spectral lines with their phases: one random process along the track.
#[derive(Debug, Clone, PartialEq)]
pub struct LineSet {
    pub omega_rad_m: Vec<f64>,
    pub amp_m: Vec<f64>,
    /// φ_k uniform in [−π, π).
    pub phase_rad: Vec<f64>,
}

/// One track realization: the centreline lines with their phases (and jittered wavenumbers if
/// asked) and, where the rails differ, the cross-level lines.
#[derive(Debug, Clone)]
pub struct Realization {
    pub omega_rad_m: Vec<f64>,
    pub amp_m: Vec<f64>,
    /// φ_k uniform in [−π, π).
    pub phase_rad: Vec<f64>,
    /// L_0 (m).
    pub ramp_m: f64,
    /// The cross-level h (half the height difference of the rails); `None` = identical rails.
    pub cross_level: Option<LineSet>,
}

/// Lines of a process with PSD `psd` on the grid of `spec`, jittered (if asked) and phased from
/// the given streams of (seed, index).
fn synthesize(
    spec: &TrackSpec,
    seed: u64,
    index: u64,
    streams: (Stream, Stream),
    psd: impl Fn(f64) -> f64,
) -> LineSet {
    let base = lines(spec);
    let mut omega = base.omega_rad_m.clone();
    if spec.jitter {
        for (k, w) in omega.iter_mut().enumerate() {
            let u = uniform(seed, index, streams.1, k as u64) - 0.5;
            *w += u * base.d_omega;
        }
        // Keep the band edges inside the band: clamp the end lines to their nominal side.
        let n = omega.len();
        omega[0] = omega[0].max(base.omega_rad_m[0]);
        omega[n - 1] = omega[n - 1].min(base.omega_rad_m[n - 1]);
    }
    let amp = omega
        .iter()
        .map(|&w| (psd(w) * base.d_omega / PI).sqrt())
        .collect();
    let phase = (0..omega.len())
        .map(|k| PI * (2.0 * uniform(seed, index, streams.0, k as u64) - 1.0))
        .collect();
    LineSet {
        omega_rad_m: omega,
        amp_m: amp,
        phase_rad: phase,
    }
}

/// Builds realization `index` of the track for `seed`.
pub fn realization(spec: &TrackSpec, seed: u64, index: u64) -> Realization {
    let a = quality_constant(spec.centreline_sigma_mm() * 1e-3, spec.sigma_band_m);
    let v = synthesize(spec, seed, index, (Stream::Phase, Stream::Jitter), |w| {
        psd(w, a)
    });
    let cross_level = (spec.cross_level_ratio > 0.0).then(|| {
        let a_h = cross_level_constant(spec.cross_level_sigma_mm() * 1e-3, spec.sigma_band_m);
        synthesize(
            spec,
            seed,
            index,
            (Stream::CrossPhase, Stream::CrossJitter),
            |w| psd_cross(w, a_h),
        )
    });
    Realization {
        omega_rad_m: v.omega_rad_m,
        amp_m: v.amp_m,
        phase_rad: v.phase_rad,
        ramp_m: spec.ramp_m,
        cross_level,
    }
}

/// Smoothing ramp f(x) = 10s³ − 15s⁴ + 6s⁵ (s = x/L_0) on [0, L_0], 0 before, 1 after;
/// returns (f, df/dx).
pub fn ramp(x_m: f64, ramp_m: f64) -> (f64, f64) {
    if x_m <= 0.0 {
        return (0.0, 0.0);
    }
    if ramp_m <= 0.0 || x_m >= ramp_m {
        return (1.0, 0.0);
    }
    let s = x_m / ramp_m;
    let s2 = s * s;
    let f = s2 * s * (10.0 - 15.0 * s + 6.0 * s2);
    let df = 30.0 * s2 * (1.0 - 2.0 * s + s2) / ramp_m;
    (f, df)
}

impl Realization {
    /// Unramped Σ U_k cos(Ω_k x + φ_k) and its x-derivative.
    pub fn raw(&self, x_m: f64) -> (f64, f64) {
        let mut s = 0.0;
        let mut ds = 0.0;
        for k in 0..self.omega_rad_m.len() {
            let (sn, cs) = (self.omega_rad_m[k] * x_m + self.phase_rad[k]).sin_cos();
            s += self.amp_m[k] * cs;
            ds -= self.amp_m[k] * self.omega_rad_m[k] * sn;
        }
        (s, ds)
    }

    /// η(x) and dη/dx with the ramp applied (0 for x ≤ 0).
    pub fn eta(&self, x_m: f64) -> (f64, f64) {
        if x_m <= 0.0 {
            return (0.0, 0.0);
        }
        let (f, df) = ramp(x_m, self.ramp_m);
        let (s, ds) = self.raw(x_m);
        (f * s, df * s + f * ds)
    }

    /// h(x) and dh/dx of the cross-level with the ramp applied (0 for identical rails or x ≤ 0).
    pub fn cross_eta(&self, x_m: f64) -> (f64, f64) {
        let Some(h) = &self.cross_level else {
            return (0.0, 0.0);
        };
        if x_m <= 0.0 {
            return (0.0, 0.0);
        }
        let (f, df) = ramp(x_m, self.ramp_m);
        let (mut s, mut ds) = (0.0, 0.0);
        for k in 0..h.omega_rad_m.len() {
            let (sn, cs) = (h.omega_rad_m[k] * x_m + h.phase_rad[k]).sin_cos();
            s += h.amp_m[k] * cs;
            ds -= h.amp_m[k] * h.omega_rad_m[k] * sn;
        }
        (f * s, df * s + f * ds)
    }

    /// Variance Σ U_k²/2 of the lines whose wavelength lies in `band_m` (m²).
    pub fn band_variance(&self, band_m: [f64; 2]) -> f64 {
        let (w1, w2) = (wavenumber(band_m[1]), wavenumber(band_m[0]));
        self.omega_rad_m
            .iter()
            .zip(&self.amp_m)
            .filter(|(w, _)| **w >= w1 && **w <= w2)
            .map(|(_, u)| 0.5 * u * u)
            .sum()
    }
}
