//! The generator's ground truth checked against independent computations, at coarse
//! resolution so the whole file runs in seconds.

use std::sync::OnceLock;
use treadmap::{Point, Vector};
use treadmap_synth::generate::{Case, SynthOptions, generate_case, generate_reference};
use treadmap_synth::measure::FieldOfView;
use treadmap_synth::mechanics::{self, shell::CONTACT_CENTRE};
use treadmap_synth::mesh::{ChartRegion, MaterialPoint, outer_mesh};
use treadmap_synth::scenario::Scenario;
use treadmap_synth::{SurfaceClass, TyreModel, TyreSpec};

fn agri() -> &'static TyreModel {
    static MODEL: OnceLock<TyreModel> = OnceLock::new();
    MODEL.get_or_init(|| TyreModel::new(&TyreSpec::agri()).expect("built-in tyre"))
}

fn options() -> SynthOptions {
    SynthOptions::coarse()
}

/// Coarse agri cases, generated once for all tests.
fn case(item: &str) -> &'static Case {
    static CASES: OnceLock<Vec<(String, Case)>> = OnceLock::new();
    let cases = CASES.get_or_init(|| {
        use rayon::prelude::*;
        [
            "none",
            "plate:10",
            "plate:20",
            "plate:30",
            "plate:40",
            "point:20",
            "long-cleat:30:60",
            "lat-cleat:30",
        ]
        .par_iter()
        .map(|s| {
            let scenario = Scenario::parse(s).expect("scenario");
            let case = generate_case(agri(), &scenario, &options(), 11).expect("case generates");
            (s.to_string(), case)
        })
        .collect()
    });
    &cases
        .iter()
        .find(|(s, _)| s == item)
        .unwrap_or_else(|| panic!("no case {item}"))
        .1
}

/// The loaded coarse agri tyre of `item`, for checks against the deformed surfaces.
fn loaded(item: &str) -> mechanics::LoadedTyre<'static> {
    let o = options();
    let scenario = Scenario::parse(item).expect("scenario");
    let fov = FieldOfView::new(agri(), &o.case.measurement, CONTACT_CENTRE);
    mechanics::load(
        agri(),
        &scenario,
        &o.case.obstacle,
        &o.case.mechanics,
        fov.theta_range,
    )
    .expect("loads")
}

/// Möller–Trumbore: distance along `dir` from `origin` to the triangle, if hit ahead.
fn ray_triangle(origin: &Point, dir: &Vector, tri: [Point; 3]) -> Option<f64> {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let p = dir.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - tri[0];
    let u = s.dot(&p) * inv;
    if !(-1e-9..=1.0 + 1e-9).contains(&u) {
        return None;
    }
    let q = s.cross(&e1);
    let v = dir.dot(&q) * inv;
    if v < -1e-9 || u + v > 1.0 + 1e-9 {
        return None;
    }
    let t = e2.dot(&q) * inv;
    (t > 1e-9).then_some(t)
}

#[test]
fn reference_outer_lies_outside_the_inner_at_the_intended_thickness() {
    let model = agri();
    // A patch of the reference outer mesh, hit by rays from the inner surface along its normal
    // (brute force over every triangle): the first hit is at the model's thickness.
    let region = ChartRegion {
        u_start: 600.0,
        u_length: 160.0,
        v_min: -200.0,
        v_max: 200.0,
    };
    let mesh = outer_mesh(model, &region, 2.0, false);
    let positions: Vec<Point> = mesh
        .points
        .iter()
        .map(|m| model.material_point(m.u, m.v, m.h))
        .collect();
    let triangles: Vec<[Point; 3]> = mesh
        .faces
        .iter()
        .map(|f| f.map(|i| positions[i as usize]))
        .collect();
    let (mut flat, mut flat_worst, mut wall, mut wall_worst) = (0, 0.0f64, 0, 0.0f64);
    for a in 0..24 {
        for b in 0..24 {
            let u = 620.0 + a as f64 * 5.13;
            let v = -190.0 + b as f64 * 16.3;
            let inner = model.inner_point(u, v);
            let hit = triangles
                .iter()
                .filter_map(|t| ray_triangle(&inner.position, &inner.normal, *t))
                .fold(f64::INFINITY, f64::min);
            let truth = model.thickness(u, v).expect("inside the beads");
            assert!(hit.is_finite(), "no outer surface above ({u}, {v})");
            assert!(
                hit > model.base_thickness(v) - 0.5,
                "outer surface too close to the inner at ({u}, {v}): {hit}"
            );
            let error = (hit - truth).abs();
            if model.near_lug_wall(u, v, 2.0) {
                wall += 1;
                wall_worst = wall_worst.max(error);
            } else {
                flat += 1;
                flat_worst = flat_worst.max(error);
            }
        }
    }
    assert!(flat > 300 && wall > 20, "flat {flat} wall {wall}");
    // A 2 mm mesh of a smooth surface curved at R ≥ 50 mm: chord error well under 0.05 mm.
    assert!(flat_worst < 0.05, "flat cells off by {flat_worst}");
    // Walls are sampled by the refined mesh: within about a millimetre at rounded edges.
    assert!(wall_worst < 1.5, "wall cells off by {wall_worst}");
}

