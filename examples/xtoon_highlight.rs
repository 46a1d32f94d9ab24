//! X-Toon highlight: y is the reflection term, so highlights are shaped by the texture.
//!
//! `cargo run --release --example xtoon_highlight` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "xtoon_highlight",
        "X-Toon highlight: y is reflection·view",
        StyleScene::Single(shapes::torus_knot(2, 3, 0.22, 256, 32)),
        // The style is the only thing this example is about: swap it for another component.
        XToonHighlight::default(),
    );
}
