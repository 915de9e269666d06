//! Section curves from a scanned picture of a painted cross-section (light section on a dark
//! background, as the paper's flat-bed scans): the sub-pixel boundary of the section, split at
//! the two beads into the inner and the outer curve.
//!
//! 1. Threshold half-way between the background and the paint grey (their means either side
//!    of Otsu's split), unless one is given.
//! 2. Marching squares on the pixel centres with linear interpolation along cell edges: a
//!    closed sub-pixel contour for every light region; the largest is the section.
//! 3. The contour is resampled at a quarter pixel and lightly smoothed along its length
//!    (scanner noise), which rounds corners by well under a pixel.
//! 4. The beads are the two places where the boundary turns through about 180° within a few
//!    section thicknesses (the ends of the open U); everywhere else the turning over such a
//!    window is far less (a lug turns +90° then −90°). The split points are the two corners of
//!    each bead face (a quarter and three quarters of the way through that turn). Of the two
//!    long arcs left, the one that turns the wrong way (concave) is the inner curve.
//!
//! Image coordinates: x_mm = column × mm_per_pixel, y_mm = (height − row) × mm_per_pixel,
//! with pixel centres at half-integers, so y grows upwards as in the curve files.

use super::error::SectionProblem;
use crate::Curve2;
use nalgebra::{Point2, Vector2};
use rayon::prelude::*;
use std::collections::HashMap;
use std::f64::consts::PI;

/// A grey picture, values in [0, 1], rows from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct GreyImage {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<f32>,
}

impl GreyImage {
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.pixels[y * self.width + x]
    }
}

/// How to extract.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtractOptions {
    /// Pixel size (mm): 25.4 / dpi.
    pub mm_per_pixel: f64,
    /// Grey level of the boundary in [0, 1]; `None`: half-way between background and paint.
    pub threshold: Option<f32>,
    /// Spacing of the written points (mm); `None`: one pixel.
    pub point_spacing: Option<f64>,
    /// Gaussian blur of the picture before the contour is traced (pixels, standard
    /// deviation; 0: none).
    pub presmooth_px: f64,
    /// Gaussian smoothing along the traced boundary (pixels, standard deviation; 0: none).
    pub smoothing_px: f64,
}

impl ExtractOptions {
    /// The defaults for a scan at `dpi`: threshold half-way, points a pixel apart, default
    /// blur and smoothing.
    pub fn at_dpi(dpi: f64) -> ExtractOptions {
        ExtractOptions {
            mm_per_pixel: MM_PER_INCH / dpi,
            threshold: None,
            point_spacing: None,
            presmooth_px: DEFAULT_PRESMOOTH_PX,
            smoothing_px: DEFAULT_SMOOTHING_PX,
        }
    }
}

/// Millimetres per inch, for dpi.
pub const MM_PER_INCH: f64 = 25.4;

/// Default blur before tracing (pixels). Linear interpolation between pixel centres is
/// biased on the sharp, box-filtered edges of an ideal scan (up to 0.13 px on a disc); on a
/// slightly blurred picture the grey profile across an edge is smooth and the bias drops to
/// ~0.02 px, while the blur moves a curved edge by only σ²κ/2.
pub const DEFAULT_PRESMOOTH_PX: f64 = 0.7;
/// Default smoothing along the traced contour (pixels).
pub const DEFAULT_SMOOTHING_PX: f64 = 0.5;

/// Resampling step of the contour before smoothing and splitting, in pixels.
const FINE_STEP_PX: f64 = 0.25;
/// Bead window: this many mean section thicknesses of boundary.
const BEAD_WINDOW_THICKNESSES: f64 = 3.0;
/// A bead turns through at least this much within its window (radians).
const BEAD_MIN_TURN: f64 = 2.0 * PI / 3.0;
/// The bead-face corners: where the turn through the bead window reaches these fractions.
const BEAD_CORNER_FRACTIONS: (f64, f64) = (0.25, 0.75);
/// A section is a band at least this many times longer than it is thick.
const MIN_BAND_ASPECT: f64 = 6.0;
/// The two beads are at least this fraction of the perimeter apart.
const BEAD_MIN_SEPARATION: f64 = 0.25;
/// Histogram bins for the background/paint levels.
const HISTOGRAM_BINS: usize = 256;

