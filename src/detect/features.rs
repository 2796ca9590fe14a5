//! The detection features of one fault configuration: each point's RMS, the ratio of every
//! ordered pair of points, and the best Fisher pair (`best2`).
//!
//! Owns: how a feature scores a row, and the descriptive ROC/AUC statistics of a feature against
//! the healthy rows with their intervals ([`FeatureResult`]); thresholds are the held-out
//! analysis's. It must not group rows by configuration (the caller hands it
//! healthy and faulty rows).

use super::bootstrap::{
    probability_interval_of, sorted_scores, weighted_auc, weighted_tpr_at, Bootstrap, Scored,
};
use super::lda;
use super::{auc, roc_curve, ConfigSummary, Feature, FeatureResult, RunTable};

/// ln of an RMS value, kept finite for a zero RMS.
pub(super) fn ln_rms(x: f64) -> f64 {
    x.max(f64::MIN_POSITIVE).ln()
}

/// Ratio feature: x/0 = +inf, 0/0 = 1 (no NaN reaches the ROC code).
fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 {
        a / b
    } else if a > 0.0 {
        f64::INFINITY
    } else {
        1.0
    }
}

/// How a point or ratio feature is computed from a row's RMS values.
#[derive(Clone, Copy)]
pub(super) enum Score {
    Point(usize),
    Ratio(usize, usize),
}

impl Score {
    pub(super) fn eval(self, rms: &[f64]) -> f64 {
        match self {
            Score::Point(i) => rms[i],
            Score::Ratio(i, j) => ratio(rms[i], rms[j]),
        }
    }
}

/// The point and ratio features, in output order.
pub(super) fn plain_features(points: &[String]) -> Vec<(Feature, Score)> {
    let mut out: Vec<(Feature, Score)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (Feature::Point(p.clone()), Score::Point(i)))
        .collect();
    for (i, a) in points.iter().enumerate() {
        for (j, b) in points.iter().enumerate() {
            if i != j {
                let kind = Feature::Ratio {
                    numerator: a.clone(),
                    denominator: b.clone(),
                };
                out.push((kind, Score::Ratio(i, j)));
            }
        }
    }
    out
}

/// The descriptive statistics of one feature against the healthy rows: AUC with its interval
/// and, when `keep_roc`, the ROC curve with a band (no threshold is chosen here).
pub(super) fn evaluate(
    kind: Feature,
    summary: &ConfigSummary,
    neg: &[Scored],
    pos: &[Scored],
    boot: &Bootstrap,
    keep_roc: bool,
) -> FeatureResult {
    let neg = sorted_scores(neg.iter().copied());
    let pos = sorted_scores(pos.iter().copied());
    let values = |v: &[Scored]| -> Vec<f64> { v.iter().map(|s| s.0).collect() };
    let (nv, pv) = (values(&neg), values(&pos));
    let roc = keep_roc.then(|| roc_curve(&nv, &pv));
    let roc_band = roc.as_ref().map(|c| {
        // The band at each distinct false-alarm rate of the curve, shared by its points there.
        let mut fprs = c.fpr.clone();
        fprs.dedup();
        let per_rep: Vec<Vec<f64>> = boot
            .weights
            .iter()
            .map(|w| weighted_tpr_at(&neg, &pos, w, &fprs))
            .collect();
        let ones = vec![1u32; boot.weights.first().map_or(0, Vec::len)];
        let at = weighted_tpr_at(&neg, &pos, &ones, &fprs);
        let band: Vec<(f64, f64)> = (0..fprs.len())
            .map(|k| {
                let v: Vec<f64> = per_rep.iter().map(|r| r[k]).collect();
                let iv = probability_interval_of(at[k], v, boot.units);
                (iv.lo, iv.hi)
            })
            .collect();
        c.fpr
            .iter()
            .map(|f| band[fprs.partition_point(|x| x < f)])
            .collect()
    });
    FeatureResult {
        kind,
        config: summary.config,
        label: summary.label.clone(),
        fault: summary.kind,
        n_pos: pos.len(),
        n_neg: neg.len(),
        auc: auc(&nv, &pv),
        auc_ci: boot.interval(|w| weighted_auc(&neg, &pos, w)),
        roc,
        roc_band,
    }
}

/// Why a configuration has no best Fisher pair (reported as a warning).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(super) enum Best2Skipped {
    #[error(
        "config {config} ({label}): best2 skipped: needs healthy and faulty rows in both even \
         and odd realizations"
    )]
    NoSplit { config: u32, label: String },
    #[error(
        "config {config} ({label}): best2 skipped: fewer than two points or no discriminant \
         could be fitted"
    )]
    NoDiscriminant { config: u32, label: String },
}

/// The best Fisher pair for one fault configuration: each pair's discriminant is trained on the
/// even realizations, the pair with the best AUC on them is chosen, and it is scored on the odd
/// ones (held out from both the fit and the choice).
pub(super) fn best2(
    table: &RunTable,
    ln: &[Vec<f64>],
    healthy: &[usize],
    fault: &[usize],
    summary: &ConfigSummary,
    boot: &Bootstrap,
) -> Result<FeatureResult, Best2Skipped> {
    let split = |rows: &[usize], parity: u64| -> Vec<usize> {
        rows.iter()
            .copied()
            .filter(|&r| table.rows[r].realization % 2 == parity)
            .collect()
    };
    let (h_train, h_test) = (split(healthy, 0), split(healthy, 1));
    let (f_train, f_test) = (split(fault, 0), split(fault, 1));
    if h_train.is_empty() || h_test.is_empty() || f_train.is_empty() || f_test.is_empty() {
        return Err(Best2Skipped::NoSplit {
            config: summary.config,
            label: summary.label.clone(),
        });
    }
    let n = table.points.len();
    let mut best: Option<(f64, (usize, usize), lda::Lda)> = None;
    for i in 0..n {
        for j in i + 1..n {
            let pick = |r: usize| [ln[r][i], ln[r][j]];
            let rows = |rs: &[usize]| rs.iter().map(|&r| &ln[r][..]).collect::<Vec<_>>();
            let Some(model) = lda::fisher(&[i, j], rows(&h_train), rows(&f_train)) else {
                continue;
            };
            let score = |rows: &[usize]| -> Vec<f64> {
                rows.iter()
                    .map(|&r| model.log_ratio(&pick(r), 1, 0))
                    .collect()
            };
            let a = auc(&score(&h_train), &score(&f_train));
            if best.as_ref().is_none_or(|b| a > b.0) {
                best = Some((a, (i, j), model));
            }
        }
    }
    match best {
        Some((_, (i, j), model)) => {
            let score = |rows: &[usize]| -> Vec<Scored> {
                rows.iter()
                    .map(|&r| {
                        (
                            model.log_ratio(&[ln[r][i], ln[r][j]], 1, 0),
                            boot.cluster_of[r],
                        )
                    })
                    .collect()
            };
            Ok(evaluate(
                Feature::Best2 {
                    a: table.points[i].clone(),
                    b: table.points[j].clone(),
                },
                summary,
                &score(&h_test),
                &score(&f_test),
                boot,
                true,
            ))
        }
        None => Err(Best2Skipped::NoDiscriminant {
            config: summary.config,
            label: summary.label.clone(),
        }),
    }
}
