//! Signed cloud-to-mesh distances: every estimate point gets the signed distance to its exact
//! closest point on the measured mesh, or the reason it has none.

use crate::geometry::Point;
use crate::spatial::MeshSurface;
use rayon::prelude::*;
use serde::Serialize;

/// One estimate point's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DistanceSample {
    /// Signed distance (mm): positive outside the measured surface.
    Compared(f64),
    /// No measured surface within the maximum distance.
    BeyondMaxDistance,
    /// The closest measured point is on the rim of the mesh or of a hole in it: the
    /// measurement ends there, so the distance would measure the hole, not the estimate.
    OnMeshBoundary,
}

impl DistanceSample {
    pub fn value(self) -> Option<f64> {
        match self {
            DistanceSample::Compared(d) => Some(d),
            _ => None,
        }
    }
}

/// How many points were left out, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ExclusionCounts {
    pub beyond_max_distance: usize,
    pub on_mesh_boundary: usize,
}

impl ExclusionCounts {
    pub fn of(samples: &[DistanceSample]) -> ExclusionCounts {
        let mut counts = ExclusionCounts::default();
        for s in samples {
            match s {
                DistanceSample::BeyondMaxDistance => counts.beyond_max_distance += 1,
                DistanceSample::OnMeshBoundary => counts.on_mesh_boundary += 1,
                DistanceSample::Compared(_) => {}
            }
        }
        counts
    }

    pub fn total(&self) -> usize {
        self.beyond_max_distance + self.on_mesh_boundary
    }
}

/// Signed distances of `points` (in the mesh's frame) to `surface`, in parallel.
/// `max_distance` (mm) is inclusive; use `f64::INFINITY` for no limit.
pub fn signed_distances(
    surface: &MeshSurface,
    points: &[Point],
    max_distance: f64,
) -> Vec<DistanceSample> {
    surface
        .project_all(points, max_distance)
        .into_par_iter()
        .map(|projection| match projection {
            None => DistanceSample::BeyondMaxDistance,
            Some(p) if p.on_boundary => DistanceSample::OnMeshBoundary,
            Some(p) => DistanceSample::Compared(p.signed_distance),
        })
        .collect()
}
