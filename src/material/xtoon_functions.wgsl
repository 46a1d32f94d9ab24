#define_import_path bevy_xtoon::functions

// Pure X-Toon coordinate maths, free of Bevy imports so that a plain naga unit
// test can validate it. `src/material/cpu_mirror.rs` implements the same
// formulas in Rust; keep the two in step.

// Axis source codes; these mirror `XAxis`, `YAxis` and `ZAxis` in
// `src/material/mod.rs`.
const X_N_DOT_L: u32 = 0u;
const X_SCREEN_X: u32 = 1u;

const Y_DEPTH_LOG: u32 = 0u;
const Y_DEPTH_LINEAR: u32 = 1u;
const Y_N_DOT_V: u32 = 2u;
const Y_HIGHLIGHT: u32 = 3u;
const Y_SCREEN_Y: u32 = 4u;

const Z_CURVATURE_N_DOT_V: u32 = 0u;
const Z_SALIENCY_HIGHLIGHT: u32 = 1u;
const Z_TONE_LEVEL: u32 = 2u;
const Z_OUT_FOCUS: u32 = 3u;
const Z_WORLD: u32 = 4u;
const Z_SCREEN_X: u32 = 5u;
const Z_SCREEN_Y: u32 = 6u;
const Z_CONSTANT: u32 = 7u;
const Z_CURVATURE: u32 = 8u;
const Z_SALIENCY: u32 = 9u;

const LIGHT_COMBINE_MAX: u32 = 0u;
const LIGHT_COMBINE_SUM: u32 = 1u;

// One texture axis: which quantity feeds it and how it is shaped.
// Per-mode data: Z_WORLD reads its direction from params.xyz and maps
// dot(position, direction) from range.x..range.y onto 0..1; Z_CONSTANT reads
// its value from params.x. Other modes ignore both.
struct XToonAxis {
    params: vec4<f32>,
    range: vec2<f32>,
    mode: u32,
    scale: f32,
    bias: f32,
    exponent: f32,
}

// Everything the coordinate formulas read for one fragment.
struct ToneInputs {
    // Combined, shadowed n·l in [0, 1].
    n_dot_l: f32,
    // Clamped n·v in [0, 1].
    n_dot_v: f32,
    // Combined Phong term r·v (r = l reflected about n) in [0, 1].
    highlight: f32,
    // View-space depth, positive in front of the camera.
    depth: f32,
    // Fragment position in pixels relative to the viewport origin.
    frag_xy: vec2<f32>,
    viewport_size: vec2<f32>,
    world_position: vec3<f32>,
    curvature: f32,
    saliency: f32,
}

// Running state while lights are folded into one n·l (see `resolve_lighting`).
struct LightAccumulator {
    strongest: f32,
    lit_max: f32,
    lit_sum: f32,
    highlight_max: f32,
    highlight_sum: f32,
}

fn luminance(rgb: vec3<f32>) -> f32 {
    return dot(rgb, vec3<f32>(0.2126, 0.7152, 0.0722));
}

// Shapes a raw axis value: clamp to [0, 1], raise to the exponent, then scale
// and bias, clamping again so the lookup stays inside the volume.
fn remap_axis(raw: f32, axis: XToonAxis) -> f32 {
    let clamped = clamp(raw, 0.0, 1.0);
    let exponent = max(axis.exponent, 1e-4);
    var shaped = clamped;
    // Skip pow where it is the identity so the GPU and the CPU mirror agree exactly.
    if exponent != 1.0 && clamped > 0.0 {
        shaped = pow(clamped, exponent);
    }
    return clamp(axis.scale * shaped + axis.bias, 0.0, 1.0);
}

// X-Toon level of abstraction along depth: 0 at z_min, 1 at z_max.
fn depth_coordinate(depth: f32, depth_range: vec2<f32>, logarithmic: bool) -> f32 {
    let z_min = max(depth_range.x, 1e-4);
    let z_max = max(depth_range.y, z_min * 1.0001);
    let z = clamp(depth, z_min, z_max);
    if logarithmic {
        return log(z / z_min) / log(z_max / z_min);
    }
    return (z - z_min) / (z_max - z_min);
}

