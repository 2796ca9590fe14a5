//! CPU mirrors of the shaders, in f32, loop for loop: `input_node` mirrors
//! shaders/track_nodes.wgsl, `wheel_input_of` (with `eccentricity`) shaders/input.wgsl,
//! `band_step` shaders/band.wgsl, and `simulate` / `simulate_bands` shaders/step.wgsl.
//!
//! They let tests check the GPU algorithm (fixed-point phases, polynomial sin/cos, node
//! interpolation, f32 state recursion, band filters, Kahan sums) against the f64 engine without
//! a GPU, and compare a GPU result with the same algorithm element by element. Summation order
//! inside a 4×4 block may differ from a GPU's, so the two agree to f32 rounding, not bit for
//! bit. `simulate_bands` writes its Kahan sums into the image of the kernel's sums buffer and
//! forms the results with the host's own code (`readback::window_outputs`), so only the kernel's
//! arithmetic is mirrored, never the host's.

use super::layout::{self, KernelLimit, PackedSystem, PackedTrackInput, TrackInput};
use super::GpuError;
use crate::engine::band::BandSet;
use crate::engine::{RunJob, RunOutput};

/// Mirrors `mul_hi` in shaders/common.wgsl.
pub fn mul_hi(a: u32, b: u32) -> u32 {
    ((a as u64 * b as u64) >> 32) as u32
}

