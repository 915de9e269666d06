//! `treadmap contact` on analytic pressed treads with exact contact areas, as a user runs it.

mod common;

use common::{assert_clean_failure, stdout_on_threads, treadmap};
use nalgebra::{Isometry3, Vector3};
use serde_json::Value;
use std::path::Path;
use treadmap::TriangleMesh;
use treadmap::contact::analytic::{PressedTread, PrintRendering};
use treadmap_io::image::{RgbImage, write_png};

fn camera_from_tread() -> Isometry3<f64> {
    Isometry3::new(
        Vector3::new(-60.0, 380.0, 700.0),
        Vector3::new(-0.9, 1.3, 0.2),
    )
}

/// A patch like an agricultural tyre's at `deflection` (mm), 1 mm grid.
fn tread(deflection: f64) -> PressedTread {
    PressedTread {
        half_extent: [150.0, 170.0],
        ..PressedTread::agricultural(deflection)
    }
}

fn write_estimate(dir: &Path, name: &str, mesh: &TriangleMesh) {
    treadmap_io::write_scan(&dir.join(name), mesh, &treadmap_io::WriteOptions::default()).unwrap();
}

fn write_print(dir: &Path, name: &str, tread: &PressedTread, rendering: &PrintRendering) {
    let scan = tread.render_print(rendering);
    let image = RgbImage::from_luminance(scan.width, scan.height, &scan.luminance);
    write_png(&dir.join(name), &image).unwrap();
}

fn read_json(dir: &Path, name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(name)).unwrap()).unwrap()
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b) / b
}

fn keep(dir: &Path, name: &str) {
    if let Some(keep) = std::env::var_os(treadmap_io::image::KEEP_PICTURES_ENV) {
        let keep = Path::new(&keep);
        std::fs::create_dir_all(keep).unwrap();
        std::fs::copy(dir.join(name), keep.join(name)).unwrap();
    }
}

