//! The accuracy figures of the 2D section method, on the analytic sections of
//! `treadmap::section::synthetic`:
//!
//! - error against node spacing, with and without a neutral offset, on an SUV meridian section
//!   pressed 10, 20 and 30 mm by the neutral-line bending model;
//! - accuracy of `section extract` on rendered scans at 150, 300 and 600 dpi.
//!
//! `cargo run --release -p treadmap-cli --example section_accuracy [-- OUT_DIR]` prints the
//! tables; with OUT_DIR it also writes the 20 mm case's curves and a 300 dpi scan there, for
//! trying the commands by hand.

use nalgebra::{Rotation2, Vector2};
use std::path::PathBuf;
use treadmap::Curve2;
use treadmap::section::synthetic::{self, MeridianSpec, Sampling, ScanLook};
use treadmap::section::{self, ApplyOptions, BakeOptions, NodeSpacing, extract, polyline};

fn main() {
    let out: Option<PathBuf> = std::env::args().nth(1).map(PathBuf::from);
    let sampling = Sampling {
        inner_step: 0.5,
        outer_step: 0.1,
    };
    let frame = (Rotation2::new(0.3), Vector2::new(40.0, -250.0));
    println!("## Pressed SUV section: error against node spacing and neutral offset\n");
    println!(
        "per node: predicted node to measured outer; coverage: measured outer points to the \
predicted polyline (mm)\n"
    );
    println!(
        "| deflection | offset C | spacing | nodes | mean abs | rms | max abs | coverage mean | \
coverage max | inner length change |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for deflection in [10.0, 20.0, 30.0] {
        let pair = synthetic::meridian_pair(&MeridianSpec::suv(deflection), sampling, frame)
            .expect("the SUV section bends");
        if deflection == 20.0
            && let Some(dir) = &out
        {
            std::fs::create_dir_all(dir).expect("output folder");
            let write = |name: &str, c: &Curve2| {
                treadmap_io::write_curve(&dir.join(name), c).expect("curve written")
            };
            write("ref_inner.csv", &pair.reference.inner);
            write("ref_outer.csv", &pair.reference.outer);
            write("def_inner.csv", &pair.deformed.inner);
            write("def_outer.csv", &pair.deformed.outer);
            println!(
                "(wrote the curves to {}; origins {:.4},{:.4} and {:.4},{:.4})\n",
                dir.display(),
                pair.reference.origin.x,
                pair.reference.origin.y,
                pair.deformed.origin.x,
                pair.deformed.origin.y
            );
        }
        for offset in [0.0, 3.0, 4.0, 5.0] {
            let spacings: &[f64] = if deflection == 20.0 {
                &[4.0, 2.0, 1.0, 0.5, 0.25]
            } else {
                &[1.0]
            };
            for &spacing in spacings {
                let baked = section::bake(
                    &pair.reference.inner,
                    &pair.reference.outer,
                    &BakeOptions {
                        spacing: NodeSpacing::uniform(spacing),
                        neutral_offset: offset,
                        ..BakeOptions::at(pair.reference.origin)
                    },
                )
                .expect("bake");
                let prediction = section::apply(
                    &baked.profile,
                    &pair.deformed.inner,
                    &ApplyOptions::at(pair.deformed.origin),
                )
                .expect("apply");
                let c = section::compare(&prediction, &pair.deformed.outer).expect("compare");
                let l = section::inner_lengths(&baked.profile, &prediction);
                let cov = c.coverage.expect("coverage");
                println!(
                    "| {deflection} | {offset} | {spacing} | {} | {:.4} | {:.4} | {:.3} | {:.4} | \
{:.3} | {:+.3} % |",
                    c.stats.n,
                    c.stats.mean_abs_mm,
                    c.stats.rms_mm,
                    c.stats.max_abs_mm,
                    cov.mean_abs_mm,
                    cov.max_abs_mm,
                    l.total.change_percent
                );
            }
        }
    }
    println!("\n## Hand-sampled curves (all four), pressed 20 mm, 1 mm nodes\n");
    println!("| sampling step | noise sigma | smoothing | offset C | mean abs | rms | max abs |");
    println!("|---|---|---|---|---|---|---|");
    let pair = synthetic::meridian_pair(&MeridianSpec::suv(20.0), sampling, frame).expect("bends");
    for (step, sigma, smoothing) in [
        (2.0, 0.0, 0.0),
        (2.0, 0.1, 0.0),
        (2.0, 0.1, 4.0),
        (2.0, 0.25, 4.0),
        (2.0, 0.25, 8.0),
        (5.0, 0.25, 8.0),
    ] {
        let hand = |c: &Curve2, seed| synthetic::hand_sampled(c, step, sigma, seed);
        let (ri, ro, di) = (
            hand(&pair.reference.inner, 1),
            hand(&pair.reference.outer, 2),
            hand(&pair.deformed.inner, 3),
        );
        let measured = hand(&pair.deformed.outer, 4);
        for offset in [0.0, 5.0] {
            let options = BakeOptions {
                neutral_offset: offset,
                smoothing,
                ..BakeOptions::at(pair.reference.origin)
            };
            let apply_options = ApplyOptions {
                smoothing,
                ..ApplyOptions::at(pair.deformed.origin)
            };
            let result = section::bake(&ri, &ro, &options).and_then(|baked| {
                let prediction = section::apply(&baked.profile, &di, &apply_options)?;
                section::compare(&prediction, &measured)
            });
            match result {
                Ok(c) => println!(
                    "| {step} | {sigma} | {smoothing} | {offset} | {:.3} | {:.3} | {:.3} |",
                    c.stats.mean_abs_mm, c.stats.rms_mm, c.stats.max_abs_mm
                ),
                Err(e) => {
                    println!("| {step} | {sigma} | {smoothing} | {offset} | refused: {e} | | |")
                }
            }
        }
    }
    println!("\n## section extract on rendered scans (blur 0.8 px, noise 2 % grey)\n");
    println!(
        "| dpi | pixel (mm) | inner mean | inner p95 | inner max | outer mean | outer p95 | outer max |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for dpi in [150.0, 300.0, 600.0] {
        let look = ScanLook::flatbed(dpi, 5);
        let synthetic::ScannedSection { placed, image } =
            synthetic::scan_section(&pair.reference, &look, 10.0);
        if dpi == 300.0
            && let Some(dir) = &out
        {
            treadmap_io::write_grey_png(&dir.join("scan_300dpi.png"), &image, Some(dpi))
                .expect("scan written");
            treadmap_io::write_curve(&dir.join("scan_true_inner.csv"), &placed.inner).unwrap();
            treadmap_io::write_curve(&dir.join("scan_true_outer.csv"), &placed.outer).unwrap();
        }
        let found = extract::extract_section(&image, &extract::ExtractOptions::at_dpi(dpi))
            .expect("extract");
        let (im, ip, ix) = distances(&found.inner, &placed.inner);
        let (om, op, ox) = distances(&found.outer, &placed.outer);
        println!(
            "| {dpi} | {:.4} | {im:.4} | {ip:.4} | {ix:.3} | {om:.4} | {op:.4} | {ox:.3} |",
            25.4 / dpi
        );
    }
}

/// Mean, 95th percentile and largest distance from the found points to the true polyline.
fn distances(found: &Curve2, truth: &Curve2) -> (f64, f64, f64) {
    let mut d: Vec<f64> = found
        .points
        .iter()
        .map(|&p| polyline::project(&truth.points, p).distance)
        .collect();
    d.sort_by(f64::total_cmp);
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (
        mean,
        d[(0.95 * (d.len() - 1) as f64) as usize],
        d[d.len() - 1],
    )
}
