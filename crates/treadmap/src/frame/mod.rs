//! The wheel frame from the tags: a plane and a circle through the tag centres give the axle
//! direction, the wheel centre and the centreline radius (SPEC §2, "Reference frame").

mod circle;
mod fit;

pub use circle::{CircleFit, fit_circle_2d};
pub use fit::{FrameError, FrameParams, TagFit, WheelFrame, fit_wheel_frame};
