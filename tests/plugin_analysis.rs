//! Geometry analysis in a headless app: attributes appear, one task per mesh asset, only
//! what the styles need, re-analysis on modification, cancellation, and failures.

mod plugin_support;

use std::time::Duration;

use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use bevy_xtoon::analysis::{
    AnalysisError, AnalysisOptions, AnalysisSettings, AnalysisStatus, AnalyzeError, GeometryNeeds,
    MeshAnalysisMessage, MeshAnalysisRegistry, RequestMeshAnalysis, analyze_geometry,
};
use bevy_xtoon::geometry::{GeometryError, shapes};
use bevy_xtoon::material::{ATTRIBUTE_CURVATURE, ATTRIBUTE_SALIENCY};
use bevy_xtoon::quantity::Quantity;
use bevy_xtoon::style::{CurvatureSilhouette, PlainToon, SaliencyHighlight};
use plugin_support::*;

fn torus_mesh() -> (shapes::TestSurface, Mesh) {
    let torus = shapes::torus(1.0, 0.4, 48, 24);
    let mesh = mesh_of(&torus);
    (torus, mesh)
}

/// A torus mesh asset drawn by one new entity with `style`.
fn styled_torus(app: &mut App, style: impl Bundle) -> Handle<Mesh> {
    let handle = add_mesh(app, torus_mesh().1);
    app.world_mut().spawn((Mesh3d(handle.clone()), style));
    handle
}

fn status(app: &App, mesh: AssetId<Mesh>) -> Option<AnalysisStatus> {
    app.world().resource::<MeshAnalysisRegistry>().status(mesh)
}

/// A big mesh styled with saliency, once its analysis task is running.
fn running_saliency_task(app: &mut App) -> (Handle<Mesh>, Entity) {
    let handle = add_mesh(app, big_mesh());
    let entity = app
        .world_mut()
        .spawn((Mesh3d(handle.clone()), SaliencyHighlight::default()))
        .id();
    assert!(update_until(app, |app| {
        status(app, handle.id()) == Some(AnalysisStatus::Running)
    }));
    (handle, entity)
}

#[test]
fn saliency_style_gets_attributes_matching_direct_analysis() {
    let mut app = app();
    let (torus, mesh) = torus_mesh();
    let handle = add_mesh(&mut app, mesh);
    app.world_mut()
        .spawn((Mesh3d(handle.clone()), SaliencyHighlight::default()));
    assert!(update_until(&mut app, |app| is_ready(app, handle.id())));

    let expected = analyze_geometry(
        &torus.positions,
        Some(&torus.indices),
        GeometryNeeds::SALIENCY,
        &AnalysisOptions::default(),
    )
    .expect("a torus is valid input");
    let saliency = scalar_attribute(&app, &handle, ATTRIBUTE_SALIENCY).expect("saliency inserted");
    let curvature =
        scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).expect("curvature comes with it");
    assert_eq!(
        Some(saliency.clone()),
        expected.get(Quantity::Saliency).map(<[f32]>::to_vec)
    );
    assert_eq!(
        Some(curvature),
        expected.get(Quantity::Curvature).map(<[f32]>::to_vec)
    );
    assert_eq!(saliency.len(), torus.positions.len());
    assert!(saliency.iter().all(|s| (0.0..=1.0).contains(s)));
    let spread = saliency.iter().fold(0.0f32, |m, &s| m.max(s))
        - saliency.iter().fold(1.0f32, |m, &s| m.min(s));
    assert!(
        spread > 0.1,
        "saliency varies over a torus (spread {spread})"
    );

    let stats = stats(&app);
    assert_eq!(
        (stats.tasks_started, stats.saliency_computed, stats.ready),
        (1, 1, 1)
    );
    assert_eq!(status(&app, handle.id()), Some(AnalysisStatus::Ready));
    let ready: Vec<_> = messages_for(&app, handle.id());
    assert!(
        matches!(
            ready.as_slice(),
            [MeshAnalysisMessage::Ready {
                computed: GeometryNeeds::ALL,
                provided: GeometryNeeds::NONE,
                ..
            }]
        ),
        "{ready:?}"
    );
}

