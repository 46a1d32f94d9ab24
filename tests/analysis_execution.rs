//! The analysis without worker threads of its own: forced into the main thread
//! (`AnalysisExecution::MainThread`, what wasm32 gets) or onto Bevy's async compute pool, it
//! finishes, its attributes arrive and they equal the threaded result bit for bit.
//!
//! No test in this binary creates the plugin's own pool, except the one that compares with
//! it, and that one looks for the pool's threads before it creates its own.

mod plugin_support;

use std::time::Duration;

use bevy::prelude::*;
use bevy_xtoon::analysis::{
    AnalysisExecution, AnalysisOptions, AnalysisSettings, GeometryNeeds, MeshAnalysisMessage,
    analyze_geometry,
};
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::material::{ATTRIBUTE_CURVATURE, ATTRIBUTE_SALIENCY};
use bevy_xtoon::quantity::Quantity;
use bevy_xtoon::style::{CurvatureSilhouette, SaliencyHighlight};
use plugin_support::*;

fn settings(execution: AnalysisExecution) -> AnalysisSettings {
    AnalysisSettings {
        execution,
        ..default()
    }
}

/// Analyses a torus drawn with `SaliencyHighlight` in an app using `execution`; returns the
/// app, the mesh and its (saliency, curvature) attributes.
fn analysed_torus(execution: AnalysisExecution) -> (App, Handle<Mesh>, Vec<f32>, Vec<f32>) {
    let mut app = app_with(settings(execution));
    let torus = shapes::torus(1.0, 0.4, 48, 24);
    let handle = add_mesh(&mut app, mesh_of(&torus));
    app.world_mut()
        .spawn((Mesh3d(handle.clone()), SaliencyHighlight::default()));
    assert!(
        update_until(&mut app, |app| is_ready(app, handle.id())),
        "{execution:?}: no ready message within {WAIT:?}"
    );
    let saliency = scalar_attribute(&app, &handle, ATTRIBUTE_SALIENCY).expect("saliency");
    let curvature = scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).expect("curvature");
    (app, handle, saliency, curvature)
}

/// Names of this process's threads that belong to the plugin's analysis pool (Linux).
fn analysis_pool_threads() -> Vec<String> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    tasks
        .filter_map(|task| std::fs::read_to_string(task.ok()?.path().join("comm")).ok())
        .map(|name| name.trim().to_owned())
        .filter(|name| name.starts_with("xtoon-analysis"))
        .collect()
}

#[test]
fn main_thread_analysis_finishes_and_equals_the_threaded_one_bit_for_bit() {
    let (app, handle, saliency, curvature) = analysed_torus(AnalysisExecution::MainThread);
    let counters = stats(&app);
    assert_eq!(counters.tasks_started, 1);
    assert_eq!(counters.main_thread_runs, 1);
    assert_eq!(counters.async_compute_runs, 0);
    assert_eq!(counters.ready, 1);
    assert!(matches!(
        messages_for(&app, handle.id()).as_slice(),
        [MeshAnalysisMessage::Ready { computed, .. }]
            if *computed == GeometryNeeds::SALIENCY | GeometryNeeds::CURVATURE
    ));
    #[cfg(target_os = "linux")]
    assert_eq!(
        analysis_pool_threads(),
        Vec::<String>::new(),
        "the main-thread mode started the analysis pool"
    );
    drop(app);

    let (_threaded_app, _, threaded_saliency, threaded_curvature) =
        analysed_torus(AnalysisExecution::Threads);
    #[cfg(target_os = "linux")]
    assert!(
        !analysis_pool_threads().is_empty(),
        "the threaded mode ran without its pool, so the comparison compares nothing"
    );
    assert_eq!(
        saliency.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        threaded_saliency
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    );
    assert_eq!(
        curvature.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        threaded_curvature
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    );
}

#[test]
fn async_compute_analysis_finishes_and_equals_the_direct_analysis() {
    let (app, _, saliency, curvature) = analysed_torus(AnalysisExecution::AsyncCompute);
    let counters = stats(&app);
    assert_eq!(counters.tasks_started, 1);
    assert_eq!(counters.async_compute_runs, 1);
    assert_eq!(counters.main_thread_runs, 0);
    let torus = shapes::torus(1.0, 0.4, 48, 24);
    let expected = analyze_geometry(
        &torus.positions,
        Some(&torus.indices),
        GeometryNeeds::SALIENCY,
        &AnalysisOptions::default(),
    )
    .expect("a torus is valid input");
    assert_eq!(
        Some(saliency),
        expected.get(Quantity::Saliency).map(<[f32]>::to_vec)
    );
    assert_eq!(
        Some(curvature),
        expected.get(Quantity::Curvature).map(<[f32]>::to_vec)
    );
}

/// Three meshes whose snapshots complete in one frame; returns, per mesh, the update after
/// which its ready message had arrived.
fn ready_frames(main_thread_budget: Duration) -> Vec<usize> {
    let mut app = app_with(AnalysisSettings {
        execution: AnalysisExecution::MainThread,
        main_thread_budget,
        // Every snapshot completes in the frame it starts in.
        snapshot_budget: Duration::from_secs(3600),
        ..default()
    });
    let meshes: Vec<Handle<Mesh>> = [(32, 16), (40, 20), (48, 24)]
        .into_iter()
        .map(|(major, minor)| add_mesh(&mut app, mesh_of(&shapes::torus(1.0, 0.4, major, minor))))
        .collect();
    for mesh in &meshes {
        app.world_mut()
            .spawn((Mesh3d(mesh.clone()), CurvatureSilhouette::default()));
    }
    let mut frames = vec![None; meshes.len()];
    let mut frame = 0;
    let done = update_until(&mut app, |app| {
        frame += 1;
        for (slot, mesh) in frames.iter_mut().zip(&meshes) {
            if slot.is_none() && is_ready(app, mesh.id()) {
                *slot = Some(frame);
            }
        }
        frames.iter().all(Option::is_some)
    });
    assert!(done, "not every mesh was analysed within {WAIT:?}");
    assert_eq!(stats(&app).main_thread_runs, 3);
    frames.into_iter().flatten().collect()
}

#[test]
fn main_thread_budget_bounds_the_analyses_per_frame() {
    // No budget: one whole mesh per frame, so three meshes take three frames.
    let mut one_per_frame = ready_frames(Duration::ZERO);
    one_per_frame.sort_unstable();
    one_per_frame.dedup();
    assert_eq!(one_per_frame.len(), 3, "ready in frames {one_per_frame:?}");
    // A budget no analysis reaches: all three in the same frame.
    let all_at_once = ready_frames(Duration::from_secs(3600));
    assert!(
        all_at_once.iter().all(|frame| *frame == all_at_once[0]),
        "ready in frames {all_at_once:?}"
    );
}
