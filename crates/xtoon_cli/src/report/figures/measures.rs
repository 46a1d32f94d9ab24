//! The figures' measures: each reads a rendered picture against readouts of the same view
//! (see the parent module), and each has a bound that `xtoon report figures` checks.

use bevy::math::Vec3;
use image::{Rgba, RgbaImage};

use bevy_xtoon::volume::ToneVolume;

/// Fig. 10's target: saliency highlights at least this many times more concentrated on
/// the most salient fifth of the car than ordinary highlights.
pub const MIN_HIGHLIGHT_FOCUS_RATIO: f64 = 2.0;
/// Figs. 11–12: the n·v range measured, where the curvature silhouette's band
/// (n·v < 0.16 + 0.46 κ) covers high-curvature pixels and leaves low-curvature ones.
pub const BAND_N_DOT_V: (f64, f64) = (0.2, 0.45);
/// Figs. 11–12: normalised curvature from which a pixel counts as bulging (0.5 is flat).
pub const HIGH_CURVATURE: f64 = 0.6;
/// Figs. 11–12: normalised curvature up to which a pixel counts as flat or concave.
pub const LOW_CURVATURE: f64 = 0.45;
/// Figs. 11–12: the curvature silhouette's dark share, high curvature minus low, at least
/// this.
pub const MIN_BAND_CONTRAST: f64 = 0.10;
/// Figs. 11–12: the ordinary silhouette's, at most this.
pub const MAX_ORDINARY_BAND_CONTRAST: f64 = 0.05;
/// Fig. 13: n·l from which a pixel counts as lit.
pub const LIT_N_DOT_L: f64 = 0.45;
/// Fig. 13: n·l up to which a pixel counts as in shadow.
pub const SHADOW_N_DOT_L: f64 = 0.1;
/// Fig. 13: tone pixels on the lit side, at most this share of it.
pub const MAX_LIT_TONE: f64 = 0.03;
/// Fig. 13: tone pixels on the shadow side, at least this share of it.
pub const MIN_SHADOW_TONE: f64 = 0.2;
/// Figs. 15–16: n·v below which a pixel counts as near the silhouette.
pub const SILHOUETTE_N_DOT_V: f64 = 0.15;
/// Figs. 15–16: near-silhouette mean alpha, nearest minus farthest Spot, at least.
pub const MIN_ALPHA_DROP: f64 = 0.3;
/// Figs. 15–16: per Spot, the median near-silhouette pixel's alpha within this of the
/// alpha map's.
pub const MAX_ALPHA_MAP_ERROR: f64 = 0.1;

/// A highlight pixel: every channel at least this (the lit tone under it is 204).
const HIGHLIGHT_MIN: u8 = 245;
/// A dark (ink) pixel: mean channel below this (the shadow tone is 87, ink 15).
const INK_MAX: u8 = 50;
/// A tone pixel of a screen-tone picture: mean channel below this (paper is 250).
const TONE_MAX: u8 = 128;

/// One check of a figure: what was measured, its value and the bound it must meet.
#[derive(Clone, Debug)]
pub struct Measure {
    /// The figure, e.g. `"Fig. 10"`.
    pub figure: String,
    /// What was measured.
    pub what: String,
    /// The value.
    pub value: f64,
    /// The bound, as text (`≥ 2`).
    pub bound: String,
    /// Whether the value meets it.
    pub passed: bool,
}

impl Measure {
    pub(super) fn at_least(figure: &str, what: String, value: f64, min: f64) -> Measure {
        Measure {
            figure: figure.to_owned(),
            what,
            value,
            bound: format!("≥ {min}"),
            passed: value >= min,
        }
    }

    pub(super) fn at_most(figure: &str, what: String, value: f64, max: f64) -> Measure {
        Measure {
            figure: figure.to_owned(),
            what,
            value,
            bound: format!("≤ {max}"),
            passed: value <= max,
        }
    }
}

impl std::fmt::Display for Measure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {}: {}: {:.3} ({})",
            if self.passed { "ok  " } else { "FAIL" },
            self.figure,
            self.what,
            self.value,
            self.bound
        )
    }
}

/// Per-pixel readout of a grey-ramp render: `Some(value in [0, 1])` where the mesh covers
/// the pixel fully, `None` elsewhere (background or an anti-aliased edge).
pub(super) fn readout(picture: &RgbaImage) -> Vec<Option<f64>> {
    picture
        .pixels()
        .map(|p| (p[3] >= 250).then(|| f64::from(p[0]) / 255.0))
        .collect()
}

pub(super) fn mean_channel(p: &Rgba<u8>) -> u8 {
    ((u16::from(p[0]) + u16::from(p[1]) + u16::from(p[2])) / 3) as u8
}

