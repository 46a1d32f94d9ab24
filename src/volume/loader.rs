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
//! default `hot_reload` feature enables `bevy/file_watcher` off wasm32, and the app must
//! watch, e.g. `AssetPlugin { watch_for_changes_override: Some(true), .. }`) repainting any
//! slice PNG or editing the descriptor reloads the volume and sends
//! `AssetEvent::<Image>::Modified`.
//!
//! # Device limits
//!
//! A volume larger than the GPU's `max_texture_dimension_3d` on any axis (256 under
//! WebGL2, 2048 on every WebGPU device) is **rejected**: the load fails with
//! [`VolumeFault::TooLarge`] naming the `.tone` file, the volume's size and the limit
//! (`… exceeds the 3D texture limit of 256 texels per axis`), and the material keeps
//! drawing with its other volumes. It is not resized: a tone volume's texels are bands and
//! patterns the artist placed, which a resampling would blur or drop. [`ToneVolumePlugin`]
//! takes the limit from the `RenderDevice` once the renderer exists (and again whenever
//! the device changes); without a renderer the limit is [`MAX_VOLUME_DIMENSION`].
//! [`ToneVolumeLimit`] shows the limit in force.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use bevy::app::{App, First, Plugin};
use bevy::asset::io::Reader;
use bevy::asset::{AssetApp, AssetLoader, LoadContext};
use bevy::ecs::change_detection::DetectChanges;
use bevy::ecs::prelude::{Res, Resource};
use bevy::image::Image;
use bevy::reflect::TypePath;
use bevy::render::renderer::RenderDevice;

use super::file::{DESCRIPTOR_EXTENSION, Descriptor};
use super::{MAX_VOLUME_DIMENSION, VolumeError, VolumeFault};

/// The largest tone volume extent per axis that loads, shared between
/// [`ToneVolumePlugin`] (which follows the render device) and its loader.
#[derive(Resource, Clone, Debug)]
pub struct ToneVolumeLimit(Arc<AtomicU32>);

impl Default for ToneVolumeLimit {
    fn default() -> Self {
        ToneVolumeLimit(Arc::new(AtomicU32::new(MAX_VOLUME_DIMENSION)))
    }
}

impl ToneVolumeLimit {
    /// A limit of `max_dimension` texels per axis (at most [`MAX_VOLUME_DIMENSION`]).
    pub fn new(max_dimension: u32) -> Self {
        let limit = ToneVolumeLimit::default();
        limit.set(max_dimension);
        limit
    }

    /// Texels per axis that a loaded volume may have.
    pub fn max_dimension(&self) -> u32 {
        self.0.load(Ordering::Relaxed)
    }

    /// Sets the limit (clamped to [`MAX_VOLUME_DIMENSION`]); loads that start afterwards
    /// follow it.
    pub fn set(&self, max_dimension: u32) {
        self.0
            .store(max_dimension.min(MAX_VOLUME_DIMENSION), Ordering::Relaxed);
    }
}

/// Settings of [`ToneVolumeLoader`]: none; filter and addressing live in the descriptor.
pub type ToneVolumeLoaderSettings = ();

/// Loads `.tone` descriptors and their PNG slices as 3D [`Image`]s.
///
/// The image keeps its CPU data (main and render worlds), so
/// [`ToneVolume::from_image`](super::ToneVolume::from_image) can read it back. A volume over
/// the loader's [`ToneVolumeLimit`] on any axis fails to load (see the module
/// documentation).
#[derive(Clone, Debug, Default, TypePath)]
pub struct ToneVolumeLoader {
    limit: ToneVolumeLimit,
}

impl ToneVolumeLoader {
    /// A loader rejecting volumes over `limit` on any axis.
    pub fn with_limit(limit: ToneVolumeLimit) -> Self {
        ToneVolumeLoader { limit }
    }
}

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
        let volume = descriptor.assemble(&images)?;
        let (width, height, depth) = (volume.width(), volume.height(), volume.depth());
        let limit = self.limit.max_dimension();
        if width.max(height).max(depth) > limit {
            return Err(VolumeFault::TooLarge {
                width,
                height,
                depth,
                limit,
            }
            .at(&descriptor_path));
        }
        Ok(volume.to_image())
    }

    fn extensions(&self) -> &[&str] {
        &[DESCRIPTOR_EXTENSION]
    }
}

/// Registers [`ToneVolumeLoader`] and keeps its [`ToneVolumeLimit`] (a resource) at the
/// render device's `max_texture_dimension_3d`. Needs the `Image` asset (Bevy's
/// `ImagePlugin`, part of `DefaultPlugins`, or `app.init_asset::<Image>()`).
#[derive(Clone, Copy, Debug, Default)]
pub struct ToneVolumePlugin;

impl Plugin for ToneVolumePlugin {
    fn build(&self, app: &mut App) {
        let limit = app
            .world_mut()
            .get_resource_or_init::<ToneVolumeLimit>()
            .clone();
        app.register_asset_loader(ToneVolumeLoader::with_limit(limit))
            .add_systems(First, follow_render_device);
    }

    fn finish(&self, app: &mut App) {
        // The renderer's own `finish` (it was added first) has put the device in the main
        // world by now, before any Startup system can start a load.
        let world = app.world();
        if let (Some(device), Some(limit)) = (
            world.get_resource::<RenderDevice>(),
            world.get_resource::<ToneVolumeLimit>(),
        ) {
            limit.set(device.limits().max_texture_dimension_3d);
        }
    }
}

/// Follows a new render device (Bevy re-creates it after a device loss).
fn follow_render_device(device: Option<Res<RenderDevice>>, limit: Res<ToneVolumeLimit>) {
    if let Some(device) = device
        && device.is_changed()
    {
        limit.set(device.limits().max_texture_dimension_3d);
    }
}
