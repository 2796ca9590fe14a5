//! Track irregularities: the ORE B176 vertical-level spectrum and its cross-level companion, the
//! quality constants from σ (UIC 518, EN 13848), spectral synthesis with counter-based random
//! phases, the smoothing ramp.
//!
//! Each rail k of a wheelset at x carries η(x) + s_k h(x) (s = −1 for wheel 1, +1 for wheel 2):
//! η is the centreline vertical level, h half the height difference between the rails, two
//! independent processes with their own phases; where one rail is rougher, its extra process e
//! enters both as η + e/2, h + s e/2. Line amplitudes are fixed (the paper) or Rayleigh (a
//! Gaussian track), and the spectrum's Ω_c may differ from ORE B176's with σ held.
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

/// UIC 518 track quality levels at 120–160 km/h (read as "QN1" or "QN2" in any case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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

impl<'de> Deserialize<'de> for Quality {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Quality::parse(&s).ok_or_else(|| serde::de::Error::unknown_variant(&s, &["QN1", "QN2"]))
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
    /// How the line amplitudes are drawn: fixed at √(Φ ΔΩ/π) (the paper's synthesis) or
    /// Rayleigh about it (a Gaussian track).
    pub amplitudes: Amplitudes,
    /// Ω_c of this track over ORE B176's (the spectrum's shape; σ over `sigma_band_m` is held and
    /// A recomputed).
    pub omega_c_factor: f64,
    /// An extra irregularity process on one rail alone (σ over `sigma_band_m` as a fraction of
    /// the rail's σ, and which rail); `None` = rails equally rough.
    pub rough_rail: Option<RoughRail>,
}

/// The line amplitudes of the synthesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Amplitudes {
    /// U_k = √(Φ(Ω_k) ΔΩ/π) with random phases: every realization has the spectrum exactly.
    #[default]
    Fixed,
    /// U_k R_k with R_k Rayleigh (E R² = 1) from its own stream: the lines of a Gaussian process,
    /// whose periodogram scatters about the spectrum as measured track does.
    Rayleigh,
}

/// One rail rougher than the other: an independent ORE B176 process of σ = `fraction` × the
/// rail's σ on rail `rail` (0 = under wheel 1, 1 = under wheel 2) only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoughRail {
    pub rail: usize,
    pub fraction: f64,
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
    /// Ω_c of this track (rad/m).
    pub fn omega_c(&self) -> f64 {
        OMEGA_C * self.omega_c_factor
    }
    /// Whether the two rails differ (a cross-level, or one rail rougher): the model then takes
    /// per-wheel inputs.
    pub fn rails_differ(&self) -> bool {
        self.cross_level_ratio > 0.0 || self.rough_rail.is_some_and(|r| r.fraction > 0.0)
    }
    /// The paper's track at σ = `sigma_mm` over `sigma_band_m`: identical rails, fixed
    /// amplitudes, ORE B176's shape (the other fields as the `[track]` defaults).
    pub fn paper(sigma_mm: f64) -> Self {
        TrackSpec {
            sigma_mm,
            sigma_band_m: [3.0, 25.0],
            wavelength_m: [3.0, 120.0],
            components: 300,
            ramp_m: 50.0,
            jitter: false,
            cross_level_ratio: 0.0,
            amplitudes: Amplitudes::Fixed,
            omega_c_factor: 1.0,
            rough_rail: None,
        }
    }
}

/// ORE B176 PSD Φ(Ω) = A Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)), in m²/(rad/m).
pub fn psd(omega_rad_m: f64, a: f64) -> f64 {
    psd_shaped(omega_rad_m, a, OMEGA_C)
}

/// [`psd`] with its own Ω_c (rad/m).
pub fn psd_shaped(omega_rad_m: f64, a: f64, omega_c: f64) -> f64 {
    let w2 = omega_rad_m * omega_rad_m;
    a * omega_c * omega_c / ((w2 + OMEGA_R * OMEGA_R) * (w2 + omega_c * omega_c))
}

/// I_0 = ∫ dΩ / ((Ω² + Ω_r²)(Ω² + Ω_c²)) over [Ω_1, Ω_2], in closed form.
pub fn i0(omega1: f64, omega2: f64) -> f64 {
    i0_shaped(omega1, omega2, OMEGA_C)
}

