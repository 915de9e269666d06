//! `treadmap bake`: a reference scan (inner and outer surface, tags) → a tread thickness map
//! (`.tif`, with the chart in its metadata) and a colour-mapped preview (`.png`).

use super::{number, positive};
use crate::inputs::{read_scan_mm, read_tags_mm};
use crate::paths::ensure_not_input;
use anyhow::{Result, anyhow, bail};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::time::Instant;
use treadmap::TagSet;
use treadmap::bake::{
    BakeError, BakeInput, BakeInputRole, BakeParams, MAX_STORED_SURFACE_SMOOTHING_MM, SourceFile,
    bake,
};
use treadmap::chart::NormalMode;
use treadmap::units::LengthUnit;

/// Largest node spacing accepted (mm): coarser grids no longer describe a tread.
const MAX_SPACING_MM: f64 = 50.0;
/// Largest neutral offset accepted (mm): deeper than any carcass.
const MAX_NEUTRAL_OFFSET_MM: f64 = 50.0;

#[derive(Clone, Copy, ValueEnum)]
enum Normals {
    /// 3D normal of the node grid (t_u × t_v).
    Grid,
    /// Normal of the section curve in its meridian plane (the paper's).
    InPlane,
}

#[derive(Args)]
pub struct BakeArgs {
    /// Reference inner surface (mesh or dense cloud: PLY, OBJ, STL, XYZ/CSV), mm.
    #[arg(long)]
    inner: PathBuf,
    /// Reference outer surface (mesh), mm.
    #[arg(long)]
    outer: PathBuf,
    /// Tag centres on the inner centreline (`id,x,y,z` CSV), mm.
    #[arg(long)]
    tags: PathBuf,
    /// Output map (.tif).
    #[arg(long)]
    out: PathBuf,
    /// Node spacing along u (mm); rounded so that whole columns fit the circumference.
    #[arg(long, default_value_t = 1.0, value_parser = spacing)]
    du: f64,
    /// Node spacing along v (mm).
    #[arg(long, default_value_t = 1.0, value_parser = spacing)]
    dv: f64,
    /// Measure arc lengths on the surface this far (mm) outside the inner surface (the
    /// carcass' neutral surface), where bending does not stretch it.
    #[arg(long, default_value_t = 0.0, value_parser = neutral_offset)]
    neutral_offset: f64,
    /// Node normals.
    #[arg(long, value_enum, default_value_t = Normals::Grid)]
    normals: Normals,
    /// Longest thickness taken as a hit (mm); default 0.3 × the centreline radius.
    #[arg(long, value_parser = positive)]
    max_thickness: Option<f64>,
    /// Smoothing length of the section fits (mm); default: from the scan's noise (1 mm for a
    /// clean mesh, 70 × the first fit's median residual up to 8 mm for a scan).
    #[arg(long, value_parser = spacing)]
    smoothing: Option<f64>,
    /// Radius (mm) of the robust local fits that take the scan's noise out of the map
    /// (default 3), or `off` to keep every thickness as the rays measured it. The noise is
    /// estimated from the map itself; the fits stop at lug edges and walls, and a clean scan
    /// is left as it is.
    #[arg(long, value_parser = parse_denoise)]
    denoise: Option<Denoise>,
    /// Preview picture (default: the map's name with .png).
    #[arg(long)]
    preview: Option<PathBuf>,
    /// Do not write the preview.
    #[arg(long, conflicts_with = "preview")]
    no_preview: bool,
    /// Units of all three inputs (m, cm, mm, in); they are scaled to mm.
    #[arg(long, value_parser = |s: &str| s.parse::<LengthUnit>())]
    units: Option<LengthUnit>,
}

fn spacing(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 && v <= MAX_SPACING_MM {
        Ok(v)
    } else {
        Err(format!("must be above 0 and at most {MAX_SPACING_MM} mm"))
    }
}

fn neutral_offset(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if (0.0..=MAX_NEUTRAL_OFFSET_MM).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be between 0 and {MAX_NEUTRAL_OFFSET_MM} mm"))
    }
}

/// Validated settings: everything checked before any file is read.
struct BakeConfig {
    params: BakeParams,
    preview: Option<PathBuf>,
}

fn validate(args: &BakeArgs) -> Result<BakeConfig> {
    if !treadmap_io::map::is_map_path(&args.out) {
        bail!(
            "{}: a map is written as TIFF: name it .tif (OpenEXR is not supported)",
            args.out.display()
        );
    }
    let inputs = [
        args.inner.as_path(),
        args.outer.as_path(),
        args.tags.as_path(),
    ];
    ensure_not_input(&args.out, &inputs)?;
    let preview = if args.no_preview {
        None
    } else {
        Some(
            args.preview
                .clone()
                .unwrap_or_else(|| args.out.with_extension("png")),
        )
    };
    if let Some(p) = &preview {
        ensure_not_input(p, &inputs)?;
        if p == &args.out {
            bail!("{}: the preview would overwrite the map", p.display());
        }
    }
    let mut params = BakeParams::default();
    params.chart.du = args.du;
    params.chart.dv = args.dv;
    params.chart.neutral_offset_mm = args.neutral_offset;
    params.chart.normal_mode = match args.normals {
        Normals::Grid => NormalMode::Grid,
        Normals::InPlane => NormalMode::InPlane,
    };
    if let Some(s) = args.smoothing {
        params.chart.section.smoothing_mm = s;
        params.noise_adaptive_smoothing = false;
    }
    params.max_thickness_mm = args.max_thickness;
    match args.denoise {
        Some(Denoise::Off) => params.denoise_radius_mm = None,
        Some(Denoise::Radius(r)) => params.denoise_radius_mm = Some(r),
        None => {}
    }
    Ok(BakeConfig { params, preview })
}

