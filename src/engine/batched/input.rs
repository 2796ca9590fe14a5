//! The track input of the batched engine: the node + septic-Hermite scheme ([`NodeInput`]).
//!
//! Owns: the node spacing, the phasor recurrence over track nodes and its re-anchoring, the
//! Hermite intervals and their evaluation per wheelset (one node sequence for the centreline
//! level, one for the cross-level), and the length of the input chunks the step loop consumes.
//! It must not step a system: it only produces w_n.

#[cfg(target_arch = "x86_64")]
use super::simd::Avx2;
use super::simd::{Isa, Portable, Simd};
use crate::engine::eccentricity::{EccentricInput, Eccentricity};
use crate::model::Inputs;
use crate::track::{ramp, Realization};

/// Steps of input generated per block before stepping them (the input buffer stays in L1).
pub(super) const CHUNK_STEPS: usize = 64;

/// Phase advance h of the fastest line between two track nodes (rad). The septic Hermite's error
/// on a line of amplitude U is at most U h⁸/(8!·256) ≈ 6e-12 U at h = 0.3 (on its derivative
/// ~ΩU h⁷/3e6 ≈ 7e-11 ΩU), and its part at the line's own frequency (the only part correlated
/// with the response) U h⁸/(8!·630) ≈ 3e-12 U.
pub const NODE_PHASE_RAD: f64 = 0.3;
/// Nodes between exact re-evaluations of the line phasors.
pub const REANCHOR_NODES: usize = 128;
/// Lines summed in independent partial sums (fixes the summation order, fills the FMA pipes).
const LINE_GROUP: usize = 8;
/// Coefficients per node interval: the septic in t (8) and its x-derivative (7).
const INTERVAL_COEFS: usize = 15;

/// The input of one run, w_n = [u_n; u̇_n] at t_n = n·dt, from track nodes: u = [η_1..η_4]
/// ([`Inputs::Centreline`]), [η_1..η_4, h_1, h_2] ([`Inputs::PerWheel`], the cross-level h
/// under wheelsets 1 and 2) or [η_1..η_4, h_1..h_4] ([`Inputs::BothBogies`]).
///
/// Each process (the centreline level, the cross-level) is a raw track S(x) = Σ U_k cos(Ω_k x +
/// φ_k) whose value and first three derivatives are summed at nodes x_i = i·Δx (Δx =
/// [`NODE_PHASE_RAD`] / Ω_max of its lines) by phasor recurrence, re-anchored from an exact
/// sin/cos every [`REANCHOR_NODES`] nodes; each wheelset's S and S' are the septic Hermite
/// between the two nodes around it, and the ramp is applied as in [`crate::track::Realization`].
/// One node sequence per process serves all its wheelsets (a ring of intervals spans the
/// delays). A track with identical rails has cross-level inputs 0. A wheel eccentricity is added
/// after the interpolation, sample by sample, in the reference engine's arithmetic
/// ([`EccentricInput`]).
pub struct NodeInput {
    /// Number of inputs m (w has 2m entries).
    m: usize,
    centre: Nodes,
    /// The cross-level's nodes at wheelsets 1 and 2, or 1–4 (`None`: centreline inputs only, or a track
    /// with identical rails).
    cross: Option<Nodes>,
    /// The eccentricity's harmonic, with the run's speed, step, delays and ramp.
    eccentricity: Option<EccentricInput>,
    speed_mps: f64,
    dt_s: f64,
    delays_m: [f64; 4],
    ramp_m: f64,
}

impl NodeInput {
    /// An input of the centreline level under the four wheelsets, positioned at sample 0 (the
    /// engine's `dt_s` and the job's track, speed, delays).
    pub fn new(track: &Realization, speed_mps: f64, dt_s: f64, delays_m: [f64; 4]) -> Self {
        Self::with_inputs(track, speed_mps, dt_s, delays_m, Inputs::Centreline)
    }

