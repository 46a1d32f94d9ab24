//! Invariances, hostile input and real meshes for the curvature estimators.

mod common;
mod shared_meshes;

use common::{hostile_sphere, rigidly_moved};
use shared_meshes::{shared_mesh_files, shared_meshes_dir};
use std::path::PathBuf;

use glam::Vec3;
use xtoon_geometry::shapes::{Surface, Tessellation, tessellate};
use xtoon_geometry::{Curvature, CurvatureMethod, GeometryError, SurfaceMesh};

fn curvature_per_vertex(positions: &[Vec3], indices: &[u32], method: CurvatureMethod) -> Curvature {
    let mesh = SurfaceMesh::new(positions, indices).expect("valid mesh");
    let c = mesh.curvature(method);
    Curvature {
        k1: mesh.scatter(&c.k1),
        k2: mesh.scatter(&c.k2),
        mean: mesh.scatter(&c.mean),
        gauss: mesh.scatter(&c.gauss),
        dir1: mesh.scatter(&c.dir1),
        dir2: mesh.scatter(&c.dir2),
    }
}

fn assert_all_finite(c: &Curvature) {
    for values in [&c.k1, &c.k2, &c.mean, &c.gauss] {
        assert!(values.iter().all(|v| v.is_finite()));
    }
    for dirs in [&c.dir1, &c.dir2] {
        assert!(dirs.iter().all(|d| d.is_finite()));
    }
}

fn assert_close(a: &[f32], b: &[f32], relative: f32, what: &str) {
    let scale = b
        .iter()
        .fold(0f32, |m, v| m.max(v.abs()))
        .max(f32::MIN_POSITIVE);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= relative * scale,
            "{what}: vertex {i}: {x} vs {y}"
        );
    }
}

fn torus() -> xtoon_geometry::shapes::TestSurface {
    tessellate(
        Surface::Torus {
            major: 1.0,
            minor: 0.35,
        },
        64,
        32,
        Tessellation::Jittered { amount: 0.5 },
        2,
    )
}

#[test]
fn rigid_motion_leaves_curvature_unchanged() {
    let s = torus();
    let base = curvature_per_vertex(&s.positions, &s.indices, CurvatureMethod::default());
    let moved = rigidly_moved(&s.positions, [0.3, -1.1, 2.0], Vec3::new(5.0, -3.0, 12.0));
    for method in CurvatureMethod::ALL {
        let a = curvature_per_vertex(&s.positions, &s.indices, method);
        let b = curvature_per_vertex(&moved, &s.indices, method);
        assert_close(&b.mean, &a.mean, 2e-3, method.name());
        assert_close(&b.gauss, &a.gauss, 2e-3, method.name());
    }
    assert_all_finite(&base);
}

#[test]
fn uniform_scale_scales_curvature_inversely() {
    let s = torus();
    let base = curvature_per_vertex(&s.positions, &s.indices, CurvatureMethod::default());
    for scale in [1e-12f32, 1e-3, 7.5, 1e20] {
        let scaled: Vec<Vec3> = s.positions.iter().map(|p| *p * scale).collect();
        let c = curvature_per_vertex(&scaled, &s.indices, CurvatureMethod::default());
        assert_all_finite(&c);
        let rescaled: Vec<f32> = c.mean.iter().map(|h| h * scale).collect();
        assert_close(&rescaled, &base.mean, 1e-3, &format!("scale {scale}"));
        let rescaled_k: Vec<f32> = c.gauss.iter().map(|k| k * scale * scale).collect();
        assert_close(&rescaled_k, &base.gauss, 1e-3, &format!("scale {scale}"));
    }
}

#[test]
fn vertex_order_and_triangle_soup_give_the_same_per_position_result() {
    let s = torus();
    let base = curvature_per_vertex(&s.positions, &s.indices, CurvatureMethod::default());

    // Reverse the vertex order.
    let n = s.positions.len() as u32;
    let reversed: Vec<Vec3> = s.positions.iter().rev().copied().collect();
    let remapped: Vec<u32> = s.indices.iter().map(|i| n - 1 - i).collect();
    let c = curvature_per_vertex(&reversed, &remapped, CurvatureMethod::default());
    let back: Vec<f32> = (0..n as usize)
        .map(|i| c.mean[n as usize - 1 - i])
        .collect();
    assert_close(&back, &base.mean, 1e-5, "reversed order");

    // Unindexed soup: every corner its own vertex, welded back by position.
    let soup = s.to_soup();
    let c = curvature_per_vertex(&soup.positions, &soup.indices, CurvatureMethod::default());
    let expected: Vec<f32> = s.indices.iter().map(|&i| base.mean[i as usize]).collect();
    assert_close(&c.mean, &expected, 1e-5, "soup");
}

