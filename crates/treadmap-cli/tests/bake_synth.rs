//! Bake and split on the synthetic `agri` and `suv` references (coarse 5 mm meshes with the
//! generator's default 0.2 mm scan noise), against the generator's exact thickness field.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use treadmap::bake::{BakeInput, BakeParams, CellStatus, ThicknessMap, bake};
use treadmap::scan::split_full_tyre;
use treadmap::{PointCloud, TriangleMesh};
use treadmap_synth::generate::generate_reference;
use treadmap_synth::{Reference, SynthOptions, TyreModel, TyreSpec};

/// Cells this close to a lug wall (mm in the pattern plane) are reported apart: the coarse
/// meshes' 5 mm edges make every wall a 5 mm ramp.
const WALL_MARGIN_MM: f64 = 6.0;
/// The last this many mm of v before the bead toes are reported apart too: the thickness
/// grows steeply into the bead and the outer scan closes across the bead seat there.
const BEAD_ZONE_MM: f64 = 30.0;

struct Errors {
    rms: f64,
    off_by_half_mm: f64,
    cells: usize,
}

fn errors(samples: &[f64]) -> Errors {
    let n = samples.len().max(1) as f64;
    Errors {
        rms: (samples.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        off_by_half_mm: samples.iter().filter(|e| e.abs() > 0.5).count() as f64 / n,
        cells: samples.len(),
    }
}

fn reference(spec: TyreSpec, seed: u64) -> (TyreModel, Reference) {
    let model = TyreModel::new(&spec).unwrap();
    let options = SynthOptions::coarse();
    let reference = generate_reference(&model, &options.reference, seed).unwrap();
    (model, reference)
}

fn bake_reference(r: &Reference) -> ThicknessMap {
    bake_with(r, &BakeParams::default())
}

fn bake_with(r: &Reference, params: &BakeParams) -> ThicknessMap {
    bake(
        BakeInput {
            inner: &r.inner,
            outer: &r.outer,
            tags: &r.tags,
        },
        params,
    )
    .unwrap()
    .map
}

/// Map against the model's thickness: (away from walls, at walls, bead zone).
fn compare(model: &TyreModel, map: &ThicknessMap) -> (Errors, Errors, Errors) {
    let g = map.info.grid;
    // u is arc length on the scanned (noisy, faceted) liner: rescale to the model's
    // circumference so that the comparison is at the same material point.
    let scale = model.circumference() / g.circumference;
    let (mut off, mut wall, mut bead) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..g.n_v {
        for i in 0..g.n_u {
            let k = g.index(i, j);
            if map.status[k] == CellStatus::Cut {
                continue;
            }
            let (u, v) = (g.u(i) * scale, g.v(j));
            let Some(t) = model.thickness(u, v) else {
                continue;
            };
            let e = map.thickness[k] as f64 - t;
            if v.abs() > model.half_length() - BEAD_ZONE_MM {
                bead.push(e);
            } else if model.near_lug_wall(u, v, WALL_MARGIN_MM) {
                wall.push(e);
            } else {
                off.push(e);
            }
        }
    }
    (errors(&off), errors(&wall), errors(&bead))
}

fn check_tyre(spec: TyreSpec, name: &str) {
    let (model, r) = reference(spec, 11);
    let map = bake_reference(&r);
    let (off, wall, bead) = compare(&model, &map);
    let g = map.info.grid;
    eprintln!(
        "{name}: {} × {} cells, circumference {:.2} mm (model {:.2}); off walls: RMS {:.3} mm, \
         {:.2} % off by > 0.5 mm ({} cells); lug walls (±{WALL_MARGIN_MM} mm): RMS {:.3} mm, \
         {:.2} % off by > 0.5 mm ({} cells); bead zone: RMS {:.3} mm ({} cells); {} filled, {} cut",
        g.n_u,
        g.n_v,
        g.circumference,
        model.circumference(),
        off.rms,
        100.0 * off.off_by_half_mm,
        off.cells,
        wall.rms,
        100.0 * wall.off_by_half_mm,
        wall.cells,
        bead.rms,
        bead.cells,
        map.info.stats.filled,
        map.info.stats.cut
    );
    assert!(off.cells > 10_000);
    // The scan noise is 0.2 mm on each surface: ≈ 0.28 mm on their difference.
    assert!(off.rms < 0.35, "{name}: off-wall RMS {}", off.rms);
    assert!(off.off_by_half_mm < 0.1, "{name}: {}", off.off_by_half_mm);
    // The tag (u, v) table is reproduced.
    let truth = model.tags();
    let scale = model.circumference() / g.circumference;
    let mut worst = (0.0f64, 0.0f64);
    for t in &map.info.tags {
        let m = truth.iter().find(|m| m.id == t.id).unwrap();
        worst.0 = worst.0.max((t.u * scale - m.u).abs());
        worst.1 = worst.1.max((t.v - m.v).abs());
    }
    eprintln!(
        "{name}: tag table worst |Δu| {:.3} mm, |Δv| {:.3} mm",
        worst.0, worst.1
    );
    assert!(worst.0 < 1.0 && worst.1 < 1.0, "{worst:?}");
}

#[test]
fn agri_map_matches_the_true_thickness() {
    check_tyre(TyreSpec::agri(), "agri");
}

#[test]
fn suv_map_matches_the_true_thickness() {
    check_tyre(TyreSpec::suv(), "suv");
}

#[test]
fn denoising_never_takes_the_map_further_from_the_true_thickness() {
    // The coarse 5 mm meshes interpolate their noise over 5 mm, far beyond the fits' 3 mm:
    // what is left to take out is little, but nothing may get worse (the fine case is in
    // `bake::denoise`'s tests and BENCHMARKS.md).
    let (model, r) = reference(TyreSpec::agri(), 11);
    let denoised = bake_reference(&r);
    let raw = bake_with(
        &r,
        &BakeParams {
            denoise_radius_mm: None,
            ..BakeParams::default()
        },
    );
    let summary = denoised.info.denoise.expect("denoised");
    assert!(raw.info.denoise.is_none());
    let (raw_off, raw_wall, _) = compare(&model, &raw);
    let (off, wall, _) = compare(&model, &denoised);
    eprintln!(
        "agri: {summary}; off walls RMS {:.4} → {:.4} mm, lug walls {:.4} → {:.4} mm",
        raw_off.rms, off.rms, raw_wall.rms, wall.rms
    );
    assert!(summary.smoothed > 0);
    assert!(off.rms <= raw_off.rms, "{} → {}", raw_off.rms, off.rms);
    assert!(wall.rms <= raw_wall.rms, "{} → {}", raw_wall.rms, wall.rms);
}

/// Two thicknesses this close are the same (mm): single precision a few hundred mm from the
/// origin, through the ray casts.
const SAME_MM: f32 = 1e-3;
/// The generator's default scan noise (mm).
const SCAN_NOISE_MM: f32 = 0.2;

#[test]
fn agri_map_is_the_same_in_another_rigid_frame() {
    let (_, r) = reference(TyreSpec::agri(), 5);
    let a = bake_reference(&r);
    let pose = Isometry3::from_parts(
        Translation3::new(730.0, -2100.0, 95.0),
        UnitQuaternion::from_euler_angles(2.1, -0.6, 0.4),
    );
    let mut moved = r.clone();
    moved.inner.vertices.transform(&pose);
    moved.outer.vertices.transform(&pose);
    moved.tags.transform(&pose);
    let b = bake_reference(&moved);
    assert_eq!(
        (a.info.grid.n_u, a.info.grid.n_v),
        (b.info.grid.n_u, b.info.grid.n_v)
    );
    let differences: Vec<f32> = a
        .thickness
        .iter()
        .zip(&b.thickness)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (x - y).abs())
        .collect();
    let worst = differences.iter().copied().fold(0.0f32, f32::max);
    let apart = differences.iter().filter(|d| **d > SAME_MM).count();
    let status_diff = a
        .status
        .iter()
        .zip(&b.status)
        .filter(|(x, y)| x != y)
        .count();
    eprintln!(
        "agri in two frames: worst thickness difference {worst} mm, {apart} cells of {} more than {SAME_MM} mm apart, {status_diff} cells of {} differ in status, circumference {:.6} vs {:.6}",
        differences.len(),
        a.status.len(),
        a.info.grid.circumference,
        b.info.grid.circumference
    );
    // The rays' hits agree to single precision. Denoising's robust fits can settle either way
    // where a node sits right at a lug's edge (its neighbours half face, half fillet), so
    // a few nodes in 10 000 land apart there, never by more than the scan's noise.
    assert!(apart * 1_000 < differences.len(), "{apart}");
    assert!(worst < SCAN_NOISE_MM, "{worst}");
    assert!(status_diff * 10_000 < a.status.len(), "{status_diff}");
    for (ta, tb) in a.info.tags.iter().zip(&b.info.tags) {
        assert!((ta.u - tb.u).abs() < 1e-4 && (ta.v - tb.v).abs() < 1e-4);
    }
}

#[test]
fn split_reproduces_the_generators_inner_and_outer() {
    for (spec, name) in [(TyreSpec::agri(), "agri"), (TyreSpec::suv(), "suv")] {
        let (_, r) = reference(spec, 3);
        let offset = r.inner.vertices.len() as u32;
        let mut positions = r.inner.vertices.positions.clone();
        positions.extend(r.outer.vertices.positions.iter().copied());
        let mut faces = r.inner.faces.clone();
        faces.extend(r.outer.faces.iter().map(|f| f.map(|v| v + offset)));
        let truth: Vec<bool> = (0..faces.len()).map(|f| f < r.inner.faces.len()).collect();
        let full = TriangleMesh::new(PointCloud::from_positions(positions), faces);
        let split = split_full_tyre(&full, &r.tags).unwrap();
        let agree = split
            .face_is_inner
            .iter()
            .zip(&truth)
            .filter(|(a, b)| a == b)
            .count();
        let fraction = agree as f64 / truth.len() as f64;
        eprintln!(
            "{name} split: {:.4} % of {} faces as the generator has them",
            100.0 * fraction,
            truth.len()
        );
        assert!(fraction > 0.999, "{name}: {fraction}");
    }
}
