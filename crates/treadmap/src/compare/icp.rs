//! Fine alignment: point-to-plane ICP of an estimate (points) onto a measured mesh, and the
//! evaluation of an alignment, kept apart as in Open3D's `registration_icp` /
//! `evaluate_registration`.
//!
//! Correspondences are exact closest points on the mesh triangles (not nearest mesh vertices),
//! with the face normal (pseudo-normal at edges and vertices) as the plane. Each iteration
//! drops correspondences beyond the cut-off and those on the mesh boundary (holes where the
//! obstacle hid the tyre would pull the estimate into them), keeps the `overlap` fraction with
//! the smallest distances (trimmed ICP, Chetverikov et al. 2002), weights the rest with a
//! robust kernel whose scale follows the residuals (MAD), and solves the linearised 6×6 system
//! about the centroid of the points.

use crate::geometry::{Point, Vector};
use crate::parallel::fold_in_order;
use crate::spatial::MeshSurface;
use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector6};
use rayon::prelude::*;
use serde::Serialize;

/// Consistency constant of the MAD for normally distributed residuals.
const MAD_TO_SIGMA: f64 = 1.4826;
/// The robust scale never drops below this (mm), so exact data keeps unit weights instead of
/// dividing by zero.
const MIN_KERNEL_SCALE_MM: f64 = 1e-4;
/// The kernel scale starts at this fraction of the correspondence cut-off…
const INITIAL_SCALE_OF_CUTOFF: f64 = 1.0 / 3.0;
/// … and shrinks by this factor per iteration, down to the residuals' MAD scale.
const SCALE_DECAY: f64 = 0.7;
/// Relative change of the trimmed RMS below which an iteration changed nothing (Open3D's
/// `relative_rmse` default)…
const RELATIVE_RMS_TOLERANCE: f64 = 1e-6;
/// … provided the update is also below these (rad, mm): far below any accuracy that matters.
const SETTLED_ROTATION_RAD: f64 = 1e-5;
const SETTLED_TRANSLATION_MM: f64 = 1e-3;
/// The coarse stage aligns every this-many-th point…
const COARSE_SUBSET_DIVISOR: usize = 8;
/// … when that is at least this many points (else there is one stage).
const MIN_COARSE_POINTS: usize = 5_000;
/// Fewer correspondences than this cannot constrain six degrees of freedom robustly.
const MIN_CORRESPONDENCES: usize = 12;
/// A final fitness below this fraction of the initial one means the alignment slid off.
const DIVERGED_FITNESS_RATIO: f64 = 0.5;
/// Smallest / largest eigenvalue of the final system below this: some motion is not pinned
/// down by the geometry (a plane, a cylinder, a surface of revolution).
const WEAK_CONSTRAINT_RATIO: f64 = 1e-8;

/// How residuals are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RobustKernel {
    /// Plain least squares.
    L2,
    /// Huber, k = 1.345 σ.
    Huber,
    /// Tukey's biweight, k = 4.685 σ: residuals beyond k get no weight.
    Tukey,
}

impl RobustKernel {
    /// The 95 %-efficiency tuning constants in units of the residual scale.
    fn tuning(self) -> f64 {
        match self {
            RobustKernel::L2 => f64::INFINITY,
            RobustKernel::Huber => 1.345,
            RobustKernel::Tukey => 4.685,
        }
    }

    fn weight(self, residual: f64, k: f64) -> f64 {
        let r = residual.abs();
        match self {
            RobustKernel::L2 => 1.0,
            RobustKernel::Huber => {
                if r <= k {
                    1.0
                } else {
                    k / r
                }
            }
            RobustKernel::Tukey => {
                if r >= k {
                    0.0
                } else {
                    let t = 1.0 - (r / k) * (r / k);
                    t * t
                }
            }
        }
    }
}

