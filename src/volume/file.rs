//! Tone volumes as files: the `.tone` descriptor and the PNG layouts.
//!
//! A volume on disk is a small text descriptor, `name.tone`, next to ordinary PNG images
//! that a designer paints in any tool. Two layouts:
//!
//! * **sheet** — one PNG holding all z-slices, side by side (`layout = columns`, slice 0
//!   at the left) or stacked (`layout = rows`, slice 0 at the top);
//! * **slice list** — one PNG per z-slice, listed in z order.
//!
//! ```text
//! # halftone_dots.tone: lines are `key = value`; `#` starts a comment.
//! image = halftone_dots.png     # the sheet, relative to this file
//! slices = 16                   # slice count; must divide the sheet width (columns)
//! layout = columns              # columns (default) | rows
//! filter = linear               # linear (default) | nearest
//! address = repeat repeat clamp # x y z, or one word for all: clamp (default) | repeat
//! ```
//!
//! ```text
//! # a slice list: one `slice` line per z-slice, z = 0 first
//! slice = ramp_dark.png
//! slice = ramp_light.png
//! filter = nearest
//! ```
//!
//! In a slice list `slices` is optional and, if given, must equal the number of `slice`
//! lines. Unknown keys and repeated keys are errors (they are usually typos). File names
//! must not contain `#`. PNG pixels are taken as sRGB (alpha linear); any PNG colour type
//! or bit depth is accepted and converted to RGBA8.
//!
//! Without a descriptor, [`load_sheet`], [`load_slice_files`] and [`load_slice_dir`] read
//! the same layouts directly (a folder's `*.png` files in file-name order); they return
//! the default linear, clamped sampling.
//!
//! Every error names the file at fault and the fault: unreadable file, not a PNG, slices of
//! different sizes, a slice count that does not divide the sheet, zero size, or an axis
//! over [`MAX_VOLUME_DIMENSION`](super::MAX_VOLUME_DIMENSION).

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::codecs::png::{CompressionType, FilterType, PngDecoder, PngEncoder};
use image::{DynamicImage, ImageDecoder, ImageEncoder, RgbaImage};

use super::{ToneVolume, VolumeAddress, VolumeError, VolumeFault, VolumeFilter, check_extent};

/// File extension of tone-volume descriptors (without the dot).
pub const DESCRIPTOR_EXTENSION: &str = "tone";

/// How a sheet PNG arranges its z-slices.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SliceLayout {
    /// Side by side, slice 0 at the left: the sheet is `width * depth` × `height`.
    #[default]
    Columns,
    /// Stacked, slice 0 at the top: the sheet is `width` × `height * depth`.
    Rows,
}

/// Where a descriptor's slices come from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SliceSource {
    /// One sheet image holding all slices.
    Sheet {
        /// Sheet file name, relative to the descriptor.
        image: String,
        /// Number of slices in the sheet.
        slices: u32,
        /// Arrangement of the slices.
        layout: SliceLayout,
    },
    /// One image per slice, z = 0 first, relative to the descriptor.
    List(Vec<String>),
}

/// A parsed `.tone` descriptor.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Descriptor {
    /// The images holding the slices.
    pub source: SliceSource,
    /// Texture filter.
    pub filter: VolumeFilter,
    /// Addressing of x, y, z.
    pub address: [VolumeAddress; 3],
}

fn descriptor_fault(line: usize, message: impl Into<String>) -> VolumeFault {
    VolumeFault::Descriptor {
        line,
        message: message.into(),
    }
}

