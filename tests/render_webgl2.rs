//! WebGL2's limits, proven natively: every built-in style rendered on a device created with
//! `Limits::downlevel_webgl2_defaults()` (`WgpuSettingsPriority::WebGL2`: no storage
//! buffers, so clustered lights go through uniform buffers; 3D textures of at most 256 per
//! axis) draws what the same scene draws on the unrestricted device.
//!
//! Tolerance: per style, at least 99.5 % of the pixels have every channel within 2 of 255
//! of the unrestricted render (on lavapipe the two are identical: the figures are printed).
//! This runs the Vulkan backend with WebGL2's limits; it does not run WebGL2 (the GL
//! backend) or a browser, and no wasm32 build is made here.
//!
//! Bevy decides once per process whether storage buffers exist
//! (`bevy_render::storage_buffers_are_unsupported` caches its first answer), so the two
//! devices cannot live in one process: the unrestricted reference frames are rendered by a
//! child process (this test binary again, running [`reference_frames_for_the_parent`]) and
//! read back from PNG files.
//!
//! Skips with a note without a GPU adapter unless `XTOON_REQUIRE_GPU=1`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy::render::RenderApp;
use bevy::render::render_resource::{PipelineCache, PipelineDescriptor};
use bevy::render::renderer::RenderDevice;
use bevy::render::settings::WgpuSettings;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::MeshAnalysisRegistry;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::style::{AppliedStyle, ToneVolumeLibrary};
use bevy_xtoon::volume::ToneVolumeLimit;
use xtoon_dev::render_capture::{
    CapturedFrame, HeadlessRenderer, headless_plugins_with, webgl2_settings,
};
use xtoon_dev::showcase::{mesh_from_triangles, style_presets};

const SIZE: u32 = 128;
/// Per channel, out of 255.
const CHANNEL_TOLERANCE: u8 = 2;
/// Share of pixels that must be within [`CHANNEL_TOLERANCE`].
const MIN_MATCHING: f64 = 0.995;
/// Frames to wait for a style's analysis and tone volume (a failure guard).
const WAIT: Duration = Duration::from_secs(120);
/// Where the child process writes the reference frames; unset, the child test does nothing.
const REFERENCE_DIR: &str = "XTOON_WEBGL2_REFERENCE_DIR";

fn renderer(test: &str, settings: WgpuSettings) -> Option<HeadlessRenderer> {
    HeadlessRenderer::for_test_with(test, headless_plugins_with(settings), |app| {
        app.add_plugins(XToonPlugin::default());
    })
}

