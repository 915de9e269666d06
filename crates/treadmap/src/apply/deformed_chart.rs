//! The chart found again on one frame's smoothed surface: the centreline (the surface in the
//! centre plane z = 0), its arc length anchored at every visible tag, meridian sections at the
//! map's stations `u_i`, arc length along each section, nodes at the map's `v_j`, and 3D
//! normals from the node grid.
//!
//! Frames: everything here is in the view frame (wheel frame turned about the axle), except
//! the nodes, which are written straight into the output frame
//! ([`DeformedChart::output_from_view`]): the per-frame hot path then touches each node once.

use super::node_buffers::{NodeBuffers, NodeSlices};
use crate::apply::polar_profile::PolarProfile;
use crate::apply::surface_grid::{
    GridColumn, SurfaceGrid, catmull_rom_derivative_weights, catmull_rom_weights, weighted_sum,
};
use crate::geometry::{Point, Vector};
use nalgebra::Isometry3;
use rayon::prelude::*;
use std::sync::Mutex;

/// Samples per grid cell when integrating arc lengths: chords of half a cell (1 mm), each
/// corrected for the curvature through its neighbours, leave well under 1e-4 mm per chord on
/// the tightest bends a loaded tyre makes (R ≈ 20 mm).
const SAMPLES_PER_CELL: usize = 2;

/// Half the baseline of the centreline's slope (mm along it): long enough that the smoothed
/// surface's noise does not turn the sections, short against the ~20 mm over which a contact
/// edge bends the centreline.
const TILT_BASELINE_MM: f64 = 5.0;

/// The map's node grid (what the chart must reproduce).
#[derive(Clone, Debug, PartialEq)]
pub struct NodeGrid {
    /// Station spacing along u (mm).
    pub du: f64,
    /// Node spacing along v (mm).
    pub dv: f64,
    /// Stations around the whole tyre (`u_i = i · du`, i < `stations`).
    pub stations: usize,
    /// v of node column 0 (mm); columns `v_j = v_start + j · dv`.
    pub v_start: f64,
    pub columns: usize,
    /// Circumference of the inner centreline of the reference (mm).
    pub circumference: f64,
    /// Depth of the surface on which arc lengths are measured, outside the inner surface (mm);
    /// 0 measures on the inner surface itself.
    pub neutral_offset: f64,
}

/// The thickness each node is offset by along its normal: the map's, station-major (row `i`
/// holds map station `i`'s `columns` values, NaN where the map has none), or one constant.
/// A node without a finite thickness is not part of the estimate.
#[derive(Clone, Copy, Debug)]
pub struct NodeOffset<'a> {
    pub by_station: &'a [f32],
    pub constant: Option<f32>,
}

impl<'a> NodeOffset<'a> {
    /// Map station `station`'s row of `columns` nodes.
    pub(super) fn row(&self, station: usize, columns: usize) -> RowOffset<'a> {
        let first = station * columns;
        RowOffset {
            thickness: self.by_station.get(first..first + columns).unwrap_or(&[]),
            constant: self.constant,
        }
    }
}

/// A tag seen in this frame: its map coordinate `u` and polar angle in the view frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TagAnchor {
    pub id: u32,
    pub u: f64,
    pub theta: f64,
}

/// Why the chart could not be found in a frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ChartError {
    #[error(
        "the measured surface does not cover the centreline anywhere (is the cloud the inner liner of this tyre?)"
    )]
    NoCentreline,
    #[error("no visible tag lies on the measured centreline")]
    NoAnchor,
}

/// Nodes of the map grid found on this frame's surface.
#[derive(Clone, Debug, Default)]
pub struct DeformedChart {
    /// Map station index of each row of nodes.
    pub station_index: Vec<usize>,
    /// θ (view frame) of each station's meridian plane.
    pub station_theta: Vec<f64>,
    /// Height (z) of each station's centreline point, where v = 0.
    pub station_height: Vec<f64>,
    /// Arc length of each station's centreline point along the deformed centreline (mm,
    /// from the start of the run; on the neutral surface when the map has one).
    pub station_s: Vec<f64>,
    /// The nodes, `station_index.len() × columns`, row-major, in the output frame. Only
    /// valid nodes are written: the others keep whatever an earlier frame left there.
    pub nodes: NodeBuffers,
    /// Valid nodes, and of those the bridged ones and the ones beyond a hole, in the last
    /// fit.
    pub nodes_valid: usize,
    pub nodes_bridged: usize,
    pub nodes_beyond_holes: usize,
    /// Where the nodes are wanted: `output_from_view` (identity keeps the view frame).
    pub output_from_view: Isometry3<f64>,
    /// Tags that anchored the arc length.
    pub anchors_used: usize,
    /// Whether the nodes are offset later, by [`super::row_strain::RowStrain::apply`]
    /// after it moved them: the sections then leave `outer` as it was.
    pub outer_by_rows: bool,
    centre_theta: Vec<f64>,
    centre_s: Vec<f64>,
    centre_points: Vec<[f64; 2]>,
    centre_rho: Vec<f64>,
    /// How far each section turns with the deformed centreline, about the line through its
    /// centreline point along the axle: 0 (default) keeps the meridian plane through the
    /// axle, as the map was baked; −1 cuts perpendicular to the deformed centreline; positive
    /// values turn the other way. On the synthetic agri tyre (deep, round crown) +0.4 took
    /// most of the loaded error at the shoulders away (long-cleat:30 RMS 0.71 → 0.57 mm,
    /// plate:30 0.64 → 0.49 mm) but cost the flatter suv 0.01–0.04 mm: how the sections of a
    /// loaded tyre turn is its own mechanics, so it is a setting, not a default. Each side
    /// of the centreline may turn by its own amount ([`SectionTurn`]).
    pub section_turn: SectionTurn,
    /// Per station: the sine of the turn of the deformed centreline against the reference
    /// circle.
    station_tilt: Vec<f64>,
    /// Per station: the centreline point's distance from the axle (mm).
    pub station_rho: Vec<f64>,
    anchors: Vec<(f64, f64)>,
    phi_samples: PhiSamples,
    scratch: Vec<SectionScratch>,
}