/// The curves found in a picture, in mm, and what was found on the way.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtractedSection {
    /// Inner and outer curve, both running from the bead on the left (smaller x) to the other.
    pub inner: Curve2,
    pub outer: Curve2,
    pub threshold: f32,
    pub background_level: f32,
    pub paint_level: f32,
    /// Closed light regions found; the largest is the section.
    pub regions: usize,
    /// Centres of the two bead faces (mm), left one first.
    pub beads: [Point2<f64>; 2],
    /// Mean section thickness, 2 × area / perimeter (mm).
    pub mean_thickness: f64,
    pub area_mm2: f64,
}

/// Extracts the inner and outer curve of the painted section in `image`.
pub fn extract_section(
    image: &GreyImage,
    options: &ExtractOptions,
) -> Result<ExtractedSection, SectionProblem> {
    let fail = |m: String| SectionProblem::Extract(m);
    if image.width < 3 || image.height < 3 {
        return Err(fail(format!(
            "the picture is {} × {} pixels; too small to hold a section",
            image.width, image.height
        )));
    }
    if !(options.mm_per_pixel.is_finite() && options.mm_per_pixel > 0.0) {
        return Err(SectionProblem::BadOptions(format!(
            "pixel size {} mm must be positive (give --dpi)",
            options.mm_per_pixel
        )));
    }
    let (background, paint) = levels(image);
    if paint - background < 0.1 {
        return Err(fail(format!(
            "no contrast: the darkest and lightest grey levels are {background:.2} and \
{paint:.2}; a painted section is light on a dark background"
        )));
    }
    let threshold = options.threshold.unwrap_or(0.5 * (background + paint));
    let loops = if options.presmooth_px > 0.0 {
        contour_loops(&gaussian_blur(image, options.presmooth_px), threshold)
    } else {
        contour_loops(image, threshold)
    };
    let regions = loops.len();
    let px = options.mm_per_pixel;
    let to_mm = |p: &Vector2<f64>| Vector2::new(p.x * px, (image.height as f64 - p.y) * px);
    let biggest = loops
        .iter()
        .map(|l| l.iter().map(to_mm).collect::<Vec<_>>())
        .max_by(|a, b| signed_area(a).abs().total_cmp(&signed_area(b).abs()))
        .ok_or_else(|| fail(format!("no light region at threshold {threshold:.3}")))?;
    let mut boundary = biggest;
    if signed_area(&boundary) < 0.0 {
        boundary.reverse();
    }
    let fine = resample_closed(&boundary, FINE_STEP_PX * px);
    let fine = if options.smoothing_px > 0.0 {
        smooth_closed(&fine, options.smoothing_px / FINE_STEP_PX)
    } else {
        fine
    };
    let area = signed_area(&fine);
    let perimeter = closed_length(&fine);
    let mean_thickness = 2.0 * area / perimeter;
    let split = split_at_beads(&fine, mean_thickness)?;
    let spacing = options.point_spacing.unwrap_or(px);
    let curve = |pts: &[Vector2<f64>]| {
        Curve2::new(
            resample_open(pts, spacing)
                .into_iter()
                .map(Point2::from)
                .collect(),
        )
    };
    Ok(ExtractedSection {
        inner: curve(&split.inner),
        outer: curve(&split.outer),
        threshold,
        background_level: background,
        paint_level: paint,
        regions,
        beads: split.beads,
        mean_thickness,
        area_mm2: area,
    })
}

