//! Bakes of analytic references with known thickness: a torus-like liner under a ring of
//! constant thickness, and a flat crown under blocks of known heights.

use super::*;
use crate::chart::testkit::{ProfilePoint, circle_profile, flat_crown_profile, revolve, ring_tags};
use crate::geometry::{Point, TagSet, TriangleMesh};
use crate::section::polyline::project;
use nalgebra::{Isometry3, Point2, Translation3, UnitQuaternion};
use std::f64::consts::{PI, TAU};

pub(crate) const CENTRE_RHO: f64 = 300.0;
pub(crate) const LINER_RADIUS: f64 = 120.0;
const RING_THICKNESS: f64 = 10.0;
/// The liner reaches ±0.6π about the profile centre, the outer ring only ±0.5π: the bead
/// ends between are cut.
const LINER_PSI: f64 = 0.6 * PI;
const RING_PSI: f64 = 0.5 * PI;

pub(crate) struct Reference {
    inner: TriangleMesh,
    outer: TriangleMesh,
    tags: TagSet,
}

impl Reference {
    fn moved(&self, scanner_from_wheel: &Isometry3<f64>) -> Reference {
        let mut r = Reference {
            inner: self.inner.clone(),
            outer: self.outer.clone(),
            tags: self.tags.clone(),
        };
        r.inner.vertices.transform(scanner_from_wheel);
        r.outer.vertices.transform(scanner_from_wheel);
        r.tags.transform(scanner_from_wheel);
        r
    }

    fn bake(&self) -> Result<BakeResult, BakeError> {
        self.bake_with(&BakeParams::default())
    }

    pub(crate) fn bake_with(&self, params: &BakeParams) -> Result<BakeResult, BakeError> {
        bake(
            BakeInput {
                inner: &self.inner,
                outer: &self.outer,
                tags: &self.tags,
            },
            params,
        )
    }
}

/// Liner and ring meshed on the same rows (ψ) and columns (θ), so their chord sags match.
pub(crate) fn torus_reference(n_around: usize, rows: usize) -> Reference {
    let profile = circle_profile(CENTRE_RHO, LINER_RADIUS, LINER_PSI, rows);
    let inner = revolve(&profile, n_around, 0.0, false, |_, _| 0.0);
    let ring: Vec<ProfilePoint> = profile
        .iter()
        .filter(|p| p.arc.abs() <= LINER_RADIUS * RING_PSI + 1e-9)
        .copied()
        .collect();
    let outer = revolve(&ring, n_around, 0.0, true, |_, _| RING_THICKNESS);
    Reference {
        inner,
        outer,
        tags: ring_tags(CENTRE_RHO + LINER_RADIUS, 48, 0.0, &[]),
    }
}

fn scanner_pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(812.0, -1290.5, 433.0),
        UnitQuaternion::from_euler_angles(0.7, -1.1, 2.3),
    )
}

fn fine_torus_bake() -> &'static BakeResult {
    static BAKE: std::sync::OnceLock<BakeResult> = std::sync::OnceLock::new();
    BAKE.get_or_init(|| {
        torus_reference(720, 700)
            .moved(&scanner_pose())
            .bake()
            .unwrap()
    })
}

#[test]
fn ring_of_known_thickness_is_baked_to_a_micron() {
    let result = fine_torus_bake();
    let map = &result.map;
    let g = map.grid();
    let ring_edge = LINER_RADIUS * RING_PSI;
    let mut worst = 0.0f64;
    let mut checked = 0;
    for j in 0..g.n_v {
        let v = g.v(j);
        for i in 0..g.n_u {
            let k = g.index(i, j);
            if v.abs() < ring_edge - 3.0 {
                assert_eq!(map.status[k], CellStatus::Measured, "cell {i},{j}");
                worst = worst.max((map.thickness[k] as f64 - RING_THICKNESS).abs());
                checked += 1;
            } else if v.abs() > ring_edge + 3.0 {
                assert_eq!(map.status[k], CellStatus::Cut, "cell {i},{j} (v {v})");
                assert!(map.thickness[k].is_nan());
            }
        }
    }
    assert!(checked > 500_000, "{checked}");
    eprintln!("ring: worst error {worst} mm over {checked} cells");
    assert!(worst < 1e-3, "worst error {worst} mm");
    // Tags every 1/48 of the circumference, on the centreline.
    for t in &map.info.tags {
        let expected = g.circumference * t.id as f64 / 48.0;
        assert!((t.u - expected).abs() < 0.01 && t.v.abs() < 1e-3, "{t:?}");
    }
}

