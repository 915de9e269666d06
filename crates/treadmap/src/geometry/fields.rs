use serde::Serialize;

/// The storage type a scalar field had in its file, so that it is written back the same way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum ScalarType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl ScalarType {
    /// Bytes per value in a binary file.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    pub fn is_integer(self) -> bool {
        !matches!(self, ScalarType::F32 | ScalarType::F64)
    }

    /// The value as this type would store it (rounded and clamped for integers, rounded to
    /// single precision for `F32`).
    pub fn quantise(self, value: f64) -> f64 {
        let clamp_round = |lo: f64, hi: f64| {
            if value.is_nan() {
                0.0
            } else {
                value.round().clamp(lo, hi)
            }
        };
        match self {
            ScalarType::I8 => clamp_round(i8::MIN as f64, i8::MAX as f64),
            ScalarType::U8 => clamp_round(0.0, u8::MAX as f64),
            ScalarType::I16 => clamp_round(i16::MIN as f64, i16::MAX as f64),
            ScalarType::U16 => clamp_round(0.0, u16::MAX as f64),
            ScalarType::I32 => clamp_round(i32::MIN as f64, i32::MAX as f64),
            ScalarType::U32 => clamp_round(0.0, u32::MAX as f64),
            ScalarType::F32 => value as f32 as f64,
            ScalarType::F64 => value,
        }
    }
}

/// A named per-point value (colour channel, quality, `u`, `signed_distance_mm`, …).
///
/// Values are held as `f64`, which represents every value of every PLY scalar type exactly,
/// so a read–write round trip is lossless; `scalar_type` records how to store them again.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarField {
    pub name: String,
    pub scalar_type: ScalarType,
    pub values: Vec<f64>,
}

impl ScalarField {
    pub fn new(name: impl Into<String>, scalar_type: ScalarType, values: Vec<f64>) -> Self {
        ScalarField {
            name: name.into(),
            scalar_type,
            values,
        }
    }

    /// Smallest and largest finite value, `None` when there is none.
    pub fn finite_range(&self) -> Option<(f64, f64)> {
        let mut range: Option<(f64, f64)> = None;
        for &v in self.values.iter().filter(|v| v.is_finite()) {
            range = Some(match range {
                None => (v, v),
                Some((lo, hi)) => (lo.min(v), hi.max(v)),
            });
        }
        range
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantise_clamps_and_rounds() {
        assert_eq!(ScalarType::U8.quantise(300.0), 255.0);
        assert_eq!(ScalarType::U8.quantise(-3.0), 0.0);
        assert_eq!(ScalarType::I16.quantise(2.6), 3.0);
        assert_eq!(ScalarType::F32.quantise(0.1), 0.1f32 as f64);
        assert_eq!(ScalarType::F64.quantise(0.1), 0.1);
    }

    #[test]
    fn finite_range_skips_nan() {
        let f = ScalarField::new("q", ScalarType::F32, vec![f64::NAN, 2.0, -1.0]);
        assert_eq!(f.finite_range(), Some((-1.0, 2.0)));
    }
}
