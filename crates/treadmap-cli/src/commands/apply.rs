//! `treadmap apply`: a measured inner cloud of a loaded tyre and the tags seen in it, plus the
//! map → the estimated deformed outer tread, as a PLY mesh in the measurement's frame.

use crate::inputs::{UnitsFix, read_cloud_mm, read_measured_mm, read_scan_mm, read_tags_mm};
use crate::paths::{ensure_none_is_input, ensure_not_input};
use crate::report::{self, report};
use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use treadmap::apply::{
    ApplyError, ApplySettings, Estimator, FrameEstimate, Method, Obstacle, RowAnchor, SectionTurn,
};
use treadmap::compare::{TurnFit, TurnFitError, TurnFitSettings, fit_section_turn};
use treadmap::geometry::{Plane, pose_from_rows, pose_to_rows};
use treadmap::spatial::{MeshSurface, Orientation};
use treadmap::units::LengthUnit;
use treadmap_io::WriteOptions;
use treadmap_io::frames::FrameObstacle;

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum MethodArg {
    /// Offset each node along its normal by the map's thickness.
    Map,
    /// Carry the full-resolution reference outer mesh (needs --reference-outer).
    Shell,
    /// One uniform thickness (the baseline).
    Constant,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum RowAnchorArg {
    /// Each row runs out from its node at the middle of the contact.
    Contact,
    /// Each row is fitted between its first and last node (before stop 20).
    Ends,
}

#[derive(Args)]
pub struct ApplyArgs {
    /// Thickness map from `treadmap bake` (.tif).
    #[arg(long)]
    map: PathBuf,
    /// Measured inner surface of the loaded tyre: a point cloud (PLY, XYZ/CSV, …), mm.
    #[arg(long, required_unless_present = "frames", conflicts_with = "frames")]
    inner: Option<PathBuf>,
    /// Tags seen in the measurement (`id,x,y,z` CSV, same frame as the cloud), mm.
    #[arg(long, required_unless_present = "frames", conflicts_with = "frames")]
    tags: Option<PathBuf>,
    /// Many frames with one map: a CSV list with the columns `inner` and `tags` (paths
    /// relative to the list; an optional `name` column gives each estimate's file name,
    /// `.ply` added unless it is there, default the cloud's). --out is then a folder: one
    /// PLY estimate per frame and `frames.csv`, each frame's summary.
    #[arg(long, conflicts_with = "json")]
    frames: Option<PathBuf>,
    /// Output estimate (.ply keeps every field; .obj/.stl/.xyz keep what they can); with
    /// --frames, a folder.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value_t = MethodArg::Map)]
    method: MethodArg,
    /// The reference outer surface the map was baked with (shell method), as scanned.
    #[arg(long)]
    reference_outer: Option<PathBuf>,
    /// Thickness of the constant method (mm); default: the map's mean over the tread.
    #[arg(long)]
    thickness: Option<f64>,
    /// A known rig pose instead of the tag fit: `wheel_from_camera` as 16 numbers (4×4,
    /// row-major; text or JSON), taking measurement points into the map's wheel frame.
    #[arg(long)]
    rig_pose: Option<PathBuf>,
    /// Do not refine the tag pose on the undeformed part of the cloud.
    #[arg(long)]
    no_refine: bool,
    /// Largest gap in the cloud (mm) the smooth surface may bridge.
    #[arg(long)]
    max_gap: Option<f64>,
    /// Smoothing length of the cloud (mm; standard deviation of the Gaussian).
    #[arg(long)]
    smoothing: Option<f64>,
    /// How far the sections turn with the deformed centreline (0: meridian planes through
    /// the axle, as baked; −1: perpendicular to the deformed centreline; positive: the other
    /// way). +0.4 suits the synthetic agri tyre, 0 the suv; see BENCHMARKS.md. Two numbers
    /// `MINUS_V,PLUS_V` turn the two sides of the centreline (v < 0, v > 0) by their own
    /// amounts, as a load off the centre needs.
    #[arg(long, default_value = "0", allow_hyphen_values = true, value_parser = section_turn)]
    section_turn: SectionTurn,
    /// Leave every node on its station's section. By default each row of nodes (constant v)
    /// is moved along itself so that it stretches as the centreline does: a flattened tyre
    /// draws its shoulders towards the middle of the contact, which the sections alone miss.
    #[arg(long)]
    nodes_on_sections: bool,
    /// With --method shell and --obstacle: leave the lug walls where the unloaded tread has
    /// them. By default the walls of pressed lugs bulge out by the volume the obstacle
    /// pressed out of their tops (rubber keeps its volume).
    #[arg(long)]
    no_bulge: bool,
    /// Spacing (mm) the deformed inner surface is found at when the map's nodes are finer:
    /// by default the cloud's own resolution (its 2 mm grid), the chart then carried to the
    /// map's nodes, each offset by its own thickness (a 1 mm map's frame in about half the
    /// time; see BENCHMARKS.md, "The chart at the cloud's resolution"). 0: at the map's nodes.
    #[arg(long, allow_hyphen_values = true, value_parser = super::non_negative)]
    chart_spacing: Option<f64>,
    /// Keep the frame's smoothed surface as smoothed. By default its rounding of bends is
    /// taken out again by twicing (2·S − S∘S): of the positions (map and constant methods)
    /// and, where it stands far above its noise, of the normals (every method). See
    /// BENCHMARKS.md, "The bake's rounded shoulders, and the frame's".
    #[arg(long)]
    no_sharpen: bool,
    /// Where each row of nodes is laid out from: `contact` (default) keeps the node at the
    /// middle of the contact (where the centreline came in most) where its section put it
    /// and runs the row out from there; `ends` keeps the row's first and last node, far out
    /// in the view, as before. A frame without a contact is anchored at the ends.
    #[arg(
        long,
        value_enum,
        default_value = "contact",
        conflicts_with = "nodes_on_sections"
    )]
    row_anchor: RowAnchorArg,
    /// Fit the section turn to this frame's measured outside (a mesh, same frame and units as
    /// the cloud): the frame is estimated at several turns, each aligned to it by ICP, and the
    /// turn of least RMS is kept and printed. Use it once per tyre, then give the printed
    /// turn to --section-turn for the other frames.
    #[arg(long, conflicts_with_all = ["frames", "section_turn"])]
    fit_section_turn: Option<PathBuf>,
    /// With --fit-section-turn: after the one turn, fit each side of the centreline on its
    /// own (about twice as many estimates), for a load off the centre.
    #[arg(long, requires = "fit_section_turn")]
    turn_per_side: bool,
    /// A rigid obstacle the tread stands on, in the measurement's frame and units: a plane
    /// `A,B,C,D` (A·x + B·y + C·z + D = 0, either orientation) or a mesh (PLY, OBJ, STL) of
    /// a plate, cleat or road. The rubber stops where each node's normal meets it, and the
    /// estimate gets a `compression` field (mm). With --frames, the frames whose list gives
    /// no `obstacle` stand on this one.
    #[arg(long, allow_hyphen_values = true, value_parser = ObstacleArg::parse)]
    obstacle: Option<ObstacleArg>,
    /// Also write the summary as JSON; `-` for standard output, the report lines then on
    /// standard error.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Units of the cloud, tags and reference outer (m, cm, mm, in); scaled to mm.
    #[arg(long, value_parser = |s: &str| s.parse::<LengthUnit>())]
    units: Option<LengthUnit>,
}

