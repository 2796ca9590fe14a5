//! Track input of a run, sample by sample: w_n = [u_n; u̇_n] at t_n = n·dt, with u the model's
//! inputs ([`Inputs`]): the centreline level η under each wheelset and, per wheel, the
//! cross-level h under the front bogie's wheelsets.
//!
//! Each line is a unit phasor advanced by a fixed rotation per step and re-anchored from an exact
//! sin/cos every [`REANCHOR_STEPS`] steps, which keeps the input within ~1e-13 of direct
//! evaluation at a fraction of its cost. A run's wheel eccentricity is added to it sample by
//! sample ([`super::eccentricity::EccentricInput`]).

use super::eccentricity::{EccentricInput, Eccentricity};
use crate::model::Inputs;
use crate::track::{ramp, Realization};

pub use super::REANCHOR_STEPS;

/// One input: a process's lines seen at one wheelset.
struct Channel<'a> {
    omega: &'a [f64],
    amp: &'a [f64],
    phase: &'a [f64],
    delay_m: f64,
    // Phasors U_k e^{i(Ω_k x_j + φ_k)} and their rotation per step.
    re: Vec<f64>,
    im: Vec<f64>,
    rot_re: Vec<f64>,
    rot_im: Vec<f64>,
}

/// Generates the input of one run in order.
pub struct InputGen<'a> {
    ramp_m: f64,
    speed_mps: f64,
    dt_s: f64,
    channels: Vec<Channel<'a>>,
    delays_m: [f64; 4],
    inputs: Inputs,
    eccentricity: Option<EccentricInput>,
    next: usize,
}

impl<'a> InputGen<'a> {
    /// A generator of the centreline inputs (4 wheelsets), positioned at sample 0.
    pub fn new(track: &'a Realization, speed_mps: f64, dt_s: f64, delays_m: [f64; 4]) -> Self {
        Self::with_inputs(track, speed_mps, dt_s, delays_m, Inputs::Centreline)
    }

    /// A generator of `inputs`, positioned at sample 0. A cross-level input of a track with
    /// identical rails is 0.
    pub fn with_inputs(
        track: &'a Realization,
        speed_mps: f64,
        dt_s: f64,
        delays_m: [f64; 4],
        inputs: Inputs,
    ) -> Self {
        let none: &[f64] = &[];
        let channels = inputs
            .channels()
            .iter()
            .map(|&(cross, j)| {
                let (omega, amp, phase) = match (&track.cross_level, cross) {
                    (_, false) => (
                        &track.omega_rad_m[..],
                        &track.amp_m[..],
                        &track.phase_rad[..],
                    ),
                    (Some(h), true) => (&h.omega_rad_m[..], &h.amp_m[..], &h.phase_rad[..]),
                    (None, true) => (none, none, none),
                };
                let (rot_re, rot_im) = omega
                    .iter()
                    .map(|w| {
                        let (s, c) = (w * speed_mps * dt_s).sin_cos();
                        (c, s)
                    })
                    .unzip();
                Channel {
                    omega,
                    amp,
                    phase,
                    delay_m: delays_m[j],
                    re: vec![0.0; omega.len()],
                    im: vec![0.0; omega.len()],
                    rot_re,
                    rot_im,
                }
            })
            .collect();
        let mut g = Self {
            ramp_m: track.ramp_m,
            speed_mps,
            dt_s,
            channels,
            delays_m,
            inputs,
            eccentricity: None,
            next: 0,
        };
        g.anchor(0);
        g
    }

    /// This generator with the wheels' eccentricity `ecc` added to its inputs (`None`: round
    /// wheels, the input unchanged bit for bit).
    pub fn with_eccentricity(mut self, ecc: Option<&Eccentricity>) -> Self {
        self.eccentricity = ecc.map(|e| {
            EccentricInput::new(
                e,
                self.inputs,
                self.speed_mps,
                self.dt_s,
                self.delays_m,
                self.ramp_m,
            )
        });
        self
    }

    /// Number of inputs m (`next_into` writes 2m values).
    pub fn n_inputs(&self) -> usize {
        self.channels.len()
    }

    fn anchor(&mut self, n: usize) {
        let x = self.speed_mps * self.dt_s * n as f64;
        for c in &mut self.channels {
            let xj = x - c.delay_m;
            for i in 0..c.omega.len() {
                let (s, co) = (c.omega[i] * xj + c.phase[i]).sin_cos();
                c.re[i] = c.amp[i] * co;
                c.im[i] = c.amp[i] * s;
            }
        }
    }

    /// Writes w_n for the next sample into `w` (length 2m) and advances.
    pub fn next_into(&mut self, w: &mut [f64]) {
        let n = self.next;
        if n.is_multiple_of(REANCHOR_STEPS) && n > 0 {
            self.anchor(n);
        }
        let x = self.speed_mps * self.dt_s * n as f64;
        let m = self.channels.len();
        for (j, c) in self.channels.iter_mut().enumerate() {
            let xj = x - c.delay_m;
            let (f, df) = ramp(xj, self.ramp_m);
            let mut s = 0.0;
            let mut ds = 0.0;
            if f > 0.0 || df > 0.0 {
                // Zipped iterators: no bounds checks, the summation order of a plain loop.
                for ((re, im), om) in c.re.iter().zip(&c.im).zip(c.omega) {
                    s += re;
                    ds -= om * im;
                }
            }
            w[j] = f * s;
            w[m + j] = self.speed_mps * (df * s + f * ds);
            let rot = c.rot_re.iter().zip(&c.rot_im);
            for ((re, im), (cr, ci)) in c.re.iter_mut().zip(c.im.iter_mut()).zip(rot) {
                let (a, b) = (*re, *im);
                *re = a * cr - b * ci;
                *im = a * ci + b * cr;
            }
        }
        if let Some(e) = &mut self.eccentricity {
            e.add_into(n, w);
        }
        self.next += 1;
    }
}
