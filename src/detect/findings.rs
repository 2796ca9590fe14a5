//! What the study report states about an analysis, decided here so that the report only renders:
//! the features ranked by descriptive AUC, each damper's best feature (chosen on training units),
//! the point each damper's ROC figure shows, whether a score comparing points beats every single
//! point, how the paper's fixed rule compares with the target false-alarm rate, and the healthy
//! population's RMS statistics at the paper's points.
//!
//! Must not: simulate, print or touch files.

use super::{ConfigKind, Damper, DetectResults, Feature, Interval, RunRow, RunTable};
use crate::paper::MEASURED_SPEED_KMH;
use crate::scenario::Scenario;

/// The paper's four measurement points, in Table 2's order.
pub const PAPER_POINTS: [&str; 4] = ["B11", "B21", "Bw11", "Bw21"];
/// The healthy rows compared with the measurement lie within this of its speed, where the sweep's
/// speeds spread wider (km/h).
pub const SPEED_NEAR_KMH: f64 = 7.0;
/// The frame points, by either naming.
const FRAME_POINTS: [&str; 4] = ["B11", "B21", "B1", "B2"];

/// A damper's best plain feature.
#[derive(Debug, Clone, PartialEq)]
pub struct BestFeature {
    pub damper: Damper,
    /// Its name, oriented so that it rises with the fault where a ratio allows (b/a for a ratio
    /// a/b that falls with it).
    pub feature: String,
    /// Whether it falls with the fault (a point whose training direction is negative: its AUC
    /// on "higher = fault" reads below ½).
    pub falls_with_fault: bool,
    /// Its mean AUC on the training units it was chosen on.
    pub train_auc: f64,
    /// Its held-out smallest detectable loss (fleet threshold); none for a discriminant fitted
    /// per level.
    pub min_loss: Option<Interval>,
}

/// One point's healthy RMS over the compared rows (m/s²).
#[derive(Debug, Clone, PartialEq)]
pub struct PointStats {
    pub point: &'static str,
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub sd: f64,
    pub min: f64,
    pub max: f64,
}

/// The healthy population at the paper's points, for the comparison with Table 2.
#[derive(Debug, Clone, PartialEq)]
pub struct HealthyStats {
    /// Whether only the rows within [`SPEED_NEAR_KMH`] of the measurement's speed are compared
    /// (the sweep's speeds spread wider).
    pub speed_filtered: bool,
    /// The healthy rows compared.
    pub rows: usize,
    /// Per point of [`PAPER_POINTS`].
    pub points: Vec<PointStats>,
}

/// What the study report says about one analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyFindings {
    /// Every feature by its mean AUC over the single-damper faults, best first (descriptive:
    /// chosen on all rows, so it ranks, it does not select a detector).
    pub ranked: Vec<(String, f64)>,
    /// The same for the single points alone.
    pub ranked_points: Vec<(String, f64)>,
    /// Per damper with a held-out analysis, its best plain feature.
    pub best: Vec<BestFeature>,
    /// Per damper, the feature with the highest mean AUC over its levels on all rows
    /// (descriptive; what a report without a held-out analysis can say).
    pub descriptive_best: Vec<(Damper, String, f64)>,
    /// Per damper, the single point its ROC figure shows (the best by summed AUC over its
    /// levels).
    pub roc_points: Vec<(Damper, Option<String>)>,
    /// The dampers for which a score comparing points detects a smaller loss than the best single
    /// point, held out with a fleet threshold (its interval's upper end below the point's).
    pub ratio_beats_points: Vec<Damper>,
    /// Whether the best single point is a frame point (none without points).
    pub top_point_is_frame: Option<bool>,
    /// The best axle-box point by mean AUC.
    pub best_axle_box: Option<(String, f64)>,
    /// Whether the paper's fixed limits ("any" point above) alarm on more healthy samples than
    /// the held-out target false-alarm rate, with the whole interval above it (none without a
    /// held-out analysis or the rule).
    pub paper_rule_above_target: Option<bool>,
    /// The healthy RMS at the paper's points (none without the points, the healthy rows or a
    /// scenario).
    pub healthy: Option<HealthyStats>,
}

