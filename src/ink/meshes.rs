//! The meshes that draw a mesh's ink lines, built off the main thread from a copy of its
//! vertex data: the silhouette hull (the mesh with welded outline normals) and the
//! feature-edge quads. No ECS here: [`InkSource::from_mesh`] copies, [`build_ink_meshes`]
//! builds.

use bevy::{
    asset::RenderAssetUsages,
    mesh::{
        Indices, Mesh, MeshAccessError, PrimitiveTopology, VertexAttributeValues,
        morph::MorphAttributes,
    },
};
use xtoon_geometry::{
    FeatureEdgeOptions, GeometryError, SurfaceMesh, feature_edges, outline_normals,
};

use std::hash::{Hash, Hasher};

use super::material::ATTRIBUTE_INK;
use crate::material::ATTRIBUTE_CURVATURE;

/// Why a mesh gets no ink lines.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InkMeshError {
    /// Lines are drawn on triangle lists only.
    #[error("ink lines need a triangle list, the mesh is a {0:?}")]
    NotTriangles(PrimitiveTopology),
    /// The mesh has no `Float32x3` positions.
    #[error("ink lines need Float32x3 positions")]
    NoPositions,
    /// The mesh keeps no vertex data in the main world (`RenderAssetUsages::RENDER_WORLD`).
    #[error("the mesh keeps no main-world vertex data (RenderAssetUsages::RENDER_WORLD only)")]
    Extracted,
    /// The geometry cannot be welded (NaN positions, no triangles, bad indices, …).
    #[error(transparent)]
    Geometry(#[from] GeometryError),
}

/// What the ink meshes copy from a source mesh.
#[derive(Clone, Debug, Default)]
pub struct InkSource {
    positions: Vec<[f32; 3]>,
    indices: Option<Vec<u32>>,
    joint_indices: Option<VertexAttributeValues>,
    joint_weights: Option<VertexAttributeValues>,
    curvature: Option<Vec<f32>>,
    morph_targets: Option<Vec<MorphAttributes>>,
    morph_target_names: Option<Vec<String>>,
}

impl InkSource {
    /// Copies what the ink meshes need from `mesh` (its main-world data).
    pub fn from_mesh(mesh: &Mesh) -> Result<InkSource, InkMeshError> {
        if mesh.primitive_topology() != PrimitiveTopology::TriangleList {
            return Err(InkMeshError::NotTriangles(mesh.primitive_topology()));
        }
        let positions = match mesh.try_attribute_option(Mesh::ATTRIBUTE_POSITION) {
            Ok(Some(VertexAttributeValues::Float32x3(positions))) => positions,
            Err(MeshAccessError::ExtractedToRenderWorld) => return Err(InkMeshError::Extracted),
            _ => return Err(InkMeshError::NoPositions),
        };
        let indices = mesh
            .try_indices()
            .ok()
            .map(|indices| indices.iter().map(|i| i as u32).collect());
        let copy = |attribute| mesh.try_attribute_option(attribute).ok().flatten().cloned();
        let curvature = match copy(ATTRIBUTE_CURVATURE) {
            Some(VertexAttributeValues::Float32(values)) => Some(values),
            _ => None,
        };
        Ok(InkSource {
            positions: positions.clone(),
            indices,
            joint_indices: copy(Mesh::ATTRIBUTE_JOINT_INDEX),
            joint_weights: copy(Mesh::ATTRIBUTE_JOINT_WEIGHT),
            curvature,
            morph_targets: mesh.try_morph_targets().ok().cloned(),
            morph_target_names: mesh
                .try_morph_target_names()
                .ok()
                .flatten()
                .map(<[String]>::to_vec),
        })
    }
}

impl InkSource {
    /// This copy without the source's curvature: for lines whose width does not follow it,
    /// so that curvature arriving later changes nothing the ink meshes are built from.
    pub fn without_curvature(mut self) -> InkSource {
        self.curvature = None;
        self
    }

