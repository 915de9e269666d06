//! The obstacle plane: a given one oriented so the tyre is on its positive side, or one found
//! in the estimate (RANSAC over its outermost part, least squares on the inliers, then a
//! refinement onto the level of the real contact).

use super::error::ContactError;
use crate::geometry::{Point, TriangleMesh, Vector, plane_basis};
use crate::parallel::fold_in_order;
use nalgebra::{Matrix3, SymmetricEigen};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

pub use crate::geometry::Plane;

// The fits live here, beside the contact code that needs them; the type is geometry's.
impl Plane {
    /// Total least squares plane through `points` (centroid and the direction of least
    /// spread); orientation arbitrary. `None` for fewer than three points or a line.
    pub fn fit(points: &[Point]) -> Option<Plane> {
        let moments = Moments::of(points.iter());
        moments.plane()
    }
}

/// First and second moments of a point set, accumulated so that subsets can be fitted
/// without copying them.
#[derive(Clone, Copy, Debug)]
struct Moments {
    count: usize,
    sum: Vector,
    /// Σ p pᵀ about the first point seen, to keep the sums well conditioned far from the
    /// origin (scanner frames put tyres a metre away).
    outer: Matrix3<f64>,
    origin: Vector,
}

impl Moments {
    fn empty(origin: Vector) -> Moments {
        Moments {
            count: 0,
            sum: Vector::zeros(),
            outer: Matrix3::zeros(),
            origin,
        }
    }

    fn of<'a>(points: impl Iterator<Item = &'a Point>) -> Moments {
        let mut points = points.peekable();
        let origin = points.peek().map_or(Vector::zeros(), |p| p.coords);
        let mut m = Moments::empty(origin);
        for p in points {
            m.add(p);
        }
        m
    }

    fn add(&mut self, p: &Point) {
        let q = p.coords - self.origin;
        self.count += 1;
        self.sum += q;
        self.outer += q * q.transpose();
    }

    fn merge(mut self, other: Moments) -> Moments {
        // Both were accumulated about the same origin (see `of_selected`).
        self.count += other.count;
        self.sum += other.sum;
        self.outer += other.outer;
        self
    }

    /// Moments of the points `keep` selects, in parallel.
    fn of_selected(points: &[Point], keep: impl Fn(&Point) -> bool + Sync) -> Moments {
        let origin = points.first().map_or(Vector::zeros(), |p| p.coords);
        fold_in_order(
            points,
            || Moments::empty(origin),
            |mut m, p| {
                if keep(p) {
                    m.add(p);
                }
                m
            },
            Moments::merge,
        )
    }

    fn centroid(&self) -> Vector {
        self.origin + self.sum / self.count as f64
    }

    /// The covariance of the points; `None` for fewer than three.
    fn covariance(&self) -> Option<Matrix3<f64>> {
        if self.count < 3 {
            return None;
        }
        let n = self.count as f64;
        let mean = self.sum / n;
        Some(self.outer / n - mean * mean.transpose())
    }

    /// Eigen-decomposition of the covariance, eigenvalues ascending.
    fn principal_axes(&self) -> Option<([f64; 3], [Vector; 3])> {
        let eigen = SymmetricEigen::new(self.covariance()?);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
        let values = order.map(|i| eigen.eigenvalues[i]);
        let vectors = order.map(|i| eigen.eigenvectors.column(i).into_owned());
        Some((values, vectors))
    }

    /// The least-squares plane, or with `parallel_to` the least-squares plane among those
    /// parallel to that direction (the normal held perpendicular to it).
    fn plane_parallel_to(&self, parallel_to: Option<&Vector>) -> Option<Plane> {
        let Some(axle) = parallel_to else {
            return self.plane();
        };
        let covariance = self.covariance()?;
        // The spread in the plane perpendicular to the axle, on an orthonormal basis of it:
        // the normal is its direction of least spread.
        let (e1, e2) = plane_basis(&axle.normalize());
        let entry = |a: &Vector, b: &Vector| a.dot(&(covariance * b));
        let spread = nalgebra::Matrix2::new(
            entry(&e1, &e1),
            entry(&e1, &e2),
            entry(&e2, &e1),
            entry(&e2, &e2),
        );
        let eigen = SymmetricEigen::new(spread);
        let (least, most) = if eigen.eigenvalues[0] <= eigen.eigenvalues[1] {
            (0, 1)
        } else {
            (1, 0)
        };
        // Points all on one line across the axle leave the normal undefined.
        if eigen.eigenvalues[most] <= 0.0
            || eigen.eigenvalues[least] >= eigen.eigenvalues[most] * (1.0 - f64::EPSILON)
        {
            return None;
        }
        let column = eigen.eigenvectors.column(least);
        let normal = (e1 * column[0] + e2 * column[1]).normalize();
        Some(Plane {
            normal,
            offset: -normal.dot(&self.centroid()),
        })
    }

    fn plane(&self) -> Option<Plane> {
        let (values, vectors) = self.principal_axes()?;
        // A line (or a point) has two vanishing spreads: no plane.
        if values[1] <= f64::EPSILON * values[2].abs().max(f64::MIN_POSITIVE) {
            return None;
        }
        let normal = vectors[0].normalize();
        Some(Plane {
            normal,
            offset: -normal.dot(&self.centroid()),
        })
    }
}

/// `direction` with its component along `axle` taken out, normalised; `None` when nothing is
/// left (the direction is the axle's).
fn perpendicular_to(direction: &Vector, axle: &Vector) -> Option<Vector> {
    let rest = direction - axle * direction.dot(axle);
    let length = rest.norm();
    (length > 1e-6 * direction.norm()).then(|| rest / length)
}