impl StudyFindings {
    /// The findings of `res` on `table`, with the sweep's `scenario` where the analysis has one.
    pub fn of(table: &RunTable, res: &DetectResults, scenario: Option<&Scenario>) -> Self {
        let ranked = ranked_features(res, false);
        let ranked_points = ranked_features(res, true);
        let is_frame = |n: &str| FRAME_POINTS.contains(&n);
        let roc_points = res
            .dampers()
            .into_iter()
            .map(|d| (d, roc_point(res, &ranked_points, d)))
            .collect();
        let paper_rule_above_target = res.heldout.as_ref().and_then(|h| {
            let any = res.paper_rule.iter().find(|r| r.rule == "any")?;
            Some(any.false_alarm_ci.lo > h.options.pfa)
        });
        let descriptive_best = res
            .dampers()
            .into_iter()
            .filter_map(|d| {
                let mean = |n: &str| {
                    let v = level_aucs(res, d, n);
                    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
                };
                ranked
                    .iter()
                    .filter_map(|(n, _)| Some((n.clone(), mean(n)?)))
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(n, m)| (d, n, m))
            })
            .collect();
        StudyFindings {
            best: best_features(res),
            descriptive_best,
            roc_points,
            ratio_beats_points: ratio_beats_points(res),
            top_point_is_frame: ranked_points.first().map(|(n, _)| is_frame(n)),
            best_axle_box: ranked_points
                .iter()
                .find(|(n, _)| n.starts_with("Bw"))
                .cloned(),
            paper_rule_above_target,
            healthy: scenario.and_then(|s| healthy_stats(table, s)),
            ranked,
            ranked_points,
        }
    }

    /// Damper `d`'s best feature.
    pub fn best_for(&self, d: Damper) -> Option<&BestFeature> {
        self.best.iter().find(|b| b.damper == d)
    }
}

/// Feature names ranked by their mean AUC over the single-damper faults (best first).
fn ranked_features(res: &DetectResults, points_only: bool) -> Vec<(String, f64)> {
    let mut names: Vec<String> = Vec::new();
    for f in &res.features {
        let n = f.kind.name();
        if !names.contains(&n) && (!points_only || matches!(f.kind, Feature::Point(_))) {
            names.push(n);
        }
    }
    let mut out: Vec<(String, f64)> = names
        .into_iter()
        .map(|n| {
            let v: Vec<f64> = res
                .features
                .iter()
                .filter(|f| f.kind.name() == n && matches!(f.fault, ConfigKind::Single { .. }))
                .map(|f| f.auc)
                .collect();
            let m = if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            };
            (n, m)
        })
        .collect();
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    out
}

/// Feature `n`'s descriptive AUC at each of damper `d`'s tested levels that has it.
fn level_aucs(res: &DetectResults, d: Damper, n: &str) -> Vec<f64> {
    res.levels(d)
        .iter()
        .filter_map(|(_, c)| res.feature(n, *c).map(|f| f.auc))
        .collect()
}

/// The single point with the largest summed AUC over damper `d`'s levels.
fn roc_point(res: &DetectResults, points: &[(String, f64)], d: Damper) -> Option<String> {
    let score = |n: &str| level_aucs(res, d, n).iter().sum::<f64>();
    points
        .iter()
        .max_by(|a, b| score(&a.0).total_cmp(&score(&b.0)))
        .map(|x| x.0.clone())
}

/// Per damper, the best plain feature, chosen by its mean AUC on the held-out analysis's training
/// units (never on the held-out rows); empty without a held-out analysis.
fn best_features(res: &DetectResults) -> Vec<BestFeature> {
    let Some(m) = res.heldout.as_ref().and_then(|h| h.modes.first()) else {
        return Vec::new();
    };
    res.dampers()
        .into_iter()
        .filter_map(|d| {
            let f = m
                .features
                .iter()
                .filter(|f| {
                    f.damper == d && res.features.iter().any(|x| x.kind.name() == f.feature)
                })
                .max_by(|a, b| a.train_auc.total_cmp(&b.train_auc))?;
            // A ratio that falls with the fault is its reciprocal rising with it (the descriptive
            // AUC is on "higher = fault"), where the table has it.
            let reversed =
                reciprocal(&f.feature).filter(|r| res.features.iter().any(|x| x.kind.name() == *r));
            let (feature, falls_with_fault) = match reversed {
                Some(r) if f.direction < 0.0 => (r, false),
                _ => (f.feature.clone(), f.direction < 0.0),
            };
            Some(BestFeature {
                damper: d,
                min_loss: min_detectable(res, d, &feature),
                feature,
                falls_with_fault,
                train_auc: f.train_auc,
            })
        })
        .collect()
}

