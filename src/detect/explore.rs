//! The sensor-set explorer: for every set of up to K sensors, the detectors a user could build
//! from that set alone, scored held out; the best set of each size chosen on training units only.
//!
//! Owns: enumerating the sets, the columns each set can compute (its sensors and the named
//! features whose points it holds), the nested choice of the best set per size, and the typed
//! results. The statistics are the held-out analysis's ([`held_out`] on the set's columns, with
//! a discriminant over the whole set offered beside every single feature, ratio and pair). It
//! must not read files or simulate.
//!
//! **Nested selection.** Picking the best of hundreds of sets is itself a choice, so it is made
//! on the training units alone: the held-out analysis of the training half (which splits it
//! again into an inner training and validation half) ranks each set by the number of dampers
//! whose smallest detectable loss it reaches, then by the mean loss over those it reaches, then
//! by its mean inner AUC at the smallest tested loss ([`RANKING`]); a loss never reached is not
//! averaged as a number. The first set per size is the chosen one, and its reported numbers are
//! those of the outer held-out units, which played no part in the choice.

use serde::Serialize;

use super::heldout::training_table;
use super::speed::SpeedConditioning;
use super::{held_out, Damper, HeldOutOptions, History, Interval, Mode, RunTable};

/// How sets are ranked, in words (the report quotes it).
pub const RANKING: &str = "dampers reached (more first), then the mean smallest detectable loss \
                           over the dampers reached (lower first), then the mean AUC at the \
                           smallest tested loss (higher first), all on the training units";

/// A column of the table the explorer can use.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Column {
    pub name: String,
    /// The sensors (indices into [`Exploration::sensors`]) it needs.
    pub needs: Vec<usize>,
}

/// Options of the explorer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExploreOptions {
    /// Largest set size.
    pub max_sensors: usize,
    /// Bootstrap replicates of each set's held-out intervals.
    pub replicates: usize,
    pub pfa: f64,
    pub pd_target: f64,
    /// Which sections a per-vehicle baseline may use.
    pub history: History,
    /// Whether features are referred to one speed.
    pub speed: SpeedConditioning,
    /// Which of the named features the sets may use.
    pub family: FeatureFamily,
}

/// Which named features (columns beyond the points) the explorer offers the sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureFamily {
    /// Every named feature of the sweep.
    #[default]
    All,
    /// Only broadband RMS features (no band-pass, correlation or ratio): what the sets reach
    /// without the band-limited, correlation and transmissibility features.
    Broadband,
}

impl FeatureFamily {
    /// A human label.
    pub fn label(self) -> &'static str {
        match self {
            FeatureFamily::All => "all features",
            FeatureFamily::Broadband => "broadband features only",
        }
    }
}

impl Default for ExploreOptions {
    fn default() -> Self {
        Self {
            max_sensors: 2,
            replicates: 100,
            pfa: 0.05,
            pd_target: 0.9,
            history: History::OtherSections,
            speed: SpeedConditioning::Linear,
            family: FeatureFamily::All,
        }
    }
}

/// One mode's held-out numbers of a set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetMode {
    pub mode: Mode,
    /// Per damper: the detector's feature and its smallest detectable loss.
    pub min_loss: Vec<(Damper, String, Interval)>,
    /// Dampers whose smallest detectable loss is reached, and the mean loss over those.
    pub reached: Interval,
    pub mean_reached_loss: Interval,
    /// The monitor's held-out false-alarm rate (the rate the losses are read at).
    pub monitor_pfa: Interval,
    /// Accuracy of naming the damper given that the monitor detected the fault.
    pub isolation: Interval,
    /// The same at the smallest tested loss.
    pub isolation_lowest: Option<(f64, Interval)>,
}

