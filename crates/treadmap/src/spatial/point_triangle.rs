//! Exact closest point on a triangle, with the feature (vertex, edge or face interior) it lies
//! on: the feature decides which pseudo-normal signs the distance and whether the point is on
//! the mesh boundary.

use crate::geometry::{Point, Vector};

/// Which part of a triangle a closest point lies on. Corners and edges are numbered as the
/// face lists its vertices: edge `k` runs from corner `k` to corner `(k + 1) % 3`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TriangleFeature {
    Vertex(u8),
    Edge(u8),
    Face,
}

/// The closest point on one triangle to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrianglePoint {
    pub point: Point,
    pub feature: TriangleFeature,
}

/// Closest point on triangle (`a`, `a + ab`, `a + ac`) to `p`, by the Voronoi-region tests of
/// Ericson, *Real-Time Collision Detection* §5.1.5. The triangle is given by a corner and two
/// edge vectors because that is how the BVH stores it (one load, no subtraction).
///
/// Degenerate triangles give a point on the triangle's segment hull; callers skip them when
/// they need a normal.
#[inline]
pub fn closest_point_on_triangle(p: &Point, a: &Point, ab: &Vector, ac: &Vector) -> TrianglePoint {
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return TrianglePoint {
            point: *a,
            feature: TriangleFeature::Vertex(0),
        };
    }
    let ab_ab = ab.dot(ab);
    let ab_ac = ab.dot(ac);
    // bp = ap - ab
    let d3 = d1 - ab_ab;
    let d4 = d2 - ab_ac;
    if d3 >= 0.0 && d4 <= d3 {
        return TrianglePoint {
            point: a + ab,
            feature: TriangleFeature::Vertex(1),
        };
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return TrianglePoint {
            point: a + ab * v,
            feature: TriangleFeature::Edge(0),
        };
    }
    let ac_ac = ac.dot(ac);
    // cp = ap - ac
    let d5 = d1 - ab_ac;
    let d6 = d2 - ac_ac;
    if d6 >= 0.0 && d5 <= d6 {
        return TrianglePoint {
            point: a + ac,
            feature: TriangleFeature::Vertex(2),
        };
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return TrianglePoint {
            point: a + ac * w,
            feature: TriangleFeature::Edge(2),
        };
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        let b = a + ab;
        return TrianglePoint {
            point: b + (ac - ab) * w,
            feature: TriangleFeature::Edge(1),
        };
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    TrianglePoint {
        point: a + ab * v + ac * w,
        feature: TriangleFeature::Face,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The slow obvious version: the nearest of the plane projection (when inside) and the
    /// closest points of the three edge segments.
    fn brute(p: &Point, tri: [Point; 3]) -> (Point, TriangleFeature) {
        let [a, b, c] = tri;
        let n = (b - a).cross(&(c - a));
        let mut best = (f64::INFINITY, a, TriangleFeature::Vertex(0));
        let q = p - n * (n.dot(&(p - a)) / n.norm_squared());
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|(s, e)| (e - s).cross(&(q - s)).dot(&n) > 0.0);
        if inside {
            best = ((p - q).norm(), q, TriangleFeature::Face);
        }
        for (k, (s, e)) in [(a, b), (b, c), (c, a)].into_iter().enumerate() {
            let t = ((p - s).dot(&(e - s)) / (e - s).norm_squared()).clamp(0.0, 1.0);
            let x = s + (e - s) * t;
            let feature = if t == 0.0 {
                TriangleFeature::Vertex(k as u8)
            } else if t == 1.0 {
                TriangleFeature::Vertex(((k + 1) % 3) as u8)
            } else {
                TriangleFeature::Edge(k as u8)
            };
            let d = (p - x).norm();
            if d < best.0 - 1e-12 {
                best = (d, x, feature);
            }
        }
        (best.1, best.2)
    }

    fn random_point(rng: &mut ChaCha8Rng, scale: f64) -> Point {
        Point::new(
            rng.random_range(-scale..scale),
            rng.random_range(-scale..scale),
            rng.random_range(-scale..scale),
        )
    }

    #[test]
    fn matches_brute_force_on_random_triangles() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut features_seen = std::collections::HashSet::new();
        for _ in 0..20_000 {
            let tri = [
                random_point(&mut rng, 5.0),
                random_point(&mut rng, 5.0),
                random_point(&mut rng, 5.0),
            ];
            let p = random_point(&mut rng, 8.0);
            let got =
                closest_point_on_triangle(&p, &tri[0], &(tri[1] - tri[0]), &(tri[2] - tri[0]));
            let (want, feature) = brute(&p, tri);
            let err = ((p - got.point).norm() - (p - want).norm()).abs();
            assert!(err < 1e-9, "distance differs by {err}");
            assert!((got.point - want).norm() < 1e-6);
            assert_eq!(got.feature, feature, "p {p:?} tri {tri:?}");
            features_seen.insert(got.feature);
        }
        assert_eq!(features_seen.len(), 7, "every region was exercised");
    }

    #[test]
    fn face_interior_projects_along_the_normal() {
        let a = Point::origin();
        let got =
            closest_point_on_triangle(&Point::new(0.25, 0.25, 3.0), &a, &Vector::x(), &Vector::y());
        assert_eq!(got.feature, TriangleFeature::Face);
        assert!((got.point - Point::new(0.25, 0.25, 0.0)).norm() < 1e-15);
    }
}
