//! Accuracy of the curvature estimators on analytic surfaces with exact curvature.
//!
//! Error measure: relative RMS error of the mean curvature H over all vertices except open
//! boundary vertices (the cylinder's two end rings),
//! `sqrt(Σ (H_est − H)²) / sqrt(Σ H²)`.
//!
//! Resolutions: 256 columns for the noise-free surfaces (a cube-sphere with 64 cells per cube
//! edge, ~25k vertices; a 256 × 128 torus and cylinder) and 96 columns for the noisy ones.
//! Noise is displacement along the normal by a normal deviate of 8 % of the mean edge length,
//! so its effect on curvature grows as the mesh is refined (~1/h): a noise tolerance only
//! means something together with the resolution it was measured at.

use xtoon_geometry::shapes::{Surface, Tessellation, TestSurface, tessellate};
use xtoon_geometry::{CurvatureMethod, SurfaceMesh};

const SURFACES: [Surface; 4] = Surface::REFERENCE;

fn relative_rms(estimate: &[f32], exact: &[f32], include: &[bool]) -> f64 {
    let (mut err, mut norm) = (0.0f64, 0.0f64);
    for ((e, x), keep) in estimate.iter().zip(exact).zip(include) {
        if *keep {
            err += (*e as f64 - *x as f64).powi(2);
            norm += (*x as f64).powi(2);
        }
    }
    (err / norm).sqrt()
}

fn mean_error(surface: &TestSurface, method: CurvatureMethod) -> f64 {
    let mesh = SurfaceMesh::new(&surface.positions, &surface.indices).expect("valid mesh");
    let curvature = mesh.curvature(method);
    for values in [
        &curvature.k1,
        &curvature.k2,
        &curvature.mean,
        &curvature.gauss,
    ] {
        assert!(values.iter().all(|v| v.is_finite()), "non-finite curvature");
    }
    let mean = mesh.scatter(&curvature.mean);
    let interior: Vec<bool> = surface.boundary.iter().map(|b| !b).collect();
    relative_rms(&mean, &surface.mean, &interior)
}

fn check(tessellation: Tessellation, columns: usize, noise: f64, tolerance: f64) {
    let mut failures = Vec::new();
    for surface in SURFACES {
        let mut mesh = tessellate(surface, columns, columns / 2, tessellation, 11);
        if noise > 0.0 {
            mesh = mesh.with_normal_noise(noise, 5);
        }
        let error = mean_error(&mesh, CurvatureMethod::default());
        println!(
            "{} {} noise {noise}: relative RMS error of H = {:.4} %",
            surface.name(),
            tessellation.name(),
            100.0 * error
        );
        // NaN counts as a failure too.
        let within = error <= tolerance;
        if !within {
            failures.push(format!("{}: {error:.5} > {tolerance}", surface.name()));
        }
    }
    assert!(failures.is_empty(), "{}: {failures:?}", tessellation.name());
}

#[test]
fn regular_tessellations_within_0_3_percent() {
    check(Tessellation::Regular, 256, 0.0, 0.003);
}

#[test]
fn jittered_and_random_diagonals_within_1_5_percent() {
    check(Tessellation::Jittered { amount: 0.5 }, 256, 0.0, 0.015);
    check(Tessellation::RandomDiagonals, 256, 0.0, 0.015);
}

#[test]
fn non_uniform_row_spacing_within_2_percent() {
    check(Tessellation::NonUniformRows, 256, 0.0, 0.02);
}

#[test]
fn slivers_within_1_percent() {
    check(Tessellation::Slivers, 256, 0.0, 0.01);
}

