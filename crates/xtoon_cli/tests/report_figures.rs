//! `xtoon report figures --size 320`, as CI runs it: the command exits 0, writes every
//! picture, and prints an `ok` line for every figure's measure (the saliency highlight
//! concentrated on the salient fifth of the car, the curvature silhouette's band wider where
//! curvature is high, screen tone kept off the lit side, out-focus alpha falling with depth
//! as the alpha map says). A measure that does not hold makes the command fail.
//!
//! Needs `XTOON_MESHES` (skipped without it; `XTOON_GLTF` adds the textured fox to the
//! panel) and a GPU adapter (lavapipe works; skipped without one unless
//! `XTOON_REQUIRE_GPU=1`).

mod support;

use std::ffi::OsString;
use std::io::Write as _;
use std::path::Path;

use support::{TempDir, stderr, stdout, xtoon};
use xtoon_dev::render_capture::gpu_available;

/// The size CI renders at: small enough to be quick on lavapipe, large enough that the
/// screen-tone dots and silhouette bands span several pixels.
const CI_SIDE: u32 = 320;

/// The pictures the README and docs/figures/README.md link to.
const LINKED: [&str; 7] = [
    "manga_panel.png",
    "fig10_car.png",
    "fig11_koala.png",
    "fig11_dancing_girl.png",
    "fig13_screen_tone.png",
    "fig14_gradation.png",
    "fig15_out_focus.png",
];

/// Measures per run: the car, two for each curvature subject, two for each of the three
/// screen tones, two for the out-focus row.
const MEASURES: usize = 13;

/// `report figures --out-dir <out> --size <size>`.
fn figures_args(out: &Path, size: &str) -> Vec<OsString> {
    vec![
        "report".into(),
        "figures".into(),
        "--out-dir".into(),
        out.as_os_str().to_owned(),
        "--size".into(),
        size.into(),
    ]
}

#[test]
fn every_figure_renders_and_its_measure_holds() {
    if std::env::var_os("XTOON_MESHES").is_none() {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED report figures: set XTOON_MESHES to ../shared/meshes"
        );
        return;
    }
    if !gpu_available("report figures") {
        return;
    }
    let dir = TempDir::new("report_figures");
    let out = dir.path("figures");
    let size = CI_SIDE.to_string();
    let run = xtoon(&figures_args(&out, &size));
    let printed = stdout(&run);
    println!("{printed}");
    assert!(
        run.status.success(),
        "report figures failed:\n{printed}\n{}",
        stderr(&run)
    );
    let measures: Vec<&str> = printed
        .lines()
        .filter(|l| l.starts_with("ok ") || l.starts_with("FAIL "))
        .collect();
    assert_eq!(measures.len(), MEASURES, "{printed}");
    assert!(measures.iter().all(|l| l.starts_with("ok ")), "{printed}");
    for name in LINKED {
        assert!(out.join(name).is_file(), "{name} was not written");
    }
    let panel = image::open(out.join("manga_panel.png")).expect("the panel is a PNG");
    assert_eq!(panel.width(), CI_SIDE * 25 / 16);
    let markdown = std::fs::read_to_string(out.join("README.md")).expect("README written");
    for name in LINKED {
        assert!(markdown.contains(name), "the README does not show {name}");
    }
    // The measures table records every measure as holding.
    assert_eq!(markdown.matches("| ok |").count(), MEASURES, "{markdown}");
}

#[test]
fn a_size_below_the_minimum_is_a_usage_error() {
    let dir = TempDir::new("report_figures_small");
    let out = dir.path("figures");
    let run = xtoon(&figures_args(&out, "64"));
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(stderr(&run).contains("--size"), "{}", stderr(&run));
    // `--size` belongs to the figures report only.
    let run = xtoon(&["report", "curvature", "--size", "512"]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
}
