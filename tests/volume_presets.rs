//! Behaviour of the procedural presets along their documented axes.

use bevy::math::{Vec3, Vec4};
use bevy_xtoon::volume::{
    MAX_VOLUME_DIMENSION, Preset, SHADOW_TONE_SLICES, ToneVolume, VolumeAddress, VolumeFilter,
    decode_texel, write_preset_sheets, write_presets,
};

fn luminance(c: Vec4) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

fn mean_slice_intensity(volume: &ToneVolume, z: u32) -> f32 {
    let mut sum = 0.0;
    for y in 0..volume.height() {
        for x in 0..volume.width() {
            sum += luminance(decode_texel(volume.texel(x, y, z).expect("in range")));
        }
    }
    sum / (volume.width() * volume.height()) as f32
}

const SCREEN_TONES: [Preset; 6] = [
    Preset::HalftoneDots,
    Preset::ToneLines,
    Preset::CrossHatching,
    Preset::HalftoneDotsFullRange,
    Preset::ToneLinesFullRange,
    Preset::CrossHatchingFullRange,
];

const SHADOW_SIDE_TONES: [Preset; 3] = [
    Preset::HalftoneDots,
    Preset::ToneLines,
    Preset::CrossHatching,
];

/// Slices `0..slices` of `volume` have mean intensity `target(z)` (within 0.02), rising.
fn assert_calibrated(
    preset: Preset,
    volume: &ToneVolume,
    slices: u32,
    target: impl Fn(u32) -> f32,
) {
    let mut previous = -1.0;
    for z in 0..slices {
        let mean = mean_slice_intensity(volume, z);
        let target = target(z);
        assert!(
            (mean - target).abs() < 0.02,
            "{} slice {z}: mean intensity {mean}, expected {target}",
            preset.name()
        );
        assert!(
            mean > previous,
            "{} is not denser as it gets darker",
            preset.name()
        );
        previous = mean;
    }
}

#[test]
fn shadow_side_screen_tones_leave_the_lit_side_paper() {
    for preset in SHADOW_SIDE_TONES {
        let volume = preset.volume();
        assert_calibrated(preset, &volume, SHADOW_TONE_SLICES, |z| {
            0.35 + 0.3 * z as f32 / (SHADOW_TONE_SLICES - 1) as f32
        });
        for z in SHADOW_TONE_SLICES..volume.depth() {
            let mean = mean_slice_intensity(&volume, z);
            assert!(
                mean > 0.999,
                "{} slice {z} (lit side) carries tone: mean intensity {mean}",
                preset.name()
            );
        }
        // The lit side from n·l = 0.35 on samples paper only, however the slices blend.
        for n_dot_l in [0.35, 0.5, 0.8, 1.0] {
            let sampled = volume.sample(Vec3::new(0.3, 0.7, n_dot_l));
            assert!(
                luminance(sampled) > 0.999,
                "{} at n·l {n_dot_l}: {sampled}",
                preset.name()
            );
        }
    }
}

#[test]
fn full_range_screen_tones_darken_toward_z_zero_with_calibrated_coverage() {
    for preset in SCREEN_TONES[3..].iter().copied() {
        let volume = preset.volume();
        let slices = volume.depth();
        assert_calibrated(preset, &volume, slices, |z| z as f32 / (slices - 1) as f32);
        assert!(
            mean_slice_intensity(&volume, 0) < 0.01,
            "{} z=0 is not solid",
            preset.name()
        );
        assert!(
            mean_slice_intensity(&volume, slices - 1) > 0.99,
            "{} z=1 is not empty",
            preset.name()
        );
    }
}

