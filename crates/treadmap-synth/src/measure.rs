//! What the instruments see: a photogrammetry scan of the unloaded tyre, the camera rig's DIC
//! cloud of the inner surface round the contact, the visible tags, and a photogrammetry mesh
//! of the loaded outside with the parts the obstacle hides removed.
//!
//! Noise `σ` is the standard deviation of each point's displacement along the true surface
//! normal (what a cloud-to-mesh distance reports); tag noise is per axis.

use crate::error::SynthError;
use crate::mechanics::LoadedTyre;
use crate::mesh::{ChartRegion, MaterialMesh, MaterialPoint};
use crate::model::TyreModel;
use crate::obstacle::Obstacle;
use crate::random::{normal, stream};
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use treadmap::{Point, TriangleMesh, Vector};

/// Points per parallel chunk of noise: fixed, so the random streams do not depend on the
/// thread count.
const NOISE_CHUNK: usize = 4096;

/// How the reference scan of the unloaded tyre is made.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceOptions {
    /// Target edge length of both meshes (mm).
    pub edge_mm: f64,
    /// Noise along the surface normal (mm).
    pub noise_mm: f64,
    /// Noise of the tag centres, per axis (mm).
    pub tag_noise_mm: f64,
    /// Half-size of the cube the scanner frame's origin is drawn from (mm).
    pub scanner_reach_mm: f64,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        ReferenceOptions {
            edge_mm: 1.5,
            noise_mm: 0.2,
            tag_noise_mm: 0.1,
            scanner_reach_mm: 1000.0,
        }
    }
}

/// How a loaded case is measured.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeasurementOptions {
    /// The camera sees this far round the tyre either side of the contact (deg).
    pub fov_half_angle_deg: f64,
    /// And this far across the inner surface, as `|v|` (mm); `None` takes the tyre's default
    /// (crown and upper sidewalls).
    pub fov_half_width_mm: Option<f64>,
    /// Points in the inner cloud before holes are cut.
    pub inner_points: usize,
    /// Noise of the inner cloud along the normal (mm).
    pub inner_noise_mm: f64,
    /// Share of inner points that are outliers (mismatched DIC subsets), displaced along the
    /// normal by a distance uniform in `outlier_range_mm`, either way.
    pub outlier_fraction: f64,
    pub outlier_range_mm: [f64; 2],
    /// Round holes in the inner cloud (glare, lost subsets) and their radius range (mm).
    pub holes: usize,
    pub hole_radius_mm: [f64; 2],
    /// Noise of the visible tags' centres, per axis (mm).
    pub tag_noise_mm: f64,
    /// Edge length of the measured outside mesh (mm) and its noise (mm).
    pub outer_edge_mm: f64,
    pub outer_noise_mm: f64,
    /// The outside is hidden within this distance of the obstacle (mm) …
    pub occlusion_clearance_mm: f64,
    /// … and where looking out along the surface normal meets the obstacle within this (mm).
    pub occlusion_depth_mm: f64,
    /// Poorly reconstructed patches of the outside (the lower walls of lugs near the
    /// obstacle): count, radius range (mm), bump amplitude (mm); their noise is
    /// `poor_patch_noise_factor` times the mesh noise.
    pub poor_patches: usize,
    pub poor_patch_radius_mm: [f64; 2],
    pub poor_patch_bump_mm: f64,
    pub poor_patch_noise_factor: f64,
    /// Edge length of `outer_truth.ply` (mm).
    pub truth_edge_mm: f64,
    /// Half-size of the cube the camera frame's origin is drawn from (mm).
    pub camera_reach_mm: f64,
}

