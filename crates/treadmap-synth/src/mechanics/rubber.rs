//! Tread rubber pressed against the obstacle: compressed along the material lines, bulging
//! sideways at the walls so that each lug (or block) keeps its volume.
//!
//! Every material point above the neutral surface belongs to a *column*: the material line
//! through it, normal to the deformed neutral surface, up to the top of the lug the point
//! belongs to (or up to the surface itself where it belongs to none). Where the column's top
//! would lie inside the obstacle, the column is shortened by exactly that depth `δ`, with a
//! uniform strain over its height above the neutral surface, so the top comes to rest on the
//! obstacle and every point below it moves proportionally less. The volume each lug loses is
//! given back by moving its drafted walls outwards along the pattern's wall normal with a
//! parabolic profile over the height (zero at the carcass and at the pressed top), scaled per
//! lug so that lost and bulged volume are equal.

use super::field::DeformationField;
use crate::mesh::MaterialPoint;
use crate::model::TyreModel;
use crate::obstacle::Obstacle;
use crate::pattern::{PatternSample, SurfaceClass};
use rayon::prelude::*;
use treadmap::{Point, Vector};

/// Bulge scale of each lug or block (indexed by feature id) and the volumes behind it.
#[derive(Clone, Debug, Default)]
pub struct Bulges {
    scale: Vec<f64>,
    pub lost_volume_mm3: f64,
    pub bulged_volume_mm3: f64,
}

/// Where a column is pressed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Column {
    /// Height of the column's top above the inner surface.
    pub top: f64,
    /// How much the top is pressed in (mm), 0 when free.
    pub compression: f64,
}

/// `4η(1 − η)`: zero at the carcass and at the top, one at mid-height.
fn bulge_shape(eta: f64) -> f64 {
    let e = eta.clamp(0.0, 1.0);
    4.0 * e * (1.0 - e)
}

/// Unit tangents along `u` and `v` on the deformed surface at `theta` with normal `n`.
pub(crate) fn tangents(theta: f64, n: &Vector) -> (Vector, Vector) {
    let e = Vector::new(-theta.sin(), theta.cos(), 0.0);
    let tu = (e - n * n.dot(&e)).normalize();
    (tu, n.cross(&tu))
}

impl Bulges {
    pub fn none() -> Bulges {
        Bulges::default()
    }

    fn scale_of(&self, feature: Option<u32>) -> f64 {
        feature
            .and_then(|f| self.scale.get(f as usize))
            .copied()
            .unwrap_or(0.0)
    }
}

/// The column through the material point at `(u, v)` with tread `sample`.
pub fn column(
    model: &TyreModel,
    field: &DeformationField,
    obstacle: Option<&Obstacle>,
    u: f64,
    v: f64,
    sample: &PatternSample,
) -> Column {
    let top = model.base_thickness(v) + sample.top_height;
    let Some(obstacle) = obstacle else {
        return Column {
            top,
            compression: 0.0,
        };
    };
    let theta = model.theta_of_u(u);
    let s = model.profile().offset_arc_length(v, field.neutral_depth());
    let frame = field.neutral(model, theta, s);
    let tip = frame.position + frame.normal * (top - field.neutral_depth());
    Column {
        top,
        compression: obstacle.depth_along(&tip, &frame.normal),
    }
}

