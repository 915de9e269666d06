//! The carcass as a discrete shell: meridian curves at a row of circumferential stations,
//! each an inextensible curve from bead to bead whose tangent angle is the reference angle
//! plus a cubic B-spline, turned about the axle by a second spline. The deformed state
//! minimises bending + membrane + shear + twist energy + the energy of the tread rubber pressed
//! against the obstacle, by Levenberg–Marquardt on the banded normal equations.
//!
//! Notation (per station `i` at wheel angle `θᵢ`, neutral meridian arc length `s`):
//! `β(s) = β₀(s) + Σ aₖBₖ(s)` (tangent `(−sin β, cos β)` in the `(r, z)` half-plane),
//! `(R, Z)(s) = P₀(−S) + ∫ (−sin β, cos β) ds`, `Θ(s) = θᵢ + Σ ψₘCₘ(s)`,
//! `X = (R cos Θ, R sin Θ, Z)`. The end basis functions are left out, so both beads keep their
//! angle and do not turn; a stiff penalty keeps the far bead on its seat (closure).

use super::banded::BandedMatrix;
use super::bspline::{BasisValues, CubicBasis};
use crate::model::TyreModel;
use crate::obstacle::Obstacle;
use nalgebra::Vector2;
use rayon::prelude::*;
use std::f64::consts::FRAC_PI_2;
use treadmap::{Point, Vector};

/// Gauss–Legendre nodes and weights on [−1, 1].
const GAUSS_NODES: [f64; 4] = [
    -0.861_136_311_594_052_6,
    -0.339_981_043_584_856_3,
    0.339_981_043_584_856_3,
    0.861_136_311_594_052_6,
];
const GAUSS_WEIGHTS: [f64; 4] = [
    0.347_854_845_137_453_9,
    0.652_145_154_862_546_1,
    0.652_145_154_862_546_1,
    0.347_854_845_137_453_9,
];

/// Penalty stiffness keeping the far bead on its seat (N/mm): large against every other
/// stiffness, so the bead moves by well under a micrometre.
const BEAD_CLAMP_STIFFNESS: f64 = 1e4;
/// Width over which the tread's bending stiffening fades out at the pattern's edge (mm).
const TREAD_STIFFENING_RAMP: f64 = 25.0;
/// Twist stiffness as a fraction of the meridian bending stiffness.
const TWIST_FRACTION: f64 = 0.5;
/// Sub-samples per side when averaging the tread over a contact cell.
const CONTACT_SUBSAMPLES: usize = 5;
/// Cell points within this of the highest count as that height's land (mm).
const LAND_TOLERANCE: f64 = 0.5;
/// Levenberg–Marquardt damping: start, bounds, and the factors to change it by.
const DAMPING_START: f64 = 1e-4;
const DAMPING_MIN: f64 = 1e-10;
const DAMPING_MAX: f64 = 1e10;
const DAMPING_DOWN: f64 = 3.0;
const DAMPING_UP: f64 = 5.0;
/// A step is not worth taking when the model predicts less than this share of the energy.
const RELATIVE_DECREASE_FLOOR: f64 = 1e-11;

/// Discretisation and iteration settings of the shell.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShellOptions {
    /// Station spacing near the contact (deg).
    pub fine_step_deg: f64,
    /// Half-angle of the finely spaced stations round the contact centre (deg).
    pub fine_half_angle_deg: f64,
    /// Station spacing farther away (deg).
    pub coarse_step_deg: f64,
    /// Half-angle of the deforming part of the ring; beyond it the carcass is held (deg).
    pub window_half_angle_deg: f64,
    /// Knot spacing of the tangent-angle spline across the crown and the rest (mm).
    pub crown_knot_spacing_mm: f64,
    pub side_knot_spacing_mm: f64,
    /// Number of intervals of the turning (ψ) spline from bead to bead.
    pub turning_intervals: usize,
    /// Sample spacing across the crown and the rest (mm).
    pub crown_sample_spacing_mm: f64,
    pub side_sample_spacing_mm: f64,
    /// Every how many samples the circumferential terms are evaluated.
    pub circumferential_stride: usize,
    /// Largest deflection increment of one load step (mm).
    pub load_step_mm: f64,
    pub max_iterations_per_step: usize,
    /// Converged when no parameter changes by more than this (rad).
    pub tolerance_rad: f64,
}

impl Default for ShellOptions {
    fn default() -> Self {
        ShellOptions {
            fine_step_deg: 1.5,
            fine_half_angle_deg: 36.0,
            coarse_step_deg: 6.0,
            window_half_angle_deg: 108.0,
            crown_knot_spacing_mm: 20.0,
            side_knot_spacing_mm: 35.0,
            turning_intervals: 3,
            crown_sample_spacing_mm: 5.0,
            side_sample_spacing_mm: 12.0,
            circumferential_stride: 3,
            load_step_mm: 20.0,
            max_iterations_per_step: 40,
            tolerance_rad: 1e-6,
        }
    }
}

/// A sample across the meridian.
#[derive(Clone, Debug)]
struct Sample {
    v: f64,
    /// Quadrature width of the sample along `s`.
    width: f64,
    /// Reference neutral position in the half-plane.
    r0: f64,
    z0: f64,
    /// Reference tangent angle.
    beta0: f64,
    meridian_bending: f64,
    circumferential_bending: f64,
    twist: f64,
    membrane: f64,
    shear: f64,
    angle: BasisValues,
    turning: BasisValues,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    weight: f64,
    beta0: f64,
    angle: BasisValues,
}

/// The reference neutral surface, discretised across the meridian.
#[derive(Clone, Debug)]
pub struct NeutralGeometry {
    depth: f64,
    half: f64,
    angle_basis: CubicBasis,
    turning_basis: CubicBasis,
    /// Free tangent-angle and turning coefficients per station.
    angle_count: usize,
    turning_count: usize,
    samples: Vec<Sample>,
    /// Quadrature nodes between sample `j−1` and `j`.
    bins: Vec<Vec<Node>>,
    /// Samples used by the circumferential terms, with their widths.
    circumferential: Vec<(usize, f64)>,
    /// Breakpoints of the integrand (profile arcs, spline knots), for arbitrary queries.
    breakpoints: Vec<f64>,
}

fn breakpoints_with_spacing(half: f64, crown: f64, fine: f64, coarse: f64) -> Vec<f64> {
    // Symmetric: from 0 outwards, fine up to `crown`, coarse beyond.
    let mut right = vec![0.0];
    let mut s = 0.0;
    while s < half - 1e-9 {
        let step = if s < crown - 1e-9 { fine } else { coarse };
        let mut next = s + step;
        if s < crown && next > crown {
            next = crown;
        }
        if next > half - 0.3 * step {
            next = half;
        }
        right.push(next);
        s = next;
    }
    let mut all: Vec<f64> = right.iter().skip(1).rev().map(|x| -x).collect();
    all.extend(right);
    all
}