#[test]
fn measures_a_pressed_tread_with_auto_plane() {
    let dir = tempfile::tempdir().unwrap();
    let tread = tread(15.0);
    let (mesh, plane) = tread.mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    let out = treadmap(
        &[
            "contact",
            "--estimate",
            "estimate.ply",
            "--json",
            "contact.json",
            "--image",
            "footprint.png",
            "--out",
            "annotated.ply",
        ],
        dir.path(),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stderr.is_empty(), "{}", out.stderr);
    assert!(out.stdout.contains("real contact"), "{}", out.stdout);
    let json = read_json(dir.path(), "contact.json");
    // The SPEC fields, for the 2 mm band.
    for key in [
        "net_area_mm2",
        "gross_area_mm2",
        "void_ratio",
        "length_mm",
        "width_mm",
        "centroid",
        "plane",
        "tolerance_mm",
    ] {
        assert!(!json[key].is_null(), "missing {key}");
    }
    assert_eq!(json["tolerance_mm"], 2.0);
    let found: Vec<f64> = serde_json::from_value(json["plane"].clone()).unwrap();
    let dot: f64 = (0..3).map(|i| found[i] * plane[i]).sum();
    assert!(
        dot > 1.0 - 1e-9 && (found[3] - plane[3]).abs() < 1e-3,
        "{found:?} vs {plane:?}"
    );
    let band = json["net_area_mm2"].as_f64().unwrap();
    let real = json["real_contact"]["net_area_mm2"].as_f64().unwrap();
    let exact_band = tread.contact_area(2.0);
    let exact_real = tread.contact_area(0.0);
    assert!(
        relative(band, exact_band).abs() < 0.01,
        "{band} vs {exact_band}"
    );
    assert!(
        relative(real, exact_real).abs() < 0.01,
        "{real} vs {exact_real}"
    );
    assert!(band > real * 1.05, "the 2 mm band over-counts");
    // A whole estimate has no holes inside its outline.
    for f in [&json, &json["real_contact"]] {
        assert_eq!(f["unmeasured_area_mm2"], 0.0);
        assert_eq!(f["net_area_with_holes_mm2"], f["net_area_mm2"]);
    }
    assert_eq!(json["raster"]["axes"], "chart");
    let length_u = json["real_contact"]["length_u_mm"].as_f64().unwrap();
    let length = json["real_contact"]["length_mm"].as_f64().unwrap();
    assert!((length_u - length).abs() < 1.0, "{length_u} vs {length}");
    assert!(json["lift_off"]["max_mm"].as_f64().unwrap() < 0.05);

    // The picture: two panels (print and clearance) stacked.
    let png = std::fs::read(dir.path().join("footprint.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    keep(dir.path(), "footprint.png");

    // The annotated estimate keeps its fields and adds the clearance and the contact class.
    let annotated = treadmap_io::read_scan(&dir.path().join("annotated.ply")).unwrap();
    let cloud = &annotated.mesh.vertices;
    assert!(cloud.field("u").is_some() && cloud.field("thickness").is_some());
    let class = cloud.field("contact").unwrap();
    let clearance = cloud.field("clearance_mm").unwrap();
    let in_real = class.values.iter().filter(|&&c| c == 2.0).count();
    assert_eq!(
        in_real,
        json["real_contact"]["vertices"].as_u64().unwrap() as usize
    );
    assert!(clearance.finite_range().unwrap().0 > -1e-3);
}

#[test]
fn given_plane_in_either_orientation() {
    let dir = tempfile::tempdir().unwrap();
    let tread = tread(10.0);
    let (mesh, plane) = tread.mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    let mut areas = Vec::new();
    for sign in [1.0, -3.0] {
        let text = plane
            .iter()
            .map(|c| format!("{}", sign * c))
            .collect::<Vec<_>>()
            .join(",");
        let out = treadmap(
            &[
                "contact",
                "--estimate",
                "estimate.ply",
                "--json",
                "contact.json",
                "--plane",
                &text,
            ],
            dir.path(),
        );
        assert_eq!(out.code, 0, "{}", out.stderr);
        let json = read_json(dir.path(), "contact.json");
        assert_eq!(json["plane_fit"]["source"], "given");
        let oriented: Vec<f64> = serde_json::from_value(json["plane"].clone()).unwrap();
        for i in 0..4 {
            assert!((oriented[i] - plane[i]).abs() < 1e-9, "{oriented:?}");
        }
        areas.push(json["net_area_mm2"].as_f64().unwrap());
    }
    assert_eq!(areas[0], areas[1]);
    assert!(relative(areas[0], tread.contact_area(2.0)).abs() < 0.01);
}

#[test]
fn json_dash_writes_the_report_to_stdout_and_the_lines_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, _) = tread(15.0).mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    let to_file = treadmap(
        &["contact", "--estimate", "estimate.ply", "--json", "c.json"],
        dir.path(),
    );
    assert_eq!(to_file.code, 0, "{}", to_file.stderr);
    let piped = treadmap(
        &["contact", "--estimate", "estimate.ply", "--json", "-"],
        dir.path(),
    );
    assert_eq!(piped.code, 0, "{}", piped.stderr);
    // Standard output is the JSON alone, byte for byte the report the file got.
    serde_json::from_str::<Value>(&piped.stdout).expect("stdout is the JSON");
    let from_file = std::fs::read_to_string(dir.path().join("c.json")).unwrap();
    assert_eq!(piped.stdout, from_file);
    // The lines a user reads went to standard error instead, and no file named `-` exists.
    assert_eq!(
        piped.stderr,
        to_file
            .stdout
            .replace("wrote c.json", "wrote standard output")
    );
    assert!(!dir.path().join("-").exists());
}

#[test]
fn the_report_is_the_same_to_the_bit_on_one_thread_or_three() {
    // Parallel sums (the plane's fit, the areas, the real-contact σ) are taken chunk by chunk
    // in a fixed order: before, two runs differed in the last digits of a few figures, and
    // one thread against three in most of them.
    let dir = tempfile::tempdir().unwrap();
    let (mesh, _) = tread(15.0).mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    let reports = stdout_on_threads(
        &["contact", "--estimate", "estimate.ply", "--json", "-"],
        dir.path(),
        &["1", "3", "3"],
    );
    assert_eq!(reports[0], reports[1]);
    assert_eq!(reports[1], reports[2]);
}

