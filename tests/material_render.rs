//! Renders XToonMaterial headlessly (lavapipe in CI) and checks the picture
//! against the CPU mirror of the coordinate maths, one axis mode at a time.

mod render;

use bevy::prelude::*;
use bevy_xtoon::material::{
    AxisRemap, DepthRange, LightCombine, XToonMaterial, YAxis, ZAxis,
    cpu_mirror::{LightSample, point_attenuation},
};
use render::*;
use xtoon_dev::render_capture::{CapturedFrame, HeadlessRenderer};

const SIZE: u32 = 96;

/// Renders `material` (over `tones`) on the unit sphere under the key light from the front,
/// saved as `name` when `XTOON_SAVE_FRAMES` asks; returns the frame, the CPU mirror's objects
/// and the view.
fn render_lit_sphere(
    renderer: &mut HeadlessRenderer,
    material: XToonMaterial,
    tones: &Image,
    name: &str,
) -> (CapturedFrame, [Object; 1], View) {
    let (sphere, view) = (sphere_at_origin(), front_view());
    let world = renderer.world_mut();
    let objects = [Object::new(Shape::Sphere(sphere), &material, tones)];
    spawn_toon(world, sphere.mesh(), material, sphere.transform());
    spawn_directional(world, KEY_LIGHT, false);
    let target = renderer.add_render_target(SIZE, SIZE);
    view.spawn(renderer.world_mut(), &target);
    let frame = renderer.capture(&target).expect("render");
    maybe_save(&frame, name);
    (frame, objects, view)
}

/// Spawns the unit sphere shaded by the n·l ramp (z held at 0) and gives the front view
/// and the CPU mirror's object for it; lights are the caller's.
fn spawn_ramp_sphere(world: &mut World) -> (View, [Object; 1]) {
    let sphere = sphere_at_origin();
    let tones = ramp_volume();
    let mut material = XToonMaterial::new(add_image(world, tones.clone()));
    material.z_axis = ZAxis::Constant(0.0);
    let objects = [Object::new(Shape::Sphere(sphere), &material, &tones)];
    spawn_toon(world, sphere.mesh(), material, sphere.transform());
    (front_view(), objects)
}

fn sphere_at_origin() -> RaySphere {
    RaySphere {
        center: Vec3::ZERO,
        radius: 1.0,
    }
}

fn front_view() -> View {
    View::perspective(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, SIZE)
}

/// Light travelling down-right-back, so the visible half spans lit and unlit.
const KEY_LIGHT: Vec3 = Vec3::new(-0.8, -0.5, -0.6);

#[test]
fn banded_volume_gives_one_tone_per_band() {
    for bands in [3u32, 5] {
        with_renderer("banded_volume_gives_one_tone_per_band", move |renderer| {
            let world = renderer.world_mut();
            let tones = volume([bands, 1, 1], |x, _, _| PALETTE[x as usize + 1]);
            let mut material = XToonMaterial::new(add_image(world, tones.clone()));
            material.z_axis = ZAxis::Constant(0.0);
            let (frame, objects, view) =
                render_lit_sphere(renderer, material, &tones, &format!("bands_{bands}"));

            let object_pixels: Vec<[u8; 4]> =
                frame.pixels.iter().copied().filter(|p| p[3] > 0).collect();
            let tones_seen = distinct_colors(&object_pixels, 3, 12);
            assert_eq!(
                tones_seen.len(),
                bands as usize,
                "{bands} bands drew these tones: {tones_seen:?}"
            );
            for (color, _) in &tones_seen {
                assert!(
                    PALETTE[1..=bands as usize]
                        .iter()
                        .any(|p| colors_close(*p, *color, 3)),
                    "tone {color:?} is not one of the volume's bands"
                );
            }
            assert_lit_as_predicted(
                &format!("{bands} bands"),
                &frame,
                &view,
                &objects,
                &[KEY_LIGHT],
                Demand::LIT_BANDS,
            );
        });
    }
}

fn ramp_volume() -> Image {
    // Dark to light along x: n·l drives brightness.
    volume([8, 1, 1], |x, _, _| {
        let v = (20 + x * 32) as u8;
        [v, v, v, 255]
    })
}