/// A rig pose file: the 16 numbers of a 4×4 row-major matrix, in any text layout.
fn read_rig_pose(path: &Path) -> Result<nalgebra::Isometry3<f64>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let numbers: Vec<f64> = text
        .split(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow!("{}: not a list of numbers", path.display()))?;
    if numbers.len() != 16 {
        bail!(
            "{}: a rig pose is a 4×4 matrix (16 numbers), found {}",
            path.display(),
            numbers.len()
        );
    }
    let rows: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| numbers[4 * r + c]));
    pose_from_rows(&rows).ok_or_else(|| {
        anyhow!(
            "{}: not a rigid transform (the rotation must be orthonormal, the last row 0 0 0 1)",
            path.display()
        )
    })
}

/// `--obstacle`: four numbers are a plane, anything else a mesh file.
#[derive(Clone)]
enum ObstacleArg {
    /// The plane, and the text it was given as (for messages).
    Plane(Plane, String),
    Mesh(PathBuf),
}

impl ObstacleArg {
    fn parse(text: &str) -> Result<ObstacleArg, String> {
        let numbers: Option<Vec<f64>> = text
            .split(',')
            .map(|v| v.trim().parse::<f64>().ok())
            .collect();
        match numbers {
            Some(v) if v.len() == 4 => Plane::from_coefficients([v[0], v[1], v[2], v[3]])
                .map(|plane| ObstacleArg::Plane(plane, text.to_string()))
                .ok_or_else(|| {
                    format!(
                        "`{text}`: the plane has no normal (A, B, C must be finite and not all 0)"
                    )
                }),
            Some(v) if text.contains(',') => Err(format!(
                "`{text}`: a plane is four numbers A,B,C,D, not {}",
                v.len()
            )),
            _ => Ok(ObstacleArg::Mesh(PathBuf::from(text))),
        }
    }