#[test]
fn point_cloud_estimate_is_triangulated() {
    let dir = tempfile::tempdir().unwrap();
    let tread = tread(15.0);
    let (mesh, _) = tread.mesh_in(&camera_from_tread());
    let cloud = TriangleMesh::from_cloud(mesh.vertices);
    write_estimate(dir.path(), "estimate.ply", &cloud);
    let out = treadmap(
        &["contact", "--estimate", "estimate.ply", "--json", "c.json"],
        dir.path(),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let json = read_json(dir.path(), "c.json");
    assert_eq!(json["triangulated"], true);
    let band = json["net_area_mm2"].as_f64().unwrap();
    assert!(
        relative(band, tread.contact_area(2.0)).abs() < 0.015,
        "{band}"
    );
}

#[test]
fn print_with_noise_smudge_and_rotation() {
    let dir = tempfile::tempdir().unwrap();
    let tread = tread(15.0);
    let (mesh, _) = tread.mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    let rendering = PrintRendering {
        rotation_deg: 4.0,
        ..PrintRendering::default()
    };
    write_print(dir.path(), "print.png", &tread, &rendering);
    let out = treadmap(
        &[
            "contact",
            "--estimate",
            "estimate.ply",
            "--json",
            "c.json",
            "--print",
            "print.png",
            "--print-dpi",
            "100",
        ],
        dir.path(),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let json = read_json(dir.path(), "c.json");
    let print = &json["print"];
    let iou = print["iou"].as_f64().unwrap();
    assert!(iou > 0.95, "{print}");
    assert!(print["iou_tolerance_band"].as_f64().unwrap() < iou);
    // The smudge lies within the margin round the 2 mm band's outline, where it cannot be
    // told from contact the estimate misses: it is counted (the ink area is the contact plus
    // the smudge, pixelated at 0.25 mm), not left out as stray.
    assert_eq!(print["stray_ink_regions"].as_u64(), Some(0), "{print}");
    assert_eq!(
        print["ink_without_estimate_mm2"].as_f64(),
        Some(0.0),
        "{print}"
    );
    // No hole: the IoU where the estimate has a surface is the IoU.
    assert_eq!(print["iou_where_measured"].as_f64(), Some(iou), "{print}");
    let area = print["area_mm2"].as_f64().unwrap();
    assert!(
        relative(area, tread.contact_area(0.0)).abs() < 0.02,
        "{print}"
    );
    assert!(out.stdout.contains("IoU"), "{}", out.stdout);
}

#[test]
fn print_needs_its_dpi() {
    let dir = tempfile::tempdir().unwrap();
    let out = treadmap(
        &[
            "contact",
            "--estimate",
            "e.ply",
            "--json",
            "c.json",
            "--print",
            "p.png",
        ],
        dir.path(),
    );
    assert_eq!(out.code, 2, "{}", out.stderr);
}

/// Writes `estimate.ply` and returns its plate moved `offset` mm away from the tyre
/// (negative: into the tread), as `A,B,C,D`.
fn write_tread_and_shifted_plane(dir: &Path, offset: f64) -> String {
    let (mesh, plane) = tread(10.0).mesh_in(&camera_from_tread());
    write_estimate(dir, "estimate.ply", &mesh);
    format!(
        "{},{},{},{}",
        plane[0],
        plane[1],
        plane[2],
        plane[3] + offset
    )
}

/// Runs a contact command that must fail, and checks that it wrote nothing.
fn assert_fails_cleanly(dir: &Path, extra: &[&str], file: &str, needle: &str) {
    let mut args = vec![
        "contact",
        "--estimate",
        "estimate.ply",
        "--json",
        "c.json",
        "--image",
        "f.png",
    ];
    args.extend_from_slice(extra);
    let out = treadmap(&args, dir);
    assert_clean_failure(&out, file, needle);
    for name in ["c.json", "f.png"] {
        assert!(!dir.join(name).exists(), "{name} was written");
    }
}

#[test]
fn no_points_near_any_plane() {
    // A blob of points has no plane with part of it near and the rest on one side.
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let dir = tempfile::tempdir().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let normal = Normal::new(0.0, 60.0).unwrap();
    let points = (0..4000)
        .map(|_| {
            treadmap::Point::new(
                normal.sample(&mut rng),
                normal.sample(&mut rng),
                400.0 + normal.sample(&mut rng),
            )
        })
        .collect();
    let blob = TriangleMesh::from_cloud(treadmap::PointCloud::from_positions(points));
    write_estimate(dir.path(), "estimate.ply", &blob);
    assert_fails_cleanly(dir.path(), &[], "estimate.ply", "no plane has the estimate");

    // A given plane far from the tread.
    let far = write_tread_and_shifted_plane(dir.path(), 25.0);
    assert_fails_cleanly(
        dir.path(),
        &["--plane", &far],
        "estimate.ply",
        "no part of the estimate is within 2 mm",
    );
}

#[test]
fn plane_with_the_tyre_on_both_sides() {
    let dir = tempfile::tempdir().unwrap();
    // 20 mm into the tread: the plane cuts through it.
    let through = write_tread_and_shifted_plane(dir.path(), -20.0);
    assert_fails_cleanly(
        dir.path(),
        &["--plane", &through],
        "estimate.ply",
        "the plane cuts through the estimate",
    );
}

#[test]
fn print_with_nothing_on_it() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, _) = tread(10.0).mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    // Blank paper, then blank paper with scanner noise.
    write_png(
        &dir.path().join("blank.png"),
        &RgbImage::new(300, 200, [240; 3]),
    )
    .unwrap();
    assert_fails_cleanly(
        dir.path(),
        &["--print", "blank.png", "--print-dpi", "100"],
        "blank.png",
        "there is no print on it",
    );
    let tread = PressedTread {
        deflection: 0.0,
        ..tread(10.0)
    };
    write_print(
        dir.path(),
        "noise.png",
        &tread,
        &PrintRendering {
            smudge_mm: 0.0,
            margin_mm: 40.0,
            ..PrintRendering::default()
        },
    );
    assert_fails_cleanly(
        dir.path(),
        &["--print", "noise.png", "--print-dpi", "100"],
        "noise.png",
        "there is no print on it",
    );
    // Not an image at all.
    std::fs::write(dir.path().join("text.png"), "not a picture").unwrap();
    assert_fails_cleanly(
        dir.path(),
        &["--print", "text.png", "--print-dpi", "100"],
        "text.png",
        "PNG",
    );
}

