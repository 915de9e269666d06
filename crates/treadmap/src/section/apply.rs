//! Apply: sample a deformed inner curve as the reference was sampled, and offset each node
//! along its normal by the baked thickness.

use super::bake::{check_offset, check_smoothing, loop_exterior_side};
use super::curve::{clean_curve, smooth_points};
use super::error::{CurveRole, SectionError, SectionProblem};
use super::line::SectionLine;
use super::nodes::place_nodes;
use super::profile::Profile;
use crate::Curve2;
use nalgebra::{Point2, Vector2};

/// Profile nodes this close outside the curve's s range (mm) still count as on it.
const RANGE_SLACK_MM: f64 = 1e-9;

/// How to apply.
#[derive(Clone, Debug, PartialEq)]
pub struct ApplyOptions {
    /// The reference point of the deformed section (mm, its own frame).
    pub origin: Point2<f64>,
    pub origin_tolerance: f64,
    /// Must match the profile's when given: its s is measured on that line.
    pub neutral_offset: Option<f64>,
    /// Smooth the deformed inner curve's points over this arc length (mm; 0: none).
    pub smoothing: f64,
}

impl ApplyOptions {
    /// The defaults at a reference point: origin within 10 mm, the profile's neutral offset.
    pub fn at(origin: Point2<f64>) -> ApplyOptions {
        ApplyOptions {
            origin,
            origin_tolerance: super::bake::DEFAULT_ORIGIN_TOLERANCE_MM,
            neutral_offset: None,
            smoothing: 0.0,
        }
    }
}

/// One node of the deformed inner curve and its predicted outer point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PredictedNode {
    pub s: f64,
    /// Node on the deformed inner curve.
    pub inner: Point2<f64>,
    /// Unit normal, inner to outer.
    pub normal: Vector2<f64>,
    /// Baked thickness (NaN: the reference normal missed the outer curve).
    pub thickness: f64,
    /// `inner + thickness · normal`, when the thickness is known.
    pub outer: Option<Point2<f64>>,
    /// Spline parameter of the node on the deformed curve.
    pub param: f64,
}

/// The predicted outer curve of a deformed section.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// The profile's nodes that the deformed curve covers, in order of s.
    pub nodes: Vec<PredictedNode>,
    /// The deformed curve's points ran the other way from the reference's and were reversed.
    pub reversed: bool,
    /// Repeated points dropped from the deformed curve.
    pub dropped: usize,
    /// Profile nodes outside the deformed curve's s range.
    pub outside_range: usize,
    /// Distance from the given origin to the curve point used (mm).
    pub origin_distance: f64,
    pub line: SectionLine,
}

impl Prediction {
    /// The predicted outer points, in order.
    pub fn outer_points(&self) -> impl Iterator<Item = (f64, Point2<f64>)> + '_ {
        self.nodes.iter().filter_map(|n| n.outer.map(|p| (n.s, p)))
    }
}

/// Predicts the outer curve of a deformed section from its inner curve and a profile.
pub fn apply(
    profile: &Profile,
    deformed_inner: &Curve2,
    options: &ApplyOptions,
) -> Result<Prediction, SectionError> {
    let meta = &profile.meta;
    let deformed = |p: SectionProblem| p.of(CurveRole::DeformedInner);
    if let Some(c) = options.neutral_offset {
        check_offset(c).map_err(deformed)?;
        if (c - meta.neutral_offset).abs() > 1e-12 {
            return Err(SectionProblem::BadProfile(format!(
                "the profile was baked with neutral offset {} mm, not {c} mm: its s is measured \
on that line (bake again, or leave --neutral-offset out)",
                meta.neutral_offset
            ))
            .of(CurveRole::Profile));
        }
    }
    let mut clean = clean_curve(deformed_inner).map_err(deformed)?;
    // Decide the direction from the shape when it can be told: the outer side must be the one
    // it was on in the reference (outside or inside the closed loop).
    let mut reversed = false;
    if let (Some(exterior), Some(on_exterior)) =
        (loop_exterior_side(&clean), meta.outer_on_loop_exterior)
    {
        let outer_here = if on_exterior {
            exterior
        } else {
            exterior.opposite()
        };
        if outer_here != meta.outer_side {
            clean.points.reverse();
            reversed = true;
        }
    }
    check_smoothing(options.smoothing).map_err(deformed)?;
    let line = SectionLine::new(
        &smooth_points(&clean.points, options.smoothing),
        meta.outer_side,
        meta.neutral_offset,
        options.origin,
        options.origin_tolerance,
    )
    .map_err(deformed)?;
    let (lo, hi) = line.s_range();
    let covered: Vec<usize> = (0..profile.nodes.len())
        .filter(|&i| {
            let s = profile.nodes[i].s;
            s >= lo - RANGE_SLACK_MM && s <= hi + RANGE_SLACK_MM
        })
        .collect();
    if covered.is_empty() {
        let (first, last) = (&profile.nodes[0], &profile.nodes[profile.nodes.len() - 1]);
        return Err(SectionProblem::NoCommonNodes {
            curve_from: lo,
            curve_to: hi,
            profile_from: first.s,
            profile_to: last.s,
        }
        .of(CurveRole::DeformedInner));
    }
    let s: Vec<f64> = covered.iter().map(|&i| profile.nodes[i].s).collect();
    let nodes = place_nodes(&line, &s, meta.normals);
    let predicted = covered
        .iter()
        .enumerate()
        .map(|(j, &i)| {
            let thickness = profile.nodes[i].thickness;
            PredictedNode {
                s: s[j],
                inner: nodes.points[j],
                normal: nodes.normals[j],
                thickness,
                outer: thickness
                    .is_finite()
                    .then(|| nodes.points[j] + nodes.normals[j] * thickness),
                param: nodes.params[j],
            }
        })
        .collect();
    let (_, origin_distance) = line.origin();
    Ok(Prediction {
        nodes: predicted,
        reversed,
        dropped: clean.dropped,
        outside_range: profile.nodes.len() - covered.len(),
        origin_distance,
        line,
    })
}
