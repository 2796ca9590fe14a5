// The modal kernel, cluster-cooperative: LANES consecutive lanes of a subgroup integrate one run
// in its system's real modal form, each lane holding BLOCKS_PER_LANE of the run's 2×2 modal
// blocks with their coefficients in registers for the whole dispatch:
//   z_{n+1} = z_n + (Λ − I) z_n + Ĝ w_n,   y_n = Ĉ z_n + D̃ w_n.
// Every run may have its own system (a fleet: each vehicle × configuration its own Φ): a lane
// loads its run's coefficients once per dispatch, so a workgroup of runs of
// WORKGROUP_SIZE / LANES different systems costs what one of a shared system costs.
//
// Per step: the lanes that own an input channel (c ≡ lane mod LANES; 4 channels, or 6 with the
// cross-level) interpolate it (shaders/input.wgsl) and the cluster broadcasts the 2m entries of
// w with subgroupShuffle; each lane forms its blocks' share of y = Ĉ z plus its channels' share
// of D̃ w (the two columns of D̃ its channel drives, so no lane picks out an output), the
// cluster sums it with a subgroupShuffleXor butterfly (every lane gets the same bits), so every
// lane ends with all of y. Lane ℓ owns the output pairs (2j, 2j + 1) with j ≡ ℓ mod LANES and
// keeps their Kahan sums of y²: an owned pair is read from y by its index, so the pair loop
// selects nothing, and more output pairs than lanes only add owned pairs. For the window covariance
// the cluster shares out the pairs (i, j), i < j < OUTPUTS (pair k to lane k mod LANES), each
// lane keeping the Kahan sums of (y_i − y_j)² of its pairs; the host forms E[y_i y_j] from them
// in f64 (shaders/step.wgsl says why). Finally each lane advances its blocks. LANES is the same
// on every adapter that has a subgroup of at least 8 (src/gpu/layout.rs `fleet_lanes`), so a
// run's arithmetic does not depend on the adapter's subgroup size.
//
// Layout assumption: a subgroup is a run of consecutive local invocations, aligned to LANES
// (true of every Vulkan implementation for a one-dimensional workgroup, but not promised by the
// spec); the kernel checks it once per dispatch and flags a violation in `status.y` (bit 16),
// which the host reports instead of returning wrong numbers.
//
// Coefficients (src/gpu/layout.rs `pack_modal`), in vec4 from `mat_offset · 4`: per block b,
// BS = 1 + 2·INPUT_BLOCKS + 2·OUTPUT_BLOCKS vec4: (Λ_b − I) as (b00, b01, b10, b11); Ĝ row 2b
// (INPUT_BLOCKS vec4); Ĝ row 2b+1; Ĉ as (C[2j][2b], C[2j+1][2b], C[2j][2b+1], C[2j+1][2b+1])
// for j < 2·OUTPUT_BLOCKS. After MODAL_BLOCKS blocks, D̃ rows q < 4·OUTPUT_BLOCKS, INPUT_BLOCKS
// vec4 each. Channel c's two inputs (its sample's v.x and v.y, below) are the entries c and
// 4 + c of w for c < 4, 8 + (c − 4) and 10 + (c − 4) for the cross-level channels c = 4, 5.
//
// Sums (per run and window, 2·(OUTPUT_BLOCKS + PAIR_BLOCKS) vec4, as in shaders/step.wgsl): per
// output block the Kahan sums of y² and their compensations, then per pair block those of
// (y_i − y_j)².
//
// The step loop runs over the whole dispatch in every lane (subgroup operations need the whole
// subgroup); a run that has ended, or a padding slot, computes but does not store. Loops have
// constant trip counts (override constants) except the step loop; the host sizes a dispatch for
// llvmpipe's loop budget where that applies (`layout::fleet_steps_per_dispatch`) and a sentinel
// catches a cut-short loop, as in shaders/step.wgsl.
//
// Band filters (BAND_CHANNELS > 0; shaders/step.wgsl says what they keep): the band channels are
// shared out like the outputs (channel c to lane c mod LANES, its unit's coefficients and its
// four states in that lane's registers, the states in `band_state` between dispatches); every
// lane holds all of y after the butterfly, so an owner filters its channels from it at every
// step while the run is active, the cluster broadcasts the BAND_CHANNELS filtered samples with
// subgroupShuffle, and the band pairs are shared out like the pairs (pair k to lane k mod
// LANES), each lane keeping the Kahan sums of its channels' z² and its pairs' (z_i − z_j)². The
// band units follow the D̃ rows at the next multiple of 4 vec4 (src/gpu/schedule.rs appends them
// to the packed units): per channel 4 vec4, then the pair table. The band arithmetic per channel
// is the dense kernel's (`band_step`), so the f32 mirror of the dense kernel
// (src/gpu/mirror.rs) is its reference too.
//
// `Dispatch`, `TrackInput` and `Run` come from shaders/common.wgsl, `wheel_input` from
// shaders/input.wgsl and `band_step` from shaders/band.wgsl. Keep the bindings in sync with
// `Shader::Fleet` in src/gpu/shaders.rs.

