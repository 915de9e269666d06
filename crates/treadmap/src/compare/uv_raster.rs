//! Per-vertex values rasterised onto a regular (u, v) grid, for the heat map of distances in
//! the chart of the estimate (the paper's figures 14 and 15).

/// Rasters larger than this many cells get coarser cells.
const MAX_CELLS: usize = 4_000_000;
/// A face whose (u, v) edge is this many times the typical one spans the chart's seam (u is
/// periodic) or a gap; it is not drawn.
const MAX_EDGE_FACTOR: f64 = 8.0;
/// Faces sampled to find the typical (u, v) edge length.
const EDGE_SAMPLE: usize = 20_000;

/// A raster of values over (u, v) in mm. Row 0 is at `v_range.0`; NaN marks cells without a
/// value.
#[derive(Clone, Debug, PartialEq)]
pub struct UvRaster {
    pub values: Vec<f32>,
    pub cols: usize,
    pub rows: usize,
    pub u_range: (f64, f64),
    pub v_range: (f64, f64),
    pub cell_mm: f64,
}

/// Rasterises `values` (per vertex, NaN for none) at vertex chart coordinates `u`, `v` (mm).
/// With `faces`, each face is filled by linear interpolation of its corners (a face with a
/// corner without value is left empty); without, each cell takes the mean of its vertices.
/// `cell_mm` defaults to the typical (u, v) edge length (or point spacing). `None` when no
/// vertex has finite coordinates.
pub fn rasterise_uv(
    u: &[f64],
    v: &[f64],
    values: &[f64],
    faces: &[[u32; 3]],
    cell_mm: Option<f64>,
) -> Option<UvRaster> {
    let finite = |i: usize| u[i].is_finite() && v[i].is_finite();
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut n = 0usize;
    for i in (0..u.len()).filter(|&i| finite(i)) {
        lo = [lo[0].min(u[i]), lo[1].min(v[i])];
        hi = [hi[0].max(u[i]), hi[1].max(v[i])];
        n += 1;
    }
    if n == 0 {
        return None;
    }
    let span = [
        (hi[0] - lo[0]).max(f64::EPSILON),
        (hi[1] - lo[1]).max(f64::EPSILON),
    ];
    let typical_edge = typical_uv_edge(u, v, faces);
    let mut cell = cell_mm
        .or(typical_edge)
        .unwrap_or_else(|| (span[0] * span[1] / n as f64).sqrt())
        .max(f64::EPSILON);
    cell = cell.max((span[0] * span[1] / MAX_CELLS as f64).sqrt());
    let cols = ((span[0] / cell).ceil() as usize).max(1);
    let rows = ((span[1] / cell).ceil() as usize).max(1);
    let mut raster = UvRaster {
        values: vec![f32::NAN; cols * rows],
        cols,
        rows,
        u_range: (lo[0], lo[0] + cols as f64 * cell),
        v_range: (lo[1], lo[1] + rows as f64 * cell),
        cell_mm: cell,
    };
    if faces.is_empty() {
        let mut sum = vec![0.0f64; cols * rows];
        let mut count = vec![0u32; cols * rows];
        for i in (0..u.len()).filter(|&i| finite(i) && values[i].is_finite()) {
            let c = raster.cell_of(u[i], v[i]);
            sum[c] += values[i];
            count[c] += 1;
        }
        for (k, value) in raster.values.iter_mut().enumerate() {
            if count[k] > 0 {
                *value = (sum[k] / count[k] as f64) as f32;
            }
        }
    } else {
        let max_edge = typical_edge.map_or(f64::INFINITY, |e| e * MAX_EDGE_FACTOR);
        for face in faces {
            let [a, b, c] = face.map(|i| i as usize);
            if ![a, b, c]
                .iter()
                .all(|&i| finite(i) && values[i].is_finite())
            {
                continue;
            }
            let corners = [a, b, c].map(|i| (u[i], v[i], values[i]));
            let too_long = (0..3).any(|k| {
                let (p, q) = (corners[k], corners[(k + 1) % 3]);
                (p.0 - q.0).hypot(p.1 - q.1) > max_edge
            });
            if !too_long {
                raster.fill_triangle(corners);
            }
        }
    }
    Some(raster)
}

/// Median (u, v) edge length over a sample of the faces.
fn typical_uv_edge(u: &[f64], v: &[f64], faces: &[[u32; 3]]) -> Option<f64> {
    let step = (faces.len() / EDGE_SAMPLE).max(1);
    let mut lengths: Vec<f64> = faces
        .iter()
        .step_by(step)
        .flat_map(|f| {
            (0..3).map(move |k| {
                let (i, j) = (f[k] as usize, f[(k + 1) % 3] as usize);
                (u[i] - u[j]).hypot(v[i] - v[j])
            })
        })
        .filter(|l| l.is_finite() && *l > 0.0)
        .collect();
    if lengths.is_empty() {
        return None;
    }
    let mid = lengths.len() / 2;
    let (_, median, _) = lengths.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*median)
}

