//! The chart found again on one frame's smoothed surface: the centreline (the surface in the
//! centre plane z = 0), its arc length anchored at every visible tag, meridian sections at the
//! map's stations `u_i`, arc length along each section, nodes at the map's `v_j`, and 3D
//! normals from the node grid.
//!
//! Frames: everything here is in the view frame (wheel frame turned about the axle).

use crate::apply::polar_profile::PolarProfile;
use crate::apply::surface_grid::SurfaceGrid;
use crate::geometry::{Point, Vector};
use rayon::prelude::*;

/// Samples per grid cell when integrating arc lengths: chords of a quarter cell keep the chord
/// error below 1e-5 mm per chord on the tightest bends a loaded tyre makes (R ≈ 20 mm).
const SAMPLES_PER_CELL: usize = 4;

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
    /// Node positions, `station_index.len() × columns`, row-major (view frame, mm).
    pub positions: Vec<Point>,
    /// Unit normals from the node grid, inner → outer surface.
    pub normals: Vec<Vector>,
    /// Whether the node lies on measured (or bridged) surface.
    pub valid: Vec<bool>,
    /// φ of each node (rad), for sampling grid quantities.
    pub phi: Vec<f64>,
    /// Tags that anchored the arc length.
    pub anchors_used: usize,
    centre_theta: Vec<f64>,
    centre_s: Vec<f64>,
    centre_points: Vec<[f64; 2]>,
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

/// Catmull–Rom weights of p0..p3 at t.
fn catmull_rom_weights(t: f64) -> [f64; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t + 2.0 * t2 - t3),
        0.5 * (2.0 - 5.0 * t2 + 3.0 * t3),
        0.5 * (t + 4.0 * t2 - 3.0 * t3),
        0.5 * (-t2 + t3),
    ]
}

