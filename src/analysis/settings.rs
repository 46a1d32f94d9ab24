//! [`AnalysisSettings`]: how and where the analysis runs.

use std::time::Duration;

use bevy::prelude::*;

use super::AnalysisOptions;

/// Runtime settings of the analysis; a resource, so they can be changed while the app
/// runs (they apply to work started afterwards).
#[derive(Resource, Clone, Debug)]
pub struct AnalysisSettings {
    /// How geometry is computed.
    pub options: AnalysisOptions,
    /// Analyse meshes as soon as a style that needs geometry draws them. When off, only
    /// meshes named in a [`RequestMeshAnalysis`](super::RequestMeshAnalysis) message are analysed.
    pub automatic: bool,
    /// Main-thread time per frame spent copying mesh data for analysis tasks (all meshes
    /// together; at least one chunk of 4 096 elements per frame is always copied).
    pub snapshot_budget: Duration,
    /// Threads of the analysis's own pool; `None`: [`default_analysis_threads`], one
    /// fewer than the cores.
    pub threads: Option<usize>,
    /// Run the analysis on its own pool of threads at background priority (on Linux the
    /// `SCHED_IDLE` class, elsewhere the lowest thread priority: see
    /// [`AnalysisExecution::Threads`]), so that when cores are short the app's threads
    /// preempt it at once instead of waiting for a time slice. Off, with `threads` `None`,
    /// uses rayon's global pool.
    pub background_priority: bool,
    /// Where the analysis runs: its own threads, Bevy's async compute pool or the main
    /// thread. [`AnalysisExecution::Auto`] picks threads where they can be started and the
    /// main thread elsewhere (wasm32).
    pub execution: AnalysisExecution,
    /// [`AnalysisExecution::MainThread`] only: a frame starts another mesh's analysis only
    /// while the analysis system has spent less than this in it. One mesh's analysis is not
    /// divided, so a frame takes at most this plus one mesh's whole analysis; the first
    /// analysis of a frame always starts.
    pub main_thread_budget: Duration,
}

/// Where the analysis of a mesh (the weld, curvature and saliency; the snapshot copy is
/// always on the main thread, within [`AnalysisSettings::snapshot_budget`]) runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum AnalysisExecution {
    /// [`Threads`](Self::Threads) where threads can be started; on wasm32, or where the
    /// analysis pool cannot be created (a warning is logged),
    /// [`MainThread`](Self::MainThread).
    #[default]
    Auto,
    /// The analysis's own rayon pool ([`AnalysisSettings::threads`],
    /// [`AnalysisSettings::background_priority`]); a pool that cannot be created fails
    /// each analysis with [`AnalysisError::ThreadPool`](super::AnalysisError::ThreadPool).
    Threads,
    /// Tasks on Bevy's `AsyncComputeTaskPool` (normal priority; no threads of the
    /// plugin's own). Where that pool has no threads of its own (wasm32) or does not exist
    /// (no `TaskPoolPlugin`), [`MainThread`](Self::MainThread).
    AsyncCompute,
    /// Inside the analysis system, in the frame, whole meshes at a time within
    /// [`AnalysisSettings::main_thread_budget`]; no thread is started or woken by the
    /// plugin. (Natively the geometry crate's inner loops still use rayon's global pool;
    /// on wasm32 rayon runs them on the calling thread.)
    MainThread,
}

impl Default for AnalysisSettings {
    fn default() -> Self {
        AnalysisSettings {
            options: AnalysisOptions::default(),
            automatic: true,
            snapshot_budget: Duration::from_micros(100),
            threads: None,
            background_priority: true,
            execution: AnalysisExecution::Auto,
            main_thread_budget: Duration::from_millis(4),
        }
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
