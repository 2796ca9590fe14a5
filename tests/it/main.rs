//! The integration-test binary: one module per area.
mod batched;
mod cli;
mod common;
mod gpu;
mod gpu_shaders;
mod peers;
mod physics;
mod props;
