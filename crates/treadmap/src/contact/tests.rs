//! The whole measurement on analytic treads with exact answers.

use super::analytic::{PressedTread, PrintRendering, scan_footprint};
use super::*;
use crate::geometry::{Point, Vector};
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

#[test]
fn uncompressed_estimate_touches_where_it_reaches_the_obstacle() {
    // An estimate without compression: the exact tread against a plate moved 1.5 mm into it,
    // so the rubber that would be pressed lies beyond the plate by up to 1.5 mm.
    const PRESSED_MM: f64 = 1.5;
    let tread = small_tread(12.0);
    let (mesh, coefficients) = tread.mesh_in(&camera_pose());
    let plate = Plane::from_coefficients(coefficients).unwrap();
    let shifted = |p: &Plane| Plane {
        normal: p.normal,
        offset: p.offset - PRESSED_MM,
    };
    // The tyre is on the normal's side: moving the plane towards it by the pressing depth.
    let towards_tyre = if mesh
        .vertices
        .positions
        .iter()
        .filter(|q| plate.signed_distance(q) > 0.0)
        .count()
        > mesh.vertices.len() / 2
    {
        shifted(&plate)
    } else {
        shifted(&plate.flipped())
    };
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
