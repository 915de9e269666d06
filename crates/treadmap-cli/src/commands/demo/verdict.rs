//! SPEC §7's accuracy targets, checked one by one on the demo's results.

use super::results::{DemoMethod, DemoResults};
use super::settings::targets;

/// One target and whether the run met it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Verdict {
    pub target: String,
    pub met: bool,
    /// Where it was missed (scenario · method: value), or the worst case when met.
    pub detail: String,
}

/// A target over (scenario, method) pairs: `value` gives the figure (None: does not apply),
/// `ok` judges it; the detail names the misses, or the worst value when all pass.
fn over_estimates(
    results: &DemoResults,
    target: String,
    methods: &[DemoMethod],
    value: impl Fn(&super::results::ScenarioResult, &super::results::MethodResult) -> Option<f64>,
    ok: impl Fn(f64) -> bool,
    worse: impl Fn(f64, f64) -> bool,
    show: impl Fn(f64) -> String,
) -> Verdict {
    let mut misses = Vec::new();
    let mut worst: Option<(String, f64)> = None;
    let mut any = false;
    for s in &results.scenarios {
        for m in s.methods.iter().filter(|m| methods.contains(&m.method)) {
            let Some(v) = value(s, m) else { continue };
            any = true;
            let at = format!("{} · {}", s.scenario, m.method.name());
            if !ok(v) {
                misses.push(format!("{at}: {}", show(v)));
            }
            if worst.as_ref().is_none_or(|(_, w)| worse(v, *w)) {
                worst = Some((at, v));
            }
        }
        for (method, _) in &s.failures {
            if methods.contains(method) {
                misses.push(format!("{} · {}: failed", s.scenario, method.name()));
            }
        }
    }
    let met = any && misses.is_empty();
    let detail = if !any {
        "not measured in this run".to_string()
    } else if misses.is_empty() {
        worst
            .map(|(at, v)| format!("worst {at}: {}", show(v)))
            .unwrap_or_default()
    } else {
        format!("missed at {}", misses.join("; "))
    };
    Verdict {
        target,
        met,
        detail,
    }
}

pub fn verdicts(results: &DemoResults) -> Vec<Verdict> {
    let targeted = [DemoMethod::Map, DemoMethod::Shell];
    let percent = |v: f64| format!("{:.2} %", 100.0 * v);
    let mm = |v: f64| format!("{v:.3} mm");
    let mut list = vec![
        over_estimates(
            results,
            format!(
                "≥ {:.0} % of estimate vertices within {} mm of the truth, every scenario (map, shell)",
                100.0 * targets::FRACTION_WITHIN,
                targets::WITHIN_MM
            ),
            &targeted,
            |_, m| Some(m.truth.fraction_within),
            |v| v >= targets::FRACTION_WITHIN,
            |a, b| a < b,
            percent,
        ),
        over_estimates(
            results,
            format!("map method RMS ≤ {} mm", targets::MAP_RMS_MM),
            &[DemoMethod::Map],
            |_, m| Some(m.truth.rms_mm),
            |v| v <= targets::MAP_RMS_MM,
            |a, b| a > b,
            mm,
        ),
        over_estimates(
            results,
            format!("shell transfer RMS ≤ {} mm", targets::SHELL_RMS_MM),
            &[DemoMethod::Shell],
            |_, m| Some(m.truth.rms_mm),
            |v| v <= targets::SHELL_RMS_MM,
            |a, b| a > b,
            mm,
        ),
        over_estimates(
            results,
            format!(
                "shell transfer: two-sided error at lug walls ≤ {} mm (largest distance from a true wall vertex)",
                targets::SHELL_WALL_COVERAGE_MM
            ),
            &[DemoMethod::Shell],
            |_, m| m.coverage_walls.as_ref().map(|w| w.max_abs_mm),
            |v| v <= targets::SHELL_WALL_COVERAGE_MM,
            |a, b| a > b,
            mm,
        ),
        over_estimates(
            results,
            format!(
                "net contact area (real contact against {}, holes in the estimate filled from their rims, against truth.json) within {:.0} %, plates of {}–40 mm (map, shell)",
                results.contact_plane(),
                100.0 * targets::CONTACT_AREA,
                targets::CONTACT_MIN_DEFLECTION_MM
            ),
            &targeted,
            // A contact that could not be measured counts as a miss (NaN).
            |s, m| {
                (s.is_plate() && s.truth.deflection_mm >= targets::CONTACT_MIN_DEFLECTION_MM)
                    .then(|| m.contact.as_ref().map_or(f64::NAN, |c| c.area_error))
            },
            |v| v.abs() <= targets::CONTACT_AREA,
            |a, b| a.abs() > b.abs(),
            |v| {
                if v.is_nan() {
                    "contact failed".into()
                } else {
                    format!("{:+.1} %", 100.0 * v)
                }
            },
        ),
    ];
    for v in &results.section.variants {
        list.push(Verdict {
            target: format!(
                "2D section: mean |error| ≤ {} mm (arc length {} mm outside the liner)",
                targets::SECTION_MEAN_MM,
                v.neutral_offset_mm
            ),
            met: v.mean_abs_mm <= targets::SECTION_MEAN_MM,
            detail: format!(
                "mean {:.3} mm, max {:.3} mm over {} nodes",
                v.mean_abs_mm, v.max_abs_mm, v.nodes
            ),
        });
    }
    list
}
