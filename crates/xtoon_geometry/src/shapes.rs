//! Analytic test surfaces with exact curvature, in several tessellations.
//!
//! Used by the accuracy tests, the benchmarks and the examples (which must run without
//! downloading meshes). Each [`TestSurface`] carries the exact principal, mean and Gaussian
//! curvature of the smooth surface at every vertex, so estimators can be scored directly.

use std::f64::consts::{PI, TAU};

use glam::{DVec3, Vec3};

/// A triangle mesh sampled from a smooth surface, with its exact curvature per vertex.
#[derive(Debug, Clone, Default)]
pub struct TestSurface {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangle list.
    pub indices: Vec<u32>,
    /// Exact outward unit normals.
    pub normals: Vec<Vec3>,
    /// Exact maximum principal curvature.
    pub k1: Vec<f32>,
    /// Exact minimum principal curvature.
    pub k2: Vec<f32>,
    /// Exact mean curvature (k1 + k2) / 2.
    pub mean: Vec<f32>,
    /// Exact Gaussian curvature k1 · k2.
    pub gauss: Vec<f32>,
    /// Whether the vertex lies on an open boundary (cylinder ends).
    pub boundary: Vec<bool>,
}

/// The smooth surfaces on offer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Surface {
    /// Sphere of the given radius.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// Open cylinder along z.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length along z.
        length: f64,
    },
    /// Torus around z.
    Torus {
        /// Distance from the centre to the tube's centre line.
        major: f64,
        /// Tube radius.
        minor: f64,
    },
    /// Axis-aligned ellipsoid with semi-axes a, b, c.
    Ellipsoid {
        /// Semi-axis along x.
        a: f64,
        /// Semi-axis along y.
        b: f64,
        /// Semi-axis along z.
        c: f64,
    },
}

impl Surface {
    /// The surfaces the accuracy tests and examples score estimators on: a unit sphere, an
    /// open cylinder (radius 1, length 3), a torus (1, 0.4) and an ellipsoid (1, 0.7, 0.5).
    pub const REFERENCE: [Surface; 4] = [
        Surface::Sphere { radius: 1.0 },
        Surface::Cylinder {
            radius: 1.0,
            length: 3.0,
        },
        Surface::Torus {
            major: 1.0,
            minor: 0.4,
        },
        Surface::Ellipsoid {
            a: 1.0,
            b: 0.7,
            c: 0.5,
        },
    ];

    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Surface::Sphere { .. } => "sphere",
            Surface::Cylinder { .. } => "cylinder",
            Surface::Torus { .. } => "torus",
            Surface::Ellipsoid { .. } => "ellipsoid",
        }
    }

    /// Point, outward normal, k1, k2 at parameters `s ∈ [0, 1)` (around) and `t ∈ [0, 1]`.
    fn eval(&self, s: f64, t: f64) -> (DVec3, DVec3, f64, f64) {
        let phi = TAU * s;
        let (sp, cp) = phi.sin_cos();
        match *self {
            Surface::Sphere { radius } => {
                let theta = PI * t;
                let (st, ct) = theta.sin_cos();
                let n = DVec3::new(st * cp, st * sp, ct);
                (n * radius, n, 1.0 / radius, 1.0 / radius)
            }
            Surface::Cylinder { radius, length } => {
                let n = DVec3::new(cp, sp, 0.0);
                let p = n * radius + DVec3::Z * (length * (t - 0.5));
                (p, n, 1.0 / radius, 0.0)
            }
            Surface::Torus { major, minor } => {
                let v = TAU * t;
                let (sv, cv) = v.sin_cos();
                let n = DVec3::new(cv * cp, cv * sp, sv);
                let p = DVec3::new(
                    (major + minor * cv) * cp,
                    (major + minor * cv) * sp,
                    minor * sv,
                );
                let k_tube = 1.0 / minor;
                let k_ring = cv / (major + minor * cv);
                (p, n, k_tube.max(k_ring), k_tube.min(k_ring))
            }
            Surface::Ellipsoid { a, b, c } => {
                let theta = PI * t;
                let (st, ct) = theta.sin_cos();
                let p = DVec3::new(a * st * cp, b * st * sp, c * ct);
                let (n, k1, k2) = ellipsoid_curvature([a, b, c], p);
                (p, n, k1, k2)
            }
        }
    }

    /// Point, outward normal, k1, k2 where the ray from the centre along unit `d` meets a
    /// sphere or ellipsoid.
    fn eval_direction(&self, d: DVec3) -> (DVec3, DVec3, f64, f64) {
        // Polar parameters of the direction, reused by `eval`'s closed forms.
        let t = d.z.clamp(-1.0, 1.0).acos() / PI;
        let s = d.y.atan2(d.x) / TAU;
        match *self {
            Surface::Ellipsoid { a, b, c } => {
                let p = DVec3::new(a * d.x, b * d.y, c * d.z);
                let (n, k1, k2) = ellipsoid_curvature([a, b, c], p);
                (p, n, k1, k2)
            }
            _ => self.eval(s, t),
        }
    }

    fn closed_in_t(&self) -> bool {
        matches!(self, Surface::Torus { .. })
    }

    fn has_poles(&self) -> bool {
        matches!(self, Surface::Sphere { .. } | Surface::Ellipsoid { .. })
    }
}

