//! Curvature estimators on a 524,288-vertex torus (1024 × 512), the mesh size of the
//! reference timings (trimesh2: 0.68 µs/vertex on one thread).
//!
//! `cargo bench -p xtoon_geometry --bench curvature`. Each estimator runs from a prepared
//! topology, so the time includes normals and areas but not welding; `weld` times
//! `SurfaceMesh::new` alone, `weld/shuffled` the same torus with its vertices in a random
//! order (faces re-indexed), and `default/shuffled/1-thread` the default estimator on it.
//! Side-by-side timings against other libraries, as one cold process per run, are
//! `tools/peers/bench.py`'s.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use xtoon_geometry::shapes::{SplitMix64, torus};
use xtoon_geometry::{CurvatureMethod, SurfaceMesh};

fn curvature(c: &mut Criterion) {
    let surface = torus(1.0, 0.4, 1024, 512);
    let mesh = SurfaceMesh::new(&surface.positions, &surface.indices).expect("torus");
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");

    // The same torus with its vertices renumbered at random, faces kept in order.
    let n = surface.positions.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = SplitMix64::new(7);
    for i in (1..n).rev() {
        order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
    }
    let mut new_of_old = vec![0u32; n];
    for (new, &old) in order.iter().enumerate() {
        new_of_old[old as usize] = new as u32;
    }
    let shuffled_positions: Vec<_> = order
        .iter()
        .map(|&o| surface.positions[o as usize])
        .collect();
    let shuffled_indices: Vec<u32> = surface
        .indices
        .iter()
        .map(|&i| new_of_old[i as usize])
        .collect();
    let shuffled = SurfaceMesh::new(&shuffled_positions, &shuffled_indices).expect("torus");

    let mut group = c.benchmark_group("curvature_524k");
    group.sample_size(10);
    group.throughput(Throughput::Elements(mesh.vertex_count() as u64));
    group.bench_function("weld", |b| {
        b.iter(|| black_box(SurfaceMesh::new(&surface.positions, &surface.indices)))
    });
    group.bench_function("weld/shuffled", |b| {
        b.iter(|| black_box(SurfaceMesh::new(&shuffled_positions, &shuffled_indices)))
    });
    group.bench_function("default/shuffled/1-thread", |b| {
        b.iter_batched(
            || shuffled.clone_topology(),
            |m| single.install(|| black_box(m.curvature(CurvatureMethod::default()))),
            BatchSize::LargeInput,
        )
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
