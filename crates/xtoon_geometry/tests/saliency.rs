//! Mesh saliency: exact mode against a brute-force O(n²) reference of the definition, fast
//! mode against exact, invariances, hostile input and every shared mesh.

mod common;
mod shared_meshes;

use common::{hostile_sphere, rigidly_moved};
use shared_meshes::{shared_mesh_files, shared_meshes_dir};
use std::path::{Path, PathBuf};

use glam::{DVec3, Quat, Vec3};
use xtoon_geometry::compare::{spearman, top_fraction_iou};
use xtoon_geometry::shapes::{Surface, Tessellation, TestSurface, tessellate};
use xtoon_geometry::{
    CurvatureMethod, SaliencyBoundingBox, SaliencyCurvature, SaliencyError, SaliencyMode,
    SaliencyNormalization, SaliencyOptions, SurfaceMesh, mesh_saliency, saliency_epsilon,
};

// ---------------------------------------------------------------------------------------
// Brute-force reference, written straight from the definition (docs/saliency.md).

/// The reference result, with what it found on the way.
struct Reference {
    /// Saliency per surface vertex.
    saliency: Vec<f64>,
    /// Per scale: local maxima other than the global one (None: the map was flat).
    local_maxima: [Option<usize>; 5],
}

fn brute_force(mesh: &SurfaceMesh, curvature: &[f32], options: &SaliencyOptions) -> Reference {
    let epsilon = saliency_epsilon(mesh, options);
    let p = mesh.normalized_positions();
    let n = p.len();
    let active: Vec<usize> = (0..n).filter(|&v| !mesh.neighbors(v).is_empty()).collect();
    let c: Vec<f64> = curvature
        .iter()
        .map(|&h| {
            let h = if h.is_finite() { h as f64 } else { 0.0 };
            match options.curvature {
                SaliencyCurvature::SignedMean => h,
                SaliencyCurvature::AbsMean => h.abs(),
            }
        })
        .collect();
    let max_abs_c = active.iter().fold(0.0f64, |m, &v| m.max(c[v].abs()));
    // G(v, σ): Gaussian-weighted mean of C over every vertex closer than 2σ.
    let gaussian_mean = |v: usize, sigma: f64| {
        let (mut num, mut den) = (0.0, 0.0);
        for &x in &active {
            let d = p[x].distance(p[v]);
            if d < 2.0 * sigma {
                let w = (-d * d / (2.0 * sigma * sigma)).exp();
                num += w * c[x];
                den += w;
            }
        }
        num / den
    };
    let mut total = vec![0.0f64; n];
    let mut local_maxima = [None; 5];
    for (scale, k) in [2.0, 3.0, 4.0, 5.0, 6.0].into_iter().enumerate() {
        let sigma = k * epsilon;
        let mut s = vec![0.0f64; n];
        for &v in &active {
            s[v] = (gaussian_mean(v, sigma) - gaussian_mean(v, 2.0 * sigma)).abs();
        }
        let lo = active.iter().map(|&v| s[v]).fold(f64::INFINITY, f64::min);
        let hi = active
            .iter()
            .map(|&v| s[v])
            .fold(f64::NEG_INFINITY, f64::max);
        // A map whose range is below the f32 rounding of the curvature is flat.
        if hi - lo <= 1e-6 * max_abs_c {
            continue;
        }
        for &v in &active {
            s[v] = (s[v] - lo) / (hi - lo);
        }
        let global = *active
            .iter()
            .find(|&&v| s[v] == 1.0)
            .expect("the maximum normalizes to 1");
        let maxima: Vec<f64> = active
            .iter()
            // Neighbours within 1e-9 count as ties (equal up to rounding).
            .filter(|&&v| {
                v != global
                    && mesh
                        .neighbors(v)
                        .iter()
                        .all(|&w| s[w as usize] <= s[v] + 1e-9)
            })
            .map(|&v| s[v])
            .collect();
        let mean = if maxima.is_empty() {
            0.0
        } else {
            maxima.iter().sum::<f64>() / maxima.len() as f64
        };
        local_maxima[scale] = Some(maxima.len());
        for &v in &active {
            total[v] += (1.0 - mean).powi(2) * s[v];
        }
    }
    let lo = active
        .iter()
        .map(|&v| total[v])
        .fold(f64::INFINITY, f64::min);
    let hi = active
        .iter()
        .map(|&v| total[v])
        .fold(f64::NEG_INFINITY, f64::max);
    let mut saliency = vec![0.0; n];
    if hi > lo {
        for &v in &active {
            saliency[v] = (total[v] - lo) / (hi - lo);
        }
    }
    Reference {
        saliency,
        local_maxima,
    }
}

