//! `xtoon`: command-line tools of bevy_xtoon.
//!
//! ```text
//! xtoon analyze <MESH> --out <CSV> [--attributes curvature|curvature,saliency]
//!               [--method <name>] [--saliency-mode exact|fast] [--timings]
//! xtoon help
//! ```
//!
//! Arguments are parsed by hand (a handful of options does not justify a parser
//! dependency). Every failure is one line on stderr naming the file or argument at fault,
//! with exit status 1 (2 for usage errors); nothing panics on bad input.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use bevy_xtoon::geometry::{
    CurvatureMethod, GeometryError, SaliencyError, SaliencyMode, SaliencyOptions, SurfaceMesh,
    mesh_saliency,
};
use bevy_xtoon::io::{MeshLoadError, load_mesh};

const USAGE: &str = "\
xtoon: tools of bevy_xtoon (extended cartoon rendering with 3D toon textures)

USAGE:
    xtoon analyze <MESH> --out <CSV> [OPTIONS]
    xtoon presets <DIR> [--sheets <DIR>]
    xtoon report <curvature|saliency|styles> [--out-dir <DIR>]
    xtoon render <MESH> --style <STYLE> --out <PNG> [--size WxH] [--volume <FILE>]
    xtoon bake <IN.glb|IN.gltf> <OUT.glb>
    xtoon help

COMMANDS:
    analyze    Per-vertex curvature (and saliency) of a mesh file, as CSV
    presets    Write the preset tone volumes as PNG files (the layout the loader reads);
               with --sheets, also a contact sheet of each preset's slices
    report     Regenerate the accuracy/speed figures and charts (default --out-dir docs);
               saliency reads real meshes from $XTOON_MESHES when set; styles renders
               every style on shared meshes from $XTOON_MESHES (needs Vulkan)
    render     Render a mesh file headless (Vulkan; lavapipe works) in one style, after its
               analysis has finished. Styles: toon, xtoon-depth, xtoon-backlight,
               xtoon-highlight, saliency-highlight, curvature-silhouette, screen-tone,
               gradation, out-focus, debug-curvature, debug-saliency. --size defaults to
               800x800; --volume replaces the style's preset tone volume (.tone or PNG)
    bake       Write _CURVATURE and _SALIENCY vertex attributes into a GLB, so that apps
               using xtoon_gltf_plugin() load them instead of analysing on load
    help       Print this text

";

const ANALYZE_USAGE: &str = "\
xtoon analyze: per-vertex attributes of a mesh, one CSV row per vertex in the file's order

USAGE:
    xtoon analyze <MESH> --out <CSV> [OPTIONS]

MESH:
    .obj, .ply (ascii/binary), .stl (ascii/binary), .gltf or .glb. Rows follow the file's
    vertices: OBJ `v` records, PLY vertex elements, STL facet corners (3 per facet), glTF
    primitive vertices in scene order.

OPTIONS:
    -o, --out <CSV>             Where to write the CSV (required)
    --attributes <LIST>         curvature (default) or curvature,saliency
                                columns: k1,k2,mean,gauss[,saliency]
    --method <NAME>             Curvature estimator: default (alias smoothed),
                                rusinkiewicz, meyer, taubin [default: default]
    --saliency-mode <MODE>      exact, fast or auto (whichever is cheaper for the mesh)
                                [default: exact]; saliency is computed from the mean
                                curvature of --method
    --timings                   Print one JSON line of counts and timings to stdout:
                                {\"vertices\":N,\"faces\":M,\"seconds\":{\"load\":..,
                                \"weld\":..,\"curvature\":..[,\"saliency\":..]}}
    -h, --help                  Print this text
";

fn main() -> ExitCode {
    let args: Vec<OsString> = std::env::args_os().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("xtoon: {error}");
            ExitCode::from(error.exit_status())
        }
    }
}

