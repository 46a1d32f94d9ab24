//! Tone volumes: the 3D toon textures.
//!
//! A [`ToneVolume`] is an sRGB RGBA8 3D texture with its sampler settings. The material
//! looks it up with three shading terms, one per axis (texture coordinates u=x, v=y, w=z,
//! each in [0, 1]):
//!
//! * **x** — mostly the lighting term n·l mapped to [0, 1]: dark at 0, lit at 1;
//! * **y** — a view term: n·v (near 0 = silhouette), a reflection term, or depth;
//! * **z** — a geometry term: curvature or saliency combined with light or view.
//!
//! Screen-tone volumes differ: x and y are screen coordinates within a repeating tile and
//! z is the tone level (0 = dark = dense pattern, 1 = light = empty paper).
//!
//! # Texel layout and sampling convention
//!
//! Texels are stored x fastest, then y, then z: slice `z` is an ordinary image whose row 0
//! is v = 0 (the top row of the PNG). Sampling follows the GPU convention: coordinate `c`
//! on an axis of `N` texels addresses texel space `c * N - 0.5`, so texel `i` is hit
//! exactly at its centre `c = (i + 0.5) / N`. With [`VolumeFilter::Nearest`] texel `i`
//! covers `c` in `[i / N, (i + 1) / N)`, which gives hard toon bands with no bleeding.
//! With [`VolumeFilter::Linear`] a band's colour is pure only at texel centres, and two
//! neighbouring texels blend over one texel width; to keep a linear band pure, paint it
//! at least two texels wide, or sample at the centres `(i + 0.5) / N`.
//!
//! # Colour space
//!
//! Texels are sRGB-encoded (`Rgba8UnormSrgb`); alpha is linear. The GPU decodes sRGB to
//! linear *before* filtering, and [`ToneVolume::sample`] mirrors that: it returns linear
//! RGBA, interpolated in linear space.
//!
//! # Files
//!
//! See [`file`](mod@file) for the `.tone` descriptor and the PNG layouts, [`loader`] for the Bevy
//! asset loader with hot reload, and [`presets`] for the shipped volumes.

mod error;
pub mod file;
pub mod loader;
pub mod presets;

pub use error::{VolumeError, VolumeFault};
pub use file::SliceLayout;
pub use loader::{ToneVolumeLimit, ToneVolumeLoader, ToneVolumeLoaderSettings, ToneVolumePlugin};
pub use presets::{
    Preset, SHADOW_TONE_SLICES, contact_sheet as preset_contact_sheet, write_preset_sheets,
    write_presets,
};

use bevy::asset::RenderAssetUsages;
use bevy::color::Srgba;
use bevy::image::{Image, ImageAddressMode, ImageFilterMode, ImageSampler, ImageSamplerDescriptor};
use bevy::math::{Vec3, Vec4};
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use image::RgbaImage;

/// Largest extent per axis, in texels: wgpu's default `max_texture_dimension_3d` (2048),
/// the limit every WebGPU device supports without asking for more. WebGL2 allows 256: the
/// asset loader also checks the render device's own limit ([`ToneVolumeLimit`]) and rejects
/// a larger volume, naming the file and the limit; a volume built in code and added as an
/// `Image` must fit the device itself (`RenderDevice::limits().max_texture_dimension_3d`).
pub const MAX_VOLUME_DIMENSION: u32 = 2048;

/// How texels are filtered, on all three axes alike.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum VolumeFilter {
    /// Trilinear interpolation between the eight nearest texel centres (in linear colour).
    #[default]
    Linear,
    /// The texel containing the coordinate: hard toon bands.
    Nearest,
}

/// What happens to a coordinate outside [0, 1] on one axis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum VolumeAddress {
    /// Clamp to the edge texel: for lighting, view and geometry terms.
    #[default]
    Clamp,
    /// Wrap around: for patterns that tile (screen tone).
    Repeat,
}

/// An sRGB RGBA8 3D toon texture with its filter and per-axis addressing.
///
/// Build one from texels ([`ToneVolume::new`], [`ToneVolume::from_fn`]), a 1D ramp
/// ([`ToneVolume::from_ramp`]), a 2D X-Toon texture ([`ToneVolume::from_xtoon`],
/// [`ToneVolume::from_xtoon_pair`]), slices ([`ToneVolume::from_slices`]), files
/// ([`ToneVolume::load`] and the functions in [`file`](mod@file)) or a [`Preset`]. Turn it into a
/// Bevy [`Image`] with [`ToneVolume::to_image`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ToneVolume {
    width: u32,
    height: u32,
    depth: u32,
    texels: Vec<[u8; 4]>,
    filter: VolumeFilter,
    address: [VolumeAddress; 3],
}

