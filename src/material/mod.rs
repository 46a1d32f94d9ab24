//! [`XToonMaterial`]: the 3D-texture toon material and its shader.
//!
//! Each fragment looks its colour up in a 3D *tone volume* at coordinates
//! computed from lighting, view and per-vertex geometry, following Byun & Jung
//! 2011 (which adds a third axis to X-Toon's 2D toon texture). What feeds each
//! axis is chosen per material with [`XAxis`], [`YAxis`] and [`ZAxis`]; each
//! axis is then shaped by an [`AxisRemap`]. The presets
//! ([`XToonMaterial::saliency_highlight`], [`XToonMaterial::curvature_silhouette`],
//! [`XToonMaterial::screen_tone`], [`XToonMaterial::gradation_tone`],
//! [`XToonMaterial::out_focusing`]) set the axes used by the paper's styles.
//!
//! Lighting, ambient, the no-light default, fallbacks for meshes without the
//! [`ATTRIBUTE_CURVATURE`] / [`ATTRIBUTE_SALIENCY`] vertex attributes and the
//! compatibility notes are described in `docs/material.md`.
//!
//! The same formulas exist on the CPU in [`cpu_mirror`], used by the tests to
//! predict rendered pixels.

pub mod cpu_mirror;

use bevy::{
    asset::{embedded_asset, io::embedded::EmbeddedAssetRegistry},
    math::{Affine2, Mat3, Vec2, Vec3, Vec4},
    mesh::{MeshVertexAttribute, MeshVertexBufferLayoutRef, UvChannel, VertexAttributeDescriptor},
    pbr::{MaterialPipeline, MaterialPipelineKey, MaterialPlugin, MeshPipelineKey},
    prelude::*,
    render::render_resource::{
        AsBindGroup, Face, RenderPipelineDescriptor, ShaderType, SpecializedMeshPipelineError,
    },
    shader::{ShaderDefVal, ShaderRef, load_shader_library},
};

use crate::quantity::{Quantity, vertex_attribute};

/// Per-vertex curvature in `[0, 1]` (`Float32`), read by [`ZAxis::CurvatureNDotV`]
/// and [`ZAxis::Curvature`].
pub const ATTRIBUTE_CURVATURE: MeshVertexAttribute = vertex_attribute(Quantity::Curvature);

/// Per-vertex mesh saliency in `[0, 1]` (`Float32`), read by
/// [`ZAxis::SaliencyHighlight`] and [`ZAxis::Saliency`].
pub const ATTRIBUTE_SALIENCY: MeshVertexAttribute = vertex_attribute(Quantity::Saliency);

/// Curvature used for meshes without [`ATTRIBUTE_CURVATURE`]: mid-range, so a
/// curvature axis shows its middle slice rather than an extreme.
pub const FALLBACK_CURVATURE: f32 = Quantity::Curvature.info().fallback;

/// Saliency used for meshes without [`ATTRIBUTE_SALIENCY`]: nothing is salient,
/// so saliency-driven highlights stay off.
pub const FALLBACK_SALIENCY: f32 = Quantity::Saliency.info().fallback;

const SHADER_PATH: &str = "embedded://bevy_xtoon/material/xtoon.wgsl";

/// Source of the import-free coordinate maths (`bevy_xtoon::functions`), for
/// validation without Bevy's shader libraries.
pub const XTOON_FUNCTIONS_WGSL: &str = include_str!("xtoon_functions.wgsl");
/// Source of the material shader itself (imports bevy_pbr modules).
pub const XTOON_MATERIAL_WGSL: &str = include_str!("xtoon.wgsl");

/// Uniform flag bits; mirror the `FLAG_*` constants in `xtoon.wgsl`.
mod flags {
    pub const BASE_COLOR_TEXTURE: u32 = 1;
    pub const ALPHA_ADD: u32 = 2;
    pub const FORCE_OPAQUE_ALPHA: u32 = 4;
    pub const NO_HEADLIGHT: u32 = 8;
    pub const EMISSIVE_TEXTURE: u32 = 16;
    pub const NORMAL_MAP: u32 = 32;
    pub const FLIP_NORMAL_MAP_Y: u32 = 64;
    pub const OCCLUSION_TEXTURE: u32 = 128;
    pub const UNLIT: u32 = 256;
    pub const FOG: u32 = 512;
    pub const SCENE_AMBIENT: u32 = 1024;
    pub const TONEMAP: u32 = 2048;
}

/// Bits of `uv_channels`: which textures read `UV_1`; mirror `TEXTURE_*` in `xtoon.wgsl`.
mod uv_bits {
    pub const BASE_COLOR: u32 = 0;
    pub const EMISSIVE: u32 = 1;
    pub const NORMAL_MAP: u32 = 2;
    pub const OCCLUSION: u32 = 3;
}

/// What feeds the volume's x axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum XAxis {
    /// Combined, shadowed n·l of the scene's lights (see `docs/material.md`).
    #[default]
    NDotL,
    /// Horizontal position inside a screen tile of
    /// [`XToonMaterial::screen_tile_px`] pixels (screen tone), or across the
    /// viewport when that is 0 (gradation tone).
    ScreenX,
}

