//! Lift-off inside the footprint: an overloaded tyre bulges away from the obstacle in the
//! centre of its contact patch (the paper saw it at 42 mm deflection). The clearance inside
//! the outline is not a measure of it on its own, because grooves are deep; what lifts off is
//! the *tread top*. The tread top is found as the surface connected to the contact without
//! crossing a lug wall: grown from the contact over neighbouring cells whose clearance changes
//! gently. Its largest clearance inside the outline is the lift-off.

use super::footprint::inside_convex;
use super::raster::ClearanceRaster;
use crate::geometry::Point;

/// Side of the cells the growth runs on (mm): coarse enough to average the estimate's noise,
/// fine enough for SUV blocks.
pub const TREAD_TOP_CELL_MM: f64 = 1.0;
/// Steepest slope (clearance change per distance) still counted as tread top. Drafted lug
/// walls are steeper than 3; noise on a 1 mm grid at σ = 0.5 mm gives slopes below 1.
pub const TREAD_TOP_MAX_SLOPE: f64 = 1.0;

/// The lift-off of the tread top inside the outline.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftOff {
    /// Largest clearance of the tread top inside the outline (mm; mean over 3 × 3 cells of
    /// 1 mm, so that noise does not raise it).
    pub max_mm: f64,
    /// Where it is: plane coordinates (mm) and the surface point (estimate frame, mm).
    pub at_xy: [f64; 2],
    pub at: Point,
    /// Tread top inside the outline that is not in contact (mm²).
    pub lifted_area_mm2: f64,
}

