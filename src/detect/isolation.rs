//! Which damper failed: LDA on ln RMS of all points, trained on even realizations, tested on odd.

use std::collections::BTreeMap;
use std::fmt;

use serde::Serialize;

use super::bootstrap::Bootstrap;
use super::lda::Lda;
use super::{ConfigKind, ConfigSummary, Damper, DetectError, Interval, RunTable};

/// An isolation class: the healthy vehicle or one failed damper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum IsoClass {
    /// All dampers intact.
    Healthy,
    /// This damper reduced (any tested level).
    Damper(Damper),
}

impl fmt::Display for IsoClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IsoClass::Healthy => f.write_str("healthy"),
            IsoClass::Damper(d) => d.fmt(f),
        }
    }
}

/// Isolation results on the test samples of one reduction level.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReductionIsolation {
    /// Damping reduction; 0 holds the healthy test samples.
    pub reduction: f64,
    /// Test samples at this level.
    pub n_test: usize,
    /// Fraction classified correctly.
    pub accuracy: f64,
    /// `accuracy` with its 95 % interval (test realizations resampled, the classifier fixed).
    pub accuracy_ci: Interval,
    /// counts\[true\]\[predicted\], indices into [`IsolationResult::classes`].
    pub confusion: Vec<Vec<usize>>,
    /// Row fractions of `confusion` with their intervals, \[true\]\[predicted\].
    pub fractions: Vec<Vec<Interval>>,
}

/// The isolation classifier's split, as the report names it: (training units, test units).
/// [`is_training_realization`] implements it.
pub const ISOLATION_SPLIT: (&str, &str) = ("the even realizations", "the odd ones");

/// Whether realization `r` trains the isolation classifier ([`ISOLATION_SPLIT`]).
pub fn is_training_realization(r: u64) -> bool {
    r.is_multiple_of(2)
}

/// The isolation classifier's test results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IsolationResult {
    /// Classes: healthy first, then dampers in c11 c12 c21 c22 order.
    pub classes: Vec<IsoClass>,
    /// Training samples (even realizations).
    pub n_train: usize,
    /// Test samples (odd realizations).
    pub n_test: usize,
    /// Overall fraction classified correctly.
    pub accuracy: f64,
    /// `accuracy` with its 95 % interval.
    pub accuracy_ci: Interval,
    /// Overall counts\[true\]\[predicted\].
    pub confusion: Vec<Vec<usize>>,
    /// Row fractions of `confusion` with their intervals.
    pub fractions: Vec<Vec<Interval>>,
    /// Per reduction level, increasing (0 = healthy).
    pub by_reduction: Vec<ReductionIsolation>,
}

fn accuracy<T: Copy + Into<f64>>(confusion: &[Vec<T>]) -> f64 {
    let n: f64 = confusion.iter().flatten().map(|&v| v.into()).sum();
    let right: f64 = (0..confusion.len()).map(|k| confusion[k][k].into()).sum();
    right / n
}

fn fractions<T: Copy + Into<f64>>(confusion: &[Vec<T>]) -> Vec<Vec<f64>> {
    confusion
        .iter()
        .map(|row| {
            let n: f64 = row.iter().map(|&v| v.into()).sum();
            row.iter()
                .map(|&v| if n > 0.0 { v.into() / n } else { f64::NAN })
                .collect()
        })
        .collect()
}

/// The isolation classifier, the one both the exploratory and the held-out isolation train: a
/// pooled-covariance Gaussian classifier (LDA, equal priors) over every column, one class for
/// healthy rows and one per damper.
pub(crate) struct Isolator(Lda);

impl Isolator {
    /// Trained on `rows` (a row and its class in 0..n_classes), all `dim` columns of each.
    pub(crate) fn fit<'a>(
        dim: usize,
        rows: impl IntoIterator<Item = (&'a [f64], usize)>,
        n_classes: usize,
    ) -> Option<Self> {
        let cols: Vec<usize> = (0..dim).collect();
        Lda::fit_rows(&cols, rows, n_classes).map(Self)
    }

    /// The most likely class of `x` (the first on ties).
    pub(crate) fn class_of(&self, x: &[f64]) -> usize {
        self.0.predict(x)
    }

    /// The most likely of the classes in `among` (the first on ties): the damper named once a
    /// fault is known.
    pub(crate) fn most_likely_of(
        &self,
        x: &[f64],
        among: std::ops::RangeInclusive<usize>,
    ) -> usize {
        let disc = self.0.discriminants(x);
        among
            .max_by(|&a, &b| disc[a].total_cmp(&disc[b]).then(b.cmp(&a)))
            .unwrap_or(0)
    }
}

