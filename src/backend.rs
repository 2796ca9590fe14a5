//! Which engine integrates time-domain runs: `--backend auto|cpu|gpu` turned into a
//! [`Backend`], and the classification of engine errors into the user's (exit 2) and the
//! device's (exit 1).
//!
//! Must not: print (the selection's messages are returned to the command).

use crate::engine::{batched::BatchedBackend, Backend, EngineError};
use crate::gpu::{self, AdapterChoice, GpuBackend, GpuError, GpuOptions};

/// Which engine integrates time-domain runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendChoice {
    /// A hardware GPU if one is present, else the batched CPU engine.
    Auto,
    /// The batched CPU f64 engine.
    Cpu,
    /// The GPU f32 engine on any Vulkan adapter (software ones included).
    Gpu,
}

/// The selected backend and the lines that say how it was chosen.
pub struct Selected {
    pub backend: Box<dyn Backend>,
    pub notes: Vec<String>,
}

/// Picks the backend for `choice`.
pub fn select(choice: BackendChoice) -> anyhow::Result<Selected> {
    let mut notes = Vec::new();
    let backend: Box<dyn Backend> = match choice {
        BackendChoice::Cpu => Box::new(BatchedBackend::new()),
        BackendChoice::Gpu => gpu_backend(false)?,
        BackendChoice::Auto => match hardware_gpu() {
            Some(name) => {
                notes.push(format!("backend: auto found a hardware GPU ({name})"));
                gpu_backend(true)?
            }
            None => {
                notes.push("backend: auto found no hardware GPU; using the CPU engine".into());
                Box::new(BatchedBackend::new())
            }
        },
    };
    notes.push(format!("backend: {}", backend.describe()));
    Ok(Selected { backend, notes })
}

/// The name of a hardware (non-software) adapter, if one is present.
fn hardware_gpu() -> Option<String> {
    gpu::probe()
        .filter(|a| !a.is_software)
        .map(|a| a.name.clone())
}

/// The GPU backend (`require_hardware`: refuse a software adapter).
fn gpu_backend(require_hardware: bool) -> anyhow::Result<Box<dyn Backend>> {
    let options = GpuOptions {
        adapter: if require_hardware {
            AdapterChoice::RequireHardware
        } else {
            AdapterChoice::AllowSoftware
        },
        ..GpuOptions::default()
    };
    Ok(Box::new(GpuBackend::new(options)?))
}

/// Whether an engine error is the user's to fix (exit 2: no device, a job the GPU cannot take)
/// rather than a device failure mid-run (exit 1); `None` when the error is not an engine's.
pub fn is_user_error(e: &anyhow::Error) -> Option<bool> {
    for cause in e.chain() {
        if let Some(g) = cause.downcast_ref::<GpuError>() {
            return Some(matches!(
                g,
                GpuError::NoAdapter { .. } | GpuError::Unsupported { .. }
            ));
        }
        match cause.downcast_ref::<EngineError>() {
            Some(EngineError::Gpu(_)) => return Some(false),
            Some(EngineError::Unsupported { .. }) => return Some(true),
            _ => {}
        }
    }
    None
}
