//! Mesh saliency, exact and fast (see `docs/saliency.md`).
//! `cargo bench -p xtoon_geometry --bench saliency`.
//!
//! - `exact/nefertiti_lowres`: the 35,002-vertex shared mesh (needs `XTOON_MESHES`); the
//!   target is 50× a vectorised numpy/scipy exact implementation measured in the same run
//!   (`tools/saliency/compare.sh`; about 0.1 s against 6.6 s on 2026-12-21).
//! - `fast/ellipsoid_540k`: an analytic 540,002-vertex ellipsoid (about the same normalised
//!   area as nefertiti, 0.86 against 0.83); the target is ≤ 1.5 s on two cores.
//! - `exact/ellipsoid_35k` and `fast/ellipsoid_35k`: analytic stand-ins that run without the
//!   shared meshes.
//!
//! Curvature is computed once beforehand: these times are saliency alone, on all cores.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use xtoon_geometry::shapes::{Surface, Tessellation, tessellate};
use xtoon_geometry::{CurvatureMethod, SaliencyMode, SaliencyOptions, SurfaceMesh, mesh_saliency};

fn ellipsoid(cells_per_edge: usize) -> SurfaceMesh {
    let s = tessellate(
        Surface::Ellipsoid {
            a: 1.0,
            b: 0.6,
            c: 0.35,
        },
        4 * cells_per_edge,
        0,
        Tessellation::Regular,
        0,
    );
    SurfaceMesh::new(&s.positions, &s.indices).expect("ellipsoid")
}

fn nefertiti() -> Option<SurfaceMesh> {
    let Some(dir) = std::env::var_os("XTOON_MESHES") else {
        eprintln!("XTOON_MESHES is not set: skipping the nefertiti_lowres benchmarks");
        return None;
    };
    let path = PathBuf::from(dir).join("nefertiti_lowres.obj");
    let loaded = xtoon_geometry::io::load_mesh(&path).expect("nefertiti_lowres.obj");
    Some(SurfaceMesh::new(&loaded.positions, &loaded.indices).expect("nefertiti_lowres"))
}

fn fast(cells_per_sigma: f64) -> SaliencyOptions {
    SaliencyOptions {
        mode: SaliencyMode::Fast { cells_per_sigma },
        ..SaliencyOptions::default()
    }
}

fn saliency(c: &mut Criterion) {
    let mut group = c.benchmark_group("saliency");
    group.sample_size(10);
    let mut run = |name: &str, mesh: &SurfaceMesh, options: &[(&str, SaliencyOptions)]| {
        let curvature = mesh.curvature(CurvatureMethod::default()).mean;
        group.throughput(Throughput::Elements(mesh.vertex_count() as u64));
        for (mode, o) in options {
            group.bench_function(format!("{mode}/{name}"), |b| {
                b.iter(|| black_box(mesh_saliency(mesh, &curvature, o)))
            });
        }
    };
    let exact = SaliencyOptions::default();
    if let Some(mesh) = nefertiti() {
        run(
            "nefertiti_lowres",
            &mesh,
            &[("exact", exact), ("fast", SaliencyOptions::fast())],
        );
    }
    // 6·75² + 2 = 33,752 vertices.
    run(
        "ellipsoid_35k",
        &ellipsoid(75),
        &[("exact", exact), ("fast", SaliencyOptions::fast())],
    );
    // 6·300² + 2 = 540,002 vertices.
    run(
        "ellipsoid_540k",
        &ellipsoid(300),
        &[
            ("fast", SaliencyOptions::fast()),
            ("fast-q1", fast(1.0)),
            ("fast-q3", fast(3.0)),
        ],
    );
    group.finish();
}

criterion_group!(benches, saliency);
criterion_main!(benches);
