//! CSV files of [`DetectResults`], each written atomically (`<name>.tmp`, then rename), each
//! from a serde row struct whose fields give its header ([`columns`]). Floats use Rust's
//! shortest round-trip `Display`; +inf is written `inf`; absent values are empty.

use std::io;
use std::path::Path;

use serde::Serialize;

use super::{DetectError, DetectResults};

mod columns;
use columns::{header_of, Iv, Num, OptNum};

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

/// One row per mode, damper and loss level of the held-out detectors (heldout.csv).
#[derive(Serialize, Default)]
struct HeldoutRow {
    mode: &'static str,
    damper: String,
    feature: String,
    direction: Num,
    threshold: Num,
    pfa_target: Num,
    reduction: Num,
    n_test: usize,
    n_drawn_test: usize,
    auc: Iv,
    pd: Iv,
    monitor_pd: Iv,
    pfa: Iv,
    min_loss: Iv,
    min_loss_isotonic: Iv,
    monitor_min_loss: Iv,
}

fn heldout_rows(r: &DetectResults) -> Vec<HeldoutRow> {
    let mut rows = Vec::new();
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for d in &m.detectors {
            for l in &d.levels {
                rows.push(HeldoutRow {
                    mode: m.mode.key(),
                    damper: d.damper.to_string(),
                    feature: d.feature.clone(),
                    direction: Num(d.direction),
                    threshold: Num(d.threshold),
                    pfa_target: Num(h.options.pfa),
                    reduction: Num(l.reduction),
                    n_test: l.n_test,
                    n_drawn_test: d.n_drawn_test,
                    auc: (&l.auc).into(),
                    pd: (&l.pd).into(),
                    monitor_pd: (&l.monitor_pd).into(),
                    pfa: (&d.pfa).into(),
                    min_loss: (&d.min_loss).into(),
                    min_loss_isotonic: (&d.min_loss_isotonic).into(),
                    monitor_min_loss: (&d.monitor_min_loss).into(),
                });
            }
        }
    }
    rows
}

/// The probit Pd curve of each mode's detector per damper, and its isotonic check, at the
/// reported losses (heldout_curve.csv).
#[derive(Serialize, Default)]
struct CurveRow {
    mode: &'static str,
    damper: String,
    feature: String,
    loss: Num,
    pd: Iv,
    pd_isotonic: Iv,
}

fn heldout_curve_rows(r: &DetectResults) -> Vec<CurveRow> {
    let mut rows = Vec::new();
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for d in &m.detectors {
            for ((loss, pd), (_, iso)) in d.curve.iter().zip(&d.curve_isotonic) {
                rows.push(CurveRow {
                    mode: m.mode.key(),
                    damper: d.damper.to_string(),
                    feature: d.feature.clone(),
                    loss: Num(*loss),
                    pd: pd.into(),
                    pd_isotonic: iso.into(),
                });
            }
        }
    }
    rows
}

/// One row per mode: the jointly calibrated monitor (heldout_monitor.csv).
#[derive(Serialize, Default)]
struct MonitorRow {
    mode: &'static str,
    pfa_target: Num,
    monitor_content: Num,
    confidence: Num,
    folds: usize,
    unit: String,
    units_train: usize,
    units_test: usize,
    healthy_test: usize,
    interval_method: String,
    monitor_pfa: Iv,
    uncalibrated_pfa: Iv,
}

fn heldout_monitor_rows(r: &DetectResults) -> Vec<MonitorRow> {
    let Some(h) = &r.heldout else {
        return Vec::new();
    };
    h.modes
        .iter()
        .map(|m| MonitorRow {
            mode: m.mode.key(),
            pfa_target: Num(h.options.pfa),
            monitor_content: Num(m.monitor_content),
            confidence: Num(h.confidence),
            folds: h.folds,
            unit: h.unit.clone(),
            units_train: h.units_train,
            units_test: h.units_test,
            healthy_test: h.healthy_test,
            interval_method: h.method.clone(),
            monitor_pfa: (&m.monitor_pfa).into(),
            uncalibrated_pfa: (&m.uncalibrated_pfa).into(),
        })
        .collect()
}

