//! One full fit-and-score of a mode: the detectors fitted and calibrated on a training view,
//! scored on a held-out view, as typed values ([`ModeEval`]); the bootstrap re-runs it per
//! replicate.

use std::collections::BTreeMap;

use super::fit::{choose, cross_fit, orient, Calibrated};
use super::rows::{AnalysisTable, Role, SideRows};
use super::{HeldOutOptions, History, Mode};
use crate::detect::calibrate::{correlation, joint_content, Components};
use crate::detect::curve::{crossing, curve_at, isotonic_curve, probit_fit, CURVE_LOSSES};
use crate::detect::isolation::Isolator;
use crate::detect::roc::SortedNegatives;
use crate::detect::score::plain_scores;

/// Decision lengths (windows averaged per decision) of the aggregation table.
pub const AGGREGATE_WINDOWS: [usize; 4] = [1, 2, 4, 8];
/// Baseline histories (other sections; 0 = all the vehicle has) of the history table.
pub const HISTORY_SECTIONS: [usize; 4] = [1, 2, 4, 0];

/// One tested level of one detector.
#[derive(Debug, Clone, Default)]
pub(super) struct LevelEval {
    pub auc: f64,
    pub pd: f64,
    pub monitor_pd: f64,
}

/// One detector on one replicate.
#[derive(Debug, Clone, Default)]
pub(super) struct DetectorEval {
    pub pfa: f64,
    pub levels: Vec<LevelEval>,
    /// The probit curve at [`CURVE_LOSSES`], and the isotonic check.
    pub curve: Vec<f64>,
    pub curve_isotonic: Vec<f64>,
    pub min_loss: f64,
    pub min_loss_isotonic: f64,
    /// The monitor's smallest detectable loss for this damper (probit over the tested levels).
    pub monitor_min_loss: f64,
}

/// One plain score as a detector on one replicate.
#[derive(Debug, Clone, Default)]
pub(super) struct FeatureEval {
    pub pfa: f64,
    pub pd: Vec<f64>,
    pub min_loss: f64,
}

/// Decisions from the mean score of `windows` windows.
#[derive(Debug, Clone, Default)]
pub(super) struct AggregateEval {
    pub monitor_pfa: f64,
    /// Per damper: the detector's false-alarm rate, its Pd per tested level, its smallest loss,
    /// and the monitor's Pd per level.
    pub pfa: Vec<f64>,
    pub pd: Vec<Vec<f64>>,
    pub min_loss: Vec<f64>,
    pub monitor_pd: Vec<Vec<f64>>,
    pub decisions: usize,
}

/// The baseline from a given number of other sections.
#[derive(Debug, Clone, Default)]
pub(super) struct HistoryEval {
    pub monitor_pfa: f64,
    pub pfa: Vec<f64>,
    pub min_loss: Vec<f64>,
}

/// Isolation on one replicate.
#[derive(Debug, Clone, Default)]
pub(super) struct IsolationEval {
    /// Per tested loss (all dampers' levels): the share of faulty rows the monitor detects, and
    /// the accuracy of naming the damper among those.
    pub detected: Vec<f64>,
    pub conditional: Vec<f64>,
    pub conditional_overall: f64,
    pub healthy_recall: f64,
}

/// A mode on one replicate.
#[derive(Debug, Clone, Default)]
pub(super) struct ModeEval {
    pub detectors: Vec<Option<DetectorEval>>,
    /// Per damper, per plain score.
    pub features: Vec<Vec<Option<FeatureEval>>>,
    pub monitor_pfa: f64,
    pub uncalibrated_pfa: f64,
    pub aggregation: Vec<AggregateEval>,
    pub history: Vec<HistoryEval>,
    pub isolation: Option<IsolationEval>,
    /// Dampers whose smallest detectable loss is reached, and the mean loss over those.
    pub reached: f64,
    pub mean_reached_loss: f64,
    /// The target false-alarm rate it ran at.
    pub target: f64,
    /// Variance components of the held-out healthy monitor alarms (0/1).
    pub monitor_alarm: Option<Components>,
}

/// What the point estimate deploys.
pub(super) struct Fitted {
    pub detectors: Vec<Option<Calibrated>>,
    pub features: Vec<Vec<Option<Calibrated>>>,
    pub monitor_content: f64,
}