/// How depth is turned into the y coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepthMapping {
    /// X-Toon's level of abstraction: `log(z / z_min) / log(z_max / z_min)`.
    #[default]
    Logarithmic,
    /// `(z - z_min) / (z_max - z_min)`.
    Linear,
}

/// What feeds the volume's y axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum YAxis {
    /// View-space depth between [`XToonMaterial::depth_range`]'s near (0) and
    /// far (1) ends.
    Depth(DepthMapping),
    /// n·v: 0 at silhouettes, 1 facing the camera.
    #[default]
    NDotV,
    /// The Phong term r·v, r being the light direction mirrored about the
    /// normal (highlights); 0 on the unlit side.
    Highlight,
    /// Vertical position inside a screen tile (screen tone).
    ScreenY,
}

/// Screen direction for [`ZAxis::Screen`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScreenAxis {
    /// Left (0) to right (1) edge of the viewport.
    X,
    /// Top (0) to bottom (1) edge of the viewport.
    Y,
}

/// What feeds the volume's z axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ZAxis {
    /// Eq. 5, curvature silhouette: curvature · (n·v).
    #[default]
    CurvatureNDotV,
    /// Eq. 4, saliency highlight: saliency · (r·v) with r the mirrored light
    /// direction (the same quantity as the paper's r·l with r the mirrored view).
    SaliencyHighlight,
    /// Eq. 6, screen tone and gradation: the tone level from lighting, i.e. the
    /// same combined n·l the x axis would use.
    ToneLevel,
    /// Eq. 7, out-focusing: (n·v)/D + D with D = depth / z_max, clamped to 1.
    OutFocus,
    /// `dot(world_position, direction)` mapped from `min..max` onto `0..1`.
    World {
        /// Direction to project the world position on (need not be unit length).
        direction: Vec3,
        /// Projection giving 0.
        min: f32,
        /// Projection giving 1.
        max: f32,
    },
    /// Position across the viewport.
    Screen(ScreenAxis),
    /// A fixed slice of the volume.
    Constant(f32),
    /// The raw curvature attribute.
    Curvature,
    /// The raw saliency attribute.
    Saliency,
}

/// How several lights are folded into the single n·l used for the lookup.
///
/// Every light's shadowed n·l is weighted by its luminance at the fragment
/// relative to the strongest light reaching it, so one light gives its plain
/// n·l and lights never add bands of their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LightCombine {
    /// The brightest weighted light wins.
    #[default]
    Max,
    /// Weighted lights add up, clamped to 1.
    Sum,
}

/// Shapes one axis: `clamp(scale · clamp(raw, 0, 1)^exponent + bias, 0, 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisRemap {
    /// Multiplies the shaped value.
    pub scale: f32,
    /// Added after scaling.
    pub bias: f32,
    /// Applied first; values below 1 widen the high end, above 1 the low end.
    pub exponent: f32,
}

impl Default for AxisRemap {
    fn default() -> Self {
        AxisRemap::IDENTITY
    }
}

impl AxisRemap {
    /// Leaves the axis value unchanged.
    pub const IDENTITY: AxisRemap = AxisRemap {
        scale: 1.0,
        bias: 0.0,
        exponent: 1.0,
    };
    /// Flips the axis: `1 - value`.
    pub const INVERTED: AxisRemap = AxisRemap {
        scale: -1.0,
        bias: 1.0,
        exponent: 1.0,
    };
}

/// Near and far view-space depths for [`YAxis::Depth`] and [`ZAxis::OutFocus`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthRange {
    /// z_min: depth mapped to 0.
    pub near: f32,
    /// z_max: depth mapped to 1, and the Z_max of eq. 7.
    pub far: f32,
}

impl Default for DepthRange {
    fn default() -> Self {
        DepthRange {
            near: 1.0,
            far: 50.0,
        }
    }
}

