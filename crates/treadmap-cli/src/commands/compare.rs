//! `treadmap compare --estimate EST --measured MESH --json OUT.json`: fine alignment (ICP) of an
//! estimate onto a measured outside, then signed cloud-to-mesh distances, their statistics,
//! histogram, a distance-coloured PLY, a (u, v) heat map and a histogram picture.

use super::{number, positive};
use crate::inputs::{UnitsFix, read_measured_mm, refuse_non_mm};
use crate::paths::ensure_not_input;
use crate::report::{self, report};
use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use nalgebra::Isometry3;
use serde::Serialize;
use std::path::{Path, PathBuf};
use treadmap::compare::histogram::{DEFAULT_BINS, default_half_range};
use treadmap::compare::{
    DistanceSample, DistanceStats, Histogram, IcpParams, IcpResult, RobustKernel, rasterise_uv,
    register_point_to_plane, signed_distances,
};
use treadmap::spatial::{MeshSurface, Orientation, TopologyCounts};
use treadmap::{ScalarField, ScalarType, TriangleMesh};
use treadmap_io::image::{ColourScale, Heatmap, RgbImage, encode_png, render_heatmap};
use treadmap_io::plot::{HistogramPlot, Marker, render_histogram};
use treadmap_io::{PlyEncoding, WriteOptions};

/// Name of the distance property in `--out`.
const DISTANCE_FIELD: &str = "signed_distance_mm";
/// The same values under the names the viewers look for: CloudCompare (2.11, command line
/// and default import) loads `scalar_*` properties as scalar fields, named without the prefix;
/// MeshLab loads `quality` as the vertex quality and ignores other properties.
const CLOUDCOMPARE_FIELD: &str = "scalar_signed_distance_mm";
const MESHLAB_FIELD: &str = "quality";
/// Colour of points without a distance in `--out` (CloudCompare's grey for invalid values).
const EXCLUDED_GREY: [u8; 3] = [160, 160, 160];
const SIGN_CONVENTION: &str =
    "positive where the estimate lies outside the measured surface, along its outward normal";

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
enum Align {
    /// Point-to-plane ICP of the estimate onto the measured mesh.
    Icp,
    /// Keep the frames as given.
    None,
}

#[derive(Clone, Copy, ValueEnum)]
enum Kernel {
    L2,
    Huber,
    Tukey,
}

#[derive(Args)]
pub struct CompareArgs {
    /// The estimate: a point cloud or mesh (PLY with `u`, `v` fields for --image).
    #[arg(long)]
    estimate: PathBuf,
    /// The measured outside: a triangle mesh (PLY, OBJ, STL).
    #[arg(long)]
    measured: PathBuf,
    /// Statistics, alignment and histogram as JSON; `-` for standard output, the report lines
    /// then on standard error.
    #[arg(long)]
    json: PathBuf,
    /// Fine alignment before measuring.
    #[arg(long, value_enum, default_value = "icp")]
    align: Align,
    /// Points with no measured surface within this distance (mm) are excluded.
    #[arg(long, default_value_t = 10.0, value_parser = positive)]
    max_dist: f64,
    /// Band (mm) for `fraction_within`.
    #[arg(long, default_value_t = 2.5, value_parser = positive)]
    within: f64,
    /// The aligned estimate with `signed_distance_mm` and distance colours (.ply).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Heat map of the distances over the estimate's (u, v) chart (.png).
    #[arg(long)]
    image: Option<PathBuf>,
    /// Histogram of the distances (.png).
    #[arg(long)]
    histogram: Option<PathBuf>,
    /// The measured mesh's faces are wound inwards: take outside as opposite to their normals.
    #[arg(long)]
    flip_normals: bool,
    /// Half-width (mm) of the colour scale in --out, --image and --histogram (default: a round
    /// value covering the `within` band and most of the distances).
    #[arg(long, value_parser = positive)]
    colour_range: Option<f64>,
    /// Heat map cell size (mm; default: the estimate's (u, v) spacing).
    #[arg(long, value_parser = positive)]
    cell: Option<f64>,
    /// ICP correspondence cut-off (mm; default: --max-dist).
    #[arg(long, value_parser = positive)]
    icp_max_corr: Option<f64>,
    /// Fraction of the ICP correspondences kept (the closest; 1 = no trimming).
    #[arg(long, default_value_t = IcpParams::default().overlap, value_parser = fraction)]
    icp_overlap: f64,
    /// Robust kernel on the ICP residuals.
    #[arg(long, value_enum, default_value = "tukey")]
    icp_kernel: Kernel,
    #[arg(long, default_value_t = IcpParams::default().max_iterations as u32, value_parser = clap::value_parser!(u32).range(1..))]
    icp_max_iterations: u32,
    /// Estimates with more points are aligned on this many (evenly spread); all are measured.
    #[arg(long, default_value_t = IcpParams::default().max_points as u32, value_parser = clap::value_parser!(u32).range(100..))]
    icp_max_points: u32,
}

