//! Host images of the data the shaders read, and how jobs are packed into them.
//!
//! Every `#[repr(C)]` struct here has a WGSL twin of the same name in shaders/common.wgsl; keep
//! the two in sync (field order, names, types, padding): tests/it/gpu_shaders.rs compares their
//! offsets and sizes through naga. Matrices are f64 on the host and f32 blocks on the GPU.

use std::f64::consts::TAU;

use bytemuck::{Pod, Zeroable};

use crate::engine::{DiscreteSystem, RunJob};
use crate::track::Realization;

/// llvmpipe's per-invocation loop budget (Mesa's `LP_MAX_TGSI_LOOP_ITERATIONS`): every iteration
/// of a loop its compiler did not unroll counts, inner loops included (docs/engines.md, GPU engine).
pub const LOOP_BUDGET: u32 = 65_535;
/// Invocations per workgroup of the node kernel (`@workgroup_size` in shaders/track_nodes.wgsl);
/// the step kernel's is an override constant chosen per adapter.
pub const WORKGROUP: u32 = 64;
/// 4×4 blocks of the largest system (`MAT_MAX` in shaders/step.wgsl).
pub const MAT_MAX: u32 = 144;
/// Largest number of 4-state blocks (40 states); `NB_MAX` in shaders/step.wgsl.
pub const NB_MAX: usize = 10;
/// Largest number of 4-output blocks (8 outputs).
pub const PB_MAX: usize = 2;
/// The input w = [η_1..η_4, η̇_1..η̇_4].
pub const N_INPUTS: usize = 4;
/// Lines per node dispatch: keeps the node kernel's line loop inside [`LOOP_BUDGET`].
pub const LINES_PER_DISPATCH: u32 = 16_384;
/// Target phase advance of the fastest line between two nodes \[rad\]: the quintic Hermite's
/// error is then ~(0.5)⁶/46080 ≈ 3e-7 of that line's amplitude, and less for the others.
pub const NODE_PHASE_RAD: f64 = 0.5;
/// Longest node spacing in steps.
pub const NODE_G_MAX: u32 = 64;

/// Per-dispatch constants (a dynamic-offset uniform). Keep in sync with `Dispatch` in
/// shaders/common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Dispatch {
    /// First step of the chunk.
    pub step0: u32,
    /// One past the last step of the chunk.
    pub step1: u32,
    /// Step kernel: the first workgroup of the class being dispatched.
    pub wg_first: u32,
    /// Node kernel: the line range of this dispatch.
    pub line_first: u32,
    pub line_end: u32,
    /// Node kernel: add to the nodes (later line blocks) instead of writing them.
    pub accumulate: u32,
    /// Nodes per track input in the ring.
    pub node_ring: u32,
    /// Node kernel: invocations per track input (≥ the nodes any of them adds in this chunk).
    pub node_new: u32,
    /// Always 2: the trip count of the step kernel's budget sentinel.
    pub two: u32,
    /// Three fields, as in WGSL (where a uniform array would have a 16-byte stride).
    pub pad0: u32,
    pub pad1: u32,
    pub pad2: u32,
}

/// The track input of a group of runs: one track realization at one speed, step and set of
/// wheelset delays (runs that share all four share one). Keep in sync with `TrackInput` in
/// shaders/common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct TrackInput {
    /// ⌈δ_j⌉ with δ_j = d_j / (V dt) the delay of wheelset j in steps.
    pub delay_steps: [i32; 4],
    /// ⌈δ_j⌉ − δ_j ∈ [0, 1).
    pub delay_frac: [f32; 4],
    /// First line in the line arrays, and the number of lines.
    pub line_offset: u32,
    pub line_count: u32,
    /// Steps per node interval G.
    pub node_g: u32,
    pub pad0: u32,
    /// min and max of `delay_steps`.
    pub delay_min: i32,
    pub delay_max: i32,
    /// V \[m/s\].
    pub speed_mps: f32,
    /// V dt \[m\].
    pub step_m: f32,
    /// 1 / G.
    pub inv_g: f32,
    /// 1 / Δx, Δx = G V dt \[1/m\].
    pub inv_node_m: f32,
    /// L_0 \[m\].
    pub ramp_m: f32,
    pub pad1: u32,
}

/// One run slot. Keep in sync with `Run` in shaders/common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Run {
    /// Index of this run's [`TrackInput`].
    pub track_input: u32,
    pub eval_start: u32,
    pub eval_end: u32,
    pub window_steps: u32,
    pub n_windows: u32,
    /// First vec4 of this run's sums: `n_windows · PB · 2` vec4 (sum, compensation).
    pub sums_offset: u32,
    /// First 4×4 block of this run's system in the matrix buffer.
    pub mat_offset: u32,
    /// 1 for a run, 0 for a padding slot.
    pub live: u32,
}

/// A system as 4×4 f32 blocks (column-major, like WGSL's `mat4x4<f32>`), in the order the step
/// kernel expects: Φ − I (NB × NB), Γ (NB × 2), C̃ (PB × NB), D̃ (PB × 2), each row-of-blocks major.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedSystem {
    pub nb: u32,
    pub pb: u32,
    pub blocks: Vec<[f32; 16]>,
}

