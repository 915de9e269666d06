//! The inner meridian profile: the section of the smooth inner liner in a plane through the
//! axle, as a tangent-continuous chain of circular arcs (the way tyre contours are drawn).
//!
//! Coordinates in the meridian half-plane are `(r, z)`: `r` the distance from the axle, `z`
//! along the axle. The curve is parametrised by signed arc length `v` (mm) from the
//! centreline (`z = 0`), positive towards `+z`, and is symmetric: `point(-v) = (r, -z)` of
//! `point(v)`. Arc chains make every quantity exact: position, unit tangent, unit normal,
//! curvature and arc length have closed forms, so the chart `v` of the generator is the true
//! arc length and not an approximation of it.
//!
//! For `v ≥ 0` the tangent is `T = (−sin φ, cos φ)` and the outward normal (from the cavity
//! into the rubber) is `N = (cos φ, sin φ)`, where `φ` is the turning angle from `+z`. The
//! chain is crown (convex) → shoulder (convex) → upper sidewall (convex, ends at the widest
//! point, `φ = 90°`) → lower sidewall (convex) → bead (concave, ends at the bead toe).

use crate::error::SpecError;
use crate::spec::ProfileSpec;
use nalgebra::Vector2;
use std::f64::consts::FRAC_PI_2;

/// One arc of the chain, for `v ≥ 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Arc {
    /// Arc length at the start of the arc.
    v_start: f64,
    length: f64,
    /// Turning angle at the start (rad).
    phi_start: f64,
    /// +1 convex (centre on the cavity side), −1 concave (centre in the rubber).
    sense: f64,
    radius: f64,
    centre: Vector2<f64>,
}

impl Arc {
    fn phi_at(&self, v: f64) -> f64 {
        self.phi_start + self.sense * (v - self.v_start) / self.radius
    }
}

/// A point of the meridian: position, unit tangent (direction of growing `v`), unit normal
/// into the rubber, and signed curvature (positive where the surface is convex seen from
/// outside), all in the `(r, z)` half-plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeridianPoint {
    pub position: Vector2<f64>,
    pub tangent: Vector2<f64>,
    pub normal: Vector2<f64>,
    pub curvature: f64,
}

/// The arc chain of one side; the other side is its mirror image in `z`.
#[derive(Clone, Debug, PartialEq)]
pub struct MeridianProfile {
    arcs: Vec<Arc>,
    /// Arc length from the centreline to the bead toe.
    half_length: f64,
}

/// Names of the arcs, for messages.
const ARC_NAMES: [&str; 5] = [
    "crown",
    "shoulder",
    "upper sidewall",
    "lower sidewall",
    "bead",
];

fn unit(phi: f64) -> Vector2<f64> {
    Vector2::new(phi.cos(), phi.sin())
}

