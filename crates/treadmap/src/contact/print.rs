//! Comparison with an ink print: the scan is thresholded automatically (Otsu), cleaned of
//! specks, scaled to mm by its dpi, aligned to the estimated footprint by a rotation and a
//! translation (and a mirror image, since a print on paper is seen from the tyre side and may
//! be scanned either way up), and compared by area and intersection over union. The alignment
//! tries every turn of the print on a coarse grid before refining the best few, and ink that
//! lies well away from the footprint once aligned (a smudge, a label) is left out.

use super::error::PrintError;
use super::footprint::{convex_hull, inside_convex, label_regions};
use super::raster::{ClearanceRaster, Rect, cell_index};
use crate::parallel::sum_in_order;
use rayon::prelude::*;

/// Ink and paper must differ by at least this much of the grey scale for an image to hold a
/// print (blank paper with scanner noise splits into two classes only ~0.1 apart).
pub const MIN_PRINT_CONTRAST: f64 = 0.25;
/// Ink specks and paper holes smaller than this are scanning dust and ink texture (mm²).
pub const PRINT_SPECK_MM2: f64 = 2.0;
const MM_PER_INCH: f64 = 25.4;
const HISTOGRAM_BINS: usize = 256;
/// Cell of the grid the local alignment search runs on (mm).
const SEARCH_CELL_MM: f64 = 1.0;
/// First steps of the local alignment search and where it stops.
const SEARCH_START_ROTATION_DEG: f64 = 2.0;
const SEARCH_START_SHIFT_MM: f64 = 4.0;
const SEARCH_END_ROTATION_DEG: f64 = 0.01;
const SEARCH_END_SHIFT_MM: f64 = 0.02;
const MAX_SEARCH_EVALUATIONS: usize = 600;
/// A second local search on a grid of this cell (mm), from steps of a quarter of the first's:
/// the 1 mm search looks the print up at one point per cell, which leaves its optimum a
/// fraction of a mm off the fine one.
const REFINE_CELL_MM: f64 = 0.5;
const MAX_REFINE_EVALUATIONS: usize = 200;
/// Polishing on the fine raster: steps and evaluations.
const POLISH_ROTATION_DEG: f64 = 0.1;
const POLISH_SHIFT_MM: f64 = 0.25;
const MAX_POLISH_EVALUATIONS: usize = 60;

/// A scanned print as grey levels, 0 black to 1 white; row 0 is the top of the image.
#[derive(Clone, Debug, PartialEq)]
pub struct PrintScan {
    pub width: usize,
    pub height: usize,
    pub luminance: Vec<f32>,
}

/// A thresholded print.
#[derive(Clone, Debug, PartialEq)]
pub struct PrintMask {
    pub width: usize,
    pub height: usize,
    /// Pixel side (mm).
    pub pixel_mm: f64,
    /// Row-major, row 0 at the top.
    pub ink: Vec<bool>,
    /// Grey level separating ink from paper.
    pub threshold: f64,
    /// Ink darker than paper (the usual case; decided by which class fills the border).
    pub ink_is_dark: bool,
    /// Mean grey level of the lighter class minus that of the darker one.
    pub contrast: f64,
    pub ink_pixels: usize,
}

impl PrintMask {
    pub fn area_mm2(&self) -> f64 {
        self.ink_pixels as f64 * self.pixel_mm * self.pixel_mm
    }
}

/// Otsu's threshold of a 256-bin histogram: (threshold, mean below, mean above).
fn otsu(histogram: &[u64; HISTOGRAM_BINS]) -> (f64, f64, f64) {
    let total: u64 = histogram.iter().sum();
    let level = |b: usize| (b as f64 + 0.5) / HISTOGRAM_BINS as f64;
    let sum_all: f64 = (0..HISTOGRAM_BINS)
        .map(|b| histogram[b] as f64 * level(b))
        .sum();
    // Between two clean levels every split gives the same variance: take the middle of the
    // best run, not its first bin.
    let (mut best, mut best_first, mut best_last) = (-1.0, 0usize, 0usize);
    let (mut weight_low, mut sum_low) = (0.0, 0.0);
    for (b, &count) in histogram.iter().enumerate().take(HISTOGRAM_BINS - 1) {
        weight_low += count as f64;
        sum_low += count as f64 * level(b);
        let weight_high = total as f64 - weight_low;
        if weight_low == 0.0 || weight_high == 0.0 {
            continue;
        }
        let mean_low = sum_low / weight_low;
        let mean_high = (sum_all - sum_low) / weight_high;
        let between = weight_low * weight_high * (mean_low - mean_high).powi(2);
        if between > best * (1.0 + 1e-12) {
            best = between;
            best_first = b;
            best_last = b;
        } else if between >= best * (1.0 - 1e-12) && best_last + 1 == b {
            best_last = b;
        }
    }
    let best_split = (best_first + best_last) / 2;
    let (mut w, mut s) = (0.0, 0.0);
    for (b, &count) in histogram.iter().enumerate().take(best_split + 1) {
        w += count as f64;
        s += count as f64 * level(b);
    }
    let low = if w > 0.0 { s / w } else { 0.0 };
    let high = if total as f64 > w {
        (sum_all - s) / (total as f64 - w)
    } else {
        1.0
    };
    ((best_split + 1) as f64 / HISTOGRAM_BINS as f64, low, high)
}

