//! The mechanical model of the loaded tyre.
//!
//! # What it is
//!
//! An **energy-minimising discrete shell** for the carcass plus a **column model** for the
//! tread rubber, solved under displacement control (the obstacle is moved `D` mm past first
//! contact, the beads stay on the rim).
//!
//! * **Carcass** ([`shell`]): the neutral (bending) surface lies `c` mm outside the inner
//!   surface (`ThicknessSpec::neutral_depth_mm`). It is represented by its meridian curves at
//!   a row of circumferential stations round the contact (fine near it, coarse farther out,
//!   held undeformed beyond ±108°). Each meridian is *inextensible by construction*: it is
//!   parametrised by arc length with tangent angle `β₀(s) + Σ aₖBₖ(s)` (cubic B-splines),
//!   integrated from one bead; the end functions are left out so both beads keep their angle,
//!   a stiff penalty keeps the far bead on its seat (it moves by a few µm), and a second spline
//!   turns the meridian about the axle (zero at the beads). The energy is meridian bending
//!   `½D(Δκₛ)²`, circumferential bending (change of the normal curvature of the
//!   circumferential lines), twist, circumferential membrane strain and in-plane shear, with
//!   stiffnesses from the local rubber thickness (`E·h³/12`, `CarcassSpec`), plus the rubber
//!   contact energy below. It is minimised by Levenberg–Marquardt on the banded normal
//!   equations with the membrane's geometric stiffness included (the flattened crown is in
//!   circumferential compression, close to buckling, as an uninflated crown is), in load
//!   steps of at most 20 mm.
//! * **Material lines normal to the neutral surface** (Kirchhoff): a material point at height
//!   `h` above the inner surface is placed at `X + (h − c)·N` on the deformed neutral surface.
//!   So the inner surface is the neutral surface offset by `−c`; where the carcass bends by
//!   `Δκ` its inner liner stretches by about `−c·Δκ` (it lengthens where the crown is
//!   flattened, shortens where it curls at the ends of the contact): the arc lengths that the
//!   chart is built from change, which is one error source the method must live with.
//! * **Tread rubber** ([`rubber`]): in the shell solve the rubber is a stiff foundation
//!   (compression modulus `E_c` over the column height, times the land share of each cell) on
//!   which the obstacle presses; its energy is part of the minimisation, so the carcass, not
//!   the rubber, takes the deflection. Afterwards every column whose top would be inside the
//!   obstacle is shortened by exactly that depth (uniform strain over its height), so no
//!   rubber penetrates, and the lost volume reappears as a parabolic bulge of the walls nearest
//!   to it.
//!
//! # Why this and not an analytic ring
//!
//! An inextensible-ring construction fixes the shape of the flattened crown by assumption and
//! has to invent the sidewall bulge and the lateral shape under cleats separately. The shell
//! gets all of them from one energy with the same few stiffnesses: the crown flattens where
//! the plate presses and curls at the ends of the contact, the sidewalls bulge because the
//! meridians keep their length between fixed beads, a bar cleat indents the crown locally and
//! an offset cleat tilts it, and the load falls where the tread actually carries it. Exact
//! meridian inextensibility removes the stiffest membrane direction from the problem, which is
//! what makes a full solve take about a second. The price is a reduced model: meridian stretch
//! is zero, circumferential stretch is penalised rather than forbidden, and the shell is
//! resolved at 1.5° by 5 mm near the contact (the rubber columns carry the lug-scale detail).
//!
//! # Magnitudes (uninflated, rigid obstacles, as in the paper's test)
//!
//! With the built-in stiffnesses (`CarcassSpec`) the agri tyre carries 0.8 kN at 10 mm and
//! 4.1 kN at 40 mm on a plate. Mean lug compression over the contact is 0.6–0.9 mm (peaks of
//! 1–3 mm at the ends of the contact; several mm under cleat edges and the indenter, where
//! independent columns are more local than real rubber). The inner liner stretches by about
//! `c·Δκ` (0.5–1 %) across the flattened crown and by several per cent (about 10 % at 40 mm) at
//! the shoulders at the ends of the contact, where the sidewalls shear and fold; over the
//! camera's view the centreline and the central meridian change length by well under 1 %.
//! From about 30 mm the crown lifts off in the centre, more for the flat belted SUV crown, as
//! uninflated tyres do (the paper reports it at 42 mm). `truth.json` records every figure.

