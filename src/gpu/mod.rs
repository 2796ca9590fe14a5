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
//! * `context.rs`: [`GpuContext`]: the pipelines, running planned batches, readback.
//! * [`schedule`]: the batch planner (pure data); [`layout`]: the host twins of the shaders'
//!   structs and the packing into them; [`shaders`]: the WGSL sources (shaders/common.wgsl's
//!   shared structs prepended to each kernel) and each kernel's bindings; [`mirror`]: the
//!   kernels in f32 on the CPU, for the tests.
//!
//! # How a batch runs
//! * Runs that share a [`crate::engine::DiscreteSystem`] (the same `Arc`, or equal matrices)
//!   form a group: its matrices are uploaded once, as f32 4×4 blocks with Φ − I in place of Φ,
//!   and each workgroup of 64 runs of one group copies them into workgroup memory. One thread
//!   integrates one run.
//! * Runs sharing a track, speed and delays share a track input ([`layout::TrackInput`]). Per
//!   time chunk the node kernel evaluates, for every track input, the raw irregularity and its two derivatives at nodes
//!   G steps apart (G chosen so the fastest line turns ≤ 0.5 rad between nodes), from u32
//!   fixed-point phases in turns (exact wrap-around, ≤ 3e-9 rad before the f32 reduction,
//!   ≤ 2.4e-8 rad after) and polynomial sin/cos (~1e-7). The step kernel interpolates each
//!   wheelset's η and η̇ with a quintic Hermite between nodes (error ~3e-7 of the fastest
//!   line's amplitude) and applies the ramp. Input costs ~1/G of a direct sum per step, well
//!   under the matrix step.
//! * Time is cut into dispatches of [`layout::steps_per_dispatch`] steps (≈ 290 for 40 states),
//!   sized so that even with no loop unrolled the step kernel stays inside llvmpipe's
//!   65,535-iteration loop budget; each invocation counts the steps it executed and runs a
//!   sentinel loop, so a truncated loop is reported ([`GpuError::Truncated`]), never silent.
//! * Per run and window the sums of y² are accumulated on the GPU (Kahan in f32) and read back
//!   once per batch; the host forms (sum − compensation) / samples in f64.
//! * Batches are limited by [`GpuOptions::max_runs_per_batch`] and the device's buffer and
//!   dispatch limits; [`GpuContext::run_batches`] hands over each finished batch, so a device
//!   error loses only the batch in flight.
//!
//! # Accuracy
//! Against the f64 CPU engine the RMS agrees to ~1e-4 relative at every point (f32 rounding
//! of the blocks and of the state; measured on 15- and 20-DOF models, dampers at 0 included);
//! the tests hold it to 1e-3.
//! Against its CPU mirror ([`mirror`]: the same arithmetic in the same order) a GPU differs
//! only by its compiler's contraction into FMAs, which the response amplifies: on llvmpipe 1.3e-5
//! relative in the mean squares of 0.25 s windows at the frame points, 6.7e-5 over a 300 m run
//! at the axle boxes (docs/engines.md); the tests hold 2e-4 and 1e-3.

pub mod backend;
mod buffers;
pub mod context;
mod device;
mod error;
pub mod layout;
pub mod mirror;
pub mod modal;
pub mod schedule;
pub mod shaders;

pub use backend::{bench, BenchReport, GpuBackend};
pub use context::{GpuContext, GpuOptions};
pub use device::{probe, AdapterChoice, AdapterSummary};
pub use error::{GpuError, PartialRun};
pub use shaders::{shader_source, Shader};
