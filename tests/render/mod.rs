//! Shared harness for the headless render tests.
//!
//! One render thread per test binary owns a [`HeadlessRenderer`]; tests send
//! it closures through [`with_renderer`] (the material alone) or
//! [`with_styled_renderer`] (the whole plugin: styles, analysis), so Bevy and
//! its pipelines are set up once and tests do not fight over the (software)
//! GPU. Entities a test spawns are despawned afterwards.
//!
//! Analytic scenes ([`View`], [`Sphere`], [`Plane`]) let a test predict each
//! pixel with `bevy_xtoon::material::cpu_mirror` and compare.

#![allow(
    dead_code,
    reason = "each test binary uses a different part of the harness"
)]

use std::{
    any::Any,
    collections::HashSet,
    io::Write,
    panic::{AssertUnwindSafe, catch_unwind, resume_unwind},
    sync::{Mutex, OnceLock, mpsc},
};

use bevy::{
    asset::RenderAssetUsages,
    camera::ScalingMode,
    image::{ImageAddressMode, ImageFilterMode, ImageSampler, ImageSamplerDescriptor},
    prelude::*,
    render::render_resource::{Extent3d, TextureDimension, TextureFormat},
};
use bevy_xtoon::XToonPlugin;
use bevy_xtoon::material::{
    XToonMaterial, XToonMaterialUniform,
    cpu_mirror::{self, Fragment, LightSample},
};
use xtoon_dev::render_capture::{CaptureError, CapturedFrame, HeadlessRenderer, gpu_required};

type Job = Box<dyn FnOnce(&mut HeadlessRenderer) + Send>;
type Worker = Result<Mutex<mpsc::Sender<Job>>, String>;

static WORKER: OnceLock<Worker> = OnceLock::new();
/// The renderer with [`XToonPlugin`], for tests of styles on animated or analysed meshes.
static STYLED_WORKER: OnceLock<Worker> = OnceLock::new();

fn worker() -> &'static Worker {
    start_worker(&WORKER, HeadlessRenderer::new)
}

fn styled_worker() -> &'static Worker {
    start_worker(&STYLED_WORKER, || {
        HeadlessRenderer::with_setup(|app| {
            app.add_plugins(XToonPlugin::default());
        })
    })
}

fn start_worker(
    cell: &'static OnceLock<Worker>,
    build: fn() -> Result<HeadlessRenderer, CaptureError>,
) -> &'static Worker {
    cell.get_or_init(|| {
        let (ready_sender, ready) = mpsc::channel::<Result<String, String>>();
        let (jobs, job_queue) = mpsc::channel::<Job>();
        let spawned = std::thread::Builder::new()
            .name("xtoon-render".to_owned())
            .stack_size(64 << 20)
            .spawn(move || match build() {
                Ok(mut renderer) => {
                    let _ = ready_sender.send(Ok(renderer.adapter_name()));
                    for job in job_queue {
                        job(&mut renderer);
                    }
                }
                Err(error) => {
                    let _ = ready_sender.send(Err(error.to_string()));
                }
            });
        if let Err(error) = spawned {
            return Err(format!("cannot start the render thread: {error}"));
        }
        match ready.recv() {
            Ok(Ok(adapter)) => {
                eprintln!("bevy_xtoon render tests run on: {adapter}");
                Ok(Mutex::new(jobs))
            }
            Ok(Err(reason)) => Err(reason),
            Err(_) => Err("the render thread died while starting Bevy".to_owned()),
        }
    })
}

/// Runs `body` on the shared renderer. Returns `None` (after printing why)
/// when no GPU adapter exists, unless `XTOON_REQUIRE_GPU=1`, in which case
/// the test fails.
pub fn with_renderer<T: Send + 'static>(
    test: &str,
    body: impl FnOnce(&mut HeadlessRenderer) -> T + Send + 'static,
) -> Option<T> {
    run_on(worker(), test, body)
}

/// [`with_renderer`] on a renderer that also has [`XToonPlugin`] (styles,
/// analysis, tone-volume presets).
pub fn with_styled_renderer<T: Send + 'static>(
    test: &str,
    body: impl FnOnce(&mut HeadlessRenderer) -> T + Send + 'static,
) -> Option<T> {
    run_on(styled_worker(), test, body)
}

