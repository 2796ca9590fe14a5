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
//! # Features (higher score = fault)
//! * `B11` — a point's RMS acceleration (m/s²);
//! * `B11/B21` — the ratio of two points' RMS, for every ordered pair (x/0 is +inf, 0/0 is 1);
//! * `best2` — for each unordered pair a Fisher linear discriminant on (ln a, ln b), trained per
//!   fault configuration on the even realizations and scored on the odd ones; the pair with the
//!   best held-out AUC is reported, named in [`FeatureResult::kind`] and the `pair` column. Its
//!   AUC, ROC and Pd are those of the odd (held-out) realizations; because the pair is chosen on
//!   the same held-out data, its AUC is slightly optimistic when pairs are close.
//!
//! Points and ratios use every row; `best2` uses only odd realizations, so its `n_pos`/`n_neg`
//! differ. An AUC below 0.5 means the feature falls with the fault; the one-sided alarm rule
//! below then detects nothing.
//!
//! # ROC, AUC and the threshold rule
//! The ROC curve is exactly scikit-learn's `roc_curve(y, score, drop_intermediate=False)`: one
//! point per distinct score, thresholds descending, a first point (0, 0) at threshold +inf. The
//! AUC is scikit-learn's `roc_auc_score`: the Mann–Whitney U over n_pos·n_neg, ties counting half.
//!
//! **Pd at Pfa p.** The alarm rule is *score > t*. The threshold t is one of the healthy scores:
//! the smallest one whose empirical false-alarm rate #(healthy > t)/n_neg is ≤ p (so the rate is as
//! large as allowed, never above p; the count limit is ⌊p·n_neg + 1e-9⌋ to absorb rounding of
//! p·n_neg). Pd is #(faulty > t)/n_pos. The achieved false-alarm rate is reported with it.
//!
//! **Minimum detectable loss.** Per damper and feature: the smallest tested reduction whose Pd at
//! `sensitivity_pfa` reaches `pd_target`, and a linear interpolation of Pd against reduction
//! between it and the next lower tested level (or, below the lowest level, the point
//! (0, achieved false-alarm rate), since a zero reduction is the healthy vehicle).
//!
//! # The paper's rule
//! Alarm when a point's RMS exceeds its upper limit of the normal operating area (given in
//! [`DetectOptions::paper_limits`]), and `any` = alarm when any of the given points does.
//!
//! # Isolation
//! Classes: healthy and each damper that appears in a single-damper fault (all its reduction
//! levels pooled; multi-damper rows are left out). A Gaussian classifier with a pooled covariance
//! (linear discriminant analysis, equal priors) on ln RMS of all points is trained on the even
//! realizations and tested on the odd ones. The pooled covariance Σ is regularised as
//! Σ + λI with λ = 1e-6·tr(Σ)/d + 1e-12 (d = number of points), so identical or collinear points
//! do not make it singular. ln RMS uses max(RMS, f64::MIN_POSITIVE) so a zero RMS stays finite.

mod isolation;
mod lda;
mod output;
mod roc;
mod runs;

use std::collections::BTreeMap;
use std::path::PathBuf;

use rayon::prelude::*;
use serde::Serialize;

pub use isolation::{IsoClass, IsolationResult, ReductionIsolation};
pub use output::{write_outputs, OUTPUT_FILES};
pub use roc::{auc, operating_point, roc_curve, OperatingPoint, RocCurve};
pub use runs::{config_label, read_runs, ConfigKind, Damper, RunRow, RunTable, LEADING_COLUMNS};

