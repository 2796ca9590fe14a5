//! Host images of the data the shaders read, and how jobs are packed into them.
//!
//! Every `#[repr(C)]` struct here has a WGSL twin of the same name in shaders/common.wgsl; keep
//! the two in sync (field order, names, types, padding): tests/it/gpu_shaders.rs compares their
//! offsets and sizes through naga. Matrices are f64 on the host and f32 blocks on the GPU.

use std::f64::consts::TAU;

use bytemuck::{Pod, Zeroable};
use nalgebra::DMatrix;

use crate::engine::{DiscreteSystem, RunJob};
use crate::track::Realization;

/// llvmpipe's per-invocation loop budget (Mesa's `LP_MAX_TGSI_LOOP_ITERATIONS`): every iteration
/// of a loop its compiler did not unroll counts, inner loops included (docs/engines.md, GPU engine).
pub const LOOP_BUDGET: u32 = 65_535;
/// Invocations per workgroup of the node kernel (`@workgroup_size` in shaders/track_nodes.wgsl);
/// the step kernel's is an override constant chosen per adapter.
pub const WORKGROUP: u32 = 64;
/// 4×4 blocks of the largest system: Φ − I (10 × 10), Γ (10 × 3), C̃ (4 × 10), D̃ (4 × 3).
pub const SYSTEM_MAT_MAX: u32 = 182;
/// Most band channels (the band filters of `gpu::band`) of a run, over all its band sets
/// (`BAND_CHANNELS_MAX` in both step kernels: one vec4 of filter states per channel and slot in
/// `band_state`).
pub const BAND_CHANNELS_MAX: u32 = 16;
/// Most pairs of channels of one set, over all sets (the 120 of one set of 16 channels).
pub const BAND_PAIRS_MAX: u32 = 120;
/// vec4 blocks of band pair sums per window at most (`BAND_PAIR_BLOCKS_MAX` in both step
/// kernels).
pub const BAND_PAIR_BLOCKS_MAX: u32 = BAND_PAIRS_MAX.div_ceil(4);
/// 4×4 units of band coefficients at most: one per channel, then the pair table at 16 pairs a
/// unit (`BAND_MATS_MAX` in shaders/step.wgsl).
pub const BAND_UNITS_MAX: u32 = BAND_CHANNELS_MAX + BAND_PAIR_BLOCKS_MAX.div_ceil(4);
/// 4×4 units the dense kernel copies into workgroup memory at most (`MAT_MAX` in
/// shaders/step.wgsl): the largest system's blocks and the most band units
/// ([`BAND_UNITS_MAX`]).
pub const MAT_MAX: u32 = SYSTEM_MAT_MAX + BAND_UNITS_MAX;
/// Largest number of 4-state blocks (40 states); `STATE_BLOCKS_MAX` in shaders/step.wgsl.
pub const STATE_BLOCKS_MAX: usize = 10;
/// Largest number of 4-output blocks (16 outputs: the 20-DOF model's 14 points in one run).
pub const OUTPUT_BLOCKS_MAX: usize = 4;
/// Largest number of vec4 blocks of pair sums per window (`PAIR_BLOCKS_MAX` in both step
/// kernels): the 120 pairs of 16 outputs.
pub const PAIR_BLOCKS_MAX: u32 = 30;
/// Track inputs m the kernels take: 4 (the centreline level under each wheelset) or 6 (with the
/// cross-level under wheelsets 1 and 2, [`crate::model::Inputs::PerWheel`]).
pub const INPUT_COUNTS: [usize; 2] = [4, 6];
/// Largest number of vec4 blocks of the input w: with m = 6 the kernels hold
/// w as [η_1..η_4], [η̇_1..η̇_4], [h_1, h_2, ḣ_1, ḣ_2].
pub const INPUT_BLOCKS_MAX: u32 = 3;
/// Lines per node dispatch: keeps the node kernel's line loop inside [`LOOP_BUDGET`].
pub const LINES_PER_DISPATCH: u32 = 16_384;
/// Target phase advance of the fastest line between two nodes \[rad\]: the quintic Hermite's
/// error is then ~1/46080 ≈ 2e-5 of that line's amplitude (the fastest lines are the weakest:
/// ~1e-7 of the input's RMS), and less for the others; ~25 steps between nodes at 137 km/h.
pub const NODE_PHASE_RAD: f64 = 1.0;
/// Nodes per invocation of the node kernel (`K` in shaders/track_nodes.wgsl).
pub const NODE_BLOCK: u32 = 8;
/// Longest node spacing in steps.
pub const NODE_G_MAX: u32 = 64;
/// Bit pattern of the NaN written into result buffers when poisoning (a payload no arithmetic
/// produces), so a value that was never written is told apart from a diverged one.
pub const POISON_BITS: u32 = 0x7fc0_dead;

