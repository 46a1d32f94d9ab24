//! The X-Toon coordinate maths on the CPU, formula for formula the same as
//! `xtoon_functions.wgsl` and the lighting loop of `xtoon.wgsl`.
//!
//! Tests use it to predict what the GPU draws; tools can use it to preview a
//! material without rendering.

use bevy::{
    image::Image,
    math::{UVec3, Vec2, Vec3},
    render::render_resource::{TextureDimension, TextureFormat},
};

use super::{AxisUniform, XToonMaterialUniform, codes};

/// Everything the coordinate formulas read for one fragment (`ToneInputs` in WGSL).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ToneInputs {
    /// Combined, shadowed n·l in `[0, 1]`, after the ambient floor.
    pub n_dot_l: f32,
    /// Clamped n·v.
    pub n_dot_v: f32,
    /// Combined r·v.
    pub highlight: f32,
    /// View-space depth, positive in front of the camera.
    pub depth: f32,
    /// Fragment position in pixels from the viewport's top-left corner
    /// (pixel centres are at `.5`).
    pub frag_xy: Vec2,
    /// Viewport size in pixels.
    pub viewport_size: Vec2,
    /// World-space position.
    pub world_position: Vec3,
    /// Curvature attribute or fallback.
    pub curvature: f32,
    /// Saliency attribute or fallback.
    pub saliency: f32,
}

/// Rec. 709 luminance, the weight given to a light's colour.
pub fn luminance(rgb: Vec3) -> f32 {
    rgb.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// `remap_axis` in WGSL.
pub fn remap_axis(raw: f32, axis: &AxisUniform) -> f32 {
    let clamped = raw.clamp(0.0, 1.0);
    let exponent = axis.exponent.max(1e-4);
    let shaped = if exponent != 1.0 && clamped > 0.0 {
        clamped.powf(exponent)
    } else {
        clamped
    };
    (axis.scale * shaped + axis.bias).clamp(0.0, 1.0)
}

/// `depth_coordinate` in WGSL: 0 at z_min, 1 at z_max.
pub fn depth_coordinate(depth: f32, depth_range: Vec2, logarithmic: bool) -> f32 {
    let z_min = depth_range.x.max(1e-4);
    let z_max = depth_range.y.max(z_min * 1.0001);
    let z = depth.clamp(z_min, z_max);
    if logarithmic {
        (z / z_min).ln() / (z_max / z_min).ln()
    } else {
        (z - z_min) / (z_max - z_min)
    }
}

/// Eq. 7: `(n·v)/D + D` with `D = depth / z_max`, clamped to `[0, 1]`.
pub fn out_focus_coordinate(n_dot_v: f32, depth: f32, z_max: f32) -> f32 {
    let d = (depth / z_max.max(1e-4)).clamp(1e-4, 1.0);
    (n_dot_v / d + d).clamp(0.0, 1.0)
}

/// Position inside a screen tile of `tile_px` pixels; `tile_px <= 0` spans
/// the viewport (`viewport_extent` pixels) instead.
pub fn screen_tile_coordinate(frag: f32, tile_px: f32, viewport_extent: f32) -> f32 {
    if tile_px <= 0.0 {
        return (frag / viewport_extent.max(1.0)).clamp(0.0, 1.0);
    }
    (frag / tile_px.max(1.0)).fract()
}

/// Phong term r·v with `r = reflect(-l, n)`; zero where n·l ≤ 0.
pub fn highlight_term(n: Vec3, l: Vec3, v: Vec3) -> f32 {
    if n.dot(l) <= 0.0 {
        return 0.0;
    }
    let r = (-l).reflect(n);
    r.dot(v).clamp(0.0, 1.0)
}

/// Bevy's inverse-square falloff with its smooth cut-off at the light's range.
pub fn point_attenuation(distance_squared: f32, inverse_range_squared: f32) -> f32 {
    let factor = distance_squared * inverse_range_squared;
    let smooth = (1.0 - factor * factor).clamp(0.0, 1.0);
    smooth * smooth / distance_squared.max(0.0001)
}

/// One light as seen from a fragment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightSample {
    /// Unit vector from the fragment towards the light.
    pub direction_to_light: Vec3,
    /// Luminance at the fragment before shadowing (colour × intensity ×
    /// falloff × cone).
    pub weight: f32,
    /// 1 where lit, 0 in shadow.
    pub shadow: f32,
}

/// The shader's light accumulator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LightAccumulator {
    strongest: f32,
    lit_max: f32,
    lit_sum: f32,
    highlight_max: f32,
    highlight_sum: f32,
}

