//! Views any mesh file in every style: OBJ, PLY, STL, glTF/GLB.
//!
//! ```text
//! cargo run --release --example viewer -- path/to/mesh.glb
//! cargo run --release --example viewer -- mesh.obj --screenshot out.png
//! ```
//!
//! Without a path it shows a built-in sculpted head. ←/→ change the style, Space toggles
//! cycling through them every two seconds. The mesh is centred and scaled to fit.

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::style::StyleRegistry;
use xtoon_dev::showcase::{
    CameraStart, ExampleArgs, load_mesh_file, mesh_from_triangles, run_example, spawn_sun,
};

#[derive(Resource)]
struct Viewer {
    mesh: Mesh,
    style: usize,
    cycling: bool,
    timer: Timer,
}

#[derive(Component)]
struct Shown;

fn main() {
    let args = ExampleArgs::from_env();
    let mesh = match args.positional.first() {
        Some(path) => load_mesh_file(std::path::Path::new(path)).unwrap_or_else(|message| {
            eprintln!("viewer: {message}");
            std::process::exit(1);
        }),
        None => {
            let head = shapes::sculpted_head(48);
            mesh_from_triangles(&head.positions, &head.indices)
        }
    };
    let help = "<- ->: style   Space: cycle styles";
    run_example("viewer", help, &args, CameraStart::default(), move |app| {
        app.insert_resource(Viewer {
            mesh,
            style: 0,
            cycling: false,
            timer: Timer::from_seconds(2.0, TimerMode::Repeating),
        })
        .add_systems(Startup, setup)
        .add_systems(Update, (keys, cycle));
    });
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    viewer: Res<Viewer>,
    registry: Res<StyleRegistry>,
) {
    let mut entity = commands.spawn((Mesh3d(meshes.add(viewer.mesh.clone())), Shown));
    if let Some(preset) = registry.presets().get(viewer.style) {
        preset.insert(&mut entity, None);
    }
    spawn_sun(&mut commands);
}

fn keys(
    keyboard: Res<ButtonInput<KeyCode>>,
    registry: Res<StyleRegistry>,
    mut viewer: ResMut<Viewer>,
) {
    let count = registry.presets().len().max(1);
    if keyboard.just_pressed(KeyCode::ArrowRight) {
        viewer.style = (viewer.style + 1) % count;
    }
    if keyboard.just_pressed(KeyCode::ArrowLeft) {
        viewer.style = (viewer.style + count - 1) % count;
    }
    if keyboard.just_pressed(KeyCode::Space) {
        viewer.cycling = !viewer.cycling;
    }
}

fn cycle(
    mut commands: Commands,
    time: Res<Time>,
    registry: Res<StyleRegistry>,
    mut viewer: ResMut<Viewer>,
    shown: Query<Entity, With<Shown>>,
    mut last: Local<Option<usize>>,
) {
    if viewer.cycling && viewer.timer.tick(time.delta()).just_finished() {
        viewer.style = (viewer.style + 1) % registry.presets().len().max(1);
    }
    if *last == Some(viewer.style) {
        return;
    }
    let first = last.is_none();
    *last = Some(viewer.style);
    if first {
        return; // setup inserted the first style
    }
    let Some(preset) = registry.presets().get(viewer.style) else {
        return;
    };
    for entity in &shown {
        let mut entity = commands.entity(entity);
        registry.remove_all(&mut entity);
        preset.insert(&mut entity, None);
    }
    info!("style: {}", preset.name());
}