impl NeutralGeometry {
    pub fn new(model: &TyreModel, options: &ShellOptions) -> NeutralGeometry {
        let profile = model.profile();
        let depth = model.neutral_depth();
        let half = profile.offset_arc_length(profile.half_length(), depth);
        let crown_v = model.pattern().half_width().min(profile.half_length());
        let crown_s = profile.offset_arc_length(crown_v, depth) + options.crown_knot_spacing_mm;
        let angle_basis = CubicBasis::new(&breakpoints_with_spacing(
            half,
            crown_s,
            options.crown_knot_spacing_mm,
            options.side_knot_spacing_mm,
        ));
        let turning_breaks: Vec<f64> = (0..=options.turning_intervals.max(1))
            .map(|i| -half + 2.0 * half * i as f64 / options.turning_intervals.max(1) as f64)
            .collect();
        let turning_basis = CubicBasis::new(&turning_breaks);
        let sample_s = breakpoints_with_spacing(
            half,
            crown_s,
            options.crown_sample_spacing_mm,
            options.side_sample_spacing_mm,
        );
        let carcass = &model.spec().carcass;
        let th = &model.spec().thickness;
        let tread_half_width = model.pattern().half_width();
        let mut breakpoints: Vec<f64> = profile
            .breakpoints()
            .iter()
            .map(|&v| profile.offset_arc_length(v, depth))
            .chain(angle_basis.breakpoints().iter().copied())
            .collect();
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup_by(|a, b| (*a - *b).abs() < 1e-9);

        let n = sample_s.len();
        let samples: Vec<Sample> = (0..n)
            .map(|j| {
                let s = sample_s[j];
                let v = profile.v_from_offset_arc_length(s, depth);
                let m = profile.at(v);
                let p = m.position + m.normal * depth;
                let width = 0.5 * (sample_s[(j + 1).min(n - 1)] - sample_s[j.saturating_sub(1)]);
                let h = model.base_thickness(v);
                let bead_weight = ((v.abs() - th.bead_ramp_start_mm)
                    / (profile.half_length() - th.bead_ramp_start_mm))
                    .clamp(0.0, 1.0);
                let bending = carcass.bending_modulus_mpa * h * h * h / 12.0
                    * (1.0 + (carcass.bead_stiffening - 1.0) * bead_weight);
                // The belt (hoop membrane, shear) spans the crown; the tread rubber, which
                // stiffens the crown in bending, runs as far as the pattern does.
                let belt_weight = 1.0
                    - ((v.abs() - th.crown_to_sidewall_mm[0])
                        / (th.crown_to_sidewall_mm[1] - th.crown_to_sidewall_mm[0]).max(1e-9))
                    .clamp(0.0, 1.0);
                let tread_weight = 1.0
                    - ((v.abs() - (tread_half_width - TREAD_STIFFENING_RAMP))
                        / TREAD_STIFFENING_RAMP)
                        .clamp(0.0, 1.0);
                let circ_factor = 1.0 + (carcass.crown_circumferential_factor - 1.0) * tread_weight;
                let blend = |crown: f64, side: f64| side + (crown - side) * belt_weight;
                let meridian_factor = 1.0 + (carcass.crown_meridian_factor - 1.0) * tread_weight;
                Sample {
                    v,
                    width,
                    r0: p.x,
                    z0: p.y,
                    beta0: profile.turning_angle(v),
                    meridian_bending: bending * meridian_factor,
                    circumferential_bending: bending * circ_factor,
                    twist: TWIST_FRACTION * bending * (meridian_factor * circ_factor).sqrt(),
                    membrane: blend(
                        carcass.crown_membrane_n_per_mm,
                        carcass.sidewall_membrane_n_per_mm,
                    ),
                    shear: blend(
                        carcass.crown_shear_n_per_mm,
                        carcass.sidewall_shear_n_per_mm,
                    ),
                    angle: angle_basis.eval(s),
                    turning: turning_basis.eval(s),
                }
            })
            .collect();
        let mut bins = vec![Vec::new()];
        for j in 1..n {
            let (a, b) = (sample_s[j - 1], sample_s[j]);
            let mut cuts = vec![a];
            cuts.extend(
                breakpoints
                    .iter()
                    .copied()
                    .filter(|&x| x > a + 1e-9 && x < b - 1e-9),
            );
            cuts.push(b);
            let mut nodes = Vec::new();
            for w in cuts.windows(2) {
                let (lo, hi) = (w[0], w[1]);
                let mid = 0.5 * (lo + hi);
                let half_len = 0.5 * (hi - lo);
                for (x, wt) in GAUSS_NODES.iter().zip(GAUSS_WEIGHTS) {
                    let s = mid + half_len * x;
                    let v = profile.v_from_offset_arc_length(s, depth);
                    nodes.push(Node {
                        weight: wt * half_len,
                        beta0: profile.turning_angle(v),
                        angle: angle_basis.eval(s),
                    });
                }
            }
            bins.push(nodes);
        }
        let stride = options.circumferential_stride.max(1);
        let mut picked: Vec<usize> = (0..n).step_by(stride).collect();
        if picked.last() != Some(&(n - 1)) {
            picked.push(n - 1);
        }
        let circumferential = (0..picked.len())
            .map(|k| {
                let prev = sample_s[picked[k.saturating_sub(1)]];
                let next = sample_s[picked[(k + 1).min(picked.len() - 1)]];
                (picked[k], 0.5 * (next - prev))
            })
            .collect();
        NeutralGeometry {
            depth,
            half,
            angle_count: angle_basis.len() - 2,
            turning_count: turning_basis.len() - 2,
            angle_basis,
            turning_basis,
            samples,
            bins,
            circumferential,
            breakpoints,
        }
    }

    /// Parameters per station.
    pub fn parameters(&self) -> usize {
        self.angle_count + self.turning_count
    }

    pub fn depth(&self) -> f64 {
        self.depth
    }

    /// Neutral arc length `s` of chart coordinate `v`.
    pub fn s_of_v(&self, model: &TyreModel, v: f64) -> f64 {
        model.profile().offset_arc_length(v, self.depth)
    }

    /// Half the neutral meridian's length (bead to centreline).
    pub fn half_length(&self) -> f64 {
        self.half
    }

