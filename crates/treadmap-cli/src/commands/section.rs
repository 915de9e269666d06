//! `treadmap section bake|apply|extract`: the 2D cross-section method on section curves (CSV
//! `x,y` in mm), and curves from a scanned picture of a painted section.

use crate::inputs::{UnitsFix, refuse_non_mm};
use crate::paths::ensure_not_input;
use crate::report::{self, report};
use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::Point2;
use serde::Serialize;
use std::path::{Path, PathBuf};
use treadmap::Bounds;
use treadmap::section::{
    self, ApplyOptions, BakeOptions, Comparison, CoverageStats, CurveRole,
    DEFAULT_ORIGIN_TOLERANCE_MM, DenseRange, InnerLengths, LengthChange, NodeSpacing, NormalMethod,
    Prediction, Profile, SectionError, extract,
};
use treadmap_io::plot::{SectionFigure, write_section_figure};

#[derive(Args)]
pub struct SectionArgs {
    #[command(subcommand)]
    command: SectionCommand,
}

#[derive(Subcommand)]
enum SectionCommand {
    /// Bake a thickness profile from a reference section's inner and outer curves.
    Bake(BakeArgs),
    /// Predict the outer curve of a deformed section from its inner curve and a profile.
    Apply(ApplyArgs),
    /// Extract inner and outer curves from a scanned picture of a painted section.
    Extract(ExtractArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum Normals {
    /// The paper's: averaged chords to the neighbouring nodes.
    Chords,
    /// The spline's tangent at the node.
    Spline,
}

#[derive(Args)]
struct BakeArgs {
    /// Reference inner curve (CSV `x,y`, mm, in order bead to bead).
    #[arg(long)]
    inner: PathBuf,
    /// Reference outer curve (CSV `x,y`, mm).
    #[arg(long)]
    outer: PathBuf,
    /// Reference point X,Y (mm): s = 0 at the inner-curve point nearest it.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    origin: Point2<f64>,
    /// Profile to write (CSV `s_mm,thickness_mm,x,y,nx,ny`).
    #[arg(long)]
    out: PathBuf,
    /// Node spacing along the curve (mm).
    #[arg(long, default_value_t = 1.0)]
    spacing: f64,
    /// Range FROM,TO of s (mm) sampled at --dense-spacing instead (the tread, say).
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true, requires = "dense_spacing")]
    dense_range: Option<(f64, f64)>,
    /// Node spacing inside --dense-range (mm).
    #[arg(long, requires = "dense_range")]
    dense_spacing: Option<f64>,
    /// Measure arc length on the line this far outside the inner curve (mm), where a bending
    /// carcass does not stretch; 0 measures on the inner curve (the paper's assumption).
    #[arg(long, default_value_t = 0.0)]
    neutral_offset: f64,
    /// How nodal normals are found.
    #[arg(long, value_enum, default_value_t = Normals::Chords)]
    normals: Normals,
    /// Largest distance of the origin from the inner curve (mm).
    #[arg(long, default_value_t = DEFAULT_ORIGIN_TOLERANCE_MM)]
    origin_tolerance: f64,
    /// Crossings farther along the normal than this count as misses (mm).
    #[arg(long)]
    max_thickness: Option<f64>,
    /// Smooth the inner curve's points over this arc length before fitting (mm, Gaussian
    /// sigma), for noisy hand-sampled curves; 0 fits the spline through them.
    #[arg(long, default_value_t = 0.0)]
    smooth: f64,
}