impl PackedSystem {
    pub fn gam(&self) -> usize {
        (self.nb * self.nb) as usize
    }
    pub fn cm(&self) -> usize {
        self.gam() + 2 * self.nb as usize
    }
    pub fn dm(&self) -> usize {
        self.cm() + (self.pb * self.nb) as usize
    }
}

/// The (NB, PB) a system needs, or why the GPU kernels cannot take it.
pub fn system_class(sys: &DiscreteSystem) -> Result<(u32, u32), String> {
    let (n, m, p) = (sys.n_states(), sys.n_inputs(), sys.n_outputs());
    if m != N_INPUTS {
        return Err(format!(
            "the system has {m} track inputs, the GPU kernels take {N_INPUTS}"
        ));
    }
    if n == 0 || n > 4 * NB_MAX {
        return Err(format!(
            "the system has {n} states, the GPU kernels take 1 to {}",
            4 * NB_MAX
        ));
    }
    if p == 0 || p > 4 * PB_MAX {
        return Err(format!(
            "the system has {p} outputs, the GPU kernels take 1 to {}",
            4 * PB_MAX
        ));
    }
    Ok((n.div_ceil(4) as u32, p.div_ceil(4) as u32))
}

/// Packs a system into f32 blocks (Φ − I is formed in f64 before rounding).
pub fn pack_system(sys: &DiscreteSystem) -> Result<PackedSystem, String> {
    let (nb, pb) = system_class(sys)?;
    let n = sys.n_states();
    let block = |get: &dyn Fn(usize, usize) -> f64, rows: usize, cols: usize, bi, bj| {
        let mut b = [0f32; 16];
        for c in 0..4 {
            for r in 0..4 {
                let (i, j) = (4 * bi + r, 4 * bj + c);
                if i < rows && j < cols {
                    b[4 * c + r] = get(i, j) as f32;
                }
            }
        }
        b
    };
    let phi_m = |i: usize, j: usize| sys.phi[(i, j)] - if i == j { 1.0 } else { 0.0 };
    let gam = |i: usize, j: usize| sys.gamma[(i, j)];
    let c = |i: usize, j: usize| sys.c[(i, j)];
    let d = |i: usize, j: usize| sys.d[(i, j)];
    let (p, m2) = (sys.n_outputs(), 2 * N_INPUTS);
    let (nbu, pbu) = (nb as usize, pb as usize);
    let mut blocks = Vec::new();
    for bi in 0..nbu {
        for bj in 0..nbu {
            blocks.push(block(&phi_m, n, n, bi, bj));
        }
    }
    for bi in 0..nbu {
        for bj in 0..2 {
            blocks.push(block(&gam, n, m2, bi, bj));
        }
    }
    for bi in 0..pbu {
        for bj in 0..nbu {
            blocks.push(block(&c, p, n, bi, bj));
        }
    }
    for bi in 0..pbu {
        for bj in 0..2 {
            blocks.push(block(&d, p, m2, bi, bj));
        }
    }
    Ok(PackedSystem { nb, pb, blocks })
}

/// A track input's constants and its lines: (φ_k, δ_k hi, δ_k lo, 0) in u32 turns and
/// (U_k, U_k Ω_k Δx, U_k (Ω_k Δx)², 0).
#[derive(Debug, Clone, PartialEq)]
pub struct PackedTrackInput {
    pub params: TrackInput,
    pub phase: Vec<[u32; 4]>,
    pub amp: Vec<[f32; 4]>,
}

/// `t` turns modulo one as 64-bit fixed point (hi, lo), truncated.
fn turns_fixed64(t: f64) -> (u32, u32) {
    let f = t - t.floor();
    let a = f * 4_294_967_296.0;
    let hi = a.floor();
    let lo = ((a - hi) * 4_294_967_296.0).floor();
    (
        hi.min(4_294_967_295.0) as u32,
        lo.min(4_294_967_295.0) as u32,
    )
}

/// `t` turns modulo one as u32 fixed point, rounded.
fn turns_fixed32(t: f64) -> u32 {
    let f = t - t.floor();
    ((f * 4_294_967_296.0).round() as u64 & 0xffff_ffff) as u32
}

/// Steps per node interval for a fastest line Ω_max at V dt per step.
pub fn node_g(omega_max_rad_m: f64, step_m: f64) -> u32 {
    let per_step = omega_max_rad_m.abs() * step_m;
    if per_step <= 0.0 || !per_step.is_finite() {
        return NODE_G_MAX;
    }
    ((NODE_PHASE_RAD / per_step).floor() as u32).clamp(1, NODE_G_MAX)
}

