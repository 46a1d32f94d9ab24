//! The types most apps need: `use bevy_xtoon::prelude::*;`.

pub use crate::analysis::{
    AnalysisExecution, AnalysisSettings, AnalysisStats, GeometryNeeds, MeshAnalysisMessage,
    RequestMeshAnalysis,
};
pub use crate::gltf::{GltfXToonAttributes, xtoon_gltf_plugin};
pub use crate::ink::{CurvatureWeight, InkLines, NoInkLines};
pub use crate::material::{XToonMaterial, XToonMaterialPlugin};
pub use crate::plugin::{XToonPlugin, XToonSystems};
pub use crate::style::{
    CurvatureSilhouette, DebugQuantity, DepthScale, GeometryDebugView, GradationTone, OutFocusing,
    PlainToon, SaliencyHighlight, ScreenTone, TonePattern, XToonBacklight, XToonDepth,
    XToonHighlight, XToonStyle, XToonStyleAppExt,
};
pub use crate::volume::Preset;
