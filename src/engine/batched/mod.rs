//! The batched CPU f64 engine: runs that share a discrete system are stepped together, one run
//! per SIMD lane, in the system's real modal form, with the track input interpolated between
//! nodes along the track.
//!
//! Owns: grouping jobs by system, the modal transform and its conditioning check (a dense
//! kernel when the transform is poor), the node + septic-Hermite track input ([`NodeInput`]),
//! and the blocked, vectorised step loop. The semantics are those of [`super::reference`] (same
//! grid, shifted-state recursion, windows and divergence guard); the results agree with it to
//! rounding and the input scheme (tests/it/batched.rs; the figures in docs/engines.md). It stores
//! no histories: memory is O(blocks in flight × (states + lines)), flat in the number of steps
//! and runs.
//!
//! Determinism: every lane's arithmetic is its own (no reduction across lanes; a short block is
//! padded with copies of a real run), so a run's result is bit-identical whatever block, job
//! order, block size or thread count it runs in, for a given instruction set.
//!
//! Layout: `simd` (arithmetic per instruction set), `input` (the track input), `kernels`
//! (modal transform, conditioning, the Modal and Dense kernels), `block` (one block's step loop,
//! instruction-set dispatch) and, here, the backend that groups runs by system and hands blocks
//! to rayon.

mod block;
mod input;
mod kernels;
mod simd;

use std::collections::HashMap;
use std::sync::Arc;

use rayon::prelude::*;

use super::{Backend, DiscreteSystem, EngineError, RunJob, RunOutput};
use block::{dispatch, LaneResult};
pub use input::{NodeInput, NODE_PHASE_RAD, REANCHOR_NODES};
pub use kernels::{
    kernel_report, KernelKind, KernelReport, MODAL_KAPPA_MAX, MODAL_RESIDUAL_MAX,
    MODAL_SENSITIVITY_MAX,
};
use kernels::{modal_transform, Dense, Modal};
pub use simd::Isa;

/// Which kernel a group of runs gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelChoice {
    /// Modal where its transform is well conditioned ([`kernel_report`]), else dense.
    Auto,
    /// Always the dense kernel.
    Dense,
}

enum GroupKernel {
    Modal(Modal),
    Dense(Dense),
}

/// The batched CPU f64 backend.
#[derive(Clone)]
pub struct BatchedBackend {
    pool: Option<Arc<rayon::ThreadPool>>,
    lanes: usize,
    isa: Isa,
    kernel: KernelChoice,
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
        }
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

    fn run_all(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        for j in jobs {
            assert_eq!(
                j.system.n_inputs(),
                4,
                "the batched engine takes the four wheelset inputs"
            );
        }
        let groups = group_by_system(jobs);
        let kernels: Vec<GroupKernel> = groups
            .par_iter()
            .map(|g| {
                let sys = &jobs[g[0]].system;
                if self.kernel == KernelChoice::Auto {
                    if let Ok((m, ..)) = modal_transform(sys) {
                        return GroupKernel::Modal(m);
                    }
                }
                GroupKernel::Dense(Dense::new(sys))
            })
            .collect();
        let blocks: Vec<(usize, &[usize])> = groups
            .iter()
            .enumerate()
            .flat_map(|(gi, g)| g.chunks(self.lanes).map(move |c| (gi, c)))
            .collect();
        let results: Vec<Vec<LaneResult>> = blocks
            .par_iter()
            .map(|&(gi, idx)| match &kernels[gi] {
                GroupKernel::Modal(m) => dispatch(self.isa, self.lanes, m, jobs, idx),
                GroupKernel::Dense(d) => dispatch(self.isa, self.lanes, d, jobs, idx),
            })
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
}

/// Job indices grouped by system (the same `Arc` or equal matrices and step), in job order.
fn group_by_system(jobs: &[RunJob]) -> Vec<Vec<usize>> {
    let same = |a: &DiscreteSystem, b: &DiscreteSystem| {
        a.dt_s == b.dt_s && a.phi == b.phi && a.gamma == b.gamma && a.c == b.c && a.d == b.d
    };
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut by_ptr: HashMap<*const DiscreteSystem, usize> = HashMap::new();
    for (i, j) in jobs.iter().enumerate() {
        let ptr = Arc::as_ptr(&j.system);
        let g = match by_ptr.get(&ptr) {
            Some(&g) => g,
            None => {
                let g = groups
                    .iter()
                    .position(|g| same(&jobs[g[0]].system, &j.system))
                    .unwrap_or_else(|| {
                        groups.push(Vec::new());
                        groups.len() - 1
                    });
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
        format!(
            "CPU f64 batched engine ({kernel}, {}, {} runs per block, {} threads)",
            self.isa.label(),
            self.lanes,
            self.threads()
        )
    }

    fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, EngineError> {
        match &self.pool {
            Some(p) => p.install(|| self.run_all(jobs)),
            None => self.run_all(jobs),
        }
    }
}
