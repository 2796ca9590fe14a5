//! Engines that turn a model and a track realization into accelerations and their RMS.
//!
//! Owns: the discretisation ([`discretize()`]), the time grid (steps, evaluation start, windows),
//! the track input ([`input`]) and the wheels' eccentricity added to it ([`eccentricity`]), the
//! two CPU f64 engines (the time-stepping reference [`reference`](mod@reference) and the batched
//! SIMD engine [`batched`]), the closed-form steady state and the exact stationary spectral RMS
//! ([`spectral`]), and the stop request ([`cancel`]). Backends (CPU here, GPU in `crate::gpu`)
//! implement [`Backend`] over batches of [`RunJob`]s; what every backend promises is in
//! docs/design.md §3. Knows nothing of CSV, ROC or the CLI.

pub mod band;
pub mod batched;
pub mod cancel;
pub mod discretize;
pub mod eccentricity;
pub mod input;
pub(crate) mod modal;
pub mod reference;
pub mod spectral;

use std::sync::Arc;

pub use discretize::{discretize, DiscreteSystem};
pub use eccentricity::Eccentricity;

/// Steps between exact re-evaluations of the phasor generators (the track input's lines and the
/// wheels' eccentricity), which keeps them within ~1e-13 of direct evaluation.
pub const REANCHOR_STEPS: usize = 256;

use crate::track::Realization;

/// Errors of the engines, carrying the facts.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error("run {run}: the response diverged (non-finite state) at t = {t_s:.3} s")]
    Diverged { run: usize, t_s: f64 },
    #[error("run.dt_s = {dt_s} s is too coarse: {why}; use dt_s <= {limit_s:.3e} s")]
    StepTooCoarse {
        dt_s: f64,
        limit_s: f64,
        why: String,
    },
    #[error("the run is too short: {why}")]
    TooShort { why: String },
    #[error("run {run}: the engine cannot take this run: {why}")]
    Unsupported { run: usize, why: String },
    /// A device failure (lost device, out of memory, failed mapping); runs of earlier batches
    /// are unaffected. The GPU engine's own error, kept whole (its type lives in `gpu`, a
    /// layer beside this one; `backend` reads it back).
    #[error("GPU backend: {0}")]
    Gpu(Box<dyn std::error::Error + Send + Sync>),
    /// A signal asked the process to stop (see [`cancel`]); no result of the call is kept.
    #[error("stopped by signal {signal}")]
    Cancelled { signal: i32 },
}

/// Time grid of a run: samples t_n = n·dt for n < n_steps; RMS over windows after the ramp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimeGrid {
    /// Number of samples (the leading wheelset covers the track length).
    pub n_steps: usize,
    /// First sample of the evaluation (all wheelsets past the ramp, plus the settling time).
    pub eval_start: usize,
    /// Samples per window.
    pub window_steps: usize,
    /// Number of windows (1 when the whole evaluation interval is one window).
    pub n_windows: usize,
}

/// Inputs of [`TimeGrid::new`].
#[derive(Debug, Clone, Copy)]
pub struct GridSpec {
    pub length_m: f64,
    pub speed_mps: f64,
    pub dt_s: f64,
    pub ramp_m: f64,
    pub delay_max_m: f64,
    pub settle_s: f64,
    /// Window length (s); 0 = the whole evaluation interval as one window.
    pub window_s: f64,
}

impl TimeGrid {
    /// Lays out the samples, refusing runs too short for one window.
    pub fn new(s: &GridSpec) -> Result<Self, EngineError> {
        let n_steps = (s.length_m / (s.speed_mps * s.dt_s)).floor() as usize + 1;
        let start_s = (s.ramp_m + s.delay_max_m) / s.speed_mps + s.settle_s;
        let eval_start = (start_s / s.dt_s).ceil() as usize;
        if eval_start + 2 > n_steps {
            return Err(EngineError::TooShort {
                why: format!(
                    "track.length_m = {} m at {:.1} km/h leaves no samples after the ramp, the \
                     wheelset delays and run.settle_s (evaluation starts at {:.1} m)",
                    s.length_m,
                    s.speed_mps * 3.6,
                    start_s * s.speed_mps
                ),
            });
        }
        let avail = n_steps - eval_start;
        let (window_steps, n_windows) = if s.window_s > 0.0 {
            let w = (s.window_s / s.dt_s).round().max(1.0) as usize;
            if w > avail {
                return Err(EngineError::TooShort {
                    why: format!(
                        "the RMS window (window_s = {} s, of [run] or [sweep]) is longer than \
                         the {:.2} s evaluated after the ramp of track.length_m = {} m at {:.1} \
                         km/h: lengthen the track or shorten the window",
                        s.window_s,
                        avail as f64 * s.dt_s,
                        s.length_m,
                        s.speed_mps * 3.6
                    ),
                });
            }
            (w, avail / w)
        } else {
            (avail, 1)
        };
        Ok(Self {
            n_steps,
            eval_start,
            window_steps,
            n_windows,
        })
    }

