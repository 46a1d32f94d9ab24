//! Styled meshes keep their asset's look (issue #11), rendered on the GPU (lavapipe where
//! there is none) and compared with what the inputs predict: textures, several materials,
//! vertex colours, flat shading, normal maps, emissive, light colour, ambient light and fog.
//! Skips with a note without an adapter, unless `XTOON_REQUIRE_GPU=1`.

use std::time::{Duration, Instant};

use bevy::asset::RenderAssetUsages;
use bevy::camera::ScalingMode;
use bevy::image::{ImageSampler, ImageSamplerDescriptor};
use bevy::light::light_consts::lux;
use bevy::pbr::{DistanceFog, FogFalloff};
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::style::{AppliedStyle, PlainToon, StyleRegistry, ToneVolumeLibrary};
use xtoon_dev::render_capture::{CapturedFrame, HeadlessRenderer};

const SIZE: u32 = 96;

fn renderer(test: &str) -> Option<HeadlessRenderer> {
    HeadlessRenderer::for_test(test, |app| {
        app.add_plugins(XToonPlugin::default());
    })
}

/// A 2D texture of `width` × `height` texels, nearest-sampled so each texel is a block.
fn texture(width: u32, height: u32, texels: &[[u8; 4]], format: TextureFormat) -> Image {
    let mut image = Image::new(
        Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        texels.concat(),
        format,
        RenderAssetUsages::default(),
    );
    image.sampler = ImageSampler::Descriptor(ImageSamplerDescriptor::nearest());
    image
}

/// A toon ramp of `bands` along n·l, constant along the other axes.
fn ramp(bands: &[[u8; 4]]) -> Image {
    let width = bands.len() as u32;
    let mut texels = Vec::new();
    for _ in 0..4 {
        texels.extend_from_slice(bands);
    }
    let mut image = Image::new(
        Extent3d {
            width,
            height: 2,
            depth_or_array_layers: 2,
        },
        TextureDimension::D3,
        texels.concat(),
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    );
    image.sampler = ImageSampler::Descriptor(ImageSamplerDescriptor::nearest());
    image
}

/// An orthographic camera at `eye` looking at the origin, `height` world units tall, with
/// no ambient light unless asked: pixels hold the material's output.
fn spawn_camera(renderer: &mut HeadlessRenderer, target: &Handle<Image>, eye: Vec3) -> Entity {
    renderer
        .world_mut()
        .spawn((
            HeadlessRenderer::plain_camera(target),
            Projection::Orthographic(OrthographicProjection {
                scaling_mode: ScalingMode::FixedVertical {
                    viewport_height: 2.4,
                },
                ..OrthographicProjection::default_3d()
            }),
            Transform::from_translation(eye).looking_at(Vec3::ZERO, Vec3::Y),
        ))
        .id()
}

fn spawn_sun(renderer: &mut HeadlessRenderer, towards_light: Vec3, color: Color) -> Entity {
    renderer
        .world_mut()
        .spawn((
            DirectionalLight {
                illuminance: lux::AMBIENT_DAYLIGHT,
                color,
                ..default()
            },
            Transform::default().looking_to(-towards_light, Vec3::Y),
        ))
        .id()
}

/// Renders until the tone volumes are built and every styled mesh has its material, then
/// a few frames more (textures upload a frame late), and captures.
fn settle_and_capture(renderer: &mut HeadlessRenderer, target: &Handle<Image>) -> CapturedFrame {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        renderer.update();
        if !renderer
            .world_mut()
            .resource::<ToneVolumeLibrary>()
            .is_building()
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    for _ in 0..3 {
        renderer.update();
    }
    renderer.capture(target).expect("rendered")
}

fn add<A: Asset>(renderer: &mut HeadlessRenderer, asset: A) -> Handle<A> {
    renderer.world_mut().resource_mut::<Assets<A>>().add(asset)
}

fn quad(half: f32) -> Mesh {
    Rectangle::new(2.0 * half, 2.0 * half).mesh().build()
}

fn linear_to_srgb_u8(linear: f32) -> u8 {
    (Color::linear_rgb(linear, 0.0, 0.0).to_srgba().red * 255.0).round() as u8
}

