//! The GPU memory of a batch: buffers reused across batches and regrown when too small, their
//! sizes for one [`Schedule`], the upload, and the bind groups of the two kernels, laid out as
//! [`Shader::bindings`] lists them.

use std::num::NonZeroU64;

use super::band::BAND_CHANNELS_MAX;
use super::layout::{Dispatch, POISON_BITS, STATE_BLOCKS_MAX};
use super::schedule::Schedule;
use super::shaders::{Access, Shader};

/// A buffer that is reused across batches and regrown when too small.
pub(super) struct Grow {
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

    /// The buffer, of at least `size` bytes; regrown to 1.5× its old size when that is larger,
    /// but never past the device's largest buffer and storage binding (so growth never asks
    /// for more than the device takes when the batch itself fits).
    fn get(&mut self, device: &wgpu::Device, size: u64) -> wgpu::Buffer {
        let size = size.max(16).next_multiple_of(256);
        match &self.buf {
            Some(b) if b.size() >= size => b.clone(),
            old => {
                let l = device.limits();
                let cap = l.max_buffer_size.min(l.max_storage_buffer_binding_size) / 256 * 256;
                let grown = old
                    .as_ref()
                    .map_or(0, |b| b.size() / 2 * 3)
                    .next_multiple_of(256)
                    .min(cap);
                let size = size.max(grown);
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

/// Bytes of each buffer a batch uses.
pub(super) struct BatchSizes {
    pub dispatch: u64,
    pub track_inputs: u64,
    /// Each of the two line arrays.
    pub lines: u64,
    pub runs: u64,
    pub matrices: u64,
    pub nodes: u64,
    pub state: u64,
    /// The band filters' states: [`BAND_CHANNELS_MAX`] vec4 per slot when the batch filters bands.
    pub band_state: u64,
    pub sums: u64,
    pub status: u64,
}

impl BatchSizes {
    /// The sizes for `plan` with `dispatch_bytes` of dispatch constants.
    pub fn of(plan: &Schedule, dispatch_bytes: usize) -> Self {
        let v4 = 16u64;
        Self {
            dispatch: dispatch_bytes as u64,
            track_inputs: std::mem::size_of_val(plan.track_inputs.as_slice()) as u64,
            lines: plan.line_phase.len().max(1) as u64 * v4,
            runs: std::mem::size_of_val(plan.runs.as_slice()) as u64,
            matrices: std::mem::size_of_val(plan.matrices.as_slice()) as u64,
            nodes: plan.track_inputs.len() as u64 * plan.node_ring as u64 * 2 * v4,
            state: plan.slots() as u64 * STATE_BLOCKS_MAX as u64 * v4,
            band_state: if plan.has_bands() {
                plan.slots() as u64 * BAND_CHANNELS_MAX as u64 * v4
            } else {
                v4
            },
            sums: plan.sums_len.max(1) as u64 * v4,
            status: plan.slots() as u64 * 8,
        }
    }

    /// Every device buffer but the staging one.
    pub fn total(&self) -> u64 {
        self.dispatch
            + self.track_inputs
            + 2 * self.lines
            + self.runs
            + self.matrices
            + self.nodes
            + self.state
            + self.band_state
            + self.sums
            + self.status
    }

    /// The readback: the sums, then the step counters.
    pub fn staging(&self) -> u64 {
        self.sums + self.status
    }
}

/// The reusable buffers of a context. Locked for the whole of a batch: another thread's batch
/// must not overwrite them while one is in flight.
pub(super) struct Buffers {
    dispatch: Grow,
    track_inputs: Grow,
    line_phase: Grow,
    line_amp: Grow,
    runs: Grow,
    matrices: Grow,
    nodes: Grow,
    state: Grow,
    band_state: Grow,
    sums: Grow,
    status: Grow,
    staging: Grow,
}

/// Handles to the buffers of one batch, each at least its [`BatchSizes`] size.
pub(super) struct BatchBuffers {
    pub dispatch: wgpu::Buffer,
    pub track_inputs: wgpu::Buffer,
    pub line_phase: wgpu::Buffer,
    pub line_amp: wgpu::Buffer,
    pub runs: wgpu::Buffer,
    pub matrices: wgpu::Buffer,
    pub nodes: wgpu::Buffer,
    pub state: wgpu::Buffer,
    pub band_state: wgpu::Buffer,
    pub sums: wgpu::Buffer,
    pub status: wgpu::Buffer,
    pub staging: wgpu::Buffer,
}

impl Buffers {
    pub fn new() -> Self {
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
            band_state: Grow::new("railfault band filter states", rw),
            sums: Grow::new("railfault window sums", rw),
            status: Grow::new("railfault step counters", rw),
            staging: Grow::new("railfault readback", U::MAP_READ | U::COPY_DST),
        }
    }

    /// The buffers for a batch of `sizes`, grown where too small.
    pub fn for_batch(&mut self, dev: &wgpu::Device, sizes: &BatchSizes) -> BatchBuffers {
        BatchBuffers {
            dispatch: self.dispatch.get(dev, sizes.dispatch),
            track_inputs: self.track_inputs.get(dev, sizes.track_inputs),
            line_phase: self.line_phase.get(dev, sizes.lines),
            line_amp: self.line_amp.get(dev, sizes.lines),
            runs: self.runs.get(dev, sizes.runs),
            matrices: self.matrices.get(dev, sizes.matrices),
            nodes: self.nodes.get(dev, sizes.nodes),
            state: self.state.get(dev, sizes.state),
            band_state: self.band_state.get(dev, sizes.band_state),
            sums: self.sums.get(dev, sizes.sums),
            status: self.status.get(dev, sizes.status),
            staging: self.staging.get(dev, sizes.staging()),
        }
    }
}

impl BatchBuffers {
    /// Writes the plan's inputs (each chunk's dispatch constants are written before it); with
    /// `poison`, fills the outputs with [`POISON_BITS`] so that anything the shaders fail to
    /// write is caught at readback.
    pub fn upload(&self, q: &wgpu::Queue, plan: &Schedule, sizes: &BatchSizes, poison: bool) {
        q.write_buffer(
            &self.track_inputs,
            0,
            bytemuck::cast_slice(&plan.track_inputs),
        );
        if !plan.line_phase.is_empty() {
            q.write_buffer(&self.line_phase, 0, bytemuck::cast_slice(&plan.line_phase));
            q.write_buffer(&self.line_amp, 0, bytemuck::cast_slice(&plan.line_amp));
        }
        q.write_buffer(&self.runs, 0, bytemuck::cast_slice(&plan.runs));
        q.write_buffer(&self.matrices, 0, bytemuck::cast_slice(&plan.matrices));
        if poison {
            for (b, n) in [
                (&self.nodes, sizes.nodes),
                (&self.state, sizes.state),
                (&self.band_state, sizes.band_state),
                (&self.sums, sizes.sums),
            ] {
                let fill = vec![POISON_BITS; (n / 4) as usize];
                q.write_buffer(b, 0, bytemuck::cast_slice(&fill));
            }
        }
    }

    /// The node kernel's bindings (shaders/track_nodes.wgsl).
    pub fn node_bind_group(
        &self,
        dev: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        sizes: &BatchSizes,
    ) -> wgpu::BindGroup {
        dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("railfault node bind group"),
            layout,
            entries: &entries(
                Shader::TrackNodes,
                vec![
                    ("disp", bind(&self.dispatch, DISPATCH_BYTES)),
                    ("inputs", bind(&self.track_inputs, sizes.track_inputs)),
                    ("line_phase", bind(&self.line_phase, sizes.lines)),
                    ("line_amp", bind(&self.line_amp, sizes.lines)),
                    ("nodes", bind(&self.nodes, sizes.nodes)),
                ],
            ),
        })
    }

    /// A step kernel's bindings (shaders/step.wgsl, or shaders/fleet.wgsl, which reads the
    /// system buffer as vec4 `coefs`).
    pub fn step_bind_group(
        &self,
        dev: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        sizes: &BatchSizes,
        shader: Shader,
    ) -> wgpu::BindGroup {
        let systems = if shader == Shader::Fleet {
            "coefs"
        } else {
            "matrices"
        };
        dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("railfault step bind group"),
            layout,
            entries: &entries(
                shader,
                vec![
                    ("disp", bind(&self.dispatch, DISPATCH_BYTES)),
                    ("inputs", bind(&self.track_inputs, sizes.track_inputs)),
                    ("runs", bind(&self.runs, sizes.runs)),
                    (systems, bind(&self.matrices, sizes.matrices)),
                    ("nodes", bind(&self.nodes, sizes.nodes)),
                    ("state", bind(&self.state, sizes.state)),
                    ("sums", bind(&self.sums, sizes.sums)),
                    ("status", bind(&self.status, sizes.status)),
                    ("band_state", bind(&self.band_state, sizes.band_state)),
                ],
            ),
        })
    }
}

