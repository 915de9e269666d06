//! Synthetic tyres, loads and measurements with exact ground truth: what every stage of
//! treadmap is run and tested on when no lab is at hand.
//!
//! # Frames and chart
//!
//! Millimetres everywhere. **Wheel frame**: origin at the wheel centre, axle `+z`, centre plane
//! `z = 0`; the obstacle is below the wheel, touches the tyre around `−y` and pushes it
//! towards `+y`. Tags lie on the inner centreline with ids `0…N−1` counter-clockwise about
//! `+z`, about 40 mm apart. **Chart** `(u, v)` of the unloaded reference: `u` is arc length
//! along the inner centreline from tag 0 (periodic with [`TyreModel::circumference`]), `v` is
//! arc length along the inner surface in the meridian section, positive towards `+z`.
//! Reference files are in a random *scanner* frame, each case in a random *camera* frame;
//! `truth.json` holds `wheel_from_scanner` and `wheel_from_camera`.
//!
//! # Ground truth for later stages
//!
//! [`TyreModel`] (from [`TyreSpec::agri`] or [`TyreSpec::suv`], or any spec that passes its
//! checks) is the analytic unloaded tyre:
//! [`inner_point`](TyreModel::inner_point) (point and unit normal into the rubber at
//! `(u, v)`), [`thickness`](TyreModel::thickness) (exact distance along that normal to the
//! outer surface, `None` beyond the bead toes; the outer surface *is* `inner + t·n`, a height
//! field with drafted lug walls as steep ramps of `t`), [`surface_class`](TyreModel::surface_class)
//! and [`near_lug_wall`](TyreModel::near_lug_wall) (to report accuracy at walls separately),
//! [`circumference`](TyreModel::circumference) and [`tags`](TyreModel::tags) (the tag `(u, v)`
//! table). [`mechanics::load`] gives the loaded tyre, whose
//! [`inner_point`](mechanics::LoadedTyre::inner_point) and
//! [`place`](mechanics::LoadedTyre::place) are the exact deformed surfaces at any material point.
//!
//! # Generation
//!
//! * [`generate::generate_reference`] — the whole unloaded tyre as a photogrammetry scan:
//!   inner and outer meshes (outer closed across the bead seats), all tags, with noise.
//! * [`generate::generate_case`] — one [`scenario::Scenario`] (`none`, `plate:D`, `point:D`,
//!   `long-cleat:D[:OFFSET]`, `lat-cleat:D`, parsed by [`scenario::Scenario::parse`]): the
//!   camera's inner cloud (no normals), the visible tags, the measured and the exact loaded
//!   outside (`outer_truth` with fields `u`, `v`, `h`, `compression`, `contact`,
//!   `surface_class`), and the [`truth::Truth`] written as `truth.json` (fields documented in
//!   [`truth`]).
//! * [`write::write_suite`] — the SPEC §5 layout on disk, all or nothing; `treadmap synth`.
//! * [`generate::SynthOptions`] — every knob with lab-like defaults;
//!   [`SynthOptions::coarse`](generate::SynthOptions::coarse) for tests that must run in
//!   seconds.
//!
//! The same seed gives byte-identical files whatever the number of threads: each random use
//! has its own stream ([`random`]), parallel results are gathered in order.
//!
//! # The mechanical model
//!
//! A discrete shell for the carcass with its neutral surface a few mm outside the inner
//! surface, beads held on the rim, Kirchhoff material lines, and compressible tread columns
//! with volume-preserving bulge; see [`mechanics`] for what it is and why.

pub mod error;
pub mod generate;
pub mod measure;
pub mod mechanics;
pub mod mesh;
pub mod model;
pub mod obstacle;
pub mod obstacle_mesh;
pub mod pattern;
pub mod profile;
pub mod random;
pub mod render;
pub mod scenario;
pub mod spec;
pub mod truth;
pub mod write;

pub use error::{ScenarioError, SpecError, SynthError};
pub use generate::{Case, CaseOptions, Reference, SynthOptions, generate_case, generate_reference};
pub use model::{SurfacePoint, TagChart, TyreModel};
pub use pattern::SurfaceClass;
pub use scenario::Scenario;
pub use spec::TyreSpec;
