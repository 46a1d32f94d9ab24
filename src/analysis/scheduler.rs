//! [`run_analysis`]: the per-frame state machine that snapshots meshes within the frame
//! budget, runs their analysis on the pool and inserts the results.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, PrimitiveTopology, VertexAttributeValues};
use bevy::platform::time::Instant;
use bevy::prelude::*;

use super::registry::{MeshEntry, Phase, Preparing, RunningTask, SNAPSHOT_CHUNK, Snapshot};
use super::{
    AnalysisError, AnalysisExecution, AnalysisSettings, AnalysisStats, AnalyzeError,
    GeometryAttributes, GeometryNeeds, MeshAnalysisMessage, MeshAnalysisRegistry,
    RequestMeshAnalysis,
};
use crate::background::{BackgroundJob, JobPoll};
use crate::quantity::{Quantity, present_in, vertex_attribute};
use xtoon_geometry::analyze_geometry_cancellable;

/// Whether this target can start threads at all (wasm32 without threads cannot: rayon's
/// and Bevy's pools fall back to the calling thread there).
const THREADS_AVAILABLE: bool = !cfg!(target_arch = "wasm32");

/// Where this frame's new work goes, resolved from [`AnalysisSettings::execution`].
pub(super) enum Runner {
    /// The analysis's own pool (`None`: rayon's global pool).
    Pool(Option<Arc<rayon::ThreadPool>>),
    /// Bevy's `AsyncComputeTaskPool`.
    AsyncCompute,
    /// Inside the analysis system, within the main-thread budget.
    MainThread,
}

/// The analysis system's memory of the platform: whether creating the pool failed under
/// [`AnalysisExecution::Auto`], so that the main thread is used from then on.
#[derive(Default)]
pub(crate) struct ExecutionState {
    pool_failed: bool,
}

fn runner(
    registry: &mut MeshAnalysisRegistry,
    settings: &AnalysisSettings,
    state: &mut ExecutionState,
) -> Result<Runner, AnalysisError> {
    match settings.execution {
        AnalysisExecution::Threads => registry.thread_pool(settings).map(Runner::Pool),
        AnalysisExecution::MainThread => Ok(Runner::MainThread),
        AnalysisExecution::AsyncCompute => Ok(
            if THREADS_AVAILABLE && bevy::tasks::AsyncComputeTaskPool::try_get().is_some() {
                Runner::AsyncCompute
            } else {
                Runner::MainThread
            },
        ),
        AnalysisExecution::Auto => {
            if !THREADS_AVAILABLE || state.pool_failed {
                return Ok(Runner::MainThread);
            }
            match registry.thread_pool(settings) {
                Ok(pool) => Ok(Runner::Pool(pool)),
                Err(error) => {
                    state.pool_failed = true;
                    warn!(
                        "bevy_xtoon: {error}; meshes are analysed on the main thread instead \
                         (AnalysisExecution::MainThread)"
                    );
                    Ok(Runner::MainThread)
                }
            }
        }
    }
}

/// Creates the analysis pool while the app is built, where the settings will use it, so
/// that no frame pays for starting threads. A failure is only reported here: under
/// [`AnalysisExecution::Auto`] the analysis then runs on the main thread, under
/// [`AnalysisExecution::Threads`] each analysis fails with it.
pub(crate) fn start_analysis_pool(
    registry: &mut MeshAnalysisRegistry,
    settings: &AnalysisSettings,
) -> Result<(), AnalysisError> {
    let wanted = match settings.execution {
        AnalysisExecution::Threads => true,
        AnalysisExecution::Auto => THREADS_AVAILABLE,
        AnalysisExecution::AsyncCompute | AnalysisExecution::MainThread => false,
    };
    if wanted {
        registry.thread_pool(settings)?;
    }
    Ok(())
}

/// Cancels in-flight work; counts it.
pub(super) fn cancel(entry: &mut MeshEntry, stats: &mut AnalysisStats) {
    if entry.phase.is_busy() {
        stats.cancelled += 1;
    }
    entry.phase = Phase::Idle;
}

