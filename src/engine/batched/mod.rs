//! The batched CPU f64 engine: runs that share a discrete system are stepped together, one run
//! per SIMD lane, in the system's real modal form, with the track input interpolated between
//! nodes along the track.
//!
//! Owns: grouping jobs by system, the modal transform and its conditioning check (a dense
//! kernel when the transform is poor), the node + septic-Hermite track input ([`NodeInput`]),
//! and the blocked, vectorised step loop. The semantics are those of [`super::reference`] (same
//! grid, shifted-state recursion, windows and divergence guard); the results agree with it to
//! rounding and the input scheme (tests/it/batched.rs; the figures in docs/engines.md). It stores
//! no histories: memory is O(blocks in flight × (states + lines)), flat in the number of steps
//! and runs.
//!
//! Determinism: every lane's arithmetic is its own (no reduction across lanes; a short block is
//! padded with copies of a real run), so a run's result is bit-identical whatever block, job
//! order, block size or thread count it runs in, for a given instruction set.

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{Complex, DMatrix, DVector};
use rayon::prelude::*;

use super::reference::{diverged, CHECK_EVERY_STEPS};
use super::{Backend, DiscreteSystem, EngineError, RunJob, RunOutput};
use crate::track::{ramp, Realization};

/// Steps of input generated per block before stepping them (the input buffer stays in L1).
const CHUNK_STEPS: usize = 64;
/// A block checks for a cancellation request every this many steps (a multiple of
/// [`CHUNK_STEPS`]; ~1 ms of work).
const CANCEL_CHECK_STEPS: usize = 64 * CHUNK_STEPS;

/// Phase advance h of the fastest line between two track nodes [rad]. The septic Hermite's error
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

/// Largest accepted condition number of the (balanced, unit-column) modal matrix.
pub const MODAL_KAPPA_MAX: f64 = 1e5;
/// Largest accepted relative residual ‖ΦW − WΛ‖ / (‖Φ‖‖W‖) of the modal transform.
pub const MODAL_RESIDUAL_MAX: f64 = 1e-12;
/// Largest accepted modal sensitivity max_k ε‖Φ‖ cond(μ_k) / |1 − |μ_k||: the relative response
/// error that eigenvalue rounding can cause in the most lightly damped mode. Measured against
/// the reference it overestimates ~5×: 6e-11 → ~1e-11 (healthy systems), 9e-9 → 1.3e-9 (all
/// primary dampers at 0, which therefore runs dense).
pub const MODAL_SENSITIVITY_MAX: f64 = 1e-9;

// ---------------------------------------------------------------------------------------------
// Arithmetic: every kernel takes its multiply-adds and 4-lane vectors from here, so a kernel's
// rounding is fixed by its instruction set alone (the same on every lane and in every block).

/// An instruction set: scalar multiply-add and 4-lane f64 vectors.
trait Simd {
    type V: Copy;
    /// a·b + c, scalar.
    fn fma(a: f64, b: f64, c: f64) -> f64;
    fn splat(a: f64) -> Self::V;
    /// Lanes p[0..4].
    fn load(p: &[f64]) -> Self::V;
    fn store(v: Self::V, p: &mut [f64]);
    /// a·b + c, lane by lane.
    fn vfma(a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    fn vmul(a: Self::V, b: Self::V) -> Self::V;
    fn vsub(a: Self::V, b: Self::V) -> Self::V;
    /// ⌊a⌋, lane by lane.
    fn vfloor(a: Self::V) -> Self::V;
    /// b where x > y, else a, lane by lane.
    fn select_gt(x: Self::V, y: Self::V, a: Self::V, b: Self::V) -> Self::V;
}

/// AVX2 vectors with FMA (one rounding per multiply-add).
#[cfg(target_arch = "x86_64")]
struct Avx2;

#[cfg(target_arch = "x86_64")]
impl Simd for Avx2 {
    type V = std::arch::x86_64::__m256d;
    // SAFETY (every method): only reached from `run_block_avx2`, which runs when the CPU has
    // AVX2 and FMA; loads and stores index four in-bounds lanes of a slice.
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
    #[inline(always)]
    fn splat(a: f64) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_set1_pd(a) }
    }
    #[inline(always)]
    fn load(p: &[f64]) -> Self::V {
        assert!(p.len() >= 4);
        unsafe { std::arch::x86_64::_mm256_loadu_pd(p.as_ptr()) }
    }
    #[inline(always)]
    fn store(v: Self::V, p: &mut [f64]) {
        assert!(p.len() >= 4);
        unsafe { std::arch::x86_64::_mm256_storeu_pd(p.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn vfma(a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_fmadd_pd(a, b, c) }
    }
    #[inline(always)]
    fn vmul(a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    fn vsub(a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_sub_pd(a, b) }
    }
    #[inline(always)]
    fn vfloor(a: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_floor_pd(a) }
    }
    #[inline(always)]
    fn select_gt(x: Self::V, y: Self::V, a: Self::V, b: Self::V) -> Self::V {
        use std::arch::x86_64::{_mm256_blendv_pd, _mm256_cmp_pd, _CMP_GT_OQ};
        unsafe { _mm256_blendv_pd(a, b, _mm256_cmp_pd::<_CMP_GT_OQ>(x, y)) }
    }
}

/// Plain Rust, 4 lanes as an array: fused multiply-add where the build target has FMA, else
/// multiply then add.
struct Portable;

impl Portable {
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        if cfg!(any(target_feature = "fma", target_arch = "aarch64")) {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }
}

impl Simd for Portable {
    type V = [f64; 4];
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        Self::madd(a, b, c)
    }
    #[inline(always)]
    fn splat(a: f64) -> Self::V {
        [a; 4]
    }
    #[inline(always)]
    fn load(p: &[f64]) -> Self::V {
        [p[0], p[1], p[2], p[3]]
    }
    #[inline(always)]
    fn store(v: Self::V, p: &mut [f64]) {
        p[..4].copy_from_slice(&v);
    }
    #[inline(always)]
    fn vfma(a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        std::array::from_fn(|l| Self::madd(a[l], b[l], c[l]))
    }
    #[inline(always)]
    fn vmul(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] * b[l])
    }
    #[inline(always)]
    fn vsub(a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l] - b[l])
    }
    #[inline(always)]
    fn vfloor(a: Self::V) -> Self::V {
        std::array::from_fn(|l| a[l].floor())
    }
    #[inline(always)]
    fn select_gt(x: Self::V, y: Self::V, a: Self::V, b: Self::V) -> Self::V {
        std::array::from_fn(|l| if x[l] > y[l] { b[l] } else { a[l] })
    }
}

