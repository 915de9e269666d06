//! `treadmap synth` end to end: the SPEC layout, every file readable by `treadmap info`, the
//! same seed giving the same bytes, and bad input refused cleanly.

mod common;

use common::{assert_clean_failure, treadmap};
use std::collections::BTreeMap;
use std::path::Path;

const CASE_FILES: [&str; 5] = [
    "inner.ply",
    "tags.csv",
    "outer_measured.ply",
    "outer_truth.ply",
    "truth.json",
];
const REFERENCE_FILES: [&str; 5] = [
    "inner.ply",
    "outer.ply",
    "tags.csv",
    "truth.json",
    "tyre.json",
];

/// Small, fast settings.
fn fast(dir: &Path, out: &str, seed: &str, extra: &[&str]) -> common::Output {
    let mut args = vec![
        "synth",
        "--tyre",
        "suv",
        "--scenarios",
        "none,plate:20,long-cleat:15:40",
        "--out",
        out,
        "--seed",
        seed,
        "--coarse",
        "--resolution",
        "6",
        "--points",
        "4000",
    ];
    args.extend_from_slice(extra);
    treadmap(&args, dir)
}

fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(root).expect("output folder") {
        let entry = entry.expect("entry");
        let name = entry.file_name().to_string_lossy().into_owned();
        if entry.path().is_dir() {
            for (k, v) in files(&entry.path()) {
                out.insert(format!("{name}/{k}"), v);
            }
        } else {
            out.insert(name, std::fs::read(entry.path()).expect("file"));
        }
    }
    out
}

#[test]
fn writes_the_layout_and_info_reads_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let run = fast(dir.path(), "out", "7", &["--render"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("wrote out"), "{}", run.stdout);
    let root = dir.path().join("out");
    let mut names: Vec<String> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["long-cleat_15_40", "none", "plate_20", "reference"]);
    let mut all = Vec::new();
    for f in REFERENCE_FILES {
        all.push(format!("out/reference/{f}"));
    }
    for case in ["none", "plate_20", "long-cleat_15_40"] {
        for f in CASE_FILES {
            all.push(format!("out/{case}/{f}"));
        }
        // A loaded case's obstacle, for `apply --obstacle`; the unloaded one has none.
        let obstacle = root.join(case).join("obstacle.ply");
        assert_eq!(obstacle.is_file(), case != "none", "{case}");
        if case != "none" {
            all.push(format!("out/{case}/obstacle.ply"));
        }
        for png in [
            "outer_below.png",
            "inner_displacement.png",
            "inner_strain.png",
        ] {
            let bytes = std::fs::read(root.join(case).join(png)).expect("picture");
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        }
    }
    for png in ["tread_map.png", "tread_below.png"] {
        assert!(root.join("reference").join(png).is_file());
    }
    let scans: Vec<&str> = all
        .iter()
        .map(String::as_str)
        .filter(|f| !f.ends_with(".json"))
        .collect();
    let mut args = vec!["info", "--json"];
    args.extend(&scans);
    let info = treadmap(&args, dir.path());
    assert_eq!(info.code, 0, "{}", info.stderr);
    assert_eq!(info.stdout.lines().count(), scans.len());
    // outer_truth carries the fields later stages use.
    let truth_info = info
        .stdout
        .lines()
        .find(|l| l.contains("plate_20/outer_truth.ply"))
        .unwrap();
    for field in [
        "\"u\"",
        "\"v\"",
        "\"contact\"",
        "\"h\"",
        "\"surface_class\"",
    ] {
        assert!(truth_info.contains(field), "{field} missing: {truth_info}");
    }
    // The inner cloud has no normals and no faces.
    let inner = info
        .stdout
        .lines()
        .find(|l| l.contains("plate_20/inner.ply"))
        .unwrap();
    assert!(
        inner.contains("\"faces\":0") && inner.contains("\"has_normals\":false"),
        "{inner}"
    );
    // The obstacles are meshes: two triangles of plate, a cleat with its rounded edges.
    for (case, least_faces) in [("plate_20", 2), ("long-cleat_15_40", 1000)] {
        let line = info
            .stdout
            .lines()
            .find(|l| l.contains(&format!("{case}/obstacle.ply")))
            .unwrap();
        let faces: usize = line
            .split("\"faces\":")
            .nth(1)
            .and_then(|rest| rest.split([',', '}']).next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no face count: {line}"));
        assert!(faces >= least_faces, "{case}: {faces} faces");
    }
    // truth.json parses and holds what the other stages read.
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(root.join("plate_20").join("truth.json")).unwrap())
            .unwrap();
    for key in [
        "wheel_from_camera",
        "wheel_from_scanner",
        "deflection_reached_mm",
        "inner_strain",
        "inner_arc_length",
        "lug_compression",
        "contact",
        "obstacle_camera",
        "neutral_depth_mm",
    ] {
        assert!(truth.get(key).is_some(), "truth.json lacks {key}");
    }
    let plane = truth["obstacle_camera"]["plane"].as_array().unwrap();
    assert_eq!(plane.len(), 4);
    let reference: serde_json::Value =
        serde_json::from_slice(&std::fs::read(root.join("reference").join("truth.json")).unwrap())
            .unwrap();
    assert_eq!(truth["wheel_from_scanner"], reference["wheel_from_scanner"]);
    // No staging left behind.
    assert!(
        std::fs::read_dir(&root).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with('.'))
    );
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    for (out, seed) in [("a", "3"), ("b", "3"), ("c", "4")] {
        let run = fast(dir.path(), out, seed, &[]);
        assert_eq!(run.code, 0, "{}", run.stderr);
    }
    let a = files(&dir.path().join("a"));
    let b = files(&dir.path().join("b"));
    let c = files(&dir.path().join("c"));
    // 5 reference files, 5 per case and the two loaded cases' obstacle.ply.
    assert_eq!(a.len(), 22);
    for (name, bytes) in &a {
        assert!(b.get(name) == Some(bytes), "{name} differs between runs");
    }
    assert_ne!(a["plate_20/inner.ply"], c["plate_20/inner.ply"]);
}

