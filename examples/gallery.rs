//! Every style side by side, on meshes the code builds itself (a sculpted head, a torus knot,
//! a cow-like blob): no downloads.
//!
//! ```text
//! cargo run --release --example gallery
//! cargo run --release --example gallery -- --screenshot gallery.png --size 1600x900
//! ```
//!
//! Keys: G toggles between the grid of all styles and one style on all three shapes;
//! ←/→ (or 1–9, 0) pick the style in single mode; D cycles the debug view
//! (off → curvature → saliency). The styles are those of the app's `StyleRegistry`, so a
//! style an app registers shows up here too.

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::style::{DebugQuantity, GeometryDebugView, StylePreset, StyleRegistry};
use xtoon_dev::showcase::{
    CameraStart, ExampleArgs, digit_choice, mesh_from_triangles, run_example, spawn_sun,
    stepped_choice,
};

const HELP: &str = "G: grid of all styles / one style on three shapes\n\
                    <- -> or 1-9, 0: style (single mode)\n\
                    D: debug view off / curvature / saliency";

fn main() {
    let args = ExampleArgs::from_env();
    let camera = CameraStart {
        eye: Vec3::new(0.0, 1.5, 9.5),
        target: Vec3::new(0.0, 0.0, 0.0),
    };
    run_example("gallery", HELP, &args, camera, |app| {
        app.init_resource::<Gallery>()
            .add_systems(Startup, setup)
            .add_systems(Update, (keys, apply).chain());
    });
}

/// What the gallery shows.
#[derive(Resource, Default)]
struct Gallery {
    single: bool,
    style: usize,
    debug: Option<DebugQuantity>,
    dirty: bool,
}

/// The gallery's meshes, by shape.
#[derive(Resource)]
struct Shapes([Handle<Mesh>; 3]);

/// Marks a displayed object.
#[derive(Component)]
struct Exhibit;

fn setup(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>, mut gallery: ResMut<Gallery>) {
    let built = [
        shapes::sculpted_head(40),
        shapes::torus_knot(2, 3, 0.22, 256, 32),
        shapes::cow_blob(40),
    ];
    let handles = built.map(|s| meshes.add(mesh_from_triangles(&s.positions, &s.indices)));
    commands.insert_resource(Shapes(handles));
    spawn_sun(&mut commands);
    gallery.dirty = true;
}

/// The presets single mode steps through: all but the debug views, which have their own
/// key.
fn single_mode_presets(registry: &StyleRegistry) -> Vec<&StylePreset> {
    registry
        .presets()
        .iter()
        .filter(|p| p.style() != "GeometryDebugView")
        .collect()
}

fn keys(
    keyboard: Res<ButtonInput<KeyCode>>,
    registry: Res<StyleRegistry>,
    mut gallery: ResMut<Gallery>,
) {
    let count = single_mode_presets(&registry).len().max(1);
    if keyboard.just_pressed(KeyCode::KeyG) {
        gallery.single = !gallery.single;
        gallery.dirty = true;
    }
    if let Some(picked) = stepped_choice(&keyboard, gallery.style, count) {
        gallery.style = picked;
        gallery.dirty = true;
    }
    if let Some(picked) = digit_choice(&keyboard, count) {
        gallery.style = picked;
        gallery.single = true;
        gallery.dirty = true;
    }
    if keyboard.just_pressed(KeyCode::KeyD) {
        gallery.debug = match gallery.debug {
            None => Some(DebugQuantity::Curvature),
            Some(DebugQuantity::Curvature) => Some(DebugQuantity::Saliency),
            Some(DebugQuantity::Saliency) => None,
        };
        gallery.dirty = true;
    }
}

/// Respawns the exhibits when the selection changed.
fn apply(
    mut commands: Commands,
    mut gallery: ResMut<Gallery>,
    registry: Res<StyleRegistry>,
    shapes: Option<Res<Shapes>>,
    exhibits: Query<Entity, With<Exhibit>>,
) {
    let Some(shapes) = shapes else { return };
    if !gallery.dirty {
        return;
    }
    gallery.dirty = false;
    for entity in &exhibits {
        commands.entity(entity).despawn();
    }
    // Each shape scaled to about the same size.
    const SCALES: [f32; 3] = [0.85, 0.5, 0.6];
    let place = |commands: &mut Commands, shape: usize, at: Vec3, style: &StylePreset| {
        let transform = Transform::from_translation(at).with_scale(Vec3::splat(SCALES[shape]));
        let mut entity = commands.spawn((Mesh3d(shapes.0[shape].clone()), transform, Exhibit));
        match gallery.debug {
            Some(quantity) => {
                entity.insert(GeometryDebugView::new(quantity));
            }
            None => style.insert(&mut entity, None),
        }
    };
    if gallery.single {
        let Some(style) = single_mode_presets(&registry).get(gallery.style).copied() else {
            return;
        };
        for shape in 0..3 {
            place(
                &mut commands,
                shape,
                Vec3::new(2.6 * shape as f32 - 2.6, 0.0, 0.0),
                style,
            );
        }
    } else {
        // Rows of four: every style, debug views included, the shapes in turn.
        for (i, style) in registry.presets().iter().enumerate() {
            let (col, row) = ((i % 4) as f32, (i / 4) as f32);
            let at = Vec3::new(2.2 * col - 3.3, 2.2 - 2.2 * row, 0.0);
            place(&mut commands, i % 3, at, style);
        }
    }
}
