//! `xtoon render`: one mesh file, one style, one PNG, rendered headless.

use std::path::Path;

use bevy::prelude::*;
use bevy_xtoon::style::StylePreset;
use bevy_xtoon::volume::ToneVolume;
use xtoon_dev::showcase::{CameraStart, StillError, load_mesh_file, render_still, spawn_sun};

/// Where `xtoon render` (and the README pictures) look at the normalised mesh from.
pub const RENDER_EYE: Vec3 = Vec3::new(0.0, 0.35, 3.1);

/// `xtoon render`: renders the mesh file at `mesh_path` (centred, scaled to a 2-unit
/// diagonal, seen from `eye`, [`RENDER_EYE`] by default, towards the origin) in `style`
/// and saves a PNG. `volume` is a tone-volume file (`.tone` descriptor or slice image)
/// that replaces the style's preset.
pub fn render_mesh_file(
    mesh_path: &Path,
    style: &StylePreset,
    out: &Path,
    size: UVec2,
    volume: Option<&Path>,
    eye: Vec3,
) -> Result<(), String> {
    let mesh = load_mesh_file(mesh_path)?;
    let volume = match volume {
        Some(path) => Some(
            ToneVolume::load(path)
                .map_err(|e| e.to_string())?
                .to_image(),
        ),
        None => None,
    };
    render_styled_mesh(mesh, style, volume, size, eye, out)
        .map_err(|e| format!("{}: {e}", mesh_path.display()))
}

/// Renders `mesh` in `style` (with `volume` replacing its tone volume when given) in the
/// `xtoon render` scene, seen from `eye` towards the origin under the examples' sun, after
/// its analysis has finished, and saves the PNG at `out`.
pub fn render_styled_mesh(
    mesh: Mesh,
    style: &StylePreset,
    volume: Option<Image>,
    size: UVec2,
    eye: Vec3,
    out: &Path,
) -> Result<(), StillError> {
    let camera = CameraStart {
        eye,
        target: Vec3::ZERO,
    };
    let style = style.clone();
    render_still(size, camera, out, move |app| {
        app.add_systems(
            Startup,
            move |mut commands: Commands,
                  mut meshes: ResMut<Assets<Mesh>>,
                  mut images: ResMut<Assets<Image>>| {
                let volume = volume.clone().map(|image| images.add(image));
                let mut entity = commands.spawn(Mesh3d(meshes.add(mesh.clone())));
                style.insert(&mut entity, volume);
                spawn_sun(&mut commands);
            },
        );
    })
}
