//! The report page: pictures first, so that a reader can look rather than read.

use super::results::{DemoMethod, DemoResults, ScenarioResult};
use super::settings::targets;
use super::table::report_table;
use super::verdict::verdicts;
use treadmap_io::report::{
    BarChart, BarGroup, Block, Cell, Figure, HistogramChart, HistogramSeries, Mark, Page,
    ReferenceLine, Row, Section, Series, Table,
};

const TARGET_RED: [u8; 3] = [190, 30, 30];
const BAND_GREY: [u8; 3] = [90, 90, 90];

fn series(methods: &[DemoMethod]) -> Vec<Series> {
    methods
        .iter()
        .map(|m| Series {
            name: m.name().into(),
            colour: m.colour(),
        })
        .collect()
}

/// The methods that ran in any scenario, in the usual order.
fn methods_run(results: &DemoResults) -> Vec<DemoMethod> {
    DemoMethod::ALL
        .into_iter()
        .filter(|m| {
            results
                .scenarios
                .iter()
                .any(|s| s.methods.iter().any(|r| r.method == *m))
        })
        .collect()
}

fn bars(
    results: &DemoResults,
    methods: &[DemoMethod],
    value: impl Fn(&ScenarioResult, DemoMethod) -> Option<f64>,
) -> Vec<BarGroup> {
    results
        .scenarios
        .iter()
        .map(|s| BarGroup {
            label: s.scenario.clone(),
            values: methods.iter().map(|&m| value(s, m)).collect(),
        })
        .collect()
}

fn summary_charts(results: &DemoResults) -> Vec<Figure> {
    let methods = methods_run(results);
    let find =
        |s: &ScenarioResult, m: DemoMethod| s.methods.iter().find(|r| r.method == m).cloned();
    let within = BarChart {
        title: format!(
            "Estimate vertices within {} mm of the truth",
            targets::WITHIN_MM
        ),
        y_label: "within (%)".into(),
        series: series(&methods),
        groups: bars(results, &methods, |s, m| {
            find(s, m).map(|r| 100.0 * r.truth.fraction_within)
        }),
        y_range: Some((90.0, 100.0)),
        lines: vec![ReferenceLine {
            at: 100.0 * targets::FRACTION_WITHIN,
            label: format!("target {:.0} %", 100.0 * targets::FRACTION_WITHIN),
            colour: TARGET_RED,
        }],
        decimals: 2,
    };
    let rms = BarChart {
        title: "RMS error against the truth".into(),
        y_label: "RMS (mm)".into(),
        series: series(&methods),
        groups: bars(results, &methods, |s, m| find(s, m).map(|r| r.truth.rms_mm)),
        y_range: None,
        lines: vec![
            ReferenceLine {
                at: targets::MAP_RMS_MM,
                label: format!("map target {} mm", targets::MAP_RMS_MM),
                colour: DemoMethod::Map.colour(),
            },
            ReferenceLine {
                at: targets::SHELL_RMS_MM,
                label: format!("shell target {} mm", targets::SHELL_RMS_MM),
                colour: DemoMethod::Shell.colour(),
            },
        ],
        decimals: 3,
    };
    let plates: Vec<&ScenarioResult> = results.scenarios.iter().filter(|s| s.is_plate()).collect();
    let mut figures = vec![
        Figure::svg(
            within.to_svg(),
            "Share of every estimate's vertices within 2.5 mm of the exact loaded surface (bars below 90 % are cut, marked ▼).",
        ),
        Figure::svg(
            rms.to_svg(),
            "RMS signed distance of the estimate from the exact loaded surface, per scenario and method.",
        ),
    ];
    if !plates.is_empty() {
        let area = BarChart {
            title: "Contact area against the truth (plates)".into(),
            y_label: "area error (%)".into(),
            series: series(&methods),
            groups: plates
                .iter()
                .map(|s| BarGroup {
                    label: s.scenario.clone(),
                    values: methods
                        .iter()
                        .map(|&m| find(s, m).and_then(|r| r.contact.map(|c| 100.0 * c.area_error)))
                        .collect(),
                })
                .collect(),
            y_range: Some((-25.0, 25.0)),
            lines: vec![
                ReferenceLine {
                    at: 100.0 * targets::CONTACT_AREA,
                    label: format!("+{:.0} %", 100.0 * targets::CONTACT_AREA),
                    colour: TARGET_RED,
                },
                ReferenceLine {
                    at: -100.0 * targets::CONTACT_AREA,
                    label: format!("−{:.0} %", 100.0 * targets::CONTACT_AREA),
                    colour: TARGET_RED,
                },
            ],
            decimals: 1,
        };
        figures.push(Figure::svg(
            area.to_svg(),
            format!("Real contact of each estimate (its top faces at or beyond {}; holes in the estimate inside its outline filled from their rims) against truth.json's net contact area (target ±5 % for 20–40 mm); the measured contact alone and the 2 mm band against the true surface's are in the table's cell titles.", results.contact_plane()),
        ));
    }
    figures
}

