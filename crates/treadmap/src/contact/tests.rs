//! The whole measurement on analytic treads with exact answers.

use super::analytic::{PressedTread, PrintRendering, scan_footprint, scan_print};
use super::*;
use crate::geometry::{Point, PointCloud, Vector};
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn camera_pose() -> Isometry3<f64> {
    Isometry3::new(
        Vector::new(35.0, -410.0, 820.0),
        Vector::new(1.2, 0.4, -0.7),
    )
}

fn small_tread(deflection: f64) -> PressedTread {
    PressedTread {
        // Wider than the contact at 20 mm (±155 mm across) so that it ends on the tread.
        half_extent: [150.0, 170.0],
        spacing: 1.0,
        ..PressedTread::agricultural(deflection)
    }
}

/// Gaussian noise of `sigma` mm along the plate normal, as an estimate carries it.
fn with_noise(mut mesh: TriangleMesh, sigma: f64, seed: u64) -> TriangleMesh {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    let normal = camera_pose().rotation * Vector::z();
    for p in &mut mesh.vertices.positions {
        *p += normal * noise.sample(&mut rng);
    }
    mesh
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b) / b
}

#[test]
fn exact_tread_auto_plane_matches_the_integral() {
    let tread = small_tread(12.0);
    let (mesh, plane) = tread.mesh_in(&camera_pose());
    let patch = measure_contact(&mesh, &ContactOptions::default()).unwrap();
    let truth = Plane::from_coefficients(plane).unwrap();
    assert!(patch.plane_fit.fitted);
    assert!(patch.plane_fit.plane.normal.dot(&truth.normal) > 1.0 - 1e-9);
    // Within the rim lifting off by less than the 0.01 mm minimum window.
    assert!((patch.plane_fit.plane.offset - truth.offset).abs() < 1e-4);
    // Exact data: nothing measurable beyond the plate, the real band is the minimum.
    assert!(patch.uncertainty.sigma_mm < 1e-4, "{:?}", patch.uncertainty);
    assert_eq!(patch.uncertainty.band_mm, MIN_REAL_BAND_MM);
    let real = patch.real_contact.as_ref().unwrap();
    let exact_real = tread.contact_area(MIN_REAL_BAND_MM);
    let exact_band = tread.contact_area(2.0);
    // Against the mesh itself (exact clipping of its triangles) the raster is within its
    // boundary sampling; against the integral the mesh is within its 1 mm discretisation
    // (linear triangles across the kink where the crown meets the plate).
    let frame = &patch.raster.frame;
    for (area, band, exact) in [
        (real.net_area_mm2, MIN_REAL_BAND_MM, exact_real),
        (patch.tolerance_band.net_area_mm2, 2.0, exact_band),
    ] {
        let clipped = clipped_projected_area(&mesh, &patch.clearance, frame, band);
        assert!(
            relative(area, clipped).abs() < 0.001,
            "band {band}: raster {area} vs mesh {clipped}"
        );
        assert!(
            relative(area, exact).abs() < 0.01,
            "band {band}: raster {area} vs integral {exact}"
        );
    }
    // The 2 mm band over-counts the real contact by the crown lifting off inside it.
    assert!(exact_band > 1.08 * exact_real);
    // Outline: the ellipse's blocks; length and width along u and v.
    let a = (2.0 * 400.0 * 12.0f64).sqrt();
    assert!(real.length_mm <= 2.0 * a + 0.5 && real.length_mm > 2.0 * a - 40.0);
    assert!(real.gross_area_mm2 > real.net_area_mm2);
    assert!(
        real.void_ratio > 0.2 && real.void_ratio < 0.6,
        "{}",
        real.void_ratio
    );
    let [u0, u1] = real.u_range_mm.unwrap();
    assert!((u1 - u0 - real.length_mm).abs() < 1.0, "{u0} {u1}");
    let centre = real.centroid_uv.unwrap();
    assert!(
        (centre[0] - 1000.0).abs() < 0.5 && centre[1].abs() < 0.5,
        "{centre:?}"
    );
    // The centroid is the plate point under the tread's origin.
    let expected = camera_pose() * Point::origin();
    assert!((real.centroid - expected).norm() < 0.5);
    assert_eq!(patch.raster.frame.axes, AxesSource::Chart);
}

