//! Ground truth of a case, as written to `truth.json`, and how each figure is computed.
//!
//! Units are mm, mm², N; angles in degrees; poses are 4×4 homogeneous matrices, row-major,
//! named `target_from_source` (`wheel_from_camera` maps camera-frame points into the wheel
//! frame). Fields:
//!
//! * `format` — `"treadmap-synth truth 1"`.
//! * `scenario`, `tyre`, `designation`, `seed`, `options` — what was generated, with every
//!   option (reference, measurement, obstacle and mechanics settings).
//! * `wheel_from_camera` — the case's files are in the camera frame; `wheel_from_scanner` —
//!   the reference's files are in the scanner frame.
//! * `neutral_depth_mm` — depth of the carcass's neutral surface below the inner surface.
//! * `deflection_mm` — how far the obstacle was moved past first contact;
//!   `deflection_reached_mm` — that minus the largest gap or penetration left between the
//!   loaded outer surface and the obstacle where they meet (equal to `deflection_mm` when the
//!   tread rests on the obstacle); `carcass_deflection_mm` — how far the neutral surface on the
//!   centreline under the load moved towards the axle; `first_contact_y_mm` — the obstacle's
//!   top at first contact (wheel frame `y`).
//! * `contact_force_n` — resultant of the contact pressure (magnitude).
//! * `inner_strain` — strain of the inner surface over the camera's view (engineering strain,
//!   principal values of the change of the first fundamental form): `max_abs`, `max_tension`,
//!   `max_compression` (negative), the largest circumferential (`u`) and meridional (`v`)
//!   normal strains, and where the largest one is (`at_u`, `at_v`).
//! * `inner_arc_length` — the inner centreline over the view (`centreline_*`, at `v = 0` from
//!   the view's first to last `u`), the meridian at the contact centre over the view's width
//!   (`meridian_*`): reference and loaded lengths and the relative change; and the largest
//!   relative change of the centreline between neighbouring visible tags
//!   (`worst_tag_interval_change`), which is what an estimate anchored at the tags sees.
//! * `lug_compression` — `max_mm` (largest shortening of a rubber column), `mean_contact_mm`
//!   (mean over the contact area), and the volume balance of the lug bulges
//!   (`lost_volume_mm3`, `bulged_volume_mm3`).
//! * `contact` — the true contact region (rubber touching the obstacle): `net_area_mm2`
//!   (area of the loaded outer surface in contact, on a chart grid of `grid_mm`),
//!   `length_mm` (extent along the wheel's `x`, the rolling direction at the contact) and
//!   `width_mm` (along the axle), `centroid_wheel` and `centroid_camera`.
//!   `outer_truth.ply`'s `contact` field marks the same region vertex by vertex.
//! * `obstacle_camera`, `obstacle_wheel` — the obstacle in both frames: a plate as a plane
//!   `[A, B, C, D]` (unit normal, tyre on the positive side); a bar by centre, axes,
//!   dimensions, edge radius, its top plane and its base plate; an indenter by tip, axis
//!   (from the tip into the rod), radius and length. `null` when unloaded.
//! * `field_of_view` — the camera's view: half-angle, half-width `|v|`, `u_start`,
//!   `u_length`.
//! * `tags_visible` — ids of the tags in `tags.csv`.
//! * `inner_cloud` — points written, outliers among them, holes (chart centre and radius),
//!   noise; `outer_measured` — vertices, faces, vertices hidden by the obstacle, poorly
//!   reconstructed patches (chart centre, radius); `outer_truth` — vertices, faces.
//! * `solver` — the shell solver's report (load steps, iterations, convergence, energy,
//!   bead closure error).
//! * `model` — a one-line description of the mechanical model.

use crate::measure::{ChartDisc, FieldOfView};
use crate::mechanics::LoadedTyre;
use crate::mechanics::rubber;
use crate::mechanics::shell::SolverReport;
use crate::mesh::MaterialPoint;
use crate::obstacle::ObstacleDescription;
use crate::pattern::SurfaceClass;
use nalgebra::{Isometry3, Matrix2};
use rayon::prelude::*;
use serde::Serialize;
use treadmap::{Point, Vector};

