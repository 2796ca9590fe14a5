//! The long-lived GPU context: adapter choice, device, queue, pipelines, reusable buffers, and
//! the execution of planned batches.

use std::borrow::Cow;
use std::collections::HashMap;
use std::num::NonZeroU64;
use std::sync::{mpsc, Arc, Mutex};

use super::layout::{Dispatch, NB_MAX};
use super::schedule::{self, Op, Schedule};
use super::{GpuError, PartialRun};
use crate::engine::{RunJob, RunOutput};

/// shaders/track_nodes.wgsl.
pub const NODE_SHADER: &str = include_str!("../../shaders/track_nodes.wgsl");
/// shaders/step.wgsl.
pub const STEP_SHADER: &str = include_str!("../../shaders/step.wgsl");
/// shaders/peak_fma.wgsl (the FP32 ceiling for `railfault bench`).
pub const PEAK_FMA_SHADER: &str = include_str!("../../shaders/peak_fma.wgsl");

/// Bit pattern of the NaN written into result buffers when poisoning (a payload no arithmetic
/// produces), so a value that was never written is told apart from a diverged one.
pub const POISON_BITS: u32 = 0x7fc0_dead;

/// Dispatches per queue submission; between submissions the batch checks for a cancellation
/// request (on llvmpipe a group of 64 dispatches of a 64-run batch takes well under a second).
const OPS_PER_SUBMISSION: usize = 64;

/// Which adapters [`GpuContext::new`] may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AdapterChoice {
    /// A hardware GPU only; a CPU/software Vulkan device is refused.
    RequireHardware,
    /// The best adapter found: a hardware GPU if there is one, else a software one (llvmpipe).
    #[default]
    AllowSoftware,
}

/// Options of [`GpuContext::new`].
#[derive(Debug, Clone, Default)]
pub struct GpuOptions {
    pub adapter: AdapterChoice,
    /// Most runs in one batch (one upload, one submission, one readback). A device error loses
    /// at most the batch in flight. Default: 65,536 on hardware, 2,048 on a software adapter;
    /// always further limited by the device's buffer and dispatch limits.
    pub max_runs_per_batch: Option<usize>,
    /// Steps per dispatch; default from llvmpipe's loop budget ([`layout::steps_per_dispatch`]).
    /// Only for experiments: too many steps make a software device cut its loops short, which
    /// the runner then reports as [`GpuError::Truncated`].
    pub steps_per_dispatch: Option<u32>,
    /// Runs per step-kernel workgroup; default 64 on hardware, 16 on a software adapter (which
    /// spreads workgroups over CPU cores, so small batches want small workgroups).
    pub runs_per_workgroup: Option<u32>,
    /// Fill the result, state and node buffers with NaN before every batch, so anything the
    /// shaders fail to write is reported ([`GpuError::NotWritten`]) instead of read as stale data.
    pub poison_outputs: bool,
}

/// What the chosen (or probed) adapter is.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterSummary {
    pub name: String,
    pub device_type: wgpu::DeviceType,
    pub backend: wgpu::Backend,
    pub driver: String,
    /// A CPU implementation (llvmpipe, lavapipe, SwiftShader): correct but slow.
    pub is_software: bool,
}

impl AdapterSummary {
    fn of(info: &wgpu::AdapterInfo) -> Self {
        let lname = info.name.to_ascii_lowercase();
        let is_software = info.device_type == wgpu::DeviceType::Cpu
            || ["llvmpipe", "lavapipe", "swiftshader", "software"]
                .iter()
                .any(|s| lname.contains(s));
        Self {
            name: info.name.clone(),
            device_type: info.device_type,
            backend: info.backend,
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
            is_software,
        }
    }