    /// The deformed neutral surface at wheel angle `theta` for station parameters `p` (and
    /// their θ-derivatives `dp`), at the sorted neutral arc lengths `s_values`: each meridian
    /// is integrated from the `−z` bead with Gauss–Legendre on pieces split at every kink of
    /// the integrand.
    pub fn column(
        &self,
        model: &TyreModel,
        theta: f64,
        p: &[f64],
        dp: &[f64],
        s_values: &[f64],
    ) -> Vec<super::field::NeutralFrame> {
        let k = self.angle_count;
        let (a, psi) = p.split_at(k);
        let (da, dpsi) = dp.split_at(k);
        let profile = model.profile();
        let mut out = Vec::with_capacity(s_values.len());
        let mut at = -self.half;
        let mut delta = Vector2::zeros();
        let mut delta_theta = Vector2::zeros();
        let mut next_break = self.breakpoints.partition_point(|&b| b <= at);
        for &target in s_values {
            let target = target.clamp(-self.half, self.half);
            while at < target {
                while self.breakpoints.get(next_break).is_some_and(|&b| b <= at) {
                    next_break += 1;
                }
                let stop = self
                    .breakpoints
                    .get(next_break)
                    .copied()
                    .filter(|&b| b < target)
                    .unwrap_or(target);
                let mid = 0.5 * (at + stop);
                let half_len = 0.5 * (stop - at);
                for (x, w) in GAUSS_NODES.iter().zip(GAUSS_WEIGHTS) {
                    let s = mid + half_len * x;
                    let beta0 =
                        profile.turning_angle(profile.v_from_offset_arc_length(s, self.depth));
                    let basis = self.angle_basis.eval(s);
                    let beta = beta0 + self.angle_change(&basis, a);
                    let rate = self.angle_change(&basis, da);
                    let (sb, cb) = beta.sin_cos();
                    let (s0, c0) = beta0.sin_cos();
                    let weight = w * half_len;
                    delta += Vector2::new(-sb + s0, cb - c0) * weight;
                    delta_theta += Vector2::new(-cb, -sb) * (rate * weight);
                }
                at = stop;
            }
            let v = profile.v_from_offset_arc_length(target, self.depth);
            let m = profile.at(v);
            let r0 = m.position.x + self.depth * m.normal.x;
            let z0 = m.position.y + self.depth * m.normal.y;
            let basis = self.angle_basis.eval(target);
            let beta = profile.turning_angle(v) + self.angle_change(&basis, a);
            let turning = self.turning_basis.eval(target);
            let (turn, turn_slope) = self.turning(&turning, psi);
            let (turn_rate, _) = self.turning(&turning, dpsi);
            let r = r0 + delta.x;
            let z = z0 + delta.y;
            let big = theta + turn;
            let (st, ct) = big.sin_cos();
            let (sb, cb) = beta.sin_cos();
            let d_ds = Vector::new(
                -sb * ct - r * turn_slope * st,
                -sb * st + r * turn_slope * ct,
                cb,
            );
            let angular = 1.0 + turn_rate;
            let d_dtheta = Vector::new(
                delta_theta.x * ct - r * angular * st,
                delta_theta.x * st + r * angular * ct,
                delta_theta.y,
            );
            out.push(super::field::NeutralFrame {
                position: Point::new(r * ct, r * st, z),
                normal: d_dtheta.cross(&d_ds).normalize(),
            });
        }
        out
    }

    /// Tangent-angle change at `s` for coefficients `a` (the free ones).
    fn angle_change(&self, basis: &BasisValues, a: &[f64]) -> f64 {
        let mut sum = 0.0;
        for r in 0..4 {
            let f = basis.first + r;
            if f >= 1 && f <= self.angle_count {
                sum += basis.values[r] * a[f - 1];
            }
        }
        sum
    }

    fn angle_change_slope(&self, basis: &BasisValues, a: &[f64]) -> f64 {
        let mut sum = 0.0;
        for r in 0..4 {
            let f = basis.first + r;
            if f >= 1 && f <= self.angle_count {
                sum += basis.derivatives[r] * a[f - 1];
            }
        }
        sum
    }

    /// Turning angle `Θ − θ` and its `s`-derivative.
    fn turning(&self, basis: &BasisValues, psi: &[f64]) -> (f64, f64) {
        let mut value = 0.0;
        let mut slope = 0.0;
        for r in 0..4 {
            let f = basis.first + r;
            if f >= 1 && f <= self.turning_count {
                value += basis.values[r] * psi[f - 1];
                slope += basis.derivatives[r] * psi[f - 1];
            }
        }
        (value, slope)
    }
}

/// Positions of one station's meridian at the samples, and their derivatives.
#[derive(Clone, Debug)]
struct StationState {
    x: Vec<Vector>,
    /// Meridian tangent `∂X/∂s` (unit length: the meridian is inextensible).
    tangent: Vec<Vector>,
    /// `∂X/∂p`, `samples × 3 × P`, row-major by sample then coordinate.
    dx: Vec<f64>,
    /// `∂t/∂p` of the meridian tangent (same layout as `dx`).
    dt: Vec<f64>,
    /// Tangent-angle change at the samples.
    angle_change: Vec<f64>,
    /// Far bead's displacement (closure) and its derivative `2 × K`.
    closure: Vector2<f64>,
    closure_d: Vec<f64>,
}

fn station_state(
    geometry: &NeutralGeometry,
    theta: f64,
    p: &[f64],
    with_derivatives: bool,
) -> StationState {
    let k = geometry.angle_count;
    let m = geometry.turning_count;
    let pn = k + m;
    let (a, psi) = p.split_at(k);
    let n = geometry.samples.len();
    let mut x = Vec::with_capacity(n);
    let mut tangent = Vec::with_capacity(n);
    let mut dx = if with_derivatives {
        vec![0.0; n * 3 * pn]
    } else {
        Vec::new()
    };
    let mut angle_change = Vec::with_capacity(n);
    let mut dt_rows = if with_derivatives {
        vec![0.0; n * 3 * pn]
    } else {
        Vec::new()
    };
    // Running integrals of the displacement and of ∂/∂aₖ.
    let mut delta = Vector2::zeros();
    let mut d_delta = vec![Vector2::zeros(); k];
    let mut dt = vec![Vector::zeros(); pn];
    for (j, sample) in geometry.samples.iter().enumerate() {
        for node in &geometry.bins[j] {
            let beta = node.beta0 + geometry.angle_change(&node.angle, a);
            let (sb, cb) = beta.sin_cos();
            let (s0, c0) = node.beta0.sin_cos();
            delta += Vector2::new(-sb + s0, cb - c0) * node.weight;
            if with_derivatives {
                for r in 0..4 {
                    let f = node.angle.first + r;
                    if f >= 1 && f <= k {
                        d_delta[f - 1] +=
                            Vector2::new(-cb, -sb) * (node.weight * node.angle.values[r]);
                    }
                }
            }
        }
        let r_now = sample.r0 + delta.x;
        let z_now = sample.z0 + delta.y;
        let (turn, turn_slope) = geometry.turning(&sample.turning, psi);
        let big_theta = theta + turn;
        let (st, ct) = big_theta.sin_cos();
        x.push(Vector::new(r_now * ct, r_now * st, z_now));
        let dbeta = geometry.angle_change(&sample.angle, a);
        angle_change.push(dbeta);
        let beta = sample.beta0 + dbeta;
        let (sb, cb) = beta.sin_cos();
        let (dr, dz) = (-sb, cb);
        let e_r = Vector::new(ct, st, 0.0);
        let e_t = Vector::new(-st, ct, 0.0);
        let t = e_r * dr + e_t * (r_now * turn_slope) + Vector::z() * dz;
        tangent.push(t);
        if with_derivatives {
            let row = &mut dx[j * 3 * pn..(j + 1) * 3 * pn];
            for (q, d) in d_delta.iter().enumerate() {
                row[q] = d.x * ct;
                row[pn + q] = d.x * st;
                row[2 * pn + q] = d.y;
            }
            for r in 0..4 {
                let f = sample.turning.first + r;
                if f >= 1 && f <= m {
                    let c = sample.turning.values[r] * r_now;
                    row[k + f - 1] = -c * st;
                    row[pn + k + f - 1] = c * ct;
                }
            }
            dt.fill(Vector::zeros());
            for (q, d) in d_delta.iter().enumerate() {
                // dR/daₖ enters through R·Θ'.
                dt[q] += e_t * (d.x * turn_slope);
            }
            for r in 0..4 {
                let f = sample.angle.first + r;
                if f >= 1 && f <= k {
                    let b = sample.angle.values[r];
                    dt[f - 1] += (e_r * (-cb) + Vector::z() * (-sb)) * b;
                }
            }
            for r in 0..4 {
                let f = sample.turning.first + r;
                if f >= 1 && f <= m {
                    let c = sample.turning.values[r];
                    let c_slope = sample.turning.derivatives[r];
                    let q = k + f - 1;
                    dt[q] += e_t * (dr * c + r_now * c_slope) - e_r * (r_now * turn_slope * c);
                }
            }
            let trow = &mut dt_rows[j * 3 * pn..(j + 1) * 3 * pn];
            for (q, d) in dt.iter().enumerate() {
                trow[q] = d.x;
                trow[pn + q] = d.y;
                trow[2 * pn + q] = d.z;
            }
        }
    }
    let closure_d = if with_derivatives {
        let mut c = vec![0.0; 2 * k];
        for (q, d) in d_delta.iter().enumerate() {
            c[q] = d.x;
            c[k + q] = d.y;
        }
        c
    } else {
        Vec::new()
    };
    StationState {
        x,
        tangent,
        dx,
        dt: dt_rows,
        angle_change,
        closure: delta,
        closure_d,
    }
}

