//! Animated meshes under the plugin's styles, rendered: a skinned mesh follows its joints
//! and a morph-target mesh its weights, and the analysis reads the bind pose.
//!
//! The mesh is a square column in two rigid parts with a gap between them: the lower part
//! stays put, the upper part is moved by a joint (skinning) or a morph target. Both parts
//! are convex boxes, so each one's silhouette is exactly the convex hull of its eight
//! corners projected through the camera. The gap's faces join the two parts' facing rings,
//! so they lie inside the hull of those eight corners. Every pixel whose centre is more than
//! [`EDGE_TOLERANCE_PX`] inside a part's hull must be covered, and every pixel more than
//! that outside all three hulls must show the transparent clear colour. Pixels on the edges
//! are not checked.
//!
//! Skips with a note without a GPU adapter unless `XTOON_REQUIRE_GPU=1`.

mod render;

use std::f32::consts::FRAC_PI_2;
use std::time::{Duration, Instant};

use bevy::asset::RenderAssetUsages;
use bevy::camera::visibility::DynamicSkinnedMeshBounds;
use bevy::mesh::morph::{MeshMorphWeights, MorphAttributes};
use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::mesh::{Indices, PrimitiveTopology, VertexAttributeValues};
use bevy::prelude::*;
use bevy_xtoon::analysis::{AnalysisSettings, GeometryNeeds, analyze_geometry};
use bevy_xtoon::geometry::Quantity;
use bevy_xtoon::material::{ATTRIBUTE_CURVATURE, XToonMaterial};
use bevy_xtoon::style::{
    AppliedStyle, CurvatureSilhouette, PlainToon, ToneVolumeLibrary, XToonStyle,
};
use render::{Lens, View, maybe_save, with_styled_renderer};
use xtoon_dev::render_capture::{CapturedFrame, HeadlessRenderer};

const SIZE: u32 = 128;
/// Pixels whose centre lies within this distance of a predicted silhouette edge are not
/// checked: rasterisation rules and float rounding move edges by under a pixel.
const EDGE_TOLERANCE_PX: f32 = 2.0;
/// Fewest checked pixels inside the moving part, and fewest it must vacate and newly cover
/// between two poses, so that a part out of view or a pose change too small to see cannot
/// pass (the scenes here check 550–640 pixels inside it and 460–640 moved ones).
const MIN_MOVED_PX: usize = 150;
/// Upper bound on waiting for the style, its tone volume and the analysis.
const WAIT: Duration = Duration::from_secs(120);

/// Half the column's width and depth.
const HALF_WIDTH: f32 = 0.2;
/// Heights of the lower part's rings: two quads up each side, like Bevy's
/// `custom_skinned_mesh` example.
const LOWER_RINGS: [f32; 3] = [0.0, 0.5, 1.0];
/// Heights of the upper part's rings; the gap between the parts is 0.25.
const UPPER_RINGS: [f32; 3] = [1.25, 1.75, 2.25];
/// Joint 1 sits in the middle of the gap, where the column bends.
const PIVOT: Vec3 = Vec3::new(0.0, 1.125, 0.0);
/// Where the morph target moves the upper part, in the mesh's own space.
const MORPH_OFFSET: Vec3 = Vec3::new(0.9, 0.0, 0.0);

/// The two rigid parts of the column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Part {
    Lower,
    Upper,
}

/// Bind pose to world for each part: what the joints (skinning) or the morph weight and
/// entity transform (morph) do to that part's vertices.
#[derive(Clone, Copy, Debug)]
struct PartTransforms {
    lower: Mat4,
    upper: Mat4,
}

impl PartTransforms {
    fn apply(&self, part: Part, point: Vec3) -> Vec3 {
        match part {
            Part::Lower => self.lower.transform_point3(point),
            Part::Upper => self.upper.transform_point3(point),
        }
    }
}

/// The corners of the column's cross-section at `height`, counter-clockwise seen from +y.
fn ring_corners(height: f32) -> [Vec3; 4] {
    let h = HALF_WIDTH;
    [
        Vec3::new(-h, height, h),
        Vec3::new(h, height, h),
        Vec3::new(h, height, -h),
        Vec3::new(-h, height, -h),
    ]
}

