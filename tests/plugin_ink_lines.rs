//! Ink lines in a headless app (no GPU): which mesh entities get line parts, what the parts
//! carry, one ink mesh per mesh asset, curvature only when lines ask for it, and bad settings
//! and bad meshes without a panic.

mod plugin_support;

use bevy::asset::RenderAssetUsages;
use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::mesh::{PrimitiveTopology, VertexAttributeValues};
use bevy::prelude::*;
use bevy_xtoon::analysis::{GeometryNeeds, MeshAnalysisRegistry};
use bevy_xtoon::ink::material::{ATTRIBUTE_INK, InkGeometry, InkLineMaterial};
use bevy_xtoon::ink::{DEFAULT_INK, InkLineAssets, InkLinePart, InkLines, NoInkLines};
use bevy_xtoon::material::{ATTRIBUTE_CURVATURE, XToonMaterial};
use plugin_support::{WAIT, add_mesh, app, run_frames, update_until};

fn cube(app: &mut App) -> Handle<Mesh> {
    add_mesh(app, Cuboid::default().mesh().build())
}

/// The line parts under `owner`, sorted hull first.
fn parts(app: &mut App, owner: Entity) -> Vec<(InkGeometry, Option<Handle<Mesh>>, Entity)> {
    let world = app.world_mut();
    let mut found: Vec<_> = world
        .query::<(Entity, &InkLinePart, Option<&Mesh3d>)>()
        .iter(world)
        .filter(|(_, part, _)| part.owner == owner)
        .map(|(entity, part, mesh)| (part.geometry, mesh.map(|m| m.0.clone()), entity))
        .collect();
    found.sort_by_key(|(geometry, ..)| *geometry == InkGeometry::FeatureEdges);
    found
}

/// An app with one cube under the default lines, built.
fn lined_cube() -> (App, Entity) {
    let mut app = app();
    let mesh = cube(&mut app);
    let owner = app
        .world_mut()
        .spawn((Mesh3d(mesh), InkLines::default()))
        .id();
    settle(&mut app);
    (app, owner)
}

fn built(app: &mut App) -> bool {
    !app.world().resource::<InkLineAssets>().is_building()
}

fn settle(app: &mut App) {
    assert!(
        update_until(app, built),
        "the ink meshes were not built within {WAIT:?}"
    );
    run_frames(app, 2);
}

#[test]
fn a_lined_mesh_gets_a_hull_and_edges_that_go_with_the_lines() {
    let mut app = app();
    let mesh = cube(&mut app);
    let owner = app
        .world_mut()
        .spawn((Mesh3d(mesh.clone()), InkLines::default()))
        .id();
    settle(&mut app);
    let found = parts(&mut app, owner);
    assert_eq!(
        found.iter().map(|(g, ..)| *g).collect::<Vec<_>>(),
        [InkGeometry::SilhouetteHull, InkGeometry::FeatureEdges]
    );
    let meshes = app.world().resource::<Assets<Mesh>>();
    let hull = meshes
        .get(found[0].1.as_ref().expect("the hull has a mesh"))
        .unwrap();
    assert!(hull.attribute(ATTRIBUTE_INK).is_some());
    assert_eq!(hull.count_vertices(), 24);
    let edges = meshes
        .get(found[1].1.as_ref().expect("the edges have a mesh"))
        .unwrap();
    assert_eq!(edges.count_vertices(), 12 * 4, "a quad per cube edge");
    for (_, _, part) in &found {
        assert_eq!(
            app.world().get::<ChildOf>(*part).map(ChildOf::parent),
            Some(owner)
        );
    }

    // Silhouettes only: the edge part goes.
    app.world_mut().entity_mut(owner).insert(InkLines {
        crease_angle: None,
        ..default()
    });
    settle(&mut app);
    let found = parts(&mut app, owner);
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].0, InkGeometry::SilhouetteHull);

    app.world_mut().entity_mut(owner).remove::<InkLines>();
    run_frames(&mut app, 2);
    assert!(parts(&mut app, owner).is_empty());
    assert_eq!(app.world().resource::<InkLineAssets>().mesh_count(), 0);
}

