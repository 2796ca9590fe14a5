//! Pd against loss: the monotone fits the smallest detectable loss is read from.
//!
//! Observations are (loss, Pd, weight): a tested level is one observation weighted by its rows,
//! a run with a drawn loss one of weight 1 and value 0 or 1, the healthy rows one at loss 0 (the
//! false-alarm rate). Two fits:
//! * [`probit_fit`] — the reported curve: Pd(r) = Φ(a + b·r) with b ≥ 0, by binomial maximum
//!   likelihood. A detector whose score shifts in proportion to the loss, with the healthy spread,
//!   has exactly this curve.
//! * [`isotonic_curve`] — its check, free of any shape: the weighted pool-adjacent-violators fit
//!   after pooling tied losses (the two windows of one drawn run share its loss), so the fit does
//!   not depend on the order of tied rows.
//!
//! Must not: know detectors, tables or files.

use super::calibrate::{normal_cdf, normal_quantile};

/// Losses at which the fitted Pd curve is reported.
pub const CURVE_LOSSES: [f64; 20] = [
    0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85,
    0.9, 0.95, 1.0,
];

/// The finite observations with positive weight, tied losses pooled into one weighted
/// observation, in increasing loss.
fn pooled(obs: &[(f64, f64, f64)]) -> Vec<(f64, f64, f64)> {
    let mut o: Vec<(f64, f64, f64)> = obs
        .iter()
        .copied()
        .filter(|&(x, y, w)| x.is_finite() && y.is_finite() && w > 0.0)
        .collect();
    o.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64, f64)> = Vec::with_capacity(o.len());
    for (x, y, w) in o {
        match out.last_mut() {
            Some(last) if last.0 == x => {
                last.1 = (last.1 * last.2 + y * w) / (last.2 + w);
                last.2 += w;
            }
            _ => out.push((x, y, w)),
        }
    }
    out
}

/// The weighted pool-adjacent-violators fit (non-decreasing) of `y` with weights `w`, in order.
pub fn weighted_pav(y: &[f64], w: &[f64]) -> Vec<f64> {
    // Blocks: (weighted mean, total weight, values pooled).
    let mut blocks: Vec<(f64, f64, usize)> = Vec::new();
    for (&v, &wv) in y.iter().zip(w) {
        blocks.push((v, wv, 1));
        while blocks.len() > 1 {
            let (b, wb, nb) = blocks[blocks.len() - 1];
            let (a, wa, na) = blocks[blocks.len() - 2];
            if a <= b {
                break;
            }
            blocks.pop();
            let last = blocks.len() - 1;
            blocks[last] = ((a * wa + b * wb) / (wa + wb), wa + wb, na + nb);
        }
    }
    blocks
        .into_iter()
        .flat_map(|(v, _, n)| std::iter::repeat_n(v, n))
        .collect()
}

/// The isotonic Pd curve: [`weighted_pav`] on the tie-pooled observations, as knots: each block
/// of the fit holds its value from its first to its last loss, and the curve runs linearly
/// between blocks (so a flat top reached at 25 % stays reached there, and the curve does not jump
/// at a block's edge). Returns (loss, Pd), non-decreasing in both.
pub fn isotonic_curve(obs: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
    let o = pooled(obs);
    let y: Vec<f64> = o.iter().map(|t| t.1).collect();
    let w: Vec<f64> = o.iter().map(|t| t.2).collect();
    let fit = weighted_pav(&y, &w);
    let mut blocks: Vec<(f64, f64, f64)> = Vec::new(); // (first loss, last loss, value)
    for ((x, _, _), f) in o.iter().zip(fit) {
        match blocks.last_mut() {
            Some(b) if b.2 == f => b.1 = *x,
            _ => blocks.push((*x, *x, f)),
        }
    }
    let mut knots = Vec::with_capacity(2 * blocks.len());
    for (first, last, v) in blocks {
        knots.push((first, v));
        if last > first {
            knots.push((last, v));
        }
    }
    knots
}

/// The first loss at which a monotone curve reaches `target`, interpolating linearly between
/// its points; +∞ when it never does.
pub fn crossing(curve: &[(f64, f64)], target: f64) -> f64 {
    for k in 0..curve.len() {
        let (x1, y1) = curve[k];
        if y1 >= target {
            if k == 0 {
                return x1;
            }
            let (x0, y0) = curve[k - 1];
            if y1 <= y0 {
                return x0;
            }
            return x0 + (target - y0) / (y1 - y0) * (x1 - x0);
        }
    }
    f64::INFINITY
}

/// The curve at `x` by linear interpolation (NaN outside its range).
pub fn curve_at(curve: &[(f64, f64)], x: f64) -> f64 {
    let k = curve.partition_point(|p| p.0 < x);
    match (k.checked_sub(1).map(|j| curve[j]), curve.get(k)) {
        (_, Some(&(x1, y1))) if x1 == x => y1,
        (Some((x0, y0)), Some(&(x1, y1))) => y0 + (x - x0) / (x1 - x0) * (y1 - y0),
        _ => f64::NAN,
    }
}

