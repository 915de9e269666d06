//! `treadmap demo --quick --quiet`: one run shared by every test here (the quick settings
//! take seconds, the full demo a minute in release), checked for real content: the table's
//! numbers, the files it names, a self-contained page, and a real browser's rendering of it.

mod common;

use common::{assert_clean_failure, treadmap};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use tempfile::TempDir;

/// The paper's nine load cases (the demo's default).
const SCENARIOS: [&str; 9] = [
    "none",
    "point:20",
    "long-cleat:30",
    "long-cleat:30:60",
    "lat-cleat:30",
    "plate:10",
    "plate:20",
    "plate:30",
    "plate:40",
];
const METHODS: [&str; 3] = ["map", "shell", "constant"];

struct Run {
    _dir: TempDir,
    out: PathBuf,
    stdout: String,
    stderr: String,
    code: i32,
}

/// The one demo run (made by whichever test gets here first).
fn run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temp dir");
        let out = dir.path().join("demo");
        let o = treadmap(&["demo", "--quick", "--quiet", "--out", "demo"], dir.path());
        Run {
            _dir: dir,
            out,
            stdout: o.stdout,
            stderr: o.stderr,
            code: o.code,
        }
    })
}

fn results(run: &Run) -> Value {
    let text = std::fs::read_to_string(run.out.join("results.json")).expect("results.json");
    serde_json::from_str(&text).expect("results.json is JSON")
}

fn number(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number: {x}"))
}

#[test]
fn quiet_run_names_the_report_and_nothing_else() {
    let run = run();
    assert_eq!(run.code, 0, "stderr: {}", run.stderr);
    assert!(!run.stderr.contains("panicked"), "{}", run.stderr);
    let lines: Vec<&str> = run.stdout.lines().collect();
    assert_eq!(lines.len(), 1, "quiet prints one line: {:?}", run.stdout);
    assert!(
        lines[0].starts_with("wrote ") && lines[0].ends_with("report.html"),
        "{}",
        lines[0]
    );
    // Staging folders are gone once the run is in place.
    let hidden: Vec<_> = std::fs::read_dir(&run.out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "left behind: {hidden:?}");
}

#[test]
fn results_hold_every_case_and_method_with_real_numbers() {
    let run = run();
    let r = results(run);
    let scenarios = r["scenarios"].as_array().expect("scenarios");
    let names: Vec<&str> = scenarios
        .iter()
        .map(|s| s["scenario"].as_str().unwrap())
        .collect();
    assert_eq!(names, SCENARIOS);
    for s in scenarios {
        let name = s["scenario"].as_str().unwrap();
        let folder = run.out.join(s["folder"].as_str().unwrap());
        let done: Vec<&str> = s["methods"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["method"].as_str().unwrap())
            .collect();
        let failed: Vec<&str> = s["failures"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                let reason = f[1].as_str().expect("a failure says why");
                assert!(!reason.is_empty(), "{name}: empty failure reason");
                f[0].as_str().unwrap()
            })
            .collect();
        let mut all: Vec<&str> = done.iter().chain(&failed).copied().collect();
        all.sort_unstable();
        let mut expected = METHODS.to_vec();
        expected.sort_unstable();
        assert_eq!(
            all, expected,
            "{name}: every method is a result or a failure"
        );
        for m in s["methods"].as_array().unwrap() {
            let method = m["method"].as_str().unwrap();
            let label = format!("{name} {method}");
            let within = number(m, &["truth", "fraction_within"]);
            let rms = number(m, &["truth", "rms_mm"]);
            let max = number(m, &["truth", "max_abs_mm"]);
            assert!((0.0..=1.0).contains(&within), "{label}: {within}");
            assert!(rms > 0.0 && rms <= max, "{label}: RMS {rms}, max {max}");
            assert!(number(m, &["estimate", "vertices"]) > 1000.0, "{label}");
            for f in m["files"].as_array().unwrap() {
                let path = run.out.join(f.as_str().unwrap());
                let size = std::fs::metadata(&path)
                    .unwrap_or_else(|_| panic!("{label}: {} is missing", path.display()))
                    .len();
                assert!(size > 100, "{}: {size} bytes", path.display());
            }
            assert!(folder.join(format!("estimate_{method}.ply")).is_file());
        }
    }
    // The unloaded tyre is the easy case: the map method must be close to the truth there,
    // and the constant baseline (one thickness for lugs and grooves) far worse.
    let none = &scenarios[0]["methods"];
    let of = |method: &str| {
        none.as_array()
            .unwrap()
            .iter()
            .find(|m| m["method"] == method)
            .unwrap_or_else(|| panic!("unloaded {method} estimate failed"))
    };
    let map_rms = number(of("map"), &["truth", "rms_mm"]);
    let constant_rms = number(of("constant"), &["truth", "rms_mm"]);
    assert!(map_rms < 1.5, "unloaded map RMS {map_rms} mm");
    assert!(
        constant_rms > 3.0 * map_rms,
        "constant {constant_rms} mm vs map {map_rms} mm"
    );
    assert!(number(of("map"), &["truth", "fraction_within"]) > 0.9);
    // Measured-outside figures come after ICP on a measurement of the same surface.
    assert!(number(of("map"), &["measured", "rms_mm"]) < 1.5);
    // The 2D section case meets its own target with the neutral-line variant.
    let variants = r["section"]["variants"]
        .as_array()
        .expect("section variants");
    assert!(!variants.is_empty());
    for v in variants {
        assert!(number(v, &["mean_abs_mm"]).is_finite(), "{v}");
    }
    for f in ["map.tif", "map.png", "section/figure.svg", "table.txt"] {
        assert!(run.out.join(f).is_file(), "{f} missing");
    }
}