#[test]
fn the_nearest_decider_wins_and_no_ink_lines_opts_out() {
    let mut app = app();
    let mesh = cube(&mut app);
    let world = app.world_mut();
    let root = world
        .spawn((Transform::default(), InkLines::default()))
        .id();
    let inked = world.spawn((Mesh3d(mesh.clone()), ChildOf(root))).id();
    let opted_out = world
        .spawn((Mesh3d(mesh.clone()), NoInkLines, ChildOf(root)))
        .id();
    let group = world
        .spawn((Transform::default(), NoInkLines, ChildOf(root)))
        .id();
    let under_group = world.spawn((Mesh3d(mesh.clone()), ChildOf(group))).id();
    let red = InkLines::default().with_color(Color::srgb(1.0, 0.0, 0.0));
    let back_in = world
        .spawn((Mesh3d(mesh.clone()), red, ChildOf(group)))
        .id();
    settle(&mut app);
    assert_eq!(parts(&mut app, inked).len(), 2);
    assert!(parts(&mut app, opted_out).is_empty());
    assert!(parts(&mut app, under_group).is_empty());
    let back = parts(&mut app, back_in);
    assert_eq!(back.len(), 2);
    let material = app
        .world()
        .get::<MeshMaterial3d<InkLineMaterial>>(back[0].2)
        .unwrap()
        .0
        .clone();
    let color = app
        .world()
        .resource::<Assets<InkLineMaterial>>()
        .get(&material)
        .unwrap()
        .color;
    assert_eq!(color, Color::srgb(1.0, 0.0, 0.0).to_linear());

    // Removing the opt-out gives the group's mesh its lines.
    app.world_mut().entity_mut(group).remove::<NoInkLines>();
    settle(&mut app);
    assert_eq!(parts(&mut app, under_group).len(), 2);
}

#[test]
fn entities_sharing_a_mesh_share_one_ink_mesh() {
    let mut app = app();
    let mesh = cube(&mut app);
    let owners: Vec<Entity> = (0..10)
        .map(|i| {
            app.world_mut()
                .spawn((
                    Mesh3d(mesh.clone()),
                    Transform::from_xyz(i as f32, 0.0, 0.0),
                    InkLines::default(),
                ))
                .id()
        })
        .collect();
    settle(&mut app);
    assert_eq!(app.world().resource::<InkLineAssets>().mesh_count(), 1);
    let hulls: Vec<_> = owners
        .iter()
        .map(|&owner| parts(&mut app, owner)[0].1.clone().expect("built"))
        .collect();
    assert!(hulls.windows(2).all(|pair| pair[0] == pair[1]));
    // Different crease settings on the same mesh are a second entry.
    app.world_mut().spawn((
        Mesh3d(mesh),
        InkLines {
            crease_angle: Some(80.0),
            ..default()
        },
    ));
    settle(&mut app);
    assert_eq!(app.world().resource::<InkLineAssets>().mesh_count(), 2);
}

#[test]
fn curvature_is_computed_only_for_weighted_lines() {
    let mut app = app();
    let plain_mesh = add_mesh(&mut app, Sphere::new(1.0).mesh().ico(3).unwrap());
    let weighted_mesh = add_mesh(&mut app, Sphere::new(1.0).mesh().ico(3).unwrap());
    app.world_mut()
        .spawn((Mesh3d(plain_mesh.clone()), InkLines::default()));
    let weighted = app
        .world_mut()
        .spawn((
            Mesh3d(weighted_mesh.clone()),
            InkLines::curvature_weighted(),
        ))
        .id();
    let has_curvature = |app: &App, mesh: &Handle<Mesh>| {
        app.world()
            .resource::<Assets<Mesh>>()
            .get(mesh)
            .is_some_and(|m| m.attribute(ATTRIBUTE_CURVATURE).is_some())
    };
    assert!(
        update_until(&mut app, |app| has_curvature(app, &weighted_mesh)
            && built(app)),
        "the weighted mesh was not analysed"
    );
    settle(&mut app);
    let registry = app.world().resource::<MeshAnalysisRegistry>();
    assert!(
        registry
            .needs(weighted_mesh.id())
            .contains(GeometryNeeds::CURVATURE)
    );
    assert!(registry.needs(plain_mesh.id()).is_empty());
    assert!(!has_curvature(&app, &plain_mesh), "nothing asked for it");
    // The hull was rebuilt with the curvature once it arrived.
    let hull = parts(&mut app, weighted)[0].1.clone().unwrap();
    assert!(has_curvature(&app, &hull));
}

#[test]
fn blended_meshes_get_no_lines() {
    let mut app = app();
    let mesh = cube(&mut app);
    let mut material = XToonMaterial::new(Handle::default());
    material.alpha_mode = AlphaMode::Blend;
    let blended = app
        .world_mut()
        .resource_mut::<Assets<XToonMaterial>>()
        .add(material);
    let opaque = app
        .world_mut()
        .resource_mut::<Assets<XToonMaterial>>()
        .add(XToonMaterial::new(Handle::default()));
    let see_through = app
        .world_mut()
        .spawn((
            Mesh3d(mesh.clone()),
            MeshMaterial3d(blended),
            InkLines::default(),
        ))
        .id();
    let solid = app
        .world_mut()
        .spawn((
            Mesh3d(mesh),
            MeshMaterial3d(opaque.clone()),
            InkLines::default(),
        ))
        .id();
    settle(&mut app);
    assert!(parts(&mut app, see_through).is_empty());
    assert_eq!(parts(&mut app, solid).len(), 2);
    // Switching the material to an opaque one brings the lines.
    app.world_mut()
        .entity_mut(see_through)
        .insert(MeshMaterial3d(opaque));
    settle(&mut app);
    assert_eq!(parts(&mut app, see_through).len(), 2);
}

