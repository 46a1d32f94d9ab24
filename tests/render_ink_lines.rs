//! Ink lines rendered on lavapipe, measured against predictions from the scene's geometry.
//!
//! Every scene uses an orthographic camera looking down −z with [`PX_PER_UNIT`] physical
//! pixels per world unit, so a sphere's silhouette is a circle of known radius and a cube's
//! edges project to known segments. The lines are pure magenta ([`is_ink`]), a colour the
//! toon shading, the plane and the background never produce, with tonemapping off.
//!
//! Skips with a note without a GPU adapter unless `XTOON_REQUIRE_GPU=1`.

mod render;

use std::time::{Duration, Instant};

use bevy::camera::Hdr;
use bevy::camera::visibility::DynamicSkinnedMeshBounds;
use bevy::camera::{ImageRenderTarget, RenderTarget, ScalingMode};
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::mesh::VertexAttributeValues;
use bevy::mesh::morph::{MeshMorphWeights, MorphAttributes};
use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::prelude::*;
use bevy::render::view::Msaa;
use bevy_xtoon::ink::material::InkGeometry;
use bevy_xtoon::ink::{CurvatureWeight, InkLineAssets, InkLinePart, InkLines};
use bevy_xtoon::material::ATTRIBUTE_CURVATURE;
use bevy_xtoon::style::{PlainToon, ToneVolumeLibrary};
use render::{maybe_save, with_styled_renderer};
use xtoon_dev::render_capture::{CapturedFrame, HeadlessRenderer};

const SIZE: u32 = 256;
/// The orthographic view is 4 units high.
const PX_PER_UNIT: f32 = SIZE as f32 / 4.0;
/// Line width in logical pixels.
const WIDTH: f32 = 3.0;
const BACKGROUND: Color = Color::srgb(0.2, 0.3, 0.8);
const WAIT: Duration = Duration::from_secs(120);

fn ink() -> InkLines {
    InkLines::default()
        .with_width(WIDTH)
        .with_color(Color::srgb(1.0, 0.0, 1.0))
}

fn is_ink(pixel: [u8; 4]) -> bool {
    pixel[0] > 200 && pixel[1] < 70 && pixel[2] > 200
}

fn is_background(pixel: [u8; 4]) -> bool {
    let [r, g, b, _] = BACKGROUND.to_srgba().to_u8_array();
    [(pixel[0], r), (pixel[1], g), (pixel[2], b)]
        .iter()
        .all(|(a, b)| a.abs_diff(*b) <= 3)
}

/// Camera settings a scene is rendered with.
#[derive(Clone, Copy)]
struct CameraSetup {
    scale_factor: f32,
    msaa: Msaa,
    hdr: bool,
}

impl Default for CameraSetup {
    fn default() -> Self {
        CameraSetup {
            scale_factor: 1.0,
            msaa: Msaa::Off,
            hdr: false,
        }
    }
}

/// Spawns the orthographic camera and a light; returns the target to capture.
fn spawn_view(renderer: &mut HeadlessRenderer, setup: CameraSetup) -> RenderTarget {
    let image = renderer.add_render_target(SIZE, SIZE);
    let target = RenderTarget::Image(ImageRenderTarget {
        handle: image,
        scale_factor: setup.scale_factor,
    });
    let world = renderer.world_mut();
    let mut camera = world.spawn((
        Camera3d::default(),
        Camera {
            clear_color: ClearColorConfig::Custom(BACKGROUND),
            ..default()
        },
        target.clone(),
        Projection::Orthographic(OrthographicProjection {
            scaling_mode: ScalingMode::FixedVertical {
                viewport_height: 4.0,
            },
            ..OrthographicProjection::default_3d()
        }),
        Transform::from_xyz(0.0, 0.0, 10.0).looking_at(Vec3::ZERO, Vec3::Y),
        setup.msaa,
        Tonemapping::None,
    ));
    if setup.hdr {
        camera.insert(Hdr);
    }
    world.spawn((
        DirectionalLight {
            illuminance: 10_000.0,
            ..default()
        },
        Transform::default().looking_to(Vec3::new(-1.0, -1.0, -2.0), Vec3::Y),
    ));
    target
}

/// Pixel coordinates of a world point (the camera looks down −z from +z, y up).
fn to_pixel(point: Vec3) -> Vec2 {
    Vec2::new(
        SIZE as f32 / 2.0 + point.x * PX_PER_UNIT,
        SIZE as f32 / 2.0 - point.y * PX_PER_UNIT,
    )
}