/// Why a command failed. Each message is one line.
#[derive(Debug, thiserror::Error)]
enum CliError {
    /// Bad command line.
    #[error("{0} (see `xtoon help`)")]
    Usage(String),
    /// The mesh file could not be loaded (the message names the file).
    #[error(transparent)]
    Load(#[from] MeshLoadError),
    /// The mesh loaded but cannot be analysed.
    #[error("{}: {source}", path.display())]
    Geometry {
        path: PathBuf,
        source: GeometryError,
    },
    /// Saliency rejected its input.
    #[error("{}: saliency: {source}", path.display())]
    Saliency {
        path: PathBuf,
        source: SaliencyError,
    },
    /// A report or preset command failed (the message says where).
    #[error("{0}")]
    Other(String),
    /// The output could not be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl CliError {
    fn exit_status(&self) -> u8 {
        match self {
            CliError::Usage(_) => 2,
            _ => 1,
        }
    }
}

fn usage(message: impl Into<String>) -> CliError {
    CliError::Usage(message.into())
}

fn run(args: &[OsString]) -> Result<(), CliError> {
    let Some(command) = args.first() else {
        return Err(usage("no command given"));
    };
    let rest = &args[1..];
    match command.to_str() {
        Some("analyze") => match AnalyzeArgs::parse(rest)? {
            Some(analyze_args) => analyze(&analyze_args),
            None => {
                print!("{ANALYZE_USAGE}");
                Ok(())
            }
        },
        Some("help" | "--help" | "-h") => {
            match rest.first().and_then(|c| c.to_str()) {
                Some("analyze") => print!("{ANALYZE_USAGE}"),
                _ => print!("{USAGE}"),
            }
            Ok(())
        }
        Some("presets") => presets(rest),
        Some("report") => report(rest),
        Some("render") => render(rest),
        Some("bake") => bake(rest),
        // Later subcommands (bake, render) go here.
        Some(other) => Err(usage(format!("unknown command `{other}`"))),
        None => Err(usage(format!(
            "unknown command {:?}",
            command.to_string_lossy()
        ))),
    }
}

/// `xtoon presets <DIR> [--sheets <DIR>]`.
fn presets(args: &[OsString]) -> Result<(), CliError> {
    let mut dir = None;
    let mut sheets = None;
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        match arg.to_str() {
            Some("--sheets") => {
                let value = it
                    .next()
                    .ok_or_else(|| usage("--sheets needs a directory"))?;
                set_once(&mut sheets, PathBuf::from(value), "--sheets")?;
            }
            Some(flag) if flag.starts_with('-') => {
                return Err(usage(format!("unknown option `{flag}` for presets")));
            }
            _ => set_once(&mut dir, PathBuf::from(arg), "<DIR>")?,
        }
    }
    let dir = dir.ok_or_else(|| usage("presets needs an output directory"))?;
    let written =
        bevy_xtoon::volume::write_presets(&dir).map_err(|e| CliError::Other(e.to_string()))?;
    eprintln!(
        "xtoon: wrote {} preset volumes to {}",
        written.len(),
        dir.display()
    );
    if let Some(sheets) = sheets {
        let written = bevy_xtoon::volume::write_preset_sheets(&sheets)
            .map_err(|e| CliError::Other(e.to_string()))?;
        eprintln!(
            "xtoon: wrote {} contact sheets to {}",
            written.len(),
            sheets.display()
        );
    }
    Ok(())
}

/// `xtoon render <MESH> --style <STYLE> --out <PNG> [--size WxH] [--volume <FILE>]`.
fn render(args: &[OsString]) -> Result<(), CliError> {
    use bevy_xtoon::showcase::{StyleName, parse_size, render_mesh_file};
    let (mut mesh, mut style, mut out, mut size, mut volume) = (None, None, None, None, None);
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| usage(format!("{name} needs a value")))
        };
        match arg.to_str() {
            Some("--style") => {
                let name = value("--style")?;
                let parsed: StyleName = name.to_string_lossy().parse().map_err(usage)?;
                set_once(&mut style, parsed, "--style")?;
            }
            Some("--out" | "-o") => set_once(&mut out, PathBuf::from(value("--out")?), "--out")?,
            Some("--size") => {
                let parsed = parse_size(&value("--size")?.to_string_lossy()).map_err(usage)?;
                set_once(&mut size, parsed, "--size")?;
            }
            Some("--volume") => {
                set_once(&mut volume, PathBuf::from(value("--volume")?), "--volume")?
            }
            Some(flag) if flag.starts_with('-') => {
                return Err(usage(format!("unknown option `{flag}` for render")));
            }
            _ => set_once(&mut mesh, PathBuf::from(arg), "<MESH>")?,
        }
    }
    let mesh = mesh.ok_or_else(|| usage("render needs a mesh file"))?;
    let style = style.ok_or_else(|| usage("render needs --style"))?;
    let out = out.ok_or_else(|| usage("render needs --out <PNG>"))?;
    let size = size.unwrap_or(bevy::math::UVec2::new(800, 800));
    render_mesh_file(&mesh, style, &out, size, volume.as_deref()).map_err(CliError::Other)?;
    eprintln!("xtoon: wrote {}", out.display());
    Ok(())
}

/// `xtoon bake <IN.glb|IN.gltf> <OUT.glb>`.
fn bake(args: &[OsString]) -> Result<(), CliError> {
    let [input, output] = args else {
        return Err(usage("bake needs an input glTF/GLB and an output GLB"));
    };
    let report = bevy_xtoon::bake::bake_gltf(Path::new(input), Path::new(output))
        .map_err(|e| CliError::Other(e.to_string()))?;
    eprintln!("xtoon: {report}");
    Ok(())
}

