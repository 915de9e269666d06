//! `treadmap section bake|apply|extract` on analytic sections with known answers, run through
//! the real binary.

mod common;

use common::{assert_clean_failure, treadmap};
use nalgebra::{Point2, Rotation2, Vector2};
use std::path::Path;
use treadmap::Curve2;
use treadmap::section::synthetic::{
    self, MeridianPair, MeridianSpec, Sampling, ScanLook, SectionCurves,
};

fn write(dir: &Path, name: &str, curve: &Curve2) {
    treadmap_io::write_curve(&dir.join(name), curve).unwrap();
}

fn origin_arg(p: Point2<f64>) -> String {
    format!("--origin={},{}", p.x, p.y)
}

fn json(dir: &Path, name: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(name)).unwrap()).unwrap()
}

/// The SUV section pressed 20 mm, the deformed one in another frame.
fn pressed() -> MeridianPair {
    let sampling = Sampling {
        inner_step: 1.0,
        outer_step: 0.2,
    };
    let frame = (Rotation2::new(-0.4), Vector2::new(-60.0, 310.0));
    synthetic::meridian_pair(&MeridianSpec::suv(20.0), sampling, frame).unwrap()
}

fn write_pair(dir: &Path, pair: &MeridianPair) {
    write(dir, "ref_inner.csv", &pair.reference.inner);
    write(dir, "ref_outer.csv", &pair.reference.outer);
    write(dir, "def_inner.csv", &pair.deformed.inner);
    write(dir, "def_outer.csv", &pair.deformed.outer);
}

/// `section bake` of `inner`/`outer` into `out`, with more arguments after.
fn bake(d: &Path, inner: &str, outer: &str, origin: Point2<f64>, out: &str, extra: &[&str]) {
    let origin = origin_arg(origin);
    let mut args = vec![
        "section", "bake", "--inner", inner, "--outer", outer, &origin, "--out", out,
    ];
    args.extend_from_slice(extra);
    let run = treadmap(&args, d);
    assert_eq!(run.code, 0, "{}", run.stderr);
}

/// `section apply` of `profile.csv` to `inner` against `def_outer.csv`, writing `out` and the
/// report `json`, with more arguments after; asserts it succeeded.
fn apply_against_measured(
    d: &Path,
    inner: &str,
    origin: Point2<f64>,
    out: &str,
    json: &str,
    extra: &[&str],
) -> common::Output {
    let origin = origin_arg(origin);
    let mut args = vec![
        "section",
        "apply",
        "--profile",
        "profile.csv",
        "--inner",
        inner,
        &origin,
        "--out",
        out,
        "--measured",
        "def_outer.csv",
        "--json",
        json,
    ];
    args.extend_from_slice(extra);
    let run = treadmap(&args, d);
    assert_eq!(run.code, 0, "{}", run.stderr);
    run
}

/// `section apply` of `profile.csv` to `inner` against `def_outer.csv`, writing `pred.csv`,
/// `err.json` and the figure `plot`; returns the report.
fn apply_measured(d: &Path, inner: &str, origin: Point2<f64>, plot: &str) -> serde_json::Value {
    apply_against_measured(d, inner, origin, "pred.csv", "err.json", &["--plot", plot]);
    json(d, "err.json")
}

#[test]
fn ring_thickness_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let ring = synthetic::ring(150.0, 11.25, 1.3, 0.5f64.to_radians());
    write(dir.path(), "inner.csv", &ring.inner);
    write(dir.path(), "outer.csv", &ring.outer);
    bake(
        dir.path(),
        "inner.csv",
        "outer.csv",
        ring.origin,
        "profile.csv",
        &[],
    );
    let profile = treadmap_io::read_profile(&dir.path().join("profile.csv")).unwrap();
    assert!(profile.nodes.len() > 300);
    for n in &profile.nodes {
        assert!(
            (n.thickness - 11.25).abs() < 1e-6,
            "s {}: {}",
            n.s,
            n.thickness
        );
    }
}

#[test]
fn apply_json_dash_writes_the_report_to_stdout_and_the_lines_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pair = pressed();
    write_pair(d, &pair);
    bake(
        d,
        "ref_inner.csv",
        "ref_outer.csv",
        pair.reference.origin,
        "profile.csv",
        &[],
    );
    let run = |json: &str, out: &str| {
        apply_against_measured(d, "def_inner.csv", pair.deformed.origin, out, json, &[])
    };
    let to_file = run("err.json", "pred.csv");
    let piped = run("-", "pred_piped.csv");
    // Standard output is the JSON alone, the report the file got; the lines a user reads
    // went to standard error instead, and no file named `-` was written.
    assert_eq!(
        piped.stdout,
        std::fs::read_to_string(d.join("err.json")).unwrap()
    );
    assert!(
        piped.stderr.contains("error against def_outer.csv"),
        "{}",
        piped.stderr
    );
    assert_eq!(
        piped.stderr,
        to_file.stdout.replace("pred.csv", "pred_piped.csv")
    );
    assert!(!d.join("-").exists());
}