/// Everything that can go wrong in this module; each variant carries the facts.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// The file could not be opened or read.
    #[error("{}: cannot read: {source}", .path.display())]
    Io {
        /// File that failed.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The CSV reader failed (an I/O error in mid-file).
    #[error("{} line {line}: {source}", .path.display())]
    Csv {
        /// File being read.
        path: PathBuf,
        /// 1-based line where the failure was noticed.
        line: u64,
        /// The underlying error.
        source: csv::Error,
    },
    /// The file is empty: not even a header line.
    #[error("{}: the file is empty (expected a header line starting with \"config\")", .path.display())]
    NoHeader {
        /// File being read.
        path: PathBuf,
    },
    /// The header ends before a required leading column.
    #[error("{} line {line}: missing column \"{expected}\" (column {index})", .path.display())]
    MissingColumn {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// 1-based column position.
        index: usize,
        /// The column that should be there.
        expected: &'static str,
    },
    /// A leading column has the wrong name.
    #[error("{} line {line}: column {index} should be \"{expected}\", found \"{found}\"", .path.display())]
    MisnamedColumn {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// 1-based column position.
        index: usize,
        /// The column that should be there.
        expected: &'static str,
        /// What the header has instead.
        found: String,
    },
    /// No measurement-point columns after `speed_kmh`.
    #[error("{} line {line}: no point columns after \"speed_kmh\"", .path.display())]
    NoPoints {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
    },
    /// A point column has an empty name.
    #[error("{} line {line}: column {index} has an empty name", .path.display())]
    EmptyColumnName {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// 1-based column position.
        index: usize,
    },
    /// Two columns share a name.
    #[error("{} line {line}: column \"{column}\" appears twice", .path.display())]
    DuplicateColumn {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// The repeated name.
        column: String,
    },
    /// A field is not valid UTF-8.
    #[error("{} line {line}: column {index} is not valid UTF-8", .path.display())]
    NotUtf8 {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column position.
        index: usize,
    },
    /// A row has the wrong number of fields (e.g. a truncated last line).
    #[error("{} line {line}: expected {expected} fields, found {found} (truncated or malformed row)", .path.display())]
    FieldCount {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Number of header columns.
        expected: usize,
        /// Number of fields in the row.
        found: usize,
    },
    /// An integer column (config, realization, window) does not hold a non-negative integer.
    #[error("{} line {line}: column \"{column}\": \"{text}\" is not a non-negative integer", .path.display())]
    BadInteger {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// A real-valued column is unparsable, NaN or infinite.
    #[error("{} line {line}: column \"{column}\": \"{text}\" is not a finite number", .path.display())]
    BadNumber {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// An RMS, sigma or speed value is negative.
    #[error("{} line {line}: column \"{column}\": \"{text}\" is negative", .path.display())]
    Negative {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// A damping factor is outside [0, 1].
    #[error("{} line {line}: column \"{column}\": damping factor \"{text}\" is outside [0, 1]", .path.display())]
    DampingOutOfRange {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// The same (config, realization, window) appears twice.
    #[error("{} line {line}: config {config}, realization {realization}, window {window} already appeared on line {first_line}", .path.display())]
    DuplicateRow {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the repeat.
        line: u64,
        /// 1-based line of the first occurrence.
        first_line: u64,
        /// Configuration id.
        config: u32,
        /// Realization index.
        realization: u64,
        /// Window index.
        window: u32,
    },
    /// Rows with the same config id carry different damping factors.
    #[error("{} line {line}: config {config} has damping factors different from line {first_line}", .path.display())]
    InconsistentConfig {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the disagreeing row.
        line: u64,
        /// 1-based line that first defined the config.
        first_line: u64,
        /// Configuration id.
        config: u32,
    },
    /// The file has a header but no data rows.
    #[error("{}: no data rows after the header", .path.display())]
    Empty {
        /// File being read.
        path: PathBuf,
    },
    /// An in-memory table row has a different number of RMS values than points.
    #[error("run table row {row}: {found} RMS values for {expected} points")]
    RowWidth {
        /// 0-based row index.
        row: usize,
        /// Number of points.
        expected: usize,
        /// Number of RMS values in the row.
        found: usize,
    },
    /// An in-memory table holds a value the file reader would have rejected.
    #[error("run table row {row}: {field} = {value} is invalid (RMS, sigma and speed must be finite and ≥ 0, damping in [0, 1])")]
    InvalidValue {
        /// 0-based row index.
        row: usize,
        /// Field or point name.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// An in-memory table has no points or no rows, or duplicate point names.
    #[error("run table: {what}")]
    BadTable {
        /// What is wrong.
        what: &'static str,
    },
    /// Rows of one config id disagree on damping factors (in-memory table).
    #[error("run table: config {config} appears with different damping factors")]
    ConfigMismatch {
        /// Configuration id.
        config: u32,
    },
    /// No healthy row: there is nothing to measure false alarms on.
    #[error("no healthy rows (all four damping factors = 1): false-alarm rates need a healthy population")]
    NoHealthy,
    /// An option is out of range.
    #[error("option {name} = {value} is out of range ({expected})")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        expected: &'static str,
    },
    /// The isolation classifier could not be fitted.
    #[error("isolation classifier: the regularised pooled covariance is not positive definite")]
    Singular,
    /// An output file could not be written.
    #[error("{}: cannot write: {source}", .path.display())]
    Write {
        /// File being written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Analysis options.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectOptions {
    /// False-alarm rates at which Pd and thresholds are reported (each in [0, 1)).
    pub pfas: Vec<f64>,
    /// Detection probability that defines the minimum detectable reduction (in (0, 1]).
    pub pd_target: f64,
    /// False-alarm rate used for sensitivity curves and the minimum detectable reduction.
    pub sensitivity_pfa: f64,
    /// Upper limit of the normal operating area per point name, m/s² (the paper's rule).
    pub paper_limits: Vec<(String, f64)>,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            pfas: vec![0.01, 0.05],
            pd_target: 0.9,
            sensitivity_pfa: 0.05,
            paper_limits: Vec::new(),
        }
    }
}

impl DetectOptions {
    /// Check every option's range.
    pub fn validate(&self) -> Result<(), DetectError> {
        let rate = |name, value: f64| {
            if (0.0..1.0).contains(&value) {
                Ok(())
            } else {
                Err(DetectError::BadOption {
                    name,
                    value,
                    expected: "0 <= pfa < 1",
                })
            }
        };
        for (i, &p) in self.pfas.iter().enumerate() {
            rate("pfas", p)?;
            if self.pfas[..i].contains(&p) {
                return Err(DetectError::BadOption {
                    name: "pfas",
                    value: p,
                    expected: "each pfa listed once",
                });
            }
        }
        rate("sensitivity_pfa", self.sensitivity_pfa)?;
        if !(self.pd_target > 0.0 && self.pd_target <= 1.0) {
            return Err(DetectError::BadOption {
                name: "pd_target",
                value: self.pd_target,
                expected: "0 < pd_target <= 1",
            });
        }
        for (_, limit) in &self.paper_limits {
            if !(limit.is_finite() && *limit >= 0.0) {
                return Err(DetectError::BadOption {
                    name: "paper_limits",
                    value: *limit,
                    expected: "finite and >= 0 m/s²",
                });
            }
        }
        Ok(())
    }
}

/// One damping configuration found in the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConfigSummary {
    /// Configuration id from the table.
    pub config: u32,
    /// Damping factors c11, c12, c21, c22 (1 = healthy).
    pub damping: [f64; 4],
    /// Healthy, single-damper fault or multi.
    pub kind: ConfigKind,
    /// Human label: `healthy`, `c11=0.50`, `multi:c11=0.50,c22=0.75`.
    pub label: String,
    /// Number of rows (samples).
    pub n_rows: usize,
}

/// Which detection feature a result is for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum Feature {
    /// One point's RMS.
    Point(String),
    /// RMS of `numerator` over RMS of `denominator`.
    Ratio {
        /// Point on top.
        numerator: String,
        /// Point below.
        denominator: String,
    },
    /// Fisher discriminant on (ln a, ln b), the best pair for this configuration.
    Best2 {
        /// First point of the pair (in table order).
        a: String,
        /// Second point of the pair.
        b: String,
    },
}

impl Feature {
    /// The feature name used in the CSV files: `B11`, `B11/B21` or `best2`.
    pub fn name(&self) -> String {
        match self {
            Feature::Point(p) => p.clone(),
            Feature::Ratio {
                numerator,
                denominator,
            } => format!("{numerator}/{denominator}"),
            Feature::Best2 { .. } => "best2".to_string(),
        }
    }

    /// The pair behind `best2` as `B11+B21` (empty for other features).
    pub fn pair(&self) -> String {
        match self {
            Feature::Best2 { a, b } => format!("{a}+{b}"),
            _ => String::new(),
        }
    }
}

/// Detection statistics of one feature for one fault configuration against the healthy rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureResult {
    /// The feature.
    pub kind: Feature,
    /// Fault configuration id.
    pub config: u32,
    /// Its label.
    pub label: String,
    /// Its kind (single-damper faults carry damper and reduction).
    pub fault: ConfigKind,
    /// Faulty samples scored.
    pub n_pos: usize,
    /// Healthy samples scored.
    pub n_neg: usize,
    /// Area under the ROC curve (ties count half).
    pub auc: f64,
    /// Operating points at each of [`DetectOptions::pfas`], same order.
    pub at_pfa: Vec<OperatingPoint>,
    /// Operating point at [`DetectOptions::sensitivity_pfa`].
    pub at_sensitivity_pfa: OperatingPoint,
    /// The ROC curve (kept for point and `best2` features only).
    pub roc: Option<RocCurve>,
}