// ---------------------------------------------------------------------------------------------
// The track input.

/// The input of one run, w_n = [η_1..η_4, η̇_1..η̇_4] at t_n = n·dt, from track nodes.
///
/// The raw track S(x) = Σ U_k cos(Ω_k x + φ_k) and its first three derivatives are summed at
/// nodes x_i = i·Δx (Δx = [`NODE_PHASE_RAD`] / Ω_max) by phasor recurrence, re-anchored from an
/// exact sin/cos every [`REANCHOR_NODES`] nodes; each wheelset's S and S' are the septic Hermite
/// between the two nodes around it, and the ramp is applied as in [`crate::track::Realization`].
/// One node sequence serves all four wheelsets (a ring of intervals spans the delays).
pub struct NodeInput {
    step_m: f64,
    speed_mps: f64,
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

impl NodeInput {
    /// An input positioned at sample 0 (the engine's `dt_s` and the job's track, speed, delays).
    pub fn new(track: &Realization, speed_mps: f64, dt_s: f64, delays_m: [f64; 4]) -> Self {
        let omega_max = track
            .omega_rad_m
            .iter()
            .zip(&track.amp_m)
            .filter(|(_, u)| **u != 0.0)
            .fold(0.0f64, |a, (w, _)| a.max(w.abs()));
        let dx_m = if omega_max > 0.0 {
            NODE_PHASE_RAD / omega_max
        } else {
            1.0
        };
        let k = track.omega_rad_m.len().div_ceil(LINE_GROUP).max(1) * LINE_GROUP;
        let pad = |v: &[f64]| {
            let mut p = v.to_vec();
            p.resize(k, 0.0);
            p
        };
        let omega = pad(&track.omega_rad_m);
        let amp = pad(&track.amp_m);
        let phase = pad(&track.phase_rad);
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
        let d_min = delays_m.iter().fold(f64::INFINITY, |a, &d| a.min(d));
        let d_max = delays_m.iter().fold(f64::NEG_INFINITY, |a, &d| a.max(d));
        // The delays, plus the intervals four samples of the leading wheelset run ahead.
        let span = ((d_max - d_min + 4.0 * speed_mps * dt_s) / dx_m).ceil() as usize + 8;
        let cap = span.next_power_of_two();
        let mut g = Self {
            step_m: speed_mps * dt_s,
            speed_mps,
            delays_m,
            ramp_m: track.ramp_m,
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
        g.prev = g.node::<Portable>();
        g
    }

    /// Node spacing Δx [m].
    pub fn node_spacing_m(&self) -> f64 {
        self.dx_m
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
    fn node<A: Simd>(&mut self) -> [f64; 4] {
        if self.next_node.is_multiple_of(REANCHOR_NODES) {
            self.anchor(self.next_node);
        }
        self.next_node += 1;
        // Two 4-line vectors per group of LINE_GROUP lines, four sums each.
        let z = A::splat(0.0);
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
            lines4::<A>(re0, im0, cr, ci, h1, h2, h3, &mut acc0);
            lines4::<A>(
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
            A::store(q[0], &mut lanes[..4]);
            A::store(q[1], &mut lanes[4..]);
            for v in lanes {
                *o += v;
            }
        }
        out
    }

    /// Produces intervals until interval `i` (nodes i, i+1) is in the ring.
    #[inline(always)]
    fn ensure<A: Simd>(&mut self, i: usize) {
        while self.n_intervals <= i {
            let a = self.prev;
            let b = self.node::<A>();
            self.ring[self.n_intervals & self.ring_mask] = interval(a, b, self.inv_dx);
            self.prev = b;
            self.n_intervals += 1;
        }
    }

    /// (η, η̇) of wheelset `j` at sample `n`.
    #[inline(always)]
    fn wheel<A: Simd>(&mut self, n: usize, j: usize) -> (f64, f64) {
        let x = self.step_m * n as f64 - self.delays_m[j];
        if x <= 0.0 {
            return (0.0, 0.0);
        }
        let u = x * self.inv_dx;
        let i = u as usize;
        let t = u - i as f64;
        self.ensure::<A>(i);
        debug_assert!(i + self.ring.len() >= self.n_intervals, "interval evicted");
        let c = &self.ring[i & self.ring_mask];
        // Estrin's scheme: a shallow dependency chain (the evaluation is latency-bound).
        let t2 = t * t;
        let t4 = t2 * t2;
        let v01 = A::fma(c[1], t, c[0]);
        let v23 = A::fma(c[3], t, c[2]);
        let v45 = A::fma(c[5], t, c[4]);
        let v67 = A::fma(c[7], t, c[6]);
        let v = A::fma(A::fma(v67, t2, v45), t4, A::fma(v23, t2, v01));
        let d01 = A::fma(c[9], t, c[8]);
        let d23 = A::fma(c[11], t, c[10]);
        let d45 = A::fma(c[13], t, c[12]);
        let dv = A::fma(A::fma(c[14], t2, d45), t4, A::fma(d23, t2, d01));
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
    fn wheel4<A: Simd>(&mut self, n: usize, j: usize) -> Option<(A::V, A::V)> {
        let x0 = self.step_m * n as f64 - self.delays_m[j];
        if x0 <= 0.0 || x0 < self.ramp_m {
            return None;
        }
        let nv = A::load(&[n as f64, (n + 1) as f64, (n + 2) as f64, (n + 3) as f64]);
        let x = A::vsub(
            A::vmul(A::splat(self.step_m), nv),
            A::splat(self.delays_m[j]),
        );
        let u = A::vmul(x, A::splat(self.inv_dx));
        let fl = A::vfloor(u);
        let mut fls = [0.0; 4];
        A::store(fl, &mut fls);
        let (ia, ib) = (fls[0] as usize, fls[3] as usize);
        if ib > ia + 1 {
            return None;
        }
        self.ensure::<A>(ib);
        assert!(ia + self.ring.len() >= self.n_intervals, "interval evicted");
        let t = A::vsub(u, fl);
        let ca = &self.ring[ia & self.ring_mask];
        let cb = &self.ring[ib & self.ring_mask];
        let c: [A::V; INTERVAL_COEFS] = if ia == ib {
            std::array::from_fn(|m| A::splat(ca[m]))
        } else {
            let f0 = A::splat(fls[0]);
            std::array::from_fn(|m| A::select_gt(fl, f0, A::splat(ca[m]), A::splat(cb[m])))
        };
        let t2 = A::vmul(t, t);
        let t4 = A::vmul(t2, t2);
        let v01 = A::vfma(c[1], t, c[0]);
        let v23 = A::vfma(c[3], t, c[2]);
        let v45 = A::vfma(c[5], t, c[4]);
        let v67 = A::vfma(c[7], t, c[6]);
        let v = A::vfma(A::vfma(v67, t2, v45), t4, A::vfma(v23, t2, v01));
        let d01 = A::vfma(c[9], t, c[8]);
        let d23 = A::vfma(c[11], t, c[10]);
        let d45 = A::vfma(c[13], t, c[12]);
        let dv = A::vfma(A::vfma(c[14], t2, d45), t4, A::vfma(d23, t2, d01));
        Some((v, A::vmul(A::splat(self.speed_mps), dv)))
    }

    /// Writes samples n0.. (one per entry of `out`) into lane `lane` of `out`: four samples of
    /// a wheelset at a time where [`Self::wheel4`] takes them, else one by one.
    #[inline(always)]
    fn fill<A: Simd, const L: usize>(&mut self, n0: usize, out: &mut [[[f64; L]; 8]], lane: usize) {
        let mut quads = out.chunks_exact_mut(4);
        let mut s = n0;
        for q in &mut quads {
            for j in 0..4 {
                if let Some((e, de)) = self.wheel4::<A>(s, j) {
                    let (mut e4, mut de4) = ([0.0; 4], [0.0; 4]);
                    A::store(e, &mut e4);
                    A::store(de, &mut de4);
                    for (w, (e, de)) in q.iter_mut().zip(e4.into_iter().zip(de4)) {
                        w[j][lane] = e;
                        w[4 + j][lane] = de;
                    }
                } else {
                    for (k, w) in q.iter_mut().enumerate() {
                        let (e, de) = self.wheel::<A>(s + k, j);
                        w[j][lane] = e;
                        w[4 + j][lane] = de;
                    }
                }
            }
            s += 4;
        }
        for (k, w) in quads.into_remainder().iter_mut().enumerate() {
            for j in 0..4 {
                let (e, de) = self.wheel::<A>(s + k, j);
                w[j][lane] = e;
                w[4 + j][lane] = de;
            }
        }
    }

    /// Writes w_n for samples n0.. (one per entry of `out`, each of length 8) the way the
    /// engine does: in chunks of the engine's length, with instruction set `isa` where this CPU
    /// has it (else the portable one).
    pub fn chunk_into(&mut self, isa: Isa, n0: usize, out: &mut [[f64; 8]]) {
        let mut buf = [[[0.0f64; 1]; 8]; CHUNK_STEPS];
        for (c, part) in out.chunks_mut(CHUNK_STEPS).enumerate() {
            let b = &mut buf[..part.len()];
            let n = n0 + c * CHUNK_STEPS;
            match isa {
                #[cfg(target_arch = "x86_64")]
                Isa::Avx2Fma if Isa::detect() == Isa::Avx2Fma => {
                    // SAFETY: the CPU has AVX2 and FMA (checked on this line).
                    unsafe { fill_avx2(self, n, b) }
                }
                _ => self.fill::<Portable, 1>(n, b, 0),
            }
            for (o, w) in part.iter_mut().zip(b.iter()) {
                for (ok, wk) in o.iter_mut().zip(w) {
                    *ok = wk[0];
                }
            }
        }
    }

    /// Writes w_n for sample `n` into `w` (length 8). Samples must not go backwards by more
    /// than the wheelset delays.
    pub fn sample_into(&mut self, n: usize, w: &mut [f64]) {
        for j in 0..4 {
            let (e, de) = self.wheel::<Portable>(n, j);
            w[j] = e;
            w[4 + j] = de;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fill_avx2(inp: &mut NodeInput, n0: usize, out: &mut [[[f64; 1]; 8]]) {
    inp.fill::<Avx2, 1>(n0, out, 0)
}

/// Four lines of a node: adds (Re p, −h Im p, −h² Re p, h³ Im p) to `acc`, rotates p.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn lines4<A: Simd>(
    re: &mut [f64],
    im: &mut [f64],
    cr: &[f64],
    ci: &[f64],
    h1: &[f64],
    h2: &[f64],
    h3: &[f64],
    acc: &mut [A::V; 4],
) {
    let a = A::load(re);
    let b = A::load(im);
    let (cr, ci) = (A::load(cr), A::load(ci));
    acc[0] = A::vfma(a, A::splat(1.0), acc[0]);
    acc[1] = A::vfma(A::load(h1), b, acc[1]);
    acc[2] = A::vfma(A::load(h2), a, acc[2]);
    acc[3] = A::vfma(A::load(h3), b, acc[3]);
    let bci = A::vmul(b, ci);
    let bcr = A::vmul(b, cr);
    A::store(A::vfma(a, cr, neg::<A>(bci)), re);
    A::store(A::vfma(a, ci, bcr), im);
}

/// −v, exactly (a multiply by −1).
#[inline(always)]
fn neg<A: Simd>(v: A::V) -> A::V {
    A::vmul(v, A::splat(-1.0))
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

// ---------------------------------------------------------------------------------------------
// Kernels.

/// Which kernel steps a system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelKind {
    /// Real modal form: 2×2 blocks on the diagonal.
    Modal,
    /// The dense Φ, Γ, C̃, D̃.
    Dense,
}

/// What the kernel choice found for a system.
#[derive(Debug, Clone)]
pub struct KernelReport {
    pub kind: KernelKind,
    /// Condition number (1-norm) of the balanced modal matrix with unit columns (∞ if none).
    pub kappa: f64,
    /// ‖ΦW − WΛ‖_F / (‖Φ‖_F ‖W‖_F) of the balanced transform (∞ if none).
    pub residual: f64,
    /// max_k ε‖Φ‖ cond(μ_k) / |1 − |μ_k|| (∞ if none); see [`MODAL_SENSITIVITY_MAX`].
    pub sensitivity: f64,
    /// Why the modal form was refused, if it was.
    pub why: Option<String>,
}

/// Chooses the kernel for a system: the modal form when its transform is well conditioned.
pub fn kernel_report(sys: &DiscreteSystem) -> KernelReport {
    match modal_transform(sys) {
        Ok((_, kappa, residual, sensitivity)) => KernelReport {
            kind: KernelKind::Modal,
            kappa,
            residual,
            sensitivity,
            why: None,
        },
        Err((why, kappa, residual, sensitivity)) => KernelReport {
            kind: KernelKind::Dense,
            kappa,
            residual,
            sensitivity,
            why: Some(why),
        },
    }
}

/// The system in real modal coordinates z (x̃ = W z): z ← blockdiag(B_b) z + Ĝ w, y = Ĉ z + D̃ w.
struct Modal {
    /// Physical states n; modal states 2·nb ≥ n (one zero state pads an odd count).
    n: usize,
    nb: usize,
    p: usize,
    /// Per 2×2 block: [b00, b01, b10, b11].
    blk: Vec<[f64; 4]>,
    /// Ĝ rows (2nb × 8).
    g: Vec<[f64; 8]>,
    /// Ĉ transposed, per output group of P: [group][state][row].
    ct: Vec<f64>,
    /// D̃ rows, padded to whole output groups.
    d: Vec<[f64; 8]>,
    /// W (n × n, row-major) for the divergence guard.
    w: Vec<f64>,
}

/// The dense system, states padded to a multiple of 4.
struct Dense {
    n: usize,
    n4: usize,
    p: usize,
    /// Φ (n4 × n4, row-major).
    phi: Vec<f64>,
    /// Γ rows (n4 × 8).
    gamma: Vec<[f64; 8]>,
    /// C̃ transposed, per output group of P: [group][state][row].
    ct: Vec<f64>,
    d: Vec<[f64; 8]>,
}

type ModalFailure = (String, f64, f64, f64);

/// Inverse iteration for the eigenvector of `a` at eigenvalue `mu` (unit 2-norm), from start
/// vector number `seed`, kept orthogonal to `cluster` (the unit eigenvectors already found for
/// eigenvalues within rounding of `mu`: a repeated eigenvalue gets an orthonormal basis of its
/// eigenspace; the residual check refuses the result if the eigenvalues were in fact distinct
/// with skewed vectors).
fn eigenvector(
    a: &DMatrix<f64>,
    mu: Complex<f64>,
    seed: usize,
    cluster: &[&DVector<Complex<f64>>],
) -> Option<DVector<Complex<f64>>> {
    let n = a.nrows();
    let scale = a.norm().max(f64::MIN_POSITIVE);
    let shift = mu + Complex::new(1.0, 1.0) * (8.0 * f64::EPSILON * scale);
    let mut m: DMatrix<Complex<f64>> = a.map(|v| Complex::new(v, 0.0));
    for i in 0..n {
        m[(i, i)] -= shift;
    }
    let lu = m.lu();
    let mut v = DVector::from_fn(n, |i, _| {
        let k = i + 3 * seed;
        Complex::new(
            1.0 + 0.37 * ((7 * k) % 11) as f64,
            0.21 * ((5 * k) % 13) as f64,
        )
    });
    for _ in 0..3 {
        v = lu.solve(&v)?;
        for u in cluster {
            let proj = u.dotc(&v);
            v -= *u * proj;
        }
        let nv = v.norm();
        if !nv.is_finite() || nv == 0.0 {
            return None;
        }
        v /= Complex::new(nv, 0.0);
    }
    Some(v)
}

/// The modal transform of Φ, or why it is refused; with its conditioning and residual.
fn modal_transform(sys: &DiscreteSystem) -> Result<(Modal, f64, f64, f64), ModalFailure> {
    let n = sys.n_states();
    let fail = |why: String| Err((why, f64::INFINITY, f64::INFINITY, f64::INFINITY));
    if n == 0 {
        return fail("the system has no states".into());
    }
    // Balance by powers of two (exact): Φ_b = D⁻¹ Φ D, so W = D W_b.
    let mut pb = sys.phi.clone();
    let dbal = nalgebra::linalg::balancing::balance_parlett_reinsch(&mut pb);
    let Some(schur) = nalgebra::linalg::Schur::try_new(pb.clone(), f64::EPSILON, 10_000) else {
        return fail("the real Schur form did not converge".into());
    };
    let eig = schur.complex_eigenvalues();
    let scale = pb.norm();
    let tol = 1e3 * f64::EPSILON * scale;
    let mut pairs: Vec<Complex<f64>> = eig.iter().filter(|e| e.im > tol).copied().collect();
    let mut reals: Vec<f64> = eig
        .iter()
        .filter(|e| e.im.abs() <= tol)
        .map(|e| e.re)
        .collect();
    if 2 * pairs.len() + reals.len() != n {
        return fail("eigenvalues do not split into conjugate pairs and real ones".into());
    }
    pairs.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    reals.sort_by(|a, b| a.total_cmp(b));
    let mut wb = DMatrix::<f64>::zeros(n, n);
    let mut blk = Vec::new();
    let mut col = 0;
    let mut found: Vec<(Complex<f64>, DVector<Complex<f64>>)> = Vec::new();
    let cluster_tol = 1e-9 * scale;
    let solve = |mu: Complex<f64>, found: &mut Vec<(Complex<f64>, DVector<Complex<f64>>)>| {
        let near: Vec<&DVector<Complex<f64>>> = found
            .iter()
            .filter(|(m, _)| (m - mu).norm() <= cluster_tol)
            .map(|(_, v)| v)
            .collect();
        let v = eigenvector(&pb, mu, found.len(), &near)?;
        found.push((mu, v.clone()));
        Some(v)
    };
    for &mu in &pairs {
        let Some(v) = solve(mu, &mut found) else {
            return fail(format!("no eigenvector at {mu}"));
        };
        for i in 0..n {
            wb[(i, col)] = v[i].re;
            wb[(i, col + 1)] = v[i].im;
        }
        // Φ [vr vi] = [vr vi] [[a, b], [−b, a]] for μ = a + ib.
        blk.push([mu.re, mu.im, -mu.im, mu.re]);
        col += 2;
    }
    for (k, &mu) in reals.iter().enumerate() {
        let Some(mut v) = solve(Complex::new(mu, 0.0), &mut found) else {
            return fail(format!("no eigenvector at {mu}"));
        };
        let imax = (0..n)
            .max_by(|&a, &b| v[a].norm().total_cmp(&v[b].norm()))
            .unwrap_or(0);
        let ph = v[imax].conj() / v[imax].norm();
        v *= ph;
        for i in 0..n {
            wb[(i, col)] = v[i].re;
        }
        if k % 2 == 0 {
            blk.push([mu, 0.0, 0.0, 0.0]);
        } else {
            blk.last_mut().expect("a block")[3] = mu;
        }
        col += 1;
    }
    // Unit columns for the reals; a pair's two columns share the scale of their complex vector
    // (already of unit norm), which keeps its block a scaled rotation.
    for j in 2 * pairs.len()..n {
        let nj = wb.column(j).norm();
        if nj == 0.0 || !nj.is_finite() {
            return fail("a zero eigenvector".into());
        }
        wb.column_mut(j).unscale_mut(nj);
    }
    let Some(wbinv) = wb.clone().try_inverse() else {
        return fail("the modal matrix is singular".into());
    };
    let norm1 = |m: &DMatrix<f64>| {
        (0..m.ncols())
            .map(|j| m.column(j).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    let kappa = norm1(&wb) * norm1(&wbinv);
    let nb = blk.len();
    let mut lam = DMatrix::<f64>::zeros(n, n);
    for (b, m) in blk.iter().enumerate() {
        for (r, c, v) in [(0, 0, m[0]), (0, 1, m[1]), (1, 0, m[2]), (1, 1, m[3])] {
            if 2 * b + r < n && 2 * b + c < n {
                lam[(2 * b + r, 2 * b + c)] = v;
            }
        }
    }
    let residual = (&pb * &wb - &wb * &lam).norm() / (scale * wb.norm());
    // Rounding moves an eigenvalue by ~ε‖Φ‖·cond(μ); a mode's response changes by that over
    // its distance 1 − |μ| from the unit circle. The dense kernel uses Φ's own entries instead.
    let mut sensitivity = 0.0f64;
    let mut c0 = 0;
    for b in &blk {
        let mags = if c0 < 2 * pairs.len() {
            [(b[0] * b[0] + b[1] * b[1]).sqrt(); 2]
        } else {
            [b[0].abs(), b[3].abs()]
        };
        for m in mags {
            if c0 >= n {
                break;
            }
            let cond = wb.column(c0).norm() * wbinv.row(c0).norm();
            let gap = (1.0 - m).abs();
            sensitivity = sensitivity.max(f64::EPSILON * scale * cond / gap);
            c0 += 1;
        }
    }
    let accepted = kappa <= MODAL_KAPPA_MAX
        && residual <= MODAL_RESIDUAL_MAX
        && sensitivity <= MODAL_SENSITIVITY_MAX;
    if !accepted {
        return Err((
            format!(
                "the modal transform is poorly conditioned (κ = {kappa:.2e}, residual = \
                 {residual:.2e}, sensitivity = {sensitivity:.2e})"
            ),
            kappa,
            residual,
            sensitivity,
        ));
    }
    // Undo the balancing exactly: W = D W_b, W⁻¹ = W_b⁻¹ D⁻¹.
    let mut w = wb;
    let mut winv = wbinv;
    for i in 0..n {
        w.row_mut(i).scale_mut(dbal[i]);
        winv.column_mut(i).unscale_mut(dbal[i]);
    }
    let gh = &winv * &sys.gamma;
    let ch = &sys.c * &w;
    let ns = 2 * nb;
    let mut g = vec![[0.0; 8]; ns];
    for (i, gi) in g.iter_mut().enumerate().take(n) {
        for (k, v) in gi.iter_mut().enumerate() {
            *v = gh[(i, k)];
        }
    }
    let p = sys.n_outputs();
    let (ct, d) = output_groups(p, ns, |q, s| if s < n { ch[(q, s)] } else { 0.0 }, sys);
    let w_flat = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| w[(i, j)])
        .collect();
    Ok((
        Modal {
            n,
            nb,
            p,
            blk,
            g,
            ct,
            d,
            w: w_flat,
        },
        kappa,
        residual,
        sensitivity,
    ))
}

/// Output rows grouped by `group_rows(p)`: C transposed per group ([group][state][row]) and D̃.
fn output_groups(
    p: usize,
    ns: usize,
    c: impl Fn(usize, usize) -> f64,
    sys: &DiscreteSystem,
) -> (Vec<f64>, Vec<[f64; 8]>) {
    let pg = group_rows(p);
    let p_pad = p.div_ceil(pg) * pg;
    let mut ct = vec![0.0; p_pad * ns];
    let mut d = vec![[0.0; 8]; p_pad];
    for q in 0..p {
        let (gi, r) = (q / pg, q % pg);
        for s in 0..ns {
            ct[gi * ns * pg + s * pg + r] = c(q, s);
        }
        for k in 0..8 {
            d[q][k] = sys.d[(q, k)];
        }
    }
    (ct, d)
}

/// Output rows per group: 4 for up to 4 outputs, else 8.
fn group_rows(p: usize) -> usize {
    if p <= 4 {
        4
    } else {
        8
    }
}

impl Dense {
    fn new(sys: &DiscreteSystem) -> Self {
        let n = sys.n_states();
        let n4 = n.div_ceil(4) * 4;
        let mut phi = vec![0.0; n4 * n4];
        let mut gamma = vec![[0.0; 8]; n4];
        for i in 0..n {
            for j in 0..n {
                phi[i * n4 + j] = sys.phi[(i, j)];
            }
            for k in 0..8 {
                gamma[i][k] = sys.gamma[(i, k)];
            }
        }
        let p = sys.n_outputs();
        let (ct, d) = output_groups(p, n4, |q, s| if s < n { sys.c[(q, s)] } else { 0.0 }, sys);
        Self {
            n,
            n4,
            p,
            phi,
            gamma,
            ct,
            d,
        }
    }
}

/// A stepping kernel over L lanes (L/4 vectors): `step` advances one sample and, if `Y`, adds
/// the masked squares of y_n to `acc`; `physical` recovers a lane's x̃ for the divergence guard.
trait Kern: Sync {
    fn state_len(&self) -> usize;
    fn outputs(&self) -> usize;
    fn step<A: Simd, const L: usize, const P: usize, const Y: bool>(
        &self,
        z: &mut [[f64; L]],
        scratch: &mut [[f64; L]],
        w: &[[f64; L]; 8],
        mask: &[f64; L],
        acc: &mut [[f64; L]],
    );
    fn physical<const L: usize>(&self, z: &[[f64; L]], lane: usize) -> Vec<f64>;
}

/// Adds the masked squares of the outputs y = C z + D̃ w (C transposed per group) to `acc`.
#[inline(always)]
fn outputs_into<A: Simd, const L: usize, const P: usize>(
    ct: &[f64],
    d: &[[f64; 8]],
    z: &[[f64; L]],
    w: &[[f64; L]; 8],
    mask: &[f64; L],
    acc: &mut [[f64; L]],
) {
    let ns = z.len();
    for (gi, (dg, accg)) in d.chunks_exact(P).zip(acc.chunks_exact_mut(P)).enumerate() {
        let cg = &ct[gi * ns * P..(gi + 1) * ns * P];
        for v in (0..L).step_by(4) {
            let mut wv = [A::splat(0.0); 8];
            for (wk, src) in wv.iter_mut().zip(w) {
                *wk = A::load(&src[v..]);
            }
            let mut y = [A::splat(0.0); P];
            for (yr, dr) in y.iter_mut().zip(dg) {
                *yr = A::vmul(A::splat(dr[0]), wv[0]);
            }
            for (k, wk) in wv.iter().enumerate().skip(1) {
                for (r, yr) in y.iter_mut().enumerate() {
                    *yr = A::vfma(A::splat(dg[r][k]), *wk, *yr);
                }
            }
            for (zs, cs) in z.iter().zip(cg.chunks_exact(P)) {
                let zv = A::load(&zs[v..]);
                for (r, yr) in y.iter_mut().enumerate() {
                    *yr = A::vfma(A::splat(cs[r]), zv, *yr);
                }
            }
            let m = A::load(&mask[v..]);
            for (yr, ar) in y.iter().zip(accg.iter_mut()) {
                let old = A::load(&ar[v..]);
                A::store(A::vfma(A::vmul(*yr, m), *yr, old), &mut ar[v..]);
            }
        }
    }
}

impl Kern for Modal {
    fn state_len(&self) -> usize {
        2 * self.nb
    }
    fn outputs(&self) -> usize {
        self.p
    }

    #[inline(always)]
    fn step<A: Simd, const L: usize, const P: usize, const Y: bool>(
        &self,
        z: &mut [[f64; L]],
        _scratch: &mut [[f64; L]],
        w: &[[f64; L]; 8],
        mask: &[f64; L],
        acc: &mut [[f64; L]],
    ) {
        if Y {
            outputs_into::<A, L, P>(&self.ct, &self.d, z, w, mask, acc);
        }
        for v in (0..L).step_by(4) {
            let mut wv = [A::splat(0.0); 8];
            for (wk, src) in wv.iter_mut().zip(w) {
                *wk = A::load(&src[v..]);
            }
            for ((zb, b), gb) in z
                .chunks_exact_mut(2)
                .zip(&self.blk)
                .zip(self.g.chunks_exact(2))
            {
                let z0 = A::load(&zb[0][v..]);
                let z1 = A::load(&zb[1][v..]);
                let mut a0 = A::vfma(A::splat(b[1]), z1, A::vmul(A::splat(b[0]), z0));
                let mut a1 = A::vfma(A::splat(b[3]), z1, A::vmul(A::splat(b[2]), z0));
                for (k, wk) in wv.iter().enumerate() {
                    a0 = A::vfma(A::splat(gb[0][k]), *wk, a0);
                    a1 = A::vfma(A::splat(gb[1][k]), *wk, a1);
                }
                A::store(a0, &mut zb[0][v..]);
                A::store(a1, &mut zb[1][v..]);
            }
        }
    }

    fn physical<const L: usize>(&self, z: &[[f64; L]], lane: usize) -> Vec<f64> {
        (0..self.n)
            .map(|i| {
                (0..self.n)
                    .map(|j| self.w[i * self.n + j] * z[j][lane])
                    .sum()
            })
            .collect()
    }
}

impl Kern for Dense {
    fn state_len(&self) -> usize {
        self.n4
    }
    fn outputs(&self) -> usize {
        self.p
    }

    #[inline(always)]
    fn step<A: Simd, const L: usize, const P: usize, const Y: bool>(
        &self,
        z: &mut [[f64; L]],
        scratch: &mut [[f64; L]],
        w: &[[f64; L]; 8],
        mask: &[f64; L],
        acc: &mut [[f64; L]],
    ) {
        if Y {
            outputs_into::<A, L, P>(&self.ct, &self.d, z, w, mask, acc);
        }
        let n4 = self.n4;
        for v in (0..L).step_by(4) {
            let mut wv = [A::splat(0.0); 8];
            for (wk, src) in wv.iter_mut().zip(w) {
                *wk = A::load(&src[v..]);
            }
            for (i4, out) in scratch.chunks_exact_mut(4).enumerate() {
                let gr = &self.gamma[4 * i4..4 * i4 + 4];
                let mut a = [A::splat(0.0); 4];
                for (ar, g) in a.iter_mut().zip(gr) {
                    *ar = A::vmul(A::splat(g[0]), wv[0]);
                }
                for (k, wk) in wv.iter().enumerate().skip(1) {
                    for (r, ar) in a.iter_mut().enumerate() {
                        *ar = A::vfma(A::splat(gr[r][k]), *wk, *ar);
                    }
                }
                let rows = &self.phi[4 * i4 * n4..(4 * i4 + 4) * n4];
                for (j, zj) in z.iter().enumerate() {
                    let zv = A::load(&zj[v..]);
                    for (r, ar) in a.iter_mut().enumerate() {
                        *ar = A::vfma(A::splat(rows[r * n4 + j]), zv, *ar);
                    }
                }
                for (o, ar) in out.iter_mut().zip(a) {
                    A::store(ar, &mut o[v..]);
                }
            }
        }
        z.copy_from_slice(scratch);
    }

    fn physical<const L: usize>(&self, z: &[[f64; L]], lane: usize) -> Vec<f64> {
        (0..self.n).map(|i| z[i][lane]).collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Blocks.

type LaneResult = (usize, Result<RunOutput, EngineError>);

/// Integrates up to L runs (`idx` into `jobs`) sharing kernel `k`; one lane each, the rest
/// padded with copies of the last. Returns (job index, result) for the real runs.
#[inline(always)]
fn run_block<K: Kern, A: Simd, const L: usize, const P: usize>(
    k: &K,
    jobs: &[RunJob],
    idx: &[usize],
) -> Vec<LaneResult> {
    let lane_job: [&RunJob; L] = std::array::from_fn(|l| &jobs[idx[l.min(idx.len() - 1)]]);
    let dt = lane_job[0].system.dt_s;
    let mut inputs: Vec<NodeInput> = lane_job
        .iter()
        .map(|j| NodeInput::new(&j.track, j.speed_mps, dt, j.delays_m))
        .collect();
    let end: [usize; L] = std::array::from_fn(|l| {
        let p = lane_job[l].grid;
        p.eval_start + p.n_windows * p.window_steps
    });
    let n_max = end.iter().copied().max().unwrap_or(0);
    let p_out = k.outputs();
    let ns = k.state_len();
    let mut z = vec![[0.0f64; L]; ns];
    let mut scratch = vec![[0.0f64; L]; ns];
    let mut acc = vec![[0.0f64; L]; p_out.div_ceil(P) * P];
    let mut sums: Vec<Vec<Vec<f64>>> = lane_job
        .iter()
        .map(|j| vec![vec![0.0; p_out]; j.grid.n_windows])
        .collect();
    let mut mask = [0.0f64; L];
    let mut err: [Option<f64>; L] = [None; L];
    let mut wbuf = [[[0.0f64; L]; 8]; CHUNK_STEPS];

    // Bookkeeping at sample boundary s (steps < s done, z = x̃_s), lane by lane.
    let mut events = |s: usize,
                      z: &[[f64; L]],
                      acc: &mut [[f64; L]],
                      mask: &mut [f64; L],
                      err: &mut [Option<f64>; L]| {
        for l in 0..L {
            let grid = lane_job[l].grid;
            if err[l].is_some() || s > end[l] {
                continue;
            }
            if s == grid.eval_start {
                mask[l] = 1.0;
            }
            if s > grid.eval_start && (s - grid.eval_start).is_multiple_of(grid.window_steps) {
                let win = (s - grid.eval_start) / grid.window_steps - 1;
                for q in 0..p_out {
                    sums[l][win][q] = acc[q][l];
                    acc[q][l] = 0.0;
                }
            }
            if s == end[l] {
                mask[l] = 0.0;
            }
            if s > 0 && s.is_multiple_of(CHECK_EVERY_STEPS) && diverged(&k.physical(z, l)) {
                err[l] = Some((s - 1) as f64 * dt);
            } else if s == end[l]
                && (diverged(&k.physical(z, l)) || !sums[l].iter().flatten().all(|v| v.is_finite()))
            {
                err[l] = Some(grid.n_steps as f64 * dt);
            }
        }
    };
    let next_event = |s: usize, err: &[Option<f64>; L]| -> usize {
        let mut e = usize::MAX;
        for l in 0..L {
            if err[l].is_some() || s >= end[l] {
                continue;
            }
            let grid = lane_job[l].grid;
            let window = if s < grid.eval_start {
                grid.eval_start
            } else {
                grid.eval_start
                    + ((s - grid.eval_start) / grid.window_steps + 1) * grid.window_steps
            };
            let check = (s / CHECK_EVERY_STEPS + 1) * CHECK_EVERY_STEPS;
            e = e.min(window).min(check).min(end[l]);
        }
        e
    };

    events(0, &z, &mut acc, &mut mask, &mut err);
    let mut n0 = 0;
    while n0 < n_max {
        if n0 % CANCEL_CHECK_STEPS == 0 {
            if let Some(signal) = super::cancel::requested() {
                return idx
                    .iter()
                    .map(|&run| (run, Err(EngineError::Cancelled { signal })))
                    .collect();
            }
        }
        let n1 = (n0 + CHUNK_STEPS).min(n_max);
        let wb = &mut wbuf[..n1 - n0];
        for (l, inp) in inputs.iter_mut().enumerate() {
            inp.fill::<A, L>(n0, wb, l);
        }
        let mut s = n0;
        while s < n1 {
            let e = next_event(s, &err).min(n1);
            let seg = &wbuf[s - n0..e - n0];
            if mask.iter().any(|&m| m != 0.0) {
                for w in seg {
                    k.step::<A, L, P, true>(&mut z, &mut scratch, w, &mask, &mut acc);
                }
            } else {
                for w in seg {
                    k.step::<A, L, P, false>(&mut z, &mut scratch, w, &mask, &mut acc);
                }
            }
            s = e;
            events(s, &z, &mut acc, &mut mask, &mut err);
        }
        n0 = n1;
    }

    idx.iter()
        .enumerate()
        .map(|(l, &run)| {
            let r = match err[l] {
                Some(t_s) => Err(EngineError::Diverged { run, t_s }),
                None => {
                    let inv = 1.0 / lane_job[l].grid.window_steps as f64;
                    let mean_square = sums[l]
                        .iter()
                        .map(|s| s.iter().map(|v| v * inv).collect())
                        .collect();
                    Ok(RunOutput { mean_square })
                }
            };
            (run, r)
        })
        .collect()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_block_avx2<K: Kern, const L: usize, const P: usize>(
    k: &K,
    jobs: &[RunJob],
    idx: &[usize],
) -> Vec<LaneResult> {
    run_block::<K, Avx2, L, P>(k, jobs, idx)
}

/// Instruction sets the kernels are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// x86-64 AVX2 with FMA (runtime-detected).
    Avx2Fma,
    /// Whatever the build targets (FMA only where the target has it).
    Portable,
}

impl Isa {
    /// The best one this CPU has.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Isa::Avx2Fma;
            }
        }
        Isa::Portable
    }

    fn label(self) -> &'static str {
        match self {
            Isa::Avx2Fma => "AVX2+FMA",
            Isa::Portable => "portable",
        }
    }
}

fn dispatch<K: Kern>(
    isa: Isa,
    lanes: usize,
    k: &K,
    jobs: &[RunJob],
    idx: &[usize],
) -> Vec<LaneResult> {
    let small = k.outputs() <= 4;
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2Fma => {
            // SAFETY: `Isa::Avx2Fma` is only chosen when the CPU reports AVX2 and FMA
            // (`Isa::detect`, `BatchedBackend::with_isa`).
            unsafe {
                match (lanes, small) {
                    (8, true) => run_block_avx2::<K, 8, 4>(k, jobs, idx),
                    (8, false) => run_block_avx2::<K, 8, 8>(k, jobs, idx),
                    (_, true) => run_block_avx2::<K, 4, 4>(k, jobs, idx),
                    (_, false) => run_block_avx2::<K, 4, 8>(k, jobs, idx),
                }
            }
        }
        _ => match (lanes, small) {
            (8, true) => run_block::<K, Portable, 8, 4>(k, jobs, idx),
            (8, false) => run_block::<K, Portable, 8, 8>(k, jobs, idx),
            (_, true) => run_block::<K, Portable, 4, 4>(k, jobs, idx),
            (_, false) => run_block::<K, Portable, 4, 8>(k, jobs, idx),
        },
    }
}

// ---------------------------------------------------------------------------------------------
// The backend.

/// Which kernel a group of runs gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelChoice {
    /// Modal where its transform is well conditioned ([`kernel_report`]), else dense.
    Auto,
    /// Always the dense kernel.
    Dense,
}

enum GroupKernel {
    Modal(Modal),
    Dense(Dense),
}

/// The batched CPU f64 backend.
#[derive(Clone)]
pub struct BatchedBackend {
    pool: Option<Arc<rayon::ThreadPool>>,
    lanes: usize,
    isa: Isa,
    kernel: KernelChoice,
}

impl std::fmt::Debug for BatchedBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe())
    }
}

