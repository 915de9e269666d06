//! The centreline: the curve on the inner surface through the tags, with its arc length u.
//!
//! Sections at many angles θ give one centreline point each (where the section curve meets
//! the tags' height z_c(θ)). Arc length runs along a cubic Hermite curve through those
//! points (Catmull–Rom tangents in θ, Gauss–Legendre quadrature), on the measuring surface
//! (the points pushed out by the neutral offset along the surface normal).

use super::pspline::{GAUSS_W, GAUSS_X};
use crate::geometry::{Point, Vector};
use std::f64::consts::TAU;

/// Smooth interpolation of scalar samples `(x, y)` (x increasing): cubic Hermite with
/// three-point slopes; periodic with `period` when given, held constant beyond the ends
/// otherwise.
#[derive(Clone, Debug, Default)]
pub struct Interp1 {
    xs: Vec<f64>,
    ys: Vec<f64>,
    slopes: Vec<f64>,
    period: Option<f64>,
}

impl Interp1 {
    pub fn new(mut samples: Vec<(f64, f64)>, period: Option<f64>) -> Interp1 {
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (xs, ys): (Vec<f64>, Vec<f64>) = samples.into_iter().unzip();
        let n = xs.len();
        let mut slopes = vec![0.0; n];
        for i in 0..n {
            let prev = if i > 0 {
                Some((xs[i - 1], ys[i - 1]))
            } else {
                period.filter(|_| n > 1).map(|p| (xs[n - 1] - p, ys[n - 1]))
            };
            let next = if i + 1 < n {
                Some((xs[i + 1], ys[i + 1]))
            } else {
                period.filter(|_| n > 1).map(|p| (xs[0] + p, ys[0]))
            };
            slopes[i] = match (prev, next) {
                (Some(a), Some(b)) if b.0 > a.0 => (b.1 - a.1) / (b.0 - a.0),
                _ => 0.0,
            };
        }
        Interp1 {
            xs,
            ys,
            slopes,
            period,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    pub fn eval(&self, x: f64) -> f64 {
        let n = self.xs.len();
        match n {
            0 => return 0.0,
            1 => return self.ys[0],
            _ => {}
        }
        let (x, i, x0, x1) = match self.period {
            Some(p) => {
                let x = self.xs[0] + (x - self.xs[0]).rem_euclid(p);
                let i = self.xs.partition_point(|&a| a <= x).saturating_sub(1);
                let x1 = if i + 1 < n {
                    self.xs[i + 1]
                } else {
                    self.xs[0] + p
                };
                (x, i, self.xs[i], x1)
            }
            None => {
                if x <= self.xs[0] {
                    return self.ys[0];
                }
                if x >= self.xs[n - 1] {
                    return self.ys[n - 1];
                }
                let i = self.xs.partition_point(|&a| a <= x) - 1;
                (x, i, self.xs[i], self.xs[i + 1])
            }
        };
        let j = (i + 1) % n;
        let h = x1 - x0;
        let t = (x - x0) / h;
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * self.ys[i]
            + (t3 - 2.0 * t2 + t) * h * self.slopes[i]
            + (-2.0 * t3 + 3.0 * t2) * self.ys[j]
            + (t3 - t2) * h * self.slopes[j]
    }
}

/// Centreline samples and their arc length.
#[derive(Clone, Debug, Default)]
pub struct Centreline {
    /// Angles about the axle, increasing (unwrapped: may run past 2π).
    pub angles: Vec<f64>,
    /// Points on the inner surface (wheel frame).
    pub points: Vec<Point>,
    /// Arc length on the measuring surface from the first sample.
    pub arc: Vec<f64>,
    /// Closed loop: the last sample connects to the first.
    pub periodic: bool,
    /// Length of the whole loop (periodic) or from the first to the last sample.
    pub length: f64,
}

impl Centreline {
    /// Builds the arc-length table through `points` at `angles` (increasing), measured
    /// along `measure` (the same points, offset onto the measuring surface).
    pub fn new(angles: Vec<f64>, points: Vec<Point>, measure: &[Point], periodic: bool) -> Self {
        let n = angles.len();
        let angle_at = |i: isize| -> f64 {
            if periodic {
                let k = i.rem_euclid(n as isize) as usize;
                angles[k] + TAU * (i.div_euclid(n as isize)) as f64
            } else {
                angles[i.clamp(0, n as isize - 1) as usize]
            }
        };
        let point_at = |i: isize| -> Point {
            let k = if periodic {
                i.rem_euclid(n as isize) as usize
            } else {
                i.clamp(0, n as isize - 1) as usize
            };
            measure[k]
        };
        let tangent = |i: isize| -> Vector {
            let (a, b) = (angle_at(i - 1), angle_at(i + 1));
            if b > a {
                (point_at(i + 1) - point_at(i - 1)) / (b - a)
            } else {
                Vector::zeros()
            }
        };
        let segments = if periodic { n } else { n.saturating_sub(1) };
        let mut arc = Vec::with_capacity(n + 1);
        arc.push(0.0);
        let mut acc = 0.0;
        for k in 0..segments {
            let i = k as isize;
            let (a0, a1) = (angle_at(i), angle_at(i + 1));
            let h = a1 - a0;
            let (p0, p1) = (point_at(i), point_at(i + 1));
            let (m0, m1) = (tangent(i) * h, tangent(i + 1) * h);
            let mut seg = 0.0;
            for g in 0..4 {
                let t = GAUSS_X[g];
                let d = (p0.coords * (6.0 * t * t - 6.0 * t)
                    + m0 * (3.0 * t * t - 4.0 * t + 1.0)
                    + p1.coords * (-6.0 * t * t + 6.0 * t)
                    + m1 * (3.0 * t * t - 2.0 * t))
                    .norm();
                seg += GAUSS_W[g] * d;
            }
            acc += seg;
            arc.push(acc);
        }
        let length = acc;
        if !periodic {
            arc.truncate(n.max(1));
        }
        Centreline {
            angles,
            points,
            arc,
            periodic,
            length,
        }
    }

    /// Arc length at angle `theta` (linear between samples; samples are ~1 mm apart). For a
    /// periodic centreline `theta` is taken modulo 2π from the first sample.
    pub fn arc_at(&self, theta: f64) -> f64 {
        let n = self.angles.len();
        let t = if self.periodic {
            self.angles[0] + (theta - self.angles[0]).rem_euclid(TAU)
        } else {
            theta
        };
        let k = self.angles.partition_point(|&a| a <= t);
        if k == 0 {
            return self.arc[0] - self.rate(0) * (self.angles[0] - t);
        }
        let i = k - 1;
        let Some((a0, a1, s0, s1)) = self.segment(i) else {
            return self.arc[n - 1] + self.rate(n - 1) * (t - self.angles[n - 1]);
        };
        s0 + (s1 - s0) * (t - a0) / (a1 - a0)
    }

    /// Angles and arc lengths at both ends of the segment after sample `i` (across the seam
    /// when periodic); `None` past the last sample of an open centreline.
    fn segment(&self, i: usize) -> Option<(f64, f64, f64, f64)> {
        if i + 1 < self.angles.len() {
            Some((
                self.angles[i],
                self.angles[i + 1],
                self.arc[i],
                self.arc[i + 1],
            ))
        } else if self.periodic {
            Some((
                self.angles[i],
                self.angles[0] + TAU,
                self.arc[i],
                self.length,
            ))
        } else {
            None
        }
    }

    /// Arc length per radian near sample `i` (for extrapolation).
    fn rate(&self, i: usize) -> f64 {
        let n = self.angles.len();
        if n < 2 {
            return 0.0;
        }
        let (a, b) = if i + 1 < n { (i, i + 1) } else { (i - 1, i) };
        (self.arc[b] - self.arc[a]) / (self.angles[b] - self.angles[a])
    }

    /// Angle at arc length `s` (inverse of [`arc_at`](Self::arc_at)).
    pub fn angle_at_arc(&self, s: f64) -> f64 {
        let n = self.angles.len();
        let (s, turns) = if self.periodic {
            (s.rem_euclid(self.length), (s.div_euclid(self.length)) * TAU)
        } else {
            (s, 0.0)
        };
        let k = self.arc[..n].partition_point(|&a| a <= s);
        if k == 0 {
            return self.angles[0] - (self.arc[0] - s) / self.rate(0).max(f64::MIN_POSITIVE);
        }
        let i = k - 1;
        let Some((a0, a1, s0, s1)) = self.segment(i) else {
            return self.angles[n - 1]
                + (s - self.arc[n - 1]) / self.rate(n - 1).max(f64::MIN_POSITIVE);
        };
        turns + a0 + (a1 - a0) * (s - s0) / (s1 - s0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_length_and_inverse() {
        let n = 2000;
        let r = 330.0;
        let angles: Vec<f64> = (0..n).map(|i| 0.2 + i as f64 * TAU / n as f64).collect();
        let points: Vec<Point> = angles
            .iter()
            .map(|a| Point::new(r * a.cos(), r * a.sin(), 0.0))
            .collect();
        let c = Centreline::new(angles, points.clone(), &points, true);
        assert!((c.length - TAU * r).abs() < 1e-6, "{}", c.length - TAU * r);
        let s = c.arc_at(0.2 + 1.0);
        assert!((s - r).abs() < 1e-6);
        assert!((c.angle_at_arc(r) - 1.2).abs() < 1e-9);
        // Wraps.
        assert!((c.arc_at(0.1) - (TAU - 0.1) * r).abs() < 1e-6);
    }

    #[test]
    fn periodic_interpolation_is_smooth_through_samples() {
        let f = Interp1::new(vec![(0.0, 1.0), (2.0, 3.0), (4.0, 1.0)], Some(6.0));
        assert_eq!(f.eval(2.0), 3.0);
        assert!((f.eval(6.0) - 1.0).abs() < 1e-12);
        assert!((f.eval(-4.0) - 3.0).abs() < 1e-12);
        let g = Interp1::new(vec![(0.0, 1.0), (2.0, 3.0)], None);
        assert_eq!(g.eval(-5.0), 1.0);
        assert_eq!(g.eval(5.0), 3.0);
    }
}
