use std::fmt;

/// Which curve of a section problem an error is about, so that the caller can name its file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveRole {
    /// The reference inner curve (bake).
    ReferenceInner,
    /// The reference outer curve (bake).
    ReferenceOuter,
    /// The baked profile (apply).
    Profile,
    /// The deformed inner curve (apply).
    DeformedInner,
    /// The measured deformed outer curve (apply `--measured`).
    MeasuredOuter,
    /// The scanned image (extract).
    Image,
}

impl fmt::Display for CurveRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CurveRole::ReferenceInner => "reference inner curve",
            CurveRole::ReferenceOuter => "reference outer curve",
            CurveRole::Profile => "profile",
            CurveRole::DeformedInner => "deformed inner curve",
            CurveRole::MeasuredOuter => "measured outer curve",
            CurveRole::Image => "image",
        })
    }
}

/// A section computation failed because of one of its inputs. Displays as the problem alone;
/// `role` says which input, so the caller can put the file name in front.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{problem}")]
pub struct SectionError {
    pub role: CurveRole,
    pub problem: SectionProblem,
}

/// What was wrong, and how to fix it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SectionProblem {
    #[error(
        "only {found} distinct points{}; a section curve needs at least {needed}",
        dropped_note(*dropped)
    )]
    TooFewPoints {
        found: usize,
        needed: usize,
        dropped: usize,
    },
    #[error(
        "the curve crosses itself near ({x:.3}, {y:.3}) mm (segments {first} and {second}); \
the points must be in order along the curve"
    )]
    SelfIntersecting {
        first: usize,
        second: usize,
        x: f64,
        y: f64,
    },
    #[error(
        "the origin ({x:.3}, {y:.3}) is {distance:.2} mm from the curve (limit {limit} mm); give \
the reference point on this section, or raise --origin-tolerance"
    )]
    OriginFarFromCurve {
        x: f64,
        y: f64,
        distance: f64,
        limit: f64,
    },
    #[error(
        "the outer curve lies on both sides of the inner curve ({left} samples left, {right} \
right); are inner and outer swapped or crossing?"
    )]
    OuterOnBothSides { left: usize, right: usize },
    #[error(
        "the outer curve does not cover the inner curve at the origin (the normal there meets \
no outer segment); sample the outer curve over the same part of the section"
    )]
    OuterMissesOrigin,
    #[error(
        "the outer curve does not cover the inner curve between s = {from_s:.1} and {to_s:.1} mm \
(the normals there meet no outer segment); fill the gap in the outer curve"
    )]
    OuterGap { from_s: f64, to_s: f64 },
    #[error(
        "neutral offset {offset} mm is more than the radius of curvature on the outer side \
({radius:.2} mm near ({x:.1}, {y:.1}) mm): the offset curve would fold; use a smaller offset, \
or --smooth a noisy curve"
    )]
    OffsetFolds {
        offset: f64,
        radius: f64,
        x: f64,
        y: f64,
    },
    #[error(
        "the curve covers none of the profile's nodes (s from {curve_from:.1} to {curve_to:.1} \
mm, profile from {profile_from:.1} to {profile_to:.1} mm); is the origin right?"
    )]
    NoCommonNodes {
        curve_from: f64,
        curve_to: f64,
        profile_from: f64,
        profile_to: f64,
    },
    #[error("{0}")]
    BadProfile(String),
    #[error("{0}")]
    BadOptions(String),
    #[error("{0}")]
    Extract(String),
}

fn dropped_note(dropped: usize) -> String {
    match dropped {
        0 => String::new(),
        1 => " after dropping 1 repeated point".into(),
        n => format!(" after dropping {n} repeated points"),
    }
}

impl SectionProblem {
    /// This problem, about the input in `role`.
    pub fn of(self, role: CurveRole) -> SectionError {
        SectionError {
            role,
            problem: self,
        }
    }
}
