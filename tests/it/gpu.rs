//! The GPU engine: shaders valid without a GPU; the f32 algorithm (CPU mirror) and the GPU
//! against the f64 CPU engine on full-length runs.
//!
//! GPU tests need a Vulkan device; without one they print why and pass, unless
//! RAILFAULT_REQUIRE_GPU=1, which makes a missing device a failure. On a machine without a GPU,
//! `apt-get install mesa-vulkan-drivers libvulkan1` gives a CPU Vulkan device (llvmpipe).
//!
//! Tolerance: the GPU integrates in f32. Rounding the matrices to f32 perturbs the response by
//! ~1e-7 × (amplification of the lightly damped modes, ~1e3) and the state's rounding adds
//! ~1e-6; measured RMS errors are ≤ ~1e-4 at the axle boxes, ~1e-6 on the frame. A truncated
//! loop, a wrong input (phase error, wrong delay, missing ramp) or a lost chunk gives errors of
//! 1e-2 and more. So every point, window and run must agree within 1e-3 relative.

use std::path::Path;
use std::sync::Arc;

use railfault::engine::cpu::CpuBackend;
use railfault::engine::{self, Backend, PlanSpec, RunJob, RunOutput, RunPlan};
use railfault::gpu::{self, layout, mirror, AdapterChoice, GpuContext, GpuError, GpuOptions};
use railfault::model::{self, DampingFactors, ModelKind, VehicleParams};
use railfault::track::{self, TrackSpec};

/// Relative RMS tolerance GPU (f32) vs CPU (f64); reasoning in the module docs.
const RMS_RTOL: f64 = 1e-3;

const DT_S: f64 = 1.0 / 2048.0;

fn validate_wgsl(path: &Path) -> Result<(), String> {
    let src = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    let module = naga::front::wgsl::parse_str(&src).map_err(|e| e.emit_to_string(&src))?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .map_err(|e| e.emit_to_string(&src))?;
    Ok(())
}

/// Guards: every shader parses and validates (no GPU needed), and the ones the engine loads
/// are among them.
#[test]
fn every_shader_validates_with_naga() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("shaders/ exists") {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            if let Err(e) = validate_wgsl(&path) {
                panic!("{} does not validate:\n{e}", path.display());
            }
            names.push(path.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    for needed in ["step.wgsl", "track_nodes.wgsl"] {
        assert!(
            names.iter().any(|n| n == needed),
            "{needed} missing from {names:?}"
        );
    }
    assert_eq!(
        gpu::context::STEP_SHADER,
        std::fs::read_to_string(dir.join("step.wgsl")).unwrap()
    );
}
