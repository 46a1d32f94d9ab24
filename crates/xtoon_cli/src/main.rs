//! `xtoon`: command-line tools of bevy_xtoon.
//!
//! ```text
//! xtoon analyze <MESH> --out <CSV> [--attributes curvature|curvature,saliency]
//!               [--method <name>] [--saliency-mode exact|fast|auto]
//!               [--saliency-normalization raw|shading] [--timings]
//! xtoon help
//! ```
//!
//! Every failure is one line on stderr naming the file or argument at fault,
//! with exit status 1 (2 for usage errors); nothing panics on bad input.

use std::ffi::{OsStr, OsString};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use bevy::math::{UVec2, Vec3};
use bevy_xtoon::style::StyleRegistry;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::error::{ContextKind, ContextValue, ErrorKind};
use clap::{ArgAction, Args, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use xtoon_dev::showcase::parse_size;
use xtoon_geometry::io::{MeshLoadError, load_mesh};
use xtoon_geometry::{
    CurvatureMethod, GeometryError, GeometryNeeds, Quantity, SaliencyError, SaliencyMode,
    SaliencyNormalization, SaliencyOptions, SurfaceMesh, WeldOptions, mesh_saliency,
};

// Usage lines are written out rather than generated: the mandatory arguments are optional
// to clap (so that their absence gets the messages below), and scripts grep these lines.
const ANALYZE_USAGE: &str = "xtoon analyze <MESH> --out <CSV> [OPTIONS]";
const PRESETS_USAGE: &str = "xtoon presets <DIR> [--sheets <DIR>]";
const REPORT_USAGE: &str = "xtoon report <curvature|saliency|styles> [--out-dir <DIR>]";
const RENDER_USAGE: &str = concat!(
    "xtoon render <MESH> --style <STYLE> --out <PNG> [--size WxH] [--volume <FILE>]",
    " [--animation <NAME> [--time <SECONDS>]]"
);
const BAKE_USAGE: &str =
    "xtoon bake <IN.glb|IN.gltf> <OUT.glb>\n       xtoon bake --out-dir <DIR> <IN>...";

/// The root help's usage: every command's line, aligned under `Usage: `.
fn root_usage() -> String {
    [
        ANALYZE_USAGE,
        PRESETS_USAGE,
        REPORT_USAGE,
        RENDER_USAGE,
        BAKE_USAGE,
        "xtoon help [COMMAND]",
    ]
    .join("\n       ")
}

#[derive(Debug, Parser)]
#[command(
    name = "xtoon",
    bin_name = "xtoon",
    version,
    about = "xtoon: tools of bevy_xtoon (extended cartoon rendering with 3D toon textures)",
    override_usage = root_usage()
)]
struct Cli {
    // Optional so that a bare `xtoon` is a one-line usage error, not the help on stderr.
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Per-vertex curvature (and saliency) of a mesh file, as CSV
    ///
    /// One CSV row per vertex, in the file's order.
    #[command(override_usage = ANALYZE_USAGE)]
    Analyze(AnalyzeArgs),
    /// Write the preset tone volumes as PNG files (the layout the loader reads)
    ///
    /// With --sheets, also a contact sheet of each preset's slices.
    #[command(override_usage = PRESETS_USAGE)]
    Presets(PresetsArgs),
    /// Regenerate the accuracy/speed figures and charts
    ///
    /// Writes them under --out-dir and prints their Markdown to stdout.
    #[command(override_usage = REPORT_USAGE)]
    Report(ReportArgs),
    /// Render a mesh file or glTF scene headless (Vulkan; lavapipe works) in one style
    ///
    /// A .gltf/.glb file is rendered as its scene, with its materials, textures and node
    /// transforms. The picture is taken once everything has loaded and the meshes' analysis
    /// has finished.
    #[command(override_usage = RENDER_USAGE)]
    Render(RenderArgs),
    /// Write _CURVATURE and _SALIENCY vertex attributes into a GLB
    ///
    /// Apps using xtoon_gltf_plugin() then load them instead of analysing on load.
    #[command(override_usage = BAKE_USAGE)]
    Bake(BakeArgs),
}

