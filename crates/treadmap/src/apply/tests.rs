//! The per-frame chart on analytic surfaces with known nodes.

use super::deformed_chart::{DeformedChart, NodeGrid, NodeOffset, TagAnchor};
use super::polar_profile::PolarProfile;
use super::surface_grid::{SurfaceGrid, SurfaceGridSettings};
use crate::geometry::Point;
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

const SECTION_CENTRE: f64 = 240.0;
const SECTION_RADIUS: f64 = 100.0;
const CROWN: f64 = SECTION_CENTRE + SECTION_RADIUS;

fn torus_point(theta: f64, phi: f64, offset: f64) -> Point {
    let d = SECTION_RADIUS + offset;
    let rho = SECTION_CENTRE + d * phi.cos();
    Point::new(rho * theta.cos(), rho * theta.sin(), d * phi.sin())
}

fn profile() -> PolarProfile {
    let pts: Vec<[f64; 2]> = (0..=440)
        .map(|k| {
            let a = ((k as f64) * 0.5 - 110.0).to_radians();
            [
                SECTION_CENTRE + SECTION_RADIUS * a.cos(),
                SECTION_RADIUS * a.sin(),
            ]
        })
        .collect();
    PolarProfile::from_profile(&pts).unwrap()
}

/// A noisy cloud of the torus over |θ| ≤ 35°, |φ| ≤ 80°, with outliers.
fn cloud(n: usize, sigma: f64, outliers: f64, seed: u64) -> Vec<Point> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    (0..n)
        .map(|_| {
            let theta = rng.random_range(-35f64..35.0).to_radians();
            let phi = rng.random_range(-80f64..80.0).to_radians();
            let mut off = noise.sample(&mut rng);
            if rng.random::<f64>() < outliers {
                off += rng.random_range(3.0..20.0) * if rng.random::<bool>() { 1.0 } else { -1.0 };
            }
            torus_point(theta, phi, off)
        })
        .collect()
}

fn nodes() -> NodeGrid {
    let circumference = 2.0 * PI * CROWN;
    NodeGrid {
        du: 1.0,
        dv: 1.0,
        stations: circumference.round() as usize,
        v_start: -150.0,
        columns: 301,
        circumference,
        neutral_offset: 0.0,
    }
}

/// Tags every 40 mm from θ = −π; their u is the arc length on the crown from tag 0.
fn anchors(range_deg: f64) -> Vec<TagAnchor> {
    (0..)
        .map(|k| (k, -PI + k as f64 * 40.0 / CROWN))
        .take_while(|(_, t)| *t < PI)
        .filter(|(_, t)| t.to_degrees().abs() < range_deg)
        .map(|(k, theta)| TagAnchor {
            id: k as u32,
            u: k as f64 * 40.0,
            theta,
        })
        .collect()
}

/// The nodes themselves, on the liner.
const NO_OFFSET: NodeOffset = NodeOffset {
    by_station: &[],
    constant: Some(0.0),
};

#[test]
fn undeformed_torus_nodes_are_found() {
    let profile = profile();
    let points = cloud(300_000, 0.3, 0.01, 1);
    let mut grid = SurfaceGrid::default();
    let settings = SurfaceGridSettings::default();
    grid.fit(&points, &Isometry3::identity(), &profile, &settings);
    let mut chart = DeformedChart::default();
    let nodes = nodes();
    chart
        .fit(&grid, &profile, &nodes, &anchors(35.0), &|_| 0.0, NO_OFFSET)
        .unwrap();
    let mut worst: f64 = 0.0;
    let mut worst_normal: f64 = 0.0;
    let mut sum_sq = 0.0;
    let mut n = 0usize;
    for (r, &station) in chart.station_index.iter().enumerate() {
        let u = station as f64 * nodes.du;
        let theta = u / CROWN - PI;
        for c in 0..nodes.columns {
            let k = r * nodes.columns + c;
            if !chart.valid[k] {
                continue;
            }
            let v = nodes.v_start + c as f64 * nodes.dv;
            let truth = torus_point(theta, v / SECTION_RADIUS, 0.0);
            let e = (chart.positions[k] - truth).norm();
            let normal = (torus_point(theta, v / SECTION_RADIUS, 1.0) - truth).normalize();
            worst_normal = worst_normal.max(chart.normals[k].angle(&normal));
            worst = worst.max(e);
            sum_sq += e * e;
            n += 1;
        }
    }
    let rms = (sum_sq / n as f64).sqrt();
    assert!(n > 250 * 250, "nodes found: {n}");
    assert!(rms < 0.05, "rms {rms}");
    assert!(worst < 0.3, "worst {worst}");
    eprintln!(
        "undeformed torus: {n} nodes, rms {rms:.4} mm, worst {worst:.4} mm, rejected {}",
        grid.points_rejected
    );
}