/// A small fraction of an estimate may lie beyond the obstacle by more than the tolerance
/// (outliers, a spike of noise) without the plane counting as "cutting through the tyre".
/// Estimation noise at σ = 0.5 mm lies beyond a 2 mm band for 3e-5 of the points; a blob of
/// points has supporting planes only with a larger share beyond them.
pub const MAX_BEYOND_FRACTION: f64 = 0.002;

/// A plane at the contact level (given by the user, or the found plane once moved onto the
/// contact) may have more of the estimate beyond it: an estimate carries no lug compression,
/// so where the obstacle pressed the rubber in, the estimate lies beyond it by up to the
/// compression (synthetic agri plate:40: 0.5–3.4 % of the vertices beyond 2 mm, compression
/// up to 5 mm). A plane through the tyre puts a large share of it beyond (tens of %).
pub const MAX_BEYOND_FRACTION_AT_CONTACT: f64 = 0.05;

/// Where the estimate lies relative to a plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideCounts {
    /// Vertices with clearance above the tolerance.
    pub above: usize,
    /// Vertices beyond the plane (clearance below −tolerance).
    pub beyond: usize,
    pub total: usize,
    /// Smallest and largest signed distance.
    pub min_distance: f64,
    pub max_distance: f64,
}

impl SideCounts {
    pub fn of(positions: &[Point], plane: &Plane, tolerance: f64) -> SideCounts {
        let empty = SideCounts {
            above: 0,
            beyond: 0,
            total: 0,
            min_distance: f64::INFINITY,
            max_distance: f64::NEG_INFINITY,
        };
        positions
            .par_iter()
            .fold(
                || empty,
                |mut s, p| {
                    let c = plane.signed_distance(p);
                    s.total += 1;
                    s.above += usize::from(c > tolerance);
                    s.beyond += usize::from(c < -tolerance);
                    s.min_distance = s.min_distance.min(c);
                    s.max_distance = s.max_distance.max(c);
                    s
                },
            )
            .reduce(
                || empty,
                |a, b| SideCounts {
                    above: a.above + b.above,
                    beyond: a.beyond + b.beyond,
                    total: a.total + b.total,
                    min_distance: a.min_distance.min(b.min_distance),
                    max_distance: a.max_distance.max(b.max_distance),
                },
            )
    }

    fn beyond_fraction(&self) -> f64 {
        self.beyond as f64 / self.total.max(1) as f64
    }

    fn is_supporting_at_contact(&self) -> bool {
        self.beyond_fraction() <= MAX_BEYOND_FRACTION_AT_CONTACT
    }

    fn cutting_error(&self, tolerance: f64) -> ContactError {
        let percent = |n: usize| 100.0 * n as f64 / self.total.max(1) as f64;
        ContactError::TyreOnBothSides {
            above_percent: percent(self.above),
            beyond_percent: percent(self.beyond),
            tolerance_mm: tolerance,
        }
    }
}

/// How the plane was found and how well the estimate sits on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFit {
    /// Oriented: the tyre is on the positive side.
    pub plane: Plane,
    /// True when the plane came from the estimate, false when it was given.
    pub fitted: bool,
    /// Vertices within the tolerance of the final plane (|clearance| ≤ tolerance).
    pub inliers: usize,
    /// RMS clearance of those inliers (mm).
    pub inlier_rms_mm: f64,
    /// Fraction of vertices beyond the plane by more than the tolerance.
    pub beyond_fraction: f64,
    /// Deepest point of the estimate beyond the plane (mm, ≥ 0).
    pub max_penetration_mm: f64,
    /// Iterations of the refinement onto the contact level (0 for a given plane).
    pub refinement_iterations: usize,
    /// The plane is the one the estimate was pressed onto (`apply --obstacle`): the
    /// least-squares plane of this many pressed vertices (0: not so).
    pub pressed_vertices: usize,
}

impl PlaneFit {
    /// The plane was searched for in the estimate (RANSAC, then levelled), neither given nor
    /// the one the estimate was pressed onto.
    pub fn searched(&self) -> bool {
        self.fitted && self.pressed_vertices == 0
    }
}

/// `sides`: the estimate's `SideCounts` for `plane`, already counted by the caller's check.
fn fit_summary(
    positions: &[Point],
    plane: Plane,
    sides: &SideCounts,
    tolerance: f64,
    fitted: bool,
    iterations: usize,
) -> PlaneFit {
    let (count, sum_sq) = squares_within(positions, &plane, |c| c.abs() <= tolerance);
    PlaneFit {
        plane,
        fitted,
        inliers: count,
        inlier_rms_mm: if count > 0 {
            (sum_sq / count as f64).sqrt()
        } else {
            0.0
        },
        beyond_fraction: sides.beyond_fraction(),
        max_penetration_mm: (-sides.min_distance).max(0.0),
        refinement_iterations: iterations,
        pressed_vertices: 0,
    }
}

/// Fewest pressed vertices whose plane is taken for the obstacle's.
const MIN_PRESSED_VERTICES: usize = 10;
/// Largest RMS distance of the pressed vertices from their least-squares plane (mm) for it to
/// be the obstacle: `apply` put them on it, so only the rounding of single-precision
/// coordinates (6e-5 mm a metre from the origin) is left; a cleat or a drum leaves mm.
pub const PRESSED_FLAT_RMS_MM: f64 = 0.01;

