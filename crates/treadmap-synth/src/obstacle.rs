//! Rigid obstacles the tyre is pressed onto: a flat plate, a small round-nosed indenter, and
//! bar cleats along or across the tread (on a base plate). Each is a signed distance
//! function (positive outside the obstacle), so contact, penetration and occlusion tests are
//! the same code for all of them.
//!
//! Obstacles are built in the wheel frame below the wheel: they touch the tyre around `−y`
//! and push it towards `+y`.

use nalgebra::{Isometry3, Unit};
use serde::{Deserialize, Serialize};
use treadmap::{Point, Vector};

/// Step for numerical gradients of the distance function (mm).
const GRADIENT_STEP: f64 = 1e-5;
/// Sphere tracing stops this close to the surface (mm).
const TRACE_TOLERANCE: f64 = 1e-7;
const TRACE_MAX_STEPS: usize = 200;

/// A plane `n·x + d = 0` with unit normal `n` pointing to the side the tyre is on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: Unit<Vector>,
    pub offset: f64,
}

impl Plane {
    pub fn through(point: Point, normal: Unit<Vector>) -> Plane {
        Plane {
            normal,
            offset: -normal.dot(&point.coords),
        }
    }

    pub fn signed_distance(&self, p: &Point) -> f64 {
        self.normal.dot(&p.coords) + self.offset
    }

    /// `[A, B, C, D]` with `A² + B² + C² = 1`, positive on the tyre's side.
    pub fn coefficients(&self) -> [f64; 4] {
        [self.normal.x, self.normal.y, self.normal.z, self.offset]
    }

    pub fn transformed(&self, new_from_old: &Isometry3<f64>) -> Plane {
        let normal = Unit::new_unchecked(new_from_old.rotation * self.normal.into_inner());
        let point = new_from_old * Point::from(-self.offset * self.normal.into_inner());
        Plane::through(point, normal)
    }
}

/// A rigid obstacle.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    /// An infinite flat plate.
    Plate { plane: Plane },
    /// A bar with rounded edges, optionally standing on a base plate.
    Bar {
        centre: Point,
        /// Unit axes: along the bar, across it, and up (towards the tyre).
        axes: [Unit<Vector>; 3],
        /// Half length, half width, half height.
        half_extents: [f64; 3],
        edge_radius: f64,
        base: Option<Plane>,
    },
    /// A cylindrical rod with a hemispherical nose.
    Indenter {
        /// The foremost point of the nose.
        tip: Point,
        /// Unit direction from the tip back along the rod (away from the tyre).
        axis: Unit<Vector>,
        radius: f64,
        length: f64,
    },
}

impl Obstacle {
    /// Signed distance from `p` to the obstacle's surface: negative inside.
    pub fn signed_distance(&self, p: &Point) -> f64 {
        match self {
            Obstacle::Plate { plane } => plane.signed_distance(p),
            Obstacle::Bar {
                centre,
                axes,
                half_extents,
                edge_radius,
                base,
            } => {
                let d = p - centre;
                let r = *edge_radius;
                let q = [
                    d.dot(&axes[0]).abs() - (half_extents[0] - r),
                    d.dot(&axes[1]).abs() - (half_extents[1] - r),
                    d.dot(&axes[2]).abs() - (half_extents[2] - r),
                ];
                let outside = Vector::new(q[0].max(0.0), q[1].max(0.0), q[2].max(0.0)).norm();
                let inside = q[0].max(q[1]).max(q[2]).min(0.0);
                let bar = outside + inside - r;
                match base {
                    Some(plane) => bar.min(plane.signed_distance(p)),
                    None => bar,
                }
            }
            Obstacle::Indenter {
                tip,
                axis,
                radius,
                length,
            } => {
                let a = tip + axis.into_inner() * *radius;
                let b = tip + axis.into_inner() * length.max(*radius);
                let ab = b - a;
                let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                (p - (a + ab * t)).norm() - radius
            }
        }
    }

    /// Unit outward normal of the distance field at `p` (central differences).
    pub fn gradient(&self, p: &Point) -> Vector {
        if let Obstacle::Plate { plane } = self {
            return plane.normal.into_inner();
        }
        let h = GRADIENT_STEP;
        let mut g = Vector::zeros();
        for axis in 0..3 {
            let mut e = Vector::zeros();
            e[axis] = h;
            g[axis] = (self.signed_distance(&(p + e)) - self.signed_distance(&(p - e))) / (2.0 * h);
        }
        let n = g.norm();
        if n > 0.0 { g / n } else { Vector::y() }
    }

