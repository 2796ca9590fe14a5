//! What the GPU engine may use and how it runs: plain data, read from the environment by
//! `crate::backend` and built without the engine's device code.

/// Which adapters [`GpuContext::new`](super::GpuContext::new) may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AdapterChoice {
    /// A hardware GPU only; a CPU/software Vulkan device is refused.
    RequireHardware,
    /// The best adapter found: a hardware GPU if there is one, else a software one (llvmpipe).
    #[default]
    AllowSoftware,
}

/// How many steps each chunk of a batch (one dispatch of every kernel) covers
/// ([`super::pacing`]). No choice changes a run's arithmetic.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Chunks {
    /// A software adapter's loop budget ([`steps_per_dispatch`](super::loops::steps_per_dispatch));
    /// on hardware, paced to [`CHUNK_TARGET_MS`](super::pacing::CHUNK_TARGET_MS) of device time
    /// a chunk, up to [`HARDWARE_MAX_CHUNK_STEPS`](super::layout::HARDWARE_MAX_CHUNK_STEPS).
    #[default]
    Auto,
    /// Every chunk this many steps (`RAILFAULT_GPU_CHUNK_STEPS`). Only for experiments: too
    /// many steps make a software device cut its loops short, which the runner then reports as
    /// [`GpuError::Truncated`](super::GpuError::Truncated).
    Steps(u32),
    /// Paced to this many milliseconds of device time a chunk (`RAILFAULT_GPU_CHUNK_MS`), on
    /// any adapter (a software one within its loop budget).
    PacedMs(f64),
    /// Chunks of these lengths in turn, the longest sizing the node ring (for tests: it moves
    /// every chunk boundary of a batch).
    Cycle(Vec<u32>),
}

/// Options of [`GpuContext::new`](super::GpuContext::new).
#[derive(Debug, Clone, Default)]
pub struct GpuOptions {
    pub adapter: AdapterChoice,
    /// Most runs in one batch (one upload, one submission, one readback). A device error loses
    /// at most the batch in flight. Default: 65,536 on hardware, 2,048 on a software adapter;
    /// always further limited by the device's buffer and dispatch limits.
    pub max_runs_per_batch: Option<usize>,
    /// How many steps each dispatch covers ([`Chunks`]; default: llvmpipe's loop budget on a
    /// software adapter, paced to ~50 ms of device time on hardware).
    pub chunks: Chunks,
    /// Runs per dense step-kernel workgroup; default 64 on hardware, 16 on a software adapter
    /// (which spreads workgroups over CPU cores, so small batches want small workgroups).
    pub runs_per_workgroup: Option<u32>,
    /// Run every system with the dense kernel, even where the modal fleet kernel could (for
    /// comparisons; the default takes the modal kernel where its f32 gate passes).
    pub dense_only: bool,
    /// Lanes per run of the fleet kernel: a power of two from 4 to 16, at most the adapter's
    /// smallest subgroup (16 needs a subgroup of 16 or more: not llvmpipe's 8); other values
    /// are rounded into that range. Default [`fleet_lanes`](super::layout::fleet_lanes) (8 where
    /// the subgroup allows).
    pub fleet_lanes: Option<u32>,
    /// Compile the kernels without naga's runtime checks (bounds clamps, loop bounding, guarded
    /// integer division): every index the kernels compute is in range by construction (the
    /// register arrays' bounds are the override constants' maxima, the buffers are sized by the
    /// host's plan, which the layout tests check), so the checks only cost instructions, and on
    /// some drivers keep the register arrays out of registers. Off by default; for A/B runs.
    pub trusted_shaders: bool,
    /// Accumulate the mean squares only, not the window covariance (for measuring what the
    /// covariance costs; a sweep then writes neither covariance.csv nor the feature columns).
    pub skip_covariance: bool,
    /// Fill the result, state and node buffers with NaN before every batch, so anything the
    /// shaders fail to write is reported ([`GpuError::NotWritten`](super::GpuError::NotWritten)) instead of read as stale data.
    pub poison_outputs: bool,
}