fn pixel_centre(x: u32, y: u32) -> Vec2 {
    Vec2::new(x as f32 + 0.5, y as f32 + 0.5)
}

/// Runs frames until the tone volumes and ink meshes are built and every hull has its
/// mesh (and, with `curvature`, the mesh has its curvature), then captures.
fn capture_when_ready(
    renderer: &mut HeadlessRenderer,
    target: RenderTarget,
    curvature_of: Option<&Handle<Mesh>>,
    name: &str,
) -> CapturedFrame {
    let start = Instant::now();
    // Ready on three frames running: a source mesh's change (its curvature arriving) starts
    // a rebuild one frame after it shows.
    let mut ready_frames = 0;
    while ready_frames < 3 {
        renderer.update();
        let world = renderer.world_mut();
        let volumes = !world.resource::<ToneVolumeLibrary>().is_building();
        let lines = !world.resource::<InkLineAssets>().is_building();
        // Edge parts of meshes without feature edges stay empty.
        let parts = world
            .query::<(&InkLinePart, Has<Mesh3d>)>()
            .iter(world)
            .all(|(part, has)| has || part.geometry != InkGeometry::SilhouetteHull);
        let analysed = curvature_of.is_none_or(|mesh| {
            world
                .resource::<Assets<Mesh>>()
                .get(mesh)
                .is_some_and(|m| m.attribute(ATTRIBUTE_CURVATURE).is_some())
        });
        ready_frames = if volumes && lines && parts && analysed {
            ready_frames + 1
        } else {
            0
        };
        assert!(
            start.elapsed() < WAIT,
            "{name}: the scene was not ready within {WAIT:?}"
        );
    }
    let frame = renderer.capture_target(target).expect("rendered");
    maybe_save(&frame, name);
    frame
}

fn sphere_mesh() -> Mesh {
    Sphere::new(1.0).mesh().ico(5).expect("an icosphere")
}

/// A plane at z = −2 behind everything, unstyled.
fn spawn_backdrop(world: &mut World) {
    let mesh = world
        .resource_mut::<Assets<Mesh>>()
        .add(Plane3d::new(Vec3::Z, Vec2::new(1.5, 3.0)).mesh().build());
    let material = world
        .resource_mut::<Assets<StandardMaterial>>()
        .add(Color::srgb(0.3, 0.8, 0.3));
    world.spawn((
        Mesh3d(mesh),
        MeshMaterial3d(material),
        Transform::from_xyz(0.8, 0.0, -2.0),
    ));
}

/// How a ring of ink around a circle (centre and radius in pixels) matches the predicted
/// band `[radius, radius + width]`.
struct Ring {
    /// Ink pixels whose centre lies more than a pixel inside the circle.
    inside: usize,
    /// Ink pixels more than a pixel beyond the band.
    beyond: usize,
    /// Of the pixels well within the band, the fraction that are ink.
    band_coverage: f32,
    /// Mean width, from the ink area: `sqrt(r² + A/π) − r`.
    mean_width: f32,
    /// Of 360 directions, those with no ink within the band (gaps).
    gaps: usize,
}

fn measure_ring(frame: &CapturedFrame, centre: Vec2, radius: f32, width: f32) -> Ring {
    let (mut inside, mut beyond, mut band, mut band_ink, mut area) = (0, 0, 0, 0, 0usize);
    for (x, y, pixel) in frame.pixels() {
        let d = pixel_centre(x, y).distance(centre);
        let ink = is_ink(pixel);
        if ink {
            // Only the ring's neighbourhood counts towards its area.
            if d < radius + width + 3.0 && d > radius - 3.0 {
                area += 1;
            }
            if d < radius - 1.0 {
                inside += 1;
            } else if d > radius + width + 1.0 {
                beyond += 1;
            }
        }
        if d > radius + 0.75 && d < radius + width - 0.75 {
            band += 1;
            band_ink += usize::from(ink);
        }
    }
    let gaps = (0..360)
        .filter(|degree| {
            let direction = Vec2::from_angle((*degree as f32).to_radians());
            let hit = (1..(width * 4.0) as u32).any(|step| {
                let p = centre + direction * (radius + step as f32 * 0.25);
                frame.pixel(p.x as u32, p.y as u32).is_some_and(is_ink)
            });
            !hit
        })
        .count();
    Ring {
        inside,
        beyond,
        band_coverage: band_ink as f32 / band.max(1) as f32,
        mean_width: (radius * radius + area as f32 / std::f32::consts::PI).sqrt() - radius,
        gaps,
    }
}

