//! Ink lines: the outlines of a manga or cartoon frame, drawn around and inside meshes.
//!
//! Put [`InkLines`] on a mesh entity or on any ancestor of mesh entities (a glTF scene root),
//! styled or not, and every mesh under it gets:
//!
//! - **silhouettes**, outer (against the background and other objects) and inner (where a
//!   mesh passes in front of itself): a *hull*, the mesh drawn again with its front faces
//!   culled and its vertices pushed outwards on screen by the line width, along normals
//!   welded across seams and hard edges so the hull never tears;
//! - **creases and boundaries**: a screen-aligned quad along every edge where the surface
//!   folds by more than [`InkLines::crease_angle`], and every open edge.
//!
//! Widths are logical pixels (multiplied by [`XToonScaleFactor`]). With
//! [`InkLines::curvature_weight`], the width follows the analysed curvature (requested through
//! the same [`GeometryNeeds`] path as the styles', so it is computed only when lines ask for
//! it): thicker where the surface bends, thinner where it is flat.
//!
//! Rules:
//!
//! - The nearest entity, the mesh entity itself or an ancestor, with [`InkLines`] or
//!   [`NoInkLines`] decides; [`NoInkLines`] opts a subtree out.
//! - The lines are child entities of the mesh entity, marked [`InkLinePart`], so they move,
//!   skin, morph and hide with it. The style system and the analysis ignore them.
//! - Their meshes ([`meshes`]) are built once per source mesh asset (and crease settings) on
//!   the background worker, and rebuilt when the source mesh changes (its curvature arriving
//!   from the analysis, an edit).
//! - Meshes whose material blends (the [`OutFocusing`](crate::style::OutFocusing) styles, a
//!   transparent glTF material) get no lines: a hull behind a see-through surface would show
//!   through it. Their silhouettes fade as the style's alpha map says.
//! - Bad settings are clamped, with a warning naming the entity; see [`InkLines`].
//!
//! The technique and its cost are in `docs/lines.md`.

pub mod material;
pub mod meshes;

use bevy::camera::visibility::NoFrustumCulling;
use bevy::ecs::entity::{EntityHashMap, EntityHashSet};
use bevy::ecs::system::SystemParam;
use bevy::light::NotShadowCaster;
use bevy::mesh::morph::MeshMorphWeights;
use bevy::mesh::skinning::SkinnedMesh;
use bevy::platform::collections::HashMap;
use bevy::prelude::*;

use crate::analysis::{GeometryNeeds, MeshAnalysisRegistry};
use crate::background::{BackgroundJob, JobPoll};
use crate::geometry::FeatureEdgeOptions;
use crate::material::XToonMaterial;
use crate::plugin::XToonScaleFactor;
use material::{InkGeometry, InkLineMaterial};
use meshes::{InkMeshError, InkMeshes, InkSource, build_ink_meshes};

/// Ink lines for this entity's mesh and the meshes of its descendants.
///
/// Out-of-range values are clamped when the lines are made, with a warning naming the entity:
/// a negative or non-finite [`width`](Self::width) draws no lines; a colour with a NaN
/// channel becomes the default ink; a [`crease_angle`](Self::crease_angle) that is NaN or
/// below 1° becomes 1°, one of 180° or more means no creases; curvature scales are clamped
/// to `[0, 8]` (NaN: 1).
#[derive(Component, Clone, Copy, Debug, PartialEq, Reflect)]
#[reflect(Component, Default, Debug, Clone)]
pub struct InkLines {
    /// Line width in logical pixels.
    pub width: f32,
    /// Line colour.
    pub color: Color,
    /// Outer and inner silhouettes (the hull).
    pub silhouettes: bool,
    /// Edges whose two faces meet at more than this angle, in degrees, get a line; `None`:
    /// no creases.
    pub crease_angle: Option<f32>,
    /// Lines along open edges (where a surface ends), drawn with the creases; needs
    /// `crease_angle` set.
    pub boundaries: bool,
    /// Width from curvature; `None`: the same width everywhere.
    pub curvature_weight: Option<CurvatureWeight>,
}

impl Default for InkLines {
    /// Two-pixel near-black silhouettes, creases above 50° and boundaries, one width.
    fn default() -> Self {
        InkLines {
            width: 2.0,
            color: DEFAULT_INK,
            silhouettes: true,
            crease_angle: Some(50.0),
            boundaries: true,
            curvature_weight: None,
        }
    }
}