fn run_on<T: Send + 'static>(
    worker: &'static Worker,
    test: &str,
    body: impl FnOnce(&mut HeadlessRenderer) -> T + Send + 'static,
) -> Option<T> {
    let sender = match worker {
        Ok(sender) => sender,
        Err(reason) => {
            assert!(
                !gpu_required(),
                "{test}: XTOON_REQUIRE_GPU=1 but no GPU adapter is usable: {reason}"
            );
            // Written past the test harness's output capture so the skip shows.
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED {test}: no GPU adapter ({reason}); install mesa-vulkan-drivers \
                 (lavapipe) or set XTOON_REQUIRE_GPU=1 to make this a failure"
            );
            return None;
        }
    };
    let (result_sender, result) = mpsc::channel::<Result<T, Box<dyn Any + Send>>>();
    let job: Job = Box::new(move |renderer| {
        let before = entity_set(renderer.world_mut());
        let outcome = catch_unwind(AssertUnwindSafe(|| body(renderer)));
        let cleaned = catch_unwind(AssertUnwindSafe(|| {
            let world = renderer.world_mut();
            for entity in entity_set(world).difference(&before) {
                if let Ok(entity) = world.get_entity_mut(*entity) {
                    entity.despawn();
                }
            }
            // Let the render world drop what the despawned entities left behind.
            renderer.update();
        }));
        let outcome = match (outcome, cleaned) {
            (Ok(_), Err(panic)) => Err(panic),
            (outcome, _) => outcome,
        };
        let _ = result_sender.send(outcome);
    });
    sender
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .send(job)
        .unwrap_or_else(|_| panic!("{test}: the render thread has stopped"));
    match result.recv() {
        Ok(Ok(value)) => Some(value),
        // Re-raised here with its message: the render thread's own panic
        // output lands in whichever test started that thread.
        Ok(Err(panic)) => match panic_message(&*panic) {
            Some(message) => panic!("{test}: {message}"),
            None => resume_unwind(panic),
        },
        Err(_) => panic!("{test}: the render thread stopped during the test"),
    }
}

/// Scene entities (meshes, lights, cameras: everything placed with a
/// `Transform`); screenshot requests and observers are left to Bevy, which
/// despawns them itself.
fn panic_message(payload: &(dyn Any + Send)) -> Option<String> {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_owned()))
}

fn entity_set(world: &mut World) -> HashSet<Entity> {
    world
        .query_filtered::<Entity, (With<Transform>, Without<ChildOf>)>()
        .iter(world)
        .collect()
}

/// Writes `frame` under `$CARGO_TARGET_TMPDIR`-like temp dir when
/// `XTOON_SAVE_FRAMES` is set, for looking at failures.
pub fn maybe_save(frame: &CapturedFrame, name: &str) {
    if std::env::var_os("XTOON_SAVE_FRAMES").is_none() {
        return;
    }
    let dir = std::env::temp_dir().join("bevy_xtoon_frames");
    if std::fs::create_dir_all(&dir).is_ok() {
        let path = dir.join(format!("{name}.png"));
        match frame.save_png(&path) {
            Ok(()) => eprintln!("saved {}", path.display()),
            Err(error) => eprintln!("could not save {name}: {error}"),
        }
    }
}

/// A 3D RGBA8 sRGB image filled by `texel(x, y, z)`, nearest-sampled and
/// clamped at the edges, with its bytes kept on the CPU for the mirror.
pub fn volume(size: [u32; 3], texel: impl Fn(u32, u32, u32) -> [u8; 4]) -> Image {
    let [width, height, depth] = size;
    let mut data = Vec::with_capacity((width * height * depth * 4) as usize);
    for z in 0..depth {
        for y in 0..height {
            for x in 0..width {
                data.extend_from_slice(&texel(x, y, z));
            }
        }
    }
    let mut image = Image::new(
        Extent3d {
            width,
            height,
            depth_or_array_layers: depth,
        },
        TextureDimension::D3,
        data,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    );
    image.sampler = ImageSampler::Descriptor(ImageSamplerDescriptor {
        address_mode_u: ImageAddressMode::ClampToEdge,
        address_mode_v: ImageAddressMode::ClampToEdge,
        address_mode_w: ImageAddressMode::ClampToEdge,
        mag_filter: ImageFilterMode::Nearest,
        min_filter: ImageFilterMode::Nearest,
        ..ImageSamplerDescriptor::nearest()
    });
    image
}

/// Clearly distinct colours for bands.
pub const PALETTE: [[u8; 4]; 8] = [
    [20, 20, 20, 255],
    [230, 40, 40, 255],
    [40, 200, 60, 255],
    [40, 70, 230, 255],
    [240, 220, 40, 255],
    [200, 60, 220, 255],
    [40, 220, 220, 255],
    [250, 250, 250, 255],
];

