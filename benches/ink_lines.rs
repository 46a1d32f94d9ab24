//! The frame time that ink lines add: 100 styled meshes (half spheres, half cubes, so both
//! the silhouette hulls and the crease quads are drawn) at 1280×720, with their lines shown
//! and hidden, interleaved in one run on one renderer (lavapipe in CI).
//!
//! The same entities exist throughout: "no lines" hides the line parts, "empty" hides the
//! meshes too. Besides criterion's report, the bench prints the medians over interleaved
//! rounds of the extra time the lines take and of that extra over the toon shading's own
//! cost (frame without lines minus the empty frame). A frame is `App::update` plus waiting
//! for the GPU.

use std::time::{Duration, Instant};

use bevy::{core_pipeline::tonemapping::Tonemapping, prelude::*, render::view::Msaa};
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::ink::{InkLineAssets, InkLinePart, InkLines};
use bevy_xtoon::style::{AppliedStyle, PlainToon, ToneVolumeLibrary};
use criterion::{Criterion, criterion_group, criterion_main};
use xtoon_dev::render_capture::HeadlessRenderer;

const OBJECTS: usize = 100;
const WIDTH: u32 = 1280;
const HEIGHT: u32 = 720;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Shown {
    Empty,
    NoLines,
    Lines,
}

#[derive(Component)]
struct Object;

fn build_scene(renderer: &mut HeadlessRenderer) {
    let target = renderer.add_render_target(WIDTH, HEIGHT);
    let world = renderer.world_mut();
    let mut meshes = world.resource_mut::<Assets<Mesh>>();
    // Few triangles, as in the material bench: the fragments are what is compared.
    let sphere = meshes.add(Sphere::new(0.42).mesh().ico(2).expect("an icosphere"));
    let cube = meshes.add(Cuboid::from_length(0.6).mesh().build());
    let side = (OBJECTS as f32).sqrt().ceil() as usize;
    for i in 0..OBJECTS {
        let (col, row) = ((i % side) as f32, (i / side) as f32);
        world.spawn((
            Mesh3d(if i % 2 == 0 {
                sphere.clone()
            } else {
                cube.clone()
            }),
            Transform::from_xyz(
                (col - side as f32 / 2.0) * 0.9,
                0.35,
                (row - side as f32 / 2.0) * 0.9,
            )
            .with_rotation(Quat::from_rotation_y(i as f32 * 0.4)),
            PlainToon::default(),
            InkLines::default(),
            Object,
        ));
    }
    world.spawn((
        DirectionalLight {
            illuminance: 10_000.0,
            shadow_maps_enabled: false,
            ..default()
        },
        Transform::default().looking_to(Vec3::new(-0.5, -1.0, -0.3), Vec3::Y),
    ));
    world.spawn((
        Camera3d::default(),
        HeadlessRenderer::target(&target),
        Tonemapping::None,
        Msaa::Off,
        Transform::from_xyz(0.0, 6.0, 7.5).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    // Styles, tone volumes and ink meshes are built in the background.
    let start = Instant::now();
    loop {
        renderer.update();
        let world = renderer.world_mut();
        let styled = world
            .query_filtered::<(), (With<Object>, With<AppliedStyle>)>()
            .iter(world)
            .count();
        let parts = world
            .query_filtered::<(), (With<InkLinePart>, With<Mesh3d>)>()
            .iter(world)
            .count();
        if styled == OBJECTS
            && parts >= OBJECTS
            && !world.resource::<ToneVolumeLibrary>().is_building()
            && !world.resource::<InkLineAssets>().is_building()
        {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the scene never became ready"
        );
    }
}

fn show(renderer: &mut HeadlessRenderer, shown: Shown) {
    let world = renderer.world_mut();
    let visibility = |on: bool| {
        if on {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        }
    };
    for mut v in world
        .query_filtered::<&mut Visibility, With<Object>>()
        .iter_mut(world)
    {
        *v = visibility(shown != Shown::Empty);
    }
    for mut v in world
        .query_filtered::<&mut Visibility, With<InkLinePart>>()
        .iter_mut(world)
    {
        *v = visibility(shown == Shown::Lines);
    }
    if let Err(error) = renderer.settle() {
        panic!("scene did not settle: {error}");
    }
}

fn mean_frame(renderer: &mut HeadlessRenderer, frames: u32) -> Duration {
    let start = Instant::now();
    for _ in 0..frames {
        renderer.update();
    }
    start.elapsed() / frames
}

fn ink_line_frame_time(c: &mut Criterion) {
    let mut renderer = match HeadlessRenderer::with_setup(|app| {
        app.add_plugins(XToonPlugin::default());
    }) {
        Ok(renderer) => renderer,
        Err(error) => {
            eprintln!("skipping the ink-line benchmark: {error}");
            return;
        }
    };
    eprintln!("ink-line benchmark on {}", renderer.adapter_name());
    build_scene(&mut renderer);

    let mut group = c.benchmark_group(format!("frame_{OBJECTS}_styled_{WIDTH}x{HEIGHT}"));
    group.sample_size(20);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(5));
    for (name, shown) in [("no_lines", Shown::NoLines), ("lines", Shown::Lines)] {
        show(&mut renderer, shown);
        group.bench_function(name, |b| b.iter(|| renderer.update()));
    }
    group.finish();

    let rounds = 8;
    let mut extra = Vec::new();
    let mut over_shading = Vec::new();
    let mut totals = [Duration::ZERO; 3];
    for _ in 0..rounds {
        let mut round = [0.0f64; 3];
        for (slot, shown) in [Shown::Empty, Shown::NoLines, Shown::Lines]
            .into_iter()
            .enumerate()
        {
            show(&mut renderer, shown);
            let frame = mean_frame(&mut renderer, 5);
            totals[slot] += frame;
            round[slot] = frame.as_secs_f64();
        }
        let [empty, no_lines, lines] = round;
        extra.push(lines - no_lines);
        over_shading.push((lines - no_lines) / (no_lines - empty).max(1e-6));
    }
    let median = |values: &mut Vec<f64>| {
        values.sort_by(f64::total_cmp);
        values[values.len() / 2]
    };
    let ms = |d: Duration| d.as_secs_f64() * 1000.0 / rounds as f64;
    eprintln!(
        "interleaved mean frame: empty {:.1} ms, toon without lines {:.1} ms, with lines {:.1} ms",
        ms(totals[0]),
        ms(totals[1]),
        ms(totals[2])
    );
    eprintln!(
        "median extra for lines: {:.2} ms a frame, {:.3} of the toon shading's own cost",
        median(&mut extra) * 1000.0,
        median(&mut over_shading)
    );
}

criterion_group!(benches, ink_line_frame_time);
criterion_main!(benches);
