//! Held-out detection with intervals: every choice made on training units, every reported
//! number measured on held-out ones, with two-stage cluster-bootstrap intervals.
//!
//! # Units and split
//! A *unit* is a fleet vehicle when the table has more than one, else a track realization. Every
//! configuration of a realization runs on the same track (and vehicle), so a realization's rows —
//! all configurations, all windows — form one *cluster* that is never split. Units are ranked by
//! id; even ranks train, odd ranks are held out.
//!
//! # Two ways to monitor
//! * **Fleet threshold**: one threshold for every vehicle, set on the training vehicles.
//! * **Per-vehicle baseline**: each row's ln RMS minus the mean ln RMS of the same vehicle's
//!   healthy rows on *other* track sections (realizations), so a vehicle's tolerances and sensor
//!   gains cancel but the track does not; then as above. Only with more than one vehicle.
//!
//! # A detector per damper
//! Candidates are scores in ln RMS space: each point, each ratio (ln a − ln b) and each pair's
//! Fisher discriminant (fitted on the training rows of that damper's faults against healthy).
//! On the training rows the direction (higher or lower = fault) and the best candidate (mean AUC
//! over the damper's loss levels) are chosen and the threshold is set at the target false-alarm
//! rate (alarm: score > threshold). Held out: the false-alarm rate, and per loss level the AUC
//! and Pd. The smallest detectable loss is read off a monotone (isotonic, pool-adjacent-
//! violators) fit of held-out Pd against loss, anchored at (0, held-out Pfa), by linear
//! interpolation: "not reached" (+∞) when the fit never gets to the target.
//!
//! # The monitor
//! The four detectors deployed together alarm when any of them does. They are calibrated
//! jointly: each detector's own training rate q is the largest for which the OR of the four on the
//! training healthy rows stays within the target; the held-out OR rate is reported, and Pd per
//! damper and level is the fraction of held-out faulty rows on which the monitor alarms.
//!
//! # Isolation
//! A Gaussian classifier with pooled covariance (equal priors: each class counts the same,
//! whatever its number of training rows) on the ln RMS (baseline-corrected in that mode) of all
//! points, classes healthy and each damper (its levels pooled), trained on the training units;
//! reported as balanced accuracy (the mean of the per-class recalls) per loss level over the four
//! damper classes, and overall over all five.
//!
//! # Intervals
//! A two-stage bootstrap resamples, separately on each side of the split, the units with
//! replacement and then the clusters (realizations, windows kept together) of each drawn unit,
//! and redoes everything above (baselines, discriminants, selection, thresholds, calibration,
//! classifier) on the resampled rows. With at least 10 units per side the interval is the
//! percentile interval of the replicates; with fewer (few clusters, where percentile intervals
//! cover too little) it is the estimate ± t_{G−1} × the bootstrap standard error, G the units of
//! the smaller side. [`HeldOut::method`] says which.
//!
//! Must not: print or write files.

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::features::ln_rms;
use super::lda::Lda;
use super::roc::operating_point;
use super::{ConfigKind, Damper, RunTable};

/// Options of the held-out analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOutOptions {
    /// Target false-alarm rate of each detector and of the monitor.
    pub pfa: f64,
    /// Pd that defines the smallest detectable loss.
    pub pd_target: f64,
    /// Bootstrap replicates (0: no intervals).
    pub replicates: usize,
    /// Seed of the bootstrap.
    pub seed: u64,
    /// Also offer a discriminant over every column as a candidate (a sensor set's detector).
    pub set_discriminant: bool,
}

impl Default for HeldOutOptions {
    fn default() -> Self {
        Self {
            pfa: 0.05,
            pd_target: 0.9,
            replicates: 200,
            seed: 1,
            set_discriminant: false,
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
}

/// A score of a row's ln RMS values (`x`, in table point order); higher = fault once multiplied
/// by the detector's direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ScoreDef {
    /// ln RMS of point `p`.
    Point { p: usize },
    /// ln RMS of `a` minus ln RMS of `b`.
    Ratio { a: usize, b: usize },
    /// Fisher discriminant w·(ln a, ln b) + c.
    Fisher {
        a: usize,
        b: usize,
        w: [f64; 2],
        c: f64,
    },
    /// Fisher discriminant w·(ln x_i for i in idx) + c over several columns.
    Linear {
        idx: Vec<usize>,
        w: Vec<f64>,
        c: f64,
    },
}

impl ScoreDef {
    /// The score of ln RMS values `x`.
    pub fn eval(&self, x: &[f64]) -> f64 {
        match *self {
            ScoreDef::Point { p } => x[p],
            ScoreDef::Ratio { a, b } => x[a] - x[b],
            ScoreDef::Fisher { a, b, w, c } => w[0] * x[a] + w[1] * x[b] + c,
            ScoreDef::Linear { ref idx, ref w, c } => {
                idx.iter().zip(w).map(|(&i, w)| w * x[i]).sum::<f64>() + c
            }
        }
    }
    /// A name such as `B11`, `B11/B21` or `fisher(B21+Bw11)`.
    pub fn name(&self, points: &[String]) -> String {
        match *self {
            ScoreDef::Point { p } => points[p].clone(),
            ScoreDef::Ratio { a, b } => format!("{}/{}", points[a], points[b]),
            ScoreDef::Fisher { a, b, .. } => format!("fisher({}+{})", points[a], points[b]),
            ScoreDef::Linear { ref idx, .. } => {
                let names: Vec<&str> = idx.iter().map(|&i| points[i].as_str()).collect();
                format!("fisher({})", names.join("+"))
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

/// The detector of one damper, fitted on the training units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectorResult {
    pub damper: Damper,
    /// The chosen score's name.
    pub feature: String,
    pub score: ScoreDef,
    /// +1: higher = fault; −1: lower = fault.
    pub direction: f64,
    /// Threshold on direction × score at the target Pfa (training healthy rows).
    pub threshold: f64,
    /// Threshold of the same score in the jointly calibrated monitor.
    pub monitor_threshold: f64,
    /// Held-out false-alarm rate of the detector alone.
    pub pfa: Interval,
    pub levels: Vec<LevelResult>,
    /// Held-out runs of this damper with a drawn reduction (on the curve, not in `levels`).
    pub n_drawn_test: usize,
    /// The isotonic fit of Pd against loss at [`CURVE_LOSSES`] (NaN outside the tested range).
    pub curve: Vec<(f64, Interval)>,
    /// Smallest loss with Pd ≥ target on the isotonic fit (+∞: not reached).
    pub min_loss: Interval,
}

/// One plain score (a point or the ratio of two) as a detector of one damper: direction and
/// threshold set on the training units, scored on the held-out ones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeatureScore {
    pub damper: Damper,
    pub feature: String,
    pub direction: f64,
    pub threshold: f64,
    pub pfa: Interval,
    /// Per tested level: (reduction, held-out Pd).
    pub levels: Vec<(f64, Interval)>,
    pub min_loss: Interval,
}

/// Held-out balanced isolation accuracy at one loss level.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IsolationLevel {
    pub reduction: f64,
    pub balanced_accuracy: Interval,
}

/// One monitoring mode's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeResult {
    pub mode: Mode,
    pub detectors: Vec<DetectorResult>,
    /// Every plain score of every damper, held out.
    pub features: Vec<FeatureScore>,
    /// Mean over dampers of the detectors' smallest detectable loss (not reached counts as
    /// [`super::explore::UNREACHED`]).
    pub mean_min_loss: Interval,
    /// Per-detector training rate q of the joint calibration.
    pub monitor_q: f64,
    /// Held-out false-alarm rate of the monitor (any of the detectors).
    pub monitor_pfa: Interval,
    /// Held-out false-alarm rate if each detector kept its own target rate (uncalibrated OR).
    pub uncalibrated_pfa: Interval,
    pub isolation: Vec<IsolationLevel>,
    /// Balanced accuracy over healthy and every damper class.
    pub isolation_overall: Interval,
    /// Recall of the healthy class.
    pub healthy_recall: Interval,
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
    pub modes: Vec<ModeResult>,
}

/// A row's role.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Healthy,
    /// A tested level (a configuration of fixed factors).
    Fault {
        damper: usize,
        level: usize,
    },
    /// A run whose reduction was drawn for it (`sweep.reduction_range`).
    Drawn {
        damper: usize,
        reduction: f64,
    },
    Skip,
}

