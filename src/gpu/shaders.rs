//! The WGSL sources the engine compiles, embedded at build time.

/// shaders/track_nodes.wgsl.
pub const NODE_SHADER: &str = include_str!("../../shaders/track_nodes.wgsl");
/// shaders/step.wgsl.
pub const STEP_SHADER: &str = include_str!("../../shaders/step.wgsl");
/// shaders/peak_fma.wgsl (the FP32 ceiling for `railfault bench`).
pub const PEAK_FMA_SHADER: &str = include_str!("../../shaders/peak_fma.wgsl");
