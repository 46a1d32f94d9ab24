//! Pictures of every style for the README: `xtoon report styles --out-dir docs/styles`.
//!
//! Every style of [`StyleName::ALL`] is rendered at 320 × 320 on the built-in sculpted head
//! ([`shapes::sculpted_head`]) and, when a meshes folder is given, on `nefertiti_lowres.obj`,
//! `spot_triangulated.obj` and `dancing_girl.obj`, into `<mesh>_<style>.png`, plus one
//! label-free contact sheet per mesh, `<mesh>_sheet.png` (styles in [`StyleName::ALL`] order,
//! [`SHEET_COLUMNS`] per row, each picture cropped to the part every style draws in).
//!
//! The scene is that of `xtoon render`: the mesh centred and scaled to a bounding-box
//! diagonal of 2, seen from [`CAMERA_EYE`] towards the origin, lit by the showcase sun.
//! The camera does not tonemap: tone volumes hold the final colours, and Bevy's default
//! tonemapping (TonyMcMapface) would turn the lit white into a 196/255 grey and flatten the
//! differences between the styles.

use std::fmt::Write as _;
use std::path::Path;

use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::prelude::*;
use image::{Rgba, RgbaImage};

use crate::geometry::shapes;
use crate::showcase::{
    CameraStart, StillError, StyleName, mesh_from_triangles, render_still, spawn_sun,
};

/// Side of each picture in pixels.
pub const PICTURE_SIDE: u32 = 320;

/// Where the camera of `xtoon render` (and of these pictures) stands; it looks at the origin.
pub const CAMERA_EYE: Vec3 = crate::showcase::RENDER_EYE;

/// The shared meshes pictured when a meshes folder is given, with the turn about +y that
/// shows each from a telling side (spot faces −z, so it is turned to a three-quarter view).
pub const SHARED_MESHES: [(&str, f32); 3] = [
    ("nefertiti_lowres.obj", 0.0),
    ("spot_triangulated.obj", 0.8 * std::f32::consts::PI),
    ("dancing_girl.obj", 0.0),
];

/// Name of the built-in head in the file names.
pub const HEAD_NAME: &str = "head";

/// Pictures per contact-sheet row.
pub const SHEET_COLUMNS: u32 = 6;

/// Background pixels kept around the drawn part of each picture in a contact sheet.
const SHEET_MARGIN: u32 = 8;

/// `positions` centred on their bounding box and scaled to a bounding-box diagonal of 2, as
/// `xtoon render` places a mesh file.
pub fn normalised_positions(positions: &[Vec3]) -> Vec<Vec3> {
    let (min, max) = positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let center = (min + max) * 0.5;
    let scale = 2.0 / (max - min).length().max(f32::MIN_POSITIVE);
    positions.iter().map(|p| (*p - center) * scale).collect()
}

/// Renders the triangle mesh (`positions` already placed, e.g. by [`normalised_positions`])
/// in `style` at `size` in the `xtoon render` scene without tonemapping, after its analysis
/// has finished, and saves the picture as PNG at `out`.
pub fn render_style_picture(
    positions: &[Vec3],
    indices: &[u32],
    style: StyleName,
    size: UVec2,
    out: &Path,
) -> Result<(), StillError> {
    let mesh = mesh_from_triangles(positions, indices);
    let camera = CameraStart {
        eye: CAMERA_EYE,
        target: Vec3::ZERO,
    };
    render_still(size, camera, out, move |app| {
        app.add_systems(Update, without_tonemapping);
        app.add_systems(
            Startup,
            move |mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>| {
                let mut entity = commands.spawn(Mesh3d(meshes.add(mesh.clone())));
                style.insert(&mut entity, None);
                spawn_sun(&mut commands);
            },
        );
    })
}

/// Turns tonemapping off on every camera (the still's camera is spawned with the default).
fn without_tonemapping(mut cameras: Query<&mut Tonemapping>) {
    for mut tonemapping in &mut cameras {
        if *tonemapping != Tonemapping::None {
            *tonemapping = Tonemapping::None;
        }
    }
}

/// A mesh to picture: file-name stem, placed positions, triangles.
struct PictureMesh {
    stem: String,
    positions: Vec<Vec3>,
    indices: Vec<u32>,
}

fn picture_meshes(
    meshes_dir: Option<&Path>,
) -> Result<Vec<PictureMesh>, Box<dyn std::error::Error>> {
    let head = shapes::sculpted_head(40);
    let mut meshes = vec![PictureMesh {
        stem: HEAD_NAME.to_owned(),
        positions: normalised_positions(&head.positions),
        indices: head.indices,
    }];
    let Some(dir) = meshes_dir else {
        return Ok(meshes);
    };
    for (file, yaw) in SHARED_MESHES {
        let path = dir.join(file);
        let loaded = crate::io::load_mesh(&path)?;
        let turn = Quat::from_rotation_y(yaw);
        let turned: Vec<Vec3> = loaded.positions.iter().map(|p| turn * *p).collect();
        meshes.push(PictureMesh {
            stem: file.trim_end_matches(".obj").to_owned(),
            positions: normalised_positions(&turned),
            indices: loaded.indices,
        });
    }
    Ok(meshes)
}

