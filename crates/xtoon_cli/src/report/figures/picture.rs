//! Putting the figures together: composites on a paper ground, volume sheets, difference
//! images.

use bevy::prelude::Color;
use image::{Rgba, RgbaImage, imageops};

use bevy_xtoon::volume::{Preset, ToneVolume, preset_contact_sheet};

use super::measures::mean_channel;

/// The paper-white ground.
pub(super) const PAPER: Color = Color::srgb(0.98, 0.97, 0.94);

/// Extended minus ordinary, per pixel, on mean channel: paper where they agree, red where
/// the extended picture is brighter, blue where darker, full colour at a difference of 128.
pub(super) fn difference_image(ordinary: &RgbaImage, extended: &RgbaImage) -> RgbaImage {
    RgbaImage::from_fn(extended.width(), extended.height(), |x, y| {
        let a = f32::from(mean_channel(ordinary.get_pixel(x, y)));
        let b = f32::from(mean_channel(extended.get_pixel(x, y)));
        let t = ((b - a).abs() / 128.0).min(1.0);
        let toward = if b > a {
            [220.0, 40.0, 30.0]
        } else {
            [30.0, 70.0, 220.0]
        };
        let paper = [250.0, 247.0, 240.0];
        let mix = |c: usize| (paper[c] + (toward[c] - paper[c]) * t).round() as u8;
        Rgba([mix(0), mix(1), mix(2), 255])
    })
}

/// `picture` over the paper ground (for renders made over a transparent ground).
pub(super) fn over_paper(picture: &RgbaImage) -> RgbaImage {
    let paper = PAPER.to_srgba();
    let ground = [paper.red, paper.green, paper.blue].map(|c| c * 255.0);
    RgbaImage::from_fn(picture.width(), picture.height(), |x, y| {
        let p = picture.get_pixel(x, y);
        let a = f32::from(p[3]) / 255.0;
        // Premultiplied by the blend over a transparent ground: colour = c·a.
        let mix = |c: usize| (f32::from(p[c]) + ground[c] * (1.0 - a)).round().min(255.0) as u8;
        Rgba([mix(0), mix(1), mix(2), 255])
    })
}

/// A volume's slices as a contact sheet, and (with `alpha`) its alpha map as grey.
pub(super) fn volume_sheet(preset: Preset, alpha: bool) -> RgbaImage {
    let volume = preset.volume();
    if !alpha {
        return preset_contact_sheet(&volume);
    }
    let texels = volume
        .texels()
        .iter()
        .map(|t| {
            let a = t[3];
            [a, a, a, 255]
        })
        .collect();
    let grey = ToneVolume::new(volume.width(), volume.height(), volume.depth(), texels)
        .expect("same extent as the preset");
    preset_contact_sheet(&grey)
}

/// `image` scaled to fit a `cell` × `cell` square, centred on paper.
pub(super) fn fit_cell(image: &RgbaImage, cell: u32, filter: imageops::FilterType) -> RgbaImage {
    let scale = (cell as f32 / image.width() as f32).min(cell as f32 / image.height() as f32);
    let (w, h) = (
        ((image.width() as f32 * scale).round() as u32).max(1),
        ((image.height() as f32 * scale).round() as u32).max(1),
    );
    let scaled = imageops::resize(image, w, h, filter);
    let mut out = RgbaImage::from_pixel(cell, cell, paper_pixel());
    imageops::overlay(
        &mut out,
        &scaled,
        i64::from((cell - w) / 2),
        i64::from((cell - h) / 2),
    );
    out
}

pub(super) fn paper_pixel() -> Rgba<u8> {
    let paper = PAPER.to_srgba();
    Rgba([
        (paper.red * 255.0).round() as u8,
        (paper.green * 255.0).round() as u8,
        (paper.blue * 255.0).round() as u8,
        255,
    ])
}

/// `image` scaled (nearest, for volume slices) to `width`, keeping its aspect.
pub(super) fn fit_width(image: &RgbaImage, width: u32) -> RgbaImage {
    let height = (image.height() as f32 * width as f32 / image.width() as f32).round() as u32;
    imageops::resize(image, width, height.max(1), imageops::FilterType::Nearest)
}

/// Images of any size side by side on paper, a small gap around each.
pub(super) fn compose_rows(rows: &[Vec<Option<RgbaImage>>]) -> RgbaImage {
    let gap = 16;
    let row_size = |row: &Vec<Option<RgbaImage>>| {
        row.iter().flatten().fold((gap, 0), |(w, h), i| {
            (w + i.width() + gap, h.max(i.height()))
        })
    };
    let width = rows.iter().map(|r| row_size(r).0).max().unwrap_or(gap);
    let height = rows.iter().map(|r| row_size(r).1 + gap).sum::<u32>() + gap;
    let mut out = RgbaImage::from_pixel(width, height, paper_pixel());
    let mut y = gap;
    for row in rows {
        let mut x = gap;
        for image in row.iter().flatten() {
            imageops::overlay(&mut out, image, i64::from(x), i64::from(y));
            x += image.width() + gap;
        }
        y += row_size(row).1 + gap;
    }
    out
}

/// Cells laid out in rows (`None` leaves a cell blank), each `cell` square, on paper;
/// a row of `Some` cells shorter than the widest is centred.
pub(super) fn compose(rows: &[Vec<Option<RgbaImage>>], cell: u32) -> RgbaImage {
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0) as u32;
    let gap = cell / 32;
    let width = columns * cell + (columns + 1) * gap;
    let height = rows.len() as u32 * cell + (rows.len() as u32 + 1) * gap;
    let mut out = RgbaImage::from_pixel(width, height, paper_pixel());
    for (r, row) in rows.iter().enumerate() {
        let used = row.len() as u32;
        let offset = (columns - used) * (cell + gap) / 2;
        for (c, image) in row.iter().enumerate() {
            if let Some(image) = image {
                let x = offset + gap + c as u32 * (cell + gap);
                let y = gap + r as u32 * (cell + gap);
                imageops::overlay(&mut out, image, i64::from(x), i64::from(y));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image_from(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| Rgba(f(x, y)))
    }

    #[test]
    fn difference_is_paper_where_pictures_agree() {
        let a = image_from(2, 1, |_, _| [100, 100, 100, 255]);
        let b = image_from(2, 1, |x, _| {
            if x == 0 {
                [100, 100, 100, 255]
            } else {
                [255; 4]
            }
        });
        let d = difference_image(&a, &b);
        assert_eq!(d.get_pixel(0, 0).0, [250, 247, 240, 255]);
        let brighter = d.get_pixel(1, 0).0;
        assert!(brighter[0] > brighter[2], "{brighter:?}");
    }
}
