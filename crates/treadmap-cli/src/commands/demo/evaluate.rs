//! What the demo measures about one estimate: against the measured outside (ICP first, as the
//! paper did in CloudCompare), against the exact loaded surface (no alignment: the tags placed
//! the estimate), the other way round (every truth vertex to the estimate: what the estimate
//! misses, lug walls apart), and its contact patch on a plate against the truth and an ink
//! print of the truth.

use super::settings::{DemoSettings, targets};
use super::timing::{Stage, StageTimes};
use anyhow::{Context, Result, anyhow, bail};
use nalgebra::Isometry3;
use treadmap::compare::{
    DistanceSample, DistanceStats, Histogram, IcpParams, rasterise_uv, register_point_to_plane,
    signed_distances,
};
use treadmap::contact::analytic::{PrintRendering, scan_footprint};
use treadmap::contact::{
    self, ContactOptions, ContactPatch, Plane, PrintMask, compare_print, contact_mask,
    threshold_print,
};
use treadmap::spatial::{MeshSurface, MeshTopology, Orientation};
use treadmap::{Point, TriangleMesh};
use treadmap_io::image::{ColourScale, Heatmap, RgbImage, encode_png, render_heatmap};
use treadmap_synth::generate::Case;
use treadmap_synth::obstacle::ObstacleDescription;

/// Coverage counts only truth vertices whose closest estimate point is at least this far
/// (mm) inside the estimate's rim: nearer the rim the closest point may be the rim's
/// neighbourhood rather than the surface over the truth vertex.
const COVERAGE_EDGE_MARGIN_MM: f64 = 5.0;
/// `surface_class` of lug walls in `outer_truth` (0 base, 1 top, 2 wall).
const WALL_CLASS: f64 = 2.0;

/// The surfaces a case's estimates are measured against, built once for all methods.
pub struct CaseSurfaces {
    pub measured: MeshSurface,
    pub truth: MeshSurface,
    /// Indices into `truth_all` of the vertices on lug walls (drafted walls and rounded
    /// edges).
    pub truth_walls: Vec<usize>,
    pub truth_all: Vec<Point>,
}

impl CaseSurfaces {
    pub fn new(case: &Case) -> Result<CaseSurfaces> {
        let (measured, truth) = rayon::join(
            || MeshSurface::new(&case.outer_measured, Orientation::AsWound),
            || MeshSurface::new(&case.outer_truth, Orientation::AsWound),
        );
        let measured = measured.map_err(|e| anyhow!("outer_measured: {e}"))?;
        let truth = truth.map_err(|e| anyhow!("outer_truth: {e}"))?;
        let positions = case.outer_truth.positions();
        let truth_walls = match case.outer_truth.vertices.field("surface_class") {
            Some(class) => (0..positions.len())
                .filter(|&i| class.values[i] == WALL_CLASS)
                .collect(),
            None => Vec::new(),
        };
        Ok(CaseSurfaces {
            measured,
            truth,
            truth_walls,
            truth_all: positions.to_vec(),
        })
    }
}

/// The alignment ICP found to the measured outside.
#[derive(Clone, Debug)]
pub struct IcpSummary {
    pub rms_mm: f64,
    pub iterations: usize,
    pub converged: bool,
    pub rotation_deg: f64,
    pub translation_mm: f64,
}

#[derive(Clone, Debug)]
pub struct AgainstMeasured {
    pub icp: IcpSummary,
    pub stats: DistanceStats,
    /// Per estimate vertex (NaN where excluded), after ICP.
    pub distances: Vec<f64>,
}

/// Truth vertices to the estimate: the part of the error a one-sided distance cannot see
/// (a lug wall the estimate smooths over is far from the estimate, not the other way).
#[derive(Clone, Debug)]
pub struct Coverage {
    pub all: Option<DistanceStats>,
    pub walls: Option<DistanceStats>,
}

/// The contact patch of an estimate (or of the truth) on the plate.
#[derive(Clone, Debug)]
pub struct ContactFigures {
    /// Real contact net area (mm²): the 2σ band, or for an estimate without compression the
    /// top faces at or beyond the plate; 0 when nothing is that close.
    pub real_area_mm2: f64,
    /// Area inside the real contact's outline where the estimate has no surface (mm²), and
    /// the real contact with it filled from the holes' rims (mm²): the estimate of the whole
    /// patch the contact figure is held against the truth with.
    pub unmeasured_area_mm2: f64,
    pub real_area_with_holes_mm2: f64,
    pub band_area_mm2: f64,
    pub band_mm: f64,
    pub real_band_mm: f64,
    pub length_mm: f64,
    pub width_mm: f64,
    /// The truth's net area this is held against: the true contact over the camera's view
    /// (estimates), or the whole patch (`truth.json`, for the truth's own contact).
    pub truth_area_mm2: f64,
    /// The whole patch's net area (`truth.json`).
    pub truth_patch_area_mm2: f64,
    /// The true surface's net area in the same tolerance band (mm²): what an estimate's band
    /// is held against, the same definition on both sides.
    pub truth_band_area_mm2: f64,
    /// IoU with the print of the true contact (after aligning the print).
    pub print_iou: Option<f64>,
    pub footprint_png: Vec<u8>,
}

