//! Where `contact --uncompressed` on an estimate differs from the truth, on one synthetic
//! plate case: the estimate's real-contact mask against the truth's cell by cell, the
//! disagreement split by cause and region, the estimate against the exact unloaded surface,
//! and how far the plane found in the estimate is off (with the alternatives tried for it).
//!
//! ```sh
//! cargo run --release -p treadmap-cli --example contact_diag -- \
//!     CASE_DIR ESTIMATE.ply|unloaded PLANE OUT_PREFIX [--variants]
//! ```
//!
//! CASE_DIR is a `treadmap synth` case (`truth.json`, `outer_truth.ply`). `unloaded` measures
//! the exact unloaded surface: `outer_truth.ply` with every vertex moved beyond the plate by
//! its `compression`. PLANE: `true` (the plate), `auto` (the one `contact` finds),
//! `axle:X,Y,Z` (the one `contact --axle X,Y,Z` finds, parallel to the wheel's axle),
//! `true-normal` (the true normal at the found plane's level under the true contact),
//! `true-level` (the found normal through the true contact), or `onesidedW` (the found plane
//! turned about its contact's centre to the orientation of the area-weighted least squares on
//! everything beyond it and up to W mm above it, iterated). `--variants` prints the other
//! orientations tried, fitted on the raster of PLANE.
//! Writes OUT_PREFIX_print.png (the truth's contact as a 100 dpi ink print, as the demo
//! renders it), OUT_PREFIX_overlay.png (black: both in contact; red: truth only; blue: estimate
//! only; yellow: no estimate surface; grey: clearance) and OUT_PREFIX_diff.png (estimate minus
//! unloaded clearance, ±0.5 mm, red where the estimate is further from the plate).

use anyhow::{Context, Result, bail};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde_json::Value;
use std::collections::VecDeque;
use std::path::Path;
use treadmap::contact::analytic::{PrintRendering, scan_footprint};
use treadmap::contact::{
    ClearanceRaster, ContactOptions, ContactPatch, Plane, measure_contact, top_face_contact,
};
use treadmap::geometry::Point;
use treadmap_io::image::{RgbImage, write_png};

/// Distance classes from the truth contact's outline (mm).
const EDGE_MM: f64 = 1.0;
const NEAR_EDGE_MM: f64 = 3.0;
/// The outer share of the truth contact's length (ends) and width (shoulders).
const END_SHARE: f64 = 0.15;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        bail!("usage: contact_diag CASE_DIR ESTIMATE.ply|unloaded PLANE OUT_PREFIX [--variants]")
    }
    let case = Path::new(&args[1]);
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(case.join("truth.json"))?)?;
    let coefficients: [f64; 4] = serde_json::from_value(truth["obstacle_camera"]["plane"].clone())
        .context("truth.json: obstacle_camera.plane")?;
    let true_plane = Plane::from_coefficients(coefficients).context("the plate plane")?;
    let truth_area = truth["contact"]["net_area_mm2"]
        .as_f64()
        .context("truth.json: contact.net_area_mm2")?;
    let truth_mesh = treadmap_io::read_scan(&case.join("outer_truth.ply"))?.mesh;
    let truth_patch = measure_contact(
        &truth_mesh,
        &ContactOptions {
            plane: Some(true_plane),
            ..ContactOptions::default()
        },
    )?;
    // Oriented towards the tyre.
    let true_plane = truth_patch.plane_fit.plane;
    let centre = truth_patch.raster.frame.origin;
    let unloaded_mesh = {
        let mut mesh = truth_mesh.clone();
        let compression = mesh
            .vertices
            .field("compression")
            .context("outer_truth.ply has no compression field")?
            .values
            .clone();
        for (p, c) in mesh.vertices.positions.iter_mut().zip(compression) {
            *p -= true_plane.normal * c;
        }
        // Moved back already: `contact --uncompressed` must not take it back a second time.
        mesh.vertices.remove_field("compression");
        mesh
    };
    let estimate = if args[2] == "unloaded" {
        unloaded_mesh.clone()
    } else {
        treadmap_io::read_scan(Path::new(&args[2]))?.mesh
    };
    let uncompressed = |plane| ContactOptions {
        plane,
        uncompressed: true,
        ..ContactOptions::default()
    };
    let mut axle = None;
    let plane = match args[3].as_str() {
        "true" => Some(true_plane),
        "auto" => None,
        given if given.starts_with("axle:") => {
            let a: Vec<f64> = given["axle:".len()..]
                .split(',')
                .map(|v| v.parse().context("axle:X,Y,Z"))
                .collect::<Result<_>>()?;
            axle = Some(Vector3::new(a[0], a[1], a[2]).normalize());
            None
        }
        turn if turn.starts_with("onesided") => {
            // The found plane turned, about the foot of its contact's centre, to the
            // orientation of the one-sided area-weighted fit.
            let window: f64 = turn["onesided".len()..].parse().unwrap_or(1.0);
            let found = measure_contact(&estimate, &uncompressed(None))?;
            let er = &found.raster;
            let normal = window_plane(er, &[window], true).plane(&er.frame).normal;
            Some(Plane {
                normal,
                offset: -normal.dot(&er.frame.origin.coords),
            })
        }
        mix => {
            let found = measure_contact(&estimate, &uncompressed(None))?
                .plane_fit
                .plane;
            Some(match mix {
                "true-normal" => Plane {
                    normal: true_plane.normal,
                    offset: -true_plane.normal.dot(&centre.coords) + found.signed_distance(&centre),
                },
                "true-level" => Plane {
                    normal: found.normal,
                    offset: -found.normal.dot(&centre.coords),
                },
                other => bail!("unknown plane {other}"),
            })
        }
    };
    let patch = measure_contact(
        &estimate,
        &ContactOptions {
            parallel_to_axle: axle,
            ..uncompressed(plane)
        },
    )?;
    let unloaded = measure_contact(&unloaded_mesh, &uncompressed(Some(true_plane)))?;
    // The truth's contact as a scanned ink print (100 dpi, noise, a smudge, turned 3°,
    // mirrored), for `contact --print OUT_PREFIX_print.png --print-dpi 100`.
    let rendering = PrintRendering::default();
    let scan = scan_footprint(
        &truth_patch.raster,
        &truth_patch.real_contact_mask,
        &rendering,
    );
    let print = RgbImage::from_luminance(scan.width, scan.height, &scan.luminance);
    write_png(Path::new(&format!("{}_print.png", args[4])), &print)?;
    let d = Diagnosis::new(&truth_patch, &patch, &unloaded);
    d.plane(&true_plane, &centre);
    d.areas(truth_area);
    d.disagreement(truth_area);
    d.against_unloaded(&args[4])?;
    d.edge_profile();
    d.overlay(&args[4])?;
    d.oracle(&true_plane, &centre);
    d.blocks();
    if args.iter().any(|a| a == "--variants") {
        d.variants(&true_plane, &centre);
    }
    Ok(())
}

