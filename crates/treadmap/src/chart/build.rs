//! Building the chart: sections → centreline → u stations → sections at the stations →
//! nodes at v_j → normals. The same steps serve the reference (a closed loop, u from the
//! lowest tag) and a measured patch (`apply`: an open piece, u anchored at every visible
//! tag), so the nodes found on a deformed tyre are the nodes the map was baked on.

use super::centreline::{Centreline, Interp1};
use super::grid::{
    Chart, ChartGrid, ChartNodes, ChartParams, NodeStatus, NormalMode, TagAnchor, TagChartPosition,
};
use super::pspline::PsplineWorkspace;
use super::section::{Coverage, SectionCurve, SectionPoint, SectionPole, SectionSamples};
use super::sources::{ChartSurface, SectorIndex};
use crate::frame::WheelFrame;
use crate::geometry::{Point, Vector};
use rayon::prelude::*;
use std::f64::consts::TAU;

/// The pole sits at least this far inside the crown (mm).
const MIN_POLE_DEPTH_MM: f64 = 20.0;
/// Percentile of the inner surface's distance from the axle taken as its lowest point
/// (robust to a few stray points near the axle).
const LOW_RHO_PERCENTILE: f64 = 0.01;
/// A reference chart needs sections all the way round but for this fraction.
const MIN_SECTION_FRACTION: f64 = 0.9;
/// Used tags whose median distance from the surface exceeds this are not on it (mm).
const MAX_TAG_OFFSET_MM: f64 = 10.0;
/// Sections that only trace the centreline and locate the tags use the surface within this
/// distance of the centre plane (mm): the centreline and the tags are near z = 0.
const CENTRELINE_WINDOW_MM: f64 = 40.0;
/// Angular histogram used to find the angular extent of a partial surface.
const EXTENT_BINS: usize = 720;

/// Why no chart could be fitted. Each variant says what to check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ChartError {
    #[error("the inner surface has no points")]
    EmptySurface,
    #[error(
        "the inner surface gives sections at only {fitted} of {total} angles around the tyre; \
         a reference must cover the whole inner surface (is this the inner surface, in mm?)"
    )]
    IncompleteSurface { fitted: usize, total: usize },
    #[error(
        "the inner surface does not cross the tags' centre plane (no centreline); check that the \
         tags belong to this surface"
    )]
    NoCentreline,
    #[error(
        "the tags lie {offset_mm:.1} mm (median) from the inner surface; check that the tags and \
         the surface are from the same scan and in the same units"
    )]
    TagsOffSurface { offset_mm: f64 },
    #[error("no visible tag to anchor u; at least one tag of the map must be seen")]
    NoAnchors,
}

/// What a fit of nodes on a measured surface found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodesSummary {
    /// Columns of the grid the surface covers.
    pub columns: usize,
    pub valid: usize,
    pub bridged: usize,
    /// Outliers rejected by the section fits, summed.
    pub rejected_points: usize,
}

/// Fits charts; holds its settings (and, later, buffers reused between frames).
#[derive(Clone, Debug)]
pub struct ChartFitter {
    pub params: ChartParams,
}

/// Scratch for one section fit, one per worker thread.
#[derive(Default)]
struct Scratch {
    samples: SectionSamples,
    spans: Vec<(f64, f64)>,
    ws: PsplineWorkspace,
}

/// The pole for a reference surface: on the tags' plane, inside the crown by half the
/// depth of the section (`rho` of the centreline minus the surface's lowest `rho`).
pub fn estimate_pole(surface: &ChartSurface, centreline_radius: f64) -> SectionPole {
    let points = surface.positions();
    let mut rho: Vec<f64> = points.iter().map(|p| p.x.hypot(p.y)).collect();
    let mut z: Vec<f64> = points.iter().map(|p| p.z).collect();
    let pick = |v: &mut Vec<f64>, q: f64| -> f64 {
        if v.is_empty() {
            return 0.0;
        }
        let k = ((v.len() - 1) as f64 * q) as usize;
        *v.select_nth_unstable_by(k, f64::total_cmp).1
    };
    let rho_low = pick(&mut rho, LOW_RHO_PERCENTILE);
    let z_low = pick(&mut z, LOW_RHO_PERCENTILE);
    let z_high = pick(&mut z, 1.0 - LOW_RHO_PERCENTILE);
    let depth = (0.5 * (centreline_radius - rho_low))
        .max(0.25 * (z_high - z_low))
        .max(MIN_POLE_DEPTH_MM);
    SectionPole {
        rho: centreline_radius - depth,
        z: 0.0,
    }
}