impl ContactFigures {
    /// Relative error of the real contact against `truth.json`'s net area: what `contact`
    /// reports as the rubber touching (for apply's estimates, measured as uncompressed, the
    /// top faces at or beyond the plate), held against the contact the target names.
    /// The holes in the estimate inside its outline (where the camera's cloud had no points)
    /// are filled from their rims, as `contact` reports beside the measured net area.
    pub fn area_error(&self) -> f64 {
        (self.real_area_with_holes_mm2 - self.truth_patch_area_mm2) / self.truth_patch_area_mm2
    }

    /// The same for the measured real contact alone (holes counted as no contact).
    pub fn measured_area_error(&self) -> f64 {
        (self.real_area_mm2 - self.truth_patch_area_mm2) / self.truth_patch_area_mm2
    }

    /// Relative error of the net area in the tolerance band (the paper's 2 mm) against the
    /// true surface's in the same band: the same definition on both sides, which counts the
    /// tread still lifting off within the band as well as the contact.
    pub fn band_area_error(&self) -> f64 {
        (self.band_area_mm2 - self.truth_band_area_mm2) / self.truth_band_area_mm2
    }

    /// Relative error of the real contact against the true contact over the camera's view
    /// (the part of a long patch the estimate can see).
    pub fn real_area_error(&self) -> f64 {
        (self.real_area_with_holes_mm2 - self.truth_area_mm2) / self.truth_area_mm2
    }
}

/// Everything measured about one estimate.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// `Err` when ICP or the distances failed (no overlap): reported, not fatal.
    pub measured: Result<AgainstMeasured, String>,
    pub truth: DistanceStats,
    /// Per estimate vertex (NaN where excluded).
    pub truth_samples: Vec<DistanceSample>,
    pub coverage: Coverage,
    pub histogram: Histogram,
    pub heat_map_png: Vec<u8>,
    /// On a plate: the contact patch, or why it could not be measured (reported, not fatal:
    /// the estimate's other figures stand).
    pub contact: Option<Result<ContactFigures, String>>,
}

/// The plate's plane in the camera frame, when the case is a plate.
pub fn plate_plane(case: &Case) -> Option<[f64; 4]> {
    match &case.truth.obstacle_camera {
        Some(ObstacleDescription::Plate { plane }) => Some(*plane),
        _ => None,
    }
}

/// Compares `estimate` (camera frame) with the measured outside, after ICP.
pub fn against_measured(
    surfaces: &CaseSurfaces,
    estimate: &[Point],
    settings: &DemoSettings,
) -> Result<AgainstMeasured> {
    let params = IcpParams {
        max_correspondence_mm: settings.measured_max_distance_mm,
        max_points: settings.icp_max_points,
        ..IcpParams::default()
    };
    let icp = register_point_to_plane(
        &surfaces.measured,
        estimate,
        &Isometry3::identity(),
        &params,
    )?;
    let moved: Vec<Point> = estimate
        .iter()
        .map(|p| icp.measured_from_estimate * p)
        .collect();
    let samples = signed_distances(
        &surfaces.measured,
        &moved,
        settings.measured_max_distance_mm,
    );
    let stats = DistanceStats::of(&samples, targets::WITHIN_MM)
        .context("no estimate vertex is near the measured outside")?;
    Ok(AgainstMeasured {
        icp: IcpSummary {
            rms_mm: icp.evaluation.inlier_rms_mm,
            iterations: icp.iterations,
            converged: icp.converged,
            rotation_deg: icp.measured_from_estimate.rotation.angle().to_degrees(),
            translation_mm: icp.measured_from_estimate.translation.vector.norm(),
        },
        stats,
        distances: samples
            .iter()
            .map(|s| s.value().unwrap_or(f64::NAN))
            .collect(),
    })
}

/// The heat map of per-vertex `values` over the estimate's chart.
pub fn heat_map(
    estimate: &TriangleMesh,
    values: &[f64],
    title: String,
    half_range: f64,
) -> Result<RgbImage> {
    let (Some(u), Some(v)) = (estimate.vertices.field("u"), estimate.vertices.field("v")) else {
        bail!("the estimate has no `u`, `v` fields");
    };
    let raster = rasterise_uv(&u.values, &v.values, values, &estimate.faces, None)
        .context("the estimate's chart holds no finite values")?;
    Ok(render_heatmap(&Heatmap {
        values: &raster.values,
        cols: raster.cols,
        rows: raster.rows,
        x_range: raster.u_range,
        y_range: raster.v_range,
        title,
        x_label: "u along the centreline (mm)".into(),
        y_label: "v (mm)".into(),
        value_label: "error (mm)".into(),
        value_range: Some((-half_range, half_range)),
        colours: ColourScale::Diverging,
        scale_bar: true,
    })?)
}

