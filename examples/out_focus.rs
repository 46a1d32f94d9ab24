//! Out-focusing (Byun & Jung eq. 7): z is (n·v)/D + D; the alpha map makes silhouettes transparent, more so with depth.
//!
//! `cargo run --release --example out_focus` (add `-- --screenshot out.png` to render offscreen).

use bevy::prelude::*;
use bevy_xtoon::prelude::*;
use xtoon_dev::showcase::{StyleScene, run_style_example};

fn main() {
    run_style_example(
        "out_focus",
        "out-focusing (eq. 7): silhouettes fade and thicken with depth",
        // Three copies, near to far, so the depth axis has something to show.
        StyleScene::DepthRow,
        // far = 16 puts the three knots at D ≈ 0.28, 0.53 and 0.78.
        OutFocusing {
            far: 16.0,
            ..default()
        },
    );
}