#[test]
fn the_tyre_json_written_gives_the_same_tyre_back() {
    let dir = tempfile::tempdir().unwrap();
    let built_in = fast(dir.path(), "a", "3", &[]);
    assert_eq!(built_in.code, 0, "{}", built_in.stderr);
    let spec: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("a/reference/tyre.json")).unwrap())
            .unwrap();
    assert_eq!(spec["name"], "suv");
    assert_eq!(spec["tread"]["kind"], "blocks");
    let args = [
        "synth",
        "--tyre-spec",
        "a/reference/tyre.json",
        "--scenarios",
        "none,plate:20,long-cleat:15:40",
        "--out",
        "b",
        "--seed",
        "3",
        "--coarse",
        "--resolution",
        "6",
        "--points",
        "4000",
    ];
    let from_file = treadmap(&args, dir.path());
    assert_eq!(from_file.code, 0, "{}", from_file.stderr);
    let (a, b) = (files(&dir.path().join("a")), files(&dir.path().join("b")));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in &a {
        assert!(b[name] == *bytes, "{name} differs");
    }
}

#[test]
fn bad_tyre_specs_fail_cleanly_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let built_in = fast(dir.path(), "a", "1", &[]);
    assert_eq!(built_in.code, 0, "{}", built_in.stderr);
    let text = std::fs::read_to_string(dir.path().join("a/reference/tyre.json")).unwrap();
    let spec: serde_json::Value = serde_json::from_str(&text).unwrap();
    let edited = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut s = spec.clone();
        edit(&mut s);
        serde_json::to_string(&s).unwrap()
    };
    let cases = [
        (
            "cut.json",
            text[..text.len() / 2].to_string(),
            "not a tyre spec",
        ),
        (
            "typo.json",
            text.replace("\"crown_mm\"", "\"crwn_mm\""),
            "unknown field `crwn_mm`",
        ),
        (
            "metres.json",
            edited(&|s| s["profile"]["centreline_radius_mm"] = 0.379.into()),
            "outside 50–3000 mm",
        ),
        (
            "soft.json",
            edited(&|s| s["carcass"]["bending_modulus_mpa"] = 0.0.into()),
            "carcass: bending modulus must be positive",
        ),
        (
            "blind.json",
            edited(&|s| s["camera_half_width_mm"] = (-1.0).into()),
            "camera: half width",
        ),
        (
            "thick.json",
            edited(&|s| s["thickness"]["crown_mm"] = 1e9.into()),
            "at most 25 % of the radius",
        ),
    ];
    for (name, content, needle) in cases {
        std::fs::write(dir.path().join(name), content).unwrap();
        let run = treadmap(
            &[
                "synth",
                "--tyre-spec",
                name,
                "--scenarios",
                "plate:20",
                "--coarse",
                "--out",
                "x",
            ],
            dir.path(),
        );
        assert_clean_failure(&run, name, needle);
        assert!(!dir.path().join("x").exists(), "{name}");
    }
    let missing = treadmap(
        &[
            "synth",
            "--tyre-spec",
            "none.json",
            "--scenarios",
            "none",
            "--out",
            "x",
        ],
        dir.path(),
    );
    assert_clean_failure(&missing, "none.json", "cannot read");
    // One tyre, not two, and not none: usage errors.
    for tyre in [
        &["--tyre", "suv", "--tyre-spec", "a/reference/tyre.json"][..],
        &[],
    ] {
        let mut args = vec!["synth", "--scenarios", "none", "--out", "x"];
        args.extend_from_slice(tyre);
        let run = treadmap(&args, dir.path());
        assert_eq!(run.code, 2, "{tyre:?}: {}", run.stderr);
    }
    assert!(!dir.path().join("x").exists());
}