#[test]
fn reference_scan_has_its_noise_and_frame() {
    let model = agri();
    let mut o = options().reference;
    o.edge_mm = 8.0;
    let reference = generate_reference(model, &o, 5).expect("reference");
    let sigma = o.noise_mm;
    let scanner_from_wheel = reference.wheel_from_scanner.inverse();
    let mut offsets = Vec::new();
    for (p, m) in reference
        .outer
        .vertices
        .positions
        .iter()
        .zip(&reference.outer_material)
        .step_by(7)
    {
        let wheel = reference.wheel_from_scanner * p;
        let truth = model.material_point(m.u, m.v, m.h);
        offsets.push((wheel - truth).norm());
    }
    let rms = (offsets.iter().map(|d| d * d).sum::<f64>() / offsets.len() as f64).sqrt();
    assert!(
        (rms - sigma).abs() < 0.05 * sigma,
        "reference noise rms {rms} vs {sigma}"
    );
    // Tags: every id, on the centreline, in the scanner frame.
    assert_eq!(reference.tags.len() as u32, model.tag_count());
    for (tag, chart) in reference.tags.iter().zip(model.tags()) {
        let truth = scanner_from_wheel * model.inner_point(chart.u, 0.0).position;
        assert!((tag.centre - truth).norm() < 6.0 * o.tag_noise_mm);
    }
}

#[test]
fn deflection_is_reached_and_no_rubber_penetrates() {
    for item in [
        "plate:10",
        "plate:40",
        "point:20",
        "long-cleat:30:60",
        "lat-cleat:30",
    ] {
        let c = case(item);
        let t = &c.truth;
        assert!(
            (t.deflection_reached_mm - t.deflection_mm).abs() < 0.5,
            "{item}: reached {} of {}",
            t.deflection_reached_mm,
            t.deflection_mm
        );
        let obstacle = c.obstacle.as_ref().expect("loaded");
        let contact = c
            .outer_truth
            .vertices
            .field("contact")
            .expect("contact field");
        let mut touching = 0;
        for (p, flag) in c.outer_truth.vertices.positions.iter().zip(&contact.values) {
            let d = obstacle.signed_distance(&(c.wheel_from_camera * p));
            assert!(d > -1e-6, "{item}: rubber {d} mm inside the obstacle");
            if *flag > 0.5 {
                touching += 1;
                assert!(d < 1e-6, "{item}: a contact vertex {d} mm off the obstacle");
            }
        }
        assert!(touching > 0, "{item}: no vertex in contact");
        // The carcass, not the rubber, takes most of the deflection.
        assert!(
            t.lug_compression.mean_contact_mm < 0.3 * t.deflection_mm,
            "{item}: {:?}",
            t.lug_compression
        );
    }
}