/// The table in the form the analysis needs.
struct Prep {
    p: usize,
    points: Vec<String>,
    x: Vec<f64>,
    role: Vec<Role>,
    vehicle: Vec<u32>,
    realization: Vec<u64>,
    /// Reductions of each damper, increasing (empty: no fault of it).
    levels: [Vec<f64>; 4],
    /// Clusters (realizations): their rows.
    clusters: Vec<Vec<usize>>,
    /// Per side: units, each its clusters.
    sides: [Vec<Vec<usize>>; 2],
    multi_vehicle: bool,
    /// Dampers with runs of a drawn reduction.
    has_drawn: [bool; 4],
}

fn prepare(table: &RunTable) -> Prep {
    let p = table.points.len();
    let mut levels: [Vec<f64>; 4] = Default::default();
    let kinds: Vec<ConfigKind> = table
        .rows
        .iter()
        .map(|r| ConfigKind::classify(&r.damping))
        .collect();
    // A configuration whose rows differ in their factors drew its reduction per run.
    let mut first: BTreeMap<u32, [f64; 4]> = BTreeMap::new();
    let mut drawn = std::collections::BTreeSet::new();
    for r in &table.rows {
        if *first.entry(r.config).or_insert(r.damping) != r.damping {
            drawn.insert(r.config);
        }
    }
    for (k, r) in kinds.iter().zip(&table.rows) {
        if let ConfigKind::Single { damper, reduction } = *k {
            let l = &mut levels[damper.index()];
            if !drawn.contains(&r.config) && !l.contains(&reduction) {
                l.push(reduction);
            }
        }
    }
    for l in &mut levels {
        l.sort_by(f64::total_cmp);
    }
    let role: Vec<Role> = kinds
        .iter()
        .zip(&table.rows)
        .map(|(k, row)| match *k {
            ConfigKind::Healthy => Role::Healthy,
            ConfigKind::Single { damper, reduction } if drawn.contains(&row.config) => {
                Role::Drawn {
                    damper: damper.index(),
                    reduction,
                }
            }
            ConfigKind::Single { damper, reduction } => Role::Fault {
                damper: damper.index(),
                level: levels[damper.index()]
                    .iter()
                    .position(|&r| r == reduction)
                    .expect("collected above"),
            },
            ConfigKind::Multi => Role::Skip,
        })
        .collect();
    let mut has_drawn = [false; 4];
    for r in &role {
        if let Role::Drawn { damper, .. } = *r {
            has_drawn[damper] = true;
        }
    }
    let mut x = Vec::with_capacity(table.rows.len() * p);
    for r in &table.rows {
        x.extend(r.rms.iter().map(|&v| ln_rms(v)));
    }
    let mut by_real: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (i, r) in table.rows.iter().enumerate() {
        by_real.entry(r.realization).or_default().push(i);
    }
    let clusters: Vec<Vec<usize>> = by_real.into_values().collect();
    let mut vehicles: Vec<u32> = table.rows.iter().map(|r| r.vehicle).collect();
    vehicles.sort_unstable();
    vehicles.dedup();
    let multi_vehicle = vehicles.len() > 1;
    // Units: vehicles (with a fleet) or realizations; ranked by id, even ranks train.
    let mut units: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (c, rows) in clusters.iter().enumerate() {
        let r0 = &table.rows[rows[0]];
        let unit = if multi_vehicle {
            u64::from(r0.vehicle)
        } else {
            r0.realization
        };
        units.entry(unit).or_default().push(c);
    }
    let mut sides: [Vec<Vec<usize>>; 2] = Default::default();
    for (rank, cs) in units.into_values().enumerate() {
        sides[rank % 2].push(cs);
    }
    Prep {
        p,
        points: table.points.clone(),
        x,
        role,
        vehicle: table.rows.iter().map(|r| r.vehicle).collect(),
        realization: table.rows.iter().map(|r| r.realization).collect(),
        levels,
        clusters,
        sides,
        multi_vehicle,
        has_drawn,
    }
}

/// The rows of one side of one replicate, with their (possibly baseline-corrected) ln RMS.
struct View {
    x: Vec<f64>,
    role: Vec<Role>,
    /// Indices of the healthy rows, of each damper's faulty rows per loss level, and of its runs
    /// with a drawn reduction.
    healthy: Vec<usize>,
    faulty: [Vec<Vec<usize>>; 4],
    drawn: [Vec<usize>; 4],
}

impl View {
    fn build(prep: &Prep, clusters: &[usize], mode: Mode) -> View {
        let rows: Vec<usize> = clusters
            .iter()
            .flat_map(|&c| prep.clusters[c].iter().copied())
            .collect();
        let p = prep.p;
        let mut x: Vec<f64> = Vec::with_capacity(rows.len() * p);
        let mut role = Vec::with_capacity(rows.len());
        match mode {
            Mode::Fleet => {
                for &r in &rows {
                    x.extend_from_slice(&prep.x[r * p..(r + 1) * p]);
                    role.push(prep.role[r]);
                }
            }
            Mode::Baseline => {
                let healthy = |r: usize| prep.role[r] == Role::Healthy;
                let bases = section_baselines(
                    &prep.x,
                    p,
                    &rows,
                    &prep.vehicle,
                    &prep.realization,
                    &healthy,
                );
                for (&r, base) in rows.iter().zip(bases) {
                    // None: no healthy run of this vehicle on another section.
                    let Some(base) = base else { continue };
                    for q in 0..p {
                        x.push(prep.x[r * p + q] - base[q]);
                    }
                    role.push(prep.role[r]);
                }
            }
        }
        let mut healthy = Vec::new();
        let mut faulty: [Vec<Vec<usize>>; 4] =
            std::array::from_fn(|d| vec![Vec::new(); prep.levels[d].len()]);
        let mut drawn: [Vec<usize>; 4] = Default::default();
        for (i, r) in role.iter().enumerate() {
            match *r {
                Role::Healthy => healthy.push(i),
                Role::Fault { damper, level } => faulty[damper][level].push(i),
                Role::Drawn { damper, .. } => drawn[damper].push(i),
                Role::Skip => {}
            }
        }
        View {
            x,
            role,
            healthy,
            faulty,
            drawn,
        }
    }

