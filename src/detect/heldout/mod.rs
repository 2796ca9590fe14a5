//! Held-out detection with intervals, in the estimator shape: a splitter (units, folds), a
//! detector fitted on training rows and applied to held-out ones, a calibrator that sets its
//! thresholds for vehicles it never saw, a typed evaluation, and a bootstrap that re-runs fit and
//! evaluation per replicate on typed values.
//!
//! # Units, split and folds ([`rows`])
//! A *unit* is a fleet vehicle when the table has more than one, else a track realization. Every
//! configuration of a realization runs on the same track (and vehicle), so a realization's rows —
//! all configurations, all windows — form one *cluster* that is never split. Units are ranked by
//! id; even ranks train, odd ranks are held out. Within the training units, folds for
//! cross-fitting are the units' order mod [`fit::FOLDS`].
//!
//! # Two ways to monitor
//! * **Fleet threshold**: one threshold for every vehicle.
//! * **Per-vehicle baseline**: each row's ln RMS minus the mean ln RMS of the same vehicle's
//!   healthy rows on *other* track sections, so a vehicle's tolerances and sensor gains cancel but
//!   the track does not. Only with more than one vehicle.
//!
//! # A detector per damper ([`fit`])
//! Candidates are scores in ln RMS space: each point, each ratio (ln a − ln b), each pair's Fisher
//! discriminant, and with `set_discriminant` one over every column. The direction and the best
//! candidate (mean AUC over the damper's fault groups) are chosen on training rows. The choice is
//! cross-fitted by unit: the deployed score is fitted on all training units, and each fold's
//! healthy rows are scored by the score fitted without that fold.
//!
//! # Calibrated thresholds ([`crate::detect::calibrate`], docs/design.md §8)
//! The out-of-fold healthy scores, standardised, give the variance components (vehicle, section,
//! window). Fleet: the threshold is a 90 %-confidence upper bound on the (1 − target) quantile of
//! a new vehicle's healthy score (a normal tolerance bound). Baseline: a (1 − target) prediction
//! bound for a new window's difference from the vehicle's baseline of n sections. The monitor (any
//! detector alarms) sets each detector at the content p for which the OR of the detectors, under
//! their out-of-fold correlation, stays within the target.
//!
//! # Held out ([`evaluate`])
//! The false-alarm rate achieved, per tested loss the AUC and Pd, the smallest detectable loss on
//! a probit fit of Pd against loss (with the isotonic fit as its check), the same for decisions
//! from the mean of N windows, for baselines of 1, 2, 4 and all other sections, and isolation:
//! the accuracy of naming the damper given that the monitor alarmed.
//!
//! # Intervals
//! A two-stage bootstrap resamples, separately on each side, units with replacement and then the
//! clusters of each drawn unit, and redoes everything above. With at least 10 units per side the
//! interval is the percentile one; with fewer, estimate ± t × bootstrap SE (a probability's on the
//! logit scale, so it stays in [0, 1]). The intervals are for the procedure (fit, calibrate,
//! evaluate) at this study's size, not for the one fitted detector.
//!
//! Must not: print or write files.

mod evaluate;
mod fit;
mod rows;
#[cfg(test)]
mod tests;

use rand::SeedableRng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use evaluate::{evaluate, ModeEval};
pub use evaluate::{AGGREGATE_WINDOWS, HISTORY_SECTIONS};
pub use fit::FOLDS;

/// The confidence of the fleet rule's bound.
pub const CONFIDENCE: f64 = 0.90;
pub(crate) use rows::resample;
use rows::{resample_draws, whole, AnalysisTable, SideRows};
pub use rows::{section_baselines, Baseline};

use super::bootstrap::{interval_of, probability_interval_of};
use super::calibrate::Components;
use super::curve::CURVE_LOSSES;
use super::score::ScoreDef;
use super::speed::{SpeedConditioning, SpeedSlope};
use super::{Damper, RunTable};