#[test]
fn pressed_section_is_predicted_within_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pair = pressed();
    write_pair(d, &pair);
    let mut mean_abs = Vec::new();
    for offset in ["0", "5"] {
        let extra = ["--neutral-offset", offset];
        bake(
            d,
            "ref_inner.csv",
            "ref_outer.csv",
            pair.reference.origin,
            "profile.csv",
            &extra,
        );
        let report = apply_measured(d, "def_inner.csv", pair.deformed.origin, "figure.png");
        let m = report["mean_abs_mm"].as_f64().unwrap();
        assert!(m <= 0.3, "offset {offset}: mean |error| {m}");
        assert!(report["n"].as_u64().unwrap() > 400);
        // Beads held, neutral line kept: the whole inner liner changes length by < 0.1 %.
        let change = report["inner_length"]["total"]["change_percent"]
            .as_f64()
            .unwrap();
        assert!(change.abs() < 0.1, "{change}");
        mean_abs.push(m);
        let predicted = treadmap_io::read_curve(&d.join("pred.csv")).unwrap();
        assert_eq!(
            predicted.len() as u64,
            report["n_predicted"].as_u64().unwrap()
        );
        let png = std::fs::read(d.join("figure.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    // Measuring arc length on the neutral line removes most of the error.
    assert!(mean_abs[1] < 0.5 * mean_abs[0], "{mean_abs:?}");
}

#[test]
fn reversed_deformed_curve_gives_the_same_prediction() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pair = pressed();
    write_pair(d, &pair);
    let mut reversed = pair.deformed.inner.clone();
    reversed.points.reverse();
    write(d, "def_inner_reversed.csv", &reversed);
    let dense = [
        "--spacing",
        "2",
        "--dense-range=-60,60",
        "--dense-spacing",
        "0.5",
    ];
    bake(
        d,
        "ref_inner.csv",
        "ref_outer.csv",
        pair.reference.origin,
        "profile.csv",
        &dense,
    );
    let mut errors = Vec::new();
    for inner in ["def_inner.csv", "def_inner_reversed.csv"] {
        let report = apply_measured(d, inner, pair.deformed.origin, "figure.svg");
        assert_eq!(
            report["reversed"].as_bool(),
            Some(inner.contains("reversed"))
        );
        errors.push(report["mean_abs_mm"].as_f64().unwrap());
        let svg = std::fs::read_to_string(d.join("figure.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("thickness profile"));
    }
    assert!((errors[0] - errors[1]).abs() < 1e-3, "{errors:?}");
    // The dense range shows in the profile: 0.5 mm steps around the origin, 2 mm outside.
    let profile = treadmap_io::read_profile(&d.join("profile.csv")).unwrap();
    let s: Vec<f64> = profile.nodes.iter().map(|n| n.s).collect();
    assert!(s.contains(&0.5) && s.contains(&-59.5) && s.contains(&62.0) && !s.contains(&63.0));
}

/// Renders a section as a flat-bed scan would see it; returns the section as placed (mm).
fn scan(dir: &Path, name: &str, section: &SectionCurves, dpi: f64) -> SectionCurves {
    let look = ScanLook::flatbed(dpi, 9);
    let scanned = synthetic::scan_section(section, &look, 8.0);
    treadmap_io::write_grey_png(&dir.join(name), &scanned.image, Some(dpi)).unwrap();
    scanned.placed
}

fn worst_distance(found: &Curve2, truth: &Curve2) -> f64 {
    found
        .points
        .iter()
        .map(|&p| treadmap::section::polyline::project(&truth.points, p).distance)
        .fold(0.0, f64::max)
}

#[test]
fn extract_then_bake_from_a_scan() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pair = pressed();
    let placed = scan(d, "scan.png", &pair.reference, 150.0);
    let out = treadmap(
        &[
            "section",
            "extract",
            "--image",
            "scan.png",
            "--inner",
            "inner.csv",
            "--outer",
            "outer.csv",
        ],
        d,
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stdout.contains("150"),
        "dpi read from the file: {}",
        out.stdout
    );
    let inner = treadmap_io::read_curve(&d.join("inner.csv")).unwrap();
    let outer = treadmap_io::read_curve(&d.join("outer.csv")).unwrap();
    let (wi, wo) = (
        worst_distance(&inner, &placed.inner),
        worst_distance(&outer, &placed.outer),
    );
    assert!(wi < 0.25 && wo < 0.35, "worst distances {wi} {wo} mm");
    // The extracted curves bake to the same profile as the true ones, within a few hundredths.
    for (i, o, p) in [
        ("inner.csv", "outer.csv", "extracted.csv"),
        ("true_inner.csv", "true_outer.csv", "true.csv"),
    ] {
        write(d, "true_inner.csv", &placed.inner);
        write(d, "true_outer.csv", &placed.outer);
        bake(d, i, o, placed.origin, p, &[]);
    }
    let a = treadmap_io::read_profile(&d.join("extracted.csv")).unwrap();
    let b = treadmap_io::read_profile(&d.join("true.csv")).unwrap();
    let thick = |p: &treadmap::section::Profile, s: f64| {
        p.nodes.iter().find(|n| n.s == s).map(|n| n.thickness)
    };
    // Away from the lug walls (where a tiny shift in s changes the thickness a lot).
    for s in [0.0, 30.0, -60.0, 120.0, -150.0, 200.0] {
        let (ta, tb) = (thick(&a, s).unwrap(), thick(&b, s).unwrap());
        assert!((ta - tb).abs() < 0.05, "s {s}: {ta} vs {tb}");
    }
}

// ---- bad input: one line naming the file, exit 1, no output ----

fn ring_files(dir: &Path) -> SectionCurves {
    let ring = synthetic::ring(100.0, 10.0, 1.2, 2f64.to_radians());
    let sparse = Curve2::new(ring.outer.points.iter().step_by(20).copied().collect());
    write(dir, "inner.csv", &ring.inner);
    write(dir, "outer.csv", &sparse);
    ring
}

fn bake_args<'a>(inner: &'a str, outer: &'a str, origin: &'a str) -> Vec<&'a str> {
    vec![
        "section",
        "bake",
        "--inner",
        inner,
        "--outer",
        outer,
        origin,
        "--out",
        "profile.csv",
    ]
}

