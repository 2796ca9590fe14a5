//! Wheel eccentricity: a harmonic input at each wheelset's rotation frequency.
//!
//! An eccentric wheel of rolling radius R raises its contact input by e cos(x/R + φ_j), x = V t
//! the distance the coach has travelled: the harmonic turns with the wheel, so it has no track
//! delay, and each wheelset j has a phase φ_j of its own. With e(1 − δ) on the left wheel (k = 1)
//! and e(1 + δ) on the right (k = 2), the centreline input η_j gains their mean e cos(…) and the
//! cross-level input h_j (where the model has one) half their difference e δ cos(…); both are
//! ramped by the ramp f(x − d_j) of wheelset j's track input, so a run starts from rest
//! (docs/model.md §10).
//!
//! Owns: [`Eccentricity`] (what a [`super::RunJob`] carries) and [`EccentricInput`], the
//! sample-by-sample harmonic both CPU engines add to their track input, in the same arithmetic
//! (a phasor e^{iΩx_n} re-anchored every [`REANCHOR_STEPS`] samples), so the
//! two engines add the same bits.

use super::REANCHOR_STEPS;
use crate::model::Inputs;
use crate::track::ramp;

/// The eccentricity of a run's wheelsets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eccentricity {
    /// Ω = 1/R = 2/D (rad/m): the harmonic's wavenumber along the track.
    pub wavenumber_rad_m: f64,
    /// Amplitude added to every wheelset's centreline input, (e_j1 + e_j2)/2 = e (m).
    pub centre_m: f64,
    /// Amplitude added to every wheelset's cross-level input, (e_j2 − e_j1)/2 = e δ (m).
    pub cross_m: f64,
    /// φ_j of each wheelset (rad; wheelset 1 first, as the coach is numbered).
    pub phase_rad: [f64; 4],
}

impl Eccentricity {
    /// The eccentricity of wheels of diameter `diameter_m` with amplitude `amplitude_m` (m) and
    /// left–right offset `offset` (left e(1 − δ), right e(1 + δ)) at phases `phase_rad`; `None`
    /// for round wheels (amplitude 0), so a run without eccentricity is what it always was.
    pub fn from_wheels(
        amplitude_m: f64,
        offset: f64,
        diameter_m: f64,
        phase_rad: [f64; 4],
    ) -> Option<Self> {
        (amplitude_m > 0.0).then(|| Self {
            wavenumber_rad_m: 2.0 / diameter_m,
            centre_m: amplitude_m,
            cross_m: amplitude_m * offset,
            phase_rad,
        })
    }

    /// The harmonic's angular frequency at `speed_mps` (rad/s): V/R.
    pub fn frequency_rad_s(&self, speed_mps: f64) -> f64 {
        self.wavenumber_rad_m * speed_mps
    }

    /// The unramped harmonic a cos(Ω x + φ_j) of an input at distance `x_m` and its
    /// x-derivative, evaluated directly.
    pub fn raw(&self, cross: bool, j: usize, x_m: f64) -> (f64, f64) {
        let a = if cross { self.cross_m } else { self.centre_m };
        let (s, c) = (self.wavenumber_rad_m * x_m + self.phase_rad[j]).sin_cos();
        (a * c, -a * self.wavenumber_rad_m * s)
    }
}

/// The harmonic of a run sample by sample, for the inputs of a system: e^{iΩ x_n} (x_n = n V dt)
/// by a fixed rotation per sample, re-anchored from an exact sin/cos at every multiple of
/// [`REANCHOR_STEPS`] (~1e-14 of direct evaluation), turned by each wheelset's e^{iφ_j}, ramped
/// as the track input is and scaled by each input's amplitude.
#[derive(Debug, Clone)]
pub struct EccentricInput {
    omega: f64,
    step_m: f64,
    speed_mps: f64,
    ramp_m: f64,
    delays_m: [f64; 4],
    /// The distance past which every wheelset is past its ramp.
    past_ramps_m: f64,
    /// m: w has 2m entries.
    m: usize,
    /// e^{iφ_j} per wheelset.
    turn: [(f64, f64); 4],
    /// Per input: (its entry in w, its wheelset, its amplitude).
    channels: Vec<(usize, usize, f64)>,
    rot: (f64, f64),
    /// e^{iΩ x_next}.
    p: (f64, f64),
    next: usize,
}

