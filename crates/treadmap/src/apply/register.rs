//! Registration of a measurement into the wheel frame from the tags the cameras saw.
//!
//! Under load every tag in view moves: the synthetic agri tyre at 30 mm moves the tag at the
//! centre of the patch 32 mm and even the tags 32° away by 4–5 mm, along the tyre's own plane.
//! What does not move is the plane: the tags stay on the centre plane of the tyre to well
//! under a millimetre, because the load bends the carcass about the axle's direction. So the
//! fit is split in two, each robust in its own way:
//!
//! 1. **Out of the plane** (axle direction and lateral offset, 3 degrees of freedom): the
//!    measured tags must sit at their reference heights z; a Tukey fit with a tight cut-off
//!    finds misdetected tags. This is what the estimate is sensitive to (a 0.5° error in the
//!    axle costs about 0.1 mm RMS on the loaded synthetic cases).
//! 2. **In the plane** (turn about the axle and the centre's position, 3 degrees of freedom):
//!    a load pushes tags towards the axle, so each tag may sink below its reference circle
//!    at a cost proportional to the depth (an L1 prior: the least-moved tags stay on their
//!    circle); any other misfit is squared and, beyond a robust cut-off, rejected as a
//!    misdetection. A "largest rigid subset" consensus was tried first and failed: part of
//!    a flattened patch is rigidly consistent with itself, and put the centre 50–100 mm off.
//!    The estimate barely depends on this part: the arc length is anchored at the tags, and
//!    a 15 mm error in the centre costs about 0.01 mm RMS on the loaded synthetic cases.

use crate::apply::fast_math::{avx2_where_available, fast_atan2};
use crate::geometry::{Point, TagSet, Vector};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2};
use rayon::prelude::*;

/// How the tag fit decides which tags moved.
#[derive(Clone, Debug, PartialEq)]
pub struct TagFitSettings {
    /// Smallest Tukey cut-off for the tags' heights above the centre plane (mm); it grows
    /// with their scatter.
    pub plane_tukey_mm: f64,
    /// RMS of the tags' heights above which the tags themselves are suspect (mm).
    pub max_plane_rms_mm: f64,
    /// Smallest Tukey cut-off in the plane for misfit other than sinking towards the axle
    /// (mm); it grows with the tags' scatter.
    pub in_plane_tukey_mm: f64,
    /// Cost of a tag sinking towards the axle, in mm of squared misfit per mm of depth: small
    /// enough that noise does not sink tags, large enough that the least-moved tags stay on
    /// their circle.
    pub sink_cost_mm: f64,
    /// RMS in the plane of the tags that place the measurement above which the ids are
    /// suspect (mm): a load moves the least-moved tags a few mm, a wrong id a tag spacing.
    pub max_in_plane_rms_mm: f64,
}

impl Default for TagFitSettings {
    fn default() -> Self {
        TagFitSettings {
            plane_tukey_mm: 2.0,
            max_plane_rms_mm: 1.5,
            in_plane_tukey_mm: 3.0,
            sink_cost_mm: 1.0,
            max_in_plane_rms_mm: 12.0,
        }
    }
}

/// Result of the tag fit.
#[derive(Clone, Debug, PartialEq)]
pub struct TagRegistration {
    /// Takes camera-frame points into the wheel frame.
    pub wheel_from_camera: Isometry3<f64>,
    /// Tags that agree with the pose in the plane (ids).
    pub used: Vec<u32>,
    /// Tags that moved with the load (or were misdetected) and carry no weight (ids).
    pub rejected: Vec<u32>,
    /// RMS distance of the used tags from their reference positions after the fit (mm).
    pub rms_mm: f64,
    /// RMS of all kept tags' heights above their reference heights (mm).
    pub plane_rms_mm: f64,
    /// Agreement distance at which the in-plane fit settled (mm).
    pub agreement_mm: f64,
}

/// Why a measurement could not be registered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RegistrationError {
    #[error("tag ids {ids:?} are not in the map (is this the map of this tyre?)")]
    UnknownTags { ids: Vec<u32> },
    #[error(
        "{found} usable tags; at least 3 are needed to place the measurement (or give the rig pose)"
    )]
    TooFewTags { found: usize },
    #[error(
        "no 3 tags agree on a pose within {agreement_mm} mm: the tags are misplaced or wrongly identified (or give the rig pose)"
    )]
    NoConsensus { agreement_mm: f64 },
    #[error(
        "the tags scatter by {rms_mm:.2} mm RMS about the tyre's centre plane (limit {limit_mm} mm): check the tag detections"
    )]
    PoorFit { rms_mm: f64, limit_mm: f64 },
}