/// The estimate's raster with the truth's masks and clearance looked up under each cell.
struct Diagnosis<'a> {
    est: &'a ContactPatch,
    unloaded: &'a ContactPatch,
    truth_mask: Vec<bool>,
    truth_clearance: Vec<f32>,
    /// Cells (chessboard) to the truth contact's outline.
    outline_distance: Vec<usize>,
}

impl<'a> Diagnosis<'a> {
    fn new(truth: &ContactPatch, est: &'a ContactPatch, unloaded: &'a ContactPatch) -> Self {
        let (er, tr) = (&est.raster, &truth.raster);
        let n = er.cols * er.rows;
        let mut truth_mask = vec![false; n];
        let mut truth_clearance = vec![f32::NAN; n];
        for (i, (m, c)) in truth_mask.iter_mut().zip(&mut truth_clearance).enumerate() {
            if let Some(j) = lookup(er, tr, i) {
                *m = truth.real_contact_mask[j];
                *c = tr.clearance[j];
            }
        }
        let outline_distance = distance_to_outline(&truth_mask, er.cols, er.rows);
        Diagnosis {
            est,
            unloaded,
            truth_mask,
            truth_clearance,
            outline_distance,
        }
    }

    fn raster(&self) -> &ClearanceRaster {
        &self.est.raster
    }

    fn plane(&self, true_plane: &Plane, centre: &Point) {
        let found = self.est.plane_fit.plane;
        let frame = &self.raster().frame;
        let tilt = found.normal - true_plane.normal * found.normal.dot(&true_plane.normal);
        println!(
            "plane: {:.3}° off (along the rolling direction {:+.3}°, across {:+.3}°), the true contact's centre {:+.3} mm from it",
            angle_deg(&found, true_plane),
            tilt.dot(&frame.x_axis).asin().to_degrees(),
            tilt.dot(&frame.y_axis).asin().to_degrees(),
            found.signed_distance(centre),
        );
        if let Some(face) = self.est.top_face {
            println!(
                "top face: σ {:.3} mm, window {:.3} mm, fringe left out {:.0} mm²",
                self.est.uncertainty.sigma_mm, face.window_mm, face.fringe_area_mm2
            );
        }
    }

    fn areas(&self, truth_area: f64) {
        let cell = self.raster().cell_area();
        let e = &self.est.real_contact_mask;
        let t = &self.truth_mask;
        let count =
            |f: &dyn Fn(usize) -> bool| (0..t.len()).filter(|&i| f(i)).count() as f64 * cell;
        let (est, truth_in_view) = (count(&|i| e[i]), count(&|i| t[i]));
        let iou = count(&|i| e[i] && t[i]) / count(&|i| e[i] || t[i]);
        // Where the estimate has a surface: what the estimate says, without its holes.
        let measured = |i: usize| !self.raster().clearance[i].is_nan();
        let iou_measured = count(&|i| e[i] && t[i]) / count(&|i| measured(i) && (e[i] || t[i]));
        println!(
            "areas: truth.json {truth_area:.0} mm², truth contact {truth_in_view:.0}, estimate {est:.0} ({:+.1} % vs truth.json); mask IoU {iou:.3} ({iou_measured:.3} where the estimate has a surface)",
            100.0 * (est - truth_area) / truth_area
        );
    }

