//! One meridian section: the inner surface in the half-plane at angle θ through the axle,
//! in section coordinates (ρ = distance from the axle, z = along the axle), fitted as a
//! smooth curve with arc length.
//!
//! The curve is written in polar form about a pole inside the tyre cavity: `r(φ)` with
//! `φ` the angle about the pole (0 towards +ρ, growing towards +z). Sorting the section
//! points by φ is the "ordering" of the paper's nearest-neighbour sort, without its failure
//! on noisy clouds, and `r(φ)` is a function, so the fit is a 1D penalised spline that takes
//! points in any order. An inner liner section (a C open towards the rim) is star-shaped
//! about a point in the cavity, loaded or not.

use super::pspline::{self, GAUSS_W, GAUSS_X, PsplineParams, PsplineWorkspace, UniformCubic};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Newton steps for inverting arc length and for foot points.
const NEWTON_STEPS: usize = 8;

/// The point in the section plane that the section curves are written about (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SectionPole {
    /// Distance from the axle.
    pub rho: f64,
    /// Position along the axle.
    pub z: f64,
}

/// A point of a section in section coordinates (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionPoint {
    pub rho: f64,
    pub z: f64,
}

/// Points of one section, in polar form about the pole, ready to fit. Reused per station.
#[derive(Clone, Debug, Default)]
pub struct SectionSamples {
    pub phi: Vec<f64>,
    pub r: Vec<f64>,
}

impl SectionSamples {
    pub fn clear(&mut self) {
        self.phi.clear();
        self.r.clear();
    }

    pub fn len(&self) -> usize {
        self.phi.len()
    }

    pub fn is_empty(&self) -> bool {
        self.phi.is_empty()
    }

    pub fn push(&mut self, pole: &SectionPole, p: SectionPoint) {
        let (dx, dz) = (p.rho - pole.rho, p.z - pole.z);
        let r = dx.hypot(dz);
        if r > 0.0 {
            self.phi.push(dz.atan2(dx));
            self.r.push(r);
        }
    }
}

/// How a section is fitted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionFitParams {
    /// Knot spacing along the curve (mm).
    pub knot_spacing_mm: f64,
    /// Length below which the fit follows the data and above which it smooths (mm).
    pub smoothing_mm: f64,
    /// Reweighting rounds against outliers.
    pub robust_rounds: usize,
    /// Smallest robust noise scale (mm).
    pub min_sigma_mm: f64,
    /// Coverage bin along the curve (mm): data gaps are measured in these.
    pub coverage_bin_mm: f64,
    /// Empty runs up to this long are not gaps (point spacing of the data, mm).
    pub gap_flag_mm: f64,
    /// Empty runs up to this long are bridged by the fit and flagged; longer ones are holes.
    pub max_gap_mm: f64,
    /// Fewest points for a section fit.
    pub min_points: usize,
}

/// What a node of the section is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coverage {
    /// Data nearby.
    Covered,
    /// In a small gap the fit bridges.
    Bridged,
    /// Outside the data or in a large gap.
    Uncovered,
}

/// A fitted section curve with an arc-length table.
#[derive(Clone, Debug, Default)]
pub struct SectionCurve {
    pub pole: Option<SectionPole>,
    pub radius: UniformCubic,
    /// Arc length (on the measuring surface) at each knot, from the domain start.
    knot_arc: Vec<f64>,
    /// Offset of the measuring surface outside the curve (mm, the neutral offset C).
    offset: f64,
    /// Coverage bins over the φ domain: 0 empty, 1 data.
    coverage: Vec<u8>,
    coverage_step: f64,
    /// Per coverage bin: sum of squared inlier residuals and their count.
    residual_sq: Vec<f32>,
    residual_n: Vec<u16>,
    max_gap_bins: usize,
    flag_gap_bins: usize,
    /// Robust residual scale of the fit (mm).
    pub sigma: f64,
    pub rejected: usize,
    /// Per-knot penalty scale of the last fit (kept to reuse its allocation).
    penalty_scale: Vec<f64>,
}

/// Evaluated curve at one φ: position, unit tangent (direction of growing φ) and unit normal
/// pointing away from the pole (from the inner surface into the rubber), all in section
/// coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionFrame {
    pub point: SectionPoint,
    pub tangent: Vector2<f64>,
    pub normal: Vector2<f64>,
}

