//! Styles dress each mesh's own `StandardMaterial` (issue #11), headless: which material
//! every mesh gets, how many exist, and how they follow their sources.

mod plugin_support;

use bevy::prelude::*;
use bevy_xtoon::material::XToonMaterial;
use bevy_xtoon::style::{
    AppliedStyle, DebugQuantity, GeometryDebugView, OutFocusing, PlainToon, StashedStandardMaterial,
};
use plugin_support::{add_mesh, app, run_frames};

fn app_with_standard_materials() -> App {
    let mut app = app();
    // What PbrPlugin registers; the style systems dress meshes only where it exists.
    app.init_asset::<StandardMaterial>();
    app
}

fn quad_mesh(app: &mut App) -> Handle<Mesh> {
    add_mesh(app, Rectangle::new(1.0, 1.0).mesh().build())
}

fn applied(app: &App, entity: Entity) -> Handle<XToonMaterial> {
    app.world()
        .get::<AppliedStyle>(entity)
        .expect("styled")
        .material()
        .clone()
}

fn material(app: &App, handle: &Handle<XToonMaterial>) -> XToonMaterial {
    app.world()
        .resource::<Assets<XToonMaterial>>()
        .get(handle)
        .expect("material exists")
        .clone()
}

/// An orange `StandardMaterial` with a base colour texture (and `extra` fields), as a
/// textured asset's: the texture and the material.
fn add_textured_material(
    app: &mut App,
    extra: StandardMaterial,
) -> (Handle<Image>, Handle<StandardMaterial>) {
    let texture = app
        .world_mut()
        .resource_mut::<Assets<Image>>()
        .add(Image::default());
    let material = app
        .world_mut()
        .resource_mut::<Assets<StandardMaterial>>()
        .add(StandardMaterial {
            base_color: Color::linear_rgb(0.8, 0.4, 0.1),
            base_color_texture: Some(texture.clone()),
            ..extra
        });
    (texture, material)
}

#[test]
fn a_thousand_entities_of_one_asset_share_one_dressed_material() {
    let mut app = app_with_standard_materials();
    let mesh = quad_mesh(&mut app);
    let (texture, fur) = add_textured_material(
        &mut app,
        StandardMaterial {
            emissive: LinearRgba::rgb(0.0, 0.2, 0.0),
            ..default()
        },
    );
    let tint = Color::linear_rgb(0.5, 1.0, 1.0);
    let mut meshes = Vec::new();
    for _ in 0..1000 {
        // As a glTF scene: the style on the root, the mesh on a child.
        let child = app
            .world_mut()
            .spawn((Mesh3d(mesh.clone()), MeshMaterial3d(fur.clone())))
            .id();
        app.world_mut()
            .spawn((
                Transform::default(),
                PlainToon {
                    base_color: tint,
                    ..default()
                },
            ))
            .add_child(child);
        meshes.push(child);
    }
    run_frames(&mut app, 2);
    let first = applied(&app, meshes[0]);
    assert!(meshes.iter().all(|e| applied(&app, *e) == first));
    let styled = app.world().resource::<Assets<XToonMaterial>>().len();
    assert_eq!(styled, 2, "the style's material and one dressed material");
    let dressed = material(&app, &first);
    let base = dressed.base_color.to_linear();
    assert!((base.red - 0.4).abs() < 1e-6 && (base.green - 0.4).abs() < 1e-6);
    assert!((base.blue - 0.1).abs() < 1e-6, "tint × asset colour");
    assert_eq!(dressed.base_color_texture, Some(texture));
    // Alpha carries StandardMaterial's `emissive_exposure_weight` (0 by default).
    assert_eq!(dressed.emissive, LinearRgba::new(0.0, 0.2, 0.0, 0.0));
    assert!(
        app.world()
            .get::<MeshMaterial3d<StandardMaterial>>(meshes[0])
            .is_none()
    );
}