#[derive(Args)]
struct ApplyArgs {
    /// Profile from `section bake`.
    #[arg(long)]
    profile: PathBuf,
    /// Deformed inner curve (CSV `x,y`, mm).
    #[arg(long)]
    inner: PathBuf,
    /// Reference point X,Y of the deformed section (mm).
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    origin: Point2<f64>,
    /// Predicted outer curve to write (CSV `s_mm,x,y`).
    #[arg(long)]
    out: PathBuf,
    /// Measured outer curve of the deformed section (CSV `x,y`), to report the error against.
    #[arg(long)]
    measured: Option<PathBuf>,
    /// Error report to write (JSON); `-` for standard output, the report lines then on
    /// standard error.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Figure to write (.svg or .png).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Must match the profile's (it is read from the profile when left out).
    #[arg(long)]
    neutral_offset: Option<f64>,
    /// Largest distance of the origin from the inner curve (mm).
    #[arg(long, default_value_t = DEFAULT_ORIGIN_TOLERANCE_MM)]
    origin_tolerance: f64,
    /// Smooth the deformed inner curve's points over this arc length (mm, Gaussian sigma).
    #[arg(long, default_value_t = 0.0)]
    smooth: f64,
}

pub fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let parsed = s.split_once(',').and_then(|(a, b)| {
        let (a, b) = (a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?);
        (a.is_finite() && b.is_finite()).then_some((a, b))
    });
    parsed.ok_or_else(|| format!("`{s}` is not two numbers A,B (mm)"))
}

fn parse_point(s: &str) -> Result<Point2<f64>, String> {
    parse_pair(s).map(|(x, y)| Point2::new(x, y))
}

pub fn run(args: SectionArgs) -> Result<()> {
    match args.command {
        SectionCommand::Bake(a) => bake(a),
        SectionCommand::Apply(a) => apply(a),
        SectionCommand::Extract(a) => extract(a),
    }
}

/// Names the file a section error is about.
fn at_file(error: SectionError, file_of: impl Fn(CurveRole) -> PathBuf) -> anyhow::Error {
    anyhow!("{}: {}", file_of(error.role).display(), error)
}

/// Refuses, before any work, an output whose folder does not exist.
pub fn check_output_folder(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{}: directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Reads a section curve, refusing one whose size says it is not in millimetres.
fn read_curve(path: &Path) -> Result<treadmap::Curve2> {
    let curve = treadmap_io::read_curve(path)?;
    let (mut min, mut max) = ([f64::MAX; 3], [f64::MIN; 3]);
    for p in &curve.points {
        for (k, c) in [p.x, p.y, 0.0].into_iter().enumerate() {
            min[k] = min[k].min(c);
            max[k] = max[k].max(c);
        }
    }
    refuse_non_mm(path, Some(Bounds { min, max }), UnitsFix::Scale)?;
    Ok(curve)
}

fn bake(args: BakeArgs) -> Result<()> {
    ensure_not_input(&args.out, &[&args.inner, &args.outer])?;
    check_output_folder(&args.out)?;
    let dense = match (args.dense_range, args.dense_spacing) {
        (Some((from_s, to_s)), Some(spacing)) => Some(DenseRange {
            from_s,
            to_s,
            spacing,
        }),
        _ => None,
    };
    let inner = read_curve(&args.inner)?;
    let outer = read_curve(&args.outer)?;
    let options = BakeOptions {
        spacing: NodeSpacing {
            spacing: args.spacing,
            dense,
        },
        neutral_offset: args.neutral_offset,
        normals: match args.normals {
            Normals::Chords => NormalMethod::AveragedChords,
            Normals::Spline => NormalMethod::SplineTangent,
        },
        origin: args.origin,
        origin_tolerance: args.origin_tolerance,
        max_thickness: args.max_thickness,
        smoothing: args.smooth,
    };
    let baked = section::bake(&inner, &outer, &options).map_err(|e| {
        at_file(e, |role| match role {
            CurveRole::ReferenceOuter => args.outer.clone(),
            _ => args.inner.clone(),
        })
    })?;
    treadmap_io::write_profile(&args.out, &baked.profile)?;
    let p = &baked.profile;
    let hits: Vec<f64> = p
        .nodes
        .iter()
        .filter(|n| n.is_hit())
        .map(|n| n.thickness)
        .collect();
    let (lo, hi) = hits
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &t| {
            (l.min(t), h.max(t))
        });
    let (first, last) = (&p.nodes[0], &p.nodes[p.nodes.len() - 1]);
    println!(
        "wrote {}: {} nodes (s {:.1} to {:.1} mm), {} with a thickness of {lo:.2} to {hi:.2} mm",
        args.out.display(),
        p.nodes.len(),
        first.s,
        last.s,
        hits.len(),
    );
    if baked.misses_before + baked.misses_after > 0 {
        println!(
            "  {} + {} end nodes have no thickness (their normals pass beyond the outer curve's \
ends): NaN in the profile",
            baked.misses_before, baked.misses_after
        );
    }
    println!(
        "  origin: {:.3} mm from the inner curve; inner curve {:.2} mm long{}",
        baked.origin_distance,
        p.meta.inner_length,
        if p.meta.neutral_offset > 0.0 {
            format!(", s measured {} mm outside it", p.meta.neutral_offset)
        } else {
            String::new()
        }
    );
    for (count, file) in [
        (baked.inner_dropped, &args.inner),
        (baked.outer_dropped, &args.outer),
    ] {
        if count > 0 {
            println!(
                "  dropped {count} repeated point{} from {}",
                if count == 1 { "" } else { "s" },
                file.display()
            );
        }
    }
    Ok(())
}