impl Default for MeasurementOptions {
    fn default() -> Self {
        MeasurementOptions {
            fov_half_angle_deg: 35.0,
            fov_half_width_mm: None,
            inner_points: 300_000,
            inner_noise_mm: 0.3,
            outlier_fraction: 0.005,
            outlier_range_mm: [3.0, 20.0],
            holes: 3,
            hole_radius_mm: [5.0, 15.0],
            tag_noise_mm: 0.2,
            outer_edge_mm: 2.0,
            outer_noise_mm: 0.2,
            occlusion_clearance_mm: 4.0,
            occlusion_depth_mm: 60.0,
            poor_patches: 3,
            poor_patch_radius_mm: [8.0, 20.0],
            poor_patch_bump_mm: 1.5,
            poor_patch_noise_factor: 4.0,
            truth_edge_mm: 1.5,
            camera_reach_mm: 500.0,
        }
    }
}

fn check(name: &'static str, ok: bool, problem: &str) -> Result<(), SynthError> {
    if ok {
        Ok(())
    } else {
        Err(SynthError::option(name, problem))
    }
}

fn range_ok(r: [f64; 2]) -> bool {
    r[0].is_finite() && r[1].is_finite() && 0.0 <= r[0] && r[0] <= r[1]
}

impl ReferenceOptions {
    pub fn validate(&self) -> Result<(), SynthError> {
        check(
            "edge length",
            self.edge_mm.is_finite() && (0.2..=50.0).contains(&self.edge_mm),
            "must be between 0.2 and 50 mm",
        )?;
        check(
            "reference noise",
            self.noise_mm.is_finite() && self.noise_mm >= 0.0 && self.noise_mm < 5.0,
            "must be between 0 and 5 mm",
        )?;
        check(
            "reference tag noise",
            self.tag_noise_mm.is_finite() && (0.0..5.0).contains(&self.tag_noise_mm),
            "must be between 0 and 5 mm",
        )?;
        check(
            "scanner reach",
            self.scanner_reach_mm.is_finite() && self.scanner_reach_mm >= 0.0,
            "must be a length ≥ 0",
        )
    }
}

impl MeasurementOptions {
    pub fn validate(&self) -> Result<(), SynthError> {
        check(
            "field of view",
            self.fov_half_angle_deg.is_finite() && (1.0..=90.0).contains(&self.fov_half_angle_deg),
            "half-angle must be between 1° and 90°",
        )?;
        if let Some(w) = self.fov_half_width_mm {
            check(
                "field of view width",
                w.is_finite() && w > 1.0,
                "must be more than 1 mm",
            )?;
        }
        check(
            "inner points",
            (100..=20_000_000).contains(&self.inner_points),
            "must be between 100 and 20 million",
        )?;
        for (name, value) in [
            ("inner noise", self.inner_noise_mm),
            ("tag noise", self.tag_noise_mm),
            ("outer noise", self.outer_noise_mm),
            ("poor patch bump", self.poor_patch_bump_mm),
        ] {
            check(
                name,
                value.is_finite() && (0.0..5.0).contains(&value),
                "must be between 0 and 5 mm",
            )?;
        }
        check(
            "outlier fraction",
            self.outlier_fraction.is_finite() && (0.0..=0.5).contains(&self.outlier_fraction),
            "must be between 0 and 0.5",
        )?;
        for (name, r) in [
            ("outlier range", self.outlier_range_mm),
            ("hole radius", self.hole_radius_mm),
            ("poor patch radius", self.poor_patch_radius_mm),
        ] {
            check(name, range_ok(r), "must be two lengths, low ≤ high")?;
        }
        for (name, value) in [
            ("outer edge length", self.outer_edge_mm),
            ("truth edge length", self.truth_edge_mm),
        ] {
            check(
                name,
                value.is_finite() && (0.2..=50.0).contains(&value),
                "must be between 0.2 and 50 mm",
            )?;
        }
        check(
            "occlusion",
            self.occlusion_clearance_mm >= 0.0 && self.occlusion_depth_mm >= 0.0,
            "distances must be ≥ 0",
        )?;
        check(
            "poor patch noise factor",
            self.poor_patch_noise_factor.is_finite() && self.poor_patch_noise_factor >= 0.0,
            "must be ≥ 0",
        )?;
        check(
            "camera reach",
            self.camera_reach_mm.is_finite() && self.camera_reach_mm >= 0.0,
            "must be a length ≥ 0",
        )
    }
}

