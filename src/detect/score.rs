//! Scores of a row's ln RMS values: the candidates a detector chooses among.
//!
//! Every score is linear in ln RMS (a point, the difference of two, or a Fisher discriminant
//! w·x + c), so the per-vehicle baseline can be applied to the score as well as to the row: the
//! score of a baseline-corrected row is the row's score minus the baseline rows' mean score plus
//! the constant c ([`ScoreDef::constant`]).
//!
//! Must not: fit anything, read tables or print.

use serde::{Deserialize, Serialize};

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

    /// The constant term (the score of a row of zeros).
    pub fn constant(&self) -> f64 {
        match *self {
            ScoreDef::Point { .. } | ScoreDef::Ratio { .. } => 0.0,
            ScoreDef::Fisher { c, .. } | ScoreDef::Linear { c, .. } => c,
        }
    }

    /// The point indices it reads.
    pub fn points(&self) -> Vec<usize> {
        match self {
            ScoreDef::Point { p } => vec![*p],
            ScoreDef::Ratio { a, b } | ScoreDef::Fisher { a, b, .. } => vec![*a, *b],
            ScoreDef::Linear { idx, .. } => idx.clone(),
        }
    }

    /// Whether its coefficients are finite.
    pub fn is_finite(&self) -> bool {
        match self {
            ScoreDef::Point { .. } | ScoreDef::Ratio { .. } => true,
            ScoreDef::Fisher { w, c, .. } => w.iter().all(|v| v.is_finite()) && c.is_finite(),
            ScoreDef::Linear { w, c, .. } => w.iter().all(|v| v.is_finite()) && c.is_finite(),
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

/// The plain scores of `p` points: every point, and the ratio of every pair (in table order).
pub fn plain_scores(p: usize) -> Vec<ScoreDef> {
    let mut v: Vec<ScoreDef> = (0..p).map(|q| ScoreDef::Point { p: q }).collect();
    for a in 0..p {
        for b in a + 1..p {
            v.push(ScoreDef::Ratio { a, b });
        }
    }
    v
}

/// A score with the direction in which it rises with the fault.
#[derive(Debug, Clone, PartialEq)]
pub struct Scorer {
    pub score: ScoreDef,
    /// +1: higher = fault; −1: lower = fault.
    pub direction: f64,
}

impl Scorer {
    /// direction × score of `x`.
    pub fn directed(&self, x: &[f64]) -> f64 {
        self.direction * self.score.eval(x)
    }

    /// direction × the score's constant: the healthy mean of a baseline-corrected row's score.
    pub fn directed_constant(&self) -> f64 {
        self.direction * self.score.constant()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_score_of_a_corrected_row_is_the_corrected_score() {
        // s(x − base) = s(x) − (mean s(base rows) − c) for every linear score.
        let s = ScoreDef::Fisher {
            a: 0,
            b: 2,
            w: [1.5, -0.5],
            c: 0.3,
        };
        let x = [0.2, 9.0, -0.4];
        let base_rows = [[0.1, 1.0, 0.0], [0.3, 2.0, -0.2]];
        let base: Vec<f64> = (0..3)
            .map(|q| (base_rows[0][q] + base_rows[1][q]) / 2.0)
            .collect();
        let corrected: Vec<f64> = x.iter().zip(&base).map(|(a, b)| a - b).collect();
        let mean_base = (s.eval(&base_rows[0]) + s.eval(&base_rows[1])) / 2.0;
        let via_scores = s.eval(&x) - mean_base + s.constant();
        assert!((s.eval(&corrected) - via_scores).abs() < 1e-14);
        assert_eq!(s.points(), vec![0, 2]);
    }
}