/// Options of the held-out analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOutOptions {
    /// Target false-alarm rate of each detector and of the monitor (a fraction).
    pub pfa: f64,
    /// Pd that defines the smallest detectable loss.
    pub pd_target: f64,
    /// Bootstrap replicates (0: no intervals).
    pub replicates: usize,
    /// Seed of the bootstrap.
    pub seed: u64,
    /// Also offer a discriminant over every column as a candidate (a sensor set's detector).
    pub set_discriminant: bool,
    /// Score every plain feature as a detector of its own (the per-feature table).
    pub feature_table: bool,
    /// The decision tables: N-window aggregation and baseline history.
    pub decisions: bool,
    /// Which of a vehicle's healthy sections its per-vehicle baseline may use.
    pub history: History,
    /// Whether features are referred to one speed by a within-vehicle slope fitted on the
    /// training rows ([`crate::detect::speed`]).
    pub speed: SpeedConditioning,
}

/// The sections a per-vehicle baseline averages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum History {
    /// Every other section of the vehicle (sensors and dampers the same in all of them).
    #[default]
    OtherSections,
    /// The sections before the row's own only, as a real history is (where sensors or dampers
    /// drift between sections, a later one would carry the future's drift).
    EarlierSections,
}

impl From<bool> for History {
    /// `drifts`: whether sensors or dampers change between a vehicle's sections.
    fn from(drifts: bool) -> History {
        if drifts {
            History::EarlierSections
        } else {
            History::OtherSections
        }
    }
}

impl History {
    /// The rule in words (detector.json, the report).
    pub fn describe(self) -> &'static str {
        match self {
            History::OtherSections => "the same vehicle's healthy rows on its other track sections",
            History::EarlierSections => {
                "the same vehicle's healthy rows on its earlier track sections (a real history)"
            }
        }
    }
}

impl Default for HeldOutOptions {
    fn default() -> Self {
        Self {
            pfa: 0.05,
            pd_target: 0.9,
            replicates: 200,
            seed: 1,
            set_discriminant: false,
            feature_table: true,
            decisions: true,
            history: History::OtherSections,
            speed: SpeedConditioning::Linear,
        }
    }
}

/// How the monitor is referenced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// One threshold for the whole fleet.
    Fleet,
    /// Each vehicle against its own healthy runs on other track sections.
    Baseline,
}

impl Mode {
    /// The name used in CSV files.
    pub fn key(self) -> &'static str {
        match self {
            Mode::Fleet => "fleet",
            Mode::Baseline => "baseline",
        }
    }
    /// A human label.
    pub fn label(self) -> &'static str {
        match self {
            Mode::Fleet => "fleet threshold",
            Mode::Baseline => "per-vehicle baseline",
        }
    }
    /// The bound its thresholds are.
    pub fn bound(self) -> super::calibrate::Bound {
        match self {
            Mode::Fleet => super::calibrate::Bound::Tolerance {
                confidence_pct: (CONFIDENCE * 100.0).round() as u32,
            },
            Mode::Baseline => super::calibrate::Bound::Prediction,
        }
    }
    /// The calibration rule, in words.
    pub fn rule(self) -> &'static str {
        match self {
            Mode::Fleet => {
                "90 %-confidence upper tolerance bound on a new vehicle's healthy score quantile \
                 (nested random effects vehicle/section/window, moment estimates, Satterthwaite \
                 df), from out-of-fold scores"
            }
            Mode::Baseline => {
                "prediction bound for a new window's difference from the vehicle's mean over its \
                 n baseline sections (within-vehicle components, Satterthwaite df), from \
                 out-of-fold scores"
            }
        }
    }
}

/// An estimate with its 95 % interval (`lo`, `hi` NaN without replicates; +∞ = not reached).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub value: f64,
    pub lo: f64,
    pub hi: f64,
}

