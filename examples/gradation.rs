//! Gradation tone: like screen tone, with gradient images instead of patterns.
//!
//! `cargo run --release --example gradation` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "gradation",
        "gradation tone: gradient images instead of patterns",
        StyleScene::Single(shapes::sculpted_head(48)),
        // The style is the only thing this example is about: swap it for another component.
        GradationTone::default(),
    );
}
