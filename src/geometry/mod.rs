//! Per-vertex differential geometry of triangle meshes: curvature and mesh saliency.
//!
//! This module depends on `glam` and `rayon` only (no ECS, no Bevy types), so it can be
//! tested and reused on its own. The entry point is [`SurfaceMesh`]: it validates the input,
//! welds coincident positions (UV seams, triangle soups), drops degenerate triangles and works
//! in coordinates normalised to the mesh's own scale. Estimators then run on the welded
//! surface, and [`SurfaceMesh::scatter`] maps per-surface-vertex results back to every
//! original vertex.
//!
//! ```
//! use bevy_xtoon::geometry::{CurvatureMethod, SurfaceMesh, shapes};
//!
//! let sphere = shapes::uv_sphere(2.0, 48, 24);
//! let mesh = SurfaceMesh::new(&sphere.positions, &sphere.indices).unwrap();
//! let curvature = mesh.curvature(CurvatureMethod::default());
//! let mean = mesh.scatter(&curvature.mean);
//! assert!((mean[100] - 0.5).abs() < 0.01); // a sphere of radius r has H = 1/r
//! ```

mod curvature;
mod mesh;
mod normalize;
mod saliency;
pub mod shapes;

pub use curvature::{Curvature, CurvatureMethod};
pub use mesh::{GeometryError, SurfaceMesh, WeldOptions};
pub use normalize::{CurvatureNormalization, normalize_curvature};
pub use saliency::*;