/// Background and paint grey: the means of the two classes of Otsu's split of the histogram.
fn levels(image: &GreyImage) -> (f32, f32) {
    let mut histogram = [0u64; HISTOGRAM_BINS];
    for &v in &image.pixels {
        let bin = ((v.clamp(0.0, 1.0) * (HISTOGRAM_BINS - 1) as f32).round()) as usize;
        histogram[bin] += 1;
    }
    let level = |b: usize| b as f64 / (HISTOGRAM_BINS - 1) as f64;
    let total: u64 = histogram.iter().sum();
    let sum: f64 = histogram
        .iter()
        .enumerate()
        .map(|(b, &n)| n as f64 * level(b))
        .sum();
    let (mut best, mut split) = (-1.0, 0);
    let (mut count0, mut sum0) = (0u64, 0.0);
    for (b, &n) in histogram.iter().enumerate() {
        count0 += n;
        sum0 += n as f64 * level(b);
        let count1 = total - count0;
        if count0 == 0 || count1 == 0 {
            continue;
        }
        let (m0, m1) = (sum0 / count0 as f64, (sum - sum0) / count1 as f64);
        let between = count0 as f64 * count1 as f64 * (m0 - m1).powi(2);
        if between > best {
            best = between;
            split = b;
        }
    }
    let mean = |range: std::ops::Range<usize>| {
        let (n, s) = range.fold((0u64, 0.0), |(n, s), b| {
            (n + histogram[b], s + histogram[b] as f64 * level(b))
        });
        if n == 0 { None } else { Some(s / n as f64) }
    };
    if best < 0.0 {
        // One grey level only.
        let m = sum / total.max(1) as f64;
        return (m as f32, m as f32);
    }
    let dark = mean(0..split + 1).unwrap_or(0.0);
    let light = mean(split + 1..HISTOGRAM_BINS).unwrap_or(dark);
    (dark as f32, light as f32)
}

/// Separable Gaussian blur (`sigma` in pixels; edges extended).
pub fn gaussian_blur(image: &GreyImage, sigma: f64) -> GreyImage {
    let (width, height) = (image.width, image.height);
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = {
        let k: Vec<f64> = (-radius..=radius)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let total: f64 = k.iter().sum();
        k.iter().map(|v| (v / total) as f32).collect()
    };
    // Rows in parallel: each output row depends on the source only.
    let pass = |src: &[f32], along_x: bool| {
        let mut out = vec![0.0f32; src.len()];
        out.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
            for (x, value) in row.iter_mut().enumerate() {
                let mut acc = 0.0;
                for (j, k) in kernel.iter().enumerate() {
                    let d = j as isize - radius;
                    let (xx, yy) = if along_x {
                        ((x as isize + d).clamp(0, width as isize - 1) as usize, y)
                    } else {
                        (x, (y as isize + d).clamp(0, height as isize - 1) as usize)
                    };
                    acc += k * src[yy * width + xx];
                }
                *value = acc;
            }
        });
        out
    };
    GreyImage {
        width,
        height,
        pixels: pass(&pass(&image.pixels, true), false),
    }
}