/// ICP settings. The defaults suit an estimate that the tags already placed within a few mm
/// and degrees of the measured outside.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IcpParams {
    /// Correspondences farther than this (mm) are ignored.
    pub max_correspondence_mm: f64,
    /// Fraction of the valid correspondences kept, the closest ones (1 = no trimming).
    pub overlap: f64,
    pub kernel: RobustKernel,
    pub max_iterations: usize,
    /// Converged when an update rotates less than this (rad)…
    pub rotation_tolerance_rad: f64,
    /// … and moves the points' centroid less than this (mm).
    pub translation_tolerance_mm: f64,
    /// Estimates with more points are aligned on this many, evenly spread through the file
    /// order (the result is evaluated on all of them).
    pub max_points: usize,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            max_correspondence_mm: 10.0,
            overlap: 0.95,
            kernel: RobustKernel::Tukey,
            max_iterations: 50,
            rotation_tolerance_rad: 1e-7,
            translation_tolerance_mm: 1e-5,
            max_points: 200_000,
        }
    }
}

/// How well a transform aligns points to the surface (Open3D's `RegistrationResult` fields).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RegistrationEvaluation {
    /// Fraction of the points with a correspondence: within the cut-off and not on the mesh
    /// boundary. Higher is better.
    pub fitness: f64,
    /// RMS distance (mm) of those correspondences. Lower is better.
    pub inlier_rms_mm: f64,
    pub n_correspondences: usize,
    pub n_points: usize,
}

/// What ICP found.
#[derive(Clone, Debug, PartialEq)]
pub struct IcpResult {
    /// Maps points of the estimate's frame into the measured mesh's frame.
    pub measured_from_estimate: Isometry3<f64>,
    /// The alignment as given and as found, on the points ICP used.
    pub initial: RegistrationEvaluation,
    pub evaluation: RegistrationEvaluation,
    /// RMS distance (mm) of the trimmed, kept correspondences in the last iteration. Lower
    /// is better.
    pub trimmed_rms_mm: f64,
    pub iterations: usize,
    /// The last update was below both tolerances (else `max_iterations` ran out).
    pub converged: bool,
    /// Some motion was barely constrained by the geometry (see [`WEAK_CONSTRAINT_RATIO`]).
    pub weakly_constrained: bool,
    /// Points ICP used (≤ `max_points`).
    pub points_used: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IcpError {
    #[error("the estimate has no points")]
    NoPoints,
    #[error("invalid ICP setting: {0}")]
    BadParameter(String),
    #[error(
        "only {found} estimate points lie within {cutoff_mm} mm of the measured surface (away from its rim); \
the two are not roughly aligned — align them by the tags first, raise --icp-max-corr, or use --align none"
    )]
    NoOverlap { found: usize, cutoff_mm: f64 },
    #[error(
        "ICP diverged: the overlap fell from {initial_fitness:.3} to {final_fitness:.3} of the points; \
the rough alignment is too far off — align by the tags first, or use --align none"
    )]
    Diverged {
        initial_fitness: f64,
        final_fitness: f64,
    },
    #[error(
        "ICP failed: the correspondences do not determine a motion (all on a line or a point?)"
    )]
    Singular,
}

impl IcpParams {
    fn check(&self) -> Result<(), IcpError> {
        let bad = |m: String| Err(IcpError::BadParameter(m));
        if !(self.max_correspondence_mm > 0.0 && self.max_correspondence_mm.is_finite()) {
            return bad(format!(
                "the correspondence cut-off must be a positive number of mm, not {}",
                self.max_correspondence_mm
            ));
        }
        if !(self.overlap > 0.0 && self.overlap <= 1.0) {
            return bad(format!(
                "the overlap must be in (0, 1], not {}",
                self.overlap
            ));
        }
        if self.max_iterations == 0 {
            return bad("at least one iteration is needed".into());
        }
        if self.max_points < MIN_CORRESPONDENCES {
            return bad(format!("at least {MIN_CORRESPONDENCES} points are needed"));
        }
        Ok(())
    }
}

