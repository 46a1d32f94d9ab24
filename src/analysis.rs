//! Per-mesh geometry analysis: curvature and saliency computed off the main thread and
//! written into the mesh as [`ATTRIBUTE_CURVATURE`] / [`ATTRIBUTE_SALIENCY`].
//!
//! The style systems ([`crate::style`]) tell the [`MeshAnalysisRegistry`] which mesh
//! assets their entities draw and what each style needs ([`GeometryNeeds`]). Per mesh
//! asset, one piece of work computes the union of those needs:
//!
//! 1. **Snapshot**: destination buffers are allocated and touched on the analysis pool,
//!    then positions and indices are copied into them on the main thread within
//!    [`AnalysisSettings::snapshot_budget`] per frame, so even a mesh of millions of
//!    vertices never stalls a frame on the copy.
//! 2. **Task** on the analysis pool (its own rayon pool, created with the plugin, one thread
//!    fewer than the cores, in Linux's `SCHED_IDLE` class by default:
//!    [`AnalysisSettings::threads`], [`AnalysisSettings::background_priority`]):
//!    [`analyze_geometry`] welds the surface, estimates curvature and, only if a style
//!    needs it, saliency. Jobs are queued on the pool directly rather than through Bevy's
//!    async compute pool, whose normal-priority thread, once woken, held the main thread's
//!    core for milliseconds on a 2-core machine.
//! 3. **Insert** (main thread, O(1)): the result vectors are moved into the mesh, and a
//!    [`MeshAnalysisMessage`] goes out.
//!
//! Rules the registry follows:
//!
//! - Attributes already in a mesh that the plugin did not write (baked with
//!   [`crate::bake`], or set by the application) are trusted: nothing is computed for them.
//! - The plugin's own writes do not trigger analysis again (it counts the
//!   [`AssetEvent::Modified`] events it causes and skips them).
//! - Any other modification makes the plugin's attributes stale: running work is cancelled
//!   and the mesh is analysed again; a result that no longer matches the mesh is discarded.
//! - A mesh asset that is removed, or no longer drawn by any style that needs geometry,
//!   cancels its work.
//! - A failure (non-triangle topology, NaN positions, no main-world data, …) is logged
//!   once and reported in a [`MeshAnalysisMessage::Failed`]; the mesh then renders with the
//!   material's fallback values until it is modified.
//!
//! [`ATTRIBUTE_CURVATURE`]: crate::material::ATTRIBUTE_CURVATURE
//! [`ATTRIBUTE_SALIENCY`]: crate::material::ATTRIBUTE_SALIENCY

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bevy::asset::RenderAssetUsages;
use bevy::ecs::entity::EntityHashMap;
use bevy::mesh::{Indices, PrimitiveTopology, VertexAttributeValues};
use bevy::platform::collections::{HashMap, HashSet};
use bevy::platform::time::Instant;
use bevy::prelude::*;

use crate::background::{BackgroundJob, JobPoll};

use crate::geometry::{
    CurvatureMethod, CurvatureNormalization, GeometryError, SaliencyError, SaliencyOptions,
    SurfaceMesh, mesh_saliency, normalize_curvature,
};
use crate::material::{ATTRIBUTE_CURVATURE, ATTRIBUTE_SALIENCY};

/// Which per-vertex geometry a style (or a mesh) needs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Reflect)]
#[reflect(Debug, PartialEq, Default, Clone)]
pub struct GeometryNeeds {
    /// Normalised mean curvature ([`ATTRIBUTE_CURVATURE`]).
    pub curvature: bool,
    /// Mesh saliency ([`ATTRIBUTE_SALIENCY`]).
    pub saliency: bool,
}

impl GeometryNeeds {
    /// Nothing.
    pub const NONE: GeometryNeeds = GeometryNeeds {
        curvature: false,
        saliency: false,
    };
    /// Curvature only.
    pub const CURVATURE: GeometryNeeds = GeometryNeeds {
        curvature: true,
        saliency: false,
    };
    /// Saliency only.
    pub const SALIENCY: GeometryNeeds = GeometryNeeds {
        curvature: false,
        saliency: true,
    };
    /// Curvature and saliency.
    pub const BOTH: GeometryNeeds = GeometryNeeds {
        curvature: true,
        saliency: true,
    };

