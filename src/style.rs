//! Style components: attach one to a mesh entity, or to any ancestor of mesh entities
//! (a glTF `WorldAssetRoot`, formerly `SceneRoot`), and the plugin gives those meshes an
//! [`XToonMaterial`] for the style and the geometry it needs.
//!
//! | Component              | Axes (x · y · z)                      | Tone volume preset            | Needs     |
//! |------------------------|---------------------------------------|-------------------------------|-----------|
//! | [`SaliencyHighlight`]  | n·l · reflection · saliency·(r·l)     | [`Preset::SaliencyHighlight`] | saliency  |
//! | [`CurvatureSilhouette`]| n·l · n·v · curvature·(n·v)           | [`Preset::CurvatureSilhouette`]| curvature |
//! | [`ScreenTone`]         | screen x · screen y · tone level      | dots / lines / hatching       | —         |
//! | [`GradationTone`]      | screen x · screen y · tone level      | [`Preset::Gradation`]         | —         |
//! | [`OutFocusing`]        | n·l · depth · (n·v)/D + D             | [`Preset::OutFocus`]          | —         |
//! | [`PlainToon`]          | n·l                                   | [`Preset::ToonRamp`]          | —         |
//! | [`XToonDepth`]         | n·l · depth                           | [`Preset::XToonDepth`]        | —         |
//! | [`XToonBacklight`]     | n·l · (n·v)^r                         | [`Preset::XToonBacklight`]    | —         |
//! | [`XToonHighlight`]     | n·l · (r·v)^s                         | [`Preset::XToonHighlight`]    | —         |
//! | [`GeometryDebugView`]  | n·l · — · curvature or saliency       | colour spectrum               | its quantity |
//!
//! Every style has a `base_color` and an optional `tone_volume`; `None` uses the preset,
//! which the plugin builds once (off the main thread) and shares.
//!
//! Rules:
//!
//! - Adding, changing or removing a style updates the material of every mesh entity it
//!   covers in the same frame's `PostUpdate`. Removing it restores a `StandardMaterial`
//!   the entity had before (e.g. from glTF).
//! - A mesh entity takes the style of the nearest entity, itself or an ancestor, that has
//!   one; meshes spawned later under a styled entity are styled as they appear.
//! - On one entity, [`GeometryDebugView`] wins over a style; two styles on one entity are a
//!   mistake (a warning names them; the first in the table above wins).
//! - Styles that produce equal materials share one [`XToonMaterial`] asset.
//! - Only change detection and messages drive the systems: with nothing changed, a frame
//!   costs a change-tick check per styled entity (see `docs/plugin.md`).

use crate::background::{BackgroundJob, JobPoll};
use bevy::ecs::entity::{EntityHashMap, EntityHashSet};
use bevy::ecs::system::SystemParam;
use bevy::platform::collections::HashMap;
use bevy::prelude::*;

use crate::analysis::{GeometryNeeds, MeshAnalysisRegistry};
use crate::material::{AxisRemap, DepthMapping, DepthRange, XToonMaterial, YAxis, ZAxis};
use crate::volume::{Preset, ToneVolume, VolumeFilter};

/// Where a style's default tone volume comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VolumeSource {
    /// One of the shipped presets.
    Preset(Preset),
    /// The debug colour spectrum along z (blue 0 → red 1), shaded by n·l along x or flat.
    Spectrum {
        /// Darken with n·l so the shape stays readable.
        shaded: bool,
    },
}

impl VolumeSource {
    /// Builds the volume.
    pub fn volume(self) -> ToneVolume {
        match self {
            VolumeSource::Preset(preset) => preset.volume(),
            VolumeSource::Spectrum { shaded } => spectrum_volume(shaded),
        }
    }
}