/// Isolation per mode and level: the share detected by the monitor and the accuracy of naming
/// the damper among those (`overall` pooled over levels; `healthy_recall` the classifier's
/// healthy class, apart) (heldout_isolation.csv).
#[derive(Serialize, Default)]
struct HeldoutIsolationRow {
    mode: &'static str,
    level: String,
    dampers: usize,
    detected: Iv,
    conditional_accuracy: Iv,
}

fn heldout_isolation_rows(r: &DetectResults) -> Vec<HeldoutIsolationRow> {
    let mut rows = Vec::new();
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        let row = |level: String, detected: Iv, accuracy: &super::Interval| HeldoutIsolationRow {
            mode: m.mode.key(),
            level,
            dampers: m.detectors.len(),
            detected,
            conditional_accuracy: accuracy.into(),
        };
        for l in &m.isolation {
            let level = Num(l.reduction).to_string();
            rows.push(row(level, (&l.detected).into(), &l.conditional_accuracy));
        }
        let none = Iv(Num(f64::NAN), Num(f64::NAN), Num(f64::NAN));
        rows.push(row("overall".into(), none, &m.isolation_conditional));
        rows.push(row("healthy_recall".into(), none, &m.healthy_recall));
    }
    rows
}

/// Decisions from the mean of N windows: per mode, N, damper and tested level
/// (heldout_aggregation.csv).
#[derive(Serialize, Default)]
struct AggregationRow {
    mode: &'static str,
    windows: usize,
    healthy_decisions: usize,
    damper: String,
    reduction: Num,
    monitor_pfa: Iv,
    pfa: Iv,
    pd: Iv,
    monitor_pd: Iv,
    min_loss: Iv,
}

fn heldout_aggregation_rows(r: &DetectResults) -> Vec<AggregationRow> {
    let mut rows = Vec::new();
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for a in &m.aggregation {
            for d in &a.dampers {
                for (reduction, pd, mpd) in &d.pd {
                    rows.push(AggregationRow {
                        mode: m.mode.key(),
                        windows: a.windows,
                        healthy_decisions: a.decisions,
                        damper: d.damper.to_string(),
                        reduction: Num(*reduction),
                        monitor_pfa: (&a.monitor_pfa).into(),
                        pfa: (&d.pfa).into(),
                        pd: pd.into(),
                        monitor_pd: mpd.into(),
                        min_loss: (&d.min_loss).into(),
                    });
                }
            }
        }
    }
    rows
}

/// The per-vehicle baseline from 1, 2, 4 and all other sections (0 = all)
/// (heldout_history.csv).
#[derive(Serialize, Default)]
struct HistoryRow {
    mode: &'static str,
    baseline_sections: usize,
    damper: String,
    monitor_pfa: Iv,
    pfa: Iv,
    min_loss: Iv,
}

fn heldout_history_rows(r: &DetectResults) -> Vec<HistoryRow> {
    let mut rows = Vec::new();
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for hist in &m.history {
            for (damper, pfa, loss) in &hist.dampers {
                rows.push(HistoryRow {
                    mode: m.mode.key(),
                    baseline_sections: hist.sections,
                    damper: damper.to_string(),
                    monitor_pfa: (&hist.monitor_pfa).into(),
                    pfa: pfa.into(),
                    min_loss: loss.into(),
                });
            }
        }
    }
    rows
}

/// The exploratory ROC curves, point by point (roc.csv).
#[derive(Serialize, Default)]
struct RocRow {
    feature: String,
    config: u32,
    label: String,
    fpr: Num,
    tpr: Iv,
    threshold: Num,
    pair: String,
}

fn roc_rows(r: &DetectResults) -> Vec<RocRow> {
    let mut rows = Vec::new();
    for f in &r.features {
        let Some(roc) = &f.roc else { continue };
        let (name, pair) = (f.kind.name(), f.kind.pair());
        for i in 0..roc.fpr.len() {
            let (lo, hi) = f
                .roc_band
                .as_ref()
                .and_then(|b| b.get(i).copied())
                .unwrap_or((f64::NAN, f64::NAN));
            rows.push(RocRow {
                feature: name.clone(),
                config: f.config,
                label: f.label.clone(),
                fpr: Num(roc.fpr[i]),
                tpr: Iv(Num(roc.tpr[i]), Num(lo), Num(hi)),
                threshold: Num(roc.thresholds[i]),
                pair: pair.clone(),
            });
        }
    }
    rows
}