/// Section, position and normal at arc `v` from the centreline of a fitted section.
struct NodeSample {
    position: Point,
    normal_in_plane: Vector,
    tangent_v: Vector,
    coverage: Coverage,
    residual: f64,
}

fn to_3d(theta: f64, rho: f64, z: f64) -> Point {
    Point::new(rho * theta.cos(), rho * theta.sin(), z)
}

fn dir_3d(theta: f64, d_rho: f64, d_z: f64) -> Vector {
    Vector::new(d_rho * theta.cos(), d_rho * theta.sin(), d_z)
}

/// u along the centreline from arc length s there.
#[derive(Clone, Debug)]
enum UMap {
    /// Closed loop: u = (s − s0) mod length.
    Periodic { s0: f64, length: f64 },
    /// Piecewise linear through anchors (s, u), slope one beyond them.
    Anchored { knots: Vec<(f64, f64)> },
}

impl UMap {
    fn u_of_s(&self, s: f64) -> f64 {
        match self {
            UMap::Periodic { s0, length } => (s - s0).rem_euclid(*length),
            UMap::Anchored { knots } => piecewise(knots, s, false),
        }
    }

    /// Unwrapped (no modulo) for the periodic case.
    fn s_of_u(&self, u: f64) -> f64 {
        match self {
            UMap::Periodic { s0, .. } => s0 + u,
            UMap::Anchored { knots } => piecewise(knots, u, true),
        }
    }
}

fn piecewise(knots: &[(f64, f64)], x: f64, inverse: bool) -> f64 {
    let get = |k: &(f64, f64)| if inverse { (k.1, k.0) } else { (k.0, k.1) };
    let n = knots.len();
    let first = get(&knots[0]);
    if n == 1 || x <= first.0 {
        return first.1 + (x - first.0);
    }
    let last = get(&knots[n - 1]);
    if x >= last.0 {
        return last.1 + (x - last.0);
    }
    let k = knots.partition_point(|kn| get(kn).0 <= x) - 1;
    let (a, b) = (get(&knots[k]), get(&knots[k + 1]));
    a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
}

impl ChartFitter {
    pub fn new(params: ChartParams) -> ChartFitter {
        ChartFitter { params }
    }

    /// Fits a section at each of `angles` (wheel frame), in parallel; failed fits are left
    /// invalid.
    fn fit_sections(
        &self,
        surface: &ChartSurface,
        angles: &[f64],
        pole: SectionPole,
        z_window: Option<(f64, f64)>,
    ) -> Vec<SectionCurve> {
        let index = SectorIndex::build(surface, angles, self.params.slab_half_width_mm);
        // Input order → sorted position.
        let mut order: Vec<usize> = (0..angles.len()).collect();
        order.sort_by(|&a, &b| {
            angles[a]
                .rem_euclid(TAU)
                .total_cmp(&angles[b].rem_euclid(TAU))
        });
        let mut sorted_of_input = vec![0usize; angles.len()];
        for (sorted, &input) in order.iter().enumerate() {
            sorted_of_input[input] = sorted;
        }
        let params = &self.params;
        let is_mesh = matches!(surface, ChartSurface::Mesh(_));
        sorted_of_input
            .par_iter()
            .map_init(Scratch::default, |scratch, &k| {
                let mut curve = SectionCurve::default();
                index.gather(
                    surface,
                    k,
                    &pole,
                    params.slab_half_width_mm,
                    z_window,
                    &mut scratch.samples,
                    &mut scratch.spans,
                );
                if curve.fit(
                    pole,
                    &scratch.samples,
                    &params.section,
                    params.neutral_offset_mm,
                    &mut scratch.ws,
                ) && is_mesh
                {
                    for &(a, b) in &scratch.spans {
                        curve.cover_span(a, b);
                    }
                }
                curve
            })
            .collect()
    }

    /// The centreline height z_c(θ) through the anchors: in each anchor's section, the
    /// point at arc `−v` from the tag's foot point.
    fn centreline_heights(
        anchors: &[(f64, f64, Point)],
        curves: &[SectionCurve],
        periodic: bool,
    ) -> Interp1 {
        let samples: Vec<(f64, f64)> = anchors
            .iter()
            .zip(curves)
            .filter_map(|(&(theta, v, p), curve)| {
                let foot = curve.foot_phi(SectionPoint {
                    rho: p.x.hypot(p.y),
                    z: p.z,
                })?;
                let phi = curve.phi_at_arc(curve.arc_at(foot) - v)?;
                Some((theta, curve.frame_at(phi).point.z))
            })
            .collect();
        Interp1::new(samples, periodic.then_some(TAU))
    }