/// `xtoon report <NAME> [--out-dir <DIR>]`.
fn report(args: &[OsString]) -> Result<(), CliError> {
    let mut name = None;
    let mut out_dir = None;
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        match arg.to_str() {
            Some("--out-dir") => {
                let value = it
                    .next()
                    .ok_or_else(|| usage("--out-dir needs a directory"))?;
                set_once(&mut out_dir, PathBuf::from(value), "--out-dir")?;
            }
            Some(n @ ("curvature" | "saliency" | "styles")) => {
                set_once(&mut name, n.to_string(), "<NAME>")?
            }
            _ => {
                return Err(usage(format!(
                    "unknown report {:?} (expected curvature, saliency or styles)",
                    arg.to_string_lossy()
                )));
            }
        }
    }
    let out_dir = out_dir.unwrap_or_else(|| PathBuf::from("docs"));
    let name = name.ok_or_else(|| usage("report needs a name: curvature, saliency or styles"))?;
    let markdown = match name.as_str() {
        "curvature" => bevy_xtoon::report::curvature::write_curvature_report(&out_dir),
        "styles" => {
            let meshes = std::env::var_os("XTOON_MESHES").map(PathBuf::from);
            bevy_xtoon::report::styles::write_style_pictures(&out_dir, meshes.as_deref())
        }
        _ => bevy_xtoon::report::saliency::write_saliency_report(&out_dir),
    }
    .map_err(|e| CliError::Other(format!("report {name}: {e}")))?;
    println!("{markdown}");
    Ok(())
}

/// What `xtoon analyze` computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Attributes {
    curvature: bool,
    saliency: bool,
}

impl Attributes {
    fn parse(list: &str) -> Result<Self, CliError> {
        let mut attributes = Attributes::default();
        for item in list.split(',').map(str::trim) {
            match item {
                "curvature" => attributes.curvature = true,
                "saliency" => attributes.saliency = true,
                other => {
                    return Err(usage(format!(
                        "unknown attribute `{other}` in --attributes (expected curvature or curvature,saliency)"
                    )));
                }
            }
        }
        Ok(attributes)
    }
}

/// Parsed `xtoon analyze` arguments.
#[derive(Debug, Clone)]
struct AnalyzeArgs {
    mesh: PathBuf,
    out: PathBuf,
    attributes: Attributes,
    method: CurvatureMethod,
    saliency_mode: SaliencyMode,
    timings: bool,
}

impl AnalyzeArgs {
    /// `Ok(None)` when help was asked for.
    fn parse(args: &[OsString]) -> Result<Option<Self>, CliError> {
        let mut mesh: Option<PathBuf> = None;
        let mut out: Option<PathBuf> = None;
        let mut attributes: Option<Attributes> = None;
        let mut method: Option<CurvatureMethod> = None;
        let mut saliency_mode: Option<SaliencyMode> = None;
        let mut timings = false;
        let mut options_done = false;

        let mut iter = args.iter();
        while let Some(arg) = iter.next() {
            let text = arg.to_string_lossy();
            if options_done || !text.starts_with('-') || text == "-" {
                if mesh.is_some() {
                    return Err(usage(format!("unexpected extra argument `{text}`")));
                }
                mesh = Some(PathBuf::from(arg));
                continue;
            }
            // Both `--name value` and `--name=value`.
            let (name, inline_value) = match text.split_once('=') {
                Some((name, value)) if name.starts_with("--") => (name.to_string(), Some(value)),
                _ => (text.to_string(), None),
            };
            let mut value = |what: &str| -> Result<OsString, CliError> {
                match inline_value {
                    Some(v) => Ok(OsString::from(v)),
                    None => iter
                        .next()
                        .cloned()
                        .ok_or_else(|| usage(format!("{name} needs a value ({what})"))),
                }
            };
            match name.as_str() {
                "--" => options_done = true,
                "-h" | "--help" => return Ok(None),
                "--out" | "-o" => set_once(&mut out, PathBuf::from(value("a CSV path")?), &name)?,
                "--attributes" => {
                    let list = value("curvature or curvature,saliency")?;
                    set_once(
                        &mut attributes,
                        Attributes::parse(&list.to_string_lossy())?,
                        &name,
                    )?
                }
                "--method" => {
                    let requested = value("an estimator name")?;
                    let parsed = requested
                        .to_string_lossy()
                        .parse::<CurvatureMethod>()
                        .map_err(|e| usage(format!("--method: {e}")))?;
                    set_once(&mut method, parsed, &name)?
                }
                "--saliency-mode" => {
                    let mode = match value("exact, fast or auto")?.to_str() {
                        Some("exact") => SaliencyMode::Exact,
                        Some("fast") => SaliencyMode::FAST,
                        Some("auto") => SaliencyMode::AUTO,
                        _ => return Err(usage("--saliency-mode must be exact, fast or auto")),
                    };
                    set_once(&mut saliency_mode, mode, &name)?
                }
                "--timings" => {
                    if inline_value.is_some() {
                        return Err(usage("--timings takes no value"));
                    }
                    if timings {
                        return Err(usage("--timings given twice"));
                    }
                    timings = true;
                }
                _ => return Err(usage(format!("unknown option `{name}` for analyze"))),
            }
        }

        let mesh = mesh.ok_or_else(|| usage("analyze needs a mesh file"))?;
        let out = out.ok_or_else(|| usage("analyze needs --out <CSV>"))?;
        Ok(Some(AnalyzeArgs {
            mesh,
            out,
            attributes: attributes.unwrap_or(Attributes {
                curvature: true,
                saliency: false,
            }),
            method: method.unwrap_or_default(),
            saliency_mode: saliency_mode.unwrap_or(SaliencyMode::Exact),
            timings,
        }))
    }
}

