//! Curvature and saliency baked into glTF files as the custom vertex attributes
//! `_CURVATURE` and `_SALIENCY` (`FLOAT` `SCALAR`, values in `[0, 1]`).
//!
//! [`bake_gltf`] reads a `.gltf` or `.glb`, analyses every triangle primitive with the
//! same code as the runtime analysis ([`xtoon_geometry::analyze_geometry`]) and writes a
//! self-contained `.glb`: every buffer and image is embedded, everything else in the
//! file (nodes, materials, extensions, extras) is kept as it was.
//!
//! Apps load the attributes with [`bevy_xtoon::gltf::xtoon_gltf_plugin`]; the plugin then
//! finds them in the meshes and computes nothing.

use std::fmt;
use std::path::{Path, PathBuf};

use std::collections::HashMap;

use gltf::json::Value;
use gltf::json::serialize::to_vec;
use std::borrow::Cow;

use xtoon_geometry::io::MeshLoadError;
use xtoon_geometry::io::gltf::GltfFile;
use xtoon_geometry::{
    AnalysisOptions, AnalyzeError, GeometryAttributes, GeometryNeeds, Quantity, analyze_geometry,
};

/// What [`bake_gltf_with`] computes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BakeOptions {
    /// Analysis parameters; the defaults match the plugin's.
    pub analysis: AnalysisOptions,
    /// Attributes to write (both by default).
    pub needs: GeometryNeeds,
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            analysis: AnalysisOptions::default(),
            needs: GeometryNeeds::ALL,
        }
    }
}

/// Why a primitive was left without attributes.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SkipReason {
    /// Not a triangle list.
    #[error("primitive mode {0} is not TRIANGLES")]
    Mode(String),
    /// Its POSITION or index data cannot be read (missing, not `FLOAT` `VEC3`, out of
    /// range, …): the reader's one-line message.
    #[error("{0}")]
    Unreadable(String),
    /// The analysis failed (NaN positions, degenerate geometry, …).
    #[error(transparent)]
    Analysis(AnalyzeError),
}

/// What happened to one primitive.
#[derive(Clone, Debug, PartialEq)]
pub struct PrimitiveReport {
    /// Index of the glTF mesh.
    pub mesh: usize,
    /// Index of the primitive in the mesh.
    pub primitive: usize,
    /// The mesh's name, if any.
    pub name: Option<String>,
    /// Vertices of the primitive.
    pub vertices: usize,
    /// The attributes written, or why none were.
    pub outcome: Result<GeometryNeeds, SkipReason>,
}

/// Summary of a bake.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BakeReport {
    /// One entry per primitive, in file order.
    pub primitives: Vec<PrimitiveReport>,
    /// Size of the written file.
    pub output_bytes: usize,
}

impl BakeReport {
    /// Primitives that got attributes.
    pub fn baked(&self) -> usize {
        self.primitives.iter().filter(|p| p.outcome.is_ok()).count()
    }
}

impl fmt::Display for BakeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "baked {} of {} primitives ({} bytes written)",
            self.baked(),
            self.primitives.len(),
            self.output_bytes
        )?;
        for p in &self.primitives {
            if let Err(reason) = &p.outcome {
                let name = p.name.as_deref().unwrap_or("unnamed");
                write!(
                    f,
                    "; mesh {} ({name}) primitive {}: {reason}",
                    p.mesh, p.primitive
                )?;
            }
        }
        Ok(())
    }
}

