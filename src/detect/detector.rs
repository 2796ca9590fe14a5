//! A detector you can take away: the held-out analysis's fitted detectors as detector.json
//! ([`DetectorFile`]), and their application to new rows ([`apply`]) — another sweep, or
//! measured RMS values in the runs.csv format.
//!
//! Measured data needs the runs.csv columns: `config`, `realization` (the track section),
//! `vehicle`, `window`, the damping columns (the label: 1 = healthy; every damping field
//! empty = unlabelled, scored but counted in no rate), `sigma_mm`, `speed_kmh`, `payload_kg`
//! (0 if unknown) and the detector's points. Rows with `config` 0 are the vehicle's
//! known-healthy baseline: the per-vehicle mode references each row to the mean ln RMS of the
//! same vehicle's config-0 rows on other track sections. Where the study conditioned on speed,
//! every row's ln RMS is first referred to its reference speed with the stored slope
//! (`speed`: ln RMS − β (speed − reference), [`crate::detect::speed`]).
//!
//! Must not: print or write files.

use std::collections::BTreeMap;

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::calibrate::{calibrated_threshold, t_quantile, Components};
use super::features::ln_rms;
use super::heldout::{resample, section_baselines};
use super::{
    ConfigKind, DetectError, HeldOut, History, Interval, Mode, RunTable, ScoreDef, SpeedSlope,
};

/// The `format` tag of detector.json.
pub const FORMAT: &str = "railfault-detector";
/// Its layout version (2: calibrated thresholds recomputed from variance components).
pub const VERSION: u32 = 2;

/// JSON has no NaN or infinity: a non-finite number is `null`, read back as NaN.
mod real_json {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// One damper's detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DamperDetector {
    /// `c11` … `c22`.
    pub damper: String,
    /// The score's name (`fisher(B11+Bw11)`).
    pub feature: String,
    /// The score on ln RMS, point indices into [`DetectorFile::points`].
    pub score: ScoreDef,
    /// +1: higher = fault.
    pub direction: f64,
    /// Standardisation of direction × score: z = (score − center) / scale.
    pub center: f64,
    pub scale: f64,
    /// Variance components of the out-of-fold standardised healthy scores, from which every
    /// threshold is computed (docs/design.md §8).
    pub components: Components,
    /// The thresholds alone and in the monitor for `baseline_sections` other sections
    /// (informative: `detect` recomputes them for each row's own history).
    #[serde(with = "real_json")]
    pub threshold: f64,
    #[serde(with = "real_json")]
    pub monitor_threshold: f64,
    pub baseline_sections: usize,
}

/// One monitoring mode: its detectors and the held-out false-alarm rate it was measured at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeDetector {
    pub mode: Mode,
    /// What is subtracted from each row's ln RMS before scoring.
    pub baseline_rule: String,
    /// How the thresholds were calibrated.
    pub calibration_rule: String,
    pub detectors: Vec<DamperDetector>,
    /// Per-detector content of the monitor (any detector alarms).
    pub monitor_content: f64,
    /// The monitor's held-out false-alarm rate on the training study, with its interval.
    #[serde(with = "interval_json")]
    pub monitor_pfa: Interval,
    /// Its held-out healthy samples.
    pub monitor_pfa_n: usize,
    /// Variance components of the held-out monitor alarms (sizes the transfer check).
    pub monitor_alarm: Option<Components>,
}

/// JSON has no NaN: an absent interval end is `null`.
mod interval_json {
    use super::Interval;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Json {
        value: Option<f64>,
        lo: Option<f64>,
        hi: Option<f64>,
    }