    /// The obstacle moved by `offset`.
    pub fn translated(&self, offset: Vector) -> Obstacle {
        self.transformed(&Isometry3::translation(offset.x, offset.y, offset.z))
    }

    /// The obstacle expressed in another frame.
    pub fn transformed(&self, new_from_old: &Isometry3<f64>) -> Obstacle {
        let turn = |a: &Unit<Vector>| Unit::new_unchecked(new_from_old.rotation * a.into_inner());
        match self {
            Obstacle::Plate { plane } => Obstacle::Plate {
                plane: plane.transformed(new_from_old),
            },
            Obstacle::Bar {
                centre,
                axes,
                half_extents,
                edge_radius,
                base,
            } => Obstacle::Bar {
                centre: new_from_old * centre,
                axes: [turn(&axes[0]), turn(&axes[1]), turn(&axes[2])],
                half_extents: *half_extents,
                edge_radius: *edge_radius,
                base: base.map(|b| b.transformed(new_from_old)),
            },
            Obstacle::Indenter {
                tip,
                axis,
                radius,
                length,
            } => Obstacle::Indenter {
                tip: new_from_old * tip,
                axis: turn(axis),
                radius: *radius,
                length: *length,
            },
        }
    }

    /// Distance along `direction` (unit) from `origin` to the obstacle's surface, if it is
    /// met within `max_distance`; `Some(0)` when `origin` is inside.
    pub fn ray_hit(&self, origin: &Point, direction: &Vector, max_distance: f64) -> Option<f64> {
        let mut t = 0.0;
        for _ in 0..TRACE_MAX_STEPS {
            let d = self.signed_distance(&(origin + direction * t));
            if d <= TRACE_TOLERANCE {
                return Some(t);
            }
            t += d;
            if t > max_distance {
                return None;
            }
        }
        None
    }

    /// How far `point` must move back along `direction` (unit) to leave the obstacle: the
    /// smallest `δ ≥ 0` with `signed_distance(point − δ·direction) ≥ 0`, found by bisection
    /// after bracketing. 0 when the point is outside.
    pub fn depth_along(&self, point: &Point, direction: &Vector) -> f64 {
        if self.signed_distance(point) >= 0.0 {
            return 0.0;
        }
        let mut hi = (-self.signed_distance(point)).max(1e-6);
        let mut guard = 0;
        while self.signed_distance(&(point - direction * hi)) < 0.0 && guard < 60 {
            hi *= 2.0;
            guard += 1;
        }
        let mut lo = 0.0;
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.signed_distance(&(point - direction * mid)) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }

    /// A serialisable description (`truth.json`).
    pub fn describe(&self) -> ObstacleDescription {
        let p = |p: &Point| [p.x, p.y, p.z];
        let v = |v: &Unit<Vector>| [v.x, v.y, v.z];
        match self {
            Obstacle::Plate { plane } => ObstacleDescription::Plate {
                plane: plane.coefficients(),
            },
            Obstacle::Bar {
                centre,
                axes,
                half_extents,
                edge_radius,
                base,
            } => ObstacleDescription::Bar {
                centre: p(centre),
                length_axis: v(&axes[0]),
                width_axis: v(&axes[1]),
                height_axis: v(&axes[2]),
                length_mm: 2.0 * half_extents[0],
                width_mm: 2.0 * half_extents[1],
                height_mm: 2.0 * half_extents[2],
                edge_radius_mm: *edge_radius,
                top_plane: {
                    let n = axes[2];
                    let top = centre + n.into_inner() * half_extents[2];
                    Plane::through(top, n).coefficients()
                },
                base_plane: base.map(|b| b.coefficients()),
            },
            Obstacle::Indenter {
                tip,
                axis,
                radius,
                length,
            } => ObstacleDescription::Indenter {
                tip: p(tip),
                axis: v(axis),
                radius_mm: *radius,
                length_mm: *length,
            },
        }
    }
}

/// An obstacle as written to `truth.json`. Planes are `[A, B, C, D]` for
/// `A·x + B·y + C·z + D = 0` with a unit normal, the tyre on the positive side.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObstacleDescription {
    Plate {
        plane: [f64; 4],
    },
    Bar {
        /// Centre of the bar's box.
        centre: [f64; 3],
        length_axis: [f64; 3],
        width_axis: [f64; 3],
        /// Points from the bar's foot to its top (towards the tyre).
        height_axis: [f64; 3],
        length_mm: f64,
        width_mm: f64,
        height_mm: f64,
        edge_radius_mm: f64,
        /// The plane of the bar's top face.
        top_plane: [f64; 4],
        /// The plate the bar stands on.
        base_plane: Option<[f64; 4]>,
    },
    Indenter {
        /// Foremost point of the hemispherical nose.
        tip: [f64; 3],
        /// From the tip back along the rod.
        axis: [f64; 3],
        radius_mm: f64,
        length_mm: f64,
    },
}

