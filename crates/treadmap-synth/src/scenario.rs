//! Load cases as the command line spells them: `none`, `plate:D`, `point:D`,
//! `long-cleat:D[:OFFSET]`, `lat-cleat:D` (D the deflection in mm, OFFSET the lateral offset
//! of a longitudinal cleat in mm, towards `+z`).

use crate::error::ScenarioError;
use serde::{Serialize, Serializer};
use std::fmt;

/// Largest deflection the model is built for (mm).
pub const MAX_DEFLECTION_MM: f64 = 60.0;
/// Largest lateral offset of a longitudinal cleat (mm).
pub const MAX_OFFSET_MM: f64 = 150.0;

/// A load case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scenario {
    /// Unloaded.
    None,
    /// A flat plate.
    Plate { deflection: f64 },
    /// A small round-nosed indenter at the tread centre.
    Point { deflection: f64 },
    /// A bar along the rolling direction, `offset` mm towards `+z` from the centre plane.
    LongCleat { deflection: f64, offset: f64 },
    /// A bar across the tread.
    LatCleat { deflection: f64 },
}

fn number(item: &str, text: &str, what: &str) -> Result<f64, ScenarioError> {
    let value: f64 = text.trim().parse().map_err(|_| ScenarioError::BadNumber {
        item: item.to_string(),
        problem: format!("{what} `{text}` is not a number"),
    })?;
    if !value.is_finite() {
        return Err(ScenarioError::BadNumber {
            item: item.to_string(),
            problem: format!("{what} must be finite"),
        });
    }
    Ok(value)
}

fn deflection(item: &str, text: &str) -> Result<f64, ScenarioError> {
    let d = number(item, text, "deflection")?;
    if !(d > 0.0 && d <= MAX_DEFLECTION_MM) {
        return Err(ScenarioError::BadNumber {
            item: item.to_string(),
            problem: format!(
                "deflection must be more than 0 and at most {MAX_DEFLECTION_MM} mm (use `none` for \
the unloaded tyre)"
            ),
        });
    }
    Ok(d)
}

impl Scenario {
    /// Parses one item (`plate:30`, `long-cleat:30:60`, …).
    pub fn parse(item: &str) -> Result<Scenario, ScenarioError> {
        let item = item.trim();
        let parts: Vec<&str> = item.split(':').collect();
        let arity = |n: &[usize], expected: &str| {
            if n.contains(&(parts.len() - 1)) {
                Ok(())
            } else {
                Err(ScenarioError::WrongArity {
                    item: item.to_string(),
                    expected: expected.to_string(),
                })
            }
        };
        match parts[0] {
            "none" => {
                arity(&[0], "no values (`none`)")?;
                Ok(Scenario::None)
            }
            "plate" => {
                arity(&[1], "a deflection (`plate:30`)")?;
                Ok(Scenario::Plate {
                    deflection: deflection(item, parts[1])?,
                })
            }
            "point" => {
                arity(&[1], "a deflection (`point:20`)")?;
                Ok(Scenario::Point {
                    deflection: deflection(item, parts[1])?,
                })
            }
            "lat-cleat" => {
                arity(&[1], "a deflection (`lat-cleat:30`)")?;
                Ok(Scenario::LatCleat {
                    deflection: deflection(item, parts[1])?,
                })
            }
            "long-cleat" => {
                arity(
                    &[1, 2],
                    "a deflection and an optional offset (`long-cleat:30` or `long-cleat:30:60`)",
                )?;
                let offset = match parts.get(2) {
                    Some(t) => number(item, t, "offset")?,
                    None => 0.0,
                };
                if offset.abs() > MAX_OFFSET_MM {
                    return Err(ScenarioError::BadNumber {
                        item: item.to_string(),
                        problem: format!("offset must be within ±{MAX_OFFSET_MM} mm"),
                    });
                }
                Ok(Scenario::LongCleat {
                    deflection: deflection(item, parts[1])?,
                    offset,
                })
            }
            other => Err(ScenarioError::UnknownKind(other.to_string())),
        }
    }

    /// Parses a comma-separated list, refusing an empty list and repeated items.
    pub fn parse_list(list: &str) -> Result<Vec<Scenario>, ScenarioError> {
        let mut out: Vec<Scenario> = Vec::new();
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let scenario = Scenario::parse(item)?;
            if out
                .iter()
                .any(|s| s.folder_name() == scenario.folder_name())
            {
                return Err(ScenarioError::Duplicate(scenario.to_string()));
            }
            out.push(scenario);
        }
        if out.is_empty() {
            return Err(ScenarioError::Empty);
        }
        Ok(out)
    }

    /// Deflection imposed after first contact (0 unloaded).
    pub fn deflection(&self) -> f64 {
        match *self {
            Scenario::None => 0.0,
            Scenario::Plate { deflection }
            | Scenario::Point { deflection }
            | Scenario::LatCleat { deflection }
            | Scenario::LongCleat { deflection, .. } => deflection,
        }
    }

    /// The folder of this case in the synth layout: the item with `:` written as `_`.
    pub fn folder_name(&self) -> String {
        self.to_string().replace(':', "_")
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Scenario::None => write!(f, "none"),
            Scenario::Plate { deflection } => write!(f, "plate:{deflection}"),
            Scenario::Point { deflection } => write!(f, "point:{deflection}"),
            Scenario::LatCleat { deflection } => write!(f, "lat-cleat:{deflection}"),
            Scenario::LongCleat {
                deflection,
                offset: 0.0,
            } => write!(f, "long-cleat:{deflection}"),
            Scenario::LongCleat { deflection, offset } => {
                write!(f, "long-cleat:{deflection}:{offset}")
            }
        }
    }
}

impl Serialize for Scenario {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_spec_items() {
        assert_eq!(Scenario::parse("none").unwrap(), Scenario::None);
        assert_eq!(
            Scenario::parse("plate:30").unwrap(),
            Scenario::Plate { deflection: 30.0 }
        );
        assert_eq!(
            Scenario::parse("long-cleat:30:60").unwrap(),
            Scenario::LongCleat {
                deflection: 30.0,
                offset: 60.0
            }
        );
        assert_eq!(
            Scenario::parse("long-cleat:30").unwrap().folder_name(),
            "long-cleat_30"
        );
        assert_eq!(
            Scenario::parse("long-cleat:30:-60").unwrap().folder_name(),
            "long-cleat_30_-60"
        );
        assert_eq!(
            Scenario::parse("point:12.5").unwrap().to_string(),
            "point:12.5"
        );
    }

    #[test]
    fn refuses_bad_items() {
        for bad in [
            "plate",
            "plate:x",
            "plate:0",
            "plate:-3",
            "plate:100",
            "wall:3",
            "none:1",
            "lat-cleat:3:4",
            "long-cleat:30:500",
            "plate:nan",
        ] {
            assert!(Scenario::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(
            Scenario::parse_list("plate:30, plate:30.0").unwrap_err(),
            ScenarioError::Duplicate("plate:30".into())
        );
        assert_eq!(
            Scenario::parse_list(" , ").unwrap_err(),
            ScenarioError::Empty
        );
        assert_eq!(Scenario::parse_list("none,plate:10").unwrap().len(), 2);
    }
}