#[test]
fn given_plane_either_way_round_gives_the_same_patch() {
    let tread = small_tread(10.0);
    let (mesh, plane) = tread.mesh_in(&camera_pose());
    let flipped = plane.map(|c| -2.0 * c);
    let a = measure_contact(
        &mesh,
        &ContactOptions {
            plane: Plane::from_coefficients(plane),
            ..ContactOptions::default()
        },
    )
    .unwrap();
    let b = measure_contact(
        &mesh,
        &ContactOptions {
            plane: Plane::from_coefficients(flipped),
            ..ContactOptions::default()
        },
    )
    .unwrap();
    assert!(!a.plane_fit.fitted);
    assert_eq!(a.plane_fit.plane, b.plane_fit.plane);
    assert_eq!(a.tolerance_band.net_area_mm2, b.tolerance_band.net_area_mm2);
    let exact = tread.contact_area(2.0);
    assert!(relative(a.tolerance_band.net_area_mm2, exact).abs() < 0.01);
}

#[test]
fn area_grows_with_deflection() {
    let mut last = 0.0;
    for deflection in [5.0, 10.0, 15.0, 20.0] {
        let (mesh, _) = small_tread(deflection).mesh_in(&camera_pose());
        let patch = measure_contact(&mesh, &ContactOptions::default()).unwrap();
        let area = patch.real_contact.unwrap().net_area_mm2;
        assert!(area > last, "{deflection}: {area} after {last}");
        last = area;
    }
}

#[test]
fn noisy_estimate_sigma_and_real_band() {
    let sigma = 0.3;
    let tread = small_tread(15.0);
    let mesh = with_noise(tread.mesh_in(&camera_pose()).0, sigma, 8);
    let patch = measure_contact(&mesh, &ContactOptions::default()).unwrap();
    assert_eq!(patch.uncertainty.source, SigmaSource::Penetration);
    assert!(
        (patch.uncertainty.sigma_mm - sigma).abs() < 0.05,
        "σ estimate {}",
        patch.uncertainty.sigma_mm
    );
    let real = patch.real_contact.unwrap();
    let exact = tread.contact_area(0.0);
    let error = relative(real.net_area_mm2, exact);
    let band_error = relative(patch.tolerance_band.net_area_mm2, exact);
    // The real band is much closer to the rubber touching than the 2 mm band.
    assert!(
        error.abs() < 0.05,
        "real contact off by {:.1} %",
        100.0 * error
    );
    assert!(band_error > 2.0 * error.abs(), "{band_error} vs {error}");
}

#[test]
fn point_cloud_is_triangulated_in_the_plane() {
    let tread = small_tread(12.0);
    let (mesh, _) = tread.mesh_in(&camera_pose());
    let cloud = TriangleMesh::from_cloud(mesh.vertices.clone());
    let from_mesh = measure_contact(&mesh, &ContactOptions::default()).unwrap();
    let from_cloud = measure_contact(&cloud, &ContactOptions::default()).unwrap();
    assert!(from_cloud.triangulated);
    let (a, b) = (
        from_mesh.tolerance_band.net_area_mm2,
        from_cloud.tolerance_band.net_area_mm2,
    );
    assert!(relative(b, a).abs() < 0.01, "cloud {b} mesh {a}");
}

#[test]
fn lift_off_of_an_overloaded_tread() {
    let tread = PressedTread {
        centre_lift: 3.0,
        ..small_tread(20.0)
    };
    let (mesh, _) = tread.mesh_in(&camera_pose());
    let patch = measure_contact(&mesh, &ContactOptions::default()).unwrap();
    let lift = patch.lift_off.unwrap();
    // Block tops nearest the centre: the bulge minus a little for the centre groove (10 mm
    // off-centre in y) — 3 · (1 − (10/40)²) = 2.81.
    assert!((lift.max_mm - 2.81).abs() < 0.1, "{lift:?}");
    // With noise (σ = 0.3 mm) the smoothed tread top is not raised by the largest spike.
    let noisy = with_noise(tread.mesh_in(&camera_pose()).0, 0.3, 2);
    let lift = measure_contact(&noisy, &ContactOptions::default())
        .unwrap()
        .lift_off
        .unwrap();
    assert!((lift.max_mm - 2.81).abs() < 0.25, "{lift:?}");
    let plain = measure_contact(
        &small_tread(20.0).mesh_in(&camera_pose()).0,
        &ContactOptions::default(),
    )
    .unwrap();
    assert!(plain.lift_off.unwrap().max_mm < 0.1);
}