/// The exploratory AUC of every feature and configuration (auc.csv).
#[derive(Serialize, Default)]
struct AucRow {
    feature: String,
    config: u32,
    label: String,
    damper: String,
    reduction: OptNum,
    auc: Iv,
    pair: String,
    n_pos: usize,
    n_neg: usize,
}

fn auc_rows(r: &DetectResults) -> Vec<AucRow> {
    r.features
        .iter()
        .map(|f| AucRow {
            feature: f.kind.name(),
            config: f.config,
            label: f.label.clone(),
            damper: damper_name(f.fault),
            reduction: OptNum(f.fault.reduction()),
            auc: (&f.auc_ci).into(),
            pair: f.kind.pair(),
            n_pos: f.n_pos,
            n_neg: f.n_neg,
        })
        .collect()
}

/// The damper of a configuration, empty for healthy and multi-damper ones.
fn damper_name(kind: super::ConfigKind) -> String {
    kind.damper().map(|d| d.to_string()).unwrap_or_default()
}

/// Every plain feature as a held-out detector of each damper, per tested level
/// (sensitivity.csv).
#[derive(Serialize, Default)]
struct SensitivityRow {
    mode: &'static str,
    damper: String,
    feature: String,
    direction: Num,
    threshold: Num,
    pfa_target: Num,
    reduction: Num,
    pd: Iv,
    pfa: Iv,
}

fn sensitivity_rows(r: &DetectResults) -> Vec<SensitivityRow> {
    let mut rows = Vec::new();
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for f in &m.features {
            for (reduction, pd) in &f.levels {
                rows.push(SensitivityRow {
                    mode: m.mode.key(),
                    damper: f.damper.to_string(),
                    feature: f.feature.clone(),
                    direction: Num(f.direction),
                    threshold: Num(f.threshold),
                    pfa_target: Num(h.options.pfa),
                    reduction: Num(*reduction),
                    pd: pd.into(),
                    pfa: (&f.pfa).into(),
                });
            }
        }
    }
    rows
}

/// Every plain feature's smallest detectable loss, held out (min_detectable.csv).
#[derive(Serialize, Default)]
struct MinDetectableRow {
    mode: &'static str,
    damper: String,
    feature: String,
    pd_target: Num,
    pfa_target: Num,
    min_loss: Iv,
}

fn min_detectable_rows(r: &DetectResults) -> Vec<MinDetectableRow> {
    let mut rows = Vec::new();
    let Some(h) = &r.heldout else { return rows };
    for m in &h.modes {
        for f in &m.features {
            rows.push(MinDetectableRow {
                mode: m.mode.key(),
                damper: f.damper.to_string(),
                feature: f.feature.clone(),
                pd_target: Num(h.options.pd_target),
                pfa_target: Num(h.options.pfa),
                min_loss: (&f.min_loss).into(),
            });
        }
    }
    rows
}

/// The paper's rule: its pooled false-alarm rate, then its rate per configuration
/// (paper_rule.csv).
#[derive(Serialize, Default)]
struct PaperRuleRow {
    rule: String,
    limits_m_s2: String,
    config: String,
    label: String,
    damper: String,
    reduction: OptNum,
    metric: &'static str,
    n: usize,
    alarms: usize,
    rate: Iv,
}

fn paper_rule_rows(r: &DetectResults) -> Vec<PaperRuleRow> {
    let mut rows = Vec::new();
    for rule in &r.paper_rule {
        let limits: Vec<String> = rule
            .limits
            .iter()
            .map(|(p, l)| format!("{p}={l}"))
            .collect();
        let limits = limits.join(";");
        rows.push(PaperRuleRow {
            rule: rule.rule.clone(),
            limits_m_s2: limits.clone(),
            config: String::new(),
            label: "healthy (pooled)".to_string(),
            damper: String::new(),
            reduction: OptNum(None),
            metric: "pfa",
            n: rule.n_healthy,
            alarms: rule.false_alarms,
            rate: Iv(
                Num(rule.false_alarm_rate),
                Num(rule.false_alarm_ci.lo),
                Num(rule.false_alarm_ci.hi),
            ),
        });
        for d in &rule.per_config {
            let metric = if d.fault == super::ConfigKind::Healthy {
                "pfa"
            } else {
                "pd"
            };
            rows.push(PaperRuleRow {
                rule: rule.rule.clone(),
                limits_m_s2: limits.clone(),
                config: d.config.to_string(),
                label: d.label.clone(),
                damper: damper_name(d.fault),
                reduction: OptNum(d.fault.reduction()),
                metric,
                n: d.n,
                alarms: d.alarms,
                rate: Iv(Num(d.rate), Num(d.rate_ci.lo), Num(d.rate_ci.hi)),
            });
        }
    }
    rows
}