/// The plane an estimate was pressed onto by `apply --obstacle A,B,C,D` (or a flat mesh):
/// the least-squares plane of the vertices its `compression` says were pressed, oriented and
/// checked as a given plane. `None` when fewer than [`MIN_PRESSED_VERTICES`] were pressed or
/// they do not lie on one plane to [`PRESSED_FLAT_RMS_MM`] (an obstacle that is not flat):
/// the plane is then found as for any estimate.
///
/// A plane found by RANSAC in a pressed estimate can do worse than the one it was pressed
/// onto: on a light load the flattened lugs are a small part of what lies within the
/// tolerance, and a plane tilted along the lifting tread holds more of it.
pub fn plane_of_pressed_vertices(
    positions: &[Point],
    compression: &[f64],
    tolerance: f64,
) -> Option<Result<PlaneFit, ContactError>> {
    let pressed: Vec<&Point> = positions
        .iter()
        .zip(compression)
        .filter(|(_, c)| **c > 0.0)
        .map(|(p, _)| p)
        .collect();
    if pressed.len() < MIN_PRESSED_VERTICES {
        return None;
    }
    let n = pressed.len() as f64;
    let centroid = pressed.iter().fold(Vector::zeros(), |a, p| a + p.coords) / n;
    let covariance = pressed.iter().fold(Matrix3::zeros(), |a, p| {
        let d = p.coords - centroid;
        a + d * d.transpose()
    }) / n;
    let eigen = covariance.symmetric_eigen();
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
    // RMS off the plane, and the spread across the smaller of its two directions: the
    // pressed vertices must lie on the plane and over an area of it, not along a line.
    let [off, across, _] = order.map(|i| eigen.eigenvalues[i].max(0.0).sqrt());
    if off > PRESSED_FLAT_RMS_MM || across <= PRESSED_FLAT_RMS_MM {
        return None;
    }
    let normal: Vector = eigen.eigenvectors.column(order[0]).into_owned();
    let plane = Plane {
        normal,
        offset: -normal.dot(&centroid),
    };
    Some(
        orient_given_plane(positions, plane, tolerance).map(|fit| PlaneFit {
            fitted: true,
            pressed_vertices: pressed.len(),
            ..fit
        }),
    )
}

/// Orients a plane the user gave so that the tyre is on its positive side, and checks that it
/// is an obstacle for this estimate: the estimate on one side (within the tolerance) and some
/// of it within the tolerance.
pub fn orient_given_plane(
    positions: &[Point],
    plane: Plane,
    tolerance: f64,
) -> Result<PlaneFit, ContactError> {
    let sides = SideCounts::of(positions, &plane, tolerance);
    let plane = if sides.beyond > sides.above {
        plane.flipped()
    } else {
        plane
    };
    let sides = SideCounts::of(positions, &plane, tolerance);
    if !sides.is_supporting_at_contact() {
        return Err(sides.cutting_error(tolerance));
    }
    if sides.min_distance > tolerance {
        return Err(ContactError::NothingNearPlane {
            closest_mm: sides.min_distance,
            tolerance_mm: tolerance,
        });
    }
    Ok(fit_summary(positions, plane, &sides, tolerance, false, 0))
}

/// Points scored in each RANSAC trial: enough to rank planes, few enough to be cheap.
const MAX_SAMPLE_POINTS: usize = 20_000;
/// The "outermost part": this fraction of the sample, furthest along the outward direction.
const OUTERMOST_FRACTION: f64 = 0.25;
/// Trials per RANSAC run; with a quarter of the pool on the contact (a light load), a trial
/// hits three contact points with probability 1/64, so 1000 trials miss with odds ~1e-7.
const RANSAC_TRIALS: usize = 1000;
/// Rounds of "pool along the current normal, RANSAC, new normal" per starting direction;
/// the second round corrects a tilted start.
const POOL_ROUNDS: usize = 3;
/// A candidate plane may tilt this far from the outward direction that chose its pool.
const MAX_TILT_COS: f64 = 0.5;
/// Fewest sample points within tolerance for a plane to be a contact at all.
const MIN_PLANE_INLIERS: usize = 10;
/// Same, as a fraction of the sample.
const MIN_PLANE_INLIER_FRACTION: f64 = 0.001;
/// Refinement onto the contact level: least squares on the points within this many σ.
const MODE_WINDOW_SIGMAS: f64 = 3.0;
/// The thin start's RANSAC tolerance, as a share of the first refinement's window.
const THIN_START_SHARE: f64 = 0.25;
const MAX_REFINEMENT_ITERATIONS: usize = 20;
/// The refinement stops when the plane moves less than this (mm).
const REFINEMENT_CONVERGED_MM: f64 = 1e-5;
/// Fixed seed: the same estimate always gives the same plane.
const RANSAC_SEED: u64 = 0x7472_6561_646d_6170;