fn assert_ring(what: &str, ring: &Ring, width: f32) {
    eprintln!(
        "{what}: inside {}, beyond {}, band coverage {:.3}, mean width {:.2} px (set {width}), gaps {}",
        ring.inside, ring.beyond, ring.band_coverage, ring.mean_width, ring.gaps
    );
    assert_eq!(ring.inside, 0, "{what}: ink inside the sphere");
    assert!(
        ring.beyond <= 4,
        "{what}: {} ink pixels beyond the band",
        ring.beyond
    );
    assert!(ring.band_coverage >= 0.97, "{what}: the band is not inked");
    assert!(
        (ring.mean_width - width).abs() <= 1.0,
        "{what}: mean width {} px, set {width} px",
        ring.mean_width
    );
    assert_eq!(ring.gaps, 0, "{what}: the ring has gaps");
}

/// A toon sphere of radius 1 at the origin in front of the backdrop, with lines; the ring it
/// draws.
fn sphere_ring(test: &str, setup: CameraSetup, mesh: fn() -> Mesh) -> Option<Ring> {
    let name = test.to_owned();
    with_styled_renderer(test, move |renderer| {
        let target = spawn_view(renderer, setup);
        let world = renderer.world_mut();
        spawn_backdrop(world);
        let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh());
        world.spawn((
            Mesh3d(mesh),
            Transform::default(),
            PlainToon::default(),
            ink(),
        ));
        let frame = capture_when_ready(renderer, target, None, &name);
        measure_ring(
            &frame,
            to_pixel(Vec3::ZERO),
            PX_PER_UNIT,
            WIDTH * setup.scale_factor,
        )
    })
}

#[test]
fn a_sphere_in_front_of_a_plane_has_a_silhouette_of_the_set_width() {
    let test = "a_sphere_in_front_of_a_plane_has_a_silhouette_of_the_set_width";
    let Some(ring) = sphere_ring(test, CameraSetup::default(), sphere_mesh) else {
        return;
    };
    assert_ring("sphere", &ring, WIDTH);
}

#[test]
fn lines_hold_with_msaa_and_hdr() {
    let test = "lines_hold_with_msaa_and_hdr";
    let setup = CameraSetup {
        msaa: Msaa::Sample4,
        hdr: true,
        ..default()
    };
    let Some(ring) = sphere_ring(test, setup, sphere_mesh) else {
        return;
    };
    // Resolved edge pixels blend ink with the neighbours; the band itself stays ink.
    eprintln!(
        "msaa+hdr: inside {}, beyond {}, coverage {:.3}, width {:.2}, gaps {}",
        ring.inside, ring.beyond, ring.band_coverage, ring.mean_width, ring.gaps
    );
    assert_eq!(ring.inside, 0);
    assert!(ring.band_coverage >= 0.95);
    assert!((ring.mean_width - WIDTH).abs() <= 1.5);
    assert_eq!(ring.gaps, 0);
}

#[test]
fn lines_are_logical_pixels() {
    let test = "lines_are_logical_pixels";
    let single = sphere_ring(test, CameraSetup::default(), sphere_mesh);
    let double = sphere_ring(
        test,
        CameraSetup {
            scale_factor: 2.0,
            ..default()
        },
        sphere_mesh,
    );
    let (Some(single), Some(double)) = (single, double) else {
        return;
    };
    assert_ring("scale 1", &single, WIDTH);
    assert_ring("scale 2", &double, 2.0 * WIDTH);
    let ratio = double.mean_width / single.mean_width;
    assert!(
        (1.75..=2.25).contains(&ratio),
        "physical width ratio {ratio}"
    );
}

#[test]
fn a_split_uv_sphere_has_no_gap_or_doubled_line_at_its_seams() {
    let test = "a_split_uv_sphere_has_no_gap_or_doubled_line_at_its_seams";
    // Every vertex split: the UV seam, and flat normals at every face (hard edges).
    let Some(ring) = sphere_ring(test, CameraSetup::default(), || {
        Sphere::new(1.0)
            .mesh()
            .uv(48, 24)
            .with_duplicated_vertices()
            .with_computed_flat_normals()
    }) else {
        return;
    };
    assert_ring("split sphere", &ring, WIDTH);
}

/// A unit cube turned to show three faces.
fn cube_rotation() -> Quat {
    Quat::from_rotation_x(35.26f32.to_radians()) * Quat::from_rotation_y(45f32.to_radians())
}

