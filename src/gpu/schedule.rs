//! Planning a batch on the host: grouping runs by system, laying out slots, track inputs and
//! sums,
//! and cutting time into dispatches. Pure data, no device: the context uploads and encodes it.

use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;

use super::layout::{
    self, Dispatch, PackedSystem, Run, TrackInput, LINES_PER_DISPATCH, NB_MAX, WORKGROUP,
};
use super::GpuError;
use crate::engine::{DiscreteSystem, RunJob};

/// Runs of one (NB, PB) class: one step dispatch per chunk covers its workgroups.
#[derive(Debug, Clone, PartialEq)]
pub struct Class {
    pub nb: u32,
    pub pb: u32,
    pub wg_first: u32,
    pub wg_count: u32,
}

/// One dispatch in encode order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Op {
    /// The node kernel: `workgroups` workgroups, uniform entry `entry`.
    Nodes { entry: u32, workgroups: u32 },
    /// The step kernel of class `class`.
    Step {
        entry: u32,
        class: u32,
        workgroups: u32,
    },
}

/// Everything the device needs for one batch.
#[derive(Debug, Clone)]
pub struct Schedule {
    pub track_inputs: Vec<TrackInput>,
    pub line_phase: Vec<[u32; 4]>,
    pub line_amp: Vec<[f32; 4]>,
    pub runs: Vec<Run>,
    pub matrices: Vec<[f32; 16]>,
    pub classes: Vec<Class>,
    /// Runs per step-kernel workgroup.
    pub step_wg: u32,
    /// Slot of each job of the batch.
    pub slot_of_job: Vec<u32>,
    /// vec4s in the sums buffer.
    pub sums_len: u32,
    pub chunk_steps: u32,
    pub total_steps: u32,
    pub node_ring: u32,
    pub node_new: u32,
    pub dispatches: Vec<Dispatch>,
    pub ops: Vec<Op>,
}

impl Schedule {
    pub fn slots(&self) -> usize {
        self.runs.len()
    }
}

/// Systems are the same when they are the same `Arc` or equal in every matrix and step.
fn same_system(a: &Arc<DiscreteSystem>, b: &Arc<DiscreteSystem>) -> bool {
    Arc::ptr_eq(a, b)
        || (a.dt_s == b.dt_s && a.phi == b.phi && a.gamma == b.gamma && a.c == b.c && a.d == b.d)
}

/// Checks what the kernels need of one job (`run` is its index in the caller's slice).
pub fn check_job(job: &RunJob, run: usize) -> Result<(u32, u32), GpuError> {
    let unsupported = |why: String| GpuError::Unsupported { run, why };
    let class = layout::system_class(&job.system).map_err(unsupported)?;
    let p = job.grid;
    let steps = layout::job_steps(job);
    if p.window_steps == 0 || p.n_windows == 0 || steps > p.n_steps {
        return Err(unsupported(format!("inconsistent run plan {p:?}")));
    }
    if steps >= (1 << 24) {
        return Err(unsupported(format!(
            "{steps} steps: the GPU engine indexes steps exactly in f32, up to 2^24"
        )));
    }
    if !(job.speed_mps > 0.0 && job.speed_mps.is_finite()) {
        return Err(unsupported(format!("speed {} m/s", job.speed_mps)));
    }
    if job.delays_m.iter().any(|d| !d.is_finite()) {
        return Err(unsupported(format!("delays {:?} m", job.delays_m)));
    }
    let k = job.track.omega_rad_m.len();
    if job.track.amp_m.len() != k || job.track.phase_rad.len() != k {
        return Err(unsupported("track line arrays of unequal length".into()));
    }
    Ok(class)
}

/// The per-job share of each buffer, for sizing batches (an upper bound: no sharing assumed).
pub fn job_bytes(job: &RunJob, class: (u32, u32)) -> [u64; 4] {
    let input = layout::pack_track_input(&job.track, job.speed_mps, job.system.dt_s, job.delays_m);
    let l = layout::steps_per_dispatch(1, 1, 1);
    let lines = 16 * job.track.omega_rad_m.len() as u64;
    let nodes = 16 * layout::node_ring(&input.params, l) as u64;
    let sums = 32 * (job.grid.n_windows as u64) * class.1 as u64;
    let state = 16 * NB_MAX as u64;
    [lines, nodes, sums, state]
}

