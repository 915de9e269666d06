use super::Point;
use serde::Serialize;

/// Axis-aligned bounding box of a set of points (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Bounds {
    /// The box around `points`, or `None` when there are none.
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a Point>) -> Option<Bounds> {
        let mut iter = points.into_iter();
        let first = iter.next()?;
        let mut bounds = Bounds {
            min: [first.x, first.y, first.z],
            max: [first.x, first.y, first.z],
        };
        for p in iter {
            for axis in 0..3 {
                bounds.min[axis] = bounds.min[axis].min(p[axis]);
                bounds.max[axis] = bounds.max[axis].max(p[axis]);
            }
        }
        Some(bounds)
    }

    /// Edge lengths along x, y and z.
    pub fn size(&self) -> [f64; 3] {
        [
            self.max[0] - self.min[0],
            self.max[1] - self.min[1],
            self.max[2] - self.min[2],
        ]
    }

    /// The longest edge.
    pub fn largest_extent(&self) -> f64 {
        let [x, y, z] = self.size();
        x.max(y).max(z)
    }

    pub fn diagonal(&self) -> f64 {
        let [x, y, z] = self.size();
        (x * x + y * y + z * z).sqrt()
    }

    pub fn centre(&self) -> Point {
        Point::new(
            0.5 * (self.min[0] + self.max[0]),
            0.5 * (self.min[1] + self.max[1]),
            0.5 * (self.min[2] + self.max[2]),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_of_points() {
        let pts = [Point::new(1.0, -2.0, 3.0), Point::new(-1.0, 4.0, 0.5)];
        let b = Bounds::of_points(&pts).unwrap();
        assert_eq!(b.min, [-1.0, -2.0, 0.5]);
        assert_eq!(b.max, [1.0, 4.0, 3.0]);
        assert_eq!(b.size(), [2.0, 6.0, 2.5]);
        assert_eq!(b.largest_extent(), 6.0);
        assert!(Bounds::of_points(&[]).is_none());
    }
}