/// Thresholds a scanned print at `dpi` into ink and paper.
pub fn threshold_print(scan: &PrintScan, dpi: f64) -> Result<PrintMask, PrintError> {
    let (w, h) = (scan.width, scan.height);
    if w == 0 || h == 0 || scan.luminance.len() != w * h {
        return Err(PrintError::Empty);
    }
    let (lo, hi) = scan
        .luminance
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &l| {
            (a.min(l), b.max(l))
        });
    if hi - lo < 1.0 / HISTOGRAM_BINS as f32 {
        return Err(PrintError::Uniform {
            low: lo as f64,
            high: hi as f64,
        });
    }
    let bin =
        |l: f32| ((l.clamp(0.0, 1.0) * HISTOGRAM_BINS as f32) as usize).min(HISTOGRAM_BINS - 1);
    let mut histogram = [0u64; HISTOGRAM_BINS];
    for &l in &scan.luminance {
        histogram[bin(l)] += 1;
    }
    let (threshold, mean_dark, mean_light) = otsu(&histogram);
    let contrast = mean_light - mean_dark;
    if contrast < MIN_PRINT_CONTRAST {
        return Err(PrintError::NoContrast {
            contrast,
            min_contrast: MIN_PRINT_CONTRAST,
        });
    }
    let dark: Vec<bool> = scan
        .luminance
        .iter()
        .map(|&l| (l as f64) < threshold)
        .collect();
    // Paper surrounds a print: the class that fills most of the border is paper.
    let border: Vec<usize> = (0..w)
        .flat_map(|c| [c, (h - 1) * w + c])
        .chain((0..h).flat_map(|r| [r * w, r * w + w - 1]))
        .collect();
    let dark_border = border.iter().filter(|&&i| dark[i]).count();
    let ink_is_dark = 2 * dark_border <= border.len();
    let mut ink: Vec<bool> = dark.iter().map(|&d| d == ink_is_dark).collect();

    let pixel_mm = MM_PER_INCH / dpi;
    let speck_pixels = (PRINT_SPECK_MM2 / (pixel_mm * pixel_mm)).ceil() as usize;
    remove_small_regions(&mut ink, w, h, speck_pixels, true);
    remove_small_regions(&mut ink, w, h, speck_pixels, false);
    let ink_pixels = ink.iter().filter(|&&i| i).count();
    if ink_pixels == 0 {
        return Err(PrintError::NoInk {
            speck_mm2: PRINT_SPECK_MM2,
            dpi,
            pixel_mm,
        });
    }
    Ok(PrintMask {
        width: w,
        height: h,
        pixel_mm,
        ink,
        threshold,
        ink_is_dark,
        contrast,
        ink_pixels,
    })
}

/// Flips regions of `value` smaller than `min_pixels` (ink specks when `value` is true, holes
/// in the ink when false; holes touching the border are paper, not holes).
fn remove_small_regions(mask: &mut [bool], w: usize, h: usize, min_pixels: usize, value: bool) {
    let selected: Vec<bool> = mask.iter().map(|&m| m == value).collect();
    let (labels, sizes) = label_regions(&selected, w, h);
    let mut touches_border = vec![false; sizes.len()];
    if !value {
        for c in 0..w {
            for i in [c, (h - 1) * w + c] {
                if labels[i] > 0 {
                    touches_border[labels[i] as usize - 1] = true;
                }
            }
        }
        for r in 0..h {
            for i in [r * w, r * w + w - 1] {
                if labels[i] > 0 {
                    touches_border[labels[i] as usize - 1] = true;
                }
            }
        }
    }
    for (cell, &label) in mask.iter_mut().zip(&labels) {
        if label > 0 {
            let l = label as usize - 1;
            if sizes[l] < min_pixels && !touches_border[l] {
                *cell = !value;
            }
        }
    }
}

