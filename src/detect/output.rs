//! CSV files of [`DetectResults`], each written atomically (`<name>.tmp`, then rename).
//! Floats use Rust's shortest round-trip `Display`; +inf is written `inf`; absent values are empty.

use std::io;
use std::path::Path;

use super::{DetectError, DetectResults, FeatureResult};

/// The files [`write_outputs`] writes, in order.
pub const OUTPUT_FILES: [&str; 13] = [
    "roc.csv",
    "auc.csv",
    "sensitivity.csv",
    "min_detectable.csv",
    "paper_rule.csv",
    "confusion.csv",
    "isolation.csv",
    "heldout.csv",
    "heldout_monitor.csv",
    "heldout_isolation.csv",
    "heldout_curve.csv",
    "heldout_aggregation.csv",
    "heldout_history.csv",
];

/// `value, value_lo, value_hi` of an interval.
fn iv(x: &super::Interval) -> [String; 3] {
    [num(x.value), num(x.lo), num(x.hi)]
}

fn header(names: &[&str], intervals: &[&str]) -> Vec<String> {
    let mut h: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    for n in intervals {
        h.extend([n.to_string(), format!("{n}_lo"), format!("{n}_hi")]);
    }
    h
}

/// One row per mode, damper and loss level of the held-out detectors.
fn heldout_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &[
            "mode",
            "damper",
            "feature",
            "direction",
            "threshold",
            "pfa_target",
            "reduction",
            "n_test",
            "n_drawn_test",
        ],
        &[
            "auc",
            "pd",
            "monitor_pd",
            "pfa",
            "min_loss",
            "min_loss_isotonic",
            "monitor_min_loss",
        ],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for d in &m.detectors {
            for l in &d.levels {
                let mut row = vec![
                    m.mode.key().to_string(),
                    d.damper.to_string(),
                    d.feature.clone(),
                    num(d.direction),
                    num(d.threshold),
                    num(h.options.pfa),
                    num(l.reduction),
                    l.n_test.to_string(),
                    d.n_drawn_test.to_string(),
                ];
                for x in [
                    &l.auc,
                    &l.pd,
                    &l.monitor_pd,
                    &d.pfa,
                    &d.min_loss,
                    &d.min_loss_isotonic,
                    &d.monitor_min_loss,
                ] {
                    row.extend(iv(x));
                }
                rows.push(row);
            }
        }
    }
    rows
}

/// The probit Pd curve of each mode's detector per damper, and its isotonic check, at the
/// reported losses.
fn heldout_curve_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &["mode", "damper", "feature", "loss"],
        &["pd", "pd_isotonic"],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for d in &m.detectors {
            for ((loss, pd), (_, iso)) in d.curve.iter().zip(&d.curve_isotonic) {
                let mut row = vec![
                    m.mode.key().to_string(),
                    d.damper.to_string(),
                    d.feature.clone(),
                    num(*loss),
                ];
                row.extend(iv(pd));
                row.extend(iv(iso));
                rows.push(row);
            }
        }
    }
    rows
}

/// One row per mode: the jointly calibrated monitor.
fn heldout_monitor_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &[
            "mode",
            "pfa_target",
            "monitor_content",
            "confidence",
            "folds",
            "unit",
            "units_train",
            "units_test",
            "healthy_test",
            "interval_method",
        ],
        &["monitor_pfa", "uncalibrated_pfa"],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        let mut row = vec![
            m.mode.key().to_string(),
            num(h.options.pfa),
            num(m.monitor_content),
            num(h.confidence),
            h.folds.to_string(),
            h.unit.clone(),
            h.units_train.to_string(),
            h.units_test.to_string(),
            h.healthy_test.to_string(),
            h.method.clone(),
        ];
        row.extend(iv(&m.monitor_pfa));
        row.extend(iv(&m.uncalibrated_pfa));
        rows.push(row);
    }
    rows
}

/// Isolation per mode and level: the share detected by the monitor and the accuracy of naming
/// the damper among those (`overall` pooled over levels; `healthy_recall` the classifier's
/// healthy class, apart).
fn heldout_isolation_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &["mode", "level", "dampers"],
        &["detected", "conditional_accuracy"],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        let nd = m.detectors.len().to_string();
        for l in &m.isolation {
            let mut row = vec![m.mode.key().to_string(), num(l.reduction), nd.clone()];
            row.extend(iv(&l.detected));
            row.extend(iv(&l.conditional_accuracy));
            rows.push(row);
        }
        let none = super::Interval {
            value: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
        };
        for (name, det, x) in [
            ("overall", &none, &m.isolation_conditional),
            ("healthy_recall", &none, &m.healthy_recall),
        ] {
            let mut row = vec![m.mode.key().to_string(), name.to_string(), nd.clone()];
            row.extend(iv(det));
            row.extend(iv(x));
            rows.push(row);
        }
    }
    rows
}