/// A grid column with holes' neighbours prepared for plain Catmull–Rom dot products: a
/// missing outer neighbour of a surface cell is replaced by linear extrapolation (as
/// [`catmull_rom_with_holes`] does), holes themselves stay NaN.
fn pad_column(column: &[f64], out: &mut Vec<[f64; 4]>) {
    out.clear();
    let n = column.len();
    out.extend((0..n).map(|c| {
        let p1 = column[c];
        let p2 = if c + 1 < n { column[c + 1] } else { f64::NAN };
        let mut p0 = if c > 0 { column[c - 1] } else { f64::NAN };
        let mut p3 = if c + 2 < n { column[c + 2] } else { f64::NAN };
        if !p0.is_finite() {
            p0 = 2.0 * p1 - p2;
        }
        if !p3.is_finite() {
            p3 = 2.0 * p2 - p1;
        }
        [p0, p1, p2, p3]
    }));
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
    column: Vec<f64>,
    padded: Vec<[f64; 4]>,
    curve: Vec<[f64; 2]>,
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
    let mut total = 0.0;
    let mut prev = shifted(0);
    for k in 0..n {
        let p = shifted(k);
        let (dx, dy) = (p[0] - prev[0], p[1] - prev[1]);
        total += (dx * dx + dy * dy).sqrt();
        out.push(total);
        prev = p;
    }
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
    /// Finds the map's nodes on `grid`. `anchors` are the visible tags (any order).
    pub fn fit(
        &mut self,
        grid: &SurfaceGrid,
        profile: &PolarProfile,
        nodes: &NodeGrid,
        anchors: &[TagAnchor],
    ) -> Result<(), ChartError> {
        let shape = grid.shape.ok_or(ChartError::NoCentreline)?;
        self.station_index.clear();
        self.station_theta.clear();
        let r0 = profile.radius_at(0.0).ok_or(ChartError::NoCentreline)?;

        // Centreline: φ = 0, the supported run of θ that holds the most anchors.
        let step = shape.theta_step / SAMPLES_PER_CELL as f64;
        let samples = shape.rows * SAMPLES_PER_CELL;
        let theta_at = |k: usize| shape.theta_start + (k as f64 + 0.5) * step;
        let mut best: Option<(usize, usize, usize)> = None; // (anchors, start, end) in samples
        let mut k = 0;
        while k < samples {
            if grid.offset_at(theta_at(k), 0.0).is_none() {
                k += 1;
                continue;
            }
            let start = k;
            while k < samples && grid.offset_at(theta_at(k), 0.0).is_some() {
                k += 1;
            }
            let (lo, hi) = (theta_at(start), theta_at(k - 1));
            let inside = anchors
                .iter()
                .filter(|a| lo <= a.theta && a.theta <= hi)
                .count();
            if best.is_none_or(|(n, s, e)| (inside, k - start) > (n, e - s)) {
                best = Some((inside, start, k));
            }
        }
        let (_, start, end) = best.ok_or(ChartError::NoCentreline)?;
        if end - start < 2 {
            return Err(ChartError::NoCentreline);
        }
        self.centre_theta.clear();
        self.centre_points.clear();
        for k in start..end {
            let theta = theta_at(k);
            let w = grid.offset_at(theta, 0.0).expect("run is supported");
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
        for i in (u_lo / nodes.du).ceil() as i64..=(u_hi / nodes.du).floor() as i64 {
            let s = piecewise(&self.anchors, i as f64 * nodes.du, 1);
            self.station_theta
                .push(interpolate(&self.centre_s, &self.centre_theta, s));
            self.station_index
                .push(i.rem_euclid(nodes.stations as i64) as usize);
        }

        // Sections, in parallel over stations with per-worker scratch.
        self.phi_samples
            .prepare(profile, shape.phi_step / SAMPLES_PER_CELL as f64);
        self.phi_samples
            .prepare_frame(shape.phi_start, shape.phi_step, shape.cols);
        let columns = nodes.columns;
        let rows = self.station_index.len();
        self.positions.clear();
        self.positions.resize(rows * columns, Point::origin());
        self.valid.clear();
        self.valid.resize(rows * columns, false);
        self.phi.clear();
        self.phi.resize(rows * columns, f64::NAN);
        let workers = rayon::current_num_threads().max(1);
        self.scratch.resize_with(workers, SectionScratch::default);
        let per_worker = rows.div_ceil(workers).max(1);
        let thetas = &self.station_theta;
        let phi_samples = &self.phi_samples;
        self.positions
            .par_chunks_mut(per_worker * columns)
            .zip(self.valid.par_chunks_mut(per_worker * columns))
            .zip(self.phi.par_chunks_mut(per_worker * columns))
            .zip(self.scratch.par_iter_mut())
            .enumerate()
            .for_each(|(w, (((positions, valid), phis), scratch))| {
                let first = w * per_worker;
                for (k, &theta) in thetas.iter().skip(first).take(per_worker).enumerate() {
                    let range = k * columns..(k + 1) * columns;
                    let section = Section {
                        grid,
                        profile,
                        phi_samples,
                        theta,
                    };
                    section.fit(
                        nodes,
                        scratch,
                        &mut positions[range.clone()],
                        &mut valid[range.clone()],
                        &mut phis[range],
                    );
                }
            });
        self.compute_normals(columns);
        Ok(())
    }

    /// Normals as the cross product of the grid's u and v tangents (central differences,
    /// one-sided at edges and holes). Nodes without both tangents are dropped.
    fn compute_normals(&mut self, columns: usize) {
        let rows = self.station_index.len();
        self.normals.clear();
        self.normals.resize(rows * columns, Vector::zeros());
        let positions = &self.positions;
        let valid = &self.valid;
        self.normals
            .par_chunks_mut(columns)
            .enumerate()
            .for_each(|(r, out)| {
                let at = |r: usize, c: usize| r * columns + c;
                let tangent = |k: usize, a: Option<usize>, b: Option<usize>| -> Option<Vector> {
                    let pa = a.filter(|&i| valid[i]).map(|i| positions[i]);
                    let pb = b.filter(|&i| valid[i]).map(|i| positions[i]);
                    match (pa, pb) {
                        (Some(x), Some(y)) => Some(y - x),
                        (Some(x), None) => Some(positions[k] - x),
                        (None, Some(y)) => Some(y - positions[k]),
                        (None, None) => None,
                    }
                };
                for (c, n) in out.iter_mut().enumerate() {
                    let k = at(r, c);
                    if !valid[k] {
                        continue;
                    }
                    let tu = tangent(
                        k,
                        r.checked_sub(1).map(|r| at(r, c)),
                        (r + 1 < rows).then(|| at(r + 1, c)),
                    );
                    let tv = tangent(
                        k,
                        c.checked_sub(1).map(|c| at(r, c)),
                        (c + 1 < columns).then(|| at(r, c + 1)),
                    );
                    if let (Some(tu), Some(tv)) = (tu, tv) {
                        let cross = tu.cross(&tv);
                        let len = cross.norm();
                        if len > 0.0 {
                            *n = cross / len;
                        }
                    }
                }
            });
        for (v, n) in self.valid.iter_mut().zip(&self.normals) {
            if *n == Vector::zeros() {
                *v = false;
            }
        }
    }
}

/// One meridian section of the frame's surface.
struct Section<'a> {
    grid: &'a SurfaceGrid,
    profile: &'a PolarProfile,
    phi_samples: &'a PhiSamples,
    theta: f64,
}

