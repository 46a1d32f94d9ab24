//! The per-vertex quantities that can drive the third axis of the tone look-up, in one
//! table: what each is called, where it is stored (vertex attribute, glTF attribute,
//! shader location), what a mesh without it reads, and how it is computed.
//!
//! Everything that handles quantities (the plugin's analysis and material specialisation,
//! `xtoon bake`, `xtoon analyze`) iterates over [`Quantity::ALL`] and reads
//! [`Quantity::info`], so adding a quantity is a new variant here, its row in
//! [`Quantity::info`], its arm in [`analyze_geometry`], and the shader code that reads it
//! (the list of files is in `docs/architecture.md`).

use std::sync::atomic::{AtomicBool, Ordering};

use glam::Vec3;

use crate::{
    CurvatureMethod, CurvatureNormalization, GeometryError, SaliencyError, SaliencyOptions,
    SurfaceMesh, mesh_saliency, normalize_curvature,
};

bitflags::bitflags! {
    /// A set of [`Quantity`]s: what a style, a mesh or a bake needs.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub struct GeometryNeeds: u8 {
        /// [`Quantity::Curvature`].
        const CURVATURE = 1 << 0;
        /// [`Quantity::Saliency`].
        const SALIENCY = 1 << 1;
    }
}

impl GeometryNeeds {
    /// Nothing.
    pub const NONE: GeometryNeeds = GeometryNeeds::empty();
    /// Every quantity.
    pub const ALL: GeometryNeeds = GeometryNeeds::all();

    /// The quantities in the set, in [`Quantity::ALL`] order.
    pub fn quantities(self) -> impl Iterator<Item = Quantity> {
        Quantity::ALL
            .into_iter()
            .filter(move |q| self.contains(q.need()))
    }
}

impl FromIterator<Quantity> for GeometryNeeds {
    fn from_iter<I: IntoIterator<Item = Quantity>>(iter: I) -> Self {
        iter.into_iter()
            .fold(GeometryNeeds::NONE, |set, q| set | q.need())
    }
}

/// A per-vertex quantity in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Quantity {
    /// Mean curvature (Rusinkiewicz 2004), normalised by [`CurvatureNormalization`].
    Curvature,
    /// Mesh saliency (Lee, Varshney & Jacobs 2005).
    Saliency,
}

/// Where a [`Quantity`] lives and what stands in for it; see [`Quantity::info`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuantityInfo {
    /// Lower-case name: CLI values, CSV columns, messages.
    pub name: &'static str,
    /// Name of the custom vertex attribute in glTF files (`xtoon bake`).
    pub gltf_attribute: &'static str,
    /// Name of the Bevy mesh vertex attribute.
    pub vertex_attribute: &'static str,
    /// Id of the Bevy mesh vertex attribute (high and random, so it collides with no one's).
    pub vertex_attribute_id: u64,
    /// Shader def set when a mesh carries the attribute.
    pub shader_def: &'static str,
    /// Vertex shader location, above Bevy's own 0–7.
    pub shader_location: u32,
    /// The value a mesh without the attribute reads.
    pub fallback: f32,
}

impl Quantity {
    /// Every quantity, in attribute order.
    pub const ALL: [Quantity; 2] = [Quantity::Curvature, Quantity::Saliency];

    /// The table row of the quantity.
    pub const fn info(self) -> QuantityInfo {
        match self {
            Quantity::Curvature => QuantityInfo {
                name: "curvature",
                gltf_attribute: "_CURVATURE",
                vertex_attribute: "XToon_Curvature",
                vertex_attribute_id: 3_961_729_402_117,
                shader_def: "XTOON_CURVATURE",
                shader_location: 8,
                // Mid-range, so a curvature-driven style looks average rather than extreme.
                fallback: 0.5,
            },
            Quantity::Saliency => QuantityInfo {
                name: "saliency",
                gltf_attribute: "_SALIENCY",
                vertex_attribute: "XToon_Saliency",
                vertex_attribute_id: 3_961_729_402_118,
                shader_def: "XTOON_SALIENCY",
                shader_location: 9,
                // Nothing is salient, so highlights stay ordinary.
                fallback: 0.0,
            },
        }
    }

    /// The one-quantity set.
    pub const fn need(self) -> GeometryNeeds {
        match self {
            Quantity::Curvature => GeometryNeeds::CURVATURE,
            Quantity::Saliency => GeometryNeeds::SALIENCY,
        }
    }

    /// The quantity named `name` ([`QuantityInfo::name`]).
    pub fn from_name(name: &str) -> Option<Quantity> {
        Quantity::ALL.into_iter().find(|q| q.info().name == name)
    }
}

