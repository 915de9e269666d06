//! The chart on analytic surfaces: a torus-like liner (nodes, normals, arc lengths and tags
//! known in closed form) and the same nodes found again on a noisy partial cloud.

use super::testkit::{circle_profile, revolve, ring_tags};
use super::*;
use crate::frame::{FrameParams, fit_wheel_frame};
use crate::geometry::{Point, TriangleMesh, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::{PI, TAU};

/// Profile circle centre, radius and extent of the test liner (mm, rad).
const CENTRE_RHO: f64 = 300.0;
const LINER_RADIUS: f64 = 120.0;
const PSI_MAX: f64 = 0.7 * PI;
const N_TAGS: u32 = 40;

fn liner(n_around: usize, rows: usize) -> TriangleMesh {
    let profile = circle_profile(CENTRE_RHO, LINER_RADIUS, PSI_MAX, rows);
    revolve(&profile, n_around, 0.0, false, |_, _| 0.0)
}

fn reference_chart(mesh: &TriangleMesh, params: ChartParams) -> Chart {
    let tags = ring_tags(CENTRE_RHO + LINER_RADIUS, N_TAGS, 0.01, &[5]);
    let frame = fit_wheel_frame(&tags, &FrameParams::default()).unwrap();
    // The tags are already in the wheel frame up to a turn about z: put the mesh there.
    let mut wheel = mesh.clone();
    wheel.vertices.transform(&frame.wheel_from_scanner);
    ChartFitter::new(params)
        .fit_reference(ChartSurface::Mesh(&wheel), &frame)
        .unwrap()
}

/// The fine liner's reference chart, built once for the tests that need it.
fn fine_liner_chart() -> &'static Chart {
    static CHART: std::sync::OnceLock<Chart> = std::sync::OnceLock::new();
    CHART.get_or_init(|| reference_chart(&liner(720, 450), ChartParams::for_reference_mesh()))
}

#[test]
fn torus_chart_nodes_lie_at_their_arc_lengths() {
    let chart = fine_liner_chart();
    let g = chart.grid;
    // Circumference of the crown polygon, 1 mm columns.
    let polygon = 720.0 * 2.0 * (CENTRE_RHO + LINER_RADIUS) * (PI / 720.0).sin();
    assert!(
        (g.circumference - polygon).abs() < 0.05,
        "{g:?} vs {polygon}"
    );
    assert!((g.du - 1.0).abs() < 1e-3);
    let v_max = LINER_RADIUS * PSI_MAX;
    assert!(
        g.v_first <= -v_max + 1.0 && g.v(g.n_v - 1) >= v_max - 1.0,
        "{g:?}"
    );
    let mut worst_position = 0.0f64;
    let mut worst_normal = 0.0f64;
    let mut valid = 0;
    for j in 0..g.n_v {
        let v = g.v(j);
        if v.abs() > v_max - 2.0 {
            continue;
        }
        let psi = v / LINER_RADIUS;
        for i in (0..g.n_u).step_by(7) {
            let k = g.index(i, j);
            assert_eq!(chart.nodes.status[k], NodeStatus::Valid, "node {i},{j}");
            valid += 1;
            let p = chart.nodes.positions[k];
            let theta = p.y.atan2(p.x);
            let expected_rho = CENTRE_RHO + LINER_RADIUS * psi.cos();
            let expected = Point::new(
                expected_rho * theta.cos(),
                expected_rho * theta.sin(),
                LINER_RADIUS * psi.sin(),
            );
            worst_position = worst_position.max((p - expected).norm());
            let n_true = Vector::new(psi.cos() * theta.cos(), psi.cos() * theta.sin(), psi.sin());
            worst_normal = worst_normal.max(chart.nodes.normals[k].angle(&n_true));
        }
    }
    assert!(valid > 1000);
    // Chord sag of the 2.6 mm facets around and 0.6 mm rows across is ≈ 3e-3 mm.
    assert!(worst_position < 5e-3, "position {worst_position}");
    assert!(worst_normal < 5e-3, "normal {worst_normal}");
    // Tags: evenly spaced in u from the lowest id, on the centreline.
    for t in &chart.tags {
        let expected_u = g.circumference * t.id as f64 / N_TAGS as f64;
        assert!((t.u - expected_u).abs() < 0.05, "{t:?} vs {expected_u}");
        assert!(t.v.abs() < 1e-3 && t.normal_offset_mm.abs() < 5e-3, "{t:?}");
    }
    assert_eq!(chart.tags.len(), N_TAGS as usize - 1);
}

