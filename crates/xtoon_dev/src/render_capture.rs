//! Headless rendering into an image that is read back to the CPU.
//!
//! [`HeadlessRenderer`] owns a Bevy [`App`] without windows or pipelined
//! rendering and pumps its frames itself, so a caller can set up a scene,
//! render it and get the pixels back ([`CapturedFrame`]). Tests use it to
//! measure what [`XToonMaterial`](bevy_xtoon::material::XToonMaterial) draws; the
//! CLI can use it to render stills.

use std::{
    panic::{AssertUnwindSafe, catch_unwind},
    path::Path,
    sync::mpsc,
};

use bevy::{
    app::{PluginGroupBuilder, TerminalCtrlCHandlerPlugin},
    camera::RenderTarget,
    core_pipeline::tonemapping::Tonemapping,
    log::LogPlugin,
    prelude::*,
    render::{
        RenderApp, RenderPlugin,
        error_handler::{RenderError, RenderErrorHandler, RenderErrorPolicy},
        pipelined_rendering::PipelinedRenderingPlugin,
        render_resource::{
            CachedPipelineState, PipelineCache, PollType, TextureFormat, TextureUsages,
        },
        renderer::{RenderAdapterInfo, RenderDevice},
        settings::{RenderCreation, WgpuLimits, WgpuSettings, WgpuSettingsPriority},
        view::{
            Msaa,
            screenshot::{Screenshot, ScreenshotCaptured},
        },
    },
    shader::{Shader, ShaderCacheError},
    window::ExitCondition,
};
use thiserror::Error;

use bevy_xtoon::gltf::xtoon_gltf_plugin;
use bevy_xtoon::material::XToonMaterialPlugin;

/// Frames to wait for pipelines to finish compiling before giving up.
const SETTLE_FRAME_LIMIT: u32 = 240;
/// Frames always run before a scene counts as settled, so that newly added
/// assets are extracted, prepared and their pipelines queued.
const SETTLE_MIN_FRAMES: u32 = 3;
/// Frames to wait for a requested screenshot.
const CAPTURE_FRAME_LIMIT: u32 = 60;

