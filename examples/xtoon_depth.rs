//! X-Toon level of abstraction: y is depth, so detail fades with distance.
//!
//! `cargo run --release --example xtoon_depth` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "xtoon_depth",
        "X-Toon depth: detail fades with distance",
        // Three copies, near to far, so the depth axis has something to show.
        StyleScene::DepthRow,
        XToonDepth::default(),
    );
}
