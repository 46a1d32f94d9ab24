//! Mesh saliency: C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh Saliency", SIGGRAPH 2005.
//!
//! Saliency marks the regions whose curvature stands out from their surroundings at some
//! scale (eyes, nose, vents), as a centre-surround difference of Gaussian-weighted curvature.
//! The saliency-highlight style of Byun & Jung 2011 (eq. 4) reads it per vertex in [0, 1].
//!
//! ```
//! use xtoon_geometry::{SaliencyOptions, SurfaceMesh, shapes};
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
//! For every surface vertex `v` of a [`SurfaceMesh`] (in coordinates normalized by the
//! bounding-box diagonal):
//!
//! 1. `C(x)`: the signed mean curvature H of the default estimator
//!    ([`CurvatureMethod::default`]), or |H| with [`SaliencyCurvature::AbsMean`].
//! 2. ε = 0.3 % of the bounding-box diagonal ([`DEFAULT_SALIENCY_EPSILON`]; which box:
//!    [`SaliencyBoundingBox`]); scales σᵢ ∈ {2ε, 3ε, 4ε, 5ε, 6ε} ([`SALIENCY_SCALES`]).
//! 3. `G(v, σ)`: the Gaussian-weighted mean of C over every vertex x with |x − v| < 2σ
//!    (Euclidean distance, v itself included), weight exp(−|x − v|² / (2σ²)).
//! 4. `Sᵢ(v) = |G(v, σᵢ) − G(v, 2σᵢ)|`.
//! 5. Each Sᵢ is normalized to [0, 1], then multiplied by (M − m̄)², where M (= 1) is its
//!    maximum and m̄ the mean of its local maxima other than the global one. A local maximum
//!    is ≥ every 1-ring neighbour; with none, m̄ = 0. Maps with one dominant peak are
//!    promoted, maps with many similar peaks suppressed (Itti et al. 1998).
//! 6. `S = Σᵢ Sᵢ`, normalized to [0, 1].
//!
//! # Choices where the paper leaves room
//!
//! - **Normalising** (steps 5 and 6) is min–max: `(s − min) / (max − min)`.
//! - **Flat maps.** A map whose range is at most 1e-6 × max |C| is rounding noise of the f32
//!   curvature, not shape: it gets weight 0. If every map is flat (a plane, a sphere, a
//!   single triangle, constant C) the saliency is 0 everywhere.
//! - **Ties.** Two normalized values within 1e-9 count as equal in the local-maximum test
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
//! # Shading normalization
//!
//! Steps 1–6 are Lee et al.'s definition ([`SaliencyNormalization::Raw`]). Its min–max
//! steps let one extreme value set the scale for the whole mesh: a game car built of many
//! small, sharply curved parts (bolts, wing edges) has max |H| 12,000× its 99th percentile,
//! and all but 98 of its vertices stay below 0.01. That suits finding the few most salient
//! points, not a shading axis. [`SaliencyNormalization::Shading`], what the styles use,
//! changes two steps and keeps the rest:
//!
//! - before step 3, `C ← clamp(C, −F, F)` with `F = 4 · P₉₉(|C|)`
//!   ([`SHADING_CURVATURE_FENCE`]), so outlier parts stop dominating their neighbourhood's
//!   Gaussian means;
//! - after step 6, `S ← min(1, S / P₉₉(S))` ([`SHADING_PERCENTILE`]), so the most salient
//!   1 % saturate and the rest spread over `[0, 1]`.
//!
//! `Pq` is the element at rank ⌊(n − 1) q⌋ of the sorted values over the vertices in
//! triangles. Where a quantile is 0 its step is skipped. The second step is monotone, so
//! only the fence can change which vertices are most salient: on ordinary meshes it cuts
//! nothing (Nefertiti, Spot, koala: top-10 % IoU with raw ≥ 0.99), on Dancing Girl, whose
//! |H| peaks at 33× its 99th percentile, 0.67. `docs/saliency_results.md` has the
//! distributions of both on every shared mesh.
//!
//! # Exact mode
//!
//! [`SaliencyMode::Exact`] evaluates the definition as written, in f64. Vertices are
//! counting-sorted into a uniform grid of cells half the largest cutoff (2 · 12ε) wide. For
//! each cell the runs of source cells within reach of the cell are listed once; each vertex
//! then skips the runs out of its own reach and compacts the sources within 24ε into two
//! bands: nearer than 12ε (an eighth of the volume), where all eight distinct widths (σᵢ
//! and 2σᵢ) reach, and 12ε–24ε, where only 8ε, 10ε and 12ε do. With u = d²/(2ε²) the
//! weight of width kε is e^(−u/k²), and every k² divides 14400, so all weights are integer
//! powers of b = e^(−u/14400): one degree-6 polynomial and 23 multiplications per pair in
//! the inner band, 14 in the outer, in four-lane loops (AVX2 + FMA intrinsics where the CPU
//! has them, chosen at run time; plain Rust otherwise). Cells are processed in parallel
//! with rayon. Memory is O(n): the grid, a sorted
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