fn verdict_table(results: &DemoResults) -> Table {
    Table {
        caption: Some("SPEC §7 accuracy targets on this run".into()),
        header: vec!["target".into(), "met".into(), "where".into()],
        rows: verdicts(results)
            .into_iter()
            .map(|v| Row {
                cells: vec![
                    Cell::new(v.target),
                    if v.met {
                        Cell::marked("yes", Mark::Pass)
                    } else {
                        Cell::marked("no", Mark::Fail)
                    },
                    Cell::new(v.detail),
                ],
                group_start: false,
            })
            .collect(),
    }
}

/// `contact_plane`: [`DemoResults::contact_plane`].
fn scenario_section(s: &ScenarioResult, contact_plane: &str) -> Section {
    let t = &s.truth;
    let mut facts = vec![
        (
            "load".to_string(),
            format!(
                "{} mm past first contact (reached {:.1} mm); carcass deflection {:.1} mm; contact force {:.0} N",
                t.deflection_mm,
                t.deflection_reached_mm,
                t.carcass_deflection_mm,
                t.contact_force_n
            ),
        ),
        (
            "true contact".to_string(),
            format!(
                "{:.0} mm², {:.0} × {:.0} mm; lug compression up to {:.2} mm",
                t.contact_area_mm2,
                t.contact_length_mm,
                t.contact_width_mm,
                t.lug_compression_max_mm
            ),
        ),
        (
            "inner surface".to_string(),
            format!(
                "strain up to {:.2} %; centreline length change {:+.3} %, worst between tags {:+.2} %",
                100.0 * t.inner_strain_max,
                100.0 * t.centreline_change,
                100.0 * t.worst_tag_interval_change
            ),
        ),
        (
            "measured".to_string(),
            format!("{} inner points, {} tags", t.inner_points, t.tags_visible),
        ),
    ];
    for (method, error) in &s.failures {
        facts.push((format!("{} failed", method.name()), error.clone()));
    }
    for m in &s.methods {
        if let Some(error) = &m.contact_error {
            facts.push((format!("{} contact failed", m.method.name()), error.clone()));
        }
    }
    let mut blocks = vec![Block::Facts(facts)];
    let heat: Vec<Figure> = s
        .methods
        .iter()
        .map(|m| {
            let file = m.files.iter().find(|f| f.contains("/error_")).cloned();
            let figure = Figure::png(
                m.pictures.heat_map_png.clone(),
                format!(
                    "{}: signed error against the truth over the chart (red: estimate outside); {:.2} % within 2.5 mm, RMS {:.3} mm",
                    m.method.name(),
                    100.0 * m.truth.fraction_within,
                    m.truth.rms_mm
                ),
            );
            match file {
                Some(f) => figure.linked(f),
                None => figure,
            }
        })
        .collect();
    if !heat.is_empty() {
        blocks.push(Block::Figures(heat));
    }
    let histograms: Vec<HistogramSeries> = s
        .methods
        .iter()
        .filter_map(|m| {
            let h = m.pictures.histogram.as_ref()?;
            Some(HistogramSeries {
                series: Series {
                    name: m.method.name().into(),
                    colour: m.method.colour(),
                },
                lower: h.lower_mm,
                bin_width: h.bin_width_mm,
                counts: h.counts.clone(),
            })
        })
        .collect();
    if !histograms.is_empty() {
        let chart = HistogramChart {
            title: format!("{}: signed error against the truth", s.scenario),
            x_label: "signed distance (mm), positive = estimate outside the true surface".into(),
            histograms,
            lines: vec![
                ReferenceLine {
                    at: -targets::WITHIN_MM,
                    label: format!("−{} mm", targets::WITHIN_MM),
                    colour: BAND_GREY,
                },
                ReferenceLine {
                    at: targets::WITHIN_MM,
                    label: format!("+{} mm", targets::WITHIN_MM),
                    colour: BAND_GREY,
                },
            ],
        };
        let measured: Vec<String> = s
            .methods
            .iter()
            .map(|m| match &m.measured {
                Some(r) => format!(
                    "{}: {:.2} % within 2.5 mm, RMS {:.3} mm after ICP ({:.3}°, {:.2} mm)",
                    m.method.name(),
                    100.0 * r.stats.fraction_within,
                    r.stats.rms_mm,
                    r.icp_rotation_deg,
                    r.icp_translation_mm
                ),
                None => format!(
                    "{}: not compared ({})",
                    m.method.name(),
                    m.measured_error.clone().unwrap_or_default()
                ),
            })
            .collect();
        blocks.push(Block::Figures(vec![Figure::svg(
            chart.to_svg(),
            format!(
                "Histograms of the error against the truth, as shares of each estimate's vertices. Against the measured outside (as the paper compared): {}.",
                measured.join("; ")
            ),
        )]));
    }
    if let Some(tc) = &s.truth_contact {
        let mut figures = vec![
            Figure::png(
                tc.footprint_png.clone(),
                format!(
                    "truth: the exact loaded surface on the known plate, {:.0} mm² in contact, {:.0} mm² in the {} mm band (truth.json: {:.0} mm²)",
                    tc.contact.real_area_mm2, tc.contact.band_area_mm2, tc.contact.band_mm, tc.contact.truth_area_mm2
                ),
            )
            .linked(format!("{}/footprint_truth.png", s.folder)),
        ];
        for m in &s.methods {
            if let (Some(png), Some(c)) = (&m.pictures.footprint_png, &m.contact) {
                figures.push(
                    Figure::png(
                        png.clone(),
                        format!(
                            "{}: {}; real contact {:.0} mm², {:.0} mm² with the holes inside its outline ({:.0} mm²) filled from their rims ({:+.1} % vs truth.json's {:.0} mm²; measured alone {:+.1} %); {} mm band {:.0} mm² ({:+.1} % vs the true surface's {:.0} mm²){}",
                            m.method.name(),
                            contact_plane,
                            c.real_area_mm2,
                            c.real_area_with_holes_mm2,
                            c.unmeasured_area_mm2,
                            100.0 * c.area_error,
                            c.truth_patch_area_mm2,
                            100.0 * c.measured_area_error,
                            c.band_mm,
                            c.band_area_mm2,
                            100.0 * c.band_area_error,
                            c.truth_band_area_mm2,
                            c.print_iou
                                .map(|i| format!("; print IoU {i:.3}"))
                                .unwrap_or_default()
                        ),
                    )
                    .linked(format!("{}/footprint_{}.png", s.folder, m.method.name())),
                );
            }
        }
        figures.push(
            Figure::png(
                tc.print_png.clone(),
                format!(
                    "The ink print the footprints are compared with: the true contact, scanned at {} dpi, turned {}°{}, with noise and a smudge",
                    tc.print_dpi,
                    tc.print_rotation_deg,
                    if tc.print_mirrored { ", mirrored (seen from the tyre)" } else { "" }
                ),
            )
            .linked(format!("{}/print_truth.png", s.folder)),
        );
        blocks.push(Block::Subsection {
            title: "Contact patch".into(),
            blocks: vec![
                Block::Note("Each footprint: black where the surface touches the plate (the estimate's real-contact band), over its clearance map, seen from the plate.".into()),
                Block::Figures(figures),
            ],
        });
    }
    let files: Vec<String> = s.methods.iter().flat_map(|m| m.files.clone()).collect();
    if !files.is_empty() {
        blocks.push(Block::Note(format!(
            "Files: {}. The PLYs carry `u`, `v`, the thickness used, `signed_distance_mm` (against the truth; also as `scalar_signed_distance_mm` and `quality` for CloudCompare and MeshLab), `distance_measured_mm` (after ICP) and colours.",
            files.iter().map(|f| format!("`{f}`")).collect::<Vec<_>>().join(", ")
        )));
    }
    Section {
        id: s.folder.clone(),
        title: format!("Scenario {}", s.scenario),
        blocks,
    }
}