/// Camera lens.
#[derive(Debug, Clone, Copy)]
pub enum Lens {
    /// Vertical field of view in radians.
    Perspective { fov_y: f32 },
    /// Visible height in world units.
    Orthographic { height: f32 },
}

/// A camera whose rays the mirror can cast.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub position: Vec3,
    pub target: Vec3,
    pub lens: Lens,
    pub width: u32,
    pub height: u32,
}

impl View {
    pub fn perspective(position: Vec3, target: Vec3, size: u32) -> View {
        View {
            position,
            target,
            lens: Lens::Perspective {
                fov_y: std::f32::consts::FRAC_PI_4,
            },
            width: size,
            height: size,
        }
    }

    pub fn transform(&self) -> Transform {
        Transform::from_translation(self.position).looking_at(self.target, Vec3::Y)
    }

    pub fn forward(&self) -> Vec3 {
        self.transform().forward().as_vec3()
    }

    pub fn projection(&self) -> Projection {
        match self.lens {
            Lens::Perspective { fov_y } => Projection::Perspective(PerspectiveProjection {
                fov: fov_y,
                ..default()
            }),
            Lens::Orthographic { height } => Projection::Orthographic(OrthographicProjection {
                scaling_mode: ScalingMode::FixedVertical {
                    viewport_height: height,
                },
                ..OrthographicProjection::default_3d()
            }),
        }
    }

    /// Ray through the centre of pixel (`x`, `y`).
    pub fn ray(&self, x: u32, y: u32) -> (Vec3, Vec3) {
        let transform = self.transform();
        let aspect = self.width as f32 / self.height as f32;
        let ndc = Vec2::new(
            2.0 * (x as f32 + 0.5) / self.width as f32 - 1.0,
            1.0 - 2.0 * (y as f32 + 0.5) / self.height as f32,
        );
        let right = transform.right().as_vec3();
        let up = transform.up().as_vec3();
        let forward = transform.forward().as_vec3();
        match self.lens {
            Lens::Perspective { fov_y } => {
                let half = (fov_y * 0.5).tan();
                let dir = forward + right * ndc.x * half * aspect + up * ndc.y * half;
                (self.position, dir.normalize())
            }
            Lens::Orthographic { height } => {
                let origin = self.position
                    + right * ndc.x * height * 0.5 * aspect
                    + up * ndc.y * height * 0.5;
                (origin, forward)
            }
        }
    }

    /// Where `point` lands on the image, in pixels from the top-left corner
    /// (pixel (`x`, `y`) covers `[x, x + 1) × [y, y + 1)`): the inverse of
    /// [`View::ray`]. `None` behind a perspective camera.
    pub fn project(&self, point: Vec3) -> Option<Vec2> {
        let transform = self.transform();
        let aspect = self.width as f32 / self.height as f32;
        let offset = point - self.position;
        let along = |axis: Dir3| offset.dot(axis.as_vec3());
        let (right, up, depth) = (
            along(transform.right()),
            along(transform.up()),
            along(transform.forward()),
        );
        let ndc = match self.lens {
            Lens::Perspective { fov_y } => {
                if depth <= 0.0 {
                    return None;
                }
                let half = (fov_y * 0.5).tan();
                Vec2::new(right / (depth * half * aspect), up / (depth * half))
            }
            Lens::Orthographic { height } => {
                Vec2::new(right / (height * 0.5 * aspect), up / (height * 0.5))
            }
        };
        Some(Vec2::new(
            (ndc.x + 1.0) * 0.5 * self.width as f32,
            (1.0 - ndc.y) * 0.5 * self.height as f32,
        ))
    }

    /// Unit vector from `point` to the viewer.
    pub fn direction_to_viewer(&self, point: Vec3) -> Vec3 {
        match self.lens {
            Lens::Perspective { .. } => (self.position - point).normalize(),
            Lens::Orthographic { .. } => -self.forward(),
        }
    }

    pub fn depth(&self, point: Vec3) -> f32 {
        (point - self.position).dot(self.forward())
    }

    /// Spawns the camera: no MSAA, no tonemapping, no ambient light, transparent
    /// clear, so pixels hold exactly the tone the material looked up.
    pub fn spawn(&self, world: &mut World, target: &Handle<Image>) -> Entity {
        world
            .spawn((
                HeadlessRenderer::plain_camera(target),
                self.projection(),
                self.transform(),
            ))
            .id()
    }
}