#[test]
fn outputs_never_overwrite_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, _) = tread(10.0).mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    let before = std::fs::read(dir.path().join("estimate.ply")).unwrap();
    let out = treadmap(
        &[
            "contact",
            "--estimate",
            "estimate.ply",
            "--json",
            "c.json",
            "--out",
            "estimate.ply",
        ],
        dir.path(),
    );
    assert_clean_failure(&out, "estimate.ply", "overwrite the input");
    assert_eq!(
        std::fs::read(dir.path().join("estimate.ply")).unwrap(),
        before
    );
    assert!(!dir.path().join("c.json").exists());
}

#[test]
fn the_axle_keeps_the_found_plane_parallel_to_it() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, plane) = tread(15.0).mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "estimate.ply", &mesh);
    // The tread's y runs across it, along the axle.
    let axle = camera_from_tread().rotation * Vector3::y();
    // The pose apply --json writes: wheel_from_camera, whose +z is the axle.
    let wheel_from_camera = nalgebra::Rotation3::rotation_between(&axle, &Vector3::z())
        .unwrap()
        .to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|r| (0..4).map(|c| wheel_from_camera[(r, c)]).collect())
        .collect();
    std::fs::write(
        dir.path().join("apply.json"),
        serde_json::json!({ "summary": {}, "wheel_from_camera": rows }).to_string(),
    )
    .unwrap();
    let given = format!("{},{},{}", axle.x, axle.y, axle.z);
    for (argument, json) in [
        (given.as_str(), "numbers.json"),
        ("apply.json", "file.json"),
    ] {
        let out = treadmap(
            &[
                "contact",
                "--estimate",
                "estimate.ply",
                "--json",
                json,
                "--axle",
                argument,
            ],
            dir.path(),
        );
        assert_eq!(out.code, 0, "{}", out.stderr);
        assert!(
            out.stdout.contains("found, parallel to the axle"),
            "{}",
            out.stdout
        );
        let report = read_json(dir.path(), json);
        let found: Vec<f64> = serde_json::from_value(report["plane"].clone()).unwrap();
        let normal = Vector3::new(found[0], found[1], found[2]);
        assert!(normal.dot(&axle).abs() < 1e-9, "{found:?} across {axle:?}");
        let dot: f64 = (0..3).map(|i| found[i] * plane[i]).sum();
        assert!(dot > 1.0 - 1e-9, "{found:?} vs {plane:?}");
        let reported: Vec<f64> =
            serde_json::from_value(report["plane_fit"]["parallel_to_axle"].clone()).unwrap();
        assert!((Vector3::new(reported[0], reported[1], reported[2]) - axle).norm() < 1e-9);
    }

    // No direction, a list that is not three numbers, and a given plane as well: usage errors.
    for extra in [
        vec!["--axle", "0,0,0"],
        vec!["--axle", "1,2"],
        vec!["--axle", &given, "--plane", "0,0,1,-5"],
    ] {
        let mut args = vec!["contact", "--estimate", "estimate.ply", "--json", "u.json"];
        args.extend(extra.iter().copied());
        let out = treadmap(&args, dir.path());
        assert_eq!(out.code, 2, "{extra:?}: {}", out.stderr);
        assert!(!dir.path().join("u.json").exists());
    }
    // A file that is missing, or is not apply's JSON.
    assert_fails_cleanly(
        dir.path(),
        &["--axle", "missing.json"],
        "missing.json",
        "No such file",
    );
    std::fs::write(dir.path().join("other.json"), "{\"plane\": [0, 0, 1, 0]}").unwrap();
    assert_fails_cleanly(
        dir.path(),
        &["--axle", "other.json"],
        "other.json",
        "no `wheel_from_camera`",
    );
}