    /// Why each cell in one mask only is there, by distance from the outline and region.
    fn disagreement(&self, truth_area: f64) {
        let er = self.raster();
        let (e, t) = (&self.est.real_contact_mask, &self.truth_mask);
        let band = self.est.uncertainty.band_mm as f32;
        let extent = Extent::of(er, t);
        let mut missed: Vec<(String, f64)> = Vec::new();
        let mut extra: Vec<(String, f64)> = Vec::new();
        for i in 0..t.len() {
            let c = er.clearance[i];
            let (rows, why) = match (t[i], e[i]) {
                (true, false) => (
                    &mut missed,
                    if c.is_nan() {
                        "no estimate surface"
                    } else if c > band {
                        gap_class(c, "not reached")
                    } else {
                        "beyond, left out as fringe"
                    },
                ),
                (false, true) => (&mut extra, gap_class(self.truth_clearance[i], "truth gap")),
                _ => continue,
            };
            let d = self.outline_distance[i] as f64 * er.resolution_mm;
            let ring = if d <= EDGE_MM {
                "outline ≤1 mm"
            } else if d <= NEAR_EDGE_MM {
                "outline 1–3 mm"
            } else {
                "inside >3 mm"
            };
            let key = format!("{why:28} {ring:15} {}", extent.region(er, i));
            match rows.iter_mut().find(|(k, _)| *k == key) {
                Some(r) => r.1 += er.cell_area(),
                None => rows.push((key, er.cell_area())),
            }
        }
        for (title, rows) in [
            ("missed (truth only)", &mut missed),
            ("extra (estimate only)", &mut extra),
        ] {
            rows.sort_by(|a, b| b.1.total_cmp(&a.1));
            let total: f64 = rows.iter().map(|r| r.1).sum();
            println!(
                "{title}: {total:.0} mm² ({:.1} % of truth.json)",
                100.0 * total / truth_area
            );
            for (k, a) in rows.iter().take(10) {
                println!("   {k:60} {a:6.0}");
            }
        }
        // Height above the local top face: extra cells against cells both call contact.
        let face = top_face_contact(er, self.est.uncertainty.band_mm);
        let bins = [0.0f32, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, f32::INFINITY];
        for (title, select) in [("extra", (false, true)), ("agreeing", (true, true))] {
            let mut hist = vec![0usize; bins.len() - 1];
            for i in (0..t.len()).filter(|&i| (t[i], e[i]) == select) {
                let h = face.height_above_face[i].max(0.0);
                hist[bins
                    .windows(2)
                    .position(|w| h >= w[0] && h < w[1])
                    .unwrap_or(0)] += 1;
            }
            let total = hist.iter().sum::<usize>().max(1) as f64;
            let shares: Vec<String> = hist
                .iter()
                .map(|&c| format!("{:.0}", 100.0 * c as f64 / total))
                .collect();
            println!(
                "   {title} cells, % by height above the top face (0, .02, .05, .1, .15, .2, .25, .3 mm, more): {}",
                shares.join(" ")
            );
        }
    }

    /// The estimate against the exact unloaded surface on the same cells.
    fn against_unloaded(&self, prefix: &str) -> Result<()> {
        let (er, ur) = (self.raster(), &self.unloaded.raster);
        let (e, t) = (&self.est.real_contact_mask, &self.truth_mask);
        let mut image = RgbImage::new(er.cols as u32, er.rows as u32, [255; 3]);
        let (mut sum, mut sum_sq, mut n) = (0.0, 0.0, 0usize);
        let (mut extra, mut extra_in_unloaded) = (0usize, 0usize);
        let mut extra_diff = [0usize; 8];
        for i in 0..t.len() {
            let Some(j) = lookup(er, ur, i) else { continue };
            let (a, b) = (er.clearance[i], ur.clearance[j]);
            if a.is_nan() || b.is_nan() {
                continue;
            }
            let d = (a - b) as f64;
            if e[i] && self.unloaded.real_contact_mask[j] {
                sum += d;
                sum_sq += d * d;
                n += 1;
            }
            if e[i] && !t[i] {
                extra += 1;
                extra_in_unloaded += usize::from(self.unloaded.real_contact_mask[j]);
                extra_diff[((d + 1.0) / 0.25).floor().clamp(0.0, 7.0) as usize] += 1;
            }
            if a.min(b) <= 1.0 {
                let s = (d / 0.5).clamp(-1.0, 1.0);
                let fade = (255.0 * (1.0 - s.abs())) as u8;
                let rgb = if s > 0.0 {
                    [255, fade, fade]
                } else {
                    [fade, fade, 255]
                };
                set_pixel(&mut image, er, i, rgb);
            }
        }
        let n = n.max(1) as f64;
        println!(
            "estimate − unloaded clearance where both touch: mean {:+.3} mm, RMS {:.3} mm",
            sum / n,
            (sum_sq / n).sqrt()
        );
        let shares: Vec<String> = extra_diff
            .iter()
            .map(|&c| format!("{:.0}", 100.0 * c as f64 / extra.max(1) as f64))
            .collect();
        println!(
            "   extra cells: {:.0} % in the unloaded surface's contact; % by estimate − unloaded per 0.25 mm from −1 mm: {}",
            100.0 * extra_in_unloaded as f64 / extra.max(1) as f64,
            shares.join(" ")
        );
        write_png(Path::new(&format!("{prefix}_diff.png")), &image)?;
        Ok(())
    }

