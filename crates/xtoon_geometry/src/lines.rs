//! What ink lines need from a mesh: normals that do not split at seams (to extrude a
//! silhouette hull without tearing it) and the edges where the surface folds (creases) or
//! ends (boundaries).
//!
//! Both are read off the welded [`SurfaceMesh`], so a glTF mesh whose vertices are split at
//! UV seams or hard edges gives one normal per position and one edge per fold, not two.

use glam::{DVec3, Vec3};
use rustc_hash::FxHashMap;

use crate::SurfaceMesh;

/// Per input vertex (length: [`SurfaceMesh::original_vertex_count`]), the unit normal of its
/// welded position: every copy of a split vertex gets the same normal, the weighted mean of
/// the normals of all faces around the position (the weights of [`SurfaceMesh::normals`]).
///
/// Extruding a silhouette hull along these keeps it closed where the mesh's own normals
/// split (a cube's corners, a UV sphere's seam). Isolated vertices get the zero vector;
/// whoever extrudes must leave them in place.
pub fn outline_normals(mesh: &SurfaceMesh) -> Vec<Vec3> {
    mesh.scatter(mesh.normals())
}

/// Which edges [`feature_edges`] returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureEdgeOptions {
    /// An edge between two faces is a crease when their normals differ by more than this
    /// angle, in radians. Clamped to `[0, π]`: 0 makes every edge between non-coplanar
    /// faces a crease, π none.
    pub crease_angle: f32,
    /// Also return boundary edges (edges of one face only: where an open surface ends).
    pub boundaries: bool,
    /// Edges come in connected runs (edges sharing a vertex); runs of fewer edges than this
    /// are dropped. A cube's twelve edges are one run and a rim is a long one, while the
    /// folds of a noisy scan are mostly single edges, which would ink as specks.
    pub min_run: usize,
}

impl Default for FeatureEdgeOptions {
    /// Creases sharper than 40° and boundaries, in runs of 3 edges or more.
    fn default() -> Self {
        FeatureEdgeOptions {
            crease_angle: 40f32.to_radians(),
            boundaries: true,
            min_run: 3,
        }
    }
}