/// [`i0`] with its own Ω_c (rad/m).
pub fn i0_shaped(omega1: f64, omega2: f64, omega_c: f64) -> f64 {
    let (a, b) = (OMEGA_R, omega_c);
    let prim = |w: f64| ((w / a).atan() / a - (w / b).atan() / b) / (b * b - a * a);
    prim(omega2) - prim(omega1)
}

/// ORE B176 cross-level PSD Φ_h(Ω) = A_h Ω_c² Ω² / ((Ω² + Ω_r²)(Ω² + Ω_c²)(Ω² + Ω_s²)),
/// in m²/(rad/m).
pub fn psd_cross(omega_rad_m: f64, a_h: f64) -> f64 {
    psd_cross_shaped(omega_rad_m, a_h, OMEGA_C)
}

/// [`psd_cross`] with its own Ω_c (rad/m).
pub fn psd_cross_shaped(omega_rad_m: f64, a_h: f64, omega_c: f64) -> f64 {
    let w2 = omega_rad_m * omega_rad_m;
    a_h * omega_c * omega_c * w2
        / ((w2 + OMEGA_R * OMEGA_R) * (w2 + omega_c * omega_c) * (w2 + OMEGA_S * OMEGA_S))
}

/// I_h = ∫ Ω² dΩ / ((Ω² + Ω_r²)(Ω² + Ω_c²)(Ω² + Ω_s²)) over [Ω_1, Ω_2], in closed form (partial
/// fractions in Ω²: Σ_i α_i / (Ω² + a_i²) with α_i = −a_i² / Π_{j≠i}(a_j² − a_i²)).
pub fn i_cross(omega1: f64, omega2: f64) -> f64 {
    i_cross_shaped(omega1, omega2, OMEGA_C)
}

/// [`i_cross`] with its own Ω_c (rad/m; must differ from Ω_r and Ω_s, which the scenario's
/// range of the factor ensures).
pub fn i_cross_shaped(omega1: f64, omega2: f64, omega_c: f64) -> f64 {
    let a = [OMEGA_R, omega_c, OMEGA_S];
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
    cross_level_constant_shaped(sigma_m, band_m, OMEGA_C)
}

/// [`cross_level_constant`] for a spectrum with its own Ω_c (rad/m).
pub fn cross_level_constant_shaped(sigma_m: f64, band_m: [f64; 2], omega_c: f64) -> f64 {
    let (w1, w2) = (wavenumber(band_m[1]), wavenumber(band_m[0]));
    2.0 * PI * sigma_m * sigma_m / (omega_c * omega_c * i_cross_shaped(w1, w2, omega_c))
}

/// Wavenumber 2π/Λ (rad/m) of a wavelength (m).
pub fn wavenumber(wavelength_m: f64) -> f64 {
    2.0 * PI / wavelength_m
}

/// Quality constant A from σ over a wavelength band: σ² = (1/2π) ∫ Φ dΩ, so
/// A = 2π σ² / (Ω_c² I_0) (the paper's Eq. 4). `sigma_m` in metres.
pub fn quality_constant(sigma_m: f64, band_m: [f64; 2]) -> f64 {
    quality_constant_shaped(sigma_m, band_m, OMEGA_C)
}

/// [`quality_constant`] for a spectrum with its own Ω_c (rad/m): σ over the band is held.
pub fn quality_constant_shaped(sigma_m: f64, band_m: [f64; 2], omega_c: f64) -> f64 {
    let (w1, w2) = (wavenumber(band_m[1]), wavenumber(band_m[0]));
    2.0 * PI * sigma_m * sigma_m / (omega_c * omega_c * i0_shaped(w1, w2, omega_c))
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
    let (a, oc) = (centreline_constant(spec), spec.omega_c());
    nominal_lines(spec, |w| psd_shaped(w, a, oc))
}

/// The nominal wavenumbers Ω_k of `spec` and their spacing ΔΩ.
fn line_grid(spec: &TrackSpec) -> (Vec<f64>, f64) {
    let w0 = wavenumber(spec.wavelength_m[1]);
    let wn = wavenumber(spec.wavelength_m[0]);
    let n = spec.components;
    let d_omega = if n > 1 {
        (wn - w0) / (n - 1) as f64
    } else {
        wn - w0
    };
    ((0..n).map(|k| w0 + k as f64 * d_omega).collect(), d_omega)
}

/// Nominal lines of a process with PSD `psd` on the grid of `spec`.
fn nominal_lines(spec: &TrackSpec, psd: impl Fn(f64) -> f64) -> Lines {
    let (omega, d_omega) = line_grid(spec);
    let amp = omega
        .iter()
        .map(|&w| (psd(w) * d_omega / PI).sqrt())
        .collect();
    Lines {
        omega_rad_m: omega,
        amp_m: amp,
        d_omega,
    }
}

