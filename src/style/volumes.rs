//! Default tone volumes: where each style's comes from ([`VolumeSource`]), and the
//! [`ToneVolumeLibrary`] that builds each once, off the main thread, and shares it.

use bevy::platform::collections::HashMap;
use bevy::prelude::*;

use crate::background::{BackgroundJob, JobPoll};
use crate::material::XToonMaterial;
use crate::volume::{Preset, ToneVolume, VolumeFilter};

/// Where a style's default tone volume comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VolumeSource {
    /// One of the shipped presets.
    Preset(Preset),
    /// The debug colour spectrum along z (blue 0 → red 1), shaded by n·l along x or flat.
    Spectrum {
        /// Darken with n·l so the shape stays readable.
        shaded: bool,
    },
}

impl VolumeSource {
    /// Builds the volume.
    pub fn volume(self) -> ToneVolume {
        match self {
            VolumeSource::Preset(preset) => preset.volume(),
            VolumeSource::Spectrum { shaded } => spectrum_volume(shaded),
        }
    }
}

/// Blue → cyan → green → yellow → red, interpolated in sRGB.
pub fn spectrum(t: f32) -> Color {
    const STOPS: [[f32; 3]; 5] = [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 1.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let scaled = t * (STOPS.len() - 1) as f32;
    let i = (scaled.floor() as usize).min(STOPS.len() - 2);
    let f = scaled - i as f32;
    let [a, b] = [STOPS[i], STOPS[i + 1]];
    Color::srgb(
        a[0] + (b[0] - a[0]) * f,
        a[1] + (b[1] - a[1]) * f,
        a[2] + (b[2] - a[2]) * f,
    )
}

fn spectrum_volume(shaded: bool) -> ToneVolume {
    let width = if shaded { 16 } else { 1 };
    let built = ToneVolume::from_fn(width, 1, 64, |uvw| {
        let shade = if shaded { 0.3 + 0.7 * uvw.x } else { 1.0 };
        let color = spectrum(uvw.z).to_linear().to_vec4();
        (color.truncate() * shade).extend(1.0)
    });
    // A 16×1×64 extent is within every limit, so this cannot fail; a one-texel grey is
    // the harmless answer if it ever did.
    built
        .or_else(|_| ToneVolume::new(1, 1, 1, vec![[128, 128, 128, 255]]))
        .map(|v| v.with_filter(VolumeFilter::Linear))
        .unwrap_or_else(|_| Preset::ToonRamp.volume())
}

/// Default tone volumes, built once each on the background worker thread and shared.
#[derive(Resource, Default)]
pub struct ToneVolumeLibrary {
    handles: HashMap<VolumeSource, Handle<Image>>,
    pending: Vec<(AssetId<Image>, BackgroundJob<Image>)>,
}

impl ToneVolumeLibrary {
    /// The image for `source`. The first call reserves the handle and starts building the
    /// volume off the main thread; it is inserted into `Assets<Image>` when ready.
    pub fn handle(&mut self, source: VolumeSource, images: &Assets<Image>) -> Handle<Image> {
        if let Some(handle) = self.handles.get(&source) {
            return handle.clone();
        }
        let handle = images.reserve_handle();
        // A few milliseconds of work, on the background worker so that it never holds up
        // the frame in which the first style using it is attached.
        let job = BackgroundJob::spawn(move || source.volume().to_image());
        self.pending.push((handle.id(), job));
        self.handles.insert(source, handle.clone());
        handle
    }

    /// Whether volumes are still being built.
    pub fn is_building(&self) -> bool {
        !self.pending.is_empty()
    }
}

pub(crate) fn finish_tone_volumes(
    mut library: ResMut<ToneVolumeLibrary>,
    mut images: ResMut<Assets<Image>>,
    mut materials: ResMut<Assets<XToonMaterial>>,
) {
    let mut finished = Vec::new();
    library.pending.retain(|(id, job)| {
        match job.poll() {
            JobPoll::Pending => return true,
            JobPoll::Done(image) => {
                if let Err(error) = images.insert(*id, image) {
                    warn!("bevy_xtoon: could not store a tone volume: {error}");
                }
            }
            JobPoll::Failed => {
                error!("bevy_xtoon: building a default tone volume failed; it stays empty");
            }
        }
        finished.push(*id);
        false
    });
    if finished.is_empty() {
        return;
    }
    // A material prepared before its volume existed was bound to Bevy's fallback texture;
    // touching it makes the renderer prepare it again with the real volume.
    let waiting: Vec<AssetId<XToonMaterial>> = materials
        .iter()
        .filter(|(_, m)| finished.contains(&m.tone_volume.id()))
        .map(|(id, _)| id)
        .collect();
    for id in waiting {
        materials.get_mut(id);
    }
}

pub(crate) fn tone_volumes_building(library: Res<ToneVolumeLibrary>) -> bool {
    library.is_building()
}
