//! The CPU f64 reference engine: the exact discrete system stepped sample by sample, runs in
//! parallel with rayon.

use rayon::prelude::*;

use super::band::{BandSet, Sos};
use super::input::InputGen;
use super::{Backend, EngineError, RunJob, RunOutput};
use crate::model::Inputs;

/// Row-major copies of the discrete matrices for a tight loop.
struct Flat {
    n: usize,
    m2: usize,
    p: usize,
    phi: Vec<f64>,
    gamma: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

impl Flat {
    fn new(sys: &super::DiscreteSystem) -> Self {
        let row_major = |m: &nalgebra::DMatrix<f64>| -> Vec<f64> {
            (0..m.nrows())
                .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
                .map(|(i, j)| m[(i, j)])
                .collect()
        };
        Self {
            n: sys.n_states(),
            m2: 2 * sys.n_inputs(),
            p: sys.n_outputs(),
            phi: row_major(&sys.phi),
            gamma: row_major(&sys.gamma),
            c: row_major(&sys.c),
            d: row_major(&sys.d),
        }
    }
}

/// A state beyond this magnitude (m, rad, m/s, rad/s) is taken as divergence: the response to
/// millimetre irregularities is many orders of magnitude smaller.
pub const DIVERGENCE_LIMIT: f64 = 1e6;

/// The state is checked for divergence after every this many steps (and at the end of a run).
pub const CHECK_EVERY_STEPS: usize = 4096;

/// Whether a state vector has diverged (non-finite or beyond [`DIVERGENCE_LIMIT`]).
pub fn diverged(x: &[f64]) -> bool {
    x.iter()
        .any(|v| !v.is_finite() || v.abs() > DIVERGENCE_LIMIT)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// What [`simulate`] records per sample.
#[derive(Debug, Clone, Default)]
pub struct History {
    /// Time (s) of each recorded sample.
    pub t_s: Vec<f64>,
    /// Accelerations `y[sample][point]` (m/s²).
    pub y: Vec<Vec<f64>>,
    /// Centreline irregularity under each wheelset `eta[sample][wheelset]` (m).
    pub eta: Vec<[f64; 4]>,
}

/// Integrates one run; returns the windowed mean squares (and their window covariance).
pub fn simulate(job: &RunJob, run: usize) -> Result<RunOutput, EngineError> {
    run_steps(job, run, None, true, &[])
}

/// [`simulate`], also returning the history of every sample (for figures and checks).
pub fn simulate_history(job: &RunJob, run: usize) -> Result<(RunOutput, History), EngineError> {
    let mut hist = History::default();
    let out = simulate_observed(job, run, &mut |t_s, eta, y| {
        hist.t_s.push(t_s);
        hist.y.push(y.to_vec());
        hist.eta.push([eta[0], eta[1], eta[2], eta[3]]);
    })?;
    Ok((out, hist))
}

/// [`simulate`] without a history, also filtering the points of every band set
/// ([`RunOutput::band_covariance`]).
pub fn simulate_bands(
    job: &RunJob,
    run: usize,
    bands: &[BandSet],
) -> Result<RunOutput, EngineError> {
    run_steps(job, run, None, true, bands)
}

/// [`simulate`] without the window covariance (`covariance` is `None`; the mean squares are
/// bit-identical): what the accumulation costs is measured against it (`railfault bench`).
pub fn simulate_mean_squares(job: &RunJob, run: usize) -> Result<RunOutput, EngineError> {
    run_steps(job, run, None, false, &[])
}

/// A sample handed to an observer: time (s), the inputs u (m: the centreline level under each
/// wheelset, then any cross-level inputs) and the accelerations at every point (m/s²).
pub type Observer<'a> = dyn FnMut(f64, &[f64], &[f64]) + 'a;

/// Integrates one run over every sample of its grid, handing each sample to `observe` (so a
/// caller can stream a history of any length); returns the windowed mean squares. Checks for
/// a cancellation request every [`CHECK_EVERY_STEPS`] steps.
pub fn simulate_observed(
    job: &RunJob,
    run: usize,
    observe: &mut Observer,
) -> Result<RunOutput, EngineError> {
    run_steps(job, run, Some(observe), true, &[])
}

fn run_steps(
    job: &RunJob,
    run: usize,
    mut observe: Option<&mut Observer>,
    covariance: bool,
    bands: &[BandSet],
) -> Result<RunOutput, EngineError> {
    let f = Flat::new(&job.system);
    let grid = job.grid;
    let dt = job.system.dt_s;
    let inputs =
        Inputs::from_count(job.system.n_inputs()).ok_or_else(|| EngineError::Unsupported {
            run,
            why: format!(
                "{} track inputs (4, 6 or 8 expected)",
                job.system.n_inputs()
            ),
        })?;
    let mut gen = InputGen::with_inputs(&job.track, job.speed_mps, dt, job.delays_m, inputs)
        .with_eccentricity(job.eccentricity.as_ref());
    let mut x = vec![0.0; f.n];
    let mut xn = vec![0.0; f.n];
    let mut w = vec![0.0; f.m2];
    let mut y = vec![0.0; f.p];
    let mut sums = vec![vec![0.0; f.p]; grid.n_windows];
    let pairs = if covariance {
        super::pair_count(f.p)
    } else {
        0
    };
    let mut cov = vec![vec![0.0; pairs]; grid.n_windows];
    // Per band set: its filter, each point's four filter states, the filtered samples, and
    // the window sums of their pairwise products.
    let filters: Vec<Sos> = bands.iter().map(|b| b.sos(dt)).collect();
    let mut band_state: Vec<Vec<[f64; 4]>> = bands
        .iter()
        .map(|b| vec![[0.0; 4]; b.points.len()])
        .collect();
    let mut band_z: Vec<Vec<f64>> = bands.iter().map(|b| vec![0.0; b.points.len()]).collect();
    let mut band_sums: Vec<Vec<Vec<f64>>> = bands
        .iter()
        .map(|b| vec![vec![0.0; super::pair_count(b.points.len())]; grid.n_windows])
        .collect();
    let eval_end = grid.eval_start + grid.n_windows * grid.window_steps;
    let last = if observe.is_some() {
        grid.n_steps
    } else {
        eval_end
    };
    for step in 0..last {
        gen.next_into(&mut w);
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = dot(&f.c[i * f.n..(i + 1) * f.n], &x) + dot(&f.d[i * f.m2..(i + 1) * f.m2], &w);
        }
        for (((set, sos), st), z) in bands
            .iter()
            .zip(&filters)
            .zip(&mut band_state)
            .zip(&mut band_z)
        {
            for ((&q, s), zq) in set.points.iter().zip(st.iter_mut()).zip(z.iter_mut()) {
                *zq = sos.step(s, y[q]);
            }
        }
        if step >= grid.eval_start && step < eval_end {
            let win = (step - grid.eval_start) / grid.window_steps;
            for (z, sums) in band_z.iter().zip(&mut band_sums) {
                let mut c = sums[win].iter_mut();
                for (i, zi) in z.iter().enumerate() {
                    for (zj, s) in z[i..].iter().zip(c.by_ref()) {
                        *s += zi * zj;
                    }
                }
            }
            for (s, yi) in sums[win].iter_mut().zip(&y) {
                *s += yi * yi;
            }
            // Each product summed in sample order, as the squares: the diagonal is `sums`.
            let mut c = cov[win].iter_mut();
            for (i, yi) in y.iter().enumerate() {
                for (yj, s) in y[i..].iter().zip(c.by_ref()) {
                    *s += yi * yj;
                }
            }
        }
        if let Some(obs) = observe.as_mut() {
            obs(step as f64 * dt, &w[..f.m2 / 2], &y);
        }
        for (i, xi) in xn.iter_mut().enumerate() {
            *xi = dot(&f.phi[i * f.n..(i + 1) * f.n], &x)
                + dot(&f.gamma[i * f.m2..(i + 1) * f.m2], &w);
        }
        std::mem::swap(&mut x, &mut xn);
        if step % CHECK_EVERY_STEPS == CHECK_EVERY_STEPS - 1 {
            if diverged(&x) {
                return Err(EngineError::Diverged {
                    run,
                    t_s: step as f64 * dt,
                });
            }
            if let Some(signal) = super::cancel::requested() {
                return Err(EngineError::Cancelled { signal });
            }
        }
    }
    if diverged(&x) || !sums.iter().flatten().all(|v| v.is_finite()) {
        return Err(EngineError::Diverged {
            run,
            t_s: grid.n_steps as f64 * dt,
        });
    }
    let inv = 1.0 / grid.window_steps as f64;
    let mean = |s: Vec<Vec<f64>>| -> Vec<Vec<f64>> {
        s.into_iter()
            .map(|s| s.into_iter().map(|v| v * inv).collect())
            .collect()
    };
    Ok(RunOutput {
        mean_square: mean(sums),
        covariance: covariance.then(|| mean(cov)),
        band_covariance: band_sums.into_iter().map(mean).collect(),
    })
}

/// The CPU f64 backend: one run per rayon task.
#[derive(Debug, Default, Clone)]
pub struct ReferenceBackend;

impl Backend for ReferenceBackend {
    fn describe(&self) -> String {
        format!(
            "CPU f64 reference engine, {} threads",
            rayon::current_num_threads()
        )
    }

    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        jobs.par_iter()
            .enumerate()
            .map(|(i, job)| simulate(job, i))
            .collect()
    }

    fn bands(&self) -> bool {
        true
    }

    fn run_bands(&self, jobs: &[RunJob], bands: &[BandSet]) -> Result<Vec<RunOutput>, EngineError> {
        jobs.par_iter()
            .enumerate()
            .map(|(i, job)| simulate_bands(job, i, bands))
            .collect()
    }
}
