//! XToonMaterial alongside Bevy's rendering features: shadows (cast and
//! received), MSAA, HDR with tonemapping (post-process and in-shader), the
//! depth and normal prepasses, and orthographic cameras.

mod render;

use bevy::{
    camera::Hdr,
    core_pipeline::{
        prepass::{DepthPrepass, NormalPrepass},
        tonemapping::Tonemapping,
    },
    prelude::*,
    render::view::Msaa,
};
use bevy_xtoon::material::{XToonMaterial, ZAxis};
use render::*;
use xtoon_dev::render_capture::CapturedFrame;

const SIZE: u32 = 96;

/// Straight down, so the sphere's shadow is a disc under it.
const SUN: Vec3 = Vec3::new(0.0, -1.0, 0.0);

fn ball() -> RaySphere {
    RaySphere {
        center: Vec3::new(0.0, 1.5, 0.0),
        radius: 0.6,
    }
}

fn floor() -> RayPlane {
    RayPlane::floor(0.0, 4.0)
}

fn high_view() -> View {
    View::perspective(Vec3::new(0.0, 6.0, 6.0), Vec3::ZERO, SIZE)
}

fn four_bands() -> Image {
    volume([4, 1, 1], |x, _, _| PALETTE[x as usize + 1])
}

fn toon(world: &mut World, tones: &Image) -> XToonMaterial {
    let mut material = XToonMaterial::new(add_image(world, tones.clone()));
    material.z_axis = ZAxis::Constant(0.0);
    material
}

/// Floor pixels well inside the shadow disc and well outside it.
fn floor_regions(
    predictions: &[Option<Prediction>],
    floor_index: usize,
) -> (Vec<usize>, Vec<usize>) {
    let ball = ball();
    let mut shadowed = Vec::new();
    let mut lit = Vec::new();
    for (index, prediction) in predictions.iter().enumerate() {
        let Some(prediction) = prediction else {
            continue;
        };
        if prediction.object != floor_index {
            continue;
        }
        let r = Vec2::new(prediction.hit.point.x, prediction.hit.point.z).length();
        if r < ball.radius * 0.7 {
            shadowed.push(index);
        } else if r > ball.radius * 1.4 && r < 2.5 {
            lit.push(index);
        }
    }
    (shadowed, lit)
}

fn mean_brightness(frame: &CapturedFrame, pixels: &[usize]) -> f32 {
    pixels
        .iter()
        .map(|i| brightness(frame.pixels[*i]))
        .sum::<f32>()
        / pixels.len().max(1) as f32
}

/// Shadow of the ball on a floor point lit by `SUN`: 0 inside the disc.
fn sun_at(hit: &Hit) -> Vec<bevy_xtoon::material::cpu_mirror::LightSample> {
    let blocked = ball()
        .intersect(hit.point + hit.normal * 1e-3, -SUN)
        .is_some();
    vec![directional_sample(SUN, if blocked { 0.0 } else { 1.0 })]
}

#[test]
fn toon_floor_receives_the_toon_ball_shadow() {
    with_renderer("toon_floor_receives_the_toon_ball_shadow", |renderer| {
        let (frame, predictions) = render_with(renderer, "toon_shadow", false, |_| {});
        let (shadowed, lit) = floor_regions(&predictions, 1);
        assert!(
            shadowed.len() > 40 && lit.len() > 200,
            "shadow {} lit {}",
            shadowed.len(),
            lit.len()
        );
        let in_shadow = shadowed
            .iter()
            .filter(|i| colors_close(frame.pixels[**i], PALETTE[1], 3))
            .count();
        assert!(
            in_shadow as f32 > shadowed.len() as f32 * 0.95,
            "{in_shadow} of {} shadowed floor pixels show the unlit band",
            shadowed.len()
        );
        let lit_ok = lit
            .iter()
            .filter(|i| colors_close(frame.pixels[**i], PALETTE[4], 3))
            .count();
        assert!(
            lit_ok as f32 > lit.len() as f32 * 0.95,
            "{lit_ok} of {} sunlit floor pixels show the lit band",
            lit.len()
        );
        // The ball's sunlit top is lit; nothing is shadowed on it.
        assert_matches(
            "ball under the sun",
            compare(&frame, &predictions, Some(0), 0.2, 3, false),
            150,
            0.95,
        );
    });
}