/// Station angles: fine round `centre`, coarse farther out, and one held station at each end
/// (index 0 and last) beyond which the carcass is not deformed.
pub fn station_angles(centre: f64, options: &ShellOptions) -> Vec<f64> {
    let fine = options.fine_step_deg.to_radians();
    let coarse = options.coarse_step_deg.to_radians();
    let fine_half = options.fine_half_angle_deg.to_radians();
    let window = options
        .window_half_angle_deg
        .to_radians()
        .max(fine_half + coarse);
    let mut right = vec![0.0];
    let mut a = 0.0;
    while a < window - 1e-12 {
        a += if a < fine_half - 1e-12 { fine } else { coarse };
        right.push(a);
    }
    // The held station.
    right.push(a + coarse);
    let mut all: Vec<f64> = right.iter().skip(1).rev().map(|x| centre - x).collect();
    all.extend(right.iter().map(|x| centre + x));
    all
}

/// The tread over one shell cell, for the contact energy.
#[derive(Clone, Copy, Debug, Default)]
struct Cell {
    /// Height of the highest rubber in the cell above the neutral surface.
    height: f64,
    /// Contact stiffness times land area: `E_c / h · φ · A` (N/mm).
    stiffness: f64,
}

/// Reference values of a circumferential sample at a station.
#[derive(Clone, Copy, Debug, Default)]
struct CircumferentialReference {
    /// Chord to the next station and to the previous one.
    chord_next: f64,
    chord_prev: f64,
    /// Reference normal curvature along the circumference.
    curvature: f64,
    /// Reference chord to the next circumferential sample along the meridian, and the
    /// reference shear (cosine of the angle between the chords).
    meridian_chord: f64,
    shear: f64,
}

/// A shell with its stations, reference state and tread cells, ready to be loaded.
pub struct ShellProblem {
    geometry: NeutralGeometry,
    stations: Vec<f64>,
    reference: Vec<StationState>,
    circumferential: Vec<Vec<CircumferentialReference>>,
    cells: Vec<Vec<Cell>>,
    options: ShellOptions,
}

/// What the solver reached.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SolverReport {
    pub load_steps: usize,
    pub iterations: usize,
    pub converged: bool,
    /// Energy stored in the carcass and rubber at the end (N·mm).
    pub energy_nmm: f64,
    /// Largest parameter change of the last iteration (rad).
    pub last_step_rad: f64,
    /// Displacement of the far bead from its seat (mm): the closure error.
    pub bead_closure_mm: f64,
    pub stations: usize,
    pub parameters_per_station: usize,
}

/// The solved shell: parameters at every station (held stations zero).
#[derive(Clone, Debug)]
pub struct ShellSolution {
    pub stations: Vec<f64>,
    pub parameters: Vec<Vec<f64>>,
    pub report: SolverReport,
    /// Resultant force of the obstacle on the tyre (N, wheel frame).
    pub contact_force: Vector,
}

/// Energy, gradient and Gauss–Newton matrix of one evaluation.
struct Evaluation {
    energy: f64,
    /// Gauss–Newton matrix, gradient, and damping scale.
    system: Option<(BandedMatrix, Vec<f64>, Vec<f64>)>,
    force: Vector,
}

/// Per-anchor accumulation over the three stations `i−1, i, i+1`.
struct Accumulator {
    pn: usize,
    h: Vec<f64>,
    g: Vec<f64>,
    /// Diagonal of `H` without the bead-clamp penalty: scales the damping, which the
    /// clamp's huge entries would otherwise swamp.
    scale: Vec<f64>,
    energy: f64,
    with_derivatives: bool,
    row: Vec<f64>,
}

impl Accumulator {
    fn new(pn: usize, with_derivatives: bool) -> Accumulator {
        let n = 3 * pn;
        Accumulator {
            pn,
            h: if with_derivatives {
                vec![0.0; n * n]
            } else {
                Vec::new()
            },
            g: if with_derivatives {
                vec![0.0; n]
            } else {
                Vec::new()
            },
            scale: if with_derivatives {
                vec![0.0; n]
            } else {
                Vec::new()
            },
            energy: 0.0,
            with_derivatives,
            row: vec![0.0; n],
        }
    }

    fn clear_row(&mut self, lo: usize, hi: usize) {
        self.row[lo * self.pn..(hi + 1) * self.pn].fill(0.0);
    }

    /// Adds residual `r` whose derivative is in `self.row` over slots `lo..=hi`.
    fn commit(&mut self, r: f64, lo: usize, hi: usize) {
        self.commit_row(r, lo, hi, true);
    }