/// Weighted Kabsch: the rigid transform taking `from` onto `to` (least squares).
pub fn kabsch(from: &[Point], to: &[Point], weights: &[f64]) -> Option<Isometry3<f64>> {
    let total: f64 = weights.iter().sum();
    if total <= 0.0 || from.len() < 3 {
        return None;
    }
    let centroid = |pts: &[Point]| -> Vector {
        pts.iter()
            .zip(weights)
            .map(|(p, w)| p.coords * *w)
            .sum::<Vector>()
            / total
    };
    let (cf, ct) = (centroid(from), centroid(to));
    let mut h = Matrix3::zeros();
    for ((a, b), w) in from.iter().zip(to).zip(weights) {
        h += (a.coords - cf) * (b.coords - ct).transpose() * *w;
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let translation = ct - rotation * cf;
    Some(Isometry3::from_parts(
        Translation3::from(translation),
        rotation,
    ))
}

/// Tukey biweight of a residual `e` at cut-off `c`.
fn tukey(e: f64, c: f64) -> f64 {
    let x = e / c;
    if x.abs() < 1.0 {
        (1.0 - x * x).powi(2)
    } else {
        0.0
    }
}

/// Median absolute value to standard deviation for normally distributed residuals.
const MAD_TO_SIGMA: f64 = 1.4826;

/// The 1.4826 × median absolute value: a robust standard deviation.
fn robust_sigma(values: impl Iterator<Item = f64>) -> f64 {
    let mut abs: Vec<f64> = values.map(f64::abs).collect();
    if abs.is_empty() {
        return 0.0;
    }
    let mid = abs.len() / 2;
    abs.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    MAD_TO_SIGMA * abs[mid]
}

/// The tyre's centre plane in the camera frame: wheel `z = axle · x + offset`.
struct CentrePlane {
    /// The wheel frame's z axis (along the axle) in the camera frame.
    axle: Vector,
    offset: f64,
    /// Tukey weight of each tag's height.
    weights: Vec<f64>,
    rms_mm: f64,
}

/// Fits the centre plane so that each measured tag sits at its reference height `heights`.
fn fit_centre_plane(
    from: &[Point],
    heights: &[f64],
    initial_axle: Vector,
    settings: &TagFitSettings,
) -> CentrePlane {
    let mut axle = initial_axle.normalize();
    let mut offset = heights
        .iter()
        .zip(from)
        .map(|(z, a)| z - axle.dot(&a.coords))
        .sum::<f64>()
        / from.len() as f64;
    let residual =
        |axle: &Vector, offset: f64, k: usize| axle.dot(&from[k].coords) + offset - heights[k];
    let mut weights = vec![1.0; from.len()];
    const ITERATIONS: usize = 30;
    const TUKEY_SIGMAS: f64 = 4.685;
    for _ in 0..ITERATIONS {
        let r: Vec<f64> = (0..from.len())
            .map(|k| residual(&axle, offset, k))
            .collect();
        let c = (TUKEY_SIGMAS * robust_sigma(r.iter().copied())).max(settings.plane_tukey_mm);
        for (w, e) in weights.iter_mut().zip(&r) {
            *w = tukey(*e, c);
        }
        // Gauss–Newton in the two directions that tilt the axle, and the offset.
        let t1 = axle
            .cross(&Vector::x())
            .try_normalize(1e-6)
            .unwrap_or_else(|| axle.cross(&Vector::y()).normalize());
        let t2 = axle.cross(&t1);
        let mut a = Matrix3::zeros();
        let mut b = nalgebra::Vector3::zeros();
        for (k, p) in from.iter().enumerate() {
            let j = nalgebra::Vector3::new(t1.dot(&p.coords), t2.dot(&p.coords), 1.0);
            a += j * j.transpose() * weights[k];
            b -= j * (weights[k] * r[k]);
        }
        let Some(step) = a.cholesky().map(|ch| ch.solve(&b)) else {
            break;
        };
        axle = (axle + t1 * step.x + t2 * step.y).normalize();
        offset += step.z;
        const CONVERGED: f64 = 1e-12;
        if step.x.hypot(step.y) < CONVERGED && step.z.abs() < 1e-9 {
            break;
        }
    }
    let (mut sum_sq, mut count) = (0.0, 0usize);
    for (k, w) in weights.iter().enumerate() {
        if *w > 0.0 {
            sum_sq += residual(&axle, offset, k).powi(2);
            count += 1;
        }
    }
    CentrePlane {
        axle,
        offset,
        weights,
        rms_mm: (sum_sq / count.max(1) as f64).sqrt(),
    }
}

/// Weighted 2D Procrustes: the rotation angle and translation taking `from` onto `to`.
fn procrustes_2d(
    from: &[Vector2<f64>],
    to: &[Vector2<f64>],
    weights: &[f64],
) -> Option<(f64, Vector2<f64>)> {
    let total: f64 = weights.iter().sum();
    if total <= 0.0 {
        return None;
    }
    let cf = from
        .iter()
        .zip(weights)
        .map(|(p, w)| p * *w)
        .sum::<Vector2<f64>>()
        / total;
    let ct = to
        .iter()
        .zip(weights)
        .map(|(p, w)| p * *w)
        .sum::<Vector2<f64>>()
        / total;
    let (mut dot, mut cross) = (0.0, 0.0);
    for ((a, b), w) in from.iter().zip(to).zip(weights) {
        let (a, b) = (a - cf, b - ct);
        dot += w * a.dot(&b);
        cross += w * (a.x * b.y - a.y * b.x);
    }
    let angle = cross.atan2(dot);
    let (s, c) = angle.sin_cos();
    let turned = Vector2::new(c * cf.x - s * cf.y, s * cf.x + c * cf.y);
    Some((angle, ct - turned))
}

/// The in-plane pose (turn, shift) with each tag's sinking towards the axle.
struct InPlaneFit {
    pose: (f64, Vector2<f64>),
    sink: Vec<f64>,
    weights: Vec<f64>,
    cutoff: f64,
}

/// Block-coordinate descent of the in-plane fit over the tags in `kept`: the sink depths for
/// the pose, then the pose for the sunk targets. `None` when fewer than three tags keep
/// weight.
fn fit_in_plane(
    from: &[Vector2<f64>],
    to: &[Vector2<f64>],
    kept: &[bool],
    start: (f64, Vector2<f64>),
    settings: &TagFitSettings,
) -> Option<InPlaneFit> {
    let n = from.len();
    let mut fit = InPlaneFit {
        pose: start,
        sink: vec![0.0; n],
        weights: vec![0.0; n],
        cutoff: f64::INFINITY,
    };
    let mut targets = to.to_vec();
    let mut unexplained = vec![0.0; n];
    const ITERATIONS: usize = 200;
    const TUKEY_SIGMAS: f64 = 4.685;
    const CONVERGED_MM: f64 = 1e-9;
    for _ in 0..ITERATIONS {
        for k in 0..n {
            let p = turn_and_shift(fit.pose, &from[k]);
            let radial = to[k].try_normalize(1e-9).unwrap_or_else(Vector2::x);
            let e = p - to[k];
            fit.sink[k] = (-e.dot(&radial) - settings.sink_cost_mm).max(0.0);
            targets[k] = to[k] - radial * fit.sink[k];
            unexplained[k] = (p - targets[k]).norm();
        }
        let sigma = robust_sigma((0..n).filter(|&k| kept[k]).map(|k| unexplained[k]));
        fit.cutoff = (TUKEY_SIGMAS * sigma).max(settings.in_plane_tukey_mm);
        for k in 0..n {
            fit.weights[k] = if kept[k] {
                tukey(unexplained[k], fit.cutoff)
            } else {
                0.0
            };
        }
        if fit.weights.iter().filter(|&&w| w > 0.0).count() < 3 {
            return None;
        }
        let next = procrustes_2d(from, &targets, &fit.weights)?;
        // A turn in rad × 1000 is its movement in mm a metre out.
        let moved = (next.0 - fit.pose.0).abs() * 1e3 + (next.1 - fit.pose.1).norm();
        fit.pose = next;
        if moved < CONVERGED_MM {
            break;
        }
    }
    Some(fit)
}

/// Applies an in-plane pose (turn angle, then shift) to a point.
fn turn_and_shift((angle, shift): (f64, Vector2<f64>), p: &Vector2<f64>) -> Vector2<f64> {
    let (s, c) = angle.sin_cos();
    Vector2::new(c * p.x - s * p.y, s * p.x + c * p.y) + shift
}

/// Registers `measured` (camera frame) onto `reference` (wheel frame) by tag id.
pub fn register_tags(
    reference: &TagSet,
    measured: &TagSet,
    settings: &TagFitSettings,
) -> Result<TagRegistration, RegistrationError> {
    let unknown: Vec<u32> = measured
        .iter()
        .filter(|t| reference.get(t.id).is_none())
        .map(|t| t.id)
        .collect();
    if !unknown.is_empty() {
        return Err(RegistrationError::UnknownTags { ids: unknown });
    }
    let ids: Vec<u32> = measured.iter().map(|t| t.id).collect();
    let from: Vec<Point> = measured.iter().map(|t| t.centre).collect();
    let to: Vec<Point> = ids
        .iter()
        .map(|&id| reference.get(id).expect("checked above").centre)
        .collect();
    let n = ids.len();
    if n < 3 {
        return Err(RegistrationError::TooFewTags { found: n });
    }
    let no_consensus = RegistrationError::NoConsensus {
        agreement_mm: settings.max_in_plane_rms_mm,
    };

    // 1. The centre plane, from a plain fit of all tags (its axle is right even when the
    // tags moved in the plane, since they moved in the plane).
    let initial = kabsch(&from, &to, &vec![1.0; n]).ok_or(no_consensus.clone())?;
    let heights: Vec<f64> = to.iter().map(|p| p.z).collect();
    let plane = fit_centre_plane(
        &from,
        &heights,
        initial.rotation.inverse() * Vector::z(),
        settings,
    );
    if plane.weights.iter().filter(|&&w| w > 0.0).count() < 3 {
        return Err(no_consensus);
    }
    if plane.rms_mm > settings.max_plane_rms_mm {
        return Err(RegistrationError::PoorFit {
            rms_mm: plane.rms_mm,
            limit_mm: settings.max_plane_rms_mm,
        });
    }
    // Camera → a frame whose z is the wheel's: e1, e2 span the plane, oriented as the plain
    // fit's x and y so that the in-plane turn is small.
    let e1 = {
        let x = initial.rotation.inverse() * Vector::x();
        (x - plane.axle * plane.axle.dot(&x)).normalize()
    };
    let e2 = plane.axle.cross(&e1);
    let project = |p: &Point| Vector2::new(e1.dot(&p.coords), e2.dot(&p.coords));
    let from_2d: Vec<Vector2<f64>> = from.iter().map(project).collect();
    let to_2d: Vec<Vector2<f64>> = to.iter().map(|p| Vector2::new(p.x, p.y)).collect();

    // 2. In the plane. A load pushes tags towards the axle (the plate flattens the ring, a
    // cleat or indenter dents it) and lets them spread a little along it. So each tag may
    // sink below its reference radius at a cost proportional to the depth (an L1 prior: few
    // tags move, and the least-moved sit on their circle), while any other misfit is squared
    // and, beyond a robust cut-off, rejected as a misdetection. Block-coordinate descent:
    // the sink depths for the pose, then the pose for the sunk targets.
    let kept: Vec<bool> = plane.weights.iter().map(|&w| w > 0.0).collect();
    let all: Vec<f64> = kept.iter().map(|&k| if k { 1.0 } else { 0.0 }).collect();
    let start = procrustes_2d(&from_2d, &to_2d, &all).ok_or(no_consensus.clone())?;
    let fit = fit_in_plane(&from_2d, &to_2d, &kept, start, settings).ok_or(no_consensus.clone())?;
    // Then once more without the tags that sank deeper than the cut-off: they moved with the
    // load, and their sinking cost would otherwise pull the pose towards them.
    let unmoved: Vec<bool> = (0..n)
        .map(|k| fit.weights[k] > 0.0 && fit.sink[k] <= settings.in_plane_tukey_mm)
        .collect();
    let fit = if unmoved.iter().filter(|&&u| u).count() >= 3 {
        fit_in_plane(&from_2d, &to_2d, &unmoved, fit.pose, settings).unwrap_or(fit)
    } else {
        fit
    };
    let (pose, sink, weights, agreement) = (fit.pose, fit.sink, fit.weights, fit.cutoff);

    // Compose: camera → (e1, e2, axle) → turn and shift in the plane.
    let (s, c) = pose.0.sin_cos();
    let (t1, t2) = (e1 * c - e2 * s, e1 * s + e2 * c);
    let rotation = Matrix3::from_rows(&[t1.transpose(), t2.transpose(), plane.axle.transpose()]);
    let rotation =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
    let wheel_from_camera = Isometry3::from_parts(
        Translation3::new(pose.1.x, pose.1.y, plane.offset),
        rotation,
    );
    // Tags that sank more than the cut-off moved with the load; the rest place the pose.
    let (mut used, mut rejected) = (Vec::new(), Vec::new());
    let mut sum_sq = 0.0;
    for k in 0..n {
        if weights[k] > 0.0 && sink[k] <= settings.in_plane_tukey_mm {
            used.push(ids[k]);
            sum_sq += (wheel_from_camera * from[k] - to[k]).norm_squared();
        } else {
            rejected.push(ids[k]);
        }
    }
    let rms_mm = (sum_sq / used.len().max(1) as f64).sqrt();
    if used.len() < 3 || rms_mm > settings.max_in_plane_rms_mm {
        return Err(no_consensus);
    }
    Ok(TagRegistration {
        wheel_from_camera,
        rms_mm,
        used,
        rejected,
        plane_rms_mm: plane.rms_mm,
        agreement_mm: agreement,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Tag;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn ring(n: u32, radius: f64) -> TagSet {
        TagSet::new(
            (0..n)
                .map(|id| {
                    let a = id as f64 * 2.0 * std::f64::consts::PI / n as f64;
                    Tag {
                        id,
                        centre: Point::new(radius * a.cos(), radius * a.sin(), 0.0),
                        normal: None,
                    }
                })
                .collect(),
        )
        .unwrap()
    }

    fn random_pose(rng: &mut ChaCha8Rng) -> Isometry3<f64> {
        let axis = Vector::new(rng.random(), rng.random(), rng.random()).normalize();
        Isometry3::from_parts(
            Translation3::new(
                rng.random_range(-500.0..500.0),
                rng.random_range(-500.0..500.0),
                rng.random_range(0.0..800.0),
            ),
            UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(axis),
                rng.random_range(0.0..3.0),
            ),
        )
    }

    /// The residual pass's vectorised loops against the obvious per-point computation
    /// (libm's atan2, a division wherever one is written), on points in and off a profile's
    /// span, seen through a random pose.
    #[test]
    fn the_residual_pass_matches_the_obvious_version() {
        use crate::apply::polar_profile::PolarProfile;
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let profile = PolarProfile {
            centre_rho: 300.0,
            phi_start: -1.3,
            phi_step: 0.004,
            radius: (0..650)
                .map(|k| 140.0 + 6.0 * (k as f64 * 0.02).sin())
                .collect(),
        };
        let pose = random_pose(&mut rng);
        let camera_from_wheel = pose.inverse();
        // Points around the section circle (some beyond either end of the profile), turned
        // about the axle, put into the camera frame.
        let wheel: Vec<Point> = (0..3000)
            .map(|_| {
                let (theta, phi): (f64, f64) =
                    (rng.random_range(-3.1..3.1), rng.random_range(-1.6..1.6));
                let d = 140.0 + rng.random_range(-10.0..10.0);
                let rho = profile.centre_rho + d * f64::cos(phi);
                Point::new(rho * theta.cos(), rho * theta.sin(), d * phi.sin())
            })
            .collect();
        let mut refiner = SurfaceRefiner {
            sample: wheel.iter().map(|p| camera_from_wheel * p).collect(),
            ..SurfaceRefiner::default()
        };
        let n = refiner.sample.len();
        refiner.prepare_slope(&profile);
        refiner.residual.resize(n, 0.0);
        for column in &mut refiner.jacobian {
            column.resize(n, 0.0);
        }
        refiner.residuals(&pose, &profile);
        let last = (profile.radius.len() - 2) as f64;
        let (mut compared, mut off) = (0, 0);
        for (k, q) in refiner.sample.iter().enumerate() {
            let p = pose * q;
            let rho = p.x.hypot(p.y);
            let dr = rho - profile.centre_rho;
            let d = dr.hypot(p.z);
            let x = (p.z.atan2(dr) - profile.phi_start) / profile.phi_step;
            // Too near an end of the profile for the fast atan2 to be sure of the side.
            if (x - 1.0).abs() < 1e-4 || (x - last).abs() < 1e-4 {
                continue;
            }
            if !(x >= 1.0 && x < last) {
                assert!(refiner.residual[k].is_nan(), "point {k} is off the profile");
                off += 1;
                continue;
            }
            let i = x as usize;
            let t = x - i as f64;
            let (radius, slope) = (&profile.radius, &refiner.slope);
            let r = radius[i] + t * (radius[i + 1] - radius[i]);
            let r_prime = slope[i] + t * (slope[i + 1] - slope[i]);
            let (c, s) = (dr / d, p.z / d);
            let (tr, tz) = (r_prime * c - r * s, r_prime * s + r * c);
            let len = tr.hypot(tz);
            let (nr, nz) = (tz / len, -tr / len);
            let normal = Vector::new(p.x / rho * nr, p.y / rho * nr, nz);
            let turn = p.coords.cross(&normal);
            let expected = [(d - r) * (c * nr + s * nz), turn.x, turn.y, normal.z];
            let got = [
                refiner.residual[k],
                refiner.jacobian[0][k],
                refiner.jacobian[1][k],
                refiner.jacobian[2][k],
            ];
            for (e, g) in expected.iter().zip(&got) {
                // The fast atan2 is within 4.1e-8 rad: a few 1e-6 of a sample's step.
                assert!(
                    (e - g).abs() < 1e-5 * (1.0 + e.abs()),
                    "point {k}: {g} against {e}"
                );
            }
            compared += 1;
        }
        assert!(
            compared > 2000 && off > 100,
            "{compared} compared, {off} off the profile"
        );
    }

    #[test]
    fn recovers_pose_with_moved_tags() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let reference = ring(54, 340.0);
        let camera_from_wheel = random_pose(&mut rng);
        // The camera sees tags 40..=50; the middle five were pushed 5–30 mm towards the axle.
        let seen: Vec<Tag> = (40..=50)
            .map(|id| {
                let mut c = reference.get(id).unwrap().centre;
                if (43..=47).contains(&id) {
                    let push = 5.0 + 25.0 * (1.0 - ((id as f64 - 45.0) / 2.5).abs());
                    c -= c.coords.normalize() * push;
                }
                c += Vector::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                );
                Tag {
                    id,
                    centre: camera_from_wheel * c,
                    normal: None,
                }
            })
            .collect();
        let fit = register_tags(
            &reference,
            &TagSet::new(seen).unwrap(),
            &TagFitSettings::default(),
        )
        .unwrap();
        assert_eq!(fit.rejected, vec![43, 44, 45, 46, 47]);
        // Tags along a shallow arc leave the tilt about the arc's chord weakly fixed (0.1 mm
        // of tag noise over a 55 mm sagitta is ~0.1°); the cloud refinement tightens it.
        let error = fit.wheel_from_camera * camera_from_wheel;
        assert!(error.translation.vector.norm() < 1.0, "{error:?}");
        assert!(error.rotation.angle() < 5e-3, "{error:?}");
        assert!(fit.rms_mm < 0.2, "{fit:?}");
    }

    #[test]
    fn refuses_unknown_and_too_few_tags() {
        let reference = ring(10, 300.0);
        let one = |id| Tag {
            id,
            centre: Point::origin(),
            normal: None,
        };
        let err = register_tags(
            &reference,
            &TagSet::new(vec![one(2), one(99)]).unwrap(),
            &TagFitSettings::default(),
        );
        assert_eq!(err, Err(RegistrationError::UnknownTags { ids: vec![99] }));
        let two =
            TagSet::new(vec![*reference.get(1).unwrap(), *reference.get(2).unwrap()]).unwrap();
        assert_eq!(
            register_tags(&reference, &two, &TagFitSettings::default()),
            Err(RegistrationError::TooFewTags { found: 2 })
        );
    }

    #[test]
    fn scrambled_ids_have_no_consensus() {
        let reference = ring(36, 340.0);
        let seen: Vec<Tag> = [3u32, 9, 17, 25, 31]
            .iter()
            .zip([0u32, 1, 2, 3, 4])
            .map(|(&wrong, place)| Tag {
                id: wrong,
                centre: reference.get(place).unwrap().centre,
                normal: None,
            })
            .collect();
        let err = register_tags(
            &reference,
            &TagSet::new(seen).unwrap(),
            &TagFitSettings::default(),
        )
        .unwrap_err();
        assert!(
            matches!(err, RegistrationError::NoConsensus { .. }),
            "{err:?}"
        );
    }
}