/// The exploratory isolation's confusion matrices, overall and per loss level (confusion.csv).
#[derive(Serialize, Default)]
struct ConfusionRow {
    reduction: String,
    #[serde(rename = "true")]
    truth: String,
    predicted: String,
    count: usize,
    fraction: Iv,
}

fn confusion_rows(r: &DetectResults) -> Vec<ConfusionRow> {
    let mut rows = Vec::new();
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
                    rows.push(ConfusionRow {
                        reduction: level.clone(),
                        truth: iso.classes[t].to_string(),
                        predicted: iso.classes[p].to_string(),
                        count: n,
                        fraction: (&fr[t][p]).into(),
                    });
                }
            }
        };
    push("all".to_string(), &iso.confusion, &iso.fractions, false);
    for level in &iso.by_reduction {
        push(
            Num(level.reduction).to_string(),
            &level.confusion,
            &level.fractions,
            true,
        );
    }
    rows
}

/// The exploratory isolation's accuracy, overall and per loss level (isolation.csv).
#[derive(Serialize, Default)]
struct IsolationRow {
    reduction: String,
    n_test: usize,
    accuracy: Iv,
}

fn isolation_rows(r: &DetectResults) -> Vec<IsolationRow> {
    let mut rows = Vec::new();
    if let Some(iso) = &r.isolation {
        rows.push(IsolationRow {
            reduction: "all".to_string(),
            n_test: iso.n_test,
            accuracy: (&iso.accuracy_ci).into(),
        });
        for level in &iso.by_reduction {
            rows.push(IsolationRow {
                reduction: Num(level.reduction).to_string(),
                n_test: level.n_test,
                accuracy: (&level.accuracy_ci).into(),
            });
        }
    }
    rows
}

/// Write `rows` as CSV to `dir/name` under the header their struct implies, atomically
/// ([`crate::files::write_atomic`]).
fn write_csv<T: Serialize + Default>(
    dir: &Path,
    name: &str,
    rows: &[T],
) -> Result<(), DetectError> {
    let path = dir.join(name);
    let err = |source: io::Error| DetectError::Write {
        path: path.clone(),
        source,
    };
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.write_record(header_of::<T>())
        .map_err(|e| err(e.into()))?;
    for row in rows {
        w.serialize(row).map_err(|e| err(e.into()))?;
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
    let r = results;
    let [roc, auc, sensitivity, min_detectable, paper_rule, confusion, isolation, heldout, monitor, heldout_isolation, curve, aggregation, history] =
        OUTPUT_FILES;
    write_csv(dir, roc, &roc_rows(r))?;
    write_csv(dir, auc, &auc_rows(r))?;
    write_csv(dir, sensitivity, &sensitivity_rows(r))?;
    write_csv(dir, min_detectable, &min_detectable_rows(r))?;
    write_csv(dir, paper_rule, &paper_rule_rows(r))?;
    write_csv(dir, confusion, &confusion_rows(r))?;
    write_csv(dir, isolation, &isolation_rows(r))?;
    write_csv(dir, heldout, &heldout_rows(r))?;
    write_csv(dir, monitor, &heldout_monitor_rows(r))?;
    write_csv(dir, heldout_isolation, &heldout_isolation_rows(r))?;
    write_csv(dir, curve, &heldout_curve_rows(r))?;
    write_csv(dir, aggregation, &heldout_aggregation_rows(r))?;
    write_csv(dir, history, &heldout_history_rows(r))?;
    Ok(())
}