#[test]
fn area_by_band_ends_at_the_tolerance_band() {
    let (mesh, _) = small_tread(12.0).mesh_in(&camera_pose());
    let patch = measure_contact(&mesh, &ContactOptions::default()).unwrap();
    let table = &patch.area_by_band;
    assert_eq!(table.len(), 20);
    assert!((table.last().unwrap().band_mm - 2.0).abs() < 1e-12);
    assert_eq!(
        table.last().unwrap().net_area_mm2,
        patch.tolerance_band.net_area_mm2
    );
    assert!(
        table
            .windows(2)
            .all(|w| w[1].net_area_mm2 >= w[0].net_area_mm2)
    );
}

#[test]
fn print_with_noise_smudge_and_rotation_matches_the_real_contact() {
    let tread = small_tread(15.0);
    let (mesh, _) = tread.mesh_in(&camera_pose());
    let patch = measure_contact(&mesh, &ContactOptions::default()).unwrap();
    let real = contact_mask(&patch.raster, patch.uncertainty.band_mm);
    let band = contact_mask(&patch.raster, 2.0);
    for mirrored in [true, false] {
        let rendering = PrintRendering {
            mirrored,
            ..PrintRendering::default()
        };
        let scan = tread.render_print(&rendering);
        let mask = threshold_print(&scan, rendering.dpi).unwrap();
        assert!(mask.ink_is_dark);
        let comparison = compare_print(&mask, &patch.raster, &real, &band).unwrap();
        // The print was turned by 3° on the sheet; bringing it back turns by ∓3°. This
        // pattern is symmetric under mirrors and half turns, so any of those does as well.
        let turn = comparison.rotation_deg.rem_euclid(180.0);
        assert!(
            (turn - 3.0).abs() < 0.1 || (turn - 177.0).abs() < 0.1,
            "{comparison:?}"
        );
        assert!(comparison.iou > 0.97, "{comparison:?}");
        assert!(comparison.iou_other < comparison.iou, "{comparison:?}");
        let exact = tread.contact_area(0.0);
        // Ink area: the contact plus the smudge, pixelated at 0.25 mm.
        assert!(
            relative(comparison.area_mm2, exact).abs() < 0.02,
            "{comparison:?}"
        );
    }
}

#[test]
fn a_print_scanned_from_the_raster_matches_its_footprint() {
    let tread = small_tread(12.0);
    let (mesh, _) = tread.mesh_in(&camera_pose());
    let patch = measure_contact(&mesh, &ContactOptions::default()).unwrap();
    let real = contact_mask(&patch.raster, patch.uncertainty.band_mm);
    let rendering = PrintRendering {
        rotation_deg: -5.0,
        ..PrintRendering::default()
    };
    let scan = scan_footprint(&patch.raster, &real, &rendering);
    let mask = threshold_print(&scan, rendering.dpi).unwrap();
    let comparison = compare_print(&mask, &patch.raster, &real, &real).unwrap();
    assert!(comparison.iou > 0.97, "{comparison:?}");
}

/// The plate of `coefficients` moved `depth` mm towards the tyre on `mesh`: against it the
/// exact tread is an estimate without compression, beyond the plate by up to `depth`.
fn plate_moved_into(mesh: &TriangleMesh, coefficients: [f64; 4], depth: f64) -> Plane {
    let plate = Plane::from_coefficients(coefficients).unwrap();
    let towards_tyre = if mesh
        .vertices
        .positions
        .iter()
        .filter(|q| plate.signed_distance(q) > 0.0)
        .count()
        > mesh.vertices.len() / 2
    {
        plate
    } else {
        plate.flipped()
    };
    Plane {
        normal: towards_tyre.normal,
        offset: towards_tyre.offset - depth,
    }
}

