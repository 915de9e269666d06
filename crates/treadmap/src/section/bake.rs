//! Bake: the thickness along each nodal normal of the reference inner curve.

use super::curve::{CleanCurve, clean_curve, closed_signed_area2, smooth_points};
use super::error::{CurveRole, SectionError, SectionProblem};
use super::line::{SectionLine, Side};
use super::nodes::{NodeSpacing, NormalMethod, place_nodes};
use super::polyline::{first_crossing, project};
use super::profile::{Profile, ProfileMeta, ProfileNode};
use crate::Curve2;
use nalgebra::{Point2, Vector2};
use rayon::prelude::*;

/// The origin may be this far from the inner curve by default (mm): a reference dot on the cut
/// face near the liner, not one on the tread.
pub const DEFAULT_ORIGIN_TOLERANCE_MM: f64 = 10.0;

/// A loop whose isoperimetric ratio 4πA/P² is below this is too flat to tell its inside from
/// its outside (a U-shaped tyre section is about 0.7, a half circle 0.74).
const LOOP_RATIO_DECISIVE: f64 = 0.05;

/// Inner points looked at when deciding which side the outer curve is on.
const SIDE_SAMPLES: usize = 200;
/// The outer curve must be on one side for at least this share of them.
const SIDE_MAJORITY: f64 = 0.8;

/// How to bake.
#[derive(Clone, Debug, PartialEq)]
pub struct BakeOptions {
    pub spacing: NodeSpacing,
    /// Measure arc length this far outside the inner curve (mm).
    pub neutral_offset: f64,
    pub normals: NormalMethod,
    /// The reference point (mm, the curves' frame).
    pub origin: Point2<f64>,
    pub origin_tolerance: f64,
    /// Crossings farther than this along the normal are treated as misses (mm).
    pub max_thickness: Option<f64>,
    /// Smooth the inner curve's points over this arc length before fitting (mm, Gaussian
    /// sigma; 0 fits through them), for noisy hand-sampled curves.
    pub smoothing: f64,
}

impl BakeOptions {
    /// The defaults at a reference point: 1 mm nodes, arc length on the inner curve (the
    /// paper's), averaged-chord normals, origin within 10 mm, no thickness limit.
    pub fn at(origin: Point2<f64>) -> BakeOptions {
        BakeOptions {
            spacing: NodeSpacing::uniform(1.0),
            neutral_offset: 0.0,
            normals: NormalMethod::AveragedChords,
            origin,
            origin_tolerance: DEFAULT_ORIGIN_TOLERANCE_MM,
            max_thickness: None,
            smoothing: 0.0,
        }
    }
}

/// A baked profile and what happened on the way.
#[derive(Clone, Debug, PartialEq)]
pub struct Baked {
    pub profile: Profile,
    pub inner_dropped: usize,
    pub outer_dropped: usize,
    /// Nodes before the first and after the last hit (normals beyond the outer's ends).
    pub misses_before: usize,
    pub misses_after: usize,
    /// Distance from the given origin to the curve point used (mm).
    pub origin_distance: f64,
}