/// One loss level of a detector.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LevelResult {
    pub reduction: f64,
    /// Held-out faulty rows at this level.
    pub n_test: usize,
    pub auc: Interval,
    /// Pd of the detector alone at its own threshold.
    pub pd: Interval,
    /// Pd of the jointly calibrated monitor (any detector alarms).
    pub monitor_pd: Interval,
}

/// The detector of one damper, fitted and calibrated on the training units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectorResult {
    pub damper: Damper,
    /// The chosen score's name.
    pub feature: String,
    pub score: ScoreDef,
    /// +1: higher = fault; −1: lower = fault.
    pub direction: f64,
    /// Standardisation of the directed score: z = (score − center) / scale.
    pub center: f64,
    pub scale: f64,
    /// Variance components of the out-of-fold standardised healthy scores.
    pub components: Components,
    /// Threshold alone (content 1 − target) and in the monitor; in baseline mode for
    /// [`DetectorResult::baseline_sections`] other sections.
    pub threshold: f64,
    pub monitor_threshold: f64,
    /// The baseline sections the shown thresholds are for (0 in fleet mode).
    pub baseline_sections: usize,
    /// Mean training AUC of the deployed score over the damper's fault groups.
    pub train_auc: f64,
    /// Held-out false-alarm rate of the detector alone.
    pub pfa: Interval,
    pub levels: Vec<LevelResult>,
    /// Held-out runs of this damper with a drawn reduction (on the curve, not in `levels`).
    pub n_drawn_test: usize,
    /// The probit fit of Pd against loss at [`CURVE_LOSSES`] (NaN beyond the tested range), and
    /// the isotonic check.
    pub curve: Vec<(f64, Interval)>,
    pub curve_isotonic: Vec<(f64, Interval)>,
    /// Smallest loss with Pd ≥ target on the probit fit (+∞: not reached), and on the isotonic.
    pub min_loss: Interval,
    pub min_loss_isotonic: Interval,
    /// The monitor's smallest detectable loss for this damper.
    pub monitor_min_loss: Interval,
}

/// One plain score (a point or the ratio of two) as a detector of one damper: direction and
/// calibrated threshold set on the training units, scored on the held-out ones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureScore {
    pub damper: Damper,
    pub feature: String,
    pub direction: f64,
    pub threshold: f64,
    /// Mean training AUC (the descriptive ranking chooses on this, never on held-out rows).
    pub train_auc: f64,
    pub pfa: Interval,
    /// Per tested level: (reduction, held-out Pd).
    pub levels: Vec<(f64, Interval)>,
    pub min_loss: Interval,
}

/// Held-out isolation at one loss level.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IsolationLevel {
    pub reduction: f64,
    /// Share of the faulty rows the monitor detects.
    pub detected: Interval,
    /// Accuracy of naming the damper among the detected rows (chance: 1 / dampers).
    pub conditional_accuracy: Interval,
}

/// One damper's decisions from N windows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AggregateDamper {
    pub damper: Damper,
    pub pfa: Interval,
    /// Per tested level: (reduction, Pd of the detector alone, Pd of the monitor).
    pub pd: Vec<(f64, Interval, Interval)>,
    pub min_loss: Interval,
}

/// Decisions from the mean score of N windows of one vehicle, thresholds calibrated for N.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AggregationResult {
    pub windows: usize,
    /// Held-out healthy decisions.
    pub decisions: usize,
    pub monitor_pfa: Interval,
    pub dampers: Vec<AggregateDamper>,
}

/// The per-vehicle baseline from a given history.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HistoryResult {
    /// Other sections in the baseline (0: every one the vehicle has).
    pub sections: usize,
    pub monitor_pfa: Interval,
    /// Per damper: (damper, false-alarm rate, smallest detectable loss).
    pub dampers: Vec<(Damper, Interval, Interval)>,
}