#[test]
fn uncompressed_estimate_touches_where_it_reaches_the_obstacle() {
    // An estimate without compression: the exact tread against a plate moved 1.5 mm into it,
    // so the rubber that would be pressed lies beyond the plate by up to 1.5 mm.
    const PRESSED_MM: f64 = 1.5;
    let tread = small_tread(12.0);
    let (mesh, coefficients) = tread.mesh_in(&camera_pose());
    let towards_tyre = plate_moved_into(&mesh, coefficients, PRESSED_MM);
    let options = |uncompressed| ContactOptions {
        plane: Some(towards_tyre),
        uncompressed,
        ..ContactOptions::default()
    };
    let uncompressed = measure_contact(&mesh, &options(true)).unwrap();
    assert_eq!(uncompressed.uncertainty.source, SigmaSource::Uncompressed);
    let real = uncompressed.real_contact.as_ref().unwrap().net_area_mm2;
    // What reaches the moved plate is what lies within 1.5 mm of the true one.
    let exact = tread.contact_area(PRESSED_MM);
    assert!(relative(real, exact).abs() < 0.02, "{real} vs {exact}");
    // Read as estimation error, the same penetration widens the band and over-counts.
    let default = measure_contact(&mesh, &options(false)).unwrap();
    let counted = default.real_contact.as_ref().unwrap().net_area_mm2;
    assert!(counted > real * 1.05, "{counted} vs {real}");
}

/// Blocks with 3 mm rounded top edges on a 0.5 mm grid, 220 mm square, at 10 mm deflection.
fn rounded_edge_blocks() -> PressedTread {
    PressedTread {
        edge_radius: 3.0,
        spacing: 0.5,
        half_extent: [110.0, 110.0],
        ..PressedTread::agricultural(10.0)
    }
}

/// `--uncompressed` against `plane` (`None`: find it).
fn uncompressed_against(plane: Option<Plane>) -> ContactOptions {
    ContactOptions {
        plane,
        uncompressed: true,
        ..ContactOptions::default()
    }
}

#[test]
fn uncompressed_estimate_with_rounded_edges_touches_on_the_top_faces() {
    // Blocks with 3 mm rounded top edges and a plate moved 1 mm into them: what lies beyond
    // the plate is the flat tops reaching it and, round them, the rounded edges reaching it
    // (a fringe ~√(2·3·1) = 2.4 mm wide). Only the flat tops touch.
    const PRESSED_MM: f64 = 1.0;
    let tread = rounded_edge_blocks();
    let exact = tread.contact_area(PRESSED_MM);
    let (mesh, coefficients) = tread.mesh_in(&camera_pose());
    let options = uncompressed_against(Some(plate_moved_into(&mesh, coefficients, PRESSED_MM)));
    for (sigma, allowed) in [(0.0, 0.025), (0.1, 0.07)] {
        let estimate = if sigma > 0.0 {
            with_noise(mesh.clone(), sigma, 4)
        } else {
            mesh.clone()
        };
        let patch = measure_contact(&estimate, &options).unwrap();
        let real = patch.real_contact.as_ref().unwrap().net_area_mm2;
        let face = patch.top_face.unwrap();
        let beyond = real + face.fringe_area_mm2;
        assert!(
            relative(real, exact).abs() < allowed,
            "σ {sigma}: top face {real:.0} vs exact {exact:.0} ({face:?})"
        );
        // Everything beyond the plate over-counts by the fringe.
        assert!(
            beyond > 1.1 * exact,
            "σ {sigma}: beyond {beyond:.0} vs {exact:.0}"
        );
        // The window follows the roughness: 2σ, at least the minimum band.
        assert!(
            face.window_mm < (2.5 * sigma).max(0.05),
            "σ {sigma}: {face:?} {:?}",
            patch.uncertainty
        );
    }
}

/// `mesh` pressed onto `plate` as `treadmap apply --obstacle` presses an estimate: every
/// vertex beyond it moved onto it along its normal, its `compression` field saying by how
/// much.
fn pressed_onto(mut mesh: TriangleMesh, plate: &Plane) -> TriangleMesh {
    let mut compression = Vec::with_capacity(mesh.vertices.len());
    for p in &mut mesh.vertices.positions {
        let beyond = (-plate.signed_distance(p)).max(0.0);
        *p += plate.normal * beyond;
        compression.push(beyond);
    }
    mesh.vertices.set_field(crate::geometry::ScalarField::new(
        crate::apply::COMPRESSION_FIELD,
        crate::geometry::ScalarType::F32,
        compression,
    ));
    mesh
}

