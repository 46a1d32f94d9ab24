//! Shader checks that need no GPU: the coordinate maths is parsed and
//! validated by naga on its own, and the material shader is composed with
//! Bevy's real shader libraries (through Bevy's own `ShaderCache`, as the
//! renderer does) and validated for the shader-def combinations the mesh
//! pipeline produces.

use std::time::Duration;

use bevy::{
    prelude::*,
    render::{
        RenderPlugin,
        render_resource::{DownlevelFlags, WgpuFeatures},
        settings::WgpuSettings,
    },
    shader::{ShaderCache, ShaderCacheError, ShaderCacheSource, ShaderDefVal, ValidateShader},
};
use bevy_xtoon::material::{XTOON_FUNCTIONS_WGSL, XToonMaterialPlugin};
use naga::valid::{Capabilities, ValidationFlags, Validator};
use xtoon_dev::render_capture::headless_plugins;

/// Drops `#define_import_path` and other preprocessor lines, which plain
/// WGSL does not know.
fn without_directives(source: &str) -> String {
    source
        .lines()
        .filter(|line| !line.trim_start().starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n")
}

fn validate_module(module: &naga::Module) -> Result<(), String> {
    Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(module)
        .map(|_| ())
        .map_err(|error| format!("{error:?}"))
}

fn validate_wgsl(source: &str) -> Result<naga::Module, String> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string(source))?;
    Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .map_err(|e| e.emit_to_string(source))?;
    Ok(module)
}

#[test]
fn coordinate_functions_parse_and_validate() {
    let source = without_directives(XTOON_FUNCTIONS_WGSL);
    let module = validate_wgsl(&source).unwrap_or_else(|error| panic!("{error}"));
    for name in [
        "remap_axis",
        "depth_coordinate",
        "out_focus_coordinate",
        "screen_tile_coordinate",
        "highlight_term",
        "accumulate_light",
        "resolve_lighting",
        "tone_coordinates",
    ] {
        assert!(
            module
                .functions
                .iter()
                .any(|(_, f)| f.name.as_deref() == Some(name)),
            "xtoon_functions.wgsl lost `{name}`"
        );
    }
}

#[test]
fn validation_rejects_a_broken_copy() {
    // Guards the check above: a type error must not slip through.
    let broken = without_directives(XTOON_FUNCTIONS_WGSL).replacen(
        "return vec3<f32>(",
        "return vec2<f32>(",
        1,
    );
    assert!(
        validate_wgsl(&broken).is_err(),
        "a vec2 returned as vec3 validated"
    );
}

fn load_module(
    _device: &(),
    source: ShaderCacheSource,
    _validate: &ValidateShader,
) -> Result<usize, ShaderCacheError> {
    match source {
        ShaderCacheSource::Naga(module) => validate_module(&module)
            .map(|()| module.entry_points.len())
            .map_err(ShaderCacheError::CreateShaderModule),
        ShaderCacheSource::Wgsl(source) => validate_wgsl(&source)
            .map(|module| module.entry_points.len())
            .map_err(ShaderCacheError::CreateShaderModule),
        ShaderCacheSource::SpirV(_) => Err(ShaderCacheError::CreateShaderModule(
            "unexpected SPIR-V".to_owned(),
        )),
    }
}

fn defs(flags: &[&str], extra: &[ShaderDefVal]) -> Vec<ShaderDefVal> {
    let mut defs: Vec<ShaderDefVal> = flags.iter().map(|f| (*f).into()).collect();
    defs.extend(extra.iter().cloned());
    defs
}

/// The defs every mesh-pipeline shader gets, as in `MeshPipeline::specialize`.
fn base_defs(storage_buffers: u32) -> Vec<ShaderDefVal> {
    vec![
        "MESH_PIPELINE".into(),
        "VERTEX_OUTPUT_INSTANCE_INDEX".into(),
        "VERTEX_POSITIONS".into(),
        "PCSS_SAMPLERS_AVAILABLE".into(),
        "SHADOW_FILTER_METHOD_GAUSSIAN".into(),
        ShaderDefVal::UInt("MATERIAL_BIND_GROUP".into(), 3),
        ShaderDefVal::UInt("AVAILABLE_STORAGE_BUFFER_BINDINGS".into(), storage_buffers),
        ShaderDefVal::Int("SCREEN_SPACE_SPECULAR_TRANSMISSION_BLUR_TAPS".into(), 8),
    ]
}