/// The error report of `section apply --json`. Lower is better for every distance.
#[derive(Serialize)]
struct ApplyReport {
    profile: PathBuf,
    inner: PathBuf,
    measured: Option<PathBuf>,
    /// Nodes compared against the measured outer curve (absent without `--measured`).
    n: Option<usize>,
    n_excluded: Option<usize>,
    mean_mm: Option<f64>,
    mean_abs_mm: Option<f64>,
    rms_mm: Option<f64>,
    max_abs_mm: Option<f64>,
    /// Measured points to the predicted polyline.
    coverage: Option<CoverageStats>,
    inner_length: InnerLengthReport,
    neutral_offset_mm: f64,
    /// The deformed curve's points ran the other way and were reversed.
    reversed: bool,
    n_predicted: usize,
    /// Profile nodes outside the deformed curve, and covered nodes without a thickness.
    n_outside_curve: usize,
    n_without_thickness: usize,
    nodes: Vec<NodeReport>,
}

#[derive(Serialize)]
struct InnerLengthReport {
    total: LengthChange,
    common: CommonLength,
}

#[derive(Serialize)]
struct CommonLength {
    #[serde(flatten)]
    change: LengthChange,
    from_s_mm: f64,
    to_s_mm: f64,
}

#[derive(Serialize)]
struct NodeReport {
    s_mm: f64,
    x: f64,
    y: f64,
    thickness_mm: f64,
    error_mm: Option<f64>,
}