#[test]
fn an_estimate_pressed_onto_its_obstacle_touches_where_the_unpressed_one_does() {
    // The rounded-edge blocks against a plate 1 mm into them, pressed onto it: the rounded
    // edges that reach the plate are flattened onto it with the top faces, so only the
    // compression tells them apart.
    const PRESSED_MM: f64 = 1.0;
    let tread = rounded_edge_blocks();
    let exact = tread.contact_area(PRESSED_MM);
    let (mesh, coefficients) = tread.mesh_in(&camera_pose());
    let plate = plate_moved_into(&mesh, coefficients, PRESSED_MM);
    let unpressed = measure_contact(&mesh, &uncompressed_against(Some(plate))).unwrap();
    let pressed = pressed_onto(mesh, &plate);
    let patch = measure_contact(&pressed, &uncompressed_against(None)).unwrap();
    // The plane is the one it was pressed onto, through the pressed vertices.
    let fit = &patch.plane_fit;
    assert!(fit.fitted && fit.pressed_vertices > 1000, "{fit:?}");
    assert!(fit.plane.normal.dot(&plate.normal) > 1.0 - 1e-12, "{fit:?}");
    assert!((fit.plane.offset - plate.offset).abs() < 1e-6, "{fit:?}");
    assert_eq!(
        patch.top_face.unwrap().compression_taken_back,
        Some(fit.pressed_vertices)
    );
    let area = |p: &ContactPatch| p.real_contact.as_ref().unwrap().net_area_mm2;
    assert!(
        relative(area(&patch), area(&unpressed)).abs() < 1e-3,
        "pressed {:.0} vs unpressed {:.0} mm²",
        area(&patch),
        area(&unpressed)
    );
    assert!(relative(area(&patch), exact).abs() < 0.025);
    // Without its compression the pressed estimate counts the flattened edges too.
    let mut forgotten = pressed.clone();
    forgotten
        .vertices
        .remove_field(crate::apply::COMPRESSION_FIELD);
    let forgotten = measure_contact(&forgotten, &uncompressed_against(Some(plate))).unwrap();
    assert!(
        area(&forgotten) > 1.1 * exact,
        "{:.0} vs {exact:.0}",
        area(&forgotten)
    );
}

#[test]
fn pressed_vertices_off_one_plane_do_not_make_one() {
    // "Pressed" vertices all over the tread, blocks and grooves (an obstacle that is not
    // flat leaves such): no plane of theirs, and the plane is found as for any estimate.
    let tread = small_tread(12.0);
    let (mut mesh, _) = tread.mesh_in(&camera_pose());
    let positions = mesh.positions().to_vec();
    let crown: Vec<f64> = (0..positions.len())
        .map(|k| if k % 3 == 0 { 0.5 } else { 0.0 })
        .collect();
    assert!(plane_of_pressed_vertices(&positions, &crown, 2.0).is_none());
    let too_few: Vec<f64> = (0..positions.len())
        .map(|k| if k < 5 { 0.5 } else { 0.0 })
        .collect();
    assert!(plane_of_pressed_vertices(&positions, &too_few, 2.0).is_none());
    mesh.vertices.set_field(crate::geometry::ScalarField::new(
        crate::apply::COMPRESSION_FIELD,
        crate::geometry::ScalarType::F32,
        crown,
    ));
    let patch = measure_contact(&mesh, &uncompressed_against(None)).unwrap();
    assert!(patch.plane_fit.fitted && patch.plane_fit.pressed_vertices == 0);
}

/// Radius of the disc round the origin where `footprint_raster`'s surface comes within the
/// 2 mm band (mm): the tread near the plate, round the contact.
const NEAR_DISC_MM: f64 = 85.0;

