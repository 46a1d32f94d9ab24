//! A style defined here, outside the crate, registered with `register_xtoon_style` and
//! rendered; priorities decide between styles on one entity; there is no limit on the
//! number of registered styles.

mod plugin_support;

use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::{AnalysisStats, GeometryNeeds};
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::material::{XToonMaterial, YAxis, ZAxis};
use bevy_xtoon::style::{
    AppliedStyle, PlainToon, StyleRegistry, VolumeSource, XToonStyle, XToonStyleAppExt,
};
use bevy_xtoon::volume::{Preset, ToneVolume};
use plugin_support::*;
use xtoon_dev::render_capture::HeadlessRenderer;

/// The tone-volume accessors every style here shares.
macro_rules! tone_volume_field {
    () => {
        fn tone_volume(&self) -> Option<&Handle<Image>> {
            self.tone_volume.as_ref()
        }
        fn set_tone_volume(&mut self, volume: Option<Handle<Image>>) {
            self.tone_volume = volume;
        }
    };
}

/// A flat tint over whatever tone volume it is given; needs curvature so that the test can
/// see its needs reach the analysis.
#[derive(Component, Clone, Default)]
struct Tinted {
    color: Color,
    tone_volume: Option<Handle<Image>>,
}

impl XToonStyle for Tinted {
    fn name(&self) -> &'static str {
        "Tinted"
    }
    fn priority(&self) -> i32 {
        50
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::CURVATURE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::ToonRamp)
    }
    tone_volume_field!();
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.color,
            y_axis: YAxis::NDotV,
            z_axis: ZAxis::Curvature,
            ..XToonMaterial::new(tone_volume)
        }
    }
    fn presets() -> Vec<(&'static str, Self)> {
        vec![(
            "tinted-green",
            Tinted {
                color: Color::srgb(0.0, 1.0, 0.0),
                tone_volume: None,
            },
        )]
    }
}

const SIZE: u32 = 64;

#[test]
fn a_style_defined_outside_the_crate_is_registered_and_rendered() {
    let Some(mut renderer) = HeadlessRenderer::for_test("the custom style render", |app| {
        app.add_plugins(XToonPlugin::default())
            .register_xtoon_style::<Tinted>();
    }) else {
        return;
    };
    let registry = renderer.world_mut().resource::<StyleRegistry>();
    let preset = registry
        .preset("tinted-green")
        .expect("the style's preset is listed beside the built-in ones")
        .clone();
    assert_eq!(preset.style(), "Tinted");
    assert!(registry.preset("toon").is_some());

    let target = renderer.add_render_target(SIZE, SIZE);
    renderer.spawn_plain_camera(&target, Vec3::new(0.0, 0.0, 4.0));
    let white = ToneVolume::new(1, 1, 1, vec![[255, 255, 255, 255]])
        .expect("a one-texel volume")
        .to_image();
    let white = renderer
        .world_mut()
        .resource_mut::<Assets<Image>>()
        .add(white);
    let mesh = mesh_of(&shapes::uv_sphere(1.0, 32, 16));
    let mesh = renderer
        .world_mut()
        .resource_mut::<Assets<Mesh>>()
        .add(mesh);
    let entity = renderer.world_mut().spawn(Mesh3d(mesh)).id();
    {
        let world = renderer.world_mut();
        let mut commands = world.commands();
        preset.insert(&mut commands.entity(entity), Some(white));
        world.flush();
    }

    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(120) {
        renderer.update();
        if renderer.world_mut().resource::<AnalysisStats>().ready == 1 {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let world = renderer.world_mut();
    assert_eq!(
        world.resource::<AnalysisStats>().ready,
        1,
        "the style's needs (curvature) reached the analysis"
    );
    let applied = world.get::<AppliedStyle>(entity).expect("styled");
    assert_eq!(applied.style(), "Tinted");
    assert_eq!(applied.needs(), GeometryNeeds::CURVATURE);

    let frame = renderer.capture(&target).expect("rendered");
    let mut covered = 0;
    for (x, y, [r, g, b, a]) in frame.opaque_pixels() {
        covered += 1;
        assert!(
            r < 8 && g > 247 && b < 8,
            "a white volume under a green tint draws green, got {:?} at ({x}, {y})",
            [r, g, b, a]
        );
    }
    assert!(covered > 500, "the sphere covers the view ({covered} px)");
    let corner = frame.pixel(0, 0).expect("pixel");
    assert_eq!(corner[3], 0, "the background stays clear");
}

#[test]
fn the_higher_priority_wins_on_one_entity() {
    let mut app = app();
    app.register_xtoon_style::<Tinted>();
    let mesh = add_mesh(&mut app, mesh_of(&shapes::uv_sphere(1.0, 16, 8)));
    let entity = app
        .world_mut()
        .spawn((Mesh3d(mesh), PlainToon::default(), Tinted::default()))
        .id();
    app.update();
    let applied = app.world().get::<AppliedStyle>(entity).expect("styled");
    assert_eq!(
        applied.style(),
        "Tinted",
        "priority 50 beats the built-in 4"
    );
    app.world_mut().entity_mut(entity).remove::<Tinted>();
    app.update();
    let applied = app.world().get::<AppliedStyle>(entity).expect("styled");
    assert_eq!(
        applied.style(),
        "PlainToon",
        "removing the winner falls back"
    );
}

/// One of many distinct style types, to pass the 15 members of Bevy's `AnyOf`.
#[derive(Component, Clone, Default)]
struct Numbered<const N: u8> {
    tone_volume: Option<Handle<Image>>,
}

impl<const N: u8> XToonStyle for Numbered<N> {
    fn name(&self) -> &'static str {
        "Numbered"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::ToonRamp)
    }
    tone_volume_field!();
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            ambient: f32::from(N) / 32.0,
            ..XToonMaterial::new(tone_volume)
        }
    }
}

#[test]
fn more_styles_than_a_query_tuple_holds_can_be_registered() {
    let mut app = app();
    app.register_xtoon_style::<Numbered<0>>()
        .register_xtoon_style::<Numbered<1>>()
        .register_xtoon_style::<Numbered<2>>()
        .register_xtoon_style::<Numbered<3>>()
        .register_xtoon_style::<Numbered<4>>()
        .register_xtoon_style::<Numbered<5>>()
        .register_xtoon_style::<Numbered<6>>()
        .register_xtoon_style::<Numbered<7>>()
        .register_xtoon_style::<Numbered<8>>()
        .register_xtoon_style::<Numbered<9>>()
        // Registering twice adds nothing.
        .register_xtoon_style::<Numbered<9>>();
    let mesh = add_mesh(&mut app, mesh_of(&shapes::uv_sphere(1.0, 16, 8)));
    let entity = app
        .world_mut()
        .spawn((Mesh3d(mesh), Numbered::<9>::default()))
        .id();
    app.update();
    let handle = app
        .world()
        .get::<MeshMaterial3d<XToonMaterial>>(entity)
        .expect("the 20th style type styles its entity")
        .0
        .clone();
    let material = app
        .world()
        .resource::<Assets<XToonMaterial>>()
        .get(&handle)
        .expect("material");
    assert_eq!(material.ambient, 9.0 / 32.0);
}

#[test]
fn registering_before_the_plugin_is_refused_without_a_panic() {
    let mut app = App::new();
    app.add_plugins(MinimalPlugins)
        .register_xtoon_style::<Tinted>();
    app.world_mut().spawn(Tinted::default());
    app.update();
    assert!(!app.world().contains_resource::<StyleRegistry>());
}
