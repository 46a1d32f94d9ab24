//! [`XToonPlugin`]: the material, the style components and the geometry analysis in one
//! plugin.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_xtoon::prelude::*;
//!
//! fn main() {
//!     App::new()
//!         .add_plugins((DefaultPlugins.set(xtoon_gltf_plugin()), XToonPlugin::default()))
//!         .add_systems(Startup, setup)
//!         .run();
//! }
//!
//! fn setup(mut commands: Commands, assets: Res<AssetServer>) {
//!     commands.spawn((
//!         WorldAssetRoot(assets.load(GltfAssetLabel::Scene(0).from_asset("models/bunny.glb"))),
//!         SaliencyHighlight::default(),
//!     ));
//! }
//! ```
//!
//! Add it after Bevy's own plugins (`DefaultPlugins`, or `MinimalPlugins` with
//! `AssetPlugin` and `MeshPlugin` when headless): it looks at what they registered.
//!
//! Headless apps: without a render plugin (no `Shader` asset type) the material plugin is
//! not added, because its shader registration needs the render plugin's asset types; the
//! plugin then only registers the [`XToonMaterial`] asset, so styles still produce
//! materials and the analysis still runs (the test-suite runs that way). With the render
//! plugin but no GPU (no render sub-app) the material plugin is added and its render
//! parts stay off, as Bevy's `MaterialPlugin` skips them without a `RenderApp`.

use std::time::Duration;

use bevy::asset::AssetEventSystems;
use bevy::gltf::GltfPlugin;
use bevy::prelude::*;
use bevy::shader::Shader;

use crate::analysis::{
    AnalysisSettings, AnalysisStats, MeshAnalysisMessage, MeshAnalysisRegistry,
    RequestMeshAnalysis, run_analysis, start_analysis_pool,
};
use crate::geometry::{CurvatureMethod, CurvatureNormalization, SaliencyMode, SaliencyOptions};
use crate::gltf::has_xtoon_attributes;
use crate::ink::material::InkLineMaterialPlugin;
use crate::ink::{
    InkLineAssets, InkLines, InkOwners, NoInkLines, build_ink_line_meshes, follow_owner_animation,
    sync_ink_lines,
};
use crate::material::{XToonMaterial, XToonMaterialPlugin};
use crate::style::{
    AssetLookMaterials, DebugQuantity, DepthScale, StyleMaterials, StyleRegistry, TonePattern,
    ToneVolumeLibrary, finish_tone_volumes, follow_standard_materials, register_builtin_styles,
    sync_styles, tone_volumes_building,
};
use crate::volume::ToneVolumePlugin;

/// The plugin's system sets, in `PostUpdate` before Bevy's `AssetEventSystems` (so the
/// mesh and material changes they make reach the render world in the same frame).
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum XToonSystems {
    /// Style components → materials and analysis registrations (every registered style's
    /// collector, then the resolution over the hierarchy).
    Styles,
    /// Ink lines: their parts, meshes and materials (after the styles, whose materials say
    /// whether a mesh blends; before the analysis, which weighted lines ask for curvature).
    Ink,
    /// Mesh snapshots, analysis tasks and attribute inserts.
    Analysis,
}

/// The factor from logical to physical pixels that the styles' pixel sizes (the screen-tone
/// tile, the gradation extent: [`XToonMaterial::screen_tile_px`]) are multiplied by: the
/// largest scale factor among the active cameras' render targets (a window's
/// `scale_factor()`, an image target's `ImageRenderTarget::scale_factor`), 1 without a
/// camera. Styles state those sizes in logical pixels, so a screen tone has the same size
/// on a high-DPI screen. Materials are shared, so two windows with different scale factors
/// both get the largest one.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct XToonScaleFactor(pub f32);

impl Default for XToonScaleFactor {
    fn default() -> Self {
        XToonScaleFactor(1.0)
    }
}

/// Keeps [`XToonScaleFactor`] at the cameras' largest target scale factor; changes it (and so
/// restyles) only when that value changes.
fn follow_scale_factor(cameras: Query<&Camera>, mut scale: ResMut<XToonScaleFactor>) {
    let factor = cameras
        .iter()
        .filter(|camera| camera.is_active)
        .filter_map(Camera::target_scaling_factor)
        .filter(|factor| factor.is_finite() && *factor > 0.0)
        .reduce(f32::max)
        .unwrap_or(1.0);
    scale.set_if_neq(XToonScaleFactor(factor));
}

/// Adds [`XToonMaterial`], the style components of [`crate::style`] and the geometry
/// analysis of [`crate::analysis`]. See the module documentation for the set-up.
#[derive(Clone, Debug, Default)]
pub struct XToonPlugin {
    /// Initial value of the [`AnalysisSettings`] resource.
    pub analysis: AnalysisSettings,
}

impl XToonPlugin {
    /// Exact, fast or automatic saliency (automatic by default).
    pub fn with_saliency_mode(mut self, mode: SaliencyMode) -> Self {
        self.analysis.options.saliency.mode = mode;
        self
    }

    /// All saliency parameters; [`SaliencyOptions::shading`] by default (auto mode, the
    /// outlier-robust shading normalization). Options built from
    /// `SaliencyOptions::default()` carry Lee et al.'s raw normalization instead.
    pub fn with_saliency(mut self, options: SaliencyOptions) -> Self {
        self.analysis.options.saliency = options;
        self
    }