#[test]
fn rerun_replaces_folders_of_the_same_name() {
    let dir = tempfile::tempdir().unwrap();
    let first = fast(dir.path(), "out", "1", &[]);
    assert_eq!(first.code, 0, "{}", first.stderr);
    std::fs::write(dir.path().join("out/plate_20/stale.txt"), "old").unwrap();
    std::fs::write(dir.path().join("out/notes.txt"), "mine").unwrap();
    let second = fast(dir.path(), "out", "2", &[]);
    assert_eq!(second.code, 0, "{}", second.stderr);
    assert!(!dir.path().join("out/plate_20/stale.txt").exists());
    assert!(
        dir.path().join("out/notes.txt").exists(),
        "other files are left alone"
    );
}

#[test]
fn bad_scenarios_and_options_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, value, needle) in [
        ("--scenarios", "plate:abc", "not a number"),
        ("--scenarios", "wall:3", "unknown scenario"),
        ("--scenarios", "plate:30,plate:30", "listed twice"),
        ("--scenarios", "plate:0", "deflection"),
        ("--noise", "-1", "negative"),
        ("--resolution", "0", "more than 0"),
        ("--truth-resolution", "-0.5", "more than 0"),
    ] {
        let mut args = vec![
            "synth",
            "--tyre",
            "agri",
            "--scenarios",
            "none",
            "--out",
            "x",
        ];
        let option = format!("{flag}={value}");
        if flag == "--scenarios" {
            args[4] = value;
        } else {
            args.push(&option);
        }
        let run = treadmap(&args, dir.path());
        assert_eq!(run.code, 2, "{flag} {value}: {}", run.stderr);
        assert!(
            run.stderr.contains(needle),
            "{flag} {value}: {}",
            run.stderr
        );
    }
    let run = treadmap(
        &[
            "synth",
            "--tyre",
            "tractor",
            "--scenarios",
            "none",
            "--out",
            "x",
        ],
        dir.path(),
    );
    assert_eq!(run.code, 2);
    assert!(!dir.path().join("x").exists());
}

#[test]
fn bad_output_fails_cleanly_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("taken"), "a file").unwrap();
    let run = fast(dir.path(), "taken", "1", &[]);
    assert_clean_failure(&run, "taken", "is a file");
    let run = fast(dir.path(), "missing/out", "1", &[]);
    assert_clean_failure(&run, "missing/out", "does not exist");
    assert!(!dir.path().join("missing").exists());
    // An option the library refuses (out of range) before any file is made.
    let run = fast(dir.path(), "fresh", "1", &["--outliers", "0.9"]);
    assert_eq!(run.code, 1, "{}", run.stderr);
    assert_eq!(run.stderr.lines().count(), 1, "{}", run.stderr);
    assert!(
        run.stderr.starts_with("error: option outlier fraction"),
        "{}",
        run.stderr
    );
    assert!(!dir.path().join("fresh").exists());
}

#[test]
fn a_finer_truth_leaves_the_reference_and_the_measurements_as_they_are() {
    let dir = tempfile::tempdir().unwrap();
    let run = fast(dir.path(), "a", "3", &[]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let run = fast(dir.path(), "b", "3", &["--truth-resolution", "3"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let (a, b) = (files(&dir.path().join("a")), files(&dir.path().join("b")));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in &a {
        if !name.ends_with("outer_truth.ply") && !name.ends_with("/truth.json") {
            assert!(
                b[name] == *bytes,
                "{name} changed with the truth's resolution"
            );
        }
    }
    let truth = |root: &str| -> (usize, serde_json::Value) {
        let case = dir.path().join(root).join("plate_20");
        let mesh = treadmap_io::read_scan(&case.join("outer_truth.ply"))
            .unwrap()
            .mesh;
        let json = std::fs::read_to_string(case.join("truth.json")).unwrap();
        (mesh.vertices.len(), serde_json::from_str(&json).unwrap())
    };
    let ((coarse, coarse_json), (fine, fine_json)) = (truth("a"), truth("b"));
    // Half the edge: about four times the vertices, the same exact contact.
    assert!(fine > 3 * coarse, "{fine} against {coarse}");
    assert_eq!(coarse_json["contact"], fine_json["contact"]);
    assert_eq!(
        coarse_json["wheel_from_camera"],
        fine_json["wheel_from_camera"]
    );
    assert_eq!(
        fine_json["options"]["case"]["measurement"]["truth_edge_mm"].as_f64(),
        Some(3.0)
    );
}
