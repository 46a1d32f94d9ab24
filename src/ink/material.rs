//! [`InkLineMaterial`]: the flat-coloured material of the silhouette hulls and feature-edge
//! quads that draw ink lines (`ink.wgsl`).

use bevy::{
    asset::embedded_asset,
    mesh::{MeshVertexAttribute, MeshVertexBufferLayoutRef},
    pbr::{MaterialPipeline, MaterialPipelineKey, MaterialPlugin},
    prelude::*,
    render::render_resource::{
        AsBindGroup, Face, RenderPipelineDescriptor, ShaderType, SpecializedMeshPipelineError,
        VertexFormat,
    },
    shader::{ShaderDefVal, ShaderRef},
};

use crate::material::{append_vertex_attributes, view_cull_mode};
use crate::quantity::{Quantity, vertex_attribute};

const SHADER_PATH: &str = "embedded://bevy_xtoon/ink/ink.wgsl";

/// Per vertex of an ink mesh, `Float32x4`: on a silhouette hull the welded outline normal
/// (xyz, w = 0); on a feature-edge quad the vector to the edge's other endpoint (xyz) and the
/// side of the line the corner lies on (w = ±1). Read at shader location 10.
pub const ATTRIBUTE_INK: MeshVertexAttribute =
    MeshVertexAttribute::new("XToon_Ink", 3_961_729_402_131, VertexFormat::Float32x4);

/// Shader location of [`ATTRIBUTE_INK`], above Bevy's 0–7 and the quantities' 8–9.
const INK_LOCATION: u32 = 10;

/// Which geometry an [`InkLineMaterial`] draws.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Reflect)]
pub enum InkGeometry {
    /// The mesh, front faces culled, widened along its outline normals: outer and inner
    /// silhouettes.
    #[default]
    SilhouetteHull,
    /// One screen-aligned quad per crease or boundary edge.
    FeatureEdges,
}

/// A flat ink colour on geometry widened to a width in physical pixels in the vertex shader.
/// The plugin makes these from [`crate::ink::InkLines`]; they are not lit, cast no shadows and
/// take no part in the prepass.
#[derive(Asset, TypePath, AsBindGroup, Debug, Clone, PartialEq)]
#[uniform(0, InkLineUniform)]
#[bind_group_data(InkGeometry)]
pub struct InkLineMaterial {
    /// The line colour; alpha below 1 is ignored (lines are opaque).
    pub color: LinearRgba,
    /// Width in physical pixels (before the curvature scale).
    pub width_px: f32,
    /// Width scale where the surface is flat (normalised curvature 0.5); 1 without weighting.
    pub flat_scale: f32,
    /// Width scale where the surface bends most (normalised curvature 0 or 1).
    pub curved_scale: f32,
    /// What is drawn.
    pub geometry: InkGeometry,
}

/// The uniform of [`InkLineMaterial`] (`InkLine` in `ink.wgsl`).
#[derive(ShaderType, Debug, Clone, Copy, PartialEq)]
pub struct InkLineUniform {
    /// Linear RGBA, alpha forced to 1.
    pub color: Vec4,
    /// [`InkLineMaterial::width_px`].
    pub width_px: f32,
    /// [`InkLineMaterial::flat_scale`].
    pub flat_scale: f32,
    /// [`InkLineMaterial::curved_scale`].
    pub curved_scale: f32,
    /// Fraction of its view distance by which an edge quad moves towards the camera.
    pub depth_bias: f32,
}

/// How far edge quads are pulled towards the camera, as a fraction of their view distance:
/// enough that the two faces of a fold do not hide their own crease, little enough that an
/// edge behind another surface a few per cent of its distance away stays hidden.
const EDGE_DEPTH_BIAS: f32 = 2e-3;

impl From<&InkLineMaterial> for InkLineUniform {
    fn from(material: &InkLineMaterial) -> Self {
        InkLineUniform {
            color: material.color.with_alpha(1.0).to_vec4(),
            width_px: material.width_px,
            flat_scale: material.flat_scale,
            curved_scale: material.curved_scale,
            depth_bias: match material.geometry {
                InkGeometry::SilhouetteHull => 0.0,
                InkGeometry::FeatureEdges => EDGE_DEPTH_BIAS,
            },
        }
    }
}

impl From<&InkLineMaterial> for InkGeometry {
    fn from(material: &InkLineMaterial) -> Self {
        material.geometry
    }
}

impl Material for InkLineMaterial {
    fn vertex_shader() -> ShaderRef {
        SHADER_PATH.into()
    }

    fn fragment_shader() -> ShaderRef {
        SHADER_PATH.into()
    }

    fn enable_prepass() -> bool {
        false
    }

    fn enable_shadows() -> bool {
        false
    }

    /// The hull culls its front faces (the other way in mirrored views), edge quads cull
    /// nothing; the ink attribute, and the curvature when the mesh has it, are added to
    /// Bevy's vertex layout.
    fn specialize(
        _pipeline: &MaterialPipeline,
        descriptor: &mut RenderPipelineDescriptor,
        layout: &MeshVertexBufferLayoutRef,
        key: MaterialPipelineKey<Self>,
    ) -> Result<(), SpecializedMeshPipelineError> {
        let mut defs: Vec<ShaderDefVal> = Vec::new();
        let cull = match key.bind_group_data {
            InkGeometry::SilhouetteHull => Some(Face::Front),
            InkGeometry::FeatureEdges => {
                defs.push("INK_EDGES".into());
                None
            }
        };
        descriptor.primitive.cull_mode = view_cull_mode(cull, key.mesh_key);
        let mut attributes = vec![ATTRIBUTE_INK.at_shader_location(INK_LOCATION)];
        let curvature = vertex_attribute(Quantity::Curvature);
        if layout.0.contains(curvature.id) {
            let info = Quantity::Curvature.info();
            attributes.push(curvature.at_shader_location(info.shader_location));
            defs.push(info.shader_def.into());
        }
        append_vertex_attributes(descriptor, layout, &attributes, defs)
    }
}

/// Registers [`InkLineMaterial`] and embeds its shader (the asset type alone without a
/// shader asset, as in headless apps).
pub struct InkLineMaterialPlugin;

impl Plugin for InkLineMaterialPlugin {
    fn build(&self, app: &mut App) {
        if !app.world().contains_resource::<Assets<Shader>>() {
            if !app.world().contains_resource::<Assets<InkLineMaterial>>() {
                app.init_asset::<InkLineMaterial>();
            }
            return;
        }
        embedded_asset!(app, "ink.wgsl");
        if !app.is_plugin_added::<MaterialPlugin<InkLineMaterial>>() {
            app.add_plugins(MaterialPlugin::<InkLineMaterial>::default());
        }
    }
}
