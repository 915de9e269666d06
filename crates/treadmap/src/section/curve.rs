//! Section curves as given: cleaned of repeated points and checked before any spline is fitted.

use super::error::SectionProblem;
use crate::Curve2;
use nalgebra::Vector2;

/// A point closer than this fraction of the curve's median point spacing to the last kept
/// point is a repeat (a double click when sampling by hand, a contour tracer stopping twice on
/// a pixel corner) and is dropped. Chord-length parameters between such points are near zero
/// and would put a kink into the spline; 1 % of the spacing is far below any real detail.
pub const NEAR_DUPLICATE_FRACTION: f64 = 0.01;

/// Fewest points a section curve may have: the not-a-knot spline needs 4.
pub const MIN_SECTION_POINTS: usize = 4;

/// A curve's points after repeats were dropped.
#[derive(Clone, Debug, PartialEq)]
pub struct CleanCurve {
    pub points: Vec<Vector2<f64>>,
    /// How many points were dropped as repeats of the point before them.
    pub dropped: usize,
    /// The distance below which a point counted as a repeat (mm).
    pub duplicate_tolerance: f64,
}

/// Drops exact and near repeats (see [`NEAR_DUPLICATE_FRACTION`]), keeping the first of each
/// run, and checks what is left: at least [`MIN_SECTION_POINTS`] points, an open curve, no
/// self-crossing.
pub fn clean_curve(curve: &Curve2) -> Result<CleanCurve, SectionProblem> {
    let raw: Vec<Vector2<f64>> = curve.points.iter().map(|p| p.coords).collect();
    let mut gaps: Vec<f64> = raw
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .filter(|&d| d > 0.0)
        .collect();
    let tolerance = if gaps.is_empty() {
        0.0
    } else {
        let mid = gaps.len() / 2;
        let (_, median, _) = gaps.select_nth_unstable_by(mid, f64::total_cmp);
        *median * NEAR_DUPLICATE_FRACTION
    };
    let mut points: Vec<Vector2<f64>> = Vec::with_capacity(raw.len());
    for p in &raw {
        match points.last() {
            Some(last) if (p - last).norm() <= tolerance => {}
            _ => points.push(*p),
        }
    }
    let dropped = raw.len() - points.len();
    if points.len() < MIN_SECTION_POINTS {
        return Err(SectionProblem::TooFewPoints {
            found: points.len(),
            needed: MIN_SECTION_POINTS,
            dropped,
        });
    }
    if (points[0] - points[points.len() - 1]).norm() <= tolerance {
        // A closed loop would otherwise be reported as a crossing at its start.
        let p = points[0];
        return Err(SectionProblem::SelfIntersecting {
            first: 0,
            second: points.len() - 2,
            x: p.x,
            y: p.y,
        });
    }
    check_no_crossing(&points)?;
    Ok(CleanCurve {
        points,
        dropped,
        duplicate_tolerance: tolerance,
    })
}

/// Refuses a polyline that crosses or touches itself, or doubles back on itself. A sweep over
/// segments sorted by their smallest x: only segments whose x ranges overlap are compared.
pub fn check_no_crossing(points: &[Vector2<f64>]) -> Result<(), SectionProblem> {
    let segments = points.len().saturating_sub(1);
    let mut order: Vec<usize> = (0..segments).collect();
    let x_min = |i: usize| points[i].x.min(points[i + 1].x);
    let x_max = |i: usize| points[i].x.max(points[i + 1].x);
    order.sort_by(|&a, &b| x_min(a).total_cmp(&x_min(b)));
    let mut active: Vec<usize> = Vec::new();
    for &i in &order {
        let start = x_min(i);
        active.retain(|&j| x_max(j) >= start);
        for &j in &active {
            let (a, b) = (i.min(j), i.max(j));
            if let Some(at) = segments_meet(points, a, b) {
                return Err(SectionProblem::SelfIntersecting {
                    first: a,
                    second: b,
                    x: at.x,
                    y: at.y,
                });
            }
        }
        active.push(i);
    }
    Ok(())
}