/// Closed iso-contours at `threshold` in pixel coordinates (x right, y down, pixel centres at
/// half-integers). The picture is surrounded by background so every contour closes.
pub fn contour_loops(image: &GreyImage, threshold: f32) -> Vec<Vec<Vector2<f64>>> {
    let (w, h) = (image.width as i64, image.height as i64);
    let below = threshold - 1.0;
    let value = |i: i64, j: i64| -> f32 {
        if i < 0 || j < 0 || i >= w || j >= h {
            below
        } else {
            image.pixels[(j * w + i) as usize]
        }
    };
    // An edge of the sample grid: from sample (i, j) to the right (dir 0) or down (dir 1).
    let key = |i: i64, j: i64, dir: i64| ((j + 1) * (w + 2) + (i + 1)) * 2 + dir;
    let point = |k: i64| -> Vector2<f64> {
        let dir = k % 2;
        let cell = k / 2;
        let (i, j) = (cell % (w + 2) - 1, cell / (w + 2) - 1);
        let (i2, j2) = if dir == 0 { (i + 1, j) } else { (i, j + 1) };
        let (a, b) = (value(i, j) as f64, value(i2, j2) as f64);
        let t = ((threshold as f64 - a) / (b - a)).clamp(0.0, 1.0);
        let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
        if dir == 0 {
            Vector2::new(x + t, y)
        } else {
            Vector2::new(x, y + t)
        }
    };
    // Cells row by row in parallel; the segments of each row are kept in order.
    let segments: Vec<[i64; 2]> = (-1..h)
        .into_par_iter()
        .flat_map_iter(|j| {
            let mut row = Vec::new();
            for i in -1..w {
                let corners = [
                    value(i, j),
                    value(i + 1, j),
                    value(i + 1, j + 1),
                    value(i, j + 1),
                ];
                let case = corners
                    .iter()
                    .enumerate()
                    .fold(0, |c, (b, &v)| c | (usize::from(v >= threshold) << b));
                if case == 0 || case == 15 {
                    continue;
                }
                let (top, right, bottom, left) = (
                    key(i, j, 0),
                    key(i + 1, j, 1),
                    key(i, j + 1, 0),
                    key(i, j, 1),
                );
                let centre_light = corners.iter().sum::<f32>() / 4.0 >= threshold;
                let pairs: &[[i64; 2]] = match case {
                    1 | 14 => &[[top, left]],
                    2 | 13 => &[[top, right]],
                    4 | 11 => &[[right, bottom]],
                    8 | 7 => &[[bottom, left]],
                    3 | 12 => &[[left, right]],
                    6 | 9 => &[[top, bottom]],
                    5 if centre_light => &[[top, right], [bottom, left]],
                    5 => &[[top, left], [right, bottom]],
                    10 if centre_light => &[[top, left], [right, bottom]],
                    10 => &[[top, right], [bottom, left]],
                    _ => &[],
                };
                row.extend_from_slice(pairs);
            }
            row
        })
        .collect();
    // Every crossed grid edge is shared by exactly two segments: chain them into loops.
    let mut at_edge: HashMap<i64, [usize; 2]> = HashMap::with_capacity(segments.len());
    for (s, seg) in segments.iter().enumerate() {
        for &k in seg {
            at_edge
                .entry(k)
                .and_modify(|e| e[1] = s)
                .or_insert([s, usize::MAX]);
        }
    }
    let mut used = vec![false; segments.len()];
    let mut loops = Vec::new();
    for start in 0..segments.len() {
        if used[start] {
            continue;
        }
        let mut ring = Vec::new();
        let mut s = start;
        let mut edge = segments[start][0];
        loop {
            used[s] = true;
            ring.push(point(edge));
            let next_edge = if segments[s][0] == edge {
                segments[s][1]
            } else {
                segments[s][0]
            };
            let pair = at_edge[&next_edge];
            let next = if pair[0] == s { pair[1] } else { pair[0] };
            edge = next_edge;
            if next == usize::MAX || used[next] {
                break;
            }
            s = next;
        }
        if ring.len() >= 3 {
            loops.push(ring);
        }
    }
    loops
}

/// Signed area of a closed polygon (positive counter-clockwise in a y-up frame).
fn signed_area(points: &[Vector2<f64>]) -> f64 {
    let n = points.len();
    0.5 * (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a.x * b.y - a.y * b.x
        })
        .sum::<f64>()
}

fn closed_length(points: &[Vector2<f64>]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| (points[(i + 1) % n] - points[i]).norm())
        .sum()
}

/// A closed polygon resampled at even arc length (about `step`).
fn resample_closed(points: &[Vector2<f64>], step: f64) -> Vec<Vector2<f64>> {
    let mut closed = points.to_vec();
    closed.push(points[0]);
    let mut out = resample_open(&closed, step);
    out.pop();
    out
}