#[test]
fn hundred_entities_sharing_a_mesh_make_one_task_and_own_writes_do_not_retrigger() {
    let mut app = app();
    let (_, mesh) = torus_mesh();
    let handle = add_mesh(&mut app, mesh);
    for i in 0..100 {
        let mut entity = app.world_mut().spawn(Mesh3d(handle.clone()));
        // Mixed styles on one mesh: their needs are merged into one task.
        if i % 2 == 0 {
            entity.insert(CurvatureSilhouette::default());
        } else {
            entity.insert(SaliencyHighlight::default());
        }
    }
    assert!(update_until(&mut app, |app| is_ready(app, handle.id())));
    run_frames(&mut app, 30);
    let stats = stats(&app);
    assert_eq!(stats.tasks_started, 1, "{stats:?}");
    assert_eq!(stats.ready, 1, "{stats:?}");
    assert_eq!(messages_for(&app, handle.id()).len(), 1);
    assert_eq!(
        app.world()
            .resource::<MeshAnalysisRegistry>()
            .needs(handle.id()),
        GeometryNeeds::ALL
    );
}

#[test]
fn curvature_only_style_never_computes_saliency() {
    let mut app = app();
    let handle = styled_torus(&mut app, CurvatureSilhouette::default());
    assert!(update_until(&mut app, |app| is_ready(app, handle.id())));
    run_frames(&mut app, 10);
    assert!(scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).is_some());
    assert!(scalar_attribute(&app, &handle, ATTRIBUTE_SALIENCY).is_none());
    let stats = stats(&app);
    assert_eq!(
        (stats.curvature_computed, stats.saliency_computed),
        (1, 0),
        "{stats:?}"
    );
}

#[test]
fn styles_without_geometry_start_no_task() {
    let mut app = app();
    let handle = styled_torus(&mut app, PlainToon::default());
    run_frames(&mut app, 20);
    assert_eq!(stats(&app).tasks_started, 0);
    assert!(scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).is_none());
}

#[test]
fn adding_a_saliency_style_later_analyses_again_for_saliency() {
    let mut app = app();
    let handle = styled_torus(&mut app, CurvatureSilhouette::default());
    assert!(update_until(&mut app, |app| is_ready(app, handle.id())));
    app.world_mut()
        .spawn((Mesh3d(handle.clone()), SaliencyHighlight::default()));
    assert!(update_until(&mut app, |app| {
        scalar_attribute(app, &handle, ATTRIBUTE_SALIENCY).is_some()
    }));
    run_frames(&mut app, 10);
    let stats = stats(&app);
    assert_eq!(
        (stats.tasks_started, stats.saliency_computed),
        (2, 1),
        "{stats:?}"
    );
}

#[test]
fn modified_mesh_is_analyzed_again() {
    let mut app = app();
    let handle = styled_torus(&mut app, CurvatureSilhouette::default());
    assert!(update_until(&mut app, |app| is_ready(app, handle.id())));
    let before = scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).expect("analysed");

    // Same topology, thinner tube: the curvature pattern changes.
    let thinner = shapes::torus(1.0, 0.15, 48, 24);
    app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .get_mut(&handle)
        .expect("mesh exists")
        .insert_attribute(
            Mesh::ATTRIBUTE_POSITION,
            thinner
                .positions
                .iter()
                .map(|p| p.to_array())
                .collect::<Vec<_>>(),
        );
    assert!(update_until(&mut app, |app| {
        messages_for(app, handle.id())
            .iter()
            .filter(|m| matches!(m, MeshAnalysisMessage::Ready { .. }))
            .count()
            == 2
    }));
    let after = scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).expect("re-analysed");
    let expected = analyze_geometry(
        &thinner.positions,
        Some(&thinner.indices),
        GeometryNeeds::CURVATURE,
        &AnalysisOptions::default(),
    )
    .expect("valid torus");
    assert_eq!(
        Some(after.clone()),
        expected.get(Quantity::Curvature).map(<[f32]>::to_vec)
    );
    let largest_change = before
        .iter()
        .zip(&after)
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        largest_change > 0.05,
        "the attribute follows the new shape ({largest_change})"
    );
    run_frames(&mut app, 10);
    assert_eq!(stats(&app).tasks_started, 2);
}

/// A mesh big enough that its snapshot and task span several frames.
fn slow_settings() -> AnalysisSettings {
    AnalysisSettings {
        // One chunk per frame: the snapshot of this mesh takes dozens of frames.
        snapshot_budget: Duration::ZERO,
        ..AnalysisSettings::default()
    }
}

fn big_mesh() -> Mesh {
    mesh_of(&shapes::torus(1.0, 0.4, 192, 96))
}

