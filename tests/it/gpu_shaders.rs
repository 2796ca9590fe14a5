//! The GPU engine's shaders, checked on the CPU with naga (no device needed): every kernel
//! validates as the engine compiles it (shaders/common.wgsl + its own file).

use std::collections::BTreeSet;
use std::path::Path;

use naga::{Module, TypeInner};
use railfault::gpu::shaders::COMMON_SOURCE;
use railfault::gpu::{shader_source, Shader};

fn parse(src: &str) -> Result<Module, String> {
    naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))
}

fn validate_wgsl(src: &str) -> Result<Module, String> {
    let module = parse(src)?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .map_err(|e| e.emit_to_string(src))?;
    Ok(module)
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
    assert_eq!(on_disk, known, "shaders/ against gpu::Shader::ALL");

    let read = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    assert_eq!(COMMON_SOURCE, read("common.wgsl"));
    let common = validate_wgsl(COMMON_SOURCE)
        .unwrap_or_else(|e| panic!("common.wgsl does not validate:\n{e}"));
    for name in ["Dispatch", "TrackInput", "Run"] {
        assert!(
            struct_of(&common, name).is_some(),
            "{name} not in common.wgsl"
        );
    }
    for shader in Shader::ALL {
        assert_eq!(shader.own_source(), read(shader.file_name()));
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

fn struct_of<'m>(module: &'m Module, name: &str) -> Option<(&'m [naga::StructMember], u32)> {
    module.types.iter().find_map(|(_, t)| match &t.inner {
        TypeInner::Struct { members, span } if t.name.as_deref() == Some(name) => {
            Some((members.as_slice(), *span))
        }
        _ => None,
    })
}