#[test]
fn toon_ball_casts_a_shadow_on_a_standard_floor() {
    with_renderer("toon_ball_casts_a_shadow_on_a_standard_floor", |renderer| {
        let world = renderer.world_mut();
        let tones = four_bands();
        let ball_material = toon(world, &tones);
        let objects = [
            Object::new(Shape::Sphere(ball()), &ball_material, &tones),
            Object::new(Shape::Plane(floor()), &ball_material, &tones),
        ];
        spawn_toon(world, ball().mesh(), ball_material, ball().transform());
        let floor_mesh = world.resource_mut::<Assets<Mesh>>().add(floor().mesh());
        let floor_material = world
            .resource_mut::<Assets<StandardMaterial>>()
            .add(StandardMaterial::from_color(Color::WHITE));
        world.spawn((
            Mesh3d(floor_mesh),
            MeshMaterial3d(floor_material),
            floor().transform(),
        ));
        spawn_directional(world, SUN, true);
        let view = high_view();
        let target = renderer.add_render_target(SIZE, SIZE);
        view.spawn(renderer.world_mut(), &target);
        let frame = renderer.capture(&target).expect("render");
        maybe_save(&frame, "standard_floor_shadow");

        let predictions = predict(&view, &objects, &sun_at, 0.02);
        let (shadowed, lit) = floor_regions(&predictions, 1);
        let dark = mean_brightness(&frame, &shadowed);
        let bright = mean_brightness(&frame, &lit);
        assert!(
            bright > dark + 60.0,
            "the toon ball should shadow the floor: shadow {dark:.1}, sunlit {bright:.1}"
        );
    });
}

/// Renders the ball-and-floor scene with the given camera extras; `tonemap` runs the
/// camera's tonemapper in the toon materials ([`XToonMaterial::tonemap`]).
fn render_with(
    renderer: &mut xtoon_dev::render_capture::HeadlessRenderer,
    name: &str,
    tonemap: bool,
    configure: impl FnOnce(&mut EntityWorldMut),
) -> (CapturedFrame, Vec<Option<Prediction>>) {
    let world = renderer.world_mut();
    let tones = four_bands();
    let ball_material = XToonMaterial {
        tonemap,
        ..toon(world, &tones)
    };
    let floor_material = XToonMaterial {
        tonemap,
        ..toon(world, &tones)
    };
    let objects = [
        Object::new(Shape::Sphere(ball()), &ball_material, &tones),
        Object::new(Shape::Plane(floor()), &floor_material, &tones),
    ];
    spawn_toon(world, ball().mesh(), ball_material, ball().transform());
    spawn_toon(world, floor().mesh(), floor_material, floor().transform());
    spawn_directional(world, SUN, true);
    let view = high_view();
    let target = renderer.add_render_target(SIZE, SIZE);
    let camera = view.spawn(renderer.world_mut(), &target);
    configure(&mut renderer.world_mut().entity_mut(camera));
    let frame = renderer.capture(&target).expect(name);
    maybe_save(&frame, name);
    (frame, predict(&view, &objects, &sun_at, 0.02))
}