/// Outward unit normal, k1 and k2 of the ellipsoid with semi-axes `[a, b, c]` at its point
/// `p`: from the gradient g of x²/a² + y²/b² + z²/c², K = 1 / (a²b²c² |g|⁴) and
/// H = (a² + b² + c² − |p|²) / (2 a²b²c² |g|³).
fn ellipsoid_curvature([a, b, c]: [f64; 3], p: DVec3) -> (DVec3, f64, f64) {
    let g = DVec3::new(p.x / (a * a), p.y / (b * b), p.z / (c * c));
    let q = g.length_squared();
    let abc2 = (a * b * c).powi(2);
    let gauss = 1.0 / (abc2 * q * q);
    let mean = (a * a + b * b + c * c - p.length_squared()) / (2.0 * abc2 * q.powf(1.5));
    let disc = (mean * mean - gauss).max(0.0).sqrt();
    (g.normalize(), mean + disc, mean - disc)
}

/// How the parameter grid is sampled and split into triangles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tessellation {
    /// Uniform grid, alternating quad diagonals.
    Regular,
    /// Each vertex's parameters moved by up to ± `amount`/2 of a grid step. Up to 0.5 no
    /// triangle can fold over.
    Jittered {
        /// Fraction of a grid step.
        amount: f64,
    },
    /// Uniform grid, each quad split along a random diagonal.
    RandomDiagonals,
    /// Rows spaced unevenly: the spacing varies smoothly by a factor of 4.
    NonUniformRows,
    /// Long thin triangles: 6× the columns of the same rows, so triangles are about 6:1
    /// (at the poles of spheres and ellipsoids, much thinner).
    Slivers,
}

impl Tessellation {
    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Tessellation::Regular => "regular",
            Tessellation::Jittered { .. } => "jittered",
            Tessellation::RandomDiagonals => "random-diagonals",
            Tessellation::NonUniformRows => "non-uniform-rows",
            Tessellation::Slivers => "slivers",
        }
    }
}

/// SplitMix64: a tiny deterministic generator, so tests need no `rand` dependency.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next raw value.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

/// Samples `surface` on a grid of `columns` around and `rows` along, tessellated as asked.
///
/// Cylinders and tori use their (u, v) parameter grid. Spheres and ellipsoids use a cube
/// grid projected onto the surface (`columns / 4` cells per cube edge, `rows` unused), so no
/// vertex has the extreme valence of a UV sphere's poles.
pub fn tessellate(
    surface: Surface,
    columns: usize,
    rows: usize,
    tessellation: Tessellation,
    seed: u64,
) -> TestSurface {
    if surface.has_poles() {
        return cube_tessellate(surface, (columns / 4).max(2), tessellation, seed);
    }
    let grid = match tessellation {
        Tessellation::Slivers => (columns * 6, rows.max(2)),
        _ => (columns.max(3), rows.max(2)),
    };
    grid_tessellate(surface, grid, tessellation, seed)
}

/// Warps `0..=n` grid lines over [−1, 1] for the tessellation kind.
fn grid_lines(n: usize, tessellation: Tessellation) -> Vec<f64> {
    (0..=n)
        .map(|i| {
            let u = i as f64 / n as f64;
            let u = match tessellation {
                Tessellation::NonUniformRows => u + 0.6 * (TAU * u).sin() / TAU,
                _ => u,
            };
            2.0 * u - 1.0
        })
        .collect()
}