/// A fitted probit curve Pd(r) = Φ(a + b·r), b ≥ 0, over losses up to `max_loss`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probit {
    pub a: f64,
    pub b: f64,
    /// The largest loss observed: the curve is not extrapolated beyond it.
    pub max_loss: f64,
    /// The data separate completely (Pd jumps from ~0 to ~1 between two observed losses): the
    /// likelihood has no maximum, the slope ran to [`MAX_SLOPE`], and only the bracket of the
    /// jump is known — read the crossing off the isotonic fit instead.
    pub separated: bool,
}

/// The steepest probit slope per unit loss fitted (Pd from 10 % to 90 % over 0.5 % of loss).
pub const MAX_SLOPE: f64 = 500.0;

impl Probit {
    /// Pd at loss `r` (NaN beyond the observed range).
    pub fn at(&self, r: f64) -> f64 {
        if r > self.max_loss + 1e-12 {
            f64::NAN
        } else {
            normal_cdf(self.a + self.b * r)
        }
    }

    /// The loss at which Pd reaches `target` (0 when it already does at no loss, +∞ when not
    /// within the observed range).
    pub fn crossing(&self, target: f64) -> f64 {
        let z = normal_quantile(target);
        if self.a >= z {
            return 0.0;
        }
        if self.b <= 0.0 {
            return f64::INFINITY;
        }
        let r = (z - self.a) / self.b;
        if r > self.max_loss + 1e-12 {
            f64::INFINITY
        } else {
            r
        }
    }
}

