//! Pictures of every style for the README: `xtoon report styles --out-dir docs/styles`.

use std::path::{Path, PathBuf};

use crate::showcase::{StyleName, render_mesh_file};

/// Side of each picture in pixels.
const SIDE: u32 = 320;

/// Renders every style on each mesh file and writes `<mesh>_<style>.png` plus a contact
/// sheet `<mesh>_sheet.png` (styles in [`StyleName::ALL`] order, 6 per row) into `out_dir`.
/// Meshes: `nefertiti_lowres.obj`, `spot_triangulated.obj` and `dancing_girl.obj` from
/// `meshes_dir`. Returns the markdown listing what was written.
pub fn write_style_pictures(
    out_dir: &Path,
    meshes_dir: Option<&Path>,
) -> Result<String, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out_dir)?;
    let Some(dir) = meshes_dir else {
        return Err("set XTOON_MESHES to the shared meshes folder".into());
    };
    let mut md = String::from("# Every style\n\n");
    for mesh in ["nefertiti_lowres.obj", "spot_triangulated.obj", "dancing_girl.obj"] {
        let path = dir.join(mesh);
        let stem = mesh.trim_end_matches(".obj");
        let mut pictures: Vec<PathBuf> = Vec::new();
        for style in StyleName::ALL {
            let out = out_dir.join(format!("{stem}_{}.png", style.name()));
            render_mesh_file(&path, style, &out, bevy::math::UVec2::splat(SIDE), None)?;
            pictures.push(out);
        }
        let columns = 6u32;
        let rows = (pictures.len() as u32).div_ceil(columns);
        // Each cell is the centre of a render, where the mesh is.
        let cell = SIDE * 5 / 8;
        let margin = (SIDE - cell) / 2;
        // The empty cells take the renders' background colour.
        let background = *image::open(&pictures[0])?.to_rgba8().get_pixel(0, 0);
        let mut sheet = image::RgbaImage::from_pixel(cell * columns, cell * rows, background);
        for (i, picture) in pictures.iter().enumerate() {
            let render = image::open(picture)?.to_rgba8();
            let tile = image::imageops::crop_imm(&render, margin, margin, cell, cell).to_image();
            let (x, y) = ((i as u32 % columns) * cell, (i as u32 / columns) * cell);
            image::imageops::overlay(&mut sheet, &tile, x as i64, y as i64);
        }
        let sheet_path = out_dir.join(format!("{stem}_sheet.png"));
        sheet.save(&sheet_path)?;
        md.push_str(&format!("![{stem}]({stem}_sheet.png)\n\n"));
    }
    std::fs::write(out_dir.join("README.md"), &md)?;
    Ok(md)
}