    pub fn serialize<S: Serializer>(x: &Interval, s: S) -> Result<S::Ok, S::Error> {
        let f = |v: f64| v.is_finite().then_some(v);
        Json {
            value: f(x.value),
            lo: f(x.lo),
            hi: f(x.hi),
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Interval, D::Error> {
        let j = Json::deserialize(d)?;
        Ok(Interval {
            value: j.value.unwrap_or(f64::NAN),
            lo: j.lo.unwrap_or(f64::NAN),
            hi: j.hi.unwrap_or(f64::NAN),
        })
    }
}

/// detector.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectorFile {
    pub format: String,
    pub version: u32,
    pub railfault_version: String,
    /// The points the scores read, in index order.
    pub points: Vec<String>,
    /// The false-alarm rate the thresholds were set for (a fraction).
    pub pfa_target: f64,
    /// The confidence of the fleet threshold's bound.
    pub confidence: f64,
    /// How it was trained: unit, units, healthy samples.
    pub trained_on: String,
    /// Which of a vehicle's sections the per-vehicle baseline averages (absent in older files:
    /// every other section).
    #[serde(default)]
    pub history: History,
    /// The speed slope every row is referred to before scoring, per point of [`Self::points`]
    /// (absent in older files and where the study's speeds did not vary: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<SpeedSlope>,
    /// The points of [`Self::points`] that are correlations: a table's column of that name
    /// holds ρ in [−1, 1], scored as e^{atanh ρ} ([`crate::detect::correlation_as_column`])
    /// whether or not a sweep's manifest.json beside the table says so (absent: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlations: Vec<String>,
    pub modes: Vec<ModeDetector>,
}

impl DetectorFile {
    /// The detectors of a held-out analysis on a table with `points`, of which those named in
    /// `correlations` are correlations.
    pub fn from_heldout(h: &HeldOut, points: &[String], correlations: &[String]) -> DetectorFile {
        DetectorFile {
            format: FORMAT.into(),
            version: VERSION,
            railfault_version: env!("CARGO_PKG_VERSION").into(),
            points: points.to_vec(),
            pfa_target: h.options.pfa,
            confidence: h.confidence,
            trained_on: format!(
                "{} training {}s ({} healthy samples); held-out figures on {} others",
                h.units_train, h.unit, h.healthy_train, h.units_test
            ),
            history: h.options.history,
            speed: (!h.speed_slope.is_zero()).then(|| h.speed_slope.clone()),
            correlations: points
                .iter()
                .filter(|p| correlations.contains(p))
                .cloned()
                .collect(),
            modes: h
                .modes
                .iter()
                .map(|m| ModeDetector {
                    mode: m.mode,
                    baseline_rule: match m.mode {
                        Mode::Fleet => "none".into(),
                        Mode::Baseline => match h.options.history {
                            History::OtherSections => {
                                "subtract the mean ln RMS of the same vehicle's config-0 \
                                 (healthy baseline) rows on other track sections"
                            }
                            History::EarlierSections => {
                                "subtract the mean ln RMS of the same vehicle's config-0 \
                                 (healthy baseline) rows on earlier track sections (lower \
                                 realization index)"
                            }
                        }
                        .into(),
                    },
                    calibration_rule: m.mode.rule().into(),
                    detectors: m
                        .detectors
                        .iter()
                        .map(|d| DamperDetector {
                            damper: d.damper.to_string(),
                            feature: d.feature.clone(),
                            score: d.score.clone(),
                            direction: d.direction,
                            center: d.center,
                            scale: d.scale,
                            components: d.components.clone(),
                            threshold: d.threshold,
                            monitor_threshold: d.monitor_threshold,
                            baseline_sections: d.baseline_sections,
                        })
                        .collect(),
                    monitor_content: m.monitor_content,
                    monitor_pfa: m.monitor_pfa,
                    monitor_pfa_n: h.healthy_test,
                    monitor_alarm: m.monitor_alarm.clone(),
                })
                .collect(),
        }
    }

    /// Parses and checks detector.json text; `origin` (where it came from) heads the error.
    pub fn parse(text: &str, origin: &str) -> Result<DetectorFile, BadDetectorFile> {
        let bad = |problem| BadDetectorFile {
            origin: origin.to_string(),
            problem,
        };
        let f: DetectorFile =
            serde_json::from_str(text).map_err(|e| bad(DetectorProblem::NotJson(e)))?;
        f.check().map_err(bad)?;
        Ok(f)
    }