/// How the cloud refines the tag pose.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceFitSettings {
    /// Points used (an even subsample of the cloud).
    pub sample_points: usize,
    /// Smallest Tukey cut-off (mm); the cut-off grows with the scatter of the residuals.
    pub min_tukey_mm: f64,
    /// Tukey cut-off in robust standard deviations.
    pub tukey_sigmas: f64,
    /// Fewest points that must agree with the reference surface for the refinement to count.
    pub min_inlier_fraction: f64,
    pub max_iterations: usize,
}

impl Default for SurfaceFitSettings {
    fn default() -> Self {
        SurfaceFitSettings {
            // 8 000 points fix the axle to ~0.005° at 0.3 mm noise; more only cost time.
            sample_points: 8_000,
            min_tukey_mm: 1.5,
            tukey_sigmas: 4.5,
            min_inlier_fraction: 0.05,
            max_iterations: 30,
        }
    }
}

/// Result of refining the pose on the undeformed part of the cloud.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceRefinement {
    /// Refined pose; equal to the input when the refinement was not trusted.
    pub wheel_from_camera: Isometry3<f64>,
    /// Whether the refinement was applied.
    pub applied: bool,
    /// Fraction of the sampled points that lie on the reference surface (weight > 0).
    pub inlier_fraction: f64,
    /// RMS distance of those points from the reference surface (mm).
    pub rms_mm: f64,
    pub iterations: usize,
}

