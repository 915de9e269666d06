//! What a tyre engineer reads off an ink print, measured on the clearance raster for one band:
//! net and gross area, void ratio, length and width, centroid, extent in the chart.

use super::raster::ClearanceRaster;
use crate::geometry::Point;
use kiddo::{ImmutableKdTree, SquaredEuclidean};

/// A contact region smaller than this fraction of the largest one is a speck (a spike of noise
/// touching the obstacle) and does not shape the outline.
pub const OUTLINE_MIN_REGION_FRACTION: f64 = 0.01;

/// The footprint within one clearance band.
#[derive(Clone, Debug, PartialEq)]
pub struct Footprint {
    /// Surface with clearance ≤ this counts as contact (mm).
    pub band_mm: f64,
    /// Area of the surface in contact, projected on the obstacle (mm²).
    pub net_area_mm2: f64,
    /// Area inside the outline: the convex hull of the contact regions, grooves and voids
    /// closed (mm²).
    pub gross_area_mm2: f64,
    /// Fraction of the gross area not in contact: 1 − net/gross (net of the regions that
    /// shape the outline).
    pub void_ratio: f64,
    /// Extent of the outline along the rolling direction (plane x, increasing u) (mm).
    pub length_mm: f64,
    /// Extent of the outline across it (plane y, increasing v) (mm).
    pub width_mm: f64,
    /// Centre of the contact area, on the plane (estimate frame, mm).
    pub centroid: Point,
    /// The same in plane coordinates (mm).
    pub centroid_xy: [f64; 2],
    /// Mean chart coordinates over the contact (mm); `None` without `u`/`v` fields or when
    /// the chart seam runs through the contact.
    pub centroid_uv: Option<[f64; 2]>,
    /// Smallest and largest `u`, `v` in contact (mm), with the same conditions.
    pub u_range_mm: Option<[f64; 2]>,
    pub v_range_mm: Option<[f64; 2]>,
    /// Area inside the outline where the estimate has no surface (holes in the camera's
    /// cloud that the estimate keeps as holes; mm²): contact there is not measured.
    pub unmeasured_area_mm2: f64,
    /// The contact expected in those holes (mm²): each unmeasured cell takes the state of the
    /// nearest measured one, as a lug edge or a groove runs on across a hole. Reported beside
    /// the net area, never in it: it is an estimate of what the camera did not see.
    pub unmeasured_contact_mm2: f64,
    /// Raster cells in contact.
    pub contact_cells: usize,
    /// Connected contact regions (8-connected), and how many of them shape the outline.
    pub regions: usize,
    pub outline_regions: usize,
    /// The outline, counter-clockwise, in plane coordinates (mm).
    pub outline: Vec<[f64; 2]>,
}

/// Cells with clearance ≤ `band`.
pub fn contact_mask(raster: &ClearanceRaster, band: f64) -> Vec<bool> {
    let band = band as f32;
    raster.clearance.iter().map(|&c| c <= band).collect()
}

/// Labels 8-connected regions of `mask`; returns the label per cell (0 = none) and the cell
/// count of each label (index = label − 1).
pub fn label_regions(mask: &[bool], cols: usize, rows: usize) -> (Vec<u32>, Vec<usize>) {
    let mut labels = vec![0u32; mask.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || labels[start] != 0 {
            continue;
        }
        let label = sizes.len() as u32 + 1;
        let mut size = 0;
        labels[start] = label;
        stack.push(start);
        while let Some(cell) = stack.pop() {
            size += 1;
            let (col, row) = (cell % cols, cell / cols);
            for dr in -1i64..=1 {
                for dc in -1i64..=1 {
                    let (r, c) = (row as i64 + dr, col as i64 + dc);
                    if r < 0 || c < 0 || r >= rows as i64 || c >= cols as i64 {
                        continue;
                    }
                    let next = r as usize * cols + c as usize;
                    if mask[next] && labels[next] == 0 {
                        labels[next] = label;
                        stack.push(next);
                    }
                }
            }
        }
        sizes.push(size);
    }
    (labels, sizes)
}

