//! The long-lived GPU context: the device (see `device`), the node and step pipelines, the
//! reusable buffers (see `buffers`), and the execution of planned batches: encoding, submission
//! in cancellable groups, readback, and turning the read-back sums into results.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::Instant;

use super::buffers::{bind_layout, BatchSizes, Buffers};
use super::device::{self, scope_error, AdapterChoice, AdapterSummary};
use super::layout::KernelLimit;
use super::layout::{SystemClass, POISON_BITS};
use super::schedule::{self, Kernel, KernelLayout, Op, Schedule};
use super::shaders::{shader_source, Shader};
use super::{GpuError, PartialRun};
use crate::engine::band::BandSet;
use crate::engine::{RunJob, RunOutput};

/// Dispatches per queue submission; between submissions the batch checks for a cancellation
/// request (on llvmpipe a group of 64 dispatches of a 64-run batch takes well under a second).
const OPS_PER_SUBMISSION: usize = 64;

/// Options of [`GpuContext::new`].
#[derive(Debug, Clone, Default)]
pub struct GpuOptions {
    pub adapter: AdapterChoice,
    /// Most runs in one batch (one upload, one submission, one readback). A device error loses
    /// at most the batch in flight. Default: 65,536 on hardware, 2,048 on a software adapter;
    /// always further limited by the device's buffer and dispatch limits.
    pub max_runs_per_batch: Option<usize>,
    /// Steps per dispatch; default from llvmpipe's loop budget
    /// ([`steps_per_dispatch`](super::layout::steps_per_dispatch)).
    /// Only for experiments: too many steps make a software device cut its loops short, which
    /// the runner then reports as [`GpuError::Truncated`].
    pub steps_per_dispatch: Option<u32>,
    /// Runs per dense step-kernel workgroup; default 64 on hardware, 16 on a software adapter
    /// (which spreads workgroups over CPU cores, so small batches want small workgroups).
    pub runs_per_workgroup: Option<u32>,
    /// Run every system with the dense kernel, even where the modal fleet kernel could (for
    /// comparisons; the default takes the modal kernel where its f32 gate passes).
    pub dense_only: bool,
    /// Lanes per run of the fleet kernel: a power of two from 4 to 16, at most the adapter's
    /// smallest subgroup (16 needs a subgroup of 16 or more: not llvmpipe's 8); other values
    /// are rounded into that range. Default [`fleet_lanes`](super::layout::fleet_lanes) (8 where
    /// the subgroup allows).
    pub fleet_lanes: Option<u32>,
    /// Compile the kernels without naga's runtime checks (bounds clamps, loop bounding, guarded
    /// integer division): every index the kernels compute is in range by construction (the
    /// register arrays' bounds are the override constants' maxima, the buffers are sized by the
    /// host's plan, which the layout tests check), so the checks only cost instructions, and on
    /// some drivers keep the register arrays out of registers. Off by default; for A/B runs.
    pub trusted_shaders: bool,
    /// Accumulate the mean squares only, not the window covariance (for measuring what the
    /// covariance costs; a sweep then writes neither covariance.csv nor the feature columns).
    pub skip_covariance: bool,
    /// Fill the result, state and node buffers with NaN before every batch, so anything the
    /// shaders fail to write is reported ([`GpuError::NotWritten`]) instead of read as stale data.
    pub poison_outputs: bool,
}

/// Device, queue, pipelines and reusable buffers; create once, run many batches.
pub struct GpuContext {
    dev: device::Device,
    options: GpuOptions,
    node_layout: wgpu::BindGroupLayout,
    node_pipeline: wgpu::ComputePipeline,
    step_layout: wgpu::BindGroupLayout,
    step_pipeline_layout: wgpu::PipelineLayout,
    step_module: wgpu::ShaderModule,
    fleet_layout: wgpu::BindGroupLayout,
    fleet_pipeline_layout: wgpu::PipelineLayout,
    fleet_module: Option<wgpu::ShaderModule>,
    step_pipelines: Mutex<HashMap<(Kernel, SystemClass), wgpu::ComputePipeline>>,
    buffers: Mutex<Buffers>,
    /// Σ of the batches' dispatch time (see [`GpuContext::kernel_seconds`]).
    kernel_ns: AtomicU64,
}