/// Renders a torus in every built-in style preset under a directional and a point light;
/// returns (preset name, frame) in preset order.
fn render_every_style(renderer: &mut HeadlessRenderer) -> Vec<(&'static str, CapturedFrame)> {
    let target = renderer.add_render_target(SIZE, SIZE);
    renderer.spawn_plain_camera(&target, Vec3::new(0.0, 1.6, 2.6));
    let world = renderer.world_mut();
    world.spawn((
        DirectionalLight {
            illuminance: 8_000.0,
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(-3.0, 5.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    // A point light goes through Bevy's clustered lights: storage buffers normally,
    // uniform buffers under WebGL2's limits.
    world.spawn((
        PointLight {
            intensity: 200_000.0,
            range: 10.0,
            ..default()
        },
        Transform::from_xyz(1.5, 1.0, 1.5),
    ));
    let torus = shapes::torus(0.8, 0.35, 64, 32);
    let mut frames = Vec::new();
    for preset in style_presets() {
        let world = renderer.world_mut();
        let mesh = world
            .resource_mut::<Assets<Mesh>>()
            .add(mesh_from_triangles(&torus.positions, &torus.indices));
        let entity = {
            let mut commands = world.commands();
            let mut entity = commands.spawn((
                Mesh3d(mesh),
                Transform::from_rotation(Quat::from_rotation_x(0.5)),
            ));
            preset.insert(&mut entity, None);
            entity.id()
        };
        world.flush();
        let start = Instant::now();
        let mut quiet = 0;
        while quiet < 3 {
            assert!(
                start.elapsed() < WAIT,
                "{}: not styled and analysed within {WAIT:?}",
                preset.name()
            );
            renderer.update();
            let world = renderer.world_mut();
            let styled = world.get::<AppliedStyle>(entity).is_some();
            let idle = world.resource::<MeshAnalysisRegistry>().in_flight() == 0
                && !world.resource::<ToneVolumeLibrary>().is_building();
            quiet = if styled && idle { quiet + 1 } else { 0 };
        }
        let frame = renderer.capture(&target).unwrap_or_else(|error| {
            panic!(
                "{}: {error}; {}",
                preset.name(),
                waiting_pipelines(renderer)
            )
        });
        renderer.world_mut().entity_mut(entity).despawn();
        frames.push((preset.name(), frame));
    }
    frames
}

/// The pipelines still waiting and their states, for a failure message.
fn waiting_pipelines(renderer: &mut HeadlessRenderer) -> String {
    let Some(render_app) = renderer.app_mut().get_sub_app(RenderApp) else {
        return "no render app".to_owned();
    };
    let cache = render_app.world().resource::<PipelineCache>();
    let waiting: Vec<_> = cache.waiting_pipelines().collect();
    cache
        .pipelines()
        .enumerate()
        .filter(|(index, _)| waiting.contains(index))
        .map(|(_, pipeline)| {
            let label = match &pipeline.descriptor {
                PipelineDescriptor::RenderPipelineDescriptor(d) => d.label.clone(),
                PipelineDescriptor::ComputePipelineDescriptor(d) => d.label.clone(),
            };
            format!("{label:?}: {:?}", pipeline.state)
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The child's half: renders every style on the unrestricted device into
/// `$XTOON_WEBGL2_REFERENCE_DIR/<preset>.png`, plus `limit.txt` with the tone volume limit.
/// Without that variable (an ordinary test run) it does nothing.
#[test]
fn reference_frames_for_the_parent() {
    let Some(dir) = std::env::var_os(REFERENCE_DIR).map(PathBuf::from) else {
        return;
    };
    let Some(mut full) = renderer("reference_frames_for_the_parent", WgpuSettings::default())
    else {
        return;
    };
    for (name, frame) in render_every_style(&mut full) {
        frame
            .save_png(&dir.join(format!("{name}.png")))
            .expect("write a reference frame");
    }
    let limit = full
        .world_mut()
        .resource::<ToneVolumeLimit>()
        .max_dimension();
    std::fs::write(dir.join("limit.txt"), limit.to_string()).expect("write the limit");
}

/// Runs [`reference_frames_for_the_parent`] in a child process writing into `dir`.
fn render_reference_frames(dir: &Path) {
    let exe = std::env::current_exe().expect("the test binary");
    let status = Command::new(exe)
        .args([
            "--exact",
            "reference_frames_for_the_parent",
            "--test-threads=1",
            "--nocapture",
        ])
        .env(REFERENCE_DIR, dir)
        .status()
        .expect("start the reference renderer");
    assert!(status.success(), "the reference renderer failed: {status}");
}

fn read_png(path: &Path) -> Vec<[u8; 4]> {
    image::open(path)
        .unwrap_or_else(|error| panic!("{}: {error}", path.display()))
        .to_rgba8()
        .pixels()
        .map(|pixel| pixel.0)
        .collect()
}

#[test]
fn every_style_renders_under_webgl2_limits_as_without_them() {
    let test = "every_style_renders_under_webgl2_limits_as_without_them";
    let Some(mut limited) = renderer(test, webgl2_settings()) else {
        return;
    };
    let limits = limited.world_mut().resource::<RenderDevice>().limits();
    assert_eq!(limits.max_texture_dimension_3d, 256);
    assert_eq!(limits.max_storage_buffers_per_shader_stage, 0);
    // The tone volume loader follows the device: 256 here, the 2048 cap on the full device.
    assert_eq!(
        limited
            .world_mut()
            .resource::<ToneVolumeLimit>()
            .max_dimension(),
        256
    );
    let restricted = render_every_style(&mut limited);
    drop(limited);

    let dir = std::env::temp_dir().join(format!("bevy_xtoon_webgl2_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create the reference folder");
    render_reference_frames(&dir);
    let full_limit = std::fs::read_to_string(dir.join("limit.txt")).expect("the child's limit");
    assert_eq!(full_limit.trim(), "2048");

    for (name, actual) in &restricted {
        let expected = read_png(&dir.join(format!("{name}.png")));
        let total = expected.len();
        assert_eq!(total, actual.pixels.len(), "{name}: frame sizes differ");
        let drawn = actual.opaque_pixels().count();
        assert!(
            drawn > total / 10,
            "{name}: only {drawn} of {total} pixels drawn"
        );
        let close = expected
            .iter()
            .zip(&actual.pixels)
            .filter(|(a, b)| {
                a.iter()
                    .zip(b.iter())
                    .all(|(x, y)| x.abs_diff(*y) <= CHANNEL_TOLERANCE)
            })
            .count();
        let identical = expected
            .iter()
            .zip(&actual.pixels)
            .filter(|(a, b)| a == b)
            .count();
        let ratio = close as f64 / total as f64;
        eprintln!(
            "{name}: {identical} of {total} pixels identical, {close} within {CHANNEL_TOLERANCE} \
             ({ratio:.4})"
        );
        assert!(
            ratio >= MIN_MATCHING,
            "{name}: only {close} of {total} pixels within {CHANNEL_TOLERANCE} under WebGL2 limits"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