pub mod banded;
pub mod bspline;
pub mod field;
pub mod rubber;
pub mod shell;

use crate::error::SynthError;
use crate::model::TyreModel;
use crate::obstacle::{Obstacle, ObstacleOptions, Plane};
use crate::scenario::Scenario;
use field::DeformationField;
use nalgebra::Unit;
use rubber::Bulges;
use serde::{Deserialize, Serialize};
use shell::{CONTACT_CENTRE, ShellOptions, ShellProblem, ShellSolution, SolverReport};
use treadmap::{Point, Vector};

/// Half-angle round the contact centre searched for the first contact (rad).
const FIRST_CONTACT_HALF_ANGLE: f64 = 0.5;
/// Grid step for the first-contact search (mm).
const FIRST_CONTACT_STEP: f64 = 0.5;
/// Extra angle tabulated beyond where the tyre touches (rad).
const FIELD_MARGIN: f64 = 0.1;
/// Largest column compression accepted, as a share of the rubber above the carcass.
const MAX_COMPRESSION_SHARE: f64 = 0.5;

/// Settings of the mechanical model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MechanicsOptions {
    pub shell: ShellOptions,
    /// Tabulation of the deformed neutral surface: along the tread and across (mm).
    pub field_step_mm: f64,
    pub field_ds_mm: f64,
    /// Chart grid for the lug volume balance and the contact truth (mm).
    pub rubber_grid_mm: f64,
}

impl Default for MechanicsOptions {
    fn default() -> Self {
        MechanicsOptions {
            shell: ShellOptions::default(),
            field_step_mm: 0.7,
            field_ds_mm: 1.0,
            rubber_grid_mm: 0.5,
        }
    }
}

/// A tyre under a load case: the deformed neutral surface, the obstacle where it ended up
/// (wheel frame), and the rubber's bulges.
#[derive(Clone, Debug)]
pub struct LoadedTyre<'a> {
    pub model: &'a TyreModel,
    pub scenario: Scenario,
    pub field: DeformationField,
    pub obstacle: Option<Obstacle>,
    pub bulges: Bulges,
    pub solver: Option<SolverReport>,
    /// Resultant force of the obstacle on the tyre (N, wheel frame).
    pub contact_force: Vector,
    /// The obstacle's position (its top at `y = first_contact + deflection`) at first contact.
    pub first_contact_y: f64,
    /// Chart box `(u_start, u_length, v_min, v_max)` round every pressed column.
    pub pressed_region: Option<(f64, f64, f64, f64)>,
}

/// The obstacle of `scenario` with its top (the part that meets the tyre) at `y = 0`.
pub fn unplaced_obstacle(scenario: &Scenario, options: &ObstacleOptions) -> Option<Obstacle> {
    let up = Vector::y_axis();
    let bar = |length_axis: Unit<Vector>, width_axis: Unit<Vector>, length: f64, z: f64| {
        let h = options.cleat_height_mm;
        Obstacle::Bar {
            centre: Point::new(0.0, -0.5 * h, z),
            axes: [length_axis, width_axis, up],
            half_extents: [0.5 * length, 0.5 * options.cleat_width_mm, 0.5 * h],
            edge_radius: options.cleat_edge_radius_mm,
            base: options
                .cleat_base_plate
                .then(|| Plane::through(Point::new(0.0, -h, 0.0), up)),
        }
    };
    match *scenario {
        Scenario::None => None,
        Scenario::Plate { .. } => Some(Obstacle::Plate {
            plane: Plane::through(Point::origin(), up),
        }),
        Scenario::Point { .. } => Some(Obstacle::Indenter {
            tip: Point::origin(),
            axis: -up,
            radius: options.indenter_radius_mm,
            length: options.indenter_length_mm,
        }),
        Scenario::LongCleat { offset, .. } => Some(bar(
            Vector::x_axis(),
            Vector::z_axis(),
            options.long_cleat_length_mm,
            offset,
        )),
        Scenario::LatCleat { .. } => Some(bar(
            Vector::z_axis(),
            Vector::x_axis(),
            options.lat_cleat_length_mm,
            0.0,
        )),
    }
}

