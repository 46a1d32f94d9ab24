//! The saliency accuracy/speed report: `xtoon report saliency --out-dir docs`.
//!
//! Runs exact saliency and fast saliency at several `cells_per_sigma` on meshes from 3k to
//! 560k vertices, measures wall time on all cores (best of several runs) and the agreement
//! of fast with exact (Spearman rank correlation, IoU of the 10 % most salient vertices),
//! and writes `saliency_chart.svg` (agreement against time) and `saliency_results.md`.
//!
//! Meshes: analytic ellipsoids at four resolutions always; with `XTOON_MESHES` set, also
//! spot, dancing_girl, nefertiti_lowres and koala, and nefertiti_lowres refined by one and
//! two steps of Loop subdivision (derivatives of the shared mesh, labelled as such).
//!
//! With `XTOON_MESHES` set it also tabulates the saliency distribution of every shared mesh
//! under both normalizations (`saliency_distribution.svg`), and times cold `xtoon analyze`
//! processes against warm calls.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::Vec3;
use plotters::prelude::*;

use bevy_xtoon::geometry::compare::{spearman, top_fraction_iou};
use bevy_xtoon::geometry::shapes::{Surface, Tessellation, tessellate};
use bevy_xtoon::geometry::{
    CurvatureMethod, SaliencyMode, SaliencyNormalization, SaliencyOptions, SurfaceMesh,
    mesh_saliency,
};

/// The fast-mode qualities charted.
pub const CELLS_PER_SIGMA: [f64; 5] = [1.0, 1.5, 2.0, 3.0, 4.0];

/// Byun & Jung 2011, table 5: the saliency time of their largest model. Only this figure is
/// documented here; the rest of the table is not reproduced.
const SEED_PAPER_SECONDS: f64 = 6.6;

/// The vectorised numpy/scipy exact implementation on nefertiti_lowres.
const NUMPY_NEFERTITI_SECONDS: f64 = 10.1;

/// One saliency run on one mesh.
#[derive(Debug, Clone)]
pub struct SaliencySample {
    /// Mesh name.
    pub mesh: String,
    /// Surface vertices.
    pub vertices: usize,
    /// `None` for exact, else fast mode's cells per σ.
    pub cells_per_sigma: Option<f64>,
    /// Best wall time over the runs, all cores, curvature excluded.
    pub seconds: f64,
    /// Spearman rank correlation with exact.
    pub spearman: f64,
    /// Intersection over union of the 10 % most salient vertices with exact's.
    pub top_iou: f64,
    /// [`SaliencySample::spearman`] under [`SaliencyNormalization::Shading`].
    pub spearman_shading: f64,
    /// [`SaliencySample::top_iou`] under [`SaliencyNormalization::Shading`].
    pub top_iou_shading: f64,
}

/// How one mesh's saliency is distributed under one normalization (auto mode).
#[derive(Debug, Clone)]
pub struct SaliencyDistribution {
    /// Mesh file name.
    pub mesh: String,
    /// Surface vertices.
    pub vertices: usize,
    /// The normalization.
    pub normalization: SaliencyNormalization,
    /// The 10th, 50th, 90th and 99th percentiles.
    pub quantiles: [f32; 4],
    /// Share of the vertices above 0.1.
    pub above_tenth: f64,
    /// Top-10 % IoU with the raw normalization (1 for raw itself).
    pub top_iou_with_raw: f64,
}

/// One cold `xtoon analyze` process against the same mode in this warm process.
#[derive(Debug, Clone)]
pub struct ColdSample {
    /// Mesh file name.
    pub mesh: String,
    /// Surface vertices.
    pub vertices: usize,
    /// `exact`, `fast` or `auto`.
    pub mode: &'static str,
    /// Best of 3 in this process, curvature excluded.
    pub warm_seconds: f64,
    /// Median `seconds.saliency` of 3 `xtoon analyze --timings` processes.
    pub cold_seconds: f64,
}

/// A mesh of the report: name, positions, triangle list.
type NamedMesh = (String, Vec<Vec3>, Vec<u32>);