/// Why a file could not be baked.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    /// The input could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The output could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The input is not valid glTF (the message names the file and the fault).
    #[error("{source}")]
    Gltf {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: MeshLoadError,
    },
    /// The geometry is compressed by an extension this baker cannot decode.
    #[error("{path} requires the extension {extension}, whose geometry cannot be read here")]
    UnsupportedExtension {
        /// The file.
        path: PathBuf,
        /// The extension.
        extension: String,
    },
    /// A buffer or image the file refers to could not be read or embedded.
    #[error("{path}: cannot embed `{uri}`: {message}")]
    Resource {
        /// The glTF file.
        path: PathBuf,
        /// The URI in the file.
        uri: String,
        /// What went wrong.
        message: String,
    },
    /// The JSON does not have the structure its validation promised.
    #[error("{path}: unexpected glTF JSON structure: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// What was expected.
        message: String,
    },
    /// The output would not fit the 4 GiB limit of GLB.
    #[error("the baked GLB would be {bytes} bytes, over the 4 GiB limit of the format")]
    TooLarge {
        /// The size it would have.
        bytes: usize,
    },
    /// No primitive could be baked (the report says why for each).
    #[error("{path}: nothing baked: {report}")]
    NothingBaked {
        /// The file.
        path: PathBuf,
        /// Per-primitive reasons.
        report: BakeReport,
    },
}

/// Extensions whose geometry is compressed: positions cannot be read without decoding.
const COMPRESSION_EXTENSIONS: [&str; 3] = [
    "KHR_draco_mesh_compression",
    "EXT_meshopt_compression",
    "KHR_mesh_quantization",
];

/// Bakes `_CURVATURE` and `_SALIENCY` into `input` (`.gltf` or `.glb`) and writes a
/// self-contained `.glb` to `output`, with the plugin's default analysis settings.
pub fn bake_gltf(input: &Path, output: &Path) -> Result<BakeReport, BakeError> {
    bake_gltf_with(input, output, &BakeOptions::default())
}

/// [`bake_gltf`] with explicit options.
pub fn bake_gltf_with(
    input: &Path,
    output: &Path,
    options: &BakeOptions,
) -> Result<BakeReport, BakeError> {
    let path = input.to_path_buf();
    // The same reader as `xtoon analyze` and every other tool: one set of accepted files.
    let file = GltfFile::read(input).map_err(|error| match error {
        MeshLoadError::Io { path, source } => BakeError::Read { path, source },
        other => BakeError::Gltf {
            path: path.clone(),
            source: other,
        },
    })?;
    let document = file.document();
    for extension in document.extensions_required() {
        if COMPRESSION_EXTENSIONS.contains(&extension) {
            return Err(BakeError::UnsupportedExtension {
                path,
                extension: extension.to_owned(),
            });
        }
    }
    let base = input.parent().unwrap_or(Path::new("."));
    let buffers = file.buffers();

    let mut report = BakeReport::default();
    let mut results: Vec<(usize, usize, GeometryAttributes)> = Vec::new();
    // Primitives sharing their vertex and index data are analysed once.
    let mut cache: HashMap<(usize, Option<usize>), Result<GeometryAttributes, SkipReason>> =
        HashMap::new();
    for mesh in document.meshes() {
        for primitive in mesh.primitives() {
            let vertices = primitive
                .get(&gltf::Semantic::Positions)
                .map_or(0, |a| a.count());
            let outcome = match primitive.mode() {
                gltf::mesh::Mode::Triangles => {
                    let key = (
                        primitive
                            .get(&gltf::Semantic::Positions)
                            .map_or(usize::MAX, |a| a.index()),
                        primitive.indices().map(|a| a.index()),
                    );
                    cache
                        .entry(key)
                        .or_insert_with(|| analyze_primitive(&file, &primitive, options))
                        .clone()
                }
                mode => Err(SkipReason::Mode(format!("{mode:?}"))),
            };
            let written = outcome
                .as_ref()
                .map(GeometryAttributes::computed)
                .map_err(Clone::clone);
            if let Ok(attributes) = outcome {
                results.push((mesh.index(), primitive.index(), attributes));
            }
            report.primitives.push(PrimitiveReport {
                mesh: mesh.index(),
                primitive: primitive.index(),
                name: mesh.name().map(str::to_owned),
                vertices,
                outcome: written,
            });
        }
    }
    if report.baked() == 0 {
        return Err(BakeError::NothingBaked { path, report });
    }

    let mut json: Value =
        gltf::json::deserialize::from_slice(file.json()).map_err(|e| BakeError::Json {
            path: path.clone(),
            message: e.to_string(),
        })?;
    let mut writer = GlbWriter::default();
    writer.embed_buffers(&mut json, buffers, &path)?;
    writer.embed_images(&mut json, base, &path)?;
    for (mesh, primitive, attributes) in &results {
        for quantity in Quantity::ALL {
            let Some(values) = attributes.get(quantity) else {
                continue;
            };
            let name = quantity.info().gltf_attribute;
            let accessor = writer.add_scalar_accessor(&mut json, values, &path)?;
            let attributes = json
                .pointer_mut(&format!("/meshes/{mesh}/primitives/{primitive}/attributes"))
                .and_then(Value::as_object_mut)
                .ok_or_else(|| BakeError::Json {
                    path: path.clone(),
                    message: format!("mesh {mesh} primitive {primitive} has no attributes"),
                })?;
            attributes.insert(name.to_owned(), Value::from(accessor));
        }
    }
    let glb = writer.finish(&mut json, &path)?;
    write_atomically(output, &glb).map_err(|source| BakeError::Write {
        path: output.to_path_buf(),
        source,
    })?;
    report.output_bytes = glb.len();
    Ok(report)
}

