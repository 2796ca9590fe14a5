//! Sweeps: the Monte Carlo grid run in batches through a [`Backend`], rows appended whole to
//! `runs.csv`, sharding (`--shard K/N`), resume after any interruption, and `merge`.
//!
//! Rows are a pure function of the scenario: the same whatever the thread count, batch size,
//! backend order or shard split. Knows nothing of ROC statistics.

pub mod plan;
pub mod store;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

pub use plan::{configurations, draw, Config, Draw, JobFactory, PlannedRun};
pub use store::{Manifest, RunsFile};

use crate::engine::{Backend, EngineError};
use crate::scenario::Scenario;

/// Set by a SIGINT handler: the sweep stops after the batch in flight.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Errors of sweeps and merges, naming the file or the conflict.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} line {line}: {message}")]
    Parse {
        path: PathBuf,
        line: u64,
        message: String,
    },
    #[error("{0}")]
    Conflict(String),
    #[error("--shard {0}: expected K/N with 1 <= K <= N (e.g. 3/8)")]
    Shard(String),
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error("interrupted: {done} of {total} runs are in {path}; rerun with --resume to finish")]
    Interrupted {
        done: u64,
        total: u64,
        path: PathBuf,
    },
}

/// Which share of the runs this process does: runs with index % n == k − 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// Parses "K/N".
    pub fn parse(s: &str) -> Result<Self, SweepError> {
        let bad = || SweepError::Shard(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: u64 = k.trim().parse().map_err(|_| bad())?;
        let n: u64 = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Self { k, n })
    }
    /// Whether run `i` belongs to this shard.
    pub fn owns(&self, i: u64) -> bool {
        i % self.n == self.k - 1
    }
}

/// Options of [`run_sweep`].
pub struct SweepOptions<'a> {
    pub out_dir: &'a Path,
    pub shard: Shard,
    pub resume: bool,
    /// Called after each batch with (runs done, runs total in this shard).
    pub progress: &'a (dyn Fn(u64, u64) + Sync),
}

/// Summary of a finished sweep.
#[derive(Debug, Clone)]
pub struct SweepSummary {
    pub runs: u64,
    pub rows: u64,
    pub resumed_from: u64,
    pub runs_csv: PathBuf,
    /// The backend's one-line description.
    pub backend: String,
}

/// Runs (or resumes) the sweep of `sc` into `opts.out_dir`.
pub fn run_sweep(
    sc: &Scenario,
    backend: &dyn Backend,
    opts: &SweepOptions,
) -> Result<SweepSummary, SweepError> {
    let mut factory = JobFactory::new(sc);
    let total = factory.total_runs();
    let mine: Vec<u64> = (0..total).filter(|&i| opts.shard.owns(i)).collect();
    let points = sc.sweep.model.point_names();
    let windows = windows_per_run(sc, &mine)?;
    let manifest = Manifest::new(sc, opts.shard, &windows);
    let mut file = RunsFile::open(opts.out_dir, sc, &manifest, points, &windows, opts.resume)?;
    let done_runs = file.completed_runs();
    let start = done_runs as usize;
    if start > mine.len() {
        return Err(SweepError::Conflict(format!(
            "{} holds more runs ({done_runs}) than this sweep has ({})",
            file.path().display(),
            mine.len()
        )));
    }
    (opts.progress)(done_runs, mine.len() as u64);
    let batch = sc.sweep.batch.max(backend.batch_hint()).max(1);
    let mut done = done_runs;
    for chunk in mine[start..].chunks(batch) {
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(SweepError::Interrupted {
                done,
                total: mine.len() as u64,
                path: file.path().to_path_buf(),
            });
        }
        let planned: Vec<PlannedRun> = chunk
            .iter()
            .map(|&i| factory.run(i))
            .collect::<Result<_, _>>()?;
        let jobs: Vec<_> = planned.iter().map(|p| p.job.clone()).collect();
        let outputs = backend.run(&jobs).map_err(|e| match e {
            EngineError::Diverged { run, t_s } => {
                let p = &planned[run];
                SweepError::Conflict(format!(
                    "run config {} realization {} (damping {:?}, sigma {:.3} mm, {:.1} km/h) \
                     diverged at t = {t_s:.3} s; no row was written for it",
                    p.config,
                    p.realization,
                    p.job_damping(&factory),
                    p.draw.sigma_mm,
                    p.draw.speed_kmh
                ))
            }
            other => SweepError::Engine(other),
        })?;
        file.append(&factory, &planned, &outputs)?;
        done += chunk.len() as u64;
        (opts.progress)(done, mine.len() as u64);
    }
    Ok(SweepSummary {
        runs: mine.len() as u64,
        rows: file.rows_written(),
        resumed_from: done_runs,
        runs_csv: file.path().to_path_buf(),
        backend: backend.describe(),
    })
}

impl PlannedRun {
    fn job_damping(&self, f: &JobFactory) -> [f64; 4] {
        f.configs()[self.config].damping.as_array()
    }
}

/// Windows (rows) each run of `mine` will produce (they vary with each realization's speed).
fn windows_per_run(sc: &Scenario, mine: &[u64]) -> Result<Vec<u64>, SweepError> {
    let nr = sc.sweep.realizations as u64;
    let mut per_real = std::collections::HashMap::new();
    let mut rows = Vec::with_capacity(mine.len());
    for &i in mine {
        let r = i % nr;
        let w = match per_real.get(&r) {
            Some(w) => *w,
            None => {
                let d = draw(sc, r);
                let delays = d.vehicle.wheelset_delays_m();
                let grid = crate::engine::TimeGrid::new(&crate::engine::GridSpec {
                    length_m: sc.track.length_m,
                    speed_mps: d.speed_kmh / 3.6,
                    dt_s: sc.run.dt_s,
                    ramp_m: sc.track.ramp_m,
                    delay_max_m: delays[3],
                    settle_s: sc.run.settle_s,
                    window_s: sc.sweep.window_s,
                })?;
                per_real.insert(r, grid.n_windows as u64);
                grid.n_windows as u64
            }
        };
        rows.push(w);
    }
    Ok(rows)
}

/// Merges shard outputs into `out_dir`: refuses different scenarios and overlapping rows; the
/// result is row for row the one-shot sweep.
pub fn merge(inputs: &[PathBuf], out_dir: &Path) -> Result<SweepSummary, SweepError> {
    store::merge(inputs, out_dir)
}