#[test]
fn removed_mesh_cancels_its_snapshot_without_panic_or_insert() {
    let mut app = app_with(slow_settings());
    let handle = add_mesh(&mut app, big_mesh());
    let entity = app
        .world_mut()
        .spawn((Mesh3d(handle.clone()), SaliencyHighlight::default()))
        .id();
    run_frames(&mut app, 2);
    assert_eq!(status(&app, handle.id()), Some(AnalysisStatus::Snapshot));
    app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .remove(&handle);
    app.world_mut().despawn(entity);
    run_frames(&mut app, 60);
    let stats = stats(&app);
    assert_eq!(stats.tasks_started, 0, "{stats:?}");
    assert_eq!(stats.cancelled, 1, "{stats:?}");
    assert!(messages_for(&app, handle.id()).is_empty());
}

#[test]
fn removing_the_style_mid_analysis_cancels_the_task_and_inserts_nothing() {
    let mut app = app();
    let (handle, entity) = running_saliency_task(&mut app);
    app.world_mut()
        .entity_mut(entity)
        .remove::<SaliencyHighlight>();
    // Long enough for the task to have finished had it not been cancelled.
    run_frames(&mut app, 200);
    let stats = stats(&app);
    assert_eq!(
        (stats.tasks_started, stats.cancelled, stats.ready),
        (1, 1, 0),
        "{stats:?}"
    );
    assert!(scalar_attribute(&app, &handle, ATTRIBUTE_SALIENCY).is_none());
    assert!(scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).is_none());
    assert!(messages_for(&app, handle.id()).is_empty());
}

#[test]
fn removed_mesh_mid_task_inserts_nothing() {
    let mut app = app();
    let (handle, entity) = running_saliency_task(&mut app);
    app.world_mut().despawn(entity);
    app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .remove(&handle);
    run_frames(&mut app, 200);
    let stats = stats(&app);
    assert_eq!((stats.ready, stats.cancelled), (0, 1), "{stats:?}");
    assert!(messages_for(&app, handle.id()).is_empty());
}

#[test]
fn bad_meshes_fail_with_a_message_and_others_are_unaffected() {
    let mut app = app();
    let (_, good) = torus_mesh();
    let good = add_mesh(&mut app, good);

    let mut nan = mesh_of(&shapes::uv_sphere(1.0, 12, 6));
    if let Some(bevy::mesh::VertexAttributeValues::Float32x3(p)) =
        nan.attribute_mut(Mesh::ATTRIBUTE_POSITION)
    {
        p[5] = [f32::NAN, 0.0, 0.0];
    }
    let nan = add_mesh(&mut app, nan);
    let lines = add_mesh(
        &mut app,
        Mesh::new(PrimitiveTopology::LineList, RenderAssetUsages::default())
            .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, vec![[0.0f32, 0.0, 0.0]; 4]),
    );
    let no_positions = add_mesh(
        &mut app,
        Mesh::new(
            PrimitiveTopology::TriangleList,
            RenderAssetUsages::default(),
        ),
    );
    let bad_index = add_mesh(
        &mut app,
        Mesh::new(
            PrimitiveTopology::TriangleList,
            RenderAssetUsages::default(),
        )
        .with_inserted_attribute(
            Mesh::ATTRIBUTE_POSITION,
            vec![[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        )
        .with_inserted_indices(Indices::U32(vec![0, 1, 7])),
    );
    let render_only = add_mesh(&mut app, {
        let mut mesh = mesh_of(&shapes::uv_sphere(1.0, 12, 6));
        mesh.asset_usage = RenderAssetUsages::RENDER_WORLD;
        mesh
    });
    for mesh in [&good, &nan, &lines, &no_positions, &bad_index, &render_only] {
        app.world_mut()
            .spawn((Mesh3d(mesh.clone()), SaliencyHighlight::default()));
    }
    let failed = |app: &App, id: AssetId<Mesh>| -> Option<AnalysisError> {
        messages_for(app, id).into_iter().find_map(|m| match m {
            MeshAnalysisMessage::Failed { error, .. } => Some(error),
            _ => None,
        })
    };
    assert!(update_until(&mut app, |app| {
        is_ready(app, good.id())
            && [&nan, &lines, &no_positions, &bad_index, &render_only]
                .iter()
                .all(|m| failed(app, m.id()).is_some())
    }));
    assert!(matches!(
        failed(&app, nan.id()),
        Some(AnalysisError::Analyze(AnalyzeError::Geometry(
            GeometryError::NonFinitePosition { vertex: 5, .. }
        )))
    ));
    assert_eq!(
        failed(&app, lines.id()),
        Some(AnalysisError::Topology(PrimitiveTopology::LineList))
    );
    assert_eq!(
        failed(&app, no_positions.id()),
        Some(AnalysisError::NoPositions)
    );
    assert!(matches!(
        failed(&app, bad_index.id()),
        Some(AnalysisError::Analyze(AnalyzeError::Geometry(
            GeometryError::IndexOutOfRange { index: 7, .. }
        )))
    ));
    assert_eq!(
        failed(&app, render_only.id()),
        Some(AnalysisError::MainWorldDataNotKept)
    );
    assert!(scalar_attribute(&app, &good, ATTRIBUTE_SALIENCY).is_some());
    assert!(scalar_attribute(&app, &nan, ATTRIBUTE_SALIENCY).is_none());

    // Failures are reported once, not retried every frame.
    run_frames(&mut app, 20);
    for mesh in [&nan, &lines, &no_positions, &bad_index, &render_only] {
        assert_eq!(messages_for(&app, mesh.id()).len(), 1);
        assert!(matches!(
            status(&app, mesh.id()),
            Some(AnalysisStatus::Failed(_))
        ));
    }
    assert_eq!(stats(&app).failed, 5);
}

#[test]
fn mesh_without_indices_is_analyzed_as_a_triangle_soup() {
    let mut app = app();
    let soup = shapes::torus(1.0, 0.4, 24, 12).to_soup();
    let mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(
        Mesh::ATTRIBUTE_POSITION,
        soup.positions
            .iter()
            .map(|p| p.to_array())
            .collect::<Vec<_>>(),
    );
    let handle = add_mesh(&mut app, mesh);
    app.world_mut()
        .spawn((Mesh3d(handle.clone()), CurvatureSilhouette::default()));
    assert!(update_until(&mut app, |app| is_ready(app, handle.id())));
    let curvature = scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE).expect("analysed");
    let expected = analyze_geometry(
        &soup.positions,
        None,
        GeometryNeeds::CURVATURE,
        &AnalysisOptions::default(),
    )
    .expect("valid soup");
    assert_eq!(
        Some(curvature),
        expected.get(Quantity::Curvature).map(<[f32]>::to_vec)
    );
}