/// Refines `wheel_from_camera` so that the undeformed part of the cloud lies on the reference
/// inner surface; see [`SurfaceRefiner::refine`]. Allocates its buffers: a frame loop keeps a
/// [`SurfaceRefiner`] instead.
pub fn refine_with_surface(
    points: &[Point],
    wheel_from_camera: &Isometry3<f64>,
    profile: &crate::apply::polar_profile::PolarProfile,
    settings: &SurfaceFitSettings,
) -> SurfaceRefinement {
    SurfaceRefiner::default().refine(points, wheel_from_camera, profile, settings)
}

/// Points per parallel work item of the refinement's residual pass.
const REFINE_CHUNK: usize = 1024;
/// The refinement stops once an update turns the axle by less than this (rad; 7e-5 mm at a
/// 700 mm radius) and moves it by less than [`CONVERGED_MM`].
const CONVERGED_RAD: f64 = 1e-7;
const CONVERGED_MM: f64 = 1e-5;
/// Two successive steps are extrapolated when they point this closely the same way (cosine)…
const EXTRAPOLATE_MIN_COS: f64 = 0.95;
/// … and the second is at most this share of the first (a ratio near 1 would jump far).
const EXTRAPOLATE_MAX_RATIO: f64 = 0.8;
/// Newton's step is taken when it is at most this many times the reweighted step.
const NEWTON_MAX_GROWTH: f64 = 2.0;

