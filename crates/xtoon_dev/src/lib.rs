//! Support for bevy_xtoon's examples, tests and tools (not published): the orbit camera,
//! the `--screenshot` harness every example takes, and headless capture on any Vulkan
//! device (lavapipe included).

pub mod render_capture;
pub mod showcase;
