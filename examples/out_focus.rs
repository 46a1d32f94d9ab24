//! Out-focusing (Byun & Jung eq. 7): z is (n·v)/D + D; the alpha map makes silhouettes transparent, more so with depth.
//!
//! `cargo run --release --example out_focus` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{CameraStart, ExampleArgs, mesh_from_triangles, run_example, spawn_sun};

fn main() {
    let args = ExampleArgs::from_env();
    run_example(
        "out_focus",
        "out-focusing (eq. 7): silhouettes fade and thicken with depth",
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
            // far = 16 puts the three knots at D ≈ 0.28, 0.53 and 0.78.
            OutFocusing {
                far: 16.0,
                ..default()
            },
            Transform::from_xyz(1.6 * i as f32 - 1.2, 0.0, z),
        ));
    }
    spawn_sun(&mut commands);
}