#[test]
fn the_map_does_not_depend_on_the_scanner_frame() {
    let mut reference = torus_reference(240, 240);
    // Tags half a mesh column off the vertices: a section exactly through a vertex column
    // would take the column's vertices on one side or the other depending on rounding,
    // which differs between frames by the chord sag of this coarse mesh (4e-3 mm).
    reference.tags = ring_tags(CENTRE_RHO + LINER_RADIUS, 48, PI / 240.0, &[]);
    let a = reference.moved(&scanner_pose()).bake().unwrap().map;
    let other = Isometry3::from_parts(
        Translation3::new(-40.0, 2500.0, -75.0),
        UnitQuaternion::from_euler_angles(-2.0, 0.3, 0.9),
    );
    let b = reference.moved(&other).bake().unwrap().map;
    assert_eq!(a.info.grid.n_u, b.info.grid.n_u);
    assert_eq!(a.info.grid.n_v, b.info.grid.n_v);
    // Sections through mesh vertices may take a vertex on either side in the two frames
    // (rounding), which moves a fit by far less than a micron.
    assert!((a.info.grid.circumference - b.info.grid.circumference).abs() < 1e-3);
    assert_eq!(a.status, b.status);
    let worst = a
        .thickness
        .iter()
        .zip(&b.thickness)
        .filter(|(x, _)| x.is_finite())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    eprintln!("frame change: worst thickness difference {worst} mm");

    assert!(worst < 1e-4, "{worst}");
    for (ta, tb) in a.info.tags.iter().zip(&b.info.tags) {
        assert!((ta.u - tb.u).abs() < 1e-6 && (ta.v - tb.v).abs() < 1e-6);
    }
}

#[test]
fn holes_in_the_outer_scan_are_filled_and_flagged() {
    let mut reference = torus_reference(240, 240);
    // Punch a hole: drop faces in a patch of the crown.
    let outer = &mut reference.outer;
    let keep: Vec<[u32; 3]> = outer
        .faces
        .iter()
        .copied()
        .filter(|f| {
            let p = outer.vertices.positions[f[0] as usize];
            let theta = p.y.atan2(p.x);
            !((0.5..0.6).contains(&theta) && p.z.abs() < 15.0)
        })
        .collect();
    assert!(keep.len() < outer.faces.len());
    outer.faces = keep;
    let map = reference.bake().unwrap().map;
    let filled = map.count(CellStatus::Filled);
    assert!(filled > 100, "{filled}");
    for (t, s) in map.thickness.iter().zip(&map.status) {
        if *s == CellStatus::Filled {
            // The ring is constant, so a filled cell is right to the fill tolerance.
            assert!((*t as f64 - RING_THICKNESS).abs() < 0.01, "{t}");
        }
    }
}

/// Block pattern on a flat crown: columns of `BLOCK_COLUMNS` vertices around, rows of
/// `BLOCK_ROWS` mm across, alternating like a chess board, `BLOCK_HEIGHT` above a base.
const BLOCK_COLUMNS: usize = 24;
const BLOCK_ROWS: f64 = 25.0;
const BLOCK_HEIGHT: f64 = 20.0;
const BASE: f64 = 12.0;
const CROWN_RHO: f64 = 420.0;
const CROWN_HALF: f64 = 100.0;
const N_AROUND: usize = 1200;

fn is_block(column: f64, z: f64) -> bool {
    if z.abs() >= CROWN_HALF - 10.0 {
        return false;
    }
    let a = (column / BLOCK_COLUMNS as f64).floor() as i64;
    let b = ((z + CROWN_HALF) / BLOCK_ROWS).floor() as i64;
    (a + b).rem_euclid(2) == 0
}

