//! [`GpuBackend`]: the context behind the engine's [`Backend`] trait.

use std::sync::Arc;

use super::{GpuContext, GpuError, GpuOptions, PartialRun};
use crate::engine::band::BandSet;
use crate::engine::{Backend, EngineError, RunJob, RunOutput};

/// The GPU engine as a [`Backend`]. Cheap to clone (shares one context).
#[derive(Clone)]
pub struct GpuBackend {
    ctx: Arc<GpuContext>,
}

impl GpuBackend {
    /// Opens a context with `options`.
    pub fn new(options: GpuOptions) -> Result<Self, GpuError> {
        Ok(Self::from_context(Arc::new(GpuContext::new(options)?)))
    }

    /// Wraps an existing context.
    pub fn from_context(ctx: Arc<GpuContext>) -> Self {
        Self { ctx }
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Like [`Backend::run`], but an error keeps the runs that finished (see
    /// [`GpuContext::run`]).
    pub fn run_keeping_finished(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, PartialRun> {
        self.ctx.run(jobs)
    }
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        format!("GPU f32 engine on {}", self.ctx.adapter_info())
    }

    /// All or nothing: on an error the finished runs are dropped and the message says how many
    /// there were; use [`GpuBackend::run_keeping_finished`] or [`GpuContext::run_batches`] to
    /// keep them.
    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        self.ctx.run(jobs).map_err(EngineError::from)
    }

    /// 65,536 runs in flight on a hardware GPU (an H100 holds ~8 fleet-kernel warps of 4 runs
    /// per SM at once: 132 SMs × 8 × 4 ≈ 4,200 runs resident, so 65,536 runs are ~15 waves and
    /// the last wave's tail is small); on a software adapter (~1e6 system-steps/s) 128 runs, so
    /// a sweep's batches still finish every few seconds.
    fn batch_hint(&self) -> usize {
        if self.ctx.adapter_info().is_software {
            128
        } else {
            65_536
        }
        .min(self.ctx.max_runs_per_batch())
    }

    /// Unless the context was opened with `GpuOptions::skip_covariance`.
    fn covariance(&self) -> bool {
        !self.ctx.options().skip_covariance
    }

    /// The step kernels filter bands in f32 ([`super::band`]).
    fn bands(&self) -> bool {
        true
    }

    /// All or nothing, as [`Backend::run`]; a band plan the kernels cannot take (more than
    /// [`super::band::BAND_CHANNELS_MAX`] channels or [`super::band::BAND_PAIRS_MAX`] pairs) is
    /// [`EngineError::Unsupported`], naming it.
    fn run_bands(&self, jobs: &[RunJob], bands: &[BandSet]) -> Result<Vec<RunOutput>, EngineError> {
        self.ctx
            .run_with_bands(jobs, bands)
            .map_err(EngineError::from)
    }
}
