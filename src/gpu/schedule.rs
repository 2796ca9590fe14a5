//! Planning a batch on the host: grouping runs by system, laying out slots, track inputs and
//! sums,
//! and cutting time into dispatches. Pure data, no device: the context uploads and encodes it.

use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;

use rayon::prelude::*;

use super::band::{BandChannels, BAND_CHANNELS_MAX};
use super::layout::{
    self, Dispatch, PackedSystem, Run, SystemClass, TrackInput, LINES_PER_DISPATCH,
    STATE_BLOCKS_MAX, WORKGROUP,
};
use super::loops;
use super::GpuError;
use crate::engine::band::BandSet;
use crate::engine::{DiscreteSystem, RunJob};

/// Which step kernel runs a class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kernel {
    /// shaders/step.wgsl: dense Φ − I, one run per invocation, one system per workgroup.
    Dense,
    /// shaders/fleet.wgsl: modal, L lanes per run, any system per run.
    Modal,
}

/// Runs of one kernel and class: one step dispatch per chunk covers its workgroups.
#[derive(Debug, Clone, PartialEq)]
pub struct Class {
    pub kernel: Kernel,
    /// For [`Kernel::Modal`], `class.state_blocks` counts modal blocks of 2 states.
    pub class: SystemClass,
    pub wg_first: u32,
    pub wg_count: u32,
}

impl Class {
    pub fn state_blocks(&self) -> u32 {
        self.class.state_blocks
    }
    pub fn output_blocks(&self) -> u32 {
        self.class.output_blocks
    }
}

/// How the kernels are laid out on the adapter (from [`super::GpuContext`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KernelLayout {
    /// Runs per workgroup of the dense kernel.
    pub step_wg: u32,
    /// The fleet kernel's lanes per run and invocations per workgroup; `None` without subgroup
    /// operations (every system then runs dense).
    pub fleet: Option<(u32, u32)>,
    /// Whether the adapter has llvmpipe's loop budget (a software Vulkan device): the longest
    /// chunk then comes from the budget, else [`layout::HARDWARE_MAX_CHUNK_STEPS`].
    pub loop_budget: bool,
    /// Overrides the longest chunk (what the node ring is sized for).
    pub chunk_steps: Option<u32>,
    /// Runs every system dense (for comparisons).
    pub force_dense: bool,
    /// Accumulates the window covariance (the pair sums) besides the mean squares.
    pub covariance: bool,
}

impl KernelLayout {
    /// The dense kernel only, `step_wg` runs per workgroup, chunks from the loop budget.
    pub fn dense(step_wg: u32, chunk_steps: Option<u32>) -> Self {
        Self {
            step_wg,
            fleet: None,
            loop_budget: true,
            chunk_steps,
            force_dense: true,
            covariance: false,
        }
    }

    /// Runs per workgroup of the fleet kernel.
    pub fn fleet_runs_per_wg(&self) -> u32 {
        self.fleet.map_or(1, |(l, wg)| wg / l)
    }

    /// The longest chunk for a class of `kernel`.
    fn chunk_for(&self, kernel: Kernel, c: SystemClass) -> u32 {
        if !self.loop_budget {
            return layout::HARDWARE_MAX_CHUNK_STEPS;
        }
        match (kernel, self.fleet) {
            (Kernel::Modal, Some((l, _))) => loops::fleet_steps_per_dispatch(c, l),
            _ => loops::steps_per_dispatch(c, self.step_wg),
        }
    }