#[test]
fn bad_settings_are_clamped_without_a_panic() {
    let mut app = app();
    let mesh = cube(&mut app);
    let world = app.world_mut();
    let no_width = world
        .spawn((Mesh3d(mesh.clone()), InkLines::default().with_width(-3.0)))
        .id();
    let nan_width = world
        .spawn((
            Mesh3d(mesh.clone()),
            InkLines::default().with_width(f32::NAN),
        ))
        .id();
    let nan_color = world
        .spawn((
            Mesh3d(mesh.clone()),
            InkLines::default().with_color(Color::srgb(f32::NAN, 0.0, 0.0)),
        ))
        .id();
    let zero_angle = world
        .spawn((
            Mesh3d(mesh.clone()),
            InkLines {
                crease_angle: Some(0.0),
                curvature_weight: Some(bevy_xtoon::ink::CurvatureWeight {
                    flat: f32::NAN,
                    curved: -1.0,
                }),
                ..default()
            },
        ))
        .id();
    settle(&mut app);
    assert!(parts(&mut app, no_width).is_empty());
    assert!(parts(&mut app, nan_width).is_empty());
    let material_of = |app: &mut App, part: Entity| {
        let handle = app
            .world()
            .get::<MeshMaterial3d<InkLineMaterial>>(part)
            .unwrap()
            .0
            .clone();
        app.world()
            .resource::<Assets<InkLineMaterial>>()
            .get(&handle)
            .unwrap()
            .clone()
    };
    let colored = parts(&mut app, nan_color);
    assert_eq!(
        material_of(&mut app, colored[0].2).color,
        DEFAULT_INK.to_linear()
    );
    // A zero threshold is 1°: the cube's twelve edges, not its face diagonals.
    let angled = parts(&mut app, zero_angle);
    let edges = angled[1].1.clone().unwrap();
    let count = app
        .world()
        .resource::<Assets<Mesh>>()
        .get(&edges)
        .unwrap()
        .count_vertices();
    assert_eq!(count, 12 * 4);
    let weighted = material_of(&mut app, angled[0].2);
    assert_eq!((weighted.flat_scale, weighted.curved_scale), (1.0, 0.0));
}

#[test]
fn unusable_meshes_get_empty_parts_and_the_app_goes_on() {
    let mut app = app();
    let mut broken = Cuboid::default().mesh().build();
    if let Some(VertexAttributeValues::Float32x3(positions)) =
        broken.attribute_mut(Mesh::ATTRIBUTE_POSITION)
    {
        positions[3] = [f32::NAN, 0.0, 0.0];
    }
    let broken = add_mesh(&mut app, broken);
    let lines = add_mesh(
        &mut app,
        Mesh::new(PrimitiveTopology::LineList, RenderAssetUsages::default())
            .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, vec![[0.0f32; 3]; 2]),
    );
    let good = cube(&mut app);
    let world = app.world_mut();
    let nan_owner = world.spawn((Mesh3d(broken), InkLines::default())).id();
    let line_owner = world.spawn((Mesh3d(lines), InkLines::default())).id();
    let good_owner = world.spawn((Mesh3d(good), InkLines::default())).id();
    settle(&mut app);
    for owner in [nan_owner, line_owner] {
        assert!(
            parts(&mut app, owner)
                .iter()
                .all(|(_, mesh, _)| mesh.is_none())
        );
    }
    assert!(
        parts(&mut app, good_owner)
            .iter()
            .all(|(_, mesh, _)| mesh.is_some())
    );
}

#[test]
fn parts_of_a_skinned_mesh_share_its_skin() {
    let mut app = app();
    let mut mesh = Cuboid::default().mesh().build();
    let count = mesh.count_vertices();
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_JOINT_INDEX,
        VertexAttributeValues::Uint16x4(vec![[0; 4]; count]),
    );
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_JOINT_WEIGHT,
        vec![[1.0f32, 0.0, 0.0, 0.0]; count],
    );
    let mesh = add_mesh(&mut app, mesh);
    let bindposes = app
        .world_mut()
        .resource_mut::<Assets<SkinnedMeshInverseBindposes>>()
        .add(SkinnedMeshInverseBindposes::from(vec![Mat4::IDENTITY]));
    let joint = app.world_mut().spawn(Transform::default()).id();
    let skin = SkinnedMesh {
        inverse_bindposes: bindposes,
        joints: vec![joint],
    };
    let owner = app
        .world_mut()
        .spawn((Mesh3d(mesh), skin, InkLines::default()))
        .id();
    settle(&mut app);
    let found = parts(&mut app, owner);
    assert_eq!(found.len(), 2);
    for (_, mesh, part) in found {
        let skin = app
            .world()
            .get::<SkinnedMesh>(part)
            .expect("the part is skinned");
        assert_eq!(skin.joints, vec![joint]);
        let mesh = app
            .world()
            .resource::<Assets<Mesh>>()
            .get(&mesh.unwrap())
            .unwrap();
        assert!(mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX).is_some());
        assert!(mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT).is_some());
    }
}