    fn commit_row(&mut self, r: f64, lo: usize, hi: usize, scales_damping: bool) {
        self.energy += 0.5 * r * r;
        if !self.with_derivatives {
            return;
        }
        if scales_damping {
            for a in lo * self.pn..(hi + 1) * self.pn {
                self.scale[a] += self.row[a] * self.row[a];
            }
        }
        let n = 3 * self.pn;
        let (a0, a1) = (lo * self.pn, (hi + 1) * self.pn);
        for a in a0..a1 {
            let da = self.row[a];
            if da == 0.0 {
                continue;
            }
            self.g[a] += r * da;
            let line = &mut self.h[a * n..a * n + a + 1];
            for (b, h) in line.iter_mut().enumerate().skip(a0) {
                *h += da * self.row[b];
            }
        }
    }

    /// `row[slot] += scale · cᵀ·∂X/∂p` at sample `j` of a station state.
    fn add_position_derivative(&mut self, slot: usize, state: &StationState, j: usize, c: Vector) {
        let pn = self.pn;
        let dx = &state.dx[j * 3 * pn..(j + 1) * 3 * pn];
        let row = &mut self.row[slot * pn..(slot + 1) * pn];
        for q in 0..pn {
            row[q] += c.x * dx[q] + c.y * dx[pn + q] + c.z * dx[2 * pn + q];
        }
    }
}

impl Accumulator {
    /// `H += Dᵀ G D` with `D = Σ sign·∂X/∂p` over the given stations at sample `j` (the
    /// second-order term of a chord's strain).
    fn add_chord_curvature(
        &mut self,
        g: &nalgebra::Matrix3<f64>,
        ends: [(usize, &StationState, bool, f64); 2],
        j: usize,
    ) {
        let pn = self.pn;
        let n = 3 * pn;
        for &(slot_a, state_a, active_a, sign_a) in &ends {
            if !active_a {
                continue;
            }
            let da = &state_a.dx[j * 3 * pn..(j + 1) * 3 * pn];
            // G·∂X_a/∂p, 3 × P.
            let mut gda = [vec![0.0; pn], vec![0.0; pn], vec![0.0; pn]];
            for (r, out) in gda.iter_mut().enumerate() {
                for q in 0..pn {
                    out[q] = sign_a
                        * (g[(r, 0)] * da[q] + g[(r, 1)] * da[pn + q] + g[(r, 2)] * da[2 * pn + q]);
                }
            }
            for &(slot_b, state_b, active_b, sign_b) in &ends {
                if !active_b || slot_b > slot_a {
                    continue;
                }
                let db = &state_b.dx[j * 3 * pn..(j + 1) * 3 * pn];
                let [g0, g1, g2] = &gda;
                for (qa, ((a0, a1), a2)) in g0.iter().zip(g1).zip(g2).enumerate() {
                    let row = (slot_a * pn + qa) * n + slot_b * pn;
                    let q_end = if slot_a == slot_b { qa + 1 } else { pn };
                    for qb in 0..q_end {
                        self.h[row + qb] +=
                            sign_b * (db[qb] * a0 + db[pn + qb] * a1 + db[2 * pn + qb] * a2);
                    }
                }
            }
        }
    }

    /// `row[slot] += cᵀ·∂t/∂p` (meridian tangent) at sample `j`.
    fn add_tangent_derivative(&mut self, slot: usize, state: &StationState, j: usize, c: Vector) {
        let pn = self.pn;
        let dt = &state.dt[j * 3 * pn..(j + 1) * 3 * pn];
        let row = &mut self.row[slot * pn..(slot + 1) * pn];
        for q in 0..pn {
            row[q] += c.x * dt[q] + c.y * dt[pn + q] + c.z * dt[2 * pn + q];
        }
    }

    /// `row += cᵀ·∂N/∂p` at sample `j` of the anchor (slot 1), where the normal is
    /// `N = w/|w|`, `w = (X_next − X_prev) × t`: it depends on both neighbours' positions and
    /// on the anchor's tangent.
    fn add_normal_derivative(
        &mut self,
        states: [&StationState; 3],
        active: [bool; 3],
        j: usize,
        c: Vector,
    ) {
        let chord = states[2].x[j] - states[0].x[j];
        let t = states[1].tangent[j];
        let w = chord.cross(&t);
        let len = w.norm();
        let n = w / len;
        let q = (c - n * n.dot(&c)) / len;
        let tq = t.cross(&q);
        if active[2] {
            self.add_position_derivative(2, states[2], j, tq);
        }
        if active[0] {
            self.add_position_derivative(0, states[0], j, -tq);
        }
        if active[1] {
            self.add_tangent_derivative(1, states[1], j, q.cross(&chord));
        }
    }
}

impl ShellProblem {
    pub fn new(model: &TyreModel, centre: f64, options: &ShellOptions) -> ShellProblem {
        let geometry = NeutralGeometry::new(model, options);
        let stations = station_angles(centre, options);
        let zero = vec![0.0; geometry.parameters()];
        let reference: Vec<StationState> = stations
            .par_iter()
            .map(|&t| station_state(&geometry, t, &zero, false))
            .collect();
        let reference_normals = normals(&reference);
        let circumferential = (0..stations.len())
            .map(|i| circumferential_reference(&geometry, &reference, &reference_normals, i))
            .collect();
        let cells = (0..stations.len())
            .into_par_iter()
            .map(|i| tread_cells(model, &geometry, &stations, i))
            .collect();
        ShellProblem {
            geometry,
            stations,
            reference,
            circumferential,
            cells,
            options: *options,
        }
    }

    pub fn geometry(&self) -> &NeutralGeometry {
        &self.geometry
    }

    fn active(&self) -> usize {
        self.stations.len() - 2
    }

    fn states(&self, params: &[Vec<f64>], with_derivatives: bool) -> Vec<StationState> {
        (0..self.stations.len())
            .into_par_iter()
            .map(|i| {
                if i == 0 || i + 1 == self.stations.len() {
                    self.reference[i].clone()
                } else {
                    station_state(
                        &self.geometry,
                        self.stations[i],
                        &params[i],
                        with_derivatives,
                    )
                }
            })
            .collect()
    }

    fn evaluate(&self, params: &[Vec<f64>], obstacle: &Obstacle, assemble: bool) -> Evaluation {
        let states = self.states(params, assemble);
        let normals = normals(&states);
        let pn = self.geometry.parameters();
        let parts: Vec<(Accumulator, Vector)> = (1..=self.active())
            .into_par_iter()
            .map(|i| self.anchor(i, params, &states, &normals, obstacle, assemble))
            .collect();
        let mut energy = 0.0;
        let mut force = Vector::zeros();
        let system = assemble.then(|| {
            let n = self.active() * pn;
            (
                BandedMatrix::zeros(n, 3 * pn - 1),
                vec![0.0; n],
                vec![0.0; n],
            )
        });
        let mut system = system;
        for (i, (acc, f)) in parts.into_iter().enumerate() {
            let anchor = i + 1;
            energy += acc.energy;
            force += f;
            if let Some((matrix, gradient, scale)) = system.as_mut() {
                let m = 3 * pn;
                for sa in 0..3 {
                    let station_a = anchor + sa - 1;
                    if station_a == 0 || station_a > self.active() {
                        continue;
                    }
                    let ga = (station_a - 1) * pn;
                    for q in 0..pn {
                        gradient[ga + q] += acc.g[sa * pn + q];
                        scale[ga + q] += acc.scale[sa * pn + q];
                    }
                    for sb in 0..=sa {
                        let station_b = anchor + sb - 1;
                        if station_b == 0 || station_b > self.active() {
                            continue;
                        }
                        let gb = (station_b - 1) * pn;
                        for qa in 0..pn {
                            let row = (sa * pn + qa) * m + sb * pn;
                            let q_end = if sa == sb { qa + 1 } else { pn };
                            matrix.add_row_segment(ga + qa, gb, &acc.h[row..row + q_end]);
                        }
                    }
                }
            }
        }
        Evaluation {
            energy,
            system,
            force,
        }
    }

