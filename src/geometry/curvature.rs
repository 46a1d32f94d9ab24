//! Per-vertex curvature estimators.
//!
//! - [`CurvatureMethod::Rusinkiewicz`]: S. Rusinkiewicz, "Estimating Curvatures and Their
//!   Derivatives on Triangle Meshes", 3DPVT 2004. A second fundamental form is fitted per face
//!   by least squares to the three edges and the differences of their vertex normals, then
//!   accumulated per vertex in a rotated tangent frame, weighted by mixed Voronoi corner areas.
//!   Each face's 3×3 normal equations are solved exactly in f64 (trimesh2 2.13 takes a
//!   shortcut there that costs 8–26 % mean-curvature error on tori and ellipsoids).
//! - [`CurvatureMethod::Smoothed`] (the default): the Rusinkiewicz tensors averaged over each
//!   vertex's 2-ring with area × Gaussian weights, the Gaussian width set by the local mean edge
//!   length. Raw per-face fits are noisy on irregular tessellations; this averaging is what
//!   brings the error down there (see `docs/curvature.md`).
//! - [`CurvatureMethod::Meyer`]: M. Meyer, M. Desbrun, P. Schröder, A. Barr, "Discrete
//!   Differential-Geometry Operators for Triangulated 2-Manifolds", 2003: cotangent-Laplacian
//!   mean curvature and angle-defect Gaussian curvature over mixed areas. No directions.
//! - [`CurvatureMethod::Taubin`]: G. Taubin, "Estimating the Tensor of Curvature of a Surface
//!   from a Polyhedral Approximation", ICCV 1995.
//!
//! Sign convention for all: convex is positive with outward normals; a sphere of radius r
//! gives k1 = k2 = H = 1/r and K = 1/r².

use std::f64::consts::PI;
use std::str::FromStr;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::mesh::{PARALLEL_MIN, SurfaceMesh, par_map};

/// Which curvature estimator to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CurvatureMethod {
    /// Rusinkiewicz tensors averaged over a small neighbourhood scaled to the local edge
    /// length. Robust on irregular tessellations and noise: the default for shading.
    #[default]
    Smoothed,
    /// Rusinkiewicz 2004 per-vertex tensors without averaging.
    Rusinkiewicz,
    /// Meyer et al. 2003 cotangent mean curvature and angle-defect Gaussian curvature.
    Meyer,
    /// Taubin 1995 curvature tensor from directional edge curvatures.
    Taubin,
}

impl CurvatureMethod {
    /// Every method, in the order charts list them.
    pub const ALL: [CurvatureMethod; 4] = [
        CurvatureMethod::Smoothed,
        CurvatureMethod::Rusinkiewicz,
        CurvatureMethod::Meyer,
        CurvatureMethod::Taubin,
    ];

    /// The name the CLI and reports use.
    pub fn name(self) -> &'static str {
        match self {
            CurvatureMethod::Smoothed => "default",
            CurvatureMethod::Rusinkiewicz => "rusinkiewicz",
            CurvatureMethod::Meyer => "meyer",
            CurvatureMethod::Taubin => "taubin",
        }
    }
}

impl FromStr for CurvatureMethod {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "default" | "smoothed" => Ok(CurvatureMethod::Smoothed),
            "rusinkiewicz" => Ok(CurvatureMethod::Rusinkiewicz),
            "meyer" => Ok(CurvatureMethod::Meyer),
            "taubin" => Ok(CurvatureMethod::Taubin),
            other => Err(format!(
                "unknown curvature method `{other}` (expected one of: default, smoothed, rusinkiewicz, meyer, taubin)"
            )),
        }
    }
}

/// Per-surface-vertex curvature, in the input's units (1 / length).
///
/// Every vector has one entry per surface vertex of the [`SurfaceMesh`] it came from; use
/// [`SurfaceMesh::scatter`] for per-original-vertex values. Values are always finite:
/// isolated vertices get zeros.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Curvature {
    /// Maximum principal curvature (k1 ≥ k2).
    pub k1: Vec<f32>,
    /// Minimum principal curvature.
    pub k2: Vec<f32>,
    /// Mean curvature H = (k1 + k2) / 2.
    pub mean: Vec<f32>,
    /// Gaussian curvature K = k1 · k2.
    pub gauss: Vec<f32>,
    /// Unit principal direction of k1 (zero where the method gives none: Meyer, isolated
    /// vertices).
    pub dir1: Vec<Vec3>,
    /// Unit principal direction of k2, `normal × dir1`.
    pub dir2: Vec<Vec3>,
}

