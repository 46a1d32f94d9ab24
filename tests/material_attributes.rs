//! Per-vertex curvature and saliency: ramps show up along z, meshes without
//! the attributes use the documented fallbacks, and a mesh that gains the
//! attributes later is drawn with them.

mod render;

use bevy::{
    core_pipeline::prepass::{DepthPrepass, NormalPrepass},
    mesh::VertexAttributeValues,
    prelude::*,
};
use bevy_xtoon::material::{
    ATTRIBUTE_CURVATURE, ATTRIBUTE_SALIENCY, FALLBACK_CURVATURE, FALLBACK_SALIENCY, XToonMaterial,
    ZAxis,
};
use render::*;

const SIZE: u32 = 96;
const HALF: f32 = 1.0;

fn card() -> RayPlane {
    RayPlane {
        center: Vec3::ZERO,
        normal: Vec3::Z,
        half_size: Vec2::splat(HALF),
    }
}

/// Orthographic view that shows the card with a margin.
fn card_view() -> View {
    View {
        position: Vec3::new(0.0, 0.0, 5.0),
        target: Vec3::ZERO,
        lens: Lens::Orthographic { height: 2.4 },
        width: SIZE,
        height: SIZE,
    }
}

/// Eight bands along z.
fn z_bands() -> Image {
    volume([1, 1, 8], |_, _, z| PALETTE[z as usize])
}

/// World-space ramps over the card: x for curvature, y for saliency.
fn ramp_at(point: Vec3) -> (f32, f32) {
    (
        ((point.x + HALF) / (2.0 * HALF)).clamp(0.0, 1.0),
        ((point.y + HALF) / (2.0 * HALF)).clamp(0.0, 1.0),
    )
}

/// Writes the ramps into the mesh as vertex attributes (positions are in the
/// card's local frame, which maps local x to world x and local -z to world y).
fn insert_ramps(mesh: &mut Mesh, curvature: bool, saliency: bool) {
    let Some(VertexAttributeValues::Float32x3(positions)) =
        mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("card mesh has no positions");
    };
    let rotation = card().transform().rotation;
    let ramps: Vec<(f32, f32)> = positions
        .iter()
        .map(|p| ramp_at(rotation * Vec3::from_array(*p)))
        .collect();
    if curvature {
        mesh.insert_attribute(
            ATTRIBUTE_CURVATURE,
            ramps.iter().map(|r| r.0).collect::<Vec<f32>>(),
        );
    }
    if saliency {
        mesh.insert_attribute(
            ATTRIBUTE_SALIENCY,
            ramps.iter().map(|r| r.1).collect::<Vec<f32>>(),
        );
    }
}

fn band_index(pixel: [u8; 4]) -> Option<usize> {
    PALETTE.iter().position(|p| colors_close(*p, pixel, 3))
}

fn ramp_object(material: &XToonMaterial, tones: &Image) -> Object {
    Object {
        attributes: Box::new(ramp_at),
        ..Object::new(Shape::Plane(card()), material, tones)
    }
}

#[test]
fn curvature_and_saliency_ramps_show_up_along_z() {
    for (z_axis, horizontal) in [(ZAxis::Curvature, true), (ZAxis::Saliency, false)] {
        with_renderer("attribute ramps", move |renderer| {
            let world = renderer.world_mut();
            let tones = z_bands();
            let mut material = XToonMaterial::new(add_image(world, tones.clone()));
            material.z_axis = z_axis;
            let object = ramp_object(&material, &tones);
            let mut mesh = card().mesh();
            insert_ramps(&mut mesh, true, true);
            spawn_toon(world, mesh, material, card().transform());
            // A shadow-casting light and the depth and normal prepasses: those
            // passes use Bevy's prepass shader on the same mesh, which must
            // ignore the extra attributes.
            spawn_directional(world, Vec3::new(0.2, -0.3, -1.0), true);
            let view = card_view();
            let target = renderer.add_render_target(SIZE, SIZE);
            let camera = view.spawn(renderer.world_mut(), &target);
            renderer
                .world_mut()
                .entity_mut(camera)
                .insert((DepthPrepass, NormalPrepass));
            let frame = renderer.capture(&target).expect("render");
            maybe_save(&frame, &format!("ramp_{z_axis:?}"));

            let predictions = predict(&view, &[object], &|_| Vec::new(), 0.01);
            assert_matches(
                &format!("{z_axis:?} ramp"),
                compare(&frame, &predictions, None, 0.0, 3, false),
                5000,
                0.98,
            );
            // Along the ramp the bands appear in order, all eight of them.
            let mut seen = Vec::new();
            for i in 0..SIZE {
                let (x, y) = if horizontal {
                    (i, SIZE / 2)
                } else {
                    (SIZE / 2, SIZE - 1 - i)
                };
                if let Some(band) = frame.pixel(x, y).filter(|p| p[3] > 0).and_then(band_index)
                    && seen.last() != Some(&band)
                {
                    seen.push(band);
                }
            }
            assert_eq!(
                seen,
                (0..8).collect::<Vec<_>>(),
                "{z_axis:?}: bands along the ramp"
            );
        });
    }
}