/// The column in its bind pose: flat-shaded faces, each vertex tagged with its part.
struct Column {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    parts: Vec<Part>,
    indices: Vec<u32>,
}

impl Column {
    fn new() -> Column {
        let mut column = Column {
            positions: Vec::new(),
            normals: Vec::new(),
            parts: Vec::new(),
            indices: Vec::new(),
        };
        let rings: Vec<(f32, Part)> = LOWER_RINGS
            .iter()
            .map(|&y| (y, Part::Lower))
            .chain(UPPER_RINGS.iter().map(|&y| (y, Part::Upper)))
            .collect();
        // Four sides, each a strip of quads up through every ring; the quad between the
        // parts' facing rings is the gap.
        for side in 0..4 {
            let first = column.positions.len() as u32;
            let corner = |y: f32, i: usize| ring_corners(y)[i % 4];
            let normal = (corner(0.0, side) + corner(0.0, side + 1)).normalize();
            for &(y, part) in &rings {
                for i in [side, side + 1] {
                    column.push(corner(y, i), normal, part);
                }
            }
            for ring in 0..rings.len() as u32 - 1 {
                let [a, b, c, d] = [0, 1, 3, 2].map(|k| first + ring * 2 + k);
                column.indices.extend([a, b, c, a, c, d]);
            }
        }
        for (y, part, normal, winding) in [
            (LOWER_RINGS[0], Part::Lower, Vec3::NEG_Y, [0, 2, 1, 0, 3, 2]),
            (UPPER_RINGS[2], Part::Upper, Vec3::Y, [0, 1, 2, 0, 2, 3]),
        ] {
            let first = column.positions.len() as u32;
            for corner in ring_corners(y) {
                column.push(corner, normal, part);
            }
            column.indices.extend(winding.map(|k| first + k));
        }
        column
    }

    fn push(&mut self, position: Vec3, normal: Vec3, part: Part) {
        self.positions.push(position);
        self.normals.push(normal);
        self.parts.push(part);
    }

    fn mesh(&self) -> Mesh {
        let to_arrays = |v: &[Vec3]| v.iter().map(|p| p.to_array()).collect::<Vec<_>>();
        Mesh::new(
            PrimitiveTopology::TriangleList,
            RenderAssetUsages::default(),
        )
        .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, to_arrays(&self.positions))
        .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, to_arrays(&self.normals))
        .with_inserted_indices(Indices::U32(self.indices.clone()))
    }

    /// Every vertex bound fully to joint 0 (lower part) or joint 1 (upper part).
    fn skinned_mesh(&self) -> Mesh {
        let joint = |part: &Part| match part {
            Part::Lower => [0u16, 0, 0, 0],
            Part::Upper => [1, 0, 0, 0],
        };
        self.mesh()
            .with_inserted_attribute(
                Mesh::ATTRIBUTE_JOINT_INDEX,
                VertexAttributeValues::Uint16x4(self.parts.iter().map(joint).collect()),
            )
            .with_inserted_attribute(
                Mesh::ATTRIBUTE_JOINT_WEIGHT,
                vec![[1.0f32, 0.0, 0.0, 0.0]; self.positions.len()],
            )
            // With `DynamicSkinnedMeshBounds`, culling follows the posed joints.
            .with_generated_skinned_mesh_bounds()
            .expect("the column's joints give skinned bounds")
    }

    /// One morph target that moves the upper part by [`MORPH_OFFSET`].
    fn morph_mesh(&self) -> Mesh {
        let targets = self
            .parts
            .iter()
            .map(|part| {
                let offset = match part {
                    Part::Lower => Vec3::ZERO,
                    Part::Upper => MORPH_OFFSET,
                };
                MorphAttributes::new(offset, Vec3::ZERO, Vec3::ZERO)
            })
            .collect();
        self.mesh().with_morph_targets(targets)
    }

    /// The vertices as `pose` places them.
    fn posed_positions(&self, pose: &PartTransforms) -> Vec<Vec3> {
        self.positions
            .iter()
            .zip(&self.parts)
            .map(|(position, part)| pose.apply(*part, *position))
            .collect()
    }

    /// The predicted silhouette of the column under `pose`, seen through `view`.
    fn silhouette(view: &View, pose: &PartTransforms) -> Silhouette {
        let hull = |rings: [(f32, Part); 2]| {
            Footprint::hull(rings.iter().flat_map(|&(y, part)| {
                ring_corners(y).map(|corner| project(view, pose.apply(part, corner)))
            }))
        };
        let (lower_bottom, lower_top) = (LOWER_RINGS[0], LOWER_RINGS[2]);
        let (upper_bottom, upper_top) = (UPPER_RINGS[0], UPPER_RINGS[2]);
        Silhouette {
            lower: hull([(lower_bottom, Part::Lower), (lower_top, Part::Lower)]),
            gap: hull([(lower_top, Part::Lower), (upper_bottom, Part::Upper)]),
            upper: hull([(upper_bottom, Part::Upper), (upper_top, Part::Upper)]),
        }
    }
}