fn cube_tessellate(
    surface: Surface,
    n: usize,
    tessellation: Tessellation,
    seed: u64,
) -> TestSurface {
    use std::collections::HashMap;
    // One set of grid lines per global axis keeps vertices on shared cube edges identical.
    let counts = match tessellation {
        Tessellation::Slivers => [6 * n, n, n],
        _ => [n, n, n],
    };
    let lines: Vec<Vec<f64>> = counts
        .iter()
        .map(|&c| grid_lines(c, tessellation))
        .collect();
    let jitter = match tessellation {
        Tessellation::Jittered { amount } => amount,
        _ => 0.0,
    };
    let mut out = TestSurface::default();
    let mut ids: HashMap<[usize; 3], u32> = HashMap::new();
    let mut vertex = |out: &mut TestSurface, key: [usize; 3]| -> u32 {
        *ids.entry(key).or_insert_with(|| {
            // Jitter from a hash of the lattice point, so it is the same from every face.
            let mut rng = SplitMix64::new(
                seed ^ (key[0] as u64).wrapping_mul(0x9E37_79B9)
                    ^ (key[1] as u64).wrapping_mul(0x85EB_CA6B_0000)
                    ^ (key[2] as u64).wrapping_mul(0xC2B2_AE35_0000_0000),
            );
            let mut q = [0.0; 3];
            for a in 0..3 {
                let i = key[a];
                q[a] = lines[a][i];
                if jitter > 0.0 && i > 0 && i < counts[a] {
                    let step = lines[a][i + 1] - lines[a][i - 1];
                    q[a] += 0.5 * jitter * (rng.uniform() - 0.5) * step;
                }
            }
            // Equal-angle map from the cube to the sphere.
            let d = DVec3::new(
                (q[0] * PI / 4.0).tan(),
                (q[1] * PI / 4.0).tan(),
                (q[2] * PI / 4.0).tan(),
            )
            .normalize();
            out.push_sample(surface.eval_direction(d), false);
            (out.positions.len() - 1) as u32
        })
    };
    let mut rng = SplitMix64::new(seed.wrapping_add(1));
    for fixed in 0..3 {
        let (a, b) = ((fixed + 1) % 3, (fixed + 2) % 3);
        for side in [0, counts[fixed]] {
            for i in 0..counts[a] {
                for j in 0..counts[b] {
                    let key = |di: usize, dj: usize| {
                        let mut k = [0; 3];
                        k[fixed] = side;
                        k[a] = i + di;
                        k[b] = j + dj;
                        k
                    };
                    let c = [
                        vertex(&mut out, key(0, 0)),
                        vertex(&mut out, key(1, 0)),
                        vertex(&mut out, key(1, 1)),
                        vertex(&mut out, key(0, 1)),
                    ];
                    let flip = match tessellation {
                        Tessellation::RandomDiagonals => rng.next_u64() & 1 == 1,
                        _ => (i + j) % 2 == 1,
                    };
                    let tris = if flip {
                        [[c[0], c[1], c[2]], [c[0], c[2], c[3]]]
                    } else {
                        [[c[0], c[1], c[3]], [c[1], c[2], c[3]]]
                    };
                    // Axis a then b turns about +axis `fixed`: outward on the far side.
                    for t in tris {
                        if side == 0 {
                            out.indices.extend_from_slice(&[t[0], t[2], t[1]]);
                        } else {
                            out.indices.extend_from_slice(&t);
                        }
                    }
                }
            }
        }
    }
    out
}

