//! Mesh saliency: C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh Saliency", SIGGRAPH 2005.
//!
//! Saliency marks the regions whose curvature stands out from their surroundings at some
//! scale (eyes, nose, vents), as a centre-surround difference of Gaussian-weighted curvature.
//! The saliency-highlight style of Byun & Jung 2011 (eq. 4) reads it per vertex in [0, 1].
//!
//! ```
//! use bevy_xtoon::geometry::{SaliencyOptions, SurfaceMesh, shapes};
//!
//! let torus = shapes::torus(1.0, 0.4, 96, 48);
//! let mesh = SurfaceMesh::new(&torus.positions, &torus.indices).unwrap();
//! // Exact on a mesh this coarse, fast on dense ones.
//! let saliency = mesh.scatter(&mesh.saliency(&SaliencyOptions::auto()).unwrap());
//! assert!(saliency.iter().all(|s| (0.0..=1.0).contains(s)));
//! ```
//!
//! # Definition
//!
//! For every surface vertex `v` of a [`SurfaceMesh`] (in coordinates normalised by the
//! bounding-box diagonal):
//!
//! 1. `C(x)`: the signed mean curvature H of the default estimator
//!    ([`CurvatureMethod::default`]), or |H| with [`SaliencyCurvature::AbsMean`].
//! 2. ε = 0.3 % of the bounding-box diagonal ([`DEFAULT_SALIENCY_EPSILON`]; which box:
//!    [`SaliencyBoundingBox`]); scales σᵢ ∈ {2ε, 3ε, 4ε, 5ε, 6ε} ([`SALIENCY_SCALES`]).
//! 3. `G(v, σ)`: the Gaussian-weighted mean of C over every vertex x with |x − v| < 2σ
//!    (Euclidean distance, v itself included), weight exp(−|x − v|² / (2σ²)).
//! 4. `Sᵢ(v) = |G(v, σᵢ) − G(v, 2σᵢ)|`.
//! 5. Each Sᵢ is normalised to [0, 1], then multiplied by (M − m̄)², where M (= 1) is its
//!    maximum and m̄ the mean of its local maxima other than the global one. A local maximum
//!    is ≥ every 1-ring neighbour; with none, m̄ = 0. Maps with one dominant peak are
//!    promoted, maps with many similar peaks suppressed (Itti et al. 1998).
//! 6. `S = Σᵢ Sᵢ`, normalised to [0, 1].
//!
//! # Choices where the paper leaves room
//!
//! - **Normalising** (steps 5 and 6) is min–max: `(s − min) / (max − min)`.
//! - **Flat maps.** A map whose range is at most 1e-6 × max |C| is rounding noise of the f32
//!   curvature, not shape: it gets weight 0. If every map is flat (a plane, a sphere, a
//!   single triangle, constant C) the saliency is 0 everywhere.
//! - **Ties.** Two normalised values within 1e-9 count as equal in the local-maximum test
//!   ("≥"): mathematically tied neighbours (two vertices that only see each other have
//!   exactly the same Sᵢ) must not be split by rounding.
//! - **The global maximum** is one vertex, the first (lowest surface index) holding the
//!   maximum; a second vertex tied with it is an ordinary local maximum.
//! - **Which vertices.** Isolated vertices (in no triangle) take no part: they are not summed,
//!   not local maxima, and get 0. Non-finite curvature values count as 0.
//! - **The bounding box** is by default the box aligned with the surface's principal axes
//!   ([`SaliencyBoundingBox::Principal`]), whose diagonal turns with the model, so a rigid
//!   motion leaves ε, and the saliency, unchanged. The axis-aligned box of the input (the
//!   paper's literal reading, [`SaliencyBoundingBox::AxisAligned`]) grows when a model is
//!   turned: 4 % for a torus turned by about a radian. For a model posed along its axes the
//!   two agree (nefertiti_lowres: the principal diagonal is 0.974 of the axis-aligned one).
//!   Where the covariance is isotropic (spheres, cubes) the principal frame is not
//!   determined and the principal box follows the pose like the axis-aligned one.
//! - **Signed or unsigned C.** Sᵢ is blind to flipping the sign of C everywhere, so signed H
//!   and |H| differ only where H changes sign: |H| folds saddles (H < 0) onto bumps and
//!   makes a bump–saddle transition less salient.
//!
//! # Exact mode
//!
//! [`SaliencyMode::Exact`] evaluates the definition as written, in f64. Vertices are
//! counting-sorted into a uniform grid of cells half the largest cutoff (2 · 12ε) wide. For
//! each cell the runs of source cells within reach of the cell are listed once; each vertex
//! then skips the runs out of its own reach and compacts the sources within 24ε. One such
//! query serves all eight distinct widths (σᵢ and 2σᵢ): with u = d²/(2ε²) the weight of
//! width kε is e^(−u/k²), and every k² divides 14400, so all eight weights are integer
//! powers of b = e^(−u/14400): one degree-6 polynomial and 23 multiplications per pair, in
//! four-lane loops that the compiler vectorises (built for AVX2 + FMA as well, chosen at run
//! time). Cells are processed in parallel with rayon. Memory is O(n): the grid, a sorted
//! copy of positions and curvature, five values per vertex, and one scratch list per thread.
//! The cost grows with the vertices within 24ε of each vertex, quadratically under
//! refinement: about 750 pairs per vertex on nefertiti_lowres.
//!
//! # Fast mode
//!
//! [`SaliencyMode::Fast`] computes each of the eight Gaussian means G(·, σ) on its own
//! lattice of cells σ / `cells_per_sigma` wide, laid in the surface's principal frame (so
//! the approximation is as pose-invariant as the definition):
//!
//! 1. vertices are clustered by cell; a cluster keeps its centroid, its vertex count (its
//!    mass), its curvature sum, the first moment Σ (x − c)(C(x) − C̄) and its spread;
//! 2. at each centroid, G and ∇G are summed over the clusters within reach: each cluster
//!    weighs its mass at its centroid, its curvature sum is corrected to first order for the
//!    curvature varying across it, and it counts by the fraction of it inside the 2σ sphere
//!    (a linear ramp across its spread), so the hard cutoff splits a straddling cluster. The
//!    gradient includes the derivative of that fraction, the flux of vertices crossing the
//!    sphere as the query moves: the weight at the cutoff is e⁻² ≈ 0.14, so this term is as
//!    large as the Gaussian's own gradient, and without it the result is only first-order
//!    accurate in the cell size;
//! 3. each vertex takes its cluster's G plus ∇G · (v − centroid).
//!
//! Where cells would hold fewer than 1.25 vertices on average (the mesh is coarse for that
//! width), the width is summed exactly over the vertices instead, which then costs no
//! more. Steps 4–6 of the definition then run unchanged on the per-vertex values. The cost
//! per vertex is bounded however dense the mesh: eight hash insertions and eight linear
//! extrapolations, plus the cluster sums, whose total depends on the surface area over ε²
//! and `cells_per_sigma`⁴, not on the vertex count. The error falls as 1/`cells_per_sigma`²;
//! `docs/saliency.md` charts time against agreement with exact.
//!
//! On coarse meshes exact is the cheaper of the two (at the default quality, below about
//! 35k vertices for a bust-like model). [`SaliencyMode::Auto`] samples the exact cost and
//! picks whichever is cheaper, so it suits analysis of arbitrary meshes on load.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::DVec3;
use rayon::prelude::*;

