//! Per-vertex curvature estimators.
//!
//! - [`CurvatureMethod::Rusinkiewicz`]: S. Rusinkiewicz, "Estimating Curvatures and Their
//!   Derivatives on Triangle Meshes", 3DPVT 2004. A second fundamental form is fitted per face
//!   by least squares to the three edges and the differences of their vertex normals, then
//!   accumulated per vertex in a rotated tangent frame, weighted by mixed Voronoi corner areas.
//!   Each face's 3×3 normal equations are solved exactly in f64 (trimesh2 2.13 takes a
//!   shortcut there that costs 8–26 % mean-curvature error on tori and ellipsoids).
//! - [`CurvatureMethod::Smoothed`] (the default): the Rusinkiewicz estimate, averaged over
//!   each vertex's 1-ring with area × `(1 − d²/R²)²` weights, R set by the local
//!   (root-mean-square) edge length, where the per-face fits scatter, and averaged again, up
//!   to five times in all, where they scatter as much as noise makes them; where they already
//!   agree (regular, sliver and graded meshes) it removes the average's own bias by twicing,
//!   so its error there is below the raw estimate's. Raw per-face fits are noisy on irregular
//!   tessellations; this averaging is what brings the error down there (see
//!   `docs/curvature.md`). For speed
//!   it carries tensors as 3D world-space tensors with a second-order transport correction
//!   instead of rotating frames per neighbour (see [`Transport`]); it agrees with the
//!   frame-rotating formulation to four digits on every accuracy test.
//! - [`CurvatureMethod::Meyer`]: M. Meyer, M. Desbrun, P. Schröder, A. Barr, "Discrete
//!   Differential-Geometry Operators for Triangulated 2-Manifolds", 2003: cotangent-Laplacian
//!   mean curvature and angle-defect Gaussian curvature over mixed areas. No directions.
//! - [`CurvatureMethod::Taubin`]: G. Taubin, "Estimating the Tensor of Curvature of a Surface
//!   from a Polyhedral Approximation", ICCV 1995.
//!
//! Sign convention for all: convex is positive with outward normals; a sphere of radius r
//! gives k1 = k2 = H = 1/r and K = 1/r².

use std::borrow::Cow;
use std::f64::consts::PI;
use std::ops::Range;
use std::str::FromStr;

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use wide::f32x8;

use super::mesh::{PARALLEL_MIN, SurfaceMesh, VERTEX_CHUNK, par_for_each_mut, par_map};

mod batch;
use batch::{BATCH, LastPass, LastPassInputs};

/// Which curvature estimator to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CurvatureMethod {
    /// Rusinkiewicz tensors averaged over a small neighbourhood scaled to the local edge
    /// length where the per-face fits scatter, raw where they agree. Robust on irregular
    /// tessellations and noise, and as accurate as the raw fits on regular meshes: the
    /// default for shading.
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
    /// vertices). Empty from [`SurfaceMesh::curvature_values`].
    pub dir1: Vec<Vec3>,
    /// Unit principal direction of k2, `normal × dir1`. Empty from
    /// [`SurfaceMesh::curvature_values`].
    pub dir2: Vec<Vec3>,
}

/// Per-face least-squares second fundamental form `[kuu, kuv, kvv]` in the face frame
/// `(t, b)`, with face normal `t × b`, and the mixed Voronoi areas of the face's corners
/// (the fit's weights at each vertex). Stored in f32 (solved in f64): half the memory
/// traffic, and f32 keeps far more precision than any fit has.
#[derive(Debug, Clone, Copy, Default)]
struct FaceFit {
    t: Vec3,
    b: Vec3,
    k: [f32; 3],
    corner_areas: [f32; 3],
}

/// Support radius of the smoothing kernel `(1 − d²/R²)²`, in root-mean-square 1-ring edge
/// lengths (the mean of squares needs no square root and is within a few per cent of the
/// mean length on the meshes tested).
/// The kernel is close to a Gaussian of σ = 0.8 edge lengths but needs no `exp` and
/// vanishes past the 1-ring.
const SMOOTHING_RADIUS: f64 = 1.75;

/// Where the raw tensor and its one-pass average K(T) disagree by less than this
/// ([`disagreement`](batch::disagreement)), the default removes the average's own bias in
/// full by twicing (Tukey 1977): `2 K(T) − K(K(T))`, whose kernel is flat to fourth order, so
/// a smooth field keeps its values while the tessellation's vertex-to-vertex scatter is still
/// averaged out ...
const TWICING_FULL: f32 = 0.0006;
/// ... and from this on it takes the plain average K(T), blending linearly in between.
/// Measured on refined normals: regular, sliver and graded meshes have medians of
/// 0.00001–0.00027 (sphere, cylinder to ellipsoid rows), jittered ones 0.0009–0.0025; the
/// thresholds are where no family of the accuracy tests loses more than 1.1 % against keeping
/// the raw tensor below 0.0005 (the previous rule) and most gain 15–40 %.
const TWICING_NONE: f32 = 0.0012;

/// Where the raw tensor and its one-pass average disagree by less than this, the default
/// stops at the one-pass average ...
const SCATTER: f32 = 0.02;
/// ... and from this on it averages a second time, blending linearly in between. Measured
/// on refined normals: jittered, graded and random-diagonal meshes stay below 0.014 at every
/// vertex (a 96-column jittered torus's 99th percentile; 0.005 at 256 columns), and 8 %
/// normal noise is above 0.05 at 90 % of the vertices (median 0.11).
const NOISE: f32 = 0.05;

/// How many ring averages a vertex gets in all where its fits disagree as much as noise
/// makes them ([`NOISE`]): a support of about five rings, libigl's default radius for its
/// quadric fit. Measured on the noise families (8 % of an edge on four surfaces; 4, 8 and
/// 16 % on a torus): two averages leave 8.6–31.7 % error, five 5.1–15.9 %, below libigl's
/// quadric fit on each (12.1–26.3 %); more keep lowering these errors but would flatten
/// features a few rings wide on real scans.
const NOISE_AVERAGES: usize = 5;

/// How much of a tilt of `ratio` ([`SurfaceMesh::normal_tilts`]) a normal takes.
#[inline(always)]
fn tilt_share(ratio: f32) -> f32 {
    share_between(ratio, TILT_KEEP, TILT_FULL)
}

/// Where the ratio of the raw fits' f32 rounding noise to the average's bias is below this
/// (the last pass's rounding rule, [`SurfaceMesh::last_pass`]), twicing stays ...
const TWICE_ROUNDING_NONE: f32 = 1.5;
/// ... and from this on the vertex takes K(K(T)) in full. Measured medians: regular and
/// jittered meshes 0.01–0.22 (tori, ellipsoids, spheres, cylinders), the 6:1 sliver torus
/// 0.74 (90 % below 1.15), sliver ellipsoid 2.9, sphere 3.4, cylinder 10.6.
const TWICE_ROUNDING_FULL: f32 = 6.0;

/// Where [`SurfaceMesh::rounding_share`]'s ratio of f32 rounding to shape is below this,
/// a refined normal stays as the tilt fit leaves it ...
const ROUNDING_NONE: f32 = 0.05;
/// ... and from this on it takes its ring's linear fit in full. Measured on the jittered
/// tori: at 524k vertices (median 0.032) the fit's O(h²) bias outweighs the rounding it
/// removes (H 0.049 → 0.054 %), at 2M (median 0.26) it is the other way round (0.058 →
/// 0.040 %).
const ROUNDING_FULL: f32 = 0.15;

/// Where a noisy vertex's ring resolves the curvature, h·|K(T)| (the ring's RMS edge length
/// times the Frobenius norm of the averaged tensor) below this (an edge spans under about
/// 14° of a sphere's arc), its disagreement is noise and it takes the deeper average in
/// full ...
const NOISE_RESOLVED: f32 = 0.25;
/// ... and from this on (about 29°) none: there the shape varies as fast as the ring samples
/// it (a low-poly model's features), which a wider average would only blur. Measured: the
/// noise families have 90 % of their vertices below 0.09–0.22; a 290-vertex glTF fox has
/// 90 % above 0.56, a 2,930-vertex cow a median of 0.29.
const NOISE_UNRESOLVED: f32 = 0.5;

/// Where the tilt that [`SurfaceMesh::refined_normals`] finds is below this fraction of
/// (RMS edge length × curvature), the face-averaged normal is kept ...
const TILT_KEEP: f32 = 0.006;
/// ... and from this on the tilt is applied in full, blending linearly in between. Measured:
/// regular, graded and sliver tessellations at 256 columns stay below 0.0055 at 99 % of the
/// vertices; jittered ones have a median of 0.018 at every resolution.
const TILT_FULL: f32 = 0.015;

/// [`batch::disagreement`] for one vertex: the test reference.
#[cfg(test)]
fn disagreement(raw: &Sym, averaged: &Sym) -> f32 {
    sym_norm(&sym_sub(raw, averaged)) / (sym_norm(raw) + sym_norm(averaged) + f32::MIN_POSITIVE)
}

/// 0 at or below `low`, 1 at or above `high`, linear in between.
#[inline(always)]
fn share_between(x: f32, low: f32, high: f32) -> f32 {
    ((x - low) / (high - low)).clamp(0.0, 1.0)
}

impl SurfaceMesh {
    /// Runs `method` on this surface. Computes normals and areas on first use.
    pub fn curvature(&self, method: CurvatureMethod) -> Curvature {
        self.curvature_with(method, true)
    }

    /// [`SurfaceMesh::curvature`] without the principal directions: `dir1` and `dir2` are
    /// empty, every other value is bit-identical. For callers that need only the values
    /// (`xtoon analyze`'s CSV, saliency): 24 bytes per vertex less to hold and write.
    pub fn curvature_values(&self, method: CurvatureMethod) -> Curvature {
        self.curvature_with(method, false)
    }

    /// [`SurfaceMesh::curvature_values`] per *input* vertex (what
    /// [`scatter`](SurfaceMesh::scatter) makes of each column), for a caller that needs
    /// nothing else from the surface. It is consumed, and freed as the estimate stops
    /// reading it: the default estimator frees the face list first (24 bytes per vertex) and
    /// reads the faces back from the rings (1 byte per ring entry, 6 per vertex) until its
    /// raw tensors are fitted, and holds nothing of the surface but its vertex map once its
    /// last pass is done, so none of it is held while the values are split into columns and
    /// scattered. Every value is bit-identical to scattering those of `curvature_values`.
    pub fn into_curvature_values(mut self, method: CurvatureMethod) -> Curvature {
        if method == CurvatureMethod::Smoothed {
            // The metric reads the face list; the raw tensors' fit reads the faces back from
            // the rings, so the list is not held beside the tensors. Cached normals are taken,
            // not copied.
            let face_averaged = match self.normals.take() {
                Some(cached) => cached,
                None => self.face_averaged_normals().into_owned(),
            };
            self.read_faces_from_rings();
            let (normals, mut tensors) = self.smoothed_raw_tensors_from(Cow::Owned(face_averaged));
            // The areas are cached by now; the last passes read them, the rings and the
            // positions, and no face.
            self.point_areas();
            self.release_fan_faces();
            self.smoothed_values(normals, &mut tensors);
            let map = std::mem::take(&mut self.original_to_surface);
            drop(self);
            // Split into columns and scattered in one pass.
            return Curvature::from_packed_values_at(&tensors, map.len(), |i| map[i] as usize);
        }
        let values = self.curvature_values(method);
        let map = std::mem::take(&mut self.original_to_surface);
        let scattered = |column: Vec<f32>| par_map(map.len(), |i| column[map[i] as usize]);
        Curvature {
            k1: scattered(values.k1),
            k2: scattered(values.k2),
            mean: scattered(values.mean),
            gauss: scattered(values.gauss),
            dir1: Vec::new(),
            dir2: Vec::new(),
        }
    }

