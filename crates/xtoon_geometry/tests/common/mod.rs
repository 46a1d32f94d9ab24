//! Test inputs shared by the curvature and saliency tests: a damaged mesh and rigid motions.

use glam::{EulerRot, Quat, Vec3};
use xtoon_geometry::shapes::{Surface, Tessellation, tessellate};

/// A unit sphere (`columns` around, `rows` along) with every kind of damage added at once:
/// zero-area and repeated-vertex triangles, duplicated and flipped faces, a non-manifold
/// fin, a sliver, a fold, isolated vertices (the last one far away) and a hole.
pub fn hostile_sphere(columns: usize, rows: usize) -> (Vec<Vec3>, Vec<u32>) {
    let s = tessellate(
        Surface::Sphere { radius: 1.0 },
        columns,
        rows,
        Tessellation::Regular,
        0,
    );
    let (mut positions, mut indices) = (s.positions, s.indices);
    let n = positions.len() as u32;
    // Zero-area and repeated-vertex triangles.
    indices.extend_from_slice(&[0, 0, 1, 2, 2, 2, 3, 4, 3]);
    let (a, b) = (positions[5], positions[6]);
    positions.push((a + b) * 0.5); // n: on the edge 5-6, so triangle (5, 6, n) has zero area
    indices.extend_from_slice(&[5, 6, n]);
    // A duplicated face and a flipped duplicate.
    let f = [indices[30], indices[31], indices[32]];
    indices.extend_from_slice(&f);
    indices.extend_from_slice(&[f[0], f[2], f[1]]);
    // A non-manifold fin: a third triangle on an existing edge, sticking out.
    let (e0, e1) = (indices[60], indices[61]);
    positions.push(positions[e0 as usize] * 1.5); // n + 1
    indices.extend_from_slice(&[e0, e1, n + 1]);
    // A long sliver and a nearly flipped (folded back) face hanging off the surface.
    positions.push(positions[10] + Vec3::new(1e-6, 3.0, 0.0)); // n + 2
    indices.extend_from_slice(&[10, 11, n + 2]);
    positions.push(positions[20] - positions[20].normalize() * 1e-4); // n + 3
    indices.extend_from_slice(&[20, n + 3, 21]);
    // Isolated vertices, one far away.
    positions.push(Vec3::splat(0.1));
    positions.push(Vec3::splat(40.0));
    // A hole: drop a few triangles, leaving an open boundary.
    indices.drain(90..99);
    (positions, indices)
}

/// `positions` turned by the XYZ Euler angles `angles` (radians), then moved by `offset`.
pub fn rigidly_moved(positions: &[Vec3], angles: [f32; 3], offset: Vec3) -> Vec<Vec3> {
    let rotation = Quat::from_euler(EulerRot::XYZ, angles[0], angles[1], angles[2]);
    positions.iter().map(|p| rotation * *p + offset).collect()
}