#[test]
fn contact_area_grows_with_deflection() {
    let areas: Vec<f64> = ["plate:10", "plate:20", "plate:30", "plate:40"]
        .iter()
        .map(|s| case(s).truth.contact.net_area_mm2)
        .collect();
    for w in areas.windows(2) {
        assert!(w[1] > w[0], "areas {areas:?}");
    }
    assert!(areas[0] > 500.0, "{areas:?}");
    // The SUV's flat, belted crown lifts off in the centre at large deflections; its
    // shoulders keep the area growing.
    let suv = TyreModel::new(&TyreSpec::suv()).expect("built-in tyre");
    let areas: Vec<f64> = {
        use rayon::prelude::*;
        ["plate:10", "plate:20", "plate:30", "plate:40"]
            .par_iter()
            .map(|s| {
                let scenario = Scenario::parse(s).expect("scenario");
                generate_case(&suv, &scenario, &options(), 3)
                    .expect("case")
                    .truth
                    .contact
                    .net_area_mm2
            })
            .collect()
    };
    for w in areas.windows(2) {
        assert!(w[1] > w[0], "suv areas {areas:?}");
    }
}

#[test]
fn inner_surface_strains_a_little_and_keeps_its_arc_length() {
    let model = agri();
    for item in ["plate:10", "plate:20", "plate:40", "long-cleat:30:60"] {
        let t = &case(item).truth;
        let s = &t.inner_strain;
        assert!(s.max_abs > 1e-3, "{item}: no inner strain at all {s:?}");
        assert!(s.max_abs < 0.15, "{item}: {s:?}");
        let a = &t.inner_arc_length;
        assert!(a.centreline_change.abs() < 0.01, "{item}: {a:?}");
        assert!(a.meridian_change.abs() < 0.01, "{item}: {a:?}");
        assert!(
            a.centreline_change.abs() > 1e-5,
            "{item}: the inner surface did not stretch"
        );
    }
    // Kirchhoff offset: along the centreline the inner liner's strain is the neutral surface's
    // plus the neutral depth times the change of the (signed) circumferential curvature.
    let c = model.neutral_depth();
    let r_inner = model.centreline_radius();
    let kappa0 = 1.0 / (r_inner + c);
    for item in ["plate:20", "long-cleat:30:60"] {
        let loaded = loaded(item);
        for offset in [-120.0, -60.0, 0.0, 45.0, 110.0] {
            let u0 = model.u_of_theta(CONTACT_CENTRE) + offset;
            let h = 2.0;
            let frame = |u: f64| loaded.inner_point(u, 0.0);
            let neutral = |u: f64| {
                let p = frame(u);
                p.position + p.normal * c
            };
            let (a, b, d) = (neutral(u0 - h), neutral(u0), neutral(u0 + h));
            let (h1, h2) = ((b - a).norm(), (d - b).norm());
            let curvature_vector = ((d - b) / h2 - (b - a) / h1) * (2.0 / (h1 + h2));
            // Convex seen from outside is positive: the curvature points against the normal.
            let kappa = -curvature_vector.dot(&frame(u0).normal);
            let neutral_strain = (d - a).norm() / (2.0 * h * (r_inner + c) / r_inner) - 1.0;
            let inner_strain =
                (frame(u0 + h).position - frame(u0 - h).position).norm() / (2.0 * h) - 1.0;
            let expected = (1.0 + neutral_strain) * (1.0 - c * kappa) / (1.0 - c * kappa0) - 1.0;
            assert!(
                (inner_strain - expected).abs() < 2e-4,
                "{item} at {offset}: inner {inner_strain} vs {expected} (neutral {neutral_strain}, \
κ {kappa}, κ₀ {kappa0})"
            );
        }
    }
}

#[test]
fn beads_stay_on_the_rim_and_the_unloaded_case_is_the_reference() {
    let model = agri();
    let loaded = loaded("plate:40");
    let half = model.half_length();
    for k in -10..=10 {
        let u = model.u_of_theta(CONTACT_CENTRE) + 15.0 * k as f64;
        for v in [-half, half] {
            let moved =
                (loaded.inner_point(u, v).position - model.inner_point(u, v).position).norm();
            assert!(moved < 0.01, "bead moved {moved} mm at u {u}");
        }
    }
    let none = case("none");
    let us = none.outer_truth.vertices.field("u").expect("u");
    let vs = none.outer_truth.vertices.field("v").expect("v");
    let hs = none.outer_truth.vertices.field("h").expect("h");
    for (i, p) in none
        .outer_truth
        .vertices
        .positions
        .iter()
        .enumerate()
        .step_by(13)
    {
        let m = MaterialPoint {
            u: us.values[i],
            v: vs.values[i],
            h: hs.values[i],
        };
        let truth = model.material_point(m.u, m.v, m.h);
        let wheel = none.wheel_from_camera * p;
        // h is stored in single precision.
        assert!(
            (wheel - truth).norm() < 1e-4,
            "unloaded outer off the reference"
        );
        assert!((model.thickness(m.u, m.v).unwrap() - m.h).abs() < 1e-5);
    }
}

