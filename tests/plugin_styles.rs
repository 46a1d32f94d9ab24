//! Style components in a headless app: materials follow attach / change / remove, equal
//! styles share a material, styles propagate down hierarchies (including entities spawned
//! later), debug views, reflection.

mod plugin_support;

use bevy::prelude::*;
use bevy::reflect::TypeRegistry;
use bevy_xtoon::analysis::{GeometryNeeds, MeshAnalysisRegistry};
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::material::{XToonMaterial, XToonMaterialUniform, YAxis, ZAxis, codes};
use bevy_xtoon::style::{
    AppliedStyle, CurvatureSilhouette, DebugQuantity, GeometryDebugView, GradationTone,
    OutFocusing, PlainToon, SaliencyHighlight, ScreenTone, StyleMaterials, TonePattern,
    ToneVolumeLibrary, VolumeSource, XToonBacklight, XToonDepth, XToonHighlight, XToonStyle,
};
use bevy_xtoon::volume::Preset;
use plugin_support::*;

fn small_mesh(app: &mut App) -> Handle<Mesh> {
    add_mesh(app, mesh_of(&shapes::uv_sphere(1.0, 16, 8)))
}

fn material_of(app: &App, entity: Entity) -> Option<XToonMaterial> {
    let handle = app.world().get::<MeshMaterial3d<XToonMaterial>>(entity)?;
    app.world()
        .resource::<Assets<XToonMaterial>>()
        .get(&handle.0)
        .cloned()
}

fn material_handle(app: &App, entity: Entity) -> Option<AssetId<XToonMaterial>> {
    app.world()
        .get::<MeshMaterial3d<XToonMaterial>>(entity)
        .map(|m| m.0.id())
}

#[test]
fn attaching_a_style_gives_the_entity_its_material_in_the_same_update() {
    let mut app = app();
    let mesh = small_mesh(&mut app);
    let entity = app
        .world_mut()
        .spawn((
            Mesh3d(mesh),
            SaliencyHighlight {
                base_color: Color::srgb(1.0, 0.5, 0.25),
                saliency_gain: 2.0,
                ..default()
            },
        ))
        .id();
    app.update();
    let material = material_of(&app, entity).expect("styled in one update");
    let uniform = material.uniform();
    assert_eq!(uniform.y_axis.mode, codes::Y_HIGHLIGHT);
    assert_eq!(uniform.z_axis.mode, codes::Z_SALIENCY_HIGHLIGHT);
    assert_eq!(material.z_remap.scale, 2.0);
    assert_eq!(material.base_color, Color::srgb(1.0, 0.5, 0.25));
    let library_handle =
        app.world_mut()
            .resource_scope(|world, mut library: Mut<ToneVolumeLibrary>| {
                library.handle(
                    VolumeSource::Preset(Preset::SaliencyHighlight),
                    world.resource::<Assets<Image>>(),
                )
            });
    assert_eq!(
        material.tone_volume, library_handle,
        "the preset volume by default"
    );
    let applied = app.world().get::<AppliedStyle>(entity).expect("applied");
    assert_eq!(applied.source(), entity);
    assert_eq!(applied.needs(), GeometryNeeds::SALIENCY);
    // The preset is built off the main thread and then stored.
    assert!(update_until(&mut app, |app| {
        app.world()
            .resource::<Assets<Image>>()
            .get(&library_handle)
            .is_some()
    }));
}

