//! The surface's principal frame (area-weighted centroid and covariance eigenvectors): the
//! frame of the principal bounding box and of fast mode's lattice.

use glam::DVec3;

use crate::SurfaceMesh;

/// The surface's principal frame: the area-weighted centroid of its vertices and the
/// eigenvectors of their area-weighted covariance. It moves with the model.
pub(super) struct PrincipalFrame {
    origin: DVec3,
    axes: [DVec3; 3],
}

impl PrincipalFrame {
    pub(super) fn of(mesh: &SurfaceMesh) -> Self {
        let positions = mesh.normalized_positions();
        let areas = mesh.point_areas();
        let active = |v: &usize| !mesh.neighbors(*v).is_empty();
        // Mixed areas are positive on any kept triangle; fall back to equal weights anyway.
        let area_total: f64 = (0..positions.len()).filter(active).map(|v| areas[v]).sum();
        let weight = |v: usize| if area_total > 0.0 { areas[v] } else { 1.0 };
        let (mut mass, mut origin) = (0.0, DVec3::ZERO);
        for v in (0..positions.len()).filter(active) {
            mass += weight(v);
            origin += weight(v) * positions[v];
        }
        if !(mass > 0.0 && origin.is_finite()) {
            return Self {
                origin: DVec3::ZERO,
                axes: [DVec3::X, DVec3::Y, DVec3::Z],
            };
        }
        origin /= mass;
        let mut covariance = [[0.0f64; 3]; 3];
        for v in (0..positions.len()).filter(active) {
            let d = (positions[v] - origin).to_array();
            for (a, row) in covariance.iter_mut().enumerate() {
                for (b, c) in row.iter_mut().enumerate() {
                    *c += weight(v) * d[a] * d[b];
                }
            }
        }
        Self {
            origin,
            axes: symmetric_eigenvectors(covariance),
        }
    }

    /// `p` in frame coordinates.
    pub(super) fn to_frame(&self, p: DVec3) -> DVec3 {
        let d = p - self.origin;
        DVec3::new(
            d.dot(self.axes[0]),
            d.dot(self.axes[1]),
            d.dot(self.axes[2]),
        )
    }
}

/// Diagonal of the surface's bounding box in its principal frame, in normalised units.
pub(super) fn principal_box_diagonal(mesh: &SurfaceMesh) -> f64 {
    let frame = PrincipalFrame::of(mesh);
    let positions = mesh.normalized_positions();
    let (lo, hi) = (0..positions.len())
        .filter(|&v| !mesh.neighbors(v).is_empty())
        .map(|v| frame.to_frame(positions[v]))
        .fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), q| (lo.min(q), hi.max(q)),
        );
    let diagonal = (hi - lo).length();
    if diagonal > 0.0 && diagonal.is_finite() {
        diagonal
    } else {
        1.0
    }
}

/// Orthonormal eigenvectors of a symmetric 3×3 matrix (cyclic Jacobi rotations).
fn symmetric_eigenvectors(mut a: [[f64; 3]; 3]) -> [DVec3; 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..32 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J, V ← V J for the rotation J in the (p, q) plane.
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
            a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            for row in v.iter_mut() {
                let (vkp, vkq) = (row[p], row[q]);
                row[p] = c * vkp - s * vkq;
                row[q] = s * vkp + c * vkq;
            }
        }
    }
    [0, 1, 2].map(|k| DVec3::new(v[0][k], v[1][k], v[2][k]))
}
