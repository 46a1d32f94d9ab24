//! Eight at a time: the Rusinkiewicz face fit and the default estimator's face stage, its
//! normal refinement's tilt fits, and the read-outs of its ring averages.
//!
//! One face at a time the fit is about 250 dependent f64 operations, which as the default
//! estimator's face stage would take 40 % of its time. Here lane `l` of every vector holds face
//! `l` of a batch (structure of arrays), so each operation serves eight faces (two SSE
//! instructions, or one where the build enables AVX). Precision: edges are differenced in f64
//! (so a small face far from the origin keeps its shape) and the system is set up in f32,
//! whose entries are sums of products without cancellation, accurate to 1e-7, while its
//! right-hand side is already limited by the f32 normals' differences. The solve, where a
//! sliver's conditioning amplifies rounding, is exact in f64 (trimesh2 2.13 takes a shortcut
//! there that costs 8–26 % mean-curvature error on tori and ellipsoids). Every accuracy
//! figure matches an all-f64 scalar fit to the digits the tests print.

use std::ops::{Add, Mul, Range, Sub};

use glam::{DVec3, Vec3};
use wide::{CmpEq, CmpGt, CmpLe, CmpLt, CmpNe, f32x8, f64x4};

use super::{
    FaceFit, Frame, NOISE, Packed, SCATTER, Sym, TWICE_ROUNDING_FULL, TWICE_ROUNDING_NONE,
    TWICING_FULL, TWICING_NONE, Tilt, Transport,
};
use crate::mesh::SurfaceMesh;

/// Faces per batch: the lanes of an `f32x8`.
pub(super) const BATCH: usize = 8;

/// Eight 3-vectors, one per lane.
#[derive(Clone, Copy)]
struct V3 {
    x: f32x8,
    y: f32x8,
    z: f32x8,
}

impl V3 {
    #[inline(always)]
    fn gather(lanes: &[Vec3; BATCH]) -> Self {
        let l = lanes;
        Self {
            x: f32x8::new([
                l[0].x, l[1].x, l[2].x, l[3].x, l[4].x, l[5].x, l[6].x, l[7].x,
            ]),
            y: f32x8::new([
                l[0].y, l[1].y, l[2].y, l[3].y, l[4].y, l[5].y, l[6].y, l[7].y,
            ]),
            z: f32x8::new([
                l[0].z, l[1].z, l[2].z, l[3].z, l[4].z, l[5].z, l[6].z, l[7].z,
            ]),
        }
    }