fn assert_no_file(dir: &Path, name: &str) {
    assert!(
        !dir.join(name).exists(),
        "{name} should not have been written"
    );
}

#[test]
fn too_few_points() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ring = ring_files(d);
    std::fs::write(
        d.join("short.csv"),
        "x,y\n0,-100\n50,-100\n50,-100\n100,-90\n",
    )
    .unwrap();
    let out = treadmap(
        &bake_args("short.csv", "outer.csv", &origin_arg(ring.origin)),
        d,
    );
    assert_clean_failure(&out, "short.csv", "only 3 distinct points after dropping 1");
    assert_no_file(d, "profile.csv");
}

#[test]
fn curve_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ring_files(d);
    let inner = treadmap_io::read_curve(&d.join("inner.csv")).unwrap();
    write(
        d,
        "metres.csv",
        &Curve2::new(inner.points.iter().map(|p| p / 1000.0).collect()),
    );
    let out = treadmap(&bake_args("metres.csv", "outer.csv", "--origin=0,-0.1"), d);
    assert_clean_failure(&out, "metres.csv", "looks like metres rather than mm");
    assert_no_file(d, "profile.csv");
}

#[test]
fn self_intersecting_curve() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ring = ring_files(d);
    let mut outer = treadmap_io::read_curve(&d.join("outer.csv")).unwrap();
    let n = outer.len();
    outer.points.swap(n / 2, n / 2 + 3);
    write(d, "tangled.csv", &outer);
    let out = treadmap(
        &bake_args("inner.csv", "tangled.csv", &origin_arg(ring.origin)),
        d,
    );
    assert_clean_failure(&out, "tangled.csv", "crosses itself");
    assert_no_file(d, "profile.csv");
}

#[test]
fn origin_far_from_the_curve() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ring_files(d);
    let out = treadmap(&bake_args("inner.csv", "outer.csv", "--origin=0,-150"), d);
    assert_clean_failure(&out, "inner.csv", "is 50.00 mm from the curve");
    assert_no_file(d, "profile.csv");
}

#[test]
fn outer_not_covering_the_inner() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ring = ring_files(d);
    let outer = treadmap_io::read_curve(&d.join("outer.csv")).unwrap();
    // Only the part well to one side of the origin.
    let part = Curve2::new(
        outer
            .points
            .iter()
            .filter(|p| p.x > 30.0)
            .copied()
            .collect(),
    );
    write(d, "part.csv", &part);
    let out = treadmap(
        &bake_args("inner.csv", "part.csv", &origin_arg(ring.origin)),
        d,
    );
    assert_clean_failure(
        &out,
        "part.csv",
        "does not cover the inner curve at the origin",
    );
    assert_no_file(d, "profile.csv");
}