/// φ, cos φ, sin φ and the profile radius at the section sample angles `k · step`, shared by
/// every section of every frame.
#[derive(Clone, Debug, Default)]
struct PhiSamples {
    step: f64,
    /// Index of φ = 0.
    zero: usize,
    phi: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
    radius: Vec<f64>,
    /// Per frame: the grid column left of each sample (`usize::MAX` outside the grid) and
    /// the Catmull–Rom weights of the four columns around it.
    column: Vec<usize>,
    weights: Vec<[f64; 4]>,
    /// Per frame: the samples inside the grid.
    first: usize,
    end: usize,
}

/// The Catmull–Rom stencil between grid cells `c` and `c + 1` of a column: a missing outer
/// neighbour of a surface cell is replaced by linear extrapolation (as
/// [`catmull_rom_with_holes`] does), holes themselves stay NaN. Built per sample: a padded
/// copy of every column (32 bytes a cell, twice per section) cost more than the sums it fed.
#[inline(always)]
fn stencil(column: &[f64], c: usize) -> [f64; 4] {
    let (p1, p2) = (column[c], column[c + 1]);
    let p0 = if c > 0 { column[c - 1] } else { f64::NAN };
    let p3 = column.get(c + 2).copied().unwrap_or(f64::NAN);
    [
        if p0.is_finite() { p0 } else { 2.0 * p1 - p2 },
        p1,
        p2,
        if p3.is_finite() { p3 } else { 2.0 * p2 - p1 },
    ]
}

impl PhiSamples {
    /// Column weights of every sample for this frame's grid.
    fn prepare_frame(&mut self, phi_start: f64, phi_step: f64, cols: usize) {
        self.column.clear();
        self.weights.clear();
        self.first = usize::MAX;
        self.end = 0;
        for (k, &phi) in self.phi.iter().enumerate() {
            let c = (phi - phi_start) / phi_step - 0.5;
            if c >= 0.0 && (c as usize) + 1 < cols {
                self.column.push(c as usize);
                self.weights
                    .push(catmull_rom_weights(c - (c as usize) as f64));
                self.first = self.first.min(k);
                self.end = k + 1;
            } else {
                self.column.push(usize::MAX);
                self.weights.push([0.0; 4]);
            }
        }
    }

    fn prepare(&mut self, profile: &PolarProfile, step: f64) {
        if self.step == step && !self.phi.is_empty() {
            return;
        }
        self.step = step;
        let below = (-profile.phi_start / step).floor().max(0.0) as usize;
        let above = (profile.phi_end() / step).floor().max(0.0) as usize;
        self.zero = below;
        self.phi.clear();
        self.phi
            .extend((0..=below + above).map(|k| (k as f64 - below as f64) * step));
        self.cos.clear();
        self.cos.extend(self.phi.iter().map(|p| p.cos()));
        self.sin.clear();
        self.sin.extend(self.phi.iter().map(|p| p.sin()));
        self.radius.clear();
        self.radius.extend(
            self.phi
                .iter()
                .map(|&p| profile.radius_at(p).unwrap_or(f64::NAN)),
        );
    }
}

/// Buffers one worker reuses for every section of every frame.
#[derive(Clone, Debug, Default)]
struct SectionScratch {
    column: GridColumn,
    /// Per sample: meridian-plane point, distance from the section centre, its θ derivative.
    curve: Vec<[f64; 2]>,
    distance: Vec<f64>,
    distance_d_theta: Vec<f64>,
    /// Per sample: the distance of the smoothed offset the slopes come from (the positions'
    /// `distance` has the smoothing's bias taken out: [`SurfaceGrid::position`]).
    slope_distance: Vec<f64>,
    /// Per sample: the distances before the section's turn (what a hole is bridged in).
    untilted: Vec<f64>,
    untilted_slope: Vec<f64>,
    /// Per sample: inside a hole the run was carried over (no node is placed there).
    hole: Vec<bool>,
    padded_distance: Vec<f64>,
    padded_slope_distance: Vec<f64>,
    padded_distance_d_theta: Vec<f64>,
    length: Vec<f64>,
}

