//! `treadmap demo`: the whole method on a synthetic tyre, in-process, from nothing — the
//! agri tyre scanned and baked, loaded in the paper's cases, measured from inside, estimated
//! with all three methods, validated against the truth and a measured outside, its contact
//! patch found — with one table on the terminal and a self-contained HTML report.

mod estimate;
mod evaluate;
mod page;
mod results;
mod section_case;
mod settings;
mod staging;
mod table;
mod timing;
mod verdict;

use crate::commands::synth::{ScenarioList, parse_scenarios};
use anyhow::{Context, Result, anyhow};
use clap::Args;
use indicatif::ProgressBar;
use results::{
    CaseTruth, DemoMethod, DemoResults, EstimateSummary, MapSummary, MethodResult, ScenarioResult,
    SectionResult, SectionTurnResult, TruthContactResult,
};
use settings::{DemoSettings, PAPER_SCENARIOS};
use staging::Staging;
use std::path::{Path, PathBuf};
use std::time::Instant;
use timing::{Stage, StageTimes};
use treadmap::TriangleMesh;
use treadmap::apply::Obstacle;
use treadmap::bake::{BakeInput, BakeParams, bake};
use treadmap::{ScalarField, ScalarType};
use treadmap_io::image::encode_png;
use treadmap_io::{PlyEncoding, WriteOptions};
use treadmap_synth::generate::{Case, generate_case, generate_reference};
use treadmap_synth::scenario::Scenario;
use treadmap_synth::{TyreModel, TyreSpec};

#[derive(Args)]
pub struct DemoArgs {
    /// Output folder (created if missing; what an earlier demo wrote there is replaced).
    #[arg(long, default_value = "treadmap-demo")]
    out: PathBuf,
    /// Load cases, comma-separated (none, plate:D, point:D, long-cleat:D[:OFFSET],
    /// lat-cleat:D); default: the paper's nine.
    #[arg(long, value_parser = parse_scenarios)]
    scenarios: Option<ScenarioList>,
    /// Seed of the synthetic tyre's every random choice.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Coarse meshes and clouds for tests: seconds instead of a minute, and accuracy figures
    /// that are not the demo's (the report says so).
    #[arg(long)]
    quick: bool,
    /// No progress bar and no table: only the line naming the report.
    #[arg(long)]
    quiet: bool,
    /// Estimate without the loaded cases' obstacles: by default each case's estimates stand
    /// on its plate or cleat, as a rig that knows it gives it to `apply --obstacle`.
    #[arg(long)]
    no_obstacle: bool,
}

/// The estimate's frame is the camera's: the distance PLYs keep it.
const DISTANCE_FIELD_MEASURED: &str = "distance_measured_mm";

/// A progress bar on the terminal; nothing when quiet or not a terminal.
fn progress(steps: u64, quiet: bool) -> ProgressBar {
    if quiet {
        ProgressBar::hidden()
    } else {
        super::progress_bar(steps)
    }
}

fn command_line(args: &DemoArgs) -> String {
    let mut line = format!("treadmap demo --out {}", args.out.display());
    if let Some(list) = &args.scenarios {
        let items: Vec<String> = list.0.iter().map(|s| s.to_string()).collect();
        line += &format!(" --scenarios {}", items.join(","));
    }
    if args.seed != 1 {
        line += &format!(" --seed {}", args.seed);
    }
    if args.quick {
        line += " --quick";
    }
    if args.no_obstacle {
        line += " --no-obstacle";
    }
    line
}