/// Fig. 10's measure: of the highlight pixels of `picture` over covered pixels, the share
/// that lies on the top fifth of `saliency` (the covered pixels' 80th percentile and up).
/// Returns the share and the number of highlight pixels.
pub fn highlight_share_on_salient(picture: &RgbaImage, saliency: &[Option<f64>]) -> (f64, usize) {
    let mut values: Vec<f64> = saliency.iter().flatten().copied().collect();
    if values.is_empty() {
        return (0.0, 0);
    }
    values.sort_by(f64::total_cmp);
    let threshold = values[(values.len() * 4 / 5).min(values.len() - 1)];
    let (mut on, mut all) = (0usize, 0usize);
    for (pixel, s) in picture.pixels().zip(saliency) {
        let Some(s) = s else { continue };
        if pixel.0[..3].iter().all(|&c| c >= HIGHLIGHT_MIN) {
            all += 1;
            if *s >= threshold {
                on += 1;
            }
        }
    }
    (on as f64 / all.max(1) as f64, all)
}

/// Figs. 11–12's measure: among covered pixels whose n·v (`n_dot_v`) lies in
/// [`BAND_N_DOT_V`], the share of dark pixels of `picture` where `curvature` is at least
/// [`HIGH_CURVATURE`] minus the share where it is at most [`LOW_CURVATURE`]; 0 when either
/// class is empty.
pub fn band_contrast(
    picture: &RgbaImage,
    curvature: &[Option<f64>],
    n_dot_v: &[Option<f64>],
) -> f64 {
    let (mut high, mut low) = ((0usize, 0usize), (0usize, 0usize));
    for ((pixel, k), v) in picture.pixels().zip(curvature).zip(n_dot_v) {
        let (Some(k), Some(v)) = (k, v) else { continue };
        if *v < BAND_N_DOT_V.0 || *v > BAND_N_DOT_V.1 {
            continue;
        }
        let dark = usize::from(mean_channel(pixel) < INK_MAX);
        if *k >= HIGH_CURVATURE {
            high = (high.0 + dark, high.1 + 1);
        } else if *k <= LOW_CURVATURE {
            low = (low.0 + dark, low.1 + 1);
        }
    }
    if high.1 == 0 || low.1 == 0 {
        return 0.0;
    }
    high.0 as f64 / high.1 as f64 - low.0 as f64 / low.1 as f64
}

/// Fig. 13's measure: the share of tone pixels of `picture` among covered pixels whose
/// n·l (`n_dot_l`) passes `keep`.
pub fn tone_share(picture: &RgbaImage, n_dot_l: &[Option<f64>], keep: impl Fn(f64) -> bool) -> f64 {
    let (tone, all) = picture
        .pixels()
        .zip(n_dot_l)
        .filter_map(|(p, l)| l.filter(|l| keep(*l)).map(|_| mean_channel(p) < TONE_MAX))
        .fold((0usize, 0usize), |(t, a), tone| {
            (t + usize::from(tone), a + 1)
        });
    tone as f64 / all.max(1) as f64
}

/// One object's near-silhouette alpha in Figs. 15–16: rendered, and what the alpha map
/// gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SilhouetteAlpha {
    /// Mean alpha of the rendered pixels.
    pub measured: f64,
    /// Mean of the alpha map at those pixels' n·v and depth.
    pub predicted: f64,
    /// Median over those pixels of |rendered − alpha map|.
    pub median_error: f64,
}

