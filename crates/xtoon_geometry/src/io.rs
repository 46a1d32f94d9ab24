//! Mesh file loading (OBJ, PLY, STL, glTF) into plain positions and triangle indices.
//!
//! [`load_mesh`] picks the format from the file extension (case-insensitive) and returns a
//! [`LoadedMesh`]: positions in the file's own vertex order and a triangle list indexing them.
//! Nothing is welded, reordered or dropped, so per-vertex results line up row by row with the
//! file's vertices (welding is [`SurfaceMesh`](crate::SurfaceMesh)'s job).
//!
//! | format | vertices, in this order | triangles |
//! |---|---|---|
//! | OBJ (`.obj`) | every `v` record, across all `o`/`g` groups | `f` records; polygons fan-triangulated |
//! | PLY (`.ply`, ascii and binary) | the `vertex` element (`x`, `y`, `z` of any numeric type) | the `face` element's `vertex_indices` (or `vertex_index`) lists, any integer type; polygons fan-triangulated |
//! | STL (`.stl`, ascii and binary) | the three corners of each facet, in order (3 per facet) | `0, 1, 2, …, 3n-1` |
//! | glTF (`.gltf`, `.glb`) | the POSITION values of each triangle primitive, in scene order | the primitive's indices, or `0..n` when it has none |
//!
//! Format notes:
//! - **OBJ** is read by a small reader of our own rather than `tobj`: `tobj` re-indexes each
//!   object's vertices in first-use order, drops unreferenced `v` records and duplicates
//!   vertices shared by two objects, so the file's `v` order cannot be recovered from it.
//!   Negative (relative) indices are resolved; texture and normal indices (`v/vt/vn`) are
//!   ignored; `l` and `p` records and every other keyword are skipped.
//!   The file is read a line at a time, so loading holds the parsed arrays, not the text
//!   (several times their size).
//! - **Fan triangulation** (`v0 vi vi+1`) is exact for convex and planar polygons, which is
//!   what exporters write; a strongly non-convex polygon gets overlapping triangles.
//! - **glTF**: the default scene (or the first scene) is walked depth-first from its root
//!   nodes in order, and node transforms are applied to positions; a node with a negative
//!   determinant has its triangles' winding reversed, as the glTF spec prescribes, so
//!   outward normals stay outward. A mesh used by two nodes contributes its vertices twice.
//!   A file without scenes contributes every mesh in file order, untransformed. Triangle
//!   strips and fans are converted to triangle lists; point and line primitives are skipped.
//!   Skins and morph targets are not applied (bind pose). Buffers may be embedded (GLB, base64
//!   data URIs) or external files next to the `.gltf`; compressed extensions (Draco,
//!   meshopt) and quantized positions are reported as errors.
//! - **STL**: a binary file whose 80-byte header happens to start with `solid` is recognised
//!   by its size (84 + 50·n bytes); only the first solid of an ascii file is read.
//!
//! Every returned mesh has finite positions, indices in range and at least one triangle;
//! anything else is a [`MeshLoadError`] whose message is one line naming the file and the fault.

use std::fmt;
use std::path::{Path, PathBuf};

use glam::{Mat4, Vec3};

/// A mesh as stored in a file: positions in file order and a triangle list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadedMesh {
    /// Vertex positions in the file's own vertex order (see the [module docs](self)).
    pub positions: Vec<Vec3>,
    /// Triangle list: three indices into `positions` per triangle.
    pub indices: Vec<u32>,
}

impl LoadedMesh {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles (after fan triangulation of polygons).
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
}

/// A mesh file format understood by [`load_mesh`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// Wavefront OBJ (`.obj`).
    Obj,
    /// Stanford PLY, ascii or binary (`.ply`).
    Ply,
    /// STL, ascii or binary (`.stl`).
    Stl,
    /// glTF 2.0, JSON (`.gltf`) or binary (`.glb`).
    Gltf,
}

impl MeshFormat {
    /// The format implied by `path`'s extension (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<Self> {
        let extension = path.extension()?.to_str()?.to_ascii_lowercase();
        match extension.as_str() {
            "obj" => Some(Self::Obj),
            "ply" => Some(Self::Ply),
            "stl" => Some(Self::Stl),
            "gltf" | "glb" => Some(Self::Gltf),
            _ => None,
        }
    }
}

impl fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Obj => "OBJ",
            Self::Ply => "PLY",
            Self::Stl => "STL",
            Self::Gltf => "glTF",
        })
    }
}