/// Per-face least-squares second fundamental form `[kuu, kuv, kvv]` in the face frame
/// `(t, b)`, with face normal `t × b`. Stored in f32 (solved in f64): half the memory
/// traffic, and f32 keeps far more precision than any fit has.
#[derive(Debug, Clone, Copy)]
struct FaceFit {
    t: Vec3,
    b: Vec3,
    k: [f32; 3],
}

/// Support radius of the smoothing kernel `(1 − d²/R²)²`, in mean 1-ring edge lengths.
/// The kernel is close to a Gaussian of σ = 0.8 edge lengths but needs no `exp` and
/// vanishes past the 1-ring.
const SMOOTHING_RADIUS: f64 = 1.75;
/// Smoothing passes over the 1-ring; two give a 2-ring support.
const SMOOTHING_PASSES: usize = 2;

impl SurfaceMesh {
    /// Runs `method` on this surface. Computes normals and areas on first use.
    pub fn curvature(&self, method: CurvatureMethod) -> Curvature {
        match method {
            CurvatureMethod::Rusinkiewicz => {
                let tensors = self.rusinkiewicz_tensors();
                self.principal_from_tensors(&tensors)
            }
            CurvatureMethod::Smoothed => {
                let mut tensors = self.rusinkiewicz_tensors();
                let normals = &self.metric().normals;
                let frames = par_map(normals.len(), |v| tangent_frame(normals[v]));
                for _ in 0..SMOOTHING_PASSES {
                    tensors = self.smooth_tensors(&tensors, &frames);
                }
                self.principal_from_tensors(&tensors)
            }
            CurvatureMethod::Meyer => self.meyer_curvature(),
            CurvatureMethod::Taubin => {
                let tensors = self.taubin_tensors();
                self.principal_from_tensors(&tensors)
            }
        }
    }

