//! Accuracy on the surface families of issue #15, each built here with its exact curvature:
//! UV spheres with high-valence poles, a torus whose vertex density changes 8× from one side
//! to the other, jittered tori at 1e-6 and 1e6 scale, 524k- and 2M-vertex jittered tori, and
//! normal noise of 4, 8 and 16 % of an edge.
//!
//! Each test prints the relative RMS error of H of the default, the raw Rusinkiewicz
//! estimator and Meyer's cotangent formula (what MeshLab's discrete mean curvature computes),
//! and holds the default to a tolerance set from the measured value with a margin.
//! `XTOON_FAMILIES_OUT=DIR cargo test --release -p xtoon_geometry --test curvature_families
//! -- --ignored write_family_meshes` writes each family as `NAME.obj` with `NAME.mean.npy`
//! (the exact H), for `tools/peers/accuracy.py` to score libigl and MeshLab on the same
//! meshes (`XTOON_FAMILIES_REFERENCE=1` adds the accuracy tests' own families, and
//! `XTOON_FAMILIES_LARGE=1` the 524k and 2M tori). Exact H is NaN at open-boundary vertices,
//! which are not scored.

use std::f64::consts::{PI, TAU};

use glam::DVec3;
use xtoon_geometry::shapes::{SplitMix64, Surface, Tessellation, TestSurface, tessellate};
use xtoon_geometry::{CurvatureMethod, SurfaceMesh};

/// Relative RMS error of H over the non-boundary vertices, per original vertex.
fn error(surface: &TestSurface, method: CurvatureMethod) -> f64 {
    let mesh = SurfaceMesh::new(&surface.positions, &surface.indices).expect("valid mesh");
    let mean = mesh.scatter(&mesh.curvature_values(method).mean);
    let (mut err, mut norm) = (0.0f64, 0.0f64);
    for ((e, x), boundary) in mean.iter().zip(&surface.mean).zip(&surface.boundary) {
        if !boundary {
            err += (f64::from(*e) - f64::from(*x)).powi(2);
            norm += f64::from(*x).powi(2);
        }
    }
    (err / norm).sqrt()
}

/// The three errors, printed; returns the default's.
fn report(name: &str, surface: &TestSurface) -> f64 {
    let default = error(surface, CurvatureMethod::Smoothed);
    let raw = error(surface, CurvatureMethod::Rusinkiewicz);
    let meyer = error(surface, CurvatureMethod::Meyer);
    println!(
        "{name} ({} vertices): default {:.4} %, rusinkiewicz {:.4} %, meyer {:.4} %",
        surface.positions.len(),
        100.0 * default,
        100.0 * raw,
        100.0 * meyer
    );
    default
}

/// A UV sphere of radius `radius`: `columns` meridians, `rows` bands, one vertex at each
/// pole (valence `columns`).
fn uv_sphere(radius: f64, columns: usize, rows: usize) -> TestSurface {
    let mut s = TestSurface::default();
    let push = |s: &mut TestSurface, n: DVec3| {
        s.positions.push((n * radius).as_vec3());
        s.normals.push(n.as_vec3());
        let k = (1.0 / radius) as f32;
        s.k1.push(k);
        s.k2.push(k);
        s.mean.push(k);
        s.gauss.push(k * k);
        s.boundary.push(false);
    };
    push(&mut s, DVec3::Z);
    for j in 1..rows {
        let theta = PI * j as f64 / rows as f64;
        for i in 0..columns {
            let phi = TAU * i as f64 / columns as f64;
            push(
                &mut s,
                DVec3::new(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                ),
            );
        }
    }
    push(&mut s, -DVec3::Z);
    let ring = |j: usize, i: usize| (1 + (j - 1) * columns + i % columns) as u32;
    let south = (s.positions.len() - 1) as u32;
    for i in 0..columns {
        s.indices
            .extend_from_slice(&[0, ring(1, i), ring(1, i + 1)]);
        s.indices
            .extend_from_slice(&[south, ring(rows - 1, i + 1), ring(rows - 1, i)]);
    }
    for j in 1..rows - 1 {
        for i in 0..columns {
            let (a, b, c, d) = (
                ring(j, i),
                ring(j, i + 1),
                ring(j + 1, i + 1),
                ring(j + 1, i),
            );
            s.indices.extend_from_slice(&[a, d, c, a, c, b]);
        }
    }
    s
}