/// Why the GPU kernels cannot take a system or a band plan (the CPU engine takes any).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KernelLimit {
    #[error("the system has {0} track inputs, the GPU kernels take {INPUT_COUNTS:?}")]
    Inputs(usize),
    #[error(
        "the system has {0} states, the GPU kernels take 1 to {max}",
        max = 4 * STATE_BLOCKS_MAX
    )]
    States(usize),
    #[error(
        "the system has {0} outputs, the GPU kernels take 1 to {max}",
        max = 4 * OUTPUT_BLOCKS_MAX
    )]
    Outputs(usize),
    #[error("{0} modal blocks, the fleet kernel takes {MODAL_BLOCKS_MAX}")]
    ModalBlocks(u32),
    #[error("a band-pass section with real poles (a₁ = {a1}, a₂ = {a2})")]
    RealPoles { a1: f64, a2: f64 },
    #[error("the band set [{lo_hz}, {hi_hz}] Hz reads output {output}, the system has {outputs}")]
    BandOutput {
        lo_hz: f64,
        hi_hz: f64,
        output: usize,
        outputs: usize,
    },
    /// `sets`: each band set as "[lo, hi] Hz on N points (M channels)".
    #[error(
        "the band plan ({sets}) filters {channels} channels with {pairs} pairs; the GPU kernels \
         take at most {BAND_CHANNELS_MAX} channels and {BAND_PAIRS_MAX} pairs over all band \
         sets (a point counts with its mirror partner); the CPU engine takes any band plan"
    )]
    BandChannels {
        sets: String,
        channels: u32,
        pairs: u32,
    },
}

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
    /// Always 0: the Kahan sums' opaque zero (`kahan1` in shaders/common.wgsl), a value the
    /// kernels' compilers cannot see through.
    pub zero: u32,
    /// Two fields, as in WGSL (where a uniform array would have a 16-byte stride).
    pub pad1: u32,
    pub pad2: u32,
}

/// The track input of a group of runs: one track realization at one speed, step and set of
/// wheelset delays, with one wheel eccentricity (runs that share all five share one). Keep in
/// sync with `TrackInput` in shaders/common.wgsl.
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
    /// Cross-level lines (0: identical rails, or a system without cross-level inputs).
    pub cross_count: u32,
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
    /// First cross-level line in the line arrays.
    pub cross_offset: u32,
    /// The eccentricity's φ_j per wheelset in u32 turns ([`set_eccentricity`]).
    pub ecc_phase: [u32; 4],
    /// Its advance per step Ω V dt in turns, 64-bit fixed point (hi, lo).
    pub ecc_step_hi: u32,
    pub ecc_step_lo: u32,
    /// 1 where the runs' wheels are eccentric, 0 for round wheels (the input as before).
    pub ecc_on: u32,
    /// Ω = 1/R \[rad/m\].
    pub ecc_wavenumber: f32,
    /// Its amplitudes on the centreline and the cross-level inputs \[m\].
    pub ecc_centre_m: f32,
    pub ecc_cross_m: f32,
    /// Two fields of padding, as in WGSL (the struct is a whole number of vec4).
    pub ecc_pad0: u32,
    pub ecc_pad1: u32,
}