#[test]
fn dressed_materials_follow_their_source_and_removal_restores_it() {
    let mut app = app_with_standard_materials();
    let mesh = quad_mesh(&mut app);
    let mut standard = app.world_mut().resource_mut::<Assets<StandardMaterial>>();
    let red = standard.add(StandardMaterial::from_color(Color::linear_rgb(
        1.0, 0.0, 0.0,
    )));
    let glass = standard.add(StandardMaterial {
        base_color: Color::linear_rgba(0.0, 0.0, 1.0, 0.5),
        alpha_mode: AlphaMode::Mask(0.3),
        ..default()
    });
    let root = app
        .world_mut()
        .spawn((Transform::default(), PlainToon::default()))
        .id();
    let body = app
        .world_mut()
        .spawn((
            Mesh3d(mesh.clone()),
            MeshMaterial3d(red.clone()),
            ChildOf(root),
        ))
        .id();
    let window = app
        .world_mut()
        .spawn((Mesh3d(mesh), MeshMaterial3d(glass.clone()), ChildOf(root)))
        .id();
    run_frames(&mut app, 2);
    let body_material = applied(&app, body);
    assert_ne!(
        body_material,
        applied(&app, window),
        "two sources, two materials"
    );
    assert_eq!(
        material(&app, &applied(&app, window)).alpha_mode,
        AlphaMode::Mask(0.3)
    );
    // Blended glass under an opaque style blends as Bevy's transparent pass does: no depth.
    app.world_mut()
        .resource_mut::<Assets<StandardMaterial>>()
        .get_mut(&glass)
        .expect("glass")
        .alpha_mode = AlphaMode::Blend;
    run_frames(&mut app, 2);
    let blended = material(&app, &applied(&app, window));
    assert_eq!(blended.alpha_mode, AlphaMode::Blend);
    assert!(!blended.blend_depth_write);

    // The asset changes at run time: the styled material follows.
    app.world_mut()
        .resource_mut::<Assets<StandardMaterial>>()
        .get_mut(&red)
        .expect("red")
        .base_color = Color::linear_rgb(0.0, 1.0, 0.0);
    run_frames(&mut app, 2);
    let followed = material(&app, &applied(&app, body)).base_color.to_linear();
    assert_eq!((followed.red, followed.green), (0.0, 1.0));

    // A blending style keeps its own alpha mode.
    app.world_mut()
        .entity_mut(root)
        .remove::<PlainToon>()
        .insert(OutFocusing::default());
    run_frames(&mut app, 2);
    assert_eq!(
        material(&app, &applied(&app, window)).alpha_mode,
        AlphaMode::Blend
    );
    assert!(
        material(&app, &applied(&app, window)).blend_depth_write,
        "out-focusing keeps its depth writes"
    );
    assert!(app.world().get::<StashedStandardMaterial>(window).is_some());

    // Unstyled: the original materials come back.
    app.world_mut().entity_mut(root).remove::<OutFocusing>();
    run_frames(&mut app, 2);
    for (entity, source) in [(body, &red), (window, &glass)] {
        assert_eq!(
            app.world()
                .get::<MeshMaterial3d<StandardMaterial>>(entity)
                .map(|m| &m.0),
            Some(source)
        );
        assert!(
            app.world()
                .get::<MeshMaterial3d<XToonMaterial>>(entity)
                .is_none()
        );
    }
}

#[test]
fn the_debug_view_shows_its_quantity_unmixed_with_the_asset() {
    let mut app = app_with_standard_materials();
    let mesh = quad_mesh(&mut app);
    let (_, own) = add_textured_material(&mut app, StandardMaterial::default());
    let entity = app
        .world_mut()
        .spawn((
            Mesh3d(mesh),
            MeshMaterial3d(own.clone()),
            GeometryDebugView::new(DebugQuantity::Curvature),
        ))
        .id();
    run_frames(&mut app, 2);
    let shown = material(&app, &applied(&app, entity));
    assert_eq!(shown.base_color_texture, None);
    assert_eq!(shown.base_color, Color::WHITE);
    // Its own material still comes back when the view is removed.
    app.world_mut()
        .entity_mut(entity)
        .remove::<GeometryDebugView>();
    run_frames(&mut app, 2);
    assert_eq!(
        app.world()
            .get::<MeshMaterial3d<StandardMaterial>>(entity)
            .map(|m| &m.0),
        Some(&own)
    );
}