/// Scores `measured_from_estimate` on `points` (estimate frame): fitness and inlier RMS with
/// correspondences within `max_correspondence_mm`, away from the mesh boundary.
pub fn evaluate_registration(
    surface: &MeshSurface,
    points: &[Point],
    measured_from_estimate: &Isometry3<f64>,
    max_correspondence_mm: f64,
) -> RegistrationEvaluation {
    let moved: Vec<Point> = points
        .par_iter()
        .map(|p| measured_from_estimate * p)
        .collect();
    let projections = surface.project_all(&moved, max_correspondence_mm);
    let (n, sum_sq) = fold_in_order(
        &projections,
        || (0usize, 0.0),
        |(n, s), p| match p.filter(|p| !p.on_boundary) {
            Some(p) => (n + 1, s + p.signed_distance * p.signed_distance),
            None => (n, s),
        },
        |a, b| (a.0 + b.0, a.1 + b.1),
    );
    evaluation(n, sum_sq, points.len())
}

fn evaluation(n: usize, sum_sq: f64, n_points: usize) -> RegistrationEvaluation {
    RegistrationEvaluation {
        fitness: if n_points == 0 {
            0.0
        } else {
            n as f64 / n_points as f64
        },
        inlier_rms_mm: if n == 0 {
            0.0
        } else {
            (sum_sq / n as f64).sqrt()
        },
        n_correspondences: n,
        n_points,
    }
}

/// One correspondence: the source point (current frame), its closest surface point and the
/// outward normal there.
#[derive(Clone, Copy)]
struct Pair {
    source: Point,
    target: Point,
    normal: Vector,
    distance: f64,
}