/// Sets the wheels' eccentricity of a track input's runs (`None`: round wheels, `ecc_on` 0): the
/// phases φ_j in u32 turns (rounded) and the advance Ω V dt per step in 64-bit fixed-point turns
/// (truncated), formed in f64, so the angle at step n, φ_j + n·δ wrapped exactly, is within a
/// few units of 2^-32 turn of Ω n V dt + φ_j over any run the kernels take (< 2^24 steps).
pub fn set_eccentricity(
    ti: &mut TrackInput,
    ecc: Option<&crate::engine::Eccentricity>,
    speed_mps: f64,
    dt_s: f64,
) {
    let Some(e) = ecc else {
        ti.ecc_on = 0;
        return;
    };
    let (hi, lo) = turns_fixed64(e.wavenumber_rad_m * (speed_mps * dt_s) / TAU);
    ti.ecc_phase = e.phase_rad.map(|p| turns_fixed32(p / TAU));
    ti.ecc_step_hi = hi;
    ti.ecc_step_lo = lo;
    ti.ecc_on = 1;
    ti.ecc_wavenumber = e.wavenumber_rad_m as f32;
    ti.ecc_centre_m = e.centre_m as f32;
    ti.ecc_cross_m = e.cross_m as f32;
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
    /// First vec4 of this run's sums: `n_windows · OUTPUT_BLOCKS · 2` vec4 (sum, compensation).
    pub sums_offset: u32,
    /// First 4×4 block of this run's system in the matrix buffer.
    pub mat_offset: u32,
    /// 1 for a run, 0 for a padding slot.
    pub live: u32,
}

/// A system as 4×4 f32 blocks (column-major, like WGSL's `mat4x4<f32>`), in the order the step
/// kernel expects: Φ − I (state blocks × state blocks), Γ (state blocks × input blocks), C̃
/// (output blocks × state blocks), D̃ (output blocks × input blocks), each row-of-blocks major.
/// The input blocks are [`input_column`]'s.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedSystem {
    /// Blocks of 4 states (`STATE_BLOCKS` in shaders/step.wgsl).
    pub state_blocks: u32,
    /// Blocks of 4 outputs (`OUTPUT_BLOCKS`).
    pub output_blocks: u32,
    /// vec4 blocks of the input w (`INPUT_BLOCKS`).
    pub input_blocks: u32,
    pub blocks: Vec<[f32; 16]>,
}

impl PackedSystem {
    /// The first block of Γ in `blocks` (after Φ − I).
    pub fn gamma_offset(&self) -> usize {
        (self.state_blocks * self.state_blocks) as usize
    }
    /// The first block of C̃ (after Γ).
    pub fn c_offset(&self) -> usize {
        self.gamma_offset() + (self.input_blocks * self.state_blocks) as usize
    }
    /// The first block of D̃ (after C̃).
    pub fn d_offset(&self) -> usize {
        self.c_offset() + (self.output_blocks * self.state_blocks) as usize
    }
}

/// A system's kernel class: what the step kernels' pipelines are built for (their override
/// constants, [`super::loops::dense_constants`] and [`super::loops::fleet_constants`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SystemClass {
    /// Blocks of 4 states (the dense kernel's `STATE_BLOCKS`); in a fleet kernel's class the
    /// modal blocks of 2 states (`MODAL_BLOCKS`, [`pack_modal`]).
    pub state_blocks: u32,
    /// Blocks of 4 outputs (`OUTPUT_BLOCKS`).
    pub output_blocks: u32,
    /// vec4 blocks of the input w (`INPUT_BLOCKS`): 2 for m = 4, 3 for m = 6.
    pub input_blocks: u32,
    /// The outputs themselves (`OUTPUTS`, ≤ 4 · `output_blocks`).
    pub outputs: u32,
    /// vec4 blocks of pair sums per window (`PAIR_BLOCKS`): 0 without the window covariance,
    /// else [`pair_blocks`] of the outputs.
    pub pair_blocks: u32,
    /// The band filters' channels (`BAND_CHANNELS`; 0 without band sets,
    /// [`super::band::BandChannels`]).
    pub band_channels: u32,
    /// Pairs of band channels of one set, over all sets (`BAND_PAIRS`).
    pub band_pairs: u32,
}

