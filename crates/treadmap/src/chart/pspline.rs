//! Penalised cubic B-spline regression (a P-spline, Eilers & Marx): uniform knots, a
//! second-difference penalty on the coefficients, iteratively reweighted for outliers.
//!
//! Why not an interpolating spline: the chart is fitted to noisy clouds (σ 0.2–0.5 mm, with
//! outliers) as well as to clean meshes, and a regression spline takes any number of points
//! in any order in one pass (no sorting), with a banded system whose size depends on the
//! curve length, not on the point count. The interpolating C² spline in `spline.rs` (2D
//! section method) could share the banded solver and the B-spline basis later.

/// One-sided weight of Tukey's biweight, in robust standard deviations.
const TUKEY_C: f64 = 4.685;
/// Median absolute deviation to standard deviation for normal residuals.
const MAD_TO_SIGMA: f64 = 1.4826;
/// Ridge added to the diagonal (relative to its mean) so that coefficients over knot spans
/// without data and without curvature stay determined.
const RIDGE: f64 = 1e-12;

/// Gauss–Legendre nodes and weights on [0, 1] (4 points: exact for degree 7), for the arc
/// lengths of the section curves and the centreline.
pub(crate) const GAUSS_X: [f64; 4] = [
    0.069_431_844_202_973_71,
    0.330_009_478_207_571_9,
    0.669_990_521_792_428_1,
    0.930_568_155_797_026_3,
];
pub(crate) const GAUSS_W: [f64; 4] = [
    0.173_927_422_568_726_9,
    0.326_072_577_431_273_1,
    0.326_072_577_431_273_1,
    0.173_927_422_568_726_9,
];

/// A fitted cubic spline `f(x)` on uniform knots over `[start, start + n_segments·step]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UniformCubic {
    pub start: f64,
    pub step: f64,
    /// `n_segments + 3` B-spline coefficients.
    pub coefficients: Vec<f64>,
}

/// Value and first two derivatives of the spline at a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet {
    pub value: f64,
    pub d1: f64,
    pub d2: f64,
}

impl UniformCubic {
    pub fn n_segments(&self) -> usize {
        self.coefficients.len().saturating_sub(3)
    }

    pub fn end(&self) -> f64 {
        self.start + self.n_segments() as f64 * self.step
    }

    /// Segment index and local parameter in [0, 1] of `x` (clamped to the domain).
    fn locate(&self, x: f64) -> (usize, f64) {
        let n = self.n_segments();
        let t = ((x - self.start) / self.step).clamp(0.0, n as f64);
        let seg = (t.floor() as usize).min(n - 1);
        (seg, t - seg as f64)
    }

    pub fn eval(&self, x: f64) -> Jet {
        let (seg, t) = self.locate(x);
        let c = &self.coefficients[seg..seg + 4];
        let b = basis(t);
        let d1 = basis_d1(t);
        let d2 = basis_d2(t);
        let dot = |w: [f64; 4]| w[0] * c[0] + w[1] * c[1] + w[2] * c[2] + w[3] * c[3];
        Jet {
            value: dot(b),
            d1: dot(d1) / self.step,
            d2: dot(d2) / (self.step * self.step),
        }
    }
}

