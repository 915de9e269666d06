//! The measured inner surface of one frame as a smoothed height field `w(θ, φ)` over the
//! reference profile: every point is binned once into a (θ, φ) grid, the bins are smoothed by
//! normalised Gaussian convolution (gaps up to a set size are bridged, larger ones stay empty),
//! outliers are rejected against the smooth surface and the bins rebuilt.
//!
//! This is the per-frame hot path (300k points at 300 frames/s): the passes over points are
//! structure-of-arrays `f32` loops without data-dependent branches so that they vectorise, all
//! buffers live in the grid and are reused frame after frame, and nothing here allocates once
//! the first frame has sized them.
//!
//! Frames: points come in the camera frame and are taken into the *view frame* — the wheel
//! frame turned about the axle so that the middle of the field of view is at θ = 0 (no
//! wrap-around inside the grid).

use crate::apply::fast_math::{avx2_where_available, fast_atan2_f32};
use crate::apply::polar_profile::PolarProfile;
use crate::geometry::Point;
use nalgebra::Isometry3;
use rayon::prelude::*;

/// Points per parallel work item: large enough to amortise scheduling, small enough that the
/// per-chunk buffers stay in L1.
const CHUNK: usize = 2048;
/// Cells per parallel task when the per-thread partials are merged.
const MERGE_CELLS: usize = 8192;
/// [`SurfaceGrid::point_cell`] of a point in no cell.
const NO_CELL: u32 = u32::MAX;
/// Most rounds of the outlier cut, and the share of its threshold the next round's must
/// fall below to be made (see [`SurfaceGrid::fit`]).
const OUTLIER_ROUNDS: usize = 8;
const SETTLED_THRESHOLD: f32 = 0.9;
/// Every how many points one is read for the spread of the residuals (19 000 of a 300 000
/// point frame), and the fewest read for it.
const RESIDUAL_STRIDE: usize = 16;
const MIN_RESIDUAL_SAMPLES: usize = 30;
/// Standard deviation over median absolute deviation, for normal residuals.
const MAD_TO_SIGMA: f32 = 1.4826;

/// How the grid bins and smooths one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceGridSettings {
    /// Bin size on the surface (mm), in both directions at the crown.
    pub cell_mm: f64,
    /// Standard deviation of the Gaussian smoothing (mm).
    pub smoothing_mm: f64,
    /// Largest gap in the data (mm) the smooth surface may bridge; beyond it nodes are holes.
    pub max_gap_mm: f64,
    /// Points farther than this from the reference surface are not the liner (mm).
    pub max_offset_mm: f64,
    /// Residual cut for outliers, in robust standard deviations of the residuals.
    pub outlier_sigmas: f64,
    /// Residuals below this are never outliers (mm): protects a very clean cloud.
    pub outlier_floor_mm: f64,
    /// Take the smoothing's curvature bias out of the positions ([`SurfaceGrid::sharpen`]).
    /// The shell method keeps plain positions whatever this says (`Estimator::new`).
    pub sharpen_positions: bool,
    /// … and out of the slopes where it is far above its noise (strong bends).
    pub sharpen_bends: bool,
}

impl Default for SurfaceGridSettings {
    fn default() -> Self {
        SurfaceGridSettings {
            cell_mm: 2.0,
            smoothing_mm: 2.0,
            max_gap_mm: 6.0,
            max_offset_mm: 80.0,
            outlier_sigmas: 4.0,
            outlier_floor_mm: 0.6,
            sharpen_positions: true,
            sharpen_bends: true,
        }
    }
}

/// Grid geometry: θ rows × φ columns, row-major with φ contiguous. Cell (r, c) covers
/// θ ∈ [start + r·step, start + (r+1)·step) and likewise for φ; values sit at cell centres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridShape {
    pub theta_start: f64,
    pub theta_step: f64,
    pub rows: usize,
    pub phi_start: f64,
    pub phi_step: f64,
    pub cols: usize,
}

/// One cell's running statistics in a per-thread partial: count, sum, sum of squares, min
/// and max together, so that binning a point touches one cache line, not five.
#[derive(Clone, Copy, Debug)]
struct CellSums {
    count: f32,
    sum: f32,
    sum_sq: f32,
    min: f32,
    max: f32,
}

impl CellSums {
    const EMPTY: CellSums = CellSums {
        count: 0.0,
        sum: 0.0,
        sum_sq: 0.0,
        min: f32::INFINITY,
        max: f32::NEG_INFINITY,
    };
}

/// Per-thread accumulators, reused frame after frame.
#[derive(Clone, Debug, Default)]
struct Partial {
    cells: Vec<CellSums>,
}

/// The smoothed surface of one frame.
#[derive(Clone, Debug, Default)]
pub struct SurfaceGrid {
    pub shape: Option<GridShape>,
    /// Points per cell.
    pub count: Vec<f32>,
    /// Smoothed offset from the reference profile (mm), sharpened at strong bends
    /// ([`SurfaceGrid::sharpen`]); NaN where the cell is a hole. What the surface's slopes
    /// (the chart's normals) are taken from.
    pub offset: Vec<f32>,
    /// The smoothed offset with the smoothing's own curvature bias taken out (mm), what the
    /// surface's positions are taken from; see [`SurfaceGrid::sharpen`]. NaN in holes.
    pub position: Vec<f32>,
    /// Gaussian-weighted point count around each cell.
    pub support: Vec<f32>,
    /// RMS of point residuals in each cell after smoothing (mm); NaN where empty.
    pub residual_rms: Vec<f32>,
    /// Support below which a cell of the mean area is a hole (each cell's own threshold
    /// scales with its area).
    pub min_support: f32,
    pub points_used: usize,
    pub points_rejected: usize,
    /// Per point: θ, φ (rad, view frame) and offset (mm; NaN when not on the liner).
    theta: Vec<f32>,
    phi: Vec<f32>,
    point_offset: Vec<f32>,
    /// Per point: its cell, [`NO_CELL`] when it is not on the liner or outside the grid.
    point_cell: Vec<u32>,
    radius_table: Vec<f32>,
    /// Reference distance from the section pole, r(φ), and cos φ, per grid column.
    column_radius: Vec<f32>,
    column_cos: Vec<f32>,
    /// Distance of the section pole from the axle (mm).
    centre_rho: f32,
    partials: Vec<Partial>,
    sum: Vec<f32>,
    sum_sq: Vec<f32>,
    min: Vec<f32>,
    max: Vec<f32>,
    scratch: Vec<f32>,
    kernel: Vec<f32>,
    /// Per cell: an empty cell (or the grid's edge) lies within the kernel's reach.
    near_empty: Vec<bool>,
    /// [`SurfaceGrid::point_spread`] of the frame's points as the outlier cut left them.
    point_spread: Option<f32>,
    /// The per-cell standard deviations [`SurfaceGrid::point_spread`] takes the median of.
    cell_spread: Vec<f32>,
    scratch_marks: Vec<bool>,
    /// The second smoothing's weights and weighted values ([`SurfaceGrid::sharpen`]).
    sharpen_weight: Vec<f32>,
    sharpen_value: Vec<f32>,
    /// Per cell, [`SurfaceGrid::reject_outliers`]'s allowance for one point's and for the
    /// points' scatter about the first smooth surface (mm), that surface's slope across the
    /// cell (mm per cell along θ and φ), and whether it bins the cell again point by point.
    point_allowance: Vec<f32>,
    scatter_allowance: Vec<f32>,
    cell_slope: Vec<[f32; 2]>,
    rebin: Vec<bool>,
    /// Per cell as binned, before any outlier was taken out: count, sum, sum of squares.
    binned: Vec<[f32; 3]>,
    /// The residuals [`SurfaceGrid::outlier_threshold`] takes the median of.
    residual_sample: Vec<f32>,
}

/// Gaussian taps for standard deviation `sigma` cells, out to 3σ, normalised.
fn gaussian_kernel(sigma: f64, out: &mut Vec<f32>) {
    out.clear();
    let radius = (3.0 * sigma).ceil().max(1.0) as i64;
    for k in -radius..=radius {
        out.push((-0.5 * (k as f64 / sigma).powi(2)).exp() as f32);
    }
    let total: f32 = out.iter().sum();
    for v in out.iter_mut() {
        *v /= total;
    }
}

/// How far above its own noise (standard deviations) the smoothing's bias must be before the
/// slopes take it out ([`SurfaceGrid::sharpen`]). Measured on the full-size agri plate:40
/// (map method; worst lug wall, map RMS): k = 3 4.39 / 0.317 mm, 8 4.23 / 0.311, 20 3.57 /
/// 0.307, 50 2.72 / 0.304, 150 2.84 / 0.304; without 4.93 / 0.310. Only the strongest bends
/// (a correction ≳ 0.5 mm at the suites' density and noise) are worth the twiced slopes'
/// noise.
pub const BEND_NOISE_MULTIPLE: f32 = 50.0;

/// Σ (g − g∗g)² over the 2D kernel g = a ⊗ a of the normalised 1D taps `a`: the variance of
/// the twicing correction S(w) − S(S(w)) per unit point variance at a cell of unit support.
fn twicing_noise_gain(taps: &[f32]) -> f32 {
    let n = taps.len();
    let r = n / 2;
    // b = a ∗ a, index m at offset m − (n − 1) = m − 2r; summed as it is formed (this runs
    // every frame, and the frame does not allocate).
    let b = |m: usize| -> f32 {
        (0..n)
            .filter_map(|i| {
                m.checked_sub(i)
                    .filter(|&j| j < n)
                    .map(|j| taps[i] * taps[j])
            })
            .sum()
    };
    let aa: f32 = taps.iter().map(|x| x * x).sum();
    let bb: f32 = (0..2 * n - 1).map(|m| b(m).powi(2)).sum();
    let ab: f32 = taps.iter().enumerate().map(|(i, x)| x * b(i + r)).sum();
    aa * aa - 2.0 * ab * ab + bb * bb
}

