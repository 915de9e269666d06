//! Queries against an outer polyline: where a normal meets it, and how far a point is from it.

use nalgebra::{Point2, Vector2};

/// Distance along the ray `from + x·direction` (unit `direction`, `x ≥ 0`) to the nearest
/// crossing of the polyline, as the paper does it: move the polyline so that `from` is at the
/// origin and turn it so that the ray is the +x axis; every segment whose ends lie on opposite
/// sides of the axis crosses it at its x-intercept; the nearest intercept ahead is the answer.
/// A segment end exactly on the axis counts for one of the two segments sharing it only.
pub fn first_crossing(
    polyline: &[Point2<f64>],
    from: Point2<f64>,
    direction: Vector2<f64>,
) -> Option<f64> {
    let across = Vector2::new(-direction.y, direction.x);
    let local = |p: &Point2<f64>| {
        let d = p - from;
        (d.dot(&direction), d.dot(&across))
    };
    let mut best: Option<f64> = None;
    let mut previous = local(polyline.first()?);
    for p in &polyline[1..] {
        let (xb, yb) = local(p);
        let (xa, ya) = previous;
        previous = (xb, yb);
        if (ya <= 0.0) == (yb <= 0.0) {
            continue;
        }
        let x = xa + (xb - xa) * (-ya / (yb - ya));
        if x >= 0.0 && best.is_none_or(|b| x < b) {
            best = Some(x);
        }
    }
    best
}

/// The point of a polyline nearest a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolylineProjection {
    pub point: Point2<f64>,
    pub distance: f64,
    /// Segment index and position along it in [0, 1].
    pub segment: usize,
    pub along: f64,
}

impl PolylineProjection {
    /// True when the nearest point is one of the polyline's two ends: the query lies beyond
    /// what the polyline covers.
    pub fn at_an_end(&self, segments: usize) -> bool {
        (self.segment == 0 && self.along <= 0.0)
            || (self.segment + 1 == segments && self.along >= 1.0)
    }
}

/// Nearest point of the polyline (at least 2 points) to `q`, by looking at every segment.
pub fn project(polyline: &[Point2<f64>], q: Point2<f64>) -> PolylineProjection {
    let mut best = PolylineProjection {
        point: polyline[0],
        distance: f64::INFINITY,
        segment: 0,
        along: 0.0,
    };
    for (k, w) in polyline.windows(2).enumerate() {
        let d = w[1] - w[0];
        let len2 = d.norm_squared();
        let u = if len2 > 0.0 {
            ((q - w[0]).dot(&d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p = w[0] + d * u;
        let dist = (q - p).norm();
        if dist < best.distance {
            best = PolylineProjection {
                point: p,
                distance: dist,
                segment: k,
                along: u,
            };
        }
    }
    best
}

/// Unit normal of segment `k` on its left (looking along the polyline).
pub fn segment_left_normal(polyline: &[Point2<f64>], k: usize) -> Vector2<f64> {
    let d = (polyline[k + 1] - polyline[k]).normalize();
    Vector2::new(-d.y, d.x)
}

/// The normal to judge the side of a point by at a projection: the segment's, or at a vertex
/// the mean of the two segments' (a pseudo-normal, so that points off a convex or a concave
/// corner get the right sign).
pub fn pseudo_left_normal(polyline: &[Point2<f64>], at: &PolylineProjection) -> Vector2<f64> {
    let segments = polyline.len() - 1;
    let here = segment_left_normal(polyline, at.segment);
    let neighbour = if at.along >= 1.0 && at.segment + 1 < segments {
        Some(at.segment + 1)
    } else if at.along <= 0.0 && at.segment > 0 {
        Some(at.segment - 1)
    } else {
        None
    };
    match neighbour {
        Some(k) => (here + segment_left_normal(polyline, k)).normalize(),
        None => here,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn crossing_of_a_step() {
        // A step profile above the x axis; rays straight up.
        let outer: Vec<Point2<f64>> = [(-5.0, 3.0), (0.0, 3.0), (0.0, 5.0), (5.0, 5.0)]
            .iter()
            .map(|&(x, y)| Point2::new(x, y))
            .collect();
        let up = Vector2::new(0.0, 1.0);
        assert_eq!(
            first_crossing(&outer, Point2::new(-1.0, 0.0), up),
            Some(3.0)
        );
        assert_eq!(first_crossing(&outer, Point2::new(2.0, 0.0), up), Some(5.0));
        // Off the ends: no crossing, nothing invented.
        assert_eq!(first_crossing(&outer, Point2::new(6.0, 0.0), up), None);
        // Behind the start does not count.
        assert_eq!(first_crossing(&outer, Point2::new(2.0, 6.0), up), None);
    }

    /// Against an obvious version: intersect the ray with every segment by solving the 2×2
    /// system, on random polylines.
    #[test]
    fn crossing_agrees_with_solving_every_segment() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..200 {
            let outer: Vec<Point2<f64>> = (0..30)
                .map(|i| Point2::new(i as f64 - 15.0, rng.random_range(2.0..9.0)))
                .collect();
            let from = Point2::new(rng.random_range(-14.0..14.0), rng.random_range(-1.0..1.0));
            let a: f64 = rng.random_range(1.2..1.9);
            let dir = Vector2::new(a.cos(), a.sin());
            let slow = outer
                .windows(2)
                .filter_map(|w| {
                    let e = w[1] - w[0];
                    let m = nalgebra::Matrix2::new(dir.x, -e.x, dir.y, -e.y);
                    let x = m.try_inverse()? * (w[0] - from);
                    (x[0] >= 0.0 && (0.0..=1.0).contains(&x[1])).then_some(x[0])
                })
                .fold(None, |b: Option<f64>, x| Some(b.map_or(x, |b| b.min(x))));
            let fast = first_crossing(&outer, from, dir);
            match (slow, fast) {
                (Some(s), Some(f)) => assert!((s - f).abs() < 1e-9, "{s} {f}"),
                (None, None) => {}
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn projection_and_pseudo_normal() {
        let line: Vec<Point2<f64>> = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0)]
            .iter()
            .map(|&(x, y)| Point2::new(x, y))
            .collect();
        let p = project(&line, Point2::new(2.0, 1.0));
        assert_eq!((p.segment, p.distance), (0, 1.0));
        assert!(!p.at_an_end(2));
        let corner = project(&line, Point2::new(5.0, -1.0));
        assert!((corner.point - Point2::new(4.0, 0.0)).norm() < 1e-12);
        let n = pseudo_left_normal(&line, &corner);
        assert!(n.dot(&(Point2::new(5.0, -1.0) - corner.point)) < 0.0);
        assert!(project(&line, Point2::new(-1.0, 0.0)).at_an_end(2));
    }
}