    /// Lower is better: discrete, integrated, virtual, other, software.
    fn rank(&self) -> u8 {
        if self.is_software {
            return 4;
        }
        match self.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            _ => 3,
        }
    }
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} [{:?}, {:?}",
            self.name, self.device_type, self.backend
        )?;
        if !self.driver.is_empty() {
            write!(f, ", {}", self.driver)?;
        }
        write!(f, "]")?;
        if self.is_software {
            write!(f, " (software adapter: runs on the CPU)")?;
        }
        Ok(())
    }
}

fn new_instance() -> wgpu::Instance {
    quiet_headless_wsi();
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Headless machines often have no XDG_RUNTIME_DIR, and Mesa's Wayland surface support then
/// prints "error: XDG_RUNTIME_DIR is invalid or not set" on every Vulkan start — harmless for a
/// compute-only program but alarming to read. Points it at a private (0700) folder under the
/// temp dir before the first instance; a display server's own setting is never touched. Runs
/// once, before the engine starts any threads.
fn quiet_headless_wsi() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let set = std::env::var_os("XDG_RUNTIME_DIR")
                .is_some_and(|d| std::path::Path::new(&d).is_dir());
            if set {
                return;
            }
            let dir = std::env::temp_dir().join("railfault-xdg-runtime");
            let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
            let ours = std::fs::metadata(&dir).is_ok_and(|m| {
                m.is_dir()
                    && m.permissions().mode() & 0o077 == 0
                    && std::fs::metadata("/proc/self").is_ok_and(|me| me.uid() == m.uid())
            });
            if ours {
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        });
    }
}

fn adapters(instance: &wgpu::Instance) -> Vec<(wgpu::Adapter, AdapterSummary)> {
    let mut v: Vec<_> = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
        .into_iter()
        .map(|a| {
            let s = AdapterSummary::of(&a.get_info());
            (a, s)
        })
        .collect();
    v.sort_by_key(|(_, s)| s.rank());
    v
}

/// The adapter `--backend auto` would use, without opening a device: a hardware GPU if there is
/// one, else a software one; `None` without any Vulkan device. Auto should pick the GPU engine
/// only when the result is `Some` and not `is_software`.
pub fn probe() -> Option<AdapterSummary> {
    adapters(&new_instance()).into_iter().next().map(|(_, s)| s)
}

/// Errors reported outside error scopes, and the device-lost callback's news.
#[derive(Default)]
struct Health {
    lost: Mutex<Option<(String, String)>>,
    uncaptured: Mutex<Vec<String>>,
}

/// A buffer that is reused across batches and regrown when too small.
struct Grow {
    label: &'static str,
    usage: wgpu::BufferUsages,
    buf: Option<wgpu::Buffer>,
}

impl Grow {
    fn new(label: &'static str, usage: wgpu::BufferUsages) -> Self {
        Self {
            label,
            usage,
            buf: None,
        }
    }

    fn get(&mut self, device: &wgpu::Device, size: u64) -> wgpu::Buffer {
        let size = size.max(16).next_multiple_of(256);
        match &self.buf {
            Some(b) if b.size() >= size => b.clone(),
            old => {
                let size = size.max(
                    old.as_ref()
                        .map_or(0, |b| b.size() / 2 * 3)
                        .next_multiple_of(256),
                );
                let b = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(self.label),
                    size,
                    usage: self.usage,
                    mapped_at_creation: false,
                });
                self.buf = Some(b.clone());
                b
            }
        }
    }
}

struct Buffers {
    dispatch: Grow,
    track_inputs: Grow,
    line_phase: Grow,
    line_amp: Grow,
    runs: Grow,
    matrices: Grow,
    nodes: Grow,
    state: Grow,
    sums: Grow,
    status: Grow,
    staging: Grow,
}