impl Descriptor {
    /// Parses descriptor text (see the [module documentation](self)).
    pub fn parse(text: &str) -> Result<Descriptor, VolumeFault> {
        let mut image: Option<String> = None;
        let mut slice_list: Vec<String> = Vec::new();
        let mut slices: Option<(usize, u32)> = None;
        let mut layout: Option<(usize, SliceLayout)> = None;
        let mut filter: Option<VolumeFilter> = None;
        let mut address: Option<[VolumeAddress; 3]> = None;

        for (index, raw) in text.lines().enumerate() {
            let line = index + 1;
            let content = raw.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let Some((key, value)) = content.split_once('=') else {
                return Err(descriptor_fault(
                    line,
                    format!("expected `key = value`, found `{content}`"),
                ));
            };
            let (key, value) = (key.trim(), value.trim());
            if value.is_empty() {
                return Err(descriptor_fault(line, format!("`{key}` has no value")));
            }
            let duplicate = || descriptor_fault(line, format!("`{key}` given twice"));
            match key {
                "image" => {
                    if image.replace(value.to_owned()).is_some() {
                        return Err(duplicate());
                    }
                }
                "slice" => slice_list.push(value.to_owned()),
                "slices" => {
                    let count = value.parse::<u32>().map_err(|_| {
                        descriptor_fault(
                            line,
                            format!("`slices` must be a whole number, found `{value}`"),
                        )
                    })?;
                    if slices.replace((line, count)).is_some() {
                        return Err(duplicate());
                    }
                }
                "layout" => {
                    let parsed = match value {
                        "columns" => SliceLayout::Columns,
                        "rows" => SliceLayout::Rows,
                        other => {
                            return Err(descriptor_fault(
                                line,
                                format!("`layout` is `columns` or `rows`, found `{other}`"),
                            ));
                        }
                    };
                    if layout.replace((line, parsed)).is_some() {
                        return Err(duplicate());
                    }
                }
                "filter" => {
                    let parsed = match value {
                        "linear" => VolumeFilter::Linear,
                        "nearest" => VolumeFilter::Nearest,
                        other => {
                            return Err(descriptor_fault(
                                line,
                                format!("`filter` is `linear` or `nearest`, found `{other}`"),
                            ));
                        }
                    };
                    if filter.replace(parsed).is_some() {
                        return Err(duplicate());
                    }
                }
                "address" => {
                    let parsed = parse_address(value).map_err(|m| descriptor_fault(line, m))?;
                    if address.replace(parsed).is_some() {
                        return Err(duplicate());
                    }
                }
                other => {
                    return Err(descriptor_fault(
                        line,
                        format!(
                            "unknown key `{other}` (expected image, slice, slices, layout, filter, address)"
                        ),
                    ));
                }
            }
        }

        let source = match (image, slice_list.is_empty()) {
            (Some(_), false) => {
                return Err(descriptor_fault(
                    0,
                    "give either `image` or `slice` lines, not both",
                ));
            }
            (None, true) => {
                return Err(descriptor_fault(0, "no `image` or `slice` entry"));
            }
            (Some(image), true) => {
                let Some((_, slices)) = slices else {
                    return Err(descriptor_fault(0, "`image` needs `slices = <count>`"));
                };
                SliceSource::Sheet {
                    image,
                    slices,
                    layout: layout.map(|(_, l)| l).unwrap_or_default(),
                }
            }
            (None, false) => {
                if let Some((line, _)) = layout {
                    return Err(descriptor_fault(
                        line,
                        "`layout` applies only to an `image` sheet",
                    ));
                }
                if let Some((line, count)) = slices
                    && count as usize != slice_list.len()
                {
                    return Err(descriptor_fault(
                        line,
                        format!(
                            "`slices = {count}` does not match the {} `slice` line(s)",
                            slice_list.len()
                        ),
                    ));
                }
                SliceSource::List(slice_list)
            }
        };
        Ok(Descriptor {
            source,
            filter: filter.unwrap_or_default(),
            address: address.unwrap_or_default(),
        })
    }

    /// The descriptor as text that [`Descriptor::parse`] reads back.
    pub fn to_text(&self) -> String {
        let mut text = String::from("# bevy_xtoon tone volume (see docs/volumes.md)\n");
        match &self.source {
            SliceSource::Sheet {
                image,
                slices,
                layout,
            } => {
                text.push_str(&format!("image = {image}\nslices = {slices}\n"));
                let layout = match layout {
                    SliceLayout::Columns => "columns",
                    SliceLayout::Rows => "rows",
                };
                text.push_str(&format!("layout = {layout}\n"));
            }
            SliceSource::List(list) => {
                for slice in list {
                    text.push_str(&format!("slice = {slice}\n"));
                }
            }
        }
        let filter = match self.filter {
            VolumeFilter::Linear => "linear",
            VolumeFilter::Nearest => "nearest",
        };
        let word = |a: VolumeAddress| match a {
            VolumeAddress::Clamp => "clamp",
            VolumeAddress::Repeat => "repeat",
        };
        let [x, y, z] = self.address.map(word);
        text.push_str(&format!("filter = {filter}\naddress = {x} {y} {z}\n"));
        text
    }

