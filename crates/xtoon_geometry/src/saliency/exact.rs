//! Exact mode: the Gaussian means of the definition, summed over every vertex within the
//! largest cutoff (24ε), all eight widths from one distance per pair.
//!
//! Sources split in two bands by distance. Widths 2ε–6ε reach 12ε at most, which holds an
//! eighth of the volume within 24ε, so only sources nearer than 12ε (the inner band) weigh
//! all eight widths; the rest (the outer band) weigh the three widths 8ε, 10ε and 12ε, for
//! less than half the arithmetic.

use glam::DVec3;

use super::grid::{Grid, Kernel, LANES, Sources, candidate_runs, compacted_len, evaluate, grown};
use super::{SCALE_WIDTHS, WIDTHS};

/// e^x for small x ≤ 0 by Taylor to degree 6: the relative remainder is below 3e-16 on
/// [−0.02, 0] (exact mode's range) and 4e-14 on [−0.04, 0]. Plain arithmetic, so the
/// inner loops vectorise.
#[inline(always)]
pub(super) fn exp_small(x: f64) -> f64 {
    let mut r = EXP_TAYLOR[6];
    for k in (0..6).rev() {
        r = r * x + EXP_TAYLOR[k];
    }
    r
}

/// Taylor coefficients of e^x to degree 6.
const EXP_TAYLOR: [f64; 7] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
];

/// Index in [`WIDTHS`] of the widest width of the inner band (6ε, cutoff 12ε).
const INNER_WIDEST: usize = 4;

/// All eight widths at once, for unit-mass sources (the vertices themselves).
///
/// With u = d²/(2ε²) the weight of width kε is e^(−u/k²). Every k² divides 14400, so all
/// eight are integer powers of b = e^(−u/14400): with q = b²⁵ = e^(−u/576) and
/// p = b¹⁴⁴ = e^(−u/100), w₁₂ = q⁴, w₈ = q⁹, w₆ = q¹⁶, w₄ = q³⁶, w₃ = q⁶⁴, w₂ = q¹⁴⁴,
/// w₁₀ = p, w₅ = p⁴. One short polynomial and 23 multiplications replace eight `exp` calls.
struct ExactKernel {
    /// −1 / (2ε² · 14400): the argument of b per squared distance.
    b_per_d2: f64,
    /// Squared cutoff (2kε)² per width.
    cutoff2: [f64; 8],
}

/// Compacted squared distances and curvatures of the sources in each band of one query.
#[derive(Default)]
struct ExactScratch {
    inner_d2: Vec<f64>,
    inner_c: Vec<f64>,
    outer_d2: Vec<f64>,
    outer_c: Vec<f64>,
    /// Distances to one run of sources, before compaction (portable path).
    run_d2: Vec<f64>,
}

impl ExactScratch {
    /// The four band buffers, each at least `len` long.
    fn bands(&mut self, len: usize) -> [&mut [f64]; 4] {
        [
            grown(&mut self.inner_d2, len),
            grown(&mut self.inner_c, len),
            grown(&mut self.outer_d2, len),
            grown(&mut self.outer_c, len),
        ]
    }
}

/// Appends one source to the band its squared distance `d2` falls in (`bands` as
/// [`ExactScratch::bands`] gives them, `filled` their counts), to none beyond `max_cut`: both
/// bands are written and only the right count moves on, so there is no branch.
#[inline(always)]
fn push_banded(
    bands: &mut [&mut [f64]; 4],
    filled: &mut [usize; 2],
    (d2, c): (f64, f64),
    inner_cut: f64,
    max_cut: f64,
) {
    bands[0][filled[0]] = d2;
    bands[1][filled[0]] = c;
    bands[2][filled[1]] = d2;
    bands[3][filled[1]] = c;
    let near = d2 < inner_cut;
    filled[0] += near as usize;
    filled[1] += (!near && d2 < max_cut) as usize;
}

/// Pads both bands to whole lanes with entries at the largest cutoff `max_cut`, where every
/// width weighs nothing; returns their padded lengths.
fn pad_bands(bands: &mut [&mut [f64]; 4], filled: [usize; 2], max_cut: f64) -> [usize; 2] {
    let padded = filled.map(|n| n.div_ceil(LANES) * LANES);
    bands[0][filled[0]..padded[0]].fill(max_cut);
    bands[2][filled[1]..padded[1]].fill(max_cut);
    padded
}

/// Per width, the sums Σw and Σw·C in `LANES` partial sums each.
type LaneSums = ([[f64; LANES]; 8], [[f64; LANES]; 8]);

impl Kernel for ExactKernel {
    type Scratch = ExactScratch;
    type Out = [f64; 5];