/// A of the centreline level of `spec` (σ over `sigma_band_m` held at the spectrum's Ω_c).
fn centreline_constant(spec: &TrackSpec) -> f64 {
    quality_constant_shaped(
        spec.centreline_sigma_mm() * 1e-3,
        spec.sigma_band_m,
        spec.omega_c(),
    )
}

/// A_h of the cross-level of `spec`.
fn cross_constant(spec: &TrackSpec) -> f64 {
    cross_level_constant_shaped(
        spec.cross_level_sigma_mm() * 1e-3,
        spec.sigma_band_m,
        spec.omega_c(),
    )
}

/// The rough rail's extra process: which rail and its A (σ = fraction × the rail's σ).
fn rough_rail_constant(spec: &TrackSpec) -> Option<(usize, f64)> {
    spec.rough_rail.filter(|r| r.fraction > 0.0).map(|r| {
        let sigma_m = r.fraction * spec.sigma_mm * 1e-3;
        (
            r.rail,
            quality_constant_shaped(sigma_m, spec.sigma_band_m, spec.omega_c()),
        )
    })
}

/// Nominal (unjittered) cross-level lines on the grid of [`lines`]; `None` for no cross-level.
pub fn cross_lines(spec: &TrackSpec) -> Option<Lines> {
    (spec.cross_level_ratio > 0.0).then(|| {
        let (a_h, oc) = (cross_constant(spec), spec.omega_c());
        nominal_lines(spec, |w| psd_cross_shaped(w, a_h, oc))
    })
}