    /// The curvature estimator.
    pub fn with_curvature_method(mut self, method: CurvatureMethod) -> Self {
        self.analysis.options.curvature_method = method;
        self
    }

    /// How curvature maps to `[0, 1]`.
    pub fn with_curvature_normalization(mut self, normalization: CurvatureNormalization) -> Self {
        self.analysis.options.curvature_normalization = normalization;
        self
    }

    /// Whether meshes are analysed as soon as a style needs them (on by default).
    pub fn with_automatic_analysis(mut self, automatic: bool) -> Self {
        self.analysis.automatic = automatic;
        self
    }

    /// Main-thread time per frame for copying mesh data to analysis tasks.
    pub fn with_snapshot_budget(mut self, budget: Duration) -> Self {
        self.analysis.snapshot_budget = budget;
        self
    }

    /// Threads of the analysis's own pool (`None`: one fewer than the cores, at least one).
    pub fn with_analysis_threads(mut self, threads: Option<usize>) -> Self {
        self.analysis.threads = threads;
        self
    }

    /// Where the analysis runs: own threads, Bevy's async compute pool or the main thread
    /// ([`AnalysisExecution::Auto`](crate::analysis::AnalysisExecution::Auto) by default:
    /// threads where they can start, the main thread on wasm32).
    pub fn with_analysis_execution(
        mut self,
        execution: crate::analysis::AnalysisExecution,
    ) -> Self {
        self.analysis.execution = execution;
        self
    }
}

impl Plugin for XToonPlugin {
    fn build(&self, app: &mut App) {
        if !app.world().contains_resource::<AssetServer>() {
            error!("XToonPlugin needs AssetPlugin (part of DefaultPlugins); it is not added");
            return;
        }
        if !app.world().contains_resource::<Assets<Mesh>>() {
            error!("XToonPlugin needs MeshPlugin (part of DefaultPlugins); it is not added");
            return;
        }
        // The thread that builds default tone volumes, started before the first frame.
        crate::background::start_worker();
        if !app.world().contains_resource::<Assets<Image>>() {
            // Headless apps without ImagePlugin still need somewhere to keep tone volumes.
            app.init_asset::<Image>();
        }
        if app.world().contains_resource::<Assets<Shader>>() {
            if !app.is_plugin_added::<XToonMaterialPlugin>() {
                app.add_plugins(XToonMaterialPlugin);
            }
        } else if !app.world().contains_resource::<Assets<XToonMaterial>>() {
            app.init_asset::<XToonMaterial>();
        }
        if !app.is_plugin_added::<InkLineMaterialPlugin>() {
            app.add_plugins(InkLineMaterialPlugin);
        }
        if !app.is_plugin_added::<ToneVolumePlugin>() {
            app.add_plugins(ToneVolumePlugin);
        }
        if let Some(gltf) = app.get_added_plugins::<GltfPlugin>().first()
            && !has_xtoon_attributes(gltf)
        {
            warn!(
                "bevy_xtoon: GltfPlugin does not know the _CURVATURE/_SALIENCY attributes, so \
                 baked files are analyzed again; use DefaultPlugins.set(bevy_xtoon::gltf::xtoon_gltf_plugin())"
            );
        }

        app.insert_resource(self.analysis.clone())
            .init_resource::<MeshAnalysisRegistry>()
            .init_resource::<AnalysisStats>()
            .init_resource::<StyleMaterials>()
            .init_resource::<AssetLookMaterials>()
            .init_resource::<ToneVolumeLibrary>()
            .init_resource::<StyleRegistry>()
            .init_resource::<XToonScaleFactor>()
            .init_resource::<InkLineAssets>()
            .init_resource::<InkOwners>()
            .register_type::<InkLines>()
            .register_type::<NoInkLines>()
            .add_message::<MeshAnalysisMessage>()
            .add_message::<RequestMeshAnalysis>()
            .register_type::<TonePattern>()
            .register_type::<DepthScale>()
            .register_type::<DebugQuantity>()
            .configure_sets(
                PostUpdate,
                (
                    XToonSystems::Styles,
                    XToonSystems::Ink,
                    XToonSystems::Analysis,
                )
                    .chain()
                    .before(AssetEventSystems),
            )
            .add_systems(
                PostUpdate,
                follow_scale_factor
                    .after(bevy::camera::CameraUpdateSystems)
                    .before(XToonSystems::Styles),
            )
            .add_systems(
                PostUpdate,
                (
                    (
                        follow_standard_materials
                            .run_if(resource_exists::<Assets<StandardMaterial>>)
                            .before(sync_styles),
                        sync_styles,
                        finish_tone_volumes.run_if(tone_volumes_building),
                    )
                        .in_set(XToonSystems::Styles),
                    (
                        sync_ink_lines,
                        build_ink_line_meshes,
                        follow_owner_animation,
                    )
                        .chain()
                        .in_set(XToonSystems::Ink),
                    run_analysis.in_set(XToonSystems::Analysis),
                ),
            );
        register_builtin_styles(app);
        let world = app.world_mut();
        let settings = world.resource::<AnalysisSettings>().clone();
        if let Err(error) =
            start_analysis_pool(&mut world.resource_mut::<MeshAnalysisRegistry>(), &settings)
        {
            // Reported again, per mesh, when an analysis needs the pool.
            warn!("bevy_xtoon: {error}");
        }
    }
}