/// Separable convolution of a rows × cols field in place (zero outside), using `scratch`.
fn convolve(field: &mut [f32], rows: usize, cols: usize, kernel: &[f32], scratch: &mut Vec<f32>) {
    scratch.resize(field.len(), 0.0);
    let radius = kernel.len() / 2;
    // Along φ (contiguous).
    scratch
        .par_chunks_mut(cols)
        .zip(field.par_chunks(cols))
        .for_each(|(out, row)| {
            // Tap by tap over the whole row, so that the loop runs across the cells (it
            // vectorises) instead of along one cell's taps (a chain of dependent adds). Each
            // cell still sums its taps in the same order from zero: the same values.
            out.fill(0.0);
            for (k, &w) in kernel.iter().enumerate() {
                // Output c reads input c + k − radius.
                let (out_lo, in_lo) = if k < radius {
                    (radius - k, 0)
                } else {
                    (0, k - radius)
                };
                let len = cols.saturating_sub(out_lo.max(in_lo));
                if len == 0 {
                    continue;
                }
                for (o, &v) in out[out_lo..out_lo + len]
                    .iter_mut()
                    .zip(&row[in_lo..in_lo + len])
                {
                    *o += v * w;
                }
            }
        });
    // Along θ: each output row is a weighted sum of input rows.
    let src: &[f32] = scratch;
    field.par_chunks_mut(cols).enumerate().for_each(|(r, out)| {
        out.fill(0.0);
        let lo = r.saturating_sub(radius);
        let hi = (r + radius + 1).min(rows);
        for i in lo..hi {
            let w = kernel[i + radius - r];
            for (o, &v) in out.iter_mut().zip(&src[i * cols..(i + 1) * cols]) {
                *o += w * v;
            }
        }
    });
}

/// Ridge on the slopes of a lopsided cell's linear fit, as a share of its weight (cells²):
/// keeps the fit defined over a sliver of data one cell wide, against a second moment of
/// about one (σ = one cell) over even data.
const LOPSIDED_SLOPE_RIDGE: f64 = 0.01;

/// `near_empty[k]`: an empty cell, or the outside of the grid, lies within `radius` cells of
/// cell k along both θ and φ (the kernel's square). Two passes: along φ from the nearest
/// empty cell on either side, then along θ over the rows within reach.
fn mark_near_empty(
    count: &[f32],
    rows: usize,
    cols: usize,
    radius: usize,
    near_empty: &mut Vec<bool>,
    along_phi: &mut Vec<bool>,
) {
    // Along φ: whether the row holds an empty cell (or its end) within reach of each cell.
    along_phi.clear();
    along_phi.resize(rows * cols, false);
    along_phi
        .par_chunks_mut(cols)
        .zip(count.par_chunks(cols))
        .for_each(|(out, row)| {
            let mut last_empty: Option<usize> = None;
            for (c, o) in out.iter_mut().enumerate() {
                if row[c] == 0.0 {
                    last_empty = Some(c);
                }
                let behind = last_empty.is_some_and(|e| c - e <= radius) || c < radius;
                *o = behind;
            }
            let mut next_empty: Option<usize> = None;
            for c in (0..cols).rev() {
                if row[c] == 0.0 {
                    next_empty = Some(c);
                }
                let ahead = next_empty.is_some_and(|e| e - c <= radius) || c + radius >= cols;
                out[c] |= ahead;
            }
        });
    // Along θ: any row within reach marked.
    near_empty.clear();
    near_empty.resize(rows * cols, false);
    let marks: &[bool] = along_phi;
    near_empty
        .par_chunks_mut(cols)
        .enumerate()
        .for_each(|(r, out)| {
            if r < radius || r + radius >= rows {
                out.fill(true);
                return;
            }
            for i in r - radius..=r + radius {
                for (o, &m) in out.iter_mut().zip(&marks[i * cols..(i + 1) * cols]) {
                    *o |= m;
                }
            }
        });
}

/// The binned points of a rows × cols grid: per cell, their count and the sum of their
/// offsets (mm).
#[derive(Clone, Copy)]
struct Bins<'a> {
    count: &'a [f32],
    sum: &'a [f32],
    rows: usize,
    cols: usize,
}

/// The level at cell (r, c) of the plane fitted by weighted least squares to the means of
/// the cells around it, each weighted by its point count and the kernel (index units), its
/// step from the weighted mean (the local-constant level) shrunk by its own signal to noise;
/// `None` when the weights do not pin a plane down.
///
/// The step is what the slope says about the rim, and where the data are a sliver (a corner
/// or the far end of the view) it is mostly the noise of extrapolating a slope: shrunk by
/// δ²/(δ² + v) (v the variance the plane adds to the level for points of variance
/// `point_variance`), it stays whole where the slope is clear and fades where it is not. (At the far end of the
/// synthetic agri plate:10's view, where the data are thinnest, the worst node of the map
/// estimate was 1.7 mm off the truth with the local-constant fit, 3.1 mm with the plane
/// unshrunk and 2.7 mm shrunk; everywhere else the shrunk plane is as good as the unshrunk.)
fn local_linear_level(
    bins: &Bins,
    kernel: &[f32],
    r: usize,
    c: usize,
    point_variance: f64,
) -> Option<f32> {
    let Bins {
        count,
        sum,
        rows,
        cols,
    } = *bins;
    let radius = kernel.len() / 2;
    let (r_lo, r_hi) = (r.saturating_sub(radius), (r + radius + 1).min(rows));
    let (c_lo, c_hi) = (c.saturating_sub(radius), (c + radius + 1).min(cols));
    // Normal equations of (a, b, d) in a + b·x + d·y, x along θ and y along φ (cells), with
    // weights w = k·n, and Σ k²·n·[1 x y]ᵀ[1 x y], which the variance of the fit needs (a cell
    // mean of n points has variance σ²/n). Summed as f32 scalars a row at a time, without a
    // branch on empty cells (their weight is zero), so that the row loop vectorises: this
    // runs on every cell round every rim, every frame.
    let mut sums = [0.0f32; 15];
    for i in r_lo..r_hi {
        let kr = kernel[i + radius - r];
        let x = i as f32 - r as f32;
        let row = i * cols;
        let mut row_sums = [0.0f32; 8];
        for j in c_lo..c_hi {
            let k = kernel[j + radius - c];
            let y = j as f32 - c as f32;
            let (w, q, t) = (k * count[row + j], k * k * count[row + j], k * sum[row + j]);
            row_sums[0] += w;
            row_sums[1] += w * y;
            row_sums[2] += w * y * y;
            row_sums[3] += q;
            row_sums[4] += q * y;
            row_sums[5] += q * y * y;
            row_sums[6] += t;
            row_sums[7] += t * y;
        }
        let (kq, x2) = (kr * kr, x * x);
        let [w0, w1, w2, q0, q1, q2, t0, t1] = row_sums;
        for (total, term) in sums.iter_mut().zip([
            kr * w0,
            kr * w0 * x,
            kr * w1,
            kr * w0 * x2,
            kr * w1 * x,
            kr * w2,
            kq * q0,
            kq * q0 * x,
            kq * q1,
            kq * q0 * x2,
            kq * q1 * x,
            kq * q2,
            kr * t0,
            kr * t0 * x,
            kr * t1,
        ]) {
            *total += term;
        }
    }
    let [
        s0,
        sx,
        sy,
        sxx,
        sxy,
        syy,
        q0,
        qx,
        qy,
        qxx,
        qxy,
        qyy,
        t0,
        tx,
        ty,
    ] = sums.map(|v| v as f64);
    let mut normal = nalgebra::Matrix3::new(s0, sx, sy, sx, sxx, sxy, sy, sxy, syy);
    let spread = nalgebra::Matrix3::new(q0, qx, qy, qx, qxx, qxy, qy, qxy, qyy);
    let rhs = nalgebra::Vector3::new(t0, tx, ty);
    let s0 = normal[(0, 0)];
    if s0 <= 0.0 {
        return None;
    }
    let constant = rhs[0] / s0;
    let ridge = LOPSIDED_SLOPE_RIDGE * s0;
    normal[(1, 1)] += ridge;
    normal[(2, 2)] += ridge;
    let inverse = normal.try_inverse()?;
    let linear = (inverse * rhs)[0];
    let row = inverse.row(0);
    let variance_linear = point_variance * (row * spread * row.transpose())[0];
    let variance_constant = point_variance * spread[(0, 0)] / (s0 * s0);
    // The step's own variance: what the plane adds (the constant fit is nested in it).
    let noise = (variance_linear - variance_constant).max(0.0);
    let step = linear - constant;
    let shrink = if step == 0.0 {
        0.0
    } else {
        step * step / (step * step + noise)
    };
    let level = (constant + shrink * step) as f32;
    level.is_finite().then_some(level)
}

/// The grid's cells by (θ, φ), with the steps inverted once.
pub struct CellLookup<'a> {
    grid: &'a SurfaceGrid,
    theta_start: f64,
    inv_theta_step: f64,
    phi_start: f64,
    inv_phi_step: f64,
    rows: usize,
    cols: usize,
}

impl CellLookup<'_> {
    /// Points in the cell holding (θ, φ) and their RMS residual from the smooth surface (mm;
    /// NaN without points).
    #[inline(always)]
    pub fn stats(&self, theta: f64, phi: f64) -> (f32, f32) {
        let r = (theta - self.theta_start) * self.inv_theta_step;
        let c = (phi - self.phi_start) * self.inv_phi_step;
        if !(r >= 0.0 && c >= 0.0) || r as usize >= self.rows || c as usize >= self.cols {
            return (0.0, f32::NAN);
        }
        let k = r as usize * self.cols + c as usize;
        (self.grid.count[k], self.grid.residual_rms[k])
    }
}

