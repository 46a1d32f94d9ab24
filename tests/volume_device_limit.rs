//! A tone volume over the device's 3D texture limit is rejected when it loads, with an error
//! naming the file and the limit; one at the limit loads. (No GPU: the limit is set as
//! `ToneVolumePlugin` sets it from a WebGL2 device, 256; `render_webgl2` checks that a real
//! device limited to WebGL2 gives that value.)

use std::path::PathBuf;
use std::time::{Duration, Instant};

use bevy::asset::{AssetPlugin, AssetServer, Assets, Handle, LoadState};
use bevy::image::Image;
use bevy::prelude::*;
use bevy_xtoon::volume::{ToneVolume, ToneVolumeLimit, ToneVolumePlugin};

const WAIT: Duration = Duration::from_secs(10);

/// WebGL2's `max_texture_dimension_3d`.
const WEBGL2_3D_LIMIT: u32 = 256;

fn temp_assets(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "bevy_xtoon_volume_limit_{}_{tag}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp asset dir");
    dir
}

/// A headless app loading from `root` with the volume limit a WebGL2 device gives.
fn app(root: &std::path::Path) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: root.to_string_lossy().into_owned(),
            watch_for_changes_override: Some(false),
            ..default()
        },
    ))
    .init_asset::<Image>()
    .insert_resource(ToneVolumeLimit::new(WEBGL2_3D_LIMIT))
    .add_plugins(ToneVolumePlugin);
    app.finish();
    app.cleanup();
    app
}

/// Loads `file`; the image, or the load error's text.
fn load(app: &mut App, file: &str) -> Result<Image, String> {
    let handle: Handle<Image> = app.world().resource::<AssetServer>().load(file.to_owned());
    let start = Instant::now();
    while start.elapsed() < WAIT {
        app.update();
        if let Some(image) = app.world().resource::<Assets<Image>>().get(&handle) {
            return Ok(image.clone());
        }
        if let LoadState::Failed(error) = app.world().resource::<AssetServer>().load_state(&handle)
        {
            return Err(error.to_string());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("{file} neither loaded nor failed within {WAIT:?}");
}

/// A volume `depth` slices deep, 2×2 texels each.
fn volume(depth: u32) -> ToneVolume {
    ToneVolume::new(2, 2, depth, vec![[200, 40, 40, 255]; 4 * depth as usize]).expect("valid")
}

#[test]
fn a_volume_over_the_device_limit_is_rejected_naming_the_file_and_the_limit() {
    let root = temp_assets("over");
    volume(WEBGL2_3D_LIMIT + 1)
        .save(&root.join("deep.tone"))
        .expect("save");
    volume(WEBGL2_3D_LIMIT)
        .save(&root.join("fits.tone"))
        .expect("save");
    let mut app = app(&root);
    assert_eq!(
        app.world().resource::<ToneVolumeLimit>().max_dimension(),
        WEBGL2_3D_LIMIT
    );

    let error = load(&mut app, "deep.tone").expect_err("257 slices exceed WebGL2's 256");
    assert!(
        error.contains("deep.tone") && error.contains("limit of 256") && error.contains("2x2x257"),
        "{error}"
    );

    let image = load(&mut app, "fits.tone").expect("256 slices fit");
    assert_eq!(image.texture_descriptor.size.depth_or_array_layers, 256);
    let _ = std::fs::remove_dir_all(&root);
}
