//! The tread thickness map of a reference (SPEC §2, "Bake"): for every chart node, the
//! distance along its normal from the inner to the outer surface.

mod baker;
mod denoise;
mod holes;
mod map;
pub mod raycast;
mod scan_surface;
#[cfg(test)]
pub(crate) mod tests;

pub use baker::{
    BakeError, BakeInput, BakeInputRole, BakeParams, BakeResult, DEFAULT_MAX_THICKNESS_FRACTION,
    MAX_STORED_SURFACE_SMOOTHING_MM, bake, map_stats,
};
pub use denoise::{DENOISE_RADIUS_MM, DenoiseSummary, NodeField, denoise_map, denoise_scattered};
pub use holes::fill_holes;
pub use map::{
    CellStatus, MAP_FORMAT_NAME, MAP_FORMAT_VERSION, MapInfo, MapStats, SourceFile, ThicknessMap,
};
pub use raycast::{RayHit, RayMesh, RayMeshError};
pub use scan_surface::{
    OFFSET_SMOOTHING_U_MM, OFFSET_SMOOTHING_V_MM, ScanSurfaceOffsets, scan_surface_offsets,
};
