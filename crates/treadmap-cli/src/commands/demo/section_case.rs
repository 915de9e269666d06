//! The 2D case: the paper's proof of concept on a tyre cross-section. An SUV meridian section
//! pressed flat by a bending model that is not the method's assumption; baked, applied and
//! compared twice — arc length on the inner liner (the paper) and on a neutral line outside it.

use super::settings::DemoSettings;
use crate::commands::section::section_figure;
use anyhow::{Context, Result, anyhow};
use nalgebra::{Point2, Rotation2, Vector2};
use std::path::Path;
use treadmap::section::synthetic::{self, MeridianSpec, Sampling};
use treadmap::section::{
    self, ApplyOptions, BakeOptions, ErrorStats, LengthChange, NodeSpacing, Prediction, Profile,
};
use treadmap_io::plot::{SectionFigure, write_section_figure};

/// Sampling of the synthetic curves (mm along the neutral line): a flat-bed scan traced
/// finely, denser on the outer curve, whose lug corners matter.
const SAMPLING: Sampling = Sampling {
    inner_step: 0.5,
    outer_step: 0.1,
};
/// The deformed section sits in its own frame (a scan placed anyhow on the scanner bed).
const DEFORMED_TURN_RAD: f64 = 0.3;
const DEFORMED_SHIFT_MM: [f64; 2] = [40.0, -250.0];

/// One variant's figures.
#[derive(Clone, Debug)]
pub struct SectionVariant {
    pub neutral_offset_mm: f64,
    pub stats: ErrorStats,
    /// Measured outer points to the predicted polyline (what coarse nodes lose at corners).
    pub coverage_max_mm: Option<f64>,
    pub inner_length: LengthChange,
}

#[derive(Clone, Debug)]
pub struct SectionRun {
    pub deflection_mm: f64,
    pub spacing_mm: f64,
    pub variants: Vec<SectionVariant>,
    /// The figure of the last variant (neutral line), as SVG text.
    pub figure_svg: String,
    pub files: Vec<String>,
}

/// Runs the 2D case and writes its curves, profile, prediction and figure into `dir`.
pub fn run(settings: &DemoSettings, dir: &Path) -> Result<SectionRun> {
    let frame = (
        Rotation2::new(DEFORMED_TURN_RAD),
        Vector2::new(DEFORMED_SHIFT_MM[0], DEFORMED_SHIFT_MM[1]),
    );
    let pair = synthetic::meridian_pair(
        &MeridianSpec::suv(settings.section_deflection_mm),
        SAMPLING,
        frame,
    )
    .context("synthetic section")?;
    let mut variants = Vec::new();
    let mut last = None;
    for offset in [0.0, settings.section_neutral_offset_mm] {
        let baked = section::bake(
            &pair.reference.inner,
            &pair.reference.outer,
            &BakeOptions {
                spacing: NodeSpacing::uniform(settings.section_spacing_mm),
                neutral_offset: offset,
                ..BakeOptions::at(pair.reference.origin)
            },
        )
        .map_err(|e| anyhow!("section bake: {e}"))?;
        let prediction = section::apply(
            &baked.profile,
            &pair.deformed.inner,
            &ApplyOptions::at(pair.deformed.origin),
        )
        .map_err(|e| anyhow!("section apply: {e}"))?;
        let comparison = section::compare(&prediction, &pair.deformed.outer)
            .map_err(|e| anyhow!("section compare: {e}"))?;
        let lengths = section::inner_lengths(&baked.profile, &prediction);
        variants.push(SectionVariant {
            neutral_offset_mm: offset,
            stats: comparison.stats,
            coverage_max_mm: comparison.coverage.map(|c| c.max_abs_mm),
            inner_length: lengths.total,
        });
        last = Some((baked.profile, prediction, comparison));
    }
    let (profile, prediction, comparison) = last.context("no section variant ran")?;

    let write_curve = |name: &str, curve: &treadmap::Curve2| -> Result<String> {
        treadmap_io::write_curve(&dir.join(name), curve)?;
        Ok(name.to_string())
    };
    let mut files = vec![
        write_curve("reference_inner.csv", &pair.reference.inner)?,
        write_curve("reference_outer.csv", &pair.reference.outer)?,
        write_curve("loaded_inner.csv", &pair.deformed.inner)?,
        write_curve("loaded_outer.csv", &pair.deformed.outer)?,
    ];
    treadmap_io::write_profile(&dir.join("profile.csv"), &profile)?;
    let points: Vec<(f64, Point2<f64>)> = prediction.outer_points().collect();
    treadmap_io::write_prediction(&dir.join("predicted.csv"), &points)?;
    files.extend(["profile.csv".to_string(), "predicted.csv".to_string()]);
    let figure = figure(
        &profile,
        &prediction,
        &comparison,
        &pair.deformed.inner,
        &pair.deformed.outer,
        settings,
    );
    let figure_path = dir.join("figure.svg");
    write_section_figure(&figure_path, &figure)
        .map_err(|e| anyhow!("{}: {e}", figure_path.display()))?;
    files.push("figure.svg".into());
    let figure_svg = std::fs::read_to_string(&figure_path)
        .with_context(|| format!("{}: cannot read back", figure_path.display()))?;
    Ok(SectionRun {
        deflection_mm: settings.section_deflection_mm,
        spacing_mm: settings.section_spacing_mm,
        variants,
        figure_svg,
        files,
    })
}

fn figure(
    profile: &Profile,
    prediction: &Prediction,
    comparison: &section::Comparison,
    deformed: &treadmap::Curve2,
    measured: &treadmap::Curve2,
    settings: &DemoSettings,
) -> SectionFigure {
    let title = format!(
        "SUV section pressed {} mm, arc length {} mm outside the liner: mean |error| {:.3} mm, max {:.3} mm",
        settings.section_deflection_mm,
        profile.meta.neutral_offset,
        comparison.stats.mean_abs_mm,
        comparison.stats.max_abs_mm
    );
    section_figure(
        title,
        profile,
        prediction,
        Some(comparison),
        deformed,
        Some(measured),
    )
}
