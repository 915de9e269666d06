//! In-process generation: the reference scan and loaded cases, each with its truth. Tests and
//! the demo call these directly; `treadmap synth` writes their results to files.

use crate::error::SynthError;
use crate::measure::{
    FieldOfView, InnerPointTruth, MeasurementOptions, ReferenceOptions, add_normal_noise,
    inner_cloud, measured_outside,
};
use crate::mechanics::shell::{CONTACT_CENTRE, ShellOptions};
use crate::mechanics::{self, MechanicsOptions};
use crate::mesh::{ChartRegion, MaterialPoint, inner_mesh, outer_mesh};
use crate::model::{TagChart, TyreModel};
use crate::obstacle::ObstacleOptions;
use crate::random::{normal, rigid_frame, row_major, stream};
use crate::scenario::Scenario;
use crate::truth::{self, CloudTruth, MeshTruth, Truth};
use nalgebra::Isometry3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use treadmap::{Point, PointCloud, ScalarField, ScalarType, Tag, TagSet, TriangleMesh, Vector};

/// Everything about a loaded case but the seed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CaseOptions {
    pub measurement: MeasurementOptions,
    pub obstacle: ObstacleOptions,
    pub mechanics: MechanicsOptions,
}

/// Every option of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SynthOptions {
    pub reference: ReferenceOptions,
    pub case: CaseOptions,
}

impl SynthOptions {
    /// Lab-like data at a coarse resolution that generates in a fraction of the time: 5 mm
    /// meshes, 20 000 inner points, a coarser shell. For tests of later stages.
    pub fn coarse() -> SynthOptions {
        let mut o = SynthOptions::default();
        o.reference.edge_mm = 5.0;
        let m = &mut o.case.measurement;
        m.inner_points = 20_000;
        m.outer_edge_mm = 5.0;
        m.truth_edge_mm = 4.0;
        o.case.mechanics = MechanicsOptions {
            shell: ShellOptions {
                fine_step_deg: 2.0,
                crown_knot_spacing_mm: 28.0,
                side_knot_spacing_mm: 45.0,
                crown_sample_spacing_mm: 7.0,
                side_sample_spacing_mm: 15.0,
                ..ShellOptions::default()
            },
            field_step_mm: 1.5,
            field_ds_mm: 2.0,
            rubber_grid_mm: 1.0,
        };
        o
    }

    pub fn validate(&self) -> Result<(), SynthError> {
        self.reference.validate()?;
        self.case.measurement.validate()
    }
}

/// Per-vertex material points of a mesh, for tests and for comparing with the model.
pub type MaterialPoints = Vec<MaterialPoint>;

/// The unloaded tyre as scanned.
#[derive(Clone, Debug)]
pub struct Reference {
    /// Inner surface, scanner frame, with noise (faces into the cavity).
    pub inner: TriangleMesh,
    /// Outer surface down to and across the bead seats, scanner frame, with noise.
    pub outer: TriangleMesh,
    /// All tags, scanner frame, with noise.
    pub tags: TagSet,
    pub wheel_from_scanner: Isometry3<f64>,
    /// Chart position of every vertex (before noise).
    pub inner_material: MaterialPoints,
    pub outer_material: MaterialPoints,
    pub truth: ReferenceTruth,
}

/// `reference/truth.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ReferenceTruth {
    pub format: &'static str,
    pub tyre: String,
    pub designation: String,
    pub seed: u64,
    pub options: ReferenceOptions,
    pub wheel_from_scanner: [[f64; 4]; 4],
    pub circumference_mm: f64,
    pub centreline_radius_mm: f64,
    pub half_length_mm: f64,
    pub neutral_depth_mm: f64,
    pub tag_spacing_mm: f64,
    /// Chart position of every tag.
    pub tags: Vec<TagChart>,
    pub inner_vertices: usize,
    pub inner_faces: usize,
    pub outer_vertices: usize,
    pub outer_faces: usize,
}

