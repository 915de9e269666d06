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
//! So the contact of such an estimate is the part of the top face that lies at or beyond the
//! obstacle. The face is the local plane of the surface at, beyond or just short of the
//! obstacle, fitted over a few mm round each point with everything above it trimmed away (a
//! rounded edge or a wall only ever rises above the face it belongs to); a point is on it
//! within a window that follows the estimate's roughness on the top face (2σ, σ from the
//! residuals below the local planes, which no edge reaches), so an exact surface keeps only
//! the face and a noisy one is not torn apart.
//!
//! Whether the face is beyond the obstacle is read from that plane, not from each point's own
//! clearance: where a block is pressed in by less than the estimate's roughness (at the edge of
//! the contact, and over most of the footprint of a tyre with thin tread), deciding point by
//! point tore its face into specks in and out of contact. The plane is fitted to the face's
//! points on both sides of the line where it crosses the obstacle, and cuts it there.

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
/// How far short of the obstacle the surface is still fitted as part of a top face (mm):
/// several times the roughness of a scanned estimate's faces (σ 0.01–0.1 mm), so that a face
/// crossing the obstacle is fitted on both sides of the crossing. (0.25 mm gave masks within
/// 0.006 IoU of these on the synthetic plates, most a little lower.)
const FACE_MARGIN_MM: f64 = 0.5;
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
    /// Raster cells in contact (on a top face that lies at or beyond the obstacle).
    pub mask: Vec<bool>,
    /// Per raster cell at, beyond or within [`FACE_MARGIN_MM`] of the obstacle: its height
    /// above the local top face (mm; 0 on the face). NaN elsewhere.
    pub height_above_face: Vec<f32>,
    /// Per raster cell: the clearance with the pressed lugs taken back, that is the cell's
    /// clearance less how far its top face lies beyond the obstacle (0 on a face in contact,
    /// the height above the face on the rounded edges and wall tops of a pressed lug, the
    /// clearance itself elsewhere). NaN where the estimate has no surface.
    pub pressed_clearance: Vec<f32>,
    /// Roughness of the estimate on the top face (mm, 1σ).
    pub sigma_mm: f64,
    /// Residuals σ was estimated from.
    pub samples: usize,
    /// Largest height above the local top face still counted as contact (mm).
    pub window_mm: f64,
}