/// The binomial maximum-likelihood probit fit with b ≥ 0 (Fisher scoring), of observations
/// (loss, fraction, trials); `None` without two distinct losses.
pub fn probit_fit(obs: &[(f64, f64, f64)]) -> Option<Probit> {
    let o = pooled(obs);
    if o.len() < 2 {
        return None;
    }
    let max_loss = o.last().map_or(0.0, |t| t.0);
    // The log-likelihood at (a, b), leaving Φ(a + b x) of each observation in `cdf` (the next
    // step's score and information start from the accepted point's values).
    let loglik = |a: f64, b: f64, cdf: &mut Vec<f64>| -> f64 {
        cdf.clear();
        o.iter()
            .map(|&(x, y, w)| {
                let c = normal_cdf(a + b * x);
                cdf.push(c);
                let p = c.clamp(1e-300, 1.0 - 1e-16);
                w * (y * p.ln() + (1.0 - y) * (1.0 - p).ln())
            })
            .sum()
    };
    // Start from the pooled rate at b = 0.
    let (sy, sw) = o
        .iter()
        .fold((0.0, 0.0), |(s, n), t| (s + t.1 * t.2, n + t.2));
    let mut a = normal_quantile((sy / sw).clamp(1e-6, 1.0 - 1e-6));
    let mut b = 0.0;
    let (mut cdf, mut trial) = (Vec::with_capacity(o.len()), Vec::with_capacity(o.len()));
    let mut ll = loglik(a, b, &mut cdf);
    for _ in 0..200 {
        // Score and Fisher information of (a, b).
        let (mut ga, mut gb, mut iaa, mut iab, mut ibb) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&(x, y, w), &c) in o.iter().zip(&cdf) {
            let eta = a + b * x;
            let p = c.clamp(1e-12, 1.0 - 1e-12);
            let phi = (-0.5 * eta * eta).exp() / (2.0 * std::f64::consts::PI).sqrt();
            let phi = phi.max(1e-300);
            let s = w * (y - p) * phi / (p * (1.0 - p));
            let i = w * phi * phi / (p * (1.0 - p));
            ga += s;
            gb += s * x;
            iaa += i;
            iab += i * x;
            ibb += i * x * x;
        }
        let det = iaa * ibb - iab * iab;
        let (mut da, mut db) = if det > 1e-300 {
            ((ibb * ga - iab * gb) / det, (iaa * gb - iab * ga) / det)
        } else {
            (ga / iaa.max(1e-300), 0.0)
        };
        if b + db < 0.0 {
            // On the boundary b = 0: a alone.
            db = -b;
            da = ga / iaa.max(1e-300);
        }
        if b + db > MAX_SLOPE {
            return Some(Probit {
                a,
                b: MAX_SLOPE,
                max_loss,
                separated: true,
            });
        }
        // Step halving keeps every step an ascent.
        let mut step = 1.0;
        let mut improved = false;
        for _ in 0..40 {
            let (na, nb) = (a + step * da, (b + step * db).max(0.0));
            let nl = loglik(na, nb, &mut trial);
            if nl >= ll - 1e-12 {
                std::mem::swap(&mut cdf, &mut trial);
                let done = (na - a).abs() < 1e-10 && (nb - b).abs() < 1e-10;
                a = na;
                b = nb;
                ll = nl;
                improved = !done;
                break;
            }
            step *= 0.5;
        }
        if !improved {
            break;
        }
    }
    Some(Probit {
        a,
        b,
        max_loss,
        separated: b >= MAX_SLOPE,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn tied_losses_pool_before_pav_whatever_their_order() {
        // Two windows of each drawn run share its loss: ordering them 1, 0 or 0, 1 must not move
        // the fit. The fit equals the textbook weighted PAV of the pooled ties.
        let runs = [
            (0.1, [1.0, 0.0]),
            (0.2, [0.0, 0.0]),
            (0.3, [1.0, 1.0]),
            (0.4, [0.0, 1.0]),
        ];
        let forward: Vec<(f64, f64, f64)> = runs
            .iter()
            .flat_map(|(x, ys)| ys.iter().map(move |&y| (*x, y, 1.0)))
            .collect();
        let backward: Vec<(f64, f64, f64)> = runs
            .iter()
            .flat_map(|(x, ys)| ys.iter().rev().map(move |&y| (*x, y, 1.0)))
            .collect();
        let a = isotonic_curve(&forward);
        assert_eq!(a, isotonic_curve(&backward));
        // Textbook: pooled (0.5, 2), (0, 2), (1, 2), (0.5, 2) → PAV 0.25, 0.25, 0.75, 0.75.
        let fit = weighted_pav(&[0.5, 0.0, 1.0, 0.5], &[2.0; 4]);
        assert_eq!(fit, vec![0.25, 0.25, 0.75, 0.75]);
        // Each block holds its value over its losses: 0.25 on 10–20 %, 0.75 on 30–40 %.
        assert_eq!(a, vec![(0.1, 0.25), (0.2, 0.25), (0.3, 0.75), (0.4, 0.75)]);
        // A flat top reached at the first tested loss crosses there, not at the top's mean loss.
        let top = isotonic_curve(&[
            (0.0, 0.02, 64.0),
            (0.25, 1.0, 64.0),
            (0.5, 1.0, 64.0),
            (1.0, 1.0, 64.0),
        ]);
        let want = 0.25 * (0.9 - 0.02) / (1.0 - 0.02);
        assert!((crossing(&top, 0.9) - want).abs() < 1e-12, "{top:?}");
    }

    #[test]
    fn pav_pools_adjacent_violators() {
        assert_eq!(
            weighted_pav(&[1.0, 3.0, 2.0, 4.0], &[1.0; 4]),
            vec![1.0, 2.5, 2.5, 4.0]
        );
        assert_eq!(
            weighted_pav(&[3.0, 2.0, 1.0], &[1.0; 3]),
            vec![2.0, 2.0, 2.0]
        );
        let fit = weighted_pav(&[0.3, 0.9, 0.2], &[1.0, 2.0, 1.0]);
        let m = (0.9 * 2.0 + 0.2) / 3.0;
        assert_eq!(fit, vec![0.3, m, m]);
    }

    #[test]
    fn the_probit_fit_recovers_a_probit_curve_and_its_crossing() {
        // Bernoulli draws from Pd(r) = Φ(−1.645 + 5 r): the 0.9 crossing is (1.2816 + 1.645)/5.
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let obs: Vec<(f64, f64, f64)> = (0..6000)
            .map(|_| {
                let r: f64 = rng.gen();
                let p = normal_cdf(-1.645 + 5.0 * r);
                (r, f64::from(u8::from(rng.gen::<f64>() < p)), 1.0)
            })
            .collect();
        let f = probit_fit(&obs).unwrap();
        assert!(
            (f.a + 1.645).abs() < 0.1 && (f.b - 5.0).abs() < 0.3,
            "{f:?}"
        );
        let want = (1.281_551_6 + 1.645) / 5.0;
        assert!((f.crossing(0.9) - want).abs() < 0.02, "{}", f.crossing(0.9));
        // The isotonic check agrees within its coarser resolution.
        let iso = crossing(&isotonic_curve(&obs), 0.9);
        assert!((iso - want).abs() < 0.05, "{iso}");
        // A flat curve never crosses; one that starts above the target crosses at 0.
        let flat = probit_fit(&[(0.0, 0.05, 100.0), (1.0, 0.04, 100.0)]).unwrap();
        assert_eq!(flat.b, 0.0);
        assert_eq!(flat.crossing(0.9), f64::INFINITY);
        let high = probit_fit(&[(0.0, 0.95, 100.0), (1.0, 0.99, 100.0)]).unwrap();
        assert_eq!(high.crossing(0.9), 0.0);
        // Complete separation (none at 0 of 100, all at 25 %): no maximum, said so.
        let jump = probit_fit(&[(0.0, 0.0, 100.0), (0.25, 1.0, 100.0), (0.5, 1.0, 100.0)]);
        assert!(jump.unwrap().separated);
        assert!(!f.separated);
    }

    #[test]
    fn crossing_interpolates_and_curve_at_stays_in_range() {
        let c = [(0.0, 0.05), (0.25, 0.5), (0.5, 0.95)];
        assert!((crossing(&c, 0.9) - (0.25 + 0.4 / 0.45 * 0.25)).abs() < 1e-12);
        assert_eq!(crossing(&c[..2], 0.9), f64::INFINITY);
        assert!((curve_at(&c, 0.125) - 0.275).abs() < 1e-12);
        assert!(curve_at(&c, 0.6).is_nan());
    }
}
