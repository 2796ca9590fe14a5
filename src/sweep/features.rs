//! The feature columns of a window: which band sets the engine filters for the scenario's
//! features, and each feature's value from the window's measured covariances.
//!
//! Owns the plan from features to [`BandSet`]s (one set per distinct band, holding every point
//! a feature of that band reads) and the sensors' effect on a band: g_i g_j C_ij for the
//! band-passed signals plus δ_ij n_i² times the filter's noise gain Σh² (the noise floor is
//! white over the sampled band, so a band keeps that share of it). Must not run engines or
//! write files.

use crate::engine::band::BandSet;
use crate::engine::{combination_covariance, combination_mean_square, pair_count, pairs};
use crate::scenario::features::{Feature, Kind};

/// A band-limited feature's set and its two combinations re-indexed over the set's points.
#[derive(Debug, Clone)]
struct Banded {
    set: usize,
    terms: Vec<(usize, f64)>,
    other: Vec<(usize, f64)>,
}

/// The scenario's features with the band sets they need.
#[derive(Debug, Clone)]
pub struct FeaturePlan {
    pub features: Vec<Feature>,
    bands: Vec<BandSet>,
    /// Per feature: its band set and terms over the set's points, if band-limited.
    banded: Vec<Option<Banded>>,
    /// Per band set: the filter's noise gain Σh² at the sweep's step.
    noise_gain: Vec<f64>,
}

impl FeaturePlan {
    /// The plan of `features` at step `dt_s`.
    pub fn new(features: Vec<Feature>, dt_s: f64) -> Self {
        let mut bands: Vec<BandSet> = Vec::new();
        for f in &features {
            let Some(b) = f.band_hz else { continue };
            let set = match bands.iter().position(|s| s.band_hz == b) {
                Some(i) => i,
                None => {
                    bands.push(BandSet {
                        band_hz: b,
                        points: Vec::new(),
                    });
                    bands.len() - 1
                }
            };
            bands[set].points.extend(f.points());
            bands[set].points.sort_unstable();
            bands[set].points.dedup();
        }
        let banded = features
            .iter()
            .map(|f| {
                let b = f.band_hz?;
                let set = bands.iter().position(|s| s.band_hz == b)?;
                let pts = &bands[set].points;
                let local = |t: &[(usize, f64)]| -> Vec<(usize, f64)> {
                    t.iter()
                        .map(|&(q, w)| (pts.iter().position(|&x| x == q).expect("in set"), w))
                        .collect()
                };
                Some(Banded {
                    set,
                    terms: local(&f.terms),
                    other: local(&f.other),
                })
            })
            .collect();
        let noise_gain = bands.iter().map(|b| b.sos(dt_s).noise_gain()).collect();
        Self {
            features,
            bands,
            banded,
            noise_gain,
        }
    }

    /// The band sets the engine must filter (none without band-limited features).
    pub fn bands(&self) -> &[BandSet] {
        &self.bands
    }

    /// Set `set`'s measured band covariance from the true one: g_i g_j C_ij + δ_ij n_i² Σh²
    /// over the set's points (`gain`, `noise_m_s2` per model point).
    pub fn measured_band(
        &self,
        set: usize,
        cov: &[f64],
        gain: &[f64],
        noise_m_s2: &[f64],
    ) -> Vec<f64> {
        let pts = &self.bands[set].points;
        pairs(pts.len())
            .zip(cov)
            .map(|((i, j), &c)| {
                let (a, b) = (pts[i], pts[j]);
                let signal = gain[a] * gain[b] * c;
                if i == j {
                    signal + noise_m_s2[a] * noise_m_s2[a] * self.noise_gain[set]
                } else {
                    signal
                }
            })
            .collect()
    }

    /// Every feature's value in one window from the measured covariance of the `p` points and
    /// the measured band covariance of every set: an RMS √(wᵀCw) (clamped ≥ 0: a cancelling
    /// combination may round a hair below zero), a correlation wᵀCv/√(wᵀCw·vᵀCv) (0 where
    /// either signal is zero, clamped to [−1, 1]), a ratio √(wᵀCw / vᵀCv).
    pub fn values(&self, cov: &[f64], p: usize, band: &[Vec<f64>]) -> Vec<f64> {
        self.features
            .iter()
            .zip(&self.banded)
            .map(|(f, b)| {
                let (c, n, a, o) = match b {
                    Some(b) => (
                        &band[b.set][..],
                        self.bands[b.set].points.len(),
                        &b.terms,
                        &b.other,
                    ),
                    None => (cov, p, &f.terms, &f.other),
                };
                debug_assert_eq!(c.len(), pair_count(n));
                let ms = |t: &[(usize, f64)]| combination_mean_square(c, n, t).max(0.0);
                match f.kind {
                    Kind::Rms => ms(a).sqrt(),
                    Kind::Ratio => (ms(a) / ms(o)).sqrt(),
                    Kind::Correlation => {
                        let den = (ms(a) * ms(o)).sqrt();
                        if den > 0.0 {
                            (combination_covariance(c, n, a, o) / den).clamp(-1.0, 1.0)
                        } else {
                            0.0
                        }
                    }
                }
            })
            .collect()
    }
}
