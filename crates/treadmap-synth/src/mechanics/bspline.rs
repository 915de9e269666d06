//! Cubic B-spline basis on an open (clamped) knot vector: the shape functions of the
//! meridian's tangent-angle change.

/// Spline degree.
const DEGREE: usize = 3;

/// The basis functions of a clamped cubic spline over `[knots[0], knots[last]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct CubicBasis {
    /// Full knot vector with the end knots repeated four times.
    knots: Vec<f64>,
}

/// Values and first derivatives of the (at most four) basis functions that do not vanish at
/// a point, starting with function `first`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BasisValues {
    pub first: usize,
    pub values: [f64; 4],
    pub derivatives: [f64; 4],
}

impl CubicBasis {
    /// # Panics
    /// With fewer than two breakpoints or breakpoints out of order (built in code).
    pub fn new(breakpoints: &[f64]) -> CubicBasis {
        assert!(breakpoints.len() >= 2);
        assert!(breakpoints.windows(2).all(|w| w[1] > w[0]));
        let mut knots = vec![breakpoints[0]; DEGREE];
        knots.extend_from_slice(breakpoints);
        knots.extend(std::iter::repeat_n(
            breakpoints[breakpoints.len() - 1],
            DEGREE,
        ));
        CubicBasis { knots }
    }

    /// Number of basis functions.
    pub fn len(&self) -> usize {
        self.knots.len() - DEGREE - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn start(&self) -> f64 {
        self.knots[0]
    }

    pub fn end(&self) -> f64 {
        self.knots[self.knots.len() - 1]
    }

    /// The distinct breakpoints (where the polynomial pieces meet).
    pub fn breakpoints(&self) -> &[f64] {
        &self.knots[DEGREE..self.knots.len() - DEGREE]
    }

    /// Knot span `i` with `knots[i] ≤ s < knots[i+1]` (the last span includes its end).
    fn span(&self, s: f64) -> usize {
        let n = self.len();
        if s >= self.knots[n] {
            return n - 1;
        }
        if s <= self.knots[DEGREE] {
            return DEGREE;
        }
        let mut lo = DEGREE;
        let mut hi = n;
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if s < self.knots[mid] {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        lo
    }

    /// Cox–de Boor at `s` (clamped to the range).
    pub fn eval(&self, s: f64) -> BasisValues {
        let s = s.clamp(self.start(), self.end());
        let i = self.span(s);
        let k = &self.knots;
        // Degree-2 values first (for the derivative), then degree 3.
        let mut n = [0.0f64; DEGREE + 1];
        n[0] = 1.0;
        let mut left = [0.0f64; DEGREE + 1];
        let mut right = [0.0f64; DEGREE + 1];
        let mut lower = [0.0f64; DEGREE];
        for j in 1..=DEGREE {
            left[j] = s - k[i + 1 - j];
            right[j] = k[i + j] - s;
            let mut saved = 0.0;
            for r in 0..j {
                let denom = right[r + 1] + left[j - r];
                let temp = if denom > 0.0 { n[r] / denom } else { 0.0 };
                n[r] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            n[j] = saved;
            if j == DEGREE - 1 {
                lower.copy_from_slice(&n[..DEGREE]);
            }
        }
        // d/ds N_{r,3} = 3 (N_{r,2}/(k[r+3]−k[r]) − N_{r+1,2}/(k[r+4]−k[r+1])).
        let first = i - DEGREE;
        let mut derivatives = [0.0; 4];
        for (r, d) in derivatives.iter_mut().enumerate() {
            let idx = first + r;
            let a = if r >= 1 { lower[r - 1] } else { 0.0 };
            let b = if r < DEGREE { lower[r] } else { 0.0 };
            let da = k[idx + DEGREE] - k[idx];
            let db = k[idx + DEGREE + 1] - k[idx + 1];
            let ta = if da > 0.0 { a / da } else { 0.0 };
            let tb = if db > 0.0 { b / db } else { 0.0 };
            *d = DEGREE as f64 * (ta - tb);
        }
        BasisValues {
            first,
            values: n,
            derivatives,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn basis() -> CubicBasis {
        CubicBasis::new(&[-10.0, -6.0, -1.0, 0.0, 2.5, 7.0, 10.0])
    }

    #[test]
    fn partition_of_unity_and_derivatives() {
        let b = basis();
        for i in 0..=400 {
            let s = -10.0 + i as f64 * 0.05;
            let e = b.eval(s);
            let sum: f64 = e.values.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "{s}: {sum}");
            let dsum: f64 = e.derivatives.iter().sum();
            assert!(dsum.abs() < 1e-9);
            // Derivative against finite differences of each function.
            let h = 1e-6;
            if s > -10.0 + h && s < 10.0 - h {
                let value_of = |x: f64, f: usize| {
                    let e = b.eval(x);
                    if f >= e.first && f < e.first + 4 {
                        e.values[f - e.first]
                    } else {
                        0.0
                    }
                };
                for r in 0..4 {
                    let f = e.first + r;
                    let num = (value_of(s + h, f) - value_of(s - h, f)) / (2.0 * h);
                    assert!((num - e.derivatives[r]).abs() < 1e-5, "{s} f{f}");
                }
            }
        }
    }

    #[test]
    fn only_end_functions_are_non_zero_at_the_ends() {
        let b = basis();
        let start = b.eval(-10.0);
        assert_eq!(start.first, 0);
        assert!((start.values[0] - 1.0).abs() < 1e-12);
        let end = b.eval(10.0);
        assert_eq!(end.first + 3, b.len() - 1);
        assert!((end.values[3] - 1.0).abs() < 1e-12);
    }
}
