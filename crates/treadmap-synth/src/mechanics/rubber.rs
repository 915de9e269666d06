//! Tread rubber pressed against the obstacle: compressed along the material lines, bulging
//! sideways at the walls so that each lug (or block) keeps its volume.
//!
//! Every material point above the neutral surface belongs to a *column*: the material line
//! through it, normal to the deformed neutral surface, up to the top of the lug the point
//! belongs to (or up to the surface itself where it belongs to none). Where the column's top
//! would lie inside the obstacle, the column is shortened by exactly that depth `δ`, with a
//! uniform strain over its height above the neutral surface, so the top comes to rest on the
//! obstacle and every point below it moves proportionally less. The volume each column loses
//! is given back by the wall nearest to it: every drafted wall moves outwards along the
//! pattern's wall normal with a parabolic profile over the height (zero at the carcass and at
//! the top), by the volume lost behind it (along its inward normal, up to the lug's medial
//! line; sipes, which close under the load, are passed) per unit of wall length, but never
//! more than half-way across its groove: the facing wall may come as far, and rubber does not
//! pass through rubber. Lost and given-back volume agree up to the grid and what the narrow
//! grooves hold back (the synthetic suites give back 100–103 % of it, 85–87 % under the suv's
//! indenter and offset and lateral cleats); `truth.json` records both.

use super::field::DeformationField;
use crate::mesh::MaterialPoint;
use crate::model::TyreModel;
use crate::obstacle::Obstacle;
use crate::pattern::{PatternSample, SurfaceClass};
use rayon::prelude::*;
use treadmap::{Point, Vector};

/// How far behind a wall (mm, in the pattern plane) the rubber it gives back can lie, and how
/// far out its root can be: every lug top of the built-in treads lies within 17 mm of a wall
/// (the suv's; the agri's 13 mm), and their walls are under 10 mm wide.
const MAX_REACH_MM: f64 = 40.0;

/// The given-back volume is summed on a grid this many rubber-grid steps apart: it is a
/// report, and at the rubber grid's own spacing it was most of the generator's time.
const ACCOUNT_STEPS: f64 = 2.0;

/// The step of the search for a groove's facing wall (mm).
const GAP_STEP_MM: f64 = 0.1;

/// Wall normals closer than this (cosine, about 11°) belong to the same wall.
const SAME_WALL_COSINE: f64 = 0.98;

/// How far (in ray steps) the distance to the nearest wall may fall short of the ray's before
/// the ray counts as past the lug's medial line: a quarter step, half of it past the line.
const MEDIAL_TOLERANCE: f64 = 0.25;

