//! The host's side of a batch's results: the read-back step counters and Kahan pairs checked
//! and turned into each run's mean squares and covariances. Pure CPU code (no device), shared
//! by the GPU engine, its f32 mirror and the host-share bench.

use super::layout::POISON_BITS;
use super::schedule::Schedule;
use super::GpuError;
use crate::engine::band::BandSet;
use crate::engine::{RunJob, RunOutput};

/// What the plan assumed of the subgroups: (runs per fleet workgroup).
fn plan_subgroups(plan: &Schedule) -> u32 {
    plan.fleet_wg_runs
}

/// Checks the step counters and turns the read-back Kahan pairs (`sums`, `status`: the batch's
/// buffers as u32) into mean squares (and covariances), runs
/// in parallel (a batch of 65,536 14-point runs has ~1.7 million windows); the error reported
/// is that of the first failing run in job order.
pub fn collect_outputs(
    jobs: &[RunJob],
    first_run: usize,
    plan: &Schedule,
    sums: &[u32],
    status: &[u32],
) -> Result<Vec<RunOutput>, GpuError> {
    use rayon::prelude::*;
    let results: Vec<Result<RunOutput, GpuError>> = jobs
        .par_iter()
        .enumerate()
        .map(|(i, job)| {
            let run = first_run + i;
            let slot = plan.slot_of_job[i] as usize;
            let r = plan.runs[slot];
            let (done, budget_hits) = (status[2 * slot] as u64, status[2 * slot + 1]);
            let expected = r.eval_end as u64;
            if budget_hits >> 16 != 0 {
                return Err(GpuError::SubgroupLayout {
                    run,
                    sizes: format!("{:?}", plan_subgroups(plan)),
                });
            }
            if done != expected || budget_hits != 0 {
                return Err(GpuError::Truncated {
                    run,
                    done,
                    expected,
                    budget: if budget_hits != 0 {
                        " and exhausted the software device's loop budget"
                    } else {
                        ""
                    },
                });
            }
            window_outputs(job, run, plan.covariance, r, sums, &plan.bands)
        })
        .collect();
    results.into_iter().collect()
}

/// One run's mean squares and, where the kernel accumulated them, its window covariance from
/// the read-back Kahan pairs: `E[y_q²]` = (sum − compensation) / samples, and from the pair sums
/// D_ij = `E[(y_i − y_j)²]`, in f64, `E[y_i y_j]` = (`E[y_i²]` + `E[y_j²]` − D_ij) / 2 (its diagonal is
/// the mean squares bit for bit); likewise each band set's covariance from its channels' and
/// their pairs' sums ([`super::band::BandChannels::covariance`]). `sums` is the sums buffer (as
/// u32) with this run's windows from `r.sums_offset`: the kernels' or the f32 mirror's image
/// of it ([`super::mirror::simulate_bands`]).
pub(super) fn window_outputs(
    job: &RunJob,
    run: usize,
    covariance: bool,
    r: super::layout::Run,
    sums: &[u32],
    bands: &[BandSet],
) -> Result<RunOutput, GpuError> {
    let p = job.system.n_outputs();
    let pairs = super::layout::output_pairs(&job.system, covariance);
    let channels = super::schedule::check_bands(job, run, bands, covariance)?;
    let class = super::layout::system_class(&job.system)
        .map_err(|e| GpuError::unsupported(run, e))?
        .with_pairs(covariance)
        .with_bands(channels.channel_count(), channels.pair_count());
    let (pb, qb, zb) = (
        class.output_blocks as usize,
        class.pair_blocks as usize,
        class.band_channel_blocks() as usize,
    );
    let ws = class.window_vec4s() as usize;
    let inv = 1.0 / r.window_steps as f64;
    let n_pairs = super::layout::pair_count(class.outputs) as usize;
    let basis = (!pairs.is_empty()).then(|| super::layout::PointsBasis::new(p, pairs));
    let mut mean_square = Vec::with_capacity(r.n_windows as usize);
    let mut cov_rows = Vec::with_capacity(if covariance { r.n_windows as usize } else { 0 });
    let mut band_covariance: Vec<Vec<Vec<f64>>> = bands
        .iter()
        .map(|_| Vec::with_capacity(r.n_windows as usize))
        .collect();
    for w in 0..r.n_windows as usize {
        let base = r.sums_offset as usize + w * ws;
        let value = |block: usize, k: usize| -> Result<f64, GpuError> {
            let b = base + 2 * block;
            let (sb, cb) = (sums[4 * b + k], sums[4 * (b + 1) + k]);
            if sb == POISON_BITS || cb == POISON_BITS {
                return Err(GpuError::NotWritten { run, window: w });
            }
            let v = (f32::from_bits(sb) as f64 - f32::from_bits(cb) as f64) * inv;
            if !v.is_finite() {
                let end = job.grid.eval_start + (w + 1) * job.grid.window_steps;
                return Err(GpuError::Diverged {
                    run,
                    window: w,
                    t_s: end as f64 * job.system.dt_s,
                });
            }
            Ok(v)
        };
        let mut row = (0..p)
            .map(|q| value(q / 4, q % 4))
            .collect::<Result<Vec<f64>, _>>()?;
        if covariance {
            let d = (0..n_pairs)
                .map(|k| value(pb + k / 4, k % 4))
                .collect::<Result<Vec<f64>, _>>()?;
            let mut cov = Vec::with_capacity(crate::engine::pair_count(p));
            let mut k = 0;
            for (i, j) in crate::engine::pairs(p) {
                if i == j {
                    cov.push(row[i]);
                } else {
                    cov.push(0.5 * (row[i] + row[j] - d[k]));
                    k += 1;
                }
            }
            // The kernels' outputs are the mirror pairs' half-sums and half-differences.
            let cov = match &basis {
                Some(b) => b.covariance(&cov),
                None => cov,
            };
            for (q, v) in row.iter_mut().enumerate() {
                *v = cov[crate::engine::pair_index(p, q, q)];
            }
            cov_rows.push(cov);
        }
        if !bands.is_empty() {
            let ms = (0..class.band_channels as usize)
                .map(|c| value(pb + qb + c / 4, c % 4))
                .collect::<Result<Vec<f64>, _>>()?;
            let d = (0..class.band_pairs as usize)
                .map(|k| value(pb + qb + zb + k / 4, k % 4))
                .collect::<Result<Vec<f64>, _>>()?;
            for (set, cov) in channels
                .covariance(bands, basis.as_ref(), &ms, &d)
                .into_iter()
                .enumerate()
            {
                band_covariance[set].push(cov);
            }
        }
        mean_square.push(row);
    }
    Ok(RunOutput {
        mean_square,
        covariance: covariance.then_some(cov_rows),
        band_covariance,
    })
}
