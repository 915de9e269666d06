//! The rubber really touching, for an estimate without compression.
//!
//! An estimate that carries no compression (every `treadmap apply` method offsets the liner
//! by the unloaded thickness) lies beyond the obstacle wherever the rubber was pressed, by
//! the compression. What lies beyond is not all contact, though: a lug or block is pressed in
//! as a whole, so its rounded top edge and the top of its drafted walls move back with it and
//! stay clear of the obstacle, while the estimate puts them beyond it too, in a fringe about
//! `√(2·r·c)` wide round every pressed lug (edge radius `r`, compression `c`: 2 mm for a 3 mm
//! edge pressed 0.65 mm in). On the synthetic agri plates that fringe is a quarter of the
//! area beyond the plate even for the exact unloaded surface.
//!
//! So the contact of such an estimate is the part beyond the obstacle that lies on the top
//! face: within a window of the local plane of the surface beyond the obstacle, fitted over a
//! few mm round each point with everything above it trimmed away (a rounded edge or a wall
//! only ever rises above the face it belongs to). The window follows the estimate's roughness
//! on the top face (2σ, σ from the residuals below the local planes, which no edge reaches),
//! so an exact surface keeps only the face and a noisy one is not torn apart.

use super::raster::ClearanceRaster;
use super::{MIN_REAL_BAND_MM, REAL_BAND_SIGMAS};
use rayon::prelude::*;

/// Radius of the neighbourhood each local plane is fitted over (mm): a few times the fringe
/// of a rounded lug edge pressed in (2–3 mm for edge radii of 3–5 mm and compressions of
/// 1–2 mm), small against a lug or block (20–40 mm), over which the top face is planar to a
/// few hundredths of a mm.
pub const TOP_FACE_RADIUS_MM: f64 = 6.0;
/// Cells of the grid that carries one local plane each (mm).
const FIT_CELL_MM: f64 = 1.0;
/// Spacing of the raster samples a local plane is fitted to (mm).
const FIT_SAMPLE_MM: f64 = 0.5;
/// Window of the first pass, before the roughness is known (mm): wide enough for the noise
/// of a scanned estimate, narrow enough to leave most of a fringe out of the fits.
const FIRST_WINDOW_MM: f64 = 0.5;
/// Passes of "fit with the window, σ from the residuals, window = 2σ".
const PASSES: usize = 3;
/// Trimming rounds of one local fit.
const TRIM_ROUNDS: usize = 8;
/// Fewest samples for a local plane.
const MIN_FIT_SAMPLES: usize = 6;
/// Ridge on the slopes of a local plane (mm², per sample): keeps a fit over a strip one
/// sample wide defined without tilting a well-spread one measurably.
const SLOPE_RIDGE_MM2: f64 = 1e-3;

/// The top-face contact of an uncompressed estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct TopFace {
    /// Raster cells in contact (beyond the obstacle and on the top face).
    pub mask: Vec<bool>,
    /// Per raster cell beyond the obstacle: its height above the local top face (mm), the gap
    /// it would have to the obstacle with the lug pressed in (0 on the face). NaN elsewhere.
    pub height_above_face: Vec<f32>,
    /// Roughness of the estimate on the top face (mm, 1σ).
    pub sigma_mm: f64,
    /// Residuals σ was estimated from.
    pub samples: usize,
    /// Largest height above the local top face still counted as contact (mm).
    pub window_mm: f64,
}

/// A local plane `level + slope · (p − centre)` in plane coordinates (mm).
#[derive(Clone, Copy, Debug)]
struct LocalPlane {
    centre: [f64; 2],
    level: f64,
    slope: [f64; 2],
}

impl LocalPlane {
    fn at(&self, [x, y]: [f64; 2]) -> f64 {
        self.level + self.slope[0] * (x - self.centre[0]) + self.slope[1] * (y - self.centre[1])
    }
}

/// Least squares plane through the kept samples (x, y, clearance), or `None` for too few.
fn fit_plane(samples: &[[f64; 3]], keep: &[bool], centre: [f64; 2]) -> Option<LocalPlane> {
    let (mut n, mut sx, mut sy, mut sz) = (0.0, 0.0, 0.0, 0.0);
    let (mut sxx, mut sxy, mut syy, mut sxz, mut syz) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (s, _) in samples.iter().zip(keep).filter(|(_, k)| **k) {
        let (x, y, z) = (s[0] - centre[0], s[1] - centre[1], s[2]);
        n += 1.0;
        sx += x;
        sy += y;
        sz += z;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        sxz += x * z;
        syz += y * z;
    }
    if n < MIN_FIT_SAMPLES as f64 {
        return None;
    }
    let ridge = SLOPE_RIDGE_MM2 * n;
    let normal = nalgebra::Matrix3::new(n, sx, sy, sx, sxx + ridge, sxy, sy, sxy, syy + ridge);
    let solution = normal.lu().solve(&nalgebra::Vector3::new(sz, sxz, syz))?;
    Some(LocalPlane {
        centre,
        level: solution[0],
        slope: [solution[1], solution[2]],
    })
}

/// The plane of the lowest sheet among `samples`: least squares, then again without what lies
/// more than `window` above, until nothing changes.
fn trimmed_plane(samples: &[[f64; 3]], centre: [f64; 2], window: f64) -> Option<LocalPlane> {
    let mut keep = vec![true; samples.len()];
    let mut plane = fit_plane(samples, &keep, centre)?;
    for _ in 0..TRIM_ROUNDS {
        let mut changed = false;
        for (s, k) in samples.iter().zip(keep.iter_mut()) {
            let kept = s[2] - plane.at([s[0], s[1]]) <= window;
            changed |= kept != *k;
            *k = kept;
        }
        if !changed {
            break;
        }
        match fit_plane(samples, &keep, centre) {
            Some(next) => plane = next,
            None => break,
        }
    }
    Some(plane)
}

