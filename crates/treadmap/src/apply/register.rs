//! Registration of a measurement into the wheel frame: the tags seen by the cameras are
//! matched by id to the reference tags, and a rigid transform is found robustly — tags inside
//! the loaded region have moved with the carcass, so the fit looks for the largest set of tags
//! that agree (every triple is tried) and then refines with a Tukey-weighted least squares.

use crate::geometry::{Point, TagSet, Vector};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

/// How the tag fit decides which tags moved.
#[derive(Clone, Debug, PartialEq)]
pub struct TagFitSettings {
    /// A tag within this distance of where the pose puts it agrees with the pose (mm).
    pub inlier_mm: f64,
    /// Tukey biweight cut-off for the refinement (mm); tags beyond it carry no weight.
    pub tukey_mm: f64,
    /// RMS of the agreeing tags above which the tags themselves are suspect (mm).
    pub max_rms_mm: f64,
}

impl Default for TagFitSettings {
    fn default() -> Self {
        TagFitSettings {
            inlier_mm: 3.0,
            tukey_mm: 4.0,
            max_rms_mm: 1.5,
        }
    }
}

/// Result of the tag fit.
#[derive(Clone, Debug, PartialEq)]
pub struct TagRegistration {
    /// Takes camera-frame points into the wheel frame.
    pub wheel_from_camera: Isometry3<f64>,
    /// Tags that agree with the pose (ids).
    pub used: Vec<u32>,
    /// Tags that moved (or were misdetected) and carry no weight (ids).
    pub rejected: Vec<u32>,
    /// RMS distance of the used tags from their reference positions after the fit (mm).
    pub rms_mm: f64,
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
        "no 3 tags agree on a pose within {inlier_mm} mm: the tags are misplaced or wrongly identified (or give the rig pose)"
    )]
    NoConsensus { inlier_mm: f64 },
    #[error(
        "the tags that agree still scatter by {rms_mm:.2} mm RMS (limit {limit_mm} mm): check the tag detections"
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

    // Consensus: every triple (in id order, so the result is deterministic).
    let residuals = |pose: &Isometry3<f64>| -> Vec<f64> {
        from.iter()
            .zip(&to)
            .map(|(a, b)| (pose * a - b).norm())
            .collect()
    };
    let mut best: Option<(usize, f64, Isometry3<f64>)> = None;
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let (a, b, c) = (from[i], from[j], from[k]);
                // Nearly collinear triples do not fix a rotation.
                if (b - a).cross(&(c - a)).norm() < 1e-3 * (b - a).norm() * (c - a).norm() {
                    continue;
                }
                let Some(pose) = kabsch(&[a, b, c], &[to[i], to[j], to[k]], &[1.0; 3]) else {
                    continue;
                };
                let r = residuals(&pose);
                let inliers: Vec<f64> = r
                    .iter()
                    .copied()
                    .filter(|&e| e <= settings.inlier_mm)
                    .collect();
                let rms = (inliers.iter().map(|e| e * e).sum::<f64>()
                    / inliers.len().max(1) as f64)
                    .sqrt();
                if best.as_ref().is_none_or(|(count, best_rms, _)| {
                    inliers.len() > *count || (inliers.len() == *count && rms < *best_rms)
                }) {
                    best = Some((inliers.len(), rms, pose));
                }
            }
        }
    }
    let (count, _, mut pose) = best.ok_or(RegistrationError::NoConsensus {
        inlier_mm: settings.inlier_mm,
    })?;
    if count < 3 {
        return Err(RegistrationError::NoConsensus {
            inlier_mm: settings.inlier_mm,
        });
    }

    // Refinement: Tukey-weighted least squares from the consensus pose.
    const REFINE_ITERATIONS: usize = 20;
    for _ in 0..REFINE_ITERATIONS {
        let weights: Vec<f64> = residuals(&pose)
            .iter()
            .map(|&e| {
                let x = e / settings.tukey_mm;
                if x < 1.0 { (1.0 - x * x).powi(2) } else { 0.0 }
            })
            .collect();
        match kabsch(&from, &to, &weights) {
            Some(next) if weights.iter().filter(|&&w| w > 0.0).count() >= 3 => pose = next,
            _ => break,
        }
    }
    let r = residuals(&pose);
    let (mut used, mut rejected) = (Vec::new(), Vec::new());
    let mut sum_sq = 0.0;
    for (k, &e) in r.iter().enumerate() {
        if e <= settings.inlier_mm {
            used.push(ids[k]);
            sum_sq += e * e;
        } else {
            rejected.push(ids[k]);
        }
    }
    if used.len() < 3 {
        return Err(RegistrationError::NoConsensus {
            inlier_mm: settings.inlier_mm,
        });
    }
    let rms_mm = (sum_sq / used.len() as f64).sqrt();
    if rms_mm > settings.max_rms_mm {
        return Err(RegistrationError::PoorFit {
            rms_mm,
            limit_mm: settings.max_rms_mm,
        });
    }
    Ok(TagRegistration {
        wheel_from_camera: pose,
        used,
        rejected,
        rms_mm,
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
        assert!(fit.rms_mm < 0.2);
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
            sample_points: 20_000,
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
/// inner surface (the surface of revolution of `profile`): five degrees of freedom — axle
/// tilt and wheel-centre position; the turn about the axle stays with the tags, since a
/// surface of revolution cannot see it. Robust (Tukey), so the loaded region carries no
/// weight.
pub fn refine_with_surface(
    points: &[Point],
    wheel_from_camera: &Isometry3<f64>,
    profile: &crate::apply::polar_profile::PolarProfile,
    settings: &SurfaceFitSettings,
) -> SurfaceRefinement {
    use nalgebra::{SMatrix, SVector};
    let step = (points.len() / settings.sample_points.max(1)).max(1);
    let sample: Vec<Point> = points.iter().step_by(step).copied().collect();
    let mut pose = *wheel_from_camera;
    let unchanged = SurfaceRefinement {
        wheel_from_camera: *wheel_from_camera,
        applied: false,
        inlier_fraction: 0.0,
        rms_mm: f64::NAN,
        iterations: 0,
    };
    if sample.len() < 10 {
        return unchanged;
    }
    // Residual (signed distance along the profile normal) and its normal, per point.
    let residual = |p: &Point| -> Option<(f64, Vector)> {
        let rho = p.x.hypot(p.y);
        let dr = rho - profile.centre_rho;
        let phi = p.z.atan2(dr);
        let d = dr.hypot(p.z);
        let r = profile.radius_at(phi)?;
        let h = profile.phi_step;
        let r_prime = (profile.radius_at(phi + h)? - profile.radius_at(phi - h)?) / (2.0 * h);
        let (c, s) = (phi.cos(), phi.sin());
        // Profile tangent in (ρ, z) and its outward normal.
        let (tr, tz) = (r_prime * c - r * s, r_prime * s + r * c);
        let len = tr.hypot(tz);
        let (nr, nz) = (tz / len, -tr / len);
        let ray_dot_normal = c * nr + s * nz;
        let e = (d - r) * ray_dot_normal;
        let radial = if rho > 0.0 {
            Vector::new(p.x / rho, p.y / rho, 0.0)
        } else {
            Vector::x()
        };
        Some((e, radial * nr + Vector::z() * nz))
    };
    let mut iterations = 0;
    let mut last = (0.0, 0.0);
    for it in 0..settings.max_iterations {
        iterations = it + 1;
        let res: Vec<(Point, f64, Vector)> = sample
            .iter()
            .filter_map(|q| {
                let p = pose * q;
                residual(&p).map(|(e, n)| (p, e, n))
            })
            .collect();
        if res.is_empty() {
            return unchanged;
        }
        let mut abs: Vec<f64> = res.iter().map(|r| r.1.abs()).collect();
        let mid = abs.len() / 2;
        abs.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        let sigma = 1.4826 * abs[mid];
        let c = (settings.tukey_sigmas * sigma).max(settings.min_tukey_mm);
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        let mut b = SVector::<f64, 5>::zeros();
        let (mut inliers, mut sum_sq) = (0usize, 0.0);
        for (p, e, n) in &res {
            let x = e / c;
            if x.abs() >= 1.0 {
                continue;
            }
            let w = (1.0 - x * x).powi(2);
            inliers += 1;
            sum_sq += e * e;
            let pn = p.coords.cross(n);
            // Parameters: rotation about x and y, translation x, y, z (the turn about the axle
            // is invisible to a surface of revolution).
            let j = SVector::<f64, 5>::new(pn.x, pn.y, n.x, n.y, n.z);
            a += j * j.transpose() * w;
            b -= j * (w * e);
        }
        let fraction = inliers as f64 / sample.len() as f64;
        last = (fraction, (sum_sq / inliers.max(1) as f64).sqrt());
        if fraction < settings.min_inlier_fraction {
            return SurfaceRefinement {
                inlier_fraction: fraction,
                ..unchanged
            };
        }
        let Some(delta) = a.cholesky().map(|ch| ch.solve(&b)) else {
            return unchanged;
        };
        let rotation = UnitQuaternion::from_scaled_axis(Vector::new(delta[0], delta[1], 0.0));
        let update =
            Isometry3::from_parts(Translation3::new(delta[2], delta[3], delta[4]), rotation);
        pose = update * pose;
        const CONVERGED_RAD: f64 = 1e-8;
        const CONVERGED_MM: f64 = 1e-6;
        if delta[0].hypot(delta[1]) < CONVERGED_RAD
            && Vector::new(delta[2], delta[3], delta[4]).norm() < CONVERGED_MM
        {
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
