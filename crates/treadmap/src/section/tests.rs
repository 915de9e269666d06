//! The method end to end on sections with known answers.

use super::synthetic::{MeridianPair, MeridianSpec, Sampling, meridian_pair, ring};
use super::*;
use nalgebra::{Point2, Rotation2, Vector2};

fn options(spacing: f64, neutral_offset: f64, origin: Point2<f64>) -> BakeOptions {
    BakeOptions {
        spacing: NodeSpacing::uniform(spacing),
        neutral_offset,
        ..BakeOptions::at(origin)
    }
}

#[test]
fn ring_gives_its_thickness_exactly() {
    let thickness = 12.5;
    let section = ring(100.0, thickness, 1.4, 1f64.to_radians());
    for offset in [0.0, 4.0] {
        let baked = bake(
            &section.inner,
            &section.outer,
            &options(1.0, offset, section.origin),
        )
        .unwrap();
        let profile = &baked.profile;
        assert_eq!(baked.misses_before + baked.misses_after, 0);
        let worst = profile
            .nodes
            .iter()
            .map(|n| (n.thickness - thickness).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-6,
            "offset {offset}: worst thickness error {worst:e}"
        );
        // Nodes are evenly spaced on the measuring line: on the inner circle, or on the
        // circle `offset` outside it.
        let n = &profile.nodes[profile.nodes.len() / 2 + 7];
        let angle = n.inner.y.atan2(n.inner.x) + 0.5 * std::f64::consts::PI;
        assert!((angle * (100.0 + offset) - n.s).abs() < 1e-6);
    }
}

/// The SUV section pressed 20 mm, the deformed one in another frame.
fn pressed(inner_step: f64) -> MeridianPair {
    let spec = MeridianSpec::suv(20.0);
    let sampling = Sampling {
        inner_step,
        outer_step: 0.1,
    };
    let frame = (Rotation2::new(0.3), Vector2::new(40.0, -250.0));
    meridian_pair(&spec, sampling, frame).unwrap()
}

fn predict(pair: &MeridianPair, spacing: f64, offset: f64) -> (Comparison, InnerLengths) {
    let baked = bake(
        &pair.reference.inner,
        &pair.reference.outer,
        &options(spacing, offset, pair.reference.origin),
    )
    .unwrap();
    let prediction = apply(
        &baked.profile,
        &pair.deformed.inner,
        &ApplyOptions::at(pair.deformed.origin),
    )
    .unwrap();
    let comparison = compare(&prediction, &pair.deformed.outer).unwrap();
    (comparison, inner_lengths(&baked.profile, &prediction))
}

#[test]
fn pressed_section_error_table() {
    let pair = pressed(0.5);
    for offset in [0.0, 3.0, 4.0, 5.0] {
        for spacing in [4.0, 2.0, 1.0, 0.5, 0.25] {
            let (c, l) = predict(&pair, spacing, offset);
            eprintln!(
                "C {offset} h {spacing}: n {} mean {:.4} mean_abs {:.4} rms {:.4} max {:.4} | cov mean {:.4} rms {:.4} max {:.4} | inner total {:+.4}% common {:+.4}%",
                c.stats.n,
                c.stats.mean_mm,
                c.stats.mean_abs_mm,
                c.stats.rms_mm,
                c.stats.max_abs_mm,
                c.coverage.unwrap().mean_abs_mm,
                c.coverage.unwrap().rms_mm,
                c.coverage.unwrap().max_abs_mm,
                l.total.change_percent,
                l.common.change_percent
            );
        }
    }
}

/// Largest and mean distance from `points` to the polyline `truth`.
fn distances_to(points: &crate::Curve2, truth: &crate::Curve2) -> (f64, f64) {
    let d: Vec<f64> = points
        .points
        .iter()
        .map(|&p| polyline::project(&truth.points, p).distance)
        .collect();
    (
        d.iter().sum::<f64>() / d.len() as f64,
        d.iter().fold(0.0, |m: f64, v| m.max(*v)),
    )
}