    /// The energy terms anchored at station `i` (and the pair `i, i+1`; for the first
    /// active station also the pair with the held station before it).
    fn anchor(
        &self,
        i: usize,
        params: &[Vec<f64>],
        states: &[StationState],
        normals: &[Vec<Vector>],
        obstacle: &Obstacle,
        assemble: bool,
    ) -> (Accumulator, Vector) {
        let g = &self.geometry;
        let pn = g.parameters();
        let k = g.angle_count;
        let mut acc = Accumulator::new(pn, assemble);
        let is_active = |station: usize| station >= 1 && station <= self.active();
        let dtheta = 0.5 * (self.stations[i + 1] - self.stations[i - 1]);
        let a = &params[i][..k];
        let state = &states[i];
        let mut force = Vector::zeros();

        // Meridian bending and the bead closure: local.
        for sample in &g.samples {
            let area = sample.r0 * sample.width * dtheta;
            let w = (sample.meridian_bending * area).sqrt();
            let r = w * g.angle_change_slope(&sample.angle, a);
            if assemble {
                acc.clear_row(1, 1);
                for q in 0..4 {
                    let f = sample.angle.first + q;
                    if f >= 1 && f <= k {
                        acc.row[pn + f - 1] = w * sample.angle.derivatives[q];
                    }
                }
            }
            acc.commit(r, 1, 1);
        }
        let clamp = BEAD_CLAMP_STIFFNESS.sqrt();
        for c in 0..2 {
            if assemble {
                acc.clear_row(1, 1);
                for q in 0..k {
                    acc.row[pn + q] = clamp * state.closure_d[c * k + q];
                }
            }
            acc.commit_row(clamp * state.closure[c], 1, 1, false);
        }

        // Rubber against the obstacle.
        for (j, cell) in self.cells[i].iter().enumerate() {
            if cell.stiffness <= 0.0 {
                continue;
            }
            let x = state.x[j];
            let n = normals[i][j];
            let envelope = Point::from(x + n * cell.height);
            let gap = obstacle.signed_distance(&envelope);
            if gap >= 0.0 {
                continue;
            }
            let w = cell.stiffness.sqrt();
            let grad = obstacle.gradient(&envelope);
            force -= grad * (cell.stiffness * gap);
            if assemble {
                acc.clear_row(0, 2);
                acc.add_position_derivative(1, state, j, grad * w);
                acc.add_normal_derivative(
                    [&states[i - 1], state, &states[i + 1]],
                    [is_active(i - 1), true, is_active(i + 1)],
                    j,
                    grad * (w * cell.height),
                );
            }
            acc.commit(w * gap, 0, 2);
        }

        // Circumferential bending at i.
        for (kk, &(j, width)) in g.circumferential.iter().enumerate() {
            let reference = &self.circumferential[i][kk];
            let (hp, hm) = (reference.chord_next, reference.chord_prev);
            let xm = states[i - 1].x[j];
            let x0 = states[i].x[j];
            let xp = states[i + 1].x[j];
            let scale = 2.0 / (hp + hm);
            let curvature_vector = ((xp - x0) / hp - (x0 - xm) / hm) * scale;
            let n = normals[i][j];
            let sample = &g.samples[j];
            let w = (sample.circumferential_bending * width * 0.5 * (hp + hm)).sqrt();
            let r = w * (n.dot(&curvature_vector) - reference.curvature);
            if assemble {
                acc.clear_row(0, 2);
                if is_active(i - 1) {
                    acc.add_position_derivative(0, &states[i - 1], j, n * (w * scale / hm));
                }
                acc.add_position_derivative(1, state, j, n * (-w * scale * (1.0 / hp + 1.0 / hm)));
                acc.add_normal_derivative(
                    [&states[i - 1], state, &states[i + 1]],
                    [is_active(i - 1), true, is_active(i + 1)],
                    j,
                    curvature_vector * w,
                );
                if is_active(i + 1) {
                    acc.add_position_derivative(2, &states[i + 1], j, n * (w * scale / hp));
                }
            }
            acc.commit(r, 0, 2);
        }

        // Pairs: (i, i+1) in slots 1, 2; for the first station also (i−1, i) in slots 0, 1.
        let mut pairs = vec![(i, 1usize)];
        if i == 1 {
            pairs.push((0, 0));
        }
        for (first, slot) in pairs {
            let second = first + 1;
            let (sa, sb) = (&states[first], &states[second]);
            let pair_dtheta = self.stations[second] - self.stations[first];
            let first_active = is_active(first);
            let second_active = is_active(second);
            for (kk, &(j, width)) in g.circumferential.iter().enumerate() {
                let reference = &self.circumferential[first][kk];
                let sample = &g.samples[j];
                // Membrane strain along the circumference.
                let chord = sb.x[j] - sa.x[j];
                let length = chord.norm();
                let l0 = reference.chord_next;
                let w = (sample.membrane * width * l0).sqrt();
                let r = w * (length / l0 - 1.0);
                if assemble {
                    acc.clear_row(slot, slot + 1);
                    let c = chord * (w / (length * l0));
                    if first_active {
                        acc.add_position_derivative(slot, sa, j, -c);
                    }
                    if second_active {
                        acc.add_position_derivative(slot + 1, sb, j, c);
                    }
                    // Geometric stiffness of the stressed chord, r·∇²r: this is what lets
                    // the compressed crown find its (nearly buckled) shape in few steps.
                    let unit = chord / length;
                    let g = (nalgebra::Matrix3::identity() - unit * unit.transpose())
                        * (w * r / (l0 * length));
                    acc.add_chord_curvature(
                        &g,
                        [
                            (slot, sa, first_active, -1.0),
                            (slot + 1, sb, second_active, 1.0),
                        ],
                        j,
                    );
                }
                acc.commit(r, slot, slot + 1);

                // Twist: change of the meridian's tangent angle along the circumference.
                let w = (sample.twist * width / (sample.r0 * pair_dtheta)).sqrt();
                let r = w * (sb.angle_change[j] - sa.angle_change[j]);
                if assemble {
                    acc.clear_row(slot, slot + 1);
                    for q in 0..4 {
                        let f = sample.angle.first + q;
                        if f >= 1 && f <= k {
                            let b = w * sample.angle.values[q];
                            if first_active {
                                acc.row[slot * pn + f - 1] -= b;
                            }
                            if second_active {
                                acc.row[(slot + 1) * pn + f - 1] += b;
                            }
                        }
                    }
                }
                acc.commit(r, slot, slot + 1);

                // In-plane shear between the circumferential and meridian chords.
                if kk + 1 < g.circumferential.len() {
                    let j2 = g.circumferential[kk + 1].0;
                    let along = sa.x[j2] - sa.x[j];
                    let la = along.norm();
                    let w = (sample.shear * l0 * reference.meridian_chord).sqrt();
                    let cosine = chord.dot(&along) / (length * la);
                    let r = w * (cosine - reference.shear);
                    if assemble {
                        acc.clear_row(slot, slot + 1);
                        // d cos = (b·da + a·db)/(|a||b|) − cos (a·da/|a|² + b·db/|b|²).
                        let inv = w / (length * la);
                        let on_chord = along * inv - chord * (w * cosine / (length * length));
                        let on_along = chord * inv - along * (w * cosine / (la * la));
                        if second_active {
                            acc.add_position_derivative(slot + 1, sb, j, on_chord);
                        }
                        if first_active {
                            acc.add_position_derivative(slot, sa, j, -(on_chord + on_along));
                            acc.add_position_derivative(slot, sa, j2, on_along);
                        }
                    }
                    acc.commit(r, slot, slot + 1);
                }
            }
        }
        (acc, force)
    }

