//! The paper's figures reproduced side by side, and a manga panel:
//! `xtoon report figures --out-dir docs/figures`.
//!
//! Each comparison sets the ordinary effect beside the extended one, as Byun & Jung's
//! figures do, on the shared meshes (`$XTOON_MESHES`, and `$XTOON_GLTF` for the panel's
//! fox), framed per mesh from a three-quarter view on a paper-white ground:
//!
//! | figure | panels |
//! |---|---|
//! | Fig. 10 | the car: `debug-saliency`, `xtoon-highlight`, `saliency-highlight`, the volume |
//! | Figs. 11–12 | the koala and Dancing Girl: `debug-curvature`, `xtoon-backlight`, `curvature-silhouette`, the volume |
//! | Fig. 13 | screen tone (dots, lines, hatching) on Spot, the fox and Nefertiti, inked |
//! | Fig. 14 | gradation on the same three, inked |
//! | Figs. 15–16 | out-focusing on a row of Spots receding from the camera, with the depth texture and alpha map |
//!
//! Under each comparison pair a difference image (extended minus ordinary) shows what the
//! extension changed. Every figure is also measured ([`Measure`]), from readout renders of
//! the same view whose tone volume is a grey ramp, so each pixel's grey byte is the
//! quantity the material looked up (saliency, curvature or n·l):
//!
//! * Fig. 10: the share of highlight pixels over the 20 % most salient covered pixels,
//!   `saliency-highlight` over `xtoon-highlight`, at least [`MIN_HIGHLIGHT_FOCUS_RATIO`].
//! * Figs. 11–12: among pixels in the silhouette's reach (n·v from [`BAND_N_DOT_V`]),
//!   the share of dark pixels where curvature is high (κ ≥ [`HIGH_CURVATURE`]) minus where
//!   it is low (κ ≤ [`LOW_CURVATURE`]): at least [`MIN_BAND_CONTRAST`] for
//!   `curvature-silhouette`, at most [`MAX_ORDINARY_BAND_CONTRAST`] for `xtoon-backlight`.
//! * Fig. 13: tone pixels on the lit side (n·l ≥ [`LIT_N_DOT_L`]) at most
//!   [`MAX_LIT_TONE`] of it; on the shadow side (n·l ≤ [`SHADOW_N_DOT_L`]) at least
//!   [`MIN_SHADOW_TONE`], so the measure cannot pass on an empty picture.
//! * Figs. 15–16: over each Spot's pixels near its silhouette (n·v below
//!   [`SILHOUETTE_N_DOT_V`]), the mean alpha falls with the Spot's depth, by at least
//!   [`MIN_ALPHA_DROP`] from the nearest to the farthest, and each Spot's median pixel
//!   stays within [`MAX_ALPHA_MAP_ERROR`] of what the alpha map gives for its n·v and
//!   depth (read back per pixel). This figure is rendered at [`FULL_SIDE`] at least, whatever
//!   the size asked for: below it the farthest Spot's band is a pixel or two wide.
//!
//! The manga panel composes the styles in one frame: the textured glTF fox (or the fox OBJ
//! without `$XTOON_GLTF`) in screen tone, the car with saliency highlights, Dancing Girl
//! with a curvature silhouette, all inked, on a cross-hatched ground, out-of-focus busts
//! behind.
//!
//! Rendering is deterministic (one sun, fixed cameras, the fox's pose held at a fixed time),
//! so running the command again redraws the same pictures.

mod measures;
mod picture;

pub use measures::*;
use picture::*;

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use bevy::ecs::system::EntityCommands;
use bevy::prelude::*;
use image::{RgbaImage, imageops};

use bevy_xtoon::ink::InkLines;
use bevy_xtoon::style::{
    CurvatureSilhouette, DepthScale, OutFocusing, SaliencyHighlight, ScreenTone, StylePreset,
    TonePattern, XToonDepth,
};
use bevy_xtoon::volume::{Preset, ToneVolume};
use xtoon_dev::scene::{GltfScene, SceneAnimation, SceneClip, SceneFile, ScenePlugin};
use xtoon_dev::showcase::{
    StillError, mesh_from_triangles, normalized_positions, render_still_with, spawn_sun,
    style_preset,
};

/// Long side, in pixels, of every full-size picture.
pub const FULL_SIDE: u32 = 1024;
/// Width of the full-size manga panel (its height is 5/8 of it).
pub const PANEL_WIDTH: u32 = 1600;
/// The smallest `--size` the measures stay meaningful at.
pub const MIN_SIDE: u32 = 256;

/// Figs. 15–16: eq. 7's D of the farthest Spot. The preset's transparent band widens with
/// D up to about 0.56; beyond, z saturates and the band is narrowed to fit (see
/// [`Preset::OutFocus`]), so the row spans the widening range.
const FIG_15_FARTHEST_D: f32 = 0.55;
/// Vertical field of view of the cameras (Bevy's default perspective).
const FOV_Y: f32 = std::f32::consts::FRAC_PI_4;
/// Share of the frame the subject's bounds may fill, per side.
const FILL: f32 = 0.92;

/// What `xtoon report figures` reads.
#[derive(Clone, Debug)]
pub struct FigureSources {
    /// `../shared/meshes`: the car, fox, Dancing Girl, Spot and Nefertiti OBJs.
    pub meshes: PathBuf,
    /// `../shared/gltf`: the textured fox of the manga panel; without it the panel
    /// uses the fox OBJ.
    pub gltf: Option<PathBuf>,
}

