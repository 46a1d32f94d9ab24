//! Baked glTF attributes: `bake_gltf` writes `_CURVATURE` / `_SALIENCY` into a
//! self-contained GLB, and a baked file loads them and starts no analysis task.

#[path = "../../../tests/plugin_support/mod.rs"]
mod plugin_support;

use std::path::{Path, PathBuf};

use bevy::gltf::GltfAssetLabel;
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::{
    AnalysisOptions, GeometryAttributes, GeometryNeeds, MeshAnalysisMessage, analyze_geometry,
};
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::gltf::xtoon_gltf_plugin;
use bevy_xtoon::material::{ATTRIBUTE_CURVATURE, ATTRIBUTE_SALIENCY};
use bevy_xtoon::quantity::Quantity;
use bevy_xtoon::style::SaliencyHighlight;
use plugin_support::*;
use xtoon_cli::bake::{BakeError, SkipReason, bake_gltf};

/// A fresh directory under the target dir's temp area.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bevy_xtoon_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Writes `model.gltf` + `model.bin` + `texture.png` into `dir`: a torus primitive, a
/// line primitive and a textured material, the way exporters write them.
fn write_input(dir: &Path, surface: &shapes::TestSurface) -> PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    for p in &surface.positions {
        for c in p.to_array() {
            bin.extend(c.to_le_bytes());
        }
    }
    let positions_len = bin.len();
    for i in &surface.indices {
        bin.extend(i.to_le_bytes());
    }
    let indices_len = bin.len() - positions_len;
    let (min, max) = surface.positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    std::fs::write(dir.join("model.bin"), &bin).expect("write bin");
    let png = {
        let image = image::RgbaImage::from_pixel(2, 2, image::Rgba([200, 100, 50, 255]));
        let mut bytes = Vec::new();
        image::DynamicImage::ImageRgba8(image)
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .expect("encode png");
        bytes
    };
    std::fs::write(dir.join("my texture.png"), png).expect("write png");
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0", "generator": "bevy_xtoon test"}},
  "scene": 0,
  "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"mesh": 0, "name": "torus", "extras": {{"kept": true}}}}],
  "meshes": [{{"name": "torus", "primitives": [
    {{"attributes": {{"POSITION": 0}}, "indices": 1, "material": 0}},
    {{"attributes": {{"POSITION": 0}}, "mode": 1}}
  ]}}],
  "materials": [{{"pbrMetallicRoughness": {{"baseColorTexture": {{"index": 0}}}}}}],
  "textures": [{{"source": 0}}],
  "images": [{{"uri": "my%20texture.png"}}],
  "buffers": [{{"uri": "model.bin", "byteLength": {total}}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": {positions_len}, "target": 34962}},
    {{"buffer": 0, "byteOffset": {positions_len}, "byteLength": {indices_len}, "target": 34963}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": {vertices}, "type": "VEC3",
      "min": [{min_x}, {min_y}, {min_z}], "max": [{max_x}, {max_y}, {max_z}]}},
    {{"bufferView": 1, "componentType": 5125, "count": {index_count}, "type": "SCALAR"}}
  ]
}}"#,
        total = bin.len(),
        vertices = surface.positions.len(),
        index_count = surface.indices.len(),
        min_x = min.x,
        min_y = min.y,
        min_z = min.z,
        max_x = max.x,
        max_y = max.y,
        max_z = max.z,
    );
    let path = dir.join("model.gltf");
    std::fs::write(&path, json).expect("write gltf");
    path
}

/// A directory holding the test torus as `model.gltf` and baked as `baked.glb`.
fn baked_torus(name: &str) -> (PathBuf, shapes::TestSurface) {
    let dir = temp_dir(name);
    let torus = shapes::torus(1.0, 0.4, 40, 20);
    let input = write_input(&dir, &torus);
    bake_gltf(&input, &dir.join("baked.glb")).expect("bakes");
    (dir, torus)
}

/// What `xtoon bake` writes for `surface`: every quantity with the default options.
fn analyzed(surface: &shapes::TestSurface) -> GeometryAttributes {
    analyze_geometry(
        &surface.positions,
        Some(&surface.indices),
        GeometryNeeds::ALL,
        &AnalysisOptions::default(),
    )
    .expect("valid surface")
}