/// Blue → cyan → green → yellow → red, interpolated in sRGB.
pub fn spectrum(t: f32) -> Color {
    const STOPS: [[f32; 3]; 5] = [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 1.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let scaled = t * (STOPS.len() - 1) as f32;
    let i = (scaled.floor() as usize).min(STOPS.len() - 2);
    let f = scaled - i as f32;
    let [a, b] = [STOPS[i], STOPS[i + 1]];
    Color::srgb(
        a[0] + (b[0] - a[0]) * f,
        a[1] + (b[1] - a[1]) * f,
        a[2] + (b[2] - a[2]) * f,
    )
}

fn spectrum_volume(shaded: bool) -> ToneVolume {
    let width = if shaded { 16 } else { 1 };
    let built = ToneVolume::from_fn(width, 1, 64, |uvw| {
        let shade = if shaded { 0.3 + 0.7 * uvw.x } else { 1.0 };
        let colour = spectrum(uvw.z).to_linear().to_vec4();
        (colour.truncate() * shade).extend(1.0)
    });
    // A 16×1×64 extent is within every limit, so this cannot fail; a one-texel grey is
    // the harmless answer if it ever did.
    built
        .or_else(|_| ToneVolume::new(1, 1, 1, vec![[128, 128, 128, 255]]))
        .map(|v| v.with_filter(VolumeFilter::Linear))
        .unwrap_or_else(|_| Preset::ToonRamp.volume())
}

/// What a style component provides to the plugin.
pub trait XToonStyle: Send + Sync + 'static {
    /// Short name for messages.
    fn name(&self) -> &'static str;
    /// Geometry the style reads.
    fn needs(&self) -> GeometryNeeds;
    /// The default tone volume.
    fn volume_source(&self) -> VolumeSource;
    /// The tone volume set on the style, if any (overrides [`XToonStyle::volume_source`]).
    fn tone_volume(&self) -> Option<&Handle<Image>>;
    /// The material for this style with `tone_volume`.
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial;
}

fn gain(scale: f32) -> AxisRemap {
    AxisRemap {
        scale,
        ..AxisRemap::IDENTITY
    }
}

fn power(exponent: f32) -> AxisRemap {
    AxisRemap {
        exponent,
        ..AxisRemap::IDENTITY
    }
}

macro_rules! style_common {
    () => {
        fn tone_volume(&self) -> Option<&Handle<Image>> {
            self.tone_volume.as_ref()
        }
    };
}

/// Saliency highlight (eq. 4): n·l | reflection | saliency·(r·l). Highlights appear where
/// the surface is salient. Needs saliency.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct SaliencyHighlight {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::SaliencyHighlight`].
    pub tone_volume: Option<Handle<Image>>,
    /// Scales the z coordinate (saliency·(r·l)); above 1 widens the highlights.
    pub saliency_gain: f32,
    /// Floor under n·l.
    pub ambient: f32,
}

impl Default for SaliencyHighlight {
    fn default() -> Self {
        SaliencyHighlight {
            base_color: Color::WHITE,
            tone_volume: None,
            // Mesh saliency is skewed toward 0 (the median vertex is near 0.05); a gain of
            // 3 lets the top quarter of salient vertices open highlights.
            saliency_gain: 3.0,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for SaliencyHighlight {
    style_common!();
    fn name(&self) -> &'static str {
        "SaliencyHighlight"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::SALIENCY
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::SaliencyHighlight)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.base_color,
            z_remap: gain(self.saliency_gain),
            ambient: self.ambient,
            ..XToonMaterial::saliency_highlight(tone_volume)
        }
    }
}

/// Curvature silhouette (eq. 5): n·l | n·v | curvature·(n·v). Silhouettes thicken where
/// the surface bends. Needs curvature.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct CurvatureSilhouette {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::CurvatureSilhouette`].
    pub tone_volume: Option<Handle<Image>>,
    /// Scales the z coordinate (curvature·(n·v)).
    pub curvature_gain: f32,
    /// Floor under n·l.
    pub ambient: f32,
}

impl Default for CurvatureSilhouette {
    fn default() -> Self {
        CurvatureSilhouette {
            base_color: Color::WHITE,
            tone_volume: None,
            curvature_gain: 1.0,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for CurvatureSilhouette {
    style_common!();
    fn name(&self) -> &'static str {
        "CurvatureSilhouette"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::CURVATURE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::CurvatureSilhouette)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.base_color,
            z_remap: gain(self.curvature_gain),
            ambient: self.ambient,
            ..XToonMaterial::curvature_silhouette(tone_volume)
        }
    }
}

