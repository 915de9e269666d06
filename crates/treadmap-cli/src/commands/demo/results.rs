//! The demo's results: what the table, the report and `results.json` are made from.

use super::evaluate::{ContactFigures, Evaluation};
use super::section_case::SectionRun;
use super::settings::targets;
use super::timing::StageTime;
use serde::Serialize;
use treadmap::compare::{DistanceStats, Histogram, TurnFit};

/// The estimation methods the demo runs, in the order they are shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DemoMethod {
    /// The baked thickness map along the deformed normals (the paper's method).
    Map,
    /// The reference outer mesh carried in shell coordinates.
    Shell,
    /// One uniform thickness: the baseline the map is measured against.
    Constant,
}

impl DemoMethod {
    pub const ALL: [DemoMethod; 3] = [DemoMethod::Map, DemoMethod::Shell, DemoMethod::Constant];

    pub fn name(self) -> &'static str {
        match self {
            DemoMethod::Map => "map",
            DemoMethod::Shell => "shell",
            DemoMethod::Constant => "constant",
        }
    }

    /// Colour in the charts.
    pub fn colour(self) -> [u8; 3] {
        match self {
            DemoMethod::Map => [31, 119, 180],
            DemoMethod::Shell => [230, 120, 20],
            DemoMethod::Constant => [140, 140, 140],
        }
    }

    /// SPEC §7 RMS target against the truth (mm); the constant baseline has none.
    pub fn rms_target(self) -> Option<f64> {
        match self {
            DemoMethod::Map => Some(targets::MAP_RMS_MM),
            DemoMethod::Shell => Some(targets::SHELL_RMS_MM),
            DemoMethod::Constant => None,
        }
    }

    /// Whether SPEC §7's accuracy targets apply (not to the baseline).
    pub fn has_targets(self) -> bool {
        self != DemoMethod::Constant
    }
}

