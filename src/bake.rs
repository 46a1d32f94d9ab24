//! Curvature and saliency baked into glTF files as the custom vertex attributes
//! `_CURVATURE` and `_SALIENCY` (`FLOAT` `SCALAR`, values in `[0, 1]`).
//!
//! [`bake_gltf`] reads a `.gltf` or `.glb`, analyses every triangle primitive with the
//! same code as the runtime analysis ([`crate::analysis::analyze_geometry`]) and writes a
//! self-contained `.glb`: every buffer and image is embedded, everything else in the
//! file (nodes, materials, extensions, extras) is kept as it was.
//!
//! To load the attributes, the glTF plugin must know them; then the plugin finds them in
//! the meshes and computes nothing:
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_xtoon::{XToonPlugin, bake::xtoon_gltf_plugin};
//!
//! App::new().add_plugins((DefaultPlugins.set(xtoon_gltf_plugin()), XToonPlugin::default()));
//! ```

use std::borrow::Cow;
use std::fmt;
use std::path::{Path, PathBuf};

use bevy::gltf::GltfPlugin;
use bevy::math::Vec3;
use bevy::platform::collections::HashMap;
use gltf::json::Value;
use gltf::json::serialize::to_vec;

use crate::analysis::{AnalysisError, AnalysisOptions, GeometryNeeds, analyze_geometry};
use crate::material::{ATTRIBUTE_CURVATURE, ATTRIBUTE_SALIENCY};

/// The glTF attribute name of the curvature attribute.
pub const GLTF_CURVATURE: &str = "_CURVATURE";
/// The glTF attribute name of the saliency attribute.
pub const GLTF_SALIENCY: &str = "_SALIENCY";

/// Keys the glTF loader matches custom attributes on: it strips the leading underscore of
/// the name in the file before looking the name up.
const LOADER_CURVATURE_KEY: &str = "CURVATURE";
const LOADER_SALIENCY_KEY: &str = "SALIENCY";

/// Registers the baked attributes with a [`GltfPlugin`].
pub trait GltfXToonAttributes {
    /// The plugin, also loading `_CURVATURE` / `_SALIENCY` into
    /// [`ATTRIBUTE_CURVATURE`] / [`ATTRIBUTE_SALIENCY`].
    fn with_xtoon_attributes(self) -> Self;
}

impl GltfXToonAttributes for GltfPlugin {
    fn with_xtoon_attributes(self) -> Self {
        self.add_custom_vertex_attribute(LOADER_CURVATURE_KEY, ATTRIBUTE_CURVATURE)
            .add_custom_vertex_attribute(LOADER_SALIENCY_KEY, ATTRIBUTE_SALIENCY)
    }
}

/// `GltfPlugin::default()` with the baked attributes registered, for
/// `DefaultPlugins.set(xtoon_gltf_plugin())`.
pub fn xtoon_gltf_plugin() -> GltfPlugin {
    GltfPlugin::default().with_xtoon_attributes()
}

/// Whether `plugin` loads both baked attributes.
pub fn has_xtoon_attributes(plugin: &GltfPlugin) -> bool {
    let attributes = &plugin.custom_vertex_attributes;
    attributes.get(LOADER_CURVATURE_KEY).map(|a| a.id) == Some(ATTRIBUTE_CURVATURE.id)
        && attributes.get(LOADER_SALIENCY_KEY).map(|a| a.id) == Some(ATTRIBUTE_SALIENCY.id)
}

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
            needs: GeometryNeeds::BOTH,
        }
    }
}