/// The surface refinement with its buffers, reused frame after frame (the per-frame hot path
/// runs it on every frame: 8 000 points × ~6 Newton iterations).
#[derive(Clone, Debug, Default)]
pub struct SurfaceRefiner {
    sample: Vec<Point>,
    /// Per sampled point after the current pose: the signed residual (mm; NaN off the
    /// profile) and its derivatives in the three parameters (rotation about x and y,
    /// translation along z): `p × n` (x, y) and `n.z` for the point p and the surface normal
    /// n there. Structure of arrays, so that both passes over them vectorise.
    residual: Vec<f64>,
    jacobian: [Vec<f64>; 3],
    abs: Vec<f64>,
    /// The profile's slope dr/dφ at its samples (central differences), for the normals.
    slope: Vec<f64>,
    slope_of: Option<(f64, f64, usize)>,
    /// Each chunk's share of the normal equations, in chunk order.
    chunk_sums: Vec<NormalSums>,
}

/// The Tukey-weighted normal equations of a set of residuals: the six distinct entries of
/// the symmetric normal matrices, reweighted (w) and Newton's (ψ′), the right-hand side, and
/// the inliers' count and sum of squares.
#[derive(Clone, Copy, Debug, Default)]
struct NormalSums {
    normal: [[f64; 6]; 2],
    b: [f64; 3],
    inliers: usize,
    sum_sq: f64,
}