/// Reads mesh events and requests, then advances every mesh that needs work.
#[allow(
    clippy::too_many_arguments,
    reason = "one system owns the whole state machine"
)]
pub(crate) fn run_analysis(
    mut registry: ResMut<MeshAnalysisRegistry>,
    settings: Res<AnalysisSettings>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut mesh_events: MessageReader<AssetEvent<Mesh>>,
    mut requests: MessageReader<RequestMeshAnalysis>,
    mut messages: MessageWriter<MeshAnalysisMessage>,
    mut stats: ResMut<AnalysisStats>,
    mut state: Local<ExecutionState>,
) {
    let registry = &mut *registry;
    let state = &mut *state;
    for event in mesh_events.read() {
        match *event {
            AssetEvent::Modified { id } => {
                let Some(entry) = registry.entries.get_mut(&id) else {
                    continue;
                };
                if entry.own_writes > 0 {
                    entry.own_writes -= 1;
                    continue;
                }
                entry.generation += 1;
                entry.fresh = false;
                entry.failed = None;
                entry.announced = GeometryNeeds::NONE;
                cancel(entry, &mut stats);
                registry.dirty.insert(id);
            }
            AssetEvent::Added { id } | AssetEvent::LoadedWithDependencies { id } => {
                if registry.entries.contains_key(&id) {
                    registry.dirty.insert(id);
                }
            }
            AssetEvent::Removed { id } | AssetEvent::Unused { id } => {
                let Some(mut entry) = registry.entries.remove(&id) else {
                    continue;
                };
                cancel(&mut entry, &mut stats);
                registry.busy.remove(&id);
                registry.dirty.remove(&id);
                if !entry.is_unused() {
                    // Entities still refer to the id (a later insert may bring it back):
                    // keep their registrations, forget everything about the old data.
                    registry.entries.insert(
                        id,
                        MeshEntry {
                            users: entry.users,
                            requested: entry.requested,
                            ..default()
                        },
                    );
                }
            }
        }
    }
    if settings.is_changed() && !settings.is_added() {
        // New settings may name a pool that can be created.
        state.pool_failed = false;
        // E.g. automatic analysis switched on: every known mesh may need work now.
        registry.dirty.extend(registry.entries.keys().copied());
    }
    for request in requests.read() {
        let entry = registry.entries.entry(request.mesh).or_default();
        entry.requested |= request.needs;
        registry.dirty.insert(request.mesh);
    }

    if !registry.dirty.is_empty() {
        let dirty: Vec<AssetId<Mesh>> = registry.dirty.drain().collect();
        for id in dirty {
            evaluate(
                registry,
                id,
                &settings,
                state,
                &meshes,
                &mut messages,
                &mut stats,
            );
        }
    }
    if !registry.busy.is_empty() {
        advance(
            registry,
            &settings,
            state,
            &mut meshes,
            &mut messages,
            &mut stats,
        );
    }
}

fn fail(
    id: AssetId<Mesh>,
    entry: &mut MeshEntry,
    error: AnalysisError,
    messages: &mut MessageWriter<MeshAnalysisMessage>,
    stats: &mut AnalysisStats,
) {
    if entry.failed.as_ref() != Some(&error) {
        if error == AnalysisError::MainWorldDataNotKept {
            warn!("bevy_xtoon: mesh {id}: {error}");
        } else {
            error!(
                "bevy_xtoon: cannot analyse mesh {id}: {error}; it renders with the fallback values"
            );
        }
        stats.failed += 1;
        messages.write(MeshAnalysisMessage::Failed {
            mesh: id,
            error: error.clone(),
        });
    }
    entry.failed = Some(error);
    entry.phase = Phase::Idle;
}

