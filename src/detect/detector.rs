//! A detector you can take away: the held-out analysis's fitted detectors as detector.json
//! ([`DetectorFile`]), and their application to new rows ([`apply`]) — another sweep, or
//! measured RMS values in the runs.csv format.
//!
//! Measured data needs the runs.csv columns: `config`, `realization` (the track section),
//! `vehicle`, `window`, the damping columns (the label where it is known: 1 = healthy or
//! unknown), `sigma_mm`, `speed_kmh`, `payload_kg` (0 if unknown) and the detector's points. Rows
//! with `config` 0 are the vehicle's known-healthy baseline: the per-vehicle mode references each
//! row to the mean ln RMS of the same vehicle's config-0 rows on other track sections.
//!
//! Must not: print or write files.

use std::collections::BTreeMap;

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::features::ln_rms;
use super::heldout::{resample, section_baselines};
use super::{ConfigKind, DetectError, HeldOut, Interval, Mode, RunTable, ScoreDef};

/// The `format` tag of detector.json.
pub const FORMAT: &str = "railfault-detector";
/// Its layout version.
pub const VERSION: u32 = 1;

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
    /// Alarm alone: direction × score > threshold (set for `pfa_target`).
    pub threshold: f64,
    /// Alarm in the monitor: direction × score > monitor_threshold.
    pub monitor_threshold: f64,
}

/// One monitoring mode: its detectors and the held-out false-alarm rate it was measured at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeDetector {
    pub mode: Mode,
    /// What is subtracted from each row's ln RMS before scoring.
    pub baseline_rule: String,
    pub detectors: Vec<DamperDetector>,
    /// The monitor's held-out false-alarm rate on the training study, with its interval.
    #[serde(with = "interval_json")]
    pub monitor_pfa: Interval,
    /// Its held-out healthy samples (to size a prediction interval).
    pub monitor_pfa_n: usize,
}

/// JSON has no NaN: an absent interval end is `null`.
mod interval_json {
    use super::Interval;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Json {
        value: f64,
        lo: Option<f64>,
        hi: Option<f64>,
    }