    /// What an error about the obstacle names.
    fn describe(&self) -> String {
        match self {
            ObstacleArg::Plane(_, text) => format!("--obstacle {text}"),
            ObstacleArg::Mesh(path) => path.display().to_string(),
        }
    }

    fn read(&self, units: Option<LengthUnit>) -> Result<Obstacle> {
        match self {
            // A plane's D is a length, in the --units of the other inputs.
            ObstacleArg::Plane(p, _) => Ok(Obstacle::Plane(Plane {
                normal: p.normal,
                offset: p.offset * units.map_or(1.0, LengthUnit::millimetres_per_unit),
            })),
            ObstacleArg::Mesh(path) => {
                let mesh = read_scan_mm(path, units)?;
                if mesh.faces.is_empty() {
                    bail!(
                        "{}: the obstacle must be a triangle mesh (this file has no faces)",
                        path.display()
                    );
                }
                let obstacle = Obstacle::from_mesh(&mesh);
                if let Obstacle::Mesh(mesh) = &obstacle
                    && mesh.is_empty()
                {
                    bail!(
                        "{}: every face of the obstacle is degenerate",
                        path.display()
                    );
                }
                Ok(obstacle)
            }
        }
    }
}

fn positive(name: &str, value: Option<f64>) -> Result<Option<f64>> {
    match value {
        Some(v) if !(v.is_finite() && v > 0.0) => {
            bail!("--{name} must be a positive number of mm, not {v}")
        }
        other => Ok(other),
    }
}

/// A section turn between −1 and 1, or one for each side of the centreline.
fn section_turn(text: &str) -> Result<SectionTurn, String> {
    let turns: Vec<Option<f64>> = text
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| (-1.0..=1.0).contains(v))
        })
        .collect();
    match turns[..] {
        [Some(t)] => Ok(SectionTurn::uniform(t)),
        [Some(minus_v), Some(plus_v)] => Ok(SectionTurn { minus_v, plus_v }),
        _ => Err(format!(
            "must be a number from -1 to 1, or two of them (v < 0, v > 0 sides) separated by a comma, not {text}"
        )),
    }
}

/// The settings the options ask for.
fn settings(args: &ApplyArgs) -> Result<ApplySettings> {
    let thickness = positive("thickness", args.thickness)?;
    let max_gap = positive("max-gap", args.max_gap)?;
    let smoothing = positive("smoothing", args.smoothing)?;
    let mut settings = ApplySettings {
        method: match args.method {
            MethodArg::Map => Method::Map,
            MethodArg::Shell => Method::Shell,
            MethodArg::Constant => Method::Constant {
                thickness_mm: thickness,
            },
        },
        ..ApplySettings::default()
    };
    if args.no_refine {
        settings.refine = None;
    }
    if let Some(g) = max_gap {
        settings.surface.max_gap_mm = g;
    }
    if let Some(s) = smoothing {
        settings.surface.smoothing_mm = s;
    }
    if let Some(spacing) = args.chart_spacing {
        settings.chart_spacing_mm = spacing;
    }
    settings.section_turn = args.section_turn;
    settings.row_strain = !args.nodes_on_sections;
    settings.bulge = !args.no_bulge;
    settings.surface.sharpen_positions = !args.no_sharpen;
    settings.surface.sharpen_bends = !args.no_sharpen;
    settings.row_anchor = match args.row_anchor {
        RowAnchorArg::Contact => RowAnchor::Contact,
        RowAnchorArg::Ends => RowAnchor::Ends,
    };
    if let Some(pose) = &args.rig_pose {
        settings.rig_pose = Some(read_rig_pose(pose)?);
    }
    Ok(settings)
}

