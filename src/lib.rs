//! Extended cartoon rendering with 3D toon textures for Bevy.

pub mod geometry;