/// The print compared with the estimated footprint.
#[derive(Clone, Debug, PartialEq)]
pub struct PrintComparison {
    /// Ink area of the print's footprint (mm²): the ink on the sheet less the stray ink.
    pub area_mm2: f64,
    /// Intersection over union with the footprint it was aligned to.
    pub iou: f64,
    /// Intersection over union, same alignment, with the other band's footprint.
    pub iou_other: f64,
    /// Print → plane: rotation (degrees, counter-clockwise) after the optional mirror, then
    /// the translation of the print's ink centroid (plane coordinates, mm).
    pub rotation_deg: f64,
    pub centroid_xy: [f64; 2],
    /// The print had to be mirrored (it was scanned from the other side).
    pub mirrored: bool,
    /// Ink that, once aligned, lies wholly away from the estimated footprint (farther than
    /// the margin from the outline of both bands): smudges, labels, a ruler on the sheet.
    /// Not part of `area_mm2` or the IoU (mm², and how many connected blobs).
    pub stray_ink_mm2: f64,
    pub stray_ink_regions: usize,
    /// Ink of the footprint that falls where the estimate has no surface (a hole in the
    /// estimate, or beyond its edge): the estimate cannot say whether that touched (mm²;
    /// counted in the IoU as not matched).
    pub ink_without_estimate_mm2: f64,
    /// Intersection over union where the estimate has a surface: `iou` without that ink, so
    /// that a hole in the camera's cloud over the contact does not read as estimation error.
    pub iou_where_measured: f64,
}

/// Cell of the grid the global alignment search runs on (mm): fine enough to tell lugs and
/// grooves apart, coarse enough to try every turn of the print.
const GLOBAL_CELL_MM: f64 = 3.0;
/// Turns of the print tried by the global search (degrees between them), and the shifts
/// tried at each around the match of the centroids: a grid (± range, step; mm), then the
/// eight neighbours of its best at half the step. The range covers the centroid moving with
/// ink the footprint does not have, or the other way round.
const GLOBAL_ROTATION_STEP_DEG: f64 = 3.0;
const GLOBAL_SHIFT_RANGE_MM: f64 = 15.0;
const GLOBAL_SHIFT_STEP_MM: f64 = 5.0;
/// Placements of the global search refined locally, best first, at least this far apart in
/// turn (degrees) unless mirrored differently: a pattern symmetric under a mirror or a half
/// turn ties in pairs, so several keep a margin.
const GLOBAL_CANDIDATES: usize = 4;
const CANDIDATE_SEPARATION_DEG: f64 = 10.0;
/// Ink farther than this from the outline of the estimated footprint (mm, or this fraction of
/// the outline's larger extent, whichever is more) is stray.
const STRAY_MARGIN_MM: f64 = 10.0;
const STRAY_MARGIN_FRACTION: f64 = 0.1;
/// Stray ink that moved the ink's centroid by more than this (mm, half the global shift
/// range) has the print aligned again without it.
const STRAY_REALIGN_MM: f64 = 0.5 * GLOBAL_SHIFT_RANGE_MM;

/// Rigid placement of the print on the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Placement {
    mirrored: bool,
    /// Radians.
    rotation: f64,
    /// Where the pivot of the print (the centroid of all its ink) goes (plane mm).
    shift: [f64; 2],
}

/// Plane point → print point as `linear · p + offset`.
#[derive(Clone, Copy, Debug)]
struct ToPrint {
    linear: [[f64; 2]; 2],
    offset: [f64; 2],
}

impl ToPrint {
    fn apply(&self, [x, y]: [f64; 2]) -> [f64; 2] {
        let m = &self.linear;
        [
            m[0][0] * x + m[0][1] * y + self.offset[0],
            m[1][0] * x + m[1][1] * y + self.offset[1],
        ]
    }
}

impl Placement {
    /// Plane point → print point, given the pivot the print turns about: the inverse
    /// rotation, then the mirror (its own inverse).
    fn print_from_plane(&self, pivot: [f64; 2]) -> ToPrint {
        let (s, c) = self.rotation.sin_cos();
        let flip = if self.mirrored { -1.0 } else { 1.0 };
        let linear = [[flip * c, flip * s], [-s, c]];
        let [sx, sy] = self.shift;
        ToPrint {
            linear,
            offset: [
                pivot[0] - (linear[0][0] * sx + linear[0][1] * sy),
                pivot[1] - (linear[1][0] * sx + linear[1][1] * sy),
            ],
        }
    }