/// The 6:1 slivers against the best peer in `tools/peers/accuracy.py`'s run (docs/
/// curvature_results.md): the sliver cylinder's error is the input's f32 rounding, which
/// libigl's 5-ring quadric fit averages out (0.0155 %); 1.2 × that is its tolerance. The
/// others' best peer is the raw fits (sphere 0.030 %, torus 0.033 %, ellipsoid 0.225 %).
#[test]
fn slivers_at_most_1_2_times_the_best_peer() {
    let tolerances = [0.00036, 0.000186, 0.00039, 0.0027];
    let mut failures = Vec::new();
    for (surface, tolerance) in SURFACES.into_iter().zip(tolerances) {
        let mesh = tessellate(surface, 256, 128, Tessellation::Slivers, 11);
        let error = mean_error(&mesh, CurvatureMethod::default());
        println!("{} slivers: {:.4} %", surface.name(), 100.0 * error);
        // NaN fails too.
        let within = error <= tolerance;
        if !within {
            failures.push(format!("{}: {error:.6} > {tolerance}", surface.name()));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn normal_noise_of_8_percent_of_an_edge_within_20_percent() {
    check(Tessellation::Regular, 96, 0.08, 0.20);
}

#[test]
fn smoothing_beats_the_raw_estimator_where_tessellation_is_irregular() {
    // The reason the default exists: on jittered and noisy meshes the raw per-face fits are
    // noisy and the averaged estimate is at least twice as good (3-4x on noise).
    for surface in SURFACES {
        let jittered = tessellate(surface, 128, 64, Tessellation::Jittered { amount: 0.5 }, 3);
        let noisy =
            tessellate(surface, 96, 48, Tessellation::Regular, 3).with_normal_noise(0.08, 9);
        for mesh in [jittered, noisy] {
            let raw = mean_error(&mesh, CurvatureMethod::Rusinkiewicz);
            let smoothed = mean_error(&mesh, CurvatureMethod::Smoothed);
            println!("{}: raw {raw:.5} smoothed {smoothed:.5}", surface.name());
            if raw > 1e-4 {
                assert!(
                    smoothed * 2.0 < raw,
                    "{}: smoothed {smoothed} vs raw {raw}",
                    surface.name()
                );
            }
        }
    }
}

#[test]
fn error_converges_under_refinement() {
    // Noise-free regular meshes: doubling the resolution must cut the error at least 2.5×
    // (second order would be 4×) until it reaches float noise. That floor is set by the
    // per-face fits' f32 normals: 1.2e-5 for the raw fits on the 256-column sphere, 0.8e-5
    // for the default, so "float noise" is below 2e-5.
    for surface in SURFACES {
        let errors: Vec<f64> = [64, 128, 256]
            .iter()
            .map(|&n| {
                mean_error(
                    &tessellate(surface, n, n / 2, Tessellation::Regular, 1),
                    CurvatureMethod::default(),
                )
            })
            .collect();
        println!(
            "{} errors at 64/128/256 columns: {errors:?}",
            surface.name()
        );
        for pair in errors.windows(2) {
            assert!(
                pair[1] < 2e-5 || pair[1] * 2.5 < pair[0],
                "{}: {errors:?}",
                surface.name()
            );
        }
    }
}

#[test]
fn principal_curvatures_and_signs() {
    // k1 ≥ k2 everywhere, convex positive with outward normals, and the torus's saddle
    // region (inner equator) has negative Gaussian curvature.
    let torus = tessellate(SURFACES[2], 192, 96, Tessellation::Regular, 0);
    let mesh = SurfaceMesh::new(&torus.positions, &torus.indices).unwrap();
    let c = mesh.curvature(CurvatureMethod::default());
    let (k1, k2, gauss) = (
        mesh.scatter(&c.k1),
        mesh.scatter(&c.k2),
        mesh.scatter(&c.gauss),
    );
    for i in 0..k1.len() {
        assert!(k1[i] >= k2[i]);
        assert!((k1[i] - torus.k1[i]).abs() < 0.02 * torus.k1[i].abs().max(1.0));
        assert!((k2[i] - torus.k2[i]).abs() < 0.02 * torus.k1[i].abs().max(1.0));
        if torus.gauss[i].abs() > 0.5 {
            assert_eq!(gauss[i].signum(), torus.gauss[i].signum());
        }
    }
    // Principal directions: on the torus the k1 direction (tube) is perpendicular to the
    // ring direction z × p.
    let dir1 = mesh.scatter(&c.dir1);
    for (i, p) in torus.positions.iter().enumerate().step_by(97) {
        let ring = glam::Vec3::Z.cross(*p).normalize();
        assert!(
            dir1[i].dot(ring).abs() < 0.05,
            "vertex {i}: {}",
            dir1[i].dot(ring)
        );
    }
}

#[test]
fn comparators_run_and_are_finite() {
    let surface = tessellate(SURFACES[3], 128, 64, Tessellation::Regular, 0);
    for method in CurvatureMethod::ALL {
        let error = mean_error(&surface, method);
        println!("{}: {:.4} %", method.name(), 100.0 * error);
        // Every method is at least roughly right on a clean ellipsoid.
        assert!(error < 0.3, "{}: {error}", method.name());
    }
}
