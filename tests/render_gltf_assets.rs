//! Real glTF game assets (`$XTOON_GLTF`: the Khronos fox and flight helmet), loaded as
//! scenes through the `AssetServer` and styled at their root (issue #11): every mesh gets a
//! material dressed in its own, and the picture keeps the asset's dominant hues, compared
//! with the same scene drawn by its own `StandardMaterial`s. Skips with a note without
//! `XTOON_GLTF` or a GPU adapter (a failure under `XTOON_REQUIRE_GPU=1`).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::MeshAnalysisRegistry;
use bevy_xtoon::material::XToonMaterial;
use bevy_xtoon::style::{AppliedStyle, StashedStandardMaterial, StyleRegistry, ToneVolumeLibrary};
use xtoon_dev::render_capture::{CapturedFrame, HeadlessRenderer, headless_plugins};
use xtoon_dev::scene::{
    GltfScene, SceneAnimation, SceneClip, SceneFile, ScenePlugin, scenes_ready,
};

const SIZE: u32 = 192;

fn asset(relative: &str) -> Option<PathBuf> {
    let Some(dir) = std::env::var_os("XTOON_GLTF") else {
        eprintln!("note: XTOON_GLTF is not set; skipping the glTF asset test for {relative}");
        return None;
    };
    Some(PathBuf::from(dir).join(relative))
}

/// What a render of a scene left behind: the picture, and per mesh entity under the root
/// its own material and the material it was drawn with (if styled).
struct Rendered {
    frame: CapturedFrame,
    meshes: Vec<(Option<StandardMaterial>, Option<XToonMaterial>)>,
}

