//! The bench's GPU sections in a build without the GPU engine (the cargo feature `gpu`): none.

use super::*;

/// Trials of each GPU kernel case (none run in this build).
pub const GPU_TRIALS: usize = 3;

/// Refused: this build has no GPU engine.
pub fn gpu_kernels(_: &Scenario, _: usize, _: &GpuOptions) -> anyhow::Result<String> {
    Err(crate::gpu::GpuError::NotBuilt.into())
}

/// No GPU row: refused for `--backend gpu`, a note for `auto`.
pub(super) fn engine_row(
    b: BackendChoice,
    _: &GpuOptions,
    _: &[RunJob],
    _: &[RunOutput],
    _: f64,
    notes: &mut Vec<String>,
) -> anyhow::Result<Option<Row>> {
    match b {
        BackendChoice::Cpu => Ok(None),
        BackendChoice::Gpu => Err(crate::gpu::GpuError::NotBuilt.into()),
        BackendChoice::Auto => {
            notes.push(format!(
                "GPU engine not run: {}",
                crate::gpu::GpuError::NotBuilt
            ));
            Ok(None)
        }
    }
}
