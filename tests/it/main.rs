//! The integration-test binary: one module per area.
mod band;
mod batched;
mod cli;
mod common;
mod dof25;
// Shares the GPU tests' helpers (it also checks the GPU engine and its mirror).
#[cfg(feature = "gpu")]
mod eccentricity;
mod explorer;
mod faults;
mod fleet;
// The GPU engine's tests need it built (the default cargo feature `gpu`).
#[cfg(feature = "gpu")]
mod gpu;
#[cfg(feature = "gpu")]
mod gpu_band;
mod gpu_shaders;
mod layers;
mod monitor;
mod nuisance;
mod peers;
mod physics;
mod props;
mod reliability;
mod reports;
mod slurm;
