//! Chevron lugs: bent bars from near the centreline over the shoulder, alternating left and
//! right, each a polygon outline with a drafted, rounded wall.

use super::{PatternSample, Polygon, SurfaceClass, WallProfile, WallZone, wrap};
use crate::error::SpecError;
use crate::spec::ChevronSpec;
use nalgebra::Vector2;
use std::f64::consts::TAU;

#[derive(Clone, Debug, PartialEq)]
pub struct ChevronPattern {
    radius: f64,
    phase: f64,
    period: f64,
    pitch: f64,
    lugs_per_side: u32,
    /// Outline of a lug top: `+v` side, then `−v` side (shifted by half a pitch).
    outlines: [Polygon; 2],
    wall: WallProfile,
    /// How far outside an outline the wall reaches.
    reach: f64,
}

impl ChevronPattern {
    pub fn new(spec: &ChevronSpec) -> Result<ChevronPattern, SpecError> {
        if spec.lugs_per_side == 0 || spec.centreline_mm.len() < 2 {
            return Err(SpecError::Tread(
                "chevron tread needs at least one lug per side and two centreline points".into(),
            ));
        }
        if !(spec.pattern_radius_mm > 0.0 && spec.lug_width_mm > 0.0) {
            return Err(SpecError::Tread(
                "pattern radius and lug width must be positive".into(),
            ));
        }
        let wall = WallProfile::new(spec.lug_height_mm, &spec.wall)?;
        let points: Vec<Vector2<f64>> = spec
            .centreline_mm
            .iter()
            .map(|p| Vector2::new(p[0], p[1]))
            .collect();
        if points.windows(2).any(|w| (w[1] - w[0]).norm() < 1e-6) {
            return Err(SpecError::Tread(
                "lug centreline has repeated points".into(),
            ));
        }
        let right = Polygon::around_polyline(&points, 0.5 * spec.lug_width_mm);
        let left = right.mirrored_in_y();
        let period = TAU * spec.pattern_radius_mm;
        let pitch = period / spec.lugs_per_side as f64;
        if right.max.x - right.min.x + 2.0 * wall.base_start() > period {
            return Err(SpecError::Tread(
                "a lug is longer than the circumference".into(),
            ));
        }
        Ok(ChevronPattern {
            radius: spec.pattern_radius_mm,
            phase: spec.phase_deg.to_radians(),
            period,
            pitch,
            lugs_per_side: spec.lugs_per_side,
            outlines: [right, left],
            reach: wall.base_start(),
            wall,
        })
    }

    pub fn height(&self) -> f64 {
        self.wall.height()
    }

    pub fn half_width(&self) -> f64 {
        let o = &self.outlines[0];
        o.max.y.abs().max(o.min.y.abs()) + self.reach
    }

    pub fn pattern_radius(&self) -> f64 {
        self.radius
    }

    pub fn sample(&self, theta: f64, v: f64) -> PatternSample {
        let x = wrap((theta - self.phase) * self.radius, self.period);
        let mut best = PatternSample::base();
        let mut best_d = f64::INFINITY;
        for (side, outline) in self.outlines.iter().enumerate() {
            if v < outline.min.y - self.reach || v > outline.max.y + self.reach {
                continue;
            }
            let offset = 0.5 * self.pitch * side as f64;
            // Lugs whose outline (plus wall) covers x, counted without wrapping; the periodic
            // copy one period away is covered by checking x and x + period.
            for shift in [0.0, self.period] {
                let xs = x + shift;
                let first = ((xs - offset - outline.max.x - self.reach) / self.pitch).ceil() as i64;
                let last = ((xs - offset - outline.min.x + self.reach) / self.pitch).floor() as i64;
                for k in first..=last {
                    let origin = offset + k as f64 * self.pitch;
                    let local = Vector2::new(xs - origin, v);
                    let sd = outline.signed_distance(local);
                    let height = self.wall.height_at(sd.distance);
                    let better = height > best.height
                        || (height == best.height && sd.distance < best_d && height > 0.0);
                    if !better {
                        continue;
                    }
                    let zone = self.wall.zone(sd.distance);
                    if zone == WallZone::Base {
                        continue;
                    }
                    let lug = k.rem_euclid(self.lugs_per_side as i64) as u32
                        + side as u32 * self.lugs_per_side;
                    best_d = sd.distance;
                    best = PatternSample {
                        height,
                        top_height: self.wall.height(),
                        feature: Some(lug),
                        class: match zone {
                            WallZone::Top => SurfaceClass::Top,
                            _ => SurfaceClass::Wall,
                        },
                        bulge_direction: (zone == WallZone::Wall)
                            .then_some([sd.gradient.x, sd.gradient.y]),
                        wall_distance: self.wall.distance_to_wall(sd.distance),
                        lug_wall_distance: self.wall.distance_to_wall(sd.distance),
                    };
                }
            }
        }
        if best.feature.is_none() {
            // Distance to the nearest wall zone from the base: nearest outline minus reach.
            best.wall_distance = self.base_wall_distance(x, v);
            best.lug_wall_distance = best.wall_distance;
        }
        best
    }