impl Buffers {
    fn new() -> Self {
        use wgpu::BufferUsages as U;
        let ro = U::STORAGE | U::COPY_DST;
        let rw = U::STORAGE | U::COPY_DST | U::COPY_SRC;
        Self {
            dispatch: Grow::new("railfault dispatch constants", U::UNIFORM | U::COPY_DST),
            track_inputs: Grow::new("railfault track inputs", ro),
            line_phase: Grow::new("railfault line phases", ro),
            line_amp: Grow::new("railfault line amplitudes", ro),
            runs: Grow::new("railfault run slots", ro),
            matrices: Grow::new("railfault system blocks", ro),
            nodes: Grow::new("railfault input nodes", rw),
            state: Grow::new("railfault states", rw),
            sums: Grow::new("railfault window sums", rw),
            status: Grow::new("railfault step counters", rw),
            staging: Grow::new("railfault readback", U::MAP_READ | U::COPY_DST),
        }
    }
}

/// Device, queue, pipelines and reusable buffers; create once, run many batches.
pub struct GpuContext {
    _instance: wgpu::Instance,
    _adapter: wgpu::Adapter,
    device: wgpu::Device,
    queue: wgpu::Queue,
    summary: AdapterSummary,
    limits: wgpu::Limits,
    options: GpuOptions,
    node_layout: wgpu::BindGroupLayout,
    node_pipeline: wgpu::ComputePipeline,
    step_layout: wgpu::BindGroupLayout,
    step_pipeline_layout: wgpu::PipelineLayout,
    step_module: wgpu::ShaderModule,
    step_pipelines: Mutex<HashMap<(u32, u32), wgpu::ComputePipeline>>,
    buffers: Mutex<Buffers>,
    health: Arc<Health>,
}

fn layout_entry(
    binding: u32,
    ty: wgpu::BufferBindingType,
    dynamic: bool,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: dynamic,
            min_binding_size: None,
        },
        count: None,
    }
}

fn bind_layout(device: &wgpu::Device, label: &str, rw_from: u32, n: u32) -> wgpu::BindGroupLayout {
    let mut entries = vec![layout_entry(0, wgpu::BufferBindingType::Uniform, true)];
    for b in 1..n {
        let read_only = b < rw_from;
        entries.push(layout_entry(
            b,
            wgpu::BufferBindingType::Storage { read_only },
            false,
        ));
    }
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &entries,
    })
}

fn scope_error(e: wgpu::Error, what: &str, bytes: u64) -> GpuError {
    match e {
        wgpu::Error::OutOfMemory { .. } => GpuError::OutOfMemory {
            what: what.to_string(),
            bytes,
        },
        other => GpuError::Validation {
            what: what.to_string(),
            message: other.to_string(),
        },
    }
}

