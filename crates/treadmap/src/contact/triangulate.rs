//! Estimates that come as point clouds (no faces) are made a surface by a Delaunay
//! triangulation of their projection onto the obstacle plane: seen from the obstacle a contact
//! patch is a height field, so the triangulated projection is the surface the obstacle meets.
//! Triangles that bridge holes in the data (and the hull's long slivers) are dropped.

use super::error::ContactError;
use super::frame::PlaneFrame;
use crate::geometry::Point;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

/// A triangle with an edge (in the plane) this many times the typical point spacing bridges a
/// hole rather than joining neighbours.
pub const MAX_EDGE_FACTOR: f64 = 4.0;

struct Projected {
    position: Point2<f64>,
    index: u32,
}

impl HasPosition for Projected {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.position
    }
}

/// Faces over `positions`, triangulated in the plane of `frame`.
pub fn triangulate_in_plane(
    positions: &[Point],
    frame: &PlaneFrame,
) -> Result<Vec<[u32; 3]>, ContactError> {
    let too_few = ContactError::CannotTriangulate {
        points: positions.len(),
    };
    let projected: Vec<Projected> = positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let [x, y] = frame.plane_coordinates(p);
            Projected {
                position: Point2::new(x, y),
                index: i as u32,
            }
        })
        .collect();
    let triangulation: DelaunayTriangulation<Projected> =
        DelaunayTriangulation::bulk_load(projected).map_err(|_| too_few.clone())?;
    let mut faces = Vec::with_capacity(triangulation.num_inner_faces());
    let mut longest = Vec::with_capacity(triangulation.num_inner_faces());
    for face in triangulation.inner_faces() {
        let [a, b, c] = face.vertices().map(|v| (v.data().position, v.data().index));
        let edge =
            |p: Point2<f64>, q: Point2<f64>| ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt();
        longest.push([edge(a.0, b.0), edge(b.0, c.0), edge(c.0, a.0)]);
        faces.push([a.1, b.1, c.1]);
    }
    if faces.is_empty() {
        return Err(too_few);
    }
    let mut edges: Vec<f64> = longest.iter().flatten().copied().collect();
    let mid = edges.len() / 2;
    let typical = *edges.select_nth_unstable_by(mid, f64::total_cmp).1;
    let limit = MAX_EDGE_FACTOR * typical;
    let kept: Vec<[u32; 3]> = faces
        .into_iter()
        .zip(&longest)
        .filter(|(_, e)| e.iter().all(|&l| l <= limit))
        .map(|(f, _)| f)
        .collect();
    if kept.is_empty() {
        return Err(too_few);
    }
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::plane::Plane;
    use crate::geometry::Vector;

    #[test]
    fn grid_with_a_hole_keeps_the_hole() {
        let mut points = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let (x, y) = (i as f64, j as f64);
                let in_hole = (15.0..25.0).contains(&x) && (15.0..25.0).contains(&y);
                if !in_hole {
                    points.push(Point::new(x, y, 0.1 * x));
                }
            }
        }
        let plane = Plane {
            normal: Vector::z(),
            offset: 0.0,
        };
        let frame = PlaneFrame::with_any_axes(&plane, Point::origin());
        let faces = triangulate_in_plane(&points, &frame).unwrap();
        // Area in the plane: the 39 × 39 square less the 11 × 11 hole between the points
        // around it, except for the corners of the hole that short triangles still cut.
        let area: f64 = faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| points[i as usize]);
                0.5 * (b - a).cross(&(c - a)).z.abs()
            })
            .sum();
        let open = 39.0 * 39.0 - 11.0 * 11.0;
        assert!(area >= open - 1e-9 && area < open + 0.15 * 121.0, "{area}");
    }

    #[test]
    fn collinear_points_are_refused() {
        let points: Vec<Point> = (0..10).map(|i| Point::new(i as f64, 0.0, 0.0)).collect();
        let plane = Plane {
            normal: Vector::z(),
            offset: 0.0,
        };
        let frame = PlaneFrame::with_any_axes(&plane, Point::origin());
        assert_eq!(
            triangulate_in_plane(&points, &frame),
            Err(ContactError::CannotTriangulate { points: 10 })
        );
    }
}