fn apply(args: ApplyArgs) -> Result<()> {
    report::route_for_json(args.json.as_deref());
    let mut inputs: Vec<&Path> = vec![&args.profile, &args.inner];
    if let Some(m) = &args.measured {
        inputs.push(m);
    }
    let outputs: Vec<&PathBuf> = [Some(&args.out), args.json.as_ref(), args.plot.as_ref()]
        .into_iter()
        .flatten()
        .collect();
    for out in &outputs {
        ensure_not_input(out, &inputs)?;
        check_output_folder(out)?;
    }
    if let Some(plot) = &args.plot {
        check_figure_extension(plot)?;
    }
    let profile = treadmap_io::read_profile(&args.profile)?;
    let deformed = read_curve(&args.inner)?;
    let measured = args.measured.as_deref().map(read_curve).transpose()?;
    let file_of = |role: CurveRole| match role {
        CurveRole::Profile => args.profile.clone(),
        CurveRole::MeasuredOuter => args.measured.clone().unwrap_or_default(),
        _ => args.inner.clone(),
    };
    let prediction = section::apply(
        &profile,
        &deformed,
        &ApplyOptions {
            origin: args.origin,
            origin_tolerance: args.origin_tolerance,
            neutral_offset: args.neutral_offset,
            smoothing: args.smooth,
        },
    )
    .map_err(|e| at_file(e, file_of))?;
    let comparison = measured
        .as_ref()
        .map(|m| section::compare(&prediction, m))
        .transpose()
        .map_err(|e| at_file(e, file_of))?;
    let lengths = section::inner_lengths(&profile, &prediction);
    let points: Vec<(f64, Point2<f64>)> = prediction.outer_points().collect();
    if points.is_empty() {
        bail!(
            "{}: none of the profile's nodes that the deformed curve covers has a thickness",
            args.profile.display()
        );
    }
    // Everything is computed; now the outputs.
    treadmap_io::write_prediction(&args.out, &points)?;
    if let Some(json) = &args.json {
        let report = report(&args, &prediction, comparison.as_ref(), &lengths, &profile);
        let text = serde_json::to_string_pretty(&report).context("JSON encoding")?;
        report::write_json(json, text.as_bytes())?;
    }
    if let Some(plot) = &args.plot {
        let figure = figure(
            &args,
            &profile,
            &prediction,
            comparison.as_ref(),
            &deformed,
            measured.as_ref(),
        );
        write_section_figure(plot, &figure).map_err(|e| anyhow!("{}: {e}", plot.display()))?;
    }
    print_apply_summary(
        &args,
        &prediction,
        comparison.as_ref(),
        &lengths,
        points.len(),
    );
    Ok(())
}

pub fn check_figure_extension(path: &Path) -> Result<()> {
    let ok = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("svg") || e.eq_ignore_ascii_case("png"));
    if !ok {
        bail!("{}: unknown figure type (use .svg or .png)", path.display());
    }
    Ok(())
}

fn print_apply_summary(
    args: &ApplyArgs,
    prediction: &Prediction,
    comparison: Option<&Comparison>,
    lengths: &InnerLengths,
    written: usize,
) {
    let (first, last) = (
        &prediction.nodes[0],
        &prediction.nodes[prediction.nodes.len() - 1],
    );
    report!(
        "wrote {}: {written} predicted outer points (s {:.1} to {:.1} mm)",
        args.out.display(),
        first.s,
        last.s
    );
    if prediction.reversed {
        report!(
            "  the points of {} run the other way from the reference's: read in reverse",
            args.inner.display()
        );
    }
    if prediction.dropped > 0 {
        report!(
            "  dropped {} repeated point{} from {}",
            prediction.dropped,
            if prediction.dropped == 1 { "" } else { "s" },
            args.inner.display()
        );
    }
    let without = prediction.nodes.len() - written;
    if without + prediction.outside_range > 0 {
        report!(
            "  not predicted: {} profile nodes beyond the deformed curve's ends, {without} without \
a thickness",
            prediction.outside_range
        );
    }
    if let (Some(c), Some(m)) = (comparison, &args.measured) {
        let s = &c.stats;
        report!(
            "  error against {}: mean |e| {:.3} mm, rms {:.3} mm, max |e| {:.3} mm, mean {:+.3} mm \
({} nodes, {} beyond the measured curve)",
            m.display(),
            s.mean_abs_mm,
            s.rms_mm,
            s.max_abs_mm,
            s.mean_mm,
            s.n,
            s.n_excluded
        );
        if let Some(cov) = &c.coverage {
            report!(
                "  measured points to the predicted polyline: mean {:.3} mm, rms {:.3} mm, max \
{:.3} mm ({} points)",
                cov.mean_abs_mm,
                cov.rms_mm,
                cov.max_abs_mm,
                cov.n
            );
        }
    }
    report!(
        "  inner length: reference {:.2} mm, deformed {:.2} mm ({:+.3} %)",
        lengths.total.reference_mm,
        lengths.total.deformed_mm,
        lengths.total.change_percent
    );
}

