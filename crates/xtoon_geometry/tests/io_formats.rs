//! Mesh file loading: every format round-trips a known mesh exactly (positions, vertex
//! order, triangle indices), and malformed files give a one-line error naming the file,
//! never a panic.
//!
//! Files are written at test time into a per-process temporary directory.

mod shared_meshes;

use shared_meshes::{SHARED_MESHES, shared_mesh_files, shared_meshes_dir};
use std::path::{Path, PathBuf};

use glam::Vec3;
use xtoon_geometry::io::{LoadedMesh, MeshLoadError, load_mesh};

/// A unit-ish cube with a UV seam: corners 0–7 (`i = x + 2y + 4z`, scaled so every
/// coordinate is distinct and not a round number), and 8, 9 duplicating corners 1 and 2.
fn cube_positions() -> Vec<Vec3> {
    let mut positions: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                -0.25 + 1.5 * (i & 1) as f32,
                0.125 + 2.0 * ((i >> 1) & 1) as f32,
                -3.5 + 0.75 * ((i >> 2) & 1) as f32,
            )
        })
        .collect();
    positions.push(positions[1]);
    positions.push(positions[2]);
    positions
}

/// Outward-facing quads; the last two use the seam duplicates 8 and 9.
const CUBE_QUADS: [[u32; 4]; 6] = [
    [0, 2, 3, 1], // z = 0
    [4, 5, 7, 6], // z = 1
    [0, 1, 5, 4], // y = 0
    [0, 4, 6, 2], // x = 0
    [9, 6, 7, 3], // y = 1, seam
    [8, 3, 7, 5], // x = 1, seam
];

/// The fan triangulation the loaders document: `(a, b, c), (a, c, d)` per quad.
fn cube_triangles() -> Vec<u32> {
    CUBE_QUADS
        .iter()
        .flat_map(|[a, b, c, d]| [*a, *b, *c, *a, *c, *d])
        .collect()
}

/// A fresh directory for one test.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("xtoon-io-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create temp dir");
        Self(dir)
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, bytes).expect("write temp file");
        path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn load_ok(path: &Path) -> LoadedMesh {
    load_mesh(path).unwrap_or_else(|e| panic!("loading {} failed: {e}", path.display()))
}

/// The error of a load that must fail, checked to be one line naming the file.
fn load_err(path: &Path) -> MeshLoadError {
    let error = match load_mesh(path) {
        Ok(mesh) => panic!(
            "{} loaded ({} vertices) but should fail",
            path.display(),
            mesh.vertex_count()
        ),
        Err(e) => e,
    };
    assert_one_line_naming(&error, path);
    error
}

fn assert_one_line_naming(error: &MeshLoadError, path: &Path) {
    let message = error.to_string();
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .expect("file name");
    assert!(
        message.contains(name),
        "error does not name {name}: {message}"
    );
    assert!(
        !message.contains('\n') && !message.contains('\r'),
        "multi-line error: {message:?}"
    );
    assert!(
        message.len() < 600,
        "overlong error ({} bytes): {message}",
        message.len()
    );
}

/// Any outcome is acceptable for corrupted input except a panic, an invalid mesh, or an
/// error message that is multi-line or does not name the file.
fn assert_graceful(path: &Path) {
    match load_mesh(path) {
        Ok(mesh) => {
            assert!(!mesh.indices.is_empty() && mesh.indices.len().is_multiple_of(3));
            assert!(
                mesh.indices
                    .iter()
                    .all(|&i| (i as usize) < mesh.positions.len())
            );
            assert!(mesh.positions.iter().all(|p| p.is_finite()));
        }
        Err(e) => assert_one_line_naming(&e, path),
    }
}

fn assert_cube(mesh: &LoadedMesh) {
    assert_eq!(
        mesh.positions,
        cube_positions(),
        "positions or their order differ"
    );
    assert_eq!(mesh.indices, cube_triangles(), "triangles differ");
    assert_eq!(mesh.vertex_count(), 10);
    assert_eq!(mesh.triangle_count(), 12);
}

// ---------------------------------------------------------------- OBJ