/// One sensor set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetResult {
    /// Indices into [`Exploration::sensors`].
    pub sensors: Vec<usize>,
    /// The columns the set's detectors could use.
    pub columns: Vec<String>,
    /// The selection on the training units: dampers reached (more is better) and the mean loss
    /// over those (lower is better); NaN where the training half could not be split again.
    pub selection_reached: f64,
    pub selection_score: f64,
    /// Its tie-breaker (higher is better): the mean over dampers of the inner held-out AUC at
    /// the smallest tested loss, for sets that reach no loss at all.
    pub selection_auc: f64,
    pub modes: Vec<SetMode>,
}

/// Everything the explorer found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Exploration {
    pub sensors: Vec<String>,
    pub sets: Vec<SetResult>,
    /// Per size k (1-based position k − 1): the index into `sets` of the set chosen on training
    /// units.
    pub best: Vec<Option<usize>>,
    /// The index of the reference set (the paper's sensors), when asked and present.
    pub reference: Option<usize>,
    /// The mode the choice is made in (the per-vehicle baseline with a fleet).
    pub selection_mode: Mode,
    /// How the intervals were formed.
    pub method: String,
    pub options: ExploreOptions,
    /// Sets whose results were taken from an earlier exploration ([`explore_reusing`]).
    #[serde(skip)]
    pub reused_sets: usize,
}

/// A total order key of a finite f64.
fn ordered(x: f64) -> i64 {
    let b = x.to_bits() as i64;
    if b < 0 {
        b ^ i64::MAX
    } else {
        b
    }
}

/// All subsets of 0..n of size 1..=k, in size then lexicographic order.
pub fn subsets(n: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    fn rec(start: usize, n: usize, left: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if left == 0 {
            out.push(cur.clone());
            return;
        }
        for i in start..n {
            cur.push(i);
            rec(i + 1, n, left - 1, cur, out);
            cur.pop();
        }
    }
    for size in 1..=k.min(n) {
        rec(0, n, size, &mut Vec::new(), &mut out);
    }
    out
}

/// The table restricted to `cols` (indices into its columns), in that order.
fn columns_of(table: &RunTable, cols: &[usize]) -> RunTable {
    RunTable {
        points: cols.iter().map(|&c| table.points[c].clone()).collect(),
        rows: table
            .rows
            .iter()
            .map(|r| {
                let mut r = r.clone();
                r.rms = cols.iter().map(|&c| r.rms[c]).collect();
                r
            })
            .collect(),
    }
}

/// Explores every set of up to `opts.max_sensors` of `sensors` (indices into the table's
/// columns, each one sensor); `features` are further columns with the sensors they need.
/// `reference` names a set to report beside the best ones (e.g. the paper's four sensors).
pub fn explore(
    table: &RunTable,
    sensors: &[usize],
    features: &[Column],
    reference: &[usize],
    opts: &ExploreOptions,
) -> Option<Exploration> {
    explore_reusing(table, sensors, features, reference, opts, None)
}