impl SystemClass {
    /// The class with the window covariance's pair sums (`covariance`) or without.
    pub fn with_pairs(self, covariance: bool) -> Self {
        Self {
            pair_blocks: if covariance {
                pair_blocks(self.outputs)
            } else {
                0
            },
            ..self
        }
    }

    /// The class with `band_channels` band channels and `band_pairs` pairs of them.
    pub fn with_bands(self, band_channels: u32, band_pairs: u32) -> Self {
        Self {
            band_channels,
            band_pairs,
            ..self
        }
    }

    /// vec4 blocks of the band channels' sums per window (`BAND_CHANNEL_BLOCKS`).
    pub fn band_channel_blocks(self) -> u32 {
        self.band_channels.div_ceil(4)
    }

    /// vec4 blocks of the band pairs' sums per window (`BAND_PAIR_BLOCKS`).
    pub fn band_pair_blocks(self) -> u32 {
        self.band_pairs.div_ceil(4)
    }

    /// 4×4 units of band coefficients after the system's own (one per channel, then the pair
    /// table, 16 pairs a unit).
    pub fn band_units(self) -> u32 {
        self.band_channels + self.band_pair_blocks().div_ceil(4)
    }

    /// vec4 of the sums buffer per window: a (sum, compensation) pair of vec4 per output block
    /// and per pair block, then per band channel block and per band pair block.
    pub fn window_vec4s(self) -> u32 {
        2 * (self.output_blocks
            + self.pair_blocks
            + self.band_channel_blocks()
            + self.band_pair_blocks())
    }
}

/// The pairs (i, j), i < j < `np`, whose sums of (y_i − y_j)² the kernels accumulate for the
/// window covariance: np(np − 1)/2, in packed order ((0,1), (0,2) … (1,2) …).
pub fn pair_count(np: u32) -> u32 {
    np * np.saturating_sub(1) / 2
}

/// vec4 blocks that hold the pair sums of `np` outputs.
pub fn pair_blocks(np: u32) -> u32 {
    pair_count(np).div_ceil(4)
}

/// The column of w = [u; u̇] (2m entries) that entry `k` of the kernels' INPUT_BLOCKS·4 input
/// entries holds, if any: block 0 is η_1..η_4, block 1 η̇_1..η̇_4, block 2 (m = 6) h_1, h_2, ḣ_1,
/// ḣ_2.
pub fn input_column(m: usize, k: usize) -> Option<usize> {
    match (k / 4, k % 4) {
        (0, j) => Some(j),
        (1, j) => Some(m + j),
        (2, j) if m == 6 => Some(if j < 2 { 4 + j } else { m + 2 + j }),
        _ => None,
    }
}

/// The class a system needs, or why the GPU kernels cannot take it.
pub fn system_class(sys: &DiscreteSystem) -> Result<SystemClass, KernelLimit> {
    shape_class(sys.n_states(), sys.n_inputs(), sys.n_outputs())
}

/// The class of a system of `n` states, `m` track inputs and `p` outputs, or why the GPU
/// kernels cannot take it.
pub fn shape_class(n: usize, m: usize, p: usize) -> Result<SystemClass, KernelLimit> {
    check_shape(n, m, p)?;
    Ok(SystemClass {
        state_blocks: n.div_ceil(4) as u32,
        output_blocks: p.div_ceil(4) as u32,
        input_blocks: if m == 6 { 3 } else { 2 },
        outputs: p as u32,
        pair_blocks: 0,
        band_channels: 0,
        band_pairs: 0,
    })
}

/// Whether the kernels take a system of `n` states, `m` track inputs and `p` outputs; the
/// error says which limit it passes.
pub fn check_shape(n: usize, m: usize, p: usize) -> Result<(), KernelLimit> {
    if !INPUT_COUNTS.contains(&m) {
        return Err(KernelLimit::Inputs(m));
    }
    if n == 0 || n > 4 * STATE_BLOCKS_MAX {
        return Err(KernelLimit::States(n));
    }
    if p == 0 || p > 4 * OUTPUT_BLOCKS_MAX {
        return Err(KernelLimit::Outputs(p));
    }
    Ok(())
}

