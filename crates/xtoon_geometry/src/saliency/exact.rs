//! Exact mode: the Gaussian means of the definition, summed over every vertex within the
//! largest cutoff (24ε), all eight widths from one distance per pair.

use glam::DVec3;

use super::grid::{
    Grid, Kernel, LANES, Sources, avx2_query, candidate_runs, compacted_len, dispatch_query,
    evaluate, grown,
};
use super::{SCALE_WIDTHS, WIDTHS};

/// e^x for small x ≤ 0 by Taylor to degree 6: the relative remainder is below 3e-16 on
/// [−0.02, 0] (exact mode's range) and 4e-14 on [−0.04, 0]. Plain arithmetic, so the
/// inner loops vectorise.
#[inline(always)]
pub(super) fn exp_small(x: f64) -> f64 {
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
        const L: usize = LANES;
        let total = compacted_len(runs);
        let (d2s, cs) = (grown(&mut scratch.d2, total), grown(&mut scratch.c, total));
        let max_cut = self.cutoff2[7];
        let mut n = 0;
        for run in runs {
            // Distances first, in a loop that vectorises; then the compaction.
            let distances = &mut scratch.run_d2;
            s.squared_distances(q, run.clone(), distances);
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

/// Average number of vertices within the largest cutoff (24ε) of a vertex, over up to 256
/// vertices spread through the index range: the per-vertex cost of exact mode.
pub(super) fn exact_pairs_per_vertex(points: &[DVec3], epsilon: f64) -> f64 {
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

/// Per-vertex |G(σᵢ) − G(2σᵢ)| for the five scales, summing over every vertex in range.
pub(super) fn exact_scale_maps(points: &[DVec3], curvature: &[f64], epsilon: f64) -> Vec<[f64; 5]> {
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
