//! Styles registered, not enumerated: [`StyleRegistry`] lists every style type and its
//! named presets, and one [`collect_style`] system per style type keeps the
//! [`StyleSources`] of styled entities up to date, which is all [`super::sync_styles`]
//! reads.

use std::any::TypeId;
use std::sync::Arc;

use bevy::ecs::system::{EntityCommands, SystemParam};
use bevy::prelude::*;
use bevy::reflect::GetTypeRegistration;

use super::components::{
    CurvatureSilhouette, GeometryDebugView, GradationTone, OutFocusing, PlainToon,
    SaliencyHighlight, ScreenTone, XToonBacklight, XToonDepth, XToonHighlight,
};
use super::{StyleMaterials, ToneVolumeLibrary, VIEW_PRIORITY, XToonStyle};
use crate::analysis::GeometryNeeds;
use crate::material::XToonMaterial;

type InsertPreset = dyn Fn(&mut EntityCommands, Option<Handle<Image>>) + Send + Sync;

/// A named value of a registered style ([`XToonStyle::presets`]).
#[derive(Clone)]
pub struct StylePreset {
    name: &'static str,
    style: &'static str,
    equation: Option<&'static str>,
    insert: Arc<InsertPreset>,
}

impl StylePreset {
    /// The preset's name (`xtoon render --style NAME`), e.g. `"saliency-highlight"`.
    pub fn name(&self) -> &'static str {
        self.name
    }
    /// The name of its style ([`XToonStyle::name`]).
    pub fn style(&self) -> &'static str {
        self.style
    }
    /// Its value's [`XToonStyle::equation`], e.g. `"z = curvature × (n·v), eq. 5"`.
    pub fn equation(&self) -> Option<&'static str> {
        self.equation
    }
    /// The gallery's label: the name in words and, when the style states one, its
    /// equation, e.g. `"curvature silhouette: z = curvature × (n·v), eq. 5"`.
    pub fn label(&self) -> String {
        let words = self.name.replace('-', " ");
        match self.equation {
            Some(equation) => format!("{words}: {equation}"),
            None => words,
        }
    }
    /// Inserts the style component with this preset's values, with `tone_volume` as its
    /// tone volume when given.
    pub fn insert(&self, entity: &mut EntityCommands, tone_volume: Option<Handle<Image>>) {
        (self.insert)(entity, tone_volume);
    }
}

impl std::fmt::Debug for StylePreset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StylePreset")
            .field("name", &self.name)
            .field("style", &self.style)
            .finish_non_exhaustive()
    }
}

struct RegisteredStyle {
    type_id: TypeId,
    remove: fn(&mut EntityCommands),
}

/// Every registered style type, in registration order, and their presets.
#[derive(Resource, Default)]
pub struct StyleRegistry {
    styles: Vec<RegisteredStyle>,
    presets: Vec<StylePreset>,
}

impl StyleRegistry {
    /// The built-in styles, as [`XToonPlugin`](crate::XToonPlugin) registers them: for
    /// tools that list styles without an app.
    pub fn builtin() -> StyleRegistry {
        let mut registry = StyleRegistry::default();
        visit_builtin_styles(&mut registry);
        registry
    }

    /// Adds `S` and its presets; false (and nothing changes) if it was registered already.
    pub fn register<S: XToonStyle>(&mut self) -> bool {
        let type_id = TypeId::of::<S>();
        if self.styles.iter().any(|s| s.type_id == type_id) {
            return false;
        }
        self.styles.push(RegisteredStyle {
            type_id,
            remove: |entity| {
                entity.remove::<S>();
            },
        });
        for (name, value) in S::presets() {
            let style = value.name();
            let equation = value.equation();
            self.presets.push(StylePreset {
                name,
                style,
                equation,
                insert: Arc::new(move |entity, tone_volume| {
                    let mut value = value.clone();
                    if tone_volume.is_some() {
                        value.set_tone_volume(tone_volume);
                    }
                    entity.insert(value);
                }),
            });
        }
        true
    }

    /// Every preset, in registration order.
    pub fn presets(&self) -> &[StylePreset] {
        &self.presets
    }