use super::{CurvatureMethod, SurfaceMesh};

/// ε of Lee et al. 2005: 0.3 % of the bounding-box diagonal.
pub const DEFAULT_SALIENCY_EPSILON: f64 = 0.003;

/// The centre scales σᵢ of the centre-surround operator, in units of ε.
pub const SALIENCY_SCALES: [f64; 5] = [2.0, 3.0, 4.0, 5.0, 6.0];

/// The eight distinct Gaussian widths the five scales need (σᵢ and 2σᵢ), in units of ε.
const WIDTHS: [f64; 8] = [2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0];

/// For scale i: (index of σᵢ, index of 2σᵢ) in [`WIDTHS`].
const SCALE_WIDTHS: [(usize, usize); 5] = [(0, 2), (1, 4), (2, 5), (3, 6), (4, 7)];

/// Default fast-mode lattice resolution: cells per Gaussian width σ.
pub const DEFAULT_CELLS_PER_SIGMA: f64 = 2.0;

/// How the Gaussian-weighted means are computed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SaliencyMode {
    /// The definition, summed over every vertex in range: the cost per vertex is the number
    /// of vertices within 24ε (the largest 2σ), so the total grows quadratically under
    /// refinement.
    #[default]
    Exact,
    /// Vertices clustered on a lattice per Gaussian width, the means evaluated at the
    /// cluster centroids and extrapolated to the vertices: cost per vertex bounded whatever
    /// the density.
    Fast {
        /// Lattice cells per Gaussian width σ (the quality knob), in `[1, 16]`. Higher is
        /// closer to [`SaliencyMode::Exact`] (the error falls as 1/`cells_per_sigma`²) and
        /// slower (roughly quadratically: 13× from 1 to 4 on a 540k-vertex mesh).
        cells_per_sigma: f64,
    },
    /// Exact where it is cheaper than fast at this quality (coarse meshes: fewer than
    /// [`AUTO_EXACT_PAIRS_PER_CELL_PER_SIGMA`] × `cells_per_sigma` vertices within 24ε of a
    /// vertex, on average over a sample), else [`SaliencyMode::Fast`]. For analysing
    /// meshes of any size on load.
    Auto {
        /// As for [`SaliencyMode::Fast`].
        cells_per_sigma: f64,
    },
}

impl SaliencyMode {
    /// Fast mode at [`DEFAULT_CELLS_PER_SIGMA`].
    pub const FAST: SaliencyMode = SaliencyMode::Fast {
        cells_per_sigma: DEFAULT_CELLS_PER_SIGMA,
    };

    /// Auto mode at [`DEFAULT_CELLS_PER_SIGMA`].
    pub const AUTO: SaliencyMode = SaliencyMode::Auto {
        cells_per_sigma: DEFAULT_CELLS_PER_SIGMA,
    };
}

/// [`SaliencyMode::Auto`] runs exact below this many vertices within 24ε of a vertex per
/// unit of `cells_per_sigma`. Measured break-even on nefertiti_lowres (750 pairs per
/// vertex, `docs/saliency_results.md`): exact 0.106 s, fast 0.059, 0.127 and 0.240 s at 1,
/// 2 and 4 cells per σ, so exact wins below about 420 × `cells_per_sigma` pairs.
pub const AUTO_EXACT_PAIRS_PER_CELL_PER_SIGMA: f64 = 420.0;

/// Which per-vertex curvature the saliency measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SaliencyCurvature {
    /// Signed mean curvature H, as in Lee et al. 2005.
    #[default]
    SignedMean,
    /// Unsigned |H|.
    AbsMean,
}

/// Which box's diagonal ε is a fraction of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SaliencyBoundingBox {
    /// The box aligned with the principal axes of the surface (area-weighted covariance of
    /// the vertex positions): it turns with the model, so saliency is pose-invariant.
    #[default]
    Principal,
    /// The axis-aligned box of the input positions (the normalisation of [`SurfaceMesh`]);
    /// its diagonal, and so the saliency, changes when the model is rotated.
    AxisAligned,
}

/// Parameters of [`mesh_saliency`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaliencyOptions {
    /// Exact or fast evaluation.
    pub mode: SaliencyMode,
    /// Signed or unsigned mean curvature.
    pub curvature: SaliencyCurvature,
    /// ε as a fraction of the bounding-box diagonal, in `[1e-5, 0.05]`.
    pub epsilon: f64,
    /// The box whose diagonal ε refers to.
    pub bounding_box: SaliencyBoundingBox,
}

impl Default for SaliencyOptions {
    fn default() -> Self {
        Self {
            mode: SaliencyMode::Exact,
            curvature: SaliencyCurvature::SignedMean,
            epsilon: DEFAULT_SALIENCY_EPSILON,
            bounding_box: SaliencyBoundingBox::Principal,
        }
    }
}

impl SaliencyOptions {
    /// Default options in fast mode.
    pub fn fast() -> Self {
        Self {
            mode: SaliencyMode::FAST,
            ..Self::default()
        }
    }

    /// Default options in auto mode (exact where cheaper, else fast).
    pub fn auto() -> Self {
        Self {
            mode: SaliencyMode::AUTO,
            ..Self::default()
        }
    }
}

/// Why saliency cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SaliencyError {
    /// The curvature slice does not have one value per surface vertex.
    #[error("got {found} curvature values for {expected} surface vertices")]
    CurvatureLength {
        /// Surface vertex count.
        expected: usize,
        /// Length of the curvature slice.
        found: usize,
    },
    /// ε is not finite or outside `[1e-5, 0.05]`.
    #[error("saliency epsilon must be in [1e-5, 0.05] of the bounding-box diagonal, got {0}")]
    InvalidEpsilon(f64),
    /// The fast-mode quality is not finite or outside `[1, 16]`.
    #[error("fast saliency cells_per_sigma must be in [1, 16], got {0}")]
    InvalidCellsPerSigma(f64),
}

impl SurfaceMesh {
    /// Saliency of every surface vertex, in `[0, 1]`, from the default curvature estimator
    /// ([`CurvatureMethod::default`]). See [`mesh_saliency`].
    pub fn saliency(&self, options: &SaliencyOptions) -> Result<Vec<f32>, SaliencyError> {
        let curvature = self.curvature(CurvatureMethod::default());
        mesh_saliency(self, &curvature.mean, options)
    }
}

