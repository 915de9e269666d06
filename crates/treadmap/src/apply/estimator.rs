//! The frame loop: build an [`Estimator`] once per map, then estimate frame after frame.
//!
//! Per frame: register the measurement (tags, then the undeformed part of the cloud, or a
//! known rig pose), bin and smooth the cloud over the reference profile, find the map's nodes
//! again on it, and offset them (map, constant) or carry the reference outer mesh (shell).
//! Buffers live in the estimator and are reused; after the first frame a map or constant
//! estimate allocates nothing but the small per-frame tag lists.

use super::centreline_shift::{CentrelineShift, TagShift};
use super::deformed_chart::{
    ChartError, DeformedChart, NodeGrid, NodeOffset, SectionTurn, TagAnchor,
};
use super::fine_nodes::FineNodes;
use super::node_buffers::NodeBuffers;
use super::obstacle::{COMPRESSION_FIELD, Obstacle, ObstacleCutsLiner, PressSummary, press_nodes};
use super::polar_profile::{PolarProfile, PolarProfileError};
use super::register::{
    RegistrationError, SurfaceFitSettings, SurfaceRefiner, TagFitSettings, register_tags,
};
use super::rim_normals::{RimNodes, RimNormals};
use super::row_strain::{ReferenceRowLengths, RowAnchor, RowStrain};
use super::shell::{ShellCoordinates, ShellError};
use super::surface_grid::{SurfaceGrid, SurfaceGridSettings};
use crate::bake::{CellStatus, ThicknessMap};
use crate::chart::{ChartGrid, Interp1};
use crate::geometry::{
    Point, PointCloud, ScalarField, ScalarType, Tag, TagSet, TriangleMesh, Vector, is_finite_point,
    pose_from_rows,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;

/// A row of the map counts towards the mean meridian profile when at least this share of
/// its columns has reference surface.
const PROFILE_ROW_COVERAGE: f64 = 0.5;
/// The constant method's default thickness is the mean of the map over the central share of
/// its rows (the tread, not the sidewalls or beads).
const CONSTANT_CENTRAL_ROWS: f64 = 0.5;

/// How each node becomes a point of the outer surface.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Offset each node along its normal by the map's thickness (the paper's method).
    Map,
    /// Carry every vertex of the reference outer mesh through the deformation in shell
    /// coordinates (u, v, h) over the inner surface: sharp lug walls and edges.
    Shell,
    /// One uniform thickness (the earlier approach in the literature): the baseline.
    /// `None` takes the mean of the map over its central rows (the tread).
    Constant { thickness_mm: Option<f64> },
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Map => "map",
            Method::Shell => "shell",
            Method::Constant { .. } => "constant",
        }
    }
}

/// Everything an estimate can be tuned by; the defaults suit a DIC cloud with σ 0.2–0.5 mm.
#[derive(Clone, Debug, PartialEq)]
pub struct ApplySettings {
    pub method: Method,
    pub surface: SurfaceGridSettings,
    pub tags: TagFitSettings,
    /// Refinement of the tag pose on the undeformed part of the cloud; `None`: tags only.
    pub refine: Option<SurfaceFitSettings>,
    /// A known `wheel_from_camera` (rig calibration) instead of the tag fit.
    pub rig_pose: Option<Isometry3<f64>>,
    /// How far sections turn with the deformed centreline (see
    /// [`DeformedChart::section_turn`]); 0 keeps the meridian planes.
    pub section_turn: SectionTurn,
    /// Whether each row of nodes (constant v) is stretched as the centreline is (see
    /// [`super::row_strain`]; the default); `false` leaves every node on its station's
    /// section, as before.
    pub row_strain: bool,
    /// Where each row is laid out from when the rows are stretched ([`RowAnchor`]).
    pub row_anchor: RowAnchor,
    /// Whether the nodes at the rim of a hole take the normal of the plane through their
    /// neighbours (see [`super::rim_normals`]; the default).
    pub rim_normals: bool,
    /// With the shell method and an obstacle: whether the walls of pressed lugs bulge out by
    /// the volume the obstacle took (see [`super::bulge`]; the default). `false` leaves them
    /// where the unloaded tread has them.
    pub bulge: bool,
    /// Spacing (mm) the deformed chart is found at when the map's nodes are finer: the
    /// cloud's own resolution, its grid's cells (`surface.cell_mm`) by default. The map's
    /// nodes then take the chart carried to them ([`super::fine_nodes`]), each offset by its
    /// own thickness. 0 finds the chart at the map's nodes themselves.
    pub chart_spacing_mm: f64,
}

