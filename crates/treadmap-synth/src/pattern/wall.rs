//! The cross-section of a tread wall: flat top, rounded top edge, drafted straight wall,
//! root fillet, base. A function of the signed distance `d` from the (sharp) top outline,
//! negative on the top, so any outline gets the same wall by composing it with its distance.

use crate::error::SpecError;
use crate::spec::WallSpec;
use serde::Serialize;

/// Where on a wall a distance falls.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum WallZone {
    Top,
    Wall,
    Base,
}

/// Height `h(d)` of a wall of height `height` (mm); tangent-continuous everywhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallProfile {
    height: f64,
    /// cot(draft): the wall's fall per unit distance.
    cot_draft: f64,
    sin_draft: f64,
    tan_draft: f64,
    top_radius: f64,
    root_radius: f64,
    /// Tangent lengths of the two fillets.
    top_tangent: f64,
    root_tangent: f64,
}

impl WallProfile {
    pub fn new(height: f64, spec: &WallSpec) -> Result<WallProfile, SpecError> {
        let draft = spec.draft_deg.to_radians();
        if !(spec.draft_deg > 0.0 && spec.draft_deg < 60.0) {
            return Err(SpecError::Tread(format!(
                "wall draft {}° must be between 0° and 60° (walls are never vertical)",
                spec.draft_deg
            )));
        }
        if !(height > 0.0 && spec.top_radius_mm >= 0.0 && spec.root_radius_mm >= 0.0) {
            return Err(SpecError::Tread(format!(
                "wall height {height} and edge radii must be positive"
            )));
        }
        // Each corner turns by 90° − draft.
        let half_turn = 0.5 * (std::f64::consts::FRAC_PI_2 - draft);
        let top_tangent = spec.top_radius_mm * half_turn.tan();
        let root_tangent = spec.root_radius_mm * half_turn.tan();
        let wall_length = height / draft.cos();
        if top_tangent + root_tangent > wall_length {
            return Err(SpecError::Tread(format!(
                "edge radii {} and {} do not fit on a {height} mm wall",
                spec.top_radius_mm, spec.root_radius_mm
            )));
        }
        Ok(WallProfile {
            height,
            cot_draft: 1.0 / draft.tan(),
            sin_draft: draft.sin(),
            tan_draft: draft.tan(),
            top_radius: spec.top_radius_mm,
            root_radius: spec.root_radius_mm,
            top_tangent,
            root_tangent,
        })
    }

    pub fn height(&self) -> f64 {
        self.height
    }

    /// Distance at which the top edge starts to round off (negative).
    pub fn top_end(&self) -> f64 {
        -self.top_tangent
    }

    /// Distance at which the root fillet meets the base.
    pub fn base_start(&self) -> f64 {
        self.height * self.tan_draft + self.root_tangent
    }

    /// Height above the base at signed distance `d` from the top outline.
    pub fn height_at(&self, d: f64) -> f64 {
        let h = self.height;
        let foot = h * self.tan_draft;
        if d <= -self.top_tangent {
            h
        } else if d <= self.top_tangent * self.sin_draft {
            let x = d + self.top_tangent;
            h - self.top_radius + (self.top_radius * self.top_radius - x * x).max(0.0).sqrt()
        } else if d <= foot - self.root_tangent * self.sin_draft {
            h - d * self.cot_draft
        } else if d < foot + self.root_tangent {
            let x = d - (foot + self.root_tangent);
            self.root_radius
                - (self.root_radius * self.root_radius - x * x)
                    .max(0.0)
                    .sqrt()
        } else {
            0.0
        }
    }

    /// `dh/dd` at `d` (≤ 0).
    pub fn slope_at(&self, d: f64) -> f64 {
        let foot = self.height * self.tan_draft;
        if d <= -self.top_tangent {
            0.0
        } else if d <= self.top_tangent * self.sin_draft {
            let x = d + self.top_tangent;
            -x / (self.top_radius * self.top_radius - x * x)
                .max(1e-300)
                .sqrt()
        } else if d <= foot - self.root_tangent * self.sin_draft {
            -self.cot_draft
        } else if d < foot + self.root_tangent {
            let x = d - (foot + self.root_tangent);
            x / (self.root_radius * self.root_radius - x * x)
                .max(1e-300)
                .sqrt()
        } else {
            0.0
        }
    }

    pub fn zone(&self, d: f64) -> WallZone {
        if d <= -self.top_tangent {
            WallZone::Top
        } else if d < self.base_start() {
            WallZone::Wall
        } else {
            WallZone::Base
        }
    }

    /// Distance (in `d`) from the wall zone: 0 on the wall.
    pub fn distance_to_wall(&self, d: f64) -> f64 {
        if d < -self.top_tangent {
            -self.top_tangent - d
        } else if d > self.base_start() {
            d - self.base_start()
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile() -> WallProfile {
        WallProfile::new(
            30.0,
            &WallSpec {
                draft_deg: 12.0,
                top_radius_mm: 3.0,
                root_radius_mm: 4.0,
            },
        )
        .unwrap()
    }

    #[test]
    fn continuous_and_tangent_continuous() {
        let p = profile();
        let mut prev = p.height_at(-10.0);
        let step = 1e-4;
        let mut d = -10.0;
        while d < 20.0 {
            d += step;
            let h = p.height_at(d);
            assert!((h - prev).abs() < 6.0 * step, "jump at {d}");
            // Numerical slope agrees with the analytic one away from the kinks of sqrt.
            let num = (p.height_at(d + 1e-7) - p.height_at(d - 1e-7)) / 2e-7;
            assert!(
                (num - p.slope_at(d)).abs() < 1e-3 * (1.0 + num.abs()),
                "slope at {d}"
            );
            prev = h;
        }
        assert_eq!(p.height_at(-5.0), 30.0);
        assert_eq!(p.height_at(15.0), 0.0);
    }

    #[test]
    fn wall_has_the_draft() {
        let p = profile();
        // In the straight part the slope is the draft's.
        let s = p.slope_at(3.0);
        assert!((s + 1.0 / 12f64.to_radians().tan()).abs() < 1e-12);
        // Monotone.
        let mut prev = f64::INFINITY;
        for i in 0..3000 {
            let h = p.height_at(-5.0 + i as f64 * 0.01);
            assert!(h <= prev + 1e-12);
            prev = h;
        }
    }

    #[test]
    fn refuses_vertical_walls_and_oversized_fillets() {
        let spec = WallSpec {
            draft_deg: 0.0,
            top_radius_mm: 1.0,
            root_radius_mm: 1.0,
        };
        assert!(WallProfile::new(10.0, &spec).is_err());
        let spec = WallSpec {
            draft_deg: 10.0,
            top_radius_mm: 10.0,
            root_radius_mm: 10.0,
        };
        assert!(WallProfile::new(5.0, &spec).is_err());
    }
}