/// Saliency of every surface vertex of `mesh`, in `[0, 1]`, from `mean_curvature` (one
/// value per surface vertex, any units). Non-finite curvature counts as zero; isolated
/// vertices (in no triangle) take no part and get 0. See the module documentation for the
/// definition.
pub fn mesh_saliency(
    mesh: &SurfaceMesh,
    mean_curvature: &[f32],
    options: &SaliencyOptions,
) -> Result<Vec<f32>, SaliencyError> {
    let n = mesh.vertex_count();
    if mean_curvature.len() != n {
        return Err(SaliencyError::CurvatureLength {
            expected: n,
            found: mean_curvature.len(),
        });
    }
    if !(options.epsilon.is_finite() && (1e-5..=0.05).contains(&options.epsilon)) {
        return Err(SaliencyError::InvalidEpsilon(options.epsilon));
    }
    if let SaliencyMode::Fast { cells_per_sigma } | SaliencyMode::Auto { cells_per_sigma } =
        options.mode
        && !(cells_per_sigma.is_finite() && (1.0..=16.0).contains(&cells_per_sigma))
    {
        return Err(SaliencyError::InvalidCellsPerSigma(cells_per_sigma));
    }

    let active: Vec<u32> = (0..n as u32)
        .filter(|&v| !mesh.neighbors(v as usize).is_empty())
        .collect();
    if active.is_empty() {
        return Ok(vec![0.0; n]);
    }
    let all_positions = mesh.normalized_positions();
    let points: Vec<DVec3> = active.iter().map(|&v| all_positions[v as usize]).collect();
    let curvature: Vec<f64> = active
        .iter()
        .map(|&v| {
            let c = mean_curvature[v as usize];
            let c = if c.is_finite() { c as f64 } else { 0.0 };
            match options.curvature {
                SaliencyCurvature::SignedMean => c,
                SaliencyCurvature::AbsMean => c.abs(),
            }
        })
        .collect();
    let epsilon = saliency_epsilon(mesh, options);
    let mode = match options.mode {
        SaliencyMode::Auto { cells_per_sigma } => {
            let threshold = AUTO_EXACT_PAIRS_PER_CELL_PER_SIGMA * cells_per_sigma;
            if exact_pairs_per_vertex(&points, epsilon) < threshold {
                SaliencyMode::Exact
            } else {
                SaliencyMode::Fast { cells_per_sigma }
            }
        }
        mode => mode,
    };
    let scale_maps = match mode {
        SaliencyMode::Exact | SaliencyMode::Auto { .. } => {
            exact_scale_maps(&points, &curvature, epsilon)
        }
        SaliencyMode::Fast { cells_per_sigma } => {
            // The lattice is laid in the principal frame, so it moves with the model and
            // the approximation does not depend on the pose.
            let frame = PrincipalFrame::of(mesh);
            let in_frame: Vec<DVec3> = points.iter().map(|&p| frame.to_frame(p)).collect();
            fast_scale_maps(&in_frame, &curvature, epsilon, cells_per_sigma)
        }
    };
    let noise_floor = NOISE_FLOOR * curvature.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    Ok(combine_scales(mesh, &active, &scale_maps, noise_floor))
}

/// ε in the normalised coordinates of [`SurfaceMesh::normalized_positions`] (where the
/// axis-aligned bounding-box diagonal is 1) for `options`.
pub fn saliency_epsilon(mesh: &SurfaceMesh, options: &SaliencyOptions) -> f64 {
    match options.bounding_box {
        SaliencyBoundingBox::AxisAligned => options.epsilon,
        SaliencyBoundingBox::Principal => options.epsilon * principal_box_diagonal(mesh),
    }
}

/// Below this fraction of max |C|, differences of Gaussian means are rounding noise of the
/// f32 curvature (about 6e-8 relative), not shape.
const NOISE_FLOOR: f64 = 1e-6;

/// Values of a normalised map closer than this are equal for the local-maximum test:
/// mathematically tied neighbours (two vertices that only see each other have exactly the
/// same |G(σ) − G(2σ)|) must not be split by rounding.
const TIE: f64 = 1e-9;

