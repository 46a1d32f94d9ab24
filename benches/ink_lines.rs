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

/// What a frame shows; the discriminant is the slot of its time in a round.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Shown {
    Empty,
    NoLines,
    Lines,
}

#[derive(Component)]
struct Object;

fn build_scene(renderer: &mut HeadlessRenderer) -> Handle<Image> {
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
        View::Oblique.transform(),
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
    target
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
    let target = build_scene(&mut renderer);
    // XTOON_SAVE_FRAMES=DIR saves the scene with lines, to see what is measured.
    if let Some(dir) = std::env::var_os("XTOON_SAVE_FRAMES") {
        show(&mut renderer, Shown::Lines);
        let path = std::path::Path::new(&dir).join("ink_lines_bench.png");
        match renderer.capture(&target).map(|frame| frame.save_png(&path)) {
            Ok(Ok(())) => eprintln!("saved {}", path.display()),
            Ok(Err(error)) | Err(error) => eprintln!("could not save the frame: {error}"),
        }
    }

    let mut group = c.benchmark_group(format!("frame_{OBJECTS}_styled_{WIDTH}x{HEIGHT}"));
    group.sample_size(20);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(5));
    for (name, shown) in [("no_lines", Shown::NoLines), ("lines", Shown::Lines)] {
        show(&mut renderer, shown);
        group.bench_function(name, |b| b.iter(|| renderer.update()));
    }
    group.finish();

    for view in [View::Oblique, View::TopDown] {
        view.apply(&mut renderer);
        interleaved(&mut renderer, view);
    }
}

/// Where the camera looks from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum View {
    /// The criterion view: the grid seen at an angle, rows hiding one another.
    Oblique,
    /// Straight down on the grid: no mesh hides another.
    TopDown,
}

impl View {
    fn transform(self) -> Transform {
        match self {
            View::Oblique => Transform::from_xyz(0.0, 6.0, 7.5).looking_at(Vec3::ZERO, Vec3::Y),
            View::TopDown => Transform::from_xyz(0.0, 12.0, 0.0).looking_at(Vec3::ZERO, -Vec3::Z),
        }
    }

    fn apply(self, renderer: &mut HeadlessRenderer) {
        let world = renderer.world_mut();
        for mut transform in world
            .query_filtered::<&mut Transform, With<Camera3d>>()
            .iter_mut(world)
        {
            *transform = self.transform();
        }
    }
}

/// Interleaved rounds of the empty frame and the frames without and with lines (the last
/// two in alternating order, so neither always runs second); prints the medians.
fn interleaved(renderer: &mut HeadlessRenderer, view: View) {
    let rounds = 16;
    let mut extra = Vec::new();
    let mut over_shading = Vec::new();
    let mut totals = [Duration::ZERO; 3];
    for round_index in 0..rounds {
        let mut round = [0.0f64; 3];
        let order = if round_index % 2 == 0 {
            [Shown::Empty, Shown::NoLines, Shown::Lines]
        } else {
            [Shown::Empty, Shown::Lines, Shown::NoLines]
        };
        for shown in order {
            let slot = shown as usize;
            show(renderer, shown);
            let frame = mean_frame(renderer, 5);
            totals[slot] += frame;
            round[slot] = frame.as_secs_f64();
        }
        let [empty, no_lines, lines] = round;
        extra.push(lines - no_lines);
        over_shading.push((lines - no_lines) / (no_lines - empty).max(1e-6));
    }
    // Median and quartiles, so that a difference below the machine's noise shows as one.
    let quartiles = |values: &mut Vec<f64>| {
        values.sort_by(f64::total_cmp);
        let at = |q: usize| values[(values.len() - 1) * q / 4];
        (at(1), at(2), at(3))
    };
    let ms = |d: Duration| d.as_secs_f64() * 1000.0 / rounds as f64;
    eprintln!(
        "{view:?} view, interleaved mean frame: empty {:.1} ms, toon without lines {:.1} ms, \
         with lines {:.1} ms",
        ms(totals[0]),
        ms(totals[1]),
        ms(totals[2])
    );
    let (low, mid, high) = quartiles(&mut extra);
    let (ratio_low, ratio, ratio_high) = quartiles(&mut over_shading);
    eprintln!(
        "{view:?} view, median extra for lines: {:.2} ms a frame (quartiles {:.2} to {:.2}), \
         {:.3} of the toon shading's own cost (quartiles {:.3} to {:.3}), over {rounds} rounds",
        mid * 1000.0,
        low * 1000.0,
        high * 1000.0,
        ratio,
        ratio_low,
        ratio_high
    );
}

criterion_group!(benches, ink_line_frame_time);
criterion_main!(benches);
