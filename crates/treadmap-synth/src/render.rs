//! Pictures of a generated suite (`treadmap synth --render`), drawn with the shared heat-map
//! helper of `treadmap-io` (colour bar, scale bar, bundled font):
//!
//! * `reference/tread_map.png` — the exact thickness `t(u, v)` unrolled (what `bake` should
//!   reproduce);
//! * `reference/tread_below.png` — the unloaded tread round the contact seen from below, as
//!   a height image;
//! * `<case>/outer_below.png` — the loaded outside seen from the obstacle: clearance to the
//!   obstacle, 0 where the rubber touches it;
//! * `<case>/inner_displacement.png` and `<case>/inner_strain.png` — how far the inner
//!   surface moved along its normal, and its largest principal strain, over the camera's view.
//!
//! Meshes are drawn with a small orthographic z-buffer rasteriser (nearest surface wins).

use crate::error::SynthError;
use crate::generate::{Case, Reference};
use crate::mechanics::shell::CONTACT_CENTRE;
use crate::model::TyreModel;
use std::path::{Path, PathBuf};
use treadmap::{Point, Vector};
use treadmap_io::image::{ColourScale, Heatmap, render_heatmap, write_png};

/// Raster cell of the pictures (mm).
const TREAD_MAP_CELL: f64 = 2.0;
const VIEW_CELL: f64 = 1.0;
/// Half-angle of the part of the unloaded tyre drawn from below (rad).
const BELOW_HALF_ANGLE: f64 = 0.6;
/// Clearance range of the loaded outside picture (mm).
const CLEARANCE_RANGE: (f64, f64) = (0.0, 15.0);

/// A scalar raster over a rectangle in mm (row 0 at `y_range.0`).
#[derive(Clone, Debug)]
pub struct Raster {
    pub values: Vec<f32>,
    pub cols: usize,
    pub rows: usize,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
}

/// Orthographic raster of a mesh seen along `view` (from the viewer into the scene), with
/// `right` and `up` the picture's axes: at each cell, `values` interpolated on the nearest
/// triangle. Empty cells are NaN.
pub fn rasterise(
    positions: &[Point],
    values: &[f64],
    faces: &[[u32; 3]],
    right: Vector,
    up: Vector,
    view: Vector,
    cell: f64,
) -> Option<Raster> {
    let used: Vec<usize> = faces
        .iter()
        .flat_map(|f| f.iter().map(|&i| i as usize))
        .collect();
    if used.is_empty() {
        return None;
    }
    let ab = |p: &Point| (p.coords.dot(&right), p.coords.dot(&up));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &i in &used {
        let (a, b) = ab(&positions[i]);
        x0 = x0.min(a);
        x1 = x1.max(a);
        y0 = y0.min(b);
        y1 = y1.max(b);
    }
    let cols = (((x1 - x0) / cell).ceil() as usize).max(1);
    let rows = (((y1 - y0) / cell).ceil() as usize).max(1);
    let mut depth = vec![f64::INFINITY; cols * rows];
    let mut out = vec![f32::NAN; cols * rows];
    for f in faces {
        let p: Vec<(f64, f64, f64, f64)> = f
            .iter()
            .map(|&i| {
                let q = &positions[i as usize];
                let (a, b) = ab(q);
                (a, b, q.coords.dot(&view), values[i as usize])
            })
            .collect();
        let (ax, ay) = ((p[0].0 - x0) / cell, (p[0].1 - y0) / cell);
        let (bx, by) = ((p[1].0 - x0) / cell, (p[1].1 - y0) / cell);
        let (cx, cy) = ((p[2].0 - x0) / cell, (p[2].1 - y0) / cell);
        let det = (bx - ax) * (cy - ay) - (cx - ax) * (by - ay);
        if det.abs() < 1e-12 {
            continue;
        }
        let lo_x = ax.min(bx).min(cx).floor().max(0.0) as usize;
        let hi_x = (ax.max(bx).max(cx).ceil() as usize).min(cols - 1);
        let lo_y = ay.min(by).min(cy).floor().max(0.0) as usize;
        let hi_y = (ay.max(by).max(cy).ceil() as usize).min(rows - 1);
        for row in lo_y..=hi_y {
            let y = row as f64 + 0.5;
            for col in lo_x..=hi_x {
                let x = col as f64 + 0.5;
                let w1 = ((x - ax) * (cy - ay) - (cx - ax) * (y - ay)) / det;
                let w2 = ((bx - ax) * (y - ay) - (x - ax) * (by - ay)) / det;
                let w0 = 1.0 - w1 - w2;
                if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                    continue;
                }
                let d = w0 * p[0].2 + w1 * p[1].2 + w2 * p[2].2;
                let k = row * cols + col;
                if d < depth[k] {
                    depth[k] = d;
                    out[k] = (w0 * p[0].3 + w1 * p[1].3 + w2 * p[2].3) as f32;
                }
            }
        }
    }
    Some(Raster {
        values: out,
        cols,
        rows,
        x_range: (x0, x0 + cols as f64 * cell),
        y_range: (y0, y0 + rows as f64 * cell),
    })
}

fn picture_error(path: &Path, e: impl std::fmt::Display) -> SynthError {
    SynthError::Output {
        path: path.to_path_buf(),
        problem: format!("cannot draw: {e}"),
    }
}

