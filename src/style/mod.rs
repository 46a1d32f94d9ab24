//! Style components: attach one to a mesh entity, or to any ancestor of mesh entities
//! (a glTF `WorldAssetRoot`), and the plugin gives those meshes an
//! [`XToonMaterial`] for the style and the geometry it needs.
//!
//! | Component              | Axes (x · y · z)                      | Tone volume preset            | Needs     |
//! |------------------------|---------------------------------------|-------------------------------|-----------|
//! | [`SaliencyHighlight`]  | n·l · reflection · saliency·(r·l)     | [`Preset::SaliencyHighlight`](crate::volume::Preset::SaliencyHighlight) | saliency  |
//! | [`CurvatureSilhouette`]| n·l · n·v · curvature·(n·v)           | [`Preset::CurvatureSilhouette`](crate::volume::Preset::CurvatureSilhouette)| curvature |
//! | [`ScreenTone`]         | screen x · screen y · tone level      | dots / lines / hatching       | —         |
//! | [`GradationTone`]      | screen x · screen y · tone level      | [`Preset::Gradation`](crate::volume::Preset::Gradation)         | —         |
//! | [`OutFocusing`]        | n·l · depth · (n·v)/D + D             | [`Preset::OutFocus`](crate::volume::Preset::OutFocus)          | —         |
//! | [`PlainToon`]          | n·l                                   | [`Preset::ToonRamp`](crate::volume::Preset::ToonRamp)          | —         |
//! | [`XToonDepth`]         | n·l · depth                           | [`Preset::XToonDepth`](crate::volume::Preset::XToonDepth)        | —         |
//! | [`XToonBacklight`]     | n·l · (n·v)^r                         | [`Preset::XToonBacklight`](crate::volume::Preset::XToonBacklight)    | —         |
//! | [`XToonHighlight`]     | n·l · (r·v)^s                         | [`Preset::XToonHighlight`](crate::volume::Preset::XToonHighlight)    | —         |
//! | [`GeometryDebugView`]  | n·l · — · curvature or saliency       | colour spectrum               | its quantity |
//!
//! Every style has a `base_color` and an optional `tone_volume`; `None` uses the preset,
//! which the plugin builds once (off the main thread) and shares.
//!
//! Rules:
//!
//! - A style tints each mesh's own `StandardMaterial` (e.g. from glTF) rather than
//!   replacing it: the mesh gets the style's material dressed in its own
//!   ([`XToonMaterial::with_standard_material`], shared per style and source material
//!   through [`AssetLookMaterials`]), unless [`XToonStyle::keeps_asset_look`] says no.
//! - Adding, changing or removing a style updates the material of every mesh entity it
//!   covers in the same frame's `PostUpdate`. Removing it restores a `StandardMaterial`
//!   the entity had before (e.g. from glTF).
//! - A mesh entity takes the style of the nearest entity, itself or an ancestor, that has
//!   one; meshes spawned later under a styled entity are styled as they appear.
//! - On one entity, the style with the highest [`XToonStyle::priority`] wins. Styles at
//!   [`VIEW_PRIORITY`] or above are views meant to sit on top of a style
//!   ([`GeometryDebugView`]); two ordinary styles on one entity are a mistake (a warning
//!   names them; the first in the table above wins).
//! - Styles that produce equal materials share one [`XToonMaterial`] asset.
//! - Only change detection and messages drive the systems: with nothing changed, a frame
//!   costs a change-tick check per styled entity (see `docs/plugin.md`).

//!
//! # Styles of your own
//!
//! Any component that implements [`XToonStyle`] becomes a style once registered with
//! [`XToonStyleAppExt::register_xtoon_style`]; the built-in ones are registered the same
//! way by [`XToonPlugin`](crate::XToonPlugin). Its [`XToonStyle::presets`] give it names in
//! [`StyleRegistry`], which the gallery and `xtoon render --style` list.
//!
//! ```
//! use bevy::prelude::*;
//! use bevy_xtoon::prelude::*;
//! use bevy_xtoon::material::{XToonMaterial, YAxis, ZAxis};
//! use bevy_xtoon::style::VolumeSource;
//!
//! /// Rim light only: n·l | n·v, nothing on the third axis.
//! #[derive(Component, Clone, Default)]
//! struct Rim {
//!     tone_volume: Option<Handle<Image>>,
//! }
//!
//! impl XToonStyle for Rim {
//!     fn name(&self) -> &'static str {
//!         "Rim"
//!     }
//!     fn needs(&self) -> GeometryNeeds {
//!         GeometryNeeds::NONE
//!     }
//!     fn volume_source(&self) -> VolumeSource {
//!         VolumeSource::Preset(Preset::XToonBacklight)
//!     }
//!     fn tone_volume(&self) -> Option<&Handle<Image>> {
//!         self.tone_volume.as_ref()
//!     }
//!     fn set_tone_volume(&mut self, volume: Option<Handle<Image>>) {
//!         self.tone_volume = volume;
//!     }
//!     fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
//!         XToonMaterial {
//!             y_axis: YAxis::NDotV,
//!             z_axis: ZAxis::Constant(0.0),
//!             ..XToonMaterial::new(tone_volume)
//!         }
//!     }
//! }
//!
//! let mut app = App::new();
//! app.add_plugins((MinimalPlugins, AssetPlugin::default(), bevy::mesh::MeshPlugin))
//!     .add_plugins(XToonPlugin::default())
//!     .register_xtoon_style::<Rim>();
//! ```

