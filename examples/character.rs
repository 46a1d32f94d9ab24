//! An animated, textured character in every style: the fox of `assets/models/Fox.glb`
//! (Khronos glTF Sample Assets; credits in `assets/models/README.md`).
//!
//! ```text
//! cargo run --release --example character
//! cargo run --release --example character -- --screenshot character.png --size 960x540
//! ```
//!
//! Keys: ←/→ or 1–9, 0 pick the style (every style of the app's `StyleRegistry`, so a style
//! an app registers shows up here too); A switches the animation (Survey, Walk, Run). The
//! style's name is on screen. The fox is loaded as a glTF scene and the style goes on the
//! scene's root entity: the plugin styles every mesh under a styled entity. A screenshot
//! holds the walk 0.4 s in.

use bevy::prelude::*;
use bevy_xtoon::style::StyleRegistry;
use xtoon_dev::scene::{GltfScene, SceneAnimation, SceneClip, SceneClips, SceneFile, ScenePlugin};
use xtoon_dev::showcase::{
    CameraStart, ExampleArgs, digit_choice, run_example, spawn_sun, stepped_choice,
};

const FOX: &str = "models/Fox.glb";
/// The clip it starts with, which a screenshot holds at [`SCREENSHOT_TIME`].
const FIRST_CLIP: &str = "Walk";
/// Seconds into [`FIRST_CLIP`] for a screenshot: mid-stride, legs apart.
const SCREENSHOT_TIME: f32 = 0.4;

const HELP: &str = "<- -> or 1-9, 0: style\nA: next animation";

fn main() {
    let args = ExampleArgs::from_env();
    let animation = SceneAnimation {
        clip: SceneClip::Named(FIRST_CLIP.to_owned()),
        // A still must not depend on how long loading took.
        hold_at: args.screenshot.as_ref().map(|_| SCREENSHOT_TIME),
    };
    // From the fox's sunlit front right, a little above: its face and all four legs in view.
    let camera = CameraStart {
        eye: Vec3::new(-1.8, 0.5, 1.7),
        target: Vec3::ZERO,
    };
    run_example("character", HELP, &args, camera, move |app| {
        app.add_plugins(ScenePlugin)
            .init_resource::<StyleChoice>()
            .add_systems(
                Startup,
                move |mut commands: Commands, server: Res<AssetServer>| {
                    commands.spawn((
                        GltfScene::load(&server, &SceneFile::in_assets(FOX)),
                        animation.clone(),
                        Character,
                    ));
                    spawn_sun(&mut commands);
                    commands.spawn((
                        Text::default(),
                        TextFont {
                            font_size: FontSize::Px(28.0),
                            ..default()
                        },
                        Node {
                            position_type: PositionType::Absolute,
                            bottom: Val::Px(12.0),
                            left: Val::Px(12.0),
                            ..default()
                        },
                        StyleName,
                    ));
                },
            )
            .add_systems(
                Update,
                (keys, switch_animation, restyle, label_on_camera).chain(),
            );
    });
}

/// Index of the shown style in the registry's presets.
#[derive(Resource, Default)]
struct StyleChoice(usize);

/// The fox's scene root, which carries the style.
#[derive(Component)]
struct Character;

/// The on-screen style name.
#[derive(Component)]
struct StyleName;

fn keys(
    keyboard: Res<ButtonInput<KeyCode>>,
    registry: Res<StyleRegistry>,
    mut choice: ResMut<StyleChoice>,
) {
    let count = registry.presets().len();
    if let Some(picked) =
        digit_choice(&keyboard, count).or_else(|| stepped_choice(&keyboard, choice.0, count))
    {
        choice.0 = picked;
    }
}

/// A: the file's next clip.
fn switch_animation(
    keyboard: Res<ButtonInput<KeyCode>>,
    mut characters: Query<(&mut SceneAnimation, &SceneClips), With<Character>>,
) {
    if !keyboard.just_pressed(KeyCode::KeyA) {
        return;
    }
    for (mut animation, clips) in &mut characters {
        let names: Vec<&str> = clips.names().collect();
        let current = match &animation.clip {
            SceneClip::Named(name) => names.iter().position(|n| n == name),
            SceneClip::First => Some(0),
        };
        if let Some(next) = names.get(current.map_or(0, |i| (i + 1) % names.len())) {
            animation.clip = SceneClip::Named((*next).to_owned());
            info!("animation: {next}");
        }
    }
}

/// Puts the chosen style on the fox and its name on screen.
fn restyle(
    mut commands: Commands,
    choice: Res<StyleChoice>,
    registry: Res<StyleRegistry>,
    characters: Query<Entity, With<Character>>,
    mut labels: Query<&mut Text, With<StyleName>>,
) {
    if !choice.is_changed() {
        return;
    }
    let Some(preset) = registry.presets().get(choice.0) else {
        return;
    };
    for character in &characters {
        let mut entity = commands.entity(character);
        registry.remove_all(&mut entity);
        preset.insert(&mut entity, None);
    }
    for mut label in &mut labels {
        label.0 = format!("style: {}", preset.name());
    }
}

/// Draws the label on the 3D camera: a screenshot's camera renders into an image, which UI
/// does not pick by default (it draws on the primary window's camera).
fn label_on_camera(
    mut commands: Commands,
    cameras: Query<Entity, Added<Camera3d>>,
    labels: Query<Entity, With<StyleName>>,
) {
    if let Some(camera) = cameras.iter().next() {
        for label in &labels {
            commands.entity(label).insert(UiTargetCamera(camera));
        }
    }
}