    /// An input of `inputs` ([`Inputs::channels`]), positioned at sample 0.
    pub fn with_inputs(
        track: &Realization,
        speed_mps: f64,
        dt_s: f64,
        delays_m: [f64; 4],
        inputs: Inputs,
    ) -> Self {
        let lines = (
            &track.omega_rad_m[..],
            &track.amp_m[..],
            &track.phase_rad[..],
        );
        let centre = Nodes::new(lines, track.ramp_m, speed_mps, dt_s, delays_m, 4);
        let cross = match (inputs, &track.cross_level) {
            (Inputs::PerWheel | Inputs::BothBogies, Some(h)) => Some(Nodes::new(
                (&h.omega_rad_m[..], &h.amp_m[..], &h.phase_rad[..]),
                track.ramp_m,
                speed_mps,
                dt_s,
                delays_m,
                inputs.count() - 4,
            )),
            _ => None,
        };
        Self {
            m: inputs.count(),
            centre,
            cross,
            eccentricity: None,
            speed_mps,
            dt_s,
            delays_m,
            ramp_m: track.ramp_m,
        }
    }

    /// This input with the wheels' eccentricity `ecc` added (`None`: round wheels, the input
    /// unchanged bit for bit).
    pub fn with_eccentricity(mut self, ecc: Option<&Eccentricity>) -> Self {
        let inputs = Inputs::from_count(self.m).expect("4, 6 or 8 inputs");
        self.eccentricity = ecc.map(|e| {
            EccentricInput::new(
                e,
                inputs,
                self.speed_mps,
                self.dt_s,
                self.delays_m,
                self.ramp_m,
            )
        });
        self
    }

    /// Number of inputs m (w has 2m entries).
    pub fn n_inputs(&self) -> usize {
        self.m
    }

    /// Node spacing Δx of the centreline process (m).
    pub fn node_spacing_m(&self) -> f64 {
        self.centre.dx_m
    }

    /// Writes samples n0.. (one per entry of `out`) into lane `lane` of `out` (W = 2m entries):
    /// four samples of a wheelset at a time where [`Nodes::wheel4`] takes them, else one by one.
    #[inline(always)]
    pub(super) fn fill<A: Simd, const L: usize, const W: usize>(
        &mut self,
        simd: A,
        n0: usize,
        out: &mut [[[f64; L]; W]],
        lane: usize,
    ) {
        debug_assert_eq!(W, 2 * self.m, "input width");
        let m = W / 2;
        self.centre.fill::<A, L, W, 0, 4>(simd, n0, out, lane);
        if m > 4 {
            match &mut self.cross {
                Some(c) if m == 6 => c.fill::<A, L, W, 4, 2>(simd, n0, out, lane),
                Some(c) => c.fill::<A, L, W, 4, 4>(simd, n0, out, lane),
                None => {
                    for w in out.iter_mut() {
                        for j in 4..m {
                            w[j][lane] = 0.0;
                            w[m + j][lane] = 0.0;
                        }
                    }
                }
            }
        }
        if let Some(e) = &mut self.eccentricity {
            for (k, w) in out.iter_mut().enumerate() {
                e.add_with(n0 + k, |c, v| w[c][lane] += v);
            }
        }
    }

    /// Writes w_n for samples n0.. (one per entry of `out`, each of length W = 2m) the way the
    /// engine does: in chunks of the engine's length, with instruction set `isa` where this CPU
    /// has it (else the portable one).
    pub fn chunk_into<const W: usize>(&mut self, isa: Isa, n0: usize, out: &mut [[f64; W]]) {
        assert_eq!(W, 2 * self.m, "w has 2m = {} entries", 2 * self.m);
        let mut buf = [[[0.0f64; 1]; W]; CHUNK_STEPS];
        for (c, part) in out.chunks_mut(CHUNK_STEPS).enumerate() {
            let b = &mut buf[..part.len()];
            let n = n0 + c * CHUNK_STEPS;
            self.fill_isa(isa, n, b, 0);
            for (o, w) in part.iter_mut().zip(b.iter()) {
                for (ok, wk) in o.iter_mut().zip(w) {
                    *ok = wk[0];
                }
            }
        }
    }