/// Numbers in a table cell: "97.86 % ✗" → 97.86, "—" → None.
fn cell_number(cell: &str) -> Option<f64> {
    let first = cell.split_whitespace().next()?;
    let first = first.split('/').next()?;
    first.trim_start_matches('+').parse().ok()
}

#[test]
fn the_section_turn_is_fitted_once_on_plate_20_and_named_everywhere() {
    let run = run();
    let r = results(run);
    let turn = &r["section_turn"];
    assert_eq!(turn["scenario"], "plate:20", "{turn}");
    let trials = turn["trials"].as_array().expect("trials");
    // The five coarse turns and at least one parabola step (or the half-way turn at an end).
    assert!(trials.len() >= 6, "{turn}");
    let value = number(turn, &["section_turn"]);
    let best = number(turn, &["best", "rms_mm"]);
    let meridian = number(turn, &["meridian", "rms_mm"]);
    assert!(best <= meridian, "{turn}");
    if turn["decisive"] == true {
        assert_eq!(value, number(turn, &["best", "section_turn"]));
    } else {
        assert_eq!(value, 0.0);
    }
    let fact = r["settings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f[0] == "section turn")
        .expect("a settings fact");
    assert!(fact[1].as_str().unwrap().contains("plate:20"), "{fact}");
    let table = std::fs::read_to_string(run.out.join("table.txt")).expect("table.txt");
    assert!(table.contains("\nsection turn "), "{table}");
    let page = std::fs::read_to_string(run.out.join("report.html")).expect("report.html");
    assert!(page.contains("apply --fit-section-turn"));
}

#[test]
fn table_text_has_a_row_per_case_and_method_whose_numbers_parse() {
    let run = run();
    let text = std::fs::read_to_string(run.out.join("table.txt")).expect("table.txt");
    let r = results(run);
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert!(header.contains("RMS (truth)"), "{header}");
    let rows: Vec<&str> = lines.take_while(|l| !l.trim().is_empty()).collect();
    assert_eq!(rows.len(), SCENARIOS.len() * METHODS.len(), "{text}");
    let mut scenario = "";
    for (i, row) in rows.iter().enumerate() {
        if i % METHODS.len() == 0 {
            scenario = row.split_whitespace().next().unwrap();
            assert_eq!(scenario, SCENARIOS[i / METHODS.len()], "{row}");
        }
        let method = row
            .split_whitespace()
            .find(|w| METHODS.contains(w))
            .unwrap_or_else(|| panic!("no method in `{row}`"));
        let s = r["scenarios"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["scenario"] == scenario)
            .unwrap();
        let rest = &row[row.find(method).unwrap() + method.len()..];
        let cells: Vec<&str> = rest
            .split("  ")
            .map(str::trim)
            .filter(|c| !c.is_empty())
            .collect();
        // A failed estimate fails from its first figure on (a failed contact only there).
        if cells[0].starts_with("failed") {
            assert!(
                s["failures"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|f| f[0] == method),
                "{row}"
            );
            continue;
        }
        let within = cell_number(cells[0]).unwrap_or_else(|| panic!("`{}`", cells[0]));
        let rms = cell_number(cells[1]).unwrap_or_else(|| panic!("`{}`", cells[1]));
        let m = s["methods"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["method"] == method)
            .unwrap();
        assert!(
            (rms - number(m, &["truth", "rms_mm"])).abs() < 0.001,
            "{row}"
        );
        assert!(
            (within - 100.0 * number(m, &["truth", "fraction_within"])).abs() < 0.01,
            "{row}"
        );
        // On a plate the contact column is the area error, or says the contact failed.
        let contact = cells[cells.len() - 2];
        if scenario.starts_with("plate") {
            match cell_number(contact) {
                Some(percent) => {
                    assert!(
                        (percent - 100.0 * number(m, &["contact", "area_error"])).abs() < 0.1,
                        "{row}"
                    );
                    // The figure is the real contact (holes inside its outline filled from
                    // their rims) against truth.json's net area; the measured contact alone
                    // and the 2 mm band against the true surface's are beside it in the JSON.
                    let c = |key: &str| number(m, &["contact", key]);
                    let real = (c("real_area_with_holes_mm2") - c("truth_patch_area_mm2"))
                        / c("truth_patch_area_mm2");
                    let measured = (c("real_area_mm2") - c("truth_patch_area_mm2"))
                        / c("truth_patch_area_mm2");
                    assert!((c("measured_area_error") - measured).abs() < 1e-9, "{row}");
                    assert!(
                        c("real_area_with_holes_mm2") >= c("real_area_mm2")
                            && c("unmeasured_area_mm2") >= 0.0,
                        "{row}"
                    );
                    let band =
                        (c("band_area_mm2") - c("truth_band_area_mm2")) / c("truth_band_area_mm2");
                    assert!((c("area_error") - real).abs() < 1e-9, "{row}");
                    assert!((c("band_area_error") - band).abs() < 1e-9, "{row}");
                }
                None => assert!(
                    contact.starts_with("failed") && m["contact_error"].is_string(),
                    "{row}"
                ),
            }
        } else {
            assert_eq!(contact, "—", "{row}");
        }
    }
    let verdicts: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("met ") || l.starts_with("missed "))
        .collect();
    assert!(verdicts.len() >= 4, "{text}");
}