/// Packs the input of a run: its track at its speed, step and delays.
pub fn pack_track_input(
    track: &Realization,
    speed_mps: f64,
    dt_s: f64,
    delays_m: [f64; 4],
) -> PackedTrackInput {
    let step_m = speed_mps * dt_s;
    let omega_max = track.omega_rad_m.iter().fold(0.0f64, |a, w| a.max(w.abs()));
    let g = node_g(omega_max, step_m);
    let node_m = g as f64 * step_m;
    let mut delay_steps = [0i32; 4];
    let mut delay_frac = [0f32; 4];
    for j in 0..4 {
        let d = delays_m[j] / step_m;
        let c = d.ceil();
        delay_steps[j] = c as i32;
        delay_frac[j] = (c - d) as f32;
    }
    let phase = track
        .omega_rad_m
        .iter()
        .zip(&track.phase_rad)
        .map(|(&w, &ph)| {
            let (hi, lo) = turns_fixed64(w * node_m / TAU);
            [turns_fixed32(ph / TAU), hi, lo, 0]
        })
        .collect();
    let amp = track
        .omega_rad_m
        .iter()
        .zip(&track.amp_m)
        .map(|(&w, &u)| {
            let wd = w * node_m;
            [u as f32, (u * wd) as f32, (u * wd * wd) as f32, 0.0]
        })
        .collect();
    PackedTrackInput {
        params: TrackInput {
            delay_steps,
            delay_frac,
            line_offset: 0,
            line_count: track.omega_rad_m.len() as u32,
            node_g: g,
            pad0: 0,
            delay_min: *delay_steps.iter().min().unwrap_or(&0),
            delay_max: *delay_steps.iter().max().unwrap_or(&0),
            speed_mps: speed_mps as f32,
            step_m: step_m as f32,
            inv_g: 1.0 / g as f32,
            inv_node_m: (1.0 / node_m) as f32,
            ramp_m: track.ramp_m as f32,
            pad1: 0,
        },
        phase,
        amp,
    }
}

/// floor(a / b) for b > 0 (mirrors `floor_div` in shaders/track_nodes.wgsl).
pub fn floor_div(a: i64, b: i64) -> i64 {
    a.div_euclid(b)
}

/// The last node that steps `[0, step_end)` read (mirrors `node_hi`), or −1.
pub fn node_hi(ti: &TrackInput, step_end: u32) -> i64 {
    let m = step_end as i64 - 1 - ti.delay_min as i64;
    if m < 0 {
        return -1;
    }
    floor_div(m, ti.node_g as i64) + 1
}

/// Ring size that holds every node a chunk of `chunk_steps` steps reads: the nodes of
/// steps [n0, n1) span ⌊(n1 − 1 − D_min)/G⌋ + 1 − ⌊max(n0 − D_max, 0)/G⌋ + 1 ≤
/// (n1 − n0 − 1 + D_max − D_min)/G + 3.
pub fn node_ring(ti: &TrackInput, chunk_steps: u32) -> u32 {
    let span = chunk_steps as i64 - 1 + (ti.delay_max - ti.delay_min) as i64;
    (span.max(0) / ti.node_g as i64 + 3) as u32
}

/// Nodes a chunk of `chunk_steps` = L steps adds at most: a later chunk adds
/// ⌊(n1 − 1 − D)/G⌋ − ⌊(n0 − 1 − D)/G⌋ ≤ ⌊L/G⌋ + 1 (or, when it is the first to need any,
/// ≤ ⌊(L − 1)/G⌋ + 2), the first chunk 0..=⌊(L − 1 − D_min)/G⌋ + 1.
pub fn node_new(ti: &TrackInput, chunk_steps: u32) -> u32 {
    let first = node_hi(ti, chunk_steps).max(-1) + 1;
    let later = chunk_steps as i64 / ti.node_g as i64 + 2;
    first.max(later).max(1) as u32
}

/// Loop iterations one step of the step kernel costs at most under llvmpipe's budget, counting
/// every loop as rolled (trip count + 2 per entry; docs/engines.md): the step loop itself, the 4
/// wheelsets, PB output rows of NB blocks, and NB state rows of NB blocks.
pub fn step_iterations(nb: u32, pb: u32) -> u32 {
    1 + (4 + 2) + pb * (nb + 2) + (nb + 2) + nb * (nb + 2)
}

/// Loop iterations of one dispatch outside the step loop, counted as rolled: the matrix copy
/// (`MAT_MAX / wg`), the wheelset set-up, the state load and store, the sentinel, plus slack.
pub fn setup_iterations(nb: u32, wg: u32) -> u32 {
    MAT_MAX.div_ceil(wg.max(1)) + 2 + (4 + 2) + 2 * (nb + 2) + (2 + 2) + 16
}

/// Steps per dispatch for systems of class (NB, PB) in workgroups of `wg`: the loop budget, less
/// the set-up, over the per-step bound, with a 10 % margin (≈ 290 steps for 40 states, 8 outputs;
/// llvmpipe actually unrolls the inner loops and spends ~23 iterations a step, so a chunk uses
/// about a tenth of its budget).
pub fn steps_per_dispatch(nb: u32, pb: u32, wg: u32) -> u32 {
    let usable = LOOP_BUDGET.saturating_sub(setup_iterations(nb, wg)) as u64 * 9 / 10;
    (usable / step_iterations(nb, pb) as u64).max(1) as u32
}

/// Steps a job integrates: samples 0..eval_end (y at the last one is the last one summed).
pub fn job_steps(job: &RunJob) -> usize {
    job.grid.eval_start + job.grid.n_windows * job.grid.window_steps
}
