//! Validated, welded, scale-normalised triangle surface with its adjacency, vertex normals
//! and mixed Voronoi areas.

use std::borrow::Cow;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU32, Ordering};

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
/// From 32,768 vertices on, surface vertices are numbered in a spatial (Morton) order of
/// their positions, whatever the input's order: estimators then read neighbouring data from
/// neighbouring memory, and the same geometry gives the same surface (and the same bits) in
/// any vertex order. Smaller meshes, which fit in cache anyway, keep the input order (each
/// welded cluster at its first vertex). Each face starts at its lowest corner, in its input
/// winding, and the faces are sorted by their corners ([`faces`](Self::faces)), so the order
/// of the input's triangles does not matter either.
/// Unreferenced (isolated) vertices are kept; they get a
/// zero normal, zero area and zero curvature. All per-vertex data is indexed by *surface
/// vertex*; use [`SurfaceMesh::scatter`] to get per-original-vertex values.
#[derive(Debug, Clone)]
pub struct SurfaceMesh {
    /// The input coordinates of each surface vertex (its cluster's representative). The
    /// normalised position is computed from them on every read
    /// ([`position`](Self::position)): the same bits as storing it, at half the memory.
    pub(crate) positions: Vec<Vec3>,
    /// `1 / scale`, as the weld computed it.
    pub(crate) inverse_scale: f64,
    /// The same in f32, for [`offset`](Self::offset).
    pub(crate) inverse_scale_f32: f32,
    /// [`normalized_positions`](Self::normalized_positions), built on first use.
    pub(crate) normalized: OnceLock<Vec<DVec3>>,
    /// In canonical order ([`canonical_order`]): each from its lowest corner in its input
    /// winding, sorted by corners, so grouped by the [`VERTEX_CHUNK`] of their lowest corner.
    pub(crate) faces: Vec<[u32; 3]>,
    pub(crate) original_to_surface: Vec<u32>,
    pub(crate) center: DVec3,
    pub(crate) scale: f64,
    pub(crate) input_triangles: usize,
    /// Per chunk of [`VERTEX_CHUNK`] vertices, the faces whose lowest corner is in it:
    /// `faces[chunk_face_offsets[c]..chunk_face_offsets[c + 1]]`.
    pub(crate) chunk_face_offsets: Vec<u32>,
    /// CSR per chunk: the faces whose lowest corner lies in an earlier chunk and which have
    /// a corner in this one, in face order.
    pub(crate) spanning_offsets: Vec<u32>,
    pub(crate) spanning_faces: Vec<u32>,
    /// CSR: distinct edge-neighbours of each vertex, in increasing order.
    pub(crate) neighbor_offsets: Vec<u32>,
    pub(crate) neighbors: Vec<u32>,
    pub(crate) boundary: Vec<bool>,
    /// Faces incident to each vertex (CSR), built on first use: the default estimator does
    /// not need them, and they would cost 28 bytes per vertex for its whole run.
    pub(crate) incidence: OnceLock<Incidence>,
    /// Normals and areas, computed on first use (in one pass) so that building the topology
    /// (the "weld" phase) and estimating curvature are timed and paid for separately. Two
    /// caches, because the default curvature estimator replaces the normals with refined
    /// ones and need not keep them ([`SurfaceMesh::face_averaged_normals`]).
    pub(crate) normals: OnceLock<Vec<Vec3>>,
    pub(crate) point_areas: OnceLock<Vec<f64>>,
    /// The faces read back from the rings, once a consuming estimate has freed `faces`
    /// ([`SurfaceMesh::read_faces_from_rings`]).
    pub(crate) fan_faces: Option<FanFaces>,
}

/// A surface's faces read back from its rings, for a consuming estimate that frees the face
/// list (12 bytes per face, 24 per vertex of a closed surface) and keeps 1 byte per ring entry
/// instead. The face `[v, a, b]` (canonical, [`canonical_order`]) is read from the ring of its
/// lowest corner `v`: `a`'s entry there holds the position of `b` in the same ring. That reads
/// back every face of `v`, in canonical order, as long as no two of them share their second
/// corner (in a consistently oriented manifold fan `a` follows `v` in one face only) and the
/// ring has fewer than 255 entries; the faces of every other lowest corner are listed as they
/// are.
#[derive(Debug, Clone)]
pub(crate) struct FanFaces {
    /// Per ring entry (aligned with [`SurfaceMesh::neighbors`]): the ring position of the
    /// face's third corner, or [`NO_FACE`].
    third: Vec<u8>,
    /// Faces whose lowest corner's faces cannot be read back, in face order, and where each
    /// chunk's start (`chunks + 1` offsets).
    listed: Vec<[u32; 3]>,
    listed_offsets: Vec<u32>,
    /// The faces of `spanning_faces`, as faces (aligned with `spanning_offsets`).
    spanning: Vec<[u32; 3]>,
}

/// [`FanFaces::third`] of a ring entry that starts no face.
const NO_FACE: u8 = u8::MAX;

/// Vertex-to-face incidence in CSR form, each vertex's faces in increasing order.
#[derive(Debug, Clone)]
pub(crate) struct Incidence {
    offsets: Vec<u32>,
    faces: Vec<u32>,
}