/// One entry of the dispatch uniform is bound at a time (dynamic offset).
const DISPATCH_BYTES: u64 = std::mem::size_of::<Dispatch>() as u64;

/// The bind-group layout of `shader`'s bindings ([`Shader::bindings`]), visible to compute.
pub(super) fn bind_layout(
    device: &wgpu::Device,
    label: &str,
    shader: Shader,
) -> wgpu::BindGroupLayout {
    let entries: Vec<_> = shader
        .bindings()
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let (ty, has_dynamic_offset) = match b.access {
                Access::Uniform => (wgpu::BufferBindingType::Uniform, true),
                Access::Read => (wgpu::BufferBindingType::Storage { read_only: true }, false),
                Access::ReadWrite => (wgpu::BufferBindingType::Storage { read_only: false }, false),
            };
            wgpu::BindGroupLayoutEntry {
                binding: i as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty,
                    has_dynamic_offset,
                    min_binding_size: None,
                },
                count: None,
            }
        })
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &entries,
    })
}

fn bind(b: &wgpu::Buffer, size: u64) -> wgpu::BindingResource<'_> {
    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
        buffer: b,
        offset: 0,
        size: NonZeroU64::new(size),
    })
}

/// The entries of a bind group of `shader`, given by WGSL name in binding order; a list that
/// does not follow [`Shader::bindings`] is a bug here, caught before wgpu sees it.
fn entries<'a>(
    shader: Shader,
    list: Vec<(&str, wgpu::BindingResource<'a>)>,
) -> Vec<wgpu::BindGroupEntry<'a>> {
    let names: Vec<&str> = list.iter().map(|(n, _)| *n).collect();
    let want: Vec<&str> = shader.bindings().iter().map(|b| b.name).collect();
    assert_eq!(names, want, "bind group of {shader:?}");
    list.into_iter()
        .enumerate()
        .map(|(i, (_, resource))| wgpu::BindGroupEntry {
            binding: i as u32,
            resource,
        })
        .collect()
}