#[test]
fn normals_of_a_noisy_scan_are_as_smooth_across_the_sections_as_along_them() {
    // A liner scanned with 0.2 mm noise on every vertex, fitted with 6 mm section smoothing
    // (what bake's noise-adaptive smoothing picks for such a scan). Each section is fitted on
    // its own, so the normal's tilt along u comes from how the sections' noise differs from
    // column to column, and its tilt along v from the section fit alone.
    const NOISE_MM: f64 = 0.2;
    let (n_around, rows) = (1600, 360);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, NOISE_MM).unwrap();
    let offsets: Vec<f64> = (0..n_around * rows)
        .map(|_| noise.sample(&mut rng))
        .collect();
    let profile = circle_profile(CENTRE_RHO, LINER_RADIUS, PSI_MAX, rows);
    let mesh = revolve(&profile, n_around, 0.0, false, |i, j| offsets[i * rows + j]);
    let mut params = ChartParams::for_reference_mesh();
    params.section.smoothing_mm = 6.0;
    let chart = reference_chart(&mesh, params);
    let g = chart.grid;
    assert_eq!(g.u_tangent_reach(6.0), 12);
    let (mut along_u, mut along_v, mut count) = (0.0, 0.0, 0usize);
    for j in 0..g.n_v {
        let psi = g.v(j) / LINER_RADIUS;
        if psi.abs() > 0.6 * PI {
            continue;
        }
        for i in 0..g.n_u {
            let k = g.index(i, j);
            if chart.nodes.status[k] != NodeStatus::Valid {
                continue;
            }
            let p = chart.nodes.positions[k];
            let theta = p.y.atan2(p.x);
            let e_theta = Vector::new(-theta.sin(), theta.cos(), 0.0);
            let e_psi = Vector::new(
                -psi.sin() * theta.cos(),
                -psi.sin() * theta.sin(),
                psi.cos(),
            );
            let n = chart.nodes.normals[k];
            along_u += n.dot(&e_theta).powi(2);
            along_v += n.dot(&e_psi).powi(2);
            count += 1;
        }
    }
    let (along_u, along_v) = (
        (along_u / count as f64).sqrt(),
        (along_v / count as f64).sqrt(),
    );
    // Measured: along v 3.7 mrad; along u 33 / 12 / 5.8 / 2.9 mrad from the tangent over
    // the next 1 / 3 / 6 / 12 columns (the sections' noise differs from column to column,
    // so the tilt falls as 1/reach). A 30 mm ray slides along a lug wall by 30 times that.
    assert!(count > 100_000, "{count} nodes");
    assert!(
        along_u < along_v && along_u < 4e-3,
        "normal tilt along u {along_u:.2e} rad, along v {along_v:.2e} rad"
    );
}

#[test]
fn in_plane_normals_and_neutral_offset() {
    let mesh = liner(360, 500);
    let mut params = ChartParams::for_reference_mesh();
    params.normal_mode = NormalMode::InPlane;
    params.neutral_offset_mm = 5.0;
    params.du = 2.0;
    let chart = reference_chart(&mesh, params);
    let g = chart.grid;
    // The centreline is measured 5 mm outside: circumference of the offset circle.
    let expected = TAU * (CENTRE_RHO + LINER_RADIUS + 5.0);
    assert!(
        (g.circumference - expected).abs() < 0.5,
        "{}",
        g.circumference
    );
    // v is arc length on the offset circle: ψ = v / (a + C).
    for j in (0..g.n_v).step_by(25) {
        let psi = g.v(j) / (LINER_RADIUS + 5.0);
        if psi.abs() > PSI_MAX - 0.02 {
            continue;
        }
        let p = chart.nodes.positions[g.index(0, j)];
        assert!((p.z - LINER_RADIUS * psi.sin()).abs() < 0.02, "{j}: {p}");
    }
}

