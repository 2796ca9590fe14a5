//! The kernels' WGSL, embedded at build time, and the bindings each kernel declares.
//!
//! A kernel is compiled from shaders/common.wgsl (the structs the host shares with the kernels,
//! twins of those in [`super::layout`]) followed by its own file, so each shared struct is
//! declared once (the step kernels also get shaders/input.wgsl and shaders/band.wgsl, the
//! functions they share); [`shader_source`] joins them, for the pipelines and for the tests
//! alike.

/// shaders/common.wgsl: the shared structs.
pub const COMMON_SOURCE: &str = include_str!("../../shaders/common.wgsl");
/// shaders/input.wgsl: the track input under a wheelset, for both step kernels.
pub const INPUT_SOURCE: &str = include_str!("../../shaders/input.wgsl");
/// shaders/band.wgsl: one band filter step, for both step kernels.
pub const BAND_SOURCE: &str = include_str!("../../shaders/band.wgsl");

/// A kernel of the engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shader {
    /// shaders/track_nodes.wgsl: the track-input nodes.
    TrackNodes,
    /// shaders/step.wgsl: the dense state recursion and the window sums, one run per
    /// invocation, one system per workgroup.
    Step,
    /// shaders/fleet.wgsl: the modal recursion, L lanes of a subgroup per run, any system per
    /// run (needs subgroup operations).
    Fleet,
    /// shaders/peak_fma.wgsl: the FP32 ceiling for `railfault bench`.
    PeakFma,
    /// shaders/kahan_check.wgsl: the kernels' Kahan sums on the device ([`super::numerics`]).
    KahanCheck,
}

/// How a binding is declared, and so how the host lays it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// `var<uniform>`, bound with a dynamic offset (one `Dispatch` entry per dispatch).
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

/// One binding of group 0: its WGSL variable and access. Its index is its place in the list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    pub name: &'static str,
    pub access: Access,
}

const fn b(name: &'static str, access: Access) -> Binding {
    Binding { name, access }
}

/// Keep in sync with the `@binding`s of shaders/track_nodes.wgsl.
const NODE_BINDINGS: [Binding; 5] = [
    b("disp", Access::Uniform),
    b("inputs", Access::Read),
    b("line_phase", Access::Read),
    b("line_amp", Access::Read),
    b("nodes", Access::ReadWrite),
];

/// Keep in sync with the `@binding`s of shaders/step.wgsl.
const STEP_BINDINGS: [Binding; 9] = [
    b("disp", Access::Uniform),
    b("inputs", Access::Read),
    b("runs", Access::Read),
    b("matrices", Access::Read),
    b("nodes", Access::Read),
    b("state", Access::ReadWrite),
    b("sums", Access::ReadWrite),
    b("status", Access::ReadWrite),
    b("band_state", Access::ReadWrite),
];

/// Keep in sync with the `@binding`s of shaders/fleet.wgsl (the step kernel's, with the system
/// buffer read as vec4).
const FLEET_BINDINGS: [Binding; 9] = [
    b("disp", Access::Uniform),
    b("inputs", Access::Read),
    b("runs", Access::Read),
    b("coefs", Access::Read),
    b("nodes", Access::Read),
    b("state", Access::ReadWrite),
    b("sums", Access::ReadWrite),
    b("status", Access::ReadWrite),
    b("band_state", Access::ReadWrite),
];

/// shaders/peak_fma.wgsl (its pipeline derives the layout from the shader).
const PEAK_FMA_BINDINGS: [Binding; 1] = [b("out", Access::ReadWrite)];

/// shaders/kahan_check.wgsl (its pipeline derives the layout from the shader).
const KAHAN_CHECK_BINDINGS: [Binding; 3] = [
    b("kahan_values", Access::Read),
    b("kahan_params", Access::Read),
    b("kahan_out", Access::ReadWrite),
];

impl Shader {
    pub const ALL: [Shader; 5] = [
        Shader::TrackNodes,
        Shader::Step,
        Shader::Fleet,
        Shader::PeakFma,
        Shader::KahanCheck,
    ];

    /// Its file under shaders/.
    pub fn file_name(self) -> &'static str {
        match self {
            Shader::TrackNodes => "track_nodes.wgsl",
            Shader::Step => "step.wgsl",
            Shader::Fleet => "fleet.wgsl",
            Shader::PeakFma => "peak_fma.wgsl",
            Shader::KahanCheck => "kahan_check.wgsl",
        }
    }

    /// Its own file, without common.wgsl.
    pub fn own_source(self) -> &'static str {
        match self {
            Shader::TrackNodes => include_str!("../../shaders/track_nodes.wgsl"),
            Shader::Step => include_str!("../../shaders/step.wgsl"),
            Shader::Fleet => include_str!("../../shaders/fleet.wgsl"),
            Shader::PeakFma => include_str!("../../shaders/peak_fma.wgsl"),
            Shader::KahanCheck => include_str!("../../shaders/kahan_check.wgsl"),
        }
    }

    /// Its bindings of group 0, in binding order: what the host's bind-group layout and bind
    /// groups follow (src/gpu/buffers.rs).
    pub fn bindings(self) -> &'static [Binding] {
        match self {
            Shader::TrackNodes => &NODE_BINDINGS,
            Shader::Step => &STEP_BINDINGS,
            Shader::Fleet => &FLEET_BINDINGS,
            Shader::PeakFma => &PEAK_FMA_BINDINGS,
            Shader::KahanCheck => &KAHAN_CHECK_BINDINGS,
        }
    }

    /// Whether it uses subgroup operations (the device must have `Features::SUBGROUP`).
    pub fn needs_subgroups(self) -> bool {
        self == Shader::Fleet
    }

    /// Whether shaders/input.wgsl and shaders/band.wgsl are prepended (the kernels that read
    /// the track input and filter bands).
    fn reads_input(self) -> bool {
        matches!(self, Shader::Step | Shader::Fleet)
    }
}

/// The WGSL the engine compiles for `shader`: shaders/common.wgsl, shaders/input.wgsl and
/// shaders/band.wgsl for the step kernels, then the shader's own file (each after a marker line
/// naming it, so a compiler message's context shows which file it is in).
pub fn shader_source(shader: Shader) -> String {
    let input = if shader.reads_input() {
        format!(
            "\n// ---- shaders/input.wgsl ----\n{INPUT_SOURCE}\n// ---- shaders/band.wgsl ----\n\
             {BAND_SOURCE}"
        )
    } else {
        String::new()
    };
    format!(
        "{COMMON_SOURCE}{input}\n// ---- shaders/{} ----\n{}",
        shader.file_name(),
        shader.own_source()
    )
}