fn lit_and_unlit_brightness(
    frame: &xtoon_dev::render_capture::CapturedFrame,
    predictions: &[Option<Prediction>],
    to_light: &dyn Fn(Vec3) -> Vec3,
) -> (f32, f32) {
    let (mut lit, mut lit_n, mut dark, mut dark_n) = (0.0, 0, 0.0, 0);
    for (index, prediction) in predictions.iter().enumerate() {
        let Some(prediction) = prediction else {
            continue;
        };
        let n_dot_l = prediction.hit.normal.dot(to_light(prediction.hit.point));
        let b = brightness(frame.pixels[index]);
        if n_dot_l > 0.6 {
            lit += b;
            lit_n += 1;
        } else if n_dot_l < -0.1 {
            dark += b;
            dark_n += 1;
        }
    }
    assert!(
        lit_n > 50 && dark_n > 50,
        "too few lit ({lit_n}) or unlit ({dark_n}) pixels"
    );
    (lit / lit_n as f32, dark / dark_n as f32)
}

#[test]
fn brighter_under_directional_point_and_spot_lights() {
    #[derive(Clone, Copy, Debug)]
    enum Kind {
        Directional,
        Point,
        Spot,
    }
    let light_position = Vec3::new(2.5, 1.5, 2.0);
    for kind in [Kind::Directional, Kind::Point, Kind::Spot] {
        with_renderer("brighter_under_the_light", move |renderer| {
            let world = renderer.world_mut();
            let (view, objects) = spawn_ramp_sphere(world);
            let towards_origin =
                Transform::from_translation(light_position).looking_at(Vec3::ZERO, Vec3::Y);
            match kind {
                Kind::Directional => {
                    spawn_directional(world, -light_position, false);
                }
                Kind::Point => {
                    world.spawn((
                        PointLight {
                            intensity: 200_000.0,
                            range: 30.0,
                            shadow_maps_enabled: false,
                            ..default()
                        },
                        towards_origin,
                    ));
                }
                Kind::Spot => {
                    world.spawn((
                        SpotLight {
                            intensity: 200_000.0,
                            range: 30.0,
                            outer_angle: 0.9,
                            inner_angle: 0.8,
                            shadow_maps_enabled: false,
                            ..default()
                        },
                        towards_origin,
                    ));
                }
            }
            let target = renderer.add_render_target(SIZE, SIZE);
            view.spawn(renderer.world_mut(), &target);
            let frame = renderer.capture(&target).expect("render");
            maybe_save(&frame, &format!("light_{kind:?}"));

            let to_light = move |p: Vec3| match kind {
                Kind::Directional => light_position.normalize(),
                Kind::Point | Kind::Spot => (light_position - p).normalize(),
            };
            let predictions = predict(
                &view,
                &objects,
                &|hit| {
                    vec![LightSample {
                        direction_to_light: to_light(hit.point),
                        weight: match kind {
                            Kind::Directional => 1.0,
                            _ => point_attenuation(
                                (light_position - hit.point).length_squared(),
                                1.0 / (30.0 * 30.0),
                            ),
                        },
                        shadow: 1.0,
                    }]
                },
                0.02,
            );
            let (lit, dark) = lit_and_unlit_brightness(&frame, &predictions, &to_light);
            assert!(
                lit > dark + 80.0,
                "{kind:?}: lit side {lit:.1} is not clearly brighter than the unlit side {dark:.1}"
            );
            assert_matches(
                &format!("{kind:?} light"),
                compare(&frame, &predictions, None, 0.15, 3, false),
                1500,
                0.97,
            );
        });
    }
}

#[test]
fn several_lights_are_combined_without_extra_bands() {
    with_renderer(
        "several_lights_are_combined_without_extra_bands",
        |renderer| {
            let world = renderer.world_mut();
            let sphere = sphere_at_origin();
            let view = front_view();
            let tones = volume([3, 1, 1], |x, _, _| PALETTE[x as usize + 1]);
            let mut material = XToonMaterial::new(add_image(world, tones.clone()));
            material.z_axis = ZAxis::Constant(0.0);
            material.light_combine = LightCombine::Max;
            let objects = [Object::new(Shape::Sphere(sphere), &material, &tones)];
            spawn_toon(world, sphere.mesh(), material, sphere.transform());
            let first = Vec3::new(-1.0, -0.3, -0.7);
            let second = Vec3::new(1.0, -0.3, -0.7);
            spawn_directional(world, first, false);
            spawn_directional(world, second, false);
            let target = renderer.add_render_target(SIZE, SIZE);
            view.spawn(renderer.world_mut(), &target);
            let frame = renderer.capture(&target).expect("render");
            maybe_save(&frame, "two_lights");

            let object_pixels: Vec<[u8; 4]> =
                frame.pixels.iter().copied().filter(|p| p[3] > 0).collect();
            let tones_seen = distinct_colors(&object_pixels, 3, 12);
            assert_eq!(tones_seen.len(), 3, "two lights drew {tones_seen:?}");
            assert_lit_as_predicted(
                "two lights",
                &frame,
                &view,
                &objects,
                &[first, second],
                Demand::LIT_BANDS,
            );
        },
    );
}

