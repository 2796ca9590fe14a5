//! The GPU engine's shaders, checked on the CPU with naga (no device needed): every kernel
//! validates as the engine compiles it (shaders/common.wgsl + its own file), and the interface
//! between host and kernels — the shared structs, the bindings, the size constants — is the
//! same on both sides. A mismatch there would not fail to compile: the GPU would read fields at
//! the wrong offsets and return wrong numbers.

use std::collections::BTreeSet;
use std::mem::{offset_of, size_of, size_of_val};
use std::path::Path;

use naga::{AddressSpace, ArraySize, Module, ScalarKind, StorageAccess, TypeInner, VectorSize};
use railfault::gpu::band;
use railfault::gpu::layout::{self, Dispatch, Run, TrackInput};
use railfault::gpu::loops;
use railfault::gpu::shaders::{Access, COMMON_SOURCE};
use railfault::gpu::{shader_source, Shader};

fn parse(src: &str) -> Result<Module, String> {
    naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))
}

fn validate_wgsl(src: &str) -> Result<Module, String> {
    let module = parse(src)?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default() | naga::valid::Capabilities::SUBGROUP,
    )
    .validate(&module)
    .map_err(|e| e.emit_to_string(src))?;
    Ok(module)
}

fn module_of(shader: Shader) -> Module {
    parse(&shader_source(shader)).unwrap_or_else(|e| panic!("{shader:?}:\n{e}"))
}