#[test]
fn manual_mode_analyses_only_requested_meshes() {
    let mut app = app_with(AnalysisSettings {
        automatic: false,
        ..AnalysisSettings::default()
    });
    let (_, a) = torus_mesh();
    let (_, b) = torus_mesh();
    let (a, b) = (add_mesh(&mut app, a), add_mesh(&mut app, b));
    for mesh in [&a, &b] {
        app.world_mut()
            .spawn((Mesh3d(mesh.clone()), CurvatureSilhouette::default()));
    }
    run_frames(&mut app, 20);
    assert_eq!(stats(&app).tasks_started, 0);
    app.world_mut().write_message(RequestMeshAnalysis {
        mesh: b.id(),
        needs: GeometryNeeds::CURVATURE,
    });
    assert!(update_until(&mut app, |app| is_ready(app, b.id())));
    run_frames(&mut app, 10);
    assert!(!is_ready(&app, a.id()));
    assert_eq!(stats(&app).tasks_started, 1);
}

#[test]
fn attributes_already_in_the_mesh_are_trusted() {
    let mut app = app();
    let (torus, mesh) = torus_mesh();
    let provided = vec![0.25f32; torus.positions.len()];
    let handle = add_mesh(
        &mut app,
        mesh.with_inserted_attribute(ATTRIBUTE_CURVATURE, provided.clone()),
    );
    app.world_mut()
        .spawn((Mesh3d(handle.clone()), CurvatureSilhouette::default()));
    assert!(update_until(&mut app, |app| is_ready(app, handle.id())));
    assert_eq!(stats(&app).tasks_started, 0);
    assert_eq!(stats(&app).provided, 1);
    assert_eq!(
        scalar_attribute(&app, &handle, ATTRIBUTE_CURVATURE),
        Some(provided)
    );
    assert!(matches!(
        messages_for(&app, handle.id()).as_slice(),
        [MeshAnalysisMessage::Ready {
            computed: GeometryNeeds::NONE,
            provided: GeometryNeeds::CURVATURE,
            ..
        }]
    ));
}