    fn curvature_with(&self, method: CurvatureMethod, directions: bool) -> Curvature {
        match method {
            CurvatureMethod::Rusinkiewicz => {
                let tensors = self.rusinkiewicz_tensors();
                self.principal_from_tensors(&tensors, directions)
            }
            CurvatureMethod::Smoothed => self.smoothed_curvature(directions),
            CurvatureMethod::Meyer => self.meyer_curvature(directions),
            CurvatureMethod::Taubin => {
                let tensors = self.taubin_tensors();
                self.principal_from_tensors(&tensors, directions)
            }
        }
    }

    /// Every face's fit ([`SurfaceMesh::fit_faces`]), in face order.
    fn face_fits(&self) -> Vec<FaceFit> {
        let normals = self.normals();
        let mut fits = vec![FaceFit::default(); self.faces.len()];
        fits.par_chunks_mut(BATCH)
            .zip(self.faces.par_chunks(BATCH))
            .with_min_len(PARALLEL_MIN / BATCH)
            .for_each(|(out, faces)| {
                let fitted = self.fit_faces(faces, normals).lanes();
                out.copy_from_slice(&fitted[..out.len()]);
            });
        fits
    }

    /// Raw Rusinkiewicz 2004 per-vertex tensors, each in the frame
    /// [`tangent_frame`] gives for the vertex normal.
    fn rusinkiewicz_tensors(&self) -> Vec<[f64; 3]> {
        let fits = self.face_fits();
        let face_normals = self.normals();
        par_map(self.vertex_count(), |v| {
            let normal = face_normals[v].as_dvec3();
            let (u, w) = tangent_frame(normal);
            let mut k = [0.0; 3];
            let mut weight = 0.0;
            for (f, c) in self.vertex_face_corners(v) {
                let fit = &fits[f];
                let a = f64::from(fit.corner_areas[c]);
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

    /// The default estimator, on [`refined_normals`](Self::refined_normals) (not on the
    /// metric's face-averaged normals, whose first-order error on irregular tessellations
    /// keeps the per-face fits from converging there). Per face, the fitted tensor becomes a
    /// world-space tensor; per vertex these are accumulated with corner-area weights and
    /// transported into the vertex's tangent plane
    /// ([`raw_world_tensors`](Self::raw_world_tensors)), then averaged over the 1-ring (the
    /// vertex included) with weights `area_j · (1 − d²/R²)²`, R = [`SMOOTHING_RADIUS`] × the
    /// vertex's RMS edge length. A neighbour whose normal turns away by 90° or more lies
    /// across a crease or fold and is left out. From how much the raw tensor T and its
    /// average K(T) [`disagree`](batch::disagreement), each vertex takes `2 K(T) − K(K(T))` (they
    /// agree: regular, sliver, graded meshes, where K's bias dominates and twicing removes
    /// it), K(T) (irregular tessellations), or, where they disagree as much as noise makes
    /// them, a deeper average, K^5(T) ([`NOISE_AVERAGES`], [`noise_averages`](Self::noise_averages)):
    /// a support of about five rings, without which the noise test's cylinder is at 32 %
    /// error (16 % with it). Shares blend linearly between the thresholds ([`TWICING_FULL`],
    /// [`TWICING_NONE`], [`SCATTER`], [`NOISE`]).
    fn smoothed_curvature(&self, directions: bool) -> Curvature {
        let (normals, mut tensors) = self.smoothed_raw_tensors();
        if !directions {
            self.smoothed_values(normals, &mut tensors);
            return Curvature::from_packed_values(&tensors);
        }
        let planes = TangentPlanes {
            normals: &normals,
            areas: self.point_areas(),
        };
        let (_, second, deep) = self.smoothed_averages(&planes, &mut tensors);
        Curvature::from_batches(self.vertex_count(), self.scale, true, |vertices| {
            let len = vertices.len();
            let pass = self.last_pass(&planes, vertices, |j| &tensors[j], &second, deep.as_ref());
            std::array::from_fn(|l| {
                if l < len {
                    pass.principal(l)
                } else {
                    (0.0, 0.0, DVec3::ZERO, DVec3::ZERO)
                }
            })
        })
    }

    /// The default estimator's refined normals and raw world tensors: all of it that reads
    /// the faces. One array of tensor slots serves the whole estimate: the refinement's
    /// scratch, then the raw tensors, their averages and, without directions, the values.
    fn smoothed_raw_tensors(&self) -> (Vec<Vec3>, Vec<Packed>) {
        self.smoothed_raw_tensors_from(self.face_averaged_normals())
    }

    /// [`smoothed_raw_tensors`](Self::smoothed_raw_tensors) from the `face_averaged`
    /// normals.
    fn smoothed_raw_tensors_from(
        &self,
        face_averaged: Cow<'_, [Vec3]>,
    ) -> (Vec<Vec3>, Vec<Packed>) {
        let mut tensors = vec![[0.0f32; 6]; self.vertex_count()];
        // The face-averaged normals are only the refinement's input, which refines them in
        // place (a copy where they are cached): no second array of normals is held.
        let normals = self.refined_normals(face_averaged, &mut tensors);
        self.raw_world_tensors(&normals, &mut tensors);
        (normals, tensors)
    }

    /// The default's averages: the raw `tensors` replaced by their first average
    /// ([`first_average`](Self::first_average)), and the [`chunk_border`](Self::chunk_border),
    /// the second-average shares and the deeper averages where noise needs them
    /// ([`noise_averages`](Self::noise_averages)).
    fn smoothed_averages(
        &self,
        planes: &TangentPlanes,
        tensors: &mut [Packed],
    ) -> (Vec<u32>, Vec<f32>, Option<NoiseAverages>) {
        let border = self.chunk_border();
        let second = self.first_average(planes, &border, tensors);
        // Where noise leaves even two averages rough, those vertices read a deeper average.
        let deep = self.noise_averages(planes, tensors, &second);
        (border, second, deep)
    }

    /// From the raw `tensors` to each vertex's `[k1, k2, H, K, 0, 0]` in its slot
    /// ([`output_values`]). The second and last pass goes straight to principal curvatures;
    /// where the first average is as good as it gets (irregular tessellations) it averages no
    /// further. The values fit in a tensor's slot, so the last pass, too, overwrites its
    /// input.
    fn smoothed_values(&self, normals: Vec<Vec3>, tensors: &mut [Packed]) {
        let planes = TangentPlanes {
            normals: &normals,
            areas: self.point_areas(),
        };
        let (border, second, deep) = self.smoothed_averages(&planes, tensors);
        let inverse_scale = 1.0 / self.scale;
        let mut unused = vec![(); tensors.len()];
        self.update_in_place(
            &border,
            tensors,
            &mut unused,
            |vertices, before, _, values| {
                let len = vertices.len();
                let pass =
                    self.last_pass(&planes, vertices, |j| before.get(j), &second, deep.as_ref());
                for &(k1, k2) in &pass.principal_values()[..len] {
                    let [k1, k2, mean, gauss] = output_values(k1, k2, inverse_scale);
                    values.push([k1, k2, mean, gauss, 0.0, 0.0]);
                }
            },
        );
    }

    /// The default estimator's last step for a run of up to [`BATCH`] consecutive vertices,
    /// reading the first averages K(T) through `tensor`: per vertex its `second` share,
    /// twicing, K(T) itself, or a second average (from `deep` where noise asks for one), then
    /// the tangent tensor in the vertex's frame. Per vertex it gathers the ring's sums; the
    /// read-out, with its divisions and square roots, runs side by side
    /// ([`LastPassInputs::read_out`]).
    ///
    /// The rounding rule: where twicing is due (a negative share), the share rises to at least
    /// `−1 + 2 s`, s rising from 0 to 1 as the ratio of the input's f32 rounding to the
    /// average's bias goes from [`TWICE_ROUNDING_NONE`] to [`TWICE_ROUNDING_FULL`]. The
    /// rounding ε (half an ulp of the vertex's input coordinates) perturbs the normal
    /// differences across the ring's shortest edge by about ε/h_min, a raw tensor by ε/h_min²,
    /// relatively ε/(h_min² |K|), K = K(T); one average's relative bias is about (h |K|)², h the
    /// ring's RMS edge, so the ratio is `ε / (h_min² h² |K|³)`. Where it is large, twicing
    /// would keep noise that more averaging removes: on the 6:1 sliver cylinder (ratio median
    /// 10.6) the error was 0.036 % with twicing, 0.015 % with the rule (libigl 0.016 %).
    #[inline(always)]
    fn last_pass<'t>(
        &self,
        planes: &TangentPlanes,
        vertices: Range<usize>,
        tensor: impl Fn(usize) -> &'t Packed,
        second: &[f32],
        deep: Option<&NoiseAverages>,
    ) -> LastPass {
        let mut inputs = LastPassInputs::default();
        for (l, v) in vertices.enumerate() {
            let normal = planes.normals[v];
            let share = second[v];
            if normal == Vec3::ZERO {
                continue;
            }
            inputs.normal[l] = normal;
            inputs.once[l] = unpack(tensor(v));
            inputs.share[l] = share;
            if share == 0.0 {
                continue;
            }
            // The ring's edge lengths serve both the rounding rule and the weights: one walk.
            self.with_ring_scratch(v, |ring_weights| {
                let edges = self.ring_lengths_squared(v, ring_weights);
                if share < 0.0 {
                    inputs.shortest[l] = edges.min;
                    inputs.mean[l] = edges.mean();
                    inputs.rounding[l] = self.input_rounding(v);
                }
                self.smoothing_weights(planes, v, &edges, ring_weights);
                let ring_weights = &*ring_weights;
                // Only a positive share reads the deeper average: the rounding rule, which
                // may raise a negative one, applies where `deep` gives no share.
                match deep {
                    Some(deep) if share > 0.0 && deep.share[v] > 0.0 => {
                        let frame = Frame::new(normal);
                        inputs.read[l] = Some(self.deeper_average(
                            planes,
                            v,
                            &tensor,
                            ring_weights,
                            &frame,
                            deep,
                        ));
                    }
                    _ => inputs.sum[l] = self.smoothing_sum_of(planes, &tensor, ring_weights, v),
                }
            });
        }
        inputs.read_out()
    }

    /// The second average at `v` for a vertex that takes a share of the deeper one
    /// (`deep.share[v] > 0`), read in `frame`: the deeper average, or its blend with the
    /// plain one K(K(T)) (`tensor` reading K(T)), with the ring's `ring_weights`.
    fn deeper_average<'t>(
        &self,
        planes: &TangentPlanes,
        v: usize,
        tensor: impl Fn(usize) -> &'t Packed,
        ring_weights: &[f32],
        frame: &Frame,
        deep: &NoiseAverages,
    ) -> [f32; 3] {
        let deep_share = deep.share[v];
        let deeper = self
            .smoothing_sum(planes, &deep.tensors, ring_weights, v)
            .read(frame);
        if deep_share == 1.0 {
            return deeper;
        }
        let twice = self
            .smoothing_sum_of(planes, tensor, ring_weights, v)
            .read(frame);
        std::array::from_fn(|i| twice[i] + deep_share * (deeper[i] - twice[i]))
    }

    /// [`last_pass`](Self::last_pass) for the one vertex `v`, with its principal curvatures
    /// and directions: the test reference.
    #[cfg(test)]
    fn one_vertex_last_pass<'t>(
        &self,
        planes: &TangentPlanes,
        v: usize,
        tensor: impl Fn(usize) -> &'t Packed,
        second: &[f32],
        deep: Option<&NoiseAverages>,
    ) -> (f64, f64, DVec3, DVec3) {
        let frame = Frame::new(planes.normals[v]);
        if frame.n == Vec3::ZERO {
            return (0.0, 0.0, DVec3::ZERO, DVec3::ZERO);
        }
        let [mut kuu, mut kuw, mut kww] = frame.tangent(&unpack(tensor(v)));
        let mut share = second[v];
        // The ring's edge lengths serve both the rounding rule and the weights: one walk.
        let smoothed = (share != 0.0).then(|| {
            self.with_ring_scratch(v, |ring_weights| {
                let edges = self.ring_lengths_squared(v, ring_weights);
                // Where the input's f32 rounding, not the average's bias, dominates the raw
                // fits, twicing gives way to more averaging.
                if share < 0.0 {
                    let level = (kuu * kuu + 2.0 * kuw * kuw + kww * kww).sqrt();
                    share = share.max(self.rounding_second_share(v, &edges, level));
                    if share == 0.0 {
                        return None;
                    }
                }
                self.smoothing_weights(planes, v, &edges, ring_weights);
                let ring_weights = &*ring_weights;
                Some(match deep {
                    Some(deep) if share > 0.0 && deep.share[v] > 0.0 => {
                        self.deeper_average(planes, v, &tensor, ring_weights, &frame, deep)
                    }
                    _ => self
                        .smoothing_sum_of(planes, &tensor, ring_weights, v)
                        .read(&frame),
                })
            })
        });
        if let Some(Some([suu, suw, sww])) = smoothed {
            kuu += share * (suu - kuu);
            kuw += share * (suw - kuw);
            kww += share * (sww - kww);
        }
        let k = [f64::from(kuu), f64::from(kuw), f64::from(kww)];
        principal(
            k,
            frame.u.as_dvec3(),
            frame.w.as_dvec3(),
            frame.n.as_dvec3(),
        )
    }

    /// The vertices with a 1-ring neighbour in another [`VERTEX_CHUNK`], in increasing
    /// order: those whose entries [`update_in_place`](Self::update_in_place) must copy before
    /// it overwrites them.
    fn chunk_border(&self) -> Vec<u32> {
        let chunk_of = |v: usize| v / VERTEX_CHUNK;
        (0..self.vertex_count() as u32)
            .into_par_iter()
            .filter(|&v| {
                let chunk = chunk_of(v as usize);
                self.neighbors(v as usize)
                    .iter()
                    .any(|&j| chunk_of(j as usize) != chunk)
            })
            .collect()
    }

    /// Replaces each vertex's entry of `values` by what `update(vertices, before, extra,
    /// updated)` pushes onto `updated` for it: `vertices` is a run of up to [`BATCH`]
    /// consecutive vertices, `extra` their entries of `extra`, and `before` reads any vertex's
    /// entry as it was before this pass: one array instead of an input and an output. In
    /// parallel over [`VERTEX_CHUNK`]s: a chunk updates all of its vertices into a per-thread
    /// buffer and then writes them back, reading other chunks' vertices from a copy of the
    /// `border` ones ([`chunk_border`](Self::chunk_border)) made first, so no vertex reads an
    /// updated entry where it needs the old one.
    fn update_in_place<T: Copy + Send + Sync, E: Send>(
        &self,
        border: &[u32],
        values: &mut [T],
        extra: &mut [E],
        update: impl Fn(Range<usize>, &Before<'_, T>, &mut [E], &mut Vec<T>) + Sync,
    ) {
        let border_values: Vec<T> = border.par_iter().map(|&v| values[v as usize]).collect();
        values
            .par_chunks_mut(VERTEX_CHUNK)
            .zip(extra.par_chunks_mut(VERTEX_CHUNK))
            .enumerate()
            .for_each_init(Vec::new, |updated: &mut Vec<T>, (chunk, (own, extra))| {
                let start = chunk * VERTEX_CHUNK;
                updated.clear();
                let before = Before {
                    own,
                    start,
                    border,
                    border_values: &border_values,
                };
                for (first, extra) in (start..).step_by(BATCH).zip(extra.chunks_mut(BATCH)) {
                    update(first..first + extra.len(), &before, extra, updated);
                }
                debug_assert_eq!(updated.len(), own.len());
                own.copy_from_slice(updated);
            });
    }

    /// Replaces the raw world tensors T (`tensors`) by their first ring average K(T) on
    /// `planes`, and returns per vertex what the second average adds from how much T and
    /// K(T) [`disagree`](batch::disagreement): −1 (twicing) to 1 (K(K(T)) or deeper), 0 for none.
    /// In place ([`update_in_place`](Self::update_in_place), `border` its
    /// [`chunk_border`](Self::chunk_border)): two arrays of world tensors at once were the
    /// estimate's peak (24 bytes per vertex more).
    fn first_average(
        &self,
        planes: &TangentPlanes,
        border: &[u32],
        tensors: &mut [Packed],
    ) -> Vec<f32> {
        // Each pass computes its weights again (about 3 % of the time) rather than keeping
        // them: that would cost 24 bytes per vertex for the whole estimate.
        let mut second = vec![0.0f32; self.vertex_count()];
        // Eight vertices' sums are read out side by side: one at a time, the read-out's
        // dependent divisions and square roots took 40 % of this pass.
        self.update_in_place(
            border,
            tensors,
            &mut second,
            |vertices, raw, second, means| {
                let mut sums: [Transport; BATCH] = Default::default();
                let mut normals = [Vec3::ZERO; BATCH];
                let mut raws = [[0.0; 8]; BATCH];
                for (l, v) in vertices.clone().enumerate() {
                    sums[l] = self.with_smoothing_weights(planes, v, |ring_weights| {
                        self.smoothing_sum_of(planes, |j| raw.get(j), ring_weights, v)
                    });
                    normals[l] = planes.normals[v];
                    raws[l] = unpack(raw.get(v));
                }
                let (mean, shares) = batch::first_averages(&sums, &normals, &raws);
                means.extend_from_slice(&mean[..vertices.len()]);
                second.copy_from_slice(&shares[..vertices.len()]);
            },
        );
        second
    }

    /// For the vertices that read as noise (`second[v] > 0`) where the ring resolves the
    /// curvature ([`NOISE_RESOLVED`]), the average of `once` (the one-pass averages K(T))
    /// iterated [`NOISE_AVERAGES`] − 2 more times, so that the last pass of
    /// [`smoothed_curvature`](Self::smoothed_curvature) gives them K^NOISE_AVERAGES(T), and
    /// per vertex the share of it that pass takes (0 to 1); `None` where no vertex takes any.
    /// Each level is computed only as far from those vertices as the later levels read it, so
    /// a few noisy vertices on a large mesh cost a few rings, not whole passes; entries outside
    /// that reach are stale and never read.
    fn noise_averages(
        &self,
        planes: &TangentPlanes,
        once: &[Packed],
        second: &[f32],
    ) -> Option<NoiseAverages> {
        let levels = NOISE_AVERAGES - 2;
        if levels == 0 || !second.iter().any(|&share| share > 0.0) {
            return None;
        }
        let share: Vec<f32> = par_map(self.vertex_count(), |v| {
            if second[v] <= 0.0 {
                return 0.0;
            }
            let edges = self.with_ring_scratch(v, |lengths| self.ring_lengths_squared(v, lengths));
            let edge = edges.mean().sqrt() as f32;
            let resolution = edge * sym_norm(&unpack(&once[v]));
            1.0 - share_between(resolution, NOISE_RESOLVED, NOISE_UNRESOLVED)
        });
        if !share.iter().any(|&share| share > 0.0) {
            return None;
        }
        // Ring distance to the nearest vertex that takes a share, up to `levels` (beyond:
        // `levels + 1`).
        let far = levels as u8 + 1;
        let mut distance: Vec<u8> = share
            .iter()
            .map(|&share| if share > 0.0 { 0 } else { far })
            .collect();
        for _ in 0..levels {
            distance = par_map(self.vertex_count(), |v| {
                self.neighbors(v).iter().fold(distance[v], |d, &j| {
                    d.min(distance[j as usize].saturating_add(1))
                })
            });
        }
        // Level k (k averages on top of `once`) is read at distance levels − k + 1 at most.
        let mut current = once.to_vec();
        let mut next = current.clone();
        for level in 1..=levels {
            let reach = (levels - level) as u8 + 1;
            par_for_each_mut(&mut next, |v, out| {
                if distance[v] <= reach {
                    *out = pack(&self.ring_mean(planes, &current, v));
                }
            });
            std::mem::swap(&mut current, &mut next);
        }
        Some(NoiseAverages {
            tensors: current,
            share,
        })
    }

    /// Vertex normals corrected to second order where the face-averaged ones are only first
    /// order.
    ///
    /// Face-averaged normals (the metric's, Max 1999) are exact on a sphere and accurate to
    /// second order on symmetric tessellations, but on irregular ones (jittered vertices,
    /// random diagonals) their error is first order in the edge length h. Rusinkiewicz's fits
    /// difference normals along edges, so a tilt of O(h) becomes a curvature error of O(1):
    /// 2.75 % on the jittered torus at 32k, 524k and 2M vertices, and 0.58 % after the averaging.
    ///
    /// Each vertex therefore re-levels its tangent plane against its 1-ring
    /// ([`normal_tilts`](Self::normal_tilts)): with the curvature tensor S known to first
    /// order, a neighbour at offset d (tangent part t) lies at height
    /// `d·n = −½ tᵀS t − δ·t + O(h³)` if the true normal is `n + δ`. S comes from the
    /// normals' own differences, so it carries their error into δ through the ring's
    /// asymmetry; a second fit on the first's output shrinks that error once more. One fit
    /// took the 524,288-vertex jittered torus from 0.58 % (face-averaged normals) to 0.17 %,
    /// two to 0.050 %; libigl's 5-ring quadric fit is at 0.11 %.
    ///
    /// The tilt is applied only where the tessellation is irregular: where the largest
    /// `|δ| / (h·|S|)` of the first fit in the vertex's ring is large ([`TILT_KEEP`],
    /// [`TILT_FULL`]). On regular, sliver and graded meshes the face-averaged normals are
    /// already second order (the tilt there is O(h²): its ratio falls with h) and the 1-ring
    /// fit's own error would only add to them (0.019 → 0.037 % on the regular torus); on
    /// jittered ones the ratio stays near 0.02 at every resolution.
    ///
    /// On very fine meshes the input's f32 rounding, not the shape, limits the fit; there the
    /// normals take their ring's linear fit ([`rounding_share`](Self::rounding_share)), which
    /// took the 2M-vertex jittered torus from 0.058 to 0.041 % (libigl: 0.037 %).
    ///
    /// `scratch` holds the intermediate normals and shares (20 of each slot's 24 bytes); the
    /// caller then writes the raw tensors over it. Arrays of their own, freed here, would
    /// stay resident beside the tensors where the allocator keeps freed blocks (glibc does,
    /// below 32 MiB): 40 MiB of the estimate's peak at 2M vertices.
    fn refined_normals(&self, face_averaged: Cow<'_, [Vec3]>, scratch: &mut [Packed]) -> Vec<Vec3> {
        let n = self.vertex_count();
        let tilted = |normal: Vec3, tilt: Vec3, share: f32| {
            if share == 0.0 {
                return normal;
            }
            (normal + tilt * share).try_normalize().unwrap_or(normal)
        };
        let (once, rest) = scratch.as_flattened_mut().split_at_mut(3 * n);
        let (once, _) = once.as_chunks_mut::<3>();
        let (ratios, rest) = rest.split_at_mut(n);
        let rounding = &mut rest[..n];
        rounding.fill(0.0);
        // The second pass reads only each vertex's own face-averaged normal, so it refines
        // them in place: three arrays of normals would be 12 bytes per vertex more at the
        // peak.
        let mut normals = face_averaged.into_owned();
        let face_averaged = &normals;
        once.par_chunks_mut(PARALLEL_MIN)
            .zip(ratios.par_chunks_mut(PARALLEL_MIN))
            .enumerate()
            .for_each(|(chunk, (once, ratios))| {
                let start = chunk * PARALLEL_MIN;
                let batches = once.chunks_mut(BATCH).zip(ratios.chunks_mut(BATCH));
                for (first, (once, ratios)) in (start..).step_by(BATCH).zip(batches) {
                    let vertices: [usize; BATCH] = std::array::from_fn(|l| first + l);
                    let vertices = &vertices[..once.len()];
                    let tilts = self.normal_tilts(vertices, |j| face_averaged[j]);
                    for (l, (out, ratio)) in once.iter_mut().zip(ratios).enumerate() {
                        *out = tilted(face_averaged[first + l], tilts[l].tilt, 1.0).to_array();
                        *ratio = tilts[l].ratio;
                    }
                }
            });
        let (once, ratios) = (&*once, &*ratios);
        // The first pass's S came from face-averaged normals, whose first-order error it
        // passes on to δ through the ring's asymmetry; fitted again on its output, that error
        // shrinks by the same factor once more (measured: 524,288-vertex jittered torus,
        // normals 8.3e-5 → 1.4e-5 rad RMS, H 0.166 → 0.050 %). The first pass tilts every
        // normal, and the second decides how much of the result to take against the
        // face-averaged normal. Whether a tessellation is irregular is a property of the
        // region, not of one vertex: a jittered vertex whose face-averaged normal happens to
        // be nearly right has a small tilt of its own, so the share follows the largest
        // ratio in the ring.
        // The vertices that take a share are refitted eight at a time.
        let refit = |vertices: &[usize],
                     shares: &[f32],
                     normals: &mut [Vec3],
                     rounding: &mut [f32],
                     start: usize| {
            let tilts = self.normal_tilts(vertices, |j| Vec3::from_array(once[j]));
            for ((&v, &share), again) in vertices.iter().zip(shares).zip(&tilts) {
                let refined = tilted(Vec3::from_array(once[v]), again.tilt, 1.0);
                let normal = &mut normals[v - start];
                *normal = tilted(*normal, refined - *normal, share);
                rounding[v - start] = share * self.rounding_share(v, again);
            }
        };
        normals
            .par_chunks_mut(PARALLEL_MIN)
            .zip(rounding.par_chunks_mut(PARALLEL_MIN))
            .enumerate()
            .for_each(|(chunk, (normals, rounding))| {
                let start = chunk * PARALLEL_MIN;
                let mut pending = Vec::with_capacity(BATCH);
                let mut shares = Vec::with_capacity(BATCH);
                for v in start..start + normals.len() {
                    let ring_ratio = self
                        .neighbors(v)
                        .iter()
                        .fold(ratios[v], |max, &j| max.max(ratios[j as usize]));
                    let share = tilt_share(ring_ratio);
                    if share > 0.0 {
                        pending.push(v);
                        shares.push(share);
                        if pending.len() == BATCH {
                            refit(&pending, &shares, normals, rounding, start);
                            pending.clear();
                            shares.clear();
                        }
                    }
                }
                if !pending.is_empty() {
                    refit(&pending, &shares, normals, rounding, start);
                }
            });
        if !rounding.iter().any(|&share| share > 0.0) {
            return normals;
        }
        // The first pass's normals are done with: their slots take the ring fits.
        let (fits, rest) = scratch.as_flattened_mut().split_at_mut(3 * n);
        let (fits, _) = fits.as_chunks_mut::<3>();
        let rounding = &rest[n..2 * n];
        par_for_each_mut(fits, |v, out| {
            if rounding[v] > 0.0 {
                let fitted = self.ring_intercept(v, &normals);
                *out = tilted(normals[v], fitted - normals[v], rounding[v]).to_array();
            } else {
                *out = normals[v].to_array();
            }
        });
        par_for_each_mut(&mut normals, |v, normal| {
            *normal = Vec3::from_array(fits[v])
        });
        normals
    }

    /// The rounding rule of [`last_pass`](Self::last_pass) for one vertex, `edges` being its
    /// ring's ([`ring_lengths_squared`](Self::ring_lengths_squared)) and `level` |K(T)|: the
    /// test reference.
    #[cfg(test)]
    fn rounding_second_share(&self, v: usize, edges: &RingEdges, level: f32) -> f32 {
        let shape = edges.min * edges.mean() * f64::from(level).powi(3);
        let ratio = (self.input_rounding(v) / shape.max(f64::MIN_POSITIVE)) as f32;
        -1.0 + 2.0 * share_between(ratio, TWICE_ROUNDING_NONE, TWICE_ROUNDING_FULL)
    }

    /// Half an f32 ulp of vertex `v`'s input coordinates, in normalised units: how far the
    /// input's rounding may have moved it.
    #[inline(always)]
    fn input_rounding(&self, v: usize) -> f64 {
        // The round trip rather than the stored input coordinates: it is how the rule was
        // tuned, and it keeps the output's bits (the two differ by an ulp at most).
        let original = self.position(v) * self.scale + self.center;
        original.abs().max_element() * f64::from(f32::EPSILON) * 0.5 / self.scale
    }

    /// The squared length of each edge from `v` to its 1-ring, into `out` (aligned with
    /// [`SurfaceMesh::neighbors`]), and the shortest and their sum.
    #[inline(always)]
    fn ring_lengths_squared(&self, v: usize, out: &mut [f32]) -> RingEdges {
        let ring = self.neighbors(v);
        let (mut min, mut sum) = (f64::MAX, 0.0f64);
        for (slot, &j) in out.iter_mut().zip(ring) {
            let d2 = self.offset(v, j as usize).length_squared();
            *slot = d2;
            min = min.min(f64::from(d2));
            sum += f64::from(d2);
        }
        RingEdges {
            min,
            sum,
            count: ring.len(),
        }
    }

    /// How much of its ring's linear fit ([`ring_intercept`](Self::ring_intercept)) vertex
    /// `v`'s normal takes: 1 where the input's f32 rounding, not the shape, limits the tilt
    /// fit, 0 where the shape does. The tilt fit's error from rounding grows as ε/h, ε being
    /// half an f32 ulp of the input coordinates, while the bias that averaging normals over
    /// the ring adds falls as h²|S|²; their ratio `ε / (h³ |S|²)` grows eightfold each time
    /// the mesh is refined twofold. Measured on the jittered tori: medians 5e-4 at 32k
    /// vertices, 0.032 at 524k, 0.26 at 2M.
    #[inline(always)]
    fn rounding_share(&self, v: usize, tilt: &Tilt) -> f32 {
        let shape = f64::from(tilt.edge).powi(3) * f64::from(tilt.curvature).powi(2);
        let ratio = self.input_rounding(v) / shape.max(f64::MIN_POSITIVE);
        share_between(ratio as f32, ROUNDING_NONE, ROUNDING_FULL)
    }

    /// The normal at `v` of a linear fit `n(t) ≈ n₀ + G t` to the unit `normals` of its
    /// 1-ring and itself over their tangent offsets t (uniform weights): n₀, not normalised.
    /// Unlike a plain ring mean it has no first-order bias on an asymmetric ring, and it
    /// averages the neighbours' independent rounding errors.
    fn ring_intercept(&self, v: usize, normals: &[Vec3]) -> Vec3 {
        let frame = Frame::new(normals[v]);
        let ring = self.neighbors(v);
        // Offsets once, on the stack for rings of up to 32 (longer rings keep the normal).
        let mut offsets = [(0.0f32, 0.0f32); 32];
        if ring.len() > offsets.len() {
            return normals[v];
        }
        // The normal equations [Σ1 Σu Σw; Σu Σuu Σuw; Σw Σuw Σww], the vertex counting once
        // at t = 0; only the first column of their inverse is needed. Offsets (`offset`) and
        // sums are in f32: the sums have no cancellation.
        let (mut su, mut sw, mut suu, mut suw, mut sww) = (0.0f32, 0.0, 0.0, 0.0, 0.0);
        for (slot, &j) in offsets.iter_mut().zip(ring) {
            let d = self.offset(v, j as usize);
            let (u, w) = (d.dot(frame.u), d.dot(frame.w));
            *slot = (u, w);
            su += u;
            sw += w;
            suu += u * u;
            suw += u * w;
            sww += w * w;
        }
        let count = f64::from(ring.len() as u32 + 1);
        let (su, sw) = (f64::from(su), f64::from(sw));
        let (suu, suw, sww) = (f64::from(suu), f64::from(suw), f64::from(sww));
        let c0 = suu * sww - suw * suw;
        let c1 = sw * suw - su * sww;
        let c2 = su * suw - suu * sw;
        let det = count * c0 + su * c1 + sw * c2;
        // A ring along one line leaves the fit undetermined.
        if c0 <= 0.0 || det <= 1e-9 * count * c0 {
            return normals[v];
        }
        let (c0, c1, c2) = ((c0 / det) as f32, (c1 / det) as f32, (c2 / det) as f32);
        let mut intercept = normals[v] * c0;
        for (&(u, w), &j) in offsets.iter().zip(ring) {
            intercept += normals[j as usize] * (c0 + c1 * u + c2 * w);
        }
        intercept
    }

    /// [`normal_tilts`](Self::normal_tilts) at one vertex, in `frame`, one neighbour at a
    /// time: the reference the batched accumulation is tested against.
    #[cfg(test)]
    fn normal_tilt(&self, v: usize, frame: &Frame, normal: impl Fn(usize) -> Vec3) -> Tilt {
        // In f32: offsets are the input coordinates' exact differences (`offset`), and heights
        // of O(κh²) keep a relative precision of about 1e-6 there, far below what the tilt
        // changes.
        let ring = self.neighbors(v);
        let mut m = TiltMoments::default();
        for &j in ring {
            let d = self.offset(v, j as usize);
            let (u, w) = (d.dot(frame.u), d.dot(frame.w));
            let t2 = u * u + w * w;
            if t2 <= 0.0 {
                continue;
            }
            m.sum_sq += t2;
            let (h, other) = (d.dot(frame.n), normal(j as usize));
            let (gu, gw) = (other.dot(frame.u), other.dot(frame.w));
            let weight = 1.0 / t2;
            let (wu, wv) = (weight * u, weight * w);
            m.uu += wu * u;
            m.uw += wu * w;
            m.ww += wv * w;
            m.uh += wu * h;
            m.wh += wv * h;
            m.uuu += wu * u * u;
            m.uuw += wu * u * w;
            m.uww += wu * w * w;
            m.www += wv * w * w;
            m.ugu += wu * gu;
            m.wgu += wv * gu;
            m.ugw += wu * gw;
            m.wgw += wv * gw;
        }
        m.tilt(frame, ring.len())
    }

    /// Per-vertex Rusinkiewicz tensors as world tensors tangent to each of `normals`: the
    /// corner-area-weighted mean of the incident faces' fits, each transported into the
    /// vertex's plane ([`Transport`]'s correction, applied per corner since the receiving
    /// normal is known), into `raw` (one slot per vertex, every slot written).
    ///
    /// Face-major within chunks of vertices ([`SurfaceMesh::for_each_chunk_face`]), so no
    /// per-face array is written: a chunk fits every face that touches it and adds it to
    /// those of its corners the chunk owns. Faces spanning two chunks are fitted by both;
    /// chunks are large and the vertices are in a spatial order, so that is a few per cent
    /// of the faces. Faces are fitted eight at a time ([`batch`]).
    fn raw_world_tensors(&self, normals: &[Vec3], raw: &mut [Packed]) {
        let areas = self.point_areas();
        raw.par_chunks_mut(VERTEX_CHUNK).enumerate().for_each_init(
            Vec::new,
            |sums: &mut Vec<Sym>, (chunk, packed)| {
                let start = chunk * VERTEX_CHUNK;
                let owned = start as u32..(start + packed.len()) as u32;
                // Sums in 8 lanes (one add per corner), reused from chunk to chunk so that
                // fresh pages are not first mapped to the shared zero page and then copied
                // on write (with a TLB shoot-down across threads: a third of this stage's
                // time when measured).
                sums.clear();
                sums.resize(packed.len(), [0.0; 8]);
                let mut batch = [[0u32; 3]; BATCH];
                let mut len = 0;
                self.for_each_chunk_face(chunk, |face| {
                    batch[len] = face;
                    len += 1;
                    if len == BATCH {
                        self.accumulate_face_batch(&batch, normals, &owned, sums);
                        len = 0;
                    }
                });
                if len > 0 {
                    self.accumulate_face_batch(&batch[..len], normals, &owned, sums);
                }
                for ((v, sum), tensor) in (start..).zip(sums.iter()).zip(packed.iter_mut()) {
                    let area = areas[v] as f32;
                    *tensor = if area > 0.0 {
                        pack(&project(&scaled(sum, 1.0 / area), normals[v]))
                    } else {
                        [0.0; 6]
                    };
                }
            },
        );
    }

    /// One smoothing step at `v`: the weighted mean of its own and its 1-ring's world
    /// `tensors`, as a world tensor tangent to `v`'s plane.
    #[inline(always)]
    fn ring_mean(&self, planes: &TangentPlanes, tensors: &[Packed], v: usize) -> Sym {
        self.ring_mean_of(planes, |j| &tensors[j], v)
    }

    /// [`ring_mean`](Self::ring_mean) with each vertex's tensor read through `tensor`.
    #[inline(always)]
    fn ring_mean_of<'t>(
        &self,
        planes: &TangentPlanes,
        tensor: impl Fn(usize) -> &'t Packed,
        v: usize,
    ) -> Sym {
        self.with_smoothing_weights(planes, v, |ring_weights| {
            self.smoothing_sum_of(planes, tensor, ring_weights, v)
                .mean_in_plane(planes.normals[v])
        })
    }

    /// One smoothing step at `v`: its own and its 1-ring's world tensors with their
    /// smoothing weights (`ring_weights`, aligned with [`SurfaceMesh::neighbors`]), summed
    /// for reading in `v`'s plane.
    #[inline(always)]
    fn smoothing_sum(
        &self,
        planes: &TangentPlanes,
        tensors: &[Packed],
        ring_weights: &[f32],
        v: usize,
    ) -> Transport {
        self.smoothing_sum_of(planes, |j| &tensors[j], ring_weights, v)
    }

    /// [`smoothing_sum`](Self::smoothing_sum) with each vertex's tensor read through `tensor`.
    #[inline(always)]
    fn smoothing_sum_of<'t>(
        &self,
        planes: &TangentPlanes,
        tensor: impl Fn(usize) -> &'t Packed,
        ring_weights: &[f32],
        v: usize,
    ) -> Transport {
        let mut sum = Transport::default();
        sum.add_own(planes.areas[v] as f32, &unpack(tensor(v)));
        for (&j, &w) in self.neighbors(v).iter().zip(ring_weights) {
            let j = j as usize;
            sum.add(w, &unpack(tensor(j)), planes.normals[j]);
        }
        sum
    }