impl InkLines {
    /// The default lines with widths weighted by curvature ([`CurvatureWeight::default`]).
    pub fn curvature_weighted() -> Self {
        InkLines {
            curvature_weight: Some(CurvatureWeight::default()),
            ..default()
        }
    }

    /// With this width in logical pixels.
    pub fn with_width(self, width: f32) -> Self {
        InkLines { width, ..self }
    }

    /// With this colour.
    pub fn with_color(self, color: impl Into<Color>) -> Self {
        InkLines {
            color: color.into(),
            ..self
        }
    }

    /// The settings as drawn: clamped, each clamp described.
    fn sanitized(&self) -> (InkLines, Vec<String>) {
        let mut fixed = *self;
        let mut notes = Vec::new();
        if !(self.width.is_finite() && self.width >= 0.0) {
            notes.push(format!("width {} drawn as 0 (no lines)", self.width));
            fixed.width = 0.0;
        }
        let linear = self.color.to_linear();
        if linear.to_f32_array().iter().any(|c| c.is_nan()) {
            notes.push(format!("colour {:?} drawn as the default ink", self.color));
            fixed.color = DEFAULT_INK;
        }
        if let Some(angle) = self.crease_angle {
            if angle >= 180.0 {
                fixed.crease_angle = None;
            } else if angle.is_nan() || angle < MIN_CREASE_ANGLE {
                notes.push(format!(
                    "crease angle {angle}° drawn as {MIN_CREASE_ANGLE}°"
                ));
                fixed.crease_angle = Some(MIN_CREASE_ANGLE);
            }
        }
        if let Some(weight) = self.curvature_weight {
            let clamp = |scale: f32, name: &str, notes: &mut Vec<String>| {
                let clamped = if scale.is_nan() {
                    1.0
                } else {
                    scale.clamp(0.0, MAX_CURVATURE_SCALE)
                };
                if clamped != scale {
                    notes.push(format!("curvature {name} scale {scale} drawn as {clamped}"));
                }
                clamped
            };
            fixed.curvature_weight = Some(CurvatureWeight {
                flat: clamp(weight.flat, "flat", &mut notes),
                curved: clamp(weight.curved, "curved", &mut notes),
            });
        }
        (fixed, notes)
    }
}

/// Width scales from the analysed, signed-normalised curvature `c` (0.5 where flat): the
/// width is multiplied by `lerp(flat, curved, |2c − 1|)`, the way an inker presses harder on
/// tight turns. This is the curvature silhouette of Byun & Jung (eq. 5) carried over to lines.
#[derive(Clone, Copy, Debug, PartialEq, Reflect)]
#[reflect(Default, Debug, Clone)]
pub struct CurvatureWeight {
    /// Scale where the surface is flat.
    pub flat: f32,
    /// Scale where it bends most (the normalisation's high percentile of |curvature|).
    pub curved: f32,
}

impl Default for CurvatureWeight {
    /// Half the width on flat parts, twice it on the sharpest bends.
    fn default() -> Self {
        CurvatureWeight {
            flat: 0.5,
            curved: 2.0,
        }
    }
}

/// No ink lines on this entity's mesh or its descendants' (unless a nearer descendant has
/// [`InkLines`]).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Eq, Reflect)]
#[reflect(Component, Default, Debug, Clone)]
pub struct NoInkLines;

/// Marks an entity the plugin spawned to draw ink lines: a child of `owner`, the lined mesh
/// entity. Despawned with it, or when its lines go.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct InkLinePart {
    /// The mesh entity whose lines this draws.
    pub owner: Entity,
    /// Silhouette hull or feature edges.
    pub geometry: InkGeometry,
}

/// The default ink: near-black, slightly warm.
pub const DEFAULT_INK: Color = Color::srgb(0.06, 0.05, 0.05);
/// The smallest crease angle, in degrees: below it, every tessellated curve would be inked.
pub const MIN_CREASE_ANGLE: f32 = 1.0;
/// The largest curvature width scale.
pub const MAX_CURVATURE_SCALE: f32 = 8.0;

/// Which ink meshes an owner needs: one source mesh, and the feature edges asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct InkMeshKey {
    mesh: AssetId<Mesh>,
    /// Crease angle (degrees, as bits) and boundaries; `None`: no feature edges.
    edges: Option<(u32, bool)>,
    /// Whether the ink meshes carry the source's curvature (for curvature-weighted lines);
    /// without it, curvature arriving from the analysis leaves them as they are.
    curvature: bool,
}