fn close(a: [u8; 4], b: [u8; 3], tolerance: u8) -> bool {
    (0..3).all(|i| a[i].abs_diff(b[i]) <= tolerance)
}

/// Pixels of `frame` in the box `[x0, x1) × [y0, y1)` given as fractions of the size.
fn region(frame: &CapturedFrame, x: (f32, f32), y: (f32, f32)) -> Vec<[u8; 4]> {
    let (w, h) = (frame.width as f32, frame.height as f32);
    let mut out = Vec::new();
    for py in (y.0 * h) as u32..(y.1 * h) as u32 {
        for px in (x.0 * w) as u32..(x.1 * w) as u32 {
            out.push(frame.pixel(px, py).expect("inside"));
        }
    }
    out
}

/// Of the pixels that are drawn and not dark (tone ink), the share whose channel `hue` (0
/// red, 1 green, 2 blue) exceeds the other two by `margin` levels; and how many counted.
fn hue_share(pixels: &[[u8; 4]], hue: usize, margin: i32) -> (f32, usize) {
    let counted: Vec<&[u8; 4]> = pixels
        .iter()
        .filter(|p| p[3] > 0 && *p[..3].iter().max().expect("rgb") > 60)
        .collect();
    let matching = counted
        .iter()
        .filter(|p| {
            (0..3)
                .filter(|c| *c != hue)
                .all(|c| p[hue] as i32 > p[c] as i32 + margin)
        })
        .count();
    (matching as f32 / counted.len().max(1) as f32, counted.len())
}

#[test]
fn every_style_keeps_the_texture_hue() {
    let Some(mut renderer) = renderer("every_style_keeps_the_texture_hue") else {
        return;
    };
    let target = renderer.add_render_target(SIZE, SIZE);
    spawn_camera(&mut renderer, &target, Vec3::new(0.0, 0.0, 3.0));
    spawn_sun(&mut renderer, Vec3::Z, Color::WHITE);
    // Left half red, right half blue.
    let checker = texture(
        2,
        1,
        &[[230, 30, 30, 255], [30, 30, 230, 255]],
        TextureFormat::Rgba8UnormSrgb,
    );
    let checker = add(&mut renderer, checker);
    let mesh = add(&mut renderer, quad(1.0));
    let material = add(
        &mut renderer,
        StandardMaterial {
            base_color_texture: Some(checker),
            ..default()
        },
    );
    let entity = renderer
        .world_mut()
        .spawn((Mesh3d(mesh), MeshMaterial3d(material), Transform::default()))
        .id();

    let registry = StyleRegistry::builtin();
    let mut checked = 0;
    for preset in registry.presets() {
        // The debug view paints its quantity's spectrum, not the asset.
        if preset.style() == "GeometryDebugView" {
            continue;
        }
        {
            let mut commands = renderer.world_mut().commands();
            let mut styled = commands.entity(entity);
            registry.remove_all(&mut styled);
            preset.insert(&mut styled, None);
        }
        renderer.world_mut().flush();
        let frame = settle_and_capture(&mut renderer, &target);
        let applied = renderer
            .world_mut()
            .get::<AppliedStyle>(entity)
            .expect("styled")
            .style();
        assert_eq!(applied, preset.style());
        let (red, red_counted) = hue_share(&region(&frame, (0.15, 0.45), (0.2, 0.8)), 0, 40);
        let (blue, blue_counted) = hue_share(&region(&frame, (0.55, 0.85), (0.2, 0.8)), 2, 40);
        let name = preset.name();
        eprintln!("{name}: red {red:.3} of {red_counted}, blue {blue:.3} of {blue_counted}");
        assert!(
            red_counted > 200 && blue_counted > 200,
            "{name}: the lit quad shows ({red_counted}, {blue_counted} bright pixels)"
        );
        // Tolerance: at most 2% of bright pixels off-hue (tone edges blending with ink).
        assert!(
            red >= 0.98 && blue >= 0.98,
            "{name}: the texture's hue survives the style (red {red:.3}, blue {blue:.3})"
        );
        checked += 1;
    }
    assert!(checked >= 9, "every paper and X-Toon style was checked");
}