    /// Print point → plane point (the inverse of `print_from_plane`).
    fn plane_point(&self, pivot: [f64; 2], [x, y]: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.rotation.sin_cos();
        let (rx, ry) = (x - pivot[0], y - pivot[1]);
        let rx = if self.mirrored { -rx } else { rx };
        [
            self.shift[0] + c * rx - s * ry,
            self.shift[1] + s * rx + c * ry,
        ]
    }
}

/// Weighted sample points of a footprint mask: (plane point, area mm²).
struct Samples {
    points: Vec<([f64; 2], f64)>,
    area: f64,
}

fn fine_samples(raster: &ClearanceRaster, mask: &[bool]) -> Samples {
    let cell = raster.cell_area();
    let points: Vec<([f64; 2], f64)> = (0..mask.len())
        .filter(|&i| mask[i])
        .map(|i| (raster.cell_centre(i % raster.cols, i / raster.cols), cell))
        .collect();
    let area = points.len() as f64 * cell;
    Samples { points, area }
}

/// The mask pooled into cells of about `cell_mm`: one sample per cell, at its centre,
/// weighted by the mask's area in it.
fn pooled_samples(raster: &ClearanceRaster, mask: &[bool], cell_mm: f64) -> Samples {
    let k = ((cell_mm / raster.resolution_mm).round() as usize).max(1);
    let cols = raster.cols.div_ceil(k);
    let rows = raster.rows.div_ceil(k);
    let mut counts = vec![0u32; cols * rows];
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (col, row) = (i % raster.cols, i / raster.cols);
        counts[(row / k) * cols + col / k] += 1;
    }
    let cell = raster.cell_area();
    let size = k as f64 * raster.resolution_mm;
    let points: Vec<([f64; 2], f64)> = counts
        .iter()
        .enumerate()
        .filter(|(_, n)| **n > 0)
        .map(|(i, &n)| {
            (
                [
                    raster.x0 + ((i % cols) as f64 + 0.5) * size,
                    raster.y0 + ((i / cols) as f64 + 0.5) * size,
                ],
                n as f64 * cell,
            )
        })
        .collect();
    let area = points.iter().map(|p| p.1).sum();
    Samples { points, area }
}

/// The print's ink pooled on a grid (print coordinates): the ink fraction of each cell. The
/// global search looks up the print at one point per `GLOBAL_CELL_MM` of footprint; on the
/// pooled ink that lookup is the cell's ink share instead of one pixel, which would alias
/// every lug edge.
struct PooledInk {
    cell_mm: f64,
    cols: usize,
    rows: usize,
    fraction: Vec<f32>,
}

impl PooledInk {
    fn of(print: &PrintMask, ink: &[bool], cell_mm: f64) -> PooledInk {
        let k = ((cell_mm / print.pixel_mm).round() as usize).max(1);
        let (cols, rows) = (print.width.div_ceil(k), print.height.div_ceil(k));
        let mut count = vec![0u32; cols * rows];
        for (i, _) in ink.iter().enumerate().filter(|(_, m)| **m) {
            let (col, row_from_bottom) = (i % print.width, print.height - 1 - i / print.width);
            count[(row_from_bottom / k) * cols + col / k] += 1;
        }
        let pixels = (k * k) as f32;
        PooledInk {
            cell_mm: k as f64 * print.pixel_mm,
            cols,
            rows,
            fraction: count.iter().map(|&n| n as f32 / pixels).collect(),
        }
    }

    fn at(&self, [x, y]: [f64; 2]) -> f32 {
        match (
            cell_index(x / self.cell_mm, self.cols),
            cell_index(y / self.cell_mm, self.rows),
        ) {
            (Some(col), Some(row)) => self.fraction[row * self.cols + col],
            _ => 0.0,
        }
    }
}

/// Ink of a print to align: its pixels (possibly with stray ink removed), their area and
/// centroid. Every placement turns the print about the same `pivot` (the centroid of all its
/// ink), so placements found with and without stray ink are the same kind of thing.
struct Ink<'a> {
    print: &'a PrintMask,
    ink: Vec<bool>,
    area: f64,
    centroid: [f64; 2],
    pivot: [f64; 2],
}