fn read_scalar(
    primitive: &gltf::Primitive<'_>,
    buffers: &[gltf::buffer::Data],
    name: &str,
) -> Option<Vec<f32>> {
    let accessor = primitive
        .attributes()
        .find(|(semantic, _)| semantic.to_string() == name)?
        .1;
    let view = accessor.view()?;
    let data = &buffers[view.buffer().index()].0;
    let start = view.offset() + accessor.offset();
    let bytes = &data[start..start + accessor.count() * 4];
    Some(
        bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect(),
    )
}

#[test]
fn bake_writes_a_self_contained_glb_with_the_attributes() {
    let dir = temp_dir("bake_writes");
    let torus = shapes::torus(1.0, 0.4, 40, 20);
    let input = write_input(&dir, &torus);
    let output = dir.join("out").with_extension("glb");
    let report = bake_gltf(&input, &output).expect("bakes");
    assert_eq!(report.primitives.len(), 2);
    assert_eq!(report.baked(), 1);
    assert_eq!(report.primitives[0].outcome, Ok(GeometryNeeds::ALL));
    assert_eq!(report.primitives[0].vertices, torus.positions.len());
    assert!(matches!(
        report.primitives[1].outcome,
        Err(SkipReason::Mode(_))
    ));
    assert!(report.to_string().contains("baked 1 of 2 primitives"));

    // Only the GLB: the baked file needs neither the .bin nor the texture beside it.
    let alone = dir.join("alone");
    std::fs::create_dir_all(&alone).expect("dir");
    let moved = alone.join("baked.glb");
    std::fs::rename(&output, &moved).expect("move");
    let (document, buffers, images) = gltf::import(&moved).expect("the output is valid glTF");
    assert_eq!(
        report.output_bytes,
        std::fs::metadata(&moved).expect("meta").len() as usize
    );
    assert_eq!(images.len(), 1);
    assert_eq!((images[0].width, images[0].height), (2, 2));
    assert_eq!(buffers.len(), 1, "one embedded buffer");
    let primitive = document
        .meshes()
        .next()
        .expect("mesh")
        .primitives()
        .next()
        .expect("prim");
    let expected = analyzed(&torus);
    assert_eq!(
        read_scalar(&primitive, &buffers, "_CURVATURE"),
        expected.get(Quantity::Curvature).map(<[f32]>::to_vec)
    );
    assert_eq!(
        read_scalar(&primitive, &buffers, "_SALIENCY"),
        expected.get(Quantity::Saliency).map(<[f32]>::to_vec)
    );
    let positions: Vec<[f32; 3]> = primitive
        .reader(|b| Some(&buffers[b.index()].0[..]))
        .read_positions()
        .expect("positions")
        .collect();
    assert_eq!(positions.len(), torus.positions.len());
    assert_eq!(positions[17], torus.positions[17].to_array());
    let node = document.nodes().next().expect("node");
    assert!(
        node.extras()
            .as_ref()
            .is_some_and(|e| e.get().contains("kept")),
        "extras kept"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bake_reports_typed_errors() {
    let dir = temp_dir("bake_errors");
    let out = dir.join("out.glb");
    assert!(matches!(
        bake_gltf(&dir.join("missing.gltf"), &out),
        Err(BakeError::Read { .. })
    ));
    let garbage = dir.join("garbage.glb");
    std::fs::write(&garbage, b"glTF\x02\0\0\0not really").expect("write");
    assert!(matches!(
        bake_gltf(&garbage, &out),
        Err(BakeError::Gltf { .. })
    ));

    // A file whose only primitive is a line list: nothing to bake.
    let torus = shapes::torus(1.0, 0.4, 8, 4);
    let input = write_input(&dir, &torus);
    let text = std::fs::read_to_string(&input).expect("read");
    let lines_only = text.replace(
        r#"{"attributes": {"POSITION": 0}, "indices": 1, "material": 0},"#,
        "",
    );
    assert_ne!(lines_only, text);
    std::fs::write(&input, lines_only).expect("write");
    match bake_gltf(&input, &out) {
        Err(BakeError::NothingBaked { report, .. }) => {
            assert_eq!(report.primitives.len(), 1);
        }
        other => panic!("expected NothingBaked, got {other:?}"),
    }
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

fn gltf_app(root: &Path) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: root.to_string_lossy().into_owned(),
            ..default()
        },
        MeshPlugin,
        // glTF files carry scenes, stored as world assets.
        bevy::world_serialization::WorldSerializationPlugin,
        xtoon_gltf_plugin(),
        XToonPlugin::default(),
    ))
    .init_resource::<Received>()
    .add_systems(Last, collect_messages);
    // What `App::run` does before the first update (the glTF loader registers here).
    app.finish();
    app.cleanup();
    app
}

