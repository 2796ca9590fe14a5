//! One block of the batched engine: up to L runs, one per lane, stepped together: runs of one
//! system (coefficients broadcast) or of several systems of one shape (per-lane coefficients).
//!
//! Owns: the step loop over input chunks, the per-lane bookkeeping (evaluation start, RMS
//! windows, divergence checks, cancellation) and the dispatch to a compiled (kernel, instruction
//! set, lanes, output group, input width) combination. It must not group runs or choose
//! kernels: the backend hands it the kernels and the runs.

use super::band::BandBank;
use super::input::{fill_chunk, NodeInput, CHUNK_STEPS};
use super::kernels::{Dense, Kern, Modal};
#[cfg(target_arch = "x86_64")]
use super::simd::Avx2;
use super::simd::{Isa, Portable, Simd};
use crate::engine::band::BandSet;
use crate::engine::reference::{diverged, CHECK_EVERY_STEPS};
use crate::engine::{EngineError, RunJob, RunOutput};
use crate::model::Inputs;

/// A block checks for a cancellation request every this many steps (a multiple of
/// [`CHUNK_STEPS`]; ~1 ms of work).
const CANCEL_CHECK_STEPS: usize = 64 * CHUNK_STEPS;

/// (job index, its result) of one real lane.
pub(super) type LaneResult = (usize, Result<RunOutput, EngineError>);

/// What a block accumulates besides the mean squares: the window covariance, and the window
/// covariance of each band set's band-passed points.
#[derive(Clone, Copy)]
pub(super) struct Accumulate<'a> {
    pub covariance: bool,
    pub bands: &'a [BandSet],
}

/// The lane whose input lane `l` of `lanes` takes: the first with the same input
/// ([`RunJob::same_input`]), `l` itself where none before it has.
pub(super) fn input_source(lanes: &[&RunJob], l: usize) -> usize {
    (0..l).find(|&e| lanes[e].same_input(lanes[l])).unwrap_or(l)
}