/// The file an estimator error is about: the map, the reference outer, the tags or the cloud.
fn error_on_file(e: ApplyError, args: &ApplyArgs, tags: &Path, inner: &Path) -> anyhow::Error {
    let file = match &e {
        ApplyError::MapWithoutSurface
        | ApplyError::Profile(_)
        | ApplyError::MapFrame
        | ApplyError::MapWithoutTags
        | ApplyError::NoConstant => &args.map,
        ApplyError::Shell(_) => args.reference_outer.as_ref().unwrap_or(&args.map),
        ApplyError::Registration(_) => tags,
        ApplyError::Obstacle(_) => {
            if let Some(obstacle) = &args.obstacle {
                return anyhow!("{}: {e}", obstacle.describe());
            }
            inner
        }
        _ => inner,
    };
    anyhow!("{}: {e}", file.display())
}

/// The map (and the reference outer, for the shell method) made ready for estimating.
fn estimator(args: &ApplyArgs, settings: ApplySettings) -> Result<Estimator> {
    let map = treadmap_io::map::read_map(&args.map)?;
    let outer = match (&args.reference_outer, args.method) {
        (Some(path), MethodArg::Shell) => Some(read_scan_mm(path, args.units)?),
        _ => None,
    };
    // Errors of the map itself name no frame's files.
    let mut estimator = Estimator::new(&map, outer.as_ref(), settings)
        .map_err(|e| error_on_file(e, args, &args.map, &args.map))?;
    if let Some(obstacle) = &args.obstacle {
        estimator.set_obstacle(Some(obstacle.read(args.units)?));
    }
    Ok(estimator)
}

fn write_options(method: &str) -> WriteOptions {
    WriteOptions {
        comments: vec![format!(
            "treadmap {} apply --method {method}: estimated outer surface, measurement frame, mm",
            env!("CARGO_PKG_VERSION"),
        )],
        ..WriteOptions::default()
    }
}

/// The inputs every frame shares: the map, and the reference outer and obstacle mesh when
/// given.
fn shared_inputs(args: &ApplyArgs) -> Vec<&Path> {
    let obstacle = match &args.obstacle {
        Some(ObstacleArg::Mesh(path)) => Some(path.as_path()),
        _ => None,
    };
    std::iter::once(args.map.as_path())
        .chain(args.reference_outer.as_deref())
        .chain(obstacle)
        .collect()
}

pub fn run(args: ApplyArgs) -> Result<()> {
    report::route_for_json(args.json.as_deref());
    if args.method == MethodArg::Shell && args.reference_outer.is_none() {
        bail!(
            "--method shell needs --reference-outer (the reference outer surface the map was baked with)"
        );
    }
    match (&args.frames, &args.inner, &args.tags) {
        (Some(list), _, _) => run_frames(&args, list),
        (None, Some(inner), Some(tags)) => run_one(&args, inner, tags),
        _ => bail!("give --inner and --tags, or --frames"),
    }
}