/// The 3D-texture toon material.
///
/// The tone volume must be a 3D image ([`TextureDimension::D3`](bevy::render::render_resource::TextureDimension))
/// in a filterable format (e.g. `Rgba8UnormSrgb`); its own sampler decides
/// between crisp bands (nearest) and smooth gradations (linear). Its alpha
/// channel becomes the fragment's alpha, which only shows with a blending
/// [`AlphaMode`].
#[derive(Asset, TypePath, AsBindGroup, Debug, Clone)]
#[uniform(0, XToonMaterialUniform)]
#[bind_group_data(XToonMaterialKey)]
pub struct XToonMaterial {
    /// The tone volume, indexed by (x, y, z) in `[0, 1]^3`.
    #[texture(1, dimension = "3d")]
    #[sampler(2)]
    pub tone_volume: Handle<Image>,
    /// Multiplied into the looked-up tone, with the texture and the vertex colours: the
    /// asset's albedo. A style's own `base_color` is multiplied in as a tint
    /// ([`XToonMaterial::with_standard_material`]).
    pub base_color: Color,
    /// Multiplied in as well (ignored for meshes without UVs).
    #[texture(3)]
    #[sampler(4)]
    pub base_color_texture: Option<Handle<Image>>,
    /// UV set of [`XToonMaterial::base_color_texture`].
    pub base_color_channel: UvChannel,
    /// Applied to the UVs of every texture, as `StandardMaterial::uv_transform`.
    pub uv_transform: Affine2,
    /// Added after the tone look-up, so it shows on the unlit side too (linear RGB; alpha
    /// is StandardMaterial's `emissive_exposure_weight`).
    pub emissive: LinearRgba,
    /// Multiplies [`XToonMaterial::emissive`].
    #[texture(5)]
    #[sampler(6)]
    pub emissive_texture: Option<Handle<Image>>,
    /// UV set of [`XToonMaterial::emissive_texture`].
    pub emissive_channel: UvChannel,
    /// Tangent-space normal map perturbing the normal behind n·l, n·v and the reflection:
    /// with the mesh's tangents (mikktspace, as StandardMaterial) or, without them, a
    /// frame from screen-space derivatives.
    #[texture(7)]
    #[sampler(8)]
    pub normal_map_texture: Option<Handle<Image>>,
    /// UV set of [`XToonMaterial::normal_map_texture`].
    pub normal_map_channel: UvChannel,
    /// Flips the normal map's green channel (maps authored for DirectX).
    pub flip_normal_map_y: bool,
    /// Ambient occlusion in the red channel, darkening n·l and the scene's ambient light.
    #[texture(9)]
    #[sampler(10)]
    pub occlusion_texture: Option<Handle<Image>>,
    /// UV set of [`XToonMaterial::occlusion_texture`].
    pub occlusion_channel: UvChannel,
    /// Faces not drawn; `None` draws both (back faces are lit as seen from the viewer).
    pub cull_mode: Option<Face>,
    /// Skips lighting and the tone volume: the asset's colour plus emissive, as an unlit
    /// StandardMaterial.
    pub unlit: bool,
    /// Whether the camera's `DistanceFog` fogs the material.
    pub fog_enabled: bool,
    /// Adds the scene's ambient light (the camera's `AmbientLight`, else
    /// `GlobalAmbientLight`) as StandardMaterial does: `base × colour × brightness ×
    /// exposure`. Off keeps the painted tones exact.
    pub scene_ambient: bool,
    /// Runs the camera's tonemapper on the result (off by default: the tone volume holds
    /// finished colours, which tonemapping would grey). Applies to LDR cameras, which
    /// tonemap in the shader; HDR cameras tonemap after it, see `docs/material.md`.
    pub tonemap: bool,
    /// How alpha is used; out-focusing needs [`AlphaMode::Blend`].
    pub alpha_mode: AlphaMode,
    /// With [`AlphaMode::Blend`], still write depth (on by default). Out-focusing fades
    /// only silhouettes, so the mesh must hide its own far parts: without depth writes
    /// (Bevy's usual transparent pass) triangles are drawn in index order and a far part
    /// listed later is painted over a near one. The cost: where the mesh is see-through,
    /// parts of it drawn later behind that spot are not seen through it. Turn it off for
    /// glass-like materials whose whole surface is translucent. Other alpha modes ignore it.
    pub blend_depth_write: bool,
    /// Source of the x coordinate.
    pub x_axis: XAxis,
    /// Source of the y coordinate.
    pub y_axis: YAxis,
    /// Source of the z coordinate.
    pub z_axis: ZAxis,
    /// Shaping of the x coordinate.
    pub x_remap: AxisRemap,
    /// Shaping of the y coordinate.
    pub y_remap: AxisRemap,
    /// Shaping of the z coordinate.
    pub z_remap: AxisRemap,
    /// Depths used by [`YAxis::Depth`] and [`ZAxis::OutFocus`].
    pub depth_range: DepthRange,
    /// Screen-tone tile size in physical pixels, for [`XAxis::ScreenX`] /
    /// [`YAxis::ScreenY`]; 0 (or less) spans the whole viewport instead of repeating
    /// (gradation tone). Styles give it in logical pixels: the plugin multiplies it by
    /// [`XToonScaleFactor`](crate::plugin::XToonScaleFactor) when it makes a style's
    /// material.
    pub screen_tile_px: f32,
    /// How several lights are combined.
    pub light_combine: LightCombine,
    /// Artistic floor under n·l: `ambient + (1 - ambient) · n·l`, applied before the
    /// look-up (the scene's `AmbientLight` is [`XToonMaterial::scene_ambient`]).
    pub ambient: f32,
    /// When no light reaches a fragment's cluster (no directional light and
    /// no point or spot light in range), light it from the camera. Off gives
    /// n·l = 0 there instead.
    pub headlight: bool,
}

impl XToonMaterial {
    /// A material with the X-Toon defaults: x = n·l, y = n·v, z = curvature·(n·v).
    pub fn new(tone_volume: Handle<Image>) -> Self {
        XToonMaterial {
            tone_volume,
            base_color: Color::WHITE,
            base_color_texture: None,
            base_color_channel: UvChannel::Uv0,
            uv_transform: Affine2::IDENTITY,
            emissive: LinearRgba::BLACK,
            emissive_texture: None,
            emissive_channel: UvChannel::Uv0,
            normal_map_texture: None,
            normal_map_channel: UvChannel::Uv0,
            flip_normal_map_y: false,
            occlusion_texture: None,
            occlusion_channel: UvChannel::Uv0,
            cull_mode: Some(Face::Back),
            unlit: false,
            fog_enabled: true,
            scene_ambient: true,
            tonemap: false,
            alpha_mode: AlphaMode::Opaque,
            blend_depth_write: true,
            x_axis: XAxis::NDotL,
            y_axis: YAxis::NDotV,
            z_axis: ZAxis::CurvatureNDotV,
            x_remap: AxisRemap::IDENTITY,
            y_remap: AxisRemap::IDENTITY,
            z_remap: AxisRemap::IDENTITY,
            depth_range: DepthRange::default(),
            screen_tile_px: 8.0,
            light_combine: LightCombine::Max,
            ambient: 0.0,
            headlight: true,
        }
    }