    /// Whether nothing is needed.
    pub fn is_empty(self) -> bool {
        !self.curvature && !self.saliency
    }

    /// Everything in `self` or `other`.
    pub fn union(self, other: GeometryNeeds) -> GeometryNeeds {
        GeometryNeeds {
            curvature: self.curvature || other.curvature,
            saliency: self.saliency || other.saliency,
        }
    }

    /// Everything in both.
    pub fn intersection(self, other: GeometryNeeds) -> GeometryNeeds {
        GeometryNeeds {
            curvature: self.curvature && other.curvature,
            saliency: self.saliency && other.saliency,
        }
    }

    /// What is in `self` but not in `other`.
    pub fn difference(self, other: GeometryNeeds) -> GeometryNeeds {
        GeometryNeeds {
            curvature: self.curvature && !other.curvature,
            saliency: self.saliency && !other.saliency,
        }
    }

    /// Whether everything in `other` is in `self`.
    pub fn contains(self, other: GeometryNeeds) -> bool {
        other.difference(self).is_empty()
    }

    /// The attributes `mesh` has; none if its data left the main world.
    pub fn present_in(mesh: &Mesh) -> GeometryNeeds {
        GeometryNeeds {
            curvature: mesh
                .try_contains_attribute(ATTRIBUTE_CURVATURE)
                .unwrap_or(false),
            saliency: mesh
                .try_contains_attribute(ATTRIBUTE_SALIENCY)
                .unwrap_or(false),
        }
    }
}

/// How curvature and saliency are computed; shared by the runtime analysis and
/// [`crate::bake`], so baked and computed attributes agree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalysisOptions {
    /// Curvature estimator; its mean curvature also feeds saliency.
    pub curvature_method: CurvatureMethod,
    /// How mean curvature is mapped to `[0, 1]` for the curvature attribute.
    pub curvature_normalization: CurvatureNormalization,
    /// Saliency parameters ([`SaliencyOptions::mode`] picks exact or fast evaluation).
    pub saliency: SaliencyOptions,
}

impl Default for AnalysisOptions {
    /// The default curvature estimator and normalisation, and automatic saliency: exact
    /// where it is cheaper (small meshes), fast (bounded cost per vertex) where exact would
    /// grow quadratically under refinement; see [`crate::geometry::SaliencyMode`].
    fn default() -> Self {
        AnalysisOptions {
            curvature_method: CurvatureMethod::default(),
            curvature_normalization: CurvatureNormalization::default(),
            saliency: SaliencyOptions::auto(),
        }
    }
}

/// Runtime settings of the analysis; a resource, so they can be changed while the app
/// runs (they apply to work started afterwards).
#[derive(Resource, Clone, Debug)]
pub struct AnalysisSettings {
    /// How geometry is computed.
    pub options: AnalysisOptions,
    /// Analyse meshes as soon as a style that needs geometry draws them. When off, only
    /// meshes named in a [`RequestMeshAnalysis`] message are analysed.
    pub automatic: bool,
    /// Main-thread time per frame spent copying mesh data for analysis tasks (all meshes
    /// together; at least one chunk of 4 096 elements per frame is always copied).
    pub snapshot_budget: Duration,
    /// Threads of the analysis's own pool; `None`: [`default_analysis_threads`], one
    /// fewer than the cores.
    pub threads: Option<usize>,
    /// Run the analysis on its own pool of threads at background priority (on Linux the
    /// `SCHED_IDLE` class), so that when cores are short the app's threads preempt it at
    /// once instead of waiting for a time slice. Off, with `threads` `None`, uses rayon's global pool.
    pub background_priority: bool,
}