impl NormalSums {
    /// The sums over one chunk of residuals `residual` with derivatives `jacobian`, at the
    /// cut-off `c` (mm).
    fn of_chunk(residual: &[f64], jacobian: [&[f64]; 3], c: f64) -> NormalSums {
        let mut sums = NormalSums::default();
        let [j0, j1, j2] = jacobian;
        for (k, &e) in residual.iter().enumerate() {
            let x = e / c;
            // NaN (off the profile) is skipped too.
            if x.is_nan() || x.abs() >= 1.0 {
                continue;
            }
            let w = (1.0 - x * x).powi(2);
            sums.inliers += 1;
            sums.sum_sq += e * e;
            let j = [j0[k], j1[k], j2[k]];
            let products = [
                j[0] * j[0],
                j[0] * j[1],
                j[0] * j[2],
                j[1] * j[1],
                j[1] * j[2],
                j[2] * j[2],
            ];
            let psi_prime = (1.0 - x * x) * (1.0 - 5.0 * x * x);
            for (k, jj) in products.iter().enumerate() {
                sums.normal[0][k] += jj * w;
                sums.normal[1][k] += jj * psi_prime;
            }
            for (b, jk) in sums.b.iter_mut().zip(j) {
                *b -= jk * (w * e);
            }
        }
        sums
    }

    fn plus(mut self, other: &NormalSums) -> NormalSums {
        for (mine, theirs) in self.normal.iter_mut().zip(&other.normal) {
            for (a, b) in mine.iter_mut().zip(theirs) {
                *a += b;
            }
        }
        for (a, b) in self.b.iter_mut().zip(&other.b) {
            *a += b;
        }
        self.inliers += other.inliers;
        self.sum_sq += other.sum_sq;
        self
    }
}

