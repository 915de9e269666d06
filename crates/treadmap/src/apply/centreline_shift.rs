//! How far the loaded centreline has moved along the axle, station by station, from the tags.
//!
//! A load off the tyre's middle (a cleat under one shoulder) pushes the tread band sideways,
//! most in the contact: on the synthetic agri tyre at long-cleat:30:60 the tags' centres moved
//! along the axle by −1 mm at the ends of the camera's view and −4 mm in the contact. One
//! shift for the whole frame (the tags' median, which the chart used before) put v = 0 up to
//! 2 mm off the material's centreline there. The tags are material points on the centreline,
//! so each one's own shift is measured: smoothed over its neighbours (the tags' own noise is
//! as large as a light load's shift), interpolated along u between them, and held beyond the
//! first and last tag seen. On the full-size synthetic suites this took the shell method's
//! RMS on agri long-cleat:30:60 from 0.676 to 0.603 mm and on the suv's long-cleat:30 from
//! 0.466 to 0.420 mm; unloaded cases move by up to 0.008 mm (the tags' noise).

use super::unwrap_near;
use crate::chart::Interp1;

/// A tag whose shift differs from the median of its neighbours' (two each side along u, not
/// itself) by more than this (mm) is taken to be wrongly measured and given that median
/// instead. The band moves smoothly: neighbours 40 mm apart differed by at most 1.4 mm on the
/// synthetic cases.
const OUTLIER_MM: f64 = 2.0;
/// Neighbours each side whose median checks a tag.
const NEIGHBOURS: usize = 2;

/// Neighbours each side of a tag through which its shift is smoothed. On the full-size
/// synthetic suites (shell RMS, mm): 1 / 2 / 3 give the unloaded suv 0.277 / 0.272 / 0.268
/// (0.264 with the median), the agri long-cleat:30:60 0.608 / 0.603 / 0.610 (0.676) and the
/// suv's 0.627 / 0.637 / 0.647 (0.639).
const SMOOTHING_NEIGHBOURS: usize = 2;

/// The centreline's shift along the axle (mm) as a function of u.
#[derive(Clone, Debug)]
pub struct CentrelineShift {
    /// u the tags' u are unwrapped around (the chart's u is periodic).
    origin_u: f64,
    circumference: f64,
    along_u: Interp1,
}

/// One tag's measured shift at its u.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TagShift {
    pub u: f64,
    pub shift_mm: f64,
}

impl CentrelineShift {
    /// From the visible tags' shifts (any order; at least one). `circumference` is the chart's
    /// period in u.
    pub fn of_tags(tags: &[TagShift], circumference: f64) -> CentrelineShift {
        let origin_u = tags.first().map_or(0.0, |t| t.u);
        let unwrap = |u: f64| unwrap_near(u, origin_u, circumference);
        let mut samples: Vec<(f64, f64)> = tags.iter().map(|t| (unwrap(t.u), t.shift_mm)).collect();
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        let measured: Vec<f64> = samples.iter().map(|s| s.1).collect();
        let mut neighbours = Vec::with_capacity(2 * NEIGHBOURS);
        for (i, sample) in samples.iter_mut().enumerate() {
            neighbours.clear();
            let window = i.saturating_sub(NEIGHBOURS)..(i + NEIGHBOURS + 1).min(measured.len());
            neighbours.extend(window.filter(|&k| k != i).map(|k| measured[k]));
            if let Some(median) = median(&mut neighbours)
                && (sample.1 - median).abs() > OUTLIER_MM
            {
                sample.1 = median;
            }
        }
        // Each tag's 0.2 mm of noise is as large as the shift on a light load: a straight
        // line through each tag and its neighbours (two each side) keeps a trend and takes
        // the noise down by √5. One each side and three were tried: see SMOOTHING_NEIGHBOURS.
        let smoothed = (0..samples.len())
            .map(|i| {
                let window = &samples[i.saturating_sub(SMOOTHING_NEIGHBOURS)
                    ..(i + SMOOTHING_NEIGHBOURS + 1).min(samples.len())];
                (samples[i].0, line_at(window, samples[i].0))
            })
            .collect();
        CentrelineShift {
            origin_u,
            circumference,
            along_u: Interp1::new(smoothed, None),
        }
    }

    /// The shift (mm) at chart coordinate `u` (any period).
    pub fn at(&self, u: f64) -> f64 {
        self.along_u
            .eval(unwrap_near(u, self.origin_u, self.circumference))
    }
}

/// The least-squares line through `(x, y)` samples, at `x` (their mean for one sample or
/// coincident x).
fn line_at(samples: &[(f64, f64)], x: f64) -> f64 {
    let n = samples.len() as f64;
    let (mx, my) = samples
        .iter()
        .fold((0.0, 0.0), |(sx, sy), s| (sx + s.0 / n, sy + s.1 / n));
    let (sxx, sxy) = samples.iter().fold((0.0, 0.0), |(sxx, sxy), s| {
        (sxx + (s.0 - mx).powi(2), sxy + (s.0 - mx) * (s.1 - my))
    });
    if sxx > 0.0 {
        my + sxy / sxx * (x - mx)
    } else {
        my
    }
}