    fn face_fits(&self) -> Vec<FaceFit> {
        let normals = &self.metric().normals;
        let fit = |f: &[u32; 3]| {
            let p = f.map(|i| self.positions[i as usize]);
            let nv = f.map(|i| normals[i as usize]);
            // Edge i runs between the two corners other than i.
            let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]];
            let t = e[0].normalize_or_zero();
            let n = e[0].cross(e[1]).normalize_or_zero();
            let b = n.cross(t);
            // Normal equations of [u v 0; 0 u v]·[kuu kuv kvv]ᵀ = [dn·t, dn·b] over 3 edges.
            let (mut m00, mut m01, mut m11, mut m12, mut m22) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let mut rhs = [0.0f64; 3];
            for i in 0..3 {
                let u = e[i].dot(t);
                let v = e[i].dot(b);
                let dn = nv[(i + 2) % 3] - nv[(i + 1) % 3];
                let dnu = dn.dot(t);
                let dnv = dn.dot(b);
                m00 += u * u;
                m01 += u * v;
                m11 += u * u + v * v;
                m12 += u * v;
                m22 += v * v;
                rhs[0] += u * dnu;
                rhs[1] += v * dnu + u * dnv;
                rhs[2] += v * dnv;
            }
            let m = [[m00, m01, 0.0], [m01, m11, m12], [0.0, m12, m22]];
            FaceFit {
                t: t.as_vec3(),
                b: b.as_vec3(),
                k: solve_symmetric3(&m, &rhs).map(|x| x as f32),
            }
        };
        if self.faces.len() >= PARALLEL_MIN {
            self.faces.par_iter().map(fit).collect()
        } else {
            self.faces.iter().map(fit).collect()
        }
    }

    /// Raw Rusinkiewicz 2004 per-vertex tensors, each in the frame
    /// [`tangent_frame`] gives for the vertex normal.
    fn rusinkiewicz_tensors(&self) -> Vec<[f64; 3]> {
        let fits = self.face_fits();
        let metric = self.metric();
        par_map(self.vertex_count(), |v| {
            let normal = metric.normals[v];
            let (u, w) = tangent_frame(normal);
            let mut k = [0.0; 3];
            let mut weight = 0.0;
            for &f in self.vertex_faces(v) {
                let fit = &fits[f as usize];
                let a = metric.corner_areas[f as usize][self.corner_of(f, v)];
                let (t, b) = (fit.t.as_dvec3(), fit.b.as_dvec3());
                let kf = reexpress(u, w, normal, t, b, t.cross(b), fit.k.map(f64::from));
                k[0] += a * kf[0];
                k[1] += a * kf[1];
                k[2] += a * kf[2];
                weight += a;
            }
            if weight > 0.0 {
                k.map(|x| x / weight)
            } else {
                k
            }
        })
    }

    /// One pass of area × kernel weighted averaging of the 1-ring's tensors (the vertex
    /// included), kernel radius [`SMOOTHING_RADIUS`] × the vertex's mean edge length. Each neighbour's
    /// tensor is re-expressed in this vertex's frame by the same minimal rotation that the
    /// per-face accumulation uses.
    fn smooth_tensors(&self, tensors: &[[f64; 3]], frames: &[(DVec3, DVec3)]) -> Vec<[f64; 3]> {
        let metric = self.metric();
        par_map(self.vertex_count(), |v| {
            let own = tensors[v];
            let ring = self.neighbors(v);
            let normal = metric.normals[v];
            let radius = SMOOTHING_RADIUS * metric.mean_edge[v];
            if ring.is_empty() || normal == DVec3::ZERO || radius <= 0.0 {
                return own;
            }
            let p = self.positions[v];
            let (u, w) = frames[v];
            let inv_radius_sq = 1.0 / (radius * radius);
            let own_weight = metric.point_areas[v];
            let mut k = own.map(|x| x * own_weight);
            let mut weight = own_weight;
            for &j in ring {
                let j = j as usize;
                let nj = metric.normals[j];
                // A neighbour whose normal turns away by more than 90° lies across a crease
                // or a fold, not on the same sheet.
                if nj.dot(normal) <= 0.0 {
                    continue;
                }
                let falloff = 1.0 - self.positions[j].distance_squared(p) * inv_radius_sq;
                if falloff <= 0.0 {
                    continue;
                }
                let wj = metric.point_areas[j] * falloff * falloff;
                let (uj, vj) = frames[j];
                let kj = reexpress(u, w, normal, uj, vj, nj, tensors[j]);
                k[0] += wj * kj[0];
                k[1] += wj * kj[1];
                k[2] += wj * kj[2];
                weight += wj;
            }
            if weight > 0.0 {
                k.map(|x| x / weight)
            } else {
                own
            }
        })
    }

    /// Taubin 1995: M = Σ w_ij κ_ij T_ij T_ijᵀ over the 1-ring, with κ_ij the normal
    /// curvature along edge ij and w_ij the area of the faces on that edge; the principal
    /// curvatures follow from M's tangent eigenvalues m1, m2 as k1 = 3m1 − m2, k2 = 3m2 − m1.
    fn taubin_tensors(&self) -> Vec<[f64; 3]> {
        let metric = self.metric();
        let face_areas: Vec<f64> = metric
            .corner_areas
            .iter()
            .map(|c| c[0] + c[1] + c[2])
            .collect();
        par_map(self.vertex_count(), |v| {
            let normal = metric.normals[v];
            let (u, w) = tangent_frame(normal);
            let p = self.positions[v];
            let mut m = [0.0; 3];
            let mut total = 0.0;
            for &j in self.neighbors(v) {
                let d = self.positions[j as usize] - p;
                let len2 = d.length_squared();
                let tangent = d - normal * normal.dot(d);
                let Some(tangent) = tangent.try_normalize() else {
                    continue;
                };
                let kappa = -2.0 * normal.dot(d) / len2;
                // Weight: area of the faces sharing edge (v, j).
                let weight: f64 = self
                    .vertex_faces(v)
                    .iter()
                    .filter(|&&f| self.faces[f as usize].contains(&j))
                    .map(|&f| face_areas[f as usize])
                    .sum();
                let (tu, tv) = (tangent.dot(u), tangent.dot(w));
                m[0] += weight * kappa * tu * tu;
                m[1] += weight * kappa * tu * tv;
                m[2] += weight * kappa * tv * tv;
                total += weight;
            }
            if total > 0.0 {
                let (a, b, c) = (m[0] / total, m[1] / total, m[2] / total);
                // Taubin's map from M's eigenvalues to curvatures is linear and keeps the
                // eigenvectors: K = 4M − tr(M)·I restricted to the tangent plane.
                let trace = a + c;
                [4.0 * a - trace, 4.0 * b, 4.0 * c - trace]
            } else {
                [0.0; 3]
            }
        })
    }

    fn meyer_curvature(&self) -> Curvature {
        let metric = self.metric();
        let n = self.vertex_count();
        let mut laplace = vec![DVec3::ZERO; n];
        let mut angle_sum = vec![0.0f64; n];
        for f in &self.faces {
            let p = f.map(|i| self.positions[i as usize]);
            for c in 0..3 {
                let (a, b) = ((c + 1) % 3, (c + 2) % 3);
                let ea = p[a] - p[c];
                let eb = p[b] - p[c];
                let cross = ea.cross(eb).length();
                let dot = ea.dot(eb);
                angle_sum[f[c] as usize] += cross.atan2(dot);
                // The cotangent of the angle at c weights the opposite edge (a, b).
                let cot = if cross > 0.0 { dot / cross } else { 0.0 };
                let d = p[b] - p[a];
                laplace[f[a] as usize] += cot * d;
                laplace[f[b] as usize] -= cot * d;
            }
        }
        let mut out = Curvature::with_len(n);
        for v in 0..n {
            let area = metric.point_areas[v];
            if area <= 0.0 {
                continue;
            }
            // Σ cot·(p_j − p_i) = 2A·Δp and Δp = −2H·n.
            let h = -laplace[v].dot(metric.normals[v]) / (4.0 * area);
            let defect = if self.boundary[v] { PI } else { 2.0 * PI } - angle_sum[v];
            let kg = defect / area;
            let disc = (h * h - kg).max(0.0).sqrt();
            out.set(v, h + disc, h - disc, DVec3::ZERO, DVec3::ZERO, self.scale);
            out.gauss[v] = finite_f32(kg / (self.scale * self.scale));
            out.mean[v] = finite_f32(h / self.scale);
        }
        out
    }

    /// Diagonalises each tangent tensor and converts to input units.
    fn principal_from_tensors(&self, tensors: &[[f64; 3]]) -> Curvature {
        let normals = &self.metric().normals;
        let principal: Vec<(f64, f64, DVec3, DVec3)> = par_map(tensors.len(), |v| {
            let normal = normals[v];
            if normal == DVec3::ZERO {
                return (0.0, 0.0, DVec3::ZERO, DVec3::ZERO);
            }
            let (u, w) = tangent_frame(normal);
            let [a, b, c] = tensors[v];
            let half_diff = 0.5 * (a - c);
            let radius = half_diff.hypot(b);
            let mid = 0.5 * (a + c);
            let k1 = mid + radius;
            // Eigenvector of [[a, b], [b, c]] for k1: (b, k1 − a) or (k1 − c, b), whichever
            // is better conditioned; umbilic points (radius 0) take u.
            let (x, y) = if a >= c { (k1 - c, b) } else { (b, k1 - a) };
            let len = x.hypot(y);
            let d1 = if len > 0.0 { (u * x + w * y) / len } else { u };
            (k1, mid - radius, d1, normal.cross(d1))
        });
        let mut out = Curvature::with_len(tensors.len());
        for (v, (k1, k2, d1, d2)) in principal.into_iter().enumerate() {
            out.set(v, k1, k2, d1, d2, self.scale);
        }
        out
    }
}

