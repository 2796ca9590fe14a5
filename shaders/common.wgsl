// The structs the host shares with the kernels, declared once, and the fixed-point angle helpers
// of the node kernel and the step kernels: the engine prepends this file to each shader's own
// file when it loads it (src/gpu/shaders.rs, `shader_source`), so a kernel uses them without
// declaring them.
//
// Keep in sync with their `#[repr(C)]` twins in src/gpu/layout.rs (field order, types, padding);
// tests/it/gpu_shaders.rs compares every member offset and struct size through naga.

// Per-dispatch constants: one entry of a dynamic-offset uniform (`layout::Dispatch`).
struct Dispatch {
    step0: u32,
    step1: u32,
    wg_first: u32,
    line_first: u32,
    line_end: u32,
    accumulate: u32,
    node_ring: u32,
    node_new: u32,
    two: u32,
    // Always 0: the Kahan sums' opaque zero (`kahan1` below).
    zero: u32,
    // Two u32 rather than an array: a uniform array's stride would be 16 bytes.
    pad1: u32,
    pad2: u32,
}

// The track input of a group of runs: one realization at one speed, step and set of wheelset
// delays, and the wheels' eccentricity (`layout::TrackInput`).
struct TrackInput {
    delay_steps: vec4<i32>,
    delay_frac: vec4<f32>,
    line_offset: u32,
    line_count: u32,
    node_g: u32,
    cross_count: u32,
    delay_min: i32,
    delay_max: i32,
    speed_mps: f32,
    step_m: f32,
    inv_g: f32,
    inv_node_m: f32,
    ramp_m: f32,
    cross_offset: u32,
    // The eccentricity's phase φ_j of each wheelset and its advance Ω V dt per step, in u32
    // turns (the advance as 64-bit fixed point, hi and lo); whether the runs have one; Ω = 1/R;
    // its amplitudes on the centreline and the cross-level inputs.
    ecc_phase: vec4<u32>,
    ecc_step_hi: u32,
    ecc_step_lo: u32,
    ecc_on: u32,
    ecc_wavenumber: f32,
    ecc_centre_m: f32,
    ecc_cross_m: f32,
    ecc_pad0: u32,
    ecc_pad1: u32,
}

// One run slot of the step kernel (`layout::Run`).
struct Run {
    track_input: u32,
    eval_start: u32,
    eval_end: u32,
    window_steps: u32,
    n_windows: u32,
    sums_offset: u32,
    mat_offset: u32,
    live: u32,
}

// One Kahan step: (sum, compensation) after adding v, for f32, vec2 and vec4 (functions of
// values rather than of pointers to arrays' elements, which naga's SPIR-V writer mishandles).
// `zero` must be 0 at run time (`Dispatch::zero`, always written 0 by the host): the new sum
// passes through an XOR with it, so a compiler that reassociates float additions cannot prove
// (t − sum) − y = 0 and drop the compensation. naga's SPIR-V carries no NoContraction (GLSL's
// `precise`), and Mesa's NIR may rewrite an inexact (sum + y) − sum to y; llvmpipe dropped the
// compensation of these sums with a literal zero (tests/it/gpu.rs,
// `kahan_sums_keep_their_compensation_on_the_device`). One integer op per component.
fn kahan1(sum: f32, comp: f32, v: f32, zero: u32) -> vec2<f32> {
    let y = v - comp;
    let t = bitcast<f32>(bitcast<u32>(sum + y) ^ zero);
    return vec2<f32>(t, (t - sum) - y);
}

fn kahan2(sum: vec2<f32>, comp: vec2<f32>, v: vec2<f32>, zero: u32) -> mat2x2<f32> {
    let y = v - comp;
    let t = bitcast<vec2<f32>>(bitcast<vec2<u32>>(sum + y) ^ vec2<u32>(zero));
    return mat2x2<f32>(t, (t - sum) - y);
}

fn kahan4(sum: vec4<f32>, comp: vec4<f32>, v: vec4<f32>, zero: u32) -> mat2x4<f32> {
    let y = v - comp;
    let t = bitcast<vec4<f32>>(bitcast<vec4<u32>>(sum + y) ^ vec4<u32>(zero));
    return mat2x4<f32>(t, (t - sum) - y);
}

// Fixed-point angles: u32 turns (2^32 = one turn), so sums and products wrap exactly; CPU mirrors
// in src/gpu/mirror.rs.

// High 32 bits of the 64-bit product a·b.
fn mul_hi(a: u32, b: u32) -> u32 {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let mid = ((a0 * b0) >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    return a1 * b1 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
}

// (sin, cos) of an angle in u32 turns.
fn sincos_turns(theta: u32) -> vec2<f32> {
    let q = (theta + 0x20000000u) >> 30u;
    let r = bitcast<i32>(theta - (q << 30u));
    let a = f32(r) * 1.4629180792671596e-9; // 2π / 2^32
    let a2 = a * a;
    let s = a * (1.0 + a2 * (-1.6666666666666666e-1 + a2 * (8.333333333333333e-3
        + a2 * (-1.984126984126984e-4 + a2 * 2.7557319223985893e-6))));
    let c = 1.0 + a2 * (-0.5 + a2 * (4.1666666666666664e-2 + a2 * (-1.388888888888889e-3
        + a2 * (2.48015873015873e-5 - a2 * 2.755731922398589e-7))));
    switch q {
        case 0u: { return vec2<f32>(s, c); }
        case 1u: { return vec2<f32>(c, -s); }
        case 2u: { return vec2<f32>(-s, -c); }
        default: { return vec2<f32>(-c, s); }
    }
}
