//! The Bevy side of the quantity table ([`xtoon_geometry::Quantity`]): each quantity's
//! mesh vertex attribute, built from the table's name and id, and which quantities a
//! mesh carries.

use bevy::mesh::{Mesh, MeshVertexAttribute};
use bevy::render::render_resource::VertexFormat;

pub use xtoon_geometry::{GeometryNeeds, Quantity, QuantityInfo};

/// The `Float32` mesh vertex attribute that holds `quantity`.
pub const fn vertex_attribute(quantity: Quantity) -> MeshVertexAttribute {
    let info = quantity.info();
    MeshVertexAttribute::new(
        info.vertex_attribute,
        info.vertex_attribute_id,
        VertexFormat::Float32,
    )
}

/// The key Bevy's glTF loader matches the quantity's custom attribute on: the name in the
/// file without its leading underscore (the loader strips it before the look-up).
pub fn gltf_loader_key(quantity: Quantity) -> &'static str {
    let name = quantity.info().gltf_attribute;
    name.strip_prefix('_').unwrap_or(name)
}

/// The quantities `mesh` carries as vertex attributes; none if its data left the main
/// world.
pub fn present_in(mesh: &Mesh) -> GeometryNeeds {
    Quantity::ALL
        .into_iter()
        .filter(|q| {
            mesh.try_contains_attribute(vertex_attribute(*q))
                .unwrap_or(false)
        })
        .collect()
}