#[test]
fn invalid_input_gives_typed_errors() {
    let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
    assert_eq!(
        SurfaceMesh::new(&tri, &[0, 1]).unwrap_err(),
        GeometryError::NotTriangles { len: 2 }
    );
    assert_eq!(
        SurfaceMesh::new(&tri, &[]).unwrap_err(),
        GeometryError::NoTriangles
    );
    assert!(matches!(
        SurfaceMesh::new(&tri, &[0, 1, 3]).unwrap_err(),
        GeometryError::IndexOutOfRange {
            triangle: 0,
            index: 3,
            ..
        }
    ));
    let nan = [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y];
    assert!(matches!(
        SurfaceMesh::new(&nan, &[0, 1, 2]).unwrap_err(),
        GeometryError::NonFinitePosition { vertex: 1, .. }
    ));
    let inf = [Vec3::ZERO, Vec3::X, Vec3::splat(f32::INFINITY)];
    assert!(SurfaceMesh::new(&inf, &[0, 1, 2]).is_err());
    // Only degenerate triangles: a repeated vertex and a collinear triple.
    let line = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
    assert_eq!(
        SurfaceMesh::new(&line, &[0, 0, 1, 0, 1, 2]).unwrap_err(),
        GeometryError::AllTrianglesDegenerate { triangles: 2 }
    );
    // Every error says what is wrong in words.
    assert!(
        GeometryError::NoTriangles
            .to_string()
            .contains("no triangles"),
        "{}",
        GeometryError::NoTriangles
    );
}

#[test]
fn hostile_input_gives_finite_output_for_every_method() {
    let (positions, indices) = hostile_sphere(48, 24);
    let mesh = SurfaceMesh::new(&positions, &indices).expect("damaged but usable");
    assert!(
        mesh.dropped_face_count() >= 3,
        "{}",
        mesh.dropped_face_count()
    );
    assert!(mesh.boundary_vertices().iter().any(|b| *b));
    for method in CurvatureMethod::ALL {
        let c = curvature_per_vertex(&positions, &indices, method);
        assert_all_finite(&c);
        // Isolated vertices get zero curvature.
        let last = positions.len() - 1;
        assert_eq!(c.mean[last], 0.0, "{}", method.name());
    }
    // Away from the damage, the default estimate is still close to the sphere's 1.
    let c = curvature_per_vertex(&positions, &indices, CurvatureMethod::default());
    let near_one = c.mean[200..400]
        .iter()
        .filter(|h| (**h - 1.0).abs() < 0.05)
        .count();
    assert!(near_one > 180, "{near_one} of 200");
}

#[test]
fn tiny_and_huge_coordinates() {
    let (positions, indices) = hostile_sphere(48, 24);
    for scale in [1e-12f32, 1e20] {
        let scaled: Vec<Vec3> = positions.iter().map(|p| *p * scale).collect();
        for method in CurvatureMethod::ALL {
            assert_all_finite(&curvature_per_vertex(&scaled, &indices, method));
        }
    }
}

#[test]
fn single_triangle_and_flat_patch() {
    let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let c = curvature_per_vertex(&tri, &[0, 1, 2], CurvatureMethod::default());
    assert_all_finite(&c);
    assert!(c.mean.iter().all(|h| h.abs() < 1e-6));
    // A flat grid has zero curvature everywhere, boundary included.
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for j in 0..10 {
        for i in 0..10 {
            positions.push(Vec3::new(i as f32, j as f32 * 0.7, 0.0));
        }
    }
    for j in 0..9u32 {
        for i in 0..9u32 {
            let a = j * 10 + i;
            indices.extend_from_slice(&[a, a + 1, a + 11, a, a + 11, a + 10]);
        }
    }
    for method in CurvatureMethod::ALL {
        let c = curvature_per_vertex(&positions, &indices, method);
        assert!(c.mean.iter().all(|h| h.abs() < 1e-4), "{}", method.name());
    }
}

fn shared_meshes() -> Option<PathBuf> {
    shared_meshes_dir("the shared-mesh checks")
}

#[test]
fn every_shared_mesh_analyzes_to_finite_values() {
    let Some(dir) = shared_meshes() else { return };
    let mut seen = 0;
    for path in shared_mesh_files(&dir) {
        let loaded = xtoon_geometry::io::load_mesh(&path).expect("shared meshes load");
        let mesh = SurfaceMesh::new(&loaded.positions, &loaded.indices).expect("usable");
        for method in CurvatureMethod::ALL {
            let c = mesh.curvature(method);
            assert_all_finite(&c);
            assert_eq!(mesh.scatter(&c.mean).len(), loaded.positions.len());
        }
        println!(
            "{}: {} vertices -> {} surface vertices, {} faces kept, {} dropped",
            path.display(),
            loaded.positions.len(),
            mesh.vertex_count(),
            mesh.face_count(),
            mesh.dropped_face_count()
        );
        seen += 1;
    }
    assert!(seen >= 12, "expected the 12 shared meshes, found {seen}");
}