/// The estimate as apply made it.
#[derive(Clone, Debug, Serialize)]
pub struct EstimateSummary {
    pub vertices: usize,
    pub faces: usize,
    /// What apply reported (nodes, holes, tags used and rejected, registration).
    pub notes: Vec<String>,
    pub seconds: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct MeasuredResult {
    pub icp_rms_mm: f64,
    pub icp_iterations: usize,
    pub icp_converged: bool,
    pub icp_rotation_deg: f64,
    pub icp_translation_mm: f64,
    #[serde(flatten)]
    pub stats: DistanceStats,
}

#[derive(Clone, Debug, Serialize)]
pub struct ContactResult {
    /// The measured real contact (mm²).
    pub real_area_mm2: f64,
    /// Inside its outline, the area without surface (mm²), and the real contact with those
    /// holes filled from their rims (mm²).
    pub unmeasured_area_mm2: f64,
    pub real_area_with_holes_mm2: f64,
    pub real_band_mm: f64,
    pub band_area_mm2: f64,
    pub band_mm: f64,
    pub length_mm: f64,
    pub width_mm: f64,
    /// The true net area over the camera's view (for the truth's own contact: the whole
    /// patch, `truth.json`).
    pub truth_area_mm2: f64,
    /// The whole patch's true net area (`truth.json`).
    pub truth_patch_area_mm2: f64,
    /// The true surface's net area in the same band (mm²).
    pub truth_band_area_mm2: f64,
    /// (real contact with holes filled − truth.json's net area) / truth.json's: the table's
    /// contact figure.
    pub area_error: f64,
    /// (measured real contact − truth.json's net area) / truth.json's.
    pub measured_area_error: f64,
    /// (band − truth's band) / truth's band: the same 2 mm band on both sides.
    pub band_area_error: f64,
    /// (real contact with holes filled − true contact in the camera's view) / the latter.
    pub real_area_error: f64,
    pub print_iou: Option<f64>,
}

impl ContactResult {
    pub fn of(f: &ContactFigures) -> ContactResult {
        ContactResult {
            real_area_mm2: f.real_area_mm2,
            unmeasured_area_mm2: f.unmeasured_area_mm2,
            real_area_with_holes_mm2: f.real_area_with_holes_mm2,
            real_band_mm: f.real_band_mm,
            band_area_mm2: f.band_area_mm2,
            band_mm: f.band_mm,
            length_mm: f.length_mm,
            width_mm: f.width_mm,
            truth_area_mm2: f.truth_area_mm2,
            truth_patch_area_mm2: f.truth_patch_area_mm2,
            truth_band_area_mm2: f.truth_band_area_mm2,
            area_error: f.area_error(),
            measured_area_error: f.measured_area_error(),
            band_area_error: f.band_area_error(),
            real_area_error: f.real_area_error(),
            print_iou: f.print_iou,
        }
    }
}

/// Pictures of one estimate, for the report (not in `results.json`).
#[derive(Clone, Debug, Default)]
pub struct MethodPictures {
    pub heat_map_png: Vec<u8>,
    pub footprint_png: Option<Vec<u8>>,
    pub histogram: Option<Histogram>,
}

#[derive(Clone, Debug, Serialize)]
pub struct MethodResult {
    pub method: DemoMethod,
    pub estimate: EstimateSummary,
    /// Estimate vertices against the exact loaded surface (no alignment).
    pub truth: DistanceStats,
    /// Truth vertices to the estimate: everywhere, and on the lug walls.
    pub coverage: Option<DistanceStats>,
    pub coverage_walls: Option<DistanceStats>,
    /// Against the measured outside after ICP (the paper's validation).
    pub measured: Option<MeasuredResult>,
    pub measured_error: Option<String>,
    pub contact: Option<ContactResult>,
    /// Why the contact patch could not be measured (plates only).
    pub contact_error: Option<String>,
    /// Files written for this estimate, relative to the output folder.
    pub files: Vec<String>,
    #[serde(skip)]
    pub pictures: MethodPictures,
}

impl MethodResult {
    pub fn new(
        method: DemoMethod,
        estimate: EstimateSummary,
        evaluation: Evaluation,
        files: Vec<String>,
    ) -> MethodResult {
        let (measured, measured_error) = match evaluation.measured {
            Ok(m) => (
                Some(MeasuredResult {
                    icp_rms_mm: m.icp.rms_mm,
                    icp_iterations: m.icp.iterations,
                    icp_converged: m.icp.converged,
                    icp_rotation_deg: m.icp.rotation_deg,
                    icp_translation_mm: m.icp.translation_mm,
                    stats: m.stats,
                }),
                None,
            ),
            Err(e) => (None, Some(e)),
        };
        let (contact, contact_error) = match evaluation.contact {
            Some(Ok(c)) => (Some(c), None),
            Some(Err(e)) => (None, Some(e)),
            None => (None, None),
        };
        MethodResult {
            method,
            estimate,
            truth: evaluation.truth,
            coverage: evaluation.coverage.all,
            coverage_walls: evaluation.coverage.walls,
            measured,
            measured_error,
            contact: contact.as_ref().map(ContactResult::of),
            contact_error,
            files,
            pictures: MethodPictures {
                heat_map_png: evaluation.heat_map_png,
                footprint_png: contact.map(|c| c.footprint_png),
                histogram: Some(evaluation.histogram),
            },
        }
    }
}

/// The figures of a case's truth, for the report.
#[derive(Clone, Debug, Serialize)]
pub struct CaseTruth {
    pub deflection_mm: f64,
    pub deflection_reached_mm: f64,
    pub carcass_deflection_mm: f64,
    pub contact_force_n: f64,
    pub contact_area_mm2: f64,
    pub contact_length_mm: f64,
    pub contact_width_mm: f64,
    pub lug_compression_max_mm: f64,
    pub inner_strain_max: f64,
    pub centreline_change: f64,
    pub worst_tag_interval_change: f64,
    pub inner_points: usize,
    pub tags_visible: usize,
}

impl CaseTruth {
    pub fn of(t: &treadmap_synth::truth::Truth) -> CaseTruth {
        CaseTruth {
            deflection_mm: t.deflection_mm,
            deflection_reached_mm: t.deflection_reached_mm,
            carcass_deflection_mm: t.carcass_deflection_mm,
            contact_force_n: t.contact_force_n,
            contact_area_mm2: t.contact.net_area_mm2,
            contact_length_mm: t.contact.length_mm,
            contact_width_mm: t.contact.width_mm,
            lug_compression_max_mm: t.lug_compression.max_mm,
            inner_strain_max: t.inner_strain.max_abs,
            centreline_change: t.inner_arc_length.centreline_change,
            worst_tag_interval_change: t.inner_arc_length.worst_tag_interval_change,
            inner_points: t.inner_cloud.points,
            tags_visible: t.tags_visible.len(),
        }
    }
}

/// The true surface's own contact on the plate (the contact stage measured on the truth).
#[derive(Clone, Debug, Serialize)]
pub struct TruthContactResult {
    #[serde(flatten)]
    pub contact: ContactResult,
    #[serde(skip)]
    pub footprint_png: Vec<u8>,
    #[serde(skip)]
    pub print_png: Vec<u8>,
    pub print_dpi: f64,
    pub print_rotation_deg: f64,
    pub print_mirrored: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct ScenarioResult {
    pub scenario: String,
    pub folder: String,
    pub truth: CaseTruth,
    pub methods: Vec<MethodResult>,
    /// Methods that failed on this case, with the error.
    pub failures: Vec<(DemoMethod, String)>,
    pub truth_contact: Option<TruthContactResult>,
}

impl ScenarioResult {
    pub fn is_plate(&self) -> bool {
        self.scenario.starts_with("plate:")
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct MapSummary {
    pub n_u: usize,
    pub n_v: usize,
    pub du_mm: f64,
    pub dv_mm: f64,
    pub circumference_mm: f64,
    pub thickness_min_mm: f64,
    pub thickness_max_mm: f64,
    pub thickness_mean_mm: f64,
    /// What the bake did about the reference scan's noise.
    pub denoise: Option<treadmap::bake::DenoiseSummary>,
    pub filled: usize,
    pub cut: usize,
    pub frame_rms_mm: f64,
    pub tags: usize,
    pub reference_inner_faces: usize,
    pub reference_outer_faces: usize,
    #[serde(skip)]
    pub preview_png: Vec<u8>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SectionVariantResult {
    pub neutral_offset_mm: f64,
    pub nodes: usize,
    pub mean_abs_mm: f64,
    pub rms_mm: f64,
    pub max_abs_mm: f64,
    pub mean_mm: f64,
    pub coverage_max_mm: Option<f64>,
    pub inner_length_change_percent: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct SectionResult {
    pub deflection_mm: f64,
    pub spacing_mm: f64,
    pub variants: Vec<SectionVariantResult>,
    pub files: Vec<String>,
    #[serde(skip)]
    pub figure_svg: String,
}

impl SectionResult {
    pub fn of(run: SectionRun) -> SectionResult {
        SectionResult {
            deflection_mm: run.deflection_mm,
            spacing_mm: run.spacing_mm,
            variants: run
                .variants
                .iter()
                .map(|v| SectionVariantResult {
                    neutral_offset_mm: v.neutral_offset_mm,
                    nodes: v.stats.n,
                    mean_abs_mm: v.stats.mean_abs_mm,
                    rms_mm: v.stats.rms_mm,
                    max_abs_mm: v.stats.max_abs_mm,
                    mean_mm: v.stats.mean_mm,
                    coverage_max_mm: v.coverage_max_mm,
                    inner_length_change_percent: v.inner_length.change_percent,
                })
                .collect(),
            files: run.files.iter().map(|f| format!("section/{f}")).collect(),
            figure_svg: run.figure_svg,
        }
    }
}

/// The section turn every estimate used, fitted to one loaded case's measured outside.
#[derive(Clone, Debug, Serialize)]
pub struct SectionTurnResult {
    /// The case it was fitted on.
    pub scenario: String,
    #[serde(flatten)]
    pub fit: TurnFit,
}

impl SectionTurnResult {
    /// One line for the table, the report and the settings.
    pub fn describe(&self) -> String {
        let (best, meridian) = (&self.fit.best, &self.fit.meridian);
        if self.fit.decisive {
            format!(
                "{}, fitted to {}'s measured outside with the map method (RMS against it after ICP {:.3} mm, against {:.3} mm with the meridian sections; {} turns tried) and used for every case and method",
                self.fit.section_turn,
                self.scenario,
                best.rms_mm,
                meridian.rms_mm,
                self.fit.trials.len()
            )
        } else {
            format!(
                "0 (the meridian sections): {}'s measured outside did not tell the turns apart (RMS {:.3} mm at the best, {}, against {:.3} mm at 0)",
                self.scenario, best.rms_mm, best.section_turn, meridian.rms_mm
            )
        }
    }
}

/// Everything, as written to `results.json`.
#[derive(Clone, Debug, Serialize)]
pub struct DemoResults {
    pub format: &'static str,
    pub tool_version: &'static str,
    pub settings: Vec<(String, String)>,
    /// Whether each loaded case's estimates stood on its obstacle (`apply --obstacle`).
    pub obstacle_given: bool,
    /// `None` when no case is loaded (the meridian sections are used).
    pub section_turn: Option<SectionTurnResult>,
    pub map: MapSummary,
    pub scenarios: Vec<ScenarioResult>,
    pub section: SectionResult,
    pub timings: Vec<StageTime>,
    pub total_seconds: f64,
    pub threads: usize,
}

impl DemoResults {
    /// The plane the estimates' contact is measured against, in the report's words: the
    /// plate's own when the estimates stood on it (their pressed nodes lie in it), else the
    /// one `contact` finds in the estimate, as a user without the plate would.
    pub fn contact_plane(&self) -> &'static str {
        if self.obstacle_given {
            "the plane of the nodes pressed onto the plate"
        } else {
            "the plane found in the estimate"
        }
    }
}
