//! Every style of `xtoon render` on built-in meshes: the picture covers the object, has more
//! than one tone, and (but for toon itself) differs visibly from plain toon.
//!
//! Each style is rendered at 320 × 320 in the `xtoon render` scene, without tonemapping, by
//! `report::styles::render_style_picture` (which makes the pictures of `docs/styles/`), and
//! compared with a CPU rasterisation of the same mesh seen by the same camera (Bevy's
//! default perspective, a vertical field of view of π/4). Renders need a GPU adapter
//! (lavapipe works); without one the test is skipped with a message, unless
//! `XTOON_REQUIRE_GPU=1`. About 1.3 to 1.7 s per render on lavapipe, 22 renders.

use std::path::{Path, PathBuf};

use bevy::math::{Mat4, UVec2, Vec2, Vec3};
use bevy_xtoon::geometry::shapes;
use bevy_xtoon::style::StylePreset;
use xtoon_cli::report::styles::{CAMERA_EYE, render_style_picture};
use xtoon_dev::render_capture::gpu_available;
use xtoon_dev::showcase::{CameraStart, OrbitCamera, style_preset, style_presets};

const SIDE: u32 = 320;

/// Pixels this close (Chebyshev) to the rasterised outline are antialiased or may differ
/// by the rasterisers' rounding: neither object nor background for the checks.
const EDGE: i32 = 2;

/// The object must cover at least this much of the frame, so the checks see enough of it.
const MIN_COVERAGE: f32 = 0.05;

/// Share of object pixels that must differ from the background. Not all: out-focusing
/// makes silhouettes transparent, and the gradation's gradients pass through the
/// background grey.
const MIN_DRAWN: f32 = 0.85;

/// Share of background pixels (away from the outline) that may differ from the background.
const MAX_SPILL: f32 = 0.002;

/// A tone is a colour bin (16 levels per channel) holding at least this share of the
/// object pixels.
const MIN_TONE_SHARE: f32 = 0.02;

/// Two of the tones must differ by this much in some channel (sRGB, of 255), so two
/// neighbouring bins of one colour do not count as two tones.
const MIN_TONE_STEP: u8 = 32;

/// "Differs visibly from toon": at least this share of the object pixels differ from the
/// toon picture by more than [`VISIBLE_STEP`] in some channel. A difference of 24/255 is
/// clearly visible between flat tones, and 5 % of the object is a highlight, a rim or an
/// outline, not a few stray edge pixels. Measured on lavapipe: the least different styles
/// are the curvature silhouette on the cow (7.4 %) and the X-Toon backlight on the cow
/// (11.8 %); the others are 20–100 %. With the presets and defaults before issue 7's
/// tuning the backlight (2.2 %) and out-focusing (1.8 %) failed on the head.
const MIN_VISIBLY_DIFFERENT: f32 = 0.05;

/// See [`MIN_VISIBLY_DIFFERENT`].
const VISIBLE_STEP: u8 = 24;

/// And the mean absolute difference over object pixels (per channel, of 255) must reach
/// this, so a difference confined to a few pixels does not pass. Measured minimum: 7.1
/// (X-Toon backlight on the cow); before the tuning, 2.0 (backlight on the head).
const MIN_MEAN_DIFFERENCE: f32 = 4.0;

/// Centred on the bounding box, scaled to a diagonal of 2: where `xtoon render` puts a
/// mesh (computed here independently of the library).
fn placed(positions: &[Vec3]) -> Vec<Vec3> {
    let min = positions
        .iter()
        .copied()
        .reduce(Vec3::min)
        .unwrap_or(Vec3::ZERO);
    let max = positions
        .iter()
        .copied()
        .reduce(Vec3::max)
        .unwrap_or(Vec3::ZERO);
    let center = (min + max) * 0.5;
    let scale = 2.0 / (max - min).length();
    positions.iter().map(|p| (*p - center) * scale).collect()
}

