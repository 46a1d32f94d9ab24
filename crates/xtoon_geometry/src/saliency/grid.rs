//! The uniform grid of sources and queries: which runs of source cells can be within reach
//! of a query, and the loop that evaluates a Gaussian-sum kernel at every query over them.

use glam::DVec3;
use rayon::prelude::*;

use crate::mesh::PARALLEL_MIN;

/// Cells per axis at most, so the dense cell table stays small (≤ 2.1 M cells).
const MAX_GRID_DIM: usize = 128;

/// Points bucketed into a dense uniform grid (counting sort by cell).
pub(super) struct Grid {
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// `cell_start[c]..cell_start[c + 1]` are the sorted slots of cell `c`.
    cell_start: Vec<u32>,
    /// Sorted slot → index of the point.
    pub(super) order: Vec<u32>,
}

impl Grid {
    pub(super) fn new(points: &[DVec3], min_cell: f64) -> Self {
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
pub(super) struct Sources {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) z: Vec<f64>,
    /// Sum of the curvature of those vertices.
    pub(super) value: Vec<f64>,
}

impl Sources {
    pub(super) fn new(grid: &Grid, points: &[DVec3], value: &[f64]) -> Self {
        let pick = |f: &dyn Fn(usize) -> f64| grid.order.iter().map(|&i| f(i as usize)).collect();
        Sources {
            x: pick(&|i| points[i].x),
            y: pick(&|i| points[i].y),
            z: pick(&|i| points[i].z),
            value: pick(&|i| value[i]),
        }
    }

    /// Squared distances from `q` to the sources in `run`, into `out` (cleared first), in
    /// a loop the compiler vectorises.
    #[inline(always)]
    pub(super) fn squared_distances(
        &self,
        q: DVec3,
        run: std::ops::Range<usize>,
        out: &mut Vec<f64>,
    ) {
        let (xs, ys, zs) = (&self.x[run.clone()], &self.y[run.clone()], &self.z[run]);
        out.clear();
        out.extend(xs.iter().zip(ys).zip(zs).map(|((x, y), z)| {
            let (dx, dy, dz) = (x - q.x, y - q.y, z - q.z);
            dx * dx + dy * dy + dz * dz
        }));
    }
}

/// A Gaussian-sum kernel evaluated at one query point.
pub(super) trait Kernel: Sync {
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
pub(super) fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Implements [`Kernel::query`] by dispatching to `query_body` compiled for AVX2 + FMA when
/// the CPU has them, else for the baseline target.
macro_rules! dispatch_query {
    () => {
        fn query(
            &self,
            scratch: &mut Self::Scratch,
            q: ::glam::DVec3,
            sources: &$crate::saliency::grid::Sources,
            runs: &[std::ops::Range<usize>],
        ) -> Self::Out {
            #[cfg(target_arch = "x86_64")]
            if $crate::saliency::grid::has_avx2_fma() {
                // SAFETY: the CPU supports the features `query_avx2` is compiled for.
                return unsafe { self.query_avx2(scratch, q, sources, runs) };
            }
            self.query_body(scratch, q, sources, runs)
        }
    };
}
pub(super) use dispatch_query;

/// The AVX2 + FMA build of a kernel's `query_body`.
macro_rules! avx2_query {
    ($scratch:ty, $out:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn query_avx2(
            &self,
            scratch: &mut $scratch,
            q: ::glam::DVec3,
            sources: &$crate::saliency::grid::Sources,
            runs: &[std::ops::Range<usize>],
        ) -> $out {
            self.query_body(scratch, q, sources, runs)
        }
    };
}
pub(super) use avx2_query;

/// Lanes of the kernels' compacted inner loops: four f64, one AVX2 register.
pub(super) const LANES: usize = 4;

/// Slots a kernel needs to compact the sources of `runs` and pad them to whole lanes.
#[inline(always)]
pub(super) fn compacted_len(runs: &[std::ops::Range<usize>]) -> usize {
    runs.iter().map(|r| r.len()).sum::<usize>() + LANES
}

/// The first `len` entries of a scratch `buffer` kept across queries, grown (with default
/// values) where it is shorter.
#[inline(always)]
pub(super) fn grown<T: Clone + Default>(buffer: &mut Vec<T>, len: usize) -> &mut [T] {
    if buffer.len() < len {
        buffer.resize(len, T::default());
    }
    &mut buffer[..len]
}

/// Slots of a run of consecutive source cells along z, with the run's box.
pub(super) struct CandidateRun {
    pub(super) slots: std::ops::Range<usize>,
    lo: DVec3,
    hi: DVec3,
}

/// Evaluates `kernel` at every query point over the sources within `reach`. Queries are
/// processed per cell of `query_grid`: the cell's candidate source runs are found once, and
/// each query skips the runs whose box is out of its reach.
pub(super) fn evaluate<K: Kernel>(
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
pub(super) fn candidate_runs(grid: &Grid, lo: DVec3, hi: DVec3, reach: f64) -> Vec<CandidateRun> {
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