impl SurfaceRefiner {
    /// Refines `wheel_from_camera` so that the undeformed part of the cloud lies on the
    /// reference inner surface (the surface of revolution of `profile`) in the three
    /// out-of-plane degrees of freedom — axle tilt and lateral offset — which the estimate is
    /// sensitive to. The centre's position in the plane stays with the tags: a loaded patch
    /// pulls it towards the load, and the estimate barely depends on it. Robust (Tukey), so
    /// the loaded region carries little weight. (Refining only the camber, and leaving the
    /// axle's turn about the view's radial direction to the tags, was tried and was worse on
    /// the synthetic suite.)
    pub fn refine(
        &mut self,
        points: &[Point],
        wheel_from_camera: &Isometry3<f64>,
        profile: &crate::apply::polar_profile::PolarProfile,
        settings: &SurfaceFitSettings,
    ) -> SurfaceRefinement {
        use nalgebra::{SMatrix, SVector};
        let step = (points.len() / settings.sample_points.max(1)).max(1);
        self.sample.clear();
        self.sample.extend(points.iter().step_by(step).copied());
        let mut pose = *wheel_from_camera;
        let unchanged = SurfaceRefinement {
            wheel_from_camera: *wheel_from_camera,
            applied: false,
            inlier_fraction: 0.0,
            rms_mm: f64::NAN,
            iterations: 0,
        };
        let n = self.sample.len();
        if n < 10 || profile.radius.len() < 4 {
            return unchanged;
        }
        self.prepare_slope(profile);
        self.residual.resize(n, f64::NAN);
        for column in &mut self.jacobian {
            column.resize(n, 0.0);
        }
        let mut iterations = 0;
        let mut last = (0.0, 0.0);
        // Steps are compared in mm: rotations times the crown's distance from the axle.
        let lever = profile.centre_rho + profile.radius_at(0.0).unwrap_or(0.0);
        // The last step not extrapolated, in mm.
        let mut previous_step: Option<SVector<f64, 3>> = None;
        for it in 0..settings.max_iterations {
            iterations = it + 1;
            self.residuals(&pose, profile);
            self.abs.clear();
            self.abs.extend(
                self.residual
                    .iter()
                    .filter(|e| e.is_finite())
                    .map(|e| e.abs()),
            );
            if self.abs.is_empty() {
                return unchanged;
            }
            let mid = self.abs.len() / 2;
            let median = *self.abs.select_nth_unstable_by(mid, f64::total_cmp).1;
            let c = (settings.tukey_sigmas * MAD_TO_SIGMA * median).max(settings.min_tukey_mm);
            // The normal equations summed chunk by chunk in parallel, then the chunks in
            // order: the same sums whichever thread took which chunk.
            let [j0, j1, j2] = &self.jacobian;
            self.residual
                .par_chunks(REFINE_CHUNK)
                .zip(j0.par_chunks(REFINE_CHUNK))
                .zip(j1.par_chunks(REFINE_CHUNK))
                .zip(j2.par_chunks(REFINE_CHUNK))
                .map(|(((residual, j0), j1), j2)| NormalSums::of_chunk(residual, [j0, j1, j2], c))
                .collect_into_vec(&mut self.chunk_sums);
            let sums = self
                .chunk_sums
                .iter()
                .fold(NormalSums::default(), |total, chunk| total.plus(chunk));
            let NormalSums {
                normal: normal_sums,
                b,
                inliers,
                sum_sq,
            } = sums;
            let b = SVector::<f64, 3>::from(b);
            let symmetric = |s: &[f64; 6]| {
                SMatrix::<f64, 3, 3>::new(s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5])
            };
            let (a, a_newton) = (symmetric(&normal_sums[0]), symmetric(&normal_sums[1]));
            let fraction = inliers as f64 / n as f64;
            last = (fraction, (sum_sq / inliers.max(1) as f64).sqrt());
            if fraction < settings.min_inlier_fraction {
                return SurfaceRefinement {
                    inlier_fraction: fraction,
                    ..unchanged
                };
            }
            let Some(reweighted) = a.cholesky().map(|ch| ch.solve(&b)) else {
                return unchanged;
            };
            // Newton's step (the weights' own change included: ψ′ instead of ψ/e) converges
            // in about half the passes; where it is not a descent-like step (the Hessian of
            // Tukey's loss is indefinite when many points sit near the cut-off) or it
            // would jump much further, the reweighted step is taken instead.
            let in_mm =
                |d: &SVector<f64, 3>| SVector::<f64, 3>::new(d[0] * lever, d[1] * lever, d[2]);
            let delta = a_newton
                .cholesky()
                .map(|ch| ch.solve(&b))
                .filter(|n| in_mm(n).norm() <= NEWTON_MAX_GROWTH * in_mm(&reweighted).norm())
                .unwrap_or(reweighted);
            let converged =
                delta[0].hypot(delta[1]) < CONVERGED_RAD && delta[2].abs() < CONVERGED_MM;
            // The scale c follows the residuals' median, so even Newton's steps shrink only
            // linearly, each ~0.1–0.3 of the last along one direction: two such steps give
            // the ratio q, and the step is carried on to where the sequence would end
            // (Aitken), δ/(1 − q). It ends where the plain iteration does, within the
            // iteration's own fuzz (the median and the cut-off move in jumps: 2e-5 rad), in
            // fewer passes (agri plate:30, 300k points: 6 instead of 11).
            let delta_mm = in_mm(&delta);
            let step = match previous_step.take() {
                Some(before) if !converged => {
                    let q = delta_mm.dot(&before) / before.norm_squared().max(f64::MIN_POSITIVE);
                    let aligned = delta_mm.dot(&before)
                        >= EXTRAPOLATE_MIN_COS * delta_mm.norm() * before.norm();
                    if aligned && q > 0.0 && q <= EXTRAPOLATE_MAX_RATIO {
                        delta / (1.0 - q)
                    } else {
                        previous_step = Some(delta_mm);
                        delta
                    }
                }
                _ => {
                    previous_step = Some(delta_mm);
                    delta
                }
            };
            let rotation = UnitQuaternion::from_scaled_axis(Vector::new(step[0], step[1], 0.0));
            let update = Isometry3::from_parts(Translation3::new(0.0, 0.0, step[2]), rotation);
            pose = update * pose;
            if converged {
                break;
            }
        }
        SurfaceRefinement {
            wheel_from_camera: pose,
            applied: true,
            inlier_fraction: last.0,
            rms_mm: last.1,
            iterations,
        }
    }

    fn prepare_slope(&mut self, profile: &crate::apply::polar_profile::PolarProfile) {
        let key = (profile.phi_start, profile.phi_step, profile.radius.len());
        if self.slope_of == Some(key) {
            return;
        }
        let r = &profile.radius;
        let h2 = 2.0 * profile.phi_step;
        self.slope.clear();
        self.slope.push(f64::NAN);
        self.slope.extend(r.windows(3).map(|w| (w[2] - w[0]) / h2));
        self.slope.push(f64::NAN);
        self.slope_of = Some(key);
    }

    /// Signed distance of every sampled point (after `pose`) from the reference surface,
    /// along the profile's normal, and its derivatives in the parameters: no trigonometry
    /// (cos φ and sin φ are the point's own direction from the section pole), and vectorised,
    /// so a pass over the 8 000 points costs ~0.07 ms on two cores.
    fn residuals(
        &mut self,
        pose: &Isometry3<f64>,
        profile: &crate::apply::polar_profile::PolarProfile,
    ) {
        let m = pose.to_homogeneous();
        let (radius, slope) = (&profile.radius[..], &self.slope[..]);
        let (centre, phi_start, inv_step) = (
            profile.centre_rho,
            profile.phi_start,
            1.0 / profile.phi_step,
        );
        let lookup = ResidualLookup {
            m: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
            radius,
            slope,
            centre,
            phi_start,
            inv_step,
        };
        let [j0, j1, j2] = &mut self.jacobian;
        self.sample
            .par_chunks(REFINE_CHUNK)
            .zip(self.residual.par_chunks_mut(REFINE_CHUNK))
            .zip(j0.par_chunks_mut(REFINE_CHUNK))
            .zip(j1.par_chunks_mut(REFINE_CHUNK))
            .zip(j2.par_chunks_mut(REFINE_CHUNK))
            .for_each(|((((sample, residual), j0), j1), j2)| {
                residual_chunk(
                    &lookup,
                    sample,
                    ResidualChunk {
                        residual,
                        jacobian: [j0, j1, j2],
                    },
                )
            });
    }
}