/// Cumulative lengths along a polyline of 2D points, optionally measured on the curve offset
/// by `offset` to the right of the direction of travel (outward, for the counter-clockwise
/// curves here).
fn cumulative_length(points: &[[f64; 2]], offset: f64, out: &mut Vec<f64>) {
    out.clear();
    let n = points.len();
    if n == 0 {
        return;
    }
    let shifted = |k: usize| -> [f64; 2] {
        if offset == 0.0 || n < 2 {
            return points[k];
        }
        let a = points[k.saturating_sub(1)];
        let b = points[(k + 1).min(n - 1)];
        let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
        let len = (tx * tx + ty * ty).sqrt().max(f64::MIN_POSITIVE);
        [
            points[k][0] + offset * ty / len,
            points[k][1] - offset * tx / len,
        ]
    };
    // Arc length of each chord from the circle through its end points and a neighbour: for a
    // chord c on a circle of curvature κ the arc is c·(1 + κ²c²/24) to fourth order.
    let mut total = 0.0;
    out.push(0.0);
    let mut prev = shifted(0);
    let mut here = if n > 1 { shifted(1) } else { prev };
    // Each chord's length is the next step's `chord`: one square root fewer per sample.
    let mut chord = ((here[0] - prev[0]).powi(2) + (here[1] - prev[1]).powi(2)).sqrt();
    for k in 1..n {
        let next = if k + 1 < n { shifted(k + 1) } else { here };
        // Curvature at `here` from the three points (twice the triangle area over the product
        // of the sides); zero at the ends.
        let (ax, ay) = (here[0] - prev[0], here[1] - prev[1]);
        let (bx, by) = (next[0] - here[0], next[1] - here[1]);
        let (cx, cy) = (next[0] - prev[0], next[1] - prev[1]);
        let b = (bx * bx + by * by).sqrt();
        let c = (cx * cx + cy * cy).sqrt();
        let curvature = if k + 1 < n && b > 0.0 && c > 0.0 && chord > 0.0 {
            2.0 * (ax * by - ay * bx).abs() / (chord * b * c)
        } else {
            0.0
        };
        total += chord * (1.0 + curvature * curvature * chord * chord / 24.0);
        out.push(total);
        prev = here;
        here = next;
        chord = b;
    }
}

/// Arc length along `curve` (cumulative `length`) where its z crosses `height`, searched
/// outwards from sample `start`; `None` if it never does.
fn crossing_length(curve: &[[f64; 2]], length: &[f64], start: usize, height: f64) -> Option<f64> {
    let crosses = |k: usize| {
        let (a, b) = (curve[k][1], curve[k + 1][1]);
        ((a - height) * (b - height) <= 0.0 && a != b).then(|| {
            let t = (height - a) / (b - a);
            length[k] + t * (length[k + 1] - length[k])
        })
    };
    let n = curve.len();
    for d in 0..n {
        if start + d + 1 < n
            && let Some(v) = crosses(start + d)
        {
            return Some(v);
        }
        if d < start
            && let Some(v) = crosses(start - d - 1)
        {
            return Some(v);
        }
    }
    None
}

