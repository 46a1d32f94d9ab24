//! Screen tone (Byun & Jung eq. 6): x, y are screen coordinates within a tile, z the tone level.
//!
//! `cargo run --release --example screen_tone` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "screen_tone",
        "screen tone (eq. 6): halftone dots, denser where darker",
        StyleScene::Single(shapes::cow_blob(48)),
        // The style is the only thing this example is about: swap it for another component.
        ScreenTone::default(),
    );
}