impl Default for AnalysisSettings {
    fn default() -> Self {
        AnalysisSettings {
            options: AnalysisOptions::default(),
            automatic: true,
            snapshot_budget: Duration::from_micros(100),
            threads: None,
            background_priority: true,
        }
    }
}

/// Why a mesh could not be analysed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// Only triangle lists can be analysed.
    #[error("primitive topology {0:?} is not supported; only TriangleList meshes can be analysed")]
    Topology(PrimitiveTopology),
    /// The mesh has no `Mesh::ATTRIBUTE_POSITION`.
    #[error("the mesh has no vertex positions")]
    NoPositions,
    /// Positions are not `Float32x3`.
    #[error("vertex positions are not Float32x3")]
    PositionFormat,
    /// The mesh was created without [`RenderAssetUsages::MAIN_WORLD`], so its vertex data
    /// is not (or will not stay) readable on the CPU.
    #[error(
        "the mesh's RenderAssetUsages lack MAIN_WORLD, so its vertex data leaves the main world \
         and cannot be analysed; create it with RenderAssetUsages::default() or bake the \
         attributes into the file (`xtoon bake`)"
    )]
    MainWorldDataNotKept,
    /// The geometry itself is unusable (NaN positions, no triangles, bad indices, …).
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// Saliency could not be computed (invalid options).
    #[error(transparent)]
    Saliency(#[from] SaliencyError),
    /// The work was cancelled before it finished.
    #[error("the analysis was cancelled")]
    Cancelled,
    /// The worker thread pool could not be created.
    #[error("could not start the analysis thread pool: {0}")]
    ThreadPool(String),
    /// The analysis panicked (a bug in bevy_xtoon: please report it with the mesh).
    #[error("the analysis panicked")]
    Panicked,
}

/// Curvature and/or saliency per original vertex, in `[0, 1]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeometryAttributes {
    /// Normalised mean curvature, if computed.
    pub curvature: Option<Vec<f32>>,
    /// Saliency, if computed.
    pub saliency: Option<Vec<f32>>,
}

impl GeometryAttributes {
    /// Which attributes are present.
    pub fn computed(&self) -> GeometryNeeds {
        GeometryNeeds {
            curvature: self.curvature.is_some(),
            saliency: self.saliency.is_some(),
        }
    }
}

/// Computes `needs` for a triangle list (`indices`, or `0..n` when `None`) on the calling
/// thread. Saliency is derived from the curvature estimate, so when saliency is needed the
/// curvature attribute comes with it at no extra cost.
pub fn analyze_geometry(
    positions: &[Vec3],
    indices: Option<&[u32]>,
    needs: GeometryNeeds,
    options: &AnalysisOptions,
) -> Result<GeometryAttributes, AnalysisError> {
    analyze_cancellable(positions, indices, needs, options, &AtomicBool::new(false))
}

fn analyze_cancellable(
    positions: &[Vec3],
    indices: Option<&[u32]>,
    needs: GeometryNeeds,
    options: &AnalysisOptions,
    cancel: &AtomicBool,
) -> Result<GeometryAttributes, AnalysisError> {
    if needs.is_empty() {
        return Ok(GeometryAttributes::default());
    }
    let check = || {
        if cancel.load(Ordering::Relaxed) {
            Err(AnalysisError::Cancelled)
        } else {
            Ok(())
        }
    };
    let generated;
    let indices = match indices {
        Some(indices) => indices,
        None => {
            let count =
                u32::try_from(positions.len()).map_err(|_| GeometryError::NotTriangles {
                    len: positions.len(),
                })?;
            generated = (0..count).collect::<Vec<u32>>();
            &generated
        }
    };
    let surface = SurfaceMesh::new(positions, indices)?;
    check()?;
    let curvature = surface.curvature(options.curvature_method);
    check()?;
    let normalized = normalize_curvature(&curvature.mean, options.curvature_normalization);
    let curvature_attribute = Some(surface.scatter(&normalized));
    let saliency_attribute = if needs.saliency {
        let saliency = mesh_saliency(&surface, &curvature.mean, &options.saliency)?;
        check()?;
        Some(surface.scatter(&saliency))
    } else {
        None
    };
    Ok(GeometryAttributes {
        curvature: curvature_attribute,
        saliency: saliency_attribute,
    })
}