/// The mirror pairs whose half-sums and half-differences the kernels output in place of the
/// points themselves: the system's own ([`DiscreteSystem::mirror`]) with the window covariance,
/// none without it (the mean squares of the points then come straight from the kernels).
pub fn output_pairs(sys: &DiscreteSystem, covariance: bool) -> &[(usize, usize)] {
    let p = sys.n_outputs();
    if covariance && sys.mirror.iter().all(|&(l, r)| l < p && r < p && l != r) {
        &sys.mirror
    } else {
        &[]
    }
}

/// The rows of an output matrix (C̃ or D̃, or the modal Ĉ) for the outputs the kernels
/// accumulate, y' = T y: for every mirror pair (l, r) row l becomes (row l + row r)/2 and row
/// r (row l − row r)/2, formed in f64 before the f32 rounding, so a left-minus-right
/// difference is computed from its own coefficients rather than as the small difference of two
/// rounded outputs. The other rows are unchanged.
pub fn output_rows(m: &DMatrix<f64>, pairs: &[(usize, usize)]) -> DMatrix<f64> {
    let mut out = m.clone();
    for &(l, r) in pairs {
        for k in 0..m.ncols() {
            let (a, b) = (m[(l, k)], m[(r, k)]);
            out[(l, k)] = 0.5 * (a + b);
            out[(r, k)] = 0.5 * (a - b);
        }
    }
    out
}

/// The packed window covariance of the points (`engine::pairs` order) from that of the
/// kernels' outputs y' = T y ([`output_rows`]): y_l = y'_l + y'_r and y_r = y'_l − y'_r for
/// every mirror pair, so `E[y_i y_j]` is a sum of at most four entries of the outputs'
/// covariance, in f64. Each point's one or two terms ± y'_a are found once per system.
pub struct PointsBasis {
    p: usize,
    /// Per point: (output, coefficient), one or two.
    terms: Vec<[(usize, f64); 2]>,
}

impl PointsBasis {
    pub fn new(p: usize, pairs: &[(usize, usize)]) -> Self {
        let mut terms: Vec<[(usize, f64); 2]> = (0..p).map(|i| [(i, 1.0), (i, 0.0)]).collect();
        for &(l, r) in pairs {
            terms[l] = [(l, 1.0), (r, 1.0)];
            terms[r] = [(l, 1.0), (r, -1.0)];
        }
        Self { p, terms }
    }

    /// Point `i` as kernel outputs: (output, coefficient), one or two terms.
    pub fn terms(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.terms[i].iter().copied().filter(|&(_, c)| c != 0.0)
    }

    /// The points' packed covariance from the outputs'.
    pub fn covariance(&self, cov: &[f64]) -> Vec<f64> {
        let p = self.p;
        let at = |a: usize, b: usize| cov[crate::engine::pair_index(p, a.min(b), a.max(b))];
        crate::engine::pairs(p)
            .map(|(i, j)| {
                let mut v = 0.0;
                for &(a, ca) in &self.terms[i] {
                    for &(b, cb) in &self.terms[j] {
                        if ca != 0.0 && cb != 0.0 {
                            v += ca * cb * at(a, b);
                        }
                    }
                }
                v
            })
            .collect()
    }
}