/// Point-to-plane ICP of `points` (estimate frame) onto `surface`, starting from
/// `initial_measured_from_estimate`.
pub fn register_point_to_plane(
    surface: &MeshSurface,
    points: &[Point],
    initial_measured_from_estimate: &Isometry3<f64>,
    params: &IcpParams,
) -> Result<IcpResult, IcpError> {
    params.check()?;
    if points.is_empty() {
        return Err(IcpError::NoPoints);
    }
    let source = spread_subset(points, params.max_points);
    let mut transform = *initial_measured_from_estimate;
    let mut initial = None;
    let mut iterations = 0;
    let mut converged = false;
    let mut trimmed_rms_mm = 0.0;
    let mut weakly_constrained = false;

    // Coarse to fine: most iterations are spent getting close, which a spread subset does as
    // well as all points at a fraction of the queries; all points then refine from there.
    let coarse = source.len() / COARSE_SUBSET_DIVISOR;
    let stages: Vec<Vec<Point>> = if coarse >= MIN_COARSE_POINTS {
        vec![spread_subset(&source, coarse), source.clone()]
    } else {
        vec![source.clone()]
    };
    for (stage, stage_points) in stages.iter().enumerate() {
        let last_stage = stage + 1 == stages.len();
        let mut current: Vec<Point> = stage_points.par_iter().map(|p| transform * p).collect();
        let mut previous_rms = None;
        // Per point, an upper bound on its distance to the surface: the last distance plus how
        // far the point moved since. Late iterations move points by microns, so each query then
        // only visits the few nodes around its last answer.
        let mut hints = vec![f64::INFINITY; stage_points.len()];

        while iterations < params.max_iterations {
            let projections = surface.project_all_with_hints(
                &current,
                Some(&hints),
                params.max_correspondence_mm,
            );
            hints
                .par_iter_mut()
                .zip(&projections)
                .for_each(|(h, p)| *h = p.map_or(f64::INFINITY, |p| p.signed_distance.abs()));
            let mut pairs: Vec<Pair> = projections
                .into_par_iter()
                .zip(current.par_iter())
                .filter_map(|(proj, &p)| {
                    let proj = proj.filter(|q| !q.on_boundary)?;
                    Some(Pair {
                        source: p,
                        target: proj.point,
                        normal: proj.normal,
                        distance: proj.signed_distance.abs(),
                    })
                })
                .collect();
            if initial.is_none() {
                let sum_sq = pairs.iter().map(|p| p.distance * p.distance).sum();
                initial = Some(evaluation(pairs.len(), sum_sq, stage_points.len()));
            }
            if pairs.len() < MIN_CORRESPONDENCES {
                return Err(IcpError::NoOverlap {
                    found: pairs.len(),
                    cutoff_mm: params.max_correspondence_mm,
                });
            }
            trim(&mut pairs, params.overlap);
            trimmed_rms_mm = (pairs.iter().map(|p| p.distance * p.distance).sum::<f64>()
                / pairs.len() as f64)
                .sqrt();

            // Graduated scale: the kernel starts about as wide as the cut-off and narrows each
            // iteration towards the residuals' own spread. A narrow kernel from the start drops
            // exactly the residuals that pin down sliding (lug walls) while the alignment is
            // still off, and ICP then crawls or stalls.
            let annealed = params.max_correspondence_mm
                * INITIAL_SCALE_OF_CUTOFF
                * SCALE_DECAY.powi(iterations as i32);
            let scale = robust_scale(&pairs).max(annealed);
            let k = params.kernel.tuning() * scale;
            let centroid = pairs
                .iter()
                .fold(Vector::zeros(), |acc, p| acc + p.source.coords)
                / pairs.len() as f64;
            let (a, b) = normal_equations(&pairs, &centroid, params.kernel, k);
            weakly_constrained = is_weakly_constrained(&a);
            let Some(cholesky) = damped(&a).cholesky() else {
                return Err(IcpError::Singular);
            };
            let x = cholesky.solve(&b);
            if !x.iter().all(|v| v.is_finite()) {
                return Err(IcpError::Singular);
            }
            let omega = Vector::new(x[0], x[1], x[2]);
            let shift = Vector::new(x[3], x[4], x[5]);
            // p ↦ R (p − c) + c + t
            let rotation = UnitQuaternion::from_scaled_axis(omega);
            let update =
                Translation3::from(centroid + shift) * rotation * Translation3::from(-centroid);
            transform = update * transform;
            current
                .par_iter_mut()
                .zip(hints.par_iter_mut())
                .zip(stage_points.par_iter())
                .for_each(|((c, h), p)| {
                    let moved = transform * p;
                    *h += (moved - *c).norm();
                    *c = moved;
                });
            iterations += 1;
            let small = omega.norm() < params.rotation_tolerance_rad
                && shift.norm() < params.translation_tolerance_mm;
            // Noisy data can settle into a two-step cycle (a few correspondences swap in and out
            // of the trimmed set): Open3D's criterion, no relative change of the RMS, ends it
            // once the updates are also tiny.
            let settled = previous_rms.is_some_and(|(rms, n): (f64, usize)| {
                (trimmed_rms_mm - rms).abs() <= RELATIVE_RMS_TOLERANCE * rms && n == pairs.len()
            }) && omega.norm() < SETTLED_ROTATION_RAD
                && shift.norm() < SETTLED_TRANSLATION_MM;
            previous_rms = Some((trimmed_rms_mm, pairs.len()));
            if !last_stage {
                if omega.norm() < SETTLED_ROTATION_RAD && shift.norm() < SETTLED_TRANSLATION_MM {
                    break;
                }
            } else if small || settled {
                converged = true;
                break;
            }
        }
    }

    let initial = initial.unwrap_or_else(|| evaluation(0, 0.0, source.len()));
    let final_evaluation =
        evaluate_registration(surface, &source, &transform, params.max_correspondence_mm);
    if !transform.to_homogeneous().iter().all(|v| v.is_finite())
        || final_evaluation.fitness < DIVERGED_FITNESS_RATIO * initial.fitness
    {
        return Err(IcpError::Diverged {
            initial_fitness: initial.fitness,
            final_fitness: final_evaluation.fitness,
        });
    }
    Ok(IcpResult {
        measured_from_estimate: transform,
        initial,
        evaluation: final_evaluation,
        trimmed_rms_mm,
        iterations,
        converged,
        weakly_constrained,
        points_used: source.len(),
    })
}

