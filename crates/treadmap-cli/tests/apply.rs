//! `treadmap apply` end to end: the real binary on the synthetic agri tyre (coarse 5 mm
//! reference, 120 000-point camera cloud with the generator's default noise, holes and
//! outliers), against the generator's exact deformed outer surface; the estimate's
//! independence of the measurement frame; and bad input.
//!
//! The bounds are what this reduced case reaches, not SPEC §7's (≥ 99 % within 2.5 mm, RMS
//! ≤ 0.8 mm): the errors sit at the lug walls, where a node placed a few tenths of a mm off
//! along the surface lands on the other side of a 30 mm step. BENCHMARKS.md has the full-size
//! table.

mod common;

use common::{assert_clean_failure, treadmap};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use treadmap::apply::{ApplySettings, Estimator, FrameEstimate};
use treadmap::bake::{BakeInput, BakeParams, bake};
use treadmap::{Point, PointCloud, Tag, TagSet, TriangleMesh};
use treadmap_synth::generate::{generate_case, generate_reference};
use treadmap_synth::scenario::Scenario;
use treadmap_synth::{SynthOptions, TyreModel, TyreSpec};

/// A JSON file in `dir`.
fn read_json(dir: &Path, name: impl AsRef<Path>) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(name)).unwrap()).unwrap()
}

/// The synthetic suite (reference, map, one loaded case), made once for all tests.
fn suite() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = treadmap(
            &[
                "synth",
                "--tyre",
                "agri",
                "--coarse",
                "--points",
                "120000",
                "--scenarios",
                "plate:30",
                "--out",
                "s",
            ],
            dir.path(),
        );
        assert_eq!(out.code, 0, "{}", out.stderr);
        bake_suite(dir.path(), "s/reference/tags.csv", "map.tif", &[]);
        dir
    })
    .path()
}

