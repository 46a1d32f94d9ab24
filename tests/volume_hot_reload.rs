//! The Bevy asset loader: loading, failure reporting, and hot reload of repainted PNGs.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use bevy::asset::{AssetEvent, AssetPlugin, AssetServer, Assets, Handle, LoadState};
use bevy::ecs::message::MessageReader;
use bevy::image::Image;
use bevy::prelude::*;
use bevy_xtoon::volume::{ToneVolume, ToneVolumePlugin, VolumeAddress, VolumeFilter};
use image::{Rgba, RgbaImage};

/// Longest wait for the asset server or the file watcher.
const WAIT: Duration = Duration::from_secs(10);

fn temp_assets(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "bevy_xtoon_volume_loader_{}_{tag}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp asset dir");
    // The watcher reports canonical paths; give Bevy the canonical root.
    dir.canonicalize().expect("canonical temp dir")
}

fn flat_volume(color: [u8; 4]) -> ToneVolume {
    ToneVolume::new(4, 2, 3, vec![color; 4 * 2 * 3])
        .expect("valid")
        .with_filter(VolumeFilter::Nearest)
        .with_address([
            VolumeAddress::Repeat,
            VolumeAddress::Clamp,
            VolumeAddress::Clamp,
        ])
}

#[derive(Resource, Default)]
struct Modified(Vec<AssetId<Image>>);

fn record_modified(mut events: MessageReader<AssetEvent<Image>>, mut seen: ResMut<Modified>) {
    for event in events.read() {
        if let AssetEvent::Modified { id } = event {
            seen.0.push(*id);
        }
    }
}

fn app(root: &std::path::Path, watch: bool) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins,
        AssetPlugin {
            file_path: root.to_string_lossy().into_owned(),
            watch_for_changes_override: Some(watch),
            ..default()
        },
    ))
    .init_asset::<Image>()
    .add_plugins(ToneVolumePlugin)
    .init_resource::<Modified>()
    .add_systems(Update, record_modified);
    app
}

/// Runs updates until `done` holds or [`WAIT`] passes; returns whether it held.
fn update_until(app: &mut App, mut done: impl FnMut(&mut App) -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < WAIT {
        app.update();
        if done(app) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

fn loaded(app: &App, handle: &Handle<Image>) -> Option<ToneVolume> {
    let image = app.world().resource::<Assets<Image>>().get(handle)?;
    ToneVolume::from_image(image).ok()
}

#[test]
fn loader_builds_the_volume_image() {
    let root = temp_assets("load");
    let volume = bevy_xtoon::volume::Preset::HalftoneDots.volume();
    volume.save(&root.join("dots.tone")).expect("save");
    let mut app = app(&root, false);
    let handle: Handle<Image> = app.world().resource::<AssetServer>().load("dots.tone");
    assert!(
        update_until(&mut app, |app| loaded(app, &handle).is_some()),
        "the volume did not load within {WAIT:?}"
    );
    assert_eq!(loaded(&app, &handle), Some(volume));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn loader_failures_name_the_file() {
    let root = temp_assets("fail");
    RgbaImage::new(10, 4)
        .save(root.join("sheet.png"))
        .expect("write");
    std::fs::write(root.join("bad.tone"), "image = sheet.png\nslices = 3\n").expect("write");
    let mut app = app(&root, false);
    let handle: Handle<Image> = app.world().resource::<AssetServer>().load("bad.tone");
    let mut message = None;
    let failed = update_until(&mut app, |app| {
        let state = app.world().resource::<AssetServer>().load_state(&handle);
        if let LoadState::Failed(error) = state {
            message = Some(error.to_string());
            true
        } else {
            false
        }
    });
    assert!(failed, "a malformed volume must fail to load");
    let message = message.unwrap_or_default();
    assert!(
        message.contains("sheet.png") && message.contains("do not divide"),
        "{message}"
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[cfg(feature = "hot_reload")]
#[test]
fn repainted_png_hot_reloads() {
    let root = temp_assets("reload");
    let red = flat_volume([200, 10, 10, 255]);
    red.save(&root.join("paint.tone")).expect("save");
    let mut app = app(&root, true);
    let handle: Handle<Image> = app.world().resource::<AssetServer>().load("paint.tone");
    assert!(
        update_until(&mut app, |app| loaded(app, &handle).is_some()),
        "the volume did not load within {WAIT:?}"
    );
    assert_eq!(loaded(&app, &handle), Some(red));
    app.world_mut().resource_mut::<Modified>().0.clear();

    // A designer repaints the sheet PNG (the descriptor is untouched).
    let blue = flat_volume([10, 10, 220, 255]);
    let mut sheet = blue.to_sheet(bevy_xtoon::volume::SliceLayout::Columns);
    sheet.put_pixel(5, 1, Rgba([0, 255, 0, 255]));
    sheet.save(root.join("paint.png")).expect("repaint");
    let reloaded = update_until(&mut app, |app| {
        loaded(app, &handle).is_some_and(|v| v.texel(1, 1, 1) == Some([0, 255, 0, 255]))
    });
    assert!(
        reloaded,
        "the repainted PNG was not reloaded within {WAIT:?}"
    );
    let now = loaded(&app, &handle).expect("loaded");
    assert_eq!(now.texel(0, 0, 0), Some([10, 10, 220, 255]));
    // Filter and addressing still come from the descriptor.
    assert_eq!(now.filter(), VolumeFilter::Nearest);
    assert_eq!(now.address()[0], VolumeAddress::Repeat);
    // Modified may arrive in the same update as the new content or the next one.
    let id = handle.id();
    assert!(
        update_until(&mut app, |app| app
            .world()
            .resource::<Modified>()
            .0
            .contains(&id)),
        "no AssetEvent::Modified for the volume"
    );
    let _ = std::fs::remove_dir_all(&root);
}
