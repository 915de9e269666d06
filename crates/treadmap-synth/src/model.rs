//! The analytic tyre: the ground truth every later stage is tested against.
//!
//! **Wheel frame** (mm): origin at the wheel centre, axle `+z`, centre plane `z = 0`.
//! **Chart**: `u` is arc length along the inner centreline from tag 0, growing with the tag
//! ids (counter-clockwise about `+z`), periodic with [`TyreModel::circumference`]; `v` is arc
//! length along the inner surface in the meridian section, 0 on the centreline, positive
//! towards `+z`. Because the inner surface is a surface of revolution, `u` is the angle about
//! the axle times the centreline radius, and the meridian section at `u` is the plane through
//! the axle at that angle: both coordinates are exact.
//!
//! **Outer surface as a height field.** The outer surface of the unloaded tyre is defined as
//! `outer(u, v) = inner(u, v) + t(u, v)·n(u, v)`, with `n` the unit inner normal (from the
//! inner surface into the rubber) and `t` the thickness: base rubber `c(v)` plus the tread
//! pattern's height. Drafted lug walls are steep ramps of `t`. Within the rubber the normal
//! lines of the inner surface do not cross (every concave arc has a radius larger than the
//! thickness over it, checked when the model is built), so the first hit of the ray from
//! `inner(u, v)` along `n` on the outer surface is at distance exactly `t(u, v)`:
//! [`TyreModel::thickness`] is the exact value a baked map should reproduce cell by cell.
//! Beyond the bead toes (`|v| > half_length`) there is no inner surface and `thickness` is
//! `None`; the bead seat closes the rubber between the toe and the heel.

use crate::error::SpecError;
use crate::pattern::{PatternSample, SurfaceClass, TreadPattern};
use crate::profile::{MeridianPoint, MeridianProfile};
use crate::spec::TyreSpec;
use serde::Serialize;
use std::f64::consts::TAU;
use treadmap::{Point, Vector};

/// Largest thickness over a concave arc, as a fraction of its radius: keeps the outer
/// surface regular where the normals converge.
const MAX_CONCAVE_THICKNESS_FRACTION: f64 = 0.85;
/// Centreline radii accepted (mm): wheels from 10 cm to 6 m across (beyond the largest
/// mining tyres), so that a size in metres or micrometres is refused before the meshes are
/// sized from it.
const CENTRELINE_RADIUS_RANGE_MM: [f64; 2] = [50.0, 3000.0];
/// Thickest rubber (carcass and tread together) as a share of the centreline radius.
const MAX_RUBBER_FRACTION_OF_RADIUS: f64 = 0.25;

/// A point of a surface with its unit normal (wheel frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub position: Point,
    pub normal: Vector,
}

/// A tag of the reference: its id and chart position (always `v = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TagChart {
    pub id: u32,
    pub u: f64,
    pub v: f64,
}

/// The analytic unloaded tyre.
#[derive(Clone, Debug)]
pub struct TyreModel {
    spec: TyreSpec,
    profile: MeridianProfile,
    pattern: TreadPattern,
    centreline_radius: f64,
    first_tag_angle: f64,
    tag_count: u32,
}

/// `6t⁵ − 15t⁴ + 10t³`: a C² step from 0 to 1.
fn smootherstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (t * (6.0 * t - 15.0) + 10.0)
}

/// Every stiffness and factor of the carcass must be positive: the mechanical model divides
/// by them.
fn check_carcass(c: &crate::spec::CarcassSpec) -> Result<(), SpecError> {
    for (name, value) in [
        ("bending modulus", c.bending_modulus_mpa),
        (
            "crown circumferential factor",
            c.crown_circumferential_factor,
        ),
        ("crown meridian factor", c.crown_meridian_factor),
        ("bead stiffening", c.bead_stiffening),
        ("crown membrane stiffness", c.crown_membrane_n_per_mm),
        ("sidewall membrane stiffness", c.sidewall_membrane_n_per_mm),
        ("crown shear stiffness", c.crown_shear_n_per_mm),
        ("sidewall shear stiffness", c.sidewall_shear_n_per_mm),
        (
            "rubber compression modulus",
            c.rubber_compression_modulus_mpa,
        ),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SpecError::Carcass(format!(
                "{name} must be positive, got {value}"
            )));
        }
    }
    Ok(())
}

