//! High-DPI: a style's pixel sizes are logical pixels. A screen tone rendered into a target
//! of scale factor 2 has twice the physical period of the same tone at scale factor 1.
//! Changing the target's scale factor at runtime restyles the mesh.
//!
//! Skips with a note without a GPU adapter unless `XTOON_REQUIRE_GPU=1`.

use std::time::{Duration, Instant};

use bevy::camera::{ImageRenderTarget, RenderTarget, ScalingMode};
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::prelude::*;
use bevy::render::view::Msaa;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::material::XToonMaterial;
use bevy_xtoon::plugin::XToonScaleFactor;
use bevy_xtoon::style::{AppliedStyle, ScreenTone, ToneVolumeLibrary};
use xtoon_dev::render_capture::{CapturedFrame, HeadlessRenderer};

const SIZE: u32 = 256;
/// The style's tile, in logical pixels (the default).
const TILE: f32 = 64.0;
const WAIT: Duration = Duration::from_secs(30);

/// Runs frames until the plane's applied material has a tile of `physical` pixels.
fn wait_for_tile(renderer: &mut HeadlessRenderer, plane: Entity, physical: f32) {
    let start = Instant::now();
    loop {
        renderer.update();
        let world = renderer.world_mut();
        let tile = world.get::<AppliedStyle>(plane).and_then(|applied| {
            world
                .resource::<Assets<XToonMaterial>>()
                .get(applied.material())
                .map(|material| material.screen_tile_px)
        });
        if tile == Some(physical) && !world.resource::<ToneVolumeLibrary>().is_building() {
            return;
        }
        if start.elapsed() >= WAIT {
            let scale = *world.resource::<XToonScaleFactor>();
            let targets: Vec<_> = world
                .query::<&Camera>()
                .iter(world)
                .map(Camera::target_scaling_factor)
                .collect();
            panic!(
                "the tile never became {physical} px (is {tile:?}; {scale:?}, camera target \
                 scale factors {targets:?})"
            );
        }
    }
}

/// Brightness of a pixel, 0–255.
fn brightness(pixel: [u8; 4]) -> f32 {
    0.2126 * f32::from(pixel[0]) + 0.7152 * f32::from(pixel[1]) + 0.0722 * f32::from(pixel[2])
}

/// The pattern's horizontal period in pixels: the smallest shift at which the central
/// rows repeat (mean absolute brightness difference within 10 % of the best shift's).
fn horizontal_period(frame: &CapturedFrame) -> u32 {
    let (from, to) = (frame.height / 4, frame.height * 3 / 4);
    let difference = |shift: u32| {
        let mut sum = 0.0f32;
        let mut count = 0u32;
        for y in from..to {
            for x in 0..frame.width - shift {
                let (Some(a), Some(b)) = (frame.pixel(x, y), frame.pixel(x + shift, y)) else {
                    continue;
                };
                sum += (brightness(a) - brightness(b)).abs();
                count += 1;
            }
        }
        sum / count.max(1) as f32
    };
    let shifts: Vec<(u32, f32)> = (4..frame.width / 2)
        .map(|shift| (shift, difference(shift)))
        .collect();
    let best = shifts.iter().map(|(_, d)| *d).fold(f32::INFINITY, f32::min);
    let unshifted_contrast = difference(1).max(1.0);
    assert!(
        best < unshifted_contrast,
        "no repeating pattern (best difference {best}, neighbour difference {unshifted_contrast})"
    );
    shifts
        .iter()
        .find(|(_, d)| *d <= best * 1.1 + 0.5)
        .map(|(shift, _)| *shift)
        .expect("a best shift exists")
}