    /// Centreline through the sections at `angles` (increasing, unwrapped).
    fn centreline(
        &self,
        angles: &[f64],
        curves: &[SectionCurve],
        heights: &Interp1,
        periodic: bool,
    ) -> Centreline {
        let mut kept_angles = Vec::with_capacity(angles.len());
        let mut points = Vec::with_capacity(angles.len());
        let mut normals = Vec::with_capacity(angles.len());
        for (&theta, curve) in angles.iter().zip(curves) {
            if !curve.is_valid() {
                continue;
            }
            let Some(phi) = curve.phi_at_z(heights.eval(theta)) else {
                continue;
            };
            let f = curve.frame_at(phi);
            kept_angles.push(theta);
            points.push(to_3d(theta, f.point.rho, f.point.z));
            normals.push(dir_3d(theta, f.normal.x, f.normal.y));
        }
        let c = self.params.neutral_offset_mm;
        let measure: Vec<Point> = if c == 0.0 {
            points.clone()
        } else {
            let n = points.len();
            (0..n)
                .map(|k| {
                    let prev = if k > 0 {
                        points[k - 1]
                    } else if periodic {
                        points[n - 1]
                    } else {
                        points[k]
                    };
                    let next = if k + 1 < n {
                        points[k + 1]
                    } else if periodic {
                        points[0]
                    } else {
                        points[k]
                    };
                    let t = (next - prev)
                        .try_normalize(0.0)
                        .unwrap_or_else(Vector::zeros);
                    let n3 = (normals[k] - t * normals[k].dot(&t)).normalize();
                    points[k] + n3 * c
                })
                .collect()
        };
        Centreline::new(kept_angles, points, &measure, periodic)
    }

    /// The node at arc `v` from the centreline of `curve` (at angle `theta`).
    fn node(curve: &SectionCurve, theta: f64, s_centre: f64, v: f64) -> Option<NodeSample> {
        let phi = curve.phi_at_arc(s_centre + v)?;
        let f = curve.frame_at(phi);
        Some(NodeSample {
            position: to_3d(theta, f.point.rho, f.point.z),
            normal_in_plane: dir_3d(theta, f.normal.x, f.normal.y),
            tangent_v: dir_3d(theta, f.tangent.x, f.tangent.y),
            coverage: curve.coverage_at(phi),
            residual: curve.local_rms(phi),
        })
    }