/// A loaded case as measured, with its truth.
#[derive(Clone, Debug)]
pub struct Case {
    pub scenario: Scenario,
    /// The camera's inner cloud (camera frame, no normals).
    pub inner_cloud: PointCloud,
    /// What each inner point truly is (same order).
    pub inner_truth: Vec<InnerPointTruth>,
    /// The visible tags (camera frame, with noise).
    pub tags: TagSet,
    /// Photogrammetry-like mesh of the loaded outside (camera frame).
    pub outer_measured: TriangleMesh,
    /// The exact loaded outer surface over the view (camera frame), with fields `u`, `v`,
    /// `h`, `compression`, `contact`, `surface_class`.
    pub outer_truth: TriangleMesh,
    pub wheel_from_camera: Isometry3<f64>,
    /// The obstacle where the load left it (wheel frame); `None` unloaded.
    pub obstacle: Option<crate::obstacle::Obstacle>,
    /// Strain and displacement maps of the inner surface over the view (for pictures).
    pub maps: truth::CaseMaps,
    pub truth: Truth,
}

impl Case {
    /// The obstacle as a triangle mesh in the camera frame, like everything the rig measures:
    /// what `apply --obstacle` takes (`obstacle.ply`). `None` unloaded.
    pub fn obstacle_mesh_in_camera(&self) -> Option<TriangleMesh> {
        let camera_from_wheel = self.wheel_from_camera.inverse();
        self.obstacle.as_ref().map(|obstacle| {
            crate::obstacle_mesh::obstacle_mesh(
                &obstacle.transformed(&camera_from_wheel),
                &(camera_from_wheel * Point::origin()),
            )
        })
    }
}

/// The scanner frame of the run with `seed`.
pub fn scanner_frame(seed: u64, options: &ReferenceOptions) -> Isometry3<f64> {
    rigid_frame(
        &mut stream(seed, "scanner frame", 0),
        options.scanner_reach_mm,
    )
}

/// The camera frame of `scenario` in the run with `seed`.
pub fn camera_frame(
    seed: u64,
    scenario: &Scenario,
    options: &MeasurementOptions,
) -> Isometry3<f64> {
    rigid_frame(
        &mut stream(seed, &format!("camera frame {scenario}"), 0),
        options.camera_reach_mm,
    )
}

fn transform_all(points: &mut [Point], new_from_old: &Isometry3<f64>) {
    points.par_iter_mut().for_each(|p| *p = new_from_old * *p);
}

fn noisy_tags(
    tags: impl Iterator<Item = (u32, Point)>,
    sigma: f64,
    seed: u64,
    label: &str,
    new_from_wheel: &Isometry3<f64>,
) -> TagSet {
    let mut rng = stream(seed, label, 0);
    let tags: Vec<Tag> = tags
        .map(|(id, p)| {
            let noise = Vector::new(normal(&mut rng), normal(&mut rng), normal(&mut rng)) * sigma;
            Tag {
                id,
                centre: new_from_wheel * (p + noise),
                normal: None,
            }
        })
        .collect();
    // Ids are distinct and positions finite by construction.
    TagSet::new(tags).unwrap_or_default()
}

