//! Curvature estimators on a 524,288-vertex torus (1024 × 512), the mesh size of the
//! reference timings (trimesh2: 0.68 µs/vertex on one thread).
//!
//! `cargo bench -p xtoon_geometry --bench curvature`. Each estimator runs from a prepared
//! topology, so the time includes normals and areas but not welding; `weld` times
//! `SurfaceMesh::new` alone.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use xtoon_geometry::shapes::torus;
use xtoon_geometry::{CurvatureMethod, SurfaceMesh};

fn curvature(c: &mut Criterion) {
    let surface = torus(1.0, 0.4, 1024, 512);
    let mesh = SurfaceMesh::new(&surface.positions, &surface.indices).expect("torus");
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");

    let mut group = c.benchmark_group("curvature_524k");
    group.sample_size(10);
    group.throughput(Throughput::Elements(mesh.vertex_count() as u64));
    group.bench_function("weld", |b| {
        b.iter(|| black_box(SurfaceMesh::new(&surface.positions, &surface.indices)))
    });
    for method in CurvatureMethod::ALL {
        group.bench_function(format!("{}/1-thread", method.name()), |b| {
            b.iter_batched(
                || mesh.clone_topology(),
                |m| single.install(|| black_box(m.curvature(method))),
                BatchSize::LargeInput,
            )
        });
        group.bench_function(format!("{}/all-threads", method.name()), |b| {
            b.iter_batched(
                || mesh.clone_topology(),
                |m| black_box(m.curvature(method)),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, curvature);
criterion_main!(benches);
