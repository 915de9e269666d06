//! Coordinates in the obstacle plane: x along the tyre's rolling direction (increasing `u`),
//! y across it (increasing `v`), origin under the contact; mm.

use super::plane::Plane;
use crate::geometry::{Point, TriangleMesh, Vector, plane_basis};
use serde::Serialize;

/// Where the in-plane axes came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AxesSource {
    /// x along the gradient of the `u` field (rolling direction), y along `v`.
    Chart,
    /// No usable `u`/`v` fields: x along the longest spread of the surface near the plane.
    Principal,
}

/// An orthonormal frame on the obstacle plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFrame {
    /// A point on the plane (mm, estimate frame).
    pub origin: Point,
    pub x_axis: Vector,
    pub y_axis: Vector,
    /// The plane's unit normal, towards the tyre.
    pub normal: Vector,
    pub axes: AxesSource,
}

impl PlaneFrame {
    /// Any in-plane axes (right-handed with the normal), for work where their direction does
    /// not matter.
    pub fn with_any_axes(plane: &Plane, origin: Point) -> PlaneFrame {
        let n = plane.normal;
        let (x_axis, y_axis) = plane_basis(&n);
        PlaneFrame {
            origin: plane.project(&origin),
            x_axis,
            y_axis,
            normal: n,
            axes: AxesSource::Principal,
        }
    }

    /// (x, y) of the foot of `p` on the plane.
    pub fn plane_coordinates(&self, p: &Point) -> [f64; 2] {
        let d = p - self.origin;
        [d.dot(&self.x_axis), d.dot(&self.y_axis)]
    }

    /// The point of the plane at (x, y).
    pub fn point_at(&self, [x, y]: [f64; 2]) -> Point {
        self.origin + self.x_axis * x + self.y_axis * y
    }