impl Section<'_> {
    /// The section's nodes at the map's v_j: sample the section, keep the run of surface
    /// through φ = 0, measure arc length (on the neutral surface when asked), place the nodes.
    fn fit(
        &self,
        nodes: &NodeGrid,
        scratch: &mut SectionScratch,
        positions: &mut [Point],
        valid: &mut [bool],
        phis: &mut [f64],
    ) {
        valid.fill(false);
        phis.fill(f64::NAN);
        let Some(shape) = self.grid.shape else { return };
        if !self.grid.column_at(self.theta, &mut scratch.column) {
            return;
        }
        pad_column(&scratch.column, &mut scratch.padded);
        let samples = self.phi_samples;
        let centre = self.profile.centre_rho;
        let zero = samples.zero;
        if zero < samples.first || zero >= samples.end {
            return;
        }
        // Every sample inside the grid once: its meridian-plane point, or NaN in holes.
        let padded = &scratch.padded;
        scratch.curve.clear();
        scratch.curve.extend((samples.first..samples.end).map(|k| {
            let p = padded[samples.column[k]];
            let w = samples.weights[k];
            let d = samples.radius[k] + w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + w[3] * p[3];
            [centre + d * samples.cos[k], d * samples.sin[k]]
        }));
        let ok = |k: usize| scratch.curve[k - samples.first][0].is_finite();
        if !ok(zero) {
            return;
        }
        let (mut lo, mut hi) = (zero, zero);
        while lo > samples.first && ok(lo - 1) {
            lo -= 1;
        }
        while hi + 1 < samples.end && ok(hi + 1) {
            hi += 1;
        }
        if hi == lo {
            return;
        }
        let curve = &scratch.curve[lo - samples.first..=hi - samples.first];
        cumulative_length(curve, nodes.neutral_offset, &mut scratch.length);
        let v_zero = scratch.length[zero - lo];
        for v in scratch.length.iter_mut() {
            *v -= v_zero;
        }
        let (v_min, v_max) = (
            scratch.length[0],
            *scratch.length.last().expect("non-empty"),
        );
        let (ct, st) = (self.theta.cos(), self.theta.sin());
        // Nodes in increasing v: walk the samples once.
        let mut seg = 1;
        for j in 0..nodes.columns {
            let v = nodes.v_start + j as f64 * nodes.dv;
            if v < v_min || v > v_max {
                continue;
            }
            while seg + 1 < scratch.length.len() && scratch.length[seg] < v {
                seg += 1;
            }
            let (v0, v1) = (scratch.length[seg - 1], scratch.length[seg]);
            let t = if v1 > v0 { (v - v0) / (v1 - v0) } else { 0.0 };
            // The node on the curve itself (not on the chord): evaluate the surface at φ,
            // turning the sample's cos/sin by the small remainder δ < one sample step.
            let k = lo + seg - 1;
            let delta = t * samples.step;
            let phi = samples.phi[k] + delta;
            let (cd, sd) = (
                1.0 - 0.5 * delta * delta,
                delta - delta * delta * delta / 6.0,
            );
            let (cos, sin) = (
                samples.cos[k] * cd - samples.sin[k] * sd,
                samples.sin[k] * cd + samples.cos[k] * sd,
            );
            let c = (phi - shape.phi_start) / shape.phi_step - 0.5;
            let ci = (c as usize).min(padded.len() - 1);
            let w = catmull_rom_weights(c - ci as f64);
            let p = padded[ci];
            let r = samples.radius[k]
                + t * (samples.radius[(k + 1).min(samples.radius.len() - 1)] - samples.radius[k]);
            let d = r + w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + w[3] * p[3];
            if d.is_finite() {
                let rho = centre + d * cos;
                positions[j] = Point::new(rho * ct, rho * st, d * sin);
                valid[j] = true;
                phis[j] = phi;
            }
        }
    }
}