// The class's override constants (src/gpu/layout.rs `fleet_constants`), set per pipeline.
// Modal blocks (states padded to 2·MODAL_BLOCKS), output blocks (outputs padded to
// 4·OUTPUT_BLOCKS), input blocks.
override MODAL_BLOCKS: u32 = 20u;
override OUTPUT_BLOCKS: u32 = 2u;
override INPUT_BLOCKS: u32 = 2u;
// Lanes per run, blocks per lane (⌈MODAL_BLOCKS / LANES⌉), invocations per workgroup (a
// multiple of the adapter's largest subgroup).
override LANES: u32 = 8u;
override BLOCKS_PER_LANE: u32 = 3u;
override WORKGROUP_SIZE: u32 = 64u;
// Owned output pairs per lane (⌈2·OUTPUT_BLOCKS / LANES⌉) and owned input channels per lane
// (⌈2·INPUT_BLOCKS / LANES⌉).
override OUTPUT_PAIRS_PER_LANE: u32 = 1u;
override INPUT_CHANNELS_PER_LANE: u32 = 1u;
// The outputs themselves (≤ 4·OUTPUT_BLOCKS), the pair blocks per window (0: no covariance) and
// the pairs each lane owns (⌈OUTPUTS(OUTPUTS − 1)/2 / LANES⌉, 0 without covariance).
override OUTPUTS: u32 = 8u;
override PAIR_BLOCKS: u32 = 0u;
override PAIRS_PER_LANE: u32 = 0u;
// Band channels (0: no band sets), their sum blocks ⌈BAND_CHANNELS / 4⌉, the band pairs and
// their blocks ⌈BAND_PAIRS / 4⌉, and the channels and band pairs each lane owns
// (⌈BAND_CHANNELS / LANES⌉, ⌈BAND_PAIRS / LANES⌉).
override BAND_CHANNELS: u32 = 0u;
override BAND_CHANNEL_BLOCKS: u32 = 0u;
override BAND_PAIRS: u32 = 0u;
override BAND_PAIR_BLOCKS: u32 = 0u;
override BAND_CHANNELS_PER_LANE: u32 = 0u;
override BAND_PAIRS_PER_LANE: u32 = 0u;

// Register array bounds: LANES ≥ 4 (WebGPU's smallest subgroup), MODAL_BLOCKS ≤ 20,
// outputs ≤ 16, m ≤ 6.
const BLOCKS_PER_LANE_MAX: u32 = 5u;
const OUTPUT_PAIRS_PER_LANE_MAX: u32 = 2u;
const INPUT_CHANNELS_PER_LANE_MAX: u32 = 2u;
const PAIRS_PER_LANE_MAX: u32 = 30u;
const OUTPUTS_MAX: u32 = 16u;
// State vec4 per slot, as in shaders/step.wgsl (layout::STATE_BLOCKS_MAX).
const STATE_BLOCKS_MAX: u32 = 10u;
// Band channels (band::BAND_CHANNELS_MAX: band_state vec4 per slot) and the owned channels and
// band pairs at LANES = 4 (BAND_CHANNELS_MAX / 4, band::BAND_PAIRS_MAX / 4).
const BAND_CHANNELS_MAX: u32 = 16u;
const BAND_CHANNELS_PER_LANE_MAX: u32 = 4u;
const BAND_PAIRS_PER_LANE_MAX: u32 = 30u;