/// The screen-tone pattern of [`ScreenTone`].
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum TonePattern {
    /// Halftone dots ([`Preset::HalftoneDots`]).
    #[default]
    HalftoneDots,
    /// Parallel lines ([`Preset::ToneLines`]).
    Lines,
    /// Cross-hatching ([`Preset::CrossHatching`]).
    CrossHatching,
}

/// Screen tone (eq. 6): screen x | screen y | tone level from lighting.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct ScreenTone {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses the [`TonePattern`]'s preset.
    pub tone_volume: Option<Handle<Image>>,
    /// Pattern of the default volume.
    pub pattern: TonePattern,
    /// Size in pixels of one slice of the volume on screen (the presets hold a few dots,
    /// lines or hatches per 64-texel slice, so 64 draws them one texel per pixel).
    pub tile_px: f32,
    /// Floor under the tone level.
    pub ambient: f32,
}

impl Default for ScreenTone {
    fn default() -> Self {
        ScreenTone {
            base_color: Color::WHITE,
            tone_volume: None,
            pattern: TonePattern::default(),
            // The presets' slices are 64 × 64 texels holding a few dots, lines or hatches
            // each; one texel per pixel keeps the pattern crisp and readable.
            tile_px: 64.0,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for ScreenTone {
    style_common!();
    fn name(&self) -> &'static str {
        "ScreenTone"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(match self.pattern {
            TonePattern::HalftoneDots => Preset::HalftoneDots,
            TonePattern::Lines => Preset::ToneLines,
            TonePattern::CrossHatching => Preset::CrossHatching,
        })
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.base_color,
            ambient: self.ambient,
            ..XToonMaterial::screen_tone(tone_volume, self.tile_px)
        }
    }
}

/// Gradation tone: the screen-tone axes over gradient images instead of patterns.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct GradationTone {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::Gradation`].
    pub tone_volume: Option<Handle<Image>>,
    /// Screen extent in pixels that one gradient spans (top to bottom).
    pub extent_px: f32,
    /// Floor under the tone level.
    pub ambient: f32,
}

impl Default for GradationTone {
    fn default() -> Self {
        GradationTone {
            base_color: Color::WHITE,
            tone_volume: None,
            // One gradient spans the viewport whatever its resolution.
            extent_px: 0.0,
            // Lifts unlit parts to the preset's second tone level, a gradient that darkens
            // down the frame, instead of the solid dark first level.
            ambient: 0.2,
        }
    }
}

impl XToonStyle for GradationTone {
    style_common!();
    fn name(&self) -> &'static str {
        "GradationTone"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::Gradation)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.base_color,
            ambient: self.ambient,
            ..XToonMaterial::gradation_tone(tone_volume, self.extent_px)
        }
    }
}

/// Out-focusing (eq. 7): n·l | depth D | (n·v)/D + D, alpha-blended so silhouettes thin
/// out and blur with depth.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct OutFocusing {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::OutFocus`].
    pub tone_volume: Option<Handle<Image>>,
    /// View depth in focus (D = 0).
    pub near: f32,
    /// View depth of full blur (D = 1, the paper's Z_max).
    pub far: f32,
    /// Floor under n·l.
    pub ambient: f32,
}