/// Where segments `a < b` of the polyline meet, if they do (neighbours sharing their common
/// point do not count, unless the second folds back along the first).
fn segments_meet(points: &[Vector2<f64>], a: usize, b: usize) -> Option<Vector2<f64>> {
    let (p, q) = (points[a], points[a + 1]);
    let (r, s) = (points[b], points[b + 1]);
    let cross = |u: Vector2<f64>, v: Vector2<f64>| u.x * v.y - u.y * v.x;
    if b == a + 1 {
        let (d1, d2) = (q - p, s - r);
        let folds = cross(d1, d2).abs() <= 1e-12 * d1.norm() * d2.norm() && d1.dot(&d2) < 0.0;
        return folds.then_some(q);
    }
    let (d1, d2) = (q - p, s - r);
    let denom = cross(d1, d2);
    let pr = r - p;
    if denom == 0.0 {
        // Parallel: they meet only if collinear and overlapping.
        if cross(pr, d1) != 0.0 {
            return None;
        }
        let len2 = d1.dot(&d1);
        let (t0, t1) = (pr.dot(&d1) / len2, (s - p).dot(&d1) / len2);
        let (lo, hi) = (t0.min(t1), t0.max(t1));
        return (hi >= 0.0 && lo <= 1.0).then(|| p + d1 * lo.max(0.0));
    }
    let t = cross(pr, d2) / denom;
    let u = cross(pr, d1) / denom;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then(|| p + d1 * t)
}

/// Points closer than this many window widths (sigma) take part in a point's local fit.
const SMOOTHING_REACH: f64 = 3.0;

/// Smooths noisy curve points (hand-sampled, say) by local quadratic regression along the
/// curve: each point is replaced by the value at its own arc length of x(t) and y(t)
/// quadratics fitted to its neighbours with Gaussian weights of width `sigma` mm. Unlike
/// moving averages this leaves circles (and so curvature) unbiased to second order, and at
/// the ends the fit simply becomes one-sided. Interpolating noisy points instead makes the
/// nodal normals swing by about noise / spacing, and the thickness offset multiplies that.
pub fn smooth_points(points: &[Vector2<f64>], sigma: f64) -> Vec<Vector2<f64>> {
    if sigma.is_nan() || sigma <= 0.0 {
        return points.to_vec();
    }
    let mut t = Vec::with_capacity(points.len());
    t.push(0.0);
    for w in points.windows(2) {
        let last = *t.last().expect("starts with 0");
        t.push(last + (w[1] - w[0]).norm());
    }
    let reach = SMOOTHING_REACH * sigma;
    let mut lo = 0;
    let mut hi = 0;
    (0..points.len())
        .map(|i| {
            while t[i] - t[lo] > reach {
                lo += 1;
            }
            while hi + 1 < points.len() && t[hi + 1] - t[i] <= reach {
                hi += 1;
            }
            let mut normal = nalgebra::Matrix3::<f64>::zeros();
            let mut rhs = nalgebra::Matrix3x2::<f64>::zeros();
            for j in lo..=hi {
                let u = t[j] - t[i];
                let w = (-(u * u) / (2.0 * sigma * sigma)).exp();
                let basis = nalgebra::Vector3::new(1.0, u, u * u);
                normal += basis * basis.transpose() * w;
                rhs += basis * points[j].transpose() * w;
            }
            match normal.try_inverse() {
                Some(inverse) => {
                    let fit = inverse * rhs;
                    Vector2::new(fit[(0, 0)], fit[(0, 1)])
                }
                None => points[i],
            }
        })
        .collect()
}