/// The cube as OBJ: two objects, the seam vertices defined after the first faces, faces
/// mixing `v`, `v/vt`, `v//vn`, `v/vt/vn`, negative indices, a continued line, and records
/// the loader must skip.
fn cube_obj(line_end: &str) -> String {
    let p = cube_positions();
    let mut lines = vec![
        "# cube with a seam".to_string(),
        "mtllib cube.mtl".into(),
        "o first".into(),
    ];
    for v in &p[..8] {
        lines.push(format!("v {} {} {}", v.x, v.y, v.z));
    }
    lines.push("vt 0 0".into());
    lines.push("vn 0 0 1".into());
    lines.push("usemtl none".into());
    lines.push("s off".into());
    let styles = [
        |i: u32| format!("{}", i + 1),
        |i: u32| format!("{}/1", i + 1),
        |i: u32| format!("{}//1", i + 1),
        |i: u32| format!("{}/1/1", i + 1),
    ];
    for (n, quad) in CUBE_QUADS[..4].iter().enumerate() {
        let refs: Vec<String> = quad.iter().map(|&i| styles[n](i)).collect();
        if n == 2 {
            lines.push(format!("f {} {} \\", refs[0], refs[1]));
            lines.push(format!("  {} {}", refs[2], refs[3]));
        } else {
            lines.push(format!("f {}", refs.join(" ")));
        }
    }
    lines.push("l 1 2".into());
    lines.push("p 3".into());
    lines.push("g second".into());
    for v in &p[8..] {
        // A w component and vertex colours are not geometry.
        lines.push(format!("v {} {} {} 1.0 0.5 0.5", v.x, v.y, v.z));
    }
    for quad in &CUBE_QUADS[4..] {
        let refs: Vec<String> = quad
            .iter()
            .map(|&i| {
                if i >= 8 {
                    format!("{}", i as i64 - 10)
                } else {
                    format!("{}", i + 1)
                }
            })
            .collect();
        lines.push(format!("f {}", refs.join(" ")));
    }
    lines.join(line_end) + line_end
}

#[test]
fn obj_keeps_v_order_across_objects_and_fan_triangulates() {
    let dir = TempDir::new("obj");
    assert_cube(&load_ok(&dir.write("cube.obj", cube_obj("\n").as_bytes())));
    assert_cube(&load_ok(
        &dir.write("crlf.OBJ", cube_obj("\r\n").as_bytes()),
    ));
}

#[test]
fn obj_keeps_unreferenced_vertices_and_forward_references() {
    let dir = TempDir::new("obj-order");
    // Face before its vertices; vertex 3 (0-based) is never used but keeps its row.
    // Inline comments are not data.
    let text = "f 1 2 3 # first\nv 0 0 0 # origin\nv 1 0 0\nv 0 1 0\nv 5 5 5\n";
    let mesh = load_ok(&dir.write("forward.obj", text.as_bytes()));
    assert_eq!(mesh.positions.len(), 4);
    assert_eq!(mesh.positions[3], Vec3::splat(5.0));
    assert_eq!(mesh.indices, vec![0, 1, 2]);
}

/// The OBJ reader streams the file a line at a time: lines longer than its read buffer, a
/// last line without a newline and continued records keep their meaning and line numbers.
#[test]
fn obj_streams_long_lines_and_numbers_lines_across_continuations() {
    let dir = TempDir::new("obj-stream");
    let comment = format!("# {}\n", "x".repeat(300_000));
    let text = format!("{comment}v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 \\\n 2 \\\n 3");
    let mesh = load_ok(&dir.write("long.obj", text.as_bytes()));
    assert_eq!(mesh.positions.len(), 3);
    assert_eq!(mesh.indices, vec![0, 1, 2]);

    // The bad coordinate is on line 7: the continued face took lines 5 and 6.
    let text = format!("{comment}v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \\\n 3\nv 0 y 0\n");
    let error = load_err(&dir.write("numbered.obj", text.as_bytes()));
    assert!(error.to_string().contains("line 7:"), "{error}");
    // An error inside a continued record names its first line.
    let text = "v 0 0 0\nv 1 0 0\nf 1 \\\n 2\n";
    let error = load_err(&dir.write("continued.obj", text.as_bytes()));
    assert!(error.to_string().contains("line 3:"), "{error}");

    // A directory named like an OBJ opens but cannot be read: an I/O error, not a panic.
    let folder = dir.0.join("folder.obj");
    std::fs::create_dir_all(&folder).expect("create folder");
    assert!(matches!(load_err(&folder), MeshLoadError::Io { .. }));
}