    fn query(
        &self,
        scratch: &mut ExactScratch,
        q: DVec3,
        sources: &Sources,
        runs: &[std::ops::Range<usize>],
    ) -> [f64; 5] {
        #[cfg(target_arch = "x86_64")]
        if super::grid::has_avx2_fma() {
            // SAFETY: the CPU supports the features `avx2::query` is compiled for.
            let sums = unsafe { avx2::query(self, scratch, q, sources, runs) };
            return scale_differences(sums);
        }
        scale_differences(self.query_portable(scratch, q, sources, runs))
    }
}

/// |G(σᵢ) − G(2σᵢ)| for the five scales from the per-width sums. Each vertex is within
/// range of itself, so every denominator is at least 1.
fn scale_differences((den, num): LaneSums) -> [f64; 5] {
    let g: [f64; 8] =
        std::array::from_fn(|k| num[k].iter().sum::<f64>() / den[k].iter().sum::<f64>());
    SCALE_WIDTHS.map(|(a, b)| (g[a] - g[b]).abs())
}

impl ExactKernel {
    fn new(epsilon: f64) -> Self {
        Self {
            b_per_d2: -1.0 / (2.0 * epsilon * epsilon * 14400.0),
            cutoff2: WIDTHS.map(|k| (2.0 * k * epsilon).powi(2)),
        }
    }

    /// The per-width sums in plain Rust, for CPUs without AVX2 + FMA. Same bands and lane
    /// layout as the AVX2 path, so both sum in the same order (rounding differs: no fused
    /// multiply-adds here, which would be a library call without the FMA instructions).
    fn query_portable(
        &self,
        scratch: &mut ExactScratch,
        q: DVec3,
        s: &Sources,
        runs: &[std::ops::Range<usize>],
    ) -> LaneSums {
        const L: usize = LANES;
        let (inner_cut, max_cut) = (self.cutoff2[INNER_WIDEST], self.cutoff2[7]);
        let mut distances = std::mem::take(&mut scratch.run_d2);
        let mut bands = scratch.bands(compacted_len(runs));
        let mut filled = [0usize; 2];
        for run in runs {
            // Distances first, in a loop that vectorises; then the compaction.
            s.squared_distances(q, run.clone(), &mut distances);
            for (&d2, &c) in distances.iter().zip(&s.value[run.clone()]) {
                push_banded(&mut bands, &mut filled, (d2, c), inner_cut, max_cut);
            }
        }
        let [inner_padded, outer_padded] = pad_bands(&mut bands, filled, max_cut);
        let [inner_d2, inner_c, outer_d2, outer_c] = bands;
        let mut den = [[0.0f64; L]; 8];
        let mut num = [[0.0f64; L]; 8];
        for (d, c) in inner_d2[..inner_padded]
            .chunks_exact(L)
            .zip(inner_c[..inner_padded].chunks_exact(L))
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
        for (d, c) in outer_d2[..outer_padded]
            .chunks_exact(L)
            .zip(outer_c[..outer_padded].chunks_exact(L))
        {
            for lane in 0..L {
                let w = self.outer_weights(d[lane]);
                for (k, wk) in (INNER_WIDEST + 1..8).zip(w) {
                    let wk = if d[lane] < self.cutoff2[k] { wk } else { 0.0 };
                    den[k][lane] += wk;
                    num[k][lane] += wk * c[lane];
                }
            }
        }
        scratch.run_d2 = distances;
        (den, num)
    }

    /// Weights of the widths [`WIDTHS`] at squared distance `d2`.
    #[inline(always)]
    fn weights(&self, d2: f64) -> [f64; 8] {
        let b = exp_small(d2 * self.b_per_d2);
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

    /// Weights of the outer band's widths 8ε, 10ε and 12ε at squared distance `d2`, as
    /// [`Self::weights`] computes them.
    #[inline(always)]
    fn outer_weights(&self, d2: f64) -> [f64; 3] {
        let w = self.weights(d2);
        [w[5], w[6], w[7]]
    }
}

/// The exact kernel in AVX2 + FMA intrinsics: distances and band compaction four sources at
/// a time (a lane permutation from a 16-entry table), then the two bands' weight loops.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use glam::DVec3;

    use super::super::grid::{LANES, Sources, compacted_len};
    use super::{
        EXP_TAYLOR, ExactKernel, ExactScratch, INNER_WIDEST, LaneSums, pad_bands, push_banded,
    };

