//! ROC curve, AUC and the operating point at a false-alarm rate (rules in the module docs of
//! `detect`). Scores must not be NaN (callers guarantee it); higher score = fault.

use serde::Serialize;

/// A ROC curve as scikit-learn's `roc_curve(y, score, drop_intermediate=False)` returns it.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct RocCurve {
    /// False-positive rate at each threshold, non-decreasing from 0 to 1.
    pub fpr: Vec<f64>,
    /// True-positive rate at each threshold, non-decreasing from 0 to 1.
    pub tpr: Vec<f64>,
    /// Thresholds (alarm when score ≥ threshold), strictly descending; the first is +inf.
    pub thresholds: Vec<f64>,
}

/// Cumulative counts at each distinct score, from the highest down, with the (0, 0) start.
struct Counts {
    fps: Vec<u64>,
    tps: Vec<u64>,
    thresholds: Vec<f64>,
}

fn counts(neg: &[f64], pos: &[f64]) -> Counts {
    // `+ 0.0` turns -0.0 into 0.0 so that total_cmp groups them as NumPy's `==` does.
    let mut all: Vec<(f64, bool)> = neg
        .iter()
        .map(|&s| (s + 0.0, false))
        .chain(pos.iter().map(|&s| (s + 0.0, true)))
        .collect();
    all.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
    let mut c = Counts {
        fps: vec![0],
        tps: vec![0],
        thresholds: vec![f64::INFINITY],
    };
    let (mut fp, mut tp) = (0u64, 0u64);
    for (i, &(s, is_pos)) in all.iter().enumerate() {
        if is_pos {
            tp += 1;
        } else {
            fp += 1;
        }
        let last_of_group = all.get(i + 1).is_none_or(|next| next.0 != s);
        if last_of_group {
            c.fps.push(fp);
            c.tps.push(tp);
            c.thresholds.push(s);
        }
    }
    c
}

/// ROC curve of healthy scores `neg` against faulty scores `pos`, point for point as
/// scikit-learn's `roc_curve(..., drop_intermediate=False)`. Rates are NaN if a class is empty.
pub fn roc_curve(neg: &[f64], pos: &[f64]) -> RocCurve {
    let c = counts(neg, pos);
    let (n_neg, n_pos) = (neg.len() as f64, pos.len() as f64);
    RocCurve {
        fpr: c.fps.iter().map(|&f| f as f64 / n_neg).collect(),
        tpr: c.tps.iter().map(|&t| t as f64 / n_pos).collect(),
        thresholds: c.thresholds,
    }
}

/// Area under the ROC curve: Mann–Whitney U / (n_pos·n_neg), ties counting half, as
/// scikit-learn's `roc_auc_score`. NaN if a class is empty.
pub fn auc(neg: &[f64], pos: &[f64]) -> f64 {
    // `+ 0.0` turns -0.0 into 0.0 so that ties group as NumPy's `==` does.
    let sorted = |v: &[f64]| {
        let mut v: Vec<f64> = v.iter().map(|&s| s + 0.0).collect();
        v.sort_unstable_by(f64::total_cmp);
        v
    };
    auc_sorted(&sorted(neg), &sorted(pos))
}

/// [`auc`] of scores already sorted ascending, in one merge pass.
pub(crate) fn auc_sorted(neg: &[f64], pos: &[f64]) -> f64 {
    auc_merge(neg, pos, |&x| x, |_| 1)
}

/// Ascending-sorted negative scores indexed by value, for the AUC of many unsorted positives
/// against them ([`SortedNegatives::auc`]): the integers [`auc_merge`] counts, so the same AUC to
/// the bit, without sorting the positives.
///
/// The index is a table of buckets uniform in value between the smallest and the largest
/// negative: `start[b]` counts the negatives whose bucket is below b. The bucket of a value is
/// monotone in it, so a negative in a lower bucket than x is below x and one in a higher bucket
/// above it; only x's own bucket (about one negative) is compared.
pub(crate) struct SortedNegatives {
    neg: Vec<f64>,
    lo: f64,
    scale: f64,
    start: Vec<u32>,
}