/// Checks an extent against zero size and the device limit.
pub(crate) fn check_extent(width: u32, height: u32, depth: u32) -> Result<(), VolumeFault> {
    if width == 0 || height == 0 || depth == 0 {
        return Err(VolumeFault::ZeroSize {
            width,
            height,
            depth,
        });
    }
    if width.max(height).max(depth) > MAX_VOLUME_DIMENSION {
        return Err(VolumeFault::TooLarge {
            width,
            height,
            depth,
            limit: MAX_VOLUME_DIMENSION,
        });
    }
    Ok(())
}

impl ToneVolume {
    /// A volume from sRGB RGBA8 texels, x fastest, then y, then z.
    ///
    /// Filter [`VolumeFilter::Linear`], addressing [`VolumeAddress::Clamp`] on all axes;
    /// change them with [`ToneVolume::with_filter`] and [`ToneVolume::with_address`].
    pub fn new(
        width: u32,
        height: u32,
        depth: u32,
        texels: Vec<[u8; 4]>,
    ) -> Result<ToneVolume, VolumeError> {
        check_extent(width, height, depth).map_err(VolumeError::Build)?;
        let expected = width as usize * height as usize * depth as usize;
        if texels.len() != expected {
            return Err(VolumeError::Build(VolumeFault::DataLength {
                width,
                height,
                depth,
                expected,
                found: texels.len(),
            }));
        }
        Ok(ToneVolume {
            width,
            height,
            depth,
            texels,
            filter: VolumeFilter::default(),
            address: [VolumeAddress::default(); 3],
        })
    }

    /// A volume whose texels come from `colour(uvw)`, evaluated at each texel centre
    /// `((x + 0.5) / width, (y + 0.5) / height, (z + 0.5) / depth)`.
    ///
    /// `colour` returns *linear* RGBA in [0, 1] (values outside are clamped); it is
    /// encoded to sRGB, alpha stays linear.
    pub fn from_fn(
        width: u32,
        height: u32,
        depth: u32,
        color: impl Fn(Vec3) -> Vec4,
    ) -> Result<ToneVolume, VolumeError> {
        check_extent(width, height, depth).map_err(VolumeError::Build)?;
        let mut texels = Vec::with_capacity(width as usize * height as usize * depth as usize);
        for z in 0..depth {
            for y in 0..height {
                for x in 0..width {
                    let center = Vec3::new(
                        (x as f32 + 0.5) / width as f32,
                        (y as f32 + 0.5) / height as f32,
                        (z as f32 + 0.5) / depth as f32,
                    );
                    texels.push(encode_linear(color(center)));
                }
            }
        }
        ToneVolume::new(width, height, depth, texels)
    }

    /// A 1D toon ramp (Harris 2000) indexed by x: `ramp.len()` × 1 × 1 texels, sRGB RGBA8,
    /// first entry at x = 0 (dark side). Clamp addressing makes y and z irrelevant.
    pub fn from_ramp(ramp: &[[u8; 4]]) -> Result<ToneVolume, VolumeError> {
        let width = u32::try_from(ramp.len()).unwrap_or(u32::MAX);
        ToneVolume::new(width, 1, 1, ramp.to_vec())
    }

    /// A 2D X-Toon texture (x across, y down) replicated into `depth` identical z-slices.
    pub fn from_xtoon(texture: &RgbaImage, depth: u32) -> Result<ToneVolume, VolumeError> {
        let (width, height) = texture.dimensions();
        check_extent(width, height, depth).map_err(VolumeError::Build)?;
        let slice: Vec<[u8; 4]> = texture.pixels().map(|p| p.0).collect();
        let texels = slice.repeat(depth as usize);
        ToneVolume::new(width, height, depth, texels)
    }

