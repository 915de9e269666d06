//! The deformed neutral surface as a field over the reference: station parameters are
//! interpolated round the tyre by natural cubic splines, each meridian is integrated exactly,
//! and the displacement and the change of the unit normal are tabulated on a fine
//! `(θ, s)` grid and interpolated bicubically (Catmull–Rom, C¹). The reference itself is
//! always evaluated analytically, so an unloaded field reproduces the reference exactly, and
//! the tabulation only carries the (smooth, shell-scale) change.

use super::shell::{NeutralGeometry, ShellSolution};
use crate::model::TyreModel;
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};
use treadmap::{Point, Vector};

/// A point of the neutral surface with its unit normal (out of the cavity), wheel frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeutralFrame {
    pub position: Point,
    pub normal: Vector,
}

/// Natural cubic spline through `(x, y)` (x increasing): second derivatives.
fn natural_spline(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    // Tridiagonal system for the interior second derivatives.
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    for i in 1..n - 1 {
        let h0 = x[i] - x[i - 1];
        let h1 = x[i + 1] - x[i];
        let a = h0 / 6.0;
        let b = (h0 + h1) / 3.0;
        let cc = h1 / 6.0;
        let rhs = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
        let denom = b - a * c[i - 1];
        c[i] = cc / denom;
        d[i] = (rhs - a * d[i - 1]) / denom;
    }
    for i in (1..n - 1).rev() {
        m[i] = d[i] - c[i] * m[i + 1];
    }
    m
}

/// Value and slope of the spline at `t` in interval `i`.
fn spline_at(x: &[f64], y: &[f64], m: &[f64], i: usize, t: f64) -> (f64, f64) {
    let h = x[i + 1] - x[i];
    let a = (x[i + 1] - t) / h;
    let b = (t - x[i]) / h;
    let value = a * y[i]
        + b * y[i + 1]
        + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * h * h / 6.0;
    let slope = (y[i + 1] - y[i]) / h
        + ((1.0 - 3.0 * a * a) * m[i] + (3.0 * b * b - 1.0) * m[i + 1]) * h / 6.0;
    (value, slope)
}

/// Station parameters round the tyre.
struct ParameterSplines {
    stations: Vec<f64>,
    values: Vec<Vec<f64>>,
    second: Vec<Vec<f64>>,
}

impl ParameterSplines {
    fn new(solution: &ShellSolution) -> ParameterSplines {
        let pn = solution.parameters[0].len();
        let mut values = vec![Vec::with_capacity(solution.stations.len()); pn];
        for p in &solution.parameters {
            for q in 0..pn {
                values[q].push(p[q]);
            }
        }
        let second = values
            .iter()
            .map(|y| natural_spline(&solution.stations, y))
            .collect();
        ParameterSplines {
            stations: solution.stations.clone(),
            values,
            second,
        }
    }

    /// Parameters and their θ-derivatives at `theta` (already in the stations' range).
    fn at(&self, theta: f64) -> Option<(Vec<f64>, Vec<f64>)> {
        let s = &self.stations;
        if theta <= s[0] || theta >= s[s.len() - 1] {
            return None;
        }
        let i = s.partition_point(|&x| x <= theta) - 1;
        let mut p = Vec::with_capacity(self.values.len());
        let mut dp = Vec::with_capacity(self.values.len());
        for q in 0..self.values.len() {
            let (v, d) = spline_at(s, &self.values[q], &self.second[q], i, theta);
            p.push(v);
            dp.push(d);
        }
        Some((p, dp))
    }
}

/// The deformed neutral surface.
#[derive(Clone, Debug)]
pub struct DeformationField {
    depth: f64,
    /// Tabulation: θ from `theta0` in steps of `dtheta` (columns), `s` from `-half` in steps
    /// of `ds` (rows).
    theta0: f64,
    dtheta: f64,
    columns: usize,
    half: f64,
    ds: f64,
    rows: usize,
    /// Displacement and normal change, column-major: `[column * rows + row]`.
    displacement: Vec<Vector>,
    normal_change: Vec<Vector>,
    /// Where the loads centre (θ), for putting angles in range.
    centre: f64,
}