/// Which pixel centres the mesh covers, seen from the render's camera.
fn object_mask(positions: &[Vec3], indices: &[u32]) -> Vec<bool> {
    let camera = OrbitCamera::from_start(CameraStart {
        eye: CAMERA_EYE,
        target: Vec3::ZERO,
    });
    let view = camera.transform().to_matrix().inverse();
    // Bevy's default projection; near and far do not change where points land.
    let projection = Mat4::perspective_infinite_reverse_rh(std::f32::consts::FRAC_PI_4, 1.0, 0.1);
    let clip_from_world = projection * view;
    let side = SIDE as f32;
    let screen: Vec<Vec2> = positions
        .iter()
        .map(|p| {
            let clip = clip_from_world * p.extend(1.0);
            let ndc = clip.truncate() / clip.w;
            Vec2::new((ndc.x + 1.0) * 0.5 * side, (1.0 - ndc.y) * 0.5 * side)
        })
        .collect();
    let mut mask = vec![false; (SIDE * SIDE) as usize];
    for triangle in indices.chunks_exact(3) {
        let [a, b, c] = [0, 1, 2].map(|k| screen[triangle[k] as usize]);
        let area = (b - a).perp_dot(c - a);
        if area.abs() < 1e-9 {
            continue;
        }
        let low = a.min(b).min(c).floor().max(Vec2::ZERO);
        let high = a.max(b).max(c).ceil().min(Vec2::splat(side - 1.0));
        for y in low.y as u32..=high.y as u32 {
            for x in low.x as u32..=high.x as u32 {
                let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let wa = (b - p).perp_dot(c - p) / area;
                let wb = (c - p).perp_dot(a - p) / area;
                if wa >= 0.0 && wb >= 0.0 && wa + wb <= 1.0 {
                    mask[(y * SIDE + x) as usize] = true;
                }
            }
        }
    }
    mask
}

/// Pixels whose whole (2·EDGE + 1)² neighbourhood has `value` in `mask`.
fn away_from_edge(mask: &[bool], value: bool) -> Vec<bool> {
    let side = SIDE as i32;
    let at = |x: i32, y: i32| {
        if x < 0 || y < 0 || x >= side || y >= side {
            false
        } else {
            mask[(y * side + x) as usize]
        }
    };
    (0..side * side)
        .map(|i| {
            let (x, y) = (i % side, i / side);
            (-EDGE..=EDGE).all(|dy| (-EDGE..=EDGE).all(|dx| at(x + dx, y + dy) == value))
        })
        .collect()
}

/// Largest channel difference of two colours.
fn channel_step(a: [u8; 3], b: [u8; 3]) -> u8 {
    (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0)
}

fn max_channel_difference(a: [u8; 4], b: [u8; 4]) -> u8 {
    (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0)
}

/// Colour bins (16 levels per channel) of the object pixels holding at least
/// [`MIN_TONE_SHARE`] of them, as bin-centre colours.
fn tones(pixels: &[[u8; 4]], object: &[bool]) -> Vec<[u8; 3]> {
    let mut counts = std::collections::HashMap::new();
    let mut total = 0usize;
    for (pixel, _) in pixels.iter().zip(object).filter(|(_, inside)| **inside) {
        *counts
            .entry([pixel[0] >> 4, pixel[1] >> 4, pixel[2] >> 4])
            .or_insert(0usize) += 1;
        total += 1;
    }
    counts
        .into_iter()
        .filter(|(_, count)| *count as f32 >= MIN_TONE_SHARE * total as f32)
        .map(|(bin, _)| bin.map(|v| v * 16 + 8))
        .collect()
}

fn read_png(path: &Path) -> Vec<[u8; 4]> {
    let picture = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgba8();
    assert_eq!(picture.dimensions(), (SIDE, SIDE), "{}", path.display());
    picture.pixels().map(|p| p.0).collect()
}

/// What one style's picture measured.
#[derive(Debug)]
struct Measured {
    drawn: f32,
    spill: f32,
    tones: Vec<[u8; 3]>,
    mean_difference: f32,
    visibly_different: f32,
}