#[test]
fn no_light_falls_back_to_a_headlight() {
    with_renderer("no_light_falls_back_to_a_headlight", |renderer| {
        let world = renderer.world_mut();
        let (view, objects) = spawn_ramp_sphere(world);
        let target = renderer.add_render_target(SIZE, SIZE);
        view.spawn(renderer.world_mut(), &target);
        let frame = renderer.capture(&target).expect("render");
        maybe_save(&frame, "headlight");
        let predictions = predict(&view, &objects, &|_| Vec::new(), 0.02);
        assert_matches(
            "headlight",
            compare(&frame, &predictions, None, 0.15, 3, false),
            1500,
            0.97,
        );
        let center = frame.pixel(SIZE / 2, SIZE / 2).expect("centre pixel");
        assert!(
            brightness(center) > 200.0,
            "centre {center:?} should face the headlight"
        );
    });
}

#[test]
fn silhouette_band_appears_at_grazing_angles_and_widens_with_the_volume() {
    let mut rims = Vec::new();
    for threshold in [0.45f32, 0.75] {
        let rim = with_renderer("silhouette_band", move |renderer| {
            let world = renderer.world_mut();
            // 20 texels along y = n·v; the lowest ones are the ink.
            let ink_texels = (threshold * 20.0).round() as u32;
            let tones = volume([1, 20, 1], |_, y, _| {
                if y < ink_texels {
                    [0, 0, 0, 255]
                } else {
                    [255, 255, 255, 255]
                }
            });
            let mut material = XToonMaterial::new(add_image(world, tones.clone()));
            material.y_axis = YAxis::NDotV;
            material.z_axis = ZAxis::Constant(0.0);
            let (frame, objects, view) = render_lit_sphere(
                renderer,
                material,
                &tones,
                &format!("silhouette_{threshold}"),
            );

            let predictions = predict(&view, &objects, &|_| Vec::new(), 0.0);
            let predicted_ink = predictions
                .iter()
                .flatten()
                .filter(|p| p.expected.color[0] == 0)
                .count();
            let drawn_ink = frame
                .pixels
                .iter()
                .filter(|p| p[3] > 0 && brightness(**p) < 60.0)
                .count();
            let center = frame.pixel(SIZE / 2, SIZE / 2).expect("centre pixel");
            assert!(
                brightness(center) > 200.0,
                "the centre faces the camera, got {center:?}"
            );
            let error = (drawn_ink as f32 - predicted_ink as f32).abs() / predicted_ink as f32;
            assert!(
                error < 0.15,
                "threshold {threshold}: {drawn_ink} ink pixels drawn, mirror predicts {predicted_ink}"
            );
            // The ink is at the rim: every ink pixel is nearer the edge than the centre.
            let radius_px = predictions.iter().flatten().count() as f32 / std::f32::consts::PI;
            let radius_px = radius_px.sqrt();
            for (index, pixel) in frame.pixels.iter().enumerate() {
                if pixel[3] > 0 && brightness(*pixel) < 60.0 {
                    let x = (index as u32 % SIZE) as f32 + 0.5 - SIZE as f32 / 2.0;
                    let y = (index as u32 / SIZE) as f32 + 0.5 - SIZE as f32 / 2.0;
                    let r = (x * x + y * y).sqrt();
                    assert!(
                        r > radius_px * 0.4,
                        "ink at radius {r:.1} px of {radius_px:.1} is not a silhouette"
                    );
                }
            }
            drawn_ink
        });
        if let Some(rim) = rim {
            rims.push(rim);
        }
    }
    if let [narrow, wide] = rims[..] {
        assert!(
            wide as f32 > narrow as f32 * 1.5,
            "a wider ink band in the volume should widen the silhouette: {narrow} -> {wide}"
        );
    }
}

