//! The batched CPU f64 engine: runs are stepped together, one run per SIMD lane, in their
//! systems' real modal form, with the track input interpolated between nodes along the track.
//! A block holds L runs of one system (its coefficients broadcast to every lane) or of several
//! systems of one shape (the same kernel kind, states, outputs, inputs and step; each lane its
//! own coefficients). Systems have m = 4 inputs (the centreline level under each wheelset),
//! m = 6 (plus the cross-level under wheelsets 1 and 2, [`crate::model::Inputs::PerWheel`]) or
//! m = 8 (the cross-level under all four, [`crate::model::Inputs::BothBogies`]: the 25-DOF model).
//!
//! Owns: grouping jobs by system (by hash, then exact comparison), packing blocks (whole blocks
//! per system, the rest pooled by shape), the modal transform and its conditioning check (a
//! dense kernel when the transform is poor), the node + septic-Hermite track input
//! ([`NodeInput`]), and the blocked, vectorised step loop. The semantics are those of
//! [`super::reference`] (same grid, shifted-state recursion, windows and divergence guard); the
//! results agree with it to rounding and the input scheme (tests/it/batched.rs; the figures in
//! docs/engines.md). It stores no histories: memory is O(systems + blocks in flight × (states +
//! lines)), flat in the number of steps.
//!
//! Determinism: every lane's arithmetic is its own (no reduction across lanes; a short block is
//! padded with copies of a real run), and a lane does the same multiply-adds on the same
//! coefficients whether they are broadcast (a block of its own system) or loaded per lane (a
//! block of several systems), so a run's result is bit-identical whatever block, block mates,
//! job order, block size, batch or thread count it runs in, for a given instruction set.
//!
//! Layout: `simd` (arithmetic per instruction set), `input` (the track input), `kernels`
//! (modal transform, conditioning, the Modal and Dense kernels over broadcast or per-lane
//! coefficients), `block` (one block's step loop, the dispatch to compiled combinations),
//! `band` (the band filters of a block's lanes) and, here, the backend that groups runs by system, packs blocks and hands them to rayon.

mod band;
mod block;
mod input;
mod kernels;
mod simd;

use std::collections::HashMap;
use std::sync::Arc;

use rayon::prelude::*;

use super::band::BandSet;
use super::{Backend, DiscreteSystem, EngineError, RunJob, RunOutput};
use block::{dispatch, Accumulate, LaneResult};
pub use input::{NodeInput, NODE_PHASE_RAD, REANCHOR_NODES};
pub use kernels::{
    kernel_report, KernelKind, KernelReport, MODAL_KAPPA_MAX, MODAL_RESIDUAL_MAX,
    MODAL_SENSITIVITY_MAX,
};
use kernels::{modal_transform, Dense, Modal, Shape};
pub use simd::Isa;

/// Which kernel a group of runs gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelChoice {
    /// Modal where its transform is well conditioned ([`kernel_report`]), else dense.
    Auto,
    /// Always the dense kernel.
    Dense,
}

/// The kernel of one group of runs (one system), by kind and input width 2m.
enum GroupKernel {
    Modal8(Modal<8>),
    Modal12(Modal<12>),
    Modal16(Modal<16>),
    Dense8(Dense<8>),
    Dense12(Dense<12>),
    Dense16(Dense<16>),
}

impl GroupKernel {
    /// The modal kernel where `choice` allows it and the transform is accepted, else the dense
    /// one; `sys` has 4, 6 or 8 inputs.
    fn new(sys: &DiscreteSystem, choice: KernelChoice) -> Self {
        let modal = choice == KernelChoice::Auto;
        match sys.n_inputs() {
            4 => match modal.then(|| modal_transform::<8>(sys)) {
                Some(Ok((m, ..))) => Self::Modal8(m),
                _ => Self::Dense8(Dense::new(sys)),
            },
            6 => match modal.then(|| modal_transform::<12>(sys)) {
                Some(Ok((m, ..))) => Self::Modal12(m),
                _ => Self::Dense12(Dense::new(sys)),
            },
            _ => match modal.then(|| modal_transform::<16>(sys)) {
                Some(Ok((m, ..))) => Self::Modal16(m),
                _ => Self::Dense16(Dense::new(sys)),
            },
        }
    }

    fn shape(&self, dt_s: f64) -> Shape {
        match self {
            Self::Modal8(k) => k.shape(dt_s),
            Self::Modal12(k) => k.shape(dt_s),
            Self::Modal16(k) => k.shape(dt_s),
            Self::Dense8(k) => k.shape(dt_s),
            Self::Dense12(k) => k.shape(dt_s),
            Self::Dense16(k) => k.shape(dt_s),
        }
    }
}