    /// Axes that follow the tyre: x along increasing `u`, y along increasing `v` (made
    /// orthogonal to x), from the area-weighted mean gradient of those fields over the triangles
    /// within `near_mm` of the plane. Triangles that straddle the chart seam (where `u` wraps
    /// round) are left out. Without the fields, x follows the longest spread of those
    /// triangles' vertices. The origin is the foot of their centroid.
    pub fn following_tyre(
        plane: &Plane,
        mesh: &TriangleMesh,
        clearance: &[f64],
        near_mm: f64,
    ) -> PlaneFrame {
        let positions = mesh.positions();
        let near: Vec<usize> = (0..mesh.faces.len())
            .filter(|&f| {
                mesh.faces[f]
                    .iter()
                    .any(|&i| clearance[i as usize] <= near_mm)
            })
            .collect();
        // Each vertex once, so the boundary's fewer faces do not weigh it less.
        let mut is_near = vec![false; positions.len()];
        for &f in &near {
            for i in mesh.faces[f] {
                is_near[i as usize] = true;
            }
        }
        let near_vertices: Vec<usize> = (0..positions.len()).filter(|&i| is_near[i]).collect();
        let sum = near_vertices
            .iter()
            .fold(Vector::zeros(), |s, &i| s + positions[i].coords);
        let centroid = if near_vertices.is_empty() {
            positions.first().copied().unwrap_or_else(Point::origin)
        } else {
            Point::from(sum / near_vertices.len() as f64)
        };
        let base = PlaneFrame::with_any_axes(plane, centroid);
        let gradient = |name: &str| -> Option<Vector> {
            let field = mesh.vertices.field(name)?;
            let (lo, hi) = field.finite_range()?;
            let seam_span = 0.5 * (hi - lo);
            let mut sum = Vector::zeros();
            for &f in &near {
                let ids = mesh.faces[f].map(|i| i as usize);
                let values = ids.map(|i| field.values[i]);
                let span = values.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
                    - values.iter().fold(f64::INFINITY, |a, &b| a.min(b));
                if !span.is_finite() || span > seam_span {
                    continue;
                }
                let [p0, p1, p2] = ids.map(|i| base.plane_coordinates(&positions[i]));
                let (e1, e2) = (
                    [p1[0] - p0[0], p1[1] - p0[1]],
                    [p2[0] - p0[0], p2[1] - p0[1]],
                );
                let (d1, d2) = (values[1] - values[0], values[2] - values[0]);
                // Gradient times twice the (signed) area: no division, so slivers weigh little.
                let twice_area = e1[0] * e2[1] - e2[0] * e1[1];
                let gx = d1 * e2[1] - d2 * e1[1];
                let gy = d2 * e1[0] - d1 * e2[0];
                let sign = twice_area.signum();
                sum += (base.x_axis * gx + base.y_axis * gy) * sign;
            }
            (sum.norm() > 0.0).then_some(sum)
        };
        let n = plane.normal;
        if let Some(gu) = gradient("u") {
            let x_axis = gu.normalize();
            let y_axis = match gradient("v") {
                Some(gv) if (gv - x_axis * x_axis.dot(&gv)).norm() > 1e-6 * gv.norm() => {
                    (gv - x_axis * x_axis.dot(&gv)).normalize()
                }
                _ => n.cross(&x_axis),
            };
            return PlaneFrame {
                x_axis,
                y_axis,
                axes: AxesSource::Chart,
                ..base
            };
        }
        // Principal axes of the near vertices in the plane.
        let mut sxx = 0.0;
        let mut sxy = 0.0;
        let mut syy = 0.0;
        for &i in &near_vertices {
            let [x, y] = base.plane_coordinates(&positions[i]);
            sxx += x * x;
            sxy += x * y;
            syy += y * y;
        }
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let x_axis = base.x_axis * angle.cos() + base.y_axis * angle.sin();
        PlaneFrame {
            x_axis,
            y_axis: n.cross(&x_axis),
            ..base
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{PointCloud, ScalarField, ScalarType};

    fn sheet_with_chart(u_dir: Vector, v_dir: Vector) -> TriangleMesh {
        let mut positions = Vec::new();
        let mut u = Vec::new();
        let mut v = Vec::new();
        let n = 10;
        for i in 0..n {
            for j in 0..n {
                let p = u_dir * i as f64 + v_dir * j as f64;
                positions.push(Point::from(p));
                u.push(i as f64 + 100.0);
                v.push(j as f64 - 5.0);
            }
        }
        let mut faces = Vec::new();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let a = (i * n + j) as u32;
                faces.push([a, a + n as u32, a + 1]);
                faces.push([a + 1, a + n as u32, a + n as u32 + 1]);
            }
        }
        let mut cloud = PointCloud::from_positions(positions);
        cloud.set_field(ScalarField::new("u", ScalarType::F32, u));
        cloud.set_field(ScalarField::new("v", ScalarType::F32, v));
        TriangleMesh::new(cloud, faces)
    }

    #[test]
    fn axes_follow_u_and_v_in_either_handedness() {
        let plane = Plane {
            normal: Vector::z(),
            offset: 0.0,
        };
        for v_dir in [Vector::y(), -Vector::y()] {
            let mesh = sheet_with_chart(Vector::x(), v_dir);
            let clearance = vec![0.0; mesh.vertices.len()];
            let frame = PlaneFrame::following_tyre(&plane, &mesh, &clearance, 1.0);
            assert_eq!(frame.axes, AxesSource::Chart);
            assert!((frame.x_axis - Vector::x()).norm() < 1e-9);
            assert!((frame.y_axis - v_dir).norm() < 1e-9);
            let [x, y] = frame.plane_coordinates(&Point::new(4.5, 4.5 * v_dir.y, 0.0));
            assert!(x.abs() < 1e-9 && (y - 0.0).abs() < 1e-9, "{x} {y}");
        }
    }

    #[test]
    fn without_fields_x_is_the_long_side() {
        let mut mesh = sheet_with_chart(Vector::y() * 3.0, Vector::x());
        mesh.vertices.fields.clear();
        let plane = Plane {
            normal: Vector::z(),
            offset: 0.0,
        };
        let clearance = vec![0.0; mesh.vertices.len()];
        let frame = PlaneFrame::following_tyre(&plane, &mesh, &clearance, 1.0);
        assert_eq!(frame.axes, AxesSource::Principal);
        assert!(frame.x_axis.dot(&Vector::y()).abs() > 1.0 - 1e-9);
    }
}
