//! Axis-aligned boxes for the BVH: built in `f64`, stored in `f32` rounded outwards so that a
//! stored box always contains the exact one (pruning stays conservative, results stay exact).

use crate::geometry::Point;

/// An `f64` box used while building.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
    };

    pub fn grow_point(&mut self, p: &Point) {
        for axis in 0..3 {
            self.min[axis] = self.min[axis].min(p[axis]);
            self.max[axis] = self.max[axis].max(p[axis]);
        }
    }

    pub fn grow(&mut self, other: &Aabb) {
        for axis in 0..3 {
            self.min[axis] = self.min[axis].min(other.min[axis]);
            self.max[axis] = self.max[axis].max(other.max[axis]);
        }
    }

    pub fn union(mut self, other: &Aabb) -> Aabb {
        self.grow(other);
        self
    }

    /// Half the surface area (the SAH only compares areas).
    pub fn half_area(&self) -> f64 {
        let d = [
            (self.max[0] - self.min[0]).max(0.0),
            (self.max[1] - self.min[1]).max(0.0),
            (self.max[2] - self.min[2]).max(0.0),
        ];
        d[0] * d[1] + d[1] * d[2] + d[2] * d[0]
    }
}

/// A box stored in single precision, rounded outwards.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StoredAabb {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl StoredAabb {
    pub fn from_exact(b: &Aabb) -> StoredAabb {
        StoredAabb {
            min: b.min.map(round_down),
            max: b.max.map(round_up),
        }
    }

    /// Squared distance from `p` to the box (0 inside).
    #[inline(always)]
    pub fn distance_squared(&self, p: &[f64; 3]) -> f64 {
        let mut d2 = 0.0;
        for ((&lo, &hi), &v) in self.min.iter().zip(&self.max).zip(p) {
            // Outside on at most one side; both terms are ≤ 0 inside.
            let d = (lo as f64 - v).max(v - hi as f64).max(0.0);
            d2 += d * d;
        }
        d2
    }

    /// Entry distance of the ray `origin + t·dir` into the box within `[0, t_max]`, by the slab
    /// test; `inv_dir` is `1 / dir` per axis (infinite for a zero component).
    #[inline(always)]
    pub fn ray_entry(&self, origin: &[f64; 3], inv_dir: &[f64; 3], t_max: f64) -> Option<f64> {
        let mut t0 = 0.0f64;
        let mut t1 = t_max;
        for axis in 0..3 {
            let lo = (self.min[axis] as f64 - origin[axis]) * inv_dir[axis];
            let hi = (self.max[axis] as f64 - origin[axis]) * inv_dir[axis];
            let (near, far) = if lo <= hi { (lo, hi) } else { (hi, lo) };
            // NaN (0 × ∞ for a ray in a slab plane) must not shrink the interval: max/min
            // ignore a NaN operand.
            t0 = t0.max(near);
            t1 = t1.min(far);
        }
        (t0 <= t1).then_some(t0)
    }
}

/// The largest `f32` not above `v`.
fn round_down(v: f64) -> f32 {
    let f = v as f32;
    if (f as f64) > v { step_down(f) } else { f }
}

/// The smallest `f32` not below `v`.
fn round_up(v: f64) -> f32 {
    let f = v as f32;
    if (f as f64) < v { -step_down(-f) } else { f }
}

/// The next `f32` towards negative infinity (finite inputs).
fn step_down(f: f32) -> f32 {
    if f == 0.0 {
        -f32::from_bits(1)
    } else if f > 0.0 {
        f32::from_bits(f.to_bits() - 1)
    } else {
        f32::from_bits(f.to_bits() + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stored_box_contains_the_exact_one() {
        for v in [0.1f64, -0.1, 1e-30, -1e-30, 0.0, 412.345678901, -7.3e5, 1.0] {
            assert!(round_down(v) as f64 <= v, "{v}");
            assert!(round_up(v) as f64 >= v, "{v}");
            assert!((round_up(v) as f64 - v).abs() <= (v.abs() * 1.2e-7).max(1e-44));
        }
    }

    #[test]
    fn distance_and_ray_entry() {
        let b = StoredAabb::from_exact(&Aabb {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 1.0, 1.0],
        });
        assert_eq!(b.distance_squared(&[0.5, 0.5, 0.5]), 0.0);
        assert!((b.distance_squared(&[2.0, 2.0, 0.5]) - 2.0).abs() < 1e-12);
        let inv = [1.0, f64::INFINITY, f64::INFINITY];
        assert_eq!(b.ray_entry(&[-2.0, 0.5, 0.5], &inv, 10.0), Some(2.0));
        assert_eq!(b.ray_entry(&[-2.0, 0.5, 0.5], &inv, 1.0), None);
        assert_eq!(b.ray_entry(&[-2.0, 1.5, 0.5], &inv, 10.0), None);
    }
}