/// Grid coordinates of a point, precomputed for the hot loops.
#[derive(Clone, Copy)]
struct CellMap {
    theta_start: f32,
    inv_theta_step: f32,
    phi_start: f32,
    inv_phi_step: f32,
    rows: f32,
    cols: f32,
    stride: usize,
}

impl CellMap {
    fn new(shape: &GridShape) -> Self {
        CellMap {
            theta_start: shape.theta_start as f32,
            inv_theta_step: (1.0 / shape.theta_step) as f32,
            phi_start: shape.phi_start as f32,
            inv_phi_step: (1.0 / shape.phi_step) as f32,
            rows: shape.rows as f32,
            cols: shape.cols as f32,
            stride: shape.cols,
        }
    }

    /// Cell index, or `None` outside the grid. Bounds are tested in floating point: a
    /// saturating float-to-int conversion per test would double the cost of the bin pass.
    #[inline(always)]
    fn cell(&self, theta: f32, phi: f32) -> Option<usize> {
        let r = (theta - self.theta_start) * self.inv_theta_step;
        let c = (phi - self.phi_start) * self.inv_phi_step;
        (r >= 0.0 && c >= 0.0 && r < self.rows && c < self.cols)
            .then(|| r as i32 as usize * self.stride + c as i32 as usize)
    }
}

/// The span of the points on the liner, (θ min, θ max, φ min, φ max), before any point.
const EMPTY_SPAN: [f32; 4] = [f32::MAX, f32::MIN, f32::MAX, f32::MIN];

/// The reference profile as the polar pass reads it.
struct ProfileLookup<'a> {
    /// r(φ) at the profile's samples (mm).
    table: &'a [f32],
    centre: f32,
    phi_start: f32,
    inv_phi_step: f32,
    last: f32,
    max_offset: f32,
}

/// One chunk's outputs of the polar pass.
struct PolarChunk<'a> {
    theta: &'a mut [f32],
    phi: &'a mut [f32],
    offset: &'a mut [f32],
}

avx2_where_available! {
    /// The polar pass over one chunk, compiled for the best vector unit the machine has (the
    /// loops are written to vectorise).
    fn polar_chunk(
        points: &[Point],
        m: &[[f64; 4]; 3],
        lookup: &ProfileLookup,
        out: PolarChunk,
    ) -> [f32; 4] = polar_chunk_generic
}

/// Polar coordinates (θ, φ) and offset from the profile of each point; NaN offset when the
/// point is not on the liner. Returns the span of the points on the liner.
#[inline(always)]
fn polar_chunk_generic(
    pts: &[Point],
    m: &[[f64; 4]; 3],
    lookup: &ProfileLookup,
    out: PolarChunk,
) -> [f32; 4] {
    let centre = lookup.centre;
    // Rigid transform in f64 (camera frames may be far from the tyre), then f32
    // structure-of-arrays for the vectorised part.
    let mut x = [0f32; CHUNK];
    let mut y = [0f32; CHUNK];
    let mut z = [0f32; CHUNK];
    for (k, q) in pts.iter().enumerate() {
        x[k] = (m[0][0] * q.x + m[0][1] * q.y + m[0][2] * q.z + m[0][3]) as f32;
        y[k] = (m[1][0] * q.x + m[1][1] * q.y + m[1][2] * q.z + m[1][3]) as f32;
        z[k] = (m[2][0] * q.x + m[2][1] * q.y + m[2][2] * q.z + m[2][3]) as f32;
    }
    let len = pts.len();
    let (theta, phi, offset) = (
        &mut out.theta[..len],
        &mut out.phi[..len],
        &mut out.offset[..len],
    );
    let (x, y, z) = (&x[..len], &y[..len], &z[..len]);
    for k in 0..len {
        let rho = (x[k] * x[k] + y[k] * y[k]).sqrt();
        theta[k] = fast_atan2_f32(y[k], x[k]);
        let dr = rho - centre;
        phi[k] = fast_atan2_f32(z[k], dr);
        offset[k] = (dr * dr + z[k] * z[k]).sqrt();
    }
    profile_offsets(phi, offset, lookup);
    liner_span(theta, phi, offset)
}

/// Each point's offset from the profile, `distance − r(φ)` with r interpolated linearly in the
/// table; NaN where φ is off the table or the offset beyond `max_offset`. As scalar code this
/// loop, with the span it then kept, was two thirds of the polar pass (1.6 of 2.3 ms for
/// 300 000 points on one thread): the table reads are a gather, which the compiler does not
/// vectorise. On x86-64 with AVX2 it is written with the gather instruction; the arithmetic
/// is the same, step for step, and so are the results.
fn profile_offsets(phi: &[f32], offset: &mut [f32], lookup: &ProfileLookup) {
    assert_eq!(phi.len(), offset.len(), "one offset per point");
    #[cfg(target_arch = "x86_64")]
    if (2..=i32::MAX as usize).contains(&lookup.table.len())
        && std::arch::is_x86_feature_detected!("avx2")
    {
        let whole = phi.len() / GATHER_LANES * GATHER_LANES;
        // SAFETY: the CPU has AVX2 (checked just above), and the table at least two entries
        // and indices that fit an i32.
        unsafe { profile_offsets_avx2(&phi[..whole], &mut offset[..whole], lookup) };
        profile_offsets_scalar(&phi[whole..], &mut offset[whole..], lookup);
        return;
    }
    profile_offsets_scalar(phi, offset, lookup);
}

/// Lanes of the gather in [`profile_offsets_avx2`].
const GATHER_LANES: usize = 8;

#[inline(always)]
fn profile_offsets_scalar(phi: &[f32], offset: &mut [f32], lookup: &ProfileLookup) {
    let ProfileLookup {
        table,
        phi_start,
        inv_phi_step,
        last,
        max_offset,
        ..
    } = *lookup;
    let below_last = table.len().saturating_sub(2);
    for (p, o) in phi.iter().zip(offset.iter_mut()) {
        let xi = (p - phi_start) * inv_phi_step;
        let inside = xi >= 0.0 && xi <= last;
        let xc = xi.clamp(0.0, last - 1.0);
        let i = (xc as i32 as usize).min(below_last);
        let f = xi.clamp(0.0, last) - i as f32;
        let (r0, r1) = (table[i], table[i + 1]);
        let w = *o - (r0 + f * (r1 - r0));
        let ok = inside && w.abs() <= max_offset;
        *o = if ok { w } else { f32::NAN };
    }
}

/// [`profile_offsets_scalar`] eight points at a time. The clamps are `max`/`min` with the
/// bound second, which take a NaN to the bound where `f32::clamp` keeps it: such a point is
/// not `inside`, so its offset is NaN either way, and its index is 0 as `NaN as i32` is.
///
/// # Safety
/// The CPU must have AVX2, `lookup.table` from two to `i32::MAX` entries and `phi`, `offset`
/// a whole number of [`GATHER_LANES`] each, of the same length.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn profile_offsets_avx2(phi: &[f32], offset: &mut [f32], lookup: &ProfileLookup) {
    use std::arch::x86_64::*;
    let table = lookup.table;
    debug_assert!(table.len() >= 2 && phi.len() == offset.len());
    debug_assert!(phi.len() % GATHER_LANES == 0);
    let start = _mm256_set1_ps(lookup.phi_start);
    let inv_step = _mm256_set1_ps(lookup.inv_phi_step);
    let zero = _mm256_setzero_ps();
    let last = _mm256_set1_ps(lookup.last);
    let last_cell = _mm256_set1_ps(lookup.last - 1.0);
    let below_last = _mm256_set1_epi32((table.len() - 2) as i32);
    let one = _mm256_set1_epi32(1);
    let max_offset = _mm256_set1_ps(lookup.max_offset);
    let nan = _mm256_set1_ps(f32::NAN);
    let magnitude = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
    for k in (0..phi.len()).step_by(GATHER_LANES) {
        // SAFETY (all of the loop): k + 8 ≤ len for both slices; every table index lies in
        // 0 ..= len − 2 (the min below), so index + 1 is in the table too.
        unsafe {
            let xi = _mm256_mul_ps(
                _mm256_sub_ps(_mm256_loadu_ps(phi.as_ptr().add(k)), start),
                inv_step,
            );
            let inside = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(xi, zero),
                _mm256_cmp_ps::<_CMP_LE_OQ>(xi, last),
            );
            let xc = _mm256_min_ps(_mm256_max_ps(xi, zero), last_cell);
            let i = _mm256_min_epi32(_mm256_cvttps_epi32(xc), below_last);
            let f = _mm256_sub_ps(
                _mm256_min_ps(_mm256_max_ps(xi, zero), last),
                _mm256_cvtepi32_ps(i),
            );
            let r0 = _mm256_i32gather_ps::<4>(table.as_ptr(), i);
            let r1 = _mm256_i32gather_ps::<4>(table.as_ptr(), _mm256_add_epi32(i, one));
            let at = offset.as_mut_ptr().add(k);
            let w = _mm256_sub_ps(
                _mm256_loadu_ps(at),
                _mm256_add_ps(r0, _mm256_mul_ps(f, _mm256_sub_ps(r1, r0))),
            );
            let near = _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_and_ps(w, magnitude), max_offset);
            _mm256_storeu_ps(at, _mm256_blendv_ps(nan, w, _mm256_and_ps(inside, near)));
        }
    }
}

/// Lanes of [`liner_span`]'s running extremes.
const SPAN_LANES: usize = 8;