fn distance_to_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
    p.distance(a + (b - a) * t)
}

#[test]
fn a_cube_has_lines_on_its_visible_edges_and_none_across_its_faces() {
    let test = "a_cube_has_lines_on_its_visible_edges_and_none_across_its_faces";
    let name = test.to_owned();
    let Some(frame) = with_styled_renderer(test, move |renderer| {
        let target = spawn_view(renderer, CameraSetup::default());
        let world = renderer.world_mut();
        let mesh = world
            .resource_mut::<Assets<Mesh>>()
            .add(Cuboid::default().mesh().build());
        world.spawn((
            Mesh3d(mesh),
            Transform::from_rotation(cube_rotation()),
            PlainToon::default(),
            ink(),
        ));
        capture_when_ready(renderer, target, None, &name)
    }) else {
        return;
    };
    let rotation = cube_rotation();
    let corner = |i: usize| {
        let local = Vec3::new(
            if i & 1 == 0 { -0.5 } else { 0.5 },
            if i & 2 == 0 { -0.5 } else { 0.5 },
            if i & 4 == 0 { -0.5 } else { 0.5 },
        );
        rotation * local
    };
    // Faces as (outward axis, sign) with their four corners.
    let mut front_faces = Vec::new();
    let mut visible_edges = Vec::new();
    for axis in 0..3 {
        for sign in [0usize, 1] {
            let normal = rotation
                * Vec3::from_array(std::array::from_fn(|i| {
                    if i == axis {
                        if sign == 1 { 1.0 } else { -1.0 }
                    } else {
                        0.0
                    }
                }));
            let corners: Vec<usize> = (0..8).filter(|i| (i >> axis) & 1 == sign).collect();
            if normal.z > 0.05 {
                front_faces.push(corners.clone());
                // The face's four edges: corner pairs differing in one bit.
                for (k, &a) in corners.iter().enumerate() {
                    for &b in &corners[k + 1..] {
                        if (a ^ b).count_ones() == 1 && !visible_edges.contains(&(a, b)) {
                            visible_edges.push((a, b));
                        }
                    }
                }
            }
        }
    }
    assert_eq!(front_faces.len(), 3);
    assert_eq!(visible_edges.len(), 9);
    let near_ink = |p: Vec2| {
        (-1..=1).any(|dy: i32| {
            (-1..=1).any(|dx: i32| {
                frame
                    .pixel((p.x as i32 + dx) as u32, (p.y as i32 + dy) as u32)
                    .is_some_and(is_ink)
            })
        })
    };
    let mut missing = 0;
    let segments: Vec<(Vec2, Vec2)> = visible_edges
        .iter()
        .map(|&(a, b)| (to_pixel(corner(a)), to_pixel(corner(b))))
        .collect();
    for &(a, b) in &segments {
        for step in 1..20 {
            let p = a.lerp(b, 0.05 + 0.9 * step as f32 / 20.0);
            if !near_ink(p) {
                missing += 1;
            }
        }
    }
    assert_eq!(
        missing, 0,
        "{missing} samples along visible edges have no ink"
    );
    // Face interiors, farther than the line from every edge: no ink.
    let mut across = 0;
    let mut checked = 0;
    for (x, y, pixel) in frame.pixels() {
        let p = pixel_centre(x, y);
        let clear = segments
            .iter()
            .all(|&(a, b)| distance_to_segment(p, a, b) > WIDTH + 2.0);
        if clear && !is_background(pixel) {
            checked += 1;
            across += usize::from(is_ink(pixel));
        }
    }
    eprintln!("cube: {checked} face pixels away from the edges, {across} inked");
    assert!(checked > 3000, "the faces were not seen ({checked} pixels)");
    assert_eq!(across, 0, "ink across the faces");
}

