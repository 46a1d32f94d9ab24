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
//!    fewer than the cores, in Linux's `SCHED_IDLE` class by default, at the lowest thread
//!    priority elsewhere: [`AnalysisSettings::threads`],
//!    [`AnalysisSettings::background_priority`]): [`analyze_geometry`] welds the surface,
//!    estimates curvature and, only if a style needs it, saliency. Jobs are queued on the
//!    pool directly rather than through Bevy's async compute pool, whose normal-priority
//!    thread, once woken, held the main thread's core for milliseconds on a 2-core
//!    machine. Where threads are unavailable (wasm32) the task runs inside the analysis
//!    system instead, a whole mesh at a time within
//!    [`AnalysisSettings::main_thread_budget`]; [`AnalysisSettings::execution`] selects
//!    either (or Bevy's async compute pool) everywhere.
//! 3. **Insert** (main thread, O(1)): the result vectors are moved into the mesh, and a
//!    [`MeshAnalysisMessage`] goes out.
//!
//! Rules the registry follows:
//!
//! - Attributes already in a mesh that the plugin did not write (baked with
//!   `xtoon bake`, or set by the application) are trusted: nothing is computed for them.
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

mod registry;
mod scheduler;
mod settings;

use std::time::Duration;

use bevy::mesh::PrimitiveTopology;
use bevy::prelude::*;

pub use registry::MeshAnalysisRegistry;
pub(crate) use scheduler::{run_analysis, start_analysis_pool};
pub use settings::{AnalysisExecution, AnalysisSettings, default_analysis_threads};
pub use xtoon_geometry::{
    AnalysisOptions, AnalyzeError, GeometryAttributes, GeometryNeeds, analyze_geometry,
};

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
    /// The mesh was created without
    /// [`RenderAssetUsages::MAIN_WORLD`](bevy::asset::RenderAssetUsages::MAIN_WORLD), so its
    /// vertex data is not (or will not stay) readable on the CPU.
    #[error(
        "the mesh's RenderAssetUsages lack MAIN_WORLD, so its vertex data leaves the main world \
         and cannot be analyzed; create it with RenderAssetUsages::default() or bake the \
         attributes into the file (`xtoon bake`)"
    )]
    MainWorldDataNotKept,
    /// The geometry cannot be analysed (NaN positions, no triangles, bad indices, invalid
    /// saliency options), or the work was cancelled.
    #[error(transparent)]
    Analyze(#[from] AnalyzeError),
    /// The worker thread pool could not be created.
    #[error("could not start the analysis thread pool: {0}")]
    ThreadPool(String),
    /// The analysis panicked (a bug in bevy_xtoon: please report it with the mesh).
    #[error("the analysis panicked")]
    Panicked,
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
    /// Analyses run inside the frame ([`AnalysisExecution::MainThread`]), a subset of
    /// `tasks_started`.
    pub main_thread_runs: u64,
    /// Analyses run on Bevy's async compute pool ([`AnalysisExecution::AsyncCompute`]), a
    /// subset of `tasks_started`.
    pub async_compute_runs: u64,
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
