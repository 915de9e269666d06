//! `treadmap synth`: a synthetic tyre, its reference scan and loaded cases with exact truth,
//! in the SPEC §5 layout.

use super::{non_negative, positive};
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use std::time::Instant;
use treadmap_synth::generate::SynthOptions;
use treadmap_synth::scenario::Scenario;
use treadmap_synth::{TyreModel, TyreSpec};

#[derive(Clone, Copy, ValueEnum)]
enum Tyre {
    /// 280/70R16 agricultural tyre with chevron lugs.
    Agri,
    /// 265/70R17 all-terrain tyre with blocks and sipes.
    Suv,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("which_tyre").required(true).args(["tyre", "tyre_spec"])))]
pub struct SynthArgs {
    /// Which built-in tyre.
    #[arg(long, value_enum)]
    tyre: Option<Tyre>,
    /// Any other tyre, described in JSON with the fields of the `reference/tyre.json` that
    /// every run writes (edit a built-in tyre's to start).
    #[arg(long, value_name = "FILE.json")]
    tyre_spec: Option<PathBuf>,
    /// Load cases, comma-separated: none, plate:D, point:D, long-cleat:D[:OFFSET],
    /// lat-cleat:D (D deflection in mm, OFFSET lateral offset in mm).
    #[arg(long, value_parser = parse_scenarios)]
    scenarios: ScenarioList,
    /// Output folder (created if missing; folders of the same names are replaced).
    #[arg(long)]
    out: PathBuf,
    /// Seed of every random choice: the same seed gives byte-identical files.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Start from coarse settings (5 mm meshes, 20 000 inner points, coarser shell) for fast
    /// tests; the options below still apply.
    #[arg(long)]
    coarse: bool,
    /// Target edge length of the reference meshes and of outer_truth.ply (mm); the measured
    /// outside gets a third more.
    #[arg(long, value_parser = positive)]
    resolution: Option<f64>,
    /// Edge length of outer_truth.ply alone (mm; after --resolution): a truth finer than the
    /// reference scan, to score contact footprints against (the default 1.5 mm truth's contact
    /// is 2–9 % short of truth.json's exact area; 0.5 mm is within 2.5 %).
    #[arg(long, value_parser = positive)]
    truth_resolution: Option<f64>,
    /// Points in each inner cloud (before holes).
    #[arg(long)]
    points: Option<usize>,
    /// Noise of the inner cloud along the surface normal (mm).
    #[arg(long, value_parser = non_negative)]
    noise: Option<f64>,
    /// Noise of the reference scan (mm).
    #[arg(long, value_parser = non_negative)]
    reference_noise: Option<f64>,
    /// Noise of the measured outside (mm).
    #[arg(long, value_parser = non_negative)]
    outer_noise: Option<f64>,
    /// Share of inner points that are outliers (0–0.5).
    #[arg(long, value_parser = non_negative)]
    outliers: Option<f64>,
    /// Holes in each inner cloud.
    #[arg(long)]
    holes: Option<usize>,
    /// Camera's view round the tyre either side of the contact (degrees).
    #[arg(long, value_parser = positive)]
    fov: Option<f64>,
    /// Camera's view across the inner surface, as |v| (mm).
    #[arg(long, value_parser = positive)]
    fov_width: Option<f64>,
    /// Noise of the visible tags' centres, per axis (mm).
    #[arg(long, value_parser = non_negative)]
    tag_noise: Option<f64>,
    /// Also write PNG pictures: the reference's tread map and outer surface, and per case the
    /// loaded outside seen from the obstacle with its contact.
    #[arg(long)]
    render: bool,
}

/// A `--scenarios` list (also the demo's).
#[derive(Clone)]
pub(crate) struct ScenarioList(pub(crate) Vec<Scenario>);

pub(crate) fn parse_scenarios(s: &str) -> Result<ScenarioList, String> {
    Scenario::parse_list(s)
        .map(ScenarioList)
        .map_err(|e| e.to_string())
}

/// A tyre described in JSON (see [`TyreSpec`]); unknown fields are refused, so that a
/// misspelt one is not silently left at nothing.
fn read_tyre_spec(path: &std::path::Path) -> Result<TyreSpec> {
    let name = path.display();
    let text = std::fs::read_to_string(path).with_context(|| format!("{name}: cannot read"))?;
    serde_json::from_str(&text).with_context(|| format!("{name}: not a tyre spec"))
}

/// The options the arguments ask for (validated by the library before any work).
fn options(args: &SynthArgs) -> SynthOptions {
    let mut o = if args.coarse {
        SynthOptions::coarse()
    } else {
        SynthOptions::default()
    };
    let m = &mut o.case.measurement;
    if let Some(r) = args.resolution {
        o.reference.edge_mm = r;
        m.truth_edge_mm = r;
        m.outer_edge_mm = r * 4.0 / 3.0;
    }
    if let Some(r) = args.truth_resolution {
        m.truth_edge_mm = r;
    }
    if let Some(p) = args.points {
        m.inner_points = p;
    }
    if let Some(n) = args.noise {
        m.inner_noise_mm = n;
    }
    if let Some(n) = args.reference_noise {
        o.reference.noise_mm = n;
    }
    if let Some(n) = args.outer_noise {
        m.outer_noise_mm = n;
    }
    if let Some(f) = args.outliers {
        m.outlier_fraction = f;
    }
    if let Some(h) = args.holes {
        m.holes = h;
    }
    if let Some(f) = args.fov {
        m.fov_half_angle_deg = f;
    }
    if let Some(w) = args.fov_width {
        m.fov_half_width_mm = Some(w);
    }
    if let Some(t) = args.tag_noise {
        m.tag_noise_mm = t;
    }
    o
}

pub fn run(args: SynthArgs) -> Result<()> {
    let start = Instant::now();
    let (spec, model) = match (&args.tyre_spec, args.tyre) {
        (Some(path), _) => {
            let spec = read_tyre_spec(path)?;
            let model = TyreModel::new(&spec).with_context(|| path.display().to_string())?;
            (spec, model)
        }
        (None, Some(tyre)) => {
            let spec = match tyre {
                Tyre::Agri => TyreSpec::agri(),
                Tyre::Suv => TyreSpec::suv(),
            };
            let model = TyreModel::new(&spec).context("built-in tyre")?;
            (spec, model)
        }
        (None, None) => unreachable!("clap requires --tyre or --tyre-spec"),
    };
    let options = options(&args);
    options.validate()?;
    let summaries = treadmap_synth::write::write_suite(
        &model,
        &args.scenarios.0,
        &options,
        args.seed,
        &args.out,
        args.render,
        |summary| eprintln!("  {}: {}", summary.folder, summary.description),
    )?;
    let files: usize = summaries.iter().map(|s| s.files.len()).sum();
    println!(
        "wrote {}: {} ({}), reference and {} case{}, {files} files in {:.1} s",
        args.out.display(),
        spec.name,
        spec.designation,
        args.scenarios.0.len(),
        if args.scenarios.0.len() == 1 { "" } else { "s" },
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