/// The span (θ min, θ max, φ min, φ max) of the points with an offset (those on the liner).
/// The running extremes are kept per lane with plain comparisons, which vectorise: one chain
/// through `f32::min`, whose NaN rule takes a compare and a blend after each step, would be
/// several cycles a point.
#[inline(always)]
fn liner_span(theta: &[f32], phi: &[f32], offset: &[f32]) -> [f32; 4] {
    let mut low_theta = [f32::MAX; SPAN_LANES];
    let mut high_theta = [f32::MIN; SPAN_LANES];
    let mut low_phi = [f32::MAX; SPAN_LANES];
    let mut high_phi = [f32::MIN; SPAN_LANES];
    let mut add = |t: &[f32], p: &[f32], o: &[f32]| {
        for l in 0..t.len().min(SPAN_LANES) {
            let on_liner = !o[l].is_nan();
            low_theta[l] = lower(low_theta[l], t[l], on_liner);
            high_theta[l] = higher(high_theta[l], t[l], on_liner);
            low_phi[l] = lower(low_phi[l], p[l], on_liner);
            high_phi[l] = higher(high_phi[l], p[l], on_liner);
        }
    };
    let (t, p, o) = (
        theta.chunks_exact(SPAN_LANES),
        phi.chunks_exact(SPAN_LANES),
        offset.chunks_exact(SPAN_LANES),
    );
    let rest = (t.remainder(), p.remainder(), o.remainder());
    for ((t, p), o) in t.zip(p).zip(o) {
        add(t, p, o);
    }
    add(rest.0, rest.1, rest.2);
    let low = |v: [f32; SPAN_LANES]| v.into_iter().fold(f32::MAX, |a, b| lower(a, b, true));
    let high = |v: [f32; SPAN_LANES]| v.into_iter().fold(f32::MIN, |a, b| higher(a, b, true));
    [
        low(low_theta),
        high(high_theta),
        low(low_phi),
        high(high_phi),
    ]
}

/// `x` where `take` and it is below `current`, else `current`: a select, not `f32::min`.
#[inline(always)]
fn lower(current: f32, x: f32, take: bool) -> f32 {
    if take && x < current { x } else { current }
}

/// `x` where `take` and it is above `current`, else `current`.
#[inline(always)]
fn higher(current: f32, x: f32, take: bool) -> f32 {
    if take && x > current { x } else { current }
}

impl SurfaceGrid {
    /// Bins `points` over the profile, smooths, rejects outliers, smooths again.
    ///
    /// `points` are in the camera frame; `view_from_camera` takes them into the view frame.
    /// The grid covers the span of θ and φ of the points on the liner.
    pub fn fit(
        &mut self,
        points: &[Point],
        view_from_camera: &Isometry3<f64>,
        profile: &PolarProfile,
        settings: &SurfaceGridSettings,
    ) {
        let span = self.polar_pass(points, view_from_camera, profile, settings.max_offset_mm);
        let shape = shape_for_span(span, profile, settings.cell_mm);
        self.shape = Some(shape);
        self.centre_rho = profile.centre_rho as f32;
        self.column_radius.clear();
        self.column_cos.clear();
        for c in 0..shape.cols {
            let phi = shape.phi_start + (c as f64 + 0.5) * shape.phi_step;
            let r = profile.radius_at(phi).unwrap_or(0.0);
            self.column_radius.push(r as f32);
            self.column_cos.push(phi.cos() as f32);
        }
        let map = CellMap::new(&shape);
        self.accumulate(&map);
        self.binned.clear();
        self.binned
            .extend((0..self.count.len()).map(|c| [self.count[c], self.sum[c], self.sum_sq[c]]));
        let points_binned = self.points_used;
        self.smooth(&shape, settings);
        // The first smooth surface carries the outliers' pull, and so does the spread about
        // it: the cut is made again, from the cells as binned, about the surface and with the
        // spread of the points it kept, until the spread settles.
        let mut threshold = self.outlier_threshold(settings);
        for round in 1..=OUTLIER_ROUNDS {
            self.reject_outliers(threshold, &shape);
            self.smooth(&shape, settings);
            let next = self.outlier_threshold(settings);
            if round == OUTLIER_ROUNDS || next >= SETTLED_THRESHOLD * threshold {
                break;
            }
            threshold = next;
            for (c, &[count, sum, sum_sq]) in self.binned.iter().enumerate() {
                (self.count[c], self.sum[c], self.sum_sq[c]) = (count, sum, sum_sq);
            }
            self.points_rejected -= points_binned - self.points_used;
            self.points_used = points_binned;
        }
        self.point_spread = self.point_spread();
        // Only the final surface: the outlier cut (at least 4σ) is wider than the rims' bias,
        // and refitting them before it too changed the synthetic plates' estimates by at most
        // 0.004 mm RMS for twice the cost.
        self.level_lopsided_cells(&shape);
        self.sharpen(&shape, settings);
        self.residuals(&shape);
    }