    /// Two 2D X-Toon textures of the same size interpolated along z: slice 0 is `near`,
    /// slice `depth - 1` is `far`, slices between are blended in linear colour.
    /// `depth` must be at least 2.
    pub fn from_xtoon_pair(
        near: &RgbaImage,
        far: &RgbaImage,
        depth: u32,
    ) -> Result<ToneVolume, VolumeError> {
        if near.dimensions() != far.dimensions() {
            return Err(VolumeError::Build(VolumeFault::SliceSizeMismatch {
                first: "near".into(),
                expected: near.dimensions(),
                found: far.dimensions(),
            }));
        }
        if depth < 2 {
            return Err(VolumeError::Build(VolumeFault::ZeroSize {
                width: near.width(),
                height: near.height(),
                depth,
            }));
        }
        let (width, height) = near.dimensions();
        check_extent(width, height, depth).map_err(VolumeError::Build)?;
        let mut texels = Vec::with_capacity(width as usize * height as usize * depth as usize);
        for z in 0..depth {
            let t = z as f32 / (depth - 1) as f32;
            for (a, b) in near.pixels().zip(far.pixels()) {
                texels.push(encode_linear(decode_texel(a.0).lerp(decode_texel(b.0), t)));
            }
        }
        ToneVolume::new(width, height, depth, texels)
    }

    /// A volume from z-slices of equal size, slice 0 at z = 0.
    pub fn from_slices(slices: &[RgbaImage]) -> Result<ToneVolume, VolumeError> {
        let depth = u32::try_from(slices.len()).unwrap_or(u32::MAX);
        let Some(first) = slices.first() else {
            return Err(VolumeError::Build(VolumeFault::ZeroSize {
                width: 0,
                height: 0,
                depth: 0,
            }));
        };
        let (width, height) = first.dimensions();
        check_extent(width, height, depth).map_err(VolumeError::Build)?;
        let mut texels = Vec::with_capacity(width as usize * height as usize * slices.len());
        for (index, slice) in slices.iter().enumerate() {
            if slice.dimensions() != (width, height) {
                return Err(VolumeError::Build(VolumeFault::SliceSizeMismatch {
                    first: format!("slice 0 (slice {index} differs)").into(),
                    expected: (width, height),
                    found: slice.dimensions(),
                }));
            }
            texels.extend(slice.pixels().map(|p| p.0));
        }
        ToneVolume::new(width, height, depth, texels)
    }

    /// Loads a volume described by a `.tone` descriptor file; see [`file`](mod@file).
    pub fn load(descriptor: impl AsRef<std::path::Path>) -> Result<ToneVolume, VolumeError> {
        file::load_descriptor_file(descriptor.as_ref())
    }

    /// This volume with filter `filter`.
    pub fn with_filter(mut self, filter: VolumeFilter) -> ToneVolume {
        self.filter = filter;
        self
    }

    /// This volume with addressing `[u, v, w]` for the x, y and z axes.
    pub fn with_address(mut self, address: [VolumeAddress; 3]) -> ToneVolume {
        self.address = address;
        self
    }

    /// Texels along x.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Texels along y.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Texels along z (the slice count).
    pub fn depth(&self) -> u32 {
        self.depth
    }

    /// The filter used on all axes.
    pub fn filter(&self) -> VolumeFilter {
        self.filter
    }

    /// Addressing of the x, y and z axes.
    pub fn address(&self) -> [VolumeAddress; 3] {
        self.address
    }

    /// All texels, sRGB RGBA8, x fastest, then y, then z.
    pub fn texels(&self) -> &[[u8; 4]] {
        &self.texels
    }

    /// The sRGB RGBA8 texel at integer coordinates, or `None` outside the volume.
    pub fn texel(&self, x: u32, y: u32, z: u32) -> Option<[u8; 4]> {
        if x >= self.width || y >= self.height || z >= self.depth {
            return None;
        }
        Some(self.texels[self.index(x, y, z)])
    }

    /// Slice `z` as an image (x across, y down), or `None` if `z >= depth`.
    pub fn slice(&self, z: u32) -> Option<RgbaImage> {
        if z >= self.depth {
            return None;
        }
        let per_slice = self.width as usize * self.height as usize;
        let start = z as usize * per_slice;
        let bytes = self.texels[start..start + per_slice]
            .iter()
            .flatten()
            .copied()
            .collect();
        RgbaImage::from_raw(self.width, self.height, bytes)
    }

    fn index(&self, x: u32, y: u32, z: u32) -> usize {
        x as usize + self.width as usize * (y as usize + self.height as usize * z as usize)
    }

    fn linear_texel(&self, x: u32, y: u32, z: u32) -> Vec4 {
        decode_texel(self.texels[self.index(x, y, z)])
    }