/// A raster of `mask(x, y)` over a square of side `size` centred on the origin (plane mm):
/// clearance 0 in the mask, 1 mm elsewhere in the near disc, 10 mm beyond. Returns the raster,
/// the mask and the 2 mm band.
fn footprint_raster(
    size: f64,
    mask: impl Fn(f64, f64) -> bool,
) -> (ClearanceRaster, Vec<bool>, Vec<bool>) {
    let resolution = 0.25;
    let n = (size / resolution).round() as usize;
    let mut raster = square_raster(n, resolution, 10.0);
    let mut cells = vec![false; n * n];
    for row in 0..n {
        for col in 0..n {
            let [x, y] = raster.cell_centre(col, row);
            if mask(x, y) {
                raster.clearance[row * n + col] = 0.0;
                cells[row * n + col] = true;
            } else if x.hypot(y) <= NEAR_DISC_MM {
                raster.clearance[row * n + col] = 1.0;
            }
        }
    }
    let band = contact_mask(&raster, 2.0);
    (raster, cells, band)
}

/// An `n` × `n` raster of `resolution` mm cells on the plane z = 0, centred on its origin,
/// every cell at `clearance` (mm).
pub(super) fn square_raster(n: usize, resolution: f64, clearance: f32) -> ClearanceRaster {
    let plane = Plane {
        normal: Vector::z(),
        offset: 0.0,
    };
    let x0 = -0.5 * n as f64 * resolution;
    ClearanceRaster {
        frame: PlaneFrame::with_any_axes(&plane, Point::origin()),
        resolution_mm: resolution,
        cols: n,
        rows: n,
        x0,
        y0: x0,
        clearance: vec![clearance; n * n],
        u: None,
        v: None,
    }
}

/// Five blocks of different sizes round a circle: a footprint whose principal axes say
/// nothing about its turn (its second moments are nearly the same every way).
fn nearly_round_blocks(x: f64, y: f64) -> bool {
    let blocks = [
        (60.0, 0.0, 30.0, 12.0),
        (-10.0, 59.0, 14.0, 26.0),
        (-59.0, 10.0, 11.0, 34.0),
        (-5.0, -60.0, 22.0, 18.0),
        (12.0, 8.0, 9.0, 9.0),
    ];
    blocks
        .iter()
        .any(|&(cx, cy, w, h)| (x - cx).abs() <= 0.5 * w && (y - cy).abs() <= 0.5 * h)
}

#[test]
fn a_print_is_found_however_it_is_turned() {
    // The footprint lacks one of the print's five blocks (as an estimate with a hole would):
    // its principal axes lie 40° from the print's, so they do not say how the print lies.
    let without_fourth = |x: f64, y: f64| nearly_round_blocks(x, y) && y > -45.0;
    let (raster, mask, band) = footprint_raster(180.0, without_fourth);
    let footprint = mask.iter().filter(|&&m| m).count() as f64 * raster.cell_area();
    let expected = footprint / (footprint + 22.0 * 18.0);
    for mirrored in [false, true] {
        for turn in [-5.0, 17.0, 44.0, 91.0, 133.0, 200.0, 299.0] {
            let rendering = PrintRendering {
                rotation_deg: turn,
                mirrored,
                smudge_mm: 0.0,
                ..PrintRendering::default()
            };
            let scan = scan_print([0.0, 0.0], 180.0, &rendering, nearly_round_blocks);
            let print = threshold_print(&scan, rendering.dpi).unwrap();
            let comparison = compare_print(&print, &raster, &mask, &band).unwrap();
            assert!(
                (comparison.iou - expected).abs() < 0.01,
                "turned {turn}°, mirrored {mirrored}: {comparison:?}, IoU should be {expected}"
            );
            assert_eq!(comparison.mirrored, mirrored, "turned {turn}°");
        }
    }
}