#[test]
fn materials_vertex_colours_and_flat_faces_survive() {
    let Some(mut renderer) = renderer("materials_vertex_colours_and_flat_faces_survive") else {
        return;
    };
    let target = renderer.add_render_target(SIZE * 2, SIZE);
    spawn_camera(&mut renderer, &target, Vec3::new(0.0, 0.0, 3.0));
    spawn_sun(&mut renderer, Vec3::Z, Color::WHITE);
    let white_volume = add(&mut renderer, ramp(&[[255, 255, 255, 255]]));

    // One styled root, three parts as a glTF model has them: two materials of their own
    // colour and one white material tinted blue by vertex colours.
    let root = renderer
        .world_mut()
        .spawn((
            Transform::default(),
            Visibility::default(),
            PlainToon {
                tone_volume: Some(white_volume),
                ..default()
            },
        ))
        .id();
    let red = add(
        &mut renderer,
        StandardMaterial::from_color(Color::srgb_u8(220, 40, 40)),
    );
    let green = add(
        &mut renderer,
        StandardMaterial::from_color(Color::srgb_u8(40, 200, 40)),
    );
    let white = add(&mut renderer, StandardMaterial::from_color(Color::WHITE));
    let plain = add(&mut renderer, quad(0.45));
    let coloured = quad(0.45);
    let vertex_count = coloured.count_vertices();
    let coloured = add(
        &mut renderer,
        coloured.with_inserted_attribute(
            Mesh::ATTRIBUTE_COLOR,
            vec![[0.1f32, 0.2, 0.9, 1.0]; vertex_count],
        ),
    );
    for (x, mesh, material) in [
        (-1.2, plain.clone(), red),
        (0.0, plain.clone(), green),
        (1.2, coloured, white),
    ] {
        let part = renderer
            .world_mut()
            .spawn((
                Mesh3d(mesh),
                MeshMaterial3d(material),
                Transform::from_xyz(x, 0.0, 0.0),
            ))
            .id();
        renderer.world_mut().entity_mut(root).add_child(part);
    }
    let frame = settle_and_capture(&mut renderer, &target);
    // The frame is 2.4 units tall and 4.8 wide: each part spans 0.9 units around its x.
    let part_region = |x: f32| ((x + 2.4 - 0.3) / 4.8, (x + 2.4 + 0.3) / 4.8);
    let expectations = [
        (-1.2, [220, 40, 40]),
        (0.0, [40, 200, 40]),
        (
            1.2,
            [
                linear_to_srgb_u8(0.1),
                linear_to_srgb_u8(0.2),
                linear_to_srgb_u8(0.9),
            ],
        ),
    ];
    for (x, expected) in expectations {
        let pixels = region(&frame, part_region(x), (0.35, 0.65));
        let matching = pixels.iter().filter(|p| close(**p, expected, 3)).count();
        assert_eq!(
            matching,
            pixels.len(),
            "the part at x = {x} keeps its colour {expected:?} under a white tone (got e.g. {:?})",
            pixels[0]
        );
    }

    // Flat-shaded cube (split normals, as low-poly game assets ship): each visible face
    // takes one band, chosen by its own normal, so the faces stay apart.
    for part in renderer
        .world_mut()
        .entity(root)
        .get::<Children>()
        .expect("parts")
        .to_vec()
    {
        renderer.world_mut().entity_mut(part).despawn();
    }
    let bands = ramp(&[
        [20, 20, 20, 255],
        [90, 90, 90, 255],
        [160, 160, 160, 255],
        [250, 250, 250, 255],
    ]);
    let bands = add(&mut renderer, bands);
    renderer.world_mut().entity_mut(root).insert(PlainToon {
        tone_volume: Some(bands),
        ..default()
    });
    let cube = add(&mut renderer, Cuboid::from_length(1.2).mesh().build());
    let white = add(&mut renderer, StandardMaterial::from_color(Color::WHITE));
    let part = renderer
        .world_mut()
        .spawn((Mesh3d(cube), MeshMaterial3d(white), Transform::default()))
        .id();
    renderer.world_mut().entity_mut(root).add_child(part);
    // Seen along (1, 1, 1)·(−1): +x, +y and +z faces visible; light mostly from +x.
    let camera = renderer
        .world_mut()
        .query_filtered::<Entity, With<Camera3d>>()
        .single(renderer.world_mut())
        .expect("one camera");
    renderer
        .world_mut()
        .entity_mut(camera)
        .insert(Transform::from_xyz(3.0, 3.0, 3.0).looking_at(Vec3::ZERO, Vec3::Y));
    let sun = renderer
        .world_mut()
        .query_filtered::<Entity, With<DirectionalLight>>()
        .single(renderer.world_mut())
        .expect("one light");
    // n·l: +x 0.77, +y 0.55, +z 0.32: bands 3, 2 and 1, each well inside its band.
    let towards_light = Vec3::new(0.85, 0.6, 0.35).normalize();
    renderer
        .world_mut()
        .entity_mut(sun)
        .insert(Transform::default().looking_to(-towards_light, Vec3::Y));
    let frame = settle_and_capture(&mut renderer, &target);
    let band_of = |n_dot_l: f32| ((n_dot_l * 4.0) as usize).min(3);
    let colours = [20u8, 90, 160, 250];
    // Face centres projected: the view's right is (1, 0, -1)/√2, up (-1, 2, -1)/√6.
    let right = Vec3::new(1.0, 0.0, -1.0).normalize();
    let up = Vec3::new(-1.0, 2.0, -1.0).normalize();
    // Each face's centre and four points three quarters of the way to its corners: with
    // the asset's split normals all five take the face's band; re-smoothed normals would
    // tilt towards the corners there and change band.
    let face_points = |normal: Vec3| -> Vec<(u32, u32)> {
        let (u, v) = normal.any_orthonormal_pair();
        let centre = normal * 0.6;
        [Vec3::ZERO, u + v, u - v, -u + v, -u - v]
            .into_iter()
            .map(|offset| {
                let point = centre + offset * 0.45;
                let px = frame.width as f32 / 2.0 + point.dot(right) / 2.4 * frame.height as f32;
                let py = frame.height as f32 / 2.0 - point.dot(up) / 2.4 * frame.height as f32;
                (px as u32, py as u32)
            })
            .collect()
    };
    let mut seen = Vec::new();
    for normal in [Vec3::X, Vec3::Y, Vec3::Z] {
        let expected = colours[band_of(normal.dot(towards_light))];
        for (px, py) in face_points(normal) {
            let pixel = frame.pixel(px, py).expect("inside");
            assert!(
                close(pixel, [expected; 3], 3),
                "face {normal} at ({px}, {py}): {pixel:?}, not band {expected} (its own normal's n·l {:.2})",
                normal.dot(towards_light)
            );
        }
        seen.push(expected);
    }
    seen.dedup();
    assert!(seen.len() >= 2, "the faces are told apart: {seen:?}");

    // The other styles whose coordinates read only the normal (under this orthographic
    // camera and directional light) paint each face in one colour too.
    let registry = StyleRegistry::builtin();
    for name in ["xtoon-backlight", "xtoon-highlight"] {
        {
            let mut commands = renderer.world_mut().commands();
            let mut styled = commands.entity(root);
            registry.remove_all(&mut styled);
            registry
                .preset(name)
                .expect("preset")
                .insert(&mut styled, None);
        }
        renderer.world_mut().flush();
        let frame = settle_and_capture(&mut renderer, &target);
        for normal in [Vec3::X, Vec3::Y, Vec3::Z] {
            let points = face_points(normal);
            let first = frame.pixel(points[0].0, points[0].1).expect("inside");
            assert!(first[3] > 0, "{name}: face {normal} drawn");
            for (px, py) in points {
                let pixel = frame.pixel(px, py).expect("inside");
                assert!(
                    close(pixel, [first[0], first[1], first[2]], 3),
                    "{name}: face {normal} is flat: {pixel:?} at ({px}, {py}), {first:?} at its centre"
                );
            }
        }
    }
}