fn measure(pixels: &[[u8; 4]], toon: &[[u8; 4]], object: &[bool], background: &[bool]) -> Measured {
    let clear = pixels[0];
    let share = |count: usize, of: &[bool]| count as f32 / of.iter().filter(|v| **v).count() as f32;
    let inside = || (0..pixels.len()).filter(|&i| object[i]);
    let drawn = inside()
        .filter(|&i| max_channel_difference(pixels[i], clear) > 8)
        .count();
    let spill = (0..pixels.len())
        .filter(|&i| background[i] && max_channel_difference(pixels[i], clear) > 8)
        .count();
    let sum: f32 = inside()
        .map(|i| {
            (0..3)
                .map(|c| f32::from(pixels[i][c].abs_diff(toon[i][c])))
                .sum::<f32>()
                / 3.0
        })
        .sum();
    let visible = inside()
        .filter(|&i| max_channel_difference(pixels[i], toon[i]) > VISIBLE_STEP)
        .count();
    Measured {
        drawn: share(drawn, object),
        spill: share(spill, background),
        tones: tones(pixels, object),
        mean_difference: sum / object.iter().filter(|v| **v).count() as f32,
        visibly_different: share(visible, object),
    }
}

fn check_mesh(name: &str, positions: &[Vec3], indices: &[u32], dir: &Path) {
    let positions = placed(positions);
    let mask = object_mask(&positions, indices);
    let coverage = mask.iter().filter(|v| **v).count() as f32 / mask.len() as f32;
    assert!(
        coverage >= MIN_COVERAGE,
        "{name}: the object covers {coverage:.3} of the frame (want ≥ {MIN_COVERAGE})"
    );
    let object = away_from_edge(&mask, true);
    let background = away_from_edge(&mask, false);

    let render = |style: &StylePreset| -> Vec<[u8; 4]> {
        let path: PathBuf = dir.join(format!("{name}_{}.png", style.name()));
        render_style_picture(&positions, indices, style, UVec2::splat(SIDE), &path)
            .unwrap_or_else(|e| panic!("{name} in {}: {e}", style.name()));
        read_png(&path)
    };
    let toon = render(&style_preset("toon").expect("toon is built in"));
    let mut failures = Vec::new();
    for style in &style_presets() {
        let pixels = if style.name() == "toon" {
            toon.clone()
        } else {
            render(style)
        };
        let m = measure(&pixels, &toon, &object, &background);
        println!(
            "{name} {:22} drawn {:.3} spill {:.4} tones {:2} mean diff {:6.2} visibly different {:.3}",
            style.name(),
            m.drawn,
            m.spill,
            m.tones.len(),
            m.mean_difference,
            m.visibly_different
        );
        let what = format!("{name} in {}", style.name());
        if m.drawn < MIN_DRAWN {
            failures.push(format!("{what}: draws {:.3} of the object", m.drawn));
        }
        if m.spill > MAX_SPILL {
            failures.push(format!("{what}: draws {:.4} of the background", m.spill));
        }
        let spread = m
            .tones
            .iter()
            .flat_map(|a| m.tones.iter().map(move |b| channel_step(*a, *b)))
            .max()
            .unwrap_or(0);
        if m.tones.len() < 2 || spread < MIN_TONE_STEP {
            failures.push(format!(
                "{what}: {} tone(s) {:?}, at most {spread} apart",
                m.tones.len(),
                m.tones
            ));
        }
        if style.name() == "toon" {
            assert_eq!(m.mean_difference, 0.0);
        } else if m.visibly_different < MIN_VISIBLY_DIFFERENT
            || m.mean_difference < MIN_MEAN_DIFFERENCE
        {
            failures.push(format!(
                "{what}: too close to toon ({:.3} of the object differs by more than \
                 {VISIBLE_STEP}, mean difference {:.2})",
                m.visibly_different, m.mean_difference
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_style_covers_the_object_with_several_tones_and_differs_from_toon() {
    let test = "render_styles";
    if !gpu_available(test) {
        return;
    }
    let dir = std::env::temp_dir().join(format!("bevy_xtoon_render_styles_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary folder");
    let head = shapes::sculpted_head(40);
    check_mesh("head", &head.positions, &head.indices, &dir);
    let cow = shapes::cow_blob(40);
    check_mesh("cow", &cow.positions, &cow.indices, &dir);
    let _ = std::fs::remove_dir_all(&dir);
}
