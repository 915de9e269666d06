//! Parametric C² cubic splines through points in any dimension, with chord-length parameters,
//! arc length and its inverse. Used for cross-section curves (2D) and chart curves (3D).
//!
//! Written here rather than taken from a crate: the `splines` crate has no interpolating C²
//! cubic, and what we need is small — a tridiagonal solve for the knot slopes, Hermite
//! evaluation, and arc length by Gauss–Legendre quadrature with a Newton inverse.
//!
//! The parameter `t` of a knot is the chord length from the first point, so `t` is close to
//! arc length and the speed |dP/dt| stays near 1: quadrature converges fast and Newton steps in
//! `t` are nearly steps in arc length.

use nalgebra::SVector;

/// How the spline behaves at its two ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EndCondition<const D: usize> {
    /// Zero second derivative at both ends. Forces zero curvature at the ends, which a real
    /// curve seldom has: errors of order h²·κ in the first few segments.
    Natural,
    /// The third derivative is continuous across the second and the second-to-last knots (as
    /// MATLAB's `spline`). Reproduces any cubic through the end segments; the best choice
    /// when nothing is known about the ends. Needs at least 4 points.
    NotAKnot,
    /// Given first derivatives dP/dt at the two ends. With chord-length parameters a unit
    /// tangent is the right magnitude.
    Clamped {
        start: SVector<f64, D>,
        end: SVector<f64, D>,
    },
}

/// Why a spline could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SplineError {
    #[error("{found} points given; this spline needs at least {needed}")]
    TooFewPoints { found: usize, needed: usize },
    #[error("point {index} repeats the point before it; drop repeated points first")]
    RepeatedPoint { index: usize },
    #[error("point {index} has a non-finite coordinate")]
    NonFinite { index: usize },
}

/// Quadrature tolerance per knot interval, relative to the interval's parameter length.
const QUADRATURE_RELATIVE_TOLERANCE: f64 = 1e-13;
/// Halvings of a knot interval before the adaptive quadrature accepts what it has.
const QUADRATURE_MAX_DEPTH: u32 = 12;
/// Newton steps of the arc-length inverse before it falls back on bisection alone.
const INVERSE_MAX_ITERATIONS: usize = 60;
/// The inverse stops when the length is matched to this (mm, or whatever unit the points are in).
const INVERSE_LENGTH_TOLERANCE: f64 = 1e-12;

/// Gauss–Legendre nodes and weights on [-1, 1], 5 points (exact for degree 9).
const GAUSS_NODES: [f64; 5] = [
    0.0,
    -0.538_469_310_105_683_1,
    0.538_469_310_105_683_1,
    -0.906_179_845_938_664,
    0.906_179_845_938_664,
];
const GAUSS_WEIGHTS: [f64; 5] = [
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
    0.236_926_885_056_189_1,
];

/// A C² piecewise-cubic curve through points, parametrised by cumulative chord length.
#[derive(Clone, Debug)]
pub struct CubicSpline<const D: usize> {
    /// Knot parameters: chord length from the first point.
    params: Vec<f64>,
    points: Vec<SVector<f64, D>>,
    /// dP/dt at each knot.
    slopes: Vec<SVector<f64, D>>,
    /// Arc length from the first knot to each knot.
    arc_at_knot: Vec<f64>,
}

/// A spline in the plane (cross-section curves).
pub type Spline2 = CubicSpline<2>;
/// A spline in space (chart curves).
pub type Spline3 = CubicSpline<3>;

/// Position, first and second derivative with respect to the parameter at one `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplineSample<const D: usize> {
    pub point: SVector<f64, D>,
    pub first: SVector<f64, D>,
    pub second: SVector<f64, D>,
}

