//! Saliency highlight (Byun & Jung eq. 4): z is saliency·(r·l); saliency is computed when the mesh loads.
//!
//! `cargo run --release --example saliency_highlight` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "saliency_highlight",
        "saliency highlight (eq. 4): highlights where the shape is salient",
        StyleScene::Single(shapes::sculpted_head(48)),
        // The style is the only thing this example is about: swap it for another component.
        SaliencyHighlight::default(),
    );
}