impl Incidence {
    fn new(n: usize, faces: &[[u32; 3]]) -> Self {
        let mut offsets = vec![0u32; n + 1];
        for f in faces {
            for &v in f {
                offsets[v as usize + 1] += 1;
            }
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets[..n].to_vec();
        let mut incident = vec![0u32; offsets[n] as usize];
        for (fi, f) in faces.iter().enumerate() {
            for &v in f {
                let slot = &mut fill[v as usize];
                incident[*slot as usize] = fi as u32;
                *slot += 1;
            }
        }
        Self {
            offsets,
            faces: incident,
        }
    }

    #[inline]
    fn of(&self, v: usize) -> &[u32] {
        &self.faces[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }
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

/// Vertices per chunk of the face-major sweeps ([`SurfaceMesh::for_each_chunk_face`]) and of
/// the other chunked parallel loops. Fixed, not derived from the thread count, so that the order
/// in which every per-vertex sum is accumulated, and so every output bit, is the same on any
/// number of threads. Large enough that the faces two chunks share (which both process) are
/// a few per cent in the spatial vertex order, small enough for 2M vertices to make 64 tasks.
pub(crate) const VERTEX_CHUNK: usize = 1 << 15;
// Input below PARALLEL_MIN fits in one chunk (`non_degenerate_faces` relies on it).
const _: () = assert!(PARALLEL_MIN <= VERTEX_CHUNK);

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
        Self::welded(Cow::Borrowed(positions), Cow::Borrowed(indices), weld)
    }

    /// Like [`SurfaceMesh::with_options`], taking the input's buffers: each is freed as
    /// soon as the weld has read it (the positions once welded, the indices once remapped),
    /// so they are not held beside the surface's topology (36 bytes per vertex of a closed
    /// mesh). The same surface, bit for bit.
    pub fn from_buffers(
        positions: Vec<Vec3>,
        indices: Vec<u32>,
        weld: WeldOptions,
    ) -> Result<Self, GeometryError> {
        Self::welded(Cow::Owned(positions), Cow::Owned(indices), weld)
    }

    fn welded(
        positions: Cow<'_, [Vec3]>,
        indices: Cow<'_, [u32]>,
        weld: WeldOptions,
    ) -> Result<Self, GeometryError> {
        if !indices.len().is_multiple_of(3) {
            return Err(GeometryError::NotTriangles { len: indices.len() });
        }
        if indices.is_empty() {
            return Err(GeometryError::NoTriangles);
        }
        // Branch-free scans first (they vectorise); the offender is searched only on failure.
        let all_finite = positions.iter().fold(true, |ok, p| {
            ok & p.x.is_finite() & p.y.is_finite() & p.z.is_finite()
        });
        if !all_finite && let Some(vertex) = positions.iter().position(|p| !p.is_finite()) {
            return Err(GeometryError::NonFinitePosition {
                vertex,
                position: positions[vertex].to_array(),
            });
        }
        let largest = indices.iter().copied().fold(0, u32::max);
        if largest as usize >= positions.len()
            && let Some(at) = indices.iter().position(|&i| i as usize >= positions.len())
        {
            return Err(GeometryError::IndexOutOfRange {
                triangle: at / 3,
                index: indices[at],
                vertex_count: positions.len(),
            });
        }

        // Minimum and maximum are exact, so the split into chunks does not matter.
        let (min, max) = positions
            .par_chunks(VERTEX_CHUNK)
            .map(|chunk| {
                chunk.iter().fold(
                    (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                    |(lo, hi), p| (lo.min(p.as_dvec3()), hi.max(p.as_dvec3())),
                )
            })
            .reduce(
                || (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            );
        let center = (min + max) * 0.5;
        let diagonal = (max - min).length();
        let scale = if diagonal > 0.0 && diagonal.is_finite() {
            diagonal
        } else {
            1.0
        };

        let (surface_positions, original_to_surface) =
            weld_positions(&positions, center, scale, weld.relative_tolerance);
        drop(positions);
        let inverse_scale = 1.0 / scale;
        let faces = non_degenerate_faces(
            |v| normalized(surface_positions[v], center, inverse_scale),
            &original_to_surface,
            &indices,
        );
        let triangles = indices.len() / 3;
        drop(indices);
        if faces.is_empty() {
            return Err(GeometryError::AllTrianglesDegenerate { triangles });
        }
        Ok(Self::from_parts(
            surface_positions,
            faces,
            original_to_surface,
            center,
            scale,
            triangles,
        ))
    }

    fn from_parts(
        positions: Vec<Vec3>,
        faces: Vec<[u32; 3]>,
        original_to_surface: Vec<u32>,
        center: DVec3,
        scale: f64,
        input_triangles: usize,
    ) -> Self {
        let n = positions.len();
        let faces = canonical_order(faces, n);
        let (chunk_face_offsets, spanning_offsets, spanning_faces) = chunk_faces(n, &faces);
        let mut mesh = Self {
            positions,
            inverse_scale: 1.0 / scale,
            inverse_scale_f32: (1.0 / scale) as f32,
            normalized: OnceLock::new(),
            faces,
            original_to_surface,
            center,
            scale,
            input_triangles,
            chunk_face_offsets,
            spanning_offsets,
            spanning_faces,
            neighbor_offsets: Vec::new(),
            neighbors: Vec::new(),
            boundary: Vec::new(),
            incidence: OnceLock::new(),
            normals: OnceLock::new(),
            point_areas: OnceLock::new(),
            fan_faces: None,
        };
        mesh.build_rings();
        mesh
    }

    /// Frees the face list for a consuming estimate, which from here on reads the faces back
    /// from the rings ([`FanFaces`]; [`for_each_chunk_face`](Self::for_each_chunk_face) gives
    /// the same faces in the same order). Faces by index ([`faces`](Self::faces),
    /// [`vertex_faces`](Self::vertex_faces)) are gone: nothing outside such an estimate ever
    /// sees the surface.
    pub(crate) fn read_faces_from_rings(&mut self) {
        let chunks = self.vertex_count().div_ceil(VERTEX_CHUNK).max(1);
        let mut third = vec![NO_FACE; self.neighbors.len()];
        let ring_entries = (0..chunks).map(|chunk| {
            let vertices = self.chunk_vertices(chunk);
            (self.neighbor_offsets[vertices.end] - self.neighbor_offsets[vertices.start]) as usize
        });
        let listed_per_chunk: Vec<Vec<[u32; 3]>> = split_lengths_mut(&mut third, ring_entries)
            .into_par_iter()
            .enumerate()
            .map(|(chunk, third)| self.fan_faces_of_chunk(chunk, third))
            .collect();
        let mut listed_offsets = Vec::with_capacity(chunks + 1);
        listed_offsets.push(0u32);
        let mut listed = Vec::with_capacity(listed_per_chunk.iter().map(Vec::len).sum());
        for faces in listed_per_chunk {
            listed.extend_from_slice(&faces);
            listed_offsets.push(listed.len() as u32);
        }
        let spanning = self
            .spanning_faces
            .iter()
            .map(|&f| self.faces[f as usize])
            .collect();
        self.fan_faces = Some(FanFaces {
            third,
            listed,
            listed_offsets,
            spanning,
        });
        self.faces = Vec::new();
        self.spanning_faces = Vec::new();
        self.chunk_face_offsets.fill(0);
        self.incidence = OnceLock::new();
    }

    /// Fills the [`FanFaces::third`] entries of one chunk's rings (`third`, all
    /// [`NO_FACE`]) from its own faces; returns the faces it cannot read back.
    fn fan_faces_of_chunk(&self, chunk: usize, third: &mut [u8]) -> Vec<[u32; 3]> {
        let vertices = self.chunk_vertices(chunk);
        let base = self.neighbor_offsets[vertices.start] as usize;
        let own =
            self.chunk_face_offsets[chunk] as usize..self.chunk_face_offsets[chunk + 1] as usize;
        let mut listed = Vec::new();
        // Canonical order: each lowest corner's faces are one run.
        for run in self.faces[own].chunk_by(|a, b| a[0] == b[0]) {
            let span = self.neighbor_span(run[0][0] as usize);
            let ring = &self.neighbors[span.clone()];
            let entries = &mut third[span.start - base..span.end - base];
            let mut readable = ring.len() < usize::from(NO_FACE);
            // Positions counted branch-free: rings are short, and a search's branches
            // mispredict.
            let position = |corner: u32| ring.iter().map(|&w| usize::from(w < corner)).sum();
            for f in run {
                let (second, third): (usize, usize) = (position(f[1]), position(f[2]));
                readable &= ring.get(second) == Some(&f[1])
                    && ring.get(third) == Some(&f[2])
                    && entries[second] == NO_FACE;
                if !readable {
                    break;
                }
                entries[second] = third as u8;
            }
            if !readable {
                entries.fill(NO_FACE);
                listed.extend_from_slice(run);
            }
        }
        listed
    }

    /// Frees what [`read_faces_from_rings`](Self::read_faces_from_rings) built, once the
    /// consuming estimate reads no face any more.
    pub(crate) fn release_fan_faces(&mut self) {
        self.fan_faces = None;
        self.spanning_offsets.fill(0);
    }

    /// Vertex chunk `chunk`'s vertices.
    #[inline]
    fn chunk_vertices(&self, chunk: usize) -> std::ops::Range<usize> {
        let start = chunk * VERTEX_CHUNK;
        start..(start + VERTEX_CHUNK).min(self.vertex_count())
    }

    /// A copy without the cached normals and areas, so that timing a method includes them.
    #[doc(hidden)]
    pub fn clone_topology(&self) -> Self {
        let mut copy = self.clone();
        copy.normals = OnceLock::new();
        copy.point_areas = OnceLock::new();
        copy
    }

    /// The face-averaged normals, from the cache if they are there; otherwise computed (with
    /// the point areas, which are cached) and returned without caching them, so that a caller
    /// that only needs them for a while can free them.
    pub(crate) fn face_averaged_normals(&self) -> Cow<'_, [Vec3]> {
        if let Some(normals) = self.normals.get() {
            return Cow::Borrowed(normals);
        }
        let Metric {
            normals,
            point_areas,
        } = self.compute_metric();
        let _ = self.point_areas.set(point_areas);
        Cow::Owned(normals)
    }

    /// Normals and point areas.
    ///
    /// Face-major within vertex chunks ([`for_each_chunk_face`](Self::for_each_chunk_face)):
    /// each face's cross product, edge lengths and corner areas are computed once per chunk
    /// instead of once per corner.
    fn compute_metric(&self) -> Metric {
        let n = self.vertex_count();
        let mut metric = Metric {
            normals: vec![Vec3::ZERO; n],
            point_areas: vec![0.0; n],
        };
        metric
            .normals
            .par_chunks_mut(VERTEX_CHUNK)
            .zip(metric.point_areas.par_chunks_mut(VERTEX_CHUNK))
            .enumerate()
            .for_each(|(chunk, (normals, areas))| {
                let start = chunk * VERTEX_CHUNK;
                let owned = start as u32..(start + normals.len()) as u32;
                // Written before the adds read them, so that fresh pages are not first
                // mapped to the shared zero page and then copied on write.
                normals.fill(Vec3::ZERO);
                areas.fill(0.0);
                self.for_each_chunk_face(chunk, |face| {
                    // (Indexing, not `array::map`, which is not always inlined.)
                    let p = [
                        self.position(face[0] as usize),
                        self.position(face[1] as usize),
                        self.position(face[2] as usize),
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
                });
                for normal in normals.iter_mut() {
                    *normal = normal.try_normalize().unwrap_or(Vec3::ZERO);
                }
            });
        metric
    }

    /// Calls `visit` with every face that has a corner in vertex chunk `chunk` (vertices
    /// `chunk × VERTEX_CHUNK` onwards), each once: first those whose lowest corner is in the
    /// chunk (a contiguous run of `faces`, in canonical order), then those that reach in from
    /// an earlier chunk. Per-vertex sums over faces are accumulated face-major within a chunk,
    /// so each face's work is done once per chunk it touches rather than once per corner,
    /// chunks own disjoint outputs, and each vertex's terms come in an order that depends on
    /// the mesh alone. Once the face list is freed ([`FanFaces`]) the same faces come in the
    /// same order from the rings.
    #[inline(always)]
    pub(crate) fn for_each_chunk_face(&self, chunk: usize, mut visit: impl FnMut([u32; 3])) {
        let spanning =
            self.spanning_offsets[chunk] as usize..self.spanning_offsets[chunk + 1] as usize;
        let Some(fans) = &self.fan_faces else {
            let own = self.chunk_face_offsets[chunk] as usize
                ..self.chunk_face_offsets[chunk + 1] as usize;
            for &face in &self.faces[own] {
                visit(face);
            }
            for &f in &self.spanning_faces[spanning] {
                visit(self.faces[f as usize]);
            }
            return;
        };
        let mut listed = fans.listed
            [fans.listed_offsets[chunk] as usize..fans.listed_offsets[chunk + 1] as usize]
            .iter()
            .peekable();
        for v in self.chunk_vertices(chunk) {
            let span = self.neighbor_span(v);
            let ring = &self.neighbors[span.clone()];
            for (&second, &third) in ring.iter().zip(&fans.third[span]) {
                if third != NO_FACE {
                    visit([v as u32, second, ring[usize::from(third)]]);
                }
            }
            while let Some(&&face) = listed.peek()
                && face[0] == v as u32
            {
                visit(face);
                listed.next();
            }
        }
        for &face in &fans.spanning[spanning] {
            visit(face);
        }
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

    /// Kept triangles, as surface-vertex indices. Each starts at its lowest corner and keeps
    /// its input winding, and they are sorted by corners (lowest, then the next two), so the
    /// order does not depend on the order of the input's triangles.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Surface-vertex positions in normalised coordinates `(p - center) / scale`. Built and
    /// kept on first call (24 bytes per vertex); the estimators instead normalise the
    /// stored input coordinates as they read them, to the same bits.
    pub fn normalized_positions(&self) -> &[DVec3] {
        self.normalized
            .get_or_init(|| par_map(self.vertex_count(), |v| self.position(v)))
    }

    /// The normalised position `(p - center) / scale` of surface vertex `v`.
    #[inline(always)]
    pub(crate) fn position(&self, v: usize) -> DVec3 {
        normalized(self.positions[v], self.center, self.inverse_scale)
    }

    /// The offset from surface vertex `from` to `to` in normalised units, in f32: what the
    /// ring fits read. The two input coordinates are differenced in f32, which is exact
    /// where they lie within a factor of two of each other (Sterbenz), as a ring's neighbours
    /// do away from a coordinate plane through the origin, and elsewhere rounds relative to
    /// the offset itself; so it is as precise as differencing normalised f64 positions and
    /// rounding to f32, without the conversions.
    #[inline(always)]
    pub(crate) fn offset(&self, from: usize, to: usize) -> Vec3 {
        (self.positions[to] - self.positions[from]) * self.inverse_scale_f32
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
        self.normals
            .get_or_init(|| self.face_averaged_normals().into_owned())
    }

    /// Mixed Voronoi area of each surface vertex (Meyer et al. 2003), in normalised units
    /// (multiply by `scale²` for input units). Length: surface vertex count.
    pub fn point_areas(&self) -> &[f64] {
        self.point_areas.get_or_init(|| {
            let metric = self.compute_metric();
            let _ = self.normals.set(metric.normals);
            metric.point_areas
        })
    }

    /// Whether each surface vertex lies on an open boundary or a non-manifold edge.
    pub fn boundary_vertices(&self) -> &[bool] {
        &self.boundary
    }

    /// Distinct edge-neighbours of surface vertex `v` (its 1-ring), in increasing order.
    pub fn neighbors(&self, v: usize) -> &[u32] {
        &self.neighbors[self.neighbor_offsets[v] as usize..self.neighbor_offsets[v + 1] as usize]
    }

    /// Triangles incident to surface vertex `v`, in increasing order. The first call builds
    /// the incidence of every vertex.
    pub fn vertex_faces(&self, v: usize) -> &[u32] {
        self.incidence().of(v)
    }

    pub(crate) fn incidence(&self) -> &Incidence {
        self.incidence
            .get_or_init(|| Incidence::new(self.vertex_count(), &self.faces))
    }

    /// Maps per-surface-vertex values to every original vertex (length: original vertex count).
    pub fn scatter<T: Copy + Send + Sync>(&self, per_surface_vertex: &[T]) -> Vec<T> {
        let map = &self.original_to_surface;
        par_map(map.len(), |i| per_surface_vertex[map[i] as usize])
    }

    /// Faces incident to surface vertex `v`, each with the corner (0, 1, 2) that `v` is.
    #[inline]
    pub(crate) fn vertex_face_corners(&self, v: usize) -> impl Iterator<Item = (usize, usize)> {
        let v32 = v as u32;
        self.vertex_faces(v).iter().map(move |&f| {
            let face = &self.faces[f as usize];
            let corner = if face[0] == v32 {
                0
            } else if face[1] == v32 {
                1
            } else {
                2
            };
            (f as usize, corner)
        })
    }

    /// Where the 1-ring of `v` lies in the flat neighbour array, for per-edge data stored
    /// alongside it.
    #[inline]
    pub(crate) fn neighbor_span(&self, v: usize) -> std::ops::Range<usize> {
        self.neighbor_offsets[v] as usize..self.neighbor_offsets[v + 1] as usize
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

/// Calls `f(v, &mut out[v])` for every vertex, in parallel chunks: for passes that write an
/// array in place or only some of its entries.
pub(crate) fn par_for_each_mut<T: Send>(out: &mut [T], f: impl Fn(usize, &mut T) + Sync + Send) {
    out.par_chunks_mut(PARALLEL_MIN)
        .enumerate()
        .for_each(|(chunk, out)| {
            let start = chunk * PARALLEL_MIN;
            for (v, slot) in (start..).zip(out) {
                f(v, slot);
            }
        });
}

/// Bits per axis of the coarse grid along whose Morton curve surface vertices are numbered:
/// 1024 cells along each side of the bounding box, about one vertex per cell at 2M vertices.
const ORDER_BITS: u32 = 10;

/// Meshes with fewer vertices than this keep their input order (each cluster at its first
/// vertex): their data fits in cache whatever the order, and small hand-made meshes keep the
/// numbering their authors expect.
const REORDER_MIN: usize = VERTEX_CHUNK;

/// An input position in normalised coordinates, `(p - center) · inverse_scale`: one
/// expression for the weld and every later read, so that all see the same bits.
#[inline(always)]
fn normalized(p: Vec3, center: DVec3, inverse_scale: f64) -> DVec3 {
    (p.as_dvec3() - center) * inverse_scale
}

/// `x` rounded to the nearest integer (halves away from zero), without the libm call that
/// `f64::round` is on a baseline x86-64 build; saturates beyond the `i64` range.
#[inline]
fn round_to_i64(x: f64) -> i64 {
    let t = x as i64;
    let rest = x - t as f64;
    t + i64::from(rest >= 0.5) - i64::from(rest <= -0.5)
}

/// Spreads the low 21 bits of `x` to every third bit.
const fn spread_bits(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// Every coarse-cell coordinate ([`ORDER_BITS`] bits) spread to every third bit: a table
/// (4 KiB, in L1) where shifting and masking took a third of the weld's key computation.
static SPREAD_CELL: [u32; 1 << ORDER_BITS] = {
    let mut table = [0u32; 1 << ORDER_BITS];
    let mut x = 0;
    while x < table.len() {
        table[x] = spread_bits(x as u64) as u32;
        x += 1;
    }
    table
};

/// The Morton (Z-order) code of a coarse cell (each coordinate below `1 << ORDER_BITS`).
#[inline]
fn morton(cell: [usize; 3]) -> u64 {
    u64::from(SPREAD_CELL[cell[0]] | SPREAD_CELL[cell[1]] << 1 | SPREAD_CELL[cell[2]] << 2)
}

/// Stable least-significant-digit radix sort of `data` by its bits `32..32 + key_bits` (the
/// low 32 bits are a payload that keeps its order among equal keys), 10 bits a pass; digits
/// every element shares are skipped. Linear in the length, and parallel
/// ([`stable_bucket_scatter`]).
fn radix_sort_high(mut data: Vec<u64>, key_bits: u32) -> Vec<u64> {
    const BITS: u32 = 10;
    const BUCKETS: usize = 1 << BITS;
    if data.len() < PARALLEL_MIN {
        data.sort_by_key(|e| e >> 32);
        return data;
    }
    let mut scratch = vec![0u64; data.len()];
    let mut shift = 32;
    while shift < 32 + key_bits {
        let pass_shift = shift;
        let digit = move |e: &u64| ((e >> pass_shift) as usize) & (BUCKETS - 1);
        shift += BITS;
        if stable_bucket_scatter(&data, BUCKETS, digit, &mut scratch) {
            std::mem::swap(&mut data, &mut scratch);
        }
    }
    data
}

/// `slice` split into consecutive pieces of the given `lengths`, in order (they may add up
/// to less than its length: the rest is left out).
fn split_lengths_mut<T>(
    mut slice: &mut [T],
    lengths: impl IntoIterator<Item = usize>,
) -> Vec<&mut [T]> {
    lengths
        .into_iter()
        .map(|len| {
            let (piece, rest) = std::mem::take(&mut slice).split_at_mut(len);
            slice = rest;
            piece
        })
        .collect()
}

/// Writes `items` into `out` (as long) grouped by `bucket` (below `buckets`), in input order
/// within a bucket: a stable counting sort. Counts and scatters in parallel over fixed
/// blocks of [`VERTEX_CHUNK`] items, each block into its own stretch of every bucket, so the
/// result is the same on any number of threads. Returns false, writing nothing, when every
/// item is in one bucket (the order would not change).
fn stable_bucket_scatter<T: Copy + Send + Sync>(
    items: &[T],
    buckets: usize,
    bucket: impl Fn(&T) -> usize + Sync,
    out: &mut [T],
) -> bool {
    let histograms: Vec<Vec<u32>> = items
        .par_chunks(VERTEX_CHUNK)
        .map(|block| {
            let mut h = vec![0u32; buckets];
            for item in block {
                h[bucket(item)] += 1;
            }
            h
        })
        .collect();
    let all_in_one = (0..buckets)
        .any(|b| histograms.iter().map(|h| h[b] as usize).sum::<usize>() == items.len());
    if all_in_one {
        return false;
    }
    // Buckets in order, each split among the blocks in block order.
    let blocks = histograms.len();
    let mut targets: Vec<Vec<&mut [T]>> =
        (0..blocks).map(|_| Vec::with_capacity(buckets)).collect();
    let lengths = (0..buckets).flat_map(|b| histograms.iter().map(move |h| h[b] as usize));
    for (i, slice) in split_lengths_mut(out, lengths).into_iter().enumerate() {
        targets[i % blocks].push(slice);
    }
    items
        .par_chunks(VERTEX_CHUNK)
        .zip(targets.into_par_iter())
        .for_each(|(block, mut targets)| {
            let mut filled = vec![0usize; buckets];
            for item in block {
                let b = bucket(item);
                targets[b][filled[b]] = *item;
                filled[b] += 1;
            }
        });
    true
}

/// Merges coincident positions and numbers the surface vertices in a spatial order.
///
/// Each normalised position `(p - center) / scale` is snapped to a grid of cell size
/// `tolerance` (normalised units) and positions in the same cell merge; with a zero
/// tolerance only bit-identical positions merge. Each weld cell lies in one cell of a coarse
/// grid ([`ORDER_BITS`]); a radix sort on the coarse cells' Morton codes (linear time) brings
/// every weld cell's positions together and orders the surface vertices along a
/// space-filling curve, so that an estimator's neighbours lie close in memory whatever the
/// input order. Snapping's caveat: two points closer than `tolerance` but on either side of
/// a cell boundary stay apart (harmless: real seams and soups repeat positions exactly or to
/// within float noise, far below a cell).
///
/// Returns the surface positions and each input vertex's surface vertex. The first vertex of
/// a cluster (in input order) represents it, so the result depends only on the positions.
fn weld_positions(
    input: &[Vec3],
    center: DVec3,
    scale: f64,
    tolerance: f64,
) -> (Vec<Vec3>, Vec<u32>) {
    let n = input.len();
    let inverse_scale = 1.0 / scale;
    let input_normalized = |i: usize| normalized(input[i], center, inverse_scale);
    let inverse_tolerance = 1.0 / tolerance;
    // The weld cell along one axis: grid coordinates, or the bits for a zero tolerance.
    let fine = |x: f64| -> i64 {
        if tolerance > 0.0 {
            round_to_i64(x * inverse_tolerance)
        } else if x == 0.0 {
            // +0.0 and -0.0 are the same position.
            0
        } else {
            x.to_bits() as i64
        }
    };
    let fine_key = |p: DVec3| [fine(p.x), fine(p.y), fine(p.z)];
    // The coarse cell, computed from the weld cell so that no weld cell straddles two.
    let side = f64::from(1u32 << ORDER_BITS);
    let coarse = |k: i64, x: f64| -> usize {
        let at = if tolerance > 0.0 {
            k as f64 * tolerance
        } else {
            x
        };
        // Clamped, so the signed conversion (one instruction, where an unsigned one is a
        // sequence) gives the same.
        ((at + 0.5) * side).clamp(0.0, side - 1.0) as i32 as usize
    };
    let keys = par_map(n, |i| {
        let p = input_normalized(i);
        let k = fine_key(p);
        let cell = [coarse(k[0], p.x), coarse(k[1], p.y), coarse(k[2], p.z)];
        morton(cell) << 32 | i as u64
    });
    // Stable, so each coarse cell's vertices stay in input order.
    let mut sorted = radix_sort_high(keys, 3 * ORDER_BITS);

    // Clusters in coarse-cell order, within a cell by weld cell; each cluster's first vertex
    // (its lowest input index) represents it. Blocks of cells are numbered in parallel, each
    // from zero, then shifted by the clusters of the blocks before: the same numbering as one
    // walk, on any number of threads.
    let cell_of = |e: u64| e >> 32;
    let cluster_in_block = |e: u64| (e >> 32) as u32;
    let mut block_lengths = Vec::with_capacity(n.div_ceil(VERTEX_CHUNK));
    let mut block_start = 0;
    while block_start < n {
        // A block ends at a cell's end, so no cell is split.
        let mut end = (block_start + VERTEX_CHUNK).min(n);
        while end < n && cell_of(sorted[end]) == cell_of(sorted[end - 1]) {
            end += 1;
        }
        block_lengths.push(end - block_start);
        block_start = end;
    }
    let blocks = split_lengths_mut(&mut sorted, block_lengths.iter().copied());
    // Per block its representatives; each entry's low half stays the input vertex, its high
    // half becomes the block's number for the entry's cluster.
    let block_representatives: Vec<Vec<u32>> = blocks
        .into_par_iter()
        .map(|block| {
            let mut representatives = Vec::with_capacity(block.len());
            let mut group: Vec<([i64; 3], u32)> = Vec::new();
            let mut start = 0;
            while start < block.len() {
                let cell = cell_of(block[start]);
                let mut end = start + 1;
                while end < block.len() && cell_of(block[end]) == cell {
                    end += 1;
                }
                if end - start == 1 {
                    let i = block[start] as u32;
                    block[start] = (representatives.len() as u64) << 32 | u64::from(i);
                    representatives.push(i);
                } else {
                    group.clear();
                    group.extend(block[start..end].iter().map(|&e| {
                        let i = e as u32;
                        (fine_key(input_normalized(i as usize)), i)
                    }));
                    group.sort_unstable();
                    for (k, (entry, &(key, i))) in
                        block[start..end].iter_mut().zip(&group).enumerate()
                    {
                        if k == 0 || group[k - 1].0 != key {
                            representatives.push(i);
                        }
                        *entry = ((representatives.len() - 1) as u64) << 32 | u64::from(i);
                    }
                }
                start = end;
            }
            representatives
        })
        .collect();
    let mut first_cluster = Vec::with_capacity(block_representatives.len());
    let mut clusters = 0u32;
    for block in &block_representatives {
        first_cluster.push(clusters);
        clusters += block.len() as u32;
    }
    // Each input vertex is written once, so relaxed stores suffice.
    let map: Vec<AtomicU32> = par_map(n, |_| AtomicU32::new(0));
    split_lengths_mut(&mut sorted, block_lengths.iter().copied())
        .into_par_iter()
        .zip(first_cluster)
        .for_each(|(block, first)| {
            for &e in block.iter() {
                map[e as u32 as usize].store(first + cluster_in_block(e), Ordering::Relaxed);
            }
        });
    let mut map: Vec<u32> = map.into_iter().map(AtomicU32::into_inner).collect();
    let mut representatives = block_representatives.concat();
    drop(sorted);
    if n < REORDER_MIN {
        // Renumber the clusters in the input order of their representatives.
        let mut order = representatives.clone();
        order.sort_unstable();
        let mut renumber = vec![0u32; n];
        for (new, &r) in order.iter().enumerate() {
            renumber[r as usize] = new as u32;
        }
        for m in map.iter_mut() {
            *m = renumber[representatives[*m as usize] as usize];
        }
        representatives = order;
    }
    let positions = par_map(representatives.len(), |c| {
        input[representatives[c] as usize]
    });
    (positions, map)
}

/// Remaps triangles to surface vertices, each [`lowest_first`], and drops those with a
/// repeated vertex or a vanishing area relative to their longest edge (so slivers stay, true
/// needles go).
fn non_degenerate_faces(
    position: impl Fn(usize) -> DVec3 + Sync,
    map: &[u32],
    indices: &[u32],
) -> Vec<[u32; 3]> {
    let keep = |t: &[u32]| {
        let f = [map[t[0] as usize], map[t[1] as usize], map[t[2] as usize]];
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            return None;
        }
        let (a, b, c) = (
            position(f[0] as usize),
            position(f[1] as usize),
            position(f[2] as usize),
        );
        let longest = (b - a)
            .length_squared()
            .max((c - b).length_squared())
            .max((a - c).length_squared());
        // (2·area)² against (1e-12 · longest²)²: no square root.
        let twice_area_sq = (b - a).cross(c - a).length_squared();
        (twice_area_sq > 1e-24 * longest * longest && twice_area_sq > 0.0).then(|| lowest_first(f))
    };
    // Each block of triangles writes the faces it keeps to the front of its own block of the
    // output, then the blocks close ranks in order: no growing or concatenated vectors (which
    // cost more than the test itself), and the same result on any number of threads.
    let mut faces = vec![[0u32; 3]; indices.len() / 3];
    let compact = |(out, triangles): (&mut [[u32; 3]], &[u32])| {
        let mut kept = 0;
        for t in triangles.chunks_exact(3) {
            if let Some(f) = keep(t) {
                out[kept] = f;
                kept += 1;
            }
        }
        kept
    };
    let kept: Vec<usize> = if indices.len() >= 3 * PARALLEL_MIN {
        faces
            .par_chunks_mut(VERTEX_CHUNK)
            .zip(indices.par_chunks(3 * VERTEX_CHUNK))
            .map(compact)
            .collect()
    } else {
        // Fewer triangles than PARALLEL_MIN < VERTEX_CHUNK: one block.
        vec![compact((&mut faces[..], indices))]
    };
    let mut end = 0;
    for (block, &count) in kept.iter().enumerate() {
        let start = block * VERTEX_CHUNK;
        faces.copy_within(start..start + count, end);
        end += count;
    }
    faces.truncate(end);
    faces
}

/// The same face in the same winding, starting at its lowest corner (the corners are
/// distinct): the form in which [`FanFaces`] reads a face back from that corner's ring.
#[inline]
fn lowest_first(f: [u32; 3]) -> [u32; 3] {
    if f[1] < f[0] && f[1] < f[2] {
        [f[1], f[2], f[0]]
    } else if f[2] < f[0] && f[2] < f[1] {
        [f[2], f[0], f[1]]
    } else {
        f
    }
}

/// The vertex chunk ([`VERTEX_CHUNK`]) of a face: that of its lowest corner, which comes
/// first ([`lowest_first`]).
#[inline]
fn home_chunk(f: &[u32; 3]) -> usize {
    f[0] as usize / VERTEX_CHUNK
}

/// `faces` (each [`lowest_first`]) in canonical order: by lowest corner, then by the other two
/// corners in their winding. So each vertex chunk's own faces are one run, the order depends
/// on the surface alone (not on the order of the input's triangles), and it is the order in
/// which [`FanFaces`] reads them back. A stable counting sort by chunk into a second buffer,
/// then within each chunk (in parallel) one by lowest corner back into the first, and short
/// sorts of each corner's faces.
fn canonical_order(mut faces: Vec<[u32; 3]>, n: usize) -> Vec<[u32; 3]> {
    let chunks = n.div_ceil(VERTEX_CHUNK).max(1);
    let grouped = if chunks > 1
        && !faces
            .windows(2)
            .all(|w| home_chunk(&w[0]) <= home_chunk(&w[1]))
    {
        let mut grouped = vec![[0u32; 3]; faces.len()];
        stable_bucket_scatter(&faces, chunks, home_chunk, &mut grouped).then_some(grouped)
    } else {
        None
    };
    // Where each chunk's run ends, then per chunk its run of the grouped faces (none when
    // `faces` is grouped already) and where the sorted run goes.
    let ends: Vec<usize> = {
        let by_chunk = grouped.as_deref().unwrap_or(&faces);
        (0..chunks)
            .map(|chunk| by_chunk.partition_point(|f| home_chunk(f) <= chunk))
            .collect()
    };
    let starts = std::iter::once(0).chain(ends.iter().copied());
    let ranges: Vec<_> = starts
        .zip(ends.iter().copied())
        .map(|(a, b)| a..b)
        .collect();
    let sources = ranges
        .iter()
        .map(|range| grouped.as_ref().map_or(&[][..], |g| &g[range.clone()]));
    let runs: Vec<_> = sources
        .zip(split_lengths_mut(
            &mut faces,
            ranges.iter().map(ExactSizeIterator::len),
        ))
        .enumerate()
        .map(|(chunk, (source, run))| (chunk * VERTEX_CHUNK, source, run))
        .collect();
    let sort = |scratch: &mut (Vec<u32>, Vec<[u32; 3]>),
                (start, source, run): (usize, &[[u32; 3]], &mut [[u32; 3]])| {
        sort_by_lowest_corner(source, run, start, scratch);
    };
    if n >= PARALLEL_MIN {
        runs.into_par_iter().for_each_init(Default::default, sort);
    } else {
        runs.into_iter()
            .for_each(|run| sort(&mut Default::default(), run));
    }
    faces
}

/// Writes one chunk's own faces (lowest corners from `start` on, fewer than [`VERTEX_CHUNK`]
/// past it) sorted by lowest corner, by counting, then each corner's few faces by their other
/// two corners, into `out`: from `faces` (as long), or if that is empty from `out` itself
/// (through a scratch copy).
fn sort_by_lowest_corner(
    faces: &[[u32; 3]],
    out: &mut [[u32; 3]],
    start: usize,
    (counts, copy): &mut (Vec<u32>, Vec<[u32; 3]>),
) {
    let key = |f: &[u32; 3]| (u64::from(f[1]) << 32) | u64::from(f[2]);
    let in_order =
        |w: &[[u32; 3]]| w[0][0] < w[1][0] || (w[0][0] == w[1][0] && key(&w[0]) <= key(&w[1]));
    let faces = if faces.is_empty() {
        if out.windows(2).all(in_order) {
            return;
        }
        copy.clear();
        copy.extend_from_slice(out);
        &copy[..]
    } else {
        faces
    };
    counts.clear();
    counts.resize(VERTEX_CHUNK + 1, 0);
    for f in faces {
        counts[f[0] as usize - start + 1] += 1;
    }
    for i in 0..VERTEX_CHUNK {
        counts[i + 1] += counts[i];
    }
    for &f in faces {
        let cursor = &mut counts[f[0] as usize - start];
        out[*cursor as usize] = f;
        *cursor += 1;
    }
    // Each corner's run, by insertion (a closed fan has about two faces per lowest corner).
    for i in 1..out.len() {
        let f = out[i];
        let mut j = i;
        while j > 0 && out[j - 1][0] == f[0] && key(&out[j - 1]) > key(&f) {
            out[j] = out[j - 1];
            j -= 1;
        }
        out[j] = f;
    }
}

/// For faces grouped by chunk: where each vertex chunk's own faces start, and per chunk
/// (CSR) the faces that reach into it from an earlier chunk.
fn chunk_faces(n: usize, faces: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let chunks = n.div_ceil(VERTEX_CHUNK).max(1);
    let offsets: Vec<u32> = (0..=chunks)
        .map(|c| faces.partition_point(|f| home_chunk(f) < c) as u32)
        .collect();
    // Per block of faces (in parallel), the faces reaching into each chunk; then per chunk
    // the blocks' lists in block order, so the result does not depend on the threads.
    let per_block: Vec<Vec<Vec<u32>>> = if chunks > 1 {
        faces
            .par_chunks(VERTEX_CHUNK)
            .enumerate()
            .map(|(block, block_faces)| {
                let mut spanning: Vec<Vec<u32>> = vec![Vec::new(); chunks];
                for (k, f) in block_faces.iter().enumerate() {
                    let home = home_chunk(f);
                    let mut reached = [0usize; 3];
                    for (slot, &v) in reached.iter_mut().zip(f) {
                        *slot = v as usize / VERTEX_CHUNK;
                    }
                    reached.sort_unstable();
                    for (r, &c) in reached.iter().enumerate() {
                        if c != home && (r == 0 || reached[r - 1] != c) {
                            spanning[c].push((block * VERTEX_CHUNK + k) as u32);
                        }
                    }
                }
                spanning
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut spanning_offsets = Vec::with_capacity(chunks + 1);
    spanning_offsets.push(0u32);
    let total = per_block.iter().flatten().map(Vec::len).sum();
    let mut spanning_faces = Vec::with_capacity(total);
    for c in 0..chunks {
        for block in &per_block {
            spanning_faces.extend_from_slice(&block[c]);
        }
        spanning_offsets.push(spanning_faces.len() as u32);
    }
    (offsets, spanning_offsets, spanning_faces)
}

/// Appends the 1-ring of a vertex inside a closed manifold fan to `ring` and returns true;
/// otherwise leaves `ring` as it was and returns false. `candidates` holds the next corners
/// of the vertex's faces, then their previous corners (as many). In a closed fan every
/// neighbour is the next corner of exactly one face and the previous corner of exactly one:
/// then both halves, sorted, are the same strictly increasing list, which is the ring. Two
/// sorts of half the length are cheaper than one of all, and most vertices take this path.
fn closed_fan(candidates: &mut [u32], ring: &mut Vec<u32>) -> bool {
    let half = candidates.len() / 2;
    if half <= 8 {
        let (next, previous) = (
            sorted_lanes(&candidates[..half]),
            sorted_lanes(&candidates[half..]),
        );
        let increasing = next
            .windows(2)
            .take(half.saturating_sub(1))
            .all(|w| w[0] < w[1]);
        if next != previous || !increasing {
            return false;
        }
        ring.extend_from_slice(&next);
        ring.truncate(ring.len() - 8 + half);
        return true;
    }
    let (next, previous) = candidates.split_at_mut(half);
    sort_short(next);
    sort_short(previous);
    if next != previous || !next.windows(2).all(|w| w[0] < w[1]) {
        return false;
    }
    ring.extend_from_slice(next);
    true
}

/// Appends the distinct values of `candidates` (sorting it) to `ring`, in increasing order;
/// returns whether any appears other than exactly twice (an open boundary or non-manifold
/// edge at the vertex: each neighbour across a manifold interior edge is the next corner of
/// one face and the previous corner of another).
fn distinct_neighbors(candidates: &mut [u32], ring: &mut Vec<u32>) -> bool {
    candidates.sort_unstable();
    let mut on_boundary = false;
    let mut k = 0;
    while k < candidates.len() {
        let w = candidates[k];
        let mut count = 0;
        while k < candidates.len() && candidates[k] == w {
            count += 1;
            k += 1;
        }
        on_boundary |= count != 2;
        ring.push(w);
    }
    on_boundary
}

/// Sorts a slice of a vertex's corners that is too long for [`sorted_lanes`] (closed fans
/// of more than eight faces): insertion sort up to 16 values, the standard sort beyond.
fn sort_short(values: &mut [u32]) {
    if values.len() > 16 {
        values.sort_unstable();
        return;
    }
    for i in 1..values.len() {
        let v = values[i];
        let mut j = i;
        while j > 0 && values[j - 1] > v {
            values[j] = values[j - 1];
            j -= 1;
        }
        values[j] = v;
    }
}

/// Up to eight `values`, sorted, in the front lanes of an array padded with `u32::MAX` (which
/// keeps the real values in front). Built lane by lane at a fixed length, in registers: a
/// copy of a varying-length slice is a `memmove` call, which cost more than the sort.
#[inline(always)]
fn sorted_lanes(values: &[u32]) -> [u32; 8] {
    debug_assert!(values.len() <= 8);
    let mut lanes = std::array::from_fn(|i| values.get(i).copied().unwrap_or(u32::MAX));
    sorting_network_8(&mut lanes);
    lanes
}

/// Sorts eight values with the 19 compare-exchanges of the optimal network of depth 6
/// (Knuth, TAOCP vol. 3, 5.3.4), each a min and a max.
#[inline(always)]
fn sorting_network_8(lanes: &mut [u32; 8]) {
    const LAYERS: [&[(usize, usize)]; 6] = [
        &[(0, 2), (1, 3), (4, 6), (5, 7)],
        &[(0, 4), (1, 5), (2, 6), (3, 7)],
        &[(0, 1), (2, 3), (4, 5), (6, 7)],
        &[(2, 4), (3, 5)],
        &[(1, 4), (3, 6)],
        &[(1, 2), (3, 4), (5, 6)],
    ];
    for layer in LAYERS {
        for &(i, j) in layer {
            let (low, high) = (lanes[i].min(lanes[j]), lanes[i].max(lanes[j]));
            lanes[i] = low;
            lanes[j] = high;
        }
    }
}

impl SurfaceMesh {
    /// Distinct 1-ring neighbours per vertex (in increasing order), and whether the vertex
    /// touches an edge that does not have exactly two faces (open boundary or
    /// non-manifold). In parallel over vertex chunks: each chunk buckets the other two
    /// corners of every face it touches ([`for_each_chunk_face`](Self::for_each_chunk_face))
    /// by owned corner, sorts each bucket and counts repeats. The chunks run in waves of a few per
    /// thread, each wave's rings appended in chunk order, so that no more than a wave's
    /// rings are held beside the whole list (all chunks' rings, then a copy, held the
    /// weld's peak at 2M vertices: 48 MiB).
    fn build_rings(&mut self) {
        let n = self.vertex_count();
        let this = &*self;
        // Each chunk writes its vertices' ring ends (local to its own ring) and boundary
        // flags straight into the final arrays, and buffers are reused from chunk to chunk:
        // freshly allocated ones cost page faults that two threads serialise on.
        let mut offsets = vec![0u32; n + 1];
        let mut boundary = vec![false; n];
        let build = |scratch: &mut RingScratch,
                     ring_out: &mut Vec<u32>,
                     chunk: usize,
                     ends: &mut [u32],
                     boundary: &mut [bool]| {
            let start = chunk * VERTEX_CHUNK;
            let len = ends.len();
            let owned = start as u32..(start + len) as u32;
            let RingScratch {
                offsets,
                fill,
                candidates,
            } = scratch;
            offsets.clear();
            offsets.resize(len + 1, 0);
            this.for_each_chunk_face(chunk, |face| {
                for v in face {
                    if owned.contains(&v) {
                        offsets[(v - owned.start) as usize + 1] += 2;
                    }
                }
            });
            for i in 0..len {
                offsets[i + 1] += offsets[i];
            }
            // Each vertex's stretch holds, per face around it, the next corner in its first
            // half and the previous corner in its second half.
            fill.clear();
            fill.extend_from_slice(&offsets[..len]);
            candidates.clear();
            candidates.resize(offsets[len] as usize, 0);
            this.for_each_chunk_face(chunk, |face| {
                for (c, &v) in face.iter().enumerate() {
                    if owned.contains(&v) {
                        let i = (v - owned.start) as usize;
                        let half = (offsets[i + 1] - offsets[i]) / 2;
                        let slot = &mut fill[i];
                        candidates[*slot as usize] = face[(c + 1) % 3];
                        candidates[(*slot + half) as usize] = face[(c + 2) % 3];
                        *slot += 1;
                    }
                }
            });
            ring_out.clear();
            // The closed-fan path writes eight entries before it truncates.
            ring_out.reserve(candidates.len() / 2 + len + 8);
            for i in 0..len {
                let ring = &mut candidates[offsets[i] as usize..offsets[i + 1] as usize];
                boundary[i] = !closed_fan(ring, ring_out) && distinct_neighbors(ring, ring_out);
                ends[i] = ring_out.len() as u32;
            }
        };
        // Zeroed, so that its pages are mapped only as the rings are copied in (in parallel):
        // a closed surface has about six neighbours per vertex, and more grow the list.
        let mut neighbors = vec![0u32; 6 * n];
        let mut total = 0;
        let chunks = n.div_ceil(VERTEX_CHUNK).max(1);
        let wave = (2 * rayon::current_num_threads()).clamp(1, chunks);
        // One chunk's scratch and ring per slot of a wave, reused by every wave.
        let mut slots: Vec<(RingScratch, Vec<u32>)> = Vec::new();
        slots.resize_with(wave, Default::default);
        for first in (0..chunks).step_by(wave) {
            let last = (first + wave).min(chunks);
            let vertices = first * VERTEX_CHUNK..(last * VERTEX_CHUNK).min(n);
            let slots = &mut slots[..last - first];
            slots
                .par_iter_mut()
                .zip(offsets[vertices.start + 1..=vertices.end].par_chunks_mut(VERTEX_CHUNK))
                .zip(boundary[vertices.clone()].par_chunks_mut(VERTEX_CHUNK))
                .enumerate()
                .for_each(|(k, (((scratch, ring_out), ends), flags))| {
                    build(scratch, ring_out, first + k, ends, flags);
                });
            // The wave's rings appended in chunk order, each chunk copying its own and
            // shifting its ends in parallel.
            let wave_len: usize = slots.iter().map(|(_, ring)| ring.len()).sum();
            if neighbors.len() < total + wave_len {
                neighbors.resize(total + wave_len, 0);
            }
            let destinations = split_lengths_mut(
                &mut neighbors[total..],
                slots.iter().map(|(_, ring)| ring.len()),
            );
            let bases = slots.iter().scan(total as u32, |base, (_, ring)| {
                let first = *base;
                *base += ring.len() as u32;
                Some(first)
            });
            let destinations: Vec<_> = destinations.into_iter().zip(bases).collect();
            total += wave_len;
            slots
                .par_iter()
                .zip(destinations)
                .zip(offsets[vertices.start + 1..=vertices.end].par_chunks_mut(VERTEX_CHUNK))
                .for_each(|(((_, ring), (destination, base)), ends)| {
                    destination.copy_from_slice(ring);
                    for end in ends {
                        *end += base;
                    }
                });
        }
        neighbors.truncate(total);
        neighbors.shrink_to_fit();
        self.neighbor_offsets = offsets;
        self.neighbors = neighbors;
        self.boundary = boundary;
    }
}

/// Reusable buffers for [`SurfaceMesh::build_rings`]: a chunk's per-vertex candidate
/// offsets, fill cursors and candidates.
#[derive(Default)]
struct RingScratch {
    offsets: Vec<u32>,
    fill: Vec<u32>,
    candidates: Vec<u32>,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorting_network_sorts_every_binary_input() {
        // The 0-1 principle: a comparator network that sorts all 2⁸ binary inputs sorts
        // every input.
        for bits in 0u32..256 {
            let mut lanes: [u32; 8] = std::array::from_fn(|i| (bits >> i) & 1);
            sorting_network_8(&mut lanes);
            assert!(
                lanes.windows(2).all(|w| w[0] <= w[1]),
                "{bits:08b}: {lanes:?}"
            );
        }
    }

    #[test]
    fn short_sorts_match_the_standard_sort_at_every_length() {
        let mut state = 0x9e37_79b9_u32;
        for len in 0..=20 {
            for _ in 0..50 {
                let mut values: Vec<u32> = (0..len)
                    .map(|_| {
                        state ^= state << 13;
                        state ^= state >> 17;
                        state ^= state << 5;
                        state % 12
                    })
                    .collect();
                let mut expected = values.clone();
                expected.sort_unstable();
                sort_short(&mut values);
                assert_eq!(values, expected);
            }
        }
    }

    /// More than six neighbours per vertex on average (every triangle of 24 points on the
    /// moment curve, no three of them collinear: 23 each) outgrow the ring list's first
    /// allocation; the rings must still be every vertex's distinct neighbours.
    #[test]
    fn rings_longer_than_six_per_vertex_are_complete() {
        let n = 24u32;
        let positions: Vec<Vec3> = (0..n)
            .map(|i| {
                let t = i as f32 / n as f32;
                Vec3::new(t, t * t, t * t * t)
            })
            .collect();
        let mut indices = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                for c in b + 1..n {
                    indices.extend([a, b, c]);
                }
            }
        }
        let mesh = SurfaceMesh::new(&positions, &indices).expect("valid mesh");
        assert_eq!(mesh.face_count(), indices.len() / 3);
        for v in 0..n as usize {
            let others: Vec<u32> = (0..n).filter(|&w| w as usize != v).collect();
            assert_eq!(mesh.neighbors(v), &others[..], "ring of vertex {v}");
            assert!(
                mesh.boundary_vertices()[v],
                "vertex {v} is on non-manifold edges"
            );
        }
    }

    /// Every chunk's faces, in the order [`SurfaceMesh::for_each_chunk_face`] gives them.
    fn faces_per_chunk(mesh: &SurfaceMesh) -> Vec<Vec<[u32; 3]>> {
        (0..mesh.vertex_count().div_ceil(VERTEX_CHUNK))
            .map(|chunk| {
                let mut faces = Vec::new();
                mesh.for_each_chunk_face(chunk, |f| faces.push(f));
                faces
            })
            .collect()
    }

    /// A jittered cylinder of three chunks with its rims, a hole, a fin (a third face on an
    /// interior edge), a flipped face and a repeated one (two faces of one corner with the
    /// same second corner), a fan of 300 faces (a ring too long for a byte) and every
    /// triangle of 24 points (23 faces per corner pair).
    fn awkward_surface() -> (Vec<Vec3>, Vec<u32>) {
        let (mut positions, cylinder) = crate::shapes::holed_cylinder(11);
        let mut indices: Vec<u32> = cylinder
            .chunks_exact(3)
            .enumerate()
            .flat_map(|(t, f)| match t {
                70_000 => vec![f[0], f[2], f[1]],
                90_000 => [f, f].concat(),
                _ => f.to_vec(),
            })
            .collect();
        let (a, b) = (indices[3 * 50_000], indices[3 * 50_000 + 1]);
        positions.push(Vec3::ZERO);
        indices.extend([a, b, positions.len() as u32 - 1]);
        let centre = positions.len() as u32;
        positions.push(Vec3::new(2.0, 0.0, 0.0));
        for k in 0..300 {
            let angle = std::f32::consts::TAU * k as f32 / 300.0;
            positions.push(Vec3::new(2.0, angle.cos(), angle.sin()));
            indices.extend([centre, centre + 1 + k, centre + 1 + (k + 1) % 300]);
        }
        let first = positions.len() as u32;
        for i in 0..24 {
            let t = i as f32 / 24.0;
            positions.push(Vec3::new(-2.0 + t, t * t, t * t * t));
        }
        for a in 0..24 {
            for b in a + 1..24 {
                for c in b + 1..24 {
                    indices.extend([first + a, first + b, first + c]);
                }
            }
        }
        (positions, indices)
    }

    #[test]
    fn faces_read_back_from_the_rings_are_the_face_list() {
        let (positions, indices) = awkward_surface();
        let mesh = SurfaceMesh::new(&positions, &indices).expect("valid mesh");
        assert!(mesh.vertex_count() > 2 * VERTEX_CHUNK);
        let expected = faces_per_chunk(&mesh);
        let mut consumed = mesh.clone();
        consumed.read_faces_from_rings();
        assert!(consumed.faces.is_empty());
        assert_eq!(faces_per_chunk(&consumed), expected);
        // Listed are exactly the faces of the corners whose ring is too long for a byte or
        // which start two faces with the same second corner (the 24 points' lowest corner
        // starts 253 faces, with 23 second corners).
        let must_list: Vec<[u32; 3]> = mesh
            .faces()
            .chunk_by(|a, b| a[0] == b[0])
            .filter(|run| {
                let mut seconds: Vec<u32> = run.iter().map(|f| f[1]).collect();
                seconds.sort_unstable();
                seconds.dedup();
                mesh.neighbors(run[0][0] as usize).len() >= 255 || seconds.len() < run.len()
            })
            .flatten()
            .copied()
            .collect();
        let fans = consumed.fan_faces.as_ref().expect("read back");
        assert!(
            must_list.len() >= 253,
            "{} faces must be listed",
            must_list.len()
        );
        assert_eq!(fans.listed, must_list);
        assert_eq!(fans.third.len(), consumed.neighbors.len());
        // The face list is the only record of the input's winding: read back, it is the same.
        let mut faces: Vec<[u32; 3]> = expected.into_iter().flatten().collect();
        faces.sort_unstable();
        faces.dedup();
        let mut list = mesh.faces().to_vec();
        list.sort_unstable();
        list.dedup();
        assert_eq!(faces, list);

        // A corner of 300 faces, lowest of them all (below 32,768 vertices the input's order
        // is kept): too long a ring for a byte, so its faces are listed.
        let fan_positions: Vec<Vec3> = std::iter::once(Vec3::ZERO)
            .chain((0..300).map(|k| {
                let angle = std::f32::consts::TAU * k as f32 / 300.0;
                Vec3::new(angle.cos(), angle.sin(), 0.1)
            }))
            .collect();
        let fan: Vec<u32> = (0..300)
            .flat_map(|k| [0, 1 + k, 1 + (k + 1) % 300])
            .collect();
        let mesh = SurfaceMesh::new(&fan_positions, &fan).expect("valid fan");
        let expected = faces_per_chunk(&mesh);
        let mut consumed = mesh.clone();
        consumed.read_faces_from_rings();
        assert_eq!(faces_per_chunk(&consumed), expected);
        assert_eq!(
            consumed.fan_faces.as_ref().map(|f| f.listed.len()),
            Some(300)
        );
    }

    /// The faces' order comes from the surface: reordered and rotated triangles give the
    /// same face list and the same curvature bits.
    #[test]
    fn the_order_of_the_input_triangles_does_not_matter() {
        let (positions, indices) = awkward_surface();
        let mut state = crate::shapes::SplitMix64::new(5);
        let mut triangles: Vec<[u32; 3]> = indices
            .chunks_exact(3)
            .map(|t| {
                let turn = (state.next_u64() % 3) as usize;
                [t[turn], t[(turn + 1) % 3], t[(turn + 2) % 3]]
            })
            .collect();
        for i in (1..triangles.len()).rev() {
            triangles.swap(i, (state.next_u64() % (i as u64 + 1)) as usize);
        }
        let shuffled: Vec<u32> = triangles.into_iter().flatten().collect();
        let (a, b) = (
            SurfaceMesh::new(&positions, &indices).expect("valid mesh"),
            SurfaceMesh::new(&positions, &shuffled).expect("valid mesh"),
        );
        assert_eq!(a.faces(), b.faces());
        assert!(
            a.faces().iter().all(|f| f[0] < f[1] && f[0] < f[2]),
            "each face starts at its lowest corner"
        );
        let bits = |m: &SurfaceMesh| {
            let c = m.curvature_values(crate::CurvatureMethod::Smoothed);
            c.mean.iter().map(|h| h.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b));
    }

    /// The weld that takes the input's buffers builds the same surface as the one that
    /// borrows them, welded seams and dropped faces included.
    #[test]
    fn a_surface_from_taken_buffers_is_the_same() {
        let (positions, indices) = awkward_surface();
        // As a soup: every triangle's corners repeated, welded back.
        let soup: Vec<Vec3> = indices.iter().map(|&i| positions[i as usize]).collect();
        let soup_indices: Vec<u32> = (0..soup.len() as u32).collect();
        let borrowed = SurfaceMesh::new(&soup, &soup_indices).expect("valid mesh");
        let taken = SurfaceMesh::from_buffers(soup, soup_indices, WeldOptions::default())
            .expect("valid mesh");
        assert_eq!(taken.faces(), borrowed.faces());
        assert_eq!(taken.original_to_surface(), borrowed.original_to_surface());
        assert_eq!(taken.positions, borrowed.positions);
        assert_eq!(taken.dropped_face_count(), borrowed.dropped_face_count());
        let bits = |m: SurfaceMesh| {
            let c = m.into_curvature_values(crate::CurvatureMethod::Smoothed);
            c.mean.iter().map(|h| h.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(bits(taken), bits(borrowed));
        assert!(matches!(
            SurfaceMesh::from_buffers(vec![Vec3::ZERO; 3], vec![0, 1, 1], WeldOptions::default()),
            Err(GeometryError::AllTrianglesDegenerate { triangles: 1 })
        ));
    }
}