@group(0) @binding(0) var<uniform> disp: Dispatch;
@group(0) @binding(1) var<storage, read> inputs: array<TrackInput>;
@group(0) @binding(2) var<storage, read> runs: array<Run>;
@group(0) @binding(3) var<storage, read> coefs: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> nodes: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> state: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> sums: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> status: array<vec2<u32>>;
@group(0) @binding(8) var<storage, read_write> band_state: array<vec4<f32>>;

// An output pair's Kahan sums (s, c) into its window's vec4 at `b` (sums) and `b + 1`
// (compensations), components h and h + 1.
fn store_output_pair(b: u32, h: u32, s: vec2<f32>, c: vec2<f32>) {
    sums[b][h] = s.x;
    sums[b][h + 1u] = s.y;
    sums[b + 1u][h] = c.x;
    sums[b + 1u][h + 1u] = c.y;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(subgroup_invocation_id) sid: u32,
    @builtin(subgroup_size) sg_size: u32,
) {
    let lane = li % LANES;
    let slot = (disp.wg_first + wid.x) * (WORKGROUP_SIZE / LANES) + li / LANES;
    let base = sid - sid % LANES;
    let first = subgroupShuffle(li, base);
    let layout_ok = subgroupAll(sid % LANES == lane && sg_size % LANES == 0u && first == li - lane);

    let run = runs[slot];
    let live = run.live != 0u;
    let ti = inputs[run.track_input];
    let ring_base = run.track_input * disp.node_ring;
    let bs = 1u + 2u * INPUT_BLOCKS + 2u * OUTPUT_BLOCKS;
    let mb = run.mat_offset * 4u;
    let st = slot * STATE_BLOCKS_MAX;
    let n0 = disp.step0;
    let zero = disp.zero;
    let n_ch = 2u * INPUT_BLOCKS;
    let n_out = 4u * OUTPUT_BLOCKS;

    // This lane's blocks: coefficients and state.
    var blk: array<vec4<f32>, BLOCKS_PER_LANE_MAX>;
    var g: array<vec4<f32>, 30>; // [k][row r][input block i] at k·6 + r·3 + i
    var cc: array<vec4<f32>, 40>; // [k][j] at k·8 + j
    var z: array<vec2<f32>, BLOCKS_PER_LANE_MAX>;
    for (var k = 0u; k < BLOCKS_PER_LANE; k++) {
        let b = lane + k * LANES;
        if (b < MODAL_BLOCKS) {
            let at = mb + b * bs;
            blk[k] = coefs[at];
            for (var i = 0u; i < INPUT_BLOCKS; i++) {
                g[k * 6u + i] = coefs[at + 1u + i];
                g[k * 6u + 3u + i] = coefs[at + 1u + INPUT_BLOCKS + i];
            }
            for (var j = 0u; j < 2u * OUTPUT_BLOCKS; j++) {
                cc[k * 8u + j] = coefs[at + 1u + 2u * INPUT_BLOCKS + j];
            }
            if (n0 > 0u && live) {
                let v = state[st + b / 2u];
                z[k] = select(v.xy, v.zw, b % 2u == 1u);
            }
        }
    }
    // The columns of D̃ that the channels this lane owns drive, per output pair j as
    // (D̃[2j][x], D̃[2j+1][x], D̃[2j][y], D̃[2j+1][y]) for the channel's inputs x and y (zero for
    // a lane without a channel, so its share of D̃ w is 0).
    var dc: array<vec4<f32>, 16>; // [kk][j] at kk·8 + j
    let d0 = mb + MODAL_BLOCKS * bs;
    for (var kk = 0u; kk < INPUT_CHANNELS_PER_LANE; kk++) {
        let c = lane + kk * LANES;
        if (c < n_ch) {
            let cross = c >= 4u;
            let xb = select(0u, 2u, cross);
            let xi = select(c, c - 4u, cross);
            let yb = select(1u, 2u, cross);
            let yi = select(c, c - 2u, cross);
            for (var j = 0u; j < (OUTPUTS + 1u) / 2u; j++) {
                let r0 = d0 + 2u * j * INPUT_BLOCKS;
                let r1 = r0 + INPUT_BLOCKS;
                dc[kk * 8u + j] = vec4<f32>(
                    coefs[r0 + xb][xi],
                    coefs[r1 + xb][xi],
                    coefs[r0 + yb][yi],
                    coefs[r1 + yb][yi],
                );
            }
        }
    }

    // The band channels this lane owns, c = lane + kz·LANES: their units' three columns, kernel
    // outputs and states; and its band pairs k = lane + kp·LANES, as table entries i + 16·j.
    let zb0 = mb + ((MODAL_BLOCKS * bs + n_out * INPUT_BLOCKS + 3u) / 4u) * 4u;
    let bst = slot * BAND_CHANNELS_MAX;
    var zcf: array<vec4<f32>, 12>; // [kz][column] at kz·3 + column
    var zo: array<u32, BAND_CHANNELS_PER_LANE_MAX>;
    var zf: array<vec4<f32>, BAND_CHANNELS_PER_LANE_MAX>;
    for (var kz = 0u; kz < BAND_CHANNELS_PER_LANE; kz++) {
        let c = lane + kz * LANES;
        if (c < BAND_CHANNELS) {
            for (var i = 0u; i < 3u; i++) {
                zcf[kz * 3u + i] = coefs[zb0 + 4u * c + i];
            }
            zo[kz] = u32(zcf[kz * 3u + 2u].z);
            if (n0 > 0u && live) {
                zf[kz] = band_state[bst + c];
            }
        }
    }
    var zpij: array<u32, BAND_PAIRS_PER_LANE_MAX>;
    for (var kp = 0u; kp < BAND_PAIRS_PER_LANE; kp++) {
        let k = lane + kp * LANES;
        if (k < BAND_PAIRS) {
            zpij[kp] = u32(coefs[zb0 + 4u * BAND_CHANNELS + k / 4u][k % 4u]);
        }
    }

    // The pairs this lane owns, k = lane + kp·LANES of the OUTPUTS(OUTPUTS − 1)/2 in packed
    // order, as (i, j) in the low and high half-words (slots past the last pair are never
    // stored).
    let n_pairs = select(0u, OUTPUTS * (OUTPUTS - 1u) / 2u, PAIR_BLOCKS > 0u);
    var pij: array<u32, PAIRS_PER_LANE_MAX>;
    for (var kp = 0u; kp < PAIRS_PER_LANE; kp++) {
        var k = lane + kp * LANES;
        if (k < n_pairs) {
            var i = 0u;
            for (var r = 0u; r < OUTPUTS_MAX; r++) {
                let row = OUTPUTS - 1u - i;
                if (i + 1u < OUTPUTS && k >= row) {
                    k -= row;
                    i += 1u;
                }
            }
            pij[kp] = i | ((i + 1u + k) << 16u);
        }
    }

    // Window bookkeeping (the same in every lane of the cluster), the owned output pairs' sums
    // and the owned pairs' sums. Output q's sums sit at vec4 `ws·win + 2·(q / 4)` of the run's
    // (so output pair j's at `ws·win + 2·(j / 2)`, components 2·(j % 2) and 2·(j % 2) + 1), pair
    // k's at `ws·win + 2·(OUTPUT_BLOCKS + k / 4)`, component q % 4 or k % 4; band channel c's at
    // `ws·win + 2·(OUTPUT_BLOCKS + PAIR_BLOCKS + c / 4)`, band pair k's at
    // `ws·win + 2·(OUTPUT_BLOCKS + PAIR_BLOCKS + BAND_CHANNEL_BLOCKS + k / 4)`.
    let ws = 2u * (OUTPUT_BLOCKS + PAIR_BLOCKS + BAND_CHANNEL_BLOCKS + BAND_PAIR_BLOCKS);
    let zs0 = 2u * (OUTPUT_BLOCKS + PAIR_BLOCKS);
    let zq0 = zs0 + 2u * BAND_CHANNEL_BLOCKS;
    var win = 0u;
    var pos = 0u;
    var ks: array<vec2<f32>, OUTPUT_PAIRS_PER_LANE_MAX>;
    var kc: array<vec2<f32>, OUTPUT_PAIRS_PER_LANE_MAX>;
    var kps: array<f32, PAIRS_PER_LANE_MAX>;
    var kpc: array<f32, PAIRS_PER_LANE_MAX>;
    var zks: array<f32, BAND_CHANNELS_PER_LANE_MAX>;
    var zkc: array<f32, BAND_CHANNELS_PER_LANE_MAX>;
    var zkps: array<f32, BAND_PAIRS_PER_LANE_MAX>;
    var zkpc: array<f32, BAND_PAIRS_PER_LANE_MAX>;
    if (live && n0 > run.eval_start) {
        let off = n0 - run.eval_start;
        win = off / run.window_steps;
        pos = off - win * run.window_steps;
        if (pos != 0u && win < run.n_windows) {
            let b0 = run.sums_offset + win * ws;
            for (var ko = 0u; ko < OUTPUT_PAIRS_PER_LANE; ko++) {
                let j = lane + ko * LANES;
                if (j < n_out / 2u) {
                    let b = b0 + (j / 2u) * 2u;
                    let h = 2u * (j % 2u);
                    ks[ko] = vec2<f32>(sums[b][h], sums[b][h + 1u]);
                    kc[ko] = vec2<f32>(sums[b + 1u][h], sums[b + 1u][h + 1u]);
                }
            }
            for (var kp = 0u; kp < PAIRS_PER_LANE; kp++) {
                let k = lane + kp * LANES;
                if (k < n_pairs) {
                    let b = b0 + (OUTPUT_BLOCKS + k / 4u) * 2u;
                    kps[kp] = sums[b][k % 4u];
                    kpc[kp] = sums[b + 1u][k % 4u];
                }
            }
            for (var kz = 0u; kz < BAND_CHANNELS_PER_LANE; kz++) {
                let c = lane + kz * LANES;
                if (c < BAND_CHANNELS) {
                    let b = b0 + zs0 + (c / 4u) * 2u;
                    zks[kz] = sums[b][c % 4u];
                    zkc[kz] = sums[b + 1u][c % 4u];
                }
            }
            for (var kp = 0u; kp < BAND_PAIRS_PER_LANE; kp++) {
                let k = lane + kp * LANES;
                if (k < BAND_PAIRS) {
                    let b = b0 + zq0 + (k / 4u) * 2u;
                    zkps[kp] = sums[b][k % 4u];
                    zkpc[kp] = sums[b + 1u][k % 4u];
                }
            }
        }
    }

    // The place among the nodes of each owned channel's wheelset, divided out once and carried
    // step by step (every step, active or not, so it stays at n).
    var cur: array<Cursor, INPUT_CHANNELS_PER_LANE_MAX>;
    for (var kk = 0u; kk < INPUT_CHANNELS_PER_LANE; kk++) {
        let c = lane + kk * LANES;
        if (live && c < n_ch) {
            cur[kk] = cursor_at(ti, n0, select(c, c - 4u, c >= 4u));
        }
    }
    var done = 0u;
    for (var n = n0; n < disp.step1; n++) {
        let act = live && n < run.eval_end;
        // The channels this lane owns, then w broadcast to the cluster.
        var e: array<vec2<f32>, INPUT_CHANNELS_PER_LANE_MAX>;
        for (var kk = 0u; kk < INPUT_CHANNELS_PER_LANE; kk++) {
            let c = lane + kk * LANES;
            if (live && c < n_ch) {
                let cross = c >= 4u;
                if (act) {
                    e[kk] = wheel_input(ti, ring_base, cur[kk], n, select(c, c - 4u, cross), u32(cross));
                }
                cur[kk] = advance(ti, cur[kk]);
            }
        }
        var w0 = vec4<f32>(0.0);
        var w1 = vec4<f32>(0.0);
        var w2 = vec4<f32>(0.0);
        for (var c = 0u; c < n_ch; c++) {
            let v = subgroupShuffle(e[c / LANES], base + c % LANES);
            if (c < 4u) {
                w0[c] = v.x;
                w1[c] = v.y;
            } else {
                w2[c - 4u] = v.x;
                w2[c - 2u] = v.y;
            }
        }
        // y = Ĉ z + D̃ w summed over the cluster (each lane's share: its blocks' Ĉ z and its
        // channels' D̃ columns times their inputs), so every lane holds all of y. Over the
        // ⌈OUTPUTS / 2⌉ output pairs that hold an output, not the 2·OUTPUT_BLOCKS of the padded
        // blocks: a padded output's Ĉ and D̃ rows are zero, so its y (0) and its sums are
        // unchanged by skipping it, and yall's padding entries stay 0.
        var yall: array<f32, OUTPUTS_MAX>;
        for (var j = 0u; j < (OUTPUTS + 1u) / 2u; j++) {
            var part = vec2<f32>(0.0);
            for (var k = 0u; k < BLOCKS_PER_LANE; k++) {
                let cj = cc[k * 8u + j];
                part += cj.xy * z[k].x + cj.zw * z[k].y;
            }
            for (var kk = 0u; kk < INPUT_CHANNELS_PER_LANE; kk++) {
                let dj = dc[kk * 8u + j];
                part += dj.xy * e[kk].x + dj.zw * e[kk].y;
            }
            for (var mask = 1u; mask < LANES; mask = mask << 1u) {
                part += subgroupShuffleXor(part, mask);
            }
            yall[2u * j] = part.x;
            yall[2u * j + 1u] = part.y;
        }
        // The owned band channels through their filters (from the run's first step), then the
        // filtered samples broadcast to the cluster (every lane, for the subgroup operation).
        var zmine: array<f32, BAND_CHANNELS_PER_LANE_MAX>;
        for (var kz = 0u; kz < BAND_CHANNELS_PER_LANE; kz++) {
            let c = lane + kz * LANES;
            if (act && c < BAND_CHANNELS) {
                let cf = mat4x4<f32>(zcf[kz * 3u], zcf[kz * 3u + 1u], zcf[kz * 3u + 2u], vec4<f32>(0.0));
                let r = band_step(cf, zf[kz], yall[zo[kz]]);
                zf[kz] = r[0];
                zmine[kz] = r[1].x;
            }
        }
        var zall: array<f32, BAND_CHANNELS_MAX>;
        for (var c = 0u; c < BAND_CHANNELS; c++) {
            zall[c] = subgroupShuffle(zmine[c / LANES], base + c % LANES);
        }
        if (act && n >= run.eval_start) {
            for (var kz = 0u; kz < BAND_CHANNELS_PER_LANE; kz++) {
                let k = kahan1(zks[kz], zkc[kz], zmine[kz] * zmine[kz], zero);
                zks[kz] = k.x;
                zkc[kz] = k.y;
            }
            for (var kp = 0u; kp < BAND_PAIRS_PER_LANE; kp++) {
                let ij = zpij[kp];
                let d = zall[ij % 16u] - zall[ij / 16u];
                let k = kahan1(zkps[kp], zkpc[kp], d * d, zero);
                zkps[kp] = k.x;
                zkpc[kp] = k.y;
            }
            // The owned output pairs (a lane past the last pair repeats it, never stored).
            for (var ko = 0u; ko < OUTPUT_PAIRS_PER_LANE; ko++) {
                let j = min(lane + ko * LANES, n_out / 2u - 1u);
                let y = vec2<f32>(yall[2u * j], yall[2u * j + 1u]);
                let k = kahan2(ks[ko], kc[ko], y * y, zero);
                ks[ko] = k[0];
                kc[ko] = k[1];
            }
            for (var kp = 0u; kp < PAIRS_PER_LANE; kp++) {
                let ij = pij[kp];
                let d = yall[ij & 0xffffu] - yall[ij >> 16u];
                let k = kahan1(kps[kp], kpc[kp], d * d, zero);
                kps[kp] = k.x;
                kpc[kp] = k.y;
            }
            pos += 1u;
            if (pos == run.window_steps) {
                let b0 = run.sums_offset + win * ws;
                for (var ko = 0u; ko < OUTPUT_PAIRS_PER_LANE; ko++) {
                    let j = lane + ko * LANES;
                    if (j < n_out / 2u) {
                        store_output_pair(b0 + (j / 2u) * 2u, 2u * (j % 2u), ks[ko], kc[ko]);
                    }
                    ks[ko] = vec2<f32>(0.0);
                    kc[ko] = vec2<f32>(0.0);
                }
                for (var kp = 0u; kp < PAIRS_PER_LANE; kp++) {
                    let k = lane + kp * LANES;
                    if (k < n_pairs) {
                        let b = b0 + (OUTPUT_BLOCKS + k / 4u) * 2u;
                        sums[b][k % 4u] = kps[kp];
                        sums[b + 1u][k % 4u] = kpc[kp];
                    }
                    kps[kp] = 0.0;
                    kpc[kp] = 0.0;
                }
                for (var kz = 0u; kz < BAND_CHANNELS_PER_LANE; kz++) {
                    let c = lane + kz * LANES;
                    if (c < BAND_CHANNELS) {
                        let b = b0 + zs0 + (c / 4u) * 2u;
                        sums[b][c % 4u] = zks[kz];
                        sums[b + 1u][c % 4u] = zkc[kz];
                    }
                    zks[kz] = 0.0;
                    zkc[kz] = 0.0;
                }
                for (var kp = 0u; kp < BAND_PAIRS_PER_LANE; kp++) {
                    let k = lane + kp * LANES;
                    if (k < BAND_PAIRS) {
                        let b = b0 + zq0 + (k / 4u) * 2u;
                        sums[b][k % 4u] = zkps[kp];
                        sums[b + 1u][k % 4u] = zkpc[kp];
                    }
                    zkps[kp] = 0.0;
                    zkpc[kp] = 0.0;
                }
                win += 1u;
                pos = 0u;
            }
        }
        if (act) {
            for (var k = 0u; k < BLOCKS_PER_LANE; k++) {
                let zk = z[k];
                let bk = blk[k];
                var d0 = bk.x * zk.x + bk.y * zk.y + dot(g[k * 6u], w0) + dot(g[k * 6u + 1u], w1);
                var d1 = bk.z * zk.x + bk.w * zk.y + dot(g[k * 6u + 3u], w0)
                    + dot(g[k * 6u + 4u], w1);
                if (INPUT_BLOCKS > 2u) {
                    d0 += dot(g[k * 6u + 2u], w2);
                    d1 += dot(g[k * 6u + 5u], w2);
                }
                z[k] = zk + vec2<f32>(d0, d1);
            }
            done += 1u;
        }
    }

    // Runs 2 iterations unless the loop budget is spent (then at most 1).
    var sentinel = 0u;
    for (var k = 0u; k < disp.two; k++) {
        sentinel += 1u;
    }

    if (!live) {
        return;
    }
    for (var k = 0u; k < BLOCKS_PER_LANE; k++) {
        let b = lane + k * LANES;
        if (b < MODAL_BLOCKS) {
            let i = st + b / 2u;
            let h = 2u * (b % 2u);
            state[i][h] = z[k].x;
            state[i][h + 1u] = z[k].y;
        }
    }
    for (var kz = 0u; kz < BAND_CHANNELS_PER_LANE; kz++) {
        let c = lane + kz * LANES;
        if (c < BAND_CHANNELS) {
            band_state[bst + c] = zf[kz];
        }
    }
    // A run that ended before this dispatch has win = n_windows and pos ≠ 0 here; its (zero)
    // sums must not land on the next run's first window.
    if (pos != 0u && win < run.n_windows) {
        let b0 = run.sums_offset + win * ws;
        for (var ko = 0u; ko < OUTPUT_PAIRS_PER_LANE; ko++) {
            let j = lane + ko * LANES;
            if (j < n_out / 2u) {
                store_output_pair(b0 + (j / 2u) * 2u, 2u * (j % 2u), ks[ko], kc[ko]);
            }
        }
        for (var kp = 0u; kp < PAIRS_PER_LANE; kp++) {
            let k = lane + kp * LANES;
            if (k < n_pairs) {
                let b = b0 + (OUTPUT_BLOCKS + k / 4u) * 2u;
                sums[b][k % 4u] = kps[kp];
                sums[b + 1u][k % 4u] = kpc[kp];
            }
        }
        for (var kz = 0u; kz < BAND_CHANNELS_PER_LANE; kz++) {
            let c = lane + kz * LANES;
            if (c < BAND_CHANNELS) {
                let b = b0 + zs0 + (c / 4u) * 2u;
                sums[b][c % 4u] = zks[kz];
                sums[b + 1u][c % 4u] = zkc[kz];
            }
        }
        for (var kp = 0u; kp < BAND_PAIRS_PER_LANE; kp++) {
            let k = lane + kp * LANES;
            if (k < BAND_PAIRS) {
                let b = b0 + zq0 + (k / 4u) * 2u;
                sums[b][k % 4u] = zkps[kp];
                sums[b + 1u][k % 4u] = zkpc[kp];
            }
        }
    }
    if (lane == 0u) {
        var st_now = status[slot];
        st_now.x += done;
        if (sentinel != 2u) {
            st_now.y += 1u;
        }
        if (!layout_ok) {
            st_now.y += 1u << 16u;
        }
        status[slot] = st_now;
    }
}