/// Splits `jobs` into consecutive batches that respect `max_runs` and the buffer and dispatch
/// limits.
pub fn split_batches(
    jobs: &[RunJob],
    max_runs: usize,
    step_wg: u32,
    limits: &wgpu::Limits,
) -> Result<Vec<Range<usize>>, GpuError> {
    let cap = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size)
        .min(u32::MAX as u64);
    // Padding to whole workgroups at most doubles the slots of a batch of distinct systems.
    let max_slots = limits.max_compute_workgroups_per_dimension as u64 * step_wg as u64 / 2;
    let mut out = Vec::new();
    let mut start = 0;
    let mut acc = [0u64; 4];
    for (i, job) in jobs.iter().enumerate() {
        let class = check_job(job, i)?;
        let b = job_bytes(job, class);
        if b.iter().any(|&v| v > cap) {
            return Err(GpuError::Unsupported {
                run: i,
                why: format!("one run needs {b:?} bytes of buffers, over this adapter's {cap}"),
            });
        }
        let n = i - start;
        let fits = n < max_runs
            && (n as u64 + 1) * step_wg as u64 <= max_slots
            && acc.iter().zip(&b).all(|(a, v)| a + v <= cap);
        if !fits {
            out.push(start..i);
            start = i;
            acc = [0; 4];
        }
        for (a, v) in acc.iter_mut().zip(&b) {
            *a += v;
        }
    }
    if start < jobs.len() {
        out.push(start..jobs.len());
    }
    Ok(out)
}

