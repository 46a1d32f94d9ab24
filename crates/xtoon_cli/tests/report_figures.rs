//! `xtoon report figures` at a reduced size, as CI runs it: every picture is written and
//! every figure's measure holds (the saliency highlight concentrated on the salient fifth
//! of the car, the curvature silhouette's band wider where curvature is high, screen tone
//! kept off the lit side, out-focus alpha falling with depth).
//!
//! Needs `XTOON_MESHES` (skipped without it; `XTOON_GLTF` adds the textured fox to the
//! panel) and a GPU adapter (lavapipe works; skipped without one unless
//! `XTOON_REQUIRE_GPU=1`).

use std::io::Write as _;
use std::path::PathBuf;

use xtoon_cli::report::figures::{FigureSources, write_figures};
use xtoon_dev::render_capture::gpu_available;

/// The size CI renders at: small enough to be quick on lavapipe, large enough that the
/// screen-tone dots and silhouette bands span several pixels.
const CI_SIDE: u32 = 320;

/// The pictures the README and docs/figures/README.md link to.
const LINKED: [&str; 8] = [
    "manga_panel.png",
    "fig10_car.png",
    "fig11_koala.png",
    "fig11_dancing_girl.png",
    "fig13_screen_tone.png",
    "fig14_gradation.png",
    "fig15_out_focus.png",
    "README.md",
];

#[test]
fn every_figure_renders_and_its_measure_holds() {
    let Some(meshes) = std::env::var_os("XTOON_MESHES").map(PathBuf::from) else {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED report figures: set XTOON_MESHES to ../shared/meshes"
        );
        return;
    };
    if !gpu_available("report figures") {
        return;
    }
    let sources = FigureSources {
        meshes,
        gltf: std::env::var_os("XTOON_GLTF").map(PathBuf::from),
    };
    let dir = std::env::temp_dir().join(format!("xtoon_report_figures_{}", std::process::id()));
    let report = write_figures(&dir, &sources, CI_SIDE).unwrap_or_else(|e| panic!("{e}"));
    for measure in &report.measures {
        println!("{measure}");
    }
    for name in LINKED {
        let path = dir.join(name);
        assert!(
            report.written.contains(&path),
            "{name} was not written; wrote {:?}",
            report.written
        );
    }
    let panel = image::open(dir.join("manga_panel.png")).expect("the panel is a PNG");
    assert_eq!(panel.width(), CI_SIDE * 25 / 16);
    // Every figure is measured: the car, both curvature subjects (two measures each), three
    // screen tones (two each) and the out-focus row (two).
    assert_eq!(report.measures.len(), 13, "{:#?}", report.measures);
    let failed: Vec<String> = report
        .measures
        .iter()
        .filter(|m| !m.passed)
        .map(ToString::to_string)
        .collect();
    assert!(
        failed.is_empty(),
        "measures that do not hold:\n{}",
        failed.join("\n")
    );
    let markdown = std::fs::read_to_string(dir.join("README.md")).expect("README written");
    for name in &LINKED[..7] {
        assert!(markdown.contains(name), "the README does not show {name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