/// The `data:` URIs of the page, decoded.
fn embedded_pngs(html: &str) -> Vec<Vec<u8>> {
    use base64::Engine;
    let prefix = "data:image/png;base64,";
    html.match_indices(prefix)
        .map(|(i, _)| {
            let start = i + prefix.len();
            let end = start
                + html[start..]
                    .find(|c: char| {
                        !(c.is_ascii_alphanumeric() || c == '+' || c == '/' || c == '=')
                    })
                    .unwrap();
            base64::engine::general_purpose::STANDARD
                .decode(&html[start..end])
                .expect("valid base64")
        })
        .collect()
}

#[test]
fn report_is_one_self_contained_page_with_real_pictures() {
    let run = run();
    let html = std::fs::read_to_string(run.out.join("report.html")).expect("report.html");
    assert!(html.starts_with("<!DOCTYPE html>"), "{}", &html[..60]);
    assert!(html.trim_end().ends_with("</html>"));
    // Nothing is fetched: no remote address in any src, href or url().
    for needle in [
        "src=\"http",
        "href=\"http",
        "url(http",
        "<script src",
        "@import",
    ] {
        assert!(!html.contains(needle), "the page loads `{needle}`");
    }
    for s in SCENARIOS {
        assert!(html.contains(s), "{s} missing from the page");
    }
    assert!(html.contains("<table"), "no table");
    assert!(html.contains("<svg"), "no inline SVG (the 2D section)");
    let pngs = embedded_pngs(&html);
    // Map preview, heat maps of every estimate, footprints: dozens of pictures.
    assert!(pngs.len() >= 20, "{} pictures", pngs.len());
    let dir = tempfile::tempdir().unwrap();
    for (i, png) in pngs.iter().enumerate().step_by(7) {
        let path = dir.path().join(format!("{i}.png"));
        std::fs::write(&path, png).unwrap();
        let image = treadmap_io::scan_image::read_scan_image(&path)
            .unwrap_or_else(|e| panic!("picture {i}: {e}"))
            .image;
        assert!(image.width >= 100 && image.height >= 100, "picture {i}");
        let (lo, hi) = image
            .pixels
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        assert!(hi - lo > 0.3, "picture {i} is blank ({lo}..{hi})");
    }
    // Links to files beside the page point at files that exist.
    for (i, _) in html.match_indices("href=\"") {
        let start = i + "href=\"".len();
        let target = &html[start..start + html[start..].find('"').unwrap()];
        if target.starts_with('#') || target.starts_with("data:") {
            continue;
        }
        assert!(run.out.join(target).exists(), "link to missing {target}");
    }
}

fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .find_map(|name| {
            let ok = Command::new(name)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success());
            ok.then(|| PathBuf::from(name))
        })
}