#[test]
fn every_style_maps_to_its_axes_and_preset() {
    let volume = Handle::<Image>::default();
    /// What a style reports: its name, its material's uniform, its needs and its volume.
    struct Facts {
        name: &'static str,
        uniform: XToonMaterialUniform,
        needs: GeometryNeeds,
        volume_source: VolumeSource,
    }
    fn facts<S: XToonStyle>(style: S, volume: &Handle<Image>) -> Facts {
        Facts {
            name: style.name(),
            uniform: style.material(volume.clone()).uniform(),
            needs: style.needs(),
            volume_source: style.volume_source(),
        }
    }
    /// A style, its x, y and z axis codes, its preset (`None`: the spectrum) and needs.
    type Case = (Facts, u32, u32, u32, Option<Preset>, GeometryNeeds);
    let cases: Vec<Case> = vec![
        (
            facts(SaliencyHighlight::default(), &volume),
            codes::X_N_DOT_L,
            codes::Y_HIGHLIGHT,
            codes::Z_SALIENCY_HIGHLIGHT,
            Some(Preset::SaliencyHighlight),
            GeometryNeeds::SALIENCY,
        ),
        (
            facts(CurvatureSilhouette::default(), &volume),
            codes::X_N_DOT_L,
            codes::Y_N_DOT_V,
            codes::Z_CURVATURE_N_DOT_V,
            Some(Preset::CurvatureSilhouette),
            GeometryNeeds::CURVATURE,
        ),
        (
            facts(
                ScreenTone {
                    pattern: TonePattern::CrossHatching,
                    ..default()
                },
                &volume,
            ),
            codes::X_SCREEN_X,
            codes::Y_SCREEN_Y,
            codes::Z_TONE_LEVEL,
            Some(Preset::CrossHatching),
            GeometryNeeds::NONE,
        ),
        (
            facts(GradationTone::default(), &volume),
            codes::X_SCREEN_X,
            codes::Y_SCREEN_Y,
            codes::Z_TONE_LEVEL,
            Some(Preset::Gradation),
            GeometryNeeds::NONE,
        ),
        (
            facts(OutFocusing::default(), &volume),
            codes::X_N_DOT_L,
            codes::Y_DEPTH_LINEAR,
            codes::Z_OUT_FOCUS,
            Some(Preset::OutFocus),
            GeometryNeeds::NONE,
        ),
        (
            facts(PlainToon::default(), &volume),
            codes::X_N_DOT_L,
            codes::Y_N_DOT_V,
            codes::Z_CONSTANT,
            Some(Preset::ToonRamp),
            GeometryNeeds::NONE,
        ),
        (
            facts(XToonDepth::default(), &volume),
            codes::X_N_DOT_L,
            codes::Y_DEPTH_LOG,
            codes::Z_CONSTANT,
            Some(Preset::XToonDepth),
            GeometryNeeds::NONE,
        ),
        (
            facts(XToonBacklight::default(), &volume),
            codes::X_N_DOT_L,
            codes::Y_N_DOT_V,
            codes::Z_CONSTANT,
            Some(Preset::XToonBacklight),
            GeometryNeeds::NONE,
        ),
        (
            facts(XToonHighlight::default(), &volume),
            codes::X_N_DOT_L,
            codes::Y_HIGHLIGHT,
            codes::Z_CONSTANT,
            Some(Preset::XToonHighlight),
            GeometryNeeds::NONE,
        ),
        (
            facts(GeometryDebugView::new(DebugQuantity::Saliency), &volume),
            codes::X_N_DOT_L,
            codes::Y_N_DOT_V,
            codes::Z_SALIENCY,
            None,
            GeometryNeeds::SALIENCY,
        ),
    ];
    for (style, x, y, z, preset, needs) in cases {
        let uniform = style.uniform;
        let axes = (
            uniform.x_axis.mode,
            uniform.y_axis.mode,
            uniform.z_axis.mode,
        );
        assert_eq!(axes, (x, y, z), "{}", style.name);
        assert_eq!(style.needs, needs, "{}", style.name);
        match preset {
            Some(preset) => assert_eq!(style.volume_source, VolumeSource::Preset(preset)),
            None => assert!(matches!(style.volume_source, VolumeSource::Spectrum { .. })),
        }
    }
    let highlight = XToonHighlight {
        shininess: 20.0,
        ..default()
    }
    .material(volume.clone());
    assert_eq!(
        (highlight.y_axis, highlight.y_remap.exponent),
        (YAxis::Highlight, 20.0)
    );
    let focus = OutFocusing {
        near: 2.0,
        far: 9.0,
        ..default()
    }
    .material(volume);
    assert_eq!((focus.depth_range.near, focus.depth_range.far), (2.0, 9.0));
    assert_eq!(focus.alpha_mode, AlphaMode::Blend);
}

#[test]
fn equal_styles_share_one_material_and_different_ones_do_not() {
    let mut app = app();
    let mesh = small_mesh(&mut app);
    let a: Vec<Entity> = (0..10)
        .map(|_| {
            app.world_mut()
                .spawn((Mesh3d(mesh.clone()), ScreenTone::default()))
                .id()
        })
        .collect();
    let b = app
        .world_mut()
        .spawn((
            Mesh3d(mesh.clone()),
            ScreenTone {
                tile_px: 12.0,
                ..default()
            },
        ))
        .id();
    app.update();
    let shared = material_handle(&app, a[0]).expect("styled");
    assert!(a.iter().all(|e| material_handle(&app, *e) == Some(shared)));
    assert_ne!(material_handle(&app, b), Some(shared));
    assert_eq!(app.world().resource::<Assets<XToonMaterial>>().len(), 2);
    assert_eq!(app.world().resource::<StyleMaterials>().len(), 2);
}

