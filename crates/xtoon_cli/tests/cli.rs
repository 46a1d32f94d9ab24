//! End-to-end tests of the `xtoon` binary: CSV layout and row order, the `--timings` JSON
//! line, method selection, saliency, and one-line errors for bad files and arguments.
//!
//! With `XTOON_MESHES` set (CI: `../shared/meshes`), every mesh listed there is analysed too.

#[path = "../../xtoon_geometry/tests/shared_meshes/mod.rs"]
mod shared_meshes;

mod support;

use shared_meshes::{SHARED_MESHES, shared_meshes_dir};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Output;
use support::{TempDir, stderr, stdout, xtoon};

use bevy_xtoon::geometry::shapes;
use glam::Vec3;

fn obj_text(positions: &[Vec3], indices: &[u32]) -> String {
    let mut text = String::from("# written by the cli test\n");
    for p in positions {
        text += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for t in indices.chunks_exact(3) {
        text += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    text
}

const SMALL_RADIUS: f32 = 1.0;
const LARGE_RADIUS: f32 = 4.0;

/// Two spheres (radius 1 and 4, far apart) whose vertices alternate in the file: file
/// vertex `2i` is vertex `i` of the small sphere, `2i + 1` vertex `i` of the large one. Then
/// a seam: copies of the small sphere's first [`SEAM`] vertices, each used by one of its
/// triangles. A CLI that lost the file's vertex order, or wrote welded rows, could not give
/// every row the curvature of its own sphere. Returns positions, triangles and each
/// vertex's radius.
fn interleaved_spheres() -> (Vec<Vec3>, Vec<u32>, Vec<f32>) {
    let small = shapes::uv_sphere(f64::from(SMALL_RADIUS), 48, 24);
    let large = shapes::uv_sphere(f64::from(LARGE_RADIUS), 48, 24);
    let n = small.positions.len();
    assert_eq!(n, large.positions.len());
    let offset = Vec3::new(20.0, 0.0, 0.0);
    let mut positions: Vec<Vec3> = small
        .positions
        .iter()
        .zip(&large.positions)
        .flat_map(|(&a, &b)| [a, b + offset])
        .collect();
    positions.extend_from_slice(&small.positions[..SEAM]);
    let mut radii: Vec<f32> = (0..2 * n)
        .map(|i| {
            if i % 2 == 0 {
                SMALL_RADIUS
            } else {
                LARGE_RADIUS
            }
        })
        .collect();
    radii.extend([SMALL_RADIUS; SEAM]);

    // The first triangle at each of those vertices takes the copy, the others the original.
    let mut copied = [false; SEAM];
    let small_triangles: Vec<u32> = small
        .indices
        .iter()
        .map(|&i| match copied.get_mut(i as usize) {
            Some(done) if !*done => {
                *done = true;
                (2 * n) as u32 + i
            }
            _ => 2 * i,
        })
        .collect();
    let indices: Vec<u32> = small_triangles
        .into_iter()
        .chain(large.indices.iter().map(|&i| 2 * i + 1))
        .collect();
    let seam_used = (2 * n..2 * n + SEAM).all(|v| indices.contains(&(v as u32)));
    let original_used = (0..SEAM).all(|v| indices.contains(&(2 * v as u32)));
    assert!(seam_used && original_used, "the seam must split vertices");
    (positions, indices, radii)
}

/// Seam vertices in [`interleaved_spheres`].
const SEAM: usize = 40;

fn read_csv(path: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("read the CSV");
    let mut lines = text.lines();
    let header = lines.next().expect("CSV header").to_string();
    let rows = lines
        .map(|line| {
            line.split(',')
                .map(|v| {
                    v.parse::<f64>()
                        .unwrap_or_else(|_| panic!("bad CSV value {v:?}"))
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// A JSON value as far as the `--timings` line needs: numbers and objects (keys in order).
#[derive(Debug, Clone, PartialEq)]
enum Json {
    Number(f64),
    Object(Vec<(String, Json)>),
}

impl Json {
    fn parse(text: &str) -> Option<Json> {
        let mut parser = JsonParser {
            bytes: text.as_bytes(),
            at: 0,
        };
        let value = parser.value()?;
        parser.skip_whitespace();
        (parser.at == parser.bytes.len()).then_some(value)
    }

    fn keys(&self) -> Vec<&str> {
        match self {
            Json::Object(members) => members.iter().map(|(k, _)| k.as_str()).collect(),
            Json::Number(_) => Vec::new(),
        }
    }

    fn get(&self, key: &str) -> Option<&Json> {
        match self {
            Json::Object(members) => members.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            Json::Number(_) => None,
        }
    }

    fn number(&self, key: &str) -> f64 {
        match self.get(key) {
            Some(Json::Number(n)) => *n,
            other => panic!("{key} is not a number: {other:?}"),
        }
    }
}

struct JsonParser<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl JsonParser<'_> {
    fn skip_whitespace(&mut self) {
        while self.bytes.get(self.at).is_some_and(u8::is_ascii_whitespace) {
            self.at += 1;
        }
    }

    fn eat(&mut self, byte: u8) -> Option<()> {
        self.skip_whitespace();
        (self.bytes.get(self.at) == Some(&byte)).then(|| self.at += 1)
    }

    fn value(&mut self) -> Option<Json> {
        self.skip_whitespace();
        match self.bytes.get(self.at)? {
            b'{' => self.object(),
            _ => self.number(),
        }
    }

    fn object(&mut self) -> Option<Json> {
        self.eat(b'{')?;
        let mut members = Vec::new();
        if self.eat(b'}').is_some() {
            return Some(Json::Object(members));
        }
        loop {
            let key = self.string()?;
            self.eat(b':')?;
            members.push((key, self.value()?));
            if self.eat(b',').is_none() {
                self.eat(b'}')?;
                return Some(Json::Object(members));
            }
        }
    }

    fn string(&mut self) -> Option<String> {
        self.eat(b'"')?;
        let start = self.at;
        while *self.bytes.get(self.at)? != b'"' {
            self.at += 1;
        }
        let text = std::str::from_utf8(&self.bytes[start..self.at])
            .ok()?
            .to_string();
        self.at += 1;
        Some(text)
    }

    fn number(&mut self) -> Option<Json> {
        let start = self.at;
        while self
            .bytes
            .get(self.at)
            .is_some_and(|b| b.is_ascii_digit() || b"+-.eE".contains(b))
        {
            self.at += 1;
        }
        let text = std::str::from_utf8(&self.bytes[start..self.at]).ok()?;
        text.parse().ok().map(Json::Number)
    }
}

/// Checks the `--timings` line: the last stdout line, exactly the documented keys in order,
/// the given counts, and non-negative finite seconds.
fn check_timings(output: &Output, vertices: usize, faces: usize, saliency: bool) {
    let text = stdout(output);
    let last = text.lines().last().expect("a --timings line on stdout");
    assert_eq!(
        text.lines().count(),
        1,
        "stdout must be the JSON line only: {text:?}"
    );
    let json = Json::parse(last).unwrap_or_else(|| panic!("not JSON: {last}"));
    assert_eq!(json.keys(), ["vertices", "faces", "seconds"], "{last}");
    assert_eq!(json.number("vertices"), vertices as f64, "{last}");
    assert_eq!(json.number("faces"), faces as f64, "{last}");
    let seconds = json.get("seconds").expect("seconds");
    let mut expected = vec!["load", "weld", "curvature"];
    if saliency {
        expected.push("saliency");
    }
    assert_eq!(seconds.keys(), expected, "{last}");
    for key in expected {
        let s = seconds.number(key);
        assert!(s.is_finite() && s >= 0.0, "{key} = {s} in {last}");
    }
}

/// A failed run: the expected exit status, and stderr one line naming `culprit`.
fn check_failure(output: &Output, status: i32, culprit: &str) {
    let err = stderr(output);
    assert_eq!(output.status.code(), Some(status), "stderr: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "stderr must be one line: {err:?}"
    );
    assert!(
        err.contains(culprit),
        "stderr does not name {culprit}: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn analyze_writes_one_row_per_file_vertex_in_file_order() {
    let dir = TempDir::new("order");
    let (positions, indices, radii) = interleaved_spheres();
    let mesh = dir.write("spheres.obj", obj_text(&positions, &indices).as_bytes());
    let csv = dir.path("spheres.csv");

    let output = xtoon(&analyze_args(&mesh, &csv, &["--timings"]));
    assert!(output.status.success(), "stderr: {}", stderr(&output));
    check_timings(&output, positions.len(), indices.len() / 3, false);

    let (header, rows) = read_csv(&csv);
    assert_eq!(header, "k1,k2,mean,gauss");
    assert_eq!(rows.len(), positions.len());
    for (i, row) in rows.iter().enumerate() {
        let radius = f64::from(radii[i]);
        let (k, gauss) = (1.0 / radius, 1.0 / (radius * radius));
        assert_eq!(row.len(), 4, "row {i}");
        for (name, value, exact) in [
            ("k1", row[0], k),
            ("k2", row[1], k),
            ("mean", row[2], k),
            ("gauss", row[3], gauss),
        ] {
            assert!(
                (value - exact).abs() <= 0.05 * exact,
                "row {i} {name} = {value}, sphere of radius {radius} has {exact}"
            );
        }
        assert!(row[0] >= row[1], "row {i}: k1 < k2");
    }
}

fn small_sphere_obj(dir: &TempDir) -> (PathBuf, usize) {
    let sphere = shapes::uv_sphere(2.0, 32, 16);
    let path = dir.write(
        "sphere.obj",
        obj_text(&sphere.positions, &sphere.indices).as_bytes(),
    );
    (path, sphere.positions.len())
}

fn analyze_args<'a>(mesh: &'a Path, csv: &'a Path, extra: &[&'a str]) -> Vec<&'a OsStr> {
    let mut args = vec![
        OsStr::new("analyze"),
        mesh.as_os_str(),
        OsStr::new("--out"),
        csv.as_os_str(),
    ];
    args.extend(extra.iter().map(|s| OsStr::new(*s)));
    args
}

#[test]
fn every_method_name_selects_its_estimator() {
    let dir = TempDir::new("methods");
    let (mesh, vertices) = small_sphere_obj(&dir);
    let mut mean_columns = Vec::new();
    for method in ["default", "smoothed", "rusinkiewicz", "meyer", "taubin"] {
        let csv = dir.path(&format!("{method}.csv"));
        let output = xtoon(&analyze_args(&mesh, &csv, &["--method", method]));
        assert!(output.status.success(), "{method}: {}", stderr(&output));
        let (header, rows) = read_csv(&csv);
        assert_eq!(header, "k1,k2,mean,gauss", "{method}");
        assert_eq!(rows.len(), vertices, "{method}");
        let mean: Vec<f64> = rows.iter().map(|r| r[2]).collect();
        let average = mean.iter().sum::<f64>() / mean.len() as f64;
        assert!(
            (average - 0.5).abs() < 0.025,
            "{method}: average H = {average}, exact 0.5"
        );
        mean_columns.push((method, mean));
    }
    // `smoothed` is an alias of `default`; the other three are different estimators.
    assert_eq!(mean_columns[0].1, mean_columns[1].1);
    for other in &mean_columns[2..] {
        assert_ne!(
            mean_columns[0].1, other.1,
            "{} gave the default's values",
            other.0
        );
    }
}

#[test]
fn unknown_method_is_a_usage_error_listing_the_valid_names() {
    let dir = TempDir::new("bad-method");
    let (mesh, _) = small_sphere_obj(&dir);
    let csv = dir.path("out.csv");
    let output = xtoon(&analyze_args(&mesh, &csv, &["--method", "trimesh"]));
    check_failure(&output, 2, "trimesh");
    for name in ["default", "rusinkiewicz", "meyer", "taubin"] {
        assert!(stderr(&output).contains(name), "{}", stderr(&output));
    }
    assert!(!csv.exists());
}

#[test]
fn saliency_column_and_timing() {
    let dir = TempDir::new("saliency");
    let (mesh, vertices) = small_sphere_obj(&dir);
    for mode in ["fast", "exact"] {
        let csv = dir.path(&format!("{mode}.csv"));
        let output = xtoon(&analyze_args(
            &mesh,
            &csv,
            &[
                "--attributes",
                "curvature,saliency",
                "--saliency-mode",
                mode,
                "--timings",
            ],
        ));
        assert!(output.status.success(), "{mode}: {}", stderr(&output));
        check_timings(
            &output,
            vertices,
            shapes::uv_sphere(2.0, 32, 16).indices.len() / 3,
            true,
        );
        let (header, rows) = read_csv(&csv);
        assert_eq!(header, "k1,k2,mean,gauss,saliency");
        assert_eq!(rows.len(), vertices);
        assert!(
            rows.iter()
                .all(|r| r.len() == 5 && (0.0..=1.0).contains(&r[4])),
            "{mode}: saliency outside [0, 1]"
        );
    }
}

#[test]
fn saliency_normalization_selects_the_definition_or_the_shading_scale() {
    use bevy_xtoon::geometry::{SaliencyNormalization, SaliencyOptions, SurfaceMesh};
    let dir = TempDir::new("saliency-normalization");
    let head = shapes::sculpted_head(24);
    let mesh = dir.write(
        "head.obj",
        obj_text(&head.positions, &head.indices).as_bytes(),
    );
    let column = |extra: &[&str]| {
        let csv = dir.path("out.csv");
        let mut args = vec![
            "--attributes",
            "curvature,saliency",
            "--saliency-mode",
            "exact",
        ];
        args.extend_from_slice(extra);
        let output = xtoon(&analyze_args(&mesh, &csv, &args));
        assert!(output.status.success(), "{extra:?}: {}", stderr(&output));
        let (header, rows) = read_csv(&csv);
        assert_eq!(header, "k1,k2,mean,gauss,saliency");
        rows.iter().map(|r| r[4] as f32).collect::<Vec<f32>>()
    };
    // The library on the same mesh, per file vertex.
    let surface = SurfaceMesh::new(&head.positions, &head.indices).expect("valid head");
    let expected = |normalization| {
        let options = SaliencyOptions {
            normalization,
            ..SaliencyOptions::default()
        };
        surface.scatter(&surface.saliency(&options).expect("valid options"))
    };
    let (raw, shading) = (
        expected(SaliencyNormalization::Raw),
        expected(SaliencyNormalization::Shading),
    );
    assert_ne!(
        raw, shading,
        "the two normalizations must differ on the head"
    );
    assert_eq!(column(&[]), raw, "the default column is the raw definition");
    assert_eq!(column(&["--saliency-normalization", "raw"]), raw);
    assert_eq!(column(&["--saliency-normalization", "shading"]), shading);
    check_failure(
        &xtoon(&analyze_args(
            &mesh,
            &dir.path("x.csv"),
            &["--saliency-normalization", "lee"],
        )),
        2,
        "--saliency-normalization",
    );
}

#[test]
fn bad_files_fail_with_one_line_naming_the_file() {
    let dir = TempDir::new("bad-files");
    let cases = [
        dir.write("short_vertex.obj", b"v 1 2\nf 1 1 1\n"),
        dir.write("no_faces.obj", b"v 0 0 0\nv 1 0 0\n"),
        dir.write("truncated.stl", &[0u8; 90]),
        dir.write("garbage.ply", b"\x00\x01not a ply at all"),
        dir.write("garbage.glb", b"glTF\x02\x00\x00\x00\xff\xff\xff\xff"),
        dir.write("mesh.xyz", b"0 0 0"),
        dir.path("missing.obj"),
        // Loads, but every triangle is degenerate: the geometry stage must fail cleanly.
        dir.write("flat.obj", b"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n"),
    ];
    for mesh in cases {
        let csv = dir.path("out.csv");
        let output = xtoon(&analyze_args(&mesh, &csv, &["--timings"]));
        let name = mesh.file_name().and_then(|n| n.to_str()).expect("name");
        check_failure(&output, 1, name);
        assert!(
            stdout(&output).is_empty(),
            "{name}: no JSON line on failure"
        );
        assert!(!csv.exists(), "{name}: no CSV on failure");
    }
}

#[test]
fn unwritable_output_names_the_csv() {
    let dir = TempDir::new("unwritable");
    let (mesh, _) = small_sphere_obj(&dir);
    let csv = dir.path("no/such/dir/out.csv");
    check_failure(&xtoon(&analyze_args(&mesh, &csv, &[])), 1, "out.csv");
}

#[test]
fn bad_arguments_are_one_line_usage_errors() {
    let dir = TempDir::new("bad-args");
    let (mesh, _) = small_sphere_obj(&dir);
    let mesh = mesh.to_str().expect("UTF-8 temp path");
    let cases: [(&[&str], &str); 10] = [
        (&[], "no command"),
        (&["frobnicate"], "frobnicate"),
        (&["analyze"], "mesh file"),
        (&["analyze", mesh], "--out"),
        (&["analyze", mesh, "--out"], "--out needs a value"),
        (&["analyze", mesh, mesh, "--out", "x.csv"], "extra argument"),
        (&["analyze", mesh, "--out", "x.csv", "--colour"], "--colour"),
        (
            &["analyze", mesh, "--out", "x.csv", "--attributes", "colour"],
            "colour",
        ),
        (
            &["analyze", mesh, "--out", "x.csv", "--saliency-mode", "slow"],
            "--saliency-mode",
        ),
        (
            &["analyze", mesh, "--out", "a.csv", "--out=b.csv"],
            "given twice",
        ),
    ];
    for (args, culprit) in cases {
        check_failure(&xtoon(args), 2, culprit);
    }
}

#[test]
fn help_prints_usage() {
    for args in [
        &["help"][..],
        &["--help"],
        &["-h"],
        &["analyze", "--help"],
        &["help", "analyze"],
    ] {
        let output = xtoon(args);
        assert!(output.status.success(), "{args:?}");
        let text = stdout(&output);
        assert!(
            text.contains("xtoon analyze <MESH> --out <CSV>"),
            "{args:?}: {text}"
        );
    }
    assert!(stdout(&xtoon(&["analyze", "--help"])).contains("--method"));
}

#[test]
fn shared_meshes_analyse_to_finite_values() {
    let Some(root) = shared_meshes_dir("the shared-mesh CLI test") else {
        return;
    };
    let dir = TempDir::new("shared");
    for (name, vertices, faces) in SHARED_MESHES {
        let mesh = root.join(name);
        assert!(
            mesh.exists(),
            "{} is missing from XTOON_MESHES",
            mesh.display()
        );
        let csv = dir.path("out.csv");
        let output = xtoon(&analyze_args(&mesh, &csv, &["--timings"]));
        assert!(output.status.success(), "{name}: {}", stderr(&output));
        check_timings(&output, vertices, faces, false);
        let (header, rows) = read_csv(&csv);
        assert_eq!(header, "k1,k2,mean,gauss", "{name}");
        assert_eq!(rows.len(), vertices, "{name}");
        assert!(
            rows.iter().flatten().all(|v| v.is_finite()),
            "{name}: non-finite value"
        );
    }
}

/// A minimal GLB holding one indexed triangle primitive.
fn glb_bytes(positions: &[Vec3], indices: &[u32]) -> Vec<u8> {
    let mut bin: Vec<u8> = positions
        .iter()
        .flat_map(|p| p.to_array())
        .flat_map(f32::to_le_bytes)
        .collect();
    let positions_len = bin.len();
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let (min, max) = positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
"buffers":[{{"byteLength":{total}}}],
"bufferViews":[{{"buffer":0,"byteLength":{positions_len}}},{{"buffer":0,"byteOffset":{positions_len},"byteLength":{indices_len}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":{count},"type":"VEC3","min":[{},{},{}],"max":[{},{},{}]}},
{{"bufferView":1,"componentType":5125,"count":{index_count},"type":"SCALAR"}}]}}"#,
        min.x,
        min.y,
        min.z,
        max.x,
        max.y,
        max.z,
        total = bin.len(),
        indices_len = indices.len() * 4,
        count = positions.len(),
        index_count = indices.len(),
    );
    let mut json = json.into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend(((12 + 8 + json.len() + 8 + bin.len()) as u32).to_le_bytes());
    glb.extend((json.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&json);
    glb.extend((bin.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(&bin);
    glb
}

#[test]
fn bake_writes_the_attributes_and_keeps_the_geometry() {
    let dir = TempDir::new("bake");
    let torus = shapes::torus(1.0, 0.4, 24, 12);
    let input = dir.write("torus.glb", &glb_bytes(&torus.positions, &torus.indices));
    let output = dir.path("baked.glb");
    let run = xtoon(&[OsStr::new("bake"), input.as_os_str(), output.as_os_str()]);
    assert!(run.status.success(), "{}", stderr(&run));
    let bytes = std::fs::read(&output).expect("baked file");
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("_CURVATURE") && text.contains("_SALIENCY"));
    let reloaded = xtoon_geometry::io::load_mesh(&output).expect("baked GLB loads");
    assert_eq!(reloaded.positions, torus.positions);
    assert_eq!(reloaded.indices, torus.indices);

    // A file that is not glTF fails with one line naming it.
    let bad = dir.write("bad.glb", b"not a glb");
    let run = xtoon(&[OsStr::new("bake"), bad.as_os_str(), output.as_os_str()]);
    check_failure(&run, 1, "bad.glb");
}

#[test]
fn render_writes_a_picture_or_skips_without_a_gpu() {
    let dir = TempDir::new("render");
    let (mesh, _) = small_sphere_obj(&dir);
    let out = dir.path("toon.png");
    // `xtoon render` of the sphere in toon at 64 × 48, with `extra` arguments.
    let render = |extra: &[&str]| {
        let mut args = vec![
            OsStr::new("render"),
            mesh.as_os_str(),
            OsStr::new("--style"),
            OsStr::new("toon"),
            OsStr::new("--out"),
            out.as_os_str(),
            OsStr::new("--size"),
            OsStr::new("64x48"),
        ];
        args.extend(extra.iter().map(OsStr::new));
        xtoon(&args)
    };
    let run = render(&[]);
    let message = stderr(&run);
    if !run.status.success() && message.contains("no GPU adapter") {
        assert!(
            !xtoon_dev::render_capture::gpu_required(),
            "XTOON_REQUIRE_GPU=1 but: {message}"
        );
        println!("SKIPPED: no GPU adapter: {message}");
        return;
    }
    assert!(run.status.success(), "{message}");
    let picture = image::open(&out).expect("a PNG").to_rgba8();
    assert_eq!(picture.dimensions(), (64, 48));
    // A camera of one's own; a camera at the centre, or not three numbers, is a usage error.
    let with_eye = |eye: &str| render(&["--eye", eye]);
    let run = with_eye("2.5,1,-1");
    assert!(run.status.success(), "{}", stderr(&run));
    for bad in ["0,0,0", "1,2", "1,x,3", "nan,1,1"] {
        check_failure(&with_eye(bad), 2, "--eye");
    }
    // An unknown style is a usage error naming the valid ones.
    let run = xtoon(&[
        OsStr::new("render"),
        mesh.as_os_str(),
        OsStr::new("--style"),
        OsStr::new("sketchy"),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(stderr(&run).contains("screen-tone"), "{}", stderr(&run));
}

#[test]
fn batch_bake_bakes_the_good_files_names_the_broken_one_and_exits_1() {
    let dir = TempDir::new("bake-batch");
    let torus = shapes::torus(1.0, 0.4, 24, 12);
    let sphere = shapes::uv_sphere(1.0, 16, 8);
    let mut inputs = vec![
        dir.write("torus.glb", &glb_bytes(&torus.positions, &torus.indices)),
        dir.write("broken.glb", b"glTF\x02\0\0\0not really"),
        dir.write("sphere.glb", &glb_bytes(&sphere.positions, &sphere.indices)),
    ];
    // The real game assets too, where the shared data is present.
    let shared = std::env::var_os("XTOON_GLTF")
        .filter(|dir| !dir.is_empty())
        .map(PathBuf::from);
    match &shared {
        Some(gltf) => {
            inputs.push(gltf.join("Fox.glb"));
            inputs.push(gltf.join("FlightHelmet").join("FlightHelmet.gltf"));
        }
        None => eprintln!("note: XTOON_GLTF is not set; batch bake runs on generated files only"),
    }
    let out = dir.path("baked");
    let mut args = vec![OsStr::new("bake"), OsStr::new("--out-dir"), out.as_os_str()];
    args.extend(inputs.iter().map(|p| p.as_os_str()));
    let run = xtoon(&args);
    let err = stderr(&run);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(
        err.lines()
            .any(|l| l.contains("broken.glb") && !l.contains("->")),
        "the broken file is named: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let mut expected = vec!["sphere.glb", "torus.glb"];
    if shared.is_some() {
        expected.extend(["FlightHelmet.glb", "Fox.glb"]);
    }
    for name in &expected {
        let baked = out.join(name);
        let mesh = xtoon_geometry::io::load_mesh(&baked)
            .unwrap_or_else(|e| panic!("{name} baked and readable: {e}"));
        assert!(!mesh.positions.is_empty());
        let bytes = std::fs::read(&baked).expect("read");
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            text.contains("_CURVATURE") && text.contains("_SALIENCY"),
            "{name}"
        );
    }
    // Nothing else: no output for the broken file, no temporary file left behind.
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .expect("out dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    expected.sort();
    assert_eq!(written, expected);

    // Two inputs that would overwrite each other are a usage error.
    let again = dir.path("again");
    let run = xtoon(&[
        OsStr::new("bake"),
        OsStr::new("--out-dir"),
        again.as_os_str(),
        inputs[0].as_os_str(),
        inputs[0].as_os_str(),
    ]);
    check_failure(&run, 2, "would both be baked");
}