    /// For each 4-bit lane mask, the 32-bit lane indices that move the set 64-bit lanes to
    /// the front, in order.
    const COMPACT: [[i32; 8]; 16] = {
        let mut table = [[0i32; 8]; 16];
        let mut mask = 0;
        while mask < 16 {
            let mut out = 0;
            let mut lane = 0i32;
            while lane < 4 {
                if mask & (1 << lane) != 0 {
                    table[mask][2 * out] = 2 * lane;
                    table[mask][2 * out + 1] = 2 * lane + 1;
                    out += 1;
                }
                lane += 1;
            }
            mask += 1;
        }
        table
    };

    /// Stores the lanes of `v` selected by `mask` at `dst`, packed to the front; writes four
    /// lanes, so `dst` needs room for four.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn store_compacted(dst: *mut f64, v: __m256d, permutation: __m256i) {
        let packed = _mm256_permutevar8x32_epi32(_mm256_castpd_si256(v), permutation);
        // SAFETY: the caller gives room for four f64 at `dst`.
        unsafe { _mm256_storeu_pd(dst, _mm256_castsi256_pd(packed)) };
    }

    /// b = e^(x) for the 4 lanes of x, by [`super::exp_small`]'s polynomial.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn exp_small(x: __m256d) -> __m256d {
        let mut r = _mm256_set1_pd(EXP_TAYLOR[6]);
        for k in (0..6).rev() {
            r = _mm256_fmadd_pd(r, x, _mm256_set1_pd(EXP_TAYLOR[k]));
        }
        r
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn mul(a: __m256d, b: __m256d) -> __m256d {
        _mm256_mul_pd(a, b)
    }

    /// q = b²⁵, q⁴, q⁸ and p = b¹⁴⁴ for b = e^(d² · `b_per_d2`) (see [`ExactKernel`]): the
    /// outer band's weights need these, and the inner band's start from them.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn powers(d2: __m256d, b_per_d2: __m256d) -> [__m256d; 4] {
        let b = exp_small(mul(d2, b_per_d2));
        let b2 = mul(b, b);
        let b4 = mul(b2, b2);
        let b8 = mul(b4, b4);
        let b16 = mul(b8, b8);
        let q = mul(mul(b16, b8), b);
        let b32 = mul(b16, b16);
        let b128 = mul(mul(b32, b32), mul(b32, b32));
        let p = mul(b128, b16);
        let q2 = mul(q, q);
        let q4 = mul(q2, q2);
        [q, q4, mul(q4, q4), p]
    }

    /// Adds the weights `w` of widths `first..first + N`, each zero at and beyond its cutoff,
    /// and their products with the curvatures `c`, to the per-width sums (Σw, Σw·C).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn accumulate<const N: usize>(
        (den, num): &mut ([__m256d; 8], [__m256d; 8]),
        first: usize,
        w: [__m256d; N],
        d2: __m256d,
        c: __m256d,
        cut4: &[__m256d; 8],
    ) {
        for (k, wk) in (first..first + N).zip(w) {
            let wk = _mm256_and_pd(wk, _mm256_cmp_pd::<_CMP_LT_OQ>(d2, cut4[k]));
            den[k] = _mm256_add_pd(den[k], wk);
            num[k] = _mm256_fmadd_pd(wk, c, num[k]);
        }
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn query(
        kernel: &ExactKernel,
        scratch: &mut ExactScratch,
        q: DVec3,
        s: &Sources,
        runs: &[std::ops::Range<usize>],
    ) -> LaneSums {
        let cut = kernel.cutoff2;
        let (inner_cut, max_cut) = (cut[INNER_WIDEST], cut[7]);
        // Each band may receive every source plus a four-lane overhang.
        let mut bands = scratch.bands(compacted_len(runs) + LANES);
        let mut filled = [0usize; 2];
        let (qx, qy, qz) = (
            _mm256_set1_pd(q.x),
            _mm256_set1_pd(q.y),
            _mm256_set1_pd(q.z),
        );
        let (inner_cut4, max_cut4) = (_mm256_set1_pd(inner_cut), _mm256_set1_pd(max_cut));
        for run in runs {
            let (xs, ys, zs) = (&s.x[run.clone()], &s.y[run.clone()], &s.z[run.clone()]);
            let cs = &s.value[run.clone()];
            let whole = run.len() / 4 * 4;
            for i in (0..whole).step_by(4) {
                // SAFETY: i + 4 ≤ run.len(); a band's count never exceeds the sources seen,
                // and each band has four spare slots past them.
                unsafe {
                    let dx = _mm256_sub_pd(_mm256_loadu_pd(xs.as_ptr().add(i)), qx);
                    let dy = _mm256_sub_pd(_mm256_loadu_pd(ys.as_ptr().add(i)), qy);
                    let dz = _mm256_sub_pd(_mm256_loadu_pd(zs.as_ptr().add(i)), qz);
                    let d2 =
                        _mm256_fmadd_pd(dx, dx, _mm256_fmadd_pd(dy, dy, _mm256_mul_pd(dz, dz)));
                    let c = _mm256_loadu_pd(cs.as_ptr().add(i));
                    let near = _mm256_cmp_pd::<_CMP_LT_OQ>(d2, inner_cut4);
                    let far = _mm256_andnot_pd(near, _mm256_cmp_pd::<_CMP_LT_OQ>(d2, max_cut4));
                    let (near, far) = (_mm256_movemask_pd(near), _mm256_movemask_pd(far));
                    let p = _mm256_loadu_si256(COMPACT[near as usize].as_ptr().cast());
                    store_compacted(bands[0].as_mut_ptr().add(filled[0]), d2, p);
                    store_compacted(bands[1].as_mut_ptr().add(filled[0]), c, p);
                    let p = _mm256_loadu_si256(COMPACT[far as usize].as_ptr().cast());
                    store_compacted(bands[2].as_mut_ptr().add(filled[1]), d2, p);
                    store_compacted(bands[3].as_mut_ptr().add(filled[1]), c, p);
                    filled[0] += near.count_ones() as usize;
                    filled[1] += far.count_ones() as usize;
                }
            }
            for i in whole..run.len() {
                let d2 = DVec3::new(xs[i], ys[i], zs[i]).distance_squared(q);
                push_banded(&mut bands, &mut filled, (d2, cs[i]), inner_cut, max_cut);
            }
        }
        let [inner_padded, outer_padded] = pad_bands(&mut bands, filled, max_cut);
        let [inner_d2, inner_c, outer_d2, outer_c] = bands;

        let b_per_d2 = _mm256_set1_pd(kernel.b_per_d2);
        let cut4 = cut.map(|c| _mm256_set1_pd(c));
        let mut sums = ([_mm256_setzero_pd(); 8], [_mm256_setzero_pd(); 8]);
        // SAFETY (both loops): i + 4 ≤ the padded length, within the bands.
        for i in (0..inner_padded).step_by(4) {
            let (d2, c) = unsafe {
                let d2 = _mm256_loadu_pd(inner_d2.as_ptr().add(i));
                (d2, _mm256_loadu_pd(inner_c.as_ptr().add(i)))
            };
            let [q, q4, q8, p] = powers(d2, b_per_d2);
            let q16 = mul(q8, q8);
            let q32 = mul(q16, q16);
            let q64 = mul(q32, q32);
            let p2 = mul(p, p);
            let w = [
                mul(mul(q64, q64), q16),
                q64,
                mul(q32, q4),
                mul(p2, p2),
                q16,
                mul(q8, q),
                p,
                q4,
            ];
            accumulate(&mut sums, 0, w, d2, c, &cut4);
        }
        for i in (0..outer_padded).step_by(4) {
            let (d2, c) = unsafe {
                let d2 = _mm256_loadu_pd(outer_d2.as_ptr().add(i));
                (d2, _mm256_loadu_pd(outer_c.as_ptr().add(i)))
            };
            let [q, q4, q8, p] = powers(d2, b_per_d2);
            accumulate(
                &mut sums,
                INNER_WIDEST + 1,
                [mul(q8, q), p, q4],
                d2,
                c,
                &cut4,
            );
        }
        let (den, num) = sums;
        let lanes = |v: __m256d| {
            let mut out = [0.0; 4];
            // SAFETY: `out` holds four f64.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
            out
        };
        (den.map(lanes), num.map(lanes))
    }
}
/// The vertices bucketed for exact mode's neighbourhood search (cells half the largest
/// cutoff, 24ε, wide): built once, for both auto's cost estimate and the exact sums.
pub(super) struct ExactGrid<'a> {
    points: &'a [DVec3],
    epsilon: f64,
    /// The largest cutoff, 24ε.
    reach: f64,
    grid: Grid,
}