/// Decides what `id` needs now and starts (or cancels) work accordingly.
fn evaluate(
    registry: &mut MeshAnalysisRegistry,
    id: AssetId<Mesh>,
    settings: &AnalysisSettings,
    state: &mut ExecutionState,
    meshes: &Assets<Mesh>,
    messages: &mut MessageWriter<MeshAnalysisMessage>,
    stats: &mut AnalysisStats,
) {
    let Some(entry) = registry.entries.get_mut(&id) else {
        return;
    };
    let required = entry.required(settings.automatic);
    if required.is_empty() {
        cancel(entry, stats);
        registry.busy.remove(&id);
        return;
    }
    let Some(mesh) = meshes.get(id) else {
        // Not loaded yet; `Added` / `LoadedWithDependencies` brings it back here.
        return;
    };
    if entry.failed.is_some() {
        return;
    }
    let present = present_in(mesh);
    let provided = present.difference(entry.ours);
    let trusted = if entry.fresh {
        provided | (entry.ours & present)
    } else {
        provided
    };
    let missing = required.difference(trusted);
    if missing.is_empty() {
        if entry.phase.is_busy() {
            cancel(entry, stats);
            registry.busy.remove(&id);
        }
        if !entry.announced.contains(required) {
            if !provided.intersection(required).is_empty() && entry.ours.is_empty() {
                stats.provided += 1;
            }
            entry.announced = required;
            messages.write(MeshAnalysisMessage::Ready {
                mesh: id,
                computed: GeometryNeeds::NONE,
                provided: provided.intersection(required),
                elapsed: Duration::ZERO,
            });
        }
        return;
    }
    if entry.phase.needs().contains(missing) {
        return;
    }
    // Restart with everything missing (a running task for fewer needs is superseded).
    cancel(entry, stats);
    registry.busy.remove(&id);
    let (vertex_count, index_count) = match snapshot_sizes(mesh) {
        Ok(sizes) => sizes,
        Err(error) => {
            fail(id, entry, error, messages, stats);
            return;
        }
    };
    let runner = match runner(registry, settings, state) {
        Ok(runner) => runner,
        Err(error) => {
            if let Some(entry) = registry.entries.get_mut(&id) {
                fail(id, entry, error, messages, stats);
            }
            return;
        }
    };
    let Some(entry) = registry.entries.get_mut(&id) else {
        return;
    };
    let allocate = move || {
        let mut positions = Vec::new();
        positions.resize(vertex_count, [0.0f32; 3]);
        #[allow(
            clippy::slow_vector_initialization,
            reason = "`vec![0; n]` maps zero pages lazily; the point is to touch them here"
        )]
        let indices = index_count.map(|count| {
            let mut indices = Vec::new();
            indices.resize(count, 0u32);
            indices
        });
        (positions, indices)
    };
    // Touching the pages is the slow part; it runs on the analysis pool (at background
    // priority) so that it never competes with the app's threads for a core. Without
    // threads the buffers are zero pages mapped lazily (`vec!` of zeros), so the faults are
    // spread over the budgeted snapshot chunks instead.
    let task = match runner {
        Runner::Pool(pool) => BackgroundJob::spawn_on(pool.as_deref(), allocate),
        Runner::AsyncCompute => BackgroundJob::spawn_async_compute(allocate),
        Runner::MainThread => BackgroundJob::inline(move || {
            (
                vec![[0.0f32; 3]; vertex_count],
                index_count.map(|count| vec![0u32; count]),
            )
        }),
    };
    entry.phase = Phase::Preparing(Preparing {
        needs: missing,
        task,
    });
    registry.busy.insert(id);
}

/// The vertex and index counts a snapshot of `mesh` copies, once it is known that the mesh
/// can be analysed at all.
fn snapshot_sizes(mesh: &Mesh) -> Result<(usize, Option<usize>), AnalysisError> {
    if !mesh.asset_usage.contains(RenderAssetUsages::MAIN_WORLD) {
        return Err(AnalysisError::MainWorldDataNotKept);
    }
    let topology = mesh.primitive_topology();
    if topology != PrimitiveTopology::TriangleList {
        return Err(AnalysisError::Topology(topology));
    }
    let vertex_count = match mesh.try_attribute(Mesh::ATTRIBUTE_POSITION) {
        Ok(VertexAttributeValues::Float32x3(positions)) => positions.len(),
        Ok(_) => return Err(AnalysisError::PositionFormat),
        Err(bevy::mesh::MeshAccessError::NotFound) => return Err(AnalysisError::NoPositions),
        Err(bevy::mesh::MeshAccessError::ExtractedToRenderWorld) => {
            return Err(AnalysisError::MainWorldDataNotKept);
        }
    };
    let index_count = mesh
        .try_indices_option()
        .map_err(|_| AnalysisError::MainWorldDataNotKept)?
        .map(Indices::len);
    Ok((vertex_count, index_count))
}

