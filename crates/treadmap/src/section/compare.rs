//! How good a prediction is: signed distances to a measured outer curve, and how much the
//! inner curve changed length.

use super::apply::Prediction;
use super::curve::clean_curve;
use super::error::{CurveRole, SectionError, SectionProblem};
use super::polyline::{project, pseudo_left_normal, segment_left_normal};
use super::profile::Profile;
use crate::Curve2;
use crate::spline::{EndCondition, Spline2};
use nalgebra::Point2;
use rayon::prelude::*;
use serde::Serialize;

/// Error statistics over the compared nodes (mm). Lower is better for every field but `n`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Nodes compared.
    pub n: usize,
    /// Predicted nodes not compared: their nearest measured point is an end of the measured
    /// curve (the measurement does not reach them).
    pub n_excluded: usize,
    /// Mean signed distance (positive: prediction outside the measured surface).
    pub mean_mm: f64,
    pub mean_abs_mm: f64,
    pub rms_mm: f64,
    pub max_abs_mm: f64,
}

/// Distances the other way: from the measured curve's points to the predicted outer polyline
/// (mm, unsigned). This is the figure that shows what a coarse node spacing loses (corners of
/// lugs cut off between nodes); the per-node figure only samples the prediction at its nodes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CoverageStats {
    /// Measured points compared: those whose nearest predicted point is not an end of the
    /// prediction.
    pub n: usize,
    pub mean_abs_mm: f64,
    pub rms_mm: f64,
    pub max_abs_mm: f64,
}

/// The signed distance of each predicted node to the measured outer curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// Per prediction node, in order: the signed distance, or `None` where there is no
    /// prediction or the node was not compared.
    pub signed: Vec<Option<f64>>,
    pub stats: ErrorStats,
    /// Measured points to the predicted polyline; `None` with fewer than 2 predicted points.
    pub coverage: Option<CoverageStats>,
    /// Repeated points dropped from the measured curve.
    pub dropped: usize,
}

/// Signed distances from the predicted outer points to the measured outer polyline: the
/// distance to the nearest point, positive where the prediction is outside (on the side away
/// from the inner curve, judged by the segment's normal or a vertex's pseudo-normal).
pub fn compare(prediction: &Prediction, measured: &Curve2) -> Result<Comparison, SectionError> {
    let clean = clean_curve(measured).map_err(|p| p.of(CurveRole::MeasuredOuter))?;
    let polyline: Vec<Point2<f64>> = clean.points.iter().map(|&p| p.into()).collect();
    let segments = polyline.len() - 1;
    let projections: Vec<_> = prediction
        .nodes
        .par_iter()
        .map(|n| n.outer.map(|p| (p, project(&polyline, p))))
        .collect();
    // Which side of the measured polyline is outside: the side the nodal normals point to.
    let vote: f64 = prediction
        .nodes
        .iter()
        .zip(&projections)
        .filter_map(|(n, p)| {
            p.map(|(_, at)| segment_left_normal(&polyline, at.segment).dot(&n.normal))
        })
        .map(f64::signum)
        .sum();
    let outside_sign = if vote >= 0.0 { 1.0 } else { -1.0 };
    let signed: Vec<Option<f64>> = projections
        .iter()
        .map(|p| {
            let (point, at) = p.as_ref()?;
            if at.at_an_end(segments) {
                return None;
            }
            let side = (point - at.point).dot(&pseudo_left_normal(&polyline, at)) * outside_sign;
            Some(if side < 0.0 {
                -at.distance
            } else {
                at.distance
            })
        })
        .collect();
    let values: Vec<f64> = signed.iter().flatten().copied().collect();
    let predicted = projections.iter().filter(|p| p.is_some()).count();
    if values.is_empty() {
        return Err(SectionProblem::BadOptions(
            "the measured outer curve is not near any predicted node; is it the outer curve of \
this deformed section?"
                .into(),
        )
        .of(CurveRole::MeasuredOuter));
    }
    let n = values.len() as f64;
    let stats = ErrorStats {
        n: values.len(),
        n_excluded: predicted - values.len(),
        mean_mm: values.iter().sum::<f64>() / n,
        mean_abs_mm: values.iter().map(|v| v.abs()).sum::<f64>() / n,
        rms_mm: (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        max_abs_mm: values.iter().fold(0.0, |m, v| m.max(v.abs())),
    };
    Ok(Comparison {
        signed,
        stats,
        coverage: coverage(prediction, &polyline),
        dropped: clean.dropped,
    })
}

fn coverage(prediction: &Prediction, measured: &[Point2<f64>]) -> Option<CoverageStats> {
    let predicted: Vec<Point2<f64>> = prediction.outer_points().map(|(_, p)| p).collect();
    if predicted.len() < 2 {
        return None;
    }
    let segments = predicted.len() - 1;
    let distances: Vec<f64> = measured
        .par_iter()
        .filter_map(|&q| {
            let at = project(&predicted, q);
            (!at.at_an_end(segments)).then_some(at.distance)
        })
        .collect();
    if distances.is_empty() {
        return None;
    }
    let n = distances.len() as f64;
    Some(CoverageStats {
        n: distances.len(),
        mean_abs_mm: distances.iter().sum::<f64>() / n,
        rms_mm: (distances.iter().map(|d| d * d).sum::<f64>() / n).sqrt(),
        max_abs_mm: distances.iter().fold(0.0, |m: f64, d| m.max(*d)),
    })
}

/// A length in the reference and in the deformed section.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LengthChange {
    pub reference_mm: f64,
    pub deformed_mm: f64,
    /// (deformed − reference) / reference, in percent.
    pub change_percent: f64,
}