/// The reference scan of the whole unloaded tyre.
pub fn generate_reference(
    model: &TyreModel,
    options: &ReferenceOptions,
    seed: u64,
) -> Result<Reference, SynthError> {
    options.validate()?;
    let wheel_from_scanner = scanner_frame(seed, options);
    let scanner_from_wheel = wheel_from_scanner.inverse();
    let region = ChartRegion::whole(model);
    let (inner, outer) = rayon::join(
        || inner_mesh(model, &region, options.edge_mm),
        || outer_mesh(model, &region, options.edge_mm, true),
    );
    let place = |m: &MaterialPoint| model.material_point(m.u, m.v, m.h);
    let mut inner_positions = inner.place(place);
    let mut outer_positions = outer.place(place);
    add_normal_noise(
        &mut inner_positions,
        &inner.faces,
        options.noise_mm,
        seed,
        "reference inner",
    );
    add_normal_noise(
        &mut outer_positions,
        &outer.faces,
        options.noise_mm,
        seed,
        "reference outer",
    );
    transform_all(&mut inner_positions, &scanner_from_wheel);
    transform_all(&mut outer_positions, &scanner_from_wheel);
    let tags = noisy_tags(
        model
            .tags()
            .into_iter()
            .map(|t| (t.id, model.inner_point(t.u, t.v).position)),
        options.tag_noise_mm,
        seed,
        "reference tags",
        &scanner_from_wheel,
    );
    let truth = ReferenceTruth {
        format: "treadmap-synth reference 1",
        tyre: model.spec().name.clone(),
        designation: model.spec().designation.clone(),
        seed,
        options: *options,
        wheel_from_scanner: row_major(&wheel_from_scanner),
        circumference_mm: model.circumference(),
        centreline_radius_mm: model.centreline_radius(),
        half_length_mm: model.half_length(),
        neutral_depth_mm: model.neutral_depth(),
        tag_spacing_mm: model.tag_spacing(),
        tags: model.tags(),
        inner_vertices: inner.len(),
        inner_faces: inner.faces.len(),
        outer_vertices: outer.len(),
        outer_faces: outer.faces.len(),
    };
    Ok(Reference {
        inner: inner.to_triangle_mesh(inner_positions),
        outer: outer.to_triangle_mesh(outer_positions),
        tags,
        wheel_from_scanner,
        inner_material: inner.points,
        outer_material: outer.points,
        truth,
    })
}

