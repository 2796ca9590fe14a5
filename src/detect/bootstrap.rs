//! The two-stage cluster bootstrap of the descriptive (all-rows) statistics: AUC, ROC, the
//! paper rule's rates and the isolation accuracy.
//!
//! Owns: drawing replicate weights for the independent units (vehicles, then track
//! realizations within them; every configuration and window of a realization moves together),
//! the weighted statistics, and turning replicate values into an interval. The held-out analysis
//! resamples the same way and uses [`interval_of`] too. It must not choose features or thresholds.

use rand::{Rng, SeedableRng};

use super::{Interval, RunTable};

/// Two-sided 97.5 % Student t quantiles for 1..=9 degrees of freedom.
const T975: [f64; 9] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262,
];

/// Fewer units than this on a side: the interval is estimate ± t × bootstrap SE.
pub(crate) const FEW_UNITS: usize = 10;

/// [`interval_of`] for a probability: with fewer than [`FEW_UNITS`] units the t interval is formed
/// on the logit scale (replicates clamped to [0.5/n, 1 − 0.5/n] of their own value range so that
/// 0 and 1 stay finite) and mapped back, so it lies in [0, 1]; the percentile interval does
/// already.
pub(crate) fn probability_interval_of(value: f64, mut v: Vec<f64>, g: usize) -> Interval {
    v.retain(|x| !x.is_nan());
    if g >= FEW_UNITS || v.len() < 2 || !value.is_finite() {
        return interval_of(value, v, g);
    }
    let eps = 0.5 / v.len() as f64;
    let logit = |p: f64| {
        let p = p.clamp(eps, 1.0 - eps);
        (p / (1.0 - p)).ln()
    };
    let l: Vec<f64> = v.iter().map(|&x| logit(x)).collect();
    let n = l.len() as f64;
    let m = l.iter().sum::<f64>() / n;
    let se = (l.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let t = T975[(g.max(2) - 2).min(8)];
    let back = |z: f64| 1.0 / (1.0 + (-z).exp());
    let c = logit(value);
    Interval {
        value,
        lo: back(c - t * se).min(value),
        hi: back(c + t * se).max(value),
    }
}

/// A rate's 95 % interval where the bootstrap saw no spread on one side: an observed 0 (or 1)
/// whose every replicate is 0 (or 1) gives [0, 0] (or [1, 1]), which claims certainty that no
/// finite sample gives. The missing end becomes the exact binomial (Clopper–Pearson) bound with
/// the `g` resampled units as the trials, 1 − 0.025^(1/g) (or 0.025^(1/g)): conservative, since
/// a unit's rows may be correlated. Other intervals are returned as they are.
pub(crate) fn rate_interval(iv: Interval, g: usize) -> Interval {
    if g == 0 || !iv.value.is_finite() {
        return iv;
    }
    let bound = 0.025f64.powf(1.0 / g as f64);
    match (iv.value, iv.lo, iv.hi) {
        (v, _, hi) if v == 0.0 && hi == 0.0 => Interval {
            hi: 1.0 - bound,
            ..iv
        },
        (v, lo, _) if v == 1.0 && lo == 1.0 => Interval { lo: bound, ..iv },
        _ => iv,
    }
}

/// The 95 % interval of `value` from replicate values `v` (NaNs dropped) with `g` units: the
/// percentile interval, or estimate ± t(g − 1) × SE with fewer than [`FEW_UNITS`] units.
pub(crate) fn interval_of(value: f64, mut v: Vec<f64>, g: usize) -> Interval {
    v.retain(|x| !x.is_nan());
    if v.len() < 2 {
        return Interval {
            value,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    if g < FEW_UNITS && v.iter().all(|x| x.is_finite()) && value.is_finite() {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let se = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let t = T975[(g.max(2) - 2).min(8)];
        return Interval {
            value,
            lo: value - t * se,
            hi: value + t * se,
        };
    }
    let n = v.len();
    let mut q = |f: f64| {
        let k = ((f * (n - 1) as f64).round() as usize).min(n - 1);
        *v.select_nth_unstable_by(k, f64::total_cmp).1
    };
    let lo = q(0.025);
    let hi = q(0.975);
    Interval { value, lo, hi }
}

/// A statement of the method for a table with `g` units and `replicates` replicates.
pub(crate) fn method(replicates: usize, g: usize) -> String {
    if replicates == 0 {
        "none (no bootstrap replicates)".to_string()
    } else if g < FEW_UNITS {
        format!(
            "two-stage cluster bootstrap ({replicates} replicates); with {g} units on the smaller \
             side, estimate ± t({}) × bootstrap SE",
            g.max(2) - 1
        )
    } else {
        format!("two-stage cluster bootstrap ({replicates} replicates), 95 % percentile intervals")
    }
}

/// The clusters (track realizations) of a table and its units (vehicles with a fleet, else the
/// realizations themselves), with replicate weights per cluster.
pub(crate) struct Bootstrap {
    /// Cluster of each row.
    pub cluster_of: Vec<usize>,
    /// Per replicate, the weight of each cluster (times drawn).
    pub weights: Vec<Vec<u32>>,
    /// Units in the table.
    pub units: usize,
}

impl Bootstrap {
    /// Clusters of `table` and `replicates` two-stage replicate weights (seeded).
    pub fn new(table: &RunTable, replicates: usize, seed: u64) -> Self {
        let mut ids: Vec<u64> = table.rows.iter().map(|r| r.realization).collect();
        ids.sort_unstable();
        ids.dedup();
        let cluster_of: Vec<usize> = table
            .rows
            .iter()
            .map(|r| ids.binary_search(&r.realization).expect("collected"))
            .collect();
        let mut vehicle_of = vec![0u32; ids.len()];
        for (r, &c) in table.rows.iter().zip(&cluster_of) {
            vehicle_of[c] = r.vehicle;
        }
        let mut vehicles: Vec<u32> = vehicle_of.clone();
        vehicles.sort_unstable();
        vehicles.dedup();
        let units: Vec<Vec<usize>> = if vehicles.len() > 1 {
            vehicles
                .iter()
                .map(|v| (0..ids.len()).filter(|&c| vehicle_of[c] == *v).collect())
                .collect()
        } else {
            (0..ids.len()).map(|c| vec![c]).collect()
        };
        let weights = (0..replicates)
            .map(|b| {
                let mut rng = rand::rngs::StdRng::seed_from_u64(
                    seed ^ (b as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03),
                );
                let mut w = vec![0u32; ids.len()];
                for _ in 0..units.len() {
                    let u = &units[rng.gen_range(0..units.len())];
                    for _ in 0..u.len() {
                        w[u[rng.gen_range(0..u.len())]] += 1;
                    }
                }
                w
            })
            .collect();
        Bootstrap {
            cluster_of,
            weights,
            units: units.len(),
        }
    }

    /// The interval of a statistic: `stat(w)` with `w` the per-cluster weights (all 1 for the
    /// estimate itself).
    pub fn interval(&self, stat: impl Fn(&[u32]) -> f64) -> Interval {
        let ones = vec![1u32; self.weights.first().map_or(0, Vec::len)];
        let value = stat(&ones);
        let v = self.weights.iter().map(|w| stat(w)).collect();
        probability_interval_of(value, v, self.units)
    }

    /// The method line for these replicates.
    pub fn method(&self) -> String {
        method(self.weights.len(), self.units)
    }
}

/// The rate of hits among clusters of rows (`clusters`: per cluster, its rows' hits) with the
/// 95 % interval of a one-stage cluster bootstrap (`replicates`, seeded): one vehicle's alarm
/// rate over its track sections, each section's windows kept together.
pub(crate) fn clustered_rate(clusters: &[Vec<bool>], replicates: usize, seed: u64) -> Interval {
    let rate = |w: &[u32]| {
        let (mut hit, mut n) = (0u64, 0u64);
        for (c, rows) in clusters.iter().enumerate() {
            let wc = u64::from(w[c]);
            n += wc * rows.len() as u64;
            hit += wc * rows.iter().filter(|&&h| h).count() as u64;
        }
        if n == 0 {
            f64::NAN
        } else {
            hit as f64 / n as f64
        }
    };
    let value = rate(&vec![1; clusters.len()]);
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let v = (0..replicates)
        .map(|_| {
            let mut w = vec![0u32; clusters.len()];
            for _ in 0..clusters.len() {
                w[rng.gen_range(0..clusters.len())] += 1;
            }
            rate(&w)
        })
        .collect();
    rate_interval(
        probability_interval_of(value, v, clusters.len()),
        clusters.len(),
    )
}

/// A score and the cluster of its row.
pub(crate) type Scored = (f64, usize);

/// Scores sorted ascending with their clusters.
pub(crate) fn sorted_scores(scores: impl Iterator<Item = Scored>) -> Vec<Scored> {
    let mut v: Vec<Scored> = scores.collect();
    v.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    v
}

/// Weighted AUC (Mann–Whitney, ties half) of ascending-sorted scores; row weight = its
/// cluster's weight. NaN when a class has no weight.
pub(crate) fn weighted_auc(neg: &[Scored], pos: &[Scored], w: &[u32]) -> f64 {
    super::roc::auc_merge(neg, pos, |s| s.0, |s| u64::from(w[s.1]))
}

/// Weighted fraction of `rows` (cluster, hit) that hit; NaN without weight.
pub(crate) fn weighted_rate(rows: &[(usize, bool)], w: &[u32]) -> f64 {
    let (mut hit, mut n) = (0u64, 0u64);
    for &(c, h) in rows {
        let wc = u64::from(w[c]);
        n += wc;
        if h {
            hit += wc;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        hit as f64 / n as f64
    }
}

/// The weighted ROC's detection rate at each false-alarm rate in `fprs` (ascending): the
/// largest TPR of a threshold whose FPR does not exceed it (rule score > t; ascending-sorted
/// scores). One walk down the thresholds and one through `fprs`.
pub(crate) fn weighted_tpr_at(neg: &[Scored], pos: &[Scored], w: &[u32], fprs: &[f64]) -> Vec<f64> {
    let tot = |v: &[Scored]| v.iter().map(|s| u64::from(w[s.1])).sum::<u64>() as f64;
    let (tn, tp) = (tot(neg), tot(pos));
    if tn == 0.0 || tp == 0.0 {
        return vec![f64::NAN; fprs.len()];
    }
    let mut out = Vec::with_capacity(fprs.len());
    let mut q = 0;
    // Both rates only grow down the thresholds, so the best TPR within an FPR is the TPR of the
    // last threshold inside it.
    let mut best = 0.0;
    let (mut i, mut j) = (neg.len(), pos.len());
    let (mut an, mut ap) = (0u64, 0u64);
    while i > 0 || j > 0 {
        let x = match (i, j) {
            (0, _) => pos[j - 1].0,
            (_, 0) => neg[i - 1].0,
            _ => neg[i - 1].0.max(pos[j - 1].0),
        };
        while i > 0 && neg[i - 1].0 == x {
            an += u64::from(w[neg[i - 1].1]);
            i -= 1;
        }
        while j > 0 && pos[j - 1].0 == x {
            ap += u64::from(w[pos[j - 1].1]);
            j -= 1;
        }
        let fpr = an as f64 / tn;
        while q < fprs.len() && fprs[q] + 1e-12 < fpr {
            out.push(best);
            q += 1;
        }
        best = ap as f64 / tp;
    }
    out.resize(fprs.len(), best);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_without_spread_gets_the_clopper_pearson_end_of_its_units() {
        // 0 alarms among 8 units: the exact 95 % upper bound solves (1 − p)^8 = 0.025.
        let silent = rate_interval(
            Interval {
                value: 0.0,
                lo: 0.0,
                hi: 0.0,
            },
            8,
        );
        let p = silent.hi;
        assert_eq!(silent.lo, 0.0);
        assert!(((1.0 - p).powi(8) - 0.025).abs() < 1e-12, "{p}");
        // All 8 units detected: the lower bound solves p^8 = 0.025.
        let full = rate_interval(
            Interval {
                value: 1.0,
                lo: 1.0,
                hi: 1.0,
            },
            8,
        );
        assert!((full.lo.powi(8) - 0.025).abs() < 1e-12 && full.hi == 1.0);
        // An interval with spread, or a zero rate whose replicates were not all zero, is kept.
        let kept = Interval {
            value: 0.0,
            lo: 0.0,
            hi: 0.05,
        };
        assert_eq!(rate_interval(kept, 8), kept);
        let mid = Interval {
            value: 0.3,
            lo: 0.3,
            hi: 0.3,
        };
        assert_eq!(rate_interval(mid, 8), mid);
    }
    use crate::detect::auc;

    #[test]
    fn unit_weights_give_the_plain_auc_and_doubling_a_cluster_counts_its_rows_twice() {
        let neg: Vec<Scored> = sorted_scores([(1.0, 0), (2.0, 1), (2.0, 2), (4.0, 0)].into_iter());
        let pos: Vec<Scored> = sorted_scores([(2.0, 1), (3.0, 2), (5.0, 0)].into_iter());
        let plain = auc(&[1.0, 2.0, 2.0, 4.0], &[2.0, 3.0, 5.0]);
        assert!((weighted_auc(&neg, &pos, &[1, 1, 1]) - plain).abs() < 1e-15);
        // Cluster 2 twice: its rows appear twice in the expanded sample.
        let doubled = auc(&[1.0, 2.0, 2.0, 2.0, 4.0], &[2.0, 3.0, 3.0, 5.0]);
        assert!((weighted_auc(&neg, &pos, &[1, 1, 2]) - doubled).abs() < 1e-15);
        assert!(weighted_auc(&neg, &pos, &[0, 0, 0]).is_nan());
    }

    #[test]
    fn the_tpr_at_a_false_alarm_rate_is_the_best_threshold_within_it() {
        // neg 1..=4, pos 2.5, 3.5, 4.5: at fpr 0 (t = 4) tpr 1/3; at 0.25 (t = 3) 2/3.
        let neg = sorted_scores([1.0, 2.0, 3.0, 4.0].into_iter().map(|x| (x, 0)));
        let pos = sorted_scores([2.5, 3.5, 4.5].into_iter().map(|x| (x, 0)));
        let t = weighted_tpr_at(&neg, &pos, &[1], &[0.0, 0.25, 0.5, 1.0]);
        assert_eq!(t, vec![1.0 / 3.0, 2.0 / 3.0, 1.0, 1.0]);
    }

    #[test]
    fn few_units_use_the_t_interval() {
        let v: Vec<f64> = (0..100).map(|i| f64::from(i) / 100.0).collect();
        let wide = interval_of(0.5, v.clone(), 3);
        let pct = interval_of(0.5, v, 40);
        assert!(wide.hi - wide.lo > pct.hi - pct.lo);
        assert!((pct.lo - 0.02).abs() < 0.011 && (pct.hi - 0.97).abs() < 0.011);
    }
}