impl Default for OutFocusing {
    fn default() -> Self {
        // Eq. 7's D is depth / far, and the preset reads y as the same D, so near is 0.
        // Far suits the showcase scale (objects about 2 units across, 3 units away): they
        // sit at D ≈ 0.4–0.55, where the band and the blur show.
        OutFocusing {
            base_color: Color::WHITE,
            tone_volume: None,
            near: 0.0,
            far: 6.5,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for OutFocusing {
    style_common!();
    fn name(&self) -> &'static str {
        "OutFocusing"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::OutFocus)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        let range = DepthRange {
            near: self.near,
            far: self.far,
        };
        XToonMaterial {
            base_color: self.base_color,
            ambient: self.ambient,
            ..XToonMaterial::out_focusing(tone_volume, range)
        }
    }
}

/// Plain toon shading: a 1D ramp over n·l (Harris 2000).
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct PlainToon {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::ToonRamp`].
    pub tone_volume: Option<Handle<Image>>,
    /// Floor under n·l.
    pub ambient: f32,
}

impl Default for PlainToon {
    fn default() -> Self {
        PlainToon {
            base_color: Color::WHITE,
            tone_volume: None,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for PlainToon {
    style_common!();
    fn name(&self) -> &'static str {
        "PlainToon"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::ToonRamp)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.base_color,
            ambient: self.ambient,
            // The ramp has one texel along y and z: keep them off the geometry attributes.
            z_axis: ZAxis::Constant(0.0),
            ..XToonMaterial::new(tone_volume)
        }
    }
}

/// How [`XToonDepth`] maps view depth to y.
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum DepthScale {
    /// X-Toon's level of abstraction, `log(z / near) / log(far / near)`.
    #[default]
    Logarithmic,
    /// `(z − near) / (far − near)`.
    Linear,
}

/// X-Toon depth (level of abstraction): n·l | depth. Far objects lose detail.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct XToonDepth {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::XToonDepth`].
    pub tone_volume: Option<Handle<Image>>,
    /// View depth of full detail (y = 0).
    pub near: f32,
    /// View depth of full abstraction (y = 1).
    pub far: f32,
    /// Depth mapping.
    pub scale: DepthScale,
    /// Floor under n·l.
    pub ambient: f32,
}

impl Default for XToonDepth {
    fn default() -> Self {
        // Showcase scale: an object 3 units away spans y ≈ 0.15–0.33, a row of objects
        // 4 to 12 units away the rest of the range.
        XToonDepth {
            base_color: Color::WHITE,
            tone_volume: None,
            near: 2.0,
            far: 12.0,
            scale: DepthScale::default(),
            ambient: 0.0,
        }
    }
}

impl XToonStyle for XToonDepth {
    style_common!();
    fn name(&self) -> &'static str {
        "XToonDepth"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::XToonDepth)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        let mapping = match self.scale {
            DepthScale::Logarithmic => DepthMapping::Logarithmic,
            DepthScale::Linear => DepthMapping::Linear,
        };
        XToonMaterial {
            base_color: self.base_color,
            ambient: self.ambient,
            y_axis: YAxis::Depth(mapping),
            z_axis: ZAxis::Constant(0.0),
            depth_range: DepthRange {
                near: self.near,
                far: self.far,
            },
            ..XToonMaterial::new(tone_volume)
        }
    }
}

/// X-Toon backlight: n·l | (n·v)^r. A lit rim shows at silhouettes on the shadow side.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct XToonBacklight {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::XToonBacklight`].
    pub tone_volume: Option<Handle<Image>>,
    /// The exponent r on n·v; above 1 widens the rim.
    pub exponent: f32,
    /// Floor under n·l.
    pub ambient: f32,
}

impl Default for XToonBacklight {
    fn default() -> Self {
        XToonBacklight {
            base_color: Color::WHITE,
            tone_volume: None,
            // y = (n·v)^1.5 puts the preset's rim (y < 0.4) at n·v < 0.54, a band about a
            // sixth of a rounded surface's radius wide.
            exponent: 1.5,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for XToonBacklight {
    style_common!();
    fn name(&self) -> &'static str {
        "XToonBacklight"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::XToonBacklight)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.base_color,
            ambient: self.ambient,
            y_axis: YAxis::NDotV,
            y_remap: power(self.exponent),
            z_axis: ZAxis::Constant(0.0),
            ..XToonMaterial::new(tone_volume)
        }
    }
}

/// X-Toon highlight: n·l | (r·v)^s. A highlight whose size the shininess s controls.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct XToonHighlight {
    /// Multiplied into the looked-up tone.
    pub base_color: Color,
    /// Tone volume; `None` uses [`Preset::XToonHighlight`].
    pub tone_volume: Option<Handle<Image>>,
    /// The exponent s on r·v; higher gives a smaller highlight.
    pub shininess: f32,
    /// Floor under n·l.
    pub ambient: f32,
}

