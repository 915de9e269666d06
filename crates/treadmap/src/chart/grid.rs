//! The chart's node grid and what is known at each node.

use super::section::{SectionFitParams, SectionPole};
use crate::geometry::{Point, Vector};
use serde::{Deserialize, Serialize};

/// Which normal each node gets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalMode {
    /// The 3D surface normal of the node grid, t_u × t_v (SPEC §2).
    #[default]
    Grid,
    /// The normal of the section curve inside its meridian plane (the paper's normal).
    InPlane,
}

impl NormalMode {
    pub fn name(self) -> &'static str {
        match self {
            NormalMode::Grid => "grid",
            NormalMode::InPlane => "in-plane",
        }
    }
}

/// The regular (u, v) grid of nodes. Column `i` is `u = i·du`, row `j` is
/// `v = v_first + j·dv`; nodes are stored row by row (`index = j·n_u + i`), so the map is
/// an image with u across and v up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChartGrid {
    /// Column spacing (mm): the requested spacing rounded so that a whole number of columns
    /// fits the circumference.
    pub du: f64,
    pub dv: f64,
    pub n_u: usize,
    pub n_v: usize,
    /// v of row 0 (mm, negative: towards −z).
    pub v_first: f64,
    /// Length of the centreline loop on the measuring surface (mm); u is periodic with it.
    pub circumference: f64,
}

impl ChartGrid {
    pub fn u(&self, i: usize) -> f64 {
        i as f64 * self.du
    }

    pub fn v(&self, j: usize) -> f64 {
        self.v_first + j as f64 * self.dv
    }

    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.n_u + i
    }

    pub fn len(&self) -> usize {
        self.n_u * self.n_v
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The same chart (circumference, v range) with each spacing finer than `spacing_mm`
    /// raised to it, or as near below it as whole columns and rows allow: `None` when the
    /// grid is that coarse already (within a per mille) or `spacing_mm` is not positive.
    pub fn coarsened(&self, spacing_mm: f64) -> Option<ChartGrid> {
        /// Spacings this close to the one asked for count as it.
        const SAME_SPACING: f64 = 1e-3;
        let finer = |d: f64| d < spacing_mm * (1.0 - SAME_SPACING);
        let positive = spacing_mm.is_finite() && spacing_mm > 0.0;
        if !positive || !(finer(self.du) || finer(self.dv)) || self.n_v < 2 {
            return None;
        }
        let n_u = if finer(self.du) {
            ((self.circumference / spacing_mm).ceil() as usize).max(3)
        } else {
            self.n_u
        };
        let span = (self.n_v - 1) as f64 * self.dv;
        let n_v = if finer(self.dv) {
            ((span / spacing_mm).ceil() as usize + 1).max(2)
        } else {
            self.n_v
        };
        Some(ChartGrid {
            du: self.circumference / n_u as f64,
            dv: span / (n_v - 1) as f64,
            n_u,
            n_v,
            v_first: self.v_first,
            circumference: self.circumference,
        })
    }

    /// Extent of the grid in v (first and last row, mm).
    pub fn v_range(&self) -> (f64, f64) {
        (self.v_first, self.v(self.n_v.saturating_sub(1)))
    }

    /// How many columns either side of a node its u tangent spans, for sections fitted with
    /// `smoothing_mm`.
    ///
    /// Each column's section is fitted on its own, so neighbouring columns differ by the
    /// fits' noise, and a tangent over the next columns tilts the normal by that noise over
    /// 2·du. A ray 30 mm long then slides along a lug wall by 30 times the tilt: with a
    /// 0.2 mm scan that was most of the error on the walls (map RMS 0.33 mm unloaded,
    /// against 0.14 mm from a noise-free scan). The tilt falls as 1/reach, and spanning
    /// twice the smoothing length either side makes it smaller than the tilt the fit
    /// leaves along the sections (`normals_of_a_noisy_scan_…` in the chart's tests). The
    /// hoop's own curvature costs nothing: a central chord of a circle is parallel to its
    /// tangent.
    pub fn u_tangent_reach(&self, smoothing_mm: f64) -> usize {
        /// Half-span of the u tangent in section smoothing lengths.
        const SPAN_PER_SMOOTHING: f64 = 2.0;
        if self.du > 0.0 && smoothing_mm.is_finite() {
            ((SPAN_PER_SMOOTHING * smoothing_mm / self.du).round() as usize)
                .clamp(1, (self.n_u / 4).max(1))
        } else {
            1
        }
    }
}

/// What the chart knows at a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum NodeStatus {
    /// Surface data around the node.
    Valid = 0,
    /// In a small gap of the data, bridged by the smooth fit.
    Bridged = 1,
    /// No surface here (outside the data, or in a hole larger than the bridging limit).
    NoSurface = 2,
}

impl NodeStatus {
    pub fn has_surface(self) -> bool {
        self != NodeStatus::NoSurface
    }
}

/// Node positions, normals and status on a grid, in the wheel frame. Reused frame after frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChartNodes {
    pub positions: Vec<Point>,
    /// Unit normals from the inner towards the outer surface.
    pub normals: Vec<Vector>,
    pub status: Vec<NodeStatus>,
    /// RMS residual of the section fit near the node (mm; NaN without data).
    pub residual_mm: Vec<f32>,
}