impl MeridianProfile {
    /// Builds the chain from the spec. The upper sidewall radius follows from the widest
    /// point, the lower sidewall radius from the bead toe; the spec is refused when they do
    /// not make a convex–concave chain that reaches the toe.
    pub fn new(spec: &ProfileSpec) -> Result<MeridianProfile, SpecError> {
        let bad = |m: String| Err(SpecError::Profile(m));
        let rc = spec.centreline_radius_mm;
        let r1 = spec.crown_radius_mm;
        let r2 = spec.shoulder_radius_mm;
        let r4 = spec.bead_radius_mm;
        for (name, value) in [
            ("centreline radius", rc),
            ("crown radius", r1),
            ("crown half width", spec.crown_half_width_mm),
            ("shoulder radius", r2),
            ("bead radius", r4),
            ("inner half width", spec.inner_half_width_mm),
            ("bead toe radius", spec.bead_toe_radius_mm),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return bad(format!("{name} must be a positive length, got {value}"));
            }
        }
        if spec.crown_half_width_mm >= r1 {
            return bad(format!(
                "crown half width {} must be smaller than the crown radius {r1}",
                spec.crown_half_width_mm
            ));
        }
        let phi1 = (spec.crown_half_width_mm / r1).asin();
        let phi2 = spec.shoulder_end_angle_deg.to_radians();
        if !(phi2 > phi1 && phi2 < FRAC_PI_2) {
            return bad(format!(
                "shoulder end angle {}° must lie between the crown end angle {:.1}° and 90°",
                spec.shoulder_end_angle_deg,
                phi1.to_degrees()
            ));
        }
        // Crown: centre on the axis side of the centreline point.
        let c1 = Vector2::new(rc - r1, 0.0);
        let p1 = c1 + r1 * unit(phi1);
        let c2 = p1 - r2 * unit(phi1);
        let p2 = c2 + r2 * unit(phi2);
        let width = spec.inner_half_width_mm;
        if width <= p2.y {
            return bad(format!(
                "inner half width {width} must exceed the shoulder end at z = {:.1}",
                p2.y
            ));
        }
        // Upper sidewall: convex, through the shoulder end, widest at z = width.
        let r3 = (width - p2.y) / (1.0 - phi2.sin());
        let c3 = p2 - r3 * unit(phi2);
        let widest = Vector2::new(c3.x, width);
        // Bead: concave arc ending at the toe with the given end angle.
        let phi_end = spec.bead_end_angle_deg.to_radians();
        let toe = Vector2::new(spec.bead_toe_radius_mm, spec.bead_toe_half_width_mm);
        let c4 = toe + r4 * unit(phi_end);
        // Lower sidewall: convex, starts at the widest point (centre straight below it),
        // externally tangent to the bead arc.
        let p = widest.x - c4.x;
        let q = widest.y - c4.y;
        let r3b = (p * p + q * q - r4 * r4) / (2.0 * (q + r4));
        if !(r3b.is_finite() && r3b > 0.0) {
            return bad(format!(
                "the bead toe ({}, {}) cannot be reached from the widest point ({:.1}, {:.1}) \
with a bead radius of {r4}: move the toe or change the bead radius",
                toe.x, toe.y, widest.x, widest.y
            ));
        }
        let c3b = widest - Vector2::new(0.0, r3b);
        let join = c4 - c3b;
        let phi3 = join.y.atan2(join.x);
        if !(phi3 > FRAC_PI_2 && phi3 > phi_end) {
            return bad(format!(
                "the lower sidewall would turn back before the bead (angle {:.1}°); \
lower the bead toe or reduce the bead radius",
                phi3.to_degrees()
            ));
        }
        let specs = [
            (1.0, r1, c1, 0.0, phi1),
            (1.0, r2, c2, phi1, phi2),
            (1.0, r3, c3, phi2, FRAC_PI_2),
            (1.0, r3b, c3b, FRAC_PI_2, phi3),
            (-1.0, r4, c4, phi3, phi_end),
        ];
        let mut arcs = Vec::with_capacity(specs.len());
        let mut v = 0.0;
        for (i, (sense, radius, centre, from, to)) in specs.into_iter().enumerate() {
            let length = radius * (to - from) * sense;
            if length.is_nan() || length <= 0.0 {
                return bad(format!("the {} arc has no length", ARC_NAMES[i]));
            }
            arcs.push(Arc {
                v_start: v,
                length,
                phi_start: from,
                sense,
                radius,
                centre,
            });
            v += length;
        }
        Ok(MeridianProfile {
            arcs,
            half_length: v,
        })
    }

    /// Arc length from the centreline to either bead toe (mm).
    pub fn half_length(&self) -> f64 {
        self.half_length
    }

    /// `v` at the end of each arc (crown, shoulder, upper sidewall, lower sidewall, bead).
    pub fn arc_ends(&self) -> [f64; 5] {
        let mut ends = [0.0; 5];
        for (e, a) in ends.iter_mut().zip(&self.arcs) {
            *e = a.v_start + a.length;
        }
        ends
    }

    /// `v` of the widest point of the inner surface (end of the upper sidewall arc).
    pub fn widest_v(&self) -> f64 {
        self.arc_ends()[2]
    }

    /// Radii and senses of the arcs, for offset checks: (`v_start`, `v_end`, signed radius,
    /// negative where concave).
    pub fn signed_radii(&self) -> Vec<(f64, f64, f64)> {
        self.arcs
            .iter()
            .map(|a| (a.v_start, a.v_start + a.length, a.sense * a.radius))
            .collect()
    }

    fn arc_index(&self, v_abs: f64) -> usize {
        self.arcs
            .iter()
            .position(|a| v_abs < a.v_start + a.length)
            .unwrap_or(self.arcs.len() - 1)
    }

    /// Turning angle `φ` at `v` (odd in `v`): the tangent is `(−sin φ, cos φ)`.
    pub fn turning_angle(&self, v: f64) -> f64 {
        let a = &self.arcs[self.arc_index(v.abs())];
        v.signum() * a.phi_at(v.abs())
    }

    /// Position, tangent, normal and curvature at signed arc length `v` (clamped to the
    /// beads).
    pub fn at(&self, v: f64) -> MeridianPoint {
        let v_abs = v.abs().min(self.half_length);
        let a = &self.arcs[self.arc_index(v_abs)];
        let phi = a.phi_at(v_abs);
        let n = unit(phi);
        let position = a.centre + a.sense * a.radius * n;
        let tangent = Vector2::new(-phi.sin(), phi.cos());
        let curvature = a.sense / a.radius;
        if v >= 0.0 {
            MeridianPoint {
                position,
                tangent,
                normal: n,
                curvature,
            }
        } else {
            // Mirror in z; the tangent keeps pointing towards growing v.
            MeridianPoint {
                position: Vector2::new(position.x, -position.y),
                tangent: Vector2::new(-tangent.x, tangent.y),
                normal: Vector2::new(n.x, -n.y),
                curvature,
            }
        }
    }

    /// Breakpoints of the curvature in `[-half, half]` (where the arcs meet), sorted.
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut b: Vec<f64> = Vec::new();
        for a in &self.arcs[..self.arcs.len() - 1] {
            let e = a.v_start + a.length;
            b.push(-e);
            b.push(e);
        }
        b.sort_by(f64::total_cmp);
        b
    }

    /// Arc length of the surface offset by `depth` along the normal, from the centreline to
    /// `v` (odd in `v`): the offset of an arc of radius ρ has radius ρ ± depth.
    pub fn offset_arc_length(&self, v: f64, depth: f64) -> f64 {
        let v_abs = v.abs().min(self.half_length);
        let mut s = 0.0;
        for a in &self.arcs {
            let end = a.v_start + a.length;
            let along = (v_abs.min(end) - a.v_start).max(0.0);
            s += along * (1.0 + a.sense * depth / a.radius);
            if v_abs <= end {
                break;
            }
        }
        v.signum() * s
    }

    /// Inverse of [`offset_arc_length`](Self::offset_arc_length).
    pub fn v_from_offset_arc_length(&self, s: f64, depth: f64) -> f64 {
        let s_abs = s.abs();
        let mut acc = 0.0;
        for a in &self.arcs {
            let stretch = 1.0 + a.sense * depth / a.radius;
            let seg = a.length * stretch;
            if s_abs <= acc + seg || std::ptr::eq(a, self.arcs.last().unwrap_or(a)) {
                return s.signum() * (a.v_start + (s_abs - acc) / stretch).min(self.half_length);
            }
            acc += seg;
        }
        s.signum() * self.half_length
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::TyreSpec;

    fn profiles() -> Vec<MeridianProfile> {
        [TyreSpec::agri(), TyreSpec::suv()]
            .iter()
            .map(|s| MeridianProfile::new(&s.profile).unwrap())
            .collect()
    }

    #[test]
    fn chain_is_tangent_continuous_and_reaches_the_toe() {
        for (spec, p) in [TyreSpec::agri(), TyreSpec::suv()].iter().zip(profiles()) {
            for w in p.arcs.windows(2) {
                let v = w[1].v_start;
                let before = p.at(v - 1e-9);
                let after = p.at(v + 1e-9);
                assert!((before.position - after.position).norm() < 1e-6);
                assert!((before.tangent - after.tangent).norm() < 1e-6);
            }
            let toe = p.at(p.half_length());
            assert!((toe.position.x - spec.profile.bead_toe_radius_mm).abs() < 1e-9);
            assert!((toe.position.y - spec.profile.bead_toe_half_width_mm).abs() < 1e-9);
            let widest = p.at(p.widest_v());
            assert!((widest.position.y - spec.profile.inner_half_width_mm).abs() < 1e-9);
        }
    }

    #[test]
    fn arc_length_is_exact() {
        // Integrate the polyline length of the chain densely and compare with v.
        for p in profiles() {
            let n = 200_000;
            let h = 2.0 * p.half_length() / n as f64;
            let mut len = 0.0;
            let mut prev = p.at(-p.half_length()).position;
            for i in 1..=n {
                let q = p.at(-p.half_length() + i as f64 * h).position;
                len += (q - prev).norm();
                prev = q;
            }
            assert!((len - 2.0 * p.half_length()).abs() < 1e-4, "{len}");
        }
    }

    #[test]
    fn tangent_is_the_derivative_and_normal_is_perpendicular() {
        for p in profiles() {
            for k in -20..=20 {
                let v = k as f64 * p.half_length() / 20.5;
                let h = 1e-5;
                let d = (p.at(v + h).position - p.at(v - h).position) / (2.0 * h);
                let m = p.at(v);
                assert!((d - m.tangent).norm() < 1e-6, "v {v}");
                assert!(m.normal.dot(&m.tangent).abs() < 1e-12);
                // Normal points away from the cavity: at the crown it is +r.
            }
            assert!(p.at(0.0).normal.x > 0.99);
        }
    }

    #[test]
    fn offset_arc_length_round_trips() {
        for p in profiles() {
            for k in -10..=10 {
                let v = k as f64 * p.half_length() / 10.0;
                let s = p.offset_arc_length(v, 5.0);
                assert!((p.v_from_offset_arc_length(s, 5.0) - v).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn bad_profile_is_refused() {
        let mut spec = TyreSpec::agri().profile;
        spec.bead_toe_radius_mm = 1000.0;
        assert!(MeridianProfile::new(&spec).is_err());
        let mut spec = TyreSpec::agri().profile;
        spec.crown_half_width_mm = 400.0;
        assert!(MeridianProfile::new(&spec).is_err());
    }
}
