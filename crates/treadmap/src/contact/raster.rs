//! The estimate as the obstacle sees it: a fine raster over the plane holding, for every cell
//! centre, the clearance of the surface nearest the obstacle there (a z-buffer of the
//! triangulated surface, linear inside each triangle), with the chart coordinates of that
//! surface point.
//!
//! Areas are counted on this raster rather than by clipping triangles to the band, because
//! the obstacle touches the *union* of the surface's projection: folded or overlapping sheets,
//! steep lug walls and noisy slivers would be counted twice (or as wall area) by a sum of
//! clipped triangles, while the raster counts what lies in front. The same raster gives the
//! outline, the clearance map, the picture and the print comparison on one grid. Its error is
//! the sampling of the contact boundary, which at 0.25 mm cells is a few mm² on a patch of tens
//! of thousands (see `clipped_projected_area`, the exact reference the tests compare with).

use super::frame::PlaneFrame;
use crate::geometry::TriangleMesh;
use crate::parallel::sum_in_order;
use rayon::prelude::*;

/// Rows rasterised by one task.
const STRIP_ROWS: usize = 32;
/// Largest raster; a finer one is coarsened to this (about 0.5 GB of buffers).
pub const MAX_RASTER_CELLS: usize = 40_000_000;

/// A rectangle in plane coordinates (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
}

impl Rect {
    pub fn around(points: impl Iterator<Item = [f64; 2]>) -> Option<Rect> {
        let mut rect: Option<Rect> = None;
        for [x, y] in points {
            let r = rect.get_or_insert(Rect {
                x_min: x,
                y_min: y,
                x_max: x,
                y_max: y,
            });
            r.x_min = r.x_min.min(x);
            r.y_min = r.y_min.min(y);
            r.x_max = r.x_max.max(x);
            r.y_max = r.y_max.max(y);
        }
        rect
    }

    pub fn grown(&self, margin: f64) -> Rect {
        Rect {
            x_min: self.x_min - margin,
            y_min: self.y_min - margin,
            x_max: self.x_max + margin,
            y_max: self.y_max + margin,
        }
    }

    pub fn width(&self) -> f64 {
        self.x_max - self.x_min
    }

    pub fn height(&self) -> f64 {
        self.y_max - self.y_min
    }
}

/// Clearance and chart coordinates of the surface nearest the obstacle, cell by cell (each
/// cell sampled at one jittered point inside it).
#[derive(Clone, Debug, PartialEq)]
pub struct ClearanceRaster {
    pub frame: PlaneFrame,
    /// Cell side (mm).
    pub resolution_mm: f64,
    pub cols: usize,
    pub rows: usize,
    /// Plane coordinates of the lower-left corner of cell (0, 0) (mm).
    pub x0: f64,
    pub y0: f64,
    /// Row-major, row 0 at `y0`: clearance (mm); NaN where no surface lies over the cell.
    pub clearance: Vec<f32>,
    /// Chart coordinates of the surface point seen (mm); NaN without data, and for triangles
    /// that straddle the chart seam (`u` wrapping round).
    pub u: Option<Vec<f32>>,
    pub v: Option<Vec<f32>>,
}

impl ClearanceRaster {
    /// Plane coordinates of the centre of cell (col, row).
    pub fn cell_centre(&self, col: usize, row: usize) -> [f64; 2] {
        [
            self.x0 + (col as f64 + 0.5) * self.resolution_mm,
            self.y0 + (row as f64 + 0.5) * self.resolution_mm,
        ]
    }

    pub fn cell_area(&self) -> f64 {
        self.resolution_mm * self.resolution_mm
    }

    /// The cell holding plane point (x, y), if inside.
    pub fn cell_at(&self, [x, y]: [f64; 2]) -> Option<(usize, usize)> {
        Some((
            cell_index((x - self.x0) / self.resolution_mm, self.cols)?,
            cell_index((y - self.y0) / self.resolution_mm, self.rows)?,
        ))
    }
}

/// `⌊c⌋` when it is one of `0..n`, else `None` (NaN too). Truncation is the floor for
/// `c ≥ 0`, and `f64::floor` is a libm call on baseline x86-64 (no SSE4.1): the print
/// alignment looks up a cell this way for every sample of every placement tried, where the
/// call was an eighth of a whole `contact --print`.
pub(crate) fn cell_index(c: f64, n: usize) -> Option<usize> {
    (c >= 0.0 && c < n as f64).then_some(c as usize)
}

