//! The GPU batch engine: many runs integrated at once in f32 with wgpu compute shaders.
//!
//! Owns the wgpu context ([`GpuContext`]: adapter choice, device, pipelines, reusable buffers),
//! the packing of runs into GPU buffers ([`layout`], [`schedule`]), the chunked dispatch of
//! `shaders/track_nodes.wgsl` and `shaders/step.wgsl`, and [`GpuBackend`], which implements
//! [`crate::engine::Backend`]. It knows nothing of ROC, CSV or the CLI, and takes the physics
//! (the discrete system, the track lines, the run plan) as given by `crate::engine`.
//!
//! # Where things are
//! * `device.rs`: the Vulkan instance, adapters and their ranking ([`AdapterSummary`],
//!   [`probe`]), opening a device, its health.
//! * `buffers.rs`: the buffers reused across batches, a batch's sizes, upload and bind groups.
//! * `context.rs`: [`GpuContext`]: the pipelines, the kernel layout, running planned batches,
//!   readback.
//! * [`schedule`]: the batch planner (pure data); [`layout`]: the host twins of the shaders'
//!   structs and the packing into them; [`modal`]: the modal form and its f32 gate;
//!   [`shaders`]: the WGSL sources (shaders/common.wgsl's shared structs prepended to each
//!   kernel, shaders/input.wgsl and shaders/band.wgsl to the step kernels) and each kernel's
//!   bindings; [`band`]: the band filters' channels, their coefficients in the kernels' form
//!   and the band covariance from the read-back sums; [`mirror`]: the node and dense kernels
//!   (band filters included) in f32 on the CPU, for the tests; [`ceiling`]: the device's
//!   measured FP32 ceiling for `railfault bench` (shaders/peak_fma.wgsl).
//!
//! # How a batch runs
//! * Runs that share a [`crate::engine::DiscreteSystem`] (the same `Arc`, or equal matrices,
//!   found by hash) form a group. A group whose real modal form passes the f32 gate
//!   ([`modal`]) runs on the fleet kernel (shaders/fleet.wgsl): 8 lanes of a subgroup per run
//!   (fewer on a narrower adapter), each holding a few 2×2 blocks Λ − I with their Ĝ rows and Ĉ
//!   columns in registers, w broadcast and y summed with subgroup operations; runs of any
//!   systems share its workgroups, so a fleet (a system per vehicle) keeps the lanes as busy as
//!   a shared system does. Other groups run on the dense kernel (shaders/step.wgsl): a
//!   workgroup of 64 runs (16 on a software adapter) per system, its f32 4×4 blocks (Φ − I in
//!   place of Φ) copied into workgroup memory, one invocation per run.
//! * Systems have 4 inputs (the centreline) or 6 (with the cross-level under wheelsets 1 and 2);
//!   runs sharing a track, speed, step and delays share a track input ([`layout::TrackInput`]).
//!   Per time chunk the node kernel evaluates, for every track input, the centreline and the
//!   cross-level sums and their two derivatives at nodes G steps apart (the fastest line turns
//!   ≤ 1 rad between nodes), in aligned blocks of 8: each line's angle exactly at the block's
//!   first node from u32 fixed-point phases (exact wrap-around), then a rotation per node. The
//!   step kernels interpolate each wheelset's (u, u̇) with a quintic Hermite between nodes
//!   (shaders/input.wgsl) and apply the ramp; the input costs 10–13 % of a sweep (llvmpipe).
//! * Time is cut into dispatches: on a software adapter sized so that even with no loop
//!   unrolled a kernel stays inside llvmpipe's 65,535-iteration loop budget
//!   ([`loops::steps_per_dispatch`], [`loops::fleet_steps_per_dispatch`]), on hardware paced
//!   to ~50 ms of device time a chunk from the last chunk's measured time, up to
//!   [`layout::HARDWARE_MAX_CHUNK_STEPS`] ([`pacing`]); no chunking changes a run's arithmetic.
//!   Each invocation counts the steps it executed and runs a sentinel loop, so a truncated loop
//!   is reported ([`GpuError::Truncated`]), never silent.
//! * Per run and window the sums of y² and, for the window covariance, of (y_i − y_j)² for
//!   every pair of outputs are accumulated on the GPU (Kahan in f32) and read back once per
//!   batch; the host forms (sum − compensation) / samples and `E[y_i y_j]` = (`E[y_i²]` + `E[y_j²]` −
//!   `E[(y_i − y_j)²]`) / 2 in f64. The outputs of a system's mirror pairs (left and right points,
//!   [`crate::engine::DiscreteSystem::mirror`]) are their half-sums and half-differences, their
//!   rows formed in f64, and the host turns the covariance back to the points
//!   ([`layout::PointsBasis`]): a left-minus-right feature never cancels in f32.
//! * Band sets ([`GpuContext::run_with_bands`], `Backend::run_bands`): each band set's points
//!   and their mirror partners (the *channels*) go through scipy's band-pass from the run's
//!   first step in f32, each section a complex first-order recursion with A − I in place of A
//!   ([`band`] derives it in f64; the direct form would lose ~3 digits of f32's 7), the states
//!   carried across dispatches in `band_state`; per window the Kahan sums of z² and of
//!   (z_i − z_j)² per pair of a set's channels, formed in f64 on the host and turned back to the
//!   points as the broadband covariance is ([`RunOutput::band_covariance`](crate::engine::RunOutput)).
//!   Up to [`band::BAND_CHANNELS_MAX`] channels and [`band::BAND_PAIRS_MAX`] pairs; a larger
//!   plan is [`GpuError::Unsupported`], before any batch runs.
//! * The adapter: [`AdapterChoice::RequireHardware`] refuses a software one
//!   ([`GpuError::SoftwareAdapter`]); the command line allows it only with
//!   `RAILFAULT_ALLOW_SOFTWARE_GPU=1` (read in `crate::backend`, never here). Each batch's
//!   dispatches are timed on their own, between fences ([`GpuContext::kernel_seconds`]), and
//!   [`GpuOptions::trusted_shaders`] compiles the kernels without naga's runtime checks.
//! * Batches are limited by [`GpuOptions::max_runs_per_batch`] (65,536 on hardware) and the
//!   device's buffer limits and split evenly; [`GpuContext::run_batches`] hands over each
//!   finished batch, so a device error loses only the batch in flight.
//!
//! # Accuracy
//! Against the f64 CPU engine the RMS agrees to ~1e-4 relative at every point (f32 rounding
//! of the blocks and of the state; measured on 15- and 20-DOF models, dampers at 0 included,
//! and on fleets of per-vehicle systems with cross-level input: 2.1e-4); the tests hold it to
//! 1e-3.
//! Against its CPU mirror ([`mirror`]: the dense kernel's arithmetic in the same order) a GPU differs
//! only by its compiler's contraction into FMAs, which the response amplifies: on llvmpipe 1.6e-5
//! relative in the mean squares of 0.25 s windows at the frame points, 9.7e-5 over a 300 m run
//! at the axle boxes (docs/engines.md); the tests hold 2e-4 and 1e-3. The band filters add
//! ≤ 2e-7 to a band's RMS ([`band`]: the direct form in f32 would add 9e-5 to 4e-4); the band
//! RMS agrees with the CPU's to 1.3e-4 (the axle boxes' f32 error again), with the mirror to
//! 6.7e-5 on llvmpipe (tests/it/gpu_band.rs: 1e-3 and 2e-4).

#[cfg(feature = "gpu")]
pub mod backend;
pub mod band;
#[cfg(feature = "gpu")]
mod buffers;
#[cfg(feature = "gpu")]
pub mod ceiling;
#[cfg(feature = "gpu")]
pub mod context;
#[cfg(feature = "gpu")]
mod device;
mod error;
pub mod layout;
pub mod loops;
pub mod mirror;
pub mod modal;
#[cfg(feature = "gpu")]
pub mod numerics;
pub mod options;
pub mod pacing;
pub mod readback;
pub mod schedule;
pub mod shaders;

#[cfg(feature = "gpu")]
pub use backend::GpuBackend;
#[cfg(feature = "gpu")]
pub use context::GpuContext;
#[cfg(feature = "gpu")]
pub use device::{adapters_present, probe, AdapterSummary};
pub use error::{GpuError, PartialRun};
pub use options::{AdapterChoice, Chunks, GpuOptions};
pub use shaders::{shader_source, Shader};
