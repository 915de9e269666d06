//! Analytic tyres for tests: surfaces of revolution about the z axis (wheel frame) with
//! known thickness, meshed with the same angular steps inside and out so that the only
//! discretisation error is the (tiny) chord sag of both.

use crate::geometry::{Point, PointCloud, Tag, TagSet, TriangleMesh, Vector};
use std::f64::consts::{PI, TAU};

/// A profile point (ρ, z) with its unit outward normal (into the rubber) and arc length.
#[derive(Clone, Copy, Debug)]
pub struct ProfilePoint {
    pub rho: f64,
    pub z: f64,
    pub n_rho: f64,
    pub n_z: f64,
    /// Arc length from the crown (z = 0), positive towards +z.
    pub arc: f64,
}

/// A circular profile: centre (centre_rho, 0), radius `a`, from −psi_max to psi_max, `rows`
/// points.
pub fn circle_profile(centre_rho: f64, a: f64, psi_max: f64, rows: usize) -> Vec<ProfilePoint> {
    (0..rows)
        .map(|j| {
            let psi = -psi_max + 2.0 * psi_max * j as f64 / (rows - 1) as f64;
            ProfilePoint {
                rho: centre_rho + a * psi.cos(),
                z: a * psi.sin(),
                n_rho: psi.cos(),
                n_z: psi.sin(),
                arc: a * psi,
            }
        })
        .collect()
}

/// A flat crown of half width `half_width` at radius `crown_rho`, sampled every `step` mm,
/// with quarter-circle shoulders of radius `shoulder` and straight sidewalls of length
/// `wall` going down towards the axle.
pub fn flat_crown_profile(
    crown_rho: f64,
    half_width: f64,
    shoulder: f64,
    wall: f64,
    step: f64,
) -> Vec<ProfilePoint> {
    let mut half = Vec::new();
    let mut arc = 0.0;
    let push = |half: &mut Vec<ProfilePoint>, rho, z, n_rho, n_z, arc| {
        half.push(ProfilePoint {
            rho,
            z,
            n_rho,
            n_z,
            arc,
        })
    };
    let n_flat = (half_width / step).round() as usize;
    for k in 0..n_flat {
        let z = k as f64 * half_width / n_flat as f64;
        push(&mut half, crown_rho, z, 1.0, 0.0, z);
    }
    arc += half_width;
    let n_sh = ((0.5 * PI * shoulder) / step).round() as usize;
    for k in 0..n_sh {
        let a = k as f64 * 0.5 * PI / n_sh as f64;
        push(
            &mut half,
            crown_rho - shoulder + shoulder * a.cos(),
            half_width + shoulder * a.sin(),
            a.cos(),
            a.sin(),
            arc + shoulder * a,
        );
    }
    arc += 0.5 * PI * shoulder;
    let n_wall = (wall / step).round() as usize;
    for k in 0..=n_wall {
        let d = k as f64 * wall / n_wall as f64;
        push(
            &mut half,
            crown_rho - shoulder - d,
            half_width + shoulder,
            0.0,
            1.0,
            arc + d,
        );
    }
    let mut full: Vec<ProfilePoint> = half
        .iter()
        .skip(1)
        .rev()
        .map(|p| ProfilePoint {
            z: -p.z,
            n_z: -p.n_z,
            arc: -p.arc,
            ..*p
        })
        .collect();
    full.extend(half);
    full
}

/// Revolves a profile into a closed-around mesh with `n_around` columns starting at angle
/// `theta0`. Faces face along the profile normal when `facing_out`, against it otherwise.
/// `offset(i, j)` pushes vertex (column i, profile point j) along the profile normal.
pub fn revolve(
    profile: &[ProfilePoint],
    n_around: usize,
    theta0: f64,
    facing_out: bool,
    offset: impl Fn(usize, usize) -> f64,
) -> TriangleMesh {
    let rows = profile.len();
    let mut points = Vec::with_capacity(n_around * rows);
    for i in 0..n_around {
        let t = theta0 + TAU * i as f64 / n_around as f64;
        let (s, c) = t.sin_cos();
        for (j, p) in profile.iter().enumerate() {
            let h = offset(i, j);
            let rho = p.rho + h * p.n_rho;
            points.push(Point::new(rho * c, rho * s, p.z + h * p.n_z));
        }
    }
    let mut faces = Vec::with_capacity(2 * n_around * (rows - 1));
    for i in 0..n_around {
        let i2 = (i + 1) % n_around;
        for j in 0..rows - 1 {
            let a = (i * rows + j) as u32;
            let b = (i2 * rows + j) as u32;
            let c = (i2 * rows + j + 1) as u32;
            let d = (i * rows + j + 1) as u32;
            // (a, b, c) is e_θ × t_profile: the profile normal when the profile runs
            // towards +z on the crown.
            if facing_out {
                faces.push([a, b, c]);
                faces.push([a, c, d]);
            } else {
                faces.push([a, c, b]);
                faces.push([a, d, c]);
            }
        }
    }
    TriangleMesh::new(PointCloud::from_positions(points), faces)
}

/// `count` tags on the circle of radius `radius` in z = 0, ids 0…, counter-clockwise from
/// `theta0`, leaving out `missing`.
pub fn ring_tags(radius: f64, count: u32, theta0: f64, missing: &[u32]) -> TagSet {
    TagSet::new(
        (0..count)
            .filter(|id| !missing.contains(id))
            .map(|id| {
                let a = theta0 + TAU * id as f64 / count as f64;
                Tag {
                    id,
                    centre: Point::new(radius * a.cos(), radius * a.sin(), 0.0),
                    normal: Some(-Vector::new(a.cos(), a.sin(), 0.0)),
                }
            })
            .collect(),
    )
    .expect("distinct ids")
}