/// Integrates up to L runs (`idx` into `jobs`) with kernel `k` (lane l steps run `idx[l]`);
/// one lane each, the rest padded with copies of the last. Returns (job index, result) for the
/// real runs.
#[inline(always)]
fn run_block<K: Kern<W>, A: Simd, const L: usize, const P: usize, const W: usize>(
    simd: A,
    k: &K,
    jobs: &[RunJob],
    idx: &[usize],
    what: Accumulate,
) -> Vec<LaneResult> {
    let covariance = what.covariance;
    let lane_job: [&RunJob; L] = std::array::from_fn(|l| &jobs[idx[l.min(idx.len() - 1)]]);
    let dt = lane_job[0].system.dt_s;
    let inputs_of = Inputs::from_count(W / 2).expect("4, 6 or 8 inputs");
    // Lanes that see the same input (the runs of one realization under other dampings, and the
    // padding) take it from the first lane that has it: the input is synthesised once per
    // block and input, with the arithmetic each lane would have done alone.
    let source: [usize; L] = std::array::from_fn(|l| input_source(&lane_job, l));
    let mut inputs: Vec<Option<NodeInput>> = lane_job
        .iter()
        .enumerate()
        .map(|(l, j)| {
            (source[l] == l).then(|| {
                NodeInput::with_inputs(&j.track, j.speed_mps, dt, j.delays_m, inputs_of)
                    .with_eccentricity(j.eccentricity.as_ref())
            })
        })
        .collect();
    let end: [usize; L] = std::array::from_fn(|l| {
        let p = lane_job[l].grid;
        p.eval_start + p.n_windows * p.window_steps
    });
    let n_max = end.iter().copied().max().unwrap_or(0);
    let p_out = k.outputs();
    let ns = k.state_len();
    let mut z = vec![[0.0f64; L]; ns];
    let mut scratch = vec![[0.0f64; L]; ns];
    // The squares (padded to whole output groups), then the products y_i·y_j, i < j.
    let p_pad = p_out.div_ceil(P) * P;
    let n_cross = if covariance {
        p_out * (p_out - 1) / 2
    } else {
        0
    };
    let mut acc = vec![[0.0f64; L]; p_pad + n_cross];
    let mut sums: Vec<Vec<Vec<f64>>> = lane_job
        .iter()
        .map(|j| vec![vec![0.0; p_out]; j.grid.n_windows])
        .collect();
    let mut cross: Vec<Vec<Vec<f64>>> = lane_job
        .iter()
        .map(|j| vec![vec![0.0; n_cross]; j.grid.n_windows])
        .collect();
    // The band filters see every sample from the first: the outputs are formed at every step
    // and kept for them.
    let mut bank = BandBank::<L>::new(what.bands, dt);
    let mut y_all = if bank.is_empty() {
        Vec::new()
    } else {
        vec![[0.0f64; L]; p_out]
    };
    let mut band_sums: Vec<Vec<Vec<Vec<f64>>>> = lane_job
        .iter()
        .map(|j| vec![Vec::new(); j.grid.n_windows])
        .collect();
    let mut mask = [0.0f64; L];
    let mut err: [Option<f64>; L] = [None; L];
    let mut wbuf = [[[0.0f64; L]; W]; CHUNK_STEPS];

    // Bookkeeping at sample boundary s (steps < s done, z = x̃_s), lane by lane.
    let mut events = |s: usize,
                      z: &[[f64; L]],
                      acc: &mut [[f64; L]],
                      bank: &mut BandBank<L>,
                      mask: &mut [f64; L],
                      err: &mut [Option<f64>; L]| {
        for l in 0..L {
            let grid = lane_job[l].grid;
            if err[l].is_some() || s > end[l] {
                continue;
            }
            if s == grid.eval_start {
                mask[l] = 1.0;
            }
            if s > grid.eval_start && (s - grid.eval_start).is_multiple_of(grid.window_steps) {
                let win = (s - grid.eval_start) / grid.window_steps - 1;
                for q in 0..p_out {
                    sums[l][win][q] = acc[q][l];
                    acc[q][l] = 0.0;
                }
                for k in 0..n_cross {
                    cross[l][win][k] = acc[p_pad + k][l];
                    acc[p_pad + k][l] = 0.0;
                }
                band_sums[l][win] = bank.take(l);
            }
            if s == end[l] {
                mask[l] = 0.0;
            }
            if s > 0 && s.is_multiple_of(CHECK_EVERY_STEPS) && diverged(&k.physical(z, l)) {
                err[l] = Some((s - 1) as f64 * dt);
            } else if s == end[l]
                && (diverged(&k.physical(z, l)) || !sums[l].iter().flatten().all(|v| v.is_finite()))
            {
                err[l] = Some(grid.n_steps as f64 * dt);
            }
        }
    };
    let next_event = |s: usize, err: &[Option<f64>; L]| -> usize {
        let mut e = usize::MAX;
        for l in 0..L {
            if err[l].is_some() || s >= end[l] {
                continue;
            }
            let grid = lane_job[l].grid;
            let window = if s < grid.eval_start {
                grid.eval_start
            } else {
                grid.eval_start
                    + ((s - grid.eval_start) / grid.window_steps + 1) * grid.window_steps
            };
            let check = (s / CHECK_EVERY_STEPS + 1) * CHECK_EVERY_STEPS;
            e = e.min(window).min(check).min(end[l]);
        }
        e
    };

    events(0, &z, &mut acc, &mut bank, &mut mask, &mut err);
    let mut n0 = 0;
    while n0 < n_max {
        if n0 % CANCEL_CHECK_STEPS == 0 {
            if let Some(signal) = crate::engine::cancel::requested() {
                return idx
                    .iter()
                    .map(|&run| (run, Err(EngineError::Cancelled { signal })))
                    .collect();
            }
        }
        let n1 = (n0 + CHUNK_STEPS).min(n_max);
        let wb = &mut wbuf[..n1 - n0];
        for (l, inp) in inputs.iter_mut().enumerate() {
            if let Some(inp) = inp {
                fill_chunk::<A, L, W>(simd, inp, n0, wb, l);
            }
        }
        for (l, &from) in source.iter().enumerate() {
            if from != l {
                for w in wb.iter_mut() {
                    for v in w.iter_mut() {
                        v[l] = v[from];
                    }
                }
            }
        }
        let mut s = n0;
        while s < n1 {
            let e = next_event(s, &err).min(n1);
            let seg = &wbuf[s - n0..e - n0];
            if !bank.is_empty() {
                // Outputs at every step (masked sums add exact zeros outside the windows).
                for w in seg {
                    k.step::<A, L, P, true>(
                        simd,
                        &mut z,
                        &mut scratch,
                        w,
                        &mask,
                        &mut acc,
                        &mut y_all,
                    );
                    bank.step(simd, &y_all, &mask);
                }
            } else if mask.iter().any(|&m| m != 0.0) {
                for w in seg {
                    k.step::<A, L, P, true>(
                        simd,
                        &mut z,
                        &mut scratch,
                        w,
                        &mask,
                        &mut acc,
                        &mut [],
                    );
                }
            } else {
                for w in seg {
                    k.step::<A, L, P, false>(
                        simd,
                        &mut z,
                        &mut scratch,
                        w,
                        &mask,
                        &mut acc,
                        &mut [],
                    );
                }
            }
            s = e;
            events(s, &z, &mut acc, &mut bank, &mut mask, &mut err);
        }
        n0 = n1;
    }

    idx.iter()
        .enumerate()
        .map(|(l, &run)| {
            let r = match err[l] {
                Some(t_s) => Err(EngineError::Diverged { run, t_s }),
                None => {
                    let inv = 1.0 / lane_job[l].grid.window_steps as f64;
                    let mean_square: Vec<Vec<f64>> = sums[l]
                        .iter()
                        .map(|s| s.iter().map(|v| v * inv).collect())
                        .collect();
                    // Packed upper triangle: the diagonal is the mean square itself.
                    let covariance = covariance.then(|| {
                        mean_square
                            .iter()
                            .zip(&cross[l])
                            .map(|(ms, c)| {
                                let mut off = c.iter();
                                crate::engine::pairs(p_out)
                                    .map(|(i, j)| {
                                        if i == j {
                                            ms[i]
                                        } else {
                                            off.next().expect("one product per pair") * inv
                                        }
                                    })
                                    .collect()
                            })
                            .collect()
                    });
                    // Per set and window, from per window and set.
                    let band_covariance = (0..what.bands.len())
                        .map(|b| {
                            band_sums[l]
                                .iter()
                                .map(|w| w[b].iter().map(|v| v * inv).collect())
                                .collect()
                        })
                        .collect();
                    Ok(RunOutput {
                        mean_square,
                        covariance,
                        band_covariance,
                    })
                }
            };
            (run, r)
        })
        .collect()
}

