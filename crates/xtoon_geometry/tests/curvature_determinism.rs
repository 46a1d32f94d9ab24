//! Curvature is bit-identical on any number of threads and in any vertex order.
//!
//! The thread test runs this test binary again as two child processes, with
//! `RAYON_NUM_THREADS=1` and `=2` (rayon reads it when its global pool starts), and compares
//! a digest of every output bit of every estimator on meshes large enough to be split into
//! several parallel chunks.

// Only the damaged sphere is used here.
#[allow(dead_code)]
mod common;

use std::process::Command;

use glam::Vec3;
use xtoon_geometry::shapes::{SplitMix64, Surface, Tessellation, TestSurface, tessellate};
use xtoon_geometry::{Curvature, CurvatureMethod, SurfaceMesh};

/// Set in the child processes: print the digests instead of spawning.
const CHILD: &str = "XTOON_DETERMINISM_CHILD";

/// FNV-1a over the bits of every output.
fn digest(c: &Curvature, normals: &[Vec3], areas: &[f64]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |bits: u64| {
        for byte in bits.to_le_bytes() {
            h ^= u64::from(byte);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for values in [&c.k1, &c.k2, &c.mean, &c.gauss] {
        values.iter().for_each(|x| eat(u64::from(x.to_bits())));
    }
    for dirs in [&c.dir1, &c.dir2, &normals.to_vec()] {
        dirs.iter()
            .flat_map(|d| d.to_array())
            .for_each(|x| eat(u64::from(x.to_bits())));
    }
    areas.iter().for_each(|a| eat(a.to_bits()));
    h
}

/// The inputs: each has more vertices than one parallel chunk (32,768), or damage.
fn cases() -> Vec<(String, Vec<Vec3>, Vec<u32>)> {
    let torus = Surface::REFERENCE[2];
    let mut cases = Vec::new();
    let jittered = tessellate(torus, 320, 160, Tessellation::Jittered { amount: 0.5 }, 7);
    cases.push((
        "jittered torus".to_string(),
        jittered.positions,
        jittered.indices,
    ));
    let noisy = tessellate(Surface::REFERENCE[3], 400, 200, Tessellation::Regular, 3)
        .with_normal_noise(0.08, 4);
    cases.push((
        "noisy ellipsoid".to_string(),
        noisy.positions,
        noisy.indices,
    ));
    let soup = tessellate(
        Surface::REFERENCE[0],
        200,
        100,
        Tessellation::RandomDiagonals,
        5,
    )
    .to_soup();
    cases.push(("sphere soup".to_string(), soup.positions, soup.indices));
    let (positions, indices) = common::hostile_sphere(48, 24);
    cases.push(("hostile sphere".to_string(), positions, indices));
    cases
}

fn digests() -> Vec<String> {
    let mut lines = Vec::new();
    for (name, positions, indices) in cases() {
        for method in CurvatureMethod::ALL {
            let mesh = SurfaceMesh::new(&positions, &indices).expect("valid mesh");
            let c = mesh.curvature(method);
            let d = digest(&c, mesh.normals(), mesh.point_areas());
            lines.push(format!("{name} {} {d:016x}", method.name()));
        }
    }
    lines
}

fn child_digests(threads: usize) -> Vec<String> {
    let exe = std::env::current_exe().expect("test binary");
    let output = Command::new(exe)
        .args([
            "--exact",
            "bit_identical_on_1_and_2_threads",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD, "1")
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .expect("child test process");
    assert!(
        output.status.success(),
        "child with {threads} threads failed"
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    let lines: Vec<String> = stdout
        .lines()
        // libtest may print its own text before the first line on the same line.
        .filter_map(|l| l.split_once("DIGEST ").map(|(_, d)| d.to_string()))
        .collect();
    assert_eq!(lines.len(), 4 * CurvatureMethod::ALL.len(), "{stdout}");
    lines
}

#[test]
fn bit_identical_on_1_and_2_threads() {
    if std::env::var_os(CHILD).is_some() {
        for line in digests() {
            println!("DIGEST {line}");
        }
        return;
    }
    let one = child_digests(1);
    let two = child_digests(2);
    for (a, b) in one.iter().zip(&two) {
        println!("1 thread: {a}\n2 threads: {b}");
    }
    assert_eq!(one, two);
}

/// `surface` with its vertices renumbered by a random permutation (faces re-indexed, face
/// order kept).
fn shuffled(surface: &TestSurface, seed: u64) -> (Vec<Vec3>, Vec<u32>, Vec<u32>) {
    let n = surface.positions.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut rng = SplitMix64::new(seed);
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    // New vertex k is old vertex order[k].
    let mut new_of_old = vec![0u32; n];
    for (k, &old) in order.iter().enumerate() {
        new_of_old[old as usize] = k as u32;
    }
    let positions = order
        .iter()
        .map(|&o| surface.positions[o as usize])
        .collect();
    let indices = surface
        .indices
        .iter()
        .map(|&i| new_of_old[i as usize])
        .collect();
    (positions, indices, new_of_old)
}

#[test]
fn vertex_order_changes_no_bit() {
    // The surface is numbered by position, so a shuffled file gives the same bits per
    // position (the faces keep their order, as a re-indexed file does).
    let torus = tessellate(
        Surface::REFERENCE[2],
        300,
        150,
        Tessellation::Jittered { amount: 0.5 },
        2,
    );
    let (positions, indices, new_of_old) = shuffled(&torus, 17);
    for method in CurvatureMethod::ALL {
        let base_mesh = SurfaceMesh::new(&torus.positions, &torus.indices).unwrap();
        let base = base_mesh.curvature(method);
        let base_mean = base_mesh.scatter(&base.mean);
        let base_k1 = base_mesh.scatter(&base.k1);
        let mesh = SurfaceMesh::new(&positions, &indices).unwrap();
        let c = mesh.curvature(method);
        let (mean, k1) = (mesh.scatter(&c.mean), mesh.scatter(&c.k1));
        for old in 0..torus.positions.len() {
            let new = new_of_old[old] as usize;
            assert_eq!(
                mean[new].to_bits(),
                base_mean[old].to_bits(),
                "{} vertex {old}",
                method.name()
            );
            assert_eq!(k1[new].to_bits(), base_k1[old].to_bits());
        }
    }
}

#[test]
fn a_large_soup_welds_to_the_indexed_surface_bit_for_bit() {
    // Over 32,768 vertices, so the weld's spatial numbering is used: the soup's three
    // copies of each position must merge into one vertex, numbered as in the indexed mesh.
    let indexed = tessellate(Surface::REFERENCE[3], 400, 200, Tessellation::Regular, 1);
    let soup = indexed.to_soup();
    let a = SurfaceMesh::new(&indexed.positions, &indexed.indices).unwrap();
    let b = SurfaceMesh::new(&soup.positions, &soup.indices).unwrap();
    assert!(indexed.positions.len() > 32_768);
    assert_eq!(a.vertex_count(), b.vertex_count());
    assert_eq!(a.vertex_count(), indexed.positions.len());
    assert!(a.normalized_positions() == b.normalized_positions());
    let (ca, cb) = (
        a.curvature(CurvatureMethod::default()),
        b.curvature(CurvatureMethod::default()),
    );
    assert!(ca == cb, "the soup's curvature differs");
    // Per soup corner, the value of its position in the indexed mesh.
    let per_corner = b.scatter(&cb.mean);
    let indexed_mean = a.scatter(&ca.mean);
    for (corner, &i) in indexed.indices.iter().enumerate() {
        assert_eq!(
            per_corner[corner].to_bits(),
            indexed_mean[i as usize].to_bits()
        );
    }
}

#[test]
fn cached_or_not_the_normals_and_the_estimate_are_the_same() {
    // The default estimator borrows the face-averaged normals when they are cached and
    // otherwise computes them without caching (to free them once refined): either way the
    // estimate, and the normals and areas asked for afterwards, must be the same bits.
    let torus = tessellate(
        Surface::REFERENCE[2],
        96,
        48,
        Tessellation::Jittered { amount: 0.5 },
        5,
    );
    let asked_first = SurfaceMesh::new(&torus.positions, &torus.indices).unwrap();
    let normals_first = asked_first.normals().to_vec();
    let with_cache = asked_first.curvature(CurvatureMethod::default());

    let estimated_first = SurfaceMesh::new(&torus.positions, &torus.indices).unwrap();
    let without_cache = estimated_first.curvature(CurvatureMethod::default());
    assert_eq!(
        digest(&with_cache, &normals_first, asked_first.point_areas()),
        digest(
            &without_cache,
            estimated_first.normals(),
            estimated_first.point_areas()
        )
    );
}
