//! Least-squares circle through points in a plane: an algebraic (Kåsa) start refined by
//! Gauss–Newton on the geometric distances. Three unknowns, so a hand-written 3×3 solve is
//! simpler than pulling in a general optimiser.

use nalgebra::{Matrix3, Point2, Vector3};

/// Gauss–Newton steps; the geometric fit converges in a handful from the algebraic start.
const GEOMETRIC_ITERATIONS: usize = 20;
/// Stop when the centre and radius move less than this (mm).
const STEP_TOLERANCE_MM: f64 = 1e-10;

/// A circle in a plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CircleFit {
    pub centre: Point2<f64>,
    pub radius: f64,
    /// Root-mean-square of the radial residuals of the fitted points (mm).
    pub rms: f64,
}

/// Fits a circle to `points` (at least 3, not all on a line), each with a weight (0 ignores a
/// point). `None` when the points do not determine a circle.
pub fn fit_circle_2d(points: &[Point2<f64>], weights: &[f64]) -> Option<CircleFit> {
    let total: f64 = weights.iter().sum();
    if points.len() < 3 || total <= 0.0 {
        return None;
    }
    // Kåsa: minimise Σ w (x² + y² + D x + E y + F)², linear in (D, E, F). Points are
    // centred first so that the normal equations stay well conditioned far from the origin.
    let mean = points
        .iter()
        .zip(weights)
        .fold(nalgebra::Vector2::zeros(), |acc, (p, &w)| {
            acc + p.coords * w
        })
        / total;
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (p, &w) in points.iter().zip(weights) {
        let q = p.coords - mean;
        let row = Vector3::new(q.x, q.y, 1.0);
        ata += row * row.transpose() * w;
        atb += row * (-(q.x * q.x + q.y * q.y)) * w;
    }
    let sol = ata.lu().solve(&atb)?;
    let mut cx = -0.5 * sol.x;
    let mut cy = -0.5 * sol.y;
    let r2 = cx * cx + cy * cy - sol.z;
    if !(r2.is_finite() && r2 > 0.0) {
        return None;
    }
    let mut r = r2.sqrt();
    for _ in 0..GEOMETRIC_ITERATIONS {
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vector3::zeros();
        for (p, &w) in points.iter().zip(weights) {
            let q = p.coords - mean;
            let (dx, dy) = (q.x - cx, q.y - cy);
            let d = (dx * dx + dy * dy).sqrt();
            if d == 0.0 {
                continue;
            }
            let residual = d - r;
            let j = Vector3::new(-dx / d, -dy / d, -1.0);
            jtj += j * j.transpose() * w;
            jtr += j * residual * w;
        }
        let step = jtj.lu().solve(&(-jtr))?;
        cx += step.x;
        cy += step.y;
        r += step.z;
        if step.norm() < STEP_TOLERANCE_MM {
            break;
        }
    }
    if !(r.is_finite() && r > 0.0) {
        return None;
    }
    let mut sum = 0.0;
    for (p, &w) in points.iter().zip(weights) {
        let q = p.coords - mean;
        let d = ((q.x - cx).powi(2) + (q.y - cy).powi(2)).sqrt() - r;
        sum += w * d * d;
    }
    Some(CircleFit {
        centre: Point2::new(cx + mean.x, cy + mean.y),
        radius: r,
        rms: (sum / total).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn recovers_a_noisy_circle_far_from_the_origin() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let centre = Point2::new(1500.0, -2300.0);
        let points: Vec<_> = (0..40)
            .map(|i| {
                let t = i as f64 * 0.15;
                let r = 350.0 + rng.random_range(-0.05..0.05);
                centre + nalgebra::Vector2::new(t.cos(), t.sin()) * r
            })
            .collect();
        let fit = fit_circle_2d(&points, &vec![1.0; points.len()]).unwrap();
        assert!((fit.centre - centre).norm() < 0.05, "{fit:?}");
        assert!((fit.radius - 350.0).abs() < 0.05);
        assert!(fit.rms < 0.05);
    }

    #[test]
    fn collinear_points_have_no_circle() {
        let points: Vec<_> = (0..5)
            .map(|i| Point2::new(i as f64, 2.0 * i as f64))
            .collect();
        let fit = fit_circle_2d(&points, &[1.0; 5]);
        assert!(fit.is_none_or(|f| f.radius > 1e6), "{fit:?}");
    }
}