/// The camera's view on the chart.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FieldOfView {
    pub half_angle_deg: f64,
    pub half_width_mm: f64,
    /// `u` at the start of the view and the view's length along `u` (mm).
    pub u_start: f64,
    pub u_length: f64,
    /// Wheel angles of the view's edges (rad).
    #[serde(skip)]
    pub theta_range: (f64, f64),
}

impl FieldOfView {
    pub fn new(model: &TyreModel, options: &MeasurementOptions, centre: f64) -> FieldOfView {
        let half_angle = options.fov_half_angle_deg.to_radians();
        let half_width = options
            .fov_half_width_mm
            .unwrap_or(model.spec().camera_half_width_mm)
            .min(model.half_length());
        FieldOfView {
            half_angle_deg: options.fov_half_angle_deg,
            half_width_mm: half_width,
            u_start: model.u_of_theta(centre - half_angle),
            u_length: 2.0 * half_angle * model.centreline_radius(),
            theta_range: (centre - half_angle, centre + half_angle),
        }
    }

    pub fn region(&self) -> ChartRegion {
        ChartRegion {
            u_start: self.u_start,
            u_length: self.u_length,
            v_min: -self.half_width_mm,
            v_max: self.half_width_mm,
        }
    }

    /// Whether chart `u` (any period) lies in the view.
    pub fn contains_u(&self, model: &TyreModel, u: f64) -> bool {
        let c = model.circumference();
        (u - self.u_start).rem_euclid(c) <= self.u_length
    }
}

/// A round hole or patch on the chart.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ChartDisc {
    pub u: f64,
    pub v: f64,
    pub radius_mm: f64,
}

/// What the inner cloud's points truly are (kept in memory, not written).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InnerPointTruth {
    pub u: f64,
    pub v: f64,
    /// Signed displacement along the true normal that was added (mm).
    pub offset_mm: f64,
    pub outlier: bool,
}

/// The inner cloud in the wheel frame with its truth.
pub struct InnerCloud {
    pub points: Vec<Point>,
    pub truth: Vec<InnerPointTruth>,
    pub holes: Vec<ChartDisc>,
}

fn disc_contains(d: &ChartDisc, model: &TyreModel, u: f64, v: f64) -> bool {
    let c = model.circumference();
    let mut du = (u - d.u).rem_euclid(c);
    if du > 0.5 * c {
        du -= c;
    }
    du * du + (v - d.v) * (v - d.v) <= d.radius_mm * d.radius_mm
}

fn random_discs(
    seed: u64,
    label: &str,
    count: usize,
    fov: &FieldOfView,
    radius: [f64; 2],
    model: &TyreModel,
) -> Vec<ChartDisc> {
    let mut rng = stream(seed, label, 0);
    (0..count)
        .map(|_| {
            let u = crate::pattern::wrap(
                fov.u_start + rng.random_range(0.0..=1.0) * fov.u_length,
                model.circumference(),
            );
            let v = rng.random_range(-fov.half_width_mm..=fov.half_width_mm);
            let r = if radius[1] > radius[0] {
                rng.random_range(radius[0]..radius[1])
            } else {
                radius[0]
            };
            ChartDisc { u, v, radius_mm: r }
        })
        .collect()
}