/// Finds the obstacle plane in the estimate: the supporting plane (the estimate on one side of
/// it, within `tolerance`) with the most of the estimate within `tolerance`, then refined
/// onto the level of the real contact.
///
/// Candidate outward directions are the estimate's principal axes (for a patch of a loaded
/// tyre the least-spread axis points at the obstacle); for each, RANSAC samples the outermost
/// quarter of the estimate along it, so a contact that is a few percent of the estimate is
/// still found quickly.
///
/// `parallel_to`: the wheel's axle in the estimate's frame, when the obstacle is known to be
/// parallel to it (a plate or the ground under a wheel without camber); every candidate and
/// fit then keeps its normal perpendicular to the axle, which takes the plane's tilt across
/// the tread out of what the estimate has to decide.
pub fn fit_contact_plane(
    positions: &[Point],
    area_vectors: Option<&[Vector]>,
    tolerance: f64,
    min_band_mm: f64,
    parallel_to: Option<&Vector>,
) -> Result<PlaneFit, ContactError> {
    let axle = parallel_to.map(|a| a.normalize());
    let axle = axle.as_ref();
    let stride = positions.len().div_ceil(MAX_SAMPLE_POINTS).max(1);
    let sample: Vec<Point> = positions.iter().step_by(stride).copied().collect();
    let axes = Moments::of(sample.iter())
        .principal_axes()
        .ok_or(ContactError::TooFewPoints {
            points: positions.len(),
        })?
        .1;
    let sample = match area_vectors {
        Some(areas) => sample_by_area(positions, areas, &axes[0]).unwrap_or(sample),
        None => sample,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(RANSAC_SEED);
    let min_inliers =
        MIN_PLANE_INLIERS.max((MIN_PLANE_INLIER_FRACTION * sample.len() as f64).ceil() as usize);
    let mut best: Option<(usize, Plane)> = None;
    for axis in axes {
        let Some(axis) = axle.map_or(Some(axis), |a| perpendicular_to(&axis, a)) else {
            continue;
        };
        for outward in [axis, -axis] {
            let mut outward = outward;
            for _ in 0..POOL_ROUNDS {
                let Some((inliers, plane)) =
                    ransac_from_outside(&sample, &outward, tolerance, axle, &mut rng)
                else {
                    break;
                };
                if best.is_none_or(|(b, _)| inliers > b) {
                    best = Some((inliers, plane));
                }
                if outward.dot(&-plane.normal) > 1.0 - 1e-9 {
                    break;
                }
                outward = -plane.normal;
            }
        }
    }
    let Some((_, ransac_plane)) = best.filter(|(n, _)| *n >= min_inliers) else {
        return Err(ContactError::NoPlaneFound {
            tolerance_mm: tolerance,
            best_inliers: best.map_or(0, |(n, _)| n),
            sample: sample.len(),
        });
    };
    // Least squares on every point within the tolerance of the RANSAC plane.
    let band_plane = Moments::of_selected(positions, |p| {
        ransac_plane.signed_distance(p).abs() <= tolerance
    })
    .plane_parallel_to(axle)
    .map_or(ransac_plane, |p| p.facing(&ransac_plane.normal));
    let (from_band, band_iterations) =
        refine_to_contact_level(positions, band_plane, tolerance, min_band_mm, axle);
    // The refinement can settle on more than one level. From the band's plane, rubber lifting
    // off unevenly inside the window (slowly along a lug's flank, steeply at its ends) can
    // hold it tilted across a patch that is itself flat (a pressed surface: a scan of the
    // loaded outside, the truth); the patch then reads as "below" it, and that σ keeps the
    // window wide. Two more starts, refined the same way: that plane moved out until it
    // supports the surface (its first window is then thin), and the supporting plane with the
    // most of the surface within a quarter of its window (found as the first, over the
    // outermost part). On a flat patch one of them settles on the patch; on a noisy estimate
    // they settle where the first did, or nowhere denser. The level kept is the one with the
    // most of the surface within the thinnest of their windows (the densest: the mode).
    let window = |plane: &Plane| {
        mode_window(
            penetration_rms(positions, plane, tolerance).rms_mm,
            tolerance,
            min_band_mm,
        )
    };
    let thin = (THIN_START_SHARE * window(&from_band)).max(min_band_mm);
    let starts = [
        Some(moved_to_support(positions, &from_band)),
        ransac_from_outside(&sample, &-from_band.normal, thin, axle, &mut rng).map(|(_, p)| p),
    ];
    let mut levels = vec![from_band];
    let mut iterations = band_iterations;
    for start in starts.into_iter().flatten() {
        let (level, more) = refine_to_contact_level(positions, start, tolerance, min_band_mm, axle);
        levels.push(level);
        iterations += more;
    }
    let thinnest = levels.iter().map(window).fold(tolerance, f64::min);
    let within = |plane: &Plane| squares_within(positions, plane, |c| c.abs() <= thinnest).0;
    // The first level wins ties: another is kept only when it is denser and still supports
    // the surface (so the choice never turns a plane that was found into one refused).
    let mut plane = from_band;
    let mut most = within(&from_band);
    for level in &levels[1..] {
        let n = within(level);
        if n > most && SideCounts::of(positions, level, tolerance).is_supporting_at_contact() {
            (plane, most) = (*level, n);
        }
    }
    supporting_fit(positions, plane, tolerance, true, iterations)
}

/// `plane` moved along its normal until all but [`MAX_BEYOND_FRACTION`] of `positions` lie
/// on its positive side.
fn moved_to_support(positions: &[Point], plane: &Plane) -> Plane {
    let mut clearances: Vec<f64> = positions
        .par_iter()
        .map(|p| plane.signed_distance(p))
        .collect();
    let k = ((MAX_BEYOND_FRACTION * clearances.len() as f64) as usize).min(clearances.len() - 1);
    let (_, lowest, _) = clearances.select_nth_unstable_by(k, f64::total_cmp);
    Plane {
        normal: plane.normal,
        offset: plane.offset - *lowest,
    }
}

/// Per vertex of a mesh, a third of the area vectors (area × unit normal) of the triangles
/// round it (mm²).
pub fn vertex_area_vectors(mesh: &TriangleMesh) -> Vec<Vector> {
    spread_over_corners(mesh, Vector::zeros(), |twice_area| twice_area / 6.0)
}

/// Per vertex, the sum of `share(2 × area vector)` over the triangles round it: each
/// triangle's share goes to each of its corners.
fn spread_over_corners<T: Copy + std::ops::AddAssign>(
    mesh: &TriangleMesh,
    zero: T,
    share: impl Fn(Vector) -> T,
) -> Vec<T> {
    let positions = mesh.positions();
    let mut spread = vec![zero; positions.len()];
    for face in &mesh.faces {
        let [a, b, c] = face.map(|i| positions[i as usize]);
        let third = share((b - a).cross(&(c - a)));
        for i in face {
            spread[*i as usize] += third;
        }
    }
    spread
}

/// [`MAX_SAMPLE_POINTS`] vertices drawn evenly by the area they stand for as seen along
/// `direction` (systematic sampling of the cumulative area: deterministic; a vertex standing
/// for more than one share comes as often), or `None` when nothing is seen along it.
///
/// Why: RANSAC ranks planes by the sample points they hold, so a sample by vertex weighs the
/// surface by how densely it was meshed. A shell estimate (`apply --method shell`) has most of
/// its vertices on the lug walls and their rounded edges; on the synthetic agri plate:10 a
/// vertex sample gave its most points within 2 mm to a plane 8° off the plate, tangent along
/// two lugs' edges (contact +58 % against the map estimate's +35 %). Drawn by the area seen
/// from the obstacle's side (the least-spread axis of a tyre patch points at it), the sample
/// is spread over the surface as the map method's even (u, v) grid is.
fn sample_by_area(positions: &[Point], areas: &[Vector], direction: &Vector) -> Option<Vec<Point>> {
    let weights: Vec<f64> = areas.iter().map(|a| a.dot(direction).abs()).collect();
    let total: f64 = weights.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    let step = total / MAX_SAMPLE_POINTS.min(positions.len()) as f64;
    let mut sample = Vec::with_capacity(MAX_SAMPLE_POINTS);
    let mut next = 0.5 * step;
    let mut cumulative = 0.0;
    for (p, w) in positions.iter().zip(&weights) {
        cumulative += w;
        // A vertex standing for several steps is taken as often: the sample weighs it so.
        while cumulative >= next {
            sample.push(*p);
            next += step;
        }
    }
    (sample.len() >= 3).then_some(sample)
}

/// The fit of a found plane, refused when it cuts through the estimate.
fn supporting_fit(
    positions: &[Point],
    plane: Plane,
    tolerance: f64,
    fitted: bool,
    iterations: usize,
) -> Result<PlaneFit, ContactError> {
    let sides = SideCounts::of(positions, &plane, tolerance);
    if !sides.is_supporting_at_contact() {
        return Err(sides.cutting_error(tolerance));
    }
    Ok(fit_summary(
        positions, plane, &sides, tolerance, fitted, iterations,
    ))
}

/// RANSAC over the outermost part of `sample` along `outward`: the supporting plane with the
/// most pool points within `tolerance`. Returns its inlier count over the whole sample.
fn ransac_from_outside(
    sample: &[Point],
    outward: &Vector,
    tolerance: f64,
    axle: Option<&Vector>,
    rng: &mut ChaCha8Rng,
) -> Option<(usize, Plane)> {
    let mut heights: Vec<(f64, usize)> = sample
        .iter()
        .enumerate()
        .map(|(i, p)| (outward.dot(&p.coords), i))
        .collect();
    let pool_size =
        ((sample.len() as f64 * OUTERMOST_FRACTION).ceil() as usize).clamp(3, sample.len());
    heights.select_nth_unstable_by(pool_size - 1, |a, b| b.0.total_cmp(&a.0));
    let pool: Vec<Point> = heights[..pool_size]
        .iter()
        .map(|&(_, i)| sample[i])
        .collect();
    let allowed_beyond = (MAX_BEYOND_FRACTION * sample.len() as f64).floor() as usize;
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..RANSAC_TRIALS {
        let a = pool[rng.random_range(0..pool.len())];
        let b = pool[rng.random_range(0..pool.len())];
        let c = pool[rng.random_range(0..pool.len())];
        let normal = (b - a).cross(&(c - a));
        let length = normal.norm();
        // Degenerate triple: nearly collinear points give no plane.
        if length <= 1e-9 * ((b - a).norm_squared() + (c - a).norm_squared()).max(1e-12) {
            continue;
        }
        // Parallel to the axle: the triple's plane turned about the line through `a`
        // across it.
        let normal = match axle {
            Some(axle) => match perpendicular_to(&normal, axle) {
                Some(n) => n * length,
                None => continue,
            },
            None => normal,
        };
        // The normal points towards the tyre, away from the outward direction.
        let mut normal = normal / length;
        if normal.dot(outward) > 0.0 {
            normal = -normal;
        }
        if -normal.dot(outward) < MAX_TILT_COS {
            continue;
        }
        let plane = Plane {
            normal,
            offset: -normal.dot(&a.coords),
        };
        let score = pool
            .iter()
            .filter(|p| plane.signed_distance(p).abs() <= tolerance)
            .count();
        if best.is_some_and(|(s, _)| score <= s) {
            continue;
        }
        // Supporting: hardly anything of the estimate beyond the plane.
        let beyond = sample
            .iter()
            .filter(|p| plane.signed_distance(p) < -tolerance)
            .take(allowed_beyond + 1)
            .count();
        if beyond <= allowed_beyond {
            best = Some((score, plane));
        }
    }
    let (_, plane) = best?;
    let inliers = sample
        .iter()
        .filter(|p| plane.signed_distance(p).abs() <= tolerance)
        .count();
    Some((inliers, plane))
}

/// Moves a plane fitted to the tolerance band onto the level of the real contact: the
/// least-squares plane through the band is pulled towards the tyre by the rubber that is
/// lifting off inside the band. Iterates "σ from the points below the plane (rubber cannot be
/// inside a rigid obstacle, so what is below is estimation error), least squares on the
/// points within 3σ" until the plane stops moving: a trimmed estimate of the mode.
fn refine_to_contact_level(
    positions: &[Point],
    start: Plane,
    tolerance: f64,
    min_band_mm: f64,
    axle: Option<&Vector>,
) -> (Plane, usize) {
    trimmed_mode(
        start,
        tolerance,
        min_band_mm,
        |plane| penetration_rms(positions, plane, tolerance).rms_mm,
        |plane, window| {
            Moments::of_selected(positions, |p| plane.signed_distance(p).abs() <= window)
                .plane_parallel_to(axle)
                .map(|next| next.facing(&plane.normal))
        },
    )
}

/// The window of the trimmed mode for a spread `sigma` below the plane: `MODE_WINDOW_SIGMAS`
/// σ, clamped to `min_band_mm`…`tolerance`.
fn mode_window(sigma: f64, tolerance: f64, min_band_mm: f64) -> f64 {
    (MODE_WINDOW_SIGMAS * sigma).clamp(min_band_mm, tolerance)
}

/// The trimmed estimate of the contact level both refinements make: σ from what lies just
/// below the plane, the plane refitted (`refit`) to what lies within `MODE_WINDOW_SIGMAS` σ of
/// it (the window clamped to `min_band_mm`…`tolerance`), until it stops moving. `refit`
/// returns `None` when the window holds nothing. Returns the plane and the iterations taken.
fn trimmed_mode(
    start: Plane,
    tolerance: f64,
    min_band_mm: f64,
    sigma_below: impl Fn(&Plane) -> f64,
    refit: impl Fn(&Plane, f64) -> Option<Plane>,
) -> (Plane, usize) {
    let mut plane = start;
    for iteration in 1..=MAX_REFINEMENT_ITERATIONS {
        let window = mode_window(sigma_below(&plane), tolerance, min_band_mm);
        let Some(next) = refit(&plane, window) else {
            return (plane, iteration - 1);
        };
        let moved = (next.normal - plane.normal).norm() * tolerance.max(1.0)
            + (next.offset - plane.offset).abs();
        plane = next;
        if moved < REFINEMENT_CONVERGED_MM {
            return (plane, iteration);
        }
    }
    (plane, MAX_REFINEMENT_ITERATIONS)
}

/// A found plane moved onto the contact level as the obstacle sees the surface (by area, see
/// `relevel_by_area`), its normal kept. For a point cloud, `mesh` is its triangulation in the
/// plane.
pub fn level_found_plane_by_area(
    mesh: &TriangleMesh,
    fit: PlaneFit,
    tolerance: f64,
    min_band_mm: f64,
) -> Result<PlaneFit, ContactError> {
    let positions = mesh.positions();
    let areas = vertex_areas_seen_along(mesh, &fit.plane.normal);
    let (plane, iterations) = relevel_by_area(positions, &areas, fit.plane, tolerance, min_band_mm);
    supporting_fit(
        positions,
        plane,
        tolerance,
        fit.fitted,
        fit.refinement_iterations + iterations,
    )
}

/// Per-vertex area of a mesh as an obstacle with this normal sees it: a third of the
/// projected area of every triangle round the vertex (mm²). A steep lug wall, however densely
/// meshed, weighs almost nothing; a top face weighs its footprint.
fn vertex_areas_seen_along(mesh: &TriangleMesh, normal: &Vector) -> Vec<f64> {
    spread_over_corners(mesh, 0.0, |twice_area| twice_area.dot(normal).abs() / 6.0)
}

/// Moves a found plane, normal held, onto the contact level measured by area rather than by
/// vertex: the trimmed mode of `refine_to_contact_level` with each vertex weighted by its
/// `areas` (`vertex_areas_seen_along`). Returns the plane and the iterations taken.
///
/// Why: a vertex count weighs the surface by how densely it was meshed. An estimate carried
/// through from a full-resolution outer mesh (`apply --method shell`) has most of its vertices
/// on the lug walls, and the rounded wall tops within a few σ of the plane pull a vertex-count
/// level towards the tyre: on the synthetic agri plates of 20–40 mm, 0.22–0.30 mm off the true
/// level against 0.03–0.14 mm for the map method's even grid; by area, within 0.1 mm for both.
fn relevel_by_area(
    positions: &[Point],
    areas: &[f64],
    start: Plane,
    tolerance: f64,
    min_band_mm: f64,
) -> (Plane, usize) {
    // Heights along the fixed normal, once: the iterations only move the offset. A vertex
    // that is not finite has NaN area and drops out with those that bound no area.
    let heights: Vec<(f64, f64)> = positions
        .par_iter()
        .zip(areas)
        .filter(|(_, a)| **a > 0.0)
        .map(|(p, &a)| (start.normal.dot(&p.coords), a))
        .collect();
    trimmed_mode(
        start,
        tolerance,
        min_band_mm,
        |plane| {
            let below = weighted_sums(&heights, plane.offset, |c| (-tolerance..0.0).contains(&c));
            if below.weight > 0.0 {
                (below.weighted_square / below.weight).sqrt()
            } else {
                0.0
            }
        },
        |plane, window| {
            let band = weighted_sums(&heights, plane.offset, |c| c.abs() <= window);
            // The band's weighted mean clearance moves onto the plane.
            (band.weight > 0.0).then(|| Plane {
                offset: plane.offset - band.weighted_clearance / band.weight,
                ..*plane
            })
        },
    )
}

/// Σw, Σw·c and Σw·c² over the clearances c = height + offset that `keep` selects.
#[derive(Clone, Copy, Default)]
struct WeightedSums {
    weight: f64,
    weighted_clearance: f64,
    weighted_square: f64,
}

fn weighted_sums(
    heights: &[(f64, f64)],
    offset: f64,
    keep: impl Fn(f64) -> bool + Sync,
) -> WeightedSums {
    fold_in_order(
        heights,
        WeightedSums::default,
        |mut s, &(h, w)| {
            let c = h + offset;
            if keep(c) {
                s.weight += w;
                s.weighted_clearance += w * c;
                s.weighted_square += w * c * c;
            }
            s
        },
        |a, b| WeightedSums {
            weight: a.weight + b.weight,
            weighted_clearance: a.weighted_clearance + b.weighted_clearance,
            weighted_square: a.weighted_square + b.weighted_square,
        },
    )
}

/// How many of the points' clearances `keep` selects, and the sum of their squares.
fn squares_within(
    positions: &[Point],
    plane: &Plane,
    keep: impl Fn(f64) -> bool + Sync + Send,
) -> (usize, f64) {
    fold_in_order(
        positions,
        || (0usize, 0.0),
        |(n, s), p| {
            let c = plane.signed_distance(p);
            if keep(c) { (n + 1, s + c * c) } else { (n, s) }
        },
        |a, b| (a.0 + b.0, a.1 + b.1),
    )
}

/// The spread of the estimate below the plane within the tolerance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Penetration {
    /// Vertices with −tolerance ≤ clearance < 0.
    pub count: usize,
    /// Their RMS clearance (mm).
    pub rms_mm: f64,
}

