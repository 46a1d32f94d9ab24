//! Procedural tone-volume presets, one or more per style, and their export.
//!
//! Every preset documents its axes. Unless stated otherwise x is n·l mapped to [0, 1]
//! (dark at 0, lit at 1) and addressing is clamp-to-edge. Tones are neutral greys
//! (shadow, mid, lit) so that a material can tint them with its base colour; under a
//! white highlight the lit tone is a light grey so the highlight shows on the lit side.
//! "Ink" is near black; the X-Toon depth texture fades to a warm paper white and the
//! backlight glows pale blue. Colours are designed in linear space and stored as sRGB.
//!
//! [`write_presets`] writes them as `.tone` + `.png` pairs (the files in
//! `assets/volumes/`), [`write_preset_sheets`] as contact sheets (`docs/volumes/`).

use std::path::{Path, PathBuf};

use bevy::math::{Vec2, Vec3, Vec4};
use image::{Rgba, RgbaImage};

use super::file::encode_png;
use super::{ToneVolume, VolumeAddress, VolumeError, VolumeFault, VolumeFilter, srgb_to_linear};

/// Texels along x and y of the 64×64×N presets.
const SIDE: u32 = 64;
/// Slices of most 3D presets.
const SLICES: u32 = 16;

/// A built-in tone volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Preset {
    /// Plain toon ramp (Harris 2000): 16×1×1, nearest.
    ///
    /// * x: n·l — shadow below 0.5, mid tone to 0.75, lit above.
    /// * y, z: unused (one texel, clamped).
    ToonRamp,
    /// Saliency highlight (Byun & Jung eq. 4): 64×64×16, linear.
    ///
    /// * x: n·l — three tones (shadow < 0.5 ≤ mid < 0.75 ≤ lit).
    /// * y: reflection term, 1 in the mirror direction.
    /// * z: saliency · (r·l). The texture recovers saliency as s = z / y (clamped to 1;
    ///   texels with z > y cannot occur) and puts a white highlight on
    ///   `y > 1 − 0.55 smoothstep(0.1, 0.6, s)`: none where saliency is below 0.1,
    ///   opening to y > 0.45 from s = 0.6 on.
    SaliencyHighlight,
    /// Curvature silhouette (eq. 5): 64×64×64, linear.
    ///
    /// * x: n·l — three tones.
    /// * y: n·v, 0 at the silhouette.
    /// * z: curvature · (n·v). The texture recovers curvature as κ = z / y (clamped to 1;
    ///   texels with z > y cannot occur) and inks a silhouette band `y < 0.16 + 0.46 κ`
    ///   (κ = 0.5 is flat): thin on concave parts, thick where the surface bulges. The
    ///   ink edge is anti-aliased over one texel, and z has 64 slices, so filtering draws
    ///   it straight.
    CurvatureSilhouette,
    /// Screen tone, halftone dots, laid on the shadow side as manga screen tone is:
    /// 64×64×16, linear, addressing repeat/repeat/clamp.
    ///
    /// * x, y: screen position within the 64-texel tile (repeats): a 45° dot lattice,
    ///   32 dots per tile, 11.3 texels apart.
    /// * z: tone level (n·l, shadowed). Slices 0 to 4 (z below about 0.3) hold dots
    ///   whose mean linear intensity rises from 0.35 (deep shadow, z = 0) to 0.65; from
    ///   slice 5 (z ≥ 1/3) on the paper is empty, so lit surfaces carry no tone
    ///   ([`SHADOW_TONE_SLICES`]). [`Preset::HalftoneDotsFullRange`] spreads the dots
    ///   over every tone level instead.
    HalftoneDots,
    /// Screen tone, lines, on the shadow side: 64×64×16, linear, repeat/repeat/clamp.
    ///
    /// * x, y: screen position within the tile: 45° lines, 16/√2 ≈ 11.3 texels apart.
    /// * z: tone level as for [`Preset::HalftoneDots`]; lines thicken as it gets darker.
    ToneLines,
    /// Screen tone, cross-hatching, on the shadow side: 64×64×16, linear,
    /// repeat/repeat/clamp.
    ///
    /// * x, y: screen position within the tile.
    /// * z: tone level as for [`Preset::HalftoneDots`]. Lighter tones have 45° hatching
    ///   only; darker tones add −45° then horizontal strokes (16 texels apart).
    CrossHatching,
    /// The first halftone preset: dots over every tone level. 64×64×16, linear,
    /// repeat/repeat/clamp.
    ///
    /// * x, y: as for [`Preset::HalftoneDots`].
    /// * z: tone level. Slice k has mean linear intensity k/15: slice 0 solid ink
    ///   (z = 0, dark, dense), slice 15 empty paper (z = 1, light). Dots grow, merge, and
    ///   leave shrinking paper holes; lit surfaces keep a light dot pattern.
    HalftoneDotsFullRange,
    /// The first tone-lines preset, lines over every tone level (calibrated as
    /// [`Preset::HalftoneDotsFullRange`]).
    ToneLinesFullRange,
    /// The first cross-hatching preset, hatching over every tone level (calibrated as
    /// [`Preset::HalftoneDotsFullRange`]): light tones have 45° hatching only; darker
    /// tones add −45° then horizontal strokes, each up to three texels wide, then all
    /// thicken to solid ink.
    CrossHatchingFullRange,
    /// Gradation tone: 64×64×6, nearest, clamp on all axes.
    ///
    /// * x, y: screen position over the frame (or the object's screen rectangle), *not*
    ///   tiled: each gradient runs from light at the top (y = 0) to dark at the bottom.
    /// * z: tone level, six levels: slice k is the gradient of perceptual (sRGB) level
    ///   `clamp(1.2 (a − y), 0, 1)`, its offset `a` chosen so that the slice's mean linear
    ///   intensity is k/5: slice 0 solid dark, slice 5 all light, the slices between a
    ///   gradient sliding down the frame. Nearest sampling gives crisp tone regions, each
    ///   filled with its own gradient.
    Gradation,
    /// Out-focusing (eq. 7): 64×64×16, linear; RGB is a depth texture, A an alpha map.
    ///
    /// * x: n·l.
    /// * y: depth D (0 near, 1 far), the same D as in z (so the material's near depth
    ///   should be 0): the three tones are in focus up to D = 0.25, then blur (their band
    ///   edges widen) and fade toward a light fog grey (by 65 % from D = 0.75 on).
    /// * z: (n·v)/D + D (saturating at 1). Alpha is transparent in a silhouette band
    ///   `n·v < 0.45 D²` with a soft edge `0.02 + 0.2 D²` wide, so the band thickens and
    ///   blurs with depth. z saturates once n·v ≥ D(1 − D), so beyond D ≈ 0.56 the band
    ///   and its edge are scaled to fit within 0.9 D(1 − D), and the last slice (the
    ///   saturated interior) stays opaque: far surfaces keep a thin soft edge instead of
    ///   vanishing.
    OutFocus,
    /// Classic X-Toon depth (level-of-abstraction) texture: 64×64×1, linear.
    ///
    /// * x: n·l.
    /// * y: depth D (0 near, 1 far): near rows have four crisp tones (edges at n·l 0.35,
    ///   0.55, 0.8), one band more than the toon ramp; with depth the edges widen, the
    ///   bands merge and the contrast fades toward a warm paper white (85 % at D ≥ 0.9).
    /// * z: unused.
    XToonDepth,
    /// Classic X-Toon backlight texture: 64×64×1, linear.
    ///
    /// * x: n·l.
    /// * y: view term n·v (or |n·v|^r), 0 at the silhouette: a rim, white at the
    ///   silhouette (y < 0.06), glowing pale blue inward and fading out between y = 0.3
    ///   and 0.5; it lights the shadow side and tints the lit side's edge.
    /// * z: unused.
    XToonBacklight,
    /// Classic X-Toon highlight texture: 64×64×1, linear.
    ///
    /// * x: n·l.
    /// * y: highlight term (r·v)^s, 1 in the mirror direction: a crisp white highlight
    ///   above y = 0.6 on top of the three tones (lit tone a light grey).
    /// * z: unused.
    XToonHighlight,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 14] = [
        Preset::ToonRamp,
        Preset::SaliencyHighlight,
        Preset::CurvatureSilhouette,
        Preset::HalftoneDots,
        Preset::ToneLines,
        Preset::CrossHatching,
        Preset::HalftoneDotsFullRange,
        Preset::ToneLinesFullRange,
        Preset::CrossHatchingFullRange,
        Preset::Gradation,
        Preset::OutFocus,
        Preset::XToonDepth,
        Preset::XToonBacklight,
        Preset::XToonHighlight,
    ];

    /// File stem used in `assets/volumes/` and `docs/volumes/`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::ToonRamp => "toon_ramp",
            Preset::SaliencyHighlight => "saliency_highlight",
            Preset::CurvatureSilhouette => "curvature_silhouette",
            Preset::HalftoneDots => "halftone_dots",
            Preset::ToneLines => "tone_lines",
            Preset::CrossHatching => "cross_hatching",
            Preset::HalftoneDotsFullRange => "halftone_dots_full_range",
            Preset::ToneLinesFullRange => "tone_lines_full_range",
            Preset::CrossHatchingFullRange => "cross_hatching_full_range",
            Preset::Gradation => "gradation",
            Preset::OutFocus => "out_focus",
            Preset::XToonDepth => "xtoon_depth",
            Preset::XToonBacklight => "xtoon_backlight",
            Preset::XToonHighlight => "xtoon_highlight",
        }
    }

    /// The preset whose [`Preset::name`] is `name`.
    pub fn from_name(name: &str) -> Option<Preset> {
        Preset::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Builds the volume.
    pub fn volume(self) -> ToneVolume {
        let built = match self {
            Preset::ToonRamp => toon_ramp(),
            Preset::SaliencyHighlight => {
                ToneVolume::from_fn(SIDE, SIDE, SLICES, saliency_highlight)
            }
            Preset::CurvatureSilhouette => {
                ToneVolume::from_fn(SIDE, SIDE, SILHOUETTE_SLICES, curvature_silhouette)
            }
            Preset::HalftoneDots => Ok(screen_tone(halftone_dot_ink, shadow_tone_intensity)),
            Preset::ToneLines => Ok(screen_tone(line_ink, shadow_tone_intensity)),
            Preset::CrossHatching => Ok(screen_tone(hatching_ink, shadow_tone_intensity)),
            Preset::HalftoneDotsFullRange => {
                Ok(screen_tone(halftone_dot_ink, full_range_intensity))
            }
            Preset::ToneLinesFullRange => Ok(screen_tone(line_ink, full_range_intensity)),
            Preset::CrossHatchingFullRange => Ok(screen_tone(hatching_ink, full_range_intensity)),
            Preset::Gradation => gradation(),
            Preset::OutFocus => ToneVolume::from_fn(SIDE, SIDE, SLICES, out_focus),
            Preset::XToonDepth => xtoon_2d(|x, y| xtoon_depth_color(x, y).extend(1.0)),
            Preset::XToonBacklight => xtoon_2d(xtoon_backlight),
            Preset::XToonHighlight => xtoon_2d(xtoon_highlight),
        };
        // Preset extents are constants within the device limit, so building cannot fail.
        built.expect("preset extents are valid")
    }
}