#[test]
fn inner_cloud_noise_outliers_and_tags_match_the_settings() {
    let model = agri();
    let o = options();
    let c = case("plate:30");
    let m = &o.case.measurement;
    let fov = FieldOfView::new(model, m, CONTACT_CENTRE);
    let loaded = loaded("plate:30");
    let n = c.inner_cloud.len();
    assert!(
        n > m.inner_points * 8 / 10 && n <= m.inner_points * 11 / 10,
        "{n} points"
    );
    assert!(
        c.inner_cloud.normals.is_none(),
        "a DIC cloud has no normals"
    );
    let mut offsets = Vec::new();
    let mut outliers = 0;
    for (p, truth) in c.inner_cloud.positions.iter().zip(&c.inner_truth) {
        let surface = loaded.inner_point(truth.u, truth.v);
        let d = c.wheel_from_camera * p - surface.position;
        let along = d.dot(&surface.normal);
        let across = (d - surface.normal * along).norm();
        assert!(across < 1e-6, "noise must be along the normal");
        if truth.outlier {
            outliers += 1;
            assert!(along.abs() >= m.outlier_range_mm[0] - 1e-9);
        } else {
            offsets.push(along);
        }
    }
    let count = offsets.len() as f64;
    let mean = offsets.iter().sum::<f64>() / count;
    let std = (offsets.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / count).sqrt();
    let sigma = m.inner_noise_mm;
    assert!(mean.abs() < 4.0 * sigma / count.sqrt(), "mean {mean}");
    assert!((std - sigma).abs() < 0.03 * sigma, "std {std} vs {sigma}");
    let expected = m.outlier_fraction * n as f64;
    assert!(
        (outliers as f64 - expected).abs() < 4.0 * expected.sqrt() + 1.0,
        "{outliers} outliers, expected {expected}"
    );
    // Holes are empty.
    for hole in &c.truth.inner_cloud.holes {
        assert!(c.inner_truth.iter().all(|t| {
            let du = t.u - hole.u;
            du * du + (t.v - hole.v).powi(2) > hole.radius_mm * hole.radius_mm
        }));
    }
    // Tags: visible ones only, on the loaded centreline within their noise.
    assert!(c.tags.len() >= 4);
    for tag in c.tags.iter() {
        let chart = model.tags()[tag.id as usize];
        assert!(fov.contains_u(model, chart.u));
        let truth = loaded.inner_point(chart.u, 0.0).position;
        assert!((c.wheel_from_camera * tag.centre - truth).norm() < 6.0 * m.tag_noise_mm);
    }
}

#[test]
fn lugs_keep_their_volume_and_walls_are_marked() {
    let c = case("plate:30");
    let comp = &c.truth.lug_compression;
    assert!(comp.lost_volume_mm3 > 100.0, "{comp:?}");
    // Each wall gives back the rubber behind it: the two agree up to the grid.
    assert!(
        (comp.lost_volume_mm3 - comp.bulged_volume_mm3).abs() < 0.05 * comp.lost_volume_mm3,
        "{comp:?}"
    );
    let classes = c
        .outer_truth
        .vertices
        .field("surface_class")
        .expect("field");
    for code in [SurfaceClass::Base, SurfaceClass::Top, SurfaceClass::Wall] {
        assert!(classes.values.iter().any(|&v| v == code.code() as f64));
    }
    // The measured outside misses what the plate hides.
    assert!(c.truth.outer_measured.hidden_vertices > 0);
    assert!(c.outer_measured.vertices.len() < c.outer_truth.vertices.len() * 2);
}