/// Sizes of the obstacles (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObstacleOptions {
    pub indenter_radius_mm: f64,
    pub indenter_length_mm: f64,
    pub cleat_width_mm: f64,
    pub cleat_height_mm: f64,
    pub long_cleat_length_mm: f64,
    pub lat_cleat_length_mm: f64,
    pub cleat_edge_radius_mm: f64,
    /// Whether bar cleats stand on a base plate (which the tyre may reach at large
    /// deflections).
    pub cleat_base_plate: bool,
}

impl Default for ObstacleOptions {
    fn default() -> Self {
        ObstacleOptions {
            indenter_radius_mm: 40.0,
            indenter_length_mm: 150.0,
            cleat_width_mm: 40.0,
            cleat_height_mm: 50.0,
            long_cleat_length_mm: 600.0,
            lat_cleat_length_mm: 500.0,
            cleat_edge_radius_mm: 5.0,
            cleat_base_plate: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bar() -> Obstacle {
        Obstacle::Bar {
            centre: Point::new(0.0, -25.0, 0.0),
            axes: [Vector::x_axis(), Vector::z_axis(), Vector::y_axis()],
            half_extents: [300.0, 20.0, 25.0],
            edge_radius: 3.0,
            base: Some(Plane::through(
                Point::new(0.0, -50.0, 0.0),
                Vector::y_axis(),
            )),
        }
    }

    #[test]
    fn distances_of_simple_points() {
        let b = bar();
        assert!((b.signed_distance(&Point::new(0.0, 10.0, 0.0)) - 10.0).abs() < 1e-12);
        assert!((b.signed_distance(&Point::new(0.0, -1.0, 0.0)) + 1.0).abs() < 1e-12);
        // Beside the bar, above the base plate.
        assert!((b.signed_distance(&Point::new(0.0, -40.0, 30.0)) - 10.0).abs() < 1e-12);
        // Rounded edge: the corner point is r(√2 − 1) outside.
        let corner = b.signed_distance(&Point::new(0.0, 0.0, 20.0));
        assert!((corner - 3.0 * (2f64.sqrt() - 1.0)).abs() < 1e-9);
        let ind = Obstacle::Indenter {
            tip: Point::origin(),
            axis: -Vector::y_axis(),
            radius: 20.0,
            length: 100.0,
        };
        assert!((ind.signed_distance(&Point::new(0.0, 5.0, 0.0)) - 5.0).abs() < 1e-12);
        assert!((ind.signed_distance(&Point::new(25.0, -50.0, 0.0)) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn rays_and_depths() {
        let b = bar();
        let t = b
            .ray_hit(&Point::new(0.0, 30.0, 0.0), &-Vector::y(), 100.0)
            .unwrap();
        assert!((t - 30.0).abs() < 1e-6);
        assert!(
            b.ray_hit(&Point::new(0.0, 30.0, 0.0), &Vector::y(), 100.0)
                .is_none()
        );
        let depth = b.depth_along(&Point::new(0.0, -2.0, 0.0), &-Vector::y());
        assert!((depth - 2.0).abs() < 1e-9);
    }

    #[test]
    fn transform_keeps_distances() {
        let b = bar();
        let iso = Isometry3::new(Vector::new(10.0, -300.0, 5.0), Vector::new(0.3, -1.1, 0.7));
        let moved = b.transformed(&iso);
        for p in [
            Point::new(1.0, 2.0, 3.0),
            Point::new(-50.0, -20.0, 15.0),
            Point::new(0.0, -60.0, 0.0),
        ] {
            assert!((b.signed_distance(&p) - moved.signed_distance(&(iso * p))).abs() < 1e-9);
        }
        let plate = Obstacle::Plate {
            plane: Plane::through(Point::new(0.0, -400.0, 0.0), Vector::y_axis()),
        };
        let moved = plate.transformed(&iso);
        let p = Point::new(3.0, -390.0, 1.0);
        assert!((moved.signed_distance(&(iso * p)) - 10.0).abs() < 1e-9);
    }
}