    /// Samples the volume at `uvw` exactly as the GPU sampler built by
    /// [`ToneVolume::to_image`] does, returning **linear** RGBA.
    ///
    /// Per axis of `N` texels with coordinate `c`:
    /// * nearest: texel `floor(c * N)`, clamped to `[0, N - 1]` or wrapped modulo `N`;
    /// * linear: texel space `t = c * N - 0.5`, neighbours `floor(t)` and `floor(t) + 1`
    ///   (each clamped or wrapped) weighted by `fract(t)`, trilinearly, after sRGB
    ///   decoding of each texel.
    ///
    /// GPUs quantise the linear weights (typically to 8 bits) and may decode sRGB with a
    /// table; expect agreement within about 1/255 per channel.
    pub fn sample(&self, uvw: Vec3) -> Vec4 {
        let extent = [self.width, self.height, self.depth];
        let coords = uvw.to_array();
        match self.filter {
            VolumeFilter::Nearest => {
                let [x, y, z] = std::array::from_fn(|axis| {
                    nearest_index(coords[axis], extent[axis], self.address[axis])
                });
                self.linear_texel(x, y, z)
            }
            VolumeFilter::Linear => {
                let taps: [(u32, u32, f32); 3] = std::array::from_fn(|axis| {
                    linear_taps(coords[axis], extent[axis], self.address[axis])
                });
                let [(x0, x1, tx), (y0, y1, ty), (z0, z1, tz)] = taps;
                let plane = |z| {
                    let row = |y| {
                        self.linear_texel(x0, y, z)
                            .lerp(self.linear_texel(x1, y, z), tx)
                    };
                    row(y0).lerp(row(y1), ty)
                };
                plane(z0).lerp(plane(z1), tz)
            }
        }
    }

    /// The sampler descriptor matching [`ToneVolume::filter`] and [`ToneVolume::address`]
    /// (no mipmaps).
    pub fn sampler_descriptor(&self) -> ImageSamplerDescriptor {
        let filter = match self.filter {
            VolumeFilter::Linear => ImageFilterMode::Linear,
            VolumeFilter::Nearest => ImageFilterMode::Nearest,
        };
        let address = |mode| match mode {
            VolumeAddress::Clamp => ImageAddressMode::ClampToEdge,
            VolumeAddress::Repeat => ImageAddressMode::Repeat,
        };
        ImageSamplerDescriptor {
            label: Some("tone_volume".to_owned()),
            address_mode_u: address(self.address[0]),
            address_mode_v: address(self.address[1]),
            address_mode_w: address(self.address[2]),
            mag_filter: filter,
            min_filter: filter,
            mipmap_filter: ImageFilterMode::Nearest,
            ..ImageSamplerDescriptor::default()
        }
    }

    /// A Bevy 3D [`Image`] (`TextureDimension::D3`, `Rgba8UnormSrgb`) with this volume's
    /// sampler, kept in both the main and render worlds.
    pub fn to_image(&self) -> Image {
        self.to_image_with_usage(RenderAssetUsages::default())
    }

