//! The integration-test binary: one module per area.
mod band;
mod batched;
mod cli;
mod common;
mod explorer;
mod faults;
mod fleet;
mod gpu;
mod gpu_shaders;
mod layers;
mod monitor;
mod peers;
mod physics;
mod props;
mod reliability;
mod reports;
mod slurm;