    /// A longest chunk that suits every class (the budget's for the costliest).
    pub fn planning_chunk(&self) -> u32 {
        self.chunk_steps.unwrap_or_else(|| {
            if self.loop_budget {
                loops::steps_per_dispatch(
                    SystemClass {
                        state_blocks: layout::STATE_BLOCKS_MAX as u32,
                        output_blocks: layout::OUTPUT_BLOCKS_MAX as u32,
                        input_blocks: layout::INPUT_BLOCKS_MAX,
                        outputs: 4 * layout::OUTPUT_BLOCKS_MAX as u32,
                        pair_blocks: 0,
                        band_channels: 0,
                        band_pairs: 0,
                    }
                    .with_pairs(self.covariance),
                    self.step_wg,
                )
            } else {
                layout::HARDWARE_MAX_CHUNK_STEPS
            }
        })
    }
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
    /// Runs per dense-kernel workgroup.
    pub step_wg: u32,
    /// Runs per fleet-kernel workgroup.
    pub fleet_wg_runs: u32,
    /// Slot of each job of the batch.
    pub slot_of_job: Vec<u32>,
    /// The kernel of each job.
    pub kernel_of_job: Vec<Kernel>,
    /// vec4s in the sums buffer.
    pub sums_len: u32,
    /// Whether the sums hold the pair sums of the window covariance.
    pub covariance: bool,
    /// The band sets every run filters (their sums follow the covariance's in each window).
    pub bands: Vec<BandSet>,
    /// The longest chunk: the node ring holds every node a chunk of up to this many steps reads,
    /// and `node_new` the most it adds ([`super::pacing::Pacer`] picks each chunk's length).
    pub chunk_steps: u32,
    pub total_steps: u32,
    pub node_ring: u32,
    pub node_new: u32,
    /// One chunk's dispatches in encode order (their steps set by [`Schedule::chunk_dispatches`]);
    /// `ops` names them by their index here.
    pub dispatches: Vec<Dispatch>,
    pub ops: Vec<Op>,
}

impl Schedule {
    pub fn slots(&self) -> usize {
        self.runs.len()
    }

    /// Whether any class filters bands (the batch then needs [`BAND_CHANNELS_MAX`] band states a
    /// slot).
    pub fn has_bands(&self) -> bool {
        self.classes.iter().any(|c| c.class.band_channels > 0)
    }
}

/// Systems are the same when they are the same `Arc` or equal in every matrix and step.
fn same_system(a: &Arc<DiscreteSystem>, b: &Arc<DiscreteSystem>) -> bool {
    Arc::ptr_eq(a, b)
        || (a.dt_s == b.dt_s && a.phi == b.phi && a.gamma == b.gamma && a.c == b.c && a.d == b.d)
}

/// Checks what the kernels need of one job (`run` is its index in the caller's slice).
pub fn check_job(job: &RunJob, run: usize) -> Result<SystemClass, GpuError> {
    let unsupported = |why: String| GpuError::unsupported(run, why);
    let class = layout::system_class(&job.system).map_err(|e| GpuError::unsupported(run, e))?;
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
    if let Some(e) = &job.eccentricity {
        let finite = [e.wavenumber_rad_m, e.centre_m, e.cross_m]
            .iter()
            .chain(&e.phase_rad)
            .all(|v| v.is_finite());
        if !finite || e.wavenumber_rad_m <= 0.0 {
            return Err(unsupported(format!("wheel eccentricity {e:?}")));
        }
    }
    let k = job.track.omega_rad_m.len();
    if job.track.amp_m.len() != k || job.track.phase_rad.len() != k {
        return Err(unsupported("track line arrays of unequal length".into()));
    }
    if let Some(h) = &job.track.cross_level {
        let k = h.omega_rad_m.len();
        if h.amp_m.len() != k || h.phase_rad.len() != k {
            return Err(unsupported(
                "cross-level line arrays of unequal length".into(),
            ));
        }
    }
    Ok(class)
}

/// The band channels of one job for `bands` (the kernels' outputs with or without the mirror
/// pairs' half-sums and half-differences, as `covariance` says), or why the kernels cannot take
/// the band plan ([`BandChannels::new`]: too many channels or pairs, a point past the outputs).
pub fn check_bands(
    job: &RunJob,
    run: usize,
    bands: &[BandSet],
    covariance: bool,
) -> Result<BandChannels, GpuError> {
    let pairs = layout::output_pairs(&job.system, covariance);
    BandChannels::new(bands, job.system.n_outputs(), pairs)
        .map_err(|why| GpuError::unsupported(run, why))
}

