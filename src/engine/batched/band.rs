//! The band filters of a block: per band set, each point's filter states in every lane and the
//! window sums of the band-passed points' pairwise products.
//!
//! Owns the vector form of [`crate::engine::band::Sos::step`] (scipy's direct form II
//! transposed, one multiply-add per product: the same operations on every lane, so a run's
//! band sums do not depend on its block mates) and the masked accumulation. Must not choose
//! kernels or know windows: the block hands it each sample's outputs and mask, and takes a
//! lane's sums at a window's end.

use super::simd::Simd;
use crate::engine::band::BandSet;

/// One band set over L lanes.
struct SetBank<const L: usize> {
    /// Per section: b₀, b₁, b₂, −a₁, −a₂.
    coef: [[f64; 5]; 2],
    points: Vec<usize>,
    /// Per point: the two sections' two states, per lane.
    state: Vec<[[f64; L]; 4]>,
    /// The masked sums of z_i·z_j, packed over the set's points.
    acc: Vec<[f64; L]>,
}

/// Every band set of a block.
pub(super) struct BandBank<const L: usize> {
    sets: Vec<SetBank<L>>,
}

/// Most points a band set may hold (the block keeps one register array of them).
pub const MAX_BAND_POINTS: usize = 16;

impl<const L: usize> BandBank<L> {
    /// Filters for `bands` at step `dt_s`, states zero.
    pub fn new(bands: &[BandSet], dt_s: f64) -> Self {
        let sets = bands
            .iter()
            .map(|b| {
                assert!(b.points.len() <= MAX_BAND_POINTS, "checked by the backend");
                let sos = b.sos(dt_s);
                SetBank {
                    coef: sos
                        .sections
                        .map(|s| [s.b[0], s.b[1], s.b[2], -s.a[0], -s.a[1]]),
                    points: b.points.clone(),
                    state: vec![[[0.0; L]; 4]; b.points.len()],
                    acc: vec![[0.0; L]; crate::engine::pair_count(b.points.len())],
                }
            })
            .collect();
        Self { sets }
    }

    pub fn is_empty(&self) -> bool {
        self.sets.is_empty()
    }

    /// One sample: the outputs `y[point]` of every lane through each set's filters, and the
    /// products of the filtered points, times the lane's mask, added to the sums.
    #[inline(always)]
    pub fn step<A: Simd>(&mut self, simd: A, y: &[[f64; L]], mask: &[f64; L]) {
        for set in &mut self.sets {
            let c = set.coef.map(|s| s.map(|x| simd.splat(x)));
            for v in (0..L).step_by(4) {
                let m = simd.load(&mask[v..]);
                let mut z = [simd.splat(0.0); MAX_BAND_POINTS];
                for ((zq, &q), st) in z.iter_mut().zip(&set.points).zip(&mut set.state) {
                    let mut x = simd.load(&y[q][v..]);
                    for (sec, s) in c.iter().zip(st.chunks_exact_mut(2)) {
                        let s0 = simd.load(&s[0][v..]);
                        let s1 = simd.load(&s[1][v..]);
                        let out = simd.vfma(sec[0], x, s0);
                        simd.store(
                            simd.vfma(sec[1], x, simd.vfma(sec[3], out, s1)),
                            &mut s[0][v..],
                        );
                        simd.store(simd.vfma(sec[2], x, simd.vmul(sec[4], out)), &mut s[1][v..]);
                        x = out;
                    }
                    *zq = x;
                }
                let n = set.points.len();
                let mut k = 0;
                for i in 0..n {
                    let zi = simd.vmul(z[i], m);
                    for zj in &z[i..n] {
                        let ar = &mut set.acc[k];
                        let old = simd.load(&ar[v..]);
                        simd.store(simd.vfma(zi, *zj, old), &mut ar[v..]);
                        k += 1;
                    }
                }
            }
        }
    }

    /// Lane `lane`'s sums of every set (packed pairs), which are then zeroed.
    pub fn take(&mut self, lane: usize) -> Vec<Vec<f64>> {
        self.sets
            .iter_mut()
            .map(|s| {
                s.acc
                    .iter_mut()
                    .map(|a| std::mem::replace(&mut a[lane], 0.0))
                    .collect()
            })
            .collect()
    }
}
