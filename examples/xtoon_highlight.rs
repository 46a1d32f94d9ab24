//! X-Toon highlight: y is the reflection term, so highlights are shaped by the texture.
//!
//! `cargo run --release --example xtoon_highlight` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    run_example(
        "xtoon_highlight",
        "X-Toon highlight: y is reflection·view",
        &args,
        CameraStart::default(),
        |app| {
            app.add_systems(Startup, setup);
        },
    );
}

fn setup(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>) {
    let shape = shapes::torus_knot(2, 3, 0.22, 256, 32);
    commands.spawn((
        Mesh3d(meshes.add(mesh_from_triangles(&shape.positions, &shape.indices))),
        // The style is the only thing this example is about: swap it for another component.
        XToonHighlight::default(),
    ));
    spawn_sun(&mut commands);
}