/// Normalises each scale map, weights it by Lee's (M − m̄)² and sums; the sum is normalised
/// again. Returns one value per surface vertex (0 for inactive ones).
fn combine_scales(
    mesh: &SurfaceMesh,
    active: &[u32],
    scale_maps: &[[f64; 5]],
    noise_floor: f64,
) -> Vec<f32> {
    let n = mesh.vertex_count();
    let mut local = vec![u32::MAX; n];
    for (i, &v) in active.iter().enumerate() {
        local[v as usize] = i as u32;
    }
    let mut total = vec![0.0f64; active.len()];
    for (scale, _) in SALIENCY_SCALES.iter().enumerate() {
        let values: Vec<f64> = par_map_indices(active.len(), |i| scale_maps[i][scale]);
        let (lo, hi) = min_max(&values);
        let range = hi - lo;
        if !(range > noise_floor && range.is_finite()) {
            continue;
        }
        let normalised: Vec<f64> = par_map_indices(values.len(), |i| (values[i] - lo) / range);
        // The global maximum: the first vertex holding the largest value (normalised to 1).
        let global = normalised.iter().position(|&s| s >= 1.0).unwrap_or(0);
        // Local maxima, summed in fixed chunks so the result does not depend on how the
        // threads split the work.
        let local_max_sum = |chunk: usize| {
            let start = chunk * COMBINE_CHUNK;
            (start..(start + COMBINE_CHUNK).min(active.len()))
                .filter(|&i| {
                    let s = normalised[i];
                    i != global
                        && mesh
                            .neighbors(active[i] as usize)
                            .iter()
                            .all(|&w| normalised[local[w as usize] as usize] <= s + TIE)
                })
                .fold((0.0, 0usize), |(sum, count), i| {
                    (sum + normalised[i], count + 1)
                })
        };
        let partial = par_map_indices(active.len().div_ceil(COMBINE_CHUNK), local_max_sum);
        let (sum, count) = partial.iter().fold((0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        let mean_local_max = if count > 0 { sum / count as f64 } else { 0.0 };
        let weight = (1.0 - mean_local_max).powi(2);
        if active.len() >= PARALLEL_MIN {
            total
                .par_iter_mut()
                .zip(&normalised)
                .for_each(|(t, s)| *t += weight * s);
        } else {
            total
                .iter_mut()
                .zip(&normalised)
                .for_each(|(t, s)| *t += weight * s);
        }
    }
    let (lo, hi) = min_max(&total);
    let range = hi - lo;
    let mut out = vec![0.0f32; n];
    if range > 0.0 && range.is_finite() {
        for (&v, &t) in active.iter().zip(&total) {
            out[v as usize] = ((t - lo) / range).clamp(0.0, 1.0) as f32;
        }
    }
    out
}

/// Vertices per chunk of the local-maximum sums.
const COMBINE_CHUNK: usize = 4096;

/// `(0..n).map(f)`, in parallel when it pays.
fn par_map_indices<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    if n >= PARALLEL_MIN {
        (0..n).into_par_iter().map(f).collect()
    } else {
        (0..n).map(f).collect()
    }
}

/// Smallest and largest value (exact in any order, so parallel is deterministic).
fn min_max(values: &[f64]) -> (f64, f64) {
    let fold = |(lo, hi): (f64, f64), &s: &f64| (lo.min(s), hi.max(s));
    let empty = (f64::INFINITY, f64::NEG_INFINITY);
    if values.len() >= PARALLEL_MIN {
        values
            .par_iter()
            .fold(|| empty, fold)
            .reduce(|| empty, |a, b| (a.0.min(b.0), a.1.max(b.1)))
    } else {
        values.iter().fold(empty, fold)
    }
}

/// Below this many items, rayon's scheduling costs more than it saves.
const PARALLEL_MIN: usize = 4096;

// ---------------------------------------------------------------------------------------
// Principal bounding box

/// The surface's principal frame: the area-weighted centroid of its vertices and the
/// eigenvectors of their area-weighted covariance. It moves with the model.
struct PrincipalFrame {
    origin: DVec3,
    axes: [DVec3; 3],
}

impl PrincipalFrame {
    fn of(mesh: &SurfaceMesh) -> Self {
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
    fn to_frame(&self, p: DVec3) -> DVec3 {
        let d = p - self.origin;
        DVec3::new(
            d.dot(self.axes[0]),
            d.dot(self.axes[1]),
            d.dot(self.axes[2]),
        )
    }
}

/// Diagonal of the surface's bounding box in its principal frame, in normalised units.
fn principal_box_diagonal(mesh: &SurfaceMesh) -> f64 {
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

// ---------------------------------------------------------------------------------------
// Spatial grid and Gaussian sums

/// Cells per axis at most, so the dense cell table stays small (≤ 2.1 M cells).
const MAX_GRID_DIM: usize = 128;

/// Points bucketed into a dense uniform grid (counting sort by cell).
struct Grid {
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// `cell_start[c]..cell_start[c + 1]` are the sorted slots of cell `c`.
    cell_start: Vec<u32>,
    /// Sorted slot → index of the point.
    order: Vec<u32>,
}

impl Grid {
    fn new(points: &[DVec3], min_cell: f64) -> Self {
        let (lo, hi) = bounds(points);
        let extent = (hi - lo).max(DVec3::ZERO);
        // At most MAX_GRID_DIM cells per axis, and not many more cells than points: scanning
        // millions of empty cells would cost more than a coarse mesh's sums.
        let padded = extent + DVec3::splat(min_cell.max(0.0));
        let sparse = (padded.x * padded.y * padded.z / (8 * points.len().max(1)) as f64).cbrt();
        let mut cell = min_cell
            .max(extent.max_element() / MAX_GRID_DIM as f64)
            .max(sparse);
        if !(cell > 0.0 && cell.is_finite()) {
            cell = 1.0;
        }
        let dims = [extent.x, extent.y, extent.z]
            .map(|e| ((e / cell).floor() as usize + 1).min(MAX_GRID_DIM + 1));
        let mut grid = Grid {
            origin: lo,
            cell,
            dims,
            cell_start: Vec::new(),
            order: Vec::new(),
        };
        let cells: Vec<u32> = points
            .iter()
            .map(|&p| grid.linear(grid.cell_of(p)) as u32)
            .collect();
        let total = dims[0] * dims[1] * dims[2];
        let mut start = vec![0u32; total + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..total {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; points.len()];
        for (i, &c) in cells.iter().enumerate() {
            order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        grid.cell_start = start;
        grid.order = order;
        grid
    }

    fn cell_of(&self, p: DVec3) -> [usize; 3] {
        let f = (p - self.origin) / self.cell;
        // `as` truncates towards zero and saturates negatives (and NaN) to 0: for x ≥ 0 that
        // is floor, without the libm call the baseline x86-64 target makes for `floor`.
        let clamp = |x: f64, d: usize| (x as usize).min(d - 1);
        [
            clamp(f.x, self.dims[0]),
            clamp(f.y, self.dims[1]),
            clamp(f.z, self.dims[2]),
        ]
    }

    fn linear(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }
}

fn bounds(points: &[DVec3]) -> (DVec3, DVec3) {
    points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}

/// Weighted sources in grid order, structure of arrays for the inner loops.
struct Sources {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// Sum of the curvature of those vertices.
    value: Vec<f64>,
}

impl Sources {
    fn new(grid: &Grid, points: &[DVec3], value: &[f64]) -> Self {
        let pick = |f: &dyn Fn(usize) -> f64| grid.order.iter().map(|&i| f(i as usize)).collect();
        Sources {
            x: pick(&|i| points[i].x),
            y: pick(&|i| points[i].y),
            z: pick(&|i| points[i].z),
            value: pick(&|i| value[i]),
        }
    }
}

/// A Gaussian-sum kernel evaluated at one query point.
trait Kernel: Sync {
    /// Reusable buffers for one thread.
    type Scratch: Default;
    type Out: Copy + Send + Default;
    /// The kernel at `q` over the sources in `runs`, which hold every source in reach.
    fn query(
        &self,
        scratch: &mut Self::Scratch,
        q: DVec3,
        sources: &Sources,
        runs: &[std::ops::Range<usize>],
    ) -> Self::Out;
}

/// Whether the kernels' AVX2 + FMA builds can run here (4-wide fused multiply-adds in the
/// lane loops; the crate is compiled for the baseline x86-64 target).
#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Implements [`Kernel::query`] by dispatching to `query_body` compiled for AVX2 + FMA when
/// the CPU has them, else for the baseline target.
macro_rules! dispatch_query {
    () => {
        fn query(
            &self,
            scratch: &mut Self::Scratch,
            q: DVec3,
            sources: &Sources,
            runs: &[std::ops::Range<usize>],
        ) -> Self::Out {
            #[cfg(target_arch = "x86_64")]
            if has_avx2_fma() {
                // SAFETY: the CPU supports the features `query_avx2` is compiled for.
                return unsafe { self.query_avx2(scratch, q, sources, runs) };
            }
            self.query_body(scratch, q, sources, runs)
        }
    };
}

/// The AVX2 + FMA build of a kernel's `query_body`.
macro_rules! avx2_query {
    ($scratch:ty, $out:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn query_avx2(
            &self,
            scratch: &mut $scratch,
            q: DVec3,
            sources: &Sources,
            runs: &[std::ops::Range<usize>],
        ) -> $out {
            self.query_body(scratch, q, sources, runs)
        }
    };
}

/// Slots of a run of consecutive source cells along z, with the run's box.
struct CandidateRun {
    slots: std::ops::Range<usize>,
    lo: DVec3,
    hi: DVec3,
}

/// Evaluates `kernel` at every query point over the sources within `reach`. Queries are
/// processed per cell of `query_grid`: the cell's candidate source runs are found once, and
/// each query skips the runs whose box is out of its reach.
fn evaluate<K: Kernel>(
    source_grid: &Grid,
    sources: &Sources,
    query_grid: &Grid,
    queries: &[DVec3],
    reach: f64,
    kernel: &K,
) -> Vec<K::Out> {
    let occupied: Vec<usize> = (0..query_grid.cell_start.len() - 1)
        .filter(|&c| query_grid.cell_start[c + 1] > query_grid.cell_start[c])
        .collect();
    let reach2 = reach * reach;
    let per_cell = |&c: &usize| -> Vec<K::Out> {
        let slots = query_grid.cell_start[c] as usize..query_grid.cell_start[c + 1] as usize;
        let members = &query_grid.order[slots];
        let (lo, hi) = members.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &i| (lo.min(queries[i as usize]), hi.max(queries[i as usize])),
        );
        let runs = candidate_runs(source_grid, lo, hi, reach);
        let mut scratch = K::Scratch::default();
        let mut near = Vec::with_capacity(runs.len());
        members
            .iter()
            .map(|&i| {
                let q = queries[i as usize];
                near.clear();
                near.extend(
                    runs.iter()
                        .filter(|run| {
                            (run.lo - q)
                                .max(q - run.hi)
                                .max(DVec3::ZERO)
                                .length_squared()
                                < reach2
                        })
                        .map(|run| run.slots.clone()),
                );
                kernel.query(&mut scratch, q, sources, &near)
            })
            .collect()
    };
    let sorted: Vec<K::Out> = if queries.len() >= PARALLEL_MIN {
        occupied.par_iter().flat_map_iter(per_cell).collect()
    } else {
        occupied.iter().flat_map(per_cell).collect()
    };
    let mut out = vec![K::Out::default(); queries.len()];
    for (&i, o) in query_grid.order.iter().zip(sorted) {
        out[i as usize] = o;
    }
    out
}

/// Runs of non-empty source cells that may hold a point within `reach` of the box
/// `[lo, hi]`.
fn candidate_runs(grid: &Grid, lo: DVec3, hi: DVec3, reach: f64) -> Vec<CandidateRun> {
    let reach2 = reach * reach;
    let index_range = |a: usize| {
        let from = ((lo[a] - reach - grid.origin[a]) / grid.cell).floor();
        let to = ((hi[a] + reach - grid.origin[a]) / grid.cell).floor();
        let d = grid.dims[a] as f64;
        if to < 0.0 || from >= d {
            return None;
        }
        Some((from.max(0.0) as usize, (to.min(d - 1.0)) as usize))
    };
    let (Some(rx), Some(ry), Some(rz)) = (index_range(0), index_range(1), index_range(2)) else {
        return Vec::new();
    };
    let cell_lo = |a: usize, k: usize| grid.origin[a] + k as f64 * grid.cell;
    // Cell boxes padded so rounding in `Grid::cell_of` cannot leave a point outside its box.
    let pad = DVec3::splat(1e-9 * grid.cell);
    // Squared distance between [lo, hi] and cell k along axis a.
    let gap2 = |a: usize, k: usize| {
        let g = (cell_lo(a, k) - hi[a])
            .max(lo[a] - cell_lo(a, k + 1))
            .max(0.0);
        g * g
    };
    let mut runs: Vec<CandidateRun> = Vec::new();
    for x in rx.0..=rx.1 {
        let gx = gap2(0, x);
        for y in ry.0..=ry.1 {
            let gxy = gx + gap2(1, y);
            if gxy >= reach2 {
                continue;
            }
            let mut open = false;
            for z in rz.0..=rz.1 {
                if gxy + gap2(2, z) >= reach2 {
                    open = false;
                    continue;
                }
                let c = grid.linear([x, y, z]);
                let (s, e) = (grid.cell_start[c] as usize, grid.cell_start[c + 1] as usize);
                if s == e {
                    open = false;
                    continue;
                }
                match runs.last_mut() {
                    Some(run) if open => {
                        run.slots.end = e;
                        run.hi.z = cell_lo(2, z + 1) + pad.z;
                    }
                    _ => runs.push(CandidateRun {
                        slots: s..e,
                        lo: DVec3::new(cell_lo(0, x), cell_lo(1, y), cell_lo(2, z)) - pad,
                        hi: DVec3::new(cell_lo(0, x + 1), cell_lo(1, y + 1), cell_lo(2, z + 1))
                            + pad,
                    }),
                }
                open = true;
            }
        }
    }
    runs
}

/// e^x for small x ≤ 0 by Taylor to degree 6: the relative remainder is below 3e-16 on
/// [−0.02, 0] (exact mode's range) and 4e-14 on [−0.04, 0]. Plain arithmetic, so the
/// inner loops vectorise.
#[inline(always)]
fn exp_small(x: f64) -> f64 {
    const C: [f64; 7] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
    ];
    let mut r = C[6];
    for k in (0..6).rev() {
        r = r * x + C[k];
    }
    r
}

// ---------------------------------------------------------------------------------------
// Exact mode

/// All eight widths at once, for unit-mass sources (the vertices themselves).
///
/// With u = d²/(2ε²) the weight of width kε is e^(−u/k²). Every k² divides 14400, so all
/// eight are integer powers of b = e^(−u/14400): with q = b²⁵ = e^(−u/576) and
/// p = b¹⁴⁴ = e^(−u/100), w₁₂ = q⁴, w₈ = q⁹, w₆ = q¹⁶, w₄ = q³⁶, w₃ = q⁶⁴, w₂ = q¹⁴⁴,
/// w₁₀ = p, w₅ = p⁴. One short polynomial and 23 multiplications replace eight `exp` calls.
struct ExactKernel {
    inv_two_eps2: f64,
    /// Squared cutoff (2kε)² per width.
    cutoff2: [f64; 8],
}

/// Compacted squared distances and curvatures of the sources in range of one query.
#[derive(Default)]
struct ExactScratch {
    d2: Vec<f64>,
    c: Vec<f64>,
    /// Distances to one run of sources, before compaction.
    run_d2: Vec<f64>,
}

impl Kernel for ExactKernel {
    type Scratch = ExactScratch;
    type Out = [f64; 5];
    dispatch_query!();
}

impl ExactKernel {
    fn new(epsilon: f64) -> Self {
        Self {
            inv_two_eps2: 1.0 / (2.0 * epsilon * epsilon),
            cutoff2: WIDTHS.map(|k| (2.0 * k * epsilon).powi(2)),
        }
    }

    avx2_query!(ExactScratch, [f64; 5]);

    #[inline(always)]
    fn query_body(
        &self,
        scratch: &mut ExactScratch,
        q: DVec3,
        s: &Sources,
        runs: &[std::ops::Range<usize>],
    ) -> [f64; 5] {
        // Compact the sources in range first, so the weight loop runs without branches;
        // pad to whole lanes with entries at the largest cutoff, which weigh nothing.
        const L: usize = 4;
        let total: usize = runs.iter().map(|r| r.len()).sum::<usize>() + L;
        if scratch.d2.len() < total {
            scratch.d2.resize(total, 0.0);
            scratch.c.resize(total, 0.0);
        }
        let (d2s, cs) = (&mut scratch.d2[..total], &mut scratch.c[..total]);
        let max_cut = self.cutoff2[7];
        let mut n = 0;
        for run in runs {
            // Distances first, in a loop that vectorises; then the compaction.
            let (xs, ys, zs) = (&s.x[run.clone()], &s.y[run.clone()], &s.z[run.clone()]);
            let distances = &mut scratch.run_d2;
            distances.clear();
            distances.extend(xs.iter().zip(ys).zip(zs).map(|((x, y), z)| {
                let (dx, dy, dz) = (x - q.x, y - q.y, z - q.z);
                dx * dx + dy * dy + dz * dz
            }));
            for (&d2, &c) in distances.iter().zip(&s.value[run.clone()]) {
                d2s[n] = d2;
                cs[n] = c;
                n += (d2 < max_cut) as usize;
            }
        }
        let padded = n.div_ceil(L) * L;
        d2s[n..padded].fill(max_cut);
        let mut den = [[0.0f64; L]; 8];
        let mut num = [[0.0f64; L]; 8];
        for (d, c) in d2s[..padded]
            .chunks_exact(L)
            .zip(cs[..padded].chunks_exact(L))
        {
            for lane in 0..L {
                let w = self.weights(d[lane]);
                for k in 0..8 {
                    let wk = if d[lane] < self.cutoff2[k] { w[k] } else { 0.0 };
                    den[k][lane] += wk;
                    num[k][lane] += wk * c[lane];
                }
            }
        }
        // Each vertex is within range of itself, so every denominator is at least 1.
        let g: [f64; 8] =
            std::array::from_fn(|k| num[k].iter().sum::<f64>() / den[k].iter().sum::<f64>());
        SCALE_WIDTHS.map(|(a, b)| (g[a] - g[b]).abs())
    }

    /// Weights of the widths [`WIDTHS`] at squared distance `d2`.
    #[inline(always)]
    fn weights(&self, d2: f64) -> [f64; 8] {
        let u = d2 * self.inv_two_eps2;
        let b = exp_small(-u / 14400.0);
        let b2 = b * b;
        let b4 = b2 * b2;
        let b8 = b4 * b4;
        let b16 = b8 * b8;
        let q = b16 * b8 * b;
        let b128 = (b16 * b16) * (b16 * b16);
        let b128 = b128 * b128;
        let p = b128 * b16;
        let q2 = q * q;
        let q4 = q2 * q2;
        let q8 = q4 * q4;
        let q16 = q8 * q8;
        let q32 = q16 * q16;
        let q64 = q32 * q32;
        let p2 = p * p;
        [q64 * q64 * q16, q64, q32 * q4, p2 * p2, q16, q8 * q, p, q4]
    }
}

/// Per-vertex |G(σᵢ) − G(2σᵢ)| for the five scales, summing over every vertex in range.
/// Average number of vertices within the largest cutoff (24ε) of a vertex, over up to 256
/// vertices spread through the index range: the per-vertex cost of exact mode.
fn exact_pairs_per_vertex(points: &[DVec3], epsilon: f64) -> f64 {
    let reach = 2.0 * WIDTHS[7] * epsilon;
    let grid = Grid::new(points, reach / 2.0);
    let samples = points.len().min(256);
    let total: usize = (0..samples)
        .map(|i| {
            let q = points[i * points.len() / samples];
            candidate_runs(&grid, q, q, reach)
                .iter()
                .flat_map(|run| &grid.order[run.slots.clone()])
                .filter(|&&j| points[j as usize].distance_squared(q) < reach * reach)
                .count()
        })
        .sum();
    total as f64 / samples.max(1) as f64
}

fn exact_scale_maps(points: &[DVec3], curvature: &[f64], epsilon: f64) -> Vec<[f64; 5]> {
    let reach = 2.0 * WIDTHS[7] * epsilon;
    let grid = Grid::new(points, reach / 2.0);
    let sources = Sources::new(&grid, points, curvature);
    evaluate(
        &grid,
        &sources,
        &grid,
        points,
        reach,
        &ExactKernel::new(epsilon),
    )
}

// ---------------------------------------------------------------------------------------
// Fast mode

/// One Gaussian width over unit-mass sources (the vertices): the fast mode's fallback where
/// clustering would not reduce anything.
struct SingleKernel {
    inv_two_sigma2: f64,
    cutoff2: f64,
}

impl Kernel for SingleKernel {
    type Scratch = ();
    type Out = f64;
    dispatch_query!();
}

impl SingleKernel {
    avx2_query!((), f64);

    #[inline(always)]
    fn query_body(
        &self,
        _: &mut (),
        q: DVec3,
        s: &Sources,
        runs: &[std::ops::Range<usize>],
    ) -> f64 {
        let (mut den, mut num) = (0.0, 0.0);
        for run in runs {
            for j in run.clone() {
                let (dx, dy, dz) = (s.x[j] - q.x, s.y[j] - q.y, s.z[j] - q.z);
                let d2 = dx * dx + dy * dy + dz * dz;
                if d2 < self.cutoff2 {
                    let w = gaussian_within_cutoff(d2 * self.inv_two_sigma2);
                    den += w;
                    num += w * s.value[j];
                }
            }
        }
        // The query is one of the sources, so `den` is at least 1.
        num / den
    }
}

/// e^(−u) for u in [0, 2] (inside the 2σ cutoff): (e^(−u/64))⁶⁴, the argument in
/// [−1/32, 0] where [`exp_small`] is exact to rounding.
#[inline(always)]
fn gaussian_within_cutoff(u: f64) -> f64 {
    let mut w = exp_small(-u / 64.0);
    for _ in 0..6 {
        w *= w;
    }
    w
}

/// What the fast kernel knows of each cluster beyond its centroid, mass and curvature sum,
/// in grid order.
///
/// Packed per cluster (one or two cache lines, where the inner loop would otherwise touch
/// one per field): centroid x, y, z; mass; curvature sum; Σ (x − c)·(C(x) − C̄), how
/// curvature varies across the cluster (3); 1 / (2a), a the half-width of the cluster's
/// spread along a tangent direction; 1 / (2 max(a, h/2)), the same for the gradient's
/// cutoff ramp.
struct ClusterShape {
    packed: Vec<[f64; 10]>,
    /// (cutoff + max(a, h/2))²: beyond it a cluster contributes nothing, not even flux.
    reach2: Vec<f64>,
}

/// One Gaussian width over clusters, with the gradient of both sums with respect to the
/// query point, so G can be extrapolated from a cluster's centroid to its vertices.
///
/// A cluster of mass m, curvature sum s and centroid at r from the query contributes
/// `f · w(r) · (m, s − r·Σ(x − c)C(x) / σ²)`: its weight at the centroid, the curvature sum
/// corrected to first order for curvature that varies across the cluster, and the fraction
/// `f` of the cluster inside the cutoff sphere. `f` ramps linearly across the cluster's own
/// spread, so a straddling cluster is split instead of taken or dropped whole. The gradient
/// includes the derivative of `f`: the flux of vertices entering and leaving the sphere as
/// the query moves, which is as large as the Gaussian's own gradient (the weight at the
/// cutoff is e⁻² ≈ 0.14) and without which the extrapolation is only first-order accurate.
struct GradientKernel<'a> {
    inv_two_sigma2: f64,
    inv_sigma2: f64,
    cutoff: f64,
    /// The largest cluster reach, squared: padding entries sit there and weigh nothing.
    reach2: f64,
    shape: &'a ClusterShape,
}

/// Indices and squared distances of the clusters in reach of one query.
#[derive(Default)]
struct GradientScratch {
    index: Vec<u32>,
    d2: Vec<f64>,
    /// Distances to one run of clusters, before compaction.
    run_d2: Vec<f64>,
}

impl Kernel for GradientKernel<'_> {
    type Scratch = GradientScratch;
    /// G and ∇G.
    type Out = (f64, [f64; 3]);
    dispatch_query!();
}

impl GradientKernel<'_> {
    avx2_query!(GradientScratch, (f64, [f64; 3]));

    #[inline(always)]
    fn query_body(
        &self,
        scratch: &mut GradientScratch,
        q: DVec3,
        s: &Sources,
        runs: &[std::ops::Range<usize>],
    ) -> (f64, [f64; 3]) {
        // Compact the clusters in reach, padded to whole lanes with entries beyond reach
        // (weight zero).
        const L: usize = 4;
        let total: usize = runs.iter().map(|r| r.len()).sum::<usize>() + L;
        if scratch.index.len() < total {
            scratch.index.resize(total, 0);
            scratch.d2.resize(total, 0.0);
        }
        let (index, d2s) = (&mut scratch.index[..total], &mut scratch.d2[..total]);
        let mut n = 0;
        for run in runs {
            // Distances first, in a loop that vectorises; then the compaction.
            let (xs, ys, zs) = (&s.x[run.clone()], &s.y[run.clone()], &s.z[run.clone()]);
            let distances = &mut scratch.run_d2;
            distances.clear();
            distances.extend(xs.iter().zip(ys).zip(zs).map(|((x, y), z)| {
                let (dx, dy, dz) = (x - q.x, y - q.y, z - q.z);
                dx * dx + dy * dy + dz * dz
            }));
            for ((&d2, &reach2), j) in distances
                .iter()
                .zip(&self.shape.reach2[run.clone()])
                .zip(run.clone())
            {
                index[n] = j as u32;
                d2s[n] = d2;
                n += (d2 < reach2) as usize;
            }
        }
        let padded = n.div_ceil(L) * L;
        index[n..padded].fill(0);
        d2s[n..padded].fill(self.reach2);
        let packed = &self.shape.packed;
        // Σ f·w·m, Σ f·w·s, then Σ ∂(f·w)·m·r and Σ ∂(f·w)·s·r (3 each), in L lanes.
        let mut lanes = [[0.0f64; L]; 8];
        for j in (0..padded).step_by(L) {
            for lane in 0..L {
                let (cluster, d2) = (&packed[index[j + lane] as usize], d2s[j + lane]);
                let r = [cluster[0] - q.x, cluster[1] - q.y, cluster[2] - q.z];
                // d ≥ 0; the centroid's own cluster has d = 0, far inside.
                let inv_d = 1.0 / d2.sqrt().max(1e-300);
                let d = d2 * inv_d;
                let inside = ((self.cutoff - d) * cluster[8] + 0.5).clamp(0.0, 1.0);
                let ramp = (self.cutoff - d) * cluster[9] + 0.5;
                let flux = if ramp > 0.0 && ramp < 1.0 {
                    cluster[9] * inv_d
                } else {
                    0.0
                };
                let w0 = if d2 < self.reach2 {
                    gaussian_near_cutoff(d2 * self.inv_two_sigma2)
                } else {
                    0.0
                };
                let correction =
                    (r[0] * cluster[5] + r[1] * cluster[6] + r[2] * cluster[7]) * self.inv_sigma2;
                let (m, c) = (cluster[3], cluster[4] - correction);
                let w = inside * w0;
                let gw = w0 * (inside * self.inv_sigma2 + flux);
                lanes[0][lane] += w * m;
                lanes[1][lane] += w * c;
                lanes[2][lane] += gw * m * r[0];
                lanes[3][lane] += gw * m * r[1];
                lanes[4][lane] += gw * m * r[2];
                lanes[5][lane] += gw * c * r[0];
                lanes[6][lane] += gw * c * r[1];
                lanes[7][lane] += gw * c * r[2];
            }
        }
        let acc = lanes.map(|l| l.iter().sum::<f64>());
        // The query is the centroid of a cluster, fully inside at distance 0: the mass sum
        // is at least 1.
        let g = acc[1] / acc[0];
        let grad = [0, 1, 2].map(|a| (acc[5 + a] - g * acc[2 + a]) / acc[0]);
        (g, grad)
    }
}

