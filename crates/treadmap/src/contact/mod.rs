//! The contact patch: where the estimated tread meets a flat obstacle (plate, ground), its
//! area and shape as an ink print would show them, and the clearance around it.
//!
//! Two bands are measured side by side. The *tolerance band* (default 2 mm, the paper's
//! choice) counts every part of the surface within that distance of the obstacle; it
//! over-counts the rubber really touching, by the tread that is still lifting off within the
//! band (tens of mm at the leading and trailing edges, where the tyre meets the plate almost
//! tangentially). The *real contact* band follows the estimate's own uncertainty instead:
//! 2σ, with σ the RMS of the estimate beyond the obstacle, which is pure estimation error
//! since rubber cannot enter a rigid obstacle (or a σ the user knows). For an estimate
//! without compression the real contact is what reaches the obstacle on the top face of the
//! tread (see `top_face`).

pub mod analytic;
mod error;
mod footprint;
mod frame;
mod lift_off;
mod plane;
mod print;
mod raster;
mod top_face;
mod triangulate;

pub use error::{ContactError, PrintError};
pub use footprint::{
    Footprint, OUTLINE_MIN_REGION_FRACTION, contact_mask, convex_hull, footprint_of_mask,
    inside_convex, label_regions, measure_footprint, polygon_area,
};
pub use frame::{AxesSource, PlaneFrame};
pub use lift_off::{LiftOff, TREAD_TOP_CELL_MM, TREAD_TOP_MAX_SLOPE, measure_lift_off};
pub use plane::{
    MAX_BEYOND_FRACTION, PRESSED_FLAT_RMS_MM, Penetration, Plane, PlaneFit, SideCounts,
    fit_contact_plane, level_found_plane_by_area, orient_given_plane, penetration_rms,
    plane_of_pressed_vertices,
};
pub use print::{
    MIN_PRINT_CONTRAST, PRINT_SPECK_MM2, PrintComparison, PrintMask, PrintScan, compare_print,
    threshold_print,
};
pub use raster::{
    ClearanceRaster, MAX_RASTER_CELLS, Rect, clipped_projected_area, rasterize, usable_resolution,
};
pub use top_face::{TOP_FACE_RADIUS_MM, TopFace, top_face_contact};
pub use triangulate::{MAX_EDGE_FACTOR, triangulate_in_plane};

use crate::apply::COMPRESSION_FIELD;
use crate::geometry::{TriangleMesh, Vector};
use rayon::prelude::*;

/// The paper's band (mm).
pub const DEFAULT_TOLERANCE_MM: f64 = 2.0;
/// Raster cell for areas (mm): boundary sampling error well under 0.1 % of a tyre patch.
pub const DEFAULT_RESOLUTION_MM: f64 = 0.25;
/// The real-contact band is this many σ of the estimate's error at the contact: a point of
/// rubber truly touching lies within it with 97.7 % probability.
pub const REAL_BAND_SIGMAS: f64 = 2.0;
/// Narrowest real-contact band (mm): the roughness of rubber and plate, and well above the
/// rounding of single-precision coordinates a metre from the origin (6e-5 mm).
pub const MIN_REAL_BAND_MM: f64 = 0.01;
/// Fewest vertices beyond the obstacle for σ to be estimated from them.
pub const MIN_SIGMA_SAMPLES: usize = 10;
/// Margin of the raster around the tolerance-band contact: at least this (mm) …
const MIN_MARGIN_MM: f64 = 10.0;
/// … or this fraction of the contact's larger extent.
const MARGIN_FRACTION: f64 = 0.15;
/// Steps of the area-by-band table (mm), and most entries.
const BAND_TABLE_STEP_MM: f64 = 0.1;
const BAND_TABLE_MAX_ENTRIES: usize = 50;

