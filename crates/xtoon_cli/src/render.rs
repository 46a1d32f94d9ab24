//! `xtoon render`: one mesh file or glTF scene, one style, one PNG, rendered headless.

use std::path::Path;

use bevy::prelude::*;
use bevy_xtoon::ink::InkLines;
use bevy_xtoon::style::StylePreset;
use bevy_xtoon::volume::ToneVolume;
use xtoon_dev::scene::{GltfScene, SceneAnimation, SceneFile, ScenePlugin};
use xtoon_dev::showcase::{
    CameraStart, StillError, load_mesh_file, render_still, render_still_with, spawn_sun,
};

/// Where `xtoon render` (and the README pictures) look at the normalised mesh from.
pub const RENDER_EYE: Vec3 = Vec3::new(0.0, 0.35, 3.1);

/// `xtoon render`: renders the mesh file at `mesh_path` (centred, scaled to a 2-unit
/// diagonal, seen from `eye`, [`RENDER_EYE`] by default, towards the origin) in `style`
/// and saves a PNG. `volume` is a tone-volume file (`.tone` descriptor or slice image)
/// that replaces the style's preset. `lines`, if given, inks the mesh.
pub fn render_mesh_file(
    mesh_path: &Path,
    style: &StylePreset,
    out: &Path,
    size: UVec2,
    volume: Option<&Path>,
    eye: Vec3,
    lines: Option<InkLines>,
) -> Result<(), String> {
    let mesh = load_mesh_file(mesh_path)?;
    let volume = load_volume(volume)?;
    render_styled_mesh(mesh, style, volume, size, eye, lines, out)
        .map_err(|e| format!("{}: {e}", mesh_path.display()))
}

/// `xtoon render` of a `.gltf`/`.glb` file: its default scene, loaded through Bevy's glTF
/// loader with its materials, textures and node transforms, `style` at the scene's root,
/// posed by `animation` if given, framed as [`render_mesh_file`] frames a mesh (the posed
/// scene's bounds centred, their diagonal scaled to 2) and seen from `eye`. The picture is
/// taken once the file and its textures have loaded and every mesh's analysis has finished.
/// `lines`, if given, inks every mesh of the scene.
#[allow(
    clippy::too_many_arguments,
    reason = "the command's options, passed through as they are"
)]
pub fn render_scene_file(
    scene_path: &Path,
    style: &StylePreset,
    out: &Path,
    size: UVec2,
    volume: Option<&Path>,
    eye: Vec3,
    animation: Option<SceneAnimation>,
    lines: Option<InkLines>,
) -> Result<(), String> {
    let file = SceneFile::at(scene_path)?;
    let volume = load_volume(volume)?;
    let camera = CameraStart {
        eye,
        target: Vec3::ZERO,
    };
    let style = style.clone();
    let source = file.clone();
    render_still_with(
        |plugins| source.add_source(plugins),
        size,
        camera,
        out,
        move |app| {
            app.add_plugins(ScenePlugin).add_systems(
                Startup,
                move |mut commands: Commands,
                      server: Res<AssetServer>,
                      mut images: ResMut<Assets<Image>>| {
                    let volume = volume.clone().map(|image| images.add(image));
                    let mut root = commands.spawn(GltfScene::load(&server, &file));
                    if let Some(animation) = animation.clone() {
                        root.insert(animation);
                    }
                    style.insert(&mut root, volume);
                    if let Some(lines) = lines {
                        root.insert(lines);
                    }
                    spawn_sun(&mut commands);
                },
            );
        },
    )
    .map_err(|e| format!("{}: {e}", scene_path.display()))
}

/// The tone volume file at `path`, if given, as an image.
fn load_volume(path: Option<&Path>) -> Result<Option<Image>, String> {
    path.map(|path| {
        ToneVolume::load(path)
            .map(|volume| volume.to_image())
            .map_err(|e| e.to_string())
    })
    .transpose()
}

/// Renders `mesh` in `style` (with `volume` replacing its tone volume when given) in the
/// `xtoon render` scene, seen from `eye` towards the origin under the examples' sun, after
/// its analysis has finished, and saves the PNG at `out`. `lines`, if given, inks the mesh.
pub fn render_styled_mesh(
    mesh: Mesh,
    style: &StylePreset,
    volume: Option<Image>,
    size: UVec2,
    eye: Vec3,
    lines: Option<InkLines>,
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
                if let Some(lines) = lines {
                    entity.insert(lines);
                }
                spawn_sun(&mut commands);
            },
        );
    })
}