fn project(view: &View, point: Vec3) -> Vec2 {
    view.project(point)
        .unwrap_or_else(|| panic!("{point} is behind the camera"))
}

/// A convex polygon in pixel coordinates, counter-clockwise in (x, y).
#[derive(Clone, Debug)]
struct Footprint {
    corners: Vec<Vec2>,
}

impl Footprint {
    /// The convex hull of `points` (Andrew's monotone chain).
    fn hull(points: impl IntoIterator<Item = Vec2>) -> Footprint {
        let mut points: Vec<Vec2> = points.into_iter().collect();
        points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let turns_left = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp_dot(c - a) > 0.0;
        let chain = |points: &mut dyn Iterator<Item = Vec2>| {
            let mut half: Vec<Vec2> = Vec::new();
            for point in points {
                while half.len() >= 2
                    && !turns_left(half[half.len() - 2], half[half.len() - 1], point)
                {
                    half.pop();
                }
                half.push(point);
            }
            half.pop();
            half
        };
        let mut corners = chain(&mut points.iter().copied());
        corners.extend(chain(&mut points.iter().rev().copied()));
        assert!(corners.len() >= 3, "a degenerate footprint: {corners:?}");
        Footprint { corners }
    }

    /// Negative inside (minus the distance to the nearest edge), positive outside (at most
    /// the distance to the polygon, so "outside by d" is never claimed too generously).
    fn signed_distance(&self, point: Vec2) -> f32 {
        let next = self.corners.iter().cycle().skip(1);
        self.corners
            .iter()
            .zip(next)
            .map(|(a, b)| -(*b - *a).perp_dot(point - *a) / (*b - *a).length())
            .fold(f32::NEG_INFINITY, f32::max)
    }

    fn inside_by(&self, point: Vec2, margin: f32) -> bool {
        self.signed_distance(point) <= -margin
    }

    fn outside_by(&self, point: Vec2, margin: f32) -> bool {
        self.signed_distance(point) >= margin
    }
}

/// The predicted footprints of the column's parts and the gap between them.
#[derive(Clone, Debug)]
struct Silhouette {
    lower: Footprint,
    gap: Footprint,
    upper: Footprint,
}

/// What a pixel must show.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Expect {
    Covered,
    Clear,
    /// Near an edge, or only possibly covered by the gap's faces: not checked.
    Either,
}

impl Silhouette {
    fn expect(&self, point: Vec2) -> Expect {
        let margin = EDGE_TOLERANCE_PX;
        if self.lower.inside_by(point, margin) || self.upper.inside_by(point, margin) {
            Expect::Covered
        } else if [&self.lower, &self.gap, &self.upper]
            .iter()
            .all(|part| part.outside_by(point, margin))
        {
            Expect::Clear
        } else {
            Expect::Either
        }
    }

    fn is_clear(&self, point: Vec2) -> bool {
        self.expect(point) == Expect::Clear
    }
}

fn pixel_centre(x: u32, y: u32) -> Vec2 {
    Vec2::new(x as f32 + 0.5, y as f32 + 0.5)
}