/// What [`write_figures`] made.
#[derive(Clone, Debug)]
pub struct FiguresReport {
    /// Every measure, in figure order.
    pub measures: Vec<Measure>,
    /// The files written, README last.
    pub written: Vec<PathBuf>,
    /// docs/figures/README.md's text.
    pub markdown: String,
}

impl FiguresReport {
    /// Whether every measure passed.
    pub fn passed(&self) -> bool {
        self.measures.iter().all(|m| m.passed)
    }
}

/// Inserts a style (and what else a scene item carries) on an entity.
type Styler = Arc<dyn Fn(&mut EntityCommands, &mut Assets<Image>) + Send + Sync>;

/// What a scene item draws.
#[derive(Clone)]
enum Body {
    Mesh(Mesh),
    Gltf(SceneFile),
}

/// One object of a [`Shot`].
#[derive(Clone)]
struct Item {
    body: Body,
    transform: Transform,
    style: Styler,
    lines: Option<InkLines>,
}

/// A picture: items, a camera and a ground colour.
struct Shot {
    items: Vec<Item>,
    eye: Vec3,
    target: Vec3,
    size: UVec2,
    background: Color,
}

fn preset_styler(name: &str, volume: Option<ToneVolume>) -> Result<Styler, String> {
    let preset: StylePreset = style_preset(name)?;
    Ok(Arc::new(move |entity, images| {
        let volume = volume.as_ref().map(|v| images.add(v.to_image()));
        preset.insert(entity, volume);
    }))
}

fn component_styler(style: impl Component + Clone) -> Styler {
    Arc::new(move |entity, _| {
        entity.insert(style.clone());
    })
}

/// Renders `shot` and returns the picture (also saved at `out`).
fn render_shot(shot: Shot, out: &Path) -> Result<RgbaImage, String> {
    let scene_file = shot.items.iter().find_map(|item| match &item.body {
        Body::Gltf(file) => Some(file.clone()),
        Body::Mesh(_) => None,
    });
    let camera = xtoon_dev::showcase::CameraStart {
        eye: shot.eye,
        target: shot.target,
    };
    let items = shot.items;
    let background = shot.background;
    render_still_with(
        |plugins| match &scene_file {
            Some(file) => file.add_source(plugins),
            None => plugins,
        },
        shot.size,
        camera,
        out,
        move |app| {
            app.insert_resource(ClearColor(background))
                .add_plugins(ScenePlugin)
                .add_systems(
                    Startup,
                    move |mut commands: Commands,
                          server: Res<AssetServer>,
                          mut meshes: ResMut<Assets<Mesh>>,
                          mut images: ResMut<Assets<Image>>| {
                        for item in &items {
                            let mut entity = match &item.body {
                                Body::Mesh(mesh) => commands
                                    .spawn((Mesh3d(meshes.add(mesh.clone())), item.transform)),
                                Body::Gltf(file) => {
                                    // The scene frames itself with its own transform, so
                                    // the placement goes on a parent.
                                    let parent =
                                        commands.spawn((item.transform, Visibility::Visible)).id();
                                    let mut scene = commands.spawn((
                                        GltfScene::load(&server, file),
                                        SceneAnimation {
                                            clip: SceneClip::First,
                                            hold_at: Some(0.4),
                                        },
                                        ChildOf(parent),
                                    ));
                                    scene.insert(Transform::IDENTITY);
                                    scene
                                }
                            };
                            (item.style)(&mut entity, &mut images);
                            if let Some(lines) = item.lines {
                                entity.insert(lines);
                            }
                        }
                        spawn_sun(&mut commands);
                    },
                );
        },
    )
    .map_err(|e: StillError| format!("{}: {e}", out.display()))?;
    image::open(out)
        .map(|i| i.to_rgba8())
        .map_err(|e| format!("{}: {e}", out.display()))
}