impl DeformationField {
    /// No deformation: the reference.
    pub fn undeformed(model: &TyreModel) -> DeformationField {
        DeformationField {
            depth: model.neutral_depth(),
            theta0: 0.0,
            dtheta: 1.0,
            columns: 0,
            half: 1.0,
            ds: 1.0,
            rows: 0,
            displacement: Vec::new(),
            normal_change: Vec::new(),
            centre: 0.0,
        }
    }

    /// Tabulates `solution` over `theta_range` (rad, within the solved stations), at about
    /// `step_mm` along the tread and `ds_mm` across.
    pub fn new(
        model: &TyreModel,
        geometry: &NeutralGeometry,
        solution: &ShellSolution,
        centre: f64,
        theta_range: (f64, f64),
        step_mm: f64,
        ds_mm: f64,
    ) -> DeformationField {
        let splines = ParameterSplines::new(solution);
        let radius = model.outer_radius_bound();
        let dtheta = step_mm / radius;
        let first = solution.stations[0];
        let last = solution.stations[solution.stations.len() - 1];
        // Two spare columns each side for the bicubic stencil.
        let lo = (theta_range.0.max(first) - 2.0 * dtheta).max(first);
        let hi = (theta_range.1.min(last) + 2.0 * dtheta).min(last);
        let columns = (((hi - lo) / dtheta).ceil() as usize + 1).max(4);
        let half = geometry.half_length();
        let rows = ((2.0 * half / ds_mm).ceil() as usize + 1).max(4);
        let ds = 2.0 * half / (rows - 1) as f64;
        let s_values: Vec<f64> = (0..rows).map(|r| -half + r as f64 * ds).collect();
        let depth = geometry.depth();
        let cells: Vec<(Vec<Vector>, Vec<Vector>)> = (0..columns)
            .into_par_iter()
            .map(|c| {
                let theta = lo + c as f64 * dtheta;
                match splines.at(theta) {
                    None => (vec![Vector::zeros(); rows], vec![Vector::zeros(); rows]),
                    Some((p, dp)) => {
                        let frames = geometry.column(model, theta, &p, &dp, &s_values);
                        let mut dx = Vec::with_capacity(rows);
                        let mut dn = Vec::with_capacity(rows);
                        for (frame, &s) in frames.iter().zip(&s_values) {
                            let reference = reference_neutral(model, depth, theta, s);
                            dx.push(frame.position - reference.position);
                            dn.push(frame.normal - reference.normal);
                        }
                        (dx, dn)
                    }
                }
            })
            .collect();
        let mut displacement = Vec::with_capacity(columns * rows);
        let mut normal_change = Vec::with_capacity(columns * rows);
        for (dx, dn) in cells {
            displacement.extend(dx);
            normal_change.extend(dn);
        }
        DeformationField {
            depth,
            theta0: lo,
            dtheta,
            columns,
            half,
            ds,
            rows,
            displacement,
            normal_change,
            centre,
        }
    }

    pub fn neutral_depth(&self) -> f64 {
        self.depth
    }

    /// Whether any deformation is tabulated.
    pub fn is_undeformed(&self) -> bool {
        self.columns == 0
    }

