//! glTF files that carry the quantities as custom vertex attributes (`_CURVATURE`,
//! `_SALIENCY`: `FLOAT` `SCALAR`, values in `[0, 1]`; written by `xtoon bake`).
//!
//! To load them, the glTF plugin must know the attributes; then the analysis finds them in
//! the meshes and computes nothing:
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_xtoon::{XToonPlugin, gltf::xtoon_gltf_plugin};
//!
//! App::new().add_plugins((DefaultPlugins.set(xtoon_gltf_plugin()), XToonPlugin::default()));
//! ```

use bevy::gltf::GltfPlugin;

use crate::quantity::{Quantity, gltf_loader_key, vertex_attribute};

/// Registers the baked attributes with a [`GltfPlugin`].
pub trait GltfXToonAttributes {
    /// The plugin, also loading every quantity's glTF attribute (`_CURVATURE`, …) into its
    /// mesh vertex attribute ([`crate::material::ATTRIBUTE_CURVATURE`], …).
    fn with_xtoon_attributes(self) -> Self;
}

impl GltfXToonAttributes for GltfPlugin {
    fn with_xtoon_attributes(self) -> Self {
        Quantity::ALL.into_iter().fold(self, |plugin, q| {
            plugin.add_custom_vertex_attribute(gltf_loader_key(q), vertex_attribute(q))
        })
    }
}

/// `GltfPlugin::default()` with the baked attributes registered, for
/// `DefaultPlugins.set(xtoon_gltf_plugin())`.
pub fn xtoon_gltf_plugin() -> GltfPlugin {
    GltfPlugin::default().with_xtoon_attributes()
}

/// Whether `plugin` loads every baked attribute.
pub fn has_xtoon_attributes(plugin: &GltfPlugin) -> bool {
    let attributes = &plugin.custom_vertex_attributes;
    Quantity::ALL
        .into_iter()
        .all(|q| attributes.get(gltf_loader_key(q)).map(|a| a.id) == Some(vertex_attribute(q).id))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gltf_plugin_registration_is_detected() {
        assert!(!has_xtoon_attributes(&GltfPlugin::default()));
        assert!(has_xtoon_attributes(&xtoon_gltf_plugin()));
    }
}