/// Train and test the isolation classifier; `None` (with a warning) when it cannot run.
pub(crate) fn isolate(
    table: &RunTable,
    ln: &[Vec<f64>],
    configs: &[ConfigSummary],
    rows_of: &BTreeMap<u32, Vec<usize>>,
    boot: &Bootstrap,
    warnings: &mut Vec<String>,
) -> Result<Option<IsolationResult>, DetectError> {
    let mut classes = vec![IsoClass::Healthy];
    for c in configs {
        if let ConfigKind::Single { damper, .. } = c.kind {
            if !classes.contains(&IsoClass::Damper(damper)) {
                classes.push(IsoClass::Damper(damper));
            }
        }
    }
    if classes.len() < 2 {
        warnings.push("isolation skipped: no single-damper fault in the table".to_string());
        return Ok(None);
    }
    classes.sort();
    // (row, class, reduction) for every row that takes part.
    let mut samples: Vec<(usize, usize, f64)> = Vec::new();
    for c in configs {
        let (class, reduction) = match c.kind {
            ConfigKind::Healthy => (IsoClass::Healthy, 0.0),
            ConfigKind::Single { damper, reduction } => (IsoClass::Damper(damper), reduction),
            ConfigKind::Multi => continue,
        };
        let k = classes.iter().position(|&c| c == class).unwrap_or(0);
        samples.extend(rows_of[&c.config].iter().map(|&r| (r, k, reduction)));
    }
    let is_train = |r: usize| is_training_realization(table.rows[r].realization);
    let train: Vec<(&[f64], usize)> = samples
        .iter()
        .filter(|s| is_train(s.0))
        .map(|&(r, k, _)| (&ln[r][..], k))
        .collect();
    let mut trained = vec![false; classes.len()];
    for &(_, k) in &train {
        trained[k] = true;
    }
    if let Some(k) = trained.iter().position(|t| !t) {
        warnings.push(format!(
            "isolation skipped: class {} has no even-realization (training) rows",
            classes[k]
        ));
        return Ok(None);
    }
    let test: Vec<&(usize, usize, f64)> = samples.iter().filter(|s| !is_train(s.0)).collect();
    if test.is_empty() {
        warnings.push("isolation skipped: no odd-realization (test) rows".to_string());
        return Ok(None);
    }
    let n_train = train.len();
    let model =
        Isolator::fit(table.points.len(), train, classes.len()).ok_or(DetectError::Singular)?;
    let nk = classes.len();
    // (cluster, level, true, predicted) of every test row.
    let mut levels: Vec<f64> = test.iter().map(|s| s.2).collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let outcomes: Vec<(usize, usize, usize, usize)> = test
        .iter()
        .map(|&&(r, k, reduction)| {
            let level = levels.partition_point(|&l| l < reduction);
            (boot.cluster_of[r], level, k, model.class_of(&ln[r]))
        })
        .collect();
    // Weighted confusion matrices: index 0 overall, 1 + level per level.
    let confusions = |w: &dyn Fn(usize) -> f64| -> Vec<Vec<Vec<f64>>> {
        let mut m = vec![vec![vec![0.0; nk]; nk]; levels.len() + 1];
        for &(c, level, k, p) in &outcomes {
            m[0][k][p] += w(c);
            m[1 + level][k][p] += w(c);
        }
        m
    };
    let point = confusions(&|_| 1.0);
    let replicates: Vec<Vec<Vec<Vec<f64>>>> = boot
        .weights
        .iter()
        .map(|w| confusions(&|c| f64::from(w[c])))
        .collect();
    let ci = |stat: &dyn Fn(&[Vec<f64>]) -> f64, m: usize| -> Interval {
        let v = replicates.iter().map(|r| stat(&r[m])).collect();
        super::bootstrap::probability_interval_of(stat(&point[m]), v, boot.units)
    };
    let frac_ci = |m: usize| -> Vec<Vec<Interval>> {
        (0..nk)
            .map(|t| {
                (0..nk)
                    .map(|p| ci(&|c: &[Vec<f64>]| fractions(c)[t][p], m))
                    .collect()
            })
            .collect()
    };
    let counts = |m: usize| -> Vec<Vec<usize>> {
        point[m]
            .iter()
            .map(|row| row.iter().map(|&v| v as usize).collect())
            .collect()
    };
    let acc = |c: &[Vec<f64>]| accuracy(c);
    Ok(Some(IsolationResult {
        classes,
        n_train,
        n_test: test.len(),
        accuracy: accuracy(&point[0]),
        accuracy_ci: ci(&acc, 0),
        confusion: counts(0),
        fractions: frac_ci(0),
        by_reduction: levels
            .iter()
            .enumerate()
            .map(|(l, &reduction)| ReductionIsolation {
                reduction,
                n_test: outcomes.iter().filter(|o| o.1 == l).count(),
                accuracy: accuracy(&point[1 + l]),
                accuracy_ci: ci(&acc, 1 + l),
                confusion: counts(1 + l),
                fractions: frac_ci(1 + l),
            })
            .collect(),
    }))
}