    /// Saliency highlight: n·l | reflection | saliency·(r·l) (eq. 4).
    pub fn saliency_highlight(tone_volume: Handle<Image>) -> Self {
        XToonMaterial {
            y_axis: YAxis::Highlight,
            z_axis: ZAxis::SaliencyHighlight,
            ..XToonMaterial::new(tone_volume)
        }
    }

    /// Curvature silhouette: n·l | n·v | curvature·(n·v) (eq. 5).
    pub fn curvature_silhouette(tone_volume: Handle<Image>) -> Self {
        XToonMaterial::new(tone_volume)
    }

    /// Screen tone: screen x | screen y | tone level (eq. 6), tiles of `tile_px` pixels.
    /// Printed tones ignore the scene's ambient light (`scene_ambient: false`), which
    /// would grey the ink.
    pub fn screen_tone(tone_volume: Handle<Image>, tile_px: f32) -> Self {
        XToonMaterial {
            x_axis: XAxis::ScreenX,
            y_axis: YAxis::ScreenY,
            z_axis: ZAxis::ToneLevel,
            screen_tile_px: tile_px,
            scene_ambient: false,
            ..XToonMaterial::new(tone_volume)
        }
    }

    /// Gradation tone: the screen-tone axes over a volume of gradient images.
    /// The gradient repeats every `extent_px` pixels; 0 spans the whole viewport.
    pub fn gradation_tone(tone_volume: Handle<Image>, extent_px: f32) -> Self {
        XToonMaterial::screen_tone(tone_volume, extent_px)
    }

    /// Out-focusing: n·l | depth | (n·v)/D + D (eq. 7), alpha-blended.
    pub fn out_focusing(tone_volume: Handle<Image>, depth_range: DepthRange) -> Self {
        XToonMaterial {
            y_axis: YAxis::Depth(DepthMapping::Linear),
            z_axis: ZAxis::OutFocus,
            depth_range,
            alpha_mode: AlphaMode::Blend,
            ..XToonMaterial::new(tone_volume)
        }
    }

    /// The uniform this material uploads; also what [`cpu_mirror`] reads.
    pub fn uniform(&self) -> XToonMaterialUniform {
        XToonMaterialUniform::from(self)
    }

    /// This material dressed in an asset's `StandardMaterial`: its colours, textures,
    /// normal map, occlusion, emissive, culling, unlit and fog, with this material's
    /// `base_color` multiplied in as a tint (white keeps the asset's own colours). The
    /// tone volume, axes and lighting stay this material's.
    ///
    /// Alpha: an opaque style takes the asset's alpha mode (masks and glass keep working,
    /// and blended glass writes no depth, as in Bevy's transparent pass); a style that
    /// blends ([`XToonMaterial::out_focusing`]) keeps its own mode and depth writes, since
    /// it needs blending to draw at all.
    pub fn with_standard_material(&self, source: &StandardMaterial) -> XToonMaterial {
        let style_is_opaque = matches!(self.alpha_mode, AlphaMode::Opaque);
        let tint = self.base_color.to_linear();
        let asset = source.base_color.to_linear();
        XToonMaterial {
            base_color: Color::LinearRgba(LinearRgba::from_vec4(tint.to_vec4() * asset.to_vec4())),
            base_color_texture: source
                .base_color_texture
                .clone()
                .or_else(|| self.base_color_texture.clone()),
            base_color_channel: source.base_color_channel.clone(),
            uv_transform: source.uv_transform,
            emissive: source.emissive.with_alpha(source.emissive_exposure_weight),
            emissive_texture: source.emissive_texture.clone(),
            emissive_channel: source.emissive_channel.clone(),
            normal_map_texture: source.normal_map_texture.clone(),
            normal_map_channel: source.normal_map_channel.clone(),
            flip_normal_map_y: source.flip_normal_map_y,
            occlusion_texture: source.occlusion_texture.clone(),
            occlusion_channel: source.occlusion_channel.clone(),
            cull_mode: source.cull_mode,
            unlit: source.unlit,
            fog_enabled: source.fog_enabled,
            alpha_mode: if style_is_opaque {
                source.alpha_mode
            } else {
                self.alpha_mode
            },
            blend_depth_write: !style_is_opaque && self.blend_depth_write,
            ..self.clone()
        }
    }
}

/// The part of an [`XToonMaterial`] that selects a pipeline variant.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct XToonMaterialKey {
    /// [`XToonMaterial::blend_depth_write`].
    pub blend_depth_write: bool,
    /// [`XToonMaterial::cull_mode`].
    pub cull_mode: Option<Face>,
}

