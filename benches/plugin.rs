//! Per-frame cost of the plugin's systems with 1,000 styled entities and nothing changing
//! (headless: MinimalPlugins, assets, meshes, the plugin).
//!
//! - `plugin_systems/idle_1000`: time spent in the plugin's own system sets
//!   (`XToonSystems::Styles` and `XToonSystems::Analysis`), measured inside each update
//!   by two marker systems around them with `PostUpdate` on the single-threaded executor.
//! - `app_update/with_plugin_1000` and `app_update/without_plugin_1000`: a whole
//!   `App::update` of the same world with and without the plugin; the difference is the
//!   plugin's share including scheduling.
//!
//! Half the entities carry a style of their own, half inherit one from 10 styled parents,
//! and all draw one analysed mesh with one `StandardMaterial` of their own (which the
//! styles dress, as they dress a glTF's), so every path the systems check is populated.

use std::time::{Duration, Instant};

use bevy::ecs::schedule::SingleThreadedExecutor;
use bevy::mesh::MeshPlugin;
use bevy::prelude::*;
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::{AnalysisStats, MeshAnalysisRegistry};
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::plugin::XToonSystems;
use bevy_xtoon::style::{CurvatureSilhouette, SaliencyHighlight};
use criterion::{Criterion, criterion_group, criterion_main};
use xtoon_dev::showcase::triangle_mesh;

const ENTITIES: usize = 1000;

#[derive(Resource, Default)]
struct SetTimer {
    started: Option<Instant>,
    total: Duration,
}

fn start(mut timer: ResMut<SetTimer>) {
    timer.started = Some(Instant::now());
}

fn stop(mut timer: ResMut<SetTimer>) {
    if let Some(started) = timer.started.take() {
        timer.total += started.elapsed();
    }
}

fn build(with_plugin: bool) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, AssetPlugin::default(), MeshPlugin))
        // What PbrPlugin registers, so the styles dress each mesh's own material.
        .init_asset::<StandardMaterial>()
        // Both apps alike, so that the marker systems measure a sequence.
        .edit_schedule(PostUpdate, |schedule| {
            schedule.set_executor(SingleThreadedExecutor::new());
        });
    if with_plugin {
        app.add_plugins(XToonPlugin::default())
            .init_resource::<SetTimer>()
            .add_systems(
                PostUpdate,
                (
                    start.before(XToonSystems::Styles),
                    stop.after(XToonSystems::Analysis),
                ),
            );
    }
    let sphere = shapes::uv_sphere(1.0, 32, 16);
    let mesh = triangle_mesh(&sphere.positions, &sphere.indices);
    let mesh = app.world_mut().resource_mut::<Assets<Mesh>>().add(mesh);
    let own = MeshMaterial3d(
        app.world_mut()
            .resource_mut::<Assets<StandardMaterial>>()
            .add(StandardMaterial::default()),
    );
    for i in 0..ENTITIES / 2 {
        let entity = app
            .world_mut()
            .spawn((Mesh3d(mesh.clone()), own.clone()))
            .id();
        if i % 2 == 0 {
            app.world_mut()
                .entity_mut(entity)
                .insert(CurvatureSilhouette::default());
        } else {
            app.world_mut()
                .entity_mut(entity)
                .insert(SaliencyHighlight::default());
        }
    }
    let parents: Vec<Entity> = (0..10)
        .map(|_| app.world_mut().spawn(CurvatureSilhouette::default()).id())
        .collect();
    for i in 0..ENTITIES / 2 {
        app.world_mut().spawn((
            Mesh3d(mesh.clone()),
            own.clone(),
            ChildOf(parents[i % parents.len()]),
        ));
    }
    if with_plugin {
        // Let the analysis finish and every change settle.
        let deadline = Instant::now() + Duration::from_secs(60);
        while Instant::now() < deadline {
            app.update();
            let registry = app.world().resource::<MeshAnalysisRegistry>();
            if app.world().resource::<AnalysisStats>().ready > 0 && registry.in_flight() == 0 {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        assert!(
            app.world().resource::<AnalysisStats>().ready > 0,
            "analysis finished"
        );
    }
    for _ in 0..10 {
        app.update();
    }
    app
}

fn plugin(c: &mut Criterion) {
    let mut app = build(true);
    c.benchmark_group("plugin_systems")
        .bench_function("idle_1000", |b| {
            b.iter_custom(|iterations| {
                app.world_mut().resource_mut::<SetTimer>().total = Duration::ZERO;
                for _ in 0..iterations {
                    app.update();
                }
                app.world().resource::<SetTimer>().total
            });
        });
    let tasks = app.world().resource::<AnalysisStats>().tasks_started;
    assert_eq!(tasks, 1, "idle frames started no analysis");

    let mut group = c.benchmark_group("app_update");
    group.bench_function("with_plugin_1000", |b| b.iter(|| app.update()));
    let mut bare = build(false);
    group.bench_function("without_plugin_1000", |b| b.iter(|| bare.update()));
    group.finish();
}

criterion_group!(benches, plugin);
criterion_main!(benches);