/// Twice the signed area of the polygon closed by joining the last point to the first
/// (positive when counter-clockwise).
pub fn closed_signed_area2(points: &[Vector2<f64>]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a.x * b.y - a.y * b.x
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn curve(xy: &[(f64, f64)]) -> Curve2 {
        Curve2::new(xy.iter().map(|&(x, y)| Point2::new(x, y)).collect())
    }

    #[test]
    fn repeats_are_dropped_and_counted() {
        let c = curve(&[
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 0.0),
            (1.005, 0.0),
            (2.0, 0.1),
            (3.0, 0.3),
            (4.0, 0.6),
        ]);
        let clean = clean_curve(&c).unwrap();
        assert_eq!(clean.dropped, 2);
        assert_eq!(clean.points.len(), 5);
        assert_eq!(clean.points[1], Vector2::new(1.0, 0.0));
    }

    #[test]
    fn too_few_points_counts_what_is_left() {
        let c = curve(&[(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 1.0)]);
        assert_eq!(
            clean_curve(&c).unwrap_err(),
            SectionProblem::TooFewPoints {
                found: 3,
                needed: 4,
                dropped: 1
            }
        );
    }

    #[test]
    fn crossing_and_folding_back_are_found() {
        let figure_eight = curve(&[(0.0, 0.0), (2.0, 2.0), (2.0, 0.0), (0.0, 2.0), (-1.0, 3.0)]);
        assert!(matches!(
            clean_curve(&figure_eight),
            Err(SectionProblem::SelfIntersecting {
                first: 0,
                second: 2,
                ..
            })
        ));
        let fold = curve(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (1.5, 0.0), (1.5, 1.0)]);
        assert!(matches!(
            clean_curve(&fold),
            Err(SectionProblem::SelfIntersecting { .. })
        ));
        let closed = curve(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)]);
        assert!(clean_curve(&closed).is_err());
    }

    /// The sweep against comparing every pair, on random walks that sometimes cross.
    #[test]
    fn sweep_agrees_with_all_pairs() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..300 {
            let n = rng.random_range(4..25);
            let mut p = Vector2::new(0.0, 0.0);
            let mut heading: f64 = 0.0;
            let pts: Vec<Vector2<f64>> = (0..n)
                .map(|_| {
                    heading += rng.random_range(-1.4..1.4);
                    p += Vector2::new(heading.cos(), heading.sin()) * rng.random_range(0.5..2.0);
                    p
                })
                .collect();
            let slow = (0..n - 1)
                .flat_map(|a| (a + 1..n - 1).map(move |b| (a, b)))
                .any(|(a, b)| segments_meet(&pts, a, b).is_some());
            assert_eq!(check_no_crossing(&pts).is_err(), slow);
        }
    }

    #[test]
    fn smoothing_keeps_a_circle_and_removes_noise() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let radius = 60.0;
        let noisy: Vec<Vector2<f64>> = (0..400)
            .map(|i| {
                let a = i as f64 * 0.005;
                let r = radius + rng.random_range(-0.2..0.2);
                Vector2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let smooth = smooth_points(&noisy, 3.0);
        let worst = |pts: &[Vector2<f64>]| {
            pts[20..380]
                .iter()
                .map(|p| (p.norm() - radius).abs())
                .fold(0.0, f64::max)
        };
        assert!(worst(&noisy) > 0.15);
        assert!(worst(&smooth) < 0.06, "{}", worst(&smooth));
        // Noise-free points on a circle stay on it: no shrinkage.
        let exact: Vec<Vector2<f64>> = (0..400)
            .map(|i| {
                Vector2::new(
                    radius * (i as f64 * 0.005).cos(),
                    radius * (i as f64 * 0.005).sin(),
                )
            })
            .collect();
        assert!(worst(&smooth_points(&exact, 3.0)) < 1e-3);
    }

    #[test]
    fn area_sign_follows_the_turning() {
        let ccw = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(1.0, 1.0),
        ];
        assert!((closed_signed_area2(&ccw) - 1.0).abs() < 1e-12);
    }
}
