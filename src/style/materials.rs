//! Style materials shared by equal styles: [`MaterialKey`] and the [`StyleMaterials`]
//! cache; and [`AssetLookMaterials`], a style's material dressed in each mesh's own
//! `StandardMaterial`.

use bevy::platform::collections::HashMap;
use bevy::prelude::*;

use bevy::render::render_resource::encase::UniformBuffer;

use crate::material::{XToonMaterial, XToonMaterialKey};

/// Identifies everything that makes two [`XToonMaterial`]s render alike: the uniform
/// block as the GPU receives it, the pipeline key, the alpha mode (which picks the render
/// phase) and the textures. Deriving it from the encoded uniform means a field added to
/// the material cannot be forgotten here.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct MaterialKey {
    uniform: Vec<u8>,
    pipeline: XToonMaterialKey,
    alpha_mode: (u8, u32),
    /// Tone volume, then base colour, emissive, normal map and occlusion textures.
    textures: [Option<AssetId<Image>>; 5],
}

impl MaterialKey {
    /// The key of `material`.
    pub fn of(material: &XToonMaterial) -> MaterialKey {
        let mut uniform = UniformBuffer::new(Vec::<u8>::new());
        // Writing into a growable Vec cannot run out of room.
        uniform
            .write(&material.uniform())
            .expect("a uniform always encodes into a Vec");
        let alpha_mode = match material.alpha_mode {
            AlphaMode::Opaque => (0, 0),
            AlphaMode::Mask(cutoff) => (1, cutoff.to_bits()),
            AlphaMode::Blend => (2, 0),
            AlphaMode::Premultiplied => (3, 0),
            AlphaMode::AlphaToCoverage => (4, 0),
            AlphaMode::Add => (5, 0),
            AlphaMode::Multiply => (6, 0),
        };
        MaterialKey {
            uniform: uniform.into_inner(),
            pipeline: XToonMaterialKey::from(material),
            alpha_mode,
            textures: [
                Some(material.tone_volume.id()),
                material.base_color_texture.as_ref().map(Handle::id),
                material.emissive_texture.as_ref().map(Handle::id),
                material.normal_map_texture.as_ref().map(Handle::id),
                material.occlusion_texture.as_ref().map(Handle::id),
            ],
        }
    }
}

/// Materials made for styles, shared by every entity whose style produces the same
/// [`MaterialKey`]. Holds no strong handles: a material nobody uses is freed as usual.
#[derive(Resource, Default)]
pub struct StyleMaterials {
    by_key: HashMap<MaterialKey, AssetId<XToonMaterial>>,
    by_id: HashMap<AssetId<XToonMaterial>, MaterialKey>,
}

impl StyleMaterials {
    /// A handle to a material equal to `material`, adding it if there is none.
    pub fn get_or_add(
        &mut self,
        material: XToonMaterial,
        materials: &mut Assets<XToonMaterial>,
    ) -> Handle<XToonMaterial> {
        let key = MaterialKey::of(&material);
        if let Some(id) = self.by_key.get(&key)
            && let Some(handle) = materials.get_strong_handle(*id)
        {
            return handle;
        }
        let handle = materials.add(material);
        if let Some(old) = self.by_key.insert(key.clone(), handle.id()) {
            self.by_id.remove(&old);
        }
        self.by_id.insert(handle.id(), key);
        handle
    }

    /// Number of materials currently cached.
    pub fn len(&self) -> usize {
        self.by_key.len()
    }

    /// Whether no material is cached.
    pub fn is_empty(&self) -> bool {
        self.by_key.is_empty()
    }

    pub(super) fn forget(&mut self, id: AssetId<XToonMaterial>) {
        if let Some(key) = self.by_id.remove(&id) {
            self.by_key.remove(&key);
        }
    }
}

/// A style's material dressed in a mesh's own `StandardMaterial`
/// ([`XToonMaterial::with_standard_material`]), one per (style material, source material)
/// pair: 1,000 entities of one glTF share one material. Follows its source when that
/// changes at run time. Holds no strong handles, like [`StyleMaterials`].
#[derive(Resource, Default)]
pub struct AssetLookMaterials {
    by_pair: HashMap<(AssetId<XToonMaterial>, AssetId<StandardMaterial>), AssetId<XToonMaterial>>,
}

impl AssetLookMaterials {
    /// The material for `style` on a mesh whose own material is `source`. A source not
    /// loaded yet dresses it in `StandardMaterial::default()` until it is
    /// ([`AssetLookMaterials::refresh`]).
    pub fn get_or_add(
        &mut self,
        style: &Handle<XToonMaterial>,
        source: &Handle<StandardMaterial>,
        materials: &mut Assets<XToonMaterial>,
        standard: &Assets<StandardMaterial>,
    ) -> Handle<XToonMaterial> {
        let pair = (style.id(), source.id());
        if let Some(id) = self.by_pair.get(&pair)
            && let Some(handle) = materials.get_strong_handle(*id)
        {
            return handle;
        }
        let Some(style_material) = materials.get(style) else {
            return style.clone();
        };
        let fallback = StandardMaterial::default();
        let dressed =
            style_material.with_standard_material(standard.get(source).unwrap_or(&fallback));
        let handle = materials.add(dressed);
        self.by_pair.insert(pair, handle.id());
        handle
    }

    /// Dresses again every material made from `source`, which was loaded or changed.
    pub fn refresh(
        &self,
        source: AssetId<StandardMaterial>,
        materials: &mut Assets<XToonMaterial>,
        standard: &Assets<StandardMaterial>,
    ) {
        let Some(source_material) = standard.get(source) else {
            return;
        };
        for ((style, _), dressed) in self.by_pair.iter().filter(|((_, s), _)| *s == source) {
            let Some(style_material) = materials.get(*style) else {
                continue;
            };
            let updated = style_material.with_standard_material(source_material);
            if let Some(mut target) = materials.get_mut(*dressed) {
                *target = updated;
            }
        }
    }

    /// Number of dressed materials currently cached.
    pub fn len(&self) -> usize {
        self.by_pair.len()
    }

    /// Whether none is cached.
    pub fn is_empty(&self) -> bool {
        self.by_pair.is_empty()
    }

    pub(super) fn forget(&mut self, id: AssetId<XToonMaterial>) {
        self.by_pair
            .retain(|(style, _), dressed| *dressed != id && *style != id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{DepthRange, YAxis};

    #[test]
    fn materials_that_render_differently_have_different_keys() {
        let base = XToonMaterial::out_focusing(Handle::default(), DepthRange::default());
        assert_eq!(MaterialKey::of(&base), MaterialKey::of(&base.clone()));
        // Selects the pipeline (depth writes while blending), not the uniform.
        let no_depth_write = XToonMaterial {
            blend_depth_write: false,
            ..base.clone()
        };
        assert_ne!(MaterialKey::of(&base), MaterialKey::of(&no_depth_write));
        let other_axis = XToonMaterial {
            y_axis: YAxis::NDotV,
            ..base.clone()
        };
        assert_ne!(MaterialKey::of(&base), MaterialKey::of(&other_axis));
        let opaque = XToonMaterial {
            alpha_mode: AlphaMode::Premultiplied,
            ..base.clone()
        };
        assert_ne!(MaterialKey::of(&base), MaterialKey::of(&opaque));
    }
}