/// Why a mesh file could not be loaded. Every message is a single line that starts with the
/// file's path.
#[derive(Debug, thiserror::Error)]
pub enum MeshLoadError {
    /// The extension is not one of `obj`, `ply`, `stl`, `gltf`, `glb`.
    #[error(
        "{}: unsupported mesh format {extension:?} (expected .obj, .ply, .stl, .gltf or .glb)",
        path.display()
    )]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// Its extension, empty when it has none.
        extension: String,
    },
    /// The file could not be read.
    #[error("{}: cannot read the file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is not valid in its format.
    #[error("{}: invalid {format} file: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Its format.
        format: MeshFormat,
        /// What is wrong, on one line.
        message: String,
    },
    /// The file holds no triangles (empty, points or lines only).
    #[error("{}: the {format} file has no triangles", path.display())]
    NoTriangles {
        /// The file.
        path: PathBuf,
        /// Its format.
        format: MeshFormat,
    },
    /// A triangle refers to a vertex the file does not have.
    #[error(
        "{}: triangle {triangle} refers to vertex {index} (0-based), but the file has {vertex_count} vertices",
        path.display()
    )]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// Index of the triangle (after fan triangulation).
        triangle: usize,
        /// The offending vertex index (0-based).
        index: i64,
        /// Number of vertices in the file.
        vertex_count: usize,
    },
    /// A vertex position has a NaN or infinite coordinate.
    #[error("{}: vertex {vertex} has a non-finite position {position:?}", path.display())]
    NonFinitePosition {
        /// The file.
        path: PathBuf,
        /// Index of the vertex (0-based, file order).
        vertex: usize,
        /// Its position.
        position: [f32; 3],
    },
    /// The file's geometry cannot be represented as a triangle list (a face with fewer than
    /// three vertices, an index list that is not a whole number of triangles, …).
    #[error("{}: {message}", path.display())]
    Topology {
        /// The file.
        path: PathBuf,
        /// What is wrong, on one line.
        message: String,
    },
    /// The file is valid but uses a feature this loader does not read.
    #[error("{}: unsupported {format} feature: {message}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// Its format.
        format: MeshFormat,
        /// What is not supported, on one line.
        message: String,
    },
}

/// Loads the mesh at `path`, choosing the format from its extension (case-insensitive):
/// `obj`, `ply`, `stl`, `gltf`, `glb`. See the [module docs](self) for the vertex order
/// and triangulation of each format.
///
/// # Errors
/// A [`MeshLoadError`] for an unknown extension, an unreadable or malformed file, a file
/// without triangles, out-of-range indices or non-finite positions. Never panics on bad input.
pub fn load_mesh(path: &Path) -> Result<LoadedMesh, MeshLoadError> {
    let Some(format) = MeshFormat::from_path(path) else {
        return Err(MeshLoadError::UnsupportedFormat {
            path: path.to_path_buf(),
            extension: path
                .extension()
                .map(|e| e.to_string_lossy().into_owned())
                .unwrap_or_default(),
        });
    };
    let io_error = |source| MeshLoadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let ctx = Ctx { path, format };
    let read = || std::fs::read(path).map_err(io_error);
    let mesh = match format {
        // Streamed: the text of a large OBJ is several times the size of what it holds.
        MeshFormat::Obj => {
            let file = std::fs::File::open(path).map_err(io_error)?;
            obj::parse(&ctx, std::io::BufReader::with_capacity(1 << 16, file))?
        }
        MeshFormat::Ply => ply::parse(&ctx, &read()?)?,
        MeshFormat::Stl => stl::parse(&ctx, read()?)?,
        MeshFormat::Gltf => gltf::parse(&ctx, &read()?)?,
    };
    ctx.validate(mesh)
}

/// The file being read, for error messages.
struct Ctx<'a> {
    path: &'a Path,
    format: MeshFormat,
}

impl Ctx<'_> {
    fn parse_error(&self, message: impl fmt::Display) -> MeshLoadError {
        MeshLoadError::Parse {
            path: self.path.to_path_buf(),
            format: self.format,
            message: one_line(&message.to_string()),
        }
    }

    fn topology_error(&self, message: impl fmt::Display) -> MeshLoadError {
        MeshLoadError::Topology {
            path: self.path.to_path_buf(),
            message: one_line(&message.to_string()),
        }
    }

    fn unsupported(&self, message: impl fmt::Display) -> MeshLoadError {
        MeshLoadError::Unsupported {
            path: self.path.to_path_buf(),
            format: self.format,
            message: one_line(&message.to_string()),
        }
    }

    /// The checks every format shares, so callers get the same guarantees from each.
    fn validate(&self, mesh: LoadedMesh) -> Result<LoadedMesh, MeshLoadError> {
        if mesh.positions.len() > u32::MAX as usize {
            return Err(self.unsupported(format!(
                "{} vertices exceed the 32-bit index range",
                mesh.positions.len()
            )));
        }
        if !mesh.indices.len().is_multiple_of(3) {
            // The parsers only emit whole triangles; this guards the invariant anyway.
            return Err(self.topology_error(format!(
                "{} indices are not a whole number of triangles",
                mesh.indices.len()
            )));
        }
        if mesh.indices.is_empty() {
            return Err(MeshLoadError::NoTriangles {
                path: self.path.to_path_buf(),
                format: self.format,
            });
        }
        if let Some(at) = mesh
            .indices
            .iter()
            .position(|&i| i as usize >= mesh.positions.len())
        {
            return Err(MeshLoadError::IndexOutOfRange {
                path: self.path.to_path_buf(),
                triangle: at / 3,
                index: i64::from(mesh.indices[at]),
                vertex_count: mesh.positions.len(),
            });
        }
        if let Some((vertex, p)) = mesh
            .positions
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite())
        {
            return Err(MeshLoadError::NonFinitePosition {
                path: self.path.to_path_buf(),
                vertex,
                position: p.to_array(),
            });
        }
        Ok(mesh)
    }
}

