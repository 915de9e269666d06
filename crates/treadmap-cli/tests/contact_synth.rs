//! `contact` on the synthetic plate scenarios against their ground truth — the issue's "done
//! when" figures. It synthesizes (with a 0.5 mm truth surface), bakes and estimates the
//! full-size agri and suv plates (about four minutes on two cores), so it is ignored in the
//! test suite; run it with:
//!
//! ```sh
//! cargo test --release -p treadmap-cli --test contact_synth -- --ignored --nocapture
//! ```
//!
//! Without `apply` it measures the truth surface (`outer_truth.ply`) as the estimate. The
//! estimates are measured as the demo measures them: pressed onto the scenario's obstacle
//! (`apply --obstacle`), then `contact --uncompressed` on the plane of the pressed vertices,
//! net area with the cloud's holes filled. Beside each, in brackets, the free estimate (no
//! obstacle, plane found in it), which is reported but not held to the targets: its face lies
//! beyond the plate by the compression, and no level of its own says where the plate was.
//! The table is printed whole before any target that is not met fails the test.

mod common;

use common::treadmap;
use serde_json::Value;
use std::path::Path;
use treadmap::contact::analytic::{PrintRendering, scan_footprint};
use treadmap::contact::{ContactOptions, Plane, measure_contact};
use treadmap_io::image::{RgbImage, write_png};

const DEFLECTIONS: [u32; 4] = [10, 20, 30, 40];
const TYRES: [&str; 2] = ["agri", "suv"];
/// The truth surface's mesh (mm): finer than the default 1.5 mm, whose facets cut the SUV's
/// contact 7–9 % short of `truth.json`'s exact area (0.5 mm: within 2.5 %).
const TRUTH_RESOLUTION_MM: &str = "0.5";
/// Net area within this of the truth for 20–40 mm (SPEC §7).
const AREA_TOLERANCE: f64 = 0.05;
const MIN_SHELL_IOU: f64 = 0.9;

/// The first `[A, B, C, D]` of an object with `"kind": "plate"` anywhere in the truth.
fn plate_plane(value: &Value) -> Option<[f64; 4]> {
    match value {
        Value::Object(map) => {
            if map.get("kind").and_then(Value::as_str) == Some("plate") {
                let plane: Option<Vec<f64>> =
                    serde_json::from_value(map.get("plane")?.clone()).ok();
                return plane?.try_into().ok();
            }
            map.values().find_map(plate_plane)
        }
        Value::Array(items) => items.iter().find_map(plate_plane),
        _ => None,
    }
}

/// The first number whose key path names a net contact area (not a gross one).
fn truth_net_area(value: &Value, path: &str) -> Option<f64> {
    match value {
        Value::Object(map) => map.iter().find_map(|(k, v)| {
            let p = format!("{path}.{k}").to_lowercase();
            if let Some(x) = v.as_f64()
                && p.contains("contact")
                && p.contains("area")
                && !p.contains("gross")
            {
                return Some(x);
            }
            truth_net_area(v, &p)
        }),
        _ => None,
    }
}

fn has_command(name: &str, dir: &Path) -> bool {
    treadmap(&[name, "--help"], dir).code == 0
}

fn contact_json(dir: &Path, estimate: &Path, plane: Option<[f64; 4]>, extra: &[&str]) -> Value {
    let json = dir.join("contact.json");
    let plane_text = plane.map(|p| p.map(|c| c.to_string()).join(","));
    let mut args = vec![
        "contact".to_string(),
        "--estimate".into(),
        estimate.display().to_string(),
        "--json".into(),
        json.display().to_string(),
    ];
    if let Some(p) = &plane_text {
        args.extend(["--plane".into(), p.clone()]);
    }
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = treadmap(&refs, dir);
    assert_eq!(out.code, 0, "{}", out.stderr);
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

fn real_area(json: &Value) -> f64 {
    json["real_contact"]["net_area_mm2"].as_f64().unwrap_or(0.0)
}

/// The real contact's net area with the cloud's holes inside its outline filled, as the demo
/// reports an estimate's.
fn real_area_with_holes(json: &Value) -> f64 {
    json["real_contact"]["net_area_with_holes_mm2"]
        .as_f64()
        .unwrap_or(0.0)
}

#[test]
#[ignore = "full-size synth, bake and apply of two tyres: about four minutes; run with --ignored"]
fn plate_scenarios_against_truth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenarios = DEFLECTIONS.map(|x| format!("plate:{x}")).join(",");
    let with_estimates = has_command("apply", d) && has_command("bake", d);
    println!(
        "| tyre, deflection | truth net mm² | truth surface: real / 2 mm band | map (print IoU; where measured) [free] | shell (print IoU; where measured) [free] | constant (print IoU; where measured) [free] |"
    );
    let mut unmet: Vec<String> = Vec::new();
    for tyre in TYRES {
        let synth = d.join(format!("synth_{tyre}"));
        let map = d.join(format!("map_{tyre}.tiff"));
        let out = treadmap(
            &[
                "synth",
                "--tyre",
                tyre,
                "--scenarios",
                &scenarios,
                "--truth-resolution",
                TRUTH_RESOLUTION_MM,
                "--out",
                &synth.display().to_string(),
                "--seed",
                "1",
            ],
            d,
        );
        assert_eq!(out.code, 0, "synth {tyre}: {}", out.stderr);
        if with_estimates {
            let reference = synth.join("reference");
            let out = treadmap(
                &[
                    "bake",
                    "--inner",
                    &reference.join("inner.ply").display().to_string(),
                    "--outer",
                    &reference.join("outer.ply").display().to_string(),
                    "--tags",
                    &reference.join("tags.csv").display().to_string(),
                    "--out",
                    &map.display().to_string(),
                ],
                d,
            );
            assert_eq!(out.code, 0, "bake {tyre}: {}", out.stderr);
        }
        plate_rows(d, tyre, &synth, &map, with_estimates, &mut unmet);
    }
    assert!(unmet.is_empty(), "targets not met: {unmet:?}");
}

