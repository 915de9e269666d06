//! The method end to end on sections with known answers.

use super::synthetic::{MeridianPair, MeridianSpec, Sampling, meridian_pair, ring};
use super::*;
use nalgebra::{Point2, Rotation2, Vector2};

fn options(spacing: f64, neutral_offset: f64, origin: Point2<f64>) -> BakeOptions {
    BakeOptions {
        spacing: NodeSpacing::uniform(spacing),
        neutral_offset,
        normals: NormalMethod::AveragedChords,
        origin,
        origin_tolerance: DEFAULT_ORIGIN_TOLERANCE_MM,
        max_thickness: None,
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
        &ApplyOptions {
            origin: pair.deformed.origin,
            origin_tolerance: DEFAULT_ORIGIN_TOLERANCE_MM,
            neutral_offset: None,
        },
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
