//! X-Toon level of abstraction: y is depth, so detail fades with distance.
//!
//! `cargo run --release --example xtoon_depth` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    run_example(
        "xtoon_depth",
        "X-Toon depth: detail fades with distance",
        &args,
        CameraStart {
            eye: Vec3::new(0.0, 1.0, 4.5),
            target: Vec3::new(0.0, 0.0, -3.0),
        },
        |app| {
            app.add_systems(Startup, setup);
        },
    );
}

fn setup(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>) {
    let shape = shapes::torus_knot(2, 3, 0.22, 256, 32);
    let mesh = meshes.add(mesh_from_triangles(&shape.positions, &shape.indices));
    // Three copies, near to far, so the depth axis has something to show.
    for (i, z) in [0.0, -4.0, -8.0].into_iter().enumerate() {
        commands.spawn((
            Mesh3d(mesh.clone()),
            XToonDepth::default(),
            Transform::from_xyz(1.6 * i as f32 - 1.2, 0.0, z),
        ));
    }
    spawn_sun(&mut commands);
}
