//! Saliency highlight (Byun & Jung eq. 4): z is saliency·(r·l); saliency is computed when the mesh loads.
//!
//! `cargo run --release --example saliency_highlight` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    run_example(
        "saliency_highlight",
        "saliency highlight (eq. 4): highlights where the shape is salient",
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
        SaliencyHighlight::default(),
    ));
    spawn_sun(&mut commands);
}