fn is_covered(pixel: [u8; 4]) -> bool {
    pixel[3] >= 250
}

fn is_clear(pixel: [u8; 4]) -> bool {
    pixel[3] == 0
}

/// Asserts that `frame` shows `silhouette`: covered where it must be, clear where it must
/// be, and that the moving part was seen (enough of its pixels were checked).
fn assert_silhouette(what: &str, frame: &CapturedFrame, silhouette: &Silhouette) {
    let mut wrong = Vec::new();
    let (mut covered, mut clear, mut upper_inner) = (0, 0, 0);
    for (x, y, pixel) in frame.pixels() {
        let centre = pixel_centre(x, y);
        let ok = match silhouette.expect(centre) {
            Expect::Covered => {
                covered += 1;
                is_covered(pixel)
            }
            Expect::Clear => {
                clear += 1;
                is_clear(pixel)
            }
            Expect::Either => true,
        };
        if silhouette.upper.inside_by(centre, EDGE_TOLERANCE_PX) {
            upper_inner += 1;
        }
        if !ok {
            wrong.push((x, y, pixel));
        }
    }
    assert!(
        wrong.is_empty(),
        "{what}: {} of {covered} must-be-covered and {clear} must-be-clear pixels are wrong \
         (alpha ≥ 250 covered, 0 clear, ±{EDGE_TOLERANCE_PX} px at edges); first: {:?}",
        wrong.len(),
        &wrong[..wrong.len().min(8)]
    );
    assert!(
        upper_inner >= MIN_MOVED_PX,
        "{what}: the moving part covers only {upper_inner} checked pixels"
    );
}

/// Asserts that the moving part left pixels `before` covered (now clear) and covers pixels
/// that were clear: the picture moved where the inputs say, not only somewhere.
fn assert_moved(
    what: &str,
    (frame_before, before): (&CapturedFrame, &Silhouette),
    (frame_after, after): (&CapturedFrame, &Silhouette),
) {
    let mut vacated = 0;
    let mut gained = 0;
    for (x, y, pixel_after) in frame_after.pixels() {
        let centre = pixel_centre(x, y);
        let pixel_before = frame_before.pixel(x, y).expect("frames of one size");
        if before.upper.inside_by(centre, EDGE_TOLERANCE_PX) && after.is_clear(centre) {
            vacated += 1;
            assert!(
                is_covered(pixel_before) && is_clear(pixel_after),
                "{what}: ({x}, {y}) should be vacated: {pixel_before:?} then {pixel_after:?}"
            );
        }
        if after.upper.inside_by(centre, EDGE_TOLERANCE_PX) && before.is_clear(centre) {
            gained += 1;
            assert!(
                is_clear(pixel_before) && is_covered(pixel_after),
                "{what}: ({x}, {y}) should be newly covered: {pixel_before:?} then \
                 {pixel_after:?}"
            );
        }
    }
    assert!(
        vacated >= MIN_MOVED_PX && gained >= MIN_MOVED_PX,
        "{what}: the predicted move vacates {vacated} and covers {gained} pixels \
         (want {MIN_MOVED_PX} each): the poses are too alike to tell"
    );
}

/// A perspective camera above and to the side of every pose, so that the boxes' tops and
/// sides show and the projection is not a plain scaling.
fn view_of(column: &Column, poses: &[PartTransforms]) -> View {
    let points: Vec<Vec3> = poses
        .iter()
        .flat_map(|pose| column.posed_positions(pose))
        .collect();
    let (min, max) = points
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let centre = (min + max) * 0.5;
    let view = View::perspective(centre + Vec3::new(1.0, 0.8, 3.7), centre, SIZE);
    for point in points {
        let pixel = project(&view, point);
        let margin = 4.0;
        assert!(
            pixel.cmpge(Vec2::splat(margin)).all()
                && pixel.cmple(Vec2::splat(SIZE as f32 - margin)).all(),
            "the camera frames every pose: {point} lands at {pixel}"
        );
    }
    view
}