/// e^(−u) for u in [0, 9] (a cluster's reach is at most (2 + 2.2/q)²/2 ≤ 8.5 for q ≥ 1):
/// (e^(−u/256))²⁵⁶, the argument in [−0.036, 0].
#[inline(always)]
fn gaussian_near_cutoff(u: f64) -> f64 {
    let mut w = exp_small(-u / 256.0);
    for _ in 0..8 {
        w *= w;
    }
    w
}

/// A fast integer hasher for lattice keys (multiply-rotate, as FxHash).
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

type KeyMap = HashMap<u64, u32, BuildHasherDefault<KeyHasher>>;

/// Added to lattice coordinates so they are non-negative; [`smoothed_field`] keeps cells
/// large enough that |index| < 2²⁰.
const LATTICE_OFFSET: i64 = 1 << 20;

/// ⌊x⌋ for |x| < 2⁶³, without the libm call the baseline x86-64 target makes for `floor`.
#[inline]
fn floor_to_int(x: f64) -> i64 {
    let t = x as i64;
    t - ((t as f64) > x) as i64
}

/// Packs lattice coordinates (each < 2²¹) into one key.
#[inline]
fn pack(i: [u64; 3]) -> u64 {
    (i[0] << 42) | (i[1] << 21) | i[2]
}

