//! Extended cartoon rendering with 3D toon textures for Bevy.
//!
//! Implements Byun & Jung, "Extended Cartoon Rendering using 3D Texture" (2011), an
//! extension of X-Toon (Barla, Thollot, Markosian, NPAR 2006): the toon lookup gains a
//! third texture axis driven by per-vertex geometry (curvature, mesh saliency).

pub mod analysis;
mod background;
pub mod bake;
pub mod geometry;
pub mod io;
pub mod material;
pub mod plugin;
pub mod prelude;
pub mod render_capture;
pub mod report;
pub mod showcase;
pub mod style;
pub mod volume;

pub use plugin::XToonPlugin;