#[test]
fn stray_ink_is_left_out_and_missing_contact_is_not() {
    // The print has the five blocks, a sixth block that the footprint lacks (within the 2 mm
    // band), and a label on the sheet well away from the band; the estimate has a hole under
    // the outer end of the first block.
    let (mut raster, mut mask, band) = footprint_raster(180.0, nearly_round_blocks);
    let hole = |x: f64, y: f64| x > 65.0 && y.abs() < 10.0;
    for row in 0..raster.rows {
        for col in 0..raster.cols {
            let [x, y] = raster.cell_centre(col, row);
            if hole(x, y) {
                raster.clearance[row * raster.cols + col] = f32::NAN;
                mask[row * raster.cols + col] = false;
            }
        }
    }
    let extra_block = |x: f64, y: f64| (x - 30.0).abs() <= 8.0 && (y + 25.0).abs() <= 6.0;
    let label = |x: f64, y: f64| (x - 110.0).abs() <= 20.0 && (y + 100.0).abs() <= 4.0;
    let rendering = PrintRendering {
        rotation_deg: 7.0,
        smudge_mm: 0.0,
        margin_mm: 60.0,
        ..PrintRendering::default()
    };
    let scan = scan_print([0.0, 0.0], 180.0, &rendering, |x, y| {
        nearly_round_blocks(x, y) || extra_block(x, y) || label(x, y)
    });
    let print = threshold_print(&scan, rendering.dpi).unwrap();
    let comparison = compare_print(&print, &raster, &mask, &band).unwrap();
    let footprint = mask.iter().filter(|&&m| m).count() as f64 * raster.cell_area();
    let (extra, label_area, in_hole) = (16.0 * 12.0, 40.0 * 8.0, 10.0 * 12.0);
    assert_eq!(comparison.stray_ink_regions, 1, "{comparison:?}");
    assert!(
        (comparison.stray_ink_mm2 - label_area).abs() < 0.05 * label_area,
        "{comparison:?}"
    );
    let printed = footprint + extra + in_hole;
    assert!(
        relative(comparison.area_mm2, printed).abs() < 0.01,
        "{comparison:?}"
    );
    // The missing block and the ink over the hole count against the footprint.
    let expected = footprint / printed;
    assert!(
        (comparison.iou - expected).abs() < 0.01,
        "{comparison:?} against {expected}"
    );
    assert!(
        (comparison.ink_without_estimate_mm2 - in_hole).abs() < 0.05 * in_hole,
        "{comparison:?}"
    );
    // Without the ink over the hole only the missing block counts against it.
    let measured = footprint / (footprint + extra);
    assert!(
        (comparison.iou_where_measured - measured).abs() < 0.01,
        "{comparison:?} against {measured}"
    );
}

#[test]
fn a_print_with_no_ink_near_the_footprint_is_refused() {
    // A ring of ink 120 mm out round a footprint whose 2 mm band ends 85 mm out: however it
    // is placed, all of it lies beyond the margin (17 mm) of the band's outline.
    let (raster, mask, band) = footprint_raster(180.0, nearly_round_blocks);
    let rendering = PrintRendering {
        rotation_deg: 0.0,
        smudge_mm: 0.0,
        ..PrintRendering::default()
    };
    let scan = scan_print([0.0, 0.0], 260.0, &rendering, |x, y| {
        (x.hypot(y) - 120.0).abs() <= 3.0
    });
    let print = threshold_print(&scan, rendering.dpi).unwrap();
    let result = compare_print(&print, &raster, &mask, &band);
    assert!(
        matches!(
            result,
            Err(PrintError::NoInkNearFootprint { regions: 1, .. })
        ),
        "{result:?}"
    );
}

/// `mesh` with every triangle steeper than 45° to the plate split in four, `times` over (the
/// new vertices are not shared between neighbours: the surface is the same, meshed more
/// densely on its walls, as a full-resolution outer mesh is).
fn walls_meshed_densely(mesh: &TriangleMesh, plate_normal: &Vector, times: usize) -> TriangleMesh {
    let mut positions = mesh.positions().to_vec();
    let mut faces = mesh.faces.clone();
    for _ in 0..times {
        let mut next = Vec::with_capacity(faces.len() * 2);
        for face in faces {
            let [a, b, c] = face.map(|i| positions[i as usize]);
            let normal = (b - a).cross(&(c - a));
            if normal.dot(plate_normal).abs() >= normal.norm() * 0.5_f64.sqrt() {
                next.push(face);
                continue;
            }
            let first = positions.len() as u32;
            positions.extend([
                Point::from((a.coords + b.coords) / 2.0),
                Point::from((b.coords + c.coords) / 2.0),
                Point::from((c.coords + a.coords) / 2.0),
            ]);
            let [ab, bc, ca] = [first, first + 1, first + 2];
            let [i, j, k] = face;
            next.extend([[i, ab, ca], [ab, j, bc], [ca, bc, k], [ab, bc, ca]]);
        }
        faces = next;
    }
    TriangleMesh::new(PointCloud::from_positions(positions), faces)
}