    /// Across the truth contact's outline, away from the contact's ends (where the face itself
    /// lifts off): per 0.25 mm of distance from the outline (negative inside), the estimate's
    /// and the unloaded surface's height above their faces (pressed clearance) and share in
    /// contact, and the estimate less the unloaded clearance.
    fn edge_profile(&self) {
        const BIN_MM: f64 = 0.25;
        const BINS: usize = 24;
        let er = self.raster();
        let ur = &self.unloaded.raster;
        let t = &self.truth_mask;
        let extent = Extent::of(er, t);
        let (ep, up) = (
            self.est.pressed_clearance.as_ref(),
            self.unloaded.pressed_clearance.as_ref(),
        );
        let (Some(ep), Some(up)) = (ep, up) else {
            return;
        };
        // n, est contact, unloaded contact, est height, unloaded height, est − unloaded.
        let mut bins = [[0.0f64; 6]; BINS];
        for i in 0..t.len() {
            if extent.region(er, i) == "ends" {
                continue;
            }
            let Some(j) = lookup(er, ur, i) else { continue };
            let (a, b) = (er.clearance[i], ur.clearance[j]);
            if a.is_nan() || b.is_nan() || ep[i].is_nan() || up[j].is_nan() {
                continue;
            }
            let d = self.outline_distance[i] as f64 * er.resolution_mm;
            let signed = if t[i] {
                -d - 0.5 * er.resolution_mm
            } else {
                d + 0.5 * er.resolution_mm
            };
            let k = ((signed + 0.5 * BINS as f64 * BIN_MM) / BIN_MM).floor();
            if k < 0.0 || k >= BINS as f64 {
                continue;
            }
            let bin = &mut bins[k as usize];
            bin[0] += 1.0;
            bin[1] += f64::from(u8::from(self.est.real_contact_mask[i]));
            bin[2] += f64::from(u8::from(self.unloaded.real_contact_mask[j]));
            bin[3] += f64::from(ep[i]);
            bin[4] += f64::from(up[j]);
            bin[5] += f64::from(a - b);
        }
        println!("edge profile (sides and middle; d from the truth outline, − inside):");
        println!("   d mm    cells  est-in  unl-in  est-h   unl-h   est-unl");
        for (k, b) in bins.iter().enumerate() {
            if b[0] == 0.0 {
                continue;
            }
            let d = (k as f64 + 0.5) * BIN_MM - 0.5 * BINS as f64 * BIN_MM;
            println!(
                "   {:+5.2} {:8} {:6.2} {:7.2} {:7.3} {:7.3} {:+8.3}",
                d,
                b[0],
                b[1] / b[0],
                b[2] / b[0],
                b[3] / b[0],
                b[4] / b[0],
                b[5] / b[0]
            );
        }
    }

    fn overlay(&self, prefix: &str) -> Result<()> {
        let er = self.raster();
        let (e, t) = (&self.est.real_contact_mask, &self.truth_mask);
        let mut image = RgbImage::new(er.cols as u32, er.rows as u32, [255; 3]);
        let pressed = self.est.pressed_clearance.as_ref();
        for i in 0..t.len() {
            let rgb = match (t[i], e[i]) {
                (true, true) => [0, 0, 0],
                (true, false) => [230, 30, 30],
                (false, true) => [30, 60, 230],
                _ if er.clearance[i].is_nan() => [255, 230, 150],
                _ => {
                    let h = pressed.map_or(er.clearance[i], |p| p[i]);
                    [(200.0 + 55.0 * (h / 5.0).clamp(0.0, 1.0)) as u8; 3]
                }
            };
            set_pixel(&mut image, er, i, rgb);
        }
        write_png(Path::new(&format!("{prefix}_overlay.png")), &image)?;
        Ok(())
    }

