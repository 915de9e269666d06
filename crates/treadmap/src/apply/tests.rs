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
    patch_cloud(n, [35.0, 80.0], sigma, outliers, seed).0
}

/// A noisy cloud of the torus over |θ| ≤ `half_span[0]`°, |φ| ≤ `half_span[1]`°, of which
/// the share `outliers` lies 3–20 mm off it (either way); and how many do.
fn patch_cloud(
    n: usize,
    half_span: [f64; 2],
    sigma: f64,
    outliers: f64,
    seed: u64,
) -> (Vec<Point>, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut outlying = 0;
    let points = (0..n)
        .map(|_| {
            let theta = rng.random_range(-half_span[0]..half_span[0]).to_radians();
            let phi = rng.random_range(-half_span[1]..half_span[1]).to_radians();
            let mut off = noise.sample(&mut rng);
            if rng.random::<f64>() < outliers {
                off += rng.random_range(3.0..20.0) * if rng.random::<bool>() { 1.0 } else { -1.0 };
                outlying += 1;
            }
            torus_point(theta, phi, off)
        })
        .collect();
    (points, outlying)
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

/// The cloud's smoothed surface, default settings, in the frame it is given in.
fn smoothed_surface(points: &[Point], profile: &PolarProfile) -> SurfaceGrid {
    let mut grid = SurfaceGrid::default();
    grid.fit(
        points,
        &Isometry3::identity(),
        profile,
        &SurfaceGridSettings::default(),
    );
    grid
}

/// The nodes themselves, on the liner.
const NO_OFFSET: NodeOffset = NodeOffset {
    by_station: &[],
    constant: Some(0.0),
};

/// The chart of `grid` at `nodes` with the sections turned by `turn`: anchored at the tags
/// over ±35°, the centreline at height 0, the nodes on the liner.
fn chart_of(
    grid: &SurfaceGrid,
    profile: &PolarProfile,
    nodes: &NodeGrid,
    turn: super::SectionTurn,
) -> DeformedChart {
    let mut chart = DeformedChart::default();
    chart.section_turn = turn;
    chart
        .fit(grid, profile, nodes, &anchors(35.0), &|_| 0.0, NO_OFFSET)
        .unwrap();
    chart
}

#[test]
fn undeformed_torus_nodes_are_found() {
    let profile = profile();
    let points = cloud(300_000, 0.3, 0.01, 1);
    let mut grid = SurfaceGrid::default();
    let settings = SurfaceGridSettings::default();
    grid.fit(&points, &Isometry3::identity(), &profile, &settings);
    let nodes = nodes();
    let chart = chart_of(&grid, &profile, &nodes, Default::default());
    let mut worst: f64 = 0.0;
    let mut worst_normal: f64 = 0.0;
    let mut sum_sq = 0.0;
    let mut n = 0usize;
    for (r, &station) in chart.station_index.iter().enumerate() {
        let u = station as f64 * nodes.du;
        let theta = u / CROWN - PI;
        for c in 0..nodes.columns {
            let k = r * nodes.columns + c;
            if !chart.nodes.valid[k] {
                continue;
            }
            let v = nodes.v_start + c as f64 * nodes.dv;
            let truth = torus_point(theta, v / SECTION_RADIUS, 0.0);
            let e = (chart.nodes.inner[k] - truth).norm();
            let normal = (torus_point(theta, v / SECTION_RADIUS, 1.0) - truth).normalize();
            worst_normal = worst_normal.max(chart.nodes.normals[k].angle(&normal));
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
fn outliers_are_cut_point_by_point_however_dense_the_cloud_and_however_many() {
    // 20 points to a 2 mm cell: at 5 % outliers a quarter of the cells hold two or more, and
    // at 15 % the cells' scatter, outliers and all, reads several times the noise. Either
    // way only the outliers go: no cell is emptied, and the surface stays on the torus.
    // (Before, with one cut from the cells as binned, and in it a cell's extremes cut one
    // per side: at 5 % the cells' scatter read 1.9 mm, the cut was 7.7 mm, 1 228 of the
    // 3 091 outliers stayed and the surface lay 0.12 mm RMS off.)
    let profile = profile();
    for (outliers, seed) in [(0.05, 11), (0.15, 12)] {
        let (points, outlying) = patch_cloud(60_000, [10.0, 30.0], 0.3, outliers, seed);
        let grid = smoothed_surface(&points, &profile);
        let shape = grid.shape.unwrap();
        let (mut empty, mut inside, mut sum_sq, mut positions) = (0, 0, 0.0, 0);
        // The cells away from the patch's edge, where every cell has points.
        for r in 2..shape.rows - 2 {
            for c in 2..shape.cols - 2 {
                let k = r * shape.cols + c;
                inside += 1;
                empty += usize::from(grid.count[k] == 0.0);
                if grid.position[k].is_finite() {
                    sum_sq += (grid.position[k] as f64).powi(2);
                    positions += 1;
                }
            }
        }
        let rms = (sum_sq / positions as f64).sqrt();
        let rejected = grid.points_rejected;
        eprintln!(
            "{outliers} outliers: {empty} of {inside} cells empty, {rejected} points cut for \
             {outlying} outliers, surface RMS {rms:.4} mm"
        );
        assert!(empty * 200 < inside, "{empty} of {inside} cells emptied");
        assert!(
            rejected >= outlying && rejected * 100 <= outlying * 102,
            "{rejected} points cut for {outlying} outliers"
        );
        assert!(rms < 0.05, "surface {rms} mm RMS off the torus");
    }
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

/// Round holes in the cloud (glare, a lost subset) on the centreline and off it: the nodes in
/// them are not output, and the nodes beyond them along the same sections are found where
/// they are without the holes.
#[test]
fn holes_in_the_cloud_stay_holes_and_the_surface_beyond_them_is_found() {
    let profile = profile();
    let nodes = nodes();
    // Chart (θ, φ) centres and radii (mm on the surface) of the holes.
    let holes = [
        (5f64.to_radians(), 0.0, 15.0),
        (-12f64.to_radians(), 0.45, 10.0),
    ];
    let in_hole = |p: &Point, margin: f64| {
        let theta = p.y.atan2(p.x);
        let rho = p.x.hypot(p.y) - SECTION_CENTRE;
        let phi = p.z.atan2(rho);
        holes.iter().any(|&(t, f, r)| {
            let along = (theta - t) * (SECTION_CENTRE + SECTION_RADIUS * phi.cos());
            let across = (phi - f) * SECTION_RADIUS;
            along.hypot(across) < r + margin
        })
    };
    let full = cloud(300_000, 0.3, 0.01, 3);
    let holed: Vec<Point> = full.iter().copied().filter(|p| !in_hole(p, 0.0)).collect();
    let settings = SurfaceGridSettings::default();
    let fit = |points: &[Point]| {
        let mut grid = SurfaceGrid::default();
        grid.fit(points, &Isometry3::identity(), &profile, &settings);
        chart_of(&grid, &profile, &nodes, Default::default())
    };
    let (with, without) = (fit(&holed), fit(&full));
    assert_eq!(with.station_index, without.station_index);
    let (mut inside, mut beyond, mut missing, mut unflagged) = (0usize, 0usize, 0usize, 0usize);
    let (mut worst, mut sum_sq, mut worst_normal, mut worst_shift) = (0f64, 0.0, 0f64, 0f64);
    for (r, &station) in with.station_index.iter().enumerate() {
        let theta = station as f64 * nodes.du / CROWN - PI;
        for c in 0..nodes.columns {
            let k = r * nodes.columns + c;
            let v = nodes.v_start + c as f64 * nodes.dv;
            let truth = torus_point(theta, v / SECTION_RADIUS, 0.0);
            // More than the bridging length inside a hole: no surface there.
            if in_hole(&truth, -settings.max_gap_mm) {
                inside += with.nodes.valid[k] as usize;
                continue;
            }
            // The cells the rim cuts have too few points to count as surface.
            if in_hole(&truth, settings.cell_mm) || !without.nodes.valid[k] {
                continue;
            }
            // Nodes of a section that crosses a hole, on the far side of it from the centre.
            let crosses = holes.iter().any(|&(t, f, rad)| {
                let along = (theta - t) * CROWN;
                along.abs() < rad && (v / SECTION_RADIUS).abs() > f.abs() && v * f >= 0.0
            });
            if !crosses {
                continue;
            }
            if !with.nodes.valid[k] {
                missing += 1;
                continue;
            }
            // Flagged where the hole is wider along the section than the gaps the smoothing
            // bridges: its arc length rests on the bridge across the hole.
            let wide = holes.iter().any(|&(t, _, rad)| {
                let along = (theta - t) * CROWN;
                along.abs() < (rad * rad - settings.max_gap_mm.powi(2)).sqrt()
            });
            unflagged += (wide && !with.nodes.beyond_hole[k]) as usize;
            beyond += 1;
            worst_shift = worst_shift.max((with.nodes.inner[k] - without.nodes.inner[k]).norm());
            let e = (with.nodes.inner[k] - truth).norm();
            worst = worst.max(e);
            sum_sq += e * e;
            let normal = (torus_point(theta, v / SECTION_RADIUS, 1.0) - truth).normalize();
            worst_normal = worst_normal.max(with.nodes.normals[k].angle(&normal));
        }
    }
    let rms = (sum_sq / beyond.max(1) as f64).sqrt();
    eprintln!(
        "holes: {inside} nodes inside, {beyond} found beyond ({missing} missing), rms {rms:.4} mm, \
         worst {worst:.4} mm, {worst_shift:.4} mm from the nodes without the holes, normals \
         within {:.3}°",
        worst_normal.to_degrees()
    );
    assert_eq!(inside, 0, "nodes placed inside a hole");
    // A handful of nodes just outside a rim fall in a cell the rim cuts.
    assert!(
        beyond > 5000 && missing * 200 < beyond,
        "{beyond} beyond, {missing} missing"
    );
    // As accurate as the undeformed torus without holes (0.3 mm noise), and where the nodes
    // without the holes are: the arc length carried over the holes did not drift.
    assert!(rms < 0.05 && worst < 0.3, "rms {rms} worst {worst}");
    assert!(worst_shift < 0.15, "moved by the holes: {worst_shift} mm");
    assert!(worst_normal.to_degrees() < 4.0, "normals {worst_normal}");
    // The nodes beyond the holes are flagged, and only those: without holes none is; with
    // them, the flagged ones are the nodes beyond (a few more in the rows that only graze a
    // hole's rim).
    assert_eq!(unflagged, 0, "nodes beyond a hole not flagged");
    assert_eq!(without.nodes_beyond_holes, 0);
    assert_eq!(
        with.nodes_beyond_holes,
        with.nodes
            .beyond_hole
            .iter()
            .zip(&with.nodes.valid)
            .filter(|(b, v)| **b && **v)
            .count()
    );
    assert!(
        with.nodes_beyond_holes >= beyond && with.nodes_beyond_holes < beyond + beyond / 5,
        "{} flagged, {beyond} beyond",
        with.nodes_beyond_holes
    );
}

/// Depth and width of the dent of [`dented_torus_cloud`].
const DENT_MM: f64 = 15.0;
const DENT_WIDTH_RAD: f64 = 0.2;

/// A torus whose section centre is pushed in by a smooth bump round θ = 0 (a loaded patch):
/// its centreline turns against the reference circle, so the sections' turn matters.
fn dented_torus_cloud(n: usize, seed: u64) -> Vec<Point> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let theta: f64 = rng.random_range(-35f64..35.0).to_radians();
            let phi: f64 = rng.random_range(-80f64..80.0).to_radians();
            let centre = SECTION_CENTRE - DENT_MM * (-(theta / DENT_WIDTH_RAD).powi(2)).exp();
            let rho = centre + SECTION_RADIUS * phi.cos();
            Point::new(
                rho * theta.cos(),
                rho * theta.sin(),
                SECTION_RADIUS * phi.sin(),
            )
        })
        .collect()
}

#[test]
fn each_side_of_the_centreline_turns_by_its_own_section_turn() {
    use super::SectionTurn;
    let profile = profile();
    let points = dented_torus_cloud(200_000, 3);
    let grid = smoothed_surface(&points, &profile);
    let nodes = nodes();
    let chart_at = |turn: SectionTurn| chart_of(&grid, &profile, &nodes, turn);
    let turned = chart_at(SectionTurn::uniform(0.6));
    let meridian = chart_at(SectionTurn::default());
    let sides = chart_at(SectionTurn {
        minus_v: 0.6,
        plus_v: 0.0,
    });
    assert_eq!(turned.station_index, sides.station_index);
    assert_eq!(meridian.station_index, sides.station_index);
    // Away from the centreline (where the section's spline runs across both halves) each
    // half is the chart of its own turn, to 1e-4 mm (where the section crosses the
    // centreline's height, which v counts from, is interpolated between samples of both
    // halves: 2e-6 mm); and the turn does move the nodes.
    const CLEAR_OF_CENTRE_MM: f64 = 5.0;
    let (mut compared, mut moved) = ([0usize; 2], 0.0f64);
    for k in 0..sides.nodes.valid.len() {
        let v = nodes.v_start + (k % nodes.columns) as f64 * nodes.dv;
        if !sides.nodes.valid[k] || v.abs() < CLEAR_OF_CENTRE_MM {
            continue;
        }
        let same_as = if v < 0.0 { &turned } else { &meridian };
        assert!(same_as.nodes.valid[k], "node {k} (v {v})");
        let off = (sides.nodes.inner[k] - same_as.nodes.inner[k]).norm();
        assert!(off < 1e-4, "node {k} (v {v}): {off} mm off");
        assert!((sides.nodes.normals[k] - same_as.nodes.normals[k]).norm() < 1e-6);
        compared[usize::from(v > 0.0)] += 1;
        moved = moved.max((turned.nodes.inner[k] - meridian.nodes.inner[k]).norm());
    }
    assert!(compared.iter().all(|&n| n > 10_000), "{compared:?}");
    assert!(
        moved > 1.0,
        "the turn moved the nodes by {moved} mm at most"
    );
}

/// A liner sloping away from the reference profile (a loaded patch's flank, slope 0.24 along
/// u) with a round hole in the cloud on the slope: the normals of the nodes round the hole's
/// rim follow the surface, not the flattened edge a local-constant smoothing leaves there.
#[test]
fn normals_at_the_rim_of_a_hole_on_a_slope_follow_the_surface() {
    const DENT_MM: f64 = 20.0;
    const DENT_WIDTH_MM: f64 = 50.0;
    const HOLE_RADIUS_MM: f64 = 12.0;
    const RIM_BAND_MM: f64 = 4.0;
    /// The hole's φ (rad): off the centreline, inside the cloud's ±80°.
    const HOLE_PHI: f64 = 0.3;
    /// Nodes compared: clear of the view's edges (the cloud spans ±35° in θ, ±80° in φ).
    const MAX_PHI: f64 = 1.2;
    const MAX_THETA: f64 = 0.5;
    let offset = |theta: f64| {
        let s = theta * CROWN / DENT_WIDTH_MM;
        -DENT_MM * (-0.5 * s * s).exp()
    };
    let surface = |theta: f64, phi: f64| torus_point(theta, phi, offset(theta));
    // Steepest at s = one width.
    let (hole_theta, hole_phi) = (DENT_WIDTH_MM / CROWN, HOLE_PHI);
    let from_hole = |theta: f64, phi: f64| {
        let along = (theta - hole_theta) * (SECTION_CENTRE + SECTION_RADIUS * phi.cos());
        let across = (phi - hole_phi) * SECTION_RADIUS;
        along.hypot(across)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let noise = Normal::new(0.0, 0.3).unwrap();
    let points: Vec<Point> = (0..300_000)
        .filter_map(|_| {
            let theta = rng.random_range(-35f64..35.0).to_radians();
            let phi = rng.random_range(-80f64..80.0).to_radians();
            let p = torus_point(theta, phi, offset(theta) + noise.sample(&mut rng));
            (from_hole(theta, phi) > HOLE_RADIUS_MM).then_some(p)
        })
        .collect();
    let profile = profile();
    let grid = smoothed_surface(&points, &profile);
    let chart = chart_of(&grid, &profile, &nodes(), Default::default());
    const STEP_RAD: f64 = 1e-5;
    let (mut rim_angles, mut other_angles) = (Vec::new(), Vec::new());
    for (k, p) in chart.nodes.inner.iter().enumerate() {
        if !chart.nodes.valid[k] {
            continue;
        }
        let theta = p.y.atan2(p.x);
        let phi = p.z.atan2(p.x.hypot(p.y) - SECTION_CENTRE);
        if phi.abs() > MAX_PHI || theta.abs() > MAX_THETA {
            continue;
        }
        let along_u = surface(theta + STEP_RAD, phi) - surface(theta - STEP_RAD, phi);
        let along_v = surface(theta, phi + STEP_RAD) - surface(theta, phi - STEP_RAD);
        let normal = along_u.cross(&along_v).normalize();
        let angle = chart.nodes.normals[k].angle(&normal).to_degrees();
        if from_hole(theta, phi) < HOLE_RADIUS_MM + RIM_BAND_MM {
            rim_angles.push(angle);
        } else {
            other_angles.push(angle);
        }
    }
    let percentile = |angles: &mut Vec<f64>, q: f64| {
        angles.sort_by(f64::total_cmp);
        angles[((angles.len() - 1) as f64 * q) as usize]
    };
    let (rim_median, rim_p95) = (
        percentile(&mut rim_angles, 0.5),
        percentile(&mut rim_angles, 0.95),
    );
    let (other_median, other_p95) = (
        percentile(&mut other_angles, 0.5),
        percentile(&mut other_angles, 0.95),
    );
    eprintln!(
        "rim of a hole on a slope: {} nodes, median {rim_median:.2}°, p95 {rim_p95:.2}°; \
         elsewhere median {other_median:.2}°, p95 {other_p95:.2}°",
        rim_angles.len()
    );
    assert!(
        rim_angles.len() > 200,
        "{} nodes at the rim",
        rim_angles.len()
    );
    // The local-constant smoothing alone: median 2.6°, p95 7.0°.
    assert!(
        rim_median < 1.6 && rim_p95 < 4.5,
        "normals at the rim: median {rim_median:.2}°, p95 {rim_p95:.2}°"
    );
}

/// The dented torus of [`dented_torus_cloud`] as `F(p) = 0` (F a distance near the surface).
fn dented_torus_level(p: &Point) -> f64 {
    let theta = p.y.atan2(p.x);
    let centre = SECTION_CENTRE - DENT_MM * (-(theta / DENT_WIDTH_RAD).powi(2)).exp();
    (p.x.hypot(p.y) - centre).hypot(p.z) - SECTION_RADIUS
}

/// How far `p` is off the dented torus (mm) and how far `normal` is from its normal there
/// (rad).
fn off_dented_torus(p: &Point, normal: &crate::geometry::Vector) -> (f64, f64) {
    const STEP_MM: f64 = 1e-3;
    let d = dented_torus_level(p);
    let gradient = crate::geometry::Vector::from_fn(|axis, _| {
        let mut step = crate::geometry::Vector::zeros();
        step[axis] = STEP_MM;
        (dented_torus_level(&(p + step)) - dented_torus_level(&(p - step))) / (2.0 * STEP_MM)
    });
    (d / gradient.norm(), normal.angle(&gradient))
}

/// The chart found at 2 mm and carried to 1 mm nodes ([`super::fine_nodes`]) against the
/// chart found at the 1 mm nodes themselves, both against the dented torus they were found
/// on (a 15 mm dent, its bends down to ~60 mm radius across θ): as close to the surface and
/// its normals, and all but the nodes within a chart spacing of the view's edge.
#[test]
fn a_chart_carried_to_finer_nodes_is_as_good_as_the_chart_found_at_them() {
    use super::FrameEstimate;
    use super::fine_nodes::FineNodes;
    let profile = profile();
    let points = dented_torus_cloud(200_000, 5);
    let grid = smoothed_surface(&points, &profile);
    let fine = nodes();
    let stations = (fine.circumference / 2.0).ceil() as usize;
    let coarse = NodeGrid {
        du: fine.circumference / stations as f64,
        dv: 2.0,
        stations,
        columns: (fine.columns - 1) / 2 + 1,
        ..fine
    };
    let chart_at = |nodes: &NodeGrid| chart_of(&grid, &profile, nodes, Default::default());
    let at_fine = chart_at(&fine);
    let mut carried = FrameEstimate::default();
    let counts =
        FineNodes::default().carry(&chart_at(&coarse), &coarse, &fine, NO_OFFSET, &mut carried);
    assert_eq!(
        counts.valid,
        carried.nodes.valid.iter().filter(|v| **v).count()
    );
    // RMS distance off the surface and RMS normal error, over the valid nodes.
    let score = |nodes: &super::node_buffers::NodeBuffers| {
        let (mut d2, mut a2, mut n) = (0.0, 0.0, 0usize);
        for k in (0..nodes.len()).filter(|&k| nodes.valid[k]) {
            let (d, a) = off_dented_torus(&nodes.inner[k], &nodes.normals[k]);
            d2 += d * d;
            a2 += a * a;
            n += 1;
        }
        ((d2 / n as f64).sqrt(), (a2 / n as f64).sqrt(), n)
    };
    let (fine_mm, fine_rad, found) = score(&at_fine.nodes);
    let (carried_mm, carried_rad, kept) = score(&carried.nodes);
    eprintln!(
        "found at 1 mm: {found} nodes, {fine_mm:.4} mm, {fine_rad:.2e} rad; \
         carried from 2 mm: {kept} nodes, {carried_mm:.4} mm, {carried_rad:.2e} rad"
    );
    assert!(kept > 98 * found / 100, "{kept} of {found} nodes carried");
    assert!(
        carried_mm < 1.1 * fine_mm + 0.002,
        "{carried_mm} against {fine_mm} mm"
    );
    assert!(
        carried_rad < 1.1 * fine_rad + 1e-4,
        "{carried_rad} against {fine_rad} rad"
    );
}