/// Mirrors `sincos_turns`: (sin, cos) of an angle in u32 turns.
pub fn sincos_turns(theta: u32) -> (f32, f32) {
    let q = theta.wrapping_add(0x2000_0000) >> 30;
    let r = theta.wrapping_sub(q << 30) as i32;
    let a = r as f32 * 1.462_918_1e-9_f32;
    let a2 = a * a;
    let s = a
        * (1.0
            + a2 * (-1.666_666_7e-1
                + a2 * (8.333_333e-3 + a2 * (-1.984_127e-4 + a2 * 2.755_732e-6))));
    let c = 1.0
        + a2 * (-0.5
            + a2 * (4.166_666_8e-2
                + a2 * (-1.388_888_9e-3 + a2 * (2.480_158_7e-5 - a2 * 2.755_732e-7))));
    match q {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// Mirrors the node kernel for node `i` of a track input's centreline: (S, Δx S', Δx² S'').
pub fn input_node(ti: &PackedTrackInput, i: u32) -> [f32; 3] {
    input_node_of(ti, i, 0)
}

/// Mirrors the node kernel for node `i` of process `ch` (0: centreline, 1: cross-level, zero
/// without cross-level lines): each line's exact angle at the first node of i's block of
/// [`layout::NODE_BLOCK`], rotated to i.
pub fn input_node_of(ti: &PackedTrackInput, i: u32, ch: usize) -> [f32; 3] {
    let p = &ti.params;
    let lines = if ch == 0 {
        0..p.line_count as usize
    } else {
        p.line_count as usize..(p.line_count + p.cross_count) as usize
    };
    let k = layout::NODE_BLOCK;
    let i0 = i - i % k;
    let mut acc = [0f32; 3];
    for (ph, am) in ti.phase[lines.clone()].iter().zip(&ti.amp[lines]) {
        let theta = ph[0]
            .wrapping_add(i0.wrapping_mul(ph[1]))
            .wrapping_add(mul_hi(i0, ph[2]));
        let (mut sn, mut cs) = sincos_turns(theta);
        let (cm1, rs) = (f32::from_bits(ph[3]), am[3]);
        for _ in i0..i {
            let c2 = cs + (cs * cm1 - sn * rs);
            sn += sn * cm1 + cs * rs;
            cs = c2;
        }
        acc[0] += am[0] * cs;
        acc[1] += -am[1] * sn;
        acc[2] += -am[2] * cs;
    }
    acc
}

/// Mirrors `wheel_input` for the centreline (process 0): (η, η̇) under wheelset `j` at step
/// `n`; `node(i)` gives node i.
pub fn wheel_input(
    ti: &TrackInput,
    node: &dyn Fn(u32) -> [f32; 3],
    n: u32,
    j: usize,
) -> (f32, f32) {
    wheel_input_of(ti, node, n, j, 0)
}

/// Mirrors `eccentricity` in shaders/input.wgsl: the harmonic's unramped (value, d/dx) on
/// process `ch` of wheelset `j` at step `n`.
pub fn eccentricity(ti: &TrackInput, n: u32, j: usize, ch: usize) -> (f32, f32) {
    let theta = ti.ecc_phase[j]
        .wrapping_add(n.wrapping_mul(ti.ecc_step_hi))
        .wrapping_add(mul_hi(n, ti.ecc_step_lo));
    let (s, c) = sincos_turns(theta);
    let a = if ch == 1 {
        ti.ecc_cross_m
    } else {
        ti.ecc_centre_m
    };
    (a * c, -(a * ti.ecc_wavenumber) * s)
}

/// Mirrors `wheel_input`: (u, u̇) of process `ch` (0: centreline, 1: cross-level) under
/// wheelset `j` at step `n`; `node(i)` gives node i of that process.
pub fn wheel_input_of(
    ti: &TrackInput,
    node: &dyn Fn(u32) -> [f32; 3],
    n: u32,
    j: usize,
    ch: usize,
) -> (f32, f32) {
    let m = n as i32 - ti.delay_steps[j];
    if m < 0 {
        return (0.0, 0.0);
    }
    let mu = m as u32;
    let frac = ti.delay_frac[j];
    let x_m = (mu as f32 + frac) * ti.step_m;
    if x_m <= 0.0 {
        return (0.0, 0.0);
    }
    let i = mu / ti.node_g;
    let r = mu - i * ti.node_g;
    let a = node(i);
    let b = node(i + 1);
    let t = (r as f32 + frac) * ti.inv_g;
    let dp = b[0] - a[0];
    let c3 = 10.0 * dp - 6.0 * a[1] - 4.0 * b[1] - 1.5 * a[2] + 0.5 * b[2];
    let c4 = -15.0 * dp + 8.0 * a[1] + 7.0 * b[1] + 1.5 * a[2] - b[2];
    let c5 = 6.0 * dp - 3.0 * (a[1] + b[1]) - 0.5 * (a[2] - b[2]);
    let v = a[0] + t * (a[1] + t * (0.5 * a[2] + t * (c3 + t * (c4 + t * c5))));
    let dv = a[1] + t * (a[2] + t * (3.0 * c3 + t * (4.0 * c4 + t * (5.0 * c5))));
    let (mut f, mut df) = (1.0f32, 0.0f32);
    if x_m < ti.ramp_m {
        let u = x_m / ti.ramp_m;
        let u2 = u * u;
        f = u2 * u * (10.0 - 15.0 * u + 6.0 * u2);
        df = 30.0 * u2 * (1.0 - 2.0 * u + u2) / ti.ramp_m;
    }
    if ti.ecc_on == 0 {
        return (f * v, ti.speed_mps * (df * v + f * dv * ti.inv_node_m));
    }
    let (e, de) = eccentricity(ti, n, j, ch);
    let ve = v + e;
    (
        f * ve,
        ti.speed_mps * (df * ve + f * (dv * ti.inv_node_m + de)),
    )
}

type V4 = [f32; 4];

/// WGSL `m * v` for a column-major 4×4 block: Σ_c column_c · v_c.
fn mat_vec(m: &[f32; 16], v: V4) -> V4 {
    let mut r = [0f32; 4];
    for (c, vc) in v.iter().enumerate() {
        for (k, rk) in r.iter_mut().enumerate() {
            *rk += m[4 * c + k] * vc;
        }
    }
    r
}

fn add(a: V4, b: V4) -> V4 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

/// Mirrors `band_step` in shaders/band.wgsl: sample `u` through a band channel's unit `cf`
/// (column-major, as [`super::band::BandChannels::units`] packs it) with states `s`; returns the new states
/// and the filtered sample.
pub fn band_step(cf: &[f32; 16], s: [f32; 4], u: f32) -> ([f32; 4], f32) {
    let (a, b) = (&cf[0..4], &cf[4..8]);
    let v0 = cf[8] * u + 2.0 * (a[2] * s[0] - a[3] * s[1]);
    let r0 = s[0] + ((a[0] * s[0] - a[1] * s[1]) + a[2] * u);
    let m0 = s[1] + ((a[1] * s[0] + a[0] * s[1]) + a[3] * u);
    let v1 = cf[9] * v0 + 2.0 * (b[2] * s[2] - b[3] * s[3]);
    let r1 = s[2] + ((b[0] * s[2] - b[1] * s[3]) + b[2] * v0);
    let m1 = s[3] + ((b[1] * s[2] + b[0] * s[3]) + b[3] * v0);
    ([r0, m0, r1, m1], v1)
}

fn kahan(sum: &mut V4, comp: &mut V4, v: V4) {
    for k in 0..4 {
        let y = v[k] - comp[k];
        let t = sum[k] + y;
        comp[k] = (t - sum[k]) - y;
        sum[k] = t;
    }
}

/// Mirrors the whole GPU pipeline for one job in f32 (nodes on demand instead of a ring, one
/// chunk for the whole run), mean squares only: [`simulate_bands`] without band sets or the
/// window covariance.
pub fn simulate(job: &RunJob) -> Result<RunOutput, GpuError> {
    simulate_bands(job, &[], false)
}

/// Mirrors the whole GPU pipeline for one job in f32 as a batch with `bands` and, with
/// `covariance`, the window covariance runs it: the kernel's outputs (the mirror pairs'
/// half-sums and half-differences with `covariance`, [`layout::output_pairs`]), their pair sums,
/// the band channels through [`band_step`] from the run's first step and their sums, written
/// into the sums buffer's image and formed by the host's code.
pub fn simulate_bands(
    job: &RunJob,
    bands: &[BandSet],
    covariance: bool,
) -> Result<RunOutput, GpuError> {
    let unsupported = |why: KernelLimit| GpuError::unsupported(0, why);
    let pairs = layout::output_pairs(&job.system, covariance);
    let sys: PackedSystem = layout::pack_system(&job.system, pairs).map_err(unsupported)?;
    let channels = super::schedule::check_bands(job, 0, bands, covariance)?;
    let class = layout::system_class(&job.system)
        .map_err(unsupported)?
        .with_pairs(covariance)
        .with_bands(channels.channel_count(), channels.pair_count());
    let bu = channels
        .units(bands, job.system.dt_s)
        .map_err(unsupported)?;
    let mut input = layout::pack_track_input_with(
        &job.track,
        job.speed_mps,
        job.system.dt_s,
        job.delays_m,
        super::schedule::wants_cross(job),
    );
    layout::set_eccentricity(
        &mut input.params,
        job.eccentricity.as_ref(),
        job.speed_mps,
        job.system.dt_s,
    );
    let ti = input.params;
    let (nb, pb, nw) = (
        sys.state_blocks as usize,
        sys.output_blocks as usize,
        sys.input_blocks as usize,
    );
    let (np, qb) = (class.outputs as usize, class.pair_blocks as usize);
    let (nz, zb, zqb) = (
        class.band_channels as usize,
        class.band_channel_blocks() as usize,
        class.band_pair_blocks() as usize,
    );
    let (gam, cm, dm) = (sys.gamma_offset(), sys.c_offset(), sys.d_offset());
    let plan = job.grid;
    let eval_end = layout::job_steps(job) as u32;
    let n_nodes = (layout::node_hi(&ti, eval_end) + 1).max(0) as usize;
    let nodes: Vec<[f32; 3]> = (0..n_nodes as u32).map(|i| input_node(&input, i)).collect();
    let cross: Vec<[f32; 3]> = (0..n_nodes as u32)
        .map(|i| input_node_of(&input, i, 1))
        .collect();
    let node = |i: u32| nodes[i as usize];
    let cross_node = |i: u32| cross[i as usize];
    let m = &sys.blocks;
    let mut x = vec![[0f32; 4]; nb];
    let mut xn = vec![[0f32; 4]; nb];
    let mut zf = vec![[0f32; 4]; nz];
    // The sums buffer's image for this run: per window `class.window_vec4s()` vec4, as the
    // kernel lays them out; and the window's Kahan pairs: outputs, pairs, band channels, band
    // pairs, in that order (the order of the buffer).
    let ws = class.window_vec4s() as usize;
    let mut image = vec![[0f32; 4]; plan.n_windows * ws];
    let blocks = pb + qb + zb + zqb;
    let mut acc = vec![([0f32; 4], [0f32; 4]); blocks];
    let (mut win, mut pos) = (0usize, 0usize);
    for n in 0..eval_end {
        let (mut w0, mut w1, mut w2) = ([0f32; 4], [0f32; 4], [0f32; 4]);
        for j in 0..4 {
            let (e, de) = wheel_input(&ti, &node, n, j);
            w0[j] = e;
            w1[j] = de;
        }
        if nw > 2 {
            for j in 0..2 {
                let (e, de) = wheel_input_of(&ti, &cross_node, n, j, 1);
                w2[j] = e;
                w2[j + 2] = de;
            }
        }
        let in_eval = n as usize >= plan.eval_start;
        if in_eval || nz > 0 {
            let mut y = vec![[0f32; 4]; pb];
            for (ob, yo) in y.iter_mut().enumerate() {
                let mut v = add(
                    mat_vec(&m[dm + nw * ob], w0),
                    mat_vec(&m[dm + nw * ob + 1], w1),
                );
                if nw > 2 {
                    v = add(v, mat_vec(&m[dm + nw * ob + 2], w2));
                }
                for (jb, xj) in x.iter().enumerate() {
                    v = add(v, mat_vec(&m[cm + ob * nb + jb], *xj));
                }
                *yo = v;
                if in_eval {
                    let (s, c) = &mut acc[ob];
                    kahan(s, c, v.map(|e| e * e));
                }
            }
            let mut z = vec![[0f32; 4]; zb];
            for (k, st) in zf.iter_mut().enumerate() {
                let cf = &bu[k];
                let o = cf[10] as usize;
                let (next, v) = band_step(cf, *st, y[o / 4][o % 4]);
                *st = next;
                z[k / 4][k % 4] = v;
            }
            if in_eval {
                let (mut pi, mut pj) = (0usize, 1usize);
                for q in 0..qb {
                    let mut dv = [0f32; 4];
                    for d2 in &mut dv {
                        if pj < np {
                            let d = y[pi / 4][pi % 4] - y[pj / 4][pj % 4];
                            *d2 = d * d;
                            pj += 1;
                            if pj == np {
                                pi += 1;
                                pj = pi + 1;
                            }
                        }
                    }
                    let (s, c) = &mut acc[pb + q];
                    kahan(s, c, dv);
                }
                for (k, zk) in z.iter().enumerate() {
                    let (s, c) = &mut acc[pb + qb + k];
                    kahan(s, c, zk.map(|e| e * e));
                }
                for q in 0..zqb {
                    let t = &bu[nz + q / 4][4 * (q % 4)..4 * (q % 4) + 4];
                    let mut dv = [0f32; 4];
                    for (d2, &e) in dv.iter_mut().zip(t) {
                        let ij = e as usize;
                        let (i, j) = (ij % 16, ij / 16);
                        let d = z[i / 4][i % 4] - z[j / 4][j % 4];
                        *d2 = d * d;
                    }
                    let (s, c) = &mut acc[pb + qb + zb + q];
                    kahan(s, c, dv);
                }
                pos += 1;
                if pos == plan.window_steps {
                    for (k, (s, c)) in acc.iter_mut().enumerate() {
                        image[win * ws + 2 * k] = std::mem::take(s);
                        image[win * ws + 2 * k + 1] = std::mem::take(c);
                    }
                    win += 1;
                    pos = 0;
                }
            }
        }
        for (ib, xi) in xn.iter_mut().enumerate() {
            *xi = add(
                add(x[ib], mat_vec(&m[gam + nw * ib], w0)),
                mat_vec(&m[gam + nw * ib + 1], w1),
            );
            if nw > 2 {
                *xi = add(*xi, mat_vec(&m[gam + nw * ib + 2], w2));
            }
        }
        for (jb, xj) in x.iter().enumerate() {
            for (ib, xi) in xn.iter_mut().enumerate() {
                *xi = add(*xi, mat_vec(&m[ib * nb + jb], *xj));
            }
        }
        std::mem::swap(&mut x, &mut xn);
    }
    let run = layout::Run {
        eval_start: plan.eval_start as u32,
        eval_end,
        window_steps: plan.window_steps as u32,
        n_windows: plan.n_windows as u32,
        live: 1,
        ..layout::Run::default()
    };
    let bits: &[u32] = bytemuck::cast_slice(&image);
    super::readback::window_outputs(job, 0, covariance, run, bits, bands)
}