/// One quad facing +z under `PlainToon` over `volume`, dressed in `material`.
fn spawn_styled_quad(
    renderer: &mut HeadlessRenderer,
    mesh: Mesh,
    material: StandardMaterial,
    volume: &Handle<Image>,
    at: Vec3,
) -> Entity {
    let mesh = add(renderer, mesh);
    let material = add(renderer, material);
    renderer
        .world_mut()
        .spawn((
            Mesh3d(mesh),
            MeshMaterial3d(material),
            Transform::from_translation(at),
            PlainToon {
                tone_volume: Some(volume.clone()),
                ..default()
            },
        ))
        .id()
}

fn despawn_styled_quads(renderer: &mut HeadlessRenderer) {
    let world = renderer.world_mut();
    let entities: Vec<Entity> = world
        .query_filtered::<Entity, With<PlainToon>>()
        .iter(world)
        .collect();
    for entity in entities {
        world.entity_mut(entity).despawn();
    }
}

fn centre(frame: &CapturedFrame, fx: f32, fy: f32) -> [u8; 4] {
    frame
        .pixel(
            (fx * frame.width as f32) as u32,
            (fy * frame.height as f32) as u32,
        )
        .expect("inside")
}

#[test]
fn normal_maps_and_emissive_shade_as_predicted() {
    let Some(mut renderer) = renderer("normal_maps_and_emissive_shade_as_predicted") else {
        return;
    };
    let target = renderer.add_render_target(SIZE * 2, SIZE);
    spawn_camera(&mut renderer, &target, Vec3::new(0.0, 0.0, 3.0));
    // Light 45° off the quads' normal, towards +x.
    let towards_light = Vec3::new(1.0, 0.0, 1.0).normalize();
    spawn_sun(&mut renderer, towards_light, Color::WHITE);
    let band_colours = [20u8, 90, 160, 250];
    let bands = ramp(&band_colours.map(|c| [c, c, c, 255]));
    let bands = add(&mut renderer, bands);
    // Left texel: the flat normal; right texel: tilted 45° towards +u (+x here).
    let tilt = Vec3::new(1.0, 0.0, 1.0).normalize();
    let encode = |n: Vec3| {
        let e = (n * 0.5 + 0.5) * 255.0;
        [e.x.round() as u8, e.y.round() as u8, e.z.round() as u8, 255]
    };
    let normal_map = texture(
        2,
        1,
        &[encode(Vec3::Z), encode(tilt)],
        TextureFormat::Rgba8Unorm,
    );
    let normal_map = add(&mut renderer, normal_map);
    let mapped = StandardMaterial {
        normal_map_texture: Some(normal_map),
        ..default()
    };
    // With the mesh's tangents (mikktspace) on the left, without (derivatives) on the right.
    let mut with_tangents = quad(1.0);
    with_tangents
        .generate_tangents()
        .expect("a quad has UVs and normals");
    spawn_styled_quad(
        &mut renderer,
        with_tangents,
        mapped.clone(),
        &bands,
        Vec3::new(-1.1, 0.0, 0.0),
    );
    spawn_styled_quad(
        &mut renderer,
        quad(1.0),
        mapped,
        &bands,
        Vec3::new(1.1, 0.0, 0.0),
    );
    let frame = settle_and_capture(&mut renderer, &target);
    // The CPU prediction: n·l = 0.71 (band 2) on the flat half, 1.0 (band 3) where tilted
    // towards the light; without the map the whole quad would be band 2.
    let band = |n: Vec3| band_colours[((n.dot(towards_light) * 4.0) as usize).min(3)];
    let tilted_normal = tilt; // tangent +x, bitangent ±y, normal +z: the map's value.
    for (quad_x, what) in [(-1.1, "with tangents"), (1.1, "without tangents")] {
        for (offset, normal) in [(-0.5, Vec3::Z), (0.5, tilted_normal)] {
            let fx = (quad_x + offset + 2.4) / 4.8;
            let pixel = centre(&frame, fx, 0.5);
            let expected = band(normal);
            assert!(
                close(pixel, [expected; 3], 3),
                "{what}, {offset:+} half: {pixel:?}, predicted band colour {expected}"
            );
        }
    }

    // Emissive: a quad facing away from the light (n·l = 0: the darkest band, 20) with an
    // emissive colour shows tone + emissive, in linear light.
    despawn_styled_quads(&mut renderer);
    let sun = renderer
        .world_mut()
        .query_filtered::<Entity, With<DirectionalLight>>()
        .single(renderer.world_mut())
        .expect("one light");
    renderer
        .world_mut()
        .entity_mut(sun)
        .insert(Transform::default().looking_to(Vec3::Z, Vec3::Y));
    let emissive = LinearRgba::rgb(0.0, 0.4, 0.05);
    spawn_styled_quad(
        &mut renderer,
        quad(1.0),
        StandardMaterial {
            emissive,
            ..default()
        },
        &bands,
        Vec3::ZERO,
    );
    let frame = settle_and_capture(&mut renderer, &target);
    let dark = Color::srgb_u8(20, 20, 20).to_linear().red;
    let expected = [
        linear_to_srgb_u8(dark + emissive.red),
        linear_to_srgb_u8(dark + emissive.green),
        linear_to_srgb_u8(dark + emissive.blue),
    ];
    let pixel = centre(&frame, 0.5, 0.5);
    assert!(
        close(pixel, expected, 3),
        "the unlit side shows its emissive colour: {pixel:?}, predicted {expected:?}"
    );
}

