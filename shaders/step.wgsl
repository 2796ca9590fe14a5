// The state recursion of many runs, one invocation per run, over one chunk of time steps:
//   x̃_{n+1} = x̃_n + (Φ − I) x̃_n + Γ w_n,   y_n = C̃ x̃_n + D̃ w_n,
// with the per-window sums of y² accumulated (Kahan, f32) for steps in the evaluation range and,
// for the window covariance, the sums of (y_i − y_j)² of every pair of outputs: the host forms
// E[y_i y_j] = (E[y_i²] + E[y_j²] − E[(y_i − y_j)²]) / 2 in f64, so a left-minus-right
// combination keeps the digits f32 would lose to cancellation in E[y_i²] + E[y_j²] − 2E[y_i y_j].
//
// Matrices are 4×4 f32 blocks: the states padded to 4·STATE_BLOCKS, the outputs to
// 4·OUTPUT_BLOCKS, w is INPUT_BLOCKS vec4: [η_1..η_4], [η̇_1..η̇_4] and, with cross-level inputs
// (m = 6), [h_1, h_2, ḣ_1, ḣ_2] (src/gpu/layout.rs `input_column`). Φ is stored as Φ − I: its
// f32 rounding then perturbs the eigenvalues ~|Φ − I| times less than rounding Φ itself, which
// matters for the lightly damped carbody modes over 1e5 steps.
// All runs of a workgroup share one system; its blocks are copied into workgroup memory at the
// start of each dispatch.
//
// The Φ product runs column block by column block (x_J times every row block), which lets the
// compiler keep the new state in registers: on llvmpipe this is 1.7× faster than row blocks.
//
// w_n comes from the nodes of shaders/track_nodes.wgsl (two per node: the centreline and the
// cross-level): a quintic Hermite between the two nodes around each wheelset, times the
// smoothing ramp. Every loop has a short constant trip count
// except the step loop; the host sizes the chunk (step1 - step0) from llvmpipe's per-invocation
// loop budget (see src/gpu/layout.rs `steps_per_dispatch`). Each invocation adds the steps it
// executed to `status.x`, and a final 2-iteration loop proves the budget was not exhausted
// (`status.y` counts invocations where it was), so a truncated loop is reported, not silent.
//
// Band filters (BAND_CHANNELS > 0): every step from the run's first, the outputs (formed then at
// every step, not only inside the windows) go through the band channels (`band_step`,
// shaders/band.wgsl): channel k filters output `cf[2].z` of its unit `mats[bm + k]`, its four
// states persist across dispatches in `band_state` (BAND_CHANNELS_MAX vec4 per slot). Per window
// the kernel keeps the Kahan sums of z_k² and, for the pairs of the pair table (units
// bm + BAND_CHANNELS …, each entry i + 16·j, 0 for padding), those of (z_i − z_j)², so the host
// forms each set's E[z_i z_j] in f64 as above.
//
// CPU mirror: src/gpu/mirror.rs (`simulate`, `simulate_bands`), loop for loop: keep the two in
// sync. `Dispatch`, `TrackInput` and `Run` come from shaders/common.wgsl, `wheel_input` from
// shaders/input.wgsl and `band_step` from shaders/band.wgsl (prepended at load, see
// src/gpu/shaders.rs). Keep the bindings in sync with `Shader::Step` in src/gpu/shaders.rs.

// The class's override constants (src/gpu/layout.rs `dense_constants`), set per pipeline.
// State blocks (states padded to 4·STATE_BLOCKS) and output blocks.
override STATE_BLOCKS: u32 = 10u;
override OUTPUT_BLOCKS: u32 = 2u;
// Input blocks: 2 (m = 4) or 3 (m = 6).
override INPUT_BLOCKS: u32 = 2u;
// The outputs themselves (≤ 4·OUTPUT_BLOCKS) and the vec4 blocks of pair sums per window:
// PAIR_BLOCKS = 0 without the window covariance, else ⌈OUTPUTS(OUTPUTS − 1)/2 / 4⌉
// (src/gpu/layout.rs `pair_blocks`).
override OUTPUTS: u32 = 8u;
override PAIR_BLOCKS: u32 = 0u;
// Band channels (0: no band sets), their vec4 blocks of sums per window ⌈BAND_CHANNELS / 4⌉ and
// the vec4 blocks of the band pairs' sums ⌈band pairs / 4⌉ (src/gpu/layout.rs `SystemClass`).
override BAND_CHANNELS: u32 = 0u;
override BAND_CHANNEL_BLOCKS: u32 = 0u;
override BAND_PAIR_BLOCKS: u32 = 0u;