/// What makes two runs' track inputs one: the track (by `Arc`), speed, step, delays, whether
/// it has cross-level lines, and the eccentricity's bits.
type InputKey = (usize, u64, u64, [u64; 4], bool, Option<[u64; 7]>);

/// The bits of a job's wheel eccentricity (`None`: round wheels).
fn eccentricity_key(job: &RunJob) -> Option<[u64; 7]> {
    job.eccentricity.map(|e| {
        let p = e.phase_rad.map(f64::to_bits);
        [
            e.wavenumber_rad_m.to_bits(),
            e.centre_m.to_bits(),
            e.cross_m.to_bits(),
            p[0],
            p[1],
            p[2],
            p[3],
        ]
    })
}

/// Whether the run's input has cross-level lines: a system with m = 6 on a track whose rails
/// differ (a centreline-only system ignores the cross-level, as the CPU engines do).
pub fn wants_cross(job: &RunJob) -> bool {
    job.system.n_inputs() == 6 && job.track.cross_level.is_some()
}

/// The per-job share of each buffer, for sizing batches (an upper bound: no sharing assumed),
/// from the track input's parameters ([`layout::track_input_params`]: no line is packed).
pub fn job_bytes(job: &RunJob, class: SystemClass, chunk_steps: u32) -> [u64; 4] {
    let params = layout::track_input_params(
        &job.track,
        job.speed_mps,
        job.system.dt_s,
        job.delays_m,
        wants_cross(job),
    );
    let lines = 16 * (params.line_count + params.cross_count) as u64;
    let nodes = 32 * layout::node_ring(&params, chunk_steps) as u64;
    let sums = 16 * (job.grid.n_windows as u64) * class.window_vec4s() as u64;
    let band_state = if class.band_channels > 0 {
        BAND_CHANNELS_MAX as u64
    } else {
        0
    };
    let state = 16 * (STATE_BLOCKS_MAX as u64 + band_state);
    [lines, nodes, sums, state]
}

/// Splits `jobs` into consecutive batches that respect `max_runs` and `buffer_cap` (the
/// device's largest buffer and storage binding, in bytes), as even as those allow: the runs are first counted into the fewest batches, then spread over
/// that many, so a 65,537-run sweep with a 65,536 cap runs as two halves, not 65,536 + 1 (a
/// one-run tail would cost a full batch's time on a GPU).
pub fn split_batches(
    jobs: &[RunJob],
    max_runs: usize,
    chunk_steps: u32,
    covariance: bool,
    bands: &[BandSet],
    buffer_cap: u64,
) -> Result<Vec<Range<usize>>, GpuError> {
    let cap = buffer_cap.min(u32::MAX as u64);
    let mut bytes = Vec::with_capacity(jobs.len());
    for (i, job) in jobs.iter().enumerate() {
        let z = check_bands(job, i, bands, covariance)?;
        let class = check_job(job, i)?
            .with_pairs(covariance)
            .with_bands(z.channel_count(), z.pair_count());
        let b = job_bytes(job, class, chunk_steps);
        if b.iter().any(|&v| v > cap) {
            return Err(GpuError::Unsupported {
                run: i,
                why: format!("one run needs {b:?} bytes of buffers, over this adapter's {cap}"),
            });
        }
        bytes.push(b);
    }
    let greedy = |max_runs: usize| {
        let mut out = Vec::new();
        let mut start = 0;
        let mut acc = [0u64; 4];
        for (i, b) in bytes.iter().enumerate() {
            let fits = i - start < max_runs && acc.iter().zip(b).all(|(a, v)| a + v <= cap);
            if !fits {
                out.push(start..i);
                start = i;
                acc = [0; 4];
            }
            for (a, v) in acc.iter_mut().zip(b) {
                *a += v;
            }
        }
        if start < bytes.len() {
            out.push(start..bytes.len());
        }
        out
    };
    let first = greedy(max_runs.max(1));
    if first.len() <= 1 {
        return Ok(first);
    }
    let even = greedy(jobs.len().div_ceil(first.len()));
    Ok(if even.len() <= first.len() {
        even
    } else {
        first
    })
}