#[test]
fn extract_finds_the_curves_of_a_scanned_section() {
    let dpi = 150.0;
    let look = synthetic::ScanLook {
        dpi,
        background: 0.08,
        paint: 0.92,
        blur_px: 0.8,
        noise: 0.02,
        seed: 3,
    };
    let scan = synthetic::scan_section(&pressed(0.5).reference, &look, 10.0);
    let section = &scan.placed;
    let found =
        extract::extract_section(&scan.image, &extract::ExtractOptions::at_dpi(dpi)).unwrap();
    let (inner_mean, inner_max) = distances_to(&found.inner, &section.inner);
    let (outer_mean, outer_max) = distances_to(&found.outer, &section.outer);
    eprintln!(
        "{dpi} dpi: inner mean {inner_mean:.4} max {inner_max:.4}; outer mean {outer_mean:.4} max {outer_max:.4}; threshold {}",
        found.threshold
    );
    // The inner curve ends at the bead corners, as the truth does.
    let ends = |c: &crate::Curve2| (c.points[0], c.points[c.len() - 1]);
    let (a, b) = ends(&found.inner);
    let (ta, tb) = ends(&section.inner);
    assert!(
        (a - ta).norm() < 1.0 && (b - tb).norm() < 1.0,
        "{a} {ta} {b} {tb}"
    );
    assert!(
        inner_mean < 0.02 && outer_mean < 0.03,
        "{inner_mean} {outer_mean}"
    );
    assert!(
        inner_max < 0.2 && outer_max < 0.3,
        "{inner_max} {outer_max}"
    );
}

#[test]
fn outer_that_dodges_some_normals_is_a_gap_not_an_invention() {
    let line = |pts: &[(f64, f64)]| {
        crate::Curve2::new(pts.iter().map(|&(x, y)| Point2::new(x, y)).collect())
    };
    let inner = crate::Curve2::new((-50..=50).map(|x| Point2::new(x as f64, 0.0)).collect());
    // The outer curve dips below the inner one between x = -8 and 8: normals there meet it
    // only behind their nodes.
    let outer = line(&[
        (-50.0, 5.0),
        (-8.0, 5.0),
        (-8.0, -5.0),
        (8.0, -5.0),
        (8.0, 5.0),
        (50.0, 5.0),
    ]);
    let err = bake(&inner, &outer, &options(1.0, 0.0, Point2::new(-30.0, 0.0))).unwrap_err();
    assert_eq!(err.role, CurveRole::ReferenceOuter);
    assert_eq!(
        err.problem,
        // The normal at s = 38 (x = 8) only grazes the corner at (8, 5): no crossing.
        SectionProblem::OuterGap {
            from_s: 22.0,
            to_s: 39.0
        }
    );
}

#[test]
fn normals_beyond_the_outer_ends_are_marked_not_invented() {
    let inner = ring(100.0, 10.0, 1.2, 1f64.to_radians());
    let narrow = ring(100.0, 10.0, 0.8, 1f64.to_radians());
    let baked = bake(
        &inner.inner,
        &narrow.outer,
        &options(1.0, 0.0, inner.origin),
    )
    .unwrap();
    assert!(baked.misses_before > 30 && baked.misses_after > 30);
    assert_eq!(
        baked.misses_before + baked.misses_after,
        baked.profile.nodes.len() - baked.profile.hits()
    );
    for n in &baked.profile.nodes {
        // The outer arc spans ±0.8 rad: its end normals are at s = ±80 mm.
        if n.s.abs() < 79.5 {
            assert!(
                (n.thickness - 10.0).abs() < 1e-5,
                "s {}: {}",
                n.s,
                n.thickness
            );
        } else if n.s.abs() > 80.5 {
            assert!(n.thickness.is_nan(), "s {}: {}", n.s, n.thickness);
        }
    }
    // Applied, the nodes without a thickness get no predicted point.
    let prediction = apply(
        &baked.profile,
        &inner.inner,
        &ApplyOptions {
            origin: inner.origin,
            origin_tolerance: 1.0,
            neutral_offset: Some(0.0),
            smoothing: 0.0,
        },
    )
    .unwrap();
    assert_eq!(prediction.outer_points().count(), baked.profile.hits());
}