/// Copies a chunk of every snapshot within the frame budget, spawns tasks for complete
/// snapshots and collects finished tasks.
fn advance(
    registry: &mut MeshAnalysisRegistry,
    settings: &AnalysisSettings,
    state: &mut ExecutionState,
    meshes: &mut Assets<Mesh>,
    messages: &mut MessageWriter<MeshAnalysisMessage>,
    stats: &mut AnalysisStats,
) {
    let started = Instant::now();
    // Whether this frame already ran an analysis on the main thread.
    let mut ran_inline = false;
    let busy: Vec<AssetId<Mesh>> = registry.busy.iter().copied().collect();
    for id in busy {
        let Some(entry) = registry.entries.get_mut(&id) else {
            registry.busy.remove(&id);
            continue;
        };
        match &mut entry.phase {
            Phase::Idle => {
                registry.busy.remove(&id);
            }
            Phase::Preparing(preparing) => {
                let (positions, indices) = match preparing.task.poll() {
                    JobPoll::Pending => continue,
                    JobPoll::Done(buffers) => buffers,
                    JobPoll::Failed => {
                        registry.busy.remove(&id);
                        fail(id, entry, AnalysisError::Panicked, messages, stats);
                        continue;
                    }
                };
                entry.phase = Phase::Snapshot(Box::new(Snapshot {
                    needs: preparing.needs,
                    positions,
                    positions_done: 0,
                    indices,
                    indices_done: 0,
                }));
            }
            Phase::Snapshot(snapshot) => {
                let Some(mesh) = meshes.get(id) else {
                    cancel(entry, stats);
                    registry.busy.remove(&id);
                    continue;
                };
                match copy_chunks(snapshot, mesh, started, settings.snapshot_budget) {
                    Ok(false) => {}
                    Ok(true) => {
                        let Phase::Snapshot(snapshot) = std::mem::take(&mut entry.phase) else {
                            continue;
                        };
                        let runner = match runner(registry, settings, state) {
                            Ok(runner) => runner,
                            Err(error) => {
                                if let Some(entry) = registry.entries.get_mut(&id) {
                                    fail(id, entry, error, messages, stats);
                                }
                                registry.busy.remove(&id);
                                continue;
                            }
                        };
                        let Some(entry) = registry.entries.get_mut(&id) else {
                            continue;
                        };
                        stats.async_compute_runs +=
                            u64::from(matches!(runner, Runner::AsyncCompute));
                        entry.phase = Phase::Running(spawn_task(
                            *snapshot,
                            entry.generation,
                            settings,
                            runner,
                        ));
                        stats.tasks_started += 1;
                    }
                    Err(Restart) => {
                        // The mesh changed under the copy; start over with its new data.
                        cancel(entry, stats);
                        registry.busy.remove(&id);
                        registry.dirty.insert(id);
                    }
                }
            }
            Phase::Running(running) => {
                if running.task.is_deferred() {
                    // Main-thread analysis: whole meshes, while the frame's budget lasts
                    // (the first one of a frame always runs, so work always progresses).
                    if ran_inline && started.elapsed() >= settings.main_thread_budget {
                        continue;
                    }
                    ran_inline = true;
                    running.task.run_deferred();
                    stats.main_thread_runs += 1;
                }
                let (result, elapsed) = match running.task.poll() {
                    JobPoll::Pending => continue,
                    JobPoll::Done(outcome) => outcome,
                    JobPoll::Failed => (Err(AnalysisError::Panicked), Duration::ZERO),
                };
                let (needs, generation, vertex_count) =
                    (running.needs, running.generation, running.vertex_count);
                entry.phase = Phase::Idle;
                registry.busy.remove(&id);
                registry.dirty.insert(id);
                if generation != entry.generation {
                    stats.stale_discarded += 1;
                    continue;
                }
                match result {
                    Ok(attributes) => {
                        if !needs.is_empty() {
                            let computed = attributes.computed();
                            stats.curvature_computed +=
                                u64::from(computed.contains(GeometryNeeds::CURVATURE));
                            stats.saliency_computed +=
                                u64::from(computed.contains(GeometryNeeds::SALIENCY));
                        }
                        insert_attributes(
                            id,
                            entry,
                            attributes,
                            vertex_count,
                            elapsed,
                            meshes,
                            messages,
                            stats,
                        );
                    }
                    Err(AnalysisError::Analyze(AnalyzeError::Cancelled)) => {}
                    Err(error) => fail(id, entry, error, messages, stats),
                }
            }
        }
    }
}

