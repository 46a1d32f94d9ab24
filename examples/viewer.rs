//! Views any mesh file in every style: OBJ, PLY, STL, glTF/GLB.
//!
//! ```text
//! cargo run --release --example viewer -- path/to/mesh.glb
//! cargo run --release --example viewer -- mesh.obj --screenshot out.png
//! ```
//!
//! Without a path it shows a built-in sculpted head. ←/→ change the style, Space toggles
//! cycling through them every two seconds. The mesh is centred and scaled to fit.
//!
//! A glTF/GLB file is shown as its scene, through Bevy's glTF loader: its materials,
//! textures and node transforms, styled at the scene's root, playing its first animation if
//! it has one (held 0.5 s in, for `--screenshot`).

use std::path::Path;

use bevy::app::PluginGroupBuilder;
use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::style::StyleRegistry;
use xtoon_dev::scene::{GltfScene, SceneAnimation, SceneClip, SceneFile, ScenePlugin, is_gltf};
use xtoon_dev::showcase::{
    CameraStart, ExampleArgs, load_mesh_file, mesh_from_triangles, run_example_with, spawn_sun,
    stepped_choice,
};

/// Where a screenshot holds the scene's first animation.
const SCREENSHOT_ANIMATION_TIME: f32 = 0.5;

#[derive(Resource)]
struct Viewer {
    shown: Model,
    style: usize,
    cycling: bool,
    timer: Timer,
}

/// What the viewer shows.
enum Model {
    Mesh(Mesh),
    Scene {
        file: SceneFile,
        animation: SceneAnimation,
    },
}

#[derive(Component)]
struct Shown;

fn main() {
    let args = ExampleArgs::from_env();
    let fail = |message: String| -> ! {
        eprintln!("viewer: {message}");
        std::process::exit(1);
    };
    let shown = match args.positional.first().map(Path::new) {
        Some(path) if is_gltf(path) => Model::Scene {
            file: SceneFile::at(path).unwrap_or_else(|message| fail(message)),
            animation: SceneAnimation {
                clip: SceneClip::First,
                // A still must not depend on how long loading took.
                hold_at: args.screenshot.as_ref().map(|_| SCREENSHOT_ANIMATION_TIME),
            },
        },
        Some(path) => Model::Mesh(load_mesh_file(path).unwrap_or_else(|message| fail(message))),
        None => {
            let head = shapes::sculpted_head(48);
            Model::Mesh(mesh_from_triangles(&head.positions, &head.indices))
        }
    };
    let help = "<- ->: style   Space: cycle styles";
    let source = match &shown {
        Model::Scene { file, .. } => Some(file.clone()),
        Model::Mesh(_) => None,
    };
    let plugins = move |plugins: PluginGroupBuilder| match &source {
        Some(file) => file.add_source(plugins),
        None => plugins,
    };
    run_example_with(
        plugins,
        "viewer",
        help,
        &args,
        CameraStart::default(),
        move |app| {
            app.add_plugins(ScenePlugin)
                .insert_resource(Viewer {
                    shown,
                    style: 0,
                    cycling: false,
                    timer: Timer::from_seconds(2.0, TimerMode::Repeating),
                })
                .add_systems(Startup, setup)
                .add_systems(Update, (keys, cycle));
        },
    );
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    server: Res<AssetServer>,
    viewer: Res<Viewer>,
    registry: Res<StyleRegistry>,
) {
    let mut entity = match &viewer.shown {
        Model::Mesh(mesh) => commands.spawn((Mesh3d(meshes.add(mesh.clone())), Shown)),
        // The style goes on the scene's root: the plugin styles every mesh under it.
        Model::Scene { file, animation } => {
            commands.spawn((GltfScene::load(&server, file), animation.clone(), Shown))
        }
    };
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
    if let Some(picked) = stepped_choice(&keyboard, viewer.style, registry.presets().len()) {
        viewer.style = picked;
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
