//! `treadmap bake` refuses bad references with one `error: FILE: …` line, exit 1, and
//! writes nothing.

mod bake_support;
mod common;

use bake_support::*;
use common::{assert_clean_failure, treadmap};
use std::path::Path;
use treadmap::{Point, Tag, TagSet};

fn run_bake(dir: &Path, extra: &[&str]) -> common::Output {
    let mut args: Vec<&str> = BAKE.to_vec();
    args.extend_from_slice(extra);
    treadmap(&args, dir)
}

fn assert_no_map(dir: &Path) {
    let left: Vec<String> = files(dir)
        .into_iter()
        .filter(|n| !["inner.ply", "outer.ply", "tags.csv"].contains(&n.as_str()))
        .collect();
    assert!(left.is_empty(), "no output expected, found {left:?}");
}

/// A reference whose tag list is replaced by `tags` (wheel frame).
fn with_tags(tags: Vec<Tag>) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    write_reference(dir.path());
    let mut set = TagSet::new(tags).unwrap();
    set.transform(&scanner_from_wheel());
    write_tag_file(&dir.path().join("tags.csv"), &set);
    dir
}

fn tag(id: u32, x: f64, y: f64, z: f64) -> Tag {
    Tag {
        id,
        centre: Point::new(x, y, z),
        normal: None,
    }
}

fn ring_tag(id: u32, angle: f64) -> Tag {
    let r = CENTRE_RHO + LINER_RADIUS;
    tag(id, r * angle.cos(), r * angle.sin(), 0.0)
}

#[test]
fn too_few_tags() {
    let dir = with_tags((0..3).map(|id| ring_tag(id, id as f64)).collect());
    assert_clean_failure(&run_bake(dir.path(), &[]), "tags.csv", "at least 4 tags");
    assert_no_map(dir.path());
}

#[test]
fn collinear_tags() {
    let dir = with_tags(
        (0..6)
            .map(|id| tag(id, id as f64 * 40.0, 400.0, 0.0))
            .collect(),
    );
    assert_clean_failure(&run_bake(dir.path(), &[]), "tags.csv", "on a line");
    assert_no_map(dir.path());
}

#[test]
fn tags_not_on_a_circle() {
    // Tags on a square's corners and edge midpoints, with heights all over the place.
    let pts = [
        (400.0, 0.0, 30.0),
        (400.0, 400.0, -50.0),
        (0.0, 400.0, 10.0),
        (-400.0, 400.0, 80.0),
        (-400.0, 0.0, -20.0),
        (-400.0, -400.0, 60.0),
        (0.0, -400.0, -90.0),
        (400.0, -400.0, 0.0),
    ];
    let dir = with_tags(
        pts.iter()
            .enumerate()
            .map(|(id, &(x, y, z))| tag(id as u32, x, y, z))
            .collect(),
    );
    assert_clean_failure(
        &run_bake(dir.path(), &[]),
        "tags.csv",
        "do not lie on a circle",
    );
    assert_no_map(dir.path());
}

#[test]
fn ids_not_monotonic_around_the_circle() {
    let mut tags: Vec<Tag> = (0..12)
        .map(|id| ring_tag(id, std::f64::consts::TAU * id as f64 / 12.0))
        .collect();
    tags[3].id = 8;
    tags[8].id = 3;
    let dir = with_tags(tags);
    assert_clean_failure(&run_bake(dir.path(), &[]), "tags.csv", "do not increase");
    assert_no_map(dir.path());
}

#[test]
fn outer_inside_inner() {
    let dir = tempfile::tempdir().unwrap();
    write_reference(dir.path());
    std::fs::rename(dir.path().join("inner.ply"), dir.path().join("tmp.ply")).unwrap();
    std::fs::rename(dir.path().join("outer.ply"), dir.path().join("inner.ply")).unwrap();
    std::fs::rename(dir.path().join("tmp.ply"), dir.path().join("outer.ply")).unwrap();
    assert_clean_failure(&run_bake(dir.path(), &[]), "outer.ply", "swapped");
    assert_no_map(dir.path());
}

/// Bakes with the faces of one surface reversed and expects the flipped-normals error.
fn check_flipped(name: &str, mesh: treadmap::TriangleMesh) {
    let dir = tempfile::tempdir().unwrap();
    write_reference(dir.path());
    let mut mesh = to_scanner(mesh);
    for f in &mut mesh.faces {
        f.swap(1, 2);
    }
    write_mesh(&dir.path().join(name), &mesh);
    assert_clean_failure(&run_bake(dir.path(), &[]), name, "flipped normals");
    assert_no_map(dir.path());
}

#[test]
fn flipped_outer_normals() {
    check_flipped("outer.ply", tread());
}

#[test]
fn flipped_inner_normals() {
    check_flipped("inner.ply", liner());
}

#[test]
fn reference_in_metres_needs_units() {
    let dir = tempfile::tempdir().unwrap();
    let metres = |mut m: treadmap::TriangleMesh| {
        m.vertices.scale(0.001);
        m
    };
    write_mesh(&dir.path().join("inner.ply"), &metres(to_scanner(liner())));
    write_mesh(&dir.path().join("outer.ply"), &metres(to_scanner(tread())));
    let mut t = tags();
    t.transform(&scanner_from_wheel());
    t.scale(0.001);
    write_tag_file(&dir.path().join("tags.csv"), &t);
    assert_clean_failure(&run_bake(dir.path(), &[]), "inner.ply", "--units m");
    assert_no_map(dir.path());
    let ok = run_bake(dir.path(), &["--units", "m", "--no-preview"]);
    assert_eq!(ok.code, 0, "{}", ok.stderr);
    let map = treadmap_io::map::read_map(&dir.path().join("map.tif")).unwrap();
    assert!((map.info.centreline_radius_mm - (CENTRE_RHO + LINER_RADIUS)).abs() < 0.01);
}

#[test]
fn outputs_are_checked_before_work() {
    let dir = tempfile::tempdir().unwrap();
    write_reference(dir.path());
    let exr = treadmap(&bake_args("map.exr", &[]), dir.path());
    assert_clean_failure(&exr, "map.exr", ".tif");
    let onto_input = treadmap(
        &bake_args("map.tif", &["--preview", "inner.ply"]),
        dir.path(),
    );
    assert_clean_failure(&onto_input, "inner.ply", "overwrite the input");
    let zero = run_bake(dir.path(), &["--du", "0"]);
    assert_eq!(zero.code, 2, "usage error: {}", zero.stderr);
    let missing = treadmap(
        &[
            "bake",
            "--inner",
            "nope.ply",
            "--outer",
            "outer.ply",
            "--tags",
            "tags.csv",
            "--out",
            "map.tif",
        ],
        dir.path(),
    );
    assert_clean_failure(&missing, "nope.ply", "cannot read");
    assert_no_map(dir.path());
}

#[test]
fn a_tag_list_that_is_not_this_tyre() {
    // A fine circle of tags 60 mm inside the liner's crown: not on the surface.
    let r = CENTRE_RHO + LINER_RADIUS - 60.0;
    let dir = with_tags(
        (0..24)
            .map(|id| {
                let a = std::f64::consts::TAU * id as f64 / 24.0;
                tag(id, r * a.cos(), r * a.sin(), 0.0)
            })
            .collect(),
    );
    let out = run_bake(dir.path(), &[]);
    assert_clean_failure(&out, "tags.csv", "from the inner surface");
    assert_no_map(dir.path());
}
