//! # railfault
//!
//! How well can a failing primary-suspension damper be detected from bogie accelerometers?
//! railfault rebuilds the vehicle–track models of Dumitriu (Sensors 2022, 22, 3290) — a 15-DOF
//! rigid–flexible coach on a track with vertical irregularities and a 20-DOF extension in which
//! one damper of the front bogie loses part of its damping — and turns her single-realization
//! study into a statistical instrument: thousands of track realizations (ORE B176 spectrum,
//! UIC 518 quality, random phases, speed and quality spread) × damping configurations,
//! integrated in batch (CPU f64 reference engine, or WGSL compute shaders through wgpu), reduced
//! to RMS accelerations at the measurement points, then to detection statistics.
//!
//! ## A short tour
//! - [`scenario`]: the TOML scenario (defaults = the paper's Table 1), `--set` overrides,
//!   validation.
//! - [`model`]: 15/20-DOF assembly of symmetric M, C, K, state space, modes.
//! - [`track`]: ORE B176 PSD, the quality constant A from σ, spectral synthesis with
//!   counter-based phases, ramp, wheelset delays.
//! - [`engine`]: exact discretisation (cubic-Hermite input hold), the CPU f64 stepper, the
//!   closed-form steady state and the exact stationary spectral RMS.
//! - [`gpu`]: the wgpu batch engine, a [`engine::Backend`] like the CPU one.
//! - [`sweep`]: Monte Carlo plan, sharding, resume, runs.csv, merge.
//! - [`detect`]: ROC/AUC, detection probability at a false-alarm rate, sensitivity, isolation.
//! - [`report`]: SVG figures, the paper reproduction, the study report, the bench table.
//! - [`app`] and [`cli`]: the commands.
//!
//! Units are SI unless a name says otherwise (`speed_kmh`, `sigma_mm`).

// Index loops mirror the equations (and the shaders) more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]
pub mod app;
pub mod cli;
pub mod detect;
pub mod engine;
pub mod gpu;
pub mod model;
pub mod report;
pub mod scenario;
pub mod sweep;
pub mod track;