/// RMS of the clearances just below the plane: for an estimate pressed on a rigid obstacle
/// this is the half-normal spread of its error at the contact.
pub fn penetration_rms(positions: &[Point], plane: &Plane, tolerance: f64) -> Penetration {
    let (count, sum_sq) = squares_within(positions, plane, |c| (-tolerance..0.0).contains(&c));
    Penetration {
        count,
        rms_mm: if count > 0 {
            (sum_sq / count as f64).sqrt()
        } else {
            0.0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    fn grid(n: usize, spacing: f64, height: impl Fn(f64, f64) -> f64) -> Vec<Point> {
        let mut points = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let x = (i as f64 - n as f64 / 2.0) * spacing;
                let y = (j as f64 - n as f64 / 2.0) * spacing;
                points.push(Point::new(x, y, height(x, y)));
            }
        }
        points
    }

    /// A square grid mesh of `n` × `n` vertices at `spacing`, its corner at `origin`, in the
    /// plane spanned by `a` and `b` (unit vectors).
    fn sheet(origin: Point, a: Vector, b: Vector, n: usize, spacing: f64) -> TriangleMesh {
        let mut points = Vec::new();
        for i in 0..n {
            for j in 0..n {
                points.push(origin + a * (i as f64 * spacing) + b * (j as f64 * spacing));
            }
        }
        let mut faces = Vec::new();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let k = (i * n + j) as u32;
                let n = n as u32;
                faces.push([k, k + n, k + n + 1]);
                faces.push([k, k + n + 1, k + 1]);
            }
        }
        TriangleMesh::new(crate::geometry::PointCloud::from_positions(points), faces)
    }

    #[test]
    fn a_mesh_is_sampled_by_the_area_it_shows_the_obstacle_not_by_its_vertices() {
        // Two 60 × 60 mm patches facing +z, one meshed at 0.25 mm and one at 2 mm, and a
        // 60 × 60 mm wall (facing +x) meshed at 0.25 mm: 58 000 + 900 + 58 000 vertices.
        let (x, y, z) = (Vector::x(), Vector::y(), Vector::z());
        let parts = [
            sheet(Point::origin(), x, y, 241, 0.25),
            sheet(Point::new(100.0, 0.0, 0.0), x, y, 31, 2.0),
            sheet(Point::new(-50.0, 0.0, 0.0), y, z, 241, 0.25),
        ];
        let mut positions = Vec::new();
        let mut areas = Vec::new();
        for part in &parts {
            positions.extend_from_slice(part.positions());
            areas.extend(vertex_area_vectors(part));
        }
        let total_area: f64 = areas.iter().map(|a| a.norm()).sum();
        assert!((total_area - 3.0 * 3600.0).abs() < 1.0, "{total_area}");
        let sample = sample_by_area(&positions, &areas, &z).unwrap();
        let count = |keep: &dyn Fn(&Point) -> bool| sample.iter().filter(|p| keep(p)).count();
        let fine = count(&|p| p.x >= 0.0 && p.x <= 60.0);
        let coarse = count(&|p| p.x >= 100.0);
        let wall = count(&|p| p.x < -10.0);
        // By vertex the fine patch would hold 98 % of the sample and the wall half of it.
        assert!(
            (sample.len() as f64 - MAX_SAMPLE_POINTS as f64).abs() < 10.0,
            "{}",
            sample.len()
        );
        assert!(
            (fine as f64 / coarse as f64 - 1.0).abs() < 0.02,
            "fine {fine}, coarse {coarse}"
        );
        assert_eq!(wall, 0);
    }

    /// A tyre-like cap pressed flat: z = max(0, (x² + y²)/(2R) − δ) above the plate z = 0,
    /// then moved by a rigid transform.
    fn pressed_cap(noise: f64) -> (Vec<Point>, Plane) {
        let radius = 400.0;
        let deflection = 15.0;
        let mut points = grid(120, 2.5, |x, y| {
            ((x * x + y * y) / (2.0 * radius) - deflection).max(0.0)
        });
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let normal = Normal::new(0.0, noise.max(1e-12)).unwrap();
        for p in &mut points {
            if noise > 0.0 {
                p.z += normal.sample(&mut rng);
            }
        }
        let pose = nalgebra::Isometry3::new(
            Vector::new(120.0, -340.0, 910.0),
            Vector::new(0.3, -1.1, 0.4),
        );
        for p in &mut points {
            *p = pose * *p;
        }
        let normal = pose.rotation * Vector::z();
        let plane = Plane {
            normal,
            offset: -normal.dot(&pose.translation.vector),
        };
        (points, plane)
    }

    #[test]
    fn from_coefficients_normalises() {
        let p = Plane::from_coefficients([0.0, 2.0, 0.0, -4.0]).unwrap();
        assert_eq!(p.coefficients(), [0.0, 1.0, 0.0, -2.0]);
        assert!(Plane::from_coefficients([0.0, 0.0, 0.0, 1.0]).is_none());
        assert!(Plane::from_coefficients([f64::NAN, 1.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn least_squares_far_from_origin() {
        let points: Vec<Point> = grid(10, 1.0, |x, y| 0.1 * x - 0.2 * y)
            .into_iter()
            .map(|p| p + Vector::new(1e4, 2e4, 3e4))
            .collect();
        let plane = Plane::fit(&points).unwrap();
        for p in &points {
            assert!(plane.signed_distance(p).abs() < 1e-8);
        }
        let line: Vec<Point> = (0..10).map(|i| Point::new(i as f64, 0.0, 0.0)).collect();
        assert!(Plane::fit(&line).is_none());
    }

    #[test]
    fn finds_the_plate_under_a_pressed_cap() {
        for noise in [0.0, 0.3] {
            let (points, truth) = pressed_cap(noise);
            let fit = fit_contact_plane(&points, None, 2.0, 0.01, None).unwrap();
            let angle = fit.plane.normal.dot(&truth.normal).clamp(-1.0, 1.0).acos();
            assert!(angle < 2e-3, "noise {noise}: normal off by {angle} rad");
            // Offset measured at the contact centre.
            let centre = points
                .iter()
                .min_by(|a, b| {
                    truth
                        .signed_distance(a)
                        .abs()
                        .total_cmp(&truth.signed_distance(b).abs())
                })
                .unwrap();
            let gap = fit.plane.signed_distance(&truth.project(centre));
            assert!(
                gap.abs() < 0.05 + noise * 0.1,
                "noise {noise}: offset {gap}"
            );
            assert!(fit.inliers > 1000);
        }
    }

    #[test]
    fn a_plane_parallel_to_an_axle() {
        // Points on z = 0.1 y: the plane itself contains x; among the planes containing y
        // the best is z = const.
        let points = grid(20, 1.0, |_, y| 0.1 * y);
        let moments = Moments::of(points.iter());
        let along_x = moments.plane_parallel_to(Some(&Vector::x())).unwrap();
        let free = moments.plane().unwrap();
        assert!((along_x.normal.dot(&free.normal).abs() - 1.0).abs() < 1e-12);
        let along_y = moments.plane_parallel_to(Some(&Vector::y())).unwrap();
        assert!(along_y.normal.z.abs() > 1.0 - 1e-12, "{:?}", along_y.normal);

        // The found plate under a noisy cap, with its axle: parallel to it, and on the plate.
        let (points, truth) = pressed_cap(0.3);
        let pose_x = truth.normal.cross(&Vector::z()).normalize();
        let fit = fit_contact_plane(&points, None, 2.0, 0.01, Some(&pose_x)).unwrap();
        assert!(fit.plane.normal.dot(&pose_x).abs() < 1e-12);
        let angle = fit.plane.normal.dot(&truth.normal).clamp(-1.0, 1.0).acos();
        assert!(angle < 2e-3, "normal off by {angle} rad");
    }

    #[test]
    fn refinement_removes_the_lift_off_bias() {
        // Exact data: the band plane is pulled up by the rim of the cap, the refined one is not.
        let (points, truth) = pressed_cap(0.0);
        let band = Moments::of_selected(&points, |p| truth.signed_distance(p).abs() <= 2.0)
            .plane()
            .unwrap()
            .facing(&truth.normal);
        let (refined, _) = refine_to_contact_level(&points, band, 2.0, 0.01, None);
        let origin_gap = |plane: &Plane| {
            let centre = points
                .iter()
                .min_by(|a, b| {
                    truth
                        .signed_distance(a)
                        .total_cmp(&truth.signed_distance(b))
                })
                .unwrap();
            plane.signed_distance(centre)
        };
        assert!(origin_gap(&band).abs() > 0.1, "the band plane is biased");
        assert!(
            origin_gap(&refined).abs() < 1e-4,
            "{}",
            origin_gap(&refined)
        );
    }

    /// A pressed patch, flat on the plate at z = 0, whose rubber lifts off slowly on one side
    /// and steeply on the others (a lug's long flank against its ends, the chevron's
    /// asymmetry): least squares over any window wider than the flat patch's own noise tilts
    /// towards the slow side. The level is found on the patch itself.
    #[test]
    fn a_flat_patch_lifting_off_unevenly_is_found_on_itself() {
        let height = |x: f64, y: f64| {
            let along = if x > 10.0 {
                (x - 10.0).powi(2) / 60.0
            } else if x < -25.0 {
                (x + 25.0).powi(2) / 1200.0
            } else {
                0.0
            };
            let across = (y.abs() - 15.0).max(0.0).powi(2) / 100.0;
            along + across
        };
        let points = grid(240, 0.5, height);
        let fit = fit_contact_plane(&points, None, 2.0, 0.01, None).unwrap();
        let angle = fit.plane.normal.dot(&Vector::z()).clamp(-1.0, 1.0).acos();
        // The rubber within the thin window of the patch's edges (under 0.01 mm above it)
        // tilts it by 5e-5 rad (0.01 mm over 200 mm); the band's level was tilted 9e-3 rad.
        assert!(angle < 1e-4, "normal off by {angle} rad");
        let gap = fit.plane.signed_distance(&Point::origin());
        assert!(gap.abs() < 0.005, "level off by {gap} mm");
    }

    #[test]
    fn given_plane_is_oriented_and_checked() {
        let (points, truth) = pressed_cap(0.0);
        let fit = orient_given_plane(&points, truth.flipped(), 2.0).unwrap();
        assert!((fit.plane.normal - truth.normal).norm() < 1e-12);
        // Cutting through the cap.
        let through = Plane {
            normal: truth.normal,
            offset: truth.offset - 10.0,
        };
        assert!(matches!(
            orient_given_plane(&points, through, 2.0),
            Err(ContactError::TyreOnBothSides { .. })
        ));
        // Far away.
        let far = Plane {
            normal: truth.normal,
            offset: truth.offset + 50.0,
        };
        assert!(matches!(
            orient_given_plane(&points, far, 2.0),
            Err(ContactError::NothingNearPlane { closest_mm, .. }) if (closest_mm - 50.0).abs() < 1e-6
        ));
    }

    #[test]
    fn a_blob_has_no_contact_plane() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let normal = Normal::new(0.0, 50.0).unwrap();
        let points: Vec<Point> = (0..5000)
            .map(|_| {
                Point::new(
                    normal.sample(&mut rng),
                    normal.sample(&mut rng),
                    normal.sample(&mut rng),
                )
            })
            .collect();
        assert!(matches!(
            fit_contact_plane(&points, None, 2.0, 0.01, None),
            Err(ContactError::NoPlaneFound { .. })
        ));
    }
}
