//! Track input of a run, sample by sample: w_n = [η_1..η_4, η̇_1..η̇_4] at t_n = n·dt.
//!
//! Each line is a unit phasor advanced by a fixed rotation per step and re-anchored from an exact
//! sin/cos every [`REANCHOR_STEPS`] steps, which keeps the input within ~1e-13 of direct
//! evaluation at a fraction of its cost.

use crate::track::{ramp, Realization};

/// Steps between exact re-evaluations of the phasors.
pub const REANCHOR_STEPS: usize = 256;

/// Generates the input of one run in order.
pub struct InputGen<'a> {
    track: &'a Realization,
    speed_mps: f64,
    dt_s: f64,
    delays_m: [f64; 4],
    k: usize,
    // Phasors U_k e^{i(Ω_k x_j + φ_k)}, wheelset-major [j * k + line].
    re: Vec<f64>,
    im: Vec<f64>,
    rot_re: Vec<f64>,
    rot_im: Vec<f64>,
    weight: Vec<f64>,
    next: usize,
}

impl<'a> InputGen<'a> {
    /// A generator positioned at sample 0.
    pub fn new(track: &'a Realization, speed_mps: f64, dt_s: f64, delays_m: [f64; 4]) -> Self {
        let k = track.omega_rad_m.len();
        let (mut rot_re, mut rot_im) = (vec![0.0; k], vec![0.0; k]);
        for i in 0..k {
            let (s, c) = (track.omega_rad_m[i] * speed_mps * dt_s).sin_cos();
            rot_re[i] = c;
            rot_im[i] = s;
        }
        let mut g = Self {
            track,
            speed_mps,
            dt_s,
            delays_m,
            k,
            re: vec![0.0; 4 * k],
            im: vec![0.0; 4 * k],
            rot_re,
            rot_im,
            weight: track.omega_rad_m.clone(),
            next: 0,
        };
        g.anchor(0);
        g
    }

    fn anchor(&mut self, n: usize) {
        let x = self.speed_mps * self.dt_s * n as f64;
        for j in 0..4 {
            let xj = x - self.delays_m[j];
            for i in 0..self.k {
                let (s, c) = (self.track.omega_rad_m[i] * xj + self.track.phase_rad[i]).sin_cos();
                self.re[j * self.k + i] = self.track.amp_m[i] * c;
                self.im[j * self.k + i] = self.track.amp_m[i] * s;
            }
        }
    }

    /// Writes w_n for the next sample into `w` (length 8) and advances.
    pub fn next_into(&mut self, w: &mut [f64]) {
        let n = self.next;
        if n.is_multiple_of(REANCHOR_STEPS) && n > 0 {
            self.anchor(n);
        }
        let x = self.speed_mps * self.dt_s * n as f64;
        let k = self.k;
        for j in 0..4 {
            let (re, im) = (
                &mut self.re[j * k..(j + 1) * k],
                &mut self.im[j * k..(j + 1) * k],
            );
            let xj = x - self.delays_m[j];
            let (f, df) = ramp(xj, self.track.ramp_m);
            let mut s = 0.0;
            let mut ds = 0.0;
            if f > 0.0 || df > 0.0 {
                for i in 0..k {
                    s += re[i];
                    ds -= self.weight[i] * im[i];
                }
            }
            w[j] = f * s;
            w[4 + j] = self.speed_mps * (df * s + f * ds);
            for i in 0..k {
                let (a, b) = (re[i], im[i]);
                re[i] = a * self.rot_re[i] - b * self.rot_im[i];
                im[i] = a * self.rot_im[i] + b * self.rot_re[i];
            }
        }
        self.next += 1;
    }
}
