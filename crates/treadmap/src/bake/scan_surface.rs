//! How far the nodes of the smoothed chart lie off the scan's own surface, along their
//! normals: what the thickness is corrected by, so that it is measured from the liner the
//! camera will see and not from the smoother surface the normals come from.
//!
//! A noisy reference scan is charted twice (`BakeParams::noise_adaptive_smoothing`): once
//! with the base smoothing, which follows the scan's surface, and again with a smoothing that
//! follows its noise (≈ 6 mm on the synthetic suites), whose normals are steady enough to
//! be read 20–45 mm out. The second fit also rounds the liner's bends: on the synthetic suv
//! its nodes lay +0.35 mm off the scan at the shoulder (|v| ≈ 97 mm) and −0.2 mm either
//! side, so every estimate, whose inner surface follows the camera's cloud, was off there by
//! as much (unloaded map RMS 0.200 mm). Measured from the first fit's surface along the
//! same rays, the thickness reaches the same outer point from the liner's true position.

use crate::chart::Chart;
use rayon::prelude::*;

/// Gaussian σ of the offsets along u (mm). The first fit's sections are fitted apart, so
/// their noise (≈ 0.08 mm on a 0.12 mm scan) is independent from station to station, while
/// the rounding of a bend changes only over tens of mm around the tyre.
pub const OFFSET_SMOOTHING_U_MM: f64 = 8.0;
/// Gaussian σ along v (mm): the bend's rounding changes sign within ±20 mm of the shoulder.
pub const OFFSET_SMOOTHING_V_MM: f64 = 2.0;
/// A first-fit surface farther than this along the normal is not the same surface (mm).
const MAX_OFFSET_MM: f64 = 2.0;
/// Normals less aligned than this (cos 60°) are not the same surface.
const MIN_NORMAL_COS: f64 = 0.5;

/// Offsets of the smoothed chart's nodes from the scan's surface, measured and smoothed.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanSurfaceOffsets {
    /// Per node of the smoothed chart (its grid's order): how far the scan's surface lies
    /// outside the node along its normal (mm); NaN where either chart has no surface.
    pub offset_mm: Vec<f64>,
    /// Largest |offset| (mm).
    pub max_abs_mm: f64,
    /// RMS of the offsets (mm).
    pub rms_mm: f64,
}

/// The offsets of `smooth`'s nodes from `scan`, the chart of the same surface at the base
/// smoothing. The two grids differ a little (noise lengthens the first fit's centreline:
/// 1.2 mm in 2384 mm on the suv), so a node is paired by chart position, u scaled by the
/// circumferences; the offset is taken along the smooth node's normal to the plane of the
/// scan node, which makes the pairing's tangential slack (under half a node) drop out.
pub fn scan_surface_offsets(smooth: &Chart, scan: &Chart) -> ScanSurfaceOffsets {
    let (grid, scan_grid) = (smooth.grid, scan.grid);
    let raw: Vec<f64> = (0..grid.len())
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k % grid.n_u, k / grid.n_u);
            if !smooth.nodes.status[k].has_surface() {
                return f64::NAN;
            }
            let j_scan = ((grid.v(j) - scan_grid.v_first) / scan_grid.dv).round();
            let u_scan = grid.u(i) * scan_grid.circumference / grid.circumference;
            let i_scan = (u_scan / scan_grid.du).round();
            if !(j_scan >= 0.0 && (j_scan as usize) < scan_grid.n_v && i_scan >= 0.0) {
                return f64::NAN;
            }
            let ks = scan_grid.index(i_scan as usize % scan_grid.n_u, j_scan as usize);
            if !scan.nodes.status[ks].has_surface() {
                return f64::NAN;
            }
            let (n, n_scan) = (smooth.nodes.normals[k], scan.nodes.normals[ks]);
            let cos = n.dot(&n_scan);
            if cos < MIN_NORMAL_COS {
                return f64::NAN;
            }
            let offset = (scan.nodes.positions[ks] - smooth.nodes.positions[k]).dot(&n_scan) / cos;
            if offset.abs() <= MAX_OFFSET_MM {
                offset
            } else {
                f64::NAN
            }
        })
        .collect();
    let along_u = smooth_along(
        &raw,
        grid.n_u,
        grid.n_v,
        OFFSET_SMOOTHING_U_MM / grid.du,
        true,
    );
    let offset_mm = smooth_along(
        &along_u,
        grid.n_u,
        grid.n_v,
        OFFSET_SMOOTHING_V_MM / grid.dv,
        false,
    );
    let finite: Vec<f64> = offset_mm
        .iter()
        .copied()
        .filter(|d| d.is_finite())
        .collect();
    let max_abs_mm = finite.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let rms_mm = if finite.is_empty() {
        0.0
    } else {
        (finite.iter().map(|d| d * d).sum::<f64>() / finite.len() as f64).sqrt()
    };
    ScanSurfaceOffsets {
        offset_mm,
        max_abs_mm,
        rms_mm,
    }
}

/// Normalised Gaussian smoothing (σ in nodes) of a u-major `n_u × n_v` field along u
/// (periodic) or along v, over its finite values; NaN stays NaN.
fn smooth_along(field: &[f64], n_u: usize, n_v: usize, sigma: f64, along_u: bool) -> Vec<f64> {
    let radius = (3.0 * sigma).ceil().max(0.0) as i64;
    let taps: Vec<f64> = (-radius..=radius)
        .map(|d| (-0.5 * (d as f64 / sigma.max(f64::MIN_POSITIVE)).powi(2)).exp())
        .collect();
    (0..field.len())
        .into_par_iter()
        .map(|k| {
            if !field[k].is_finite() {
                return f64::NAN;
            }
            let (i, j) = ((k % n_u) as i64, (k / n_u) as i64);
            let (mut weight, mut sum) = (0.0, 0.0);
            for (d, &w) in (-radius..=radius).zip(&taps) {
                let at = if along_u {
                    Some(j as usize * n_u + (i + d).rem_euclid(n_u as i64) as usize)
                } else {
                    let jj = j + d;
                    (0..n_v as i64)
                        .contains(&jj)
                        .then(|| jj as usize * n_u + i as usize)
                };
                if let Some(value) = at.map(|a| field[a]).filter(|v| v.is_finite()) {
                    weight += w;
                    sum += w * value;
                }
            }
            sum / weight
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_keeps_a_constant_and_its_holes_and_wraps_round_u() {
        let (n_u, n_v) = (40, 9);
        let mut field = vec![0.3; n_u * n_v];
        field[4 * n_u + 7] = f64::NAN;
        for along_u in [true, false] {
            let out = smooth_along(&field, n_u, n_v, 3.0, along_u);
            for (k, v) in out.iter().enumerate() {
                if k == 4 * n_u + 7 {
                    assert!(v.is_nan());
                } else {
                    assert!((v - 0.3).abs() < 1e-12, "{k}: {v}");
                }
            }
        }
        // A spike at column 0 spreads to the last columns as to the first.
        let mut spike = vec![0.0; n_u * n_v];
        spike[0] = 1.0;
        let out = smooth_along(&spike, n_u, n_v, 2.0, true);
        assert!((out[1] - out[n_u - 1]).abs() < 1e-12 && out[1] > 0.0);
        assert_eq!(out[n_u], 0.0);
    }
}