/// Runs frames until `entity` carries the style `S`, the tone volumes are built and, when
/// the style reads curvature, the analysis has written it into `mesh`.
fn wait_until_styled<S: XToonStyle + Default>(
    renderer: &mut HeadlessRenderer,
    entity: Entity,
    mesh: &Handle<Mesh>,
) {
    let needs_curvature = reads_curvature::<S>();
    let start = Instant::now();
    loop {
        renderer.update();
        let world = renderer.world_mut();
        let styled = world
            .get::<AppliedStyle>(entity)
            .is_some_and(|applied| applied.style() == S::default().name());
        let volumes_built = !world.resource::<ToneVolumeLibrary>().is_building();
        let analysed = !needs_curvature || curvature(world, mesh).is_some();
        if styled && volumes_built && analysed {
            return;
        }
        assert!(
            start.elapsed() < WAIT,
            "not ready after {WAIT:?}: styled {styled}, tone volumes built {volumes_built}, \
             curvature written {analysed}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn reads_curvature<S: XToonStyle + Default>() -> bool {
    S::default().needs().contains(GeometryNeeds::CURVATURE)
}

fn curvature(world: &World, mesh: &Handle<Mesh>) -> Option<Vec<f32>> {
    match world
        .resource::<Assets<Mesh>>()
        .get(mesh)?
        .attribute(ATTRIBUTE_CURVATURE)?
    {
        VertexAttributeValues::Float32(values) => Some(values.clone()),
        _ => None,
    }
}

/// The curvature the plugin's default analysis computes for the column at `positions`.
fn analysed_curvature(column: &Column, positions: &[Vec3]) -> Vec<f32> {
    analyze_geometry(
        positions,
        Some(&column.indices),
        GeometryNeeds::CURVATURE,
        &AnalysisSettings::default().options,
    )
    .expect("the column can be analysed")
    .get(Quantity::Curvature)
    .expect("curvature was asked for")
    .to_vec()
}

/// The analysis reads the mesh asset, which keeps the bind pose: its curvature is the bind
/// pose's and stays put while the pose (on the GPU only) changes. The posed column's own
/// curvature differs, so this would notice an analysis of the posed shape.
fn assert_analysis_uses_the_bind_pose(
    what: &str,
    column: &Column,
    posed: &PartTransforms,
    first_pose: &[f32],
    last_pose: &[f32],
) {
    let bind = analysed_curvature(column, &column.positions);
    let differs = |a: &[f32], b: &[f32]| {
        a.len() != b.len() || a.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-4)
    };
    assert!(
        !differs(first_pose, &bind),
        "{what}: the mesh's curvature is the bind pose's"
    );
    assert_eq!(
        first_pose, last_pose,
        "{what}: the curvature does not change with the pose"
    );
    let posed = analysed_curvature(column, &column.posed_positions(posed));
    assert!(
        differs(&posed, &bind),
        "{what}: the posed column's curvature should differ from the bind pose's, or this \
         check proves nothing"
    );
}

/// How a test animates the column: the mesh it draws, what drives it and its poses.
trait Animation: Send + 'static {
    /// Bind pose to world per part, for each pose in order.
    fn poses(&self) -> Vec<PartTransforms>;
    /// What pose `index` is, for messages and saved frames.
    fn label(&self, index: usize) -> String;
    fn mesh(&self, column: &Column) -> Mesh;
    /// Spawns the mesh entity with `style` (and whatever drives it) in pose 0.
    fn spawn(&mut self, world: &mut World, mesh: Handle<Mesh>, style: impl Bundle) -> Entity;
    fn set_pose(&self, world: &mut World, entity: Entity, index: usize);
}

/// Joint 0 stays at the origin.
const JOINT_0: Transform = Transform::IDENTITY;

/// Two joints: joint 0 holds the lower part, joint 1 (its child, at [`PIVOT`]) the upper.
struct Skin {
    /// Joint 1's transform relative to joint 0, per pose; the first is the bind pose.
    joint_1_poses: Vec<Transform>,
    joint_1: Option<Entity>,
}