// The argument structs carry no doc comments: on an `Args` struct they would replace the
// command's about text written on its `Command` variant.

#[derive(Debug, Args)]
struct AnalyzeArgs {
    /// The mesh file: .obj, .ply (ascii/binary), .stl (ascii/binary), .gltf or .glb
    ///
    /// Rows follow the file's vertices: OBJ `v` records, PLY vertex elements, STL facet
    /// corners (3 per facet), glTF primitive vertices in scene order.
    #[arg(value_name = "MESH", verbatim_doc_comment)]
    mesh: Option<PathBuf>,
    /// Where to write the CSV (required)
    #[arg(short, long, value_name = "CSV")]
    out: Option<PathBuf>,
    /// What to compute, comma-separated (curvature,saliency for both): curvature gives the
    /// k1, k2, mean and gauss columns, saliency a saliency column in [0, 1]
    // `Set`, not the `Append` a `Vec` gets by default, so that a second one is an error.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        action = ArgAction::Set,
        default_value = "curvature",
        value_parser = QuantityName
    )]
    attributes: Vec<Quantity>,
    /// Curvature estimator (smoothed is an alias of default)
    #[arg(long, value_name = "NAME", default_value = "default", value_parser = method_parser())]
    method: CurvatureMethod,
    /// How saliency is computed, from the mean curvature of --method
    #[arg(long, value_name = "MODE", value_enum, default_value_t = SaliencyModeArg::Exact)]
    saliency_mode: SaliencyModeArg,
    /// How the saliency column is scaled to [0, 1]: raw (Lee et al. 2005, min-max) or
    /// shading (outlier-robust, what the styles and `xtoon bake` use)
    #[arg(long, value_name = "NAME", value_enum, default_value_t = SaliencyNormalizationArg::Raw)]
    saliency_normalization: SaliencyNormalizationArg,
    /// Print one JSON line of counts and timings to stdout:
    /// {"vertices":N,"faces":M,"seconds":{"load":..,"weld":..,"curvature":..[,"saliency":..]}}
    #[arg(long, verbatim_doc_comment)]
    timings: bool,
}

/// Parses one `--attributes` item, a quantity's name ([`Quantity::ALL`]), after trimming
/// it, as `curvature, saliency` (one shell word with a space) has always been accepted.
#[derive(Debug, Clone, Copy)]
struct QuantityName;

impl TypedValueParser for QuantityName {
    type Value = Quantity;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<Quantity, clap::Error> {
        let value = value.to_str().map_or(value, |text| OsStr::new(text.trim()));
        let name = PossibleValuesParser::new(Quantity::ALL.map(|q| q.info().name))
            .parse_ref(cmd, arg, value)?;
        // The parser accepted only the table's names.
        Quantity::from_name(&name).ok_or_else(|| clap::Error::new(ErrorKind::InvalidValue))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            Quantity::ALL
                .into_iter()
                .map(|q| PossibleValue::new(q.info().name)),
        ))
    }
}

