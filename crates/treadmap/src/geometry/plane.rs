//! A plane in millimetres, shared by apply (a flat obstacle the tread cannot pass) and contact
//! (the plane the footprint is measured on).

use super::{Point, Vector};

/// A plane `normal · p + offset = 0` with a unit normal, in the estimate's frame (mm). Once
/// oriented, the tyre is on the side the normal points to, so `signed_distance` is the
/// clearance between surface and obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: Vector,
    pub offset: f64,
}

impl Plane {
    /// The plane `a·x + b·y + c·z + d = 0`, normalised; `None` when (a, b, c) is zero or a
    /// coefficient is not finite.
    pub fn from_coefficients([a, b, c, d]: [f64; 4]) -> Option<Plane> {
        let normal = Vector::new(a, b, c);
        let length = normal.norm();
        if ![a, b, c, d].iter().all(|v| v.is_finite()) || length < f64::MIN_POSITIVE.sqrt() {
            return None;
        }
        Some(Plane {
            normal: normal / length,
            offset: d / length,
        })
    }

    /// [A, B, C, D] with a unit normal.
    pub fn coefficients(&self) -> [f64; 4] {
        [self.normal.x, self.normal.y, self.normal.z, self.offset]
    }

    pub fn signed_distance(&self, p: &Point) -> f64 {
        self.normal.dot(&p.coords) + self.offset
    }

    pub fn flipped(&self) -> Plane {
        Plane {
            normal: -self.normal,
            offset: -self.offset,
        }
    }

    /// The same plane with its normal on the side of `towards`.
    pub(crate) fn facing(self, towards: &Vector) -> Plane {
        if self.normal.dot(towards) < 0.0 {
            self.flipped()
        } else {
            self
        }
    }

    /// The foot of the perpendicular from `p`.
    pub fn project(&self, p: &Point) -> Point {
        p - self.normal * self.signed_distance(p)
    }
}
