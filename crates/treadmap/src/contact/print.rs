//! Comparison with an ink print: the scan is thresholded automatically (Otsu), cleaned of
//! specks, scaled to mm by its dpi, aligned to the estimated footprint by a rotation and a
//! translation (and a mirror image, since a print on paper is seen from the tyre side and may
//! be scanned either way up), and compared by area and intersection over union.

use super::error::PrintError;
use super::footprint::label_regions;
use super::raster::ClearanceRaster;
use rayon::prelude::*;

/// Ink and paper must differ by at least this much of the grey scale for an image to hold a
/// print (blank paper with scanner noise splits into two classes only ~0.1 apart).
pub const MIN_PRINT_CONTRAST: f64 = 0.25;
/// Ink specks and paper holes smaller than this are scanning dust and ink texture (mm²).
pub const PRINT_SPECK_MM2: f64 = 2.0;
const MM_PER_INCH: f64 = 25.4;
const HISTOGRAM_BINS: usize = 256;
/// Cell of the coarse grid the alignment search runs on (mm).
const SEARCH_CELL_MM: f64 = 1.0;
/// First steps of the alignment search and where it stops.
const SEARCH_START_ROTATION_DEG: f64 = 2.0;
const SEARCH_START_SHIFT_MM: f64 = 4.0;
const SEARCH_END_ROTATION_DEG: f64 = 0.01;
const SEARCH_END_SHIFT_MM: f64 = 0.02;
const MAX_SEARCH_EVALUATIONS: usize = 600;
/// Starting placements searched from (of eight), best first: a mirror-symmetric pattern
/// ties in pairs, so three keep a margin.
const SEARCHED_STARTS: usize = 3;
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

    fn is_ink(&self, [x, y]: [f64; 2]) -> bool {
        // Print coordinates: x right, y up from the lower-left corner (mm).
        let col = (x / self.pixel_mm).floor();
        let row_from_bottom = (y / self.pixel_mm).floor();
        if col < 0.0 || row_from_bottom < 0.0 {
            return false;
        }
        let (col, rb) = (col as usize, row_from_bottom as usize);
        if col >= self.width || rb >= self.height {
            return false;
        }
        self.ink[(self.height - 1 - rb) * self.width + col]
    }

    /// Ink pixel centres in print coordinates (mm).
    fn ink_points(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        (0..self.ink.len()).filter(|&i| self.ink[i]).map(|i| {
            let (col, row) = (i % self.width, i / self.width);
            [
                (col as f64 + 0.5) * self.pixel_mm,
                ((self.height - row) as f64 - 0.5) * self.pixel_mm,
            ]
        })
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
    /// Ink area of the print (mm²).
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
}

/// Rigid placement of the print on the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Placement {
    mirrored: bool,
    /// Radians.
    rotation: f64,
    /// Where the print's ink centroid goes (plane mm).
    shift: [f64; 2],
}