// Out-focusing (eq. 7): (n·v)/D + D with D = depth / z_max.
fn out_focus_coordinate(n_dot_v: f32, depth: f32, z_max: f32) -> f32 {
    let d = clamp(depth / max(z_max, 1e-4), 1e-4, 1.0);
    return clamp(n_dot_v / d + d, 0.0, 1.0);
}

// Position within a screen tile of `tile_px` pixels, repeating; a tile size
// of 0 or less spans the whole viewport instead (gradation tone).
fn screen_tile_coordinate(frag: f32, tile_px: f32, viewport_extent: f32) -> f32 {
    if tile_px <= 0.0 {
        return clamp(frag / max(viewport_extent, 1.0), 0.0, 1.0);
    }
    return fract(frag / max(tile_px, 1.0));
}

// Phong term with r the light direction mirrored about the normal; zero on
// the unlit side.
fn highlight_term(n: vec3<f32>, l: vec3<f32>, v: vec3<f32>) -> f32 {
    if dot(n, l) <= 0.0 {
        return 0.0;
    }
    let r = reflect(-l, n);
    return clamp(dot(r, v), 0.0, 1.0);
}

fn empty_accumulator() -> LightAccumulator {
    return LightAccumulator(0.0, 0.0, 0.0, 0.0, 0.0);
}

// Adds one light. `weight` is the light's luminance at the fragment before
// shadowing; `shadow` is 1 where lit and 0 in shadow.
fn accumulate_light(
    acc: LightAccumulator,
    weight: f32,
    n_dot_l: f32,
    highlight: f32,
    shadow: f32,
) -> LightAccumulator {
    var out = acc;
    let w = max(weight, 0.0);
    let lit = w * clamp(n_dot_l, 0.0, 1.0) * shadow;
    let shine = w * highlight * shadow;
    out.strongest = max(out.strongest, w);
    out.lit_max = max(out.lit_max, lit);
    out.lit_sum = out.lit_sum + lit;
    out.highlight_max = max(out.highlight_max, shine);
    out.highlight_sum = out.highlight_sum + shine;
    return out;
}

// Folds the lights into (n·l, highlight), each relative to the strongest
// light reaching the fragment so a single light gives its plain n·l.
// LIGHT_COMBINE_MAX takes the brightest light, LIGHT_COMBINE_SUM a sum
// clamped to 1; neither adds bands of its own.
fn resolve_lighting(acc: LightAccumulator, combine: u32) -> vec2<f32> {
    if acc.strongest <= 0.0 {
        return vec2<f32>(0.0, 0.0);
    }
    if combine == LIGHT_COMBINE_SUM {
        return clamp(vec2<f32>(acc.lit_sum, acc.highlight_sum) / acc.strongest, vec2<f32>(0.0), vec2<f32>(1.0));
    }
    return clamp(vec2<f32>(acc.lit_max, acc.highlight_max) / acc.strongest, vec2<f32>(0.0), vec2<f32>(1.0));
}

// A light's colour with its brightest channel scaled to 1: the hue and saturation
// it tints with, its intensity being already in the folded n·l.
fn light_chroma(rgb: vec3<f32>) -> vec3<f32> {
    let peak = max(max(rgb.r, rgb.g), rgb.b);
    if peak <= 0.0 {
        return vec3<f32>(1.0);
    }
    return rgb / peak;
}

// Adds one light to the running tint: rgb sums chroma, w sums the weights. Each light
// counts by its unshadowed-or-shadowed luminance times a half-Lambert wrap, so the tint
// follows the light that dominates a fragment yet changes smoothly across the
// terminator (the dark band is tinted by the light it faces away from, not left white).
fn accumulate_tint(tint: vec4<f32>, weight: f32, color: vec3<f32>, n_dot_l: f32, shadow: f32) -> vec4<f32> {
    let w = max(weight, 0.0) * shadow * (0.5 + 0.5 * clamp(n_dot_l, -1.0, 1.0));
    return tint + vec4<f32>(light_chroma(color) * w, w);
}