    /// Polar coordinates and offset of every point; returns the span (θ min, θ max, φ min,
    /// φ max) of the points on the liner.
    fn polar_pass(
        &mut self,
        points: &[Point],
        view_from_camera: &Isometry3<f64>,
        profile: &PolarProfile,
        max_offset: f64,
    ) -> [f32; 4] {
        let n = points.len();
        for v in [&mut self.theta, &mut self.phi, &mut self.point_offset] {
            v.resize(n, 0.0);
        }
        self.radius_table.clear();
        self.radius_table
            .extend(profile.radius.iter().map(|&r| r as f32));
        let table = &self.radius_table[..];
        let m = view_from_camera.rotation.to_rotation_matrix().into_inner();
        let t = view_from_camera.translation.vector;
        let m = [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)], t.x],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)], t.y],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)], t.z],
        ];
        let lookup = ProfileLookup {
            table,
            centre: profile.centre_rho as f32,
            phi_start: profile.phi_start as f32,
            inv_phi_step: (1.0 / profile.phi_step) as f32,
            last: (table.len() - 1) as f32,
            max_offset: max_offset as f32,
        };
        self.theta
            .par_chunks_mut(CHUNK)
            .zip(self.phi.par_chunks_mut(CHUNK))
            .zip(self.point_offset.par_chunks_mut(CHUNK))
            .zip(points.par_chunks(CHUNK))
            .map(|(((theta, phi), offset), pts)| {
                let out = PolarChunk { theta, phi, offset };
                polar_chunk(pts, &m, &lookup, out)
            })
            .reduce(
                || EMPTY_SPAN,
                |a, b| {
                    [
                        a[0].min(b[0]),
                        a[1].max(b[1]),
                        a[2].min(b[2]),
                        a[3].max(b[3]),
                    ]
                },
            )
    }

    /// Count, sum, sum of squares, min and max of the offsets per cell, in parallel into
    /// per-thread partials, and each point's cell. One pass over the points: outliers are
    /// removed afterwards from the cells that have any (see [`SurfaceGrid::reject_outliers`]),
    /// which is what keeps the frame within budget.
    fn accumulate(&mut self, map: &CellMap) {
        let cells = map.stride * map.rows as usize;
        let threads = rayon::current_num_threads().max(1);
        self.partials.resize_with(threads, Partial::default);
        let n = self.theta.len();
        let per_thread = n.div_ceil(threads).max(1);
        // One chunk for every partial, the last ones padded past the points: each partial is
        // cleared and sized, points or not.
        self.point_cell.clear();
        self.point_cell.resize(threads * per_thread, NO_CELL);
        let (theta, phi, offset) = (&self.theta, &self.phi, &self.point_offset);
        self.partials
            .par_iter_mut()
            .zip(self.point_cell.par_chunks_mut(per_thread))
            .enumerate()
            .for_each(|(t, (part, point_cell))| {
                part.cells.clear();
                part.cells.resize(cells, CellSums::EMPTY);
                // Zipped slices rather than indices: without a bounds check per point and
                // array the loop takes about 1.5 ms for 300 000 points on one thread, not
                // 2.2 (BENCHMARKS.md, stop 39).
                let first = (t * per_thread).min(n);
                let last = (first + per_thread).min(n);
                let points = theta[first..last]
                    .iter()
                    .zip(&phi[first..last])
                    .zip(&offset[first..last]);
                for (((&theta, &phi), &w), cell_of_point) in points.zip(point_cell.iter_mut()) {
                    if !w.is_finite() {
                        continue;
                    }
                    if let Some(c) = map.cell(theta, phi) {
                        *cell_of_point = c as u32;
                        let cell = &mut part.cells[c];
                        cell.count += 1.0;
                        cell.sum += w;
                        cell.sum_sq += w * w;
                        // `w` is finite: plain comparisons, without `f32::min`'s NaN rule
                        // in the chain from one point of a cell to the next.
                        cell.min = lower(cell.min, w, true);
                        cell.max = higher(cell.max, w, true);
                    }
                }
            });
        for v in [&mut self.count, &mut self.sum, &mut self.sum_sq] {
            v.clear();
            v.resize(cells, 0.0);
        }
        self.min.clear();
        self.min.resize(cells, f32::INFINITY);
        self.max.clear();
        self.max.resize(cells, f32::NEG_INFINITY);
        // The partials summed in parallel over the cells, in the same order in every cell.
        let partials = &self.partials;
        self.count
            .par_chunks_mut(MERGE_CELLS)
            .zip(self.sum.par_chunks_mut(MERGE_CELLS))
            .zip(self.sum_sq.par_chunks_mut(MERGE_CELLS))
            .zip(self.min.par_chunks_mut(MERGE_CELLS))
            .zip(self.max.par_chunks_mut(MERGE_CELLS))
            .enumerate()
            .for_each(|(chunk, ((((count, sum), sum_sq), min), max))| {
                let first = chunk * MERGE_CELLS;
                for part in partials {
                    let cells = &part.cells[first..first + count.len()];
                    for (i, cell) in cells.iter().enumerate() {
                        count[i] += cell.count;
                        sum[i] += cell.sum;
                        sum_sq[i] += cell.sum_sq;
                        min[i] = min[i].min(cell.min);
                        max[i] = max[i].max(cell.max);
                    }
                }
            });
        self.points_used = self.count.iter().map(|&c| c as usize).sum::<usize>();
        self.points_rejected = n - self.points_used;
    }

    /// Removes outliers against the first smooth surface: every point farther than
    /// `threshold` (plus the surface's own change across its cell) from where that surface
    /// is at the point (its cell's level and slope) is taken out of its cell's sums, and a
    /// cell whose remaining points still scatter beyond the threshold (two sheets in one
    /// cell) is dropped whole.
    ///
    /// The binning keeps only sums and extremes, so a cell whose extremes both lie within
    /// `threshold` of its level is clean as binned (the slope moves the surface by at most
    /// half the change across the cell); only the cells with a point beyond it are binned
    /// again, point by point, and a cloud without outliers costs no second pass. Against the
    /// cell's level alone, the cut took real surface out of the cells of a loaded shoulder
    /// (steep in the grid).
    ///
    /// Before, a cell's extremes alone were taken out, one per side, and a cell that still
    /// scattered was dropped: with two outliers on one side of a cell that threw its good
    /// points away with them, and at 16 points a cell and 3 % outliers the surface kept
    /// about two fifths of the outliers (BENCHMARKS.md, stop 37).
    ///
    /// A surface steep in the grid (the shoulders beside a crown pressed 40 mm in, seen from
    /// the section pole) spreads a cell's points over the surface's own change across the
    /// cell; that spread is not noise, so the tests allow for it.
    fn reject_outliers(&mut self, threshold: f32, shape: &GridShape) {
        let cols = shape.cols;
        let rows = shape.rows;
        let cells = rows * cols;
        // Per cell: the allowance of a point (NaN: the whole cell goes, or it is empty) and
        // of the points' scatter, and whether a point of it lies beyond its allowance.
        self.point_allowance.clear();
        self.point_allowance.resize(cells, f32::NAN);
        self.scatter_allowance.clear();
        self.scatter_allowance.resize(cells, 0.0);
        self.cell_slope.clear();
        self.cell_slope.resize(cells, [0.0, 0.0]);
        self.rebin.clear();
        self.rebin.resize(cells, false);
        let mut rejected = 0usize;
        let mut any_rebinned = false;
        for c in 0..cells {
            if self.count[c] == 0.0 {
                continue;
            }
            let s = self.offset[c];
            if !s.is_finite() {
                rejected += self.count[c] as usize;
                self.count[c] = 0.0;
                self.sum[c] = 0.0;
                self.sum_sq[c] = 0.0;
                continue;
            }
            let slope = {
                let (r, k) = (c / cols, c % cols);
                let step = |a: usize, b: usize| {
                    let d = 0.5 * (self.offset[b] - self.offset[a]);
                    if d.is_finite() { d } else { 0.0 }
                };
                let along_theta = if r > 0 && r + 1 < rows {
                    step(c - cols, c + cols)
                } else {
                    0.0
                };
                let along_phi = if k > 0 && k + 1 < cols {
                    step(c - 1, c + 1)
                } else {
                    0.0
                };
                [along_theta, along_phi]
            };
            self.cell_slope[c] = slope;
            let change = slope[0].abs() + slope[1].abs();
            // Points of a cell lie up to half a cell's change from its centre; their spread
            // is the change over √12.
            const HALF: f32 = 0.5;
            let uniform_sd = 1.0 / 12f32.sqrt();
            let allowance = threshold + HALF * change;
            self.point_allowance[c] = allowance;
            self.scatter_allowance[c] = threshold + uniform_sd * change;
            if (self.max[c] - s).abs() > threshold || (self.min[c] - s).abs() > threshold {
                self.rebin[c] = true;
                any_rebinned = true;
            }
        }
        if any_rebinned {
            rejected += self.rebin_within_allowance(&CellMap::new(shape));
        }
        for c in 0..cells {
            let n = self.count[c];
            if n > 0.0 {
                let s = self.offset[c];
                let mean = self.sum[c] / n;
                let var = (self.sum_sq[c] / n - mean * mean).max(0.0);
                if (mean - s).abs() > self.point_allowance[c]
                    || var.sqrt() > self.scatter_allowance[c]
                {
                    rejected += n as usize;
                    self.count[c] = 0.0;
                    self.sum[c] = 0.0;
                    self.sum_sq[c] = 0.0;
                }
            } else {
                self.sum[c] = 0.0;
                self.sum_sq[c] = 0.0;
            }
        }
        self.points_used -= rejected.min(self.points_used);
        self.points_rejected += rejected;
    }

    /// Bins the cells marked in `rebin` again from their points within `point_allowance` of
    /// the first smooth surface where it is at the point, in parallel into the per-thread
    /// partials; returns how many of their points it left out.
    fn rebin_within_allowance(&mut self, map: &CellMap) -> usize {
        let cells = self.count.len();
        let per_thread = self.point_cell.len() / self.partials.len().max(1);
        let (theta, phi, offset) = (&self.theta, &self.phi, &self.point_offset);
        let (rebin, allowance) = (&self.rebin, &self.point_allowance);
        let (level, slope) = (&self.offset, &self.cell_slope);
        // The first smooth surface at a point of cell `c`: its level at the cell's centre
        // and its slope times the point's place in the cell (−½ to ½ cell each way).
        let surface_at = |k: usize, c: usize| -> f32 {
            let (row, col) = ((c / map.stride) as f32, (c % map.stride) as f32);
            let along_theta = (theta[k] - map.theta_start) * map.inv_theta_step - (row + 0.5);
            let along_phi = (phi[k] - map.phi_start) * map.inv_phi_step - (col + 0.5);
            level[c] + slope[c][0] * along_theta + slope[c][1] * along_phi
        };
        self.partials
            .par_iter_mut()
            .zip(self.point_cell.par_chunks(per_thread))
            .enumerate()
            .for_each(|(t, (part, point_cell))| {
                part.cells.clear();
                part.cells.resize(cells, CellSums::EMPTY);
                let first = t * per_thread;
                for (k, &c) in (first..).zip(point_cell) {
                    // The cell (`NO_CELL` past the last one) first: most are not binned again.
                    let c = c as usize;
                    if c < cells && rebin[c] && (offset[k] - surface_at(k, c)).abs() <= allowance[c]
                    {
                        let w = offset[k];
                        let cell = &mut part.cells[c];
                        cell.count += 1.0;
                        cell.sum += w;
                        cell.sum_sq += w * w;
                    }
                }
            });
        let mut left_out = 0usize;
        for c in (0..cells).filter(|&c| self.rebin[c]) {
            let before = self.count[c];
            let (mut count, mut sum, mut sum_sq) = (0.0f32, 0.0f32, 0.0f32);
            for part in &self.partials {
                let cell = &part.cells[c];
                count += cell.count;
                sum += cell.sum;
                sum_sq += cell.sum_sq;
            }
            left_out += (before - count) as usize;
            self.count[c] = count;
            self.sum[c] = sum;
            self.sum_sq[c] = sum_sq;
        }
        left_out
    }

    fn smooth(&mut self, shape: &GridShape, settings: &SurfaceGridSettings) {
        gaussian_kernel(settings.smoothing_mm / settings.cell_mm, &mut self.kernel);
        self.support.clear();
        self.support.extend_from_slice(&self.count);
        convolve(
            &mut self.support,
            shape.rows,
            shape.cols,
            &self.kernel,
            &mut self.scratch,
        );
        self.offset.clear();
        self.offset.extend_from_slice(&self.sum);
        convolve(
            &mut self.offset,
            shape.rows,
            shape.cols,
            &self.kernel,
            &mut self.scratch,
        );
        // A gap of width g in otherwise even data keeps, at its middle, about the fraction
        // exp(−g²/(8σ²)) of the full support; below that the surface is not bridged. The full
        // support of a cell scales with its area, ρ·R·dθ·dφ (R = r(φ) + w from the section
        // pole, ρ = centre + R cos φ from the axle): a loaded crown pressed 40 mm towards the
        // pole has cells of half the crown's area, and a threshold from the mean count alone
        // made holes of it.
        let cols = shape.cols;
        let (column_radius, column_cos) = (&self.column_radius[..cols], &self.column_cos[..cols]);
        let centre_rho = self.centre_rho;
        // The area of the cell in column `c` (the grid is read row by row, so no division
        // finds it).
        let area = move |c: usize, offset_sum: f32, support: f32| -> f32 {
            let w = if support > 0.0 {
                offset_sum / support
            } else {
                0.0
            };
            let distance = (column_radius[c] + w).max(0.0);
            (centre_rho + distance * column_cos[c]).max(0.0) * distance
        };
        let (mut points, mut total_area, mut occupied) = (0.0f64, 0.0f64, 0usize);
        let rows = self
            .count
            .chunks(cols)
            .zip(self.offset.chunks(cols))
            .zip(self.support.chunks(cols));
        for ((count, offset), support) in rows {
            for (c, ((&k, &o), &s)) in count.iter().zip(offset).zip(support).enumerate() {
                if k > 0.0 {
                    points += k as f64;
                    total_area += area(c, o, s) as f64;
                    occupied += 1;
                }
            }
        }
        let density = if total_area > 0.0 {
            points / total_area
        } else {
            0.0
        };
        let (g, s) = (settings.max_gap_mm, settings.smoothing_mm);
        let fraction = density * (-(g * g) / (8.0 * s * s)).exp();
        self.min_support = (fraction * total_area / occupied.max(1) as f64) as f32;
        let fraction = fraction as f32;
        self.offset
            .par_chunks_mut(cols)
            .zip(self.support.par_chunks(cols))
            .for_each(|(offset, support)| {
                for (c, (o, &s)) in offset.iter_mut().zip(support).enumerate() {
                    let needed = fraction * area(c, *o, s);
                    *o = if s > 0.0 && s >= needed {
                        *o / s
                    } else {
                        f32::NAN
                    };
                }
            });
    }

    /// Refits the cells whose kernel reaches an empty cell (a hole's rim, the edge of the
    /// view) as the local linear fit of the same Gaussian-weighted cell means.
    ///
    /// The normalised convolution is a local *constant* fit: where the data lie on one side
    /// only it returns their weighted mean, which sits a kernel's reach inside the rim, and the
    /// smooth surface goes flat towards the rim. Under a load the liner slopes away from the
    /// reference profile, so next to a hole on the synthetic agri plate:40 the chart's normals
    /// were 11.5° (median) off the plane of the cloud's own points within 1.5 mm of the rim
    /// and 5.5° at 3–5 mm, and a 40 mm lug offset along them landed up to 7 mm off; the rim
    /// normals pass ([`super::rim_normals`]) then fitted its planes to nodes already bent.
    /// Refitted, 2.7° and 1.7°. A local linear fit has no such first-order bias, and over even
    /// data it is the normalised convolution itself, so the interior is left as it was.
    fn level_lopsided_cells(&mut self, shape: &GridShape) {
        let (rows, cols) = (shape.rows, shape.cols);
        let radius = self.kernel.len() / 2;
        if rows == 0 || cols == 0 {
            return;
        }
        mark_near_empty(
            &self.count,
            rows,
            cols,
            radius,
            &mut self.near_empty,
            &mut self.scratch_marks,
        );
        let bins = Bins {
            count: &self.count,
            sum: &self.sum,
            rows,
            cols,
        };
        let (kernel, near_empty) = (&self.kernel, &self.near_empty);
        let point_variance = self.point_spread.map_or(0.0, |s| (s as f64).powi(2));
        self.offset
            .par_chunks_mut(cols)
            .enumerate()
            .for_each(|(r, row)| {
                for (c, value) in row.iter_mut().enumerate() {
                    if !value.is_finite() || !near_empty[r * cols + c] {
                        continue;
                    }
                    if let Some(level) = local_linear_level(&bins, kernel, r, c, point_variance) {
                        *value = level;
                    }
                }
            });
    }

    /// Takes the smoothing's second-order bias out where it matters: S(w) − w ≈ S(S(w)) − S(w)
    /// (S = 1 + (σ²/2)∇² + …), so 2·S(w) − S(S(w)) (twicing) is the smoothed surface without
    /// it; the second S is the same count-weighted kernel.
    ///
    /// The Gaussian rounds the bend where a plate's flat contact meets the bulging shoulder:
    /// on the synthetic agri plate:40 the smoothed inner surface lay +0.3 mm outside the
    /// generator's at 50 < |v| < 90 mm and −0.4 mm at 90–130 mm, and a smaller σ that fixed
    /// it (1 mm) spoilt the normals (map RMS 0.32 → 1.1 mm).
    /// - Positions ([`SurfaceGrid::position`], with `sharpen_positions`) take the whole
    ///   correction: its noise is a 1.5 mm σ's.
    /// - Slopes ([`SurfaceGrid::offset`], with `sharpen_bends`) take it only where it is far
    ///   above its own noise, shrunk by c²/(c² + (k·σ_c)²) ([`BEND_NOISE_MULTIPLE`] k): at a
    ///   loaded shoulder the smoothed normals lag the bend by degrees, and a 40 mm lug
    ///   carried that to its top (the worst lug wall of agri plate:40, 4.9 mm off), while
    ///   every cell's slopes twiced cost the flat contact 0.1 mm of map RMS.
    ///
    /// Cells at a rim keep their local linear level (it has no first-order bias, and their
    /// second smoothing would reach over the rim).
    fn sharpen(&mut self, shape: &GridShape, settings: &SurfaceGridSettings) {
        self.position.clear();
        self.position.extend_from_slice(&self.offset);
        let wanted = settings.sharpen_positions || settings.sharpen_bends;
        if !wanted || self.near_empty.len() != self.offset.len() {
            return;
        }
        let (weight, value) = (&mut self.sharpen_weight, &mut self.sharpen_value);
        weight.clear();
        value.clear();
        for (&n, &w) in self.count.iter().zip(&self.offset) {
            let surface = w.is_finite();
            weight.push(if surface { n } else { 0.0 });
            value.push(if surface { n * w } else { 0.0 });
        }
        convolve(
            weight,
            shape.rows,
            shape.cols,
            &self.kernel,
            &mut self.scratch,
        );
        convolve(
            value,
            shape.rows,
            shape.cols,
            &self.kernel,
            &mut self.scratch,
        );
        // Variance of the correction at a cell of support n is σ_p²·gain/n.
        let point_variance = self.point_spread.unwrap_or(0.0).powi(2);
        let bend_variance =
            BEND_NOISE_MULTIPLE.powi(2) * point_variance * twicing_noise_gain(&self.kernel);
        for k in 0..self.offset.len() {
            let smoothed = self.offset[k];
            if !smoothed.is_finite() || self.near_empty[k] || weight[k] <= 0.0 {
                continue;
            }
            let correction = smoothed - value[k] / weight[k];
            if settings.sharpen_positions {
                self.position[k] = smoothed + correction;
            }
            if settings.sharpen_bends && self.support[k] > 0.0 {
                let c2 = correction * correction;
                let threshold = bend_variance / self.support[k];
                if c2 > 0.0 {
                    self.offset[k] = smoothed + correction * c2 / (c2 + threshold);
                }
            }
        }
    }

    /// The outlier cut (mm): `outlier_sigmas` robust standard deviations of the points'
    /// residuals from the smooth surface as it stands (at their cells' centres), 1.4826 times
    /// their median absolute value over every [`RESIDUAL_STRIDE`]th point, which holds while
    /// fewer than half of the points are outliers. (The median of the cells' standard
    /// deviations, used before, reads high once most cells hold an outlier: a dense cloud, or
    /// a tenth of its points off.) From the cells' spread when too few points have a surface
    /// to be measured from.
    fn outlier_threshold(&mut self, settings: &SurfaceGridSettings) -> f32 {
        let cells = self.offset.len();
        self.residual_sample.clear();
        // `point_cell` runs past the points only with `NO_CELL` padding.
        for k in (0..self.point_offset.len()).step_by(RESIDUAL_STRIDE) {
            let c = self.point_cell[k] as usize;
            if c < cells && self.offset[c].is_finite() {
                self.residual_sample
                    .push((self.point_offset[k] - self.offset[c]).abs());
            }
        }
        let spread = if self.residual_sample.len() >= MIN_RESIDUAL_SAMPLES {
            let mid = self.residual_sample.len() / 2;
            let (_, median, _) = self
                .residual_sample
                .select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
            Some(MAD_TO_SIGMA * *median)
        } else {
            self.point_spread()
        };
        let floor = settings.outlier_floor_mm as f32;
        spread.map_or(floor, |spread| {
            (settings.outlier_sigmas as f32 * spread).max(floor)
        })
    }

    /// The scatter of the points about their cell's mean (mm, 1σ): the median of the
    /// per-cell standard deviations (outliers inflate a few cells, not the median). `None`
    /// without a cell of three points.
    fn point_spread(&mut self) -> Option<f32> {
        let spread = &mut self.cell_spread;
        spread.clear();
        spread.extend(
            self.count
                .iter()
                .zip(&self.sum)
                .zip(&self.sum_sq)
                .filter(|&((&n, _), _)| n >= 3.0)
                .map(|((&n, &sum), &sum_sq)| {
                    let mean = sum / n;
                    // Sample standard deviation.
                    ((sum_sq / n - mean * mean).max(0.0) * n / (n - 1.0)).sqrt()
                }),
        );
        if spread.is_empty() {
            return None;
        }
        let mid = spread.len() / 2;
        let (_, median, _) = spread.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        Some(*median)
    }

    fn residuals(&mut self, shape: &GridShape) {
        let cells = shape.rows * shape.cols;
        self.residual_rms.clear();
        self.residual_rms.resize(cells, f32::NAN);
        for c in 0..cells {
            let n = self.count[c];
            if n > 0.0 && self.position[c].is_finite() {
                let mean = self.sum[c] / n;
                let var = (self.sum_sq[c] / n - mean * mean).max(0.0);
                let bias = mean - self.position[c];
                self.residual_rms[c] = (var + bias * bias).sqrt();
            }
        }
    }

    /// Looks up cells by (θ, φ), for one lookup per node of a frame.
    pub fn cell_lookup(&self) -> CellLookup<'_> {
        let shape = self.shape.unwrap_or(GridShape {
            theta_start: 0.0,
            theta_step: 1.0,
            rows: 0,
            phi_start: 0.0,
            phi_step: 1.0,
            cols: 0,
        });
        CellLookup {
            grid: self,
            theta_start: shape.theta_start,
            inv_theta_step: 1.0 / shape.theta_step,
            phi_start: shape.phi_start,
            inv_phi_step: 1.0 / shape.phi_step,
            rows: shape.rows,
            cols: shape.cols,
        }
    }

    /// The surface's position as an offset at (θ, φ) ([`SurfaceGrid::position`]), by bicubic
    /// (Catmull–Rom) interpolation; `None` in holes.
    pub fn position_at(&self, theta: f64, phi: f64) -> Option<f64> {
        let shape = self.shape?;
        let (r, c) = (
            (theta - shape.theta_start) / shape.theta_step - 0.5,
            (phi - shape.phi_start) / shape.phi_step - 0.5,
        );
        if !(r >= 0.0 && c >= 0.0) || r as usize + 1 >= shape.rows || c as usize + 1 >= shape.cols {
            return None;
        }
        let (ri, ci) = (r as usize, c as usize);
        let (tr, tc) = (r - ri as f64, c - ci as f64);
        let at = |i: isize, j: isize| {
            let i = i.clamp(0, shape.rows as isize - 1) as usize;
            let j = j.clamp(0, shape.cols as isize - 1) as usize;
            self.position[i * shape.cols + j] as f64
        };
        // The four cells around the point must be surface; the outer ring only shapes the curve.
        for (dr, dc) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            if !at(ri as isize + dr, ci as isize + dc).is_finite() {
                return None;
            }
        }
        let (ri, ci) = (ri as isize, ci as isize);
        let mut rows = [0.0; 4];
        for (k, row) in rows.iter_mut().enumerate() {
            let i = ri + k as isize - 1;
            let p = [at(i, ci - 1), at(i, ci), at(i, ci + 1), at(i, ci + 2)];
            *row = catmull_rom_with_holes(p, tc);
        }
        Some(catmull_rom_with_holes(rows, tr))
    }

    /// The grid column through `theta`, by Catmull–Rom across rows; NaN in holes. `false` when
    /// θ is outside the grid.
    pub fn column_at(&self, theta: f64, column: &mut GridColumn) -> bool {
        let Some(shape) = self.shape else {
            return false;
        };
        let r = (theta - shape.theta_start) / shape.theta_step - 0.5;
        if r.is_nan() || r < 0.0 || r as usize + 1 >= shape.rows {
            return false;
        }
        let (ri, t) = (r as usize, r - (r as usize) as f64);
        let row = |i: isize| i.clamp(0, shape.rows as isize - 1) as usize * shape.cols;
        let ri = ri as isize;
        let rows = [row(ri - 1), row(ri), row(ri + 1), row(ri + 2)];
        let w = catmull_rom_weights(t);
        let dw = catmull_rom_derivative_weights(t).map(|x| x / shape.theta_step);
        // Missing outer rows fall back to linear extrapolation (as `catmull_rom_with_holes`).
        let (w_lin, dw_lin) = (
            [0.0, 1.0 - t, t, 0.0],
            [0.0, -1.0 / shape.theta_step, 1.0 / shape.theta_step, 0.0],
        );
        let GridColumn {
            position,
            offset,
            d_theta,
        } = column;
        position.clear();
        offset.clear();
        d_theta.clear();
        for c in 0..shape.cols {
            let p = rows.map(|b| self.offset[b + c] as f64);
            if !(p[1].is_finite() && p[2].is_finite()) {
                position.push(f64::NAN);
                offset.push(f64::NAN);
                d_theta.push(f64::NAN);
                continue;
            }
            let (w, dw) = if p[0].is_finite() && p[3].is_finite() {
                (w, dw)
            } else {
                (w_lin, dw_lin)
            };
            // The holes of `position` are those of `offset`.
            let zeroed = |v: f64| if v.is_finite() { v } else { 0.0 };
            let p = p.map(zeroed);
            let q = rows.map(|b| zeroed(self.position[b + c] as f64));
            position.push(weighted_sum(&w, &q));
            offset.push(weighted_sum(&w, &p));
            d_theta.push(weighted_sum(&dw, &p));
        }
        true
    }
}