/// Decisions from the mean of N windows: per mode, N, damper and tested level.
fn heldout_aggregation_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &[
            "mode",
            "windows",
            "healthy_decisions",
            "damper",
            "reduction",
        ],
        &["monitor_pfa", "pfa", "pd", "monitor_pd", "min_loss"],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for a in &m.aggregation {
            for d in &a.dampers {
                for (reduction, pd, mpd) in &d.pd {
                    let mut row = vec![
                        m.mode.key().to_string(),
                        a.windows.to_string(),
                        a.decisions.to_string(),
                        d.damper.to_string(),
                        num(*reduction),
                    ];
                    for x in [&a.monitor_pfa, &d.pfa, pd, mpd, &d.min_loss] {
                        row.extend(iv(x));
                    }
                    rows.push(row);
                }
            }
        }
    }
    rows
}

/// The per-vehicle baseline from 1, 2, 4 and all other sections (0 = all).
fn heldout_history_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &["mode", "baseline_sections", "damper"],
        &["monitor_pfa", "pfa", "min_loss"],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for hist in &m.history {
            for (damper, pfa, loss) in &hist.dampers {
                let mut row = vec![
                    m.mode.key().to_string(),
                    hist.sections.to_string(),
                    damper.to_string(),
                ];
                for x in [&hist.monitor_pfa, pfa, loss] {
                    row.extend(iv(x));
                }
                rows.push(row);
            }
        }
    }
    rows
}

type Rows = Vec<Vec<String>>;

fn num(x: f64) -> String {
    format!("{x}")
}

fn opt(x: Option<f64>) -> String {
    x.map(num).unwrap_or_default()
}

fn damper_reduction(f: &FeatureResult) -> [String; 2] {
    [
        f.fault.damper().map(|d| d.to_string()).unwrap_or_default(),
        opt(f.fault.reduction()),
    ]
}

fn roc_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![[
        "feature",
        "config",
        "label",
        "fpr",
        "tpr",
        "tpr_lo",
        "tpr_hi",
        "threshold",
        "pair",
    ]
    .map(String::from)
    .to_vec()];
    for f in &r.features {
        let Some(roc) = &f.roc else { continue };
        let (name, pair) = (f.kind.name(), f.kind.pair());
        for i in 0..roc.fpr.len() {
            let (lo, hi) = f
                .roc_band
                .as_ref()
                .and_then(|b| b.get(i).copied())
                .unwrap_or((f64::NAN, f64::NAN));
            rows.push(vec![
                name.clone(),
                f.config.to_string(),
                f.label.clone(),
                num(roc.fpr[i]),
                num(roc.tpr[i]),
                num(lo),
                num(hi),
                num(roc.thresholds[i]),
                pair.clone(),
            ]);
        }
    }
    rows
}

fn auc_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![[
        "feature",
        "config",
        "label",
        "damper",
        "reduction",
        "auc",
        "auc_lo",
        "auc_hi",
        "pair",
        "n_pos",
        "n_neg",
    ]
    .map(String::from)
    .to_vec()];
    for f in &r.features {
        let mut row = vec![f.kind.name(), f.config.to_string(), f.label.clone()];
        row.extend(damper_reduction(f));
        row.extend(iv(&f.auc_ci));
        row.extend([f.kind.pair(), f.n_pos.to_string(), f.n_neg.to_string()]);
        rows.push(row);
    }
    rows
}

/// Every plain feature as a held-out detector of each damper, per tested level.
fn sensitivity_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &[
            "mode",
            "damper",
            "feature",
            "direction",
            "threshold",
            "pfa_target",
            "reduction",
        ],
        &["pd", "pfa"],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for f in &m.features {
            for (reduction, pd) in &f.levels {
                let mut row = vec![
                    m.mode.key().to_string(),
                    f.damper.to_string(),
                    f.feature.clone(),
                    num(f.direction),
                    num(f.threshold),
                    num(h.options.pfa),
                    num(*reduction),
                ];
                for x in [pd, &f.pfa] {
                    row.extend(iv(x));
                }
                rows.push(row);
            }
        }
    }
    rows
}

/// Every plain feature's smallest detectable loss, held out.
fn min_detectable_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &["mode", "damper", "feature", "pd_target", "pfa_target"],
        &["min_loss"],
    )];
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for f in &m.features {
            let mut row = vec![
                m.mode.key().to_string(),
                f.damper.to_string(),
                f.feature.clone(),
                num(h.options.pd_target),
                num(h.options.pfa),
            ];
            row.extend(iv(&f.min_loss));
            rows.push(row);
        }
    }
    rows
}