#[test]
fn highlight_axis_follows_the_mirror_direction() {
    with_renderer("highlight_axis_follows_the_mirror_direction", |renderer| {
        let world = renderer.world_mut();
        let tones = volume([1, 6, 1], |_, y, _| PALETTE[y as usize + 1]);
        let mut material = XToonMaterial::new(add_image(world, tones.clone()));
        material.y_axis = YAxis::Highlight;
        material.y_remap = AxisRemap {
            exponent: 8.0,
            ..AxisRemap::IDENTITY
        };
        material.z_axis = ZAxis::Constant(0.0);
        let (frame, objects, view) = render_lit_sphere(renderer, material, &tones, "highlight");
        assert_lit_as_predicted(
            "highlight",
            &frame,
            &view,
            &objects,
            &[KEY_LIGHT],
            Demand::LIT_BANDS,
        );
        let hot = frame
            .pixels
            .iter()
            .filter(|p| colors_close(**p, PALETTE[6], 3))
            .count();
        assert!(
            hot > 4,
            "the brightest highlight band should appear ({hot} pixels)"
        );
    });
}

#[test]
fn screen_tone_dots_repeat_at_the_tile_size_and_stay_on_screen() {
    for tile_px in [8.0f32, 16.0] {
        with_renderer("screen_tone", move |renderer| {
            let world = renderer.world_mut();
            let wall = RayPlane {
                center: Vec3::ZERO,
                normal: Vec3::Z,
                half_size: Vec2::splat(6.0),
            };
            // Dots in the lit slice, solid grey in the unlit one.
            let tones = volume([8, 8, 2], |x, y, z| {
                let dx = x as f32 - 3.5;
                let dy = y as f32 - 3.5;
                if z == 0 {
                    [90, 90, 90, 255]
                } else if dx * dx + dy * dy < 6.5 {
                    [10, 10, 10, 255]
                } else {
                    [245, 245, 245, 255]
                }
            });
            let material = XToonMaterial::screen_tone(add_image(world, tones.clone()), tile_px);
            let objects = [Object::new(Shape::Plane(wall), &material, &tones)];
            spawn_toon(world, wall.mesh(), material, wall.transform());
            let light = Vec3::new(0.0, 0.0, -1.0);
            spawn_directional(world, light, false);
            let view = View::perspective(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, SIZE);
            let target = renderer.add_render_target(SIZE, SIZE);
            let camera = view.spawn(renderer.world_mut(), &target);
            let frame = renderer.capture(&target).expect("render");
            maybe_save(&frame, &format!("screen_tone_{tile_px}"));

            assert_lit_as_predicted(
                "screen tone",
                &frame,
                &view,
                &objects,
                &[light],
                Demand {
                    margin: 0.01,
                    min_n_dot_v: 0.0,
                    min_compared: (SIZE * SIZE) as usize / 2,
                    min_ratio: 0.99,
                },
            );
            let period = tile_px as u32;
            let shift_matches = |dx: u32, dy: u32| {
                let mut same = 0;
                let mut total = 0;
                for y in 0..SIZE - dy {
                    for x in 0..SIZE - dx {
                        let (Some(a), Some(b)) = (frame.pixel(x, y), frame.pixel(x + dx, y + dy))
                        else {
                            continue;
                        };
                        total += 1;
                        if colors_close(a, b, 3) {
                            same += 1;
                        }
                    }
                }
                same as f32 / total as f32
            };
            assert!(
                shift_matches(period, 0) > 0.99,
                "pattern does not repeat after {period} px in x"
            );
            assert!(
                shift_matches(0, period) > 0.99,
                "pattern does not repeat after {period} px in y"
            );
            assert!(
                shift_matches(period / 2, 0) < 0.9,
                "pattern also repeats after half a tile; it is not a dot pattern"
            );
            let dark = frame
                .pixels
                .iter()
                .filter(|p| brightness(**p) < 40.0)
                .count() as f32;
            let share = dark / (SIZE * SIZE) as f32;
            assert!(
                share > 0.05 && share < 0.6,
                "dot coverage {share:.2} is implausible"
            );

            // Move the camera sideways: the dots stay where they are on screen.
            let moved = View {
                position: view.position + Vec3::new(0.37, 0.23, 0.0),
                target: view.target + Vec3::new(0.37, 0.23, 0.0),
                ..view
            };
            renderer
                .world_mut()
                .entity_mut(camera)
                .insert(moved.transform());
            let moved_frame = renderer
                .capture(&target)
                .expect("render after camera motion");
            let same = frame
                .pixels
                .iter()
                .zip(&moved_frame.pixels)
                .filter(|(a, b)| colors_close(**a, **b, 3))
                .count() as f32;
            assert!(
                same / (SIZE * SIZE) as f32 > 0.99,
                "screen tone moved with the camera ({same} of {} pixels unchanged)",
                SIZE * SIZE
            );
        });
    }
}