mod exact;
mod fast;
mod frame;
mod grid;

use glam::DVec3;
use rayon::prelude::*;

use crate::mesh::{PARALLEL_MIN, par_map};
use crate::{CurvatureMethod, SurfaceMesh};
use exact::ExactGrid;
use fast::fast_scale_maps;
use frame::{PrincipalFrame, principal_box_diagonal};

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
/// vertex, `docs/saliency_results.md`, 2026-12-21): exact 0.094 s, fast 0.075, 0.154 and
/// 0.336 s at 1, 2 and 4 cells per σ, so exact wins below about 600 × `cells_per_sigma`
/// pairs (the 1-cell figure; 610 and 670 at 2 and 4).
pub const AUTO_EXACT_PAIRS_PER_CELL_PER_SIGMA: f64 = 600.0;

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

/// How the saliency is scaled to `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SaliencyNormalization {
    /// Lee et al.'s definition exactly (steps 1–6 of the module documentation): min–max,
    /// so the most salient vertex is 1 and a few extreme values can hold every other vertex
    /// near 0 (a game car: median 1e-5).
    #[default]
    Raw,
    /// For shading, the default of the styles: mean curvature beyond
    /// [`SHADING_CURVATURE_FENCE`] × its 99th percentile (of |C|) is clamped to that fence
    /// before the Gaussian means, and the result is divided by its own
    /// [`SHADING_PERCENTILE`] and clamped to 1. Salient regions spread over `[0, 1]` instead
    /// of collapsing under a handful of outlier parts. See "Shading normalization" in the
    /// module documentation.
    Shading,
}

impl SaliencyNormalization {
    /// Every normalization, in the order of [`SaliencyNormalization::name`]s' listing.
    pub const ALL: [SaliencyNormalization; 2] =
        [SaliencyNormalization::Raw, SaliencyNormalization::Shading];

    /// The name used on the command line: `raw` or `shading`.
    pub fn name(self) -> &'static str {
        match self {
            SaliencyNormalization::Raw => "raw",
            SaliencyNormalization::Shading => "shading",
        }
    }
}

/// [`SaliencyNormalization::Shading`] clamps |C| at this multiple of its 99th percentile.
/// A fence, not the percentile itself, so that ordinary meshes keep their curvature
/// untouched (on Nefertiti, Spot and koala the most salient 10 % are unchanged, IoU ≥ 0.99)
/// while numerical outliers are cut: on the Lamborghini max |H| is 12,000× its 99th
/// percentile.
pub const SHADING_CURVATURE_FENCE: f64 = 4.0;

/// [`SaliencyNormalization::Shading`] divides by this quantile of the saliency (over the
/// vertices in triangles), so the most salient 1 % saturate at 1.
pub const SHADING_PERCENTILE: f64 = 0.99;