    /// The faulty rows of `damper` in groups: each tested level, then the drawn runs.
    fn fault_groups(&self, damper: usize) -> Vec<&[usize]> {
        let mut g: Vec<&[usize]> = self.faulty[damper].iter().map(|r| &r[..]).collect();
        if !self.drawn[damper].is_empty() {
            g.push(&self.drawn[damper]);
        }
        g
    }

    /// The drawn reduction of row `i` (0 for any other row).
    fn reduction(&self, i: usize) -> f64 {
        match self.role[i] {
            Role::Drawn { reduction, .. } => reduction,
            _ => 0.0,
        }
    }

    fn row(&self, i: usize, p: usize) -> &[f64] {
        &self.x[i * p..(i + 1) * p]
    }

    fn healthy(&self) -> &[usize] {
        &self.healthy
    }

    fn faulty(&self, damper: usize, level: usize) -> &[usize] {
        &self.faulty[damper][level]
    }
}

/// For each of `rows` (row ids into the flat `x`, `p` values per row; repeats count as often as
/// they appear), the mean of `x` over the baseline rows (`is_base`) among `rows` of the same
/// vehicle on other track sections; `None` where that vehicle has none there. The per-vehicle
/// reference of the baseline mode, shared by the analysis and by `detect`.
pub(crate) fn section_baselines(
    x: &[f64],
    p: usize,
    rows: &[usize],
    vehicle: &[u32],
    section: &[u64],
    is_base: &dyn Fn(usize) -> bool,
) -> Vec<Option<Vec<f64>>> {
    let mut by_vehicle: BTreeMap<u32, (Vec<f64>, usize)> = BTreeMap::new();
    let mut by_section: BTreeMap<(u32, u64), (Vec<f64>, usize)> = BTreeMap::new();
    let add = |e: &mut (Vec<f64>, usize), xr: &[f64]| {
        for (s, v) in e.0.iter_mut().zip(xr) {
            *s += v;
        }
        e.1 += 1;
    };
    for &r in rows.iter().filter(|&&r| is_base(r)) {
        let xr = &x[r * p..(r + 1) * p];
        let fresh = || (vec![0.0; p], 0);
        add(by_vehicle.entry(vehicle[r]).or_insert_with(fresh), xr);
        add(
            by_section
                .entry((vehicle[r], section[r]))
                .or_insert_with(fresh),
            xr,
        );
    }
    let zeros = (vec![0.0; p], 0);
    rows.iter()
        .map(|&r| {
            let (sv, nv) = by_vehicle.get(&vehicle[r])?;
            let (ss, ns) = by_section.get(&(vehicle[r], section[r])).unwrap_or(&zeros);
            let n = nv - ns;
            (n > 0).then(|| (0..p).map(|q| (sv[q] - ss[q]) / n as f64).collect())
        })
        .collect()
}

/// A fitted detector: its score, direction and threshold.
#[derive(Clone)]
struct Fit {
    score: ScoreDef,
    direction: f64,
    threshold: f64,
}

impl Fit {
    fn directed(&self, x: &[f64]) -> f64 {
        self.direction * self.score.eval(x)
    }
}

/// Numbers of one replicate, by key.
type Estimates = BTreeMap<String, f64>;

/// Pool-adjacent-violators isotonic (non-decreasing) fit of `y` with weights `w` (the textbook
/// form [`monotone_curve`] is checked against).
#[cfg(test)]
fn isotonic_weighted(y: &[f64], w: &[f64]) -> Vec<f64> {
    // Blocks: (weighted mean, total weight, values pooled).
    let mut blocks: Vec<(f64, f64, usize)> = Vec::new();
    for (&v, &wv) in y.iter().zip(w) {
        blocks.push((v, wv, 1));
        while blocks.len() > 1 {
            let (b, wb, nb) = blocks[blocks.len() - 1];
            let (a, wa, na) = blocks[blocks.len() - 2];
            if a <= b {
                break;
            }
            blocks.pop();
            let last = blocks.len() - 1;
            blocks[last] = ((a * wa + b * wb) / (wa + wb), wa + wb, na + nb);
        }
    }
    blocks
        .into_iter()
        .flat_map(|(v, _, n)| std::iter::repeat_n(v, n))
        .collect()
}

/// [`isotonic_weighted`] with equal weights.
#[cfg(test)]
pub(crate) fn isotonic(y: &[f64]) -> Vec<f64> {
    isotonic_weighted(y, &vec![1.0; y.len()])
}

/// The monotone Pd curve of observations (loss, pd, weight): a tested level is one observation
/// weighted by its rows, a run with a drawn reduction one of weight 1 and value 0 or 1, the
/// healthy rows one at loss 0. The weighted pool-adjacent-violators fit's blocks become the
/// curve's knots, each at its weighted mean loss with its value (a tested level stays at its
/// loss), so that linear interpolation between knots does not jump at a block's edge; returns
/// (loss, fitted pd), increasing.
pub(crate) fn monotone_curve(obs: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
    let mut o: Vec<(f64, f64, f64)> = obs
        .iter()
        .copied()
        .filter(|&(x, y, w)| x.is_finite() && y.is_finite() && w > 0.0)
        .collect();
    o.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Blocks: (Σ w·x, Σ w·y, Σ w), pooled while the last two decrease (equal losses pool too).
    let mut blocks: Vec<(f64, f64, f64, f64)> = Vec::new();
    for (x, y, w) in o {
        match blocks.last_mut() {
            Some(b) if b.3 == x => {
                b.0 += w * x;
                b.1 += w * y;
                b.2 += w;
            }
            _ => blocks.push((w * x, w * y, w, x)),
        }
        while blocks.len() > 1 {
            let n = blocks.len();
            let (a, b) = (blocks[n - 2], blocks[n - 1]);
            if a.1 / a.2 <= b.1 / b.2 {
                break;
            }
            blocks.pop();
            blocks[n - 2] = (a.0 + b.0, a.1 + b.1, a.2 + b.2, b.3);
        }
    }
    blocks
        .into_iter()
        .map(|(sx, sy, w, _)| (sx / w, sy / w))
        .collect()
}

