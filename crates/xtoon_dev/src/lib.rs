//! Support for bevy_xtoon's examples, tests and tools (not published): the orbit camera,
//! the `--screenshot` harness every example takes, headless capture on any Vulkan device
//! (lavapipe included), and glTF scenes loaded, posed and framed for them.

pub mod render_capture;
pub mod scene;
pub mod showcase;