    /// The sample range of window `w`.
    pub fn window(&self, w: usize) -> std::ops::Range<usize> {
        let a = self.eval_start + w * self.window_steps;
        a..a + self.window_steps
    }

    /// A copy of the grid whose run stops after `n_steps` samples, clamped to
    /// `[eval_start + 2, self.n_steps]` (a grid of [`TimeGrid::new`] has at least
    /// `eval_start + 2`): the same `eval_start`, the same window length where one still fits
    /// (as many whole windows as fit), else the shortened evaluation interval as one window, so
    /// `eval_start + n_windows · window_steps ≤ n_steps` holds as in [`TimeGrid::new`]. For
    /// short runs such as a pipeline warm-up.
    pub fn truncated(&self, n_steps: usize) -> TimeGrid {
        debug_assert!(self.n_steps >= self.eval_start + 2, "grid {self:?}");
        let n_steps = n_steps.min(self.n_steps).max(self.eval_start + 2);
        let avail = n_steps - self.eval_start;
        let (window_steps, n_windows) = if self.window_steps > 0 && self.window_steps <= avail {
            (self.window_steps, avail / self.window_steps)
        } else {
            (avail, 1)
        };
        TimeGrid {
            n_steps,
            eval_start: self.eval_start,
            window_steps,
            n_windows,
        }
    }
}

/// One run to integrate: a system (shared across runs of the same damping), a track, a speed.
#[derive(Debug, Clone)]
pub struct RunJob {
    pub system: Arc<DiscreteSystem>,
    pub track: Arc<Realization>,
    pub speed_mps: f64,
    /// Distance behind the leading wheelset for each wheelset (m).
    pub delays_m: [f64; 4],
    pub grid: TimeGrid,
    /// The wheelsets' eccentricity ([`eccentricity`]); `None`: round wheels.
    pub eccentricity: Option<Eccentricity>,
}

impl RunJob {
    /// Whether `self` and `other` see the same track input w_n, bit for bit: the same track (one
    /// `Arc`, or lines, phases and ramp equal bit for bit), speed, wheelset delays, eccentricity
    /// and step. The runs of one realization under different damping configurations do (common
    /// random tracks), so an engine may synthesise their input once.
    pub fn same_input(&self, other: &RunJob) -> bool {
        fn bits(a: &[f64], b: &[f64]) -> bool {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        }
        // A process's lines: (Ω, U, φ).
        type Lines<'a> = (&'a [f64], &'a [f64], &'a [f64]);
        let lines = |a: Lines, b: Lines| bits(a.0, b.0) && bits(a.1, b.1) && bits(a.2, b.2);
        let (s, t) = (&*self.track, &*other.track);
        let track = Arc::ptr_eq(&self.track, &other.track)
            || (lines(
                (&s.omega_rad_m, &s.amp_m, &s.phase_rad),
                (&t.omega_rad_m, &t.amp_m, &t.phase_rad),
            ) && s.ramp_m.to_bits() == t.ramp_m.to_bits()
                && match (&s.cross_level, &t.cross_level) {
                    (None, None) => true,
                    (Some(a), Some(b)) => lines(
                        (&a.omega_rad_m, &a.amp_m, &a.phase_rad),
                        (&b.omega_rad_m, &b.amp_m, &b.phase_rad),
                    ),
                    _ => false,
                });
        let eccentricity = match (&self.eccentricity, &other.eccentricity) {
            (None, None) => true,
            (Some(a), Some(b)) => {
                bits(
                    &[a.wavenumber_rad_m, a.centre_m, a.cross_m],
                    &[b.wavenumber_rad_m, b.centre_m, b.cross_m],
                ) && bits(&a.phase_rad, &b.phase_rad)
            }
            _ => false,
        };
        track
            && eccentricity
            && self.speed_mps.to_bits() == other.speed_mps.to_bits()
            && bits(&self.delays_m, &other.delays_m)
            && self.system.dt_s.to_bits() == other.system.dt_s.to_bits()
    }

    /// A hash of what [`Self::same_input`] compares but the track's lines (their count, ramp and
    /// first line stand for them): equal inputs hash alike.
    pub fn input_hash(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        let t = &*self.track;
        t.omega_rad_m.len().hash(&mut h);
        for v in [
            t.ramp_m,
            t.omega_rad_m.first().copied().unwrap_or(0.0),
            t.phase_rad.first().copied().unwrap_or(0.0),
            self.speed_mps,
            self.system.dt_s,
        ]
        .iter()
        .chain(&self.delays_m)
        {
            v.to_bits().hash(&mut h);
        }
        t.cross_level.is_some().hash(&mut h);
        self.eccentricity.map(|e| e.centre_m.to_bits()).hash(&mut h);
        h.finish()
    }
}

