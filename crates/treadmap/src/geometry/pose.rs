//! Rigid poses as the 4×4 row-major matrices files carry (`truth.json`, map metadata, rig
//! poses, ICP results).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

/// Largest deviation from orthonormality accepted in a rotation read from a file.
const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

/// The pose as a 4×4 row-major matrix.
pub fn pose_to_rows(pose: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let m = pose.to_homogeneous();
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// The pose in a 4×4 row-major matrix; `None` when it is not a rigid motion (rotation not
/// orthonormal with determinant +1, or last row not 0 0 0 1).
pub fn pose_from_rows(rows: &[[f64; 4]; 4]) -> Option<Isometry3<f64>> {
    if rows.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let r = Matrix3::from_fn(|i, j| rows[i][j]);
    let error = (r.transpose() * r - Matrix3::identity()).abs().max();
    if error > ORTHONORMAL_TOLERANCE || r.determinant() < 0.0 {
        return None;
    }
    if rows[3] != [0.0, 0.0, 0.0, 1.0] {
        return None;
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Some(Isometry3::from_parts(
        Translation3::new(rows[0][3], rows[1][3], rows[2][3]),
        rotation,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn round_trip_and_refusals() {
        let pose = Isometry3::from_parts(
            Translation3::new(1.0, -2.0, 3.5),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 1.1)),
        );
        let rows = pose_to_rows(&pose);
        let back = pose_from_rows(&rows).unwrap();
        assert!((back.to_homogeneous() - pose.to_homogeneous()).abs().max() < 1e-12);
        let mut scaled = rows;
        scaled[0][0] *= 2.0;
        assert!(pose_from_rows(&scaled).is_none());
        let mut mirrored = rows;
        for row in mirrored.iter_mut().take(3) {
            row[2] = -row[2];
        }
        assert!(pose_from_rows(&mirrored).is_none());
    }
}