/// A cylinder or torus on its `columns × rows` parameter grid.
fn grid_tessellate(
    surface: Surface,
    (columns, rows): (usize, usize),
    tessellation: Tessellation,
    seed: u64,
) -> TestSurface {
    let mut rng = SplitMix64::new(seed);
    let closed_t = surface.closed_in_t();
    // A closed surface's last grid row is its first.
    let ring_rows = if closed_t { rows } else { rows + 1 };
    let row_param = |j: usize| {
        let u = j as f64 / rows as f64;
        match tessellation {
            // Spacing dt/du = 1 + 0.6 cos(2πu) varies from 0.4 to 1.6.
            Tessellation::NonUniformRows => u + 0.6 * (TAU * u).sin() / TAU,
            _ => u,
        }
    };
    let mut out = TestSurface::default();
    for j in 0..ring_rows {
        // The open ends' rows stay on the boundary, unjittered along t.
        let boundary = !closed_t && (j == 0 || j == rows);
        for i in 0..columns {
            let (mut s, mut t) = (i as f64 / columns as f64, row_param(j));
            if let Tessellation::Jittered { amount } = tessellation {
                s += amount * (rng.uniform() - 0.5) / columns as f64;
                if !boundary {
                    t += amount * (rng.uniform() - 0.5) / rows as f64;
                }
            }
            out.push_sample(surface.eval(s, t), boundary);
        }
    }
    let ring = |r: usize, i: usize| (r % ring_rows * columns + i % columns) as u32;
    let quads = if closed_t { ring_rows } else { ring_rows - 1 };
    for r in 0..quads {
        for i in 0..columns {
            let (a, b, c, d) = (
                ring(r, i),
                ring(r, i + 1),
                ring(r + 1, i + 1),
                ring(r + 1, i),
            );
            let flip = match tessellation {
                Tessellation::RandomDiagonals => rng.next_u64() & 1 == 1,
                _ => (r + i) % 2 == 1,
            };
            // Winding gives outward normals for the parametrisations above.
            if flip {
                out.indices.extend_from_slice(&[a, d, b, b, d, c]);
            } else {
                out.indices.extend_from_slice(&[a, d, c, a, c, b]);
            }
        }
    }
    if !winding_is_outward(&out) {
        for t in out.indices.chunks_exact_mut(3) {
            t.swap(1, 2);
        }
    }
    out
}

/// Whether the triangles' geometric normals agree with the exact normals on average.
fn winding_is_outward(s: &TestSurface) -> bool {
    let mut agreement = 0.0f64;
    for t in s.indices.chunks_exact(3) {
        let p: Vec<DVec3> = t
            .iter()
            .map(|&i| s.positions[i as usize].as_dvec3())
            .collect();
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        agreement += n.dot(s.normals[t[0] as usize].as_dvec3());
    }
    agreement >= 0.0
}

/// A regular sphere: [`tessellate`]'s cube grid, `columns / 4` cells per cube edge (`rows`
/// is unused).
pub fn uv_sphere(radius: f64, columns: usize, rows: usize) -> TestSurface {
    tessellate(
        Surface::Sphere { radius },
        columns,
        rows,
        Tessellation::Regular,
        0,
    )
}

/// A jittered open cylinder of 400 × 200 vertices (more than two of the weld's 32,768-vertex
/// chunks) with a hole, every tenth triangle of one band dropped: open boundaries at its rims
/// and around the hole, for topology tests, which add their own defects to the buffers.
pub fn holed_cylinder(seed: u64) -> (Vec<Vec3>, Vec<u32>) {
    let cylinder = tessellate(
        Surface::Cylinder {
            radius: 0.3,
            length: 1.0,
        },
        400,
        200,
        Tessellation::Jittered { amount: 0.3 },
        seed,
    );
    let indices = cylinder
        .indices
        .chunks_exact(3)
        .enumerate()
        .filter(|(t, _)| !(20_000..20_600).contains(t) || t % 10 != 0)
        .flat_map(|(_, f)| f.to_vec())
        .collect();
    (cylinder.positions, indices)
}

/// A regular torus around z; `columns × rows` vertices.
pub fn torus(major: f64, minor: f64, columns: usize, rows: usize) -> TestSurface {
    tessellate(
        Surface::Torus { major, minor },
        columns,
        rows,
        Tessellation::Regular,
        0,
    )
}

impl TestSurface {
    /// Appends a vertex from a surface sample `(point, outward normal, k1, k2)`.
    fn push_sample(&mut self, (p, n, k1, k2): (DVec3, DVec3, f64, f64), boundary: bool) {
        self.positions.push(p.as_vec3());
        self.normals.push(n.as_vec3());
        self.k1.push(k1 as f32);
        self.k2.push(k2 as f32);
        self.mean.push((0.5 * (k1 + k2)) as f32);
        self.gauss.push((k1 * k2) as f32);
        self.boundary.push(boundary);
    }

    /// Mean edge length.
    pub fn mean_edge_length(&self) -> f64 {
        let mut total = 0.0;
        for t in self.indices.chunks_exact(3) {
            for k in 0..3 {
                let a = self.positions[t[k] as usize].as_dvec3();
                let b = self.positions[t[(k + 1) % 3] as usize].as_dvec3();
                total += a.distance(b);
            }
        }
        total / self.indices.len().max(1) as f64
    }