/// An orthonormal tangent frame `(u, v)` with `u × v = n`, from the normal alone (Duff et
/// al. 2017), so frames are reproducible and need no neighbour.
#[inline]
fn tangent_frame(n: DVec3) -> (DVec3, DVec3) {
    if n == DVec3::ZERO {
        return (DVec3::X, DVec3::Y);
    }
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

impl Curvature {
    fn with_len(n: usize) -> Self {
        Self {
            k1: vec![0.0; n],
            k2: vec![0.0; n],
            mean: vec![0.0; n],
            gauss: vec![0.0; n],
            dir1: vec![Vec3::ZERO; n],
            dir2: vec![Vec3::ZERO; n],
        }
    }

    /// Stores normalised-unit curvatures `k1 ≥ k2` as input units.
    fn set(&mut self, v: usize, k1: f64, k2: f64, d1: DVec3, d2: DVec3, scale: f64) {
        let (k1, k2) = (k1 / scale, k2 / scale);
        self.k1[v] = finite_f32(k1);
        self.k2[v] = finite_f32(k2);
        self.mean[v] = finite_f32(0.5 * (k1 + k2));
        self.gauss[v] = finite_f32(k1 * k2);
        self.dir1[v] = d1.as_vec3();
        self.dir2[v] = d2.as_vec3();
    }
}

/// Rounds to f32, saturating at the largest finite value instead of overflowing to infinity
/// (curvature of a 1e-30-sized model can exceed f32 range).
fn finite_f32(x: f64) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(f32::MIN as f64, f32::MAX as f64) as f32
    }
}