/// Linear interpolation of `ys` at `x` over increasing `xs` (clamped).
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let k = xs.partition_point(|&v| v < x).clamp(1, xs.len() - 1);
    let (x0, x1) = (xs[k - 1], xs[k]);
    let t = if x1 > x0 {
        ((x - x0) / (x1 - x0)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ys[k - 1] + t * (ys[k] - ys[k - 1])
}

/// u ↔ centreline arc length s: piecewise linear through the anchors (so stretch between two
/// tags is spread between them and cannot accumulate), slope 1 beyond the outermost tags.
fn piecewise(anchors: &[(f64, f64)], x: f64, from: usize) -> f64 {
    let to = 1 - from;
    let n = anchors.len();
    let key = |k: usize| {
        if from == 0 {
            anchors[k].0
        } else {
            anchors[k].1
        }
    };
    let val = |k: usize| if to == 0 { anchors[k].0 } else { anchors[k].1 };
    if n == 1 || x <= key(0) {
        return val(0) + (x - key(0));
    }
    if x >= key(n - 1) {
        return val(n - 1) + (x - key(n - 1));
    }
    let k = (1..n).find(|&k| key(k) >= x).unwrap_or(n - 1);
    let t = (x - key(k - 1)) / (key(k) - key(k - 1));
    val(k - 1) + t * (val(k) - val(k - 1))
}

impl DeformedChart {
    /// Finds the map's nodes on `grid` and offsets them by `offset`. `anchors` are the
    /// visible tags (any order); `centre_height(u)` is the height (view-frame z) of the
    /// centreline, v = 0, at station u.
    pub fn fit(
        &mut self,
        grid: &SurfaceGrid,
        profile: &PolarProfile,
        nodes: &NodeGrid,
        anchors: &[TagAnchor],
        centre_height: &(dyn Fn(f64) -> f64 + Sync),
        offset: NodeOffset,
    ) -> Result<(), ChartError> {
        let shape = grid.shape.ok_or(ChartError::NoCentreline)?;
        self.station_index.clear();
        self.station_theta.clear();
        let r0 = profile.radius_at(0.0).ok_or(ChartError::NoCentreline)?;

        // Centreline: φ = 0, from the first to the last θ where the surface covers it. Holes
        // on the centreline (a missed patch, a tag's own glare) are bridged by linear
        // interpolation of the radial offset: the arc length runs on, and the tag anchors on
        // both sides keep its error from spreading. The sections there keep the hole but
        // are carried over it (`Section::surface_run`).
        let step = shape.theta_step / SAMPLES_PER_CELL as f64;
        let samples = shape.rows * SAMPLES_PER_CELL;
        let theta_at = |k: usize| shape.theta_start + (k as f64 + 0.5) * step;
        let offsets: Vec<Option<f64>> = (0..samples)
            .map(|k| grid.position_at(theta_at(k), 0.0))
            .collect();
        let start = offsets
            .iter()
            .position(Option::is_some)
            .ok_or(ChartError::NoCentreline)?;
        let end = offsets
            .iter()
            .rposition(Option::is_some)
            .ok_or(ChartError::NoCentreline)?
            + 1;
        if end - start < 2 {
            return Err(ChartError::NoCentreline);
        }
        self.centre_theta.clear();
        self.centre_points.clear();
        let mut previous = start;
        for k in start..end {
            let theta = theta_at(k);
            let w = match offsets[k] {
                Some(w) => {
                    previous = k;
                    w
                }
                None => {
                    let next = (k + 1..end)
                        .find(|&m| offsets[m].is_some())
                        .expect("the run ends on a covered sample");
                    let (a, b) = (
                        offsets[previous].expect("covered"),
                        offsets[next].expect("covered"),
                    );
                    let t = (k - previous) as f64 / (next - previous) as f64;
                    a + (b - a) * t
                }
            };
            let rho = profile.centre_rho + r0 + w;
            self.centre_theta.push(theta);
            self.centre_points
                .push([rho * theta.cos(), rho * theta.sin()]);
        }
        cumulative_length(
            &self.centre_points,
            nodes.neutral_offset,
            &mut self.centre_s,
        );

        // Anchors on the run, in θ order, with u unwrapped to increase with θ.
        let (lo, hi) = (
            self.centre_theta[0],
            *self.centre_theta.last().expect("run"),
        );
        self.anchors.clear();
        self.anchors.extend(
            anchors
                .iter()
                .filter(|a| lo <= a.theta && a.theta <= hi)
                .map(|a| {
                    (
                        interpolate(&self.centre_theta, &self.centre_s, a.theta),
                        a.u,
                    )
                }),
        );
        self.anchors.sort_by(|x, y| x.0.total_cmp(&y.0));
        for k in 1..self.anchors.len() {
            while self.anchors[k].1 <= self.anchors[k - 1].1 {
                self.anchors[k].1 += nodes.circumference;
            }
        }
        if self.anchors.is_empty() {
            return Err(ChartError::NoAnchor);
        }
        self.anchors_used = self.anchors.len();
        let s_last = *self.centre_s.last().expect("run");
        let u_lo = piecewise(&self.anchors, 0.0, 0);
        let u_hi = piecewise(&self.anchors, s_last, 0);
        self.station_height.clear();
        self.station_s.clear();
        self.station_tilt.clear();
        self.station_rho.clear();
        self.centre_rho.clear();
        self.centre_rho
            .extend(self.centre_points.iter().map(|p| p[0].hypot(p[1])));
        for i in (u_lo / nodes.du).ceil() as i64..=(u_hi / nodes.du).floor() as i64 {
            let u = i as f64 * nodes.du;
            let s = piecewise(&self.anchors, u, 1);
            let theta = interpolate(&self.centre_s, &self.centre_theta, s);
            self.station_theta.push(theta);
            self.station_s.push(s);
            let rho = interpolate(&self.centre_theta, &self.centre_rho, theta);
            let h = TILT_BASELINE_MM / rho.max(1.0);
            let (a, b) = (
                (theta - h).max(self.centre_theta[0]),
                (theta + h).min(*self.centre_theta.last().expect("run")),
            );
            let slope = if b > a {
                (interpolate(&self.centre_theta, &self.centre_rho, b)
                    - interpolate(&self.centre_theta, &self.centre_rho, a))
                    / (b - a)
            } else {
                0.0
            };
            self.station_tilt
                .push(slope / (rho * rho + slope * slope).sqrt());
            self.station_rho.push(rho);
            self.station_index
                .push(i.rem_euclid(nodes.stations as i64) as usize);
            self.station_height.push(centre_height(u));
        }

        // Sections, in parallel over stations with per-worker scratch.
        self.phi_samples
            .prepare(profile, shape.phi_step / SAMPLES_PER_CELL as f64);
        self.phi_samples
            .prepare_frame(shape.phi_start, shape.phi_step, shape.cols);
        let columns = nodes.columns;
        let rows = self.station_index.len();
        // Resized, not cleared: each section marks its own row invalid before filling it, and
        // clearing 236 000 nodes of 85 bytes every frame was a tenth of the frame.
        let n = rows * columns;
        self.nodes.resize(n);
        let thetas = &self.station_theta;
        let heights = &self.station_height;
        let tilts = &self.station_tilt;
        let section_turn = self.section_turn;
        let station_rhos = &self.station_rho;
        let station_index = &self.station_index;
        let phi_samples = &self.phi_samples;
        let to_output = OutputTransform::new(&self.output_from_view);
        let outer_by_rows = self.outer_by_rows;
        // Small tasks, so that a core another process holds for a while does not hold the
        // frame up; each task borrows a worker's scratch from the pool.
        let pool = Mutex::new(std::mem::take(&mut self.scratch));
        let chunk = STATIONS_PER_TASK * columns;
        let counts = self
            .nodes
            .par_chunks_mut(chunk)
            .enumerate()
            .map(|(task, mut run)| {
                let mut scratch = pool
                    .lock()
                    .unwrap_or_else(|poisoned| poisoned.into_inner())
                    .pop()
                    .unwrap_or_default();
                let mut counts = NodeCounts::default();
                for k in 0..run.len() / columns {
                    let range = k * columns..(k + 1) * columns;
                    let station = task * STATIONS_PER_TASK + k;
                    let section = Section {
                        grid,
                        profile,
                        phi_samples,
                        theta: thetas[station],
                        height: heights[station],
                        tilt: SideTilt::of(tilts[station], section_turn),
                        centre_rho: station_rhos[station],
                        to_output: &to_output,
                        write_outer: !outer_by_rows,
                    };
                    let offset = offset.row(station_index[station], columns);
                    counts += section.fit(nodes, &mut scratch, &offset, run.range(range));
                }
                pool.lock()
                    .unwrap_or_else(|poisoned| poisoned.into_inner())
                    .push(scratch);
                counts
            })
            .reduce(NodeCounts::default, |mut a, b| {
                a += b;
                a
            });
        self.scratch = pool
            .into_inner()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        self.nodes_valid = counts.valid;
        self.nodes_bridged = counts.bridged;
        self.nodes_beyond_holes = counts.beyond_hole;
        Ok(())
    }
}

/// One meridian section of the frame's surface.
struct Section<'a> {
    grid: &'a SurfaceGrid,
    profile: &'a PolarProfile,
    phi_samples: &'a PhiSamples,
    theta: f64,
    /// z of the centreline (v = 0) in this section.
    height: f64,
    /// Sine of the section's turn about the centreline point, against the meridian, on
    /// each side of the centreline.
    tilt: SideTilt,
    /// Distance of the centreline point from the axle (mm).
    centre_rho: f64,
    to_output: &'a OutputTransform,
    /// Whether to write the outer points (not when the rows move the nodes afterwards).
    write_outer: bool,
}