/// Longest message fragment quoted from a file, so garbage input gives a readable error.
const MAX_MESSAGE_CHARS: usize = 240;

/// Collapses whitespace and control characters (parser messages quote file contents and
/// some contain newlines) and truncates, so every error stays on one line.
fn one_line(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(MAX_MESSAGE_CHARS + 3));
    let mut pending_space = false;
    for (count, c) in message
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .enumerate()
    {
        if count >= MAX_MESSAGE_CHARS * 4 {
            break;
        }
        if c.is_whitespace() {
            pending_space = !out.is_empty();
            continue;
        }
        if pending_space {
            out.push(' ');
            pending_space = false;
        }
        out.push(c);
    }
    if out.chars().count() > MAX_MESSAGE_CHARS {
        out = out.chars().take(MAX_MESSAGE_CHARS).collect();
        out.push('…');
    }
    out
}

/// Appends the fan triangulation `(v0, vi, vi+1)` of a polygon.
fn push_fan(indices: &mut Vec<u32>, polygon: &[u32]) {
    if let Some((&first, rest)) = polygon.split_first() {
        for pair in rest.windows(2) {
            indices.extend_from_slice(&[first, pair[0], pair[1]]);
        }
    }
}

mod obj {
    //! Wavefront OBJ: `v` and `f` records only, in file order.

    use super::{Ctx, LoadedMesh, MeshLoadError, push_fan};
    use glam::Vec3;
    use std::io::BufRead;

    /// Reads the file line by line, holding one line of its text at a time. Records are split
    /// into tokens at ASCII whitespace as bytes; only a number's or an index's token is read
    /// as text, so bytes that are not UTF-8 (in comments, names) cost nothing and reject no
    /// file, and in a number they fail to parse.
    pub(super) fn parse(
        ctx: &Ctx<'_>,
        mut file: impl BufRead,
    ) -> Result<LoadedMesh, MeshLoadError> {
        let mut mesh = LoadedMesh::default();
        let mut polygon: Vec<u32> = Vec::new();
        let mut parse_record =
            |line: &[u8], number: usize| record(ctx, line, number, &mut mesh, &mut polygon);
        let mut raw = Vec::new();
        let mut logical_line = Vec::new();
        let (mut line_number, mut first_line_number) = (0, 0);
        loop {
            raw.clear();
            let read = file
                .read_until(b'\n', &mut raw)
                .map_err(|source| MeshLoadError::Io {
                    path: ctx.path.to_path_buf(),
                    source,
                })?;
            if read == 0 {
                break;
            }
            line_number += 1;
            let line = raw.strip_suffix(b"\n").unwrap_or(&raw);
            let line = line.strip_suffix(b"\r").unwrap_or(line);
            if logical_line.is_empty() {
                first_line_number = line_number;
            }
            // A trailing backslash continues the record on the next line.
            if let Some(continued) = line.strip_suffix(b"\\") {
                logical_line.extend_from_slice(continued);
                logical_line.push(b' ');
                continue;
            }
            if logical_line.is_empty() {
                parse_record(line, line_number)?;
            } else {
                logical_line.extend_from_slice(line);
                parse_record(&logical_line, first_line_number)?;
                logical_line.clear();
            }
        }
        if !logical_line.is_empty() {
            parse_record(&logical_line, first_line_number)?;
        }
        Ok(mesh)
    }