    /// Presses the tyre: `obstacle_at(d)` is the obstacle moved `d` mm past first contact;
    /// the load is raised to `deflection` in steps, minimising the energy at each.
    pub fn solve(&self, deflection: f64, obstacle_at: impl Fn(f64) -> Obstacle) -> ShellSolution {
        let pn = self.geometry.parameters();
        let mut params = vec![vec![0.0; pn]; self.stations.len()];
        let steps = ((deflection / self.options.load_step_mm).ceil() as usize).max(1);
        let mut iterations = 0;
        let mut converged = true;
        let mut last_step = 0.0;
        let mut energy = 0.0;
        let mut force = Vector::zeros();
        for step in 1..=steps {
            let obstacle = obstacle_at(deflection * step as f64 / steps as f64);
            let outcome = self.minimise(&mut params, &obstacle);
            iterations += outcome.iterations;
            last_step = outcome.last_step;
            energy = outcome.energy;
            force = outcome.force;
            if step == steps {
                converged = outcome.converged;
            }
        }
        let states = self.states(&params, false);
        let closure = states.iter().map(|s| s.closure.norm()).fold(0.0, f64::max);
        ShellSolution {
            stations: self.stations.clone(),
            parameters: params,
            report: SolverReport {
                load_steps: steps,
                iterations,
                converged,
                energy_nmm: energy,
                last_step_rad: last_step,
                bead_closure_mm: closure,
                stations: self.stations.len(),
                parameters_per_station: pn,
            },
            contact_force: force,
        }
    }

    fn minimise(&self, params: &mut [Vec<f64>], obstacle: &Obstacle) -> Minimised {
        let pn = self.geometry.parameters();
        let mut damping = DAMPING_START;
        let mut current = self.evaluate(params, obstacle, true);
        let mut last_step = f64::INFINITY;
        let mut iterations = 0;
        let mut converged = false;
        while iterations < self.options.max_iterations_per_step && !converged {
            iterations += 1;
            let Some((matrix, gradient, scale)) = current.system.take() else {
                break;
            };
            let mut accepted = false;
            while damping < DAMPING_MAX {
                let mut m = matrix.clone();
                for (d, s) in scale.iter().enumerate() {
                    m.add_diagonal(d, damping * s.max(1e-12) + 1e-12);
                }
                let Ok(factor) = m.cholesky() else {
                    damping *= DAMPING_UP;
                    continue;
                };
                let rhs: Vec<f64> = gradient.iter().map(|g| -g).collect();
                let delta = factor.solve(&rhs);
                let step = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
                // Decrease the Gauss–Newton model predicts for this step.
                let hd = matrix.multiply(&delta);
                let predicted = -gradient.iter().zip(&delta).map(|(g, d)| g * d).sum::<f64>()
                    - 0.5 * hd.iter().zip(&delta).map(|(a, b)| a * b).sum::<f64>();
                if step < self.options.tolerance_rad
                    || predicted <= RELATIVE_DECREASE_FLOOR * current.energy.abs()
                {
                    last_step = step;
                    converged = true;
                    break;
                }
                let mut trial: Vec<Vec<f64>> = params.to_vec();
                for (s, p) in trial.iter_mut().enumerate().skip(1).take(self.active()) {
                    for q in 0..pn {
                        p[q] += delta[(s - 1) * pn + q];
                    }
                }
                let evaluation = self.evaluate(&trial, obstacle, false);
                if evaluation.energy < current.energy {
                    last_step = step;
                    params.clone_from_slice(&trial);
                    damping = (damping / DAMPING_DOWN).max(DAMPING_MIN);
                    accepted = true;
                    break;
                }
                damping *= DAMPING_UP;
            }
            if !accepted {
                break;
            }
            current = self.evaluate(params, obstacle, true);
        }
        Minimised {
            iterations,
            converged,
            last_step,
            energy: current.energy,
            force: current.force,
        }
    }
}

struct Minimised {
    iterations: usize,
    converged: bool,
    last_step: f64,
    energy: f64,
    force: Vector,
}

/// Unit surface normals `∂X/∂θ × ∂X/∂s` at every station and sample, with `∂X/∂θ` from the
/// neighbouring stations (one-sided at the held ends): the material lines' direction.
fn normals(states: &[StationState]) -> Vec<Vec<Vector>> {
    let n = states.len();
    (0..n)
        .map(|i| {
            let (a, b) = if i == 0 {
                (0, 1)
            } else if i + 1 == n {
                (n - 2, n - 1)
            } else {
                (i - 1, i + 1)
            };
            states[i]
                .tangent
                .iter()
                .enumerate()
                .map(|(j, t)| (states[b].x[j] - states[a].x[j]).cross(t).normalize())
                .collect()
        })
        .collect()
}