    /// [`fill_chunk`] with instruction set `isa` where this CPU has it, else the portable one.
    fn fill_isa<const L: usize, const W: usize>(
        &mut self,
        isa: Isa,
        n0: usize,
        out: &mut [[[f64; L]; W]],
        lane: usize,
    ) {
        #[cfg(target_arch = "x86_64")]
        if isa == Isa::Avx2Fma {
            if let Some(avx2) = Avx2::new() {
                return fill_chunk::<Avx2, L, W>(avx2, self, n0, out, lane);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = isa;
        fill_chunk::<Portable, L, W>(Portable, self, n0, out, lane)
    }

    /// Writes w_n for sample `n` into `w` (length 2m). Samples must not go backwards by more
    /// than the wheelset delays.
    pub fn sample_into(&mut self, n: usize, w: &mut [f64]) {
        let m = self.m;
        assert_eq!(w.len(), 2 * m, "w has 2m entries");
        for j in 0..4 {
            let (e, de) = self.centre.wheel(Portable, n, j);
            w[j] = e;
            w[m + j] = de;
        }
        for j in 4..m {
            let (e, de) = match &mut self.cross {
                Some(c) => c.wheel(Portable, n, j - 4),
                None => (0.0, 0.0),
            };
            w[j] = e;
            w[m + j] = de;
        }
        if let Some(e) = &mut self.eccentricity {
            e.add_into(n, w);
        }
    }
}

/// The nodes of one process (its lines) and their Hermite intervals, seen at a few wheelsets.
struct Nodes {
    step_m: f64,
    speed_mps: f64,
    /// The delay of each wheelset this process is seen at (the first `n_wheels`).
    delays_m: [f64; 4],
    ramp_m: f64,
    dx_m: f64,
    inv_dx: f64,
    // Lines, padded to a multiple of LINE_GROUP with zero amplitude.
    omega: Vec<f64>,
    amp: Vec<f64>,
    phase: Vec<f64>,
    // Phasors U e^{i(Ω x_i + φ)} at the next node; rotation e^{iΩΔx}; weights −h, −h², h³.
    re: Vec<f64>,
    im: Vec<f64>,
    rot_re: Vec<f64>,
    rot_im: Vec<f64>,
    h1: Vec<f64>,
    h2: Vec<f64>,
    h3: Vec<f64>,
    next_node: usize,
    prev: [f64; 4],
    ring: Vec<[f64; INTERVAL_COEFS]>,
    ring_mask: usize,
    n_intervals: usize,
}

impl Nodes {
    /// The nodes of lines (Ω, U, φ) positioned at sample 0.
    fn new(
        (omega, amp, phase): (&[f64], &[f64], &[f64]),
        ramp_m: f64,
        speed_mps: f64,
        dt_s: f64,
        delays_m: [f64; 4],
        n_wheels: usize,
    ) -> Self {
        let omega_max = omega
            .iter()
            .zip(amp)
            .filter(|(_, u)| **u != 0.0)
            .fold(0.0f64, |a, (w, _)| a.max(w.abs()));
        let dx_m = if omega_max > 0.0 {
            NODE_PHASE_RAD / omega_max
        } else {
            1.0
        };
        let k = omega.len().div_ceil(LINE_GROUP).max(1) * LINE_GROUP;
        let pad = |v: &[f64]| {
            let mut p = v.to_vec();
            p.resize(k, 0.0);
            p
        };
        let omega = pad(omega);
        let amp = pad(amp);
        let phase = pad(phase);
        let (mut rot_re, mut rot_im) = (vec![0.0; k], vec![0.0; k]);
        let (mut h1, mut h2, mut h3) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        for i in 0..k {
            let h = omega[i] * dx_m;
            let (s, c) = h.sin_cos();
            rot_re[i] = c;
            rot_im[i] = s;
            h1[i] = -h;
            h2[i] = -h * h;
            h3[i] = h * h * h;
        }
        let seen = &delays_m[..n_wheels];
        let d_min = seen.iter().fold(f64::INFINITY, |a, &d| a.min(d));
        let d_max = seen.iter().fold(f64::NEG_INFINITY, |a, &d| a.max(d));
        // The delays, plus the intervals four samples of the leading wheelset run ahead.
        let span = ((d_max - d_min + 4.0 * speed_mps * dt_s) / dx_m).ceil() as usize + 8;
        let cap = span.next_power_of_two();
        let mut g = Self {
            step_m: speed_mps * dt_s,
            speed_mps,
            delays_m,
            ramp_m,
            dx_m,
            inv_dx: 1.0 / dx_m,
            omega,
            amp,
            phase,
            re: vec![0.0; k],
            im: vec![0.0; k],
            rot_re,
            rot_im,
            h1,
            h2,
            h3,
            next_node: 0,
            prev: [0.0; 4],
            ring: vec![[0.0; INTERVAL_COEFS]; cap],
            ring_mask: cap - 1,
            n_intervals: 0,
        };
        g.prev = g.node(Portable);
        g
    }

    fn anchor(&mut self, i: usize) {
        let x = i as f64 * self.dx_m;
        for k in 0..self.omega.len() {
            let (s, c) = (self.omega[k] * x + self.phase[k]).sin_cos();
            self.re[k] = self.amp[k] * c;
            self.im[k] = self.amp[k] * s;
        }
    }

    /// The next node (S, Δx S', Δx² S'', Δx³ S'''), advancing the phasors.
    #[inline(always)]
    fn node<A: Simd>(&mut self, simd: A) -> [f64; 4] {
        if self.next_node.is_multiple_of(REANCHOR_NODES) {
            self.anchor(self.next_node);
        }
        self.next_node += 1;
        // Two 4-line vectors per group of LINE_GROUP lines, four sums each.
        let z = simd.splat(0.0);
        let (mut acc0, mut acc1) = ([z; 4], [z; 4]);
        let lines = self
            .re
            .chunks_exact_mut(LINE_GROUP)
            .zip(self.im.chunks_exact_mut(LINE_GROUP))
            .zip(self.rot_re.chunks_exact(LINE_GROUP))
            .zip(self.rot_im.chunks_exact(LINE_GROUP))
            .zip(self.h1.chunks_exact(LINE_GROUP))
            .zip(self.h2.chunks_exact(LINE_GROUP))
            .zip(self.h3.chunks_exact(LINE_GROUP));
        for ((((((re, im), cr), ci), h1), h2), h3) in lines {
            let (re0, re1) = re.split_at_mut(4);
            let (im0, im1) = im.split_at_mut(4);
            lines4(simd, re0, im0, cr, ci, h1, h2, h3, &mut acc0);
            lines4(
                simd,
                re1,
                im1,
                &cr[4..],
                &ci[4..],
                &h1[4..],
                &h2[4..],
                &h3[4..],
                &mut acc1,
            );
        }
        let acc = [
            [acc0[0], acc1[0]],
            [acc0[1], acc1[1]],
            [acc0[2], acc1[2]],
            [acc0[3], acc1[3]],
        ];
        let mut out = [0.0; 4];
        let mut lanes = [0.0; LINE_GROUP];
        for (o, q) in out.iter_mut().zip(&acc) {
            simd.store(q[0], &mut lanes[..4]);
            simd.store(q[1], &mut lanes[4..]);
            for v in lanes {
                *o += v;
            }
        }
        out
    }

    /// Produces intervals until interval `i` (nodes i, i+1) is in the ring.
    #[inline(always)]
    fn ensure<A: Simd>(&mut self, simd: A, i: usize) {
        while self.n_intervals <= i {
            let a = self.prev;
            let b = self.node(simd);
            self.ring[self.n_intervals & self.ring_mask] = interval(a, b, self.inv_dx);
            self.prev = b;
            self.n_intervals += 1;
        }
    }

    /// (η, η̇) of wheelset `j` at sample `n`.
    #[inline(always)]
    fn wheel<A: Simd>(&mut self, simd: A, n: usize, j: usize) -> (f64, f64) {
        let x = self.step_m * n as f64 - self.delays_m[j];
        if x <= 0.0 {
            return (0.0, 0.0);
        }
        let u = x * self.inv_dx;
        let i = u as usize;
        let t = u - i as f64;
        self.ensure(simd, i);
        debug_assert!(i + self.ring.len() >= self.n_intervals, "interval evicted");
        let c = &self.ring[i & self.ring_mask];
        // Estrin's scheme: a shallow dependency chain (the evaluation is latency-bound).
        let t2 = t * t;
        let t4 = t2 * t2;
        let v01 = simd.fma(c[1], t, c[0]);
        let v23 = simd.fma(c[3], t, c[2]);
        let v45 = simd.fma(c[5], t, c[4]);
        let v67 = simd.fma(c[7], t, c[6]);
        let v = simd.fma(simd.fma(v67, t2, v45), t4, simd.fma(v23, t2, v01));
        let d01 = simd.fma(c[9], t, c[8]);
        let d23 = simd.fma(c[11], t, c[10]);
        let d45 = simd.fma(c[13], t, c[12]);
        let dv = simd.fma(simd.fma(c[14], t2, d45), t4, simd.fma(d23, t2, d01));
        if x < self.ramp_m {
            let (f, df) = ramp(x, self.ramp_m);
            (f * v, self.speed_mps * (df * v + f * dv))
        } else {
            (v, self.speed_mps * dv)
        }
    }

    /// (η, η̇) of wheelset `j` at samples n..n+4, one per vector lane, with the arithmetic of
    /// [`Self::wheel`] (bit for bit); `None` where the samples are not all past the ramp or
    /// span more than two intervals.
    #[inline(always)]
    fn wheel4<A: Simd>(&mut self, simd: A, n: usize, j: usize) -> Option<(A::V, A::V)> {
        let x0 = self.step_m * n as f64 - self.delays_m[j];
        if x0 <= 0.0 || x0 < self.ramp_m {
            return None;
        }
        let nv = simd.load(&[n as f64, (n + 1) as f64, (n + 2) as f64, (n + 3) as f64]);
        let x = simd.vsub(
            simd.vmul(simd.splat(self.step_m), nv),
            simd.splat(self.delays_m[j]),
        );
        let u = simd.vmul(x, simd.splat(self.inv_dx));
        let fl = simd.vfloor(u);
        let mut fls = [0.0; 4];
        simd.store(fl, &mut fls);
        let (ia, ib) = (fls[0] as usize, fls[3] as usize);
        if ib > ia + 1 {
            return None;
        }
        self.ensure(simd, ib);
        assert!(ia + self.ring.len() >= self.n_intervals, "interval evicted");
        let t = simd.vsub(u, fl);
        let ca = &self.ring[ia & self.ring_mask];
        let cb = &self.ring[ib & self.ring_mask];
        // Plain loops, not `std::array::from_fn`: a closure the inliner leaves out of line would
        // lose the instruction set of the caller.
        let mut c = [simd.splat(0.0); INTERVAL_COEFS];
        if ia == ib {
            for (cm, a) in c.iter_mut().zip(ca) {
                *cm = simd.splat(*a);
            }
        } else {
            let f0 = simd.splat(fls[0]);
            for ((cm, a), b) in c.iter_mut().zip(ca).zip(cb) {
                *cm = simd.select_gt(fl, f0, simd.splat(*a), simd.splat(*b));
            }
        }
        let t2 = simd.vmul(t, t);
        let t4 = simd.vmul(t2, t2);
        let v01 = simd.vfma(c[1], t, c[0]);
        let v23 = simd.vfma(c[3], t, c[2]);
        let v45 = simd.vfma(c[5], t, c[4]);
        let v67 = simd.vfma(c[7], t, c[6]);
        let v = simd.vfma(simd.vfma(v67, t2, v45), t4, simd.vfma(v23, t2, v01));
        let d01 = simd.vfma(c[9], t, c[8]);
        let d23 = simd.vfma(c[11], t, c[10]);
        let d45 = simd.vfma(c[13], t, c[12]);
        let dv = simd.vfma(simd.vfma(c[14], t2, d45), t4, simd.vfma(d23, t2, d01));
        Some((v, simd.vmul(simd.splat(self.speed_mps), dv)))
    }

    /// Writes this process's inputs at its first NW wheelsets into lane `lane` of samples n0..:
    /// wheelset j's value into entry `F + j`, its rate into `W/2 + F + j`.
    #[inline(always)]
    fn fill<A: Simd, const L: usize, const W: usize, const F: usize, const NW: usize>(
        &mut self,
        simd: A,
        n0: usize,
        out: &mut [[[f64; L]; W]],
        lane: usize,
    ) {
        let (m, nw, first) = (W / 2, NW, F);
        let mut quads = out.chunks_exact_mut(4);
        let mut s = n0;
        for q in &mut quads {
            for j in 0..nw {
                let (ju, jd) = (first + j, m + first + j);
                if let Some((e, de)) = self.wheel4(simd, s, j) {
                    let (mut e4, mut de4) = ([0.0; 4], [0.0; 4]);
                    simd.store(e, &mut e4);
                    simd.store(de, &mut de4);
                    for (w, (e, de)) in q.iter_mut().zip(e4.into_iter().zip(de4)) {
                        w[ju][lane] = e;
                        w[jd][lane] = de;
                    }
                } else {
                    for (k, w) in q.iter_mut().enumerate() {
                        let (e, de) = self.wheel(simd, s + k, j);
                        w[ju][lane] = e;
                        w[jd][lane] = de;
                    }
                }
            }
            s += 4;
        }
        for (k, w) in quads.into_remainder().iter_mut().enumerate() {
            for j in 0..nw {
                let (e, de) = self.wheel(simd, s + k, j);
                w[first + j][lane] = e;
                w[m + first + j][lane] = de;
            }
        }
    }
}

/// [`NodeInput::fill`] compiled with AVX2 and FMA enabled (the intrinsics inline into it).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn fill_avx2<const L: usize, const W: usize>(
    simd: Avx2,
    inp: &mut NodeInput,
    n0: usize,
    out: &mut [[[f64; L]; W]],
    lane: usize,
) {
    inp.fill::<Avx2, L, W>(simd, n0, out, lane)
}

/// [`NodeInput::fill`] with the arithmetic of `A`, compiled once per (instruction set, lanes,
/// width) rather than into every block loop (it runs once per chunk and lane).
#[inline(never)]
pub(super) fn fill_chunk<A: Simd, const L: usize, const W: usize>(
    simd: A,
    inp: &mut NodeInput,
    n0: usize,
    out: &mut [[[f64; L]; W]],
    lane: usize,
) {
    #[cfg(target_arch = "x86_64")]
    if let Some(avx2) = simd.avx2() {
        // SAFETY: `fill_avx2` needs AVX2 and FMA, which the token `avx2` proves the CPU has.
        return unsafe { fill_avx2::<L, W>(avx2, inp, n0, out, lane) };
    }
    inp.fill::<A, L, W>(simd, n0, out, lane)
}

/// Four lines of a node: adds (Re p, −h Im p, −h² Re p, h³ Im p) to `acc`, rotates p.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn lines4<A: Simd>(
    simd: A,
    re: &mut [f64],
    im: &mut [f64],
    cr: &[f64],
    ci: &[f64],
    h1: &[f64],
    h2: &[f64],
    h3: &[f64],
    acc: &mut [A::V; 4],
) {
    let a = simd.load(re);
    let b = simd.load(im);
    let (cr, ci) = (simd.load(cr), simd.load(ci));
    acc[0] = simd.vfma(a, simd.splat(1.0), acc[0]);
    acc[1] = simd.vfma(simd.load(h1), b, acc[1]);
    acc[2] = simd.vfma(simd.load(h2), a, acc[2]);
    acc[3] = simd.vfma(simd.load(h3), b, acc[3]);
    let bci = simd.vmul(b, ci);
    let bcr = simd.vmul(b, cr);
    simd.store(simd.vfma(a, cr, neg(simd, bci)), re);
    simd.store(simd.vfma(a, ci, bcr), im);
}

