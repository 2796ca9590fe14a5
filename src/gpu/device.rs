//! The Vulkan side of the context: the instance, the adapters and their ranking, the probe
//! `--backend auto` uses, opening a device with this program's limits, and the device's health
//! (errors outside error scopes, loss).

use std::sync::{Arc, Mutex};

use super::GpuError;

use super::options::AdapterChoice;

/// What the chosen (or probed) adapter is.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterSummary {
    pub name: String,
    pub device_type: wgpu::DeviceType,
    pub backend: wgpu::Backend,
    pub driver: String,
    /// A CPU implementation (llvmpipe, lavapipe, SwiftShader): correct but slow.
    pub is_software: bool,
    /// The adapter's smallest and largest subgroup sizes.
    pub subgroup_sizes: (u32, u32),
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
            subgroup_sizes: (info.subgroup_min_size, info.subgroup_max_size),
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

/// Every Vulkan adapter present, best first (as [`probe`] ranks them), without opening a device.
pub fn adapters_present() -> Vec<AdapterSummary> {
    adapters(&new_instance())
        .into_iter()
        .map(|(_, s)| s)
        .collect()
}

/// Errors reported outside error scopes, and the device-lost callback's news.
#[derive(Default)]
pub(super) struct Health {
    lost: Mutex<Option<(String, String)>>,
    uncaptured: Mutex<Vec<String>>,
}

impl Health {
    /// The device's loss, or the errors reported since the last check, as the error of `what`.
    pub(super) fn check(&self, what: &str) -> Result<(), GpuError> {
        if let Some((reason, message)) = self.lost.lock().unwrap().clone() {
            return Err(GpuError::DeviceLost {
                what: what.to_string(),
                reason,
                message,
            });
        }
        let mut errs = self.uncaptured.lock().unwrap();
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
}

/// An open device and what it was opened on. The instance and adapter are kept alive for the
/// device's lifetime.
pub(super) struct Device {
    pub _instance: wgpu::Instance,
    pub _adapter: wgpu::Adapter,
    pub summary: AdapterSummary,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// The limits the device was opened with.
    pub limits: wgpu::Limits,
    /// Whether the device was opened with subgroup operations (the fleet kernel).
    pub subgroups: bool,
    pub health: Arc<Health>,
}

/// Chooses an adapter as `choice` says and opens a device with the adapter's buffer and
/// dispatch limits (on top of WebGPU's defaults, or the downlevel ones where the adapter falls
/// short of those), reporting errors and loss into [`Health`].
pub(super) fn open(choice: AdapterChoice) -> Result<Device, GpuError> {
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
    let pick = found.into_iter().find(|(_, s)| match choice {
        AdapterChoice::RequireHardware => !s.is_software,
        AdapterChoice::AllowSoftware => true,
    });
    let Some((adapter, summary)) = pick else {
        if choice == AdapterChoice::RequireHardware && listing != "none" {
            return Err(GpuError::SoftwareAdapter { adapters: listing });
        }
        let (wanted, hint) = match choice {
            AdapterChoice::RequireHardware => ("hardware", "; or use the CPU engine"),
            AdapterChoice::AllowSoftware => ("hardware or software", "; or use the CPU engine"),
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
    let subgroups = adapter.features().contains(wgpu::Features::SUBGROUP);
    let required_features = if subgroups {
        wgpu::Features::SUBGROUP
    } else {
        wgpu::Features::empty()
    };
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("railfault device"),
        required_features,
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
    Ok(Device {
        _instance: instance,
        _adapter: adapter,
        summary,
        device,
        queue,
        limits,
        subgroups,
        health,
    })
}

/// An error caught by an error scope, as the error of `what` (`bytes`: the allocation size).
pub(super) fn scope_error(e: wgpu::Error, what: &str, bytes: u64) -> GpuError {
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