/// Asks for a mesh to be analysed whatever styles draw it (the only way when
/// [`AnalysisSettings::automatic`] is off). Needs stay requested for the mesh's lifetime.
#[derive(Message, Clone, Copy, Debug, PartialEq)]
pub struct RequestMeshAnalysis {
    /// The mesh asset.
    pub mesh: AssetId<Mesh>,
    /// What to compute.
    pub needs: GeometryNeeds,
}

/// Sent once per mesh when its geometry is ready or has failed (and again after each
/// re-analysis).
#[derive(Message, Clone, Debug, PartialEq)]
pub enum MeshAnalysisMessage {
    /// The attributes the styles need are in the mesh.
    Ready {
        /// The mesh asset.
        mesh: AssetId<Mesh>,
        /// Attributes computed and inserted now (empty when everything was provided).
        computed: GeometryNeeds,
        /// Needed attributes the mesh already had (baked), so were not computed.
        provided: GeometryNeeds,
        /// Wall time of the analysis task (zero when nothing was computed).
        elapsed: Duration,
    },
    /// The mesh cannot be analysed; it renders with the material's fallbacks.
    Failed {
        /// The mesh asset.
        mesh: AssetId<Mesh>,
        /// Why.
        error: AnalysisError,
    },
}

impl MeshAnalysisMessage {
    /// The mesh the message is about.
    pub fn mesh(&self) -> AssetId<Mesh> {
        match self {
            MeshAnalysisMessage::Ready { mesh, .. } | MeshAnalysisMessage::Failed { mesh, .. } => {
                *mesh
            }
        }
    }
}

/// Counters of what the analysis did, for diagnostics and tests.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AnalysisStats {
    /// Analysis tasks spawned.
    pub tasks_started: u64,
    /// Tasks that computed curvature.
    pub curvature_computed: u64,
    /// Tasks that computed saliency.
    pub saliency_computed: u64,
    /// Ready messages sent after computing.
    pub ready: u64,
    /// Meshes found to carry every needed attribute already (nothing computed).
    pub provided: u64,
    /// Failure messages sent.
    pub failed: u64,
    /// Snapshots or tasks abandoned (mesh removed, modified, or no longer needed).
    pub cancelled: u64,
    /// Finished results dropped because the mesh no longer matched them.
    pub stale_discarded: u64,
}

/// Where a mesh is in its analysis.
#[derive(Clone, Debug, PartialEq)]
pub enum AnalysisStatus {
    /// Nothing needed, or the mesh asset is not loaded yet.
    Idle,
    /// Mesh data is being copied for a task.
    Snapshot,
    /// A task is computing.
    Running,
    /// Every needed attribute is in the mesh.
    Ready,
    /// The last attempt failed.
    Failed(AnalysisError),
}

/// Elements copied per step of a snapshot, between two checks of the time budget.
const SNAPSHOT_CHUNK: usize = 4 * 1024;

struct Snapshot {
    needs: GeometryNeeds,
    /// Kept in the mesh's own layout, so the main thread only does `memcpy`s into memory
    /// the preparation task already faulted in; the analysis task converts.
    positions: Vec<[f32; 3]>,
    positions_done: usize,
    indices: Option<Vec<u32>>,
    indices_done: usize,
}

/// Destination buffers of a snapshot, allocated and touched off the main thread: fresh
/// pages cost a fault and a zero-fill each, several times the copy itself.
type Buffers = (Vec<[f32; 3]>, Option<Vec<u32>>);

struct Preparing {
    needs: GeometryNeeds,
    task: BackgroundJob<Buffers>,
}

type TaskResult = (Result<GeometryAttributes, AnalysisError>, Duration);

struct RunningTask {
    needs: GeometryNeeds,
    generation: u64,
    vertex_count: usize,
    cancel: Arc<AtomicBool>,
    task: BackgroundJob<TaskResult>,
}

