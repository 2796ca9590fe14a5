//! The detection features of one fault configuration: each point's RMS, the ratio of every
//! ordered pair of points, and the best Fisher pair (`best2`).
//!
//! Owns: how a feature scores a row, and the ROC/AUC/Pd statistics of a feature against the
//! healthy rows ([`FeatureResult`]). It must not group rows by configuration (the caller hands it
//! healthy and faulty rows).

use super::lda;
use super::{
    auc, operating_point, roc_curve, ConfigSummary, DetectOptions, Feature, FeatureResult, RunTable,
};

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

pub(super) fn evaluate(
    kind: Feature,
    summary: &ConfigSummary,
    neg: &[f64],
    pos: &[f64],
    opts: &DetectOptions,
    keep_roc: bool,
) -> FeatureResult {
    FeatureResult {
        kind,
        config: summary.config,
        label: summary.label.clone(),
        fault: summary.kind,
        n_pos: pos.len(),
        n_neg: neg.len(),
        auc: auc(neg, pos),
        at_pfa: opts
            .pfas
            .iter()
            .map(|&p| operating_point(neg, pos, p))
            .collect(),
        at_sensitivity_pfa: operating_point(neg, pos, opts.sensitivity_pfa),
        roc: keep_roc.then(|| roc_curve(neg, pos)),
    }
}

/// The best Fisher pair for one fault configuration, evaluated on odd realizations.
pub(super) fn best2(
    table: &RunTable,
    ln: &[Vec<f64>],
    healthy: &[usize],
    fault: &[usize],
    summary: &ConfigSummary,
    opts: &DetectOptions,
) -> Result<FeatureResult, String> {
    let split = |rows: &[usize], parity: u64| -> Vec<usize> {
        rows.iter()
            .copied()
            .filter(|&r| table.rows[r].realization % 2 == parity)
            .collect()
    };
    let (h_train, h_test) = (split(healthy, 0), split(healthy, 1));
    let (f_train, f_test) = (split(fault, 0), split(fault, 1));
    if h_train.is_empty() || h_test.is_empty() || f_train.is_empty() || f_test.is_empty() {
        return Err(format!(
            "config {} ({}): best2 skipped: needs healthy and faulty rows in both even and odd realizations",
            summary.config, summary.label
        ));
    }
    let n = table.points.len();
    struct Best {
        auc: f64,
        pair: (usize, usize),
        neg: Vec<f64>,
        pos: Vec<f64>,
    }
    let mut best: Option<Best> = None;
    for i in 0..n {
        for j in i + 1..n {
            let pick = |r: usize| [ln[r][i], ln[r][j]];
            let mut x = Vec::with_capacity(2 * (h_train.len() + f_train.len()));
            let mut labels = Vec::with_capacity(h_train.len() + f_train.len());
            for (class, rows) in [(0, &h_train), (1, &f_train)] {
                for &r in rows.iter() {
                    x.extend_from_slice(&pick(r));
                    labels.push(class);
                }
            }
            let Some(model) = lda::Lda::fit(2, &x, &labels, 2) else {
                continue;
            };
            let score = |rows: &[usize]| -> Vec<f64> {
                rows.iter()
                    .map(|&r| model.log_ratio(&pick(r), 1, 0))
                    .collect()
            };
            let (neg, pos) = (score(&h_test), score(&f_test));
            let a = auc(&neg, &pos);
            if best.as_ref().is_none_or(|b| a > b.auc) {
                best = Some(Best {
                    auc: a,
                    pair: (i, j),
                    neg,
                    pos,
                });
            }
        }
    }
    match best {
        Some(Best {
            pair: (i, j),
            neg,
            pos,
            ..
        }) => Ok(evaluate(
            Feature::Best2 {
                a: table.points[i].clone(),
                b: table.points[j].clone(),
            },
            summary,
            &neg,
            &pos,
            opts,
            true,
        )),
        None => Err(format!(
            "config {} ({}): best2 skipped: fewer than two points or no discriminant could be fitted",
            summary.config, summary.label
        )),
    }
}