    /// Runs `f` on the smoothing weights of `v`'s 1-ring
    /// ([`smoothing_weights`](Self::smoothing_weights)).
    #[inline(always)]
    fn with_smoothing_weights<R>(
        &self,
        planes: &TangentPlanes,
        v: usize,
        f: impl FnOnce(&[f32]) -> R,
    ) -> R {
        self.with_ring_scratch(v, |weights| {
            let edges = self.ring_lengths_squared(v, weights);
            self.smoothing_weights(planes, v, &edges, weights);
            f(weights)
        })
    }

    /// Runs `f` on one `f32` per 1-ring neighbour of `v`, held on the stack for rings of up
    /// to 32 vertices.
    #[inline(always)]
    fn with_ring_scratch<R>(&self, v: usize, f: impl FnOnce(&mut [f32]) -> R) -> R {
        let len = self.neighbor_span(v).len();
        let mut stack = [0.0f32; 32];
        let mut heap = Vec::new();
        let scratch: &mut [f32] = if len <= stack.len() {
            &mut stack[..len]
        } else {
            heap.resize(len, 0.0);
            &mut heap
        };
        f(scratch)
    }

    /// Turns the squared lengths `out` of `v`'s ring edges (and their `edges` summary, both
    /// from [`ring_lengths_squared`](Self::ring_lengths_squared)) into the smoothing weight of
    /// each neighbour: `area_j · (1 − d²/R²)²` within R = [`SMOOTHING_RADIUS`] × the ring's
    /// root-mean-square edge length, zero beyond it and across a fold (normals 90° or more
    /// apart).
    #[inline(always)]
    fn smoothing_weights(
        &self,
        planes: &TangentPlanes,
        v: usize,
        edges: &RingEdges,
        out: &mut [f32],
    ) {
        let normals = planes.normals;
        let ring = self.neighbors(v);
        let radius_sq = SMOOTHING_RADIUS * SMOOTHING_RADIUS * edges.sum / edges.count.max(1) as f64;
        if radius_sq <= 0.0 {
            out.fill(0.0);
            return;
        }
        let inverse_radius_sq = (1.0 / radius_sq) as f32;
        for (slot, &j) in out.iter_mut().zip(ring) {
            let j = j as usize;
            let falloff = 1.0 - *slot * inverse_radius_sq;
            *slot = if falloff > 0.0 && normals[j].dot(normals[v]) > 0.0 {
                (planes.areas[j] * f64::from(falloff * falloff)) as f32
            } else {
                0.0
            };
        }
    }