/// One frame: `--inner`, `--tags` → `--out`.
fn run_one(args: &ApplyArgs, inner: &Path, tags_path: &Path) -> Result<()> {
    // Everything that can be checked before reading a file.
    let mut inputs = shared_inputs(args);
    inputs.extend([inner, tags_path]);
    inputs.extend(args.fit_section_turn.as_deref());
    ensure_not_input(&args.out, &inputs)?;
    if let Some(json) = &args.json {
        ensure_not_input(json, &inputs)?;
    }
    if treadmap_io::ScanFormat::from_path(&args.out).is_none() {
        bail!(
            "{}: unknown output type (use .ply, .obj, .stl, .xyz, .csv or .txt)",
            args.out.display()
        );
    }
    let settings = settings(args)?;
    let mut estimator = estimator(args, settings)?;
    let cloud = read_cloud_mm(inner, args.units)?;
    let tags = read_tags_mm(tags_path, args.units)?;
    let turn_fit = match &args.fit_section_turn {
        Some(path) => Some(fit_turn(
            args,
            &mut estimator,
            &cloud,
            &tags,
            path,
            tags_path,
            inner,
        )?),
        None => None,
    };
    let estimate = estimator
        .estimate(cloud.positions(), &tags)
        .map_err(|e| error_on_file(e, args, tags_path, inner))?;
    if estimate.mesh.vertices.is_empty() {
        bail!(
            "{}: no node of the map was found on the measured surface",
            inner.display()
        );
    }
    let s = &estimate.summary;
    // Render the JSON before writing anything, so a failure leaves no output.
    let json = match &args.json {
        Some(_) => Some(serde_json::to_string_pretty(&serde_json::json!({
            "summary": s,
            "wheel_from_camera": pose_to_rows(&estimate.wheel_from_camera),
            "section_turn": estimator.settings().section_turn,
            "row_strain": estimator.settings().row_strain,
            "row_anchor": estimator.settings().row_anchor,
            "section_turn_fit": turn_fit,
        }))?),
        None => None,
    };
    treadmap_io::write_scan(&args.out, &estimate.mesh, &write_options(&s.method))?;
    if let (Some(path), Some(json)) = (&args.json, json) {
        report::write_json(path, json.as_bytes())?;
    }
    report!(
        "wrote {}: {} vertices, {} faces (method {})",
        args.out.display(),
        estimate.mesh.vertices.len(),
        estimate.mesh.faces.len(),
        s.method
    );
    for line in summary_lines(s) {
        report!("  {line}");
    }
    if let (Some(fit), Some(path)) = (&turn_fit, &args.fit_section_turn) {
        let within = TurnFitSettings::default().within_mm;
        let (best, meridian) = (&fit.best, &fit.meridian);
        if fit.decisive {
            report!(
                "  section turn fitted to {}: {} (RMS {:.3} mm against it after ICP, {:.1} % within {within} mm; the meridian sections {:.3} mm, {:.1} %), {} turns tried; give --section-turn {} for this tyre's other frames",
                path.display(),
                fit.section_turn,
                best.rms_mm,
                100.0 * best.fraction_within,
                meridian.rms_mm,
                100.0 * meridian.fraction_within,
                fit.trials.len(),
                fit.section_turn.to_arg()
            );
        } else {
            report!(
                "  section turn: {} does not tell the turns apart (RMS {:.3} mm at the best, {}, against {:.3} mm with the meridian sections; {} turns tried), so the meridian sections are kept (turn 0)",
                path.display(),
                best.rms_mm,
                best.section_turn,
                meridian.rms_mm,
                fit.trials.len()
            );
        }
    }
    if let Some(denoise) = estimator.shell_denoise() {
        report!("  reference outer heights: {denoise}");
    }
    Ok(())
}

/// `--fit-section-turn`: the estimator's turn fitted to the frame's measured outside.
fn fit_turn(
    args: &ApplyArgs,
    estimator: &mut Estimator,
    cloud: &treadmap::TriangleMesh,
    tags: &treadmap::TagSet,
    measured_path: &Path,
    tags_path: &Path,
    inner: &Path,
) -> Result<TurnFit> {
    let (measured, _) = read_measured_mm(measured_path, args.units, UnitsFix::PassUnits)?;
    let surface = MeshSurface::new(&measured, Orientation::AsWound)
        .map_err(|e| anyhow!("{}: {e}", measured_path.display()))?;
    fit_section_turn(
        estimator,
        cloud.positions(),
        tags,
        &surface,
        &TurnFitSettings {
            per_side: args.turn_per_side,
            ..TurnFitSettings::default()
        },
    )
    .map_err(|e| match e {
        TurnFitError::Apply(e) => error_on_file(e, args, tags_path, inner),
        TurnFitError::EmptyEstimate { .. } => anyhow!("{}: {e}", inner.display()),
        other => anyhow!("{}: {other}", measured_path.display()),
    })
}

/// The per-frame summary table `--frames` writes.
const FRAME_TABLE: &str = "frames.csv";

