//! The kernels' override constants, as each pipeline is built with them, and the loop
//! iterations they cost: how many steps one dispatch may take under llvmpipe's loop budget
//! ([`LOOP_BUDGET`]; docs/engines.md says how loops are counted). Sizes follow the system's
//! class ([`SystemClass`], [`super::layout`]).

use super::layout::{pair_count, SystemClass, LOOP_BUDGET, OUTPUT_BLOCKS_MAX, SYSTEM_MAT_MAX};

/// Loop iterations one step of the dense step kernel costs at most under llvmpipe's budget,
/// counting every loop as rolled (trip count + 2 per entry; docs/engines.md): the step loop
/// itself, the 4 wheelsets and the 2 cross-level ones, the output blocks' rows of state blocks,
/// the pair blocks of 4, the window's stores (counted every step), the Γ loop over the state
/// blocks' rows, and the state blocks' columns of state blocks; with band filters the band
/// channels, the blocks of the channels' and the band pairs' sums (the pairs 4 a block) and their
/// stores ([`band_step_iterations`]).
pub fn step_iterations(c: SystemClass) -> u32 {
    let SystemClass {
        state_blocks: nb,
        output_blocks: pb,
        pair_blocks: qb,
        ..
    } = c;
    band_step_iterations(c)
        + 1
        + (4 + 2)
        + (2 + 2)
        + (pb + 2)
        + pb * (nb + 2)
        + (qb + 2)
        + qb * (4 + 2)
        + (pb + 2)
        + (qb + 2)
        + (nb + 2)
        + (nb + 2)
        + nb * (nb + 2)
}

/// The band filters' share of [`step_iterations`] (0 without band sets: the pipeline's
/// `BAND_CHANNELS` = 0 removes their loops): the channels, the channel and pair blocks of 4,
/// their stores.
pub fn band_step_iterations(c: SystemClass) -> u32 {
    if c.band_channels == 0 {
        return 0;
    }
    let (zb, zqb) = (c.band_channel_blocks(), c.band_pair_blocks());
    (c.band_channels + 2) + (zb + 2) + (zqb + 2) + zqb * (4 + 2) + (zb + 2) + (zqb + 2)
}

/// Loop iterations of one dispatch outside the step loop, counted as rolled: the matrix copy
/// (the largest system's blocks and this class's band units over `wg`), the state load and
/// store, the sums' load and store, the band states' and band sums' loads and stores, the
/// sentinel, plus slack.
pub fn setup_iterations(c: SystemClass, wg: u32) -> u32 {
    let band = if c.band_channels == 0 {
        0
    } else {
        2 * (c.band_channels + 2)
            + 2 * (c.band_channel_blocks() + 2)
            + 2 * (c.band_pair_blocks() + 2)
    };
    (SYSTEM_MAT_MAX + c.band_units()).div_ceil(wg.max(1))
        + band
        + 2
        + 2 * (c.state_blocks + 2)
        + 2 * (c.output_blocks + 2)
        + 2 * (c.pair_blocks + 2)
        + (2 + 2)
        + 16
}

/// Steps per dispatch of the dense kernel under llvmpipe's loop budget for systems of class `c`
/// in workgroups of `wg`: the budget, less the set-up, over the per-step bound, with a 10 %
/// margin (269 steps for 40 states, 14 outputs and m = 6 without the covariance, 146 with it;
/// llvmpipe actually unrolls the inner loops, so a chunk uses a fraction of its budget).
pub fn steps_per_dispatch(c: SystemClass, wg: u32) -> u32 {
    let usable = LOOP_BUDGET.saturating_sub(setup_iterations(c, wg)) as u64 * 9 / 10;
    (usable / step_iterations(c) as u64).max(1) as u32
}

/// Loop iterations one step of the fleet kernel costs at most under llvmpipe's budget, every
/// loop counted as rolled (trip count + 2 per entry): the step loop, the owned channels, the
/// broadcast of 2·`INPUT_BLOCKS` entries, per output pair (⌈`OUTPUTS` / 2⌉) the blocks, the
/// owned channels' D̃ columns and the butterfly (log₂ `LANES`), the Kahan loops over the owned
/// output pairs and pairs, the window's stores (counted every step) and the block update; with
/// band filters their loops ([`fleet_band_step_iterations`]).
pub fn fleet_step_iterations(c: SystemClass, lanes: u32) -> u32 {
    fleet_band_step_iterations(c, lanes) + fleet_step_iterations_without_bands(c, lanes)
}

/// The band filters' share of [`fleet_step_iterations`] (0 without band sets): the owned
/// channels' filters, the broadcast of the `BAND_CHANNELS` filtered samples, the Kahan loops
/// over the owned channels and pairs and their stores.
pub fn fleet_band_step_iterations(c: SystemClass, lanes: u32) -> u32 {
    if c.band_channels == 0 {
        return 0;
    }
    let (kz, kzp) = (
        c.band_channels.div_ceil(lanes) + 2,
        c.band_pairs.div_ceil(lanes) + 2,
    );
    kz + (c.band_channels + 2) + 2 * kz + 2 * kzp
}

fn fleet_step_iterations_without_bands(c: SystemClass, lanes: u32) -> u32 {
    let kb = c.state_blocks.div_ceil(lanes);
    let log = lanes.trailing_zeros();
    let pairs = c.outputs.div_ceil(2);
    let ko = fleet_output_pairs_per_lane(c, lanes) + 2;
    let kc = (2 * c.input_blocks).div_ceil(lanes) + 2;
    let kp = fleet_pairs_per_lane(c, lanes) + 2;
    1 + kc
        + (2 * c.input_blocks + 2)
        + (pairs + 2)
        + pairs * ((kb + 2) + kc + (log + 2))
        + 2 * ko
        + 2 * kp
        + (kb + 2)
}