/// `--method` names from [`CurvatureMethod::name`], parsed by its `FromStr` (which also
/// takes `smoothed`, the default's own name).
fn method_parser() -> impl TypedValueParser<Value = CurvatureMethod> {
    let values = CurvatureMethod::ALL.map(|method| {
        let value = PossibleValue::new(method.name());
        if method == CurvatureMethod::Smoothed {
            value.alias("smoothed")
        } else {
            value
        }
    });
    PossibleValuesParser::new(values).try_map(|name| name.parse::<CurvatureMethod>())
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SaliencyModeArg {
    /// The definition: cost grows quadratically under refinement
    Exact,
    /// Clustered on a lattice: cost per vertex bounded whatever the density
    Fast,
    /// Whichever of exact and fast is cheaper for the mesh
    Auto,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum SaliencyNormalizationArg {
    /// Lee et al.'s definition: min-max, a few extreme vertices can set the scale
    Raw,
    /// Outlier curvature clamped, divided by the 99th percentile: what the styles shade with
    Shading,
}

impl From<SaliencyNormalizationArg> for SaliencyNormalization {
    fn from(normalization: SaliencyNormalizationArg) -> Self {
        match normalization {
            SaliencyNormalizationArg::Raw => SaliencyNormalization::Raw,
            SaliencyNormalizationArg::Shading => SaliencyNormalization::Shading,
        }
    }
}

impl From<SaliencyModeArg> for SaliencyMode {
    fn from(mode: SaliencyModeArg) -> Self {
        match mode {
            SaliencyModeArg::Exact => SaliencyMode::Exact,
            SaliencyModeArg::Fast => SaliencyMode::FAST,
            SaliencyModeArg::Auto => SaliencyMode::AUTO,
        }
    }
}

#[derive(Debug, Args)]
struct PresetsArgs {
    /// Where to write the preset volumes
    #[arg(value_name = "DIR")]
    dir: Option<PathBuf>,
    /// Also write a contact sheet of each preset's slices here
    #[arg(long, value_name = "DIR")]
    sheets: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct ReportArgs {
    /// Which report
    #[arg(value_name = "NAME", value_enum)]
    name: Option<ReportName>,
    /// Where the figures, charts and Markdown go
    #[arg(long, value_name = "DIR", default_value = "docs")]
    out_dir: PathBuf,
    /// figures only: long side of each picture in pixels (default 1024; CI uses 320)
    #[arg(long, value_name = "PX")]
    size: Option<u32>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ReportName {
    /// Accuracy and speed of the curvature estimators
    Curvature,
    /// Saliency accuracy and speed; reads real meshes from $XTOON_MESHES when set
    Saliency,
    /// Every style rendered on shared meshes from $XTOON_MESHES (needs Vulkan)
    Styles,
    /// The paper's figures side by side and a manga panel, measured; needs $XTOON_MESHES
    /// ($XTOON_GLTF for the panel's fox) and Vulkan
    Figures,
}

impl ReportName {
    fn name(self) -> &'static str {
        match self {
            ReportName::Curvature => "curvature",
            ReportName::Saliency => "saliency",
            ReportName::Styles => "styles",
            ReportName::Figures => "figures",
        }
    }
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// The mesh file (as for analyze); a .gltf or .glb file is rendered as its scene
    #[arg(value_name = "MESH")]
    mesh: Option<PathBuf>,
    /// The style preset (required)
    // The names come from the registry, so a new style is listed without editing this.
    #[arg(
        long,
        value_name = "STYLE",
        value_parser = PossibleValuesParser::new(StyleRegistry::builtin().preset_names())
    )]
    style: Option<String>,
    /// Where to write the PNG (required)
    #[arg(short, long, value_name = "PNG")]
    out: Option<PathBuf>,
    /// Picture size in pixels, 16 to 8192 a side
    #[arg(long, value_name = "WxH", default_value = "800x800", value_parser = parse_size)]
    size: UVec2,
    /// Replaces the style's preset tone volume (.tone or PNG)
    #[arg(long, value_name = "FILE")]
    volume: Option<PathBuf>,
    /// Camera position, looking at the mesh's centre; the mesh is centred and scaled to a
    /// bounding-box diagonal of 2, y up [default: 0,0.35,3.1]
    // Optional rather than a clap default, so that the default is `RENDER_EYE` itself.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_eye)]
    eye: Option<Vec3>,
    /// Pose a glTF scene by its animation of this name (the scene keeps its file pose
    /// without it)
    #[arg(long, value_name = "NAME")]
    animation: Option<String>,
    /// The time into the --animation at which it is posed, in seconds (wrapped into the
    /// looping clip) [default: 0]
    #[arg(long, value_name = "SECONDS", value_parser = parse_time)]
    time: Option<f32>,
    /// Ink lines (silhouettes, creases, boundaries); `--lines=curvature` weights their width
    /// by curvature [default: plain lines, but none for the debug-* and out-focus styles]
    #[arg(
        long,
        value_name = "WEIGHT",
        num_args = 0..=1,
        require_equals = true,
        default_missing_value = "plain",
        overrides_with = "no_lines"
    )]
    lines: Option<LineWeight>,
    /// No ink lines
    #[arg(long, overrides_with = "lines")]
    no_lines: bool,
}