/// The most frames estimated side by side: each holds its cloud, the estimator's buffers and
/// its estimate (80 MB more peak memory per frame for the synthetic 300 000-point frames),
/// so many cores do not take many GB.
const MAX_FRAMES_SIDE_BY_SIDE: usize = 8;

/// Many frames with one map: `--frames LIST` → a folder of estimates and `frames.csv`.
/// Frames are estimated side by side, one to a core (see [`Estimator`]), each read, estimated
/// and written by the core it is on; the table is written in the list's order.
/// Everything is assembled in a hidden folder and moved into place when every frame has been
/// estimated: a frame that fails stops the run and leaves the output folder as it was.
fn run_frames(args: &ApplyArgs, list: &Path) -> Result<()> {
    let frames = treadmap_io::read_frame_list(list)?;
    let settings = settings(args)?;
    // No estimate may replace an input (the output folder may hold the frames).
    let estimate_path = |name: &str| args.out.join(format!("{name}.ply"));
    let mut inputs = shared_inputs(args);
    inputs.push(list);
    for f in &frames {
        inputs.push(&f.inner);
        inputs.push(&f.tags);
        if let Some(FrameObstacle::Mesh(path)) = &f.obstacle {
            inputs.push(path);
        }
    }
    let outputs: Vec<PathBuf> = std::iter::once(args.out.join(FRAME_TABLE))
        .chain(frames.iter().map(|f| estimate_path(&f.name)))
        .collect();
    ensure_none_is_input(outputs.iter().map(PathBuf::as_path), &inputs)?;
    let method = settings.method.name();
    let estimator = estimator(args, settings)?;
    let default_obstacle = estimator.obstacle().cloned();
    // The frame's own file first, then where the frame is in the list.
    let in_frame = |k: usize, e: anyhow::Error| {
        anyhow!(
            "{e:#} ({} line {}, frame {} of {})",
            list.display(),
            frames[k].line,
            k + 1,
            frames.len()
        )
    };
    // Every frame's obstacle before any frame is estimated, each mesh read once however many
    // frames stand on it: a bad one stops the run before the work.
    let mut meshes: Vec<(PathBuf, Obstacle)> = Vec::new();
    let mut obstacles = Vec::with_capacity(frames.len());
    for (k, f) in frames.iter().enumerate() {
        obstacles.push(match &f.obstacle {
            None => None,
            Some(cell) => Some(
                frame_obstacle(cell, &mut meshes, args.units)
                    .map_err(|e| in_frame(k, anyhow!("{e:#}")))?,
            ),
        });
    }
    let staged = treadmap_io::StagedOutput::new(&args.out, ".treadmap-apply-", "the estimates")?;
    let bar = crate::commands::progress_bar(frames.len() as u64);
    let mut table = String::from(
        "name,inner,vertices,nodes,nodes_valid,nodes_bridged,nodes_holes,points_used,points_non_finite,tags_used,tags_rejected,registration_rms_mm,refinement_rms_mm,estimate_ms,pressed,max_compression_mm\n",
    );
    let side_by_side = rayon::current_num_threads()
        .min(MAX_FRAMES_SIDE_BY_SIDE)
        .min(frames.len())
        .max(1);
    let mut workers: Vec<(Estimator, FrameEstimate)> = (0..side_by_side)
        .map(|_| (estimator.clone(), FrameEstimate::default()))
        .collect();
    drop(estimator);
    let (mut estimating, mut meshing) = (std::time::Duration::ZERO, std::time::Duration::ZERO);
    let started = std::time::Instant::now();
    let order: Vec<usize> = (0..frames.len()).collect();
    for batch in order.chunks(side_by_side) {
        let done: Vec<Result<EstimatedFrame>> = workers
            .par_iter_mut()
            .zip(batch)
            .map(|((estimator, frame), &k)| {
                let f = &frames[k];
                let own_obstacle = obstacles[k].as_ref();
                estimator.set_obstacle(
                    own_obstacle
                        .map(|(o, _)| o.clone())
                        .or_else(|| default_obstacle.clone()),
                );
                let estimated = estimate_frame(FrameJob {
                    args,
                    frame: f,
                    own_obstacle: own_obstacle.map(|(_, what)| what.as_str()),
                    estimator,
                    buffers: frame,
                    out: &staged.path(&format!("{}.ply", f.name)),
                    method,
                });
                estimated.map_err(|e| in_frame(k, e))
            })
            .collect();
        for (&k, done) in batch.iter().zip(done) {
            let done = done?;
            estimating += done.estimating;
            meshing += done.meshing;
            table.push_str(&frame_row(&frames[k], &done));
            bar.inc(1);
        }
    }
    treadmap_io::write_bytes_atomically(&staged.path(FRAME_TABLE), table.as_bytes())?;
    staged.finish()?;
    bar.finish_and_clear();
    let n = frames.len() as f64;
    report!(
        "wrote {} estimates (method {method}) and {FRAME_TABLE} into {}",
        frames.len(),
        args.out.display()
    );
    let at_once = match side_by_side {
        1 => "one at a time".to_string(),
        k => format!("{k} side by side"),
    };
    report!(
        "  {:.1} frames/s with reading and writing, {at_once}; a frame took {:.2} ms to estimate and {:.2} ms to mesh on its core",
        n / started.elapsed().as_secs_f64().max(f64::MIN_POSITIVE),
        estimating.as_secs_f64() * 1e3 / n,
        meshing.as_secs_f64() * 1e3 / n,
    );
    Ok(())
}