fn max_abs_difference(a: &[f32], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y).abs())
        .fold(0.0, f64::max)
}

/// A sphere with random smooth bumps and dents of several sizes (mean curvature of both
/// signs, no symmetry), displaced along the radius so seams stay welded.
fn bumpy_sphere(columns: usize, tessellation: Tessellation, seed: u64) -> TestSurface {
    let mut s = tessellate(
        Surface::Sphere { radius: 1.0 },
        columns,
        columns / 2,
        tessellation,
        seed,
    );
    let mut rng = xtoon_geometry::shapes::SplitMix64::new(seed ^ 0x5a11_e4c7);
    let bumps: Vec<(DVec3, f64, f64)> = (0..24)
        .map(|_| {
            let d = DVec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            let width = 0.08 + 0.3 * rng.uniform();
            let height = 0.25 * (rng.uniform() - 0.35) * width.sqrt();
            (d, width, height)
        })
        .collect();
    for p in &mut s.positions {
        let d = p.as_dvec3().normalize();
        let r = 1.0
            + bumps
                .iter()
                .map(|(c, w, h)| h * (-(d - *c).length_squared() / (2.0 * w * w)).exp())
                .sum::<f64>();
        *p = (d * r).as_vec3();
    }
    s
}

fn mesh_of(s: &TestSurface) -> SurfaceMesh {
    SurfaceMesh::new(&s.positions, &s.indices).expect("valid test mesh")
}

fn default_curvature(mesh: &SurfaceMesh) -> Vec<f32> {
    mesh.curvature(CurvatureMethod::default()).mean
}

fn exact() -> SaliencyOptions {
    SaliencyOptions::default()
}

/// Exact and fast, each under both normalizations.
fn every_mode() -> [SaliencyOptions; 4] {
    let shading = |o: SaliencyOptions| SaliencyOptions {
        normalization: SaliencyNormalization::Shading,
        ..o
    };
    [
        exact(),
        SaliencyOptions::fast(),
        shading(exact()),
        shading(SaliencyOptions::fast()),
    ]
}

fn shared_meshes() -> Option<PathBuf> {
    shared_meshes_dir("the shared-mesh checks")
}