    /// The preset named `name`.
    pub fn preset(&self, name: &str) -> Option<&StylePreset> {
        self.presets.iter().find(|p| p.name == name)
    }

    /// The preset names, for help texts and command-line value lists.
    pub fn preset_names(&self) -> Vec<&'static str> {
        self.presets.iter().map(|p| p.name).collect()
    }

    /// Removes every registered style component from `entity`, so another can be inserted.
    pub fn remove_all(&self, entity: &mut EntityCommands) {
        for style in &self.styles {
            (style.remove)(entity);
        }
    }

    fn order(&self, type_id: TypeId) -> usize {
        self.styles
            .iter()
            .position(|s| s.type_id == type_id)
            .unwrap_or(usize::MAX)
    }
}

/// What one style component on the entity asks for.
#[derive(Clone, Debug, PartialEq)]
struct StyleEntry {
    type_id: TypeId,
    order: usize,
    name: &'static str,
    priority: i32,
    needs: GeometryNeeds,
    keeps_asset_look: bool,
    material: Handle<XToonMaterial>,
}

/// The styles on an entity, as their materials; required by every registered style, kept
/// by the plugin. Read-only for applications.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct StyleSources {
    /// Best first: highest priority, then registration order.
    entries: Vec<StyleEntry>,
}

impl StyleSources {
    /// The winning style's name, material and needs; `None` when the entity has no style.
    pub fn winner(&self) -> Option<(&'static str, &Handle<XToonMaterial>, GeometryNeeds)> {
        self.entries.first().map(|e| (e.name, &e.material, e.needs))
    }

    /// Whether the winning style dresses the meshes' own materials
    /// ([`XToonStyle::keeps_asset_look`]).
    pub fn winner_keeps_asset_look(&self) -> bool {
        self.entries.first().is_some_and(|e| e.keeps_asset_look)
    }

    /// Whether the entity has a style.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    fn set(&mut self, entry: StyleEntry) {
        self.entries.retain(|e| e.type_id != entry.type_id);
        self.entries.push(entry);
        self.entries
            .sort_by_key(|e| (std::cmp::Reverse(e.priority), e.order));
    }

    fn remove(&mut self, type_id: TypeId) {
        self.entries.retain(|e| e.type_id != type_id);
    }

    /// The ordinary styles (below [`VIEW_PRIORITY`]) when there are several.
    fn conflicting(&self) -> Vec<&'static str> {
        let ordinary: Vec<&'static str> = self
            .entries
            .iter()
            .filter(|e| e.priority < VIEW_PRIORITY)
            .map(|e| e.name)
            .collect();
        if ordinary.len() > 1 {
            ordinary
        } else {
            Vec::new()
        }
    }
}

/// Registering styles on an [`App`].
pub trait XToonStyleAppExt {
    /// Makes `S` a style: entities with it (and meshes under them) get its material. Add
    /// [`XToonPlugin`](crate::XToonPlugin) first. Registering twice does nothing.
    fn register_xtoon_style<S: XToonStyle>(&mut self) -> &mut Self;
}

impl XToonStyleAppExt for App {
    fn register_xtoon_style<S: XToonStyle>(&mut self) -> &mut Self {
        if !self.world().contains_resource::<StyleMaterials>() {
            error!(
                "bevy_xtoon: add XToonPlugin before registering the style {}; it is not registered",
                std::any::type_name::<S>()
            );
            return self;
        }
        let newly = self
            .world_mut()
            .get_resource_or_init::<StyleRegistry>()
            .register::<S>();
        if newly {
            // Fails only when `S` is already on an entity; the collector then inserts the
            // sources itself.
            let _ = self
                .world_mut()
                .try_register_required_components::<S, StyleSources>();
            self.add_systems(
                PostUpdate,
                collect_style::<S>
                    .in_set(crate::plugin::XToonSystems::Styles)
                    .before(super::sync_styles),
            );
        }
        self
    }
}

/// Something every built-in style type is shown to, in gallery order.
trait StyleVisitor {
    fn visit<S: XToonStyle + GetTypeRegistration>(&mut self);
}