impl InkMeshKey {
    fn edge_options(&self) -> Option<FeatureEdgeOptions> {
        self.edges.map(|(angle, boundaries)| FeatureEdgeOptions {
            crease_angle: f32::from_bits(angle).to_radians(),
            boundaries,
            ..FeatureEdgeOptions::default()
        })
    }
}

enum InkMeshState {
    /// Waiting for the source mesh to load.
    Waiting,
    Building(BackgroundJob<Result<InkMeshes, InkMeshError>>),
    Ready,
    Failed,
}

struct InkMeshEntry {
    state: InkMeshState,
    /// The source changed while a build ran: build again when it is done.
    stale: bool,
    hull: Option<Handle<Mesh>>,
    edges: Option<Handle<Mesh>>,
    /// Owners using the entry; it is dropped with the last.
    users: EntityHashSet,
    /// [`InkSource::fingerprint`] of the source the last build started from.
    built_from: Option<u64>,
}

impl InkMeshEntry {
    /// The built mesh that parts drawing `geometry` show.
    fn mesh(&self, geometry: InkGeometry) -> Option<&Handle<Mesh>> {
        match geometry {
            InkGeometry::SilhouetteHull => self.hull.as_ref(),
            InkGeometry::FeatureEdges => self.edges.as_ref(),
        }
    }
}

/// The ink meshes per source mesh and crease settings, and the line materials per setting.
#[derive(Resource, Default)]
pub struct InkLineAssets {
    meshes: HashMap<InkMeshKey, InkMeshEntry>,
    materials: HashMap<(InkMaterialKey, InkGeometry), Handle<InkLineMaterial>>,
    builds_started: u64,
}

impl InkLineAssets {
    /// How many source meshes (with their crease settings) have ink meshes or are building
    /// them.
    pub fn mesh_count(&self) -> usize {
        self.meshes.len()
    }

    /// How many ink-mesh builds have started since the app began (each builds one source
    /// mesh's hull and edges): for tests and profiling.
    pub fn builds_started(&self) -> u64 {
        self.builds_started
    }

    /// Whether any ink mesh is still waiting or being built.
    pub fn is_building(&self) -> bool {
        self.meshes.values().any(|e| {
            matches!(e.state, InkMeshState::Waiting | InkMeshState::Building(_)) || e.stale
        })
    }
}

/// The material-relevant part of sanitized [`InkLines`], as bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct InkMaterialKey {
    color: [u32; 3],
    width: u32,
    scales: [u32; 2],
}

impl InkMaterialKey {
    fn of(lines: &InkLines) -> Self {
        let color = lines.color.to_linear();
        let (flat, curved) = lines
            .curvature_weight
            .map_or((1.0, 1.0), |w| (w.flat, w.curved));
        InkMaterialKey {
            color: [color.red, color.green, color.blue].map(f32::to_bits),
            width: lines.width.to_bits(),
            scales: [flat.to_bits(), curved.to_bits()],
        }
    }

    fn material(&self, geometry: InkGeometry, scale_factor: f32) -> InkLineMaterial {
        let [r, g, b] = self.color.map(f32::from_bits);
        InkLineMaterial {
            color: LinearRgba::rgb(r, g, b),
            width_px: f32::from_bits(self.width) * scale_factor,
            flat_scale: f32::from_bits(self.scales[0]),
            curved_scale: f32::from_bits(self.scales[1]),
            geometry,
        }
    }
}

/// What the plugin keeps per lined mesh entity.
struct Owner {
    key: InkMeshKey,
    lines: InkLines,
    parts: Vec<(InkGeometry, Entity)>,
}

/// The lined mesh entities.
#[derive(Resource, Default)]
pub(crate) struct InkOwners(EntityHashMap<Owner>);

/// Mesh entities whose lines may resolve differently.
type OwnerChanged = Or<(
    Changed<Mesh3d>,
    Changed<ChildOf>,
    Changed<MeshMaterial3d<XToonMaterial>>,
    Changed<MeshMaterial3d<StandardMaterial>>,
)>;

/// Entities whose lines' settings changed (their subtrees resolve again).
type RootChanged = Or<(Changed<InkLines>, Added<NoInkLines>)>;

/// What parts copy from their owner to move with it.
type AnimationItem = (
    Option<&'static SkinnedMesh>,
    Option<&'static MeshMorphWeights>,
);

type AnimationChanged = Or<(Changed<SkinnedMesh>, Changed<MeshMorphWeights>)>;