#[test]
fn lines_added_to_a_scene_without_any_reach_meshes_spawned_before() {
    let mut app = app();
    let mesh = cube(&mut app);
    let root = app.world_mut().spawn(Transform::default()).id();
    let child = app.world_mut().spawn((Mesh3d(mesh), ChildOf(root))).id();
    // Frames with no lines anywhere (the system skips its scan).
    run_frames(&mut app, 3);
    assert!(parts(&mut app, child).is_empty());
    app.world_mut().entity_mut(root).insert(InkLines::default());
    settle(&mut app);
    assert_eq!(parts(&mut app, child).len(), 2);
}

#[test]
fn a_new_colour_keeps_the_built_ink_meshes() {
    let (mut app, owner) = lined_cube();
    let before = parts(&mut app, owner)[0].1.clone().expect("built");
    app.world_mut()
        .entity_mut(owner)
        .insert(InkLines::default().with_color(Color::srgb(0.0, 0.0, 1.0)));
    // The parts are new, their mesh is the one already built: no rebuild to wait for.
    run_frames(&mut app, 2);
    assert!(built(&mut app));
    let after = parts(&mut app, owner);
    assert_eq!(after[0].1.as_ref(), Some(&before));
}

#[test]
fn materials_no_owner_uses_are_dropped() {
    let (mut app, owner) = lined_cube();
    let count = |app: &App| app.world().resource::<Assets<InkLineMaterial>>().len();
    // Hull and edges: two materials.
    assert_eq!(count(&app), 2);
    for step in 0..20 {
        let red = step as f32 / 20.0;
        app.world_mut()
            .entity_mut(owner)
            .insert(InkLines::default().with_color(Color::srgb(red, 0.0, 0.0)));
        run_frames(&mut app, 1);
    }
    run_frames(&mut app, 3);
    assert_eq!(
        count(&app),
        2,
        "an animated colour keeps two materials alive"
    );
}

#[test]
fn a_change_the_ink_meshes_do_not_read_starts_no_rebuild() {
    let mut app = app();
    let mesh = cube(&mut app);
    app.world_mut()
        .spawn((Mesh3d(mesh.clone()), InkLines::default()));
    settle(&mut app);
    let builds = |app: &App| app.world().resource::<InkLineAssets>().builds_started();
    assert_eq!(builds(&app), 1);
    let vertices = |app: &App| {
        app.world()
            .resource::<Assets<Mesh>>()
            .get(&mesh)
            .expect("the cube")
            .count_vertices()
    };
    let count = vertices(&app);
    // Saliency arriving (as the analysis adds it) is not copied into the ink meshes.
    app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .get_mut(&mesh)
        .expect("the cube")
        .insert_attribute(
            bevy_xtoon::material::ATTRIBUTE_SALIENCY,
            vec![0.5f32; count],
        );
    run_frames(&mut app, 3);
    assert!(built(&mut app));
    assert_eq!(builds(&app), 1, "saliency alone rebuilt the ink meshes");
    // Nor is curvature, for lines whose width does not follow it (a curvature style's
    // analysis adds it to the mesh).
    app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .get_mut(&mesh)
        .expect("the cube")
        .insert_attribute(ATTRIBUTE_CURVATURE, vec![0.5f32; count]);
    run_frames(&mut app, 3);
    assert!(built(&mut app));
    assert_eq!(builds(&app), 1, "curvature rebuilt unweighted ink meshes");
    // Moved positions are: the hull is built again.
    {
        let mut meshes = app.world_mut().resource_mut::<Assets<Mesh>>();
        let mut cube = meshes.get_mut(&mesh).expect("the cube");
        let Some(VertexAttributeValues::Float32x3(positions)) =
            cube.attribute_mut(Mesh::ATTRIBUTE_POSITION)
        else {
            panic!("the cube has positions");
        };
        for p in positions.iter_mut() {
            p[1] *= 2.0;
        }
    }
    run_frames(&mut app, 1);
    settle(&mut app);
    assert_eq!(
        builds(&app),
        2,
        "moved positions did not rebuild the ink meshes"
    );
}