impl LightAccumulator {
    /// Adds one light (`accumulate_light` in WGSL).
    pub fn add(&mut self, weight: f32, n_dot_l: f32, highlight: f32, shadow: f32) {
        let w = weight.max(0.0);
        let lit = w * n_dot_l.clamp(0.0, 1.0) * shadow;
        let shine = w * highlight * shadow;
        self.strongest = self.strongest.max(w);
        self.lit_max = self.lit_max.max(lit);
        self.lit_sum += lit;
        self.highlight_max = self.highlight_max.max(shine);
        self.highlight_sum += shine;
    }

    /// `(n·l, highlight)` relative to the strongest light (`resolve_lighting`).
    pub fn resolve(&self, combine: u32) -> Vec2 {
        if self.strongest <= 0.0 {
            return Vec2::ZERO;
        }
        let folded = if combine == codes::LIGHT_COMBINE_SUM {
            Vec2::new(self.lit_sum, self.highlight_sum)
        } else {
            Vec2::new(self.lit_max, self.highlight_max)
        };
        (folded / self.strongest).clamp(Vec2::ZERO, Vec2::ONE)
    }
}

/// The lighting loop of `xtoon.wgsl`: folds `lights` into `(n·l, highlight)`.
/// An empty slice means no light reaches the fragment, which lights it from
/// the camera when `headlight` is on.
pub fn combine_lights(
    lights: &[LightSample],
    n: Vec3,
    v: Vec3,
    combine: u32,
    headlight: bool,
) -> Vec2 {
    let mut acc = LightAccumulator::default();
    for light in lights {
        let l = light.direction_to_light;
        acc.add(
            light.weight,
            n.dot(l),
            highlight_term(n, l, v),
            light.shadow,
        );
    }
    if lights.is_empty() && headlight {
        acc.add(1.0, n.dot(v), highlight_term(n, v, v), 1.0);
    }
    acc.resolve(combine)
}

/// `ambient + (1 - ambient) · n·l`.
pub fn apply_ambient(n_dot_l: f32, ambient: f32) -> f32 {
    let a = ambient.clamp(0.0, 1.0);
    a + (1.0 - a) * n_dot_l.clamp(0.0, 1.0)
}

/// x coordinate.
pub fn x_coordinate(axis: &AxisUniform, inputs: &ToneInputs, tile_px: f32) -> f32 {
    let raw = if axis.mode == codes::X_SCREEN_X {
        screen_tile_coordinate(inputs.frag_xy.x, tile_px, inputs.viewport_size.x)
    } else {
        inputs.n_dot_l
    };
    remap_axis(raw, axis)
}

/// y coordinate.
pub fn y_coordinate(
    axis: &AxisUniform,
    inputs: &ToneInputs,
    tile_px: f32,
    depth_range: Vec2,
) -> f32 {
    let raw = match axis.mode {
        codes::Y_DEPTH_LOG => depth_coordinate(inputs.depth, depth_range, true),
        codes::Y_DEPTH_LINEAR => depth_coordinate(inputs.depth, depth_range, false),
        codes::Y_N_DOT_V => inputs.n_dot_v,
        codes::Y_HIGHLIGHT => inputs.highlight,
        codes::Y_SCREEN_Y => {
            screen_tile_coordinate(inputs.frag_xy.y, tile_px, inputs.viewport_size.y)
        }
        _ => 0.0,
    };
    remap_axis(raw, axis)
}

/// z coordinate.
pub fn z_coordinate(axis: &AxisUniform, inputs: &ToneInputs, depth_range: Vec2) -> f32 {
    let raw = match axis.mode {
        codes::Z_CURVATURE_N_DOT_V => inputs.curvature * inputs.n_dot_v,
        codes::Z_SALIENCY_HIGHLIGHT => inputs.saliency * inputs.highlight,
        codes::Z_TONE_LEVEL => inputs.n_dot_l,
        codes::Z_OUT_FOCUS => out_focus_coordinate(inputs.n_dot_v, inputs.depth, depth_range.y),
        codes::Z_WORLD => {
            let span = axis.range.y - axis.range.x;
            if span.abs() > 1e-6 {
                (inputs.world_position.dot(axis.params.truncate()) - axis.range.x) / span
            } else {
                0.0
            }
        }
        codes::Z_SCREEN_X => inputs.frag_xy.x / inputs.viewport_size.x.max(1.0),
        codes::Z_SCREEN_Y => inputs.frag_xy.y / inputs.viewport_size.y.max(1.0),
        codes::Z_CONSTANT => axis.params.x,
        codes::Z_CURVATURE => inputs.curvature,
        codes::Z_SALIENCY => inputs.saliency,
        _ => 0.0,
    };
    remap_axis(raw, axis)
}

/// The volume lookup `(x, y, z)` for one fragment.
pub fn tone_coordinates(uniform: &XToonMaterialUniform, inputs: &ToneInputs) -> Vec3 {
    Vec3::new(
        x_coordinate(&uniform.x_axis, inputs, uniform.screen_tile_px),
        y_coordinate(
            &uniform.y_axis,
            inputs,
            uniform.screen_tile_px,
            uniform.depth_range,
        ),
        z_coordinate(&uniform.z_axis, inputs, uniform.depth_range),
    )
}