/// One block: lane i steps run `runs[i]` with the kernel of group `groups[i]` (all of one
/// [`Shape`]).
struct Block {
    groups: Vec<usize>,
    runs: Vec<usize>,
}

/// The batched CPU f64 backend.
#[derive(Clone)]
pub struct BatchedBackend {
    pool: Option<Arc<rayon::ThreadPool>>,
    lanes: usize,
    isa: Isa,
    kernel: KernelChoice,
    covariance: bool,
}

impl std::fmt::Debug for BatchedBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe())
    }
}

impl Default for BatchedBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl BatchedBackend {
    /// The fastest kernel this CPU has, on rayon's global pool.
    pub fn new() -> Self {
        Self {
            pool: None,
            lanes: 4,
            isa: Isa::detect(),
            kernel: KernelChoice::Auto,
            covariance: true,
        }
    }

    /// Whether to accumulate the window covariance (on by default; off only to measure what it
    /// costs: the mean squares are bit-identical either way).
    pub fn with_covariance(mut self, covariance: bool) -> Self {
        self.covariance = covariance;
        self
    }

    /// Runs on a pool of its own with `threads` threads.
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .ok()
            .map(Arc::new);
        self
    }

    /// Runs per block: 4 or 8 (results do not depend on it).
    pub fn with_lanes(mut self, lanes: usize) -> Self {
        assert!(
            lanes == 4 || lanes == 8,
            "lanes must be 4 or 8, not {lanes}"
        );
        self.lanes = lanes;
        self
    }

    /// Uses `isa` if this CPU has it (the portable kernel always exists).
    pub fn with_isa(mut self, isa: Isa) -> Self {
        if isa == Isa::Portable || Isa::detect() == isa {
            self.isa = isa;
        }
        self
    }

    /// Chooses the kernel (the dense one exists for every system).
    pub fn with_kernel(mut self, kernel: KernelChoice) -> Self {
        self.kernel = kernel;
        self
    }

    fn threads(&self) -> usize {
        match &self.pool {
            Some(p) => p.current_num_threads(),
            None => rayon::current_num_threads(),
        }
    }

    fn run_all(&self, jobs: &[RunJob], bands: &[BandSet]) -> Result<Vec<RunOutput>, EngineError> {
        if let Some((run, j)) = jobs
            .iter()
            .enumerate()
            .find(|(_, j)| !matches!(j.system.n_inputs(), 4 | 6 | 8))
        {
            return Err(EngineError::Unsupported {
                run,
                why: format!(
                    "{} track inputs (the batched engine takes 4, 6 or 8)",
                    j.system.n_inputs()
                ),
            });
        }
        if self.covariance {
            if let Some((run, j)) = jobs
                .iter()
                .enumerate()
                .find(|(_, j)| j.system.n_outputs() > kernels::MAX_COVARIANCE_OUTPUTS)
            {
                return Err(EngineError::Unsupported {
                    run,
                    why: format!(
                        "{} outputs (the batched engine's covariance takes at most {})",
                        j.system.n_outputs(),
                        kernels::MAX_COVARIANCE_OUTPUTS
                    ),
                });
            }
        }
        for (run, j) in jobs.iter().enumerate() {
            let p = j.system.n_outputs();
            if let Some(b) = bands.iter().find(|b| {
                b.points.len() > band::MAX_BAND_POINTS || b.points.iter().any(|&q| q >= p)
            }) {
                return Err(EngineError::Unsupported {
                    run,
                    why: format!(
                        "a band set of points {:?} (the system has {p} outputs; at most {} points \
                         a set)",
                        b.points,
                        band::MAX_BAND_POINTS
                    ),
                });
            }
        }
        let what = Accumulate {
            covariance: self.covariance,
            bands,
        };
        let groups = group_by_system(jobs);
        let kernels: Vec<GroupKernel> = groups
            .par_iter()
            .map(|g| GroupKernel::new(&jobs[g[0]].system, self.kernel))
            .collect();
        let blocks = plan_blocks(&groups, &kernels, jobs, self.lanes);
        let results: Vec<Vec<LaneResult>> = blocks
            .par_iter()
            .map(|b| self.run_block(&kernels, jobs, b, what))
            .collect();
        let mut out: Vec<Option<RunOutput>> = vec![None; jobs.len()];
        let mut first_err: Option<(usize, EngineError)> = None;
        for (run, r) in results.into_iter().flatten() {
            match r {
                Ok(o) => out[run] = Some(o),
                Err(e) => {
                    if first_err.as_ref().is_none_or(|(i, _)| run < *i) {
                        first_err = Some((run, e));
                    }
                }
            }
        }
        if let Some((_, e)) = first_err {
            return Err(e);
        }
        Ok(out.into_iter().map(|o| o.expect("every job ran")).collect())
    }

    /// Steps one block with its lanes' kernels.
    fn run_block(
        &self,
        kernels: &[GroupKernel],
        jobs: &[RunJob],
        b: &Block,
        what: Accumulate,
    ) -> Vec<LaneResult> {
        fn pick<'a, K>(
            kernels: &'a [GroupKernel],
            groups: &[usize],
            f: impl Fn(&'a GroupKernel) -> Option<&'a K>,
        ) -> Vec<&'a K> {
            groups
                .iter()
                .map(|&g| f(&kernels[g]).expect("a block's kernels have one shape"))
                .collect()
        }
        let (isa, lanes, g) = (self.isa, self.lanes, &b.groups[..]);
        match &kernels[g[0]] {
            GroupKernel::Modal8(_) => {
                let ks = pick(kernels, g, |k| match k {
                    GroupKernel::Modal8(m) => Some(m),
                    _ => None,
                });
                dispatch(isa, lanes, &ks, jobs, &b.runs, what)
            }
            GroupKernel::Modal12(_) => {
                let ks = pick(kernels, g, |k| match k {
                    GroupKernel::Modal12(m) => Some(m),
                    _ => None,
                });
                dispatch(isa, lanes, &ks, jobs, &b.runs, what)
            }
            GroupKernel::Dense8(_) => {
                let ks = pick(kernels, g, |k| match k {
                    GroupKernel::Dense8(d) => Some(d),
                    _ => None,
                });
                dispatch(isa, lanes, &ks, jobs, &b.runs, what)
            }
            GroupKernel::Dense12(_) => {
                let ks = pick(kernels, g, |k| match k {
                    GroupKernel::Dense12(d) => Some(d),
                    _ => None,
                });
                dispatch(isa, lanes, &ks, jobs, &b.runs, what)
            }
            GroupKernel::Modal16(_) => {
                let ks = pick(kernels, g, |k| match k {
                    GroupKernel::Modal16(m) => Some(m),
                    _ => None,
                });
                dispatch(isa, lanes, &ks, jobs, &b.runs, what)
            }
            GroupKernel::Dense16(_) => {
                let ks = pick(kernels, g, |k| match k {
                    GroupKernel::Dense16(d) => Some(d),
                    _ => None,
                });
                dispatch(isa, lanes, &ks, jobs, &b.runs, what)
            }
        }
    }
}

