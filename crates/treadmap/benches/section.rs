//! The 2D section method at full size: bake and apply on the synthetic SUV section (1 mm and
//! 0.25 mm nodes against a 0.1 mm outer polyline), and contour extraction from 300 dpi scans.
//!
//! `cargo bench -p treadmap --bench section`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Rotation2, Vector2};
use std::hint::black_box;
use treadmap::section::synthetic::{self, MeridianSpec, Sampling, ScanLook};
use treadmap::section::{ApplyOptions, BakeOptions, NodeSpacing, apply, bake, extract};

fn section_method(c: &mut Criterion) {
    let sampling = Sampling {
        inner_step: 0.5,
        outer_step: 0.1,
    };
    let frame = (Rotation2::new(0.3), Vector2::new(40.0, -250.0));
    let pair = synthetic::meridian_pair(&MeridianSpec::suv(20.0), sampling, frame).unwrap();
    for spacing in [1.0, 0.25] {
        let options = BakeOptions {
            spacing: NodeSpacing::uniform(spacing),
            neutral_offset: 5.0,
            ..BakeOptions::at(pair.reference.origin)
        };
        c.bench_function(&format!("section bake, {spacing} mm nodes"), |b| {
            b.iter(|| {
                bake(
                    black_box(&pair.reference.inner),
                    &pair.reference.outer,
                    &options,
                )
            })
        });
        let profile = bake(&pair.reference.inner, &pair.reference.outer, &options)
            .unwrap()
            .profile;
        let apply_options = ApplyOptions::at(pair.deformed.origin);
        c.bench_function(&format!("section apply, {spacing} mm nodes"), |b| {
            b.iter(|| apply(&profile, black_box(&pair.deformed.inner), &apply_options))
        });
    }
    // A 300 dpi scan of the section: 2791 × 2273 pixels.
    let dpi = 300.0;
    let mut section = pair.reference.clone();
    for p in section
        .inner
        .points
        .iter_mut()
        .chain(section.outer.points.iter_mut())
    {
        *p += Vector2::new(120.0, 40.0);
    }
    let look = ScanLook::flatbed(dpi, 1);
    let image =
        synthetic::render_painted_section(&section.inner, &section.outer, 2800, 2300, &look);
    let options = extract::ExtractOptions {
        mm_per_pixel: 25.4 / dpi,
        threshold: None,
        point_spacing: None,
        presmooth_px: extract::DEFAULT_PRESMOOTH_PX,
        smoothing_px: extract::DEFAULT_SMOOTHING_PX,
    };
    let mut group = c.benchmark_group("section extract");
    group.sample_size(10);
    group.bench_function("300 dpi scan, 2791 × 2273 px", |b| {
        b.iter(|| extract::extract_section(black_box(&image), &options).unwrap())
    });
    group.finish();
}

criterion_group!(benches, section_method);
criterion_main!(benches);
