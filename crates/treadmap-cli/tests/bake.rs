//! `treadmap bake` end to end on an analytic tyre: the map, its metadata, the preview and
//! `treadmap info MAP`.

mod bake_support;
mod common;

use bake_support::*;
use common::treadmap;
use std::f64::consts::TAU;
use treadmap::bake::CellStatus;

#[test]
fn bake_writes_the_map_its_preview_and_info_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    write_reference(dir.path());
    let out = treadmap(&BAKE, dir.path());
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.contains("wrote map.tif"), "{}", out.stdout);
    assert!(dir.path().join("map.png").exists());
    if let Some(keep) = std::env::var_os(treadmap_io::image::KEEP_PICTURES_ENV) {
        let _ = std::fs::create_dir_all(&keep);
        let _ = std::fs::copy(
            dir.path().join("map.png"),
            std::path::Path::new(&keep).join("bake_analytic_preview.png"),
        );
    }
    let map = treadmap_io::map::read_map(&dir.path().join("map.tif")).unwrap();
    let g = map.info.grid;
    // Circumference of the 300-gon crown, 1 mm columns.
    let crown = CENTRE_RHO + LINER_RADIUS;
    let polygon = N_AROUND as f64 * 2.0 * crown * (TAU / 2.0 / N_AROUND as f64).sin();
    assert!((g.circumference - polygon).abs() < 0.1, "{g:?}");
    // Crown cells away from lug walls: ring or ring + lug, to the chord sag of this coarse
    // mesh (≈ 0.01 mm).
    let (mut ring_cells, mut lug_cells) = (0, 0);
    for j in 0..g.n_v {
        let psi = g.v(j) / LINER_RADIUS;
        if psi.abs() > 0.45 * std::f64::consts::PI {
            continue;
        }
        for i in 0..g.n_u {
            // u from tag 0 at 0.03 rad; the column of the mesh at this node:
            let column = (0.03 + g.u(i) / g.circumference * TAU) / TAU * N_AROUND as f64;
            let near_wall = (column - (column / 10.0).round() * 10.0).abs() < 1.5
                || (psi.abs() - 0.15 * std::f64::consts::PI).abs() < 0.03;
            if near_wall {
                continue;
            }
            let lug = (column as usize / 10) % 2 == 0 && psi.abs() < 0.15 * std::f64::consts::PI;
            let expected = RING + if lug { LUG } else { 0.0 };
            let k = g.index(i, j);
            assert_eq!(map.status[k], CellStatus::Measured);
            assert!(
                (map.thickness[k] as f64 - expected).abs() < 0.03,
                "cell {i},{j}: {} vs {expected}",
                map.thickness[k]
            );
            if lug {
                lug_cells += 1;
            } else {
                ring_cells += 1;
            }
        }
    }
    assert!(
        ring_cells > 50_000 && lug_cells > 10_000,
        "{ring_cells} {lug_cells}"
    );
    // Beyond the ring's edges: cut.
    let edge_row = ((-RING_PSI * LINER_RADIUS - 5.0 - g.v_first) / g.dv) as usize;
    assert!((0..g.n_u).all(|i| map.status[g.index(i, edge_row)] == CellStatus::Cut));
    assert_eq!(map.info.tags.len(), N_TAGS as usize);
    assert_eq!(map.info.sources.len(), 3);
    assert_eq!(map.info.sources[0].name, "inner.ply");
    assert_eq!(map.info.sources[0].sha256.len(), 64);

    let info = treadmap(&["info", "map.tif"], dir.path());
    assert_eq!(info.code, 0, "{}", info.stderr);
    for needle in [
        "tread thickness map",
        "grid",
        "circumference",
        "sha256",
        "id   39",
        "neutral offset 0",
    ] {
        assert!(
            info.stdout.contains(needle),
            "`{needle}` in {}",
            info.stdout
        );
    }
    let json = treadmap(&["info", "--json", "map.tif"], dir.path());
    let v: serde_json::Value = serde_json::from_str(json.stdout.trim()).unwrap();
    assert_eq!(v["kind"], "map");
    assert_eq!(v["metadata"]["grid"]["n_u"], g.n_u);
    assert_eq!(v["metadata"]["units"], "mm");
}

#[test]
fn options_reach_the_metadata() {
    let dir = tempfile::tempdir().unwrap();
    write_reference(dir.path());
    let out = treadmap(
        &bake_args(
            "coarse.tiff",
            &[
                "--du",
                "3",
                "--dv",
                "2",
                "--normals",
                "in-plane",
                "--neutral-offset",
                "4",
                "--no-preview",
                "--max-thickness",
                "60",
            ],
        ),
        dir.path(),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(
        files(dir.path()),
        ["coarse.tiff", "inner.ply", "outer.ply", "tags.csv"]
    );
    let map = treadmap_io::map::read_map(&dir.path().join("coarse.tiff")).unwrap();
    let g = map.info.grid;
    assert!((g.du - 3.0).abs() < 0.01 && g.dv == 2.0);
    assert_eq!(map.info.normal_mode.name(), "in-plane");
    assert_eq!(map.info.neutral_offset_mm, 4.0);
    assert_eq!(map.info.max_thickness_mm, 60.0);
    // The centreline is measured 4 mm outside the crown.
    let polygon_factor = (TAU / 2.0 / N_AROUND as f64).sin() / (TAU / 2.0 / N_AROUND as f64);
    let expected = TAU * (CENTRE_RHO + LINER_RADIUS + 4.0) * polygon_factor;
    assert!(
        (g.circumference - expected).abs() < 0.5,
        "{} vs {expected}",
        g.circumference
    );
}
