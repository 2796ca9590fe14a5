//! What the analysis takes and returns: [`DetectOptions`] and the typed results
//! ([`DetectResults`] and its parts).
//!
//! Owns: the options and their range check, and the result structs that the CSV writer, the
//! report and the CLI read. It must not compute statistics.

use serde::Serialize;

use super::{ConfigKind, DetectError, Interval, IsolationResult, RocCurve};

/// Analysis options.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectOptions {
    /// Detection probability that defines the minimum detectable reduction (in (0, 1]).
    pub pd_target: f64,
    /// Target false-alarm rate of the held-out detectors and of the monitor.
    pub sensitivity_pfa: f64,
    /// Upper limit of the normal operating area per point name, m/s² (the paper's rule).
    pub paper_limits: Vec<(String, f64)>,
    /// Bootstrap replicates of the held-out analysis's intervals (0: none).
    pub bootstrap_replicates: usize,
    /// Usable windows a vehicle records per day (the duty of the per-year rates).
    pub windows_per_day: f64,
    /// Which sections a per-vehicle baseline may use.
    pub history: super::History,
    /// Whether the held-out detectors refer features to one speed.
    pub speed: super::SpeedConditioning,
}

/// What a user targets: the false-alarm rate (a fraction) and the duty of the per-year rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Targets {
    pub pfa: f64,
    pub windows_per_day: f64,
}

impl Default for Targets {
    fn default() -> Self {
        Targets {
            pfa: 0.05,
            windows_per_day: 24.0,
        }
    }
}

impl Targets {
    /// Checks both against their ranges (the flags' names in the message).
    pub fn validate(&self) -> Result<(), DetectError> {
        if !(self.pfa > 0.0 && self.pfa <= 0.5) {
            return Err(DetectError::BadOption {
                name: "pfa",
                value: self.pfa,
                expected: "a fraction with 0 < pfa <= 0.5 (0.05 is 5 %)",
            });
        }
        if !(self.windows_per_day > 0.0 && self.windows_per_day <= 10_000.0) {
            return Err(DetectError::BadOption {
                name: "windows_per_day",
                value: self.windows_per_day,
                expected: "0 < windows per day <= 10000",
            });
        }
        Ok(())
    }
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            pd_target: 0.9,
            sensitivity_pfa: 0.05,
            paper_limits: Vec::new(),
            bootstrap_replicates: 200,
            windows_per_day: 24.0,
            history: super::History::OtherSections,
            speed: super::SpeedConditioning::Linear,
        }
    }
}

impl DetectOptions {
    /// Check every option's range.
    pub fn validate(&self) -> Result<(), DetectError> {
        Targets {
            pfa: self.sensitivity_pfa,
            windows_per_day: self.windows_per_day,
        }
        .validate()?;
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
    /// Damping factors c11, c12, c21, c22 (1 = healthy; a rear-bogie fault of the 25-DOF model
    /// is in `kind` and `label`).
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
    /// `auc` with its 95 % interval (two-stage cluster bootstrap of the scored rows).
    pub auc_ci: Interval,
    /// The ROC curve (kept for point and `best2` features only).
    pub roc: Option<RocCurve>,
    /// Per ROC point, the 95 % band of the detection rate at that false-alarm rate.
    pub roc_band: Option<Vec<(f64, f64)>>,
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
    /// `rate` with its 95 % interval (two-stage cluster bootstrap; the limits are fixed).
    pub rate_ci: Interval,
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
    /// `false_alarm_rate` with its 95 % interval.
    pub false_alarm_ci: Interval,
    /// Per configuration (healthy ones included), by config id.
    pub per_config: Vec<RuleDetection>,
}

/// Everything [`analyze`](super::analyze) found, in typed form for the report and the CLI.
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
    /// The paper's rule: one entry per known point in `paper_limits`, then `any`.
    pub paper_rule: Vec<PaperRuleResult>,
    /// Which damper failed; `None` when the table has no single-damper fault or no even/odd split.
    pub isolation: Option<IsolationResult>,
    /// Things skipped and why (for the CLI to print).
    pub warnings: Vec<String>,
    /// How the intervals of the descriptive statistics were formed.
    pub interval_method: String,
    /// The held-out analysis with intervals (`None` with fewer than two units).
    pub heldout: Option<super::HeldOut>,
}

impl DetectResults {
    /// The result of feature `name` (`B11`, `B11/B21`, `best2`) for configuration `config`.
    pub fn feature(&self, name: &str, config: u32) -> Option<&FeatureResult> {
        self.features
            .iter()
            .find(|f| f.config == config && f.kind.name() == name)
    }

    /// For damper `d`: (reduction, config id) of its single faults, increasing.
    pub fn levels(&self, d: super::Damper) -> Vec<(f64, u32)> {
        let mut v: Vec<(f64, u32)> = self
            .configs
            .iter()
            .filter_map(|c| match c.kind {
                super::ConfigKind::Single { damper, reduction } if damper == d => {
                    Some((reduction, c.config))
                }
                _ => None,
            })
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    }

    /// The dampers that fail alone in some configuration, in `c11` … `c42` order.
    pub fn dampers(&self) -> Vec<super::Damper> {
        super::Damper::EVERY
            .into_iter()
            .filter(|d| !self.levels(*d).is_empty())
            .collect()
    }
}
