//! A tyre that is not built in: the passenger tyre of `treadmap-synth/tyres/passenger.json`
//! (205/55R16, blocks 8 mm deep, 4 mm lateral grooves, sipes; a smaller, shallower and finer
//! tread than either built-in tyre) through the whole method with the real binary — `synth
//! --tyre-spec`, `bake`, `apply` with each method, `compare` against the generator's truth.
//!
//! Reduced size (2.5 mm reference meshes, 120 000 camera points), bounds from issue 6's
//! "done when" (≥ 99 % of the map's vertices within 2.5 mm, RMS ≤ 0.8 mm; shell RMS ≤ 0.6 mm).
//! Reached: map 99.99 %, 0.27 mm; shell 99.90 %, 0.43 mm; constant 4.07 mm. The full-size
//! figures are in BENCHMARKS.md.

mod common;

use common::treadmap;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn tyres_folder() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../treadmap-synth/tyres")
}

fn passenger_spec() -> PathBuf {
    tyres_folder().join("passenger.json")
}

fn run(dir: &Path, args: &[&str]) -> String {
    let out = treadmap(args, dir);
    assert_eq!(out.code, 0, "{args:?}: {}", out.stderr);
    out.stdout
}

#[test]
fn a_passenger_tyre_from_a_spec_file_is_estimated_within_the_issue_s_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spec = passenger_spec();
    let spec = spec.to_str().unwrap();
    let wrote = run(
        d,
        &[
            "synth",
            "--tyre-spec",
            spec,
            "--coarse",
            "--resolution",
            "2.5",
            "--points",
            "120000",
            "--scenarios",
            "plate:15",
            "--out",
            "p",
        ],
    );
    assert!(wrote.contains("passenger"), "{wrote}");
    run(
        d,
        &[
            "bake",
            "--inner",
            "p/reference/inner.ply",
            "--outer",
            "p/reference/outer.ply",
            "--tags",
            "p/reference/tags.csv",
            "--out",
            "map.tif",
        ],
    );
    let mut error = Vec::new();
    for method in ["map", "shell", "constant"] {
        let out = format!("{method}.ply");
        let mut args = vec![
            "apply",
            "--map",
            "map.tif",
            "--inner",
            "p/plate_15/inner.ply",
            "--tags",
            "p/plate_15/tags.csv",
            "--obstacle",
            "p/plate_15/obstacle.ply",
            "--method",
            method,
            "--out",
            &out,
        ];
        if method == "shell" {
            args.extend(["--reference-outer", "p/reference/outer.ply"]);
        }
        run(d, &args);
        let json = format!("{method}.json");
        run(
            d,
            &[
                "compare",
                "--estimate",
                &out,
                "--measured",
                "p/plate_15/outer_truth.ply",
                "--align",
                "none",
                "--json",
                &json,
            ],
        );
        let v: Value = serde_json::from_slice(&std::fs::read(d.join(&json)).unwrap()).unwrap();
        let (within, rms) = (
            v["fraction_within"].as_f64().unwrap(),
            v["rms_mm"].as_f64().unwrap(),
        );
        eprintln!(
            "passenger plate:15 {method}: {:.2} % within 2.5 mm, RMS {rms:.3} mm",
            100.0 * within
        );
        error.push((within, rms));
    }
    let (map, shell, constant) = (error[0], error[1], error[2]);
    assert!(map.0 >= 0.99 && map.1 <= 0.5, "map {map:?}");
    assert!(shell.0 >= 0.99 && shell.1 <= 0.6, "shell {shell:?}");
    assert!(
        constant.1 > 5.0 * map.1,
        "constant {constant:?}, map {map:?}"
    );
}

#[test]
fn every_tyre_spec_in_the_repository_builds() {
    let dir = tempfile::tempdir().unwrap();
    let mut specs: Vec<PathBuf> = std::fs::read_dir(tyres_folder())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    specs.sort();
    assert!(specs.len() >= 2, "{specs:?}");
    for spec in &specs {
        let name = spec.file_stem().unwrap().to_str().unwrap();
        let wrote = run(
            dir.path(),
            &[
                "synth",
                "--tyre-spec",
                spec.to_str().unwrap(),
                "--coarse",
                "--resolution",
                "8",
                "--points",
                "2000",
                "--scenarios",
                "plate:10",
                "--out",
                name,
            ],
        );
        assert!(wrote.contains(name), "{wrote}");
    }
}