/// One loaded case: the mechanical model, the measurements and the truth.
pub fn generate_case(
    model: &TyreModel,
    scenario: &Scenario,
    options: &SynthOptions,
    seed: u64,
) -> Result<Case, SynthError> {
    options.validate()?;
    let measurement = &options.case.measurement;
    let fov = FieldOfView::new(model, measurement, CONTACT_CENTRE);
    let loaded = mechanics::load(
        model,
        scenario,
        &options.case.obstacle,
        &options.case.mechanics,
        fov.theta_range,
    )?;
    let wheel_from_camera = camera_frame(seed, scenario, measurement);
    let camera_from_wheel = wheel_from_camera.inverse();
    let label = scenario.to_string();
    let case_seed = stream(seed, &format!("case {label}"), 0);
    let case_seed: u64 = rand::Rng::random(&mut { case_seed });

    // Inner cloud and tags.
    let cloud = inner_cloud(&loaded, &fov, measurement, case_seed);
    let mut inner_positions = cloud.points;
    transform_all(&mut inner_positions, &camera_from_wheel);
    let mut visible: Vec<TagChart> = model
        .tags()
        .into_iter()
        .filter(|t| fov.contains_u(model, t.u))
        .collect();
    visible.sort_by(|a, b| {
        let c = model.circumference();
        (a.u - fov.u_start)
            .rem_euclid(c)
            .total_cmp(&(b.u - fov.u_start).rem_euclid(c))
    });
    let tags = noisy_tags(
        visible
            .iter()
            .map(|t| (t.id, loaded.inner_point(t.u, t.v).position)),
        measurement.tag_noise_mm,
        case_seed,
        "tags",
        &camera_from_wheel,
    );

    // Exact outside over the view, with its fields.
    let truth_mesh = outer_mesh(model, &fov.region(), measurement.truth_edge_mm, false);
    let placed: Vec<crate::mechanics::rubber::PlacedPoint> = truth_mesh
        .points
        .par_iter()
        .map(|m| loaded.place(m))
        .collect();
    let mut truth_positions: Vec<Point> = placed.iter().map(|p| p.position).collect();
    transform_all(&mut truth_positions, &camera_from_wheel);
    let mut outer_truth = truth_mesh.to_triangle_mesh(truth_positions);
    let field = |name: &str, ty: ScalarType, values: Vec<f64>| ScalarField::new(name, ty, values);
    let cloud_fields = &mut outer_truth.vertices;
    cloud_fields.set_field(field(
        "u",
        ScalarType::F64,
        truth_mesh.points.iter().map(|m| m.u).collect(),
    ));
    cloud_fields.set_field(field(
        "v",
        ScalarType::F64,
        truth_mesh.points.iter().map(|m| m.v).collect(),
    ));
    cloud_fields.set_field(field(
        "h",
        ScalarType::F32,
        truth_mesh.points.iter().map(|m| m.h).collect(),
    ));
    cloud_fields.set_field(field(
        "compression",
        ScalarType::F32,
        placed.iter().map(|p| p.compression).collect(),
    ));
    cloud_fields.set_field(field(
        "contact",
        ScalarType::U8,
        placed.iter().map(|p| p.contact as u8 as f64).collect(),
    ));
    cloud_fields.set_field(field(
        "surface_class",
        ScalarType::U8,
        truth_mesh
            .points
            .par_iter()
            .map(|m| model.surface_class(m.u, m.v).code() as f64)
            .collect(),
    ));

    // Measured outside.
    let measured = measured_outside(&loaded, &fov, measurement, case_seed);
    let mut outer_measured = measured.mesh;
    outer_measured.vertices.transform(&camera_from_wheel);

    // Truth figures.
    let tag_us: Vec<f64> = visible.iter().map(|t| t.u).collect();
    let (strain, maps) = truth::inner_strain(&loaded, &fov);
    let arcs = truth::inner_arc_length(&loaded, &fov, &tag_us);
    let figures = truth::contact_figures(
        &loaded,
        options.case.mechanics.rubber_grid_mm,
        &camera_from_wheel,
    );
    let deflection = scenario.deflection();
    let truth = Truth {
        format: "treadmap-synth truth 1",
        scenario: label,
        tyre: model.spec().name.clone(),
        designation: model.spec().designation.clone(),
        seed,
        options: serde_json::to_value(options).unwrap_or(serde_json::Value::Null),
        wheel_from_camera: row_major(&wheel_from_camera),
        wheel_from_scanner: row_major(&scanner_frame(seed, &options.reference)),
        neutral_depth_mm: model.neutral_depth(),
        deflection_mm: deflection,
        deflection_reached_mm: if loaded.obstacle.is_some() {
            deflection - figures.worst_gap_mm.abs()
        } else {
            0.0
        },
        carcass_deflection_mm: truth::carcass_deflection(&loaded, CONTACT_CENTRE),
        first_contact_y_mm: loaded.obstacle.as_ref().map(|_| loaded.first_contact_y),
        contact_force_n: loaded.contact_force.norm(),
        inner_strain: strain,
        inner_arc_length: arcs,
        lug_compression: figures.compression,
        contact: figures.contact,
        obstacle_camera: loaded
            .obstacle
            .as_ref()
            .map(|o| o.transformed(&camera_from_wheel).describe()),
        obstacle_wheel: loaded.obstacle.as_ref().map(|o| o.describe()),
        field_of_view: fov,
        tags_visible: tags.iter().map(|t| t.id).collect(),
        inner_cloud: CloudTruth {
            points: inner_positions.len(),
            outliers: cloud.truth.iter().filter(|t| t.outlier).count(),
            holes: cloud.holes,
            noise_mm: measurement.inner_noise_mm,
        },
        outer_measured: MeshTruth {
            vertices: outer_measured.vertices.len(),
            faces: outer_measured.faces.len(),
            hidden_vertices: measured.hidden_vertices,
            poor_patches: measured.patches,
        },
        outer_truth: MeshTruth {
            vertices: outer_truth.vertices.len(),
            faces: outer_truth.faces.len(),
            hidden_vertices: 0,
            poor_patches: Vec::new(),
        },
        solver: loaded.solver.clone(),
        model: truth::MODEL_SUMMARY,
    };
    Ok(Case {
        scenario: *scenario,
        inner_cloud: PointCloud::from_positions(inner_positions),
        inner_truth: cloud.truth,
        tags,
        outer_measured,
        outer_truth,
        wheel_from_camera,
        obstacle: loaded.obstacle.clone(),
        maps,
        truth,
    })
}