/// Guards the sources the engine compiles: every kernel, joined with common.wgsl by the same
/// function the pipelines use, parses and validates; common.wgsl validates on its own (its
/// structs); the embedded texts are the files in shaders/, and no file there is left out.
#[test]
fn every_shader_validates_with_naga() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let on_disk: BTreeSet<String> = std::fs::read_dir(&dir)
        .expect("shaders/ exists")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    let mut known: BTreeSet<String> = Shader::ALL
        .iter()
        .map(|s| s.file_name().to_string())
        .collect();
    known.insert("common.wgsl".into());
    known.insert("input.wgsl".into());
    known.insert("band.wgsl".into());
    assert_eq!(on_disk, known, "shaders/ against gpu::Shader::ALL");

    let common = validate_wgsl(COMMON_SOURCE)
        .unwrap_or_else(|e| panic!("common.wgsl does not validate:\n{e}"));
    for name in ["Dispatch", "TrackInput", "Run"] {
        assert!(
            struct_of(&common, name).is_some(),
            "{name} not in common.wgsl"
        );
    }
    for shader in Shader::ALL {
        let joined = shader_source(shader);
        assert!(joined.starts_with(COMMON_SOURCE) && joined.ends_with(shader.own_source()));
        if let Err(e) = validate_wgsl(&joined) {
            panic!(
                "{} (after common.wgsl) does not validate:\n{e}",
                shader.file_name()
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The shared structs.

/// One field of a host struct, as Rust lays it out.
struct HostField {
    name: &'static str,
    offset: usize,
    size: usize,
    ty: &'static str,
}

fn type_name_of<T>(_: &T) -> &'static str {
    std::any::type_name::<T>()
}

/// The layout of a `#[repr(C)]` struct of `gpu::layout`: (name, size, fields). The fields are
/// listed here by hand; the test checks that their sizes add up to the struct's (bytemuck's
/// `Pod` already forbids padding), so a field added on one side only cannot go unnoticed.
macro_rules! host_struct {
    ($ty:ident { $($f:ident),* $(,)? }) => {{
        let v = <$ty>::default();
        let fields = vec![$(HostField {
            name: stringify!($f),
            offset: offset_of!($ty, $f),
            size: size_of_val(&v.$f),
            ty: type_name_of(&v.$f),
        }),*];
        (stringify!($ty), size_of::<$ty>(), fields)
    }};
}

/// Every struct that crosses the host/GPU boundary (src/gpu/layout.rs).
fn host_structs() -> Vec<(&'static str, usize, Vec<HostField>)> {
    vec![
        host_struct!(Dispatch {
            step0,
            step1,
            wg_first,
            line_first,
            line_end,
            accumulate,
            node_ring,
            node_new,
            two,
            zero,
            pad1,
            pad2,
        }),
        host_struct!(TrackInput {
            delay_steps,
            delay_frac,
            line_offset,
            line_count,
            node_g,
            cross_count,
            delay_min,
            delay_max,
            speed_mps,
            step_m,
            inv_g,
            inv_node_m,
            ramp_m,
            cross_offset,
            ecc_phase,
            ecc_step_hi,
            ecc_step_lo,
            ecc_on,
            ecc_wavenumber,
            ecc_centre_m,
            ecc_cross_m,
            ecc_pad0,
            ecc_pad1,
        }),
        host_struct!(Run {
            track_input,
            eval_start,
            eval_end,
            window_steps,
            n_windows,
            sums_offset,
            mat_offset,
            live,
        }),
    ]
}

fn struct_of<'m>(module: &'m Module, name: &str) -> Option<(&'m [naga::StructMember], u32)> {
    module.types.iter().find_map(|(_, t)| match &t.inner {
        TypeInner::Struct { members, span } if t.name.as_deref() == Some(name) => {
            Some((members.as_slice(), *span))
        }
        _ => None,
    })
}

/// The Rust spelling of a WGSL scalar or vector type (`vec4<i32>` → `[i32; 4]`).
fn rust_spelling(module: &Module, ty: naga::Handle<naga::Type>) -> String {
    let scalar = |s: naga::Scalar| match (s.kind, s.width) {
        (ScalarKind::Uint, 4) => "u32",
        (ScalarKind::Sint, 4) => "i32",
        (ScalarKind::Float, 4) => "f32",
        _ => "?",
    };
    match module.types[ty].inner {
        TypeInner::Scalar(s) => scalar(s).to_string(),
        TypeInner::Vector { size, scalar: s } => {
            let n = match size {
                VectorSize::Bi => 2,
                VectorSize::Tri => 3,
                VectorSize::Quad => 4,
            };
            format!("[{}; {n}]", scalar(s))
        }
        ref other => format!("{other:?}"),
    }
}

/// Guards the host/GPU struct layouts: for each shared struct, in every kernel as compiled,
/// naga's member names, offsets, sizes and types and the struct's span equal the Rust
/// `#[repr(C)]` twin's field names, `offset_of!`, sizes and types and its `size_of`.
#[test]
fn wgsl_structs_match_their_rust_twins() {
    let host = host_structs();
    for (name, size, fields) in &host {
        let sum: usize = fields.iter().map(|f| f.size).sum();
        assert_eq!(
            sum, *size,
            "layout::{name}: the listed fields do not cover the struct"
        );
    }
    for shader in Shader::ALL {
        let module = module_of(shader);
        let ctx = module.to_ctx();
        for (name, size, fields) in &host {
            let (members, span) = struct_of(&module, name)
                .unwrap_or_else(|| panic!("{shader:?}: no struct {name} in the WGSL"));
            let wgsl: Vec<&str> = members
                .iter()
                .map(|m| m.name.as_deref().unwrap_or("?"))
                .collect();
            let rust: Vec<&str> = fields.iter().map(|f| f.name).collect();
            assert_eq!(
                wgsl, rust,
                "{shader:?}: {name}'s members in order, WGSL vs Rust"
            );
            for (m, f) in members.iter().zip(fields) {
                let what = format!("{shader:?}: {name}.{}", f.name);
                assert_eq!(m.offset as usize, f.offset, "{what}: offset, WGSL vs Rust");
                let m_size = module.types[m.ty].inner.size(ctx) as usize;
                assert_eq!(m_size, f.size, "{what}: size, WGSL vs Rust");
                assert_eq!(
                    rust_spelling(&module, m.ty),
                    f.ty,
                    "{what}: type, WGSL vs Rust"
                );
            }
            assert_eq!(
                span as usize, *size,
                "{shader:?}: size of {name}, WGSL vs Rust"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The bindings and constants.

/// Bytes per element of each bound array, as the host packs and sizes it (the `Schedule`
/// fields' element types; vec4 and vec2 buffers in src/gpu/buffers.rs `BatchSizes`).
fn host_element_bytes(name: &str) -> Option<usize> {
    Some(match name {
        "inputs" => size_of::<TrackInput>(),
        "runs" => size_of::<Run>(),
        "matrices" => size_of::<[f32; 16]>(),
        "coefs" => size_of::<[f32; 4]>(),
        "line_phase" => size_of::<[u32; 4]>(),
        "line_amp" | "nodes" | "state" | "band_state" | "sums" | "out" => size_of::<[f32; 4]>(),
        "status" => size_of::<[u32; 2]>(),
        "kahan_values" | "kahan_params" | "kahan_out" => size_of::<f32>(),
        _ => return None,
    })
}

/// Guards the bindings: each kernel's `@group(0) @binding(i)` variables are, in order, the
/// names and accesses of `Shader::bindings()` (which the host's bind-group layouts and bind
/// groups follow), the uniform is a `Dispatch`, and every bound array's element stride is the
/// size the host packs per element.
#[test]
fn wgsl_bindings_match_the_host_layout() {
    for shader in Shader::ALL {
        let module = module_of(shader);
        let mut bound: Vec<_> = module
            .global_variables
            .iter()
            .filter_map(|(_, v)| v.binding.as_ref().map(|b| (b.group, b.binding, v)))
            .collect();
        bound.sort_by_key(|&(g, b, _)| (g, b));
        let table = shader.bindings();
        assert_eq!(bound.len(), table.len(), "{shader:?}: number of bindings");
        for (i, (&(group, binding, var), want)) in bound.iter().zip(table).enumerate() {
            let name = var.name.as_deref().unwrap_or("?");
            let what = format!("{shader:?} binding {binding} ({name})");
            assert_eq!((group, binding), (0, i as u32), "{what}: slot");
            assert_eq!(name, want.name, "{what}: name");
            let access = match var.space {
                AddressSpace::Uniform => Some(Access::Uniform),
                AddressSpace::Storage { access } if access == StorageAccess::LOAD => {
                    Some(Access::Read)
                }
                AddressSpace::Storage { access }
                    if access == StorageAccess::LOAD | StorageAccess::STORE =>
                {
                    Some(Access::ReadWrite)
                }
                _ => None,
            };
            assert_eq!(access, Some(want.access), "{what}: access");
            match &module.types[var.ty].inner {
                TypeInner::Array {
                    stride,
                    size: ArraySize::Dynamic,
                    ..
                } => {
                    let host = host_element_bytes(name)
                        .unwrap_or_else(|| panic!("{what}: no host element size known"));
                    assert_eq!(*stride as usize, host, "{what}: element stride");
                }
                TypeInner::Struct { .. } => {
                    let ty = module.types[var.ty].name.as_deref();
                    assert_eq!(ty, Some("Dispatch"), "{what}: uniform type");
                }
                other => panic!("{what}: unexpected binding type {other:?}"),
            }
        }
    }
}

/// The value of `const NAME: u32 = …;` in `module`.
fn const_u32(module: &Module, name: &str) -> u32 {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no const {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v,
        ref e => panic!("const {name} = {e:?}"),
    }
}

/// Guards the sizes the host allocates by: the step kernel's STATE_BLOCKS_MAX (state vec4 per
/// slot), OUTPUT_BLOCKS_MAX and PAIR_BLOCKS_MAX (output and pair blocks), BAND_CHANNELS_MAX,
/// BAND_CHANNEL_BLOCKS_MAX and BAND_PAIR_BLOCKS_MAX (band channels: band state vec4 per slot,
/// their sum blocks, band pair blocks) and MAT_MAX (workgroup copy of the blocks: Φ − I, Γ, C̃
/// and D̃ of the largest system, and the most band units), the fleet kernel's register arrays at
/// the narrowest layout (L = 4: 5 blocks, 4 outputs, 30 pairs a
/// lane for 16 outputs, 4 band channels and 30 band pairs a lane), and the node kernel's
/// workgroup size, against `gpu::layout` and `gpu::band`.
#[test]
fn wgsl_size_constants_match_the_host() {
    let step = module_of(Shader::Step);
    let (nb, pb, nw) = (
        layout::STATE_BLOCKS_MAX as u32,
        layout::OUTPUT_BLOCKS_MAX as u32,
        layout::INPUT_BLOCKS_MAX,
    );
    assert_eq!(
        const_u32(&step, "STATE_BLOCKS_MAX") as usize,
        layout::STATE_BLOCKS_MAX
    );
    assert_eq!(const_u32(&step, "OUTPUT_BLOCKS_MAX"), pb);
    assert_eq!(const_u32(&step, "PAIR_BLOCKS_MAX"), layout::PAIR_BLOCKS_MAX);
    assert_eq!(layout::PAIR_BLOCKS_MAX, layout::pair_blocks(4 * pb));
    assert_eq!(const_u32(&step, "MAT_MAX"), layout::MAT_MAX);
    assert_eq!(
        layout::MAT_MAX,
        nb * nb + nw * nb + pb * nb + nw * pb + band::BAND_UNITS_MAX
    );
    assert_eq!(
        const_u32(&step, "BAND_CHANNELS_MAX"),
        band::BAND_CHANNELS_MAX
    );
    assert_eq!(
        const_u32(&step, "BAND_CHANNEL_BLOCKS_MAX"),
        band::BAND_CHANNELS_MAX.div_ceil(4)
    );
    assert_eq!(
        const_u32(&step, "BAND_PAIR_BLOCKS_MAX"),
        band::BAND_PAIR_BLOCKS_MAX
    );
    assert_eq!(const_u32(&step, "BAND_MATS_MAX"), band::BAND_UNITS_MAX);
    assert_eq!(band::BAND_PAIR_BLOCKS_MAX, band::BAND_PAIRS_MAX.div_ceil(4));
    assert_eq!(
        band::BAND_PAIRS_MAX,
        layout::pair_count(band::BAND_CHANNELS_MAX)
    );
    let fleet = module_of(Shader::Fleet);
    assert_eq!(
        const_u32(&fleet, "STATE_BLOCKS_MAX") as usize,
        layout::STATE_BLOCKS_MAX
    );
    assert_eq!(const_u32(&fleet, "OUTPUTS_MAX"), 4 * pb);
    assert!(const_u32(&fleet, "OUTPUT_PAIRS_PER_LANE_MAX") >= (2 * pb).div_ceil(4));
    assert!(const_u32(&fleet, "BLOCKS_PER_LANE_MAX") >= layout::MODAL_BLOCKS_MAX.div_ceil(4));
    assert!(const_u32(&fleet, "PAIRS_PER_LANE_MAX") >= layout::pair_count(4 * pb).div_ceil(4));
    assert_eq!(
        const_u32(&fleet, "BAND_CHANNELS_MAX"),
        band::BAND_CHANNELS_MAX
    );
    assert!(const_u32(&fleet, "BAND_CHANNELS_PER_LANE_MAX") >= band::BAND_CHANNELS_MAX.div_ceil(4));
    assert!(const_u32(&fleet, "BAND_PAIRS_PER_LANE_MAX") >= band::BAND_PAIRS_MAX.div_ceil(4));
    let nodes = module_of(Shader::TrackNodes);
    assert_eq!(const_u32(&nodes, "K"), layout::NODE_BLOCK);
    let main = nodes
        .entry_points
        .iter()
        .find(|e| e.name == "main")
        .unwrap();
    assert_eq!(main.workgroup_size, [layout::WORKGROUP, 1, 1]);
}

// ---------------------------------------------------------------------------------------------
// The fleet kernel's SPIR-V, as the Vulkan backend receives it: counted for docs/engines.md's
// estimate (instructions of the step loop, the runtime checks, the register arrays).

/// What one compilation of the fleet kernel holds.
#[derive(Debug, Default, Clone, PartialEq)]
struct SpirvCounts {
    /// Instructions in `main`, and in the step loop's span (its header to its merge block).
    main: usize,
    step_loop: usize,
    /// Instructions of the functions the step loop calls, once per call site, their own calls
    /// included (`wheel_input`, and with the checks naga's guarded-division helpers).
    called: usize,
    /// Integer divisions and remainders in those functions (`wheel_input` carries its node index
    /// across steps instead of dividing), once per call site.
    called_divisions: usize,
    /// In the step loop: integer divisions and remainders, selects, min/max/clamp calls (the
    /// index clamps of naga's Restrict policy are UMin), loops (inner ones, rolled in SPIR-V),
    /// subgroup shuffles.
    divisions: usize,
    selects: usize,
    clamps: usize,
    loops: usize,
    shuffles: usize,
    /// 32-bit words of `main`'s function-storage variables: the register arrays and locals a
    /// lane holds (an upper bound on what it keeps live in registers, if the driver promotes them).
    local_words: u64,
}

/// The fleet kernel for the 20-DOF model with m = 6 and the covariance (the bench's class:
/// 20 modal blocks, 14 outputs, 91 pairs) at `lanes` lanes and 64 invocations per workgroup,
/// compiled by naga to SPIR-V with wgpu's Vulkan options: with the runtime checks (`checked`:
/// index clamps, loop bounding, guarded division) or without (`GpuOptions::trusted_shaders`).
fn fleet_spirv(checked: bool, lanes: u32) -> Vec<u32> {
    let class = layout::SystemClass {
        state_blocks: 20,
        ..layout::shape_class(40, 6, 14).unwrap()
    }
    .with_pairs(true);
    spirv(
        Shader::Fleet,
        &loops::fleet_constants(class, lanes, 64),
        checked,
    )
}

/// `shader` with the override `constants`, compiled by naga to SPIR-V with wgpu's Vulkan
/// options, with the runtime checks (`checked`) or without.
fn spirv(shader: Shader, constants: &[(&str, f64)], checked: bool) -> Vec<u32> {
    use naga::back::spv;
    use naga::proc::{BoundsCheckPolicies, BoundsCheckPolicy};
    let src = shader_source(shader);
    let module = parse(&src).unwrap();
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default() | naga::valid::Capabilities::SUBGROUP,
    )
    .validate(&module)
    .unwrap();
    let mut overrides = naga::back::PipelineConstants::default();
    for (k, v) in constants {
        overrides.insert(k.to_string(), *v);
    }
    let (module, info) = naga::back::pipeline_constants::process_overrides(
        &module,
        &info,
        Some((naga::ShaderStage::Compute, "main")),
        &overrides,
    )
    .unwrap_or_else(|e| panic!("{shader:?} with {constants:?}: {e:?}"));
    let policy = if checked {
        BoundsCheckPolicy::Restrict
    } else {
        BoundsCheckPolicy::Unchecked
    };
    let options = spv::Options {
        lang_version: (1, 3),
        bounds_check_policies: BoundsCheckPolicies {
            index: policy,
            buffer: policy,
            image_load: policy,
            binding_array: BoundsCheckPolicy::Unchecked,
        },
        force_loop_bounding: checked,
        emit_int_div_checks: checked,
        ..spv::Options::default()
    };
    let pipeline = spv::PipelineOptions {
        shader_stage: naga::ShaderStage::Compute,
        entry_point: "main".into(),
    };
    spv::write_vec(&module, &info, &options, Some(&pipeline))
        .unwrap_or_else(|e| panic!("{shader:?} with {constants:?}: {e:?}"))
}

/// Guards the band filters as the pipelines compile them: both step kernels with the built-in
/// band set's constants (8 channels and 28 pairs over the 20-DOF model's 14 outputs with the
/// covariance; BAND_CHANNELS > 0, so the band loops survive constant folding) and with the
/// largest band plan (16 channels, 120 pairs) process their overrides and compile to SPIR-V,
/// with naga's runtime checks and without, the fleet kernel at 4 and 8 lanes per run.
#[test]
fn step_kernels_compile_with_band_filters() {
    let base = layout::shape_class(40, 6, 14).unwrap().with_pairs(true);
    for (nz, zq) in [(8, 28), (band::BAND_CHANNELS_MAX, band::BAND_PAIRS_MAX)] {
        let class = base.with_bands(nz, zq);
        let modal = layout::SystemClass {
            state_blocks: 20,
            ..class
        };
        for checked in [true, false] {
            assert!(!spirv(Shader::Step, &loops::dense_constants(class, 16), checked).is_empty());
            for lanes in [4, 8] {
                let fleet = loops::fleet_constants(modal, lanes, 64);
                assert!(!spirv(Shader::Fleet, &fleet, checked).is_empty());
            }
        }
    }
}

/// Counts [`SpirvCounts`] in a SPIR-V binary (its instructions are (word count << 16 | opcode)
/// followed by operands; opcodes from the SPIR-V 1.3 specification).
fn count_spirv(words: &[u32]) -> SpirvCounts {
    const OP_EXT_INST: u32 = 12;
    const OP_TYPE_BOOL: u32 = 20;
    const OP_TYPE_INT: u32 = 21;
    const OP_TYPE_FLOAT: u32 = 22;
    const OP_TYPE_VECTOR: u32 = 23;
    const OP_TYPE_MATRIX: u32 = 24;
    const OP_TYPE_ARRAY: u32 = 28;
    const OP_TYPE_STRUCT: u32 = 30;
    const OP_TYPE_POINTER: u32 = 32;
    const OP_CONSTANT: u32 = 43;
    const OP_FUNCTION: u32 = 54;
    const OP_FUNCTION_END: u32 = 56;
    const OP_FUNCTION_CALL: u32 = 57;
    const OP_ENTRY_POINT: u32 = 15;
    const OP_VARIABLE: u32 = 59;
    const OP_SELECT: u32 = 169;
    const OP_LOOP_MERGE: u32 = 246;
    const OP_LABEL: u32 = 248;
    const DIVISIONS: [u32; 5] = [134, 135, 137, 138, 139]; // UDiv SDiv UMod SRem SMod
    const SHUFFLES: [u32; 2] = [345, 346]; // GroupNonUniformShuffle, ShuffleXor
                                           // GLSL.std.450 FMin UMin SMin FMax UMax SMax FClamp UClamp SClamp.
    const MIN_MAX: [u32; 9] = [37, 38, 39, 40, 41, 42, 43, 44, 45];
    let mut insts = Vec::new();
    let mut at = 5;
    while at < words.len() {
        let n = (words[at] >> 16) as usize;
        insts.push((words[at] & 0xffff, &words[at + 1..at + n]));
        at += n;
    }
    let mut words_of: std::collections::HashMap<u32, u64> = Default::default();
    let mut consts: std::collections::HashMap<u32, u64> = Default::default();
    let mut pointee: std::collections::HashMap<u32, u32> = Default::default();
    for &(op, a) in &insts {
        match op {
            OP_TYPE_BOOL => {
                words_of.insert(a[0], 1);
            }
            OP_TYPE_INT | OP_TYPE_FLOAT => {
                words_of.insert(a[0], (a[1] as u64).div_ceil(32));
            }
            OP_TYPE_VECTOR | OP_TYPE_MATRIX => {
                let w = words_of.get(&a[1]).copied().unwrap_or(0);
                words_of.insert(a[0], w * a[2] as u64);
            }
            OP_TYPE_ARRAY => {
                let w = words_of.get(&a[1]).copied().unwrap_or(0);
                words_of.insert(a[0], w * consts.get(&a[2]).copied().unwrap_or(0));
            }
            OP_TYPE_STRUCT => {
                let w = a[1..].iter().map(|t| words_of.get(t).copied().unwrap_or(0));
                words_of.insert(a[0], w.sum());
            }
            OP_TYPE_POINTER => {
                pointee.insert(a[0], a[2]);
            }
            OP_CONSTANT => {
                consts.insert(a[1], a[2] as u64);
            }
            _ => {}
        }
    }
    // `main`'s instructions.
    let entry = insts
        .iter()
        .find(|&&(op, _)| op == OP_ENTRY_POINT)
        .map(|&(_, a)| a[1])
        .expect("an entry point");
    let start = insts
        .iter()
        .position(|&(op, a)| op == OP_FUNCTION && a[1] == entry)
        .expect("main");
    let end = start
        + insts[start..]
            .iter()
            .position(|&(op, _)| op == OP_FUNCTION_END)
            .unwrap();
    let main = &insts[start..=end];
    // Each loop's span: from its header's label to its merge block's label.
    let label_at = |id: u32| {
        main.iter()
            .position(|&(op, a)| op == OP_LABEL && a[0] == id)
            .unwrap()
    };
    let mut step = (0, 0);
    for (k, &(op, a)) in main.iter().enumerate() {
        if op == OP_LOOP_MERGE {
            let header = main[..k]
                .iter()
                .rposition(|&(op, _)| op == OP_LABEL)
                .unwrap();
            let merge = label_at(a[0]);
            if merge - header > step.1 - step.0 {
                step = (header, merge);
            }
        }
    }
    let body = &main[step.0..step.1];
    // Every function's instructions and the functions it calls, to size the calls.
    // Per function: (instructions, divisions, the functions it calls).
    type Funcs = std::collections::HashMap<u32, (usize, usize, Vec<u32>)>;
    let mut funcs: Funcs = Default::default();
    let mut current = None;
    for &(op, a) in &insts {
        match op {
            OP_FUNCTION => current = Some(a[1]),
            OP_FUNCTION_END => current = None,
            _ => {}
        }
        if let Some(f) = current {
            let e = funcs.entry(f).or_default();
            e.0 += 1;
            e.1 += usize::from(DIVISIONS.contains(&op));
            if op == OP_FUNCTION_CALL {
                e.2.push(a[2]);
            }
        }
    }
    // (instructions, divisions) of a call of `f`, its own calls included.
    fn size(f: u32, funcs: &Funcs) -> (usize, usize) {
        let (n, d, calls) = &funcs[&f];
        calls.iter().fold((*n, *d), |(n, d), &g| {
            let (gn, gd) = size(g, funcs);
            (n + gn, d + gd)
        })
    }
    let (called, called_divisions) = body
        .iter()
        .filter(|&&(op, _)| op == OP_FUNCTION_CALL)
        .map(|&(_, a)| size(a[2], &funcs))
        .fold((0, 0), |(n, d), (gn, gd)| (n + gn, d + gd));
    let count = |f: &dyn Fn(u32, &[u32]) -> bool| body.iter().filter(|&&(op, a)| f(op, a)).count();
    SpirvCounts {
        main: main.len(),
        step_loop: body.len(),
        called,
        called_divisions,
        divisions: count(&|op, _| DIVISIONS.contains(&op)),
        selects: count(&|op, _| op == OP_SELECT),
        clamps: count(&|op, a| op == OP_EXT_INST && MIN_MAX.contains(&a[3])),
        loops: count(&|op, _| op == OP_LOOP_MERGE) - 1,
        shuffles: count(&|op, _| SHUFFLES.contains(&op)),
        local_words: main
            .iter()
            .filter(|&&(op, a)| op == OP_VARIABLE && a[2] == 7)
            .map(|&(_, a)| words_of.get(&pointee[&a[0]]).copied().unwrap_or(0))
            .sum(),
    }
}

/// Guards what `GpuOptions::trusted_shaders` changes, and keeps the counts docs/engines.md's
/// estimate is made of: the fleet kernel compiled with naga's runtime checks (as wgpu compiles
/// it by default) has index clamps and guarded divisions in its step loop, and compiled trusted
/// it has no index clamps, fewer instructions in and under the step loop and no loop-bounding
/// counters among its locals. The counts are printed (`--nocapture`).
#[test]
fn fleet_kernel_spirv_counts_with_and_without_runtime_checks() {
    // Static counts: the inner loops stay rolled in SPIR-V and the register arrays are declared
    // at their maxima, so L = 16 gives the same ones (it changes the trip counts).
    let lanes = 8;
    let checked = count_spirv(&fleet_spirv(true, lanes));
    let trusted = count_spirv(&fleet_spirv(false, lanes));
    eprintln!("fleet kernel, L = {lanes}, runtime checks on:  {checked:?}");
    eprintln!("fleet kernel, L = {lanes}, trusted (checks off): {trusted:?}");
    assert!(
        checked.clamps > trusted.clamps,
        "index clamps: {checked:?} {trusted:?}"
    );
    assert!(checked.step_loop + checked.called > trusted.step_loop + trusted.called);
    assert!(checked.main > trusted.main);
    assert_eq!(
        checked.shuffles, trusted.shuffles,
        "the same subgroup traffic"
    );
    // The checked module adds only the loop-bounding counters (a vec2<u32> per loop).
    assert!(checked.local_words > trusted.local_words);
    assert!(checked.shuffles > 0 && trusted.step_loop > 0);
    // The track input under a wheelset divides nothing per step: its node index and remainder
    // are carried from the dispatch's first step (shaders/input.wgsl `Cursor`). With the checks,
    // the divisions under calls are naga's guarded helpers for the loop's own divisions (by
    // override constants), and only those.
    assert_eq!(
        trusted.called_divisions, 0,
        "divisions in the step loop's calls: {trusted:?}"
    );
    assert_eq!(
        checked.called_divisions, trusted.divisions,
        "divisions under the checked loop's calls: {checked:?} {trusted:?}"
    );
    // No lane picks out its outputs: a lane's share of D̃ w is its channels' columns (no select
    // of an owner's share before the butterfly) and its output pairs are read from y by index
    // (none after it). The two selects left are the owned channel's wheelset index and its
    // cross-level flag (`u32(bool)` is a select in SPIR-V).
    assert_eq!(
        trusted.selects, 2,
        "selects in the trusted step loop: {trusted:?}"
    );
}