/// The cells with clearance ≤ `band` that lie on the top face (see the module docs).
pub fn top_face_contact(raster: &ClearanceRaster, band: f64) -> TopFace {
    let band32 = band as f32;
    let candidate: Vec<bool> = raster.clearance.iter().map(|&c| c <= band32).collect();
    let res = raster.resolution_mm;
    let k = ((FIT_CELL_MM / res).round() as usize).max(1);
    let step = ((FIT_SAMPLE_MM / res).round() as usize).max(1);
    let (cols, rows) = (raster.cols.div_ceil(k), raster.rows.div_ceil(k));
    let cell_mm = k as f64 * res;
    // Fit samples (x, y, clearance) of each fit cell, on a lattice of `step` raster cells.
    let mut samples: Vec<Vec<[f64; 3]>> = vec![Vec::new(); cols * rows];
    for row in (0..raster.rows).step_by(step) {
        for col in (0..raster.cols).step_by(step) {
            let i = row * raster.cols + col;
            if candidate[i] {
                let [x, y] = raster.cell_centre(col, row);
                samples[(row / k) * cols + col / k].push([x, y, raster.clearance[i] as f64]);
            }
        }
    }
    let occupied: Vec<usize> = (0..cols * rows)
        .filter(|&c| {
            let (col, row) = (c % cols, c / cols);
            (row * k..((row + 1) * k).min(raster.rows)).any(|r| {
                (col * k..((col + 1) * k).min(raster.cols)).any(|q| candidate[r * raster.cols + q])
            })
        })
        .collect();
    let reach = (TOP_FACE_RADIUS_MM / cell_mm).ceil() as i64;
    let radius_sq = TOP_FACE_RADIUS_MM * TOP_FACE_RADIUS_MM;
    let neighbourhood = |c: usize| -> ([f64; 2], Vec<[f64; 3]>) {
        let (col, row) = ((c % cols) as i64, (c / cols) as i64);
        let centre = [
            raster.x0 + (col as f64 + 0.5) * cell_mm,
            raster.y0 + (row as f64 + 0.5) * cell_mm,
        ];
        let mut near = Vec::new();
        for r in (row - reach).max(0)..=(row + reach).min(rows as i64 - 1) {
            for q in (col - reach).max(0)..=(col + reach).min(cols as i64 - 1) {
                near.extend(samples[r as usize * cols + q as usize].iter().filter(|s| {
                    (s[0] - centre[0]).powi(2) + (s[1] - centre[1]).powi(2) <= radius_sq
                }));
            }
        }
        (centre, near)
    };

    let mut window = FIRST_WINDOW_MM;
    let mut sigma = 0.0;
    let mut count = 0usize;
    let mut planes: Vec<Option<LocalPlane>> = Vec::new();
    for _ in 0..PASSES {
        let fitted: Vec<(Option<LocalPlane>, f64, usize)> = occupied
            .par_iter()
            .map(|&c| {
                let (centre, near) = neighbourhood(c);
                let Some(plane) = trimmed_plane(&near, centre, window) else {
                    return (None, 0.0, 0);
                };
                // Residuals below the plane of this fit cell's own samples: no edge or wall
                // lies below the face, so they are the estimate's roughness.
                let (sum_sq, n) = samples[c]
                    .iter()
                    .map(|s| s[2] - plane.at([s[0], s[1]]))
                    .filter(|r| *r < 0.0)
                    .fold((0.0, 0usize), |(a, n), r| (a + r * r, n + 1));
                (Some(plane), sum_sq, n)
            })
            .collect();
        let (sum_sq, n) = fitted
            .iter()
            .fold((0.0, 0usize), |(a, m), f| (a + f.1, m + f.2));
        sigma = if n > 0 {
            (sum_sq / n as f64).sqrt()
        } else {
            0.0
        };
        count = n;
        planes = fitted.into_iter().map(|f| f.0).collect();
        let next = (REAL_BAND_SIGMAS * sigma).max(MIN_REAL_BAND_MM);
        let settled = (next - window).abs() <= 0.01 * window;
        window = next;
        if settled {
            break;
        }
    }
    // The last fits ran with the window before the last σ: close enough (the passes settle
    // within a few per cent), and each cell is judged against its own fit cell's plane.
    let mut plane_of = vec![None; cols * rows];
    for (&c, plane) in occupied.iter().zip(planes) {
        plane_of[c] = plane;
    }
    let height_above_face: Vec<f32> = (0..raster.clearance.len())
        .into_par_iter()
        .map(|i| {
            if !candidate[i] {
                return f32::NAN;
            }
            let (col, row) = (i % raster.cols, i / raster.cols);
            match plane_of[(row / k) * cols + col / k] {
                Some(plane) => {
                    (raster.clearance[i] as f64 - plane.at(raster.cell_centre(col, row))).max(0.0)
                        as f32
                }
                // Too little beyond the obstacle round it for a face: nothing to trim.
                None => 0.0,
            }
        })
        .collect();
    let mask = height_above_face
        .iter()
        .map(|&h| h <= window as f32)
        .collect();
    TopFace {
        mask,
        height_above_face,
        sigma_mm: sigma,
        samples: count,
        window_mm: window,
    }
}