/// Geometry of one fragment, from which [`shade_inputs`] derives [`ToneInputs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fragment {
    /// World-space position.
    pub world_position: Vec3,
    /// Unit normal facing the viewer.
    pub normal: Vec3,
    /// Unit vector towards the viewer (the camera's backward axis for
    /// orthographic views).
    pub to_viewer: Vec3,
    /// View-space depth, positive in front.
    pub depth: f32,
    /// Pixel position from the viewport's top-left corner.
    pub frag_xy: Vec2,
    /// Viewport size in pixels.
    pub viewport_size: Vec2,
    /// Curvature attribute (or fallback).
    pub curvature: f32,
    /// Saliency attribute (or fallback).
    pub saliency: f32,
}

/// Everything the fragment shader computes before the lookup.
pub fn shade_inputs(
    uniform: &XToonMaterialUniform,
    fragment: &Fragment,
    lights: &[LightSample],
) -> ToneInputs {
    let headlight = uniform.flags & super::flags::NO_HEADLIGHT == 0;
    let lighting = combine_lights(
        lights,
        fragment.normal,
        fragment.to_viewer,
        uniform.light_combine,
        headlight,
    );
    ToneInputs {
        n_dot_l: apply_ambient(lighting.x, uniform.ambient),
        n_dot_v: fragment.normal.dot(fragment.to_viewer).clamp(0.0, 1.0),
        highlight: lighting.y,
        depth: fragment.depth,
        frag_xy: fragment.frag_xy,
        viewport_size: fragment.viewport_size,
        world_position: fragment.world_position,
        curvature: fragment.curvature,
        saliency: fragment.saliency,
    }
}

/// Index of the texel a nearest-filtered, clamp-to-edge lookup at `coord`
/// reads along an axis of `size` texels.
pub fn nearest_texel(coord: f32, size: u32) -> u32 {
    let last = size.saturating_sub(1);
    let index = (coord.clamp(0.0, 1.0) * size as f32).floor();
    (index as u32).min(last)
}

