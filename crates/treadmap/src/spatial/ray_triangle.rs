//! Ray–triangle intersection (Möller–Trumbore), two-sided: a hit counts from either side, so a
//! ray from the inner surface finds the outer surface whichever way its faces are wound.

use crate::geometry::{Point, Vector};

/// Where a ray crosses a triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayTriangleHit {
    /// Distance along the ray in units of its direction's length.
    pub t: f64,
    /// Barycentric weights of corners 1 and 2 (corner 0 has `1 − u − v`).
    pub u: f64,
    pub v: f64,
}

/// Below this (relative to the edge and direction lengths) a ray counts as parallel to the
/// triangle's plane.
const PARALLEL_TOLERANCE: f64 = 1e-14;

/// The hit of `origin + t·dir`, `0 ≤ t ≤ t_max`, on triangle (`a`, `a + ab`, `a + ac`).
#[inline]
pub fn ray_triangle(
    origin: &Point,
    dir: &Vector,
    t_max: f64,
    a: &Point,
    ab: &Vector,
    ac: &Vector,
) -> Option<RayTriangleHit> {
    let pvec = dir.cross(ac);
    let det = ab.dot(&pvec);
    let scale = ab.norm_squared() * ac.norm_squared() * dir.norm_squared();
    if det * det <= PARALLEL_TOLERANCE * PARALLEL_TOLERANCE * scale {
        return None;
    }
    let inv = 1.0 / det;
    let tvec = origin - a;
    let u = tvec.dot(&pvec) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qvec = tvec.cross(ab);
    let v = dir.dot(&qvec) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = ac.dot(&qvec) * inv;
    (0.0..=t_max)
        .contains(&t)
        .then_some(RayTriangleHit { t, u, v })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_from_both_sides_and_misses_outside() {
        let a = Point::origin();
        let (ab, ac) = (Vector::x() * 2.0, Vector::y() * 2.0);
        let down = ray_triangle(
            &Point::new(0.5, 0.5, 3.0),
            &-Vector::z(),
            10.0,
            &a,
            &ab,
            &ac,
        );
        let hit = down.unwrap();
        assert!((hit.t - 3.0).abs() < 1e-12 && (hit.u - 0.25).abs() < 1e-12);
        let up = ray_triangle(
            &Point::new(0.5, 0.5, -1.0),
            &Vector::z(),
            10.0,
            &a,
            &ab,
            &ac,
        );
        assert!((up.unwrap().t - 1.0).abs() < 1e-12);
        assert!(
            ray_triangle(
                &Point::new(1.5, 1.5, 3.0),
                &-Vector::z(),
                10.0,
                &a,
                &ab,
                &ac
            )
            .is_none()
        );
        assert!(
            ray_triangle(&Point::new(0.5, 0.5, 3.0), &Vector::z(), 10.0, &a, &ab, &ac).is_none()
        );
        assert!(
            ray_triangle(&Point::new(0.5, 0.5, 3.0), &-Vector::z(), 2.0, &a, &ab, &ac).is_none()
        );
        assert!(
            ray_triangle(&Point::new(0.5, 0.5, 0.0), &Vector::x(), 10.0, &a, &ab, &ac).is_none()
        );
    }
}
