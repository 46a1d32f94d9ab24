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

/// One thread fewer than the cores (at least one): the app's main and render threads keep
/// a core, so on a 2-core machine a frame never waits for a time slice behind the analysis.
pub fn default_analysis_threads() -> usize {
    std::thread::available_parallelism()
        .map_or(1, std::num::NonZeroUsize::get)
        .saturating_sub(1)
        .max(1)
}