/// An open polyline resampled at even arc length (about `step`), keeping both ends.
pub fn resample_open(points: &[Vector2<f64>], step: f64) -> Vec<Vector2<f64>> {
    let mut cumulative = Vec::with_capacity(points.len());
    cumulative.push(0.0);
    for w in points.windows(2) {
        let last = *cumulative.last().expect("starts with 0");
        cumulative.push(last + (w[1] - w[0]).norm());
    }
    let total = *cumulative.last().expect("at least one point");
    let n = ((total / step).round() as usize).max(1);
    let mut out = Vec::with_capacity(n + 1);
    let mut k = 0;
    for i in 0..=n {
        let s = total * i as f64 / n as f64;
        while k + 2 < cumulative.len() && cumulative[k + 1] < s {
            k += 1;
        }
        let span = cumulative[k + 1] - cumulative[k];
        let u = if span > 0.0 {
            ((s - cumulative[k]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(points[k] + (points[k + 1] - points[k]) * u);
    }
    out
}

/// Gaussian smoothing of a closed, evenly sampled polygon (`sigma` in samples).
fn smooth_closed(points: &[Vector2<f64>], sigma: f64) -> Vec<Vector2<f64>> {
    let n = points.len() as i64;
    let radius = (3.0 * sigma).ceil() as i64;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f64 = kernel.iter().sum();
    (0..n)
        .map(|i| {
            kernel
                .iter()
                .enumerate()
                .map(|(k, w)| points[(i + k as i64 - radius).rem_euclid(n) as usize] * *w)
                .sum::<Vector2<f64>>()
                / total
        })
        .collect()
}

struct Split {
    inner: Vec<Vector2<f64>>,
    outer: Vec<Vector2<f64>>,
    beads: [Point2<f64>; 2],
}

/// Splits a counter-clockwise closed boundary of an open U-shaped band at its two beads.
fn split_at_beads(points: &[Vector2<f64>], mean_thickness: f64) -> Result<Split, SectionProblem> {
    let n = points.len();
    let at = |i: i64| points[i.rem_euclid(n as i64) as usize];
    let turn: Vec<f64> = (0..n as i64)
        .map(|i| {
            let (a, b) = (at(i) - at(i - 1), at(i + 1) - at(i));
            (a.x * b.y - a.y * b.x).atan2(a.dot(&b))
        })
        .collect();
    let perimeter = closed_length(points);
    let step = perimeter / n as f64;
    let half = ((0.5 * BEAD_WINDOW_THICKNESSES * mean_thickness / step).round() as usize).max(1);
    if perimeter < 2.0 * MIN_BAND_ASPECT * mean_thickness || 2 * half + 1 >= n / 2 {
        return Err(SectionProblem::Extract(
            "the light region is not a long band (not an open U-shaped section)".into(),
        ));
    }
    // Turning over a window centred on each sample (cyclic prefix sums).
    let mut prefix = vec![0.0; 2 * n + 1];
    for i in 0..2 * n {
        prefix[i + 1] = prefix[i] + turn[i % n];
    }
    let window = |i: usize| {
        let start = (i + n - half) % n;
        prefix[start + 2 * half + 1] - prefix[start]
    };
    let windowed: Vec<f64> = (0..n).map(window).collect();
    let first = (0..n)
        .max_by(|&a, &b| windowed[a].total_cmp(&windowed[b]))
        .expect("a boundary has points");
    let apart = |i: usize| {
        let d = i.abs_diff(first);
        d.min(n - d) as f64 >= BEAD_MIN_SEPARATION * n as f64
    };
    let second = (0..n)
        .filter(|&i| apart(i))
        .max_by(|&a, &b| windowed[a].total_cmp(&windowed[b]));
    let second = match second {
        Some(s) if windowed[first] >= BEAD_MIN_TURN && windowed[s] >= BEAD_MIN_TURN => s,
        _ => {
            return Err(SectionProblem::Extract(format!(
                "cannot find two bead ends (the boundary turns through {:.0}° at most within \
{:.1} mm, and a bead end turns about 180°); the section must be an open U cut bead to bead",
                windowed[first].to_degrees(),
                2.0 * half as f64 * step
            )));
        }
    };
    // The two corners of each bead face.
    let corners = |centre: usize| {
        let start = (centre + n - half) % n;
        let total = windowed[centre];
        let mut sum = 0.0;
        let (mut entry, mut exit) = (None, None);
        for k in 0..=2 * half {
            sum += turn[(start + k) % n];
            if entry.is_none() && sum >= BEAD_CORNER_FRACTIONS.0 * total {
                entry = Some((start + k) % n);
            }
            if exit.is_none() && sum >= BEAD_CORNER_FRACTIONS.1 * total {
                exit = Some((start + k) % n);
            }
        }
        (
            entry.unwrap_or(start),
            exit.unwrap_or((start + 2 * half) % n),
        )
    };
    let (a, b) = (first.min(second), first.max(second));
    let ((a_in, a_out), (b_in, b_out)) = (corners(a), corners(b));
    let arc = |from: usize, to: usize| -> Vec<usize> {
        let len = (to + n - from) % n;
        (0..=len).map(|k| (from + k) % n).collect()
    };
    let arc_ab = arc(a_out, b_in);
    let arc_ba = arc(b_out, a_in);
    let net = |idx: &[usize]| idx.iter().map(|&i| turn[i]).sum::<f64>();
    let (inner_idx, outer_idx) = if net(&arc_ab) < net(&arc_ba) {
        (arc_ab, arc_ba)
    } else {
        (arc_ba, arc_ab)
    };
    let face = |i: usize, o: usize| Point2::from(0.5 * (points[i] + points[o]));
    let mut beads = [face(a_in, a_out), face(b_in, b_out)];
    let take = |idx: &[usize]| idx.iter().map(|&i| points[i]).collect::<Vec<_>>();
    let (mut inner, mut outer) = (take(&inner_idx), take(&outer_idx));
    if beads[1].x < beads[0].x {
        beads.swap(0, 1);
    }
    let starts_left = |c: &[Vector2<f64>]| {
        (c[0] - beads[0].coords).norm() <= (c[c.len() - 1] - beads[0].coords).norm()
    };
    if !starts_left(&inner) {
        inner.reverse();
    }
    if !starts_left(&outer) {
        outer.reverse();
    }
    Ok(Split {
        inner,
        outer,
        beads,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(width: usize, centre: (f64, f64), radius: f64) -> GreyImage {
        // Coverage by 8 × 8 supersampling is plenty for a contour check.
        let mut pixels = vec![0.1f32; width * width];
        for y in 0..width {
            for x in 0..width {
                let mut inside = 0;
                for sy in 0..8 {
                    for sx in 0..8 {
                        let px = x as f64 + (sx as f64 + 0.5) / 8.0 - centre.0;
                        let py = y as f64 + (sy as f64 + 0.5) / 8.0 - centre.1;
                        inside += usize::from(px * px + py * py <= radius * radius);
                    }
                }
                pixels[y * width + x] += 0.8 * inside as f32 / 64.0;
            }
        }
        GreyImage {
            width,
            height: width,
            pixels,
        }
    }

    #[test]
    fn contour_of_a_disc_is_round_to_a_small_fraction_of_a_pixel() {
        let image = disc(60, (30.3, 29.6), 20.0);
        let loops = contour_loops(&gaussian_blur(&image, DEFAULT_PRESMOOTH_PX), 0.5);
        assert_eq!(loops.len(), 1);
        let worst = loops[0]
            .iter()
            .map(|p| ((p - Vector2::new(30.3, 29.6)).norm() - 20.0).abs())
            .fold(0.0, f64::max);
        // Measured: 0.046 px from the interpolation, 0.017 px from the blur on exact coverage;
        // this picture's 8 × 8 supersampling adds its own steps.
        assert!(worst < 0.1, "worst radial error {worst} px");
    }

    #[test]
    fn levels_are_background_and_paint() {
        let image = disc(40, (20.0, 20.0), 12.0);
        let (dark, light) = levels(&image);
        assert!(
            (dark - 0.1).abs() < 0.02 && (light - 0.9).abs() < 0.02,
            "{dark} {light}"
        );
    }

    #[test]
    fn a_disc_has_no_beads() {
        let image = disc(60, (30.0, 30.0), 20.0);
        let options = ExtractOptions::at_dpi(254.0);
        let err = extract_section(&image, &options).unwrap_err();
        assert!(matches!(err, SectionProblem::Extract(_)), "{err:?}");
    }
}