impl<'a> ExactGrid<'a> {
    pub(super) fn new(points: &'a [DVec3], epsilon: f64) -> Self {
        let reach = 2.0 * WIDTHS[7] * epsilon;
        Self {
            points,
            epsilon,
            reach,
            grid: Grid::new(points, reach / 2.0),
        }
    }

    /// Whether the average number of vertices within the largest cutoff (24ε) of a vertex,
    /// over up to 256 vertices spread through the index range, is below `limit`: whether
    /// exact mode's per-vertex cost is. Counting stops as soon as the total reaches the
    /// limit, so on a dense mesh (where the answer is no) the estimate costs a fraction of a
    /// full count.
    pub(super) fn pairs_per_vertex_below(&self, limit: f64) -> bool {
        let (points, reach) = (self.points, self.reach);
        let samples = points.len().min(256);
        if samples == 0 {
            return true;
        }
        let budget = limit * samples as f64;
        let mut total = 0usize;
        for i in 0..samples {
            let q = points[i * points.len() / samples];
            for run in candidate_runs(&self.grid, q, q, reach) {
                total += self.grid.order[run.slots]
                    .iter()
                    .filter(|&&j| points[j as usize].distance_squared(q) < reach * reach)
                    .count();
                if total as f64 >= budget {
                    return false;
                }
            }
        }
        (total as f64) < budget
    }