    /// A hash of everything the ink meshes are built from. A change to the source mesh
    /// that leaves it equal (new normals, UVs, or the analysis adding saliency) needs no
    /// rebuild.
    pub fn fingerprint(&self) -> u64 {
        fn floats(hasher: &mut impl Hasher, values: impl IntoIterator<Item = f32>) {
            for value in values {
                hasher.write_u32(value.to_bits());
            }
        }
        let mut hasher = std::hash::DefaultHasher::new();
        floats(&mut hasher, self.positions.iter().flatten().copied());
        self.indices.hash(&mut hasher);
        for attribute in [&self.joint_indices, &self.joint_weights] {
            attribute.as_ref().map(|a| a.get_bytes()).hash(&mut hasher);
        }
        self.curvature.is_some().hash(&mut hasher);
        floats(&mut hasher, self.curvature.iter().flatten().copied());
        self.morph_targets.is_some().hash(&mut hasher);
        for target in self.morph_targets.iter().flatten() {
            let [p, n, t] = [target.position, target.normal, target.tangent];
            floats(&mut hasher, [p, n, t].iter().flat_map(|v| v.to_array()));
        }
        self.morph_target_names.hash(&mut hasher);
        hasher.finish()
    }
}

/// The ink meshes of one source mesh.
#[derive(Debug)]
pub struct InkMeshes {
    /// The source's triangles with [`ATTRIBUTE_INK`] = welded outline normal.
    pub hull: Mesh,
    /// One quad per feature edge, `None` when no edges were asked for or none were found.
    pub edges: Option<Mesh>,
}

/// Builds the silhouette hull and, with `edges`, the feature-edge quads of `source`. Both keep
/// the source's skinning, curvature and morph targets, so they move and widen with it.
pub fn build_ink_meshes(
    source: &InkSource,
    edges: Option<FeatureEdgeOptions>,
) -> Result<InkMeshes, InkMeshError> {
    let positions: Vec<bevy::math::Vec3> = source
        .positions
        .iter()
        .map(|p| bevy::math::Vec3::from_array(*p))
        .collect();
    let indices: Vec<u32> = match &source.indices {
        Some(indices) => indices.clone(),
        None => (0..positions.len() as u32).collect(),
    };
    let surface = SurfaceMesh::new(&positions, &indices)?;
    let normals = outline_normals(&surface);

    let mut hull = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    );
    hull.insert_attribute(Mesh::ATTRIBUTE_POSITION, source.positions.clone());
    hull.insert_attribute(
        ATTRIBUTE_INK,
        normals
            .iter()
            .map(|n| [n.x, n.y, n.z, 0.0])
            .collect::<Vec<[f32; 4]>>(),
    );
    let all: Vec<u32> = (0..positions.len() as u32).collect();
    copy_vertex_data(source, &all, &mut hull);
    hull.insert_indices(Indices::U32(indices));

    let edges = match edges {
        Some(options) => {
            let found = feature_edges(&surface, options);
            (!found.is_empty()).then(|| edge_quads(source, &found))
        }
        None => None,
    };
    Ok(InkMeshes { hull, edges })
}

/// Four vertices per edge (each endpoint on both sides of the line) and two triangles.
fn edge_quads(source: &InkSource, edges: &[[u32; 2]]) -> Mesh {
    let mut positions = Vec::with_capacity(edges.len() * 4);
    let mut ink = Vec::with_capacity(edges.len() * 4);
    let mut corners = Vec::with_capacity(edges.len() * 4);
    let mut indices = Vec::with_capacity(edges.len() * 6);
    for &[a, b] in edges {
        let (pa, pb) = (
            bevy::math::Vec3::from_array(source.positions[a as usize]),
            bevy::math::Vec3::from_array(source.positions[b as usize]),
        );
        let base = positions.len() as u32;
        // Seen from B the line's sides swap, so B's +1 lies beside A's −1: going round the
        // quad, A+ A− B+ B−.
        for (at, from, to, side) in [
            (a, pa, pb, 1.0),
            (a, pa, pb, -1.0),
            (b, pb, pa, 1.0),
            (b, pb, pa, -1.0),
        ] {
            positions.push(from.to_array());
            let along = to - from;
            ink.push([along.x, along.y, along.z, side]);
            corners.push(at);
        }
        indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_POSITION, positions);
    mesh.insert_attribute(ATTRIBUTE_INK, ink);
    copy_vertex_data(source, &corners, &mut mesh);
    mesh.insert_indices(Indices::U32(indices));
    mesh
}