#[test]
fn obj_errors_name_the_file_and_fault() {
    let dir = TempDir::new("obj-errors");
    let cases: [(&str, &str, &str); 7] = [
        (
            "range.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",
            "vertex 3",
        ),
        (
            "negative.obj",
            "v 0 0 0\nv 1 0 0\nf -1 -2 -3\n",
            "out of range",
        ),
        (
            "zero.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
            "out of range",
        ),
        (
            "line.obj",
            "v 0 0 0\nv 1 0 0\nf 1 2\n",
            "face has 2 vertices",
        ),
        ("coord.obj", "v 0 zero 0\n", "line 1"),
        (
            "nan.obj",
            "v 0 0 0\nv 1 NaN 0\nv 0 1 0\nf 1 2 3\n",
            "non-finite",
        ),
        (
            "points.obj",
            "v 0 0 0\nv 1 0 0\np 1\nl 1 2\n",
            "no triangles",
        ),
    ];
    for (name, text, expected) in cases {
        let error = load_err(&dir.write(name, text.as_bytes()));
        assert!(error.to_string().contains(expected), "{name}: {error}");
    }
    assert!(matches!(
        load_err(&dir.write("range2.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")),
        MeshLoadError::IndexOutOfRange {
            triangle: 0,
            index: 3,
            vertex_count: 3,
            ..
        }
    ));
}

// ---------------------------------------------------------------- PLY

fn ply_ascii_cube() -> Vec<u8> {
    let p = cube_positions();
    let mut text = String::from(
        "ply\nformat ascii 1.0\ncomment written by the io_formats test\n\
         element vertex 10\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\n\
         element face 6\nproperty list uchar int vertex_indices\nproperty uchar flags\n\
         end_header\n",
    );
    for v in &p {
        text += &format!("{} {} {} 200\n", v.x, v.y, v.z);
    }
    for q in &CUBE_QUADS {
        text += &format!("4 {} {} {} {} 7\n", q[0], q[1], q[2], q[3]);
    }
    text.into_bytes()
}