#[allow(clippy::too_many_arguments)]
fn draw(
    path: &Path,
    raster: &Raster,
    title: String,
    x_label: &str,
    y_label: &str,
    value_label: &str,
    range: Option<(f64, f64)>,
    colours: ColourScale,
) -> Result<PathBuf, SynthError> {
    let map = Heatmap {
        values: &raster.values,
        cols: raster.cols,
        rows: raster.rows,
        x_range: raster.x_range,
        y_range: raster.y_range,
        title,
        x_label: x_label.into(),
        y_label: y_label.into(),
        value_label: value_label.into(),
        value_range: range,
        colours,
        scale_bar: true,
    };
    let image = render_heatmap(&map).map_err(|e| picture_error(path, e))?;
    write_png(path, &image)?;
    Ok(path.to_path_buf())
}

/// The reference's pictures, into `dir`.
pub fn reference_pictures(
    model: &TyreModel,
    reference: &Reference,
    dir: &Path,
) -> Result<Vec<PathBuf>, SynthError> {
    let name = &model.spec().name;
    let c = model.circumference();
    let h = model.half_length();
    let cols = (c / TREAD_MAP_CELL).ceil() as usize;
    let rows = (2.0 * h / TREAD_MAP_CELL).ceil() as usize;
    let mut values = Vec::with_capacity(cols * rows);
    for r in 0..rows {
        let v = -h + (r as f64 + 0.5) * 2.0 * h / rows as f64;
        for k in 0..cols {
            let u = (k as f64 + 0.5) * c / cols as f64;
            values.push(model.thickness(u, v).map_or(f32::NAN, |t| t as f32));
        }
    }
    let map = Raster {
        values,
        cols,
        rows,
        x_range: (0.0, c),
        y_range: (-h, h),
    };
    let mut out = vec![draw(
        &dir.join("tread_map.png"),
        &map,
        format!("{name}: true thickness t(u, v)"),
        "u (mm, from tag 0)",
        "v (mm)",
        "thickness (mm)",
        None,
        ColourScale::Viridis,
    )?];
    // The unloaded tread round the contact, seen from below (looking along +y).
    let positions: Vec<Point> = reference
        .outer_material
        .iter()
        .map(|m| model.material_point(m.u, m.v, m.h))
        .collect();
    let near = |p: &Point| {
        let a = p.y.atan2(p.x);
        ((a - CONTACT_CENTRE + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI)
            .abs()
            < BELOW_HALF_ANGLE
            && p.y < -0.5 * model.centreline_radius()
    };
    let faces: Vec<[u32; 3]> = reference
        .outer
        .faces
        .iter()
        .filter(|f| f.iter().all(|&i| near(&positions[i as usize])))
        .copied()
        .collect();
    let lowest = positions.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    let heights: Vec<f64> = positions.iter().map(|p| p.y - lowest).collect();
    if let Some(raster) = rasterise(
        &positions,
        &heights,
        &faces,
        Vector::x(),
        Vector::z(),
        Vector::y(),
        VIEW_CELL,
    ) {
        out.push(draw(
            &dir.join("tread_below.png"),
            &raster,
            format!("{name}: unloaded tread from below"),
            "x (mm)",
            "z (mm)",
            "height (mm)",
            Some((0.0, 60.0)),
            ColourScale::Viridis,
        )?);
    }
    Ok(out)
}

/// A case's pictures, into `dir`.
pub fn case_pictures(
    model: &TyreModel,
    case: &Case,
    dir: &Path,
) -> Result<Vec<PathBuf>, SynthError> {
    let name = &model.spec().name;
    let scenario = case.scenario.to_string();
    let mut out = Vec::new();
    let positions: Vec<Point> = case
        .outer_truth
        .vertices
        .positions
        .iter()
        .map(|p| case.wheel_from_camera * p)
        .collect();
    let (values, label, range) = match &case.obstacle {
        Some(o) => (
            positions
                .iter()
                .map(|p| o.signed_distance(p).max(0.0))
                .collect::<Vec<f64>>(),
            "clearance (mm)",
            Some(CLEARANCE_RANGE),
        ),
        None => {
            let lowest = positions.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
            (
                positions.iter().map(|p| p.y - lowest).collect(),
                "height (mm)",
                Some((0.0, 60.0)),
            )
        }
    };
    if let Some(raster) = rasterise(
        &positions,
        &values,
        &case.outer_truth.faces,
        Vector::x(),
        Vector::z(),
        Vector::y(),
        VIEW_CELL,
    ) {
        out.push(draw(
            &dir.join("outer_below.png"),
            &raster,
            format!("{name} {scenario}: outside from the obstacle, 0 = contact"),
            "x (mm)",
            "z (mm)",
            label,
            range,
            ColourScale::Viridis,
        )?);
    }
    let m = &case.maps;
    let grid = |values: &[f32]| Raster {
        values: values.to_vec(),
        cols: m.cols,
        rows: m.rows,
        x_range: m.x_range,
        y_range: m.y_range,
    };
    let extent = m
        .displacement
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, &v| a.max((v as f64).abs()))
        .max(1e-3);
    out.push(draw(
        &dir.join("inner_displacement.png"),
        &grid(&m.displacement),
        format!("{name} {scenario}: inner displacement"),
        "u − u(contact centre) (mm)",
        "v (mm)",
        "normal disp. (mm)",
        Some((-extent, extent)),
        ColourScale::Diverging,
    )?);
    out.push(draw(
        &dir.join("inner_strain.png"),
        &grid(&m.strain.iter().map(|s| 100.0 * s).collect::<Vec<f32>>()),
        format!("{name} {scenario}: inner principal strain"),
        "u − u(contact centre) (mm)",
        "v (mm)",
        "strain (%)",
        None,
        ColourScale::Viridis,
    )?);
    Ok(out)
}