/// Linear grey of an sRGB grey level in [0, 1].
fn grey(srgb: f32) -> f32 {
    srgb_to_linear((srgb.clamp(0.0, 1.0) * 255.0).round() as u8)
}

fn shadow() -> Vec3 {
    Vec3::splat(grey(0.34))
}
fn mid() -> Vec3 {
    Vec3::splat(grey(0.68))
}
fn lit() -> Vec3 {
    Vec3::ONE
}
fn ink() -> Vec3 {
    Vec3::splat(grey(0.06))
}
fn fog() -> Vec3 {
    Vec3::splat(grey(0.80))
}

fn smoothstep(edge0: f32, edge1: f32, x: f32) -> f32 {
    let t = ((x - edge0) / (edge1 - edge0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Three tones along n·l with band edges `softness` wide (0 = hard).
fn three_tone(x: f32, softness: f32) -> Vec3 {
    three_tone_up_to(x, softness, lit())
}

/// Lit tone under a white highlight, so that the highlight shows on the lit side too.
fn lit_under_highlight() -> Vec3 {
    Vec3::splat(grey(0.80))
}

/// [`three_tone`] with a chosen lit tone.
fn three_tone_up_to(x: f32, softness: f32, lit_tone: Vec3) -> Vec3 {
    let step = |edge: f32| {
        if softness <= 0.0 {
            f32::from(u8::from(x >= edge))
        } else {
            smoothstep(edge - softness * 0.5, edge + softness * 0.5, x)
        }
    };
    shadow().lerp(mid(), step(0.5)).lerp(lit_tone, step(0.75))
}

fn toon_ramp() -> Result<ToneVolume, VolumeError> {
    let ramp: Vec<[u8; 4]> = (0..16)
        .map(|i| {
            let x = (i as f32 + 0.5) / 16.0;
            super::encode_linear(three_tone(x, 0.0).extend(1.0))
        })
        .collect();
    Ok(ToneVolume::from_ramp(&ramp)?.with_filter(VolumeFilter::Nearest))
}

/// Saliency recovered by the saliency-highlight texture from `z = saliency·(r·v)` and
/// `y = r·v`, clamped to 1 (texels with z > y cannot occur).
fn recovered_ratio(z: f32, y: f32) -> f32 {
    (z / y.max(1e-6)).min(1.0)
}

fn saliency_highlight(uvw: Vec3) -> Vec4 {
    let base = three_tone_up_to(uvw.x, 0.0, lit_under_highlight());
    // Mesh saliency is skewed (most vertices near 0): below 0.1 nothing shows, and the
    // highlight opens to r·v > 0.45 as saliency reaches 0.6.
    let saliency = recovered_ratio(uvw.z, uvw.y);
    let threshold = 1.0 - 0.55 * smoothstep(0.1, 0.6, saliency);
    // Anti-aliased over one texel in y, so that filtering draws a smooth highlight edge.
    let highlight = (0.5 + (uvw.y - threshold) * SIDE as f32).clamp(0.0, 1.0);
    base.lerp(lit(), highlight).extend(1.0)
}

/// Ink band of the curvature silhouette, `n·v < SILHOUETTE_BASE + SILHOUETTE_GAIN·κ`: from
/// n·v < 0.16 on the most concave parts through 0.39 on flat ones (κ = 0.5) to 0.62 on the
/// most convex. n·v bands are thin on screen (a band n·v < b is about r·b²/2 wide on a
/// surface of radius r), hence the wide bands.
const SILHOUETTE_BASE: f32 = 0.16;
/// See [`SILHOUETTE_BASE`].
const SILHOUETTE_GAIN: f32 = 0.46;
/// Slices of the curvature silhouette. Rays of constant κ cross the band's edge at a
/// shallow angle in (y, z), so a coarse z spreads the edge over a long stretch of n·v
/// and filtering draws rings there; 64 slices keep the edge crisp.
const SILHOUETTE_SLICES: u32 = 64;

/// Ink coverage of the curvature silhouette texel centred at (y, z) = (n·v, κ·n·v).
///
/// The band `y < b(κ)` with κ = z / y is, for a given y, the region above
/// `z = y·b⁻¹(y)`. Coverage ramps over one texel across that edge (and across the edge
/// `y = b(0)` of the always-inked band), so linear filtering draws a straight edge instead
/// of the rings a binary staircase gives along rays of constant κ.
fn silhouette_ink(y: f32, z: f32) -> f32 {
    let (texel_y, texel_z) = (1.0 / SIDE as f32, 1.0 / SILHOUETTE_SLICES as f32);
    let always = (0.5 + (SILHOUETTE_BASE - y) / texel_y).clamp(0.0, 1.0);
    let kappa_edge = (y - SILHOUETTE_BASE) / SILHOUETTE_GAIN;
    let curved = if kappa_edge <= 0.0 {
        1.0
    } else {
        (0.5 + (z - y * kappa_edge) / texel_z).clamp(0.0, 1.0)
    };
    always.max(curved)
}

fn curvature_silhouette(uvw: Vec3) -> Vec4 {
    let ink_amount = silhouette_ink(uvw.y, uvw.z);
    three_tone(uvw.x, 0.0).lerp(ink(), ink_amount).extend(1.0)
}

/// Tone levels (slices) of the gradation tone. Few, and sampled nearest, so that the tone
/// regions have crisp edges and each shows its own gradient; blending many slices along z
/// would smear the gradients into smooth shading.
const GRADATION_SLICES: u32 = 6;
/// Gradient slope: a gradient runs from light to dark over 1 / slope of the frame height.
const GRADATION_SLOPE: f32 = 1.2;

/// Linear intensity of a gradient at `y` (0 top, 1 bottom): perceptual (sRGB) level
/// `slope·(offset − y)`, clamped.
fn gradient(offset: f32, y: f32) -> f32 {
    grey(GRADATION_SLOPE * (offset - y))
}

fn gradation_slice_mean(offset: f32) -> f32 {
    let center = |i: u32| (i as f32 + 0.5) / SIDE as f32;
    (0..SIDE).map(|i| gradient(offset, center(i))).sum::<f32>() / SIDE as f32
}

/// The offset of slice `slice`'s gradient, found by bisection so that its mean linear
/// intensity is slice / (GRADATION_SLICES − 1).
fn gradation_offset(slice: u32) -> f32 {
    let target = slice as f32 / (GRADATION_SLICES - 1) as f32;
    // From all dark (offset 0) to all light (offset 1 + 1 / slope).
    let (mut low, mut high) = (0.0f32, 1.0 + 1.0 / GRADATION_SLOPE);
    for _ in 0..40 {
        let middle = 0.5 * (low + high);
        if gradation_slice_mean(middle) < target {
            low = middle;
        } else {
            high = middle;
        }
    }
    match slice {
        0 => 0.0,
        s if s == GRADATION_SLICES - 1 => 1.0 + 1.0 / GRADATION_SLOPE,
        _ => 0.5 * (low + high),
    }
}

fn gradation() -> Result<ToneVolume, VolumeError> {
    let offsets: Vec<f32> = (0..GRADATION_SLICES).map(gradation_offset).collect();
    let last = GRADATION_SLICES as usize - 1;
    let volume = ToneVolume::from_fn(SIDE, SIDE, GRADATION_SLICES, |uvw| {
        let slice = ((uvw.z * GRADATION_SLICES as f32 - 0.5).round() as usize).min(last);
        Vec3::splat(gradient(offsets[slice], uvw.y)).extend(1.0)
    })?;
    Ok(volume.with_filter(VolumeFilter::Nearest))
}

/// Out-focusing's RGB: the toon tones, in focus near the camera (D ≤ 0.25), then blurring
/// (wider band edges) and fading toward fog as the depth D grows.
fn out_focus_color(x: f32, depth: f32) -> Vec3 {
    let blur = smoothstep(0.25, 0.75, depth);
    three_tone(x, 0.02 + 0.7 * blur).lerp(fog(), 0.65 * blur)
}

fn out_focus(uvw: Vec3) -> Vec4 {
    let depth = uvw.y;
    // n·v = (z − D)·D, unknown above D(1 − D) where z saturates: the last slice
    // (saturated z) stands for the interior.
    let saturated = uvw.z * SLICES as f32 > (SLICES - 1) as f32;
    let interior = (1.0 - depth) * depth;
    let facing = if saturated {
        interior
    } else {
        (uvw.z - depth).max(0.0) * depth
    };
    let mut band = 0.45 * depth * depth;
    let mut softness = 0.02 + 0.2 * depth * depth;
    // Keep the band inside the range n·v can be told apart in, so the interior stays opaque.
    let room = 0.9 * interior;
    if band + softness > room {
        let scale = room / (band + softness);
        band *= scale;
        softness *= scale;
    }
    let alpha = if softness < 1e-4 {
        1.0
    } else {
        smoothstep(band, band + softness, facing)
    };
    out_focus_color(uvw.x, depth).extend(alpha)
}

/// Four tones along n·l with band edges `softness` wide: the X-Toon depth texture's full
/// detail, one more band than the toon ramp.
fn four_tone(x: f32, softness: f32) -> Vec3 {
    let step = |edge: f32| smoothstep(edge - softness * 0.5, edge + softness * 0.5, x);
    let tones = [grey(0.28), grey(0.48), grey(0.70), 1.0];
    Vec3::splat(tones[0])
        .lerp(Vec3::splat(tones[1]), step(0.35))
        .lerp(Vec3::splat(tones[2]), step(0.55))
        .lerp(Vec3::splat(tones[3]), step(0.8))
}

/// Warm paper white, the X-Toon depth texture's fully abstracted tone.
fn paper() -> Vec3 {
    srgb(0.96, 0.93, 0.86)
}

/// Linear colour of sRGB components in [0, 1].
fn srgb(r: f32, g: f32, b: f32) -> Vec3 {
    Vec3::new(grey(r), grey(g), grey(b))
}

/// X-Toon depth abstraction: four crisp tones near; with depth the band edges widen, the
/// bands merge and the contrast fades toward paper.
fn xtoon_depth_color(x: f32, depth: f32) -> Vec3 {
    let abstraction = smoothstep(0.0, 0.9, depth);
    four_tone(x, 0.02 + 0.6 * abstraction).lerp(paper(), 0.85 * abstraction)
}

/// Pale sky blue of the backlight's outer glow.
fn backlight_glow() -> Vec3 {
    srgb(0.70, 0.84, 1.0)
}

fn xtoon_backlight(x: f32, y: f32) -> Vec4 {
    // White at the silhouette, a pale blue glow inward, gone by y = 0.5.
    let rim = 1.0 - smoothstep(0.30, 0.50, y);
    let rim_color = lit().lerp(backlight_glow(), smoothstep(0.06, 0.30, y));
    three_tone(x, 0.0).lerp(rim_color, rim).extend(1.0)
}

fn xtoon_highlight(x: f32, y: f32) -> Vec4 {
    let color = if y > 0.6 {
        lit()
    } else {
        three_tone_up_to(x, 0.0, lit_under_highlight())
    };
    color.extend(1.0)
}

/// A classic 2D X-Toon texture (x = n·l across, y down), one slice deep.
fn xtoon_2d(color: impl Fn(f32, f32) -> Vec4) -> Result<ToneVolume, VolumeError> {
    let texture = ToneVolume::from_fn(SIDE, SIDE, 1, |uvw| color(uvw.x, uvw.y))?;
    let slice = texture
        .slice(0)
        .ok_or(VolumeError::Build(VolumeFault::ZeroSize {
            width: SIDE,
            height: SIDE,
            depth: 0,
        }))?;
    ToneVolume::from_xtoon(&slice, 1)
}

/// Cells of the screen-tone patterns per tile side: one cell is 16 texels.
const CELLS: f32 = 4.0;
/// Texels per cell.
const CELL_TEXELS: f32 = SIDE as f32 / CELLS;

/// Anti-aliased ink coverage of a texel whose centre is `distance` texels from the
/// pattern's spine, for a stroke of half-width `radius` texels (a one-texel ramp).
fn coverage(distance: f32, radius: f32) -> f32 {
    (radius - distance + 0.5).clamp(0.0, 1.0)
}

/// Half-width growing with `amount` from -0.5 (no texel inked, even on the spine) to
/// `max_distance + 0.5` (every texel fully inked).
fn full_radius(amount: f32, max_distance: f32) -> f32 {
    amount * (max_distance + 1.0) - 0.5
}

/// Distance to the nearest integer of `s`.
fn to_nearest_integer(s: f32) -> f32 {
    let f = s.rem_euclid(1.0);
    f.min(1.0 - f)
}

/// A 45° dot lattice: a dot at each cell corner and centre (two per 16-texel cell).
fn halftone_dot_ink(u: f32, v: f32, amount: f32) -> f32 {
    let (s, t) = ((u * CELLS).rem_euclid(1.0), (v * CELLS).rem_euclid(1.0));
    let corner = Vec2::new(s.min(1.0 - s), t.min(1.0 - t)).length();
    let center = Vec2::new(s - 0.5, t - 0.5).length();
    // The farthest a point gets from any dot is half a cell (edge midpoints).
    let max_distance = 0.5 * CELL_TEXELS;
    coverage(
        corner.min(center) * CELL_TEXELS,
        full_radius(amount, max_distance),
    )
}

/// Lines along x + y = constant, 16/√2 texels apart.
fn diagonal_distance(u: f32, v: f32, sign: f32) -> f32 {
    to_nearest_integer((u + sign * v) * CELLS) * CELL_TEXELS / std::f32::consts::SQRT_2
}

fn line_ink(u: f32, v: f32, amount: f32) -> f32 {
    let max_distance = 0.5 * CELL_TEXELS / std::f32::consts::SQRT_2;
    coverage(
        diagonal_distance(u, v, 1.0),
        full_radius(amount, max_distance),
    )
}

/// Three stroke families that start one after another as `amount` grows (45°, then −45°,
/// then horizontal), each reaching a 3-texel-wide stroke, then all thickening to solid.
fn hatching_ink(u: f32, v: f32, amount: f32) -> f32 {
    let ramp = |a: f32, b: f32| ((amount - a) / (b - a)).clamp(0.0, 1.0);
    let radius = |start: f32, end: f32, fill_from: f32, max_distance: f32| {
        -0.5 + 2.0 * ramp(start, end) + (max_distance - 1.0) * ramp(fill_from, 1.0)
    };
    let diagonal_max = 0.5 * CELL_TEXELS / std::f32::consts::SQRT_2;
    let horizontal_max = 0.5 * CELL_TEXELS;
    let first = coverage(
        diagonal_distance(u, v, 1.0),
        radius(0.0, 0.35, 0.75, diagonal_max),
    );
    let second = coverage(
        diagonal_distance(u, v, -1.0),
        radius(0.3, 0.6, 0.75, diagonal_max),
    );
    let third = coverage(
        to_nearest_integer(v * CELLS) * CELL_TEXELS,
        radius(0.55, 0.85, 0.8, horizontal_max),
    );
    first.max(second).max(third)
}

/// Slices of the shadow-side screen tones that carry tone; the rest are empty paper. With
/// linear filtering the tone fades out between z = 4.5/16 and 5.5/16, so n·l above about
/// 0.35 (the lit side, away from the terminator) stays clean.
pub const SHADOW_TONE_SLICES: u32 = 5;

/// Mean linear intensity of slice `slice` of the shadow-side screen tones: from 0.35 at
/// slice 0 to 0.65 at the last toned slice, then paper (1).
fn shadow_tone_intensity(slice: u32) -> f32 {
    if slice >= SHADOW_TONE_SLICES {
        return 1.0;
    }
    0.35 + 0.3 * slice as f32 / (SHADOW_TONE_SLICES - 1) as f32
}

/// Mean linear intensity of slice `slice` of the full-range screen tones: k / (SLICES − 1).
fn full_range_intensity(slice: u32) -> f32 {
    slice as f32 / (SLICES - 1) as f32
}

/// A screen-tone volume from an anti-aliased ink pattern `ink(u, v, amount)` in [0, 1]
/// whose coverage grows continuously with `amount` from none (0) to solid (1). Slice k is
/// calibrated by bisection on `amount` so that its mean linear intensity is
/// `intensity(k)`.
fn screen_tone(ink: impl Fn(f32, f32, f32) -> f32, intensity: fn(u32) -> f32) -> ToneVolume {
    let center = |i: u32| (i as f32 + 0.5) / SIDE as f32;
    let slice_ink = |amount: f32| -> Vec<f32> {
        (0..SIDE * SIDE)
            .map(|i| ink(center(i % SIDE), center(i / SIDE), amount))
            .collect()
    };
    let mean = |values: &[f32]| values.iter().sum::<f32>() / values.len() as f32;

    let mut texels = Vec::with_capacity((SIDE * SIDE * SLICES) as usize);
    for slice in 0..SLICES {
        let target_ink = 1.0 - intensity(slice);
        let (mut low, mut high) = (0.0f32, 1.0f32);
        for _ in 0..32 {
            let middle = 0.5 * (low + high);
            if mean(&slice_ink(middle)) < target_ink {
                low = middle;
            } else {
                high = middle;
            }
        }
        // Solid ink and empty paper exactly, not the bisection's near miss.
        let amount = match target_ink {
            t if t >= 1.0 => 1.0,
            t if t <= 0.0 => 0.0,
            _ => 0.5 * (low + high),
        };
        texels.extend(
            slice_ink(amount)
                .into_iter()
                .map(|ink| super::encode_linear(Vec3::splat(1.0 - ink).extend(1.0))),
        );
    }
    ToneVolume::new(SIDE, SIDE, SLICES, texels)
        .expect("screen-tone extents are valid")
        .with_address([
            VolumeAddress::Repeat,
            VolumeAddress::Repeat,
            VolumeAddress::Clamp,
        ])
}

/// Writes every preset into `dir` (created if missing) as `name.tone` + `name.png`, the
/// layout [`ToneVolume::load`] and the asset loader read. Returns the written paths.
pub fn write_presets(dir: &Path) -> Result<Vec<PathBuf>, VolumeError> {
    std::fs::create_dir_all(dir).map_err(|e| VolumeFault::Io(e).at(dir))?;
    let mut written = Vec::new();
    for preset in Preset::ALL {
        let descriptor = dir.join(format!("{}.tone", preset.name()));
        written.extend(preset.volume().save(&descriptor)?);
    }
    Ok(written)
}

/// Cell size, in pixels, of one slice in a contact sheet.
const SHEET_CELL: u32 = 128;
/// Gap between cells.
const SHEET_GAP: u32 = 8;
/// Cells per contact-sheet row.
const SHEET_COLUMNS: u32 = 8;

/// A contact sheet of `volume`: its slices left to right, top to bottom (z = 0 first), each
/// scaled to a 128-pixel cell with nearest sampling (x across, y down), alpha shown over a
/// checkerboard, on a mid-grey background.
pub fn contact_sheet(volume: &ToneVolume) -> RgbaImage {
    let depth = volume.depth();
    let columns = depth.min(SHEET_COLUMNS);
    let rows = depth.div_ceil(SHEET_COLUMNS);
    let width = columns * SHEET_CELL + (columns + 1) * SHEET_GAP;
    let height = rows * SHEET_CELL + (rows + 1) * SHEET_GAP;
    let mut sheet = RgbaImage::from_pixel(width, height, Rgba([96, 96, 96, 255]));
    for z in 0..depth {
        let left = SHEET_GAP + (z % SHEET_COLUMNS) * (SHEET_CELL + SHEET_GAP);
        let top = SHEET_GAP + (z / SHEET_COLUMNS) * (SHEET_CELL + SHEET_GAP);
        for py in 0..SHEET_CELL {
            for px in 0..SHEET_CELL {
                let x = px * volume.width() / SHEET_CELL;
                let y = py * volume.height() / SHEET_CELL;
                let texel = volume.texel(x, y, z).unwrap_or([0, 0, 0, 0]);
                let color = super::decode_texel(texel);
                let checker = if ((px / 8) + (py / 8)) % 2 == 0 {
                    0.8
                } else {
                    0.5
                };
                let over = color
                    .truncate()
                    .lerp(Vec3::splat(checker), 1.0 - color.w)
                    .extend(1.0);
                sheet.put_pixel(left + px, top + py, Rgba(super::encode_linear(over)));
            }
        }
    }
    sheet
}

/// Writes a contact sheet `name.png` of every preset into `dir` (created if missing), for
/// `docs/volumes/`. Returns the written paths.
pub fn write_preset_sheets(dir: &Path) -> Result<Vec<PathBuf>, VolumeError> {
    std::fs::create_dir_all(dir).map_err(|e| VolumeFault::Io(e).at(dir))?;
    let mut written = Vec::new();
    for preset in Preset::ALL {
        let path = dir.join(format!("{}.png", preset.name()));
        let bytes = encode_png(&contact_sheet(&preset.volume())).map_err(|f| f.at(&path))?;
        std::fs::write(&path, bytes).map_err(|e| VolumeFault::Io(e).at(&path))?;
        written.push(path);
    }
    Ok(written)
}