impl Schedule {
    /// Lays out `jobs` (indices in errors count from `first_run`) in workgroups of `step_wg`
    /// runs. `chunk_steps` overrides the budget-derived dispatch length.
    pub fn new(
        jobs: &[RunJob],
        first_run: usize,
        step_wg: u32,
        chunk_steps: Option<u32>,
    ) -> Result<Self, GpuError> {
        // Unique systems, in order of first use, with their runs.
        let mut systems: Vec<(Arc<DiscreteSystem>, PackedSystem, Vec<usize>)> = Vec::new();
        for (i, job) in jobs.iter().enumerate() {
            check_job(job, first_run + i)?;
            match systems.iter_mut().find(|s| same_system(&s.0, &job.system)) {
                Some(s) => s.2.push(i),
                None => {
                    let packed =
                        layout::pack_system(&job.system).map_err(|why| GpuError::Unsupported {
                            run: first_run + i,
                            why,
                        })?;
                    systems.push((job.system.clone(), packed, vec![i]));
                }
            }
        }
        // Unique track inputs: same track (by Arc), speed, step and delays.
        let mut track_inputs = Vec::new();
        let mut line_phase = Vec::new();
        let mut line_amp = Vec::new();
        let mut input_of_job = Vec::with_capacity(jobs.len());
        let mut seen: HashMap<(usize, u64, u64, [u64; 4]), u32> = HashMap::new();
        for job in jobs {
            let key = (
                Arc::as_ptr(&job.track) as usize,
                job.speed_mps.to_bits(),
                job.system.dt_s.to_bits(),
                job.delays_m.map(f64::to_bits),
            );
            let idx = *seen.entry(key).or_insert_with(|| {
                let mut input = layout::pack_track_input(
                    &job.track,
                    job.speed_mps,
                    job.system.dt_s,
                    job.delays_m,
                );
                input.params.line_offset = line_phase.len() as u32;
                line_phase.extend_from_slice(&input.phase);
                line_amp.extend_from_slice(&input.amp);
                track_inputs.push(input.params);
                track_inputs.len() as u32 - 1
            });
            input_of_job.push(idx);
        }
        // Slots: class by class, system by system, each system padded to whole workgroups.
        let mut class_keys: Vec<(u32, u32)> = systems.iter().map(|s| (s.1.nb, s.1.pb)).collect();
        class_keys.sort_unstable();
        class_keys.dedup();
        let mut runs = Vec::new();
        let mut matrices = Vec::new();
        let mut classes = Vec::new();
        let mut slot_of_job = vec![0u32; jobs.len()];
        let mut sums_len = 0u32;
        for &(nb, pb) in &class_keys {
            let wg_first = runs.len() as u32 / step_wg;
            for (_, packed, members) in systems.iter().filter(|s| (s.1.nb, s.1.pb) == (nb, pb)) {
                let mat_offset = matrices.len() as u32;
                matrices.extend_from_slice(&packed.blocks);
                for &i in members {
                    let job = &jobs[i];
                    slot_of_job[i] = runs.len() as u32;
                    runs.push(Run {
                        track_input: input_of_job[i],
                        eval_start: job.grid.eval_start as u32,
                        eval_end: layout::job_steps(job) as u32,
                        window_steps: job.grid.window_steps as u32,
                        n_windows: job.grid.n_windows as u32,
                        sums_offset: sums_len,
                        mat_offset,
                        live: 1,
                    });
                    sums_len += job.grid.n_windows as u32 * pb * 2;
                }
                while !(runs.len() as u32).is_multiple_of(step_wg) {
                    runs.push(Run {
                        mat_offset,
                        ..Run::default()
                    });
                }
            }
            classes.push(Class {
                nb,
                pb,
                wg_first,
                wg_count: runs.len() as u32 / step_wg - wg_first,
            });
        }
        let chunk = chunk_steps
            .unwrap_or_else(|| {
                class_keys
                    .iter()
                    .map(|&(nb, pb)| layout::steps_per_dispatch(nb, pb, step_wg))
                    .min()
                    .unwrap_or(1)
            })
            .max(1);
        let total_steps = runs.iter().map(|r| r.eval_end).max().unwrap_or(0);
        let node_ring = track_inputs
            .iter()
            .map(|t| layout::node_ring(t, chunk))
            .max()
            .unwrap_or(1);
        let node_new = track_inputs
            .iter()
            .map(|t| layout::node_new(t, chunk))
            .max()
            .unwrap_or(1);
        let max_lines = track_inputs.iter().map(|t| t.line_count).max().unwrap_or(0);
        let line_blocks = max_lines.div_ceil(LINES_PER_DISPATCH).max(1);
        let node_wgs = (track_inputs.len() as u32 * node_new).div_ceil(WORKGROUP);
        let mut dispatches = Vec::new();
        let mut ops = Vec::new();
        let mut step0 = 0;
        while step0 < total_steps {
            let step1 = (step0 + chunk).min(total_steps);
            let base = Dispatch {
                step0,
                step1,
                node_ring,
                node_new,
                two: 2,
                ..Dispatch::default()
            };
            for b in 0..line_blocks {
                ops.push(Op::Nodes {
                    entry: dispatches.len() as u32,
                    workgroups: node_wgs,
                });
                dispatches.push(Dispatch {
                    line_first: b * LINES_PER_DISPATCH,
                    line_end: (b + 1) * LINES_PER_DISPATCH,
                    accumulate: (b > 0) as u32,
                    ..base
                });
            }
            for (ci, c) in classes.iter().enumerate() {
                ops.push(Op::Step {
                    entry: dispatches.len() as u32,
                    class: ci as u32,
                    workgroups: c.wg_count,
                });
                dispatches.push(Dispatch {
                    wg_first: c.wg_first,
                    ..base
                });
            }
            step0 = step1;
        }
        Ok(Self {
            track_inputs,
            line_phase,
            line_amp,
            runs,
            matrices,
            classes,
            step_wg,
            slot_of_job,
            sums_len,
            chunk_steps: chunk,
            total_steps,
            node_ring,
            node_new,
            dispatches,
            ops,
        })
    }

    /// The uniform buffer image: one `Dispatch` per `stride` bytes.
    pub fn dispatch_bytes(&self, stride: u32) -> Vec<u8> {
        let mut out = vec![0u8; self.dispatches.len() * stride as usize];
        for (i, d) in self.dispatches.iter().enumerate() {
            let at = i * stride as usize;
            out[at..at + std::mem::size_of::<Dispatch>()].copy_from_slice(bytemuck::bytes_of(d));
        }
        out
    }
}

/// Dynamic-offset stride of the dispatch entries.
pub fn dispatch_stride(uniform_align: u32) -> u32 {
    (std::mem::size_of::<Dispatch>() as u32).div_ceil(uniform_align) * uniform_align
}