#[test]
fn block_heights_are_baked_exactly_away_from_their_walls() {
    let profile = flat_crown_profile(CROWN_RHO, CROWN_HALF, 30.0, 60.0, 1.0);
    let inner = revolve(&profile, N_AROUND, 0.0, false, |_, _| 0.0);
    let outer = revolve(&profile, N_AROUND, 0.0, true, |i, j| {
        let p = profile[j];
        BASE + if p.n_rho == 1.0 && is_block(i as f64, p.z) {
            BLOCK_HEIGHT
        } else {
            0.0
        }
    });
    let reference = Reference {
        inner,
        outer,
        tags: ring_tags(CROWN_RHO, 60, 0.0, &[17]),
    }
    .moved(&scanner_pose());
    let map = reference.bake().unwrap().map;
    let g = *map.grid();
    let mut worst = 0.0f64;
    let mut checked = [0usize; 2];
    // The lowest tag (id 0) is at θ = 0, so u = θ·R on the crown.
    for j in 0..g.n_v {
        let z = g.v(j);
        // The crown ends in a kink (curvature 0 → 1/30 mm): the smoothed section rounds it
        // over a few smoothing lengths, so the kink is an edge too.
        if z.abs() > CROWN_HALF - 6.0 {
            continue;
        }
        for i in 0..g.n_u {
            let column = g.u(i) / g.circumference * N_AROUND as f64;
            // Away from walls: 2 mm (≈ one column of ramp) from every block edge.
            let margin_columns = 3.0 / (TAU * CROWN_RHO / N_AROUND as f64);
            let block = is_block(column, z);
            let near_wall = [-margin_columns, 0.0, margin_columns].iter().any(|dc| {
                [-3.0, 0.0, 3.0]
                    .iter()
                    .any(|dz| is_block(column + dc, z + dz) != block)
            });
            if near_wall {
                continue;
            }
            let expected = BASE + if block { BLOCK_HEIGHT } else { 0.0 };
            let k = g.index(i, j);
            assert_eq!(map.status[k], CellStatus::Measured);
            worst = worst.max((map.thickness[k] as f64 - expected).abs());
            checked[block as usize] += 1;
        }
    }
    assert!(checked[0] > 50_000 && checked[1] > 50_000, "{checked:?}");
    eprintln!("blocks: worst error {worst} mm over {checked:?} cells (base, block)");
    assert!(worst < 1e-3, "worst {worst} mm");
}

#[test]
fn swapped_and_flipped_surfaces_are_refused() {
    let reference = torus_reference(120, 120);
    let swapped = Reference {
        inner: reference.outer.clone(),
        outer: reference.inner.clone(),
        tags: reference.tags.clone(),
    };
    let err = swapped.bake().unwrap_err();
    // The outer ring's crown is 10 mm above the tags: the chart may refuse the tags first.
    assert!(
        matches!(
            err,
            BakeError::OuterInsideInner { .. }
                | BakeError::Chart(_)
                | BakeError::OuterMissed { .. }
        ),
        "{err}"
    );
    let mut flipped = torus_reference(120, 120);
    for f in &mut flipped.outer.faces {
        f.swap(1, 2);
    }
    assert!(matches!(
        flipped.bake().unwrap_err(),
        BakeError::OuterFlipped { .. }
    ));
    let mut flipped_inner = torus_reference(120, 120);
    for f in &mut flipped_inner.inner.faces {
        f.swap(1, 2);
    }
    let err = flipped_inner.bake().unwrap_err();
    assert!(matches!(err, BakeError::InnerFlipped { .. }), "{err}");
    assert_eq!(err.role(), BakeInputRole::Inner);
}