/// The dampers whose chosen detector detects a smaller loss than the best single point
/// (fleet threshold, held out).
fn ratio_beats_points(res: &DetectResults) -> Vec<Damper> {
    let Some(m) = res.heldout.as_ref().and_then(|h| h.modes.first()) else {
        return Vec::new();
    };
    m.detectors
        .iter()
        .filter(|det| {
            let single = m
                .features
                .iter()
                .filter(|f| f.damper == det.damper && !f.feature.contains('/'))
                .map(|f| f.min_loss.value)
                .fold(f64::INFINITY, f64::min);
            let chosen = det.min_loss.value;
            det.min_loss.hi < single || (chosen.is_finite() && !single.is_finite())
        })
        .map(|det| det.damper)
        .collect()
}

/// b/a of a ratio feature a/b (`None` for any other).
fn reciprocal(feature: &str) -> Option<String> {
    feature.split_once('/').map(|(a, b)| format!("{b}/{a}"))
}

/// The held-out smallest detectable loss of plain feature `feature` for damper `d` (fleet
/// threshold).
fn min_detectable(res: &DetectResults, d: Damper, feature: &str) -> Option<Interval> {
    let m = res.heldout.as_ref()?.modes.first()?;
    // The held-out ratios are a/b in table order with a direction chosen on training units, so
    // b/a is the same detector.
    let reversed = reciprocal(feature).unwrap_or_default();
    m.features
        .iter()
        .find(|f| f.damper == d && (f.feature == feature || f.feature == reversed))
        .map(|f| f.min_loss)
}