/// Gives `mesh` (whose vertex i stands for source vertex `from[i]`) the source's skinning,
/// curvature and morph-target positions.
fn copy_vertex_data(source: &InkSource, from: &[u32], mesh: &mut Mesh) {
    let skin = source
        .joint_indices
        .as_ref()
        .and_then(|j| gather(j, from))
        .zip(source.joint_weights.as_ref().and_then(|w| gather(w, from)));
    if let Some((joints, weights)) = skin {
        mesh.insert_attribute(Mesh::ATTRIBUTE_JOINT_INDEX, joints);
        mesh.insert_attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT, weights);
    }
    if let Some(curvature) = &source.curvature {
        mesh.insert_attribute(
            ATTRIBUTE_CURVATURE,
            from.iter()
                .map(|&v| curvature[v as usize])
                .collect::<Vec<f32>>(),
        );
    }
    if let Some(targets) = &source.morph_targets {
        let count = source.positions.len();
        if count > 0 && targets.len() % count == 0 {
            let layers = targets.len() / count;
            let mut gathered = Vec::with_capacity(layers * from.len());
            for layer in 0..layers {
                let layer = &targets[layer * count..(layer + 1) * count];
                gathered.extend(from.iter().map(|&v| layer[v as usize]));
            }
            mesh.set_morph_targets(gathered);
            if let Some(names) = &source.morph_target_names {
                mesh.set_morph_target_names(names.clone());
            }
        }
    }
}

/// `values[from[i]]` for every i, for the vertex formats skinning uses.
fn gather(values: &VertexAttributeValues, from: &[u32]) -> Option<VertexAttributeValues> {
    fn pick<T: Copy>(values: &[T], from: &[u32]) -> Option<Vec<T>> {
        from.iter()
            .map(|&v| values.get(v as usize).copied())
            .collect()
    }
    Some(match values {
        VertexAttributeValues::Uint16x4(v) => VertexAttributeValues::Uint16x4(pick(v, from)?),
        VertexAttributeValues::Float32x4(v) => VertexAttributeValues::Float32x4(pick(v, from)?),
        VertexAttributeValues::Unorm8x4(v) => VertexAttributeValues::Unorm8x4(pick(v, from)?),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::math::primitives::{Cuboid, Sphere};
    use bevy::mesh::{MeshBuilder, Meshable};

    #[test]
    fn a_split_cube_gets_a_welded_hull_and_twelve_edge_quads() {
        let cube = Cuboid::default().mesh().build();
        let source = InkSource::from_mesh(&cube).unwrap();
        let built = build_ink_meshes(&source, Some(FeatureEdgeOptions::default())).unwrap();
        assert_eq!(built.hull.count_vertices(), cube.count_vertices());
        let Some(VertexAttributeValues::Float32x4(ink)) = built.hull.attribute(ATTRIBUTE_INK)
        else {
            panic!("the hull has no ink attribute");
        };
        let Some(VertexAttributeValues::Float32x3(positions)) =
            cube.attribute(Mesh::ATTRIBUTE_POSITION)
        else {
            unreachable!()
        };
        // Every corner's three copies share one diagonal normal.
        for (p, n) in positions.iter().zip(ink) {
            let diagonal = bevy::math::Vec3::from_array(*p).normalize();
            let normal = bevy::math::Vec3::new(n[0], n[1], n[2]);
            assert!(normal.dot(diagonal) > 0.999, "{normal} at {p:?}");
        }
        let edges = built.edges.expect("a cube has creases");
        assert_eq!(edges.count_vertices(), 12 * 4);
    }

    #[test]
    fn a_sphere_has_no_edges_and_bad_input_is_an_error() {
        let sphere = Sphere::new(1.0).mesh().uv(32, 16);
        let source = InkSource::from_mesh(&sphere).unwrap();
        let built = build_ink_meshes(&source, Some(FeatureEdgeOptions::default())).unwrap();
        assert!(built.edges.is_none());

        let mut broken = Cuboid::default().mesh().build();
        if let Some(VertexAttributeValues::Float32x3(p)) =
            broken.attribute_mut(Mesh::ATTRIBUTE_POSITION)
        {
            p.iter_mut().for_each(|p| *p = [f32::NAN; 3]);
        }
        let source = InkSource::from_mesh(&broken).unwrap();
        assert!(matches!(
            build_ink_meshes(&source, None),
            Err(InkMeshError::Geometry(_))
        ));
        let lines = Mesh::new(PrimitiveTopology::LineList, RenderAssetUsages::default());
        assert!(matches!(
            InkSource::from_mesh(&lines),
            Err(InkMeshError::NotTriangles(PrimitiveTopology::LineList))
        ));
    }
}