impl GpuContext {
    /// Chooses an adapter as `options.adapter` says, opens a device with the adapter's buffer
    /// limits, and builds the node pipeline (step pipelines are built per system size on first
    /// use).
    pub fn new(options: GpuOptions) -> Result<Self, GpuError> {
        let instance = new_instance();
        let found = adapters(&instance);
        let listing = if found.is_empty() {
            "none".to_string()
        } else {
            found
                .iter()
                .map(|(_, s)| s.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        };
        let pick = found.into_iter().find(|(_, s)| match options.adapter {
            AdapterChoice::RequireHardware => !s.is_software,
            AdapterChoice::AllowSoftware => true,
        });
        let Some((adapter, summary)) = pick else {
            let (wanted, hint) = match options.adapter {
                AdapterChoice::RequireHardware => (
                    "hardware",
                    "; or allow a software adapter (AdapterChoice::AllowSoftware), or use the \
                     CPU engine (--backend cpu)",
                ),
                AdapterChoice::AllowSoftware => (
                    "hardware or software",
                    "; or use the CPU engine (--backend cpu)",
                ),
            };
            return Err(GpuError::NoAdapter {
                wanted,
                found: listing,
                hint,
            });
        };
        let al = adapter.limits();
        let mut limits = wgpu::Limits {
            max_buffer_size: al.max_buffer_size,
            max_storage_buffer_binding_size: al.max_storage_buffer_binding_size,
            max_compute_workgroups_per_dimension: al.max_compute_workgroups_per_dimension,
            ..wgpu::Limits::default()
        };
        if !limits.check_limits(&al) {
            limits = wgpu::Limits {
                max_buffer_size: al.max_buffer_size,
                max_storage_buffer_binding_size: al.max_storage_buffer_binding_size,
                max_compute_workgroups_per_dimension: al.max_compute_workgroups_per_dimension,
                ..wgpu::Limits::downlevel_defaults()
            };
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("railfault device"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|source| GpuError::RequestDevice {
            adapter: summary.to_string(),
            source,
        })?;
        let health = Arc::new(Health::default());
        {
            let h = health.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                h.uncaptured.lock().unwrap().push(e.to_string());
            }));
            let h = health.clone();
            device.set_device_lost_callback(move |reason, message| {
                *h.lost.lock().unwrap() = Some((format!("{reason:?}"), message));
            });
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let node_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("railfault track_nodes.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(NODE_SHADER)),
        });
        let step_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("railfault step.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(STEP_SHADER)),
        });
        let node_layout = bind_layout(&device, "railfault node bindings", 4, 5);
        let step_layout = bind_layout(&device, "railfault step bindings", 5, 8);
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
            _instance: instance,
            _adapter: adapter,
            device,
            queue,
            summary,
            limits,
            options,
            node_layout,
            node_pipeline,
            step_layout,
            step_pipeline_layout,
            step_module,
            step_pipelines: Mutex::new(HashMap::new()),
            buffers: Mutex::new(Buffers::new()),
            health,
        })
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> &AdapterSummary {
        &self.summary
    }

    /// The limits the device was opened with.
    pub fn limits(&self) -> &wgpu::Limits {
        &self.limits
    }

    /// The options the context was made with.
    pub fn options(&self) -> &GpuOptions {
        &self.options
    }

    /// Runs per batch: the option, or the default for this adapter.
    pub fn max_runs_per_batch(&self) -> usize {
        self.options
            .max_runs_per_batch
            .unwrap_or(if self.summary.is_software {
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
            .unwrap_or(if self.summary.is_software { 16 } else { 64 })
            .clamp(1, self.limits.max_compute_invocations_per_workgroup)
            .min(self.limits.max_compute_workgroup_size_x)
    }

    fn step_pipeline(&self, nb: u32, pb: u32) -> Result<wgpu::ComputePipeline, GpuError> {
        let mut cache = self.step_pipelines.lock().unwrap();
        if let Some(p) = cache.get(&(nb, pb)) {
            return Ok(p.clone());
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let label = format!(
            "railfault step pipeline NB={nb} PB={pb} WG={}",
            self.step_workgroup()
        );
        let p = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&label),
                layout: Some(&self.step_pipeline_layout),
                module: &self.step_module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[
                        ("NB", nb as f64),
                        ("PB", pb as f64),
                        ("WG", self.step_workgroup() as f64),
                    ],
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(scope_error(e, &format!("building the {label}"), 0));
        }
        cache.insert((nb, pb), p.clone());
        Ok(p)
    }

    fn check_health(&self, what: &str) -> Result<(), GpuError> {
        if let Some((reason, message)) = self.health.lost.lock().unwrap().clone() {
            return Err(GpuError::DeviceLost {
                what: what.to_string(),
                reason,
                message,
            });
        }
        let mut errs = self.health.uncaptured.lock().unwrap();
        if !errs.is_empty() {
            let message = errs.join("; ");
            errs.clear();
            return Err(GpuError::Validation {
                what: what.to_string(),
                message,
            });
        }
        Ok(())
    }

    /// The device's measured FP32 ceiling [GFLOP/s]: the best of five dispatches of
    /// shaders/peak_fma.wgsl (independent vec4 FMA chains), timed from submission to completion.
    pub fn fma_ceiling_gflops(&self) -> Result<f64, GpuError> {
        let (groups, iter) = if self.summary.is_software {
            (64u32, 256u32)
        } else {
            (8192, 4096)
        };
        let threads = groups as u64 * 256;
        let bytes = threads * 16;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("railfault peak_fma"),
                source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(PEAK_FMA_SHADER)),
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("railfault peak_fma"),
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[("ITER", iter as f64)],
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            });
        let out = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("railfault peak_fma out"),
            size: bytes,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        let bg = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("railfault peak_fma"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: out.as_entire_binding(),
            }],
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(scope_error(e, "building the FMA ceiling kernel", bytes));
        }
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("railfault peak_fma"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &bg, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            let t0 = std::time::Instant::now();
            self.queue.submit([enc.finish()]);
            self.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| GpuError::Poll {
                    what: "timing the FMA ceiling kernel".into(),
                    message: e.to_string(),
                })?;
            best = best.min(t0.elapsed().as_secs_f64());
            self.check_health("timing the FMA ceiling kernel")?;
        }
        Ok(threads as f64 * iter as f64 * 64.0 / best / 1e9)
    }

    /// Integrates `jobs` in batches, handing each finished batch to `on_batch(first_job,
    /// outputs)` as soon as it is read back. On an error the batches already handed over are
    /// complete and correct; the batch in flight is lost.
    pub fn run_batches(
        &self,
        jobs: &[RunJob],
        mut on_batch: impl FnMut(usize, Vec<RunOutput>),
    ) -> Result<(), GpuError> {
        let wg = self.step_workgroup();
        for range in schedule::split_batches(jobs, self.max_runs_per_batch(), wg, &self.limits)? {
            let first = range.start;
            let out = self.run_batch(&jobs[range], first)?;
            on_batch(first, out);
        }
        Ok(())
    }

    /// Integrates `jobs`; results in job order. On an error, returns the results of the batches
    /// that finished (jobs `0..finished.len()`) with the error.
    pub fn run(&self, jobs: &[RunJob]) -> Result<Vec<RunOutput>, PartialRun> {
        let mut finished = Vec::with_capacity(jobs.len());
        match self.run_batches(jobs, |_, out| finished.extend(out)) {
            Ok(()) => Ok(finished),
            Err(error) => Err(PartialRun {
                finished,
                total: jobs.len(),
                error: Box::new(error),
            }),
        }
    }

    /// One batch: upload, every chunk in one submission, one readback.
    fn run_batch(&self, jobs: &[RunJob], first_run: usize) -> Result<Vec<RunOutput>, GpuError> {
        let plan = Schedule::new(
            jobs,
            first_run,
            self.step_workgroup(),
            self.options.steps_per_dispatch,
        )?;
        self.check_health("starting a batch")?;
        let pipelines = plan
            .classes
            .iter()
            .map(|c| self.step_pipeline(c.nb, c.pb))
            .collect::<Result<Vec<_>, _>>()?;
        let stride = schedule::dispatch_stride(self.limits.min_uniform_buffer_offset_alignment);
        let dispatch_bytes = plan.dispatch_bytes(stride);
        let v4 = 16u64;
        let sizes = BatchSizes {
            track_inputs: std::mem::size_of_val(plan.track_inputs.as_slice()) as u64,
            lines: plan.line_phase.len().max(1) as u64 * v4,
            runs: std::mem::size_of_val(plan.runs.as_slice()) as u64,
            matrices: plan.matrices.len() as u64 * 64,
            nodes: plan.track_inputs.len() as u64 * plan.node_ring as u64 * v4,
            state: plan.slots() as u64 * NB_MAX as u64 * v4,
            sums: plan.sums_len.max(1) as u64 * v4,
            status: plan.slots() as u64 * 8,
        };
        let total_bytes = sizes.total() + dispatch_bytes.len() as u64;

        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut bufs = self.buffers.lock().unwrap_or_else(|e| e.into_inner());
        let dev = &self.device;
        let b_disp = bufs.dispatch.get(dev, dispatch_bytes.len() as u64);
        let b_inputs = bufs.track_inputs.get(dev, sizes.track_inputs);
        let b_phase = bufs.line_phase.get(dev, sizes.lines);
        let b_amp = bufs.line_amp.get(dev, sizes.lines);
        let b_runs = bufs.runs.get(dev, sizes.runs);
        let b_mats = bufs.matrices.get(dev, sizes.matrices);
        let b_nodes = bufs.nodes.get(dev, sizes.nodes);
        let b_state = bufs.state.get(dev, sizes.state);
        let b_sums = bufs.sums.get(dev, sizes.sums);
        let b_status = bufs.status.get(dev, sizes.status);
        let b_staging = bufs.staging.get(dev, sizes.sums + sizes.status);
        // `bufs` stays locked until the readback: another thread's batch must not overwrite
        // these buffers while this one is in flight.

        let q = &self.queue;
        q.write_buffer(&b_disp, 0, &dispatch_bytes);
        q.write_buffer(&b_inputs, 0, bytemuck::cast_slice(&plan.track_inputs));
        if !plan.line_phase.is_empty() {
            q.write_buffer(&b_phase, 0, bytemuck::cast_slice(&plan.line_phase));
            q.write_buffer(&b_amp, 0, bytemuck::cast_slice(&plan.line_amp));
        }
        q.write_buffer(&b_runs, 0, bytemuck::cast_slice(&plan.runs));
        q.write_buffer(&b_mats, 0, bytemuck::cast_slice(&plan.matrices));
        if self.options.poison_outputs {
            for (b, n) in [
                (&b_nodes, sizes.nodes),
                (&b_state, sizes.state),
                (&b_sums, sizes.sums),
            ] {
                let poison = vec![POISON_BITS; (n / 4) as usize];
                q.write_buffer(b, 0, bytemuck::cast_slice(&poison));
            }
        }

        let disp_size = std::mem::size_of::<Dispatch>() as u64;
        let node_bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("railfault node bind group"),
            layout: &self.node_layout,
            entries: &entries(vec![
                bind(&b_disp, disp_size),
                bind(&b_inputs, sizes.track_inputs),
                bind(&b_phase, sizes.lines),
                bind(&b_amp, sizes.lines),
                bind(&b_nodes, sizes.nodes),
            ]),
        });
        let step_bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("railfault step bind group"),
            layout: &self.step_layout,
            entries: &entries(vec![
                bind(&b_disp, disp_size),
                bind(&b_inputs, sizes.track_inputs),
                bind(&b_runs, sizes.runs),
                bind(&b_mats, sizes.matrices),
                bind(&b_nodes, sizes.nodes),
                bind(&b_state, sizes.state),
                bind(&b_sums, sizes.sums),
                bind(&b_status, sizes.status),
            ]),
        });

        // The chunks go in groups of submissions, each waited for, so a cancellation request
        // (a signal) stops the batch within one group's time instead of the whole batch's.
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("railfault batch"),
        });
        enc.clear_buffer(&b_status, 0, Some(sizes.status));
        for (g, group) in plan.ops.chunks(OPS_PER_SUBMISSION).enumerate() {
            if g > 0 {
                self.queue.submit([enc.finish()]);
                if let Err(e) = self.device.poll(wgpu::PollType::wait_indefinitely()) {
                    self.check_health("running a batch")?;
                    return Err(GpuError::Poll {
                        what: "running a batch".into(),
                        message: e.to_string(),
                    });
                }
                if let Some(signal) = crate::engine::cancel::requested() {
                    return Err(GpuError::Cancelled { signal });
                }
                enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("railfault batch"),
                });
            }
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
                        pass.set_pipeline(&pipelines[class as usize]);
                        pass.set_bind_group(0, &step_bg, &[entry * stride]);
                        pass.dispatch_workgroups(workgroups, 1, 1);
                    }
                }
            }
        }
        enc.copy_buffer_to_buffer(&b_sums, 0, &b_staging, 0, sizes.sums);
        enc.copy_buffer_to_buffer(&b_status, 0, &b_staging, sizes.sums, sizes.status);
        self.queue.submit([enc.finish()]);
        let val_err = pollster::block_on(val.pop());
        let oom_err = pollster::block_on(oom.pop());
        if let Some(e) = oom_err {
            return Err(scope_error(e, "allocating the batch buffers", total_bytes));
        }
        if let Some(e) = val_err {
            return Err(scope_error(e, "encoding the batch", total_bytes));
        }

        let data = self.read_back(&b_staging, sizes.sums + sizes.status)?;
        drop(bufs);
        self.check_health("running a batch")?;
        let (sums, status) = data.split_at((sizes.sums / 4) as usize);
        collect_outputs(jobs, first_run, &plan, sums, status)
    }

    fn read_back(&self, staging: &wgpu::Buffer, bytes: u64) -> Result<Vec<u32>, GpuError> {
        let slice = staging.slice(0..bytes);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        if let Err(e) = self.device.poll(wgpu::PollType::wait_indefinitely()) {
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

fn bind(b: &wgpu::Buffer, size: u64) -> wgpu::BindingResource<'_> {
    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
        buffer: b,
        offset: 0,
        size: NonZeroU64::new(size),
    })
}

