// The track input under a wheelset, shared by the step kernels (shaders/step.wgsl and
// shaders/fleet.wgsl; prepended to each after shaders/common.wgsl by src/gpu/shaders.rs). It reads
// the kernel's `disp` and `nodes` globals, which each kernel declares.
//
// Nodes come from shaders/track_nodes.wgsl, two vec4 per node (the centreline, the cross-level),
// node i of track input t at 2·(t·node_ring + i mod node_ring) + process. Between the two nodes
// around the wheelset a quintic Hermite gives (u, du/dt); the smoothing ramp multiplies it.
// Its cost per channel and step: ~25 FMAs and two 16-byte loads (docs/engines.md, input cost).
// CPU mirror: src/gpu/mirror.rs `wheel_input`.

// (u, u̇) of process `ch` (0: centreline, 1: cross-level) under wheelset j at step n.
fn wheel_input(ti: TrackInput, ring_base: u32, n: u32, j: u32, ch: u32) -> vec2<f32> {
    let m = i32(n) - ti.delay_steps[j];
    if (m < 0) {
        return vec2<f32>(0.0);
    }
    let mu = u32(m);
    let frac = ti.delay_frac[j];
    let x_m = (f32(mu) + frac) * ti.step_m;
    if (x_m <= 0.0) {
        return vec2<f32>(0.0);
    }
    let i = mu / ti.node_g;
    let r = mu - i * ti.node_g;
    let a = nodes[2u * (ring_base + i % disp.node_ring) + ch];
    let b = nodes[2u * (ring_base + (i + 1u) % disp.node_ring) + ch];
    let t = (f32(r) + frac) * ti.inv_g;
    // Quintic Hermite on [0, 1] through (value, d/dt, d²/dt²) at both nodes.
    let dp = b.x - a.x;
    let c3 = 10.0 * dp - 6.0 * a.y - 4.0 * b.y - 1.5 * a.z + 0.5 * b.z;
    let c4 = -15.0 * dp + 8.0 * a.y + 7.0 * b.y + 1.5 * a.z - b.z;
    let c5 = 6.0 * dp - 3.0 * (a.y + b.y) - 0.5 * (a.z - b.z);
    let v = a.x + t * (a.y + t * (0.5 * a.z + t * (c3 + t * (c4 + t * c5))));
    let dv = a.y + t * (a.z + t * (3.0 * c3 + t * (4.0 * c4 + t * (5.0 * c5))));
    // Smoothing ramp f = 10u³ − 15u⁴ + 6u⁵ over [0, ramp_m].
    var f = 1.0;
    var df = 0.0;
    if (x_m < ti.ramp_m) {
        let u = x_m / ti.ramp_m;
        let u2 = u * u;
        f = u2 * u * (10.0 - 15.0 * u + 6.0 * u2);
        df = 30.0 * u2 * (1.0 - 2.0 * u + u2) / ti.ramp_m;
    }
    return vec2<f32>(f * v, ti.speed_mps * (df * v + f * dv * ti.inv_node_m));
}
