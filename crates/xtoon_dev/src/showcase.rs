//! Scenes for the examples and tools: styles by name, meshes built in code or read from
//! files, an orbit camera, on-screen help and headless stills.
//!
//! Every example runs through [`run_example`]: with `--screenshot <PNG>` it renders one
//! frame offscreen (after the geometry analysis has finished) and exits, otherwise it opens a
//! window with an orbit camera.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bevy::app::PluginGroupBuilder;
use bevy::asset::RenderAssetUsages;
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;

use bevy_xtoon::XToonPlugin;
use bevy_xtoon::analysis::MeshAnalysisRegistry;
use bevy_xtoon::geometry::SurfaceMesh;
use bevy_xtoon::geometry::shapes::{self, MeshData};
use bevy_xtoon::gltf::xtoon_gltf_plugin;
use bevy_xtoon::ink::{InkLineAssets, InkLines, NoInkLines};
use bevy_xtoon::material::XToonMaterial;
use bevy_xtoon::style::{
    AppliedStyle, StylePreset, StyleRegistry, StyleSources, ToneVolumeLibrary,
};

use crate::render_capture::{CaptureError, HeadlessRenderer, headless_plugins};
use crate::scene;

/// The built-in styles' presets ([`StyleRegistry::builtin`]), in gallery order.
pub fn style_presets() -> Vec<StylePreset> {
    StyleRegistry::builtin().presets().to_vec()
}

/// The built-in preset named `name` (`toon`, `saliency-highlight`, …).
pub fn style_preset(name: &str) -> Result<StylePreset, String> {
    let registry = StyleRegistry::builtin();
    registry.preset(name).cloned().ok_or_else(|| {
        format!(
            "unknown style `{name}` (expected one of: {})",
            registry.preset_names().join(", ")
        )
    })
}

/// A Bevy mesh from positions and a triangle list, with smooth normals that ignore seams
/// (computed on the welded surface, so a UV seam or a triangle soup still shades smoothly).
/// Falls back to flat face normals when the geometry cannot be analysed.
pub fn mesh_from_triangles(positions: &[Vec3], indices: &[u32]) -> Mesh {
    let normals: Vec<[f32; 3]> = match SurfaceMesh::new(positions, indices) {
        Ok(surface) => surface
            .scatter(surface.normals())
            .iter()
            .map(|n| n.to_array())
            .collect(),
        Err(_) => vec![[0.0, 1.0, 0.0]; positions.len()],
    };
    triangle_mesh(positions, indices).with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, normals)
}

/// A main-world triangle-list mesh with positions and `u32` indices only: what the analysis
/// reads, and nothing it does not.
pub fn triangle_mesh(positions: &[Vec3], indices: &[u32]) -> Mesh {
    Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(
        Mesh::ATTRIBUTE_POSITION,
        positions.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
    )
    .with_inserted_indices(Indices::U32(indices.to_vec()))
}

/// Loads a mesh file (OBJ, PLY, STL, glTF) into a Bevy mesh, centred at the origin and scaled
/// to a bounding-box diagonal of 2.
pub fn load_mesh_file(path: &Path) -> Result<Mesh, String> {
    let loaded = xtoon_geometry::io::load_mesh(path).map_err(|e| e.to_string())?;
    let positions = normalized_positions(&loaded.positions);
    Ok(mesh_from_triangles(&positions, &loaded.indices))
}

/// `positions` centred on their bounding box and scaled to a bounding-box diagonal of 2.
pub fn normalized_positions(positions: &[Vec3]) -> Vec<Vec3> {
    let (min, max) = positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let center = (min + max) * 0.5;
    let scale = 2.0 / (max - min).length().max(f32::MIN_POSITIVE);
    positions.iter().map(|p| (*p - center) * scale).collect()
}

/// What every example accepts on its command line.
#[derive(Clone, Debug, Default)]
pub struct ExampleArgs {
    /// `--screenshot <PNG>`: render offscreen, save, exit.
    pub screenshot: Option<PathBuf>,
    /// `--size WxH` of the screenshot (default 960×540).
    pub size: UVec2,
    /// Ink lines on every styled entity ([`InkStyledEntities`]): on unless `--no-lines`
    /// (`--lines` turns them back on).
    pub lines: bool,
    /// Remaining positional arguments (e.g. a mesh path).
    pub positional: Vec<String>,
}