impl SortedNegatives {
    /// Sorts and indexes the negative scores `neg` (`-0.0` made `0.0`, so that ties group as
    /// NumPy's `==` does).
    pub(crate) fn new(neg: impl IntoIterator<Item = f64>) -> Self {
        let mut neg: Vec<f64> = neg.into_iter().map(|s| s + 0.0).collect();
        neg.sort_unstable_by(f64::total_cmp);
        let n = neg.len();
        let (lo, hi) = (
            neg.first().copied().unwrap_or(0.0),
            neg.last().copied().unwrap_or(0.0),
        );
        let buckets = (2 * n).max(1);
        let scale = if hi > lo && (hi - lo).is_finite() {
            buckets as f64 / (hi - lo)
        } else {
            0.0
        };
        let mut idx = Self {
            neg,
            lo,
            scale,
            start: vec![0; buckets + 1],
        };
        for &v in &idx.neg {
            let b = idx.bucket(v);
            idx.start[b + 1] += 1;
        }
        for b in 0..buckets {
            idx.start[b + 1] += idx.start[b];
        }
        idx
    }

    fn bucket(&self, v: f64) -> usize {
        if self.scale == 0.0 {
            return 0;
        }
        (((v - self.lo) * self.scale) as usize).min(self.start.len() - 2)
    }

    /// 2·(negatives below x) + (negatives equal to x).
    fn twice_count(&self, x: f64) -> u64 {
        let n = self.neg.len();
        match (self.neg.first(), self.neg.last()) {
            (None, _) | (_, None) => 0,
            (Some(&lo), _) if x < lo => 0,
            (_, Some(&hi)) if x > hi => 2 * n as u64,
            _ => {
                let b = self.bucket(x);
                let (from, to) = (self.start[b] as usize, self.start[b + 1] as usize);
                let (mut below, mut equal) = (from as u64, 0u64);
                for &v in &self.neg[from..to] {
                    below += u64::from(v < x);
                    equal += u64::from(v == x);
                }
                2 * below + equal
            }
        }
    }

    /// The AUC of the finite positive scores `pos` against these negatives; NaN if a class is
    /// empty.
    pub(crate) fn auc(&self, pos: impl IntoIterator<Item = f64>) -> f64 {
        let (mut twice_u, mut n_pos) = (0u64, 0u64);
        for x in pos {
            twice_u += self.twice_count(x + 0.0);
            n_pos += 1;
        }
        if self.neg.is_empty() || n_pos == 0 {
            return f64::NAN;
        }
        twice_u as f64 / (2.0 * self.neg.len() as f64 * n_pos as f64)
    }
}

/// The one AUC kernel: Mann–Whitney U with integer weights, ties counting half, of
/// ascending-sorted `neg` and `pos` (`score` reads an item's score, `weight` its weight):
/// 2U = Σ over positive items w_p · (2·W(neg below) + W(neg equal)), exact in integers.
/// NaN when a class has no weight. [`auc`], [`auc_sorted`] and the cluster-bootstrap's
/// weighted AUC are this with unit or cluster weights.
pub(crate) fn auc_merge<T>(
    neg: &[T],
    pos: &[T],
    score: impl Fn(&T) -> f64,
    weight: impl Fn(&T) -> u64,
) -> f64 {
    let (mut i, mut below) = (0usize, 0u64);
    let (mut twice_u, mut tot_pos) = (0u128, 0u64);
    let mut k = 0;
    while k < pos.len() {
        let x = score(&pos[k]);
        let mut wp = 0u64;
        while k < pos.len() && score(&pos[k]) == x {
            wp += weight(&pos[k]);
            k += 1;
        }
        while i < neg.len() && score(&neg[i]) < x {
            below += weight(&neg[i]);
            i += 1;
        }
        let mut equal = 0u64;
        let mut j = i;
        while j < neg.len() && score(&neg[j]) == x {
            equal += weight(&neg[j]);
            j += 1;
        }
        twice_u += u128::from(wp) * u128::from(2 * below + equal);
        tot_pos += wp;
    }
    let tot_neg: u64 = neg.iter().map(&weight).sum();
    if tot_neg == 0 || tot_pos == 0 {
        return f64::NAN;
    }
    twice_u as f64 / (2.0 * tot_neg as f64 * tot_pos as f64)
}

/// A detector's operating point at a target false-alarm rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// The false-alarm rate asked for.
    pub pfa_target: f64,
    /// Threshold t (alarm when score > t), one of the healthy scores.
    pub threshold: f64,
    /// Achieved false-alarm rate #(healthy > t)/n_neg, ≤ pfa_target.
    pub pfa: f64,
    /// Detection probability #(faulty > t)/n_pos.
    pub pd: f64,
}