#[derive(Clone, Copy, Debug)]
enum Denoise {
    Off,
    Radius(f64),
}

fn parse_denoise(s: &str) -> Result<Denoise, String> {
    if s.eq_ignore_ascii_case("off") {
        return Ok(Denoise::Off);
    }
    match s.parse::<f64>() {
        Ok(r) if r.is_finite() && (MIN_DENOISE_RADIUS_MM..=MAX_DENOISE_RADIUS_MM).contains(&r) => {
            Ok(Denoise::Radius(r))
        }
        _ => Err(format!(
            "expected `off` or a radius of {MIN_DENOISE_RADIUS_MM}–{MAX_DENOISE_RADIUS_MM} mm, got `{s}`"
        )),
    }
}

/// A fit needs a dozen nodes of the 1 mm grid; beyond 20 mm it would reach across lugs.
const MIN_DENOISE_RADIUS_MM: f64 = 1.5;
const MAX_DENOISE_RADIUS_MM: f64 = 20.0;

fn source(role: &str, path: &Path) -> Result<SourceFile> {
    let digest = treadmap_io::map::sha256_file(path)
        .map_err(|e| anyhow!("{}: cannot read: {e}", path.display()))?;
    Ok(SourceFile {
        role: role.into(),
        name: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        sha256: digest.sha256,
        bytes: digest.bytes,
    })
}

pub fn run(args: BakeArgs) -> Result<()> {
    let config = validate(&args)?;
    let start = Instant::now();
    let inner = read_scan_mm(&args.inner, args.units)?;
    let outer = read_scan_mm(&args.outer, args.units)?;
    let tags: TagSet = read_tags_mm(&args.tags, args.units)?;
    let read_time = start.elapsed();
    let result = bake(
        BakeInput {
            inner: &inner,
            outer: &outer,
            tags: &tags,
        },
        &config.params,
    )
    .map_err(|e: BakeError| {
        let file = match e.role() {
            BakeInputRole::Inner => &args.inner,
            BakeInputRole::Outer => &args.outer,
            BakeInputRole::Tags => &args.tags,
        };
        anyhow!("{}: {e}", file.display())
    })?;
    let bake_time = start.elapsed() - read_time;
    let mut map = result.map;
    map.info.sources = vec![
        source("inner", &args.inner)?,
        source("outer", &args.outer)?,
        source("tags", &args.tags)?,
    ];
    treadmap_io::map::write_map(&args.out, &map)?;
    if let Some(preview) = &config.preview {
        let name = args
            .out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        treadmap_io::map::write_map_preview(preview, &map, &name)?;
    }
    let g = map.info.grid;
    let s = map.info.stats;
    let rejected = result.frame.rejected_ids();
    println!(
        "wrote {}: {} × {} nodes (du {:.4} mm, dv {} mm), circumference {:.2} mm, v {:.0} … {:.0} mm",
        args.out.display(),
        g.n_u,
        g.n_v,
        g.du,
        g.dv,
        g.circumference,
        g.v_range().0,
        g.v_range().1
    );
    println!(
        "  frame: centreline radius {:.2} mm, tag RMS {:.3} mm, {} tags used{}; section smoothing {:.1} mm",
        result.frame.centreline_radius,
        result.frame.rms_mm,
        result.frame.used_tags().count(),
        if rejected.is_empty() {
            String::new()
        } else {
            format!(", rejected (off the circle): {rejected:?}")
        },
        map.info.smoothing_mm
    );
    println!(
        "  thickness {:.2} … {:.2} mm (mean {:.2}); {} measured, {} filled, {} cut beyond the beads",
        s.min_mm, s.max_mm, s.mean_mm, s.measured, s.filled, s.cut
    );
    if let Some(denoise) = &map.info.denoise {
        println!("  {denoise}");
    }
    if let Some(offsets) = &result.scan_surface {
        println!(
            "  thickness measured from the scan's surface, which the smoothed chart's nodes miss by up to {:.2} mm (RMS {:.3} mm)",
            offsets.max_abs_mm, offsets.rms_mm
        );
    }
    if let Some(offsets) = &result.stored_surface {
        println!(
            "  reference surface for the shell method fitted at {MAX_STORED_SURFACE_SMOOTHING_MM} mm section smoothing: {:.2} mm at most off the chart's nodes (RMS {:.3} mm)",
            offsets.max_abs_mm, offsets.rms_mm
        );
    }
    if let Some(preview) = &config.preview {
        println!("  preview {}", preview.display());
    }
    println!(
        "  read {:.2} s, bake {:.2} s",
        read_time.as_secs_f64(),
        bake_time.as_secs_f64()
    );
    Ok(())
}