/// Renders the page in headless chromium and checks the screenshot shows something: a
/// page that failed to render is one flat colour. Skipped (and says so) without chromium.
#[test]
fn report_renders_in_a_headless_browser() {
    let Some(browser) = chromium() else {
        eprintln!("skipped: no chromium on this machine (apt install chromium)");
        return;
    };
    let run = run();
    let shot = screenshot(&browser, &run.out.join("report.html"), &run.out);
    let image = treadmap_io::scan_image::read_scan_image(&shot)
        .expect("the screenshot is a PNG")
        .image;
    assert!(image.width >= 1000 && image.height >= 1000);
    // Dark text and pictures on a light page: many distinct grey levels, not a blank.
    let mut levels = [0usize; 64];
    for &p in &image.pixels {
        levels[((p * 63.0).round() as usize).min(63)] += 1;
    }
    let used = levels
        .iter()
        .filter(|&&n| n > image.pixels.len() / 10_000)
        .count();
    assert!(used >= 16, "screenshot has {used} grey levels: blank page?");
    let dark = image.pixels.iter().filter(|&&p| p < 0.3).count();
    assert!(dark > image.pixels.len() / 200, "no text or pictures");
}

/// `DIR/screenshot.png` of the page at a laptop's width (kept for looking at).
fn screenshot(browser: &Path, page: &Path, dir: &Path) -> PathBuf {
    let shot = dir.join("screenshot.png");
    let profile = tempfile::tempdir().unwrap();
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1400,4000",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", page.canonicalize().unwrap().display()))
        .output()
        .expect("chromium runs");
    assert!(
        shot.is_file(),
        "no screenshot; chromium said: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    shot
}

#[test]
fn out_that_is_a_file_or_under_a_missing_folder_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("taken"), "keep").unwrap();
    let o = treadmap(&["demo", "--quick", "--out", "taken"], dir.path());
    assert_clean_failure(&o, "taken", "is a file");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("taken")).unwrap(),
        "keep"
    );
    let o = treadmap(&["demo", "--quick", "--out", "missing/demo"], dir.path());
    assert_clean_failure(&o, "missing/demo", "does not exist");
    assert!(!dir.path().join("missing").exists());
    let o = treadmap(&["demo", "--scenarios", "plate:-5"], dir.path());
    assert_eq!(o.code, 2, "usage error: {}", o.stderr);
}

/// The pressed nodes of `folder`'s `method` estimate (`compression` > 0) and how far the
/// farthest lies from their own least-squares plane (mm); `None` without a `compression`
/// field.
fn pressed_nodes(out: &Path, folder: &str, method: &str) -> Option<(usize, f64)> {
    let mesh = treadmap_io::read_scan(&out.join(folder).join(format!("estimate_{method}.ply")))
        .expect("estimate PLY")
        .mesh;
    let compression = mesh.vertices.field("compression")?;
    let pressed: Vec<nalgebra::Vector3<f64>> = mesh
        .positions()
        .iter()
        .zip(&compression.values)
        .filter(|(_, c)| **c > 0.0)
        .map(|(p, _)| p.coords)
        .collect();
    if pressed.len() < 3 {
        return Some((pressed.len(), 0.0));
    }
    let centroid = pressed.iter().sum::<nalgebra::Vector3<f64>>() / pressed.len() as f64;
    let scatter = pressed
        .iter()
        .map(|p| (p - centroid) * (p - centroid).transpose())
        .sum::<nalgebra::Matrix3<f64>>();
    let eigen = scatter.symmetric_eigen();
    let normal = eigen
        .eigenvectors
        .column(eigen.eigenvalues.imin())
        .into_owned();
    let farthest = pressed
        .iter()
        .map(|p| (p - centroid).dot(&normal).abs())
        .fold(0.0, f64::max);
    Some((pressed.len(), farthest))
}

#[test]
fn loaded_cases_stand_on_their_obstacle_unless_told_not_to() {
    let run = run();
    assert_eq!(results(run)["obstacle_given"], true);
    // The tread stops at the plate: every pressed node of both methods lies in one plane
    // (the file's single precision aside).
    for method in ["map", "shell"] {
        let (pressed, farthest) =
            pressed_nodes(&run.out, "plate_40", method).expect("a compression field");
        assert!(pressed > 100, "plate:40 {method}: {pressed} nodes pressed");
        assert!(
            farthest < 1e-3,
            "plate:40 {method}: a pressed node {farthest} mm off the plate's plane"
        );
    }
    // A cleat is a mesh obstacle.
    let (pressed, _) = pressed_nodes(&run.out, "lat-cleat_30", "map").expect("compression");
    assert!(pressed > 10, "lat-cleat:30: {pressed} nodes pressed");

    let dir = tempfile::tempdir().unwrap();
    let o = treadmap(
        &[
            "demo",
            "--quick",
            "--quiet",
            "--scenarios",
            "plate:40",
            "--no-obstacle",
            "--out",
            "free",
        ],
        dir.path(),
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let out = dir.path().join("free");
    let text = std::fs::read_to_string(out.join("results.json")).unwrap();
    let free: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(free["obstacle_given"], false);
    assert!(pressed_nodes(&out, "plate_40", "map").is_none());
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("--no-obstacle"), "the report names the flag");
}
