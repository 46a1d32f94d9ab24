//! Screen tone (Byun & Jung eq. 6): x, y are screen coordinates within a tile, z the tone level.
//!
//! `cargo run --release --example screen_tone` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    run_example(
        "screen_tone",
        "screen tone (eq. 6): halftone dots, denser where darker",
        &args,
        CameraStart::default(),
        |app| {
            app.add_systems(Startup, setup);
        },
    );
}

fn setup(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>) {
    let shape = shapes::cow_blob(48);
    commands.spawn((
        Mesh3d(meshes.add(mesh_from_triangles(&shape.positions, &shape.indices))),
        // The style is the only thing this example is about: swap it for another component.
        ScreenTone::default(),
    ));
    spawn_sun(&mut commands);
}