#[test]
fn welding_joins_seams_and_soups() {
    // The teapot STL is a soup: 28,314 corners weld to 4,719 vertices (shared/meshes README).
    let Some(dir) = shared_meshes() else { return };
    let loaded = xtoon_geometry::io::load_mesh(&dir.join("utah_teapot_solid.stl")).unwrap();
    let mesh = SurfaceMesh::new(&loaded.positions, &loaded.indices).unwrap();
    assert_eq!(loaded.positions.len(), 28_314);
    assert_eq!(mesh.vertex_count(), 4_719);
    assert!(
        !mesh.boundary_vertices().iter().any(|b| *b),
        "welded teapot is closed"
    );
}

#[test]
fn gallery_shapes_are_closed_and_have_the_expected_curvature_sign() {
    use xtoon_geometry::shapes::{cow_blob, sculpted_head, torus_knot};
    for (name, shape) in [
        ("head", sculpted_head(24)),
        ("cow", cow_blob(24)),
        ("knot", torus_knot(2, 3, 0.18, 192, 24)),
    ] {
        let mesh = SurfaceMesh::new(&shape.positions, &shape.indices).expect(name);
        assert!(
            !mesh.boundary_vertices().iter().any(|b| *b),
            "{name} has a boundary"
        );
        let c = mesh.curvature(CurvatureMethod::default());
        assert_all_finite(&c);
        // Mostly convex with outward normals: the median mean curvature is positive.
        let mut mean = c.mean.clone();
        mean.sort_by(f32::total_cmp);
        assert!(
            mean[mean.len() / 2] > 0.0,
            "{name}: median H {}",
            mean[mean.len() / 2]
        );
        // Features exist: saddles (around eye sockets and legs, the knot's inner side).
        let saddles = c.gauss.iter().filter(|k| **k < 0.0).count();
        assert!(
            saddles * 20 > c.gauss.len(),
            "{name}: only {saddles} saddle vertices"
        );
    }
}

/// Every vertex's 1-ring and boundary flag against a direct count over the faces, on a mesh
/// large enough to be reordered and built in several chunks, with open boundaries (a
/// cylinder's rims and a hole), a non-manifold fin and a high-valence fan.
#[test]
fn rings_and_boundary_flags_match_a_direct_count() {
    // A hole: every tenth triangle of one band dropped.
    let (mut positions, mut indices) = xtoon_geometry::shapes::holed_cylinder(7);
    // A fin: a third face on an interior edge, to a new vertex off the surface.
    let (a, b) = (indices[3 * 50_000], indices[3 * 50_000 + 1]);
    positions.push(Vec3::new(0.0, 0.0, 0.0));
    indices.extend([a, b, positions.len() as u32 - 1]);
    // A fan of 40 triangles around one new vertex.
    let centre = positions.len() as u32;
    positions.push(Vec3::new(2.0, 0.0, 0.0));
    for k in 0..40 {
        let angle = |k: u32| std::f32::consts::TAU * k as f32 / 40.0;
        positions.push(Vec3::new(2.0, angle(k).cos(), angle(k).sin()));
        let (this, next) = (centre + 1 + k, centre + 1 + (k + 1) % 40);
        indices.extend([centre, this, next]);
    }
    let mesh = SurfaceMesh::new(&positions, &indices).expect("valid mesh");
    assert!(mesh.vertex_count() > 2 * 32_768);

    let n = mesh.vertex_count();
    let mut rings: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut edges: std::collections::HashMap<(u32, u32), u32> = Default::default();
    for f in mesh.faces() {
        for c in 0..3 {
            let (v, w) = (f[c], f[(c + 1) % 3]);
            rings[v as usize].push(w);
            rings[w as usize].push(v);
            *edges.entry((v.min(w), v.max(w))).or_default() += 1;
        }
    }
    let mut expected_boundary = vec![false; n];
    for (&(v, w), &count) in &edges {
        if count != 2 {
            expected_boundary[v as usize] = true;
            expected_boundary[w as usize] = true;
        }
    }
    for (v, ring) in rings.iter_mut().enumerate() {
        ring.sort_unstable();
        ring.dedup();
        assert_eq!(mesh.neighbors(v), &ring[..], "ring of vertex {v}");
    }
    assert_eq!(mesh.boundary_vertices(), &expected_boundary[..]);
    let flagged = expected_boundary.iter().filter(|&&b| b).count();
    // Two rims of 400, the hole's edges, the fin's and the fan's rim.
    assert!(flagged > 800 + 40, "{flagged} boundary vertices");
    assert!(rings.iter().any(|r| r.len() == 40));
}