#[test]
fn an_inner_cloud_bakes_like_a_mesh() {
    use crate::geometry::PointCloud;
    use rand::{Rng, SeedableRng};
    let mut reference = torus_reference(360, 240);
    // A dense cloud on the true liner instead of its mesh: 1.5 points per mm².
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let points: Vec<Point> = (0..700_000)
        .map(|_| {
            let theta = rng.random_range(0.0..TAU);
            let psi = rng.random_range(-LINER_PSI..LINER_PSI);
            let rho = CENTRE_RHO + LINER_RADIUS * psi.cos();
            Point::new(
                rho * theta.cos(),
                rho * theta.sin(),
                LINER_RADIUS * psi.sin(),
            )
        })
        .collect();
    reference.inner = TriangleMesh::from_cloud(PointCloud::from_positions(points));
    let map = reference.moved(&scanner_pose()).bake().unwrap().map;
    let g = map.info.grid;
    let mut worst = 0.0f64;
    for j in 0..g.n_v {
        if g.v(j).abs() > LINER_RADIUS * RING_PSI - 5.0 {
            continue;
        }
        for i in 0..g.n_u {
            let k = g.index(i, j);
            worst = worst.max((map.thickness[k] as f64 - RING_THICKNESS).abs());
        }
    }
    // The outer mesh's chord sag (360 columns at 430 mm) is 0.016 mm; the cloud is on the
    // true circle.
    eprintln!("inner cloud: worst error {worst} mm");
    assert!(worst < 0.03, "{worst}");
}

/// Half width of the noisy flat crown's crown (mm) and its shoulders' radius.
const NOISY_CROWN_HALF: f64 = 60.0;
const NOISY_SHOULDER: f64 = 15.0;
/// |v| of the middle of the noisy flat crown's shoulder bends (mm).
const NOISY_BEND_V: f64 = NOISY_CROWN_HALF + 0.25 * PI * NOISY_SHOULDER;

/// A flat crown with 15 mm shoulders under a constant 12 mm ring, the liner scanned with
/// 0.12 mm noise along its normal (the synthetic suv's), and its exact profile.
fn noisy_flat_crown_reference() -> (Reference, Vec<ProfilePoint>) {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    const NOISE_MM: f64 = 0.12;
    const N: usize = 720;
    let profile = flat_crown_profile(CROWN_RHO, NOISY_CROWN_HALF, NOISY_SHOULDER, 40.0, 0.5);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let normal = Normal::new(0.0, NOISE_MM).unwrap();
    let noise: Vec<f64> = (0..N * profile.len())
        .map(|_| normal.sample(&mut rng))
        .collect();
    let rows = profile.len();
    let inner = revolve(&profile, N, 0.0, false, |i, j| noise[i * rows + j]);
    let outer = revolve(&profile, N, 0.0, true, |_, _| BASE);
    let reference = Reference {
        inner,
        outer,
        tags: ring_tags(CROWN_RHO, 60, 0.0, &[]),
    }
    .moved(&scanner_pose());
    (reference, profile)
}

#[test]
fn a_noisy_scan_s_thickness_is_measured_from_its_own_surface_at_tight_bends() {
    // The bake refits the noisy liner's sections with a ≈ 6 mm smoothing, which rounds the
    // shoulders.
    let (reference, _) = noisy_flat_crown_reference();
    // Median thickness error over the shoulder (30 mm of v round each bend), per 2 mm of v.
    let shoulder_error = |params: &BakeParams| {
        let result = bake(
            BakeInput {
                inner: &reference.inner,
                outer: &reference.outer,
                tags: &reference.tags,
            },
            params,
        )
        .unwrap();
        assert!(
            result.map.info.smoothing_mm > 4.0,
            "{}",
            result.map.info.smoothing_mm
        );
        let g = result.map.info.grid;
        let bend = NOISY_BEND_V;
        let mut worst = 0.0f64;
        for band in -15..15 {
            let lo = bend + 2.0 * band as f64;
            let mut errors: Vec<f64> = (0..g.n_v)
                .filter(|&j| (lo..lo + 2.0).contains(&g.v(j).abs()))
                .flat_map(|j| (0..g.n_u).map(move |i| g.index(i, j)))
                .map(|k| result.map.thickness[k] as f64 - BASE)
                .filter(|e| e.is_finite())
                .collect();
            let mid = errors.len() / 2;
            let (_, median, _) = errors.select_nth_unstable_by(mid, f64::total_cmp);
            worst = worst.max(median.abs());
        }
        (worst, result.scan_surface.is_some())
    };
    let (from_scan, corrected) = shoulder_error(&BakeParams::default());
    let (from_chart, uncorrected) = shoulder_error(&BakeParams {
        thickness_from_scan_surface: false,
        ..BakeParams::default()
    });
    eprintln!(
        "shoulder: worst median error {from_scan:.3} mm from the scan, {from_chart:.3} mm from the chart"
    );
    assert!(corrected && !uncorrected);
    // From the chart: +1.37 mm mid-bend, −0.57 mm beyond it. From the scan: +0.14 mm at
    // the bend's ends, where the profile's curvature jumps (0 to 1/15 mm), which the first
    // fit's own 1 mm smoothing rounds; a real liner's bends are smoother.
    assert!(from_chart > 1.0, "{from_chart}");
    assert!(from_scan < 0.2, "{from_scan}");
}