    /// Each truth block (4-connected piece of the truth contact, over [`MIN_BLOCK_MM2`])
    /// against the estimate's contact cells nearest to it (within [`BLOCK_REACH_CELLS`]): the
    /// shift of its centroid, and a line through the shifts along each axis (a slope is a
    /// stretch of the estimate).
    fn blocks(&self) {
        let er = self.raster();
        let (cols, rows) = (er.cols, er.rows);
        let cell = er.cell_area();
        let truth_pieces = pieces(&self.truth_mask, cols, rows);
        let nearest = nearest_piece(&truth_pieces, cols, rows, BLOCK_REACH_CELLS);
        let count = truth_pieces
            .iter()
            .filter(|p| p.1)
            .map(|p| p.0 + 1)
            .max()
            .unwrap_or(0);
        let mut tallies = vec![BlockTally::default(); count];
        let mut estimate_cells: Vec<Vec<usize>> = vec![Vec::new(); count];
        for (i, nearest) in nearest.iter().enumerate() {
            let Some(label) = *nearest else { continue };
            let c = centre_of(er, i);
            let (t, e) = (self.truth_mask[i], self.est.real_contact_mask[i]);
            let tally = &mut tallies[label];
            if t {
                tally.truth.add(c);
            }
            if e {
                tally.estimate.add(c);
                estimate_cells[label].push(i);
            }
            if t != e {
                tally.mismatched += 1;
            }
        }
        let mut shifts: Vec<([f64; 2], [f64; 2], f64)> = Vec::new();
        let (mut mismatched, mut mismatched_off, mut truth_cells) = (0usize, 0usize, 0usize);
        let mut best_shifts: Vec<(BestShift, usize)> = Vec::new();
        for (label, tally) in tallies.iter().enumerate() {
            let (t, e) = (&tally.truth, &tally.estimate);
            truth_cells += t.n;
            mismatched += tally.mismatched;
            if (t.n as f64) * cell < MIN_BLOCK_MM2 || e.n == 0 {
                mismatched_off += tally.mismatched;
                continue;
            }
            let ratio = e.n as f64 / t.n as f64;
            if (ratio - 1.0).abs() > WHOLE_BLOCK_RATIO {
                mismatched_off += tally.mismatched;
            }
            let (tc, ec) = (t.centroid(), e.centroid());
            let best = self.best_shift(&estimate_cells[label], &truth_pieces, label, t.n);
            best_shifts.push((best, tally.mismatched));
            shifts.push((tc, [ec[0] - tc[0], ec[1] - tc[1]], ratio));
        }
        println!(
            "blocks: cells in only one of truth and estimate {:.1} % of the truth's, {:.1} % of it at blocks whose area is off by more than {:.0} % (or too small to match)",
            100.0 * mismatched as f64 / truth_cells as f64,
            100.0 * mismatched_off as f64 / truth_cells as f64,
            100.0 * WHOLE_BLOCK_RATIO
        );
        let (before, after): (usize, usize) = best_shifts
            .iter()
            .fold((0, 0), |(b, a), (s, m)| (b + m, a + s.mismatched));
        let mut moves: Vec<f64> = best_shifts
            .iter()
            .map(|(s, _)| s.mm.0.hypot(s.mm.1))
            .collect();
        moves.sort_by(f64::total_cmp);
        if !moves.is_empty() {
            println!(
                "   each matched block moved alone to fit its truth best (up to {BEST_SHIFT_CELLS} cells): mismatch {:.1} → {:.1} % of the truth's; moves median {:.2} mm, upper quartile {:.2} mm",
                100.0 * before as f64 / truth_cells as f64,
                100.0 * after as f64 / truth_cells as f64,
                moves[moves.len() / 2],
                moves[3 * moves.len() / 4]
            );
        }
        let fit = |axis: usize| {
            let n = shifts.len() as f64;
            let (mx, my) = (
                shifts.iter().map(|s| s.0[axis]).sum::<f64>() / n,
                shifts.iter().map(|s| s.1[axis]).sum::<f64>() / n,
            );
            let sxy: f64 = shifts
                .iter()
                .map(|s| (s.0[axis] - mx) * (s.1[axis] - my))
                .sum();
            let sxx: f64 = shifts.iter().map(|s| (s.0[axis] - mx).powi(2)).sum();
            let slope = sxy / sxx;
            let resid = (shifts
                .iter()
                .map(|s| (s.1[axis] - my - slope * (s.0[axis] - mx)).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            (my, slope, resid)
        };
        let (mx, sx, rx) = fit(0);
        let (my, sy, ry) = fit(1);
        println!(
            "   {} matched; shift along x (rolling) mean {mx:+.3} mm, stretch {:+.3} %, scatter {rx:.3} mm; along y mean {my:+.3} mm, stretch {:+.3} %, scatter {ry:.3} mm",
            shifts.len(),
            100.0 * sx,
            100.0 * sy
        );
        let mut ratios: Vec<f64> = shifts.iter().map(|s| s.2).collect();
        ratios.sort_by(f64::total_cmp);
        if !ratios.is_empty() {
            println!(
                "   block area estimate/truth: median {:.3}, quartiles {:.3} {:.3}",
                ratios[ratios.len() / 2],
                ratios[ratios.len() / 4],
                ratios[3 * ratios.len() / 4]
            );
        }
        if std::env::var("BLOCKS").is_ok() {
            for ((t, d, r), (best, m)) in shifts.iter().zip(&best_shifts) {
                println!(
                    "   block {:8.2} {:8.2}  shift {:+.3} {:+.3}  area {:.3}  best move {:+.2} {:+.2} mm: mismatch {m} → {}",
                    t[0], t[1], d[0], d[1], r, best.mm.0, best.mm.1, best.mismatched
                );
            }
        }
    }

    /// The translation of a block's estimate cells (whole cells, up to [`BEST_SHIFT_CELLS`])
    /// that leaves the fewest cells in only one of it and the truth block `label` (`truth_n`
    /// cells).
    fn best_shift(
        &self,
        estimate: &[usize],
        truth: &[(usize, bool)],
        label: usize,
        truth_n: usize,
    ) -> BestShift {
        let er = self.raster();
        let (cols, rows) = (er.cols as i64, er.rows as i64);
        let reach = BEST_SHIFT_CELLS as i64;
        let mut best = BestShift {
            mm: (0.0, 0.0),
            mismatched: usize::MAX,
        };
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let overlap = estimate
                    .iter()
                    .filter(|&&i| {
                        let (c, r) = ((i as i64 % cols) + dc, (i as i64 / cols) + dr);
                        c >= 0
                            && r >= 0
                            && c < cols
                            && r < rows
                            && truth[(r * cols + c) as usize] == (label, true)
                    })
                    .count();
                let mismatched = truth_n + estimate.len() - 2 * overlap;
                if mismatched < best.mismatched {
                    best = BestShift {
                        mm: (dc as f64 * er.resolution_mm, dr as f64 * er.resolution_mm),
                        mismatched,
                    };
                }
            }
        }
        best
    }

    /// The plane through the estimate's surface over the true contact: how well the estimate
    /// fixes the plate when the region is known.
    fn oracle(&self, true_plane: &Plane, centre: &Point) {
        let er = self.raster();
        let cells = (0..self.truth_mask.len())
            .filter(|&i| self.truth_mask[i] && er.clearance[i].is_finite())
            .map(|i| sample(er, i));
        if let Some(fit) = least_squares(cells) {
            self.print_fit(
                "plane through the estimate over the true contact",
                fit,
                true_plane,
                centre,
            );
        }
    }

