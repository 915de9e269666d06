use super::{Bounds, Point, ScalarField, Vector, is_finite_point};
use nalgebra::Isometry3;

/// Points with optional normals and any number of named scalar fields, one value per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    pub positions: Vec<Point>,
    /// Unit normals, one per point, when the source had them.
    pub normals: Option<Vec<Vector>>,
    /// Extra per-point values in file order (colours, quality, `u`, `v`, …).
    pub fields: Vec<ScalarField>,
}

impl PointCloud {
    pub fn from_positions(positions: Vec<Point>) -> Self {
        PointCloud {
            positions,
            normals: None,
            fields: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    pub fn bounds(&self) -> Option<Bounds> {
        Bounds::of_points(&self.positions)
    }

    pub fn field(&self, name: &str) -> Option<&ScalarField> {
        self.fields.iter().find(|f| f.name == name)
    }

    pub fn field_mut(&mut self, name: &str) -> Option<&mut ScalarField> {
        self.fields.iter_mut().find(|f| f.name == name)
    }

    /// Adds a field, replacing one of the same name in place so the field order is kept.
    ///
    /// # Panics
    /// When the field does not have one value per point: that is a programming error, not
    /// bad input.
    pub fn set_field(&mut self, field: ScalarField) {
        assert_eq!(
            field.values.len(),
            self.len(),
            "field `{}` needs one value per point",
            field.name
        );
        match self.field_mut(&field.name) {
            Some(existing) => *existing = field,
            None => self.fields.push(field),
        }
    }

    pub fn remove_field(&mut self, name: &str) -> Option<ScalarField> {
        let index = self.fields.iter().position(|f| f.name == name)?;
        Some(self.fields.remove(index))
    }

    /// Index of the first point with a NaN or infinite coordinate.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.positions.iter().position(|p| !is_finite_point(p))
    }

    /// Moves every point (and turns every normal) by `new_from_old`.
    pub fn transform(&mut self, new_from_old: &Isometry3<f64>) {
        for p in &mut self.positions {
            *p = new_from_old * *p;
        }
        if let Some(normals) = &mut self.normals {
            for n in normals {
                *n = new_from_old.rotation * *n;
            }
        }
    }

    /// Multiplies every coordinate by `factor` (unit conversion); normals are unchanged.
    pub fn scale(&mut self, factor: f64) {
        for p in &mut self.positions {
            p.coords *= factor;
        }
    }

    /// The points at `indices`, in that order, with their normals and fields.
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        PointCloud {
            positions: indices.iter().map(|&i| self.positions[i]).collect(),
            normals: self
                .normals
                .as_ref()
                .map(|n| indices.iter().map(|&i| n[i]).collect()),
            fields: self
                .fields
                .iter()
                .map(|f| ScalarField {
                    name: f.name.clone(),
                    scalar_type: f.scalar_type,
                    values: indices.iter().map(|&i| f.values[i]).collect(),
                })
                .collect(),
        }
    }

    /// Whether every normal and field has one entry per point.
    pub fn is_consistent(&self) -> bool {
        let n = self.len();
        self.normals.as_ref().is_none_or(|v| v.len() == n)
            && self.fields.iter().all(|f| f.values.len() == n)
    }

    /// Heap bytes held by the points, normals and fields.
    pub fn memory_bytes(&self) -> usize {
        let point = std::mem::size_of::<Point>();
        self.positions.capacity() * point
            + self.normals.as_ref().map_or(0, |n| n.capacity() * point)
            + self
                .fields
                .iter()
                .map(|f| f.values.capacity() * std::mem::size_of::<f64>())
                .sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ScalarType;
    use nalgebra::{Translation3, UnitQuaternion};

    fn sample() -> PointCloud {
        let mut cloud = PointCloud::from_positions(vec![
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 2.0, 0.0),
        ]);
        cloud.normals = Some(vec![Vector::z(); 3]);
        cloud.set_field(ScalarField::new("q", ScalarType::F32, vec![1.0, 2.0, 3.0]));
        cloud
    }

    #[test]
    fn select_keeps_fields_and_normals() {
        let sub = sample().select(&[2, 0]);
        assert_eq!(
            sub.positions,
            vec![Point::new(0.0, 2.0, 0.0), Point::origin()]
        );
        assert_eq!(sub.field("q").unwrap().values, vec![3.0, 1.0]);
        assert_eq!(sub.normals.unwrap().len(), 2);
    }

    #[test]
    fn transform_turns_normals() {
        let mut cloud = sample();
        let pose = Isometry3::from_parts(
            Translation3::new(10.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector::x_axis(), std::f64::consts::FRAC_PI_2),
        );
        cloud.transform(&pose);
        let n = cloud.normals.as_ref().unwrap()[0];
        assert!((n - Vector::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((cloud.positions[2] - Point::new(10.0, 0.0, 2.0)).norm() < 1e-12);
    }

    #[test]
    fn set_field_replaces_in_place() {
        let mut cloud = sample();
        cloud.set_field(ScalarField::new("r", ScalarType::U8, vec![0.0; 3]));
        cloud.set_field(ScalarField::new("q", ScalarType::F64, vec![9.0; 3]));
        let names: Vec<_> = cloud.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["q", "r"]);
        assert_eq!(cloud.field("q").unwrap().values, vec![9.0; 3]);
    }

    #[test]
    fn finds_non_finite() {
        let mut cloud = sample();
        assert_eq!(cloud.first_non_finite(), None);
        cloud.positions[1].y = f64::NAN;
        assert_eq!(cloud.first_non_finite(), Some(1));
    }
}
