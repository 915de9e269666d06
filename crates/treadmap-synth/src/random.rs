//! Deterministic randomness: every use draws from its own ChaCha stream derived from the run's
//! seed, a label and an index, so results do not depend on thread scheduling or on the order
//! in which other parts draw numbers. Also random rigid frames.

use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// FNV-1a of a label: stable across runs and platforms (unlike `std`'s hasher).
fn fnv1a(label: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in label.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// SplitMix64 finaliser: spreads nearby inputs over the whole range.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random stream for `label` and `index` of the run with `seed`.
pub fn stream(seed: u64, label: &str, index: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(mix(seed ^ fnv1a(label)).wrapping_add(index)))
}

/// A standard normal draw.
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// A uniformly distributed rotation and a translation uniform in a cube of half-size
/// `reach` (mm): an arbitrary rigid frame, as a scanner or camera would give.
pub fn rigid_frame(rng: &mut ChaCha8Rng, reach: f64) -> Isometry3<f64> {
    use rand::Rng;
    // Normalised Gaussian quaternion: uniform on SO(3).
    let q = nalgebra::Quaternion::new(normal(rng), normal(rng), normal(rng), normal(rng));
    let rotation = UnitQuaternion::from_quaternion(q);
    let t = Vector3::new(
        rng.random_range(-reach..reach),
        rng.random_range(-reach..reach),
        rng.random_range(-reach..reach),
    );
    Isometry3::from_parts(Translation3::from(t), rotation)
}

/// A pose as a 4×4 homogeneous matrix, row-major.
pub fn row_major(pose: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let m: Matrix4<f64> = pose.to_homogeneous();
    let mut out = [[0.0; 4]; 4];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| stream(7, "noise", 3).random()).collect();
        let b: Vec<u64> = (0..4).map(|_| stream(7, "noise", 3).random()).collect();
        assert_eq!(a, b);
        let x: u64 = stream(7, "noise", 4).random();
        let y: u64 = stream(7, "holes", 3).random();
        let z: u64 = stream(8, "noise", 3).random();
        assert!(x != a[0] && y != a[0] && z != a[0]);
    }

    #[test]
    fn frames_are_rigid_and_row_major() {
        let mut rng = stream(1, "frame", 0);
        let f = rigid_frame(&mut rng, 500.0);
        let m = row_major(&f);
        assert_eq!(m[3], [0.0, 0.0, 0.0, 1.0]);
        assert!((m[0][3] - f.translation.vector.x).abs() < 1e-12);
        let r = f.rotation.to_rotation_matrix();
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
    }
}