/// Renders `path` as a scene with the style preset `style` at its root, seen from `eye`,
/// without ambient light and tonemapping. Without a style it draws the asset's own
/// materials made unlit: its albedo (base colour × texture), the reference a toon keeps,
/// which PBR's white speculars and metal reflections would blur.
fn render(path: &Path, style: Option<&str>, eye: Vec3) -> Option<Rendered> {
    let file = SceneFile::at(path).unwrap_or_else(|e| panic!("{e}"));
    let mut renderer = HeadlessRenderer::for_test_with(
        "the glTF asset test",
        file.add_source(headless_plugins()),
        |app| {
            app.add_plugins((XToonPlugin::default(), ScenePlugin));
        },
    )?;
    let target = renderer.add_render_target(SIZE, SIZE);
    let world = renderer.world_mut();
    world.spawn((
        HeadlessRenderer::plain_camera(&target),
        Transform::from_translation(eye).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    world.spawn((
        DirectionalLight::default(),
        Transform::from_translation(eye + Vec3::new(1.0, 2.0, 0.5)).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    let scene = GltfScene::load(world.resource::<AssetServer>(), &file);
    let root = world
        .spawn((
            scene,
            SceneAnimation {
                clip: SceneClip::First,
                hold_at: Some(0.4),
            },
        ))
        .id();
    if let Some(style) = style {
        let registry = StyleRegistry::builtin();
        let preset = registry.preset(style).expect("a built-in preset");
        let mut commands = world.commands();
        preset.insert(&mut commands.entity(root), None);
        world.flush();
    }

    let start = Instant::now();
    let mut settled = 0;
    let mut made_unlit = false;
    while settled < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "{}: the scene did not load, pose and analyse in time",
            path.display()
        );
        renderer.update();
        let world = renderer.world_mut();
        let ready = scenes_ready(world).unwrap_or_else(|e| panic!("{e}"))
            && !world.resource::<ToneVolumeLibrary>().is_building()
            && world.resource::<MeshAnalysisRegistry>().in_flight() == 0;
        if ready && style.is_none() && !made_unlit {
            for (_, material) in world.resource_mut::<Assets<StandardMaterial>>().iter_mut() {
                material.unlit = true;
            }
            made_unlit = true;
            continue;
        }
        settled = if ready { settled + 1 } else { 0 };
        std::thread::sleep(Duration::from_millis(5));
    }
    let frame = renderer.capture(&target).expect("rendered");
    if let Some(dir) = std::env::var_os("XTOON_SAVE_FRAMES") {
        let name = format!(
            "{}_{}.png",
            path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene"),
            style.unwrap_or("own")
        );
        let _ = frame.save_png(&PathBuf::from(dir).join(name));
    }

    let world = renderer.world_mut();
    let mut query = world.query_filtered::<(
        Option<&MeshMaterial3d<StandardMaterial>>,
        Option<&StashedStandardMaterial>,
        Option<&AppliedStyle>,
    ), With<Mesh3d>>();
    let found: Vec<_> = query
        .iter(world)
        .map(|(own, stash, applied)| {
            (
                own.map(|m| m.0.clone()).or(stash.map(|s| s.0.clone())),
                applied.map(|a| a.material().clone()),
            )
        })
        .collect();
    let standard = world.resource::<Assets<StandardMaterial>>();
    let styled = world.resource::<Assets<XToonMaterial>>();
    let meshes = found
        .into_iter()
        .map(|(own, applied)| {
            (
                own.and_then(|h| standard.get(&h).cloned()),
                applied.and_then(|h| styled.get(&h).cloned()),
            )
        })
        .collect();
    Some(Rendered { frame, meshes })
}

fn linear(srgb: u8) -> f32 {
    Color::srgb_u8(srgb, 0, 0).to_linear().red
}

/// Hue classes of drawn pixels: 12 hue bins of 30° for saturated pixels, and one more
/// (index 12) for greys; each as a share of all drawn pixels that are not black.
fn hue_histogram(frame: &CapturedFrame) -> [f32; 13] {
    let mut bins = [0usize; 13];
    let mut counted = 0usize;
    for (_, _, [r, g, b, _]) in frame.opaque_pixels() {
        // Linear light: darkening by a grey tone scales all channels alike there, so a
        // colour's saturation and hue stay put (in sRGB dark colours look more saturated).
        let [r, g, b] = [r, g, b].map(linear);
        let max = r.max(g).max(b);
        let min = r.min(g).min(b);
        if max < 0.002 {
            continue;
        }
        counted += 1;
        let saturation = (max - min) / max;
        if saturation < 0.3 {
            bins[12] += 1;
            continue;
        }
        let chroma = max - min;
        let hue = if max == r {
            60.0 * ((g - b) / chroma).rem_euclid(6.0)
        } else if max == g {
            60.0 * ((b - r) / chroma + 2.0)
        } else {
            60.0 * ((r - g) / chroma + 4.0)
        };
        bins[((hue / 30.0) as usize).min(11)] += 1;
    }
    bins.map(|n| n as f32 / counted.max(1) as f32)
}

fn top_classes(histogram: &[f32; 13], count: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..13).collect();
    order.sort_by(|a, b| histogram[*b].total_cmp(&histogram[*a]));
    order.truncate(count);
    order
}

/// Every mesh was styled with a material dressed in its own: the same base colour
/// texture and colour (the presets' tint is white), normal map and emissive.
fn assert_dressed_in_their_own(what: &str, rendered: &Rendered, meshes: usize) {
    assert_eq!(rendered.meshes.len(), meshes, "{what}: mesh entities");
    for (own, styled) in &rendered.meshes {
        let own = own
            .as_ref()
            .expect("every glTF mesh has a StandardMaterial");
        let styled = styled
            .as_ref()
            .expect("every mesh under the root is styled");
        assert_eq!(styled.base_color_texture, own.base_color_texture, "{what}");
        assert_eq!(styled.normal_map_texture, own.normal_map_texture, "{what}");
        assert_eq!(styled.emissive_texture, own.emissive_texture, "{what}");
        let (a, b) = (styled.base_color.to_linear(), own.base_color.to_linear());
        assert!(
            (a.to_vec4() - b.to_vec4()).abs().max_element() < 1e-6,
            "{what}: base colour {a:?} is the asset's {b:?}"
        );
    }
}

#[test]
fn the_fox_keeps_its_orange_fur_under_the_styles() {
    let Some(path) = asset("Fox.glb") else { return };
    // From the side, as it walks.
    let eye = Vec3::new(-3.1, 0.35, 0.0);
    let Some(own) = render(&path, None, eye) else {
        return;
    };
    let reference = hue_histogram(&own.frame);
    // Orange: hues 0°-60° (bins 0 and 1) hold most of the fur.
    let orange = reference[0] + reference[1];
    assert!(orange > 0.5, "the fox's albedo is orange ({reference:?})");
    for style in ["toon", "curvature-silhouette", "screen-tone"] {
        let styled = render(&path, Some(style), eye).expect("a renderer, as above");
        assert_dressed_in_their_own(style, &styled, 1);
        let histogram = hue_histogram(&styled.frame);
        let styled_orange = histogram[0] + histogram[1];
        eprintln!("fox {style}: orange {styled_orange:.3} (its albedo {orange:.3})");
        // Tolerance: the tones may darken or ink part of the fur, not change its hue.
        assert!(
            styled_orange > 0.5 * orange,
            "fox under {style}: {styled_orange:.3} of the pixels are orange, {orange:.3} of its albedo"
        );
        assert!(
            top_classes(&histogram, 2).contains(&top_classes(&reference, 1)[0]),
            "fox under {style}: the dominant hue survives ({histogram:?} vs {reference:?})"
        );
    }
}

#[test]
fn the_flight_helmet_keeps_its_leather_and_metal_under_a_style() {
    let Some(path) = asset("FlightHelmet/FlightHelmet.gltf") else {
        return;
    };
    let eye = Vec3::new(0.0, 0.35, 3.1);
    let Some(own) = render(&path, None, eye) else {
        return;
    };
    let styled = render(&path, Some("toon"), eye).expect("a renderer, as above");
    assert_dressed_in_their_own("helmet", &styled, 6);
    let reference = hue_histogram(&own.frame);
    let histogram = hue_histogram(&styled.frame);
    eprintln!("helmet own {reference:?}\nhelmet toon {histogram:?}");
    // Leather and wood are browns (hues 0°-60°); metal, glass and rubber are greys.
    let (brown, grey) = (histogram[0] + histogram[1], histogram[12]);
    let (own_brown, own_grey) = (reference[0] + reference[1], reference[12]);
    assert!(
        own_brown > 0.2 && own_grey > 0.05,
        "the helmet's own look: {reference:?}"
    );
    // Tolerance: each share within a factor 2 of the asset's albedo (the bands darken
    // some texels to near black, which the classes leave out).
    for (what, styled_share, own_share) in [("brown", brown, own_brown), ("grey", grey, own_grey)] {
        assert!(
            (0.5 * own_share..=2.0 * own_share).contains(&styled_share),
            "the toon helmet's {what} share {styled_share:.3}, its albedo's {own_share:.3}"
        );
    }
}
