//! glTF scenes in the examples and tools: a file loaded through the `AssetServer` as its
//! scene (materials, textures, node transforms), posed by one of its animations and framed
//! where the tools put any mesh.
//!
//! Spawn a [`GltfScene`] (with a style component beside it: the plugin styles every mesh
//! under a styled ancestor) and add [`ScenePlugin`]. Once the file and all its textures have
//! loaded, the scene is spawned under that entity and posed ([`SceneAnimation`]); then the
//! entity's `Transform` centres the posed scene's world-space bounds on the origin and
//! scales their diagonal to 2, as [`crate::showcase::load_mesh_file`] does to a mesh, so the
//! examples' cameras, sun, shadow cascades and the depth styles' ranges fit it as they fit
//! every other mesh. [`SceneStage`] says how far it got.

use std::path::{Path, PathBuf};

use bevy::animation::graph::AnimationNodeIndex;
use bevy::app::PluginGroupBuilder;
use bevy::asset::io::AssetSourceBuilder;
use bevy::asset::{AssetPath, LoadState, RecursiveDependencyLoadState};
use bevy::gltf::Gltf;
use bevy::mesh::VertexAttributeValues;
use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::prelude::*;
use bevy::world_serialization::{WorldAssetRoot, WorldInstanceReady};

/// The asset source a scene file outside `assets/` is read from: its own folder.
const SCENE_SOURCE: &str = "xtoon-scene";

/// Frames between starting the animation and measuring the pose: one for the animation
/// system to apply it, one for the transforms to propagate, read the frame after.
const POSE_FRAMES: u32 = 2;

/// Whether `path` names a glTF file (`.gltf` or `.glb`, any case), which the tools load as a
/// scene rather than as one mesh.
pub fn is_gltf(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// A glTF file to read through the `AssetServer`: from the app's `assets/` folder, or from
/// an asset source over the folder of a file elsewhere, so that its relative buffers and
/// textures load with it.
#[derive(Clone, Debug)]
pub struct SceneFile {
    /// The folder read as [`SCENE_SOURCE`], for a file outside `assets/`.
    folder: Option<PathBuf>,
    /// The file within its source.
    file: PathBuf,
}

impl SceneFile {
    /// `path` within the app's `assets/` folder, e.g. `models/Fox.glb`.
    pub fn in_assets(path: impl Into<PathBuf>) -> Self {
        SceneFile {
            folder: None,
            file: path.into(),
        }
    }

    /// The file at `path` (relative to the working directory), which must exist.
    pub fn at(path: &Path) -> Result<Self, String> {
        // Absolute: the asset reader resolves relative folders against the crate or
        // executable folder, not the working directory.
        let path = std::fs::canonicalize(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let (Some(folder), Some(file)) = (path.parent(), path.file_name()) else {
            return Err(format!("{}: not a file", path.display()));
        };
        Ok(SceneFile {
            folder: Some(folder.to_path_buf()),
            file: file.into(),
        })
    }

    /// Where the `AssetServer` finds it.
    pub fn asset_path(&self) -> AssetPath<'static> {
        // From a path, not a string: a `#` in a file name is not a label.
        let path = AssetPath::from_path_buf(self.file.clone());
        match self.folder {
            Some(_) => path.with_source(SCENE_SOURCE),
            None => path,
        }
    }

    /// `plugins` with what reading the file needs: for a file outside `assets/`, its
    /// folder as an asset source, registered ahead of the `AssetPlugin` that builds the
    /// sources.
    pub fn add_source(&self, plugins: PluginGroupBuilder) -> PluginGroupBuilder {
        match &self.folder {
            Some(folder) => plugins.add_before::<AssetPlugin>(SceneSourcePlugin(folder.clone())),
            None => plugins,
        }
    }
}

/// Registers [`SCENE_SOURCE`] over a folder; must build before `AssetPlugin`.
struct SceneSourcePlugin(PathBuf);

impl Plugin for SceneSourcePlugin {
    fn build(&self, app: &mut App) {
        app.register_asset_source(
            SCENE_SOURCE,
            AssetSourceBuilder::platform_default(&self.0.to_string_lossy(), None),
        );
    }
}

/// Loads, spawns, poses and frames every [`GltfScene`].
pub struct ScenePlugin;

impl Plugin for ScenePlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            Update,
            (
                spawn_loaded_scenes,
                play_scene_animations,
                frame_posed_scenes,
            )
                .chain(),
        )
        .add_observer(find_animation_player);
    }
}