fn load(path: &Path) -> (Vec<Vec3>, Vec<u32>) {
    let m =
        xtoon_geometry::io::load_mesh(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (m.positions, m.indices)
}

fn assert_unit_range(values: &[f32], what: &str) {
    for (i, v) in values.iter().enumerate() {
        assert!(
            v.is_finite() && (0.0..=1.0).contains(v),
            "{what}: vertex {i} has {v}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Exact mode is the definition

fn assert_matches_brute_force(
    mesh: &SurfaceMesh,
    curvature: &[f32],
    options: &SaliencyOptions,
    what: &str,
) -> Reference {
    let reference = brute_force(mesh, curvature, options);
    let fast_path = mesh_saliency(mesh, curvature, options).expect("valid input");
    let diff = max_abs_difference(&fast_path, &reference.saliency);
    println!(
        "{what}: max |exact - brute force| = {diff:.2e}, local maxima per scale {:?}",
        reference.local_maxima
    );
    assert!(
        diff <= 1e-5,
        "{what}: exact differs from the brute force by {diff}"
    );
    reference
}

#[test]
fn exact_equals_brute_force_on_small_meshes() {
    let bumpy = mesh_of(&bumpy_sphere(96, Tessellation::Jittered { amount: 0.5 }, 7));
    let c = default_curvature(&bumpy);
    let r = assert_matches_brute_force(&bumpy, &c, &exact(), "bumpy sphere");
    // The weights are really exercised: every scale has competing local maxima.
    assert!(
        r.local_maxima.iter().all(|m| m.is_some_and(|m| m > 1)),
        "{:?}",
        r.local_maxima
    );

    // Larger neighbourhoods (ε = 1 % of the diagonal), unsigned curvature, the
    // axis-aligned box.
    let wide = SaliencyOptions {
        epsilon: 0.01,
        curvature: SaliencyCurvature::AbsMean,
        bounding_box: SaliencyBoundingBox::AxisAligned,
        ..exact()
    };
    assert_matches_brute_force(&bumpy, &c, &wide, "bumpy sphere, wide, |H|");

    let torus = mesh_of(&tessellate(
        Surface::Torus {
            major: 1.0,
            minor: 0.4,
        },
        96,
        40,
        Tessellation::RandomDiagonals,
        3,
    ));
    let c = default_curvature(&torus);
    assert_matches_brute_force(
        &torus,
        &c,
        &SaliencyOptions {
            epsilon: 0.006,
            ..exact()
        },
        "torus",
    );

    // An arbitrary field on an ellipsoid: the definition does not care where C comes from.
    let ellipsoid = mesh_of(&tessellate(
        Surface::Ellipsoid {
            a: 1.0,
            b: 0.7,
            c: 0.45,
        },
        64,
        32,
        Tessellation::Jittered { amount: 0.4 },
        5,
    ));
    let mut rng = xtoon_geometry::shapes::SplitMix64::new(11);
    let noise: Vec<f32> = (0..ellipsoid.vertex_count())
        .map(|_| rng.normal() as f32)
        .collect();
    assert_matches_brute_force(
        &ellipsoid,
        &noise,
        &SaliencyOptions {
            epsilon: 0.008,
            ..exact()
        },
        "ellipsoid, noise",
    );

    if let Some(dir) = shared_meshes() {
        let (positions, indices) = load(&dir.join("spot_triangulated.obj"));
        let spot = SurfaceMesh::new(&positions, &indices).expect("spot");
        let c = default_curvature(&spot);
        assert_matches_brute_force(&spot, &c, &exact(), "spot");
    }
}

/// A wheel: a low cone whose apex is joined to every rim vertex, with all the curvature at
/// the apex. The apex is the global maximum of every scale map, and since it neighbours
/// every other vertex, no other vertex is a local maximum: m̄ = 0 for every scale.
#[test]
fn exact_equals_brute_force_with_a_single_local_maximum() {
    let spokes = 40;
    let mut positions = vec![Vec3::new(0.0, 0.0, 0.2)];
    for s in 0..spokes {
        let a = std::f32::consts::TAU * s as f32 / spokes as f32;
        // A little radial jitter, so rim vertices are not all alike.
        let r = 1.0 + 0.1 * (3.0 * a).sin();
        positions.push(Vec3::new(r * a.cos(), r * a.sin(), 0.0));
    }
    let indices: Vec<u32> = (0..spokes)
        .flat_map(|s| [0, 1 + s as u32, 1 + ((s + 1) % spokes) as u32])
        .collect();
    let mesh = SurfaceMesh::new(&positions, &indices).expect("wheel");
    let mut c = vec![0.0f32; mesh.vertex_count()];
    c[0] = 1.0;
    let options = SaliencyOptions {
        epsilon: 0.05,
        ..exact()
    };
    let r = assert_matches_brute_force(&mesh, &c, &options, "wheel");
    assert_eq!(
        r.local_maxima,
        [Some(0); 5],
        "the test needs one local maximum per scale"
    );
    let s = mesh_saliency(&mesh, &c, &options).expect("valid input");
    assert_eq!(s[0], 1.0, "the apex is the most salient vertex");
}

// ---------------------------------------------------------------------------------------
// Fast mode is faithful

fn assert_fast_agrees(mesh: &SurfaceMesh, what: &str) {
    let c = default_curvature(mesh);
    for normalization in SaliencyNormalization::ALL {
        let exact = SaliencyOptions {
            normalization,
            ..exact()
        };
        let fast = SaliencyOptions {
            normalization,
            ..SaliencyOptions::fast()
        };
        let exact = mesh_saliency(mesh, &c, &exact).expect("valid input");
        let fast = mesh_saliency(mesh, &c, &fast).expect("valid input");
        let (rho, iou) = (
            spearman(&exact, &fast),
            top_fraction_iou(&exact, &fast, 0.1),
        );
        let name = normalization.name();
        println!(
            "{what} ({} vertices, {name}): Spearman {rho:.4}, top-10% IoU {iou:.4}",
            mesh.vertex_count()
        );
        assert!(rho >= 0.97, "{what} ({name}): Spearman {rho}");
        assert!(iou >= 0.85, "{what} ({name}): top-10% IoU {iou}");
    }
}

#[test]
fn fast_agrees_with_exact_on_shared_meshes() {
    let Some(dir) = shared_meshes() else { return };
    for name in [
        "spot_triangulated.obj",
        "dancing_girl.obj",
        "nefertiti_lowres.obj",
        "koala.obj",
    ] {
        let (positions, indices) = load(&dir.join(name));
        let mesh = SurfaceMesh::new(&positions, &indices).expect(name);
        assert_fast_agrees(&mesh, name);
    }
}

#[test]
fn fast_agrees_with_exact_on_analytic_meshes() {
    // Dense (over a vertex per ε²), so fast mode clusters rather than sums exactly at
    // nearly every width.
    assert_fast_agrees(
        &mesh_of(&bumpy_sphere(640, Tessellation::Regular, 1)),
        "bumpy sphere",
    );
    assert_fast_agrees(
        &mesh_of(&bumpy_sphere(
            560,
            Tessellation::Jittered { amount: 0.6 },
            2,
        )),
        "bumpy sphere, jittered",
    );
    assert_fast_agrees(
        &mesh_of(&tessellate(
            Surface::Ellipsoid {
                a: 1.0,
                b: 0.6,
                c: 0.35,
            },
            600,
            300,
            Tessellation::RandomDiagonals,
            4,
        )),
        "ellipsoid",
    );
    assert_fast_agrees(
        &mesh_of(
            &tessellate(
                Surface::Torus {
                    major: 1.0,
                    minor: 0.45,
                },
                720,
                300,
                Tessellation::Regular,
                0,
            )
            .with_normal_noise(0.002, 9),
        ),
        "noisy torus",
    );
}

// ---------------------------------------------------------------------------------------
// Invariance

fn per_vertex(positions: &[Vec3], indices: &[u32], options: &SaliencyOptions) -> Vec<f32> {
    let mesh = SurfaceMesh::new(positions, indices).expect("valid mesh");
    mesh.scatter(&mesh.saliency(options).expect("valid options"))
}

fn max_difference(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn rigid_motion_and_uniform_scale_leave_saliency_unchanged() {
    let s = bumpy_sphere(160, Tessellation::Jittered { amount: 0.5 }, 3);
    let moved = rigidly_moved(&s.positions, [0.7, -1.3, 2.2], Vec3::new(4.0, -9.0, 2.5));
    // Rounding of the moved f32 positions perturbs the curvature slightly, which can tip
    // a near-tied vertex in or out of the local-maximum count: allow 0.2 % of the range.
    // Fast mode lays its lattice in the principal frame, so it is as invariant as exact.
    for (options, tolerance, what) in [
        (exact(), 2e-3, "exact"),
        (SaliencyOptions::fast(), 2e-3, "fast"),
    ] {
        let base = per_vertex(&s.positions, &s.indices, &options);
        let turned = per_vertex(&moved, &s.indices, &options);
        let d = max_difference(&base, &turned);
        println!("{what}: rigid motion changes saliency by at most {d:.2e}");
        assert!(
            d <= tolerance,
            "{what}: rigid motion changed saliency by {d}"
        );
        assert!(spearman(&base, &turned) >= 0.999, "{what}");
        for scale in [1e-6f32, 1e-3, 40.0, 1e12] {
            let scaled: Vec<Vec3> = s.positions.iter().map(|p| *p * scale).collect();
            let d = max_difference(&base, &per_vertex(&scaled, &s.indices, &options));
            println!("{what}: scale {scale:e} changes saliency by at most {d:.2e}");
            assert!(
                d <= tolerance,
                "{what}: scale {scale} changed saliency by {d}"
            );
        }
    }
}

#[test]
fn principal_box_turns_with_the_model() {
    let axis_aligned = SaliencyOptions {
        bounding_box: SaliencyBoundingBox::AxisAligned,
        ..exact()
    };
    // Posed along its principal axes, the principal box is the axis-aligned box.
    let ellipsoid = tessellate(
        Surface::Ellipsoid {
            a: 1.0,
            b: 0.6,
            c: 0.35,
        },
        64,
        32,
        Tessellation::Regular,
        0,
    );
    let mesh = mesh_of(&ellipsoid);
    assert_eq!(saliency_epsilon(&mesh, &axis_aligned), 0.003);
    let principal = saliency_epsilon(&mesh, &exact());
    assert!((principal - 0.003).abs() < 1e-9, "{principal}");
    // Turned, a torus's axis-aligned box grows, but ε in the model's own units stays put.
    let torus = tessellate(
        Surface::Torus {
            major: 1.0,
            minor: 0.35,
        },
        96,
        32,
        Tessellation::Regular,
        0,
    );
    let rotation = Quat::from_euler(glam::EulerRot::XYZ, 0.5, 0.9, -0.4);
    let turned: Vec<Vec3> = torus.positions.iter().map(|p| rotation * *p).collect();
    let (before, after) = (
        mesh_of(&torus),
        SurfaceMesh::new(&turned, &torus.indices).expect("valid mesh"),
    );
    let in_model_units = |m: &SurfaceMesh, o: &SaliencyOptions| saliency_epsilon(m, o) * m.scale();
    let ratio = in_model_units(&after, &exact()) / in_model_units(&before, &exact());
    // The torus's two in-plane principal axes have equal variance, so rounding may turn
    // the box within that plane; the box of a 96-gon changes by at most 1 − cos(π/96) ≈
    // 5.4e-4 under such a turn, far below the axis-aligned box's growth checked next.
    assert!((ratio - 1.0).abs() < 1e-3, "principal ε changed by {ratio}");
    let ratio = in_model_units(&after, &axis_aligned) / in_model_units(&before, &axis_aligned);
    assert!(ratio > 1.02, "the axis-aligned box should grow: {ratio}");
}

#[test]
fn triangle_soup_and_welded_input_give_identical_results() {
    let s = bumpy_sphere(96, Tessellation::RandomDiagonals, 4);
    let soup = s.to_soup();
    assert_eq!(soup.positions.len(), s.indices.len());
    for options in [exact(), SaliencyOptions::fast()] {
        let welded = per_vertex(&s.positions, &s.indices, &options);
        let from_soup = per_vertex(&soup.positions, &soup.indices, &options);
        let expected: Vec<f32> = s.indices.iter().map(|&i| welded[i as usize]).collect();
        let d = max_difference(&from_soup, &expected);
        // The soup numbers its welded vertices in another order (below 32,768 vertices the
        // input's order is kept), so faces, sorted by corner, and the sums over them come in
        // another order: f32 rounding, a few ulps of the [0, 1] range.
        assert!(
            d <= 1e-5,
            "{:?}: soup differs from welded by {d}",
            options.mode
        );
    }
    if let Some(dir) = shared_meshes() {
        // fox.obj is stored as a soup; rebuild it indexed and compare.
        let (positions, indices) = load(&dir.join("fox.obj"));
        let mesh = SurfaceMesh::new(&positions, &indices).expect("fox");
        let welded_positions: Vec<Vec3> = mesh
            .normalized_positions()
            .iter()
            .map(|p| p.as_vec3())
            .collect();
        let welded_indices: Vec<u32> = mesh.faces().iter().flatten().copied().collect();
        let soup_result = per_vertex(&positions, &indices, &exact());
        let welded = per_vertex(&welded_positions, &welded_indices, &exact());
        let expected = mesh.scatter(&welded);
        let d = max_difference(&soup_result, &expected);
        assert!(d <= 1e-4, "fox: soup differs from welded by {d}");
    }
}

// ---------------------------------------------------------------------------------------
// Robustness

#[test]
fn every_shared_mesh_gives_finite_saliency_in_unit_range() {
    let Some(dir) = shared_meshes() else { return };
    let files = shared_mesh_files(&dir);
    assert!(
        files.len() >= 12,
        "expected the 12 shared meshes, found {}",
        files.len()
    );
    for path in files {
        let (positions, indices) = load(&path);
        let mesh = SurfaceMesh::new(&positions, &indices).expect("usable mesh");
        for options in every_mode() {
            let s = mesh.saliency(&options).expect("valid options");
            assert_unit_range(&s, &path.display().to_string());
            // Real shapes have structure: the result is not flat.
            assert_eq!(
                s.iter().fold(0.0f32, |m, &v| m.max(v)),
                1.0,
                "{}",
                path.display()
            );
        }
    }
}

#[test]
fn hostile_meshes_give_finite_saliency_in_unit_range() {
    let (positions, indices) = hostile_sphere(96, 48);
    for scale in [1.0f32, 1e-12, 1e20] {
        let scaled: Vec<Vec3> = positions.iter().map(|p| *p * scale).collect();
        let mesh = SurfaceMesh::new(&scaled, &indices).expect("damaged but usable");
        for options in every_mode() {
            let s = mesh.saliency(&options).expect("valid options");
            assert_unit_range(&s, &format!("hostile sphere ×{scale}"));
            // Isolated vertices take no part.
            let isolated = mesh.original_to_surface()[positions.len() - 1] as usize;
            assert_eq!(s[isolated], 0.0);
        }
        // The brute force agrees on the damaged mesh too (isolated vertices excluded).
        if scale == 1.0 {
            let c = default_curvature(&mesh);
            assert_matches_brute_force(&mesh, &c, &exact(), "hostile sphere");
        }
    }

    // A single triangle, a flat patch and a sphere: no structure, so all zeros.
    let triangle = SurfaceMesh::new(&[Vec3::ZERO, Vec3::X, Vec3::Y], &[0, 1, 2]).expect("triangle");
    let flat = tessellate(
        Surface::Cylinder {
            radius: 1.0,
            length: 1.0,
        },
        64,
        8,
        Tessellation::Regular,
        0,
    );
    let flat = mesh_of(&flat);
    for options in every_mode() {
        assert_eq!(triangle.saliency(&options).expect("valid"), vec![0.0; 3]);
        let zeros = vec![0.0f32; flat.vertex_count()];
        assert_eq!(
            mesh_saliency(&flat, &zeros, &options).expect("valid"),
            zeros
        );
        let constant = vec![2.5f32; flat.vertex_count()];
        assert_eq!(
            mesh_saliency(&flat, &constant, &options).expect("valid"),
            zeros
        );
    }

    // Non-finite and extreme curvature values.
    let mesh = mesh_of(&bumpy_sphere(64, Tessellation::Regular, 5));
    let mut c = default_curvature(&mesh);
    c[3] = f32::NAN;
    c[7] = f32::INFINITY;
    c[9] = f32::NEG_INFINITY;
    c[11] = f32::MAX;
    c[12] = -f32::MAX;
    for options in every_mode() {
        let s = mesh_saliency(&mesh, &c, &options).expect("valid input");
        assert_unit_range(&s, "extreme curvature");
    }
    // The extremes of the accepted parameters.
    let c = default_curvature(&mesh);
    for (epsilon, cells_per_sigma) in [(1e-5, 16.0), (1e-5, 1.0), (0.05, 1.0), (0.05, 16.0)] {
        for mode in [SaliencyMode::Exact, SaliencyMode::Fast { cells_per_sigma }] {
            let options = SaliencyOptions {
                epsilon,
                mode,
                ..exact()
            };
            let s = mesh_saliency(&mesh, &c, &options).expect("valid input");
            assert_unit_range(&s, &format!("epsilon {epsilon}, {mode:?}"));
        }
    }
}

#[test]
fn invalid_input_gives_typed_errors() {
    let mesh = mesh_of(&bumpy_sphere(32, Tessellation::Regular, 6));
    let c = default_curvature(&mesh);
    assert_eq!(
        mesh_saliency(&mesh, &c[1..], &exact()),
        Err(SaliencyError::CurvatureLength {
            expected: mesh.vertex_count(),
            found: mesh.vertex_count() - 1
        })
    );
    for epsilon in [0.0, -0.003, 1e-7, 0.5, f64::NAN, f64::INFINITY] {
        let options = SaliencyOptions { epsilon, ..exact() };
        assert!(matches!(
            mesh_saliency(&mesh, &c, &options),
            Err(SaliencyError::InvalidEpsilon(_))
        ));
    }
    for cells_per_sigma in [0.0, 0.5, 17.0, f64::NAN] {
        for mode in [
            SaliencyMode::Fast { cells_per_sigma },
            SaliencyMode::Auto { cells_per_sigma },
        ] {
            let options = SaliencyOptions { mode, ..exact() };
            assert!(matches!(
                mesh_saliency(&mesh, &c, &options),
                Err(SaliencyError::InvalidCellsPerSigma(_))
            ));
        }
    }
    let message = SaliencyError::CurvatureLength {
        expected: 3,
        found: 2,
    }
    .to_string();
    assert!(message.contains("3") && message.contains("2"), "{message}");
}

// ---------------------------------------------------------------------------------------
// Options

#[test]
fn options_select_what_they_say() {
    let mesh = mesh_of(&bumpy_sphere(128, Tessellation::Regular, 8));
    let c = default_curvature(&mesh);
    // The convenience method uses the default curvature estimator.
    assert_eq!(mesh.saliency(&exact()), mesh_saliency(&mesh, &c, &exact()));
    // The centre-surround difference is blind to the sign of C …
    let negated: Vec<f32> = c.iter().map(|h| -h).collect();
    let signed = mesh_saliency(&mesh, &c, &exact()).expect("valid");
    assert!(
        max_difference(
            &signed,
            &mesh_saliency(&mesh, &negated, &exact()).expect("valid")
        ) < 1e-6
    );
    // … but not to folding negative C onto positive: a fat torus is saddle-shaped (H < 0)
    // around its hole.
    let fat = mesh_of(&tessellate(
        Surface::Torus {
            major: 1.0,
            minor: 0.6,
        },
        160,
        100,
        Tessellation::Jittered { amount: 0.3 },
        1,
    ));
    let h = default_curvature(&fat);
    assert!(h.iter().filter(|&&h| h < 0.0).count() > fat.vertex_count() / 10);
    let unsigned = SaliencyOptions {
        curvature: SaliencyCurvature::AbsMean,
        ..exact()
    };
    let (a, b) = (
        fat.saliency(&exact()).expect("valid"),
        fat.saliency(&unsigned).expect("valid"),
    );
    assert!(max_difference(&a, &b) > 0.1, "{}", max_difference(&a, &b));
    // Where C is positive everywhere the two agree.
    let positive: Vec<f32> = c.iter().map(|h| h.abs() + 1.0).collect();
    let a = mesh_saliency(&mesh, &positive, &exact()).expect("valid");
    let b = mesh_saliency(&mesh, &positive, &unsigned).expect("valid");
    assert_eq!(a, b);
    // The fast-mode knob: more cells per σ, closer to exact.
    let quality = |q: f64| {
        let o = SaliencyOptions {
            mode: SaliencyMode::Fast { cells_per_sigma: q },
            ..exact()
        };
        spearman(&signed, &mesh_saliency(&mesh, &c, &o).expect("valid"))
    };
    let (coarse, fine) = (quality(1.0), quality(6.0));
    assert!(fine > coarse && fine > 0.99, "{coarse} vs {fine}");
    // Auto picks exact on a coarse mesh and fast on a dense one.
    let auto = SaliencyOptions::auto();
    assert_eq!(
        mesh_saliency(&mesh, &c, &auto),
        mesh_saliency(&mesh, &c, &exact())
    );
    let dense = mesh_of(&bumpy_sphere(480, Tessellation::Regular, 8));
    let h = default_curvature(&dense);
    assert_eq!(
        mesh_saliency(&dense, &h, &auto),
        mesh_saliency(&dense, &h, &SaliencyOptions::fast())
    );
    // Repeated runs (parallel) give identical results.
    assert_eq!(signed, mesh_saliency(&mesh, &c, &exact()).expect("valid"));
}

// ---------------------------------------------------------------------------------------
// Shading normalization

/// Connected components of the surface (by shared vertices): one label per surface vertex.
fn components(mesh: &SurfaceMesh) -> Vec<u32> {
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            parent[v as usize] = parent[parent[v as usize] as usize];
            v = parent[v as usize];
        }
        v
    }
    let mut parent: Vec<u32> = (0..mesh.vertex_count() as u32).collect();
    for face in mesh.faces() {
        for &other in &face[1..] {
            let (a, b) = (root(&mut parent, face[0]), root(&mut parent, other));
            parent[a as usize] = b;
        }
    }
    (0..mesh.vertex_count() as u32)
        .map(|v| root(&mut parent, v))
        .collect()
}

fn fraction_above(values: &[f32], threshold: f32) -> f64 {
    values.iter().filter(|&&v| v > threshold).count() as f64 / values.len() as f64
}

/// The vertices at or above the 90th percentile.
fn top_decile(values: &[f32]) -> Vec<usize> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f32::total_cmp);
    let threshold = sorted[(sorted.len() - 1) * 9 / 10];
    (0..values.len())
        .filter(|&v| values[v] >= threshold)
        .collect()
}

#[test]
fn shading_normalization_survives_one_outlier_vertex() {
    // One vertex with a curvature 10⁶ times the rest, as a near-degenerate part of a game
    // asset produces: raw saliency collapses around it, shading keeps what was salient.
    let mesh = mesh_of(&bumpy_sphere(
        96,
        Tessellation::Jittered { amount: 0.3 },
        11,
    ));
    let clean = default_curvature(&mesh);
    let mut spiked = clean.clone();
    let peak = clean.iter().fold(0.0f32, |m, c| m.max(c.abs()));
    spiked[17] = 1e6 * peak;
    for mode in [SaliencyMode::Exact, SaliencyMode::FAST] {
        let raw = |c: &[f32]| {
            let o = SaliencyOptions { mode, ..exact() };
            mesh_saliency(&mesh, c, &o).expect("valid input")
        };
        let shaded = |c: &[f32]| {
            let o = SaliencyOptions {
                mode,
                ..SaliencyOptions::shading()
            };
            mesh_saliency(&mesh, c, &o).expect("valid input")
        };
        let (raw_clean, raw_spiked) = (raw(&clean), raw(&spiked));
        let (shaded_clean, shaded_spiked) = (shaded(&clean), shaded(&spiked));
        let raw_iou = top_fraction_iou(&raw_clean, &raw_spiked, 0.1);
        let shaded_iou = top_fraction_iou(&shaded_clean, &shaded_spiked, 0.1);
        println!(
            "{mode:?}: above 0.1, raw {:.3} -> {:.3}, shading {:.3} -> {:.3}; top-10% IoU with \
             the clean mesh: raw {raw_iou:.3}, shading {shaded_iou:.3}",
            fraction_above(&raw_clean, 0.1),
            fraction_above(&raw_spiked, 0.1),
            fraction_above(&shaded_clean, 0.1),
            fraction_above(&shaded_spiked, 0.1),
        );
        assert!(
            fraction_above(&raw_spiked, 0.1) < 0.05,
            "{mode:?}: the outlier no longer dominates raw saliency; the test lost its point"
        );
        assert!(
            fraction_above(&shaded_spiked, 0.1) >= 0.8 * fraction_above(&shaded_clean, 0.1),
            "{mode:?}: the outlier collapsed the shading saliency"
        );
        assert!(shaded_iou >= 0.8, "{mode:?}: top-10% IoU {shaded_iou}");
        assert_unit_range(&shaded_spiked, "spiked");
        assert_eq!(shaded_spiked.iter().fold(0.0f32, |m, &v| m.max(v)), 1.0);
    }
}

#[test]
fn shading_normalization_keeps_the_order_of_the_definition_without_outliers() {
    // Smooth analytic curvature has no outliers beyond the fence, so shading is raw divided
    // by its 99th percentile: the same order, values only larger.
    let mesh = mesh_of(&bumpy_sphere(64, Tessellation::Regular, 3));
    let c = default_curvature(&mesh);
    let raw = mesh_saliency(&mesh, &c, &exact()).expect("valid");
    let shaded = mesh_saliency(
        &mesh,
        &c,
        &SaliencyOptions {
            mode: SaliencyMode::Exact,
            ..SaliencyOptions::shading()
        },
    )
    .expect("valid");
    let mut sorted = raw.clone();
    sorted.sort_by(f32::total_cmp);
    let p99 = sorted[(sorted.len() - 1) * 99 / 100];
    for (r, s) in raw.iter().zip(&shaded) {
        let expected = (r / p99).min(1.0);
        assert!(
            (s - expected).abs() <= 1e-5,
            "raw {r}: shading {s}, expected {expected}"
        );
    }
}

#[test]
fn shading_saliency_spreads_over_the_car_and_its_parts() {
    let Some(dir) = shared_meshes() else { return };
    let (positions, indices) = load(&dir.join("lamborghini_huracan_gt3.obj"));
    let mesh = SurfaceMesh::new(&positions, &indices).expect("car");
    let c = default_curvature(&mesh);
    let raw = mesh_saliency(&mesh, &c, &SaliencyOptions::auto()).expect("valid");
    let shaded = mesh_saliency(&mesh, &c, &SaliencyOptions::shading()).expect("valid");
    let above = fraction_above(&shaded, 0.1);
    println!(
        "car: above 0.1, raw {:.4}, shading {above:.4}",
        fraction_above(&raw, 0.1)
    );
    assert_unit_range(&shaded, "car");
    assert!(
        above >= 0.10,
        "only {above} of the car's vertices above 0.1"
    );

    // The most salient decile lies on many parts, not on one.
    let labels = components(&mesh);
    let top = top_decile(&shaded);
    let mut per_part = std::collections::HashMap::<u32, usize>::new();
    for &v in &top {
        *per_part.entry(labels[v]).or_default() += 1;
    }
    let largest = per_part.values().max().copied().unwrap_or(0) as f64 / top.len() as f64;
    let substantial = per_part
        .values()
        .filter(|&&n| n as f64 >= 0.02 * top.len() as f64)
        .count();
    println!(
        "car: top decile on {} parts, {substantial} with at least 2 % of it, the largest {:.1} %",
        per_part.len(),
        100.0 * largest
    );
    assert!(
        substantial >= 5,
        "top decile on {substantial} substantial parts"
    );
    assert!(largest <= 0.5, "one part holds {largest} of the top decile");
}

#[test]
fn shading_normalization_changes_the_spread_not_what_is_salient() {
    let Some(dir) = shared_meshes() else { return };
    for name in ["nefertiti_lowres", "spot_triangulated", "dancing_girl"] {
        let (positions, indices) = load(&dir.join(format!("{name}.obj")));
        let mesh = SurfaceMesh::new(&positions, &indices).expect(name);
        let c = default_curvature(&mesh);
        let raw = mesh_saliency(&mesh, &c, &SaliencyOptions::auto()).expect("valid");
        let shaded = mesh_saliency(&mesh, &c, &SaliencyOptions::shading()).expect("valid");
        let iou = top_fraction_iou(&raw, &shaded, 0.1);
        println!(
            "{name}: top-10% IoU shading/raw {iou:.3}; above 0.1 raw {:.3}, shading {:.3}",
            fraction_above(&raw, 0.1),
            fraction_above(&shaded, 0.1)
        );
        assert!(iou >= 0.6, "{name}: top-10% IoU {iou}");
        assert!(fraction_above(&shaded, 0.1) >= fraction_above(&raw, 0.1));
    }
}

#[test]
fn saliency_is_bit_identical_for_any_thread_count() {
    // Baked files and tests must not depend on the machine's core count.
    let mesh = mesh_of(&bumpy_sphere(
        160,
        Tessellation::Jittered { amount: 0.4 },
        13,
    ));
    let c = default_curvature(&mesh);
    for options in every_mode() {
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a thread pool")
                .install(|| mesh_saliency(&mesh, &c, &options).expect("valid input"))
        };
        let one = run(1);
        for threads in [2, 3] {
            let many = run(threads);
            let same = one
                .iter()
                .zip(&many)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(
                same,
                "{:?}, {:?}: 1 and {threads} threads differ",
                options.mode, options.normalization
            );
        }
    }
}