/// The median of `values` (sorted in place), `None` when there are none.
fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::apply::wrap_half_turn;

    fn tags(us: &[f64], shift: impl Fn(f64) -> f64) -> Vec<TagShift> {
        us.iter()
            .map(|&u| TagShift {
                u,
                shift_mm: shift(u),
            })
            .collect()
    }

    #[test]
    fn follows_a_trend_and_holds_beyond_the_tags() {
        let us: Vec<f64> = (0..9).map(|i| 1000.0 + 40.0 * i as f64).collect();
        let linear = |u: f64| -1.0 - 0.01 * (u - 1000.0);
        // Given out of order.
        let mut given = tags(&us, linear);
        given.reverse();
        let shift = CentrelineShift::of_tags(&given, 2500.0);
        // A straight line is kept, at the tags and between them (the end intervals take a
        // flat end slope).
        for k in 40..=280 {
            let u = 1000.0 + k as f64;
            assert!((shift.at(u) - linear(u)).abs() < 1e-9, "u = {u}");
        }
        assert!((shift.at(900.0) - linear(1000.0)).abs() < 1e-9);
        assert!((shift.at(1500.0) - linear(1320.0)).abs() < 1e-9);
        // u is periodic.
        assert!((shift.at(1160.0 + 2500.0) - linear(1160.0)).abs() < 1e-9);

        // A bump is smoothed over five tags, not lost.
        let bump = |u: f64| -1.0 - 3.0 * (-((u - 1160.0) / 80.0).powi(2)).exp();
        let shift = CentrelineShift::of_tags(&tags(&us, bump), 2500.0);
        let mean5 = (1080..=1240)
            .step_by(40)
            .map(|u| bump(u as f64))
            .sum::<f64>()
            / 5.0;
        assert!((shift.at(1160.0) - mean5).abs() < 1e-9);
        assert!(shift.at(1160.0) < -2.9, "{}", shift.at(1160.0));
    }

    #[test]
    fn the_tags_noise_is_taken_down() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
        let noise = Normal::new(0.0, 0.2).expect("normal");
        let us: Vec<f64> = (0..400).map(|i| 40.0 * i as f64).collect();
        let trend = |u: f64| 2.0 * (u / 900.0).sin();
        let given: Vec<TagShift> = us
            .iter()
            .map(|&u| TagShift {
                u,
                shift_mm: trend(u) + noise.sample(&mut rng),
            })
            .collect();
        let shift = CentrelineShift::of_tags(&given, 1e6);
        let rms = (us
            .iter()
            .map(|&u| (shift.at(u) - trend(u)).powi(2))
            .sum::<f64>()
            / us.len() as f64)
            .sqrt();
        // 0.2 / √5 = 0.089 mm from five tags.
        assert!(rms < 0.1, "{rms}");
    }

    #[test]
    fn tags_across_the_seam_of_u_stay_in_order() {
        let circumference = 2500.0;
        let us = [2420.0, 2460.0, 0.0, 40.0, 80.0];
        let linear = |d: f64| 0.01 * d;
        let given: Vec<TagShift> = us
            .iter()
            .map(|&u| TagShift {
                u,
                shift_mm: linear(wrap_half_turn(u - 2500.0, circumference)),
            })
            .collect();
        let shift = CentrelineShift::of_tags(&given, circumference);
        assert!((shift.at(20.0) - 0.2).abs() < 1e-9);
        assert!((shift.at(2480.0) + 0.2).abs() < 1e-9);
        assert!((shift.at(-20.0) + 0.2).abs() < 1e-9);
    }

    #[test]
    fn a_wrongly_measured_tag_does_not_drag_the_centreline() {
        let us: Vec<f64> = (0..7).map(|i| 40.0 * i as f64).collect();
        let mut given = tags(&us, |u| -0.005 * u);
        given[3].shift_mm += 9.0;
        let shift = CentrelineShift::of_tags(&given, 2500.0);
        // The outlier takes its neighbours' median: the line's own value there.
        assert!((shift.at(120.0) + 0.6).abs() < 1e-9, "{}", shift.at(120.0));
        assert!((shift.at(40.0) + 0.2).abs() < 1e-9);
    }

    #[test]
    fn one_tag_gives_one_shift() {
        let shift = CentrelineShift::of_tags(
            &[TagShift {
                u: 10.0,
                shift_mm: 1.5,
            }],
            2500.0,
        );
        assert_eq!(shift.at(1000.0), 1.5);
    }
}
