//! The device's measured FP32 ceiling for `railfault bench`: shaders/peak_fma.wgsl on a
//! context's device, outside the engine's kernels.

use std::borrow::Cow;

use super::device::scope_error;
use super::shaders::{shader_source, Shader};
use super::{GpuContext, GpuError};

/// A pipeline of `shader` (outside the engine's kernels: its layout derived from the shader),
/// entry `main`, with its override `constants`.
pub(super) fn standalone_pipeline(
    device: &wgpu::Device,
    shader: Shader,
    constants: &[(&str, f64)],
) -> wgpu::ComputePipeline {
    let label = Some(shader.file_name());
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label,
        source: wgpu::ShaderSource::Wgsl(Cow::Owned(shader_source(shader))),
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label,
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants,
            zero_initialize_workgroup_memory: false,
        },
        cache: None,
    })
}

/// The device's measured FP32 ceiling \[GFLOP/s\]: the best of five dispatches of
/// shaders/peak_fma.wgsl (independent vec4 FMA chains), timed from submission to completion.
pub fn fma_ceiling_gflops(ctx: &GpuContext) -> Result<f64, GpuError> {
    let (groups, iter) = if ctx.adapter_info().is_software {
        (64u32, 256u32)
    } else {
        (8192, 4096)
    };
    let threads = groups as u64 * 256;
    let bytes = threads * 16;
    let device = &ctx.device().device;
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let pipeline = standalone_pipeline(device, Shader::PeakFma, &[("ITER", iter as f64)]);
    let out = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("railfault peak_fma out"),
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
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
        let mut enc =
            device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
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
        ctx.device().queue.submit([enc.finish()]);
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Poll {
                what: "timing the FMA ceiling kernel".into(),
                message: e.to_string(),
            })?;
        best = best.min(t0.elapsed().as_secs_f64());
        ctx.check_health("timing the FMA ceiling kernel")?;
    }
    Ok(threads as f64 * iter as f64 * 64.0 / best / 1e9)
}