/// Writes `bytes` to a temporary file beside `path` and renames it over `path`, so an
/// interrupted bake leaves either the old file or the whole new one, never half a GLB.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().map_or_else(
        || std::ffi::OsString::from("baked.glb"),
        std::ffi::OsStr::to_os_string,
    );
    let mut temporary = std::ffi::OsString::from(".");
    temporary.push(&name);
    temporary.push(format!(".{}.tmp", std::process::id()));
    let temporary = path.with_file_name(temporary);
    let written =
        std::fs::write(&temporary, bytes).and_then(|()| std::fs::rename(&temporary, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    written
}

/// Where [`bake_many`] writes `input`: `out_dir/<input's stem>.glb`.
pub fn baked_path(input: &Path, out_dir: &Path) -> PathBuf {
    let stem = input.file_stem().unwrap_or(input.as_os_str());
    out_dir.join(stem).with_extension("glb")
}

/// Bakes every input into [`baked_path`] under `out_dir` (created if missing), files in
/// parallel. A failure stays with its file: the others are baked all the same. `done` is
/// called once per file as it finishes, from whichever thread baked it. Results are in
/// input order.
pub fn bake_many(
    inputs: &[PathBuf],
    out_dir: &Path,
    options: &BakeOptions,
    done: impl Fn(&Path, &Result<BakeReport, BakeError>) + Sync,
) -> Vec<Result<BakeReport, BakeError>> {
    use rayon::prelude::*;
    if let Err(source) = std::fs::create_dir_all(out_dir) {
        let kind = source.kind();
        return inputs
            .iter()
            .map(|_| {
                Err(BakeError::Write {
                    path: out_dir.to_path_buf(),
                    source: std::io::Error::new(kind, source.to_string()),
                })
            })
            .collect();
    }
    inputs
        .par_iter()
        .map(|input| {
            let result = bake_gltf_with(input, &baked_path(input, out_dir), options);
            done(input, &result);
            result
        })
        .collect()
}

fn analyze_primitive(
    file: &GltfFile,
    primitive: &gltf::Primitive<'_>,
    options: &BakeOptions,
) -> Result<GeometryAttributes, SkipReason> {
    let mesh = file
        .primitive_mesh(primitive)
        .map_err(|error| SkipReason::Unreadable(error.to_string()))?;
    let mut attributes = analyze_geometry(
        &mesh.positions,
        Some(&mesh.indices),
        options.needs,
        &options.analysis,
    )
    .map_err(SkipReason::Analysis)?;
    // The curvature comes with saliency for free; write only what was asked for.
    attributes.retain(options.needs);
    Ok(attributes)
}

/// Builds the single binary chunk of the output and the JSON entries pointing into it.
#[derive(Default)]
struct GlbWriter {
    bin: Vec<u8>,
}

impl GlbWriter {
    /// Appends `bytes` 4-byte aligned (the strictest alignment any accessor needs);
    /// returns their offset.
    fn append(&mut self, bytes: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        offset
    }

    fn array<'a>(
        json: &'a mut Value,
        key: &str,
        path: &Path,
    ) -> Result<&'a mut Vec<Value>, BakeError> {
        let root = json.as_object_mut().ok_or_else(|| BakeError::Json {
            path: path.to_path_buf(),
            message: "the root is not an object".to_owned(),
        })?;
        root.entry(key.to_owned())
            .or_insert_with(|| Value::Array(Vec::new()))
            .as_array_mut()
            .ok_or_else(|| BakeError::Json {
                path: path.to_path_buf(),
                message: format!("`{key}` is not an array"),
            })
    }

    fn add_view(
        &mut self,
        json: &mut Value,
        offset: usize,
        length: usize,
        target: Option<u32>,
        path: &Path,
    ) -> Result<usize, BakeError> {
        let views = Self::array(json, "bufferViews", path)?;
        let mut view = vec![
            ("buffer", Value::from(0)),
            ("byteOffset", Value::from(offset)),
            ("byteLength", Value::from(length)),
        ];
        if let Some(target) = target {
            view.push(("target", Value::from(target)));
        }
        views.push(Value::from_iter(view));
        Ok(views.len() - 1)
    }

    /// Moves every original buffer into the binary chunk and re-points the buffer views.
    fn embed_buffers(
        &mut self,
        json: &mut Value,
        buffers: &[gltf::buffer::Data],
        path: &Path,
    ) -> Result<(), BakeError> {
        let declared: Vec<usize> = Self::array(json, "buffers", path)?
            .iter()
            .map(|b| b.get("byteLength").and_then(Value::as_u64).unwrap_or(0) as usize)
            .collect();
        let mut offsets = Vec::with_capacity(buffers.len());
        for (data, &length) in buffers.iter().zip(&declared) {
            let length = length.min(data.0.len());
            offsets.push(self.append(&data.0[..length]));
        }
        for view in Self::array(json, "bufferViews", path)? {
            let Some(view) = view.as_object_mut() else {
                continue;
            };
            let buffer = view.get("buffer").and_then(Value::as_u64).unwrap_or(0) as usize;
            let offset = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
            let base = offsets
                .get(buffer)
                .copied()
                .ok_or_else(|| BakeError::Json {
                    path: path.to_path_buf(),
                    message: format!("a buffer view refers to missing buffer {buffer}"),
                })?;
            view.insert("buffer".to_owned(), Value::from(0));
            view.insert("byteOffset".to_owned(), Value::from(base + offset));
        }
        Ok(())
    }

    /// Embeds images referred to by relative URIs (data URIs are already self-contained).
    fn embed_images(
        &mut self,
        json: &mut Value,
        base: &Path,
        path: &Path,
    ) -> Result<(), BakeError> {
        let uris: Vec<(usize, String)> = Self::array(json, "images", path)?
            .iter()
            .enumerate()
            .filter_map(|(i, image)| {
                let uri = image.get("uri")?.as_str()?;
                (!uri.starts_with("data:")).then(|| (i, uri.to_owned()))
            })
            .collect();
        for (index, uri) in uris {
            let file = base.join(percent_decode(&uri));
            let bytes = std::fs::read(&file).map_err(|e| BakeError::Resource {
                path: path.to_path_buf(),
                uri: uri.clone(),
                message: e.to_string(),
            })?;
            let mime = image_mime(&bytes).ok_or_else(|| BakeError::Resource {
                path: path.to_path_buf(),
                uri: uri.clone(),
                message: "not a PNG, JPEG, KTX2 or WebP image".to_owned(),
            })?;
            let offset = self.append(&bytes);
            let view = self.add_view(json, offset, bytes.len(), None, path)?;
            let images = Self::array(json, "images", path)?;
            if let Some(image) = images.get_mut(index).and_then(Value::as_object_mut) {
                image.remove("uri");
                image.insert("bufferView".to_owned(), Value::from(view));
                image.insert("mimeType".to_owned(), Value::from(mime));
            }
        }
        Ok(())
    }

    fn add_scalar_accessor(
        &mut self,
        json: &mut Value,
        values: &[f32],
        path: &Path,
    ) -> Result<usize, BakeError> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let offset = self.append(&bytes);
        const ARRAY_BUFFER: u32 = 34962;
        let view = self.add_view(json, offset, bytes.len(), Some(ARRAY_BUFFER), path)?;
        let (min, max) = values
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        const FLOAT: u32 = 5126;
        let accessor = Value::from_iter([
            ("bufferView", Value::from(view)),
            ("componentType", Value::from(FLOAT)),
            ("count", Value::from(values.len())),
            ("type", Value::from("SCALAR")),
            ("min", Value::from(vec![min])),
            ("max", Value::from(vec![max])),
        ]);
        let accessors = Self::array(json, "accessors", path)?;
        accessors.push(accessor);
        Ok(accessors.len() - 1)
    }

    fn finish(mut self, json: &mut Value, path: &Path) -> Result<Vec<u8>, BakeError> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let buffers = Self::array(json, "buffers", path)?;
        buffers.clear();
        if !self.bin.is_empty() {
            buffers.push(Value::from_iter([(
                "byteLength",
                Value::from(self.bin.len()),
            )]));
        }
        let json_bytes = to_vec(json).map_err(|e| BakeError::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        // Header, two chunk headers and the padded JSON come on top of the binary chunk.
        let total = 12 + 8 + json_bytes.len().next_multiple_of(4) + 8 + self.bin.len();
        if total > u32::MAX as usize {
            return Err(BakeError::TooLarge { bytes: total });
        }
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: total as u32,
            },
            json: Cow::Owned(json_bytes),
            bin: (!self.bin.is_empty()).then_some(Cow::Owned(self.bin)),
        };
        glb.to_vec().map_err(|e| BakeError::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

/// The MIME type glTF uses for an image, from its leading bytes.
fn image_mime(bytes: &[u8]) -> Option<&'static str> {
    if bytes.starts_with(&[0x89, b'P', b'N', b'G']) {
        Some("image/png")
    } else if bytes.starts_with(&[0xFF, 0xD8]) {
        Some("image/jpeg")
    } else if bytes.starts_with(&[0xAB, b'K', b'T', b'X', b' ', b'2', b'0']) {
        Some("image/ktx2")
    } else if bytes.len() >= 12 && &bytes[0..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
        Some("image/webp")
    } else {
        None
    }
}

/// Decodes `%XX` escapes of a relative URI (glTF URIs are percent-encoded).
/// A relative URI as a file name: `%XX` escapes decoded, anything malformed kept as written.
fn percent_decode(uri: &str) -> String {
    percent_encoding::percent_decode_str(uri)
        .decode_utf8_lossy()
        .into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding_handles_escapes_and_stray_percents() {
        assert_eq!(percent_decode("my%20texture.png"), "my texture.png");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("a%2"), "a%2");
        assert_eq!(percent_decode("%zz"), "%zz");
    }

    #[test]
    fn image_types_are_recognized_by_signature() {
        assert_eq!(
            image_mime(&[0x89, b'P', b'N', b'G', 0x0D]),
            Some("image/png")
        );
        assert_eq!(image_mime(&[0xFF, 0xD8, 0xFF]), Some("image/jpeg"));
        assert_eq!(image_mime(b"RIFF\0\0\0\0WEBPVP8 "), Some("image/webp"));
        assert_eq!(image_mime(b"GIF89a"), None);
    }
}