/// Chart step of the strain grid (mm) and of the finite differences in it (mm).
const STRAIN_STEP: f64 = 2.0;
const STRAIN_DIFFERENCE: f64 = 0.5;
/// Step along the centreline and meridian for the arc lengths (mm).
const ARC_STEP: f64 = 0.2;
/// Finite-difference step for contact area elements (mm).
const AREA_DIFFERENCE: f64 = 0.05;

#[derive(Clone, Debug, Default, Serialize)]
pub struct StrainTruth {
    pub max_abs: f64,
    pub max_tension: f64,
    pub max_compression: f64,
    pub circumferential_max_abs: f64,
    pub meridional_max_abs: f64,
    pub at_u: f64,
    pub at_v: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct ArcTruth {
    pub centreline_reference_mm: f64,
    pub centreline_loaded_mm: f64,
    pub centreline_change: f64,
    pub meridian_reference_mm: f64,
    pub meridian_loaded_mm: f64,
    pub meridian_change: f64,
    pub worst_tag_interval_change: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct CompressionTruth {
    pub max_mm: f64,
    pub mean_contact_mm: f64,
    pub lost_volume_mm3: f64,
    pub bulged_volume_mm3: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct ContactTruth {
    pub net_area_mm2: f64,
    pub length_mm: f64,
    pub width_mm: f64,
    pub centroid_wheel: Option<[f64; 3]>,
    pub centroid_camera: Option<[f64; 3]>,
    pub grid_mm: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct CloudTruth {
    pub points: usize,
    pub outliers: usize,
    pub holes: Vec<ChartDisc>,
    pub noise_mm: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct MeshTruth {
    pub vertices: usize,
    pub faces: usize,
    pub hidden_vertices: usize,
    pub poor_patches: Vec<ChartDisc>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Truth {
    pub format: &'static str,
    pub scenario: String,
    pub tyre: String,
    pub designation: String,
    pub seed: u64,
    pub options: serde_json::Value,
    pub wheel_from_camera: [[f64; 4]; 4],
    pub wheel_from_scanner: [[f64; 4]; 4],
    pub neutral_depth_mm: f64,
    pub deflection_mm: f64,
    pub deflection_reached_mm: f64,
    pub carcass_deflection_mm: f64,
    pub first_contact_y_mm: Option<f64>,
    pub contact_force_n: f64,
    pub inner_strain: StrainTruth,
    pub inner_arc_length: ArcTruth,
    pub lug_compression: CompressionTruth,
    pub contact: ContactTruth,
    pub obstacle_camera: Option<ObstacleDescription>,
    pub obstacle_wheel: Option<ObstacleDescription>,
    pub field_of_view: FieldOfView,
    pub tags_visible: Vec<u32>,
    pub inner_cloud: CloudTruth,
    pub outer_measured: MeshTruth,
    pub outer_truth: MeshTruth,
    pub solver: Option<SolverReport>,
    pub model: &'static str,
}

/// One line for `truth.json`.
pub const MODEL_SUMMARY: &str = "discrete shell: inextensible meridians (B-spline tangent angle) \
at circumferential stations, bending + hoop membrane + shear + twist energy, beads held on the \
rim, Kirchhoff material lines about a neutral surface below the inner surface; tread rubber as \
compressible columns with volume-preserving wall bulge; Levenberg-Marquardt under displacement \
control";

/// Maps over the camera's view on a chart grid: the largest principal strain of the inner
/// surface and its displacement along the reference normal. Row-major, rows along `v`.
#[derive(Clone, Debug, Default)]
pub struct CaseMaps {
    pub cols: usize,
    pub rows: usize,
    /// `u − u(contact centre)` and `v` extents (mm).
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub strain: Vec<f32>,
    pub displacement: Vec<f32>,
}

/// The inner surface's strain over the view, and the maps behind it.
pub fn inner_strain(loaded: &LoadedTyre, fov: &FieldOfView) -> (StrainTruth, CaseMaps) {
    let model = loaded.model;
    let nu = ((fov.u_length / STRAIN_STEP).floor() as usize).max(1);
    let nv = ((2.0 * fov.half_width_mm / STRAIN_STEP).floor() as usize).max(1);
    let h = STRAIN_DIFFERENCE;
    let du = fov.u_length / nu as f64;
    let dv = 2.0 * fov.half_width_mm / nv as f64;
    let columns: Vec<(StrainTruth, Vec<f32>, Vec<f32>)> = (0..=nu)
        .into_par_iter()
        .map(|i| {
            let u = fov.u_start + i as f64 * du;
            let mut best = StrainTruth::default();
            let mut strains = Vec::with_capacity(nv + 1);
            let mut moves = Vec::with_capacity(nv + 1);
            for j in 0..=nv {
                let v = (-fov.half_width_mm + j as f64 * dv)
                    .clamp(-model.half_length() + h, model.half_length() - h);
                let loaded_at = |du: f64, dv: f64| loaded.inner_point(u + du, v + dv).position;
                let reference_at = |du: f64, dv: f64| model.inner_point(u + du, v + dv).position;
                let metric = |f: &dyn Fn(f64, f64) -> Point| {
                    let a = (f(h, 0.0) - f(-h, 0.0)) / (2.0 * h);
                    let b = (f(0.0, h) - f(0.0, -h)) / (2.0 * h);
                    Matrix2::new(a.dot(&a), a.dot(&b), a.dot(&b), b.dot(&b))
                };
                let reference = model.inner_point(u, v);
                moves.push(
                    (loaded.inner_point(u, v).position - reference.position).dot(&reference.normal)
                        as f32,
                );
                let g = metric(&loaded_at);
                let g0 = metric(&reference_at);
                let e_u = (g[(0, 0)] / g0[(0, 0)]).sqrt() - 1.0;
                let e_v = (g[(1, 1)] / g0[(1, 1)]).sqrt() - 1.0;
                // Principal stretches: eigenvalues of G0⁻¹G.
                let Some(inv) = g0.try_inverse() else {
                    strains.push(f32::NAN);
                    continue;
                };
                let c = inv * g;
                let tr = c.trace();
                let det = c.determinant();
                let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
                let (l1, l2) = (0.5 * tr + disc, 0.5 * tr - disc);
                let (s1, s2) = (l1.max(0.0).sqrt() - 1.0, l2.max(0.0).sqrt() - 1.0);
                let big = s1.abs().max(s2.abs());
                strains.push(big as f32);
                best.max_tension = best.max_tension.max(s1);
                best.max_compression = best.max_compression.min(s2);
                best.circumferential_max_abs = best.circumferential_max_abs.max(e_u.abs());
                best.meridional_max_abs = best.meridional_max_abs.max(e_v.abs());
                if big > best.max_abs {
                    best.max_abs = big;
                    best.at_u = crate::pattern::wrap(u, model.circumference());
                    best.at_v = v;
                }
            }
            (best, strains, moves)
        })
        .collect();
    let mut out = StrainTruth::default();
    let (cols, rows) = (nu + 1, nv + 1);
    let mut strain = vec![f32::NAN; cols * rows];
    let mut displacement = vec![f32::NAN; cols * rows];
    for (i, (c, strains, moves)) in columns.into_iter().enumerate() {
        for j in 0..rows {
            strain[j * cols + i] = strains[j];
            displacement[j * cols + i] = moves[j];
        }
        out.max_tension = out.max_tension.max(c.max_tension);
        out.max_compression = out.max_compression.min(c.max_compression);
        out.circumferential_max_abs = out.circumferential_max_abs.max(c.circumferential_max_abs);
        out.meridional_max_abs = out.meridional_max_abs.max(c.meridional_max_abs);
        if c.max_abs > out.max_abs {
            out.max_abs = c.max_abs;
            out.at_u = c.at_u;
            out.at_v = c.at_v;
        }
    }
    let half_u = 0.5 * fov.u_length;
    let maps = CaseMaps {
        cols,
        rows,
        x_range: (-half_u - 0.5 * du, half_u + 0.5 * du),
        y_range: (-fov.half_width_mm - 0.5 * dv, fov.half_width_mm + 0.5 * dv),
        strain,
        displacement,
    };
    (out, maps)
}

fn polyline_length(points: impl Iterator<Item = Point>) -> f64 {
    let mut length = 0.0;
    let mut prev: Option<Point> = None;
    for p in points {
        if let Some(q) = prev {
            length += (p - q).norm();
        }
        prev = Some(p);
    }
    length
}

/// Arc lengths of the inner centreline and the central meridian, loaded against reference.
pub fn inner_arc_length(loaded: &LoadedTyre, fov: &FieldOfView, tag_us: &[f64]) -> ArcTruth {
    let model = loaded.model;
    let steps = |len: f64| ((len / ARC_STEP).ceil() as usize).max(1);
    let nu = steps(fov.u_length);
    let along = |f: &dyn Fn(f64) -> Point, n: usize| {
        polyline_length((0..=n).map(|k| f(k as f64 / n as f64)))
    };
    let centre_loaded = along(
        &|t| {
            loaded
                .inner_point(fov.u_start + t * fov.u_length, 0.0)
                .position
        },
        nu,
    );
    let centre_reference = fov.u_length;
    let u_centre = fov.u_start + 0.5 * fov.u_length;
    let w = fov.half_width_mm;
    let nv = steps(2.0 * w);
    let meridian_loaded = along(
        &|t| loaded.inner_point(u_centre, -w + t * 2.0 * w).position,
        nv,
    );
    let meridian_reference = along(
        &|t| model.inner_point(u_centre, -w + t * 2.0 * w).position,
        nv,
    );
    let mut worst: f64 = 0.0;
    for pair in tag_us.windows(2) {
        let (a, mut b) = (pair[0], pair[1]);
        if b < a {
            b += model.circumference();
        }
        let n = steps(b - a);
        let l = along(&|t| loaded.inner_point(a + t * (b - a), 0.0).position, n);
        let change = l / (b - a) - 1.0;
        if change.abs() > worst.abs() {
            worst = change;
        }
    }
    ArcTruth {
        centreline_reference_mm: centre_reference,
        centreline_loaded_mm: centre_loaded,
        centreline_change: centre_loaded / centre_reference - 1.0,
        meridian_reference_mm: meridian_reference,
        meridian_loaded_mm: meridian_loaded,
        meridian_change: meridian_loaded / meridian_reference - 1.0,
        worst_tag_interval_change: worst,
    }
}

/// Contact, compression and deflection figures on the chart grid of the pressed region.
pub struct ContactFigures {
    pub contact: ContactTruth,
    pub compression: CompressionTruth,
    /// Largest gap (> 0) or penetration (< 0) between the loaded tread and the obstacle
    /// where the column tops were pressed.
    pub worst_gap_mm: f64,
}

pub fn contact_figures(
    loaded: &LoadedTyre,
    grid: f64,
    camera_from_wheel: &Isometry3<f64>,
) -> ContactFigures {
    let model = loaded.model;
    let (Some(obstacle), Some((u0, ul, v0, v1))) = (&loaded.obstacle, loaded.pressed_region) else {
        return ContactFigures {
            contact: ContactTruth {
                grid_mm: grid,
                ..ContactTruth::default()
            },
            compression: CompressionTruth::default(),
            worst_gap_mm: 0.0,
        };
    };
    let nu = (ul / grid).ceil() as usize;
    let nv = ((v1 - v0) / grid).ceil() as usize;
    let depth = loaded.field.neutral_depth();
    struct Row {
        area: f64,
        moment: Vector,
        compression_area: f64,
        max_compression: f64,
        worst_gap: f64,
        x: (f64, f64),
        z: (f64, f64),
    }
    let rows: Vec<Row> = (0..=nu)
        .into_par_iter()
        .map(|i| {
            let u = u0 + i as f64 * grid;
            let mut row = Row {
                area: 0.0,
                moment: Vector::zeros(),
                compression_area: 0.0,
                max_compression: 0.0,
                worst_gap: 0.0,
                x: (f64::MAX, f64::MIN),
                z: (f64::MAX, f64::MIN),
            };
            for j in 0..=nv {
                let v = v0 + j as f64 * grid;
                if v.abs() >= model.half_length() {
                    continue;
                }
                let sample = model.pattern_sample(u, v);
                let col = rubber::column(model, &loaded.field, Some(obstacle), u, v, &sample);
                if col.compression <= 0.0 {
                    continue;
                }
                let t = model.base_thickness(v) + sample.height;
                // The surface point's own shortening (columns shorten in proportion to height).
                let surface_share = ((t - depth) / (col.top - depth)).clamp(0.0, 1.0);
                row.max_compression = row.max_compression.max(col.compression * surface_share);
                let on_top = (t - col.top).abs() < 1e-9
                    && (sample.class == SurfaceClass::Top || sample.feature.is_none());
                if !on_top {
                    continue;
                }
                let placed = loaded.place(&MaterialPoint { u, v, h: t });
                let gap = obstacle.signed_distance(&placed.position);
                if gap.abs() > row.worst_gap.abs() {
                    row.worst_gap = gap;
                }
                // Area element of the pressed column tops (smooth across lug edges).
                let top_at = |du: f64, dv: f64| {
                    let (uu, vv) = (u + du, v + dv);
                    let theta = model.theta_of_u(uu);
                    let s = model.profile().offset_arc_length(vv, depth);
                    let frame = loaded.field.neutral(model, theta, s);
                    let tip = frame.position + frame.normal * (col.top - depth);
                    tip - frame.normal * obstacle.depth_along(&tip, &frame.normal)
                };
                let h = AREA_DIFFERENCE;
                let a = (top_at(h, 0.0) - top_at(-h, 0.0)) / (2.0 * h);
                let b = (top_at(0.0, h) - top_at(0.0, -h)) / (2.0 * h);
                let area = a.cross(&b).norm() * grid * grid;
                row.area += area;
                row.moment += placed.position.coords * area;
                row.compression_area += col.compression * area;
                row.x = (
                    row.x.0.min(placed.position.x),
                    row.x.1.max(placed.position.x),
                );
                row.z = (
                    row.z.0.min(placed.position.z),
                    row.z.1.max(placed.position.z),
                );
            }
            row
        })
        .collect();
    let mut area = 0.0;
    let mut moment = Vector::zeros();
    let mut compression_area = 0.0;
    let mut max_compression: f64 = 0.0;
    let mut worst_gap: f64 = 0.0;
    let (mut x, mut z) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
    for r in rows {
        area += r.area;
        moment += r.moment;
        compression_area += r.compression_area;
        max_compression = max_compression.max(r.max_compression);
        if r.worst_gap.abs() > worst_gap.abs() {
            worst_gap = r.worst_gap;
        }
        x = (x.0.min(r.x.0), x.1.max(r.x.1));
        z = (z.0.min(r.z.0), z.1.max(r.z.1));
    }
    let centroid = (area > 0.0).then(|| Point::from(moment / area));
    ContactFigures {
        contact: ContactTruth {
            net_area_mm2: area,
            length_mm: if area > 0.0 { x.1 - x.0 } else { 0.0 },
            width_mm: if area > 0.0 { z.1 - z.0 } else { 0.0 },
            centroid_wheel: centroid.map(|c| [c.x, c.y, c.z]),
            centroid_camera: centroid.map(|c| {
                let q = camera_from_wheel * c;
                [q.x, q.y, q.z]
            }),
            grid_mm: grid,
        },
        compression: CompressionTruth {
            max_mm: max_compression,
            mean_contact_mm: if area > 0.0 {
                compression_area / area
            } else {
                0.0
            },
            lost_volume_mm3: loaded.bulges.lost_volume_mm3,
            bulged_volume_mm3: loaded.bulges.bulged_volume_mm3,
        },
        worst_gap_mm: worst_gap,
    }
}

/// How far the neutral surface on the centreline under the load moved towards the axle.
pub fn carcass_deflection(loaded: &LoadedTyre, centre: f64) -> f64 {
    let model = loaded.model;
    let u = model.u_of_theta(centre);
    let depth = loaded.field.neutral_depth();
    let reference = model.inner_point(u, 0.0);
    let now = loaded.inner_point(u, 0.0);
    let r0 = (reference.position + reference.normal * depth)
        .coords
        .xy()
        .norm();
    let r1 = (now.position + now.normal * depth).coords.xy().norm();
    r0 - r1
}