/// What to measure and how.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactOptions {
    /// The obstacle, in the estimate's frame, either orientation; `None`: find it.
    pub plane: Option<Plane>,
    /// The wheel's axle in the estimate's frame, when the obstacle is known to be parallel to
    /// it (no camber): a found plane is then kept parallel to it. Not used with `plane`.
    pub parallel_to_axle: Option<Vector>,
    /// The tolerance band (mm).
    pub tolerance_mm: f64,
    /// The estimate's uncertainty at the contact (mm, 1σ); `None`: estimate it.
    pub sigma_mm: Option<f64>,
    /// The estimate carries no compression of the rubber (every `treadmap apply` method
    /// offsets the liner by the unloaded thickness): rubber that touched the obstacle lies at
    /// or beyond it, by its compression, so what is beyond is not estimation error, and the
    /// real contact is the part at or beyond the obstacle that lies on the top face of the
    /// tread (not the rounded edges and wall tops beyond it, which a pressed lug takes back
    /// with it; see [`top_face_contact`]).
    ///
    /// An estimate pressed onto its obstacle by `treadmap apply --obstacle` is one too: its
    /// `compression` vertex field says how far each vertex was stopped short, and the
    /// contact takes it back out (each vertex's clearance less its compression) before the
    /// top face is found, since the pressing flattens the rounded edges onto the obstacle
    /// with the face. Unless one is given, the plane is then the one its pressed vertices lie
    /// on, when they lie on one (see [`plane_of_pressed_vertices`]).
    pub uncompressed: bool,
    /// Raster cell (mm).
    pub resolution_mm: f64,
}

impl Default for ContactOptions {
    fn default() -> Self {
        ContactOptions {
            plane: None,
            parallel_to_axle: None,
            tolerance_mm: DEFAULT_TOLERANCE_MM,
            sigma_mm: None,
            uncompressed: false,
            resolution_mm: DEFAULT_RESOLUTION_MM,
        }
    }
}

/// Where the real-contact band's σ came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaSource {
    /// Given by the user.
    Given,
    /// RMS of the estimate beyond the obstacle (within the tolerance).
    Penetration,
    /// Too few vertices beyond the obstacle to estimate it: the band is the minimum.
    TooFewSamples,
    /// The estimate carries no compression: real contact is what reaches the obstacle
    /// (the minimum band) on the top face; σ is the estimate's roughness there.
    Uncompressed,
}

/// The estimate's uncertainty at the contact and the real-contact band it gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uncertainty {
    pub sigma_mm: f64,
    pub source: SigmaSource,
    /// Vertices σ was estimated from.
    pub samples: usize,
    pub band_mm: f64,
}

/// Net area within one band.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BandArea {
    pub band_mm: f64,
    pub net_area_mm2: f64,
}

/// Everything measured about the contact.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactPatch {
    pub plane_fit: PlaneFit,
    /// The estimate had no faces and was triangulated in the plane.
    pub triangulated: bool,
    pub faces: usize,
    /// Clearance of every vertex (signed distance to the oriented plane, mm).
    pub clearance: Vec<f64>,
    pub raster: ClearanceRaster,
    pub tolerance_band: Footprint,
    /// `None` when nothing lies within the real-contact band.
    pub real_contact: Option<Footprint>,
    /// The raster cells of the real contact (row-major, as the raster).
    pub real_contact_mask: Vec<bool>,
    /// For an uncompressed estimate: the top face the real contact was kept to.
    pub top_face: Option<TopFaceSummary>,
    /// For an uncompressed estimate, per raster cell: the clearance with the pressed lugs
    /// taken back (0 on the top face in contact, the height above the top face on the
    /// rounded edges and wall tops beyond the obstacle, the clearance elsewhere) — what an
    /// ink print would show.
    pub pressed_clearance: Option<Vec<f32>>,
    pub uncertainty: Uncertainty,
    /// Net area against band, in steps up to the tolerance: how much the band choice matters.
    pub area_by_band: Vec<BandArea>,
    /// Lift-off of the tread top inside the real contact's outline.
    pub lift_off: Option<LiftOff>,
    /// Vertices within the tolerance band and within the real-contact band.
    pub tolerance_vertices: usize,
    pub real_contact_vertices: usize,
}