    /// Moves every vertex along its exact normal by a normal deviate of
    /// `sigma × mean edge length`. The exact curvature stays that of the smooth surface.
    pub fn with_normal_noise(mut self, sigma: f64, seed: u64) -> Self {
        let h = self.mean_edge_length();
        let mut rng = SplitMix64::new(seed);
        for (p, n) in self.positions.iter_mut().zip(&self.normals) {
            *p += *n * (sigma * h * rng.normal()) as f32;
        }
        self
    }

    /// The same surface as an unindexed triangle soup (three vertices per triangle), the way
    /// STL files and some glTF exporters store it.
    pub fn to_soup(&self) -> TestSurface {
        let pick = |i: &u32| *i as usize;
        let corners: Vec<usize> = self.indices.iter().map(pick).collect();
        TestSurface {
            positions: corners.iter().map(|&i| self.positions[i]).collect(),
            indices: (0..corners.len() as u32).collect(),
            normals: corners.iter().map(|&i| self.normals[i]).collect(),
            k1: corners.iter().map(|&i| self.k1[i]).collect(),
            k2: corners.iter().map(|&i| self.k2[i]).collect(),
            mean: corners.iter().map(|&i| self.mean[i]).collect(),
            gauss: corners.iter().map(|&i| self.gauss[i]).collect(),
            boundary: corners.iter().map(|&i| self.boundary[i]).collect(),
        }
    }
}

/// A plain triangle mesh built in code, for examples and scenes.
#[derive(Debug, Clone, Default)]
pub struct MeshData {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangle list, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
}

/// A star-shaped closed surface: the unit sphere's directions (a cube grid with `cells` per
/// cube edge, projected) pushed out to `radius(direction)`.
pub fn radial_shape(cells: usize, radius: impl Fn(DVec3) -> f64) -> MeshData {
    let sphere = tessellate(
        Surface::Sphere { radius: 1.0 },
        4 * cells.max(2),
        0,
        Tessellation::Regular,
        0,
    );
    MeshData {
        positions: sphere
            .positions
            .iter()
            .map(|p| {
                let d = p.as_dvec3().normalize();
                (d * radius(d)).as_vec3()
            })
            .collect(),
        indices: sphere.indices,
    }
}

/// A smooth bump `exp(−angle² / width²)` around unit direction `center`.
fn bump(d: DVec3, center: DVec3, width: f64) -> f64 {
    let angle = d.dot(center.normalize()).clamp(-1.0, 1.0).acos();
    (-(angle * angle) / (width * width)).exp()
}

/// A head-like sculpted surface facing +z: an egg-shaped skull with a brow ridge, eye
/// sockets, a nose, cheekbones and a chin — features worth exaggerating.
pub fn sculpted_head(cells: usize) -> MeshData {
    radial_shape(cells, |d| {
        // Egg: taller than wide, narrower at the jaw.
        let base = 1.0 / ((d.x / 0.8).powi(2) + (d.y / 1.05).powi(2) + (d.z / 0.9).powi(2)).sqrt();
        let jaw = -0.12 * bump(d, DVec3::new(0.0, -1.0, 0.4), 0.7);
        let brow = 0.09 * bump(d, DVec3::new(0.0, 0.28, 1.0), 0.35) * (1.0 - d.y.abs()).max(0.0);
        let eyes = -0.11
            * (bump(d, DVec3::new(-0.33, 0.12, 1.0), 0.16)
                + bump(d, DVec3::new(0.33, 0.12, 1.0), 0.16));
        let nose = 0.22 * bump(d, DVec3::new(0.0, -0.12, 1.0), 0.12);
        let cheeks = 0.05
            * (bump(d, DVec3::new(-0.55, -0.2, 0.9), 0.25)
                + bump(d, DVec3::new(0.55, -0.2, 0.9), 0.25));
        let chin = 0.08 * bump(d, DVec3::new(0.0, -0.85, 0.75), 0.2);
        let ears = 0.12
            * (bump(d, DVec3::new(-1.0, 0.0, -0.1), 0.15)
                + bump(d, DVec3::new(1.0, 0.0, -0.1), 0.15));
        base + jaw + brow + eyes + nose + cheeks + chin + ears
    })
}

