//! Where the nodes go along the curve, and their normals.

use super::error::SectionProblem;
use super::line::SectionLine;
use nalgebra::{Point2, Vector2};

/// Two nodes closer than this (mm) are the same node (a coarse node on the edge of the dense
/// range, say).
const SAME_NODE_MM: f64 = 1e-9;

/// A part of the curve sampled more densely (the tread, say), in `s` from the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenseRange {
    pub from_s: f64,
    pub to_s: f64,
    pub spacing: f64,
}

/// Node spacing along `s`: nodes at whole multiples of `spacing` from the origin, and inside
/// the dense range at whole multiples of its spacing instead. The origin is always a node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeSpacing {
    pub spacing: f64,
    pub dense: Option<DenseRange>,
}

impl NodeSpacing {
    pub fn uniform(spacing: f64) -> NodeSpacing {
        NodeSpacing {
            spacing,
            dense: None,
        }
    }

    pub fn check(&self) -> Result<(), SectionProblem> {
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(SectionProblem::BadOptions(format!(
                "spacing {} mm must be a positive number",
                self.spacing
            )));
        }
        if let Some(d) = self.dense
            && !(d.spacing.is_finite()
                && d.spacing > 0.0
                && d.from_s.is_finite()
                && d.to_s.is_finite()
                && d.from_s < d.to_s)
        {
            return Err(SectionProblem::BadOptions(format!(
                "dense range {}..{} mm at {} mm: needs from < to and a positive spacing",
                d.from_s, d.to_s, d.spacing
            )));
        }
        Ok(())
    }

    /// The node positions within `[from, to]`, in increasing order.
    pub fn positions(&self, (from, to): (f64, f64)) -> Vec<f64> {
        let multiples = |h: f64, lo: f64, hi: f64| {
            let (first, last) = ((lo / h).ceil() as i64, (hi / h).floor() as i64);
            (first..=last).map(move |k| k as f64 * h)
        };
        let mut s: Vec<f64> = multiples(self.spacing, from, to)
            .filter(|&s| {
                self.dense
                    .is_none_or(|d| !(s > d.from_s + SAME_NODE_MM && s < d.to_s - SAME_NODE_MM))
            })
            .collect();
        if let Some(d) = self.dense {
            let (lo, hi) = (d.from_s.max(from), d.to_s.min(to));
            if lo <= hi {
                s.extend(multiples(d.spacing, lo, hi));
            }
        }
        s.sort_by(f64::total_cmp);
        s.dedup_by(|a, b| (*a - *b).abs() < SAME_NODE_MM);
        s
    }
}

/// How nodal normals are found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalMethod {
    /// The paper's: the unit chords to the previous and the next node averaged, turned 90°
    /// towards the outer side. End nodes take the spline tangent.
    AveragedChords,
    /// The spline's own tangent at the node.
    SplineTangent,
}

impl NormalMethod {
    pub fn name(self) -> &'static str {
        match self {
            NormalMethod::AveragedChords => "chords",
            NormalMethod::SplineTangent => "spline",
        }
    }
}

/// Nodes on a curve: `s`, spline parameter, position and outward normal.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveNodes {
    pub s: Vec<f64>,
    pub params: Vec<f64>,
    pub points: Vec<Point2<f64>>,
    pub normals: Vec<Vector2<f64>>,
}

/// Places nodes at `s` (increasing, inside the line's range) and finds their normals.
pub fn place_nodes(line: &SectionLine, s: &[f64], method: NormalMethod) -> CurveNodes {
    let params: Vec<f64> = s.iter().map(|&s| line.param_at_s(s)).collect();
    let points: Vec<Point2<f64>> = params.iter().map(|&t| line.point(t)).collect();
    let side = line.outer_side();
    let n = points.len();
    let normals = (0..n)
        .map(|i| match method {
            NormalMethod::AveragedChords if i > 0 && i + 1 < n => {
                let back = (points[i] - points[i - 1]).normalize();
                let ahead = (points[i + 1] - points[i]).normalize();
                side.normal((back + ahead).normalize())
            }
            _ => line.normal(params[i]),
        })
        .collect();
    CurveNodes {
        s: s.to_vec(),
        params,
        points,
        normals,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_nodes_are_multiples_from_the_origin() {
        let s = NodeSpacing::uniform(2.0).positions((-5.3, 4.0));
        assert_eq!(s, vec![-4.0, -2.0, 0.0, 2.0, 4.0]);
    }

    #[test]
    fn dense_range_replaces_the_coarse_nodes_inside_it() {
        let spacing = NodeSpacing {
            spacing: 2.0,
            dense: Some(DenseRange {
                from_s: -1.0,
                to_s: 2.0,
                spacing: 0.5,
            }),
        };
        let s = spacing.positions((-4.0, 6.0));
        assert_eq!(
            s,
            vec![-4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 4.0, 6.0]
        );
        assert!(spacing.check().is_ok());
        let bad = NodeSpacing {
            spacing: 1.0,
            dense: Some(DenseRange {
                from_s: 3.0,
                to_s: 1.0,
                spacing: 0.5,
            }),
        };
        assert!(bad.check().is_err());
        assert!(NodeSpacing::uniform(0.0).check().is_err());
    }
}
