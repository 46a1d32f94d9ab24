//! [`sync_styles`]: gives every mesh entity the material of the nearest styled entity,
//! itself or an ancestor, and tells the analysis what the style needs.

use bevy::ecs::entity::{EntityHashMap, EntityHashSet};
use bevy::ecs::system::SystemParam;
use bevy::prelude::*;

use super::{
    AppliedStyle, AssetLookMaterials, StashedStandardMaterial, StyleMaterials, StyleSources,
};
use crate::analysis::{GeometryNeeds, MeshAnalysisRegistry};
use crate::ink::InkLinePart;
use crate::material::XToonMaterial;

/// Removal readers, bundled to keep the system's parameter list short.
#[derive(SystemParam)]
pub(crate) struct StyleRemovals<'w, 's> {
    sources: RemovedComponents<'w, 's, StyleSources>,
    child_of: RemovedComponents<'w, 's, ChildOf>,
    mesh: RemovedComponents<'w, 's, Mesh3d>,
    applied: RemovedComponents<'w, 's, AppliedStyle>,
}

impl StyleRemovals<'_, '_> {
    /// Entities that lost their styles or a parent (their subtrees need resolving again).
    fn roots(&mut self, into: &mut Vec<Entity>) {
        into.extend(self.sources.read());
        into.extend(self.child_of.read());
    }

    /// Entities that lost their mesh or were despawned while styled.
    fn gone(&mut self, into: &mut Vec<Entity>) {
        into.extend(self.mesh.read());
        into.extend(self.applied.read());
    }
}

/// The analysis registry and the material caches, which the style system keeps current.
#[derive(SystemParam)]
pub(crate) struct StyleAssets<'w, 's> {
    registry: ResMut<'w, MeshAnalysisRegistry>,
    cache: ResMut<'w, StyleMaterials>,
    dressed: ResMut<'w, AssetLookMaterials>,
    materials: ResMut<'w, Assets<XToonMaterial>>,
    /// Absent in apps without `PbrPlugin`, where meshes have no material of their own.
    standard: Option<Res<'w, Assets<StandardMaterial>>>,
    material_events: MessageReader<'w, 's, AssetEvent<XToonMaterial>>,
}

/// Re-dresses the styled materials of every `StandardMaterial` that was loaded or changed,
/// so a styled mesh follows its own material. Runs only where `StandardMaterial` exists.
pub(crate) fn follow_standard_materials(
    mut events: MessageReader<AssetEvent<StandardMaterial>>,
    dressed: Res<AssetLookMaterials>,
    mut materials: ResMut<Assets<XToonMaterial>>,
    standard: Res<Assets<StandardMaterial>>,
) {
    for event in events.read() {
        if let AssetEvent::Added { id }
        | AssetEvent::Modified { id }
        | AssetEvent::LoadedWithDependencies { id } = event
        {
            dressed.refresh(*id, &mut materials, &standard);
        }
    }
}

/// Mesh entities whose style may resolve differently: new meshes, moved entities, and
/// styled entities whose mesh or own material changed (an unstyled entity's do not
/// matter).
type MeshOrParentChanged = Or<(
    Added<Mesh3d>,
    Changed<ChildOf>,
    (
        Or<(Changed<Mesh3d>, Changed<MeshMaterial3d<StandardMaterial>>)>,
        With<AppliedStyle>,
    ),
)>;

type MeshEntityItem = (
    &'static Mesh3d,
    Option<&'static AppliedStyle>,
    Option<&'static MeshMaterial3d<StandardMaterial>>,
    Option<&'static MeshMaterial3d<XToonMaterial>>,
    Option<&'static StashedStandardMaterial>,
);