/// A hash of a system's step and matrices (bits), for grouping equal systems in linear time.
fn system_key(s: &DiscreteSystem) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    s.dt_s.to_bits().hash(&mut h);
    for m in [&s.phi, &s.gamma, &s.c, &s.d] {
        (m.nrows(), m.ncols()).hash(&mut h);
        for v in m.iter() {
            v.to_bits().hash(&mut h);
        }
    }
    h.finish()
}

/// One distinct system of a batch: its kernel, class, packed units and runs.
struct Group {
    kernel: Kernel,
    class: SystemClass,
    units: Vec<[f32; 16]>,
    members: Vec<usize>,
}

impl Schedule {
    /// Lays out `jobs` for the dense kernel only (indices in errors count from `first_run`) in
    /// workgroups of `step_wg` runs. `chunk_steps` overrides the budget-derived dispatch length.
    pub fn new(
        jobs: &[RunJob],
        first_run: usize,
        step_wg: u32,
        chunk_steps: Option<u32>,
    ) -> Result<Self, GpuError> {
        Self::with_layout(
            jobs,
            first_run,
            &KernelLayout::dense(step_wg, chunk_steps),
            u16::MAX as u32,
        )
    }

    /// Lays out `jobs` with `kl`: systems whose modal form passes the f32 gate
    /// ([`super::modal`]) go to the fleet kernel when the adapter has one, the rest to the dense
    /// kernel; no step dispatch has more than `max_workgroups` workgroups.
    pub fn with_layout(
        jobs: &[RunJob],
        first_run: usize,
        kl: &KernelLayout,
        max_workgroups: u32,
    ) -> Result<Self, GpuError> {
        Self::with_bands(jobs, first_run, kl, &[], max_workgroups)
    }

