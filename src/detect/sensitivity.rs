//! Pd against damping reduction, per damper and feature, and the minimum detectable reduction.
//!
//! Owns: gathering the single-damper results of each feature into curves and reading off the
//! smallest reduction that reaches the target Pd. It must not score rows: it reads the operating
//! points the features already computed.

use std::collections::BTreeMap;

use super::{ConfigKind, Damper, DetectOptions, FeatureResult, SensitivityCurve, SensitivityPoint};

pub(super) fn sensitivity_curves(
    features: &[FeatureResult],
    opts: &DetectOptions,
) -> Vec<SensitivityCurve> {
    let mut by_key: BTreeMap<(Damper, usize), (String, Vec<SensitivityPoint>)> = BTreeMap::new();
    // Feature order within a damper follows the first appearance in `features`.
    let mut order: Vec<String> = Vec::new();
    for f in features {
        let ConfigKind::Single { damper, reduction } = f.fault else {
            continue;
        };
        let name = f.kind.name();
        let idx = match order.iter().position(|o| *o == name) {
            Some(i) => i,
            None => {
                order.push(name.clone());
                order.len() - 1
            }
        };
        by_key
            .entry((damper, idx))
            .or_insert_with(|| (name, Vec::new()))
            .1
            .push(SensitivityPoint {
                config: f.config,
                reduction,
                op: f.at_sensitivity_pfa.clone(),
                pair: f.kind.pair(),
            });
    }
    by_key
        .into_iter()
        .map(|((damper, _), (feature, mut points))| {
            points.sort_by(|a, b| {
                a.reduction
                    .total_cmp(&b.reduction)
                    .then(a.config.cmp(&b.config))
            });
            let (tested, interpolated) = min_detectable(&points, opts.pd_target);
            SensitivityCurve {
                damper,
                feature,
                points,
                min_reduction_tested: tested,
                min_reduction_interpolated: interpolated,
            }
        })
        .collect()
}

/// Smallest tested reduction reaching `target`, and the interpolated crossing below it.
fn min_detectable(points: &[SensitivityPoint], target: f64) -> (Option<f64>, Option<f64>) {
    let Some(k) = points.iter().position(|p| p.op.pd >= target) else {
        return (None, None);
    };
    let hi = &points[k];
    let (r_lo, pd_lo) = match k {
        0 => (0.0, hi.op.pfa),
        _ => (points[k - 1].reduction, points[k - 1].op.pd),
    };
    let est = if pd_lo >= target || hi.op.pd <= pd_lo {
        r_lo.max(0.0).min(hi.reduction)
    } else {
        r_lo + (target - pd_lo) / (hi.op.pd - pd_lo) * (hi.reduction - r_lo)
    };
    (Some(hi.reduction), Some(est))
}