// Largest STATE_BLOCKS: the host gives each slot STATE_BLOCKS_MAX vec4 of `state`
// (layout::STATE_BLOCKS_MAX; checked by tests/it/gpu_shaders.rs, as are MAT_MAX,
// OUTPUT_BLOCKS_MAX and PAIR_BLOCKS_MAX).
const STATE_BLOCKS_MAX: u32 = 10u;
const OUTPUT_BLOCKS_MAX: u32 = 4u;
const PAIR_BLOCKS_MAX: u32 = 30u;
// Band channels, their sum blocks, band pair blocks (band::BAND_CHANNELS_MAX,
// BAND_PAIR_BLOCKS_MAX) and band units (BAND_CHANNELS_MAX channels + BAND_PAIR_BLOCKS_MAX / 4
// pair-table units, band::BAND_UNITS_MAX).
const BAND_CHANNELS_MAX: u32 = 16u;
const BAND_CHANNEL_BLOCKS_MAX: u32 = 4u;
const BAND_PAIR_BLOCKS_MAX: u32 = 30u;
const BAND_MATS_MAX: u32 = 24u;
// Runs (invocations) per workgroup; set per adapter (src/gpu/context.rs `step_workgroup`).
override WORKGROUP_SIZE: u32 = 64u;
// STATE_BLOCKS_MAX² (Φ − I) + 3·STATE_BLOCKS_MAX (Γ) + OUTPUT_BLOCKS_MAX·STATE_BLOCKS_MAX (C̃)
// + 3·OUTPUT_BLOCKS_MAX (D̃) + BAND_MATS_MAX.
const MAT_MAX: u32 = 206u;

@group(0) @binding(0) var<uniform> disp: Dispatch;
@group(0) @binding(1) var<storage, read> inputs: array<TrackInput>;
@group(0) @binding(2) var<storage, read> runs: array<Run>;
@group(0) @binding(3) var<storage, read> matrices: array<mat4x4<f32>>;
@group(0) @binding(4) var<storage, read> nodes: array<vec4<f32>>;
// STATE_BLOCKS_MAX vec4 per slot.
@group(0) @binding(5) var<storage, read_write> state: array<vec4<f32>>;
// Per run and window 2·(OUTPUT_BLOCKS + PAIR_BLOCKS) vec4: per output block (Kahan sum of y²,
// compensation), then per pair block (Kahan sum of (y_i − y_j)², compensation).
@group(0) @binding(6) var<storage, read_write> sums: array<vec4<f32>>;
// Per slot: (steps executed, invocations that exhausted the loop budget).
@group(0) @binding(7) var<storage, read_write> status: array<vec2<u32>>;
// BAND_CHANNELS_MAX vec4 per slot: each band channel's filter states (r_0, m_0, r_1, m_1).
@group(0) @binding(8) var<storage, read_write> band_state: array<vec4<f32>>;