impl Default for XToonHighlight {
    fn default() -> Self {
        XToonHighlight {
            base_color: Color::WHITE,
            tone_volume: None,
            // (r·v)^2.5 > 0.6, the preset's highlight edge, is r·v > 0.815: a clear spot
            // where the mirrored light is within 35° of the view.
            shininess: 2.5,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for XToonHighlight {
    style_common!();
    fn name(&self) -> &'static str {
        "XToonHighlight"
    }
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds::NONE
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Preset(Preset::XToonHighlight)
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            base_color: self.base_color,
            ambient: self.ambient,
            y_axis: YAxis::Highlight,
            y_remap: power(self.shininess),
            z_axis: ZAxis::Constant(0.0),
            ..XToonMaterial::new(tone_volume)
        }
    }
}

/// Which quantity [`GeometryDebugView`] shows.
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[reflect(Default, Debug, PartialEq, Clone)]
pub enum DebugQuantity {
    /// Normalised mean curvature (0.5 flat, above convex, below concave).
    #[default]
    Curvature,
    /// Mesh saliency.
    Saliency,
}

/// Shows curvature or saliency as a colour spectrum, blue (0) → red (1), as in the
/// paper's fig. 9. Wins over a style on the same entity.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug, PartialEq, Clone)]
pub struct GeometryDebugView {
    /// The quantity to show.
    pub quantity: DebugQuantity,
    /// Darken the colours with n·l so the shape stays readable.
    pub shaded: bool,
    /// Tone volume; `None` uses the built-in spectrum.
    pub tone_volume: Option<Handle<Image>>,
}

impl Default for GeometryDebugView {
    fn default() -> Self {
        GeometryDebugView {
            quantity: DebugQuantity::Curvature,
            shaded: true,
            tone_volume: None,
        }
    }
}

impl GeometryDebugView {
    /// A shaded view of `quantity`.
    pub fn new(quantity: DebugQuantity) -> Self {
        GeometryDebugView {
            quantity,
            ..default()
        }
    }
}

impl XToonStyle for GeometryDebugView {
    style_common!();
    fn name(&self) -> &'static str {
        "GeometryDebugView"
    }
    fn needs(&self) -> GeometryNeeds {
        match self.quantity {
            DebugQuantity::Curvature => GeometryNeeds::CURVATURE,
            DebugQuantity::Saliency => GeometryNeeds::SALIENCY,
        }
    }
    fn volume_source(&self) -> VolumeSource {
        VolumeSource::Spectrum {
            shaded: self.shaded,
        }
    }
    fn material(&self, tone_volume: Handle<Image>) -> XToonMaterial {
        XToonMaterial {
            y_axis: YAxis::NDotV,
            z_axis: match self.quantity {
                DebugQuantity::Curvature => ZAxis::Curvature,
                DebugQuantity::Saliency => ZAxis::Saliency,
            },
            ..XToonMaterial::new(tone_volume)
        }
    }
}

/// Every style component, debug view first (it wins on an entity that has both).
type StyleItem = AnyOf<(
    &'static GeometryDebugView,
    &'static SaliencyHighlight,
    &'static CurvatureSilhouette,
    &'static ScreenTone,
    &'static GradationTone,
    &'static OutFocusing,
    &'static PlainToon,
    &'static XToonDepth,
    &'static XToonBacklight,
    &'static XToonHighlight,
)>;

type StyleChanged = Or<(
    Changed<GeometryDebugView>,
    Changed<SaliencyHighlight>,
    Changed<CurvatureSilhouette>,
    Changed<ScreenTone>,
    Changed<GradationTone>,
    Changed<OutFocusing>,
    Changed<PlainToon>,
    Changed<XToonDepth>,
    Changed<XToonBacklight>,
    Changed<XToonHighlight>,
)>;

