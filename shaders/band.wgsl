// One band filter step, for both step kernels (prepended to them at load, after
// shaders/input.wgsl; src/gpu/shaders.rs `shader_source`).
//
// A band channel is one kernel output through scipy's two band-pass sections, each run as a
// complex first-order recursion with A − I in place of A (src/gpu/band.rs derives the form in
// f64 from the sections and says why: the direct form's poles near z = 1 lose ~3 digits in f32):
//   y = d u + 2 (q_re r − q_im m),
//   (r, m) ← (r, m) + ((σ − 1) r − ω m + q_re u, ω r + (σ − 1) m + q_im u).
// `cf` is the channel's unit (`band::BandChannels::units`): column 0 (σ − 1, ω, q_re, q_im) of
// section 0, column 1 that of section 1, column 2 (d_0, d_1, kernel output, 0); `s` the states
// (r_0, m_0, r_1, m_1); `u` the sample. Returns the new states (column 0) and the filtered
// sample (column 1, x). A function of values, not of pointers (see `kahan` in step.wgsl).
//
// CPU mirror: `band_step` in src/gpu/mirror.rs, operation for operation: keep the two in sync.
fn band_step(cf: mat4x4<f32>, s: vec4<f32>, u: f32) -> mat2x4<f32> {
    let a = cf[0];
    let v0 = cf[2].x * u + 2.0 * (a.z * s.x - a.w * s.y);
    let r0 = s.x + ((a.x * s.x - a.y * s.y) + a.z * u);
    let m0 = s.y + ((a.y * s.x + a.x * s.y) + a.w * u);
    let b = cf[1];
    let v1 = cf[2].y * v0 + 2.0 * (b.z * s.z - b.w * s.w);
    let r1 = s.z + ((b.x * s.z - b.y * s.w) + b.z * v0);
    let m1 = s.w + ((b.y * s.z + b.x * s.w) + b.w * v0);
    return mat2x4<f32>(vec4<f32>(r0, m0, r1, m1), vec4<f32>(v1, 0.0, 0.0, 0.0));
}