/// Binary little-endian: double coordinates, `uint` indices named `vertex_index`, and an
/// extra element after the faces.
fn ply_binary_le_cube() -> Vec<u8> {
    let mut bytes = b"ply\nformat binary_little_endian 1.0\n\
        element vertex 10\nproperty double x\nproperty double y\nproperty double z\n\
        element face 6\nproperty list uchar uint vertex_index\n\
        element edge 1\nproperty int vertex1\nproperty int vertex2\n\
        end_header\n"
        .to_vec();
    for v in cube_positions() {
        for c in v.to_array() {
            bytes.extend_from_slice(&f64::from(c).to_le_bytes());
        }
    }
    for q in &CUBE_QUADS {
        bytes.push(4);
        for i in q {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
    }
    bytes.extend_from_slice(&0i32.to_le_bytes());
    bytes.extend_from_slice(&1i32.to_le_bytes());
    bytes
}

/// Binary big-endian: float coordinates (plus a normal), `ushort` indices.
fn ply_binary_be_cube() -> Vec<u8> {
    let mut bytes = b"ply\nformat binary_big_endian 1.0\n\
        element vertex 10\nproperty float x\nproperty float y\nproperty float z\n\
        property float nx\n\
        element face 6\nproperty list uchar ushort vertex_indices\n\
        end_header\n"
        .to_vec();
    for v in cube_positions() {
        for c in v.to_array() {
            bytes.extend_from_slice(&c.to_be_bytes());
        }
        bytes.extend_from_slice(&1.0f32.to_be_bytes());
    }
    for q in &CUBE_QUADS {
        bytes.push(4);
        for &i in q {
            bytes.extend_from_slice(&(i as u16).to_be_bytes());
        }
    }
    bytes
}

#[test]
fn ply_ascii_and_binary_keep_vertex_element_order() {
    let dir = TempDir::new("ply");
    assert_cube(&load_ok(&dir.write("ascii.ply", &ply_ascii_cube())));
    assert_cube(&load_ok(&dir.write("le.ply", &ply_binary_le_cube())));
    assert_cube(&load_ok(&dir.write("be.PLY", &ply_binary_be_cube())));
}

#[test]
fn ply_errors_name_the_file_and_fault() {
    let dir = TempDir::new("ply-errors");
    let header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                  property float z\n";
    let verts = "0 0 0\n1 0 0\n0 1 0\n";
    let cases = [
        (
            "range.ply",
            format!(
                "{header}element face 1\nproperty list uchar int vertex_indices\nend_header\n{verts}3 0 1 3\n"
            ),
            "refers to vertex 3",
        ),
        (
            "negative.ply",
            format!(
                "{header}element face 1\nproperty list uchar int vertex_indices\nend_header\n{verts}3 0 -1 2\n"
            ),
            "refers to vertex -1",
        ),
        (
            "edge.ply",
            format!(
                "{header}element face 1\nproperty list uchar int vertex_indices\nend_header\n{verts}2 0 1\n"
            ),
            "face 0 has 2 vertices",
        ),
        ("cloud.ply", format!("{header}end_header\n{verts}"), "no triangles"),
        (
            "unnamed.ply",
            format!(
                "{header}element face 1\nproperty list uchar int corners\nend_header\n{verts}3 0 1 2\n"
            ),
            "no \"vertex_indices\"",
        ),
        (
            "noz.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n"
                .to_string(),
            "no \"z\" property",
        ),
        (
            "short.ply",
            format!(
                "{header}element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n"
            ),
            "invalid PLY file",
        ),
    ];
    for (name, text, expected) in cases {
        let error = load_err(&dir.write(name, text.as_bytes()));
        assert!(error.to_string().contains(expected), "{name}: {error}");
    }
}

// ---------------------------------------------------------------- STL

/// The cube's triangles as STL facets: 3 corners each, in triangle order.
fn stl_corners() -> Vec<Vec3> {
    let p = cube_positions();
    cube_triangles().iter().map(|&i| p[i as usize]).collect()
}

fn stl_ascii_cube(first_line: &str) -> Vec<u8> {
    let corners = stl_corners();
    let mut text = format!("{first_line}\n");
    for t in corners.chunks_exact(3) {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        text += &format!("  facet normal {} {} {}\n    outer loop\n", n.x, n.y, n.z);
        for v in t {
            text += &format!("      vertex {:e} {:e} {:e}\n", v.x, v.y, v.z);
        }
        text += "    endloop\n  endfacet\n";
    }
    text += "endsolid cube\n";
    text.into_bytes()
}

fn stl_binary_cube(header: &[u8]) -> Vec<u8> {
    let corners = stl_corners();
    let mut bytes = header.to_vec();
    bytes.resize(80, b' ');
    bytes.extend_from_slice(&((corners.len() / 3) as u32).to_le_bytes());
    for t in corners.chunks_exact(3) {
        for c in [0.0f32; 3]
            .into_iter()
            .chain(t.iter().flat_map(|v| v.to_array()))
        {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&[0, 0]);
    }
    bytes
}

fn assert_stl_cube(mesh: &LoadedMesh) {
    assert_eq!(
        mesh.positions,
        stl_corners(),
        "STL corners must be kept in facet order"
    );
    assert_eq!(
        mesh.indices,
        (0..36).collect::<Vec<u32>>(),
        "STL is not welded"
    );
}

#[test]
fn stl_ascii_and_binary_keep_corners_in_facet_order() {
    let dir = TempDir::new("stl");
    assert_stl_cube(&load_ok(
        &dir.write("ascii.stl", &stl_ascii_cube("solid cube")),
    ));
    assert_stl_cube(&load_ok(&dir.write("bare.stl", &stl_ascii_cube("solid"))));
    assert_stl_cube(&load_ok(
        &dir.write("binary.stl", &stl_binary_cube(b"exported")),
    ));
    // Some exporters start the binary header with "solid"; the size gives it away.
    assert_stl_cube(&load_ok(
        &dir.write("solid.STL", &stl_binary_cube(b"solid cube binary")),
    ));
}

#[test]
fn stl_errors_name_the_file_and_fault() {
    let dir = TempDir::new("stl-errors");
    let mut truncated = stl_binary_cube(b"binary");
    truncated.truncate(84 + 50 * 5 + 7);
    let error = load_err(&dir.write("truncated.stl", &truncated));
    assert!(
        error.to_string().contains("declares 12 triangles"),
        "{error}"
    );

    let error = load_err(&dir.write("tiny.stl", b"abc"));
    assert!(error.to_string().contains("too short"), "{error}");

    let mut empty = stl_binary_cube(b"binary");
    empty.truncate(84);
    empty[80..84].copy_from_slice(&0u32.to_le_bytes());
    let error = load_err(&dir.write("empty.stl", &empty));
    assert!(
        matches!(error, MeshLoadError::NoTriangles { .. }),
        "{error}"
    );

    let mut bad = String::from_utf8(stl_ascii_cube("solid cube")).expect("ascii");
    bad = bad.replacen("vertex", "vertexx", 1);
    let error = load_err(&dir.write("bad.stl", bad.as_bytes()));
    assert!(error.to_string().contains("facet 0"), "{error}");
}

// ---------------------------------------------------------------- glTF

fn base64(bytes: &[u8]) -> String {
    const TABLE: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(TABLE[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A small triangle (mesh 0, primitive 1) and a 4-vertex strip (mesh 1).
const TRIANGLE: [[f32; 3]; 3] = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]];
const STRIP: [[f32; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 1.0, 0.5],
];
const POINTS: [[f32; 3]; 2] = [[7.0, 7.0, 7.0], [8.0, 8.0, 8.0]];

/// The binary buffer: positions (cube, triangle, points, strip), u16 cube indices, u8 strip
/// indices. 304 bytes, every accessor aligned.
fn gltf_buffer() -> Vec<u8> {
    let mut bytes = Vec::new();
    let cube = cube_positions();
    let all = cube
        .iter()
        .map(|v| v.to_array())
        .chain(TRIANGLE)
        .chain(POINTS)
        .chain(STRIP);
    for p in all {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    assert_eq!(bytes.len(), 228);
    for i in cube_triangles() {
        bytes.extend_from_slice(&(i as u16).to_le_bytes());
    }
    bytes.extend_from_slice(&[0, 1, 2, 3]);
    assert_eq!(bytes.len(), 304);
    bytes
}

/// Scene 1 (the default) has node 0 (translated by +10 x, mesh 0) with child node 1
/// (mirrored in x, mesh 1), then node 2 (mesh 1, no transform). Scene 0 must be ignored.
fn gltf_json(buffer_entry: &str) -> String {
    format!(
        r#"{{
  "asset": {{"version": "2.0", "generator": "io_formats test"}},
  "scene": 1,
  "scenes": [{{"nodes": [3]}}, {{"nodes": [0, 2]}}],
  "nodes": [
    {{"mesh": 0, "translation": [10, 0, 0], "children": [1]}},
    {{"mesh": 1, "scale": [-1, 1, 1]}},
    {{"mesh": 1}},
    {{"mesh": 0, "translation": [0, 99, 0]}}
  ],
  "meshes": [
    {{"primitives": [
      {{"attributes": {{"POSITION": 0}}, "indices": 4, "mode": 4}},
      {{"attributes": {{"POSITION": 1}}}},
      {{"attributes": {{"POSITION": 2}}, "mode": 0}}
    ]}},
    {{"primitives": [{{"attributes": {{"POSITION": 3}}, "indices": 5, "mode": 5}}]}}
  ],
  "accessors": [
    {{"bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": 10, "type": "VEC3"}},
    {{"bufferView": 0, "byteOffset": 120, "componentType": 5126, "count": 3, "type": "VEC3"}},
    {{"bufferView": 0, "byteOffset": 156, "componentType": 5126, "count": 2, "type": "VEC3"}},
    {{"bufferView": 0, "byteOffset": 180, "componentType": 5126, "count": 4, "type": "VEC3"}},
    {{"bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR"}},
    {{"bufferView": 2, "componentType": 5121, "count": 4, "type": "SCALAR"}}
  ],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 228}},
    {{"buffer": 0, "byteOffset": 228, "byteLength": 72}},
    {{"buffer": 0, "byteOffset": 300, "byteLength": 4}}
  ],
  "buffers": [{buffer_entry}]
}}"#
    )
}