/// How many track inputs a call of [`BatchedBackend`] with `lanes` runs per block synthesises
/// for `jobs`: one per block and distinct input ([`RunJob::same_input`]) among its lanes, so
/// fewer than `jobs.len()` where runs of one realization under other dampings share blocks.
pub fn input_syntheses(jobs: &[RunJob], lanes: usize) -> usize {
    let groups = group_by_system(jobs);
    let kernels: Vec<GroupKernel> = groups
        .iter()
        .map(|g| GroupKernel::new(&jobs[g[0]].system, KernelChoice::Auto))
        .collect();
    plan_blocks(&groups, &kernels, jobs, lanes)
        .iter()
        .map(|b| {
            let lanes: Vec<&RunJob> = b.runs.iter().map(|&r| &jobs[r]).collect();
            (0..lanes.len())
                .filter(|&l| block::input_source(&lanes, l) == l)
                .count()
        })
        .sum()
}

/// Blocks of `lanes` runs: each group's runs in whole blocks of their own (coefficients
/// broadcast), then the rest of every group pooled by kernel [`Shape`] into blocks of several
/// systems (per-lane coefficients). Which block a run lands in does not change its result.
fn plan_blocks(
    groups: &[Vec<usize>],
    kernels: &[GroupKernel],
    jobs: &[RunJob],
    lanes: usize,
) -> Vec<Block> {
    let mut blocks = Vec::new();
    let mut pools: Vec<(Shape, Vec<(usize, usize)>)> = Vec::new();
    let mut pool_of: HashMap<Shape, usize> = HashMap::new();
    for (gi, g) in groups.iter().enumerate() {
        let full = g.len() / lanes * lanes;
        for c in g[..full].chunks(lanes) {
            blocks.push(Block {
                groups: vec![gi; c.len()],
                runs: c.to_vec(),
            });
        }
        if full < g.len() {
            let shape = kernels[gi].shape(jobs[g[0]].system.dt_s);
            let p = *pool_of.entry(shape).or_insert_with(|| {
                pools.push((shape, Vec::new()));
                pools.len() - 1
            });
            pools[p].1.extend(g[full..].iter().map(|&r| (gi, r)));
        }
    }
    for (_, pool) in &mut pools {
        by_input(pool, jobs);
        for c in pool.chunks(lanes) {
            blocks.push(Block {
                groups: c.iter().map(|&(g, _)| g).collect(),
                runs: c.iter().map(|&(_, r)| r).collect(),
            });
        }
    }
    blocks
}