/// Alarm rate of booleans (NaN when empty).
fn rate(v: impl Iterator<Item = bool>) -> f64 {
    let (a, n) = v.fold((0usize, 0usize), |(a, n), x| (a + usize::from(x), n + 1));
    if n == 0 {
        f64::NAN
    } else {
        a as f64 / n as f64
    }
}

/// Thresholds of one calibrated score, memoised by (content, windows, baseline sections).
struct Thresholds<'a> {
    cal: &'a Calibrated,
    mode: Mode,
    memo: BTreeMap<(u64, usize, usize), f64>,
}

impl<'a> Thresholds<'a> {
    fn new(cal: &'a Calibrated, mode: Mode) -> Self {
        Self {
            cal,
            mode,
            memo: BTreeMap::new(),
        }
    }
    fn at(&mut self, content: f64, windows: usize, sections: usize) -> f64 {
        let sections = if self.mode == Mode::Fleet {
            0
        } else {
            sections
        };
        let key = (content.to_bits(), windows, sections);
        if let Some(t) = self.memo.get(&key) {
            return *t;
        }
        let t = self.cal.threshold(self.mode, content, windows, sections);
        self.memo.insert(key, t);
        t
    }
}

/// The smallest detectable loss of alarms: probit and isotonic over (loss, alarm rate, weight),
/// the isotonic standing in for the probit where the data separate completely.
fn min_losses(obs: &[(f64, f64, f64)], target: f64) -> (f64, f64, Vec<f64>, Vec<f64>) {
    let iso = isotonic_curve(obs);
    let iso_loss = crossing(&iso, target);
    let iso_curve: Vec<f64> = CURVE_LOSSES.iter().map(|&g| curve_at(&iso, g)).collect();
    match probit_fit(obs).filter(|f| !f.separated) {
        Some(f) => (
            f.crossing(target),
            iso_loss,
            CURVE_LOSSES.iter().map(|&g| f.at(g)).collect(),
            iso_curve,
        ),
        // No probit curve (separated data, or one loss): the isotonic fit is the curve.
        None => (iso_loss, iso_loss, iso_curve.clone(), iso_curve),
    }
}