pub fn run(args: DemoArgs) -> Result<()> {
    let start = Instant::now();
    let scenarios = match &args.scenarios {
        Some(list) => list.0.clone(),
        None => Scenario::parse_list(PAPER_SCENARIOS).context("the paper's scenarios")?,
    };
    let settings = DemoSettings::new(scenarios, args.seed, args.quick, !args.no_obstacle);
    settings.synth.validate()?;
    let staging = Staging::new(&args.out)?;
    let methods = DemoMethod::ALL;
    let steps = 4 + settings.scenarios.len() as u64 * (1 + methods.len() as u64);
    let bar = progress(steps, args.quiet);
    let mut times = StageTimes::default();

    // The tyre: reference scan and every loaded case, all at once.
    bar.set_message("synthesising the tyre, its reference scan and the loaded cases");
    let model = TyreModel::new(&TyreSpec::agri()).context("built-in tyre")?;
    let (reference, cases) = times.time(Stage::Synth, || {
        rayon::join(
            || generate_reference(&model, &settings.synth.reference, settings.seed),
            || {
                use rayon::prelude::*;
                settings
                    .scenarios
                    .par_iter()
                    .map(|s| generate_case(&model, s, &settings.synth, settings.seed))
                    .collect::<Result<Vec<Case>, _>>()
            },
        )
    });
    let (reference, cases) = (reference?, cases?);
    bar.inc(1);

    bar.set_message("baking the thickness map");
    let baked = times
        .time(Stage::Bake, || {
            bake(
                BakeInput {
                    inner: &reference.inner,
                    outer: &reference.outer,
                    tags: &reference.tags,
                },
                &BakeParams::default(),
            )
        })
        .map_err(|e| anyhow!("bake of the synthetic reference: {e}"))?;
    let preview = times.time(Stage::Pictures, || {
        treadmap_io::map::render_map_preview(&baked.map, "map.tif").map(|p| encode_png(&p))
    })?;
    times.time(Stage::Writing, || -> Result<()> {
        treadmap_io::map::write_map(&staging.path("map.tif"), &baked.map)?;
        treadmap_io::write_bytes_atomically(&staging.path("map.png"), &preview)?;
        Ok(())
    })?;
    let map_summary = map_summary(&baked, &reference, preview);
    bar.inc(1);

    let mut estimator = times.time(Stage::Apply, || {
        estimate::Estimators::new(&baked.map, &reference.outer, &methods)
    })?;
    // A failed fit is a result like a failed estimate: the meridian sections are used, and
    // the settings say why.
    let section_turn: Result<SectionTurnResult, String> = match estimate::turn_fit_case(&cases) {
        Some(case) => {
            bar.set_message(format!(
                "fitting the section turn to {}'s measured outside",
                case.scenario
            ));
            times
                .time(Stage::Apply, || -> Result<_> {
                    let obstacle = given_obstacle(case, &settings)?;
                    estimator.fit_section_turn(case, obstacle.as_ref(), &settings)
                })
                .map(|fit| SectionTurnResult {
                    scenario: case.scenario.to_string(),
                    fit,
                })
                .map_err(|e| format!("{e:#}"))
        }
        None => Err("no loaded case to fit it on".into()),
    };
    let mut scenario_results = Vec::new();
    for case in cases {
        let result = run_case(&case, &mut estimator, &settings, &staging, &bar, &mut times)?;
        scenario_results.push(result);
    }

    bar.set_message("the 2D section");
    let section_dir = staging.folder("section")?;
    let section = times.time(Stage::Section, || {
        section_case::run(&settings, &section_dir)
    })?;
    bar.inc(1);

    bar.set_message("writing the report");
    let mut facts = settings.facts();
    facts.push((
        "section turn".into(),
        match &section_turn {
            Ok(turn) => turn.describe(),
            Err(why) => format!("0 (the meridian sections): {why}"),
        },
    ));
    let mut results = DemoResults {
        format: "treadmap demo results 1",
        tool_version: env!("CARGO_PKG_VERSION"),
        settings: facts,
        obstacle_given: settings.obstacle,
        section_turn: section_turn.ok(),
        map: map_summary,
        scenarios: scenario_results,
        section: SectionResult::of(section),
        timings: Vec::new(),
        total_seconds: 0.0,
        threads: rayon::current_num_threads(),
    };
    let command = command_line(&args);
    // The report's own writing is timed up to the page; the page cannot hold its own time.
    let writing = Instant::now();
    results.timings = times.rows();
    results.total_seconds = start.elapsed().as_secs_f64();
    let html = treadmap_io::report::render_page(&page::build(&results, &command));
    let json = serde_json::to_string_pretty(&results).context("encoding the results")? + "\n";
    treadmap_io::write_bytes_atomically(&staging.path("report.html"), html.as_bytes())?;
    treadmap_io::write_bytes_atomically(&staging.path("results.json"), json.as_bytes())?;
    let summary = summary_text(&results);
    treadmap_io::write_bytes_atomically(&staging.path("table.txt"), summary.as_bytes())?;
    times.add(Stage::Writing, writing.elapsed());
    staging.finish()?;
    bar.finish_and_clear();

    let report = args.out.join("report.html");
    let failures: usize = results.scenarios.iter().map(|s| s.failures.len()).sum();
    if !args.quiet {
        println!("{summary}");
        let stages: Vec<String> = times
            .rows()
            .iter()
            .map(|t| format!("{} {:.1} s", t.name, t.seconds))
            .collect();
        println!(
            "{:.1} s in all ({}) on {} threads",
            start.elapsed().as_secs_f64(),
            stages.join(", "),
            results.threads
        );
    }
    println!("wrote {}", report.display());
    // A failed estimate is a result of the demo (the table and the report show it and why),
    // not a failure to make the report: say so on stderr, and exit 0.
    if failures > 0 {
        eprintln!(
            "warning: {}: {failures} estimate{} failed (the table and the report say why)",
            report.display(),
            if failures == 1 { "" } else { "s" }
        );
    }
    Ok(())
}

