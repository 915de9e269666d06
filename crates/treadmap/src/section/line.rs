//! The inner curve as the method measures it: a spline through the points, the side the outer
//! surface is on, and arc length `s` from the reference point — on the inner curve itself, or
//! on the neutral line `neutral_offset` mm outside it.

use super::error::SectionProblem;
use crate::spline::{EndCondition, Spline2};
use nalgebra::{Point2, Vector2};

/// Which side of the curve, looking along growing `s`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// +1 for left, −1 for right.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }

    pub fn opposite(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    /// The unit normal on this side of a unit `tangent`.
    pub fn normal(self, tangent: Vector2<f64>) -> Vector2<f64> {
        Vector2::new(-tangent.y, tangent.x) * self.sign()
    }

    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// Samples per knot interval when checking that the neutral line does not fold.
const FOLD_CHECK_SAMPLES: usize = 8;
/// The neutral line folds where its length grows slower than this fraction of the inner's.
const FOLD_RATE_FRACTION: f64 = 1e-3;
/// Newton steps when projecting the origin onto the spline.
const PROJECTION_ITERATIONS: usize = 30;

/// A fitted inner curve with its measuring arc length.
#[derive(Clone, Debug)]
pub struct SectionLine {
    spline: Spline2,
    outer_side: Side,
    neutral_offset: f64,
    /// Measuring length from the first point to each knot.
    table: Vec<f64>,
    origin_param: f64,
    origin_length: f64,
    origin_distance: f64,
}

impl SectionLine {
    /// Fits the not-a-knot spline through `points` (cleaned, in order) and finds the curve point
    /// nearest `origin`, which must be within `origin_tolerance` mm.
    pub fn new(
        points: &[Vector2<f64>],
        outer_side: Side,
        neutral_offset: f64,
        origin: Point2<f64>,
        origin_tolerance: f64,
    ) -> Result<SectionLine, SectionProblem> {
        let spline = Spline2::fit(points, EndCondition::NotAKnot)
            .map_err(|e| SectionProblem::BadOptions(format!("cannot fit the spline: {e}")))?;
        let mut line = SectionLine {
            spline,
            outer_side,
            neutral_offset,
            table: Vec::new(),
            origin_param: 0.0,
            origin_length: 0.0,
            origin_distance: 0.0,
        };
        line.check_no_fold()?;
        line.table = line.spline.cumulative_at_knots(&|t| line.rate(t));
        let (param, distance) = line.project(origin.coords);
        if distance.is_nan() || distance > origin_tolerance {
            return Err(SectionProblem::OriginFarFromCurve {
                x: origin.x,
                y: origin.y,
                distance,
                limit: origin_tolerance,
            });
        }
        line.origin_param = param;
        line.origin_length = line
            .spline
            .integral_at(&line.table, &|t| line.rate(t), param);
        line.origin_distance = distance;
        Ok(line)
    }

    /// Growth of the measuring length per unit parameter: the inner curve's speed, or the
    /// neutral line's, |P'|·(1 − C·σ·κ) with σ = ±1 the outer side and κ the signed curvature.
    fn rate(&self, t: f64) -> f64 {
        let d = self.spline.sample(t);
        let speed2 = d.first.norm_squared();
        let bend = d.first.x * d.second.y - d.first.y * d.second.x;
        speed2.sqrt() - self.neutral_offset * self.outer_side.sign() * bend / speed2
    }

    fn check_no_fold(&self) -> Result<(), SectionProblem> {
        if self.neutral_offset == 0.0 {
            return Ok(());
        }
        let knots = self.spline.knots();
        for k in 0..knots.len() - 1 {
            for i in 0..=FOLD_CHECK_SAMPLES {
                let t = knots[k] + (knots[k + 1] - knots[k]) * i as f64 / FOLD_CHECK_SAMPLES as f64;
                let speed = self.spline.derivative(t).norm();
                if self.rate(t) <= FOLD_RATE_FRACTION * speed {
                    let d = self.spline.sample(t);
                    let curvature =
                        (d.first.x * d.second.y - d.first.y * d.second.x) / d.first.norm().powi(3);
                    return Err(SectionProblem::OffsetFolds {
                        offset: self.neutral_offset,
                        radius: 1.0 / curvature.abs(),
                        x: d.point.x,
                        y: d.point.y,
                    });
                }
            }
        }
        Ok(())
    }

    /// Parameter and distance of the curve point nearest `q`: the nearest point of the
    /// polyline through the knots, refined by Newton steps on the spline.
    fn project(&self, q: Vector2<f64>) -> (f64, f64) {
        let pts = self.spline.points();
        let knots = self.spline.knots();
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..pts.len() - 1 {
            let d = pts[k + 1] - pts[k];
            let u = ((q - pts[k]).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
            let dist = (pts[k] + d * u - q).norm();
            if dist < best.0 {
                best = (dist, knots[k] + u * (knots[k + 1] - knots[k]));
            }
        }
        let end = self.spline.param_end();
        let mut t = best.1;
        for _ in 0..PROJECTION_ITERATIONS {
            let d = self.spline.sample(t);
            let r = d.point - q;
            let f = r.dot(&d.first);
            let df = d.first.norm_squared() + r.dot(&d.second);
            if df <= 0.0 {
                break;
            }
            let next = (t - f / df).clamp(0.0, end);
            let done = (next - t).abs() < 1e-13 * end.max(1.0);
            t = next;
            if done {
                break;
            }
        }
        let dist = (self.spline.point(t) - q).norm();
        if dist <= best.0 {
            (t, dist)
        } else {
            (best.1, best.0)
        }
    }

    /// The range of `s` the curve covers: from its first point to its last, relative to the
    /// origin (negative before it).
    pub fn s_range(&self) -> (f64, f64) {
        let total = *self.table.last().expect("table per knot");
        (-self.origin_length, total - self.origin_length)
    }

    /// Spline parameter at measuring length `s` from the origin (clamped to the curve).
    pub fn param_at_s(&self, s: f64) -> f64 {
        self.spline
            .param_at_integral(&self.table, &|t| self.rate(t), s + self.origin_length)
    }

    /// Measuring length from the origin at parameter `t`.
    pub fn s_at_param(&self, t: f64) -> f64 {
        self.spline.integral_at(&self.table, &|t| self.rate(t), t) - self.origin_length
    }

    pub fn point(&self, t: f64) -> Point2<f64> {
        Point2::from(self.spline.point(t))
    }

    pub fn tangent(&self, t: f64) -> Vector2<f64> {
        self.spline.tangent(t)
    }

    /// Unit normal at `t`, pointing to the outer side.
    pub fn normal(&self, t: f64) -> Vector2<f64> {
        self.outer_side.normal(self.spline.tangent(t))
    }

    pub fn outer_side(&self) -> Side {
        self.outer_side
    }

    pub fn neutral_offset(&self) -> f64 {
        self.neutral_offset
    }

    /// Length of the inner curve (not the neutral line), first point to last.
    pub fn inner_length(&self) -> f64 {
        self.spline.length()
    }

    /// Length of the inner curve between two parameters.
    pub fn inner_length_between(&self, t0: f64, t1: f64) -> f64 {
        (self.spline.arc_length_at(t1) - self.spline.arc_length_at(t0)).abs()
    }

    /// The curve point taken as the origin, and its distance from the point given.
    pub fn origin(&self) -> (Point2<f64>, f64) {
        (self.point(self.origin_param), self.origin_distance)
    }

    pub fn spline(&self) -> &Spline2 {
        &self.spline
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(radius: f64, n: usize) -> Vec<Vector2<f64>> {
        // Counter-clockwise lower half circle: outside is on the right.
        (0..n)
            .map(|i| {
                let a = -std::f64::consts::PI + std::f64::consts::PI * i as f64 / (n - 1) as f64;
                Vector2::new(radius * a.cos(), radius * a.sin())
            })
            .collect()
    }

    #[test]
    fn neutral_line_is_longer_by_offset_times_turning() {
        let radius = 100.0;
        let offset = 4.0;
        let pts = arc(radius, 181);
        let origin = Point2::new(0.0, -radius - 0.5);
        let inner = SectionLine::new(&pts, Side::Right, 0.0, origin, 1.0).unwrap();
        let neutral = SectionLine::new(&pts, Side::Right, offset, origin, 1.0).unwrap();
        let (lo, hi) = inner.s_range();
        assert!((hi - lo - std::f64::consts::PI * radius).abs() < 1e-6);
        assert!(lo.abs() - 0.5 * std::f64::consts::PI * radius < 1e-6);
        let (lo, hi) = neutral.s_range();
        // The neutral length adds offset × the spline's turning, whose end tangents are good to
        // ~1e-6 rad at this spacing.
        let expected = std::f64::consts::PI * (radius + offset);
        assert!(
            (hi - lo - expected).abs() < 1e-4,
            "{} vs {expected}",
            hi - lo
        );
        // The node at neutral length s lies at angle s / (R + C) from the origin.
        let t = neutral.param_at_s(52.0);
        let p = neutral.point(t);
        let angle = p.y.atan2(p.x) + 0.5 * std::f64::consts::PI;
        assert!((angle * (radius + offset) - 52.0).abs() < 1e-6);
        assert!((neutral.s_at_param(t) - 52.0).abs() < 1e-9);
        // Normals point out of the circle.
        assert!((neutral.normal(t) - p.coords / radius).norm() < 1e-6);
    }

    #[test]
    fn origin_far_away_and_folding_offset_are_refused() {
        let pts = arc(20.0, 60);
        let far = SectionLine::new(&pts, Side::Right, 0.0, Point2::new(0.0, 30.0), 10.0);
        assert!(matches!(
            far,
            Err(SectionProblem::OriginFarFromCurve { .. })
        ));
        // Outer side inside a 20 mm circle: an offset of 25 mm folds.
        let fold = SectionLine::new(&pts, Side::Left, 25.0, Point2::new(0.0, -20.0), 10.0);
        assert!(matches!(fold, Err(SectionProblem::OffsetFolds { .. })));
    }
}