/// Where cell (col, row) is sampled: a fixed pseudo-random point inside it. Sampling at the
/// cell centres would put every straight lug edge parallel to the raster at the same phase,
/// so the boundary error of all of them would add up (0.4 % of the area at 0.25 mm cells on a
/// block pattern, measured); jittered samples make it average out along each edge.
fn sample_point(x0: f64, y0: f64, resolution: f64, col: usize, row: usize) -> [f64; 2] {
    let mut h = (col as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (row as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    // splitmix64 finaliser.
    h ^= h >> 30;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    const UNIT: f64 = 1.0 / (1u64 << 32) as f64;
    let jx = (h >> 32) as f64 * UNIT;
    let jy = (h & 0xFFFF_FFFF) as f64 * UNIT;
    [
        x0 + (col as f64 + jx) * resolution,
        y0 + (row as f64 + jy) * resolution,
    ]
}

/// The cell side actually used for `region`: `requested`, or coarser when the raster would
/// exceed [`MAX_RASTER_CELLS`].
pub fn usable_resolution(region: &Rect, requested: f64) -> f64 {
    let cells = (region.width() / requested).ceil() * (region.height() / requested).ceil();
    if cells <= MAX_RASTER_CELLS as f64 {
        requested
    } else {
        requested * (cells / MAX_RASTER_CELLS as f64).sqrt() * 1.01
    }
}

/// Rasterises the surface over `region` of the plane in `frame`. `clearance` holds one value
/// per vertex (signed distance to the plane, mm).
pub fn rasterize(
    mesh: &TriangleMesh,
    clearance: &[f64],
    frame: &PlaneFrame,
    region: &Rect,
    resolution_mm: f64,
) -> ClearanceRaster {
    let positions = mesh.positions();
    let xy: Vec<[f64; 2]> = positions
        .par_iter()
        .map(|p| frame.plane_coordinates(p))
        .collect();
    let cols = ((region.width() / resolution_mm).ceil() as usize).max(1);
    let rows = ((region.height() / resolution_mm).ceil() as usize).max(1);
    let (x0, y0) = (region.x_min, region.y_min);
    let chart = match (mesh.vertices.field("u"), mesh.vertices.field("v")) {
        (Some(u), Some(v)) => Some((u, v)),
        _ => None,
    };
    // Triangles whose u spans more than half the field's range straddle the seam.
    let seam_span = chart
        .and_then(|(u, _)| u.finite_range())
        .map_or(f64::INFINITY, |(lo, hi)| 0.5 * (hi - lo));

    // Bin triangles by the strips of rows they cover.
    let strips = rows.div_ceil(STRIP_ROWS);
    // Cell units: cell (col, row) spans [col, col + 1) × [row, row + 1).
    let row_of = |y: f64| (y - y0) / resolution_mm;
    let col_of = |x: f64| (x - x0) / resolution_mm;
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); strips];
    for (f, face) in mesh.faces.iter().enumerate() {
        let ys = face.map(|i| xy[i as usize][1]);
        let xs = face.map(|i| xy[i as usize][0]);
        let lo = row_of(ys[0].min(ys[1]).min(ys[2])).floor().max(0.0);
        let hi = row_of(ys[0].max(ys[1]).max(ys[2])).floor();
        let x_lo = xs[0].min(xs[1]).min(xs[2]);
        let x_hi = xs[0].max(xs[1]).max(xs[2]);
        if hi < lo || hi < 0.0 || lo >= rows as f64 || x_hi < x0 || x_lo > region.x_max {
            continue;
        }
        let (lo, hi) = (lo as usize, (hi as usize).min(rows - 1));
        for bin in bins
            .iter_mut()
            .take(hi / STRIP_ROWS + 1)
            .skip(lo / STRIP_ROWS)
        {
            bin.push(f as u32);
        }
    }

    let cells = cols * rows;
    let mut depth = vec![f32::NAN; cells];
    let mut u_buf = vec![f32::NAN; if chart.is_some() { cells } else { 0 }];
    let mut v_buf = vec![f32::NAN; if chart.is_some() { cells } else { 0 }];
    let chunk = STRIP_ROWS * cols;
    /// A strip's index and its rows of the clearance, u and v buffers.
    type StripJob<'a> = (usize, &'a mut [f32], &'a mut [f32], &'a mut [f32]);
    let strip_jobs: Vec<StripJob> = {
        let d = depth.chunks_mut(chunk);
        let mut u_chunks = u_buf.chunks_mut(chunk);
        let mut v_chunks = v_buf.chunks_mut(chunk);
        d.enumerate()
            .map(|(s, d)| {
                (
                    s,
                    d,
                    u_chunks.next().unwrap_or(&mut []),
                    v_chunks.next().unwrap_or(&mut []),
                )
            })
            .collect()
    };
    strip_jobs
        .into_par_iter()
        .for_each(|(s, depth, u_out, v_out)| {
            let first_row = s * STRIP_ROWS;
            let strip_rows = depth.len() / cols;
            for &f in &bins[s] {
                let ids = mesh.faces[f as usize].map(|i| i as usize);
                let [a, b, c] = ids.map(|i| xy[i]);
                let twice_area = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
                if twice_area.abs() < f64::MIN_POSITIVE {
                    continue;
                }
                let cl = ids.map(|i| clearance[i]);
                let uv = chart.map(|(u, v)| {
                    let us = ids.map(|i| u.values[i]);
                    let span = us.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x))
                        - us.iter().fold(f64::INFINITY, |m, &x| m.min(x));
                    let us = if span > seam_span { [f64::NAN; 3] } else { us };
                    (us, ids.map(|i| v.values[i]))
                });
                let row_lo = (row_of(a[1].min(b[1]).min(c[1]))
                    .floor()
                    .max(first_row as f64)) as usize;
                let row_hi = row_of(a[1].max(b[1]).max(c[1]))
                    .floor()
                    .min((first_row + strip_rows - 1) as f64);
                if row_hi < row_lo as f64 {
                    continue;
                }
                let col_lo = col_of(a[0].min(b[0]).min(c[0])).floor().max(0.0) as usize;
                let col_hi = col_of(a[0].max(b[0]).max(c[0])).floor();
                if col_hi < 0.0 {
                    continue;
                }
                let col_hi = (col_hi as usize).min(cols - 1);
                let inv = 1.0 / twice_area;
                for row in row_lo..=row_hi as usize {
                    let base = (row - first_row) * cols;
                    for col in col_lo..=col_hi {
                        let [x, y] = sample_point(x0, y0, resolution_mm, col, row);
                        // Barycentric weights from edge functions.
                        let wa = ((b[0] - x) * (c[1] - y) - (c[0] - x) * (b[1] - y)) * inv;
                        let wb = ((c[0] - x) * (a[1] - y) - (a[0] - x) * (c[1] - y)) * inv;
                        let wc = 1.0 - wa - wb;
                        const EDGE_SLACK: f64 = -1e-12;
                        if wa < EDGE_SLACK || wb < EDGE_SLACK || wc < EDGE_SLACK {
                            continue;
                        }
                        let value = (wa * cl[0] + wb * cl[1] + wc * cl[2]) as f32;
                        let cell = base + col;
                        if depth[cell].is_nan() || value < depth[cell] {
                            depth[cell] = value;
                            if let Some((us, vs)) = uv {
                                u_out[cell] = (wa * us[0] + wb * us[1] + wc * us[2]) as f32;
                                v_out[cell] = (wa * vs[0] + wb * vs[1] + wc * vs[2]) as f32;
                            }
                        }
                    }
                }
            }
        });
    ClearanceRaster {
        frame: *frame,
        resolution_mm,
        cols,
        rows,
        x0,
        y0,
        clearance: depth,
        u: chart.map(|_| u_buf),
        v: chart.map(|_| v_buf),
    }
}

