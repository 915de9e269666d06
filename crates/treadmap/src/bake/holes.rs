//! Filling holes in the map: harmonic interpolation (the smoothest surface through the
//! known edge values), periodic in u, with the cells beyond the bead ends left out.

/// Gauss–Seidel sweeps are stopped when no cell moves by more than this (mm)…
const FILL_TOLERANCE_MM: f64 = 1e-5;
/// …or after this many sweeps.
const MAX_SWEEPS: usize = 5000;

/// Fills the cells where `unknown` is true from the known cells (`inside` && !`unknown`).
/// Cells outside (`inside` false) neither take nor give values. `values` is row-major,
/// `n_u` columns, periodic along u. Holes with no known cell in reach stay NaN.
pub fn fill_holes(values: &mut [f64], inside: &[bool], unknown: &[bool], n_u: usize) {
    let n_v = values.len() / n_u;
    let holes: Vec<usize> = (0..values.len())
        .filter(|&k| inside[k] && unknown[k])
        .collect();
    if holes.is_empty() {
        return;
    }
    let known = |k: usize| inside[k] && !unknown[k];
    // Start from linear interpolation along u within the row (periodic), which is already
    // right for holes that are short along u.
    for &k in &holes {
        let (i, j) = (k % n_u, k / n_u);
        let row = j * n_u;
        let mut left = None;
        let mut right = None;
        for step in 1..n_u {
            let kk = row + (i + n_u - step) % n_u;
            if !inside[kk] {
                break;
            }
            if known(kk) {
                left = Some((step, values[kk]));
                break;
            }
        }
        for step in 1..n_u {
            let kk = row + (i + step) % n_u;
            if !inside[kk] {
                break;
            }
            if known(kk) {
                right = Some((step, values[kk]));
                break;
            }
        }
        values[k] = match (left, right) {
            (Some((a, va)), Some((b, vb))) => va + (vb - va) * a as f64 / (a + b) as f64,
            (Some((_, v)), None) | (None, Some((_, v))) => v,
            (None, None) => f64::NAN,
        };
    }
    let neighbours = |k: usize| -> [Option<usize>; 4] {
        let (i, j) = (k % n_u, k / n_u);
        let row = j * n_u;
        [
            Some(row + (i + n_u - 1) % n_u),
            Some(row + (i + 1) % n_u),
            (j > 0).then(|| k - n_u),
            (j + 1 < n_v).then(|| k + n_u),
        ]
    };
    // Cells with no value yet (rows with no known cell) take the mean of neighbours that
    // have one, sweep by sweep.
    for _ in 0..MAX_SWEEPS {
        let mut change = 0.0f64;
        for &k in &holes {
            let (mut sum, mut count) = (0.0, 0);
            for kk in neighbours(k).into_iter().flatten() {
                if inside[kk] && values[kk].is_finite() {
                    sum += values[kk];
                    count += 1;
                }
            }
            if count == 0 {
                continue;
            }
            let new = sum / count as f64;
            let old = values[k];
            change = change.max(if old.is_finite() {
                (new - old).abs()
            } else {
                f64::INFINITY
            });
            values[k] = new;
        }
        if change < FILL_TOLERANCE_MM {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_field_is_filled_exactly_across_the_seam() {
        // Values linear in v, constant in u: any hole is filled exactly, including one that
        // crosses the u seam.
        let (n_u, n_v) = (40, 12);
        let truth: Vec<f64> = (0..n_u * n_v)
            .map(|k| 10.0 + 0.5 * (k / n_u) as f64)
            .collect();
        let mut values = truth.clone();
        let inside = vec![true; n_u * n_v];
        let mut unknown = vec![false; n_u * n_v];
        for j in 3..8 {
            for i in [38, 39, 0, 1, 2] {
                unknown[j * n_u + i] = true;
                values[j * n_u + i] = f64::NAN;
            }
        }
        fill_holes(&mut values, &inside, &unknown, n_u);
        for k in 0..values.len() {
            assert!((values[k] - truth[k]).abs() < 1e-3, "{k}: {}", values[k]);
        }
    }

    #[test]
    fn outside_cells_are_not_touched() {
        let n_u = 5;
        let mut values = vec![1.0, 1.0, f64::NAN, 3.0, 3.0, 7.0, 7.0, 7.0, 7.0, 7.0];
        let inside = [
            true, true, true, true, true, false, false, false, false, false,
        ];
        let mut unknown = [false; 10];
        unknown[2] = true;
        fill_holes(&mut values, &inside, &unknown, n_u);
        assert!((values[2] - 2.0).abs() < 1e-4, "{}", values[2]);
        assert_eq!(values[7], 7.0);
    }
}