/// A folder for the renders that are measured but not shown (removed after each use).
fn scratch_dir() -> std::io::Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("xtoon_figures_{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

/// A Bevy mesh and its placed positions.
type PlacedMesh = (Mesh, Vec<Vec3>);

/// A mesh file, centred, scaled to a bounding-box diagonal of 2 and turned by `turn`,
/// with its placed positions (for framing).
fn placed_mesh(path: &Path, turn: Quat) -> Result<PlacedMesh, String> {
    let loaded =
        xtoon_geometry::io::load_mesh(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let turned: Vec<Vec3> = loaded.positions.iter().map(|p| turn * *p).collect();
    let positions = normalized_positions(&turned);
    Ok((mesh_from_triangles(&positions, &loaded.indices), positions))
}

/// The camera that sees `points` from `direction` (target towards eye) filling [`FILL`] of
/// an `aspect` (width / height) frame: looking along −`direction` from the nearest eye
/// whose perspective frustum holds every point, the slack axis centred. Returns
/// (eye, target).
///
/// In camera axes (right r, up u, forward f) a point p is inside when
/// |(p − e)·r| ≤ tₓ (p − e)·f and likewise for u. Each pair of planes gives the eye's
/// lateral offset and the farthest-forward depth that keeps it tight; the eye takes the
/// offsets and the lesser depth.
fn frame_points(points: &[Vec3], direction: Vec3, aspect: f32) -> (Vec3, Vec3) {
    let forward = -direction.normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    let tan_y = (FOV_Y * 0.5).tan() * FILL;
    let tan_x = tan_y * aspect;
    // (lateral offset, depth along forward) of the eye for one axis.
    let fit = |axis: Vec3, tan: f32| {
        let (mut plus, mut minus) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
        for p in points {
            let (a, c) = (p.dot(axis), p.dot(forward));
            plus = plus.max(a - tan * c);
            minus = minus.max(-a - tan * c);
        }
        ((plus - minus) * 0.5, -(plus + minus) / (2.0 * tan))
    };
    let (x, depth_x) = fit(right, tan_x);
    let (y, depth_y) = fit(up, tan_y);
    let eye = right * x + up * y + forward * depth_x.min(depth_y);
    let nearest = points
        .iter()
        .map(|p| (*p - eye).dot(forward))
        .fold(f32::INFINITY, f32::min);
    let farthest = points
        .iter()
        .map(|p| (*p - eye).dot(forward))
        .fold(0.0f32, f32::max);
    (eye, eye + forward * (0.5 * (nearest + farthest)).max(1e-3))
}

/// The axis a readout's grey ramp runs along.
#[derive(Clone, Copy, Debug)]
enum RampAxis {
    X,
    Y,
    Z,
}

/// A grey ramp along `axis`: each pixel's grey byte is the coordinate the material looked
/// up on that axis, times 255.
fn grey_ramp(axis: RampAxis) -> ToneVolume {
    let texels = (0..=255u8).map(|v| [v, v, v, 255]).collect();
    let (w, h, d) = match axis {
        RampAxis::X => (256, 1, 1),
        RampAxis::Y => (1, 256, 1),
        RampAxis::Z => (1, 1, 256),
    };
    ToneVolume::new(w, h, d, texels).expect("a valid ramp")
}

/// A mesh to picture, its file, turn and view direction.
struct Subject {
    stem: &'static str,
    file: &'static str,
    credit: &'static str,
    turn: Quat,
    direction: Vec3,
}

const CAR: Subject = Subject {
    stem: "car",
    file: "lamborghini_huracan_gt3.obj",
    credit: "this work is based on \"Lamborghini Huracan GT3 - Squadra Corse SDC\" \
             (https://sketchfab.com/3d-models/lamborghini-huracan-gt3-squadra-corse-sdc-648132e9899844c69b89afb1f1585353) \
             by SDC (https://sketchfab.com/3Duae) licensed under CC-BY-4.0 \
             (http://creativecommons.org/licenses/by/4.0/)",
    turn: Quat::IDENTITY,
    direction: Vec3::new(0.35, 0.5, 1.45),
};

/// Spot faces −z: turned to a three-quarter view.
fn spot_turn() -> Quat {
    Quat::from_rotation_y(0.8 * std::f32::consts::PI)
}

const KOALA_CREDIT: &str =
    "Koala by YahooJAPAN (thingiverse.com/thing:182225), remeshed in odedstein-meshes, CC BY 3.0";
const GIRL_CREDIT: &str = "Dancing Girl (Thorvaldsen) 3D scan by Geoffrey Marchal, decimated by \
     Keijiro Takahashi (github.com/keijiro/DanishStatues), CC BY 4.0";
const SPOT_CREDIT: &str = "Spot by Keenan Crane, CC0 1.0";
const FOX_CREDIT: &str = "Fox model by PixelMannen (CC0); rigging and animation by tomkranis \
     (CC BY 4.0); glTF conversion by @AsoboStudio and @scurest (CC BY 4.0); from the Khronos \
     glTF Sample Assets";
const NEFERTITI_CREDIT: &str =
    "Nefertiti bust scanned by Nora Al-Badri and Jan Nikolai Nelles, public domain";

/// Figs. 11–12's subjects: the koala stands in for the paper's deer (the fox OBJ, 290
/// welded vertices, is too coarse for curvature), Dancing Girl for its ballerina.
fn subjects_11_12() -> [Subject; 2] {
    [
        Subject {
            stem: "koala",
            file: "koala.obj",
            credit: KOALA_CREDIT,
            turn: Quat::IDENTITY,
            direction: Vec3::new(0.7, 0.3, 1.0),
        },
        Subject {
            stem: "dancing_girl",
            file: "dancing_girl.obj",
            credit: GIRL_CREDIT,
            turn: Quat::IDENTITY,
            direction: Vec3::new(0.5, 0.15, 1.0),
        },
    ]
}

fn subjects_13_14() -> [Subject; 3] {
    [
        Subject {
            stem: "spot",
            file: "spot_triangulated.obj",
            credit: SPOT_CREDIT,
            turn: spot_turn(),
            direction: Vec3::new(0.3, 0.3, 1.0),
        },
        Subject {
            stem: "fox",
            file: "fox.obj",
            credit: FOX_CREDIT,
            turn: Quat::IDENTITY,
            direction: Vec3::new(0.9, 0.35, 1.0),
        },
        Subject {
            stem: "nefertiti",
            file: "nefertiti_lowres.obj",
            credit: NEFERTITI_CREDIT,
            turn: Quat::IDENTITY,
            direction: Vec3::new(0.6, 0.2, 1.0),
        },
    ]
}

/// Renders the figures and the panel into `out_dir` (created if missing) with pictures
/// `side` pixels on their long side ([`FULL_SIDE`] for the documented set; the panel is
/// `side` × 25/16 wide), measures them and writes `README.md` with captions and measures.
pub fn write_figures(
    out_dir: &Path,
    sources: &FigureSources,
    side: u32,
) -> Result<FiguresReport, Box<dyn std::error::Error>> {
    if side < MIN_SIDE {
        return Err(format!("--size {side}: the figures need at least {MIN_SIDE} pixels").into());
    }
    std::fs::create_dir_all(out_dir)?;
    let mut figures = Figures {
        out_dir: out_dir.to_owned(),
        sources: sources.clone(),
        side,
        measures: Vec::new(),
        written: Vec::new(),
        md: String::new(),
        placed: HashMap::new(),
    };
    figures.header()?;
    figures.manga_panel()?;
    figures.fig_10()?;
    figures.figs_11_12()?;
    figures.fig_13()?;
    figures.fig_14()?;
    figures.figs_15_16()?;
    figures.measures_table()?;
    let readme = out_dir.join("README.md");
    super::write_report(&readme, &figures.md)?;
    figures.written.push(readme);
    Ok(FiguresReport {
        measures: figures.measures,
        written: figures.written,
        markdown: figures.md,
    })
}

struct Figures {
    out_dir: PathBuf,
    sources: FigureSources,
    side: u32,
    measures: Vec<Measure>,
    written: Vec<PathBuf>,
    md: String,
    /// Meshes read and placed, by file and turn: each file is read and analysed for its
    /// normals once, however many pictures show it.
    placed: HashMap<(&'static str, [u32; 4]), PlacedMesh>,
}

impl Figures {
    /// The shared mesh `file`, placed by [`placed_mesh`], read once per turn.
    fn placed(&mut self, file: &'static str, turn: Quat) -> Result<PlacedMesh, String> {
        let key = (file, turn.to_array().map(f32::to_bits));
        if let Some(found) = self.placed.get(&key) {
            return Ok(found.clone());
        }
        let placed = placed_mesh(&self.sources.meshes.join(file), turn)?;
        self.placed.insert(key, placed.clone());
        Ok(placed)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.out_dir.join(name)
    }

    /// `subject` alone in `style`, from its framed three-quarter view, square.
    fn subject_shot(
        &mut self,
        subject: &Subject,
        style: Styler,
        lines: Option<InkLines>,
        background: Color,
    ) -> Result<Shot, String> {
        let (mesh, positions) = self.placed(subject.file, subject.turn)?;
        let (eye, target) = frame_points(&positions, subject.direction, 1.0);
        Ok(Shot {
            items: vec![Item {
                body: Body::Mesh(mesh),
                transform: Transform::IDENTITY,
                style,
                lines,
            }],
            eye,
            target,
            size: UVec2::splat(self.side),
            background,
        })
    }

    /// Renders `subject` in `style` on paper into the figures' `<stem>_<name>.png`.
    fn render_subject(
        &mut self,
        subject: &Subject,
        name: &str,
        style: Styler,
        lines: Option<InkLines>,
    ) -> Result<RgbaImage, Box<dyn std::error::Error>> {
        let path = self.path(&format!("{}_{name}.png", subject.stem));
        let picture = render_shot(self.subject_shot(subject, style, lines, PAPER)?, &path)?;
        self.written.push(path);
        Ok(picture)
    }

    /// Renders `subject` for a measure only, outside the figures' folder.
    fn render_hidden(
        &mut self,
        subject: &Subject,
        style: Styler,
        background: Color,
    ) -> Result<RgbaImage, Box<dyn std::error::Error>> {
        let dir = scratch_dir()?;
        let shot = self.subject_shot(subject, style, None, background)?;
        let picture = render_shot(shot, &dir.join(format!("{}.png", subject.stem)));
        let _ = std::fs::remove_dir_all(&dir);
        Ok(picture?)
    }

    /// Per-pixel readout of `subject` in `preset` with a grey ramp along `axis`.
    fn readout(
        &mut self,
        subject: &Subject,
        preset: &str,
        axis: RampAxis,
    ) -> Result<Vec<Option<f64>>, Box<dyn std::error::Error>> {
        let style = preset_styler(preset, Some(grey_ramp(axis)))?;
        Ok(readout(&self.render_hidden(subject, style, Color::NONE)?))
    }

    /// Ink lines for the pictures that carry them, about as wide for the picture's size as
    /// the default 2 px are at 800 px.
    fn lines(&self) -> InkLines {
        InkLines::default().with_width((self.side as f32 / 400.0).max(1.5))
    }

    fn save(&mut self, image: &RgbaImage, name: &str) -> Result<(), Box<dyn std::error::Error>> {
        let path = self.path(name);
        image.save(&path)?;
        self.written.push(path);
        Ok(())
    }

    /// A comparison `name`: `subject` in the three `presets` (debug view, ordinary,
    /// extended), each saved as `<stem>_<preset>.png`, composed with `volume`'s slices in a
    /// row and the difference centred under the pair. Returns the three pictures.
    fn comparison(
        &mut self,
        name: &str,
        subject: &Subject,
        presets: [&str; 3],
        volume: Preset,
    ) -> Result<[RgbaImage; 3], Box<dyn std::error::Error>> {
        let mut panels = Vec::with_capacity(3);
        for preset in presets {
            panels.push(self.render_subject(
                subject,
                preset,
                preset_styler(preset, None)?,
                None,
            )?);
        }
        let volume = volume_sheet(volume, false);
        let difference = difference_image(&panels[1], &panels[2]);
        self.save(&difference, &format!("{name}_difference.png"))?;
        let cell = self.side / 2;
        let smooth = imageops::FilterType::Triangle;
        let rows = vec![
            vec![
                Some(fit_cell(&panels[0], cell, smooth)),
                Some(fit_cell(&panels[1], cell, smooth)),
                Some(fit_cell(&panels[2], cell, smooth)),
                Some(fit_cell(&volume, cell, imageops::FilterType::Nearest)),
            ],
            vec![None, Some(fit_cell(&difference, cell, smooth)), None],
        ];
        self.save(&compose(&rows, cell), &format!("{name}.png"))?;
        Ok(panels.try_into().expect("three panels"))
    }

    fn header(&mut self) -> Result<(), std::fmt::Error> {
        writeln!(
            self.md,
            "# Figures\n\nGenerated by `cargo run --release --bin xtoon -- report figures --out-dir \
             docs/figures` (meshes from `$XTOON_MESHES`, the fox scene from `$XTOON_GLTF`), \
             {side} px pictures. Each comparison shows, left to right: the quantity's debug view \
             (blue 0 to red 1), the ordinary X-Toon effect, the paper's extended effect with \
             the same light and camera, and the tone volume's slices (z = 0 first); under \
             the pair, the difference (red: the extended picture is brighter there, blue: \
             darker). The measures at the end are checked by the command, and in CI at a \
             reduced size (`--size 320`).\n",
            side = self.side
        )
    }

    fn manga_panel(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        let width = self.side * PANEL_WIDTH / FULL_SIDE;
        let height = width * 5 / 8;
        let tile = tone_tile(self.side);
        let inked = Some(self.lines());
        let mut items = Vec::new();
        // A ground sheet that takes the characters' cast shadows as hatching.
        let ground = Mesh::from(Plane3d::default().mesh().size(14.0, 14.0));
        items.push(Item {
            body: Body::Mesh(ground),
            transform: Transform::from_xyz(0.0, -0.62, -2.0),
            style: component_styler(ScreenTone {
                pattern: TonePattern::CrossHatching,
                tile_px: tile,
                ..default()
            }),
            lines: None,
        });
        // The fox, a character: the textured glTF when there, the OBJ otherwise.
        let fox_transform = Transform::from_xyz(-1.05, -0.05, 0.9)
            .with_rotation(Quat::from_rotation_y(0.9))
            .with_scale(Vec3::splat(1.1));
        let fox_style = component_styler(ScreenTone {
            tile_px: tile,
            ..default()
        });
        match self
            .sources
            .gltf
            .as_ref()
            .map(|d| d.join("Fox.glb"))
            .filter(|p| p.exists())
        {
            Some(path) => items.push(Item {
                body: Body::Gltf(SceneFile::at(&path)?),
                transform: fox_transform,
                style: fox_style,
                lines: inked,
            }),
            None => {
                let (fox, _) = self.placed("fox.obj", Quat::IDENTITY)?;
                items.push(Item {
                    body: Body::Mesh(fox),
                    transform: fox_transform,
                    style: fox_style,
                    lines: inked,
                });
            }
        }
        // The car, a prop: saliency highlights on its salient parts.
        let (car, _) = self.placed(CAR.file, Quat::from_rotation_y(-0.5))?;
        items.push(Item {
            body: Body::Mesh(car),
            transform: Transform::from_xyz(0.85, -0.22, 0.1).with_scale(Vec3::splat(1.7)),
            style: component_styler(SaliencyHighlight::default()),
            lines: inked,
        });
        // Dancing Girl in the middle ground, her silhouette thickening where she bulges.
        let (girl, _) = self.placed("dancing_girl.obj", Quat::from_rotation_y(0.4))?;
        items.push(Item {
            body: Body::Mesh(girl),
            transform: Transform::from_xyz(-0.25, 0.45, -2.3).with_scale(Vec3::splat(1.35)),
            style: component_styler(CurvatureSilhouette::default()),
            lines: inked,
        });
        // Busts in the background, out of focus.
        let (bust, _) = self.placed("nefertiti_lowres.obj", Quat::from_rotation_y(0.5))?;
        let (spot, _) = self.placed("spot_triangulated.obj", spot_turn())?;
        let far = OutFocusing {
            far: 14.0,
            ..default()
        };
        for (mesh, at) in [
            (bust.clone(), Vec3::new(-2.6, 0.2, -5.5)),
            (spot.clone(), Vec3::new(2.9, -0.1, -6.5)),
            (bust, Vec3::new(1.2, 0.2, -8.5)),
            (spot, Vec3::new(-0.9, -0.1, -9.5)),
        ] {
            items.push(Item {
                body: Body::Mesh(mesh),
                transform: Transform::from_translation(at).with_scale(Vec3::splat(1.3)),
                style: component_styler(far.clone()),
                lines: None,
            });
        }
        let path = self.path("manga_panel.png");
        render_shot(
            Shot {
                items,
                eye: Vec3::new(0.0, 0.75, 3.95),
                target: Vec3::new(0.0, 0.2, -1.0),
                size: UVec2::new(width, height),
                background: PAPER,
            },
            &path,
        )?;
        self.written.push(path);
        writeln!(
            self.md,
            "## The manga panel\n\n![a manga panel in the crate's styles](manga_panel.png)\n\n\
             Paper-white ground; ink lines on the characters and props. The textured glTF \
             fox wears halftone screen tone on its shadow side; the car (Fig. 10's) has \
             saliency highlights; Dancing Girl a curvature silhouette; the ground sheet takes \
             the cast shadows as cross-hatching; the busts and cows behind (Nefertiti, Spot) \
             are out of focus. Credits: {FOX_CREDIT}; {}; {GIRL_CREDIT}; {NEFERTITI_CREDIT}; \
             {SPOT_CREDIT}.\n",
            CAR.credit
        )?;
        Ok(())
    }

    fn fig_10(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        let saliency = self.readout(&CAR, "debug-saliency", RampAxis::Z)?;
        let [_, ordinary, extended] = self.comparison(
            "fig10_car",
            &CAR,
            ["debug-saliency", "xtoon-highlight", "saliency-highlight"],
            Preset::SaliencyHighlight,
        )?;
        let (ordinary_share, ordinary_count) = highlight_share_on_salient(&ordinary, &saliency);
        let (extended_share, extended_count) = highlight_share_on_salient(&extended, &saliency);
        let floor = (self.side * self.side / 2000) as usize;
        self.measures.push(Measure::at_least(
            "Fig. 10",
            format!(
                "share of highlight pixels on the top-20 % salient region, saliency-highlight \
                 ({extended_share:.3} of {extended_count}) over xtoon-highlight \
                 ({ordinary_share:.3} of {ordinary_count})"
            ),
            if ordinary_count >= floor && extended_count >= floor {
                extended_share / ordinary_share.max(1e-9)
            } else {
                0.0
            },
            MIN_HIGHLIGHT_FOCUS_RATIO,
        ));
        writeln!(
            self.md,
            "## Fig. 10: saliency highlight on a car\n\n[![Fig. 10](fig10_car.png)](fig10_car.png)\n\n\
             Look for: the ordinary highlight opens wherever the mirrored light meets the eye, \
             flat panels included; the saliency highlight only where the car is salient as \
             well (wheels, brakes, vents, edges). Mesh: {}. Volume: `saliency_highlight` \
             (z = saliency · (r·l), eq. 4).\n",
            CAR.credit
        )?;
        Ok(())
    }

    fn figs_11_12(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        writeln!(
            self.md,
            "## Figs. 11–12: curvature silhouette\n\nLook for: the ordinary backlight draws an \
             even rim wherever n·v is small; the curvature silhouette inks a band that \
             thickens where the surface bulges (snout, ears, knees, head) and thins on flat or \
             concave parts. Volume: `curvature_silhouette` (z = curvature · (n·v), eq. 5).\n"
        )?;
        for subject in subjects_11_12() {
            let curvature = self.readout(&subject, "debug-curvature", RampAxis::Z)?;
            let n_dot_v = self.readout(&subject, "xtoon-backlight", RampAxis::Y)?;
            let name = format!("fig11_{}", subject.stem);
            let [_, ordinary, extended] = self.comparison(
                &name,
                &subject,
                ["debug-curvature", "xtoon-backlight", "curvature-silhouette"],
                Preset::CurvatureSilhouette,
            )?;
            let extended_contrast = band_contrast(&extended, &curvature, &n_dot_v);
            let ordinary_contrast = band_contrast(&ordinary, &curvature, &n_dot_v);
            let figure = format!("Figs. 11–12 ({})", subject.stem);
            self.measures.push(Measure::at_least(
                &figure,
                format!(
                    "curvature-silhouette: dark share at n·v {:.2}–{:.2}, curvature ≥ {HIGH_CURVATURE} \
                     minus ≤ {LOW_CURVATURE}",
                    BAND_N_DOT_V.0,
                    BAND_N_DOT_V.1
                ),
                extended_contrast,
                MIN_BAND_CONTRAST,
            ));
            self.measures.push(Measure::at_most(
                &figure,
                format!(
                    "xtoon-backlight: the same, {:.2}–{:.2}",
                    BAND_N_DOT_V.0, BAND_N_DOT_V.1
                ),
                ordinary_contrast,
                MAX_ORDINARY_BAND_CONTRAST,
            ));
            writeln!(
                self.md,
                "[![Figs. 11–12, {stem}]({name}.png)]({name}.png)\n\nMesh: {}.\n",
                subject.credit,
                stem = subject.stem
            )?;
        }
        Ok(())
    }

    fn fig_13(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        let tile = tone_tile(self.side);
        let patterns = [
            (TonePattern::HalftoneDots, "halftone_dots"),
            (TonePattern::Lines, "tone_lines"),
            (TonePattern::CrossHatching, "cross_hatching"),
        ];
        let mut cells = Vec::new();
        let mut captions = Vec::new();
        for (subject, (pattern, volume)) in subjects_13_14().iter().zip(patterns) {
            let n_dot_l = self.readout(subject, "toon", RampAxis::X)?;
            let style = component_styler(ScreenTone {
                pattern,
                tile_px: tile,
                ..default()
            });
            // Measured without ink lines (they are not tone); shown with them.
            let picture = self.render_hidden(subject, style.clone(), PAPER)?;
            let shown = self.render_subject(subject, "screen-tone", style, Some(self.lines()))?;
            let figure = format!("Fig. 13 ({})", subject.stem);
            self.measures.push(Measure::at_most(
                &figure,
                format!("tone pixels on the lit side (n·l ≥ {LIT_N_DOT_L})"),
                tone_share(&picture, &n_dot_l, |l| l >= LIT_N_DOT_L),
                MAX_LIT_TONE,
            ));
            self.measures.push(Measure::at_least(
                &figure,
                format!("tone pixels on the shadow side (n·l ≤ {SHADOW_N_DOT_L})"),
                tone_share(&picture, &n_dot_l, |l| l <= SHADOW_N_DOT_L),
                MIN_SHADOW_TONE,
            ));
            cells.push(Some(shown));
            captions.push(format!(
                "{} in `{volume}` ({})",
                subject.stem, subject.credit
            ));
        }
        let cell = self.side / 2;
        let rows = vec![
            cells
                .iter()
                .map(|c| {
                    c.as_ref()
                        .map(|p| fit_cell(p, cell, imageops::FilterType::Triangle))
                })
                .collect(),
        ];
        self.save(&compose(&rows, cell), "fig13_screen_tone.png")?;
        writeln!(
            self.md,
            "## Fig. 13: screen tone\n\n[![Fig. 13](fig13_screen_tone.png)](fig13_screen_tone.png)\n\n\
             Look for: tone laid on the shadow side only, as manga screen tone is, denser in \
             deep and cast shadow, the lit side left as paper. Left to right: {}. z = the \
             tone level from lighting (eq. 6); the tile is {tile} px.\n",
            captions.join("; ")
        )?;
        Ok(())
    }

    fn fig_14(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        let mut cells = Vec::new();
        for subject in subjects_13_14() {
            let picture = self.render_subject(
                &subject,
                "gradation",
                preset_styler("gradation", None)?,
                Some(self.lines()),
            )?;
            cells.push(Some(fit_cell(
                &picture,
                self.side / 2,
                imageops::FilterType::Triangle,
            )));
        }
        self.save(&compose(&[cells], self.side / 2), "fig14_gradation.png")?;
        writeln!(
            self.md,
            "## Fig. 14: gradation\n\n[![Fig. 14](fig14_gradation.png)](fig14_gradation.png)\n\n\
             Look for: each tone region filled with a gradient that darkens down the frame, \
             instead of a flat tone or a dot pattern. Spot, the fox, Nefertiti. Volume: \
             `gradation` (screen x, screen y, tone level).\n"
        )?;
        Ok(())
    }

    fn figs_15_16(&mut self) -> Result<(), Box<dyn std::error::Error>> {
        let (spot, spot_positions) = self.placed("spot_triangulated.obj", spot_turn())?;
        let places: Vec<Vec3> = (0..4)
            .map(|i| Vec3::new(-1.0 + 1.2 * i as f32, 0.0, -2.4 * i as f32))
            .collect();
        // The silhouette band of the farthest Spot spans a few pixels only at full size.
        let side = self.side.max(FULL_SIDE);
        let size = UVec2::new(side, side / 2);
        let placed: Vec<Vec3> = places
            .iter()
            .flat_map(|at| spot_positions.iter().map(move |p| *p + *at))
            .collect();
        let (eye, target) = frame_points(
            &placed,
            Vec3::new(0.45, 0.25, 1.0),
            size.x as f32 / size.y as f32,
        );
        let view = Mat4::look_at_rh(eye, target, Vec3::Y);
        let view_depth = |p: &Vec3| -view.transform_point3(*p).z;
        let far = places.iter().map(view_depth).fold(0.0, f32::max) / FIG_15_FARTHEST_D;
        let row = |style: Styler| -> Vec<Item> {
            places
                .iter()
                .map(|at| Item {
                    body: Body::Mesh(spot.clone()),
                    transform: Transform::from_translation(*at),
                    style: style.clone(),
                    lines: None,
                })
                .collect()
        };
        let dir = scratch_dir()?;
        let raw = render_shot(
            Shot {
                items: row(component_styler(OutFocusing { far, ..default() })),
                eye,
                target,
                size,
                background: Color::NONE,
            },
            &dir.join("out_focus_alpha.png"),
        )?;
        // n·v per pixel: the debug view's y axis is plain n·v.
        let n_dot_v = readout(&render_shot(
            Shot {
                items: row(preset_styler(
                    "debug-curvature",
                    Some(grey_ramp(RampAxis::Y)),
                )?),
                eye,
                target,
                size,
                background: Color::NONE,
            },
            &dir.join("out_focus_n_dot_v.png"),
        )?);
        // D per pixel: the linear depth style's y axis over [0, far] is eq. 7's D.
        let depth = readout(&render_shot(
            Shot {
                items: row(Arc::new(move |entity, images| {
                    entity.insert(XToonDepth {
                        tone_volume: Some(images.add(grey_ramp(RampAxis::Y).to_image())),
                        near: 0.0,
                        far,
                        scale: DepthScale::Linear,
                        ..default()
                    });
                })),
                eye,
                target,
                size,
                background: Color::NONE,
            },
            &dir.join("out_focus_depth.png"),
        )?);
        let _ = std::fs::remove_dir_all(&dir);
        let picture = over_paper(&raw);
        self.save(&picture, "fig15_out_focus_scene.png")?;
        // Each Spot's centre column on screen, for telling their pixels apart, and its D.
        let projection = Mat4::perspective_rh(FOV_Y, size.x as f32 / size.y as f32, 0.1, 100.0);
        let columns: Vec<f32> = places
            .iter()
            .map(|p| {
                let clip = projection * view * p.extend(1.0);
                (clip.x / clip.w * 0.5 + 0.5) * size.x as f32
            })
            .collect();
        let bands = silhouette_alpha(&raw, &n_dot_v, &depth, &columns, &Preset::OutFocus.volume());
        let listed = bands
            .iter()
            .map(|b| format!("{:.2} (map {:.2})", b.measured, b.predicted))
            .collect::<Vec<_>>()
            .join(", ");
        let (nearest, farthest) = (bands[0].measured, bands[bands.len() - 1].measured);
        self.measures.push(Measure::at_least(
            "Figs. 15–16",
            format!(
                "near-silhouette (n·v < {SILHOUETTE_N_DOT_V}) mean alpha, nearest minus \
                 farthest Spot ({listed})"
            ),
            nearest - farthest,
            MIN_ALPHA_DROP,
        ));
        let worst = bands.iter().map(|b| b.median_error).fold(0.0, f64::max);
        self.measures.push(Measure::at_most(
            "Figs. 15–16",
            "largest per-Spot median of |alpha − the alpha map's| near the silhouette".to_owned(),
            worst,
            MAX_ALPHA_MAP_ERROR,
        ));
        let cell = side / 2;
        let sheets = vec![vec![
            Some(fit_width(&volume_sheet(Preset::OutFocus, false), cell)),
            Some(fit_width(&volume_sheet(Preset::OutFocus, true), cell)),
        ]];
        let sheets = compose_rows(&sheets);
        let mut combined = RgbaImage::from_pixel(
            picture.width().max(sheets.width()),
            picture.height() + sheets.height(),
            paper_pixel(),
        );
        let left = i64::from((combined.width() - picture.width()) / 2);
        imageops::overlay(&mut combined, &picture, left, 0);
        let left = i64::from((combined.width() - sheets.width()) / 2);
        imageops::overlay(&mut combined, &sheets, left, i64::from(picture.height()));
        self.save(&combined, "fig15_out_focus.png")?;
        writeln!(
            self.md,
            "## Figs. 15–16: out-focusing\n\n[![Figs. 15–16](fig15_out_focus.png)](fig15_out_focus.png)\n\n\
             Look for: the near Spot sharp and opaque; farther ones blur, fade toward fog and \
             lose their silhouettes to a transparent band that widens with depth, as the alpha \
             map says (band n·v < 0.45 D²). Below: the depth texture (RGB, y = depth D) and the \
             alpha map, slices z = (n·v)/D + D (eq. 7). Mesh: Spot by Keenan Crane, CC0.\n"
        )?;
        Ok(())
    }

    fn measures_table(&mut self) -> Result<(), std::fmt::Error> {
        writeln!(
            self.md,
            "## Measures\n\nAt {} px (`xtoon report figures` fails when one does not hold):\n\n\
             | figure | measure | value | bound | |\n|---|---|---:|---|---|",
            self.side
        )?;
        for m in &self.measures {
            writeln!(
                self.md,
                "| {} | {} | {:.3} | {} | {} |",
                m.figure,
                m.what,
                m.value,
                m.bound,
                if m.passed { "ok" } else { "**fails**" }
            )?;
        }
        Ok(())
    }
}

/// Screen-tone tile size for pictures `side` pixels across: dots about 1/60 of the picture
/// apart, large enough to read as a pattern at that size.
fn tone_tile(side: u32) -> f32 {
    (side as f32 / 11.0).round().max(24.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framing_keeps_every_point_inside_the_frustum() {
        let points: Vec<Vec3> = (0..50)
            .map(|i| {
                let t = i as f32 * 0.37;
                Vec3::new(t.sin() * 1.5, (t * 1.3).cos() * 0.4, (t * 0.7).sin() * 0.8)
            })
            .collect();
        for direction in [Vec3::Z, Vec3::new(1.0, 0.5, 1.0), Vec3::new(-0.3, 0.2, 1.0)] {
            let (eye, target) = frame_points(&points, direction, 1.6);
            let view = Mat4::look_at_rh(eye, target, Vec3::Y);
            let projection = Mat4::perspective_rh(FOV_Y, 1.6, 0.01, 100.0);
            let mut extent = 0.0f32;
            for p in &points {
                let clip = projection * view * p.extend(1.0);
                let ndc = clip.truncate() / clip.w;
                extent = extent.max(ndc.x.abs()).max(ndc.y.abs());
            }
            // Inside the frame, and filling it up to the margin on one side at least.
            assert!(extent <= FILL + 1e-3, "{direction}: extent {extent}");
            assert!(
                extent >= FILL * 0.8,
                "{direction}: extent {extent} leaves the frame empty"
            );
        }
    }
}