/// How the quantities are computed; shared by the runtime analysis and `xtoon bake`, so
/// baked and computed attributes agree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalysisOptions {
    /// Curvature estimator; its mean curvature also feeds saliency.
    pub curvature_method: CurvatureMethod,
    /// How mean curvature is mapped to `[0, 1]` for the curvature attribute.
    pub curvature_normalization: CurvatureNormalization,
    /// Saliency parameters ([`SaliencyOptions::mode`] picks exact or fast evaluation).
    pub saliency: SaliencyOptions,
}

impl Default for AnalysisOptions {
    /// The default curvature estimator and normalization, and automatic saliency with the
    /// shading normalization ([`SaliencyOptions::shading`]): exact where it is cheaper
    /// (small meshes), fast (bounded cost per vertex) where exact would grow quadratically
    /// under refinement; see [`crate::SaliencyMode`] and [`crate::SaliencyNormalization`].
    fn default() -> Self {
        AnalysisOptions {
            curvature_method: CurvatureMethod::default(),
            curvature_normalization: CurvatureNormalization::default(),
            saliency: SaliencyOptions::shading(),
        }
    }
}

/// Why [`analyze_geometry`] produced nothing.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AnalyzeError {
    /// The geometry itself is unusable (NaN positions, no triangles, bad indices, …).
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// Saliency could not be computed (invalid options).
    #[error(transparent)]
    Saliency(#[from] SaliencyError),
    /// The work was cancelled before it finished.
    #[error("the analysis was cancelled")]
    Cancelled,
}

/// Per original vertex, in `[0, 1]`: the quantities that were computed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeometryAttributes {
    values: [Option<Vec<f32>>; Quantity::ALL.len()],
}

impl GeometryAttributes {
    /// The values of `quantity`, if computed (one per input vertex).
    pub fn get(&self, quantity: Quantity) -> Option<&[f32]> {
        self.values[quantity as usize].as_deref()
    }

    /// Takes the values of `quantity` out.
    pub fn take(&mut self, quantity: Quantity) -> Option<Vec<f32>> {
        self.values[quantity as usize].take()
    }

    /// Sets the values of `quantity`.
    pub fn set(&mut self, quantity: Quantity, values: Vec<f32>) {
        self.values[quantity as usize] = Some(values);
    }

    /// Drops every quantity not in `keep`.
    pub fn retain(&mut self, keep: GeometryNeeds) {
        for quantity in Quantity::ALL {
            if !keep.contains(quantity.need()) {
                self.values[quantity as usize] = None;
            }
        }
    }

    /// Which quantities are present.
    pub fn computed(&self) -> GeometryNeeds {
        Quantity::ALL
            .into_iter()
            .filter(|q| self.values[*q as usize].is_some())
            .collect()
    }
}

/// Computes `needs` for a triangle list (`indices`, or `0..n` when `None`) on the calling
/// thread. Saliency is derived from the curvature estimate, so when saliency is needed the
/// curvature comes with it at no extra cost.
pub fn analyze_geometry(
    positions: &[Vec3],
    indices: Option<&[u32]>,
    needs: GeometryNeeds,
    options: &AnalysisOptions,
) -> Result<GeometryAttributes, AnalyzeError> {
    analyze_geometry_cancellable(positions, indices, needs, options, &AtomicBool::new(false))
}

/// [`analyze_geometry`] that gives up with [`AnalyzeError::Cancelled`] between stages
/// once `cancel` is set.
pub fn analyze_geometry_cancellable(
    positions: &[Vec3],
    indices: Option<&[u32]>,
    needs: GeometryNeeds,
    options: &AnalysisOptions,
    cancel: &AtomicBool,
) -> Result<GeometryAttributes, AnalyzeError> {
    let mut attributes = GeometryAttributes::default();
    if needs.is_empty() {
        return Ok(attributes);
    }
    let check = || {
        if cancel.load(Ordering::Relaxed) {
            Err(AnalyzeError::Cancelled)
        } else {
            Ok(())
        }
    };
    let generated;
    let indices = match indices {
        Some(indices) => indices,
        None => {
            let count =
                u32::try_from(positions.len()).map_err(|_| GeometryError::NotTriangles {
                    len: positions.len(),
                })?;
            generated = (0..count).collect::<Vec<u32>>();
            &generated
        }
    };
    let surface = SurfaceMesh::new(positions, indices)?;
    check()?;
    // Every quantity so far reads the mean curvature (and none the principal directions).
    let curvature = surface.curvature_values(options.curvature_method);
    check()?;
    for quantity in Quantity::ALL {
        let values = match quantity {
            Quantity::Curvature => {
                normalize_curvature(&curvature.mean, options.curvature_normalization)
            }
            Quantity::Saliency if needs.contains(GeometryNeeds::SALIENCY) => {
                mesh_saliency(&surface, &curvature.mean, &options.saliency)?
            }
            Quantity::Saliency => continue,
        };
        check()?;
        attributes.set(quantity, surface.scatter(&values));
    }
    Ok(attributes)
}