/// Figs. 15–16's measure. For each object (its centre at pixel column `columns[i]`), over
/// the pixels nearest its column whose n·v (`n_dot_v`, from an opaque readout of the same
/// view) is below [`SILHOUETTE_N_DOT_V`]: the mean alpha of `picture` (rendered over a
/// transparent ground) and the mean alpha of `volume` at (x 0.5, y D, z (n·v)/D + D),
/// with the pixel's eq. 7 depth D from `depth` (another readout), and the median of their
/// per-pixel difference. The median, because where a transparent contour lies over the
/// object itself (a leg before the body) the body shows through and the pixel is more
/// opaque than the map alone.
pub fn silhouette_alpha(
    picture: &RgbaImage,
    n_dot_v: &[Option<f64>],
    depth: &[Option<f64>],
    columns: &[f32],
    volume: &ToneVolume,
) -> Vec<SilhouetteAlpha> {
    let mut pixels: Vec<Vec<(f64, f64)>> = vec![Vec::new(); columns.len()];
    for (((x, _, pixel), v), d) in picture.enumerate_pixels().zip(n_dot_v).zip(depth) {
        let (Some(v), Some(d)) = (v.filter(|v| *v < SILHOUETTE_N_DOT_V), d) else {
            continue;
        };

        let nearest = columns
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - x as f32).abs().total_cmp(&(b.1 - x as f32).abs()))
            .map(|(i, _)| i);
        let Some(i) = nearest else { continue };
        let d = (*d as f32).max(1e-4);
        let z = (v as f32 / d + d).min(1.0);
        let predicted = volume.sample(Vec3::new(0.5, d, z)).w;
        pixels[i].push((f64::from(pixel[3]) / 255.0, f64::from(predicted)));
    }
    pixels
        .into_iter()
        .map(|pairs| {
            let n = pairs.len().max(1) as f64;
            let mut errors: Vec<f64> = pairs.iter().map(|(m, p)| (m - p).abs()).collect();
            errors.sort_by(f64::total_cmp);
            SilhouetteAlpha {
                measured: pairs.iter().map(|(m, _)| m).sum::<f64>() / n,
                predicted: pairs.iter().map(|(_, p)| p).sum::<f64>() / n,
                median_error: errors.get(errors.len() / 2).copied().unwrap_or(1.0),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy_xtoon::volume::Preset;

    fn image_from(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 4]) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| Rgba(f(x, y)))
    }

    #[test]
    fn highlight_share_counts_highlights_on_the_salient_fifth() {
        // Saliency rises left to right over a 10 × 10 covered square.
        let saliency: Vec<Option<f64>> = (0..100).map(|i| Some((i % 10) as f64 / 9.0)).collect();
        // Highlights in the two rightmost columns only: all on the top fifth.
        let focused = image_from(10, 10, |x, _| {
            if x >= 8 {
                [255; 4]
            } else {
                [204, 204, 204, 255]
            }
        });
        let (share, count) = highlight_share_on_salient(&focused, &saliency);
        assert_eq!(count, 20);
        assert!((share - 1.0).abs() < 1e-9);
        // Highlights everywhere: one fifth of them there.
        let everywhere = image_from(10, 10, |_, _| [255; 4]);
        let (share, _) = highlight_share_on_salient(&everywhere, &saliency);
        assert!((share - 0.2).abs() < 1e-9, "{share}");
    }

    #[test]
    fn band_contrast_sees_a_band_wider_where_curvature_is_high() {
        // 100 pixels: n·v rises along x through the measured range, curvature is high on
        // the bottom half. The band reaches n·v 0.4 where curvature is high, 0.25 where low.
        let (w, h) = (10u32, 10u32);
        let n_dot_v: Vec<Option<f64>> = (0..w * h)
            .map(|i| Some(0.2 + 0.25 * f64::from(i % w) / 9.0))
            .collect();
        let curvature: Vec<Option<f64>> = (0..w * h)
            .map(|i| Some(if i / w >= 5 { 0.8 } else { 0.3 }))
            .collect();
        let ink = |x: u32, y: u32| {
            let v = 0.2 + 0.25 * f64::from(x) / 9.0;
            let reach = if y >= 5 { 0.4 } else { 0.25 };
            if v < reach {
                [10, 10, 10, 255]
            } else {
                [200, 200, 200, 255]
            }
        };
        let banded = image_from(w, h, ink);
        let contrast = band_contrast(&banded, &curvature, &n_dot_v);
        assert!(contrast > 0.4, "{contrast}");
        // An even band, or none, gives none.
        let even = image_from(
            w,
            h,
            |x, _| if x < 3 { [10, 10, 10, 255] } else { [200; 4] },
        );
        assert!(band_contrast(&even, &curvature, &n_dot_v).abs() < 1e-9);
        let blank = image_from(w, h, |_, _| [200; 4]);
        assert!(band_contrast(&blank, &curvature, &n_dot_v).abs() < 1e-9);
    }

    #[test]
    fn tone_share_counts_dark_pixels_where_kept() {
        let n_dot_l: Vec<Option<f64>> = (0..100)
            .map(|i| {
                if i < 10 {
                    None
                } else {
                    Some((i % 10) as f64 / 10.0)
                }
            })
            .collect();
        let picture = image_from(
            10,
            10,
            |x, _| if x < 3 { [20, 20, 20, 255] } else { [250; 4] },
        );
        assert!((tone_share(&picture, &n_dot_l, |l| l < 0.3) - 1.0).abs() < 1e-9);
        assert!(tone_share(&picture, &n_dot_l, |l| l >= 0.5).abs() < 1e-9);
    }

    #[test]
    fn silhouette_alpha_splits_pixels_by_the_nearest_centre() {
        // Two objects: the left one opaque, the right one half transparent; n·v 0.1 on
        // every pixel but one column, which is interior (n·v 0.9) and not counted. The
        // frame is thinner than the outer-silhouette reach, so every pixel is on it.
        let picture = image_from(20, 4, |x, _| {
            if x < 10 {
                [0, 0, 0, 255]
            } else {
                [0, 0, 0, 128]
            }
        });
        let n_dot_v: Vec<Option<f64>> = (0..80)
            .map(|i| Some(if i % 20 == 5 { 0.9 } else { 0.1 }))
            .collect();
        let volume = Preset::OutFocus.volume();
        let depth: Vec<Option<f64>> = (0..80)
            .map(|i| Some(if i % 20 < 10 { 0.2 } else { 0.55 }))
            .collect();
        let bands = silhouette_alpha(&picture, &n_dot_v, &depth, &[4.0, 15.0], &volume);
        assert!((bands[0].measured - 1.0).abs() < 1e-9);
        assert!((bands[1].measured - 128.0 / 255.0).abs() < 1e-9);
        // The alpha map: opaque at n·v 0.1 near the camera, transparent far away.
        assert!(bands[0].predicted > 0.9, "{:?}", bands[0]);
        assert!(bands[1].predicted < 0.5, "{:?}", bands[1]);
    }
}