    /// The image files this descriptor reads, relative to it, in z order.
    pub fn image_names(&self) -> Vec<&str> {
        match &self.source {
            SliceSource::Sheet { image, .. } => vec![image.as_str()],
            SliceSource::List(list) => list.iter().map(String::as_str).collect(),
        }
    }

    /// Builds the volume from the bytes of [`Descriptor::image_names`], in that order,
    /// each paired with the path to name in errors.
    pub fn assemble(&self, images: &[(PathBuf, Vec<u8>)]) -> Result<ToneVolume, VolumeError> {
        let volume = match &self.source {
            SliceSource::Sheet { slices, layout, .. } => {
                let Some((path, bytes)) = images.first() else {
                    return Err(VolumeError::Build(descriptor_fault(
                        0,
                        "sheet image missing",
                    )));
                };
                sheet_from_bytes(path, bytes, *slices, *layout)?
            }
            SliceSource::List(_) => slices_from_bytes(images)?,
        };
        Ok(volume.with_filter(self.filter).with_address(self.address))
    }
}

fn parse_address(value: &str) -> Result<[VolumeAddress; 3], String> {
    let words: Vec<&str> = value.split_whitespace().collect();
    let parse = |word: &str| match word {
        "clamp" => Ok(VolumeAddress::Clamp),
        "repeat" => Ok(VolumeAddress::Repeat),
        other => Err(format!(
            "address mode is `clamp` or `repeat`, found `{other}`"
        )),
    };
    match words.as_slice() {
        [all] => Ok([parse(all)?; 3]),
        [x, y, z] => Ok([parse(x)?, parse(y)?, parse(z)?]),
        _ => Err(format!(
            "`address` takes one mode or three (x y z), found {} words",
            words.len()
        )),
    }
}

fn png_decoder<'a>(
    path: &Path,
    bytes: &'a [u8],
) -> Result<PngDecoder<Cursor<&'a [u8]>>, VolumeError> {
    PngDecoder::new(Cursor::new(bytes)).map_err(|e| {
        VolumeFault::NotAnImage {
            reason: e.to_string(),
        }
        .at(path)
    })
}

/// Width and height from the PNG header, without decoding pixels.
fn png_dimensions(path: &Path, bytes: &[u8]) -> Result<(u32, u32), VolumeError> {
    Ok(png_decoder(path, bytes)?.dimensions())
}

/// Decodes a whole PNG to RGBA8.
fn decode_png(path: &Path, bytes: &[u8]) -> Result<RgbaImage, VolumeError> {
    let decoder = png_decoder(path, bytes)?;
    let image = DynamicImage::from_decoder(decoder).map_err(|e| {
        VolumeFault::NotAnImage {
            reason: e.to_string(),
        }
        .at(path)
    })?;
    Ok(image.to_rgba8())
}

/// Splits the sheet PNG in `bytes` into `slices` slices.
pub fn sheet_from_bytes(
    path: &Path,
    bytes: &[u8],
    slices: u32,
    layout: SliceLayout,
) -> Result<ToneVolume, VolumeError> {
    let (sheet_width, sheet_height) = png_dimensions(path, bytes)?;
    let (axis, length) = match layout {
        SliceLayout::Columns => ("width", sheet_width),
        SliceLayout::Rows => ("height", sheet_height),
    };
    if slices == 0 {
        let (width, height) = match layout {
            SliceLayout::Columns => (0, sheet_height),
            SliceLayout::Rows => (sheet_width, 0),
        };
        return Err(VolumeFault::ZeroSize {
            width,
            height,
            depth: 0,
        }
        .at(path));
    }
    if length % slices != 0 {
        return Err(VolumeFault::SlicesDoNotDivide {
            slices,
            axis,
            length,
        }
        .at(path));
    }
    let (width, height) = match layout {
        SliceLayout::Columns => (sheet_width / slices, sheet_height),
        SliceLayout::Rows => (sheet_width, sheet_height / slices),
    };
    // Check before decoding so an oversized sheet is refused without allocating it.
    check_extent(width, height, slices).map_err(|f| f.at(path))?;
    let sheet = decode_png(path, bytes)?;
    let mut texels = Vec::with_capacity(width as usize * height as usize * slices as usize);
    for z in 0..slices {
        let (x0, y0) = match layout {
            SliceLayout::Columns => (z * width, 0),
            SliceLayout::Rows => (0, z * height),
        };
        for y in 0..height {
            for x in 0..width {
                texels.push(sheet.get_pixel(x0 + x, y0 + y).0);
            }
        }
    }
    ToneVolume::new(width, height, slices, texels).map_err(|e| e.in_file(path))
}

