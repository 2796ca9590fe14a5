//! What the kernels need of the device's float arithmetic, checked on the device: the Kahan
//! compensation of the window sums survives the device's shader compiler
//! (shaders/kahan_check.wgsl runs the kernels' own `kahan1`, `kahan2`, `kahan4`).

use std::sync::mpsc;

use wgpu::util::DeviceExt;

use super::ceiling::standalone_pipeline;
use super::device::scope_error;
use super::shaders::Shader;
use super::{GpuContext, GpuError};

/// Sums of one sequence on the device, each as f32 (sum, compensation); the value a kernel's
/// host reads is sum − compensation (formed in f64).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KahanSums {
    /// The plain f32 sum.
    pub plain: f32,
    /// `kahan1`, `kahan2`, `kahan4` with the opaque zero, as the kernels call them.
    pub kahan1: (f32, f32),
    pub kahan2: (f32, f32),
    pub kahan4: (f32, f32),
    /// `kahan1` with a literal zero, which the compiler may see through (and then may drop the
    /// compensation).
    pub literal_zero: (f32, f32),
}

/// Most values one check sums (one loop under llvmpipe's 65,535-iteration budget).
pub const KAHAN_CHECK_MAX: usize = 60_000;

/// The check's values: [`KAHAN_CHECK_MAX`] of 0.1 to 0.16 (none exact in f32), whose plain f32
/// sum is off by ~0.46 of 7,799.94 (~2,000 times the compensated sum's bound).
pub fn check_values() -> Vec<f32> {
    (0..KAHAN_CHECK_MAX)
        .map(|i| 0.1 + 0.01 * (i % 7) as f32)
        .collect()
}

/// Sums `values` (at most [`KAHAN_CHECK_MAX`]) on `ctx`'s device, one invocation.
pub fn kahan_sums(ctx: &GpuContext, values: &[f32]) -> Result<KahanSums, GpuError> {
    let values = &values[..values.len().min(KAHAN_CHECK_MAX)];
    let device = &ctx.device().device;
    let queue = &ctx.device().queue;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let pipeline = standalone_pipeline(device, Shader::KahanCheck, &[]);
    let input: Vec<f32> = if values.is_empty() {
        vec![0.0]
    } else {
        values.to_vec()
    };
    let values_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("railfault kahan_check values"),
        contents: bytemuck::cast_slice(&input),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let params = [values.len() as u32, 0];
    let params_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("railfault kahan_check params"),
        contents: bytemuck::cast_slice(&params),
        usage: wgpu::BufferUsages::STORAGE,
    });
    const OUT: u64 = 9 * 4;
    let out = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("railfault kahan_check out"),
        size: OUT,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("railfault kahan_check staging"),
        size: OUT,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("railfault kahan_check"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: values_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: params_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("railfault kahan_check"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }
    enc.copy_buffer_to_buffer(&out, 0, &staging, 0, OUT);
    queue.submit([enc.finish()]);
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(scope_error(e, "running the Kahan check kernel", OUT));
    }
    let slice = staging.slice(..);
    let (tx, rx) = mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    let poll = |what: &str| {
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| GpuError::Poll {
                what: what.into(),
                message: e.to_string(),
            })
    };
    poll("running the Kahan check kernel")?;
    let map_err = |message: String| GpuError::Map { message };
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(map_err(e.to_string())),
        Err(_) => return Err(map_err("the map callback never ran".into())),
    }
    let o: Vec<f32> = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| map_err(e.to_string()))?;
        bytemuck::cast_slice(&view).to_vec()
    };
    staging.unmap();
    ctx.check_health("running the Kahan check kernel")?;
    Ok(KahanSums {
        plain: o[0],
        kahan1: (o[1], o[2]),
        kahan2: (o[3], o[4]),
        kahan4: (o[5], o[6]),
        literal_zero: (o[7], o[8]),
    })
}