#[test]
fn screen_tones_tile_seamlessly() {
    for preset in SCREEN_TONES {
        let volume = preset.volume();
        assert_eq!(
            volume.address(),
            [
                VolumeAddress::Repeat,
                VolumeAddress::Repeat,
                VolumeAddress::Clamp
            ]
        );
        let (w, h) = (volume.width(), volume.height());
        for z in [4, 8, 11] {
            let column_step = |a: u32, b: u32| -> f32 {
                (0..h)
                    .map(|y| {
                        let ta = decode_texel(volume.texel(a, y, z).expect("in range"));
                        let tb = decode_texel(volume.texel(b, y, z).expect("in range"));
                        (luminance(ta) - luminance(tb)).abs()
                    })
                    .sum::<f32>()
                    / h as f32
            };
            let interior = (0..w - 1)
                .map(|x| column_step(x, x + 1))
                .fold(0.0, f32::max);
            let seam = column_step(w - 1, 0);
            assert!(
                seam <= interior + 1e-6,
                "{} slice {z}: seam step {seam} exceeds interior steps {interior}",
                preset.name()
            );
        }
        // Repeat addressing: a tile later, the same sample.
        let p = Vec3::new(0.31, 0.77, 0.5);
        let shifted = p + Vec3::new(1.0, -2.0, 0.0);
        assert!(
            (volume.sample(p) - volume.sample(shifted))
                .abs()
                .max_element()
                < 1e-5
        );
    }
}

#[test]
fn toon_ramp_has_hard_bands_at_its_texel_edges() {
    let volume = Preset::ToonRamp.volume();
    assert_eq!(volume.filter(), VolumeFilter::Nearest);
    assert_eq!(
        (volume.width(), volume.height(), volume.depth()),
        (16, 1, 1)
    );
    let at = |x: f32| luminance(volume.sample(Vec3::new(x, 0.5, 0.5)));
    let (shadow, mid, lit) = (at(0.25), at(0.6), at(0.9));
    assert!(shadow < mid && mid < lit, "{shadow} {mid} {lit}");
    assert_eq!(at(0.4999), shadow);
    assert_eq!(at(0.5001), mid);
    assert_eq!(at(0.7499), mid);
    assert_eq!(at(0.7501), lit);
    assert!((lit - 1.0).abs() < 1e-6);
}

#[test]
fn saliency_highlight_grows_with_saliency() {
    let volume = Preset::SaliencyHighlight.volume();
    let at = |x, y, z| luminance(volume.sample(Vec3::new(x, y, z)));
    let shadow = at(0.25, 0.3, 0.5);
    // No saliency: no highlight, even in the mirror direction.
    assert!((at(0.25, 0.99, 0.0) - shadow).abs() < 0.01);
    // Full saliency: a white highlight reaching down to y ≈ 0.45.
    assert!(at(0.25, 0.9, 1.0) > 0.99);
    assert!(at(0.25, 0.6, 1.0) > 0.99);
    assert!((at(0.25, 0.35, 1.0) - shadow).abs() < 0.01);
}

#[test]
fn curvature_silhouette_thickens_with_curvature() {
    let volume = Preset::CurvatureSilhouette.volume();
    let at = |x, y, z| luminance(volume.sample(Vec3::new(x, y, z)));
    let ink = at(0.9, 0.02, 0.0);
    assert!(ink < 0.01, "silhouette at n·v ≈ 0 must be ink, got {ink}");
    // n·v = 0.25: flat (κ = 0, z = 0) is shaded, curved (κ = 1, z = n·v) is inked.
    assert!(at(0.9, 0.25, 0.0) > 0.99);
    assert!(at(0.9, 0.25, 0.25) < 0.01);
}

#[test]
fn out_focus_band_thickens_with_depth() {
    let volume = Preset::OutFocus.volume();
    let alpha = |n_dot_v: f32, depth: f32| {
        let z = (n_dot_v / depth + depth).min(1.0);
        volume.sample(Vec3::new(0.8, depth, z)).w
    };
    // n·v = 0.06 is opaque near, transparent farther away.
    assert!(alpha(0.06, 0.2) > 0.95, "{}", alpha(0.06, 0.2));
    assert!(alpha(0.06, 0.5) < 0.05, "{}", alpha(0.06, 0.5));
    // The transparent band (alpha < 0.5) measured in n·v widens with every depth step.
    let band = |depth: f32| {
        (0..200)
            .map(|i| i as f32 / 800.0)
            .take_while(|&nv| alpha(nv, depth) < 0.5)
            .count()
    };
    let widths: Vec<usize> = [0.15, 0.3, 0.45, 0.6].into_iter().map(band).collect();
    assert!(
        widths.windows(2).all(|w| w[0] < w[1]),
        "band widths {widths:?}"
    );
    // RGB is a depth texture: contrast along n·l fades with depth.
    let contrast = |depth: f32| {
        luminance(volume.sample(Vec3::new(0.95, depth, 1.0)))
            - luminance(volume.sample(Vec3::new(0.05, depth, 1.0)))
    };
    assert!(contrast(0.05) > 2.0 * contrast(0.95));
}