impl Drop for RunningTask {
    fn drop(&mut self) {
        // The flag stops the computation between phases; its result is then dropped.
        self.cancel.store(true, Ordering::Relaxed);
    }
}

#[derive(Default)]
enum Phase {
    #[default]
    Idle,
    Preparing(Preparing),
    Snapshot(Box<Snapshot>),
    Running(RunningTask),
}

impl Phase {
    fn is_busy(&self) -> bool {
        !matches!(self, Phase::Idle)
    }

    fn needs(&self) -> GeometryNeeds {
        match self {
            Phase::Idle => GeometryNeeds::NONE,
            Phase::Preparing(preparing) => preparing.needs,
            Phase::Snapshot(snapshot) => snapshot.needs,
            Phase::Running(task) => task.needs,
        }
    }
}

#[derive(Default)]
struct MeshEntry {
    /// Entities drawing the mesh whose style needs curvature / saliency.
    curvature_users: u32,
    saliency_users: u32,
    requested: GeometryNeeds,
    /// Attributes in the mesh that this plugin wrote.
    ours: GeometryNeeds,
    /// Whether `ours` still matches the mesh (no foreign modification since).
    fresh: bool,
    /// Modified events caused by this plugin and not yet seen.
    own_writes: u32,
    /// Bumped by every foreign modification.
    generation: u64,
    failed: Option<AnalysisError>,
    /// Whether readiness was announced for this generation and these needs.
    announced: GeometryNeeds,
    phase: Phase,
}

impl MeshEntry {
    fn user_needs(&self) -> GeometryNeeds {
        GeometryNeeds {
            curvature: self.curvature_users > 0,
            saliency: self.saliency_users > 0,
        }
    }

    fn required(&self, automatic: bool) -> GeometryNeeds {
        if automatic {
            self.user_needs().union(self.requested)
        } else {
            self.requested
        }
    }

    fn is_unused(&self) -> bool {
        self.user_needs().is_empty() && self.requested.is_empty()
    }
}

/// Tracks, per mesh asset, what the styles drawing it need and where its analysis is.
#[derive(Resource, Default)]
pub struct MeshAnalysisRegistry {
    entries: HashMap<AssetId<Mesh>, MeshEntry>,
    users: EntityHashMap<(AssetId<Mesh>, GeometryNeeds)>,
    /// Meshes to re-evaluate this frame.
    dirty: HashSet<AssetId<Mesh>>,
    /// Meshes with a snapshot or task in flight.
    busy: HashSet<AssetId<Mesh>>,
    pool: Option<((usize, bool), Arc<rayon::ThreadPool>)>,
}

impl MeshAnalysisRegistry {
    /// Records that `entity` draws `mesh` with a style needing `needs` (`None`: it no
    /// longer draws anything that needs geometry). Cheap when nothing changed.
    pub fn set_user(&mut self, entity: Entity, user: Option<(AssetId<Mesh>, GeometryNeeds)>) {
        let user = user.filter(|(_, needs)| !needs.is_empty());
        let previous = match user {
            Some(new) => self.users.insert(entity, new),
            None => self.users.remove(&entity),
        };
        if previous == user {
            return;
        }
        if let Some((mesh, needs)) = previous
            && let Some(entry) = self.entries.get_mut(&mesh)
        {
            entry.curvature_users -= u32::from(needs.curvature);
            entry.saliency_users -= u32::from(needs.saliency);
            self.dirty.insert(mesh);
        }
        if let Some((mesh, needs)) = user {
            let entry = self.entries.entry(mesh).or_default();
            entry.curvature_users += u32::from(needs.curvature);
            entry.saliency_users += u32::from(needs.saliency);
            self.dirty.insert(mesh);
        }
    }

    /// The mesh and needs registered for `entity`.
    pub fn user(&self, entity: Entity) -> Option<(AssetId<Mesh>, GeometryNeeds)> {
        self.users.get(&entity).copied()
    }

