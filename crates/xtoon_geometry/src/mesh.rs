//! Validated, welded, scale-normalised triangle surface with its adjacency, vertex normals
//! and mixed Voronoi areas.

use std::sync::OnceLock;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// Why a mesh cannot be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// The index buffer length is not a multiple of three.
    #[error("index count {len} is not a multiple of 3 (not a triangle list)")]
    NotTriangles {
        /// Length of the index buffer.
        len: usize,
    },
    /// The mesh has no triangles at all.
    #[error("the mesh has no triangles")]
    NoTriangles,
    /// A vertex position has a NaN or infinite coordinate.
    #[error("vertex {vertex} has a non-finite position {position:?}")]
    NonFinitePosition {
        /// Index of the offending vertex.
        vertex: usize,
        /// Its position.
        position: [f32; 3],
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {index}, but there are only {vertex_count} vertices"
    )]
    IndexOutOfRange {
        /// Index of the triangle.
        triangle: usize,
        /// The out-of-range vertex index.
        index: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// Every triangle is degenerate (zero area or a repeated vertex after welding).
    #[error("all {triangles} triangles are degenerate (zero area or repeated vertices)")]
    AllTrianglesDegenerate {
        /// Number of triangles in the input.
        triangles: usize,
    },
}

/// How coincident positions are merged into one surface vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeldOptions {
    /// Positions closer than this fraction of the bounding-box diagonal are merged.
    /// `0.0` merges only bit-identical positions.
    pub relative_tolerance: f64,
}

impl Default for WeldOptions {
    fn default() -> Self {
        // Far below any real edge length, far above float noise in exported seams.
        Self {
            relative_tolerance: 1e-6,
        }
    }
}

/// A triangle surface ready for differential-geometry estimators.
///
/// Built from raw positions and a triangle list by [`SurfaceMesh::new`]:
/// - input is validated (finite positions, indices in range, at least one triangle);
/// - positions within [`WeldOptions::relative_tolerance`] of the bounding-box diagonal are
///   welded, so UV seams, hard-edge splits and triangle soups become one connected surface;
/// - triangles with a repeated vertex (after welding) or zero area are dropped;
/// - coordinates are normalised: `(p - center) / scale` with `scale` the bounding-box diagonal,
///   so tolerances behave alike on a 1e-12 and a 1e20 model.
///
/// Unreferenced (isolated) vertices are kept; they get a zero normal, zero area and zero
/// curvature. All per-vertex data is indexed by *surface vertex*; use
/// [`SurfaceMesh::scatter`] to get per-original-vertex values.
#[derive(Debug, Clone)]
pub struct SurfaceMesh {
    pub(crate) positions: Vec<DVec3>,
    pub(crate) faces: Vec<[u32; 3]>,
    pub(crate) original_to_surface: Vec<u32>,
    pub(crate) center: DVec3,
    pub(crate) scale: f64,
    pub(crate) input_triangles: usize,
    /// CSR: faces incident to each vertex.
    pub(crate) vertex_face_offsets: Vec<u32>,
    pub(crate) vertex_faces: Vec<u32>,
    /// Which corner (0, 1, 2) of `vertex_faces[i]` its vertex is, aligned with `vertex_faces`,
    /// so per-vertex loops need not search the face for it.
    pub(crate) vertex_corners: Vec<u8>,
    /// CSR: distinct edge-neighbours of each vertex.
    pub(crate) neighbor_offsets: Vec<u32>,
    pub(crate) neighbors: Vec<u32>,
    pub(crate) boundary: Vec<bool>,
    /// Normals and areas, computed on first use so that building the topology (the "weld"
    /// phase) and estimating curvature are timed and paid for separately.
    pub(crate) metric: OnceLock<Metric>,
}

/// Per-vertex and per-corner metric data of a [`SurfaceMesh`].
#[derive(Debug, Clone)]
pub(crate) struct Metric {
    /// Unit vertex normals in f32: ample for every estimator, and half the memory traffic.
    pub(crate) normals: Vec<Vec3>,
    /// Mixed Voronoi area of each vertex (Meyer et al. 2003): the sum of its corners'
    /// [`mixed_corner_areas`]. Per-corner areas are not stored: estimators that weight by
    /// them recompute them with their face (cheaper than writing and re-reading 12 B/face).
    pub(crate) point_areas: Vec<f64>,
}

