//! The detector as an estimator: a score chosen and fitted on training rows ([`choose`]), cross-
//! fitted by vehicle so that its threshold is calibrated on scores it was not fitted on
//! ([`cross_fit`]), and the calibrated thresholds ([`Calibrated::threshold`]).

use super::rows::SideRows;
use super::Mode;
use crate::detect::calibrate::{calibrated_threshold, Components};
use crate::detect::lda;
use crate::detect::roc::SortedNegatives;
use crate::detect::score::{plain_scores, ScoreDef, Scorer};

/// Which rows of a view a fit may use.
pub(super) type RowFilter<'a> = &'a dyn Fn(usize) -> bool;

/// Mean AUC of `score` (direction +1) over the fault groups, each against the indexed healthy
/// scores without sorting the group ([`SortedNegatives`]).
fn mean_auc(view: &SideRows, score: &ScoreDef, neg: &[usize], pos: &[Vec<usize>]) -> f64 {
    let n = SortedNegatives::new(neg.iter().map(|&i| score.eval(view.row(i))));
    let aucs: Vec<f64> = pos
        .iter()
        .filter(|r| !r.is_empty())
        .map(|r| n.auc(r.iter().map(|&i| score.eval(view.row(i)))))
        .collect();
    aucs.iter().sum::<f64>() / aucs.len().max(1) as f64
}

/// A candidate with the direction that makes its mean AUC at least ½, and that AUC.
fn directed(view: &SideRows, score: ScoreDef, neg: &[usize], pos: &[Vec<usize>]) -> (Scorer, f64) {
    let m = mean_auc(view, &score, neg, pos);
    let (auc, direction) = if m >= 0.5 { (m, 1.0) } else { (1.0 - m, -1.0) };
    (Scorer { score, direction }, auc)
}

/// The training rows a fit sees: healthy and each fault group of `damper`, filtered.
fn classes(view: &SideRows, damper: usize, keep: RowFilter) -> (Vec<usize>, Vec<Vec<usize>>) {
    let neg: Vec<usize> = view.healthy.iter().copied().filter(|&i| keep(i)).collect();
    let pos: Vec<Vec<usize>> = view
        .fault_groups(damper)
        .into_iter()
        .map(|g| g.iter().copied().filter(|&i| keep(i)).collect())
        .collect();
    (neg, pos)
}

/// The two-class Fisher discriminant of `cols` (healthy = 0, fault = 1) as (w, c).
fn fisher(
    view: &SideRows,
    cols: &[usize],
    neg: &[usize],
    pos: &[Vec<usize>],
) -> Option<(Vec<f64>, f64)> {
    let rows = |r: &[usize]| r.iter().map(|&i| view.row(i)).collect::<Vec<_>>();
    let faulty: Vec<&[f64]> = pos.iter().flat_map(|r| rows(r)).collect();
    lda::fisher(cols, rows(neg), faulty).map(|m| m.linear(1, 0))
}

/// The best score of `damper` on the kept training rows by mean AUC over its fault groups:
/// every point and ratio, every pair's Fisher discriminant and, with `set_discriminant`, one over
/// every column. Returns it with its training AUC.
pub(super) fn choose(
    view: &SideRows,
    damper: usize,
    keep: RowFilter,
    set_discriminant: bool,
) -> Option<(Scorer, f64)> {
    let (neg, pos) = classes(view, damper, keep);
    if neg.is_empty() || pos.iter().all(Vec::is_empty) {
        return None;
    }
    let p = view.p;
    let mut best: Option<(Scorer, f64)> = None;
    let mut offer = |c: (Scorer, f64)| {
        if best.as_ref().is_none_or(|b| c.1 > b.1) {
            best = Some(c);
        }
    };
    for score in plain_scores(p) {
        offer(directed(view, score, &neg, &pos));
    }
    for a in 0..p {
        for b in a + 1..p {
            if let Some((w, c)) = fisher(view, &[a, b], &neg, &pos) {
                let score = ScoreDef::Fisher {
                    a,
                    b,
                    w: [w[0], w[1]],
                    c,
                };
                offer(directed(view, score, &neg, &pos));
            }
        }
    }
    if set_discriminant && p > 2 {
        let idx: Vec<usize> = (0..p).collect();
        if let Some((w, c)) = fisher(view, &idx, &neg, &pos) {
            offer(directed(view, ScoreDef::Linear { idx, w, c }, &neg, &pos));
        }
    }
    best
}

/// A plain score's direction on the kept training rows, with its training AUC.
pub(super) fn orient(
    view: &SideRows,
    damper: usize,
    score: &ScoreDef,
    keep: RowFilter,
) -> Option<(Scorer, f64)> {
    let (neg, pos) = classes(view, damper, keep);
    if neg.is_empty() || pos.iter().all(Vec::is_empty) {
        return None;
    }
    Some(directed(view, score.clone(), &neg, &pos))
}