/// How far the sections turn with the deformed centreline ([`DeformedChart::section_turn`]),
/// on each side of it: `minus_v` for v < 0, `plus_v` for v > 0 (v grows along the axle).
///
/// One turn for the whole section is the default. A load off the centre (a cleat under one
/// shoulder) turns the two halves differently: on the synthetic agri tyre under a cleat
/// 60 mm off the centre, +0.75 on the far side and −0.06 on the cleat's side (fitted to that
/// load's measured outside) take the map method's RMS against the truth from 0.545 mm at the
/// tyre's one turn (+0.42) to 0.439 mm. The section is then two half-planes meeting at the
/// centreline point.
///
/// In JSON a uniform turn is a number, as it was before the sides could differ, and one
/// that differs by side is `{"minus_v": …, "plus_v": …}`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SectionTurn {
    pub minus_v: f64,
    pub plus_v: f64,
}

impl SectionTurn {
    /// The whole section turned by `turn`.
    pub const fn uniform(turn: f64) -> SectionTurn {
        SectionTurn {
            minus_v: turn,
            plus_v: turn,
        }
    }

    /// Both sides turn alike.
    pub fn is_uniform(&self) -> bool {
        self.minus_v == self.plus_v
    }

    /// As `treadmap apply --section-turn` takes it: `T`, or `MINUS_V,PLUS_V`.
    pub fn to_arg(&self) -> String {
        if self.is_uniform() {
            format!("{:.2}", self.minus_v)
        } else {
            format!("{:.2},{:.2}", self.minus_v, self.plus_v)
        }
    }
}

impl serde::Serialize for SectionTurn {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        if self.is_uniform() {
            return serializer.serialize_f64(self.minus_v);
        }
        let mut sides = serializer.serialize_struct("SectionTurn", 2)?;
        sides.serialize_field("minus_v", &self.minus_v)?;
        sides.serialize_field("plus_v", &self.plus_v)?;
        sides.end()
    }
}

impl std::fmt::Display for SectionTurn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_uniform() {
            write!(f, "{:+.2}", self.minus_v)
        } else {
            write!(
                f,
                "{:+.2} (v < 0), {:+.2} (v > 0)",
                self.minus_v, self.plus_v
            )
        }
    }
}

/// A section's turn on each side of the centreline: the sine of the turn and 1 / its cosine.
#[derive(Clone, Copy, Debug)]
struct SideTilt {
    minus_v: (f64, f64),
    plus_v: (f64, f64),
}

impl SideTilt {
    /// `centreline`: the sine of the deformed centreline's turn against the reference circle.
    fn of(centreline: f64, turn: SectionTurn) -> SideTilt {
        let side = |t: f64| {
            let tilt = t * centreline;
            (tilt, 1.0 / (1.0 - tilt * tilt).max(0.0).sqrt().max(1e-6))
        };
        SideTilt {
            minus_v: side(turn.minus_v),
            plus_v: side(turn.plus_v),
        }
    }

    /// The tilt and 1 / cos of it on the side of `sin_phi` (the sample's side of the
    /// centreline, v > 0 where positive).
    #[inline(always)]
    fn at(&self, sin_phi: f64) -> (f64, f64) {
        if sin_phi > 0.0 {
            self.plus_v
        } else {
            self.minus_v
        }
    }
}

/// `output_from_view` as a 3 × 4 matrix: a quaternion costs twice the flops per node.
struct OutputTransform {
    m: [[f64; 4]; 3],
}

impl OutputTransform {
    fn new(output_from_view: &Isometry3<f64>) -> Self {
        let h = output_from_view.to_homogeneous();
        OutputTransform {
            m: std::array::from_fn(|r| std::array::from_fn(|c| h[(r, c)])),
        }
    }