impl Default for BatchedBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl BatchedBackend {
    /// The fastest kernel this CPU has, on rayon's global pool.
    pub fn new() -> Self {
        Self {
            pool: None,
            lanes: 4,
            isa: Isa::detect(),
            kernel: KernelChoice::Auto,
        }
    }

    /// Runs on a pool of its own with `threads` threads.
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .ok()
            .map(Arc::new);
        self
    }

    /// Runs per block: 4 or 8 (results do not depend on it).
    pub fn with_lanes(mut self, lanes: usize) -> Self {
        assert!(
            lanes == 4 || lanes == 8,
            "lanes must be 4 or 8, not {lanes}"
        );
        self.lanes = lanes;
        self
    }

    /// Uses `isa` if this CPU has it (the portable kernel always exists).
    pub fn with_isa(mut self, isa: Isa) -> Self {
        if isa == Isa::Portable || Isa::detect() == isa {
            self.isa = isa;
        }
        self
    }

    /// Chooses the kernel (the dense one exists for every system).
    pub fn with_kernel(mut self, kernel: KernelChoice) -> Self {
        self.kernel = kernel;
        self
    }

    fn threads(&self) -> usize {
        match &self.pool {
            Some(p) => p.current_num_threads(),
            None => rayon::current_num_threads(),
        }
    }

    fn run_all(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        for j in jobs {
            assert_eq!(
                j.system.n_inputs(),
                4,
                "the batched engine takes the four wheelset inputs"
            );
        }
        let groups = group_by_system(jobs);
        let kernels: Vec<GroupKernel> = groups
            .par_iter()
            .map(|g| {
                let sys = &jobs[g[0]].system;
                if self.kernel == KernelChoice::Auto {
                    if let Ok((m, ..)) = modal_transform(sys) {
                        return GroupKernel::Modal(m);
                    }
                }
                GroupKernel::Dense(Dense::new(sys))
            })
            .collect();
        let blocks: Vec<(usize, &[usize])> = groups
            .iter()
            .enumerate()
            .flat_map(|(gi, g)| g.chunks(self.lanes).map(move |c| (gi, c)))
            .collect();
        let results: Vec<Vec<LaneResult>> = blocks
            .par_iter()
            .map(|&(gi, idx)| match &kernels[gi] {
                GroupKernel::Modal(m) => dispatch(self.isa, self.lanes, m, jobs, idx),
                GroupKernel::Dense(d) => dispatch(self.isa, self.lanes, d, jobs, idx),
            })
            .collect();
        let mut out: Vec<Option<RunOutput>> = vec![None; jobs.len()];
        let mut first_err: Option<(usize, EngineError)> = None;
        for (run, r) in results.into_iter().flatten() {
            match r {
                Ok(o) => out[run] = Some(o),
                Err(e) => {
                    if first_err.as_ref().is_none_or(|(i, _)| run < *i) {
                        first_err = Some((run, e));
                    }
                }
            }
        }
        if let Some((_, e)) = first_err {
            return Err(e);
        }
        Ok(out.into_iter().map(|o| o.expect("every job ran")).collect())
    }
}