#[allow(clippy::too_many_arguments, reason = "plain helper of `advance`")]
fn insert_attributes(
    id: AssetId<Mesh>,
    entry: &mut MeshEntry,
    mut attributes: GeometryAttributes,
    vertex_count: usize,
    elapsed: Duration,
    meshes: &mut Assets<Mesh>,
    messages: &mut MessageWriter<MeshAnalysisMessage>,
    stats: &mut AnalysisStats,
) {
    let computed = attributes.computed();
    let Some(mesh) = meshes.get_mut_untracked(id) else {
        return;
    };
    let current = mesh
        .try_attribute(Mesh::ATTRIBUTE_POSITION)
        .map_or(usize::MAX, VertexAttributeValues::len);
    if current != vertex_count {
        stats.stale_discarded += 1;
        return;
    }
    // Marks the mesh modified (the render world re-uploads it) only now that it is
    // certain to change.
    let Some(mesh) = meshes.get_mut(id) else {
        return;
    };
    let mesh = mesh.into_inner();
    entry.own_writes += 1;
    let mut inserted = GeometryNeeds::NONE;
    for quantity in Quantity::ALL {
        if let Some(values) = attributes.take(quantity)
            && mesh
                .try_insert_attribute(vertex_attribute(quantity), values)
                .is_ok()
        {
            inserted |= quantity.need();
        }
    }
    if inserted != computed {
        fail(
            id,
            entry,
            AnalysisError::MainWorldDataNotKept,
            messages,
            stats,
        );
        return;
    }
    entry.ours |= inserted;
    entry.fresh = true;
    let provided = present_in(mesh).difference(entry.ours);
    entry.announced |= inserted | provided;
    stats.ready += 1;
    messages.write(MeshAnalysisMessage::Ready {
        mesh: id,
        computed: inserted,
        provided,
        elapsed,
    });
}

/// Marker error: the mesh no longer matches the snapshot in progress.
struct Restart;

/// Copies chunks until the budget is used; returns whether the snapshot is complete.
fn copy_chunks(
    snapshot: &mut Snapshot,
    mesh: &Mesh,
    started: Instant,
    budget: Duration,
) -> Result<bool, Restart> {
    let Ok(VertexAttributeValues::Float32x3(positions)) =
        mesh.try_attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        return Err(Restart);
    };
    if positions.len() != snapshot.positions.len() {
        return Err(Restart);
    }
    let indices = match mesh.try_indices_option() {
        Ok(indices) => indices,
        Err(_) => return Err(Restart),
    };
    if indices.map(Indices::len) != snapshot.indices.as_ref().map(Vec::len) {
        return Err(Restart);
    }
    let mut first = true;
    loop {
        if !first && started.elapsed() >= budget {
            return Ok(false);
        }
        first = false;
        let done = snapshot.positions_done;
        if done < positions.len() {
            let end = (done + SNAPSHOT_CHUNK).min(positions.len());
            snapshot.positions[done..end].copy_from_slice(&positions[done..end]);
            snapshot.positions_done = end;
            continue;
        }
        let (Some(target), Some(source)) = (snapshot.indices.as_mut(), indices) else {
            return Ok(true);
        };
        let done = snapshot.indices_done;
        if done >= source.len() {
            return Ok(true);
        }
        let end = (done + SNAPSHOT_CHUNK).min(source.len());
        match source {
            Indices::U16(values) => {
                for (to, &from) in target[done..end].iter_mut().zip(&values[done..end]) {
                    *to = u32::from(from);
                }
            }
            Indices::U32(values) => target[done..end].copy_from_slice(&values[done..end]),
        }
        snapshot.indices_done = end;
    }
}

fn spawn_task(
    snapshot: Snapshot,
    generation: u64,
    settings: &AnalysisSettings,
    runner: Runner,
) -> RunningTask {
    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    let options = settings.options;
    let needs = snapshot.needs;
    let vertex_count = snapshot.positions.len();
    let work = move || {
        let start = Instant::now();
        let positions: Vec<Vec3> = snapshot
            .positions
            .iter()
            .copied()
            .map(Vec3::from_array)
            .collect();
        drop(snapshot.positions);
        let result = analyze_geometry_cancellable(
            &positions,
            snapshot.indices.as_deref(),
            needs,
            &options,
            &flag,
        )
        .map_err(AnalysisError::Analyze);
        (result, start.elapsed())
    };
    let task = match runner {
        Runner::Pool(pool) => BackgroundJob::spawn_on(pool.as_deref(), work),
        Runner::AsyncCompute => BackgroundJob::spawn_async_compute(work),
        Runner::MainThread => BackgroundJob::deferred(work),
    };
    RunningTask {
        needs,
        generation,
        vertex_count,
        cancel,
        task,
    }
}