/// A candidate owner: its mesh and animation.
type OwnerItem = (&'static Mesh3d, AnimationItem);

/// Removal readers of [`sync_ink_lines`].
#[derive(SystemParam)]
pub(crate) struct InkRemovals<'w, 's> {
    lines: RemovedComponents<'w, 's, InkLines>,
    opt_out: RemovedComponents<'w, 's, NoInkLines>,
    child_of: RemovedComponents<'w, 's, ChildOf>,
    mesh: RemovedComponents<'w, 's, Mesh3d>,
}

/// Material assets an owner's blending is read from.
#[derive(SystemParam)]
pub(crate) struct OwnerMaterials<'w, 's> {
    xtoon: Res<'w, Assets<XToonMaterial>>,
    standard: Option<Res<'w, Assets<StandardMaterial>>>,
    xtoon_of: Query<'w, 's, &'static MeshMaterial3d<XToonMaterial>>,
    standard_of: Query<'w, 's, &'static MeshMaterial3d<StandardMaterial>>,
}

impl OwnerMaterials<'_, '_> {
    /// Whether the entity's material blends with what is behind it.
    fn blends(&self, entity: Entity) -> bool {
        let mode = if let Ok(handle) = self.xtoon_of.get(entity) {
            self.xtoon.get(&handle.0).map(|m| m.alpha_mode)
        } else if let (Ok(handle), Some(standard)) =
            (self.standard_of.get(entity), self.standard.as_ref())
        {
            standard.get(&handle.0).map(|m| m.alpha_mode)
        } else {
            None
        };
        matches!(
            mode,
            Some(
                AlphaMode::Blend | AlphaMode::Premultiplied | AlphaMode::Add | AlphaMode::Multiply
            )
        )
    }
}

/// Gives every mesh entity under [`InkLines`] its line parts, removes them where lines went,
/// and keeps the ink meshes and materials they use. Runs after the styles (whose materials
/// say whether a mesh blends) and before the analysis (which curvature-weighted lines ask
/// for curvature).
#[allow(
    clippy::too_many_arguments,
    reason = "queries of one system; grouped where possible"
)]
pub(crate) fn sync_ink_lines(
    mut commands: Commands,
    changed_roots: Query<Entity, RootChanged>,
    changed_meshes: Query<Entity, (OwnerChanged, Without<InkLinePart>)>,
    mut removals: InkRemovals,
    any_lines: Query<(), With<InkLines>>,
    deciders: Query<(Option<&InkLines>, Has<NoInkLines>)>,
    parents: Query<&ChildOf>,
    children: Query<&Children>,
    mesh_entities: Query<OwnerItem, Without<InkLinePart>>,
    owner_materials: OwnerMaterials,
    mut owners: ResMut<InkOwners>,
    mut assets: ResMut<InkLineAssets>,
    mut line_materials: ResMut<Assets<InkLineMaterial>>,
    mut registry: ResMut<MeshAnalysisRegistry>,
    scale: Res<XToonScaleFactor>,
) {
    let assets = &mut *assets;
    if scale.is_changed() {
        for ((key, geometry), handle) in &assets.materials {
            // Handles the cache holds are live, so the insert cannot fail.
            let _ = line_materials.insert(handle.id(), key.material(*geometry, scale.0));
        }
    }

    // Without lines anywhere nothing can need parts: skip the scan of every mesh entity
    // (apps that never ink pay for this query only).
    if owners.0.is_empty() && any_lines.is_empty() {
        return;
    }
    let mut targets: EntityHashSet = changed_meshes.iter().collect();
    for gone in removals.mesh.read() {
        targets.insert(gone);
    }
    let mut roots: Vec<Entity> = changed_roots.iter().collect();
    roots.extend(removals.lines.read());
    roots.extend(removals.opt_out.read());
    roots.extend(removals.child_of.read());
    for root in roots {
        targets.insert(root);
        targets.extend(children.iter_descendants(root));
    }

    // One warning per entity with bad settings and run.
    let mut warned = EntityHashSet::default();
    let mut changed = false;
    for target in targets {
        let mesh = mesh_entities.get(target).ok();
        let wanted = mesh.and_then(|(mesh, ..)| {
            let decider = std::iter::once(target)
                .chain(parents.iter_ancestors(target))
                .find_map(|e| match deciders.get(e) {
                    Ok((Some(lines), _)) => Some(Some((e, *lines))),
                    Ok((None, true)) => Some(None),
                    _ => None,
                })
                .flatten();
            let (source, lines) = decider?;
            let (lines, notes) = lines.sanitized();
            if !notes.is_empty() && warned.insert(source) {
                warn!("bevy_xtoon: InkLines on {source}: {}", notes.join("; "));
            }
            let drawn = lines.width > 0.0 && (lines.silhouettes || lines.crease_angle.is_some());
            (drawn && !owner_materials.blends(target)).then_some((mesh.id(), lines))
        });
        let current = owners.0.get(&target);
        let unchanged = match (current, &wanted) {
            (Some(owner), Some((mesh, lines))) => owner.key.mesh == *mesh && owner.lines == *lines,
            (None, None) => true,
            _ => false,
        };
        if unchanged {
            continue;
        }
        changed = true;
        let old_key = owners.0.remove(&target).map(|owner| {
            for (_, part) in owner.parts {
                registry.set_user(part, None);
                if let Ok(mut part) = commands.get_entity(part) {
                    part.despawn();
                }
            }
            owner.key
        });
        let Some((mesh_id, lines)) = wanted else {
            if let Some(old_key) = old_key {
                release(&mut assets.meshes, old_key, target);
            }
            continue;
        };
        let key = InkMeshKey {
            mesh: mesh_id,
            edges: lines
                .crease_angle
                .map(|angle| (angle.to_bits(), lines.boundaries)),
            curvature: lines.curvature_weight.is_some(),
        };
        // A new colour or width keeps the built meshes: released only for another key.
        if let Some(old_key) = old_key.filter(|old| *old != key) {
            release(&mut assets.meshes, old_key, target);
        }
        let entry = assets.meshes.entry(key).or_insert_with(|| InkMeshEntry {
            state: InkMeshState::Waiting,
            stale: false,
            hull: None,
            edges: None,
            users: EntityHashSet::default(),
            built_from: None,
        });
        entry.users.insert(target);
        let material_key = InkMaterialKey::of(&lines);
        let (_, (skin, morph)) = mesh.expect("a wanted owner has a mesh");
        let mut parts = Vec::new();
        for (geometry, wanted) in [
            (InkGeometry::SilhouetteHull, lines.silhouettes),
            (InkGeometry::FeatureEdges, lines.crease_angle.is_some()),
        ] {
            if !wanted {
                continue;
            }
            let material = assets
                .materials
                .entry((material_key, geometry))
                .or_insert_with(|| line_materials.add(material_key.material(geometry, scale.0)))
                .clone();
            let mut part = commands.spawn((
                InkLinePart {
                    owner: target,
                    geometry,
                },
                MeshMaterial3d(material),
                Transform::default(),
                Visibility::Inherited,
                NotShadowCaster,
                // The hull reaches a line width beyond the mesh's bounds.
                NoFrustumCulling,
                ChildOf(target),
            ));
            if let Some(skin) = skin {
                part.insert(skin.clone());
            }
            if let Some(morph) = morph {
                part.insert(morph.clone());
            }
            if let Some(handle) = entry.mesh(geometry) {
                part.insert(Mesh3d(handle.clone()));
            }
            let part = part.id();
            if lines.curvature_weight.is_some() {
                registry.set_user(part, Some((mesh_id, GeometryNeeds::CURVATURE)));
            }
            parts.push((geometry, part));
        }
        owners.0.insert(target, Owner { key, lines, parts });
    }
    if changed {
        // Materials no owner uses any more go (their parts, if any are left, keep theirs), so
        // that animating a line colour does not pile up materials.
        let used: bevy::platform::collections::HashSet<InkMaterialKey> = owners
            .0
            .values()
            .map(|owner| InkMaterialKey::of(&owner.lines))
            .collect();
        assets.materials.retain(|(key, _), _| used.contains(key));
    }
}