impl EccentricInput {
    /// The harmonic of `ecc` on the inputs `inputs` of a run at `speed_mps`, step `dt_s`, with
    /// wheelset delays `delays_m` and the track's ramp `ramp_m`, positioned at sample 0.
    pub fn new(
        ecc: &Eccentricity,
        inputs: Inputs,
        speed_mps: f64,
        dt_s: f64,
        delays_m: [f64; 4],
        ramp_m: f64,
    ) -> Self {
        let channels = inputs
            .channels()
            .iter()
            .enumerate()
            .map(|(k, &(cross, j))| (k, j, if cross { ecc.cross_m } else { ecc.centre_m }))
            .collect();
        let turn = ecc.phase_rad.map(|p| {
            let (s, c) = p.sin_cos();
            (c, s)
        });
        let step_m = speed_mps * dt_s;
        let omega = ecc.wavenumber_rad_m;
        let (s, c) = (omega * step_m).sin_cos();
        let mut g = Self {
            omega,
            step_m,
            speed_mps,
            ramp_m,
            delays_m,
            past_ramps_m: ramp_m.max(0.0) + delays_m.iter().fold(0.0f64, |a, &d| a.max(d)),
            m: inputs.count(),
            turn,
            channels,
            rot: (c, s),
            p: (1.0, 0.0),
            next: 0,
        };
        g.anchor(0);
        g
    }

    fn anchor(&mut self, n: usize) {
        let (s, c) = (self.omega * (self.step_m * n as f64)).sin_cos();
        self.p = (c, s);
        self.next = n;
    }

    /// e^{iΩ x_n}, then positioned at n + 1. Any n may come (a jump re-anchors at the multiple
    /// of [`REANCHOR_STEPS`] below it and rotates from there, so it gives the bits a run of
    /// consecutive samples gives).
    fn phasor(&mut self, n: usize) -> (f64, f64) {
        if n != self.next {
            self.anchor(n - n % REANCHOR_STEPS);
            while self.next < n {
                self.rotate();
            }
        }
        let p = self.p;
        self.rotate();
        p
    }

    fn rotate(&mut self) {
        self.next += 1;
        if self.next.is_multiple_of(REANCHOR_STEPS) {
            self.anchor(self.next);
        } else {
            let ((a, b), (c, s)) = (self.p, self.rot);
            self.p = (a * c - b * s, a * s + b * c);
        }
    }

    /// Hands `add(entry, value)` the harmonic's share of every entry of w_n (2m entries: the
    /// inputs, then their rates) at sample `n`: f a cos(Ω x_n + φ_j) on input k of wheelset j
    /// and V (f′ a cos(…) + f ∂ₓ a cos(…)) on its rate, with f the ramp at x_n − d_j.
    /// Each wheelset's ramped unit harmonic is formed once (f cos(Ω x_n + φ_j) and its rate)
    /// and scaled by each of its inputs' amplitudes.
    #[inline]
    pub fn add_with(&mut self, n: usize, mut add: impl FnMut(usize, f64)) {
        let (pr, pi) = self.phasor(n);
        let x = self.step_m * n as f64;
        let mut unit = [(0.0, 0.0); 4];
        // Past every wheelset's ramp f = 1, f′ = 0: the same bits without evaluating it.
        let ramped = x <= self.past_ramps_m;
        for (j, u) in unit.iter_mut().enumerate() {
            // Re and Im of e^{iφ_j} e^{iΩx}.
            let (tr, ti) = self.turn[j];
            let c = tr * pr - ti * pi;
            let s = tr * pi + ti * pr;
            if !ramped {
                *u = (c, self.speed_mps * -(self.omega * s));
                continue;
            }
            let (f, df) = ramp(x - self.delays_m[j], self.ramp_m);
            if f != 0.0 || df != 0.0 {
                *u = (f * c, self.speed_mps * (df * c - f * (self.omega * s)));
            }
        }
        for &(k, j, a) in &self.channels {
            let (v, r) = unit[j];
            if v != 0.0 || r != 0.0 {
                add(k, a * v);
                add(self.m + k, a * r);
            }
        }
    }

    /// Adds the harmonic of sample `n` to `w` (2m entries).
    pub fn add_into(&mut self, n: usize, w: &mut [f64]) {
        self.add_with(n, |k, v| w[k] += v);
    }
}