/// The reduced result of a run: mean square of every output point per window, in (m/s²)², and
/// where the engine accumulates it, the window covariance (mean of y_i·y_j).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutput {
    /// `mean_square[window][point]`.
    pub mean_square: Vec<Vec<f64>>,
    /// `covariance[window][pair]`: the mean of y_i·y_j over the window for every pair i ≤ j,
    /// packed row by row ([`pair_index`]), in (m/s²)². Its diagonal is `mean_square`, bit for
    /// bit. `None` from an engine that does not accumulate it (the GPU engine with
    /// `GpuOptions::skip_covariance`).
    pub covariance: Option<Vec<Vec<f64>>>,
    /// `band_covariance[set][window][pair]`: for each [`band::BandSet`] the run was given
    /// ([`Backend::run_bands`]), the mean of z_i·z_j over the window of the band-passed points
    /// z (filtered from the run's first sample), packed over the set's points; empty without
    /// band sets.
    pub band_covariance: Vec<Vec<Vec<f64>>>,
}

/// Entries of the packed upper triangle (diagonal included) of `p` points: p(p + 1)/2.
pub fn pair_count(p: usize) -> usize {
    p * (p + 1) / 2
}

/// Index of pair (i, j), i ≤ j < p, in the packed upper triangle (row by row: (0,0), (0,1) …
/// (0,p−1), (1,1) …).
pub fn pair_index(p: usize, i: usize, j: usize) -> usize {
    debug_assert!(i <= j && j < p);
    i * (2 * p - i + 1) / 2 + (j - i)
}

/// The pairs (i, j), i ≤ j < p, in packed order.
pub fn pairs(p: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..p).flat_map(move |i| (i..p).map(move |j| (i, j)))
}

/// The mean square wᵀ C w of the combination Σ w_k y_{point_k} from a packed covariance of `p`
/// points (`terms` are (point, coefficient); a point may repeat). Not clamped: rounding can
/// leave it slightly negative where the combination cancels (a left-minus-right difference of
/// identical points).
pub fn combination_mean_square(cov: &[f64], p: usize, terms: &[(usize, f64)]) -> f64 {
    let mut s = 0.0;
    for &(a, wa) in terms {
        for &(b, wb) in terms {
            let (i, j) = if a <= b { (a, b) } else { (b, a) };
            s += wa * wb * cov[pair_index(p, i, j)];
        }
    }
    s
}

impl RunOutput {
    /// RMS per window and point (m/s²).
    pub fn rms(&self) -> Vec<Vec<f64>> {
        self.mean_square
            .iter()
            .map(|w| w.iter().map(|v| v.sqrt()).collect())
            .collect()
    }
}

/// Something that integrates batches of runs.
pub trait Backend: Send + Sync {
    /// A one-line description (e.g. "CPU f64 reference, 2 threads").
    fn describe(&self) -> String;
    /// Integrates every job; results in job order.
    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError>;
    /// The fewest runs per call that keep this engine busy (a sweep hands over at least this
    /// many at a time; results do not depend on it).
    fn batch_hint(&self) -> usize {
        1
    }
    /// Whether [`RunOutput::covariance`] is filled (every engine, unless told not to).
    fn covariance(&self) -> bool {
        true
    }
    /// Whether [`Self::run_bands`] takes band sets (the CPU engines).
    fn bands(&self) -> bool {
        false
    }
    /// [`Self::run`], also filtering the points of every band set and filling
    /// [`RunOutput::band_covariance`]. An engine without band filters ([`Self::bands`] false)
    /// refuses a non-empty `bands`.
    fn run_bands(
        &self,
        jobs: &[RunJob],
        bands: &[band::BandSet],
    ) -> Result<Vec<RunOutput>, EngineError> {
        if bands.is_empty() {
            return self.run(jobs);
        }
        Err(EngineError::Unsupported {
            run: 0,
            why: format!(
                "{} has no band-pass filters (band-limited features need the CPU engine)",
                self.describe()
            ),
        })
    }
}