    /// Interpolated displacement and normal change at `(theta, s)`; zero outside the table.
    fn change(&self, theta: f64, s: f64) -> (Vector, Vector) {
        if self.columns == 0 {
            return (Vector::zeros(), Vector::zeros());
        }
        let t = (theta - self.centre + PI).rem_euclid(TAU) - PI + self.centre;
        let x = (t - self.theta0) / self.dtheta;
        let y = (s + self.half) / self.ds;
        if x < 1.0 || x > (self.columns - 2) as f64 || y < 0.0 || y > (self.rows - 1) as f64 {
            return (Vector::zeros(), Vector::zeros());
        }
        let i = (x.floor() as usize).min(self.columns - 3);
        let fx = x - i as f64;
        let j = (y.floor() as usize).min(self.rows - 2);
        let fy = y - j as f64;
        let wx = catmull_rom(fx);
        let wy = catmull_rom(fy);
        let mut dx = Vector::zeros();
        let mut dn = Vector::zeros();
        for (a, &w_a) in wx.iter().enumerate() {
            let col = i + a - 1;
            for (b, &w_b) in wy.iter().enumerate() {
                // Rows clamp at the beads (both ends are held there).
                let row = (j as isize + b as isize - 1).clamp(0, self.rows as isize - 1) as usize;
                let w = w_a * w_b;
                dx += self.displacement[col * self.rows + row] * w;
                dn += self.normal_change[col * self.rows + row] * w;
            }
        }
        (dx, dn)
    }

    /// The deformed neutral surface at wheel angle `theta` and neutral arc length `s`.
    pub fn neutral(&self, model: &TyreModel, theta: f64, s: f64) -> NeutralFrame {
        let reference = reference_neutral(model, self.depth, theta, s);
        let (dx, dn) = self.change(theta, s);
        NeutralFrame {
            position: reference.position + dx,
            normal: (reference.normal + dn).normalize(),
        }
    }
}

/// Catmull–Rom weights for the four neighbours at fraction `t`.
fn catmull_rom(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// The unloaded neutral surface: the inner surface offset by `depth` along its normal.
pub fn reference_neutral(model: &TyreModel, depth: f64, theta: f64, s: f64) -> NeutralFrame {
    let v = model.profile().v_from_offset_arc_length(s, depth);
    let p = model.inner_point_at_angle(theta, v);
    NeutralFrame {
        position: p.position + p.normal * depth,
        normal: p.normal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanics::shell::{CONTACT_CENTRE, ShellOptions, ShellProblem};
    use crate::obstacle::{Obstacle, Plane};
    use crate::spec::TyreSpec;

    #[test]
    fn a_zero_solution_tabulates_the_reference_exactly() {
        let model = TyreModel::new(&TyreSpec::agri()).unwrap();
        let options = ShellOptions {
            fine_step_deg: 5.0,
            window_half_angle_deg: 40.0,
            ..ShellOptions::default()
        };
        let problem = ShellProblem::new(&model, CONTACT_CENTRE, &options);
        let far = Obstacle::Plate {
            plane: Plane::through(Point::new(0.0, -1000.0, 0.0), Vector::y_axis()),
        };
        let solution = problem.solve(1.0, |_| far.clone());
        let field = DeformationField::new(
            &model,
            problem.geometry(),
            &solution,
            CONTACT_CENTRE,
            (CONTACT_CENTRE - 0.3, CONTACT_CENTRE + 0.3),
            2.0,
            2.0,
        );
        let depth = model.neutral_depth();
        for k in 0..50 {
            let theta = CONTACT_CENTRE - 0.25 + 0.01 * k as f64;
            let s = -200.0 + 8.0 * k as f64;
            let a = field.neutral(&model, theta, s);
            let b = reference_neutral(&model, depth, theta, s);
            assert!((a.position - b.position).norm() < 1e-9);
            assert!((a.normal - b.normal).norm() < 1e-9);
        }
    }

    #[test]
    fn natural_spline_interpolates_and_is_smooth() {
        let x = [0.0, 0.7, 1.5, 3.0, 3.2, 5.0];
        let y: Vec<f64> = x.iter().map(|t: &f64| t.sin()).collect();
        let m = natural_spline(&x, &y);
        for i in 0..x.len() - 1 {
            let (v, _) = spline_at(&x, &y, &m, i, x[i]);
            assert!((v - y[i]).abs() < 1e-12);
            // Slopes agree across knots.
            if i + 1 < x.len() - 1 {
                let (_, left) = spline_at(&x, &y, &m, i, x[i + 1]);
                let (_, right) = spline_at(&x, &y, &m, i + 1, x[i + 1]);
                assert!((left - right).abs() < 1e-9);
            }
        }
    }
}