impl Skin {
    /// The bind pose, then joint 1 bent 90° about +z (the upper part swings over to −x).
    fn bending() -> Skin {
        let bind = Transform::from_translation(PIVOT);
        Skin {
            joint_1_poses: vec![bind, bind.with_rotation(Quat::from_rotation_z(FRAC_PI_2))],
            joint_1: None,
        }
    }

    /// Each joint's world matrix in the bind pose, inverted: what maps the mesh into the
    /// joint's space.
    fn inverse_bindposes(&self) -> [Mat4; 2] {
        let joint_0 = JOINT_0.to_matrix();
        [
            joint_0.inverse(),
            (joint_0 * self.joint_1_poses[0].to_matrix()).inverse(),
        ]
    }
}

impl Animation for Skin {
    fn poses(&self) -> Vec<PartTransforms> {
        let [lower_bind, upper_bind] = self.inverse_bindposes();
        let joint_0 = JOINT_0.to_matrix();
        self.joint_1_poses
            .iter()
            .map(|joint_1| PartTransforms {
                lower: joint_0 * lower_bind,
                upper: joint_0 * joint_1.to_matrix() * upper_bind,
            })
            .collect()
    }

    fn label(&self, index: usize) -> String {
        format!("pose{index}")
    }

    fn mesh(&self, column: &Column) -> Mesh {
        column.skinned_mesh()
    }

    fn spawn(&mut self, world: &mut World, mesh: Handle<Mesh>, style: impl Bundle) -> Entity {
        let inverse_bindposes = world
            .resource_mut::<Assets<SkinnedMeshInverseBindposes>>()
            .add(self.inverse_bindposes().to_vec());
        let joint_0 = world.spawn(JOINT_0).id();
        let joint_1 = world.spawn((self.joint_1_poses[0], ChildOf(joint_0))).id();
        self.joint_1 = Some(joint_1);
        world
            .spawn((
                Mesh3d(mesh),
                SkinnedMesh {
                    inverse_bindposes,
                    joints: vec![joint_0, joint_1],
                },
                DynamicSkinnedMeshBounds,
                style,
            ))
            .id()
    }

    fn set_pose(&self, world: &mut World, _: Entity, index: usize) {
        let joint_1 = self.joint_1.expect("spawned");
        *world.get_mut::<Transform>(joint_1).expect("joint 1") = self.joint_1_poses[index];
    }
}

/// One morph target moving the upper part by [`MORPH_OFFSET`], on an entity that is tilted
/// (about the view axis, so that it shows) and lifted: the prediction has to apply the
/// target in the mesh's own space, before the entity's transform.
struct Morph {
    weights: Vec<f32>,
}

impl Morph {
    fn entity_transform() -> Transform {
        Transform::from_xyz(0.0, -0.2, 0.0).with_rotation(Quat::from_rotation_z(0.3))
    }
}

impl Animation for Morph {
    fn poses(&self) -> Vec<PartTransforms> {
        let world = Morph::entity_transform().to_matrix();
        self.weights
            .iter()
            .map(|weight| PartTransforms {
                lower: world,
                upper: world * Mat4::from_translation(weight * MORPH_OFFSET),
            })
            .collect()
    }

    fn label(&self, index: usize) -> String {
        format!("weight{}", self.weights[index])
    }

    fn mesh(&self, column: &Column) -> Mesh {
        column.morph_mesh()
    }

    fn spawn(&mut self, world: &mut World, mesh: Handle<Mesh>, style: impl Bundle) -> Entity {
        world
            .spawn((
                Mesh3d(mesh),
                MeshMorphWeights::Value {
                    weights: vec![self.weights[0]],
                },
                Morph::entity_transform(),
                style,
            ))
            .id()
    }

    fn set_pose(&self, world: &mut World, entity: Entity, index: usize) {
        *world
            .get_mut::<MeshMorphWeights>(entity)
            .expect("morph weights") = MeshMorphWeights::Value {
            weights: vec![self.weights[index]],
        };
    }
}