    fn record(
        ctx: &Ctx<'_>,
        line: &[u8],
        line_number: usize,
        mesh: &mut LoadedMesh,
        polygon: &mut Vec<u32>,
    ) -> Result<(), MeshLoadError> {
        let line = line
            .iter()
            .position(|&b| b == b'#')
            .map_or(line, |comment| &line[..comment]);
        let mut tokens = line
            .split(u8::is_ascii_whitespace)
            .filter(|token| !token.is_empty());
        match tokens.next() {
            Some(b"v") => {
                let mut xyz = [0.0f32; 3];
                for (axis, value) in xyz.iter_mut().enumerate() {
                    let token = tokens.next().ok_or_else(|| {
                        ctx.parse_error(format!(
                            "line {line_number}: vertex has {axis} coordinates, expected 3"
                        ))
                    })?;
                    *value = parsed(token).ok_or_else(|| {
                        ctx.parse_error(format!(
                            "line {line_number}: vertex coordinate {:?} is not a number",
                            String::from_utf8_lossy(token)
                        ))
                    })?;
                }
                // Extra values (w, or r g b vertex colours) are not geometry.
                mesh.positions.push(Vec3::from_array(xyz));
            }
            Some(b"f") => {
                polygon.clear();
                for token in tokens {
                    polygon.push(vertex_reference(
                        ctx,
                        token,
                        line_number,
                        mesh.positions.len(),
                    )?);
                }
                if polygon.len() < 3 {
                    return Err(ctx.topology_error(format!(
                        "line {line_number}: face has {} vertices, at least 3 are needed",
                        polygon.len()
                    )));
                }
                push_fan(&mut mesh.indices, polygon);
            }
            // vt, vn, o, g, s, usemtl, mtllib, l, p, comments and unknown keywords.
            _ => {}
        }
        Ok(())
    }

    /// A token read as a number, if it is one.
    fn parsed<T: std::str::FromStr>(token: &[u8]) -> Option<T> {
        std::str::from_utf8(token).ok()?.parse().ok()
    }

    /// Resolves one `v`, `v/vt`, `v//vn` or `v/vt/vn` reference to a 0-based position index.
    /// Positive indices may point forward (checked once the whole file is read); negative ones
    /// count back from the vertices read so far.
    fn vertex_reference(
        ctx: &Ctx<'_>,
        token: &[u8],
        line_number: usize,
        vertices_so_far: usize,
    ) -> Result<u32, MeshLoadError> {
        let position_part = token.split(|&b| b == b'/').next().unwrap_or(token);
        let value: i64 = parsed(position_part).ok_or_else(|| {
            ctx.parse_error(format!(
                "line {line_number}: face vertex {:?} is not an index",
                String::from_utf8_lossy(token)
            ))
        })?;
        let resolved = match value {
            0 => None,
            v if v > 0 => Some(v - 1),
            v => i64::try_from(vertices_so_far)
                .ok()
                .map(|n| n + v)
                .filter(|&i| i >= 0),
        };
        resolved
            .and_then(|i| u32::try_from(i).ok())
            .ok_or_else(|| {
                ctx.topology_error(format!(
                    "line {line_number}: face vertex index {value} is out of range ({vertices_so_far} vertices defined so far)"
                ))
            })
    }
}

mod ply {
    //! Stanford PLY through `ply-rs-bw`, with a compact element type instead of the crate's
    //! string-keyed map.

    use super::{Ctx, LoadedMesh, MeshLoadError, push_fan};
    use glam::Vec3;
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::{ElementDef, PropertyAccess, PropertyAccessResult, PropertyType};

    const FACE_LIST_NAMES: [&str; 2] = ["vertex_indices", "vertex_index"];

    /// One element of any kind: a vertex fills `xyz`, a face fills `face`.
    #[derive(Default)]
    struct Record {
        xyz: [f64; 3],
        face: Vec<i64>,
    }

    impl Record {
        fn set_coordinate(&mut self, name: &str, value: f64) -> PropertyAccessResult {
            let axis = match name {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                _ => return PropertyAccessResult::Ignored,
            };
            self.xyz[axis] = value;
            PropertyAccessResult::Set
        }

        fn set_face<T: Into<i64>>(&mut self, name: &str, values: Vec<T>) -> PropertyAccessResult {
            if !FACE_LIST_NAMES.contains(&name) {
                return PropertyAccessResult::Ignored;
            }
            self.face = values.into_iter().map(Into::into).collect();
            PropertyAccessResult::Set
        }
    }

    /// `PropertyAccess` setters that forward each scalar type to `set_coordinate`.
    macro_rules! coordinate_setters {
        ($($method:ident($ty:ty)),* $(,)?) => {$(
            fn $method(&mut self, name: &str, value: $ty) -> PropertyAccessResult {
                self.set_coordinate(name, f64::from(value))
            }
        )*};
    }

    /// `PropertyAccess` setters that forward each integer list type to `set_face`.
    macro_rules! face_setters {
        ($($method:ident($ty:ty)),* $(,)?) => {$(
            fn $method(&mut self, name: &str, values: Vec<$ty>) -> PropertyAccessResult {
                self.set_face(name, values)
            }
        )*};
    }

