//! The baked thickness profile: what `section bake` writes and `section apply` reads.

use super::line::Side;
use super::nodes::{NodeSpacing, NormalMethod};
use nalgebra::{Point2, Vector2};

/// One node of the reference inner curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileNode {
    /// Arc length from the origin (mm), on the inner curve or on the neutral line.
    pub s: f64,
    /// Distance along the normal to the outer curve (mm); NaN where the normal misses it.
    pub thickness: f64,
    /// Node position on the reference inner curve (mm, the reference curve's frame).
    pub inner: Point2<f64>,
    /// Unit normal from inner towards outer.
    pub normal: Vector2<f64>,
}

impl ProfileNode {
    pub fn is_hit(&self) -> bool {
        self.thickness.is_finite()
    }
}

/// How the profile was made: what `apply` needs to sample a deformed curve the same way.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileMeta {
    pub spacing: NodeSpacing,
    /// Arc length is measured this far outside the inner curve (mm); 0 = on the inner curve.
    pub neutral_offset: f64,
    pub normals: NormalMethod,
    /// The reference point as given.
    pub origin: Point2<f64>,
    /// The inner-curve point nearest it, where s = 0.
    pub origin_on_curve: Point2<f64>,
    /// Side of the inner curve the outer is on, looking along growing s.
    pub outer_side: Side,
    /// Whether the outer is outside the loop closed by joining the inner curve's ends (true for
    /// a U-shaped tyre section); `None` when the curve is too straight to tell. Lets `apply`
    /// recognise a deformed curve whose points run the other way.
    pub outer_on_loop_exterior: Option<bool>,
    /// Smoothing applied to the reference inner curve's points (mm, 0: none).
    pub smoothing: f64,
    /// Length of the whole reference inner curve (mm).
    pub inner_length: f64,
    /// The range of s the reference inner curve covers.
    pub s_from: f64,
    pub s_to: f64,
}

/// A thickness profile along a section's inner curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub meta: ProfileMeta,
    pub nodes: Vec<ProfileNode>,
}

impl Profile {
    pub fn hits(&self) -> usize {
        self.nodes.iter().filter(|n| n.is_hit()).count()
    }
}