/// Drops `owner` from the users of `key`'s ink meshes, and the meshes with their last user.
fn release(meshes: &mut HashMap<InkMeshKey, InkMeshEntry>, key: InkMeshKey, owner: Entity) {
    if let Some(entry) = meshes.get_mut(&key) {
        entry.users.remove(&owner);
        if entry.users.is_empty() {
            meshes.remove(&key);
        }
    }
}

/// Starts, polls and restarts the builds of ink meshes, and hands finished meshes to the
/// parts that wait for them.
pub(crate) fn build_ink_line_meshes(
    mut commands: Commands,
    mut events: MessageReader<AssetEvent<Mesh>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut assets: ResMut<InkLineAssets>,
    owners: Res<InkOwners>,
) {
    for event in events.read() {
        if let AssetEvent::Modified { id } | AssetEvent::LoadedWithDependencies { id } = event {
            for (key, entry) in assets.meshes.iter_mut() {
                if key.mesh == *id && !matches!(entry.state, InkMeshState::Waiting) {
                    entry.stale = true;
                }
            }
        }
    }
    let InkLineAssets {
        meshes: entries,
        builds_started,
        ..
    } = &mut *assets;
    for (key, entry) in entries.iter_mut() {
        if let InkMeshState::Building(job) = &entry.state {
            match job.poll() {
                JobPoll::Pending => continue,
                JobPoll::Done(Ok(built)) => {
                    store(&mut meshes, &mut entry.hull, Some(built.hull));
                    store(&mut meshes, &mut entry.edges, built.edges);
                    entry.state = InkMeshState::Ready;
                    for owner in &entry.users {
                        let Some(owner) = owners.0.get(owner) else {
                            continue;
                        };
                        for (geometry, part) in &owner.parts {
                            let Ok(mut part) = commands.get_entity(*part) else {
                                continue;
                            };
                            match entry.mesh(*geometry) {
                                Some(handle) => part.try_insert(Mesh3d(handle.clone())),
                                // A rebuild found no edges any more.
                                None => part.try_remove::<Mesh3d>(),
                            };
                        }
                    }
                }
                JobPoll::Done(Err(error)) => {
                    warn!("bevy_xtoon: no ink lines for mesh {:?}: {error}", key.mesh);
                    entry.state = InkMeshState::Failed;
                }
                JobPoll::Failed => {
                    warn!(
                        "bevy_xtoon: building the ink lines of mesh {:?} failed",
                        key.mesh
                    );
                    entry.state = InkMeshState::Failed;
                }
            }
        }
        let start = match entry.state {
            InkMeshState::Waiting => true,
            InkMeshState::Ready | InkMeshState::Failed => entry.stale,
            InkMeshState::Building(_) => false,
        };
        if !start {
            continue;
        }
        let Some(source) = meshes.get(key.mesh) else {
            continue;
        };
        entry.stale = false;
        let copied = InkSource::from_mesh(source).map(|source| match key.curvature {
            true => source,
            false => source.without_curvature(),
        });
        match copied {
            Ok(source) => {
                let fingerprint = source.fingerprint();
                let settled = matches!(entry.state, InkMeshState::Ready | InkMeshState::Failed);
                if settled && entry.built_from == Some(fingerprint) {
                    // Nothing the ink meshes read changed (e.g. saliency arrived).
                    continue;
                }
                entry.built_from = Some(fingerprint);
                *builds_started += 1;
                let edges = key.edge_options();
                entry.state = InkMeshState::Building(BackgroundJob::spawn(move || {
                    build_ink_meshes(&source, edges)
                }));
            }
            Err(error) => {
                warn!("bevy_xtoon: no ink lines for mesh {:?}: {error}", key.mesh);
                entry.state = InkMeshState::Failed;
            }
        }
    }
}