#[test]
fn the_found_level_does_not_depend_on_how_densely_the_walls_are_meshed() {
    // Blocks with rounded top edges, pressed flat, with estimation noise: the rounded wall
    // tops lie within the level window. Counting vertices, the walls' share of them decides
    // the level; counting area as the obstacle sees it, it does not.
    let tread = PressedTread {
        edge_radius: 3.0,
        ..small_tread(20.0)
    };
    let (mesh, coefficients) = tread.mesh_in(&camera_pose());
    let truth = Plane::from_coefficients(coefficients).unwrap();
    let dense = walls_meshed_densely(&mesh, &truth.normal, 3);
    assert!(dense.positions().len() > 2 * mesh.positions().len());
    let (coarse, dense) = (with_noise(mesh, 0.15, 11), with_noise(dense, 0.15, 12));
    let centre = Point::from(camera_pose().translation.vector);
    let level = |plane: &Plane| plane.signed_distance(&centre);
    let by_vertex = |m: &TriangleMesh| {
        level(
            &fit_contact_plane(m.positions(), None, 2.0, MIN_REAL_BAND_MM, None)
                .unwrap()
                .plane,
        )
    };
    let by_area = |m: &TriangleMesh| {
        level(
            &measure_contact(
                m,
                &ContactOptions {
                    uncompressed: true,
                    ..ContactOptions::default()
                },
            )
            .unwrap()
            .plane_fit
            .plane,
        )
    };
    let (vertex_coarse, vertex_dense) = (by_vertex(&coarse), by_vertex(&dense));
    let (area_coarse, area_dense) = (by_area(&coarse), by_area(&dense));
    let levels = format!(
        "level at the contact centre, by vertex {vertex_coarse:+.4} / {vertex_dense:+.4} mm, \
         by area {area_coarse:+.4} / {area_dense:+.4} mm (coarse / dense walls)"
    );
    // Measured: by vertex −0.016 / −1.886 mm, by area −0.016 / −0.017 mm.
    assert!((vertex_dense - vertex_coarse).abs() > 0.5, "{levels}");
    assert!((area_dense - area_coarse).abs() < 0.01, "{levels}");
    assert!(
        area_coarse.abs() < 0.05 && area_dense.abs() < 0.05,
        "{levels}"
    );
}

#[test]
fn holes_inside_the_outline_are_reported_and_filled_from_their_rims() {
    let (mut raster, mut mask, _) = footprint_raster(180.0, nearly_round_blocks);
    // A disc inside the block at (−5, −60); a rectangle across the inner edge (x = 45) of
    // the block at (60, 0), half on the block and half on the groove; a disc outside the
    // outline (above the block at (−10, 59), which ends at y = 72).
    let in_block = |x: f64, y: f64| (x + 5.0).hypot(y + 60.0) <= 5.0;
    let across_edge = |x: f64, y: f64| (40.0..50.0).contains(&x) && y.abs() <= 3.0;
    let outside = |x: f64, y: f64| x.hypot(y - 80.0) <= 4.0;
    for row in 0..raster.rows {
        for col in 0..raster.cols {
            let [x, y] = raster.cell_centre(col, row);
            if in_block(x, y) || across_edge(x, y) || outside(x, y) {
                raster.clearance[row * raster.cols + col] = f32::NAN;
                mask[row * raster.cols + col] = false;
            }
        }
    }
    let footprint = footprint_of_mask(&raster, &mask, 0.0).unwrap();
    let disc = std::f64::consts::PI * 25.0;
    let (unmeasured, in_contact) = (disc + 10.0 * 6.0, disc + 5.0 * 6.0);
    assert!(
        relative(footprint.unmeasured_area_mm2, unmeasured).abs() < 0.02,
        "{} mm² unmeasured, {unmeasured} expected",
        footprint.unmeasured_area_mm2
    );
    assert!(
        relative(footprint.unmeasured_contact_mm2, in_contact).abs() < 0.04,
        "{} mm² filled as contact, {in_contact} expected",
        footprint.unmeasured_contact_mm2
    );
    // The net area is what was measured.
    let measured = mask.iter().filter(|&&m| m).count() as f64 * raster.cell_area();
    assert_eq!(footprint.net_area_mm2, measured);
}