fn collect_messages(
    mut reader: MessageReader<MeshAnalysisMessage>,
    mut received: ResMut<Received>,
) {
    received.0.extend(reader.read().cloned());
}

/// Loads the first primitive of `file`, styles it, and waits for its analysis message.
fn load_styled(app: &mut App, file: &str) -> Handle<Mesh> {
    let handle: Handle<Mesh> = app.world().resource::<AssetServer>().load(
        GltfAssetLabel::Primitive {
            mesh: 0,
            primitive: 0,
        }
        .from_asset(file.to_owned()),
    );
    app.world_mut()
        .spawn((Mesh3d(handle.clone()), SaliencyHighlight::default()));
    let analyzed = update_until(app, |app| !messages_for(app, handle.id()).is_empty());
    let state = app.world().resource::<AssetServer>().load_state(&handle);
    assert!(
        analyzed,
        "{file}: no analysis message; load state {state:?}"
    );
    handle
}

#[test]
fn baked_gltf_loads_its_attributes_and_starts_no_task() {
    let (dir, torus) = baked_torus("bake_load");

    let mut app = gltf_app(&dir);
    let baked = load_styled(&mut app, "baked.glb");
    run_frames(&mut app, 10);
    let counters = stats(&app);
    assert_eq!(
        (counters.tasks_started, counters.provided),
        (0, 1),
        "{counters:?}"
    );
    assert!(matches!(
        messages_for(&app, baked.id()).as_slice(),
        [MeshAnalysisMessage::Ready {
            computed: GeometryNeeds::NONE,
            provided: GeometryNeeds::SALIENCY,
            ..
        }]
    ));
    let expected = analyzed(&torus);
    // The loader gives a mesh without normals flat ones by duplicating its vertices, so
    // compare per position.
    let loaded = app
        .world()
        .resource::<Assets<Mesh>>()
        .get(&baked)
        .expect("loaded");
    let saliency = scalar_attribute(&app, &baked, ATTRIBUTE_SALIENCY).expect("saliency loaded");
    assert!(scalar_attribute(&app, &baked, ATTRIBUTE_CURVATURE).is_some());
    let Some(bevy::mesh::VertexAttributeValues::Float32x3(positions)) =
        loaded.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("positions");
    };
    let expected_saliency = expected.get(Quantity::Saliency).expect("saliency");
    let by_position: std::collections::HashMap<[u32; 3], f32> = torus
        .positions
        .iter()
        .zip(expected_saliency)
        .map(|(p, s)| (p.to_array().map(f32::to_bits), *s))
        .collect();
    assert_eq!(positions.len(), saliency.len());
    for (p, s) in positions.iter().zip(&saliency) {
        let want = by_position
            .get(&p.map(f32::to_bits))
            .expect("a torus position");
        assert!((want - s).abs() < 1e-6, "saliency at {p:?}: {s} vs {want}");
    }

    // The same model unbaked is analysed.
    let unbaked = load_styled(&mut app, "model.gltf");
    assert!(update_until(&mut app, |app| is_ready(app, unbaked.id())));
    assert_eq!(stats(&app).tasks_started, 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn style_on_a_gltf_scene_root_styles_its_meshes_when_they_spawn() {
    let (dir, _) = baked_torus("bake_scene");
    let mut app = gltf_app(&dir);
    // Spawning a world asset copies components by reflection; headless apps without the
    // transform, visibility and PBR plugins lack these registrations.
    app.register_type::<Transform>()
        .register_type::<GlobalTransform>()
        .register_type::<bevy::transform::components::TransformTreeChanged>()
        .register_type::<Visibility>()
        .register_type::<InheritedVisibility>()
        .register_type::<ViewVisibility>()
        .register_type::<bevy::camera::visibility::VisibilityClass>()
        .register_type::<Name>()
        .register_type::<ChildOf>()
        .register_type::<Children>()
        .register_type::<Mesh3d>()
        .register_type::<bevy::camera::primitives::Aabb>()
        .register_type::<bevy::gltf::GltfMeshName>()
        .register_type::<bevy::gltf::GltfMaterialName>()
        .register_type::<bevy::gltf::GltfSceneName>()
        .register_type::<bevy::gltf::GltfExtras>();
    let scene = app
        .world()
        .resource::<AssetServer>()
        .load(GltfAssetLabel::Scene(0).from_asset("baked.glb"));
    let root = app
        .world_mut()
        .spawn((
            bevy::world_serialization::WorldAssetRoot(scene),
            bevy_xtoon::style::CurvatureSilhouette::default(),
        ))
        .id();
    let styled = |app: &mut App| -> Vec<Entity> {
        let mut query = app.world_mut().query_filtered::<Entity, (
            With<Mesh3d>,
            With<MeshMaterial3d<bevy_xtoon::material::XToonMaterial>>,
        )>();
        query.iter(app.world()).collect()
    };
    assert!(
        update_until(&mut app, |app| !styled(app).is_empty()),
        "the scene's mesh is styled"
    );
    run_frames(&mut app, 10);
    let meshes = styled(&mut app);
    assert_eq!(
        meshes.len(),
        2,
        "both primitives (triangles and lines) are mesh entities"
    );
    for mesh in meshes {
        let applied = app
            .world()
            .get::<bevy_xtoon::style::AppliedStyle>(mesh)
            .expect("applied");
        assert_eq!(applied.source(), root);
    }
    let counters = stats(&app);
    // The triangles carry baked attributes; the line list cannot be analysed.
    assert_eq!(
        (counters.tasks_started, counters.provided, counters.failed),
        (0, 1, 1),
        "{counters:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `xtoon bake` reads through the same glTF reader as `xtoon analyze`: files the reader
/// accepts bake, and files it rejects are typed errors, never panics.
#[test]
fn bake_accepts_and_rejects_what_the_mesh_reader_does() {
    let dir = temp_dir("bake_shared_reader");
    let input = write_input(&dir, &shapes::torus(1.0, 0.4, 12, 6));
    let out = dir.join("out.glb");
    let text = std::fs::read_to_string(&input).expect("read");

    // POSITION without min/max: required by the spec, omitted by exporters, not needed.
    let vec3 = r#""type": "VEC3""#;
    let start = text.find(vec3).expect("the POSITION accessor") + vec3.len();
    let end = start + text[start..].find('}').expect("the accessor's end");
    let unbounded = format!("{}{}", &text[..start], &text[end..]);
    assert!(!unbounded.contains("\"max\""), "{unbounded}");
    std::fs::write(&input, &unbounded).expect("write");
    assert!(
        xtoon_geometry::io::load_mesh(&input).is_ok(),
        "the mesh reader accepts it"
    );
    let report = bake_gltf(&input, &out).expect("bakes without bounds");
    assert_eq!(report.baked(), 1);

    // A POSITION accessor index past the accessor list: the validator itself would index
    // out of bounds; both tools must name the file instead.
    let out_of_range = text.replace(
        r#""POSITION": 0}, "indices""#,
        r#""POSITION": 7}, "indices""#,
    );
    assert_ne!(out_of_range, text);
    std::fs::write(&input, &out_of_range).expect("write");
    assert!(xtoon_geometry::io::load_mesh(&input).is_err());
    match bake_gltf(&input, &out) {
        Err(error @ BakeError::Gltf { .. }) => {
            let message = error.to_string();
            assert!(message.contains("model.gltf"), "{message}");
            assert!(message.contains("accessor 7"), "{message}");
        }
        other => panic!("expected a glTF error, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}