/// Re-expresses tensor `k` given in frame `(old_u, old_v)` with normal `old_n` in the frame
/// `(new_u, new_v)` with normal `new_n`, rotating the new frame into the old tangent plane
/// about the axis `new_n × old_n` (Rusinkiewicz 2004, section 3).
#[inline(always)]
fn reexpress(
    new_u: DVec3,
    new_v: DVec3,
    new_n: DVec3,
    old_u: DVec3,
    old_v: DVec3,
    old_n: DVec3,
    k: [f64; 3],
) -> [f64; 3] {
    let (ru, rv) = rotate_into_plane(new_u, new_v, new_n, old_n);
    let (u1, v1) = (ru.dot(old_u), ru.dot(old_v));
    let (u2, v2) = (rv.dot(old_u), rv.dot(old_v));
    [
        k[0] * u1 * u1 + 2.0 * k[1] * u1 * v1 + k[2] * v1 * v1,
        k[0] * u1 * u2 + k[1] * (u1 * v2 + v1 * u2) + k[2] * v1 * v2,
        k[0] * u2 * u2 + 2.0 * k[1] * u2 * v2 + k[2] * v2 * v2,
    ]
}

/// Rotates the tangent vectors `u`, `v` of normal `from` so that their normal becomes `to`.
#[inline(always)]
fn rotate_into_plane(u: DVec3, v: DVec3, from: DVec3, to: DVec3) -> (DVec3, DVec3) {
    let cos = from.dot(to);
    if cos <= -1.0 + 1e-12 {
        return (-u, -v);
    }
    // Rodrigues' rotation specialised to tangent vectors: since u ⟂ from, only its
    // component along `to` needs removing, along the bisector of the two normals.
    let bisector = (from + to) / (1.0 + cos);
    (u - bisector * u.dot(to), v - bisector * v.dot(to))
}

/// Solves the symmetric positive semi-definite 3×3 system exactly (Cramer's rule in f64),
/// falling back to zero curvature when it is singular (a degenerate face).
fn solve_symmetric3(m: &[[f64; 3]; 3], rhs: &[f64; 3]) -> [f64; 3] {
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    let scale = m[0][0].max(m[1][1]).max(m[2][2]);
    // Also catches NaN: a face whose normals are undefined contributes nothing.
    let well_conditioned = d.abs() > 1e-14 * scale * scale * scale;
    if !well_conditioned {
        return [0.0; 3];
    }
    let mut out = [0.0; 3];
    for (col, slot) in out.iter_mut().enumerate() {
        let mut a = *m;
        for row in 0..3 {
            a[row][col] = rhs[row];
        }
        *slot = det(&a) / d;
    }
    out
}