/// How the real contact of an uncompressed estimate was kept to the top face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TopFaceSummary {
    /// Largest height above the local top face counted as contact (mm).
    pub window_mm: f64,
    /// Area beyond the obstacle left out: rounded edges, wall tops, and faces whose plane
    /// lies short of the obstacle (mm²).
    pub fringe_area_mm2: f64,
    /// For an estimate pressed onto its obstacle (a `compression` field): the vertices whose
    /// compression was taken back out before the top face was found.
    pub compression_taken_back: Option<usize>,
}

/// Measures the contact patch of an estimated tread (mesh, or point cloud without faces) on
/// a flat obstacle. Millimetres, in the estimate's frame.
pub fn measure_contact(
    estimate: &TriangleMesh,
    options: &ContactOptions,
) -> Result<ContactPatch, ContactError> {
    let positions = estimate.positions();
    if positions.len() < 3 {
        return Err(ContactError::TooFewPoints {
            points: positions.len(),
        });
    }
    let tolerance = options.tolerance_mm;
    // An estimate pressed onto its obstacle, to be measured as an uncompressed one.
    let taken_back = options
        .uncompressed
        .then(|| estimate.vertices.field(COMPRESSION_FIELD))
        .flatten();
    let pressed_plane = match (options.plane, taken_back) {
        (None, Some(compression)) => {
            plane_of_pressed_vertices(positions, &compression.values, tolerance)
        }
        _ => None,
    };
    let plane_fit = match (options.plane, pressed_plane) {
        (_, Some(pressed)) => pressed?,
        (Some(plane), None) => orient_given_plane(positions, plane, tolerance)?,
        (None, None) => fit_contact_plane(
            positions,
            (!estimate.faces.is_empty())
                .then(|| plane::vertex_area_vectors(estimate))
                .as_deref(),
            tolerance,
            MIN_REAL_BAND_MM,
            options.parallel_to_axle.as_ref(),
        )?,
    };

    // A point cloud is triangulated in the plane; only the plane's normal matters for that,
    // so the level may still move afterwards.
    let triangulated = estimate.faces.is_empty();
    let owned;
    let mesh = if triangulated {
        let frame = PlaneFrame::with_any_axes(&plane_fit.plane, positions[0]);
        let faces = triangulate_in_plane(positions, &frame)?;
        owned = TriangleMesh::new(estimate.vertices.clone(), faces);
        &owned
    } else {
        estimate
    };
    let plane_fit = if plane_fit.searched() {
        level_found_plane_by_area(mesh, plane_fit, tolerance, MIN_REAL_BAND_MM)?
    } else {
        plane_fit
    };
    let plane = plane_fit.plane;
    // `max` takes a NaN compression (not reached) as 0.
    let clearance: Vec<f64> = positions
        .par_iter()
        .enumerate()
        .map(|(k, p)| plane.signed_distance(p) - taken_back.map_or(0.0, |c| c.values[k].max(0.0)))
        .collect();
    let compression_taken_back = taken_back.map(|c| c.values.iter().filter(|&&c| c > 0.0).count());

    let mut uncertainty = match options.sigma_mm {
        _ if options.uncompressed => Uncertainty {
            sigma_mm: 0.0,
            source: SigmaSource::Uncompressed,
            samples: 0,
            band_mm: MIN_REAL_BAND_MM,
        },
        Some(sigma) => Uncertainty {
            sigma_mm: sigma,
            source: SigmaSource::Given,
            samples: 0,
            band_mm: (REAL_BAND_SIGMAS * sigma).max(MIN_REAL_BAND_MM),
        },
        None => {
            let below = penetration_rms(positions, &plane, tolerance);
            let enough = below.count >= MIN_SIGMA_SAMPLES;
            let sigma = if enough { below.rms_mm } else { 0.0 };
            Uncertainty {
                sigma_mm: sigma,
                source: if enough {
                    SigmaSource::Penetration
                } else {
                    SigmaSource::TooFewSamples
                },
                samples: below.count,
                band_mm: (REAL_BAND_SIGMAS * sigma).max(MIN_REAL_BAND_MM),
            }
        }
    };

    let frame = PlaneFrame::following_tyre(&plane, mesh, &clearance, tolerance);
    let widest_band = tolerance.max(uncertainty.band_mm);
    let contact = Rect::around(
        positions
            .iter()
            .zip(&clearance)
            .filter(|(_, c)| **c <= widest_band)
            .map(|(p, _)| frame.plane_coordinates(p)),
    )
    .ok_or_else(|| nothing_near(&clearance, tolerance))?;
    let margin = MIN_MARGIN_MM.max(MARGIN_FRACTION * contact.width().max(contact.height()));
    let region = contact.grown(margin);
    let resolution = usable_resolution(&region, options.resolution_mm);
    let raster = rasterize(mesh, &clearance, &frame, &region, resolution);

    let tolerance_band =
        measure_footprint(&raster, tolerance).ok_or_else(|| nothing_near(&clearance, tolerance))?;
    let (real_contact_mask, top_face, pressed_clearance) = if options.uncompressed {
        let face = top_face_contact(&raster, uncertainty.band_mm);
        uncertainty.sigma_mm = face.sigma_mm;
        uncertainty.samples = face.samples;
        let band = uncertainty.band_mm as f32;
        let left_out = raster
            .clearance
            .iter()
            .zip(&face.mask)
            .filter(|&(&c, &touching)| c <= band && !touching)
            .count();
        let summary = TopFaceSummary {
            window_mm: face.window_mm,
            fringe_area_mm2: left_out as f64 * raster.cell_area(),
            compression_taken_back,
        };
        (face.mask, Some(summary), Some(face.pressed_clearance))
    } else {
        (contact_mask(&raster, uncertainty.band_mm), None, None)
    };
    let real_contact = footprint_of_mask(&raster, &real_contact_mask, uncertainty.band_mm);
    let area_by_band = area_by_band(&raster, tolerance);
    let lift_off = real_contact
        .as_ref()
        .and_then(|real| measure_lift_off(&raster, uncertainty.band_mm, &real.outline));
    let count_within = |band: f64| clearance.iter().filter(|&&c| c <= band).count();
    // A vertex is in real contact when it is within the band over a real-contact cell.
    let real_contact_vertices = positions
        .par_iter()
        .zip(&clearance)
        .filter(|(p, c)| {
            **c <= uncertainty.band_mm
                && raster
                    .cell_at(frame.plane_coordinates(p))
                    .is_some_and(|(col, row)| real_contact_mask[row * raster.cols + col])
        })
        .count();
    Ok(ContactPatch {
        plane_fit,
        triangulated,
        faces: mesh.faces.len(),
        tolerance_vertices: count_within(tolerance),
        real_contact_vertices,
        clearance,
        raster,
        tolerance_band,
        real_contact,
        real_contact_mask,
        top_face,
        pressed_clearance,
        uncertainty,
        area_by_band,
        lift_off,
    })
}

fn nothing_near(clearance: &[f64], tolerance: f64) -> ContactError {
    ContactError::NothingNearPlane {
        closest_mm: clearance.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
        tolerance_mm: tolerance,
    }
}

/// Net area (raster) within bands of 0.1 mm steps up to `tolerance`.
fn area_by_band(raster: &ClearanceRaster, tolerance: f64) -> Vec<BandArea> {
    let entries =
        ((tolerance / BAND_TABLE_STEP_MM).round() as usize).clamp(1, BAND_TABLE_MAX_ENTRIES);
    let step = tolerance / entries as f64;
    let mut counts = vec![0usize; entries + 1];
    for &c in &raster.clearance {
        let c = c as f64;
        if c <= tolerance {
            // A cell is within band j·step when ceil(c / step) ≤ j.
            let k = ((c / step).ceil().max(0.0) as usize).min(entries);
            counts[k] += 1;
        }
    }
    let mut total = 0;
    (0..=entries)
        .map(|k| {
            total += counts[k];
            BandArea {
                band_mm: k as f64 * step,
                net_area_mm2: total as f64 * raster.cell_area(),
            }
        })
        .skip(1)
        .collect()
}

#[cfg(test)]
mod tests;