/// At most `max` points, evenly spaced through `points` (all of them when there are fewer).
fn spread_subset(points: &[Point], max: usize) -> Vec<Point> {
    if points.len() <= max {
        return points.to_vec();
    }
    let step = points.len() as f64 / max as f64;
    (0..max)
        .map(|i| points[(i as f64 * step) as usize])
        .collect()
}

/// Keeps the `overlap` fraction of `pairs` with the smallest distances.
fn trim(pairs: &mut Vec<Pair>, overlap: f64) {
    let keep =
        ((pairs.len() as f64 * overlap).ceil() as usize).clamp(MIN_CORRESPONDENCES, pairs.len());
    if keep < pairs.len() {
        pairs.select_nth_unstable_by(keep - 1, |a, b| a.distance.total_cmp(&b.distance));
        pairs.truncate(keep);
    }
}

/// σ of the point-to-plane residuals from their median absolute deviation (about zero: the
/// residuals of a good alignment centre on zero, and a bias is what ICP removes).
fn robust_scale(pairs: &[Pair]) -> f64 {
    let mut abs: Vec<f64> = pairs
        .iter()
        .map(|p| p.normal.dot(&(p.source - p.target)).abs())
        .collect();
    let mid = abs.len() / 2;
    let (_, median, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
    (MAD_TO_SIGMA * *median).max(MIN_KERNEL_SCALE_MM)
}

/// The weighted Gauss–Newton system A x = b for x = (ω, t) about `centroid`.
fn normal_equations(
    pairs: &[Pair],
    centroid: &Vector,
    kernel: RobustKernel,
    k: f64,
) -> (Matrix6<f64>, Vector6<f64>) {
    fold_in_order(
        pairs,
        || (Matrix6::zeros(), Vector6::zeros()),
        |(mut a, mut b), p| {
            let n = p.normal;
            let r = n.dot(&(p.source - p.target));
            let w = kernel.weight(r, k);
            if w > 0.0 {
                let arm = p.source.coords - centroid;
                let c = arm.cross(&n);
                let j = Vector6::new(c.x, c.y, c.z, n.x, n.y, n.z);
                a += j * j.transpose() * w;
                b -= j * (w * r);
            }
            (a, b)
        },
        |x, y| (x.0 + y.0, x.1 + y.1),
    )
}

/// `a` with a tiny ridge on the diagonal of each block (relative to the block's mean
/// diagonal), so that a motion the geometry does not constrain (sliding along a plane) stays
/// zero instead of making the system singular; constrained motions are unaffected.
fn damped(a: &Matrix6<f64>) -> Matrix6<f64> {
    const RIDGE: f64 = 1e-12;
    let mut out = *a;
    for block in [0, 3] {
        let mean = (0..3).map(|i| a[(block + i, block + i)]).sum::<f64>() / 3.0;
        for i in 0..3 {
            out[(block + i, block + i)] += RIDGE * mean;
        }
    }
    out
}

/// Whether the rotation or translation block has a direction the data barely constrain.
/// The blocks are judged apart because their units differ (mm² vs 1).
fn is_weakly_constrained(a: &Matrix6<f64>) -> bool {
    let block_ratio = |m: nalgebra::Matrix3<f64>| {
        let e = m.symmetric_eigenvalues();
        let (lo, hi) = (e.min(), e.max());
        if hi <= 0.0 { 0.0 } else { lo / hi }
    };
    let rotation = a.fixed_view::<3, 3>(0, 0).into_owned();
    let translation = a.fixed_view::<3, 3>(3, 3).into_owned();
    block_ratio(rotation) < WEAK_CONSTRAINT_RATIO
        || block_ratio(translation) < WEAK_CONSTRAINT_RATIO
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare::test_surfaces::{lugged_patch, sample_surface};
    use crate::spatial::Orientation;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random rigid motion about `centre`: angle ≤ `max_deg` about a random axis, then a
    /// shift ≤ `max_mm` in a random direction.
    fn random_misalignment(
        rng: &mut ChaCha8Rng,
        centre: &Point,
        max_deg: f64,
        max_mm: f64,
    ) -> Isometry3<f64> {
        let axis = Vector::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let angle = rng.random_range(0.5..1.0) * max_deg.to_radians();
        let dir = Vector::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let shift = dir * rng.random_range(0.5..1.0) * max_mm;
        Translation3::from(centre.coords + shift)
            * UnitQuaternion::from_scaled_axis(axis * angle)
            * Translation3::from(-centre.coords)
    }

    /// One trial: `estimate` (points of `clean` plus any noise) moved by a random ≤ 2° / ≤ 10 mm
    /// misalignment about its centroid, aligned back; the rotation error (°) and the worst
    /// error (mm) over the clean points.
    fn recover(
        surface: &MeshSurface,
        estimate: &[Point],
        clean: &[Point],
        rng: &mut ChaCha8Rng,
    ) -> (IcpResult, f64, f64) {
        let centre = Point::from(
            estimate.iter().fold(Vector::zeros(), |a, p| a + p.coords) / estimate.len() as f64,
        );
        let truth_estimate_from_measured = random_misalignment(rng, &centre, 2.0, 10.0);
        let moved: Vec<Point> = estimate
            .iter()
            .map(|p| truth_estimate_from_measured * p)
            .collect();
        let result = register_point_to_plane(
            surface,
            &moved,
            &Isometry3::identity(),
            &IcpParams::default(),
        )
        .unwrap();
        let error = result.measured_from_estimate * truth_estimate_from_measured;
        let worst_mm = clean
            .iter()
            .map(|p| (error * p - p).norm())
            .fold(0.0, f64::max);
        eprintln!(
            "{} iterations, rotation error {:.2e}°, worst point {worst_mm:.2e} mm, fitness {:.3} → {:.3}, \
inlier RMS {:.3} mm",
            result.iterations,
            error.rotation.angle().to_degrees(),
            result.initial.fitness,
            result.evaluation.fitness,
            result.evaluation.inlier_rms_mm
        );
        let angle_deg = error.rotation.angle().to_degrees();
        (result, angle_deg, worst_mm)
    }

    /// The acceptance case: a lugged tyre patch, 30 % of the measured surface cut out
    /// (where the obstacle hid it), a random ≤ 2° / ≤ 10 mm misalignment: recovered to
    /// ≤ 0.05 mm and ≤ 0.01°.
    #[test]
    fn recovers_a_random_misalignment_with_a_third_of_the_target_missing() {
        let full = lugged_patch(1.5);
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let estimate = sample_surface(&full, 20_000, &mut rng);
        let measured = crate::compare::test_surfaces::cut_hole(&full, 0.3);
        let surface = MeshSurface::new(&measured, Orientation::AsWound).unwrap();
        for trial in 0..3 {
            let (result, angle_deg, worst_mm) = recover(&surface, &estimate, &estimate, &mut rng);
            assert!(result.converged, "trial {trial}: {result:?}");
            assert!(
                angle_deg <= 0.01,
                "trial {trial}: rotation error {angle_deg}°"
            );
            assert!(
                worst_mm <= 0.05,
                "trial {trial}: worst point error {worst_mm} mm"
            );
            assert!(result.evaluation.inlier_rms_mm < 1e-3);
            assert!(result.evaluation.fitness > result.initial.fitness * 0.99);
            assert!(result.evaluation.fitness > 0.6, "{result:?}");
        }
    }

    /// The same with a measurement-like estimate: Gaussian noise (σ = 0.3 mm, isotropic) and
    /// 2 % outliers up to 8 mm off. Noisy points at the lug creases project asymmetrically,
    /// which leaves a small bias (~0.006°, ~0.02 mm here), still inside the target.
    #[test]
    fn recovers_a_misalignment_of_a_noisy_estimate_with_outliers() {
        use rand_distr::{Distribution, Normal};
        let full = lugged_patch(1.5);
        let mut rng = ChaCha8Rng::seed_from_u64(33);
        let clean = sample_surface(&full, 40_000, &mut rng);
        let noise = Normal::new(0.0, 0.3).unwrap();
        let estimate: Vec<Point> = clean
            .iter()
            .map(|p| {
                let jitter = Vector::from_fn(|_, _| noise.sample(&mut rng));
                let outlier = if rng.random_range(0.0..1.0) < 0.02 {
                    Vector::new(0.0, 0.0, rng.random_range(-8.0..8.0))
                } else {
                    Vector::zeros()
                };
                p + jitter + outlier
            })
            .collect();
        let measured = crate::compare::test_surfaces::cut_hole(&full, 0.3);
        let surface = MeshSurface::new(&measured, Orientation::AsWound).unwrap();
        for trial in 0..2 {
            let (result, angle_deg, worst_mm) = recover(&surface, &estimate, &clean, &mut rng);
            assert!(result.converged, "trial {trial}");
            assert!(
                angle_deg <= 0.01,
                "trial {trial}: rotation error {angle_deg}°"
            );
            assert!(
                worst_mm <= 0.05,
                "trial {trial}: worst point error {worst_mm} mm"
            );
        }
    }

    #[test]
    fn no_overlap_is_an_error() {
        let full = lugged_patch(3.0);
        let mut rng = ChaCha8Rng::seed_from_u64(32);
        let estimate = sample_surface(&full, 2000, &mut rng);
        let surface = MeshSurface::new(&full, Orientation::AsWound).unwrap();
        let far: Vec<Point> = estimate
            .iter()
            .map(|p| p + Vector::new(0.0, 0.0, 500.0))
            .collect();
        let err = register_point_to_plane(
            &surface,
            &far,
            &Isometry3::identity(),
            &IcpParams::default(),
        )
        .unwrap_err();
        assert!(matches!(err, IcpError::NoOverlap { found: 0, .. }), "{err}");
        assert_eq!(
            register_point_to_plane(&surface, &[], &Isometry3::identity(), &IcpParams::default())
                .unwrap_err(),
            IcpError::NoPoints
        );
        let bad = IcpParams {
            overlap: 0.0,
            ..IcpParams::default()
        };
        assert!(matches!(
            register_point_to_plane(&surface, &estimate, &Isometry3::identity(), &bad),
            Err(IcpError::BadParameter(_))
        ));
    }

    #[test]
    fn a_plane_is_flagged_weakly_constrained() {
        use crate::geometry::{PointCloud, TriangleMesh};
        let n = 20;
        let mut positions = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                positions.push(Point::new(i as f64 * 5.0, j as f64 * 5.0, 0.0));
            }
        }
        let id = |i: usize, j: usize| (i * (n + 1) + j) as u32;
        let mut faces = Vec::new();
        for i in 0..n {
            for j in 0..n {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let plane = TriangleMesh::new(PointCloud::from_positions(positions), faces);
        let surface = MeshSurface::new(&plane, Orientation::AsWound).unwrap();
        let points: Vec<Point> = (0..400)
            .map(|k| {
                Point::new(
                    10.0 + (k % 20) as f64 * 4.0,
                    10.0 + (k / 20) as f64 * 4.0,
                    1.0,
                )
            })
            .collect();
        let result = register_point_to_plane(
            &surface,
            &points,
            &Isometry3::identity(),
            &IcpParams::default(),
        )
        .unwrap();
        assert!(result.weakly_constrained);
        // The direction that is constrained is recovered: the points land on the plane.
        assert!(result.evaluation.inlier_rms_mm < 1e-6);
    }

    #[test]
    fn kernels_weigh_large_residuals_down() {
        assert_eq!(RobustKernel::L2.weight(100.0, 1.0), 1.0);
        assert_eq!(RobustKernel::Huber.weight(0.5, 1.0), 1.0);
        assert_eq!(RobustKernel::Huber.weight(4.0, 1.0), 0.25);
        assert_eq!(RobustKernel::Tukey.weight(2.0, 1.0), 0.0);
        assert!((RobustKernel::Tukey.weight(0.5, 1.0) - 0.5625).abs() < 1e-12);
    }
}