/// The table's rows of one tyre's plates; targets not met are added to `unmet`.
fn plate_rows(
    d: &Path,
    tyre: &str,
    synth: &Path,
    map: &Path,
    with_estimates: bool,
    unmet: &mut Vec<String>,
) {
    let mut last_area = 0.0;
    for deflection in DEFLECTIONS {
        let scenario = synth.join(format!("plate_{deflection}"));
        let truth: Value =
            serde_json::from_str(&std::fs::read_to_string(scenario.join("truth.json")).unwrap())
                .unwrap();
        let plane = plate_plane(&truth).expect("truth.json names the plate's plane");
        let truth_area = truth_net_area(&truth, "").expect("truth.json has a net contact area");
        let outer_truth = scenario.join("outer_truth.ply");
        let on_truth = contact_json(d, &outer_truth, Some(plane), &[]);
        let auto_on_truth = contact_json(d, &outer_truth, None, &[]);
        let error = |area: f64| (area - truth_area) / truth_area;
        let truth_error = error(real_area(&on_truth));
        let auto_error = error(real_area(&auto_on_truth));
        let band_error = error(on_truth["net_area_mm2"].as_f64().unwrap());
        let mut row = format!(
            "| {tyre} {deflection} mm | {truth_area:.0} | {:+.1} % (auto plane {:+.1} %) / {:+.1} % |",
            100.0 * truth_error,
            100.0 * auto_error,
            100.0 * band_error
        );
        if deflection >= 20 && truth_error.abs() >= AREA_TOLERANCE {
            unmet.push(format!("{tyre} plate:{deflection} truth surface area"));
        }
        assert!(
            real_area(&on_truth) > last_area,
            "area grows with deflection: {row}"
        );
        last_area = real_area(&on_truth);

        if with_estimates {
            // A print of the truth contact, scanned with noise, a smudge and a turn.
            let truth_mesh = treadmap_io::read_scan(&outer_truth).unwrap().mesh;
            let patch = measure_contact(
                &truth_mesh,
                &ContactOptions {
                    plane: Plane::from_coefficients(plane),
                    ..ContactOptions::default()
                },
            )
            .unwrap();
            let rendering = PrintRendering::default();
            let scan = scan_footprint(&patch.raster, &patch.real_contact_mask, &rendering);
            let image = RgbImage::from_luminance(scan.width, scan.height, &scan.luminance);
            write_png(&d.join("print.png"), &image).unwrap();
            for method in ["map", "shell", "constant"] {
                let pressed = estimate(d, synth, map, &scenario, method, true);
                let free = estimate(d, synth, map, &scenario, method, false);
                let print = [
                    "--uncompressed",
                    "--print",
                    "print.png",
                    "--print-dpi",
                    "100",
                ];
                let json = contact_json(d, &pressed, None, &print);
                let e = error(real_area_with_holes(&json));
                let iou = json["print"]["iou"].as_f64().unwrap();
                // Reported, not held to the target: the ink over the cloud's holes left out.
                let measured_iou = json["print"]["iou_where_measured"]
                    .as_f64()
                    .unwrap_or(f64::NAN);
                let free_json = contact_json(d, &free, None, &["--uncompressed"]);
                let free_e = error(real_area_with_holes(&free_json));
                row += &format!(
                    " {:+.1} % ({iou:.3}; {measured_iou:.3} where measured) [{:+.1} %] |",
                    100.0 * e,
                    100.0 * free_e
                );
                if deflection >= 20 && method != "constant" && e.abs() >= AREA_TOLERANCE {
                    unmet.push(format!(
                        "{tyre} plate:{deflection} {method} area {:+.1} %",
                        100.0 * e
                    ));
                }
                if method == "shell" && iou < MIN_SHELL_IOU {
                    unmet.push(format!(
                        "{tyre} plate:{deflection} shell print IoU {iou:.3}"
                    ));
                }
            }
        }
        println!("{row}");
    }
}

/// `apply --method METHOD` on a scenario, pressed onto its obstacle or free; the estimate's path.
fn estimate(
    dir: &Path,
    synth: &Path,
    map: &Path,
    scenario: &Path,
    method: &str,
    pressed: bool,
) -> std::path::PathBuf {
    let kind = if pressed { "pressed" } else { "free" };
    let estimate = dir.join(format!("estimate_{method}_{kind}.ply"));
    let mut args = vec![
        "apply".to_string(),
        "--map".into(),
        map.display().to_string(),
        "--inner".into(),
        scenario.join("inner.ply").display().to_string(),
        "--tags".into(),
        scenario.join("tags.csv").display().to_string(),
        "--out".into(),
        estimate.display().to_string(),
        "--method".into(),
        method.into(),
    ];
    if method == "shell" {
        args.extend([
            "--reference-outer".into(),
            synth.join("reference/outer.ply").display().to_string(),
        ]);
    }
    if pressed {
        args.extend([
            "--obstacle".into(),
            scenario.join("obstacle.ply").display().to_string(),
        ]);
    }
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = treadmap(&refs, dir);
    assert_eq!(out.code, 0, "apply {method} ({kind}): {}", out.stderr);
    estimate
}