/// [`explore`], taking from `earlier` (an exploration of the same table and sensors with the
/// same options but, at most, another feature family) the result of every set whose columns are
/// the same there: the held-out analysis of the same columns of the same rows with the same
/// options and seed, which would be computed again bit for bit. The study's broadband-only
/// exploration reuses in this way every set that no band-limited, correlation or
/// transmissibility feature reaches.
pub fn explore_reusing(
    table: &RunTable,
    sensors: &[usize],
    features: &[Column],
    reference: &[usize],
    opts: &ExploreOptions,
    earlier: Option<&Exploration>,
) -> Option<Exploration> {
    let earlier = earlier.filter(|e| {
        let same_options = ExploreOptions {
            family: e.options.family,
            ..opts.clone()
        } == e.options;
        let names: Vec<&String> = sensors.iter().map(|&c| &table.points[c]).collect();
        same_options && e.sensors.iter().collect::<Vec<_>>() == names
    });
    let held = |t: &RunTable, replicates: usize| {
        held_out(
            t,
            &HeldOutOptions {
                pfa: opts.pfa,
                pd_target: opts.pd_target,
                replicates,
                seed: 3,
                set_discriminant: true,
                feature_table: false,
                decisions: false,
                history: opts.history,
                speed: opts.speed,
            },
        )
    };
    let train = training_table(table);
    let mut sets: Vec<Vec<usize>> = subsets(sensors.len(), opts.max_sensors);
    let mut reference_set: Vec<usize> = reference
        .iter()
        .filter_map(|c| sensors.iter().position(|s| s == c))
        .collect();
    reference_set.sort_unstable();
    let reference_index = if reference_set.is_empty() || reference_set.len() != reference.len() {
        None
    } else {
        match sets.iter().position(|s| *s == reference_set) {
            Some(i) => Some(i),
            None => {
                sets.push(reference_set.clone());
                Some(sets.len() - 1)
            }
        }
    };
    let multi_vehicle = {
        let mut v: Vec<u32> = table.rows.iter().map(|r| r.vehicle).collect();
        v.sort_unstable();
        v.dedup();
        v.len() > 1
    };
    let selection_mode = if multi_vehicle {
        Mode::Baseline
    } else {
        Mode::Fleet
    };
    let mut method = String::new();
    let mut results = Vec::with_capacity(sets.len());
    let mut reused_sets = 0;
    for set in &sets {
        let mut cols: Vec<usize> = set.iter().map(|&k| sensors[k]).collect();
        for f in features {
            if !f.needs.is_empty() && f.needs.iter().all(|n| set.contains(n)) {
                if let Some(c) = table.points.iter().position(|p| *p == f.name) {
                    cols.push(c);
                }
            }
        }
        let names: Vec<String> = cols.iter().map(|&c| table.points[c].clone()).collect();
        if let Some(r) = earlier.and_then(|e| {
            e.sets
                .iter()
                .find(|r| r.sensors == *set && r.columns == names)
        }) {
            results.push(r.clone());
            method.clone_from(&earlier.expect("found in it").method);
            reused_sets += 1;
            continue;
        }
        let inner = held(&columns_of(&train, &cols), 0);
        let inner_mode = inner
            .as_ref()
            .and_then(|h| h.modes.iter().find(|m| m.mode == selection_mode));
        let selection_reached = inner_mode.map_or(f64::NAN, |m| m.reached.value);
        let selection_score = inner_mode.map_or(f64::NAN, |m| m.mean_reached_loss.value);
        let selection_auc = inner
            .as_ref()
            .and_then(|h| h.modes.iter().find(|m| m.mode == selection_mode))
            .map_or(f64::NAN, |m| {
                let v: Vec<f64> = m
                    .detectors
                    .iter()
                    .filter_map(|d| d.levels.first().map(|l| l.auc.value))
                    .collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            });
        let h = held(&columns_of(table, &cols), opts.replicates)?;
        method.clone_from(&h.method);
        let modes = h
            .modes
            .iter()
            .map(|m| {
                let min_loss: Vec<(Damper, String, Interval)> = m
                    .detectors
                    .iter()
                    .map(|d| (d.damper, d.feature.clone(), d.min_loss))
                    .collect();
                SetMode {
                    mode: m.mode,
                    reached: m.reached,
                    mean_reached_loss: m.mean_reached_loss,
                    monitor_pfa: m.monitor_pfa,
                    min_loss,
                    isolation: m.isolation_conditional,
                    isolation_lowest: m
                        .isolation
                        .first()
                        .map(|l| (l.reduction, l.conditional_accuracy)),
                }
            })
            .collect();
        results.push(SetResult {
            sensors: set.clone(),
            columns: names,
            selection_reached,
            selection_score,
            selection_auc,
            modes,
        });
    }
    // Ranking key: more dampers reached, lower mean loss over those, higher AUC (NaN last).
    let rank = |r: &SetResult| {
        let key = |x: f64| if x.is_finite() { (0u8, x) } else { (1, 0.0) };
        let score = key(r.selection_score);
        let auc = key(-r.selection_auc);
        (
            std::cmp::Reverse(r.selection_reached as u64),
            score.0,
            ordered(score.1),
            auc.0,
            ordered(auc.1),
        )
    };
    let best = (1..=opts.max_sensors.min(sensors.len()))
        .map(|k| {
            results
                .iter()
                .enumerate()
                .filter(|(_, r)| r.sensors.len() == k && r.selection_reached.is_finite())
                .min_by(|a, b| rank(a.1).cmp(&rank(b.1)))
                .map(|(i, _)| i)
        })
        .collect();
    Some(Exploration {
        sensors: sensors.iter().map(|&c| table.points[c].clone()).collect(),
        sets: results,
        best,
        reference: reference_index,
        selection_mode,
        method,
        options: opts.clone(),
        reused_sets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::lda::tests::normal;
    use crate::detect::RunRow;
    use rand::{Rng, SeedableRng};

    /// 24 vehicles × 4 sections; ln B11 = t + 0.3·r + e, ln B12 = t + e, ln Bw11 = t + 3e
    /// (t: the track, sd 0.15; e: own noise, sd 0.03) for a c11 loss r, healthy, 50 %, 100 % and
    /// drawn in [0, 1]. Alone, no point cancels the track; B11 with B12 does.
    fn table() -> RunTable {
        let mut rng = rand::rngs::StdRng::seed_from_u64(21);
        let mut rows = Vec::new();
        for real in 0..96u64 {
            let drawn: f64 = rng.gen();
            for (config, r) in [(0u32, 0.0), (1, 0.5), (2, 1.0), (3, drawn)] {
                for window in 0..2u32 {
                    let t = 0.15 * normal(&mut rng);
                    let mut e = || 0.03 * normal(&mut rng);
                    let ln = [t + 0.3 * r + e(), t + e(), t + 3.0 * e()];
                    rows.push(RunRow {
                        config,
                        realization: real,
                        vehicle: (real % 24) as u32,
                        window,
                        damping: [1.0 - r, 1.0, 1.0, 1.0],
                        rear: [1.0; 4],
                        direction: crate::model::Direction::Forward,
                        sigma_mm: 1.5,
                        speed_kmh: 137.0,
                        payload_kg: 0.0,
                        rms: ln.iter().map(|x: &f64| x.exp()).collect(),
                    });
                }
            }
        }
        RunTable {
            points: ["B11", "B12", "Bw11"].map(String::from).to_vec(),
            rows,
        }
    }

    #[test]
    fn the_pair_that_cancels_the_track_is_chosen_on_training_units_and_beats_any_single_point() {
        let t = table();
        let opts = ExploreOptions {
            max_sensors: 2,
            replicates: 30,
            ..ExploreOptions::default()
        };
        let e = explore(&t, &[0, 1, 2], &[], &[0, 1, 2], &opts).unwrap();
        // 3 singles + 3 pairs; the reference (all three) is added.
        assert_eq!(e.sets.len(), 7);
        assert_eq!(e.reference, Some(6));
        let best2 = &e.sets[e.best[1].unwrap()];
        assert_eq!(best2.sensors, vec![0, 1], "{:?}", best2.columns);
        let best1 = &e.sets[e.best[0].unwrap()];
        let mode = |s: &SetResult| {
            s.modes
                .iter()
                .find(|m| m.mode == e.selection_mode)
                .unwrap()
                .clone()
        };
        // The choice is made in the per-vehicle baseline mode (a fleet): B11 − B12 has noise sd
        // 0.042, and the baseline (the mean of the vehicle's 6 healthy rows on its other
        // sections) adds 1/6 of its variance: sd 0.0458. With that variance known, Pd 0.9 at 5 %
        // needs 0.3 r = (1.645 + 1.282)·0.0458: r = 0.447, a floor for any calibrated rule; the
        // baseline rule, estimating each vehicle's spread from its 4 sections, pays with a
        // higher threshold (t quantiles of few degrees of freedom), so r lies above 0.447 but
        // well within the tested range. B11 alone keeps the track (sd 0.153): never 0.9 within
        // the tested range of this 0.3 signature, so it reaches no damper.
        assert_eq!(e.selection_mode, Mode::Baseline);
        let (m2, m1) = (mode(best2), mode(best1));
        assert_eq!(m2.reached.value, 1.0);
        let loss = m2.mean_reached_loss;
        assert!(loss.value > 0.447 - 0.03 && loss.value < 0.7, "{loss:?}");
        assert_eq!(m1.reached.value, 0.0, "{m1:?}");
        assert!(m1.mean_reached_loss.value.is_nan());
        // A feature needing B11 and B12 is offered to the sets holding both only.
        let mut t2 = t.clone();
        t2.points.push("roll".into());
        for r in &mut t2.rows {
            let v = (r.rms[0] - r.rms[1]).abs();
            r.rms.push(v);
        }
        let roll = Column {
            name: "roll".into(),
            needs: vec![0, 1],
        };
        let opts1 = ExploreOptions {
            replicates: 0,
            ..opts
        };
        let e2 = explore(&t2, &[0, 1, 2], &[roll], &[], &opts1).unwrap();
        for s in &e2.sets {
            let has = s.columns.contains(&"roll".to_string());
            assert_eq!(
                has,
                s.sensors.contains(&0) && s.sensors.contains(&1),
                "{s:?}"
            );
        }
    }

    /// Guards: an exploration with fewer features, reusing one with more, gets what it gets on
    /// its own (every set, the chosen ones, the method), and takes exactly the sets whose
    /// columns are the same in both: here those without B11 (the band feature's point).
    #[test]
    fn an_exploration_reuses_the_sets_whose_columns_another_had() {
        let mut t = table();
        t.points.extend(["roll", "band"].map(String::from));
        for r in &mut t.rows {
            let (roll, band) = (
                (r.rms[0] - r.rms[1]).abs(),
                0.7 * r.rms[0] + 0.01 * r.rms[2],
            );
            r.rms.extend([roll, band]);
        }
        let roll = Column {
            name: "roll".into(),
            needs: vec![0, 1],
        };
        let band = Column {
            name: "band".into(),
            needs: vec![0],
        };
        let all = ExploreOptions {
            replicates: 8,
            ..ExploreOptions::default()
        };
        let narrow = ExploreOptions {
            family: FeatureFamily::Broadband,
            ..all.clone()
        };
        let sensors = [0, 1, 2];
        let e_all = explore(&t, &sensors, &[roll.clone(), band], &[0, 1, 2], &all).unwrap();
        let alone = explore(
            &t,
            &sensors,
            std::slice::from_ref(&roll),
            &[0, 1, 2],
            &narrow,
        )
        .unwrap();
        let reused =
            explore_reusing(&t, &sensors, &[roll], &[0, 1, 2], &narrow, Some(&e_all)).unwrap();
        assert_eq!(alone.reused_sets, 0);
        // {B12}, {Bw11}, {B12, Bw11} lack B11.
        assert_eq!(reused.reused_sets, 3);
        // Compared as printed (every f64 to its last bit; an unreached loss is NaN, which `==`
        // would never call equal).
        let text = |e: &Exploration| format!("{:?} {:?} {}", e.sets, e.best, e.method);
        assert_eq!(text(&reused), text(&alone));
        assert_ne!(text(&e_all), text(&alone));
        // Other options: nothing is taken.
        let other = ExploreOptions {
            pfa: 0.1,
            ..narrow.clone()
        };
        let e = explore_reusing(&t, &sensors, &[], &[], &other, Some(&e_all)).unwrap();
        assert_eq!(e.reused_sets, 0);
    }

    #[test]
    fn subsets_are_every_combination_once() {
        let s = subsets(5, 3);
        // C(5,1) + C(5,2) + C(5,3) = 5 + 10 + 10.
        assert_eq!(s.len(), 25);
        let mut d = s.clone();
        d.sort();
        d.dedup();
        assert_eq!(d.len(), 25);
        assert!(s.iter().all(|x| x.windows(2).all(|w| w[0] < w[1])));
        assert_eq!(subsets(2, 5).len(), 3);
    }
}