impl From<&XToonMaterial> for XToonMaterialKey {
    fn from(material: &XToonMaterial) -> Self {
        XToonMaterialKey {
            blend_depth_write: material.blend_depth_write,
            cull_mode: material.cull_mode,
        }
    }
}

/// One axis as the shader sees it (`XToonAxis` in `xtoon_functions.wgsl`).
#[derive(ShaderType, Debug, Clone, Copy, PartialEq)]
pub struct AxisUniform {
    /// Per-mode data: [`ZAxis::World`]'s direction in xyz, [`ZAxis::Constant`]'s value in x.
    pub params: Vec4,
    /// [`ZAxis::World`]'s min and max.
    pub range: Vec2,
    /// Mode code, see the `X_*`, `Y_*`, `Z_*` constants in the shader.
    pub mode: u32,
    /// [`AxisRemap::scale`].
    pub scale: f32,
    /// [`AxisRemap::bias`].
    pub bias: f32,
    /// [`AxisRemap::exponent`].
    pub exponent: f32,
}

impl AxisUniform {
    fn new(mode: u32, remap: AxisRemap) -> Self {
        AxisUniform {
            params: Vec4::ZERO,
            range: Vec2::ZERO,
            mode,
            scale: remap.scale,
            bias: remap.bias,
            exponent: remap.exponent,
        }
    }
}

/// Shader codes for each axis mode; these mirror `xtoon_functions.wgsl`.
pub mod codes {
    #![allow(missing_docs, reason = "one constant per enum variant, named alike")]
    pub const X_N_DOT_L: u32 = 0;
    pub const X_SCREEN_X: u32 = 1;
    pub const Y_DEPTH_LOG: u32 = 0;
    pub const Y_DEPTH_LINEAR: u32 = 1;
    pub const Y_N_DOT_V: u32 = 2;
    pub const Y_HIGHLIGHT: u32 = 3;
    pub const Y_SCREEN_Y: u32 = 4;
    pub const Z_CURVATURE_N_DOT_V: u32 = 0;
    pub const Z_SALIENCY_HIGHLIGHT: u32 = 1;
    pub const Z_TONE_LEVEL: u32 = 2;
    pub const Z_OUT_FOCUS: u32 = 3;
    pub const Z_WORLD: u32 = 4;
    pub const Z_SCREEN_X: u32 = 5;
    pub const Z_SCREEN_Y: u32 = 6;
    pub const Z_CONSTANT: u32 = 7;
    pub const Z_CURVATURE: u32 = 8;
    pub const Z_SALIENCY: u32 = 9;
    pub const LIGHT_COMBINE_MAX: u32 = 0;
    pub const LIGHT_COMBINE_SUM: u32 = 1;
}

impl XAxis {
    fn uniform(self, remap: AxisRemap) -> AxisUniform {
        let mode = match self {
            XAxis::NDotL => codes::X_N_DOT_L,
            XAxis::ScreenX => codes::X_SCREEN_X,
        };
        AxisUniform::new(mode, remap)
    }
}

impl YAxis {
    fn uniform(self, remap: AxisRemap) -> AxisUniform {
        let mode = match self {
            YAxis::Depth(DepthMapping::Logarithmic) => codes::Y_DEPTH_LOG,
            YAxis::Depth(DepthMapping::Linear) => codes::Y_DEPTH_LINEAR,
            YAxis::NDotV => codes::Y_N_DOT_V,
            YAxis::Highlight => codes::Y_HIGHLIGHT,
            YAxis::ScreenY => codes::Y_SCREEN_Y,
        };
        AxisUniform::new(mode, remap)
    }
}

impl ZAxis {
    fn uniform(self, remap: AxisRemap) -> AxisUniform {
        match self {
            ZAxis::CurvatureNDotV => AxisUniform::new(codes::Z_CURVATURE_N_DOT_V, remap),
            ZAxis::SaliencyHighlight => AxisUniform::new(codes::Z_SALIENCY_HIGHLIGHT, remap),
            ZAxis::ToneLevel => AxisUniform::new(codes::Z_TONE_LEVEL, remap),
            ZAxis::OutFocus => AxisUniform::new(codes::Z_OUT_FOCUS, remap),
            ZAxis::World {
                direction,
                min,
                max,
            } => AxisUniform {
                params: direction.extend(0.0),
                range: Vec2::new(min, max),
                ..AxisUniform::new(codes::Z_WORLD, remap)
            },
            ZAxis::Screen(ScreenAxis::X) => AxisUniform::new(codes::Z_SCREEN_X, remap),
            ZAxis::Screen(ScreenAxis::Y) => AxisUniform::new(codes::Z_SCREEN_Y, remap),
            ZAxis::Constant(value) => AxisUniform {
                params: Vec4::new(value, 0.0, 0.0, 0.0),
                ..AxisUniform::new(codes::Z_CONSTANT, remap)
            },
            ZAxis::Curvature => AxisUniform::new(codes::Z_CURVATURE, remap),
            ZAxis::Saliency => AxisUniform::new(codes::Z_SALIENCY, remap),
        }
    }
}

