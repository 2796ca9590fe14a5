//! Which engine integrates time-domain runs: `--backend auto|cpu|gpu` turned into a
//! [`Backend`], and the classification of engine errors into the user's (exit 2) and the
//! device's (exit 1).
//!
//! The GPU engine's environment variables are read here and nowhere else, once per selection,
//! into [`GpuOptions`] ([`gpu_options`]); the engine and the tests take the options.
//!
//! Must not: print (the selection's messages are returned to the command).

use crate::engine::{batched::BatchedBackend, Backend, EngineError};
use crate::gpu::{self, AdapterChoice, Chunks, GpuError, GpuOptions};

/// `1`: `--backend gpu` and `railfault bench` may run on a software adapter (llvmpipe: CPU
/// speed); without it they refuse one (exit 2). `auto` never picks a software adapter.
pub const ALLOW_SOFTWARE_GPU: &str = "RAILFAULT_ALLOW_SOFTWARE_GPU";
/// `1`: shader modules without naga's runtime checks ([`GpuOptions::trusted_shaders`]).
pub const GPU_TRUSTED: &str = "RAILFAULT_GPU_TRUSTED";
/// `8` or `16`: lanes per run of the fleet kernel ([`GpuOptions::fleet_lanes`]).
pub const GPU_LANES: &str = "RAILFAULT_GPU_LANES";
/// Steps per dispatch ([`Chunks::Steps`]), 1 to [`MAX_CHUNK_STEPS`].
pub const GPU_CHUNK_STEPS: &str = "RAILFAULT_GPU_CHUNK_STEPS";
/// The longest chunk [`GPU_CHUNK_STEPS`] may ask for.
pub const MAX_CHUNK_STEPS: u32 = 1 << 20;
/// Milliseconds of device time a chunk is paced to ([`Chunks::PacedMs`]), 1 to
/// [`MAX_CHUNK_MS`]; on hardware the default is 50 ([`gpu::pacing::CHUNK_TARGET_MS`]).
/// [`GPU_CHUNK_STEPS`] and this exclude each other.
pub const GPU_CHUNK_MS: &str = "RAILFAULT_GPU_CHUNK_MS";
/// The longest pacing target [`GPU_CHUNK_MS`] may ask for (a display GPU's watchdog fires at
/// ~2 s).
pub const MAX_CHUNK_MS: f64 = 1000.0;

/// A GPU environment variable with a value the engine does not take.
#[derive(Debug, thiserror::Error)]
#[error("{name}={value:?}: allowed {allowed}")]
pub struct GpuEnvError {
    pub name: &'static str,
    pub value: String,
    pub allowed: &'static str,
}

/// The GPU options for `choice` from the environment, read once: the adapter
/// ([`ALLOW_SOFTWARE_GPU`]: a software adapter only for `--backend gpu` with the variable set)
/// and the toggles ([`GPU_TRUSTED`], [`GPU_LANES`], [`GPU_CHUNK_STEPS`], [`GPU_CHUNK_MS`]).
pub fn gpu_options(choice: BackendChoice) -> Result<GpuOptions, GpuEnvError> {
    gpu_options_from(choice, |k| std::env::var(k).ok())
}

/// [`gpu_options`] with the variables from `var` (for tests: no environment writes).
pub fn gpu_options_from(
    choice: BackendChoice,
    var: impl Fn(&str) -> Option<String>,
) -> Result<GpuOptions, GpuEnvError> {
    let get = |name: &'static str| var(name).filter(|v| !v.is_empty());
    let flag = |name: &'static str| match get(name).as_deref() {
        None | Some("0") => Ok(false),
        Some("1") => Ok(true),
        Some(v) => Err(GpuEnvError {
            name,
            value: v.to_string(),
            allowed: "0 or 1",
        }),
    };
    let allow_software = flag(ALLOW_SOFTWARE_GPU)?;
    let trusted_shaders = flag(GPU_TRUSTED)?;
    let fleet_lanes = match get(GPU_LANES).as_deref() {
        None => None,
        Some("8") => Some(8),
        Some("16") => Some(16),
        Some(v) => {
            return Err(GpuEnvError {
                name: GPU_LANES,
                value: v.to_string(),
                allowed: "8 or 16",
            })
        }
    };
    let steps = ranged(
        get(GPU_CHUNK_STEPS),
        GPU_CHUNK_STEPS,
        1..=MAX_CHUNK_STEPS,
        "1 to 1048576 steps",
    )?;
    let paced_ms = ranged(
        get(GPU_CHUNK_MS),
        GPU_CHUNK_MS,
        1.0..=MAX_CHUNK_MS,
        "1 to 1000 milliseconds",
    )?;
    let chunks = match (steps, paced_ms) {
        (Some(_), Some(ms)) => {
            return Err(GpuEnvError {
                name: GPU_CHUNK_MS,
                value: ms.to_string(),
                allowed: "unset while RAILFAULT_GPU_CHUNK_STEPS is set",
            })
        }
        (Some(n), None) => Chunks::Steps(n),
        (None, Some(ms)) => Chunks::PacedMs(ms),
        (None, None) => Chunks::Auto,
    };
    Ok(GpuOptions {
        adapter: if allow_software && choice == BackendChoice::Gpu {
            AdapterChoice::AllowSoftware
        } else {
            AdapterChoice::RequireHardware
        },
        trusted_shaders,
        fleet_lanes,
        chunks,
        ..GpuOptions::default()
    })
}