mod components;
mod materials;
mod registry;
mod resolve;
mod volumes;

use bevy::prelude::*;

use crate::analysis::GeometryNeeds;
use crate::material::XToonMaterial;

pub use components::{
    CurvatureSilhouette, DebugQuantity, DepthScale, GeometryDebugView, GradationTone, OutFocusing,
    PlainToon, SaliencyHighlight, ScreenTone, TonePattern, XToonBacklight, XToonDepth,
    XToonHighlight,
};
pub use materials::{AssetLookMaterials, MaterialKey, StyleMaterials};
pub(crate) use registry::register_builtin_styles;
pub use registry::{StylePreset, StyleRegistry, StyleSources, XToonStyleAppExt};
pub(crate) use resolve::{follow_standard_materials, sync_styles};
pub use volumes::{ToneVolumeLibrary, VolumeSource, spectrum};
pub(crate) use volumes::{finish_tone_volumes, tone_volumes_building};

/// [`XToonStyle::priority`] from which a style is a view that sits on top of another style
/// without a warning ([`GeometryDebugView`]).
pub const VIEW_PRIORITY: i32 = 100;

/// A style: a component that says which material its meshes get and which geometry that
/// material reads. Register it with [`XToonStyleAppExt::register_xtoon_style`].
pub trait XToonStyle: Component + Clone {
    /// Short name for messages and [`AppliedStyle::style`] (the type's name).
    fn name(&self) -> &'static str;
    /// Which style wins when an entity has several: the highest. Ties go to the style
    /// registered first.
    fn priority(&self) -> i32 {
        0
    }
    /// Geometry the style reads.
    fn needs(&self) -> GeometryNeeds;
    /// The default tone volume.
    fn volume_source(&self) -> VolumeSource;
    /// The tone volume set on the style, if any (overrides [`XToonStyle::volume_source`]).
    fn tone_volume(&self) -> Option<&Handle<Image>>;
    /// Sets (or clears) the style's own tone volume.
    fn set_tone_volume(&mut self, volume: Option<Handle<Image>>);
    /// The material for this style with `tone_volume`.
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial;
    /// Whether the style dresses each mesh's own `StandardMaterial`
    /// ([`XToonMaterial::with_standard_material`]; the default) or draws its material as
    /// it is, as [`GeometryDebugView`] does to show its quantity unmixed with the asset.
    fn keeps_asset_look(&self) -> bool {
        true
    }
    /// Named values of the style for tools (`xtoon render --style NAME`, the gallery), in
    /// kebab case. None by default.
    fn presets() -> Vec<(&'static str, Self)> {
        Vec::new()
    }
    /// A one-line statement of the style's axes for captions and labels, e.g.
    /// `"z = curvature × (n·v), eq. 5"` (the gallery prints it after the preset's name).
    /// None by default.
    fn equation(&self) -> Option<&'static str> {
        None
    }
}

/// What the plugin applied to a mesh entity. Read-only for applications.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct AppliedStyle {
    source: Entity,
    style: &'static str,
    material: Handle<XToonMaterial>,
    needs: GeometryNeeds,
}

impl AppliedStyle {
    /// The entity whose style component applies (this entity or an ancestor).
    pub fn source(&self) -> Entity {
        self.source
    }
    /// The style's name.
    pub fn style(&self) -> &'static str {
        self.style
    }
    /// The material given to the entity.
    pub fn material(&self) -> &Handle<XToonMaterial> {
        &self.material
    }
    /// The geometry the style needs.
    pub fn needs(&self) -> GeometryNeeds {
        self.needs
    }
}

/// The entity's `StandardMaterial` from before it was styled, restored when unstyled.
#[derive(Component, Clone, Debug)]
pub struct StashedStandardMaterial(pub Handle<StandardMaterial>);