impl ExampleArgs {
    /// Parses `std::env::args`, exiting with a message on a bad argument.
    pub fn from_env() -> Self {
        match Self::parse(std::env::args().skip(1)) {
            Ok(args) => args,
            Err(message) => {
                eprintln!("{message}");
                std::process::exit(2);
            }
        }
    }

    /// Parses an argument list.
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self, String> {
        let mut out = ExampleArgs {
            size: UVec2::new(960, 540),
            lines: true,
            ..default()
        };
        let mut it = args.into_iter();
        while let Some(arg) = it.next() {
            match arg.as_str() {
                "--screenshot" => {
                    out.screenshot = Some(it.next().ok_or("--screenshot needs a PNG path")?.into())
                }
                "--size" => out.size = parse_size(&it.next().ok_or("--size needs WxH")?)?,
                "--lines" => out.lines = true,
                "--no-lines" => out.lines = false,
                other if other.starts_with("--") => return Err(format!("unknown option {other}")),
                other => out.positional.push(other.to_string()),
            }
        }
        Ok(out)
    }
}

/// Parses `WxH`, e.g. `800x600`.
pub fn parse_size(text: &str) -> Result<UVec2, String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("size `{text}` is not WxH"))?;
    let parse = |s: &str| {
        s.parse::<u32>()
            .ok()
            .filter(|v| (16..=8192).contains(v))
            .ok_or_else(|| format!("size `{text}`: each side must be 16 to 8192 pixels"))
    };
    Ok(UVec2::new(parse(w)?, parse(h)?))
}

/// Whether `xtoon render` and the pictures ink a style preset unless told otherwise: every
/// style a manga artist would ink, not the debug views (which show data) or out-focus (whose
/// blended meshes take no lines).
pub fn inked_by_default(preset: &str) -> bool {
    !(preset.starts_with("debug-") || preset.starts_with("out-focus"))
}

/// Gives every styled entity (anything with a style component) `InkLines` of this value as
/// it appears, unless it has its own or [`NoInkLines`]: the examples' `--lines`.
#[derive(Clone, Copy, Debug, Default)]
pub struct InkStyledEntities(pub InkLines);

impl Plugin for InkStyledEntities {
    fn build(&self, app: &mut App) {
        app.insert_resource(LinesForStyled(self.0)).add_systems(
            PostUpdate,
            ink_new_styled_entities.before(bevy_xtoon::plugin::XToonSystems::Styles),
        );
    }
}

#[derive(Resource)]
struct LinesForStyled(InkLines);

/// Styled entities that appeared and decide nothing about lines yet.
type NewUninked = (Added<StyleSources>, Without<InkLines>, Without<NoInkLines>);

fn ink_new_styled_entities(
    mut commands: Commands,
    lines: Res<LinesForStyled>,
    styled: Query<Entity, NewUninked>,
) {
    for entity in &styled {
        commands.entity(entity).insert(lines.0);
    }
}

/// Where the example's camera starts.
#[derive(Clone, Copy, Debug)]
pub struct CameraStart {
    /// Camera position.
    pub eye: Vec3,
    /// Point it looks at (and orbits around).
    pub target: Vec3,
}

impl Default for CameraStart {
    fn default() -> Self {
        CameraStart {
            eye: Vec3::new(0.0, 0.6, 4.0),
            target: Vec3::ZERO,
        }
    }
}

/// Marks the camera that [`OrbitCameraPlugin`] drives.
#[derive(Component, Clone, Copy, Debug)]
pub struct OrbitCamera {
    /// Point it orbits around.
    pub target: Vec3,
    /// Distance to the target.
    pub radius: f32,
    /// Rotation about +y, radians.
    pub yaw: f32,
    /// Elevation, radians.
    pub pitch: f32,
}

