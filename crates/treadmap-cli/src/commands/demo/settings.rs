//! What the demo runs and with which settings: one place, so that the report can list them.

use treadmap::contact::DEFAULT_TOLERANCE_MM;
use treadmap_synth::generate::SynthOptions;
use treadmap_synth::scenario::Scenario;

/// The paper's load cases (Kabutz & Els): unloaded, a point load, a centred and an offset
/// longitudinal cleat, a lateral cleat, and the flat plate in 10 mm steps to 40 mm.
pub const PAPER_SCENARIOS: &str =
    "none,point:20,long-cleat:30,long-cleat:30:60,lat-cleat:30,plate:10,plate:20,plate:30,plate:40";

/// SPEC §7 targets, against the exact loaded outer surface.
pub mod targets {
    /// Estimate vertices within [`WITHIN_MM`] of the truth, in every scenario.
    pub const FRACTION_WITHIN: f64 = 0.99;
    pub const WITHIN_MM: f64 = 2.5;
    pub const MAP_RMS_MM: f64 = 0.8;
    pub const SHELL_RMS_MM: f64 = 0.6;
    /// Largest distance from the true lug walls to a shell estimate (two-sided error).
    pub const SHELL_WALL_COVERAGE_MM: f64 = 3.0;
    /// Net contact area within this share of the truth, plates of 20–40 mm.
    pub const CONTACT_AREA: f64 = 0.05;
    pub const CONTACT_MIN_DEFLECTION_MM: f64 = 20.0;
    /// 2D section method: mean |error|.
    pub const SECTION_MEAN_MM: f64 = 0.3;
}

/// Settings of one demo run.
#[derive(Clone, Debug)]
pub struct DemoSettings {
    pub seed: u64,
    pub scenarios: Vec<Scenario>,
    pub synth: SynthOptions,
    /// Coarse settings for tests (the report says so).
    pub quick: bool,
    /// Each loaded case's estimates stand on its obstacle (`apply --obstacle`).
    pub obstacle: bool,
    /// `compare --max-dist` against the measured outside (mm), as the command's default.
    pub measured_max_distance_mm: f64,
    /// Against the truth nothing is excluded for being far: the tags placed the estimate, and
    /// a far point is an error to count, not a stray to drop.
    pub truth_max_distance_mm: f64,
    /// Coverage (truth vertices to the estimate) counts truth vertices at most this far
    /// from the estimate: farther ones lie beside the estimate's view (the truth mesh covers
    /// more of the tyre than the camera's cloud), not under a smoothed-over lug wall, whose
    /// error is bounded by the wall's width.
    pub coverage_max_distance_mm: f64,
    /// ICP on at most this many estimate points (spread evenly); every point is measured.
    pub icp_max_points: usize,
    /// Half-range (mm) of every heat map and histogram, the same for all so that they compare.
    pub colour_half_range_mm: f64,
    pub histogram_bins: usize,
    /// The contact's tolerance band (mm; the paper's 2 mm).
    pub contact_tolerance_mm: f64,
    /// Resolution of the rendered ink print (dots per inch).
    pub print_dpi: f64,
    /// 2D section: the SUV meridian pressed this far (mm), nodes every `section_spacing_mm`,
    /// arc lengths on the inner liner (the paper) and on a line this far outside it.
    pub section_deflection_mm: f64,
    pub section_spacing_mm: f64,
    pub section_neutral_offset_mm: f64,
}

/// Points of each inner cloud in the demo: a third of the camera's 300 000, which keeps the
/// whole demo under a minute on two cores and still samples every 1 mm node several times.
const DEMO_INNER_POINTS: usize = 100_000;
/// Reference and truth meshes (mm): the default 1.5 mm resolves the lug walls; the demo
/// keeps it.
const DEMO_REFERENCE_EDGE_MM: f64 = 1.5;
/// ICP points: 8 000 spread over the view fix six degrees of freedom far below the noise
/// (the distances are then measured at every vertex).
const DEMO_ICP_POINTS: usize = 8_000;
/// Quick (test) runs: the synth's coarse meshes and clouds.
const QUICK_ICP_POINTS: usize = 5_000;

