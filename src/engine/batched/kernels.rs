//! The stepping kernels of the batched engine and the choice between them.
//!
//! Owns: the real modal transform of Φ and its conditioning check ([`kernel_report`]), the
//! `Modal` (2×2 blocks) and `Dense` kernels for W = 2m input entries, their per-lane layout for
//! blocks of several systems ([`Coef`], [`Shape`]), and their output accumulation. A kernel
//! steps the lanes of one block by one sample; it must not know about runs, grids or the track
//! (the block loop does).

use super::simd::Simd;
use crate::engine::DiscreteSystem;

/// Largest accepted condition number of the (balanced, unit-column) modal matrix.
pub const MODAL_KAPPA_MAX: f64 = 1e5;
/// Largest accepted relative residual ‖ΦW − WΛ‖ / (‖Φ‖‖W‖) of the modal transform.
pub const MODAL_RESIDUAL_MAX: f64 = 1e-12;
/// Largest accepted modal sensitivity max_k ε‖Φ‖ cond(μ_k) / |1 − |μ_k||: the relative response
/// error that eigenvalue rounding can cause in the most lightly damped mode. Measured against
/// the reference it overestimates ~5×: 6e-11 → ~1e-11 (healthy systems), 9e-9 → 1.3e-9 (all
/// primary dampers at 0, which therefore runs dense).
pub const MODAL_SENSITIVITY_MAX: f64 = 1e-9;