#[test]
fn apply_refuses_bad_profiles_and_curves() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ring = ring_files(d);
    bake(d, "inner.csv", "outer.csv", ring.origin, "profile.csv", &[]);
    let text = std::fs::read_to_string(d.join("profile.csv")).unwrap();
    std::fs::write(
        d.join("broken.csv"),
        text.replace("# outer_side = ", "# side = "),
    )
    .unwrap();
    let apply = |profile: &str, inner: &str, extra: &[&str]| {
        let origin = origin_arg(ring.origin);
        let mut args = vec![
            "section",
            "apply",
            "--profile",
            profile,
            "--inner",
            inner,
            &origin,
            "--out",
            "pred.csv",
            "--json",
            "err.json",
        ];
        args.extend_from_slice(extra);
        treadmap(&args, d)
    };
    assert_clean_failure(
        &apply("broken.csv", "inner.csv", &[]),
        "broken.csv",
        "outer_side",
    );
    assert_clean_failure(
        &apply("profile.csv", "inner.csv", &["--neutral-offset", "3"]),
        "profile.csv",
        "baked with neutral offset 0 mm",
    );
    std::fs::write(d.join("two.csv"), "0,-100\n100,-100\n").unwrap();
    assert_clean_failure(
        &apply("profile.csv", "two.csv", &[]),
        "two.csv",
        "at least 4",
    );
    assert_clean_failure(
        &apply("profile.csv", "inner.csv", &["--measured", "two.csv"]),
        "two.csv",
        "at least 4",
    );
    assert_clean_failure(
        &apply("profile.csv", "inner.csv", &["--plot", "figure.pdf"]),
        "figure.pdf",
        "unknown figure type",
    );
    // Writing over an input is refused.
    let over = treadmap(
        &[
            "section",
            "apply",
            "--profile",
            "profile.csv",
            "--inner",
            "inner.csv",
            &origin_arg(ring.origin),
            "--out",
            "inner.csv",
        ],
        d,
    );
    assert_clean_failure(&over, "inner.csv", "overwrite the input");
    for name in ["pred.csv", "err.json", "figure.pdf"] {
        assert_no_file(d, name);
    }
}

#[test]
fn extract_refuses_pictures_without_a_section() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let flat = treadmap::section::extract::GreyImage {
        width: 50,
        height: 40,
        pixels: vec![0.2; 2000],
    };
    treadmap_io::write_grey_png(&d.join("flat.png"), &flat, None).unwrap();
    let args = |image: &'static str| {
        vec![
            "section", "extract", "--image", image, "--inner", "i.csv", "--outer", "o.csv",
        ]
    };
    assert_clean_failure(&treadmap(&args("flat.png"), d), "flat.png", "--dpi");
    let mut with_dpi = args("flat.png");
    with_dpi.extend(["--dpi", "300"]);
    assert_clean_failure(&treadmap(&with_dpi, d), "flat.png", "no contrast");
    std::fs::write(d.join("fake.png"), b"not a png at all").unwrap();
    assert_clean_failure(
        &treadmap(&args("fake.png"), d),
        "fake.png",
        "not a readable PNG",
    );
    assert_no_file(d, "i.csv");
    assert_no_file(d, "o.csv");
}

#[test]
fn noisy_hand_sampled_curves_need_smoothing_for_a_neutral_offset() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pair = pressed();
    let hand = |c: &Curve2, seed| synthetic::hand_sampled(c, 2.0, 0.1, seed);
    write(d, "ref_inner.csv", &hand(&pair.reference.inner, 1));
    write(d, "ref_outer.csv", &hand(&pair.reference.outer, 2));
    write(d, "def_inner.csv", &hand(&pair.deformed.inner, 3));
    write(d, "def_outer.csv", &hand(&pair.deformed.outer, 4));
    // Interpolated, the noise bends the spline so tightly that a 5 mm offset line folds.
    let origin = origin_arg(pair.reference.origin);
    let folds = treadmap(
        &[
            "section",
            "bake",
            "--inner",
            "ref_inner.csv",
            "--outer",
            "ref_outer.csv",
            &origin,
            "--out",
            "profile.csv",
            "--neutral-offset",
            "5",
        ],
        d,
    );
    assert_clean_failure(&folds, "ref_inner.csv", "would fold");
    assert_no_file(d, "profile.csv");
    let extra = ["--neutral-offset", "5", "--smooth", "4"];
    bake(
        d,
        "ref_inner.csv",
        "ref_outer.csv",
        pair.reference.origin,
        "profile.csv",
        &extra,
    );
    apply_against_measured(
        d,
        "def_inner.csv",
        pair.deformed.origin,
        "pred.csv",
        "err.json",
        &["--smooth", "4"],
    );
    let m = json(d, "err.json")["mean_abs_mm"].as_f64().unwrap();
    assert!(m < 0.3, "mean |error| {m}");
}