#[test]
fn missing_attributes_use_the_fallback_and_arriving_ones_switch_over() {
    with_renderer("fallback and switch-over", |renderer| {
        let world = renderer.world_mut();
        let tones = z_bands();
        let volume_handle = add_image(world, tones.clone());
        let mut curvature_material = XToonMaterial::new(volume_handle.clone());
        curvature_material.z_axis = ZAxis::Curvature;
        let mut saliency_material = XToonMaterial::new(volume_handle);
        saliency_material.z_axis = ZAxis::Saliency;

        // Left card reads curvature, right card saliency; neither mesh has them yet.
        let left = Transform::from_xyz(-1.1, 0.0, 0.0).with_scale(Vec3::splat(0.5));
        let right = Transform::from_xyz(1.1, 0.0, 0.0).with_scale(Vec3::splat(0.5));
        let (_, left_mesh, _) = spawn_toon(
            world,
            card().mesh(),
            curvature_material,
            left * card().transform(),
        );
        let (_, right_mesh, _) = spawn_toon(
            world,
            card().mesh(),
            saliency_material,
            right * card().transform(),
        );
        let view = View {
            lens: Lens::Orthographic { height: 3.6 },
            ..card_view()
        };
        let target = renderer.add_render_target(SIZE, SIZE);
        view.spawn(renderer.world_mut(), &target);
        let before = renderer
            .capture(&target)
            .expect("render without attributes");
        maybe_save(&before, "fallback");

        let curvature_band = (FALLBACK_CURVATURE * 8.0).floor().min(7.0) as usize;
        let saliency_band = (FALLBACK_SALIENCY * 8.0).floor().min(7.0) as usize;
        let halves = |frame: &xtoon_dev::render_capture::CapturedFrame| {
            let mut left = Vec::new();
            let mut right = Vec::new();
            for (index, pixel) in frame.pixels.iter().enumerate() {
                if pixel[3] == 0 {
                    continue;
                }
                if (index as u32 % SIZE) < SIZE / 2 {
                    left.push(*pixel);
                } else {
                    right.push(*pixel);
                }
            }
            (left, right)
        };
        let (left_pixels, right_pixels) = halves(&before);
        assert!(
            left_pixels.len() > 500 && right_pixels.len() > 500,
            "cards not drawn"
        );
        assert!(
            left_pixels
                .iter()
                .all(|p| band_index(*p) == Some(curvature_band)),
            "without the attribute, curvature should read the fallback {FALLBACK_CURVATURE}"
        );
        assert!(
            right_pixels
                .iter()
                .all(|p| band_index(*p) == Some(saliency_band)),
            "without the attribute, saliency should read the fallback {FALLBACK_SALIENCY}"
        );

        // The attributes arrive: the same meshes get them in place.
        for (handle, curvature, saliency) in [(&left_mesh, true, false), (&right_mesh, false, true)]
        {
            let mut meshes = renderer.world_mut().resource_mut::<Assets<Mesh>>();
            let mut mesh = meshes.get_mut(handle).expect("card mesh");
            insert_ramps(&mut mesh, curvature, saliency);
        }
        let after = renderer
            .capture(&target)
            .expect("render after the attributes arrive");
        maybe_save(&after, "switch_over");
        let (left_pixels, right_pixels) = halves(&after);
        let bands = |pixels: &[[u8; 4]]| {
            let mut found: Vec<usize> = pixels.iter().filter_map(|p| band_index(*p)).collect();
            found.sort_unstable();
            found.dedup();
            found
        };
        assert_eq!(
            bands(&left_pixels),
            (0..8).collect::<Vec<_>>(),
            "curvature ramp after switch-over"
        );
        assert_eq!(
            bands(&right_pixels),
            (0..8).collect::<Vec<_>>(),
            "saliency ramp after switch-over"
        );
    });
}