/// How `xtoon render --lines` sets the line width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LineWeight {
    /// One width everywhere (`InkLines::default()`).
    Plain,
    /// Thicker where the surface bends (`InkLines::curvature_weighted()`).
    Curvature,
}

/// A finite, non-negative number of seconds.
fn parse_time(text: &str) -> Result<f32, String> {
    text.trim()
        .parse::<f32>()
        .ok()
        .filter(|t| t.is_finite() && *t >= 0.0)
        .ok_or_else(|| format!("--time expects a number of seconds, 0 or more, got {text:?}"))
}

/// `X,Y,Z`: three finite numbers, not all zero (the camera must not sit at the centre).
fn parse_eye(text: &str) -> Result<Vec3, String> {
    let numbers: Vec<f32> = text
        .split(',')
        .map(|n| n.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("--eye expects X,Y,Z (three numbers), got {text:?}"))?;
    match numbers[..] {
        [x, y, z] if [x, y, z].iter().all(|v| v.is_finite()) && (x, y, z) != (0.0, 0.0, 0.0) => {
            Ok(Vec3::new(x, y, z))
        }
        _ => Err(format!(
            "--eye expects X,Y,Z (three finite numbers, not all zero), got {text:?}"
        )),
    }
}

#[derive(Debug, Args)]
struct BakeArgs {
    /// IN.glb|IN.gltf and OUT.glb; with --out-dir, every file is an input
    #[arg(value_name = "FILES")]
    files: Vec<PathBuf>,
    /// Bake every input into DIR, as its own name with .glb, in parallel, going on past
    /// failures
    #[arg(long, value_name = "DIR")]
    out_dir: Option<PathBuf>,
}