/// −v, exactly (a multiply by −1).
#[inline(always)]
fn neg<A: Simd>(simd: A, v: A::V) -> A::V {
    simd.vmul(v, simd.splat(-1.0))
}

/// The septic Hermite on t ∈ [0, 1] through nodes a, b (each f, Δx f', Δx² f'', Δx³ f'''), as
/// coefficients of t⁰..t⁷ followed by those of its x-derivative (t⁰..t⁶).
#[inline(always)]
fn interval(a: [f64; 4], b: [f64; 4], inv_dx: f64) -> [f64; INTERVAL_COEFS] {
    let c0 = a[0];
    let c1 = a[1];
    let c2 = 0.5 * a[2];
    let c3 = a[3] * (1.0 / 6.0);
    // Residuals at t = 1 of the Taylor part and of its first three derivatives.
    let r0 = b[0] - (c0 + c1 + c2 + c3);
    let r1 = b[1] - (c1 + 2.0 * c2 + 3.0 * c3);
    let r2 = b[2] - (2.0 * c2 + 6.0 * c3);
    let r3 = b[3] - 6.0 * c3;
    // The inverse of [j!/(j−k)!] (k = 0..3, j = 4..7) applied to them.
    let c4 = 35.0 * r0 - 15.0 * r1 + 2.5 * r2 - r3 * (1.0 / 6.0);
    let c5 = -84.0 * r0 + 39.0 * r1 - 7.0 * r2 + 0.5 * r3;
    let c6 = 70.0 * r0 - 34.0 * r1 + 6.5 * r2 - 0.5 * r3;
    let c7 = -20.0 * r0 + 10.0 * r1 - 2.0 * r2 + r3 * (1.0 / 6.0);
    let c = [c0, c1, c2, c3, c4, c5, c6, c7];
    let mut out = [0.0; INTERVAL_COEFS];
    out[..8].copy_from_slice(&c);
    for m in 0..7 {
        out[8 + m] = (m + 1) as f64 * c[m + 1] * inv_dx;
    }
    out
}