/// The override constants of shaders/fleet.wgsl for systems of class `c` (`state_blocks` modal
/// blocks) at `lanes` lanes per run and `wg` invocations per workgroup: what the pipeline is
/// built with (and what the SPIR-V counts in tests/it/gpu_shaders.rs compile).
pub fn fleet_constants(c: SystemClass, lanes: u32, wg: u32) -> [(&'static str, f64); 17] {
    [
        ("MODAL_BLOCKS", c.state_blocks as f64),
        ("OUTPUT_BLOCKS", c.output_blocks as f64),
        ("INPUT_BLOCKS", c.input_blocks as f64),
        ("LANES", lanes as f64),
        ("BLOCKS_PER_LANE", c.state_blocks.div_ceil(lanes) as f64),
        (
            "OUTPUT_PAIRS_PER_LANE",
            fleet_output_pairs_per_lane(c, lanes) as f64,
        ),
        (
            "INPUT_CHANNELS_PER_LANE",
            (2 * c.input_blocks).div_ceil(lanes) as f64,
        ),
        ("OUTPUTS", c.outputs as f64),
        ("PAIR_BLOCKS", c.pair_blocks as f64),
        ("PAIRS_PER_LANE", fleet_pairs_per_lane(c, lanes) as f64),
        ("WORKGROUP_SIZE", wg as f64),
        ("BAND_CHANNELS", c.band_channels as f64),
        ("BAND_CHANNEL_BLOCKS", c.band_channel_blocks() as f64),
        ("BAND_PAIRS", c.band_pairs as f64),
        ("BAND_PAIR_BLOCKS", c.band_pair_blocks() as f64),
        (
            "BAND_CHANNELS_PER_LANE",
            c.band_channels.div_ceil(lanes) as f64,
        ),
        ("BAND_PAIRS_PER_LANE", c.band_pairs.div_ceil(lanes) as f64),
    ]
}

/// The override constants of shaders/step.wgsl for systems of class `c` in workgroups of `wg`
/// runs: what the dense pipeline is built with (and what tests/it/gpu_shaders.rs compiles).
pub fn dense_constants(c: SystemClass, wg: u32) -> [(&'static str, f64); 9] {
    [
        ("STATE_BLOCKS", c.state_blocks as f64),
        ("OUTPUT_BLOCKS", c.output_blocks as f64),
        ("INPUT_BLOCKS", c.input_blocks as f64),
        ("OUTPUTS", c.outputs as f64),
        ("PAIR_BLOCKS", c.pair_blocks as f64),
        ("BAND_CHANNELS", c.band_channels as f64),
        ("BAND_CHANNEL_BLOCKS", c.band_channel_blocks() as f64),
        ("BAND_PAIR_BLOCKS", c.band_pair_blocks() as f64),
        ("WORKGROUP_SIZE", wg as f64),
    ]
}

/// Output pairs (2j, 2j + 1) of the padded outputs each lane of the fleet kernel owns
/// (`OUTPUT_PAIRS_PER_LANE`): ⌈2·`output_blocks` / L⌉, lane ℓ those with j ≡ ℓ mod L.
pub fn fleet_output_pairs_per_lane(c: SystemClass, lanes: u32) -> u32 {
    (2 * c.output_blocks).div_ceil(lanes)
}

/// Pairs of outputs each lane of the fleet kernel owns (`PAIRS_PER_LANE`): ⌈p(p − 1)/2 / L⌉ for
/// p outputs and L lanes, 0 without the covariance.
pub fn fleet_pairs_per_lane(c: SystemClass, lanes: u32) -> u32 {
    if c.pair_blocks == 0 {
        0
    } else {
        pair_count(c.outputs).div_ceil(lanes)
    }
}

/// Loop iterations of one fleet dispatch outside the step loop, counted as rolled: the
/// coefficient and state loads, the owned channels' D̃ columns, the owned pairs' indices, the
/// sums, the sentinel, the stores, plus slack.
pub fn fleet_setup_iterations(c: SystemClass, lanes: u32) -> u32 {
    let kb = c.state_blocks.div_ceil(lanes);
    let ko = fleet_output_pairs_per_lane(c, lanes) + 2;
    let kc = (2 * c.input_blocks).div_ceil(lanes) + 2;
    let kp = fleet_pairs_per_lane(c, lanes);
    // The owned channels' coefficients (3 vec4) and states, the owned pairs' table entries,
    // their sums' loads and stores, the states' store.
    let (kz, kzp) = (
        c.band_channels.div_ceil(lanes),
        c.band_pairs.div_ceil(lanes),
    );
    let band = if c.band_channels == 0 {
        0
    } else {
        (kz + 2) * (3 + 2) + (kzp + 2) + 2 * (kz + kzp + 4) + (kz + 2)
    };
    band + (kb + 2)
        + kb * ((c.input_blocks + 2) + (2 * c.output_blocks + 2))
        + kc * (c.outputs.div_ceil(2) + 2)
        + (kp + 2) * (4 * OUTPUT_BLOCKS_MAX as u32 + 2)
        + 2 * (ko + kp + 4)
        + 4
        + (kb + 2)
        + 4
        + 16
}

/// Steps per dispatch of the fleet kernel under llvmpipe's loop budget (10 % margin): 463 for
/// 40 states, 14 outputs, m = 6 and L = 8 without the covariance, 388 with it.
pub fn fleet_steps_per_dispatch(c: SystemClass, lanes: u32) -> u32 {
    let usable = LOOP_BUDGET.saturating_sub(fleet_setup_iterations(c, lanes)) as u64 * 9 / 10;
    (usable / fleet_step_iterations(c, lanes) as u64).max(1) as u32
}
