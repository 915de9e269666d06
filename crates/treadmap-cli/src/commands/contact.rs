//! `treadmap contact`: the contact patch of an estimated tread on a flat obstacle — plane,
//! net and gross area, void ratio, length, width, centroid, lift-off, in the tolerance band
//! and in the real-contact band — as JSON, a footprint picture and a comparison with a
//! scanned ink print.

use super::positive;
use crate::paths::ensure_not_input;
use crate::report::{self, report};
use anyhow::{Context, Result, bail};
use clap::Args;
use nalgebra::Vector3;
use serde::Serialize;
use std::path::{Path, PathBuf};
use treadmap::contact::{
    self, ClearanceRaster, ContactOptions, ContactPatch, Footprint, Plane, PrintComparison,
    PrintMask,
};
use treadmap::geometry::pose_from_rows;
use treadmap::{ScalarField, ScalarType};
use treadmap_io::image::{ColourScale, Heatmap, RgbImage, render_heatmap};

#[derive(Args)]
pub struct ContactArgs {
    /// The estimated outer tread (PLY/OBJ/STL mesh, or a point cloud in any scan format), mm.
    #[arg(long)]
    estimate: PathBuf,
    /// Report to write (JSON); `-` for standard output, the report lines then on standard
    /// error.
    #[arg(long)]
    json: PathBuf,
    /// The obstacle: `auto` (found in the estimate) or A,B,C,D for A·x + B·y + C·z + D = 0 in
    /// the estimate's frame, either orientation.
    #[arg(long, default_value = "auto", allow_hyphen_values = true, value_parser = parse_plane)]
    plane: PlaneArg,
    /// With `--plane auto`: the obstacle is parallel to the wheel's axle (a plate or the ground
    /// under a wheel without camber), which fixes the plane's tilt across the tread. The axle
    /// as X,Y,Z in the estimate's frame, or the JSON `treadmap apply --json` wrote for this
    /// estimate (its `wheel_from_camera`).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_axle)]
    axle: Option<AxleArg>,
    /// Surface within this distance of the obstacle counts as contact (mm; the paper's band).
    #[arg(long, default_value_t = contact::DEFAULT_TOLERANCE_MM, value_parser = positive)]
    tolerance: f64,
    /// The estimate's uncertainty at the contact (1σ, mm) for the real-contact band of 2σ, or
    /// `auto` to estimate it from the part of the estimate beyond the obstacle.
    #[arg(long, default_value = "auto", value_parser = parse_sigma)]
    sigma: SigmaArg,
    /// The estimate carries no compression of the rubber (treadmap apply's map, shell and
    /// constant estimates): real contact is the part at or beyond the obstacle on the top face
    /// of the tread, since rubber that touched lies beyond it by its compression while the
    /// rounded edges of a pressed lug move back with it. An estimate pressed onto its obstacle
    /// (`apply --obstacle`) has its `compression` taken back out first. Overrides --sigma.
    #[arg(long)]
    uncompressed: bool,
    /// Raster cell for areas and the clearance map (mm).
    #[arg(long, default_value_t = contact::DEFAULT_RESOLUTION_MM, value_parser = positive)]
    resolution: f64,
    /// Footprint picture to write (PNG): contact like an ink print, and the clearance map.
    #[arg(long)]
    image: Option<PathBuf>,
    /// Scale of the picture (mm per pixel); default: the finest round scale that fits.
    #[arg(long, value_parser = positive, requires = "image")]
    image_scale: Option<f64>,
    /// A scanned ink print (PNG) to compare with the estimated footprint.
    #[arg(long, requires = "print_dpi")]
    print: Option<PathBuf>,
    /// Resolution of the print scan (dots per inch).
    #[arg(long, value_parser = positive, requires = "print")]
    print_dpi: Option<f64>,
    /// The estimate again with per-vertex `clearance_mm` and `contact` (2 real contact,
    /// 1 tolerance band only, 0 none) fields, for CloudCompare or MeshLab.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug)]
enum PlaneArg {
    Auto,
    Given([f64; 4]),
}

#[derive(Clone, Debug)]
enum AxleArg {
    Given(Vector3<f64>),
    FromApply(PathBuf),
}

#[derive(Clone, Copy, Debug)]
enum SigmaArg {
    Auto,
    Given(f64),
}

fn parse_plane(s: &str) -> Result<PlaneArg, String> {
    if s.eq_ignore_ascii_case("auto") {
        return Ok(PlaneArg::Auto);
    }
    let values: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}` is not `auto` or four numbers A,B,C,D"))?;
    let coefficients: [f64; 4] = values
        .try_into()
        .map_err(|_| format!("`{s}` is not four numbers A,B,C,D"))?;
    Plane::from_coefficients(coefficients)
        .ok_or_else(|| format!("`{s}` has no normal (A, B, C must be finite and not all 0)"))?;
    Ok(PlaneArg::Given(coefficients))
}

fn parse_axle(s: &str) -> Result<AxleArg, String> {
    let numbers: Option<Vec<f64>> = s.split(',').map(|v| v.trim().parse().ok()).collect();
    match numbers {
        Some(v) if v.len() == 3 => {
            let axle = Vector3::new(v[0], v[1], v[2]);
            if axle.iter().all(|c| c.is_finite()) && axle.norm() > 0.0 {
                Ok(AxleArg::Given(axle / axle.norm()))
            } else {
                Err(format!("`{s}` is not a direction (finite, not all 0)"))
            }
        }
        _ if s.contains(',') => Err(format!(
            "`{s}` is not three numbers X,Y,Z or the JSON of treadmap apply --json"
        )),
        _ => Ok(AxleArg::FromApply(PathBuf::from(s))),
    }
}

/// The axle in the camera (estimate) frame from `apply --json`: the wheel frame's +z.
fn axle_from_apply_json(path: &Path) -> Result<Vector3<f64>> {
    let name = path.display();
    let text = std::fs::read_to_string(path).with_context(|| name.to_string())?;
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{name}: not JSON"))?;
    let rows: [[f64; 4]; 4] = serde_json::from_value(json["wheel_from_camera"].clone())
        .map_err(|_| {
            anyhow::anyhow!(
                "{name}: no `wheel_from_camera` (4 rows of 4 numbers); is this the JSON of treadmap apply --json?"
            )
        })?;
    let wheel_from_camera = pose_from_rows(&rows).ok_or_else(|| {
        anyhow::anyhow!(
            "{name}: `wheel_from_camera` is not a rigid transform (the rotation must be orthonormal, the last row 0 0 0 1)"
        )
    })?;
    Ok(wheel_from_camera.rotation.inverse() * Vector3::z())
}

fn parse_sigma(s: &str) -> Result<SigmaArg, String> {
    if s.eq_ignore_ascii_case("auto") {
        return Ok(SigmaArg::Auto);
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(SigmaArg::Given(v)),
        _ => Err(format!("`{s}` is not `auto` or a length ≥ 0 in mm")),
    }
}

/// One band's footprint in the report.
#[derive(Serialize)]
struct FootprintJson {
    band_mm: f64,
    net_area_mm2: f64,
    gross_area_mm2: f64,
    void_ratio: f64,
    length_mm: f64,
    width_mm: f64,
    /// On the plane, estimate frame (mm).
    centroid: [f64; 3],
    /// Chart coordinates of the centroid (mm), when the estimate has `u` and `v`.
    centroid_uv: Option<[f64; 2]>,
    u_range_mm: Option<[f64; 2]>,
    v_range_mm: Option<[f64; 2]>,
    /// Length and width in the chart (arc length on the inner surface), when known.
    length_u_mm: Option<f64>,
    width_v_mm: Option<f64>,
    contact_regions: usize,
    outline_regions: usize,
    /// Area inside the outline where the estimate has no surface (mm²).
    unmeasured_area_mm2: f64,
    /// The net area with those holes filled from their rims (each unmeasured cell as the
    /// nearest measured one): an estimate of the whole, beside the measured `net_area_mm2`.
    net_area_with_holes_mm2: f64,
}

impl FootprintJson {
    fn of(f: &Footprint) -> FootprintJson {
        FootprintJson {
            band_mm: f.band_mm,
            net_area_mm2: f.net_area_mm2,
            gross_area_mm2: f.gross_area_mm2,
            void_ratio: f.void_ratio,
            length_mm: f.length_mm,
            width_mm: f.width_mm,
            centroid: f.centroid.coords.into(),
            centroid_uv: f.centroid_uv,
            u_range_mm: f.u_range_mm,
            v_range_mm: f.v_range_mm,
            length_u_mm: f.u_range_mm.map(|[a, b]| b - a),
            width_v_mm: f.v_range_mm.map(|[a, b]| b - a),
            contact_regions: f.regions,
            outline_regions: f.outline_regions,
            unmeasured_area_mm2: f.unmeasured_area_mm2,
            net_area_with_holes_mm2: f.net_area_mm2 + f.unmeasured_contact_mm2,
        }
    }
}

#[derive(Serialize)]
struct PlaneFitJson {
    /// "auto" (found in the estimate), "given", or "pressed" (the plane an estimate of
    /// `apply --obstacle` was pressed onto, through its pressed vertices).
    source: &'static str,
    /// The pressed vertices the plane runs through ("pressed"), 0 otherwise.
    pressed_vertices: usize,
    inliers: usize,
    inlier_rms_mm: f64,
    beyond_fraction: f64,
    max_penetration_mm: f64,
    refinement_iterations: usize,
    /// The axle a found plane was kept parallel to (`--axle`), estimate frame.
    parallel_to_axle: Option<[f64; 3]>,
}

#[derive(Serialize)]
struct RealContactJson {
    sigma_mm: f64,
    sigma_source: contact::SigmaSource,
    sigma_samples: usize,
    band_sigmas: f64,
    /// Uncompressed estimates: the real contact is kept to the top face of the tread, up to
    /// this height above it (mm); what lies beyond the obstacle outside it (rounded edges, wall
    /// tops, and faces whose plane falls short of the obstacle) is left out (mm²).
    #[serde(skip_serializing_if = "Option::is_none")]
    top_face_window_mm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fringe_left_out_mm2: Option<f64>,
    /// An estimate pressed onto its obstacle (`apply --obstacle`): the vertices whose
    /// `compression` was taken back out before the top face was found.
    #[serde(skip_serializing_if = "Option::is_none")]
    compression_taken_back_vertices: Option<usize>,
    #[serde(flatten)]
    footprint: Option<FootprintJson>,
    vertices: usize,
}

#[derive(Serialize)]
struct LiftOffJson {
    max_mm: f64,
    at: [f64; 3],
    at_xy_mm: [f64; 2],
    lifted_area_mm2: f64,
}

#[derive(Serialize)]
struct RasterJson {
    resolution_mm: f64,
    cols: usize,
    rows: usize,
    /// Plane frame: origin and axes in the estimate's frame; x along u, y along v ("chart")
    /// or along the footprint's longest spread ("principal").
    origin: [f64; 3],
    x_axis: [f64; 3],
    y_axis: [f64; 3],
    axes: contact::AxesSource,
}

#[derive(Serialize)]
struct PrintJson {
    file: PathBuf,
    dpi: f64,
    recorded_dpi: Option<f64>,
    /// Ink of the footprint (stray ink left out).
    area_mm2: f64,
    /// Ink lying wholly away from the estimated footprint once aligned (smudges, labels):
    /// in neither the area nor the IoU.
    stray_ink_mm2: f64,
    stray_ink_regions: usize,
    /// Ink where the estimate has no surface (counted as not matched in the IoU).
    ink_without_estimate_mm2: f64,
    /// Against the real-contact footprint (the print was aligned to it).
    iou: f64,
    /// The same where the estimate has a surface (the ink over its holes left out).
    iou_where_measured: f64,
    /// Against the tolerance-band footprint, same alignment.
    iou_tolerance_band: f64,
    rotation_deg: f64,
    mirrored: bool,
    centroid_xy_mm: [f64; 2],
    threshold: f64,
    ink_is_dark: bool,
    contrast: f64,
}

#[derive(Serialize)]
struct Report {
    estimate: PathBuf,
    vertices: usize,
    faces: usize,
    triangulated: bool,
    /// [A, B, C, D], unit normal towards the tyre: the clearance is A·x + B·y + C·z + D.
    plane: [f64; 4],
    plane_fit: PlaneFitJson,
    tolerance_mm: f64,
    /// The tolerance band's footprint at the top level: the SPEC fields.
    #[serde(flatten)]
    tolerance_band: FootprintJson,
    tolerance_vertices: usize,
    real_contact: RealContactJson,
    area_by_band: Vec<contact::BandArea>,
    lift_off: Option<LiftOffJson>,
    raster: RasterJson,
    #[serde(skip_serializing_if = "Option::is_none")]
    print: Option<PrintJson>,
}

/// A print scan, read and thresholded.
struct LoadedPrint {
    path: PathBuf,
    dpi: f64,
    recorded_dpi: Option<f64>,
    mask: PrintMask,
}

pub fn run(args: ContactArgs) -> Result<()> {
    report::route_for_json(Some(&args.json));
    if let (PlaneArg::Given(_), Some(_)) = (&args.plane, &args.axle) {
        let mut command = ContactArgs::augment_args(clap::Command::new("treadmap contact"));
        command
            .error(
                clap::error::ErrorKind::ArgumentConflict,
                "--axle constrains the plane --plane auto finds; a given --plane A,B,C,D is used as it is",
            )
            .exit();
    }
    let apply_json = match &args.axle {
        Some(AxleArg::FromApply(path)) => Some(path.as_path()),
        _ => None,
    };
    let inputs: Vec<&Path> = [
        Some(args.estimate.as_path()),
        args.print.as_deref(),
        apply_json,
    ]
    .into_iter()
    .flatten()
    .collect();
    let outputs: Vec<&Path> = [
        Some(args.json.as_path()),
        args.image.as_deref(),
        args.out.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    for (i, output) in outputs.iter().enumerate() {
        ensure_not_input(output, &inputs)?;
        if outputs[..i].iter().any(|o| o == output) {
            bail!("{}: named for two outputs", output.display());
        }
        let dir = match output.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            bail!(
                "{}: directory {} does not exist",
                output.display(),
                dir.display()
            );
        }
    }

    let axle = match &args.axle {
        Some(AxleArg::Given(axle)) => Some(*axle),
        Some(AxleArg::FromApply(path)) => Some(axle_from_apply_json(path)?),
        None => None,
    };
    let scan = treadmap_io::read_scan(&args.estimate)?;
    let print = match (&args.print, args.print_dpi) {
        (Some(path), Some(dpi)) => {
            let image = treadmap_io::print::read_print(path)?;
            let mask = contact::threshold_print(&image.scan, dpi)
                .with_context(|| path.display().to_string())?;
            Some(LoadedPrint {
                path: path.clone(),
                dpi,
                recorded_dpi: image.recorded_dpi,
                mask,
            })
        }
        _ => None,
    };

    let options = ContactOptions {
        plane: match args.plane {
            PlaneArg::Auto => None,
            PlaneArg::Given(c) => Plane::from_coefficients(c),
        },
        parallel_to_axle: axle,
        tolerance_mm: args.tolerance,
        sigma_mm: match args.sigma {
            SigmaArg::Auto => None,
            SigmaArg::Given(s) => Some(s),
        },
        uncompressed: args.uncompressed,
        resolution_mm: args.resolution,
    };
    let patch = contact::measure_contact(&scan.mesh, &options)
        .with_context(|| args.estimate.display().to_string())?;

    let comparison = match &print {
        Some(p) => Some(compare(&patch, &p.mask).with_context(|| p.path.display().to_string())?),
        None => None,
    };
    let image = match &args.image {
        Some(_) => Some(footprint_picture(&patch, args.image_scale)?),
        None => None,
    };

    let report = report(
        &args,
        &scan.mesh,
        &patch,
        options.parallel_to_axle,
        print.as_ref().zip(comparison.as_ref()),
    );
    let json = serde_json::to_string_pretty(&report)? + "\n";

    // Every output is complete in memory before the first is written.
    if let (Some(path), Some(image)) = (&args.image, &image) {
        treadmap_io::image::write_png(path, image)?;
    }
    if let Some(path) = &args.out {
        write_annotated(path, &scan, &patch)?;
    }
    report::write_json(&args.json, json.as_bytes())?;

    print_summary(&args, &patch, &report);
    if let (Some(p), Some(c)) = (&print, &comparison) {
        warn_about_print(p, c, &patch);
    }
    if patch.raster.resolution_mm > args.resolution * (1.0 + 1e-9) {
        eprintln!(
            "warning: {}: the footprint is large; areas were counted at {:.3} mm cells instead of {} mm",
            args.estimate.display(),
            patch.raster.resolution_mm,
            args.resolution
        );
    }
    Ok(())
}

fn compare(patch: &ContactPatch, mask: &PrintMask) -> Result<PrintComparison> {
    let band = contact::contact_mask(&patch.raster, patch.tolerance_band.band_mm);
    Ok(contact::compare_print(
        mask,
        &patch.raster,
        &patch.real_contact_mask,
        &band,
    )?)
}

fn report(
    args: &ContactArgs,
    mesh: &treadmap::TriangleMesh,
    patch: &ContactPatch,
    axle: Option<Vector3<f64>>,
    print: Option<(&LoadedPrint, &PrintComparison)>,
) -> Report {
    let fit = &patch.plane_fit;
    let band = &patch.tolerance_band;
    let frame = &patch.raster.frame;
    Report {
        estimate: args.estimate.clone(),
        vertices: mesh.vertices.len(),
        faces: patch.faces,
        triangulated: patch.triangulated,
        plane: fit.plane.coefficients(),
        plane_fit: PlaneFitJson {
            source: match (fit.fitted, fit.pressed_vertices) {
                (false, _) => "given",
                (true, 0) => "auto",
                (true, _) => "pressed",
            },
            pressed_vertices: fit.pressed_vertices,
            inliers: fit.inliers,
            inlier_rms_mm: fit.inlier_rms_mm,
            beyond_fraction: fit.beyond_fraction,
            max_penetration_mm: fit.max_penetration_mm,
            refinement_iterations: fit.refinement_iterations,
            parallel_to_axle: fit.searched().then(|| axle.map(|a| a.into())).flatten(),
        },
        tolerance_mm: args.tolerance,
        tolerance_band: FootprintJson::of(band),
        tolerance_vertices: patch.tolerance_vertices,
        real_contact: RealContactJson {
            sigma_mm: patch.uncertainty.sigma_mm,
            sigma_source: patch.uncertainty.source,
            sigma_samples: patch.uncertainty.samples,
            band_sigmas: contact::REAL_BAND_SIGMAS,
            top_face_window_mm: patch.top_face.map(|t| t.window_mm),
            fringe_left_out_mm2: patch.top_face.map(|t| t.fringe_area_mm2),
            compression_taken_back_vertices: patch.top_face.and_then(|t| t.compression_taken_back),
            footprint: patch.real_contact.as_ref().map(FootprintJson::of),
            vertices: patch.real_contact_vertices,
        },
        area_by_band: patch.area_by_band.clone(),
        lift_off: patch.lift_off.as_ref().map(|l| LiftOffJson {
            max_mm: l.max_mm,
            at: l.at.coords.into(),
            at_xy_mm: l.at_xy,
            lifted_area_mm2: l.lifted_area_mm2,
        }),
        raster: RasterJson {
            resolution_mm: patch.raster.resolution_mm,
            cols: patch.raster.cols,
            rows: patch.raster.rows,
            origin: frame.origin.coords.into(),
            x_axis: frame.x_axis.into(),
            y_axis: frame.y_axis.into(),
            axes: frame.axes,
        },
        print: print.map(|(p, c)| PrintJson {
            file: p.path.clone(),
            dpi: p.dpi,
            recorded_dpi: p.recorded_dpi,
            area_mm2: c.area_mm2,
            stray_ink_mm2: c.stray_ink_mm2,
            stray_ink_regions: c.stray_ink_regions,
            ink_without_estimate_mm2: c.ink_without_estimate_mm2,
            iou: c.iou,
            iou_where_measured: c.iou_where_measured,
            iou_tolerance_band: c.iou_other,
            rotation_deg: c.rotation_deg,
            mirrored: c.mirrored,
            centroid_xy_mm: c.centroid_xy,
            threshold: p.mask.threshold,
            ink_is_dark: p.mask.ink_is_dark,
            contrast: p.mask.contrast,
        }),
    }
}

/// The estimate with `clearance_mm` and `contact` fields, in its own format.
fn write_annotated(path: &Path, scan: &treadmap_io::Scan, patch: &ContactPatch) -> Result<()> {
    let mut mesh = scan.mesh.clone();
    let real_band = patch.uncertainty.band_mm;
    let tolerance = patch.tolerance_band.band_mm;
    let raster = &patch.raster;
    mesh.vertices.set_field(ScalarField::new(
        "clearance_mm",
        ScalarType::F32,
        patch.clearance.clone(),
    ));
    let class = patch
        .clearance
        .iter()
        .zip(mesh.positions())
        .map(|(&c, p)| {
            let over_real = || {
                raster
                    .cell_at(raster.frame.plane_coordinates(p))
                    .is_some_and(|(col, row)| patch.real_contact_mask[row * raster.cols + col])
            };
            if c <= real_band && over_real() {
                2.0
            } else if c <= tolerance {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    mesh.vertices
        .set_field(ScalarField::new("contact", ScalarType::U8, class));
    let options = treadmap_io::WriteOptions::like_source(&scan.source);
    let written = treadmap_io::write_scan(path, &mesh, &options)?;
    if !written.dropped.is_empty() {
        eprintln!(
            "warning: {}: not kept (the format cannot hold them): {}; write .ply to keep the fields",
            path.display(),
            written.dropped.join(", ")
        );
    }
    Ok(())
}

/// Largest plot the shared heat-map renderer draws at one raster cell per 2 × 2 pixels.
const PLOT_MAX_WIDTH: f64 = 1800.0;
const PLOT_MAX_HEIGHT: f64 = 1100.0;
const PLOT_MIN_WIDTH: f64 = 480.0;
/// Round picture scales (mm per pixel) to choose from.
const IMAGE_SCALES: [f64; 13] = [
    0.1, 0.2, 0.25, 0.3, 0.4, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 5.0, 10.0,
];
/// Paper around the footprint in the picture: this fraction of its size, at least 15 mm.
const PICTURE_MARGIN_FRACTION: f64 = 0.08;
const PICTURE_MIN_MARGIN_MM: f64 = 15.0;
/// The clearance panel's colour scale ends at this quantile of the clearance shown.
const CLEARANCE_SCALE_QUANTILE: f64 = 0.98;

/// The footprint picture: the contact as an ink print (black touching, white at the
/// tolerance or more) over the clearance map, both seen from the obstacle, x along u.
pub(crate) fn footprint_picture(
    patch: &ContactPatch,
    requested_scale: Option<f64>,
) -> Result<RgbImage> {
    let raster = &patch.raster;
    let outline = &patch.tolerance_band.outline;
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = outline.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), p| (a.min(p[0]), b.max(p[0]), c.min(p[1]), d.max(p[1])),
    );
    let margin =
        PICTURE_MIN_MARGIN_MM.max(PICTURE_MARGIN_FRACTION * (x_hi - x_lo).max(y_hi - y_lo));
    x_lo = (x_lo - margin).max(raster.x0);
    y_lo = (y_lo - margin).max(raster.y0);
    x_hi = (x_hi + margin).min(raster.x0 + raster.cols as f64 * raster.resolution_mm);
    y_hi = (y_hi + margin).min(raster.y0 + raster.rows as f64 * raster.resolution_mm);
    let (span_x, span_y) = (x_hi - x_lo, y_hi - y_lo);
    // The renderer draws each cell as 2 × 2 pixels while the plot fits its limits.
    let fits = |s: f64| span_x / s <= PLOT_MAX_WIDTH && span_y / s <= PLOT_MAX_HEIGHT;
    let scale = requested_scale.unwrap_or_else(|| {
        IMAGE_SCALES
            .into_iter()
            .find(|&s| fits(s))
            .unwrap_or(span_x.max(span_y) / PLOT_MAX_HEIGHT)
    });
    let cell = 2.0 * scale.max(raster.resolution_mm / 2.0);
    let cols = (span_x / cell).ceil().max(1.0) as usize;
    let rows = (span_y / cell).ceil().max(1.0) as usize;
    let (x_hi, y_hi) = (x_lo + cols as f64 * cell, y_lo + rows as f64 * cell);
    // The scale the renderer will really draw at (its size limits may override ours).
    let mut width = (2.0 * cols as f64).clamp(PLOT_MIN_WIDTH, PLOT_MAX_WIDTH);
    if width * rows as f64 / cols as f64 > PLOT_MAX_HEIGHT {
        width = PLOT_MAX_HEIGHT * cols as f64 / rows as f64;
    }
    let shown_scale = (x_hi - x_lo) / width;

    let tolerance = patch.tolerance_band.band_mm;
    // An uncompressed estimate's print: its rounded edges and wall tops beyond the obstacle
    // at the gap they would have with the lug pressed in, not black.
    let printed = patch
        .pressed_clearance
        .as_deref()
        .unwrap_or(&raster.clearance);
    let ink = pooled(raster, printed, [x_lo, y_lo], cell, (cols, rows), |c| {
        c.clamp(0.0, tolerance as f32)
    });
    let clearance = pooled(
        raster,
        &raster.clearance,
        [x_lo, y_lo],
        cell,
        (cols, rows),
        |c| c.max(0.0),
    );
    let mut finite: Vec<f32> = clearance
        .iter()
        .copied()
        .filter(|c| c.is_finite())
        .collect();
    let top = if finite.is_empty() {
        1.0
    } else {
        let k = ((finite.len() - 1) as f64 * CLEARANCE_SCALE_QUANTILE) as usize;
        *finite.select_nth_unstable_by(k, f32::total_cmp).1 as f64
    };
    let (x_label, y_label) = match raster.frame.axes {
        // The renderer writes the y label beside the tick labels: keep it short.
        contact::AxesSource::Chart => ("along u, the rolling direction (mm)", "v (mm)"),
        contact::AxesSource::Principal => ("along the footprint's long axis (mm)", "y (mm)"),
    };
    let panel = |values: &[f32], title: String, label: &str, range, colours| {
        render_heatmap(&Heatmap {
            values,
            cols,
            rows,
            x_range: (x_lo, x_hi),
            y_range: (y_lo, y_hi),
            title,
            x_label: x_label.into(),
            y_label: y_label.into(),
            value_label: label.into(),
            value_range: Some(range),
            colours,
            scale_bar: true,
        })
        .map_err(|e| anyhow::anyhow!("footprint picture: {e}"))
    };
    // Titles are one line over a plot that may be only 480 pixels wide: the figures are in
    // the report and on stdout.
    let print = panel(
        &ink,
        format!("Contact seen from the obstacle, {shown_scale:.2} mm/pixel"),
        "clearance (mm)",
        (0.0, tolerance),
        ColourScale::Ink,
    )?;
    let map = panel(
        &clearance,
        "Clearance to the obstacle (grey: no surface)".into(),
        "clearance (mm)",
        (0.0, top.max(tolerance)),
        ColourScale::Viridis,
    )?;
    Ok(stacked(&print, &map))
}

/// Mean of `value(values)` over the raster cells in each picture cell (NaN where none);
/// `values` holds one clearance per raster cell.
fn pooled(
    raster: &ClearanceRaster,
    values: &[f32],
    [x_lo, y_lo]: [f64; 2],
    cell: f64,
    (cols, rows): (usize, usize),
    value: impl Fn(f32) -> f32,
) -> Vec<f32> {
    let mut sum = vec![0.0f64; cols * rows];
    let mut count = vec![0u32; cols * rows];
    for row in 0..raster.rows {
        for col in 0..raster.cols {
            let c = values[row * raster.cols + col];
            if c.is_nan() {
                continue;
            }
            let [x, y] = raster.cell_centre(col, row);
            let (pc, pr) = (((x - x_lo) / cell).floor(), ((y - y_lo) / cell).floor());
            if pc < 0.0 || pr < 0.0 || pc as usize >= cols || pr as usize >= rows {
                continue;
            }
            let i = pr as usize * cols + pc as usize;
            sum[i] += value(c) as f64;
            count[i] += 1;
        }
    }
    sum.iter()
        .zip(&count)
        .map(|(&s, &n)| {
            if n > 0 {
                (s / n as f64) as f32
            } else {
                f32::NAN
            }
        })
        .collect()
}

/// `top` above `bottom` in one picture (the wider sets the width; white fill).
fn stacked(top: &RgbImage, bottom: &RgbImage) -> RgbImage {
    let width = top.width.max(bottom.width);
    let mut out = RgbImage::new(width, top.height + bottom.height, [255, 255, 255]);
    for (image, offset) in [(top, 0), (bottom, top.height)] {
        for row in 0..image.height {
            let src = (row * image.width * 3) as usize;
            let dst = ((row + offset) * width * 3) as usize;
            out.pixels[dst..dst + (image.width * 3) as usize]
                .copy_from_slice(&image.pixels[src..src + (image.width * 3) as usize]);
        }
    }
    out
}

fn print_summary(args: &ContactArgs, patch: &ContactPatch, report: &Report) {
    let fit = &patch.plane_fit;
    let [a, b, c, d] = fit.plane.coefficients();
    report!(
        "plane ({}): {a:.6} x + {b:.6} y + {c:.6} z + {d:.3} = 0; {} vertices within {} mm (RMS {:.3} mm)",
        match (fit.fitted, fit.pressed_vertices > 0, args.axle.is_some()) {
            (true, true, _) => "found: the one the estimate was pressed onto",
            (true, false, true) => "found, parallel to the axle",
            (true, false, false) => "found",
            (false, _, _) => "given",
        },
        fit.inliers,
        args.tolerance,
        fit.inlier_rms_mm
    );
    let line = |name: &str, f: &Footprint| {
        report!(
            "{name}: net {:.0} mm², gross {:.0} mm², void ratio {:.3}, length {:.1} mm, width {:.1} mm",
            f.net_area_mm2,
            f.gross_area_mm2,
            f.void_ratio,
            f.length_mm,
            f.width_mm
        );
        if f.unmeasured_area_mm2 > 0.0 {
            report!(
                "  {:.0} mm² inside the outline has no surface (holes in the estimate); filled from their rims, net {:.0} mm²",
                f.unmeasured_area_mm2,
                f.net_area_mm2 + f.unmeasured_contact_mm2
            );
        }
    };
    line(
        &format!("{} mm band", args.tolerance),
        &patch.tolerance_band,
    );
    let u = &patch.uncertainty;
    match &patch.real_contact {
        Some(real) => line(
            &format!(
                "real contact (≤ {:.3} mm, σ {:.3} mm {})",
                u.band_mm,
                u.sigma_mm,
                match u.source {
                    contact::SigmaSource::Given => "given",
                    contact::SigmaSource::Penetration => "from the estimate",
                    contact::SigmaSource::TooFewSamples => "too few samples: minimum band",
                    contact::SigmaSource::Uncompressed =>
                        "of the top face: an uncompressed estimate touches where its top face reaches the obstacle",
                }
            ),
            real,
        ),
        None => report!(
            "real contact (≤ {:.3} mm): none; the estimate nowhere reaches the plane that closely",
            u.band_mm
        ),
    }
    if let Some(t) = &patch.top_face {
        report!(
            "  top face: within {:.3} mm of it; {:.0} mm² beyond the obstacle left out (rounded edges, wall tops, faces whose plane falls short of it)",
            t.window_mm,
            t.fringe_area_mm2
        );
        if let Some(n) = t.compression_taken_back {
            report!(
                "  the estimate was pressed onto its obstacle: {n} vertices measured with their compression taken back out"
            );
        }
    }
    if let Some(l) = &patch.lift_off {
        report!(
            "lift-off of the tread top inside the outline: {:.2} mm",
            l.max_mm
        );
    }
    if let Some(p) = &report.print {
        report!(
            "print {}: {:.0} mm², IoU {:.3} with the real contact ({:.3} with the {} mm band), turned {:.1}°{}",
            p.file.display(),
            p.area_mm2,
            p.iou,
            p.iou_tolerance_band,
            args.tolerance,
            p.rotation_deg,
            if p.mirrored { ", mirrored" } else { "" }
        );
        if p.stray_ink_regions > 0 {
            report!(
                "  left out: {} blob(s) of stray ink away from the footprint, {:.0} mm²",
                p.stray_ink_regions,
                p.stray_ink_mm2
            );
        }
        if p.ink_without_estimate_mm2 > 0.0 {
            report!(
                "  {:.0} mm² of the print's ink lies where the estimate has no surface (IoU {:.3} without it)",
                p.ink_without_estimate_mm2,
                p.iou_where_measured
            );
        }
    }
    report!("wrote {}", report::json_destination(&args.json));
    for path in [&args.image, &args.out].into_iter().flatten() {
        report!("wrote {}", path.display());
    }
}

/// Ratio of print to footprint area beyond which the scale is probably wrong.
const SUSPICIOUS_AREA_RATIO: f64 = 2.0;
/// Relative difference between --print-dpi and the dpi the PNG records worth a warning.
const DPI_MISMATCH: f64 = 0.01;

fn warn_about_print(print: &LoadedPrint, comparison: &PrintComparison, patch: &ContactPatch) {
    let (path, dpi) = (&print.path, print.dpi);
    if let Some(recorded) = print.recorded_dpi
        && (recorded - dpi).abs() > DPI_MISMATCH * dpi
    {
        eprintln!(
            "warning: {}: the file records {recorded:.0} dpi, but --print-dpi is {dpi}",
            path.display()
        );
    }
    let reference = patch
        .real_contact
        .as_ref()
        .map_or(patch.tolerance_band.net_area_mm2, |r| r.net_area_mm2);
    let ratio = comparison.area_mm2 / reference;
    if !(1.0 / SUSPICIOUS_AREA_RATIO..=SUSPICIOUS_AREA_RATIO).contains(&ratio) {
        eprintln!(
            "warning: {}: the print's ink area is {ratio:.2} × the estimated contact; check --print-dpi",
            path.display()
        );
    }
}