    fn print_fit(&self, what: &str, fit: LocalFit, true_plane: &Plane, centre: &Point) {
        let plane = fit.plane(&self.raster().frame);
        println!(
            "   {what}: {:.3}° off, the true contact's centre {:+.3} mm from it",
            angle_deg(&plane, true_plane),
            plane.signed_distance(centre)
        );
    }

    /// Other ways of orienting the plane, from the found plane's raster.
    fn variants(&self, true_plane: &Plane, centre: &Point) {
        let er = self.raster();
        println!("plane variants (fitted on the raster of the plane above):");
        for (window, one_sided) in [
            (2.0, false),
            (1.5, false),
            (1.0, false),
            (1.0, true),
            (2.0, true),
        ] {
            let fit = window_plane(er, &[window], one_sided);
            let what = format!(
                "area-weighted least squares, {} window {window} mm, iterated",
                if one_sided { "one-sided" } else { "±" }
            );
            self.print_fit(&what, fit, true_plane, centre);
        }
        let fit = window_plane(er, &[1.0, 0.5, 0.25, 0.12], false);
        self.print_fit(
            "densest level (window 1 → 0.12 mm)",
            fit,
            true_plane,
            centre,
        );
        for max_curvature in [2e-3, 4e-3] {
            if let Some(fit) = flat_region_plane(er, max_curvature) {
                self.print_fit(
                    &format!("through the flat cells (curvature < {max_curvature:.0e}/mm)"),
                    fit,
                    true_plane,
                    centre,
                );
            }
        }
        let fit = symmetric_plane(er, 2.0, 2.0);
        self.print_fit(
            "point-symmetric sampling about the band's centre",
            fit,
            true_plane,
            centre,
        );
    }
}

/// The truth contact's box in the estimate's plane coordinates, for ends and shoulders.
struct Extent {
    x: (f64, f64),
    y: (f64, f64),
}

impl Extent {
    fn of(er: &ClearanceRaster, mask: &[bool]) -> Extent {
        let (mut x, mut y) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
        for i in (0..mask.len()).filter(|&i| mask[i]) {
            let [px, py] = centre_of(er, i);
            x = (x.0.min(px), x.1.max(px));
            y = (y.0.min(py), y.1.max(py));
        }
        Extent { x, y }
    }

    fn region(&self, er: &ClearanceRaster, i: usize) -> &'static str {
        let [x, y] = centre_of(er, i);
        let inner = END_SHARE..=1.0 - END_SHARE;
        if !inner.contains(&((x - self.x.0) / (self.x.1 - self.x.0))) {
            "ends"
        } else if !inner.contains(&((y - self.y.0) / (self.y.1 - self.y.0))) {
            "shoulders"
        } else {
            "middle"
        }
    }
}

fn gap_class(c: f32, what: &str) -> &'static str {
    match (what, c) {
        (_, c) if c.is_nan() => "no truth surface",
        ("truth gap", c) if c < 0.3 => "truth gap <0.3 mm",
        ("truth gap", c) if c < 1.0 => "truth gap 0.3–1 mm",
        ("truth gap", _) => "truth gap >1 mm",
        (_, c) if c < 0.3 => "not reached, <0.3 mm",
        (_, c) if c < 1.0 => "not reached, 0.3–1 mm",
        _ => "not reached, >1 mm",
    }
}

fn angle_deg(a: &Plane, b: &Plane) -> f64 {
    a.normal.dot(&b.normal).abs().min(1.0).acos().to_degrees()
}

fn centre_of(er: &ClearanceRaster, i: usize) -> [f64; 2] {
    er.cell_centre(i % er.cols, i / er.cols)
}

fn sample(er: &ClearanceRaster, i: usize) -> [f64; 3] {
    let [x, y] = centre_of(er, i);
    [x, y, er.clearance[i] as f64]
}

/// The cell of `other` under cell `i` of `er`.
fn lookup(er: &ClearanceRaster, other: &ClearanceRaster, i: usize) -> Option<usize> {
    let p = er.frame.point_at(centre_of(er, i));
    other
        .cell_at(other.frame.plane_coordinates(&p))
        .map(|(c, r)| r * other.cols + c)
}

fn set_pixel(image: &mut RgbImage, er: &ClearanceRaster, i: usize, rgb: [u8; 3]) {
    // Row 0 of the raster at the bottom of the picture.
    let (col, row) = (i % er.cols, i / er.cols);
    let p = ((er.rows - 1 - row) * er.cols + col) * 3;
    image.pixels[p..p + 3].copy_from_slice(&rgb);
}

/// Smallest truth block [`Diagnosis::blocks`] matches (mm²).
const MIN_BLOCK_MM2: f64 = 20.0;

/// A block whose estimate's area is within this share of the truth's is pressed in whole
/// in both: its mismatch is at its outline, not in how much of it touches.
const WHOLE_BLOCK_RATIO: f64 = 0.15;

/// Farthest a block is moved by [`Diagnosis::best_shift`] (cells).
const BEST_SHIFT_CELLS: usize = 12;

/// A block's best translation (mm along the raster's x and y) and its mismatch after it.
struct BestShift {
    mm: (f64, f64),
    mismatched: usize,
}

/// One truth block's cells and the estimate's nearest to it.
#[derive(Clone, Copy, Default)]
struct BlockTally {
    truth: CentroidSum,
    estimate: CentroidSum,
    /// Cells near the block in only one of the two.
    mismatched: usize,
}

