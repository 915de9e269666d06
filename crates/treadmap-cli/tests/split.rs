//! `treadmap split` on a full-tyre mesh (liner and lugged tread in one file).

mod bake_support;
mod common;

use bake_support::*;
use common::{assert_clean_failure, treadmap};
use treadmap::{PointCloud, TriangleMesh};

/// The analytic tyre as one mesh, faces of the two surfaces interleaved; returns it and,
/// per face, whether it is the liner's.
fn full_tyre() -> (TriangleMesh, Vec<bool>) {
    let (inner, outer) = (liner(), tread());
    let offset = inner.vertices.len() as u32;
    let mut positions = inner.vertices.positions.clone();
    positions.extend(outer.vertices.positions.iter().copied());
    let (mut faces, mut truth) = (Vec::new(), Vec::new());
    for k in 0..inner.faces.len().max(outer.faces.len()) {
        if let Some(f) = inner.faces.get(k) {
            faces.push(*f);
            truth.push(true);
        }
        if let Some(f) = outer.faces.get(k) {
            faces.push(f.map(|v| v + offset));
            truth.push(false);
        }
    }
    (
        TriangleMesh::new(PointCloud::from_positions(positions), faces),
        truth,
    )
}

/// Runs `treadmap split` on `mesh` and `tags` in `dir`, into in.ply and out.ply.
fn run_split(dir: &std::path::Path, mesh: &str, tags: &str) -> common::Output {
    treadmap(
        &[
            "split", "--mesh", mesh, "--tags", tags, "--inner", "in.ply", "--outer", "out.ply",
        ],
        dir,
    )
}

/// The analytic tyre's tags in the scanner frame, written to `dir/tags.csv`.
fn write_scanner_tags(dir: &std::path::Path) -> treadmap::TagSet {
    let mut t = tags();
    t.transform(&scanner_from_wheel());
    write_tag_file(&dir.join("tags.csv"), &t);
    t
}

#[test]
fn split_separates_liner_and_tread() {
    let dir = tempfile::tempdir().unwrap();
    let (full, _) = full_tyre();
    write_mesh(&dir.path().join("full.ply"), &to_scanner(full.clone()));
    write_scanner_tags(dir.path());
    let out = run_split(dir.path(), "full.ply", "tags.csv");
    assert_eq!(out.code, 0, "{}", out.stderr);
    let inner = treadmap_io::read_scan(&dir.path().join("in.ply"))
        .unwrap()
        .mesh;
    let outer = treadmap_io::read_scan(&dir.path().join("out.ply"))
        .unwrap()
        .mesh;
    assert_eq!(inner.faces.len() + outer.faces.len(), full.faces.len());
    // A face is the liner's when its centroid is on the liner's profile circle.
    let wheel_from_scanner = scanner_from_wheel().inverse();
    let on_liner = |m: &TriangleMesh, f: usize| {
        let [a, b, c] = m.triangle(f);
        let p = wheel_from_scanner * treadmap::Point::from((a.coords + b.coords + c.coords) / 3.0);
        let d = (p.x.hypot(p.y) - CENTRE_RHO).hypot(p.z);
        (d - LINER_RADIUS).abs() < 1.0
    };
    let right = (0..inner.faces.len())
        .filter(|&f| on_liner(&inner, f))
        .count()
        + (0..outer.faces.len())
            .filter(|&f| !on_liner(&outer, f))
            .count();
    let fraction = right as f64 / full.faces.len() as f64;
    assert!(fraction > 0.999, "{fraction}");
}

#[test]
fn split_refuses_a_cloud_and_bad_tags() {
    let dir = tempfile::tempdir().unwrap();
    let (full, _) = full_tyre();
    write_mesh(
        &dir.path().join("cloud.ply"),
        &TriangleMesh::from_cloud(to_scanner(full.clone()).vertices),
    );
    let t = write_scanner_tags(dir.path());
    let out = run_split(dir.path(), "cloud.ply", "tags.csv");
    assert_clean_failure(&out, "cloud.ply", "no faces");
    let few = treadmap::TagSet::new(t.as_slice()[..3].to_vec()).unwrap();
    write_tag_file(&dir.path().join("few.csv"), &few);
    write_mesh(&dir.path().join("full.ply"), &to_scanner(full));
    let out = run_split(dir.path(), "full.ply", "few.csv");
    assert_clean_failure(&out, "few.csv", "at least 4 tags");
    assert_eq!(
        files(dir.path()),
        ["cloud.ply", "few.csv", "full.ply", "tags.csv"]
    );
}

#[test]
fn split_refuses_a_mesh_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let (full, _) = full_tyre();
    let mut metres = to_scanner(full);
    metres.vertices.scale(1e-3);
    write_mesh(&dir.path().join("full_m.ply"), &metres);
    write_scanner_tags(dir.path());
    let out = run_split(dir.path(), "full_m.ply", "tags.csv");
    assert_clean_failure(
        &out,
        "full_m.ply",
        "looks like metres rather than mm; convert it first",
    );
    assert_eq!(files(dir.path()), ["full_m.ply", "tags.csv"]);
}
