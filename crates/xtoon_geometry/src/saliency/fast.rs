//! Fast mode: per Gaussian width, vertices clustered on a lattice, the mean and its
//! gradient evaluated at the cluster centroids and extrapolated to each vertex.

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::{FxBuildHasher, FxHashMap};

use super::exact::exp_small;
use super::grid::{
    Grid, Kernel, LANES, Sources, avx2_query, compacted_len, dispatch_query, evaluate, grown,
};
use super::{SCALE_WIDTHS, WIDTHS};
use crate::mesh::PARALLEL_MIN;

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
        const L: usize = LANES;
        let total = compacted_len(runs);
        let (index, d2s) = (
            grown(&mut scratch.index, total),
            grown(&mut scratch.d2, total),
        );
        let mut n = 0;
        for run in runs {
            // Distances first, in a loop that vectorises; then the compaction.
            let distances = &mut scratch.run_d2;
            s.squared_distances(q, run.clone(), distances);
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
pub(super) fn fast_scale_maps(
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
    let mut cluster_of_key: FxHashMap<u64, u32> =
        FxHashMap::with_capacity_and_hasher(points.len() / 4, FxBuildHasher);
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