/// Refuses a step that cannot resolve the model or the excitation.
///
/// The exact discretisation is stable for any step, but the stiffest mode (rail on contact
/// stiffness, ~711 Hz) must stay below the Nyquist frequency to be represented, and the cubic hold
/// needs ≥ 25 samples per period of the highest excitation frequency.
pub fn check_step(
    dt_s: f64,
    spectral_radius_rad_s: f64,
    max_excitation_rad_s: f64,
) -> Result<(), EngineError> {
    let nyquist_limit = std::f64::consts::PI / spectral_radius_rad_s;
    if dt_s > nyquist_limit {
        return Err(EngineError::StepTooCoarse {
            dt_s,
            limit_s: nyquist_limit,
            why: format!(
                "the stiffest mode ({:.0} Hz) would lie above the Nyquist frequency",
                spectral_radius_rad_s / (2.0 * std::f64::consts::PI)
            ),
        });
    }
    let input_limit = 2.0 * std::f64::consts::PI / (25.0 * max_excitation_rad_s);
    if dt_s > input_limit {
        return Err(EngineError::StepTooCoarse {
            dt_s,
            limit_s: input_limit,
            why: format!(
                "the highest excitation frequency ({:.2} Hz) needs at least 25 samples per period",
                max_excitation_rad_s / (2.0 * std::f64::consts::PI)
            ),
        });
    }
    Ok(())
}

/// The covariance aᵀ C b of two combinations Σ a_k y_{point_k} and Σ b_k y_{point_k} from a
/// packed covariance of `p` points ([`combination_mean_square`] is a = b).
pub fn combination_covariance(
    cov: &[f64],
    p: usize,
    a: &[(usize, f64)],
    b: &[(usize, f64)],
) -> f64 {
    let mut s = 0.0;
    for &(i, wa) in a {
        for &(j, wb) in b {
            let (i, j) = if i <= j { (i, j) } else { (j, i) };
            s += wa * wb * cov[pair_index(p, i, j)];
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(window_s: f64) -> TimeGrid {
        TimeGrid::new(&GridSpec {
            length_m: 100.0,
            speed_mps: 10.0,
            dt_s: 0.01,
            ramp_m: 5.0,
            delay_max_m: 15.0,
            settle_s: 0.0,
            window_s,
        })
        .unwrap()
    }

    #[test]
    fn truncated_clamps_and_keeps_the_windows_consistent() {
        for g in [grid(0.0), grid(0.25)] {
            assert_eq!((g.n_steps, g.eval_start), (1001, 200));
            let (e, last) = (g.eval_start, g.n_steps);
            for n in [0, 1, e, e + 1, e + 2, 230, 900, last, last + 1, usize::MAX] {
                let t = g.truncated(n);
                assert_eq!(t.eval_start, g.eval_start, "{n}");
                assert_eq!(
                    t.n_steps,
                    n.clamp(g.eval_start + 2, g.n_steps),
                    "n_steps {n} of {g:?}"
                );
                assert!(t.window_steps >= 1 && t.n_windows >= 1, "{t:?}");
                assert!(
                    t.eval_start + t.n_windows * t.window_steps <= t.n_steps,
                    "{t:?}"
                );
                if g.window_steps <= t.n_steps - t.eval_start {
                    assert_eq!(t.window_steps, g.window_steps, "{t:?}");
                    assert_eq!(t.n_windows, (t.n_steps - t.eval_start) / g.window_steps);
                } else {
                    assert_eq!((t.window_steps, t.n_windows), (t.n_steps - t.eval_start, 1));
                }
            }
            assert_eq!(g.truncated(g.n_steps), g);
        }
        // One window over the evaluation: the shortened interval is that window.
        let t = grid(0.0).truncated(300);
        assert_eq!((t.n_steps, t.window_steps, t.n_windows), (300, 100, 1));
        // 0.25 s windows (25 samples): as many as fit.
        let t = grid(0.25).truncated(260);
        assert_eq!((t.n_steps, t.window_steps, t.n_windows), (260, 25, 2));
        let t = grid(0.25).truncated(0);
        assert_eq!((t.n_steps, t.window_steps, t.n_windows), (202, 2, 1));
    }
}