/// Nominal lines of the rough rail's extra process and its rail (0 = under wheel 1); `None`
/// for rails equally rough.
pub fn rough_rail_lines(spec: &TrackSpec) -> Option<(usize, Lines)> {
    rough_rail_constant(spec).map(|(rail, a_e)| {
        let oc = spec.omega_c();
        (rail, nominal_lines(spec, |w| psd_shaped(w, a_e, oc)))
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
    /// Rayleigh line amplitudes of the centreline level, the cross-level and the rough rail.
    Amplitude = 12,
    CrossAmplitude = 13,
    RailAmplitude = 14,
    /// Phases of the rough rail's extra process.
    RailPhase = 15,
    /// Per-section draws of a sweep (cross-level ratio, Ω_c, rough rail, common damping).
    Section = 16,
    /// Per-vehicle, per-section sensor gain drift steps.
    Drift = 17,
    /// Per-run phases of the wheelsets' eccentricity (keyed by realization and wheelset).
    WheelPhase = 18,
}

/// A uniform number in [0, 1) keyed by (seed, realization, stream, index): the same on every
/// machine and backend, and any key can be drawn alone.
pub fn uniform(seed: u64, realization: u64, stream: Stream, index: u64) -> f64 {
    let h = mix64(seed ^ mix64(realization ^ mix64((stream as u64) << 48 ^ index)));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The eccentricity phases φ_j of realization `realization` of `seed`, one per wheelset
/// (wheelset 1 first), uniform in [−π, π) from [`Stream::WheelPhase`]: the same in every
/// configuration of a sweep (common random numbers), and no other draw is touched.
pub fn wheel_phases(seed: u64, realization: u64) -> [f64; 4] {
    std::array::from_fn(|j| {
        PI * (2.0 * uniform(seed, realization, Stream::WheelPhase, j as u64) - 1.0)
    })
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

/// The counter streams of one process: phases, jitter, Rayleigh amplitudes.
#[derive(Debug, Clone, Copy)]
struct Streams {
    phase: Stream,
    jitter: Stream,
    amplitude: Stream,
}

/// R_k of line k: 1 for fixed amplitudes, else Rayleigh with E R² = 1 (R² is exponential),
/// from its own stream so that phases and jitter are those of the fixed-amplitude track.
fn amplitude_factor(spec: &TrackSpec, seed: u64, index: u64, stream: Stream, k: usize) -> f64 {
    match spec.amplitudes {
        Amplitudes::Fixed => 1.0,
        Amplitudes::Rayleigh => (-(1.0 - uniform(seed, index, stream, k as u64)).ln()).sqrt(),
    }
}

/// Lines of a process with PSD `psd` at wavenumbers `omega` (ΔΩ the grid's), with phases and
/// (if asked) Rayleigh amplitudes from the given streams of (seed, index).
fn phased(
    spec: &TrackSpec,
    seed: u64,
    index: u64,
    streams: Streams,
    omega: Vec<f64>,
    d_omega: f64,
    psd: impl Fn(f64) -> f64,
) -> LineSet {
    let amp = omega
        .iter()
        .enumerate()
        .map(|(k, &w)| {
            (psd(w) * d_omega / PI).sqrt()
                * amplitude_factor(spec, seed, index, streams.amplitude, k)
        })
        .collect();
    let phase = (0..omega.len())
        .map(|k| PI * (2.0 * uniform(seed, index, streams.phase, k as u64) - 1.0))
        .collect();
    LineSet {
        omega_rad_m: omega,
        amp_m: amp,
        phase_rad: phase,
    }
}

/// Lines of a process with PSD `psd` on the grid of `spec`, jittered (if asked) and phased from
/// the given streams of (seed, index).
fn synthesize(
    spec: &TrackSpec,
    seed: u64,
    index: u64,
    streams: Streams,
    psd: impl Fn(f64) -> f64,
) -> LineSet {
    let (nominal, d_omega) = line_grid(spec);
    let mut omega = nominal.clone();
    if spec.jitter {
        for (k, w) in omega.iter_mut().enumerate() {
            let u = uniform(seed, index, streams.jitter, k as u64) - 0.5;
            *w += u * d_omega;
        }
        // Keep the band edges inside the band: clamp the end lines to their nominal side.
        let n = omega.len();
        omega[0] = omega[0].max(nominal[0]);
        omega[n - 1] = omega[n - 1].min(nominal[n - 1]);
    }
    phased(spec, seed, index, streams, omega, d_omega, psd)
}

/// Builds realization `index` of the track for `seed`.
///
/// A rough rail's extra process e (on η's wavenumbers, its own phases and amplitudes) enters as
/// η + e/2 and h + s e/2 (s = −1 under wheel 1, +1 under wheel 2): rail s then carries e and the
/// other rail nothing of it. η's lines absorb e/2 line by line (the same wavenumbers: phasors
/// add); h, on its own wavenumbers, carries e/2 as lines of its own after its N.
pub fn realization(spec: &TrackSpec, seed: u64, index: u64) -> Realization {
    let oc = spec.omega_c();
    let a = centreline_constant(spec);
    let centre = Streams {
        phase: Stream::Phase,
        jitter: Stream::Jitter,
        amplitude: Stream::Amplitude,
    };
    let mut v = synthesize(spec, seed, index, centre, |w| psd_shaped(w, a, oc));
    let mut cross_level = (spec.cross_level_ratio > 0.0).then(|| {
        let a_h = cross_constant(spec);
        let cross = Streams {
            phase: Stream::CrossPhase,
            jitter: Stream::CrossJitter,
            amplitude: Stream::CrossAmplitude,
        };
        synthesize(spec, seed, index, cross, |w| psd_cross_shaped(w, a_h, oc))
    });
    if let Some((rail, a_e)) = rough_rail_constant(spec) {
        let rough = Streams {
            phase: Stream::RailPhase,
            jitter: Stream::Jitter,
            amplitude: Stream::RailAmplitude,
        };
        let d_omega = line_grid(spec).1;
        let e = phased(
            spec,
            seed,
            index,
            rough,
            v.omega_rad_m.clone(),
            d_omega,
            |w| psd_shaped(w, a_e, oc),
        );
        for k in 0..v.amp_m.len() {
            let z = nalgebra::Complex::from_polar(v.amp_m[k], v.phase_rad[k])
                + nalgebra::Complex::from_polar(0.5 * e.amp_m[k], e.phase_rad[k]);
            v.amp_m[k] = z.norm();
            v.phase_rad[k] = z.arg();
        }
        // s e/2 with s = −1 under wheel 1: the phase turns by π.
        let turn = if rail == 0 { PI } else { 0.0 };
        let h = cross_level.get_or_insert_with(|| LineSet {
            omega_rad_m: Vec::new(),
            amp_m: Vec::new(),
            phase_rad: Vec::new(),
        });
        h.omega_rad_m.extend(&e.omega_rad_m);
        h.amp_m.extend(e.amp_m.iter().map(|u| 0.5 * u));
        h.phase_rad.extend(e.phase_rad.iter().map(|p| p + turn));
    }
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