    /// Per-vertex |G(σᵢ) − G(2σᵢ)| for the five scales, summing over every vertex in range.
    pub(super) fn scale_maps(&self, curvature: &[f64]) -> Vec<[f64; 5]> {
        let sources = Sources::new(&self.grid, self.points, curvature);
        evaluate(
            &self.grid,
            &sources,
            &self.grid,
            self.points,
            self.reach,
            &ExactKernel::new(self.epsilon),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points in a 1 × 1 × 0.3 slab from a fixed linear congruential sequence, with a smooth
    /// curvature-like value each.
    fn slab(count: usize) -> (Vec<DVec3>, Vec<f64>) {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let points: Vec<DVec3> = (0..count)
            .map(|_| DVec3::new(next(), next(), 0.3 * next()))
            .collect();
        let value = points
            .iter()
            .map(|p| (7.0 * p.x).sin() + p.y * p.z)
            .collect();
        (points, value)
    }

    /// Σw and Σw·C per width at `q`, summed pair by pair with `f64::exp`.
    fn direct_sums(points: &[DVec3], value: &[f64], q: DVec3, epsilon: f64) -> [(f64, f64); 8] {
        WIDTHS.map(|k| {
            let sigma = k * epsilon;
            points
                .iter()
                .zip(value)
                .filter(|(p, _)| p.distance(q) < 2.0 * sigma)
                .fold((0.0, 0.0), |(den, num), (p, &c)| {
                    let w = (-p.distance_squared(q) / (2.0 * sigma * sigma)).exp();
                    (den + w, num + w * c)
                })
        })
    }

    /// Both builds of the kernel (portable, and AVX2 where the CPU has it) against the
    /// definition summed directly, on queries whose neighbourhoods fill both bands and end
    /// runs in partial lanes.
    #[test]
    fn banded_kernel_sums_match_the_direct_sums() {
        let (points, value) = slab(6000);
        let epsilon = 0.006;
        let kernel = ExactKernel::new(epsilon);
        let reach = 2.0 * WIDTHS[7] * epsilon;
        let grid = Grid::new(&points, reach / 2.0);
        let sources = Sources::new(&grid, &points, &value);
        let mut scratch = ExactScratch::default();
        let mut inner_band_sources = 0;
        for q in points.iter().step_by(97).copied() {
            let runs: Vec<_> = candidate_runs(&grid, q, q, reach)
                .into_iter()
                .map(|run| run.slots)
                .collect();
            let direct = direct_sums(&points, &value, q, epsilon);
            inner_band_sources += points
                .iter()
                .filter(|p| p.distance_squared(q) < kernel.cutoff2[INNER_WIDEST])
                .count();
            let mut builds = vec![(
                "portable",
                kernel.query_portable(&mut scratch, q, &sources, &runs),
            )];
            #[cfg(target_arch = "x86_64")]
            if super::super::grid::has_avx2_fma() {
                // SAFETY: the CPU has AVX2 and FMA.
                let sums = unsafe { avx2::query(&kernel, &mut scratch, q, &sources, &runs) };
                builds.push(("avx2", sums));
            }
            for (build, (den, num)) in builds {
                for (k, &(den_direct, num_direct)) in direct.iter().enumerate() {
                    let (den_k, num_k) = (den[k].iter().sum::<f64>(), num[k].iter().sum::<f64>());
                    assert!(
                        (den_k - den_direct).abs() <= 1e-12 * den_direct,
                        "{build} width {k}: Σw {den_k} against {den_direct}"
                    );
                    assert!(
                        (num_k - num_direct).abs() <= 1e-12 * den_direct,
                        "{build} width {k}: Σw·C {num_k} against {num_direct}"
                    );
                }
            }
        }
        // Every query sees itself; the slab is dense enough that the inner band holds more.
        assert!(inner_band_sources > 10 * points.len().div_ceil(97));
    }
}
