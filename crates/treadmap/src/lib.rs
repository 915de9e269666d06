//! treadmap: estimate the deformed outer tread of a loaded tyre from a measurement of its
//! inner surface.
//!
//! The modules follow the pipeline:
//!
//! 1. [`geometry`] — the data: point clouds, triangle meshes, tags, cross-section curves (mm).
//! 2. [`units`] — millimetres everywhere; recognising scans that were saved in metres.
//! 3. [`spline`] — parametric C² cubic splines (2D and 3D) with arc length and its inverse.
//! 4. [`section`] — the 2D cross-section method: bake a thickness profile, apply it to a
//!    deformed section, compare; curves from scanned section pictures.
//! 5. [`contact`] — the contact patch of an estimate on a flat obstacle: plane, net and gross
//!    area in a tolerance band and in the real-contact band, clearance, print comparison.
//!
//! Later stages (frame fit, chart, bake, apply, compare, contact) are added as modules in that
//! order. This crate does no file I/O and no printing: see `treadmap-io` and the `treadmap`
//! binary.

pub mod contact;
pub mod geometry;
pub mod section;
pub mod spline;
pub mod units;

pub use geometry::{
    Bounds, Curve2, Point, PointCloud, ScalarField, ScalarType, Tag, TagSet, TagSetError,
    TriangleMesh, Vector,
};