#[test]
fn the_stored_surface_of_a_smooth_chart_is_fitted_at_the_shell_s_smoothing() {
    // Sections fitted at 8 mm round the shoulders more than the shell method's heights can
    // take (BENCHMARKS, stop 35): the map's inner surface is fitted at 6.5 mm instead, and lies
    // nearer the liner there, while the thickness still comes from the 8 mm chart's rays.
    let (reference, profile) = noisy_flat_crown_reference();
    let input = BakeInput {
        inner: &reference.inner,
        outer: &reference.outer,
        tags: &reference.tags,
    };
    let mut params = BakeParams {
        noise_adaptive_smoothing: false,
        ..BakeParams::default()
    };
    params.chart.section.smoothing_mm = 8.0;
    let result = bake(input, &params).unwrap();
    assert!(result.stored_surface.is_some());
    let g = result.map.info.grid;
    let bend = NOISY_BEND_V;
    let liner: Vec<Point2<f64>> = profile.iter().map(|q| Point2::new(q.rho, q.z)).collect();
    // RMS distance to the exact liner over the shoulders (15 mm of v round each bend).
    let shoulder_rms = |position: &dyn Fn(usize) -> Option<Point>| {
        let (mut sum, mut n) = (0.0, 0usize);
        for j in (0..g.n_v).filter(|&j| (g.v(j).abs() - bend).abs() < 15.0) {
            for i in (0..g.n_u).step_by(4) {
                if let Some(p) = position(g.index(i, j)) {
                    sum += project(&liner, Point2::new(p.x.hypot(p.y), p.z))
                        .distance
                        .powi(2);
                    n += 1;
                }
            }
        }
        assert!(n > 1000, "{n}");
        (sum / n as f64).sqrt()
    };
    let stored = shoulder_rms(&|k| {
        let p = result.map.inner[k];
        p[0].is_finite()
            .then(|| Point::new(p[0] as f64, p[1] as f64, p[2] as f64))
    });
    let nodes = &result.chart.nodes;
    let chart = shoulder_rms(&|k| nodes.status[k].has_surface().then(|| nodes.positions[k]));
    eprintln!(
        "shoulders off the liner: stored surface {stored:.3} mm RMS, 8 mm chart {chart:.3} mm"
    );
    assert!(stored < 0.8 * chart, "{stored} against {chart}");

    // At the shell's smoothing or below, the stored surface is the chart's.
    params.chart.section.smoothing_mm = MAX_STORED_SURFACE_SMOOTHING_MM;
    let result = bake(input, &params).unwrap();
    assert!(result.stored_surface.is_none());
    let nodes = &result.chart.nodes;
    for k in (0..g.len()).step_by(97) {
        if nodes.status[k].has_surface() {
            let p = nodes.positions[k];
            assert_eq!(result.map.inner[k], [p.x as f32, p.y as f32, p.z as f32]);
        }
    }
}