    impl PropertyAccess for Record {
        fn new() -> Self {
            Self::default()
        }
        coordinate_setters!(
            set_char(i8),
            set_uchar(u8),
            set_short(i16),
            set_ushort(u16),
            set_int(i32),
            set_uint(u32),
            set_float(f32),
            set_double(f64),
        );
        face_setters!(
            set_list_char(i8),
            set_list_uchar(u8),
            set_list_short(i16),
            set_list_ushort(u16),
            set_list_int(i32),
            set_list_uint(u32),
        );
        fn set_list_float(&mut self, name: &str, _values: Vec<f32>) -> PropertyAccessResult {
            float_face_list(name)
        }
        fn set_list_double(&mut self, name: &str, _values: Vec<f64>) -> PropertyAccessResult {
            float_face_list(name)
        }
    }

    fn has_index_list(face: &ElementDef) -> bool {
        FACE_LIST_NAMES.iter().any(|name| {
            matches!(
                face.properties.get(*name).map(|p| &p.data_type),
                Some(PropertyType::List(..))
            )
        })
    }

    fn float_face_list(name: &str) -> PropertyAccessResult {
        if FACE_LIST_NAMES.contains(&name) {
            PropertyAccessResult::UnsupportedType
        } else {
            PropertyAccessResult::Ignored
        }
    }

    pub(super) fn parse(ctx: &Ctx<'_>, bytes: &[u8]) -> Result<LoadedMesh, MeshLoadError> {
        let mut reader = bytes;
        let ply = Parser::<Record>::new()
            .read_ply(&mut reader)
            .map_err(|e| ctx.parse_error(e))?;

        let vertex_def = ply
            .header
            .elements
            .get("vertex")
            .ok_or_else(|| ctx.parse_error("no \"vertex\" element"))?;
        for axis in ["x", "y", "z"] {
            match vertex_def.properties.get(axis).map(|p| &p.data_type) {
                Some(PropertyType::Scalar(_)) => {}
                Some(PropertyType::List(..)) => {
                    return Err(ctx.parse_error(format!("vertex property {axis:?} is a list")));
                }
                None => {
                    return Err(ctx.parse_error(format!("vertex element has no {axis:?} property")));
                }
            }
        }
        if let Some(face) = ply.header.elements.get("face")
            && !has_index_list(face)
        {
            return Err(
                ctx.parse_error("face element has no \"vertex_indices\" or \"vertex_index\" list")
            );
        }

        let empty = Vec::new();
        let vertices = ply.payload.get("vertex").unwrap_or(&empty);
        let faces = ply.payload.get("face").unwrap_or(&empty);
        let mut mesh = LoadedMesh {
            positions: vertices
                .iter()
                .map(|v| Vec3::new(v.xyz[0] as f32, v.xyz[1] as f32, v.xyz[2] as f32))
                .collect(),
            indices: Vec::with_capacity(faces.len() * 3),
        };
        let vertex_count = mesh.positions.len();
        let mut polygon = Vec::new();
        for (face_number, face) in faces.iter().enumerate() {
            if face.face.len() < 3 {
                return Err(ctx.topology_error(format!(
                    "face {face_number} has {} vertices, at least 3 are needed",
                    face.face.len()
                )));
            }
            polygon.clear();
            for &index in &face.face {
                match u32::try_from(index) {
                    Ok(i) if (i as usize) < vertex_count => polygon.push(i),
                    _ => {
                        return Err(ctx.topology_error(format!(
                            "face {face_number} refers to vertex {index}, but the file has {vertex_count} vertices"
                        )));
                    }
                }
            }
            push_fan(&mut mesh.indices, &polygon);
        }
        Ok(mesh)
    }
}

mod stl {
    //! STL through `stl_io`, corners kept in facet order (no welding).

    use super::{Ctx, LoadedMesh, MeshLoadError};
    use glam::Vec3;
    use std::io::Cursor;

    const BINARY_HEADER: usize = 84;
    const BINARY_FACET: u64 = 50;

