//! Tread patterns: the height of the rubber above the base thickness as a function of the
//! chart position, with what a point belongs to (which lug or block, top or wall), so that the
//! rubber model can compress whole lugs and the accuracy of later stages can be reported at
//! lug walls separately.
//!
//! Patterns are drawn in a plane `(x, v)`: `x = (θ − phase)·pattern_radius` is arc length round
//! the tread (periodic), `v` is the chart coordinate across it. Every wall is a
//! [`WallProfile`] of the signed distance to an outline, so walls are drafted and edges rounded
//! by construction.

mod blocks;
mod chevron;
mod polygon;
mod wall;

pub use blocks::BlockPattern;
pub use chevron::ChevronPattern;
pub use polygon::{Polygon, SignedDistance};
pub use wall::{WallProfile, WallZone};

use crate::error::SpecError;
use crate::spec::TreadSpec;
use serde::Serialize;

/// What kind of tread surface a chart position is under.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceClass {
    /// Base between lugs, groove bottoms, shoulders and sidewalls without tread.
    Base,
    /// Flat top of a lug or block.
    Top,
    /// A drafted wall or a rounded edge of a lug, block, groove or sipe.
    Wall,
}

impl SurfaceClass {
    /// Code stored in PLY fields (`surface_class`): 0 base, 1 top, 2 wall.
    pub fn code(self) -> u8 {
        match self {
            SurfaceClass::Base => 0,
            SurfaceClass::Top => 1,
            SurfaceClass::Wall => 2,
        }
    }
}

/// The pattern at one chart position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatternSample {
    /// Height of the surface above the base thickness (mm).
    pub height: f64,
    /// Height of the top of the lug or block this point belongs to; equal to `height` where
    /// the point belongs to none (the base, a groove bottom).
    pub top_height: f64,
    /// The lug or block this point belongs to.
    pub feature: Option<u32>,
    pub class: SurfaceClass,
    /// Unit direction in the pattern plane `(x, v)` out of the feature, where the point is on
    /// a wall that bulges when the feature is compressed (not in sipes).
    pub bulge_direction: Option<[f64; 2]>,
    /// Distance in the pattern plane to the nearest wall zone (0 on a wall).
    pub wall_distance: f64,
    /// The same without the sipes: to the nearest wall that bulges.
    pub lug_wall_distance: f64,
}

impl PatternSample {
    pub(crate) fn base() -> PatternSample {
        PatternSample {
            height: 0.0,
            top_height: 0.0,
            feature: None,
            class: SurfaceClass::Base,
            bulge_direction: None,
            wall_distance: f64::INFINITY,
            lug_wall_distance: f64::INFINITY,
        }
    }
}

/// A tread pattern of either kind.
#[derive(Clone, Debug, PartialEq)]
pub enum TreadPattern {
    Chevron(ChevronPattern),
    Blocks(BlockPattern),
}

impl TreadPattern {
    pub fn new(spec: &TreadSpec) -> Result<TreadPattern, SpecError> {
        Ok(match spec {
            TreadSpec::Chevron(c) => TreadPattern::Chevron(ChevronPattern::new(c)?),
            TreadSpec::Blocks(b) => TreadPattern::Blocks(BlockPattern::new(b)?),
        })
    }

    /// The pattern at wheel angle `theta` (rad) and chart coordinate `v` (mm).
    pub fn sample(&self, theta: f64, v: f64) -> PatternSample {
        match self {
            TreadPattern::Chevron(c) => c.sample(theta, v),
            TreadPattern::Blocks(b) => b.sample(theta, v),
        }
    }

    /// The highest lug or block (mm above the base).
    pub fn max_height(&self) -> f64 {
        match self {
            TreadPattern::Chevron(c) => c.height(),
            TreadPattern::Blocks(b) => b.height(),
        }
    }

    /// Largest `|v|` the pattern reaches (walls included).
    pub fn half_width(&self) -> f64 {
        match self {
            TreadPattern::Chevron(c) => c.half_width(),
            TreadPattern::Blocks(b) => b.half_width(),
        }
    }

    /// The radius at which the pattern plane's `x` is measured.
    pub fn pattern_radius(&self) -> f64 {
        match self {
            TreadPattern::Chevron(c) => c.pattern_radius(),
            TreadPattern::Blocks(b) => b.pattern_radius(),
        }
    }
}

/// `x` in `[0, period)`.
pub(crate) fn wrap(x: f64, period: f64) -> f64 {
    let w = x.rem_euclid(period);
    if w >= period { 0.0 } else { w }
}
