//! A tone volume painted as an ordinary PNG, loaded through the asset server and reloaded
//! when the file changes.
//!
//! ```text
//! cargo run --release --example custom_volume
//! ```
//!
//! The volume is `assets/volumes/cross_hatching.tone`: a small text descriptor naming
//! `cross_hatching.png` (16 slices side by side) and its filtering. Open the PNG in any
//! image editor, repaint a slice, save: the running example shows the change (Bevy's file
//! watcher, the crate's default `hot_reload` feature). Start your own volume from any preset
//! with `cargo run --release --bin xtoon -- presets my_volumes`.

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    let help = "repaint assets/volumes/cross_hatching.png and save: it reloads";
    run_example(
        "custom_volume",
        help,
        &args,
        CameraStart::default(),
        |app| {
            app.add_systems(Startup, setup);
        },
    );
}

fn setup(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>, assets: Res<AssetServer>) {
    let shape = shapes::cow_blob(48);
    commands.spawn((
        Mesh3d(meshes.add(mesh_from_triangles(&shape.positions, &shape.indices))),
        ScreenTone {
            tone_volume: Some(assets.load("volumes/cross_hatching.tone")),
            tile_px: 64.0,
            ..default()
        },
    ));
    spawn_sun(&mut commands);
}