impl TyreModel {
    pub fn new(spec: &TyreSpec) -> Result<TyreModel, SpecError> {
        let radius = spec.profile.centreline_radius_mm;
        let [least, most] = CENTRELINE_RADIUS_RANGE_MM;
        if !(least..=most).contains(&radius) {
            return Err(SpecError::Profile(format!(
                "centreline radius {radius} mm is outside {least}–{most} mm (lengths are in mm)"
            )));
        }
        let profile = MeridianProfile::new(&spec.profile)?;
        let pattern = TreadPattern::new(&spec.tread)?;
        let th = &spec.thickness;
        let thickest = th.crown_mm.max(th.sidewall_mm).max(th.bead_mm) + pattern.max_height();
        if thickest.is_nan() || thickest > MAX_RUBBER_FRACTION_OF_RADIUS * radius {
            return Err(SpecError::Thickness(format!(
                "rubber up to {thickest} mm thick on a centreline radius of {radius} mm: at most \
{:.0} % of the radius",
                100.0 * MAX_RUBBER_FRACTION_OF_RADIUS
            )));
        }
        check_carcass(&spec.carcass)?;
        if !(spec.camera_half_width_mm.is_finite() && spec.camera_half_width_mm > 0.0) {
            return Err(SpecError::Camera(format!(
                "half width {} must be a positive length",
                spec.camera_half_width_mm
            )));
        }
        let half = profile.half_length();
        let [a, b] = th.crown_to_sidewall_mm;
        if !(0.0 <= a && a <= b && b <= th.bead_ramp_start_mm && th.bead_ramp_start_mm < half) {
            return Err(SpecError::Thickness(format!(
                "transition positions {a}, {b}, {} must increase and end before the bead toe \
at v = {half:.1}",
                th.bead_ramp_start_mm
            )));
        }
        for (name, value) in [
            ("crown", th.crown_mm),
            ("sidewall", th.sidewall_mm),
            ("bead", th.bead_mm),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SpecError::Thickness(format!(
                    "{name} thickness must be positive, got {value}"
                )));
            }
        }
        if !(th.neutral_depth_mm > 0.0 && th.neutral_depth_mm < th.sidewall_mm.min(th.crown_mm)) {
            return Err(SpecError::Thickness(format!(
                "neutral depth {} must lie inside the carcass (0 < depth < {})",
                th.neutral_depth_mm,
                th.sidewall_mm.min(th.crown_mm)
            )));
        }
        let circumference = TAU * spec.profile.centreline_radius_mm;
        if !(spec.tags.spacing_mm > 0.0 && spec.tags.spacing_mm < circumference / 4.0) {
            return Err(SpecError::Tags(format!(
                "tag spacing {} must be positive and leave at least four tags",
                spec.tags.spacing_mm
            )));
        }
        let tag_count = (circumference / spec.tags.spacing_mm).round() as u32;
        let model = TyreModel {
            spec: spec.clone(),
            profile,
            pattern,
            centreline_radius: spec.profile.centreline_radius_mm,
            first_tag_angle: spec.tags.first_tag_angle_deg.to_radians(),
            tag_count,
        };
        model.check_offsets()?;
        Ok(model)
    }

    /// Refuses rubber thicker than a concave arc's radius (the normals would cross).
    fn check_offsets(&self) -> Result<(), SpecError> {
        for (start, end, signed_radius) in self.profile.signed_radii() {
            if signed_radius > 0.0 {
                continue;
            }
            let limit = MAX_CONCAVE_THICKNESS_FRACTION * -signed_radius;
            let steps = 64;
            for i in 0..=steps {
                let v = start + (end - start) * i as f64 / steps as f64;
                let t = self.base_thickness(v) + self.pattern_height_bound(v);
                if t > limit {
                    return Err(SpecError::Thickness(format!(
                        "rubber {t:.1} mm thick at v = {v:.1} over a concave arc of radius \
{:.1} mm: the outer surface would fold; reduce the thickness or enlarge the bead radius",
                        -signed_radius
                    )));
                }
            }
        }
        Ok(())
    }

    fn pattern_height_bound(&self, v: f64) -> f64 {
        if v.abs() <= self.pattern.half_width() {
            self.pattern.max_height()
        } else {
            0.0
        }
    }

    pub fn spec(&self) -> &TyreSpec {
        &self.spec
    }

    pub fn profile(&self) -> &MeridianProfile {
        &self.profile
    }

    pub fn pattern(&self) -> &TreadPattern {
        &self.pattern
    }

    /// Length of the inner centreline (the period of `u`).
    pub fn circumference(&self) -> f64 {
        TAU * self.centreline_radius
    }

    pub fn centreline_radius(&self) -> f64 {
        self.centreline_radius
    }

    /// Arc length from the centreline to each bead toe: `v` runs over `[−h, h]`.
    pub fn half_length(&self) -> f64 {
        self.profile.half_length()
    }

    /// Depth of the carcass's neutral surface below the inner surface.
    pub fn neutral_depth(&self) -> f64 {
        self.spec.thickness.neutral_depth_mm
    }

    /// Wheel angle (rad about `+z` from `+x`) of chart coordinate `u`.
    pub fn theta_of_u(&self, u: f64) -> f64 {
        self.first_tag_angle + u / self.centreline_radius
    }

    /// Chart coordinate `u` in `[0, circumference)` of wheel angle `theta`.
    pub fn u_of_theta(&self, theta: f64) -> f64 {
        crate::pattern::wrap(
            (theta - self.first_tag_angle) * self.centreline_radius,
            self.circumference(),
        )
    }

    /// The meridian of the inner surface at `v` (half-plane coordinates).
    pub fn meridian(&self, v: f64) -> MeridianPoint {
        self.profile.at(v)
    }

    /// Inner surface point and unit normal (into the rubber) at chart `(u, v)`; `v` is
    /// clamped to the bead toes.
    pub fn inner_point(&self, u: f64, v: f64) -> SurfacePoint {
        self.inner_point_at_angle(self.theta_of_u(u), v)
    }

    pub(crate) fn inner_point_at_angle(&self, theta: f64, v: f64) -> SurfacePoint {
        let m = self.profile.at(v);
        let (s, c) = theta.sin_cos();
        SurfacePoint {
            position: Point::new(m.position.x * c, m.position.x * s, m.position.y),
            normal: Vector::new(m.normal.x * c, m.normal.x * s, m.normal.y),
        }
    }

    /// Rubber thickness without the tread pattern (carcass, undertread, sidewall, bead).
    pub fn base_thickness(&self, v: f64) -> f64 {
        let th = &self.spec.thickness;
        let a = v.abs();
        let [c0, c1] = th.crown_to_sidewall_mm;
        let crown_side = if c1 > c0 {
            th.crown_mm + (th.sidewall_mm - th.crown_mm) * smootherstep((a - c0) / (c1 - c0))
        } else if a < c0 {
            th.crown_mm
        } else {
            th.sidewall_mm
        };
        let ramp = th.bead_ramp_start_mm;
        let half = self.profile.half_length();
        crown_side + (th.bead_mm - th.sidewall_mm) * smootherstep((a - ramp) / (half - ramp))
    }

    /// The tread pattern at `(u, v)`.
    pub fn pattern_sample(&self, u: f64, v: f64) -> PatternSample {
        self.pattern_at_angle(self.theta_of_u(u), v)
    }

    pub(crate) fn pattern_at_angle(&self, theta: f64, v: f64) -> PatternSample {
        if v.abs() > self.pattern.half_width() {
            return PatternSample::base();
        }
        self.pattern.sample(theta, v)
    }

    /// Exact distance from the inner surface along its normal to the outer surface of the
    /// unloaded tyre at chart `(u, v)`; `None` beyond the bead toes, where there is no inner
    /// surface.
    pub fn thickness(&self, u: f64, v: f64) -> Option<f64> {
        (v.abs() <= self.half_length())
            .then(|| self.base_thickness(v) + self.pattern_sample(u, v).height)
    }

    pub(crate) fn thickness_at_angle(&self, theta: f64, v: f64) -> f64 {
        self.base_thickness(v) + self.pattern_at_angle(theta, v).height
    }

    /// The outer surface point above chart `(u, v)`.
    pub fn outer_point(&self, u: f64, v: f64) -> Option<Point> {
        let t = self.thickness(u, v)?;
        let p = self.inner_point(u, v);
        Some(p.position + p.normal * t)
    }

    /// The material point at depth `h` along the inner normal above `(u, v)` (reference).
    pub fn material_point(&self, u: f64, v: f64, h: f64) -> Point {
        let p = self.inner_point(u, v);
        p.position + p.normal * h
    }

    /// Tread surface class above `(u, v)`: base, lug top, or wall (drafted wall and rounded
    /// edges of lugs, blocks, grooves and sipes).
    pub fn surface_class(&self, u: f64, v: f64) -> SurfaceClass {
        self.pattern_sample(u, v).class
    }

    /// Distance in the pattern plane (mm) from `(u, v)` to the nearest wall zone; 0 on a wall.
    pub fn wall_distance(&self, u: f64, v: f64) -> f64 {
        self.pattern_sample(u, v).wall_distance
    }

    /// Whether `(u, v)` is on a lug wall or within `margin` (mm, pattern plane) of one: the
    /// cells where a baked map is expected to be least accurate.
    pub fn near_lug_wall(&self, u: f64, v: f64, margin: f64) -> bool {
        self.wall_distance(u, v) <= margin
    }

    pub fn tag_count(&self) -> u32 {
        self.tag_count
    }

    /// Distance between consecutive tags along the centreline.
    pub fn tag_spacing(&self) -> f64 {
        self.circumference() / self.tag_count as f64
    }

    /// The reference's tag table: id and chart position of every tag.
    pub fn tags(&self) -> Vec<TagChart> {
        (0..self.tag_count)
            .map(|id| TagChart {
                id,
                u: id as f64 * self.tag_spacing(),
                v: 0.0,
            })
            .collect()
    }

    /// Largest thickness anywhere (mm).
    pub fn max_thickness(&self) -> f64 {
        let th = &self.spec.thickness;
        th.crown_mm.max(th.bead_mm).max(th.sidewall_mm) + self.pattern.max_height()
    }

    /// Largest distance of the outer surface from the axle (the tread's outer radius).
    pub fn outer_radius_bound(&self) -> f64 {
        self.centreline_radius + self.spec.thickness.crown_mm + self.pattern.max_height()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_tyres_have_their_size() {
        let agri = TyreModel::new(&TyreSpec::agri()).unwrap();
        // About 800 mm across and 280 mm wide.
        let r = agri.outer_radius_bound();
        assert!((395.0..=405.0).contains(&r), "{r}");
        let widest = agri.profile().widest_v();
        let w = agri.outer_point(0.0, widest).unwrap().z;
        assert!((135.0..=145.0).contains(&w), "half width {w}");
        // Tags every ~40 mm.
        assert!((agri.tag_spacing() - 40.0).abs() < 1.0);
        let suv = TyreModel::new(&TyreSpec::suv()).unwrap();
        let r = suv.outer_radius_bound();
        assert!((395.0..=405.0).contains(&r), "{r}");
    }

    #[test]
    fn chart_round_trip_and_orientation() {
        let m = TyreModel::new(&TyreSpec::agri()).unwrap();
        for u in [0.0, 10.0, 1000.0, m.circumference() - 1e-3] {
            let back = m.u_of_theta(m.theta_of_u(u));
            assert!((back - u).abs() < 1e-9, "{u} {back}");
        }
        // u grows counter-clockwise about +z: the cross product of position and du is +z.
        let a = m.inner_point(100.0, 0.0).position;
        let b = m.inner_point(101.0, 0.0).position;
        assert!(a.coords.cross(&(b - a)).z > 0.0);
        // v grows towards +z.
        assert!(m.inner_point(0.0, 10.0).position.z > 0.0);
        // Arc length along the centreline is u.
        let n = 1000;
        let mut len = 0.0;
        for i in 0..n {
            let p = m.inner_point(i as f64 * 0.1, 0.0).position;
            let q = m.inner_point((i + 1) as f64 * 0.1, 0.0).position;
            len += (q - p).norm();
        }
        assert!((len - 100.0).abs() < 1e-6, "{len}");
    }

    #[test]
    fn thickness_is_positive_inside_and_none_beyond_the_bead() {
        let m = TyreModel::new(&TyreSpec::suv()).unwrap();
        let h = m.half_length();
        for i in 0..=200 {
            let v = -h + 2.0 * h * i as f64 / 200.0;
            let t = m.thickness(123.0, v).unwrap();
            assert!(t >= 7.0 - 1e-9 && t <= m.max_thickness(), "{v}: {t}");
        }
        assert!(m.thickness(0.0, h + 0.1).is_none());
    }

    #[test]
    fn folding_rubber_is_refused() {
        let mut spec = TyreSpec::agri();
        spec.thickness.bead_mm = 40.0;
        let err = TyreModel::new(&spec).unwrap_err();
        assert!(err.to_string().contains("fold"), "{err}");
    }
}
