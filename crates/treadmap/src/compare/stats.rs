//! Summary statistics of signed distances, with the field names of SPEC §5.

use super::distances::{DistanceSample, ExclusionCounts};
use crate::parallel::{fold_in_order, sum_in_order};
use rayon::prelude::*;
use serde::Serialize;

/// Statistics over the compared points. Standard deviation is the population one (divides by
/// `n`), as CloudCompare reports it; quantiles interpolate linearly between order statistics
/// (NumPy's default).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DistanceStats {
    /// Estimate points given.
    pub n_points: usize,
    /// Points with a distance.
    pub n_compared: usize,
    /// Points without one (`excluded` says why).
    pub n_excluded: usize,
    pub excluded: ExclusionCounts,
    /// Mean signed distance (mm): the bias, positive when the estimate lies outside.
    pub mean_mm: f64,
    pub std_mm: f64,
    pub rms_mm: f64,
    pub mean_abs_mm: f64,
    pub median_abs_mm: f64,
    pub p95_abs_mm: f64,
    pub max_abs_mm: f64,
    /// Most negative and most positive signed distance (mm).
    pub min_mm: f64,
    pub max_mm: f64,
    /// The band for `fraction_within` (mm).
    pub within_mm: f64,
    /// Fraction of the compared points with |distance| ≤ `within_mm`.
    pub fraction_within: f64,
}

impl DistanceStats {
    /// `None` when no point was compared.
    pub fn of(samples: &[DistanceSample], within_mm: f64) -> Option<DistanceStats> {
        let values: Vec<f64> = samples.iter().filter_map(|s| s.value()).collect();
        let n = values.len();
        if n == 0 {
            return None;
        }
        let nf = n as f64;
        let (sum, sum_sq, sum_abs, min, max, inside) = fold_in_order(
            &values,
            || (0.0, 0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY, 0usize),
            |(s, s2, sa, lo, hi, w), &d| {
                (
                    s + d,
                    s2 + d * d,
                    sa + d.abs(),
                    lo.min(d),
                    hi.max(d),
                    w + (d.abs() <= within_mm) as usize,
                )
            },
            |a, b| {
                (
                    a.0 + b.0,
                    a.1 + b.1,
                    a.2 + b.2,
                    a.3.min(b.3),
                    a.4.max(b.4),
                    a.5 + b.5,
                )
            },
        );
        let mean = sum / nf;
        let variance = sum_in_order(&values, |d| (d - mean) * (d - mean)) / nf;
        let mut abs: Vec<f64> = values.par_iter().map(|d| d.abs()).collect();
        abs.par_sort_unstable_by(f64::total_cmp);
        let excluded = ExclusionCounts::of(samples);
        Some(DistanceStats {
            n_points: samples.len(),
            n_compared: n,
            n_excluded: excluded.total(),
            excluded,
            mean_mm: mean,
            std_mm: variance.sqrt(),
            rms_mm: (sum_sq / nf).sqrt(),
            mean_abs_mm: sum_abs / nf,
            median_abs_mm: quantile_sorted(&abs, 0.5),
            p95_abs_mm: quantile_sorted(&abs, 0.95),
            max_abs_mm: abs[n - 1],
            min_mm: min,
            max_mm: max,
            within_mm,
            fraction_within: inside as f64 / nf,
        })
    }
}

/// The `q` quantile of sorted, non-empty `values`, interpolating linearly.
pub fn quantile_sorted(values: &[f64], q: f64) -> f64 {
    let position = q.clamp(0.0, 1.0) * (values.len() - 1) as f64;
    let lower = position.floor() as usize;
    let upper = (lower + 1).min(values.len() - 1);
    let t = position - lower as f64;
    values[lower] + (values[upper] - values[lower]) * t
}

#[cfg(test)]
mod tests {
    use super::*;
    use DistanceSample::*;

    #[test]
    fn statistics_of_a_small_set() {
        let samples = [
            Compared(1.0),
            Compared(-2.0),
            BeyondMaxDistance,
            Compared(3.0),
            OnMeshBoundary,
            Compared(-4.0),
        ];
        let s = DistanceStats::of(&samples, 2.5).unwrap();
        assert_eq!((s.n_points, s.n_compared, s.n_excluded), (6, 4, 2));
        assert_eq!(s.excluded.beyond_max_distance, 1);
        assert_eq!(s.excluded.on_mesh_boundary, 1);
        assert!((s.mean_mm - (-0.5)).abs() < 1e-12);
        // population std of [1, -2, 3, -4]: mean -0.5, squares 2.25 2.25 12.25 12.25
        assert!((s.std_mm - 7.25f64.sqrt()).abs() < 1e-12);
        assert!((s.rms_mm - 7.5f64.sqrt()).abs() < 1e-12);
        assert!((s.mean_abs_mm - 2.5).abs() < 1e-12);
        assert!((s.median_abs_mm - 2.5).abs() < 1e-12);
        // |d| sorted 1 2 3 4; 0.95 × 3 = 2.85 → 3 + 0.85
        assert!((s.p95_abs_mm - 3.85).abs() < 1e-12);
        assert_eq!((s.max_abs_mm, s.min_mm, s.max_mm), (4.0, -4.0, 3.0));
        assert_eq!(s.fraction_within, 0.5);
    }

    #[test]
    fn nothing_compared_gives_none() {
        assert!(DistanceStats::of(&[BeyondMaxDistance, OnMeshBoundary], 2.5).is_none());
        assert!(DistanceStats::of(&[], 2.5).is_none());
    }
}
