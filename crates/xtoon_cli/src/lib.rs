//! The `xtoon` command's library: the glTF bake writer, headless `xtoon render`, and the
//! accuracy, speed and picture reports with their charts. Not published; the binary is
//! `src/main.rs`.

pub mod bake;
pub mod render;
pub mod report;
