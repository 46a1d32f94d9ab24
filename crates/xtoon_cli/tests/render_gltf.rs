//! `xtoon render` on glTF scenes: the real game assets of `XTOON_GLTF` (CI:
//! `../shared/gltf`) loaded through Bevy's glTF loader, framed whole, posed by
//! `--animation`/`--time`, and one-line errors for names and arguments that do not fit.
//!
//! The renders need a GPU adapter (lavapipe works); without one they are skipped with a
//! note, unless `XTOON_REQUIRE_GPU=1`. Without `XTOON_GLTF` the tests on those files are
//! skipped with a note. Each render is 256 × 256, a second or two on lavapipe.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use image::RgbaImage;

mod support;

use support::{TempDir, stderr, xtoon};

const SIDE: u32 = 256;

/// A channel differing from the background by more than this (of 255) is the model's.
const BACKGROUND_TOLERANCE: u8 = 12;

/// `$XTOON_GLTF/<name>`, or `None` (with a note) when the variable is unset.
fn shared_gltf(name: &str, test: &str) -> Option<PathBuf> {
    match std::env::var_os("XTOON_GLTF").filter(|dir| !dir.is_empty()) {
        Some(dir) => Some(PathBuf::from(dir).join(name)),
        None => {
            eprintln!("note: XTOON_GLTF is not set; skipping {test}");
            None
        }
    }
}

/// `xtoon render <scene> --style toon --out <out> --size 256x256 <extra>`: the picture, or
/// `None` when there is no GPU adapter (a failure under `XTOON_REQUIRE_GPU=1`).
fn render(scene: &Path, out: &Path, extra: &[&str]) -> Option<RgbaImage> {
    let size = format!("{SIDE}x{SIDE}");
    let mut args = vec![
        OsStr::new("render"),
        scene.as_os_str(),
        OsStr::new("--style"),
        OsStr::new("toon"),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--size"),
        OsStr::new(&size),
    ];
    args.extend(extra.iter().map(OsStr::new));
    let run = xtoon(&args);
    let message = stderr(&run);
    if !run.status.success() && message.contains("no GPU adapter") {
        assert!(
            !xtoon_dev::render_capture::gpu_required(),
            "XTOON_REQUIRE_GPU=1 but: {message}"
        );
        eprintln!("note: no GPU adapter ({message}); skipping");
        return None;
    }
    assert!(run.status.success(), "{}: {message}", scene.display());
    let picture = image::open(out).expect("a PNG").to_rgba8();
    assert_eq!(picture.dimensions(), (SIDE, SIDE), "{}", scene.display());
    Some(picture)
}

/// Which pixels show the model: those differing from the background, the colour of the
/// four corners (which must agree: a model in a corner is not framed).
fn model_mask(picture: &RgbaImage) -> Vec<bool> {
    let (w, h) = picture.dimensions();
    let background = picture.get_pixel(0, 0).0;
    for (x, y) in [(w - 1, 0), (0, h - 1), (w - 1, h - 1)] {
        assert_eq!(
            picture.get_pixel(x, y).0,
            background,
            "the corners must all be background"
        );
    }
    picture
        .pixels()
        .map(|p| {
            p.0.iter()
                .zip(background)
                .take(3)
                .any(|(a, b)| a.abs_diff(b) > BACKGROUND_TOLERANCE)
        })
        .collect()
}

/// The model's bounding box in pixels: (min x, min y, max x, max y).
fn model_box(mask: &[bool], width: u32) -> Option<(u32, u32, u32, u32)> {
    mask.iter()
        .enumerate()
        .filter(|(_, covered)| **covered)
        .map(|(i, _)| (i as u32 % width, i as u32 / width))
        .fold(None, |bounds, (x, y)| {
            Some(match bounds {
                None => (x, y, x, y),
                Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
            })
        })
}