/// Samples a 3D 8-bit RGBA image the way a nearest, clamp-to-edge sampler
/// does, returning the stored bytes. `None` for other dimensions or formats,
/// or an image without CPU data.
pub fn sample_nearest(image: &Image, coords: Vec3) -> Option<[u8; 4]> {
    if image.texture_descriptor.dimension != TextureDimension::D3 {
        return None;
    }
    if !matches!(
        image.texture_descriptor.format,
        TextureFormat::Rgba8Unorm | TextureFormat::Rgba8UnormSrgb
    ) {
        return None;
    }
    let size = image.texture_descriptor.size;
    let texel = UVec3::new(
        nearest_texel(coords.x, size.width),
        nearest_texel(coords.y, size.height),
        nearest_texel(coords.z, size.depth_or_array_layers),
    );
    let bytes = image.pixel_bytes(texel).ok()?;
    bytes.try_into().ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{AxisRemap, XToonMaterial, YAxis, ZAxis};
    use bevy::asset::{Handle, RenderAssetUsages};
    use bevy::render::render_resource::Extent3d;

    fn axis(mode: u32, remap: AxisRemap) -> AxisUniform {
        AxisUniform::new(mode, remap)
    }

    #[test]
    fn remap_clamps_shapes_and_biases() {
        let id = axis(0, AxisRemap::IDENTITY);
        assert_eq!(remap_axis(-0.5, &id), 0.0);
        assert_eq!(remap_axis(0.3, &id), 0.3);
        assert_eq!(remap_axis(1.7, &id), 1.0);
        let inverted = axis(0, AxisRemap::INVERTED);
        assert!((remap_axis(0.25, &inverted) - 0.75).abs() < 1e-6);
        let squared = axis(
            0,
            AxisRemap {
                scale: 0.5,
                bias: 0.1,
                exponent: 2.0,
            },
        );
        assert!((remap_axis(0.5, &squared) - (0.5 * 0.25 + 0.1)).abs() < 1e-6);
    }

    #[test]
    fn depth_coordinate_spans_the_range() {
        let range = Vec2::new(1.0, 100.0);
        assert_eq!(depth_coordinate(1.0, range, true), 0.0);
        assert!((depth_coordinate(10.0, range, true) - 0.5).abs() < 1e-5);
        assert!((depth_coordinate(100.0, range, true) - 1.0).abs() < 1e-6);
        assert!((depth_coordinate(50.5, range, false) - 0.5).abs() < 1e-5);
        assert_eq!(depth_coordinate(0.2, range, false), 0.0);
        assert_eq!(depth_coordinate(500.0, range, false), 1.0);
    }

    #[test]
    fn out_focus_at_silhouette_equals_relative_depth() {
        assert!((out_focus_coordinate(0.0, 5.0, 20.0) - 0.25).abs() < 1e-6);
        assert!((out_focus_coordinate(0.1, 5.0, 20.0) - 0.65).abs() < 1e-6);
        assert_eq!(out_focus_coordinate(0.9, 5.0, 20.0), 1.0);
    }

    #[test]
    fn screen_tile_repeats_every_tile() {
        let a = screen_tile_coordinate(3.5, 8.0, 100.0);
        let b = screen_tile_coordinate(11.5, 8.0, 100.0);
        assert!((a - b).abs() < 1e-6);
        assert!((a - 3.5 / 8.0).abs() < 1e-6);
        // No tile: the whole viewport.
        assert!((screen_tile_coordinate(25.0, 0.0, 100.0) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn one_light_gives_plain_n_dot_l_and_lights_do_not_add_bands() {
        let n = Vec3::Z;
        let v = Vec3::Z;
        let l = Vec3::new(0.6, 0.0, 0.8);
        let single = combine_lights(
            &[LightSample {
                direction_to_light: l,
                weight: 123.0,
                shadow: 1.0,
            }],
            n,
            v,
            codes::LIGHT_COMBINE_MAX,
            true,
        );
        assert!((single.x - 0.8).abs() < 1e-6);
        let twin = LightSample {
            direction_to_light: l,
            weight: 123.0,
            shadow: 1.0,
        };
        let doubled = combine_lights(&[twin, twin], n, v, codes::LIGHT_COMBINE_MAX, true);
        assert!((doubled.x - 0.8).abs() < 1e-6);
        let summed = combine_lights(&[twin, twin], n, v, codes::LIGHT_COMBINE_SUM, true);
        assert_eq!(summed.x, 1.0);
        let shadowed = combine_lights(
            &[LightSample {
                shadow: 0.0,
                ..twin
            }],
            n,
            v,
            codes::LIGHT_COMBINE_MAX,
            true,
        );
        assert_eq!(shadowed.x, 0.0);
    }

    #[test]
    fn no_light_means_headlight_unless_disabled() {
        let n = Vec3::new(0.0, 0.6, 0.8);
        let lit = combine_lights(&[], n, Vec3::Z, codes::LIGHT_COMBINE_MAX, true);
        assert!((lit.x - 0.8).abs() < 1e-6);
        let dark = combine_lights(&[], n, Vec3::Z, codes::LIGHT_COMBINE_MAX, false);
        assert_eq!(dark.x, 0.0);
    }

    #[test]
    fn highlight_peaks_on_the_mirror_direction() {
        let n = Vec3::Z;
        let l = Vec3::new(0.6, 0.0, 0.8);
        let mirror = Vec3::new(-0.6, 0.0, 0.8);
        assert!((highlight_term(n, l, mirror) - 1.0).abs() < 1e-6);
        assert!(highlight_term(n, l, Vec3::Z) < 0.9);
        assert_eq!(highlight_term(n, -l, mirror), 0.0);
    }

    #[test]
    fn material_coordinates_follow_the_selected_axes() {
        let mut material = XToonMaterial::new(Handle::default());
        material.y_axis = YAxis::Highlight;
        material.z_axis = ZAxis::Curvature;
        let uniform = material.uniform();
        let inputs = ToneInputs {
            n_dot_l: 0.4,
            highlight: 0.7,
            curvature: 0.9,
            ..Default::default()
        };
        let c = tone_coordinates(&uniform, &inputs);
        assert!((c - Vec3::new(0.4, 0.7, 0.9)).length() < 1e-6);
    }

    #[test]
    fn nearest_sampling_picks_clamped_texels() {
        assert_eq!(nearest_texel(0.0, 4), 0);
        assert_eq!(nearest_texel(0.249, 4), 0);
        assert_eq!(nearest_texel(0.25, 4), 1);
        assert_eq!(nearest_texel(1.0, 4), 3);
        assert_eq!(nearest_texel(-3.0, 4), 0);
        let size = Extent3d {
            width: 2,
            height: 1,
            depth_or_array_layers: 2,
        };
        let data = vec![
            10, 0, 0, 255, 20, 0, 0, 255, // z = 0
            30, 0, 0, 255, 40, 0, 0, 255, // z = 1
        ];
        let image = Image::new(
            size,
            TextureDimension::D3,
            data,
            TextureFormat::Rgba8UnormSrgb,
            RenderAssetUsages::default(),
        );
        assert_eq!(
            sample_nearest(&image, Vec3::new(0.9, 0.0, 0.1)),
            Some([20, 0, 0, 255])
        );
        assert_eq!(
            sample_nearest(&image, Vec3::new(0.1, 0.5, 0.6)),
            Some([30, 0, 0, 255])
        );
    }
}
