//! Frame time of N objects under XToonMaterial against the same scene under
//! StandardMaterial, in one run on one renderer (lavapipe in CI).
//!
//! Both sides are textured alike: the XToonMaterial is the style's material dressed in
//! the StandardMaterial (`with_standard_material`), as the plugin does for game assets.
//!
//! Both object sets exist throughout; the inactive one is hidden, so CPU
//! bookkeeping is the same for both measurements. A frame is `App::update`
//! plus waiting for the GPU. Besides criterion's report, the bench prints
//! the XToon / Standard ratio of mean frame times.

use std::time::{Duration, Instant};

use bevy::{
    asset::RenderAssetUsages,
    core_pipeline::tonemapping::Tonemapping,
    image::{ImageSampler, ImageSamplerDescriptor},
    prelude::*,
    render::{
        render_resource::{Extent3d, TextureDimension, TextureFormat},
        view::Msaa,
    },
};
use bevy_xtoon::material::XToonMaterial;
use criterion::{Criterion, criterion_group, criterion_main};
use xtoon_dev::render_capture::HeadlessRenderer;

/// Objects per scene (override with `XTOON_BENCH_OBJECTS`).
const OBJECTS: usize = 100;
const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;

fn object_count() -> usize {
    std::env::var("XTOON_BENCH_OBJECTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|n| *n > 0)
        .unwrap_or(OBJECTS)
}

#[derive(Component, Clone, Copy, PartialEq, Eq)]
enum Set {
    Standard,
    XToon,
    /// Neither: the cost of a frame without the objects.
    Empty,
}

fn tone_volume() -> Image {
    let (w, h, d) = (8u32, 8u32, 4u32);
    let mut data = Vec::new();
    for z in 0..d {
        for y in 0..h {
            for x in 0..w {
                let v = (30 + x * 28 + y * 2 + z * 5).min(255) as u8;
                data.extend_from_slice(&[v, v, v, 255]);
            }
        }
    }
    let mut image = Image::new(
        Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: d,
        },
        TextureDimension::D3,
        data,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::RENDER_WORLD,
    );
    image.sampler = ImageSampler::Descriptor(ImageSamplerDescriptor::nearest());
    image
}

/// A 64×64 sRGB checker, linearly filtered: an albedo map like a game asset's.
fn albedo() -> Image {
    let side = 64u32;
    let mut data = Vec::with_capacity((side * side * 4) as usize);
    for y in 0..side {
        for x in 0..side {
            let bright = ((x / 8) + (y / 8)) % 2 == 0;
            data.extend_from_slice(if bright {
                &[230, 180, 120, 255]
            } else {
                &[120, 60, 30, 255]
            });
        }
    }
    Image::new(
        Extent3d {
            width: side,
            height: side,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::RENDER_WORLD,
    )
}

fn build_scene(renderer: &mut HeadlessRenderer) {
    let target = renderer.add_render_target(WIDTH, HEIGHT);
    let world = renderer.world_mut();
    // Few triangles per sphere: on a software rasteriser many small triangles
    // would dominate the frame and hide the fragment shaders being compared.
    let sphere = Sphere::new(0.42);
    let mesh = world.resource_mut::<Assets<Mesh>>().add(
        sphere
            .mesh()
            .ico(2)
            .unwrap_or_else(|_| sphere.mesh().uv(16, 8)),
    );
    let volume = world.resource_mut::<Assets<Image>>().add(tone_volume());
    let texture = world.resource_mut::<Assets<Image>>().add(albedo());
    let standard_material = StandardMaterial {
        base_color: Color::srgb(0.8, 0.7, 0.6),
        base_color_texture: Some(texture),
        ..default()
    };
    let xtoon = world
        .resource_mut::<Assets<XToonMaterial>>()
        .add(XToonMaterial::new(volume).with_standard_material(&standard_material));
    let standard = world
        .resource_mut::<Assets<StandardMaterial>>()
        .add(standard_material);
    let objects = object_count();
    let side = (objects as f32).sqrt().ceil() as usize;
    for i in 0..objects {
        let (col, row) = ((i % side) as f32, (i / side) as f32);
        let transform = Transform::from_xyz(
            (col - side as f32 / 2.0) * 0.9,
            0.35,
            (row - side as f32 / 2.0) * 0.9,
        );
        world.spawn((
            Mesh3d(mesh.clone()),
            MeshMaterial3d(standard.clone()),
            transform,
            Set::Standard,
        ));
        world.spawn((
            Mesh3d(mesh.clone()),
            MeshMaterial3d(xtoon.clone()),
            transform,
            Set::XToon,
            Visibility::Hidden,
        ));
    }
    // No shadow maps: both materials share Bevy's depth-only shadow pass, which
    // would only dilute the difference between their fragment shaders.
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
        // Multisampling costs both materials alike (shading runs per pixel).
        Msaa::Off,
        Transform::from_xyz(0.0, 6.0, 7.5).looking_at(Vec3::ZERO, Vec3::Y),
    ));
}

fn show(renderer: &mut HeadlessRenderer, visible: Set) {
    let world = renderer.world_mut();
    let mut query = world.query::<(&Set, &mut Visibility)>();
    for (set, mut visibility) in query.iter_mut(world) {
        *visibility = if *set == visible {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        };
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

fn material_frame_time(c: &mut Criterion) {
    let mut renderer = match HeadlessRenderer::new() {
        Ok(renderer) => renderer,
        Err(error) => {
            eprintln!("skipping the material benchmark: {error}");
            return;
        }
    };
    eprintln!("material benchmark on {}", renderer.adapter_name());
    build_scene(&mut renderer);

    let mut group = c.benchmark_group(format!("frame_{}_spheres_{WIDTH}x{HEIGHT}", object_count()));
    group.sample_size(20);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(4));
    for (name, set) in [
        ("standard_material", Set::Standard),
        ("xtoon_material", Set::XToon),
    ] {
        show(&mut renderer, set);
        group.bench_function(name, |b| b.iter(|| renderer.update()));
    }
    group.finish();

    // Short interleaved rounds so changes in machine load hit both sides
    // alike; the medians of the per-round ratios are the figures to quote.
    let rounds = 8;
    let mut frame_ratios = Vec::new();
    let mut shading_ratios = Vec::new();
    let mut totals = [Duration::ZERO; 3];
    for _ in 0..rounds {
        let mut round = [Duration::ZERO; 3];
        for (slot, set) in [Set::Empty, Set::Standard, Set::XToon]
            .into_iter()
            .enumerate()
        {
            show(&mut renderer, set);
            round[slot] = mean_frame(&mut renderer, 5);
            totals[slot] += round[slot];
        }
        let [empty, standard, xtoon] = round.map(|d| d.as_secs_f64());
        frame_ratios.push(xtoon / standard);
        shading_ratios.push((xtoon - empty).max(0.0) / (standard - empty).max(1e-6));
    }
    let median = |ratios: &mut Vec<f64>| {
        ratios.sort_by(f64::total_cmp);
        ratios[ratios.len() / 2]
    };
    let ms = |d: Duration| d.as_secs_f64() * 1000.0 / rounds as f64;
    eprintln!(
        "interleaved mean frame: empty {:.1} ms, StandardMaterial {:.1} ms, XToonMaterial {:.1} ms",
        ms(totals[0]),
        ms(totals[1]),
        ms(totals[2])
    );
    eprintln!(
        "median XToon/Standard ratio: frame {:.3}, above the empty frame {:.3}",
        median(&mut frame_ratios),
        median(&mut shading_ratios)
    );
}

criterion_group!(benches, material_frame_time);
criterion_main!(benches);