fn report_meshes() -> Result<Vec<NamedMesh>, Box<dyn std::error::Error>> {
    let mut meshes = Vec::new();
    for cells in [24, 75, 150, 300] {
        let s = tessellate(
            Surface::Ellipsoid {
                a: 1.0,
                b: 0.6,
                c: 0.35,
            },
            4 * cells,
            0,
            Tessellation::Regular,
            0,
        );
        let name = format!("ellipsoid {}k", (s.positions.len() + 500) / 1000);
        meshes.push((name, s.positions, s.indices));
    }
    if let Some(dir) = std::env::var_os("XTOON_MESHES").map(PathBuf::from) {
        for name in [
            "spot_triangulated",
            "dancing_girl",
            "nefertiti_lowres",
            "koala",
        ] {
            let m = xtoon_geometry::io::load_mesh(&dir.join(format!("{name}.obj")))?;
            meshes.push((name.to_string(), m.positions, m.indices));
        }
        let m = xtoon_geometry::io::load_mesh(&dir.join("nefertiti_lowres.obj"))?;
        let once = loop_subdivide(&m.positions, &m.indices);
        let twice = loop_subdivide(&once.0, &once.1);
        meshes.push(("nefertiti ×1 Loop (derived)".into(), once.0, once.1));
        meshes.push(("nefertiti ×2 Loop (derived)".into(), twice.0, twice.1));
    }
    Ok(meshes)
}

/// One step of Loop subdivision (Loop 1987): every triangle split in four, new edge points at
/// 3/8 of each end and 1/8 of each opposite vertex, old vertices moved towards their ring
/// with Warren's β. Boundary and non-manifold edges get midpoints and keep their vertices.
pub fn loop_subdivide(positions: &[Vec3], indices: &[u32]) -> (Vec<Vec3>, Vec<u32>) {
    let edge = |a: u32, b: u32| (a.min(b), a.max(b));
    // Opposite vertices of each edge, in first-seen order so the output is deterministic.
    let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
    let mut opposite: Vec<((u32, u32), Vec<u32>)> = Vec::new();
    for t in indices.chunks_exact(3) {
        for c in 0..3 {
            let key = edge(t[c], t[(c + 1) % 3]);
            let slot = *edges.entry(key).or_insert_with(|| {
                opposite.push((key, Vec::new()));
                opposite.len() - 1
            });
            opposite[slot].1.push(t[(c + 2) % 3]);
        }
    }
    let n = positions.len();
    let mut ring_sum = vec![Vec3::ZERO; n];
    let mut valence = vec![0u32; n];
    let mut on_boundary = vec![false; n];
    for ((a, b), opp) in &opposite {
        let (a, b) = (*a as usize, *b as usize);
        ring_sum[a] += positions[b];
        ring_sum[b] += positions[a];
        valence[a] += 1;
        valence[b] += 1;
        if opp.len() != 2 {
            on_boundary[a] = true;
            on_boundary[b] = true;
        }
    }
    let mut out: Vec<Vec3> = (0..n)
        .map(|v| {
            let k = valence[v];
            if k == 0 || on_boundary[v] {
                return positions[v];
            }
            let beta = if k == 3 {
                3.0 / 16.0
            } else {
                3.0 / (8.0 * k as f32)
            };
            positions[v] * (1.0 - k as f32 * beta) + ring_sum[v] * beta
        })
        .collect();
    for ((a, b), opp) in &opposite {
        let (pa, pb) = (positions[*a as usize], positions[*b as usize]);
        out.push(if opp.len() == 2 {
            (pa + pb) * 0.375 + (positions[opp[0] as usize] + positions[opp[1] as usize]) * 0.125
        } else {
            (pa + pb) * 0.5
        });
    }
    let mid = |a: u32, b: u32| (n + edges[&edge(a, b)]) as u32;
    let mut out_indices = Vec::with_capacity(indices.len() * 4);
    for t in indices.chunks_exact(3) {
        let (a, b, c) = (t[0], t[1], t[2]);
        let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
        out_indices.extend_from_slice(&[a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca]);
    }
    (out, out_indices)
}

/// Best wall time of `runs` calls and the last result.
fn timed(runs: usize, mut f: impl FnMut() -> Vec<f32>) -> (f64, Vec<f32>) {
    let mut best = f64::INFINITY;
    let mut result = Vec::new();
    for _ in 0..runs.max(1) {
        let start = Instant::now();
        result = f();
        best = best.min(start.elapsed().as_secs_f64());
    }
    (best, result)
}