/// `treadmap bake` of the suite's reference scan with the tags in `tags` into `out`, with
/// `extra` options.
fn bake_suite(dir: &Path, tags: &str, out: &str, extra: &[&str]) {
    let mut args = vec![
        "bake",
        "--inner",
        "s/reference/inner.ply",
        "--outer",
        "s/reference/outer.ply",
        "--tags",
        tags,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    let run = treadmap(&args, dir);
    assert_eq!(run.code, 0, "{}", run.stderr);
}

/// `treadmap apply` on the plate:30 case of [`suite`] into `out`, with `extra` options.
fn apply_plate_30(dir: &Path, out: &str, extra: &[&str]) -> common::Output {
    apply_plate_30_with_map(dir, "map.tif", out, extra)
}

/// [`apply_plate_30`] with the map `map`.
fn apply_plate_30_with_map(dir: &Path, map: &str, out: &str, extra: &[&str]) -> common::Output {
    let mut args = vec![
        "apply",
        "--map",
        map,
        "--inner",
        "s/plate_30/inner.ply",
        "--tags",
        "s/plate_30/tags.csv",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    treadmap(&args, dir)
}

fn apply(dir: &Path, method: &str, out: &str) -> String {
    let mut extra = vec!["--method", method];
    if method == "shell" {
        extra.extend(["--reference-outer", "s/reference/outer.ply"]);
    }
    let run = apply_plate_30(dir, out, &extra);
    assert_eq!(run.code, 0, "{}", run.stderr);
    run.stdout
}

fn against_truth(dir: &Path, estimate: &str) -> Value {
    let json = format!("{estimate}.json");
    let run = treadmap(
        &[
            "compare",
            "--estimate",
            estimate,
            "--measured",
            "s/plate_30/outer_truth.ply",
            "--align",
            "none",
            "--json",
            &json,
        ],
        dir,
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    read_json(dir, json)
}

#[test]
fn plate_30_estimates_against_the_truth() {
    let dir = suite();
    let mut rows = Vec::new();
    for method in ["map", "shell", "constant"] {
        let out = format!("est_{method}.ply");
        let stdout = apply(dir, method, &out);
        assert!(stdout.contains("registration:"), "{stdout}");
        let mesh = treadmap_io::read_scan(&dir.join(&out)).unwrap().mesh;
        let names: Vec<&str> = mesh
            .vertices
            .fields
            .iter()
            .map(|f| f.name.as_str())
            .collect();
        let height = if method == "shell" { "h" } else { "thickness" };
        for field in ["u", "v", height] {
            assert!(names.contains(&field), "{method}: {names:?}");
        }
        if method != "shell" {
            for field in ["quality", "bridged", "beyond_hole"] {
                assert!(names.contains(&field), "{method}: {names:?}");
            }
            assert!(stdout.contains("beyond holes"), "{stdout}");
        }
        assert!(mesh.vertices.normals.is_some(), "{method}: normals");
        assert!(!mesh.faces.is_empty());
        let json = against_truth(dir, &out);
        let within = json["fraction_within"].as_f64().unwrap();
        let rms = json["rms_mm"].as_f64().unwrap();
        eprintln!(
            "plate:30 {method}: {:.2} % within 2.5 mm, RMS {rms:.3} mm",
            100.0 * within
        );
        rows.push((method, within, rms));
    }
    let (map, shell, constant) = (rows[0], rows[1], rows[2]);
    // Reached: map 98.9 %, 0.67 mm; shell 97.6 %, 0.93 mm (the coarse reference's 5 mm facets
    // limit the shell method most). With the nodes on their sections: 97.5 %, 0.80 mm and
    // 93.3 %, 1.20 mm (`rows_stretched_as_the_centreline_bring_the_shoulders_in`).
    assert!(map.1 >= 0.98 && map.2 <= 0.75, "map {map:?}");
    assert!(shell.1 >= 0.965 && shell.2 <= 1.0, "shell {shell:?}");
    // The map's whole point: the uniform thickness is several times worse.
    assert!(
        constant.2 > 3.0 * map.2,
        "constant {constant:?} vs map {map:?}"
    );
}

/// The suite's 1 mm map has its chart found at 2 mm by default and carried to its nodes; at
/// its own nodes (`--chart-spacing 0`) the estimate is as close to the truth, the JSON says
/// which ran, and a negative spacing is a usage error.
#[test]
fn the_chart_is_found_at_the_cloud_s_resolution_and_carried_to_the_map_s_nodes() {
    let dir = suite();
    let mut scores = Vec::new();
    for (spacing, out) in [
        (None, "chart_default.ply"),
        (Some("0"), "chart_at_nodes.ply"),
    ] {
        let json = format!("{out}.apply.json");
        let mut extra = vec!["--json", json.as_str()];
        if let Some(s) = spacing {
            extra.extend(["--chart-spacing", s]);
        }
        let run = apply_plate_30(dir, out, &extra);
        assert_eq!(run.code, 0, "{}", run.stderr);
        let chart = &read_json(dir, &json)["summary"]["chart_spacing_mm"];
        match spacing {
            None => {
                let [du, dv] = [0, 1].map(|k| chart[k].as_f64().unwrap());
                assert!(
                    (1.9..=2.0).contains(&du) && (1.9..=2.0).contains(&dv),
                    "{chart}"
                );
                assert!(
                    run.stdout.contains("chart: found at nodes 2.00 mm"),
                    "{}",
                    run.stdout
                );
            }
            Some(_) => {
                assert!(chart.is_null(), "{chart}");
                assert!(!run.stdout.contains("chart: found at"), "{}", run.stdout);
            }
        }
        let truth = against_truth(dir, out);
        scores.push((
            truth["rms_mm"].as_f64().unwrap(),
            truth["fraction_within"].as_f64().unwrap(),
        ));
    }
    let (carried, at_nodes) = (scores[0], scores[1]);
    eprintln!("chart carried from 2 mm {carried:?}, at the map's nodes {at_nodes:?}");
    assert!(
        carried.0 < at_nodes.0 + 0.02,
        "{carried:?} against {at_nodes:?}"
    );
    assert!(
        carried.1 > at_nodes.1 - 0.002,
        "{carried:?} against {at_nodes:?}"
    );
    let bad = apply_plate_30(dir, "never.ply", &["--chart-spacing", "-1"]);
    assert_eq!(bad.code, 2, "{}", bad.stderr);
    assert!(bad.stderr.contains("--chart-spacing"), "{}", bad.stderr);
    assert!(!dir.join("never.ply").exists());
}

#[test]
fn a_map_baked_on_the_neutral_surface_is_applied_there() {
    // The generator's neutral surface is 3 mm outside the agri's liner; the liner stretches
    // where the carcass bends and it does not. With the map's arc lengths measured there,
    // `apply` measures its sections and rows there too. Reached (map method): 0.630 mm RMS
    // against 0.649 mm for the map without the offset; with the rows still measured on the
    // liner (before stop 30) 0.662 mm, worse than no offset at all.
    let dir = suite();
    bake_suite(
        dir,
        "s/reference/tags.csv",
        "map_neutral.tif",
        &["--neutral-offset", "3"],
    );
    let mut scores = Vec::new();
    for (map, out) in [
        ("map.tif", "inner_rows.ply"),
        ("map_neutral.tif", "neutral_rows.ply"),
    ] {
        let run = apply_plate_30_with_map(dir, map, out, &[]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        let json = against_truth(dir, out);
        let (rms, within) = (
            json["rms_mm"].as_f64().unwrap(),
            json["fraction_within"].as_f64().unwrap(),
        );
        eprintln!(
            "plate:30 map, {map}: RMS {rms:.3} mm, {:.2} % within 2.5 mm",
            100.0 * within
        );
        scores.push((rms, within));
    }
    let (inner, neutral) = (scores[0], scores[1]);
    assert!(
        neutral.1 >= 0.98 && neutral.0 <= 0.75,
        "neutral {neutral:?}"
    );
    assert!(
        neutral.0 < inner.0,
        "neutral {neutral:?} against the liner's {inner:?}"
    );
}

#[test]
fn rows_stretched_as_the_centreline_bring_the_shoulders_in() {
    // The flattened plate:30 patch draws the shoulders' material towards the middle of the
    // contact; nodes left on their sections miss that by millimetres at the lug walls.
    let dir = suite();
    let rms = |v: &Value| v["rms_mm"].as_f64().unwrap();
    let share = |v: &Value| v["fraction_within"].as_f64().unwrap();
    for method in ["map", "shell"] {
        let mut extra = vec!["--method", method, "--json"];
        let (rows_out, sections_out) = (
            format!("rows_{method}.ply"),
            format!("sections_{method}.ply"),
        );
        let rows_json = format!("rows_{method}_apply.json");
        extra.push(&rows_json);
        if method == "shell" {
            extra.extend(["--reference-outer", "s/reference/outer.ply"]);
        }
        let run = apply_plate_30(dir, &rows_out, &extra);
        assert_eq!(run.code, 0, "{}", run.stderr);
        assert_eq!(read_json(dir, &rows_json)["row_strain"], true);
        extra.push("--nodes-on-sections");
        let run = apply_plate_30(dir, &sections_out, &extra);
        assert_eq!(run.code, 0, "{}", run.stderr);
        assert_eq!(read_json(dir, &rows_json)["row_strain"], false);
        let (rows, sections) = (
            against_truth(dir, &rows_out),
            against_truth(dir, &sections_out),
        );
        eprintln!(
            "plate:30 {method}: on sections {:.3} mm ({:.2} %), rows stretched {:.3} mm ({:.2} %)",
            rms(&sections),
            100.0 * share(&sections),
            rms(&rows),
            100.0 * share(&rows)
        );
        assert!(
            rms(&rows) < 0.9 * rms(&sections) && share(&rows) > share(&sections),
            "{method}: rows {rows} vs sections {sections}"
        );
    }
}

#[test]
fn the_section_turn_is_fitted_to_a_measured_outside() {
    // With the nodes on their sections: with the rows stretched (the default) this coarse
    // case no longer tells the turns apart (0.74 mm at +0.72 against 0.76 mm at 0), the rows
    // having taken most of what the turn took.
    let dir = suite();
    let run = apply_plate_30(
        dir,
        "fitted.ply",
        &[
            "--nodes-on-sections",
            "--fit-section-turn",
            "s/plate_30/outer_measured.ply",
            "--json",
            "fitted.json",
        ],
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(
        run.stdout.contains("section turn fitted to"),
        "{}",
        run.stdout
    );
    let json = read_json(dir, "fitted.json");
    let fit = &json["section_turn_fit"];
    let turn = fit["section_turn"].as_f64().unwrap();
    let (best, meridian) = (
        fit["best"]["rms_mm"].as_f64().unwrap(),
        fit["meridian"]["rms_mm"].as_f64().unwrap(),
    );
    eprintln!(
        "fitted turn {turn:+.3}: RMS {best:.3} mm against the measured outside, {meridian:.3} mm at 0"
    );
    assert_eq!(fit["decisive"], true);
    assert_eq!(json["section_turn"].as_f64().unwrap(), turn);
    // The synthetic agri tyre's sections turn by about +0.4…0.5 (BENCHMARKS.md); reached +0.48,
    // RMS 0.75 against 1.04 mm.
    assert!((0.25..=0.75).contains(&turn), "turn {turn}");
    assert!(best < 0.8 * meridian, "{best} vs {meridian}");
    // The written estimate is the fitted turn's, and the exact loaded surface agrees.
    let run = apply_plate_30(dir, "meridian.ply", &["--nodes-on-sections"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let (fitted, baked) = (
        against_truth(dir, "fitted.ply"),
        against_truth(dir, "meridian.ply"),
    );
    let share = |v: &Value| v["fraction_within"].as_f64().unwrap();
    let rms = |v: &Value| v["rms_mm"].as_f64().unwrap();
    // Reached: 98.8 % against 97.5 % within 2.5 mm of the truth.
    assert!(
        share(&fitted) > share(&baked) + 0.005 && rms(&fitted) < rms(&baked),
        "fitted {fitted} vs meridian {baked}"
    );
}

/// The plate's plane `A,B,C,D` from `truth.json` (camera frame), scaled by `sign`.
fn plate_plane(dir: &Path, sign: f64) -> String {
    let truth = read_json(dir, "s/plate_30/truth.json");
    let plane = truth["obstacle_camera"]["plane"].as_array().unwrap();
    let values: Vec<String> = plane
        .iter()
        .map(|v| format!("{}", sign * v.as_f64().unwrap()))
        .collect();
    values.join(",")
}

/// The plate moved to the middle of the case's cloud: the liner is on both sides of it.
fn plate_through_the_cloud(root: &Path) -> [f64; 4] {
    let cloud = treadmap_io::read_scan(&root.join("s/plate_30/inner.ply"))
        .unwrap()
        .mesh;
    let centroid = cloud
        .positions()
        .iter()
        .map(|p| p.coords)
        .sum::<Vector3<f64>>()
        / cloud.positions().len() as f64;
    let plane: Vec<f64> = plate_plane(root, 1.0)
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let n = Vector3::new(plane[0], plane[1], plane[2]);
    [plane[0], plane[1], plane[2], -n.dot(&centroid)]
}

fn compression_of(dir: &Path, estimate: &str) -> Vec<f64> {
    field_of(dir, estimate, "compression")
}

fn field_of(dir: &Path, estimate: &str, name: &str) -> Vec<f64> {
    let mesh = treadmap_io::read_scan(&dir.join(estimate)).unwrap().mesh;
    mesh.vertices
        .fields
        .iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("{estimate} has no {name} field"))
        .values
        .clone()
}

#[test]
fn rows_are_anchored_at_the_middle_of_the_contact() {
    let dir = suite();
    let run = apply_plate_30(
        dir,
        "anchor_contact.ply",
        &["--json", "anchor_contact.json"],
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let json = read_json(dir, "anchor_contact.json");
    assert_eq!(json["row_anchor"], "contact");
    let anchor_u = json["summary"]["rows_anchored_at_u"].as_f64().unwrap();
    // The plate's contact is in the middle of the view: the anchor is in its middle third.
    let u = field_of(dir, "anchor_contact.ply", "u");
    let (lo, hi) = u
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    eprintln!("plate:30: rows anchored at u = {anchor_u:.1} mm, view u {lo:.1}…{hi:.1} mm");
    let third = (hi - lo) / 3.0;
    assert!((lo + third..=hi - third).contains(&anchor_u), "{anchor_u}");
    // Fitted between their ends instead: said so, and a different estimate.
    let run = apply_plate_30(
        dir,
        "anchor_ends.ply",
        &["--row-anchor", "ends", "--json", "anchor_ends.json"],
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let json = read_json(dir, "anchor_ends.json");
    assert_eq!(json["row_anchor"], "ends");
    assert!(json["summary"]["rows_anchored_at_u"].is_null());
    let read = |f: &str| treadmap_io::read_scan(&dir.join(f)).unwrap().mesh;
    assert_ne!(
        read("anchor_contact.ply").positions(),
        read("anchor_ends.ply").positions()
    );
    // Both are real estimates of the plate.
    for estimate in ["anchor_contact.ply", "anchor_ends.ply"] {
        let error = against_truth(dir, estimate);
        assert!(
            error["rms_mm"].as_f64().unwrap() < 0.8,
            "{estimate}: {error}"
        );
    }
    // The rows' anchor means nothing with the nodes left on their sections.
    let run = apply_plate_30(
        dir,
        "anchor_bad.ply",
        &["--row-anchor", "ends", "--nodes-on-sections"],
    );
    assert_eq!(run.code, 2, "{}", run.stderr);
    assert!(!dir.join("anchor_bad.ply").exists());
}

#[test]
fn the_tread_is_pressed_onto_a_given_obstacle() {
    let dir = suite();
    let share = |v: &Value| v["fraction_within"].as_f64().unwrap();
    let rms = |v: &Value| v["rms_mm"].as_f64().unwrap();
    let truth = read_json(dir, "s/plate_30/truth.json");
    let truth_max = truth["lug_compression"]["max_mm"].as_f64().unwrap();
    for (method, extra) in [
        ("map", vec![]),
        (
            "shell",
            vec![
                "--method",
                "shell",
                "--reference-outer",
                "s/reference/outer.ply",
            ],
        ),
    ] {
        let (free, pressed) = (
            format!("free_{method}.ply"),
            format!("pressed_{method}.ply"),
        );
        let run = apply_plate_30(dir, &free, &extra);
        assert_eq!(run.code, 0, "{}", run.stderr);
        let mut with_mesh = extra.clone();
        with_mesh.extend(["--obstacle", "s/plate_30/obstacle.ply"]);
        let run = apply_plate_30(dir, &pressed, &with_mesh);
        assert_eq!(run.code, 0, "{}", run.stderr);
        assert!(run.stdout.contains("pressed onto it"), "{}", run.stdout);
        let compression = compression_of(dir, &pressed);
        let most = compression.iter().cloned().fold(0.0, f64::max);
        let count = compression.iter().filter(|&&c| c > 0.0).count();
        let (a, b) = (against_truth(dir, &free), against_truth(dir, &pressed));
        eprintln!(
            "plate:30 {method}: {count} pressed, up to {most:.2} mm (truth {truth_max:.2}); RMS {:.3} → {:.3} mm, within {:.2} → {:.2} %",
            rms(&a),
            rms(&b),
            100.0 * share(&a),
            100.0 * share(&b)
        );
        // The estimate ran through the plate by about the lugs' compression (reached: up to
        // 2.4 mm against the truth's 2.1); stopped at it, it is nearer the truth.
        // (The coarse reference outer has few vertices on the lugs' flat tops: 379 pressed
        // against the map's 7 460.)
        assert!(count > 100, "{method}: {count} pressed");
        assert!(
            (0.5 * truth_max..2.0 * truth_max).contains(&most),
            "{method}: {most} against {truth_max}"
        );
        assert!(
            rms(&b) < rms(&a) && share(&b) >= share(&a),
            "{method}: {a} → {b}"
        );
    }
    // The plate as a plane, in either orientation, presses as its mesh does (the mesh's
    // coordinates are single precision).
    let mesh_positions = treadmap_io::read_scan(&dir.join("pressed_map.ply"))
        .unwrap()
        .mesh;
    for (k, sign) in [1.0, -1.0].into_iter().enumerate() {
        let out = format!("plane_{k}.ply");
        let plane = plate_plane(dir, sign);
        let run = apply_plate_30(dir, &out, &["--obstacle", &plane]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        let mesh = treadmap_io::read_scan(&dir.join(&out)).unwrap().mesh;
        assert_eq!(mesh.vertices.len(), mesh_positions.vertices.len());
        let worst = mesh
            .positions()
            .iter()
            .zip(mesh_positions.positions())
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(
            worst < 2e-3,
            "plane {plane}: {worst} mm from the mesh's estimate"
        );
    }
    // `contact --uncompressed` measures the pressed estimate as the free one against the
    // plate: the pressed vertices give the plane, their compression is taken back out.
    let contact = |estimate: &str, json: &str, extra: &[&str]| -> Value {
        let mut args = vec![
            "contact",
            "--estimate",
            estimate,
            "--json",
            json,
            "--uncompressed",
        ];
        args.extend_from_slice(extra);
        let run = treadmap(&args, dir);
        assert_eq!(run.code, 0, "{}", run.stderr);
        read_json(dir, json)
    };
    let plate = plate_plane(dir, 1.0);
    let free = contact("free_map.ply", "contact_free.json", &["--plane", &plate]);
    let pressed = contact("plane_0.ply", "contact_pressed.json", &[]);
    assert_eq!(pressed["plane_fit"]["source"], "pressed", "{pressed}");
    let normal = |v: &Value| -> Vector3<f64> {
        let c: Vec<f64> = serde_json::from_value(v["plane"].clone()).unwrap();
        Vector3::new(c[0], c[1], c[2])
    };
    assert!(normal(&pressed).dot(&normal(&free)) > 1.0 - 1e-9);
    let area = |v: &Value| v["real_contact"]["net_area_mm2"].as_f64().unwrap();
    assert!(
        (area(&pressed) / area(&free) - 1.0).abs() < 0.005,
        "pressed {} vs free {} mm²",
        area(&pressed),
        area(&free)
    );
    assert!(pressed["real_contact"]["compression_taken_back_vertices"].as_u64() > Some(100));
}

/// `--no-sharpen` keeps the frame's surface as smoothed: the nodes (by their u, v) move by
/// the twicing's correction, a fraction of a mm; a few at the sections' ends come or go with
/// the arc lengths.
#[test]
fn the_frame_s_surface_is_sharpened_unless_told_not_to() {
    let dir = suite();
    let run = apply_plate_30(dir, "sharpened_map.ply", &[]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let run = apply_plate_30(dir, "unsharpened_map.ply", &["--no-sharpen"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let nodes = |name: &str| {
        let mesh = treadmap_io::read_scan(&dir.join(name)).unwrap().mesh;
        let (u, v) = (field_of(dir, name, "u"), field_of(dir, name, "v"));
        let key = |k: usize| ((u[k] * 10.0).round() as i64, (v[k] * 10.0).round() as i64);
        (0..u.len())
            .map(|k| (key(k), mesh.positions()[k]))
            .collect::<std::collections::HashMap<_, _>>()
    };
    let (sharp, plain) = (nodes("sharpened_map.ply"), nodes("unsharpened_map.ply"));
    let moved: Vec<f64> = sharp
        .iter()
        .filter_map(|(key, a)| plain.get(key).map(|b| (a - b).norm()))
        .collect();
    assert!(moved.len() as f64 > 0.99 * sharp.len().max(plain.len()) as f64);
    let most = moved.iter().cloned().fold(0.0, f64::max);
    let rms = (moved.iter().map(|d| d * d).sum::<f64>() / moved.len() as f64).sqrt();
    eprintln!(
        "plate:30 map: sharpening moved {} nodes by up to {most:.3} mm (RMS {rms:.3})",
        moved.len()
    );
    assert!(most > 1e-3, "{most}");
    assert!(rms < 0.3, "{rms}");
}

/// The shell's lug walls beside pressed tops bulge out (by default) and stay put with
/// `--no-bulge`; the tops on the plate and everything else are the same either way.
#[test]
fn the_walls_of_pressed_lugs_bulge_unless_told_not_to() {
    let dir = suite();
    let shell = [
        "--method",
        "shell",
        "--reference-outer",
        "s/reference/outer.ply",
        "--obstacle",
        "s/plate_30/obstacle.ply",
    ];
    let run = apply_plate_30(dir, "bulged_shell.ply", &shell);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let mut plain = shell.to_vec();
    plain.push("--no-bulge");
    let run = apply_plate_30(dir, "unbulged_shell.ply", &plain);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let read = |name: &str| treadmap_io::read_scan(&dir.join(name)).unwrap().mesh;
    let (bulged, unbulged) = (read("bulged_shell.ply"), read("unbulged_shell.ply"));
    assert_eq!(bulged.vertices.len(), unbulged.vertices.len());
    assert_eq!(bulged.faces, unbulged.faces);
    let compression = compression_of(dir, "unbulged_shell.ply");
    assert_eq!(compression, compression_of(dir, "bulged_shell.ply"));
    let most = compression.iter().cloned().fold(0.0, f64::max);
    let plate: Vec<f64> = plate_plane(dir, 1.0)
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    let length = Vector3::new(plate[0], plate[1], plate[2]).norm();
    let signed = |p: &treadmap::Point| {
        (plate[0] * p.x + plate[1] * p.y + plate[2] * p.z + plate[3]) / length
    };
    // The tyre's side of the plate is positive.
    let side = bulged.positions().iter().map(signed).sum::<f64>().signum();
    // Per bulged vertex: how far, its distance from the plate on the tyre's side, and its
    // compression.
    let moved: Vec<(f64, f64, f64)> = bulged
        .positions()
        .iter()
        .zip(unbulged.positions())
        .zip(&compression)
        .map(|((a, b), &c)| ((a - b).norm(), side * signed(a), c))
        .filter(|&(d, _, _)| d > 1e-6)
        .collect();
    let farthest = moved.iter().map(|m| m.0).fold(0.0, f64::max);
    eprintln!(
        "plate:30 shell: {} wall vertices bulged, up to {farthest:.2} mm (compression up to {most:.2} mm)",
        moved.len()
    );
    assert!(moved.len() > 50, "{} bulged", moved.len());
    // Rubber on the plate stays put; no wall bulges into the plate (the file's single
    // precision aside), nor by more than the capped scale (1.5) times the deepest
    // compression.
    for &(d, clearance, c) in &moved {
        assert_eq!(c, 0.0, "a vertex on the plate bulged by {d} mm");
        assert!(
            clearance > -1e-3,
            "bulged {d} mm to {clearance} mm into the plate"
        );
    }
    assert!(
        farthest > 0.05 && farthest <= 1.5 * most + 1e-6,
        "{farthest} against {most}"
    );
}

#[test]
fn an_obstacle_that_cannot_be_right_is_refused() {
    let root = suite();
    let dir = root.join("bad_obstacle");
    std::fs::create_dir_all(&dir).unwrap();
    let (inner, tags) = ("../s/plate_30/inner.ply", "../s/plate_30/tags.csv");
    let through = plate_through_the_cloud(root)
        .map(|c| c.to_string())
        .join(",");
    let run = bad_apply(&dir, inner, tags, "a.ply", &["--obstacle", &through]);
    assert_clean_failure(
        &run,
        &format!("--obstacle {through}"),
        "beyond the obstacle",
    );
    // A point cloud is not an obstacle surface.
    let run = bad_apply(&dir, inner, tags, "a.ply", &["--obstacle", inner]);
    assert_clean_failure(&run, inner, "no faces");
    // Three numbers are neither a plane nor a file name one would mean.
    let run = bad_apply(&dir, inner, tags, "a.ply", &["--obstacle", "0,1,0"]);
    assert_eq!(run.code, 2, "{}", run.stderr);
    let run = bad_apply(&dir, inner, tags, "a.ply", &["--obstacle", "0,0,0,5"]);
    assert_eq!(run.code, 2, "{}", run.stderr);
}

#[test]
fn a_section_turn_fit_against_the_wrong_outside_is_refused() {
    let root = suite();
    let dir = root.join("bad_turn");
    std::fs::create_dir_all(&dir).unwrap();
    // The reference outer is in the scanner's frame, nowhere near this frame's estimate.
    let (inner, tags) = ("../s/plate_30/inner.ply", "../s/plate_30/tags.csv");
    let run = bad_apply(
        &dir,
        inner,
        tags,
        "turned.ply",
        &["--fit-section-turn", "../s/reference/outer.ply"],
    );
    assert_clean_failure(&run, "../s/reference/outer.ply", "measured outside");
    // A turn given and fitted at once is a usage error.
    let run = bad_apply(
        &dir,
        inner,
        tags,
        "turned.ply",
        &[
            "--fit-section-turn",
            "../s/plate_30/outer_measured.ply",
            "--section-turn",
            "0.4",
        ],
    );
    assert_eq!(run.code, 2, "{}", run.stderr);
}

#[test]
fn each_side_of_the_centreline_takes_its_own_section_turn() {
    let dir = suite();
    // Fitted side by side on the plate (a load on the centre): both sides turn alike, as
    // the one turn does (+0.4…0.5), and the fit says how to give it. With the nodes on their
    // sections, as in `the_section_turn_is_fitted_to_a_measured_outside`.
    let run = apply_plate_30(
        dir,
        "sides.ply",
        &[
            "--nodes-on-sections",
            "--fit-section-turn",
            "s/plate_30/outer_measured.ply",
            "--turn-per-side",
            "--json",
            "sides.json",
        ],
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let json = read_json(dir, "sides.json");
    let turn = &json["section_turn"];
    // A number when no turn by side beat the one turn (JSON writes a uniform turn so).
    let (minus_v, plus_v, given) = match turn.as_f64() {
        Some(one) => (one, one, format!("{one:.2}")),
        None => {
            let (minus_v, plus_v) = (
                turn["minus_v"].as_f64().unwrap(),
                turn["plus_v"].as_f64().unwrap(),
            );
            (minus_v, plus_v, format!("{minus_v:.2},{plus_v:.2}"))
        }
    };
    eprintln!("plate:30 sides: {minus_v:+.3} (v < 0), {plus_v:+.3} (v > 0)");
    assert!((0.2..=0.8).contains(&minus_v) && (0.2..=0.8).contains(&plus_v));
    assert!((minus_v - plus_v).abs() < 0.25, "{turn}");
    assert!(
        run.stdout.contains(&format!("--section-turn {given}")),
        "{}",
        run.stdout
    );
    // Given side by side, the same turn twice is the one turn.
    for (out, turn) in [("uniform.ply", "0.45"), ("twice.ply", "0.45,0.45")] {
        let run = apply_plate_30(dir, out, &["--section-turn", turn]);
        assert_eq!(run.code, 0, "{}", run.stderr);
    }
    let read = |f: &str| treadmap_io::read_scan(&dir.join(f)).unwrap().mesh;
    assert_eq!(
        read("uniform.ply").positions(),
        read("twice.ply").positions()
    );
    // Not a turn, or more than two, or the per-side fit without a fit.
    for bad in [
        &["--section-turn", "0.4,1.5"][..],
        &["--section-turn", "0.1,0.2,0.3"],
        &["--turn-per-side"],
    ] {
        let run = apply_plate_30(dir, "bad_turn.ply", bad);
        assert_eq!(run.code, 2, "{bad:?}: {}", run.stderr);
        assert!(!dir.join("bad_turn.ply").exists());
    }
}

fn synthetic_frame() -> (treadmap::bake::ThicknessMap, PointCloud, TagSet) {
    let model = TyreModel::new(&TyreSpec::agri()).unwrap();
    let options = SynthOptions::coarse();
    let reference = generate_reference(&model, &options.reference, 4).unwrap();
    let map = bake(
        BakeInput {
            inner: &reference.inner,
            outer: &reference.outer,
            tags: &reference.tags,
        },
        &BakeParams::default(),
    )
    .unwrap()
    .map;
    let case = generate_case(&model, &Scenario::parse("plate:20").unwrap(), &options, 4).unwrap();
    (map, case.inner_cloud, case.tags)
}

fn estimate(map: &treadmap::bake::ThicknessMap, cloud: &[Point], tags: &TagSet) -> TriangleMesh {
    let mut estimator = Estimator::new(map, None, ApplySettings::default()).unwrap();
    estimator.estimate(cloud, tags).unwrap().mesh
}

/// One estimator, frames with and without unmatched (NaN) pixels in turn: each estimate is
/// the one of its measured points alone.
#[test]
fn an_estimator_leaves_out_non_finite_points_frame_after_frame() {
    let (map, cloud, tags) = synthetic_frame();
    let measured = &cloud.positions;
    let unmatched = Point::new(f64::NAN, 0.0, f64::INFINITY);
    let organized: Vec<Point> = measured
        .iter()
        .enumerate()
        .flat_map(|(k, p)| (k % 4 == 0).then_some(unmatched).into_iter().chain([*p]))
        .collect();
    let mut estimator = Estimator::new(&map, None, ApplySettings::default()).unwrap();
    let plain = estimator.estimate(measured, &tags).unwrap();
    assert_eq!(plain.summary.points_non_finite, 0);
    for frame in 0..3 {
        let points = if frame == 1 { measured } else { &organized };
        let estimate = estimator.estimate(points, &tags).unwrap();
        assert_eq!(
            estimate.mesh.vertices.positions, plain.mesh.vertices.positions,
            "frame {frame}"
        );
        let left_out = points.len() - measured.len();
        assert_eq!(estimate.summary.points_non_finite, left_out);
        assert_eq!(estimate.summary.points, points.len());
        assert_eq!(estimate.summary.points_used, plain.summary.points_used);
    }
    let all_unmatched = vec![unmatched; 100];
    assert!(matches!(
        estimator.estimate(&all_unmatched, &tags),
        Err(treadmap::apply::ApplyError::NoFinitePoints)
    ));
}

/// A frame's cloud and tags as a camera at `moved_from_camera` sees them.
fn seen_from(
    moved_from_camera: &Isometry3<f64>,
    cloud: &[Point],
    tags: &TagSet,
) -> (Vec<Point>, TagSet) {
    let moved_cloud = cloud.iter().map(|p| moved_from_camera * p).collect();
    let moved_tags = TagSet::new(
        tags.iter()
            .map(|t| Tag {
                id: t.id,
                centre: moved_from_camera * t.centre,
                normal: None,
            })
            .collect(),
    )
    .unwrap();
    (moved_cloud, moved_tags)
}

/// Clones of one estimator, estimating frames side by side on rayon's threads and in either
/// order: each estimate is the one a fresh estimator makes of its frame alone, to the bit.
#[test]
fn frames_side_by_side_on_clones_are_each_frame_s_own_estimate() {
    let (map, cloud, tags) = synthetic_frame();
    // The second frame: the first seen by a camera placed elsewhere.
    let elsewhere_from_camera = Isometry3::from_parts(
        Translation3::new(40.0, -25.0, 10.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3),
    );
    let (moved, moved_tags) = seen_from(&elsewhere_from_camera, &cloud.positions, &tags);
    let frames = [(&cloud.positions[..], &tags), (&moved[..], &moved_tags)];
    let alone: Vec<Vec<Point>> = frames
        .iter()
        .map(|(points, tags)| estimate(&map, points, tags).vertices.positions)
        .collect();
    assert_ne!(alone[0], alone[1]);
    let estimator = Estimator::new(&map, None, ApplySettings::default()).unwrap();
    let mut workers: Vec<(Estimator, FrameEstimate)> = (0..frames.len())
        .map(|_| (estimator.clone(), FrameEstimate::default()))
        .collect();
    for round in 0..2 {
        let done: Vec<(usize, Vec<Point>)> = workers
            .par_iter_mut()
            .enumerate()
            .map(|(w, (estimator, frame))| {
                let k = (w + round) % frames.len();
                let (points, tags) = frames[k];
                estimator.estimate_into(points, tags, frame).unwrap();
                (k, estimator.mesh_of(frame).mesh.vertices.positions)
            })
            .collect();
        for (k, positions) in done {
            assert!(positions == alone[k], "round {round}, frame {k}");
        }
    }
}

#[test]
fn estimate_does_not_depend_on_the_measurement_frame() {
    let (map, cloud, tags) = synthetic_frame();
    let first = estimate(&map, &cloud.positions, &tags);
    let moved_from_camera = Isometry3::from_parts(
        Translation3::new(-812.5, 140.25, 377.0),
        UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(0.3, -1.0, 0.7)),
            2.1,
        ),
    );
    let (moved_cloud, moved_tags) = seen_from(&moved_from_camera, &cloud.positions, &tags);
    let second = estimate(&map, &moved_cloud, &moved_tags);
    assert_eq!(first.vertices.len(), second.vertices.len());
    assert!(first.vertices.len() > 10_000);
    let back = moved_from_camera.inverse();
    let worst = first
        .vertices
        .positions
        .iter()
        .zip(&second.vertices.positions)
        .map(|(a, b)| (a - back * b).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "frame independence: worst {worst:.3e} mm over {} vertices",
        first.vertices.len()
    );
    assert!(worst < 1e-6, "worst {worst} mm");
}

/// Writes `cloud` as an ascii XYZ file in `dir`.
fn write_cloud(dir: &Path, name: &str, points: &[[f64; 3]]) -> PathBuf {
    let text: String = points
        .iter()
        .map(|p| format!("{} {} {}\n", p[0], p[1], p[2]))
        .collect();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn case_points(dir: &Path) -> Vec<[f64; 3]> {
    treadmap_io::read_scan(&dir.join("s/plate_30/inner.ply"))
        .unwrap()
        .mesh
        .vertices
        .positions
        .iter()
        .map(|p| [p.x, p.y, p.z])
        .collect()
}

fn case_tag_lines(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("s/plate_30/tags.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with(|c: char| c.is_ascii_digit()))
        .map(str::to_string)
        .collect()
}

fn bad_apply(dir: &Path, inner: &str, tags: &str, out: &str, extra: &[&str]) -> common::Output {
    let mut args = vec![
        "apply",
        "--map",
        "../map.tif",
        "--inner",
        inner,
        "--tags",
        tags,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    let run = treadmap(&args, dir);
    assert!(!dir.join(out).exists(), "{out} was written");
    run
}

/// Normal of the plane through the tags (the tyre's centre plane).
fn tags_plane_normal(lines: &[String]) -> Vector3<f64> {
    let points: Vec<Vector3<f64>> = lines
        .iter()
        .map(|l| {
            let c: Vec<f64> = l
                .split(',')
                .skip(1)
                .take(3)
                .map(|x| x.parse().unwrap())
                .collect();
            Vector3::new(c[0], c[1], c[2])
        })
        .collect();
    let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let covariance = points
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<nalgebra::Matrix3<f64>>();
    let eigen = covariance.symmetric_eigen();
    let k = eigen.eigenvalues.imin();
    eigen.eigenvectors.column(k).into_owned()
}

#[test]
fn bad_input_is_refused_with_no_output() {
    let root = suite();
    let dir = root.join("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let points = case_points(root);
    let tags = case_tag_lines(root);
    write_cloud(&dir, "inner.xyz", &points);
    let header = "id,x,y,z\n";

    std::fs::write(
        dir.join("two.csv"),
        format!("{header}{}\n{}\n", tags[0], tags[1]),
    )
    .unwrap();
    let run = bad_apply(&dir, "inner.xyz", "two.csv", "a.ply", &[]);
    assert_clean_failure(&run, "two.csv", "at least 3");

    let unknown = tags[0].replacen(tags[0].split(',').next().unwrap(), "999", 1);
    std::fs::write(
        dir.join("unknown.csv"),
        format!("{header}{}\n{unknown}\n", tags[1..].join("\n")),
    )
    .unwrap();
    let run = bad_apply(&dir, "inner.xyz", "unknown.csv", "b.ply", &[]);
    assert_clean_failure(&run, "unknown.csv", "not in the map");

    let metres: Vec<[f64; 3]> = points.iter().map(|p| p.map(|c| c * 1e-3)).collect();
    write_cloud(&dir, "metres.xyz", &metres);
    let run = bad_apply(&dir, "metres.xyz", "../s/plate_30/tags.csv", "c.ply", &[]);
    assert_clean_failure(&run, "metres.xyz", "metres");

    // The right tags, but the cloud 200 mm along the axle (the tags' plane normal): not the
    // liner the tags are on.
    let axle = tags_plane_normal(&tags);
    let far: Vec<[f64; 3]> = points
        .iter()
        .map(|p| {
            [
                p[0] + 200.0 * axle.x,
                p[1] + 200.0 * axle.y,
                p[2] + 200.0 * axle.z,
            ]
        })
        .collect();
    write_cloud(&dir, "far.xyz", &far);
    let run = bad_apply(&dir, "far.xyz", "../s/plate_30/tags.csv", "d.ply", &[]);
    assert_clean_failure(&run, "far.xyz", "");

    std::fs::write(dir.join("nan.xyz"), "nan nan nan\n".repeat(1000)).unwrap();
    let run = bad_apply(&dir, "nan.xyz", "../s/plate_30/tags.csv", "e.ply", &[]);
    assert_clean_failure(
        &run,
        "nan.xyz",
        "none of its 1000 points has finite coordinates",
    );

    // A section turn beyond ±1 is a usage error.
    let run = treadmap(
        &[
            "apply",
            "--map",
            "../map.tif",
            "--inner",
            "inner.xyz",
            "--tags",
            "../s/plate_30/tags.csv",
            "--out",
            "g.ply",
            "--section-turn",
            "2",
        ],
        &dir,
    );
    assert_eq!(run.code, 2, "{}", run.stderr);
    assert!(!dir.join("g.ply").exists());

    // Scrambled ids: each tag carries its neighbour's id three places on.
    let scrambled: Vec<String> = tags
        .iter()
        .zip(tags.iter().cycle().skip(3))
        .map(|(line, other)| {
            let id = other.split(',').next().unwrap();
            let rest = line.split_once(',').unwrap().1;
            format!("{id},{rest}")
        })
        .collect();
    std::fs::write(
        dir.join("scrambled.csv"),
        format!("{header}{}\n", scrambled.join("\n")),
    )
    .unwrap();
    let run = bad_apply(&dir, "inner.xyz", "scrambled.csv", "f.ply", &[]);
    assert_clean_failure(&run, "scrambled.csv", "");
}

/// Writes a frame list `name` into `dir` and runs `apply --frames` on it into `out`.
fn apply_frames(dir: &Path, name: &str, list: &str, out: &str, extra: &[&str]) -> common::Output {
    std::fs::write(dir.join(name), list).unwrap();
    let mut args = vec![
        "apply",
        "--map",
        "../map.tif",
        "--frames",
        name,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    treadmap(&args, dir)
}

/// A frame list line of the suite's plate:30 case, seen from a folder inside the suite.
const CASE_FRAME: &str = "../s/plate_30/inner.ply,../s/plate_30/tags.csv";

/// An organized cloud (one point per camera pixel) marks its unmatched pixels with NaN or
/// infinity: they are left out and counted, and the estimate is the one of the measured
/// points alone, for one frame and in a frame list.
#[test]
fn an_organized_cloud_s_unmatched_pixels_are_left_out_and_counted() {
    let root = suite();
    let dir = root.join("organized");
    std::fs::create_dir_all(&dir).unwrap();
    let points = case_points(root);
    write_cloud(&dir, "measured.xyz", &points);
    // Every third pixel unmatched, in the forms exporters write.
    const UNMATCHED: [&str; 4] = ["nan nan nan", "NaN NaN NaN", "0 nan 0", "inf -inf inf"];
    let mut text = String::new();
    let mut unmatched = 0;
    for (k, p) in points.iter().enumerate() {
        if k % 3 == 0 {
            text.push_str(UNMATCHED[unmatched % UNMATCHED.len()]);
            text.push('\n');
            unmatched += 1;
        }
        text.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
    }
    std::fs::write(dir.join("organized.xyz"), text).unwrap();

    let estimate = |inner: &str, out: &str| {
        let run = treadmap(
            &[
                "apply",
                "--map",
                "../map.tif",
                "--inner",
                inner,
                "--tags",
                "../s/plate_30/tags.csv",
                "--out",
                out,
                "--json",
                &format!("{out}.json"),
            ],
            &dir,
        );
        assert_eq!(run.code, 0, "{}", run.stderr);
        run
    };
    let measured = estimate("measured.xyz", "measured.ply");
    let organized = estimate("organized.xyz", "organized.ply");
    let positions = |name: &str| {
        treadmap_io::read_scan(&dir.join(name))
            .unwrap()
            .mesh
            .vertices
            .positions
    };
    assert_eq!(positions("organized.ply"), positions("measured.ply"));
    let given = points.len() + unmatched;
    assert!(
        organized.stdout.contains(&format!(
            " of {given} ({unmatched} with non-finite coordinates left out)"
        )),
        "{}",
        organized.stdout
    );
    assert!(
        !measured.stdout.contains("non-finite"),
        "{}",
        measured.stdout
    );
    let summary = |name: &str| read_json(&dir, name)["summary"].clone();
    let (plain, with_pixels) = (summary("measured.ply.json"), summary("organized.ply.json"));
    assert_eq!(with_pixels["points_non_finite"], unmatched);
    assert_eq!(with_pixels["points"], given);
    assert_eq!(plain["points_non_finite"], 0);
    for field in ["points_used", "points_rejected", "nodes_valid"] {
        assert_eq!(with_pixels[field], plain[field], "{field}");
    }

    // In a frame list, frames.csv counts them.
    let list = "inner,tags,name\norganized.xyz,../s/plate_30/tags.csv,f\n";
    let run = apply_frames(&dir, "list.csv", list, "frames", &[]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let table = std::fs::read_to_string(dir.join("frames/frames.csv")).unwrap();
    let rows: Vec<Vec<&str>> = table.lines().map(|l| l.split(',').collect()).collect();
    let column = rows[0]
        .iter()
        .position(|c| *c == "points_non_finite")
        .expect("a points_non_finite column");
    assert_eq!(rows[1][column], unmatched.to_string(), "{table}");
    assert_eq!(positions("frames/f.ply"), positions("measured.ply"));
}

/// `--frames`: one map, many frames; the estimates are the single-frame command's, and a
/// frame that fails stops the run with nothing written.
#[test]
fn a_frame_list_estimates_every_frame_with_one_map() {
    let root = suite();
    let dir = root.join("frames");
    std::fs::create_dir_all(&dir).unwrap();
    let tags = case_tag_lines(root);
    let list = format!(
        "# two frames of the same case\ninner,tags,name\n{CASE_FRAME},first\n{CASE_FRAME},second\n"
    );
    let run = apply_frames(&dir, "list.csv", &list, "estimates", &[]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("wrote 2 estimates"), "{}", run.stdout);
    // Side by side on a machine of more than one thread (rayon's pool), else one at a time.
    let at_once = if rayon::current_num_threads() > 1 {
        "frames/s with reading and writing, 2 side by side;"
    } else {
        "frames/s with reading and writing, one at a time;"
    };
    assert!(run.stdout.contains(at_once), "{}", run.stdout);
    let single = apply(root, "map", "single.ply");
    assert!(single.contains("wrote"), "{single}");
    let vertices = |path: &Path| {
        treadmap_io::read_scan(path)
            .unwrap()
            .mesh
            .vertices
            .positions
    };
    let expected = vertices(&root.join("single.ply"));
    for name in ["first", "second"] {
        assert_eq!(
            vertices(&dir.join(format!("estimates/{name}.ply"))),
            expected,
            "{name}"
        );
    }
    let table = std::fs::read_to_string(dir.join("estimates/frames.csv")).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 3, "{table}");
    assert!(rows[0].starts_with("name,inner,vertices,"), "{table}");
    assert!(rows[1].starts_with(&format!(
        "first,../s/plate_30/inner.ply,{},",
        expected.len()
    )));

    // The second frame sees two tags: the run stops naming its tags file and its line, and
    // the output folder of the first run is as it was.
    std::fs::write(
        dir.join("two.csv"),
        format!("id,x,y,z\n{}\n{}\n", tags[0], tags[1]),
    )
    .unwrap();
    let bad =
        format!("inner,tags,name\n{CASE_FRAME},first\n../s/plate_30/inner.ply,two.csv,second\n");
    let before = std::fs::read_dir(dir.join("estimates")).unwrap().count();
    let run = apply_frames(&dir, "bad.csv", &bad, "estimates", &[]);
    assert_clean_failure(&run, "two.csv", "bad.csv line 3, frame 2 of 2");
    assert_eq!(
        std::fs::read_dir(dir.join("estimates")).unwrap().count(),
        before
    );
    let run = apply_frames(&dir, "bad.csv", &bad, "new", &[]);
    assert_eq!(run.code, 1, "{}", run.stderr);
    assert!(
        !dir.join("new").exists(),
        "a failed run left its output folder"
    );
    // Two failing frames estimated side by side: the first in the list is the one named,
    // whichever core finishes first.
    let both_bad = "inner,tags,name\n../s/plate_30/inner.ply,two.csv,first\nmissing.ply,../s/plate_30/tags.csv,second\n";
    let run = apply_frames(&dir, "both_bad.csv", both_bad, "new", &[]);
    assert_clean_failure(&run, "two.csv", "both_bad.csv line 2, frame 1 of 2");
    assert!(!run.stderr.contains("missing.ply"), "{}", run.stderr);
    assert!(!dir.join("new").exists());

    // --frames with --inner is a usage error; a list naming two frames alike is refused.
    let run = apply_frames(&dir, "list.csv", &list, "o", &["--inner", "x.ply"]);
    assert_eq!(run.code, 2, "{}", run.stderr);
    let same = format!("inner,tags\n{CASE_FRAME}\n../s/plate_30/inner.ply,two.csv\n");
    let run = apply_frames(&dir, "same.csv", &same, "o", &[]);
    assert_clean_failure(&run, "same.csv", "also line 2");
    assert!(!dir.join("o").exists());
}

/// `--frames` with an `obstacle` column: each frame stands on its own (a plane, a mesh, or
/// `--obstacle`'s when the cell is empty), and a frame whose obstacle cannot be right stops
/// the run with its line.
#[test]
fn each_frame_of_a_list_stands_on_its_own_obstacle() {
    let root = suite();
    let dir = root.join("frames_obstacle");
    std::fs::create_dir_all(&dir).unwrap();
    let plane = plate_plane(root, 1.0).replace(',', " ");
    let list = format!(
        "inner,tags,name,obstacle\n{CASE_FRAME},on_plane,{plane}\n{CASE_FRAME},on_mesh,../s/plate_30/obstacle.ply\n{CASE_FRAME},free,\n"
    );
    let run = apply_frames(&dir, "list.csv", &list, "estimates", &[]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let mesh = |name: &str| {
        treadmap_io::read_scan(&dir.join(format!("estimates/{name}.ply")))
            .unwrap()
            .mesh
    };
    let has_compression =
        |m: &TriangleMesh| m.vertices.fields.iter().any(|f| f.name == "compression");
    let (on_plane, on_mesh, free) = (mesh("on_plane"), mesh("on_mesh"), mesh("free"));
    assert!(has_compression(&on_plane) && has_compression(&on_mesh));
    assert!(!has_compression(&free));
    let largest_gap = |a: &TriangleMesh, b: &TriangleMesh| {
        a.positions()
            .iter()
            .zip(b.positions())
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max)
    };
    assert!(largest_gap(&on_plane, &on_mesh) < 2e-3);
    // The free frame is the single-frame command's estimate without an obstacle; the pressed
    // ones moved where the plate stops them.
    let single = apply_plate_30(root, "frames_obstacle/single_free.ply", &[]);
    assert_eq!(single.code, 0, "{}", single.stderr);
    let single = treadmap_io::read_scan(&dir.join("single_free.ply"))
        .unwrap()
        .mesh;
    assert_eq!(free.vertices.positions, single.vertices.positions);
    assert!(largest_gap(&on_plane, &free) > 1.0);
    let table = std::fs::read_to_string(dir.join("estimates/frames.csv")).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert!(rows[0].ends_with(",pressed,max_compression_mm"), "{table}");
    assert!(
        rows[3].ends_with(",,"),
        "the free frame has no obstacle: {table}"
    );

    // An empty cell takes --obstacle's.
    let run = apply_frames(
        &dir,
        "list.csv",
        &list,
        "estimates_default",
        &["--obstacle", "../s/plate_30/obstacle.ply"],
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let defaulted = treadmap_io::read_scan(&dir.join("estimates_default/free.ply"))
        .unwrap()
        .mesh;
    assert!(largest_gap(&defaulted, &on_mesh) < 1e-9);

    // The plate moved through the liner on the second frame: nothing is written.
    let through = plate_through_the_cloud(root)
        .map(|c| c.to_string())
        .join(" ");
    let bad = format!(
        "inner,tags,name,obstacle\n{CASE_FRAME},first,{plane}\n{CASE_FRAME},second,{through}\n"
    );
    let run = apply_frames(&dir, "bad.csv", &bad, "bad_estimates", &[]);
    assert_eq!(run.code, 1, "{}", run.stderr);
    assert!(
        run.stderr.contains("beyond the obstacle") && run.stderr.contains("line 3"),
        "{}",
        run.stderr
    );
    assert!(!dir.join("bad_estimates").exists());
}

/// `tags.csv` of `from` written to `to` with every id turned back by `by` round `count` (ids
/// still increasing round the circle, from another tag).
fn turn_tag_ids(dir: &Path, from: &str, to: &str, by: usize, count: usize) {
    let text = std::fs::read_to_string(dir.join(from)).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let mut rows: Vec<(usize, String)> = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (id, rest) = l.split_once(',').unwrap();
            let id: usize = id.parse().unwrap();
            ((id + count - by) % count, rest.to_string())
        })
        .collect();
    rows.sort_unstable_by_key(|r| r.0);
    let body: String = rows
        .iter()
        .map(|(id, rest)| format!("{id},{rest}\n"))
        .collect();
    std::fs::write(dir.join(to), format!("{header}\n{body}")).unwrap();
}

fn tag_ids(dir: &Path, file: &str) -> Vec<usize> {
    let text = std::fs::read_to_string(dir.join(file)).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_view_across_the_charts_seam_is_estimated_as_any_other() {
    // The wheel's x axis, and with it u = 0, points at the lowest tag id: turning the ids so
    // that a tag in the middle of the camera's view is the lowest puts the chart's seam
    // through the view.
    let dir = suite();
    let count = tag_ids(dir, "s/reference/tags.csv").iter().max().unwrap() + 1;
    let mut seen = tag_ids(dir, "s/plate_30/tags.csv");
    seen.sort_unstable();
    let middle = seen[seen.len() / 2];
    turn_tag_ids(
        dir,
        "s/reference/tags.csv",
        "seam_reference_tags.csv",
        middle,
        count,
    );
    turn_tag_ids(dir, "s/plate_30/tags.csv", "seam_tags.csv", middle, count);
    bake_suite(dir, "seam_reference_tags.csv", "seam_map.tif", &[]);
    for method in ["map", "shell"] {
        let mut rms = Vec::new();
        for (map, tags, out) in [
            (
                "map.tif",
                "s/plate_30/tags.csv",
                format!("unseamed_{method}.ply"),
            ),
            (
                "seam_map.tif",
                "seam_tags.csv",
                format!("seamed_{method}.ply"),
            ),
        ] {
            let mut args = vec![
                "apply",
                "--map",
                map,
                "--inner",
                "s/plate_30/inner.ply",
                "--tags",
                tags,
                "--out",
                &out,
                "--method",
                method,
                "--obstacle",
                "s/plate_30/obstacle.ply",
            ];
            if method == "shell" {
                args.extend(["--reference-outer", "s/reference/outer.ply"]);
            }
            let run = treadmap(&args, dir);
            assert_eq!(run.code, 0, "{method} on {map}: {}", run.stderr);
            rms.push(against_truth(dir, &out)["rms_mm"].as_f64().unwrap());
        }
        let u = field_of(dir, &format!("seamed_{method}.ply"), "u");
        let (lo, hi) = u
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        eprintln!(
            "plate:30 {method}: RMS {:.3} mm, across the seam {:.3} mm (u {lo:.0}..{hi:.0})",
            rms[0], rms[1]
        );
        // The view (a few hundred mm) lies at both ends of the chart.
        assert!(
            hi - lo > 1000.0,
            "{method}: u {lo}..{hi} is not across the seam"
        );
        assert!(
            (rms[1] - rms[0]).abs() < 0.05 * rms[0],
            "{method}: RMS {} mm across the seam, {} mm away from it",
            rms[1],
            rms[0]
        );
    }
}
