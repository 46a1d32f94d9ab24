//! Bevy asset loading of tone volumes, with hot reload.
//!
//! [`ToneVolumeLoader`] loads a `.tone` descriptor (see [`file`](super::file)) and the
//! PNG images it names into a 3D [`Image`] with the volume's sampler:
//!
//! ```no_run
//! # use bevy::prelude::*;
//! # fn system(assets: Res<AssetServer>) {
//! let volume: Handle<Image> = assets.load("volumes/halftone_dots.tone");
//! # }
//! ```
//!
//! The images are read as loader dependencies, so with Bevy's file watcher (this crate's
//! default `hot_reload` feature enables `bevy/file_watcher`, and the app must watch, e.g.
//! `AssetPlugin { watch_for_changes_override: Some(true), .. }`) repainting any slice PNG
//! or editing the descriptor reloads the volume and sends `AssetEvent::<Image>::Modified`.

use std::path::PathBuf;

use bevy::app::{App, Plugin};
use bevy::asset::io::Reader;
use bevy::asset::{AssetApp, AssetLoader, LoadContext};
use bevy::image::Image;
use bevy::reflect::TypePath;

use super::file::{DESCRIPTOR_EXTENSION, Descriptor};
use super::{VolumeError, VolumeFault};

/// Settings of [`ToneVolumeLoader`]: none; filter and addressing live in the descriptor.
pub type ToneVolumeLoaderSettings = ();

/// Loads `.tone` descriptors and their PNG slices as 3D [`Image`]s.
///
/// The image keeps its CPU data (main and render worlds), so
/// [`ToneVolume::from_image`](super::ToneVolume::from_image) can read it back.
#[derive(Clone, Copy, Debug, Default, TypePath)]
pub struct ToneVolumeLoader;

impl AssetLoader for ToneVolumeLoader {
    type Asset = Image;
    type Settings = ToneVolumeLoaderSettings;
    type Error = VolumeError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &ToneVolumeLoaderSettings,
        load_context: &mut LoadContext<'_>,
    ) -> Result<Image, VolumeError> {
        let descriptor_path = PathBuf::from(load_context.path().to_string());
        let mut bytes = Vec::new();
        reader
            .read_to_end(&mut bytes)
            .await
            .map_err(|e| VolumeFault::Io(e).at(&descriptor_path))?;
        let text = String::from_utf8(bytes).map_err(|_| {
            VolumeFault::Descriptor {
                line: 0,
                message: "not UTF-8 text".to_owned(),
            }
            .at(&descriptor_path)
        })?;
        let descriptor = Descriptor::parse(&text).map_err(|f| f.at(&descriptor_path))?;

        let mut images = Vec::new();
        for name in descriptor.image_names() {
            let asset_path = load_context.path().resolve_embed_str(name).map_err(|e| {
                VolumeFault::Descriptor {
                    line: 0,
                    message: format!("bad image path `{name}`: {e}"),
                }
                .at(&descriptor_path)
            })?;
            let shown = PathBuf::from(asset_path.to_string());
            // Read as a loader dependency: a change to this file reloads the volume.
            let bytes = load_context
                .read_asset_bytes(asset_path)
                .await
                .map_err(|e| VolumeFault::Io(std::io::Error::other(e.to_string())).at(&shown))?;
            images.push((shown, bytes));
        }
        Ok(descriptor.assemble(&images)?.to_image())
    }

    fn extensions(&self) -> &[&str] {
        &[DESCRIPTOR_EXTENSION]
    }
}

/// Registers [`ToneVolumeLoader`]. Needs the `Image` asset (Bevy's `ImagePlugin`, part of
/// `DefaultPlugins`, or `app.init_asset::<Image>()`).
#[derive(Clone, Copy, Debug, Default)]
pub struct ToneVolumePlugin;

impl Plugin for ToneVolumePlugin {
    fn build(&self, app: &mut App) {
        app.register_asset_loader(ToneVolumeLoader);
    }
}
