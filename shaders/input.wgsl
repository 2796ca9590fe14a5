// The track input under a wheelset, shared by the step kernels (shaders/step.wgsl and
// shaders/fleet.wgsl; prepended to each after shaders/common.wgsl by src/gpu/shaders.rs). It reads
// the kernel's `disp` and `nodes` globals, which each kernel declares.
//
// Nodes come from shaders/track_nodes.wgsl, two vec4 per node (the centreline, the cross-level),
// node i of track input t at 2·(t·node_ring + i mod node_ring) + process. Between the two nodes
// around the wheelset a quintic Hermite gives (u, du/dt); the smoothing ramp multiplies it.
// Its cost per channel and step: ~25 FMAs and two 16-byte loads (docs/engines.md, input cost).
// Where the runs' wheels are eccentric (`ecc_on`), the wheelset's harmonic a cos(Ω x + φ_j) is
// added before the ramp: x = n V dt itself, not x − d_j (it turns with the wheel), its angle in
// u32 turns exactly (φ_j + n·δ, δ = Ω V dt in 64-bit fixed point), f32 only in sincos_turns.
// CPU mirror: src/gpu/mirror.rs `wheel_input_of`.

// The eccentricity's unramped (value, d/dx) on process `ch` (0: centreline, 1: cross-level) of
// wheelset j at step n.
fn eccentricity(ti: TrackInput, n: u32, j: u32, ch: u32) -> vec2<f32> {
    let theta = ti.ecc_phase[j] + n * ti.ecc_step_hi + mul_hi(n, ti.ecc_step_lo);
    let sc = sincos_turns(theta);
    let a = select(ti.ecc_centre_m, ti.ecc_cross_m, ch == 1u);
    return vec2<f32>(a * sc.y, -(a * ti.ecc_wavenumber) * sc.x);
}

// Where wheelset j's contact point lies among the nodes at step n: its sample along the track
// m = n − delay_steps[j] (negative before it reaches the track), the remainder r = m mod node_g
// and node ⌊m / node_g⌋'s slot in the ring. `cursor_at` divides once, at a dispatch's first step;
// `advance` carries it to the next step with additions and compares only (no integer division per
// step: each costs ~20 instructions on a GPU), so the nodes read are those of the division.
struct Cursor {
    m: i32,
    r: u32,
    slot: u32,
}

fn cursor_at(ti: TrackInput, n: u32, j: u32) -> Cursor {
    let m = i32(n) - ti.delay_steps[j];
    if (m < 0) {
        return Cursor(m, 0u, 0u);
    }
    let mu = u32(m);
    let i = mu / ti.node_g;
    return Cursor(m, mu - i * ti.node_g, i % disp.node_ring);
}

// The ring slot after `slot`.
fn next_slot(slot: u32) -> u32 {
    return select(slot + 1u, 0u, slot + 1u == disp.node_ring);
}

// The cursor of the next step: before the track only m moves (r and the slot are 0 when m reaches
// 0); on it r counts to node_g, then the slot moves on round the ring.
fn advance(ti: TrackInput, c: Cursor) -> Cursor {
    var k = c;
    k.m = c.m + 1;
    if (c.m >= 0) {
        k.r = c.r + 1u;
        if (k.r == ti.node_g) {
            k.r = 0u;
            k.slot = next_slot(c.slot);
        }
    }
    return k;
}

// (u, u̇) of process `ch` (0: centreline, 1: cross-level) under wheelset j at step n, `cur` its
// cursor at n.
fn wheel_input(ti: TrackInput, ring_base: u32, cur: Cursor, n: u32, j: u32, ch: u32) -> vec2<f32> {
    if (cur.m < 0) {
        return vec2<f32>(0.0);
    }
    let mu = u32(cur.m);
    let frac = ti.delay_frac[j];
    let x_m = (f32(mu) + frac) * ti.step_m;
    if (x_m <= 0.0) {
        return vec2<f32>(0.0);
    }
    let a = nodes[2u * (ring_base + cur.slot) + ch];
    let b = nodes[2u * (ring_base + next_slot(cur.slot)) + ch];
    let t = (f32(cur.r) + frac) * ti.inv_g;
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
    if (ti.ecc_on == 0u) {
        return vec2<f32>(f * v, ti.speed_mps * (df * v + f * dv * ti.inv_node_m));
    }
    let e = eccentricity(ti, n, j, ch);
    let ve = v + e.x;
    return vec2<f32>(f * ve, ti.speed_mps * (df * ve + f * (dv * ti.inv_node_m + e.y)));
}
