//! Curvature silhouette (Byun & Jung eq. 5): z is curvature·(n·v); curvature is computed when the mesh loads.
//!
//! `cargo run --release --example curvature_silhouette` (add `-- --screenshot out.png` to render offscreen).

use bevy_xtoon::geometry::shapes;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "curvature_silhouette",
        "curvature silhouette (eq. 5): silhouettes thicken where the surface bends",
        StyleScene::Single(shapes::cow_blob(48)),
        // The style is the only thing this example is about: swap it for another component.
        CurvatureSilhouette::default(),
    );
}
