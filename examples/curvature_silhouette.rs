//! Curvature silhouette (Byun & Jung eq. 5): z is curvature·(n·v); curvature is computed when the mesh loads.
//!
//! `cargo run --release --example curvature_silhouette` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    run_example(
        "curvature_silhouette",
        "curvature silhouette (eq. 5): silhouettes thicken where the surface bends",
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
        CurvatureSilhouette::default(),
    ));
    spawn_sun(&mut commands);
}