impl Default for ApplySettings {
    fn default() -> Self {
        ApplySettings {
            method: Method::Map,
            surface: SurfaceGridSettings::default(),
            tags: TagFitSettings::default(),
            refine: Some(SurfaceFitSettings::default()),
            rig_pose: None,
            section_turn: SectionTurn::default(),
            row_strain: true,
            row_anchor: RowAnchor::default(),
            rim_normals: true,
            bulge: true,
            chart_spacing_mm: SurfaceGridSettings::default().cell_mm,
        }
    }
}

/// Why an estimate could not be made. Each variant says what to check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ApplyError {
    #[error("the map has no reference inner surface (bake it again with this version)")]
    MapWithoutSurface,
    #[error("the map's reference profile: {0}")]
    Profile(#[from] PolarProfileError),
    #[error("the map's frame (wheel_from_scanner) is not a rigid transform")]
    MapFrame,
    #[error("the map knows no tag positions (bake it again with this version)")]
    MapWithoutTags,
    #[error("the shell method needs the reference outer mesh (--reference-outer)")]
    ShellNeedsOuter,
    #[error(transparent)]
    Shell(#[from] ShellError),
    #[error("the constant thickness must be a positive number of mm, not {0}")]
    BadConstant(f64),
    #[error("the map has no thickness over its central rows to take a constant from")]
    NoConstant,
    #[error(transparent)]
    Registration(#[from] RegistrationError),
    #[error("the cloud is empty")]
    EmptyCloud,
    #[error("no point of the cloud has finite coordinates")]
    NoFinitePoints,
    #[error(
        "only {on_liner} of {points} points lie within {max_offset_mm} mm of the map's inner surface: \
         is this the inner liner of this tyre, in mm, and are the tags right?"
    )]
    CloudOffSurface {
        points: usize,
        on_liner: usize,
        max_offset_mm: f64,
    },
    #[error("{0}")]
    Chart(#[from] ChartError),
    #[error(transparent)]
    Obstacle(#[from] ObstacleCutsLiner),
}

/// What happened in one frame, for the summary line and the JSON.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EstimateSummary {
    pub method: String,
    /// Nodes of the map grid inside the measured region.
    pub nodes: usize,
    /// Of those, nodes on measured surface (including bridged gaps).
    pub nodes_valid: usize,
    /// Nodes in small gaps of the cloud, bridged by the smooth fit.
    pub nodes_bridged: usize,
    /// Nodes beyond a hole their section was carried over (the arc length from the centreline
    /// rests on the bridge across it).
    pub nodes_beyond_holes: usize,
    /// Nodes in holes (no surface) or where the map has no thickness.
    pub nodes_holes: usize,
    /// Of the holes, nodes whose place along their row ([`super::row_strain`]) fell inside
    /// a hole of the row or more than 2 mm past its ends.
    pub nodes_off_rows: usize,
    /// u (mm) of the station the rows were laid out from (the middle of the contact), `None`
    /// when they were anchored at their ends ([`RowAnchor`]).
    pub rows_anchored_at_u: Option<f64>,
    /// Nodes at the rim of a hole whose normal came from their neighbours' positions
    /// ([`super::rim_normals`]).
    pub nodes_rim_normals: usize,
    /// Spacing (u, v; mm) of the coarser nodes the deformed chart was found at and carried
    /// from to the map's ([`ApplySettings::chart_spacing_mm`]; `nodes_off_rows` and
    /// `nodes_rim_normals` count those), `None` when it was found at the map's own nodes.
    pub chart_spacing_mm: Option<[f64; 2]>,
    /// Points in the cloud as given, non-finite ones included.
    pub points: usize,
    pub points_used: usize,
    /// Finite points not used: off the reference surface, or cut as outliers.
    pub points_rejected: usize,
    /// Points with a NaN or infinite coordinate, left out (an organized cloud's unmatched
    /// pixels).
    pub points_non_finite: usize,
    pub tags_seen: usize,
    pub tags_used: Vec<u32>,
    pub tags_rejected: Vec<u32>,
    /// RMS of the tags that placed the measurement in the plane (mm).
    pub registration_rms_mm: f64,
    /// RMS of the tags' heights above the centre plane (mm).
    pub registration_plane_rms_mm: f64,
    /// How far the least-moved tags were allowed to have moved in the plane (mm).
    pub registration_agreement_mm: f64,
    /// Whether the undeformed part of the cloud refined the pose.
    pub refined_on_cloud: bool,
    /// RMS of the cloud's undeformed part against the reference surface (mm).
    pub refinement_rms_mm: f64,
    pub rig_pose_given: bool,
    /// Tags that anchored u along the centreline.
    pub anchors: usize,
    /// Thickness used by the constant method (mm).
    pub constant_thickness_mm: Option<f64>,
    /// Output vertices.
    pub vertices: usize,
    /// How a given obstacle pressed the estimate (`None` without one).
    pub obstacle: Option<PressSummary>,
}

/// One frame's estimate at the nodes of the map grid (reused frame after frame).
#[derive(Clone, Debug, Default)]
pub struct FrameEstimate {
    /// `wheel_from_camera` of this frame.
    pub wheel_from_camera: Isometry3<f64>,
    /// Map column (u index) of each row of nodes.
    pub stations: Vec<usize>,
    /// Nodes per station (the map's rows, v).
    pub columns: usize,
    /// The nodes in the camera frame: the inner surface, offset by the map or constant
    /// thickness to the outer, with their normals, flags and fit residuals.
    pub nodes: NodeBuffers,
    /// How much a given obstacle compressed the node's rubber (mm; 0 where it is not
    /// reached). Empty without an obstacle.
    pub compression: Vec<f32>,
    pub summary: EstimateSummary,
}

/// A map made ready for estimating frame after frame.
///
/// A clone shares the map and the shell's coordinates and has buffers of its own (copies of
/// the original's: clone before the first frame, and only small per-map tables are copied). For
/// throughput, estimate frames side by side, a clone and a [`FrameEstimate`] for each core
/// (with rayon, `workers.par_iter_mut().zip(frames)`): the passes of one frame split over
/// the cores wait for each other a dozen times a frame, and frames one to a core do not,
/// while rayon still lends a core that is done to a frame that is not. A clone's estimates
/// are those of the estimator it was cloned from (no frame depends on the ones before it).
#[derive(Clone)]
pub struct Estimator {
    settings: ApplySettings,
    map: Arc<ThicknessMap>,
    /// The map's nodes, which the frame's estimate has.
    nodes: NodeGrid,
    /// The nodes the deformed chart is found at: the map's, or coarser ones
    /// ([`ApplySettings::chart_spacing_mm`]) carried to the map's by `fine_nodes`.
    chart_nodes: NodeGrid,
    fine_nodes: Option<FineNodes>,
    profile: PolarProfile,
    reference_tags: TagSet,
    tag_u: Vec<(u32, f64)>,
    heights: Interp1,
    constant: Option<f64>,
    shell: Option<Arc<ShellCoordinates>>,
    grid: SurfaceGrid,
    chart: DeformedChart,
    anchors: Vec<TagAnchor>,
    tag_shifts: Vec<TagShift>,
    /// The buffers [`Estimator::estimate`] estimates into.
    frame: FrameEstimate,
    refiner: SurfaceRefiner,
    /// The map's thickness with each station's column of nodes contiguous (the map itself
    /// is stored v-major), for the per-frame offset pass.
    thickness_by_station: Arc<[f32]>,
    /// What the estimate may not pass (output frame).
    obstacle: Option<Obstacle>,
    reference_rows: ReferenceRowLengths,
    row_strain: RowStrain,
    rim_normals: RimNormals,
    /// The frame's finite points, when its cloud has non-finite ones (reused).
    finite_points: Vec<Point>,
}

/// The mean meridian profile (ρ, z) of the map's reference surface, row by row.
fn mean_profile(map: &ThicknessMap) -> Vec<[f64; 2]> {
    let grid = map.info.grid;
    (0..grid.n_v)
        .filter_map(|j| {
            let (mut rho, mut z, mut n) = (0.0, 0.0, 0usize);
            for i in 0..grid.n_u {
                if let Some(p) = map.inner_at(i, j) {
                    rho += p.x.hypot(p.y);
                    z += p.z;
                    n += 1;
                }
            }
            (n as f64 >= PROFILE_ROW_COVERAGE * grid.n_u as f64 && n > 0)
                .then(|| [rho / n as f64, z / n as f64])
        })
        .collect()
}

/// The constant method's default: mean thickness over the central rows of the map.
fn central_mean_thickness(map: &ThicknessMap) -> Option<f64> {
    let grid = map.info.grid;
    let rows: Vec<usize> = (0..grid.n_v)
        .filter(|&j| (0..grid.n_u).any(|i| map.status[grid.index(i, j)] == CellStatus::Measured))
        .collect();
    let (&first, &last) = (rows.first()?, rows.last()?);
    let middle = 0.5 * (first + last) as f64;
    let half = 0.5 * CONSTANT_CENTRAL_ROWS * (last - first) as f64;
    let (mut sum, mut n) = (0.0, 0usize);
    for j in first..=last {
        if (j as f64 - middle).abs() > half {
            continue;
        }
        for i in 0..grid.n_u {
            let t = map.at(i, j);
            if t.is_finite() {
                sum += t as f64;
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

impl Estimator {
    /// Prepares `map` for estimating. `reference_outer` (scanner frame, as scanned) is needed
    /// for [`Method::Shell`] and ignored otherwise.
    pub fn new(
        map: &ThicknessMap,
        reference_outer: Option<&TriangleMesh>,
        mut settings: ApplySettings,
    ) -> Result<Estimator, ApplyError> {
        // The shell's heights are measured from the map's stored surface, which the bake fits
        // (at most `bake::MAX_STORED_SURFACE_SMOOTHING_MM`) to round the liner's bends as the
        // unsharpened frame surface rounds them: the two roundings cancel in the shell's
        // positions, and sharpening the frame's alone made the full-size synthetic suites'
        // shell RMS 0.001–0.011 mm worse. (Its normals at strong bends are sharpened: see
        // `SurfaceGrid::sharpen`.)
        if settings.method == Method::Shell {
            settings.surface.sharpen_positions = false;
        }
        let grid = map.info.grid;
        if map.inner.len() != grid.len() || map.inner.iter().all(|p| !p[0].is_finite()) {
            return Err(ApplyError::MapWithoutSurface);
        }
        let profile = PolarProfile::about(&mean_profile(map), map.info.section_pole.rho)?;
        let tags: Vec<Tag> = map
            .info
            .tags
            .iter()
            .filter(|t| t.u.is_finite() && t.position.iter().all(|c| c.is_finite()))
            .map(|t| Tag {
                id: t.id,
                centre: Point::from(t.position),
                normal: None,
            })
            .collect();
        if tags.len() < 3 {
            return Err(ApplyError::MapWithoutTags);
        }
        let reference_tags = TagSet::new(tags).map_err(|_| ApplyError::MapWithoutTags)?;
        let tag_u: Vec<(u32, f64)> = map
            .info
            .tags
            .iter()
            .filter(|t| t.u.is_finite())
            .map(|t| (t.id, t.u))
            .collect();
        // The centreline height along u, through the reference tags (as the bake drew it).
        let heights = Interp1::new(
            map.info
                .tags
                .iter()
                .filter(|t| t.used && t.u.is_finite())
                .map(|t| (t.u, t.position[2]))
                .collect(),
            Some(grid.circumference),
        );
        let constant = match &settings.method {
            Method::Constant {
                thickness_mm: Some(t),
            } => {
                if !(t.is_finite() && *t > 0.0) {
                    return Err(ApplyError::BadConstant(*t));
                }
                Some(*t)
            }
            Method::Constant { thickness_mm: None } => {
                Some(central_mean_thickness(map).ok_or(ApplyError::NoConstant)?)
            }
            _ => None,
        };
        let shell = match settings.method {
            Method::Shell => {
                let outer = reference_outer.ok_or(ApplyError::ShellNeedsOuter)?;
                let wheel_from_scanner =
                    pose_from_rows(&map.info.wheel_from_scanner).ok_or(ApplyError::MapFrame)?;
                Some(Arc::new(ShellCoordinates::compute(
                    map,
                    outer,
                    &wheel_from_scanner,
                )?))
            }
            _ => None,
        };
        let node_grid = |grid: ChartGrid| NodeGrid {
            du: grid.du,
            dv: grid.dv,
            stations: grid.n_u,
            v_start: grid.v_first,
            columns: grid.n_v,
            circumference: grid.circumference,
            neutral_offset: map.info.neutral_offset_mm,
        };
        let nodes = node_grid(grid);
        let chart_grid = grid.coarsened(settings.chart_spacing_mm);
        let chart_nodes = node_grid(chart_grid.unwrap_or(grid));
        // Only a chart whose rows follow the centreline needs the reference rows' lengths.
        let reference_rows = match (settings.row_strain, chart_grid) {
            (false, _) => ReferenceRowLengths::default(),
            (true, None) => ReferenceRowLengths::of_map(map),
            (true, Some(coarse)) => ReferenceRowLengths::of_map(&map.resampled(coarse)),
        };
        Ok(Estimator {
            settings,
            map: Arc::new(map.clone()),
            nodes,
            chart_nodes,
            fine_nodes: chart_grid.map(|_| FineNodes::default()),
            profile,
            reference_tags,
            tag_u,
            heights,
            constant,
            shell,
            grid: SurfaceGrid::default(),
            chart: DeformedChart::default(),
            anchors: Vec::new(),
            tag_shifts: Vec::new(),
            frame: FrameEstimate::default(),
            refiner: SurfaceRefiner::default(),
            thickness_by_station: (0..grid.n_u)
                .flat_map(|i| (0..grid.n_v).map(move |j| (i, j)))
                .map(|(i, j)| map.thickness[grid.index(i, j)])
                .collect(),
            obstacle: None,
            reference_rows,
            row_strain: RowStrain::default(),
            rim_normals: RimNormals::default(),
            finite_points: Vec::new(),
        })
    }

    pub fn settings(&self) -> &ApplySettings {
        &self.settings
    }

    /// Sets [`ApplySettings::section_turn`] for the next frames (everything else the
    /// estimator prepared stays).
    pub fn set_section_turn(&mut self, turn: SectionTurn) {
        self.settings.section_turn = turn;
    }

    /// A rigid obstacle the next frames' estimates are pressed onto (in the measurement's
    /// frame); `None` lets the tread pass through whatever it stands on, as the map has it.
    pub fn set_obstacle(&mut self, obstacle: Option<Obstacle>) {
        self.obstacle = obstacle;
    }

    pub fn obstacle(&self) -> Option<&Obstacle> {
        self.obstacle.as_ref()
    }

    /// What was done about the reference scan's noise in the shell method's heights (`None`
    /// for the other methods, and when the map was baked without denoising).
    pub fn shell_denoise(&self) -> Option<&crate::bake::DenoiseSummary> {
        self.shell.as_deref().and_then(ShellCoordinates::denoise)
    }

    pub fn map(&self) -> &ThicknessMap {
        &self.map
    }

    /// Estimates one frame into `out` (camera frame), reusing its buffers.
    ///
    /// `cloud` is the measured inner surface and `tags` the tags seen, both in the camera
    /// frame (mm). Points with a non-finite coordinate are left out and counted
    /// ([`EstimateSummary::points_non_finite`]); a cloud without a finite point is refused.
    pub fn estimate_into(
        &mut self,
        cloud: &[Point],
        tags: &TagSet,
        out: &mut FrameEstimate,
    ) -> Result<(), ApplyError> {
        // The frame runs on one of rayon's threads. Its parallel passes are short (tens of
        // µs on a 2 mm map), and each one started from outside the pool waits for the pool's
        // threads to be woken and to wake it again; on a worker they fork and join on its own
        // queue. Already on a worker, this costs nothing.
        rayon::scope(|_| self.estimate_on_worker(cloud, tags, out))
    }

    fn estimate_on_worker(
        &mut self,
        cloud: &[Point],
        tags: &TagSet,
        out: &mut FrameEstimate,
    ) -> Result<(), ApplyError> {
        if cloud.is_empty() {
            return Err(ApplyError::EmptyCloud);
        }
        let given_points = cloud.len();
        let non_finite = cloud.par_iter().filter(|p| !is_finite_point(p)).count();
        if non_finite == given_points {
            return Err(ApplyError::NoFinitePoints);
        }
        // An organized cloud (a structured-light or stereo camera's, one point per pixel)
        // marks its unmatched pixels with NaN. They are left out here, so that every pass
        // after this one, and every count and fraction of the points it makes, sees only
        // the measured points.
        let mut finite = std::mem::take(&mut self.finite_points);
        let estimated = if non_finite == 0 {
            self.estimate_finite(cloud, tags, out, 0)
        } else {
            finite.clear();
            finite.extend(cloud.iter().filter(|p| is_finite_point(p)));
            self.estimate_finite(&finite, tags, out, non_finite)
        };
        self.finite_points = finite;
        estimated
    }

    /// [`Self::estimate_on_worker`] on a cloud of finite points, `non_finite` of the given
    /// cloud's points having been left out.
    fn estimate_finite(
        &mut self,
        cloud: &[Point],
        tags: &TagSet,
        out: &mut FrameEstimate,
        non_finite: usize,
    ) -> Result<(), ApplyError> {
        let mut summary = EstimateSummary {
            method: self.settings.method.name().into(),
            chart_spacing_mm: self
                .fine_nodes
                .as_ref()
                .map(|_| [self.chart_nodes.du, self.chart_nodes.dv]),
            points: cloud.len() + non_finite,
            points_non_finite: non_finite,
            tags_seen: tags.len(),
            constant_thickness_mm: self.constant,
            ..EstimateSummary::default()
        };

        // 1. Into the wheel frame.
        let mut wheel_from_camera = match self.settings.rig_pose {
            Some(pose) => {
                summary.rig_pose_given = true;
                let unknown: Vec<u32> = tags
                    .iter()
                    .filter(|t| self.reference_tags.get(t.id).is_none())
                    .map(|t| t.id)
                    .collect();
                if !unknown.is_empty() {
                    return Err(RegistrationError::UnknownTags { ids: unknown }.into());
                }
                pose
            }
            None => {
                let fit = register_tags(&self.reference_tags, tags, &self.settings.tags)?;
                summary.tags_used = fit.used;
                summary.tags_rejected = fit.rejected;
                summary.registration_rms_mm = fit.rms_mm;
                summary.registration_plane_rms_mm = fit.plane_rms_mm;
                summary.registration_agreement_mm = fit.agreement_mm;
                fit.wheel_from_camera
            }
        };
        if self.settings.rig_pose.is_none()
            && let Some(refine) = &self.settings.refine
        {
            let refined = self
                .refiner
                .refine(cloud, &wheel_from_camera, &self.profile, refine);
            summary.refined_on_cloud = refined.applied;
            summary.refinement_rms_mm = refined.rms_mm;
            wheel_from_camera = refined.wheel_from_camera;
        }

        // 2. The view frame: the wheel frame turned so the tags seen are around θ = 0.
        let (sx, sy) = tags.iter().fold((0.0, 0.0), |(sx, sy), t| {
            let p = wheel_from_camera * t.centre;
            let r = p.x.hypot(p.y).max(f64::MIN_POSITIVE);
            (sx + p.x / r, sy + p.y / r)
        });
        let centre_angle = sy.atan2(sx);
        let view_from_wheel = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector::z_axis(), -centre_angle),
        );
        let view_from_camera = view_from_wheel * wheel_from_camera;

        // 3. The cloud as a smooth surface over the reference profile.
        self.grid.fit(
            cloud,
            &view_from_camera,
            &self.profile,
            &self.settings.surface,
        );
        let on_liner = self.grid.points_used + self.grid.points_rejected;
        summary.points_used = self.grid.points_used;
        summary.points_rejected = cloud.len() - self.grid.points_used;
        let binned = self.grid.count.iter().map(|&c| c as usize).sum::<usize>();
        // A cloud of which barely any point is near the reference surface is not this liner.
        const MIN_ON_LINER_FRACTION: f64 = 0.25;
        if (binned as f64) < MIN_ON_LINER_FRACTION * cloud.len() as f64 {
            return Err(ApplyError::CloudOffSurface {
                points: cloud.len(),
                on_liner: binned.min(on_liner),
                max_offset_mm: self.settings.surface.max_offset_mm,
            });
        }

        // 4. The chart again: anchors at every visible tag the map knows. The centreline
        // height follows the reference tags, shifted along the axle by as much as the tags
        // seen moved, each at its own u.
        self.anchors.clear();
        self.tag_shifts.clear();
        for t in tags.iter() {
            let Some(&(_, u)) = self.tag_u.iter().find(|(id, _)| *id == t.id) else {
                continue;
            };
            let p = view_from_camera * t.centre;
            self.anchors.push(TagAnchor {
                id: t.id,
                u,
                theta: p.y.atan2(p.x),
            });
            if let Some(reference) = self.reference_tags.get(t.id) {
                self.tag_shifts.push(TagShift {
                    u,
                    shift_mm: (wheel_from_camera * t.centre).z - reference.centre.z,
                });
            }
        }
        let shift = CentrelineShift::of_tags(&self.tag_shifts, self.nodes.circumference);
        let map_offset = NodeOffset {
            by_station: &self.thickness_by_station,
            constant: self.constant.map(|c| c as f32),
        };
        // Found at coarser nodes, the chart carries only the inner surface: each of the map's
        // nodes is offset by its own thickness once it is carried there.
        let chart_offset = match self.fine_nodes {
            Some(_) => NodeOffset {
                by_station: &[],
                constant: Some(0.0),
            },
            None => map_offset,
        };
        let heights = &self.heights;
        self.chart.section_turn = self.settings.section_turn;
        self.chart.outer_by_rows = self.settings.row_strain;
        self.chart.output_from_view = view_from_camera.inverse();
        self.chart.fit(
            &self.grid,
            &self.profile,
            &self.chart_nodes,
            &self.anchors,
            &|u| heights.eval(u) + shift.at(u),
            chart_offset,
        )?;
        summary.anchors = self.chart.anchors_used;
        if self.settings.row_strain {
            let moved = self.row_strain.apply(
                &mut self.chart,
                &self.reference_rows,
                self.chart_nodes.du,
                self.settings.row_anchor,
            );
            summary.nodes_off_rows = moved.dropped;
            summary.rows_anchored_at_u = moved
                .anchor_station
                .map(|r| self.chart.station_index[r] as f64 * self.chart_nodes.du);
        }
        if self.settings.rim_normals {
            summary.nodes_rim_normals = self.rim_normals.apply(RimNodes {
                positions: &self.chart.nodes.inner,
                normals: &mut self.chart.nodes.normals,
                outer: &mut self.chart.nodes.outer,
                thickness: &self.chart.nodes.thickness,
                valid: &self.chart.nodes.valid,
                stations: self.chart.station_index.len(),
                columns: self.chart_nodes.columns,
            });
        }

        // 5. The chart wrote its nodes in the camera frame. At the map's own nodes, offset by
        // the thickness, its buffers become the frame's (swapped, not copied: the next frame's
        // chart refills the frame's old ones); at coarser nodes it is carried to the map's.
        let (valid, bridged, beyond_holes) = match &mut self.fine_nodes {
            Some(fine) => {
                let counts =
                    fine.carry(&self.chart, &self.chart_nodes, &self.nodes, map_offset, out);
                (counts.valid, counts.bridged, counts.beyond_hole)
            }
            None => {
                std::mem::swap(&mut out.nodes, &mut self.chart.nodes);
                out.stations.clear();
                out.stations.extend_from_slice(&self.chart.station_index);
                out.columns = self.nodes.columns;
                (
                    self.chart.nodes_valid,
                    self.chart.nodes_bridged,
                    self.chart.nodes_beyond_holes,
                )
            }
        };
        let n = out.nodes.inner.len();
        out.wheel_from_camera = wheel_from_camera;
        let holes = n - valid;
        summary.nodes = n;
        summary.nodes_valid = valid;
        summary.nodes_bridged = bridged;
        summary.nodes_beyond_holes = beyond_holes;
        summary.nodes_holes = holes;
        summary.vertices = valid;

        // 6. The obstacle, if one is given, stops the rubber.
        out.compression.clear();
        if let Some(obstacle) = &self.obstacle {
            out.compression.resize(n, f32::NAN);
            summary.obstacle = Some(press_nodes(
                obstacle,
                &out.nodes.inner,
                &out.nodes.normals,
                &out.nodes.thickness,
                &out.nodes.valid,
                &mut out.nodes.outer,
                &mut out.compression,
            )?);
        }
        out.summary = summary;
        Ok(())
    }

    /// Estimates one frame as a triangle mesh in the camera frame, with per-vertex `u`, `v`,
    /// `thickness` (or `h` for the shell method), `quality`, `bridged`, `beyond_hole` and
    /// normals.
    /// The per-node buffers are the estimator's own, reused from call to call.
    pub fn estimate(&mut self, cloud: &[Point], tags: &TagSet) -> Result<Estimate, ApplyError> {
        let mut frame = std::mem::take(&mut self.frame);
        let estimated = self.estimate_into(cloud, tags, &mut frame);
        let estimate = estimated.map(|()| self.mesh_of(&frame));
        self.frame = frame;
        estimate
    }

    /// A frame's estimate as a mesh (the node grid, or the carried reference outer mesh for
    /// the shell method). A loop over many frames keeps one [`FrameEstimate`] for
    /// [`Estimator::estimate_into`] and meshes each: its buffers are not allocated again.
    pub fn mesh_of(&self, frame: &FrameEstimate) -> Estimate {
        let mut summary = frame.summary.clone();
        let mesh = match &self.shell {
            Some(shell) => {
                let (mesh, pressed) = shell.deform(
                    frame,
                    &self.map.info.grid,
                    self.obstacle.as_ref(),
                    self.settings.bulge,
                );
                // The shell's own vertices were pressed: their tally replaces the nodes'.
                if pressed.is_some() {
                    summary.obstacle = pressed;
                }
                mesh
            }
            None => node_mesh(frame, &self.map.info.grid),
        };
        summary.vertices = mesh.vertices.len();
        Estimate {
            mesh,
            summary,
            wheel_from_camera: frame.wheel_from_camera,
        }
    }
}

/// An estimate as a mesh, with what happened.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// The estimated outer surface in the camera frame.
    pub mesh: TriangleMesh,
    pub summary: EstimateSummary,
    pub wheel_from_camera: Isometry3<f64>,
}

/// The node grid as a mesh: a vertex per valid node, two triangles per cell of four valid
/// nodes, wound so that the face normals point out of the tyre. With an obstacle, each vertex
/// carries its `compression` too.
pub fn node_mesh(frame: &FrameEstimate, grid: &crate::chart::ChartGrid) -> TriangleMesh {
    let columns = frame.columns;
    let n = frame.nodes.valid.len();
    let valid = frame.nodes.valid.iter().filter(|&&v| v).count();
    let mut index = vec![u32::MAX; n];
    let mut positions = Vec::with_capacity(valid);
    let mut normals = Vec::with_capacity(valid);
    let field = || Vec::with_capacity(valid);
    let (mut u, mut v, mut thickness, mut quality, mut bridged, mut beyond_hole) =
        (field(), field(), field(), field(), field(), field());
    let pressed = frame.compression.len() == n;
    let mut compression = if pressed { field() } else { Vec::new() };
    // Row by row: a node's station and column from the loops, not a division per node.
    debug_assert_eq!(
        n,
        frame.stations.len() * columns,
        "a node per station and column"
    );
    for (r, &station) in frame.stations.iter().enumerate() {
        let u_of_row = grid.u(station);
        for j in 0..columns {
            let k = r * columns + j;
            if !frame.nodes.valid[k] {
                continue;
            }
            index[k] = positions.len() as u32;
            positions.push(frame.nodes.outer[k]);
            normals.push(frame.nodes.normals[k]);
            u.push(u_of_row);
            v.push(grid.v(j));
            thickness.push(frame.nodes.thickness[k] as f64);
            quality.push(frame.nodes.quality[k] as f64);
            bridged.push(if frame.nodes.bridged[k] { 1.0 } else { 0.0 });
            beyond_hole.push(if frame.nodes.beyond_hole[k] { 1.0 } else { 0.0 });
            if pressed {
                compression.push(frame.compression[k] as f64);
            }
        }
    }
    let mut faces = Vec::with_capacity(2 * positions.len());
    let rows = frame.stations.len();
    for r in 0..rows.saturating_sub(1) {
        for j in 0..columns.saturating_sub(1) {
            let a = index[r * columns + j];
            let b = index[(r + 1) * columns + j];
            let c = index[r * columns + j + 1];
            let d = index[(r + 1) * columns + j + 1];
            if a != u32::MAX && b != u32::MAX && c != u32::MAX && d != u32::MAX {
                // u runs counter-clockwise about the axle and v towards +z, so
                // (b − a) × (c − a) = t_u × t_v points out of the tyre.
                faces.push([a, b, c]);
                faces.push([b, d, c]);
            }
        }
    }
    let mut cloud = PointCloud::from_positions(positions);
    cloud.normals = Some(normals);
    cloud.set_field(ScalarField::new("u", ScalarType::F32, u));
    cloud.set_field(ScalarField::new("v", ScalarType::F32, v));
    cloud.set_field(ScalarField::new("thickness", ScalarType::F32, thickness));
    cloud.set_field(ScalarField::new("quality", ScalarType::F32, quality));
    cloud.set_field(ScalarField::new("bridged", ScalarType::U8, bridged));
    cloud.set_field(ScalarField::new("beyond_hole", ScalarType::U8, beyond_hole));
    if pressed {
        cloud.set_field(ScalarField::new(
            COMPRESSION_FIELD,
            ScalarType::F32,
            compression,
        ));
    }
    TriangleMesh::new(cloud, faces)
}