/// One frame of a list for the core it is estimated on.
struct FrameJob<'a> {
    args: &'a ApplyArgs,
    frame: &'a treadmap_io::frames::FrameEntry,
    /// What the frame's own obstacle is called in errors (`None`: --obstacle's, or none).
    own_obstacle: Option<&'a str>,
    estimator: &'a mut Estimator,
    buffers: &'a mut FrameEstimate,
    out: &'a Path,
    method: &'a str,
}

/// A frame estimated and written: what its row of `frames.csv` says.
struct EstimatedFrame {
    vertices: usize,
    summary: treadmap::apply::EstimateSummary,
    estimating: std::time::Duration,
    meshing: std::time::Duration,
}

/// Reads one frame of a list, estimates it and writes its estimate (errors name its files,
/// not yet its line).
fn estimate_frame(job: FrameJob) -> Result<EstimatedFrame> {
    let FrameJob {
        args,
        frame: f,
        own_obstacle,
        estimator,
        buffers,
        out,
        method,
    } = job;
    let cloud = read_cloud_mm(&f.inner, args.units)?;
    let tags = read_tags_mm(&f.tags, args.units)?;
    let clock = std::time::Instant::now();
    estimator
        .estimate_into(cloud.positions(), &tags, buffers)
        .map_err(|e| match (&e, own_obstacle) {
            (ApplyError::Obstacle(_), Some(what)) => anyhow!("{what}: {e}"),
            _ => error_on_file(e, args, &f.tags, &f.inner),
        })?;
    let estimating = clock.elapsed();
    let clock = std::time::Instant::now();
    let estimate = estimator.mesh_of(buffers);
    let meshing = clock.elapsed();
    if estimate.mesh.vertices.is_empty() {
        bail!(
            "{}: no node of the map was found on the measured surface",
            f.inner.display()
        );
    }
    treadmap_io::write_scan(out, &estimate.mesh, &write_options(method))?;
    Ok(EstimatedFrame {
        vertices: estimate.mesh.vertices.len(),
        summary: estimate.summary,
        estimating,
        meshing,
    })
}

/// A frame's row of `frames.csv`.
fn frame_row(f: &treadmap_io::frames::FrameEntry, done: &EstimatedFrame) -> String {
    let s = &done.summary;
    let ids = |ids: &[u32]| ids.iter().map(u32::to_string).collect::<Vec<_>>().join(" ");
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{:.4},{:.4},{:.2},{}\n",
        f.name,
        csv_cell(&f.inner.display().to_string()),
        done.vertices,
        s.nodes,
        s.nodes_valid,
        s.nodes_bridged,
        s.nodes_holes,
        s.points_used,
        s.points_non_finite,
        ids(&s.tags_used),
        ids(&s.tags_rejected),
        s.registration_rms_mm,
        s.refinement_rms_mm,
        done.estimating.as_secs_f64() * 1e3,
        s.obstacle.as_ref().map_or(",".into(), |o| format!(
            "{},{:.4}",
            o.pressed, o.max_compression_mm
        ))
    )
}