/// Clustering pays only when cells hold more vertices than this on average; otherwise the
/// width is summed exactly over the vertices, which then costs no more.
const MIN_VERTICES_PER_CLUSTER: f64 = 1.25;

/// Per-vertex |G(σᵢ) − G(2σᵢ)|, each Gaussian mean from [`smoothed_field`].
fn fast_scale_maps(
    points: &[DVec3],
    curvature: &[f64],
    epsilon: f64,
    cells_per_sigma: f64,
) -> Vec<[f64; 5]> {
    // Visit vertices cell by cell of the coarsest lattice, so consecutive vertices mostly
    // share a cluster and the cluster table stays in cache.
    let coarsest = WIDTHS[7] * epsilon / cells_per_sigma;
    let order = Grid::new(points, coarsest).order;
    let sorted_points: Vec<DVec3> = order.iter().map(|&i| points[i as usize]).collect();
    let sorted_curvature: Vec<f64> = order.iter().map(|&i| curvature[i as usize]).collect();
    let fields: Vec<Vec<f64>> = WIDTHS
        .par_iter()
        .map(|&k| {
            smoothed_field(
                &sorted_points,
                &sorted_curvature,
                k * epsilon,
                cells_per_sigma,
            )
        })
        .collect();
    let mut maps = vec![[0.0; 5]; points.len()];
    for (slot, &i) in order.iter().enumerate() {
        maps[i as usize] = SCALE_WIDTHS.map(|(a, b)| (fields[a][slot] - fields[b][slot]).abs());
    }
    maps
}