    pub(super) fn parse(ctx: &Ctx<'_>, mut bytes: Vec<u8>) -> Result<LoadedMesh, MeshLoadError> {
        let declared = bytes
            .get(80..BINARY_HEADER)
            .and_then(|b| <[u8; 4]>::try_from(b).ok())
            .map(u32::from_le_bytes);
        let binary_size = declared.map(|n| BINARY_HEADER as u64 + BINARY_FACET * u64::from(n));
        let exact_binary = binary_size == Some(bytes.len() as u64);

        if exact_binary || !bytes.starts_with(b"solid") {
            // stl_io treats any file starting with "solid " as ascii; binary headers written
            // by some exporters do, so hide it (the header carries no geometry).
            if let Some(first) = bytes.first_mut() {
                *first = 0;
            }
            match (declared, binary_size) {
                (Some(n), Some(needed)) if needed > bytes.len() as u64 => {
                    return Err(ctx.parse_error(format!(
                        "binary STL declares {n} triangles ({needed} bytes) but the file has {} bytes",
                        bytes.len()
                    )));
                }
                (None, _) | (_, None) => {
                    return Err(ctx.parse_error(format!(
                        "{} bytes is too short for a binary STL and it does not start with \"solid\"",
                        bytes.len()
                    )));
                }
                _ => {}
            }
        } else if bytes.get(5) != Some(&b' ') {
            // stl_io wants "solid " with a space; "solid" alone on its line is common.
            let mut patched = b"solid ".to_vec();
            patched.extend_from_slice(&bytes[5..]);
            bytes = patched;
        }

        let mut cursor = Cursor::new(bytes);
        let reader = stl_io::create_stl_reader(&mut cursor).map_err(|e| ctx.parse_error(e))?;
        let mut mesh = LoadedMesh::default();
        for (facet, triangle) in reader.enumerate() {
            let triangle = triangle.map_err(|e| ctx.parse_error(format!("facet {facet}: {e}")))?;
            let base = mesh.positions.len();
            let Ok(base) = u32::try_from(base) else {
                return Err(ctx.unsupported("more than 2^32 vertices"));
            };
            for vertex in triangle.vertices {
                mesh.positions.push(Vec3::from_array(vertex.0));
            }
            mesh.indices.extend_from_slice(&[base, base + 1, base + 2]);
        }
        Ok(mesh)
    }
}

pub mod gltf {
    //! glTF 2.0 (JSON with embedded or external buffers, or GLB) through the `gltf` crate.

    use super::{Ctx, LoadedMesh, Mat4, MeshFormat, MeshLoadError, Vec3};
    use gltf::accessor::{DataType, Dimensions};
    use gltf::buffer::Data;
    use gltf::json::validation::{Error as ValidationError, Validate};
    use gltf::mesh::Mode;
    use std::path::{Path, PathBuf};

    use gltf::{Accessor, Document, Node, Primitive, Semantic};

    /// A glTF file read and validated once: the one reader behind
    /// [`load_mesh`](super::load_mesh) and `xtoon bake`, so both accept and reject the same files.
    pub struct GltfFile {
        document: Document,
        buffers: Vec<Data>,
        json: Vec<u8>,
        path: PathBuf,
    }

    impl GltfFile {
        /// Reads `path` (`.gltf` with its external or embedded buffers, or `.glb`) and
        /// validates it, so that no accessor read afterwards can index out of bounds.
        pub fn read(path: &Path) -> Result<GltfFile, MeshLoadError> {
            let bytes = std::fs::read(path).map_err(|source| MeshLoadError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            let ctx = Ctx {
                path,
                format: MeshFormat::Gltf,
            };
            GltfFile::from_bytes(&ctx, &bytes)
        }

        fn from_bytes(ctx: &Ctx<'_>, bytes: &[u8]) -> Result<GltfFile, MeshLoadError> {
            let json = if bytes.starts_with(b"glTF") {
                gltf::binary::Glb::from_slice(bytes)
                    .map_err(|e| ctx.parse_error(e))?
                    .json
                    .into_owned()
            } else {
                bytes.to_vec()
            };
            let gltf::Gltf { document, blob } =
                gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| ctx.parse_error(e))?;
            validate(ctx, &document)?;
            let buffers = gltf::import_buffers(&document, ctx.path.parent(), blob)
                .map_err(|e| ctx.parse_error(e))?;
            Ok(GltfFile {
                document,
                buffers,
                json,
                path: ctx.path.to_path_buf(),
            })
        }

        /// The validated document.
        pub fn document(&self) -> &Document {
            &self.document
        }

        /// The buffers' bytes, indexed like the document's buffers.
        pub fn buffers(&self) -> &[Data] {
            &self.buffers
        }

        /// The JSON as stored in the file (the JSON chunk of a GLB).
        pub fn json(&self) -> &[u8] {
            &self.json
        }

        /// One triangle primitive (list, strip or fan) as stored: its own POSITION values,
        /// untransformed, and a triangle list indexing them. Point and line primitives are an
        /// error.
        pub fn primitive_mesh(
            &self,
            primitive: &Primitive<'_>,
        ) -> Result<LoadedMesh, MeshLoadError> {
            let ctx = Ctx {
                path: &self.path,
                format: MeshFormat::Gltf,
            };
            let here = format!("primitive {}", primitive.index());
            let (positions, local) = read_primitive(&ctx, &self.buffers, &here, primitive)?;
            let indices = to_triangle_list(&ctx, &here, primitive.mode(), &local)?;
            Ok(LoadedMesh { positions, indices })
        }
    }

