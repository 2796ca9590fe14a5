// The structs the host shares with the kernels, declared once: the engine prepends this file to
// each shader's own file when it loads it (src/gpu/shaders.rs, `shader_source`), so a kernel
// uses them without declaring them.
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
    // Three u32 rather than an array: a uniform array's stride would be 16 bytes.
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

// The track input of a group of runs: one realization at one speed, step and set of wheelset
// delays (`layout::TrackInput`).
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