fn paper_rule_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![[
        "rule",
        "limits_m_s2",
        "config",
        "label",
        "damper",
        "reduction",
        "metric",
        "n",
        "alarms",
        "rate",
        "rate_lo",
        "rate_hi",
    ]
    .map(String::from)
    .to_vec()];
    for rule in &r.paper_rule {
        let limits: Vec<String> = rule
            .limits
            .iter()
            .map(|(p, l)| format!("{p}={l}"))
            .collect();
        let limits = limits.join(";");
        rows.push(vec![
            rule.rule.clone(),
            limits.clone(),
            String::new(),
            "healthy (pooled)".to_string(),
            String::new(),
            String::new(),
            "pfa".to_string(),
            rule.n_healthy.to_string(),
            rule.false_alarms.to_string(),
            num(rule.false_alarm_rate),
            num(rule.false_alarm_ci.lo),
            num(rule.false_alarm_ci.hi),
        ]);
        for d in &rule.per_config {
            let metric = if d.fault == super::ConfigKind::Healthy {
                "pfa"
            } else {
                "pd"
            };
            rows.push(vec![
                rule.rule.clone(),
                limits.clone(),
                d.config.to_string(),
                d.label.clone(),
                d.fault.damper().map(|x| x.to_string()).unwrap_or_default(),
                opt(d.fault.reduction()),
                metric.to_string(),
                d.n.to_string(),
                d.alarms.to_string(),
                num(d.rate),
                num(d.rate_ci.lo),
                num(d.rate_ci.hi),
            ]);
        }
    }
    rows
}

fn confusion_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(
        &["reduction", "true", "predicted", "count"],
        &["fraction"],
    )];
    let Some(iso) = &r.isolation else {
        return rows;
    };
    let mut push =
        |level: String, confusion: &[Vec<usize>], fr: &[Vec<super::Interval>], present: bool| {
            for (t, counts) in confusion.iter().enumerate() {
                if present && counts.iter().sum::<usize>() == 0 {
                    continue;
                }
                for (p, &n) in counts.iter().enumerate() {
                    let mut row = vec![
                        level.clone(),
                        iso.classes[t].to_string(),
                        iso.classes[p].to_string(),
                        n.to_string(),
                    ];
                    row.extend(iv(&fr[t][p]));
                    rows.push(row);
                }
            }
        };
    push("all".to_string(), &iso.confusion, &iso.fractions, false);
    for level in &iso.by_reduction {
        push(
            num(level.reduction),
            &level.confusion,
            &level.fractions,
            true,
        );
    }
    rows
}

fn isolation_rows(r: &DetectResults) -> Rows {
    let mut rows = vec![header(&["reduction", "n_test"], &["accuracy"])];
    if let Some(iso) = &r.isolation {
        let mut row = vec!["all".to_string(), iso.n_test.to_string()];
        row.extend(iv(&iso.accuracy_ci));
        rows.push(row);
        for level in &iso.by_reduction {
            let mut row = vec![num(level.reduction), level.n_test.to_string()];
            row.extend(iv(&level.accuracy_ci));
            rows.push(row);
        }
    }
    rows
}

/// Write `rows` as CSV to `dir/name`, atomically ([`crate::files::write_atomic`]).
fn write_csv(dir: &Path, name: &str, rows: &Rows) -> Result<(), DetectError> {
    let path = dir.join(name);
    let err = |source: io::Error| DetectError::Write {
        path: path.clone(),
        source,
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.write_record(row).map_err(|e| err(e.into()))?;
    }
    let bytes = w.into_inner().map_err(|e| err(e.into_error()))?;
    crate::files::write_atomic(&path, &bytes).map_err(|e| match e {
        crate::files::FileError::Io { source, .. } => err(source),
        other => err(io::Error::other(other.to_string())),
    })
}

/// Write every CSV of [`OUTPUT_FILES`] into `dir` (created if missing), each atomically.
/// Files with no content (e.g. isolation when it was skipped) get their header only.
pub fn write_outputs(results: &DetectResults, dir: &Path) -> Result<(), DetectError> {
    std::fs::create_dir_all(dir).map_err(|source| DetectError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let makers: [fn(&DetectResults) -> Rows; 13] = [
        roc_rows,
        auc_rows,
        sensitivity_rows,
        min_detectable_rows,
        paper_rule_rows,
        confusion_rows,
        isolation_rows,
        heldout_rows,
        heldout_monitor_rows,
        heldout_isolation_rows,
        heldout_curve_rows,
        heldout_aggregation_rows,
        heldout_history_rows,
    ];
    for (name, make) in OUTPUT_FILES.iter().zip(makers) {
        write_csv(dir, name, &make(results))?;
    }
    Ok(())
}
