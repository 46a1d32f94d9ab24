//! Curvature on built-in analytic shapes (or on your own mesh), no GPU needed.
//!
//! ```text
//! cargo run --release --example analyze_shapes            # built-in shapes
//! cargo run --release --example analyze_shapes -- my.obj  # your mesh: OBJ, PLY, STL, glTF
//! ```
//!
//! For each shape it prints the estimator's error against the exact mean curvature and the
//! time it took; for a mesh file, the range of each quantity and its [0, 1] shading level.

use std::path::Path;
use std::time::Instant;

use bevy_xtoon::geometry::shapes::{Surface, Tessellation, tessellate};
use bevy_xtoon::geometry::{
    CurvatureMethod, CurvatureNormalization, SurfaceMesh, normalize_curvature,
};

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
    let surfaces = [
        Surface::Sphere { radius: 1.0 },
        Surface::Torus {
            major: 1.0,
            minor: 0.4,
        },
        Surface::Ellipsoid {
            a: 1.0,
            b: 0.7,
            c: 0.5,
        },
    ];
    for surface in surfaces {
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
    let loaded = bevy_xtoon::io::load_mesh(path).map_err(|e| e.to_string())?;
    let mesh = SurfaceMesh::new(&loaded.positions, &loaded.indices)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let curvature = mesh.curvature(CurvatureMethod::default());
    let shading = normalize_curvature(&curvature.mean, CurvatureNormalization::default());
    println!(
        "{}: {} vertices ({} after welding), {} triangles, analysed in {:.3} s",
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