/// Which kernel steps a system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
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
///
/// Panics unless the system has 4, 6 or 8 inputs.
pub fn kernel_report(sys: &DiscreteSystem) -> KernelReport {
    let found = match sys.n_inputs() {
        4 => modal_transform::<8>(sys).map(|(_, a, b, c)| (a, b, c)),
        6 => modal_transform::<12>(sys).map(|(_, a, b, c)| (a, b, c)),
        8 => modal_transform::<16>(sys).map(|(_, a, b, c)| (a, b, c)),
        m => panic!("the batched engine takes 4, 6 or 8 track inputs, not {m}"),
    };
    match found {
        Ok((kappa, residual, sensitivity)) => KernelReport {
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

/// A kernel coefficient: one value for every lane (`f64`, a block of one system, broadcast) or
/// one per lane (`[f64; L]`, a block of several systems of one shape, loaded). Both give a lane
/// the same multiply-adds on the same value, so a run's arithmetic does not depend on whether
/// its block mates share its system.
pub(super) trait Coef: Copy + Send + Sync {
    /// The coefficient of lanes `off..off + 4` as a vector.
    fn v<A: Simd>(&self, simd: A, off: usize) -> A::V;
    /// The coefficient of lane `lane`.
    fn lane(&self, lane: usize) -> f64;
}

impl Coef for f64 {
    #[inline(always)]
    fn v<A: Simd>(&self, simd: A, _off: usize) -> A::V {
        simd.splat(*self)
    }
    #[inline(always)]
    fn lane(&self, _lane: usize) -> f64 {
        *self
    }
}

impl<const L: usize> Coef for [f64; L] {
    #[inline(always)]
    fn v<A: Simd>(&self, simd: A, off: usize) -> A::V {
        simd.load(&self[off..])
    }
    #[inline(always)]
    fn lane(&self, lane: usize) -> f64 {
        self[lane]
    }
}

/// Per-lane coefficients of `L` kernels of one shape: entry `i` of lane `l` is `get(l, i)`.
fn interleave<const L: usize>(len: usize, get: impl Fn(usize, usize) -> f64) -> Vec<[f64; L]> {
    (0..len)
        .map(|i| std::array::from_fn(|l| get(l, i)))
        .collect()
}

/// The same, for rows of `R` coefficients.
fn interleave_rows<const L: usize, const R: usize>(
    len: usize,
    get: impl Fn(usize, usize) -> [f64; R],
) -> Vec<[[f64; L]; R]> {
    (0..len)
        .map(|i| {
            let rows: [[f64; R]; L] = std::array::from_fn(|l| get(l, i));
            std::array::from_fn(|k| std::array::from_fn(|l| rows[l][k]))
        })
        .collect()
}

/// The system in real modal coordinates z (x̃ = W z): z ← blockdiag(B_b) z + Ĝ w, y = Ĉ z + D̃ w,
/// with W = 2m input entries; coefficients `E` ([`Coef`]).
pub(super) struct Modal<const W: usize, E = f64> {
    /// Physical states n; modal states 2·nb ≥ n (one zero state pads an odd count).
    n: usize,
    nb: usize,
    p: usize,
    /// Per 2×2 block: [b00, b01, b10, b11].
    blk: Vec<[E; 4]>,
    /// Ĝ rows (2nb × W).
    g: Vec<[E; W]>,
    /// Ĉ transposed, per output group of P: [group][state][row].
    ct: Vec<E>,
    /// D̃ rows, padded to whole output groups.
    d: Vec<[E; W]>,
    /// W (n × n, row-major) for the divergence guard.
    w: Vec<E>,
}

/// The dense system, states padded to a multiple of 4; coefficients `E` ([`Coef`]).
pub(super) struct Dense<const W: usize, E = f64> {
    n: usize,
    n4: usize,
    p: usize,
    /// Φ (n4 × n4, row-major).
    phi: Vec<E>,
    /// Γ rows (n4 × W).
    gamma: Vec<[E; W]>,
    /// C̃ transposed, per output group of P: [group][state][row].
    ct: Vec<E>,
    d: Vec<[E; W]>,
}

/// What decides whether kernels can share a block (per-lane coefficients): the same kernel
/// kind, input width, states, outputs and step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) struct Shape {
    pub kind: KernelKind,
    pub w: usize,
    pub n: usize,
    pub p: usize,
    pub dt_bits: u64,
}

impl<const W: usize> Modal<W> {
    pub(super) fn shape(&self, dt_s: f64) -> Shape {
        Shape {
            kind: KernelKind::Modal,
            w: W,
            n: self.n,
            p: self.p,
            dt_bits: dt_s.to_bits(),
        }
    }

    /// The kernel of L lanes, lane l stepping `ks[l]` (all of one [`Shape`]).
    pub(super) fn lanes<const L: usize>(ks: &[&Self; L]) -> Modal<W, [f64; L]> {
        let k0 = ks[0];
        for k in ks {
            assert!(
                k.n == k0.n && k.nb == k0.nb && k.p == k0.p,
                "lanes of one shape"
            );
        }
        Modal {
            n: k0.n,
            nb: k0.nb,
            p: k0.p,
            blk: interleave_rows(k0.blk.len(), |l, i| ks[l].blk[i]),
            g: interleave_rows(k0.g.len(), |l, i| ks[l].g[i]),
            ct: interleave(k0.ct.len(), |l, i| ks[l].ct[i]),
            d: interleave_rows(k0.d.len(), |l, i| ks[l].d[i]),
            w: interleave(k0.w.len(), |l, i| ks[l].w[i]),
        }
    }
}

impl<const W: usize> Dense<W> {
    pub(super) fn shape(&self, dt_s: f64) -> Shape {
        Shape {
            kind: KernelKind::Dense,
            w: W,
            n: self.n,
            p: self.p,
            dt_bits: dt_s.to_bits(),
        }
    }

    /// The kernel of L lanes, lane l stepping `ks[l]` (all of one [`Shape`]).
    pub(super) fn lanes<const L: usize>(ks: &[&Self; L]) -> Dense<W, [f64; L]> {
        let k0 = ks[0];
        for k in ks {
            assert!(k.n == k0.n && k.p == k0.p, "lanes of one shape");
        }
        Dense {
            n: k0.n,
            n4: k0.n4,
            p: k0.p,
            phi: interleave(k0.phi.len(), |l, i| ks[l].phi[i]),
            gamma: interleave_rows(k0.gamma.len(), |l, i| ks[l].gamma[i]),
            ct: interleave(k0.ct.len(), |l, i| ks[l].ct[i]),
            d: interleave_rows(k0.d.len(), |l, i| ks[l].d[i]),
        }
    }
}

type ModalFailure = (String, f64, f64, f64);

/// The modal transform of Φ, or why it is refused; with its conditioning and residual. `W` is
/// the system's input width 2m.
pub(super) fn modal_transform<const W: usize>(
    sys: &DiscreteSystem,
) -> Result<(Modal<W>, f64, f64, f64), ModalFailure> {
    assert_eq!(2 * sys.n_inputs(), W, "input width");
    let n = sys.n_states();
    let fail = |why: String| Err((why, f64::INFINITY, f64::INFINITY, f64::INFINITY));
    let dec = match super::super::modal::decompose(&sys.phi) {
        Ok(d) => d,
        Err(why) => return fail(why.to_string()),
    };
    let (kappa, residual) = (dec.kappa, dec.residual);
    let blk = dec.blocks;
    let nb = blk.len();
    // Rounding moves an eigenvalue by ~ε‖Φ‖·cond(μ); a mode's response changes by that over
    // its distance 1 − |μ| from the unit circle. The dense kernel uses Φ's own entries instead.
    let mut sensitivity = 0.0f64;
    let mut c0 = 0;
    for b in &blk {
        let mags = if c0 < 2 * dec.n_pairs {
            [(b[0] * b[0] + b[1] * b[1]).sqrt(); 2]
        } else {
            [b[0].abs(), b[3].abs()]
        };
        for m in mags {
            if c0 >= n {
                break;
            }
            let gap = (1.0 - m).abs();
            sensitivity = sensitivity.max(f64::EPSILON * dec.scale * dec.cond[c0] / gap);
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
    let (w, winv) = (dec.w, dec.winv);
    let gh = &winv * &sys.gamma;
    let ch = &sys.c * &w;
    let ns = 2 * nb;
    let mut g = vec![[0.0; W]; ns];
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
fn output_groups<const W: usize>(
    p: usize,
    ns: usize,
    c: impl Fn(usize, usize) -> f64,
    sys: &DiscreteSystem,
) -> (Vec<f64>, Vec<[f64; W]>) {
    let pg = group_rows(p);
    let p_pad = p.div_ceil(pg) * pg;
    let mut ct = vec![0.0; p_pad * ns];
    let mut d = vec![[0.0; W]; p_pad];
    for q in 0..p {
        let (gi, r) = (q / pg, q % pg);
        for s in 0..ns {
            ct[gi * ns * pg + s * pg + r] = c(q, s);
        }
        for k in 0..W {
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

impl<const W: usize> Dense<W> {
    pub(super) fn new(sys: &DiscreteSystem) -> Self {
        assert_eq!(2 * sys.n_inputs(), W, "input width");
        let n = sys.n_states();
        let n4 = n.div_ceil(4) * 4;
        let mut phi = vec![0.0; n4 * n4];
        let mut gamma = vec![[0.0; W]; n4];
        for i in 0..n {
            for j in 0..n {
                phi[i * n4 + j] = sys.phi[(i, j)];
            }
            for k in 0..W {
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

/// A stepping kernel over L lanes (L/4 vectors) with W input entries: `step` advances one
/// sample and, if `Y`, adds the masked squares of y_n to `acc` (and the products y_i·y_j to its
/// tail where it has one, see `outputs_into`), and writes y_n to `y` where it is not empty
/// (the band filters' input); `physical` recovers a lane's x̃ for the divergence guard.
pub(super) trait Kern<const W: usize>: Sync {
    fn state_len(&self) -> usize;
    fn outputs(&self) -> usize;
    /// `simd`: the instruction set's token.
    // The step's slices, passed apart as the kernels' hot loop uses them.
    #[allow(clippy::too_many_arguments)]
    fn step<A: Simd, const L: usize, const P: usize, const Y: bool>(
        &self,
        simd: A,
        z: &mut [[f64; L]],
        scratch: &mut [[f64; L]],
        w: &[[f64; L]; W],
        mask: &[f64; L],
        acc: &mut [[f64; L]],
        y: &mut [[f64; L]],
    );
    fn physical<const L: usize>(&self, z: &[[f64; L]], lane: usize) -> Vec<f64>;
}

/// The input vectors of lanes v..v+4.
#[inline(always)]
fn input_vectors<A: Simd, const L: usize, const W: usize>(
    simd: A,
    w: &[[f64; L]; W],
    v: usize,
) -> [A::V; W] {
    let mut wv = [simd.splat(0.0); W];
    for (wk, src) in wv.iter_mut().zip(w) {
        *wk = simd.load(&src[v..]);
    }
    wv
}

/// Most outputs a system may have when the window covariance is accumulated (the products are
/// formed from one register array of every output).
pub const MAX_COVARIANCE_OUTPUTS: usize = 32;

/// Adds the masked squares of the outputs y = C z + D̃ w (C transposed per group) to
/// `acc[..groups·P]`, and, when `acc` is longer, the masked products y_i·y_j (i < j < p, packed
/// row by row) to the rest: the same multiply-add as a square, so each lane's diagonal is what
/// it is without the products. Where `yout` is not empty, y is also stored there (p rows).
// The step's slices, passed apart as the kernels' hot loop uses them.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn outputs_into<A: Simd, E: Coef, const L: usize, const P: usize, const W: usize>(
    simd: A,
    ct: &[E],
    d: &[[E; W]],
    p: usize,
    z: &[[f64; L]],
    w: &[[f64; L]; W],
    mask: &[f64; L],
    acc: &mut [[f64; L]],
    yout: &mut [[f64; L]],
) {
    let ns = z.len();
    let keep = !yout.is_empty();
    let p_pad = d.len() / P * P;
    let (diag, cross) = acc.split_at_mut(p_pad);
    let products = !cross.is_empty();
    for v in (0..L).step_by(4) {
        let wv = input_vectors::<A, L, W>(simd, w, v);
        let m = simd.load(&mask[v..]);
        let mut all = [simd.splat(0.0); MAX_COVARIANCE_OUTPUTS];
        for (gi, (dg, accg)) in d.chunks_exact(P).zip(diag.chunks_exact_mut(P)).enumerate() {
            let cg = &ct[gi * ns * P..(gi + 1) * ns * P];
            let mut y = [simd.splat(0.0); P];
            for (yr, dr) in y.iter_mut().zip(dg) {
                *yr = simd.vmul(dr[0].v(simd, v), wv[0]);
            }
            for (k, wk) in wv.iter().enumerate().skip(1) {
                for (r, yr) in y.iter_mut().enumerate() {
                    *yr = simd.vfma(dg[r][k].v(simd, v), *wk, *yr);
                }
            }
            for (zs, cs) in z.iter().zip(cg.chunks_exact(P)) {
                let zv = simd.load(&zs[v..]);
                for (r, yr) in y.iter_mut().enumerate() {
                    *yr = simd.vfma(cs[r].v(simd, v), zv, *yr);
                }
            }
            for (yr, ar) in y.iter().zip(accg.iter_mut()) {
                let old = simd.load(&ar[v..]);
                simd.store(simd.vfma(simd.vmul(*yr, m), *yr, old), &mut ar[v..]);
            }
            if products {
                for (r, yr) in y.iter().enumerate() {
                    if gi * P + r < p {
                        all[gi * P + r] = *yr;
                    }
                }
            }
            if keep {
                for (r, yr) in y.iter().enumerate() {
                    if gi * P + r < p {
                        simd.store(*yr, &mut yout[gi * P + r][v..]);
                    }
                }
            }
        }
        if products {
            let mut k = 0;
            for i in 0..p {
                let yi = simd.vmul(all[i], m);
                for yj in &all[i + 1..p] {
                    let ar = &mut cross[k];
                    let old = simd.load(&ar[v..]);
                    simd.store(simd.vfma(yi, *yj, old), &mut ar[v..]);
                    k += 1;
                }
            }
        }
    }
}

impl<const W: usize, E: Coef> Kern<W> for Modal<W, E> {
    fn state_len(&self) -> usize {
        2 * self.nb
    }
    fn outputs(&self) -> usize {
        self.p
    }

    #[inline(always)]
    fn step<A: Simd, const L: usize, const P: usize, const Y: bool>(
        &self,
        simd: A,
        z: &mut [[f64; L]],
        _scratch: &mut [[f64; L]],
        w: &[[f64; L]; W],
        mask: &[f64; L],
        acc: &mut [[f64; L]],
        y: &mut [[f64; L]],
    ) {
        if Y {
            outputs_into::<A, E, L, P, W>(simd, &self.ct, &self.d, self.p, z, w, mask, acc, y);
        }
        for v in (0..L).step_by(4) {
            let wv = input_vectors::<A, L, W>(simd, w, v);
            for ((zb, b), gb) in z
                .chunks_exact_mut(2)
                .zip(&self.blk)
                .zip(self.g.chunks_exact(2))
            {
                let z0 = simd.load(&zb[0][v..]);
                let z1 = simd.load(&zb[1][v..]);
                let mut a0 = simd.vfma(b[1].v(simd, v), z1, simd.vmul(b[0].v(simd, v), z0));
                let mut a1 = simd.vfma(b[3].v(simd, v), z1, simd.vmul(b[2].v(simd, v), z0));
                for (k, wk) in wv.iter().enumerate() {
                    a0 = simd.vfma(gb[0][k].v(simd, v), *wk, a0);
                    a1 = simd.vfma(gb[1][k].v(simd, v), *wk, a1);
                }
                simd.store(a0, &mut zb[0][v..]);
                simd.store(a1, &mut zb[1][v..]);
            }
        }
    }

    fn physical<const L: usize>(&self, z: &[[f64; L]], lane: usize) -> Vec<f64> {
        (0..self.n)
            .map(|i| {
                (0..self.n)
                    .map(|j| self.w[i * self.n + j].lane(lane) * z[j][lane])
                    .sum()
            })
            .collect()
    }
}

impl<const W: usize, E: Coef> Kern<W> for Dense<W, E> {
    fn state_len(&self) -> usize {
        self.n4
    }
    fn outputs(&self) -> usize {
        self.p
    }

    #[inline(always)]
    fn step<A: Simd, const L: usize, const P: usize, const Y: bool>(
        &self,
        simd: A,
        z: &mut [[f64; L]],
        scratch: &mut [[f64; L]],
        w: &[[f64; L]; W],
        mask: &[f64; L],
        acc: &mut [[f64; L]],
        y: &mut [[f64; L]],
    ) {
        if Y {
            outputs_into::<A, E, L, P, W>(simd, &self.ct, &self.d, self.p, z, w, mask, acc, y);
        }
        let n4 = self.n4;
        for v in (0..L).step_by(4) {
            let wv = input_vectors::<A, L, W>(simd, w, v);
            for (i4, out) in scratch.chunks_exact_mut(4).enumerate() {
                let gr = &self.gamma[4 * i4..4 * i4 + 4];
                let mut a = [simd.splat(0.0); 4];
                for (ar, g) in a.iter_mut().zip(gr) {
                    *ar = simd.vmul(g[0].v(simd, v), wv[0]);
                }
                for (k, wk) in wv.iter().enumerate().skip(1) {
                    for (r, ar) in a.iter_mut().enumerate() {
                        *ar = simd.vfma(gr[r][k].v(simd, v), *wk, *ar);
                    }
                }
                let rows = &self.phi[4 * i4 * n4..(4 * i4 + 4) * n4];
                for (j, zj) in z.iter().enumerate() {
                    let zv = simd.load(&zj[v..]);
                    for (r, ar) in a.iter_mut().enumerate() {
                        *ar = simd.vfma(rows[r * n4 + j].v(simd, v), zv, *ar);
                    }
                }
                for (o, ar) in out.iter_mut().zip(a) {
                    simd.store(ar, &mut o[v..]);
                }
            }
        }
        z.copy_from_slice(scratch);
    }

    fn physical<const L: usize>(&self, z: &[[f64; L]], lane: usize) -> Vec<f64> {
        (0..self.n).map(|i| z[i][lane]).collect()
    }
}