    #[inline(always)]
    fn point(&self, p: &Point) -> Point {
        let m = &self.m;
        Point::new(
            m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z + m[0][3],
            m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z + m[1][3],
            m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z + m[2][3],
        )
    }

    #[inline(always)]
    fn vector(&self, v: &Vector) -> Vector {
        let m = &self.m;
        Vector::new(
            m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
            m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
        )
    }
}

impl Section<'_> {
    /// The distance from the section centre after the section's turn, and the sample's point
    /// in the section plane, from the meridian's distance `d0` and its θ derivative at sample
    /// `k`.
    #[inline(always)]
    fn sample_point(&self, k: usize, d0: f64, d_theta: f64) -> (f64, [f64; 2]) {
        let samples = self.phi_samples;
        let (tilt, inv_cos_tilt) = self.tilt.at(samples.sin[k]);
        // The tilted plane meets the circle of the sample's radius a little off the
        // meridian: first order in that turn.
        let d = if tilt == 0.0 {
            d0
        } else {
            let rho0 = self.profile.centre_rho + d0 * samples.cos[k];
            let turn = -tilt * (self.centre_rho - rho0) / rho0;
            d0 + turn * d_theta
        };
        let rho = self.profile.centre_rho + d * samples.cos[k];
        // In-plane coordinates: the radial offset from the centreline point runs along the
        // tilted plane, 1/cos longer.
        (
            d,
            [
                self.centre_rho - (self.centre_rho - rho) * inv_cos_tilt,
                d * samples.sin[k],
            ],
        )
    }

    /// The run of samples (indices into the scratch's samples, inclusive) that holds the
    /// centreline sample `zero`: surface on both sides, carried over holes of up to
    /// [`MAX_SECTION_HOLE_MM`] between surface (the samples in them bridged and marked in
    /// `scratch.hole`). `None` when the centreline sample is in a hole that cannot be crossed.
    ///
    /// Without the bridges a hole in the cloud took every node beyond it along the section
    /// with it, and a hole on the centreline the whole section.
    fn surface_run(&self, scratch: &mut SectionScratch, zero: usize) -> Option<SurfaceRun> {
        let count = scratch.distance.len();
        scratch.hole.clear();
        scratch.hole.resize(count, false);
        let surface = |s: &SectionScratch, i: usize| s.distance[i].is_finite();
        let before = |s: &SectionScratch, i: usize| (0..i).rev().find(|&k| surface(s, k));
        let after = |s: &SectionScratch, i: usize| (i + 1..count).find(|&k| surface(s, k));
        // The ends of the unbroken surface through sample `i`.
        let down = |s: &SectionScratch, mut i: usize| {
            while i > 0 && surface(s, i - 1) {
                i -= 1;
            }
            i
        };
        let up = |s: &SectionScratch, mut i: usize| {
            while i + 1 < count && surface(s, i + 1) {
                i += 1;
            }
            i
        };
        let unbroken = surface(scratch, zero).then(|| (down(scratch, zero), up(scratch, zero)));
        let (mut lo, mut hi) = match unbroken {
            Some(run) => run,
            None => {
                let (a, b) = (before(scratch, zero)?, after(scratch, zero)?);
                if !self.bridge(scratch, a, b) {
                    return None;
                }
                (a, b)
            }
        };
        loop {
            lo = down(scratch, lo);
            match before(scratch, lo) {
                Some(a) if self.bridge(scratch, a, lo) => lo = a,
                _ => break,
            }
        }
        loop {
            hi = up(scratch, hi);
            match after(scratch, hi) {
                Some(b) if self.bridge(scratch, hi, b) => hi = b,
                _ => break,
            }
        }
        Some(SurfaceRun { lo, hi, unbroken })
    }

    /// Bridges the hole between surface samples `a` < `b` for the arc length: the offset from
    /// the reference profile and its θ derivative linear between them, as the centreline's
    /// holes are. `false` (nothing changed) when the hole spans more than
    /// [`MAX_SECTION_HOLE_MM`].
    fn bridge(&self, scratch: &mut SectionScratch, a: usize, b: usize) -> bool {
        let (pa, pb) = (scratch.curve[a], scratch.curve[b]);
        if (pb[0] - pa[0]).hypot(pb[1] - pa[1]) > MAX_SECTION_HOLE_MM {
            return false;
        }
        let samples = self.phi_samples;
        let first = samples.first;
        let offset = |s: &SectionScratch, i: usize| s.untilted[i] - samples.radius[first + i];
        let slope_offset =
            |s: &SectionScratch, i: usize| s.untilted_slope[i] - samples.radius[first + i];
        let (wa, wb) = (offset(scratch, a), offset(scratch, b));
        let (sa, sb) = (slope_offset(scratch, a), slope_offset(scratch, b));
        let (qa, qb) = (scratch.distance_d_theta[a], scratch.distance_d_theta[b]);
        for i in a + 1..b {
            let t = (i - a) as f64 / (b - a) as f64;
            let k = first + i;
            let d0 = samples.radius[k] + wa + (wb - wa) * t;
            let d0_slope = samples.radius[k] + sa + (sb - sa) * t;
            let d_theta = qa + (qb - qa) * t;
            let (d, point) = self.sample_point(k, d0, d_theta);
            scratch.distance[i] = d;
            scratch.untilted[i] = d0;
            scratch.slope_distance[i] = self.sample_point(k, d0_slope, d_theta).0;
            scratch.untilted_slope[i] = d0_slope;
            scratch.distance_d_theta[i] = d_theta;
            scratch.curve[i] = point;
            scratch.hole[i] = true;
        }
        true
    }

    /// The section's nodes at the map's v_j: sample the section, keep the run of surface
    /// through φ = 0 (carried over holes), measure arc length (on the neutral surface when asked), place the nodes
    /// and their surface normals.
    /// Returns how many nodes of the row are valid, bridged and beyond a hole.
    fn fit(
        &self,
        nodes: &NodeGrid,
        scratch: &mut SectionScratch,
        offset: &RowOffset,
        out: NodeSlices,
    ) -> NodeCounts {
        out.valid.fill(false);
        out.thickness.fill(f32::NAN);
        if !self.grid.column_at(self.theta, &mut scratch.column) {
            return NodeCounts::default();
        }
        let samples = self.phi_samples;
        let centre = self.profile.centre_rho;
        let zero = samples.zero;
        if zero < samples.first || zero >= samples.end {
            return NodeCounts::default();
        }
        // Every sample inside the grid once: distance from the section centre (and its θ
        // derivative) and the meridian-plane point; NaN in holes.
        let count = samples.end - samples.first;
        scratch.curve.resize(count, [0.0; 2]);
        for v in [
            &mut scratch.distance,
            &mut scratch.untilted,
            &mut scratch.slope_distance,
            &mut scratch.untilted_slope,
        ] {
            v.resize(count, 0.0);
        }
        scratch.distance_d_theta.resize(count, 0.0);
        // Consecutive samples share a cell (SAMPLES_PER_CELL of them): its stencils once.
        let (mut cell, mut p, mut o, mut q) = (usize::MAX, [0.0; 4], [0.0; 4], [0.0; 4]);
        for (i, k) in (samples.first..samples.end).enumerate() {
            let c = samples.column[k];
            if c != cell {
                (cell, p, o, q) = (
                    c,
                    stencil(&scratch.column.position, c),
                    stencil(&scratch.column.offset, c),
                    stencil(&scratch.column.d_theta, c),
                );
            }
            let w = samples.weights[k];
            let (d0, d0_slope) = (
                samples.radius[k] + weighted_sum(&w, &p),
                samples.radius[k] + weighted_sum(&w, &o),
            );
            let d_theta = weighted_sum(&w, &q);
            let (d, point) = self.sample_point(k, d0, d_theta);
            scratch.distance[i] = d;
            scratch.untilted[i] = d0;
            scratch.slope_distance[i] = self.sample_point(k, d0_slope, d_theta).0;
            scratch.untilted_slope[i] = d0_slope;
            scratch.distance_d_theta[i] = d_theta;
            scratch.curve[i] = point;
        }
        // The run of surface through the centreline, carried over the holes inside it.
        let base = samples.first;
        let Some(run) = self.surface_run(scratch, zero - base) else {
            return NodeCounts::default();
        };
        let (lo, hi) = (run.lo + base, run.hi + base);
        if hi == lo {
            return NodeCounts::default();
        }
        // Samples (of the run) reached from the centreline without crossing a hole.
        let unbroken = run
            .unbroken
            .map_or(0..0, |(a, b)| a + base - lo..b + base - lo + 1);
        let run = &scratch.curve[lo - base..=hi - base];
        cumulative_length(run, nodes.neutral_offset, &mut scratch.length);
        // v = 0 where the section crosses the centreline height (near φ = 0).
        let Some(v_zero) = crossing_length(run, &scratch.length, zero - lo, self.height) else {
            return NodeCounts::default();
        };
        // The run's distances padded by one linearly extrapolated sample before and two after,
        // so every Catmull–Rom stencil below is a plain slice.
        let pad = |src: &[f64], out: &mut Vec<f64>| {
            let n = src.len();
            out.clear();
            out.push(2.0 * src[0] - src[1]);
            out.extend_from_slice(src);
            let end = 2.0 * src[n - 1] - src[n - 2];
            out.push(end);
            out.push(end);
        };
        pad(
            &scratch.distance[lo - base..=hi - base],
            &mut scratch.padded_distance,
        );
        pad(
            &scratch.slope_distance[lo - base..=hi - base],
            &mut scratch.padded_slope_distance,
        );
        pad(
            &scratch.distance_d_theta[lo - base..=hi - base],
            &mut scratch.padded_distance_d_theta,
        );
        let distance = &scratch.padded_distance;
        let slope_distance = &scratch.padded_slope_distance;
        let distance_d_theta = &scratch.padded_distance_d_theta;
        let length = &scratch.length;
        let last = length.len() - 1;
        let theta_sin_cos = self.theta.sin_cos();
        let inv_step = 1.0 / samples.step;
        let cells = self.grid.cell_lookup();
        // Nodes in increasing v; one walk over the samples.
        let mut counts = NodeCounts::default();
        let mut seg = 1;
        for j in 0..nodes.columns {
            let v = nodes.v_start + j as f64 * nodes.dv + v_zero;
            if v < length[0] || v > length[last] {
                continue;
            }
            while seg < last && length[seg] < v {
                seg += 1;
            }
            // Nodes in a hole the run was carried over are not part of the estimate.
            if scratch.hole[lo - base + seg - 1] || scratch.hole[lo - base + seg] {
                continue;
            }
            let (v0, v1) = (length[seg - 1], length[seg]);
            let t = if v1 > v0 { (v - v0) / (v1 - v0) } else { 0.0 };
            // The node on the surface between samples k and k+1: Catmull–Rom through the
            // samples' distances, and the small turn δ < one step from sample k.
            // Samples seg−2 … seg+1 of the run are padded indices seg−1 … seg+2.
            let w = catmull_rom_weights(t);
            let dw = catmull_rom_derivative_weights(t);
            let (dd, ds, dq) = (
                &distance[seg - 1..seg + 3],
                &slope_distance[seg - 1..seg + 3],
                &distance_d_theta[seg - 1..seg + 3],
            );
            let d = weighted_sum(&w, dd);
            let d_phi = weighted_sum(&dw, ds) * inv_step;
            let d_theta = weighted_sum(&w, dq);
            let ks = lo + seg - 1;
            let delta = t * samples.step;
            let (cd, sd) = (
                1.0 - 0.5 * delta * delta,
                delta - delta * delta * delta / 6.0,
            );
            let (cos, sin) = (
                samples.cos[ks] * cd - samples.sin[ks] * sd,
                samples.sin[ks] * cd + samples.cos[ks] * sd,
            );
            if !(d.is_finite() && d_phi.is_finite() && d_theta.is_finite()) {
                continue;
            }
            let rho = centre + d * cos;
            // An untilted section is the meridian plane: one θ for all its nodes.
            let (tilt, _) = self.tilt.at(sin);
            let (theta, (st, ct)) = if tilt == 0.0 {
                (self.theta, theta_sin_cos)
            } else {
                let theta = self.theta - tilt * (self.centre_rho - rho) / rho;
                (theta, theta.sin_cos())
            };
            let position = Point::new(rho * ct, rho * st, d * sin);
            // Surface normal X_θ × X_φ of X(θ, φ) = (ρ cos θ, ρ sin θ, d sin φ) with
            // ρ = ρ0 + d cos φ: the cross product of the u and v directions of the grid.
            let rho_theta = d_theta * cos;
            let rho_phi = d_phi * cos - d * sin;
            let x_theta = Vector::new(
                rho_theta * ct - rho * st,
                rho_theta * st + rho * ct,
                d_theta * sin,
            );
            // Along the tilted section the angle moves with ρ: ρ dθ/dφ = tilt ρc ρ_φ / ρ.
            let along = if tilt == 0.0 {
                0.0
            } else {
                tilt * self.centre_rho * rho_phi / rho
            };
            let x_phi = Vector::new(
                rho_phi * ct - along * st,
                rho_phi * st + along * ct,
                d_phi * sin + d * cos,
            );
            let n = x_theta.cross(&x_phi);
            let len = n.norm();
            let Some(t) = offset.at(j) else {
                continue;
            };
            if len > 0.0 {
                let (inner, normal) = (
                    self.to_output.point(&position),
                    self.to_output.vector(&(n * len.recip())),
                );
                out.inner[j] = inner;
                out.normals[j] = normal;
                if self.write_outer {
                    out.outer[j] = inner + normal * t as f64;
                }
                out.thickness[j] = t;
                out.valid[j] = true;
                let (count, residual) = cells.stats(theta, samples.phi[ks] + delta);
                out.bridged[j] = count == 0.0;
                out.quality[j] = if count == 0.0 { f32::NAN } else { residual };
                let beyond = !(unbroken.contains(&(seg - 1)) && unbroken.contains(&seg));
                out.beyond_hole[j] = beyond;
                counts.valid += 1;
                counts.bridged += (count == 0.0) as usize;
                counts.beyond_hole += beyond as usize;
            }
        }
        counts
    }
}