/// Fits the mode's detectors on `train` and scores them on `test`.
pub(super) fn evaluate(
    prep: &AnalysisTable,
    train: &SideRows,
    test: &SideRows,
    mode: Mode,
    opts: &HeldOutOptions,
) -> (ModeEval, Fitted) {
    let nd = prep.dampers.len();
    let alone = 1.0 - opts.pfa;
    let detectors: Vec<Option<Calibrated>> = (0..nd)
        .map(|d| {
            cross_fit(
                train,
                mode,
                &|keep| choose(train, d, keep, opts.set_discriminant),
                true,
            )
        })
        .collect();
    let features: Vec<Vec<Option<Calibrated>>> = if opts.feature_table {
        (0..nd)
            .map(|d| {
                plain_scores(prep.p)
                    .iter()
                    .map(|s| cross_fit(train, mode, &|keep| orient(train, d, s, keep), false))
                    .collect()
            })
            .collect()
    } else {
        vec![Vec::new(); nd]
    };
    let deployed: Vec<(usize, &Calibrated)> = detectors
        .iter()
        .enumerate()
        .filter_map(|(d, c)| c.as_ref().map(|c| (d, c)))
        .collect();
    let oof: Vec<Vec<f64>> = deployed.iter().map(|(_, c)| c.oof.clone()).collect();
    let content = if oof.is_empty() {
        alone
    } else {
        let keep: Vec<usize> = (0..oof[0].len())
            .filter(|&k| oof.iter().all(|o| o[k].is_finite()))
            .collect();
        let cols: Vec<Vec<f64>> = oof
            .iter()
            .map(|o| keep.iter().map(|&k| o[k]).collect())
            .collect();
        joint_content(&correlation(&cols), cols.len(), opts.pfa)
    };
    let mut eval = ModeEval::default();
    // Directed scores of every test row: as scored (x) and uncorrected (raw).
    let scored: Vec<Vec<f64>> = deployed
        .iter()
        .map(|(_, c)| {
            (0..test.len())
                .map(|i| c.scorer.directed(test.row(i)))
                .collect()
        })
        .collect();
    let mut thr: Vec<Thresholds> = deployed
        .iter()
        .map(|(_, c)| Thresholds::new(c, mode))
        .collect();
    // Every test row's alarms: each detector alone (at 1 − target) and the monitor.
    let mut alone_alarm: Vec<Vec<bool>> = vec![vec![false; test.len()]; deployed.len()];
    let mut monitor_alarm = vec![false; test.len()];
    for i in 0..test.len() {
        let n = test.baseline_sections[i];
        for j in 0..deployed.len() {
            alone_alarm[j][i] = scored[j][i] > thr[j].at(alone, 1, n);
            monitor_alarm[i] |= scored[j][i] > thr[j].at(content, 1, n);
        }
    }
    eval.monitor_pfa = rate(test.healthy.iter().map(|&i| monitor_alarm[i]));
    eval.target = opts.pfa;
    let alarms: Vec<(u64, u64, f64)> = test
        .healthy
        .iter()
        .map(|&i| {
            (
                test.unit[i],
                test.section[i],
                f64::from(u8::from(monitor_alarm[i])),
            )
        })
        .collect();
    eval.monitor_alarm = Components::of(&alarms);
    eval.uncalibrated_pfa = rate(
        test.healthy
            .iter()
            .map(|&i| (0..deployed.len()).any(|j| alone_alarm[j][i])),
    );
    eval.detectors = vec![None; nd];
    for (j, &(d, _)) in deployed.iter().enumerate() {
        let h = SortedNegatives::new(test.healthy.iter().map(|&i| scored[j][i]));
        let pfa = rate(test.healthy.iter().map(|&i| alone_alarm[j][i]));
        let mut obs = vec![(0.0, pfa, test.healthy.len() as f64)];
        let mut mon_obs = vec![(0.0, eval.monitor_pfa, test.healthy.len() as f64)];
        let mut levels = Vec::new();
        for (l, &r) in prep.levels[d].iter().enumerate() {
            let rows = &test.faulty[d][l];
            let auc = h.auc(rows.iter().map(|&i| scored[j][i]));
            let pd = rate(rows.iter().map(|&i| alone_alarm[j][i]));
            let monitor_pd = rate(rows.iter().map(|&i| monitor_alarm[i]));
            obs.push((r, pd, rows.len() as f64));
            mon_obs.push((r, monitor_pd, rows.len() as f64));
            levels.push(LevelEval {
                auc,
                pd,
                monitor_pd,
            });
        }
        for &i in &test.drawn[d] {
            let a = alone_alarm[j][i];
            obs.push((test.reduction(prep, i), f64::from(u8::from(a)), 1.0));
            let m = monitor_alarm[i];
            mon_obs.push((test.reduction(prep, i), f64::from(u8::from(m)), 1.0));
        }
        let (min_loss, min_loss_isotonic, curve, curve_isotonic) = min_losses(&obs, opts.pd_target);
        let monitor_min_loss = min_losses(&mon_obs, opts.pd_target).0;
        eval.detectors[d] = Some(DetectorEval {
            pfa,
            levels,
            curve,
            curve_isotonic,
            min_loss,
            min_loss_isotonic,
            monitor_min_loss,
        });
    }
    eval.features = features
        .iter()
        .enumerate()
        .map(|(d, fs)| {
            fs.iter()
                .map(|c| {
                    c.as_ref()
                        .map(|c| score_plain(prep, test, mode, c, d, alone, opts.pd_target))
                })
                .collect()
        })
        .collect();
    let losses: Vec<f64> = eval
        .detectors
        .iter()
        .flatten()
        .map(|d| d.min_loss)
        .filter(|x| x.is_finite())
        .collect();
    eval.reached = losses.len() as f64;
    eval.mean_reached_loss = if losses.is_empty() {
        f64::NAN
    } else {
        losses.iter().sum::<f64>() / losses.len() as f64
    };
    if opts.decisions {
        let raw: Vec<Vec<f64>> = deployed
            .iter()
            .map(|(_, c)| {
                (0..test.len())
                    .map(|i| c.scorer.directed(test.raw_row(i)))
                    .collect()
            })
            .collect();
        let constants: Vec<f64> = deployed
            .iter()
            .map(|(_, c)| c.scorer.directed_constant())
            .collect();
        let ctx = Decisions {
            prep,
            test,
            mode,
            raw: &raw,
            constants: &constants,
            dampers: deployed.iter().map(|x| x.0).collect(),
            alone,
            content,
            target: opts.pd_target,
            history: opts.history,
        };
        eval.aggregation = AGGREGATE_WINDOWS
            .iter()
            .map(|&n| ctx.aggregate(&mut thr, n))
            .collect();
        if mode == Mode::Baseline {
            eval.history = HISTORY_SECTIONS
                .iter()
                .map(|&h| ctx.history(&mut thr, h))
                .collect();
        }
    }
    eval.isolation = isolation(prep, train, test, &monitor_alarm);
    let fitted = Fitted {
        detectors,
        features,
        monitor_content: content,
    };
    (eval, fitted)
}

