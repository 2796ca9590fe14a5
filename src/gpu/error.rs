//! Errors of the GPU engine, carrying the facts.

use crate::engine::{EngineError, RunOutput};

/// What can go wrong on the GPU side.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter of the kind asked for.
    #[error(
        "no {wanted} Vulkan device found (adapters seen: {found}); railfault's GPU engine needs \
         Vulkan: install a GPU driver, or for a CPU Vulkan device (llvmpipe) \
         `apt-get install mesa-vulkan-drivers libvulkan1`{hint}"
    )]
    NoAdapter {
        /// "hardware" or "hardware or software".
        wanted: &'static str,
        /// The adapters that were found, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) [Cpu]`, or `none`.
        found: String,
        /// Extra advice (e.g. how to accept a software adapter).
        hint: &'static str,
    },
    /// A hardware adapter was asked for and the only ones present are software (CPU) Vulkan
    /// devices: the engine would run, at CPU speed.
    #[error(
        "no hardware GPU: the only Vulkan device is a software adapter ({adapters}), which runs \
         the GPU engine at CPU speed; set RAILFAULT_ALLOW_SOFTWARE_GPU=1 to use it anyway (tests, \
         CI), or use the CPU engine"
    )]
    SoftwareAdapter {
        /// The adapters found, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) [Cpu, ...]`.
        adapters: String,
    },
    /// This railfault was built without the GPU engine (the cargo feature `gpu`).
    #[error(
        "this railfault was built without its GPU engine (cargo feature `gpu`): rebuild with \
         the default features, or use the CPU engine"
    )]
    NotBuilt,
    /// The adapter refused to open a device.
    #[cfg(feature = "gpu")]
    #[error("could not open a device on {adapter}: {source}")]
    RequestDevice {
        adapter: String,
        #[source]
        source: wgpu::RequestDeviceError,
    },
    /// A system or job the GPU kernels cannot take.
    #[error("run {run}: not supported by the GPU engine: {why}")]
    Unsupported { run: usize, why: String },
    /// Allocation failed (captured by an error scope).
    #[error(
        "out of GPU memory while {what} ({bytes} bytes); use fewer runs per batch \
         (GpuOptions::max_runs_per_batch)"
    )]
    OutOfMemory { what: String, bytes: u64 },
    /// wgpu rejected a call: a bug in railfault, or a limit of this adapter.
    #[error("GPU validation error while {what}: {message}")]
    Validation { what: String, message: String },
    /// The device went away (driver reset, GPU removed, watchdog).
    #[error("the GPU device was lost ({reason}) while {what}: {message}")]
    DeviceLost {
        what: String,
        reason: String,
        message: String,
    },
    /// Waiting for the GPU failed.
    #[error("waiting for the GPU failed while {what}: {message}")]
    Poll { what: String, message: String },
    /// Mapping the result buffer for reading failed.
    #[error("mapping the GPU result buffer failed: {message}")]
    Map { message: String },
    /// A shader invocation ran fewer steps than asked: its loops were cut short (llvmpipe's loop
    /// budget) or it never ran. Its numbers would be wrong, so none are returned.
    #[error(
        "run {run}: the GPU executed {done} of {expected} steps{budget} — the shader's loops were \
         cut short; lower RAILFAULT_GPU_CHUNK_STEPS (GpuOptions::chunks)"
    )]
    Truncated {
        run: usize,
        done: u64,
        expected: u64,
        /// Non-empty when the loop-budget sentinel fired.
        budget: &'static str,
    },
    /// The fleet kernel found its subgroups not laid out as it assumes (consecutive invocations,
    /// aligned to its lanes per run); nothing it computed is used.
    #[error(
        "run {run}: this adapter's subgroups are not runs of consecutive invocations aligned to \
         the fleet kernel's lanes ({sizes} runs per workgroup); rerun with \
         GpuOptions::dense_only or the CPU engine"
    )]
    SubgroupLayout { run: usize, sizes: String },
    /// A window's sum was never written (still the NaN poison) although every step ran.
    #[error("run {run}, window {window}: the GPU never wrote this result")]
    NotWritten { run: usize, window: usize },
    /// The response left the finite range.
    #[error("stopped by signal {signal} between chunks")]
    Cancelled { signal: i32 },
    #[error("run {run}: the response diverged (non-finite mean square in window {window})")]
    Diverged { run: usize, window: usize, t_s: f64 },
}

/// A batch run that stopped early: the results of the runs that finished before the error
/// (jobs `0..finished.len()`, in job order) and the error.
#[derive(Debug, thiserror::Error)]
#[error("{error} ({} of {total} runs had finished)", finished.len())]
pub struct PartialRun {
    pub finished: Vec<RunOutput>,
    pub total: usize,
    #[source]
    pub error: Box<GpuError>,
}

impl GpuError {
    /// What the user can do about it: the CPU engine, for a missing or software device, a
    /// build without the engine, a subgroup layout it cannot use, or a job it cannot run.
    pub fn remedy(&self) -> Option<crate::remedy::Remedy> {
        match self {
            GpuError::NoAdapter { .. }
            | GpuError::SoftwareAdapter { .. }
            | GpuError::NotBuilt
            | GpuError::SubgroupLayout { .. }
            | GpuError::Unsupported { .. } => Some(crate::remedy::Remedy::CpuEngine),
            _ => None,
        }
    }

    /// Run `run` is not supported by the GPU engine, for the reason `why` (a
    /// [`super::layout::KernelLimit`] or a message).
    pub fn unsupported(run: usize, why: impl std::fmt::Display) -> Self {
        GpuError::Unsupported {
            run,
            why: why.to_string(),
        }
    }
}

impl From<GpuError> for EngineError {
    fn from(e: GpuError) -> Self {
        match e {
            GpuError::Diverged { run, t_s, .. } => EngineError::Diverged { run, t_s },
            GpuError::Unsupported { run, why } => EngineError::Unsupported { run, why },
            GpuError::Cancelled { signal } => EngineError::Cancelled { signal },
            other => EngineError::Gpu(Box::new(other)),
        }
    }
}

impl From<PartialRun> for EngineError {
    fn from(p: PartialRun) -> Self {
        match *p.error {
            GpuError::Diverged { run, t_s, .. } => EngineError::Diverged { run, t_s },
            GpuError::Unsupported { run, why } => EngineError::Unsupported { run, why },
            GpuError::Cancelled { signal } => EngineError::Cancelled { signal },
            _ => EngineError::Gpu(Box::new(p)),
        }
    }
}
