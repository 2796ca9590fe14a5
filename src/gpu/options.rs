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

/// Options of [`GpuContext::new`](super::GpuContext::new).
#[derive(Debug, Clone, Default)]
pub struct GpuOptions {
    pub adapter: AdapterChoice,
    /// Most runs in one batch (one upload, one submission, one readback). A device error loses
    /// at most the batch in flight. Default: 65,536 on hardware, 2,048 on a software adapter;
    /// always further limited by the device's buffer and dispatch limits.
    pub max_runs_per_batch: Option<usize>,
    /// Steps per dispatch; default from llvmpipe's loop budget
    /// ([`steps_per_dispatch`](super::loops::steps_per_dispatch)).
    /// Only for experiments: too many steps make a software device cut its loops short, which
    /// the runner then reports as [`GpuError::Truncated`](super::GpuError::Truncated).
    pub steps_per_dispatch: Option<u32>,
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