/// Lift-off of the tread connected to the cells with clearance ≤ `band` inside `outline`.
pub fn measure_lift_off(
    raster: &ClearanceRaster,
    band: f64,
    outline: &[[f64; 2]],
) -> Option<LiftOff> {
    let k = ((TREAD_TOP_CELL_MM / raster.resolution_mm).round() as usize).max(1);
    let (cols, rows) = (raster.cols.div_ceil(k), raster.rows.div_ceil(k));
    let cell = k as f64 * raster.resolution_mm;
    // Lowest clearance in each coarse cell (for the growth: a cell straddling a lug edge
    // belongs to the top), and the mean of its top part, within twice the band of that lowest
    // (for the value: the estimate's noise averages out, a lug wall in the cell does not count).
    let step = (TREAD_TOP_MAX_SLOPE * cell) as f32;
    let window = (2.0 * band) as f32;
    let mut coarse = vec![f32::NAN; cols * rows];
    for row in 0..raster.rows {
        for col in 0..raster.cols {
            let c = raster.clearance[row * raster.cols + col];
            let target = &mut coarse[(row / k) * cols + col / k];
            if !c.is_nan() && (target.is_nan() || c < *target) {
                *target = c;
            }
        }
    }
    let mut sum = vec![0.0f64; cols * rows];
    let mut count = vec![0u32; cols * rows];
    for row in 0..raster.rows {
        for col in 0..raster.cols {
            let c = raster.clearance[row * raster.cols + col];
            let i = (row / k) * cols + col / k;
            if c <= coarse[i] + window {
                sum[i] += c as f64;
                count[i] += 1;
            }
        }
    }
    let band = band as f32;
    let mut top = vec![false; coarse.len()];
    let mut stack: Vec<usize> = (0..coarse.len()).filter(|&i| coarse[i] <= band).collect();
    for &i in &stack {
        top[i] = true;
    }
    while let Some(i) = stack.pop() {
        let (col, row) = (i % cols, i / cols);
        let neighbours = [
            (col > 0).then(|| i - 1),
            (col + 1 < cols).then(|| i + 1),
            (row > 0).then(|| i - cols),
            (row + 1 < rows).then(|| i + cols),
        ];
        for j in neighbours.into_iter().flatten() {
            if !top[j] && !coarse[j].is_nan() && (coarse[j] - coarse[i]).abs() <= step {
                top[j] = true;
                stack.push(j);
            }
        }
    }
    let centre = |i: usize| {
        [
            raster.x0 + ((i % cols) as f64 + 0.5) * cell,
            raster.y0 + ((i / cols) as f64 + 0.5) * cell,
        ]
    };
    // The value of a tread-top cell: the mean clearance over it and its tread-top neighbours,
    // so that the largest one is the lift-off and not the largest spike of noise.
    let smoothed = |i: usize| {
        let (col, row) = ((i % cols) as i64, (i / cols) as i64);
        let (mut s, mut n) = (0.0, 0u32);
        for dr in -1..=1 {
            for dc in -1..=1 {
                let (r, c) = (row + dr, col + dc);
                if r < 0 || c < 0 || r >= rows as i64 || c >= cols as i64 {
                    continue;
                }
                let j = r as usize * cols + c as usize;
                if top[j] && count[j] > 0 {
                    s += sum[j];
                    n += count[j];
                }
            }
        }
        (s / n.max(1) as f64) as f32
    };
    let mut best: Option<(f32, usize)> = None;
    let mut lifted = 0usize;
    for i in (0..coarse.len()).filter(|&i| top[i]) {
        if !inside_convex(outline, centre(i)) {
            continue;
        }
        if coarse[i] > band {
            lifted += 1;
        }
        let value = smoothed(i);
        if best.is_none_or(|(c, _)| value > c) {
            best = Some((value, i));
        }
    }
    let (max, i) = best?;
    let at_xy = centre(i);
    Some(LiftOff {
        max_mm: (max as f64).max(0.0),
        at_xy,
        at: raster.frame.point_at(at_xy) + raster.frame.normal * max as f64,
        lifted_area_mm2: lifted as f64 * cell * cell,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::footprint::measure_footprint;
    use crate::contact::frame::PlaneFrame;
    use crate::contact::plane::Plane;
    use crate::geometry::Vector;

    /// A raster drawn directly: clearance(x, y) over a 200 × 100 mm field at 0.5 mm.
    fn raster_of(f: impl Fn(f64, f64) -> f64) -> ClearanceRaster {
        let plane = Plane {
            normal: Vector::z(),
            offset: 0.0,
        };
        let frame = PlaneFrame::with_any_axes(&plane, Point::origin());
        let (cols, rows, res) = (400, 200, 0.5);
        let mut clearance = Vec::with_capacity(cols * rows);
        for row in 0..rows {
            for col in 0..cols {
                let (x, y) = (
                    (col as f64 + 0.5) * res - 100.0,
                    (row as f64 + 0.5) * res - 50.0,
                );
                clearance.push(f(x, y) as f32);
            }
        }
        ClearanceRaster {
            frame,
            resolution_mm: res,
            cols,
            rows,
            x0: -100.0,
            y0: -50.0,
            clearance,
            u: None,
            v: None,
        }
    }

    /// Lugs 30 mm deep every 40 mm (20 mm wide grooves) on a crown that lifts `lift` mm
    /// in the centre and is pressed flat elsewhere.
    fn lugged(lift: f64) -> impl Fn(f64, f64) -> f64 {
        move |x: f64, y: f64| {
            let r2 = (x / 60.0).powi(2) + (y / 30.0).powi(2);
            let crown = lift * (1.0 - r2).max(0.0) + ((x.abs() - 90.0).max(0.0)).powi(2) / 10.0;
            let groove = if x.rem_euclid(40.0) < 20.0 { 30.0 } else { 0.0 };
            crown + groove
        }
    }

    #[test]
    fn grooves_are_not_lift_off() {
        let raster = raster_of(lugged(0.0));
        let footprint = measure_footprint(&raster, 0.5).unwrap();
        let lift = measure_lift_off(&raster, 0.5, &footprint.outline).unwrap();
        assert!(lift.max_mm < 0.6, "{lift:?}");
    }

    #[test]
    fn a_lifted_centre_is_measured() {
        let raster = raster_of(lugged(4.0));
        let footprint = measure_footprint(&raster, 0.5).unwrap();
        let lift = measure_lift_off(&raster, 0.5, &footprint.outline).unwrap();
        // The crown peaks at 4 mm in the centre, at the edge of the lug that ends at x = 0.
        assert!((lift.max_mm - 4.0).abs() < 0.1, "{lift:?}");
        assert!(lift.at_xy[0] < 0.0 && lift.at_xy[0] > -2.0, "{lift:?}");
        assert!(lift.lifted_area_mm2 > 1000.0);
    }
}
