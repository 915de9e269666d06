//! treadmap: estimate the deformed outer tread of a loaded tyre from a measurement of its
//! inner surface.
//!
//! The modules follow the pipeline:
//!
//! 1. [`geometry`] — the data: point clouds, triangle meshes, tags, cross-section curves (mm).
//! 2. [`units`] — millimetres everywhere; recognising scans that were saved in metres.
//! 3. [`frame`], [`chart`], [`bake`], [`scan`] — the wheel frame from the tags, the (u, v)
//!    chart on the inner surface, the baked tread thickness map, inner/outer split of a scan.
//!
//! Later stages (frame fit, chart, bake, apply, compare, contact) are added as modules in that
//! order. This crate does no file I/O and no printing: see `treadmap-io` and the `treadmap`
//! binary.

pub mod bake;
pub mod chart;
pub mod frame;
pub mod geometry;
pub mod scan;
pub mod units;

pub use geometry::{
    Bounds, Curve2, Point, PointCloud, ScalarField, ScalarType, Tag, TagSet, TagSetError,
    TriangleMesh, Vector,
};