impl GpuContext {
    /// Chooses an adapter as `options.adapter` says, opens a device with the adapter's buffer
    /// limits, and builds the node pipeline (step pipelines are built per system size on first
    /// use).
    pub fn new(options: GpuOptions) -> Result<Self, GpuError> {
        let dev = device::open(options.adapter)?;
        let device = &dev.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = |label: &str, shader: Shader| {
            let desc = wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(Cow::Owned(shader_source(shader))),
            };
            if options.trusted_shaders {
                // SAFETY: the kernels index only in range (see `GpuOptions::trusted_shaders`):
                // register arrays by loop counters below their override-constant bounds, and
                // buffers at offsets the host's plan sized them for.
                unsafe {
                    device
                        .create_shader_module_trusted(desc, wgpu::ShaderRuntimeChecks::unchecked())
                }
            } else {
                device.create_shader_module(desc)
            }
        };
        let node_module = module("railfault track_nodes.wgsl", Shader::TrackNodes);
        let step_module = module("railfault step.wgsl", Shader::Step);
        let fleet_module = dev
            .subgroups
            .then(|| module("railfault fleet.wgsl", Shader::Fleet));
        let node_layout = bind_layout(device, "railfault node bindings", Shader::TrackNodes);
        let step_layout = bind_layout(device, "railfault step bindings", Shader::Step);
        let fleet_layout = bind_layout(device, "railfault fleet bindings", Shader::Fleet);
        let fleet_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("railfault fleet pipeline layout"),
                bind_group_layouts: &[Some(&fleet_layout)],
                immediate_size: 0,
            });
        let node_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("railfault node pipeline layout"),
            bind_group_layouts: &[Some(&node_layout)],
            immediate_size: 0,
        });
        let step_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("railfault step pipeline layout"),
            bind_group_layouts: &[Some(&step_layout)],
            immediate_size: 0,
        });
        let node_pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("railfault node pipeline"),
            layout: Some(&node_pipeline_layout),
            module: &node_module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(scope_error(e, "building the node pipeline", 0));
        }
        Ok(Self {
            options,
            node_layout,
            node_pipeline,
            step_layout,
            step_pipeline_layout,
            step_module,
            fleet_layout,
            fleet_pipeline_layout,
            fleet_module,
            step_pipelines: Mutex::new(HashMap::new()),
            buffers: Mutex::new(Buffers::new()),
            kernel_ns: AtomicU64::new(0),
            dev,
        })
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> &AdapterSummary {
        &self.dev.summary
    }

    /// The limits the device was opened with.
    pub fn limits(&self) -> &wgpu::Limits {
        &self.dev.limits
    }

    /// The options the context was made with.
    pub fn options(&self) -> &GpuOptions {
        &self.options
    }

    /// Runs per batch: the option, or the default for this adapter.
    pub fn max_runs_per_batch(&self) -> usize {
        self.options
            .max_runs_per_batch
            .unwrap_or(if self.dev.summary.is_software {
                2048
            } else {
                65_536
            })
            .max(1)
    }

    /// Runs per step-kernel workgroup: the option, or the default for this adapter.
    pub fn step_workgroup(&self) -> u32 {
        self.options
            .runs_per_workgroup
            .unwrap_or(if self.dev.summary.is_software { 16 } else { 64 })
            .clamp(1, self.dev.limits.max_compute_invocations_per_workgroup)
            .min(self.dev.limits.max_compute_workgroup_size_x)
    }

    /// The fleet kernel's (lanes per run, invocations per workgroup) on this device, or `None`
    /// without subgroup operations: L from the adapter's smallest subgroup
    /// ([`fleet_lanes`](super::layout::fleet_lanes)), the workgroup a multiple of its largest.
    pub fn fleet_layout(&self) -> Option<(u32, u32)> {
        self.fleet_module.as_ref()?;
        let (lo, hi) = self.dev.summary.subgroup_sizes;
        let lanes = self.options.fleet_lanes.map_or_else(
            || super::layout::fleet_lanes(lo),
            |l| super::layout::fleet_lanes_up_to(l, lo),
        );
        let wg = super::layout::FLEET_WORKGROUP
            .max(hi)
            .min(self.dev.limits.max_compute_invocations_per_workgroup)
            .min(self.dev.limits.max_compute_workgroup_size_x);
        (wg % hi.max(1) == 0 && wg % lanes == 0).then_some((lanes, wg))
    }

    /// How batches are laid out on this device.
    pub fn kernel_layout(&self) -> KernelLayout {
        KernelLayout {
            step_wg: self.step_workgroup(),
            fleet: self.fleet_layout(),
            loop_budget: self.dev.summary.is_software,
            chunk_steps: self.options.steps_per_dispatch,
            force_dense: self.options.dense_only,
            covariance: !self.options.skip_covariance,
        }
    }

    fn step_pipeline(
        &self,
        kernel: Kernel,
        c: SystemClass,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let mut cache = self.step_pipelines.lock().unwrap();
        if let Some(p) = cache.get(&(kernel, c)) {
            return Ok(p.clone());
        }
        let scope = self
            .dev
            .device
            .push_error_scope(wgpu::ErrorFilter::Validation);
        let (label, layout, module, constants) = match (kernel, &self.fleet_module) {
            (Kernel::Modal, Some(module)) => {
                let (lanes, wg) = self.fleet_layout().expect("a fleet layout with the module");
                (
                    format!(
                        "railfault fleet pipeline NBLK={} PB={} NW={} NP={} QB={} NZ={} ZQ={} \
                         L={lanes} WG={wg}",
                        c.nb, c.pb, c.nw, c.np, c.qb, c.nz, c.zq
                    ),
                    &self.fleet_pipeline_layout,
                    module,
                    super::layout::fleet_constants(c, lanes, wg).to_vec(),
                )
            }
            _ => (
                format!(
                    "railfault step pipeline NB={} PB={} NW={} NP={} QB={} NZ={} ZQ={} WG={}",
                    c.nb,
                    c.pb,
                    c.nw,
                    c.np,
                    c.qb,
                    c.nz,
                    c.zq,
                    self.step_workgroup()
                ),
                &self.step_pipeline_layout,
                &self.step_module,
                super::layout::dense_constants(c, self.step_workgroup()).to_vec(),
            ),
        };
        let p = self
            .dev
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&label),
                layout: Some(layout),
                module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(scope_error(e, &format!("building the {label}"), 0));
        }
        cache.insert((kernel, c), p.clone());
        Ok(p)
    }

    /// The device's error or loss, if one was reported, as the error of `what`.
    pub(super) fn check_health(&self, what: &str) -> Result<(), GpuError> {
        self.dev.health.check(what)
    }

    /// The open device, for kernels outside the engine's (the FMA ceiling in `ceiling.rs`).
    pub(super) fn device(&self) -> &device::Device {
        &self.dev
    }

    /// Integrates `jobs` in batches, handing each finished batch to `on_batch(first_job,
    /// outputs)` as soon as it is read back. On an error the batches already handed over are
    /// complete and correct; the batch in flight is lost.
    pub fn run_batches(
        &self,
        jobs: &[RunJob],
        on_batch: impl FnMut(usize, Vec<RunOutput>),
    ) -> Result<(), GpuError> {
        self.run_batches_with_bands(jobs, &[], on_batch)
    }

    /// [`Self::run_batches`], also filtering the points of every band set (their window
    /// covariance in [`RunOutput::band_covariance`], as the CPU engines lay it out). A band plan
    /// the kernels cannot take is refused before any batch runs ([`GpuError::Unsupported`],
    /// naming it; [`super::band::BandChannels::new`]).
    pub fn run_batches_with_bands(
        &self,
        jobs: &[RunJob],
        bands: &[BandSet],
        mut on_batch: impl FnMut(usize, Vec<RunOutput>),
    ) -> Result<(), GpuError> {
        let kl = self.kernel_layout();
        let batches = schedule::split_batches(
            jobs,
            self.max_runs_per_batch(),
            kl.planning_chunk(),
            kl.covariance,
            bands,
            &self.dev.limits,
        )?;
        for range in batches {
            let first = range.start;
            let out = self.run_batch(&jobs[range], first, bands)?;
            on_batch(first, out);
        }
        Ok(())
    }

    /// Integrates `jobs`; results in job order. On an error, returns the results of the batches
    /// that finished (jobs `0..finished.len()`) with the error.
    pub fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, PartialRun> {
        self.run_with_bands(jobs, &[])
    }

    /// [`Self::run`] with band sets ([`Self::run_batches_with_bands`]).
    pub fn run_with_bands(
        &self,
        jobs: &[RunJob],
        bands: &[BandSet],
    ) -> Result<Vec<RunOutput>, PartialRun> {
        let mut finished = Vec::with_capacity(jobs.len());
        match self.run_batches_with_bands(jobs, bands, |_, out| finished.extend(out)) {
            Ok(()) => Ok(finished),
            Err(error) => Err(PartialRun {
                finished,
                total: jobs.len(),
                error: Box::new(error),
            }),
        }
    }

    /// One batch: upload, every chunk in one submission, one readback.
    fn run_batch(
        &self,
        jobs: &[RunJob],
        first_run: usize,
        bands: &[BandSet],
    ) -> Result<Vec<RunOutput>, GpuError> {
        let plan = Schedule::with_bands(
            jobs,
            first_run,
            &self.kernel_layout(),
            bands,
            self.dev.limits.max_compute_workgroups_per_dimension,
        )?;
        self.check_health("starting a batch")?;
        let pipelines = plan
            .classes
            .iter()
            .map(|c| self.step_pipeline(c.kernel, c.class))
            .collect::<Result<Vec<_>, _>>()?;
        let stride = schedule::dispatch_stride(self.dev.limits.min_uniform_buffer_offset_alignment);
        let dispatch_bytes = plan.dispatch_bytes(stride);
        let sizes = BatchSizes::of(&plan, dispatch_bytes.len());

        let dev = &self.dev.device;
        let oom = dev.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = dev.push_error_scope(wgpu::ErrorFilter::Validation);
        // Held until the readback (see `Buffers`).
        let mut held = self.buffers.lock().unwrap_or_else(|e| e.into_inner());
        let bufs = held.for_batch(dev, &sizes);
        bufs.upload(
            &self.dev.queue,
            &plan,
            &dispatch_bytes,
            &sizes,
            self.options.poison_outputs,
        );
        let node_bg = bufs.node_bind_group(dev, &self.node_layout, &sizes);
        let step_bg = bufs.step_bind_group(dev, &self.step_layout, &sizes, Shader::Step);
        let fleet_bg = self
            .fleet_module
            .as_ref()
            .map(|_| bufs.step_bind_group(dev, &self.fleet_layout, &sizes, Shader::Fleet));

        // The upload (and the status clear) is submitted and waited for on its own, so the
        // kernel time below covers the dispatches alone. The chunks go in groups of
        // submissions, each waited for, so a cancellation request (a signal) stops the batch
        // within one group's time instead of the whole batch's.
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("railfault batch upload"),
        });
        enc.clear_buffer(&bufs.status, 0, Some(sizes.status));
        self.dev.queue.submit([enc.finish()]);
        self.wait("uploading a batch")?;
        let t_kernels = Instant::now();
        for group in plan.ops.chunks(OPS_PER_SUBMISSION) {
            if let Some(signal) = crate::engine::cancel::requested() {
                return Err(GpuError::Cancelled { signal });
            }
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("railfault batch"),
            });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("railfault chunks"),
                timestamp_writes: None,
            });
            for op in group {
                match *op {
                    Op::Nodes { entry, workgroups } => {
                        pass.set_pipeline(&self.node_pipeline);
                        pass.set_bind_group(0, &node_bg, &[entry * stride]);
                        pass.dispatch_workgroups(workgroups, 1, 1);
                    }
                    Op::Step {
                        entry,
                        class,
                        workgroups,
                    } => {
                        let bg = match (plan.classes[class as usize].kernel, &fleet_bg) {
                            (Kernel::Modal, Some(bg)) => bg,
                            _ => &step_bg,
                        };
                        pass.set_pipeline(&pipelines[class as usize]);
                        pass.set_bind_group(0, bg, &[entry * stride]);
                        pass.dispatch_workgroups(workgroups, 1, 1);
                    }
                }
            }
            drop(pass);
            self.dev.queue.submit([enc.finish()]);
            self.wait("running a batch")?;
        }
        let kernel_ns = t_kernels.elapsed().as_nanos() as u64;
        self.kernel_ns.fetch_add(kernel_ns, Ordering::Relaxed);
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("railfault batch readback"),
        });
        enc.copy_buffer_to_buffer(&bufs.sums, 0, &bufs.staging, 0, sizes.sums);
        enc.copy_buffer_to_buffer(&bufs.status, 0, &bufs.staging, sizes.sums, sizes.status);
        self.dev.queue.submit([enc.finish()]);
        let val_err = pollster::block_on(val.pop());
        let oom_err = pollster::block_on(oom.pop());
        if let Some(e) = oom_err {
            return Err(scope_error(
                e,
                "allocating the batch buffers",
                sizes.total(),
            ));
        }
        if let Some(e) = val_err {
            return Err(scope_error(e, "encoding the batch", sizes.total()));
        }

        let data = self.read_back(&bufs.staging, sizes.staging())?;
        drop(held);
        self.check_health("running a batch")?;
        let (sums, status) = data.split_at((sizes.sums / 4) as usize);
        collect_outputs(jobs, first_run, &plan, sums, status)
    }

    /// Waits for everything submitted; a failure is the device's error (or the poll's) while
    /// `what`.
    fn wait(&self, what: &str) -> Result<(), GpuError> {
        if let Err(e) = self.dev.device.poll(wgpu::PollType::wait_indefinitely()) {
            self.check_health(what)?;
            return Err(GpuError::Poll {
                what: what.into(),
                message: e.to_string(),
            });
        }
        Ok(())
    }

    /// Seconds the device spent on this context's dispatches since it was opened: from the
    /// submission of each batch's first group of dispatches (its upload already done) to the
    /// completion of its last, fences around the dispatches alone (no upload, readback or host
    /// conversion). Take differences to time one call.
    pub fn kernel_seconds(&self) -> f64 {
        self.kernel_ns.load(Ordering::Relaxed) as f64 * 1e-9
    }

    fn read_back(&self, staging: &wgpu::Buffer, bytes: u64) -> Result<Vec<u32>, GpuError> {
        let slice = staging.slice(0..bytes);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        if let Err(e) = self.dev.device.poll(wgpu::PollType::wait_indefinitely()) {
            self.check_health("waiting for the batch")?;
            return Err(GpuError::Poll {
                what: "waiting for the batch".into(),
                message: e.to_string(),
            });
        }
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                self.check_health("mapping the results")?;
                return Err(GpuError::Map {
                    message: e.to_string(),
                });
            }
            Err(_) => {
                self.check_health("mapping the results")?;
                return Err(GpuError::Map {
                    message: "the map callback never ran".into(),
                });
            }
        }
        let data = {
            let view = slice.get_mapped_range().map_err(|e| GpuError::Map {
                message: e.to_string(),
            })?;
            bytemuck::pod_collect_to_vec::<u8, u32>(&view)
        };
        staging.unmap();
        Ok(data)
    }
}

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
    let unsupported = |why: KernelLimit| GpuError::Unsupported {
        run,
        why: why.to_string(),
    };
    let pairs = super::layout::output_pairs(&job.system, covariance);
    let channels = super::band::BandChannels::new(bands, p, pairs).map_err(unsupported)?;
    let class = super::layout::system_class(&job.system)
        .map_err(unsupported)?
        .with_pairs(covariance)
        .with_bands(channels.nz(), channels.zq());
    let (pb, qb, zb) = (class.pb as usize, class.qb as usize, class.zb() as usize);
    let ws = class.window_vec4s() as usize;
    let inv = 1.0 / r.window_steps as f64;
    let n_pairs = super::layout::pair_count(class.np) as usize;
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
            let ms = (0..class.nz as usize)
                .map(|c| value(pb + qb + c / 4, c % 4))
                .collect::<Result<Vec<f64>, _>>()?;
            let d = (0..class.zq as usize)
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