/// Pd at false-alarm rate `pfa`: t is the smallest healthy score with #(healthy > t) ≤
/// ⌊pfa·n_neg + 1e-9⌋, and the alarm rule is score > t. NaN fields if a class is empty.
pub fn operating_point(neg: &[f64], pos: &[f64], pfa: f64) -> OperatingPoint {
    if neg.is_empty() {
        return OperatingPoint {
            pfa_target: pfa,
            threshold: f64::NAN,
            pfa: f64::NAN,
            pd: f64::NAN,
        };
    }
    let mut sorted = neg.to_vec();
    let k_max = (pfa * neg.len() as f64 + 1e-9).floor().max(0.0) as usize;
    // In descending order every score above sorted[k] sits before index k, so at most k of
    // them exceed it; any smaller healthy score has more than k above it. Only that element's
    // place in the order is needed.
    let k = k_max.min(sorted.len() - 1);
    let t = *sorted.select_nth_unstable_by(k, |a, b| b.total_cmp(a)).1;
    let above = |xs: &[f64]| xs.iter().filter(|&&x| x > t).count() as f64;
    OperatingPoint {
        pfa_target: pfa,
        threshold: t,
        pfa: above(neg) / neg.len() as f64,
        pd: above(pos) / pos.len() as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// P(pos > neg) + ½ P(pos = neg) by counting every pair.
    fn brute_auc(neg: &[f64], pos: &[f64]) -> f64 {
        let mut s = 0.0;
        for &p in pos {
            for &n in neg {
                s += if p > n {
                    1.0
                } else if p == n {
                    0.5
                } else {
                    0.0
                };
            }
        }
        s / (pos.len() * neg.len()) as f64
    }

    #[test]
    fn auc_matches_pair_count_with_ties() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        for trial in 0..50 {
            let (n, m) = (rng.gen_range(1..60), rng.gen_range(1..60));
            // Integer-valued scores on a small grid force many ties.
            let grid = if trial % 2 == 0 { 5 } else { 1000 };
            let neg: Vec<f64> = (0..n).map(|_| rng.gen_range(0..grid) as f64).collect();
            let pos: Vec<f64> = (0..m).map(|_| rng.gen_range(1..grid + 1) as f64).collect();
            // Exact rationals with the same denominator: equal up to one rounding.
            assert!((auc(&neg, &pos) - brute_auc(&neg, &pos)).abs() < 1e-15);
        }
    }

    /// The indexed count of unsorted positives: the merge's AUC to the bit, with many ties,
    /// signed zeros, positives outside the negatives' range, one distinct negative value, an
    /// infinite negative, and an empty class.
    #[test]
    fn indexed_negatives_give_the_merges_auc_bit_for_bit() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(12);
        for trial in 0..80 {
            let (n, m) = (rng.gen_range(1..80), rng.gen_range(1..80));
            let grid = [1, 3, 40, 100_000][trial % 4];
            let draw = |rng: &mut rand::rngs::StdRng, spread: i64| {
                let v = rng.gen_range(-spread..grid + spread) as f64 - (grid / 2) as f64;
                if v == 0.0 && rng.gen::<bool>() {
                    -0.0
                } else {
                    v * 0.37
                }
            };
            let mut neg: Vec<f64> = (0..n).map(|_| draw(&mut rng, 0)).collect();
            if trial % 10 == 9 {
                neg.push(f64::INFINITY);
            }
            let pos: Vec<f64> = (0..m).map(|_| draw(&mut rng, 5)).collect();
            let got = SortedNegatives::new(neg.iter().copied()).auc(pos.iter().copied());
            assert_eq!(got.to_bits(), auc(&neg, &pos).to_bits(), "trial {trial}");
            assert!((got - brute_auc(&neg, &pos)).abs() < 1e-15);
        }
        assert!(SortedNegatives::new([]).auc([1.0]).is_nan());
        assert!(SortedNegatives::new([1.0]).auc([]).is_nan());
    }

    #[test]
    fn auc_extremes() {
        let neg = [0.1, 0.2, 0.3, 0.3];
        assert_eq!(auc(&neg, &[0.4, 0.5]), 1.0);
        assert_eq!(auc(&neg, &[0.0, 0.05]), 0.0);
        assert_eq!(auc(&neg, &neg), 0.5);
        assert_eq!(auc(&[2.0; 7], &[2.0; 3]), 0.5);
    }

    #[test]
    fn roc_is_monotone_from_origin_to_one() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        for _ in 0..20 {
            let neg: Vec<f64> = (0..40).map(|_| (rng.gen::<f64>() * 10.0).round()).collect();
            let pos: Vec<f64> = (0..25).map(|_| (rng.gen::<f64>() * 12.0).round()).collect();
            let r = roc_curve(&neg, &pos);
            assert_eq!((r.fpr[0], r.tpr[0]), (0.0, 0.0));
            assert_eq!((*r.fpr.last().unwrap(), *r.tpr.last().unwrap()), (1.0, 1.0));
            assert_eq!(r.thresholds[0], f64::INFINITY);
            for i in 1..r.fpr.len() {
                assert!(r.fpr[i] >= r.fpr[i - 1] && r.tpr[i] >= r.tpr[i - 1]);
                assert!(r.thresholds[i] < r.thresholds[i - 1]);
                // Each point is the rate of scores ≥ its threshold.
                let t = r.thresholds[i];
                let ge = |xs: &[f64]| xs.iter().filter(|&&x| x >= t).count() as f64;
                assert_eq!(r.fpr[i], ge(&neg) / 40.0);
                assert_eq!(r.tpr[i], ge(&pos) / 25.0);
            }
        }
    }

    #[derive(serde::Deserialize)]
    struct Fixture {
        cases: Vec<Case>,
    }

    #[derive(serde::Deserialize)]
    struct Case {
        name: String,
        scores: Vec<f64>,
        labels: Vec<u8>,
        auc: f64,
        fpr: Vec<f64>,
        tpr: Vec<f64>,
        thresholds: Vec<String>,
    }

    /// scikit-learn's own numbers (tests/data/make_sklearn_fixture.py), to 1e-12.
    #[test]
    fn matches_scikit_learn() {
        let fx: Fixture =
            serde_json::from_str(include_str!("../../tests/data/sklearn_roc_fixture.json"))
                .unwrap();
        assert!(!fx.cases.is_empty());
        for c in &fx.cases {
            let split = |label| -> Vec<f64> {
                c.scores
                    .iter()
                    .zip(&c.labels)
                    .filter(|(_, &l)| l == label)
                    .map(|(&s, _)| s)
                    .collect()
            };
            let (neg, pos) = (split(0), split(1));
            let a = auc(&neg, &pos);
            assert!(
                (a - c.auc).abs() < 1e-12,
                "{}: auc {a} vs sklearn {}",
                c.name,
                c.auc
            );
            let r = roc_curve(&neg, &pos);
            assert_eq!(r.fpr.len(), c.fpr.len(), "{}: number of ROC points", c.name);
            let thresholds: Vec<f64> = c.thresholds.iter().map(|t| t.parse().unwrap()).collect();
            for (name, ours, theirs) in [
                ("fpr", &r.fpr, &c.fpr),
                ("tpr", &r.tpr, &c.tpr),
                ("threshold", &r.thresholds, &thresholds),
            ] {
                for (i, (x, y)) in ours.iter().zip(theirs.iter()).enumerate() {
                    assert!(
                        x == y || (x - y).abs() < 1e-12,
                        "{}: {name}[{i}] {x} vs sklearn {y}",
                        c.name
                    );
                }
            }
        }
    }

    #[test]
    fn operating_point_known_answers() {
        // Healthy 1..=100: at Pfa 0.05 exactly 5 healthy scores (96..=100) may exceed t = 95.
        let neg: Vec<f64> = (1..=100).map(f64::from).collect();
        let pos: Vec<f64> = (90..=110).map(f64::from).collect();
        let op = operating_point(&neg, &pos, 0.05);
        assert_eq!((op.threshold, op.pfa, op.pd), (95.0, 0.05, 15.0 / 21.0));
        // Pfa 0.01 → one healthy score above t = 99; Pfa 0 → t = max.
        assert_eq!(operating_point(&neg, &pos, 0.01).threshold, 99.0);
        let op0 = operating_point(&neg, &pos, 0.0);
        assert_eq!((op0.threshold, op0.pfa, op0.pd), (100.0, 0.0, 10.0 / 21.0));
        // 0.29·100 rounds to 28.999…; the count limit is still 29.
        assert_eq!(operating_point(&neg, &pos, 0.29).threshold, 71.0);
        // Ties at the top: 10 healthy 5s and 90 1s. t = 1 would give 10% false alarms, so at
        // 5% only t = 5 qualifies, with no false alarm at all.
        let mut tied = vec![5.0; 10];
        tied.extend(vec![1.0; 90]);
        let op = operating_point(&tied, &[5.0, 6.0, 0.5, 3.0], 0.05);
        assert_eq!((op.threshold, op.pfa, op.pd), (5.0, 0.0, 0.25));
        // At 10% t = 1 is allowed: exactly the ten 5s exceed it.
        let op = operating_point(&tied, &[5.0, 6.0, 0.5, 3.0], 0.10);
        assert_eq!((op.threshold, op.pfa, op.pd), (1.0, 0.1, 0.75));
    }
}
