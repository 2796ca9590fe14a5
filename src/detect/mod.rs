//! Detection statistics on a table of runs: ROC, AUC, Pd at a false-alarm rate, the smallest
//! detectable damper loss, the paper's fixed-limit rule, and which damper failed.
//!
//! This module owns the statistics only. It reads `runs.csv` ([`read_runs`]), computes typed
//! results ([`analyze`] → [`DetectResults`]) and writes them as CSV files ([`write_outputs`]).
//! It must not simulate, touch the GPU or print: the sweep produces the table, the CLI prints, the
//! report draws from [`DetectResults`].
//!
//! # Samples and classes
//! Every row of the table (one window of one track realization under one damping configuration)
//! is one sample. A configuration is *healthy* when all four damping factors are 1, a
//! *single-damper fault* when exactly one is below 1 (reduction = 1 − factor, rounded to 1e-12 so
//! that 1 − 0.9 reads 0.1) and *multi* otherwise. All healthy rows, pooled over healthy
//! configurations, are the negative class for every fault configuration.
//!
//! # Two layers
//! **Descriptive** ([`analyze`]'s per-configuration results): every feature's AUC and ROC curve
//! on all rows, which choose nothing, each with a 95 % interval from a two-stage cluster
//! bootstrap (vehicles, then track realizations within them; every configuration and window of
//! a realization resampled together; estimate ± t × SE with fewer than 10 units). No threshold is
//! set here. **Held out** ([`held_out`], [`DetectResults::heldout`]): every choice (feature,
//! direction, discriminant, threshold) made on training units, every Pd, Pfa, AUC and smallest
//! detectable loss measured on the others, with intervals that redo the choices per replicate.
//!
//! # Features (higher score = fault)
//! * `B11` — a point's RMS acceleration (m/s²);
//! * `B11/B21` — the ratio of two points' RMS, for every ordered pair (x/0 is +inf, 0/0 is 1);
//! * `best2` — for each unordered pair a Fisher linear discriminant on (ln a, ln b), trained per
//!   fault configuration on the even realizations; the pair with the best AUC on those is
//!   chosen (named in [`FeatureResult::kind`] and the `pair` column) and its AUC and ROC are
//!   those of the odd realizations, held out from the fit and the choice.
//!
//! Points and ratios use every row; `best2` uses only odd realizations, so its `n_pos`/`n_neg`
//! differ. An AUC below 0.5 means the feature falls with the fault.
//!
//! # ROC and AUC
//! The ROC curve is exactly scikit-learn's `roc_curve(y, score, drop_intermediate=False)`: one
//! point per distinct score, thresholds descending, a first point (0, 0) at threshold +inf. The
//! AUC is scikit-learn's `roc_auc_score`: the Mann–Whitney U over n_pos·n_neg, ties counting half.
//! The band of a ROC point is the interval of the largest detection rate a replicate reaches at a
//! false-alarm rate no larger than the point's.
//!
//! # The paper's rule
//! Alarm when a point's RMS exceeds its upper limit of the normal operating area (given in
//! [`DetectOptions::paper_limits`]), and `any` = alarm when any of the given points does. The
//! limits are the paper's, not fitted here, so its rates are honest on all rows; they carry the
//! cluster-bootstrap interval.
//!
//! # Isolation
//! Classes: healthy and each damper that appears in a single-damper fault (all its reduction
//! levels pooled; multi-damper rows are left out). A Gaussian classifier with a pooled covariance
//! (linear discriminant analysis, equal priors) on ln RMS of all points is trained on the even
//! realizations and tested on the odd ones. The pooled covariance Σ is regularised as
//! Σ + λI with λ = 1e-6·tr(Σ)/d + 1e-12 (d = number of points), so identical or collinear points
//! do not make it singular. ln RMS uses max(RMS, f64::MIN_POSITIVE) so a zero RMS stays finite.
//! Its accuracies carry a bootstrap interval over the test realizations (the classifier fixed);
//! the held-out section's balanced accuracy, with equal priors stated, is the one to act on.

pub mod bogies;
pub(crate) mod bootstrap;
pub mod calibrate;
pub mod curve;
mod detector;
pub mod duty;
mod error;
pub mod explore;
mod features;
pub mod findings;
mod heldout;
mod isolation;
mod lda;
mod output;
mod paper_rule;
mod results;
mod roc;
mod runs;
pub mod score;
pub mod speed;

use std::collections::BTreeMap;

use rayon::prelude::*;