fn entries(list: Vec<wgpu::BindingResource<'_>>) -> Vec<wgpu::BindGroupEntry<'_>> {
    list.into_iter()
        .enumerate()
        .map(|(i, resource)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource,
        })
        .collect()
}

struct BatchSizes {
    track_inputs: u64,
    lines: u64,
    runs: u64,
    matrices: u64,
    nodes: u64,
    state: u64,
    sums: u64,
    status: u64,
}

impl BatchSizes {
    fn total(&self) -> u64 {
        self.track_inputs
            + 2 * self.lines
            + self.runs
            + self.matrices
            + self.nodes
            + self.state
            + self.sums
            + self.status
    }
}

/// Checks the step counters and turns the Kahan pairs into mean squares.
fn collect_outputs(
    jobs: &[RunJob],
    first_run: usize,
    plan: &Schedule,
    sums: &[u32],
    status: &[u32],
) -> Result<Vec<RunOutput>, GpuError> {
    let mut out = Vec::with_capacity(jobs.len());
    for (i, job) in jobs.iter().enumerate() {
        let run = first_run + i;
        let slot = plan.slot_of_job[i] as usize;
        let r = plan.runs[slot];
        let (done, budget_hits) = (status[2 * slot] as u64, status[2 * slot + 1]);
        let expected = r.eval_end as u64;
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
        let p = job.system.n_outputs();
        let pb = p.div_ceil(4);
        let inv = 1.0 / r.window_steps as f64;
        let mut mean_square = Vec::with_capacity(r.n_windows as usize);
        for w in 0..r.n_windows as usize {
            let mut row = Vec::with_capacity(p);
            for q in 0..p {
                let b = r.sums_offset as usize + (w * pb + q / 4) * 2;
                let (sb, cb) = (sums[4 * b + q % 4], sums[4 * (b + 1) + q % 4]);
                if sb == POISON_BITS || cb == POISON_BITS {
                    return Err(GpuError::NotWritten { run, window: w });
                }
                let (s, c) = (f32::from_bits(sb) as f64, f32::from_bits(cb) as f64);
                let v = (s - c) * inv;
                if !v.is_finite() {
                    let end = job.grid.eval_start + (w + 1) * job.grid.window_steps;
                    return Err(GpuError::Diverged {
                        run,
                        window: w,
                        t_s: end as f64 * job.system.dt_s,
                    });
                }
                row.push(v);
            }
            mean_square.push(row);
        }
        out.push(RunOutput { mean_square });
    }
    Ok(out)
}