fn report(
    args: &ApplyArgs,
    prediction: &Prediction,
    comparison: Option<&Comparison>,
    lengths: &InnerLengths,
    profile: &Profile,
) -> ApplyReport {
    let stats = comparison.map(|c| c.stats);
    let predicted = prediction
        .nodes
        .iter()
        .filter(|n| n.outer.is_some())
        .count();
    ApplyReport {
        profile: args.profile.clone(),
        inner: args.inner.clone(),
        measured: args.measured.clone(),
        n: stats.map(|s| s.n),
        n_excluded: stats.map(|s| s.n_excluded),
        mean_mm: stats.map(|s| s.mean_mm),
        mean_abs_mm: stats.map(|s| s.mean_abs_mm),
        rms_mm: stats.map(|s| s.rms_mm),
        max_abs_mm: stats.map(|s| s.max_abs_mm),
        coverage: comparison.and_then(|c| c.coverage),
        inner_length: InnerLengthReport {
            total: lengths.total,
            common: CommonLength {
                change: lengths.common,
                from_s_mm: lengths.common_from_s,
                to_s_mm: lengths.common_to_s,
            },
        },
        neutral_offset_mm: profile.meta.neutral_offset,
        reversed: prediction.reversed,
        n_predicted: predicted,
        n_outside_curve: prediction.outside_range,
        n_without_thickness: prediction.nodes.len() - predicted,
        nodes: prediction
            .nodes
            .iter()
            .enumerate()
            .filter_map(|(i, n)| {
                let p = n.outer?;
                Some(NodeReport {
                    s_mm: n.s,
                    x: p.x,
                    y: p.y,
                    thickness_mm: n.thickness,
                    error_mm: comparison.and_then(|c| c.signed[i]),
                })
            })
            .collect(),
    }
}

fn figure(
    args: &ApplyArgs,
    profile: &Profile,
    prediction: &Prediction,
    comparison: Option<&Comparison>,
    deformed: &treadmap::Curve2,
    measured: Option<&treadmap::Curve2>,
) -> SectionFigure {
    let title = match (comparison, &args.measured) {
        (Some(c), Some(m)) => format!(
            "{} on {} vs {}: mean |error| {:.3} mm, max {:.3} mm",
            file_name(&args.profile),
            file_name(&args.inner),
            file_name(m),
            c.stats.mean_abs_mm,
            c.stats.max_abs_mm
        ),
        _ => format!("{} on {}", file_name(&args.profile), file_name(&args.inner)),
    };
    section_figure(title, profile, prediction, comparison, deformed, measured)
}