fn embedded_gltf() -> Vec<u8> {
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&gltf_buffer())
    );
    gltf_json(&format!(r#"{{"byteLength": 304, "uri": "{uri}"}}"#)).into_bytes()
}

fn glb() -> Vec<u8> {
    let mut json = gltf_json(r#"{"byteLength": 304}"#).into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let bin = gltf_buffer();
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut bytes = b"glTF".to_vec();
    bytes.extend_from_slice(&2u32.to_le_bytes());
    bytes.extend_from_slice(&(total as u32).to_le_bytes());
    bytes.extend_from_slice(&(json.len() as u32).to_le_bytes());
    bytes.extend_from_slice(b"JSON");
    bytes.extend_from_slice(&json);
    bytes.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    bytes.extend_from_slice(b"BIN\0");
    bytes.extend_from_slice(&bin);
    bytes
}

fn expected_gltf() -> LoadedMesh {
    let shift = Vec3::new(10.0, 0.0, 0.0);
    let mut positions: Vec<Vec3> = cube_positions().into_iter().map(|p| p + shift).collect();
    positions.extend(TRIANGLE.iter().map(|&p| Vec3::from_array(p) + shift));
    // Node 1: world = translate(10) * scale(-1, 1, 1).
    positions.extend(STRIP.iter().map(|&[x, y, z]| Vec3::new(10.0 - x, y, z)));
    positions.extend(STRIP.iter().map(|&p| Vec3::from_array(p)));

    let mut indices = cube_triangles();
    indices.extend([10, 11, 12]);
    // Strip 0 1 2 3 gives (0 1 2), (1 3 2); the mirrored node reverses both windings.
    indices.extend([13, 15, 14, 14, 15, 16]);
    indices.extend([17, 18, 19, 18, 20, 19]);
    LoadedMesh { positions, indices }
}

#[test]
fn gltf_embedded_glb_and_external_buffers_merge_in_scene_order() {
    let dir = TempDir::new("gltf");
    let expected = expected_gltf();
    assert_eq!(
        load_ok(&dir.write("embedded.gltf", &embedded_gltf())),
        expected
    );
    assert_eq!(load_ok(&dir.write("binary.GLB", &glb())), expected);

    dir.write("external.bin", &gltf_buffer());
    let external = gltf_json(r#"{"byteLength": 304, "uri": "external.bin"}"#);
    assert_eq!(
        load_ok(&dir.write("external.gltf", external.as_bytes())),
        expected
    );
}

#[test]
fn gltf_errors_name_the_file_and_fault() {
    let dir = TempDir::new("gltf-errors");
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&gltf_buffer())
    );
    let good = gltf_json(&format!(r#"{{"byteLength": 304, "uri": "{uri}"}}"#));

    // Strip index 3 of mesh 1 pointed past its 4 vertices.
    let mut buffer = gltf_buffer();
    buffer[303] = 4;
    let bad_index = gltf_json(&format!(
        r#"{{"byteLength": 304, "uri": "data:application/octet-stream;base64,{}"}}"#,
        base64(&buffer)
    ));
    let error = load_err(&dir.write("index.gltf", bad_index.as_bytes()));
    assert!(
        error
            .to_string()
            .contains("mesh 1 primitive 0 refers to vertex 4"),
        "{error}"
    );

    // 36 cube indices read as 35: not a whole number of triangles.
    let partial = good.replace(r#""count": 36"#, r#""count": 35"#);
    let error = load_err(&dir.write("partial.gltf", partial.as_bytes()));
    assert!(error.to_string().contains("35 indices"), "{error}");

    // Accessor reaching past its buffer view.
    let overrun = good.replace(r#""count": 10"#, r#""count": 30"#);
    load_err(&dir.write("overrun.gltf", overrun.as_bytes()));

    let missing = gltf_json(r#"{"byteLength": 304, "uri": "missing.bin"}"#);
    load_err(&dir.write("missing.gltf", missing.as_bytes()));

    let lines_only = good.replace(r#""mode": 4"#, r#""mode": 1"#).replace(
        r#"{"attributes": {"POSITION": 1}}"#,
        r#"{"attributes": {"POSITION": 1}, "mode": 3}"#,
    );
    let lines_only = lines_only.replace(r#""mode": 5"#, r#""mode": 2"#);
    let error = load_err(&dir.write("lines.gltf", lines_only.as_bytes()));
    assert!(
        matches!(error, MeshLoadError::NoTriangles { .. }),
        "{error}"
    );

    let cycle = good.replace(
        r#"{"mesh": 1, "scale": [-1, 1, 1]}"#,
        r#"{"mesh": 1, "children": [0]}"#,
    );
    let error = load_err(&dir.write("cycle.gltf", cycle.as_bytes()));
    assert!(error.to_string().contains("appears twice"), "{error}");

    let quantized = good.replacen(
        r#""componentType": 5126, "count": 10"#,
        r#""componentType": 5122, "count": 10"#,
        1,
    );
    load_err(&dir.write("quantized.gltf", quantized.as_bytes()));
}

// ---------------------------------------------------------------- all formats

#[test]
fn unknown_extension_and_missing_file_are_errors() {
    let dir = TempDir::new("misc");
    let error = load_err(&dir.write("mesh.fbx", b"whatever"));
    assert!(
        matches!(error, MeshLoadError::UnsupportedFormat { .. }),
        "{error}"
    );
    let error = load_err(&dir.write("noextension", b"v 0 0 0"));
    assert!(
        matches!(error, MeshLoadError::UnsupportedFormat { .. }),
        "{error}"
    );
    let missing = dir.0.join("absent.obj");
    let error = load_err(&missing);
    assert!(matches!(error, MeshLoadError::Io { .. }), "{error}");
}

/// A deterministic byte stream (64-bit LCG), so failures reproduce.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

fn valid_files() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        ("fuzz.obj", cube_obj("\n").into_bytes()),
        ("fuzz_ascii.ply", ply_ascii_cube()),
        ("fuzz_le.ply", ply_binary_le_cube()),
        ("fuzz_be.ply", ply_binary_be_cube()),
        ("fuzz_ascii.stl", stl_ascii_cube("solid cube")),
        ("fuzz_binary.stl", stl_binary_cube(b"solid but binary")),
        ("fuzz.gltf", embedded_gltf()),
        ("fuzz.glb", glb()),
    ]
}

#[test]
fn truncated_files_never_panic() {
    let dir = TempDir::new("truncated");
    for (name, bytes) in valid_files() {
        let step = (bytes.len() / 300).max(1);
        for len in (0..bytes.len()).step_by(step) {
            assert_graceful(&dir.write(name, &bytes[..len]));
        }
    }
}

#[test]
fn corrupted_and_garbage_files_never_panic() {
    let dir = TempDir::new("corrupted");
    let mut rng = Lcg(0x5eed);
    for (name, bytes) in valid_files() {
        for _ in 0..300 {
            let mut corrupted = bytes.clone();
            for _ in 0..1 + rng.next() % 4 {
                let at = rng.next() as usize % corrupted.len();
                corrupted[at] = rng.next() as u8;
            }
            assert_graceful(&dir.write(name, &corrupted));
        }
        for len in [1, 7, 84, 200, 1000, 5000] {
            let garbage: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            assert_graceful(&dir.write(name, &garbage));
        }
    }
}

// ---------------------------------------------------------------- shared meshes

#[test]
fn shared_meshes_load_with_the_documented_counts() {
    let Some(root) = shared_meshes_dir("the shared-mesh loading test") else {
        return;
    };
    for (name, vertices, faces) in SHARED_MESHES {
        let mesh = load_ok(&root.join(name));
        assert_eq!(
            (mesh.vertex_count(), mesh.triangle_count()),
            (vertices, faces),
            "{name}"
        );
        // The teapot is a triangle soup by format: 3 corners per facet, in order.
        if name.ends_with(".stl") {
            assert_eq!(
                mesh.indices,
                (0..3 * faces as u32).collect::<Vec<_>>(),
                "{name}"
            );
        }
    }
    // Any other mesh file there must load too.
    for path in shared_mesh_files(&root) {
        let mesh = load_ok(&path);
        assert!(mesh.triangle_count() > 0, "{}", path.display());
    }
}