pub use curve::CURVE_LOSSES;
pub use detector::{
    apply, apply_scored, Achieved, Applied, BadDetectorFile, DamperDetector, DetectorFile,
    DetectorProblem, ModeDetector, RowAlarms,
};
pub use error::DetectError;
use features::{best2, evaluate, ln_rms, plain_features};
pub use heldout::{
    held_out, AggregateDamper, AggregationResult, DetectorResult, FeatureScore, HeldOut,
    HeldOutOptions, History, HistoryResult, Interval, IsolationLevel, LevelResult, Mode,
    ModeResult, AGGREGATE_WINDOWS, HISTORY_SECTIONS,
};
pub use heldout::{section_baselines, Baseline};
pub use isolation::{
    is_training_realization, IsoClass, IsolationResult, ReductionIsolation, ISOLATION_SPLIT,
};
pub use output::{write_outputs, OUTPUT_FILES};
use paper_rule::paper_rule;
pub use results::{
    ConfigSummary, DetectOptions, DetectResults, Feature, FeatureResult, PaperRuleResult,
    RuleDetection, Targets,
};
pub use roc::{auc, operating_point, roc_curve, OperatingPoint, RocCurve};
pub use runs::{
    baseline_keys, config_label, correlation_as_column, correlation_columns, read_runs,
    read_scored, ConfigKind, Damper, Labels, RunRow, RunTable, ScoredTable, LEADING_COLUMNS,
};
pub use score::ScoreDef;
pub use speed::{SpeedConditioning, SpeedSlope};

fn check_table(table: &RunTable) -> Result<(), DetectError> {
    if table.points.is_empty() {
        return Err(DetectError::BadTable { what: "no points" });
    }
    for (i, p) in table.points.iter().enumerate() {
        if table.points[..i].contains(p) {
            return Err(DetectError::BadTable {
                what: "duplicate point names",
            });
        }
    }
    if table.rows.is_empty() {
        return Err(DetectError::BadTable { what: "no rows" });
    }
    for (i, row) in table.rows.iter().enumerate() {
        if row.rms.len() != table.points.len() {
            return Err(DetectError::RowWidth {
                row: i,
                expected: table.points.len(),
                found: row.rms.len(),
            });
        }
        let bad = |field: &str, value: f64| DetectError::InvalidValue {
            row: i,
            field: field.to_string(),
            value,
        };
        for (name, d) in crate::model::DampingFactors::ALL_NAMES
            .iter()
            .zip(row.factors())
        {
            if !(0.0..=1.0).contains(&d) {
                return Err(bad(name, d));
            }
        }
        for (name, v) in [("sigma_mm", row.sigma_mm), ("speed_kmh", row.speed_kmh)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(name, v));
            }
        }
        for (name, &v) in table.points.iter().zip(&row.rms) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(name, v));
            }
        }
    }
    Ok(())
}

/// Rows of the table grouped by configuration.
struct Groups {
    configs: Vec<ConfigSummary>,
    rows_of: BTreeMap<u32, Vec<usize>>,
    healthy: Vec<usize>,
}

fn group(table: &RunTable) -> Result<Groups, DetectError> {
    let mut damping_of: BTreeMap<u32, [f64; 8]> = BTreeMap::new();
    let mut rows_of: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    let mut drawn: Vec<u32> = Vec::new();
    for (i, row) in table.rows.iter().enumerate() {
        let d = damping_of.entry(row.config).or_insert(row.factors());
        if *d != row.factors() {
            // A reduction drawn per run (one damper, its own amount each run) is not a level:
            // the held-out analysis reads it row by row, the per-configuration tables skip it.
            let one_damper = |x: &[f64; 8]| match ConfigKind::classify(x) {
                ConfigKind::Single { damper, .. } => Some(damper),
                _ => None,
            };
            if one_damper(d).is_none() || one_damper(d) != one_damper(&row.factors()) {
                return Err(DetectError::ConfigMismatch { config: row.config });
            }
            if !drawn.contains(&row.config) {
                drawn.push(row.config);
            }
        }
        rows_of.entry(row.config).or_default().push(i);
    }
    for c in &drawn {
        damping_of.remove(c);
    }
    let mut configs = Vec::new();
    let mut healthy = Vec::new();
    for (&config, damping) in &damping_of {
        let kind = ConfigKind::classify(damping);
        let rows = &rows_of[&config];
        if kind == ConfigKind::Healthy {
            healthy.extend_from_slice(rows);
        }
        configs.push(ConfigSummary {
            config,
            damping: [damping[0], damping[1], damping[2], damping[3]],
            kind,
            label: config_label(damping),
            n_rows: rows.len(),
        });
    }
    healthy.sort_unstable();
    Ok(Groups {
        configs,
        rows_of,
        healthy,
    })
}