/// Why headless rendering failed.
#[derive(Debug, Error)]
pub enum CaptureError {
    /// No GPU (or software) adapter could be initialised.
    #[error("no GPU adapter could be initialised: {0}")]
    NoAdapter(String),
    /// A shader failed to compose or compile.
    #[error("a render pipeline failed: {0}")]
    Pipeline(String),
    /// wgpu reported an error and rendering stopped.
    #[error("the renderer stopped after an error: {0}")]
    Render(String),
    /// Pipelines were still compiling after the frame limit.
    #[error("pipelines still compiling after {0} frames")]
    NotSettled(u32),
    /// The screenshot never arrived.
    #[error("no screenshot arrived within {0} frames")]
    Timeout(u32),
    /// The captured texture has a format this module does not decode.
    #[error("captured image has unsupported format {0:?}")]
    Format(TextureFormat),
    /// Writing a PNG failed.
    #[error("writing {path}: {message}")]
    Write {
        /// Target file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Renderer failure reported by wgpu, stored by [`record_render_error`].
#[derive(Resource, Debug, Clone)]
struct RenderFailure(String);

fn record_render_error(
    error: &RenderError,
    main_world: &mut World,
    _render_world: &mut World,
) -> RenderErrorPolicy {
    main_world.insert_resource(RenderFailure(format!(
        "{:?}: {}",
        error.ty, error.description
    )));
    RenderErrorPolicy::StopRendering
}

/// The default plugins, set up for rendering without a window: no winit, no
/// pipelined rendering (frames finish inside `update`), synchronous pipeline
/// compilation, no file watching, glTF files' baked attributes loaded
/// ([`xtoon_gltf_plugin`]), and logging only when `XTOON_LOG` is set (the global logger
/// can only be installed once per process).
pub fn headless_plugins() -> PluginGroupBuilder {
    headless_plugins_with(WgpuSettings::default())
}

/// [`headless_plugins`] with the device created from `settings` (e.g. [`webgl2_settings`]).
pub fn headless_plugins_with(settings: WgpuSettings) -> PluginGroupBuilder {
    let group = DefaultPlugins
        .build()
        .set(RenderPlugin {
            render_creation: RenderCreation::Automatic(Box::new(settings)),
            synchronous_pipeline_compilation: true,
            ..default()
        })
        .set(WindowPlugin {
            primary_window: None,
            exit_condition: ExitCondition::DontExit,
            close_when_requested: false,
            ..default()
        })
        .set(AssetPlugin {
            watch_for_changes_override: Some(false),
            ..default()
        })
        .set(xtoon_gltf_plugin())
        .disable::<PipelinedRenderingPlugin>()
        .disable::<TerminalCtrlCHandlerPlugin>();
    let group = group.disable::<bevy::winit::WinitPlugin>();
    if std::env::var_os("XTOON_LOG").is_some() {
        group
    } else {
        group.disable::<LogPlugin>()
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(text) = payload.downcast_ref::<&str>() {
        (*text).to_owned()
    } else if let Some(text) = payload.downcast_ref::<String>() {
        text.clone()
    } else {
        "renderer initialisation panicked".to_owned()
    }
}

/// A device limited as a browser's WebGL2 is: `Limits::downlevel_webgl2_defaults()` (no
/// storage buffers, so lights go through uniform buffers; 3D textures of at most 256 texels
/// per axis) and only the features WebGL2 has in common with every device (none requested).
/// Natively this proves the limits, not the GL backend or a browser.
pub fn webgl2_settings() -> WgpuSettings {
    WgpuSettings {
        priority: WgpuSettingsPriority::WebGL2,
        limits: WgpuLimits::downlevel_webgl2_defaults(),
        ..default()
    }
}

/// Whether a missing GPU adapter is a failure (`XTOON_REQUIRE_GPU=1`, as CI sets) rather than
/// a reason to skip a render test.
pub fn gpu_required() -> bool {
    std::env::var("XTOON_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// Whether a GPU adapter is usable for render test `test`. Without one it prints why the
/// test is skipped and returns false, or fails when [`gpu_required`].
pub fn gpu_available(test: &str) -> bool {
    HeadlessRenderer::for_test(test, |_| {}).is_some()
}

/// A Bevy app that renders into images on demand.
pub struct HeadlessRenderer {
    app: App,
}

impl HeadlessRenderer {
    /// [`headless_plugins`] plus [`XToonMaterialPlugin`].
    pub fn new() -> Result<Self, CaptureError> {
        Self::with_setup(|app| {
            app.add_plugins(XToonMaterialPlugin);
        })
    }

    /// [`headless_plugins`], then `setup` to add further plugins and systems.
    ///
    /// Bevy panics while building its renderer when no adapter exists; that
    /// panic is caught here and returned as [`CaptureError::NoAdapter`].
    pub fn with_setup(setup: impl FnOnce(&mut App)) -> Result<Self, CaptureError> {
        Self::with_settings(WgpuSettings::default(), setup)
    }

    /// [`HeadlessRenderer::with_setup`] with the device created from `settings`, e.g.
    /// [`webgl2_settings`] to render under WebGL2's limits.
    pub fn with_settings(
        settings: WgpuSettings,
        setup: impl FnOnce(&mut App),
    ) -> Result<Self, CaptureError> {
        Self::with_plugins(headless_plugins_with(settings), setup)
    }

    /// [`HeadlessRenderer::with_setup`] with `plugins` (from [`headless_plugins`], with
    /// changes) in place of the headless default plugins.
    pub fn with_plugins(
        plugins: PluginGroupBuilder,
        setup: impl FnOnce(&mut App),
    ) -> Result<Self, CaptureError> {
        let built = catch_unwind(AssertUnwindSafe(|| {
            let mut app = App::new();
            app.add_plugins(plugins);
            app
        }));
        let mut app = built.map_err(|payload| CaptureError::NoAdapter(panic_text(&*payload)))?;
        if app.get_sub_app(RenderApp).is_none() {
            return Err(CaptureError::NoAdapter(
                "the render plugin created no render sub-app".to_owned(),
            ));
        }
        app.insert_resource(RenderErrorHandler(record_render_error));
        setup(&mut app);
        let finished = catch_unwind(AssertUnwindSafe(|| {
            app.finish();
            app.cleanup();
            app
        }));
        let app = finished.map_err(|payload| CaptureError::NoAdapter(panic_text(&*payload)))?;
        Ok(HeadlessRenderer { app })
    }

    /// [`HeadlessRenderer::with_setup`] for a test: without an adapter it prints a note and
    /// gives `None`, unless `XTOON_REQUIRE_GPU=1` (set in CI), where that is a failure.
    ///
    /// # Panics
    /// When the renderer cannot be built for another reason, or without an adapter under
    /// `XTOON_REQUIRE_GPU=1`.
    pub fn for_test(test: &str, setup: impl FnOnce(&mut App)) -> Option<Self> {
        Self::for_test_with(test, headless_plugins(), setup)
    }

    /// [`HeadlessRenderer::for_test`] with `plugins` (from [`headless_plugins`] or
    /// [`headless_plugins_with`], with changes) in place of the headless default plugins.
    ///
    /// # Panics
    /// As [`HeadlessRenderer::for_test`].
    pub fn for_test_with(
        test: &str,
        plugins: PluginGroupBuilder,
        setup: impl FnOnce(&mut App),
    ) -> Option<Self> {
        match Self::with_plugins(plugins, setup) {
            Ok(renderer) => Some(renderer),
            Err(CaptureError::NoAdapter(reason)) if !gpu_required() => {
                eprintln!("note: no graphics adapter ({reason}); skipping {test}");
                None
            }
            Err(error) => panic!("{test}: renderer: {error}"),
        }
    }

    /// Spawns a camera at `eye` looking at the origin that renders into `target` exactly as
    /// the shader computes it: transparent clear colour, no MSAA, no tonemapping, no
    /// ambient light.
    pub fn spawn_plain_camera(&mut self, target: &Handle<Image>, eye: Vec3) -> Entity {
        self.world_mut()
            .spawn((
                Self::plain_camera(target),
                Transform::from_translation(eye).looking_at(Vec3::ZERO, Vec3::Y),
            ))
            .id()
    }

    /// A camera rendering into `target` exactly as the shader computes it (transparent
    /// clear colour, no MSAA, no tonemapping, no ambient light); add a `Transform` and,
    /// if wanted, a `Projection`.
    pub fn plain_camera(target: &Handle<Image>) -> impl Bundle {
        (
            Camera3d::default(),
            Camera {
                clear_color: ClearColorConfig::Custom(Color::NONE),
                ..default()
            },
            Self::target(target),
            Msaa::Off,
            Tonemapping::None,
            AmbientLight {
                brightness: 0.0,
                ..default()
            },
        )
    }

    /// The adapter in use, e.g. `"llvmpipe (LLVM 15.0.6, 256 bits)"`.
    pub fn adapter_name(&self) -> String {
        self.app
            .world()
            .get_resource::<RenderAdapterInfo>()
            .map(|info| info.name.clone())
            .unwrap_or_default()
    }

    /// The app, for adding systems or resources.
    pub fn app_mut(&mut self) -> &mut App {
        &mut self.app
    }

    /// The main world, for spawning the scene.
    pub fn world_mut(&mut self) -> &mut World {
        self.app.world_mut()
    }

    /// Adds an sRGB RGBA8 image that a camera can render into; point a camera
    /// at it with [`HeadlessRenderer::target`].
    pub fn add_render_target(&mut self, width: u32, height: u32) -> Handle<Image> {
        let mut image =
            Image::new_target_texture(width, height, TextureFormat::Rgba8UnormSrgb, None);
        image.texture_descriptor.usage |= TextureUsages::COPY_SRC;
        self.world_mut().resource_mut::<Assets<Image>>().add(image)
    }

    /// The camera component that renders into `image`.
    pub fn target(image: &Handle<Image>) -> RenderTarget {
        RenderTarget::Image(image.clone().into())
    }

    /// Runs one frame and waits until the GPU has finished it.
    pub fn update(&mut self) {
        self.app.update();
        if let Some(device) = self.app.world().get_resource::<RenderDevice>() {
            // A failed wait only means the frame is still in flight; the next
            // update waits again.
            let _ = device.wgpu_device().poll(PollType::Wait {
                submission_index: None,
                timeout: None,
            });
        }
    }

    fn check_health(&self) -> Result<usize, CaptureError> {
        if let Some(failure) = self.app.world().get_resource::<RenderFailure>() {
            return Err(CaptureError::Render(failure.0.clone()));
        }
        let Some(render_app) = self.app.get_sub_app(RenderApp) else {
            return Err(CaptureError::Render("render sub-app is gone".to_owned()));
        };
        let Some(cache) = render_app.world().get_resource::<PipelineCache>() else {
            return Ok(0);
        };
        for pipeline in cache.pipelines() {
            if let CachedPipelineState::Err(error) = &pipeline.state
                && !matches!(
                    error,
                    ShaderCacheError::ShaderNotLoaded(_)
                        | ShaderCacheError::ShaderImportNotYetAvailable
                )
            {
                let label = match &pipeline.descriptor {
                    bevy::render::render_resource::PipelineDescriptor::RenderPipelineDescriptor(
                        descriptor,
                    ) => descriptor.label.clone().map(|l| l.to_string()),
                    bevy::render::render_resource::PipelineDescriptor::ComputePipelineDescriptor(
                        descriptor,
                    ) => descriptor.label.clone().map(|l| l.to_string()),
                };
                return Err(CaptureError::Pipeline(format!(
                    "{}: {error}",
                    label.unwrap_or_else(|| "unnamed pipeline".to_owned())
                )));
            }
        }
        // A pipeline whose shader is the placeholder handle never compiles: Bevy queues such
        // pipelines for features the device lacks (e.g. the sparse-buffer compute pipeline
        // without storage buffers, under WebGL2's limits), so they are not waited for.
        let placeholder = Handle::<Shader>::default().id();
        let pipelines: Vec<_> = cache.pipelines().collect();
        let never_compiles = |pipeline: &&bevy::render::render_resource::CachedPipeline| {
            match &pipeline.descriptor {
                bevy::render::render_resource::PipelineDescriptor::RenderPipelineDescriptor(
                    descriptor,
                ) => descriptor.vertex.shader.id() == placeholder,
                bevy::render::render_resource::PipelineDescriptor::ComputePipelineDescriptor(
                    descriptor,
                ) => descriptor.shader.id() == placeholder,
            }
        };
        Ok(cache
            .waiting_pipelines()
            .filter(|id| !pipelines.get(*id).is_some_and(never_compiles))
            .count())
    }

    /// Runs frames until no pipeline is waiting to compile, failing on the
    /// first shader or wgpu error.
    pub fn settle(&mut self) -> Result<(), CaptureError> {
        let mut quiet_frames = 0;
        for frame in 0..SETTLE_FRAME_LIMIT {
            self.update();
            let waiting = self.check_health()?;
            if waiting == 0 && frame + 1 >= SETTLE_MIN_FRAMES {
                quiet_frames += 1;
                if quiet_frames >= 2 {
                    return Ok(());
                }
            } else {
                quiet_frames = 0;
            }
        }
        Err(CaptureError::NotSettled(SETTLE_FRAME_LIMIT))
    }

    /// Settles the scene, renders one more frame and returns what `image`
    /// (a camera's render target) holds.
    pub fn capture(&mut self, image: &Handle<Image>) -> Result<CapturedFrame, CaptureError> {
        self.capture_target(Self::target(image))
    }

    /// [`HeadlessRenderer::capture`] for a camera target given in full, e.g. an
    /// `ImageRenderTarget` with a scale factor other than 1 (a screenshot of the image with
    /// scale factor 1 names another target, which no camera draws).
    pub fn capture_target(&mut self, target: RenderTarget) -> Result<CapturedFrame, CaptureError> {
        self.settle()?;
        let (sender, receiver) = mpsc::channel();
        self.world_mut().spawn(Screenshot(target)).observe(
            move |captured: On<ScreenshotCaptured>| {
                // The receiver outlives the capture loop; a send error means
                // nobody waits any more.
                let _ = sender.send(captured.image.clone());
            },
        );
        for _ in 0..CAPTURE_FRAME_LIMIT {
            self.update();
            self.check_health()?;
            if let Ok(image) = receiver.try_recv() {
                return CapturedFrame::from_image(&image);
            }
        }
        Err(CaptureError::Timeout(CAPTURE_FRAME_LIMIT))
    }
}

/// Read-back pixels, row-major from the top-left, as stored in the target
/// (sRGB-encoded RGBA8 for [`HeadlessRenderer::add_render_target`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CapturedFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` RGBA pixels.
    pub pixels: Vec<[u8; 4]>,
}

impl CapturedFrame {
    /// Decodes an RGBA8 or BGRA8 image.
    pub fn from_image(image: &Image) -> Result<Self, CaptureError> {
        let format = image.texture_descriptor.format;
        let swap = match format {
            TextureFormat::Rgba8Unorm | TextureFormat::Rgba8UnormSrgb => false,
            TextureFormat::Bgra8Unorm | TextureFormat::Bgra8UnormSrgb => true,
            other => return Err(CaptureError::Format(other)),
        };
        let size = image.texture_descriptor.size;
        let data = image.data.as_deref().unwrap_or(&[]);
        let pixels = data
            .chunks_exact(4)
            .map(|p| {
                if swap {
                    [p[2], p[1], p[0], p[3]]
                } else {
                    [p[0], p[1], p[2], p[3]]
                }
            })
            .collect::<Vec<_>>();
        if pixels.len() != (size.width * size.height) as usize {
            return Err(CaptureError::Format(format));
        }
        Ok(CapturedFrame {
            width: size.width,
            height: size.height,
            pixels,
        })
    }

    /// The pixel at column `x`, row `y`, or `None` outside the frame.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 4]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.pixels.get((y * self.width + x) as usize).copied()
    }

    /// Every pixel as `(x, y, rgba)`, row by row.
    pub fn pixels(&self) -> impl Iterator<Item = (u32, u32, [u8; 4])> + '_ {
        let width = self.width.max(1);
        self.pixels
            .iter()
            .enumerate()
            .map(move |(i, p)| (i as u32 % width, i as u32 / width, *p))
    }

    /// The pixels drawn fully opaque (alpha ≥ 250 of 255), as `(x, y, rgba)`: what a
    /// mesh covers when the camera clears to transparent.
    pub fn opaque_pixels(&self) -> impl Iterator<Item = (u32, u32, [u8; 4])> + '_ {
        self.pixels().filter(|(_, _, p)| p[3] >= 250)
    }

    /// Writes the frame as an RGBA PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), CaptureError> {
        let write_error = |message: String| CaptureError::Write {
            path: path.display().to_string(),
            message,
        };
        let bytes = self.pixels.iter().flatten().copied().collect::<Vec<u8>>();
        let buffer = image::RgbaImage::from_raw(self.width, self.height, bytes)
            .ok_or_else(|| write_error("pixel count does not match the size".to_owned()))?;
        buffer.save(path).map_err(|e| write_error(e.to_string()))
    }
}