/// Peak resident memory of this process so far, in bytes (Linux `VmHWM`), if known.
fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Runs every mode on every report mesh.
pub fn measure_saliency() -> Result<Vec<SaliencySample>, Box<dyn std::error::Error>> {
    let mut samples = Vec::new();
    for (name, positions, indices) in report_meshes()? {
        let mesh = SurfaceMesh::new(&positions, &indices)?;
        let curvature = mesh.curvature(CurvatureMethod::default()).mean;
        let n = mesh.vertex_count();
        // Fewer repeats where one run takes seconds.
        let runs = if n > 200_000 { 1 } else { 3 };
        let exact_options = SaliencyOptions::default();
        let (seconds, exact) = timed(runs, || {
            mesh_saliency(&mesh, &curvature, &exact_options).unwrap_or_default()
        });
        let shading = |options: SaliencyOptions| {
            let options = SaliencyOptions {
                normalization: SaliencyNormalization::Shading,
                ..options
            };
            mesh_saliency(&mesh, &curvature, &options).unwrap_or_default()
        };
        let exact_shading = shading(exact_options);
        samples.push(SaliencySample {
            mesh: name.clone(),
            vertices: n,
            cells_per_sigma: None,
            seconds,
            spearman: 1.0,
            top_iou: 1.0,
            spearman_shading: 1.0,
            top_iou_shading: 1.0,
        });
        for q in CELLS_PER_SIGMA {
            let options = SaliencyOptions {
                mode: SaliencyMode::Fast { cells_per_sigma: q },
                ..SaliencyOptions::default()
            };
            let (seconds, fast) = timed(3, || {
                mesh_saliency(&mesh, &curvature, &options).unwrap_or_default()
            });
            let fast_shading = shading(options);
            samples.push(SaliencySample {
                mesh: name.clone(),
                vertices: n,
                cells_per_sigma: Some(q),
                seconds,
                spearman: spearman(&exact, &fast),
                top_iou: top_fraction_iou(&exact, &fast, 0.1),
                spearman_shading: spearman(&exact_shading, &fast_shading),
                top_iou_shading: top_fraction_iou(&exact_shading, &fast_shading, 0.1),
            });
        }
    }
    Ok(samples)
}

/// The `q` quantile of `values` (rank ⌊(n − 1) q⌋ of the sorted values).
fn quantile(sorted: &[f32], q: f64) -> f32 {
    sorted
        .get(((sorted.len().max(1) - 1) as f64 * q) as usize)
        .copied()
        .unwrap_or(0.0)
}

/// The saliency distribution of every shared mesh (`XTOON_MESHES`; none without it) under
/// both normalizations, in auto mode as the plugin computes it.
pub fn measure_distributions() -> Result<Vec<SaliencyDistribution>, Box<dyn std::error::Error>> {
    let Some(dir) = std::env::var_os("XTOON_MESHES").map(PathBuf::from) else {
        return Ok(Vec::new());
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("obj" | "stl")))
        .collect();
    files.sort();
    let mut rows = Vec::new();
    for path in files {
        let loaded = xtoon_geometry::io::load_mesh(&path)?;
        let mesh = SurfaceMesh::new(&loaded.positions, &loaded.indices)?;
        let curvature = mesh.curvature(CurvatureMethod::default()).mean;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut raw = Vec::new();
        for normalization in SaliencyNormalization::ALL {
            let options = SaliencyOptions {
                normalization,
                ..SaliencyOptions::auto()
            };
            let values = mesh_saliency(&mesh, &curvature, &options)?;
            if normalization == SaliencyNormalization::Raw {
                raw = values.clone();
            }
            let mut sorted = values.clone();
            sorted.sort_by(f32::total_cmp);
            rows.push(SaliencyDistribution {
                mesh: name.clone(),
                vertices: mesh.vertex_count(),
                normalization,
                quantiles: [0.1, 0.5, 0.9, 0.99].map(|q| quantile(&sorted, q)),
                above_tenth: values.iter().filter(|&&v| v > 0.1).count() as f64
                    / values.len().max(1) as f64,
                top_iou_with_raw: top_fraction_iou(&raw, &values, 0.1),
            });
        }
    }
    Ok(rows)
}