/// One monitoring mode's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeResult {
    pub mode: Mode,
    pub detectors: Vec<DetectorResult>,
    /// Every plain score of every damper, held out.
    pub features: Vec<FeatureScore>,
    /// Dampers whose smallest detectable loss is reached, and the mean loss over those.
    pub reached: Interval,
    pub mean_reached_loss: Interval,
    /// Per-detector content of the jointly calibrated monitor.
    pub monitor_content: f64,
    /// Held-out false-alarm rate of the monitor (any of the detectors).
    pub monitor_pfa: Interval,
    /// Variance components of the held-out healthy monitor alarms (0/1), for sizing the
    /// prediction interval of a new fleet's rate.
    pub monitor_alarm: Option<Components>,
    /// Held-out false-alarm rate if each detector kept its own threshold (uncalibrated OR).
    pub uncalibrated_pfa: Interval,
    pub isolation: Vec<IsolationLevel>,
    /// Conditional isolation accuracy over every detected faulty row.
    pub isolation_conditional: Interval,
    /// Recall of the healthy class.
    pub healthy_recall: Interval,
    pub aggregation: Vec<AggregationResult>,
    /// Baseline mode only.
    pub history: Vec<HistoryResult>,
}

/// Everything the held-out analysis found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOut {
    pub options: HeldOutOptions,
    /// What a unit is ("vehicle" or "realization").
    pub unit: String,
    pub units_train: usize,
    pub units_test: usize,
    pub healthy_train: usize,
    pub healthy_test: usize,
    /// How the intervals were formed.
    pub method: String,
    /// Cross-fitting folds and the fleet bound's confidence.
    pub folds: usize,
    pub confidence: f64,
    /// The speed slope the point estimate's detectors score with (fitted on every training
    /// unit; zero without speed conditioning or where speeds do not vary).
    pub speed_slope: SpeedSlope,
    pub modes: Vec<ModeResult>,
}

/// The rows of `table` on the training side of its split (the units a held-out analysis of
/// `table` makes its choices on).
pub(crate) fn training_table(table: &RunTable) -> RunTable {
    let prep = AnalysisTable::new(table);
    let mut keep = vec![false; table.rows.len()];
    for u in &prep.sides[0] {
        for &c in &u.clusters {
            for &r in &prep.clusters[c] {
                keep[r] = true;
            }
        }
    }
    RunTable {
        points: table.points.clone(),
        rows: table
            .rows
            .iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(r, _)| r.clone())
            .collect(),
    }
}

/// Interval builders over the replicates of one mode.
struct Intervals<'a> {
    point: &'a ModeEval,
    reps: Vec<&'a ModeEval>,
    units: usize,
}

impl Intervals<'_> {
    /// A quantity that cannot fall below `floor` nor rise above `ceiling` (a loss: 0 and "not
    /// reached"; a count of dampers: 0 and their number) with its interval, clipped to that range
    /// (the few-unit t interval can cross it; the percentile interval cannot).
    fn bounded(&self, f: impl Fn(&ModeEval) -> Option<f64>, floor: f64, ceiling: f64) -> Interval {
        let value = f(self.point).unwrap_or(f64::NAN);
        let iv = interval_of(
            value,
            self.reps.iter().filter_map(|e| f(e)).collect(),
            self.units,
        );
        // `clamp` keeps a NaN end (no interval) NaN.
        Interval {
            value: iv.value,
            lo: iv.lo.clamp(floor, ceiling),
            hi: iv.hi.clamp(floor, ceiling),
        }
    }
    /// A smallest detectable loss (a fraction, or +∞ where never reached) with its interval.
    fn loss(&self, f: impl Fn(&ModeEval) -> Option<f64>) -> Interval {
        self.bounded(f, 0.0, f64::INFINITY)
    }
    /// A probability (an AUC, a point of a fitted Pd curve) with its interval.
    fn prob(&self, f: impl Fn(&ModeEval) -> Option<f64>) -> Interval {
        let value = f(self.point).unwrap_or(f64::NAN);
        probability_interval_of(
            value,
            self.reps.iter().filter_map(|e| f(e)).collect(),
            self.units,
        )
    }
    /// A rate counted on held-out rows (a false-alarm rate, a Pd, an accuracy): [`Self::prob`],
    /// with the exact-binomial end where every replicate sat at 0 or 1
    /// ([`rate_interval`](super::bootstrap::rate_interval)).
    fn rate(&self, f: impl Fn(&ModeEval) -> Option<f64>) -> Interval {
        super::bootstrap::rate_interval(self.prob(f), self.units)
    }
}