/// The DIC cloud: stratified points over the view (each row of the chart gets points in
/// proportion to its area), holes cut, noise along the normal, outliers.
pub fn inner_cloud(
    loaded: &LoadedTyre,
    fov: &FieldOfView,
    options: &MeasurementOptions,
    seed: u64,
) -> InnerCloud {
    let model = loaded.model;
    let w = fov.half_width_mm;
    let area_per_mm_v =
        |v: f64| model.meridian(v).position.x * fov.u_length / model.centreline_radius();
    // Total area by a fine sum over v, for the row spacing.
    let steps = 400;
    let total: f64 = (0..steps)
        .map(|k| {
            area_per_mm_v(-w + (k as f64 + 0.5) * 2.0 * w / steps as f64) * 2.0 * w / steps as f64
        })
        .sum();
    let spacing = (total / options.inner_points as f64).sqrt();
    let rows = ((2.0 * w / spacing).round() as usize).max(1);
    let dv = 2.0 * w / rows as f64;
    let holes = random_discs(
        seed,
        "holes",
        options.holes,
        fov,
        options.hole_radius_mm,
        model,
    );
    let per_row: Vec<(Vec<Point>, Vec<InnerPointTruth>)> = (0..rows)
        .into_par_iter()
        .map(|row| {
            let mut rng = stream(seed, "inner", row as u64);
            let v_lo = -w + row as f64 * dv;
            let row_area = area_per_mm_v(v_lo + 0.5 * dv) * dv;
            let n = ((row_area / (spacing * spacing)).round() as usize).max(1);
            let du = fov.u_length / n as f64;
            let mut points = Vec::with_capacity(n);
            let mut truth = Vec::with_capacity(n);
            for k in 0..n {
                let u = crate::pattern::wrap(
                    fov.u_start + (k as f64 + rng.random_range(0.0..1.0)) * du,
                    model.circumference(),
                );
                let v = v_lo + rng.random_range(0.0..1.0) * dv;
                let noise = normal(&mut rng) * options.inner_noise_mm;
                let outlier = rng.random_range(0.0..1.0) < options.outlier_fraction;
                let jump = {
                    let [lo, hi] = options.outlier_range_mm;
                    let d = if hi > lo {
                        rng.random_range(lo..hi)
                    } else {
                        lo
                    };
                    if rng.random_range(0.0..1.0) < 0.5 {
                        -d
                    } else {
                        d
                    }
                };
                if holes.iter().any(|h| disc_contains(h, model, u, v)) {
                    continue;
                }
                let p = loaded.inner_point(u, v);
                let offset = if outlier { jump } else { noise };
                points.push(p.position + p.normal * offset);
                truth.push(InnerPointTruth {
                    u,
                    v,
                    offset_mm: offset,
                    outlier,
                });
            }
            (points, truth)
        })
        .collect();
    let mut points = Vec::new();
    let mut truth = Vec::new();
    for (p, t) in per_row {
        points.extend(p);
        truth.extend(t);
    }
    InnerCloud {
        points,
        truth,
        holes,
    }
}

/// Adds noise along the vertex normals (from the faces) of `positions`, in fixed chunks.
pub fn add_normal_noise(
    positions: &mut [Point],
    faces: &[[u32; 3]],
    sigma: f64,
    seed: u64,
    label: &str,
) {
    if sigma <= 0.0 {
        return;
    }
    let normals = TriangleMesh::new(
        treadmap::PointCloud::from_positions(positions.to_vec()),
        faces.to_vec(),
    )
    .vertex_normals_from_faces();
    positions
        .par_chunks_mut(NOISE_CHUNK)
        .zip(normals.par_chunks(NOISE_CHUNK))
        .enumerate()
        .for_each(|(chunk, (ps, ns))| {
            let mut rng = stream(seed, label, chunk as u64);
            for (p, n) in ps.iter_mut().zip(ns) {
                *p += n * (normal(&mut rng) * sigma);
            }
        });
}

/// Whether a point of the measured outside is hidden by the obstacle: too close to it, or
/// facing it (looking out along the normal meets it within the occlusion depth).
pub fn hidden(
    obstacle: &Obstacle,
    p: &Point,
    outward: &Vector,
    options: &MeasurementOptions,
) -> bool {
    if obstacle.signed_distance(p) < options.occlusion_clearance_mm {
        return true;
    }
    let n = outward.norm();
    if n == 0.0 || options.occlusion_depth_mm <= 0.0 {
        return false;
    }
    obstacle
        .ray_hit(p, &(outward / n), options.occlusion_depth_mm)
        .is_some()
}

/// The measured outside: the loaded outer surface on its own mesh, hidden parts removed,
/// noise, and a few poorly reconstructed patches (a smooth bump and more noise).
pub struct MeasuredOutside {
    pub mesh: TriangleMesh,
    pub hidden_vertices: usize,
    pub patches: Vec<ChartDisc>,
}

