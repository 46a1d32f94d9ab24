//! The plugin with Bevy's renderer (software Vulkan where there is no GPU): a styled mesh
//! is drawn with the attributes the analysis inserted. Skips with a note when no adapter
//! exists, unless `XTOON_REQUIRE_GPU=1`.

use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::AnalysisStats;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::material::XToonMaterial;
use bevy_xtoon::style::{DebugQuantity, GeometryDebugView, ToneVolumeLibrary};
use xtoon_dev::render_capture::HeadlessRenderer;
use xtoon_dev::showcase::triangle_mesh;

const SIZE: u32 = 96;

#[test]
fn debug_view_renders_the_analyzed_curvature() {
    let Some(mut renderer) = HeadlessRenderer::for_test("the plugin render test", |app| {
        app.add_plugins(XToonPlugin::default());
    }) else {
        return;
    };
    assert!(
        renderer
            .app_mut()
            .world()
            .contains_resource::<Assets<XToonMaterial>>(),
        "the material plugin is added with the renderer"
    );
    let target = renderer.add_render_target(SIZE, SIZE);
    renderer.spawn_plain_camera(&target, Vec3::new(0.0, 0.0, 4.0));
    let torus = shapes::torus(1.0, 0.4, 96, 48);
    let mesh = triangle_mesh(&torus.positions, &torus.indices).with_inserted_attribute(
        Mesh::ATTRIBUTE_NORMAL,
        torus
            .normals
            .iter()
            .map(|n| n.to_array())
            .collect::<Vec<_>>(),
    );
    let mesh = renderer
        .world_mut()
        .resource_mut::<Assets<Mesh>>()
        .add(mesh);
    renderer.world_mut().spawn((
        Mesh3d(mesh),
        GeometryDebugView {
            quantity: DebugQuantity::Curvature,
            shaded: false,
            tone_volume: None,
        },
    ));

    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(120) {
        renderer.update();
        let world = renderer.world_mut();
        if world.resource::<AnalysisStats>().ready == 1
            && !world.resource::<ToneVolumeLibrary>().is_building()
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(renderer.world_mut().resource::<AnalysisStats>().ready, 1);
    let frame = renderer.capture(&target).expect("rendered");
    if let Some(path) = std::env::var_os("XTOON_SAVE_RENDER") {
        frame.save_png(std::path::Path::new(&path)).expect("save");
    }

    // Seen from above, the torus's mean curvature grows from the inner rim (about 0.42,
    // normalised ≈ 0.63: green-yellow) to the outer rim (about 1.6, normalised 1: red).
    // The fallback for a mesh without the attribute would be a uniform green.
    let mut reddish = 0;
    let mut greenish = 0;
    let mut covered = 0;
    for (_, _, [r, g, b, a]) in frame.opaque_pixels() {
        covered += 1;
        assert!(
            b < 80,
            "the spectrum above 0.5 has no blue: {:?}",
            [r, g, b, a]
        );
        if r > 200 && g < 140 {
            reddish += 1;
        }
        if g > 200 && r < 200 {
            greenish += 1;
        }
    }
    eprintln!("covered {covered}, reddish {reddish}, greenish {greenish}");
    assert!(
        covered > 1000,
        "the torus covers the view ({covered} pixels)"
    );
    assert!(
        reddish > 50,
        "high-curvature outer rim ({reddish} of {covered})"
    );
    assert!(
        greenish > 50,
        "lower-curvature inner part ({greenish} of {covered})"
    );
    let center = frame.pixel(SIZE / 2, SIZE / 2).expect("pixel");
    assert_eq!(center[3], 0, "the hole shows the transparent clear colour");
}
