//! `info` and `convert` on real files, as a user runs them.

mod common;

use common::treadmap;

const SQUARE_M: &str = "ply\nformat ascii 1.0\ncomment scanned in metres\nelement vertex 4\nproperty double x\nproperty double y\n\
property double z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0 10\n0.8 0 0 20\n0.8 0.8 0.28 30\n0 0.8 0.28 40\n4 0 1 2 3\n";

#[test]
fn info_describes_a_scan_and_spots_metres() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tyre.ply"), SQUARE_M).unwrap();
    let out = treadmap(&["info", "tyre.ply"], dir.path());
    assert_eq!(out.code, 0, "{}", out.stderr);
    for needle in [
        "tyre.ply: PLY ascii",
        "vertices     4",
        "faces        2 triangles (1 polygons triangulated)",
        "x y z (double)",
        "red (uchar, 10 … 40)",
        "comment      scanned in metres",
        "looks like metres (largest extent 0.800)",
        "--units m",
    ] {
        assert!(
            out.stdout.contains(needle),
            "missing `{needle}` in:\n{}",
            out.stdout
        );
    }
}

#[test]
fn convert_units_and_formats() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tyre.ply"), SQUARE_M).unwrap();
    let out = treadmap(
        &["convert", "tyre.ply", "tyre_mm.obj", "--units", "m"],
        dir.path(),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(!out.stderr.contains("warning"), "{}", out.stderr);
    let out = treadmap(&["info", "--json", "tyre_mm.obj"], dir.path());
    let json: serde_json::Value = serde_json::from_str(out.stdout.trim()).unwrap();
    assert_eq!(json["kind"], "scan");
    assert_eq!(json["faces"], 2);
    assert_eq!(json["bounds"]["max"][0], 800.0);
    assert_eq!(json["units"]["unit"], "Millimetre");
    // Without --units the conversion works but warns that the data look like metres.
    let out = treadmap(
        &[
            "convert",
            "tyre.ply",
            "copy.ply",
            "--ply-encoding",
            "binary-be",
        ],
        dir.path(),
    );
    assert_eq!(out.code, 0);
    assert!(
        out.stderr.contains("warning") && out.stderr.contains("--units m"),
        "{}",
        out.stderr
    );
    let out = treadmap(&["info", "copy.ply"], dir.path());
    assert!(
        out.stdout.contains("PLY binary big-endian"),
        "{}",
        out.stdout
    );
    assert!(
        out.stdout.contains("comment      scanned in metres"),
        "{}",
        out.stdout
    );
}

#[test]
fn convert_reports_what_the_target_cannot_hold() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tyre.ply"), SQUARE_M).unwrap();
    let out = treadmap(&["convert", "tyre.ply", "tyre.stl"], dir.path());
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stdout
            .contains("not kept (the format cannot hold them): field red"),
        "{}",
        out.stdout
    );
}

#[test]
fn info_on_tags_and_curves() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tags.csv"),
        "# detector output\nid,x,y,z,margin\n3,0,0,0,1\n4,40,0,0,1\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("inner.csv"), "x,y\n0,0\n3,4\n").unwrap();
    let out = treadmap(&["info", "tags.csv", "inner.csv"], dir.path());
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stdout.contains("tags         2 (ids 3 … 4)"),
        "{}",
        out.stdout
    );
    assert!(out.stdout.contains("length (mm)  5.000"), "{}", out.stdout);
}

/// An organized mesh with unmatched pixels (NaN vertices): `info` counts them and leaves them
/// out of the bounds and the area; `convert` refuses the file, as every input but a camera
/// cloud does.
#[test]
fn info_counts_the_non_finite_vertices_of_an_organized_mesh() {
    let dir = tempfile::tempdir().unwrap();
    // A 3 × 2 pixel grid, two pixels unmatched: two of its four triangles have finite corners
    // (areas 50 and √15000 / 2).
    let grid = "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n\
property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0\n10 0 0\nnan nan nan\n0 10 0\n10 10 5\ninf 0 0\n\
3 0 1 3\n3 1 4 3\n3 1 2 4\n3 2 5 4\n";
    std::fs::write(dir.path().join("organized.ply"), grid).unwrap();
    let out = treadmap(&["info", "organized.ply"], dir.path());
    assert_eq!(out.code, 0, "{}", out.stderr);
    for needle in [
        "vertices     6",
        "non-finite   2 vertices",
        "x 0.000 … 10.000   y 0.000 … 10.000   z 0.000 … 5.000",
        "area (mm²)   111.2",
    ] {
        assert!(
            out.stdout.contains(needle),
            "missing `{needle}` in:\n{}",
            out.stdout
        );
    }
    let out = treadmap(&["info", "--json", "organized.ply"], dir.path());
    assert_eq!(out.code, 0, "{}", out.stderr);
    let json: serde_json::Value = serde_json::from_str(out.stdout.trim()).unwrap();
    assert_eq!(json["non_finite_points"], 2);
    let out = treadmap(&["convert", "organized.ply", "copy.ply"], dir.path());
    assert_eq!(out.code, 1, "{}", out.stderr);
    for needle in [
        "organized.ply: vertex 2 has a non-finite coordinate",
        "--drop-non-finite` leaves such vertices out",
    ] {
        assert!(out.stderr.contains(needle), "{}", out.stderr);
    }
    assert!(!dir.path().join("copy.ply").exists());

    // `convert --drop-non-finite` leaves them out, with the faces that use them.
    let out = treadmap(
        &["convert", "organized.ply", "clean.ply", "--drop-non-finite"],
        dir.path(),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stdout.contains("wrote clean.ply: 4 vertices, 2 faces")
            && out.stdout.contains(
                "left out 2 vertices with non-finite coordinates, and the 2 faces that used them"
            ),
        "{}",
        out.stdout
    );
    let out = treadmap(&["info", "clean.ply"], dir.path());
    assert!(out.stdout.contains("area (mm²)   111.2"), "{}", out.stdout);
    assert!(!out.stdout.contains("non-finite"), "{}", out.stdout);
}

/// A reader that stops early (`treadmap info … | head -1`) must not make the summary panic.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_command_quietly() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tyre.ply"), SQUARE_M).unwrap();
    let mut child = Command::new(assert_cmd::cargo::cargo_bin("treadmap"))
        .args(["info", "tyre.ply"])
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the read end before the command has read its file and printed.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_ne!(out.status.code(), Some(101), "{stderr}");
}
