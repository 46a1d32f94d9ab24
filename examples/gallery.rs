//! Every style side by side, on meshes the code builds itself (a sculpted head, a torus knot,
//! a cow-like blob): no downloads.
//!
//! ```text
//! cargo run --release --example gallery
//! cargo run --release --example gallery -- --screenshot gallery.png --size 1600x900
//! cargo run --release --example gallery -- curvature-silhouette   # single mode, that style
//! ```
//!
//! Keys: G toggles between the grid of all styles and one style on all three shapes;
//! ←/→ (or 1–9, 0) pick the style in single mode; D cycles the debug view
//! (off → curvature → saliency). The styles are those of the app's `StyleRegistry`, so a
//! style an app registers shows up here too. Each grid cell is labelled with its style's
//! name; single mode prints the name and the style's equation line
//! ([`StylePreset::label`]).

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
    // A style name starts in single mode on that style.
    let start = match args.positional.first() {
        Some(name) => {
            let registry = StyleRegistry::builtin();
            let presets = single_mode_presets(&registry)
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>();
            match presets.iter().position(|p| p == name) {
                Some(style) => Gallery {
                    single: true,
                    style,
                    ..default()
                },
                None => {
                    eprintln!(
                        "gallery: unknown style `{name}` (expected one of: {})",
                        presets.join(", ")
                    );
                    std::process::exit(2);
                }
            }
        }
        None => Gallery::default(),
    };
    let camera = CameraStart {
        eye: Vec3::new(0.0, 1.5, 9.5),
        target: Vec3::new(0.0, 0.0, 0.0),
    };
    run_example("gallery", HELP, &args, camera, |app| {
        app.insert_resource(start)
            .add_systems(Startup, setup)
            .add_systems(Update, (keys, apply).chain())
            .add_systems(PostUpdate, place_labels.after(TransformSystems::Propagate));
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

/// Marks a displayed object or its label.
#[derive(Component)]
struct Exhibit;

/// A label kept under the world point it names (a grid cell's shape).
#[derive(Component)]
struct LabelAt(Vec3);

/// Cells per grid row.
const GRID_COLUMNS: usize = 5;

/// Width of a grid label's box, in logical pixels; the text is centred in it.
const LABEL_WIDTH: f32 = 180.0;

/// `text` in glyphs Bevy's built-in font has: it lacks × and ·.
fn in_default_font(text: &str) -> String {
    text.replace('×', "x").replace('·', ".")
}

fn label_text(text: String, size: f32) -> impl Bundle {
    (
        Text::new(in_default_font(&text)),
        TextFont {
            font_size: FontSize::Px(size),
            ..default()
        },
        TextColor(Color::srgb(0.95, 0.95, 0.9)),
        TextLayout::justify(Justify::Center),
        Exhibit,
    )
}

/// Moves each grid label under its shape as the camera orbits.
fn place_labels(
    cameras: Query<(&Camera, &GlobalTransform), With<Camera3d>>,
    mut labels: Query<(&LabelAt, &mut Node)>,
) {
    let Some((camera, camera_transform)) = cameras.iter().next() else {
        return;
    };
    for (at, mut node) in &mut labels {
        if let Ok(point) = camera.world_to_viewport(camera_transform, at.0) {
            node.left = Val::Px(point.x - LABEL_WIDTH * 0.5);
            node.top = Val::Px(point.y);
        }
    }
}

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
        let shown = match gallery.debug {
            Some(DebugQuantity::Curvature) => registry.preset("debug-curvature"),
            Some(DebugQuantity::Saliency) => registry.preset("debug-saliency"),
            None => Some(style),
        };
        let label = shown.map(StylePreset::label).unwrap_or_default();
        commands.spawn((
            label_text(label, 22.0),
            Node {
                position_type: PositionType::Absolute,
                bottom: Val::Px(24.0),
                width: Val::Percent(100.0),
                ..default()
            },
        ));
    } else {
        // Rows of five: every style, debug views included, the shapes in turn.
        for (i, style) in registry.presets().iter().enumerate() {
            let (col, row) = ((i % GRID_COLUMNS) as f32, (i / GRID_COLUMNS) as f32);
            let at = Vec3::new(2.2 * col - 4.4, 2.2 - 2.2 * row, 0.0);
            place(&mut commands, i % 3, at, style);
            commands.spawn((
                label_text(style.name().to_owned(), 15.0),
                LabelAt(at - Vec3::Y * 0.85),
                Node {
                    position_type: PositionType::Absolute,
                    width: Val::Px(LABEL_WIDTH),
                    ..default()
                },
            ));
        }
    }
}
