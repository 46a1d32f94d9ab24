//! X-Toon near-silhouette / backlight: y is n·v, so a rim appears at grazing angles.
//!
//! `cargo run --release --example xtoon_backlight` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "xtoon_backlight",
        "X-Toon backlight: a rim where n·v is small",
        StyleScene::Single(shapes::sculpted_head(48)),
        // The style is the only thing this example is about: swap it for another component.
        XToonBacklight::default(),
    );
}
