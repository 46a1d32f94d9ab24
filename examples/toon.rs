//! Plain toon shading (Harris 2000): the tone volume's x axis is n·l.
//!
//! `cargo run --release --example toon` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    run_example(
        "toon",
        "plain toon: a 1D ramp looked up with n·l",
        &args,
        CameraStart::default(),
        |app| {
            app.add_systems(Startup, setup);
        },
    );
}

fn setup(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>) {
    let shape = shapes::sculpted_head(48);
    commands.spawn((
        Mesh3d(meshes.add(mesh_from_triangles(&shape.positions, &shape.indices))),
        // The style is the only thing this example is about: swap it for another component.
        PlainToon::default(),
    ));
    spawn_sun(&mut commands);
}