#[test]
fn changing_a_style_updates_the_material_and_removing_it_restores_the_standard_material() {
    let mut app = app();
    let mesh = small_mesh(&mut app);
    // Headless, so no PbrPlugin: the handle only has to survive the round trip.
    let standard = Handle::<StandardMaterial>::default();
    let entity = app
        .world_mut()
        .spawn((
            Mesh3d(mesh),
            MeshMaterial3d(standard.clone()),
            CurvatureSilhouette::default(),
        ))
        .id();
    app.update();
    assert!(material_of(&app, entity).is_some());
    assert!(
        app.world()
            .get::<MeshMaterial3d<StandardMaterial>>(entity)
            .is_none(),
        "one material per entity"
    );

    app.world_mut()
        .get_mut::<CurvatureSilhouette>(entity)
        .expect("style")
        .curvature_gain = 3.0;
    app.update();
    assert_eq!(
        material_of(&app, entity).expect("styled").z_remap.scale,
        3.0
    );

    app.world_mut()
        .entity_mut(entity)
        .remove::<CurvatureSilhouette>();
    app.update();
    assert!(
        app.world()
            .get::<MeshMaterial3d<XToonMaterial>>(entity)
            .is_none()
    );
    assert!(app.world().get::<AppliedStyle>(entity).is_none());
    assert_eq!(
        app.world()
            .get::<MeshMaterial3d<StandardMaterial>>(entity)
            .map(|m| m.0.id()),
        Some(standard.id())
    );
    assert_eq!(
        app.world().resource::<MeshAnalysisRegistry>().user(entity),
        None,
        "no longer counted as a user of the mesh"
    );
}

#[test]
fn a_style_on_a_root_styles_every_mesh_below_it_including_later_ones() {
    let mut app = app();
    let mesh = small_mesh(&mut app);
    let root = app.world_mut().spawn(CurvatureSilhouette::default()).id();
    let group = app.world_mut().spawn(ChildOf(root)).id();
    let early = app
        .world_mut()
        .spawn((Mesh3d(mesh.clone()), ChildOf(group)))
        .id();
    let outside = app.world_mut().spawn(Mesh3d(mesh.clone())).id();
    app.update();
    let root_material = material_handle(&app, early).expect("styled through its grandparent");
    assert_eq!(
        app.world()
            .get::<AppliedStyle>(early)
            .map(AppliedStyle::source),
        Some(root)
    );
    assert!(material_handle(&app, outside).is_none());

    // Spawned later, as a glTF scene's meshes are.
    let late = app
        .world_mut()
        .spawn((Mesh3d(mesh.clone()), ChildOf(group)))
        .id();
    // A nested style wins below it.
    let nested = app
        .world_mut()
        .spawn((ChildOf(root), PlainToon::default()))
        .id();
    let nested_mesh = app
        .world_mut()
        .spawn((Mesh3d(mesh.clone()), ChildOf(nested)))
        .id();
    app.update();
    assert_eq!(material_handle(&app, late), Some(root_material));
    let plain = material_handle(&app, nested_mesh).expect("styled by the nested style");
    assert_ne!(plain, root_material);

    // Moving a mesh under the root styles it; changing the root's style restyles all.
    app.world_mut().entity_mut(outside).insert(ChildOf(group));
    app.update();
    assert_eq!(material_handle(&app, outside), Some(root_material));
    app.world_mut()
        .get_mut::<CurvatureSilhouette>(root)
        .expect("style")
        .base_color = Color::srgb(0.2, 0.4, 0.6);
    app.update();
    let recolored = material_handle(&app, early).expect("styled");
    assert_ne!(recolored, root_material);
    assert!(
        [late, outside]
            .iter()
            .all(|e| material_handle(&app, *e) == Some(recolored))
    );
    assert_eq!(material_handle(&app, nested_mesh), Some(plain));

    // Removing the root's style unstyles the meshes it covered, not the nested ones.
    app.world_mut()
        .entity_mut(root)
        .remove::<CurvatureSilhouette>();
    app.update();
    assert!(
        [early, late, outside]
            .iter()
            .all(|e| material_handle(&app, *e).is_none())
    );
    assert_eq!(material_handle(&app, nested_mesh), Some(plain));
}