/// One raster cell judged against its local top face.
struct JudgedCell {
    height_above_face: f32,
    pressed_clearance: f32,
    contact: bool,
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
/// more than `window` above, until nothing changes. Trimmed only from above, it lies low by a
/// share of the roughness (the noise's upper tail is cut, its lower kept). Refitted to the
/// points within the window on both sides, the suites' suv estimates lost 1–3 % of their
/// contact area and the agri's masks gained nothing, so the bias is left.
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

/// The cells on a top face whose local plane lies within `band` of the obstacle or beyond it
/// (see the module docs).
pub fn top_face_contact(raster: &ClearanceRaster, band: f64) -> TopFace {
    let fitted_band = (band + FACE_MARGIN_MM) as f32;
    let candidate: Vec<bool> = raster.clearance.iter().map(|&c| c <= fitted_band).collect();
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
    let judged: Vec<JudgedCell> = (0..raster.clearance.len())
        .into_par_iter()
        .map(|i| {
            let clearance = raster.clearance[i] as f64;
            if !candidate[i] {
                return JudgedCell {
                    height_above_face: f32::NAN,
                    pressed_clearance: clearance as f32,
                    contact: false,
                };
            }
            let (col, row) = (i % raster.cols, i / raster.cols);
            // Too little round it for a face: the cell is its own face, nothing to trim.
            let face = plane_of[(row / k) * cols + col / k]
                .map_or(clearance, |plane| plane.at(raster.cell_centre(col, row)));
            let height = (clearance - face).max(0.0);
            let contact = face <= band && height <= window;
            JudgedCell {
                height_above_face: height as f32,
                pressed_clearance: if contact {
                    0.0
                } else {
                    (height + face.max(0.0)) as f32
                },
                contact,
            }
        })
        .collect();
    TopFace {
        mask: judged.iter().map(|j| j.contact).collect(),
        height_above_face: judged.iter().map(|j| j.height_above_face).collect(),
        pressed_clearance: judged.iter().map(|j| j.pressed_clearance).collect(),
        sigma_mm: sigma,
        samples: count,
        window_mm: window,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::tests::square_raster;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Side of the test block (mm), and its half.
    const BLOCK_MM: f64 = 30.0;
    const HALF_BLOCK_MM: f64 = 0.5 * BLOCK_MM;

    /// A 30 mm block face in a 60 mm raster of 0.25 mm cells, its clearance running from
    /// −`tilt`/2 to +`tilt`/2 across x (crossing the obstacle at x = 0), with noise of `sigma`
    /// constant over 1 mm patches (an estimate's roughness is correlated over its mesh's
    /// spacing); grooves 5 mm clear round it.
    fn tilted_block(tilt: f64, sigma: f64, seed: u64) -> ClearanceRaster {
        const GROOVE_MM: f32 = 5.0;
        let n = 240;
        let mut raster = square_raster(n, 0.25, GROOVE_MM);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, sigma.max(1e-12)).unwrap();
        let patches: Vec<f64> = (0..(n / 4) * (n / 4))
            .map(|_| {
                if sigma > 0.0 {
                    normal.sample(&mut rng)
                } else {
                    0.0
                }
            })
            .collect();
        for row in 0..n {
            for col in 0..n {
                let [x, y] = raster.cell_centre(col, row);
                if x.abs() < HALF_BLOCK_MM && y.abs() < HALF_BLOCK_MM {
                    let face = tilt * x / (2.0 * HALF_BLOCK_MM);
                    raster.clearance[row * n + col] =
                        (face + patches[(row / 4) * (n / 4) + col / 4]) as f32;
                }
            }
        }
        raster
    }

    /// Share of the block's cells (away from its own outline) where `mask` says contact
    /// exactly where the face itself lies within `band` of the obstacle or beyond it (x <
    /// `cut`).
    fn agreement(raster: &ClearanceRaster, cut: f64, mask: impl Fn(usize) -> bool) -> f64 {
        let (mut agree, mut total) = (0usize, 0usize);
        for row in 0..raster.rows {
            for col in 0..raster.cols {
                let [x, y] = raster.cell_centre(col, row);
                let inside = HALF_BLOCK_MM - 1.0;
                if x.abs() < inside && y.abs() < inside {
                    total += 1;
                    agree += usize::from(mask(row * raster.cols + col) == (x < cut));
                }
            }
        }
        agree as f64 / total as f64
    }

    #[test]
    fn a_face_pressed_in_less_than_its_roughness_is_cut_where_its_plane_crosses_the_obstacle() {
        // A block at the edge of the contact, 0.1 mm into the obstacle at one side and
        // 0.1 mm short of it at the other, with 0.04 mm of roughness: cell by cell, its
        // clearance says "beyond" at random over most of the face; its plane says it once
        // (what it misses is the cells rougher than the window, and under a mm at the cut,
        // where the trimmed plane's low bias moves the crossing).
        const TILT_MM: f64 = 0.2;
        let band = crate::contact::MIN_REAL_BAND_MM;
        let cut = band * BLOCK_MM / TILT_MM;
        for seed in 1..=3 {
            let raster = tilted_block(TILT_MM, 0.04, seed);
            let face = top_face_contact(&raster, band);
            let by_plane = agreement(&raster, cut, |i| face.mask[i]);
            let by_cell = agreement(&raster, cut, |i| raster.clearance[i] <= band as f32);
            assert!(
                by_plane > 0.94,
                "seed {seed}: {by_plane} (cell by cell {by_cell})"
            );
            assert!(by_cell < 0.86, "seed {seed}: {by_cell}");
            // The face in contact reads 0 pressed in; the grooves keep their clearance.
            for (i, &c) in raster.clearance.iter().enumerate() {
                let p = face.pressed_clearance[i];
                if face.mask[i] {
                    assert_eq!(p, 0.0, "cell {i}");
                } else if c > 1.0 {
                    assert_eq!(p, c, "cell {i}");
                }
            }
        }
        // An exact face is cut at the crossing to within a cell.
        let raster = tilted_block(TILT_MM, 0.0, 1);
        let face = top_face_contact(&raster, band);
        let exact = agreement(&raster, cut, |i| face.mask[i]);
        assert!(exact > 0.99, "{exact}");
    }
}