/// The styles present in `item`, in priority order.
#[allow(
    clippy::type_complexity,
    reason = "the item of `StyleItem`, one option per style"
)]
fn styles_of<'a>(
    item: (
        Option<&'a GeometryDebugView>,
        Option<&'a SaliencyHighlight>,
        Option<&'a CurvatureSilhouette>,
        Option<&'a ScreenTone>,
        Option<&'a GradationTone>,
        Option<&'a OutFocusing>,
        Option<&'a PlainToon>,
        Option<&'a XToonDepth>,
        Option<&'a XToonBacklight>,
        Option<&'a XToonHighlight>,
    ),
) -> Vec<&'a dyn XToonStyle> {
    let (debug, saliency, curvature, screen, gradation, focus, plain, depth, backlight, highlight) =
        item;
    let all: [Option<&'a dyn XToonStyle>; 10] = [
        debug.map(|s| s as &dyn XToonStyle),
        saliency.map(|s| s as &dyn XToonStyle),
        curvature.map(|s| s as &dyn XToonStyle),
        screen.map(|s| s as &dyn XToonStyle),
        gradation.map(|s| s as &dyn XToonStyle),
        focus.map(|s| s as &dyn XToonStyle),
        plain.map(|s| s as &dyn XToonStyle),
        depth.map(|s| s as &dyn XToonStyle),
        backlight.map(|s| s as &dyn XToonStyle),
        highlight.map(|s| s as &dyn XToonStyle),
    ];
    all.into_iter().flatten().collect()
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

/// Identifies everything that makes two [`XToonMaterial`]s render alike.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct MaterialKey {
    words: Vec<u32>,
    tone_volume: AssetId<Image>,
    base_color_texture: Option<AssetId<Image>>,
}

impl MaterialKey {
    /// The key of `material`: its uniform block bit for bit, alpha mode and textures.
    pub fn of(material: &XToonMaterial) -> MaterialKey {
        let u = material.uniform();
        let mut words = Vec::with_capacity(48);
        let floats = |values: &[f32], words: &mut Vec<u32>| {
            words.extend(values.iter().map(|v| v.to_bits()));
        };
        floats(&u.base_color.to_array(), &mut words);
        for axis in [u.x_axis, u.y_axis, u.z_axis] {
            floats(&axis.params.to_array(), &mut words);
            floats(&axis.range.to_array(), &mut words);
            words.push(axis.mode);
            floats(&[axis.scale, axis.bias, axis.exponent], &mut words);
        }
        floats(&u.depth_range.to_array(), &mut words);
        floats(
            &[
                u.screen_tile_px,
                u.alpha_cutoff,
                u.fallback_curvature,
                u.fallback_saliency,
                u.ambient,
            ],
            &mut words,
        );
        words.extend([u.light_combine, u.flags]);
        let (alpha, cutoff) = match material.alpha_mode {
            AlphaMode::Opaque => (0, 0.0),
            AlphaMode::Mask(cutoff) => (1, cutoff),
            AlphaMode::Blend => (2, 0.0),
            AlphaMode::Premultiplied => (3, 0.0),
            AlphaMode::AlphaToCoverage => (4, 0.0),
            AlphaMode::Add => (5, 0.0),
            AlphaMode::Multiply => (6, 0.0),
        };
        words.extend([alpha, f32::to_bits(cutoff)]);
        MaterialKey {
            words,
            tone_volume: material.tone_volume.id(),
            base_color_texture: material.base_color_texture.as_ref().map(Handle::id),
        }
    }
}

/// Materials made for styles, shared by every entity whose style produces the same
/// [`MaterialKey`]. Holds no strong handles: a material nobody uses is freed as usual.
#[derive(Resource, Default)]
pub struct StyleMaterials {
    by_key: HashMap<MaterialKey, AssetId<XToonMaterial>>,
    by_id: HashMap<AssetId<XToonMaterial>, MaterialKey>,
}