/// `seconds.saliency` of one `xtoon analyze --timings` process run by `xtoon`.
fn cold_saliency_seconds(
    xtoon: &Path,
    mesh: &Path,
    mode: &str,
    csv: &Path,
) -> Result<f64, Box<dyn std::error::Error>> {
    let output = std::process::Command::new(xtoon)
        .arg("analyze")
        .arg(mesh)
        .arg("--out")
        .arg(csv)
        .args([
            "--attributes",
            "curvature,saliency",
            "--saliency-mode",
            mode,
            "--timings",
        ])
        .output()?;
    if !output.status.success() {
        return Err(format!(
            "xtoon analyze {}: {}",
            mesh.display(),
            String::from_utf8_lossy(&output.stderr)
        )
        .into());
    }
    let text = String::from_utf8_lossy(&output.stdout);
    let seconds = text
        .split("\"saliency\":")
        .nth(1)
        .and_then(|rest| rest.split(['}', ',']).next())
        .and_then(|number| number.trim().parse().ok())
        .ok_or_else(|| format!("no saliency timing in {text:?}"))?;
    Ok(seconds)
}

/// Cold processes against warm calls: exact on nefertiti_lowres and koala, and exact, fast
/// and auto on the Lamborghini. Needs `XTOON_MESHES` and `xtoon` as the running executable
/// (as in `xtoon report saliency`); empty otherwise.
pub fn measure_cold() -> Result<Vec<ColdSample>, Box<dyn std::error::Error>> {
    let Some(dir) = std::env::var_os("XTOON_MESHES").map(PathBuf::from) else {
        return Ok(Vec::new());
    };
    let xtoon = std::env::current_exe()?;
    if xtoon.file_stem().and_then(|s| s.to_str()) != Some("xtoon") {
        return Ok(Vec::new());
    }
    let csv = std::env::temp_dir().join(format!("xtoon_cold_{}.csv", std::process::id()));
    let cases: [(&str, &[&str]); 3] = [
        ("nefertiti_lowres.obj", &["exact"]),
        ("koala.obj", &["exact"]),
        ("lamborghini_huracan_gt3.obj", &["exact", "fast", "auto"]),
    ];
    let mut samples = Vec::new();
    for (name, modes) in cases {
        let path = dir.join(name);
        let loaded = xtoon_geometry::io::load_mesh(&path)?;
        let mesh = SurfaceMesh::new(&loaded.positions, &loaded.indices)?;
        let curvature = mesh.curvature(CurvatureMethod::default()).mean;
        for &mode in modes {
            let saliency_mode = match mode {
                "exact" => SaliencyMode::Exact,
                "fast" => SaliencyMode::FAST,
                _ => SaliencyMode::AUTO,
            };
            let options = SaliencyOptions {
                mode: saliency_mode,
                ..SaliencyOptions::default()
            };
            // Interleaved: a cold process, then a warm call, three times.
            let (mut cold, mut warm) = (Vec::new(), f64::INFINITY);
            for _ in 0..3 {
                cold.push(cold_saliency_seconds(&xtoon, &path, mode, &csv)?);
                let start = Instant::now();
                mesh_saliency(&mesh, &curvature, &options)?;
                warm = warm.min(start.elapsed().as_secs_f64());
            }
            cold.sort_by(f64::total_cmp);
            samples.push(ColdSample {
                mesh: name.to_string(),
                vertices: mesh.vertex_count(),
                mode,
                warm_seconds: warm,
                cold_seconds: cold[1],
            });
        }
    }
    let _ = std::fs::remove_file(&csv);
    Ok(samples)
}