    /// Where `mesh`'s analysis is; `None` if no style or request ever involved it.
    pub fn status(&self, mesh: AssetId<Mesh>) -> Option<AnalysisStatus> {
        let entry = self.entries.get(&mesh)?;
        Some(match (&entry.phase, &entry.failed) {
            (Phase::Preparing(_) | Phase::Snapshot(_), _) => AnalysisStatus::Snapshot,
            (Phase::Running(_), _) => AnalysisStatus::Running,
            (Phase::Idle, Some(error)) => AnalysisStatus::Failed(error.clone()),
            (Phase::Idle, None) if !entry.announced.is_empty() => AnalysisStatus::Ready,
            (Phase::Idle, None) => AnalysisStatus::Idle,
        })
    }

    /// The union of what the styles drawing `mesh` need.
    pub fn needs(&self, mesh: AssetId<Mesh>) -> GeometryNeeds {
        self.entries
            .get(&mesh)
            .map_or(GeometryNeeds::NONE, MeshEntry::user_needs)
    }

    /// Number of meshes with a snapshot or task in flight.
    pub fn in_flight(&self) -> usize {
        self.busy.len()
    }

    /// The pool `settings` ask for; `None` for rayon's global pool. Created on first use
    /// (the plugin does that while building the app, so no frame pays for starting
    /// threads) and again when the settings change.
    pub(crate) fn thread_pool(
        &mut self,
        settings: &AnalysisSettings,
    ) -> Result<Option<Arc<rayon::ThreadPool>>, AnalysisError> {
        if settings.threads.is_none() && !settings.background_priority {
            return Ok(None);
        }
        let threads = settings.threads.unwrap_or_else(default_analysis_threads);
        let key = (threads.max(1), settings.background_priority);
        if let Some((current, pool)) = &self.pool
            && *current == key
        {
            return Ok(Some(pool.clone()));
        }
        let background = settings.background_priority;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(key.0)
            .thread_name(|i| format!("xtoon-analysis-{i}"))
            .start_handler(move |_| {
                if background {
                    crate::background::lower_thread_priority();
                }
            })
            .build()
            .map_err(|e| AnalysisError::ThreadPool(e.to_string()))?;
        let pool = Arc::new(pool);
        self.pool = Some((key, pool.clone()));
        Ok(Some(pool))
    }
}

/// One thread fewer than the cores (at least one): the app's main and render threads keep
/// a core, so on a 2-core machine a frame never waits for a time slice behind the analysis.
pub fn default_analysis_threads() -> usize {
    std::thread::available_parallelism()
        .map_or(1, std::num::NonZeroUsize::get)
        .saturating_sub(1)
        .max(1)
}