impl<'a> Ink<'a> {
    fn new(print: &'a PrintMask, ink: Vec<bool>, pivot: Option<[f64; 2]>) -> Ink<'a> {
        let pixel_area = print.pixel_mm * print.pixel_mm;
        let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
        for [x, y] in ink_points(print, &ink) {
            n += 1;
            sx += x;
            sy += y;
        }
        let n_f = n.max(1) as f64;
        let centroid = [sx / n_f, sy / n_f];
        Ink {
            print,
            area: n as f64 * pixel_area,
            centroid,
            pivot: pivot.unwrap_or(centroid),
            ink,
        }
    }

    fn is_ink(&self, [x, y]: [f64; 2]) -> bool {
        let p = self.print;
        match (
            cell_index(x / p.pixel_mm, p.width),
            cell_index(y / p.pixel_mm, p.height),
        ) {
            (Some(col), Some(row_from_bottom)) => {
                self.ink[(p.height - 1 - row_from_bottom) * p.width + col]
            }
            _ => false,
        }
    }

    /// Area (mm²) of `samples` on ink, placed.
    fn overlap(&self, samples: &Samples, placement: &Placement) -> f64 {
        let to_print = placement.print_from_plane(self.pivot);
        sum_in_order(&samples.points, |&(p, a)| {
            if self.is_ink(to_print.apply(p)) {
                a
            } else {
                0.0
            }
        })
    }

    fn iou(&self, samples: &Samples, placement: &Placement) -> f64 {
        intersection_over_union(self.overlap(samples, placement), samples.area, self.area)
    }
}

/// Intersection over union of two regions of areas `a` and `b` that overlap by `overlap`.
fn intersection_over_union(overlap: f64, a: f64, b: f64) -> f64 {
    overlap / (a + b - overlap)
}

/// Centres of the `ink` pixels in print coordinates (mm): x right, y up from the lower left.
fn ink_points<'a>(print: &'a PrintMask, ink: &'a [bool]) -> impl Iterator<Item = [f64; 2]> + 'a {
    (0..ink.len()).filter(|&i| ink[i]).map(|i| {
        let (col, row) = (i % print.width, i / print.width);
        [
            (col as f64 + 0.5) * print.pixel_mm,
            ((print.height - row) as f64 - 0.5) * print.pixel_mm,
        ]
    })
}

/// Centroid of a weighted point set.
fn centroid_of(points: &[([f64; 2], f64)]) -> [f64; 2] {
    let (mut w, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for &([x, y], a) in points {
        w += a;
        sx += a * x;
        sy += a * y;
    }
    [sx / w, sy / w]
}

/// Every turn (both ways round) with the best of a grid of shifts at each, on pooled ink:
/// the best few placements, well apart, for the local search. Footprints are often nearly
/// round or symmetric, so their principal axes do not say which way round the print lies,
/// and a local search from a wrong start stops on a wrong pose.
fn global_candidates(ink: &Ink, samples: &Samples, target_centroid: [f64; 2]) -> Vec<Placement> {
    let pooled = PooledInk::of(ink.print, &ink.ink, GLOBAL_CELL_MM);
    let turns = (360.0 / GLOBAL_ROTATION_STEP_DEG).round() as usize;
    let steps = (GLOBAL_SHIFT_RANGE_MM / GLOBAL_SHIFT_STEP_MM).round() as i64;
    let mut found: Vec<(Placement, f64)> = (0..2 * turns)
        .into_par_iter()
        .map(|job| {
            let mirrored = job >= turns;
            let rotation = ((job % turns) as f64 * GLOBAL_ROTATION_STEP_DEG).to_radians();
            let turned = Placement {
                mirrored,
                rotation,
                shift: [0.0, 0.0],
            };
            // The shift that puts the ink's centroid on the footprint's.
            let centred = turned.plane_point(ink.pivot, ink.centroid);
            let base = [
                target_centroid[0] - centred[0],
                target_centroid[1] - centred[1],
            ];
            // Samples turned once; each shift only offsets them.
            let turn_only = ToPrint {
                linear: turned.print_from_plane(ink.pivot).linear,
                offset: [0.0; 2],
            };
            let turned_samples: Vec<([f64; 2], f64)> = samples
                .points
                .iter()
                .map(|&(p, a)| (turn_only.apply(p), a))
                .collect();
            let score = |shift: [f64; 2]| {
                let placement = Placement { shift, ..turned };
                let offset = placement.print_from_plane(ink.pivot).offset;
                let overlap: f64 = turned_samples
                    .iter()
                    .map(|&([x, y], a)| a * pooled.at([x + offset[0], y + offset[1]]) as f64)
                    .sum();
                (placement, overlap / (samples.area + ink.area - overlap))
            };
            let mut best = score(base);
            for i in -steps..=steps {
                for j in (-steps..=steps).filter(|&j| i != 0 || j != 0) {
                    let found = score([
                        base[0] + i as f64 * GLOBAL_SHIFT_STEP_MM,
                        base[1] + j as f64 * GLOBAL_SHIFT_STEP_MM,
                    ]);
                    if found.1 > best.1 {
                        best = found;
                    }
                }
            }
            let centre = best.0.shift;
            let half = 0.5 * GLOBAL_SHIFT_STEP_MM;
            for (i, j) in (-1..=1)
                .flat_map(|i| (-1..=1).map(move |j| (i, j)))
                .filter(|&ij| ij != (0, 0))
            {
                let found = score([centre[0] + i as f64 * half, centre[1] + j as f64 * half]);
                if found.1 > best.1 {
                    best = found;
                }
            }
            best
        })
        .collect();
    found.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut chosen: Vec<Placement> = Vec::with_capacity(GLOBAL_CANDIDATES);
    for (placement, _) in found {
        let apart = |c: &Placement| {
            let turn = (placement.rotation - c.rotation)
                .to_degrees()
                .rem_euclid(360.0);
            c.mirrored != placement.mirrored || turn.min(360.0 - turn) >= CANDIDATE_SEPARATION_DEG
        };
        if chosen.iter().all(apart) {
            chosen.push(placement);
            if chosen.len() == GLOBAL_CANDIDATES {
                break;
            }
        }
    }
    chosen
}

/// Pattern search over (rotation, shift) from `start`, maximising IoU on `samples`.
fn search(
    ink: &Ink,
    samples: &Samples,
    start: Placement,
    (mut rotation_step, mut shift_step): (f64, f64),
    (end_rotation, end_shift): (f64, f64),
    max_evaluations: usize,
) -> (Placement, f64) {
    let mut best = start;
    let mut best_iou = ink.iou(samples, &best);
    let mut evaluations = 1;
    while evaluations < max_evaluations && (rotation_step > end_rotation || shift_step > end_shift)
    {
        let mut improved = false;
        let moves = [
            (rotation_step, 0.0, 0.0),
            (-rotation_step, 0.0, 0.0),
            (0.0, shift_step, 0.0),
            (0.0, -shift_step, 0.0),
            (0.0, 0.0, shift_step),
            (0.0, 0.0, -shift_step),
        ];
        for (dr, dx, dy) in moves {
            let candidate = Placement {
                rotation: best.rotation + dr,
                shift: [best.shift[0] + dx, best.shift[1] + dy],
                ..best
            };
            let value = ink.iou(samples, &candidate);
            evaluations += 1;
            if value > best_iou {
                best_iou = value;
                best = candidate;
                improved = true;
            }
        }
        if !improved {
            rotation_step *= 0.5;
            shift_step *= 0.5;
        }
    }
    (best, best_iou)
}

/// The footprint sampled for each stage of the alignment.
struct AlignmentSamples {
    global: Samples,
    coarse: Samples,
    refine: Samples,
    fine: Samples,
}

/// Global search, local search from its best candidates, again on a finer grid, polish on
/// the fine raster.
fn align(ink: &Ink, samples: &AlignmentSamples) -> Placement {
    let AlignmentSamples {
        global,
        coarse,
        refine,
        fine,
    } = samples;
    let target = centroid_of(&coarse.points);
    let mut best: Option<(Placement, f64)> = None;
    for start in global_candidates(ink, global, target) {
        let found = search(
            ink,
            coarse,
            start,
            (
                SEARCH_START_ROTATION_DEG.to_radians(),
                SEARCH_START_SHIFT_MM,
            ),
            (SEARCH_END_ROTATION_DEG.to_radians(), SEARCH_END_SHIFT_MM),
            MAX_SEARCH_EVALUATIONS,
        );
        if best.is_none_or(|(_, b)| found.1 > b) {
            best = Some(found);
        }
    }
    let placement = best.map_or(
        Placement {
            mirrored: false,
            rotation: 0.0,
            shift: target,
        },
        |(p, _)| p,
    );
    let (placement, _) = search(
        ink,
        refine,
        placement,
        (
            0.25 * SEARCH_START_ROTATION_DEG.to_radians(),
            0.25 * SEARCH_START_SHIFT_MM,
        ),
        (SEARCH_END_ROTATION_DEG.to_radians(), SEARCH_END_SHIFT_MM),
        MAX_REFINE_EVALUATIONS,
    );
    search(
        ink,
        fine,
        placement,
        (POLISH_ROTATION_DEG.to_radians(), POLISH_SHIFT_MM),
        (SEARCH_END_ROTATION_DEG.to_radians(), SEARCH_END_SHIFT_MM),
        MAX_POLISH_EVALUATIONS,
    )
    .0
}

/// Distance (mm) from `p` to a counter-clockwise convex polygon, 0 inside.
fn distance_to_convex(polygon: &[[f64; 2]], p: [f64; 2]) -> f64 {
    if inside_convex(polygon, p) {
        return 0.0;
    }
    let n = polygon.len();
    (0..n)
        .map(|k| {
            let (a, b) = (polygon[k], polygon[(k + 1) % n]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let length_sq = ex * ex + ey * ey;
            let t = if length_sq > 0.0 {
                (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / length_sq).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p[0] - a[0] - t * ex).hypot(p[1] - a[1] - t * ey)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Outline (convex hull of the cells) of the union of two masks on `raster`.
fn outline_of(raster: &ClearanceRaster, a: &[bool], b: &[bool]) -> Vec<[f64; 2]> {
    let cell = raster.resolution_mm;
    let mut corners = Vec::new();
    for row in 0..raster.rows {
        let line = row * raster.cols..(row + 1) * raster.cols;
        let set = |i: &usize| a[*i] || b[*i];
        let first = line.clone().find(set);
        let last = line.rev().find(set);
        if let (Some(first), Some(last)) = (first, last) {
            let y = raster.y0 + row as f64 * cell;
            for col in [first % raster.cols, last % raster.cols + 1] {
                let x = raster.x0 + col as f64 * cell;
                corners.push([x, y]);
                corners.push([x, y + cell]);
            }
        }
    }
    convex_hull(corners)
}

/// The blobs of ink that lie, once placed, wholly farther than the margin from `outline`.
/// Returns the ink without them, their area (mm²) and how many there are.
fn without_stray_ink(
    ink: &Ink,
    placement: &Placement,
    outline: &[[f64; 2]],
) -> (Vec<bool>, f64, usize) {
    let print = ink.print;
    let extent = Rect::around(outline.iter().copied()).map_or(0.0, |r| r.width().max(r.height()));
    let margin = STRAY_MARGIN_MM.max(STRAY_MARGIN_FRACTION * extent);
    let (labels, sizes) = label_regions(&ink.ink, print.width, print.height);
    let mut near = vec![false; sizes.len()];
    for (i, &label) in labels.iter().enumerate() {
        if label == 0 || near[label as usize - 1] {
            continue;
        }
        let (col, row) = (i % print.width, i / print.width);
        let q = [
            (col as f64 + 0.5) * print.pixel_mm,
            ((print.height - row) as f64 - 0.5) * print.pixel_mm,
        ];
        if distance_to_convex(outline, placement.plane_point(ink.pivot, q)) <= margin {
            near[label as usize - 1] = true;
        }
    }
    let kept: Vec<bool> = labels
        .iter()
        .map(|&l| l > 0 && near[l as usize - 1])
        .collect();
    let stray_pixels: usize = sizes
        .iter()
        .zip(&near)
        .filter(|(_, n)| !**n)
        .map(|(s, _)| s)
        .sum();
    let regions = near.iter().filter(|n| !**n).count();
    (
        kept,
        stray_pixels as f64 * print.pixel_mm * print.pixel_mm,
        regions,
    )
}

/// Aligns `print` to the footprint `mask` (cells of `raster`) and measures the overlap; `other`
/// is a second footprint (the other band) measured with the same alignment. Ink lying wholly
/// away from both footprints' outline once aligned is stray (see [`PrintComparison`]): the
/// print is aligned again without it, and it counts in neither the area nor the IoU.
pub fn compare_print(
    print: &PrintMask,
    raster: &ClearanceRaster,
    mask: &[bool],
    other: &[bool],
) -> Result<PrintComparison, PrintError> {
    let coarse = pooled_samples(raster, mask, SEARCH_CELL_MM);
    if coarse.points.is_empty() {
        return Err(PrintError::NoFootprint);
    }
    let samples = AlignmentSamples {
        global: pooled_samples(raster, mask, GLOBAL_CELL_MM),
        refine: pooled_samples(raster, mask, REFINE_CELL_MM),
        fine: fine_samples(raster, mask),
        coarse,
    };
    let outline = outline_of(raster, mask, other);

    let all = Ink::new(print, print.ink.clone(), None);
    let mut placement = align(&all, &samples);
    let (mut kept, mut stray_mm2, mut stray_regions) =
        without_stray_ink(&all, &placement, &outline);
    let cleaned = Ink::new(print, kept.clone(), Some(all.pivot));
    let moved =
        (cleaned.centroid[0] - all.centroid[0]).hypot(cleaned.centroid[1] - all.centroid[1]);
    if stray_regions > 0 && cleaned.area > 0.0 && moved > STRAY_REALIGN_MM {
        // Stray ink pulled the centroid the global search starts from by much of its shift
        // range: align the rest again, and judge what is stray from that placement. (Stray ink
        // adds nothing to the overlap, so otherwise the placement stands.)
        placement = align(&cleaned, &samples);
        (kept, stray_mm2, stray_regions) = without_stray_ink(&all, &placement, &outline);
    }
    let ink = Ink::new(print, kept, Some(all.pivot));
    if ink.area == 0.0 {
        return Err(PrintError::NoInkNearFootprint {
            stray_mm2,
            regions: stray_regions,
        });
    }
    let overlap = ink.overlap(&samples.fine, &placement);
    let iou = intersection_over_union(overlap, samples.fine.area, ink.area);
    let other_samples = fine_samples(raster, other);
    let iou_other = if other_samples.points.is_empty() {
        0.0
    } else {
        ink.iou(&other_samples, &placement)
    };
    let pixel_area = print.pixel_mm * print.pixel_mm;
    let without_estimate = ink_points(print, &ink.ink)
        .filter(|&q| {
            raster
                .cell_at(placement.plane_point(ink.pivot, q))
                .is_none_or(|(col, row)| raster.clearance[row * raster.cols + col].is_nan())
        })
        .count();
    let without_estimate_mm2 = without_estimate as f64 * pixel_area;
    let iou_where_measured = intersection_over_union(
        overlap,
        samples.fine.area,
        (ink.area - without_estimate_mm2).max(0.0),
    );
    let degrees = placement.rotation.to_degrees().rem_euclid(360.0);
    Ok(PrintComparison {
        area_mm2: ink.area,
        iou,
        iou_other,
        rotation_deg: if degrees > 180.0 {
            degrees - 360.0
        } else {
            degrees
        },
        centroid_xy: placement.plane_point(ink.pivot, ink.centroid),
        mirrored: placement.mirrored,
        stray_ink_mm2: stray_mm2,
        stray_ink_regions: stray_regions,
        ink_without_estimate_mm2: without_estimate_mm2,
        iou_where_measured,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan_of(w: usize, h: usize, ink: impl Fn(usize, usize) -> bool) -> PrintScan {
        PrintScan {
            width: w,
            height: h,
            luminance: (0..w * h)
                .map(|i| if ink(i % w, i / w) { 0.1 } else { 0.9 })
                .collect(),
        }
    }

    #[test]
    fn otsu_splits_two_levels() {
        let mut histogram = [0u64; HISTOGRAM_BINS];
        histogram[20] = 100;
        histogram[230] = 300;
        let (t, low, high) = otsu(&histogram);
        assert!(t > 20.0 / 256.0 && t <= 230.0 / 256.0, "{t}");
        assert!((low - 20.5 / 256.0).abs() < 1e-9 && (high - 230.5 / 256.0).abs() < 1e-9);
    }

    #[test]
    fn dark_ink_light_ink_and_specks() {
        // A 40 × 20 px block at 100 dpi plus one dark pixel of dust.
        let scan = scan_of(100, 60, |c, r| {
            ((30..70).contains(&c) && (20..40).contains(&r)) || (c == 5 && r == 5)
        });
        let mask = threshold_print(&scan, 100.0).unwrap();
        assert!(mask.ink_is_dark);
        assert_eq!(mask.ink_pixels, 800);
        let inverted = PrintScan {
            luminance: scan.luminance.iter().map(|l| 1.0 - l).collect(),
            ..scan
        };
        let mask = threshold_print(&inverted, 100.0).unwrap();
        assert!(!mask.ink_is_dark);
        assert_eq!(mask.ink_pixels, 800);
    }

    #[test]
    fn blank_pages_are_refused() {
        let blank = scan_of(50, 50, |_, _| false);
        assert!(matches!(
            threshold_print(&blank, 100.0),
            Err(PrintError::Uniform { .. })
        ));
        // Noise only.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let noisy = PrintScan {
            width: 80,
            height: 80,
            luminance: (0..6400)
                .map(|_| 0.9 + rng.random_range(-0.05..0.05))
                .collect(),
        };
        assert!(matches!(
            threshold_print(&noisy, 100.0),
            Err(PrintError::NoContrast { .. })
        ));
    }
}