/// The first loss at which a monotone curve reaches `target`, interpolating linearly between
/// its points; +∞ when it never does.
pub(crate) fn crossing(curve: &[(f64, f64)], target: f64) -> f64 {
    for k in 0..curve.len() {
        let (x1, y1) = curve[k];
        if y1 >= target {
            if k == 0 {
                return x1;
            }
            let (x0, y0) = curve[k - 1];
            if y1 <= y0 {
                return x0;
            }
            return x0 + (target - y0) / (y1 - y0) * (x1 - x0);
        }
    }
    f64::INFINITY
}

/// The curve at `x` by linear interpolation (NaN outside its range).
pub(crate) fn curve_at(curve: &[(f64, f64)], x: f64) -> f64 {
    let k = curve.partition_point(|p| p.0 < x);
    match (k.checked_sub(1).map(|j| curve[j]), curve.get(k)) {
        (_, Some(&(x1, y1))) if x1 == x => y1,
        (Some((x0, y0)), Some(&(x1, y1))) => y0 + (x - x0) / (x1 - x0) * (y1 - y0),
        _ => f64::NAN,
    }
}

/// The loss at which the isotonic fit of (reduction, pd) levels — anchored at (0, pfa), equal
/// weights — first reaches `target`, by linear interpolation; +∞ when it never does.
#[cfg(test)]
pub(crate) fn min_loss(pfa: f64, points: &[(f64, f64)], target: f64) -> f64 {
    let mut obs = vec![(0.0, pfa, 1.0)];
    obs.extend(points.iter().map(|&(r, pd)| (r, pd, 1.0)));
    crossing(&monotone_curve(&obs), target)
}

/// Losses at which the fitted Pd curve is reported.
pub const CURVE_LOSSES: [f64; 20] = [
    0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85,
    0.9, 0.95, 1.0,
];

/// AUC (Mann–Whitney U / (n·m), ties half) of ascending-sorted scores, in one merge pass.
pub(crate) fn auc_sorted(neg: &[f64], pos: &[f64]) -> f64 {
    let (mut below, mut equal_end) = (0usize, 0usize);
    let mut twice_u: u128 = 0;
    for &x in pos {
        while below < neg.len() && neg[below] < x {
            below += 1;
        }
        equal_end = equal_end.max(below);
        while equal_end < neg.len() && neg[equal_end] == x {
            equal_end += 1;
        }
        twice_u += 2 * below as u128 + (equal_end - below) as u128;
    }
    twice_u as f64 / (2.0 * neg.len() as f64 * pos.len() as f64)
}

/// Mean AUC over fault groups of `score` (direction +1) on the view's rows.
fn mean_auc(view: &View, p: usize, score: &ScoreDef, neg: &[usize], pos: &[&[usize]]) -> f64 {
    let s = |rows: &[usize]| -> Vec<f64> {
        let mut v: Vec<f64> = rows
            .iter()
            .map(|&i| score.eval(view.row(i, p)) + 0.0)
            .collect();
        v.sort_unstable_by(f64::total_cmp);
        v
    };
    let n = s(neg);
    let aucs: Vec<f64> = pos
        .iter()
        .filter(|r| !r.is_empty())
        .map(|r| auc_sorted(&n, &s(r)))
        .collect();
    aucs.iter().sum::<f64>() / aucs.len().max(1) as f64
}

/// The plain scores: every point, and the ratio of every pair (in table order).
fn plain_scores(p: usize) -> Vec<ScoreDef> {
    let mut v: Vec<ScoreDef> = (0..p).map(|q| ScoreDef::Point { p: q }).collect();
    for a in 0..p {
        for b in a + 1..p {
            v.push(ScoreDef::Ratio { a, b });
        }
    }
    v
}

/// The detectors of one damper fitted on the training rows.
#[derive(Clone)]
struct Fitted {
    /// The best score by mean training AUC among the plain scores and the Fisher pairs.
    chosen: Fit,
    /// Every plain score with its training direction and threshold (the per-feature table).
    plain: Vec<Fit>,
}

/// Fits the detectors of `damper` on the training view.
fn fit_detector(
    prep: &Prep,
    train: &View,
    damper: usize,
    pfa: f64,
    opts_set_discriminant: bool,
) -> Option<Fitted> {
    let p = prep.p;
    let neg = train.healthy();
    let pos = train.fault_groups(damper);
    if neg.is_empty() || pos.iter().all(|r| r.is_empty()) {
        return None;
    }
    let threshold = |score: &ScoreDef, direction: f64| {
        let h: Vec<f64> = neg
            .iter()
            .map(|&i| direction * score.eval(train.row(i, p)))
            .collect();
        operating_point(&h, &[], pfa).threshold
    };
    let directed_auc = |score: &ScoreDef| {
        let m = mean_auc(train, p, score, neg, &pos);
        if m >= 0.5 {
            (m, 1.0)
        } else {
            (1.0 - m, -1.0)
        }
    };
    let mut best: Option<(f64, ScoreDef, f64)> = None;
    let mut plain = Vec::new();
    for score in plain_scores(p) {
        let (m, direction) = directed_auc(&score);
        if best.as_ref().is_none_or(|b| m > b.0) {
            best = Some((m, score.clone(), direction));
        }
        plain.push(Fit {
            threshold: threshold(&score, direction),
            score,
            direction,
        });
    }
    for a in 0..p {
        for b in a + 1..p {
            let mut xs = Vec::new();
            let mut labels = Vec::new();
            for (class, rows) in std::iter::once((0usize, neg)).chain(pos.iter().map(|r| (1, *r))) {
                for &i in rows {
                    let x = train.row(i, p);
                    xs.extend_from_slice(&[x[a], x[b]]);
                    labels.push(class);
                }
            }
            if let Some(m) = Lda::fit(2, &xs, &labels, 2) {
                let (w, c) = m.linear(1, 0);
                let score = ScoreDef::Fisher {
                    a,
                    b,
                    w: [w[0], w[1]],
                    c,
                };
                let (m, direction) = directed_auc(&score);
                if best.as_ref().is_none_or(|b| m > b.0) {
                    best = Some((m, score, direction));
                }
            }
        }
    }
    if opts_set_discriminant && p > 2 {
        let mut xs = Vec::new();
        let mut labels = Vec::new();
        for (class, rows) in std::iter::once((0usize, neg)).chain(pos.iter().map(|r| (1, *r))) {
            for &i in rows {
                xs.extend_from_slice(train.row(i, p));
                labels.push(class);
            }
        }
        if let Some(m) = Lda::fit(p, &xs, &labels, 2) {
            let (w, c) = m.linear(1, 0);
            let score = ScoreDef::Linear {
                idx: (0..p).collect(),
                w,
                c,
            };
            let (m, direction) = directed_auc(&score);
            if best.as_ref().is_none_or(|b| m > b.0) {
                best = Some((m, score, direction));
            }
        }
    }
    let (_, score, direction) = best?;
    Some(Fitted {
        chosen: Fit {
            threshold: threshold(&score, direction),
            score,
            direction,
        },
        plain,
    })
}