/// Builds a volume from one PNG per slice, z = 0 first.
pub fn slices_from_bytes(images: &[(PathBuf, Vec<u8>)]) -> Result<ToneVolume, VolumeError> {
    let Some((first_path, first_bytes)) = images.first() else {
        return Err(VolumeError::Build(VolumeFault::ZeroSize {
            width: 0,
            height: 0,
            depth: 0,
        }));
    };
    let expected = png_dimensions(first_path, first_bytes)?;
    // Headers first: a size mismatch or oversized list is reported before any decoding.
    for (path, bytes) in &images[1..] {
        let found = png_dimensions(path, bytes)?;
        if found != expected {
            return Err(VolumeFault::SliceSizeMismatch {
                first: first_path.clone(),
                expected,
                found,
            }
            .at(path));
        }
    }
    let depth = u32::try_from(images.len()).unwrap_or(u32::MAX);
    check_extent(expected.0, expected.1, depth).map_err(|f| f.at(first_path))?;
    let mut slices = Vec::with_capacity(images.len());
    for (path, bytes) in images {
        slices.push(decode_png(path, bytes)?);
    }
    ToneVolume::from_slices(&slices).map_err(|e| e.in_file(first_path))
}

fn read(path: &Path) -> Result<Vec<u8>, VolumeError> {
    std::fs::read(path).map_err(|e| VolumeFault::Io(e).at(path))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), VolumeError> {
    std::fs::write(path, bytes).map_err(|e| VolumeFault::Io(e).at(path))
}

/// Loads the volume described by the `.tone` file at `path`.
pub fn load_descriptor_file(path: &Path) -> Result<ToneVolume, VolumeError> {
    let bytes = read(path)?;
    let text =
        String::from_utf8(bytes).map_err(|_| descriptor_fault(0, "not UTF-8 text").at(path))?;
    let descriptor = Descriptor::parse(&text).map_err(|f| f.at(path))?;
    let base = path.parent().unwrap_or(Path::new(""));
    let mut images = Vec::new();
    for name in descriptor.image_names() {
        let image_path = base.join(name);
        let bytes = read(&image_path)?;
        images.push((image_path, bytes));
    }
    descriptor.assemble(&images)
}

/// Loads a sheet PNG holding `slices` slices in `layout`, with linear, clamped sampling.
pub fn load_sheet(
    path: &Path,
    slices: u32,
    layout: SliceLayout,
) -> Result<ToneVolume, VolumeError> {
    sheet_from_bytes(path, &read(path)?, slices, layout)
}

/// Loads one PNG per slice, z = 0 first, with linear, clamped sampling.
pub fn load_slice_files<P: AsRef<Path>>(paths: &[P]) -> Result<ToneVolume, VolumeError> {
    let mut images = Vec::with_capacity(paths.len());
    for path in paths {
        let path = path.as_ref();
        images.push((path.to_path_buf(), read(path)?));
    }
    slices_from_bytes(&images)
}

/// Loads every `*.png` file in `dir` as one slice, in file-name order (name them
/// `z00.png`, `z01.png`, … so that the order is the z order).
pub fn load_slice_dir(dir: &Path) -> Result<ToneVolume, VolumeError> {
    let entries = std::fs::read_dir(dir).map_err(|e| VolumeFault::Io(e).at(dir))?;
    let mut paths = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| VolumeFault::Io(e).at(dir))?.path();
        let is_png = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        if is_png && path.is_file() {
            paths.push(path);
        }
    }
    if paths.is_empty() {
        return Err(VolumeFault::ZeroSize {
            width: 0,
            height: 0,
            depth: 0,
        }
        .at(dir));
    }
    paths.sort();
    load_slice_files(&paths)
}