/// G(v, σ) at every point, approximately: vertices are clustered into lattice cells of
/// size σ / `cells_per_sigma`, each cluster standing at its centroid with its vertex count
/// as mass. G and ∇G are evaluated at each centroid over the clusters within 2σ, and
/// extrapolated linearly to the cluster's vertices.
fn smoothed_field(
    points: &[DVec3],
    curvature: &[f64],
    sigma: f64,
    cells_per_sigma: f64,
) -> Vec<f64> {
    // Cells of at least 2⁻¹⁹ of the largest coordinate keep lattice indices inside the
    // packed key (|index| < 2²⁰); only ε near its lower bound at the top quality needs it.
    let largest = points
        .iter()
        .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
    let h = (sigma / cells_per_sigma).max(largest / (1u64 << 19) as f64);
    let reach = 2.0 * sigma;
    let mut cluster_of_key = KeyMap::with_capacity_and_hasher(points.len() / 4, Default::default());
    let mut vertex_cluster = Vec::with_capacity(points.len());
    let mut count: Vec<f64> = Vec::new();
    let mut sum_c: Vec<f64> = Vec::new();
    let mut sum_p: Vec<DVec3> = Vec::new();
    let mut last = (u64::MAX, 0u32);
    for (&p, &c) in points.iter().zip(curvature) {
        // Cells are centred on the frame's axes (edges at k·h), so flipping an axis, which
        // the eigenvectors may do, maps the lattice onto itself.
        let f = p / h;
        let key = pack([f.x, f.y, f.z].map(|x| (floor_to_int(x) + LATTICE_OFFSET) as u64));
        let id = if key == last.0 {
            last.1
        } else {
            let next = count.len() as u32;
            let id = *cluster_of_key.entry(key).or_insert(next);
            if id == next {
                count.push(0.0);
                sum_c.push(0.0);
                sum_p.push(DVec3::ZERO);
            }
            last = (key, id);
            id
        };
        count[id as usize] += 1.0;
        sum_c[id as usize] += c;
        sum_p[id as usize] += p;
        vertex_cluster.push(id);
    }
    drop(cluster_of_key);
    if count.len() as f64 * MIN_VERTICES_PER_CLUSTER > points.len() as f64 {
        let kernel = SingleKernel {
            inv_two_sigma2: 1.0 / (2.0 * sigma * sigma),
            cutoff2: reach * reach,
        };
        let grid = Grid::new(points, reach / 2.0);
        let sources = Sources::new(&grid, points, curvature);
        return evaluate(&grid, &sources, &grid, points, reach, &kernel);
    }
    let centroids: Vec<DVec3> = sum_p.iter().zip(&count).map(|(&s, &m)| s / m).collect();
    // Second pass, about the centroids (not the origin, which would cancel
    // catastrophically): the curvature moment and the spread.
    let clusters = count.len();
    let mut curvature_moment = vec![DVec3::ZERO; clusters];
    let mut spread2 = vec![0.0f64; clusters];
    for ((&p, &c), &id) in points.iter().zip(curvature).zip(&vertex_cluster) {
        let id = id as usize;
        let d = p - centroids[id];
        curvature_moment[id] += d * (c - sum_c[id] / count[id]);
        spread2[id] += d.length_squared();
    }
    // A cluster is a surface patch: its variance along a tangent direction is half the
    // total, and a uniform spread of variance v has half-width √(3v).
    let half_width = |i: usize| (1.5 * spread2[i] / count[i]).sqrt();
    // Beyond cutoff + max(a, h/2) a cluster contributes nothing, not even flux.
    let reach_of = |i: usize| reach + half_width(i).max(0.5 * h);
    let search = (0..clusters).map(reach_of).fold(reach, f64::max);
    let grid = Grid::new(&centroids, search / 2.0);
    let sources = Sources::new(&grid, &centroids, &sum_c);
    let shape = ClusterShape {
        reach2: grid
            .order
            .iter()
            .map(|&i| reach_of(i as usize).powi(2))
            .collect(),
        packed: grid
            .order
            .iter()
            .map(|&i| {
                let i = i as usize;
                let (c, m) = (centroids[i], curvature_moment[i]);
                let a = half_width(i);
                [
                    c.x,
                    c.y,
                    c.z,
                    count[i],
                    sum_c[i],
                    m.x,
                    m.y,
                    m.z,
                    0.5 / a.max(1e-300),
                    0.5 / a.max(0.5 * h),
                ]
            })
            .collect(),
    };
    let kernel = GradientKernel {
        inv_two_sigma2: 1.0 / (2.0 * sigma * sigma),
        inv_sigma2: 1.0 / (sigma * sigma),
        cutoff: reach,
        reach2: search * search,
        shape: &shape,
    };
    let at_centroids = evaluate(&grid, &sources, &grid, &centroids, search, &kernel);
    let extrapolate = |(&p, &cluster): (&DVec3, &u32)| {
        let (g, grad) = at_centroids[cluster as usize];
        let d = p - centroids[cluster as usize];
        g + grad[0] * d.x + grad[1] * d.y + grad[2] * d.z
    };
    if points.len() >= PARALLEL_MIN {
        points
            .par_iter()
            .zip(&vertex_cluster)
            .map(extrapolate)
            .collect()
    } else {
        points
            .iter()
            .zip(&vertex_cluster)
            .map(extrapolate)
            .collect()
    }
}