impl OrbitCamera {
    /// The orbit that places the camera at `start.eye`.
    pub fn from_start(start: CameraStart) -> Self {
        let offset = start.eye - start.target;
        let radius = offset.length().max(1e-3);
        OrbitCamera {
            target: start.target,
            radius,
            yaw: offset.x.atan2(offset.z),
            pitch: (offset.y / radius).clamp(-1.0, 1.0).asin(),
        }
    }

    /// The camera transform of this orbit.
    pub fn transform(&self) -> Transform {
        let rotation = Quat::from_euler(EulerRot::YXZ, self.yaw, -self.pitch, 0.0);
        let eye = self.target + rotation * Vec3::new(0.0, 0.0, self.radius);
        Transform::from_translation(eye).looking_at(self.target, Vec3::Y)
    }
}

/// Left-drag orbits, the wheel zooms.
pub struct OrbitCameraPlugin;

impl Plugin for OrbitCameraPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Update, orbit_camera);
    }
}

fn orbit_camera(
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    mut cameras: Query<(&mut OrbitCamera, &mut Transform)>,
) {
    for (mut orbit, mut transform) in &mut cameras {
        let mut changed = false;
        if buttons.pressed(MouseButton::Left) && motion.delta != Vec2::ZERO {
            orbit.yaw -= motion.delta.x * 0.005;
            orbit.pitch = (orbit.pitch + motion.delta.y * 0.005).clamp(-1.5, 1.5);
            changed = true;
        }
        if scroll.delta.y != 0.0 {
            orbit.radius = (orbit.radius * (1.0 - 0.1 * scroll.delta.y.signum())).clamp(0.5, 50.0);
            changed = true;
        }
        if changed {
            *transform = orbit.transform();
        }
    }
}

/// The examples' style keys, ←/→: `current` stepped through `count` choices (wrapping);
/// `None` when neither was pressed.
pub fn stepped_choice(
    keyboard: &ButtonInput<KeyCode>,
    current: usize,
    count: usize,
) -> Option<usize> {
    let count = count.max(1);
    if keyboard.just_pressed(KeyCode::ArrowRight) {
        Some((current + 1) % count)
    } else if keyboard.just_pressed(KeyCode::ArrowLeft) {
        Some((current + count - 1) % count)
    } else {
        None
    }
}

/// The examples' style keys, 1–9 and 0: the first ten of `count` choices; `None` when none
/// of them was pressed.
pub fn digit_choice(keyboard: &ButtonInput<KeyCode>, count: usize) -> Option<usize> {
    const DIGITS: [KeyCode; 10] = [
        KeyCode::Digit1,
        KeyCode::Digit2,
        KeyCode::Digit3,
        KeyCode::Digit4,
        KeyCode::Digit5,
        KeyCode::Digit6,
        KeyCode::Digit7,
        KeyCode::Digit8,
        KeyCode::Digit9,
        KeyCode::Digit0,
    ];
    DIGITS
        .iter()
        .take(count)
        .position(|key| keyboard.just_pressed(*key))
}