/// Mean, SD and range of the healthy RMS at [`PAPER_POINTS`]; where the sweep's speeds spread
/// wider than ±[`SPEED_NEAR_KMH`] about the measurement's, only the healthy rows near it.
fn healthy_stats(table: &RunTable, s: &Scenario) -> Option<HealthyStats> {
    let wide = s.sweep.speed_kmh.lower_bound() < MEASURED_SPEED_KMH - SPEED_NEAR_KMH
        || s.sweep.speed_kmh.upper_bound() > MEASURED_SPEED_KMH + SPEED_NEAR_KMH;
    let near = |r: &&RunRow| !wide || (r.speed_kmh - MEASURED_SPEED_KMH).abs() <= SPEED_NEAR_KMH;
    let healthy: Vec<&RunRow> = table
        .rows
        .iter()
        .filter(|r| r.factors() == [1.0; 8])
        .filter(near)
        .collect();
    let col = |n: &str| table.points.iter().position(|p| p == n);
    if healthy.is_empty() {
        return None;
    }
    let points = PAPER_POINTS
        .iter()
        .map(|&point| {
            let c = col(point)?;
            let v: Vec<f64> = healthy.iter().map(|r| r.rms[c]).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>()
                / (v.len() - 1).max(1) as f64)
                .sqrt();
            let (min, max) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            Some(PointStats {
                point,
                mean,
                sd,
                min,
                max,
            })
        })
        .collect::<Option<Vec<_>>>()?;
    Some(HealthyStats {
        speed_filtered: wide,
        rows: healthy.len(),
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::{analyze, DetectOptions};

    /// 40 realizations of a healthy and a c11-failed (100 %) run at the paper's four points:
    /// B11 rises by e^0.4 with the fault, B21 by e^0.1, the axle boxes not at all. The healthy
    /// B11 of realization r is 1.5 + 0.01·r at 137 km/h (even r) or 1.5 + 0.01·r + 0.3 at
    /// 160 km/h (odd r), so the rows near the measurement's speed are r = 0, 2, …, 38; every
    /// faulty B11 (≥ 1.5·e^0.4 ≈ 2.24) lies above every healthy one (≤ 2.19).
    fn table() -> RunTable {
        let mut rows = Vec::new();
        for real in 0..40u64 {
            let fast = real % 2 == 1;
            let track = 1.0 + 0.02 * ((real * 7) % 11) as f64;
            for (config, loss) in [(0u32, 0.0f64), (1, 1.0)] {
                let b11 = if config == 0 {
                    1.5 + 0.01 * real as f64 + if fast { 0.3 } else { 0.0 }
                } else {
                    (1.5 + 0.01 * real as f64) * (0.4f64).exp() * track
                };
                let rms = vec![
                    b11,
                    1.6 * track * (0.1 * loss).exp(),
                    1.4 * track,
                    1.45 * track,
                ];
                rows.push(RunRow {
                    config,
                    realization: real,
                    vehicle: 0,
                    window: 0,
                    damping: [1.0 - loss, 1.0, 1.0, 1.0],
                    rear: [1.0; 4],
                    direction: crate::model::Direction::Forward,
                    sigma_mm: 1.5,
                    speed_kmh: if fast { 160.0 } else { 137.0 },
                    payload_kg: 0.0,
                    rms,
                });
            }
        }
        RunTable {
            points: PAPER_POINTS.map(String::from).to_vec(),
            rows,
        }
    }

    #[test]
    fn healthy_statistics_keep_the_rows_near_the_measured_speed_and_match_the_closed_form() {
        let t = table();
        let res = analyze(&t, &DetectOptions::default()).unwrap();
        // The default study's speeds spread over 80–140 km/h: wider than ±7 km/h about 137.
        let sc =
            Scenario::from_toml(crate::scenario::STUDY_TOML, "the default study", &[]).unwrap();
        let f = StudyFindings::of(&t, &res, Some(&sc));
        let h = f.healthy.expect("healthy rows at the paper's points");
        assert!(h.speed_filtered);
        assert_eq!(h.rows, 20);
        // B11 over r = 0, 2, …, 38: 1.5 + 0.02·k for k = 0..20, mean 1.69, sample SD
        // 0.02·sqrt(20·21/12).
        let b11 = &h.points[0];
        assert_eq!(b11.point, "B11");
        assert!((b11.mean - 1.69).abs() < 1e-12, "{}", b11.mean);
        let sd = 0.02 * (20.0f64 * 21.0 / 12.0).sqrt();
        assert!((b11.sd - sd).abs() < 1e-12, "{} vs {sd}", b11.sd);
        assert!((b11.min - 1.5).abs() < 1e-12 && (b11.max - 1.88).abs() < 1e-12);
        // Without a scenario (a plain `roc`) there is no measured speed to filter on.
        assert!(StudyFindings::of(&t, &res, None).healthy.is_none());
    }

    #[test]
    fn the_rankings_name_the_point_the_fault_moves_and_say_nothing_held_out_without_it() {
        let t = table();
        let res = analyze(&t, &DetectOptions::default()).unwrap();
        let f = StudyFindings::of(&t, &res, None);
        // Every faulty B11 is above every healthy one, and the fault does not touch the axle
        // boxes: B11 ranks first with AUC 1, a frame point, and the axle boxes sit at chance.
        assert_eq!(f.ranked_points[0].0, "B11", "{:?}", f.ranked_points);
        assert!((f.ranked_points[0].1 - 1.0).abs() < 1e-12);
        assert_eq!(f.top_point_is_frame, Some(true));
        let (bw, bw_auc) = f.best_axle_box.clone().unwrap();
        assert!(bw.starts_with("Bw"));
        assert!((bw_auc - 0.5).abs() < 1e-12, "{bw}: {bw_auc}");
        let roc = f
            .roc_points
            .iter()
            .find(|(d, _)| d.name() == "c11")
            .unwrap();
        assert_eq!(roc.1.as_deref(), Some("B11"));
        let (_, best, auc) = &f.descriptive_best[0];
        assert!(*auc >= f.ranked_points[0].1 - 1e-12, "{best}: {auc}");
        // Too few units for a held-out analysis: nothing chosen on training units.
        if res.heldout.is_none() {
            assert!(f.best.is_empty() && f.ratio_beats_points.is_empty());
            assert_eq!(f.paper_rule_above_target, None);
        }
    }
}