/// Per-lug bulge scales from a chart grid of spacing `step` over `region` (u from, u length,
/// v from, v to): lost volume over the wall area that bulges.
pub fn bulges(
    model: &TyreModel,
    field: &DeformationField,
    obstacle: &Obstacle,
    region: (f64, f64, f64, f64),
    step: f64,
    feature_count: usize,
) -> Bulges {
    let (u0, u_len, v0, v1) = region;
    let nu = ((u_len / step).ceil() as usize).max(1) + 1;
    let nv = (((v1 - v0) / step).ceil() as usize).max(1) + 1;
    let depth = field.neutral_depth();
    // Per column of the grid: (feature, lost, wall weight) contributions, reduced in order.
    let parts: Vec<(Vec<f64>, Vec<f64>)> = (0..nu)
        .into_par_iter()
        .map(|i| {
            let mut lost = vec![0.0; feature_count];
            let mut wall = vec![0.0; feature_count];
            let u = u0 + i as f64 * step;
            for j in 0..nv {
                let v = v0 + j as f64 * step;
                if v.abs() > model.half_length() {
                    continue;
                }
                let sample = model.pattern_sample(u, v);
                let Some(f) = sample.feature else { continue };
                let col = column(model, field, Some(obstacle), u, v, &sample);
                if col.compression <= 0.0 {
                    continue;
                }
                let t = model.base_thickness(v) + sample.height;
                let height = col.top - depth;
                let area = model.meridian(v).position.x * step / model.centreline_radius() * step;
                lost[f as usize] += col.compression * (t - depth) / height * area;
                if let Some(dir) = sample.bulge_direction {
                    // Thickness slope along the bulge direction (chart finite difference;
                    // pattern x and chart u differ only by a scale near 1 on the tread).
                    let h = 0.25 * step;
                    let ahead = model.thickness(u + dir[0] * h, v + dir[1] * h).unwrap_or(t);
                    let behind = model.thickness(u - dir[0] * h, v - dir[1] * h).unwrap_or(t);
                    let slope = ((behind - ahead) / (2.0 * h)).max(0.0);
                    let eta = (t - depth) / height;
                    wall[f as usize] += col.compression * bulge_shape(eta) * slope * area;
                }
            }
            (lost, wall)
        })
        .collect();
    let mut lost = vec![0.0; feature_count];
    let mut wall = vec![0.0; feature_count];
    for (l, w) in parts {
        for f in 0..feature_count {
            lost[f] += l[f];
            wall[f] += w[f];
        }
    }
    let scale: Vec<f64> = lost
        .iter()
        .zip(&wall)
        .map(|(l, w)| if *w > 1e-12 { l / w } else { 0.0 })
        .collect();
    let bulged: f64 = scale.iter().zip(&wall).map(|(s, w)| s * w).sum();
    Bulges {
        scale,
        lost_volume_mm3: lost.iter().sum(),
        bulged_volume_mm3: bulged,
    }
}

/// A material point of the loaded tyre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlacedPoint {
    pub position: Point,
    /// How much the rubber above the carcass is pressed in at this point (mm).
    pub compression: f64,
    /// Whether this point of the outer surface touches the obstacle.
    pub contact: bool,
}

/// Places material point `m`: Kirchhoff offset from the deformed neutral surface, column
/// compression, wall bulge (cut back where it would enter the obstacle).
pub fn place(
    model: &TyreModel,
    field: &DeformationField,
    obstacle: Option<&Obstacle>,
    bulges: &Bulges,
    m: &MaterialPoint,
) -> PlacedPoint {
    let depth = field.neutral_depth();
    let theta = model.theta_of_u(m.u);
    let s = model.profile().offset_arc_length(m.v, depth);
    let frame = field.neutral(model, theta, s);
    let free = frame.position + frame.normal * (m.h - depth);
    let Some(obstacle) = obstacle else {
        return PlacedPoint {
            position: free,
            compression: 0.0,
            contact: false,
        };
    };
    if m.h <= depth {
        return PlacedPoint {
            position: free,
            compression: 0.0,
            contact: false,
        };
    }
    let sample = model.pattern_sample(m.u, m.v);
    let top = model.base_thickness(m.v) + sample.top_height;
    let height = top - depth;
    let tip = frame.position + frame.normal * height;
    let pressed = obstacle.depth_along(&tip, &frame.normal);
    if pressed <= 0.0 {
        return PlacedPoint {
            position: free,
            compression: 0.0,
            contact: false,
        };
    }
    let eta = ((m.h - depth) / height).min(1.0);
    let compression = pressed * eta;
    let mut position = free - frame.normal * compression;
    let on_surface = (m.h - model.thickness(m.u, m.v).unwrap_or(m.h)).abs() < 1e-9;
    let contact = on_surface
        && (sample.class == SurfaceClass::Top || sample.feature.is_none())
        && (m.h - top).abs() < 1e-9;
    if let (Some(dir), true) = (sample.bulge_direction, on_surface) {
        let (tu, tv) = tangents(theta, &frame.normal);
        let direction = (tu * dir[0] + tv * dir[1]).normalize();
        let bulge = bulges.scale_of(sample.feature) * pressed * bulge_shape(eta);
        if bulge > 0.0 {
            let mut amount = bulge;
            // Never into the obstacle: halve until clear.
            for _ in 0..20 {
                if obstacle.signed_distance(&(position + direction * amount)) >= 0.0 {
                    break;
                }
                amount *= 0.5;
            }
            if obstacle.signed_distance(&(position + direction * amount)) >= 0.0 {
                position += direction * amount;
            }
        }
    }
    PlacedPoint {
        position,
        compression,
        contact,
    }
}