/// A glTF file's default scene, spawned as this entity's children once the file and its
/// textures have loaded. The entity's `Transform` is set to frame the scene.
#[derive(Component, Clone, Debug)]
#[require(Transform, Visibility, SceneStage)]
pub struct GltfScene(pub Handle<Gltf>);

impl GltfScene {
    /// The scene of `file`, loaded through `server`.
    pub fn load(server: &AssetServer, file: &SceneFile) -> Self {
        GltfScene(server.load(file.asset_path()))
    }
}

/// How far a [`GltfScene`] got.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub enum SceneStage {
    /// The file or its textures are still loading.
    #[default]
    Loading,
    /// Loaded; the scene is being spawned.
    Spawning,
    /// Spawned; the pose is being applied.
    Posing {
        /// Frames left before the pose is measured.
        frames_left: u32,
    },
    /// Posed and framed: ready to be shown.
    Ready,
    /// It cannot be shown; the message says why.
    Failed(String),
}

/// Which animation clip of a [`GltfScene`] plays, and how. Without this component the scene
/// keeps the pose its nodes have in the file. Changing it switches the clip.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct SceneAnimation {
    /// The clip.
    pub clip: SceneClip,
    /// `None`: loop from the start. `Some(t)`: hold the looping playback's pose at `t`
    /// seconds (wrapped into the clip), for stills.
    pub hold_at: Option<f32>,
}

/// A clip of a glTF file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SceneClip {
    /// The file's first clip, if it has any (none is not an error).
    First,
    /// The clip of this name; a name the file lacks fails the scene.
    Named(String),
}

/// The clips of a loaded [`GltfScene`], in file order, in the animation graph that its
/// animation player runs.
#[derive(Component, Clone, Debug)]
pub struct SceneClips {
    graph: Handle<AnimationGraph>,
    clips: Vec<SceneClipEntry>,
    /// The scene's animation players (one per animated hierarchy), once spawned.
    players: Vec<Entity>,
    /// What the player was last told to play.
    playing: Option<SceneAnimation>,
}

#[derive(Clone, Debug)]
struct SceneClipEntry {
    name: Option<String>,
    clip: Handle<AnimationClip>,
    node: AnimationNodeIndex,
}

impl SceneClips {
    /// The names of the named clips, in file order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.clips.iter().filter_map(|c| c.name.as_deref())
    }

    fn find(&self, clip: &SceneClip) -> Result<Option<&SceneClipEntry>, String> {
        match clip {
            SceneClip::First => Ok(self.clips.first()),
            SceneClip::Named(name) => self
                .clips
                .iter()
                .find(|c| c.name.as_deref() == Some(name))
                .map(Some)
                .ok_or_else(|| {
                    let names: Vec<&str> = self.names().collect();
                    if names.is_empty() {
                        format!("unknown animation `{name}`: the scene has no named animations")
                    } else {
                        format!(
                            "unknown animation `{name}` (the scene has: {})",
                            names.join(", ")
                        )
                    }
                }),
        }
    }
}

/// Whether every [`GltfScene`] in `world` is ready to be shown: `Ok(false)` while one is
/// still on its way, the first failure's message if one failed.
pub fn scenes_ready(world: &mut World) -> Result<bool, String> {
    let mut stages = world.query::<&SceneStage>();
    let mut ready = true;
    for stage in stages.iter(world) {
        match stage {
            SceneStage::Ready => {}
            SceneStage::Failed(message) => return Err(message.clone()),
            _ => ready = false,
        }
    }
    Ok(ready)
}

/// Marks a scene failed, and says so in the log (a window shows nothing else).
fn fail(stage: &mut SceneStage, message: String) {
    error!("glTF scene: {message}");
    *stage = SceneStage::Failed(message);
}