#[test]
fn msaa_hdr_tonemapping_and_prepasses_keep_the_tones() {
    with_renderer(
        "msaa_hdr_tonemapping_and_prepasses_keep_the_tones",
        |renderer| {
            let (hdr, predictions) = render_with(renderer, "hdr_msaa_prepass", true, |camera| {
                camera.insert((
                    Hdr,
                    Msaa::Sample4,
                    Tonemapping::TonyMcMapface,
                    DepthPrepass,
                    NormalPrepass,
                ));
            });
            for entity in renderer
                .world_mut()
                .query_filtered::<Entity, Or<(With<Mesh3d>, With<Camera>, With<DirectionalLight>)>>(
                )
                .iter(renderer.world_mut())
                .collect::<Vec<_>>()
            {
                renderer.world_mut().despawn(entity);
            }
            let despawn_scene = |renderer: &mut xtoon_dev::render_capture::HeadlessRenderer| {
                for entity in renderer
                    .world_mut()
                    .query_filtered::<Entity, Or<(With<Mesh3d>, With<Camera>, With<DirectionalLight>)>>()
                    .iter(renderer.world_mut())
                    .collect::<Vec<_>>()
                {
                    renderer.world_mut().despawn(entity);
                }
            };
            let (ldr, _) =
                render_with(renderer, "ldr_msaa_in_shader_tonemapping", true, |camera| {
                    camera.insert((Msaa::Sample4, Tonemapping::TonyMcMapface, DepthPrepass));
                });
            despawn_scene(renderer);
            // The default: under a tonemapping LDR camera the painted tones come out as
            // painted, exactly what the mirror predicts without tonemapping.
            let (painted, _) = render_with(renderer, "ldr_default_painted", false, |camera| {
                camera.insert(Tonemapping::TonyMcMapface);
            });
            assert_matches(
                "default camera, tonemap off",
                compare(&painted, &predictions, None, 0.3, 3, false),
                500,
                0.97,
            );

            for (name, frame) in [("hdr", &hdr), ("ldr", &ldr)] {
                // Tonemapping changes the colours but keeps the four bands apart,
                // and the floor still shows the ball's shadow.
                let interior: Vec<[u8; 4]> = predictions
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| {
                        p.is_some_and(|p| {
                            p.object == 0 && !p.expected.ambiguous && p.expected.n_dot_v > 0.3
                        })
                    })
                    .map(|(index, _)| frame.pixels[index])
                    .collect();
                let tones = distinct_colors(&interior, 4, 10);
                assert!(
                    (2..=4).contains(&tones.len()),
                    "{name}: ball interior shows {} tones: {tones:?}",
                    tones.len()
                );
                let (shadowed, lit) = floor_regions(&predictions, 1);
                let dark = mean_brightness(frame, &shadowed);
                let bright = mean_brightness(frame, &lit);
                assert!(
                    bright > dark + 60.0,
                    "{name}: shadow {dark:.1} vs sunlit {bright:.1}"
                );
            }
            // Post-process (HDR) and in-shader (LDR) tonemapping agree on the interior.
            let mut compared = 0;
            let mut close = 0;
            for (index, prediction) in predictions.iter().enumerate() {
                if prediction.is_some_and(|p| !p.expected.ambiguous && p.expected.n_dot_v > 0.3) {
                    compared += 1;
                    if colors_close(hdr.pixels[index], ldr.pixels[index], 12) {
                        close += 1;
                    }
                }
            }
            assert!(
                close as f32 > compared as f32 * 0.9,
                "HDR and in-shader tonemapping disagree: {close} of {compared} pixels close"
            );
        },
    );
}

#[test]
fn orthographic_camera_with_and_without_msaa_matches_the_mirror() {
    for msaa in [Msaa::Off, Msaa::Sample4] {
        with_renderer("orthographic camera", move |renderer| {
            let world = renderer.world_mut();
            let tones = four_bands();
            let material = toon(world, &tones);
            let sphere = RaySphere {
                center: Vec3::ZERO,
                radius: 1.0,
            };
            let objects = [Object::new(Shape::Sphere(sphere), &material, &tones)];
            spawn_toon(world, sphere.mesh(), material, sphere.transform());
            let light = Vec3::new(-0.8, -0.5, -0.6);
            spawn_directional(world, light, false);
            let view = View {
                position: Vec3::new(1.0, 2.0, 6.0),
                target: Vec3::ZERO,
                lens: Lens::Orthographic { height: 2.6 },
                width: SIZE,
                height: SIZE,
            };
            let target = renderer.add_render_target(SIZE, SIZE);
            let camera = view.spawn(renderer.world_mut(), &target);
            renderer
                .world_mut()
                .entity_mut(camera)
                .insert((msaa, DepthPrepass));
            let frame = renderer.capture(&target).expect("render");
            maybe_save(&frame, &format!("ortho_{msaa:?}"));
            let predictions = predict(
                &view,
                &objects,
                &|_| vec![directional_sample(light, 1.0)],
                0.03,
            );
            assert_matches(
                &format!("orthographic, {msaa:?}"),
                compare(&frame, &predictions, None, 0.2, 3, false),
                2000,
                0.96,
            );
        });
    }
}