/// The value of variable `name` (`value`, unset: `None`) parsed and within `range`, or the
/// error naming it and what it `allowed`.
fn ranged<T: std::str::FromStr + PartialOrd>(
    value: Option<String>,
    name: &'static str,
    range: std::ops::RangeInclusive<T>,
    allowed: &'static str,
) -> Result<Option<T>, GpuEnvError> {
    let Some(v) = value else { return Ok(None) };
    match v.parse::<T>() {
        Ok(x) if range.contains(&x) => Ok(Some(x)),
        _ => Err(GpuEnvError {
            name,
            value: v,
            allowed,
        }),
    }
}

/// Which engine integrates time-domain runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendChoice {
    /// A hardware GPU if one is present, else the batched CPU engine.
    Auto,
    /// The batched CPU f64 engine.
    Cpu,
    /// The GPU f32 engine on a hardware adapter (a software one only with
    /// [`ALLOW_SOFTWARE_GPU`] set, [`AdapterChoice::AllowSoftware`]).
    Gpu,
}

/// The selected backend and the lines that say how it was chosen.
pub struct Selected {
    pub backend: Box<dyn Backend>,
    pub notes: Vec<String>,
}

/// Picks the backend for `choice`, the GPU options from the environment ([`gpu_options`]).
pub fn select(choice: BackendChoice) -> anyhow::Result<Selected> {
    let options = match choice {
        BackendChoice::Cpu => GpuOptions::default(),
        _ => gpu_options(choice)?,
    };
    select_with(choice, options)
}

