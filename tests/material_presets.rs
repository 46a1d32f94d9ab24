//! The shipped tone-volume presets (`volume::Preset`) rendered with the
//! material preset of their style, compared with the CPU mirror of the
//! coordinates looked up in `ToneVolume::sample` (linear filtering included).

mod render;

use bevy::prelude::*;
use bevy_xtoon::{
    material::{
        ATTRIBUTE_CURVATURE, ATTRIBUTE_SALIENCY, DepthMapping, DepthRange, XToonMaterial, YAxis,
        cpu_mirror::LightSample,
    },
    volume::{Preset, ToneVolume, linear_to_srgb},
};
use render::*;

const SIZE: u32 = 96;
const LIGHT: Vec3 = Vec3::new(-0.8, -0.5, -0.6);
const CURVATURE: f32 = 0.6;
const SALIENCY: f32 = 1.0;

fn material_for(preset: Preset, volume: Handle<Image>) -> XToonMaterial {
    match preset {
        Preset::ToonRamp => XToonMaterial::new(volume),
        Preset::SaliencyHighlight => XToonMaterial::saliency_highlight(volume),
        Preset::CurvatureSilhouette => XToonMaterial::curvature_silhouette(volume),
        Preset::HalftoneDots
        | Preset::ToneLines
        | Preset::CrossHatching
        | Preset::HalftoneDotsFullRange
        | Preset::ToneLinesFullRange
        | Preset::CrossHatchingFullRange => XToonMaterial::screen_tone(volume, 24.0),
        Preset::Gradation => XToonMaterial::gradation_tone(volume, 0.0),
        Preset::OutFocus => XToonMaterial::out_focusing(
            volume,
            DepthRange {
                near: 1.0,
                far: 8.0,
            },
        ),
        Preset::XToonDepth => XToonMaterial {
            y_axis: YAxis::Depth(DepthMapping::Linear),
            depth_range: DepthRange {
                near: 2.0,
                far: 6.0,
            },
            ..XToonMaterial::new(volume)
        },
        Preset::XToonBacklight => XToonMaterial {
            y_axis: YAxis::NDotV,
            ..XToonMaterial::new(volume)
        },
        Preset::XToonHighlight => XToonMaterial {
            y_axis: YAxis::Highlight,
            ..XToonMaterial::new(volume)
        },
    }
}

/// The sRGB RGBA the target should hold for a lookup at `coords`; `None`
/// where the volume changes too fast around `coords` for a fair comparison.
fn expected_pixel(volume: &ToneVolume, coords: Vec3, blended: bool) -> Option<[u8; 4]> {
    let center = volume.sample(coords);
    for axis in 0..3 {
        for offset in [-0.006, 0.006] {
            let mut shifted = coords;
            shifted[axis] += offset;
            if (volume.sample(shifted) - center).abs().max_element() > 0.04 {
                return None;
            }
        }
    }
    let (rgb, alpha) = if blended {
        // Alpha blending over transparent black leaves rgb · a and a.
        (center.truncate() * center.w, center.w)
    } else {
        (center.truncate(), 1.0)
    };
    Some([
        linear_to_srgb(rgb.x),
        linear_to_srgb(rgb.y),
        linear_to_srgb(rgb.z),
        (alpha.clamp(0.0, 1.0) * 255.0).round() as u8,
    ])
}

#[test]
fn every_preset_renders_as_the_mirror_predicts() {
    for preset in Preset::ALL {
        with_renderer("presets", move |renderer| {
            let world = renderer.world_mut();
            let tones = preset.volume();
            let image = tones.to_image();
            let material = material_for(preset, add_image(world, image.clone()));
            let blended = material.alpha_mode == AlphaMode::Blend;
            let sphere = RaySphere {
                center: Vec3::ZERO,
                radius: 1.0,
            };
            let mut object = Object::new(Shape::Sphere(sphere), &material, &image);
            object.attributes = Box::new(|_| (CURVATURE, SALIENCY));
            let mut mesh = sphere.mesh();
            let count = mesh.count_vertices();
            mesh.insert_attribute(ATTRIBUTE_CURVATURE, vec![CURVATURE; count]);
            mesh.insert_attribute(ATTRIBUTE_SALIENCY, vec![SALIENCY; count]);
            spawn_toon(world, mesh, material, sphere.transform());
            spawn_directional(world, LIGHT, false);
            let view = View::perspective(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, SIZE);
            let target = renderer.add_render_target(SIZE, SIZE);
            view.spawn(renderer.world_mut(), &target);
            let frame = renderer.capture(&target).expect("render");
            maybe_save(&frame, &format!("preset_{}", preset.name()));

            let light = |_: &Hit| -> Vec<LightSample> { vec![directional_sample(LIGHT, 1.0)] };
            let predictions = predict(&view, &[object], &light, 0.0);
            let (mut compared, mut matched) = (0, 0);
            for (index, prediction) in predictions.iter().enumerate() {
                let Some(prediction) = prediction else {
                    continue;
                };
                if prediction.expected.n_dot_v < 0.15 {
                    continue;
                }
                let Some(want) = expected_pixel(&tones, prediction.expected.coords, blended) else {
                    continue;
                };
                compared += 1;
                if colors_close(frame.pixels[index], want, 5) {
                    matched += 1;
                }
            }
            assert!(
                compared > 800,
                "{}: only {compared} pixels comparable",
                preset.name()
            );
            let ratio = matched as f32 / compared as f32;
            assert!(
                ratio > 0.95,
                "{}: {matched} of {compared} pixels match the mirror ({ratio:.3})",
                preset.name()
            );
        });
    }
}