fn main() -> ExitCode {
    match run(std::env::args_os().collect()) {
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

/// `args` includes the program name.
fn run(args: Vec<OsString>) -> Result<(), CliError> {
    let command = Cli::command();
    let parsed = command
        .clone()
        .try_get_matches_from(&args)
        .and_then(|matches| Cli::from_arg_matches(&matches));
    let cli = match parsed {
        Ok(cli) => cli,
        // Help and version go to stdout with status 0.
        Err(error) if !error.use_stderr() => {
            // Nothing better to do when stdout is gone.
            let _ = error.print();
            return Ok(());
        }
        Err(error) => {
            let subcommand = args
                .get(1)
                .and_then(|name| name.to_str())
                .filter(|name| command.find_subcommand(name).is_some());
            return Err(usage(usage_message(&error, &args, subcommand)));
        }
    };
    match cli.command {
        None => Err(usage("no command given")),
        Some(Command::Analyze(args)) => analyze(&Analysis::new(args)?),
        Some(Command::Presets(args)) => presets(args),
        Some(Command::Report(args)) => report(args),
        Some(Command::Render(args)) => render(args),
        Some(Command::Bake(args)) => bake(args),
    }
}

/// One line for a clap error (whose own rendering spans several lines with the usage),
/// from the error's context. `args` are those parsed, `subcommand` the command among them,
/// if known.
fn usage_message(error: &clap::Error, args: &[OsString], subcommand: Option<&str>) -> String {
    let strings = |kind| match error.get(kind) {
        Some(ContextValue::String(text)) => vec![text.clone()],
        Some(ContextValue::Strings(texts)) => texts.clone(),
        Some(ContextValue::StyledStr(text)) => vec![text.to_string()],
        Some(ContextValue::StyledStrs(texts)) => texts.iter().map(ToString::to_string).collect(),
        _ => Vec::new(),
    };
    let string = |kind| strings(kind).into_iter().next().unwrap_or_default();
    // `--out <CSV>` or `--out=x`: the option itself.
    let arg = string(ContextKind::InvalidArg);
    let name = arg.split([' ', '=']).next().unwrap_or_default();
    // Optional positionals show as `[NAME]`; the usage lines write `<NAME>`.
    let name = match name.strip_prefix('[').and_then(|n| n.strip_suffix(']')) {
        Some(inner) => format!("<{inner}>"),
        None => name.to_string(),
    };
    // After `--` even `--out` is a (surplus) positional.
    let is_option = arg.starts_with('-')
        && arg != "-"
        && !args
            .iter()
            .skip_while(|a| a.to_str() != Some("--"))
            .skip(1)
            .any(|a| a.to_str() == Some(arg.as_str()));
    let value = string(ContextKind::InvalidValue);
    let hint = strings(ContextKind::SuggestedArg)
        .into_iter()
        .chain(strings(ContextKind::SuggestedSubcommand))
        .next()
        .map(|suggestion| format!("; did you mean `{suggestion}`?"))
        .unwrap_or_default();
    match error.kind() {
        ErrorKind::InvalidSubcommand => format!(
            "unknown command `{}`{hint}",
            string(ContextKind::InvalidSubcommand)
        ),
        ErrorKind::UnknownArgument if is_option => match subcommand {
            Some(command) => format!("unknown option `{name}` for {command}{hint}"),
            None => format!("unknown option `{name}`{hint}"),
        },
        ErrorKind::UnknownArgument => format!("unexpected extra argument `{arg}`"),
        ErrorKind::InvalidValue if value.is_empty() => format!("{name} needs a value"),
        ErrorKind::InvalidValue => {
            let valid = strings(ContextKind::ValidValue);
            if valid.is_empty() {
                format!("invalid value `{value}` for {name}")
            } else {
                format!(
                    "invalid value `{value}` for {name} (expected one of: {})",
                    valid.join(", ")
                )
            }
        }
        // A value parser's own message (`--size`), which names the value.
        ErrorKind::ValueValidation => match std::error::Error::source(error) {
            Some(source) => source.to_string(),
            None => format!("invalid value `{value}` for {name}"),
        },
        ErrorKind::ArgumentConflict if strings(ContextKind::PriorArg) == [arg.clone()] => {
            format!("{name} given twice")
        }
        ErrorKind::TooManyValues => format!("{name} takes no value"),
        // Anything else: clap's own first line, without its `error: `.
        _ => {
            let rendered = error.render().to_string();
            let first = rendered.lines().next().unwrap_or_default();
            first.strip_prefix("error: ").unwrap_or(first).to_string()
        }
    }
}

/// `xtoon presets <DIR> [--sheets <DIR>]`.
fn presets(args: PresetsArgs) -> Result<(), CliError> {
    let dir = args
        .dir
        .ok_or_else(|| usage("presets needs an output directory"))?;
    let written =
        bevy_xtoon::volume::write_presets(&dir).map_err(|e| CliError::Other(e.to_string()))?;
    eprintln!(
        "xtoon: wrote {} preset volumes to {}",
        written.len(),
        dir.display()
    );
    if let Some(sheets) = args.sheets {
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

/// `xtoon render <MESH> --style <STYLE> --out <PNG> [--size WxH] [--volume <FILE>]
/// [--animation <NAME> [--time <SECONDS>]] [--lines[=plain|curvature] | --no-lines]`.
fn render(args: RenderArgs) -> Result<(), CliError> {
    use bevy_xtoon::ink::InkLines;
    use xtoon_cli::render::{RENDER_EYE, render_mesh_file, render_scene_file};
    use xtoon_dev::scene::{SceneAnimation, SceneClip, is_gltf};
    use xtoon_dev::showcase::{inked_by_default, style_preset};
    let mesh = args.mesh.ok_or_else(|| usage("render needs a mesh file"))?;
    let style = args.style.ok_or_else(|| usage("render needs --style"))?;
    let out = args.out.ok_or_else(|| usage("render needs --out <PNG>"))?;
    // Cannot fail for a name clap accepted (both come from the same registry).
    let style = style_preset(&style).map_err(usage)?;
    let animation = match (args.animation, args.time) {
        (Some(name), time) => Some(SceneAnimation {
            clip: SceneClip::Named(name),
            hold_at: Some(time.unwrap_or(0.0)),
        }),
        (None, Some(_)) => return Err(usage("--time needs --animation")),
        (None, None) => None,
    };
    let scene = is_gltf(&mesh);
    if animation.is_some() && !scene {
        return Err(usage("--animation needs a glTF scene (.gltf or .glb)"));
    }
    let eye = args.eye.unwrap_or(RENDER_EYE);
    let volume = args.volume.as_deref();
    let lines = match (args.lines, args.no_lines) {
        (Some(LineWeight::Plain), _) => Some(InkLines::default()),
        (Some(LineWeight::Curvature), _) => Some(InkLines::curvature_weighted()),
        (None, true) => None,
        (None, false) => inked_by_default(style.name()).then(InkLines::default),
    };
    let rendered = if scene {
        render_scene_file(
            &mesh, &style, &out, args.size, volume, eye, animation, lines,
        )
    } else {
        render_mesh_file(&mesh, &style, &out, args.size, volume, eye, lines)
    };
    rendered.map_err(CliError::Other)?;
    eprintln!("xtoon: wrote {}", out.display());
    Ok(())
}

/// `xtoon bake <IN.glb|IN.gltf> <OUT.glb>`.
fn bake(args: BakeArgs) -> Result<(), CliError> {
    let Some(out_dir) = args.out_dir else {
        let [input, output] = &args.files[..] else {
            return Err(usage("bake needs an input glTF/GLB and an output GLB"));
        };
        let report = xtoon_cli::bake::bake_gltf(input, output)
            .map_err(|e| CliError::Other(e.to_string()))?;
        eprintln!("xtoon: {report}");
        return Ok(());
    };
    bake_into(&args.files, &out_dir)
}

/// `xtoon bake --out-dir <DIR> <IN>...`: one line per file, a progress bar on a terminal,
/// exit status 1 when any file failed.
fn bake_into(inputs: &[PathBuf], out_dir: &Path) -> Result<(), CliError> {
    use xtoon_cli::bake::{BakeOptions, bake_many, baked_path};
    if inputs.is_empty() {
        return Err(usage("bake --out-dir needs at least one input glTF/GLB"));
    }
    let mut seen = std::collections::HashMap::new();
    for input in inputs {
        if let Some(other) = seen.insert(baked_path(input, out_dir), input) {
            return Err(usage(format!(
                "{} and {} would both be baked to {}",
                other.display(),
                input.display(),
                baked_path(input, out_dir).display()
            )));
        }
    }
    // Hidden, and so free, when stderr is not a terminal.
    let progress = indicatif::ProgressBar::new(inputs.len() as u64);
    let line = |text: String| progress.suspend(|| eprintln!("xtoon: {text}"));
    let results = bake_many(inputs, out_dir, &BakeOptions::default(), |input, result| {
        match result {
            Ok(report) => line(format!(
                "{} -> {}: {report}",
                input.display(),
                baked_path(input, out_dir).display()
            )),
            Err(error) => {
                let message = error.to_string();
                let named = input.to_str().is_some_and(|name| message.contains(name));
                line(if named {
                    message
                } else {
                    format!("{}: {message}", input.display())
                });
            }
        }
        progress.inc(1);
    });
    progress.finish_and_clear();
    let failed = results.iter().filter(|r| r.is_err()).count();
    if failed > 0 {
        return Err(CliError::Other(format!(
            "{failed} of {} files could not be baked",
            inputs.len()
        )));
    }
    Ok(())
}

/// `xtoon report <NAME> [--out-dir <DIR>]`.
fn report(args: ReportArgs) -> Result<(), CliError> {
    let name = args
        .name
        .ok_or_else(|| usage("report needs a name: curvature, saliency, styles or figures"))?;
    let out_dir = args.out_dir;
    if args.size.is_some() && name != ReportName::Figures {
        return Err(usage("--size is an option of `report figures` only"));
    }
    if name == ReportName::Figures {
        return report_figures(&out_dir, args.size);
    }
    let markdown = match name {
        ReportName::Curvature => xtoon_cli::report::curvature::write_curvature_report(&out_dir),
        ReportName::Styles => {
            let meshes = std::env::var_os("XTOON_MESHES").map(PathBuf::from);
            xtoon_cli::report::styles::write_style_pictures(&out_dir, meshes.as_deref())
        }
        ReportName::Saliency => xtoon_cli::report::saliency::write_saliency_report(&out_dir),
        ReportName::Figures => unreachable!("handled above"),
    }
    .map_err(|e| CliError::Other(format!("report {}: {e}", name.name())))?;
    println!("{markdown}");
    Ok(())
}

/// `xtoon report figures [--out-dir <DIR>] [--size <PX>]`: prints one line per measure and
/// fails when one does not hold.
fn report_figures(out_dir: &Path, size: Option<u32>) -> Result<(), CliError> {
    use xtoon_cli::report::figures::{FULL_SIDE, FigureSources, MIN_SIDE, write_figures};
    let side = size.unwrap_or(FULL_SIDE);
    if side < MIN_SIDE {
        return Err(usage(format!("--size must be at least {MIN_SIDE} pixels")));
    }
    let meshes = std::env::var_os("XTOON_MESHES")
        .map(PathBuf::from)
        .ok_or_else(|| {
            CliError::Other(
                "report figures: set XTOON_MESHES to the shared meshes folder (../shared/meshes)"
                    .to_owned(),
            )
        })?;
    let sources = FigureSources {
        meshes,
        gltf: std::env::var_os("XTOON_GLTF").map(PathBuf::from),
    };
    let report = write_figures(out_dir, &sources, side)
        .map_err(|e| CliError::Other(format!("report figures: {e}")))?;
    for measure in &report.measures {
        println!("{measure}");
    }
    println!(
        "report figures: {} files in {}",
        report.written.len(),
        out_dir.display()
    );
    if !report.passed() {
        let failed = report.measures.iter().filter(|m| !m.passed).count();
        return Err(CliError::Other(format!(
            "report figures: {failed} of {} measures do not hold",
            report.measures.len()
        )));
    }
    Ok(())
}

/// `xtoon analyze` arguments, checked.
#[derive(Debug, Clone)]
struct Analysis {
    mesh: PathBuf,
    out: PathBuf,
    attributes: GeometryNeeds,
    method: CurvatureMethod,
    saliency_mode: SaliencyMode,
    saliency_normalization: SaliencyNormalization,
    timings: bool,
}

impl Analysis {
    fn new(args: AnalyzeArgs) -> Result<Self, CliError> {
        let mesh = args
            .mesh
            .ok_or_else(|| usage("analyze needs a mesh file"))?;
        let out = args.out.ok_or_else(|| usage("analyze needs --out <CSV>"))?;
        Ok(Analysis {
            mesh,
            out,
            attributes: args.attributes.into_iter().collect(),
            method: args.method,
            saliency_mode: args.saliency_mode.into(),
            saliency_normalization: args.saliency_normalization.into(),
            timings: args.timings,
        })
    }
}

/// Hands memory that was freed back to the system. glibc's allocator keeps freed blocks below
/// its mmap threshold (which it raises as large blocks are freed, up to 32 MiB) in its
/// arenas, where the per-chunk buffers of the weld and the estimate would pin tens of MiB
/// while the next stage maps its own arrays. Elsewhere this does nothing.
fn release_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only walks the allocator's own free lists; it is thread-safe.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// Seconds spent in each stage of `analyze`.
#[derive(Debug, Default)]
struct Timings {
    load: f64,
    weld: f64,
    curvature: f64,
    saliency: Option<f64>,
}

fn analyze(args: &Analysis) -> Result<(), CliError> {
    let mut timings = Timings::default();

    let start = Instant::now();
    let loaded = load_mesh(&args.mesh)?;
    timings.load = start.elapsed().as_secs_f64();

    // The weld frees the input's buffers as it goes: only the surface is needed from here
    // on, and the input is not held beside its topology.
    let (vertex_count, triangle_count) = (loaded.vertex_count(), loaded.triangle_count());
    let start = Instant::now();
    let surface =
        SurfaceMesh::from_buffers(loaded.positions, loaded.indices, WeldOptions::default())
            .map_err(|source| CliError::Geometry {
                path: args.mesh.clone(),
                source,
            })?;
    timings.weld = start.elapsed().as_secs_f64();
    release_free_memory();

    // Saliency needs the mean curvature, so curvature is computed either way. The CSV holds
    // no principal directions, so they are not computed.
    let (surface_vertices, dropped_faces) = (surface.vertex_count(), surface.dropped_face_count());
    let wants_saliency = args.attributes.contains(GeometryNeeds::SALIENCY);
    let start = Instant::now();
    let (mut curvature, surface) = if wants_saliency {
        (surface.curvature_values(args.method), Some(surface))
    } else {
        // Nothing else is read from the surface: it is freed as the estimate goes, and the
        // values come per file vertex.
        (surface.into_curvature_values(args.method), None)
    };
    timings.curvature = start.elapsed().as_secs_f64();
    release_free_memory();

    let mut columns: Vec<(&str, Vec<f32>)> = Vec::new();
    for quantity in args.attributes.quantities() {
        match quantity {
            // The raw estimates, in the file's units, not the normalized attribute.
            Quantity::Curvature => {
                columns.push(("k1", std::mem::take(&mut curvature.k1)));
                columns.push(("k2", std::mem::take(&mut curvature.k2)));
                // Saliency, after this arm, still reads the mean.
                let mean = if wants_saliency {
                    curvature.mean.clone()
                } else {
                    std::mem::take(&mut curvature.mean)
                };
                columns.push(("mean", mean));
                columns.push(("gauss", std::mem::take(&mut curvature.gauss)));
            }
            Quantity::Saliency => {
                let Some(surface) = &surface else {
                    unreachable!("the surface is kept when saliency is asked for")
                };
                let options = SaliencyOptions {
                    mode: args.saliency_mode,
                    normalization: args.saliency_normalization,
                    ..SaliencyOptions::default()
                };
                let start = Instant::now();
                let saliency =
                    mesh_saliency(surface, &curvature.mean, &options).map_err(|source| {
                        CliError::Saliency {
                            path: args.mesh.clone(),
                            source,
                        }
                    })?;
                timings.saliency = Some(start.elapsed().as_secs_f64());
                columns.push(("saliency", saliency));
            }
        }
    }

    // Columns per surface vertex are written through the vertex map; those of
    // `into_curvature_values` are per file vertex already.
    let rows = surface.as_ref().map(SurfaceMesh::original_to_surface);
    write_csv(&args.out, &columns, rows, vertex_count).map_err(|source| CliError::Write {
        path: args.out.clone(),
        source,
    })?;

    eprintln!(
        "xtoon: {}: {} vertices ({} after welding), {} triangles ({} degenerate skipped), {} curvature -> {}",
        args.mesh.display(),
        vertex_count,
        surface_vertices,
        triangle_count,
        dropped_faces,
        args.method.name(),
        args.out.display(),
    );
    if args.timings {
        println!("{}", timings_json(vertex_count, triangle_count, &timings));
    }
    Ok(())
}

/// Writes the header and one row per file vertex (`file_vertices` of them). With `rows`, file
/// vertex i's values are at `rows[i]` of `columns` (per surface vertex); without, at i.
/// `{}` prints the shortest decimal that reads back as the same `f32`.
fn write_csv(
    path: &Path,
    columns: &[(&str, Vec<f32>)],
    rows: Option<&[u32]>,
    file_vertices: usize,
) -> std::io::Result<()> {
    let mut out = BufWriter::new(File::create(path)?);
    let header: Vec<&str> = columns.iter().map(|(name, _)| *name).collect();
    writeln!(out, "{}", header.join(","))?;
    let mut line = String::new();
    for vertex in 0..file_vertices {
        let row = rows.map_or(vertex, |rows| rows[vertex] as usize);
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