/// Parameters of [`mesh_saliency`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaliencyOptions {
    /// Exact or fast evaluation.
    pub mode: SaliencyMode,
    /// Lee et al.'s min–max scaling ([`SaliencyNormalization::Raw`], the default of these
    /// options) or the outlier-robust one the styles shade with.
    pub normalization: SaliencyNormalization,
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
            normalization: SaliencyNormalization::Raw,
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

    /// What the styles shade with: auto mode and [`SaliencyNormalization::Shading`].
    pub fn shading() -> Self {
        Self {
            normalization: SaliencyNormalization::Shading,
            ..Self::auto()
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
    let mut curvature: Vec<f64> = active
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
    if options.normalization == SaliencyNormalization::Shading {
        clamp_outliers(&mut curvature);
    }
    let epsilon = saliency_epsilon(mesh, options);
    let fast = |cells_per_sigma| {
        // The lattice is laid in the principal frame, so it moves with the model and the
        // approximation does not depend on the pose.
        let frame = PrincipalFrame::of(mesh);
        let in_frame: Vec<DVec3> = points.iter().map(|&p| frame.to_frame(p)).collect();
        fast_scale_maps(&in_frame, &curvature, epsilon, cells_per_sigma)
    };
    let scale_maps = match options.mode {
        SaliencyMode::Exact => ExactGrid::new(&points, epsilon).scale_maps(&curvature),
        SaliencyMode::Auto { cells_per_sigma } => {
            // The grid that estimates exact mode's cost serves its sums too.
            let grid = ExactGrid::new(&points, epsilon);
            let threshold = AUTO_EXACT_PAIRS_PER_CELL_PER_SIGMA * cells_per_sigma;
            if grid.pairs_per_vertex_below(threshold) {
                grid.scale_maps(&curvature)
            } else {
                fast(cells_per_sigma)
            }
        }
        SaliencyMode::Fast { cells_per_sigma } => fast(cells_per_sigma),
    };
    let noise_floor = NOISE_FLOOR * curvature.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    let mut saliency = combine_scales(mesh, &active, &scale_maps, noise_floor);
    if options.normalization == SaliencyNormalization::Shading {
        scale_by_percentile(&mut saliency, &active);
    }
    Ok(saliency)
}

/// The `fraction` quantile of `values` (the element at rank ⌊(n − 1) · fraction⌋ of the
/// sorted values; NaN-free input). Reorders `values`.
fn quantile(values: &mut [f64], fraction: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let rank = ((values.len() - 1) as f64 * fraction) as usize;
    *values.select_nth_unstable_by(rank, f64::total_cmp).1
}

/// Clamps C to ±[`SHADING_CURVATURE_FENCE`] × the 99th percentile of |C|.
fn clamp_outliers(curvature: &mut [f64]) {
    let mut magnitudes: Vec<f64> = curvature.iter().map(|c| c.abs()).collect();
    let fence = SHADING_CURVATURE_FENCE * quantile(&mut magnitudes, 0.99);
    if fence > 0.0 {
        for c in curvature.iter_mut() {
            *c = c.clamp(-fence, fence);
        }
    }
}

/// Divides the active vertices' values by their [`SHADING_PERCENTILE`] and clamps to 1.
/// Where that quantile is 0 (at least 99 % of the vertices at the minimum) the min–max
/// values are kept.
fn scale_by_percentile(saliency: &mut [f32], active: &[u32]) {
    let mut values: Vec<f64> = active
        .iter()
        .map(|&v| saliency[v as usize] as f64)
        .collect();
    let reference = quantile(&mut values, SHADING_PERCENTILE);
    if reference > 0.0 {
        for &v in active {
            let s = &mut saliency[v as usize];
            *s = ((*s as f64 / reference).min(1.0)) as f32;
        }
    }
}

/// ε in the normalized coordinates of [`SurfaceMesh::normalized_positions`] (where the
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

/// Values of a normalized map closer than this are equal for the local-maximum test:
/// mathematically tied neighbours (two vertices that only see each other have exactly the
/// same |G(σ) − G(2σ)|) must not be split by rounding.
const TIE: f64 = 1e-9;

/// Normalizes each scale map, weights it by Lee's (M − m̄)² and sums; the sum is normalized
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
        let values: Vec<f64> = par_map(active.len(), |i| scale_maps[i][scale]);
        let (lo, hi) = min_max(&values);
        let range = hi - lo;
        if !(range > noise_floor && range.is_finite()) {
            continue;
        }
        let normalized: Vec<f64> = par_map(values.len(), |i| (values[i] - lo) / range);
        // The global maximum: the first vertex holding the largest value (normalized to 1).
        let global = normalized.iter().position(|&s| s >= 1.0).unwrap_or(0);
        // Local maxima, summed in fixed chunks so the result does not depend on how the
        // threads split the work.
        let local_max_sum = |chunk: usize| {
            let start = chunk * COMBINE_CHUNK;
            (start..(start + COMBINE_CHUNK).min(active.len()))
                .filter(|&i| {
                    let s = normalized[i];
                    i != global
                        && mesh
                            .neighbors(active[i] as usize)
                            .iter()
                            .all(|&w| normalized[local[w as usize] as usize] <= s + TIE)
                })
                .fold((0.0, 0usize), |(sum, count), i| {
                    (sum + normalized[i], count + 1)
                })
        };
        let partial = par_map(active.len().div_ceil(COMBINE_CHUNK), local_max_sum);
        let (sum, count) = partial.iter().fold((0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        let mean_local_max = if count > 0 { sum / count as f64 } else { 0.0 };
        let weight = (1.0 - mean_local_max).powi(2);
        if active.len() >= PARALLEL_MIN {
            total
                .par_iter_mut()
                .zip(&normalized)
                .for_each(|(t, s)| *t += weight * s);
        } else {
            total
                .iter_mut()
                .zip(&normalized)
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