/// One tested reduction level on a sensitivity curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensitivityPoint {
    /// Configuration id.
    pub config: u32,
    /// Damping reduction (1 − factor).
    pub reduction: f64,
    /// The operating point at the sensitivity false-alarm rate.
    pub op: OperatingPoint,
    /// For `best2`: the pair used at this level (`B11+B21`), else empty.
    pub pair: String,
}

/// Pd against reduction for one damper and one feature, with the minimum detectable reduction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensitivityCurve {
    /// The damper.
    pub damper: Damper,
    /// Feature name (`B11`, `B11/B21`, `best2`).
    pub feature: String,
    /// Tested levels in increasing reduction.
    pub points: Vec<SensitivityPoint>,
    /// Smallest tested reduction with Pd ≥ pd_target at the sensitivity Pfa, if any.
    pub min_reduction_tested: Option<f64>,
    /// Linearly interpolated reduction at which Pd reaches pd_target, if any level reaches it.
    pub min_reduction_interpolated: Option<f64>,
}

/// Alarms of the paper's rule on one configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RuleDetection {
    /// Configuration id.
    pub config: u32,
    /// Its label.
    pub label: String,
    /// Its kind.
    pub fault: ConfigKind,
    /// Samples.
    pub n: usize,
    /// Samples that raised an alarm.
    pub alarms: usize,
    /// alarms / n (Pd for a fault, false-alarm rate for a healthy configuration).
    pub rate: f64,
}