impl DemoSettings {
    pub fn new(scenarios: Vec<Scenario>, seed: u64, quick: bool, obstacle: bool) -> DemoSettings {
        let synth = if quick {
            SynthOptions::coarse()
        } else {
            let mut o = SynthOptions::default();
            o.reference.edge_mm = DEMO_REFERENCE_EDGE_MM;
            o.case.measurement.inner_points = DEMO_INNER_POINTS;
            o
        };
        DemoSettings {
            seed,
            scenarios,
            synth,
            quick,
            obstacle,
            measured_max_distance_mm: 10.0,
            truth_max_distance_mm: 50.0,
            coverage_max_distance_mm: 10.0,
            icp_max_points: if quick {
                QUICK_ICP_POINTS
            } else {
                DEMO_ICP_POINTS
            },
            colour_half_range_mm: targets::WITHIN_MM,
            histogram_bins: 100,
            contact_tolerance_mm: DEFAULT_TOLERANCE_MM,
            print_dpi: 50.0,
            section_deflection_mm: 20.0,
            section_spacing_mm: 1.0,
            section_neutral_offset_mm: 5.0,
        }
    }

    /// The settings as (name, value) lines for the report.
    pub fn facts(&self) -> Vec<(String, String)> {
        let r = &self.synth.reference;
        let m = &self.synth.case.measurement;
        let list: Vec<String> = self.scenarios.iter().map(|s| s.to_string()).collect();
        vec![
            (
                "tyre".into(),
                "agri: 280/70R16 agricultural, chevron lugs 30 mm".into(),
            ),
            ("scenarios".into(), list.join(", ")),
            ("seed".into(), self.seed.to_string()),
            (
                "resolution".into(),
                if self.quick {
                    "quick (test) settings: the synth's coarse meshes, clouds and shell".into()
                } else {
                    "demo settings (below); `treadmap synth` defaults otherwise".into()
                },
            ),
            (
                "reference scan".into(),
                format!(
                    "meshes at {} mm edges, noise {} mm, tag noise {} mm",
                    r.edge_mm, r.noise_mm, r.tag_noise_mm
                ),
            ),
            (
                "inner cloud".into(),
                format!(
                    "{} points over ±{}° of the contact, noise {} mm, {} % outliers, {} holes; tag noise {} mm",
                    m.inner_points,
                    m.fov_half_angle_deg,
                    m.inner_noise_mm,
                    100.0 * m.outlier_fraction,
                    m.holes,
                    m.tag_noise_mm
                ),
            ),
            (
                "measured outside".into(),
                format!(
                    "{} mm edges, noise {} mm, hidden within {} mm of the obstacle, {} poorly reconstructed patches",
                    m.outer_edge_mm, m.outer_noise_mm, m.occlusion_clearance_mm, m.poor_patches
                ),
            ),
            (
                "truth surface".into(),
                format!("{} mm edges", m.truth_edge_mm),
            ),
            (
                "obstacle".into(),
                if self.obstacle {
                    "each loaded case's estimates stand on its obstacle, as a rig gives it to `apply --obstacle` (a plate as its plane, a cleat or indenter as `obstacle.ply`): the tread stops at it and the shell's pressed lug walls bulge".into()
                } else {
                    "none given (`--no-obstacle`): the estimates pass through what the tyre stands on, as the map has the tread".into()
                },
            ),
            (
                "against the measured outside".into(),
                format!(
                    "point-to-plane ICP (Tukey, trimmed 0.95) on {} points, then signed distances of every vertex; max distance {} mm",
                    self.icp_max_points, self.measured_max_distance_mm
                ),
            ),
            (
                "against the truth".into(),
                format!(
                    "no alignment; signed distance from the true loaded surface (positive outside), max {} mm; coverage: every truth vertex within {} mm to the estimate (farther ones are beside the camera's view)",
                    self.truth_max_distance_mm, self.coverage_max_distance_mm
                ),
            ),
            (
                "contact".into(),
                format!(
                    "{}; {} mm band and the real-contact band (2σ); print rendered from the true contact at {} dpi",
                    if self.obstacle {
                        "the plate's plane (the estimate's pressed nodes lie in it), their compression taken back"
                    } else {
                        "plane found in the estimate"
                    },
                    self.contact_tolerance_mm,
                    self.print_dpi
                ),
            ),
            (
                "2D section".into(),
                format!(
                    "SUV meridian pressed {} mm, nodes every {} mm; arc length on the liner and {} mm outside it",
                    self.section_deflection_mm,
                    self.section_spacing_mm,
                    self.section_neutral_offset_mm
                ),
            ),
            (
                "pictures".into(),
                format!(
                    "heat maps and histograms over ±{} mm",
                    self.colour_half_range_mm
                ),
            ),
        ]
    }
}
