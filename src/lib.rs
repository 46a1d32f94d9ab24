//! Extended cartoon rendering with 3D toon textures for Bevy.
//!
//! Implements Byun & Jung, "Extended Cartoon Rendering using 3D Texture" (2011), an
//! extension of X-Toon (Barla, Thollot, Markosian, NPAR 2006): the toon lookup gains a
//! third texture axis driven by per-vertex geometry (curvature, mesh saliency).
//!
//! The crate map and the data flow from a mesh load to a shaded pixel are in
//! `docs/architecture.md`.

pub mod analysis;
mod background;
pub mod gltf;
pub mod ink;
pub mod material;
pub mod plugin;
pub mod prelude;
pub mod quantity;
pub mod style;
pub mod volume;

/// The geometry behind the third axis (curvature, saliency), a crate of its own without
/// Bevy types.
pub use xtoon_geometry as geometry;

pub use plugin::XToonPlugin;