/// Convex hull (Andrew's monotone chain), counter-clockwise, no repeated end point.
pub fn convex_hull(mut points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * points.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Area of a simple polygon (shoelace), positive for counter-clockwise.
pub fn polygon_area(polygon: &[[f64; 2]]) -> f64 {
    let n = polygon.len();
    0.5 * (0..n)
        .map(|k| {
            let (a, b) = (polygon[k], polygon[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
}

/// Whether `p` is inside (or on) the counter-clockwise convex polygon.
pub fn inside_convex(polygon: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = polygon.len();
    n >= 3
        && (0..n).all(|k| {
            let (a, b) = (polygon[k], polygon[(k + 1) % n]);
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
        })
}

/// The footprint of the cells with clearance ≤ `band`; `None` when nothing is in contact.
pub fn measure_footprint(raster: &ClearanceRaster, band: f64) -> Option<Footprint> {
    footprint_of_mask(raster, &contact_mask(raster, band), band)
}

/// The footprint of the cells of `mask` (contact found within `band`, recorded with it);
/// `None` when the mask is empty.
pub fn footprint_of_mask(raster: &ClearanceRaster, mask: &[bool], band: f64) -> Option<Footprint> {
    let (cols, rows) = (raster.cols, raster.rows);
    let (labels, sizes) = label_regions(mask, cols, rows);
    let largest = *sizes.iter().max()?;
    let min_size = (OUTLINE_MIN_REGION_FRACTION * largest as f64).ceil() as usize;
    let shapes_outline: Vec<bool> = sizes.iter().map(|&s| s >= min_size).collect();
    let cell = raster.resolution_mm;

    // Outline: hull of the corners of the first and last outline cell of every row.
    let mut corners = Vec::new();
    let mut outline_cells = 0usize;
    for row in 0..rows {
        let line = &labels[row * cols..(row + 1) * cols];
        let kept = |&l: &u32| l != 0 && shapes_outline[l as usize - 1];
        let first = line.iter().position(kept);
        let last = line.iter().rposition(kept);
        outline_cells += line.iter().filter(|l| kept(l)).count();
        if let (Some(first), Some(last)) = (first, last) {
            let y_lo = raster.y0 + row as f64 * cell;
            for col in [first, last + 1] {
                let x = raster.x0 + col as f64 * cell;
                corners.push([x, y_lo]);
                corners.push([x, y_lo + cell]);
            }
        }
    }
    let outline = convex_hull(corners);
    let gross = polygon_area(&outline);
    let (x_lo, x_hi, y_lo, y_hi) = outline.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), p| (a.min(p[0]), b.max(p[0]), c.min(p[1]), d.max(p[1])),
    );

    // Centroid and chart extent over every contact cell.
    let mut count = 0usize;
    let mut sum_xy = [0.0; 2];
    let mut uv_sum = [0.0; 2];
    let mut uv_count = 0usize;
    let mut seam = false;
    let mut u_range = [f64::INFINITY, f64::NEG_INFINITY];
    let mut v_range = [f64::INFINITY, f64::NEG_INFINITY];
    for row in 0..rows {
        for col in 0..cols {
            let i = row * cols + col;
            if !mask[i] {
                continue;
            }
            count += 1;
            let [x, y] = raster.cell_centre(col, row);
            sum_xy[0] += x;
            sum_xy[1] += y;
            if let (Some(u), Some(v)) = (&raster.u, &raster.v) {
                let (u, v) = (u[i] as f64, v[i] as f64);
                if u.is_nan() {
                    seam = true;
                    continue;
                }
                uv_sum[0] += u;
                uv_sum[1] += v;
                uv_count += 1;
                u_range = [u_range[0].min(u), u_range[1].max(u)];
                v_range = [v_range[0].min(v), v_range[1].max(v)];
            }
        }
    }
    let holes = unmeasured_in_outline(raster, mask, &outline);
    let centroid_xy = [sum_xy[0] / count as f64, sum_xy[1] / count as f64];
    let chart_ok = uv_count > 0 && !seam;
    let net = count as f64 * raster.cell_area();
    let outline_net = outline_cells as f64 * raster.cell_area();
    Some(Footprint {
        band_mm: band,
        net_area_mm2: net,
        gross_area_mm2: gross,
        void_ratio: if gross > 0.0 {
            (1.0 - outline_net / gross).max(0.0)
        } else {
            0.0
        },
        length_mm: x_hi - x_lo,
        width_mm: y_hi - y_lo,
        centroid: raster.frame.point_at(centroid_xy),
        centroid_xy,
        centroid_uv: chart_ok.then(|| [uv_sum[0] / uv_count as f64, uv_sum[1] / uv_count as f64]),
        u_range_mm: chart_ok.then_some(u_range),
        v_range_mm: (uv_count > 0).then_some(v_range),
        unmeasured_area_mm2: holes.cells as f64 * raster.cell_area(),
        unmeasured_contact_mm2: holes.contact_cells as f64 * raster.cell_area(),
        contact_cells: count,
        regions: sizes.len(),
        outline_regions: shapes_outline.iter().filter(|&&k| k).count(),
        outline,
    })
}

/// Cells inside the outline without surface, and how many of them the nearest measured cell
/// puts in contact.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct UnmeasuredCells {
    cells: usize,
    contact_cells: usize,
}

/// The holes of the raster inside `outline`, each cell filled with the state (in `mask` or
/// not) of the nearest measured cell on the holes' rims (Euclidean, so that a lug edge runs
/// straight on across a hole).
fn unmeasured_in_outline(
    raster: &ClearanceRaster,
    mask: &[bool],
    outline: &[[f64; 2]],
) -> UnmeasuredCells {
    let (cols, rows) = (raster.cols, raster.rows);
    let hole = |col: usize, row: usize| {
        raster.clearance[row * cols + col].is_nan()
            && inside_convex(outline, raster.cell_centre(col, row))
    };
    let holes: Vec<(usize, usize)> = (0..rows)
        .flat_map(|row| (0..cols).map(move |col| (col, row)))
        .filter(|&(col, row)| hole(col, row))
        .collect();
    // The rims: measured cells next to a hole cell.
    let mut rim = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for &(col, row) in &holes {
        for r in row.saturating_sub(1)..(row + 2).min(rows) {
            for c in col.saturating_sub(1)..(col + 2).min(cols) {
                let i = r * cols + c;
                if !raster.clearance[i].is_nan() && seen.insert(i) {
                    rim.push(i);
                }
            }
        }
    }
    let cells = holes.len();
    if rim.is_empty() {
        // No hole, or none with measured surface round it to say what is under it.
        return UnmeasuredCells {
            cells,
            contact_cells: 0,
        };
    }
    let entries: Vec<[f64; 2]> = rim
        .iter()
        .map(|&i| raster.cell_centre(i % cols, i / cols))
        .collect();
    let Ok(tree) = ImmutableKdTree::<f64, 2>::new_from_slice(&entries) else {
        return UnmeasuredCells {
            cells,
            contact_cells: 0,
        };
    };
    let contact_cells = holes
        .iter()
        .filter(|&&(col, row)| {
            let nearest = tree
                .query(&raster.cell_centre(col, row))
                .nearest_one::<SquaredEuclidean<f64>>()
                .execute();
            mask[rim[nearest.item as usize]]
        })
        .count();
    UnmeasuredCells {
        cells,
        contact_cells,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_and_inner_points() {
        let hull = convex_hull(vec![
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 1.0],
            [2.0, 2.0],
            [0.0, 2.0],
        ]);
        assert_eq!(hull.len(), 4);
        assert!((polygon_area(&hull) - 4.0).abs() < 1e-12);
        assert!(inside_convex(&hull, [1.0, 1.0]));
        assert!(!inside_convex(&hull, [3.0, 1.0]));
    }

    #[test]
    fn hull_against_brute_force() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..50 {
            let points: Vec<[f64; 2]> = (0..40)
                .map(|_| [rng.random_range(-5.0..5.0), rng.random_range(-3.0..3.0)])
                .collect();
            let hull = convex_hull(points.clone());
            // Every point is inside; every hull vertex is one of the points.
            for p in &points {
                let n = hull.len();
                for k in 0..n {
                    let (a, b) = (hull[k], hull[(k + 1) % n]);
                    let side = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
                    assert!(side >= -1e-9);
                }
            }
            assert!(hull.iter().all(|h| points.contains(h)));
        }
    }

    #[test]
    fn regions_are_eight_connected() {
        #[rustfmt::skip]
        let mask = [
            true,  false, false, true,
            false, true,  false, true,
            false, false, false, false,
        ];
        let (labels, sizes) = label_regions(&mask, 4, 3);
        assert_eq!(sizes, vec![2, 2]);
        assert_eq!(labels[0], labels[5]);
        assert_ne!(labels[0], labels[3]);
    }
}