/// Bakes the thickness profile of a reference section.
pub fn bake(inner: &Curve2, outer: &Curve2, options: &BakeOptions) -> Result<Baked, SectionError> {
    let bad = |p: SectionProblem| p.of(CurveRole::ReferenceInner);
    options.spacing.check().map_err(bad)?;
    check_offset(options.neutral_offset).map_err(bad)?;
    let inner_clean = clean_curve(inner).map_err(bad)?;
    let outer_clean = clean_curve(outer).map_err(|p| p.of(CurveRole::ReferenceOuter))?;
    let outer_pts: Vec<Point2<f64>> = outer_clean.points.iter().map(|&p| p.into()).collect();
    let side =
        outer_side(&inner_clean.points, &outer_pts).map_err(|p| p.of(CurveRole::ReferenceOuter))?;
    check_smoothing(options.smoothing).map_err(bad)?;
    let line = SectionLine::new(
        &smooth_points(&inner_clean.points, options.smoothing),
        side,
        options.neutral_offset,
        options.origin,
        options.origin_tolerance,
    )
    .map_err(bad)?;
    let s = options.spacing.positions(line.s_range());
    let nodes = place_nodes(&line, &s, options.normals);
    let thickness: Vec<f64> = (0..s.len())
        .into_par_iter()
        .map(|i| {
            first_crossing(&outer_pts, nodes.points[i], nodes.normals[i])
                .filter(|&t| options.max_thickness.is_none_or(|m| t <= m))
                .unwrap_or(f64::NAN)
        })
        .collect();
    let hits: Vec<usize> = (0..s.len()).filter(|&i| thickness[i].is_finite()).collect();
    let origin_node = s.iter().position(|&s| s == 0.0);
    if origin_node.is_none_or(|i| !thickness[i].is_finite()) {
        return Err(SectionProblem::OuterMissesOrigin.of(CurveRole::ReferenceOuter));
    }
    if let Some(w) = hits.windows(2).find(|w| w[1] != w[0] + 1) {
        return Err(SectionProblem::OuterGap {
            from_s: s[w[0]],
            to_s: s[w[1]],
        }
        .of(CurveRole::ReferenceOuter));
    }
    let (first, last) = (hits[0], hits[hits.len() - 1]);
    let loop_side = loop_exterior_side(&inner_clean);
    let (s_from, s_to) = line.s_range();
    let (origin_on_curve, origin_distance) = line.origin();
    let profile = Profile {
        meta: ProfileMeta {
            spacing: options.spacing,
            neutral_offset: options.neutral_offset,
            normals: options.normals,
            origin: options.origin,
            origin_on_curve,
            outer_side: side,
            outer_on_loop_exterior: loop_side.map(|ext| ext == side),
            inner_length: line.inner_length(),
            smoothing: options.smoothing,
            s_from,
            s_to,
        },
        nodes: (0..s.len())
            .map(|i| ProfileNode {
                s: s[i],
                thickness: thickness[i],
                inner: nodes.points[i],
                normal: nodes.normals[i],
            })
            .collect(),
    };
    Ok(Baked {
        profile,
        inner_dropped: inner_clean.dropped,
        outer_dropped: outer_clean.dropped,
        misses_before: first,
        misses_after: s.len() - 1 - last,
        origin_distance,
    })
}

pub(crate) fn check_smoothing(smoothing: f64) -> Result<(), SectionProblem> {
    if smoothing.is_finite() && smoothing >= 0.0 {
        Ok(())
    } else {
        Err(SectionProblem::BadOptions(format!(
            "smoothing {smoothing} mm must be zero or positive"
        )))
    }
}

pub(crate) fn check_offset(offset: f64) -> Result<(), SectionProblem> {
    if offset.is_finite() && offset >= 0.0 {
        Ok(())
    } else {
        Err(SectionProblem::BadOptions(format!(
            "neutral offset {offset} mm must be zero or positive (it is measured from the inner \
curve towards the outer)"
        )))
    }
}

/// Which side of the inner polyline (looking along its points) the outer curve is on: the
/// side of the nearest outer point, by majority over a sample of inner points.
fn outer_side(inner: &[Vector2<f64>], outer: &[Point2<f64>]) -> Result<Side, SectionProblem> {
    let step = (inner.len() / SIDE_SAMPLES).max(1);
    let (mut left, mut right) = (0usize, 0usize);
    for i in (1..inner.len() - 1).step_by(step) {
        let tangent = inner[i + 1] - inner[i - 1];
        let p = Point2::from(inner[i]);
        let nearest = project(outer, p);
        if nearest.at_an_end(outer.len() - 1) {
            // Beyond the outer curve's ends: says nothing about its side.
            continue;
        }
        let to_outer = nearest.point - p;
        let across = tangent.x * to_outer.y - tangent.y * to_outer.x;
        if across > 0.0 {
            left += 1;
        } else if across < 0.0 {
            right += 1;
        }
    }
    if left + right == 0 {
        return Err(SectionProblem::OuterMissesOrigin);
    }
    let total = (left + right) as f64;
    if left as f64 >= SIDE_MAJORITY * total {
        Ok(Side::Left)
    } else if right as f64 >= SIDE_MAJORITY * total {
        Ok(Side::Right)
    } else {
        Err(SectionProblem::OuterOnBothSides { left, right })
    }
}

/// The side (looking along the points) that is outside the loop closed by joining the curve's
/// ends, when the loop is round enough to tell.
pub(crate) fn loop_exterior_side(curve: &CleanCurve) -> Option<Side> {
    let pts = &curve.points;
    let area2 = closed_signed_area2(pts);
    let perimeter = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>()
        + (pts[pts.len() - 1] - pts[0]).norm();
    let ratio = 2.0 * std::f64::consts::PI * area2.abs() / (perimeter * perimeter);
    if ratio < LOOP_RATIO_DECISIVE {
        return None;
    }
    // Counter-clockwise: the enclosed region is on the left, the outside on the right.
    Some(if area2 > 0.0 { Side::Right } else { Side::Left })
}