/// Picks the backend for `choice` with the GPU engine's `options` (`auto` always requires a
/// hardware adapter, whatever `options.adapter` says).
pub fn select_with(choice: BackendChoice, options: GpuOptions) -> anyhow::Result<Selected> {
    let mut notes = Vec::new();
    let backend: Box<dyn Backend> = match choice {
        BackendChoice::Cpu => Box::new(BatchedBackend::new()),
        BackendChoice::Gpu => gpu_engine(options)?,
        BackendChoice::Auto => match hardware_gpu() {
            Some(name) => {
                notes.push(format!("backend: auto found a hardware GPU ({name})"));
                gpu_engine(GpuOptions {
                    adapter: AdapterChoice::RequireHardware,
                    ..options
                })?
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

/// [`select`] for runs of `model` with `inputs` track inputs: where the GPU kernels cannot take
/// the model's systems (the 25-DOF model: 50 states and 18 outputs), `gpu` is refused with a
/// message that says why (exit 2) and `auto` takes the CPU engine.
pub fn select_for(
    choice: BackendChoice,
    model: crate::model::ModelKind,
    inputs: crate::model::Inputs,
) -> anyhow::Result<Selected> {
    let m = model.inputs_for(inputs).count();
    let (n, p) = (2 * model.dofs(), model.point_names().len());
    let Err(why) = gpu::layout::check_shape(n, m, p) else {
        return select(choice);
    };
    let why = format!(
        "the {}-DOF model ({n} states, {p} outputs, {m} track inputs: {why})",
        model.label()
    );
    match choice {
        BackendChoice::Gpu => anyhow::bail!(crate::remedy::Refusal::new(
            format!("the GPU engine cannot run {why}"),
            crate::remedy::Remedy::CpuEngine,
        )),
        BackendChoice::Cpu => select(BackendChoice::Cpu),
        BackendChoice::Auto => {
            let mut s = select_with(BackendChoice::Cpu, GpuOptions::default())?;
            s.notes
                .insert(0, format!("backend: auto takes the CPU engine for {why}"));
            Ok(s)
        }
    }
}

/// The name of a hardware (non-software) adapter, if one is present.
#[cfg(feature = "gpu")]
fn hardware_gpu() -> Option<String> {
    gpu::probe()
        .filter(|a| !a.is_software)
        .map(|a| a.name.clone())
}

/// Without the GPU engine there is no GPU to find.
#[cfg(not(feature = "gpu"))]
fn hardware_gpu() -> Option<String> {
    None
}

/// The GPU engine with `options`.
#[cfg(feature = "gpu")]
fn gpu_engine(options: GpuOptions) -> Result<Box<dyn Backend>, GpuError> {
    Ok(Box::new(gpu::GpuBackend::new(options)?))
}

/// Refused: this build has no GPU engine.
#[cfg(not(feature = "gpu"))]
fn gpu_engine(_: GpuOptions) -> Result<Box<dyn Backend>, GpuError> {
    Err(GpuError::NotBuilt)
}

/// Whether an engine error is the user's to fix (exit 2: no device, a job the GPU cannot take)
/// rather than a device failure mid-run (exit 1); `None` when the error is not an engine's.
pub fn is_user_error(e: &anyhow::Error) -> Option<bool> {
    let users = |g: &GpuError| {
        matches!(
            g,
            GpuError::NoAdapter { .. }
                | GpuError::SoftwareAdapter { .. }
                | GpuError::Unsupported { .. }
                | GpuError::NotBuilt
        )
    };
    for cause in e.chain() {
        if let Some(g) = gpu_error_of(cause) {
            return Some(users(g));
        }
        match cause.downcast_ref::<EngineError>() {
            Some(EngineError::Gpu(_)) => return Some(false),
            Some(EngineError::Unsupported { .. }) => return Some(true),
            _ => {}
        }
    }
    None
}

/// The GPU engine's own error in `cause`: the cause itself, or the one an engine error carries
/// (a partial run's too).
pub fn gpu_error_of<'a>(cause: &'a (dyn std::error::Error + 'static)) -> Option<&'a GpuError> {
    if let Some(g) = cause.downcast_ref::<GpuError>() {
        return Some(g);
    }
    match cause.downcast_ref::<EngineError>() {
        Some(EngineError::Gpu(g)) => g
            .downcast_ref::<GpuError>()
            .or_else(|| g.downcast_ref::<gpu::PartialRun>().map(|p| &*p.error)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The toggles read into the options, and a value outside the allowed ones names the
    /// variable and what it takes.
    #[test]
    fn gpu_toggles_parse_into_options_or_name_the_variable() {
        let with = |vars: &'static [(&'static str, &'static str)]| {
            gpu_options_from(BackendChoice::Gpu, move |k| {
                vars.iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            })
        };
        let none = with(&[]).unwrap();
        assert_eq!(none.chunks, Chunks::Auto);
        assert!(!none.trusted_shaders);
        let o = with(&[
            (GPU_TRUSTED, "1"),
            (GPU_LANES, "16"),
            (GPU_CHUNK_STEPS, "300"),
        ])
        .unwrap();
        assert!(o.trusted_shaders);
        assert_eq!(o.fleet_lanes, Some(16));
        assert_eq!(o.chunks, Chunks::Steps(300));
        assert_eq!(
            with(&[(GPU_CHUNK_MS, "20")]).unwrap().chunks,
            Chunks::PacedMs(20.0)
        );
        for (vars, name, allowed) in [
            (&[(GPU_CHUNK_MS, "0.5")][..], GPU_CHUNK_MS, "1 to 1000"),
            (&[(GPU_CHUNK_MS, "2000")][..], GPU_CHUNK_MS, "1 to 1000"),
            (&[(GPU_CHUNK_MS, "fast")][..], GPU_CHUNK_MS, "1 to 1000"),
            (
                &[(GPU_CHUNK_STEPS, "0")][..],
                GPU_CHUNK_STEPS,
                "1 to 1048576",
            ),
            (
                &[(GPU_CHUNK_STEPS, "300"), (GPU_CHUNK_MS, "20")][..],
                GPU_CHUNK_MS,
                "unset while",
            ),
            (&[(GPU_LANES, "12")][..], GPU_LANES, "8 or 16"),
        ] {
            let vars: &'static [(&'static str, &'static str)] = vars;
            let e = with(vars).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(allowed), "{vars:?}: {e}");
        }
    }

    /// A GPU error that reaches the command through the engine keeps its type: a device lost
    /// or out of memory mid-run is the machine's (exit 1), a missing adapter the user's (exit
    /// 2), with the GPU's own message in the engine's.
    #[test]
    fn a_gpu_error_through_the_engine_keeps_its_kind() {
        let through = |g: GpuError| anyhow::Error::new(EngineError::from(g));
        let oom = through(GpuError::OutOfMemory {
            what: "allocating the batch".into(),
            bytes: 1 << 30,
        });
        assert_eq!(is_user_error(&oom), Some(false));
        assert!(oom
            .to_string()
            .contains("out of GPU memory while allocating the batch"));
        let none = through(GpuError::NoAdapter {
            wanted: "hardware",
            found: "none".into(),
            hint: "",
        });
        assert_eq!(is_user_error(&none), Some(true));
        let partial = anyhow::Error::new(EngineError::from(gpu::PartialRun {
            finished: Vec::new(),
            total: 4,
            error: Box::new(GpuError::SoftwareAdapter {
                adapters: "llvmpipe".into(),
            }),
        }));
        assert_eq!(is_user_error(&partial), Some(true));
        assert_eq!(is_user_error(&anyhow::anyhow!("not an engine's")), None);
    }

    /// Built without the GPU engine: `--backend gpu` is refused as the user's to fix (exit 2)
    /// naming the feature, and `auto` takes the CPU engine.
    #[cfg(not(feature = "gpu"))]
    #[test]
    fn without_the_gpu_feature_gpu_is_refused_and_auto_is_the_cpu() {
        let e = select_with(BackendChoice::Gpu, GpuOptions::default())
            .err()
            .expect("refused");
        assert_eq!(is_user_error(&e), Some(true));
        assert!(e.to_string().contains("cargo feature `gpu`"), "{e}");
        let auto = select_with(BackendChoice::Auto, GpuOptions::default()).unwrap();
        assert!(auto.backend.describe().starts_with("CPU f64"));
    }
}
