//! [`MeshAnalysisRegistry`]: per mesh asset, which entities' styles need which
//! quantities, and where the mesh's analysis is.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bevy::ecs::entity::EntityHashMap;
use bevy::platform::collections::{HashMap, HashSet};
use bevy::prelude::*;

use super::settings::default_analysis_threads;
use super::{AnalysisError, AnalysisSettings, AnalysisStatus, GeometryAttributes, GeometryNeeds};
use crate::background::BackgroundJob;
use crate::quantity::Quantity;

/// Elements copied per step of a snapshot, between two checks of the time budget.
pub(super) const SNAPSHOT_CHUNK: usize = 4 * 1024;

pub(super) struct Snapshot {
    pub(super) needs: GeometryNeeds,
    /// Kept in the mesh's own layout, so the main thread only does `memcpy`s into memory
    /// the preparation task already faulted in; the analysis task converts.
    pub(super) positions: Vec<[f32; 3]>,
    pub(super) positions_done: usize,
    pub(super) indices: Option<Vec<u32>>,
    pub(super) indices_done: usize,
}

/// Destination buffers of a snapshot, allocated and touched off the main thread: fresh
/// pages cost a fault and a zero-fill each, several times the copy itself.
pub(super) type Buffers = (Vec<[f32; 3]>, Option<Vec<u32>>);

pub(super) struct Preparing {
    pub(super) needs: GeometryNeeds,
    pub(super) task: BackgroundJob<Buffers>,
}

pub(super) type TaskResult = (Result<GeometryAttributes, AnalysisError>, Duration);

pub(super) struct RunningTask {
    pub(super) needs: GeometryNeeds,
    pub(super) generation: u64,
    pub(super) vertex_count: usize,
    pub(super) cancel: Arc<AtomicBool>,
    pub(super) task: BackgroundJob<TaskResult>,
}

impl Drop for RunningTask {
    fn drop(&mut self) {
        // The flag stops the computation between phases; its result is then dropped.
        self.cancel.store(true, Ordering::Relaxed);
    }
}

#[derive(Default)]
pub(super) enum Phase {
    #[default]
    Idle,
    Preparing(Preparing),
    Snapshot(Box<Snapshot>),
    Running(RunningTask),
}

impl Phase {
    pub(super) fn is_busy(&self) -> bool {
        !matches!(self, Phase::Idle)
    }

    pub(super) fn needs(&self) -> GeometryNeeds {
        match self {
            Phase::Idle => GeometryNeeds::NONE,
            Phase::Preparing(preparing) => preparing.needs,
            Phase::Snapshot(snapshot) => snapshot.needs,
            Phase::Running(task) => task.needs,
        }
    }
}

#[derive(Default)]
pub(super) struct MeshEntry {
    /// Per quantity, in [`Quantity::ALL`] order: entities drawing the mesh whose style
    /// needs it.
    pub(super) users: [u32; Quantity::ALL.len()],
    pub(super) requested: GeometryNeeds,
    /// Attributes in the mesh that this plugin wrote.
    pub(super) ours: GeometryNeeds,
    /// Whether `ours` still matches the mesh (no foreign modification since).
    pub(super) fresh: bool,
    /// Modified events caused by this plugin and not yet seen.
    pub(super) own_writes: u32,
    /// Bumped by every foreign modification.
    pub(super) generation: u64,
    pub(super) failed: Option<AnalysisError>,
    /// Whether readiness was announced for this generation and these needs.
    pub(super) announced: GeometryNeeds,
    pub(super) phase: Phase,
}

impl MeshEntry {
    fn user_needs(&self) -> GeometryNeeds {
        Quantity::ALL
            .into_iter()
            .filter(|q| self.users[*q as usize] > 0)
            .collect()
    }

    pub(super) fn required(&self, automatic: bool) -> GeometryNeeds {
        if automatic {
            self.user_needs() | self.requested
        } else {
            self.requested
        }
    }

    pub(super) fn is_unused(&self) -> bool {
        self.user_needs().is_empty() && self.requested.is_empty()
    }
}

/// Tracks, per mesh asset, what the styles drawing it need and where its analysis is.
#[derive(Resource, Default)]
pub struct MeshAnalysisRegistry {
    pub(super) entries: HashMap<AssetId<Mesh>, MeshEntry>,
    pub(super) users: EntityHashMap<(AssetId<Mesh>, GeometryNeeds)>,
    /// Meshes to re-evaluate this frame.
    pub(super) dirty: HashSet<AssetId<Mesh>>,
    /// Meshes with a snapshot or task in flight.
    pub(super) busy: HashSet<AssetId<Mesh>>,
    pub(super) pool: Option<((usize, bool), Arc<rayon::ThreadPool>)>,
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
            for quantity in needs.quantities() {
                entry.users[quantity as usize] -= 1;
            }
            self.dirty.insert(mesh);
        }
        if let Some((mesh, needs)) = user {
            let entry = self.entries.entry(mesh).or_default();
            for quantity in needs.quantities() {
                entry.users[quantity as usize] += 1;
            }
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