/// Compute every detection statistic of the module docs from a table of runs.
///
/// Errors when the options are out of range, the table is inconsistent, or there is no healthy
/// row. Steps that cannot run (no odd realizations, no single-damper fault) are skipped and
/// listed in [`DetectResults::warnings`].
pub fn analyze(table: &RunTable, opts: &DetectOptions) -> Result<DetectResults, DetectError> {
    opts.validate()?;
    check_table(table)?;
    let groups = group(table)?;
    if groups.healthy.is_empty() {
        return Err(DetectError::NoHealthy);
    }
    let mut warnings = Vec::new();
    let ln: Vec<Vec<f64>> = table
        .rows
        .iter()
        .map(|r| r.rms.iter().map(|&x| ln_rms(x)).collect())
        .collect();
    let boot = bootstrap::Bootstrap::new(table, opts.bootstrap_replicates, 7);
    let scored = |f: &features::Score, rows: &[usize]| -> Vec<bootstrap::Scored> {
        rows.iter()
            .map(|&r| (f.eval(&table.rows[r].rms), boot.cluster_of[r]))
            .collect()
    };
    let plain = plain_features(&table.points);
    let neg_scores: Vec<Vec<bootstrap::Scored>> = plain
        .iter()
        .map(|(_, f)| scored(f, &groups.healthy))
        .collect();
    let faults: Vec<&ConfigSummary> = groups
        .configs
        .iter()
        .filter(|c| c.kind != ConfigKind::Healthy)
        .collect();
    let per_config: Vec<(Vec<FeatureResult>, Option<String>)> = faults
        .par_iter()
        .map(|summary| {
            let rows = &groups.rows_of[&summary.config];
            let mut out: Vec<FeatureResult> = plain
                .iter()
                .zip(&neg_scores)
                .map(|((kind, f), neg)| {
                    let pos = scored(f, rows);
                    let keep_roc = matches!(kind, Feature::Point(_));
                    evaluate(kind.clone(), summary, neg, &pos, &boot, keep_roc)
                })
                .collect();
            let warning = match best2(table, &ln, &groups.healthy, rows, summary, &boot) {
                Ok(b) => {
                    out.push(b);
                    None
                }
                Err(w) => Some(w.to_string()),
            };
            (out, warning)
        })
        .collect();
    let mut features = Vec::new();
    for (f, w) in per_config {
        features.extend(f);
        warnings.extend(w);
    }
    if faults.is_empty() {
        warnings.push("no fault configuration in the table: only the paper rule's false-alarm rate is computed".to_string());
    }
    let paper_rule = paper_rule(table, &groups, opts, &boot, &mut warnings);
    let isolation = isolation::isolate(
        table,
        &ln,
        &groups.configs,
        &groups.rows_of,
        &boot,
        &mut warnings,
    )?;
    let heldout = heldout::held_out(
        table,
        &HeldOutOptions {
            pfa: opts.sensitivity_pfa,
            pd_target: opts.pd_target,
            replicates: opts.bootstrap_replicates,
            seed: 1,
            set_discriminant: false,
            feature_table: true,
            decisions: true,
            history: opts.history,
            speed: opts.speed,
        },
    );
    if heldout.is_none() {
        warnings.push(
            "held-out analysis skipped: it needs at least two units (vehicles or realizations)"
                .to_string(),
        );
    }
    Ok(DetectResults {
        heldout,
        points: table.points.clone(),
        options: opts.clone(),
        configs: groups.configs.clone(),
        n_healthy: groups.healthy.len(),
        features,
        paper_rule,
        isolation,
        warnings,
        interval_method: boot.method(),
    })
}

/// Keeps only the columns named in `keep` (in table order); all when none match.
pub fn select_points(table: &RunTable, keep: &[&str]) -> RunTable {
    keep_points(table.clone(), keep)
}

/// [`select_points`] in place: the table is narrowed, not copied.
pub fn keep_points(mut table: RunTable, keep: &[&str]) -> RunTable {
    let idx: Vec<usize> = table
        .points
        .iter()
        .enumerate()
        .filter(|(_, p)| keep.contains(&p.as_str()))
        .map(|(i, _)| i)
        .collect();
    if idx.is_empty() {
        return table;
    }
    table.points = idx.iter().map(|&i| table.points[i].clone()).collect();
    for r in &mut table.rows {
        r.rms = idx.iter().map(|&i| r.rms[i]).collect();
    }
    table
}

/// The analysis of `roc` and `study`: the paper's four instrumented points (one side of the
/// front bogie) when the table has them, with the paper's rule at the upper limits of Fig. 13's
/// normal operating areas; returns the table as analysed and its results.
pub fn analyze_paper_points(
    full: &RunTable,
    targets: &Targets,
    history: History,
) -> Result<(RunTable, DetectResults), DetectError> {
    let names: Vec<&str> = crate::paper::POINTS
        .iter()
        .flat_map(|p| [p.0, p.1])
        .collect();
    let table = select_points(full, &names);
    let opts = DetectOptions {
        paper_limits: table
            .points
            .iter()
            .filter_map(|p| crate::paper::normal_area(p).map(|(_, hi)| (p.clone(), hi)))
            .collect(),
        sensitivity_pfa: targets.pfa,
        windows_per_day: targets.windows_per_day,
        history,
        ..DetectOptions::default()
    };
    let res = analyze(&table, &opts)?;
    Ok((table, res))
}

#[cfg(test)]
mod tests;