/// Below this many items, rayon's scheduling costs more than it saves.
pub(crate) const PARALLEL_MIN: usize = 4096;

impl SurfaceMesh {
    /// Validates, welds with default [`WeldOptions`] and prepares `positions`/`indices`
    /// (a triangle list).
    pub fn new(positions: &[Vec3], indices: &[u32]) -> Result<Self, GeometryError> {
        Self::with_options(positions, indices, WeldOptions::default())
    }

    /// Like [`SurfaceMesh::new`] with explicit weld options.
    pub fn with_options(
        positions: &[Vec3],
        indices: &[u32],
        weld: WeldOptions,
    ) -> Result<Self, GeometryError> {
        if !indices.len().is_multiple_of(3) {
            return Err(GeometryError::NotTriangles { len: indices.len() });
        }
        if indices.is_empty() {
            return Err(GeometryError::NoTriangles);
        }
        if let Some((vertex, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(GeometryError::NonFinitePosition {
                vertex,
                position: p.to_array(),
            });
        }
        if let Some(at) = indices.iter().position(|&i| i as usize >= positions.len()) {
            return Err(GeometryError::IndexOutOfRange {
                triangle: at / 3,
                index: indices[at],
                vertex_count: positions.len(),
            });
        }

        let (min, max) = positions.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(p.as_dvec3()), hi.max(p.as_dvec3())),
        );
        let center = (min + max) * 0.5;
        let diagonal = (max - min).length();
        let scale = if diagonal > 0.0 && diagonal.is_finite() {
            diagonal
        } else {
            1.0
        };
        let normalized: Vec<DVec3> = positions
            .iter()
            .map(|p| (p.as_dvec3() - center) / scale)
            .collect();