    /// What is wrong with a parsed file, if anything.
    fn check(&self) -> Result<(), DetectorProblem> {
        let f = self;
        if f.format != FORMAT || f.version != VERSION {
            return Err(DetectorProblem::Version {
                format: f.format.clone(),
                version: f.version,
            });
        }
        for (key, value) in [("pfa_target", f.pfa_target), ("confidence", f.confidence)] {
            if !(value > 0.0 && value < 1.0) {
                return Err(DetectorProblem::NotFraction { key, value });
            }
        }
        if let Some(c) = f.correlations.iter().find(|c| !f.points.contains(c)) {
            return Err(DetectorProblem::Correlation(c.clone()));
        }
        let np = f.points.len();
        if let Some(s) = &f.speed {
            if s.per_kmh.len() != np
                || !s.reference_kmh.is_finite()
                || !s.per_kmh.iter().all(|b| b.is_finite())
            {
                return Err(DetectorProblem::Speed(np));
            }
        }
        for m in &f.modes {
            let mode = m.mode.key();
            if !(m.monitor_content > 0.0 && m.monitor_content < 1.0) {
                return Err(DetectorProblem::MonitorContent {
                    mode,
                    value: m.monitor_content,
                });
            }
            let rate = &m.monitor_pfa;
            let fraction = |x: f64| x.is_nan() || (0.0..=1.0).contains(&x);
            if !(fraction(rate.value) && fraction(rate.lo) && fraction(rate.hi))
                || rate.lo > rate.hi
            {
                return Err(DetectorProblem::MonitorPfa { mode, rate: *rate });
            }
            for (k, d) in m.detectors.iter().enumerate() {
                if m.detectors[..k].iter().any(|e| e.damper == d.damper) {
                    return Err(DetectorProblem::TwoDetectors {
                        mode,
                        damper: d.damper.clone(),
                    });
                }
                let ok = d.score.points().iter().all(|&i| i < np)
                    && match &d.score {
                        ScoreDef::Linear { idx, w, .. } => idx.len() == w.len(),
                        _ => true,
                    }
                    && d.score.is_finite();
                let c = &d.components;
                let finite = d.direction.abs() == 1.0
                    && d.center.is_finite()
                    && d.scale.is_finite()
                    && d.scale > 0.0
                    && [c.mean, c.ms_vehicle, c.ms_section, c.ms_window]
                        .iter()
                        .all(|v| v.is_finite() && *v >= -1e300)
                    && c.windows_per_section >= 1.0
                    && c.sections_per_vehicle >= 1.0;
                if !ok || !finite || crate::model::Damper::from_name(&d.damper).is_none() {
                    return Err(DetectorProblem::Detector {
                        mode,
                        damper: d.damper.clone(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// A detector.json that cannot be used: where it came from and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: {problem}")]
pub struct BadDetectorFile {
    pub origin: String,
    pub problem: DetectorProblem,
}

/// What is wrong with a detector.json.
#[derive(Debug, thiserror::Error)]
pub enum DetectorProblem {
    #[error("not a detector.json: {0}")]
    NotJson(serde_json::Error),
    #[error(
        "format {format:?} version {version} (expected {FORMAT:?} version {VERSION}; refit it \
         with `railfault roc`)"
    )]
    Version { format: String, version: u32 },
    #[error("{key} {value} is not a fraction in (0, 1)")]
    NotFraction { key: &'static str, value: f64 },
    #[error("correlations: {0:?} is not one of the detector's points")]
    Correlation(String),
    #[error(
        "speed: reference_kmh must be finite and per_kmh hold one finite slope per point ({0})"
    )]
    Speed(usize),
    #[error("mode {mode}: monitor_content {value} is not a fraction in (0, 1)")]
    MonitorContent { mode: &'static str, value: f64 },
    #[error(
        "mode {mode}: monitor_pfa {} [{}, {}] is not a rate in [0, 1] with lo ≤ hi",
        rate.value,
        rate.lo,
        rate.hi
    )]
    MonitorPfa { mode: &'static str, rate: Interval },
    #[error("mode {mode}: damper {damper} has two detectors (one per damper)")]
    TwoDetectors { mode: &'static str, damper: String },
    #[error(
        "detector {damper} of mode {mode}: point index out of range, direction not ±1, \
         non-finite coefficient, scale or component, or unknown damper"
    )]
    Detector { mode: &'static str, damper: String },
}

/// The 95 % prediction interval of the monitor's false-alarm rate on a new fleet of `vehicles`
/// vehicles with `sections` sections of `windows` windows each: the training study's held-out
/// rate ± t(V − 1) × √(its variance + the new fleet's sampling variance), both from the held-out
/// alarms' variance components (vehicle, section, window); clamped to [0, 1].
///
/// Where the held-out monitor never alarmed (or always did), the components are zero and would
/// give [0, 0]: a rate that is merely small. Then the exact two-sided 95 % binomial
/// (Clopper–Pearson) limit for 0 of its N held-out windows, 1 − 0.025^{1/N}, bounds the rate,
/// and the new fleet's windows add their binomial spread at that rate (1.96 standard errors,
/// windows taken as independent).
pub fn transfer_interval(
    m: &ModeDetector,
    vehicles: usize,
    sections: f64,
    windows: f64,
) -> Option<(f64, f64)> {
    let c = m.monitor_alarm.as_ref()?;
    if c.vehicles < 2 || vehicles == 0 || !m.monitor_pfa.value.is_finite() {
        return None;
    }
    let p = m.monitor_pfa.value;
    if c.ms_vehicle <= 0.0 && c.ms_section <= 0.0 && c.ms_window <= 0.0 && (p <= 0.0 || p >= 1.0) {
        let edge = 1.0 - 0.025f64.powf(1.0 / (m.monitor_pfa_n.max(1) as f64));
        let n_new = vehicles as f64 * sections.max(1.0) * windows.max(1.0);
        let spread = 1.96 * (edge * (1.0 - edge) / n_new).sqrt();
        return Some(if p <= 0.0 {
            (0.0, (edge + spread).min(1.0))
        } else {
            ((1.0 - edge - spread).max(0.0), 1.0)
        });
    }
    let own = c.ms_vehicle / c.vehicles as f64;
    let new = c
        .variance(
            1.0,
            1.0 / sections.max(1.0),
            1.0 / (sections * windows).max(1.0),
        )
        .value
        / vehicles as f64;
    let t = t_quantile(0.975, c.df_vehicle);
    let half = t * (own + new).sqrt();
    Some((
        (m.monitor_pfa.value - half).max(0.0),
        (m.monitor_pfa.value + half).min(1.0),
    ))
}

/// Alarms of one row.
#[derive(Debug, Clone, PartialEq)]
pub struct RowAlarms {
    /// Per detector (in the mode's order): direction × score; NaN where no baseline exists.
    pub scores: Vec<f64>,
    /// Per detector alone at its own threshold.
    pub alarms: Vec<bool>,
    /// The monitor: any detector above its monitor threshold.
    pub alarm: bool,
}

/// Achieved rates on labelled rows, with intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct Achieved {
    /// `healthy`, a configuration label (`c11=0.50`), or a bin of drawn losses (`c11 drawn 0.2-0.3`).
    pub label: String,
    pub n: usize,
    pub rate: Interval,
}

/// The transfer check of a healthy rate: the rate achieved against the prediction interval of
/// the training study's held-out rate for data of this size.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    pub inside: bool,
    pub lo: f64,
    pub hi: f64,
    /// The size it was computed for: vehicles, sections per vehicle, windows per section.
    pub vehicles: usize,
    pub sections: f64,
    pub windows: f64,
}

/// One vehicle's monitor alarms on its healthy rows.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleAlarms {
    pub vehicle: u32,
    pub rows: usize,
    pub alarms: usize,
    /// Its share of all healthy-row alarms.
    pub share: f64,
}

/// The application of one mode to a table.
#[derive(Debug, Clone, PartialEq)]
pub struct Applied {
    pub mode: Mode,
    /// One entry per table row (None: a baseline row without another section to reference).
    pub rows: Vec<Option<RowAlarms>>,
    /// Monitor alarm rate on healthy rows (the false-alarm rate) and per fault configuration (Pd).
    pub achieved: Vec<Achieved>,
    /// Whether the healthy rate lies inside the 95 % prediction interval for a fleet of this
    /// size (vehicles, sections, windows).
    pub transfer: Option<Transfer>,
    /// Vehicles by their healthy-row alarms, most first.
    pub vehicles: Vec<VehicleAlarms>,
    /// Rows scored whose condition is unknown (counted in no rate).
    pub unlabelled: usize,
}

/// Scores `table`, every row of which is labelled by its damping factors, with `file`'s
/// detectors in `mode` ([`apply_scored`]).
pub fn apply(file: &DetectorFile, mode: Mode, table: &RunTable) -> Result<Applied, DetectError> {
    let labelled = vec![true; table.rows.len()];
    apply_scored(file, mode, table, &labelled)
}

/// Scores `table` with `file`'s detectors in `mode`. Thresholds are the detector's calibrated
/// ones, recomputed per row for its own baseline history in baseline mode. Rates (false alarms
/// on healthy rows, Pd per fault) count only the rows `labelled` marks; the others are scored
/// and alarmed alone.
pub fn apply_scored(
    file: &DetectorFile,
    mode: Mode,
    table: &RunTable,
    labelled: &[bool],
) -> Result<Applied, DetectError> {
    if labelled.len() != table.rows.len() {
        return Err(DetectError::BadTable {
            what: "one label flag per row",
        });
    }
    let m = file
        .modes
        .iter()
        .find(|x| x.mode == mode)
        .ok_or(DetectError::BadTable {
            what: "the detector has no such mode (baseline needs a fleet with a vehicle column)",
        })?;
    let idx: Vec<usize> = file
        .points
        .iter()
        .map(|p| {
            table
                .points
                .iter()
                .position(|q| q == p)
                .ok_or_else(|| DetectError::MissingPoint {
                    point: p.clone(),
                    reads: file.points.join(", "),
                })
        })
        .collect::<Result<_, _>>()?;
    let np = idx.len();
    let mut x: Vec<f64> = table
        .rows
        .iter()
        .flat_map(|r| idx.iter().map(|&i| ln_rms(r.rms[i])))
        .collect();
    if let Some(s) = &file.speed {
        let speed: Vec<f64> = table.rows.iter().map(|r| r.speed_kmh).collect();
        x = s.apply(&x, &speed);
    }
    let all: Vec<usize> = (0..table.rows.len()).collect();
    let bases = (mode == Mode::Baseline).then(|| {
        let vehicle = super::runs::baseline_keys(&table.rows);
        let section: Vec<u64> = table.rows.iter().map(|r| r.realization).collect();
        let baseline_row = |r: usize| table.rows[r].config == 0;
        section_baselines(
            &x,
            np,
            &all,
            &vehicle,
            &section,
            &baseline_row,
            file.history,
        )
    });
    let bound = mode.bound();
    let mut memo: BTreeMap<(usize, usize, bool), f64> = BTreeMap::new();
    let mut threshold = |d: usize, n: usize, monitor: bool| -> f64 {
        *memo.entry((d, n, monitor)).or_insert_with(|| {
            let det = &m.detectors[d];
            let content = if monitor {
                m.monitor_content
            } else {
                1.0 - file.pfa_target
            };
            calibrated_threshold(&det.components, bound, det.center, det.scale, content, 1, n)
        })
    };
    let rows: Vec<Option<RowAlarms>> = all
        .iter()
        .map(|&r| {
            let mut xr = x[r * np..(r + 1) * np].to_vec();
            let mut n = 0;
            if let Some(bases) = &bases {
                let (base, sections) = bases[r].as_ref()?;
                n = *sections;
                for (v, b) in xr.iter_mut().zip(base) {
                    *v -= b;
                }
            }
            let scores: Vec<f64> = m
                .detectors
                .iter()
                .map(|d| d.direction * d.score.eval(&xr))
                .collect();
            let alarms = (0..scores.len())
                .map(|d| scores[d] > threshold(d, n, false))
                .collect();
            let alarm = (0..scores.len()).any(|d| scores[d] > threshold(d, n, true));
            Some(RowAlarms {
                scores,
                alarms,
                alarm,
            })
        })
        .collect();
    // Labelled rates: healthy rows (false alarms) and each fault configuration (Pd), with a
    // two-stage cluster-bootstrap interval (vehicles, then their track sections).
    // Runs of a loss drawn per run (their configuration's rows differ in their factors) are
    // grouped in 10 %-wide bins of loss.
    let mut first: BTreeMap<u32, [f64; 8]> = BTreeMap::new();
    let mut drawn = std::collections::BTreeSet::new();
    for (row, _) in table.rows.iter().zip(labelled).filter(|(_, &l)| l) {
        if *first.entry(row.config).or_insert(row.factors()) != row.factors() {
            drawn.insert(row.config);
        }
    }
    let mut groups: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    let mut unlabelled = 0;
    for (r, row) in table.rows.iter().enumerate() {
        if rows[r].is_none() {
            continue;
        }
        if !labelled[r] {
            unlabelled += 1;
            continue;
        }
        let label = match ConfigKind::classify(&row.factors()) {
            ConfigKind::Healthy => "healthy".to_string(),
            ConfigKind::Single { damper, reduction } if drawn.contains(&row.config) => {
                let bin = ((reduction * 10.0).floor() / 10.0).min(0.9);
                format!("{damper} drawn {bin:.1}-{:.1}", bin + 0.1)
            }
            _ => super::config_label(&row.factors()),
        };
        groups.entry(label).or_default().push(r);
    }
    let alarm_of = |r: usize| rows[r].as_ref().is_some_and(|a| a.alarm);
    let mut achieved = Vec::new();
    for (label, members) in &groups {
        achieved.push(Achieved {
            label: label.clone(),
            n: members.len(),
            rate: cluster_rate(table, members, &alarm_of),
        });
    }
    let healthy = groups.get("healthy").cloned().unwrap_or_default();
    let mut per_vehicle: BTreeMap<u32, (usize, usize)> = BTreeMap::new();
    let mut sizes: BTreeMap<u32, BTreeMap<u64, usize>> = BTreeMap::new();
    for &r in &healthy {
        let row = &table.rows[r];
        let e = per_vehicle.entry(row.vehicle).or_default();
        e.0 += 1;
        e.1 += usize::from(alarm_of(r));
        *sizes
            .entry(row.vehicle)
            .or_default()
            .entry(row.realization)
            .or_default() += 1;
    }
    let total_alarms: usize = per_vehicle.values().map(|v| v.1).sum();
    let mut vehicles: Vec<VehicleAlarms> = per_vehicle
        .iter()
        .map(|(&vehicle, &(n, a))| VehicleAlarms {
            vehicle,
            rows: n,
            alarms: a,
            share: if total_alarms == 0 {
                0.0
            } else {
                a as f64 / total_alarms as f64
            },
        })
        .collect();
    vehicles.sort_by(|a, b| b.alarms.cmp(&a.alarms).then(a.vehicle.cmp(&b.vehicle)));
    let harmonic = |v: &mut dyn Iterator<Item = f64>| {
        let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + 1.0 / x, n + 1));
        n as f64 / s
    };
    let transfer = achieved
        .iter()
        .find(|a| a.label == "healthy")
        .and_then(|a| {
            let v = sizes.len();
            let s = harmonic(&mut sizes.values().map(|x| x.len() as f64));
            let w = harmonic(&mut sizes.values().flat_map(|x| x.values().map(|&n| n as f64)));
            let (lo, hi) = transfer_interval(m, v, s, w)?;
            Some(Transfer {
                inside: (lo..=hi).contains(&a.rate.value),
                lo,
                hi,
                vehicles: v,
                sections: s,
                windows: w,
            })
        });
    Ok(Applied {
        mode,
        rows,
        achieved,
        transfer,
        vehicles,
        unlabelled,
    })
}

/// The alarm rate over `members` with a 95 % two-stage cluster-bootstrap percentile interval
/// (vehicles, then track sections within them; 400 replicates).
fn cluster_rate(table: &RunTable, members: &[usize], alarm: &dyn Fn(usize) -> bool) -> Interval {
    let mut units: BTreeMap<u32, BTreeMap<u64, (usize, usize)>> = BTreeMap::new();
    for &r in members {
        let row = &table.rows[r];
        let e = units
            .entry(row.vehicle)
            .or_default()
            .entry(row.realization)
            .or_insert((0, 0));
        e.0 += usize::from(alarm(r));
        e.1 += 1;
    }
    let units: Vec<Vec<(usize, usize)>> = units
        .into_values()
        .map(|s| s.into_values().collect())
        .collect();
    // With one vehicle, resample its sections directly.
    let units: Vec<Vec<(usize, usize)>> = if units.len() == 1 {
        units[0].iter().map(|&c| vec![c]).collect()
    } else {
        units
    };
    let total = |u: &[Vec<(usize, usize)>]| -> (usize, usize) {
        u.iter()
            .flatten()
            .fold((0, 0), |(a, n), &(x, m)| (a + x, n + m))
    };
    let (a, n) = total(&units);
    let value = a as f64 / n.max(1) as f64;
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut v: Vec<f64> = (0..400)
        .map(|_| {
            let (a, n) = resample(&units, &mut rng)
                .into_iter()
                .fold((0, 0), |(a, n), (x, m)| (a + x, n + m));
            a as f64 / n.max(1) as f64
        })
        .collect();
    v.sort_by(f64::total_cmp);
    let iv = Interval {
        value,
        lo: v[10],
        hi: v[389],
    };
    super::bootstrap::rate_interval(iv, units.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A monitor that never alarmed on `n` held-out windows of 8 vehicles.
    fn silent(n: usize) -> ModeDetector {
        ModeDetector {
            mode: Mode::Fleet,
            baseline_rule: String::new(),
            calibration_rule: String::new(),
            detectors: Vec::new(),
            monitor_content: 0.95,
            monitor_pfa: Interval {
                value: 0.0,
                lo: 0.0,
                hi: 0.0,
            },
            monitor_pfa_n: n,
            monitor_alarm: Some(Components {
                mean: 0.0,
                vehicles: 8,
                sections_per_vehicle: 4.0,
                windows_per_section: n as f64 / 32.0,
                ms_vehicle: 0.0,
                df_vehicle: 7.0,
                ms_section: 0.0,
                df_section: 24.0,
                ms_window: 0.0,
                df_window: n as f64 - 32.0,
                within: Vec::new(),
            }),
        }
    }

    #[test]
    fn a_monitor_that_never_alarmed_predicts_a_small_rate_not_zero() {
        // 0 alarms in 400 windows: the exact 97.5 % binomial limit solves (1 − p)^400 = 0.025,
        // p = 0.00918; a new fleet of 8 × 4 × 10 windows spreads it by 1.96 √(p(1 − p)/320).
        let (lo, hi) = transfer_interval(&silent(400), 8, 4.0, 10.0).unwrap();
        let p = 1.0 - (0.025f64.ln() / 400.0).exp();
        assert!((p - 0.009180).abs() < 1e-5, "{p}");
        let want = p + 1.96 * (p * (1.0 - p) / 320.0).sqrt();
        assert_eq!(lo, 0.0);
        assert!((hi - want).abs() < 1e-12, "{hi} against {want}");
        // One alarm in the new fleet's 320 windows (0.3 %) is then inside, not a failed transfer.
        assert!(1.0 / 320.0 < hi);
        // More held-out windows narrow it.
        let (_, hi_more) = transfer_interval(&silent(4000), 8, 4.0, 10.0).unwrap();
        assert!(hi_more < hi);
    }
}