/// Job indices grouped by system (the same `Arc` or equal matrices and step), in job order.
fn group_by_system(jobs: &[RunJob]) -> Vec<Vec<usize>> {
    let same = |a: &DiscreteSystem, b: &DiscreteSystem| {
        a.dt_s == b.dt_s && a.phi == b.phi && a.gamma == b.gamma && a.c == b.c && a.d == b.d
    };
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut by_ptr: HashMap<*const DiscreteSystem, usize> = HashMap::new();
    for (i, j) in jobs.iter().enumerate() {
        let ptr = Arc::as_ptr(&j.system);
        let g = match by_ptr.get(&ptr) {
            Some(&g) => g,
            None => {
                let g = groups
                    .iter()
                    .position(|g| same(&jobs[g[0]].system, &j.system))
                    .unwrap_or_else(|| {
                        groups.push(Vec::new());
                        groups.len() - 1
                    });
                by_ptr.insert(ptr, g);
                g
            }
        };
        groups[g].push(i);
    }
    groups
}

impl Backend for BatchedBackend {
    fn describe(&self) -> String {
        let kernel = match self.kernel {
            KernelChoice::Auto => "modal, dense where ill-conditioned",
            KernelChoice::Dense => "dense",
        };
        format!(
            "CPU f64 batched engine ({kernel}, {}, {} runs per block, {} threads)",
            self.isa.label(),
            self.lanes,
            self.threads()
        )
    }

    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        match &self.pool {
            Some(p) => p.install(|| self.run_all(jobs)),
            None => self.run_all(jobs),
        }
    }
}