var<workgroup> mats: array<mat4x4<f32>, MAT_MAX>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let wg = disp.wg_first + wid.x;
    let slot = wg * WORKGROUP_SIZE + li;
    // Block offsets in `mats`.
    let gam = STATE_BLOCKS * STATE_BLOCKS;
    let cm = gam + INPUT_BLOCKS * STATE_BLOCKS;
    let dm = cm + OUTPUT_BLOCKS * STATE_BLOCKS;
    let bm = dm + INPUT_BLOCKS * OUTPUT_BLOCKS;
    let n_mats = bm + BAND_CHANNELS + (BAND_PAIR_BLOCKS + 3u) / 4u;
    let mat_base = runs[wg * WORKGROUP_SIZE].mat_offset;
    for (var k = li; k < n_mats; k += WORKGROUP_SIZE) {
        mats[k] = matrices[mat_base + k];
    }
    workgroupBarrier();

    let run = runs[slot];
    if (run.live == 0u) {
        return;
    }
    let n0 = disp.step0;
    let n1 = min(disp.step1, run.eval_end);
    if (n0 >= n1) {
        return;
    }
    let ti = inputs[run.track_input];
    let ring_base = run.track_input * disp.node_ring;
    let st = slot * STATE_BLOCKS_MAX;
    let bst = slot * BAND_CHANNELS_MAX;
    let ws = 2u * (OUTPUT_BLOCKS + PAIR_BLOCKS + BAND_CHANNEL_BLOCKS + BAND_PAIR_BLOCKS);
    // First vec4 of the window's band channel sums and band pair sums.
    let zs0 = 2u * (OUTPUT_BLOCKS + PAIR_BLOCKS);
    let zq0 = zs0 + 2u * BAND_CHANNEL_BLOCKS;

    var x: array<vec4<f32>, STATE_BLOCKS_MAX>;
    var zf: array<vec4<f32>, BAND_CHANNELS_MAX>;
    if (n0 > 0u) {
        for (var ib = 0u; ib < STATE_BLOCKS; ib++) {
            x[ib] = state[st + ib];
        }
        for (var k = 0u; k < BAND_CHANNELS; k++) {
            zf[k] = band_state[bst + k];
        }
    }
    // Window bookkeeping: `win` is the current window, `pos` the samples already in it; the
    // window's Kahan sums of the output blocks (s, c) and of the pair blocks (ps, pc).
    var win = 0u;
    var pos = 0u;
    var s: array<vec4<f32>, OUTPUT_BLOCKS_MAX>;
    var c: array<vec4<f32>, OUTPUT_BLOCKS_MAX>;
    var ps: array<vec4<f32>, PAIR_BLOCKS_MAX>;
    var pc: array<vec4<f32>, PAIR_BLOCKS_MAX>;
    // The band channels' (zs, zc) and the band pairs' (zps, zpc).
    var zs: array<vec4<f32>, BAND_CHANNEL_BLOCKS_MAX>;
    var zc: array<vec4<f32>, BAND_CHANNEL_BLOCKS_MAX>;
    var zps: array<vec4<f32>, BAND_PAIR_BLOCKS_MAX>;
    var zpc: array<vec4<f32>, BAND_PAIR_BLOCKS_MAX>;
    if (n0 > run.eval_start) {
        let off = n0 - run.eval_start;
        win = off / run.window_steps;
        pos = off - win * run.window_steps;
        if (pos != 0u) {
            let b = run.sums_offset + win * ws;
            for (var ob = 0u; ob < OUTPUT_BLOCKS; ob++) {
                s[ob] = sums[b + 2u * ob];
                c[ob] = sums[b + 2u * ob + 1u];
            }
            for (var qb = 0u; qb < PAIR_BLOCKS; qb++) {
                ps[qb] = sums[b + 2u * (OUTPUT_BLOCKS + qb)];
                pc[qb] = sums[b + 2u * (OUTPUT_BLOCKS + qb) + 1u];
            }
            for (var zb = 0u; zb < BAND_CHANNEL_BLOCKS; zb++) {
                zs[zb] = sums[b + zs0 + 2u * zb];
                zc[zb] = sums[b + zs0 + 2u * zb + 1u];
            }
            for (var qb = 0u; qb < BAND_PAIR_BLOCKS; qb++) {
                zps[qb] = sums[b + zq0 + 2u * qb];
                zpc[qb] = sums[b + zq0 + 2u * qb + 1u];
            }
        }
    }

    // Each wheelset's place among the nodes, divided out once and carried step by step.
    var cur: array<Cursor, 4>;
    for (var j = 0u; j < 4u; j++) {
        cur[j] = cursor_at(ti, n0, j);
    }
    var done = 0u;
    for (var n = n0; n < n1; n++) {
        var w0 = vec4<f32>(0.0);
        var w1 = vec4<f32>(0.0);
        var w2 = vec4<f32>(0.0);
        for (var j = 0u; j < 4u; j++) {
            let e = wheel_input(ti, ring_base, cur[j], n, j, 0u);
            w0[j] = e.x;
            w1[j] = e.y;
        }
        if (INPUT_BLOCKS > 2u) {
            for (var j = 0u; j < 2u; j++) {
                let e = wheel_input(ti, ring_base, cur[j], n, j, 1u);
                w2[j] = e.x;
                w2[j + 2u] = e.y;
            }
        }
        for (var j = 0u; j < 4u; j++) {
            cur[j] = advance(ti, cur[j]);
        }
        // With band filters the outputs are formed at every step, inside the windows or not.
        let in_eval = n >= run.eval_start;
        if (in_eval || BAND_CHANNELS > 0u) {
            var y: array<vec4<f32>, OUTPUT_BLOCKS_MAX>;
            for (var ob = 0u; ob < OUTPUT_BLOCKS; ob++) {
                var v = mats[dm + INPUT_BLOCKS * ob] * w0 + mats[dm + INPUT_BLOCKS * ob + 1u] * w1;
                if (INPUT_BLOCKS > 2u) {
                    v += mats[dm + INPUT_BLOCKS * ob + 2u] * w2;
                }
                for (var jb = 0u; jb < STATE_BLOCKS; jb++) {
                    v += mats[cm + ob * STATE_BLOCKS + jb] * x[jb];
                }
                y[ob] = v;
                if (in_eval) {
                    let k = kahan4(s[ob], c[ob], v * v, disp.zero);
                    s[ob] = k[0];
                    c[ob] = k[1];
                }
            }
            // Each band channel through its filter.
            var z: array<vec4<f32>, BAND_CHANNEL_BLOCKS_MAX>;
            for (var k = 0u; k < BAND_CHANNELS; k++) {
                let cf = mats[bm + k];
                let o = u32(cf[2].z);
                let r = band_step(cf, zf[k], y[o / 4u][o % 4u]);
                zf[k] = r[0];
                z[k / 4u][k % 4u] = r[1].x;
            }
            if (in_eval) {
                // The pairs (i, j), i < j < OUTPUTS, four at a time in packed order.
                var pi = 0u;
                var pj = 1u;
                for (var qb = 0u; qb < PAIR_BLOCKS; qb++) {
                    var dv = vec4<f32>(0.0);
                    for (var e = 0u; e < 4u; e++) {
                        if (pj < OUTPUTS) {
                            let d = y[pi / 4u][pi % 4u] - y[pj / 4u][pj % 4u];
                            dv[e] = d * d;
                            pj += 1u;
                            if (pj == OUTPUTS) {
                                pi += 1u;
                                pj = pi + 1u;
                            }
                        }
                    }
                    let k = kahan4(ps[qb], pc[qb], dv, disp.zero);
                    ps[qb] = k[0];
                    pc[qb] = k[1];
                }
                // The band channels' z², and the band pairs' (z_i − z_j)² from the pair table.
                for (var zb = 0u; zb < BAND_CHANNEL_BLOCKS; zb++) {
                    let k = kahan4(zs[zb], zc[zb], z[zb] * z[zb], disp.zero);
                    zs[zb] = k[0];
                    zc[zb] = k[1];
                }
                for (var qb = 0u; qb < BAND_PAIR_BLOCKS; qb++) {
                    let t = mats[bm + BAND_CHANNELS + qb / 4u][qb % 4u];
                    var dv = vec4<f32>(0.0);
                    for (var e = 0u; e < 4u; e++) {
                        let ij = u32(t[e]);
                        let i = ij % 16u;
                        let j = ij / 16u;
                        let d = z[i / 4u][i % 4u] - z[j / 4u][j % 4u];
                        dv[e] = d * d;
                    }
                    let k = kahan4(zps[qb], zpc[qb], dv, disp.zero);
                    zps[qb] = k[0];
                    zpc[qb] = k[1];
                }
                pos += 1u;
                if (pos == run.window_steps) {
                    let b = run.sums_offset + win * ws;
                    for (var ob = 0u; ob < OUTPUT_BLOCKS; ob++) {
                        sums[b + 2u * ob] = s[ob];
                        sums[b + 2u * ob + 1u] = c[ob];
                        s[ob] = vec4<f32>(0.0);
                        c[ob] = vec4<f32>(0.0);
                    }
                    for (var qb = 0u; qb < PAIR_BLOCKS; qb++) {
                        sums[b + 2u * (OUTPUT_BLOCKS + qb)] = ps[qb];
                        sums[b + 2u * (OUTPUT_BLOCKS + qb) + 1u] = pc[qb];
                        ps[qb] = vec4<f32>(0.0);
                        pc[qb] = vec4<f32>(0.0);
                    }
                    for (var zb = 0u; zb < BAND_CHANNEL_BLOCKS; zb++) {
                        sums[b + zs0 + 2u * zb] = zs[zb];
                        sums[b + zs0 + 2u * zb + 1u] = zc[zb];
                        zs[zb] = vec4<f32>(0.0);
                        zc[zb] = vec4<f32>(0.0);
                    }
                    for (var qb = 0u; qb < BAND_PAIR_BLOCKS; qb++) {
                        sums[b + zq0 + 2u * qb] = zps[qb];
                        sums[b + zq0 + 2u * qb + 1u] = zpc[qb];
                        zps[qb] = vec4<f32>(0.0);
                        zpc[qb] = vec4<f32>(0.0);
                    }
                    win += 1u;
                    pos = 0u;
                }
            }
        }
        var xn: array<vec4<f32>, STATE_BLOCKS_MAX>;
        for (var ib = 0u; ib < STATE_BLOCKS; ib++) {
            xn[ib] = x[ib] + mats[gam + INPUT_BLOCKS * ib] * w0
                + mats[gam + INPUT_BLOCKS * ib + 1u] * w1;
            if (INPUT_BLOCKS > 2u) {
                xn[ib] += mats[gam + INPUT_BLOCKS * ib + 2u] * w2;
            }
        }
        for (var jb = 0u; jb < STATE_BLOCKS; jb++) {
            let xj = x[jb];
            for (var ib = 0u; ib < STATE_BLOCKS; ib++) {
                xn[ib] += mats[ib * STATE_BLOCKS + jb] * xj;
            }
        }
        x = xn;
        done += 1u;
    }

    // Runs 2 iterations unless the loop budget is spent (then at most 1).
    var sentinel = 0u;
    for (var k = 0u; k < disp.two; k++) {
        sentinel += 1u;
    }

    for (var ib = 0u; ib < STATE_BLOCKS; ib++) {
        state[st + ib] = x[ib];
    }
    for (var k = 0u; k < BAND_CHANNELS; k++) {
        band_state[bst + k] = zf[k];
    }
    if (pos != 0u) {
        let b = run.sums_offset + win * ws;
        for (var ob = 0u; ob < OUTPUT_BLOCKS; ob++) {
            sums[b + 2u * ob] = s[ob];
            sums[b + 2u * ob + 1u] = c[ob];
        }
        for (var qb = 0u; qb < PAIR_BLOCKS; qb++) {
            sums[b + 2u * (OUTPUT_BLOCKS + qb)] = ps[qb];
            sums[b + 2u * (OUTPUT_BLOCKS + qb) + 1u] = pc[qb];
        }
        for (var zb = 0u; zb < BAND_CHANNEL_BLOCKS; zb++) {
            sums[b + zs0 + 2u * zb] = zs[zb];
            sums[b + zs0 + 2u * zb + 1u] = zc[zb];
        }
        for (var qb = 0u; qb < BAND_PAIR_BLOCKS; qb++) {
            sums[b + zq0 + 2u * qb] = zps[qb];
            sums[b + zq0 + 2u * qb + 1u] = zpc[qb];
        }
    }
    var st_now = status[slot];
    st_now.x += done;
    if (sentinel != 2u) {
        st_now.y += 1u;
    }
    status[slot] = st_now;
}