/// Alpha is the z coordinate; rgb stays white.
fn alpha_ramp_volume() -> Image {
    volume([1, 1, 32], |_, _, z| [255, 255, 255, (z * 255 / 31) as u8])
}

/// Depth range of the out-focus tests.
const OUT_FOCUS_DEPTHS: DepthRange = DepthRange {
    near: 1.0,
    far: 10.0,
};

/// Draws each shape with an out-focusing material over [`alpha_ramp_volume`] under the key
/// light and renders `view`; returns the frame, the mirror's objects and its prediction of
/// every pixel.
fn render_out_focus<const N: usize>(
    renderer: &mut HeadlessRenderer,
    view: &View,
    shapes: [Shape; N],
    name: &str,
) -> (CapturedFrame, Vec<Object>, Vec<Option<Prediction>>) {
    let world = renderer.world_mut();
    let tones = alpha_ramp_volume();
    let volume_handle = add_image(world, tones.clone());
    let mut objects = Vec::new();
    for shape in shapes {
        let material = XToonMaterial::out_focusing(volume_handle.clone(), OUT_FOCUS_DEPTHS);
        objects.push(Object::new(shape, &material, &tones));
        let (mesh, transform) = match shape {
            Shape::Sphere(sphere) => (sphere.mesh(), sphere.transform()),
            Shape::Plane(plane) => (plane.mesh(), plane.transform()),
        };
        spawn_toon(world, mesh, material, transform);
    }
    spawn_directional(world, KEY_LIGHT, false);
    let target = renderer.add_render_target(view.width, view.height);
    view.spawn(renderer.world_mut(), &target);
    let frame = renderer.capture(&target).expect("render");
    maybe_save(&frame, name);
    let predictions = predict(
        view,
        &objects,
        &|_| vec![directional_sample(KEY_LIGHT, 1.0)],
        0.01,
    );
    (frame, objects, predictions)
}

#[test]
fn out_focus_alpha_rises_with_distance() {
    with_renderer("out_focus_alpha_rises_with_distance", |renderer| {
        // Cards tilted to n·v = 0.15 under an orthographic camera, so each has
        // one n·v and one depth: D = 0.4, 0.6, 0.85.
        let view = View {
            position: Vec3::new(0.0, 0.0, 12.0),
            target: Vec3::new(0.0, 0.0, 0.0),
            lens: Lens::Orthographic { height: 2.0 },
            width: 192,
            height: 96,
        };
        let n_dot_v: f32 = 0.15;
        let normal = Vec3::new(0.0, (1.0 - n_dot_v * n_dot_v).sqrt(), n_dot_v);
        let cards =
            [(-1.35, 4.0), (0.0, 6.0), (1.35, 8.5)].map(|(x, depth): (f32, f32)| RayPlane {
                center: Vec3::new(x, 0.0, 12.0 - depth),
                normal,
                // Long along the tilt, so the foreshortened card is still tall on screen.
                half_size: Vec2::new(0.6, 2.0),
            });
        let (frame, objects, predictions) =
            render_out_focus(renderer, &view, cards.map(Shape::Plane), "out_focus_cards");
        assert_matches(
            "out-focus card alpha",
            compare(&frame, &predictions, None, 0.0, 3, true),
            1500,
            0.99,
        );
        let mut alpha = Vec::new();
        for object in 0..objects.len() {
            let drawn: Vec<f32> = predictions
                .iter()
                .enumerate()
                .filter(|(_, p)| p.is_some_and(|p| p.object == object))
                .map(|(index, _)| frame.pixels[index][3] as f32 / 255.0)
                .collect();
            assert!(drawn.len() > 300, "card {object} barely drawn");
            alpha.push(drawn.iter().sum::<f32>() / drawn.len() as f32);
        }
        assert!(
            alpha[0] + 0.05 < alpha[1] && alpha[1] + 0.05 < alpha[2],
            "alpha at the same n·v should rise with distance: {alpha:?}"
        );
        assert!(
            alpha[0] < 0.9,
            "the nearest card should be see-through: {alpha:?}"
        );
    });
}