/// Spawns each scene whose file and textures have all loaded, with its clips in a graph.
fn spawn_loaded_scenes(
    mut commands: Commands,
    server: Res<AssetServer>,
    gltfs: Res<Assets<Gltf>>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
    mut scenes: Query<(Entity, &GltfScene, &mut SceneStage)>,
) {
    for (entity, scene, mut stage) in &mut scenes {
        if *stage != SceneStage::Loading {
            continue;
        }
        // Waiting for every dependency keeps textures from popping in after a still.
        let failure = match server.load_state(&scene.0) {
            LoadState::Failed(error) => Some(error),
            _ => match server.recursive_dependency_load_state(&scene.0) {
                RecursiveDependencyLoadState::Failed(error) => Some(error),
                _ => None,
            },
        };
        if let Some(error) = failure {
            fail(&mut stage, format!("cannot load: {error}"));
            continue;
        }
        if !server.is_loaded_with_dependencies(&scene.0) {
            continue;
        }
        let Some(gltf) = gltfs.get(&scene.0) else {
            continue;
        };
        let Some(world_asset) = gltf
            .default_scene
            .clone()
            .or_else(|| gltf.scenes.first().cloned())
        else {
            fail(&mut stage, "the file has no scene".to_owned());
            continue;
        };
        // The graph is added before the scene spawns, so that the animation system has
        // prepared it by the time the player starts.
        let (graph, nodes) = AnimationGraph::from_clips(gltf.animations.iter().cloned());
        let clips = gltf
            .animations
            .iter()
            .zip(nodes)
            .map(|(clip, node)| SceneClipEntry {
                name: gltf
                    .named_animations
                    .iter()
                    .find(|(_, named)| *named == clip)
                    .map(|(name, _)| name.to_string()),
                clip: clip.clone(),
                node,
            })
            .collect();
        commands.entity(entity).insert((
            WorldAssetRoot(world_asset),
            SceneClips {
                graph: graphs.add(graph),
                clips,
                players: Vec::new(),
                playing: None,
            },
        ));
        *stage = SceneStage::Spawning;
    }
}

/// Once a scene is spawned, hands its animation players the scene's graph.
fn find_animation_player(
    ready: On<WorldInstanceReady>,
    mut commands: Commands,
    mut scenes: Query<(&mut SceneClips, &mut SceneStage), With<GltfScene>>,
    children: Query<&Children>,
    players: Query<(), With<AnimationPlayer>>,
) {
    let Ok((mut clips, mut stage)) = scenes.get_mut(ready.entity) else {
        return;
    };
    // The glTF loader puts a player at the root of each animated hierarchy; each moves only
    // the nodes under it, so all of them play the chosen clip.
    clips.players = children
        .iter_descendants(ready.entity)
        .filter(|e| players.contains(*e))
        .collect();
    clips.playing = None;
    for player in &clips.players {
        commands
            .entity(*player)
            .insert(AnimationGraphHandle(clips.graph.clone()));
    }
    *stage = SceneStage::Posing {
        frames_left: POSE_FRAMES,
    };
}

/// Starts the requested clip once a scene has spawned, and again when its
/// [`SceneAnimation`] changes.
fn play_scene_animations(
    mut scenes: Query<(&mut SceneClips, &SceneAnimation, &mut SceneStage)>,
    mut players: Query<&mut AnimationPlayer>,
    clip_assets: Res<Assets<AnimationClip>>,
) {
    for (mut clips, animation, mut stage) in &mut scenes {
        let spawned = matches!(*stage, SceneStage::Posing { .. } | SceneStage::Ready);
        if !spawned || clips.playing.as_ref() == Some(animation) {
            continue;
        }
        let entry = match clips.find(&animation.clip) {
            Ok(entry) => entry.cloned(),
            Err(message) => {
                fail(&mut stage, message);
                continue;
            }
        };
        clips.playing = Some(animation.clone());
        let hold_at = entry.as_ref().zip(animation.hold_at).map(|(entry, time)| {
            let duration = clip_assets.get(&entry.clip).map_or(0.0, |c| c.duration());
            if duration > 0.0 {
                time.rem_euclid(duration)
            } else {
                0.0
            }
        });
        let mut players = players.iter_many_mut(&clips.players);
        while let Some(mut player) = players.fetch_next() {
            player.stop_all();
            let Some(entry) = &entry else { continue };
            let active = player.play(entry.node).repeat();
            if let Some(time) = hold_at {
                active.set_seek_time(time).pause();
            }
        }
    }
}