/// Applies styles to mesh entities whenever a style, a mesh or the hierarchy changed.
#[allow(
    clippy::too_many_arguments,
    reason = "queries of one system; grouped where possible"
)]
pub(crate) fn sync_styles(
    mut commands: Commands,
    changed_styles: Query<Entity, Changed<StyleSources>>,
    changed_meshes: Query<Entity, (MeshOrParentChanged, Without<InkLinePart>)>,
    mut removals: StyleRemovals,
    styles: Query<&StyleSources>,
    parents: Query<&ChildOf>,
    children: Query<&Children>,
    mesh_entities: Query<MeshEntityItem, Without<InkLinePart>>,
    styled: Query<(), With<AppliedStyle>>,
    mut assets: StyleAssets,
) {
    for event in assets.material_events.read() {
        if let AssetEvent::Removed { id } | AssetEvent::Unused { id } = event {
            assets.cache.forget(*id);
            assets.dressed.forget(*id);
        }
    }

    let mut gone = Vec::new();
    removals.gone(&mut gone);
    for entity in gone {
        if !mesh_entities.contains(entity) {
            assets.registry.set_user(entity, None);
            if styled.contains(entity) {
                // Lost its mesh but still alive: drop what the plugin added.
                commands
                    .entity(entity)
                    .try_remove::<(AppliedStyle, MeshMaterial3d<XToonMaterial>)>();
            }
        }
    }

    let mut roots: Vec<Entity> = changed_styles.iter().collect();
    removals.roots(&mut roots);
    let mut targets: EntityHashSet = changed_meshes.iter().collect();
    if targets.is_empty() && roots.is_empty() {
        return;
    }
    for root in roots {
        if mesh_entities.contains(root) {
            targets.insert(root);
        }
        targets.extend(
            children
                .iter_descendants(root)
                .filter(|e| mesh_entities.contains(*e)),
        );
    }

    type Resolved = (
        Entity,
        Handle<XToonMaterial>,
        GeometryNeeds,
        &'static str,
        bool,
    );
    // Entities under one styled root share its winner: look it up once per run.
    let mut resolved: EntityHashMap<Option<Resolved>> = EntityHashMap::default();
    for target in targets {
        let Ok((mesh, applied, standard, current, stash)) = mesh_entities.get(target) else {
            continue;
        };
        let source = std::iter::once(target)
            .chain(parents.iter_ancestors(target))
            .find(|e| styles.get(*e).is_ok_and(|s| !s.is_empty()));
        let style = match source {
            Some(source) => resolved
                .entry(source)
                .or_insert_with(|| {
                    let sources = styles.get(source).ok()?;
                    let (name, handle, needs) = sources.winner()?;
                    Some((
                        source,
                        handle.clone(),
                        needs,
                        name,
                        sources.winner_keeps_asset_look(),
                    ))
                })
                .clone(),
            None => None,
        };
        let mut entity = commands.entity(target);
        match style {
            Some((source, style_material, needs, name, keeps_asset_look)) => {
                // The style tints the mesh's own material rather than replacing it.
                let own = standard
                    .map(|m| &m.0)
                    .or(stash.map(|s| &s.0))
                    .filter(|_| keeps_asset_look);
                let handle = match (own, assets.standard.as_deref()) {
                    (Some(own), Some(standard)) => assets.dressed.get_or_add(
                        &style_material,
                        own,
                        &mut assets.materials,
                        standard,
                    ),
                    _ => style_material,
                };
                let applied_now = AppliedStyle {
                    source,
                    style: name,
                    material: handle.clone(),
                    needs,
                };
                if current.map(|m| &m.0) != Some(&handle) {
                    entity.try_insert(MeshMaterial3d(handle));
                }
                if applied != Some(&applied_now) {
                    entity.try_insert(applied_now);
                }
                if let Some(standard) = standard {
                    entity
                        .try_insert(StashedStandardMaterial(standard.0.clone()))
                        .try_remove::<MeshMaterial3d<StandardMaterial>>();
                }
                assets.registry.set_user(target, Some((mesh.id(), needs)));
            }
            None => {
                if let Some(applied) = applied {
                    if current.map(|m| &m.0) == Some(&applied.material) {
                        entity.try_remove::<MeshMaterial3d<XToonMaterial>>();
                    }
                    entity.try_remove::<AppliedStyle>();
                    if let Some(stash) = stash {
                        entity
                            .try_insert(MeshMaterial3d(stash.0.clone()))
                            .try_remove::<StashedStandardMaterial>();
                    }
                }
                assets.registry.set_user(target, None);
            }
        }
    }
}