/// Orders `pool` (group, run) so that runs of the same input ([`RunJob::same_input`]) are
/// adjacent, in the order each input first appears (stable within one): blocks of several
/// systems then share their lanes' input where they can.
fn by_input(pool: &mut [(usize, usize)], jobs: &[RunJob]) {
    let mut classes: HashMap<u64, Vec<(usize, usize)>> = HashMap::new();
    let mut n_classes = 0;
    let mut class_of = Vec::with_capacity(pool.len());
    for &(_, r) in pool.iter() {
        let bucket = classes.entry(jobs[r].input_hash()).or_default();
        let c = match bucket
            .iter()
            .find(|&&(first, _)| jobs[first].same_input(&jobs[r]))
        {
            Some(&(_, c)) => c,
            None => {
                bucket.push((r, n_classes));
                n_classes += 1;
                n_classes - 1
            }
        };
        class_of.push(c);
    }
    let mut order: Vec<usize> = (0..pool.len()).collect();
    order.sort_by_key(|&i| class_of[i]);
    let sorted: Vec<(usize, usize)> = order.iter().map(|&i| pool[i]).collect();
    pool.copy_from_slice(&sorted);
}

/// A hash of a system's step and matrices (−0 and +0 alike, as `==` has them).
fn system_hash(s: &DiscreteSystem) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (s.dt_s + 0.0).to_bits().hash(&mut h);
    for m in [&s.phi, &s.gamma, &s.c, &s.d] {
        m.shape().hash(&mut h);
        for v in m.iter() {
            (v + 0.0).to_bits().hash(&mut h);
        }
    }
    h.finish()
}

/// Job indices grouped by system (the same `Arc` or equal matrices and step), in job order:
/// one hash per distinct `Arc`, matrices compared only within a hash bucket.
fn group_by_system(jobs: &[RunJob]) -> Vec<Vec<usize>> {
    let same = |a: &DiscreteSystem, b: &DiscreteSystem| {
        a.dt_s == b.dt_s && a.phi == b.phi && a.gamma == b.gamma && a.c == b.c && a.d == b.d
    };
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut by_ptr: HashMap<*const DiscreteSystem, usize> = HashMap::new();
    let mut by_hash: HashMap<u64, Vec<usize>> = HashMap::new();
    for (i, j) in jobs.iter().enumerate() {
        let ptr = Arc::as_ptr(&j.system);
        let g = match by_ptr.get(&ptr) {
            Some(&g) => g,
            None => {
                let bucket = by_hash.entry(system_hash(&j.system)).or_default();
                let g = match bucket
                    .iter()
                    .find(|&&g| same(&jobs[groups[g][0]].system, &j.system))
                {
                    Some(&g) => g,
                    None => {
                        groups.push(Vec::new());
                        bucket.push(groups.len() - 1);
                        groups.len() - 1
                    }
                };
                by_ptr.insert(ptr, g);
                g
            }
        };
        groups[g].push(i);
    }
    groups
}

impl Backend for BatchedBackend {
    fn describe(&self) -> String {
        let kernel = match self.kernel {
            KernelChoice::Auto => "modal, dense where ill-conditioned",
            KernelChoice::Dense => "dense",
        };
        let threads = match self.threads() {
            1 => "1 thread".to_string(),
            n => format!("{n} threads"),
        };
        format!(
            "CPU f64 batched engine ({kernel}, {}, {} runs per block, {threads})",
            self.isa.label(),
            self.lanes,
        )
    }

    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        self.run_bands(jobs, &[])
    }

    fn bands(&self) -> bool {
        true
    }

    fn run_bands(&self, jobs: &[RunJob], bands: &[BandSet]) -> Result<Vec<RunOutput>, EngineError> {
        match &self.pool {
            Some(p) => p.install(|| self.run_all(jobs, bands)),
            None => self.run_all(jobs, bands),
        }
    }

    /// Unless made [`with_covariance(false)`](BatchedBackend::with_covariance).
    fn covariance(&self) -> bool {
        self.covariance
    }
}
