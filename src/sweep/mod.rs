//! Sweeps: the Monte Carlo plan ([`crate::jobs::plan`]) run in batches through a [`Backend`],
//! rows appended whole to `runs.csv`, sharding (`--shard K/N`), resume after any interruption,
//! and `merge`.
//!
//! A sweep folder is an append-only log of whole rows with a manifest that says what it
//! expects and, once the last row is in, that it is complete; one process writes it at a time
//! ([`crate::files::DirLock`]). Rows are a pure function of the scenario: the same whatever the
//! thread count, batch size, backend or shard split. Knows nothing of ROC statistics.

pub mod features;
mod manifest;
mod merge;
pub mod store;
pub mod tables;

use std::path::{Path, PathBuf};

pub use merge::merge;
pub use store::{analysable, is_sweep_of, missing, retire, Manifest, RunsFile};

use crate::engine::{self, Backend, EngineError};
use crate::files::FileError;
use crate::jobs::{self, draw, PlannedRun, SweepJobs};
use crate::remedy::{Refusal, Remedy};
use crate::scenario::Scenario;

/// Errors of sweeps and merges, naming the file or the conflict.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A batch could not be written (a full disk, the file-size limit): both tables were cut
    /// back to the last whole batch.
    #[error(
        "{path}: {source}; runs.csv and covariance.csv are cut back to the last whole batch \
         ({runs} runs kept): make room (or raise the file-size limit) and resume the sweep"
    )]
    Write {
        path: PathBuf,
        runs: u64,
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
    /// A refusal with what to do about it ([`Remedy`]).
    #[error(transparent)]
    Refused(#[from] Refusal),
    #[error(transparent)]
    File(#[from] FileError),
    #[error("shard {0}: expected K/N with 1 <= K <= N (e.g. 3/8)")]
    Shard(String),
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error(
        "stopped by signal {signal}: {done} of {total} runs are complete in {path} (every \
         finished row kept); resume the sweep to finish it"
    )]
    Interrupted {
        done: u64,
        total: u64,
        path: PathBuf,
        signal: i32,
    },
}

impl SweepError {
    /// What the user can do about it, where the sweep knows.
    pub fn remedy(&self) -> Option<Remedy> {
        match self {
            SweepError::Refused(r) => Some(r.remedy),
            SweepError::Write { .. } | SweepError::Interrupted { .. } => Some(Remedy::Resume),
            _ => None,
        }
    }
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
    /// Files the command read (the scenario): the sweep refuses to write over them.
    pub inputs: &'a [&'a Path],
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
    /// What the sweep did to the folder that the user should know (e.g. a resume that cut
    /// invalid rows).
    pub notes: Vec<String>,
}

