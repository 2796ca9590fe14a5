//! The integration-test binary: one module per area.
mod common;
mod gpu;
mod physics;