fn circumferential_reference(
    geometry: &NeutralGeometry,
    reference: &[StationState],
    normals: &[Vec<Vector>],
    i: usize,
) -> Vec<CircumferentialReference> {
    let n = reference.len();
    geometry
        .circumferential
        .iter()
        .enumerate()
        .map(|(kk, &(j, _))| {
            let x0 = reference[i].x[j];
            let next = (i + 1 < n).then(|| reference[i + 1].x[j]);
            let prev = (i > 0).then(|| reference[i - 1].x[j]);
            let chord_next = next.map_or(1.0, |x| (x - x0).norm());
            let chord_prev = prev.map_or(1.0, |x| (x0 - x).norm());
            let curvature = match (prev, next) {
                (Some(xm), Some(xp)) => {
                    let k = ((xp - x0) / chord_next - (x0 - xm) / chord_prev)
                        * (2.0 / (chord_next + chord_prev));
                    normals[i][j].dot(&k)
                }
                _ => 0.0,
            };
            let (meridian_chord, shear) = match (geometry.circumferential.get(kk + 1), next) {
                (Some(&(j2, _)), Some(xp)) => {
                    let along = reference[i].x[j2] - x0;
                    let chord = xp - x0;
                    (
                        along.norm(),
                        chord.dot(&along) / (chord.norm() * along.norm()),
                    )
                }
                _ => (1.0, 0.0),
            };
            CircumferentialReference {
                chord_next,
                chord_prev,
                curvature,
                meridian_chord,
                shear,
            }
        })
        .collect()
}

/// The tread over each sample cell of station `i`: the highest rubber and the land share at
/// that height.
fn tread_cells(
    model: &TyreModel,
    geometry: &NeutralGeometry,
    stations: &[f64],
    i: usize,
) -> Vec<Cell> {
    if i == 0 || i + 1 == stations.len() {
        return vec![Cell::default(); geometry.samples.len()];
    }
    let carcass = &model.spec().carcass;
    let theta_lo = 0.5 * (stations[i - 1] + stations[i]);
    let theta_hi = 0.5 * (stations[i] + stations[i + 1]);
    let dtheta = theta_hi - theta_lo;
    let depth = geometry.depth;
    let n = CONTACT_SUBSAMPLES;
    geometry
        .samples
        .iter()
        .map(|sample| {
            let v_half = 0.5 * sample.width;
            let mut heights = Vec::with_capacity(n * n);
            for a in 0..n {
                let theta = theta_lo + dtheta * (a as f64 + 0.5) / n as f64;
                for b in 0..n {
                    let v = sample.v - v_half + sample.width * (b as f64 + 0.5) / n as f64;
                    let v = v.clamp(-model.half_length(), model.half_length());
                    heights.push(model.thickness_at_angle(theta, v));
                }
            }
            let top = heights.iter().copied().fold(f64::MIN, f64::max);
            let land = heights
                .iter()
                .filter(|&&h| h >= top - LAND_TOLERANCE)
                .count() as f64
                / heights.len() as f64;
            let height = top - depth;
            let area = sample.r0 * sample.width * dtheta;
            Cell {
                height,
                stiffness: carcass.rubber_compression_modulus_mpa / height * land * area,
            }
        })
        .collect()
}

/// The contact centre of every load: the tyre is pressed at `−y`.
pub const CONTACT_CENTRE: f64 = -FRAC_PI_2;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obstacle::Plane;
    use crate::spec::TyreSpec;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn coarse() -> ShellOptions {
        ShellOptions {
            fine_step_deg: 4.0,
            fine_half_angle_deg: 20.0,
            coarse_step_deg: 10.0,
            window_half_angle_deg: 50.0,
            crown_knot_spacing_mm: 40.0,
            side_knot_spacing_mm: 60.0,
            crown_sample_spacing_mm: 10.0,
            side_sample_spacing_mm: 20.0,
            ..ShellOptions::default()
        }
    }

    fn random_params(problem: &ShellProblem, seed: u64, scale: f64) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pn = problem.geometry.parameters();
        (0..problem.stations.len())
            .map(|i| {
                if i == 0 || i + 1 == problem.stations.len() {
                    vec![0.0; pn]
                } else {
                    (0..pn).map(|_| rng.random_range(-scale..scale)).collect()
                }
            })
            .collect()
    }

    #[test]
    fn gradient_matches_finite_differences_of_the_energy() {
        let model = TyreModel::new(&TyreSpec::agri()).unwrap();
        let problem = ShellProblem::new(&model, CONTACT_CENTRE, &coarse());
        let params = random_params(&problem, 1, 2e-3);
        // A plate well into the tread, so contact, bending, membrane and shear all act.
        let obstacle = Obstacle::Plate {
            plane: Plane::through(Point::new(0.0, -385.0, 0.0), Vector::y_axis()),
        };
        let evaluation = problem.evaluate(&params, &obstacle, true);
        let (_, gradient, _) = evaluation.system.unwrap();
        let pn = problem.geometry.parameters();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let h = 1e-6;
        for _ in 0..25 {
            let station = rng.random_range(1..=problem.active());
            let q = rng.random_range(0..pn);
            let mut plus = params.clone();
            plus[station][q] += h;
            let mut minus = params.clone();
            minus[station][q] -= h;
            let numeric = (problem.evaluate(&plus, &obstacle, false).energy
                - problem.evaluate(&minus, &obstacle, false).energy)
                / (2.0 * h);
            let analytic = gradient[(station - 1) * pn + q];
            assert!(
                (numeric - analytic).abs() < 1e-6 * (1.0 + numeric.abs()),
                "station {station} parameter {q}: analytic {analytic} numeric {numeric}"
            );
        }
    }

    #[test]
    fn columns_match_the_solver_stations() {
        let model = TyreModel::new(&TyreSpec::suv()).unwrap();
        let problem = ShellProblem::new(&model, CONTACT_CENTRE, &coarse());
        let params = random_params(&problem, 3, 5e-3);
        let g = &problem.geometry;
        let s_values: Vec<f64> = g.samples.iter().map(|_| 0.0).collect();
        let _ = s_values;
        for i in [1, problem.stations.len() / 2] {
            let state = station_state(g, problem.stations[i], &params[i], false);
            // Sample positions from the arbitrary-s integrator.
            let s: Vec<f64> = (0..g.samples.len())
                .map(|j| {
                    let v = g.samples[j].v;
                    g.s_of_v(&model, v)
                })
                .collect();
            let zero = vec![0.0; g.parameters()];
            let frames = g.column(&model, problem.stations[i], &params[i], &zero, &s);
            for (j, f) in frames.iter().enumerate() {
                let d = (f.position.coords - state.x[j]).norm();
                assert!(d < 1e-6, "station {i} sample {j}: {d}");
            }
        }
    }

    #[test]
    fn an_unloaded_shell_stays_the_reference() {
        let model = TyreModel::new(&TyreSpec::agri()).unwrap();
        let problem = ShellProblem::new(&model, CONTACT_CENTRE, &coarse());
        let far = Obstacle::Plate {
            plane: Plane::through(Point::new(0.0, -1000.0, 0.0), Vector::y_axis()),
        };
        let solution = problem.solve(1.0, |_| far.clone());
        assert!(
            solution
                .parameters
                .iter()
                .flatten()
                .all(|p| p.abs() < 1e-12)
        );
        assert_eq!(solution.contact_force.norm(), 0.0);
    }
}
