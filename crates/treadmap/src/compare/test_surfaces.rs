//! Tyre-like test surfaces for the compare tests: a torus patch with chevron lugs (so that no
//! motion slides it onto itself), random samples of it, and a hole cut into it.

use crate::geometry::{Point, PointCloud, TriangleMesh, Vector};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Centreline radius of the tyre torus (mm).
const MAJOR_RADIUS: f64 = 400.0;
/// Radius of the torus cross-section (mm).
const MINOR_RADIUS: f64 = 140.0;
const LUG_HEIGHT: f64 = 12.0;
const LUG_PITCH: f64 = 60.0;
/// Fraction of a pitch that is lug.
const LUG_DUTY: f64 = 0.4;
/// Width of the drafted lug wall (mm).
const WALL_WIDTH: f64 = 4.0;

/// Lug height at arc lengths `s_around` (circumferential) and `s_across` (lateral).
fn lug_height(s_around: f64, s_across: f64) -> f64 {
    let x = s_around + 0.6 * s_across.abs();
    let g = (x / LUG_PITCH).rem_euclid(1.0);
    let inside = if g < LUG_DUTY {
        g.min(LUG_DUTY - g)
    } else {
        -(g - LUG_DUTY).min(1.0 - g)
    } * LUG_PITCH;
    LUG_HEIGHT * ((inside + 0.5 * WALL_WIDTH) / WALL_WIDTH).clamp(0.0, 1.0)
}

/// The bottom of a lugged tyre (around −y), about 380 × 170 mm, as a grid mesh with roughly
/// `spacing` mm between vertices, wound so that normals point out of the tyre.
pub fn lugged_patch(spacing: f64) -> TriangleMesh {
    let (theta0, theta1) = (
        -std::f64::consts::FRAC_PI_2 - 0.35,
        -std::f64::consts::FRAC_PI_2 + 0.35,
    );
    let (phi0, phi1) = (-0.6, 0.6);
    let n_theta = ((theta1 - theta0) * (MAJOR_RADIUS + MINOR_RADIUS) / spacing).ceil() as usize;
    let n_phi = ((phi1 - phi0) * MINOR_RADIUS / spacing).ceil() as usize;
    let mut positions = Vec::with_capacity((n_theta + 1) * (n_phi + 1));
    for i in 0..=n_theta {
        let theta = theta0 + (theta1 - theta0) * i as f64 / n_theta as f64;
        for j in 0..=n_phi {
            let phi = phi0 + (phi1 - phi0) * j as f64 / n_phi as f64;
            let normal = Vector::new(phi.cos() * theta.cos(), phi.cos() * theta.sin(), phi.sin());
            let centre = Point::new(MAJOR_RADIUS * theta.cos(), MAJOR_RADIUS * theta.sin(), 0.0);
            let h = lug_height(
                (theta - theta0) * (MAJOR_RADIUS + MINOR_RADIUS),
                phi * MINOR_RADIUS,
            );
            positions.push(centre + normal * (MINOR_RADIUS + h));
        }
    }
    let id = |i: usize, j: usize| (i * (n_phi + 1) + j) as u32;
    let mut faces = Vec::with_capacity(2 * n_theta * n_phi);
    for i in 0..n_theta {
        for j in 0..n_phi {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    TriangleMesh::new(PointCloud::from_positions(positions), faces)
}

/// `n` points uniformly distributed over the surface of `mesh`.
pub fn sample_surface(mesh: &TriangleMesh, n: usize, rng: &mut ChaCha8Rng) -> Vec<Point> {
    let mut cumulative = Vec::with_capacity(mesh.faces.len());
    let mut total = 0.0;
    for f in 0..mesh.faces.len() {
        total += mesh.face_area_vector(f).norm();
        cumulative.push(total);
    }
    (0..n)
        .map(|_| {
            let pick = rng.random_range(0.0..total);
            let f = cumulative
                .partition_point(|&c| c < pick)
                .min(mesh.faces.len() - 1);
            let [a, b, c] = mesh.triangle(f);
            let (mut s, mut t) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
            if s + t > 1.0 {
                (s, t) = (1.0 - s, 1.0 - t);
            }
            a + (b - a) * s + (c - a) * t
        })
        .collect()
}

/// `mesh` without a `fraction` of its faces: a rectangle-like hole in the middle, as the
/// obstacle hides the middle of a contact patch from an outside scanner.
pub fn cut_hole(mesh: &TriangleMesh, fraction: f64) -> TriangleMesh {
    let bounds = mesh.vertices.bounds().expect("mesh has vertices");
    let centre = bounds.centre();
    let size = bounds.size();
    let centroid = |f: usize| {
        let [a, b, c] = mesh.triangle(f);
        Point::from((a.coords + b.coords + c.coords) / 3.0)
    };
    // Chebyshev distance from the centre in the x–z extent: its lowest `fraction` is a box.
    let rank = |f: usize| {
        let p = centroid(f);
        ((p.x - centre.x) / size[0])
            .abs()
            .max(((p.z - centre.z) / size[2]).abs())
    };
    let mut ranks: Vec<f64> = (0..mesh.faces.len()).map(rank).collect();
    let cut = ((mesh.faces.len() as f64 * fraction) as usize).min(mesh.faces.len() - 1);
    let (_, threshold, _) = ranks.select_nth_unstable_by(cut, f64::total_cmp);
    let threshold = *threshold;
    let faces = (0..mesh.faces.len())
        .filter(|&f| rank(f) >= threshold)
        .map(|f| mesh.faces[f])
        .collect();
    TriangleMesh::new(mesh.vertices.clone(), faces)
}