    pub fn serialize<S: Serializer>(x: &Interval, s: S) -> Result<S::Ok, S::Error> {
        let f = |v: f64| v.is_finite().then_some(v);
        Json {
            value: x.value,
            lo: f(x.lo),
            hi: f(x.hi),
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Interval, D::Error> {
        let j = Json::deserialize(d)?;
        Ok(Interval {
            value: j.value,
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
    /// The false-alarm rate the thresholds were set for.
    pub pfa_target: f64,
    /// How it was trained: unit, units, healthy samples.
    pub trained_on: String,
    pub modes: Vec<ModeDetector>,
}

impl DetectorFile {
    /// The detectors of a held-out analysis on a table with `points`.
    pub fn from_heldout(h: &HeldOut, points: &[String]) -> DetectorFile {
        DetectorFile {
            format: FORMAT.into(),
            version: VERSION,
            railfault_version: env!("CARGO_PKG_VERSION").into(),
            points: points.to_vec(),
            pfa_target: h.options.pfa,
            trained_on: format!(
                "{} training {}s ({} healthy samples); held-out figures on {} others",
                h.units_train, h.unit, h.healthy_train, h.units_test
            ),
            modes: h
                .modes
                .iter()
                .map(|m| ModeDetector {
                    mode: m.mode,
                    baseline_rule: match m.mode {
                        Mode::Fleet => "none".into(),
                        Mode::Baseline => "subtract the mean ln RMS of the same vehicle's \
                                           config-0 (healthy baseline) rows on other track \
                                           sections"
                            .into(),
                    },
                    detectors: m
                        .detectors
                        .iter()
                        .map(|d| DamperDetector {
                            damper: d.damper.to_string(),
                            feature: d.feature.clone(),
                            score: d.score.clone(),
                            direction: d.direction,
                            threshold: d.threshold,
                            monitor_threshold: d.monitor_threshold,
                        })
                        .collect(),
                    monitor_pfa: m.monitor_pfa,
                    monitor_pfa_n: h.healthy_test,
                })
                .collect(),
        }
    }

    /// Parses and checks detector.json text.
    pub fn parse(text: &str, origin: &str) -> Result<DetectorFile, String> {
        let f: DetectorFile = serde_json::from_str(text)
            .map_err(|e| format!("{origin}: not a detector.json: {e}"))?;
        if f.format != FORMAT || f.version != VERSION {
            return Err(format!(
                "{origin}: format {:?} version {} (expected {FORMAT:?} version {VERSION})",
                f.format, f.version
            ));
        }
        let np = f.points.len();
        for m in &f.modes {
            for d in &m.detectors {
                let ok_idx = |i: usize| i < np;
                let ok = match &d.score {
                    ScoreDef::Point { p } => ok_idx(*p),
                    ScoreDef::Ratio { a, b } | ScoreDef::Fisher { a, b, .. } => {
                        ok_idx(*a) && ok_idx(*b)
                    }
                    ScoreDef::Linear { idx, w, c } => {
                        idx.iter().all(|&i| ok_idx(i))
                            && idx.len() == w.len()
                            && w.iter().all(|x| x.is_finite())
                            && c.is_finite()
                    }
                };
                let finite = d.direction.abs() == 1.0
                    && d.threshold.is_finite()
                    && d.monitor_threshold.is_finite();
                if !ok || !finite || crate::model::Damper::from_name(&d.damper).is_none() {
                    return Err(format!(
                        "{origin}: detector {} of mode {}: point index out of range, direction \
                         not ±1, non-finite threshold or unknown damper",
                        d.damper,
                        m.mode.key()
                    ));
                }
            }
        }
        Ok(f)
    }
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

/// The application of one mode to a table.
#[derive(Debug, Clone, PartialEq)]
pub struct Applied {
    pub mode: Mode,
    /// One entry per table row (None: a baseline row without another section to reference).
    pub rows: Vec<Option<RowAlarms>>,
    /// Monitor alarm rate on healthy rows (the false-alarm rate) and per fault configuration (Pd).
    pub achieved: Vec<Achieved>,
    /// Whether the healthy rate lies inside the 95 % prediction interval of the training
    /// study's held-out rate (both estimates' standard errors combined), with the interval.
    pub transfer: Option<(bool, f64, f64)>,
}

/// Scores `table` with `file`'s detectors in `mode`.
pub fn apply(file: &DetectorFile, mode: Mode, table: &RunTable) -> Result<Applied, DetectError> {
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
                .ok_or(DetectError::BadTable {
                    what: "the runs lack a point the detector reads",
                })
        })
        .collect::<Result<_, _>>()?;
    let np = idx.len();
    let x: Vec<f64> = table
        .rows
        .iter()
        .flat_map(|r| idx.iter().map(|&i| ln_rms(r.rms[i])))
        .collect();
    let all: Vec<usize> = (0..table.rows.len()).collect();
    let bases = (mode == Mode::Baseline).then(|| {
        let vehicle: Vec<u32> = table.rows.iter().map(|r| r.vehicle).collect();
        let section: Vec<u64> = table.rows.iter().map(|r| r.realization).collect();
        let baseline_row = |r: usize| table.rows[r].config == 0;
        section_baselines(&x, np, &all, &vehicle, &section, &baseline_row)
    });
    let rows: Vec<Option<RowAlarms>> = all
        .iter()
        .map(|&r| {
            let mut xr = x[r * np..(r + 1) * np].to_vec();
            if let Some(bases) = &bases {
                let base = bases[r].as_ref()?;
                for (v, b) in xr.iter_mut().zip(base) {
                    *v -= b;
                }
            }
            let scores: Vec<f64> = m
                .detectors
                .iter()
                .map(|d| d.direction * d.score.eval(&xr))
                .collect();
            let alarms = scores
                .iter()
                .zip(&m.detectors)
                .map(|(s, d)| *s > d.threshold)
                .collect();
            let alarm = scores
                .iter()
                .zip(&m.detectors)
                .any(|(s, d)| *s > d.monitor_threshold);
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
    let mut first: BTreeMap<u32, [f64; 4]> = BTreeMap::new();
    let mut drawn = std::collections::BTreeSet::new();
    for row in &table.rows {
        if *first.entry(row.config).or_insert(row.damping) != row.damping {
            drawn.insert(row.config);
        }
    }
    let mut groups: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (r, row) in table.rows.iter().enumerate() {
        if rows[r].is_none() {
            continue;
        }
        let label = match ConfigKind::classify(&row.damping) {
            ConfigKind::Healthy => "healthy".to_string(),
            ConfigKind::Single { damper, reduction } if drawn.contains(&row.config) => {
                let bin = ((reduction * 10.0).floor() / 10.0).min(0.9);
                format!("{damper} drawn {bin:.1}-{:.1}", bin + 0.1)
            }
            _ => super::config_label(&row.damping),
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
    let transfer = achieved.iter().find(|a| a.label == "healthy").map(|a| {
        let se = |x: &Interval| (x.hi - x.lo) / (2.0 * 1.96);
        let s = (se(&a.rate).powi(2) + se(&m.monitor_pfa).powi(2)).sqrt();
        let (lo, hi) = (
            m.monitor_pfa.value - 1.96 * s,
            m.monitor_pfa.value + 1.96 * s,
        );
        ((lo..=hi).contains(&a.rate.value), lo.max(0.0), hi.min(1.0))
    });
    Ok(Applied {
        mode,
        rows,
        achieved,
        transfer,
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
    Interval {
        value,
        lo: v[10],
        hi: v[389],
    }
}
