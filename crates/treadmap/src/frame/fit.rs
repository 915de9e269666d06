//! Plane + circle through the tag centres, robust to a missing or misplaced tag.
//!
//! The tags sit on the inner centreline, so their centres lie on a circle about the axle. A
//! plane through them gives the axle direction, a circle in that plane the wheel centre and
//! the centreline radius. A tag that is off the circle (stuck off-centre, mis-detected) is
//! found by its residual against a robust scale and left out of the fit; it keeps its id and
//! position and is reported as rejected.

use super::circle::fit_circle_2d;
use crate::geometry::{Point, TagSet, Vector, plane_basis};
use nalgebra::{Isometry3, Matrix3, Point2, Rotation3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// Fewest tags that define a plane and a circle with one to spare for a residual check.
pub const MIN_TAGS: usize = 4;
/// Median absolute deviation to standard deviation for normal residuals.
const MAD_TO_SIGMA: f64 = 1.4826;
/// Rounds of reject-and-refit; a single bad tag is found in the first.
const OUTLIER_ROUNDS: usize = 5;

/// How strict the frame fit is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameParams {
    /// A tag whose distance from the fitted circle exceeds this many robust standard
    /// deviations is rejected…
    pub outlier_sigmas: f64,
    /// …but only when it is also farther than this (mm): tags placed by hand scatter by a
    /// millimetre or two, and that is not a misplaced tag.
    pub outlier_floor_mm: f64,
    /// The fit fails when the inlier RMS distance from the circle exceeds this fraction of
    /// the radius: the tags do not lie on a circle.
    pub max_rms_fraction: f64,
    /// The fit fails when more than this fraction of the tags are rejected.
    pub max_rejected_fraction: f64,
}

impl Default for FrameParams {
    fn default() -> Self {
        FrameParams {
            outlier_sigmas: 5.0,
            outlier_floor_mm: 3.0,
            max_rms_fraction: 0.01,
            max_rejected_fraction: 0.34,
        }
    }
}

/// Why the tags do not define a wheel frame. Each variant says what to check in the tag list.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    #[error("{found} tags; the wheel frame needs at least {MIN_TAGS} tags on the inner centreline")]
    TooFewTags { found: usize },
    #[error("the tags lie on a line, not on a circle around the wheel; check the tag coordinates")]
    Collinear,
    #[error(
        "the tags do not lie on a circle: {rms_mm:.2} mm RMS off the best circle of radius \
         {radius_mm:.1} mm ({rejected} of {total} rejected); check that they are the centreline tags of one tyre"
    )]
    NotACircle {
        rms_mm: f64,
        radius_mm: f64,
        rejected: usize,
        total: usize,
    },
    #[error(
        "tag ids do not increase around the circle: tag {id} lies between tags {before} and {after}; \
         check the ids and their positions"
    )]
    IdsNotMonotonic { id: u32, before: u32, after: u32 },
}

/// How one tag fits the frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TagFit {
    pub id: u32,
    /// Tag centre in the wheel frame (mm).
    pub position_wheel: [f64; 3],
    /// Angle about the axle, counter-clockwise from the wheel x axis (rad, in [0, 2π)).
    pub angle: f64,
    /// Distance from the centre plane (mm).
    pub out_of_plane_mm: f64,
    /// Radial distance from the fitted circle (mm).
    pub radial_residual_mm: f64,
    /// Whether the tag was used for the fit (false: rejected as misplaced).
    pub used: bool,
}

/// The wheel frame fitted to a reference's tags.
#[derive(Clone, Debug, PartialEq)]
pub struct WheelFrame {
    /// Maps scanner-frame points into the wheel frame (origin at the wheel centre, axle +z,
    /// lowest used tag id on the +x axis).
    pub wheel_from_scanner: Isometry3<f64>,
    /// Radius of the circle through the tag centres (mm).
    pub centreline_radius: f64,
    /// RMS distance of the used tags from the fitted circle, in and out of plane (mm).
    pub rms_mm: f64,
    /// Every tag, in id order.
    pub tags: Vec<TagFit>,
}

impl WheelFrame {
    pub fn scanner_from_wheel(&self) -> Isometry3<f64> {
        self.wheel_from_scanner.inverse()
    }

    /// Axle direction in the scanner frame.
    pub fn axle_in_scanner(&self) -> Vector {
        self.scanner_from_wheel() * Vector::z()
    }