/// A plain score's held-out false-alarm rate, Pd per level and smallest loss.
fn score_plain(
    prep: &AnalysisTable,
    test: &SideRows,
    mode: Mode,
    c: &Calibrated,
    d: usize,
    content: f64,
    target: f64,
) -> FeatureEval {
    let mut thr = Thresholds::new(c, mode);
    let alarms: Vec<bool> = (0..test.len())
        .map(|i| c.scorer.directed(test.row(i)) > thr.at(content, 1, test.baseline_sections[i]))
        .collect();
    let alarm = |i: usize| alarms[i];
    let pfa = rate(test.healthy.iter().map(|&i| alarm(i)));
    let mut obs = vec![(0.0, pfa, test.healthy.len() as f64)];
    let mut pd = Vec::new();
    for (l, &r) in prep.levels[d].iter().enumerate() {
        let rows = &test.faulty[d][l];
        let v = rate(rows.iter().map(|&i| alarm(i)));
        obs.push((r, v, rows.len() as f64));
        pd.push(v);
    }
    for &i in &test.drawn[d] {
        obs.push((test.reduction(prep, i), f64::from(u8::from(alarm(i))), 1.0));
    }
    FeatureEval {
        pfa,
        pd,
        min_loss: min_losses(&obs, target).0,
    }
}

/// The decision tables' shared inputs: every test row's uncorrected directed score per deployed
/// detector.
struct Decisions<'a> {
    prep: &'a AnalysisTable,
    test: &'a SideRows,
    mode: Mode,
    raw: &'a [Vec<f64>],
    constants: &'a [f64],
    /// Damper index of each deployed detector.
    dampers: Vec<usize>,
    alone: f64,
    content: f64,
    target: f64,
    history: History,
}

/// A row's group of decisions: healthy or a tested level of a damper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Group {
    Healthy,
    Level(usize, usize),
}