/// A hole in the estimate over a block in contact (as a hole in the camera's cloud leaves):
/// the measured net area loses it, the report says how much of the outline has no surface,
/// and the area filled from the hole's rim comes back to the whole estimate's.
#[test]
fn a_hole_in_the_estimate_is_reported_and_filled_from_its_rim() {
    let dir = tempfile::tempdir().unwrap();
    let tread = tread(15.0);
    let (mesh, _) = tread.mesh_in(&camera_from_tread());
    write_estimate(dir.path(), "whole.ply", &mesh);
    let run = |name: &str, json: &str| {
        let out = treadmap(&["contact", "--estimate", name, "--json", json], dir.path());
        assert_eq!(out.code, 0, "{}", out.stderr);
        (
            out.stdout,
            read_json(dir.path(), json)["real_contact"].clone(),
        )
    };
    let (_, whole) = run("whole.ply", "whole.json");
    // Faces within 6 mm of (0, 30) in the tread's frame cut out: the middle of a block
    // pressed onto the plate (blocks are 40 mm long and start 10 mm off the centreline).
    let tread_from_camera = camera_from_tread().inverse();
    let positions = mesh.positions();
    let radius = 6.0;
    let mut holed = mesh.clone();
    holed.faces.retain(|f| {
        let centre = f
            .iter()
            .map(|&i| (tread_from_camera * positions[i as usize]).coords)
            .sum::<Vector3<f64>>()
            / 3.0;
        centre.x.hypot(centre.y - 30.0) > radius
    });
    write_estimate(dir.path(), "holed.ply", &holed);
    let (stdout, with_hole) = run("holed.ply", "holed.json");
    let number = |v: &Value, key: &str| v[key].as_f64().unwrap();
    let disc = std::f64::consts::PI * radius * radius;
    let unmeasured = number(&with_hole, "unmeasured_area_mm2");
    assert!(
        relative(unmeasured, disc).abs() < 0.15,
        "{unmeasured} mm² without surface, the hole is {disc:.0} mm²"
    );
    assert!(
        stdout.contains("inside the outline has no surface"),
        "{stdout}"
    );
    let lost = number(&whole, "net_area_mm2") - number(&with_hole, "net_area_mm2");
    assert!(lost > 0.8 * disc, "the measured area lost {lost} mm²");
    let filled = number(&with_hole, "net_area_with_holes_mm2");
    assert!(
        relative(filled, number(&whole, "net_area_mm2")).abs() < 0.003,
        "{filled} mm² filled, {} mm² whole",
        number(&whole, "net_area_mm2")
    );
}
