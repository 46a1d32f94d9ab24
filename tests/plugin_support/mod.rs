//! Shared set-up of the headless plugin tests: MinimalPlugins, assets, meshes and the
//! plugin, no GPU.

#![allow(dead_code, reason = "each test file uses a different subset")]

use std::time::{Duration, Instant};

use bevy::mesh::{MeshPlugin, VertexAttributeValues};
use bevy::prelude::*;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::{AnalysisSettings, AnalysisStats, MeshAnalysisMessage};
use bevy_xtoon::geometry::shapes::TestSurface;
use xtoon_dev::showcase::triangle_mesh;

/// Upper bound on waiting for background work; a failure guard, not a timing assertion.
pub const WAIT: Duration = Duration::from_secs(60);

/// Every analysis message sent so far.
#[derive(Resource, Default)]
pub struct Received(pub Vec<MeshAnalysisMessage>);

fn collect(mut reader: MessageReader<MeshAnalysisMessage>, mut received: ResMut<Received>) {
    received.0.extend(reader.read().cloned());
}

/// A headless app with the plugin and `settings`.
pub fn app_with(settings: AnalysisSettings) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin::default(),
        MeshPlugin,
        XToonPlugin { analysis: settings },
    ))
    .init_resource::<Received>()
    .add_systems(Last, collect);
    // What `App::run` does before the first update (the glTF loader registers here).
    app.finish();
    app.cleanup();
    app
}

/// A headless app with the default settings.
pub fn app() -> App {
    app_with(AnalysisSettings::default())
}

/// A triangle-list mesh of `surface` (positions and u32 indices only).
pub fn mesh_of(surface: &TestSurface) -> Mesh {
    triangle_mesh(&surface.positions, &surface.indices)
}

/// Adds `mesh` to the app's assets.
pub fn add_mesh(app: &mut App, mesh: Mesh) -> Handle<Mesh> {
    app.world_mut().resource_mut::<Assets<Mesh>>().add(mesh)
}

/// Runs updates until `done` holds or [`WAIT`] passes; returns whether it held.
pub fn update_until(app: &mut App, mut done: impl FnMut(&mut App) -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < WAIT {
        app.update();
        if done(app) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    false
}

/// Runs `frames` updates, pausing briefly between them so background tasks progress.
pub fn run_frames(app: &mut App, frames: usize) {
    for _ in 0..frames {
        app.update();
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A scalar attribute of the mesh, if present.
pub fn scalar_attribute(
    app: &App,
    mesh: &Handle<Mesh>,
    attribute: bevy::mesh::MeshVertexAttribute,
) -> Option<Vec<f32>> {
    let mesh = app.world().resource::<Assets<Mesh>>().get(mesh)?;
    match mesh.attribute(attribute)? {
        VertexAttributeValues::Float32(values) => Some(values.clone()),
        _ => None,
    }
}

/// The analysis counters.
pub fn stats(app: &App) -> AnalysisStats {
    *app.world().resource::<AnalysisStats>()
}

/// Messages received about `mesh`.
pub fn messages_for(app: &App, mesh: AssetId<Mesh>) -> Vec<MeshAnalysisMessage> {
    app.world()
        .resource::<Received>()
        .0
        .iter()
        .filter(|m| m.mesh() == mesh)
        .cloned()
        .collect()
}

/// Whether a ready message arrived for `mesh`.
pub fn is_ready(app: &App, mesh: AssetId<Mesh>) -> bool {
    messages_for(app, mesh)
        .iter()
        .any(|m| matches!(m, MeshAnalysisMessage::Ready { .. }))
}
