//! Systems with more outputs than the step kernel takes (4 · [`layout::PB_MAX`] = 8) run as
//! several parts: each part is the same run with the same Φ, Γ and track, and at most 8 rows of
//! C̃ and D̃ (points 0–7, 8–15, …), so the state recursion is integrated once per part and the
//! parts' mean squares are joined back in point order. A run of the 20-DOF model (14 points)
//! therefore costs two runs of 8 outputs on the GPU; the first part computes the paper's points
//! exactly as before. The GPU-for-fleets issue may widen the kernel instead.
//!
//! Owns only the split and the join (pure data); [`super::GpuContext::run_batches`] and
//! [`super::mirror::simulate`] use it, so the mirror follows the GPU part for part.

use std::collections::HashMap;
use std::sync::Arc;

use super::{layout, GpuError};
use crate::engine::{DiscreteSystem, RunJob, RunOutput};

/// Most outputs one part has.
pub const PART_OUTPUTS: usize = 4 * layout::PB_MAX;

/// The parts of a list of jobs: `jobs` with each job's parts adjacent, in job order.
pub struct Parts {
    pub jobs: Vec<RunJob>,
    /// The caller's job index of each part.
    pub owner: Vec<usize>,
}

/// The system of outputs `rows` of `sys`.
fn rows_of(sys: &DiscreteSystem, rows: std::ops::Range<usize>) -> DiscreteSystem {
    let mut s = sys.clone();
    s.c = sys.c.rows(rows.start, rows.len()).into_owned();
    s.d = sys.d.rows(rows.start, rows.len()).into_owned();
    s
}

/// The output ranges of a system with `p` outputs.
fn ranges(p: usize) -> Vec<std::ops::Range<usize>> {
    (0..p.div_ceil(PART_OUTPUTS).max(1))
        .map(|k| k * PART_OUTPUTS..((k + 1) * PART_OUTPUTS).min(p))
        .collect()
}

/// Splits every job with more than [`PART_OUTPUTS`] outputs; a job with fewer is its own one
/// part. Parts of runs that share a system share the part systems (one `Arc` each), so they
/// still group by system on the GPU.
pub fn split(jobs: &[RunJob]) -> Parts {
    let mut cache: HashMap<*const DiscreteSystem, Vec<Arc<DiscreteSystem>>> = HashMap::new();
    let mut out = Parts {
        jobs: Vec::with_capacity(jobs.len()),
        owner: Vec::with_capacity(jobs.len()),
    };
    for (i, job) in jobs.iter().enumerate() {
        let p = job.system.n_outputs();
        if p <= PART_OUTPUTS {
            out.jobs.push(job.clone());
            out.owner.push(i);
            continue;
        }
        let systems = cache.entry(Arc::as_ptr(&job.system)).or_insert_with(|| {
            ranges(p)
                .into_iter()
                .map(|r| Arc::new(rows_of(&job.system, r)))
                .collect()
        });
        for s in systems.iter() {
            let mut part = job.clone();
            part.system = s.clone();
            out.jobs.push(part);
            out.owner.push(i);
        }
    }
    out
}

impl Parts {
    /// An error about part `run` made about its job.
    pub fn remap(&self, e: GpuError) -> GpuError {
        let job = |run: usize| self.owner.get(run).copied().unwrap_or(run);
        match e {
            GpuError::Unsupported { run, why } => GpuError::Unsupported { run: job(run), why },
            GpuError::Truncated {
                run,
                done,
                expected,
                budget,
            } => GpuError::Truncated {
                run: job(run),
                done,
                expected,
                budget,
            },
            GpuError::NotWritten { run, window } => GpuError::NotWritten {
                run: job(run),
                window,
            },
            GpuError::Diverged { run, window, t_s } => GpuError::Diverged {
                run: job(run),
                window,
                t_s,
            },
            other => other,
        }
    }
}

/// Joins the outputs of parts back into their jobs as the parts arrive in order.
pub struct Joiner<'a> {
    parts: &'a Parts,
    /// The job being joined and the parts seen of it.
    current: Option<(usize, RunOutput)>,
}

impl<'a> Joiner<'a> {
    pub fn new(parts: &'a Parts) -> Self {
        Self {
            parts,
            current: None,
        }
    }

    /// Takes the outputs of parts `first..first + outputs.len()`; returns the jobs completed by
    /// them (first job index, outputs), a contiguous run of jobs.
    pub fn add(
        &mut self,
        first: usize,
        outputs: Vec<RunOutput>,
    ) -> Option<(usize, Vec<RunOutput>)> {
        let mut done: Vec<RunOutput> = Vec::new();
        let mut first_done = None;
        let n = self.parts.jobs.len();
        for (k, out) in outputs.into_iter().enumerate() {
            let part = first + k;
            let job = self.parts.owner[part];
            match &mut self.current {
                Some((j, acc)) if *j == job => {
                    for (a, b) in acc.mean_square.iter_mut().zip(out.mean_square) {
                        a.extend(b);
                    }
                }
                _ => self.current = Some((job, out)),
            }
            let last_part = part + 1 == n || self.parts.owner[part + 1] != job;
            if last_part {
                let (j, o) = self.current.take().expect("a job is being joined");
                first_done.get_or_insert(j);
                done.push(o);
            }
        }
        first_done.map(|f| (f, done))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_split_into_parts_of_at_most_eight_and_cover_every_point() {
        assert_eq!(ranges(4), vec![0..4]);
        assert_eq!(ranges(8), vec![0..8]);
        assert_eq!(ranges(14), vec![0..8, 8..14]);
        assert_eq!(ranges(17), vec![0..8, 8..16, 16..17]);
    }
}
