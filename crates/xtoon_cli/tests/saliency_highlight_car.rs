//! The paper's Fig. 10 subject, measured: on the Lamborghini, `saliency-highlight` puts its
//! highlights on more salient surface than the ordinary `xtoon-highlight` does under the same
//! light and camera.
//!
//! Three renders of `../shared/meshes/lamborghini_huracan_gt3.obj` from one three-quarter
//! view: the two highlight styles, and the saliency itself (the saliency debug view with a
//! grey ramp along z, so each pixel's grey level is the saliency the styles shaded with).
//! Highlight pixels are the pure white both presets paint over their 0.80 lit grey. Needs
//! `XTOON_MESHES` (skipped without it) and a GPU adapter (lavapipe works; skipped without
//! one unless `XTOON_REQUIRE_GPU=1`).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use bevy::prelude::*;
use bevy_xtoon::volume::ToneVolume;
use xtoon_cli::render::render_styled_mesh;
use xtoon_dev::render_capture::gpu_available;
use xtoon_dev::showcase::{load_mesh_file, style_preset};

const SIDE: u32 = 480;

/// A three-quarter view from above (the car is y-up, its length along the x = z diagonal).
const EYE: Vec3 = Vec3::new(0.0, 0.55, 1.45);

/// A highlight pixel: every channel at least this (of 255). The lit tone under the
/// highlights is 204; MSAA blends at the highlight edges fall between.
const HIGHLIGHT_MIN: u8 = 245;

/// What the issue asks: the saliency under the saliency highlights at least twice that
/// under the ordinary ones.
const MIN_RATIO: f64 = 2.0;

fn car() -> Option<PathBuf> {
    let Some(dir) = std::env::var_os("XTOON_MESHES") else {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED saliency highlight on the car: set XTOON_MESHES to ../shared/meshes"
        );
        return None;
    };
    Some(PathBuf::from(dir).join("lamborghini_huracan_gt3.obj"))
}

/// Grey level = z: 256 slices, each one sRGB byte, so a pixel's grey byte is the z the
/// material looked up (times 255), whatever x and y are.
fn grey_ramp_along_z() -> Image {
    let texels = (0..=255u8).map(|z| [z, z, z, 255]).collect();
    ToneVolume::new(1, 1, 256, texels)
        .expect("a valid volume")
        .to_image()
}

fn render(mesh: &Mesh, preset: &str, volume: Option<Image>, out: &Path) -> Vec<[u8; 4]> {
    let style = style_preset(preset).unwrap_or_else(|e| panic!("{e}"));
    render_styled_mesh(
        mesh.clone(),
        &style,
        volume,
        UVec2::splat(SIDE),
        EYE,
        None,
        out,
    )
    .unwrap_or_else(|e| panic!("{preset}: {e}"));
    let picture = image::open(out)
        .unwrap_or_else(|e| panic!("{}: {e}", out.display()))
        .to_rgba8();
    picture.pixels().map(|p| p.0).collect()
}

/// Mean saliency (grey of `saliency`, in [0, 1]) over the highlight pixels of `styled`, and
/// how many there are.
fn saliency_under_highlights(styled: &[[u8; 4]], saliency: &[[u8; 4]]) -> (f64, usize) {
    let (sum, count) = styled
        .iter()
        .zip(saliency)
        .filter(|(pixel, _)| pixel[..3].iter().all(|&c| c >= HIGHLIGHT_MIN))
        .fold((0.0, 0usize), |(sum, count), (_, s)| {
            (sum + s[0] as f64 / 255.0, count + 1)
        });
    (sum / count.max(1) as f64, count)
}

#[test]
fn saliency_highlights_land_on_salient_parts_of_the_car() {
    let Some(path) = car() else { return };
    if !gpu_available("saliency highlight on the car") {
        return;
    }
    let mesh = load_mesh_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("xtoon_car_highlight_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");

    let saliency = render(
        &mesh,
        "debug-saliency",
        Some(grey_ramp_along_z()),
        &dir.join("saliency.png"),
    );
    let ordinary = render(&mesh, "xtoon-highlight", None, &dir.join("ordinary.png"));
    let salient = render(&mesh, "saliency-highlight", None, &dir.join("salient.png"));

    let covered = saliency.iter().filter(|p| p[3] > 0 && p[0] > 0).count();
    let (ordinary_mean, ordinary_count) = saliency_under_highlights(&ordinary, &saliency);
    let (salient_mean, salient_count) = saliency_under_highlights(&salient, &saliency);
    println!(
        "car: {covered} pixels with saliency > 0; ordinary highlight {ordinary_count} pixels, \
         mean saliency {ordinary_mean:.3}; saliency highlight {salient_count} pixels, mean \
         saliency {salient_mean:.3} ({:.2}x); pictures in {}",
        salient_mean / ordinary_mean.max(1e-9),
        dir.display()
    );
    // Both styles must draw highlights at all, or the ratio means nothing.
    let floor = (SIDE * SIDE) as usize / 1000;
    assert!(
        ordinary_count >= floor,
        "xtoon-highlight drew {ordinary_count} pixels"
    );
    assert!(
        salient_count >= floor,
        "saliency-highlight drew {salient_count} pixels"
    );
    assert!(
        salient_mean >= MIN_RATIO * ordinary_mean,
        "saliency under the saliency highlights {salient_mean:.3}, under the ordinary ones \
         {ordinary_mean:.3}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
