//! Millimetres everywhere. Scans saved in other units are recognised by their size and refused
//! with a hint; conversion is explicit (`--units m`).

use crate::geometry::Bounds;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// A length unit a scan may have been saved in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum LengthUnit {
    Millimetre,
    Centimetre,
    Metre,
    Inch,
}

impl LengthUnit {
    /// Multiply a length in this unit by this to get millimetres.
    pub fn millimetres_per_unit(self) -> f64 {
        match self {
            LengthUnit::Millimetre => 1.0,
            LengthUnit::Centimetre => 10.0,
            LengthUnit::Metre => 1000.0,
            LengthUnit::Inch => 25.4,
        }
    }

    /// The unit's name in the plural, for messages ("looks like metres").
    pub fn plural_name(self) -> &'static str {
        match self {
            LengthUnit::Millimetre => "millimetres",
            LengthUnit::Centimetre => "centimetres",
            LengthUnit::Metre => "metres",
            LengthUnit::Inch => "inches",
        }
    }

    pub fn symbol(self) -> &'static str {
        match self {
            LengthUnit::Millimetre => "mm",
            LengthUnit::Centimetre => "cm",
            LengthUnit::Metre => "m",
            LengthUnit::Inch => "in",
        }
    }
}

impl fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

impl FromStr for LengthUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mm" => Ok(LengthUnit::Millimetre),
            "cm" => Ok(LengthUnit::Centimetre),
            "m" => Ok(LengthUnit::Metre),
            "in" | "inch" => Ok(LengthUnit::Inch),
            other => Err(format!("unknown unit `{other}` (use mm, cm, m or in)")),
        }
    }
}

/// A scan whose largest extent is below this is taken to be in metres: the smallest thing we
/// measure in millimetres is a camera patch of a few centimetres, the largest tyre in metres
/// is under 3 m across.
pub const METRE_SCALE_LIMIT: f64 = 3.0;

/// What the size of a scan says about its units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct UnitsGuess {
    pub unit: LengthUnit,
    /// Largest bounding-box edge in the file's own units.
    pub largest_extent: f64,
}

impl UnitsGuess {
    pub fn is_millimetres(&self) -> bool {
        self.unit == LengthUnit::Millimetre
    }
}

/// Guesses the units of a scan from its bounding box. A single point (zero extent) is assumed
/// to be in millimetres: there is nothing to tell by.
pub fn guess_units(bounds: &Bounds) -> UnitsGuess {
    let largest_extent = bounds.largest_extent();
    let unit = if largest_extent > 0.0 && largest_extent < METRE_SCALE_LIMIT {
        LengthUnit::Metre
    } else {
        LengthUnit::Millimetre
    };
    UnitsGuess {
        unit,
        largest_extent,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(size: f64) -> Bounds {
        Bounds {
            min: [0.0; 3],
            max: [size, size * 0.3, size * 0.5],
        }
    }

    #[test]
    fn tyre_in_metres_is_recognised() {
        assert_eq!(guess_units(&cube(0.8)).unit, LengthUnit::Metre);
        assert_eq!(guess_units(&cube(800.0)).unit, LengthUnit::Millimetre);
        assert_eq!(guess_units(&cube(60.0)).unit, LengthUnit::Millimetre);
        assert_eq!(guess_units(&cube(0.0)).unit, LengthUnit::Millimetre);
    }

    #[test]
    fn unit_parse() {
        assert_eq!("m".parse::<LengthUnit>().unwrap(), LengthUnit::Metre);
        assert_eq!(LengthUnit::Inch.millimetres_per_unit(), 25.4);
        assert!("furlong".parse::<LengthUnit>().is_err());
    }
}