/// Samples the true torus over `theta_range` with noise, outliers and a hole.
fn noisy_patch(seed: u64, theta_range: (f64, f64), sigma: f64) -> Vec<Point> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut points = Vec::new();
    let n = 120_000;
    while points.len() < n {
        let theta = rng.random_range(theta_range.0..theta_range.1);
        let psi = rng.random_range(-0.45 * PI..0.45 * PI);
        // A 20 mm hole in the middle of the patch.
        let (u, v) = (theta * (CENTRE_RHO + LINER_RADIUS), psi * LINER_RADIUS);
        if (u - 40.0).hypot(v - 30.0) < 10.0 {
            continue;
        }
        let h = if rng.random::<f64>() < 0.01 {
            rng.random_range(-30.0..30.0)
        } else {
            noise.sample(&mut rng)
        };
        let rho = CENTRE_RHO + (LINER_RADIUS + h) * psi.cos();
        points.push(Point::new(
            rho * theta.cos(),
            rho * theta.sin(),
            (LINER_RADIUS + h) * psi.sin(),
        ));
    }
    points
}

#[test]
fn the_same_nodes_are_found_on_a_noisy_partial_cloud() {
    let reference = fine_liner_chart();
    // A patch of ±0.25 rad round the tag at id 0 (θ ≈ 0 in the wheel frame).
    let cloud = noisy_patch(3, (-0.25, 0.25), 0.3);
    let anchors: Vec<TagAnchor> = reference
        .tags
        .iter()
        .filter_map(|t| {
            // Tag `id` sits at angle id·2π/N in the wheel frame (id 0 on +x).
            let theta = (TAU * t.id as f64 / N_TAGS as f64 + PI).rem_euclid(TAU) - PI;
            let r = CENTRE_RHO + LINER_RADIUS;
            (theta.abs() < 0.2).then(|| TagAnchor {
                id: t.id,
                u: t.u,
                v: t.v,
                position: Point::new(r * theta.cos(), r * theta.sin(), 0.0),
            })
        })
        .collect();
    assert!(anchors.len() >= 3, "{anchors:?}");
    let fitter = ChartFitter::new(ChartParams::for_noisy_cloud());
    let mut nodes = ChartNodes::default();
    let summary = fitter
        .fit_nodes(
            ChartSurface::Cloud(&cloud),
            &reference.grid,
            reference.pole,
            &anchors,
            &mut nodes,
        )
        .unwrap();
    assert!(summary.columns > 180, "{summary:?}");
    let g = reference.grid;
    let (mut sum, mut count, mut worst) = (0.0, 0usize, 0.0f64);
    let mut hole_nodes = 0;
    for j in 0..g.n_v {
        for i in 0..g.n_u {
            let k = g.index(i, j);
            if !nodes.status[k].has_surface() {
                continue;
            }
            let (u, v) = (g.u(i), g.v(j));
            let u = if u > g.circumference / 2.0 {
                u - g.circumference
            } else {
                u
            };
            if (u - 40.0).hypot(v - 30.0) < 8.0 {
                hole_nodes += 1;
            }
            let d = (nodes.positions[k] - reference.nodes.positions[k]).norm();
            sum += d * d;
            count += 1;
            worst = worst.max(d);
        }
    }
    let rms = (sum / count as f64).sqrt();
    eprintln!(
        "noisy patch: {count} nodes, position RMS {rms:.4} mm, worst {worst:.4} mm vs the reference nodes; {summary:?}"
    );
    assert!(count > 30_000, "{count} nodes");
    assert!(rms < 0.15 && worst < 1.0, "rms {rms}, worst {worst}");
    assert_eq!(hole_nodes, 0, "the 20 mm hole must stay a hole");
}
