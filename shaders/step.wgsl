// The state recursion of many runs, one invocation per run, over one chunk of time steps:
//   x̃_{n+1} = x̃_n + (Φ − I) x̃_n + Γ w_n,   y_n = C̃ x̃_n + D̃ w_n,
// with the per-window sums of y² accumulated (Kahan, f32) for steps in the evaluation range and,
// for the window covariance, the sums of (y_i − y_j)² of every pair of outputs: the host forms
// E[y_i y_j] = (E[y_i²] + E[y_j²] − E[(y_i − y_j)²]) / 2 in f64, so a left-minus-right
// combination keeps the digits f32 would lose to cancellation in E[y_i²] + E[y_j²] − 2E[y_i y_j].
//
// Matrices are 4×4 f32 blocks: the states padded to 4·NB, the outputs to 4·PB, w is NW vec4:
// [η_1..η_4], [η̇_1..η̇_4] and, with cross-level inputs (m = 6), [h_1, h_2, ḣ_1, ḣ_2]
// (src/gpu/layout.rs `input_column`). Φ is stored as Φ − I: its f32 rounding then perturbs the eigenvalues ~|Φ − I| times
// less than rounding Φ itself, which matters for the lightly damped carbody modes over 1e5 steps.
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
// Band filters (NZ > 0): every step from the run's first, the outputs (formed then at every step,
// not only inside the windows) go through the band channels (`band_step`, shaders/band.wgsl):
// channel k filters output `cf[2].z` of its unit `mats[bm + k]`, its four states persist across
// dispatches in `band_state` (NZ_MAX vec4 per slot). Per window the kernel keeps the Kahan sums
// of z_k² and, for the pairs of the pair table (units bm + NZ …, each entry i + 16·j, 0 for
// padding), those of (z_i − z_j)², so the host forms each set's E[z_i z_j] in f64 as above.
//
// CPU mirror: src/gpu/mirror.rs (`simulate`, `simulate_bands`), loop for loop: keep the two in
// sync. `Dispatch`, `TrackInput` and `Run` come from shaders/common.wgsl, `wheel_input` from
// shaders/input.wgsl and `band_step` from shaders/band.wgsl (prepended at load, see
// src/gpu/shaders.rs). Keep the bindings in sync with `Shader::Step` in src/gpu/shaders.rs.

// State blocks (states padded to 4·NB) and output blocks; set per pipeline.
override NB: u32 = 10u;
override PB: u32 = 2u;
// Input blocks: 2 (m = 4) or 3 (m = 6).
override NW: u32 = 2u;
// The outputs themselves (≤ 4·PB) and the vec4 blocks of pair sums per window: QB = 0 without
// the window covariance, else ⌈NP(NP − 1)/2 / 4⌉ (src/gpu/layout.rs `pair_blocks`).
override NP: u32 = 8u;
override QB: u32 = 0u;
// Band channels (0: no band sets), their vec4 blocks of sums per window ⌈NZ / 4⌉ and the vec4
// blocks of band pair sums ⌈ZQ / 4⌉ (src/gpu/layout.rs `SystemClass`).
override NZ: u32 = 0u;
override ZB: u32 = 0u;
override ZQB: u32 = 0u;

// Largest NB: the host gives each slot NB_MAX vec4 of `state` (layout::NB_MAX; checked by
// tests/it/gpu_shaders.rs, as are MAT_MAX, PB_MAX and QB_MAX).
const NB_MAX: u32 = 10u;
const PB_MAX: u32 = 4u;
const QB_MAX: u32 = 30u;
// Band channels, their sum blocks, band pair blocks (band::NZ_MAX, ZQB_MAX) and band units
// (NZ_MAX channels + ZQB_MAX / 4 pair-table units, band::BAND_UNITS_MAX).
const NZ_MAX: u32 = 16u;
const ZB_MAX: u32 = 4u;
const ZQB_MAX: u32 = 30u;
const BAND_MATS_MAX: u32 = 24u;
// Runs per workgroup; set per adapter (src/gpu/context.rs `step_workgroup`).
override WG: u32 = 64u;
// NB_MAX² (Φ − I) + 3·NB_MAX (Γ) + PB_MAX·NB_MAX (C̃) + 3·PB_MAX (D̃) + BAND_MATS_MAX.
const MAT_MAX: u32 = 206u;

@group(0) @binding(0) var<uniform> disp: Dispatch;
@group(0) @binding(1) var<storage, read> inputs: array<TrackInput>;
@group(0) @binding(2) var<storage, read> runs: array<Run>;
@group(0) @binding(3) var<storage, read> matrices: array<mat4x4<f32>>;
@group(0) @binding(4) var<storage, read> nodes: array<vec4<f32>>;
// NB_MAX vec4 per slot.
@group(0) @binding(5) var<storage, read_write> state: array<vec4<f32>>;
// Per run and window 2·(PB + QB) vec4: per output block (Kahan sum of y², compensation), then
// per pair block (Kahan sum of (y_i − y_j)², compensation).
@group(0) @binding(6) var<storage, read_write> sums: array<vec4<f32>>;
// Per slot: (steps executed, invocations that exhausted the loop budget).
@group(0) @binding(7) var<storage, read_write> status: array<vec2<u32>>;
// NZ_MAX vec4 per slot: each band channel's filter states (r_0, m_0, r_1, m_1).
@group(0) @binding(8) var<storage, read_write> band_state: array<vec4<f32>>;