/// Encodes an image as PNG bytes (best compression; output is deterministic).
pub fn encode_png(image: &RgbaImage) -> Result<Vec<u8>, VolumeFault> {
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Best, FilterType::Adaptive)
        .write_image(
            image.as_raw(),
            image.width(),
            image.height(),
            image::ExtendedColorType::Rgba8,
        )
        .map_err(|e| VolumeFault::Encode {
            reason: e.to_string(),
        })?;
    Ok(bytes)
}

impl ToneVolume {
    /// All slices in one sheet image, in `layout`.
    pub fn to_sheet(&self, layout: SliceLayout) -> RgbaImage {
        let (w, h, d) = (self.width(), self.height(), self.depth());
        let (sheet_w, sheet_h) = match layout {
            SliceLayout::Columns => (w * d, h),
            SliceLayout::Rows => (w, h * d),
        };
        RgbaImage::from_fn(sheet_w, sheet_h, |sx, sy| {
            let (x, y, z) = match layout {
                SliceLayout::Columns => (sx % w, sy, sx / w),
                SliceLayout::Rows => (sx, sy % h, sy / h),
            };
            image::Rgba(self.texels()[(x + w * (y + h * z)) as usize])
        })
    }

    /// Writes the slices as one sheet PNG at `path` (no descriptor).
    pub fn write_sheet(&self, path: &Path, layout: SliceLayout) -> Result<(), VolumeError> {
        let bytes = encode_png(&self.to_sheet(layout)).map_err(|f| f.at(path))?;
        write(path, &bytes)
    }

    /// Saves the volume as the descriptor `descriptor` (e.g. `dir/name.tone`) plus the
    /// sheet `dir/name.png`, side by side, in the layout [`ToneVolume::load`] reads.
    /// Returns the written paths, descriptor first.
    pub fn save(&self, descriptor: &Path) -> Result<Vec<PathBuf>, VolumeError> {
        let sheet_path = descriptor.with_extension("png");
        let sheet_name = file_name(&sheet_path)?;
        self.write_sheet(&sheet_path, SliceLayout::Columns)?;
        let text = Descriptor {
            source: SliceSource::Sheet {
                image: sheet_name,
                slices: self.depth(),
                layout: SliceLayout::Columns,
            },
            filter: self.filter(),
            address: self.address(),
        }
        .to_text();
        write(descriptor, text.as_bytes())?;
        Ok(vec![descriptor.to_path_buf(), sheet_path])
    }

    /// Saves the volume as the descriptor `descriptor` (e.g. `dir/name.tone`) plus one PNG
    /// per slice, `dir/name.z00.png`, `dir/name.z01.png`, …. Returns the written paths,
    /// descriptor first.
    pub fn save_slices(&self, descriptor: &Path) -> Result<Vec<PathBuf>, VolumeError> {
        let digits = self.depth().saturating_sub(1).to_string().len().max(2);
        let mut written = vec![descriptor.to_path_buf()];
        let mut names = Vec::new();
        for z in 0..self.depth() {
            let path = descriptor.with_extension(format!("z{z:0digits$}.png"));
            let Some(slice) = self.slice(z) else { break };
            let bytes = encode_png(&slice).map_err(|f| f.at(&path))?;
            write(&path, &bytes)?;
            names.push(file_name(&path)?);
            written.push(path);
        }
        let text = Descriptor {
            source: SliceSource::List(names),
            filter: self.filter(),
            address: self.address(),
        }
        .to_text();
        write(descriptor, text.as_bytes())?;
        Ok(written)
    }
}

fn file_name(path: &Path) -> Result<String, VolumeError> {
    path.file_name()
        .and_then(|n| n.to_str())
        .filter(|n| !n.contains('#'))
        .map(str::to_owned)
        .ok_or_else(|| {
            descriptor_fault(0, "file name must be UTF-8 and must not contain `#`").at(path)
        })
}