/// How far up (`+y`) the unplaced obstacle can move before it touches the unloaded tyre.
pub fn first_contact(model: &TyreModel, obstacle: &Obstacle) -> f64 {
    use rayon::prelude::*;
    let step_u = FIRST_CONTACT_STEP;
    let centre_u = model.u_of_theta(CONTACT_CENTRE);
    let span = FIRST_CONTACT_HALF_ANGLE * model.centreline_radius();
    let nu = (2.0 * span / step_u).ceil() as usize;
    let vmax = model.pattern().half_width().min(model.half_length());
    let nv = (2.0 * vmax / FIRST_CONTACT_STEP).ceil() as usize;
    // Each surface point would be touched when the obstacle's top surface below it rises to
    // it: the distance down to the obstacle along −y from the point, for the unplaced shape.
    let candidates: Vec<Point> = (0..=nu)
        .into_par_iter()
        .flat_map_iter(|i| {
            let u = centre_u - span + i as f64 * step_u;
            (0..=nv)
                .filter_map(move |j| model.outer_point(u, -vmax + j as f64 * FIRST_CONTACT_STEP))
        })
        .collect();
    let lowest = candidates.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    let reach = 200.0;
    candidates
        .par_iter()
        .filter(|p| p.y < lowest + reach)
        .map(|p| {
            // Distance from the point straight down to the unplaced obstacle.
            let above = Point::new(p.x, 0.0 + reach, p.z);
            match obstacle.ray_hit(&above, &-Vector::y(), 4.0 * reach) {
                Some(t) => p.y - (reach - t),
                None => f64::INFINITY,
            }
        })
        .reduce(|| f64::INFINITY, f64::min)
}

/// Loads the tyre: places the obstacle, solves the shell, tabulates the deformed surface over
/// `theta_range` (and wherever the tyre touches), balances the lug volumes.
pub fn load<'a>(
    model: &'a TyreModel,
    scenario: &Scenario,
    obstacle_options: &ObstacleOptions,
    options: &MechanicsOptions,
    theta_range: (f64, f64),
) -> Result<LoadedTyre<'a>, SynthError> {
    let Some(shape) = unplaced_obstacle(scenario, obstacle_options) else {
        return Ok(LoadedTyre {
            model,
            scenario: *scenario,
            field: DeformationField::undeformed(model),
            obstacle: None,
            bulges: Bulges::none(),
            solver: None,
            contact_force: Vector::zeros(),
            first_contact_y: 0.0,
            pressed_region: None,
        });
    };
    let touch = first_contact(model, &shape);
    if !touch.is_finite() {
        return Err(SynthError::Load {
            scenario: scenario.to_string(),
            problem: "the obstacle never meets the tread (check the cleat offset)".into(),
        });
    }
    let deflection = scenario.deflection();
    let at = |d: f64| shape.translated(Vector::y() * (touch + d));
    let problem = ShellProblem::new(model, CONTACT_CENTRE, &options.shell);
    let solution: ShellSolution = problem.solve(deflection, at);
    let obstacle = at(deflection);
    let field_range = (
        theta_range.0.min(CONTACT_CENTRE - 0.5) - FIELD_MARGIN,
        theta_range.1.max(CONTACT_CENTRE + 0.5) + FIELD_MARGIN,
    );
    let field = DeformationField::new(
        model,
        problem.geometry(),
        &solution,
        CONTACT_CENTRE,
        field_range,
        options.field_step_mm,
        options.field_ds_mm,
    );
    let region = pressed_region(model, &field, &obstacle, field_range);
    let features = feature_count(model);
    let bulges = match region {
        Some(r) => rubber::bulges(
            model,
            &field,
            &obstacle,
            r,
            options.rubber_grid_mm,
            features,
        ),
        None => Bulges::none(),
    };
    let loaded = LoadedTyre {
        model,
        scenario: *scenario,
        field,
        obstacle: Some(obstacle),
        bulges,
        solver: Some(solution.report.clone()),
        contact_force: solution.contact_force,
        first_contact_y: touch,
        pressed_region: region,
    };
    if let Some(r) = region {
        let worst = loaded.worst_compression_share(r);
        if worst > MAX_COMPRESSION_SHARE {
            return Err(SynthError::Load {
                scenario: scenario.to_string(),
                problem: format!(
                    "the rubber would be compressed by {:.0} % of its height: the deflection is \
too large for this tyre and obstacle",
                    100.0 * worst
                ),
            });
        }
    }
    Ok(loaded)
}