    /// [`Self::with_layout`] for runs that also filter `bands`: each system's band units (its
    /// channels' filter coefficients at its step and the pair table, [`BandChannels::units`])
    /// follow its own units, and its class counts the channels and pairs.
    pub fn with_bands(
        jobs: &[RunJob],
        first_run: usize,
        kl: &KernelLayout,
        bands: &[BandSet],
        max_workgroups: u32,
    ) -> Result<Self, GpuError> {
        // Distinct systems, in order of first use, with their runs; then each one's kernel and
        // packing, in parallel (a fleet has as many systems as runs, ~1 ms each to transform).
        let mut systems: Vec<(Arc<DiscreteSystem>, usize, Vec<usize>)> = Vec::new();
        let mut by_ptr: HashMap<usize, usize> = HashMap::new();
        let mut by_key: HashMap<u64, Vec<usize>> = HashMap::new();
        for (i, job) in jobs.iter().enumerate() {
            check_job(job, first_run + i)?;
            check_bands(job, first_run + i, bands, kl.covariance)?;
            let ptr = Arc::as_ptr(&job.system) as usize;
            let found = by_ptr.get(&ptr).copied().or_else(|| {
                let key = system_key(&job.system);
                let hit = by_key.get(&key).and_then(|cands| {
                    cands
                        .iter()
                        .copied()
                        .find(|&g| same_system(&systems[g].0, &job.system))
                });
                if hit.is_none() {
                    by_key.entry(key).or_default().push(systems.len());
                }
                hit
            });
            let g = found.unwrap_or_else(|| {
                systems.push((job.system.clone(), first_run + i, Vec::new()));
                systems.len() - 1
            });
            by_ptr.insert(ptr, g);
            systems[g].2.push(i);
        }
        let modal_ok = kl.fleet.is_some() && !kl.force_dense;
        let groups: Vec<Group> = systems
            .into_par_iter()
            .map(|(system, run, members)| {
                let pairs = layout::output_pairs(&system, kl.covariance);
                let modal = modal_ok
                    .then(|| super::modal::modal_form(&system).ok())
                    .flatten()
                    .and_then(|f| layout::pack_modal(&f, &system, pairs).ok());
                let unsupported = |why: layout::KernelLimit| GpuError::unsupported(run, why);
                let (kernel, class, mut units) = match modal {
                    Some((class, units)) => (Kernel::Modal, class, units),
                    None => {
                        let packed: PackedSystem =
                            layout::pack_system(&system, pairs).map_err(unsupported)?;
                        let class = layout::system_class(&system).map_err(unsupported)?;
                        (Kernel::Dense, class, packed.blocks)
                    }
                };
                let z = BandChannels::new(bands, system.n_outputs(), pairs).map_err(unsupported)?;
                units.extend(z.units(bands, system.dt_s).map_err(unsupported)?);
                Ok(Group {
                    kernel,
                    class: class
                        .with_pairs(kl.covariance)
                        .with_bands(z.channel_count(), z.pair_count()),
                    units,
                    members,
                })
            })
            .collect::<Result<_, GpuError>>()?;
        // Distinct track inputs: same track (by Arc), speed, step, delays, cross-level use and
        // wheel eccentricity; found in one pass, then packed once each, in parallel (~50 µs of
        // trigonometry per input, on one core the host's largest share at GPU rates), and
        // placed in order.
        let mut input_of_job = Vec::with_capacity(jobs.len());
        let mut first_job = Vec::new();
        let mut seen: HashMap<InputKey, u32> = HashMap::new();
        for (i, job) in jobs.iter().enumerate() {
            let key = (
                Arc::as_ptr(&job.track) as usize,
                job.speed_mps.to_bits(),
                job.system.dt_s.to_bits(),
                job.delays_m.map(f64::to_bits),
                wants_cross(job),
                eccentricity_key(job),
            );
            let idx = *seen.entry(key).or_insert_with(|| {
                first_job.push(i);
                first_job.len() as u32 - 1
            });
            input_of_job.push(idx);
        }
        let mut track_inputs: Vec<TrackInput> = first_job
            .par_iter()
            .map(|&i| {
                let job = &jobs[i];
                let mut t = layout::track_input_params(
                    &job.track,
                    job.speed_mps,
                    job.system.dt_s,
                    job.delays_m,
                    wants_cross(job),
                );
                layout::set_eccentricity(
                    &mut t,
                    job.eccentricity.as_ref(),
                    job.speed_mps,
                    job.system.dt_s,
                );
                t
            })
            .collect();
        let mut n_lines = 0;
        for t in &mut track_inputs {
            t.line_offset = n_lines;
            t.cross_offset = n_lines + t.line_count;
            n_lines += t.line_count + t.cross_count;
        }
        let mut line_phase = vec![[0u32; 4]; n_lines as usize];
        let mut line_amp = vec![[0f32; 4]; n_lines as usize];
        // Each input's lines straight into its place, over the cores (no per-input vectors
        // to concatenate: at 65,536 runs those copies were the plan's serial cost).
        let mut slots = Vec::with_capacity(track_inputs.len());
        let (mut ph, mut am) = (&mut line_phase[..], &mut line_amp[..]);
        for t in &track_inputs {
            let n = (t.line_count + t.cross_count) as usize;
            let (p0, p1) = std::mem::take(&mut ph).split_at_mut(n);
            let (a0, a1) = std::mem::take(&mut am).split_at_mut(n);
            slots.push((p0, a0));
            (ph, am) = (p1, a1);
        }
        slots
            .into_par_iter()
            .zip(first_job.par_iter())
            .zip(track_inputs.par_iter())
            .for_each(|(((p, a), &i), t)| {
                let job = &jobs[i];
                let node_m = t.node_g as f64 * job.speed_mps * job.system.dt_s;
                layout::write_lines(&job.track, node_m, wants_cross(job), p, a);
            });
        // Slots: class by class; a dense system fills whole workgroups of its own, the runs of a
        // modal class are packed back to back whatever their systems.
        let fleet_runs = kl.fleet_runs_per_wg();
        let mut class_keys: Vec<(Kernel, SystemClass)> =
            groups.iter().map(|g| (g.kernel, g.class)).collect();
        class_keys.sort_unstable();
        class_keys.dedup();
        let mut runs = Vec::new();
        let mut matrices = Vec::new();
        let mut classes = Vec::new();
        let mut slot_of_job = vec![0u32; jobs.len()];
        let mut kernel_of_job = vec![Kernel::Dense; jobs.len()];
        let mut sums_len = 0u32;
        for &(kernel, class) in &class_keys {
            let per_wg = match kernel {
                Kernel::Dense => kl.step_wg,
                Kernel::Modal => fleet_runs,
            };
            let pad = |runs: &mut Vec<Run>, mat_offset: u32| {
                while !(runs.len() as u32).is_multiple_of(per_wg) {
                    runs.push(Run {
                        mat_offset,
                        ..Run::default()
                    });
                }
            };
            pad(&mut runs, 0);
            let wg_first = runs.len() as u32 / per_wg;
            let mut last_offset = 0;
            for g in groups
                .iter()
                .filter(|g| (g.kernel, g.class) == (kernel, class))
            {
                let mat_offset = matrices.len() as u32;
                last_offset = mat_offset;
                matrices.extend_from_slice(&g.units);
                for &i in &g.members {
                    let job = &jobs[i];
                    slot_of_job[i] = runs.len() as u32;
                    kernel_of_job[i] = kernel;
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
                    sums_len += job.grid.n_windows as u32 * class.window_vec4s();
                }
                if kernel == Kernel::Dense {
                    pad(&mut runs, mat_offset);
                }
            }
            pad(&mut runs, last_offset);
            classes.push(Class {
                kernel,
                class,
                wg_first,
                wg_count: runs.len() as u32 / per_wg - wg_first,
            });
        }
        let chunk = kl
            .chunk_steps
            .unwrap_or_else(|| {
                class_keys
                    .iter()
                    .map(|&(k, c)| kl.chunk_for(k, c))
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
        let max_lines = track_inputs
            .iter()
            .map(|t| t.line_count.max(t.cross_count))
            .max()
            .unwrap_or(0);
        let line_blocks = max_lines.div_ceil(LINES_PER_DISPATCH).max(1);
        let node_wgs =
            (track_inputs.len() as u32 * (node_new / layout::NODE_BLOCK + 2)).div_ceil(WORKGROUP);
        let max_wg = max_workgroups.max(1);
        // One chunk's dispatches; every chunk has the same ones, only its steps differ.
        let mut dispatches = Vec::new();
        let mut ops = Vec::new();
        {
            let base = Dispatch {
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
                let mut first = 0;
                while first < c.wg_count {
                    let n = (c.wg_count - first).min(max_wg);
                    ops.push(Op::Step {
                        entry: dispatches.len() as u32,
                        class: ci as u32,
                        workgroups: n,
                    });
                    dispatches.push(Dispatch {
                        wg_first: c.wg_first + first,
                        ..base
                    });
                    first += n;
                }
            }
        }
        Ok(Self {
            track_inputs,
            line_phase,
            line_amp,
            runs,
            matrices,
            classes,
            step_wg: kl.step_wg,
            fleet_wg_runs: fleet_runs,
            slot_of_job,
            kernel_of_job,
            sums_len,
            covariance: kl.covariance,
            bands: bands.to_vec(),
            chunk_steps: chunk,
            total_steps,
            node_ring,
            node_new,
            dispatches,
            ops,
        })
    }

    /// The dispatches of the chunk of steps `[step0, step1)`, in the order `ops` names them.
    pub fn chunk_dispatches(&self, step0: u32, step1: u32) -> Vec<Dispatch> {
        self.dispatches
            .iter()
            .map(|d| Dispatch { step0, step1, ..*d })
            .collect()
    }

    /// The uniform buffer image of the chunk `[step0, step1)`: one `Dispatch` per `stride` bytes.
    pub fn dispatch_bytes(&self, stride: u32, step0: u32, step1: u32) -> Vec<u8> {
        let mut out = vec![0u8; self.dispatches.len() * stride as usize];
        for (i, d) in self.chunk_dispatches(step0, step1).iter().enumerate() {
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