/// Measures one estimate of `case` (camera frame, with `u`, `v` fields), adding the time of
/// each part to its stage.
pub fn evaluate(
    case: &Case,
    surfaces: &CaseSurfaces,
    estimate: &TriangleMesh,
    label: &str,
    truth_contact: Option<&TruthContact>,
    settings: &DemoSettings,
    times: &mut StageTimes,
) -> Result<Evaluation> {
    let points = estimate.positions();
    let measured = times
        .time(Stage::CompareMeasured, || {
            against_measured(surfaces, points, settings)
        })
        .map_err(|e| format!("{e:#}"));
    let (truth_samples, coverage) = times.time(Stage::CompareTruth, || {
        rayon::join(
            || signed_distances(&surfaces.truth, points, settings.truth_max_distance_mm),
            || coverage(surfaces, estimate, settings),
        )
    });
    let coverage = coverage?;
    let truth = DistanceStats::of(&truth_samples, targets::WITHIN_MM)
        .context("no estimate vertex lies over the true surface")?;
    let values: Vec<f64> = truth_samples.iter().filter_map(|s| s.value()).collect();
    let histogram = Histogram::symmetric(
        &values,
        2.0 * settings.colour_half_range_mm,
        settings.histogram_bins,
    );
    let per_vertex: Vec<f64> = truth_samples
        .iter()
        .map(|s| s.value().unwrap_or(f64::NAN))
        .collect();
    let heat_map_png = times.time(Stage::Pictures, || -> Result<Vec<u8>> {
        let picture = heat_map(
            estimate,
            &per_vertex,
            format!(
                "{} · {label}: error against the truth, RMS {:.2} mm",
                case.scenario, truth.rms_mm
            ),
            settings.colour_half_range_mm,
        )?;
        Ok(encode_png(&picture))
    })?;
    let contact = truth_contact.map(|truth_contact| {
        times
            .time(Stage::Contact, || {
                estimate_contact(estimate, truth_contact, settings)
            })
            .map_err(|e| format!("{e:#}"))
    });
    Ok(Evaluation {
        measured,
        truth,
        truth_samples,
        coverage,
        histogram,
        heat_map_png,
        contact,
    })
}

/// Every truth vertex under the estimate to the estimate: the truth vertices whose closest
/// estimate point is within the coverage distance and well inside the estimate's rim.
fn coverage(
    surfaces: &CaseSurfaces,
    estimate: &TriangleMesh,
    settings: &DemoSettings,
) -> Result<Coverage> {
    if estimate.faces.is_empty() {
        return Ok(Coverage {
            all: None,
            walls: None,
        });
    }
    let surface = MeshSurface::new(estimate, Orientation::AsWound)
        .map_err(|e| anyhow!("the estimate as a surface: {e}"))?;
    let interior = interior_faces(estimate, COVERAGE_EDGE_MARGIN_MM);
    let samples = |points: &[Point]| -> Vec<DistanceSample> {
        surface
            .project_all(points, settings.coverage_max_distance_mm)
            .into_iter()
            .map(|p| match p {
                None => DistanceSample::BeyondMaxDistance,
                Some(p) if p.on_boundary || !interior[p.face as usize] => {
                    DistanceSample::OnMeshBoundary
                }
                Some(p) => DistanceSample::Compared(p.signed_distance),
            })
            .collect()
    };
    let all = samples(&surfaces.truth_all);
    let walls: Vec<DistanceSample> = surfaces.truth_walls.iter().map(|&i| all[i]).collect();
    Ok(Coverage {
        all: DistanceStats::of(&all, targets::WITHIN_MM),
        walls: DistanceStats::of(&walls, targets::WITHIN_MM),
    })
}

