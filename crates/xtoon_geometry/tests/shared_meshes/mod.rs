//! The real test meshes in `../shared/meshes`, reached through `XTOON_MESHES` (set by
//! `.ci/run`); tests that use them skip with a note when it is unset.

#![allow(
    dead_code,
    reason = "each test binary uses its own part of this module"
)]

use std::path::{Path, PathBuf};

/// Name, vertex records and face records of each mesh, from `shared/meshes/README.md`.
pub const SHARED_MESHES: [(&str, usize, usize); 12] = [
    ("spot_triangulated.obj", 2_930, 5_856),
    ("wingnut.obj", 3_047, 6_090),
    ("fox.obj", 1_728, 576),
    ("utah_teapot_solid.stl", 28_314, 9_438),
    ("demosthenes_lowres.obj", 8_394, 16_719),
    ("dancing_girl.obj", 9_641, 19_294),
    ("bust_man_wreath.obj", 15_757, 31_514),
    ("nefertiti_lowres.obj", 35_002, 70_000),
    ("koala.obj", 49_999, 99_994),
    ("sheen_cloth.obj", 58_081, 115_200),
    ("3dbenchy.obj", 112_569, 225_154),
    ("lamborghini_huracan_gt3.obj", 115_576, 145_917),
];

/// The folder `XTOON_MESHES` names, or `None` (with a note naming `what` is skipped).
pub fn shared_meshes_dir(what: &str) -> Option<PathBuf> {
    match std::env::var_os("XTOON_MESHES") {
        Some(dir) => Some(PathBuf::from(dir)),
        None => {
            eprintln!("note: XTOON_MESHES is not set; skipping {what}");
            None
        }
    }
}

/// Every mesh file in `dir` (each extension `load_mesh` reads), sorted by path.
pub fn shared_mesh_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("XTOON_MESHES is a directory")
        .map(|entry| entry.expect("directory entry").path())
        .filter(|path| xtoon_geometry::io::MeshFormat::from_path(path).is_some())
        .collect();
    files.sort();
    files
}