impl StyleMaterials {
    /// A handle to a material equal to `material`, adding it if there is none.
    pub fn get_or_add(
        &mut self,
        material: XToonMaterial,
        materials: &mut Assets<XToonMaterial>,
    ) -> Handle<XToonMaterial> {
        let key = MaterialKey::of(&material);
        if let Some(id) = self.by_key.get(&key)
            && let Some(handle) = materials.get_strong_handle(*id)
        {
            return handle;
        }
        let handle = materials.add(material);
        if let Some(old) = self.by_key.insert(key.clone(), handle.id()) {
            self.by_id.remove(&old);
        }
        self.by_id.insert(handle.id(), key);
        handle
    }

    /// Number of materials currently cached.
    pub fn len(&self) -> usize {
        self.by_key.len()
    }

    /// Whether no material is cached.
    pub fn is_empty(&self) -> bool {
        self.by_key.is_empty()
    }

    fn forget(&mut self, id: AssetId<XToonMaterial>) {
        if let Some(key) = self.by_id.remove(&id) {
            self.by_key.remove(&key);
        }
    }
}

/// Default tone volumes, built once each on the background worker thread and shared.
#[derive(Resource, Default)]
pub struct ToneVolumeLibrary {
    handles: HashMap<VolumeSource, Handle<Image>>,
    pending: Vec<(AssetId<Image>, BackgroundJob<Image>)>,
}

impl ToneVolumeLibrary {
    /// The image for `source`. The first call reserves the handle and starts building the
    /// volume off the main thread; it is inserted into `Assets<Image>` when ready.
    pub fn handle(&mut self, source: VolumeSource, images: &Assets<Image>) -> Handle<Image> {
        if let Some(handle) = self.handles.get(&source) {
            return handle.clone();
        }
        let handle = images.reserve_handle();
        // A few milliseconds of work, on the background worker so that it never holds up
        // the frame in which the first style using it is attached.
        let job = BackgroundJob::spawn(move || source.volume().to_image());
        self.pending.push((handle.id(), job));
        self.handles.insert(source, handle.clone());
        handle
    }

    /// Whether volumes are still being built.
    pub fn is_building(&self) -> bool {
        !self.pending.is_empty()
    }
}

pub(crate) fn finish_tone_volumes(
    mut library: ResMut<ToneVolumeLibrary>,
    mut images: ResMut<Assets<Image>>,
    mut materials: ResMut<Assets<XToonMaterial>>,
) {
    let mut finished = Vec::new();
    library.pending.retain(|(id, job)| {
        match job.poll() {
            JobPoll::Pending => return true,
            JobPoll::Done(image) => {
                if let Err(error) = images.insert(*id, image) {
                    warn!("bevy_xtoon: could not store a tone volume: {error}");
                }
            }
            JobPoll::Failed => {
                error!("bevy_xtoon: building a default tone volume failed; it stays empty");
            }
        }
        finished.push(*id);
        false
    });
    if finished.is_empty() {
        return;
    }
    // A material prepared before its volume existed was bound to Bevy's fallback texture;
    // touching it makes the renderer prepare it again with the real volume.
    let waiting: Vec<AssetId<XToonMaterial>> = materials
        .iter()
        .filter(|(_, m)| finished.contains(&m.tone_volume.id()))
        .map(|(id, _)| id)
        .collect();
    for id in waiting {
        materials.get_mut(id);
    }
}

pub(crate) fn tone_volumes_building(library: Res<ToneVolumeLibrary>) -> bool {
    library.is_building()
}

/// Removal readers, bundled to keep the system's parameter list short.
#[derive(SystemParam)]
pub(crate) struct StyleRemovals<'w, 's> {
    debug: RemovedComponents<'w, 's, GeometryDebugView>,
    saliency: RemovedComponents<'w, 's, SaliencyHighlight>,
    curvature: RemovedComponents<'w, 's, CurvatureSilhouette>,
    screen: RemovedComponents<'w, 's, ScreenTone>,
    gradation: RemovedComponents<'w, 's, GradationTone>,
    focus: RemovedComponents<'w, 's, OutFocusing>,
    plain: RemovedComponents<'w, 's, PlainToon>,
    depth: RemovedComponents<'w, 's, XToonDepth>,
    backlight: RemovedComponents<'w, 's, XToonBacklight>,
    highlight: RemovedComponents<'w, 's, XToonHighlight>,
    child_of: RemovedComponents<'w, 's, ChildOf>,
    mesh: RemovedComponents<'w, 's, Mesh3d>,
    applied: RemovedComponents<'w, 's, AppliedStyle>,
}