#[derive(Clone, Copy, Default)]
struct CentroidSum {
    sum: [f64; 2],
    n: usize,
}

impl CentroidSum {
    fn add(&mut self, c: [f64; 2]) {
        self.sum[0] += c[0];
        self.sum[1] += c[1];
        self.n += 1;
    }

    fn centroid(&self) -> [f64; 2] {
        [self.sum[0] / self.n as f64, self.sum[1] / self.n as f64]
    }
}

/// How far (cells) an estimate cell may lie from a truth block to count as its.
const BLOCK_REACH_CELLS: usize = 12;

/// Per cell: the piece of [`pieces`] nearest to it (8-connected steps), up to `reach` steps.
fn nearest_piece(
    pieces: &[(usize, bool)],
    cols: usize,
    rows: usize,
    reach: usize,
) -> Vec<Option<usize>> {
    let mut nearest: Vec<Option<usize>> = pieces.iter().map(|p| p.1.then_some(p.0)).collect();
    let mut steps = vec![0usize; pieces.len()];
    let mut queue: VecDeque<usize> = (0..pieces.len()).filter(|&i| pieces[i].1).collect();
    while let Some(i) = queue.pop_front() {
        if steps[i] == reach {
            continue;
        }
        let (col, row) = ((i % cols) as i64, (i / cols) as i64);
        for (dc, dr) in (-1..=1).flat_map(|dr| (-1..=1).map(move |dc| (dc, dr))) {
            let (c, r) = (col + dc, row + dr);
            if c < 0 || r < 0 || c as usize >= cols || r as usize >= rows {
                continue;
            }
            let j = r as usize * cols + c as usize;
            if nearest[j].is_none() {
                nearest[j] = nearest[i];
                steps[j] = steps[i] + 1;
                queue.push_back(j);
            }
        }
    }
    nearest
}

/// Per cell: its 4-connected piece of `mask` and whether it is in the mask.
fn pieces(mask: &[bool], cols: usize, rows: usize) -> Vec<(usize, bool)> {
    let mut label = vec![(usize::MAX, false); mask.len()];
    let mut next = 0;
    for start in 0..mask.len() {
        if !mask[start] || label[start].0 != usize::MAX {
            continue;
        }
        let mut stack = vec![start];
        label[start] = (next, true);
        while let Some(i) = stack.pop() {
            let (c, r) = (i % cols, i / cols);
            let mut visit = |j: usize| {
                if mask[j] && label[j].0 == usize::MAX {
                    label[j] = (next, true);
                    stack.push(j);
                }
            };
            if c > 0 {
                visit(i - 1);
            }
            if c + 1 < cols {
                visit(i + 1);
            }
            if r > 0 {
                visit(i - cols);
            }
            if r + 1 < rows {
                visit(i + cols);
            }
        }
        next += 1;
    }
    label
}

fn distance_to_outline(mask: &[bool], cols: usize, rows: usize) -> Vec<usize> {
    let mut dist = vec![usize::MAX; mask.len()];
    let mut queue = VecDeque::new();
    let neighbours = |i: usize| {
        let (col, row) = ((i % cols) as i64, (i / cols) as i64);
        (-1..=1)
            .flat_map(move |dr| (-1..=1).map(move |dc| (col + dc, row + dr)))
            .filter_map(move |(c, r)| {
                (c >= 0 && r >= 0 && (c as usize) < cols && (r as usize) < rows)
                    .then_some(r as usize * cols + c as usize)
            })
    };
    for i in 0..mask.len() {
        if neighbours(i).any(|j| mask[j] != mask[i]) {
            dist[i] = 0;
            queue.push_back(i);
        }
    }
    while let Some(i) = queue.pop_front() {
        for j in neighbours(i) {
            if dist[j] == usize::MAX {
                dist[j] = dist[i] + 1;
                queue.push_back(j);
            }
        }
    }
    dist
}

/// A plane `clearance = level + a·x + b·y` in a raster's plane coordinates.
#[derive(Clone, Copy, Default)]
struct LocalFit {
    level: f64,
    a: f64,
    b: f64,
}

impl LocalFit {
    fn at(&self, x: f64, y: f64) -> f64 {
        self.level + self.a * x + self.b * y
    }

    /// The plane in the estimate's frame.
    fn plane(&self, frame: &treadmap::contact::PlaneFrame) -> Plane {
        let normal = (frame.normal - frame.x_axis * self.a - frame.y_axis * self.b).normalize();
        let on = frame.point_at([0.0, 0.0]) + frame.normal * self.level;
        Plane {
            normal,
            offset: -normal.dot(&on.coords),
        }
    }
}

fn least_squares(samples: impl Iterator<Item = [f64; 3]>) -> Option<LocalFit> {
    let (mut m, mut v) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
    for [x, y, z] in samples {
        let f = Vector3::new(1.0, x, y);
        m += f * f.transpose();
        v += f * z;
    }
    let s = m.lu().solve(&v)?;
    Some(LocalFit {
        level: s[0],
        a: s[1],
        b: s[2],
    })
}