impl<const D: usize> CubicSpline<D> {
    /// Fits the interpolating spline through `points` in the order given. Consecutive points
    /// must differ (chord-length parameters would repeat).
    pub fn fit(points: &[SVector<f64, D>], end: EndCondition<D>) -> Result<Self, SplineError> {
        let needed = match end {
            EndCondition::NotAKnot => 4,
            _ => 2,
        };
        if points.len() < needed {
            return Err(SplineError::TooFewPoints {
                found: points.len(),
                needed,
            });
        }
        if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(SplineError::NonFinite { index });
        }
        let mut params = Vec::with_capacity(points.len());
        params.push(0.0);
        for i in 1..points.len() {
            let chord = (points[i] - points[i - 1]).norm();
            if chord <= 0.0 {
                return Err(SplineError::RepeatedPoint { index: i });
            }
            params.push(params[i - 1] + chord);
        }
        let slopes = knot_slopes(&params, points, &end);
        let mut spline = CubicSpline {
            params,
            points: points.to_vec(),
            slopes,
            arc_at_knot: Vec::new(),
        };
        spline.arc_at_knot = spline.cumulative_at_knots(&|t| spline.derivative(t).norm());
        Ok(spline)
    }

    /// The knot parameters (chord length from the first point).
    pub fn knots(&self) -> &[f64] {
        &self.params
    }

    /// The points the spline passes through.
    pub fn points(&self) -> &[SVector<f64, D>] {
        &self.points
    }

    /// Largest parameter (the first is 0).
    pub fn param_end(&self) -> f64 {
        *self.params.last().expect("a fitted spline has knots")
    }

    /// Index of the knot interval holding `t` (clamped to the first and last interval).
    pub fn segment_of(&self, t: f64) -> usize {
        let last = self.params.len() - 2;
        self.params
            .partition_point(|&p| p <= t)
            .saturating_sub(1)
            .min(last)
    }

    /// Position and derivatives at `t` (outside [0, param_end] the end cubic is extended).
    pub fn sample(&self, t: f64) -> SplineSample<D> {
        let k = self.segment_of(t);
        let h = self.params[k + 1] - self.params[k];
        let u = (t - self.params[k]) / h;
        let (p0, p1) = (self.points[k], self.points[k + 1]);
        let (m0, m1) = (self.slopes[k] * h, self.slopes[k + 1] * h);
        let (u2, u3) = (u * u, u * u * u);
        let point = p0 * (2.0 * u3 - 3.0 * u2 + 1.0)
            + m0 * (u3 - 2.0 * u2 + u)
            + p1 * (-2.0 * u3 + 3.0 * u2)
            + m1 * (u3 - u2);
        let first = (p0 * (6.0 * u2 - 6.0 * u)
            + m0 * (3.0 * u2 - 4.0 * u + 1.0)
            + p1 * (-6.0 * u2 + 6.0 * u)
            + m1 * (3.0 * u2 - 2.0 * u))
            / h;
        let second = (p0 * (12.0 * u - 6.0)
            + m0 * (6.0 * u - 4.0)
            + p1 * (-12.0 * u + 6.0)
            + m1 * (6.0 * u - 2.0))
            / (h * h);
        SplineSample {
            point,
            first,
            second,
        }
    }

    pub fn point(&self, t: f64) -> SVector<f64, D> {
        self.sample(t).point
    }

    /// dP/dt.
    pub fn derivative(&self, t: f64) -> SVector<f64, D> {
        self.sample(t).first
    }

    /// Unit tangent in the direction of growing `t`.
    pub fn tangent(&self, t: f64) -> SVector<f64, D> {
        self.derivative(t).normalize()
    }

    /// Total arc length.
    pub fn length(&self) -> f64 {
        *self.arc_at_knot.last().expect("a fitted spline has knots")
    }

    /// Arc length from the start to parameter `t`.
    pub fn arc_length_at(&self, t: f64) -> f64 {
        self.integral_at(&self.arc_at_knot, &|t| self.derivative(t).norm(), t)
    }

    /// The parameter at arc length `s` from the start (clamped to the curve).
    pub fn param_at_arc_length(&self, s: f64) -> f64 {
        self.param_at_integral(&self.arc_at_knot, &|t| self.derivative(t).norm(), s)
    }

    /// The integral of a positive `rate(t)` from the start to every knot: the table that
    /// [`Self::integral_at`] and [`Self::param_at_integral`] use. With `rate` = speed this is
    /// arc length; other rates give the length of a curve derived from this one (an offset
    /// curve, say) in the same parameter.
    pub fn cumulative_at_knots(&self, rate: &dyn Fn(f64) -> f64) -> Vec<f64> {
        let mut table = Vec::with_capacity(self.params.len());
        table.push(0.0);
        for k in 0..self.params.len() - 1 {
            let piece = integrate(rate, self.params[k], self.params[k + 1]);
            table.push(table[k] + piece);
        }
        table
    }

    /// ∫ rate from 0 to `t`, using a table from [`Self::cumulative_at_knots`].
    pub fn integral_at(&self, table: &[f64], rate: &dyn Fn(f64) -> f64, t: f64) -> f64 {
        let k = self.segment_of(t);
        table[k] + integrate(rate, self.params[k], t)
    }

    /// The `t` where ∫ rate from 0 reaches `s` (clamped to [0, param_end]): Newton steps
    /// (the rate is the derivative) kept inside a bisection bracket.
    pub fn param_at_integral(&self, table: &[f64], rate: &dyn Fn(f64) -> f64, s: f64) -> f64 {
        let total = *table.last().expect("table has one entry per knot");
        if s <= 0.0 {
            return 0.0;
        }
        if s >= total {
            return self.param_end();
        }
        let k = table.partition_point(|&c| c <= s).saturating_sub(1);
        let k = k.min(self.params.len() - 2);
        let (mut lo, mut hi) = (self.params[k], self.params[k + 1]);
        let target = s - table[k];
        let piece = table[k + 1] - table[k];
        let mut t = lo + (hi - lo) * (target / piece).clamp(0.0, 1.0);
        for _ in 0..INVERSE_MAX_ITERATIONS {
            let f = integrate(rate, self.params[k], t) - target;
            if f.abs() <= INVERSE_LENGTH_TOLERANCE {
                return t;
            }
            if f > 0.0 {
                hi = t;
            } else {
                lo = t;
            }
            let slope = rate(t);
            let newton = t - f / slope;
            t = if slope > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo <= f64::EPSILON * self.param_end().max(1.0) {
                break;
            }
        }
        t
    }
}