/// Runs (or resumes) the sweep of `sc` into `opts.out_dir`.
pub fn run_sweep(
    sc: &Scenario,
    backend: &dyn Backend,
    opts: &SweepOptions,
) -> Result<SweepSummary, SweepError> {
    let mut factory = SweepJobs::new(sc);
    let total = factory.total_runs();
    if total > MAX_PLAN_RUNS {
        return Err(SweepError::Conflict(format!(
            "the plan has {total} runs ({} configurations × {} realizations), above the {} a \
             sweep addresses; use fewer realizations or configurations",
            factory.configs().len(),
            sc.sweep.realizations,
            MAX_PLAN_RUNS
        )));
    }
    let mine = ShardRuns {
        shard: opts.shard,
        total,
    };
    if mine.len() == 0 {
        return Err(SweepError::Conflict(format!(
            "shard {}/{}: the plan has only {total} runs, so this shard would have none; use \
             at most {total} shards",
            opts.shard.k, opts.shard.n
        )));
    }
    let windows = Windows::of(sc)?;
    // The named features need the window covariance: an engine without it (the GPU engine with
    // `GpuOptions::skip_covariance`) writes neither covariance.csv nor the built-in features,
    // and refuses the scenario's own.
    let covariance = backend.covariance();
    let mut band_note = None;
    let features = if covariance {
        let all = sc
            .features()
            .map_err(|e| SweepError::Conflict(e.to_string()))?;
        // Every engine of this crate filters bands; one without filters (the trait's default)
        // leaves the built-in band-limited features out and refuses a scenario's own.
        if backend.bands() {
            all
        } else if let Some(f) = all
            .iter()
            .find(|f| f.band_hz.is_some() && sc.has_own_features())
        {
            return Err(Refusal::new(
                format!(
                    "features.{}: {} has no band-pass filters for a band-limited feature",
                    f.name,
                    backend.describe()
                ),
                Remedy::CpuEngine,
            )
            .into());
        } else {
            // The built-in band-limited features are left out, as the built-in features are by
            // an engine without the covariance.
            let (kept, left): (Vec<_>, Vec<_>) = all.into_iter().partition(|f| f.band_hz.is_none());
            if !left.is_empty() {
                band_note = Some(format!(
                    "{} has no band-pass filters: the built-in band-limited features ({}) are \
                     left out; the CPU engine writes them",
                    backend.describe(),
                    left.iter()
                        .map(|f| f.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
            kept
        }
    } else if sc.has_own_features() {
        return Err(Refusal::new(
            format!(
                "{}: the engine does not accumulate the window covariance that the scenario's \
                 [features] need",
                backend.describe()
            ),
            Remedy::CpuEngine,
        )
        .into());
    } else {
        Vec::new()
    };
    let manifest = Manifest::new(
        sc,
        opts.shard,
        mine,
        &windows,
        &features,
        covariance,
        &backend.describe(),
    );
    let mut file = RunsFile::open(opts.out_dir, sc, &manifest, features, mine, &windows, opts)?;
    let done_runs = file.completed_runs();
    (opts.progress)(done_runs, mine.len());
    let batch = sc.sweep.batch.max(backend.batch_hint()).max(1) as u64;
    let mut done = done_runs;
    let interrupted = |done, signal, file: &RunsFile| SweepError::Interrupted {
        done,
        total: mine.len(),
        path: file.path().to_path_buf(),
        signal,
    };
    while done < mine.len() {
        if let Some(signal) = engine::cancel::requested() {
            return Err(interrupted(done, signal, &file));
        }
        let end = (done + batch).min(mine.len());
        let indices: Vec<u64> = (done..end).map(|j| mine.get(j)).collect();
        let planned: Vec<PlannedRun> = factory.runs(&indices)?;
        let jobs: Vec<_> = planned.iter().map(|p| p.job.clone()).collect();
        let outputs = match backend.run_bands(&jobs, file.bands()) {
            Ok(o) => o,
            Err(EngineError::Cancelled { signal }) => return Err(interrupted(done, signal, &file)),
            Err(EngineError::Diverged { run, t_s }) => {
                let p = &planned[run];
                return Err(SweepError::Conflict(format!(
                    "run config {} realization {} (damping {:?}, sigma {:.3} mm, {:.1} km/h) \
                     diverged at t = {t_s:.3} s; no row was written for it",
                    p.config,
                    p.realization,
                    factory.configs()[p.config]
                        .damping_of(p.realization)
                        .as_array(),
                    p.draw.sigma_mm,
                    p.draw.speed_kmh
                )));
            }
            Err(other) => return Err(SweepError::Engine(other)),
        };
        file.append(&factory, &planned, &outputs)?;
        done = end;
        (opts.progress)(done, mine.len());
    }
    file.finish()?;
    Ok(SweepSummary {
        runs: mine.len(),
        rows: file.rows_written(),
        resumed_from: done_runs,
        runs_csv: file.path().to_path_buf(),
        backend: backend.describe(),
        notes: file.notes().iter().cloned().chain(band_note).collect(),
    })
}

/// Most runs (configurations × realizations) a sweep plan may hold; run indices and the
/// plan's bookkeeping stay well inside u64 and memory is O(realizations).
pub const MAX_PLAN_RUNS: u64 = 10_000_000_000;

/// The runs of one shard, without materialising them: run j of shard K/N is (K − 1) + j·N.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ShardRuns {
    pub shard: Shard,
    pub total: u64,
}

impl ShardRuns {
    /// How many runs the shard has.
    pub fn len(&self) -> u64 {
        let first = self.shard.k - 1;
        if self.total > first {
            (self.total - first - 1) / self.shard.n + 1
        } else {
            0
        }
    }
    /// The canonical index of the shard's run `j`.
    pub fn get(&self, j: u64) -> u64 {
        self.shard.k - 1 + j * self.shard.n
    }
}

/// What the plan draws for a realization and every row of its runs repeats: vehicle, σ,
/// speed and payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Drawn {
    pub vehicle: u32,
    pub sigma_mm: f64,
    pub speed_kmh: f64,
    pub payload_kg: f64,
}

impl Drawn {
    /// What is not as drawn in a row that has `found`, or `None`.
    pub fn mismatch(&self, found: &Drawn) -> Option<String> {
        let fields = [
            ("vehicle", f64::from(self.vehicle), f64::from(found.vehicle)),
            ("sigma_mm", self.sigma_mm, found.sigma_mm),
            ("speed_kmh", self.speed_kmh, found.speed_kmh),
            ("payload_kg", self.payload_kg, found.payload_kg),
        ];
        let (name, want, got) = fields.into_iter().find(|(_, a, b)| a != b)?;
        Some(format!(
            "{name} {got} is not the plan's draw {want} for this realization (a row of another \
             scenario or seed)"
        ))
    }
}

/// Rows (windows) per run, which depend on the realization only (its speed), and what each
/// realization draws: one entry per realization, so the plan's bookkeeping is O(realizations),
/// not O(runs).
pub(crate) struct Windows {
    per_realization: Vec<(u64, Drawn)>,
    configs: usize,
}

impl Windows {
    pub fn of(sc: &Scenario) -> Result<Self, SweepError> {
        let per_realization = (0..sc.sweep.realizations as u64)
            .map(|r| {
                if let Some(signal) = engine::cancel::requested() {
                    return Err(SweepError::Engine(EngineError::Cancelled { signal }));
                }
                let d = draw(sc, r);
                let delays = d.delays_m();
                let drawn = Drawn {
                    vehicle: d.vehicle_index,
                    sigma_mm: d.sigma_mm,
                    speed_kmh: d.speed_kmh,
                    payload_kg: d.payload_kg,
                };
                jobs::grid(sc, d.speed_kmh / 3.6, &delays, sc.sweep.window_s)
                    .map(|g| (g.n_windows as u64, drawn))
                    .map_err(SweepError::from)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            per_realization,
            configs: jobs::configurations(sc).len(),
        })
    }
    /// Rows of run `i` (canonical index).
    pub fn of_run(&self, i: u64) -> u64 {
        self.per_realization[self.realization(i)].0
    }
    /// What run `i` (canonical index) draws.
    pub fn drawn(&self, i: u64) -> &Drawn {
        &self.per_realization[self.realization(i)].1
    }
    fn realization(&self, i: u64) -> usize {
        jobs::run_parts(i, self.configs).1 as usize
    }
}