/// The material's uniform block (`XToonMaterial` in `xtoon.wgsl`).
#[derive(ShaderType, Debug, Clone, Copy, PartialEq)]
pub struct XToonMaterialUniform {
    /// Linear base colour.
    pub base_color: Vec4,
    /// Linear emissive colour; alpha is the exposure weight.
    pub emissive: Vec4,
    /// [`XToonMaterial::uv_transform`].
    pub uv_transform: Mat3,
    /// x axis.
    pub x_axis: AxisUniform,
    /// y axis.
    pub y_axis: AxisUniform,
    /// z axis.
    pub z_axis: AxisUniform,
    /// (z_min, z_max).
    pub depth_range: Vec2,
    /// Screen-tone tile size in pixels.
    pub screen_tile_px: f32,
    /// [`AlphaMode::Mask`] threshold, 0 otherwise.
    pub alpha_cutoff: f32,
    /// Curvature for meshes without [`ATTRIBUTE_CURVATURE`].
    pub fallback_curvature: f32,
    /// Saliency for meshes without [`ATTRIBUTE_SALIENCY`].
    pub fallback_saliency: f32,
    /// Ambient floor under n·l.
    pub ambient: f32,
    /// [`LightCombine`] code.
    pub light_combine: u32,
    /// Flag bits.
    pub flags: u32,
    /// Bit per texture (base colour, emissive, normal map, occlusion): reads `UV_1`.
    pub uv_channels: u32,
}

impl From<&XToonMaterial> for XToonMaterialUniform {
    fn from(material: &XToonMaterial) -> Self {
        let mut bits = 0;
        if material.base_color_texture.is_some() {
            bits |= flags::BASE_COLOR_TEXTURE;
        }
        if matches!(material.alpha_mode, AlphaMode::Add) {
            bits |= flags::ALPHA_ADD;
        }
        if matches!(material.alpha_mode, AlphaMode::Opaque | AlphaMode::Mask(_)) {
            bits |= flags::FORCE_OPAQUE_ALPHA;
        }
        if !material.headlight {
            bits |= flags::NO_HEADLIGHT;
        }
        for (set, bit) in [
            (material.emissive_texture.is_some(), flags::EMISSIVE_TEXTURE),
            (material.normal_map_texture.is_some(), flags::NORMAL_MAP),
            (material.flip_normal_map_y, flags::FLIP_NORMAL_MAP_Y),
            (
                material.occlusion_texture.is_some(),
                flags::OCCLUSION_TEXTURE,
            ),
            (material.unlit, flags::UNLIT),
            (material.fog_enabled, flags::FOG),
            (material.scene_ambient, flags::SCENE_AMBIENT),
            (material.tonemap, flags::TONEMAP),
        ] {
            if set {
                bits |= bit;
            }
        }
        let mut uv_channels = 0;
        for (channel, bit) in [
            (&material.base_color_channel, uv_bits::BASE_COLOR),
            (&material.emissive_channel, uv_bits::EMISSIVE),
            (&material.normal_map_channel, uv_bits::NORMAL_MAP),
            (&material.occlusion_channel, uv_bits::OCCLUSION),
        ] {
            if *channel == UvChannel::Uv1 {
                uv_channels |= 1 << bit;
            }
        }
        let alpha_cutoff = match material.alpha_mode {
            AlphaMode::Mask(cutoff) => cutoff,
            _ => 0.0,
        };
        XToonMaterialUniform {
            base_color: material.base_color.to_linear().to_vec4(),
            emissive: material.emissive.to_vec4(),
            uv_transform: Mat3::from(material.uv_transform),
            x_axis: material.x_axis.uniform(material.x_remap),
            y_axis: material.y_axis.uniform(material.y_remap),
            z_axis: material.z_axis.uniform(material.z_remap),
            depth_range: Vec2::new(material.depth_range.near, material.depth_range.far),
            screen_tile_px: material.screen_tile_px,
            alpha_cutoff,
            fallback_curvature: FALLBACK_CURVATURE,
            fallback_saliency: FALLBACK_SALIENCY,
            ambient: material.ambient,
            light_combine: match material.light_combine {
                LightCombine::Max => codes::LIGHT_COMBINE_MAX,
                LightCombine::Sum => codes::LIGHT_COMBINE_SUM,
            },
            flags: bits,
            uv_channels,
        }
    }
}

fn is_prepass(descriptor: &RenderPipelineDescriptor) -> bool {
    descriptor
        .vertex
        .shader_defs
        .iter()
        .any(|def| matches!(def, ShaderDefVal::Bool(name, true) if name == "PREPASS_PIPELINE"))
}

impl Material for XToonMaterial {
    fn vertex_shader() -> ShaderRef {
        SHADER_PATH.into()
    }

    fn fragment_shader() -> ShaderRef {
        SHADER_PATH.into()
    }

    fn alpha_mode(&self) -> AlphaMode {
        self.alpha_mode
    }

