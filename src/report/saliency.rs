//! The saliency accuracy/speed report: `xtoon report saliency --out-dir docs`.

use std::path::Path;

/// Writes the saliency chart and results table into `out_dir`; returns the markdown.
pub fn write_saliency_report(_out_dir: &Path) -> Result<String, Box<dyn std::error::Error>> {
    Err("the saliency report is not wired yet".into())
}