/// The held-out analysis of the table (the points as given).
pub fn held_out(table: &RunTable, opts: &HeldOutOptions) -> Option<HeldOut> {
    let prep = AnalysisTable::new(table);
    if prep.sides.iter().any(|s| s.is_empty()) {
        return None;
    }
    let modes: Vec<Mode> = if prep.multi_vehicle {
        vec![Mode::Fleet, Mode::Baseline]
    } else {
        vec![Mode::Fleet]
    };
    let (train_all, test_all) = (whole(&prep.sides[0]), whole(&prep.sides[1]));
    let (speed_slope, x_all) = conditioned(&prep, &train_all, opts.speed);
    let mut points = Vec::new();
    let mut fitted = Vec::new();
    let mut test_views = Vec::new();
    for &m in &modes {
        let tr = SideRows::build(&prep, &x_all, &train_all, m, opts.history);
        let te = SideRows::build(&prep, &x_all, &test_all, m, opts.history);
        let (e, f) = evaluate(&prep, &tr, &te, m, opts);
        points.push(e);
        fitted.push(f);
        test_views.push(te);
    }
    let replicates: Vec<Vec<ModeEval>> = (0..opts.replicates)
        .into_par_iter()
        .map(|b| {
            let mut rng = rand::rngs::StdRng::seed_from_u64(
                opts.seed ^ (b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            let tr_c = resample_draws(&prep.sides[0], &mut rng);
            let te_c = resample_draws(&prep.sides[1], &mut rng);
            let (_, x) = conditioned(&prep, &tr_c, opts.speed);
            modes
                .iter()
                .map(|&m| {
                    let tr = SideRows::build(&prep, &x, &tr_c, m, opts.history);
                    let te = SideRows::build(&prep, &x, &te_c, m, opts.history);
                    evaluate(&prep, &tr, &te, m, opts).0
                })
                .collect()
        })
        .collect();
    let g = prep.sides[0].len().min(prep.sides[1].len());
    let method = super::bootstrap::method(opts.replicates, g);
    let results = modes
        .iter()
        .enumerate()
        .map(|(k, &m)| {
            let iv = Intervals {
                point: &points[k],
                reps: replicates.iter().map(|r| &r[k]).collect(),
                units: g,
            };
            mode_result(&prep, m, &iv, &fitted[k], &test_views[k])
        })
        .collect();
    let count_healthy = |draws: &[rows::Draw]| {
        draws
            .iter()
            .flat_map(|d| prep.clusters[d.cluster].iter())
            .filter(|&&r| prep.role[r] == rows::Role::Healthy)
            .count()
    };
    Some(HeldOut {
        options: opts.clone(),
        unit: prep.unit_name().into(),
        units_train: prep.sides[0].len(),
        units_test: prep.sides[1].len(),
        healthy_train: count_healthy(&train_all),
        healthy_test: count_healthy(&test_all),
        method,
        folds: FOLDS,
        confidence: CONFIDENCE,
        speed_slope,
        modes: results,
    })
}

/// The table's ln RMS referred to one speed by the slope fitted on the healthy rows of the
/// training draws `train` (as drawn: repeats count), and that slope.
fn conditioned(
    prep: &AnalysisTable,
    train: &[rows::Draw],
    speed: SpeedConditioning,
) -> (SpeedSlope, Vec<f64>) {
    if speed == SpeedConditioning::None {
        return (SpeedSlope::zero(prep.p), prep.x.clone());
    }
    let healthy: Vec<usize> = train
        .iter()
        .flat_map(|d| prep.clusters[d.cluster].iter().copied())
        .filter(|&r| prep.role[r] == rows::Role::Healthy)
        .collect();
    let slope = SpeedSlope::fit(&prep.x, prep.p, &prep.speed, &prep.baseline_key, &healthy);
    let x = slope.apply(&prep.x, &prep.speed);
    (slope, x)
}

/// The typical baseline sections of a view's healthy rows (their median).
fn typical_sections(view: &SideRows) -> usize {
    let mut n: Vec<usize> = view
        .healthy
        .iter()
        .map(|&i| view.baseline_sections[i])
        .collect();
    n.sort_unstable();
    n.get(n.len() / 2).copied().unwrap_or(0)
}

fn mode_result(
    prep: &AnalysisTable,
    mode: Mode,
    iv: &Intervals,
    fitted: &evaluate::Fitted,
    test: &SideRows,
) -> ModeResult {
    let typical = if mode == Mode::Baseline {
        typical_sections(test)
    } else {
        0
    };
    let content = fitted.monitor_content;
    let mut detectors = Vec::new();
    let mut features = Vec::new();
    for (d, cal) in fitted.detectors.iter().enumerate() {
        let Some(cal) = cal else { continue };
        let det = |e: &ModeEval| e.detectors.get(d).and_then(Option::as_ref).cloned();
        let curve = |iso: bool| -> Vec<(f64, Interval)> {
            CURVE_LOSSES
                .iter()
                .enumerate()
                .map(|(k, &g)| {
                    let pick = |e: &ModeEval| {
                        det(e).map(|x| if iso { x.curve_isotonic[k] } else { x.curve[k] })
                    };
                    (g, iv.prob(pick))
                })
                .collect()
        };
        detectors.push(DetectorResult {
            damper: prep.dampers[d],
            feature: cal.scorer.score.name(&prep.points),
            score: cal.scorer.score.clone(),
            direction: cal.scorer.direction,
            center: cal.center,
            scale: cal.scale,
            components: cal.components.clone(),
            threshold: cal.threshold(mode, 1.0 - iv_pfa_target(iv), 1, typical),
            monitor_threshold: cal.threshold(mode, content, 1, typical),
            baseline_sections: typical,
            train_auc: cal.train_auc,
            pfa: iv.rate(|e| det(e).map(|x| x.pfa)),
            levels: prep.levels[d]
                .iter()
                .enumerate()
                .map(|(l, &r)| LevelResult {
                    reduction: r,
                    n_test: test.faulty[d][l].len(),
                    auc: iv.prob(|e| det(e).and_then(|x| x.levels.get(l).map(|v| v.auc))),
                    pd: iv.rate(|e| det(e).and_then(|x| x.levels.get(l).map(|v| v.pd))),
                    monitor_pd: iv
                        .rate(|e| det(e).and_then(|x| x.levels.get(l).map(|v| v.monitor_pd))),
                })
                .collect(),
            n_drawn_test: test.drawn[d].len(),
            curve: curve(false),
            curve_isotonic: curve(true),
            min_loss: iv.loss(|e| det(e).map(|x| x.min_loss)),
            min_loss_isotonic: iv.loss(|e| det(e).map(|x| x.min_loss_isotonic)),
            monitor_min_loss: iv.loss(|e| det(e).map(|x| x.monitor_min_loss)),
        });
        for (k, fc) in fitted.features[d].iter().enumerate() {
            let Some(fc) = fc else { continue };
            let fe = |e: &ModeEval| {
                e.features
                    .get(d)
                    .and_then(|v| v.get(k))
                    .and_then(Option::as_ref)
                    .cloned()
            };
            features.push(FeatureScore {
                damper: prep.dampers[d],
                feature: fc.scorer.score.name(&prep.points),
                direction: fc.scorer.direction,
                threshold: fc.threshold(mode, 1.0 - iv_pfa_target(iv), 1, typical),
                train_auc: fc.train_auc,
                pfa: iv.rate(|e| fe(e).map(|x| x.pfa)),
                levels: prep.levels[d]
                    .iter()
                    .enumerate()
                    .map(|(l, &r)| (r, iv.rate(|e| fe(e).and_then(|x| x.pd.get(l).copied()))))
                    .collect(),
                min_loss: iv.loss(|e| fe(e).map(|x| x.min_loss)),
            });
        }
    }
    let mut levels: Vec<f64> = prep.levels.iter().flatten().copied().collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let iso = |e: &ModeEval| e.isolation.clone();
    let aggregation = AGGREGATE_WINDOWS
        .iter()
        .enumerate()
        .map(|(a, &n)| {
            let ag = |e: &ModeEval| e.aggregation.get(a).cloned();
            AggregationResult {
                windows: n,
                decisions: iv.point.aggregation.get(a).map_or(0, |x| x.decisions),
                monitor_pfa: iv.rate(|e| ag(e).map(|x| x.monitor_pfa)),
                dampers: fitted
                    .detectors
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.is_some())
                    .map(|(d, _)| AggregateDamper {
                        damper: prep.dampers[d],
                        pfa: iv.rate(|e| ag(e).map(|x| x.pfa[d])),
                        pd: prep.levels[d]
                            .iter()
                            .enumerate()
                            .map(|(l, &r)| {
                                (
                                    r,
                                    iv.rate(|e| ag(e).and_then(|x| x.pd[d].get(l).copied())),
                                    iv.rate(|e| {
                                        ag(e).and_then(|x| x.monitor_pd[d].get(l).copied())
                                    }),
                                )
                            })
                            .collect(),
                        min_loss: iv.loss(|e| ag(e).map(|x| x.min_loss[d])),
                    })
                    .collect(),
            }
        })
        .collect();
    let history = if mode == Mode::Baseline && !iv.point.history.is_empty() {
        HISTORY_SECTIONS
            .iter()
            .enumerate()
            .map(|(h, &n)| {
                let hi = |e: &ModeEval| e.history.get(h).cloned();
                HistoryResult {
                    sections: n,
                    monitor_pfa: iv.rate(|e| hi(e).map(|x| x.monitor_pfa)),
                    dampers: fitted
                        .detectors
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| c.is_some())
                        .map(|(d, _)| {
                            (
                                prep.dampers[d],
                                iv.rate(|e| hi(e).map(|x| x.pfa[d])),
                                iv.loss(|e| hi(e).map(|x| x.min_loss[d])),
                            )
                        })
                        .collect(),
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    ModeResult {
        mode,
        detectors,
        features,
        reached: iv.bounded(|e| Some(e.reached), 0.0, prep.dampers.len() as f64),
        mean_reached_loss: iv.loss(|e| Some(e.mean_reached_loss)),
        monitor_content: content,
        monitor_pfa: iv.rate(|e| Some(e.monitor_pfa)),
        monitor_alarm: iv.point.monitor_alarm.clone(),
        uncalibrated_pfa: iv.rate(|e| Some(e.uncalibrated_pfa)),
        isolation: levels
            .iter()
            .enumerate()
            .map(|(k, &r)| IsolationLevel {
                reduction: r,
                detected: iv.rate(|e| iso(e).and_then(|x| x.detected.get(k).copied())),
                conditional_accuracy: iv
                    .rate(|e| iso(e).and_then(|x| x.conditional.get(k).copied())),
            })
            .collect(),
        isolation_conditional: iv.rate(|e| iso(e).map(|x| x.conditional_overall)),
        healthy_recall: iv.rate(|e| iso(e).map(|x| x.healthy_recall)),
        aggregation,
        history,
    }
}

/// The target false-alarm rate the evaluation ran at.
fn iv_pfa_target(iv: &Intervals) -> f64 {
    iv.point.target
}