    /// Fills `nodes` for the columns `columns` (grid column, station angle) from the section
    /// curves fitted at those angles, then sets the normals.
    #[allow(clippy::too_many_arguments)]
    fn fill_nodes(
        &self,
        grid: &ChartGrid,
        columns: &[(usize, f64)],
        curves: &[SectionCurve],
        heights: &Interp1,
        periodic: bool,
        nodes: &mut ChartNodes,
    ) {
        nodes.reset(grid.len());
        let n_u = grid.n_u;
        let mut tangents_v = vec![Vector::zeros(); grid.len()];
        let per_column: Vec<Vec<Option<NodeSample>>> = columns
            .par_iter()
            .zip(curves)
            .map(|(&(_, theta), curve)| {
                let centre = curve
                    .is_valid()
                    .then(|| curve.phi_at_z(heights.eval(theta)))
                    .flatten();
                let s_centre = centre.map(|phi_c| curve.arc_at(phi_c));
                (0..grid.n_v)
                    .map(|j| Self::node(curve, theta, s_centre?, grid.v(j)))
                    .collect()
            })
            .collect();
        for (&(i, _), column) in columns.iter().zip(per_column) {
            for (j, sample) in column.into_iter().enumerate() {
                let Some(s) = sample else { continue };
                let k = grid.index(i, j);
                nodes.positions[k] = s.position;
                nodes.normals[k] = s.normal_in_plane;
                tangents_v[k] = s.tangent_v;
                nodes.residual_mm[k] = s.residual as f32;
                nodes.status[k] = match s.coverage {
                    Coverage::Covered => NodeStatus::Valid,
                    Coverage::Bridged => NodeStatus::Bridged,
                    Coverage::Uncovered => NodeStatus::NoSurface,
                };
            }
        }
        if self.params.normal_mode == NormalMode::InPlane {
            return;
        }
        // Grid normals: t_u across the columns within the tangent reach (central where both
        // sides exist), t_v from the section curve; t_u × t_v points from the inner to the
        // outer surface.
        let reach = grid.u_tangent_reach(self.params.section.smoothing_mm);
        let status = &nodes.status;
        let positions = &nodes.positions;
        let neighbour = |i: usize, step: isize| -> Option<usize> {
            let next = i as isize + step;
            if periodic {
                Some(next.rem_euclid(n_u as isize) as usize)
            } else if (0..n_u as isize).contains(&next) {
                Some(next as usize)
            } else {
                None
            }
        };
        let grid_normals: Vec<Vector> = (0..grid.len())
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k % n_u, k / n_u);
                let n_in_plane = nodes.normals[k];
                if !status[k].has_surface() {
                    return n_in_plane;
                }
                let at = |ii: Option<usize>| {
                    ii.map(|ii| grid.index(ii, j))
                        .filter(|&kk| status[kk].has_surface())
                };
                // The farthest node with surface within the reach on either side: the
                // tangent spans the smoothing length, and a hole shortens it.
                let farthest = |dir: isize| {
                    (1..=reach as isize)
                        .map_while(|step| at(neighbour(i, dir * step)))
                        .last()
                };
                let (prev, next) = (farthest(-1), farthest(1));
                let t_u = match (prev, next) {
                    (Some(a), Some(b)) => positions[b] - positions[a],
                    (None, Some(b)) => positions[b] - positions[k],
                    (Some(a), None) => positions[k] - positions[a],
                    (None, None) => return n_in_plane,
                };
                let n = t_u.cross(&tangents_v[k]);
                match n.try_normalize(1e-12) {
                    Some(n) if n.dot(&n_in_plane) > 0.0 => n,
                    Some(n) => -n,
                    None => n_in_plane,
                }
            })
            .collect();
        nodes.normals = grid_normals;
    }

    /// The chart of a reference inner surface (wheel frame) whose tags gave `frame`.
    pub fn fit_reference(
        &self,
        surface: ChartSurface,
        frame: &WheelFrame,
    ) -> Result<Chart, ChartError> {
        if surface.positions().is_empty() {
            return Err(ChartError::EmptySurface);
        }
        let pole = estimate_pole(&surface, frame.centreline_radius);
        let used: Vec<&crate::frame::TagFit> = frame.used_tags().collect();
        let origin_angle = used[0].angle;

        // Pass A: sections all the way round, from the lowest tag, plus one at every tag.
        let count = ((TAU * frame.centreline_radius) / self.params.centreline_spacing_mm)
            .ceil()
            .max(8.0) as usize;
        let ring: Vec<f64> = (0..count)
            .map(|k| origin_angle + k as f64 * TAU / count as f64)
            .collect();
        let mut angles = ring.clone();
        angles.extend(frame.tags.iter().map(|t| t.angle));
        let window = Some((-CENTRELINE_WINDOW_MM, CENTRELINE_WINDOW_MM));
        let curves = self.fit_sections(&surface, &angles, pole, window);
        let (ring_curves, tag_curves) = curves.split_at(count);
        let fitted = ring_curves.iter().filter(|c| c.is_valid()).count();
        if (fitted as f64) < MIN_SECTION_FRACTION * count as f64 {
            return Err(ChartError::IncompleteSurface {
                fitted,
                total: count,
            });
        }
        let anchor_tags: Vec<(f64, f64, Point)> = frame
            .tags
            .iter()
            .map(|t| (t.angle, 0.0, Point::from(t.position_wheel)))
            .collect();
        let used_mask: Vec<bool> = frame.tags.iter().map(|t| t.used).collect();
        let (used_anchors, used_curves): (Vec<_>, Vec<_>) = anchor_tags
            .iter()
            .zip(tag_curves)
            .zip(&used_mask)
            .filter(|(_, u)| **u)
            .map(|((a, c), _)| (*a, c.clone()))
            .unzip();
        let heights = Self::centreline_heights(&used_anchors, &used_curves, true);
        if heights.is_empty() {
            return Err(ChartError::NoCentreline);
        }
        let centreline = self.centreline(&ring, ring_curves, &heights, true);
        if (centreline.angles.len() as f64) < MIN_SECTION_FRACTION * count as f64 {
            return Err(ChartError::NoCentreline);
        }
        let length = centreline.length;
        let umap = UMap::Periodic {
            s0: centreline.arc_at(origin_angle),
            length,
        };

        // Stations: a whole number of columns round the loop.
        let n_u = (length / self.params.du).round().max(1.0) as usize;
        let du = length / n_u as f64;
        let station_angles: Vec<f64> = (0..n_u)
            .map(|i| centreline.angle_at_arc(umap.s_of_u(i as f64 * du)))
            .collect();
        let station_curves = self.fit_sections(&surface, &station_angles, pole, None);

        // Rows: the v range every section reaches.
        let dv = self.params.dv;
        let (mut v_lo, mut v_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (&theta, curve) in station_angles.iter().zip(&station_curves) {
            if !curve.is_valid() {
                continue;
            }
            if let Some(phi) = curve.phi_at_z(heights.eval(theta)) {
                let s = curve.arc_at(phi);
                v_lo = v_lo.min(-s);
                v_hi = v_hi.max(curve.total_arc() - s);
            }
        }
        if v_lo.partial_cmp(&v_hi) != Some(std::cmp::Ordering::Less) {
            return Err(ChartError::NoCentreline);
        }
        let j_lo = (v_lo / dv).ceil();
        let j_hi = (v_hi / dv).floor();
        let grid = ChartGrid {
            du,
            dv,
            n_u,
            n_v: (j_hi - j_lo) as usize + 1,
            v_first: j_lo * dv,
            circumference: length,
        };
        let columns: Vec<(usize, f64)> = station_angles.iter().copied().enumerate().collect();
        let mut nodes = ChartNodes::default();
        self.fill_nodes(&grid, &columns, &station_curves, &heights, true, &mut nodes);

        // Tags in the chart.
        let mut offsets = Vec::new();
        let tags: Vec<TagChartPosition> = frame
            .tags
            .iter()
            .zip(tag_curves)
            .map(|(t, curve)| {
                let p = Point::from(t.position_wheel);
                let q = SectionPoint {
                    rho: p.x.hypot(p.y),
                    z: p.z,
                };
                let u = umap.u_of_s(centreline.arc_at(t.angle));
                let located = curve.is_valid().then(|| {
                    let foot = curve.foot_phi(q)?;
                    let centre = curve.phi_at_z(heights.eval(t.angle))?;
                    let f = curve.frame_at(foot);
                    let offset =
                        (q.rho - f.point.rho) * f.normal.x + (q.z - f.point.z) * f.normal.y;
                    Some((curve.arc_at(foot) - curve.arc_at(centre), offset))
                });
                let (v, offset) = located.flatten().unwrap_or((f64::NAN, f64::NAN));
                if t.used && offset.is_finite() {
                    offsets.push(offset.abs());
                }
                TagChartPosition {
                    id: t.id,
                    u,
                    v,
                    normal_offset_mm: offset,
                    used: t.used,
                    position: t.position_wheel,
                }
            })
            .collect();
        if !offsets.is_empty() {
            let mid = offsets.len() / 2;
            let median = *offsets.select_nth_unstable_by(mid, f64::total_cmp).1;
            if median > MAX_TAG_OFFSET_MM {
                return Err(ChartError::TagsOffSurface { offset_mm: median });
            }
        }
        Ok(Chart {
            grid,
            nodes,
            tags,
            pole,
            params: self.params,
            station_angles,
        })
    }

    /// Finds the nodes of `grid` again on a (measured, partial) surface in the wheel frame:
    /// the centreline through the visible tags, u anchored at each of them (their map u, v),
    /// sections at the map's u_i, nodes at its v_j. Columns the surface does not reach stay
    /// [`NodeStatus::NoSurface`]; nodes in data gaps up to `section.max_gap_mm` are
    /// [`NodeStatus::Bridged`], larger holes stay holes. `nodes` is overwritten (and reused:
    /// no reallocation when the grid is the same).
    ///
    /// Use the map's settings: `pole` is the map's section pole, and the fitter's
    /// `normal_mode` and `neutral_offset_mm` must be the map's (`ChartParams::du`/`dv` are
    /// not used: the grid is given).
    pub fn fit_nodes(
        &self,
        surface: ChartSurface,
        grid: &ChartGrid,
        pole: SectionPole,
        anchors: &[TagAnchor],
        nodes: &mut ChartNodes,
    ) -> Result<NodesSummary, ChartError> {
        let points = surface.positions();
        if points.is_empty() {
            return Err(ChartError::EmptySurface);
        }
        if anchors.is_empty() {
            return Err(ChartError::NoAnchors);
        }
        // Angular extent of the data: the complement of the largest empty arc.
        let mut hist = vec![0u32; EXTENT_BINS];
        for p in points {
            let b = ((p.y.atan2(p.x).rem_euclid(TAU) / TAU) * EXTENT_BINS as f64) as usize;
            hist[b.min(EXTENT_BINS - 1)] += 1;
        }
        let (mut best_len, mut best_end, mut run) = (0usize, 0usize, 0usize);
        for k in 0..2 * EXTENT_BINS {
            if hist[k % EXTENT_BINS] == 0 {
                run += 1;
                if run > best_len {
                    best_len = run.min(EXTENT_BINS);
                    best_end = k;
                }
            } else {
                run = 0;
            }
        }
        let bin = TAU / EXTENT_BINS as f64;
        let (start, span) = if best_len == 0 {
            (0.0, TAU)
        } else {
            (
                (best_end + 1) as f64 * bin,
                (EXTENT_BINS - best_len) as f64 * bin,
            )
        };
        let radius = grid.circumference / TAU;
        let count = ((span * radius) / self.params.centreline_spacing_mm)
            .ceil()
            .max(2.0) as usize;
        let ring: Vec<f64> = (0..=count)
            .map(|k| start + k as f64 * span / count as f64)
            .collect();
        // Anchors at their angle, unwrapped into the data's range.
        let mut anchored: Vec<(f64, &TagAnchor)> = anchors
            .iter()
            .map(|a| {
                let theta = a.position.y.atan2(a.position.x);
                (start + (theta - start).rem_euclid(TAU), a)
            })
            .collect();
        anchored.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut angles = ring.clone();
        angles.extend(anchored.iter().map(|a| a.0));
        let window = Some((-CENTRELINE_WINDOW_MM, CENTRELINE_WINDOW_MM));
        let curves = self.fit_sections(&surface, &angles, pole, window);
        let (ring_curves, tag_curves) = curves.split_at(ring.len());
        let anchor_data: Vec<(f64, f64, Point)> = anchored
            .iter()
            .map(|(theta, a)| (*theta, a.v, a.position))
            .collect();
        let heights = Self::centreline_heights(&anchor_data, tag_curves, false);
        if heights.is_empty() {
            return Err(ChartError::NoCentreline);
        }
        let centreline = self.centreline(&ring, ring_curves, &heights, false);
        if centreline.angles.len() < 2 {
            return Err(ChartError::NoCentreline);
        }
        // u knots: each anchor's arc position against its map u, unwrapped so that u grows
        // with the angle.
        let mut knots: Vec<(f64, f64)> = Vec::with_capacity(anchored.len());
        for (theta, a) in &anchored {
            let s = centreline.arc_at(*theta);
            let mut u = a.u;
            if let Some(&(_, prev)) = knots.last() {
                while u < prev {
                    u += grid.circumference;
                }
            }
            knots.push((s, u));
        }
        let umap = UMap::Anchored { knots };
        let u_lo = umap.u_of_s(centreline.arc[0]);
        let u_hi = umap.u_of_s(*centreline.arc.last().unwrap_or(&0.0));
        let i_lo = (u_lo / grid.du).ceil() as i64;
        let i_hi = ((u_hi / grid.du).floor() as i64).min(i_lo + grid.n_u as i64 - 1);
        let columns: Vec<(usize, f64)> = (i_lo..=i_hi)
            .map(|i| {
                let u = i as f64 * grid.du;
                (
                    i.rem_euclid(grid.n_u as i64) as usize,
                    centreline.angle_at_arc(umap.s_of_u(u)),
                )
            })
            .collect();
        let station_angles: Vec<f64> = columns.iter().map(|c| c.1).collect();
        let station_curves = self.fit_sections(&surface, &station_angles, pole, None);
        let full_circle = columns.len() == grid.n_u;
        self.fill_nodes(
            grid,
            &columns,
            &station_curves,
            &heights,
            full_circle,
            nodes,
        );
        Ok(NodesSummary {
            columns: columns.len(),
            valid: nodes.count(NodeStatus::Valid),
            bridged: nodes.count(NodeStatus::Bridged),
            rejected_points: station_curves.iter().map(|c| c.rejected).sum(),
        })
    }
}