    /// Adds the X-Toon attributes to the main pass when the mesh has them; the
    /// mesh layout is part of the pipeline key, so a mesh that gains them later
    /// is specialised again. Prepass and shadow pipelines use Bevy's default
    /// prepass shader and are left alone.
    fn specialize(
        _pipeline: &MaterialPipeline,
        descriptor: &mut RenderPipelineDescriptor,
        layout: &MeshVertexBufferLayoutRef,
        key: MaterialPipelineKey<Self>,
    ) -> Result<(), SpecializedMeshPipelineError> {
        // Every pass culls alike (prepass and shadows too), mirrored views the other way,
        // as StandardMaterial does.
        descriptor.primitive.cull_mode =
            view_cull_mode(key.bind_group_data.cull_mode, key.mesh_key);
        if is_prepass(descriptor) {
            return Ok(());
        }
        let blending = key
            .mesh_key
            .intersection(MeshPipelineKey::BLEND_RESERVED_BITS)
            == MeshPipelineKey::BLEND_ALPHA
            && !key.mesh_key.contains(MeshPipelineKey::OIT_ENABLED);
        if blending
            && key.bind_group_data.blend_depth_write
            && let Some(depth) = descriptor.depth_stencil.as_mut()
        {
            depth.depth_write_enabled = Some(true);
        }
        let mut attributes = Vec::new();
        let mut defs: Vec<ShaderDefVal> = Vec::new();
        for quantity in Quantity::ALL {
            let attribute = vertex_attribute(quantity);
            if layout.0.contains(attribute.id) {
                let info = quantity.info();
                attributes.push(attribute.at_shader_location(info.shader_location));
                defs.push(info.shader_def.into());
            }
        }
        append_vertex_attributes(descriptor, layout, &attributes, defs)
    }
}

/// `cull` as drawn in the view of `mesh_key`: the other face in mirrored views
/// (`INVERT_CULLING`), as StandardMaterial does.
pub(crate) fn view_cull_mode(cull: Option<Face>, mesh_key: MeshPipelineKey) -> Option<Face> {
    let invert = mesh_key.contains(MeshPipelineKey::INVERT_CULLING);
    match (cull, invert) {
        (Some(Face::Front), false) | (Some(Face::Back), true) => Some(Face::Front),
        (Some(Face::Back), false) | (Some(Face::Front), true) => Some(Face::Back),
        (None, _) => None,
    }
}

/// Adds `attributes` (at their shader locations) to a material pipeline's vertex layout and
/// `defs` to both its shader stages. The attributes live in the same interleaved buffer as
/// Bevy's own, so only their descriptors are appended.
pub(crate) fn append_vertex_attributes(
    descriptor: &mut RenderPipelineDescriptor,
    layout: &MeshVertexBufferLayoutRef,
    attributes: &[VertexAttributeDescriptor],
    defs: Vec<ShaderDefVal>,
) -> Result<(), SpecializedMeshPipelineError> {
    if attributes.is_empty() {
        return Ok(());
    }
    let extra = layout.0.get_layout(attributes)?;
    match descriptor.vertex.buffers.first_mut() {
        Some(buffer) => buffer.attributes.extend(extra.attributes),
        None => descriptor.vertex.buffers.push(extra),
    }
    descriptor.vertex.shader_defs.extend(defs.iter().cloned());
    if let Some(fragment) = descriptor.fragment.as_mut() {
        fragment.shader_defs.extend(defs);
    }
    Ok(())
}

/// Registers [`XToonMaterial`] and embeds its shaders.
///
/// Needs Bevy's asset plugin and, to draw anything, `PbrPlugin`
/// (both part of `DefaultPlugins`). Without a render sub-app (headless, no
/// GPU) the asset type and shaders are still registered, so materials can be
/// created and edited.
pub struct XToonMaterialPlugin;