impl UvRaster {
    fn cell_of(&self, u: f64, v: f64) -> usize {
        let c = (((u - self.u_range.0) / self.cell_mm) as usize).min(self.cols - 1);
        let r = (((v - self.v_range.0) / self.cell_mm) as usize).min(self.rows - 1);
        r * self.cols + c
    }

    /// Fills the cells whose centres lie in the (u, v) triangle with the interpolated value.
    fn fill_triangle(&mut self, corners: [(f64, f64, f64); 3]) {
        let [(u0, v0, w0), (u1, v1, w1), (u2, v2, w2)] = corners;
        let det = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0);
        if det == 0.0 {
            return;
        }
        let to_col = |u: f64| (u - self.u_range.0) / self.cell_mm - 0.5;
        let to_row = |v: f64| (v - self.v_range.0) / self.cell_mm - 0.5;
        let c_lo = to_col(u0.min(u1).min(u2)).ceil().max(0.0) as usize;
        let c_hi =
            (to_col(u0.max(u1).max(u2)).floor().max(-1.0) as isize).min(self.cols as isize - 1);
        let r_lo = to_row(v0.min(v1).min(v2)).ceil().max(0.0) as usize;
        let r_hi =
            (to_row(v0.max(v1).max(v2)).floor().max(-1.0) as isize).min(self.rows as isize - 1);
        // Cells on a shared edge belong to both faces; a small tolerance keeps them from
        // falling between the two.
        const EDGE_TOLERANCE: f64 = -1e-9;
        for r in r_lo as isize..=r_hi {
            let v = self.v_range.0 + (r as f64 + 0.5) * self.cell_mm;
            for c in c_lo as isize..=c_hi {
                let u = self.u_range.0 + (c as f64 + 0.5) * self.cell_mm;
                let l1 = ((u - u0) * (v2 - v0) - (u2 - u0) * (v - v0)) / det;
                let l2 = ((u1 - u0) * (v - v0) - (u - u0) * (v1 - v0)) / det;
                let l0 = 1.0 - l1 - l2;
                if l0 >= EDGE_TOLERANCE && l1 >= EDGE_TOLERANCE && l2 >= EDGE_TOLERANCE {
                    self.values[r as usize * self.cols + c as usize] =
                        (l0 * w0 + l1 * w1 + l2 * w2) as f32;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid of vertices in (u, v) with a linear value: the raster reproduces it.
    #[test]
    fn faces_interpolate_a_linear_field() {
        let n = 11;
        let (mut u, mut v, mut w, mut faces) = (vec![], vec![], vec![], vec![]);
        for i in 0..n {
            for j in 0..n {
                u.push(i as f64 * 2.0);
                v.push(j as f64 * 2.0 - 10.0);
                w.push(0.1 * i as f64 * 2.0 - 0.3 * (j as f64 * 2.0 - 10.0));
            }
        }
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let id = |a: usize, b: usize| (a * n + b) as u32;
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        // One vertex without a value leaves its faces empty.
        w[0] = f64::NAN;
        let raster = rasterise_uv(&u, &v, &w, &faces, Some(0.5)).unwrap();
        assert_eq!((raster.cols, raster.rows), (40, 40));
        let mut filled = 0;
        for r in 0..raster.rows {
            for c in 0..raster.cols {
                let value = raster.values[r * raster.cols + c];
                let uc = raster.u_range.0 + (c as f64 + 0.5) * 0.5;
                let vc = raster.v_range.0 + (r as f64 + 0.5) * 0.5;
                if value.is_finite() {
                    filled += 1;
                    assert!((value as f64 - (0.1 * uc - 0.3 * vc)).abs() < 1e-5);
                } else {
                    assert!(
                        uc < 2.0 && vc < -8.0,
                        "only the corner cell is empty: {uc} {vc}"
                    );
                }
            }
        }
        assert_eq!(filled, 40 * 40 - 16);
    }

    #[test]
    fn points_without_faces_are_averaged_per_cell() {
        let u = [0.1, 0.2, 3.9, f64::NAN];
        let v = [0.1, 0.3, 3.9, 0.0];
        let w = [1.0, 3.0, -1.0, 5.0];
        let raster = rasterise_uv(&u, &v, &w, &[], Some(1.0)).unwrap();
        assert_eq!((raster.cols, raster.rows), (4, 4));
        assert_eq!(raster.values[0], 2.0);
        assert_eq!(raster.values[15], -1.0);
        assert_eq!(raster.values.iter().filter(|x| x.is_finite()).count(), 2);
        assert!(rasterise_uv(&[f64::NAN], &[0.0], &[1.0], &[], None).is_none());
    }
}