    #[inline(always)]
    fn dot(self, o: Self) -> f32x8 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    fn cross(self, o: Self) -> Self {
        Self {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    #[inline(always)]
    fn scale(self, s: f32x8) -> Self {
        Self {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    #[inline(always)]
    fn select(mask: f32x8, t: Self, f: Self) -> Self {
        Self {
            x: mask.blend(t.x, f.x),
            y: mask.blend(t.y, f.y),
            z: mask.blend(t.z, f.z),
        }
    }
}

impl Add for V3 {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for V3 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl Mul<f32x8> for V3 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: f32x8) -> Self {
        self.scale(s)
    }
}

/// Eight symmetric 3×3 tensors, components `xx xy xz yy yz zz`.
type Sym8 = [f32x8; 6];

#[inline(always)]
fn sym_mul(m: &Sym8, x: V3) -> V3 {
    V3 {
        x: m[0] * x.x + m[1] * x.y + m[2] * x.z,
        y: m[1] * x.x + m[3] * x.y + m[4] * x.z,
        z: m[2] * x.x + m[4] * x.y + m[5] * x.z,
    }
}

/// Mixed Voronoi areas of the corners, lane by lane as
/// [`mixed_corner_areas`](crate::mesh::mixed_corner_areas) (same branch order).
#[inline(always)]
fn mixed_corner_areas(l2: [f32x8; 3], area: f32x8) -> [f32x8; 3] {
    let zero = f32x8::ZERO;
    let w = [
        l2[0] * (l2[1] + l2[2] - l2[0]),
        l2[1] * (l2[2] + l2[0] - l2[1]),
        l2[2] * (l2[0] + l2[1] - l2[2]),
    ];
    let obtuse = [w[0].cmp_le(zero), w[1].cmp_le(zero), w[2].cmp_le(zero)];
    let half = area * f32x8::splat(0.5);
    let quarter = area * f32x8::splat(0.25);
    let s = half / (w[0] + w[1] + w[2]);
    let voronoi = [s * (w[1] + w[2]), s * (w[2] + w[0]), s * (w[0] + w[1])];
    [
        obtuse[0].blend(half, (obtuse[1] | obtuse[2]).blend(quarter, voronoi[0])),
        obtuse[0].blend(
            quarter,
            obtuse[1].blend(half, obtuse[2].blend(quarter, voronoi[1])),
        ),
        (obtuse[0] | obtuse[1]).blend(quarter, obtuse[2].blend(half, voronoi[2])),
    ]
}

/// Solves four fits' normal equations `[[uu, uv, 0], [uv, uu + vv, uv], [0, uv, vv]]·k = rhs`
/// exactly in f64 by the adjugate (one division), giving zero curvature where the system is
/// singular (a degenerate face).
#[inline(always)]
fn solve_fit(uu: f64x4, uv: f64x4, vv: f64x4, rhs: [f64x4; 3]) -> [f64x4; 3] {
    let (a, b, c, d, e) = (uu, uv, uu + vv, uv, vv);
    let cofactor00 = c * e - d * d;
    let det = a * cofactor00 - b * b * e;
    let scale = a.max(c).max(e);
    // Also false for NaN: such a face contributes nothing.
    let well_conditioned = det
        .abs()
        .cmp_gt(f64x4::splat(1e-14) * scale * scale * scale);
    let inverse = f64x4::ONE / det;
    let (adj01, adj02, adj11, adj12, adj22) = (-b * e, b * d, a * e, -a * d, a * c - b * b);
    let zero = f64x4::ZERO;
    [
        well_conditioned.blend(
            (cofactor00 * rhs[0] + adj01 * rhs[1] + adj02 * rhs[2]) * inverse,
            zero,
        ),
        well_conditioned.blend(
            (adj01 * rhs[0] + adj11 * rhs[1] + adj12 * rhs[2]) * inverse,
            zero,
        ),
        well_conditioned.blend(
            (adj02 * rhs[0] + adj12 * rhs[1] + adj22 * rhs[2]) * inverse,
            zero,
        ),
    ]
}

/// The eight f32 lanes as two halves of four f64 lanes, exactly.
#[inline(always)]
fn halves(x: f32x8) -> [f64x4; 2] {
    let x = x.to_array();
    let x = |i: usize| f64::from(x[i]);
    [
        f64x4::new([x(0), x(1), x(2), x(3)]),
        f64x4::new([x(4), x(5), x(6), x(7)]),
    ]
}
/// Eight f32 lanes from two halves of four f64 lanes, each rounded to f32.
#[inline(always)]
fn joined([lo, hi]: [f64x4; 2]) -> f32x8 {
    let (lo, hi) = (lo.to_array(), hi.to_array());
    f32x8::new([
        lo[0] as f32,
        lo[1] as f32,
        lo[2] as f32,
        lo[3] as f32,
        hi[0] as f32,
        hi[1] as f32,
        hi[2] as f32,
        hi[3] as f32,
    ])
}

/// Eight lanes of f32 solved as two halves of four f64 lanes.
#[inline(always)]
fn solve_fit_f32(uu: f32x8, uv: f32x8, vv: f32x8, rhs: [f32x8; 3]) -> [f32x8; 3] {
    let (uu, uv, vv) = (halves(uu), halves(uv), halves(vv));
    let rhs = [halves(rhs[0]), halves(rhs[1]), halves(rhs[2])];
    let lo = solve_fit(uu[0], uv[0], vv[0], [rhs[0][0], rhs[1][0], rhs[2][0]]);
    let hi = solve_fit(uu[1], uv[1], vv[1], [rhs[0][1], rhs[1][1], rhs[2][1]]);
    [
        joined([lo[0], hi[0]]),
        joined([lo[1], hi[1]]),
        joined([lo[2], hi[2]]),
    ]
}

/// Eight faces' fits (Rusinkiewicz 2004, section 3), lane by lane: the frame `(t, b)` with
/// face normal `n`, the second fundamental form `k = [kuu, kuv, kvv]` in that frame, and the
/// corners' mixed Voronoi areas. A degenerate face has zero `t`, `b`, `n` and `k` (its areas
/// still count in its vertices').
pub(super) struct FaceFits {
    t: V3,
    b: V3,
    n: V3,
    k: [f32x8; 3],
    corner_areas: [f32x8; 3],
}

impl FaceFits {
    /// Lane by lane as [`FaceFit`]s (each vector converted once).
    #[inline(always)]
    pub(super) fn lanes(&self) -> [FaceFit; BATCH] {
        let [tx, ty, tz] = [self.t.x, self.t.y, self.t.z].map(f32x8::to_array);
        let [bx, by, bz] = [self.b.x, self.b.y, self.b.z].map(f32x8::to_array);
        let k = self.k.map(f32x8::to_array);
        let areas = self.corner_areas.map(f32x8::to_array);
        let mut fits = [FaceFit::default(); BATCH];
        for (l, fit) in fits.iter_mut().enumerate() {
            *fit = FaceFit {
                t: Vec3::new(tx[l], ty[l], tz[l]),
                b: Vec3::new(bx[l], by[l], bz[l]),
                k: [k[0][l], k[1][l], k[2][l]],
                corner_areas: [areas[0][l], areas[1][l], areas[2][l]],
            };
        }
        fits
    }
}

impl SurfaceMesh {
    /// Fits the faces of `batch` (one to [`BATCH`]; unused lanes repeat the first face): the
    /// normal equations of `[u v 0; 0 u v]·[kuu kuv kvv]ᵀ = [dn·t, dn·b]` over the three
    /// edges, with `t` along edge 0 so that edge has `(u, v) = (|e0|, 0)`; edges and normal
    /// differences each sum to zero around the face, which gives the third of each for free.
    #[inline(always)]
    pub(super) fn fit_faces(&self, batch: &[[u32; 3]], normals: &[Vec3]) -> FaceFits {
        debug_assert!(!batch.is_empty() && batch.len() <= BATCH);
        let face = |l: usize| *batch.get(l).unwrap_or(&batch[0]);
        let mut edges = [[Vec3::ZERO; BATCH]; 2];
        let mut normal_differences = [[Vec3::ZERO; BATCH]; 2];
        for l in 0..BATCH {
            let f = face(l);
            let n = [
                normals[f[0] as usize],
                normals[f[1] as usize],
                normals[f[2] as usize],
            ];
            // Edge i runs between the two corners other than i.
            edges[0][l] = self.offset(f[1] as usize, f[2] as usize);
            edges[1][l] = self.offset(f[2] as usize, f[0] as usize);
            normal_differences[0][l] = n[2] - n[1];
            normal_differences[1][l] = n[0] - n[2];
        }
        let (e0, e1) = (V3::gather(&edges[0]), V3::gather(&edges[1]));
        let (dn0, dn1) = (
            V3::gather(&normal_differences[0]),
            V3::gather(&normal_differences[1]),
        );

        let len0_sq = e0.dot(e0);
        let len0 = len0_sq.sqrt();
        let cross = e0.cross(e1);
        let cross_len = cross.dot(cross).sqrt();
        let corner_areas = mixed_corner_areas(
            [len0_sq, e1.dot(e1), (e0 + e1).dot(e0 + e1)],
            cross_len * f32x8::splat(0.5),
        );
        let zero = f32x8::ZERO;
        let valid = len0.cmp_gt(zero) & cross_len.cmp_gt(zero) & (len0 * cross_len).is_finite();
        let one = f32x8::ONE;
        let t = e0 * (one / len0);
        let n = cross * (one / cross_len);
        let b = n.cross(t);
        let (u0, u1, v1) = (len0, e1.dot(t), e1.dot(b));
        let (u2, v2) = (zero - u0 - u1, zero - v1);
        let (dnu0, dnv0, dnu1, dnv1) = (dn0.dot(t), dn0.dot(b), dn1.dot(t), dn1.dot(b));
        let (dnu2, dnv2) = (zero - dnu0 - dnu1, zero - dnv0 - dnv1);
        let uu = u0 * u0 + u1 * u1 + u2 * u2;
        let uv = u1 * v1 + u2 * v2;
        let vv = v1 * v1 + v2 * v2;
        let rhs = [
            u0 * dnu0 + u1 * dnu1 + u2 * dnu2,
            v1 * dnu1 + v2 * dnu2 + u0 * dnv0 + u1 * dnv1 + u2 * dnv2,
            v1 * dnv1 + v2 * dnv2,
        ];
        let [kuu, kuv, kvv] = solve_fit_f32(uu, uv, vv, rhs);
        // A degenerate face contributes nothing (its areas still count in the vertex's).
        let none = V3 {
            x: zero,
            y: zero,
            z: zero,
        };
        FaceFits {
            t: V3::select(valid, t, none),
            b: V3::select(valid, b, none),
            n: V3::select(valid, n, none),
            k: [kuu, kuv, kvv],
            corner_areas,
        }
    }

    /// Fits the faces of `batch` (one to [`BATCH`]) and adds, at each of their corners in
    /// `owned`, the face's tensor transported into the corner's plane and weighted by its
    /// mixed area, to `out[corner − owned.start]`.
    #[inline(always)]
    pub(super) fn accumulate_face_batch(
        &self,
        batch: &[[u32; 3]],
        normals: &[Vec3],
        owned: &Range<u32>,
        out: &mut [Sym],
    ) {
        let face = |l: usize| *batch.get(l).unwrap_or(&batch[0]);
        let FaceFits {
            t,
            b,
            n,
            k: [kuu, kuv, kvv],
            corner_areas,
        } = self.fit_faces(batch, normals);

        // The face's world tensor kuu·t tᵀ + kuv·(t bᵀ + b tᵀ) + kvv·b bᵀ, as t pᵀ + b qᵀ.
        let p = t * kuu + b * kuv;
        let q = t * kuv + b * kvv;
        let tensor: Sym8 = [
            t.x * p.x + b.x * q.x,
            t.x * p.y + b.x * q.y,
            t.x * p.z + b.x * q.z,
            t.y * p.y + b.y * q.y,
            t.y * p.z + b.y * q.z,
            t.z * p.z + b.z * q.z,
        ];

        let (zero, one, two) = (f32x8::ZERO, f32x8::splat(1.0), f32x8::splat(2.0));
        // Past 120° between the normals (a fold) the rotation stops being meaningful; the
        // bound only keeps the weights finite there.
        let least = f32x8::splat(0.5);
        for (corner, area) in corner_areas.iter().enumerate() {
            if !batch.iter().any(|f| owned.contains(&f[corner])) {
                continue;
            }
            let mut receivers = [Vec3::ZERO; BATCH];
            for (l, receiver) in receivers.iter_mut().enumerate() {
                *receiver = normals[face(l)[corner] as usize];
            }
            let receiver = V3::gather(&receivers);
            // Read in the receiving vertex's plane through the minimal rotation that takes it
            // to the face's (`Transport`, without its truncation: here each receiver is
            // known): S − k (m gᵀ + g mᵀ) + k² (n·g) m mᵀ, with n the receiver's normal, m the
            // face's, g = S n and k = 1 / (1 + n·m). Truncated to k = ½ and no last term, as
            // the ring averages are, it would leave a bias of O(θ⁴) that twicing cannot remove
            // (3e-6 of H on a 64 × 32 UV sphere, 30 times the raw fits').
            let g = sym_mul(&tensor, receiver);
            let m = n;
            let k = one / (one + receiver.dot(m)).max(least);
            // k m gᵀ + k g mᵀ − k² (n·g) m mᵀ = a gᵀ + g aᵀ − m bᵀ with a = k m and
            // b = k² (n·g) m, each term of the symmetric sum halved on the diagonal.
            let a = m * k;
            let b = a * (k * g.dot(receiver));
            let weighted = f32x8::transpose([
                (tensor[0] - (two * a.x * g.x - m.x * b.x)) * *area,
                (tensor[1] - (a.x * g.y + g.x * a.y - m.x * b.y)) * *area,
                (tensor[2] - (a.x * g.z + g.x * a.z - m.x * b.z)) * *area,
                (tensor[3] - (two * a.y * g.y - m.y * b.y)) * *area,
                (tensor[4] - (a.y * g.z + g.y * a.z - m.y * b.z)) * *area,
                (tensor[5] - (two * a.z * g.z - m.z * b.z)) * *area,
                zero,
                zero,
            ]);
            // Transposed, lane l is face l's padded tensor: one 8-lane add per corner.
            for (f, lane) in batch.iter().zip(weighted) {
                let x = f[corner];
                if owned.contains(&x) {
                    let sum = &mut out[(x - owned.start) as usize];
                    *sum = (f32x8::from(*sum) + lane).to_array();
                }
            }
        }
    }

    /// For each of up to [`BATCH`] `vertices` `v`, the tangent vector δ that levels `v`'s
    /// plane (in the frame of its own normal, every vertex's normal as `normal` gives it:
    /// face-averaged, or the first fit's) against its 1-ring
    /// ([`refined_normals`](Self::refined_normals)), and `|δ| / (h·|S|)`, h being the ring's
    /// RMS edge length; zero where the ring does not span the plane or the normal is zero.
    /// Lanes past `vertices.len()` are zero.
    ///
    /// One pass over the ring gathers the moments of two weighted least-squares fits (weights
    /// 1/|t|², so near and far neighbours count alike): S from the normal differences,
    /// `(n_j − n)·(u, w) ≈ S t`, whose error is first order like the normals' and enters the
    /// tilt only through the ring's asymmetry; then δ from the heights, which are linear in
    /// S, so the third moments of t carry S in without a second pass. (S from the per-face
    /// Rusinkiewicz fits instead gives the same errors to 3 % on every family, and costs a
    /// face-major pass more: measured on the 524,288-vertex jittered torus, 118 ms for this
    /// fit against 85 + 100 ms.)
    ///
    /// Lane `l` walks vertex `l`'s ring, eight rings side by side; a lane whose ring is done
    /// (or whose neighbour coincides with it in the plane) adds nothing, so each lane sums in
    /// its ring's order and gives the bits of a one-vertex walk.
    pub(super) fn normal_tilts(
        &self,
        vertices: &[usize],
        normal: impl Fn(usize) -> Vec3,
    ) -> [Tilt; BATCH] {
        // In f32, as the one-vertex fit: offsets are the input coordinates' exact differences
        // (`SurfaceMesh::offset`), and heights of O(κh²) keep a relative precision of about 1e-6.
        let mut tilts = [Tilt::default(); BATCH];
        let mut frames = [(Vec3::ZERO, Vec3::ZERO, Vec3::ZERO); BATCH];
        let mut own = [Vec3::ZERO; BATCH];
        let mut rings: [&[u32]; BATCH] = [&[]; BATCH];
        for (l, &v) in vertices.iter().enumerate() {
            let n = normal(v);
            if n == Vec3::ZERO {
                continue;
            }
            let frame = Frame::new(n);
            frames[l] = (frame.u, frame.w, frame.n);
            own[l] = self.positions[v];
            rings[l] = self.neighbors(v);
        }
        let longest = rings.iter().map(|r| r.len()).max().unwrap_or(0);
        let (fu, fw, fn_) = (
            V3::gather(&frames.map(|f| f.0)),
            V3::gather(&frames.map(|f| f.1)),
            V3::gather(&frames.map(|f| f.2)),
        );
        let origin = V3::gather(&own);
        let inverse_scale = f32x8::splat(self.inverse_scale_f32);
        let zero = f32x8::ZERO;
        let mut m = [zero; 14];
        for k in 0..longest {
            // A finished lane reads its own position and a zero normal: t = 0, skipped.
            let mut position = own;
            let mut other = [Vec3::ZERO; BATCH];
            for l in 0..BATCH {
                if let Some(&j) = rings[l].get(k) {
                    position[l] = self.positions[j as usize];
                    other[l] = normal(j as usize);
                }
            }
            let d = (V3::gather(&position) - origin) * inverse_scale;
            let other = V3::gather(&other);
            let (u, w) = (d.dot(fu), d.dot(fw));
            let t2 = u * u + w * w;
            let skip = t2.cmp_le(zero);
            let (h, gu, gw) = (d.dot(fn_), other.dot(fu), other.dot(fw));
            let weight = f32x8::ONE / t2;
            let (wu, wv) = (weight * u, weight * w);
            let terms = [
                wu * u,
                wu * w,
                wv * w,
                wu * h,
                wv * h,
                wu * u * u,
                wu * u * w,
                wu * w * w,
                wv * w * w,
                wu * gu,
                wv * gu,
                wu * gw,
                wv * gw,
                t2,
            ];
            for (sum, term) in m.iter_mut().zip(terms) {
                *sum = skip.blend(*sum, *sum + term);
            }
        }
        let mut ring_len = [1.0f32; BATCH];
        for (len, ring) in ring_len.iter_mut().zip(&rings) {
            *len = ring.len().max(1) as f32;
        }
        let (tilt, ratio, edge, curvature) = tilts_from_moments(&m, fu, fw, f32x8::new(ring_len));
        let (tilt, ratio) = (
            (tilt.x.to_array(), tilt.y.to_array(), tilt.z.to_array()),
            ratio.to_array(),
        );
        let (edge, curvature) = (edge.to_array(), curvature.to_array());
        for l in 0..vertices.len() {
            if frames[l].2 != Vec3::ZERO {
                tilts[l] = Tilt {
                    tilt: Vec3::new(tilt.0[l], tilt.1[l], tilt.2[l]),
                    ratio: ratio[l],
                    edge: edge[l],
                    curvature: curvature[l],
                };
            }
        }
        tilts
    }
}

/// The one-vertex tilt from its moments (`TiltMoments::tilt`, the test reference) in eight
/// lanes, operation for operation (so with the same bits): the tilt in the frames `(u, w)`,
/// its ratio, the RMS edge and |S|, all zero in a lane whose ring does not span its plane.
#[inline(always)]
fn tilts_from_moments(m: &[f32x8; 14], u: V3, w: V3, ring_len: f32x8) -> (V3, f32x8, f32x8, f32x8) {
    // Second moments (tt), heights (th), third moments (ttt), normal differences (tg).
    let (uu, uw, ww, uh, wh) = (m[0], m[1], m[2], m[3], m[4]);
    let (uuu, uuw, uww, www) = (m[5], m[6], m[7], m[8]);
    let (ugu, wgu, ugw, wgw, sum_sq) = (m[9], m[10], m[11], m[12], m[13]);
    let edge = (sum_sq / ring_len).sqrt();
    let det = uu * ww - uw * uw;
    let undetermined = det.cmp_le(f32x8::splat(1e-4) * (uu + ww) * (uu + ww));
    let [uu2, uw2, ww2] = [halves(uu), halves(uw), halves(ww)];
    let [r1, r2, r3] = [halves(ugu), halves(wgu + ugw), halves(wgw)];
    let det2 = halves(det);
    let mut abc = [[f64x4::ZERO; 2]; 3];
    for h in 0..2 {
        let (m11, m12, m22) = (uu2[h], uw2[h], ww2[h]);
        let (r1, r2, r3) = (r1[h], r2[h], r3[h]);
        let inverse = f64x4::ONE / (det2[h] * (m11 + m22));
        abc[0][h] =
            ((r1 * ((m11 + m22) * m22 - m12 * m12)) - m12 * (r2 * m22 - r3 * m12)) * inverse;
        abc[1][h] = (m11 * (r2 * m22 - r3 * m12) - r1 * m12 * m22) * inverse;
        abc[2][h] = (m11 * ((m11 + m22) * r3 - m12 * r2) + m12 * m12 * (r1 - r3)) * inverse;
    }
    let [a, b, c] = abc.map(joined);
    let (half, two) = (f32x8::splat(0.5), f32x8::splat(2.0));
    let b1 = negated(uh + half * (a * uuu + two * b * uuw + c * uww));
    let b2 = negated(wh + half * (a * uuw + two * b * uww + c * www));
    let inverse = f32x8::ONE / det;
    let tilt = u * ((b1 * ww - b2 * uw) * inverse) + w * ((uu * b2 - uw * b1) * inverse);
    let curvature = (a * a + two * b * b + c * c).sqrt();
    let ratio = tilt.dot(tilt).sqrt() / (edge * curvature + f32x8::splat(f32::MIN_POSITIVE));
    let zero = V3 {
        x: f32x8::ZERO,
        y: f32x8::ZERO,
        z: f32x8::ZERO,
    };
    (
        V3::select(undetermined, zero, tilt),
        undetermined.blend(f32x8::ZERO, ratio),
        undetermined.blend(f32x8::ZERO, edge),
        undetermined.blend(f32x8::ZERO, curvature),
    )
}

/// `-x` as scalar negation is: the sign bit flipped (wide's `-x` is `0 − x`, which loses a
/// zero's sign).
#[inline(always)]
fn negated(x: f32x8) -> f32x8 {
    x ^ f32x8::splat(-0.0)
}

/// Component `i` of eight tensors (or sums) `rows` in lane `l` = row `l`.
#[inline(always)]
fn columns(rows: &[[f32; 8]; BATCH]) -> Sym8 {
    let column = |i: usize| {
        f32x8::new([
            rows[0][i], rows[1][i], rows[2][i], rows[3][i], rows[4][i], rows[5][i], rows[6][i],
            rows[7][i],
        ])
    };
    [
        column(0),
        column(1),
        column(2),
        column(3),
        column(4),
        column(5),
    ]
}

/// How far a vertex's raw world tensor and its ring average (both tangent to the vertex's
/// plane) disagree: their relative Frobenius distance, for eight vertices. A few 1e-4 where
/// the per-face fits agree (a regular, sliver or graded mesh, where averaging mostly adds its
/// O(h²) bias), 1e-3 to 1 where they scatter (irregular tessellation, noise). Relative, so
/// the choices made from it do not depend on the mesh's scale.
#[inline(always)]
pub(super) fn disagreement(raw: &Sym8, averaged: &Sym8) -> f32x8 {
    let difference: Sym8 = std::array::from_fn(|i| raw[i] - averaged[i]);
    sym_norm(&difference) / (sym_norm(raw) + sym_norm(averaged) + f32x8::splat(f32::MIN_POSITIVE))
}

/// Frobenius norm of eight symmetric tensors, lane by lane as `sym_norm`.
#[inline(always)]
fn sym_norm(m: &Sym8) -> f32x8 {
    (m[0] * m[0]
        + m[3] * m[3]
        + m[5] * m[5]
        + f32x8::splat(2.0) * (m[1] * m[1] + m[2] * m[2] + m[4] * m[4]))
        .sqrt()
}

/// `share_between` in eight lanes.
#[inline(always)]
fn share_between(x: f32x8, low: f32, high: f32) -> f32x8 {
    ((x - f32x8::splat(low)) / f32x8::splat(high - low))
        .max(f32x8::ZERO)
        .min(f32x8::ONE)
}

/// The read-out of the first average for eight vertices, lane by lane as the one-vertex
/// code (operation for operation, so with the same bits): each sum's
/// [`mean_in_plane`](Transport::mean_in_plane) for the vertex of unit normal `normals[l]`,
/// and the second-average share that its [`disagreement`] with the raw
/// tensor `raws[l]` gives.
pub(super) fn first_averages(
    sums: &[Transport; BATCH],
    normals: &[Vec3; BATCH],
    raws: &[Sym; BATCH],
) -> ([Packed; BATCH], [f32; BATCH]) {
    let (a, c, weight) = transposed(sums);
    let n = V3::gather(normals);
    let half = f32x8::splat(0.5);
    let two = f32x8::splat(2.0);
    let m = corrected(&a, &c, n);
    // `project`, then `scaled` by the inverse weight; zero where no weight.
    let g = sym_mul(&m, n);
    let h = g - n * (half * g.dot(n));
    let inverse = f32x8::ONE / weight;
    let unweighted = weight.cmp_le(f32x8::ZERO);
    let mean = [
        m[0] - two * n.x * h.x,
        m[1] - (n.x * h.y + h.x * n.y),
        m[2] - (n.x * h.z + h.x * n.z),
        m[3] - two * n.y * h.y,
        m[4] - (n.y * h.z + h.y * n.z),
        m[5] - two * n.z * h.z,
    ]
    .map(|x| unweighted.blend(f32x8::ZERO, x * inverse));
    let disagreement = disagreement(&columns(raws), &mean);
    let shares = (share_between(disagreement, SCATTER, NOISE)
        - (f32x8::ONE - share_between(disagreement, TWICING_FULL, TWICING_NONE)))
    .to_array();
    let mean = mean.map(f32x8::to_array);
    let packed = std::array::from_fn(|l| std::array::from_fn(|i| mean[i][l]));
    (packed, shares)
}

/// Eight [`Transport`] sums in lanes: `A`, the `C_k` and the weights.
#[inline(always)]
fn transposed(sums: &[Transport; BATCH]) -> (Sym8, [Sym8; 3], f32x8) {
    let a = columns(&sums.each_ref().map(|s| s.a.to_array()));
    let c = [0, 1, 2].map(|k| columns(&sums.each_ref().map(|s| s.c[k].to_array())));
    let weight = f32x8::new(sums.each_ref().map(|s| s.weight));
    (a, c, weight)
}

/// [`Transport::corrected`] in eight lanes, from [`transposed`] sums.
#[inline(always)]
fn corrected(a: &Sym8, c: &[Sym8; 3], n: V3) -> Sym8 {
    let half = f32x8::splat(0.5);
    let g = [sym_mul(&c[0], n), sym_mul(&c[1], n), sym_mul(&c[2], n)];
    [
        a[0] - g[0].x,
        a[1] - half * (g[0].y + g[1].x),
        a[2] - half * (g[0].z + g[2].x),
        a[3] - g[1].y,
        a[4] - half * (g[1].z + g[2].y),
        a[5] - g[2].z,
    ]
}

/// Eight tangent frames `(u, w)`, lane by lane as [`Frame::new`] for a nonzero normal (a zero
/// normal's lane is left to the caller).
#[inline(always)]
fn frames(n: V3) -> (V3, V3) {
    let sign = f32x8::ONE | (n.z & f32x8::splat(-0.0));
    let a = f32x8::splat(-1.0) / (sign + n.z);
    let b = n.x * n.y * a;
    (
        V3 {
            x: f32x8::ONE + sign * n.x * n.x * a,
            y: sign * b,
            z: negated(sign) * n.x,
        },
        V3 {
            x: b,
            y: sign + n.y * n.y * a,
            z: negated(n.y),
        },
    )
}

/// [`Frame::tangent`] in eight lanes: `[kuu, kuw, kww]` of the world tensors `m`.
#[inline(always)]
fn tangent(m: &Sym8, u: V3, w: V3) -> [f32x8; 3] {
    let mu = sym_mul(m, u);
    [mu.dot(u), mu.dot(w), sym_mul(m, w).dot(w)]
}

/// What the default estimator's last pass gathers per vertex before its read-out
/// (`SurfaceMesh::last_pass`), for eight vertices; lanes past the run's end stay as
/// `Default` leaves them (zero normal: flat).
#[derive(Default)]
pub(super) struct LastPassInputs {
    /// The vertex's unit normal (zero: no tangent plane; the lane's result is zero).
    pub(super) normal: [Vec3; BATCH],
    /// Its first average K(T), a world tensor.
    pub(super) once: [Sym; BATCH],
    /// Its share of the second average before the rounding rule.
    pub(super) share: [f32; BATCH],
    /// Where the share is negative: the ring's shortest and mean squared edge and the input's
    /// rounding at the vertex (the last pass's rounding rule).
    pub(super) shortest: [f64; BATCH],
    pub(super) mean: [f64; BATCH],
    pub(super) rounding: [f64; BATCH],
    /// Where the share is nonzero: the ring's weighted sum of K(T), to be read in the plane...
    pub(super) sum: [Transport; BATCH],
    /// ... unless the vertex takes a deeper average: then the second average as read.
    pub(super) read: [Option<[f32; 3]>; BATCH],
}

/// The last pass's result for eight vertices: their frames and final tangent tensors.
pub(super) struct LastPass {
    u: V3,
    w: V3,
    n: V3,
    k: [f32x8; 3],
    flat: f32x8,
}

impl LastPassInputs {
    /// The read-out, lane by lane as the one-vertex last pass: the frame, K(T) in it, the
    /// rounding rule's share, the second average read in the plane, and their blend.
    #[inline(always)]
    pub(super) fn read_out(&self) -> LastPass {
        let n = V3::gather(&self.normal);
        let zero = f32x8::ZERO;
        let flat = n.x.cmp_eq(zero) & n.y.cmp_eq(zero) & n.z.cmp_eq(zero);
        let (u, w) = frames(n);
        let [kuu, kuw, kww] = tangent(&columns(&self.once), u, w);
        let two = f32x8::splat(2.0);
        // The rounding rule, where the share is negative.
        let share = f32x8::new(self.share);
        let level = halves((kuu * kuu + two * kuw * kuw + kww * kww).sqrt());
        let ratio: [f64x4; 2] = std::array::from_fn(|h| {
            let at =
                |x: &[f64; BATCH]| f64x4::new([x[4 * h], x[4 * h + 1], x[4 * h + 2], x[4 * h + 3]]);
            let shape = at(&self.shortest) * at(&self.mean) * (level[h] * level[h] * level[h]);
            at(&self.rounding) / shape.max(f64x4::splat(f64::MIN_POSITIVE))
        });
        let rounding_share = f32x8::splat(-1.0)
            + two * share_between(joined(ratio), TWICE_ROUNDING_NONE, TWICE_ROUNDING_FULL);
        let share = share.cmp_lt(zero).blend(share.max(rounding_share), share);
        // The second average: read in the plane (`Transport::read`), or as gathered.
        let (a, c, weight) = transposed(&self.sum);
        let inverse = f32x8::ONE / weight;
        let [suu, suw, sww] = tangent(&corrected(&a, &c, n), u, w);
        let unweighted = weight.cmp_le(zero);
        let read = |x: f32x8| unweighted.blend(zero, x * inverse);
        let gathered = self.read.map(|r| r.unwrap_or_default());
        // All-ones lanes: a mask.
        let was_read = f32x8::new(self.read.map(|r| {
            if r.is_some() {
                f32::from_bits(u32::MAX)
            } else {
                0.0
            }
        }));
        let second =
            |i: usize, own: f32x8| was_read.blend(f32x8::new(gathered.map(|g| g[i])), read(own));
        let (suu, suw, sww) = (second(0, suu), second(1, suw), second(2, sww));
        let takes = share.cmp_ne(zero);
        let blend = |k: f32x8, s: f32x8| takes.blend(k + share * (s - k), k);
        LastPass {
            u,
            w,
            n,
            k: [blend(kuu, suu), blend(kuw, suw), blend(kww, sww)],
            flat,
        }
    }
}

impl LastPass {
    /// Lane by lane, the principal curvatures in normalised units as `principal` gives them
    /// (no directions), `(0, 0)` where flat.
    #[inline(always)]
    pub(super) fn principal_values(&self) -> [(f64, f64); BATCH] {
        let [a, b, c] = self.k.map(halves);
        let flat = self.flat.to_array();
        let mut values = [(0.0, 0.0); BATCH];
        for h in 0..2 {
            let half = f64x4::splat(0.5);
            let half_diff = half * (a[h] - c[h]);
            let radius = (half_diff * half_diff + b[h] * b[h]).sqrt();
            let mid = half * (a[h] + c[h]);
            let (k1, k2) = ((mid + radius).to_array(), (mid - radius).to_array());
            for i in 0..4 {
                let l = 4 * h + i;
                if flat[l].to_bits() == 0 {
                    values[l] = (k1[i], k2[i]);
                }
            }
        }
        values
    }

    /// Lane `l`'s principal curvatures and directions (`principal`), zero where flat.
    #[inline(always)]
    pub(super) fn principal(&self, l: usize) -> (f64, f64, DVec3, DVec3) {
        if self.flat.to_array()[l].to_bits() != 0 {
            return (0.0, 0.0, DVec3::ZERO, DVec3::ZERO);
        }
        let lane = |v: V3| {
            DVec3::new(
                f64::from(v.x.to_array()[l]),
                f64::from(v.y.to_array()[l]),
                f64::from(v.z.to_array()[l]),
            )
        };
        let k = self.k.map(|k| f64::from(k.to_array()[l]));
        super::principal(k, lane(self.u), lane(self.w), lane(self.n))
    }
}