// The folded light colour: white where no light reaches.
fn resolve_tint(tint: vec4<f32>) -> vec3<f32> {
    if tint.w <= 0.0 {
        return vec3<f32>(1.0);
    }
    return tint.rgb / tint.w;
}

// Lifts n·l by the ambient floor: ambient + (1 - ambient) · n·l.
fn apply_ambient(n_dot_l: f32, ambient: f32) -> f32 {
    let a = clamp(ambient, 0.0, 1.0);
    return a + (1.0 - a) * clamp(n_dot_l, 0.0, 1.0);
}

fn x_coordinate(axis: XToonAxis, inputs: ToneInputs, tile_px: f32) -> f32 {
    var raw = inputs.n_dot_l;
    if axis.mode == X_SCREEN_X {
        raw = screen_tile_coordinate(inputs.frag_xy.x, tile_px, inputs.viewport_size.x);
    }
    return remap_axis(raw, axis);
}

fn y_coordinate(axis: XToonAxis, inputs: ToneInputs, tile_px: f32, depth_range: vec2<f32>) -> f32 {
    var raw = 0.0;
    switch axis.mode {
        case Y_DEPTH_LOG: {
            raw = depth_coordinate(inputs.depth, depth_range, true);
        }
        case Y_DEPTH_LINEAR: {
            raw = depth_coordinate(inputs.depth, depth_range, false);
        }
        case Y_N_DOT_V: {
            raw = inputs.n_dot_v;
        }
        case Y_HIGHLIGHT: {
            raw = inputs.highlight;
        }
        case Y_SCREEN_Y: {
            raw = screen_tile_coordinate(inputs.frag_xy.y, tile_px, inputs.viewport_size.y);
        }
        default: {
            raw = 0.0;
        }
    }
    return remap_axis(raw, axis);
}

fn z_coordinate(axis: XToonAxis, inputs: ToneInputs, depth_range: vec2<f32>) -> f32 {
    var raw = 0.0;
    switch axis.mode {
        case Z_CURVATURE_N_DOT_V: {
            raw = inputs.curvature * inputs.n_dot_v;
        }
        case Z_SALIENCY_HIGHLIGHT: {
            raw = inputs.saliency * inputs.highlight;
        }
        case Z_TONE_LEVEL: {
            raw = inputs.n_dot_l;
        }
        case Z_OUT_FOCUS: {
            raw = out_focus_coordinate(inputs.n_dot_v, inputs.depth, depth_range.y);
        }
        case Z_WORLD: {
            let span = axis.range.y - axis.range.x;
            let along = dot(inputs.world_position, axis.params.xyz);
            raw = select(0.0, (along - axis.range.x) / span, abs(span) > 1e-6);
        }
        case Z_SCREEN_X: {
            raw = inputs.frag_xy.x / max(inputs.viewport_size.x, 1.0);
        }
        case Z_SCREEN_Y: {
            raw = inputs.frag_xy.y / max(inputs.viewport_size.y, 1.0);
        }
        case Z_CONSTANT: {
            raw = axis.params.x;
        }
        case Z_CURVATURE: {
            raw = inputs.curvature;
        }
        case Z_SALIENCY: {
            raw = inputs.saliency;
        }
        default: {
            raw = 0.0;
        }
    }
    return remap_axis(raw, axis);
}

// The (x, y, z) lookup into the tone volume.
fn tone_coordinates(
    x_axis: XToonAxis,
    y_axis: XToonAxis,
    z_axis: XToonAxis,
    inputs: ToneInputs,
    tile_px: f32,
    depth_range: vec2<f32>,
) -> vec3<f32> {
    return vec3<f32>(
        x_coordinate(x_axis, inputs, tile_px),
        y_coordinate(y_axis, inputs, tile_px, depth_range),
        z_coordinate(z_axis, inputs, depth_range),
    );
}