        let (surface_positions, original_to_surface) =
            weld_positions(&normalized, weld.relative_tolerance);
        let faces = non_degenerate_faces(&surface_positions, &original_to_surface, indices);
        if faces.is_empty() {
            return Err(GeometryError::AllTrianglesDegenerate {
                triangles: indices.len() / 3,
            });
        }
        Ok(Self::from_parts(
            surface_positions,
            faces,
            original_to_surface,
            center,
            scale,
            indices.len() / 3,
        ))
    }

    fn from_parts(
        positions: Vec<DVec3>,
        faces: Vec<[u32; 3]>,
        original_to_surface: Vec<u32>,
        center: DVec3,
        scale: f64,
        input_triangles: usize,
    ) -> Self {
        let n = positions.len();
        let (vertex_face_offsets, vertex_faces, vertex_corners) = vertex_face_csr(n, &faces);
        let (neighbor_offsets, neighbors, boundary) =
            neighbor_csr(n, &faces, &vertex_face_offsets, &vertex_faces);
        Self {
            positions,
            faces,
            original_to_surface,
            center,
            scale,
            input_triangles,
            vertex_face_offsets,
            vertex_faces,
            vertex_corners,
            neighbor_offsets,
            neighbors,
            boundary,
            metric: OnceLock::new(),
        }
    }

    /// A copy without the cached normals and areas, so that timing a method includes them.
    #[doc(hidden)]
    pub fn clone_topology(&self) -> Self {
        let mut copy = self.clone();
        copy.metric = OnceLock::new();
        copy
    }

    /// Normals and point areas, computed once.
    ///
    /// Face-major within vertex chunks ([`faces_touching`](Self::faces_touching)): each
    /// face's cross product, edge lengths and corner areas are computed once per chunk
    /// instead of once per corner.
    pub(crate) fn metric(&self) -> &Metric {
        self.metric.get_or_init(|| {
            let n = self.vertex_count();
            let mut metric = Metric {
                normals: vec![Vec3::ZERO; n],
                point_areas: vec![0.0; n],
            };
            let chunk_len = vertex_chunk_len(n);
            metric
                .normals
                .par_chunks_mut(chunk_len)
                .zip(metric.point_areas.par_chunks_mut(chunk_len))
                .enumerate()
                .for_each(|(chunk, (normals, areas))| {
                    let start = chunk * chunk_len;
                    let owned = start as u32..(start + normals.len()) as u32;
                    // Written before the adds read them, so that fresh pages are not first
                    // mapped to the shared zero page and then copied on write.
                    normals.fill(Vec3::ZERO);
                    areas.fill(0.0);
                    for face in self.faces_touching(owned.clone()) {
                        // (Indexing, not `array::map`, which is not always inlined.)
                        let p = [
                            self.positions[face[0] as usize],
                            self.positions[face[1] as usize],
                            self.positions[face[2] as usize],
                        ];
                        // Edge i is opposite corner i.
                        let (e0, e1) = (p[2] - p[1], p[0] - p[2]);
                        let cross = e0.cross(e1);
                        let l2 = [
                            e0.length_squared(),
                            e1.length_squared(),
                            (e0 + e1).length_squared(),
                        ];
                        let corner_areas = mixed_corner_areas(l2, 0.5 * cross.length());
                        // Max (1999) weights, exact for vertices on a sphere: the cross
                        // product over the squared lengths of the corner's two edges, which
                        // are the edges not opposite it.
                        let inverse = 1.0 / (l2[0] * l2[1] * l2[2]);
                        for (c, &v) in face.iter().enumerate() {
                            if owned.contains(&v) {
                                let i = (v - owned.start) as usize;
                                normals[i] += (cross * (l2[c] * inverse)).as_vec3();
                                areas[i] += corner_areas[c];
                            }
                        }
                    }
                    for normal in normals.iter_mut() {
                        *normal = normal.try_normalize().unwrap_or(Vec3::ZERO);
                    }
                });
            metric
        })
    }

    /// Every face with a corner in the vertex range `owned`, each once: visited from its
    /// lowest corner in the range, in vertex order. Per-vertex sums over faces are then
    /// accumulated face-major within a chunk of vertices, so each face's work is done once
    /// per chunk it touches rather than once per corner, and chunks own disjoint outputs.
    pub(crate) fn faces_touching(
        &self,
        owned: std::ops::Range<u32>,
    ) -> impl Iterator<Item = &[u32; 3]> + '_ {
        owned.clone().flat_map(move |v| {
            let owned = owned.clone();
            self.vertex_faces(v as usize)
                .iter()
                .map(|&f| &self.faces[f as usize])
                .filter(move |face| !face.iter().any(|&x| x < v && owned.contains(&x)))
        })
    }

    /// Number of vertices in the input.
    pub fn original_vertex_count(&self) -> usize {
        self.original_to_surface.len()
    }

    /// Number of welded surface vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of non-degenerate triangles kept.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// Number of input triangles dropped as degenerate.
    pub fn dropped_face_count(&self) -> usize {
        self.input_triangles - self.faces.len()
    }

    /// Surface vertex of each original vertex (length: original vertex count).
    pub fn original_to_surface(&self) -> &[u32] {
        &self.original_to_surface
    }

    /// Kept triangles, as surface-vertex indices.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Surface-vertex positions in normalised coordinates `(p - center) / scale`.
    pub fn normalized_positions(&self) -> &[DVec3] {
        &self.positions
    }

    /// The bounding-box centre of the input, subtracted before scaling.
    pub fn center(&self) -> DVec3 {
        self.center
    }

    /// The bounding-box diagonal of the input, by which coordinates were divided.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Unit vertex normals (Max 1999 weighting), zero for isolated vertices.
    /// Length: surface vertex count.
    pub fn normals(&self) -> &[Vec3] {
        &self.metric().normals
    }

    /// Mixed Voronoi area of each surface vertex (Meyer et al. 2003), in normalised units
    /// (multiply by `scale²` for input units). Length: surface vertex count.
    pub fn point_areas(&self) -> &[f64] {
        &self.metric().point_areas
    }

    /// Whether each surface vertex lies on an open boundary or a non-manifold edge.
    pub fn boundary_vertices(&self) -> &[bool] {
        &self.boundary
    }

    /// Distinct edge-neighbours of surface vertex `v` (its 1-ring).
    pub fn neighbors(&self, v: usize) -> &[u32] {
        &self.neighbors[self.neighbor_offsets[v] as usize..self.neighbor_offsets[v + 1] as usize]
    }

    /// Triangles incident to surface vertex `v`.
    pub fn vertex_faces(&self, v: usize) -> &[u32] {
        &self.vertex_faces
            [self.vertex_face_offsets[v] as usize..self.vertex_face_offsets[v + 1] as usize]
    }

    /// Maps per-surface-vertex values to every original vertex (length: original vertex count).
    pub fn scatter<T: Copy>(&self, per_surface_vertex: &[T]) -> Vec<T> {
        self.original_to_surface
            .iter()
            .map(|&s| per_surface_vertex[s as usize])
            .collect()
    }

    /// Faces incident to surface vertex `v`, each with the corner (0, 1, 2) that `v` is.
    #[inline]
    pub(crate) fn vertex_face_corners(&self, v: usize) -> impl Iterator<Item = (usize, usize)> {
        let span = self.vertex_face_offsets[v] as usize..self.vertex_face_offsets[v + 1] as usize;
        self.vertex_faces[span.clone()]
            .iter()
            .zip(&self.vertex_corners[span])
            .map(|(&f, &c)| (f as usize, c as usize))
    }

    /// Where the 1-ring of `v` lies in the flat neighbour array, for per-edge data stored
    /// alongside it.
    #[inline]
    pub(crate) fn neighbor_span(&self, v: usize) -> std::ops::Range<usize> {
        self.neighbor_offsets[v] as usize..self.neighbor_offsets[v + 1] as usize
    }
}