impl StyleRemovals<'_, '_> {
    /// Entities that lost a style or a parent (their subtrees need resolving again).
    fn roots(&mut self, into: &mut Vec<Entity>) {
        into.extend(self.debug.read());
        into.extend(self.saliency.read());
        into.extend(self.curvature.read());
        into.extend(self.screen.read());
        into.extend(self.gradation.read());
        into.extend(self.focus.read());
        into.extend(self.plain.read());
        into.extend(self.depth.read());
        into.extend(self.backlight.read());
        into.extend(self.highlight.read());
        into.extend(self.child_of.read());
    }

    /// Entities that lost their mesh or were despawned while styled.
    fn gone(&mut self, into: &mut Vec<Entity>) {
        into.extend(self.mesh.read());
        into.extend(self.applied.read());
    }
}

/// Assets and caches the style system writes.
#[derive(SystemParam)]
pub(crate) struct StyleAssets<'w, 's> {
    registry: ResMut<'w, MeshAnalysisRegistry>,
    library: ResMut<'w, ToneVolumeLibrary>,
    images: Res<'w, Assets<Image>>,
    cache: ResMut<'w, StyleMaterials>,
    materials: ResMut<'w, Assets<XToonMaterial>>,
    material_events: MessageReader<'w, 's, AssetEvent<XToonMaterial>>,
}

/// Mesh entities whose style may resolve differently: new meshes, moved entities, and
/// styled entities whose mesh changed (an unstyled entity's mesh does not matter).
type MeshOrParentChanged = Or<(
    Added<Mesh3d>,
    Changed<ChildOf>,
    (Changed<Mesh3d>, With<AppliedStyle>),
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
    changed_styles: Query<Entity, StyleChanged>,
    changed_meshes: Query<Entity, MeshOrParentChanged>,
    mut removals: StyleRemovals,
    styles: Query<StyleItem>,
    parents: Query<&ChildOf>,
    children: Query<&Children>,
    mesh_entities: Query<MeshEntityItem>,
    styled: Query<(), With<AppliedStyle>>,
    mut assets: StyleAssets,
) {
    for event in assets.material_events.read() {
        if let AssetEvent::Removed { id } | AssetEvent::Unused { id } = event {
            assets.cache.forget(*id);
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

    // Entities under one styled root share its material: build it once per run.
    let mut resolved: EntityHashMap<Option<(Handle<XToonMaterial>, GeometryNeeds, &'static str)>> =
        EntityHashMap::default();
    for target in targets {
        let Ok((mesh, applied, standard, current, stash)) = mesh_entities.get(target) else {
            continue;
        };
        let source = std::iter::once(target)
            .chain(parents.iter_ancestors(target))
            .find(|e| styles.contains(*e));
        let style = match source {
            Some(source) => resolved
                .entry(source)
                .or_insert_with(|| {
                    let item = styles.get(source).ok()?;
                    let found = styles_of(item);
                    let style = *found.first()?;
                    if found.len() > 1 && found[0].name() != "GeometryDebugView" {
                        let names: Vec<&str> = found.iter().map(|s| s.name()).collect();
                        warn!(
                            "bevy_xtoon: entity {source} has several styles {names:?}; using {}",
                            style.name()
                        );
                    }
                    let volume = style.tone_volume().cloned().unwrap_or_else(|| {
                        assets.library.handle(style.volume_source(), &assets.images)
                    });
                    let handle = assets
                        .cache
                        .get_or_add(style.material(volume), &mut assets.materials);
                    Some((handle, style.needs(), style.name()))
                })
                .clone()
                .map(|(handle, needs, name)| (source, handle, needs, name)),
            None => None,
        };
        let mut entity = commands.entity(target);
        match style {
            Some((source, handle, needs, name)) => {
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