/// The compiled (instruction set, lanes, output group) combinations of one block kind, each
/// instruction set in a module of its own: rustc compiles a module's generic instances as one
/// codegen unit, so the block kinds (one system per block, several) and instruction sets build
/// in parallel.
macro_rules! block_variants {
    ($kind:ident) => {
        mod $kind {
            #[cfg(target_arch = "x86_64")]
            use super::Avx2;
            use super::{run_block, Accumulate, Isa, Kern, LaneResult, Portable, RunJob};

            #[cfg(target_arch = "x86_64")]
            mod avx2 {
                use super::{run_block, Accumulate, Avx2, Kern, LaneResult, RunJob};

                /// [`run_block`] compiled with AVX2 and FMA enabled (the intrinsics inline into
                /// it); callers hold the token that proves the CPU has them.
                #[target_feature(enable = "avx2,fma")]
                pub(super) fn run<K: Kern<W>, const L: usize, const P: usize, const W: usize>(
                    simd: Avx2,
                    k: &K,
                    jobs: &[RunJob],
                    idx: &[usize],
                    cov: Accumulate,
                ) -> Vec<LaneResult> {
                    run_block::<K, Avx2, L, P, W>(simd, k, jobs, idx, cov)
                }
            }

            mod portable {
                use super::{run_block, Accumulate, Kern, LaneResult, Portable, RunJob};

                #[inline(never)]
                pub(super) fn run<K: Kern<W>, const L: usize, const P: usize, const W: usize>(
                    k: &K,
                    jobs: &[RunJob],
                    idx: &[usize],
                    cov: Accumulate,
                ) -> Vec<LaneResult> {
                    run_block::<K, Portable, L, P, W>(Portable, k, jobs, idx, cov)
                }
            }

            /// Runs one block of L lanes with kernel `k` on instruction set `isa`.
            pub(super) fn lanes<K: Kern<W>, const L: usize, const W: usize>(
                isa: Isa,
                k: &K,
                jobs: &[RunJob],
                idx: &[usize],
                cov: Accumulate,
            ) -> Vec<LaneResult> {
                let small = k.outputs() <= 4;
                match isa {
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx2Fma => {
                        let simd = Avx2::new().expect(
                            "Isa::Avx2Fma is only chosen where the CPU has AVX2 and FMA \
                             (Isa::detect, BatchedBackend::with_isa)",
                        );
                        // SAFETY: `avx2::run` needs AVX2 and FMA, which the token `simd`
                        // proves the CPU has.
                        unsafe {
                            if small {
                                avx2::run::<K, L, 4, W>(simd, k, jobs, idx, cov)
                            } else {
                                avx2::run::<K, L, 8, W>(simd, k, jobs, idx, cov)
                            }
                        }
                    }
                    _ => {
                        if small {
                            portable::run::<K, L, 4, W>(k, jobs, idx, cov)
                        } else {
                            portable::run::<K, L, 8, W>(k, jobs, idx, cov)
                        }
                    }
                }
            }
        }
    };
}