/// Scores fit `f` of damper `d` on the test view into `est` under `prefix`: its false-alarm
/// rate, Pd at each tested level, and the smallest detectable loss on the monotone curve of the
/// healthy rows, the tested levels and the runs with a drawn reduction; with `full` also the AUC
/// at each level and the curve at [`CURVE_LOSSES`] (the chosen detectors; the per-feature table
/// leaves the AUC to the descriptive layer).
#[allow(clippy::too_many_arguments)]
fn score_fit(
    prep: &Prep,
    test: &View,
    f: &Fit,
    d: usize,
    prefix: &str,
    target: f64,
    full: bool,
    est: &mut Estimates,
) {
    let p = prep.p;
    let neg = test.healthy();
    let mut h: Vec<f64> = neg.iter().map(|&i| f.directed(test.row(i, p))).collect();
    let above = |v: &[f64]| v.iter().filter(|&&x| x > f.threshold).count();
    let rate = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            above(v) as f64 / v.len() as f64
        }
    };
    let pfa = rate(&h);
    est.insert(format!("{prefix}.pfa"), pfa);
    if full {
        h.sort_unstable_by(f64::total_cmp);
    }
    let mut obs = vec![(0.0, pfa, neg.len() as f64)];
    for (l, &r) in prep.levels[d].iter().enumerate() {
        let rows = test.faulty(d, l);
        let mut pos: Vec<f64> = rows.iter().map(|&i| f.directed(test.row(i, p))).collect();
        let pd = rate(&pos);
        if full {
            pos.sort_unstable_by(f64::total_cmp);
            let auc = if pos.is_empty() || h.is_empty() {
                f64::NAN
            } else {
                auc_sorted(&h, &pos)
            };
            est.insert(format!("{prefix}.auc.{r}"), auc);
        }
        est.insert(format!("{prefix}.pd.{r}"), pd);
        obs.push((r, pd, rows.len() as f64));
    }
    for &i in &test.drawn[d] {
        let alarm = f.directed(test.row(i, p)) > f.threshold;
        obs.push((test.reduction(i), f64::from(u8::from(alarm)), 1.0));
    }
    let c = monotone_curve(&obs);
    est.insert(format!("{prefix}.min_loss"), crossing(&c, target));
    if full {
        for g in CURVE_LOSSES {
            est.insert(format!("{prefix}.curve.{g}"), curve_at(&c, g));
        }
    }
}

/// Fraction of `rows` whose directed score exceeds the threshold (of any of `fits`).
fn alarm_rate(view: &View, p: usize, rows: &[usize], fits: &[(&Fit, f64)]) -> f64 {
    if rows.is_empty() {
        return f64::NAN;
    }
    let hits = rows
        .iter()
        .filter(|&&i| fits.iter().any(|(f, t)| f.directed(view.row(i, p)) > *t))
        .count();
    hits as f64 / rows.len() as f64
}

/// Per-detector threshold at training rate `q` on the training healthy rows.
fn thresholds_at(fits: &[Fit], train: &View, p: usize, neg: &[usize], q: f64) -> Vec<f64> {
    fits.iter()
        .map(|f| {
            let h: Vec<f64> = neg.iter().map(|&i| f.directed(train.row(i, p))).collect();
            operating_point(&h, &[], q).threshold
        })
        .collect()
}

/// One full analysis of a mode on one replicate (train and test views); the fits of the point
/// estimate come back for the report.
fn evaluate(
    prep: &Prep,
    train: &View,
    test: &View,
    mode: Mode,
    opts: &HeldOutOptions,
    est: &mut Estimates,
) -> Vec<Option<Fitted>> {
    let p = prep.p;
    let k = mode.key();
    let fitted: Vec<Option<Fitted>> = (0..4)
        .map(|d| fit_detector(prep, train, d, opts.pfa, opts.set_discriminant))
        .collect();
    let neg_test = test.healthy();
    let neg_train = train.healthy();
    for (d, fit) in fitted.iter().enumerate() {
        let Some(f) = fit else { continue };
        let name = Damper::ALL[d].name();
        let target = opts.pd_target;
        score_fit(
            prep,
            test,
            &f.chosen,
            d,
            &format!("{k}.{name}"),
            target,
            true,
            est,
        );
        for pf in &f.plain {
            let prefix = format!("{k}.f.{}.{name}", pf.score.name(&prep.points));
            score_fit(prep, test, pf, d, &prefix, target, false, est);
        }
    }
    // The mean over dampers of the smallest detectable loss (not reached counts as
    // `explore::UNREACHED`): a sensor set's one-number score.
    let losses: Vec<f64> = (0..4)
        .filter(|&d| fitted[d].is_some())
        .filter_map(|d| est.get(&format!("{k}.{}.min_loss", Damper::ALL[d].name())))
        .map(|&x| {
            if x.is_finite() {
                x
            } else {
                super::explore::UNREACHED
            }
        })
        .collect();
    if !losses.is_empty() {
        est.insert(
            format!("{k}.mean_min_loss"),
            losses.iter().sum::<f64>() / losses.len() as f64,
        );
    }
    let fits: Vec<Option<Fit>> = fitted
        .iter()
        .map(|f| f.as_ref().map(|f| f.chosen.clone()))
        .collect();
    // The monitor: the fitted detectors together, their common training rate q bisected so that
    // the OR of them on the training healthy rows stays within the target.
    let deployed: Vec<Fit> = fits.iter().flatten().cloned().collect();
    if !deployed.is_empty() && !neg_train.is_empty() {
        let or_rate = |q: f64| {
            let t = thresholds_at(&deployed, train, p, neg_train, q);
            let pairs: Vec<(&Fit, f64)> = deployed.iter().zip(t).collect();
            alarm_rate(train, p, neg_train, &pairs)
        };
        let (mut lo, mut hi) = (0.0, opts.pfa);
        if or_rate(hi) <= opts.pfa {
            lo = hi;
        } else {
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                if or_rate(mid) <= opts.pfa {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
        }
        let t = thresholds_at(&deployed, train, p, neg_train, lo);
        let pairs: Vec<(&Fit, f64)> = deployed.iter().zip(t.iter().copied()).collect();
        est.insert(format!("{k}.monitor.q"), lo);
        est.insert(
            format!("{k}.monitor.pfa"),
            alarm_rate(test, p, neg_test, &pairs),
        );
        let own: Vec<(&Fit, f64)> = deployed.iter().map(|f| (f, f.threshold)).collect();
        est.insert(
            format!("{k}.monitor.uncalibrated_pfa"),
            alarm_rate(test, p, neg_test, &own),
        );
        let mut j = 0;
        for (d, fit) in fits.iter().enumerate() {
            if fit.is_none() {
                continue;
            }
            est.insert(format!("{k}.monitor.threshold.{d}"), t[j]);
            j += 1;
            for (l, &r) in prep.levels[d].iter().enumerate() {
                let rows = test.faulty(d, l);
                est.insert(
                    format!("{k}.{}.monitor_pd.{r}", Damper::ALL[d].name()),
                    alarm_rate(test, p, rows, &pairs),
                );
            }
        }
    }
    isolation(prep, train, test, k, est);
    fitted
}

/// Balanced isolation accuracy (equal priors) of a pooled-covariance Gaussian classifier.
fn isolation(prep: &Prep, train: &View, test: &View, k: &str, est: &mut Estimates) {
    let p = prep.p;
    let present: Vec<usize> = (0..4)
        .filter(|&d| !prep.levels[d].is_empty() || prep.has_drawn[d])
        .collect();
    if present.is_empty() {
        return;
    }
    let class_of = |role: Role| -> Option<usize> {
        match role {
            Role::Healthy => Some(0),
            Role::Fault { damper, .. } | Role::Drawn { damper, .. } => {
                present.iter().position(|&d| d == damper).map(|c| c + 1)
            }
            Role::Skip => None,
        }
    };
    let (mut xs, mut labels) = (Vec::new(), Vec::new());
    for (i, &role) in train.role.iter().enumerate() {
        if let Some(c) = class_of(role) {
            xs.extend_from_slice(train.row(i, p));
            labels.push(c);
        }
    }
    let Some(model) = Lda::fit(p, &xs, &labels, present.len() + 1) else {
        return;
    };
    // recall[class][level] = (right, n); healthy at level index 0.
    let mut by_level: BTreeMap<u64, Vec<(usize, usize)>> = BTreeMap::new();
    let mut pooled = vec![(0usize, 0usize); present.len() + 1];
    for (i, &role) in test.role.iter().enumerate() {
        let Some(c) = class_of(role) else { continue };
        let right = usize::from(model.predict(test.row(i, p)) == c);
        pooled[c].0 += right;
        pooled[c].1 += 1;
        if let Role::Fault { damper, level } = role {
            let r = prep.levels[damper][level];
            let e = by_level
                .entry(r.to_bits())
                .or_insert_with(|| vec![(0, 0); present.len() + 1]);
            e[c].0 += right;
            e[c].1 += 1;
        }
    }
    let balanced = |v: &[(usize, usize)]| -> f64 {
        let recalls: Vec<f64> = v
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(r, n)| *r as f64 / *n as f64)
            .collect();
        recalls.iter().sum::<f64>() / recalls.len().max(1) as f64
    };
    for (bits, v) in &by_level {
        est.insert(
            format!("{k}.iso.{}", f64::from_bits(*bits)),
            balanced(&v[1..]),
        );
    }
    est.insert(format!("{k}.iso.overall"), balanced(&pooled));
    if pooled[0].1 > 0 {
        est.insert(
            format!("{k}.iso.healthy_recall"),
            pooled[0].0 as f64 / pooled[0].1 as f64,
        );
    }
}