/// The whole model is in the frame and fills a plausible part of it: its box spans at
/// least 30 % of the frame's smaller side one way and 10 % the other, keeps a margin from
/// every edge, and the model covers at least 2 % of the frame. `xtoon render` scales the
/// scene's bounding-box diagonal to 2, seen from 3.1 away, so a model spans at most about
/// 80 % of the frame's height; measured at 256 × 256: the fox seen head-on (its default
/// view) 38 × 103 pixels, 3.8 % of the frame, the helmet 109 × 210, 17 %.
fn assert_framed(picture: &RgbaImage, what: &str) {
    let (w, h) = picture.dimensions();
    let mask = model_mask(picture);
    let (x0, y0, x1, y1) = model_box(&mask, w).unwrap_or_else(|| panic!("{what}: nothing drawn"));
    let (bw, bh) = ((x1 - x0 + 1) as f32, (y1 - y0 + 1) as f32);
    let covered = mask.iter().filter(|c| **c).count() as f32 / mask.len() as f32;
    eprintln!(
        "{what}: box {bw} × {bh} at ({x0}, {y0}), {:.1} % of the frame",
        covered * 100.0
    );
    let side = w.min(h) as f32;
    assert!(
        bw.max(bh) >= 0.3 * side && bw.min(bh) >= 0.1 * side,
        "{what}: the model's box {bw} × {bh} is too small for a {w} × {h} frame"
    );
    let margin = 2;
    assert!(
        x0 >= margin && y0 >= margin && x1 < w - margin && y1 < h - margin,
        "{what}: the model ({x0}, {y0})–({x1}, {y1}) touches the frame's edge"
    );
    assert!(
        covered >= 0.02,
        "{what}: the model covers only {:.1} % of the frame",
        covered * 100.0
    );
}

#[test]
fn fox_is_framed_and_its_walk_moves_the_silhouette() {
    let test = "fox_is_framed_and_its_walk_moves_the_silhouette";
    let Some(fox) = shared_gltf("Fox.glb", test) else {
        return;
    };
    let dir = TempDir::new("fox");
    let Some(rest) = render(&fox, &dir.path("rest.png"), &[]) else {
        return;
    };
    assert_framed(&rest, "Fox.glb in its file pose");

    // From its sunlit side, where the legs' swing shows.
    let walk = |time: &str| {
        render(
            &fox,
            &dir.path(&format!("walk-{time}.png")),
            &["--animation", "Walk", "--time", time, "--eye=-3.1,0.35,0"],
        )
        .expect("the adapter was there a moment ago")
    };
    let early = walk("0.0");
    let later = walk("0.4");
    assert_framed(&early, "Fox.glb walking at 0.0 s, from the side");
    assert_framed(&later, "Fox.glb walking at 0.4 s, from the side");
    // A pose is a silhouette of its own: a share of the model's pixels changes between the
    // two times (legs, tail, head). Both pictures follow the same framing rule, so only the
    // pose moves them. Measured on lavapipe: 41 % of the pixels either covers.
    let (a, b) = (model_mask(&early), model_mask(&later));
    let changed = a.iter().zip(&b).filter(|(a, b)| a != b).count();
    let union = a.iter().zip(&b).filter(|(a, b)| **a || **b).count();
    let share = changed as f32 / union.max(1) as f32;
    eprintln!(
        "Walk at 0.0 s and 0.4 s: {:.1} % of the model's pixels differ",
        share * 100.0
    );
    assert!(
        share >= 0.05,
        "Walk at 0.0 s and 0.4 s differ in only {:.1} % of the model's pixels",
        share * 100.0
    );
    // The same time twice is the same picture: the pose does not depend on load time.
    let again = walk("0.4");
    assert_eq!(
        model_mask(&again),
        b,
        "Walk at 0.4 s rendered twice differs"
    );
}

#[test]
fn flight_helmet_is_framed() {
    let test = "flight_helmet_is_framed";
    let Some(helmet) = shared_gltf("FlightHelmet/FlightHelmet.gltf", test) else {
        return;
    };
    let dir = TempDir::new("helmet");
    if let Some(picture) = render(&helmet, &dir.path("helmet.png"), &[]) {
        assert_framed(&picture, "FlightHelmet.gltf");
    }
}