    /// Distance from a base point to the nearest lug's wall zone (for near-wall tests); capped
    /// at one pitch, which is farther than any test asks.
    fn base_wall_distance(&self, x: f64, v: f64) -> f64 {
        let mut best = self.pitch;
        for (side, outline) in self.outlines.iter().enumerate() {
            if v < outline.min.y - self.pitch || v > outline.max.y + self.pitch {
                continue;
            }
            let offset = 0.5 * self.pitch * side as f64;
            for shift in [0.0, self.period] {
                let xs = x + shift;
                let first = ((xs - offset - outline.max.x - self.pitch) / self.pitch).ceil() as i64;
                let last = ((xs - offset - outline.min.x + self.pitch) / self.pitch).floor() as i64;
                for k in first..=last {
                    let origin = offset + k as f64 * self.pitch;
                    let d = outline
                        .signed_distance(Vector2::new(xs - origin, v))
                        .distance;
                    best = best.min(self.wall.distance_to_wall(d));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{TreadSpec, TyreSpec};

    fn pattern() -> ChevronPattern {
        match TyreSpec::agri().tread {
            TreadSpec::Chevron(c) => ChevronPattern::new(&c).unwrap(),
            _ => unreachable!(),
        }
    }

    #[test]
    fn periodic_and_alternating() {
        let p = pattern();
        let pitch_angle = TAU / p.lugs_per_side as f64;
        let mut tops = 0;
        for i in 0..400 {
            let theta = -3.0 + i as f64 * 0.0137;
            for v in [-100.0, -40.0, 0.0, 5.0, 40.0, 100.0] {
                let a = p.sample(theta, v);
                let b = p.sample(theta + pitch_angle, v);
                let c = p.sample(theta + TAU, v);
                assert!((a.height - b.height).abs() < 1e-9, "pitch periodic");
                assert!((a.height - c.height).abs() < 1e-9, "2π periodic");
                tops += (a.class == SurfaceClass::Top) as usize;
            }
        }
        // Lugs cover a fair share of the tread but not all of it.
        assert!(tops > 200 && tops < 1800, "{tops}");
        // Left lugs are the mirror image half a pitch on.
        let half = 0.5 * pitch_angle;
        for i in 0..100 {
            let theta = i as f64 * 0.031;
            let r = p.sample(theta, 50.0);
            let l = p.sample(theta + half, -50.0);
            assert!((r.height - l.height).abs() < 1e-9);
        }
    }

    #[test]
    fn features_have_walls_round_them() {
        let p = pattern();
        let mut seen_wall = false;
        for i in 0..2000 {
            let s = p.sample(i as f64 * 0.002, 60.0);
            match s.class {
                SurfaceClass::Top => assert_eq!(s.height, 30.0),
                SurfaceClass::Wall => {
                    seen_wall = true;
                    assert!(s.height > 0.0 && s.height < 30.0);
                    assert_eq!(s.wall_distance, 0.0);
                }
                SurfaceClass::Base => assert_eq!(s.height, 0.0),
            }
        }
        assert!(seen_wall);
    }
}