/// Writes `saliency_chart.svg` and `saliency_results.md` into `out_dir`; returns the
/// markdown.
pub fn write_saliency_report(out_dir: &Path) -> Result<String, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out_dir)?;
    let samples = measure_saliency()?;
    let peak = peak_resident_bytes();
    draw_chart(&out_dir.join("saliency_chart.svg"), &samples)?;
    let distributions = measure_distributions()?;
    if !distributions.is_empty() {
        draw_distribution_chart(&out_dir.join("saliency_distribution.svg"), &distributions)?;
    }
    let cold = measure_cold()?;

    let mut md = String::new();
    writeln!(md, "# Saliency: exact against fast\n")?;
    writeln!(
        md,
        "Generated by `cargo run --release --bin xtoon -- report saliency --out-dir docs` \
         (shared meshes from `$XTOON_MESHES` when set). Time: wall clock on all cores \
         ({} here), best of 3 runs (1 for exact above 200k vertices), curvature excluded. \
         Agreement: Spearman rank correlation with exact, and intersection over union of the \
         10 % most salient vertices. \"Loop (derived)\" meshes are nefertiti_lowres refined by \
         Loop subdivision here, not shared files.\n",
        rayon::current_num_threads()
    )?;
    writeln!(
        md,
        "| mesh | vertices | mode | seconds | Spearman | top-10 % IoU | Spearman, shading | \
         top-10 % IoU, shading |"
    )?;
    writeln!(md, "|---|---:|---|---:|---:|---:|---:|---:|")?;
    for s in &samples {
        let mode = match s.cells_per_sigma {
            None => "exact".to_string(),
            Some(q) => format!("fast, {q} cells/σ"),
        };
        writeln!(
            md,
            "| {} | {} | {} | {:.3} | {:.4} | {:.4} | {:.4} | {:.4} |",
            s.mesh,
            s.vertices,
            mode,
            s.seconds,
            s.spearman,
            s.top_iou,
            s.spearman_shading,
            s.top_iou_shading
        )?;
    }
    writeln!(
        md,
        "\nThe last two columns compare fast with exact when both use the shading \
         normalization (`SaliencyNormalization::Shading`, what the styles use); the others use \
         Lee et al.'s raw definition."
    )?;
    if !distributions.is_empty() {
        writeln!(md, "\n## Distribution on the shared meshes\n")?;
        writeln!(
            md,
            "Auto mode, default curvature, per surface vertex. Percentiles P10, P50, P90, P99; \
             the share above 0.1; and the overlap of the 10 % most salient vertices with raw's \
             (intersection over union). Chart: `saliency_distribution.svg`.\n"
        )?;
        writeln!(
            md,
            "| mesh | vertices | normalization | P10 | P50 | P90 | P99 | above 0.1 | top-10 % IoU with raw |"
        )?;
        writeln!(md, "|---|---:|---|---:|---:|---:|---:|---:|---:|")?;
        for d in &distributions {
            let [p10, p50, p90, p99] = d.quantiles;
            writeln!(
                md,
                "| {} | {} | {} | {p10:.2e} | {p50:.2e} | {p90:.2e} | {p99:.2e} | {:.1} % | {:.3} |",
                d.mesh,
                d.vertices,
                d.normalization.name(),
                100.0 * d.above_tenth,
                d.top_iou_with_raw
            )?;
        }
    }
    if !cold.is_empty() {
        writeln!(md, "\n## Cold processes against warm calls\n")?;
        writeln!(
            md,
            "Cold: the median `seconds.saliency` of 3 `xtoon analyze --attributes \
             curvature,saliency --saliency-mode MODE --timings` processes, what a game pays on \
             load. Warm: the best of 3 calls in the report's process, interleaved with them. \
             Raw normalization; the shading one adds two quantiles (under 1 %).\n"
        )?;
        writeln!(
            md,
            "| mesh | vertices | mode | warm s | cold s | cold / warm |"
        )?;
        writeln!(md, "|---|---:|---|---:|---:|---:|")?;
        for c in &cold {
            writeln!(
                md,
                "| {} | {} | {} | {:.3} | {:.3} | {:.2} |",
                c.mesh,
                c.vertices,
                c.mode,
                c.warm_seconds,
                c.cold_seconds,
                c.cold_seconds / c.warm_seconds.max(1e-9)
            )?;
        }
    }
    if let Some(bytes) = peak {
        writeln!(
            md,
            "\nPeak resident memory of the whole report run (all meshes held in turn, the largest \
             with its exact run): {:.0} MiB.",
            bytes as f64 / (1024.0 * 1024.0)
        )?;
    }
    writeln!(
        md,
        "\nFor scale: Byun & Jung 2011 (table 5) report {SEED_PAPER_SECONDS} s of saliency for \
         their largest model (only that figure is reproduced here); a vectorised numpy/scipy \
         exact implementation took {NUMPY_NEFERTITI_SECONDS} s on nefertiti_lowres (the \
         saliency issue)."
    )?;
    super::write_report(&out_dir.join("saliency_results.md"), &md)?;
    Ok(md)
}