/// How a fitted score's healthy values are standardised: z = (directed score − center) / scale.
/// Fleet: the healthy rows' mean and SD. Baseline: the corrected score's healthy mean is its
/// constant by construction (docs/design.md §8), the SD the corrected rows'.
fn standardise(view: &SideRows, mode: Mode, s: &Scorer, rows: &[usize]) -> Option<(f64, f64)> {
    if rows.len() < 2 {
        return None;
    }
    let v: Vec<f64> = rows.iter().map(|&i| s.directed(view.row(i))).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let center = match mode {
        Mode::Fleet => mean,
        Mode::Baseline => s.directed_constant(),
    };
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (sd > 0.0 && sd.is_finite()).then_some((center, sd))
}

/// A deployed score with its calibration: the variance components of its out-of-fold
/// standardised healthy scores.
#[derive(Debug, Clone)]
pub(super) struct Calibrated {
    pub scorer: Scorer,
    pub center: f64,
    pub scale: f64,
    pub components: Components,
    /// Out-of-fold standardised scores of the view's healthy rows (in `view.healthy` order; as
    /// scored: corrected in baseline mode), for the monitor's correlation.
    pub oof: Vec<f64>,
    /// Training AUC of the deployed score.
    pub train_auc: f64,
}

impl Calibrated {
    /// The threshold on direction × score for content `content` (one window, or the mean of
    /// `windows`; baseline mode: given `baseline_sections` other sections of the vehicle).
    pub fn threshold(
        &self,
        mode: Mode,
        content: f64,
        windows: usize,
        baseline_sections: usize,
    ) -> f64 {
        calibrated_threshold(
            &self.components,
            mode.bound(),
            self.center,
            self.scale,
            content,
            windows,
            baseline_sections,
        )
    }
}

/// The number of cross-fitting folds.
pub const FOLDS: usize = 4;

/// The number of folds of a view and each row's fold: its unit's position among the view's units
/// mod [`FOLDS`] (every copy of a unit in a bootstrap sample shares its fold).
pub(super) fn folds_of(view: &SideRows) -> (usize, Vec<usize>) {
    let mut ranks: Vec<usize> = view.rank.clone();
    ranks.sort_unstable();
    ranks.dedup();
    let folds = FOLDS.min(ranks.len());
    let fold_of = view
        .rank
        .iter()
        .map(|r| ranks.binary_search(r).expect("a rank of the view") % folds.max(1))
        .collect();
    (folds, fold_of)
}

/// The score fitted without each fold (`None` where that fit fails).
pub(super) fn fold_fits(
    view: &SideRows,
    fit: &dyn Fn(RowFilter) -> Option<(Scorer, f64)>,
) -> Vec<Option<Scorer>> {
    let (folds, fold_of) = folds_of(view);
    (0..folds)
        .map(|f| fit(&|i: usize| fold_of[i] != f).map(|x| x.0))
        .collect()
}

/// Fits `fit` on every kept training row (the deployed score) and on each fold's complement,
/// the folds by unit (copies of a unit share a fold, so no fold sees its own rows); standardises
/// each fold's healthy rows with the score fitted without them, and calibrates on those
/// out-of-fold scores. With fewer than two units, or without `cross` (a plain score, whose only
/// fitted parameter is its direction), out-of-fold is in-sample.
pub(super) fn cross_fit(
    view: &SideRows,
    mode: Mode,
    fit: &dyn Fn(RowFilter) -> Option<(Scorer, f64)>,
    cross: bool,
) -> Option<Calibrated> {
    let (deployed, train_auc) = fit(&|_| true)?;
    let all: Vec<usize> = view.healthy.clone();
    let (center, scale) = standardise(view, mode, &deployed, &all)?;
    let (folds, fold_of) = folds_of(view);
    let mut oof = vec![f64::NAN; all.len()];
    let mut raw = vec![f64::NAN; all.len()];
    let mut fill = |s: &Scorer, c: f64, sd: f64, pick: &dyn Fn(usize) -> bool| {
        for (k, &i) in all.iter().enumerate() {
            if pick(i) {
                oof[k] = (s.directed(view.row(i)) - c) / sd;
                raw[k] = s.directed(view.raw_row(i)) / sd;
            }
        }
    };
    if folds < 2 || !cross {
        fill(&deployed, center, scale, &|_| true);
    } else {
        for (f, fitted) in fold_fits(view, fit).into_iter().enumerate() {
            let out = |i: usize| fold_of[i] != f;
            let s = fitted.as_ref().unwrap_or(&deployed);
            let rest: Vec<usize> = all.iter().copied().filter(|&i| out(i)).collect();
            let (c, sd) = standardise(view, mode, s, &rest).unwrap_or((center, scale));
            fill(s, c, sd, &|i| fold_of[i] == f);
        }
    }
    // Fleet: the components of z itself (the vehicle component is what a new vehicle brings).
    // Baseline: the within-vehicle components of the uncorrected score (the vehicle cancels).
    let values = match mode {
        Mode::Fleet => &oof,
        Mode::Baseline => &raw,
    };
    let obs: Vec<(u64, u64, f64)> = all
        .iter()
        .zip(values)
        .filter(|(_, v)| v.is_finite())
        .map(|(&i, &v)| (view.unit[i], view.section[i], v))
        .collect();
    let components = Components::of(&obs)?;
    Some(Calibrated {
        scorer: deployed,
        center,
        scale,
        components,
        oof,
        train_auc,
    })
}