/// Packs a system into f32 blocks (Φ − I is formed in f64 before rounding), its outputs those
/// of `pairs` ([`output_rows`]).
pub fn pack_system(
    sys: &DiscreteSystem,
    pairs: &[(usize, usize)],
) -> Result<PackedSystem, KernelLimit> {
    let SystemClass {
        state_blocks: nb,
        output_blocks: pb,
        input_blocks: nw,
        ..
    } = system_class(sys)?;
    let n = sys.n_states();
    let m = sys.n_inputs();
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
    let col = |k: usize| input_column(m, k).unwrap_or(usize::MAX);
    let gam = |i: usize, k: usize| match col(k) {
        usize::MAX => 0.0,
        j => sys.gamma[(i, j)],
    };
    let (cm, dm) = (output_rows(&sys.c, pairs), output_rows(&sys.d, pairs));
    let c = |i: usize, j: usize| cm[(i, j)];
    let d = |i: usize, k: usize| match col(k) {
        usize::MAX => 0.0,
        j => dm[(i, j)],
    };
    let (p, m2) = (sys.n_outputs(), 4 * nw as usize);
    let (nbu, pbu, nwu) = (nb as usize, pb as usize, nw as usize);
    let mut blocks = Vec::new();
    for bi in 0..nbu {
        for bj in 0..nbu {
            blocks.push(block(&phi_m, n, n, bi, bj));
        }
    }
    for bi in 0..nbu {
        for bj in 0..nwu {
            blocks.push(block(&gam, n, m2, bi, bj));
        }
    }
    for bi in 0..pbu {
        for bj in 0..nbu {
            blocks.push(block(&c, p, n, bi, bj));
        }
    }
    for bi in 0..pbu {
        for bj in 0..nwu {
            blocks.push(block(&d, p, m2, bi, bj));
        }
    }
    Ok(PackedSystem {
        state_blocks: nb,
        output_blocks: pb,
        input_blocks: nw,
        blocks,
    })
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

/// Packs the centreline input of a run: its track at its speed, step and delays.
pub fn pack_track_input(
    track: &Realization,
    speed_mps: f64,
    dt_s: f64,
    delays_m: [f64; 4],
) -> PackedTrackInput {
    pack_track_input_with(track, speed_mps, dt_s, delays_m, false)
}

/// A run's [`TrackInput`] without its lines (`line_offset` 0, `cross_offset` = `line_count`):
/// what sizing a batch needs (the line count, the node spacing and delays that size the node
/// ring), at the cost of a pass over the wavenumbers instead of packing every line.
pub fn track_input_params(
    track: &Realization,
    speed_mps: f64,
    dt_s: f64,
    delays_m: [f64; 4],
    cross: bool,
) -> TrackInput {
    let step_m = speed_mps * dt_s;
    let cross_lines = track.cross_level.as_ref().filter(|_| cross);
    let fastest = |w: &[f64]| w.iter().fold(0.0f64, |a, w| a.max(w.abs()));
    let omega_max =
        fastest(&track.omega_rad_m).max(cross_lines.map_or(0.0, |h| fastest(&h.omega_rad_m)));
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
    let line_count = track.omega_rad_m.len() as u32;
    TrackInput {
        delay_steps,
        delay_frac,
        line_offset: 0,
        line_count,
        node_g: g,
        cross_count: cross_lines.map_or(0, |h| h.omega_rad_m.len() as u32),
        delay_min: *delay_steps.iter().min().unwrap_or(&0),
        delay_max: *delay_steps.iter().max().unwrap_or(&0),
        speed_mps: speed_mps as f32,
        step_m: step_m as f32,
        inv_g: 1.0 / g as f32,
        inv_node_m: (1.0 / node_m) as f32,
        ramp_m: track.ramp_m as f32,
        cross_offset: line_count,
        ..TrackInput::default()
    }
}

/// Packs the input of a run; with `cross` and a track whose rails differ, its cross-level lines
/// follow the centreline lines (`cross_offset` = `line_offset` + `line_count` once placed), and
/// the nodes hold both processes at one spacing, chosen for the fastest line of either.
pub fn pack_track_input_with(
    track: &Realization,
    speed_mps: f64,
    dt_s: f64,
    delays_m: [f64; 4],
    cross: bool,
) -> PackedTrackInput {
    let params = track_input_params(track, speed_mps, dt_s, delays_m, cross);
    let n = (params.line_count + params.cross_count) as usize;
    let mut phase = vec![[0u32; 4]; n];
    let mut amp = vec![[0f32; 4]; n];
    let node_m = params.node_g as f64 * speed_mps * dt_s;
    write_lines(track, node_m, cross, &mut phase, &mut amp);
    PackedTrackInput { params, phase, amp }
}

/// Writes a track input's lines into `phase` and `amp` (each `line_count + cross_count` long,
/// as [`track_input_params`] counts them): the centreline's, then with `cross` the
/// cross-level's, for nodes `node_m` = G V dt apart. The batch plan writes every input's lines
/// straight into its place in the batch's arrays this way, in parallel.
pub fn write_lines(
    track: &Realization,
    node_m: f64,
    cross: bool,
    phase: &mut [[u32; 4]],
    amp: &mut [[f32; 4]],
) {
    let cross_lines = track.cross_level.as_ref().filter(|_| cross);
    let centre = (&track.omega_rad_m, &track.phase_rad, &track.amp_m);
    let lines = std::iter::once(centre)
        .chain(cross_lines.map(|h| (&h.omega_rad_m, &h.phase_rad, &h.amp_m)))
        .flat_map(|(omega, ph, u)| omega.iter().zip(ph).zip(u));
    for ((((&w, &ph), &u), p), a) in lines.zip(phase.iter_mut()).zip(amp.iter_mut()) {
        let (hi, lo) = turns_fixed64(w * node_m / TAU);
        let wd = w * node_m;
        // The rotation per node: cos δ − 1 (as 2 sin²(δ/2), without cancellation), sin δ.
        let cm1 = (-2.0 * (0.5 * wd).sin().powi(2)) as f32;
        *p = [turns_fixed32(ph / TAU), hi, lo, cm1.to_bits()];
        *a = [
            u as f32,
            (u * wd) as f32,
            (u * wd * wd) as f32,
            wd.sin() as f32,
        ];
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

/// Steps a job integrates: samples 0..eval_end (y at the last one is the last one summed).
pub fn job_steps(job: &RunJob) -> usize {
    job.grid.eval_start + job.grid.n_windows * job.grid.window_steps
}

/// Modal blocks (2 states each) of the largest system (`MODAL_BLOCKS` ≤ 20 in shaders/fleet.wgsl).
pub const MODAL_BLOCKS_MAX: u32 = 20;
/// Invocations per workgroup of the fleet kernel at least (a multiple of the largest subgroup).
pub const FLEET_WORKGROUP: u32 = 64;
/// The longest chunk on an adapter without a loop budget (hardware GPUs), what its node ring is
/// sized for; each chunk is paced within it to ~50 ms of device time ([`super::pacing`]), so a
/// dispatch stays far below any watchdog and a cancellation is prompt. At the estimated
/// 2.5–5e9 system-steps/s a full batch of 65,536 runs takes ~2,000–4,000 steps in 50 ms; the
/// headroom lets a small batch amortise its launches and waits (~20–100 µs a chunk) over more
/// steps. The ring then holds ~(8,192 + D_max − D_min)/G nodes of 32 B a track input.
pub const HARDWARE_MAX_CHUNK_STEPS: u32 = 8192;

/// Lanes per run of the fleet kernel on an adapter whose subgroups are at least `min_subgroup`
/// wide: 8 (so 20 modal blocks take 3 per lane and 16 outputs two per lane), or the subgroup when
/// it is narrower (WebGPU guarantees ≥ 4). A power of two that divides every subgroup size the
/// adapter may use.
pub fn fleet_lanes(min_subgroup: u32) -> u32 {
    let s = min_subgroup.clamp(4, 8);
    1 << (31 - s.leading_zeros())
}

/// Lanes per run of the fleet kernel when `requested` are asked for on an adapter whose
/// subgroups are at least `min_subgroup` wide: the power of two at or below `requested` in
/// 4..=16, at most the subgroup (which must hold a whole run).
pub fn fleet_lanes_up_to(requested: u32, min_subgroup: u32) -> u32 {
    let pow2 = |v: u32| 1 << (31 - v.clamp(4, 16).leading_zeros());
    pow2(requested).min(pow2(min_subgroup))
}

/// Packs a system's modal form ([`super::modal`]) for shaders/fleet.wgsl, as 4×4 f32 units of the
/// system buffer (vec4 in groups of four; the layout is in the shader's header). Returns the
/// class (with `state_blocks` the number of modal blocks) and the units.
pub fn pack_modal(
    form: &super::modal::ModalForm,
    sys: &DiscreteSystem,
    pairs: &[(usize, usize)],
) -> Result<(SystemClass, Vec<[f32; 16]>), KernelLimit> {
    let dense = system_class(sys)?;
    let (pb, nw) = (dense.output_blocks, dense.input_blocks);
    let nblk = form.blocks.len() as u32;
    if nblk > MODAL_BLOCKS_MAX {
        return Err(KernelLimit::ModalBlocks(nblk));
    }
    let m = sys.n_inputs();
    let p = sys.n_outputs();
    let ns = 2 * nblk as usize;
    let g = |row: usize, k: usize| match input_column(m, k) {
        Some(j) if row < ns => form.g[(row, j)] as f32,
        _ => 0.0,
    };
    let (cm, dm) = (output_rows(&form.c, pairs), output_rows(&sys.d, pairs));
    let c = |q: usize, s: usize| {
        if q < p && s < ns {
            cm[(q, s)] as f32
        } else {
            0.0
        }
    };
    let d = |q: usize, k: usize| match input_column(m, k) {
        Some(j) if q < p => dm[(q, j)] as f32,
        _ => 0.0,
    };
    let mut v: Vec<[f32; 4]> = Vec::new();
    for (b, blk) in form.blocks.iter().enumerate() {
        v.push(blk.map(|x| x as f32));
        for r in 0..2 {
            for i in 0..nw as usize {
                v.push(std::array::from_fn(|e| g(2 * b + r, 4 * i + e)));
            }
        }
        for j in 0..2 * pb as usize {
            let (q0, q1, s0, s1) = (2 * j, 2 * j + 1, 2 * b, 2 * b + 1);
            v.push([c(q0, s0), c(q1, s0), c(q0, s1), c(q1, s1)]);
        }
    }
    for q in 0..4 * pb as usize {
        for i in 0..nw as usize {
            v.push(std::array::from_fn(|e| d(q, 4 * i + e)));
        }
    }
    while !v.len().is_multiple_of(4) {
        v.push([0.0; 4]);
    }
    let units = v
        .chunks(4)
        .map(|u| std::array::from_fn(|i| u[i / 4][i % 4]))
        .collect();
    Ok((
        SystemClass {
            state_blocks: nblk,
            ..dense
        },
        units,
    ))
}

#[cfg(test)]
mod tests {
    use super::super::loops::*;
    use super::*;

    /// The 20-DOF model with the cross-level, as the dense kernel classes it: 40 states, 14
    /// outputs, m = 6.
    fn dof20() -> SystemClass {
        shape_class(40, 6, 14).unwrap()
    }

    /// The chunks docs/engines.md (GPU engine, sizing and band filters) and the doc comments of
    /// [`steps_per_dispatch`] and [`fleet_steps_per_dispatch`] quote; the built-in band set is 8
    /// channels and their 28 pairs.
    #[test]
    fn loop_budget_chunks_are_the_documented_ones() {
        let cov = dof20().with_pairs(true);
        for wg in [16, 64] {
            assert_eq!(steps_per_dispatch(dof20(), wg), 269);
            assert_eq!(steps_per_dispatch(cov, wg), 146);
            assert_eq!(steps_per_dispatch(cov.with_bands(8, 28), wg), 122);
        }
        // The fleet kernel's class has the 20 modal blocks of 2 states.
        let modal = |c: SystemClass| SystemClass {
            state_blocks: 20,
            ..c
        };
        assert_eq!(fleet_steps_per_dispatch(modal(dof20()), 8), 463);
        assert_eq!(fleet_steps_per_dispatch(modal(cov), 8), 388);
        assert_eq!(
            fleet_steps_per_dispatch(modal(cov.with_bands(8, 28)), 8),
            321
        );
    }
}
