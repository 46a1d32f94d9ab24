//! Mapping curvature to the [0, 1] texture coordinate used for shading.

/// How curvature values are mapped to [0, 1].
///
/// The mapping divides by a high percentile of |c| rather than the maximum, so a handful of
/// spikes (creases, sliver fans, noise) do not flatten everything else to one tone:
///
/// - signed: `0.5 + 0.5 · clamp(c / P, −1, 1)`: concave below 0.5, flat at 0.5, convex above;
/// - unsigned: `clamp(|c| / P, 0, 1)`;
///
/// where `P` is the [`CurvatureNormalization::percentile`] of |c| over all values. If `P` is
/// zero (a plane) every value maps to the flat level (0.5 signed, 0 unsigned). Dividing by a
/// percentile also makes the result invariant to the mesh's scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvatureNormalization {
    /// Fraction in (0, 1] of |c| values that map inside the range without clamping.
    pub percentile: f32,
    /// Keep the sign (concave vs convex) instead of mapping |c|.
    pub signed: bool,
}

impl Default for CurvatureNormalization {
    fn default() -> Self {
        Self {
            percentile: 0.95,
            signed: true,
        }
    }
}

/// Maps `values` (e.g. [`super::Curvature::mean`]) to [0, 1] as [`CurvatureNormalization`]
/// documents. Output length equals input length; non-finite inputs map to the flat level.
pub fn normalize_curvature(values: &[f32], mapping: CurvatureNormalization) -> Vec<f32> {
    let flat = if mapping.signed { 0.5 } else { 0.0 };
    let mut magnitudes: Vec<f32> = values
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .collect();
    if magnitudes.is_empty() {
        return vec![flat; values.len()];
    }
    let fraction = mapping.percentile.clamp(f32::MIN_POSITIVE, 1.0);
    let rank = ((magnitudes.len() - 1) as f32 * fraction).round() as usize;
    let (_, p, _) = magnitudes.select_nth_unstable_by(rank, f32::total_cmp);
    let p = *p;
    values
        .iter()
        .map(|&c| {
            if !c.is_finite() || p <= 0.0 {
                flat
            } else if mapping.signed {
                0.5 + 0.5 * (c / p).clamp(-1.0, 1.0)
            } else {
                (c.abs() / p).clamp(0.0, 1.0)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outliers_do_not_flatten_the_rest() {
        let mut values: Vec<f32> = (0..100).map(|i| i as f32 / 100.0).collect();
        values.push(1e6);
        let n = normalize_curvature(&values, CurvatureNormalization::default());
        // Without the percentile, 0.5 would map to 0.5000003; with it, well above.
        assert!(n[50] > 0.75, "{}", n[50]);
        assert_eq!(n[100], 1.0);
        assert!(n.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn sign_and_flat_level() {
        let n = normalize_curvature(&[-2.0, 0.0, 2.0], CurvatureNormalization::default());
        assert_eq!(n, vec![0.0, 0.5, 1.0]);
        let unsigned = CurvatureNormalization {
            signed: false,
            percentile: 1.0,
        };
        assert_eq!(
            normalize_curvature(&[-2.0, 0.0, 1.0], unsigned),
            vec![1.0, 0.0, 0.5]
        );
        assert_eq!(normalize_curvature(&[0.0, 0.0], unsigned), vec![0.0, 0.0]);
        assert_eq!(
            normalize_curvature(&[f32::NAN, 1.0], CurvatureNormalization::default()),
            vec![0.5, 1.0]
        );
    }
}