    /// Wheel centre in the scanner frame.
    pub fn centre_in_scanner(&self) -> Point {
        self.scanner_from_wheel() * Point::origin()
    }

    pub fn used_tags(&self) -> impl Iterator<Item = &TagFit> {
        self.tags.iter().filter(|t| t.used)
    }

    /// `wheel_from_scanner` as a row-major 4×4 matrix (for files and reports).
    pub fn wheel_from_scanner_matrix(&self) -> [[f64; 4]; 4] {
        let m = self.wheel_from_scanner.to_homogeneous();
        std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
    }

    pub fn rejected_ids(&self) -> Vec<u32> {
        self.tags.iter().filter(|t| !t.used).map(|t| t.id).collect()
    }
}

/// Plane through weighted points: centroid and unit normal, plus the singular values of the
/// spread (largest first) to judge collinearity.
struct PlaneFit {
    centroid: Point,
    normal: Vector,
    spread: [f64; 3],
}

fn fit_plane(points: &[Point], used: &[bool]) -> PlaneFit {
    let n = used.iter().filter(|&&u| u).count() as f64;
    let centroid = Point::from(
        points
            .iter()
            .zip(used)
            .filter(|(_, u)| **u)
            .fold(Vector::zeros(), |acc, (p, _)| acc + p.coords)
            / n,
    );
    let mut cov = Matrix3::zeros();
    for (p, _) in points.iter().zip(used).filter(|(_, u)| **u) {
        let d = p - centroid;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let normal = eig.eigenvectors.column(order[2]).into_owned().normalize();
    let spread = order.map(|i| eig.eigenvalues[i].max(0.0).sqrt());
    PlaneFit {
        centroid,
        normal,
        spread,
    }
}

/// The tag that breaks the order of `ids` (read around the circle in the direction most of
/// them increase).
fn first_out_of_order(ids: &[u32]) -> FrameError {
    let m = ids.len();
    let start = (0..m).min_by_key(|&k| ids[k]).unwrap_or(0);
    let seq: Vec<u32> = (0..m).map(|k| ids[(start + k) % m]).collect();
    let k = (1..m).find(|&k| seq[k] < seq[k - 1]).unwrap_or(m - 1);
    // Either seq[k-1] is too large or seq[k] too small: blame the one whose removal
    // restores the order locally.
    let culprit = if k >= 2 && seq[k] > seq[k - 2] {
        k - 1
    } else {
        k
    };
    FrameError::IdsNotMonotonic {
        id: seq[culprit],
        before: seq[(culprit + m - 1) % m],
        after: seq[(culprit + 1) % m],
    }
}

fn median(values: &mut [f64]) -> f64 {
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Fits the wheel frame to the tag centres (scanner frame, mm).
pub fn fit_wheel_frame(tags: &TagSet, params: &FrameParams) -> Result<WheelFrame, FrameError> {
    let n = tags.len();
    if n < MIN_TAGS {
        return Err(FrameError::TooFewTags { found: n });
    }
    let points: Vec<Point> = tags.iter().map(|t| t.centre).collect();
    let mut used = vec![true; n];
    let mut result = None;
    for _ in 0..OUTLIER_ROUNDS {
        let plane = fit_plane(&points, &used);
        // Collinear: the second spread is tiny against the first.
        if plane.spread[1] <= 1e-6 * plane.spread[0].max(f64::MIN_POSITIVE) {
            return Err(FrameError::Collinear);
        }
        let (ex, ey) = plane_basis(&plane.normal);
        let in_plane: Vec<Point2<f64>> = points
            .iter()
            .map(|p| {
                let d = p - plane.centroid;
                Point2::new(d.dot(&ex), d.dot(&ey))
            })
            .collect();
        let weights: Vec<f64> = used.iter().map(|&u| if u { 1.0 } else { 0.0 }).collect();
        let Some(circle) = fit_circle_2d(&in_plane, &weights) else {
            return Err(FrameError::Collinear);
        };
        let residuals: Vec<f64> = points
            .iter()
            .zip(&in_plane)
            .map(|(p, q)| {
                let radial = (q - circle.centre).norm() - circle.radius;
                let normal = (p - plane.centroid).dot(&plane.normal);
                radial.hypot(normal)
            })
            .collect();
        let mut inlier_abs: Vec<f64> = residuals
            .iter()
            .zip(&used)
            .filter(|(_, u)| **u)
            .map(|(r, _)| r.abs())
            .collect();
        let sigma = MAD_TO_SIGMA * median(&mut inlier_abs);
        let limit = (params.outlier_sigmas * sigma).max(params.outlier_floor_mm);
        let next: Vec<bool> = residuals.iter().map(|r| r.abs() <= limit).collect();
        let stable = next == used;
        result = Some((plane, ex, ey, circle));
        if stable || next.iter().filter(|&&u| u).count() < MIN_TAGS {
            break;
        }
        used = next;
    }
    let (plane, ex, ey, circle) = result.expect("at least one round ran");
    let rejected = used.iter().filter(|&&u| !u).count();
    let used_points = n - rejected;

    // Circle centre in 3D and residuals of the used tags.
    let centre = plane.centroid + ex * circle.centre.x + ey * circle.centre.y;
    let mut sum_sq = 0.0;
    for (p, _) in points.iter().zip(&used).filter(|(_, u)| **u) {
        let d = p - centre;
        let h = d.dot(&plane.normal);
        let radial = (d - plane.normal * h).norm() - circle.radius;
        sum_sq += h * h + radial * radial;
    }
    let rms = (sum_sq / used_points as f64).sqrt();
    if rejected as f64 > params.max_rejected_fraction * n as f64
        || rms > params.max_rms_fraction * circle.radius
        || used_points < MIN_TAGS
    {
        return Err(FrameError::NotACircle {
            rms_mm: rms,
            radius_mm: circle.radius,
            rejected,
            total: n,
        });
    }

    // Orient the axle so that ids increase counter-clockwise about it.
    let angle_about = |axis: &Vector, p: &Point| {
        let (bx, by) = plane_basis(axis);
        let d = p - centre;
        d.dot(&by).atan2(d.dot(&bx))
    };
    let ids: Vec<u32> = tags.iter().map(|t| t.id).collect();
    let mut order: Vec<usize> = (0..n).filter(|&i| used[i]).collect();
    order.sort_by(|&a, &b| {
        angle_about(&plane.normal, &points[a]).total_cmp(&angle_about(&plane.normal, &points[b]))
    });
    let m = order.len();
    let ascents = (0..m)
        .filter(|&k| ids[order[(k + 1) % m]] > ids[order[k]])
        .count();
    let axle = if ascents == m - 1 {
        plane.normal
    } else if ascents == 1 {
        order.reverse();
        -plane.normal
    } else {
        if ascents * 2 < m {
            order.reverse();
        }
        return Err(first_out_of_order(
            &order.iter().map(|&i| ids[i]).collect::<Vec<_>>(),
        ));
    };

    // Wheel x axis towards the lowest used tag.
    let lowest = (0..n).find(|&i| used[i]).expect("used tags exist");
    let to_lowest = points[lowest] - centre;
    let x_axis = (to_lowest - axle * to_lowest.dot(&axle)).normalize();
    let y_axis = axle.cross(&x_axis);
    let scanner_from_wheel_rotation =
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_axis, y_axis, axle]));
    let scanner_from_wheel = Isometry3::from_parts(
        Translation3::from(centre.coords),
        UnitQuaternion::from_rotation_matrix(&scanner_from_wheel_rotation),
    );
    let wheel_from_scanner = scanner_from_wheel.inverse();
    let tag_fits = tags
        .iter()
        .zip(&used)
        .map(|(t, &u)| {
            let p = wheel_from_scanner * t.centre;
            let angle = p.y.atan2(p.x).rem_euclid(std::f64::consts::TAU);
            TagFit {
                id: t.id,
                position_wheel: [p.x, p.y, p.z],
                angle,
                out_of_plane_mm: p.z,
                radial_residual_mm: p.x.hypot(p.y) - circle.radius,
                used: u,
            }
        })
        .collect();
    Ok(WheelFrame {
        wheel_from_scanner,
        centreline_radius: circle.radius,
        rms_mm: rms,
        tags: tag_fits,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Tag;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Tags every `spacing` rad counter-clockwise about `axle` through `centre`.
    fn ring(count: u32, radius: f64, pose: &Isometry3<f64>, noise: f64, seed: u64) -> Vec<Tag> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..count)
            .map(|id| {
                let a = 0.3 + id as f64 * std::f64::consts::TAU / count as f64;
                let local = Point::new(
                    radius * a.cos() + rng.random_range(-noise..=noise),
                    radius * a.sin() + rng.random_range(-noise..=noise),
                    rng.random_range(-noise..=noise),
                );
                Tag {
                    id,
                    centre: pose * local,
                    normal: None,
                }
            })
            .collect()
    }

    fn random_pose(seed: u64) -> Isometry3<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let axis = nalgebra::Unit::new_normalize(Vector::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        Isometry3::from_parts(
            Translation3::new(
                rng.random_range(-2000.0..2000.0),
                rng.random_range(-2000.0..2000.0),
                rng.random_range(-500.0..500.0),
            ),
            UnitQuaternion::from_axis_angle(&axis, rng.random_range(0.0..3.0)),
        )
    }

    #[test]
    fn recovers_axle_centre_and_radius_in_a_random_frame() {
        for seed in 0..5 {
            let pose = random_pose(seed);
            let tags = TagSet::new(ring(50, 330.0, &pose, 0.2, seed)).unwrap();
            let frame = fit_wheel_frame(&tags, &FrameParams::default()).unwrap();
            assert!((frame.centreline_radius - 330.0).abs() < 0.2);
            assert!((frame.axle_in_scanner() - pose * Vector::z()).norm() < 1e-3);
            assert!((frame.centre_in_scanner() - pose * Point::origin()).norm() < 0.2);
            // Lowest id on +x, ids counter-clockwise.
            let t0 = &frame.tags[0];
            assert!(t0.angle < 1e-9 || t0.angle > std::f64::consts::TAU - 1e-9);
            assert!(frame.tags[1].angle > 0.1 && frame.tags[1].angle < 0.2);
            assert!(frame.rejected_ids().is_empty());
        }
    }

    #[test]
    fn ids_clockwise_flip_the_axle() {
        let pose = random_pose(11);
        let mut tags = ring(20, 300.0, &pose, 0.0, 1);
        for t in &mut tags {
            t.id = 100 - t.id;
        }
        let frame = fit_wheel_frame(&TagSet::new(tags).unwrap(), &FrameParams::default()).unwrap();
        assert!((frame.axle_in_scanner() + pose * Vector::z()).norm() < 1e-9);
    }

    #[test]
    fn misplaced_and_missing_tags_are_tolerated() {
        let pose = random_pose(3);
        let mut tags = ring(40, 350.0, &pose, 0.1, 2);
        tags.remove(7);
        tags[12].centre += pose * Vector::new(0.0, 0.0, 25.0);
        let tags = TagSet::new(tags).unwrap();
        let frame = fit_wheel_frame(&tags, &FrameParams::default()).unwrap();
        assert_eq!(frame.rejected_ids(), vec![13]);
        assert!((frame.centreline_radius - 350.0).abs() < 0.1);
        assert!((frame.axle_in_scanner() - pose * Vector::z()).norm() < 1e-3);
    }

    #[test]
    fn bad_tag_sets_are_refused() {
        let pose = Isometry3::identity();
        let few = TagSet::new(ring(3, 300.0, &pose, 0.0, 0)).unwrap();
        assert_eq!(
            fit_wheel_frame(&few, &FrameParams::default()),
            Err(FrameError::TooFewTags { found: 3 })
        );
        let line: Vec<Tag> = (0..6)
            .map(|id| Tag {
                id,
                centre: Point::new(id as f64 * 40.0, 1.0, 2.0),
                normal: None,
            })
            .collect();
        assert_eq!(
            fit_wheel_frame(&TagSet::new(line).unwrap(), &FrameParams::default()),
            Err(FrameError::Collinear)
        );
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let scatter: Vec<Tag> = (0..12)
            .map(|id| Tag {
                id,
                centre: Point::new(
                    rng.random_range(-300.0..300.0),
                    rng.random_range(-300.0..300.0),
                    rng.random_range(-300.0..300.0),
                ),
                normal: None,
            })
            .collect();
        assert!(matches!(
            fit_wheel_frame(&TagSet::new(scatter).unwrap(), &FrameParams::default()),
            Err(FrameError::NotACircle { .. })
        ));
        let mut swapped = ring(12, 300.0, &pose, 0.0, 0);
        swapped[4].id = 9;
        swapped[9].id = 4;
        let err = fit_wheel_frame(&TagSet::new(swapped).unwrap(), &FrameParams::default());
        assert!(
            matches!(err, Err(FrameError::IdsNotMonotonic { .. })),
            "{err:?}"
        );
    }
}
