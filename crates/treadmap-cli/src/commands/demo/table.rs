//! The one table: scenario × method → the figures SPEC §7 sets targets for, marked where a
//! target is met or missed. The same cells make the terminal table and the report's.

use super::results::{DemoMethod, DemoResults, MethodResult, ScenarioResult};
use super::settings::targets;
use std::fmt::Write;
use treadmap_io::report::{Cell, Mark, Row, Table};

pub const HEADER: [&str; 10] = [
    "scenario",
    "method",
    "≤2.5 mm (truth)",
    "RMS (truth)",
    "max |e| (truth)",
    "walls p95 / max",
    "≤2.5 mm (measured)",
    "RMS (measured)",
    "contact area vs truth.json",
    "print IoU",
];

/// Marks a value against a target that applies, or leaves it plain.
fn mark(applies: bool, met: bool) -> Mark {
    match (applies, met) {
        (false, _) => Mark::Plain,
        (true, true) => Mark::Pass,
        (true, false) => Mark::Fail,
    }
}

fn missing() -> Cell {
    Cell::marked("—", Mark::Muted)
}

/// The cells of one estimate's row, after the scenario and method.
fn figures(scenario: &ScenarioResult, m: &MethodResult) -> Vec<Cell> {
    let targeted = m.method.has_targets();
    let t = &m.truth;
    let mut cells = vec![
        Cell::marked(
            format!("{:.2} %", 100.0 * t.fraction_within),
            mark(targeted, t.fraction_within >= targets::FRACTION_WITHIN),
        )
        .titled(format!(
            "{} of {} estimate vertices compared ({} beyond the truth's edge)",
            t.n_compared, t.n_points, t.n_excluded
        )),
        Cell::marked(
            format!("{:.3}", t.rms_mm),
            match m.method.rms_target() {
                Some(target) => mark(true, t.rms_mm <= target),
                None => Mark::Plain,
            },
        )
        .titled(format!("mean {:+.3} mm, std {:.3} mm", t.mean_mm, t.std_mm)),
        Cell::new(format!("{:.2}", t.max_abs_mm)).titled(format!("p95 |e| {:.3} mm", t.p95_abs_mm)),
    ];
    cells.push(match &m.coverage_walls {
        Some(w) => Cell::marked(
            format!("{:.2} / {:.2}", w.p95_abs_mm, w.max_abs_mm),
            mark(
                m.method == DemoMethod::Shell,
                w.max_abs_mm <= targets::SHELL_WALL_COVERAGE_MM,
            ),
        )
        .titled(format!(
            "{} true lug-wall vertices to the estimate surface",
            w.n_compared
        )),
        None => missing(),
    });
    match &m.measured {
        Some(measured) => {
            let s = &measured.stats;
            cells.push(
                Cell::new(format!("{:.2} %", 100.0 * s.fraction_within)).titled(format!(
                    "after ICP ({} iterations, moved {:.3}° / {:.3} mm); {} of {} vertices compared",
                    measured.icp_iterations,
                    measured.icp_rotation_deg,
                    measured.icp_translation_mm,
                    s.n_compared,
                    s.n_points
                )),
            );
            cells.push(Cell::new(format!("{:.3}", s.rms_mm)));
        }
        None => {
            let why = m.measured_error.clone().unwrap_or_default();
            cells.push(Cell::marked("failed", Mark::Fail).titled(why));
            cells.push(missing());
        }
    }
    match &m.contact {
        Some(c) => {
            let applies =
                targeted && scenario.truth.deflection_mm >= targets::CONTACT_MIN_DEFLECTION_MM;
            cells.push(
                Cell::marked(
                    format!("{:+.1} %", 100.0 * c.area_error),
                    mark(applies, c.area_error.abs() <= targets::CONTACT_AREA),
                )
                .titled(format!(
                    "real contact {:.0} mm² measured, {:.0} mm² with the {:.0} mm² of holes inside its outline filled from their rims ({:+.1} % measured alone), vs truth.json's {:.0} mm² (vs the true contact in the camera's view, {:.0} mm²: {:+.1} %); {} mm band {:.0} mm² vs the true surface's {:.0} mm² ({:+.1} %)",
                    c.real_area_mm2,
                    c.real_area_with_holes_mm2,
                    c.unmeasured_area_mm2,
                    100.0 * c.measured_area_error,
                    c.truth_patch_area_mm2,
                    c.truth_area_mm2,
                    100.0 * c.real_area_error,
                    c.band_mm,
                    c.band_area_mm2,
                    c.truth_band_area_mm2,
                    100.0 * c.band_area_error,
                )),
            );
            cells.push(match c.print_iou {
                Some(iou) => Cell::new(format!("{iou:.3}")),
                None => missing(),
            });
        }
        None => {
            match &m.contact_error {
                Some(why) => cells.push(Cell::marked("failed", Mark::Fail).titled(why.clone())),
                None => cells.push(missing()),
            }
            cells.push(missing());
        }
    }
    cells
}