/// A frame's own obstacle, and what its errors name (a mesh is read once for all frames).
fn frame_obstacle(
    cell: &FrameObstacle,
    meshes: &mut Vec<(PathBuf, Obstacle)>,
    units: Option<LengthUnit>,
) -> Result<(Obstacle, String)> {
    match cell {
        FrameObstacle::Plane(coefficients) => {
            let text = coefficients.map(|c| c.to_string()).join(" ");
            let plane = Plane::from_coefficients(*coefficients).ok_or_else(|| {
                anyhow!("obstacle plane {text}: no normal (A, B, C must not all be 0)")
            })?;
            let obstacle = ObstacleArg::Plane(plane, text.clone()).read(units)?;
            Ok((obstacle, format!("obstacle plane {text}")))
        }
        FrameObstacle::Mesh(path) => {
            if let Some((_, o)) = meshes.iter().find(|(p, _)| p == path) {
                return Ok((o.clone(), path.display().to_string()));
            }
            let obstacle = ObstacleArg::Mesh(path.clone()).read(units)?;
            meshes.push((path.clone(), obstacle.clone()));
            Ok((obstacle, path.display().to_string()))
        }
    }
}

/// A CSV cell, quoted when it holds a separator or a quote.
fn csv_cell(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The summary of an estimate as the lines `treadmap apply` prints (also the demo's notes).
pub fn summary_lines(s: &treadmap::apply::EstimateSummary) -> Vec<String> {
    let mut lines = vec![format!(
        "nodes {} in view: {} on surface ({} bridged, {} beyond holes their sections were carried over), {} holes{}; points {} used of {}{}",
        s.nodes,
        s.nodes_valid,
        s.nodes_bridged,
        s.nodes_beyond_holes,
        s.nodes_holes,
        if s.nodes_off_rows > 0 {
            format!(
                " ({} of them moved along their rows into a hole or out of the view)",
                s.nodes_off_rows
            )
        } else {
            String::new()
        },
        s.points_used,
        s.points,
        if s.points_non_finite > 0 {
            format!(
                " ({} with non-finite coordinates left out)",
                s.points_non_finite
            )
        } else {
            String::new()
        }
    )];
    if let Some([du, dv]) = s.chart_spacing_mm {
        lines.push(format!(
            "chart: found at nodes {du:.2} mm × {dv:.2} mm apart (the cloud's resolution) and carried to the map's"
        ));
    }
    if s.rig_pose_given {
        lines.push(format!(
            "pose: rig pose given; {} tags anchored u",
            s.anchors
        ));
    } else {
        lines.push(format!(
            "registration: centre plane RMS {:.3} mm; {} tags place it in the plane {:?} (RMS {:.2} mm, cut-off {:.1} mm), moved with the load {:?}{}; {} tags anchored u",
            s.registration_plane_rms_mm,
            s.tags_used.len(),
            s.tags_used,
            s.registration_rms_mm,
            s.registration_agreement_mm,
            s.tags_rejected,
            if s.refined_on_cloud {
                format!(", refined on the cloud (RMS {:.3} mm)", s.refinement_rms_mm)
            } else {
                String::new()
            },
            s.anchors
        ));
    }
    if let Some(t) = s.constant_thickness_mm {
        lines.push(format!("constant thickness {t:.3} mm"));
    }
    if let Some(o) = &s.obstacle {
        let what = if s.method == "shell" {
            "vertices"
        } else {
            "nodes"
        };
        lines.push(if o.pressed == 0 {
            format!("obstacle: no {what} reach it")
        } else {
            format!(
                "obstacle: {} {what} pressed onto it, compression up to {:.2} mm (mean {:.2} mm){}",
                o.pressed,
                o.max_compression_mm,
                o.mean_compression_mm,
                if o.inner_beyond > 0 {
                    format!("; {} nodes' inner surface beyond it", o.inner_beyond)
                } else {
                    String::new()
                }
            )
        });
    }
    lines
}