/// Cancels in-flight work; counts it.
fn cancel(entry: &mut MeshEntry, stats: &mut AnalysisStats) {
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
) {
    let registry = &mut *registry;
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
                            curvature_users: entry.curvature_users,
                            saliency_users: entry.saliency_users,
                            requested: entry.requested,
                            ..default()
                        },
                    );
                }
            }
        }
    }
    if settings.is_changed() && !settings.is_added() {
        // E.g. automatic analysis switched on: every known mesh may need work now.
        registry.dirty.extend(registry.entries.keys().copied());
    }
    for request in requests.read() {
        let entry = registry.entries.entry(request.mesh).or_default();
        entry.requested = entry.requested.union(request.needs);
        registry.dirty.insert(request.mesh);
    }

    if !registry.dirty.is_empty() {
        let dirty: Vec<AssetId<Mesh>> = registry.dirty.drain().collect();
        for id in dirty {
            evaluate(registry, id, &settings, &meshes, &mut messages, &mut stats);
        }
    }
    if !registry.busy.is_empty() {
        advance(registry, &settings, &mut meshes, &mut messages, &mut stats);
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
    let present = GeometryNeeds::present_in(mesh);
    let provided = present.difference(entry.ours);
    let trusted = if entry.fresh {
        provided.union(entry.ours.intersection(present))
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
    if !mesh.asset_usage.contains(RenderAssetUsages::MAIN_WORLD) {
        fail(
            id,
            entry,
            AnalysisError::MainWorldDataNotKept,
            messages,
            stats,
        );
        return;
    }
    if let Err(error) = check_mesh(mesh) {
        fail(id, entry, error, messages, stats);
        return;
    }
    let vertex_count = match mesh.try_attribute(Mesh::ATTRIBUTE_POSITION) {
        Ok(values) => values.len(),
        Err(_) => {
            fail(id, entry, AnalysisError::NoPositions, messages, stats);
            return;
        }
    };
    let index_count = match mesh.try_indices_option() {
        Ok(indices) => indices.map(Indices::len),
        Err(_) => {
            fail(
                id,
                entry,
                AnalysisError::MainWorldDataNotKept,
                messages,
                stats,
            );
            return;
        }
    };
    let pool = match registry.thread_pool(settings) {
        Ok(pool) => pool,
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
    // priority) so that it never competes with the app's threads for a core.
    let task = BackgroundJob::spawn_on(pool.as_deref(), allocate);
    entry.phase = Phase::Preparing(Preparing {
        needs: missing,
        task,
    });
    registry.busy.insert(id);
}

fn check_mesh(mesh: &Mesh) -> Result<(), AnalysisError> {
    let topology = mesh.primitive_topology();
    if topology != PrimitiveTopology::TriangleList {
        return Err(AnalysisError::Topology(topology));
    }
    match mesh.try_attribute(Mesh::ATTRIBUTE_POSITION) {
        Ok(VertexAttributeValues::Float32x3(_)) => Ok(()),
        Ok(_) => Err(AnalysisError::PositionFormat),
        Err(bevy::mesh::MeshAccessError::NotFound) => Err(AnalysisError::NoPositions),
        Err(bevy::mesh::MeshAccessError::ExtractedToRenderWorld) => {
            Err(AnalysisError::MainWorldDataNotKept)
        }
    }
}

/// Copies a chunk of every snapshot within the frame budget, spawns tasks for complete
/// snapshots and collects finished tasks.
fn advance(
    registry: &mut MeshAnalysisRegistry,
    settings: &AnalysisSettings,
    meshes: &mut Assets<Mesh>,
    messages: &mut MessageWriter<MeshAnalysisMessage>,
    stats: &mut AnalysisStats,
) {
    let started = Instant::now();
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
                        let pool = match registry.thread_pool(settings) {
                            Ok(pool) => pool,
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
                        entry.phase =
                            Phase::Running(spawn_task(*snapshot, entry.generation, settings, pool));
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
                        if needs.curvature || needs.saliency {
                            stats.curvature_computed += u64::from(attributes.curvature.is_some());
                            stats.saliency_computed += u64::from(attributes.saliency.is_some());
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
                    Err(AnalysisError::Cancelled) => {}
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
    attributes: GeometryAttributes,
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
    if let Some(curvature) = attributes.curvature {
        inserted.curvature = mesh
            .try_insert_attribute(ATTRIBUTE_CURVATURE, curvature)
            .is_ok();
    }
    if let Some(saliency) = attributes.saliency {
        inserted.saliency = mesh
            .try_insert_attribute(ATTRIBUTE_SALIENCY, saliency)
            .is_ok();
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
    entry.ours = entry.ours.union(inserted);
    entry.fresh = true;
    let provided = GeometryNeeds::present_in(mesh).difference(entry.ours);
    entry.announced = entry.announced.union(inserted).union(provided);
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
    pool: Option<Arc<rayon::ThreadPool>>,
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
        let result = analyze_cancellable(
            &positions,
            snapshot.indices.as_deref(),
            needs,
            &options,
            &flag,
        );
        (result, start.elapsed())
    };
    let task = BackgroundJob::spawn_on(pool.as_deref(), work);
    RunningTask {
        needs,
        generation,
        vertex_count,
        cancel,
        task,
    }
}