/// Surface hit by a ray.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub distance: f32,
    pub point: Vec3,
    pub normal: Vec3,
}

/// An analytic sphere matching a `Sphere` mesh, for casting rays.
#[derive(Debug, Clone, Copy)]
pub struct RaySphere {
    pub center: Vec3,
    pub radius: f32,
}

impl RaySphere {
    pub fn intersect(&self, origin: Vec3, dir: Vec3) -> Option<Hit> {
        let oc = origin - self.center;
        let b = oc.dot(dir);
        let c = oc.length_squared() - self.radius * self.radius;
        let disc = b * b - c;
        if disc < 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        if t <= 0.0 {
            return None;
        }
        let point = origin + dir * t;
        Some(Hit {
            distance: t,
            point,
            normal: (point - self.center) / self.radius,
        })
    }

    /// A finely tessellated mesh, so interpolated normals follow the sphere.
    pub fn mesh(&self) -> Mesh {
        bevy::math::primitives::Sphere::new(self.radius)
            .mesh()
            .uv(96, 48)
    }

    pub fn transform(&self) -> Transform {
        Transform::from_translation(self.center)
    }
}

/// An analytic rectangle facing +normal.
#[derive(Debug, Clone, Copy)]
pub struct RayPlane {
    pub center: Vec3,
    pub normal: Vec3,
    pub half_size: Vec2,
}

impl RayPlane {
    /// A horizontal floor at height `y`.
    pub fn floor(y: f32, half: f32) -> RayPlane {
        RayPlane {
            center: Vec3::new(0.0, y, 0.0),
            normal: Vec3::Y,
            half_size: Vec2::splat(half),
        }
    }

    pub fn intersect(&self, origin: Vec3, dir: Vec3) -> Option<Hit> {
        let denom = dir.dot(self.normal);
        if denom >= -1e-6 {
            return None;
        }
        let t = (self.center - origin).dot(self.normal) / denom;
        if t <= 0.0 {
            return None;
        }
        let point = origin + dir * t;
        let rotation = Quat::from_rotation_arc(Vec3::Y, self.normal);
        let local = rotation.inverse() * (point - self.center);
        if local.x.abs() > self.half_size.x || local.z.abs() > self.half_size.y {
            return None;
        }
        Some(Hit {
            distance: t,
            point,
            normal: self.normal,
        })
    }

    pub fn mesh(&self) -> Mesh {
        bevy::math::primitives::Plane3d::new(Vec3::Y, self.half_size)
            .mesh()
            .subdivisions(8)
            .build()
    }

    pub fn transform(&self) -> Transform {
        Transform::from_translation(self.center)
            .with_rotation(Quat::from_rotation_arc(Vec3::Y, self.normal))
    }
}

/// Spawns `mesh` with `material` (both added to their asset stores).
pub fn spawn_toon(
    world: &mut World,
    mesh: Mesh,
    material: XToonMaterial,
    transform: Transform,
) -> (Entity, Handle<Mesh>, Handle<XToonMaterial>) {
    let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
    let material = world.resource_mut::<Assets<XToonMaterial>>().add(material);
    let entity = world
        .spawn((
            Mesh3d(mesh.clone()),
            MeshMaterial3d(material.clone()),
            transform,
        ))
        .id();
    (entity, mesh, material)
}

pub fn add_image(world: &mut World, image: Image) -> Handle<Image> {
    world.resource_mut::<Assets<Image>>().add(image)
}

/// What the mirror expects at one pixel.
#[derive(Debug, Clone, Copy)]
pub struct Expected {
    pub coords: Vec3,
    pub color: [u8; 4],
    /// The lookup sits near a texel boundary, so GPU rounding may pick the
    /// neighbour; such pixels are not compared.
    pub ambiguous: bool,
    /// n·v at the hit; small near silhouettes, where the tessellated mesh
    /// and the analytic surface differ.
    pub n_dot_v: f32,
}

/// Looks `coords` up like the GPU would, flagging lookups within `margin`
/// of a texel boundary on any axis.
pub fn expect_lookup(image: &Image, coords: Vec3, margin: f32, n_dot_v: f32) -> Expected {
    let color = cpu_mirror::sample_nearest(image, coords).unwrap_or([0, 0, 0, 0]);
    let mut ambiguous = false;
    for axis in 0..3 {
        for offset in [-margin, margin] {
            let mut shifted = coords;
            shifted[axis] += offset;
            if cpu_mirror::sample_nearest(image, shifted) != Some(color) {
                ambiguous = true;
            }
        }
    }
    Expected {
        coords,
        color,
        ambiguous,
        n_dot_v,
    }
}