#[test]
fn light_colour_ambient_and_fog_act_as_in_bevy() {
    let Some(mut renderer) = renderer("light_colour_ambient_and_fog_act_as_in_bevy") else {
        return;
    };
    let target = renderer.add_render_target(SIZE, SIZE);
    let camera = spawn_camera(&mut renderer, &target, Vec3::new(0.0, 0.0, 3.0));
    let white_tone = ramp(&[[40, 40, 40, 255], [255, 255, 255, 255]]);
    let white_tone = add(&mut renderer, white_tone);
    spawn_styled_quad(
        &mut renderer,
        quad(1.0),
        StandardMaterial::default(),
        &white_tone,
        Vec3::ZERO,
    );
    // A point light in front of the quad: red, then white.
    let lamp = renderer
        .world_mut()
        .spawn((
            PointLight {
                color: Color::srgb(1.0, 0.0, 0.0),
                intensity: 100_000.0,
                range: 20.0,
                ..default()
            },
            Transform::from_xyz(0.0, 0.0, 2.0),
        ))
        .id();
    let frame = settle_and_capture(&mut renderer, &target);
    let pixel = centre(&frame, 0.5, 0.5);
    assert!(
        close(pixel, [255, 0, 0], 3),
        "a red lamp makes the lit side red: {pixel:?}"
    );
    renderer
        .world_mut()
        .entity_mut(lamp)
        .get_mut::<PointLight>()
        .expect("lamp")
        .color = Color::WHITE;
    let frame = settle_and_capture(&mut renderer, &target);
    let pixel = centre(&frame, 0.5, 0.5);
    assert!(
        close(pixel, [255, 255, 255], 3),
        "a white lamp leaves it white: {pixel:?}"
    );

    // Ambient: the lamp behind the quad leaves the dark band (40), lifted by
    // base × colour × brightness × exposure.
    renderer
        .world_mut()
        .entity_mut(lamp)
        .insert(Transform::from_xyz(0.0, 0.0, -2.0));
    let brightness = 150.0;
    renderer
        .world_mut()
        .entity_mut(camera)
        .insert(AmbientLight {
            color: Color::WHITE,
            brightness,
            ..default()
        });
    let frame = settle_and_capture(&mut renderer, &target);
    let exposure = bevy::camera::Exposure::default().exposure();
    let dark = Color::srgb_u8(40, 40, 40).to_linear().red;
    let lifted = linear_to_srgb_u8(dark + brightness * exposure);
    let pixel = centre(&frame, 0.5, 0.5);
    assert!(
        close(pixel, [lifted; 3], 3),
        "ambient lifts the dark band from 40 to {lifted}: {pixel:?}"
    );
    renderer
        .world_mut()
        .entity_mut(camera)
        .insert(AmbientLight {
            brightness: 0.0,
            ..default()
        });

    // Fog: the styled quad and an unlit StandardMaterial twin, both white, at the same
    // distance from the camera, blend towards the fog colour alike and by Bevy's linear
    // formula.
    despawn_styled_quads(&mut renderer);
    renderer
        .world_mut()
        .entity_mut(lamp)
        .insert(Transform::from_xyz(0.0, 0.0, 2.0));
    let fog_colour = LinearRgba::rgb(0.1, 0.2, 0.8);
    let (start, end) = (1.0, 6.0);
    renderer.world_mut().entity_mut(camera).insert(DistanceFog {
        color: fog_colour.into(),
        falloff: FogFalloff::Linear { start, end },
        ..default()
    });
    let styled = spawn_styled_quad(
        &mut renderer,
        quad(0.5),
        StandardMaterial::default(),
        &white_tone,
        Vec3::new(-0.6, 0.0, 0.0),
    );
    let twin_mesh = add(&mut renderer, quad(0.5));
    let twin_material = add(
        &mut renderer,
        StandardMaterial {
            unlit: true,
            ..default()
        },
    );
    renderer.world_mut().spawn((
        Mesh3d(twin_mesh),
        MeshMaterial3d(twin_material),
        Transform::from_xyz(0.6, 0.0, 0.0),
    ));
    let frame = settle_and_capture(&mut renderer, &target);
    assert!(renderer.world_mut().get::<AppliedStyle>(styled).is_some());
    // Symmetric pixels are at the same distance; the orthographic camera at z = 3.
    for (fx, fy) in [(0.25, 0.5), (0.3, 0.4), (0.2, 0.6)] {
        let styled_pixel = centre(&frame, fx, fy);
        let twin_pixel = centre(&frame, 1.0 - fx, fy);
        assert!(
            close(
                styled_pixel,
                [twin_pixel[0], twin_pixel[1], twin_pixel[2]],
                3
            ),
            "fog on the styled quad {styled_pixel:?} equals fog on its StandardMaterial twin {twin_pixel:?}"
        );
    }
    // Orthographic: every fragment of the quad is 3 units from the camera plane, and the
    // fog reads the distance to the camera's position, √(3² + offset²).
    let x = (0.25 - 0.5) * 2.4;
    let distance = (9.0f32 + x * x).sqrt();
    let keep = ((end - distance) / (end - start)).clamp(0.0, 1.0);
    let expected = [
        linear_to_srgb_u8(fog_colour.red + (1.0 - fog_colour.red) * keep),
        linear_to_srgb_u8(fog_colour.green + (1.0 - fog_colour.green) * keep),
        linear_to_srgb_u8(fog_colour.blue + (1.0 - fog_colour.blue) * keep),
    ];
    let styled_pixel = centre(&frame, 0.25, 0.5);
    assert!(
        close(styled_pixel, expected, 3),
        "Bevy's linear fog at distance {distance:.2}: {styled_pixel:?}, predicted {expected:?}"
    );
}

