//! The long-lived GPU context: the device (see `device`), the node and step pipelines, the
//! reusable buffers (see `buffers`), and the execution of planned batches: encoding, submission
//! in cancellable groups, readback, and turning the read-back sums into results.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::Instant;

use super::buffers::{bind_layout, BatchSizes, Buffers};
use super::device::{self, scope_error, AdapterSummary};
use super::layout::SystemClass;
use super::options::Chunks;
use super::pacing::Pacer;
use super::readback::collect_outputs;
use super::schedule::{self, Kernel, KernelLayout, Op, Schedule};
use super::shaders::{shader_source, Shader};
use super::{GpuError, GpuOptions, PartialRun};
use crate::engine::band::BandSet;
use crate::engine::{RunJob, RunOutput};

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
    /// The chunk lengths of the last batch (see [`GpuContext::last_batch_chunks`]).
    last_chunks: Mutex<Vec<u32>>,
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
            last_chunks: Mutex::new(Vec::new()),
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
    /// without subgroup operations: the lanes from the adapter's smallest subgroup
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
            chunk_steps: match &self.options.chunks {
                Chunks::Steps(n) => Some(*n),
                Chunks::Cycle(v) => v.iter().copied().max(),
                Chunks::Auto | Chunks::PacedMs(_) => None,
            },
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
        let (kind, layout, module, constants) = match (kernel, &self.fleet_module) {
            (Kernel::Modal, Some(module)) => {
                let (lanes, wg) = self.fleet_layout().expect("a fleet layout with the module");
                (
                    "fleet",
                    &self.fleet_pipeline_layout,
                    module,
                    super::loops::fleet_constants(c, lanes, wg).to_vec(),
                )
            }
            _ => (
                "step",
                &self.step_pipeline_layout,
                &self.step_module,
                super::loops::dense_constants(c, self.step_workgroup()).to_vec(),
            ),
        };
        // Named by the override constants it is built with.
        let set: Vec<String> = constants.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let label = format!("railfault {kind} pipeline {}", set.join(" "));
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
            self.dev
                .limits
                .max_storage_buffer_binding_size
                .min(self.dev.limits.max_buffer_size),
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

    /// One batch: upload, a submission per chunk (each waited for, its length from the
    /// [`Pacer`]), one readback.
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
        let sizes = BatchSizes::of(&plan, plan.dispatches.len() * stride as usize);

        let dev = &self.dev.device;
        let oom = dev.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = dev.push_error_scope(wgpu::ErrorFilter::Validation);
        // Held until the readback (see `Buffers`).
        let mut held = self.buffers.lock().unwrap_or_else(|e| e.into_inner());
        let bufs = held.for_batch(dev, &sizes);
        bufs.upload(&self.dev.queue, &plan, &sizes, self.options.poison_outputs);
        let node_bg = bufs.node_bind_group(dev, &self.node_layout, &sizes);
        let step_bg = bufs.step_bind_group(dev, &self.step_layout, &sizes, Shader::Step);
        let fleet_bg = self
            .fleet_module
            .as_ref()
            .map(|_| bufs.step_bind_group(dev, &self.fleet_layout, &sizes, Shader::Fleet));

        // The upload (and the status clear) is submitted and waited for on its own, so the
        // kernel time below covers the dispatches alone. Each chunk goes in its own submission,
        // waited for: a cancellation request (a signal) stops the batch within one chunk, and
        // the chunk's time sizes the next one when the pacer is paced. The chunk's steps are
        // written to the dispatch constants before it (the previous chunk has finished).
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("railfault batch upload"),
        });
        enc.clear_buffer(&bufs.status, 0, Some(sizes.status));
        self.dev.queue.submit([enc.finish()]);
        self.wait("uploading a batch")?;
        let mut pacer = Pacer::new(
            &self.options.chunks,
            plan.chunk_steps,
            self.dev.summary.is_software,
        );
        let mut chunks = Vec::new();
        let t_kernels = Instant::now();
        let mut step0 = 0;
        while step0 < plan.total_steps {
            if let Some(signal) = crate::engine::cancel::requested() {
                return Err(GpuError::Cancelled { signal });
            }
            let step1 = step0
                .saturating_add(pacer.next_steps())
                .min(plan.total_steps);
            self.dev.queue.write_buffer(
                &bufs.dispatch,
                0,
                &plan.dispatch_bytes(stride, step0, step1),
            );
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("railfault chunk"),
            });
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("railfault chunk"),
                timestamp_writes: None,
            });
            for op in &plan.ops {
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
            let t_chunk = Instant::now();
            self.dev.queue.submit([enc.finish()]);
            self.wait("running a batch")?;
            pacer.observe(step1 - step0, t_chunk.elapsed().as_secs_f64());
            chunks.push(step1 - step0);
            step0 = step1;
        }
        let kernel_ns = t_kernels.elapsed().as_nanos() as u64;
        self.kernel_ns.fetch_add(kernel_ns, Ordering::Relaxed);
        *self.last_chunks.lock().unwrap_or_else(|e| e.into_inner()) = chunks;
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

    /// The steps of each chunk of the last batch this context ran, in order (empty before the
    /// first).
    pub fn last_batch_chunks(&self) -> Vec<u32> {
        self.last_chunks
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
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