impl LengthChange {
    fn new(reference_mm: f64, deformed_mm: f64) -> LengthChange {
        LengthChange {
            reference_mm,
            deformed_mm,
            change_percent: 100.0 * (deformed_mm - reference_mm) / reference_mm,
        }
    }
}

/// Inner-curve lengths, whole and over the part both curves cover.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct InnerLengths {
    /// First point to last of each curve: meaningful when both were sampled bead to bead.
    pub total: LengthChange,
    /// Between the first and the last profile node that both curves cover. Those nodes are
    /// placed by s, so with no neutral offset this is the same length by construction; with
    /// one it is the liner stretch the neutral line implies.
    pub common: LengthChange,
    pub common_from_s: f64,
    pub common_to_s: f64,
}

/// Inner lengths of the reference (from the profile) and the deformed curve.
pub fn inner_lengths(profile: &Profile, prediction: &Prediction) -> InnerLengths {
    let total = LengthChange::new(profile.meta.inner_length, prediction.line.inner_length());
    let first = prediction.nodes.first().expect("a prediction has nodes");
    let last = prediction.nodes.last().expect("a prediction has nodes");
    let deformed = prediction
        .line
        .inner_length_between(first.param, last.param);
    // The reference inner curve between the same nodes: a spline through the profile's nodes
    // (1 mm apart, so its length matches the original spline's to far below a micrometre).
    let index = |s: f64| profile.nodes.iter().position(|n| n.s == s);
    let reference = match (index(first.s), index(last.s)) {
        (Some(i), Some(j)) if j >= i + 3 => {
            let pts: Vec<_> = profile.nodes[i..=j]
                .iter()
                .map(|n| n.inner.coords)
                .collect();
            Spline2::fit(&pts, EndCondition::NotAKnot)
                .map(|s| s.length())
                .unwrap_or_else(|_| polyline_length(&pts))
        }
        (Some(i), Some(j)) => {
            let pts: Vec<_> = profile.nodes[i..=j]
                .iter()
                .map(|n| n.inner.coords)
                .collect();
            polyline_length(&pts)
        }
        _ => f64::NAN,
    };
    InnerLengths {
        total,
        common: LengthChange::new(reference, deformed),
        common_from_s: first.s,
        common_to_s: last.s,
    }
}

fn polyline_length(pts: &[nalgebra::Vector2<f64>]) -> f64 {
    pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}
