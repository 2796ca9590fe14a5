//! Which damper failed: LDA on ln RMS of all points, trained on even realizations, tested on odd.

use std::collections::BTreeMap;
use std::fmt;

use serde::Serialize;

use super::lda::Lda;
use super::{ConfigKind, ConfigSummary, Damper, DetectError, RunTable};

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
    /// counts\[true\]\[predicted\], indices into [`IsolationResult::classes`].
    pub confusion: Vec<Vec<usize>>,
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
    /// Overall counts\[true\]\[predicted\].
    pub confusion: Vec<Vec<usize>>,
    /// Per reduction level, increasing (0 = healthy).
    pub by_reduction: Vec<ReductionIsolation>,
}

fn accuracy(confusion: &[Vec<usize>]) -> (usize, f64) {
    let n: usize = confusion.iter().flatten().sum();
    let right: usize = (0..confusion.len()).map(|k| confusion[k][k]).sum();
    (n, right as f64 / n as f64)
}

/// Train and test the isolation classifier; `None` (with a warning) when it cannot run.
pub(crate) fn isolate(
    table: &RunTable,
    ln: &[Vec<f64>],
    configs: &[ConfigSummary],
    rows_of: &BTreeMap<u32, Vec<usize>>,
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
    let is_train = |r: usize| table.rows[r].realization.is_multiple_of(2);
    let dim = table.points.len();
    let (mut x, mut labels) = (Vec::new(), Vec::new());
    for &(r, k, _) in samples.iter().filter(|s| is_train(s.0)) {
        x.extend_from_slice(&ln[r]);
        labels.push(k);
    }
    let mut trained = vec![false; classes.len()];
    for &k in &labels {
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
    let model = Lda::fit(dim, &x, &labels, classes.len()).ok_or(DetectError::Singular)?;
    let nk = classes.len();
    let mut confusion = vec![vec![0usize; nk]; nk];
    let mut by_level: Vec<(f64, Vec<Vec<usize>>)> = Vec::new();
    for &&(r, k, reduction) in &test {
        let predicted = model.predict(&ln[r]);
        confusion[k][predicted] += 1;
        let level = match by_level.iter().position(|(l, _)| *l == reduction) {
            Some(i) => i,
            None => {
                by_level.push((reduction, vec![vec![0usize; nk]; nk]));
                by_level.len() - 1
            }
        };
        by_level[level].1[k][predicted] += 1;
    }
    by_level.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (n_test, acc) = accuracy(&confusion);
    Ok(Some(IsolationResult {
        classes,
        n_train: labels.len(),
        n_test,
        accuracy: acc,
        confusion,
        by_reduction: by_level
            .into_iter()
            .map(|(reduction, confusion)| {
                let (n_test, accuracy) = accuracy(&confusion);
                ReductionIsolation {
                    reduction,
                    n_test,
                    accuracy,
                    confusion,
                }
            })
            .collect(),
    }))
}
