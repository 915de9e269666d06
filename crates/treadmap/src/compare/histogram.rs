//! Histogram of signed distances over a range symmetric about zero.

use serde::Serialize;

/// Bins of equal width over `[lower_mm, upper_mm]`; values outside are counted apart.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histogram {
    pub lower_mm: f64,
    pub upper_mm: f64,
    pub bin_width_mm: f64,
    pub counts: Vec<usize>,
    /// Values below `lower_mm`.
    pub below: usize,
    /// Values above `upper_mm`.
    pub above: usize,
}

/// Bins in the default histogram.
pub const DEFAULT_BINS: usize = 50;

impl Histogram {
    /// Counts `values` into `bins` bins over `[-half_range, half_range]`.
    pub fn symmetric(values: &[f64], half_range: f64, bins: usize) -> Histogram {
        let bins = bins.max(1);
        let half_range = if half_range > 0.0 && half_range.is_finite() {
            half_range
        } else {
            1.0
        };
        let width = 2.0 * half_range / bins as f64;
        let mut histogram = Histogram {
            lower_mm: -half_range,
            upper_mm: half_range,
            bin_width_mm: width,
            counts: vec![0; bins],
            below: 0,
            above: 0,
        };
        for &v in values {
            if v < -half_range {
                histogram.below += 1;
            } else if v > half_range {
                histogram.above += 1;
            } else {
                let bin = (((v + half_range) / width) as usize).min(bins - 1);
                histogram.counts[bin] += 1;
            }
        }
        histogram
    }

    /// Lower edge of bin `i` (mm).
    pub fn bin_lower(&self, i: usize) -> f64 {
        self.lower_mm + i as f64 * self.bin_width_mm
    }
}

/// A round half-range (1, 2, 2.5 or 5 × a power of ten) that shows the bulk of the
/// distribution and the `within` band with some room outside it: at least 1.2 × `within_mm`,
/// and twice the 95th percentile of |distance| unless the largest |distance| is smaller;
/// rounded up.
pub fn default_half_range(p95_abs_mm: f64, max_abs_mm: f64, within_mm: f64) -> f64 {
    const ROOM_OUTSIDE_BAND: f64 = 1.2;
    let wanted = (2.0 * p95_abs_mm)
        .min(max_abs_mm)
        .max(ROOM_OUTSIDE_BAND * within_mm);
    nice_ceil(wanted)
}

fn nice_ceil(v: f64) -> f64 {
    if !(v > 0.0 && v.is_finite()) {
        return 1.0;
    }
    let power = 10f64.powf(v.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|&c| c >= v * (1.0 - 1e-12))
        .unwrap_or(10.0 * power)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_edges_and_outside() {
        let h = Histogram::symmetric(&[-3.0, -1.0, -0.5, 0.0, 0.99, 1.0, 2.5], 1.0, 4);
        assert_eq!(h.counts, vec![1, 1, 1, 2]);
        assert_eq!((h.below, h.above), (1, 1));
        assert_eq!(h.bin_width_mm, 0.5);
        assert_eq!(h.bin_lower(1), -0.5);
        assert_eq!(h.counts.iter().sum::<usize>() + h.below + h.above, 7);
    }

    #[test]
    fn round_ranges() {
        assert_eq!(default_half_range(0.3, 4.0, 2.5), 5.0);
        assert_eq!(default_half_range(0.3, 4.0, 2.0), 2.5);
        assert_eq!(default_half_range(3.1, 40.0, 2.5), 10.0);
        assert_eq!(default_half_range(3.1, 4.2, 2.5), 5.0);
        assert_eq!(nice_ceil(0.0012), 0.002);
        assert_eq!(nice_ceil(1.0), 1.0);
    }
}