/// One column of the grid at a section's θ ([`SurfaceGrid::column_at`]), per φ cell (mm):
/// the position's offset, the smoothed offset the slopes come from, and its derivative along
/// θ (mm per radian).
#[derive(Clone, Debug, Default)]
pub struct GridColumn {
    pub position: Vec<f64>,
    pub offset: Vec<f64>,
    pub d_theta: Vec<f64>,
}

/// Σ wₖ·pₖ of four (Catmull–Rom) weights and the four values of their stencil.
#[inline(always)]
pub fn weighted_sum(w: &[f64; 4], p: &[f64]) -> f64 {
    w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + w[3] * p[3]
}

/// Catmull–Rom weights of p0..p3 at t ∈ [0, 1].
#[inline]
pub fn catmull_rom_weights(t: f64) -> [f64; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t + 2.0 * t2 - t3),
        0.5 * (2.0 - 5.0 * t2 + 3.0 * t3),
        0.5 * (t + 4.0 * t2 - 3.0 * t3),
        0.5 * (-t2 + t3),
    ]
}

/// Derivatives of the Catmull–Rom weights with respect to t.
#[inline]
pub fn catmull_rom_derivative_weights(t: f64) -> [f64; 4] {
    let t2 = t * t;
    [
        0.5 * (-1.0 + 4.0 * t - 3.0 * t2),
        0.5 * (-10.0 * t + 9.0 * t2),
        0.5 * (1.0 + 8.0 * t - 9.0 * t2),
        0.5 * (-2.0 * t + 3.0 * t2),
    ]
}