/// Puts `mesh` in `slot`'s asset (replacing it in place, so parts keep their handle), or
/// adds it.
fn store(meshes: &mut Assets<Mesh>, slot: &mut Option<Handle<Mesh>>, mesh: Option<Mesh>) {
    match (slot.as_ref(), mesh) {
        (Some(handle), Some(mesh)) => {
            // A handle the cache holds is live, so the insert cannot fail.
            let _ = meshes.insert(handle.id(), mesh);
        }
        (None, Some(mesh)) => *slot = Some(meshes.add(mesh)),
        (_, None) => *slot = None,
    }
}

/// Keeps the parts' skins and morph weights equal to their owners'.
pub(crate) fn follow_owner_animation(
    mut commands: Commands,
    owners: Res<InkOwners>,
    changed: Query<(Entity, AnimationItem), AnimationChanged>,
) {
    for (entity, (skin, morph)) in &changed {
        let Some(owner) = owners.0.get(&entity) else {
            continue;
        };
        for (_, part) in &owner.parts {
            let Ok(mut part) = commands.get_entity(*part) else {
                continue;
            };
            if let Some(skin) = skin {
                part.try_insert(skin.clone());
            }
            if let Some(morph) = morph {
                part.try_insert(morph.clone());
            }
        }
    }
}