/// The exact area, projected onto the plane, of the parts of the triangles whose (linearly
/// interpolated) clearance is at most `band`: each triangle clipped by the half-space, its
/// projected area summed. Counts overlapping sheets twice, so it is the reference for
/// single-sheet surfaces, not the measurement.
pub fn clipped_projected_area(
    mesh: &TriangleMesh,
    clearance: &[f64],
    frame: &PlaneFrame,
    band: f64,
) -> f64 {
    sum_in_order(&mesh.faces, |face| {
        let ids = face.map(|i| i as usize);
        let pts = ids.map(|i| frame.plane_coordinates(&mesh.positions()[i]));
        let cl = ids.map(|i| clearance[i]);
        // Sutherland–Hodgman against c ≤ band.
        let mut clipped: Vec<([f64; 2], f64)> = Vec::with_capacity(4);
        for k in 0..3 {
            let (p, cp) = (pts[k], cl[k]);
            let (q, cq) = (pts[(k + 1) % 3], cl[(k + 1) % 3]);
            if cp <= band {
                clipped.push((p, cp));
            }
            if (cp <= band) != (cq <= band) {
                let t = (band - cp) / (cq - cp);
                clipped.push(([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])], band));
            }
        }
        let n = clipped.len();
        let twice: f64 = (0..n)
            .map(|k| {
                let (a, b) = (clipped[k].0, clipped[(k + 1) % n].0);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        0.5 * twice.abs()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::plane::Plane;
    use crate::geometry::{Point, PointCloud, Vector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A jittered grid surface z = f(x, y) over [0, n)², triangulated.
    pub(crate) fn height_field(
        n: usize,
        spacing: f64,
        seed: u64,
        f: impl Fn(f64, f64) -> f64,
    ) -> TriangleMesh {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut positions = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let x = i as f64 * spacing + rng.random_range(-0.3..0.3) * spacing;
                let y = j as f64 * spacing + rng.random_range(-0.3..0.3) * spacing;
                positions.push(Point::new(x, y, f(x, y)));
            }
        }
        let mut faces = Vec::new();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let a = (i * n + j) as u32;
                let (b, c, d) = (a + n as u32, a + 1, a + n as u32 + 1);
                faces.push([a, b, c]);
                faces.push([c, b, d]);
            }
        }
        TriangleMesh::new(PointCloud::from_positions(positions), faces)
    }

    #[test]
    fn raster_area_matches_exact_clipping() {
        // A bumpy surface over a plate at z = 0, seeded: raster count against exact clipping.
        for seed in 0..4u64 {
            let mesh = height_field(60, 2.0, seed, |x, y| {
                (0.02 * (x - 60.0).powi(2) + 0.01 * (y - 55.0).powi(2)) / 10.0
                    + 1.5 * ((x / 7.0).sin() * (y / 5.0).cos()).max(0.0)
            });
            let plane = Plane {
                normal: Vector::z(),
                offset: 0.0,
            };
            let clearance: Vec<f64> = mesh.positions().iter().map(|p| p.z).collect();
            let frame = PlaneFrame::with_any_axes(&plane, Point::origin());
            let region = Rect::around(mesh.positions().iter().map(|p| frame.plane_coordinates(p)))
                .unwrap()
                .grown(1.0);
            let raster = rasterize(&mesh, &clearance, &frame, &region, 0.1);
            for band in [0.2, 1.0, 2.0] {
                let counted = raster
                    .clearance
                    .iter()
                    .filter(|&&c| c <= band as f32)
                    .count() as f64
                    * raster.cell_area();
                let exact = clipped_projected_area(&mesh, &clearance, &frame, band);
                assert!(
                    (counted - exact).abs() < 0.003 * exact + 1.0,
                    "seed {seed} band {band}: raster {counted} exact {exact}"
                );
            }
        }
    }

    #[test]
    fn nearest_sheet_wins() {
        // Two parallel squares over the same spot: the raster sees the lower one only.
        let mut positions = Vec::new();
        for z in [5.0, 1.0] {
            for (x, y) in [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)] {
                positions.push(Point::new(x, y, z));
            }
        }
        let faces = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
        let mesh = TriangleMesh::new(PointCloud::from_positions(positions), faces);
        let clearance: Vec<f64> = mesh.positions().iter().map(|p| p.z).collect();
        let plane = Plane {
            normal: Vector::z(),
            offset: 0.0,
        };
        let frame = PlaneFrame::with_any_axes(&plane, Point::origin());
        let region = Rect {
            x_min: -1.0,
            y_min: -1.0,
            x_max: 11.0,
            y_max: 11.0,
        };
        let raster = rasterize(&mesh, &clearance, &frame, &region, 0.5);
        let seen: Vec<f32> = raster
            .clearance
            .iter()
            .copied()
            .filter(|c| !c.is_nan())
            .collect();
        assert_eq!(seen.len(), 400);
        assert!(seen.iter().all(|&c| (c - 1.0).abs() < 1e-6));
        // Exact clipping would count both sheets.
        let clipped = clipped_projected_area(&mesh, &clearance, &frame, 10.0);
        assert!((clipped - 200.0).abs() < 1e-9);
    }
}