/// Uniform cubic B-spline basis on a segment, local parameter t ∈ [0, 1].
#[inline]
pub fn basis(t: f64) -> [f64; 4] {
    let s = 1.0 - t;
    let t2 = t * t;
    let t3 = t2 * t;
    [
        s * s * s / 6.0,
        (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
        (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
        t3 / 6.0,
    ]
}

#[inline]
fn basis_d1(t: f64) -> [f64; 4] {
    let s = 1.0 - t;
    [
        -0.5 * s * s,
        1.5 * t * t - 2.0 * t,
        -1.5 * t * t + t + 0.5,
        0.5 * t * t,
    ]
}

#[inline]
fn basis_d2(t: f64) -> [f64; 4] {
    [1.0 - t, 3.0 * t - 2.0, -3.0 * t + 1.0, t]
}

/// Symmetric positive definite matrix with half-bandwidth 3, lower band stored by row:
/// `band[i][k]` is entry (i, i − k).
#[derive(Clone, Debug, Default)]
struct Band4 {
    band: Vec<[f64; 4]>,
}

impl Band4 {
    fn reset(&mut self, n: usize) {
        self.band.clear();
        self.band.resize(n, [0.0; 4]);
    }

    #[inline]
    fn add(&mut self, i: usize, j: usize, v: f64) {
        // i ≥ j
        self.band[i][i - j] += v;
    }

    /// In-place Cholesky, then solves for `rhs` (overwritten with the solution). `false`
    /// when the matrix is not positive definite.
    fn solve(&mut self, rhs: &mut [f64]) -> bool {
        let n = self.band.len();
        for i in 0..n {
            for k in (1..4).rev() {
                if k > i {
                    continue;
                }
                // L[i][i-k] = (A[i][i-k] - Σ_{m} L[i][i-k-m]·L[i-k][i-k-m]) / L[i-k][i-k]
                let j = i - k;
                let mut sum = self.band[i][k];
                for m in 1..(4 - k) {
                    if m > j {
                        break;
                    }
                    sum -= self.band[i][k + m] * self.band[j][m];
                }
                self.band[i][k] = sum / self.band[j][0];
            }
            let mut diag = self.band[i][0];
            for k in 1..4.min(i + 1) {
                diag -= self.band[i][k] * self.band[i][k];
            }
            if diag.is_nan() || diag <= 0.0 {
                return false;
            }
            self.band[i][0] = diag.sqrt();
        }
        for i in 0..n {
            let mut s = rhs[i];
            for k in 1..4.min(i + 1) {
                s -= self.band[i][k] * rhs[i - k];
            }
            rhs[i] = s / self.band[i][0];
        }
        for i in (0..n).rev() {
            let mut s = rhs[i];
            for k in 1..4 {
                if i + k < n {
                    s -= self.band[i + k][k] * rhs[i + k];
                }
            }
            rhs[i] = s / self.band[i][0];
        }
        true
    }
}

/// How to fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PsplineParams {
    /// Knot spacing in x units.
    pub step: f64,
    /// Penalty weight λ on squared second differences of the coefficients.
    pub lambda: f64,
    /// Reweighting rounds after the first fit (0: plain least squares).
    pub robust_rounds: usize,
    /// Smallest robust scale used for the weights (x and y units of the data): clean data
    /// must not be trimmed to its rounding noise.
    pub min_sigma: f64,
}

/// Reusable buffers: a section fit per station per frame should not allocate.
#[derive(Clone, Debug, Default)]
pub struct PsplineWorkspace {
    normal: Band4,
    rhs: Vec<f64>,
    residuals: Vec<f64>,
    scratch: Vec<f64>,
    /// Per point: segment and basis values (computed once, used every round).
    segments: Vec<u32>,
    bases: Vec<[f64; 4]>,
    pub weights: Vec<f64>,
}

/// Result of a fit beyond the curve itself.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PsplineFit {
    /// Robust standard deviation of the residuals of the last round.
    pub sigma: f64,
    /// Points with zero weight in the last round (outliers).
    pub rejected: usize,
}

