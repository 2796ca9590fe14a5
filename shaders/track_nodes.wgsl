// Track-input nodes: for every track input (one track realization at one speed), the raw
// irregularity S(x) = Σ U_k cos(Ω_k x + φ_k) and its first two derivatives at the nodes
// x_i = i·Δx, scaled to the node spacing: (S, Δx·S', Δx²·S''), for the centreline lines and for
// the cross-level lines (zero when the input has none): two vec4 per node. shaders/step.wgsl interpolates
// them with a quintic Hermite for every wheelset and step.
//
// Phases are u32 fixed point in turns (2^32 = one turn), so wrap-around is exact:
// θ_i = φ_k + i·δ_k with δ_k = Ω_k Δx / 2π held in 64 bits (hi, lo). The 64-bit product is
// exact up to the dropped carry of the low word (≤ 2 units of 2^-32 turn, 3e-9 rad); the angle
// reaches f32 only after reduction to a quarter turn (≤ 2.4e-8 rad), and sin/cos are
// polynomials accurate to ~1e-7 (the built-ins only promise 2^-11 absolute in Vulkan).
//
// Nodes live in a ring of `node_ring` entries per track input (node i at i mod node_ring);
// each chunk computes only the nodes it adds. An invocation takes an aligned block of K = 8
// nodes: the exact angle at the block's first node, then a rotation per node (4 FMAs instead of
// a fixed-point product and a polynomial sin/cos), so a node costs ~11 operations per line
// instead of ~35; a node's value depends only on its index, not on the chunking. CPU mirror: src/gpu/mirror.rs (`input_node`).
//
// `Dispatch`, `TrackInput`, `mul_hi` and `sincos_turns` come from shaders/common.wgsl (prepended
// at load, see src/gpu/shaders.rs). Keep the bindings in sync with `Shader::TrackNodes` there.

@group(0) @binding(0) var<uniform> disp: Dispatch;
@group(0) @binding(1) var<storage, read> inputs: array<TrackInput>;
// Per line: (φ_k in turns, δ_k hi, δ_k lo, 0).
@group(0) @binding(2) var<storage, read> line_phase: array<vec4<u32>>;
// Per line: (U_k, U_k·Ω_kΔx, U_k·(Ω_kΔx)², 0).
@group(0) @binding(3) var<storage, read> line_amp: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> nodes: array<vec4<f32>>;

// floor(a / b) for b > 0.
fn floor_div(a: i32, b: i32) -> i32 {
    let q = a / b;
    return select(q, q - 1, (a % b != 0) && (a < 0));
}

// Last node the steps [0, step_end) need (the upper node of the last interval), or -1.
fn node_hi(ti: TrackInput, step_end: u32) -> i32 {
    let m = i32(step_end) - 1 - ti.delay_min;
    if (m < 0) {
        return -1;
    }
    return floor_div(m, i32(ti.node_g)) + 1;
}

// Nodes per invocation: an invocation evaluates the nodes of one aligned block
// [K·b, K·b + K) (those of them this chunk adds), each line's angle exactly at the block's first
// node and rotated from there (layout::NODE_BLOCK).
const K: u32 = 8u;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let per_input = disp.node_new / K + 2u;
    let ii = gid.x / per_input;
    let kb = gid.x - ii * per_input;
    if (ii >= arrayLength(&inputs)) {
        return;
    }
    let ti = inputs[ii];
    // The nodes this chunk adds: (hi of the previous chunk, hi of this one].
    var first = 0;
    if (disp.step0 > 0u) {
        first = node_hi(ti, disp.step0) + 1;
    }
    let last = node_hi(ti, disp.step1);
    if (last < first) {
        return;
    }
    let i0 = (u32(first) / K + kb) * K;
    if (i0 > u32(last)) {
        return;
    }
    var acc: array<vec3<f32>, 8>;
    var acc_h: array<vec3<f32>, 8>;
    let l_end = min(disp.line_end, ti.line_count);
    for (var l = disp.line_first; l < l_end; l++) {
        add_line(ti.line_offset + l, i0, &acc);
    }
    let h_end = min(disp.line_end, ti.cross_count);
    for (var l = disp.line_first; l < h_end; l++) {
        add_line(ti.cross_offset + l, i0, &acc_h);
    }
    for (var k = 0u; k < K; k++) {
        let i = i0 + k;
        if (i < u32(first) || i > u32(last)) {
            continue;
        }
        let at = 2u * (ii * disp.node_ring + i % disp.node_ring);
        if (disp.accumulate != 0u) {
            nodes[at] += vec4<f32>(acc[k], 0.0);
            nodes[at + 1u] += vec4<f32>(acc_h[k], 0.0);
        } else {
            nodes[at] = vec4<f32>(acc[k], 0.0);
            nodes[at + 1u] = vec4<f32>(acc_h[k], 0.0);
        }
    }
}

// Adds line `k`'s (U cos θ, −UΩΔx sin θ, −U(ΩΔx)² cos θ) at nodes i0..i0 + K to `acc`: the
// angle exactly at i0 (fixed point), then rotated by δ = ΩΔx per node with (cos δ − 1, sin δ)
// from the line's fourth components (f32 bits in line_phase.w, line_amp.w).
fn add_line(k: u32, i0: u32, acc: ptr<function, array<vec3<f32>, 8>>) {
    let ph = line_phase[k];
    let am = line_amp[k];
    let theta = ph.x + i0 * ph.y + mul_hi(i0, ph.z);
    let sc = sincos_turns(theta);
    var s = sc.x;
    var c = sc.y;
    let cm1 = bitcast<f32>(ph.w);
    let sn = am.w;
    for (var j = 0u; j < K; j++) {
        (*acc)[j] += vec3<f32>(am.x * c, -am.y * s, -am.z * c);
        let c2 = c + (c * cm1 - s * sn);
        s = s + (s * cm1 + c * sn);
        c = c2;
    }
}