    /// Taubin 1995: M = Σ w_ij κ_ij T_ij T_ijᵀ over the 1-ring, with κ_ij the normal
    /// curvature along edge ij and w_ij the area of the faces on that edge; the principal
    /// curvatures follow from M's tangent eigenvalues m1, m2 as k1 = 3m1 − m2, k2 = 3m2 − m1.
    fn taubin_tensors(&self) -> Vec<[f64; 3]> {
        let face_normals = self.normals();
        let face_areas: Vec<f64> = self
            .faces
            .iter()
            .map(|f| {
                let p = f.map(|i| self.position(i as usize));
                0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
            })
            .collect();
        par_map(self.vertex_count(), |v| {
            let normal = face_normals[v].as_dvec3();
            let (u, w) = tangent_frame(normal);
            let p = self.position(v);
            let mut m = [0.0; 3];
            let mut total = 0.0;
            for &j in self.neighbors(v) {
                let d = self.position(j as usize) - p;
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

    fn meyer_curvature(&self, directions: bool) -> Curvature {
        let (face_normals, point_areas) = (self.normals(), self.point_areas());
        let n = self.vertex_count();
        let mut laplace = vec![DVec3::ZERO; n];
        let mut angle_sum = vec![0.0f64; n];
        for f in &self.faces {
            let p = f.map(|i| self.position(i as usize));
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
        let mean_and_gauss = |v: usize| {
            let area = point_areas[v];
            if area <= 0.0 {
                return (0.0, 0.0);
            }
            // Σ cot·(p_j − p_i) = 2A·Δp and Δp = −2H·n.
            let h = -laplace[v].dot(face_normals[v].as_dvec3()) / (4.0 * area);
            let defect = if self.boundary[v] { PI } else { 2.0 * PI } - angle_sum[v];
            (h, defect / area)
        };
        let mut out = Curvature::from_fn(n, self.scale, directions, |v| {
            let (h, kg) = mean_and_gauss(v);
            let disc = (h * h - kg).max(0.0).sqrt();
            (h + disc, h - disc, DVec3::ZERO, DVec3::ZERO)
        });
        // The angle defect is the Gaussian curvature even where it exceeds H² (where k1·k2
        // of the clamped principal values would not be).
        for (v, gauss) in out.gauss.iter_mut().enumerate() {
            *gauss = finite_f32(mean_and_gauss(v).1 / (self.scale * self.scale));
        }
        out
    }

    /// Diagonalises each tangent tensor and converts to input units.
    fn principal_from_tensors(&self, tensors: &[[f64; 3]], directions: bool) -> Curvature {
        let normals = self.normals();
        Curvature::from_fn(tensors.len(), self.scale, directions, |v| {
            let normal = normals[v].as_dvec3();
            if normal == DVec3::ZERO {
                return (0.0, 0.0, DVec3::ZERO, DVec3::ZERO);
            }
            let (u, w) = tangent_frame(normal);
            principal(tensors[v], u, w, normal)
        })
    }
}

/// Eigen-decomposition of the tangent tensor `[a, b, c]` (frame `u`, `w`, normal `n`):
/// `(k1, k2, d1, d2)` with k1 ≥ k2.
#[inline]
fn principal([a, b, c]: [f64; 3], u: DVec3, w: DVec3, n: DVec3) -> (f64, f64, DVec3, DVec3) {
    let half_diff = 0.5 * (a - c);
    // Plain sqrt, not `hypot`: the tensors are in normalised units, far from overflow, and
    // libm's hypot would cost 5 % of the default estimator's time.
    let radius = (half_diff * half_diff + b * b).sqrt();
    let mid = 0.5 * (a + c);
    let k1 = mid + radius;
    // Eigenvector of [[a, b], [b, c]] for k1: (b, k1 − a) or (k1 − c, b), whichever is
    // better conditioned; umbilic points (radius 0) take u.
    let (x, y) = if a >= c { (k1 - c, b) } else { (b, k1 - a) };
    let len = (x * x + y * y).sqrt();
    // One division for the three components.
    let d1 = if len > 0.0 {
        (u * x + w * y) * (1.0 / len)
    } else {
        u
    };
    (k1, mid - radius, d1, n.cross(d1))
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
    /// Fills every output from `principal(v) = (k1, k2, d1, d2)` in normalised units,
    /// converting to input units (`scale`: the normalisation's length unit); the direction
    /// vectors stay empty unless `directions`.
    fn from_fn(
        n: usize,
        scale: f64,
        directions: bool,
        principal: impl Fn(usize) -> (f64, f64, DVec3, DVec3) + Sync,
    ) -> Self {
        Self::from_batches(n, scale, directions, |vertices| {
            std::array::from_fn(|l| {
                if l < vertices.len() {
                    principal(vertices.start + l)
                } else {
                    (0.0, 0.0, DVec3::ZERO, DVec3::ZERO)
                }
            })
        })
    }

    /// [`from_fn`](Self::from_fn) with `principal` called on runs of up to [`BATCH`]
    /// consecutive vertices, lane `l` for the run's `l`-th vertex.
    fn from_batches(
        n: usize,
        scale: f64,
        directions: bool,
        principal: impl Fn(Range<usize>) -> [(f64, f64, DVec3, DVec3); BATCH] + Sync,
    ) -> Self {
        let inverse_scale = 1.0 / scale;
        let direction_len = if directions { n } else { 0 };
        let mut out = Self {
            k1: vec![0.0; n],
            k2: vec![0.0; n],
            mean: vec![0.0; n],
            gauss: vec![0.0; n],
            dir1: vec![Vec3::ZERO; direction_len],
            dir2: vec![Vec3::ZERO; direction_len],
        };
        let Curvature {
            k1,
            k2,
            mean,
            gauss,
            dir1,
            dir2,
        } = &mut out;
        let (mut dir1, mut dir2) = (dir1.chunks_mut(PARALLEL_MIN), dir2.chunks_mut(PARALLEL_MIN));
        let chunks: Vec<_> = k1
            .chunks_mut(PARALLEL_MIN)
            .zip(k2.chunks_mut(PARALLEL_MIN))
            .zip(mean.chunks_mut(PARALLEL_MIN))
            .zip(gauss.chunks_mut(PARALLEL_MIN))
            .enumerate()
            .map(|(c, (((k1, k2), mean), gauss))| {
                (
                    c * PARALLEL_MIN,
                    k1,
                    k2,
                    mean,
                    gauss,
                    dir1.next(),
                    dir2.next(),
                )
            })
            .collect();
        chunks.into_par_iter().for_each(
            |(start, k1_out, k2_out, mean, gauss, mut dir1, mut dir2)| {
                for first in (0..k1_out.len()).step_by(BATCH) {
                    let run = first..(first + BATCH).min(k1_out.len());
                    let lanes = principal(start + run.start..start + run.end);
                    for (i, &(k1, k2, d1, d2)) in run.zip(&lanes) {
                        [k1_out[i], k2_out[i], mean[i], gauss[i]] =
                            output_values(k1, k2, inverse_scale);
                        if let (Some(dir1), Some(dir2)) = (dir1.as_deref_mut(), dir2.as_deref_mut())
                        {
                            dir1[i] = d1.as_vec3();
                            dir2[i] = d2.as_vec3();
                        }
                    }
                }
            },
        );
        out
    }
}

impl Curvature {
    /// The values of each vertex from its `[k1, k2, H, K, _, _]` (as
    /// [`output_values`] gives them); no directions.
    fn from_packed_values(values: &[Packed]) -> Self {
        Self::from_packed_values_at(values, values.len(), |i| i)
    }

    /// The values of `len` entries, entry `i` those of vertex `vertex(i)` in `values` (as
    /// [`from_packed_values`](Self::from_packed_values) has them): all four columns in one
    /// pass.
    fn from_packed_values_at(
        values: &[Packed],
        len: usize,
        vertex: impl Fn(usize) -> usize + Sync,
    ) -> Self {
        let mut columns: [Vec<f32>; 4] = std::array::from_fn(|_| vec![0.0; len]);
        let [k1, k2, mean, gauss] = &mut columns;
        k1.par_chunks_mut(PARALLEL_MIN)
            .zip(k2.par_chunks_mut(PARALLEL_MIN))
            .zip(mean.par_chunks_mut(PARALLEL_MIN))
            .zip(gauss.par_chunks_mut(PARALLEL_MIN))
            .enumerate()
            .for_each(|(chunk, (((k1, k2), mean), gauss))| {
                let start = chunk * PARALLEL_MIN;
                let outputs = k1.iter_mut().zip(k2).zip(mean).zip(gauss);
                for (i, (((k1, k2), mean), gauss)) in (start..).zip(outputs) {
                    [*k1, *k2, *mean, *gauss, _, _] = values[vertex(i)];
                }
            });
        let [k1, k2, mean, gauss] = columns;
        Self {
            k1,
            k2,
            mean,
            gauss,
            dir1: Vec::new(),
            dir2: Vec::new(),
        }
    }
}

/// `[k1, k2, H, K]` in input units and f32, from principal curvatures in normalised units
/// (`inverse_scale`: one over the normalisation's length unit).
#[inline(always)]
fn output_values(k1: f64, k2: f64, inverse_scale: f64) -> [f32; 4] {
    let (k1, k2) = (k1 * inverse_scale, k2 * inverse_scale);
    [
        finite_f32(k1),
        finite_f32(k2),
        finite_f32(0.5 * (k1 + k2)),
        finite_f32(k1 * k2),
    ]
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

#[cfg(test)]
fn sym_sub(a: &Sym, b: &Sym) -> Sym {
    (f32x8::from(*a) - f32x8::from(*b)).to_array()
}

/// Frobenius norm of a symmetric tensor.
#[inline(always)]
fn sym_norm(m: &Sym) -> f32 {
    (m[0] * m[0] + m[3] * m[3] + m[5] * m[5] + 2.0 * (m[1] * m[1] + m[2] * m[2] + m[4] * m[4]))
        .sqrt()
}

/// Symmetric 3×3 tensor in world coordinates, components `xx xy xz yy yz zz`, then two
/// zero lanes, so that it loads and accumulates as one `f32x8`.
type Sym = [f32; 8];

/// A [`Sym`] as stored per vertex, without the zero lanes: 8 bytes per tensor less to hold
/// and to stream through the cache.
type Packed = [f32; 6];

#[inline(always)]
fn pack(m: &Sym) -> Packed {
    [m[0], m[1], m[2], m[3], m[4], m[5]]
}

#[inline(always)]
fn unpack(p: &Packed) -> Sym {
    [p[0], p[1], p[2], p[3], p[4], p[5], 0.0, 0.0]
}

/// The vertices' tangent planes (unit normals) and point areas, which the smoothing weighs
/// neighbours by.
struct TangentPlanes<'a> {
    normals: &'a [Vec3],
    areas: &'a [f64],
}

/// Squared edge lengths of a 1-ring ([`SurfaceMesh::ring_lengths_squared`]): the shortest
/// (`f64::MAX` for an isolated vertex), their sum and their count.
struct RingEdges {
    min: f64,
    sum: f64,
    count: usize,
}

impl RingEdges {
    /// The mean squared edge length (0 for an isolated vertex).
    #[inline(always)]
    fn mean(&self) -> f64 {
        self.sum / self.count.max(1) as f64
    }
}

/// What [`SurfaceMesh::normal_tilts`] finds at a vertex: the tangent correction δ of its
/// normal, `|δ| / (h·|S|)`, the ring's RMS edge length h and the fitted curvature |S|
/// (Frobenius norm). All zero where the ring does not span the plane.
#[derive(Debug, Clone, Copy, Default)]
struct Tilt {
    tilt: Vec3,
    ratio: f32,
    edge: f32,
    curvature: f32,
}

/// Read access to a pass's input while [`SurfaceMesh::update_in_place`] overwrites it: a
/// chunk's own entries (not yet overwritten), and the copied border entries for the others.
struct Before<'a, T> {
    own: &'a [T],
    start: usize,
    border: &'a [u32],
    border_values: &'a [T],
}

impl<'a, T> Before<'a, T> {
    /// Vertex `j`'s entry before the pass.
    #[inline(always)]
    fn get(&self, j: usize) -> &'a T {
        match self.own.get(j.wrapping_sub(self.start)) {
            Some(value) => value,
            None => {
                // Every neighbour outside the chunk is a border vertex.
                let slot = self.border.binary_search(&(j as u32));
                debug_assert!(slot.is_ok());
                &self.border_values[slot.unwrap_or(0)]
            }
        }
    }
}

/// The deeper averages of [`SurfaceMesh::noise_averages`]: per vertex, the tensor and the
/// share of it the last pass takes.
struct NoiseAverages {
    tensors: Vec<Packed>,
    share: Vec<f32>,
}

/// The weighted moments of [`SurfaceMesh::normal_tilts`]'s two fits over a ring (weights
/// 1/|t|²): second (tt), heights (th), third (ttt), normal differences (tg), and the sum of
/// |t|² for the RMS edge, one vertex at a time: the reference for the batched
/// accumulation, which must give the same bits.
#[cfg(test)]
#[derive(Debug, Clone, Copy, Default)]
struct TiltMoments {
    uu: f32,
    uw: f32,
    ww: f32,
    uh: f32,
    wh: f32,
    uuu: f32,
    uuw: f32,
    uww: f32,
    www: f32,
    ugu: f32,
    wgu: f32,
    ugw: f32,
    wgw: f32,
    sum_sq: f32,
}

#[cfg(test)]
impl TiltMoments {
    /// The tilt in `frame` from these moments over a ring of `ring_len` neighbours.
    #[inline(always)]
    fn tilt(&self, frame: &Frame, ring_len: usize) -> Tilt {
        let Self {
            uu,
            uw,
            ww,
            uh,
            wh,
            uuu,
            uuw,
            uww,
            www,
            ugu,
            wgu,
            ugw,
            wgw,
            ..
        } = *self;
        let edge = (self.sum_sq / ring_len.max(1) as f32).sqrt();
        let det = uu * ww - uw * uw;
        // The weighted moments are at most the neighbour count; a ring along one line leaves
        // the tilt across it undetermined.
        if det <= 1e-4 * (uu + ww) * (uu + ww) {
            return Tilt::default();
        }
        // S = [a b; b c] minimising Σ w |S t − g|²: the normal equations
        // [uu uw 0; uw uu+ww uw; 0 uw ww] (a, b, c) = (ugu, wgu + ugw, wgw), by Cramer's rule
        // in f64 (their determinant is det × (uu + ww)).
        let (m11, m12, m22) = (f64::from(uu), f64::from(uw), f64::from(ww));
        let (r1, r2, r3) = (f64::from(ugu), f64::from(wgu + ugw), f64::from(wgw));
        let inverse = 1.0 / (f64::from(det) * (m11 + m22));
        let a = ((r1 * ((m11 + m22) * m22 - m12 * m12)) - m12 * (r2 * m22 - r3 * m12)) * inverse;
        let b = (m11 * (r2 * m22 - r3 * m12) - r1 * m12 * m22) * inverse;
        let c = (m11 * ((m11 + m22) * r3 - m12 * r2) + m12 * m12 * (r1 - r3)) * inverse;
        let (a, b, c) = (a as f32, b as f32, c as f32);
        // The heights left once the curvature is accounted for are −δ·t, to second order.
        let b1 = -(uh + 0.5 * (a * uuu + 2.0 * b * uuw + c * uww));
        let b2 = -(wh + 0.5 * (a * uuw + 2.0 * b * uww + c * www));
        let inverse = 1.0 / det;
        let tilt =
            frame.u * ((b1 * ww - b2 * uw) * inverse) + frame.w * ((uu * b2 - uw * b1) * inverse);
        let curvature = (a * a + 2.0 * b * b + c * c).sqrt();
        Tilt {
            tilt,
            ratio: tilt.length() / (edge * curvature + f32::MIN_POSITIVE),
            edge,
            curvature,
        }
    }
}

/// A vertex's tangent frame in f32.
struct Frame {
    u: Vec3,
    w: Vec3,
    n: Vec3,
}

impl Frame {
    /// The same frame as [`tangent_frame`], in f32.
    #[inline(always)]
    fn new(n: Vec3) -> Self {
        if n == Vec3::ZERO {
            return Frame {
                u: Vec3::X,
                w: Vec3::Y,
                n,
            };
        }
        let sign = 1f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Frame {
            u: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            w: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }

    /// The tangent tensor `[kuu, kuw, kww]` of the world tensor `m` in this frame.
    #[inline(always)]
    fn tangent(&self, m: &Sym) -> [f32; 3] {
        let mu = sym_mul(m, self.u);
        [
            mu.dot(self.u),
            mu.dot(self.w),
            sym_mul(m, self.w).dot(self.w),
        ]
    }
}

/// `P m P` with `P = I − n nᵀ`: the part of `m` tangent to the plane of unit normal `n`
/// (the same as embedding its tangent components in any frame of that plane).
#[inline(always)]
fn project(m: &Sym, n: Vec3) -> Sym {
    let g = sym_mul(m, n);
    let h = g - n * (0.5 * g.dot(n));
    // m − n hᵀ − h nᵀ = m − n gᵀ − g nᵀ + (nᵀm n) n nᵀ.
    [
        m[0] - 2.0 * n.x * h.x,
        m[1] - (n.x * h.y + h.x * n.y),
        m[2] - (n.x * h.z + h.x * n.z),
        m[3] - 2.0 * n.y * h.y,
        m[4] - (n.y * h.z + h.y * n.z),
        m[5] - 2.0 * n.z * h.z,
        0.0,
        0.0,
    ]
}

/// `m · s`, all eight lanes at once. (Hot paths avoid `array::map`, which the compiler does
/// not always inline: as a call it cost the default estimator 6 %.)
#[inline(always)]
fn scaled(m: &Sym, s: f32) -> Sym {
    (f32x8::from(*m) * f32x8::splat(s)).to_array()
}

#[inline(always)]
fn sym_mul(m: &Sym, x: Vec3) -> Vec3 {
    Vec3::new(
        m[0] * x.x + m[1] * x.y + m[2] * x.z,
        m[1] * x.x + m[3] * x.y + m[4] * x.z,
        m[2] * x.x + m[4] * x.y + m[5] * x.z,
    )
}

/// A weighted sum of tangent tensors from nearby tangent planes, read out in a receiving
/// tangent plane as if each had been rotated into it (Rusinkiewicz 2004, section 3), but
/// without a rotation per neighbour.
///
/// A sender's tensor S (tangent to its normal m) read through the minimal rotation that takes
/// the receiver's plane (normal n) to m gives, for tangent vectors x, y of the receiver,
///
/// `Q(x, y) = xᵀS y − [(y·m)(xᵀS n) + (x·m)(yᵀS n)] / (1 + n·m) + O(θ⁴)`,
///
/// θ being the angle between the normals (the dropped term is `(x·m)(y·m)(nᵀS n)/(1+n·m)²`,
/// and `1/(1 + n·m) = ½ + O(θ²)` on a term that is already O(θ²)). Both remaining terms are
/// linear in S and in m ⊗ S, so senders are summed as `A = Σ w S` and `C_k = Σ w m_k S`
/// (24 floats) and the receiver's normal enters only at [`Transport::read`]:
/// `M = A − ½(G + Gᵀ)` with row k of G = `C_k n`, and `Q(x, y) = xᵀM y / Σ w`. Plain
/// projection (dropping the bracket) would shrink every neighbour by O(θ²), a bias of
/// 0.06–0.3 % on the regular accuracy meshes; with it the result matches the per-neighbour
/// rotation to four digits. The face stage, where each receiver is known as it is summed,
/// takes the rotation exactly instead (`batch.rs`): the truncation's O(θ⁴) bias is uniform
/// on a sphere, so twicing, which cancels the ring averages' own, could not remove it there.
#[derive(Default)]
struct Transport {
    a: f32x8,
    c: [f32x8; 3],
    weight: f32,
}

impl Transport {
    /// Adds `weight ×` a sender: four 8-lane multiply-adds (two lanes idle).
    #[inline(always)]
    fn add(&mut self, weight: f32, tensor: &Sym, normal: Vec3) {
        self.weight += weight;
        let s = f32x8::from(*tensor);
        self.a += s * f32x8::splat(weight);
        self.c[0] += s * f32x8::splat(weight * normal.x);
        self.c[1] += s * f32x8::splat(weight * normal.y);
        self.c[2] += s * f32x8::splat(weight * normal.z);
    }

    /// Adds `weight ×` a tensor already tangent to the receiving plane (the receiver's own):
    /// its correction `S·n` is zero, so it needs no `C` terms.
    #[inline(always)]
    fn add_own(&mut self, weight: f32, tensor: &Sym) {
        self.weight += weight;
        self.a += f32x8::from(*tensor) * f32x8::splat(weight);
    }

    /// The senders' sum read in the plane of unit normal `n`, still unnormalised and with
    /// components along `n` (which tangent read-outs ignore).
    #[inline(always)]
    fn corrected(&self, n: Vec3) -> Sym {
        let g = [
            sym_mul(&self.c[0].to_array(), n),
            sym_mul(&self.c[1].to_array(), n),
            sym_mul(&self.c[2].to_array(), n),
        ];
        let a = self.a.to_array();
        [
            a[0] - g[0].x,
            a[1] - 0.5 * (g[0].y + g[1].x),
            a[2] - 0.5 * (g[0].z + g[2].x),
            a[3] - g[1].y,
            a[4] - 0.5 * (g[1].z + g[2].y),
            a[5] - g[2].z,
            0.0,
            0.0,
        ]
    }

    /// The tangent tensor `[kuu, kuw, kww]` in `frame`: the weighted mean of the senders.
    #[inline(always)]
    fn read(&self, frame: &Frame) -> [f32; 3] {
        if self.weight <= 0.0 {
            return [0.0; 3];
        }
        let inverse = 1.0 / self.weight;
        let [kuu, kuw, kww] = frame.tangent(&self.corrected(frame.n));
        [kuu * inverse, kuw * inverse, kww * inverse]
    }

    /// The weighted mean of the senders as a world tensor tangent to the unit normal `n`
    /// (what [`read`](Self::read) gives, embedded back, without building a frame).
    #[inline(always)]
    fn mean_in_plane(&self, n: Vec3) -> Sym {
        if self.weight <= 0.0 {
            return [0.0; 8];
        }
        let inverse = 1.0 / self.weight;
        scaled(&project(&self.corrected(n), n), inverse)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::{Surface, Tessellation, tessellate};

    /// A jittered torus of 73,728 vertices: several [`VERTEX_CHUNK`]s, with the ragged chunk
    /// borders the spatial order leaves on a jittered mesh.
    #[test]
    fn batched_tilts_are_the_one_vertex_tilts() {
        // Jittered, with rims and a hole: rings of several lengths, so lanes finish at
        // different steps; one zero normal; batches of consecutive and of scattered vertices,
        // full and partial.
        let (positions, indices) = crate::shapes::holed_cylinder(11);
        let mesh = SurfaceMesh::new(&positions, &indices).expect("valid mesh");
        let n = mesh.vertex_count();
        let mut normals = mesh.normals().to_vec();
        normals[5] = Vec3::ZERO;
        let lengths: std::collections::BTreeSet<usize> =
            (0..n).map(|v| mesh.neighbors(v).len()).collect();
        assert!(lengths.len() >= 3, "ring lengths {lengths:?}");
        let consecutive = (0..n).collect::<Vec<_>>();
        let scattered = (0..n).step_by(37).chain([5, n - 1]).collect::<Vec<_>>();
        let bits = |t: &Tilt| {
            [t.tilt.x, t.tilt.y, t.tilt.z, t.ratio, t.edge, t.curvature].map(f32::to_bits)
        };
        let mut nonzero = 0;
        for order in [consecutive, scattered] {
            for (k, vertices) in order.chunks(BATCH).enumerate() {
                // Every third batch is cut short, so some lanes are never used.
                let vertices = &vertices[..if k % 3 == 2 {
                    3.min(vertices.len())
                } else {
                    vertices.len()
                }];
                let tilts = mesh.normal_tilts(vertices, |j| normals[j]);
                for (l, tilt) in tilts.iter().enumerate() {
                    let expected = match vertices.get(l) {
                        Some(&v) if normals[v] != Vec3::ZERO => {
                            mesh.normal_tilt(v, &Frame::new(normals[v]), |j| normals[j])
                        }
                        _ => Tilt::default(),
                    };
                    assert_eq!(bits(tilt), bits(&expected), "lane {l} of {vertices:?}");
                    nonzero += usize::from(tilt.ratio != 0.0);
                }
            }
        }
        assert!(nonzero > n / 2, "only {nonzero} tilts computed");
    }

    /// A jittered torus of three vertex chunks, the last one short, with a vertex count that
    /// leaves a batch of the chunk-wise passes short too.
    fn torus_of_several_chunks() -> crate::shapes::TestSurface {
        tessellate(
            Surface::Torus {
                major: 1.0,
                minor: 0.4,
            },
            385,
            191,
            Tessellation::Jittered { amount: 0.5 },
            7,
        )
    }

    /// The default estimator's refined normals and raw world tensors.
    fn refined_and_raw(mesh: &SurfaceMesh) -> (Vec<Vec3>, Vec<Packed>) {
        let mut tensors = vec![[0.0f32; 6]; mesh.vertex_count()];
        let normals = mesh.refined_normals(mesh.face_averaged_normals(), &mut tensors);
        mesh.raw_world_tensors(&normals, &mut tensors);
        (normals, tensors)
    }

    /// [`SurfaceMesh::noise_averages`] computes each level only as far from the noisy vertices
    /// as the later levels read it. Where the last pass reads it (the noisy vertices and their
    /// rings), it must hold exactly what iterating the average over every vertex gives.
    #[test]
    fn noise_averages_within_their_reach_match_averaging_everywhere() {
        let mut torus = tessellate(
            Surface::Torus {
                major: 1.0,
                minor: 0.4,
            },
            64,
            32,
            Tessellation::Regular,
            1,
        );
        // Noise on one patch only, so that most of the mesh lies beyond the reach.
        add_noisy_patch(&mut torus);
        let mesh = SurfaceMesh::new(&torus.positions, &torus.indices).expect("torus");
        let (normals, mut once) = refined_and_raw(&mesh);
        let planes = TangentPlanes {
            normals: &normals,
            areas: mesh.point_areas(),
        };
        let second = mesh.first_average(&planes, &mesh.chunk_border(), &mut once);
        let noisy = second.iter().filter(|&&share| share > 0.0).count();
        assert!(
            noisy > 0 && noisy < mesh.vertex_count() / 4,
            "{noisy} noisy vertices of {}",
            mesh.vertex_count()
        );

        let limited = mesh
            .noise_averages(&planes, &once, &second)
            .expect("noisy vertices");
        let mut everywhere = once.clone();
        for _ in 2..NOISE_AVERAGES {
            everywhere = (0..mesh.vertex_count())
                .map(|v| pack(&mesh.ring_mean(&planes, &everywhere, v)))
                .collect();
        }
        let mut compared = 0;
        for v in (0..mesh.vertex_count()).filter(|&v| limited.share[v] > 0.0) {
            for j in std::iter::once(v).chain(mesh.neighbors(v).iter().map(|&j| j as usize)) {
                assert_eq!(limited.tensors[j], everywhere[j], "vertex {j}");
                compared += 1;
            }
        }
        assert!(compared > noisy / 2, "{compared} compared");
        // Beyond the reach the levels were not computed: the limit did skip work.
        assert!((0..mesh.vertex_count()).any(|v| limited.tensors[v] != everywhere[v]));
    }

    /// Adds noise of a fifth of an edge along the normals to a patch of `torus`, so that its
    /// vertices read as noise to the default estimator.
    fn add_noisy_patch(torus: &mut crate::shapes::TestSurface) {
        let h = torus.mean_edge_length() as f32;
        for (i, (p, n)) in torus.positions.iter_mut().zip(&torus.normals).enumerate() {
            if p.x > 0.8 && p.y.abs() < 0.4 {
                let pseudo_random = ((i as f32 * 12.9898).sin() * 43758.547).fract();
                *p += *n * (0.2 * h * (pseudo_random - 0.5));
            }
        }
    }

    /// [`SurfaceMesh::first_average`] overwrites the raw tensors chunk by chunk, eight
    /// vertices' read-outs at a time; every vertex, those whose rings cross into other chunks
    /// and those of a short batch included, must get what averaging a separate copy of the
    /// raw tensors one vertex at a time gives, bit for bit, and so must its second-average
    /// share, on a mesh where the shares span twicing to noise.
    #[test]
    fn first_average_in_place_matches_averaging_a_copy() {
        let mut torus = torus_of_several_chunks();
        add_noisy_patch(&mut torus);
        let mesh = SurfaceMesh::new(&torus.positions, &torus.indices).expect("torus");
        let n = mesh.vertex_count();
        assert!(n > 2 * VERTEX_CHUNK, "{n} vertices: several chunks");
        assert!(!n.is_multiple_of(BATCH), "{n} vertices: a short batch");
        let (normals, raw) = refined_and_raw(&mesh);
        let planes = TangentPlanes {
            normals: &normals,
            areas: mesh.point_areas(),
        };
        let mut in_place = raw.clone();
        let second = mesh.first_average(&planes, &mesh.chunk_border(), &mut in_place);
        let crossing = (0..n)
            .filter(|&v| {
                let chunk = v / VERTEX_CHUNK;
                mesh.neighbors(v)
                    .iter()
                    .any(|&j| j as usize / VERTEX_CHUNK != chunk)
            })
            .count();
        assert!(crossing > 0, "no ring crosses a chunk border");
        for (v, average) in in_place.iter().enumerate() {
            let mean = mesh.ring_mean(&planes, &raw, v);
            assert_eq!(*average, pack(&mean), "vertex {v}");
            let disagreement = disagreement(&unpack(&raw[v]), &mean);
            let share = share_between(disagreement, SCATTER, NOISE)
                - (1.0 - share_between(disagreement, TWICING_FULL, TWICING_NONE));
            assert_eq!(second[v].to_bits(), share.to_bits(), "vertex {v}");
        }
        for (name, count) in [
            ("twicing", second.iter().filter(|&&s| s == -1.0).count()),
            (
                "blend",
                second.iter().filter(|&&s| s > -1.0 && s < 0.0).count(),
            ),
            ("noise", second.iter().filter(|&&s| s > 0.0).count()),
        ] {
            assert!(count > 0, "no vertex takes {name}");
        }
    }

    /// The last pass reads out eight vertices side by side; each must get what the one-vertex
    /// last pass gives, bit for bit, values and directions: on a torus whose shares span
    /// twicing, blends and noise (some vertices reading the deeper average, in part or in
    /// full), and on a fine torus far from the origin, where the rounding rule raises
    /// twicing's share.
    #[test]
    fn batched_last_pass_is_the_one_vertex_last_pass() {
        let mut noisy = torus_of_several_chunks();
        add_noisy_patch(&mut noisy);
        let mut far = tessellate(
            Surface::Torus {
                major: 1.0,
                minor: 0.4,
            },
            96,
            48,
            Tessellation::Regular,
            1,
        );
        for p in &mut far.positions {
            *p += Vec3::splat(3000.0);
        }
        let (mut deep_lanes, mut rounding_lanes) = (0, 0);
        for torus in [noisy, far] {
            let mesh = SurfaceMesh::new(&torus.positions, &torus.indices).expect("torus");
            let (normals, mut tensors) = refined_and_raw(&mesh);
            let planes = TangentPlanes {
                normals: &normals,
                areas: mesh.point_areas(),
            };
            let (_, second, deep) = mesh.smoothed_averages(&planes, &mut tensors);
            let n = mesh.vertex_count();
            if let Some(deep) = &deep {
                deep_lanes += deep.share.iter().filter(|&&share| share > 0.0).count();
            }
            for first in (0..n).step_by(BATCH).chain([n - 3]) {
                let run = first..(first + BATCH).min(n);
                let pass = mesh.last_pass(
                    &planes,
                    run.clone(),
                    |j| &tensors[j],
                    &second,
                    deep.as_ref(),
                );
                let values = pass.principal_values();
                for (l, v) in run.enumerate() {
                    let reference = mesh.one_vertex_last_pass(
                        &planes,
                        v,
                        |j| &tensors[j],
                        &second,
                        deep.as_ref(),
                    );
                    let (k1, k2, d1, d2) = pass.principal(l);
                    let bits = |(k1, k2, d1, d2): (f64, f64, DVec3, DVec3)| {
                        [k1, k2, d1.x, d1.y, d1.z, d2.x, d2.y, d2.z].map(f64::to_bits)
                    };
                    assert_eq!(bits((k1, k2, d1, d2)), bits(reference), "vertex {v}");
                    assert_eq!(values[l].0.to_bits(), k1.to_bits(), "vertex {v} k1");
                    assert_eq!(values[l].1.to_bits(), k2.to_bits(), "vertex {v} k2");
                    if second[v] < 0.0 {
                        let frame = Frame::new(normals[v]);
                        let [kuu, kuw, kww] = frame.tangent(&unpack(&tensors[v]));
                        let level = (kuu * kuu + 2.0 * kuw * kuw + kww * kww).sqrt();
                        let edges = mesh
                            .with_ring_scratch(v, |lengths| mesh.ring_lengths_squared(v, lengths));
                        if mesh.rounding_second_share(v, &edges, level) > second[v] {
                            rounding_lanes += 1;
                        }
                    }
                }
            }
        }
        assert!(deep_lanes > 0, "no vertex reads the deeper average");
        assert!(rounding_lanes > 0, "the rounding rule raises no share");
    }

    /// [`SurfaceMesh::curvature_values`] computes the default's last pass in place, chunk
    /// by chunk; its values must be those of [`SurfaceMesh::curvature`] bit for bit, on a
    /// mesh of several chunks with ragged borders and a noisy patch (whose vertices read the
    /// deeper average).
    #[test]
    fn values_alone_match_the_full_estimate() {
        let mut torus = torus_of_several_chunks();
        add_noisy_patch(&mut torus);
        let mesh = SurfaceMesh::new(&torus.positions, &torus.indices).expect("torus");
        assert!(mesh.vertex_count() > 2 * VERTEX_CHUNK);
        for method in CurvatureMethod::ALL {
            let full = mesh.curvature(method);
            let values = mesh.curvature_values(method);
            assert_eq!(values.k1, full.k1, "{method:?} k1");
            assert_eq!(values.k2, full.k2, "{method:?} k2");
            assert_eq!(values.mean, full.mean, "{method:?} mean");
            assert_eq!(values.gauss, full.gauss, "{method:?} gauss");
            assert!(values.dir1.is_empty() && values.dir2.is_empty());
        }
    }

    /// [`SurfaceMesh::into_curvature_values`] frees the surface as it goes; its values must
    /// be those of [`SurfaceMesh::curvature_values`], scattered to the input vertices, bit for
    /// bit, for every method. The input is a triangle soup (three input vertices per face,
    /// welded back into a jittered torus of several chunks), so that the scatter maps
    /// several input vertices to each surface vertex.
    #[test]
    fn consumed_surface_gives_the_scattered_values() {
        let torus = torus_of_several_chunks();
        let soup: Vec<Vec3> = torus
            .indices
            .iter()
            .map(|&i| torus.positions[i as usize])
            .collect();
        let corners: Vec<u32> = (0..soup.len() as u32).collect();
        let mesh = SurfaceMesh::new(&soup, &corners).expect("torus");
        assert!(mesh.vertex_count() > 2 * VERTEX_CHUNK);
        assert_eq!(mesh.original_vertex_count(), soup.len());
        for method in CurvatureMethod::ALL {
            let expected = mesh.curvature_values(method);
            let consumed = mesh.clone().into_curvature_values(method);
            assert_eq!(consumed.k1, mesh.scatter(&expected.k1), "{method:?} k1");
            assert_eq!(consumed.k2, mesh.scatter(&expected.k2), "{method:?} k2");
            assert_eq!(
                consumed.mean,
                mesh.scatter(&expected.mean),
                "{method:?} mean"
            );
            assert_eq!(
                consumed.gauss,
                mesh.scatter(&expected.gauss),
                "{method:?} gauss"
            );
            assert!(consumed.dir1.is_empty() && consumed.dir2.is_empty());
        }
    }
}