/// A two-stage resample: units with replacement, then each drawn unit's clusters (or whatever
/// `T` the units hold) with replacement.
pub(crate) fn resample<T: Copy>(units: &[Vec<T>], rng: &mut impl Rng) -> Vec<T> {
    let mut out = Vec::new();
    for _ in 0..units.len() {
        let u = &units[rng.gen_range(0..units.len())];
        for _ in 0..u.len() {
            out.push(u[rng.gen_range(0..u.len())]);
        }
    }
    out
}

/// The rows of `table` on the training side of its split (the units a held-out analysis of
/// `table` makes its choices on).
pub(crate) fn training_table(table: &RunTable) -> RunTable {
    let prep = prepare(table);
    let mut keep = vec![false; table.rows.len()];
    for &c in prep.sides[0].iter().flatten() {
        for &r in &prep.clusters[c] {
            keep[r] = true;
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

/// The held-out analysis of the table (the points as given).
pub fn held_out(table: &RunTable, opts: &HeldOutOptions) -> Option<HeldOut> {
    let prep = prepare(table);
    if prep.sides.iter().any(|s| s.is_empty()) {
        return None;
    }
    let modes: Vec<Mode> = if prep.multi_vehicle {
        vec![Mode::Fleet, Mode::Baseline]
    } else {
        vec![Mode::Fleet]
    };
    let all = |side: usize| -> Vec<usize> { prep.sides[side].iter().flatten().copied().collect() };
    let (train_all, test_all) = (all(0), all(1));
    let mut point = Estimates::new();
    let mut fits_of: BTreeMap<Mode, Vec<Option<Fitted>>> = BTreeMap::new();
    for &m in &modes {
        let tr = View::build(&prep, &train_all, m);
        let te = View::build(&prep, &test_all, m);
        fits_of.insert(m, evaluate(&prep, &tr, &te, m, opts, &mut point));
    }
    let replicates: Vec<Estimates> = (0..opts.replicates)
        .into_par_iter()
        .map(|b| {
            let mut rng = rand::rngs::StdRng::seed_from_u64(
                opts.seed ^ (b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            let tr_c = resample(&prep.sides[0], &mut rng);
            let te_c = resample(&prep.sides[1], &mut rng);
            let mut e = Estimates::new();
            for &m in &modes {
                let tr = View::build(&prep, &tr_c, m);
                let te = View::build(&prep, &te_c, m);
                evaluate(&prep, &tr, &te, m, opts, &mut e);
            }
            e
        })
        .collect();
    let g = prep.sides[0].len().min(prep.sides[1].len());
    let method = super::bootstrap::method(opts.replicates, g);
    let interval = |key: &str| -> Interval {
        let value = point.get(key).copied().unwrap_or(f64::NAN);
        let v: Vec<f64> = replicates
            .iter()
            .filter_map(|e| e.get(key).copied())
            .collect();
        super::bootstrap::interval_of(value, v, g)
    };
    let test_view = View::build(&prep, &test_all, Mode::Fleet);
    let mut results = Vec::new();
    for &m in &modes {
        let k = m.key();
        let mut detectors = Vec::new();
        let fits = &fits_of[&m];
        let mut features = Vec::new();
        for (d, fit) in fits.iter().enumerate() {
            let Some(fitted) = fit else { continue };
            let f = &fitted.chosen;
            let name = Damper::ALL[d].name();
            for pf in &fitted.plain {
                let fname = pf.score.name(&prep.points);
                let key = |what: &str| format!("{k}.f.{fname}.{name}.{what}");
                features.push(FeatureScore {
                    damper: Damper::ALL[d],
                    feature: fname.clone(),
                    direction: pf.direction,
                    threshold: pf.threshold,
                    pfa: interval(&key("pfa")),
                    levels: prep.levels[d]
                        .iter()
                        .map(|&r| (r, interval(&key(&format!("pd.{r}")))))
                        .collect(),
                    min_loss: interval(&key("min_loss")),
                });
            }
            detectors.push(DetectorResult {
                damper: Damper::ALL[d],
                feature: f.score.name(&prep.points),
                score: f.score.clone(),
                direction: f.direction,
                threshold: f.threshold,
                monitor_threshold: point
                    .get(&format!("{k}.monitor.threshold.{d}"))
                    .copied()
                    .unwrap_or(f64::NAN),
                pfa: interval(&format!("{k}.{name}.pfa")),
                levels: prep.levels[d]
                    .iter()
                    .enumerate()
                    .map(|(l, &r)| LevelResult {
                        reduction: r,
                        n_test: test_view.faulty(d, l).len(),
                        auc: interval(&format!("{k}.{name}.auc.{r}")),
                        pd: interval(&format!("{k}.{name}.pd.{r}")),
                        monitor_pd: interval(&format!("{k}.{name}.monitor_pd.{r}")),
                    })
                    .collect(),
                n_drawn_test: test_view.drawn[d].len(),
                curve: CURVE_LOSSES
                    .iter()
                    .map(|&g| (g, interval(&format!("{k}.{name}.curve.{g}"))))
                    .collect(),
                min_loss: interval(&format!("{k}.{name}.min_loss")),
            });
        }
        let mut levels: Vec<f64> = prep.levels.iter().flatten().copied().collect();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        results.push(ModeResult {
            mode: m,
            detectors,
            features,
            mean_min_loss: interval(&format!("{k}.mean_min_loss")),
            monitor_q: point
                .get(&format!("{k}.monitor.q"))
                .copied()
                .unwrap_or(f64::NAN),
            monitor_pfa: interval(&format!("{k}.monitor.pfa")),
            uncalibrated_pfa: interval(&format!("{k}.monitor.uncalibrated_pfa")),
            isolation: levels
                .iter()
                .map(|&r| IsolationLevel {
                    reduction: r,
                    balanced_accuracy: interval(&format!("{k}.iso.{r}")),
                })
                .collect(),
            isolation_overall: interval(&format!("{k}.iso.overall")),
            healthy_recall: interval(&format!("{k}.iso.healthy_recall")),
        });
    }
    let count_healthy = |side: &[usize]| {
        side.iter()
            .flat_map(|&c| prep.clusters[c].iter())
            .filter(|&&r| prep.role[r] == Role::Healthy)
            .count()
    };
    Some(HeldOut {
        options: opts.clone(),
        unit: if prep.multi_vehicle {
            "vehicle".into()
        } else {
            "realization".into()
        },
        units_train: prep.sides[0].len(),
        units_test: prep.sides[1].len(),
        healthy_train: count_healthy(&train_all),
        healthy_test: count_healthy(&test_all),
        method,
        modes: results,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::{auc, RunRow};

    /// A row of a c11 loss `r` with ln RMS `ln` at B11, B21, Bw11.
    fn c11_row(config: u32, real: u64, vehicle: u32, window: u32, r: f64, ln: [f64; 3]) -> RunRow {
        RunRow {
            config,
            realization: real,
            vehicle,
            window,
            damping: [1.0 - r, 1.0, 1.0, 1.0],
            sigma_mm: 1.5,
            speed_kmh: 137.0,
            payload_kg: 0.0,
            rms: ln.iter().map(|x| x.exp()).collect(),
        }
    }

    /// A synthetic fleet: `v` vehicles × `k` sections each; ln B11, B21, Bw11 = vehicle offset
    /// (on B11 only, sd `veh_sd`: a sensor gain) + a common track factor (sd 0.15) + noise
    /// (sd 0.03); a c11 loss r raises ln B11 by 0.3·r. Healthy and c11 at 50 %, 100 %; 2 windows.
    fn fleet(v: u32, k: u64, veh_sd: f64, seed: u64) -> RunTable {
        use crate::detect::lda::tests::normal;
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let offsets: Vec<f64> = (0..v).map(|_| veh_sd * normal(&mut rng)).collect();
        let mut rows = Vec::new();
        for real in 0..u64::from(v) * k {
            let veh = (real % u64::from(v)) as u32;
            let track: Vec<f64> = (0..2).map(|_| 0.15 * normal(&mut rng)).collect();
            for (config, r) in [(0u32, 0.0), (1, 0.5), (2, 1.0)] {
                for w in 0..2u32 {
                    let t = track[w as usize];
                    let b11 = offsets[veh as usize] + t + 0.3 * r + 0.03 * normal(&mut rng);
                    let b21 = t + 0.03 * normal(&mut rng);
                    let bw = t + 0.03 * normal(&mut rng);
                    rows.push(c11_row(config, real, veh, w, r, [b11, b21, bw]));
                }
            }
        }
        RunTable {
            points: vec!["B11".into(), "B21".into(), "Bw11".into()],
            rows,
        }
    }

    fn opts(replicates: usize) -> HeldOutOptions {
        HeldOutOptions {
            replicates,
            ..HeldOutOptions::default()
        }
    }

    #[test]
    fn a_realization_never_straddles_the_split_and_units_are_vehicles() {
        let t = fleet(6, 4, 0.1, 1);
        let prep = prepare(&t);
        assert!(prep.multi_vehicle);
        assert_eq!((prep.sides[0].len(), prep.sides[1].len()), (3, 3));
        for (side, units) in prep.sides.iter().enumerate() {
            for u in units {
                let veh: Vec<u32> = u
                    .iter()
                    .flat_map(|&c| prep.clusters[c].iter().map(|&r| t.rows[r].vehicle))
                    .collect();
                assert!(veh.iter().all(|&x| x == veh[0]), "a unit is one vehicle");
                assert_eq!(veh[0] as usize % 2, side, "even vehicle ids train");
                for &c in u {
                    let reals: Vec<u64> = prep.clusters[c]
                        .iter()
                        .map(|&r| t.rows[r].realization)
                        .collect();
                    assert!(reals.iter().all(|&x| x == reals[0]));
                    // Every configuration and window of the realization is in its cluster.
                    assert_eq!(reals.len(), 6);
                }
            }
        }
    }

    #[test]
    fn vehicle_offsets_cancel_in_the_baseline_but_not_in_a_fleet_threshold() {
        // Sensor offsets (sd 0.3 in ln B11) dwarf the 50 % signature (0.15): a fleet threshold
        // cannot separate it from a vehicle that reads high; the vehicle's own baseline can.
        let h = held_out(&fleet(24, 6, 0.3, 2), &opts(0)).unwrap();
        let pd50 = |m: Mode| {
            let mr = h.modes.iter().find(|x| x.mode == m).unwrap();
            mr.detectors[0].levels[0].pd.value
        };
        assert!(
            pd50(Mode::Baseline) > 0.95,
            "baseline Pd {}",
            pd50(Mode::Baseline)
        );
        assert!(pd50(Mode::Fleet) < 0.6, "fleet Pd {}", pd50(Mode::Fleet));
    }

    #[test]
    fn held_out_false_alarms_are_near_nominal_on_exchangeable_vehicles_with_an_interval() {
        // No vehicle effect: held-out vehicles are like the training ones, so the held-out Pfa of
        // a 5 % threshold is 5 % up to sampling, and its interval covers 5 %.
        let h = held_out(&fleet(40, 4, 0.0, 3), &opts(100)).unwrap();
        let d = &h.modes[0].detectors[0];
        assert!((0.01..=0.12).contains(&d.pfa.value), "{:?}", d.pfa);
        assert!(d.pfa.lo <= 0.05 && 0.05 <= d.pfa.hi, "{:?}", d.pfa);
        assert!(h.method.contains("percentile"), "{}", h.method);
        // With few vehicles the t-scaled interval is used and said.
        let few = held_out(&fleet(8, 4, 0.0, 4), &opts(50)).unwrap();
        assert!(few.method.contains("t(3)"), "{}", few.method);
    }

    #[test]
    fn the_merge_auc_is_the_pair_count_auc() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for trial in 0..40 {
            let grid = if trial % 2 == 0 { 6.0 } else { 1e6 };
            let mut neg: Vec<f64> = (0..rng.gen_range(1..50))
                .map(|_| (rng.gen::<f64>() * grid).floor())
                .collect();
            let mut pos: Vec<f64> = (0..rng.gen_range(1..50))
                .map(|_| (rng.gen::<f64>() * grid + 1.0).floor())
                .collect();
            let want = auc(&neg, &pos);
            neg.sort_by(f64::total_cmp);
            pos.sort_by(f64::total_cmp);
            assert!(
                (auc_sorted(&neg, &pos) - want).abs() < 1e-15,
                "trial {trial}"
            );
        }
    }

    #[test]
    fn drawn_reductions_give_the_closed_form_smallest_detectable_loss() {
        // Beside the 50 % and 100 % levels, a configuration whose runs each draw their c11 loss
        // r uniform in [0, 1]. ln B11 − ln B21 = 0.3·r + noise (σ = 0.03·√2 = 0.0424), so at a
        // 5 % threshold (1.645 σ) Pd(r) = Φ((0.3 r − 0.0698)/0.0424) reaches 0.9 at r = 0.414;
        // the ratio (or a Fisher pair ≈ it) is the best score.
        let mut t = fleet(40, 6, 0.0, 5);
        use crate::detect::lda::tests::normal;
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let reals: Vec<u64> = t.rows.iter().map(|r| r.realization).collect();
        let mut seen = std::collections::BTreeSet::new();
        for &real in &reals {
            if !seen.insert(real) {
                continue;
            }
            let r: f64 = rng.gen();
            let track: f64 = 0.15 * normal(&mut rng);
            for w in 0..2u32 {
                let b21 = track + 0.03 * normal(&mut rng);
                let b11 = track + 0.3 * r + 0.03 * normal(&mut rng);
                let bw = track + 0.03 * normal(&mut rng);
                t.rows
                    .push(c11_row(3, real, (real % 40) as u32, w, r, [b11, b21, bw]));
            }
        }
        let h = held_out(&t, &opts(50)).unwrap();
        let d = &h.modes[0].detectors[0];
        assert_eq!(d.levels.len(), 2, "the drawn runs are not levels");
        assert_eq!(d.n_drawn_test, 20 * 6 * 2);
        assert!(
            (d.min_loss.value - 0.414).abs() < 0.05,
            "{:?} ({})",
            d.min_loss,
            d.feature
        );
        assert!(d.min_loss.lo < 0.414 + 0.02 && 0.414 - 0.02 < d.min_loss.hi);
        // The fitted curve is monotone and near Pd(0.3) = Φ((0.09 − 0.0698)/0.0424) = 0.68.
        let v: Vec<f64> = d
            .curve
            .iter()
            .map(|c| c.1.value)
            .filter(|x| x.is_finite())
            .collect();
        assert!(v.windows(2).all(|w| w[0] <= w[1]));
        let at03 = d
            .curve
            .iter()
            .find(|c| (c.0 - 0.3).abs() < 1e-9)
            .unwrap()
            .1
            .value;
        assert!((at03 - 0.68).abs() < 0.12, "{at03}");
    }

    #[test]
    fn the_weighted_curve_of_bernoulli_runs_crosses_where_the_probability_does() {
        // p(x) = x: the 0.9 crossing of the isotonic fit of 4,000 Bernoulli draws is near 0.9.
        let mut rng = rand::rngs::StdRng::seed_from_u64(2);
        let obs: Vec<(f64, f64, f64)> = (0..4000)
            .map(|_| {
                let x: f64 = rng.gen();
                (x, f64::from(u8::from(rng.gen::<f64>() < x)), 1.0)
            })
            .collect();
        let c = monotone_curve(&obs);
        assert!(
            (crossing(&c, 0.9) - 0.9).abs() < 0.04,
            "{}",
            crossing(&c, 0.9)
        );
        assert!((curve_at(&c, 0.5) - 0.5).abs() < 0.08);
        // Weights: (0, 0.05, ×100) and (0.2, 0, ×10) pool to 5/110 at the loss 2/110.
        let c = monotone_curve(&[(0.0, 0.05, 100.0), (0.2, 0.0, 10.0), (0.4, 0.5, 10.0)]);
        assert_eq!(c.len(), 2);
        assert!((c[0].0 - 2.0 / 110.0).abs() < 1e-15 && (c[0].1 - 5.0 / 110.0).abs() < 1e-15);
        assert_eq!(crossing(&c, 0.9), f64::INFINITY);
    }

    #[test]
    fn isotonic_pools_adjacent_violators() {
        assert_eq!(isotonic(&[1.0, 3.0, 2.0, 4.0]), vec![1.0, 2.5, 2.5, 4.0]);
        // The curve's knot values are the textbook weighted fit's, block by block.
        let (y, w) = (
            [0.3, 0.9, 0.2, 0.5, 0.4, 1.0],
            [1.0, 2.0, 1.0, 3.0, 1.0, 1.0],
        );
        let fit = isotonic_weighted(&y, &w);
        let obs: Vec<(f64, f64, f64)> = (0..6).map(|i| (i as f64, y[i], w[i])).collect();
        let mut knots: Vec<f64> = monotone_curve(&obs).iter().map(|k| k.1).collect();
        let mut blocks = fit.clone();
        blocks.dedup();
        knots.dedup();
        assert_eq!(knots, blocks);
        assert_eq!(isotonic(&[3.0, 2.0, 1.0]), vec![2.0, 2.0, 2.0]);
        assert_eq!(isotonic(&[0.1, 0.2]), vec![0.1, 0.2]);
    }

    #[test]
    fn min_loss_interpolates_the_monotone_fit() {
        // (0, 0.05), (0.25, 0.5), (0.5, 0.95): the 0.9 crossing lies at 0.25 + 0.4/0.45·0.25.
        let x = min_loss(0.05, &[(0.25, 0.5), (0.5, 0.95)], 0.9);
        assert!((x - (0.25 + 0.4 / 0.45 * 0.25)).abs() < 1e-12, "{x}");
        // A dip is pooled first: (0.5, 0.85), (0.75, 0.8) become 0.825 each; never 0.9.
        assert_eq!(
            min_loss(0.05, &[(0.25, 0.5), (0.5, 0.85), (0.75, 0.8)], 0.9),
            f64::INFINITY
        );
    }
}