/// The grid over a span of points (θ min, θ max, φ min, φ max), with a spare cell each side.
fn shape_for_span(span: [f32; 4], profile: &PolarProfile, cell_mm: f64) -> GridShape {
    let crown_distance = profile
        .radius_at(0.0)
        .unwrap_or(profile.radius[profile.radius.len() / 2]);
    let crown_rho = profile.centre_rho + crown_distance;
    let theta_step = cell_mm / crown_rho;
    let phi_step = cell_mm / crown_distance;
    let [tmin, tmax, pmin, pmax] = span.map(|v| v as f64);
    if tmin > tmax {
        return GridShape {
            theta_start: 0.0,
            theta_step,
            rows: 1,
            phi_start: 0.0,
            phi_step,
            cols: 1,
        };
    }
    let theta_start = tmin - theta_step;
    let phi_start = pmin - phi_step;
    GridShape {
        theta_start,
        theta_step,
        rows: ((tmax + theta_step - theta_start) / theta_step).ceil() as usize + 1,
        phi_start,
        phi_step,
        cols: ((pmax + phi_step - phi_start) / phi_step).ceil() as usize + 1,
    }
}

/// Catmull–Rom through p1..p2 at t ∈ [0, 1]; a missing outer value is replaced by linear
/// extrapolation so the edges of the data keep a cubic but never read a hole.
#[inline]
pub fn catmull_rom_with_holes(mut p: [f64; 4], t: f64) -> f64 {
    if !p[0].is_finite() {
        p[0] = 2.0 * p[1] - p[2];
    }
    if !p[3].is_finite() {
        p[3] = 2.0 * p[2] - p[1];
    }
    let t2 = t * t;
    let t3 = t2 * t;
    0.5 * ((2.0 * p[1])
        + (-p[0] + p[2]) * t
        + (2.0 * p[0] - 5.0 * p[1] + 4.0 * p[2] - p[3]) * t2
        + (-p[0] + 3.0 * p[1] - 3.0 * p[2] + p[3]) * t3)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rows × cols grid of `points` per cell on the plane `level + slope · (r, c)`, empty
    /// where `empty(r, c)`: (count, sum) per cell.
    fn plane_cells(
        rows: usize,
        cols: usize,
        points: f32,
        level: f32,
        slope: [f32; 2],
        empty: impl Fn(usize, usize) -> bool,
    ) -> (Vec<f32>, Vec<f32>) {
        let mut count = vec![0.0; rows * cols];
        let mut sum = vec![0.0; rows * cols];
        for r in 0..rows {
            for c in 0..cols {
                if !empty(r, c) {
                    count[r * cols + c] = points;
                    sum[r * cols + c] =
                        points * (level + slope[0] * r as f32 + slope[1] * c as f32);
                }
            }
        }
        (count, sum)
    }

    /// The cell (r, c)'s level: the plane fit, and the weighted mean (the local-constant fit).
    fn levels(
        count: &[f32],
        sum: &[f32],
        rows: usize,
        cols: usize,
        (r, c): (usize, usize),
        point_variance: f64,
    ) -> (f32, f32) {
        let mut kernel = Vec::new();
        gaussian_kernel(1.0, &mut kernel);
        let bins = Bins {
            count,
            sum,
            rows,
            cols,
        };
        let plane = local_linear_level(&bins, &kernel, r, c, point_variance).unwrap();
        let radius = kernel.len() / 2;
        let (mut weight, mut weighted) = (0.0, 0.0);
        for i in r.saturating_sub(radius)..(r + radius + 1).min(rows) {
            for j in c.saturating_sub(radius)..(c + radius + 1).min(cols) {
                let k = kernel[i + radius - r] * kernel[j + radius - c];
                weight += k * count[i * cols + j];
                weighted += k * sum[i * cols + j];
            }
        }
        (plane, weighted / weight)
    }

    /// Random φ over and beyond a table of `samples` radii, with NaN and infinities, and
    /// distances about the radii: the lookup's input.
    fn lookup_case(samples: usize, points: usize, seed: u64) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let table: Vec<f32> = (0..samples)
            .map(|_| rng.random_range(90.0..110.0))
            .collect();
        let phi: Vec<f32> = (0..points)
            .map(|k| match k % 97 {
                0 => f32::NAN,
                1 => f32::INFINITY,
                2 => f32::NEG_INFINITY,
                3 => -0.0,
                _ => rng.random_range(-2.0..2.0),
            })
            .collect();
        let distance: Vec<f32> = (0..points)
            .map(|k| {
                if k % 89 == 0 {
                    f32::NAN
                } else {
                    rng.random_range(0.0..220.0)
                }
            })
            .collect();
        (table, phi, distance)
    }

    #[test]
    fn the_vector_profile_lookup_is_the_scalar_one_bit_for_bit() {
        for (samples, points, seed) in [(2, 1000, 1), (3, 37, 2), (441, 20_011, 3), (5000, 8, 4)] {
            let (table, phi, distance) = lookup_case(samples, points, seed);
            let lookup = ProfileLookup {
                table: &table,
                centre: 240.0,
                phi_start: -1.5,
                inv_phi_step: (samples - 1) as f32 / 3.0,
                last: (samples - 1) as f32,
                max_offset: 80.0,
            };
            let (mut fast, mut slow) = (distance.clone(), distance.clone());
            profile_offsets(&phi, &mut fast, &lookup);
            profile_offsets_scalar(&phi, &mut slow, &lookup);
            let same = fast
                .iter()
                .zip(&slow)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{samples} samples: the two lookups differ");
            assert!(slow.iter().any(|w| w.is_finite()) && slow.iter().any(|w| w.is_nan()));
        }
    }

    #[test]
    fn the_liner_span_is_the_extremes_of_the_points_with_an_offset() {
        let (_, phi, offset) = lookup_case(441, 10_007, 5);
        let theta: Vec<f32> = phi.iter().map(|p| p * 0.5 + 0.1).collect();
        let offset: Vec<f32> = offset
            .iter()
            .zip(&phi)
            .map(|(o, p)| if p.is_finite() { *o } else { f32::NAN })
            .collect();
        for n in [0, 5, 8, 10_007] {
            let mut slow = EMPTY_SPAN;
            for k in (0..n).filter(|&k| !offset[k].is_nan()) {
                slow = [
                    slow[0].min(theta[k]),
                    slow[1].max(theta[k]),
                    slow[2].min(phi[k]),
                    slow[3].max(phi[k]),
                ];
            }
            assert_eq!(
                liner_span(&theta[..n], &phi[..n], &offset[..n]),
                slow,
                "{n} points"
            );
        }
    }

    #[test]
    fn convolution_is_the_kernel_s_sum_over_the_cells_in_reach() {
        use rand::{Rng, SeedableRng};
        use rand_chacha::ChaCha8Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        // Grids narrower than the kernel's reach too (σ 1.7 cells: 11 taps).
        for (rows, cols) in [(9, 23), (4, 3), (1, 1), (12, 5)] {
            let mut kernel = Vec::new();
            gaussian_kernel(1.7, &mut kernel);
            let radius = kernel.len() as isize / 2;
            let field: Vec<f32> = (0..rows * cols)
                .map(|_| rng.random_range(-5.0..5.0))
                .collect();
            let mut fast = field.clone();
            convolve(&mut fast, rows, cols, &kernel, &mut Vec::new());
            for r in 0..rows as isize {
                for c in 0..cols as isize {
                    let mut sum = 0.0f64;
                    for i in (r - radius).max(0)..(r + radius + 1).min(rows as isize) {
                        for j in (c - radius).max(0)..(c + radius + 1).min(cols as isize) {
                            let w = kernel[(i - r + radius) as usize]
                                * kernel[(j - c + radius) as usize];
                            sum += w as f64 * field[i as usize * cols + j as usize] as f64;
                        }
                    }
                    let got = fast[r as usize * cols + c as usize] as f64;
                    assert!(
                        (got - sum).abs() < 1e-5,
                        "({r}, {c}) of {rows} × {cols}: {got} against {sum}"
                    );
                }
            }
        }
    }

    #[test]
    fn sharpening_takes_the_smoothing_s_rounding_out_of_a_bend() {
        // A ridge across the grid, w = 2·exp(−x²/(2·3²)) cells from column 20 (curvature like
        // a loaded shoulder's bend under a σ of one cell), evenly binned.
        let (rows, cols) = (16, 40);
        let truth = |c: usize| 2.0 * (-0.5 * ((c as f32 - 20.0) / 3.0).powi(2)).exp();
        let mut grid = SurfaceGrid {
            count: vec![5.0; rows * cols],
            sum: (0..rows * cols).map(|k| 5.0 * truth(k % cols)).collect(),
            ..SurfaceGrid::default()
        };
        gaussian_kernel(1.0, &mut grid.kernel);
        let shape = GridShape {
            theta_start: 0.0,
            theta_step: 1.0,
            rows,
            phi_start: 0.0,
            phi_step: 1.0,
            cols,
        };
        let (mut support, mut offset) = (grid.count.clone(), grid.sum.clone());
        let mut scratch = Vec::new();
        convolve(&mut support, rows, cols, &grid.kernel, &mut scratch);
        convolve(&mut offset, rows, cols, &grid.kernel, &mut scratch);
        grid.offset = offset.iter().zip(&support).map(|(o, s)| o / s).collect();
        let radius = grid.kernel.len() / 2;
        let mut marks = Vec::new();
        mark_near_empty(
            &grid.count,
            rows,
            cols,
            radius,
            &mut grid.near_empty,
            &mut marks,
        );
        let interior: Vec<bool> = grid.near_empty.iter().map(|&near| !near).collect();
        let worst = |field: &[f32]| {
            (0..rows * cols)
                .filter(|&k| interior[k])
                .map(|k| (field[k] - truth(k % cols)).abs())
                .fold(0.0f32, f32::max)
        };
        grid.support = support;
        let smoothed = grid.offset.clone();
        let settings = |positions, bends| SurfaceGridSettings {
            sharpen_positions: positions,
            sharpen_bends: bends,
            ..SurfaceGridSettings::default()
        };
        grid.sharpen(&shape, &settings(false, false));
        assert_eq!(grid.position, smoothed);
        grid.sharpen(&shape, &settings(true, false));
        assert_eq!(grid.offset, smoothed);
        let (rounded, sharpened) = (worst(&smoothed), worst(&grid.position));
        // The ridge's top is 0.11 cells (of 2.0) low after the smoothing; twicing leaves a
        // fifth of that or less. The rim cells keep the smoothed level.
        assert!(rounded > 0.08, "{rounded}");
        assert!(sharpened < 0.2 * rounded, "{sharpened} against {rounded}");
        for k in (0..rows * cols).filter(|&k| !interior[k]) {
            assert_eq!(grid.position[k], smoothed[k]);
        }
        let positions = grid.position.clone();
        // Noise-free points: the slopes take the whole correction.
        grid.offset = smoothed.clone();
        grid.point_spread = None;
        grid.sharpen(&shape, &settings(false, true));
        assert_eq!(grid.position, smoothed);
        assert!(worst(&grid.offset) < 0.2 * rounded);
        // Points scattered by 0.3 cells: this bend's 0.1-cell correction is far below the
        // threshold (50 σ of the correction's noise) and the slopes keep the smoothing.
        grid.offset = smoothed.clone();
        grid.point_spread = Some(0.3);
        grid.sharpen(&shape, &settings(true, true));
        assert_eq!(grid.position, positions);
        for k in 0..rows * cols {
            let correction = positions[k] - smoothed[k];
            assert!((grid.offset[k] - smoothed[k]).abs() <= 0.05 * correction.abs() + 1e-7);
        }
    }

    #[test]
    fn the_twicing_noise_gain_matches_the_sum_over_the_2d_kernels() {
        let mut taps = Vec::new();
        gaussian_kernel(1.3, &mut taps);
        let n = taps.len();
        // g ∗ g of the 2D kernel, directly.
        let size = 2 * n - 1;
        let mut gg = vec![0.0f64; size * size];
        for (i, j, p, q) in (0..n).flat_map(|i| {
            (0..n).flat_map(move |j| (0..n).flat_map(move |p| (0..n).map(move |q| (i, j, p, q))))
        }) {
            gg[(i + p) * size + j + q] += (taps[i] * taps[j] * taps[p] * taps[q]) as f64;
        }
        let r = n / 2;
        let mut sum = 0.0;
        for a in 0..size {
            for b in 0..size {
                let g = if (r..r + n).contains(&a) && (r..r + n).contains(&b) {
                    (taps[a - r] * taps[b - r]) as f64
                } else {
                    0.0
                };
                sum += (g - gg[a * size + b]).powi(2);
            }
        }
        let gain = twicing_noise_gain(&taps) as f64;
        assert!((gain - sum).abs() < 1e-5 * sum, "{gain} against {sum}");
    }

    #[test]
    fn a_lopsided_cell_on_a_plane_gets_the_plane_s_level() {
        let (rows, cols) = (12, 12);
        let slope = [0.3, 0.2];
        // Everything below row 6 and left of column 5 is a hole: cell (6, 5) sees one quadrant.
        let (count, sum) = plane_cells(rows, cols, 9.0, 2.0, slope, |r, c| r < 6 || c < 5);
        let (level, mean) = levels(&count, &sum, rows, cols, (6, 5), 0.0);
        let truth = 2.0 + slope[0] * 6.0 + slope[1] * 5.0;
        // The slope ridge takes a little of the slope (0.3 mm a cell) back.
        assert!((level - truth).abs() < 0.01, "{level} against {truth}");
        // The weighted mean (the local-constant fit) is a kernel's reach inside.
        assert!((mean - truth).abs() > 0.2, "{mean} against {truth}");
    }

    #[test]
    fn an_evenly_surrounded_cell_keeps_the_weighted_mean() {
        let (rows, cols) = (9, 9);
        // Not a plane: the local linear fit of symmetric data is its weighted mean.
        let mut count = vec![0.0; rows * cols];
        let mut sum = vec![0.0; rows * cols];
        for k in 0..rows * cols {
            let (r, c) = ((k / cols) as f32, (k % cols) as f32);
            count[k] = 5.0;
            sum[k] = 5.0 * ((r - 4.0).powi(2) + 0.5 * (c - 4.0).powi(2));
        }
        let (level, mean) = levels(&count, &sum, rows, cols, (4, 4), 0.09);
        assert!((level - mean).abs() < 1e-5, "{level} against {mean}");
    }

    #[test]
    fn cells_within_the_kernel_of_an_empty_cell_or_the_edge_are_marked() {
        let (rows, cols, radius) = (20, 24, 3);
        let mut count = vec![1.0; rows * cols];
        count[10 * cols + 12] = 0.0;
        let (mut marks, mut scratch) = (Vec::new(), Vec::new());
        mark_near_empty(&count, rows, cols, radius, &mut marks, &mut scratch);
        for r in 0..rows {
            for c in 0..cols {
                let near_hole = r.abs_diff(10) <= radius && c.abs_diff(12) <= radius;
                let near_edge =
                    r < radius || c < radius || r + radius >= rows || c + radius >= cols;
                assert_eq!(
                    marks[r * cols + c],
                    near_hole || near_edge,
                    "cell ({r}, {c})"
                );
            }
        }
    }
}