/// Vertex chunk length for face-major accumulation ([`SurfaceMesh::faces_touching`]): a
/// few chunks per thread for balance, none so small that the faces two chunks share (and
/// both process) add up, and one chunk on one thread, where no face is done twice whatever
/// the vertex order.
pub(crate) fn vertex_chunk_len(vertex_count: usize) -> usize {
    match rayon::current_num_threads() {
        1 => vertex_count.max(1),
        threads => vertex_count.div_ceil(4 * threads).max(4 * PARALLEL_MIN),
    }
}

/// Maps `0..n` through `f`, in parallel when it pays.
pub(crate) fn par_map<T: Send, F: Fn(usize) -> T + Sync + Send>(n: usize, f: F) -> Vec<T> {
    if n >= PARALLEL_MIN {
        (0..n).into_par_iter().map(f).collect()
    } else {
        (0..n).map(f).collect()
    }
}

/// Merges coincident positions. Each position is snapped to a grid of cell size
/// `tolerance` (normalised units) and positions in the same cell merge; with a zero
/// tolerance only bit-identical positions merge. Snapping costs one sort instead of a
/// neighbourhood search; its caveat is that two points closer than `tolerance` but on either
/// side of a cell boundary stay apart (harmless: real seams and soups repeat positions
/// exactly or to within float noise, far below a cell).
///
/// Returns the surface positions and each input vertex's surface vertex. The first vertex of
/// a cluster (in input order) represents it, so the result depends only on the positions.
fn weld_positions(positions: &[DVec3], tolerance: f64) -> (Vec<DVec3>, Vec<u32>) {
    let key = |p: &DVec3| -> [i64; 3] {
        if tolerance > 0.0 {
            let q = (*p / tolerance).round();
            [q.x as i64, q.y as i64, q.z as i64]
        } else {
            // +0.0 and -0.0 are the same position.
            let bits = |x: f64| if x == 0.0 { 0 } else { x.to_bits() as i64 };
            [bits(p.x), bits(p.y), bits(p.z)]
        }
    };
    let mut order: Vec<([i64; 3], u32)> = if positions.len() >= PARALLEL_MIN {
        positions
            .par_iter()
            .enumerate()
            .map(|(i, p)| (key(p), i as u32))
            .collect()
    } else {
        positions
            .iter()
            .enumerate()
            .map(|(i, p)| (key(p), i as u32))
            .collect()
    };
    if order.len() >= PARALLEL_MIN {
        order.par_sort_unstable();
    } else {
        order.sort_unstable();
    }
    // Representative (smallest index) of each vertex's cell.
    let mut representative = vec![0u32; positions.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && order[end].0 == order[start].0 {
            end += 1;
        }
        let rep = order[start].1;
        for &(_, i) in &order[start..end] {
            representative[i as usize] = rep;
        }
        start = end;
    }
    let mut surface = Vec::new();
    let mut map = vec![0u32; positions.len()];
    for i in 0..positions.len() {
        let rep = representative[i] as usize;
        map[i] = if rep == i {
            surface.push(positions[i]);
            (surface.len() - 1) as u32
        } else {
            map[rep]
        };
    }
    (surface, map)
}