/// A cow-like blob facing +x: a long body with four legs, a head with a snout and two horns.
pub fn cow_blob(cells: usize) -> MeshData {
    radial_shape(cells, |d| {
        let body = 1.0 / ((d.x / 1.3).powi(2) + (d.y / 0.75).powi(2) + (d.z / 0.7).powi(2)).sqrt();
        let legs: f64 = [(-0.6, -0.45), (-0.6, 0.45), (0.6, -0.45), (0.6, 0.45)]
            .iter()
            .map(|&(x, z)| 0.75 * bump(d, DVec3::new(x, -1.0, z), 0.16))
            .sum();
        let head = 0.55 * bump(d, DVec3::new(1.0, 0.35, 0.0), 0.3);
        let snout = 0.25 * bump(d, DVec3::new(1.0, 0.2, 0.0), 0.12);
        let horns = 0.45
            * (bump(d, DVec3::new(0.75, 0.75, 0.3), 0.07)
                + bump(d, DVec3::new(0.75, 0.75, -0.3), 0.07));
        let tail = 0.2 * bump(d, DVec3::new(-1.0, 0.3, 0.0), 0.08);
        body + legs + head + snout + horns + tail
    })
}

/// A tube of radius `tube` around the (p, q) torus knot, `segments` along the knot and `sides`
/// around the tube (rotation-minimising frames, so the tube does not twist).
pub fn torus_knot(p: u32, q: u32, tube: f64, segments: usize, sides: usize) -> MeshData {
    let (p, q) = (p as f64, q as f64);
    let curve = |t: f64| {
        let r = 2.0 + (q * t).cos();
        DVec3::new(r * (p * t).cos(), r * (p * t).sin(), -(q * t).sin()) * 0.5
    };
    let segments = segments.max(3);
    let sides = sides.max(3);
    let points: Vec<DVec3> = (0..segments)
        .map(|i| curve(TAU * i as f64 / segments as f64))
        .collect();
    let tangent =
        |i: usize| (points[(i + 1) % segments] - points[(i + segments - 1) % segments]).normalize();
    // Rotation-minimising frame by double reflection, then spread the closing twist evenly.
    let mut normals = Vec::with_capacity(segments + 1);
    let t0 = tangent(0);
    normals.push(t0.any_orthonormal_vector());
    for i in 0..segments {
        let (x0, x1) = (points[i], points[(i + 1) % segments]);
        let (ti, tn) = (tangent(i), tangent((i + 1) % segments));
        let v1 = x1 - x0;
        let c1 = v1.length_squared();
        let r = normals[i] - v1 * (2.0 / c1) * v1.dot(normals[i]);
        let t_l = ti - v1 * (2.0 / c1) * v1.dot(ti);
        let v2 = tn - t_l;
        let c2 = v2.length_squared();
        normals.push((r - v2 * (2.0 / c2.max(1e-30)) * v2.dot(r)).normalize());
    }
    let closing = {
        let (n_end, n0) = (normals[segments], normals[0]);
        let b0 = t0.cross(n0);
        n_end.dot(b0).atan2(n_end.dot(n0))
    };
    let mut mesh = MeshData::default();
    for i in 0..segments {
        let t = tangent(i);
        let twist = -closing * i as f64 / segments as f64;
        let (n, b) = (normals[i], t.cross(normals[i]));
        let (s, c) = twist.sin_cos();
        let (n, b) = (n * c + b * s, b * c - n * s);
        for j in 0..sides {
            let a = TAU * j as f64 / sides as f64;
            mesh.positions
                .push((points[i] + (n * a.cos() + b * a.sin()) * tube).as_vec3());
        }
    }
    for i in 0..segments {
        for j in 0..sides {
            let at = |i: usize, j: usize| ((i % segments) * sides + j % sides) as u32;
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            mesh.indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    // Orient outward: the first vertex's offset from its curve point is its outward normal.
    let (a, b, c) = (mesh.indices[0], mesh.indices[1], mesh.indices[2]);
    let pa = mesh.positions[a as usize].as_dvec3();
    let n = (mesh.positions[b as usize].as_dvec3() - pa)
        .cross(mesh.positions[c as usize].as_dvec3() - pa);
    if n.dot(pa - points[0]) < 0.0 {
        for t in mesh.indices.chunks_exact_mut(3) {
            t.swap(1, 2);
        }
    }
    mesh
}
