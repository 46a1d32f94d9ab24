//! Curvature on built-in analytic shapes (or on your own mesh), no GPU needed.
//!
//! ```text
//! cargo run -p xtoon_geometry --release --example analyze_shapes            # built-in shapes
//! cargo run -p xtoon_geometry --release --example analyze_shapes -- my.obj  # OBJ, PLY, STL, glTF
//! ```
//!
//! For each built-in shape it prints the relative RMS error of the default and the raw
//! estimator against the exact mean curvature; for a mesh file, the time the analysis took,
//! the range of each quantity and its [0, 1] shading level.

use std::path::Path;
use std::time::Instant;

use xtoon_geometry::shapes::{Surface, Tessellation, tessellate};
use xtoon_geometry::{CurvatureMethod, CurvatureNormalization, SurfaceMesh, normalize_curvature};

fn main() {
    // `--screenshot` is accepted like every example's, but this one draws nothing.
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(at) = args.iter().position(|a| a == "--screenshot") {
        eprintln!("note: analyze_shapes prints text and renders nothing; --screenshot ignored");
        args.drain(at..(at + 2).min(args.len()));
    }
    match args.first() {
        Some(path) => {
            if let Err(message) = analyze_file(Path::new(&path)) {
                eprintln!("analyze_shapes: {message}");
                std::process::exit(1);
            }
        }
        None => analyze_builtin_shapes(),
    }
}

fn analyze_builtin_shapes() {
    println!(
        "{:<10} {:<18} {:>8} {:>14} {:>14}",
        "shape", "tessellation", "vertices", "default error", "raw error"
    );
    // The closed reference surfaces: the cylinder's open ends would dominate the error.
    let closed = Surface::REFERENCE
        .into_iter()
        .filter(|s| !matches!(s, Surface::Cylinder { .. }));
    for surface in closed {
        for tessellation in [
            Tessellation::Regular,
            Tessellation::Jittered { amount: 0.5 },
        ] {
            let shape = tessellate(surface, 128, 64, tessellation, 1);
            let mesh = SurfaceMesh::new(&shape.positions, &shape.indices).expect("valid shape");
            let error = |method| {
                let mean = mesh.scatter(&mesh.curvature(method).mean);
                let (mut e, mut n) = (0.0f64, 0.0f64);
                for (est, exact) in mean.iter().zip(&shape.mean) {
                    e += (*est as f64 - *exact as f64).powi(2);
                    n += (*exact as f64).powi(2);
                }
                100.0 * (e / n).sqrt()
            };
            println!(
                "{:<10} {:<18} {:>8} {:>13.3}% {:>13.3}%",
                surface.name(),
                tessellation.name(),
                shape.positions.len(),
                error(CurvatureMethod::Smoothed),
                error(CurvatureMethod::Rusinkiewicz)
            );
        }
    }
}

fn analyze_file(path: &Path) -> Result<(), String> {
    let start = Instant::now();
    let loaded = xtoon_geometry::io::load_mesh(path).map_err(|e| e.to_string())?;
    let mesh = SurfaceMesh::new(&loaded.positions, &loaded.indices)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let curvature = mesh.curvature(CurvatureMethod::default());
    let shading = normalize_curvature(&curvature.mean, CurvatureNormalization::default());
    println!(
        "{}: {} vertices ({} after welding), {} triangles, analyzed in {:.3} s",
        path.display(),
        loaded.positions.len(),
        mesh.vertex_count(),
        mesh.face_count(),
        start.elapsed().as_secs_f64()
    );
    let range = |name: &str, values: &[f32]| {
        let (lo, hi) = values
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        println!("  {name:<22} min {lo:>12.5}  max {hi:>12.5}");
    };
    range("k1", &curvature.k1);
    range("k2", &curvature.k2);
    range("mean curvature H", &curvature.mean);
    range("Gaussian curvature K", &curvature.gauss);
    range("shading level of H", &shading);
    Ok(())
}