/// Share of vertices above 0.1 per shared mesh, raw beside shading.
fn draw_distribution_chart(
    path: &Path,
    rows: &[SaliencyDistribution],
) -> Result<(), Box<dyn std::error::Error>> {
    let meshes: Vec<&str> = rows
        .iter()
        .filter(|r| r.normalization == SaliencyNormalization::Raw)
        .map(|r| r.mesh.as_str())
        .collect();
    let root = SVGBackend::new(path, (1040, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Share of vertices with saliency above 0.1: raw (Lee et al.) and shading",
            ("sans-serif", 20),
        )
        .margin(16)
        .x_label_area_size(150)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..meshes.len() as f64, 0.0..1.0f64)?;
    let labels = meshes.clone();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(meshes.len() * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 0.26 {
                labels.get(i).map(|s| s.to_string()).unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_label_style(
            ("sans-serif", 13)
                .into_font()
                .transform(FontTransform::Rotate90),
        )
        .y_desc("share of vertices above 0.1")
        .draw()?;
    for (k, normalization) in SaliencyNormalization::ALL.into_iter().enumerate() {
        let color = mesh_color(k);
        chart
            .draw_series(
                rows.iter()
                    .filter(|r| r.normalization == normalization)
                    .enumerate()
                    .map(|(i, r)| {
                        let x0 = i as f64 + 0.1 + 0.4 * k as f64;
                        Rectangle::new([(x0, 0.0), (x0 + 0.4, r.above_tenth)], color.filled())
                    }),
            )?
            .label(normalization.name())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

fn mesh_color(index: usize) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    PALETTE[index % PALETTE.len()]
}

fn draw_chart(path: &Path, samples: &[SaliencySample]) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (1040, 680)).into_drawing_area();
    root.fill(&WHITE)?;
    let min_time = samples
        .iter()
        .map(|s| s.seconds)
        .fold(f64::INFINITY, f64::min)
        .max(1e-4);
    let max_time = samples
        .iter()
        .map(|s| s.seconds)
        .fold(NUMPY_NEFERTITI_SECONDS, f64::max);
    let min_rho = samples.iter().map(|s| s.spearman).fold(0.97, f64::min);
    let y_lo = (min_rho - 0.01).max(0.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Mesh saliency: Spearman with exact vs wall time (fast at 1, 1.5, 2, 3, 4 cells/σ)",
            ("sans-serif", 20),
        )
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d((min_time * 0.5..max_time * 2.0).log_scale(), y_lo..1.004)?;
    chart
        .configure_mesh()
        .x_desc("seconds (log scale)")
        .y_desc("Spearman rank correlation with exact")
        .draw()?;
    // The bar for fast mode.
    chart
        .draw_series(LineSeries::new(
            [(min_time * 0.5, 0.97), (max_time * 2.0, 0.97)],
            BLACK.mix(0.7).stroke_width(2),
        ))?
        .label("Spearman 0.97 (required of fast)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLACK.mix(0.7).stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            [(SEED_PAPER_SECONDS, y_lo), (SEED_PAPER_SECONDS, 1.004)],
            RED.mix(0.5).stroke_width(2),
        ))?
        .label(format!(
            "Byun & Jung 2011, table 5: {SEED_PAPER_SECONDS} s, largest model (only figure shown)"
        ))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], RED.mix(0.5)));
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (NUMPY_NEFERTITI_SECONDS, 1.0),
            7,
            BLACK.filled(),
        )))?
        .label(format!(
            "numpy/scipy exact, nefertiti_lowres: {NUMPY_NEFERTITI_SECONDS} s"
        ))
        .legend(|(x, y)| TriangleMarker::new((x + 8, y), 6, BLACK.filled()));
    let mut names: Vec<(&str, usize)> = Vec::new();
    for s in samples {
        if !names.iter().any(|(n, _)| *n == s.mesh) {
            names.push((&s.mesh, s.vertices));
        }
    }
    for (index, (name, vertices)) in names.iter().enumerate() {
        let color = mesh_color(index);
        let mut fast: Vec<(f64, f64)> = samples
            .iter()
            .filter(|s| s.mesh == *name && s.cells_per_sigma.is_some())
            .map(|s| (s.seconds, s.spearman))
            .collect();
        fast.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(fast.clone(), color.stroke_width(2)))?
            .label(format!("{name} ({vertices} v): ● fast, ■ exact"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], color.stroke_width(2)));
        chart.draw_series(fast.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
        // Exact: a square of fixed size in pixels at Spearman 1.
        chart.draw_series(
            samples
                .iter()
                .filter(|s| s.mesh == *name && s.cells_per_sigma.is_none())
                .map(|s| {
                    EmptyElement::at((s.seconds, 1.0))
                        + Rectangle::new([(-5, -5), (5, 5)], color.filled())
                }),
        )?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    root.present()?;
    Ok(())
}
