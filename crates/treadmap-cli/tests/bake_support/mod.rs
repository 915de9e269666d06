//! A small analytic tyre written as files: a torus-like liner (profile circle of radius 120
//! about ρ = 300) under a ring 12 mm thick with lugs 20 mm high on the crown, and 40 tags on
//! the inner centreline, all in a tilted scanner frame.
#![allow(dead_code)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::f64::consts::{PI, TAU};
use std::path::Path;
use treadmap::{Point, PointCloud, Tag, TagSet, TriangleMesh};

pub const CENTRE_RHO: f64 = 300.0;
pub const LINER_RADIUS: f64 = 120.0;
pub const RING: f64 = 12.0;
pub const LUG: f64 = 20.0;
pub const N_AROUND: usize = 300;
pub const ROWS: usize = 150;
pub const LINER_PSI: f64 = 0.6 * PI;
pub const RING_PSI: f64 = 0.5 * PI;
pub const N_TAGS: u32 = 40;

/// `treadmap bake` on the files [`write_reference`] writes, into `map.tif`.
pub const BAKE: [&str; 9] = [
    "bake",
    "--inner",
    "inner.ply",
    "--outer",
    "outer.ply",
    "--tags",
    "tags.csv",
    "--out",
    "map.tif",
];

/// [`BAKE`] with `out` as the map and `extra` options.
pub fn bake_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args: Vec<&str> = BAKE[..8].to_vec();
    args.push(out);
    args.extend_from_slice(extra);
    args
}

pub fn scanner_from_wheel() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(-350.0, 1200.0, 95.0),
        UnitQuaternion::from_euler_angles(0.4, 1.2, -0.7),
    )
}

/// Whether profile row `j` (of ROWS over ±LINER_PSI) at column `i` carries a lug: every other
/// block of 10 columns, rows within ±0.15π of the crown.
pub fn is_lug(i: usize, j: usize) -> bool {
    let psi = profile_psi(j);
    (i / 10) % 2 == 0 && psi.abs() < 0.15 * PI
}

pub fn profile_psi(j: usize) -> f64 {
    -LINER_PSI + 2.0 * LINER_PSI * j as f64 / (ROWS - 1) as f64
}

/// Revolved grid of profile rows `rows` (indices into the profile), pushed out by
/// `offset(i, j)`; faces towards +normal when `facing_out`.
fn surface(rows: &[usize], facing_out: bool, offset: impl Fn(usize, usize) -> f64) -> TriangleMesh {
    let mut points = Vec::new();
    for i in 0..N_AROUND {
        let t = TAU * i as f64 / N_AROUND as f64;
        for &j in rows {
            let psi = profile_psi(j);
            let r = LINER_RADIUS + offset(i, j);
            let rho = CENTRE_RHO + r * psi.cos();
            points.push(Point::new(rho * t.cos(), rho * t.sin(), r * psi.sin()));
        }
    }
    let m = rows.len() as u32;
    let mut faces = Vec::new();
    for i in 0..N_AROUND as u32 {
        let i2 = (i + 1) % N_AROUND as u32;
        for j in 0..m - 1 {
            let (a, b, c, d) = (i * m + j, i2 * m + j, i2 * m + j + 1, i * m + j + 1);
            if facing_out {
                faces.extend([[a, b, c], [a, c, d]]);
            } else {
                faces.extend([[a, c, b], [a, d, c]]);
            }
        }
    }
    TriangleMesh::new(PointCloud::from_positions(points), faces)
}

pub fn liner() -> TriangleMesh {
    let rows: Vec<usize> = (0..ROWS).collect();
    surface(&rows, false, |_, _| 0.0)
}

pub fn tread() -> TriangleMesh {
    let rows: Vec<usize> = (0..ROWS)
        .filter(|&j| profile_psi(j).abs() <= RING_PSI + 1e-9)
        .collect();
    surface(&rows, true, |i, j| {
        RING + if is_lug(i, j) { LUG } else { 0.0 }
    })
}

pub fn tags() -> TagSet {
    TagSet::new(
        (0..N_TAGS)
            .map(|id| {
                let a = 0.03 + TAU * id as f64 / N_TAGS as f64;
                let r = CENTRE_RHO + LINER_RADIUS;
                Tag {
                    id,
                    centre: Point::new(r * a.cos(), r * a.sin(), 0.0),
                    normal: None,
                }
            })
            .collect(),
    )
    .unwrap()
}

pub fn to_scanner(mut mesh: TriangleMesh) -> TriangleMesh {
    mesh.vertices.transform(&scanner_from_wheel());
    mesh
}

pub fn write_mesh(path: &Path, mesh: &TriangleMesh) {
    treadmap_io::write_scan(path, mesh, &treadmap_io::WriteOptions::default()).unwrap();
}

pub fn write_tag_file(path: &Path, tags: &TagSet) {
    treadmap_io::write_tags(path, tags).unwrap();
}

/// inner.ply, outer.ply, tags.csv of the analytic tyre in `dir` (scanner frame).
pub fn write_reference(dir: &Path) {
    write_mesh(&dir.join("inner.ply"), &to_scanner(liner()));
    write_mesh(&dir.join("outer.ply"), &to_scanner(tread()));
    let mut t = tags();
    t.transform(&scanner_from_wheel());
    write_tag_file(&dir.join("tags.csv"), &t);
}

/// Names of the files in `dir`.
pub fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}