#[test]
fn out_focus_spheres_blend_like_the_mirror() {
    with_renderer("out_focus_spheres_blend_like_the_mirror", |renderer| {
        let view = View::perspective(Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0), 192);
        let spheres = [(-0.22, 0.2, 3.0), (0.2, 0.2, 5.0), (0.0, -0.22, 8.0)].map(
            |(x, y, depth): (f32, f32, f32)| RaySphere {
                center: Vec3::new(x * depth, y * depth, -depth),
                radius: 0.17 * depth,
            },
        );
        let (frame, objects, predictions) = render_out_focus(
            renderer,
            &view,
            spheres.map(Shape::Sphere),
            "out_focus_spheres",
        );
        assert_matches(
            "out-focus sphere alpha",
            compare(&frame, &predictions, None, 0.0, 6, true),
            3000,
            0.97,
        );
        for object in 0..objects.len() {
            let alphas: Vec<(f32, u8)> = predictions
                .iter()
                .enumerate()
                .filter_map(|(index, p)| {
                    p.filter(|p| p.object == object)
                        .map(|p| (p.expected.n_dot_v, frame.pixels[index][3]))
                })
                .collect();
            assert!(
                alphas
                    .iter()
                    .filter(|(n, _)| *n > 0.6)
                    .all(|(_, a)| *a >= 250),
                "sphere {object}: interior not opaque"
            );
            assert!(
                alphas.iter().any(|(_, a)| *a < 240),
                "sphere {object}: no see-through silhouette"
            );
        }
    });
}

/// Two cards in one mesh facing the camera, the near one listed first in the index buffer
/// (so drawn first). Each at depth `depths[i]`, centred on the view axis; the far card is
/// larger, so its rim shows around the near one.
fn stacked_cards(camera_z: f32, depths: [f32; 2], half_sizes: [f32; 2]) -> Mesh {
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for (depth, half) in depths.into_iter().zip(half_sizes) {
        let z = camera_z - depth;
        let base = positions.len() as u32;
        positions.extend([
            [-half, -half, z],
            [half, -half, z],
            [half, half, z],
            [-half, half, z],
        ]);
        indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
    Mesh::new(
        bevy::mesh::PrimitiveTopology::TriangleList,
        bevy::asset::RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, normals)
    .with_inserted_indices(bevy::mesh::Indices::U32(indices))
}

#[test]
fn out_focus_mesh_hides_its_own_far_parts() {
    // Red near, blue far (y = depth), opaque: wherever the cards overlap the near card's
    // red must win, although the far card is drawn after it. Bevy's transparent pass does
    // not write depth, so this needs `blend_depth_write`; with it off the far card wins.
    let red = [230, 40, 40, 255];
    let blue = [40, 70, 230, 255];
    for depth_write in [true, false] {
        let name = format!("out_focus_self_occlusion_{depth_write}");
        let center = with_renderer(&name.clone(), move |renderer| {
            let world = renderer.world_mut();
            let tones = volume([1, 2, 1], |_, y, _| if y == 0 { red } else { blue });
            let volume_handle = add_image(world, tones);
            let mut material = XToonMaterial::out_focusing(volume_handle, OUT_FOCUS_DEPTHS);
            material.blend_depth_write = depth_write;
            let camera_z = 12.0;
            spawn_toon(
                world,
                stacked_cards(camera_z, [3.0, 8.0], [0.5, 0.9]),
                material,
                Transform::IDENTITY,
            );
            spawn_directional(world, KEY_LIGHT, false);
            let view = View {
                position: Vec3::new(0.0, 0.0, camera_z),
                target: Vec3::ZERO,
                lens: Lens::Orthographic { height: 2.0 },
                width: SIZE,
                height: SIZE,
            };
            let target = renderer.add_render_target(view.width, view.height);
            view.spawn(renderer.world_mut(), &target);
            let frame = renderer.capture(&target).expect("render");
            maybe_save(&frame, &name);
            let pixel = |x: u32, y: u32| frame.pixels[(y * frame.width + x) as usize];
            // The centre (both cards) and a point on the far card's rim only.
            (
                pixel(SIZE / 2, SIZE / 2),
                pixel(SIZE / 2, SIZE / 2 + SIZE * 7 / 20),
            )
        });
        let Some((center, rim)) = center else {
            return;
        };
        // Hue alone: lighting scales both colours.
        let reddish = |p: [u8; 4]| p[0] > 2 * p[2].max(1);
        let bluish = |p: [u8; 4]| p[2] > 2 * p[0].max(1);
        assert!(bluish(rim), "the far card's rim should show: {rim:?}");
        if depth_write {
            assert!(
                reddish(center),
                "the near card should hide the far one: {center:?}"
            );
        } else {
            assert!(
                bluish(center),
                "without depth writes the later far card wins: {center:?}"
            );
        }
    }
}