/// Renders every style on the built-in head and, with `meshes_dir`, on the
/// [`SHARED_MESHES`] found there, writing `<mesh>_<style>.png` and `<mesh>_sheet.png` into
/// `out_dir` (created if missing), and `README.md` showing the sheets. Returns that markdown.
pub fn write_style_pictures(
    out_dir: &Path,
    meshes_dir: Option<&Path>,
) -> Result<String, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out_dir)?;
    let meshes = picture_meshes(meshes_dir)?;
    let names: Vec<&str> = StyleName::ALL.iter().map(|s| s.name()).collect();
    let mut md = String::from("# Styles\n\n");
    writeln!(
        md,
        "Generated by `xtoon report styles --out-dir docs/styles` (shared meshes from \
         `$XTOON_MESHES`). Each sheet shows, left to right and top to bottom: {}.\n",
        names.join(", ")
    )?;
    for mesh in &meshes {
        let mut pictures = Vec::with_capacity(StyleName::ALL.len());
        for style in StyleName::ALL {
            let path = out_dir.join(format!("{}_{}.png", mesh.stem, style.name()));
            render_style_picture(
                &mesh.positions,
                &mesh.indices,
                style,
                UVec2::splat(PICTURE_SIDE),
                &path,
            )
            .map_err(|e| format!("{} in {}: {e}", mesh.stem, style.name()))?;
            pictures.push(path);
        }
        let sheet_path = out_dir.join(format!("{}_sheet.png", mesh.stem));
        let frames = pictures
            .iter()
            .map(|path| image::open(path).map(|i| i.to_rgba8()))
            .collect::<Result<Vec<_>, _>>()?;
        contact_sheet(&frames)?.save(&sheet_path)?;
        writeln!(
            md,
            "![{} in every style]({}_sheet.png)\n",
            mesh.stem, mesh.stem
        )?;
    }
    std::fs::write(out_dir.join("README.md"), &md)?;
    Ok(md)
}

/// Lays `frames` (same size, same background in the top-left pixel) out left to right, top
/// to bottom, [`SHEET_COLUMNS`] per row, each cropped to the box every frame's non-background
/// pixels fit in, plus a margin; empty cells show the background.
fn contact_sheet(frames: &[RgbaImage]) -> Result<RgbaImage, String> {
    let first = frames.first().ok_or("no pictures to lay out")?;
    let (width, height) = first.dimensions();
    if frames.iter().any(|f| f.dimensions() != (width, height)) {
        return Err("pictures of different sizes".to_owned());
    }
    let background = *first.get_pixel(0, 0);
    let differs = |p: &Rgba<u8>| (0..3).any(|c| p[c].abs_diff(background[c]) > 2);
    let (mut x0, mut y0, mut x1, mut y1) = (width, height, 0, 0);
    for frame in frames {
        for (x, y, pixel) in frame.enumerate_pixels() {
            if differs(pixel) {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
            }
        }
    }
    if x0 >= x1 {
        // Nothing drawn anywhere: keep whole frames.
        (x0, y0, x1, y1) = (0, 0, width, height);
    }
    let (x0, y0) = (
        x0.saturating_sub(SHEET_MARGIN),
        y0.saturating_sub(SHEET_MARGIN),
    );
    let (x1, y1) = (
        (x1 + SHEET_MARGIN).min(width),
        (y1 + SHEET_MARGIN).min(height),
    );
    let (cell_w, cell_h) = (x1 - x0, y1 - y0);
    let count = frames.len() as u32;
    let columns = count.min(SHEET_COLUMNS);
    let rows = count.div_ceil(SHEET_COLUMNS);
    let mut sheet = RgbaImage::from_pixel(columns * cell_w, rows * cell_h, background);
    for (i, frame) in frames.iter().enumerate() {
        let tile = image::imageops::crop_imm(frame, x0, y0, cell_w, cell_h).to_image();
        let (col, row) = (i as u32 % SHEET_COLUMNS, i as u32 / SHEET_COLUMNS);
        image::imageops::replace(
            &mut sheet,
            &tile,
            i64::from(col * cell_w),
            i64::from(row * cell_h),
        );
    }
    Ok(sheet)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_positions_are_centred_with_diagonal_two() {
        let placed = normalised_positions(&[Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 6.0, 15.0)]);
        assert!((placed[0] + placed[1]).length() < 1e-6);
        assert!(((placed[1] - placed[0]).length() - 2.0).abs() < 1e-5);
    }

    #[test]
    fn contact_sheet_crops_to_the_drawn_box_and_fills_empty_cells() {
        let background = Rgba([10, 20, 30, 255]);
        let frames: Vec<RgbaImage> = (0..7u32)
            .map(|i| {
                let mut frame = RgbaImage::from_pixel(64, 48, background);
                // Each frame draws one pixel; together they span x 20..=26, y 30..=31.
                frame.put_pixel(20 + i, 30 + i % 2, Rgba([200, 200, 200, 255]));
                frame
            })
            .collect();
        let sheet = contact_sheet(&frames).expect("sheet");
        let (cell_w, cell_h) = (7 + 2 * SHEET_MARGIN, 2 + 2 * SHEET_MARGIN);
        assert_eq!(sheet.dimensions(), (SHEET_COLUMNS * cell_w, 2 * cell_h));
        // Frame 6 is the first of the second row; its pixel sits at the margin's corner.
        assert_eq!(
            *sheet.get_pixel(SHEET_MARGIN + 6, cell_h + SHEET_MARGIN),
            Rgba([200, 200, 200, 255])
        );
        // The cell after the last frame is background.
        assert_eq!(*sheet.get_pixel(cell_w + 3, cell_h + 3), background);
        assert!(contact_sheet(&[]).is_err());
    }
}
