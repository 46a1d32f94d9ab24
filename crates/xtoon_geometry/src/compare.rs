//! Agreement between two per-vertex fields (two estimators, two modes, two
//! normalizations): rank correlation and overlap of their top regions.

/// Tie-averaged ranks of `values` (0-based).
fn ranks(values: &[f32]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && values[order[j + 1]] == values[order[i]] {
            j += 1;
        }
        for &k in &order[i..=j] {
            ranks[k] = (i + j) as f64 / 2.0;
        }
        i = j + 1;
    }
    ranks
}

/// Spearman rank correlation: Pearson correlation of the tie-averaged ranks.
pub fn spearman(a: &[f32], b: &[f32]) -> f64 {
    let (ra, rb) = (ranks(a), ranks(b));
    let n = a.len().max(1) as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        ab += (x - ma) * (y - mb);
        aa += (x - ma) * (x - ma);
        bb += (y - mb) * (y - mb);
    }
    if aa > 0.0 && bb > 0.0 {
        ab / (aa * bb).sqrt()
    } else {
        0.0
    }
}

/// Intersection over union of the `fraction` most salient vertices of `a` and of `b`.
pub fn top_fraction_iou(a: &[f32], b: &[f32], fraction: f64) -> f64 {
    let k = ((a.len() as f64 * fraction).ceil() as usize).min(a.len());
    let top = |v: &[f32]| {
        let mut order: Vec<usize> = (0..v.len()).collect();
        order.sort_by(|&x, &y| v[y].total_cmp(&v[x]));
        let mut chosen = vec![false; v.len()];
        for &i in &order[..k] {
            chosen[i] = true;
        }
        chosen
    };
    let (ta, tb) = (top(a), top(b));
    let both = ta.iter().zip(&tb).filter(|(x, y)| **x && **y).count();
    let either = ta.iter().zip(&tb).filter(|(x, y)| **x || **y).count();
    if either > 0 {
        both as f64 / either as f64
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_orders_agree_and_reversed_ones_do_not() {
        let a = [0.1, 0.4, 0.2, 0.9, 0.5];
        let reversed: Vec<f32> = a.iter().map(|v| -v).collect();
        assert!((spearman(&a, &a) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &reversed) + 1.0).abs() < 1e-12);
        assert_eq!(top_fraction_iou(&a, &a, 0.4), 1.0);
        assert_eq!(top_fraction_iou(&a, &reversed, 0.2), 0.0);
        // Constant fields have no order to agree on.
        assert_eq!(spearman(&[1.0; 4], &a[..4]), 0.0);
    }
}
