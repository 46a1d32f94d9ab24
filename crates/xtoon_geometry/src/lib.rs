//! Per-vertex differential geometry of triangle meshes: curvature and mesh saliency, the
//! geometry behind bevy_xtoon's third tone axis.
//!
//! This crate needs no Bevy and no ECS (its math is `glam`, its parallelism `rayon`, its
//! SIMD `wide`), so it builds and tests in a few minutes and can be reused on its own. With
//! the `io` feature, [`io`] reads OBJ, PLY, STL and glTF files. The entry point is
//! [`SurfaceMesh`]: it validates the input, welds coincident positions (UV seams, triangle
//! soups), drops degenerate triangles and works in coordinates normalised to the mesh's own
//! scale. Estimators then run on the welded surface, and [`SurfaceMesh::scatter`] maps
//! per-surface-vertex results back to every original vertex.
//!
//! ```
//! use xtoon_geometry::{CurvatureMethod, SurfaceMesh, shapes};
//!
//! let sphere = shapes::uv_sphere(2.0, 48, 24);
//! let mesh = SurfaceMesh::new(&sphere.positions, &sphere.indices).unwrap();
//! let curvature = mesh.curvature(CurvatureMethod::default());
//! let mean = mesh.scatter(&curvature.mean);
//! assert!((mean[100] - 0.5).abs() < 0.01); // a sphere of radius r has H = 1/r
//! ```

pub mod compare;
mod curvature;
#[cfg(feature = "io")]
pub mod io;
mod lines;
mod mesh;
mod normalize;
mod quantity;
mod saliency;
pub mod shapes;

pub use curvature::{Curvature, CurvatureMethod};
pub use lines::{FeatureEdgeOptions, feature_edges, outline_normals};
pub use mesh::{GeometryError, SurfaceMesh, WeldOptions};
pub use normalize::{CurvatureNormalization, normalize_curvature};
pub use quantity::{
    AnalysisOptions, AnalyzeError, GeometryAttributes, GeometryNeeds, Quantity, QuantityInfo,
    analyze_geometry, analyze_geometry_cancellable,
};
pub use saliency::*;