impl Plugin for XToonMaterialPlugin {
    fn build(&self, app: &mut App) {
        if !app.world().contains_resource::<EmbeddedAssetRegistry>() {
            warn!("XToonMaterialPlugin needs AssetPlugin; XToonMaterial is not registered");
            return;
        }
        load_shader_library!(app, "xtoon_functions.wgsl");
        embedded_asset!(app, "xtoon.wgsl");
        if !app.is_plugin_added::<MaterialPlugin<XToonMaterial>>() {
            app.add_plugins(MaterialPlugin::<XToonMaterial>::default());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_select_the_paper_axes() {
        let volume = Handle::<Image>::default();
        let highlight = XToonMaterial::saliency_highlight(volume.clone()).uniform();
        assert_eq!(highlight.y_axis.mode, codes::Y_HIGHLIGHT);
        assert_eq!(highlight.z_axis.mode, codes::Z_SALIENCY_HIGHLIGHT);
        let tone = XToonMaterial::screen_tone(volume.clone(), 6.0).uniform();
        assert_eq!(tone.x_axis.mode, codes::X_SCREEN_X);
        assert_eq!(tone.y_axis.mode, codes::Y_SCREEN_Y);
        assert_eq!(tone.z_axis.mode, codes::Z_TONE_LEVEL);
        assert_eq!(tone.screen_tile_px, 6.0);
        let focus = XToonMaterial::out_focusing(
            volume,
            DepthRange {
                near: 2.0,
                far: 9.0,
            },
        );
        assert_eq!(focus.alpha_mode, AlphaMode::Blend);
        let focus = focus.uniform();
        assert_eq!(focus.z_axis.mode, codes::Z_OUT_FOCUS);
        assert_eq!(focus.depth_range, Vec2::new(2.0, 9.0));
        assert_eq!(focus.flags & flags::FORCE_OPAQUE_ALPHA, 0);
    }

    #[test]
    fn uniform_carries_axis_parameters_and_flags() {
        let mut material = XToonMaterial::new(Handle::default());
        material.z_axis = ZAxis::World {
            direction: Vec3::Y,
            min: -1.0,
            max: 3.0,
        };
        material.z_remap = AxisRemap {
            scale: 0.5,
            bias: 0.25,
            exponent: 2.0,
        };
        material.alpha_mode = AlphaMode::Mask(0.3);
        material.headlight = false;
        let uniform = material.uniform();
        assert_eq!(uniform.z_axis.mode, codes::Z_WORLD);
        assert_eq!(uniform.z_axis.params, Vec4::new(0.0, 1.0, 0.0, 0.0));
        assert_eq!(uniform.z_axis.range, Vec2::new(-1.0, 3.0));
        assert_eq!(
            (
                uniform.z_axis.scale,
                uniform.z_axis.bias,
                uniform.z_axis.exponent
            ),
            (0.5, 0.25, 2.0)
        );
        assert_eq!(uniform.alpha_cutoff, 0.3);
        assert_ne!(uniform.flags & flags::FORCE_OPAQUE_ALPHA, 0);
        assert_ne!(uniform.flags & flags::NO_HEADLIGHT, 0);
        material.z_axis = ZAxis::Constant(0.75);
        assert_eq!(material.uniform().z_axis.params.x, 0.75);
    }

    #[test]
    fn shader_codes_match_the_wgsl_constants() {
        // The Rust codes and the WGSL constants are written twice; catch drift.
        let expected = [
            ("X_N_DOT_L", codes::X_N_DOT_L),
            ("X_SCREEN_X", codes::X_SCREEN_X),
            ("Y_DEPTH_LOG", codes::Y_DEPTH_LOG),
            ("Y_DEPTH_LINEAR", codes::Y_DEPTH_LINEAR),
            ("Y_N_DOT_V", codes::Y_N_DOT_V),
            ("Y_HIGHLIGHT", codes::Y_HIGHLIGHT),
            ("Y_SCREEN_Y", codes::Y_SCREEN_Y),
            ("Z_CURVATURE_N_DOT_V", codes::Z_CURVATURE_N_DOT_V),
            ("Z_SALIENCY_HIGHLIGHT", codes::Z_SALIENCY_HIGHLIGHT),
            ("Z_TONE_LEVEL", codes::Z_TONE_LEVEL),
            ("Z_OUT_FOCUS", codes::Z_OUT_FOCUS),
            ("Z_WORLD", codes::Z_WORLD),
            ("Z_SCREEN_X", codes::Z_SCREEN_X),
            ("Z_SCREEN_Y", codes::Z_SCREEN_Y),
            ("Z_CONSTANT", codes::Z_CONSTANT),
            ("Z_CURVATURE", codes::Z_CURVATURE),
            ("Z_SALIENCY", codes::Z_SALIENCY),
            ("LIGHT_COMBINE_MAX", codes::LIGHT_COMBINE_MAX),
            ("LIGHT_COMBINE_SUM", codes::LIGHT_COMBINE_SUM),
        ];
        for (name, value) in expected {
            let line = format!("const {name}: u32 = {value}u;");
            assert!(
                XTOON_FUNCTIONS_WGSL.contains(&line),
                "xtoon_functions.wgsl lacks `{line}`"
            );
        }
        let flag_lines = [
            ("FLAG_BASE_COLOR_TEXTURE", flags::BASE_COLOR_TEXTURE),
            ("FLAG_ALPHA_ADD", flags::ALPHA_ADD),
            ("FLAG_FORCE_OPAQUE_ALPHA", flags::FORCE_OPAQUE_ALPHA),
            ("FLAG_NO_HEADLIGHT", flags::NO_HEADLIGHT),
            ("FLAG_EMISSIVE_TEXTURE", flags::EMISSIVE_TEXTURE),
            ("FLAG_NORMAL_MAP", flags::NORMAL_MAP),
            ("FLAG_FLIP_NORMAL_MAP_Y", flags::FLIP_NORMAL_MAP_Y),
            ("FLAG_OCCLUSION_TEXTURE", flags::OCCLUSION_TEXTURE),
            ("FLAG_UNLIT", flags::UNLIT),
            ("FLAG_FOG", flags::FOG),
            ("FLAG_SCENE_AMBIENT", flags::SCENE_AMBIENT),
            ("FLAG_TONEMAP", flags::TONEMAP),
            ("TEXTURE_BASE_COLOR", uv_bits::BASE_COLOR),
            ("TEXTURE_EMISSIVE", uv_bits::EMISSIVE),
            ("TEXTURE_NORMAL_MAP", uv_bits::NORMAL_MAP),
            ("TEXTURE_OCCLUSION", uv_bits::OCCLUSION),
        ];
        for (name, value) in flag_lines {
            let line = format!("const {name}: u32 = {value}u;");
            assert!(
                XTOON_MATERIAL_WGSL.contains(&line),
                "xtoon.wgsl lacks `{line}`"
            );
        }
    }
}