/// Mirror prediction for a fragment of `object` at `hit`, seen in `pixel`.
pub fn expect_fragment(
    view: &View,
    object: &Object,
    hit: &Hit,
    pixel: (u32, u32),
    lights: &[LightSample],
    margin: f32,
) -> Expected {
    let to_viewer = view.direction_to_viewer(hit.point);
    let (curvature, saliency) = (object.attributes)(hit.point);
    let fragment = Fragment {
        world_position: hit.point,
        normal: hit.normal,
        to_viewer,
        depth: view.depth(hit.point),
        frag_xy: Vec2::new(pixel.0 as f32 + 0.5, pixel.1 as f32 + 0.5),
        viewport_size: Vec2::new(view.width as f32, view.height as f32),
        curvature,
        saliency,
    };
    let inputs = cpu_mirror::shade_inputs(&object.uniform, &fragment, lights);
    let coords = cpu_mirror::tone_coordinates(&object.uniform, &inputs);
    expect_lookup(&object.volume, coords, margin, hit.normal.dot(to_viewer))
}

/// Outcome of comparing a frame with the mirror.
#[derive(Debug, Default, Clone, Copy)]
pub struct Comparison {
    pub compared: usize,
    pub matched: usize,
}

impl Comparison {
    pub fn ratio(&self) -> f32 {
        if self.compared == 0 {
            0.0
        } else {
            self.matched as f32 / self.compared as f32
        }
    }
}

pub fn colors_close(a: [u8; 4], b: [u8; 4], tolerance: u8) -> bool {
    a.iter()
        .zip(b.iter())
        .all(|(x, y)| x.abs_diff(*y) <= tolerance)
}

/// Perceived brightness of an sRGB pixel (0-255 scale).
pub fn brightness(pixel: [u8; 4]) -> f32 {
    0.2126 * pixel[0] as f32 + 0.7152 * pixel[1] as f32 + 0.0722 * pixel[2] as f32
}

/// Distinct colours among `pixels`, merging colours within `tolerance`;
/// colours seen fewer than `min_count` times are ignored.
pub fn distinct_colors(
    pixels: &[[u8; 4]],
    tolerance: u8,
    min_count: usize,
) -> Vec<([u8; 4], usize)> {
    let mut clusters: Vec<([u8; 4], usize)> = Vec::new();
    for pixel in pixels {
        match clusters
            .iter_mut()
            .find(|(color, _)| colors_close(*color, *pixel, tolerance))
        {
            Some((_, count)) => *count += 1,
            None => clusters.push((*pixel, 1)),
        }
    }
    clusters.retain(|(_, count)| *count >= min_count);
    clusters
}

/// A directional light pointing along `direction` (from the light).
pub fn spawn_directional(world: &mut World, direction: Vec3, shadows: bool) -> Entity {
    world
        .spawn((
            DirectionalLight {
                illuminance: 10_000.0,
                shadow_maps_enabled: shadows,
                ..default()
            },
            Transform::default().looking_to(direction, Vec3::Y),
        ))
        .id()
}

/// A surface the mirror can intersect.
#[derive(Debug, Clone, Copy)]
pub enum Shape {
    Sphere(RaySphere),
    Plane(RayPlane),
}

impl Shape {
    pub fn intersect(&self, origin: Vec3, dir: Vec3) -> Option<Hit> {
        match self {
            Shape::Sphere(sphere) => sphere.intersect(origin, dir),
            Shape::Plane(plane) => plane.intersect(origin, dir),
        }
    }
}

/// One shaded object as the mirror sees it.
pub struct Object {
    pub shape: Shape,
    pub uniform: XToonMaterialUniform,
    pub volume: Image,
    /// (curvature, saliency) at a hit point.
    pub attributes: Box<dyn Fn(Vec3) -> (f32, f32)>,
}

impl Object {
    /// An object whose mesh has no X-Toon attributes (the shader's fallbacks).
    pub fn new(shape: Shape, material: &XToonMaterial, volume: &Image) -> Object {
        Object {
            shape,
            uniform: material.uniform(),
            volume: volume.clone(),
            attributes: Box::new(|_| {
                (
                    bevy_xtoon::material::FALLBACK_CURVATURE,
                    bevy_xtoon::material::FALLBACK_SALIENCY,
                )
            }),
        }
    }
}

