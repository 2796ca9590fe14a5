//! # railfault
//!
//! How well can a failing primary-suspension damper be detected from bogie accelerometers?
//! railfault rebuilds the vehicle–track models of Dumitriu (Sensors 2022, 22, 3290) — a 15-DOF
//! rigid–flexible coach on a track with vertical irregularities and a 20-DOF extension in which
//! one damper of the front bogie loses part of its damping — and turns her single-realization
//! study into a statistical instrument: thousands of track realizations (ORE B176 spectrum,
//! UIC 518 quality, random phases, speed and quality spread) × damping configurations,
//! integrated in batch (CPU f64 engines, or WGSL compute shaders through wgpu), reduced
//! to RMS accelerations at the measurement points, then to detection statistics.
//!
//! ## Layers
//! Data flows one way, and a module imports only from its own layer or the layers below it
//! (docs/design.md §1 draws it, with what each module owns and must not do; `tests/it/layers.rs`
//! checks the rule and that the module graph has no cycle):
//!
//! 1. [`cli`] — clap definitions, turned into validated values; no clap type leaves it.
//! 2. [`commands`] — one module per subcommand; the only layer that prints.
//! 3. services — [`jobs`] (scenario → systems, time grids, runs, the sweep's Monte Carlo plan,
//!    the calibration fit), [`backend`] (auto/cpu/gpu), [`sweep`] (batches, runs.csv folders,
//!    resume, merge), [`detect`] (ROC/AUC, Pd at Pfa, sensitivity, isolation), [`reproduce`]
//!    (the paper's cases, simulated), [`report`] (figures and the study and paper reports,
//!    rendered from findings; it computes nothing), [`export`] and [`bench`](mod@bench).
//! 4. core — [`scenario`], [`model`], [`track`], [`engine`] (discretisation, the reference
//!    and batched CPU engines, the spectral method), [`gpu`] (the WGSL engine), [`runs_csv`]
//!    (the runs.csv schema), [`paper`] (the paper's printed numbers), [`findings`] (what the
//!    services found, as typed data for the reports), [`remedy`] (what a user can do about a
//!    refusal, which the command line words as its flag) and [`files`] (atomic writes, folder
//!    locks, output sets).
//!
//! Units are SI unless a name says otherwise (`speed_kmh`, `sigma_mm`).

// Index loops mirror the equations (and the shaders) more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]
pub mod backend;
pub mod bench;
pub mod cli;
pub mod commands;
pub mod detect;
pub mod engine;
pub mod export;
pub mod files;
pub mod findings;
pub mod gpu;
pub mod jobs;
pub mod model;
pub mod paper;
pub mod remedy;
pub mod report;
pub mod reproduce;
pub mod runs_csv;
pub mod scenario;
pub mod sweep;
pub mod track;
