//! The built-in style components, one per style of the paper and of X-Toon, and the
//! debug view.
//!
//! Each reflected type keeps `bevy_xtoon::style` as its type path: scenes name types by it,
//! and it must not depend on which file of the module defines the type.

use bevy::prelude::*;

use super::{VolumeSource, XToonStyle};
use crate::analysis::GeometryNeeds;
use crate::material::{AxisRemap, DepthMapping, DepthRange, XToonMaterial, YAxis, ZAxis};
use crate::volume::Preset;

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

/// The tone-volume accessors, the same for every built-in style, and its priority: on one
/// entity, higher wins (the order of the table in the module docs).
macro_rules! style_common {
    ($priority:expr) => {
        fn tone_volume(&self) -> Option<&Handle<Image>> {
            self.tone_volume.as_ref()
        }
        fn set_tone_volume(&mut self, volume: Option<Handle<Image>>) {
            self.tone_volume = volume;
        }
        fn priority(&self) -> i32 {
            $priority
        }
    };
}

/// Saliency highlight (eq. 4): n·l | reflection | saliency·(r·l). Highlights appear where
/// the surface is salient. Needs saliency.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[type_path = "bevy_xtoon::style"]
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
            // The shading normalization the plugin computes spreads saliency over [0, 1]
            // (the median vertex near 0.15–0.2, the top 1 % at 1). The preset opens
            // highlights from z = 0.1 to fully at 0.6, so a gain of 2 opens them from
            // saliency 0.05 to fully at 0.3: on the car, highlight pixels then lie on 5×
            // more salient surface than xtoon-highlight's (tests/saliency_highlight_car.rs).
            saliency_gain: 2.0,
            ambient: 0.0,
        }
    }
}

impl XToonStyle for SaliencyHighlight {
    style_common!(9);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("saliency-highlight", Self::default())]
    }
    fn name(&self) -> &'static str {
        "SaliencyHighlight"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("z = saliency × (r·l), eq. 4")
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(8);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("curvature-silhouette", Self::default())]
    }
    fn name(&self) -> &'static str {
        "CurvatureSilhouette"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("z = curvature × (n·v), eq. 5")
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
#[type_path = "bevy_xtoon::style"]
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(7);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![
            ("screen-tone", Self::default()),
            (
                "screen-tone-lines",
                ScreenTone {
                    pattern: TonePattern::Lines,
                    ..default()
                },
            ),
            (
                "screen-tone-hatching",
                ScreenTone {
                    pattern: TonePattern::CrossHatching,
                    ..default()
                },
            ),
        ]
    }
    fn name(&self) -> &'static str {
        "ScreenTone"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("x, y = screen position, z = tone level from n·l, eq. 6")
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(6);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("gradation", Self::default())]
    }
    fn name(&self) -> &'static str {
        "GradationTone"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("x, y = screen position over gradients, z = tone level from n·l")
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(5);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("out-focus", Self::default())]
    }
    fn name(&self) -> &'static str {
        "OutFocusing"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("y = depth D, z = (n·v)/D + D, alpha thins silhouettes with depth, eq. 7")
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(4);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("toon", Self::default())]
    }
    fn name(&self) -> &'static str {
        "PlainToon"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("x = n·l, a 1D ramp")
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
#[type_path = "bevy_xtoon::style"]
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(3);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("xtoon-depth", Self::default())]
    }
    fn name(&self) -> &'static str {
        "XToonDepth"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("x = n·l, y = depth (level of abstraction)")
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(2);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("xtoon-backlight", Self::default())]
    }
    fn name(&self) -> &'static str {
        "XToonBacklight"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("x = n·l, y = n·v (backlight)")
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(1);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![("xtoon-highlight", Self::default())]
    }
    fn name(&self) -> &'static str {
        "XToonHighlight"
    }
    fn equation(&self) -> Option<&'static str> {
        Some("x = n·l, y = (r·v)^s (highlight)")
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
#[type_path = "bevy_xtoon::style"]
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
#[type_path = "bevy_xtoon::style"]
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
    style_common!(super::VIEW_PRIORITY);
    fn presets() -> Vec<(&'static str, Self)> {
        vec![
            ("debug-curvature", Self::new(DebugQuantity::Curvature)),
            ("debug-saliency", Self::new(DebugQuantity::Saliency)),
        ]
    }
    fn name(&self) -> &'static str {
        "GeometryDebugView"
    }
    fn equation(&self) -> Option<&'static str> {
        Some(match self.quantity {
            DebugQuantity::Curvature => "z = curvature, blue 0 to red 1",
            DebugQuantity::Saliency => "z = saliency, blue 0 to red 1",
        })
    }
    fn keeps_asset_look(&self) -> bool {
        false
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