/// A pixel's prediction: which object it shows and what it should hold.
#[derive(Debug, Clone, Copy)]
pub struct Prediction {
    pub object: usize,
    pub hit: Hit,
    pub expected: Expected,
}

/// Predicts every pixel of `view`: the nearest object hit and its colour.
/// `lights` gives the lights reaching a hit point.
pub fn predict(
    view: &View,
    objects: &[Object],
    lights: &dyn Fn(&Hit) -> Vec<LightSample>,
    margin: f32,
) -> Vec<Option<Prediction>> {
    let mut out = Vec::with_capacity((view.width * view.height) as usize);
    for y in 0..view.height {
        for x in 0..view.width {
            let (origin, dir) = view.ray(x, y);
            let nearest = objects
                .iter()
                .enumerate()
                .filter_map(|(index, object)| {
                    object.shape.intersect(origin, dir).map(|hit| (index, hit))
                })
                .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance));
            out.push(nearest.map(|(index, hit)| {
                let expected =
                    expect_fragment(view, &objects[index], &hit, (x, y), &lights(&hit), margin);
                Prediction {
                    object: index,
                    hit,
                    expected,
                }
            }));
        }
    }
    out
}

/// Compares RGB (or, with `alpha`, the alpha channel) of every unambiguous
/// prediction facing the viewer at least `min_n_dot_v`, optionally only for
/// one object.
pub fn compare(
    frame: &CapturedFrame,
    predictions: &[Option<Prediction>],
    object: Option<usize>,
    min_n_dot_v: f32,
    tolerance: u8,
    alpha: bool,
) -> Comparison {
    let mut result = Comparison::default();
    for (index, prediction) in predictions.iter().enumerate() {
        let Some(prediction) = prediction else {
            continue;
        };
        if object.is_some_and(|wanted| wanted != prediction.object) {
            continue;
        }
        let expected = prediction.expected;
        if expected.ambiguous || expected.n_dot_v < min_n_dot_v {
            continue;
        }
        let actual = frame.pixels[index];
        result.compared += 1;
        let close = if alpha {
            actual[3].abs_diff(expected.color[3]) <= tolerance
        } else {
            let mut want = expected.color;
            want[3] = actual[3];
            colors_close(actual, want, tolerance)
        };
        if close {
            result.matched += 1;
        }
    }
    result
}

/// Asserts that at least `min_ratio` of at least `min_compared` pixels match.
pub fn assert_matches(what: &str, comparison: Comparison, min_compared: usize, min_ratio: f32) {
    assert!(
        comparison.compared >= min_compared,
        "{what}: only {} pixels could be compared (want {min_compared})",
        comparison.compared
    );
    assert!(
        comparison.ratio() >= min_ratio,
        "{what}: {} of {} pixels match the CPU mirror ({:.3}, want {min_ratio})",
        comparison.matched,
        comparison.compared,
        comparison.ratio()
    );
}

/// What a render test asks of the CPU prediction: pixels facing the viewer at least
/// `min_n_dot_v` are compared (RGB within 3 levels), and at least `min_ratio` of at least
/// `min_compared` must match; `margin` is the prediction's ambiguity margin at band edges.
#[derive(Clone, Copy, Debug)]
pub struct Demand {
    pub margin: f32,
    pub min_n_dot_v: f32,
    pub min_compared: usize,
    pub min_ratio: f32,
}

impl Demand {
    /// Lit toon bands on a sphere filling most of the frame.
    pub const LIT_BANDS: Demand = Demand {
        margin: 0.02,
        min_n_dot_v: 0.15,
        min_compared: 1500,
        min_ratio: 0.97,
    };
}

/// Predicts `objects` under unshadowed directional lights shining along `lights` and
/// asserts that `frame` matches as `demand` says.
pub fn assert_lit_as_predicted(
    what: &str,
    frame: &CapturedFrame,
    view: &View,
    objects: &[Object],
    lights: &[Vec3],
    demand: Demand,
) {
    let samples: Vec<LightSample> = lights
        .iter()
        .map(|direction| directional_sample(*direction, 1.0))
        .collect();
    let predictions = predict(view, objects, &|_| samples.clone(), demand.margin);
    assert_matches(
        what,
        compare(frame, &predictions, None, demand.min_n_dot_v, 3, false),
        demand.min_compared,
        demand.min_ratio,
    );
}

/// A directional light's sample: towards the light, unit weight.
pub fn directional_sample(direction: Vec3, shadow: f32) -> LightSample {
    LightSample {
        direction_to_light: -direction.normalize(),
        weight: 1.0,
        shadow,
    }
}