#[test]
fn inherited_styles_register_their_meshes_for_analysis() {
    let mut app = app();
    let mesh = small_mesh(&mut app);
    let root = app.world_mut().spawn(SaliencyHighlight::default()).id();
    app.world_mut().spawn((Mesh3d(mesh.clone()), ChildOf(root)));
    assert!(update_until(&mut app, |app| is_ready(app, mesh.id())));
    assert_eq!(
        app.world()
            .resource::<MeshAnalysisRegistry>()
            .needs(mesh.id()),
        GeometryNeeds::SALIENCY
    );
}

#[test]
fn debug_view_wins_over_a_style_and_shows_the_raw_attribute() {
    let mut app = app();
    let mesh = small_mesh(&mut app);
    let entity = app
        .world_mut()
        .spawn((
            Mesh3d(mesh.clone()),
            CurvatureSilhouette::default(),
            GeometryDebugView::new(DebugQuantity::Saliency),
        ))
        .id();
    app.update();
    let material = material_of(&app, entity).expect("styled");
    assert_eq!(material.z_axis, ZAxis::Saliency);
    assert_eq!(
        app.world()
            .get::<AppliedStyle>(entity)
            .map(AppliedStyle::style),
        Some("GeometryDebugView")
    );
    assert!(update_until(&mut app, |app| {
        scalar_attribute(app, &mesh, bevy_xtoon::material::ATTRIBUTE_SALIENCY).is_some()
    }));
    app.world_mut()
        .entity_mut(entity)
        .remove::<GeometryDebugView>();
    app.update();
    assert_eq!(
        material_of(&app, entity).expect("styled").z_axis,
        ZAxis::CurvatureNDotV
    );
}

#[test]
fn spectrum_runs_blue_to_red() {
    use bevy_xtoon::style::spectrum;
    let blue = spectrum(0.0).to_srgba();
    let green = spectrum(0.5).to_srgba();
    let red = spectrum(1.0).to_srgba();
    assert_eq!((blue.red, blue.green, blue.blue), (0.0, 0.0, 1.0));
    assert_eq!((green.red, green.green, green.blue), (0.0, 1.0, 0.0));
    assert_eq!((red.red, red.green, red.blue), (1.0, 0.0, 0.0));
    assert_eq!(spectrum(f32::NAN), spectrum(0.0));
    let volume = VolumeSource::Spectrum { shaded: true }.volume();
    assert_eq!(
        (volume.width(), volume.height(), volume.depth()),
        (16, 1, 64)
    );
    let lit = volume.texel(15, 0, 63).expect("texel");
    let dark = volume.texel(0, 0, 63).expect("texel");
    assert!(
        lit[0] > dark[0] && lit[0] > 200,
        "shaded along x: {lit:?} vs {dark:?}"
    );
}

#[test]
fn styles_are_reflected() {
    let app = app();
    let registry = app.world().resource::<AppTypeRegistry>().read();
    let registry: &TypeRegistry = &registry;
    for path in [
        "bevy_xtoon::style::SaliencyHighlight",
        "bevy_xtoon::style::CurvatureSilhouette",
        "bevy_xtoon::style::ScreenTone",
        "bevy_xtoon::style::GradationTone",
        "bevy_xtoon::style::OutFocusing",
        "bevy_xtoon::style::PlainToon",
        "bevy_xtoon::style::XToonDepth",
        "bevy_xtoon::style::XToonBacklight",
        "bevy_xtoon::style::XToonHighlight",
        "bevy_xtoon::style::GeometryDebugView",
    ] {
        let registration = registry
            .get_with_type_path(path)
            .unwrap_or_else(|| panic!("{path} is not registered"));
        assert!(
            registration.data::<ReflectComponent>().is_some(),
            "{path} reflects as a component"
        );
    }
}

#[test]
fn presets_carry_their_style_equation_as_a_label() {
    let registry = bevy_xtoon::style::StyleRegistry::builtin();
    let label = |name: &str| {
        registry
            .preset(name)
            .unwrap_or_else(|| panic!("no preset {name}"))
            .label()
    };
    assert_eq!(
        label("curvature-silhouette"),
        "curvature silhouette: z = curvature × (n·v), eq. 5"
    );
    assert_eq!(
        label("saliency-highlight"),
        "saliency highlight: z = saliency × (r·l), eq. 4"
    );
    // Every built-in preset states its axes, and the three screen tones share theirs.
    for preset in registry.presets() {
        assert!(
            preset.equation().is_some(),
            "{} states no equation",
            preset.name()
        );
    }
    assert_eq!(
        registry
            .preset("screen-tone-hatching")
            .and_then(|p| p.equation()),
        registry.preset("screen-tone").and_then(|p| p.equation())
    );
}