    /// Like [`ToneVolume::to_image`] with explicit asset usage (e.g. render world only, to
    /// drop the CPU copy once uploaded).
    pub fn to_image_with_usage(&self, usage: RenderAssetUsages) -> Image {
        let mut image = Image::new(
            Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: self.depth,
            },
            TextureDimension::D3,
            self.texels.iter().flatten().copied().collect(),
            TextureFormat::Rgba8UnormSrgb,
            usage,
        );
        image.sampler = ImageSampler::Descriptor(self.sampler_descriptor());
        image
    }

    /// Reads a volume back from a Bevy [`Image`] made by [`ToneVolume::to_image`] or the
    /// [`ToneVolumeLoader`]: 3D, `Rgba8UnormSrgb`, with CPU data. Filter and addressing
    /// come from the sampler (a default sampler reads as linear and clamped; mirrored or
    /// border addressing read as clamp).
    pub fn from_image(image: &Image) -> Result<ToneVolume, VolumeError> {
        let not_a_volume = |reason: String| VolumeError::Build(VolumeFault::NotAVolume { reason });
        let descriptor = &image.texture_descriptor;
        if descriptor.dimension != TextureDimension::D3 {
            return Err(not_a_volume(format!(
                "dimension {:?}, expected D3",
                descriptor.dimension
            )));
        }
        if descriptor.format != TextureFormat::Rgba8UnormSrgb {
            return Err(not_a_volume(format!(
                "format {:?}, expected Rgba8UnormSrgb",
                descriptor.format
            )));
        }
        let Some(data) = &image.data else {
            return Err(not_a_volume("no CPU-side data".to_owned()));
        };
        let size = descriptor.size;
        // Only the first mip level belongs to the volume proper.
        let needed =
            size.width as usize * size.height as usize * size.depth_or_array_layers as usize * 4;
        if data.len() < needed {
            return Err(not_a_volume(format!(
                "{} bytes of data, {needed} needed",
                data.len()
            )));
        }
        let texels = data[..needed]
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let volume = ToneVolume::new(size.width, size.height, size.depth_or_array_layers, texels)?;
        let (filter, address) = match &image.sampler {
            ImageSampler::Default => (VolumeFilter::Linear, [VolumeAddress::Clamp; 3]),
            ImageSampler::Descriptor(sampler) => {
                let filter = match sampler.mag_filter {
                    ImageFilterMode::Nearest => VolumeFilter::Nearest,
                    ImageFilterMode::Linear => VolumeFilter::Linear,
                };
                let address = |mode| match mode {
                    ImageAddressMode::Repeat => VolumeAddress::Repeat,
                    _ => VolumeAddress::Clamp,
                };
                (
                    filter,
                    [
                        address(sampler.address_mode_u),
                        address(sampler.address_mode_v),
                        address(sampler.address_mode_w),
                    ],
                )
            }
        };
        Ok(volume.with_filter(filter).with_address(address))
    }
}

fn wrap_or_clamp(index: i64, extent: u32, address: VolumeAddress) -> u32 {
    let extent = i64::from(extent);
    let wrapped = match address {
        VolumeAddress::Clamp => index.clamp(0, extent - 1),
        VolumeAddress::Repeat => index.rem_euclid(extent),
    };
    // In range [0, extent) by construction, and extent fits in u32.
    wrapped as u32
}

/// Texel index for nearest filtering: `floor(c * N)`, clamped or wrapped.
fn nearest_index(coordinate: f32, extent: u32, address: VolumeAddress) -> u32 {
    // `as` saturates infinities and maps NaN to 0, so no input can panic here.
    let index = (f64::from(coordinate) * f64::from(extent)).floor() as i64;
    wrap_or_clamp(index, extent, address)
}

/// The two texels and the weight of the second one for linear filtering.
fn linear_taps(coordinate: f32, extent: u32, address: VolumeAddress) -> (u32, u32, f32) {
    let texel_space = f64::from(coordinate) * f64::from(extent) - 0.5;
    let lower = texel_space.floor();
    let weight = if texel_space.is_finite() {
        (texel_space - lower) as f32
    } else {
        0.0
    };
    let lower = lower as i64;
    (
        wrap_or_clamp(lower, extent, address),
        wrap_or_clamp(lower.saturating_add(1), extent, address),
        weight,
    )
}

/// sRGB transfer function, decoding: 8-bit code value to linear [0, 1].
pub fn srgb_to_linear(code: u8) -> f32 {
    Srgba::gamma_function(f32::from(code) / 255.0)
}

/// sRGB transfer function, encoding: linear [0, 1] (clamped) to the nearest 8-bit code.
pub fn linear_to_srgb(linear: f32) -> u8 {
    let l = if linear.is_nan() {
        0.0
    } else {
        linear.clamp(0.0, 1.0)
    };
    (Srgba::gamma_function_inverse(l) * 255.0).round() as u8
}

/// Decodes an sRGB RGBA8 texel to linear RGBA (alpha is already linear).
pub fn decode_texel(texel: [u8; 4]) -> Vec4 {
    Vec4::new(
        srgb_to_linear(texel[0]),
        srgb_to_linear(texel[1]),
        srgb_to_linear(texel[2]),
        f32::from(texel[3]) / 255.0,
    )
}

/// Encodes linear RGBA (clamped to [0, 1]) to an sRGB RGBA8 texel (alpha stays linear).
pub fn encode_linear(color: Vec4) -> [u8; 4] {
    let alpha = if color.w.is_nan() {
        0.0
    } else {
        color.w.clamp(0.0, 1.0)
    };
    [
        linear_to_srgb(color.x),
        linear_to_srgb(color.y),
        linear_to_srgb(color.z),
        (alpha * 255.0).round() as u8,
    ]
}