/// When the style's tone volume becomes usable, relative to the mesh's first frame.
#[derive(Clone, Copy, Debug)]
enum VolumeTiming {
    /// Built before the mesh is spawned, so the material is ready when the mesh first draws.
    BuiltFirst,
    /// Inserted [`LATE_FRAMES`] frames after the style applies, and the material touched,
    /// as the plugin's library does with a preset in a new app (built on a background
    /// thread).
    ArrivesLate,
}

const LATE_FRAMES: usize = 5;

/// Builds `S`'s default tone volume in the plugin's library and waits for it. The shared
/// renderer keeps the volumes it built, so without this the first test to use a preset
/// would see it arrive late and the others would not.
fn build_tone_volume_first<S: XToonStyle + Default>(renderer: &mut HeadlessRenderer) {
    let source = S::default().volume_source();
    renderer
        .world_mut()
        .resource_scope(|world, mut library: Mut<ToneVolumeLibrary>| {
            library.handle(source, world.resource::<Assets<Image>>());
        });
    let start = Instant::now();
    while renderer
        .world_mut()
        .resource::<ToneVolumeLibrary>()
        .is_building()
    {
        assert!(start.elapsed() < WAIT, "the tone volume was never built");
        renderer.update();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Renders `animation` styled with `S` at each of its poses and checks each frame's
/// silhouette, the move from the first pose to the last and, for styles that read
/// curvature, that the analysis used the bind pose.
fn check_animation<S: XToonStyle + Default, A: Animation>(
    test: &str,
    mut animation: A,
    volume_timing: VolumeTiming,
) {
    let name = test.to_owned();
    with_styled_renderer(test, move |renderer| {
        let column = Column::new();
        let poses = animation.poses();
        let view = view_of(&column, &poses);
        let target = renderer.add_render_target(SIZE, SIZE);
        view.spawn(renderer.world_mut(), &target);

        let mut style = S::default();
        let late_volume = match volume_timing {
            VolumeTiming::BuiltFirst => {
                build_tone_volume_first::<S>(renderer);
                None
            }
            VolumeTiming::ArrivesLate => {
                let handle = renderer
                    .world_mut()
                    .resource::<Assets<Image>>()
                    .reserve_handle();
                style.set_tone_volume(Some(handle.clone()));
                Some(handle)
            }
        };
        let world = renderer.world_mut();
        let mesh = world
            .resource_mut::<Assets<Mesh>>()
            .add(animation.mesh(&column));
        let entity = animation.spawn(world, mesh.clone(), style);
        if let Some(handle) = late_volume {
            for _ in 0..LATE_FRAMES {
                renderer.update();
            }
            let world = renderer.world_mut();
            let volume = S::default().volume_source().volume().to_image();
            world
                .resource_mut::<Assets<Image>>()
                .insert(handle.id(), volume)
                .expect("the reserved handle takes the volume");
            // What the plugin does when a preset's volume arrives: touch the materials
            // bound to it, so that they are prepared again with it.
            let material = world
                .get::<AppliedStyle>(entity)
                .expect("styled while the volume was missing")
                .material()
                .clone();
            let _ = world
                .resource_mut::<Assets<XToonMaterial>>()
                .get_mut(&material);
        }
        wait_until_styled::<S>(renderer, entity, &mesh);
        let first_curvature = reads_curvature::<S>()
            .then(|| curvature(renderer.world_mut(), &mesh).expect("analysed"));

        let mut frames = Vec::new();
        for (index, pose) in poses.iter().enumerate() {
            animation.set_pose(renderer.world_mut(), entity, index);
            let frame = renderer.capture(&target).expect("rendered");
            let label = animation.label(index);
            maybe_save(&frame, &format!("{name}-{label}"));
            let silhouette = Column::silhouette(&view, pose);
            assert_silhouette(&format!("{name}, {label}"), &frame, &silhouette);
            frames.push((frame, silhouette));
        }
        let (first, last) = (&frames[0], &frames[frames.len() - 1]);
        assert_moved(
            &format!("{name}, from the first pose to the last"),
            (&first.0, &first.1),
            (&last.0, &last.1),
        );

        if let Some(first) = first_curvature {
            let last = curvature(renderer.world_mut(), &mesh).expect("the curvature stays");
            let last_pose = &poses[poses.len() - 1];
            assert_analysis_uses_the_bind_pose(&name, &column, last_pose, &first, &last);
        }
    });
}

/// Weights 0, ½ and 1: the half weight checks that the offset scales, not only switches.
fn morph_weights() -> Morph {
    Morph {
        weights: vec![0.0, 0.5, 1.0],
    }
}

#[test]
fn skinned_mesh_follows_the_joints_under_plain_toon() {
    // The preset arriving after the mesh first draws, as in a new app.
    check_animation::<PlainToon, _>(
        "skinned_plain_toon",
        Skin::bending(),
        VolumeTiming::ArrivesLate,
    );
}

#[test]
fn skinned_mesh_follows_the_joints_under_curvature_silhouette() {
    check_animation::<CurvatureSilhouette, _>(
        "skinned_curvature_silhouette",
        Skin::bending(),
        VolumeTiming::BuiltFirst,
    );
}

#[test]
fn morph_target_moves_the_mesh_under_plain_toon() {
    check_animation::<PlainToon, _>(
        "morph_plain_toon",
        morph_weights(),
        VolumeTiming::BuiltFirst,
    );
}

#[test]
fn morph_target_moves_the_mesh_under_curvature_silhouette() {
    check_animation::<CurvatureSilhouette, _>(
        "morph_curvature_silhouette",
        morph_weights(),
        VolumeTiming::BuiltFirst,
    );
}

/// Bevy 0.19.1 never applies the morph weights of a mesh whose material could not be
/// prepared when the mesh first appeared (here: its tone volume arrived later); a
/// `StandardMaterial` whose texture arrives late behaves the same. The mesh stays in its
/// bind shape until something re-extracts it (a changed transform or mesh layout). With
/// the plugin, this hits the first morph mesh styled with a preset in a new app.
#[test]
#[ignore = "fails: Bevy 0.19.1 leaves a morph mesh unmorphed when its material becomes \
            ready after the mesh first appears (the plugin's presets do, in a new app)"]
fn morph_target_moves_the_mesh_when_the_tone_volume_arrives_late() {
    check_animation::<PlainToon, _>(
        "morph_plain_toon_late_volume",
        morph_weights(),
        VolumeTiming::ArrivesLate,
    );
}

/// The predictions rest on `View::project` inverting `View::ray`, which the material tests
/// check against the GPU.
#[test]
fn projection_inverts_the_pixel_rays() {
    let perspective = View::perspective(Vec3::new(1.0, 2.0, 4.0), Vec3::new(-0.3, 1.0, 0.0), SIZE);
    let orthographic = View {
        lens: Lens::Orthographic { height: 3.0 },
        ..perspective
    };
    for view in [perspective, orthographic] {
        for (x, y) in [(0, 0), (17, 90), (64, 64), (127, 3)] {
            let (origin, direction) = view.ray(x, y);
            for distance in [1.0, 3.5, 9.0] {
                let pixel = project(&view, origin + direction * distance);
                assert!(
                    pixel.distance(pixel_centre(x, y)) < 1e-3,
                    "{:?}: pixel ({x}, {y}) at distance {distance} projects to {pixel}",
                    view.lens
                );
            }
        }
    }
}

#[test]
fn footprint_distances_have_the_right_sign() {
    let square = Footprint::hull(
        [
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 10.0),
            (0.0, 10.0),
            (5.0, 5.0),
        ]
        .map(|(x, y)| Vec2::new(x, y)),
    );
    assert_eq!(square.corners.len(), 4, "the inner point is not a corner");
    assert!((square.signed_distance(Vec2::new(5.0, 3.0)) + 3.0).abs() < 1e-5);
    assert!((square.signed_distance(Vec2::new(13.0, 5.0)) - 3.0).abs() < 1e-5);
    assert!(square.inside_by(Vec2::new(2.5, 2.5), 2.0));
    assert!(!square.inside_by(Vec2::new(1.5, 5.0), 2.0));
    assert!(square.outside_by(Vec2::new(5.0, -2.5), 2.0));
}