/// Fits `y ≈ f(x)` over `[x_min, x_max]` and writes the curve into `out`. Points are
/// `(x, y)`. `None` when there are too few points or the system is singular.
///
/// `penalty_scale`, when given, multiplies λ for each second difference (coefficients k,
/// k+1, k+2): a smoothing that is uniform in another parameter than x.
pub fn fit(
    xs: &[f64],
    ys: &[f64],
    x_range: (f64, f64),
    params: &PsplineParams,
    penalty_scale: Option<&[f64]>,
    ws: &mut PsplineWorkspace,
    out: &mut UniformCubic,
) -> Option<PsplineFit> {
    let n_points = xs.len();
    if n_points < 4 || x_range.1.is_nan() || x_range.0.is_nan() || x_range.1 <= x_range.0 {
        return None;
    }
    let n_seg = (((x_range.1 - x_range.0) / params.step).ceil() as usize).max(1);
    let n_coef = n_seg + 3;
    out.start = x_range.0;
    out.step = (x_range.1 - x_range.0) / n_seg as f64;
    out.coefficients.clear();
    out.coefficients.resize(n_coef, 0.0);
    ws.weights.clear();
    ws.weights.resize(n_points, 1.0);
    ws.segments.clear();
    ws.bases.clear();
    for &x in xs {
        let (seg, t) = out.locate(x);
        ws.segments.push(seg as u32);
        ws.bases.push(basis(t));
    }
    let mut result = PsplineFit {
        sigma: 0.0,
        rejected: 0,
    };
    for round in 0..=params.robust_rounds {
        ws.normal.reset(n_coef);
        ws.rhs.clear();
        ws.rhs.resize(n_coef, 0.0);
        for (k, (&y, &w)) in ys.iter().zip(&ws.weights).enumerate() {
            if w == 0.0 {
                continue;
            }
            let seg = ws.segments[k] as usize;
            let b = ws.bases[k];
            for (a, &ba) in b.iter().enumerate() {
                let wa = w * ba;
                ws.rhs[seg + a] += wa * y;
                for (c, &bc) in b.iter().enumerate().take(a + 1) {
                    ws.normal.add(seg + a, seg + c, wa * bc);
                }
            }
        }
        // Second-difference penalty: rows (1, -2, 1) at k, k+1, k+2.
        let lambda = params.lambda;
        if lambda > 0.0 {
            for k in 0..n_coef - 2 {
                let d = [1.0, -2.0, 1.0];
                let l = lambda * penalty_scale.map_or(1.0, |s| s[k]);
                for a in 0..3 {
                    for c in 0..=a {
                        ws.normal.add(k + a, k + c, l * d[a] * d[c]);
                    }
                }
            }
        }
        let mean_diag = ws.normal.band.iter().map(|r| r[0]).sum::<f64>() / n_coef as f64;
        for r in &mut ws.normal.band {
            r[0] += RIDGE * mean_diag.max(f64::MIN_POSITIVE);
        }
        let mut rhs = std::mem::take(&mut ws.rhs);
        let ok = ws.normal.solve(&mut rhs);
        out.coefficients.copy_from_slice(&rhs);
        ws.rhs = rhs;
        if !ok {
            return None;
        }
        // Residuals and a robust scale.
        ws.residuals.clear();
        let c = &out.coefficients;
        ws.residuals.extend(
            ys.iter()
                .zip(&ws.segments)
                .zip(&ws.bases)
                .map(|((&y, &seg), b)| {
                    let s = seg as usize;
                    y - (b[0] * c[s] + b[1] * c[s + 1] + b[2] * c[s + 2] + b[3] * c[s + 3])
                }),
        );
        ws.scratch.clear();
        ws.scratch.extend(
            ws.residuals
                .iter()
                .zip(&ws.weights)
                .filter(|(_, w)| **w > 0.0)
                .map(|(r, _)| r.abs()),
        );
        if ws.scratch.is_empty() {
            return None;
        }
        let mid = ws.scratch.len() / 2;
        let (_, mad, _) = ws.scratch.select_nth_unstable_by(mid, f64::total_cmp);
        let sigma = (MAD_TO_SIGMA * *mad).max(params.min_sigma);
        result.sigma = sigma;
        if round == params.robust_rounds {
            break;
        }
        let limit = TUKEY_C * sigma;
        result.rejected = 0;
        for (w, r) in ws.weights.iter_mut().zip(&ws.residuals) {
            let q = r / limit;
            *w = if q.abs() < 1.0 {
                let s = 1.0 - q * q;
                s * s
            } else {
                result.rejected += 1;
                0.0
            };
        }
    }
    Some(result)
}

/// Residual of point `k` in the last round of the last [`fit`] with this workspace.
impl PsplineWorkspace {
    pub fn residual(&self, k: usize) -> f64 {
        self.residuals[k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn band_cholesky_matches_dense_solve() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 12;
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut band = Band4::default();
        band.reset(n);
        for i in 0..n {
            for k in 0..4.min(i + 1) {
                let v = if k == 0 {
                    10.0 + rng.random::<f64>()
                } else {
                    rng.random::<f64>()
                };
                dense[(i, i - k)] = v;
                dense[(i - k, i)] = v;
                band.add(i, i - k, v);
            }
        }
        let b: Vec<f64> = (0..n).map(|i| i as f64 - 3.0).collect();
        let expected = dense
            .lu()
            .solve(&nalgebra::DVector::from_vec(b.clone()))
            .unwrap();
        let mut x = b;
        assert!(band.solve(&mut x));
        for i in 0..n {
            assert!((x[i] - expected[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn reproduces_a_cubic_and_rejects_outliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let f = |x: f64| 0.5 * x * x * x - x + 2.0;
        let mut xs: Vec<f64> = (0..400).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut ys: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
        // 5 % gross outliers.
        for k in 0..20 {
            xs.push(rng.random_range(-2.0..2.0));
            ys.push(50.0 + k as f64);
        }
        let params = PsplineParams {
            step: 0.25,
            lambda: 1e-6,
            robust_rounds: 3,
            min_sigma: 1e-6,
        };
        let mut ws = PsplineWorkspace::default();
        let mut out = UniformCubic::default();
        let fit = fit(&xs, &ys, (-2.0, 2.0), &params, None, &mut ws, &mut out).unwrap();
        assert!(fit.rejected >= 20, "{fit:?}");
        for x in [-1.9, -0.3, 0.0, 1.1, 1.95] {
            let j = out.eval(x);
            assert!((j.value - f(x)).abs() < 1e-6, "{x}: {j:?}");
            assert!((j.d1 - (1.5 * x * x - 1.0)).abs() < 1e-4);
            assert!((j.d2 - 3.0 * x).abs() < 1e-2);
        }
    }
}