impl Decisions<'_> {
    /// Per unit, per section: the sums of the healthy rows' directed raw scores and their count.
    fn healthy_sums(&self) -> BTreeMap<u64, BTreeMap<u64, (Vec<f64>, usize)>> {
        let mut out: BTreeMap<u64, BTreeMap<u64, (Vec<f64>, usize)>> = BTreeMap::new();
        for &i in &self.test.healthy {
            let e = out
                .entry(self.test.unit[i])
                .or_default()
                .entry(self.test.realization[i])
                .or_insert_with(|| (vec![0.0; self.raw.len()], 0));
            for (j, s) in e.0.iter_mut().enumerate() {
                *s += self.raw[j][i];
            }
            e.1 += 1;
        }
        out
    }

    /// The mean healthy score per detector over `sections` of a unit, and how many sections.
    fn baseline(
        &self,
        sums: &BTreeMap<u64, (Vec<f64>, usize)>,
        sections: &[u64],
    ) -> Option<(Vec<f64>, usize)> {
        let mut total = vec![0.0; self.raw.len()];
        let mut n = 0;
        let mut k = 0;
        for s in sections {
            if let Some((v, c)) = sums.get(s) {
                for (t, x) in total.iter_mut().zip(v) {
                    *t += x;
                }
                n += c;
                k += 1;
            }
        }
        (n > 0).then(|| (total.iter().map(|t| t / n as f64).collect(), k))
    }

    /// Decisions from the mean score of `n` consecutive windows of a vehicle under one
    /// configuration, with thresholds calibrated for that `n`.
    fn aggregate(&self, thr: &mut [Thresholds], n: usize) -> AggregateEval {
        let t = self.test;
        let sums = self.healthy_sums();
        let mut groups: BTreeMap<(u64, Group), Vec<usize>> = BTreeMap::new();
        for i in 0..t.len() {
            let g = match t.role[i] {
                Role::Healthy => Group::Healthy,
                Role::Fault { damper, level } => Group::Level(damper, level),
                _ => continue,
            };
            groups.entry((t.unit[i], g)).or_default().push(i);
        }
        let nd = self.prep.dampers.len();
        let mut alarms: BTreeMap<Group, Vec<(Vec<bool>, bool)>> = BTreeMap::new();
        for ((unit, g), mut rows) in groups {
            rows.sort_by_key(|&i| (t.realization[i], t.window[i]));
            for chunk in rows.chunks_exact(n) {
                let mut mean: Vec<f64> = (0..self.raw.len())
                    .map(|j| chunk.iter().map(|&i| self.raw[j][i]).sum::<f64>() / n as f64)
                    .collect();
                let mut sections = 0;
                if self.mode == Mode::Baseline {
                    let own: Vec<u64> = chunk.iter().map(|&i| t.realization[i]).collect();
                    let Some(unit_sums) = sums.get(&unit) else {
                        continue;
                    };
                    let others: Vec<u64> = unit_sums
                        .keys()
                        .copied()
                        .filter(|s| !own.contains(s))
                        .collect();
                    let Some((base, k)) = self.baseline(unit_sums, &others) else {
                        continue;
                    };
                    for (j, m) in mean.iter_mut().enumerate() {
                        *m = *m - base[j] + self.constants[j];
                    }
                    sections = k;
                }
                let alone: Vec<bool> = (0..mean.len())
                    .map(|j| mean[j] > thr[j].at(self.alone, n, sections))
                    .collect();
                let monitor =
                    (0..mean.len()).any(|j| mean[j] > thr[j].at(self.content, n, sections));
                alarms.entry(g).or_default().push((alone, monitor));
            }
        }
        let healthy = alarms.get(&Group::Healthy).map_or(&[][..], |v| &v[..]);
        let mut out = AggregateEval {
            monitor_pfa: rate(healthy.iter().map(|a| a.1)),
            pfa: vec![f64::NAN; nd],
            pd: vec![Vec::new(); nd],
            min_loss: vec![f64::NAN; nd],
            monitor_pd: vec![Vec::new(); nd],
            decisions: healthy.len(),
        };
        for (j, &d) in self.dampers.iter().enumerate() {
            let pfa = rate(healthy.iter().map(|a| a.0[j]));
            let mut obs = vec![(0.0, pfa, healthy.len() as f64)];
            for (l, &r) in self.prep.levels[d].iter().enumerate() {
                let a = alarms.get(&Group::Level(d, l)).map_or(&[][..], |v| &v[..]);
                let pd = rate(a.iter().map(|x| x.0[j]));
                obs.push((r, pd, a.len() as f64));
                out.pd[d].push(pd);
                out.monitor_pd[d].push(rate(a.iter().map(|x| x.1)));
            }
            out.pfa[d] = pfa;
            // Tested levels only (a drawn run is one decision): with nothing between the levels
            // a probit's crossing is an extrapolation into the gap, so the isotonic fit (linear
            // between the levels) is read.
            out.min_loss[d] = min_losses(&obs, self.target).1;
        }
        out
    }

    /// The per-vehicle baseline from the `h` sections before a row's own (cyclically in section
    /// order, or with [`History::EarlierSections`] only those before it; 0 = every other
    /// section, or every earlier one).
    fn history(&self, thr: &mut [Thresholds], h: usize) -> HistoryEval {
        let t = self.test;
        let sums = self.healthy_sums();
        let nd = self.prep.dampers.len();
        let mut healthy: Vec<(Vec<bool>, bool)> = Vec::new();
        let mut faults: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); nd];
        let mut per_level: BTreeMap<(usize, usize), Vec<Vec<bool>>> = BTreeMap::new();
        for i in 0..t.len() {
            let Some(unit_sums) = sums.get(&t.unit[i]) else {
                continue;
            };
            let order: Vec<u64> = unit_sums.keys().copied().collect();
            let own = t.realization[i];
            let others: Vec<u64> = match self.history {
                History::OtherSections => match order.iter().position(|&s| s == own) {
                    Some(k) => (1..order.len())
                        .map(|o| order[(k + order.len() - o) % order.len()])
                        .collect(),
                    None => order.clone(),
                },
                History::EarlierSections => {
                    order.iter().rev().copied().filter(|&s| s < own).collect()
                }
            };
            if others.is_empty() || (h > 0 && others.len() < h) {
                continue;
            }
            let pick = if h == 0 { &others[..] } else { &others[..h] };
            let Some((base, k)) = self.baseline(unit_sums, pick) else {
                continue;
            };
            let score: Vec<f64> = (0..self.raw.len())
                .map(|j| self.raw[j][i] - base[j] + self.constants[j])
                .collect();
            let alone: Vec<bool> = (0..score.len())
                .map(|j| score[j] > thr[j].at(self.alone, 1, k))
                .collect();
            match t.role[i] {
                Role::Healthy => {
                    let monitor =
                        (0..score.len()).any(|j| score[j] > thr[j].at(self.content, 1, k));
                    healthy.push((alone, monitor));
                }
                Role::Fault { damper, level } => {
                    per_level.entry((damper, level)).or_default().push(alone);
                }
                Role::Drawn { damper, reduction } => {
                    if let Some(j) = self.dampers.iter().position(|&d| d == damper) {
                        faults[damper].push((reduction, f64::from(u8::from(alone[j])), 1.0));
                    }
                }
                Role::Skip => {}
            }
        }
        let mut out = HistoryEval {
            monitor_pfa: rate(healthy.iter().map(|a| a.1)),
            pfa: vec![f64::NAN; nd],
            min_loss: vec![f64::NAN; nd],
        };
        for (j, &d) in self.dampers.iter().enumerate() {
            let pfa = rate(healthy.iter().map(|a| a.0[j]));
            let mut obs = vec![(0.0, pfa, healthy.len() as f64)];
            for (l, &r) in self.prep.levels[d].iter().enumerate() {
                if let Some(a) = per_level.get(&(d, l)) {
                    obs.push((r, rate(a.iter().map(|x| x[j])), a.len() as f64));
                }
            }
            obs.extend(faults[d].iter().copied());
            out.pfa[d] = pfa;
            out.min_loss[d] = min_losses(&obs, self.target).0;
        }
        out
    }
}

