//! Signed distance to a simple polygon in the pattern plane (negative inside), with the
//! direction in which it grows.

use nalgebra::Vector2;

/// A closed simple polygon (any orientation) with its bounding box.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    vertices: Vec<Vector2<f64>>,
    pub min: Vector2<f64>,
    pub max: Vector2<f64>,
}

/// Distance and the unit direction of steepest increase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignedDistance {
    pub distance: f64,
    pub gradient: Vector2<f64>,
}

impl Polygon {
    /// # Panics
    /// With fewer than three vertices (a programming error: outlines are built in code).
    pub fn new(vertices: Vec<Vector2<f64>>) -> Polygon {
        assert!(vertices.len() >= 3, "a polygon needs three vertices");
        let mut min = vertices[0];
        let mut max = vertices[0];
        for v in &vertices {
            min = min.inf(v);
            max = max.sup(v);
        }
        Polygon { vertices, min, max }
    }

    /// An outline around a polyline: the polyline offset by `half_width` to both sides with
    /// mitred joins and square ends.
    pub fn around_polyline(points: &[Vector2<f64>], half_width: f64) -> Polygon {
        assert!(points.len() >= 2, "a polyline needs two points");
        let normal = |a: Vector2<f64>, b: Vector2<f64>| {
            let t = (b - a).normalize();
            Vector2::new(-t.y, t.x)
        };
        let n = points.len();
        let mut offsets = Vec::with_capacity(n);
        for i in 0..n {
            let m = if i == 0 {
                normal(points[0], points[1])
            } else if i == n - 1 {
                normal(points[n - 2], points[n - 1])
            } else {
                let a = normal(points[i - 1], points[i]);
                let b = normal(points[i], points[i + 1]);
                let m = (a + b).normalize();
                m / m.dot(&a)
            };
            offsets.push(m * half_width);
        }
        let mut vertices: Vec<Vector2<f64>> =
            points.iter().zip(&offsets).map(|(p, o)| p + o).collect();
        vertices.extend(points.iter().zip(&offsets).rev().map(|(p, o)| p - o));
        Polygon::new(vertices)
    }

    pub fn mirrored_in_y(&self) -> Polygon {
        Polygon::new(
            self.vertices
                .iter()
                .map(|v| Vector2::new(v.x, -v.y))
                .collect(),
        )
    }

    pub fn vertices(&self) -> &[Vector2<f64>] {
        &self.vertices
    }

    pub fn contains(&self, p: Vector2<f64>) -> bool {
        let mut inside = false;
        let n = self.vertices.len();
        for i in 0..n {
            let a = self.vertices[i];
            let b = self.vertices[(i + 1) % n];
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    pub fn signed_distance(&self, p: Vector2<f64>) -> SignedDistance {
        let n = self.vertices.len();
        let mut best = f64::INFINITY;
        let mut closest = p;
        let mut edge_normal = Vector2::zeros();
        for i in 0..n {
            let a = self.vertices[i];
            let b = self.vertices[(i + 1) % n];
            let ab = b - a;
            let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            let c = a + ab * t;
            let d2 = (p - c).norm_squared();
            if d2 < best {
                best = d2;
                closest = c;
                edge_normal = Vector2::new(ab.y, -ab.x).normalize();
            }
        }
        let inside = self.contains(p);
        let distance = best.sqrt();
        let away = p - closest;
        let gradient = if distance > 1e-12 {
            if inside {
                -away / distance
            } else {
                away / distance
            }
        } else {
            // On the outline: the outward edge normal, whatever the winding.
            let probe = p + edge_normal * 1e-6;
            if self.contains(probe) {
                -edge_normal
            } else {
                edge_normal
            }
        };
        SignedDistance {
            distance: if inside { -distance } else { distance },
            gradient,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn lug() -> Polygon {
        Polygon::around_polyline(
            &[
                Vector2::new(0.0, -10.0),
                Vector2::new(35.0, 60.0),
                Vector2::new(112.0, 150.0),
            ],
            15.0,
        )
    }

    /// Slow obvious version: distance to a dense sampling of the outline, sign by crossing
    /// a ray through many random directions.
    fn brute_force(poly: &Polygon, p: Vector2<f64>) -> f64 {
        let v = poly.vertices();
        let mut best = f64::INFINITY;
        for i in 0..v.len() {
            let a = v[i];
            let b = v[(i + 1) % v.len()];
            for k in 0..=2000 {
                let c = a + (b - a) * (k as f64 / 2000.0);
                best = best.min((p - c).norm());
            }
        }
        // Winding number.
        let mut winding = 0.0;
        for i in 0..v.len() {
            let a = v[i] - p;
            let b = v[(i + 1) % v.len()] - p;
            winding += (a.x * b.y - a.y * b.x).atan2(a.dot(&b));
        }
        if winding.abs() > 1.0 { -best } else { best }
    }

    #[test]
    fn matches_brute_force() {
        let poly = lug();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..300 {
            let p = Vector2::new(
                rng.random_range(-40.0..160.0),
                rng.random_range(-40.0..190.0),
            );
            let fast = poly.signed_distance(p).distance;
            let slow = brute_force(&poly, p);
            assert!((fast - slow).abs() < 0.05, "{p:?}: {fast} vs {slow}");
        }
    }

    #[test]
    fn gradient_points_uphill() {
        let poly = lug();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..300 {
            let p = Vector2::new(
                rng.random_range(-40.0..160.0),
                rng.random_range(-40.0..190.0),
            );
            let sd = poly.signed_distance(p);
            let step = 1e-4;
            let ahead = poly.signed_distance(p + sd.gradient * step).distance;
            assert!(ahead > sd.distance + 0.5 * step, "{p:?}");
        }
    }

    #[test]
    fn mitred_outline_keeps_the_width() {
        let poly = lug();
        // Points on the centreline are 15 mm inside (away from the ends).
        let sd = poly.signed_distance(Vector2::new(35.0, 60.0));
        assert!((sd.distance + 15.0).abs() < 1e-9);
        assert!(poly.mirrored_in_y().contains(Vector2::new(35.0, -60.0)));
    }
}
