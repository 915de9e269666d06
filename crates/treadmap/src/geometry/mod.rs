//! Geometry types shared by every stage. Millimetres, in whatever frame the data came in; the
//! frame of a value is named where it matters (`wheel_from_camera`, …).
//!
//! Storage is `f64`. At a 400 mm radius an `f32` step is 3e-5 mm, which would be enough for
//! a single scan, but scanner frames put tyres far from the origin, transforms are chained
//! (scanner → wheel → camera) and several checks compare results to 1e-6 mm. The memory price
//! is small against the data we see: 5 M points with normals take 240 MB in `f64` (120 MB in
//! `f32`) on a 24 GB workstation.

mod bounds;
mod cloud;
mod curve;
mod fields;
mod mesh;
mod plane;
mod pose;
mod tags;

pub use bounds::Bounds;
pub use cloud::PointCloud;
pub use curve::Curve2;
pub use fields::{ScalarField, ScalarType};
pub use mesh::TriangleMesh;
pub use plane::Plane;
pub use pose::{pose_from_rows, pose_to_rows};
pub use tags::{Tag, TagSet, TagSetError};

/// A position in millimetres.
pub type Point = nalgebra::Point3<f64>;
/// A direction or displacement in millimetres.
pub type Vector = nalgebra::Vector3<f64>;

/// Whether every coordinate of `p` is finite (an organized scan marks its unmatched pixels
/// with NaN or infinity).
#[inline]
pub fn is_finite_point(p: &Point) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

/// Bilinear interpolation of four corner values (00, 10, 01, 11) at (s, t).
#[inline]
pub fn bilinear<T>(c: [T; 4], s: f64, t: f64) -> T
where
    T: std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T> + Copy,
{
    c[0] * ((1.0 - s) * (1.0 - t))
        + c[1] * (s * (1.0 - t))
        + c[2] * ((1.0 - s) * t)
        + c[3] * (s * t)
}

/// A right-handed basis (x, y) of the plane with unit normal `n` (x × y = n), for work where
/// the axes' direction in the plane does not matter.
pub fn plane_basis(n: &Vector) -> (Vector, Vector) {
    let helper = if n.x.abs() < 0.9 {
        Vector::x()
    } else {
        Vector::y()
    };
    let x = (helper - n * n.dot(&helper)).normalize();
    (x, n.cross(&x))
}