/// The pose and the reference profile as [`SurfaceRefiner::residuals`] reads them.
struct ResidualLookup<'a> {
    /// The pose as a 3 × 4 matrix.
    m: [[f64; 4]; 3],
    radius: &'a [f64],
    slope: &'a [f64],
    centre: f64,
    phi_start: f64,
    inv_step: f64,
}

/// One chunk's outputs of the residual pass.
struct ResidualChunk<'a> {
    residual: &'a mut [f64],
    jacobian: [&'a mut [f64]; 3],
}

avx2_where_available! {
    /// One chunk of the residual pass, compiled for the best vector unit the machine has (as
    /// the surface grid's polar pass is).
    fn residual_chunk(lookup: &ResidualLookup, sample: &[Point], out: ResidualChunk)
        = residual_chunk_generic
}

/// Two branch-free loops (off the profile is a NaN residual, chosen at the end), the
/// profile's table read in the second with its index provably in bounds, and one division
/// per reciprocal, so that the compiler vectorises them (with AVX2 the square roots and
/// divisions run four to an instruction). As scalar code with six divisions a point this
/// pass was 27 ns a point; now about half that.
#[inline(always)]
fn residual_chunk_generic(lookup: &ResidualLookup, sample: &[Point], out: ResidualChunk) {
    let ResidualLookup {
        m,
        radius,
        slope,
        centre,
        phi_start,
        inv_step,
    } = *lookup;
    let n = sample.len().min(REFINE_CHUNK);
    let ResidualChunk {
        residual,
        jacobian: [j0, j1, j2],
    } = out;
    let (residual, j0, j1, j2) = (&mut residual[..n], &mut j0[..n], &mut j1[..n], &mut j2[..n]);
    let (mut px, mut py, mut pz) = (
        [0.0; REFINE_CHUNK],
        [0.0; REFINE_CHUNK],
        [0.0; REFINE_CHUNK],
    );
    let (mut rho, mut d, mut x) = (
        [0.0; REFINE_CHUNK],
        [0.0; REFINE_CHUNK],
        [0.0; REFINE_CHUNK],
    );
    for (i, q) in sample[..n].iter().enumerate() {
        let (qx, qy, qz) = (q.x, q.y, q.z);
        px[i] = m[0][0] * qx + m[0][1] * qy + m[0][2] * qz + m[0][3];
        py[i] = m[1][0] * qx + m[1][1] * qy + m[1][2] * qz + m[1][3];
        pz[i] = m[2][0] * qx + m[2][1] * qy + m[2][2] * qz + m[2][3];
    }
    for i in 0..n {
        // sqrt, not hypot: libm's overflow-safe hypot costs ~20 ns, and mm coordinates are
        // nowhere near overflow.
        rho[i] = (px[i] * px[i] + py[i] * py[i]).sqrt();
        let dr = rho[i] - centre;
        d[i] = (dr * dr + pz[i] * pz[i]).sqrt();
        x[i] = (fast_atan2(pz[i], dr) - phi_start) * inv_step;
    }
    // r'(φ) is a central difference of the samples, so it needs one on either side: the
    // profile is read from sample 1 to `last`.
    let last = radius.len().min(slope.len()).saturating_sub(2);
    if last < 2 {
        residual.fill(f64::NAN);
        return;
    }
    let (radius, slope) = (&radius[..=last], &slope[..=last]);
    let last_f = last as f64;
    for i in 0..n {
        let (rho, d, x) = (rho[i], d[i], x[i]);
        let (px, py, pz) = (px[i], py[i], pz[i]);
        let on_profile = x >= 1.0 && x < last_f && d != 0.0 && rho != 0.0;
        let k = (x.clamp(1.0, last_f) as usize).min(last - 1);
        let t = x - k as f64;
        let r = radius[k] + t * (radius[k + 1] - radius[k]);
        let r_prime = slope[k] + t * (slope[k + 1] - slope[k]);
        let dr = rho - centre;
        let (inv_d, inv_rho) = (d.recip(), rho.recip());
        let (c, s) = (dr * inv_d, pz * inv_d);
        // Profile tangent in (ρ, z) and its outward normal.
        let (tr, tz) = (r_prime * c - r * s, r_prime * s + r * c);
        let inv_len = (tr * tr + tz * tz).sqrt().recip();
        let (nr, nz) = (tz * inv_len, -tr * inv_len);
        residual[i] = if on_profile {
            (d - r) * (c * nr + s * nz)
        } else {
            f64::NAN
        };
        // The derivatives: p × n for the two rotations, n.z for the translation.
        let (nx, ny) = (px * inv_rho * nr, py * inv_rho * nr);
        j0[i] = py * nz - pz * ny;
        j1[i] = pz * nx - px * nz;
        j2[i] = nz;
    }
}