/// Number of lug or block ids of the tyre's pattern.
fn feature_count(model: &TyreModel) -> usize {
    match model.spec().tread {
        crate::spec::TreadSpec::Chevron(ref c) => 2 * c.lugs_per_side as usize,
        crate::spec::TreadSpec::Blocks(ref b) => b.rows.len() * b.pitches as usize,
    }
}

/// Chart box `(u_start, u_length, v_min, v_max)` round every column the obstacle presses,
/// found on a coarse grid with the tallest tread, plus a margin.
fn pressed_region(
    model: &TyreModel,
    field: &DeformationField,
    obstacle: &Obstacle,
    theta_range: (f64, f64),
) -> Option<(f64, f64, f64, f64)> {
    use rayon::prelude::*;
    const STEP: f64 = 2.0;
    const MARGIN: f64 = 6.0;
    let r = model.centreline_radius();
    let u0 = theta_range.0 * r;
    let u1 = theta_range.1 * r;
    let half = model.half_length();
    let nu = ((u1 - u0) / STEP).ceil() as usize;
    let nv = (2.0 * half / STEP).ceil() as usize;
    let depth = model.neutral_depth();
    let tall = model.pattern().max_height();
    let hits: Vec<(f64, f64)> = (0..=nu)
        .into_par_iter()
        .flat_map_iter(|i| {
            let theta = (u0 + i as f64 * STEP) / r;
            (0..=nv).filter_map(move |j| {
                let v = -half + j as f64 * STEP;
                let s = model.profile().offset_arc_length(v, depth);
                let frame = field.neutral(model, theta, s);
                let top = model.base_thickness(v) + tall - depth;
                let tip = frame.position + frame.normal * top;
                (obstacle.signed_distance(&tip) < 0.0).then_some((theta, v))
            })
        })
        .collect();
    if hits.is_empty() {
        return None;
    }
    let (mut t_lo, mut t_hi, mut v_lo, mut v_hi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (t, v) in hits {
        t_lo = t_lo.min(t);
        t_hi = t_hi.max(t);
        v_lo = v_lo.min(v);
        v_hi = v_hi.max(v);
    }
    let u_start = model.u_of_theta(t_lo) - MARGIN;
    let u_length = (t_hi - t_lo) * r + 2.0 * MARGIN;
    Some((
        u_start,
        u_length,
        (v_lo - MARGIN).max(-half),
        (v_hi + MARGIN).min(half),
    ))
}

impl LoadedTyre<'_> {
    /// Largest column compression over the pressed region as a share of the column's rubber
    /// above the carcass.
    fn worst_compression_share(&self, region: (f64, f64, f64, f64)) -> f64 {
        let (u0, ul, v0, v1) = region;
        let step = 2.0;
        let depth = self.field.neutral_depth();
        let mut worst: f64 = 0.0;
        let nu = (ul / step).ceil() as usize;
        let nv = ((v1 - v0) / step).ceil() as usize;
        for i in 0..=nu {
            for j in 0..=nv {
                let (u, v) = (u0 + i as f64 * step, v0 + j as f64 * step);
                let sample = self.model.pattern_sample(u, v);
                let col = rubber::column(
                    self.model,
                    &self.field,
                    self.obstacle.as_ref(),
                    u,
                    v,
                    &sample,
                );
                worst = worst.max(col.compression / (col.top - depth));
            }
        }
        worst
    }

    /// Places a material point in the loaded state (wheel frame).
    pub fn place(&self, m: &crate::mesh::MaterialPoint) -> rubber::PlacedPoint {
        rubber::place(
            self.model,
            &self.field,
            self.obstacle.as_ref(),
            &self.bulges,
            m,
        )
    }

    /// The deformed inner surface at chart `(u, v)` with its unit normal.
    pub fn inner_point(&self, u: f64, v: f64) -> crate::model::SurfacePoint {
        let depth = self.field.neutral_depth();
        let theta = self.model.theta_of_u(u);
        let s = self.model.profile().offset_arc_length(v, depth);
        let frame = self.field.neutral(self.model, theta, s);
        crate::model::SurfacePoint {
            position: frame.position - frame.normal * depth,
            normal: frame.normal,
        }
    }
}