fn fraction(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` must be in (0, 1]"))
    }
}

/// The arguments, checked before any work starts.
struct Config {
    args: CompareArgs,
    icp: IcpParams,
}

impl Config {
    fn from_args(args: CompareArgs) -> Result<Config> {
        let inputs = [args.estimate.as_path(), args.measured.as_path()];
        let mut outputs: Vec<&Path> = vec![&args.json];
        for (path, ext, what) in [
            (&args.out, "ply", "--out"),
            (&args.image, "png", "--image"),
            (&args.histogram, "png", "--histogram"),
        ] {
            if let Some(path) = path {
                if !path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case(ext))
                {
                    bail!("{}: {what} writes a .{ext} file", path.display());
                }
                outputs.push(path);
            }
        }
        for (i, out) in outputs.iter().enumerate() {
            ensure_not_input(out, &inputs)?;
            if outputs[..i].iter().any(|o| o == out) {
                bail!("{}: given for two outputs", out.display());
            }
        }
        let icp = IcpParams {
            max_correspondence_mm: args.icp_max_corr.unwrap_or(args.max_dist),
            overlap: args.icp_overlap,
            kernel: match args.icp_kernel {
                Kernel::L2 => RobustKernel::L2,
                Kernel::Huber => RobustKernel::Huber,
                Kernel::Tukey => RobustKernel::Tukey,
            },
            max_iterations: args.icp_max_iterations as usize,
            max_points: args.icp_max_points as usize,
            ..IcpParams::default()
        };
        Ok(Config { args, icp })
    }
}

#[derive(Serialize)]
struct IcpReport {
    /// RMS distance (mm) of the correspondences at the result. Lower is better.
    rms_mm: f64,
    iterations: usize,
    /// `measured_from_estimate`, 4×4 row-major: maps estimate points into the measured frame.
    transform: [[f64; 4]; 4],
    rotation_deg: f64,
    translation_mm: [f64; 3],
    /// Fraction of the points ICP used with a correspondence. Higher is better.
    fitness: f64,
    initial_rms_mm: f64,
    initial_fitness: f64,
    /// RMS (mm) of the trimmed correspondences of the last iteration. Lower is better.
    trimmed_rms_mm: f64,
    converged: bool,
    weakly_constrained: bool,
    points_used: usize,
    params: IcpParams,
}

impl IcpReport {
    fn new(result: &IcpResult, params: &IcpParams) -> IcpReport {
        let m = result.measured_from_estimate.to_homogeneous();
        let t = result.measured_from_estimate.translation.vector;
        IcpReport {
            rms_mm: result.evaluation.inlier_rms_mm,
            iterations: result.iterations,
            transform: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
            rotation_deg: result.measured_from_estimate.rotation.angle().to_degrees(),
            translation_mm: [t.x, t.y, t.z],
            fitness: result.evaluation.fitness,
            initial_rms_mm: result.initial.inlier_rms_mm,
            initial_fitness: result.initial.fitness,
            trimmed_rms_mm: result.trimmed_rms_mm,
            converged: result.converged,
            weakly_constrained: result.weakly_constrained,
            points_used: result.points_used,
            params: params.clone(),
        }
    }
}

#[derive(Serialize)]
struct MeshReport {
    faces: usize,
    /// Faces without area, left out of the distance queries.
    degenerate_faces: usize,
    #[serde(flatten)]
    topology: TopologyCounts,
}

#[derive(Serialize)]
struct Report<'a> {
    estimate: &'a Path,
    measured: &'a Path,
    #[serde(flatten)]
    stats: &'a DistanceStats,
    max_dist_mm: f64,
    sign: &'static str,
    align: Align,
    #[serde(skip_serializing_if = "Option::is_none")]
    icp: Option<IcpReport>,
    histogram: &'a Histogram,
    measured_mesh: MeshReport,
    warnings: &'a [String],
}

pub fn run(args: CompareArgs) -> Result<()> {
    report::route_for_json(Some(&args.json));
    let config = Config::from_args(args)?;
    let args = &config.args;
    let est_name = args.estimate.display().to_string();
    let mesh_name = args.measured.display().to_string();

    let mut estimate = treadmap_io::read_scan(&args.estimate)?.mesh;
    if estimate.vertices.is_empty() {
        bail!("{est_name}: the estimate has no points");
    }
    refuse_non_mm(
        &args.estimate,
        estimate.vertices.bounds(),
        UnitsFix::Convert,
    )?;
    let uv = if args.image.is_some() {
        let (Some(u), Some(v)) = (estimate.vertices.field("u"), estimate.vertices.field("v"))
        else {
            bail!(
                "{est_name}: --image needs per-vertex `u` and `v` fields (an estimate from treadmap apply has them)"
            );
        };
        Some((u.values.clone(), v.values.clone()))
    } else {
        None
    };
    let (measured, left_out) = read_measured_mm(&args.measured, None, UnitsFix::Convert)?;
    let orientation = if args.flip_normals {
        Orientation::Flipped
    } else {
        Orientation::AsWound
    };
    let surface =
        MeshSurface::new(&measured, orientation).map_err(|e| anyhow!("{mesh_name}: {e}"))?;
    let topology = surface.topology_counts();
    let mut warnings = Vec::new();
    if left_out > 0 {
        warnings.push(format!(
            "{mesh_name}: {left_out} vertices with non-finite coordinates (unmatched pixels) left out, with the faces that used them"
        ));
    }
    if topology.inconsistently_oriented_edges > 0 {
        warnings.push(format!(
            "{mesh_name}: {} edges join faces wound in opposite directions; the sign of distances near them may be wrong",
            topology.inconsistently_oriented_edges
        ));
    }

    let (measured_from_estimate, icp_report) = match args.align {
        Align::None => (Isometry3::identity(), None),
        Align::Icp => {
            let result = register_point_to_plane(
                &surface,
                estimate.positions(),
                &Isometry3::identity(),
                &config.icp,
            )
            .map_err(|e| anyhow!("{est_name}: {e}"))?;
            if !result.converged {
                warnings.push(format!(
                    "icp: not converged after {} iterations (the last update was still above the tolerances); \
raise --icp-max-iterations or check the rough alignment",
                    result.iterations
                ));
            }
            if result.weakly_constrained {
                warnings.push(
                    "icp: the measured surface barely constrains some motion (a plane, cylinder or surface of \
revolution); the alignment along it is arbitrary"
                        .into(),
                );
            }
            (
                result.measured_from_estimate,
                Some(IcpReport::new(&result, &config.icp)),
            )
        }
    };
    estimate.vertices.transform(&measured_from_estimate);

    let samples = signed_distances(&surface, estimate.positions(), args.max_dist);
    let Some(stats) = DistanceStats::of(&samples, args.within) else {
        let excluded = treadmap::compare::ExclusionCounts::of(&samples);
        bail!(
            "{est_name}: no estimate point has a measured surface within --max-dist {} mm away from the mesh rim \
({} beyond it, {} closest to the rim); check that the two are aligned or raise --max-dist",
            args.max_dist,
            excluded.beyond_max_distance,
            excluded.on_mesh_boundary
        );
    };
    if stats.fraction_within < 0.5 {
        warnings.push(format!(
            "only {:.1} % of the compared points are within {} mm",
            100.0 * stats.fraction_within,
            args.within
        ));
    }
    let values: Vec<f64> = samples.iter().filter_map(|s| s.value()).collect();
    let half_range = default_half_range(stats.p95_abs_mm, stats.max_abs_mm, args.within);
    let histogram = Histogram::symmetric(&values, half_range, DEFAULT_BINS);
    let colour_half = args.colour_range.unwrap_or(half_range);

    // Render everything before writing anything, so a failure leaves no output.
    let distance_ply = args
        .out
        .as_ref()
        .map(|_| with_distances(&estimate, &samples, colour_half));
    let heat_png = match &uv {
        Some((u, v)) => Some(
            heat_map(
                u,
                v,
                &samples,
                &estimate.faces,
                colour_half,
                args.cell,
                &stats,
            )
            .map_err(|e| anyhow!("{est_name}: {e:#}"))?,
        ),
        None => None,
    };
    let histogram_png = match &args.histogram {
        Some(path) => Some(encode_png(
            &histogram_picture(&histogram, &stats, colour_half)
                .map_err(|e| anyhow!("{}: {e:#}", path.display()))?,
        )),
        None => None,
    };
    let report = Report {
        estimate: &args.estimate,
        measured: &args.measured,
        stats: &stats,
        max_dist_mm: args.max_dist,
        sign: SIGN_CONVENTION,
        align: args.align,
        icp: icp_report,
        histogram: &histogram,
        measured_mesh: MeshReport {
            faces: measured.faces.len(),
            degenerate_faces: surface.degenerate_faces(),
            topology,
        },
        warnings: &warnings,
    };
    let json = serde_json::to_vec_pretty(&report).context("encoding the report")?;

    if let (Some(path), Some(mesh)) = (&args.out, &distance_ply) {
        let options = WriteOptions {
            ply_encoding: PlyEncoding::BinaryLittleEndian,
            comments: vec![
                format!(
                    "{DISTANCE_FIELD}: signed distance to {mesh_name}, {SIGN_CONVENTION}; NaN where excluded"
                ),
                format!(
                    "{CLOUDCOMPARE_FIELD}, {MESHLAB_FIELD}: the same, for CloudCompare and MeshLab"
                ),
                format!(
                    "colours: blue -{colour_half} mm, white 0, red +{colour_half} mm, grey excluded"
                ),
            ],
            ..WriteOptions::default()
        };
        treadmap_io::write_scan(path, mesh, &options)?;
    }
    if let (Some(path), Some(png)) = (&args.image, &heat_png) {
        treadmap_io::write_bytes_atomically(path, png)?;
    }
    if let (Some(path), Some(png)) = (&args.histogram, &histogram_png) {
        treadmap_io::write_bytes_atomically(path, png)?;
    }
    let mut json = json;
    json.push(b'\n');
    report::write_json(&args.json, &json)?;

    print_summary(args, &stats, report.icp.as_ref());
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// The estimate with the distance field and distance colours (replacing any colours it had).
pub(crate) fn with_distances(
    estimate: &TriangleMesh,
    samples: &[DistanceSample],
    half_range: f64,
) -> TriangleMesh {
    let mut out = estimate.clone();
    let distances: Vec<f64> = samples
        .iter()
        .map(|s| s.value().unwrap_or(f64::NAN))
        .collect();
    let colours: Vec<[u8; 3]> = distances
        .iter()
        .map(|&d| {
            if d.is_finite() {
                ColourScale::Diverging.rgb((d + half_range) / (2.0 * half_range))
            } else {
                EXCLUDED_GREY
            }
        })
        .collect();
    for name in [DISTANCE_FIELD, CLOUDCOMPARE_FIELD, MESHLAB_FIELD] {
        out.vertices
            .set_field(ScalarField::new(name, ScalarType::F32, distances.clone()));
    }
    for (k, name) in ["red", "green", "blue"].into_iter().enumerate() {
        let channel = colours.iter().map(|c| c[k] as f64).collect();
        out.vertices
            .set_field(ScalarField::new(name, ScalarType::U8, channel));
    }
    out
}

fn heat_map(
    u: &[f64],
    v: &[f64],
    samples: &[DistanceSample],
    faces: &[[u32; 3]],
    half_range: f64,
    cell: Option<f64>,
    stats: &DistanceStats,
) -> Result<Vec<u8>> {
    let distances: Vec<f64> = samples
        .iter()
        .map(|s| s.value().unwrap_or(f64::NAN))
        .collect();
    let Some(raster) = rasterise_uv(u, v, &distances, faces, cell) else {
        bail!("the estimate's u and v fields hold no finite values; no heat map can be drawn");
    };
    let map = Heatmap {
        values: &raster.values,
        cols: raster.cols,
        rows: raster.rows,
        x_range: raster.u_range,
        y_range: raster.v_range,
        title: format!(
            "Signed distance: mean {:+.2} mm, RMS {:.2} mm",
            stats.mean_mm, stats.rms_mm
        ),
        x_label: "u (mm)".into(),
        y_label: "v (mm)".into(),
        value_label: "distance (mm)".into(),
        value_range: Some((-half_range, half_range)),
        colours: ColourScale::Diverging,
        scale_bar: true,
    };
    Ok(encode_png(&render_heatmap(&map)?))
}

fn histogram_picture(
    histogram: &Histogram,
    stats: &DistanceStats,
    half_range: f64,
) -> Result<RgbImage> {
    let band = [0, 0, 0];
    let plot = HistogramPlot {
        lower: histogram.lower_mm,
        bin_width: histogram.bin_width_mm,
        counts: &histogram.counts,
        title: format!(
            "Signed distance of {} points: mean {:+.3} mm, std {:.3} mm",
            stats.n_compared, stats.mean_mm, stats.std_mm
        ),
        x_label: "signed distance (mm), positive = estimate outside the measured surface".into(),
        y_label: "points".into(),
        colours: ColourScale::Diverging,
        colour_range: (-half_range, half_range),
        markers: vec![
            Marker {
                at: -stats.within_mm,
                label: format!("-{} mm", stats.within_mm),
                colour: band,
            },
            Marker {
                at: stats.within_mm,
                label: format!("+{} mm", stats.within_mm),
                colour: band,
            },
            Marker {
                at: stats.mean_mm,
                label: "mean".into(),
                colour: [30, 120, 30],
            },
        ],
        note: Some(format!(
            "{:.1} % within ±{} mm; {} below and {} above the plotted range; {} points excluded",
            100.0 * stats.fraction_within,
            stats.within_mm,
            histogram.below,
            histogram.above,
            stats.n_excluded
        )),
    };
    Ok(render_histogram(&plot)?)
}

fn print_summary(args: &CompareArgs, stats: &DistanceStats, icp: Option<&IcpReport>) {
    if let Some(icp) = icp {
        report!(
            "icp: {} iterations{}, moved {:.3}° and {:.3} mm; RMS {:.3} mm, fitness {:.3} (from {:.3} mm, {:.3})",
            icp.iterations,
            if icp.converged {
                ""
            } else {
                " (not converged)"
            },
            icp.rotation_deg,
            nalgebra::Vector3::from(icp.translation_mm).norm(),
            icp.rms_mm,
            icp.fitness,
            icp.initial_rms_mm,
            icp.initial_fitness
        );
    }
    report!(
        "compared {} of {} points ({} beyond {} mm, {} closest to the mesh rim)",
        stats.n_compared,
        stats.n_points,
        stats.excluded.beyond_max_distance,
        args.max_dist,
        stats.excluded.on_mesh_boundary
    );
    report!(
        "signed distance: mean {:+.3} mm, std {:.3} mm, RMS {:.3} mm, median |d| {:.3} mm, p95 |d| {:.3} mm, max |d| {:.3} mm",
        stats.mean_mm,
        stats.std_mm,
        stats.rms_mm,
        stats.median_abs_mm,
        stats.p95_abs_mm,
        stats.max_abs_mm
    );
    report!(
        "within ±{} mm: {:.2} %; wrote {}",
        stats.within_mm,
        100.0 * stats.fraction_within,
        report::json_destination(&args.json)
    );
}