#[test]
#[ignore = "timing probe; run with --release --ignored --nocapture"]
fn timing_probe() {
    let profile = profile();
    let points = cloud(300_000, 0.3, 0.01, 1);
    let mut grid = SurfaceGrid::default();
    let settings = SurfaceGridSettings::default();
    let mut chart = DeformedChart::default();
    let nodes = nodes();
    let anchors = anchors(35.0);
    let n: usize = std::env::var("PROBE_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    for _ in 0..n.min(3) {
        grid.fit(&points, &Isometry3::identity(), &profile, &settings);
        chart
            .fit(&grid, &profile, &nodes, &anchors, &|_| 0.0, NO_OFFSET)
            .unwrap();
    }
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        grid.fit(&points, &Isometry3::identity(), &profile, &settings);
    }
    let t1 = std::time::Instant::now();
    for _ in 0..n {
        chart
            .fit(&grid, &profile, &nodes, &anchors, &|_| 0.0, NO_OFFSET)
            .unwrap();
    }
    let t2 = std::time::Instant::now();
    eprintln!(
        "grid {:.2} ms, chart {:.2} ms per frame",
        (t1 - t0).as_secs_f64() * 1e3 / n as f64,
        (t2 - t1).as_secs_f64() * 1e3 / n as f64
    );
}

#[test]
fn surface_refinement_recovers_axle_tilt_despite_a_flattened_patch() {
    use super::register::{SurfaceFitSettings, refine_with_surface};
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    let profile = profile();
    // A torus flattened 30 mm against a plane below the axle (y = −(CROWN − 30)).
    let flat = -(CROWN - 30.0);
    let wheel_points: Vec<Point> = cloud(100_000, 0.3, 0.01, 5)
        .into_iter()
        .map(|p| {
            // View frame has θ = 0 along +x; put the field of view around −y.
            let q = Point::new(p.y, -p.x, p.z);
            if q.y < flat {
                Point::new(q.x, flat, q.z)
            } else {
                q
            }
        })
        .collect();
    let camera_from_wheel = Isometry3::from_parts(
        Translation3::new(120.0, -40.0, 700.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 2.0),
    );
    let camera_points: Vec<Point> = wheel_points.iter().map(|p| camera_from_wheel * p).collect();
    let truth = camera_from_wheel.inverse();
    let nudge = Isometry3::from_parts(
        Translation3::new(0.8, -0.6, 1.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(
            0.2f64.to_radians(),
            -0.15f64.to_radians(),
            0.0,
        )),
    );
    let start = nudge * truth;
    let fit = refine_with_surface(
        &camera_points,
        &start,
        &profile,
        &SurfaceFitSettings::default(),
    );
    assert!(fit.applied, "{fit:?}");
    let error = fit.wheel_from_camera * camera_from_wheel;
    // Only the axle and the lateral offset are refined: the centre's position in the plane
    // stays with the tags (the flattened patch would pull it).
    let axle_error = (error.rotation * Vector3::z()).angle(&Vector3::z());
    let centre_error = error.translation.vector.z.abs();
    // The 1 mm in-plane offset of the start stays (by design) and, with the 8 000 points the
    // refinement samples, costs the axle ~0.02°; the estimate is sensitive to the axle at
    // the 0.3° level.
    assert!(
        axle_error.to_degrees() < 0.05,
        "axle {:.4}°",
        axle_error.to_degrees()
    );
    // A 3 mm lateral offset costs the estimate 0.04 mm RMS; 0.1 mm is noise.
    assert!(centre_error < 0.1, "lateral offset {centre_error:.4} mm");
    eprintln!(
        "surface refinement: axle {:.5}°, lateral offset {:.4} mm, inliers {:.2}, rms {:.3} mm, {} iterations",
        axle_error.to_degrees(),
        centre_error,
        fit.inlier_fraction,
        fit.rms_mm,
        fit.iterations
    );
}