fn set_once<T>(slot: &mut Option<T>, value: T, name: &str) -> Result<(), CliError> {
    if slot.is_some() {
        return Err(usage(format!("{name} given twice")));
    }
    *slot = Some(value);
    Ok(())
}

/// Seconds spent in each stage of `analyze`.
#[derive(Debug, Default)]
struct Timings {
    load: f64,
    weld: f64,
    curvature: f64,
    saliency: Option<f64>,
}

fn analyze(args: &AnalyzeArgs) -> Result<(), CliError> {
    let mut timings = Timings::default();

    let start = Instant::now();
    let loaded = load_mesh(&args.mesh)?;
    timings.load = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let surface = SurfaceMesh::new(&loaded.positions, &loaded.indices).map_err(|source| {
        CliError::Geometry {
            path: args.mesh.clone(),
            source,
        }
    })?;
    timings.weld = start.elapsed().as_secs_f64();

    // Saliency needs the mean curvature, so curvature is computed either way.
    let start = Instant::now();
    let curvature = surface.curvature(args.method);
    timings.curvature = start.elapsed().as_secs_f64();

    let mut columns: Vec<(&str, Vec<f32>)> = Vec::new();
    if args.attributes.curvature {
        columns.push(("k1", surface.scatter(&curvature.k1)));
        columns.push(("k2", surface.scatter(&curvature.k2)));
        columns.push(("mean", surface.scatter(&curvature.mean)));
        columns.push(("gauss", surface.scatter(&curvature.gauss)));
    }

    // ---- saliency (bevy_xtoon::geometry::mesh_saliency) ------------------------------
    if args.attributes.saliency {
        let options = SaliencyOptions {
            mode: args.saliency_mode,
            ..SaliencyOptions::default()
        };
        let start = Instant::now();
        let saliency = mesh_saliency(&surface, &curvature.mean, &options).map_err(|source| {
            CliError::Saliency {
                path: args.mesh.clone(),
                source,
            }
        })?;
        timings.saliency = Some(start.elapsed().as_secs_f64());
        columns.push(("saliency", surface.scatter(&saliency)));
    }
    // -----------------------------------------------------------------------------------

    write_csv(&args.out, &columns, loaded.vertex_count()).map_err(|source| CliError::Write {
        path: args.out.clone(),
        source,
    })?;

    eprintln!(
        "xtoon: {}: {} vertices ({} after welding), {} triangles ({} degenerate skipped), {} curvature -> {}",
        args.mesh.display(),
        loaded.vertex_count(),
        surface.vertex_count(),
        loaded.triangle_count(),
        surface.dropped_face_count(),
        args.method.name(),
        args.out.display(),
    );
    if args.timings {
        println!(
            "{}",
            timings_json(loaded.vertex_count(), loaded.triangle_count(), &timings)
        );
    }
    Ok(())
}

/// Writes the header and one row per file vertex. `{}` prints the shortest decimal that
/// reads back as the same `f32`.
fn write_csv(path: &Path, columns: &[(&str, Vec<f32>)], rows: usize) -> std::io::Result<()> {
    let mut out = BufWriter::new(File::create(path)?);
    let header: Vec<&str> = columns.iter().map(|(name, _)| *name).collect();
    writeln!(out, "{}", header.join(","))?;
    let mut line = String::new();
    for row in 0..rows {
        line.clear();
        for (i, (_, values)) in columns.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            // Infallible: writing to a String.
            let _ = write!(line, "{}", values[row]);
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    out.flush()
}

fn timings_json(vertices: usize, faces: usize, t: &Timings) -> String {
    let mut seconds = format!(
        "\"load\":{},\"weld\":{},\"curvature\":{}",
        t.load, t.weld, t.curvature
    );
    if let Some(saliency) = t.saliency {
        let _ = write!(seconds, ",\"saliency\":{saliency}");
    }
    format!("{{\"vertices\":{vertices},\"faces\":{faces},\"seconds\":{{{seconds}}}}}")
}