/// Adaptive 5-point Gauss–Legendre quadrature of `f` on [a, b].
fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    if b == a {
        return 0.0;
    }
    let whole = gauss(f, a, b);
    refine(f, a, b, whole, QUADRATURE_MAX_DEPTH, (b - a).abs())
}

fn refine(f: &dyn Fn(f64) -> f64, a: f64, b: f64, whole: f64, depth: u32, scale: f64) -> f64 {
    let mid = 0.5 * (a + b);
    let (left, right) = (gauss(f, a, mid), gauss(f, mid, b));
    let halves = left + right;
    if depth == 0 || (halves - whole).abs() <= QUADRATURE_RELATIVE_TOLERANCE * scale.max(1e-300) {
        return halves;
    }
    refine(f, a, mid, left, depth - 1, scale) + refine(f, mid, b, right, depth - 1, scale)
}

fn gauss(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let (half, centre) = (0.5 * (b - a), 0.5 * (a + b));
    GAUSS_NODES
        .iter()
        .zip(GAUSS_WEIGHTS)
        .map(|(x, w)| w * f(centre + half * x))
        .sum::<f64>()
        * half
}

/// Slopes dP/dt at the knots of the C² interpolant: one tridiagonal system, solved by the
/// Thomas algorithm for all coordinates at once.
fn knot_slopes<const D: usize>(
    params: &[f64],
    points: &[SVector<f64, D>],
    end: &EndCondition<D>,
) -> Vec<SVector<f64, D>> {
    let n = points.len();
    let h: Vec<f64> = params.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<SVector<f64, D>> = (0..n - 1)
        .map(|i| (points[i + 1] - points[i]) / h[i])
        .collect();
    // Row i: sub[i]·m[i-1] + diag[i]·m[i] + sup[i]·m[i+1] = rhs[i].
    let mut sub = vec![0.0; n];
    let mut diag = vec![0.0; n];
    let mut sup = vec![0.0; n];
    let mut rhs = vec![SVector::<f64, D>::zeros(); n];
    for i in 1..n - 1 {
        sub[i] = h[i];
        diag[i] = 2.0 * (h[i - 1] + h[i]);
        sup[i] = h[i - 1];
        rhs[i] = (delta[i - 1] * h[i] + delta[i] * h[i - 1]) * 3.0;
    }
    match end {
        EndCondition::Natural => {
            diag[0] = 2.0;
            sup[0] = 1.0;
            rhs[0] = delta[0] * 3.0;
            sub[n - 1] = 1.0;
            diag[n - 1] = 2.0;
            rhs[n - 1] = delta[n - 2] * 3.0;
        }
        EndCondition::Clamped { start, end } => {
            diag[0] = 1.0;
            rhs[0] = *start;
            diag[n - 1] = 1.0;
            rhs[n - 1] = *end;
        }
        EndCondition::NotAKnot => {
            let span = h[0] + h[1];
            diag[0] = h[1];
            sup[0] = span;
            rhs[0] = (delta[0] * ((h[0] + 2.0 * span) * h[1]) + delta[1] * (h[0] * h[0])) / span;
            let span = h[n - 3] + h[n - 2];
            sub[n - 1] = span;
            diag[n - 1] = h[n - 3];
            rhs[n - 1] = (delta[n - 3] * (h[n - 2] * h[n - 2])
                + delta[n - 2] * ((2.0 * span + h[n - 2]) * h[n - 3]))
                / span;
        }
    }
    // Thomas algorithm: forward elimination, back substitution.
    for i in 1..n {
        let factor = sub[i] / diag[i - 1];
        diag[i] -= factor * sup[i - 1];
        let previous = rhs[i - 1];
        rhs[i] -= previous * factor;
    }
    let mut slopes = rhs;
    slopes[n - 1] /= diag[n - 1];
    for i in (0..n - 1).rev() {
        let next = slopes[i + 1];
        slopes[i] = (slopes[i] - next * sup[i]) / diag[i];
    }
    slopes
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};
    use std::f64::consts::PI;

    fn circle(radius: f64, from: f64, to: f64, n: usize) -> Vec<Vector2<f64>> {
        (0..n)
            .map(|i| {
                let a = from + (to - from) * i as f64 / (n - 1) as f64;
                Vector2::new(radius * a.cos(), radius * a.sin())
            })
            .collect()
    }

    /// Largest distance from the circle over many samples of the spline.
    fn radial_error(spline: &Spline2, radius: f64) -> f64 {
        (0..=2000)
            .map(|i| spline.param_end() * i as f64 / 2000.0)
            .map(|t| (spline.point(t).norm() - radius).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn straight_line_is_reproduced_exactly() {
        let pts: Vec<Vector2<f64>> = [0.0, 0.3, 1.7, 2.0, 5.5, 6.0]
            .iter()
            .map(|&s| Vector2::new(1.0 + 0.6 * s, -2.0 + 0.8 * s))
            .collect();
        for end in [EndCondition::Natural, EndCondition::NotAKnot] {
            let spline = Spline2::fit(&pts, end).unwrap();
            assert!((spline.length() - 6.0).abs() < 1e-12);
            for s in [0.1, 1.0, 2.5, 5.9] {
                let t = spline.param_at_arc_length(s);
                let expected = Vector2::new(1.0 + 0.6 * s, -2.0 + 0.8 * s);
                assert!((spline.point(t) - expected).norm() < 1e-12);
                assert!((spline.tangent(t) - Vector2::new(0.6, 0.8)).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn circle_arc_length_and_position() {
        let radius = 50.0;
        let pts = circle(radius, -2.5, 2.5, 201);
        let spline = Spline2::fit(&pts, EndCondition::NotAKnot).unwrap();
        assert!(
            radial_error(&spline, radius) < 1e-6,
            "{}",
            radial_error(&spline, radius)
        );
        assert!((spline.length() - 5.0 * radius).abs() < 1e-6);
        // Arc length at an interior parameter, against the angle it reached.
        for s in [1.0, 33.3, 125.0, 249.0] {
            let t = spline.param_at_arc_length(s);
            assert!((spline.arc_length_at(t) - s).abs() < 1e-10);
            let p = spline.point(t);
            let angle = p.y.atan2(p.x);
            assert!(((angle + 2.5) * radius - s).abs() < 1e-5, "s {s}");
            let expected_tangent = Vector2::new(-angle.sin(), angle.cos());
            assert!((spline.tangent(t) - expected_tangent).norm() < 1e-6);
        }
    }

    #[test]
    fn natural_ends_have_no_curvature_and_clamped_ends_keep_their_tangent() {
        let radius = 20.0;
        let pts = circle(radius, 0.0, PI, 40);
        let natural = Spline2::fit(&pts, EndCondition::Natural).unwrap();
        assert!(natural.sample(0.0).second.norm() < 1e-9);
        assert!(natural.sample(natural.param_end()).second.norm() < 1e-9);
        let clamped = Spline2::fit(
            &pts,
            EndCondition::Clamped {
                start: Vector2::new(0.0, 1.0),
                end: Vector2::new(0.0, -1.0),
            },
        )
        .unwrap();
        assert!((clamped.derivative(0.0) - Vector2::new(0.0, 1.0)).norm() < 1e-12);
        // A natural spline is wrong near its ends on a circle; clamped and not-a-knot are not.
        let not_a_knot = Spline2::fit(&pts, EndCondition::NotAKnot).unwrap();
        assert!(radial_error(&natural, radius) > 10.0 * radial_error(&clamped, radius));
        assert!(radial_error(&not_a_knot, radius) < 1e-4);
    }

    #[test]
    fn error_shrinks_with_the_fourth_power_of_spacing() {
        let radius = 10.0;
        let coarse = Spline2::fit(&circle(radius, 0.0, 3.0, 16), EndCondition::NotAKnot).unwrap();
        let fine = Spline2::fit(&circle(radius, 0.0, 3.0, 31), EndCondition::NotAKnot).unwrap();
        let ratio = radial_error(&coarse, radius) / radial_error(&fine, radius);
        assert!(ratio > 12.0 && ratio < 20.0, "ratio {ratio}");
    }

    #[test]
    fn helix_length_in_3d() {
        let (radius, pitch) = (30.0, 8.0);
        let turns = 1.5;
        let pts: Vec<Vector3<f64>> = (0..=240)
            .map(|i| {
                let a = 2.0 * PI * turns * i as f64 / 240.0;
                Vector3::new(radius * a.cos(), radius * a.sin(), pitch * a / (2.0 * PI))
            })
            .collect();
        let spline = Spline3::fit(&pts, EndCondition::NotAKnot).unwrap();
        let per_radian = (radius * radius + (pitch / (2.0 * PI)).powi(2)).sqrt();
        let expected = per_radian * 2.0 * PI * turns;
        assert!(
            (spline.length() - expected).abs() < 1e-6,
            "{} vs {expected}",
            spline.length()
        );
        let t = spline.param_at_arc_length(0.5 * expected);
        let p = spline.point(t);
        assert!((p.z - 0.5 * pitch * turns).abs() < 1e-5);
    }

    #[test]
    fn bad_points_are_refused() {
        let p = Vector2::new(1.0, 1.0);
        assert_eq!(
            Spline2::fit(&[p, p * 2.0, p * 3.0], EndCondition::NotAKnot).unwrap_err(),
            SplineError::TooFewPoints {
                found: 3,
                needed: 4
            }
        );
        assert_eq!(
            Spline2::fit(&[p, p * 2.0, p * 2.0, p * 3.0], EndCondition::NotAKnot).unwrap_err(),
            SplineError::RepeatedPoint { index: 2 }
        );
        let nan = Vector2::new(f64::NAN, 0.0);
        assert!(matches!(
            Spline2::fit(&[p, nan], EndCondition::Natural),
            Err(SplineError::NonFinite { index: 1 })
        ));
    }
}