/// The light every example scene uses: a shadow-casting sun from the upper left front.
pub fn spawn_sun(commands: &mut Commands) {
    commands.spawn((
        DirectionalLight {
            illuminance: 8_000.0,
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(-3.0, 5.0, 4.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
}

/// Why a still could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum StillError {
    /// Rendering failed (no adapter, a pipeline or wgpu error, ...).
    #[error(transparent)]
    Capture(#[from] CaptureError),
    /// The geometry analysis did not finish in time.
    #[error("the geometry analysis did not finish within {0:?}")]
    AnalysisTimeout(Duration),
    /// A glTF scene could not be loaded or posed (the message says why).
    #[error("{0}")]
    Scene(String),
}

/// How long a still waits for analysis before giving up.
const ANALYSIS_TIMEOUT: Duration = Duration::from_secs(600);

/// No ambient light on the examples' cameras, so the tone volumes show as painted (a
/// default Bevy scene's `GlobalAmbientLight` lifts the dark tones a little; see
/// docs/material.md, "Ambient").
pub fn painted_tones() -> AmbientLight {
    AmbientLight {
        brightness: 0.0,
        ..default()
    }
}

/// Renders one frame offscreen at `size` after `setup` has built the scene, every glTF
/// scene has loaded with its textures and been posed ([`scene::GltfScene`]) and every mesh's
/// analysis has finished, and saves it as PNG.
///
/// `setup` adds systems or resources to the app (e.g. a `Startup` system spawning the scene);
/// the camera is spawned here, at `camera`.
pub fn render_still(
    size: UVec2,
    camera: CameraStart,
    out: &Path,
    setup: impl FnOnce(&mut App),
) -> Result<(), StillError> {
    render_still_with(|plugins| plugins, size, camera, out, setup)
}

/// [`render_still`] with the default plugins changed by `plugins` first (e.g.
/// [`scene::SceneFile::add_source`]).
pub fn render_still_with(
    plugins: impl FnOnce(PluginGroupBuilder) -> PluginGroupBuilder,
    size: UVec2,
    camera: CameraStart,
    out: &Path,
    setup: impl FnOnce(&mut App),
) -> Result<(), StillError> {
    let mut renderer = HeadlessRenderer::with_plugins(plugins(headless_plugins()), |app| {
        app.add_plugins(XToonPlugin::default());
        setup(app);
    })?;
    let target = renderer.add_render_target(size.x, size.y);
    renderer.world_mut().spawn((
        // A default camera (tonemapping on, which XToonMaterial skips), as a user's.
        Camera3d::default(),
        painted_tones(),
        Msaa::Sample4,
        HeadlessRenderer::target(&target),
        OrbitCamera::from_start(camera).transform(),
        // UI (an example's labels) draws on this camera: without a window there is no
        // default UI camera.
        bevy::ui::IsDefaultUiCamera,
    ));
    // Let Startup run and styles register their meshes, then wait for the analysis.
    let start = Instant::now();
    let mut idle_frames = 0;
    while idle_frames < 3 {
        renderer.update();
        let world = renderer.world_mut();
        let in_flight = world.resource::<MeshAnalysisRegistry>().in_flight();
        let building = world.resource::<ToneVolumeLibrary>().is_building()
            || world
                .get_resource::<InkLineAssets>()
                .is_some_and(InkLineAssets::is_building);
        let unstyled = unstyled_meshes(world);
        let scenes_ready = scene::scenes_ready(world).map_err(StillError::Scene)?;
        idle_frames = if scenes_ready
            && in_flight == 0
            && !building
            && unstyled == 0
            && tone_volumes_present(world)
        {
            idle_frames + 1
        } else {
            0
        };
        if start.elapsed() > ANALYSIS_TIMEOUT {
            return Err(StillError::AnalysisTimeout(ANALYSIS_TIMEOUT));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let frame = renderer.capture(&target)?;
    frame.save_png(out)?;
    Ok(())
}

/// Meshes with a style component that has not been applied yet (its material waits for a
/// tone volume, or the style systems have not run).
fn unstyled_meshes(world: &mut World) -> usize {
    let mut query = world.query_filtered::<&StyleSources, (With<Mesh3d>, Without<AppliedStyle>)>();
    query.iter(world).filter(|s| !s.is_empty()).count()
}

/// Whether every material's tone volume is in `Assets<Image>` (or failed to load), so a still
/// does not catch a volume that the asset server is still reading.
fn tone_volumes_present(world: &World) -> bool {
    let (Some(materials), Some(images), Some(server)) = (
        world.get_resource::<Assets<XToonMaterial>>(),
        world.get_resource::<Assets<Image>>(),
        world.get_resource::<AssetServer>(),
    ) else {
        return true;
    };
    materials.iter().all(|(_, material)| {
        let id = material.tone_volume.id();
        images.contains(id) || server.load_state(id).is_failed()
    })
}

/// The scene of a one-style example.
pub enum StyleScene {
    /// One shape built in code, at the origin, seen from [`CameraStart::default`].
    Single(MeshData),
    /// Three torus knots 0, 4 and 8 units behind each other, for the depth-driven styles.
    DepthRow,
}

/// Runs the example of one style, parsing the command line itself: `scene`'s meshes, each
/// spawned as `(Mesh3d(mesh), style)`, under [`spawn_sun`]. What an app does to use a style is
/// exactly that spawn; everything else here is the example harness.
pub fn run_style_example(title: &str, help: &str, scene: StyleScene, style: impl Bundle + Clone) {
    let (shape, places, camera) = match scene {
        StyleScene::Single(shape) => (shape, vec![Vec3::ZERO], CameraStart::default()),
        StyleScene::DepthRow => (
            shapes::torus_knot(2, 3, 0.22, 256, 32),
            [0.0, -4.0, -8.0]
                .into_iter()
                .enumerate()
                .map(|(i, z)| Vec3::new(1.6 * i as f32 - 1.2, 0.0, z))
                .collect(),
            CameraStart {
                eye: Vec3::new(0.0, 1.0, 4.5),
                target: Vec3::new(0.0, 0.0, -3.0),
            },
        ),
    };
    let mesh = mesh_from_triangles(&shape.positions, &shape.indices);
    let setup = move |mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>| {
        let mesh = meshes.add(mesh.clone());
        for at in &places {
            commands.spawn((
                Mesh3d(mesh.clone()),
                style.clone(),
                Transform::from_translation(*at),
            ));
        }
        spawn_sun(&mut commands);
    };
    run_example(title, help, &ExampleArgs::from_env(), camera, |app| {
        app.add_systems(Startup, setup);
    });
}

/// Runs an example: a window with an orbit camera and `help` on screen, or, with
/// `--screenshot`, one offscreen frame saved as PNG.
pub fn run_example(
    title: &str,
    help: &str,
    args: &ExampleArgs,
    camera: CameraStart,
    setup: impl FnOnce(&mut App),
) {
    run_example_with(|plugins| plugins, title, help, args, camera, setup);
}

/// [`run_example`] with the default plugins changed by `plugins` first (e.g.
/// [`scene::SceneFile::add_source`]).
pub fn run_example_with(
    plugins: impl FnOnce(PluginGroupBuilder) -> PluginGroupBuilder,
    title: &str,
    help: &str,
    args: &ExampleArgs,
    camera: CameraStart,
    setup: impl FnOnce(&mut App),
) {
    let lines = args.lines;
    let setup = move |app: &mut App| {
        setup(app);
        if lines {
            app.add_plugins(InkStyledEntities::default());
        }
    };
    if let Some(path) = &args.screenshot {
        match render_still_with(plugins, args.size, camera, path, setup) {
            Ok(()) => println!("{title}: wrote {}", path.display()),
            Err(error) => {
                eprintln!("{title}: {error}");
                std::process::exit(1);
            }
        }
        return;
    }
    run_window(plugins, title, help, camera, setup);
}

fn run_window(
    plugins: impl FnOnce(PluginGroupBuilder) -> PluginGroupBuilder,
    title: &str,
    help: &str,
    camera: CameraStart,
    setup: impl FnOnce(&mut App),
) {
    let mut app = App::new();
    let default_plugins = DefaultPlugins
        .set(WindowPlugin {
            primary_window: Some(Window {
                title: title.to_string(),
                ..default()
            }),
            ..default()
        })
        .set(xtoon_gltf_plugin());
    app.add_plugins((
        plugins(default_plugins),
        XToonPlugin::default(),
        OrbitCameraPlugin,
    ));
    setup(&mut app);
    let help = format!("{help}\nleft-drag: orbit   wheel: zoom");
    app.add_systems(Startup, move |mut commands: Commands| {
        let orbit = OrbitCamera::from_start(camera);
        commands.spawn((
            Camera3d::default(),
            painted_tones(),
            orbit,
            orbit.transform(),
        ));
        commands.spawn((
            Text::new(help.clone()),
            TextFont {
                font_size: FontSize::Px(15.0),
                ..default()
            },
            Node {
                position_type: PositionType::Absolute,
                top: Val::Px(8.0),
                left: Val::Px(8.0),
                ..default()
            },
        ));
    });
    app.run();
}