impl Placement {
    /// Plane point → print point, given the print's ink centroid.
    fn print_point(&self, centroid: [f64; 2], [x, y]: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.rotation.sin_cos();
        let (dx, dy) = (x - self.shift[0], y - self.shift[1]);
        // Inverse rotation, then the mirror (its own inverse).
        let (rx, ry) = (c * dx + s * dy, -s * dx + c * dy);
        let rx = if self.mirrored { -rx } else { rx };
        [centroid[0] + rx, centroid[1] + ry]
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

fn coarse_samples(raster: &ClearanceRaster, mask: &[bool]) -> Samples {
    let k = ((SEARCH_CELL_MM / raster.resolution_mm).round() as usize).max(1);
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

fn iou(print: &PrintMask, centroid: [f64; 2], samples: &Samples, placement: &Placement) -> f64 {
    let overlap: f64 = samples
        .points
        .par_iter()
        .filter(|(p, _)| print.is_ink(placement.print_point(centroid, *p)))
        .map(|(_, a)| a)
        .sum();
    overlap / (samples.area + print.area_mm2() - overlap)
}

/// Orientation of the major axis and the centroid of a weighted point set.
fn moments(points: impl Iterator<Item = ([f64; 2], f64)>) -> ([f64; 2], f64) {
    let (mut w, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for ([x, y], a) in points {
        w += a;
        sx += a * x;
        sy += a * y;
        sxx += a * x * x;
        sxy += a * x * y;
        syy += a * y * y;
    }
    let (mx, my) = (sx / w, sy / w);
    let (cxx, cxy, cyy) = (sxx / w - mx * mx, sxy / w - mx * my, syy / w - my * my);
    ([mx, my], 0.5 * (2.0 * cxy).atan2(cxx - cyy))
}

/// Pattern search over (rotation, shift) from `start`, maximising IoU on `samples`.
fn search(
    print: &PrintMask,
    centroid: [f64; 2],
    samples: &Samples,
    start: Placement,
    (mut rotation_step, mut shift_step): (f64, f64),
    (end_rotation, end_shift): (f64, f64),
    max_evaluations: usize,
) -> (Placement, f64) {
    let mut best = start;
    let mut best_iou = iou(print, centroid, samples, &best);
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
            let value = iou(print, centroid, samples, &candidate);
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

/// Aligns `print` to the footprint `mask` (cells of `raster`) and measures the overlap; `other`
/// is a second footprint (the other band) measured with the same alignment.
pub fn compare_print(
    print: &PrintMask,
    raster: &ClearanceRaster,
    mask: &[bool],
    other: &[bool],
) -> Result<PrintComparison, PrintError> {
    let coarse = coarse_samples(raster, mask);
    if coarse.points.is_empty() {
        return Err(PrintError::NoFootprint);
    }
    let (print_centroid, print_angle) = moments(print.ink_points().map(|p| (p, 1.0)));
    let (target_centroid, target_angle) = moments(coarse.points.iter().copied());
    // Starts: the principal axes matched in each of their four senses, with and without
    // the mirror; the search runs from the best few.
    let mut starts: Vec<(Placement, f64)> = [false, true]
        .into_iter()
        .flat_map(|mirrored| {
            // Mirroring x turns an axis at angle α into one at π − α.
            let angle = if mirrored {
                std::f64::consts::PI - print_angle
            } else {
                print_angle
            };
            (0..4).map(move |quarter| Placement {
                mirrored,
                rotation: target_angle - angle + quarter as f64 * std::f64::consts::FRAC_PI_2,
                shift: target_centroid,
            })
        })
        .map(|p| (p, iou(print, print_centroid, &coarse, &p)))
        .collect();
    starts.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut best: Option<(Placement, f64)> = None;
    for (start, _) in starts.into_iter().take(SEARCHED_STARTS) {
        let found = search(
            print,
            print_centroid,
            &coarse,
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
    let (placement, _) = best.ok_or(PrintError::NoFootprint)?;
    let fine = fine_samples(raster, mask);
    let (placement, fine_iou) = search(
        print,
        print_centroid,
        &fine,
        placement,
        (POLISH_ROTATION_DEG.to_radians(), POLISH_SHIFT_MM),
        (SEARCH_END_ROTATION_DEG.to_radians(), SEARCH_END_SHIFT_MM),
        MAX_POLISH_EVALUATIONS,
    );
    let other_samples = fine_samples(raster, other);
    let iou_other = if other_samples.points.is_empty() {
        0.0
    } else {
        iou(print, print_centroid, &other_samples, &placement)
    };
    let degrees = placement.rotation.to_degrees().rem_euclid(360.0);
    Ok(PrintComparison {
        area_mm2: print.area_mm2(),
        iou: fine_iou,
        iou_other,
        rotation_deg: if degrees > 180.0 {
            degrees - 360.0
        } else {
            degrees
        },
        centroid_xy: placement.shift,
        mirrored: placement.mirrored,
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