impl ChartNodes {
    /// Resizes for `n` nodes, all without surface.
    pub fn reset(&mut self, n: usize) {
        self.positions.clear();
        self.positions.resize(n, Point::origin());
        self.normals.clear();
        self.normals.resize(n, Vector::zeros());
        self.status.clear();
        self.status.resize(n, NodeStatus::NoSurface);
        self.residual_mm.clear();
        self.residual_mm.resize(n, f32::NAN);
    }

    pub fn count(&self, status: NodeStatus) -> usize {
        self.status.iter().filter(|&&s| s == status).count()
    }
}

/// How the chart is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChartParams {
    /// Requested node spacing along u and v (mm).
    pub du: f64,
    pub dv: f64,
    pub normal_mode: NormalMode,
    /// Arc lengths are measured on the surface this far outside the inner surface (mm).
    pub neutral_offset_mm: f64,
    pub section: SectionFitParams,
    /// Spacing of the sections that trace the centreline (mm along it).
    pub centreline_spacing_mm: f64,
    /// Half thickness of a cloud's section slab (mm).
    pub slab_half_width_mm: f64,
}

impl ChartParams {
    /// Settings for a reference mesh: nearly noise-free, dense, complete.
    pub fn for_reference_mesh() -> ChartParams {
        ChartParams {
            du: 1.0,
            dv: 1.0,
            normal_mode: NormalMode::Grid,
            neutral_offset_mm: 0.0,
            section: SectionFitParams {
                knot_spacing_mm: 1.0,
                // A clean reference mesh is the surface we have: smoothing it only rounds its
                // features (a 2 mm smoothing moves a point 12 mm from a shoulder kink by
                // 1e-3 mm); 1 mm keeps the fit on the mesh and still irons out facets. A
                // noisy scan gets more: see `BakeParams::noise_adaptive_smoothing`.
                smoothing_mm: 1.0,
                robust_rounds: 1,
                // Clean meshes have residuals of their own approximation near sharp
                // features (~0.1 mm at a shoulder kink); only real spikes are rejected.
                min_sigma_mm: 0.1,
                coverage_bin_mm: 0.5,
                gap_flag_mm: 1.5,
                max_gap_mm: 5.0,
                min_points: 8,
            },
            centreline_spacing_mm: 5.0,
            slab_half_width_mm: 0.5,
        }
    }

    /// Settings for a measured cloud (σ 0.2–0.5 mm, outliers, holes): more smoothing, a
    /// thicker slab, more reweighting.
    pub fn for_noisy_cloud() -> ChartParams {
        let mut p = ChartParams::for_reference_mesh();
        p.section.knot_spacing_mm = 2.0;
        p.section.smoothing_mm = 6.0;
        p.section.robust_rounds = 3;
        p.section.min_sigma_mm = 0.05;
        p.section.coverage_bin_mm = 0.5;
        p.section.gap_flag_mm = 2.0;
        p.section.max_gap_mm = 5.0;
        p.section.min_points = 20;
        p.slab_half_width_mm = 1.0;
        p
    }
}

/// Serialises NaN (unknown) as `null`: JSON has no NaN.
pub mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
        if value.is_finite() {
            s.serialize_f64(*value)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// A tag located in the chart.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TagChartPosition {
    pub id: u32,
    pub u: f64,
    /// Arc length from the centreline to the tag's foot point on the surface (mm; NaN when
    /// the tag's section could not be fitted).
    #[serde(with = "nan_as_null")]
    pub v: f64,
    /// Signed distance of the tag centre from the inner surface (mm, positive into the
    /// rubber, negative into the cavity).
    #[serde(with = "nan_as_null")]
    pub normal_offset_mm: f64,
    /// Whether the tag defined the centreline (false: rejected by the frame fit).
    pub used: bool,
    /// The tag centre in the wheel frame (mm): where `apply` expects the tag of an
    /// undeformed tyre, and the centreline height the chart follows.
    pub position: [f64; 3],
}

/// A tag seen on a surface whose chart coordinates are known (from the map): the anchors
/// of the centreline and of u in `apply`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TagAnchor {
    pub id: u32,
    pub u: f64,
    pub v: f64,
    /// Tag centre in the wheel frame (mm).
    pub position: Point,
}

/// The chart of a reference inner surface.
#[derive(Clone, Debug)]
pub struct Chart {
    pub grid: ChartGrid,
    pub nodes: ChartNodes,
    pub tags: Vec<TagChartPosition>,
    pub pole: SectionPole,
    pub params: ChartParams,
    /// Angle about the axle of each column's meridian section (rad).
    pub station_angles: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_coarsened_keeps_its_circumference_and_v_range() {
        let fine = ChartGrid {
            du: 2513.3 / 2513.0,
            dv: 1.0,
            n_u: 2513,
            n_v: 301,
            v_first: -150.0,
            circumference: 2513.3,
        };
        let coarse = fine.coarsened(2.0).expect("coarser");
        assert_eq!((coarse.n_u, coarse.n_v), (1257, 151));
        assert!((coarse.du * coarse.n_u as f64 - fine.circumference).abs() < 1e-9);
        assert!(coarse.du <= 2.0 && coarse.dv <= 2.0);
        assert_eq!(coarse.v_range(), fine.v_range());
        // Already that coarse, or no spacing asked for: nothing to do.
        assert_eq!(coarse.coarsened(2.0), None);
        assert_eq!(fine.coarsened(0.0), None);
        assert_eq!(fine.coarsened(f64::NAN), None);
        assert_eq!(fine.coarsened(1.0005), None);
    }
}