/// Isolation: a pooled-covariance Gaussian classifier (healthy and each damper) trained on the
/// training view; on the held-out rows, the accuracy of naming the damper among the dampers,
/// given that the monitor alarmed, per tested loss; the healthy class's recall apart.
fn isolation(
    prep: &AnalysisTable,
    train: &SideRows,
    test: &SideRows,
    monitor: &[bool],
) -> Option<IsolationEval> {
    let nd = prep.dampers.len();
    if nd == 0 {
        return None;
    }
    let class_of = |role: Role| -> Option<usize> {
        match role {
            Role::Healthy => Some(0),
            Role::Fault { damper, .. } | Role::Drawn { damper, .. } => Some(damper + 1),
            Role::Skip => None,
        }
    };
    let rows = train
        .role
        .iter()
        .enumerate()
        .filter_map(|(i, &role)| Some((train.row(i), class_of(role)?)));
    let model = Isolator::fit(prep.p, rows, nd + 1)?;
    let mut levels: Vec<f64> = prep.levels.iter().flatten().copied().collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    // Per level: (faulty rows, detected, named right among the detected).
    let mut counts = vec![(0usize, 0usize, 0usize); levels.len()];
    let mut healthy = (0usize, 0usize);
    for (i, &role) in test.role.iter().enumerate() {
        match role {
            Role::Healthy => {
                healthy.1 += 1;
                healthy.0 += usize::from(model.class_of(test.row(i)) == 0);
            }
            Role::Fault { damper, level } => {
                let r = prep.levels[damper][level];
                let k = levels.iter().position(|&x| x == r).expect("listed above");
                counts[k].0 += 1;
                if monitor[i] {
                    counts[k].1 += 1;
                    let named = model.most_likely_of(test.row(i), 1..=nd);
                    counts[k].2 += usize::from(named == damper + 1);
                }
            }
            _ => {}
        }
    }
    let ratio = |a: usize, n: usize| {
        if n == 0 {
            f64::NAN
        } else {
            a as f64 / n as f64
        }
    };
    let (det, right) = counts.iter().fold((0, 0), |(d, r), c| (d + c.1, r + c.2));
    Some(IsolationEval {
        detected: counts.iter().map(|c| ratio(c.1, c.0)).collect(),
        conditional: counts.iter().map(|c| ratio(c.2, c.1)).collect(),
        conditional_overall: ratio(right, det),
        healthy_recall: ratio(healthy.0, healthy.1),
    })
}