fn section_2d(results: &DemoResults) -> Section {
    let s = &results.section;
    let rows = s
        .variants
        .iter()
        .map(|v| Row {
            cells: vec![
                Cell::new(if v.neutral_offset_mm == 0.0 {
                    "on the liner (the paper)".to_string()
                } else {
                    format!("{} mm outside the liner", v.neutral_offset_mm)
                }),
                Cell::new(v.nodes.to_string()),
                Cell::marked(
                    format!("{:.3}", v.mean_abs_mm),
                    if v.mean_abs_mm <= targets::SECTION_MEAN_MM {
                        Mark::Pass
                    } else {
                        Mark::Fail
                    },
                ),
                Cell::new(format!("{:.3}", v.rms_mm)),
                Cell::new(format!("{:.3}", v.max_abs_mm)),
                Cell::new(
                    v.coverage_max_mm
                        .map_or("—".to_string(), |c| format!("{c:.3}")),
                ),
                Cell::new(format!("{:+.3} %", v.inner_length_change_percent)),
            ],
            group_start: false,
        })
        .collect();
    Section {
        id: "section-2d".into(),
        title: "2D cross-section".into(),
        blocks: vec![
            Block::Paragraph(format!(
                "The paper's proof of concept: an SUV tyre section (bead to bead, 12 mm blocks) pressed {} mm flat by a bending model whose neutral line lies inside the carcass, so the liner stretches where the crown bends. Baked and applied with nodes every {} mm; the error is each predicted node's signed distance to the pressed outer curve.",
                s.deflection_mm, s.spacing_mm
            )),
            Block::Table(Table {
                caption: Some(format!(
                    "Target: mean |error| ≤ {} mm (SPEC §7). Coverage: measured outer points to the predicted polyline.",
                    targets::SECTION_MEAN_MM
                )),
                header: [
                    "arc length measured",
                    "nodes",
                    "mean |e| (mm)",
                    "RMS (mm)",
                    "max |e| (mm)",
                    "coverage max (mm)",
                    "inner length change",
                ]
                .iter()
                .map(|h| h.to_string())
                .collect(),
                rows,
            }),
            Block::Figures(vec![
                Figure::svg(
                    s.figure_svg.clone(),
                    "Reference section with its thickness normals (left), the pressed section with the predicted outer nodes coloured by error over the measured outer curve (right), the thickness profile and the error along s.",
                )
                .linked("section/figure.svg")
                .wide(),
            ]),
            Block::Note(format!(
                "Files in `section/`: {}. Re-run them with `treadmap section bake|apply`.",
                s.files
                    .iter()
                    .map(|f| f.trim_start_matches("section/").to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        ],
    }
}

fn timing_section(results: &DemoResults) -> Section {
    let rows = results
        .timings
        .iter()
        .map(|t| Row {
            cells: vec![
                Cell::new(t.name),
                Cell::new(format!("{:.2}", t.seconds)),
                Cell::new(t.runs.to_string()),
                Cell::new(format!(
                    "{:.0} %",
                    100.0 * t.seconds / results.total_seconds
                )),
            ],
            group_start: false,
        })
        .chain(std::iter::once(Row {
            cells: vec![
                Cell::new("total"),
                Cell::new(format!("{:.2}", results.total_seconds)),
                Cell::new(""),
                Cell::new("100 %"),
            ],
            group_start: true,
        }))
        .collect();
    Section {
        id: "timing".into(),
        title: "Time per stage".into(),
        blocks: vec![Block::Table(Table {
            caption: Some(format!(
                "Wall time from nothing (the tyre is synthesised first), summed over scenarios and methods; {} threads.",
                results.threads
            )),
            header: ["stage", "seconds", "runs", "share"]
                .iter()
                .map(|h| h.to_string())
                .collect(),
            rows,
        })],
    }
}

/// The whole report.
pub fn build(results: &DemoResults, command: &str) -> Page {
    let mut sections = vec![
        Section {
            id: "summary".into(),
            title: "Summary".into(),
            blocks: vec![
                Block::Paragraph(format!(
                    "A synthetic agricultural tyre (280/70R16, chevron lugs) was scanned unloaded, its tread thickness map baked, and then loaded in {} ways. For each load, the camera's view of the inner surface and the visible tags gave three estimates of the deformed outer tread: the baked map along the deformed normals (the paper's method), the reference outer mesh carried in shell coordinates, and one constant thickness (the baseline). {} Each estimate is compared with the exact loaded surface (the truth, no alignment) and with a photogrammetry-like measurement of the outside (after ICP, as the paper did); on the plates the contact patch is measured and held against the truth and an ink print.",
                    results.scenarios.len(),
                    if results.obstacle_given {
                        "Each estimate stood on its case's obstacle, as a rig that knows its plate or cleat gives it (`apply --obstacle`): the tread stops at it, and the shell's pressed lug walls bulge by the rubber it displaced."
                    } else {
                        "No obstacle was given (`--no-obstacle`): the estimates pass through what the tyre stands on, as the map has the unloaded tread."
                    }
                )),
                Block::Paragraph(match &results.section_turn {
                    Some(turn) => format!(
                        "How far the loaded tyre's sections turn from the meridian planes is the tyre's own mechanics, which the liner's shape does not show; it was fitted once, as a user would with one validation scan (`apply --fit-section-turn`). Section turn {}.",
                        turn.describe()
                    ),
                    None => "No loaded case: the sections are the meridian planes the map was baked with.".into(),
                }),
                Block::Table(verdict_table(results)),
                Block::Figures(summary_charts(results)),
            ],
        },
        Section {
            id: "table".into(),
            title: "Results table".into(),
            blocks: vec![
                Block::Table(report_table(results)),
                Block::Note(format!("truth: estimate vertices against the exact loaded outer surface; walls: every true lug-wall vertex to the estimate (what a one-sided distance cannot see: a wall the estimate smooths over); measured: against the measured outside after ICP; contact area: the estimate's real contact (its top faces at or beyond {}, with the compression the obstacle gave them taken back), with the holes in the estimate inside its outline filled from their rims, against truth.json's net contact area; the measured contact alone and the 2 mm band (the paper's), estimate against the true surface in the same band, are in each cell's title.", results.contact_plane())),
            ],
        },
    ];
    let m = &results.map;
    sections.push(Section {
        id: "map".into(),
        title: "Reference scan and thickness map".into(),
        blocks: vec![
            Block::Facts(vec![
                (
                    "reference scan".into(),
                    format!(
                        "inner {} triangles, outer {} triangles, {} tags",
                        m.reference_inner_faces, m.reference_outer_faces, m.tags
                    ),
                ),
                (
                    "wheel frame".into(),
                    format!("from the tags, RMS {:.3} mm off the fitted circle", m.frame_rms_mm),
                ),
                (
                    "map".into(),
                    format!(
                        "{} × {} nodes at {:.3} × {:.3} mm, circumference {:.1} mm; {} filled, {} cut beyond the beads",
                        m.n_u, m.n_v, m.du_mm, m.dv_mm, m.circumference_mm, m.filled, m.cut
                    ),
                ),
                (
                    "thickness".into(),
                    format!(
                        "{:.2} … {:.2} mm, mean {:.2} mm",
                        m.thickness_min_mm, m.thickness_max_mm, m.thickness_mean_mm
                    ),
                ),
                (
                    "denoise".into(),
                    m.denoise.map_or_else(
                        || "kept in the map (baked with --denoise off)".to_string(),
                        |d| d.to_string(),
                    ),
                ),
            ]),
            Block::Figures(vec![
                Figure::png(
                    m.preview_png.clone(),
                    "The baked tread thickness map: u round the tyre from tag 0, v across it; the chevron lugs are the bright bands.",
                )
                .linked("map.png")
                .wide(),
            ]),
            Block::Note("The map itself is `map.tif` (32-bit float thickness and the cell status, the chart in its metadata: `treadmap info map.tif`).".into()),
        ],
    });
    for s in &results.scenarios {
        sections.push(scenario_section(s, results.contact_plane()));
    }
    sections.push(section_2d(results));
    sections.push(timing_section(results));
    sections.push(Section {
        id: "settings".into(),
        title: "Settings".into(),
        blocks: vec![
            Block::Facts(results.settings.clone()),
            Block::Code(command.to_string()),
        ],
    });
    Page {
        title: "treadmap demo: the deformed tread of a loaded tyre from inside".into(),
        subtitle: Some(format!(
            "{} scenarios × {} methods in {:.1} s on {} threads · treadmap {}",
            results.scenarios.len(),
            methods_run(results).len(),
            results.total_seconds,
            results.threads,
            results.tool_version
        )),
        sections,
        footer: Some(format!(
            "Made by `{command}`. Self-contained: open it anywhere, it loads nothing. Numbers: `results.json` beside it; the table as text: `table.txt`."
        )),
    }
}