#[test]
fn occlusion_darkens_n_dot_l_before_the_look_up() {
    let Some(mut renderer) = renderer("occlusion_darkens_n_dot_l_before_the_look_up") else {
        return;
    };
    let target = renderer.add_render_target(SIZE, SIZE);
    spawn_camera(&mut renderer, &target, Vec3::new(0.0, 0.0, 3.0));
    spawn_sun(&mut renderer, Vec3::Z, Color::WHITE);
    let band_colours = [20u8, 90, 160, 250];
    let bands = ramp(&band_colours.map(|c| [c, c, c, 255]));
    let bands = add(&mut renderer, bands);
    // Red channel: no occlusion on the left, 40 % of the light on the right (glTF keeps
    // occlusion in red; the other channels are roughness and metal, ignored).
    let occlusion = texture(
        2,
        1,
        &[[255, 7, 200, 255], [102, 7, 200, 255]],
        TextureFormat::Rgba8Unorm,
    );
    let occlusion = add(&mut renderer, occlusion);
    spawn_styled_quad(
        &mut renderer,
        quad(1.0),
        StandardMaterial {
            occlusion_texture: Some(occlusion),
            ..default()
        },
        &bands,
        Vec3::ZERO,
    );
    let frame = settle_and_capture(&mut renderer, &target);
    // Facing the light, n·l = 1: band 3 unoccluded, 0.4 × 1 = 0.4 (band 1) occluded.
    for (fx, n_dot_l) in [(0.3, 1.0f32), (0.7, 102.0 / 255.0)] {
        let expected = band_colours[((n_dot_l * 4.0) as usize).min(3)];
        let pixel = centre(&frame, fx, 0.5);
        assert!(
            close(pixel, [expected; 3], 3),
            "occlusion {n_dot_l:.2}: {pixel:?}, predicted band colour {expected}"
        );
    }
}