/// The table and the verdicts on SPEC §7's targets, as printed and as `table.txt`.
fn summary_text(results: &DemoResults) -> String {
    let mut text = table::terminal_table(results);
    text.push('\n');
    if let Some(turn) = &results.section_turn {
        text += &format!("section turn {}\n\n", turn.describe());
    }
    for v in verdict::verdicts(results) {
        text += &format!(
            "{} {}: {}\n",
            if v.met { "met   " } else { "missed" },
            v.target,
            v.detail
        );
    }
    text
}

fn map_summary(
    baked: &treadmap::bake::BakeResult,
    reference: &treadmap_synth::Reference,
    preview_png: Vec<u8>,
) -> MapSummary {
    let g = baked.map.info.grid;
    let s = baked.map.info.stats;
    MapSummary {
        n_u: g.n_u,
        n_v: g.n_v,
        du_mm: g.du,
        dv_mm: g.dv,
        circumference_mm: g.circumference,
        thickness_min_mm: s.min_mm,
        thickness_max_mm: s.max_mm,
        thickness_mean_mm: s.mean_mm,
        denoise: baked.map.info.denoise,
        filled: s.filled,
        cut: s.cut,
        frame_rms_mm: baked.frame.rms_mm,
        tags: reference.tags.len(),
        reference_inner_faces: reference.inner.faces.len(),
        reference_outer_faces: reference.outer.faces.len(),
        preview_png,
    }
}

/// The obstacle `case`'s estimates stand on, unless the demo was told to give none.
fn given_obstacle(case: &Case, settings: &DemoSettings) -> Result<Option<Obstacle>> {
    if settings.obstacle {
        estimate::case_obstacle(case)
    } else {
        Ok(None)
    }
}

