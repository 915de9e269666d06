//! `treadmap compare` end to end on generated tyre-like surfaces: known signed offsets, ICP
//! recovery of a known misalignment, bad input, and a cross-check against CloudCompare's C2M.

mod common;

use common::{assert_clean_failure, treadmap};
use nalgebra::{Isometry3, Matrix4, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;
use std::path::Path;
use treadmap::{Point, PointCloud, ScalarField, ScalarType, TriangleMesh, Vector};
use treadmap_io::WriteOptions;

const MAJOR_RADIUS: f64 = 400.0;
const MINOR_RADIUS: f64 = 140.0;
/// Half-extent of the patch around the bottom of the tyre (rad).
const THETA_HALF: f64 = 0.3;
const PHI_HALF: f64 = 0.55;

/// The tyre surface at (θ, φ), with chevron lugs when asked, and its analytic outward normal
/// (of the torus; on lug walls the true normal differs).
fn tyre_point(theta: f64, phi: f64, lugs: bool) -> (Point, Vector) {
    let normal = Vector::new(phi.cos() * theta.cos(), phi.cos() * theta.sin(), phi.sin());
    let centre = Point::new(MAJOR_RADIUS * theta.cos(), MAJOR_RADIUS * theta.sin(), 0.0);
    let h = if lugs {
        let x =
            (theta + FRAC_PI_2) * (MAJOR_RADIUS + MINOR_RADIUS) + 0.7 * (phi * MINOR_RADIUS).abs();
        let g = (x / 50.0).rem_euclid(1.0);
        let inside = if g < 0.45 {
            g.min(0.45 - g)
        } else {
            -(g - 0.45).min(1.0 - g)
        } * 50.0;
        10.0 * ((inside + 2.0) / 4.0).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (centre + normal * (MINOR_RADIUS + h), normal)
}

/// Chart coordinates (mm) of (θ, φ): arc length around at the crown, across the section.
fn chart(theta: f64, phi: f64) -> (f64, f64) {
    (
        (theta + FRAC_PI_2 + THETA_HALF) * (MAJOR_RADIUS + MINOR_RADIUS),
        phi * MINOR_RADIUS,
    )
}

/// A grid mesh over θ ∈ ±`theta_half`, φ ∈ ±`phi_half` about the bottom (−y), spaced about
/// `spacing` mm and shifted by `phase` cells, each vertex moved `offset(u, v)` mm along the
/// torus normal; with `u`, `v` fields when `with_chart`.
fn tyre_grid(
    spacing: f64,
    phase: f64,
    (theta_half, phi_half): (f64, f64),
    lugs: bool,
    offset: &dyn Fn(f64, f64) -> f64,
    with_chart: bool,
) -> TriangleMesh {
    let n_theta = (2.0 * theta_half * (MAJOR_RADIUS + MINOR_RADIUS) / spacing).ceil() as usize;
    let n_phi = (2.0 * phi_half * MINOR_RADIUS / spacing).ceil() as usize;
    let (mut positions, mut us, mut vs) = (vec![], vec![], vec![]);
    for i in 0..=n_theta {
        let theta = -FRAC_PI_2 - theta_half
            + 2.0 * theta_half * (i as f64 + phase) / (n_theta as f64 + 1.0);
        for j in 0..=n_phi {
            let phi = -phi_half + 2.0 * phi_half * (j as f64 + phase) / (n_phi as f64 + 1.0);
            let (p, n) = tyre_point(theta, phi, lugs);
            let (u, v) = chart(theta, phi);
            positions.push(p + n * offset(u, v));
            us.push(u);
            vs.push(v);
        }
    }
    let id = |i: usize, j: usize| (i * (n_phi + 1) + j) as u32;
    let mut faces = vec![];
    for i in 0..n_theta {
        for j in 0..n_phi {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let mut cloud = PointCloud::from_positions(positions);
    if with_chart {
        cloud.set_field(ScalarField::new("u", ScalarType::F32, us));
        cloud.set_field(ScalarField::new("v", ScalarType::F32, vs));
    }
    TriangleMesh::new(cloud, faces)
}

/// The middle `fraction` of the faces (a box in u and z) removed, as the obstacle hides it.
fn cut_hole(mesh: &TriangleMesh, fraction: f64) -> TriangleMesh {
    let b = mesh.vertices.bounds().unwrap();
    let (c, s) = (b.centre(), b.size());
    let rank = |f: &[u32; 3]| {
        let p = f.iter().fold(Vector::zeros(), |a, &i| {
            a + mesh.positions()[i as usize].coords
        }) / 3.0;
        ((p.x - c.x) / s[0]).abs().max(((p.z - c.z) / s[2]).abs())
    };
    let mut ranks: Vec<f64> = mesh.faces.iter().map(rank).collect();
    let k = (mesh.faces.len() as f64 * fraction) as usize;
    let threshold = *ranks.select_nth_unstable_by(k, f64::total_cmp).1;
    let faces = mesh
        .faces
        .iter()
        .filter(|f| rank(f) >= threshold)
        .copied()
        .collect();
    TriangleMesh::new(mesh.vertices.clone(), faces)
}

fn write(dir: &Path, name: &str, mesh: &TriangleMesh) {
    let options = WriteOptions {
        position_type: ScalarType::F32,
        ..WriteOptions::default()
    };
    treadmap_io::write_scan(&dir.join(name), mesh, &options).unwrap();
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn transform_from_json(value: &serde_json::Value) -> Matrix4<f64> {
    Matrix4::from_fn(|r, c| value[r][c].as_f64().unwrap())
}

/// The estimate's rows of file order, re-read from the written `--out` PLY.
fn distances_of(path: &Path) -> (TriangleMesh, Vec<f64>) {
    let scan = treadmap_io::read_scan(path).unwrap();
    let d = scan
        .mesh
        .vertices
        .field("signed_distance_mm")
        .expect("distance field")
        .values
        .clone();
    (scan.mesh, d)
}

fn keep(dir: &Path, names: &[&str]) {
    if let Some(keep) = std::env::var_os(treadmap_io::image::KEEP_PICTURES_ENV) {
        let keep = Path::new(&keep);
        let _ = std::fs::create_dir_all(keep);
        for n in names {
            let _ = std::fs::copy(dir.join(n), keep.join(format!("compare_{n}")));
        }
    }
}

/// Offsets of +0.8 mm on one side of the centreline and −0.6 mm on the other, with a hole in
/// the measured surface and an estimate reaching past its rim: the distances come back with
/// their sign, the hole and the overhang are excluded as on the mesh boundary.
#[test]
fn known_offsets_come_back_signed_and_holes_are_excluded() {
    let dir = tempfile::tempdir().unwrap();
    let measured = cut_hole(
        &tyre_grid(1.5, 0.0, (THETA_HALF, PHI_HALF), false, &|_, _| 0.0, false),
        0.3,
    );
    let offset = |_: f64, v: f64| if v > 0.0 { 0.8 } else { -0.6 };
    let estimate = tyre_grid(
        3.0,
        0.37,
        (THETA_HALF * 0.9, PHI_HALF + 0.04),
        false,
        &offset,
        true,
    );
    write(dir.path(), "measured.ply", &measured);
    write(dir.path(), "estimate.ply", &estimate);
    let out = compare(
        dir.path(),
        &[
            "--align",
            "none",
            "--out",
            "dist.ply",
            "--image",
            "heat.png",
            "--histogram",
            "hist.png",
        ],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.contains("compared"), "{}", out.stdout);
    keep(dir.path(), &["heat.png", "hist.png"]);

    let report = read_json(&dir.path().join("r.json"));
    let n = estimate.vertices.len();
    assert_eq!(report["n_points"], n);
    let compared = report["n_compared"].as_u64().unwrap() as usize;
    let excluded = report["n_excluded"].as_u64().unwrap() as usize;
    assert_eq!(compared + excluded, n);
    // Over the middle of the hole there is no surface within 10 mm; towards its rim and past
    // the outer rim the closest point is on the boundary.
    let beyond = report["excluded"]["beyond_max_distance"].as_u64().unwrap() as usize;
    let boundary = report["excluded"]["on_mesh_boundary"].as_u64().unwrap() as usize;
    assert_eq!(beyond + boundary, excluded);
    assert!(beyond > 0 && boundary > 0);
    assert!(report.get("icp").is_none());
    assert_eq!(report["within_mm"], 2.5);
    assert_eq!(report["fraction_within"], 1.0);
    assert!((report["max_abs_mm"].as_f64().unwrap() - 0.8).abs() < 0.01);
    for key in [
        "mean_mm",
        "std_mm",
        "rms_mm",
        "mean_abs_mm",
        "median_abs_mm",
        "p95_abs_mm",
    ] {
        assert!(report[key].is_number(), "{key}");
    }
    let counts: u64 = report["histogram"]["counts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap())
        .sum();
    assert_eq!(counts as usize, compared);

    // The PLY: same vertices and faces, the distance where compared, NaN and grey elsewhere.
    let (written, d) = distances_of(&dir.path().join("dist.ply"));
    assert_eq!(written.vertices.len(), n);
    assert_eq!(written.faces, estimate.faces);
    let field = |name: &str| written.vertices.field(name).unwrap().values.clone();
    // The same values under the names CloudCompare and MeshLab load as scalars.
    for alias in ["scalar_signed_distance_mm", "quality"] {
        let a = field(alias);
        assert!(
            a.iter()
                .zip(&d)
                .all(|(x, y)| x == y || (x.is_nan() && y.is_nan())),
            "{alias}"
        );
    }
    let (red, blue) = (field("red"), field("blue"));
    let (u, v) = (field("u"), field("v"));
    let (mut in_hole, mut past_rim) = (0, 0);
    for i in 0..n {
        if d[i].is_nan() {
            assert_eq!((red[i], blue[i]), (160.0, 160.0));
            if v[i].abs() > PHI_HALF * MINOR_RADIUS {
                past_rim += 1;
            } else {
                in_hole += 1;
            }
            continue;
        }
        let want = offset(u[i], v[i]);
        assert!(
            (d[i] - want).abs() < 0.01,
            "vertex {i} at v {}: {} vs {want}",
            v[i],
            d[i]
        );
        // Positive is red, negative is blue.
        assert_eq!(red[i] > blue[i], d[i] > 0.0);
    }
    assert!(
        past_rim > 100 && in_hole > 1000,
        "{past_rim} past the rim, {in_hole} over the hole"
    );

    for picture in ["heat.png", "hist.png"] {
        let bytes = std::fs::read(dir.path().join(picture)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{picture}");
    }
}

/// The ICP case through the binary: a lugged patch with 30 % of the measured surface
/// removed and a random misalignment of up to 2° and 10 mm, recovered to ≤ 0.01° and
/// ≤ 0.05 mm at every point.
#[test]
fn icp_recovers_a_random_misalignment() {
    let dir = tempfile::tempdir().unwrap();
    let full = tyre_grid(1.5, 0.0, (THETA_HALF, PHI_HALF), true, &|_, _| 0.0, false);
    let measured = cut_hole(&full, 0.3);
    let truth = tyre_grid(
        2.5,
        0.41,
        (THETA_HALF * 0.95, PHI_HALF * 0.95),
        true,
        &|_, _| 0.0,
        true,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let centre = truth.vertices.bounds().unwrap().centre();
    let axis = Vector::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let shift = Vector::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let estimate_from_measured = Translation3::from(centre.coords + shift.normalize() * 9.0)
        * UnitQuaternion::from_scaled_axis(axis.normalize() * 1.8f64.to_radians())
        * Translation3::from(-centre.coords);
    let mut estimate = truth.clone();
    estimate.vertices.transform(&estimate_from_measured);
    write(dir.path(), "measured.ply", &measured);
    write(dir.path(), "estimate.ply", &estimate);
    let out = compare(
        dir.path(),
        &[
            "--out",
            "d.ply",
            "--image",
            "lugs.png",
            "--histogram",
            "lugs_hist.png",
        ],
    );
    keep(dir.path(), &["lugs.png", "lugs_hist.png"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.contains("icp:"), "{}", out.stdout);
    let report = read_json(&dir.path().join("r.json"));
    let icp = &report["icp"];
    assert_eq!(icp["converged"], true, "{icp}");
    assert!(icp["iterations"].as_u64().unwrap() >= 2);
    // Not zero: the estimate's vertices lie on the analytic lug walls, the measured mesh cuts
    // the wall creases with chords.
    assert!(icp["rms_mm"].as_f64().unwrap() < 0.2, "{icp}");
    let found = transform_from_json(&icp["transform"]);
    let error = found * estimate_from_measured.to_homogeneous();
    let error = Isometry3::from_parts(
        Translation3::new(error[(0, 3)], error[(1, 3)], error[(2, 3)]),
        UnitQuaternion::from_matrix(&error.fixed_view::<3, 3>(0, 0).into_owned()),
    );
    let angle = error.rotation.angle().to_degrees();
    let worst = truth
        .positions()
        .iter()
        .map(|p| (error * p - p).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "icp through the binary: rotation error {angle:.2e}°, worst point {worst:.2e} mm, {icp}"
    );
    assert!(angle <= 0.01, "rotation error {angle}°");
    assert!(worst <= 0.05, "worst point error {worst} mm");
    // The written estimate is in the measured frame: on the surface.
    let (written, _) = distances_of(&dir.path().join("d.ply"));
    assert!(report["median_abs_mm"].as_f64().unwrap() < 0.01, "{report}");
    assert!(report["max_abs_mm"].as_f64().unwrap() < 1.5, "{report}");
    assert!((written.positions()[0] - truth.positions()[0]).norm() < 0.05);
    assert!(
        report["warnings"].as_array().unwrap().is_empty(),
        "{}",
        report["warnings"]
    );
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn small_case(dir: &Path) {
    let measured = tyre_grid(4.0, 0.0, (0.1, 0.3), true, &|_, _| 0.0, false);
    let estimate = tyre_grid(6.0, 0.3, (0.09, 0.28), true, &|_, _| 0.2, false);
    write(dir, "measured.ply", &measured);
    write(dir, "estimate.ply", &estimate);
}

fn compare_fails(dir: &Path, extra: &[&str], file: &str, needle: &str) {
    let before = files_in(dir);
    let out = compare(dir, extra);
    assert_clean_failure(&out, file, needle);
    assert_eq!(files_in(dir), before, "no output is left behind");
}

/// `compare` of `estimate.ply` with `measured.ply`, reporting to `json`.
fn compare_args(json: &str) -> Vec<&str> {
    vec![
        "compare",
        "--estimate",
        "estimate.ply",
        "--measured",
        "measured.ply",
        "--json",
        json,
    ]
}

/// Runs `compare` on `estimate.ply` and `measured.ply` in `dir`, reporting to `r.json`.
fn compare(dir: &Path, extra: &[&str]) -> common::Output {
    let mut args = compare_args("r.json");
    args.extend_from_slice(extra);
    treadmap(&args, dir)
}

#[test]
fn the_report_is_the_same_to_the_bit_on_one_thread_or_three() {
    // The ICP's normal equations and the statistics are summed chunk by chunk in a fixed
    // order, so the report does not depend on which thread summed what.
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    let reports = common::stdout_on_threads(&compare_args("-"), dir.path(), &["1", "3", "3"]);
    assert_eq!(reports[0], reports[1]);
    assert_eq!(reports[1], reports[2]);
}

#[test]
fn empty_estimate_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    write(dir.path(), "estimate.ply", &TriangleMesh::default());
    compare_fails(dir.path(), &[], "estimate.ply", "no points");
}

/// A measured outside from a camera is an organized mesh: its unmatched pixels (NaN vertices)
/// and the faces that use them are left out, with a warning, and the report is the one of
/// the mesh without them.
#[test]
fn the_measured_surface_s_unmatched_pixels_are_left_out() {
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    let measured = tyre_grid(4.0, 0.0, (0.1, 0.3), true, &|_, _| 0.0, false);
    // An unmatched pixel before every fifth vertex, and a face from each to the two vertices
    // before it.
    let unmatched = Point::new(f64::NAN, f64::NAN, f64::NAN);
    let mut positions = Vec::new();
    let mut new_index = Vec::new();
    let mut faces = Vec::new();
    let mut pixels = 0;
    for (k, p) in measured.positions().iter().enumerate() {
        if k % 5 == 0 {
            let pixel = positions.len() as u32;
            positions.push(unmatched);
            pixels += 1;
            if pixel >= 2 {
                faces.push([pixel, pixel - 1, pixel - 2]);
            }
        }
        new_index.push(positions.len() as u32);
        positions.push(*p);
    }
    faces.extend(
        measured
            .faces
            .iter()
            .map(|f| f.map(|i| new_index[i as usize])),
    );
    let organized = TriangleMesh::new(PointCloud::from_positions(positions), faces);
    write(dir.path(), "organized.ply", &organized);

    let report = |measured: &str, json: &str| {
        let out = treadmap(
            &[
                "compare",
                "--estimate",
                "estimate.ply",
                "--measured",
                measured,
                "--json",
                json,
            ],
            dir.path(),
        );
        assert_eq!(out.code, 0, "{}", out.stderr);
        (out.stderr, read_json(&dir.path().join(json)))
    };
    let (_, plain) = report("measured.ply", "plain.json");
    let (warned, with_pixels) = report("organized.ply", "organized.json");
    let left_out =
        format!("{pixels} vertices with non-finite coordinates (unmatched pixels) left out");
    assert!(warned.contains(&left_out), "{warned}");
    assert!(
        with_pixels["warnings"][0]
            .as_str()
            .unwrap()
            .contains(&left_out)
    );
    for field in ["n_compared", "rms_mm", "max_abs_mm", "histogram", "icp"] {
        assert_eq!(with_pixels[field], plain[field], "{field}");
    }

    // With no pixel matched, the file is refused.
    let all_unmatched = TriangleMesh::new(
        PointCloud::from_positions(vec![unmatched; 3]),
        vec![[0, 1, 2]],
    );
    write(dir.path(), "measured.ply", &all_unmatched);
    compare_fails(
        dir.path(),
        &[],
        "measured.ply",
        "none of its 3 vertices has finite coordinates",
    );
}

#[test]
fn mesh_without_faces_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    let cloud = TriangleMesh::from_cloud(
        tyre_grid(4.0, 0.0, (0.1, 0.3), true, &|_, _| 0.0, false).vertices,
    );
    write(dir.path(), "measured.ply", &cloud);
    compare_fails(dir.path(), &[], "measured.ply", "has no faces");
}

#[test]
fn everything_beyond_max_dist_is_an_error_not_a_number() {
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    let lifted = tyre_grid(6.0, 0.3, (0.09, 0.28), true, &|_, _| 30.0, false);
    write(dir.path(), "estimate.ply", &lifted);
    compare_fails(
        dir.path(),
        &["--align", "none"],
        "estimate.ply",
        "no estimate point",
    );
}

#[test]
fn icp_without_overlap_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    let mut far = treadmap_io::read_scan(&dir.path().join("estimate.ply"))
        .unwrap()
        .mesh;
    far.vertices
        .transform(&Isometry3::translation(0.0, 0.0, 300.0));
    write(dir.path(), "estimate.ply", &far);
    compare_fails(dir.path(), &[], "estimate.ply", "not roughly aligned");
}

#[test]
fn output_problems_are_found_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    compare_fails(
        dir.path(),
        &["--image", "heat.png"],
        "estimate.ply",
        "needs per-vertex `u` and `v`",
    );
    compare_fails(
        dir.path(),
        &["--out", "dist.xyz"],
        "dist.xyz",
        "writes a .ply file",
    );
    compare_fails(
        dir.path(),
        &["--out", "measured.ply"],
        "measured.ply",
        "overwrite the input",
    );
    compare_fails(
        dir.path(),
        &["--histogram", "r.json"],
        "r.json",
        "writes a .png file",
    );
    let out = compare(dir.path(), &["--max-dist", "-1"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
}

#[test]
fn metres_are_refused_with_a_hint() {
    let dir = tempfile::tempdir().unwrap();
    small_case(dir.path());
    let mut metres = treadmap_io::read_scan(&dir.path().join("measured.ply"))
        .unwrap()
        .mesh;
    metres.vertices.scale(0.001);
    write(dir.path(), "measured.ply", &metres);
    compare_fails(dir.path(), &[], "measured.ply", "--units m");
}

/// Per-point agreement with CloudCompare's C2M (signed) on the same files: ≤ 1e-3 mm wherever
/// both give a distance. Skips, saying so, when CloudCompare is not installed.
#[test]
fn distances_agree_with_cloudcompare() {
    let Some(cloudcompare) = find_cloudcompare() else {
        eprintln!(
            "SKIPPED distances_agree_with_cloudcompare: CloudCompare is not installed (apt-get install cloudcompare)"
        );
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let measured = cut_hole(
        &tyre_grid(2.0, 0.0, (THETA_HALF, PHI_HALF), true, &|_, _| 0.0, false),
        0.2,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    // Points scattered up to ±6 mm around the lugged surface: faces, lug edges and corners,
    // concave and convex, all get closest points.
    let bounds = (THETA_HALF * 0.98, PHI_HALF * 0.98);
    let positions: Vec<Point> = (0..20_000)
        .map(|_| {
            let theta = -FRAC_PI_2 + rng.random_range(-bounds.0..bounds.0);
            let phi = rng.random_range(-bounds.1..bounds.1);
            let (p, n) = tyre_point(theta, phi, true);
            let jitter = Vector::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            p + n * rng.random_range(-6.0..6.0) + jitter
        })
        .collect();
    write(dir.path(), "measured.ply", &measured);
    write(
        dir.path(),
        "estimate.ply",
        &TriangleMesh::from_cloud(PointCloud::from_positions(positions)),
    );
    let out = compare(
        dir.path(),
        &["--align", "none", "--max-dist", "50", "--out", "ours.ply"],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let (ours_mesh, ours) = distances_of(&dir.path().join("ours.ply"));

    let status = std::process::Command::new(&cloudcompare)
        .args([
            "-SILENT",
            "-AUTO_SAVE",
            "OFF",
            "-C_EXPORT_FMT",
            "ASC",
            "-PREC",
            "9",
        ])
        .args([
            "-O",
            "estimate.ply",
            "-O",
            "measured.ply",
            "-C2M_DIST",
            "-SAVE_CLOUDS",
            "FILE",
            "cc.asc",
        ])
        .env("QT_QPA_PLATFORM", "offscreen")
        .current_dir(dir.path())
        .output()
        .expect("CloudCompare runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stdout)
    );
    let text = std::fs::read_to_string(dir.path().join("cc.asc"))
        .expect("CloudCompare wrote its distances");
    let theirs: Vec<(Point, f64)> = text
        .lines()
        .filter(|l| !l.starts_with("//") && !l.trim().is_empty())
        .map(|l| {
            let c: Vec<f64> = l
                .split([' ', ','])
                .filter(|s| !s.is_empty())
                .map(|s| s.parse().unwrap())
                .collect();
            (Point::new(c[0], c[1], c[2]), c[c.len() - 1])
        })
        .collect();
    assert_eq!(theirs.len(), ours.len());
    let (mut compared, mut worst, mut sign_flips) = (0, 0.0f64, 0);
    for (i, (p, cc)) in theirs.iter().enumerate() {
        assert!(
            (p - ours_mesh.positions()[i]).norm() < 1e-3,
            "same point order"
        );
        if ours[i].is_nan() {
            continue;
        }
        compared += 1;
        let diff = (ours[i] - cc).abs();
        if diff > 1e-3 && (ours[i] + cc).abs() <= 1e-3 {
            // Same distance, other sign: CloudCompare 2.11 signs by the normal of the one face
            // it found, which is wrong near concave edges; ours uses pseudo-normals.
            sign_flips += 1;
            continue;
        }
        worst = worst.max(diff);
    }
    // And CloudCompare opens our PLY with the distance as a scalar field.
    let reload = std::process::Command::new(&cloudcompare)
        .args([
            "-SILENT",
            "-AUTO_SAVE",
            "OFF",
            "-C_EXPORT_FMT",
            "ASC",
            "-ADD_HEADER",
            "-PREC",
            "9",
        ])
        .args(["-O", "ours.ply", "-SAVE_CLOUDS", "FILE", "reloaded.asc"])
        .env("QT_QPA_PLATFORM", "offscreen")
        .current_dir(dir.path())
        .output()
        .expect("CloudCompare runs");
    assert!(reload.status.success());
    let text = std::fs::read_to_string(dir.path().join("reloaded.asc")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap()
        .trim_start_matches("//")
        .split_whitespace()
        .collect();
    let column = header
        .iter()
        .position(|h| *h == "signed_distance_mm")
        .expect("scalar field loaded");
    let mut rows = 0;
    for (i, line) in lines.enumerate() {
        let value: f64 = line
            .split_whitespace()
            .nth(column)
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            (value - ours[i]).abs() < 1e-6 || (value.is_nan() && ours[i].is_nan()),
            "row {i}: {value} vs {}",
            ours[i]
        );
        rows += 1;
    }
    assert_eq!(rows, ours.len());
    eprintln!(
        "CloudCompare C2M vs treadmap: {compared} points compared, worst |difference| {worst:.2e} mm, \
{sign_flips} with the same distance and opposite sign"
    );
    assert!(compared > 15_000, "{compared}");
    assert!(worst <= 1e-3, "worst difference {worst} mm");
    assert!(
        sign_flips * 100 < compared,
        "{sign_flips} sign disagreements"
    );
}

fn find_cloudcompare() -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("CloudCompare"))
        .find(|p| p.is_file())
}