/// Rows: every scenario's methods, then its failures.
fn rows(results: &DemoResults) -> Vec<Row> {
    let mut rows = Vec::new();
    for scenario in &results.scenarios {
        let mut first = true;
        for m in &scenario.methods {
            let mut cells = vec![
                if first {
                    Cell::new(scenario.scenario.clone())
                } else {
                    Cell::new("")
                },
                Cell::new(m.method.name()),
            ];
            cells.extend(figures(scenario, m));
            rows.push(Row {
                cells,
                group_start: first,
            });
            first = false;
        }
        for (method, error) in &scenario.failures {
            let mut cells = vec![
                Cell::new(if first {
                    scenario.scenario.clone()
                } else {
                    String::new()
                }),
                Cell::new(method.name()),
                Cell::marked("failed", Mark::Fail).titled(error.clone()),
            ];
            cells.extend((3..HEADER.len()).map(|_| missing()));
            rows.push(Row {
                cells,
                group_start: first,
            });
            first = false;
        }
    }
    rows
}

/// The table for the report.
pub fn report_table(results: &DemoResults) -> Table {
    Table {
        caption: Some(format!(
            "Green: meets its SPEC §7 target, red: misses it (≥ {:.0} % within {} mm for map and shell; \
RMS ≤ {} mm map, ≤ {} mm shell; lug walls ≤ {} mm for shell; contact area within {:.0} % for plates of {}–40 mm). \
Hover a cell for details. The constant-thickness baseline has no targets.",
            100.0 * targets::FRACTION_WITHIN,
            targets::WITHIN_MM,
            targets::MAP_RMS_MM,
            targets::SHELL_RMS_MM,
            targets::SHELL_WALL_COVERAGE_MM,
            100.0 * targets::CONTACT_AREA,
            targets::CONTACT_MIN_DEFLECTION_MM
        )),
        header: HEADER.iter().map(|h| h.to_string()).collect(),
        rows: rows(results),
    }
}

/// The table as text for the terminal, missed targets marked with `✗`.
pub fn terminal_table(results: &DemoResults) -> String {
    let rows = rows(results);
    let text = |cell: &Cell| {
        if cell.mark == Mark::Fail {
            format!("{} ✗", cell.text)
        } else {
            cell.text.clone()
        }
    };
    let mut widths: Vec<usize> = HEADER.iter().map(|h| h.chars().count()).collect();
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(&row.cells) {
            *w = (*w).max(text(cell).chars().count());
        }
    }
    let mut out = String::new();
    let line = |out: &mut String, cells: Vec<String>| {
        for (i, (cell, w)) in cells.iter().zip(&widths).enumerate() {
            let pad = w.saturating_sub(cell.chars().count());
            if i < 2 {
                let _ = write!(out, "{cell}{}  ", " ".repeat(pad));
            } else {
                let _ = write!(out, "{}{cell}  ", " ".repeat(pad));
            }
        }
        let trimmed = out.trim_end().len();
        out.truncate(trimmed);
        out.push('\n');
    };
    line(&mut out, HEADER.iter().map(|h| h.to_string()).collect());
    for row in &rows {
        line(&mut out, row.cells.iter().map(text).collect());
    }
    out
}