/// The paper's fixed-limit rule for one point or for `any` point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PaperRuleResult {
    /// Point name, or `any` for the OR over every given point.
    pub rule: String,
    /// The limits used, m/s².
    pub limits: Vec<(String, f64)>,
    /// Healthy samples (pooled).
    pub n_healthy: usize,
    /// Healthy samples that raised an alarm.
    pub false_alarms: usize,
    /// false_alarms / n_healthy.
    pub false_alarm_rate: f64,
    /// Per configuration (healthy ones included), by config id.
    pub per_config: Vec<RuleDetection>,
}

/// Everything [`analyze`] found, in typed form for the report and the CLI.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectResults {
    /// Point names, in table order.
    pub points: Vec<String>,
    /// The options used.
    pub options: DetectOptions,
    /// Every configuration, by config id.
    pub configs: Vec<ConfigSummary>,
    /// Healthy samples (pooled over healthy configurations).
    pub n_healthy: usize,
    /// Per fault configuration (by id) and feature (points, ratios, best2).
    pub features: Vec<FeatureResult>,
    /// Pd against reduction per damper and feature (single-damper faults).
    pub sensitivity: Vec<SensitivityCurve>,
    /// The paper's rule: one entry per known point in `paper_limits`, then `any`.
    pub paper_rule: Vec<PaperRuleResult>,
    /// Which damper failed; `None` when the table has no single-damper fault or no even/odd split.
    pub isolation: Option<IsolationResult>,
    /// Things skipped and why (for the CLI to print).
    pub warnings: Vec<String>,
}

impl DetectResults {
    /// The result of feature `name` (`B11`, `B11/B21`, `best2`) for configuration `config`.
    pub fn feature(&self, name: &str, config: u32) -> Option<&FeatureResult> {
        self.features
            .iter()
            .find(|f| f.config == config && f.kind.name() == name)
    }
}