impl StyleVisitor for StyleRegistry {
    fn visit<S: XToonStyle + GetTypeRegistration>(&mut self) {
        self.register::<S>();
    }
}

impl StyleVisitor for App {
    fn visit<S: XToonStyle + GetTypeRegistration>(&mut self) {
        self.register_type::<S>().register_xtoon_style::<S>();
    }
}

/// The one list of built-in styles, in the order the gallery shows them.
fn visit_builtin_styles(visitor: &mut impl StyleVisitor) {
    visitor.visit::<PlainToon>();
    visitor.visit::<XToonDepth>();
    visitor.visit::<XToonBacklight>();
    visitor.visit::<XToonHighlight>();
    visitor.visit::<SaliencyHighlight>();
    visitor.visit::<CurvatureSilhouette>();
    visitor.visit::<ScreenTone>();
    visitor.visit::<GradationTone>();
    visitor.visit::<OutFocusing>();
    visitor.visit::<GeometryDebugView>();
}

/// Registers every built-in style with `app` (and its reflection).
pub(crate) fn register_builtin_styles(app: &mut App) {
    visit_builtin_styles(app);
}

/// Resources a style needs to become a material.
#[derive(SystemParam)]
pub(crate) struct StyleMaterialAssets<'w> {
    registry: Res<'w, StyleRegistry>,
    scale: Res<'w, crate::plugin::XToonScaleFactor>,
    library: ResMut<'w, ToneVolumeLibrary>,
    images: Res<'w, Assets<Image>>,
    cache: ResMut<'w, StyleMaterials>,
    materials: ResMut<'w, Assets<XToonMaterial>>,
}

/// Keeps the [`StyleSources`] entry of style `S` up to date on every entity whose `S` was
/// added, changed or removed, and on every entity with `S` when the pixel scale
/// ([`XToonScaleFactor`](crate::plugin::XToonScaleFactor)) changed.
fn collect_style<S: XToonStyle>(
    mut commands: Commands,
    mut styles: Query<(Entity, Ref<S>, Option<&mut StyleSources>)>,
    mut removed: RemovedComponents<S>,
    mut sources: Query<&mut StyleSources, Without<S>>,
    mut assets: StyleMaterialAssets,
) {
    let type_id = TypeId::of::<S>();
    for entity in removed.read() {
        if let Ok(mut sources) = sources.get_mut(entity) {
            sources.remove(type_id);
        }
    }
    // A `Changed<S>` filter would visit every entity with `S` just the same.
    let rescale = assets.scale.is_changed();
    for (entity, style, sources) in &mut styles {
        if rescale || style.is_changed() {
            collect_one(
                &mut commands,
                entity,
                &*style,
                sources,
                &mut assets,
                type_id,
            );
        }
    }
}

/// Turns one entity's `S` into its material and records it in the entity's sources.
fn collect_one<S: XToonStyle>(
    commands: &mut Commands,
    entity: Entity,
    style: &S,
    sources: Option<Mut<StyleSources>>,
    assets: &mut StyleMaterialAssets,
    type_id: TypeId,
) {
    let volume = style
        .tone_volume()
        .cloned()
        .unwrap_or_else(|| assets.library.handle(style.volume_source(), &assets.images));
    let mut material = style.material(volume);
    // Styles give pixel sizes in logical pixels; the shader works in physical ones.
    material.screen_tile_px *= assets.scale.0;
    let material = assets.cache.get_or_add(material, &mut assets.materials);
    let entry = StyleEntry {
        type_id,
        order: assets.registry.order(type_id),
        name: style.name(),
        priority: style.priority(),
        needs: style.needs(),
        keeps_asset_look: style.keeps_asset_look(),
        material,
    };
    let Some(mut sources) = sources else {
        let mut sources = StyleSources::default();
        sources.set(entry);
        commands.entity(entity).try_insert(sources);
        return;
    };
    if sources.entries.contains(&entry) {
        return;
    }
    sources.set(entry);
    let conflicting = sources.conflicting();
    if !conflicting.is_empty() {
        let winner = sources.entries[0].name;
        warn!("bevy_xtoon: entity {entity} has several styles {conflicting:?}; using {winner}");
    }
}
