//! Errors of tone-volume building, loading and export.

use std::path::{Path, PathBuf};

/// What went wrong with a tone volume, independent of where it came from.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VolumeFault {
    /// The file could not be read or written.
    #[error("I/O error: {0}")]
    Io(#[source] std::io::Error),
    /// The bytes are not a PNG image this crate can decode.
    #[error("not a PNG image ({reason})")]
    NotAnImage {
        /// The decoder's explanation.
        reason: String,
    },
    /// A slice of a slice list differs in size from the first slice.
    #[error(
        "slice is {}x{} but the first slice {} is {}x{}; all slices must have the same size",
        found.0, found.1, first.display(), expected.0, expected.1
    )]
    SliceSizeMismatch {
        /// The first slice, whose size the others must match.
        first: PathBuf,
        /// Width and height of the first slice.
        expected: (u32, u32),
        /// Width and height of the offending slice.
        found: (u32, u32),
    },
    /// The slice count does not divide the sheet image along its layout axis.
    #[error("{slices} slices do not divide the image {axis} of {length} pixels")]
    SlicesDoNotDivide {
        /// Slice count from the descriptor.
        slices: u32,
        /// `"width"` for [`SliceLayout::Columns`](super::SliceLayout), `"height"` for rows.
        axis: &'static str,
        /// Image extent along that axis, in pixels.
        length: u32,
    },
    /// An axis has no texels (empty image, zero slices, empty folder).
    #[error("zero size {width}x{height}x{depth}; every axis needs at least one texel")]
    ZeroSize {
        /// Texels along x.
        width: u32,
        /// Texels along y.
        height: u32,
        /// Texels along z (slices).
        depth: u32,
    },
    /// An axis exceeds [`MAX_VOLUME_DIMENSION`](super::MAX_VOLUME_DIMENSION).
    #[error(
        "size {width}x{height}x{depth} exceeds the 3D texture limit of {limit} texels per axis"
    )]
    TooLarge {
        /// Texels along x.
        width: u32,
        /// Texels along y.
        height: u32,
        /// Texels along z (slices).
        depth: u32,
        /// The per-axis limit.
        limit: u32,
    },
    /// Texel data length does not match the extent.
    #[error("{found} texels given for a {width}x{height}x{depth} volume ({expected} needed)")]
    DataLength {
        /// Texels along x.
        width: u32,
        /// Texels along y.
        height: u32,
        /// Texels along z.
        depth: u32,
        /// `width * height * depth`.
        expected: usize,
        /// Texels actually given.
        found: usize,
    },
    /// The `.tone` descriptor is malformed.
    #[error("line {line}: {message}")]
    Descriptor {
        /// 1-based line number (0 when the fault concerns the file as a whole).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A Bevy [`Image`](bevy::image::Image) is not a tone volume (wrong dimension, format, no data).
    #[error("image is not a tone volume: {reason}")]
    NotAVolume {
        /// Why it was rejected.
        reason: String,
    },
    /// PNG encoding failed.
    #[error("cannot encode PNG ({reason})")]
    Encode {
        /// The encoder's explanation.
        reason: String,
    },
}

/// A tone-volume error; file errors carry the path of the file at fault.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// A fault in a file (descriptor, sheet or slice image).
    #[error("{}: {fault}", path.display())]
    File {
        /// The file at fault.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        fault: VolumeFault,
    },
    /// A fault in data given directly to a builder.
    #[error("invalid tone volume: {0}")]
    Build(#[source] VolumeFault),
}

impl VolumeError {
    /// What went wrong.
    pub fn fault(&self) -> &VolumeFault {
        match self {
            VolumeError::File { fault, .. } | VolumeError::Build(fault) => fault,
        }
    }

    /// The file at fault, if the error came from a file.
    pub fn path(&self) -> Option<&Path> {
        match self {
            VolumeError::File { path, .. } => Some(path),
            VolumeError::Build(_) => None,
        }
    }

    /// Attaches `path` to a builder error; file errors keep their own, more precise path.
    pub(crate) fn in_file(self, path: &Path) -> VolumeError {
        match self {
            VolumeError::Build(fault) => VolumeError::File {
                path: path.to_path_buf(),
                fault,
            },
            file @ VolumeError::File { .. } => file,
        }
    }
}

impl VolumeFault {
    /// Wraps this fault as an error about `path`.
    pub(crate) fn at(self, path: &Path) -> VolumeError {
        VolumeError::File {
            path: path.to_path_buf(),
            fault: self,
        }
    }
}