#[test]
fn material_shader_composes_with_bevy_imports_and_validates() {
    let mut app = App::new();
    app.add_plugins(
        headless_plugins().set(RenderPlugin {
            render_creation: WgpuSettings {
                backends: None,
                ..default()
            }
            .into(),
            ..default()
        }),
    );
    app.add_plugins(XToonMaterialPlugin);
    app.finish();
    app.cleanup();

    let handle: Handle<Shader> = app
        .world()
        .resource::<AssetServer>()
        .load("embedded://bevy_xtoon/material/xtoon.wgsl");
    // Embedded shader libraries load on the IO pool; wait until the set is stable.
    let mut stable = 0;
    let mut last_count = 0;
    for _ in 0..1000 {
        app.update();
        let count = app.world().resource::<Assets<Shader>>().len();
        let loaded = app.world().resource::<Assets<Shader>>().contains(&handle);
        if loaded && count == last_count {
            stable += 1;
            if stable >= 10 {
                break;
            }
        } else {
            stable = 0;
        }
        last_count = count;
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        stable >= 10,
        "shaders did not finish loading ({last_count} loaded)"
    );

    let mut cache =
        ShaderCache::<usize, ()>::new((), WgpuFeatures::all(), DownlevelFlags::all(), load_module);
    for (id, shader) in app.world().resource::<Assets<Shader>>().iter() {
        cache.set_shader(id, shader.clone());
    }

    let attributes = ["VERTEX_NORMALS", "VERTEX_UVS", "VERTEX_UVS_A"];
    let variants: Vec<(&str, Vec<ShaderDefVal>)> = vec![
        (
            "plain mesh",
            [base_defs(8), defs(&attributes, &[])].concat(),
        ),
        (
            "with curvature and saliency, perspective",
            [
                base_defs(8),
                defs(
                    &[
                        "VERTEX_NORMALS",
                        "VERTEX_UVS",
                        "VERTEX_UVS_A",
                        "XTOON_CURVATURE",
                        "XTOON_SALIENCY",
                        "VIEW_PROJECTION_PERSPECTIVE",
                    ],
                    &[],
                ),
            ]
            .concat(),
        ),
        (
            "in-shader tonemapping, MSAA, depth prepass, orthographic",
            [
                base_defs(8),
                defs(
                    &[
                        "VERTEX_NORMALS",
                        "TONEMAP_IN_SHADER",
                        "TONEMAP_METHOD_TONY_MC_MAPFACE",
                        "MULTISAMPLED",
                        "DEPTH_PREPASS",
                        "VIEW_PROJECTION_ORTHOGRAPHIC",
                    ],
                    &[
                        ShaderDefVal::UInt("TONEMAPPING_LUT_TEXTURE_BINDING_INDEX".into(), 18),
                        ShaderDefVal::UInt("TONEMAPPING_LUT_SAMPLER_BINDING_INDEX".into(), 19),
                    ],
                ),
            ]
            .concat(),
        ),
        (
            "positions and colours only, alpha mask",
            [base_defs(8), defs(&["VERTEX_COLORS", "MAY_DISCARD"], &[])].concat(),
        ),
        (
            "skinned and morphed",
            [
                base_defs(8),
                defs(
                    &[
                        "VERTEX_NORMALS",
                        "SKINNED",
                        "MORPH_TARGETS",
                        "XTOON_CURVATURE",
                    ],
                    &[],
                ),
            ]
            .concat(),
        ),
        (
            "premultiplied and additive blending",
            [
                base_defs(8),
                defs(
                    &[
                        "VERTEX_NORMALS",
                        "PREMULTIPLY_ALPHA",
                        "BLEND_PREMULTIPLIED_ALPHA",
                    ],
                    &[],
                ),
            ]
            .concat(),
        ),
        (
            "multiplicative blending",
            [
                base_defs(8),
                defs(
                    &["VERTEX_NORMALS", "PREMULTIPLY_ALPHA", "BLEND_MULTIPLY"],
                    &[],
                ),
            ]
            .concat(),
        ),
        (
            "uniform-buffer lights (no storage buffers)",
            [
                base_defs(0),
                defs(&["VERTEX_NORMALS", "XTOON_SALIENCY"], &[]),
            ]
            .concat(),
        ),
    ];
    let mut failures = Vec::new();
    for (pipeline, (name, shader_defs)) in variants.iter().enumerate() {
        match cache.get(pipeline, handle.id(), shader_defs) {
            Ok(entry_points) => assert_eq!(*entry_points, 2, "{name}: vertex and fragment"),
            Err(ShaderCacheError::ProcessShaderError(error)) => {
                failures.push(format!(
                    "{name}:\n{}",
                    error.emit_to_string(&cache.composer)
                ));
            }
            Err(error) => failures.push(format!("{name}: {error}")),
        }
    }
    assert!(
        failures.is_empty(),
        "shader variants failed:\n{}",
        failures.join("\n\n")
    );

    // Guards the check: without the bind group index the shader cannot compose.
    let incomplete: Vec<ShaderDefVal> = base_defs(8)
        .into_iter()
        .filter(|def| !matches!(def, ShaderDefVal::UInt(name, _) if name == "MATERIAL_BIND_GROUP"))
        .collect();
    assert!(
        cache.get(variants.len(), handle.id(), &incomplete).is_err(),
        "composition succeeded without MATERIAL_BIND_GROUP"
    );
}
