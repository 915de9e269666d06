//! Synthetic tyres, loads and measurements with exact ground truth.

pub mod error;
pub mod generate;
pub mod measure;
pub mod mechanics;
pub mod mesh;
pub mod model;
pub mod obstacle;
pub mod pattern;
pub mod profile;
pub mod random;
pub mod render;
pub mod scenario;
pub mod spec;
pub mod truth;
pub mod write;

pub use error::{ScenarioError, SpecError, SynthError};
pub use model::{SurfacePoint, TagChart, TyreModel};
pub use pattern::SurfaceClass;
pub use spec::TyreSpec;