/// One loaded case: every method's estimate, measured and written.
fn run_case(
    case: &Case,
    estimators: &mut estimate::Estimators,
    settings: &DemoSettings,
    staging: &Staging,
    bar: &ProgressBar,
    times: &mut StageTimes,
) -> Result<ScenarioResult> {
    let name = case.scenario.to_string();
    let folder = case.scenario.folder_name();
    let dir = staging.folder(&folder)?;
    bar.set_message(format!("{name}: the measured and true surfaces"));
    let surfaces = times.time(Stage::CompareTruth, || evaluate::CaseSurfaces::new(case))?;
    let truth_contact = times.time(Stage::Contact, || evaluate::truth_contact(case, settings))?;
    if let Some(tc) = &truth_contact {
        times.time(Stage::Writing, || -> Result<()> {
            treadmap_io::write_bytes_atomically(
                &dir.join("footprint_truth.png"),
                &tc.figures.footprint_png,
            )?;
            treadmap_io::write_bytes_atomically(&dir.join("print_truth.png"), &tc.print_png)?;
            Ok(())
        })?;
    }
    bar.inc(1);
    let obstacle = given_obstacle(case, settings)?;
    let mut methods = Vec::new();
    let mut failures = Vec::new();
    for method in estimators.methods() {
        bar.set_message(format!("{name}: {} estimate", method.name()));
        let started = Instant::now();
        let estimate = times.time(Stage::Apply, || {
            estimators.estimate(method, &case.inner_cloud, &case.tags, obstacle.as_ref())
        });
        let seconds = started.elapsed().as_secs_f64();
        let (mesh, notes) = match estimate {
            Ok(e) => e,
            Err(e) => {
                failures.push((method, format!("{e:#}")));
                bar.inc(1);
                continue;
            }
        };
        bar.set_message(format!(
            "{name}: {} against the truth and the measurement",
            method.name()
        ));
        let evaluation = evaluate::evaluate(
            case,
            &surfaces,
            &mesh,
            method.name(),
            truth_contact.as_ref(),
            settings,
            times,
        );
        let evaluation = match evaluation {
            Ok(e) => e,
            Err(e) => {
                failures.push((method, format!("{e:#}")));
                bar.inc(1);
                continue;
            }
        };
        let files = times.time(Stage::Writing, || {
            write_estimate(
                &dir,
                &folder,
                method,
                &mesh,
                &evaluation,
                settings.colour_half_range_mm,
            )
        })?;
        methods.push(MethodResult::new(
            method,
            EstimateSummary {
                vertices: mesh.vertices.len(),
                faces: mesh.faces.len(),
                notes,
                seconds,
            },
            evaluation,
            files,
        ));
        bar.inc(1);
    }
    Ok(ScenarioResult {
        scenario: name,
        folder,
        truth: CaseTruth::of(&case.truth),
        methods,
        failures,
        truth_contact: truth_contact.map(|tc| TruthContactResult {
            contact: results::ContactResult::of(&tc.figures),
            footprint_png: tc.figures.footprint_png,
            print_png: tc.print_png,
            print_dpi: tc.rendering.dpi,
            print_rotation_deg: tc.rendering.rotation_deg,
            print_mirrored: tc.rendering.mirrored,
        }),
    })
}

/// Writes the estimate with its distances (`estimate_<method>.ply`), its error heat map and
/// footprint; returns the file names relative to the output folder.
fn write_estimate(
    dir: &Path,
    folder: &str,
    method: DemoMethod,
    mesh: &TriangleMesh,
    evaluation: &evaluate::Evaluation,
    half_range: f64,
) -> Result<Vec<String>> {
    let name = method.name();
    let mut annotated =
        crate::commands::compare::with_distances(mesh, &evaluation.truth_samples, half_range);
    let measured: Vec<f64> = match &evaluation.measured {
        Ok(m) => m.distances.clone(),
        Err(_) => vec![f64::NAN; mesh.vertices.len()],
    };
    annotated.vertices.set_field(ScalarField::new(
        DISTANCE_FIELD_MEASURED,
        ScalarType::F32,
        measured,
    ));
    let ply = format!("estimate_{name}.ply");
    let options = WriteOptions {
        ply_encoding: PlyEncoding::BinaryLittleEndian,
        position_type: ScalarType::F32,
        comments: vec![
            format!("treadmap demo: {name} estimate, camera frame, mm"),
            "signed_distance_mm (also scalar_signed_distance_mm, quality): to the exact loaded surface, positive outside; NaN where excluded".into(),
            format!("{DISTANCE_FIELD_MEASURED}: to the measured outside after ICP; NaN where excluded"),
            format!("colours: blue -{half_range} mm, white 0, red +{half_range} mm against the truth, grey excluded"),
        ],
        ..WriteOptions::default()
    };
    treadmap_io::write_scan(&dir.join(&ply), &annotated, &options)?;
    let heat = format!("error_{name}.png");
    treadmap_io::write_bytes_atomically(&dir.join(&heat), &evaluation.heat_map_png)?;
    let mut files = vec![format!("{folder}/{ply}"), format!("{folder}/{heat}")];
    if let Some(Ok(c)) = &evaluation.contact {
        let footprint = format!("footprint_{name}.png");
        treadmap_io::write_bytes_atomically(&dir.join(&footprint), &c.footprint_png)?;
        files.push(format!("{folder}/{footprint}"));
    }
    Ok(files)
}