/// Area-weighted least squares on the cells within a window of the plane, iterated per
/// window of the schedule (±window, or everything beyond plus up to the window above).
fn window_plane(er: &ClearanceRaster, schedule: &[f64], one_sided: bool) -> LocalFit {
    let cells: Vec<[f64; 3]> = (0..er.clearance.len())
        .filter(|&i| er.clearance[i] <= 4.0)
        .map(|i| sample(er, i))
        .collect();
    let mut fit = LocalFit::default();
    for &window in schedule {
        for _ in 0..30 {
            let kept = cells.iter().copied().filter(|s| {
                let r = s[2] - fit.at(s[0], s[1]);
                r <= window && (one_sided || r >= -window)
            });
            let Some(next) = least_squares(kept) else {
                break;
            };
            let moved = (next.level - fit.level).abs()
                + 100.0 * ((next.a - fit.a).abs() + (next.b - fit.b).abs());
            fit = next;
            if moved < 1e-5 {
                break;
            }
        }
    }
    fit
}

/// The plane through the cells whose lowest sheet is flat (trimmed local quadratics over
/// 8 mm): the flattened region found by its curvature, which does not depend on the plane.
fn flat_region_plane(er: &ClearanceRaster, max_curvature: f64) -> Option<LocalFit> {
    const RADIUS_MM: f64 = 8.0;
    let step = ((2.0 / er.resolution_mm).round() as usize).max(1);
    let sub = ((0.5 / er.resolution_mm).round() as usize).max(1);
    let reach = (RADIUS_MM / er.resolution_mm) as i64;
    let mut flat = Vec::new();
    for row in (0..er.rows).step_by(step) {
        for col in (0..er.cols).step_by(step) {
            let c = er.clearance[row * er.cols + col];
            if c.is_nan() || c > 3.0 {
                continue;
            }
            let [cx, cy] = er.cell_centre(col, row);
            let mut near = Vec::new();
            for r in (row as i64 - reach).max(0)..(row as i64 + reach).min(er.rows as i64) {
                for q in (col as i64 - reach).max(0)..(col as i64 + reach).min(er.cols as i64) {
                    let (r, q) = (r as usize, q as usize);
                    let c = er.clearance[r * er.cols + q];
                    let [x, y] = er.cell_centre(q, r);
                    if r % sub == 0
                        && q % sub == 0
                        && c <= 4.0
                        && (x - cx).hypot(y - cy) <= RADIUS_MM
                    {
                        near.push([x - cx, y - cy, c as f64]);
                    }
                }
            }
            if let Some(q) = trimmed_quadratic(&near) {
                if q[3] + q[5] < max_curvature {
                    flat.push([cx, cy, q[0]]);
                }
            }
        }
    }
    least_squares(flat.into_iter())
}

/// z = c0 + c1 x + c2 y + c3 x² + c4 xy + c5 y², refitted without what lies 0.3 mm above.
fn trimmed_quadratic(samples: &[[f64; 3]]) -> Option<[f64; 6]> {
    let terms = |s: &[f64; 3]| [1.0, s[0], s[1], s[0] * s[0], s[0] * s[1], s[1] * s[1]];
    let mut keep = vec![true; samples.len()];
    let mut solution = None;
    for _ in 0..8 {
        let (mut m, mut v) = (DMatrix::<f64>::zeros(6, 6), DVector::<f64>::zeros(6));
        let mut n = 0;
        for (s, _) in samples.iter().zip(&keep).filter(|(_, k)| **k) {
            let f = terms(s);
            for a in 0..6 {
                v[a] += f[a] * s[2];
                for b in 0..6 {
                    m[(a, b)] += f[a] * f[b];
                }
            }
            n += 1;
        }
        if n < 30 {
            return None;
        }
        let x = m.lu().solve(&v)?;
        for (s, k) in samples.iter().zip(keep.iter_mut()) {
            let z: f64 = terms(s).iter().zip(x.iter()).map(|(f, c)| f * c).sum();
            *k = s[2] - z <= 0.3;
        }
        // Second derivatives, not half of them.
        solution = Some([x[0], x[1], x[2], 2.0 * x[3], x[4], 2.0 * x[5]]);
    }
    solution
}

/// Least squares over the box round the tolerance band, each cell kept only with its mirror
/// image about the band's centre (a static footprint's symmetry, holes made symmetric too).
fn symmetric_plane(er: &ClearanceRaster, band: f64, top: f64) -> LocalFit {
    let mut fit = LocalFit::default();
    for _ in 0..30 {
        let rel = |i: usize| {
            let [x, y] = centre_of(er, i);
            er.clearance[i] as f64 - fit.at(x, y)
        };
        let in_band: Vec<usize> = (0..er.clearance.len())
            .filter(|&i| rel(i) <= band)
            .collect();
        let (mut x, mut y) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
        for &i in &in_band {
            let [px, py] = centre_of(er, i);
            x = (x.0.min(px), x.1.max(px));
            y = (y.0.min(py), y.1.max(py));
        }
        let (x0, y0) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
        let kept = (0..er.clearance.len()).filter_map(|i| {
            let [px, py] = centre_of(er, i);
            let inside = (x.0..=x.1).contains(&px) && (y.0..=y.1).contains(&py) && rel(i) <= top;
            let (c, r) = er.cell_at([2.0 * x0 - px, 2.0 * y0 - py])?;
            (inside && rel(r * er.cols + c) <= top).then(|| sample(er, i))
        });
        let Some(next) = least_squares(kept) else {
            break;
        };
        let moved = (next.a - fit.a).abs() + (next.b - fit.b).abs();
        fit = next;
        if moved < 1e-7 {
            break;
        }
    }
    fit
}
