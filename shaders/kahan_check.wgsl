// The Kahan sums of the kernels on the device: one invocation sums `values` plainly, with
// `kahan1`, `kahan2` and `kahan4` of shaders/common.wgsl (prepended at load) as the kernels call
// them, with the opaque zero read at run time, and with `kahan1` given a literal zero, which a
// compiler may see through. The host compares each with the exact sum (src/gpu/numerics.rs).
// `kahan_params` is (n, zero = 0); n stays below llvmpipe's 65,535-iteration loop budget.

@group(0) @binding(0) var<storage, read> kahan_values: array<f32>;
@group(0) @binding(1) var<storage, read> kahan_params: array<u32>;
@group(0) @binding(2) var<storage, read_write> kahan_out: array<f32>;

@compute @workgroup_size(1)
fn main() {
    let n = min(kahan_params[0], arrayLength(&kahan_values));
    let zero = kahan_params[1];
    var plain = 0.0;
    var k1 = vec2<f32>(0.0);
    var k2 = mat2x2<f32>(vec2<f32>(0.0), vec2<f32>(0.0));
    var k4 = mat2x4<f32>(vec4<f32>(0.0), vec4<f32>(0.0));
    var lit = vec2<f32>(0.0);
    for (var i = 0u; i < n; i++) {
        let v = kahan_values[i];
        plain += v;
        k1 = kahan1(k1.x, k1.y, v, zero);
        k2 = kahan2(k2[0], k2[1], vec2<f32>(v), zero);
        k4 = kahan4(k4[0], k4[1], vec4<f32>(v), zero);
        lit = kahan1(lit.x, lit.y, v, 0u);
    }
    kahan_out[0] = plain;
    kahan_out[1] = k1.x;
    kahan_out[2] = k1.y;
    kahan_out[3] = k2[0].y;
    kahan_out[4] = k2[1].y;
    kahan_out[5] = k4[0].w;
    kahan_out[6] = k4[1].w;
    kahan_out[7] = lit.x;
    kahan_out[8] = lit.y;
}