pub fn measured_outside(
    loaded: &LoadedTyre,
    fov: &FieldOfView,
    options: &MeasurementOptions,
    seed: u64,
) -> MeasuredOutside {
    let model = loaded.model;
    let mesh: MaterialMesh =
        crate::mesh::outer_mesh(model, &fov.region(), options.outer_edge_mm, false);
    let positions: Vec<Point> = mesh.place(|m| loaded.place(m).position);
    let normals = TriangleMesh::new(
        treadmap::PointCloud::from_positions(positions.clone()),
        mesh.faces.clone(),
    )
    .vertex_normals_from_faces();
    let keep: Vec<bool> = match &loaded.obstacle {
        None => vec![true; positions.len()],
        Some(obstacle) => positions
            .par_iter()
            .zip(normals.par_iter())
            .map(|(p, n)| !hidden(obstacle, p, n, options))
            .collect(),
    };
    let hidden_vertices = keep.iter().filter(|k| !**k).count();
    // Poor patches on lug walls near the obstacle (anywhere on walls when unloaded).
    let mut rng = stream(seed, "patches", 0);
    let walls: Vec<usize> = (0..mesh.len())
        .filter(|&i| {
            keep[i] && {
                let m = mesh.points[i];
                model.surface_class(m.u, m.v) == crate::pattern::SurfaceClass::Wall
                    && loaded
                        .obstacle
                        .as_ref()
                        .is_none_or(|o| o.signed_distance(&positions[i]) < 40.0)
            }
        })
        .collect();
    let patches: Vec<ChartDisc> = (0..options.poor_patches)
        .filter_map(|_| {
            if walls.is_empty() {
                return None;
            }
            let m: MaterialPoint = mesh.points[walls[rng.random_range(0..walls.len())]];
            let [lo, hi] = options.poor_patch_radius_mm;
            let r = if hi > lo {
                rng.random_range(lo..hi)
            } else {
                lo
            };
            Some(ChartDisc {
                u: m.u,
                v: m.v,
                radius_mm: r,
            })
        })
        .collect();
    let (mesh, old) = mesh.retain_faces(&keep);
    let mut kept: Vec<Point> = old.iter().map(|&i| positions[i as usize]).collect();
    let kept_normals: Vec<Vector> = old.iter().map(|&i| normals[i as usize]).collect();
    // Bumps first (smooth, along the normal), then noise (more inside patches).
    for (i, p) in kept.iter_mut().enumerate() {
        let m = mesh.points[i];
        for d in &patches {
            if disc_contains(d, model, m.u, m.v) {
                let c = model.circumference();
                let mut du = (m.u - d.u).rem_euclid(c);
                if du > 0.5 * c {
                    du -= c;
                }
                let r2 = (du * du + (m.v - d.v).powi(2)) / (d.radius_mm * d.radius_mm);
                let bump = options.poor_patch_bump_mm * (1.0 - r2).max(0.0).powi(2);
                *p += kept_normals[i] * bump;
            }
        }
    }
    let sigma = options.outer_noise_mm;
    kept.par_chunks_mut(NOISE_CHUNK)
        .zip(kept_normals.par_chunks(NOISE_CHUNK))
        .enumerate()
        .for_each(|(chunk, (ps, ns))| {
            let mut rng = stream(seed, "outer noise", chunk as u64);
            for (k, (p, n)) in ps.iter_mut().zip(ns).enumerate() {
                let m = mesh.points[chunk * NOISE_CHUNK + k];
                let poor = patches.iter().any(|d| disc_contains(d, model, m.u, m.v));
                let s = if poor {
                    sigma * options.poor_patch_noise_factor
                } else {
                    sigma
                };
                *p += n * (normal(&mut rng) * s);
            }
        });
    MeasuredOutside {
        mesh: mesh.to_triangle_mesh(kept),
        hidden_vertices,
        patches,
    }
}