/// Why a primitive was left without attributes.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SkipReason {
    /// Not a triangle list.
    #[error("primitive mode {0} is not TRIANGLES")]
    Mode(String),
    /// No usable `POSITION` accessor (missing, empty, or not `FLOAT` `VEC3`).
    #[error("no FLOAT VEC3 POSITION data")]
    Positions,
    /// The index accessor could not be read.
    #[error("unreadable index data")]
    Indices,
    /// The analysis failed (NaN positions, degenerate geometry, …).
    #[error(transparent)]
    Analysis(AnalysisError),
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
    /// The input is not valid glTF.
    #[error("{path} is not a valid glTF file: {source}")]
    Gltf {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: gltf::Error,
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
    let bytes = std::fs::read(input).map_err(|source| BakeError::Read {
        path: path.clone(),
        source,
    })?;
    let (json_bytes, glb_bin): (Vec<u8>, Option<Vec<u8>>) = if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(&bytes).map_err(|source| BakeError::Gltf {
            path: path.clone(),
            source,
        })?;
        (glb.json.into_owned(), glb.bin.map(Cow::into_owned))
    } else {
        (bytes.clone(), None)
    };
    let document = gltf::Gltf::from_slice(&bytes).map_err(|source| BakeError::Gltf {
        path: path.clone(),
        source,
    })?;
    for extension in document.extensions_required() {
        if COMPRESSION_EXTENSIONS.contains(&extension) {
            return Err(BakeError::UnsupportedExtension {
                path,
                extension: extension.to_owned(),
            });
        }
    }
    let base = input.parent().unwrap_or(Path::new("."));
    let buffers =
        gltf::import_buffers(&document, Some(base), glb_bin).map_err(|e| BakeError::Resource {
            path: path.clone(),
            uri: "buffers".to_owned(),
            message: e.to_string(),
        })?;

    let mut report = BakeReport::default();
    let mut results: Vec<(usize, usize, GeometryAttributesOut)> = Vec::new();
    // Primitives sharing their vertex and index data are analysed once.
    let mut cache: HashMap<(usize, Option<usize>), Result<GeometryAttributesOut, SkipReason>> =
        HashMap::default();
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
                        .or_insert_with(|| analyse_primitive(&primitive, &buffers, options))
                        .clone()
                }
                mode => Err(SkipReason::Mode(format!("{mode:?}"))),
            };
            let written = outcome.as_ref().map(|a| a.needs()).map_err(Clone::clone);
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
        gltf::json::deserialize::from_slice(&json_bytes).map_err(|e| BakeError::Json {
            path: path.clone(),
            message: e.to_string(),
        })?;
    let mut writer = GlbWriter::default();
    writer.embed_buffers(&mut json, &buffers, &path)?;
    writer.embed_images(&mut json, base, &path)?;
    for (mesh, primitive, attributes) in &results {
        for (name, values) in [
            (GLTF_CURVATURE, attributes.curvature.as_deref()),
            (GLTF_SALIENCY, attributes.saliency.as_deref()),
        ] {
            let Some(values) = values else {
                continue;
            };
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
    std::fs::write(output, &glb).map_err(|source| BakeError::Write {
        path: output.to_path_buf(),
        source,
    })?;
    report.output_bytes = glb.len();
    Ok(report)
}

/// Attributes computed for one primitive's vertex data.
#[derive(Clone, Debug, PartialEq)]
struct GeometryAttributesOut {
    curvature: Option<Vec<f32>>,
    saliency: Option<Vec<f32>>,
}

impl GeometryAttributesOut {
    fn needs(&self) -> GeometryNeeds {
        GeometryNeeds {
            curvature: self.curvature.is_some(),
            saliency: self.saliency.is_some(),
        }
    }
}

fn analyse_primitive(
    primitive: &gltf::Primitive<'_>,
    buffers: &[gltf::buffer::Data],
    options: &BakeOptions,
) -> Result<GeometryAttributesOut, SkipReason> {
    let accessor = primitive
        .get(&gltf::Semantic::Positions)
        .ok_or(SkipReason::Positions)?;
    if accessor.count() == 0
        || accessor.data_type() != gltf::accessor::DataType::F32
        || accessor.dimensions() != gltf::accessor::Dimensions::Vec3
        || accessor.normalized()
    {
        return Err(SkipReason::Positions);
    }
    let reader = primitive.reader(|buffer| buffers.get(buffer.index()).map(|d| &d.0[..]));
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or(SkipReason::Positions)?
        .map(Vec3::from_array)
        .collect();
    let indices: Option<Vec<u32>> = match primitive.indices() {
        None => None,
        Some(index_accessor) => {
            if index_accessor.count() == 0 {
                return Err(SkipReason::Indices);
            }
            Some(
                reader
                    .read_indices()
                    .ok_or(SkipReason::Indices)?
                    .into_u32()
                    .collect(),
            )
        }
    };
    let attributes = analyze_geometry(
        &positions,
        indices.as_deref(),
        options.needs,
        &options.analysis,
    )
    .map_err(SkipReason::Analysis)?;
    // The curvature comes with saliency for free; write only what was asked for.
    Ok(GeometryAttributesOut {
        curvature: attributes.curvature.filter(|_| options.needs.curvature),
        saliency: attributes.saliency.filter(|_| options.needs.saliency),
    })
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
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%'
            && i + 2 < bytes.len()
            && let (Some(hi), Some(lo)) = (hex(bytes[i + 1]), hex(bytes[i + 2]))
        {
            out.push((hi * 16 + lo) as u8);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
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
    fn image_types_are_recognised_by_signature() {
        assert_eq!(
            image_mime(&[0x89, b'P', b'N', b'G', 0x0D]),
            Some("image/png")
        );
        assert_eq!(image_mime(&[0xFF, 0xD8, 0xFF]), Some("image/jpeg"));
        assert_eq!(image_mime(b"RIFF\0\0\0\0WEBPVP8 "), Some("image/webp"));
        assert_eq!(image_mime(b"GIF89a"), None);
    }

    #[test]
    fn gltf_plugin_registration_is_detected() {
        assert!(!has_xtoon_attributes(&GltfPlugin::default()));
        assert!(has_xtoon_attributes(&xtoon_gltf_plugin()));
    }
}
