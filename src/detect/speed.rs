//! Speed conditioning: one common linear slope of every ln RMS column on speed, fitted within
//! vehicles on training rows, so that a section run faster or slower than its vehicle's history
//! is compared at one reference speed.
//!
//! A feature's ln RMS rises with speed (the track's wavelengths move up the vehicle's response):
//! over a duty cycle of 80–140 km/h that drift is many times a fault's signature. The slope of
//! column q is the pooled within-vehicle least-squares slope over the healthy rows given,
//!
//!   β_q = Σ_g Σ_{r∈g} (x_rq − x̄_gq)(v_r − v̄_g) / Σ_g Σ_{r∈g} (v_r − v̄_g)²,
//!
//! (g a vehicle, or a vehicle and direction where the table runs both ways), so vehicles'
//! tolerances and sensor gains do not enter it; a row is then scored as x_rq − β_q (v_r − v_ref)
//! with v_ref the mean speed of those rows. The per-vehicle baseline of conditioned rows is the
//! within-vehicle regression on speed: (x_r − x̄_b) − β (v_r − v̄_b). Fitted on the training side
//! of each replicate, applied to both sides; `detect` applies the slope detector.json stores.
//!
//! Must not: print or write files.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Whether the analysis conditions features on speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedConditioning {
    /// Features as measured (a slope of 0).
    None,
    /// One pooled within-vehicle linear slope per column, fitted on training healthy rows.
    #[default]
    Linear,
}

/// Within-vehicle speed variance (km/h)² per row below which no slope is fitted (the speeds do
/// not vary: a slope would be noise over nothing).
const MIN_SPEED_VARIANCE: f64 = 1e-6;

/// The fitted slope of every column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedSlope {
    /// The speed rows are referred to (km/h): the mean of the fitting rows'.
    pub reference_kmh: f64,
    /// d ln RMS / d speed per column (per km/h), in column order.
    pub per_kmh: Vec<f64>,
}

impl SpeedSlope {
    /// No conditioning for `p` columns.
    pub fn zero(p: usize) -> SpeedSlope {
        SpeedSlope {
            reference_kmh: 0.0,
            per_kmh: vec![0.0; p],
        }
    }

    /// Whether it changes anything.
    pub fn is_zero(&self) -> bool {
        self.per_kmh.iter().all(|&b| b == 0.0)
    }

    /// The pooled within-group slope over `rows` (row ids into the flat `x`, `p` values per row;
    /// repeats count as often as they appear) grouped by `group`; zero where the speeds do not
    /// vary within the groups.
    pub fn fit(x: &[f64], p: usize, speed: &[f64], group: &[u32], rows: &[usize]) -> SpeedSlope {
        if rows.is_empty() {
            return SpeedSlope::zero(p);
        }
        // Per group: Σ v, Σ x_q, n (means first, then the centred cross-products: stable).
        let mut sums: BTreeMap<u32, (f64, Vec<f64>, usize)> = BTreeMap::new();
        for &r in rows {
            let e = sums
                .entry(group[r])
                .or_insert_with(|| (0.0, vec![0.0; p], 0));
            e.0 += speed[r];
            for (s, v) in e.1.iter_mut().zip(&x[r * p..(r + 1) * p]) {
                *s += v;
            }
            e.2 += 1;
        }
        let means: BTreeMap<u32, (f64, Vec<f64>)> = sums
            .into_iter()
            .map(|(g, (sv, sx, n))| {
                let n = n as f64;
                (g, (sv / n, sx.iter().map(|s| s / n).collect()))
            })
            .collect();
        let mut svv = 0.0;
        let mut sxv = vec![0.0; p];
        for &r in rows {
            let (mv, mx) = &means[&group[r]];
            let dv = speed[r] - mv;
            svv += dv * dv;
            for ((s, v), m) in sxv.iter_mut().zip(&x[r * p..(r + 1) * p]).zip(mx) {
                *s += (v - m) * dv;
            }
        }
        let reference_kmh = rows.iter().map(|&r| speed[r]).sum::<f64>() / rows.len() as f64;
        if svv <= MIN_SPEED_VARIANCE * rows.len() as f64 {
            return SpeedSlope {
                reference_kmh,
                per_kmh: vec![0.0; p],
            };
        }
        SpeedSlope {
            reference_kmh,
            per_kmh: sxv.iter().map(|s| s / svv).collect(),
        }
    }

    /// `x` (`p` = [`Self::per_kmh`]'s length values per row) referred to the reference speed:
    /// x_rq − β_q (v_r − v_ref).
    pub fn apply(&self, x: &[f64], speed: &[f64]) -> Vec<f64> {
        let p = self.per_kmh.len();
        let mut out = x.to_vec();
        if self.is_zero() {
            return out;
        }
        for (row, &v) in out.chunks_exact_mut(p).zip(speed) {
            let dv = v - self.reference_kmh;
            for (a, b) in row.iter_mut().zip(&self.per_kmh) {
                *a -= b * dv;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two groups with their own offsets, one common slope and an exactly orthogonal residual:
    /// the pooled within-group slope is the common one, whatever the offsets (a between-group
    /// regression would be pulled by them).
    #[test]
    fn pooled_within_group_slope_ignores_group_offsets() {
        let speed = [100.0, 120.0, 140.0, 90.0, 110.0, 160.0];
        let group = [0, 0, 0, 1, 1, 1];
        let (beta, offset) = ([0.004, -0.002], [[1.0, -3.0], [0.2, 5.0]]);
        // Residual ±e on the ends of group 0, orthogonal to its centred speed only on the
        // middle row: put it there (the middle row's centred speed is 0).
        let mut x = Vec::new();
        for r in 0..6 {
            let g = group[r] as usize;
            let e = if r == 1 { 0.01 } else { 0.0 };
            for q in 0..2 {
                x.push(offset[g][q] + beta[q] * speed[r] + e);
            }
        }
        let rows: Vec<usize> = (0..6).collect();
        let s = SpeedSlope::fit(&x, 2, &speed, &group, &rows);
        for q in 0..2 {
            assert!((s.per_kmh[q] - beta[q]).abs() < 1e-13, "{:?}", s.per_kmh);
        }
        assert!((s.reference_kmh - 120.0).abs() < 1e-12);
        // Conditioned, every row of a group is its offset plus β v_ref (plus the residual).
        let a = s.apply(&x, &speed);
        for r in 0..6 {
            let g = group[r] as usize;
            let e = if r == 1 { 0.01 } else { 0.0 };
            for q in 0..2 {
                let want = offset[g][q] + beta[q] * 120.0 + e;
                assert!((a[r * 2 + q] - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn constant_speed_gives_no_slope() {
        let x = [0.1, 0.3, 0.2];
        let s = SpeedSlope::fit(&x, 1, &[137.0; 3], &[0, 0, 1], &[0, 1, 2]);
        assert!(s.is_zero());
        assert_eq!(s.apply(&x, &[137.0; 3]), x.to_vec());
    }
}