#[test]
fn classic_xtoon_textures_follow_their_axes() {
    let depth = Preset::XToonDepth.volume();
    let at = |v: &ToneVolume, x, y| luminance(v.sample(Vec3::new(x, y, 0.5)));
    let near_contrast = at(&depth, 0.95, 0.0) - at(&depth, 0.05, 0.0);
    let far_contrast = at(&depth, 0.95, 1.0) - at(&depth, 0.05, 1.0);
    assert!(
        near_contrast > 0.8 && far_contrast < 0.3,
        "{near_contrast} {far_contrast}"
    );

    let backlight = Preset::XToonBacklight.volume();
    assert!(at(&backlight, 0.1, 0.05) > 0.99, "rim on the shadow side");
    assert!(at(&backlight, 0.1, 0.6) < 0.15);

    let highlight = Preset::XToonHighlight.volume();
    assert!(at(&highlight, 0.1, 0.95) > 0.99);
    assert!(at(&highlight, 0.1, 0.5) < 0.15);
    // 2D textures: one slice, so z does not matter.
    for volume in [&depth, &backlight, &highlight] {
        assert_eq!(volume.depth(), 1);
    }
}

#[test]
fn gradation_slides_from_dark_to_light() {
    let volume = Preset::Gradation.volume();
    let slices = volume.depth();
    for z in 0..slices {
        let mean = mean_slice_intensity(&volume, z);
        let target = z as f32 / (slices - 1) as f32;
        assert!(
            (mean - target).abs() < 0.02,
            "slice {z}: {mean} vs {target}"
        );
    }
    let middle = Vec3::new(0.5, 0.0, 0.5);
    let top = luminance(volume.sample(middle));
    let bottom = luminance(volume.sample(middle + Vec3::Y));
    assert!(top > 0.9 && bottom < 0.1, "top {top}, bottom {bottom}");
    assert_eq!(volume.address(), [VolumeAddress::Clamp; 3]);
}

#[test]
fn presets_are_named_uniquely_and_fit_the_device() {
    let mut names: Vec<&str> = Preset::ALL.iter().map(|p| p.name()).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), Preset::ALL.len());
    for preset in Preset::ALL {
        assert_eq!(Preset::from_name(preset.name()), Some(preset));
        let v = preset.volume();
        assert!(v.width().max(v.height()).max(v.depth()) <= MAX_VOLUME_DIMENSION);
    }
    assert_eq!(Preset::from_name("nope"), None);
}

#[test]
fn writers_report_every_file_they_write() {
    let dir = std::env::temp_dir().join(format!("bevy_xtoon_presets_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let written = write_presets(&dir.join("assets")).expect("write presets");
    assert_eq!(written.len(), 2 * Preset::ALL.len());
    let sheets = write_preset_sheets(&dir.join("docs")).expect("write sheets");
    assert_eq!(sheets.len(), Preset::ALL.len());
    for path in written.iter().chain(&sheets) {
        assert!(path.is_file(), "{} was not written", path.display());
    }
    // A contact sheet of the 16-slice halftone: 8 cells per row, 2 rows.
    let sheet = image::open(dir.join("docs/halftone_dots.png")).expect("sheet PNG");
    assert_eq!(
        (sheet.width(), sheet.height()),
        (8 * 128 + 9 * 8, 2 * 128 + 3 * 8)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