impl SectionCurve {
    /// Fits the samples; `false` (and an unusable curve) when there are too few.
    pub fn fit(
        &mut self,
        pole: SectionPole,
        samples: &SectionSamples,
        params: &SectionFitParams,
        offset: f64,
        ws: &mut PsplineWorkspace,
    ) -> bool {
        self.pole = None;
        if samples.len() < params.min_points {
            return false;
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut r_sum = 0.0;
        for (&p, &r) in samples.phi.iter().zip(&samples.r) {
            lo = lo.min(p);
            hi = hi.max(p);
            r_sum += r;
        }
        let r_mean = r_sum / samples.len() as f64;
        let span_mm = (hi - lo) * r_mean;
        if span_mm < 2.0 * params.knot_spacing_mm {
            return false;
        }
        let step = params.knot_spacing_mm / r_mean;
        // λ = ρ L⁴ / h³ makes a penalised spline smooth over a length L (see pspline.rs),
        // with ρ points per mm and h the knot spacing in mm. In φ the knots are `step`
        // apart, i.e. h = step·|dp/dφ| mm, which varies along the section (a flat crown
        // seen from the pole stretches towards its edges): a first plain fit gives
        // |dp/dφ|, and the penalty is scaled per knot so that L holds everywhere.
        let density = samples.len() as f64 / span_mm;
        let lambda = density * params.smoothing_mm.powi(4) / params.knot_spacing_mm.powi(3);
        let mut pparams = PsplineParams {
            step,
            lambda,
            robust_rounds: 0,
            min_sigma: params.min_sigma_mm,
        };
        if pspline::fit(
            &samples.phi,
            &samples.r,
            (lo, hi),
            &pparams,
            None,
            ws,
            &mut self.radius,
        )
        .is_none()
        {
            return false;
        }
        let n_diff = self.radius.coefficients.len() - 2;
        let mut scale = std::mem::take(&mut self.penalty_scale);
        scale.clear();
        scale.extend((0..n_diff).map(|k| {
            // Difference k is centred on knot k (coefficients k, k+1, k+2 → knot k).
            let j = self
                .radius
                .eval(self.radius.start + k as f64 * self.radius.step);
            let speed = (j.value * j.value + j.d1 * j.d1)
                .sqrt()
                .max(f64::MIN_POSITIVE);
            (r_mean / speed).powi(3)
        }));
        pparams.robust_rounds = params.robust_rounds;
        let fitted = pspline::fit(
            &samples.phi,
            &samples.r,
            (lo, hi),
            &pparams,
            Some(&scale),
            ws,
            &mut self.radius,
        );
        self.penalty_scale = scale;
        let Some(result) = fitted else {
            return false;
        };
        self.sigma = result.sigma;
        self.rejected = result.rejected;
        self.offset = offset;
        self.pole = Some(pole);
        // Coverage and residuals per bin, inliers only.
        self.coverage_step = params.coverage_bin_mm / r_mean;
        let bins = (((hi - lo) / self.coverage_step).ceil() as usize).max(1);
        self.coverage.clear();
        self.coverage.resize(bins, 0);
        self.residual_sq.clear();
        self.residual_sq.resize(bins, 0.0);
        self.residual_n.clear();
        self.residual_n.resize(bins, 0);
        for (k, &p) in samples.phi.iter().enumerate() {
            if ws.weights[k] == 0.0 {
                continue;
            }
            let b = (((p - lo) / self.coverage_step) as usize).min(bins - 1);
            self.coverage[b] = 1;
            let e = ws.residual(k);
            self.residual_sq[b] += (e * e) as f32;
            self.residual_n[b] = self.residual_n[b].saturating_add(1);
        }
        self.max_gap_bins = (params.max_gap_mm / params.coverage_bin_mm).floor() as usize;
        self.flag_gap_bins = (params.gap_flag_mm / params.coverage_bin_mm).floor() as usize;
        self.build_arc_table();
        true
    }

    /// Marks the bins between `phi_a` and `phi_b` as covered (a mesh section is a polyline:
    /// the segments between intersection points are data too).
    pub fn cover_span(&mut self, phi_a: f64, phi_b: f64) {
        let Some((lo, _)) = self.domain() else {
            return;
        };
        let (a, b) = if phi_a <= phi_b {
            (phi_a, phi_b)
        } else {
            (phi_b, phi_a)
        };
        let n = self.coverage.len();
        let first = (((a - lo) / self.coverage_step).max(0.0) as usize).min(n - 1);
        let last = (((b - lo) / self.coverage_step).max(0.0) as usize).min(n - 1);
        for c in &mut self.coverage[first..=last] {
            *c = 1;
        }
    }

    pub fn is_valid(&self) -> bool {
        self.pole.is_some()
    }

    /// φ domain of the data.
    pub fn domain(&self) -> Option<(f64, f64)> {
        self.pole?;
        Some((self.radius.start, self.radius.end()))
    }

    fn pole_unchecked(&self) -> SectionPole {
        self.pole.expect("evaluated a section that was not fitted")
    }

    /// Position, tangent and outward normal at `phi`.
    pub fn frame_at(&self, phi: f64) -> SectionFrame {
        let pole = self.pole_unchecked();
        let j = self.radius.eval(phi);
        let (s, c) = phi.sin_cos();
        let e_phi = Vector2::new(c, s);
        let e_perp = Vector2::new(-s, c);
        let d = e_phi * j.d1 + e_perp * j.value;
        let tangent = d.normalize();
        // Outward (away from the pole): tangent turned clockwise.
        let normal = Vector2::new(tangent.y, -tangent.x);
        SectionFrame {
            point: SectionPoint {
                rho: pole.rho + j.value * c,
                z: pole.z + j.value * s,
            },
            tangent,
            normal,
        }
    }

    /// d(arc)/dφ on the measuring surface: |p'| + C·ψ', ψ the tangent angle.
    fn arc_rate(&self, phi: f64) -> f64 {
        let j = self.radius.eval(phi);
        let speed2 = j.value * j.value + j.d1 * j.d1;
        let speed = speed2.sqrt();
        if self.offset == 0.0 {
            return speed;
        }
        let turn = 1.0 + (j.d1 * j.d1 - j.value * j.d2) / speed2;
        speed + self.offset * turn
    }

    fn build_arc_table(&mut self) {
        let n = self.radius.n_segments();
        self.knot_arc.clear();
        self.knot_arc.reserve(n + 1);
        self.knot_arc.push(0.0);
        let h = self.radius.step;
        let mut acc = 0.0;
        for k in 0..n {
            let a = self.radius.start + k as f64 * h;
            acc += h
                * (0..4)
                    .map(|g| GAUSS_W[g] * self.arc_rate(a + GAUSS_X[g] * h))
                    .sum::<f64>();
            self.knot_arc.push(acc);
        }
    }

    /// Arc length from the domain start to `phi` (mm, on the measuring surface).
    pub fn arc_at(&self, phi: f64) -> f64 {
        let h = self.radius.step;
        let n = self.radius.n_segments();
        let t = ((phi - self.radius.start) / h).clamp(0.0, n as f64);
        let k = (t.floor() as usize).min(n - 1);
        let a = self.radius.start + k as f64 * h;
        let len = (t - k as f64) * h;
        self.knot_arc[k]
            + len
                * (0..4)
                    .map(|g| GAUSS_W[g] * self.arc_rate(a + GAUSS_X[g] * len))
                    .sum::<f64>()
    }

    /// Total arc length of the domain.
    pub fn total_arc(&self) -> f64 {
        *self.knot_arc.last().unwrap_or(&0.0)
    }

    /// φ at arc length `s` from the domain start; `None` outside the domain.
    pub fn phi_at_arc(&self, s: f64) -> Option<f64> {
        let total = self.total_arc();
        if !(0.0..=total).contains(&s) {
            return None;
        }
        let k = self
            .knot_arc
            .partition_point(|&a| a <= s)
            .clamp(1, self.knot_arc.len() - 1)
            - 1;
        let h = self.radius.step;
        let (s0, s1) = (self.knot_arc[k], self.knot_arc[k + 1]);
        let a = self.radius.start + k as f64 * h;
        let mut phi = a + h * if s1 > s0 { (s - s0) / (s1 - s0) } else { 0.0 };
        for _ in 0..NEWTON_STEPS {
            let err = self.arc_at(phi) - s;
            if err.abs() < 1e-10 {
                break;
            }
            phi = (phi - err / self.arc_rate(phi)).clamp(a, a + h);
        }
        Some(phi)
    }

    /// φ where the curve crosses `z` nearest to the pole's φ = 0 direction (the crown).
    pub fn phi_at_z(&self, z: f64) -> Option<f64> {
        let (lo, hi) = self.domain()?;
        let pole = self.pole_unchecked();
        let g = |phi: f64| pole.z + self.radius.eval(phi).value * phi.sin() - z;
        let start = 0.0f64.clamp(lo, hi);
        if g(start) == 0.0 {
            return Some(start);
        }
        let step = self.radius.step;
        // Walk outwards from the crown in both directions; the first sign change wins.
        for k in 1usize.. {
            let mut searched = false;
            for dir in [1.0, -1.0] {
                let a = start + dir * (k - 1) as f64 * step;
                if !(lo..=hi).contains(&a) || (k > 1 && (a == lo || a == hi)) {
                    continue;
                }
                searched = true;
                let b = (start + dir * k as f64 * step).clamp(lo, hi);
                if g(a).signum() != g(b).signum() {
                    let (mut x0, mut x1) = (a, b);
                    let s0 = g(x0).signum();
                    for _ in 0..80 {
                        let mid = 0.5 * (x0 + x1);
                        if g(mid).signum() == s0 {
                            x0 = mid;
                        } else {
                            x1 = mid;
                        }
                    }
                    return Some(0.5 * (x0 + x1));
                }
            }
            if !searched {
                break;
            }
        }
        None
    }

    /// Foot point of `p` on the curve: the φ of the nearest curve point, found from the
    /// polar angle of `p` about the pole.
    pub fn foot_phi(&self, p: SectionPoint) -> Option<f64> {
        let (lo, hi) = self.domain()?;
        let pole = self.pole_unchecked();
        let mut phi = (p.z - pole.z).atan2(p.rho - pole.rho).clamp(lo, hi);
        for _ in 0..NEWTON_STEPS {
            let f = self.frame_at(phi);
            let d = Vector2::new(p.rho - f.point.rho, p.z - f.point.z);
            let speed = self.arc_rate_plain(phi);
            let step = d.dot(&f.tangent) / speed;
            phi = (phi + step).clamp(lo, hi);
            if step.abs() < 1e-13 {
                break;
            }
        }
        Some(phi)
    }

    fn arc_rate_plain(&self, phi: f64) -> f64 {
        let j = self.radius.eval(phi);
        (j.value * j.value + j.d1 * j.d1).sqrt()
    }

    /// Whether data supports the curve at `phi`.
    pub fn coverage_at(&self, phi: f64) -> Coverage {
        let Some((lo, hi)) = self.domain() else {
            return Coverage::Uncovered;
        };
        if phi < lo || phi > hi {
            return Coverage::Uncovered;
        }
        let n = self.coverage.len();
        let b = (((phi - lo) / self.coverage_step) as usize).min(n - 1);
        if self.coverage[b] == 1 {
            return Coverage::Covered;
        }
        let mut left = b;
        while left > 0 && self.coverage[left - 1] == 0 {
            left -= 1;
        }
        let mut right = b;
        while right + 1 < n && self.coverage[right + 1] == 0 {
            right += 1;
        }
        let run = right - left + 1;
        let open_end = left == 0 || right == n - 1;
        if open_end || run > self.max_gap_bins {
            Coverage::Uncovered
        } else if run > self.flag_gap_bins {
            Coverage::Bridged
        } else {
            Coverage::Covered
        }
    }

    /// RMS of the inlier residuals near `phi` (±2 coverage bins), NaN where there are none.
    pub fn local_rms(&self, phi: f64) -> f64 {
        let Some((lo, _)) = self.domain() else {
            return f64::NAN;
        };
        let n = self.coverage.len();
        let b = (((phi - lo) / self.coverage_step).max(0.0) as usize).min(n - 1);
        let (mut sum, mut count) = (0.0f64, 0u32);
        for k in b.saturating_sub(2)..(b + 3).min(n) {
            sum += self.residual_sq[k] as f64;
            count += self.residual_n[k] as u32;
        }
        if count == 0 {
            f64::NAN
        } else {
            (sum / count as f64).sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> SectionFitParams {
        SectionFitParams {
            knot_spacing_mm: 1.0,
            smoothing_mm: 2.0,
            robust_rounds: 2,
            min_sigma_mm: 0.01,
            coverage_bin_mm: 0.5,
            gap_flag_mm: 1.5,
            max_gap_mm: 4.0,
            min_points: 8,
        }
    }

    /// A circle of radius 140 about (400, 0) sampled every 0.5 mm over ±0.8π, with the pole
    /// off its centre.
    fn circle_samples(pole: &SectionPole) -> SectionSamples {
        let mut s = SectionSamples::default();
        let n = (0.8 * std::f64::consts::TAU * 140.0 / 0.5) as usize;
        for k in 0..=n {
            let a = -0.8 * std::f64::consts::PI + k as f64 * 0.5 / 140.0;
            s.push(
                pole,
                SectionPoint {
                    rho: 400.0 + 140.0 * a.cos(),
                    z: 140.0 * a.sin(),
                },
            );
        }
        s
    }

    #[test]
    fn circle_arc_lengths_and_normals() {
        let pole = SectionPole { rho: 380.0, z: 5.0 };
        let samples = circle_samples(&pole);
        let mut curve = SectionCurve::default();
        let mut ws = PsplineWorkspace::default();
        assert!(curve.fit(pole, &samples, &params(), 0.0, &mut ws));
        let phi0 = curve.phi_at_z(0.0).unwrap();
        let f0 = curve.frame_at(phi0);
        assert!((f0.point.rho - 540.0).abs() < 1e-4, "{f0:?}");
        assert!((f0.normal - Vector2::new(1.0, 0.0)).norm() < 1e-4);
        // 100 mm along the circle from the crown towards +z.
        let s0 = curve.arc_at(phi0);
        let phi = curve.phi_at_arc(s0 + 100.0).unwrap();
        let f = curve.frame_at(phi);
        let a: f64 = 100.0 / 140.0;
        assert!(
            (f.point.rho - (400.0 + 140.0 * a.cos())).abs() < 1e-4,
            "{f:?}"
        );
        assert!((f.point.z - 140.0 * a.sin()).abs() < 1e-4);
        assert!((f.normal - Vector2::new(a.cos(), a.sin())).norm() < 1e-5);
        assert_eq!(curve.coverage_at(phi), Coverage::Covered);
    }

    #[test]
    fn neutral_offset_lengthens_by_the_offset_circle() {
        let pole = SectionPole { rho: 380.0, z: 0.0 };
        let samples = circle_samples(&pole);
        let mut curve = SectionCurve::default();
        let mut ws = PsplineWorkspace::default();
        assert!(curve.fit(pole, &samples, &params(), 5.0, &mut ws));
        let phi0 = curve.phi_at_z(0.0).unwrap();
        // 100 mm on the offset circle (radius 145) is 100·140/145 mm on the curve.
        let phi = curve.phi_at_arc(curve.arc_at(phi0) + 100.0).unwrap();
        let f = curve.frame_at(phi);
        let a: f64 = 100.0 / 145.0;
        assert!((f.point.z - 140.0 * a.sin()).abs() < 1e-4, "{f:?}");
    }

    #[test]
    fn gaps_are_bridged_or_left_open() {
        let pole = SectionPole { rho: 380.0, z: 0.0 };
        let full = circle_samples(&pole);
        let mut s = SectionSamples::default();
        // Remove a 3 mm and a 10 mm gap.
        for (&p, &r) in full.phi.iter().zip(&full.r) {
            let z = 380.0 + r * p.cos();
            let arc = (r * p.sin()).atan2(z - 400.0) * 140.0;
            if (20.0..23.0).contains(&arc) || (50.0..60.0).contains(&arc) {
                continue;
            }
            s.phi.push(p);
            s.r.push(r);
        }
        let mut curve = SectionCurve::default();
        let mut ws = PsplineWorkspace::default();
        assert!(curve.fit(pole, &s, &params(), 0.0, &mut ws));
        let phi_of_arc = |arc: f64| {
            let a: f64 = arc / 140.0;
            curve
                .foot_phi(SectionPoint {
                    rho: 400.0 + 140.0 * a.cos(),
                    z: 140.0 * a.sin(),
                })
                .unwrap()
        };
        assert_eq!(curve.coverage_at(phi_of_arc(21.5)), Coverage::Bridged);
        assert_eq!(curve.coverage_at(phi_of_arc(55.0)), Coverage::Uncovered);
        assert_eq!(curve.coverage_at(phi_of_arc(40.0)), Coverage::Covered);
    }
}