/// A torus (1, 0.4) on a `columns × rows` grid whose spacing around the axis varies smoothly
/// by 8× (dense on one side, sparse on the other), each vertex's parameters jittered by up
/// to `jitter` of a step.
fn graded_torus(columns: usize, rows: usize, jitter: f64, seed: u64) -> TestSurface {
    let (major, minor) = (1.0, 0.4);
    // ds/du = 1 + a cos(2πu) ranges over [1 − a, 1 + a]; (1 + a)/(1 − a) = 8.
    let a = 7.0 / 9.0;
    let mut rng = SplitMix64::new(seed);
    let mut s = TestSurface::default();
    for j in 0..rows {
        for i in 0..columns {
            let u = (i as f64 + jitter * (rng.uniform() - 0.5)) / columns as f64;
            let t = (j as f64 + jitter * (rng.uniform() - 0.5)) / rows as f64;
            let phi = TAU * (u + a * (TAU * u).sin() / TAU);
            let v = TAU * t;
            let n = DVec3::new(v.cos() * phi.cos(), v.cos() * phi.sin(), v.sin());
            let p = DVec3::new(
                (major + minor * v.cos()) * phi.cos(),
                (major + minor * v.cos()) * phi.sin(),
                minor * v.sin(),
            );
            let (k_tube, k_ring) = (1.0 / minor, v.cos() / (major + minor * v.cos()));
            s.positions.push(p.as_vec3());
            s.normals.push(n.as_vec3());
            s.k1.push(k_tube.max(k_ring) as f32);
            s.k2.push(k_tube.min(k_ring) as f32);
            s.mean.push((0.5 * (k_tube + k_ring)) as f32);
            s.gauss.push((k_tube * k_ring) as f32);
            s.boundary.push(false);
        }
    }
    let id = |j: usize, i: usize| ((j % rows) * columns + i % columns) as u32;
    for j in 0..rows {
        for i in 0..columns {
            let (a, b, c, d) = (id(j, i), id(j, i + 1), id(j + 1, i + 1), id(j + 1, i));
            s.indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    s
}

fn scaled(surface: &TestSurface, factor: f64) -> TestSurface {
    let mut s = surface.clone();
    for p in &mut s.positions {
        *p = (p.as_dvec3() * factor).as_vec3();
    }
    let f = factor as f32;
    for k in [&mut s.k1, &mut s.k2, &mut s.mean] {
        k.iter_mut().for_each(|x| *x /= f);
    }
    s.gauss.iter_mut().for_each(|x| *x /= f * f);
    s
}

fn jittered_torus(columns: usize, rows: usize) -> TestSurface {
    tessellate(
        Surface::REFERENCE[2],
        columns,
        rows,
        Tessellation::Jittered { amount: 0.5 },
        13,
    )
}

/// Every family, by name.
fn families(large: bool) -> Vec<(String, TestSurface)> {
    let mut out = vec![
        ("uv-sphere-64x32".to_string(), uv_sphere(1.0, 64, 32)),
        ("uv-sphere-256x128".to_string(), uv_sphere(1.0, 256, 128)),
        (
            "graded-torus-8x".to_string(),
            graded_torus(256, 128, 0.0, 1),
        ),
        (
            "graded-torus-8x-jittered".to_string(),
            graded_torus(256, 128, 0.5, 2),
        ),
        (
            "torus-1e-6".to_string(),
            scaled(&jittered_torus(256, 128), 1e-6),
        ),
        (
            "torus-1e6".to_string(),
            scaled(&jittered_torus(256, 128), 1e6),
        ),
    ];
    for sigma in [0.04, 0.08, 0.16] {
        let noisy = tessellate(Surface::REFERENCE[2], 96, 48, Tessellation::Regular, 3)
            .with_normal_noise(sigma, 21);
        out.push((format!("torus-noise-{}pc", (sigma * 100.0) as u32), noisy));
    }
    if large {
        out.push(("jittered-torus-524k".to_string(), jittered_torus(1024, 512)));
        out.push(("jittered-torus-2m".to_string(), jittered_torus(2048, 1024)));
    }
    out
}

/// Tolerances: the default's error measured when this test was written, with a margin.
fn tolerance(name: &str) -> f64 {
    match name {
        // 1.2 × the raw fits' 6.9e-7 is 8.3e-7: the default is at 8.0e-7.
        "uv-sphere-64x32" => 0.000001,
        "uv-sphere-256x128" => 0.00002,
        "graded-torus-8x" => 0.0003,
        "graded-torus-8x-jittered" => 0.004,
        "torus-1e-6" | "torus-1e6" => 0.0025,
        // Below 1.2 × libigl's quadric fit (13.1 / 16.7 / 26.3 %) too.
        "torus-noise-4pc" => 0.065,
        "torus-noise-8pc" => 0.09,
        "torus-noise-16pc" => 0.17,
        "jittered-torus-524k" => 0.0006,
        // 1.2 × libigl's quadric fit (0.0366 %): the default is at 0.0267 %.
        "jittered-torus-2m" => 0.00044,
        _ => unreachable!("{name}"),
    }
}

#[test]
fn every_family_within_its_tolerance() {
    let mut failures = Vec::new();
    for (name, surface) in families(false) {
        let e = report(&name, &surface);
        // NaN fails too.
        let within = e <= tolerance(&name);
        if !within {
            failures.push(format!("{name}: {e:.5} > {}", tolerance(&name)));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn scale_does_not_change_the_error() {
    let base = error(&jittered_torus(256, 128), CurvatureMethod::Smoothed);
    for factor in [1e-6, 1e6] {
        let e = error(
            &scaled(&jittered_torus(256, 128), factor),
            CurvatureMethod::Smoothed,
        );
        assert!(
            (e - base).abs() <= 0.02 * base,
            "scale {factor}: {e} vs {base}"
        );
    }
}

#[test]
fn large_jittered_tori_within_tolerance() {
    for (name, surface) in families(true)
        .into_iter()
        .filter(|(name, _)| name.starts_with("jittered-torus-"))
    {
        let e = report(&name, &surface);
        assert!(e <= tolerance(&name), "{name}: {e}");
    }
}

/// Writes every family for the peer scripts (see the module docs); skipped unless asked.
#[test]
#[ignore]
fn write_family_meshes() {
    use std::io::Write;
    let Some(dir) = std::env::var_os("XTOON_FAMILIES_OUT") else {
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    std::fs::create_dir_all(&dir).expect("output folder");
    let mut all = families(std::env::var_os("XTOON_FAMILIES_LARGE").is_some());
    if std::env::var_os("XTOON_FAMILIES_REFERENCE").is_some() {
        // The families of the accuracy tests (curvature_accuracy.rs), same seeds.
        let tessellations = [
            Tessellation::Regular,
            Tessellation::Jittered { amount: 0.5 },
            Tessellation::RandomDiagonals,
            Tessellation::NonUniformRows,
            Tessellation::Slivers,
        ];
        for surface in Surface::REFERENCE {
            for t in tessellations {
                let mesh = tessellate(surface, 256, 128, t, 11);
                all.push((format!("{}-{}", surface.name(), t.name()), mesh));
            }
            let noisy =
                tessellate(surface, 96, 48, Tessellation::Regular, 11).with_normal_noise(0.08, 5);
            all.push((format!("{}-96-noise-8pc", surface.name()), noisy));
        }
    }
    for (name, surface) in all {
        let mut obj = std::io::BufWriter::new(
            std::fs::File::create(dir.join(format!("{name}.obj"))).expect("obj"),
        );
        for p in &surface.positions {
            writeln!(obj, "v {} {} {}", p.x, p.y, p.z).expect("write");
        }
        for t in surface.indices.chunks_exact(3) {
            writeln!(obj, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).expect("write");
        }
        // A minimal .npy (format 1.0): little-endian f64, one per vertex.
        let header = format!(
            "{{'descr': '<f8', 'fortran_order': False, 'shape': ({},), }}",
            surface.mean.len()
        );
        let pad = 64 - (10 + header.len() + 1) % 64;
        let mut npy = Vec::new();
        npy.extend_from_slice(b"\x93NUMPY\x01\x00");
        npy.extend_from_slice(&((header.len() + pad + 1) as u16).to_le_bytes());
        npy.extend_from_slice(header.as_bytes());
        npy.extend(std::iter::repeat_n(b' ', pad));
        npy.push(b'\n');
        // Open-boundary vertices (the cylinder's ends) are not scored: NaN.
        for (&h, &boundary) in surface.mean.iter().zip(&surface.boundary) {
            let h = if boundary { f64::NAN } else { f64::from(h) };
            npy.extend_from_slice(&h.to_le_bytes());
        }
        std::fs::write(dir.join(format!("{name}.mean.npy")), npy).expect("npy");
    }
}