/// The mesh's feature edges: creases, where the two faces of an edge meet at more than
/// [`FeatureEdgeOptions::crease_angle`]; non-manifold edges (three or more faces), which
/// are where separate sheets meet; and, if asked, boundary edges.
///
/// Runs of connected edges shorter than [`FeatureEdgeOptions::min_run`] are left out. Each
/// welded edge appears once, as two *input* vertex indices: for each welded position, the
/// lowest input vertex that has it. Edges of dropped (degenerate) faces do not count.
/// The order is deterministic: by face, then by the face's edges.
///
/// Dihedral angles are measured between face normals, so a mesh whose faces are not
/// consistently wound reads as folded at every edge where the winding flips.
pub fn feature_edges(mesh: &SurfaceMesh, options: FeatureEdgeOptions) -> Vec<[u32; 2]> {
    let positions = mesh.normalized_positions();
    let faces = mesh.faces();
    let face_normal = |face: &[u32; 3]| -> DVec3 {
        let [a, b, c] = face.map(|v| positions[v as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    };
    struct EdgeFaces {
        /// The first face's index, then the order in which the edge was first seen.
        first_face: u32,
        order: u32,
        count: u32,
        folded: bool,
    }
    let crease_angle = if options.crease_angle.is_nan() {
        0.0
    } else {
        options.crease_angle.clamp(0.0, std::f32::consts::PI)
    };
    // Normals closer than the angle: their dot product is above its cosine.
    let cos_limit = f64::from(crease_angle).cos().min(1.0 - 1e-9);
    let mut edges: FxHashMap<(u32, u32), EdgeFaces> = FxHashMap::default();
    edges.reserve(faces.len() * 3 / 2);
    let mut normals = Vec::with_capacity(faces.len());
    for (f, face) in faces.iter().enumerate() {
        let normal = face_normal(face);
        normals.push(normal);
        for corner in 0..3 {
            let (a, b) = (face[corner], face[(corner + 1) % 3]);
            let key = (a.min(b), a.max(b));
            let next_order = edges.len() as u32;
            let entry = edges.entry(key).or_insert(EdgeFaces {
                first_face: f as u32,
                order: next_order,
                count: 0,
                folded: false,
            });
            entry.count += 1;
            if entry.count >= 2 {
                let first = normals[entry.first_face as usize];
                if first.dot(normal) < cos_limit {
                    entry.folded = true;
                }
            }
        }
    }
    let mut kept: Vec<(u32, [u32; 2])> = edges
        .into_iter()
        .filter(|(_, e)| match e.count {
            1 => options.boundaries,
            2 => e.folded,
            _ => true,
        })
        .map(|((a, b), e)| (e.order, [a, b]))
        .collect();
    kept.sort_unstable_by_key(|(order, _)| *order);
    let mut runs = RunSizes::of(mesh.vertex_count(), kept.iter().map(|(_, edge)| *edge));
    let representative = first_input_vertex(mesh);
    kept.into_iter()
        .filter(|(_, [a, _])| runs.size(*a) >= options.min_run)
        .map(|(_, [a, b])| [representative[a as usize], representative[b as usize]])
        .collect()
}

/// The number of edges in each connected run of edges (union–find over their vertices).
struct RunSizes {
    parent: Vec<u32>,
    edges: Vec<usize>,
}

impl RunSizes {
    fn of(vertex_count: usize, edges: impl Iterator<Item = [u32; 2]>) -> Self {
        let mut runs = RunSizes {
            parent: (0..vertex_count as u32).collect(),
            edges: vec![0; vertex_count],
        };
        let edges: Vec<[u32; 2]> = edges.collect();
        for &[a, b] in &edges {
            let (ra, rb) = (runs.root(a), runs.root(b));
            if ra != rb {
                runs.parent[ra as usize] = rb;
            }
        }
        for &[a, _] in &edges {
            let root = runs.root(a);
            runs.edges[root as usize] += 1;
        }
        runs
    }

    fn root(&mut self, mut v: u32) -> u32 {
        while self.parent[v as usize] != v {
            // Path halving keeps the trees flat.
            let grandparent = self.parent[self.parent[v as usize] as usize];
            self.parent[v as usize] = grandparent;
            v = grandparent;
        }
        v
    }

    /// Edges in the run through vertex `v`.
    fn size(&mut self, v: u32) -> usize {
        let root = self.root(v);
        self.edges[root as usize]
    }
}

/// For each surface vertex, the lowest input vertex welded into it.
fn first_input_vertex(mesh: &SurfaceMesh) -> Vec<u32> {
    let mut first = vec![u32::MAX; mesh.vertex_count()];
    for (input, &surface) in mesh.original_to_surface().iter().enumerate() {
        let slot = &mut first[surface as usize];
        *slot = (*slot).min(input as u32);
    }
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube of 24 vertices (4 per face, as Bevy's `Cuboid` builds it: split at
    /// every edge) and 12 triangles, wound outwards.
    fn split_cube() -> (Vec<Vec3>, Vec<u32>) {
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let n =
                    Vec3::from_array(std::array::from_fn(|i| if i == axis { sign } else { 0.0 }));
                let u = Vec3::from_array(std::array::from_fn(|i| {
                    if i == (axis + 1) % 3 { 1.0 } else { 0.0 }
                }));
                let v = n.cross(u);
                let base = positions.len() as u32;
                for (du, dv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    positions.push((n + u * du + v * dv) * 0.5);
                }
                indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            }
        }
        (positions, indices)
    }

    #[test]
    fn a_split_cube_has_its_twelve_edges_and_not_its_face_diagonals() {
        let (positions, indices) = split_cube();
        let mesh = SurfaceMesh::new(&positions, &indices).unwrap();
        let edges = feature_edges(&mesh, FeatureEdgeOptions::default());
        assert_eq!(edges.len(), 12, "{edges:?}");
        for [a, b] in edges {
            let (pa, pb) = (positions[a as usize], positions[b as usize]);
            // A cube edge: the endpoints differ in exactly one coordinate.
            let differing = (0..3).filter(|&i| (pa[i] - pb[i]).abs() > 1e-6).count();
            assert_eq!(differing, 1, "{pa} – {pb} is not a cube edge");
        }
    }

    #[test]
    fn the_crease_angle_separates_the_cube_edges() {
        let (positions, indices) = split_cube();
        let mesh = SurfaceMesh::new(&positions, &indices).unwrap();
        let at = |degrees: f32| {
            feature_edges(
                &mesh,
                FeatureEdgeOptions {
                    crease_angle: degrees.to_radians(),
                    ..FeatureEdgeOptions::default()
                },
            )
            .len()
        };
        assert_eq!(at(89.0), 12);
        assert_eq!(at(91.0), 0);
        // Zero counts every fold, not the flat diagonals; NaN reads as zero.
        assert_eq!(at(0.0), 12);
        assert_eq!(at(f32::NAN), 12);
    }

    #[test]
    fn a_smooth_sphere_has_no_creases_and_its_split_normals_weld() {
        let sphere = crate::shapes::uv_sphere(1.0, 48, 24);
        let mesh = SurfaceMesh::new(&sphere.positions, &sphere.indices).unwrap();
        assert!(feature_edges(&mesh, FeatureEdgeOptions::default()).is_empty());
        let normals = outline_normals(&mesh);
        assert_eq!(normals.len(), sphere.positions.len());
        for (p, n) in sphere.positions.iter().zip(&normals) {
            let radial = p.normalize();
            assert!(n.dot(radial) > 0.995, "normal {n} at {p}");
        }
    }

    #[test]
    fn boundaries_are_optional_and_non_manifold_edges_count() {
        // Two triangles sharing an edge in one plane: four boundary edges, no crease.
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.5, 0.5, 1.0),
        ];
        let sheet = [0, 1, 2, 2, 1, 3];
        let mesh = SurfaceMesh::new(&positions, &sheet).unwrap();
        let with = FeatureEdgeOptions::default();
        let without = FeatureEdgeOptions {
            boundaries: false,
            ..with
        };
        assert_eq!(feature_edges(&mesh, with).len(), 4);
        assert!(feature_edges(&mesh, without).is_empty());
        // A third face on the shared edge makes it non-manifold: a run of one edge, kept
        // only when single edges are asked for.
        let fin = [0, 1, 2, 2, 1, 3, 1, 2, 4];
        let mesh = SurfaceMesh::new(&positions, &fin).unwrap();
        assert!(feature_edges(&mesh, without).is_empty());
        let single = FeatureEdgeOptions {
            min_run: 1,
            ..without
        };
        assert_eq!(feature_edges(&mesh, single), vec![[1, 2]]);
    }

    #[test]
    fn runs_shorter_than_the_minimum_are_dropped() {
        // A flat 5 × 5 grid with its middle vertex pulled up into a spike: the folds around
        // the spike are one connected run.
        let n = 5u32;
        let mut positions: Vec<Vec3> = (0..n * n)
            .map(|i| Vec3::new((i % n) as f32, (i / n) as f32, 0.0))
            .collect();
        positions[12].z = 3.0;
        let mut indices = Vec::new();
        for y in 0..n - 1 {
            for x in 0..n - 1 {
                let v = y * n + x;
                indices.extend([v, v + 1, v + n + 1, v, v + n + 1, v + n]);
            }
        }
        let mesh = SurfaceMesh::new(&positions, &indices).unwrap();
        let inner = FeatureEdgeOptions {
            boundaries: false,
            ..FeatureEdgeOptions::default()
        };
        let run = feature_edges(&mesh, inner).len();
        assert!(run >= 3, "the spike's folds: {run}");
        let longer = FeatureEdgeOptions {
            min_run: run + 1,
            ..inner
        };
        assert!(feature_edges(&mesh, longer).is_empty());
        // A split cube's twelve edges are one run.
        let (positions, indices) = split_cube();
        let mesh = SurfaceMesh::new(&positions, &indices).unwrap();
        let at = |min_run| {
            feature_edges(
                &mesh,
                FeatureEdgeOptions {
                    min_run,
                    ..FeatureEdgeOptions::default()
                },
            )
            .len()
        };
        assert_eq!((at(12), at(13)), (12, 0));
    }
}