/// Measures each posed scene and frames it: its root's transform centres the world-space
/// bounds of all its meshes on the origin and scales their diagonal to 2.
fn frame_posed_scenes(
    mut scenes: Query<(Entity, &mut SceneStage, &mut Transform, &GlobalTransform)>,
    children: Query<&Children>,
    meshes: Query<(&Mesh3d, &GlobalTransform, Option<&SkinnedMesh>)>,
    joints: Query<&GlobalTransform>,
    mesh_assets: Res<Assets<Mesh>>,
    bindposes: Res<Assets<SkinnedMeshInverseBindposes>>,
) {
    for (root, mut stage, mut transform, root_global) in &mut scenes {
        let SceneStage::Posing { frames_left } = *stage else {
            continue;
        };
        if frames_left > 0 {
            *stage = SceneStage::Posing {
                frames_left: frames_left - 1,
            };
            continue;
        }
        // In the root's own frame, so that whatever transform it had does not count.
        let to_root = root_global.affine().inverse();
        let mut bounds = Bounds::default();
        for entity in children.iter_descendants(root) {
            let Ok((mesh, global, skin)) = meshes.get(entity) else {
                continue;
            };
            let Some(mesh) = mesh_assets.get(&mesh.0) else {
                continue;
            };
            posed_positions(mesh, global, skin, &joints, &bindposes, |p| {
                bounds.add(to_root.transform_point3(p));
            });
        }
        let Some((min, max)) = bounds.extent() else {
            fail(&mut stage, "the scene has no mesh to show".to_owned());
            continue;
        };
        let scale = 2.0 / (max - min).length().max(f32::MIN_POSITIVE);
        *transform =
            Transform::from_scale(Vec3::splat(scale)).with_translation(-(min + max) * 0.5 * scale);
        *stage = SceneStage::Ready;
    }
}

/// Calls `visit` with every vertex of `mesh` where it is drawn: through its joints for a
/// skinned mesh (whose own transform the skinning ignores, as Bevy's shader does), else
/// through its transform.
fn posed_positions(
    mesh: &Mesh,
    global: &GlobalTransform,
    skin: Option<&SkinnedMesh>,
    joints: &Query<&GlobalTransform>,
    bindposes: &Assets<SkinnedMeshInverseBindposes>,
    mut visit: impl FnMut(Vec3),
) {
    let Some(VertexAttributeValues::Float32x3(positions)) =
        mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        return;
    };
    let skinning = skin.and_then(|skin| {
        let inverse = bindposes.get(&skin.inverse_bindposes)?;
        let matrices: Vec<Mat4> = skin
            .joints
            .iter()
            .zip(inverse.iter())
            .map(|(joint, inverse)| {
                joints
                    .get(*joint)
                    .map_or(Mat4::IDENTITY, |g| g.to_matrix() * *inverse)
            })
            .collect();
        match (
            mesh.attribute(Mesh::ATTRIBUTE_JOINT_INDEX),
            mesh.attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT),
        ) {
            (
                Some(VertexAttributeValues::Uint16x4(indices)),
                Some(VertexAttributeValues::Float32x4(weights)),
            ) => Some((matrices, indices, weights)),
            _ => None,
        }
    });
    match skinning {
        Some((matrices, indices, weights)) => {
            for ((p, joint), weight) in positions.iter().zip(indices).zip(weights) {
                let p = Vec3::from_array(*p);
                let skinned = joint
                    .iter()
                    .zip(weight)
                    .filter_map(|(j, w)| Some(*w * matrices.get(*j as usize)?.transform_point3(p)))
                    .sum();
                visit(skinned);
            }
        }
        None => {
            for p in positions {
                visit(global.transform_point(Vec3::from_array(*p)));
            }
        }
    }
}

/// An axis-aligned box grown point by point.
#[derive(Default)]
struct Bounds(Option<(Vec3, Vec3)>);

impl Bounds {
    fn add(&mut self, p: Vec3) {
        if !p.is_finite() {
            return;
        }
        self.0 = Some(match self.0 {
            Some((min, max)) => (min.min(p), max.max(p)),
            None => (p, p),
        });
    }

    fn extent(&self) -> Option<(Vec3, Vec3)> {
        self.0
    }
}