var<workgroup> mats: array<mat4x4<f32>, MAT_MAX>;

// One Kahan step: (sum, compensation) after adding v. (A function of values rather than of
// pointers to the arrays' elements, which naga's SPIR-V writer mishandles.)
fn kahan(sum: vec4<f32>, comp: vec4<f32>, v: vec4<f32>) -> mat2x4<f32> {
    let y = v - comp;
    let t = sum + y;
    return mat2x4<f32>(t, (t - sum) - y);
}

@compute @workgroup_size(WG)
fn main(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let wg = disp.wg_first + wid.x;
    let slot = wg * WG + li;
    // Block offsets in `mats`.
    let gam = NB * NB;
    let cm = gam + NW * NB;
    let dm = cm + PB * NB;
    let bm = dm + NW * PB;
    let n_mats = bm + NZ + (ZQB + 3u) / 4u;
    let mat_base = runs[wg * WG].mat_offset;
    for (var k = li; k < n_mats; k += WG) {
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
    let st = slot * NB_MAX;
    let bst = slot * NZ_MAX;
    let ws = 2u * (PB + QB + ZB + ZQB);
    // First vec4 of the window's band channel sums and band pair sums.
    let zs0 = 2u * (PB + QB);
    let zq0 = zs0 + 2u * ZB;

    var x: array<vec4<f32>, NB_MAX>;
    var zf: array<vec4<f32>, NZ_MAX>;
    if (n0 > 0u) {
        for (var ib = 0u; ib < NB; ib++) {
            x[ib] = state[st + ib];
        }
        for (var k = 0u; k < NZ; k++) {
            zf[k] = band_state[bst + k];
        }
    }
    // Window bookkeeping: `win` is the current window, `pos` the samples already in it; the
    // window's Kahan sums of the output blocks (s, c) and of the pair blocks (ps, pc).
    var win = 0u;
    var pos = 0u;
    var s: array<vec4<f32>, PB_MAX>;
    var c: array<vec4<f32>, PB_MAX>;
    var ps: array<vec4<f32>, QB_MAX>;
    var pc: array<vec4<f32>, QB_MAX>;
    // The band channels' (zs, zc) and the band pairs' (zps, zpc).
    var zs: array<vec4<f32>, ZB_MAX>;
    var zc: array<vec4<f32>, ZB_MAX>;
    var zps: array<vec4<f32>, ZQB_MAX>;
    var zpc: array<vec4<f32>, ZQB_MAX>;
    if (n0 > run.eval_start) {
        let off = n0 - run.eval_start;
        win = off / run.window_steps;
        pos = off - win * run.window_steps;
        if (pos != 0u) {
            let b = run.sums_offset + win * ws;
            for (var ob = 0u; ob < PB; ob++) {
                s[ob] = sums[b + 2u * ob];
                c[ob] = sums[b + 2u * ob + 1u];
            }
            for (var qb = 0u; qb < QB; qb++) {
                ps[qb] = sums[b + 2u * (PB + qb)];
                pc[qb] = sums[b + 2u * (PB + qb) + 1u];
            }
            for (var zb = 0u; zb < ZB; zb++) {
                zs[zb] = sums[b + zs0 + 2u * zb];
                zc[zb] = sums[b + zs0 + 2u * zb + 1u];
            }
            for (var qb = 0u; qb < ZQB; qb++) {
                zps[qb] = sums[b + zq0 + 2u * qb];
                zpc[qb] = sums[b + zq0 + 2u * qb + 1u];
            }
        }
    }

    var done = 0u;
    for (var n = n0; n < n1; n++) {
        var w0 = vec4<f32>(0.0);
        var w1 = vec4<f32>(0.0);
        var w2 = vec4<f32>(0.0);
        for (var j = 0u; j < 4u; j++) {
            let e = wheel_input(ti, ring_base, n, j, 0u);
            w0[j] = e.x;
            w1[j] = e.y;
        }
        if (NW > 2u) {
            for (var j = 0u; j < 2u; j++) {
                let e = wheel_input(ti, ring_base, n, j, 1u);
                w2[j] = e.x;
                w2[j + 2u] = e.y;
            }
        }
        // With band filters the outputs are formed at every step, inside the windows or not.
        let in_eval = n >= run.eval_start;
        if (in_eval || NZ > 0u) {
            var y: array<vec4<f32>, PB_MAX>;
            for (var ob = 0u; ob < PB; ob++) {
                var v = mats[dm + NW * ob] * w0 + mats[dm + NW * ob + 1u] * w1;
                if (NW > 2u) {
                    v += mats[dm + NW * ob + 2u] * w2;
                }
                for (var jb = 0u; jb < NB; jb++) {
                    v += mats[cm + ob * NB + jb] * x[jb];
                }
                y[ob] = v;
                if (in_eval) {
                    let k = kahan(s[ob], c[ob], v * v);
                    s[ob] = k[0];
                    c[ob] = k[1];
                }
            }
            // Each band channel through its filter.
            var z: array<vec4<f32>, ZB_MAX>;
            for (var k = 0u; k < NZ; k++) {
                let cf = mats[bm + k];
                let o = u32(cf[2].z);
                let r = band_step(cf, zf[k], y[o / 4u][o % 4u]);
                zf[k] = r[0];
                z[k / 4u][k % 4u] = r[1].x;
            }
            if (in_eval) {
                // The pairs (i, j), i < j < NP, four at a time in packed order.
                var pi = 0u;
                var pj = 1u;
                for (var qb = 0u; qb < QB; qb++) {
                    var dv = vec4<f32>(0.0);
                    for (var e = 0u; e < 4u; e++) {
                        if (pj < NP) {
                            let d = y[pi / 4u][pi % 4u] - y[pj / 4u][pj % 4u];
                            dv[e] = d * d;
                            pj += 1u;
                            if (pj == NP) {
                                pi += 1u;
                                pj = pi + 1u;
                            }
                        }
                    }
                    let k = kahan(ps[qb], pc[qb], dv);
                    ps[qb] = k[0];
                    pc[qb] = k[1];
                }
                // The band channels' z², and the band pairs' (z_i − z_j)² from the pair table.
                for (var zb = 0u; zb < ZB; zb++) {
                    let k = kahan(zs[zb], zc[zb], z[zb] * z[zb]);
                    zs[zb] = k[0];
                    zc[zb] = k[1];
                }
                for (var qb = 0u; qb < ZQB; qb++) {
                    let t = mats[bm + NZ + qb / 4u][qb % 4u];
                    var dv = vec4<f32>(0.0);
                    for (var e = 0u; e < 4u; e++) {
                        let ij = u32(t[e]);
                        let i = ij % 16u;
                        let j = ij / 16u;
                        let d = z[i / 4u][i % 4u] - z[j / 4u][j % 4u];
                        dv[e] = d * d;
                    }
                    let k = kahan(zps[qb], zpc[qb], dv);
                    zps[qb] = k[0];
                    zpc[qb] = k[1];
                }
                pos += 1u;
                if (pos == run.window_steps) {
                    let b = run.sums_offset + win * ws;
                    for (var ob = 0u; ob < PB; ob++) {
                        sums[b + 2u * ob] = s[ob];
                        sums[b + 2u * ob + 1u] = c[ob];
                        s[ob] = vec4<f32>(0.0);
                        c[ob] = vec4<f32>(0.0);
                    }
                    for (var qb = 0u; qb < QB; qb++) {
                        sums[b + 2u * (PB + qb)] = ps[qb];
                        sums[b + 2u * (PB + qb) + 1u] = pc[qb];
                        ps[qb] = vec4<f32>(0.0);
                        pc[qb] = vec4<f32>(0.0);
                    }
                    for (var zb = 0u; zb < ZB; zb++) {
                        sums[b + zs0 + 2u * zb] = zs[zb];
                        sums[b + zs0 + 2u * zb + 1u] = zc[zb];
                        zs[zb] = vec4<f32>(0.0);
                        zc[zb] = vec4<f32>(0.0);
                    }
                    for (var qb = 0u; qb < ZQB; qb++) {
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
        var xn: array<vec4<f32>, NB_MAX>;
        for (var ib = 0u; ib < NB; ib++) {
            xn[ib] = x[ib] + mats[gam + NW * ib] * w0 + mats[gam + NW * ib + 1u] * w1;
            if (NW > 2u) {
                xn[ib] += mats[gam + NW * ib + 2u] * w2;
            }
        }
        for (var jb = 0u; jb < NB; jb++) {
            let xj = x[jb];
            for (var ib = 0u; ib < NB; ib++) {
                xn[ib] += mats[ib * NB + jb] * xj;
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

    for (var ib = 0u; ib < NB; ib++) {
        state[st + ib] = x[ib];
    }
    for (var k = 0u; k < NZ; k++) {
        band_state[bst + k] = zf[k];
    }
    if (pos != 0u) {
        let b = run.sums_offset + win * ws;
        for (var ob = 0u; ob < PB; ob++) {
            sums[b + 2u * ob] = s[ob];
            sums[b + 2u * ob + 1u] = c[ob];
        }
        for (var qb = 0u; qb < QB; qb++) {
            sums[b + 2u * (PB + qb)] = ps[qb];
            sums[b + 2u * (PB + qb) + 1u] = pc[qb];
        }
        for (var zb = 0u; zb < ZB; zb++) {
            sums[b + zs0 + 2u * zb] = zs[zb];
            sums[b + zs0 + 2u * zb + 1u] = zc[zb];
        }
        for (var qb = 0u; qb < ZQB; qb++) {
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