/// The figure of one applied section: the reference nodes and their hits, the deformed inner
/// curve, the measured outer curve (when given), the prediction with its errors (when compared)
/// and the thickness profile. Shared by `section apply --plot` and the demo.
pub fn section_figure(
    title: String,
    profile: &Profile,
    prediction: &Prediction,
    comparison: Option<&Comparison>,
    deformed: &treadmap::Curve2,
    measured: Option<&treadmap::Curve2>,
) -> SectionFigure {
    SectionFigure {
        title,
        reference_inner: profile.nodes.iter().map(|n| n.inner).collect(),
        reference_hits: profile
            .nodes
            .iter()
            .filter(|n| n.is_hit())
            .map(|n| (n.inner, n.inner + n.normal * n.thickness))
            .collect(),
        reference_outer: Vec::new(),
        deformed_inner: deformed.points.clone(),
        measured_outer: measured.map(|m| m.points.clone()).unwrap_or_default(),
        predicted: prediction
            .nodes
            .iter()
            .enumerate()
            .filter_map(|(i, n)| Some((n.s, n.outer?, comparison.and_then(|c| c.signed[i]))))
            .collect(),
        thickness: profile
            .nodes
            .iter()
            .filter(|n| n.is_hit())
            .map(|n| (n.s, n.thickness))
            .collect(),
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

#[derive(Args)]
struct ExtractArgs {
    /// Scanned picture of the painted section (PNG: light section on a dark background).
    #[arg(long)]
    image: PathBuf,
    /// Scan resolution (dots per inch); read from the PNG when it states one.
    #[arg(long)]
    dpi: Option<f64>,
    /// Inner curve to write (CSV `x,y`, mm).
    #[arg(long)]
    inner: PathBuf,
    /// Outer curve to write (CSV `x,y`, mm).
    #[arg(long)]
    outer: PathBuf,
    /// Grey level of the boundary in [0, 1] (default: half-way between background and paint).
    #[arg(long)]
    threshold: Option<f32>,
    /// Spacing of the written points (mm; default: one pixel).
    #[arg(long)]
    point_spacing: Option<f64>,
    /// Blur before tracing the contour (pixels, Gaussian sigma).
    #[arg(long, default_value_t = extract::DEFAULT_PRESMOOTH_PX)]
    presmooth: f64,
    /// Smoothing along the traced contour (pixels, Gaussian sigma).
    #[arg(long, default_value_t = extract::DEFAULT_SMOOTHING_PX)]
    smoothing: f64,
}

fn extract(args: ExtractArgs) -> Result<()> {
    for out in [&args.inner, &args.outer] {
        ensure_not_input(out, &[&args.image])?;
        check_output_folder(out)?;
    }
    if args.inner == args.outer {
        bail!(
            "{}: --inner and --outer name the same file",
            args.inner.display()
        );
    }
    if let Some(t) = args.threshold
        && !(t > 0.0 && t < 1.0)
    {
        bail!("--threshold {t}: give a grey level between 0 and 1");
    }
    if let Some(s) = args.point_spacing
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--point-spacing {s}: give a positive spacing in mm");
    }
    if !(args.presmooth >= 0.0 && args.smoothing >= 0.0) {
        bail!("--presmooth and --smoothing are pixel sizes, zero or more");
    }
    let scan = treadmap_io::read_scan_image(&args.image)?;
    let dpi = match (args.dpi, scan.dpi) {
        (Some(d), _) => d,
        (None, Some(d)) => d,
        (None, None) => bail!(
            "{}: the file states no resolution; give it with --dpi",
            args.image.display()
        ),
    };
    if !(dpi.is_finite() && dpi > 0.0) {
        bail!("--dpi {dpi}: give a positive resolution");
    }
    let options = extract::ExtractOptions {
        mm_per_pixel: extract::MM_PER_INCH / dpi,
        threshold: args.threshold,
        point_spacing: args.point_spacing,
        presmooth_px: args.presmooth,
        smoothing_px: args.smoothing,
    };
    let found = extract::extract_section(&scan.image, &options)
        .map_err(|p| anyhow!("{}: {p}", args.image.display()))?;
    treadmap_io::write_curve(&args.inner, &found.inner)?;
    if let Err(e) = treadmap_io::write_curve(&args.outer, &found.outer) {
        // No partial output: the inner curve goes if the outer cannot be written.
        let _ = std::fs::remove_file(&args.inner);
        return Err(e.into());
    }
    println!(
        "wrote {} ({} points, {:.1} mm) and {} ({} points, {:.1} mm)",
        args.inner.display(),
        found.inner.len(),
        found.inner.polyline_length(),
        args.outer.display(),
        found.outer.len(),
        found.outer.polyline_length()
    );
    println!(
        "  {} × {} pixels at {dpi} dpi ({:.4} mm per pixel); threshold {:.3} between background \
{:.3} and paint {:.3}; {} light region{}, the largest taken",
        scan.image.width,
        scan.image.height,
        extract::MM_PER_INCH / dpi,
        found.threshold,
        found.background_level,
        found.paint_level,
        found.regions,
        if found.regions == 1 { "" } else { "s" }
    );
    println!(
        "  beads at ({:.1}, {:.1}) and ({:.1}, {:.1}) mm; section area {:.0} mm², mean thickness \
{:.1} mm",
        found.beads[0].x,
        found.beads[0].y,
        found.beads[1].x,
        found.beads[1].y,
        found.area_mm2,
        found.mean_thickness
    );
    Ok(())
}