#[test]
fn a_torus_at_an_angle_has_an_inner_silhouette() {
    let test = "a_torus_at_an_angle_has_an_inner_silhouette";
    let name = test.to_owned();
    let Some(frame) = with_styled_renderer(test, move |renderer| {
        let target = spawn_view(renderer, CameraSetup::default());
        let world = renderer.world_mut();
        // Major radius 1, tube radius 0.35; tilted 20° from edge-on, so the projected ring's
        // half-height (sin 20° ≈ 0.34) is below the tube radius: the near half of the tube
        // passes in front of the far half.
        let mesh = world.resource_mut::<Assets<Mesh>>().add(
            Torus::new(0.65, 1.35)
                .mesh()
                .minor_resolution(32)
                .major_resolution(64)
                .build(),
        );
        world.spawn((
            Mesh3d(mesh),
            Transform::from_rotation(Quat::from_rotation_x(20f32.to_radians())),
            PlainToon::default(),
            ink(),
        ));
        capture_when_ready(renderer, target, None, &name)
    }) else {
        return;
    };
    // Down the central column: a run of ink with torus (neither ink nor background) right
    // above and right below it is a line drawn where the torus lies over itself.
    let x = SIZE / 2;
    let column: Vec<[u8; 4]> = (0..SIZE).map(|y| frame.pixel(x, y).unwrap()).collect();
    let mut inner = Vec::new();
    let mut y = 0;
    while y < SIZE as usize {
        if is_ink(column[y]) {
            let start = y;
            while y < SIZE as usize && is_ink(column[y]) {
                y += 1;
            }
            let surface = |p: [u8; 4]| !is_ink(p) && !is_background(p);
            if start > 0 && y < SIZE as usize && surface(column[start - 1]) && surface(column[y]) {
                inner.push((start, y - start));
            }
        } else {
            y += 1;
        }
    }
    eprintln!("torus: inner silhouette runs (row, length) {inner:?}");
    assert!(!inner.is_empty(), "no inner silhouette down the middle");
    for (_, length) in &inner {
        assert!(
            (*length as f32) <= WIDTH + 1.0,
            "an inner line of {length} px for a {WIDTH} px width"
        );
    }
    // It lies near the middle, where the near half's upper edge crosses the far half.
    let centre = SIZE as f32 / 2.0;
    assert!(
        inner
            .iter()
            .any(|(row, _)| (*row as f32 - centre).abs() < 0.1 * PX_PER_UNIT + WIDTH),
        "the inner line is not where the near half's edge is"
    );
}

#[test]
fn lines_of_a_skinned_mesh_follow_its_pose() {
    let test = "lines_of_a_skinned_mesh_follow_its_pose";
    let name = test.to_owned();
    let offsets = [Vec3::ZERO, Vec3::new(0.6, 0.3, 0.0)];
    let Some(rings) = with_styled_renderer(test, move |renderer| {
        let target = spawn_view(renderer, CameraSetup::default());
        let world = renderer.world_mut();
        let mut mesh = sphere_mesh();
        let count = mesh.count_vertices();
        mesh.insert_attribute(
            Mesh::ATTRIBUTE_JOINT_INDEX,
            VertexAttributeValues::Uint16x4(vec![[0; 4]; count]),
        );
        mesh.insert_attribute(
            Mesh::ATTRIBUTE_JOINT_WEIGHT,
            vec![[1.0f32, 0.0, 0.0, 0.0]; count],
        );
        let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
        let bindposes = world
            .resource_mut::<Assets<SkinnedMeshInverseBindposes>>()
            .add(SkinnedMeshInverseBindposes::from(vec![Mat4::IDENTITY]));
        let joint = world.spawn(Transform::default()).id();
        world.spawn((
            Mesh3d(mesh),
            SkinnedMesh {
                inverse_bindposes: bindposes,
                joints: vec![joint],
            },
            DynamicSkinnedMeshBounds,
            PlainToon::default(),
            ink(),
        ));
        let mut rings = Vec::new();
        for (pose, offset) in offsets.iter().enumerate() {
            *renderer.world_mut().get_mut::<Transform>(joint).unwrap() =
                Transform::from_translation(*offset);
            let frame = capture_when_ready(
                renderer,
                target.clone(),
                None,
                &format!("{name}-pose{pose}"),
            );
            rings.push(measure_ring(&frame, to_pixel(*offset), PX_PER_UNIT, WIDTH));
        }
        rings
    }) else {
        return;
    };
    for (pose, ring) in rings.iter().enumerate() {
        assert_ring(&format!("pose {pose}"), ring, WIDTH);
    }
}

