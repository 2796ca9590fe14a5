//! The bench's GPU sections in a build without the GPU engine (the cargo feature `gpu`): none.

use super::*;

/// Refused: this build has no GPU engine.
pub fn gpu_kernels(_: &Scenario, _: usize, _: &GpuOptions) -> anyhow::Result<String> {
    Err(crate::gpu::GpuError::NotBuilt.into())
}

/// No GPU row: the engine does not open in this build.
pub(super) fn engine_row(
    _: &GpuOptions,
    _: &[RunJob],
    _: &[RunOutput],
    _: f64,
    _: &mut Vec<String>,
) -> anyhow::Result<Result<Row, crate::gpu::GpuError>> {
    Ok(Err(crate::gpu::GpuError::NotBuilt))
}
