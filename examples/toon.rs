//! Plain toon shading (Harris 2000): the tone volume's x axis is n·l.
//!
//! `cargo run --release --example toon` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "toon",
        "plain toon: a 1D ramp looked up with n·l",
        StyleScene::Single(shapes::sculpted_head(48)),
        // The style is the only thing this example is about: swap it for another component.
        PlainToon::default(),
    );
}