#[test]
fn an_unknown_animation_is_one_line_listing_the_files_animations() {
    let test = "an_unknown_animation_is_one_line_listing_the_files_animations";
    let Some(fox) = shared_gltf("Fox.glb", test) else {
        return;
    };
    let dir = TempDir::new("unknown");
    let out = dir.path("never.png");
    let run = xtoon(&[
        OsStr::new("render"),
        fox.as_os_str(),
        OsStr::new("--style"),
        OsStr::new("toon"),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--size"),
        OsStr::new("64x64"),
        OsStr::new("--animation"),
        OsStr::new("Jump"),
    ]);
    let err = stderr(&run);
    if err.contains("no GPU adapter") {
        assert!(
            !xtoon_dev::render_capture::gpu_required(),
            "XTOON_REQUIRE_GPU=1 but: {err}"
        );
        eprintln!("note: no GPU adapter; skipping {test}");
        return;
    }
    assert_eq!(run.status.code(), Some(1), "{err}");
    // The graphics stack may print lines of its own (lavapipe without XDG_RUNTIME_DIR).
    let ours: Vec<&str> = err.lines().filter(|l| l.starts_with("xtoon:")).collect();
    assert_eq!(ours.len(), 1, "one line: {err:?}");
    for named in ["Fox.glb", "Jump", "Survey", "Walk", "Run"] {
        assert!(ours[0].contains(named), "the error names {named}: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "no picture for a failed render");
}

/// Posing arguments that cannot apply are usage errors (status 2), before any file is read
/// or any renderer started.
#[test]
fn posing_arguments_that_do_not_apply_are_usage_errors() {
    let cases: [(&[&str], &str); 4] = [
        (&["model.obj", "--animation", "Walk"], "--animation"),
        (&["model.glb", "--time", "0.4"], "--time"),
        (&["model.glb", "--animation", "Walk", "--time=-1"], "--time"),
        (
            &["model.glb", "--animation", "Walk", "--time", "soon"],
            "--time",
        ),
    ];
    for (extra, culprit) in cases {
        let mut args = vec!["render"];
        args.extend_from_slice(extra);
        args.extend(["--style", "toon", "--out", "never.png"]);
        let run = xtoon(&args);
        let err = stderr(&run);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err:?}");
        assert!(err.contains(culprit), "{args:?} names {culprit}: {err}");
    }
}

/// Pixels as dark as the default ink (sRGB 0.06, 0.05, 0.05: about 15 of 255), which the
/// toon ramp's darkest band (and the background) are not.
fn ink_pixels(picture: &RgbaImage) -> usize {
    picture
        .pixels()
        .filter(|p| p.0[3] > 0 && p.0[..3].iter().all(|&c| c < 32))
        .count()
}

#[test]
fn the_walking_fox_is_inked_with_lines_and_not_without() {
    let test = "the_walking_fox_is_inked_with_lines_and_not_without";
    let Some(fox) = shared_gltf("Fox.glb", test) else {
        return;
    };
    let dir = TempDir::new("fox-lines");
    let pose = ["--animation", "Walk", "--time", "0.4"];
    let with = |extra: &str, name: &str| {
        let mut args = pose.to_vec();
        args.push(extra);
        render(&fox, &dir.path(name), &args)
    };
    let (Some(plain), Some(weighted), Some(none)) = (
        with("--lines", "lines.png"),
        with("--lines=curvature", "weighted.png"),
        with("--no-lines", "none.png"),
    ) else {
        return;
    };
    let (plain, weighted, none) = (ink_pixels(&plain), ink_pixels(&weighted), ink_pixels(&none));
    eprintln!("ink pixels: --lines {plain}, --lines=curvature {weighted}, --no-lines {none}");
    // The fox's own dark texture (eyes, nose, paws) counts in all three; its outline, a
    // few hundred pixels long in a 256-pixel frame, only with lines.
    assert!(
        plain >= none + 400,
        "{plain} ink-dark pixels with --lines, {none} without"
    );
    assert!(
        weighted >= none + 300,
        "{weighted} ink-dark pixels with --lines=curvature, {none} without"
    );
}

#[test]
fn a_bad_lines_value_is_a_usage_error() {
    let run = xtoon(&[
        "render",
        "mesh.obj",
        "--style",
        "toon",
        "--out",
        "x.png",
        "--lines=thick",
    ]);
    assert_eq!(run.status.code(), Some(2));
    let err = stderr(&run);
    assert!(err.contains("--lines") && err.contains("thick"), "{err}");
}