    pub(super) fn parse(ctx: &Ctx<'_>, bytes: &[u8]) -> Result<LoadedMesh, MeshLoadError> {
        let file = GltfFile::from_bytes(ctx, bytes)?;
        let document = &file.document;
        let mut builder = Builder {
            ctx,
            buffers: &file.buffers,
            mesh: LoadedMesh::default(),
        };

        match document
            .default_scene()
            .or_else(|| document.scenes().next())
        {
            Some(scene) => {
                let mut visited = vec![false; document.nodes().len()];
                // Explicit stack: a deep (or hostile) hierarchy must not overflow the call stack.
                let mut stack: Vec<(Node<'_>, Mat4)> =
                    scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
                stack.reverse();
                while let Some((node, parent)) = stack.pop() {
                    let seen = visited.get_mut(node.index()).ok_or_else(|| {
                        ctx.parse_error(format!("node {} does not exist", node.index()))
                    })?;
                    if *seen {
                        // The spec requires disjoint trees; a revisit means a cycle or a
                        // shared child, which would otherwise loop forever.
                        return Err(ctx.parse_error(format!(
                            "node {} appears twice in the scene hierarchy",
                            node.index()
                        )));
                    }
                    *seen = true;
                    let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
                    if let Some(mesh) = node.mesh() {
                        builder.add_mesh(&mesh, world)?;
                    }
                    let children: Vec<Node<'_>> = node.children().collect();
                    stack.extend(children.into_iter().rev().map(|child| (child, world)));
                }
            }
            None => {
                for mesh in document.meshes() {
                    builder.add_mesh(&mesh, Mat4::IDENTITY)?;
                }
            }
        }
        Ok(builder.mesh)
    }

    /// Runs gltf-json's validation (every index in range, known required extensions, …)
    /// so the `gltf` accessors below cannot index out of bounds, with two departures from
    /// `Gltf::from_slice`: the POSITION index is checked first, because the validator itself
    /// indexes `accessors` with it unchecked and would panic; and missing POSITION `min`/`max`
    /// bounds, which the spec requires but loaders do not need and exporters omit, are allowed.
    fn validate(ctx: &Ctx<'_>, document: &Document) -> Result<(), MeshLoadError> {
        let root = document.as_json();
        for (m, mesh) in root.meshes.iter().enumerate() {
            for (p, primitive) in mesh.primitives.iter().enumerate() {
                if let Some(bad) = primitive
                    .attributes
                    .values()
                    .find(|index| index.value() >= root.accessors.len())
                {
                    return Err(ctx.parse_error(format!(
                        "mesh {m} primitive {p} refers to accessor {}, but the file has {}",
                        bad.value(),
                        root.accessors.len()
                    )));
                }
            }
        }
        let mut problems = Vec::new();
        root.validate(root, gltf::json::Path::new, &mut |path, error| {
            let path = path();
            let bounds = matches!(error, ValidationError::Missing)
                && (path.as_str().ends_with(".min") || path.as_str().ends_with(".max"));
            if !bounds {
                problems.push(format!("{path}: {error}"));
            }
        });
        if problems.is_empty() {
            Ok(())
        } else {
            Err(ctx.parse_error(format!("invalid glTF: {}", problems.join("; "))))
        }
    }

    struct Builder<'a, 'c> {
        ctx: &'a Ctx<'c>,
        buffers: &'a [Data],
        mesh: LoadedMesh,
    }

    impl Builder<'_, '_> {
        fn add_mesh(&mut self, mesh: &gltf::Mesh<'_>, world: Mat4) -> Result<(), MeshLoadError> {
            let buffers = self.buffers;
            for primitive in mesh.primitives() {
                let mode = primitive.mode();
                if !matches!(
                    mode,
                    Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
                ) {
                    continue;
                }
                let here = format!("mesh {} primitive {}", mesh.index(), primitive.index());
                let (positions, local) = read_primitive(self.ctx, buffers, &here, &primitive)?;
                let triangles = to_triangle_list(self.ctx, &here, mode, &local)?;

                let base = u32::try_from(self.mesh.positions.len() + positions.len())
                    .map(|end| end - positions.len() as u32)
                    .map_err(|_| self.ctx.unsupported("more than 2^32 vertices"))?;
                self.mesh
                    .positions
                    .extend(positions.iter().map(|&p| world.transform_point3(p)));
                let mirrored = world.determinant() < 0.0;
                for t in triangles.chunks_exact(3) {
                    let (a, b, c) = (t[0] + base, t[1] + base, t[2] + base);
                    if mirrored {
                        self.mesh.indices.extend_from_slice(&[a, c, b]);
                    } else {
                        self.mesh.indices.extend_from_slice(&[a, b, c]);
                    }
                }
            }
            Ok(())
        }
    }

    /// A primitive's POSITION values and its indices (or `0..n`), every index in range.
    fn read_primitive(
        ctx: &Ctx<'_>,
        buffers: &[Data],
        here: &str,
        primitive: &Primitive<'_>,
    ) -> Result<(Vec<Vec3>, Vec<u32>), MeshLoadError> {
        let reader = primitive.reader(|buffer| buffers.get(buffer.index()).map(|d| &d.0[..]));
        let accessor = primitive
            .get(&Semantic::Positions)
            .ok_or_else(|| ctx.unsupported(format!("{here} has no POSITION attribute")))?;
        check_accessor(
            ctx,
            buffers,
            here,
            "POSITION",
            &accessor,
            Dimensions::Vec3,
            &[DataType::F32],
        )?;
        let positions: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| unreadable(ctx, here, "POSITION"))?
            .map(Vec3::from_array)
            .collect();
        if positions.len() != accessor.count() {
            return Err(unreadable(ctx, here, "POSITION"));
        }
        let local: Vec<u32> = match primitive.indices() {
            Some(accessor) => {
                check_accessor(
                    ctx,
                    buffers,
                    here,
                    "indices",
                    &accessor,
                    Dimensions::Scalar,
                    &[DataType::U8, DataType::U16, DataType::U32],
                )?;
                let indices: Vec<u32> = reader
                    .read_indices()
                    .ok_or_else(|| unreadable(ctx, here, "indices"))?
                    .into_u32()
                    .collect();
                if indices.len() != accessor.count() {
                    return Err(unreadable(ctx, here, "indices"));
                }
                indices
            }
            None => {
                let n = u32::try_from(positions.len())
                    .map_err(|_| ctx.unsupported(format!("{here} is too large")))?;
                (0..n).collect()
            }
        };
        if let Some(&bad) = local.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(ctx.topology_error(format!(
                "{here} refers to vertex {bad}, but it has {} vertices",
                positions.len()
            )));
        }
        Ok((positions, local))
    }

    /// Checks what the `gltf` reader assumes but only debug-asserts or computes with
    /// unchecked arithmetic: the element type, a stride of at least one element, and the
    /// whole accessor lying inside its view and the view inside its buffer.
    fn check_accessor(
        ctx: &Ctx<'_>,
        buffers: &[Data],
        here: &str,
        what: &str,
        accessor: &Accessor<'_>,
        dimensions: Dimensions,
        data_types: &[DataType],
    ) -> Result<(), MeshLoadError> {
        if accessor.dimensions() != dimensions
            || !data_types.contains(&accessor.data_type())
            || (accessor.normalized() && what == "POSITION")
        {
            return Err(ctx.unsupported(format!(
                "{here}: {what} is {:?} {:?}{} (quantized or unusual layouts are not read)",
                accessor.dimensions(),
                accessor.data_type(),
                if accessor.normalized() {
                    " normalized"
                } else {
                    ""
                }
            )));
        }
        if accessor.sparse().is_some() {
            return Err(ctx.unsupported(format!("{here}: sparse {what} accessor")));
        }
        let Some(view) = accessor.view() else {
            return Err(ctx.unsupported(format!(
                "{here}: {what} accessor has no buffer view (compressed geometry?)"
            )));
        };
        let element = accessor.size();
        let stride = view.stride().unwrap_or(element);
        let accessor_end = accessor
            .count()
            .checked_sub(1)
            .and_then(|last| last.checked_mul(stride))
            .and_then(|n| n.checked_add(element))
            .and_then(|n| n.checked_add(accessor.offset()));
        let view_end = view.offset().checked_add(view.length());
        let buffer_len = buffers.get(view.buffer().index()).map(|d| d.0.len());
        let fits = stride >= element
            && accessor_end.is_some_and(|end| end <= view.length())
            && matches!((view_end, buffer_len), (Some(end), Some(len)) if end <= len);
        if !fits {
            return Err(ctx.parse_error(format!(
                "{here}: {what} accessor ({} elements, stride {stride}) does not fit its buffer view",
                accessor.count()
            )));
        }
        Ok(())
    }

    fn unreadable(ctx: &Ctx<'_>, here: &str, what: &str) -> MeshLoadError {
        ctx.parse_error(format!(
            "{here}: {what} data could not be read from its buffer"
        ))
    }

    /// Expands a primitive's indices to a triangle list, following glTF 2.0 §3.7.2.1.
    fn to_triangle_list(
        ctx: &Ctx<'_>,
        here: &str,
        mode: Mode,
        indices: &[u32],
    ) -> Result<Vec<u32>, MeshLoadError> {
        match mode {
            Mode::TriangleStrip => Ok((0..indices.len().saturating_sub(2))
                .flat_map(|i| {
                    let odd = i % 2;
                    [indices[i], indices[i + 1 + odd], indices[i + 2 - odd]]
                })
                .collect()),
            Mode::TriangleFan => Ok((1..indices.len().saturating_sub(1))
                .flat_map(|i| [indices[i], indices[i + 1], indices[0]])
                .collect()),
            _ => {
                if !indices.len().is_multiple_of(3) {
                    return Err(ctx.topology_error(format!(
                        "{here}: {} indices are not a whole number of triangles",
                        indices.len()
                    )));
                }
                Ok(indices.to_vec())
            }
        }
    }
}