/// The run of a section's samples through its centreline point (inclusive), and the part of
/// it reached from there without crossing a hole (`None` when the centreline point is in one).
struct SurfaceRun {
    lo: usize,
    hi: usize,
    unbroken: Option<(usize, usize)>,
}

/// Nodes of a row (or a frame): valid, and of those bridged and beyond a hole.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeCounts {
    pub valid: usize,
    pub bridged: usize,
    pub beyond_hole: usize,
}

impl std::ops::AddAssign for NodeCounts {
    fn add_assign(&mut self, other: NodeCounts) {
        self.valid += other.valid;
        self.bridged += other.bridged;
        self.beyond_hole += other.beyond_hole;
    }
}

/// Longest hole along a section (mm, chord between the surface on either side) that the
/// section's arc length is carried over, so that the nodes beyond it are still found. The
/// bridge is linear in the offset from the reference profile; a bend of the liner it misses by
/// δ over a hole of length L shortens the arc length beyond it by about 8δ²/3L: 0.27 mm for
/// δ = 2 mm over 40 mm. Longer holes end the section there.
const MAX_SECTION_HOLE_MM: f64 = 40.0;

/// Stations per parallel task of the section pass (of ~430 in a frame).
const STATIONS_PER_TASK: usize = 8;

/// One station's row of [`NodeOffset`].
pub(super) struct RowOffset<'a> {
    /// The map's thickness at the row's nodes (empty: none).
    thickness: &'a [f32],
    constant: Option<f32>,
}

impl RowOffset<'_> {
    /// The finite thickness at node `j`, if any.
    #[inline(always)]
    pub(super) fn at(&self, j: usize) -> Option<f32> {
        let t = self.constant.or_else(|| self.thickness.get(j).copied())?;
        t.is_finite().then_some(t)
    }
}