/// The rubber's lost volume over the pressed region, which each wall gives back.
///
/// A wall gives back what its lug lost *behind it*: along the wall's inward normal, up to the
/// lug's medial line (where the nearest wall becomes another one), so every pressed column
/// feeds the wall nearest to it. A lug's lost volume used to be shared among whatever part of
/// its walls was pressed, which put a block's whole loss into a sliver of wall where an
/// indenter or a cleat pressed the block only partly: 7 mm bulges under 0.7 mm of compression,
/// across a 6 mm groove into the next block (suv point:20).
#[derive(Clone, Debug, Default)]
pub struct Bulges {
    /// Lost volume per unit chart area (mm) on a grid over the pressed region, indexed
    /// `i * nv + j` for `u = u0 + i·step`, `v = v0 + j·step`; zero outside it.
    lost_density: Vec<f64>,
    u0: f64,
    v0: f64,
    step: f64,
    nu: usize,
    nv: usize,
    circumference: f64,
    /// Features (lugs, blocks) that lost any volume, by feature id.
    pressed_features: Vec<bool>,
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

/// `∫ bulge_shape(η) dη` from `eta_root` to 1: the bulge's area over a wall from its root up.
fn bulge_shape_above(eta_root: f64) -> f64 {
    let e = eta_root.clamp(0.0, 1.0);
    2.0 / 3.0 - 2.0 * e * e + 4.0 / 3.0 * e * e * e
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

    /// The lost volume per chart area `lost_density` on the grid of `nu` × `nv` cells `step`
    /// apart from `(u0, v0)`, and the lost volume of each feature; nothing given back yet.
    fn on_grid(
        model: &TyreModel,
        (u0, v0, step): (f64, f64, f64),
        (nu, nv): (usize, usize),
        lost_density: Vec<f64>,
        lost_by_feature: &[f64],
    ) -> Bulges {
        Bulges {
            lost_density,
            u0,
            v0,
            step,
            nu,
            nv,
            circumference: model.circumference(),
            pressed_features: lost_by_feature.iter().map(|&l| l > 0.0).collect(),
            lost_volume_mm3: lost_by_feature.iter().sum(),
            bulged_volume_mm3: 0.0,
        }
    }

    /// Lost volume per chart area at `(u, v)`: the nearest grid cell's, zero off the grid.
    fn lost_density_at(&self, u: f64, v: f64) -> f64 {
        if self.lost_density.is_empty() {
            return 0.0;
        }
        let du = (u - self.u0).rem_euclid(self.circumference);
        let i = (du / self.step).round();
        let j = ((v - self.v0) / self.step).round();
        if i < 0.0 || j < 0.0 || i >= self.nu as f64 || j >= self.nv as f64 {
            return 0.0;
        }
        self.lost_density[i as usize * self.nv + j as usize]
    }

    /// How far along `direction` from `(u, v)` a ray leaves the grid (mm, in the pattern
    /// plane), `None` if it never meets it.
    fn ray_leaves(&self, u: f64, v: f64, direction: [f64; 2]) -> Option<f64> {
        let half_turn = 0.5 * self.circumference;
        let du = (u - self.u0 + half_turn).rem_euclid(self.circumference) - half_turn;
        let start = [du, v - self.v0];
        let size = [
            (self.nu as f64 - 1.0) * self.step,
            (self.nv as f64 - 1.0) * self.step,
        ];
        let (mut enter, mut leave) = (0.0f64, f64::INFINITY);
        for axis in 0..2 {
            // The cells' half-step round the grid's end nodes counts as inside.
            let (lo, hi) = (-0.5 * self.step, size[axis] + 0.5 * self.step);
            if direction[axis].abs() < 1e-12 {
                if start[axis] < lo || start[axis] > hi {
                    return None;
                }
                continue;
            }
            let (a, b) = (
                (lo - start[axis]) / direction[axis],
                (hi - start[axis]) / direction[axis],
            );
            enter = enter.max(a.min(b));
            leave = leave.min(a.max(b));
        }
        (enter <= leave).then_some(leave)
    }

    /// Bulge amplitude (mm, where the profile `4η(1 − η)` is 1) of the wall at chart `(u, v)` of
    /// `feature`, pointing out along `outward`: the volume lost behind it per unit of wall
    /// length over the bulge's area on the wall.
    fn wall_amplitude(
        &self,
        model: &TyreModel,
        depth: f64,
        u: f64,
        v: f64,
        outward: [f64; 2],
        feature: u32,
    ) -> f64 {
        if !self
            .pressed_features
            .get(feature as usize)
            .copied()
            .unwrap_or(false)
        {
            return 0.0;
        }
        // A wall whose line misses the grid, from as far out as its root can be, gives nothing
        // back (most walls of a long pressed lug): no walk to its root.
        let inward = [-outward[0], -outward[1]];
        let farthest_root = (u + outward[0] * MAX_REACH_MM, v + outward[1] * MAX_REACH_MM);
        if self
            .ray_leaves(farthest_root.0, farthest_root.1, inward)
            .is_none()
        {
            return 0.0;
        }
        let ds = self.step;
        let same_wall = |sample: &PatternSample| {
            sample.feature == Some(feature)
                && sample
                    .bulge_direction
                    .is_some_and(|d| d[0] * outward[0] + d[1] * outward[1] >= SAME_WALL_COSINE)
        };
        // The ray starts at the wall's root, so that every point of a wall gets the same rubber
        // behind it, the wall's own included.
        let mut root = 0.0;
        while root < MAX_REACH_MM
            && same_wall(
                &model.pattern_sample(u + outward[0] * (root + ds), v + outward[1] * (root + ds)),
            )
        {
            root += ds;
        }
        let (u, v) = (u + outward[0] * root, v + outward[1] * root);
        // Past where the ray leaves the grid there is nothing more to give back.
        let Some(leaves) = self.ray_leaves(u, v, inward) else {
            return 0.0;
        };
        let steps = ((leaves.min(MAX_REACH_MM) / ds).ceil() as usize + 1)
            .min((MAX_REACH_MM / ds).ceil() as usize);
        let mut behind = 0.0;
        // Where the ray left its wall's zone: beyond it the distance to the nearest lug wall
        // grows as fast as the ray goes while this wall is the nearest. Sipes are passed: a
        // slit closes under the load and carries on the rubber's push.
        let mut zone_end: Option<f64> = None;
        for k in 0..steps {
            let s = (k as f64 + 0.5) * ds;
            let (qu, qv) = (u - outward[0] * s, v - outward[1] * s);
            let sample = model.pattern_sample(qu, qv);
            if sample.feature != Some(feature) {
                if k == 0 {
                    continue;
                }
                break;
            }
            match zone_end {
                None if sample.lug_wall_distance > 0.0 => {
                    zone_end = Some(s - sample.lug_wall_distance)
                }
                // Still on a wall: this one, not another of the lug's.
                None if !same_wall(&sample) && sample.bulge_direction.is_some() => break,
                None => {}
                // Past the lug's medial line: another wall is nearer.
                Some(end) if sample.lug_wall_distance < s - end - MEDIAL_TOLERANCE * ds => break,
                Some(_) => {}
            }
            behind += self.lost_density_at(qu, qv) * ds;
        }
        let base = model.base_thickness(v);
        let height = base + model.pattern_sample(u, v).top_height - depth;
        let area = height * bulge_shape_above((base - depth) / height);
        if area > 1e-9 { behind / area } else { 0.0 }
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

/// The lost volume on a chart grid of spacing `step` over `region` (u from, u length, v from,
/// v to), and the volume the walls give back (counted on the same grid, widened by the walls'
/// reach).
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
    // Per grid column along u: the lost volume per chart area of its cells, and per feature.
    let columns: Vec<(Vec<f64>, Vec<f64>)> = (0..nu)
        .into_par_iter()
        .map(|i| {
            let mut density = vec![0.0; nv];
            let mut lost = vec![0.0; feature_count];
            let u = u0 + i as f64 * step;
            for (j, cell) in density.iter_mut().enumerate() {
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
                *cell = col.compression * (t - depth) / (col.top - depth);
                lost[f as usize] += *cell * cell_area(model, v, step);
            }
            (density, lost)
        })
        .collect();
    let mut lost = vec![0.0; feature_count];
    let mut lost_density = Vec::with_capacity(nu * nv);
    for (density, l) in columns {
        lost_density.extend(density);
        for f in 0..feature_count {
            lost[f] += l[f];
        }
    }
    let mut bulges = Bulges::on_grid(model, (u0, v0, step), (nu, nv), lost_density, &lost);
    bulges.bulged_volume_mm3 = given_back(model, depth, &bulges, region, ACCOUNT_STEPS * step);
    bulges
}

/// How far across its groove (mm, along `outward` in the pattern plane) the wall point at
/// `(u, v)`, `t` above the inner surface, has before the facing wall at the same height;
/// infinite where none faces it within `reach` (a shoulder, a wide groove).
fn groove_gap(model: &TyreModel, u: f64, v: f64, outward: [f64; 2], t: f64, reach: f64) -> f64 {
    let steps = (reach / GAP_STEP_MM).ceil() as usize;
    // Down the wall and across the floor first: the facing wall is where the tread rises
    // to this height again.
    let mut below = false;
    for k in 1..=steps {
        let s = k as f64 * GAP_STEP_MM;
        let here = model
            .thickness(u + outward[0] * s, v + outward[1] * s)
            .unwrap_or(0.0);
        if here < t {
            below = true;
        } else if below {
            return s;
        }
    }
    f64::INFINITY
}

/// A wall point's bulge (mm), `free` as the volume balance gives it, cut to half its groove's
/// gap: the facing wall may bulge towards it as much, and rubber does not pass through
/// rubber. Under the suv's indenter a wall had bulged 3.9 mm into a groove 2.3 mm wide at that
/// height.
fn wall_bulge(model: &TyreModel, u: f64, v: f64, outward: [f64; 2], t: f64, free: f64) -> f64 {
    if free <= 0.0 {
        return 0.0;
    }
    // Only a gap under twice the bulge can cut it.
    free.min(0.5 * groove_gap(model, u, v, outward, t, 2.0 * free))
}

/// Area (mm²) of a chart cell `step` on a side at `v`: u is arc length on the centreline,
/// shorter towards the shoulders in proportion to the radius.
fn cell_area(model: &TyreModel, v: f64, step: f64) -> f64 {
    model.meridian(v).position.x * step / model.centreline_radius() * step
}

/// The volume the walls of `bulges` give back, summed over a chart grid of spacing `step`
/// round `region`: each wall cell's bulge times its height step (the thickness slope along
/// the bulge direction times the cell's area).
fn given_back(
    model: &TyreModel,
    depth: f64,
    bulges: &Bulges,
    region: (f64, f64, f64, f64),
    step: f64,
) -> f64 {
    let (u0, u_len, v0, v1) = region;
    let (u0, u_len) = (u0 - MAX_REACH_MM, u_len + 2.0 * MAX_REACH_MM);
    let (v0, v1) = (v0 - MAX_REACH_MM, v1 + MAX_REACH_MM);
    let nu = (u_len / step).ceil() as usize + 1;
    let nv = ((v1 - v0) / step).ceil() as usize + 1;
    (0..nu)
        .into_par_iter()
        .map(|i| {
            let u = u0 + i as f64 * step;
            let mut volume = 0.0;
            for j in 0..nv {
                let v = v0 + j as f64 * step;
                if v.abs() > model.half_length() {
                    continue;
                }
                let sample = model.pattern_sample(u, v);
                let (Some(f), Some(dir)) = (sample.feature, sample.bulge_direction) else {
                    continue;
                };
                let amplitude = bulges.wall_amplitude(model, depth, u, v, dir, f);
                if amplitude <= 0.0 {
                    continue;
                }
                // Thickness slope along the bulge direction (chart finite difference;
                // pattern x and chart u differ only by a scale near 1 on the tread).
                let t = model.base_thickness(v) + sample.height;
                let h = 0.25 * step;
                let ahead = model.thickness(u + dir[0] * h, v + dir[1] * h).unwrap_or(t);
                let behind = model.thickness(u - dir[0] * h, v - dir[1] * h).unwrap_or(t);
                let slope = ((behind - ahead) / (2.0 * h)).max(0.0);
                let height = model.base_thickness(v) + sample.top_height - depth;
                let eta = (t - depth) / height;
                let bulge = wall_bulge(model, u, v, dir, t, amplitude * bulge_shape(eta));
                volume += bulge * slope * cell_area(model, v, step);
            }
            volume
        })
        .collect::<Vec<f64>>()
        .iter()
        // In order, so that the figure does not depend on the number of threads.
        .sum()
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
    let pressed = obstacle.depth_along(&tip, &frame.normal).max(0.0);
    let eta = ((m.h - depth) / height).min(1.0);
    let compression = pressed * eta;
    let mut position = free - frame.normal * compression;
    let on_surface = (m.h - model.thickness(m.u, m.v).unwrap_or(m.h)).abs() < 1e-9;
    let contact = pressed > 0.0
        && on_surface
        && (sample.class == SurfaceClass::Top || sample.feature.is_none())
        && (m.h - top).abs() < 1e-9;
    // A wall bulges with the rubber pressed behind it, whether or not its own top is pressed.
    if let (Some(dir), Some(feature), true) = (sample.bulge_direction, sample.feature, on_surface) {
        let amplitude = bulges.wall_amplitude(model, depth, m.u, m.v, dir, feature);
        let bulge = wall_bulge(model, m.u, m.v, dir, m.h, amplitude * bulge_shape(eta));
        if bulge > 0.0 {
            let (tu, tv) = tangents(theta, &frame.normal);
            let direction = (tu * dir[0] + tv * dir[1]).normalize();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::TyreSpec;

    /// Bulges of a window of tread that lost the same `share` of every column's rubber.
    fn uniformly_pressed(
        model: &TyreModel,
        window: (f64, f64, f64, f64),
        step: f64,
        share: f64,
    ) -> Bulges {
        let (u0, u_len, v0, v1) = window;
        let nu = (u_len / step) as usize + 1;
        let nv = ((v1 - v0) / step) as usize + 1;
        let depth = model.neutral_depth();
        let mut lost_density = vec![0.0; nu * nv];
        let mut lost = Vec::new();
        for i in 0..nu {
            for j in 0..nv {
                let (u, v) = (u0 + i as f64 * step, v0 + j as f64 * step);
                let sample = model.pattern_sample(u, v);
                let Some(f) = sample.feature else { continue };
                let t = model.base_thickness(v) + sample.height;
                let top = model.base_thickness(v) + sample.top_height;
                let density = share * (t - depth) / (top - depth);
                lost_density[i * nv + j] = density;
                if lost.len() <= f as usize {
                    lost.resize(f as usize + 1, 0.0);
                }
                lost[f as usize] += density * cell_area(model, v, step);
            }
        }
        Bulges::on_grid(model, (u0, v0, step), (nu, nv), lost_density, &lost)
    }

    #[test]
    fn the_walls_give_back_what_the_rubber_behind_them_lost() {
        // Chevron lugs; blocks with inclined grooves and sipes. Every column of the window
        // feeds exactly one wall, so lost and given back agree up to the grid (5 % of the
        // rubber pressed out: bulges well within the grooves).
        for spec in [TyreSpec::agri(), TyreSpec::suv()] {
            let model = TyreModel::new(&spec).unwrap();
            let window = (1600.0, 120.0, -60.0, 60.0);
            let bulges = uniformly_pressed(&model, window, 0.5, 0.05);
            let given = given_back(&model, model.neutral_depth(), &bulges, window, 0.5);
            let ratio = given / bulges.lost_volume_mm3;
            assert!((ratio - 1.0).abs() < 0.03, "{}: {ratio}", spec.name);
        }
    }

    /// Whether the lug wall nearest to `(u, v)` faces `outward`, searched by brute force over
    /// the pattern within `reach` mm (sipes are not lug walls).
    fn nearest_wall_faces(
        model: &TyreModel,
        u: f64,
        v: f64,
        outward: [f64; 2],
        reach: f64,
    ) -> bool {
        let grid = 0.25;
        let n = (reach / grid) as i32;
        let mut nearest = (f64::INFINITY, false);
        for i in -n..=n {
            for j in -n..=n {
                let (du, dv) = (i as f64 * grid, j as f64 * grid);
                let d = (du * du + dv * dv).sqrt();
                if d >= nearest.0 || d > reach {
                    continue;
                }
                if let Some(dir) = model.pattern_sample(u + du, v + dv).bulge_direction {
                    nearest = (
                        d,
                        dir[0] * outward[0] + dir[1] * outward[1] > SAME_WALL_COSINE,
                    );
                }
            }
        }
        nearest.1
    }

    #[test]
    fn a_wall_takes_the_rubber_whose_nearest_wall_it_is() {
        // A block of the SUV's central row, cut by inclined lateral grooves and a sipe: a
        // wall facing +v gets the rubber along its inward normal for which it is the nearest
        // lug wall (checked by brute force), whatever was pressed beyond.
        let model = TyreModel::new(&TyreSpec::suv()).unwrap();
        let step = 0.25;
        let bulges = uniformly_pressed(&model, (1600.0, 120.0, -60.0, 60.0), step, 1.0);
        let depth = model.neutral_depth();
        let (u, outward) = (1685.3, [0.0, 1.0]);
        let v = (0..200)
            .map(|j| 15.0 + j as f64 * 0.02)
            .find(|&v| model.pattern_sample(u, v).class == SurfaceClass::Wall)
            .unwrap();
        let sample = model.pattern_sample(u, v);
        let feature = sample.feature.unwrap();
        assert_eq!(sample.bulge_direction, Some(outward));
        let amplitude = bulges.wall_amplitude(&model, depth, u, v, outward, feature);
        let ds = 0.5;
        let mut behind = 0.0;
        let mut w = v + 5.0;
        while w > v - 30.0 {
            let q = model.pattern_sample(u, w);
            if q.feature == Some(feature) && nearest_wall_faces(&model, u, w, outward, 12.0) {
                behind += bulges.lost_density_at(u, w) * ds;
            }
            w -= ds;
        }
        let base = model.base_thickness(v);
        let height = base + sample.top_height - depth;
        let expected = behind / (height * bulge_shape_above((base - depth) / height));
        assert!(expected > 0.5, "{expected}");
        assert!(
            (amplitude / expected - 1.0).abs() < 0.05,
            "{amplitude} against {expected}"
        );
    }

    #[test]
    fn a_wall_bulges_at_most_half_way_across_its_groove() {
        // A wall of the SUV's 6 mm lateral grooves (10° drafts) 2 mm above the groove's floor,
        // where the indenter case bulged it most: the facing wall is where the tread first
        // rises to the same height again.
        let model = TyreModel::new(&TyreSpec::suv()).unwrap();
        let (u, v, outward) = (1774.93, 4.9, [0.9396926207859084, -0.3420201433256687]);
        let outward = [-outward[0], -outward[1]];
        let t = model.thickness(u, v).unwrap();
        let gap = groove_gap(&model, u, v, outward, t, 20.0);
        assert!((1.0..6.0).contains(&gap), "{gap}");
        let at = |s: f64| {
            model
                .thickness(u + outward[0] * s, v + outward[1] * s)
                .unwrap()
        };
        assert!(at(gap) >= t && at(gap - GAP_STEP_MM) < t, "{gap}");
        assert_eq!(wall_bulge(&model, u, v, outward, t, 10.0), 0.5 * gap);
        assert_eq!(wall_bulge(&model, u, v, outward, t, 0.2), 0.2);
        // Nothing faces a shoulder's outer wall.
        assert_eq!(
            groove_gap(&model, u, 105.0, [0.0, 1.0], 12.0, 20.0),
            f64::INFINITY
        );
    }

    #[test]
    fn the_bulge_shape_integrates_to_its_area() {
        for root in [0.0, 0.2, 0.5, 0.9] {
            let n = 10_000;
            let sum: f64 = (0..n)
                .map(|k| {
                    bulge_shape(root + (k as f64 + 0.5) / n as f64 * (1.0 - root)) * (1.0 - root)
                        / n as f64
                })
                .sum();
            assert!((sum - bulge_shape_above(root)).abs() < 1e-6, "{root}");
        }
    }
}