/// Remaps triangles to surface vertices and drops those with a repeated vertex or a
/// vanishing area relative to their longest edge (so slivers stay, true needles go).
fn non_degenerate_faces(positions: &[DVec3], map: &[u32], indices: &[u32]) -> Vec<[u32; 3]> {
    indices
        .chunks_exact(3)
        .filter_map(|t| {
            let f = [map[t[0] as usize], map[t[1] as usize], map[t[2] as usize]];
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return None;
            }
            let (a, b, c) = (
                positions[f[0] as usize],
                positions[f[1] as usize],
                positions[f[2] as usize],
            );
            let longest = (b - a)
                .length_squared()
                .max((c - b).length_squared())
                .max((a - c).length_squared());
            let twice_area = (b - a).cross(c - a).length();
            (twice_area > 1e-12 * longest && twice_area > 0.0).then_some(f)
        })
        .collect()
}

fn vertex_face_csr(n: usize, faces: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>, Vec<u8>) {
    let mut offsets = vec![0u32; n + 1];
    for f in faces {
        for &v in f {
            offsets[v as usize + 1] += 1;
        }
    }
    for i in 0..n {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut incident = vec![0u32; offsets[n] as usize];
    let mut corners = vec![0u8; offsets[n] as usize];
    for (fi, f) in faces.iter().enumerate() {
        for (c, &v) in f.iter().enumerate() {
            let slot = fill[v as usize] as usize;
            incident[slot] = fi as u32;
            corners[slot] = c as u8;
            fill[v as usize] += 1;
        }
    }
    (offsets, incident, corners)
}

/// Distinct 1-ring neighbours per vertex, and whether the vertex touches an edge that does
/// not have exactly two faces (open boundary or non-manifold).
fn neighbor_csr(
    n: usize,
    faces: &[[u32; 3]],
    vf_offsets: &[u32],
    vf: &[u32],
) -> (Vec<u32>, Vec<u32>, Vec<bool>) {
    let ring_of = |v: usize| {
        let incident = &vf[vf_offsets[v] as usize..vf_offsets[v + 1] as usize];
        let mut ring: Vec<u32> = Vec::with_capacity(2 * incident.len());
        for &f in incident {
            for &w in &faces[f as usize] {
                if w as usize != v {
                    ring.push(w);
                }
            }
        }
        ring.sort_unstable();
        // Each neighbour across a manifold interior edge appears exactly twice.
        let mut boundary = false;
        let mut distinct = 0;
        let mut i = 0;
        while i < ring.len() {
            let w = ring[i];
            let mut count = 0;
            while i < ring.len() && ring[i] == w {
                count += 1;
                i += 1;
            }
            boundary |= count != 2;
            ring[distinct] = w;
            distinct += 1;
        }
        ring.truncate(distinct);
        (ring, boundary)
    };
    let rings: Vec<(Vec<u32>, bool)> = par_map(n, ring_of);
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u32);
    let mut neighbors = Vec::with_capacity(rings.iter().map(|r| r.0.len()).sum());
    let mut boundary = Vec::with_capacity(n);
    for (ring, on_boundary) in rings {
        neighbors.extend_from_slice(&ring);
        offsets.push(neighbors.len() as u32);
        boundary.push(on_boundary);
    }
    (offsets, neighbors, boundary)
}

/// Mixed Voronoi areas of a triangle's three corners (Meyer et al. 2003, section 3.3), from
/// its squared edge lengths `l2` (edge i opposite corner i) and its `area`: the Voronoi
/// region for non-obtuse triangles; half the area at an obtuse corner and a quarter at the
/// others.
#[inline(always)]
pub(crate) fn mixed_corner_areas(l2: [f64; 3], area: f64) -> [f64; 3] {
    // Barycentric weights of the circumcentre.
    let w = [
        l2[0] * (l2[1] + l2[2] - l2[0]),
        l2[1] * (l2[2] + l2[0] - l2[1]),
        l2[2] * (l2[0] + l2[1] - l2[2]),
    ];
    if w[0] <= 0.0 {
        [0.5 * area, 0.25 * area, 0.25 * area]
    } else if w[1] <= 0.0 {
        [0.25 * area, 0.5 * area, 0.25 * area]
    } else if w[2] <= 0.0 {
        [0.25 * area, 0.25 * area, 0.5 * area]
    } else {
        let s = 0.5 * area / (w[0] + w[1] + w[2]);
        [s * (w[1] + w[2]), s * (w[2] + w[0]), s * (w[0] + w[1])]
    }
}