/// Renders the mid-tone plane in `ScreenTone { tile_px: TILE }` into a target of each scale
/// factor of `scales` in turn, with one renderer (so from the second on, the camera's target
/// changes at runtime, as when a window moves to another screen); checks each time that the
/// material's tile is `TILE * scale` physical pixels.
fn render_at(test: &str, scales: &[f32]) -> Option<Vec<CapturedFrame>> {
    let mut renderer = HeadlessRenderer::for_test(test, |app| {
        app.add_plugins(XToonPlugin::default());
    })?;
    let target = renderer.add_render_target(SIZE, SIZE);
    let image_target = |scale: f32| {
        RenderTarget::Image(ImageRenderTarget {
            handle: target.clone(),
            scale_factor: scale,
        })
    };
    let world = renderer.world_mut();
    let camera = world
        .spawn((
            Camera3d::default(),
            Camera {
                clear_color: ClearColorConfig::Custom(Color::NONE),
                ..default()
            },
            image_target(scales[0]),
            Projection::Orthographic(OrthographicProjection {
                scaling_mode: ScalingMode::FixedVertical {
                    viewport_height: 4.0,
                },
                ..OrthographicProjection::default_3d()
            }),
            Transform::from_xyz(0.0, 0.0, 5.0).looking_at(Vec3::ZERO, Vec3::Y),
            Msaa::Off,
            Tonemapping::None,
        ))
        .id();
    // n·l = 0.15 everywhere on the plane: a shadow tone, where the (shadow-side) dots are
    // neither empty nor solid.
    world.spawn((
        DirectionalLight {
            illuminance: 10_000.0,
            ..default()
        },
        Transform::default().looking_to(
            Vec3::new(0.0, -(1.0f32 - 0.15 * 0.15).sqrt(), -0.15),
            Vec3::Y,
        ),
    ));
    let mesh = world.resource_mut::<Assets<Mesh>>().add(
        Plane3d::new(Vec3::Z, Vec2::splat(10.0))
            .mesh()
            .subdivisions(4)
            .build(),
    );
    let plane = world
        .spawn((
            Mesh3d(mesh),
            Transform::default(),
            ScreenTone {
                tile_px: TILE,
                ..default()
            },
        ))
        .id();
    let mut frames = Vec::new();
    for (index, &scale) in scales.iter().enumerate() {
        if index > 0 {
            let world = renderer.world_mut();
            world.entity_mut(camera).insert(image_target(scale));
            // Bevy 0.19 recomputes an image target's info when the camera or its projection
            // changes (a window's when the window reports a new scale factor), not when the
            // `RenderTarget` alone is replaced.
            world
                .get_mut::<Projection>(camera)
                .expect("the camera has a projection")
                .set_changed();
        }
        wait_for_tile(&mut renderer, plane, TILE * scale);
        assert_eq!(renderer.world_mut().resource::<XToonScaleFactor>().0, scale);
        // The screenshot names the target with its scale factor: Bevy matches screenshots
        // to cameras by the whole target.
        let frame = renderer
            .capture_target(image_target(scale))
            .expect("capture");
        if let Some(dir) = std::env::var_os("XTOON_SAVE_FRAMES") {
            let _ = frame.save_png(
                &std::path::Path::new(&dir).join(format!("screen_tone_{index}_scale{scale}.png")),
            );
        }
        assert_eq!(
            frame.opaque_pixels().count(),
            (SIZE * SIZE) as usize,
            "the plane fills the frame at scale {scale}"
        );
        frames.push(frame);
    }
    Some(frames)
}

#[test]
fn screen_tone_at_scale_factor_two_has_twice_the_physical_period() {
    let test = "screen_tone_at_scale_factor_two_has_twice_the_physical_period";
    let Some(single) = render_at(test, &[1.0]) else {
        return;
    };
    let Some(double) = render_at(test, &[2.0]) else {
        return;
    };
    let period_1 = horizontal_period(&single[0]);
    let period_2 = horizontal_period(&double[0]);
    eprintln!("screen-tone period: {period_1} px at scale 1, {period_2} px at scale 2");
    assert!(
        period_2.abs_diff(2 * period_1) <= 1,
        "period {period_2} px at scale 2 is not twice {period_1} px at scale 1"
    );
}

#[test]
fn a_scale_factor_change_at_runtime_restyles_the_screen_tone() {
    let test = "a_scale_factor_change_at_runtime_restyles_the_screen_tone";
    let Some(frames) = render_at(test, &[1.0, 2.0, 1.0]) else {
        return;
    };
    let periods: Vec<u32> = frames.iter().map(horizontal_period).collect();
    eprintln!("screen-tone period at scale 1, 2, 1: {periods:?} px");
    assert!(
        periods[1].abs_diff(2 * periods[0]) <= 1 && periods[2] == periods[0],
        "periods {periods:?} px at scale factors 1, 2, 1"
    );
}