block_variants!(shared);
block_variants!(per_lane);

/// A kernel for one system that can also be laid out per lane for a block of several systems
/// of its shape.
pub(super) trait Lanewise<const W: usize>: Kern<W> + Sized {
    /// Lane l steps `ks[l]`.
    fn lanes_of<const L: usize>(ks: &[&Self; L]) -> impl Kern<W>;
}

impl<const W: usize> Lanewise<W> for Modal<W> {
    fn lanes_of<const L: usize>(ks: &[&Self; L]) -> impl Kern<W> {
        Modal::lanes(ks)
    }
}

impl<const W: usize> Lanewise<W> for Dense<W> {
    fn lanes_of<const L: usize>(ks: &[&Self; L]) -> impl Kern<W> {
        Dense::lanes(ks)
    }
}

/// Runs one block of `lanes` (4 or 8) lanes, with the window covariance if `covariance`: run
/// `idx[i]` with kernel `ks[i]` (one kernel for
/// all: broadcast coefficients; several of one shape: per-lane coefficients, the same
/// arithmetic per lane). Short blocks are padded with copies of the last run.
pub(super) fn dispatch<K: Lanewise<W>, const W: usize>(
    isa: Isa,
    lanes: usize,
    ks: &[&K],
    jobs: &[RunJob],
    idx: &[usize],
    covariance: Accumulate,
) -> Vec<LaneResult> {
    assert_eq!(ks.len(), idx.len(), "one kernel per run");
    let shared = ks.iter().all(|k| std::ptr::eq(*k, ks[0]));
    match (lanes, shared) {
        (8, true) => shared::lanes::<K, 8, W>(isa, ks[0], jobs, idx, covariance),
        (_, true) => shared::lanes::<K, 4, W>(isa, ks[0], jobs, idx, covariance),
        (8, false) => {
            let lane_ks: [&K; 8] = std::array::from_fn(|l| ks[l.min(ks.len() - 1)]);
            let k = K::lanes_of(&lane_ks);
            per_lane::lanes::<_, 8, W>(isa, &k, jobs, idx, covariance)
        }
        (_, false) => {
            let lane_ks: [&K; 4] = std::array::from_fn(|l| ks[l.min(ks.len() - 1)]);
            let k = K::lanes_of(&lane_ks);
            per_lane::lanes::<_, 4, W>(isa, &k, jobs, idx, covariance)
        }
    }
}