#[test]
fn curvature_weighting_widens_lines_where_the_surface_bends() {
    let test = "curvature_weighting_widens_lines_where_the_surface_bends";
    let name = test.to_owned();
    // An ellipsoid 1.6 × 0.6 × 0.6: its ends bend about nine times as sharply as its sides.
    let (a, b) = (1.6f32, 0.6f32);
    let Some(frames) = with_styled_renderer(test, move |renderer| {
        let mut frames = Vec::new();
        for weighted in [false, true] {
            let target = spawn_view(renderer, CameraSetup::default());
            let world = renderer.world_mut();
            let mut mesh = sphere_mesh();
            if let Some(VertexAttributeValues::Float32x3(positions)) =
                mesh.attribute_mut(Mesh::ATTRIBUTE_POSITION)
            {
                for p in positions.iter_mut() {
                    *p = [p[0] * a, p[1] * b, p[2] * b];
                }
            }
            mesh.compute_smooth_normals();
            let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
            let lines = InkLines {
                curvature_weight: weighted.then_some(CurvatureWeight {
                    flat: 0.5,
                    curved: 2.0,
                }),
                ..ink()
            };
            let entity = world
                .spawn((Mesh3d(mesh.clone()), PlainToon::default(), lines))
                .id();
            let label = format!("{name}-{}", if weighted { "weighted" } else { "plain" });
            let frame = capture_when_ready(renderer, target, weighted.then_some(&mesh), &label);
            renderer.world_mut().entity_mut(entity).despawn();
            frames.push(frame);
        }
        frames
    }) else {
        return;
    };
    // Ink thickness beyond the ellipsoid's end (+x) and side (+y), along the axes.
    let thickness = |frame: &CapturedFrame, direction: Vec2, from: f32| {
        let centre = to_pixel(Vec3::ZERO);
        (0..(12.0 * WIDTH) as u32 * 4)
            .filter(|step| {
                let p = centre + direction * (from - WIDTH + *step as f32 * 0.25);
                frame.pixel(p.x as u32, p.y as u32).is_some_and(is_ink)
            })
            .count() as f32
            * 0.25
    };
    let widths: Vec<(f32, f32)> = frames
        .iter()
        .map(|frame| {
            let end = (thickness(frame, Vec2::X, a * PX_PER_UNIT)
                + thickness(frame, -Vec2::X, a * PX_PER_UNIT))
                / 2.0;
            let side = (thickness(frame, -Vec2::Y, b * PX_PER_UNIT)
                + thickness(frame, Vec2::Y, b * PX_PER_UNIT))
                / 2.0;
            (end, side)
        })
        .collect();
    eprintln!(
        "ellipsoid (end, side) ink thickness: plain {:?}, weighted {:?}",
        widths[0], widths[1]
    );
    let (plain_end, plain_side) = widths[0];
    assert!((plain_end - WIDTH).abs() <= 1.0 && (plain_side - WIDTH).abs() <= 1.0);
    assert!(
        (plain_end - plain_side).abs() <= 1.0,
        "unweighted lines differ"
    );
    let (end, side) = widths[1];
    assert!(end >= side + 2.0, "weighted: end {end} px, side {side} px");
    assert!(
        end >= 1.5 * WIDTH,
        "weighted: end {end} px is not thicker than {WIDTH}"
    );
}

#[test]
fn lines_of_a_morph_target_mesh_follow_its_weights() {
    let test = "lines_of_a_morph_target_mesh_follow_its_weights";
    let name = test.to_owned();
    // One target moving every vertex by `OFFSET`; weights 0 and 1.
    const OFFSET: Vec3 = Vec3::new(-0.5, -0.4, 0.0);
    let Some(rings) = with_styled_renderer(test, move |renderer| {
        let target = spawn_view(renderer, CameraSetup::default());
        let world = renderer.world_mut();
        let mesh = sphere_mesh();
        let targets =
            vec![MorphAttributes::new(OFFSET, Vec3::ZERO, Vec3::ZERO); mesh.count_vertices()];
        let mesh = world
            .resource_mut::<Assets<Mesh>>()
            .add(mesh.with_morph_targets(targets));
        let entity = world
            .spawn((
                Mesh3d(mesh),
                MeshMorphWeights::Value { weights: vec![0.0] },
                PlainToon::default(),
                ink(),
            ))
            .id();
        let mut rings = Vec::new();
        for weight in [0.0, 1.0] {
            *renderer
                .world_mut()
                .get_mut::<MeshMorphWeights>(entity)
                .unwrap() = MeshMorphWeights::Value {
                weights: vec![weight],
            };
            let frame = capture_when_ready(
                renderer,
                target.clone(),
                None,
                &format!("{name}-weight{weight}"),
            );
            rings.push(measure_ring(
                &frame,
                to_pixel(OFFSET * weight),
                PX_PER_UNIT,
                WIDTH,
            ));
        }
        rings
    }) else {
        return;
    };
    for (weight, ring) in [0, 1].iter().zip(&rings) {
        assert_ring(&format!("weight {weight}"), ring, WIDTH);
    }
}