/// ln of an RMS value, kept finite for a zero RMS.
fn ln_rms(x: f64) -> f64 {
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
        for (name, &d) in crate::model::DampingFactors::NAMES.iter().zip(&row.damping) {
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
    let mut damping_of: BTreeMap<u32, [f64; 4]> = BTreeMap::new();
    let mut rows_of: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, row) in table.rows.iter().enumerate() {
        let d = damping_of.entry(row.config).or_insert(row.damping);
        if *d != row.damping {
            return Err(DetectError::ConfigMismatch { config: row.config });
        }
        rows_of.entry(row.config).or_default().push(i);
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
            damping: *damping,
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

/// How a point or ratio feature is computed from a row's RMS values.
#[derive(Clone, Copy)]
enum Score {
    Point(usize),
    Ratio(usize, usize),
}

impl Score {
    fn eval(self, rms: &[f64]) -> f64 {
        match self {
            Score::Point(i) => rms[i],
            Score::Ratio(i, j) => ratio(rms[i], rms[j]),
        }
    }
}

/// The point and ratio features, in output order.
fn plain_features(points: &[String]) -> Vec<(Feature, Score)> {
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

fn evaluate(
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
fn best2(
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

fn sensitivity_curves(features: &[FeatureResult], opts: &DetectOptions) -> Vec<SensitivityCurve> {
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

fn paper_rule(
    table: &RunTable,
    groups: &Groups,
    opts: &DetectOptions,
    warnings: &mut Vec<String>,
) -> Vec<PaperRuleResult> {
    // (point index, point name, limit in m/s²)
    type Limit = (usize, String, f64);
    let mut known: Vec<Limit> = Vec::new();
    for (name, limit) in &opts.paper_limits {
        match table.points.iter().position(|p| p == name) {
            Some(i) => known.push((i, name.clone(), *limit)),
            None => warnings.push(format!(
                "paper rule: no point \"{name}\" in the table (points: {}); limit ignored",
                table.points.join(" ")
            )),
        }
    }
    if known.is_empty() {
        return Vec::new();
    }
    let mut rules: Vec<(String, Vec<Limit>)> = known
        .iter()
        .map(|k| (k.1.clone(), vec![k.clone()]))
        .collect();
    rules.push(("any".to_string(), known));
    rules
        .into_iter()
        .map(|(rule, limits)| {
            let alarm = |r: usize| limits.iter().any(|&(i, _, l)| table.rows[r].rms[i] > l);
            let false_alarms = groups.healthy.iter().filter(|&&r| alarm(r)).count();
            let per_config = groups
                .configs
                .iter()
                .map(|c| {
                    let rows = &groups.rows_of[&c.config];
                    let alarms = rows.iter().filter(|&&r| alarm(r)).count();
                    RuleDetection {
                        config: c.config,
                        label: c.label.clone(),
                        fault: c.kind,
                        n: rows.len(),
                        alarms,
                        rate: alarms as f64 / rows.len() as f64,
                    }
                })
                .collect();
            PaperRuleResult {
                rule,
                limits: limits.into_iter().map(|(_, n, l)| (n, l)).collect(),
                n_healthy: groups.healthy.len(),
                false_alarms,
                false_alarm_rate: false_alarms as f64 / groups.healthy.len() as f64,
                per_config,
            }
        })
        .collect()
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
    let plain = plain_features(&table.points);
    let neg_scores: Vec<Vec<f64>> = plain
        .iter()
        .map(|(_, f)| {
            groups
                .healthy
                .iter()
                .map(|&r| f.eval(&table.rows[r].rms))
                .collect()
        })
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
                    let pos: Vec<f64> = rows.iter().map(|&r| f.eval(&table.rows[r].rms)).collect();
                    let keep_roc = matches!(kind, Feature::Point(_));
                    evaluate(kind.clone(), summary, neg, &pos, opts, keep_roc)
                })
                .collect();
            let warning = match best2(table, &ln, &groups.healthy, rows, summary, opts) {
                Ok(b) => {
                    out.push(b);
                    None
                }
                Err(w) => Some(w),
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
    let sensitivity = sensitivity_curves(&features, opts);
    let paper_rule = paper_rule(table, &groups, opts, &mut warnings);
    let isolation =
        isolation::isolate(table, &ln, &groups.configs, &groups.rows_of, &mut warnings)?;
    Ok(DetectResults {
        points: table.points.clone(),
        options: opts.clone(),
        configs: groups.configs.clone(),
        n_healthy: groups.healthy.len(),
        features,
        sensitivity,
        paper_rule,
        isolation,
        warnings,
    })
}

/// Keeps only the columns named in `keep` (in table order); all when none match.
pub fn select_points(table: &RunTable, keep: &[&str]) -> RunTable {
    let idx: Vec<usize> = table
        .points
        .iter()
        .enumerate()
        .filter(|(_, p)| keep.contains(&p.as_str()))
        .map(|(i, _)| i)
        .collect();
    if idx.is_empty() {
        return table.clone();
    }
    let mut t = table.clone();
    t.points = idx.iter().map(|&i| table.points[i].clone()).collect();
    for r in &mut t.rows {
        r.rms = idx.iter().map(|&i| r.rms[i]).collect();
    }
    t
}

/// The analysis of `roc` and `study`: the paper's four instrumented points (one side of the
/// front bogie) when the table has them, with the paper's rule at the upper limits of Fig. 13's
/// normal operating areas; returns the table as analysed and its results.
pub fn analyze_paper_points(full: &RunTable) -> Result<(RunTable, DetectResults), DetectError> {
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
        ..DetectOptions::default()
    };
    let res = analyze(&table, &opts)?;
    Ok((table, res))
}

#[cfg(test)]
mod tests;