/// Faces of `mesh` farther than about `margin_mm` (in rings of faces of the median edge
/// length) from its rim and the rims of its holes.
fn interior_faces(mesh: &TriangleMesh, margin_mm: f64) -> Vec<bool> {
    let topology = MeshTopology::new(mesh);
    let positions = mesh.positions();
    let mut edges: Vec<f64> = mesh
        .faces
        .iter()
        .map(|f| (positions[f[1] as usize] - positions[f[0] as usize]).norm())
        .collect();
    let rings = if edges.is_empty() {
        0
    } else {
        let middle = edges.len() / 2;
        let median = *edges.select_nth_unstable_by(middle, f64::total_cmp).1;
        (margin_mm / median.max(f64::EPSILON)).ceil() as usize
    };
    // Breadth-first from the faces that touch the rim, `rings` steps across edges.
    let mut ring: Vec<Option<usize>> = mesh
        .faces
        .iter()
        .map(|f| {
            f.iter()
                .any(|&i| topology.is_boundary_vertex(i as usize))
                .then_some(0)
        })
        .collect();
    let mut front: Vec<usize> = (0..mesh.faces.len())
        .filter(|&f| ring[f].is_some())
        .collect();
    for step in 1..=rings {
        let mut next = Vec::new();
        for &face in &front {
            for k in 0..3 {
                if let Some(n) = topology.neighbour(face, k)
                    && ring[n].is_none()
                {
                    ring[n] = Some(step);
                    next.push(n);
                }
            }
        }
        front = next;
    }
    ring.iter().map(Option::is_none).collect()
}

/// The truth's own contact on the plate: what the estimates' footprints are held against,
/// and the ink print they are compared with.
pub struct TruthContact {
    pub figures: ContactFigures,
    pub print: PrintMask,
    pub print_png: Vec<u8>,
    pub rendering: PrintRendering,
}

/// Measures the true surface's contact with the known plate and renders its print.
pub fn truth_contact(case: &Case, settings: &DemoSettings) -> Result<Option<TruthContact>> {
    let Some(plane) = plate_plane(case) else {
        return Ok(None);
    };
    let patch = contact::measure_contact(
        &case.outer_truth,
        &ContactOptions {
            plane: Plane::from_coefficients(plane),
            tolerance_mm: settings.contact_tolerance_mm,
            ..ContactOptions::default()
        },
    )
    .context("contact of the true surface")?;
    let mask = &patch.real_contact_mask;
    let rendering = PrintRendering {
        dpi: settings.print_dpi,
        seed: settings.seed,
        ..PrintRendering::default()
    };
    let scan = scan_footprint(&patch.raster, mask, &rendering);
    let print = threshold_print(&scan, rendering.dpi).context("the rendered print")?;
    let picture = RgbImage::from_luminance(scan.width, scan.height, &scan.luminance);
    let figures = figures(&patch, case.truth.contact.net_area_mm2, None)?;
    Ok(Some(TruthContact {
        figures,
        print,
        print_png: encode_png(&picture),
        rendering,
    }))
}

fn figures(patch: &ContactPatch, truth_area: f64, iou: Option<f64>) -> Result<ContactFigures> {
    let picture = crate::commands::contact::footprint_picture(patch, None)?;
    let real = patch.real_contact.as_ref();
    Ok(ContactFigures {
        real_area_mm2: real.map_or(0.0, |r| r.net_area_mm2),
        unmeasured_area_mm2: real.map_or(0.0, |r| r.unmeasured_area_mm2),
        real_area_with_holes_mm2: real.map_or(0.0, |r| r.net_area_mm2 + r.unmeasured_contact_mm2),
        band_area_mm2: patch.tolerance_band.net_area_mm2,
        band_mm: patch.tolerance_band.band_mm,
        real_band_mm: patch.uncertainty.band_mm,
        length_mm: real.map_or(0.0, |r| r.length_mm),
        width_mm: real.map_or(0.0, |r| r.width_mm),
        truth_area_mm2: truth_area,
        truth_patch_area_mm2: truth_area,
        truth_band_area_mm2: patch.tolerance_band.net_area_mm2,
        print_iou: iou,
        footprint_png: encode_png(&picture),
    })
}

/// The estimate's contact patch (on the plane of its nodes pressed onto the plate, or without
/// an obstacle the plane found in it, as a user would), its print IoU.
fn estimate_contact(
    estimate: &TriangleMesh,
    truth: &TruthContact,
    settings: &DemoSettings,
) -> Result<ContactFigures> {
    // apply's estimates model no compression of the rubber (what an obstacle pressed is taken
    // back): what touched lies at or beyond the plate.
    let patch = contact::measure_contact(
        estimate,
        &ContactOptions {
            tolerance_mm: settings.contact_tolerance_mm,
            uncompressed: true,
            ..ContactOptions::default()
        },
    )
    .context("contact patch")?;
    let band = contact_mask(&patch.raster, patch.tolerance_band.band_mm);
    let iou = compare_print(&truth.print, &patch.raster, &patch.real_contact_mask, &band)
        .ok()
        .map(|c| c.iou);
    // Held against the true contact over the camera's view (the truth mesh covers the view;
    // `truth.json` the whole patch, which a long patch overruns).
    let mut f = figures(&patch, truth.figures.real_area_mm2, iou)?;
    f.truth_patch_area_mm2 = truth.figures.truth_patch_area_mm2;
    f.truth_band_area_mm2 = truth.figures.band_area_mm2;
    Ok(f)
}
