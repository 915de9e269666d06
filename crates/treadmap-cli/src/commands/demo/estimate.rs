//! The estimates: `treadmap apply`'s library, one [`Estimator`] per method built once for the
//! map and reused for every case (as a frame loop would), with the section turn fitted once
//! to one loaded case's measured outside (as `apply --fit-section-turn` does). Each loaded
//! case's estimates stand on its obstacle, as a rig that knows its plate or cleat gives it
//! to `apply --obstacle`, unless the demo is told not to.

use super::evaluate::plate_plane;
use super::results::DemoMethod;
use super::settings::{DemoSettings, targets};
use crate::commands::apply::summary_lines;
use anyhow::{Result, anyhow};
use treadmap::apply::{ApplySettings, Estimate, Estimator, Method, Obstacle};
use treadmap::bake::ThicknessMap;
use treadmap::compare::{IcpParams, TurnFit, TurnFitSettings, fit_section_turn};
use treadmap::contact::Plane;
use treadmap::spatial::{MeshSurface, Orientation};
use treadmap::{PointCloud, TagSet, TriangleMesh};
use treadmap_synth::Case;

/// The load case the section turn is fitted on when it is run: a mid load, whose outside is
/// seen beside and past the plate. Otherwise the first loaded case is used.
const TURN_FIT_SCENARIO: &str = "plate:20";

/// The case the tyre's section turn is fitted on, if any is loaded.
pub fn turn_fit_case(cases: &[Case]) -> Option<&Case> {
    cases
        .iter()
        .find(|c| c.scenario.to_string() == TURN_FIT_SCENARIO)
        .or_else(|| cases.iter().find(|c| c.obstacle.is_some()))
}

/// The obstacle `case` stands on, in the camera frame, as the rig would give it: a plate as
/// its plane (`apply --obstacle A,B,C,D`, the fast way in a frame loop), anything else as
/// the mesh `treadmap synth` writes as `obstacle.ply`. `None` unloaded.
pub fn case_obstacle(case: &Case) -> Result<Option<Obstacle>> {
    if let Some(coefficients) = plate_plane(case) {
        let plane = Plane::from_coefficients(coefficients)
            .ok_or_else(|| anyhow!("{}: the plate's plane is degenerate", case.scenario))?;
        return Ok(Some(Obstacle::Plane(plane)));
    }
    Ok(case
        .obstacle_mesh_in_camera()
        .map(|mesh| Obstacle::from_mesh(&mesh)))
}

pub struct Estimators {
    estimators: Vec<(DemoMethod, Estimator)>,
}

/// apply's own method for a demo method, with apply's defaults (the constant baseline takes
/// the map's mean over the tread, as `treadmap apply --method constant` does).
fn method(method: DemoMethod) -> Method {
    match method {
        DemoMethod::Map => Method::Map,
        DemoMethod::Shell => Method::Shell,
        DemoMethod::Constant => Method::Constant { thickness_mm: None },
    }
}

impl Estimators {
    /// `reference_outer` is the scanned reference outside in the scanner frame (the map's
    /// `wheel_from_scanner` places it), needed by the shell method.
    pub fn new(
        map: &ThicknessMap,
        reference_outer: &TriangleMesh,
        methods: &[DemoMethod],
    ) -> Result<Estimators> {
        let estimators = methods
            .iter()
            .map(|&m| {
                let settings = ApplySettings {
                    method: method(m),
                    ..ApplySettings::default()
                };
                let outer = (m == DemoMethod::Shell).then_some(reference_outer);
                Estimator::new(map, outer, settings)
                    .map(|e| (m, e))
                    .map_err(|e| anyhow!("preparing the {} estimate: {e}", m.name()))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Estimators { estimators })
    }

    /// Fits the section turn with the map method to `case`'s measured outside (ICP as the
    /// demo's comparison with it), standing on `obstacle` as apply's estimates then do, and
    /// sets it on every method's estimator.
    pub fn fit_section_turn(
        &mut self,
        case: &Case,
        obstacle: Option<&Obstacle>,
        settings: &DemoSettings,
    ) -> Result<TurnFit> {
        let surface = MeshSurface::new(&case.outer_measured, Orientation::AsWound)
            .map_err(|e| anyhow!("{} outer_measured: {e}", case.scenario))?;
        let fit_settings = TurnFitSettings {
            icp: Some(IcpParams {
                max_correspondence_mm: settings.measured_max_distance_mm,
                max_points: settings.icp_max_points,
                ..IcpParams::default()
            }),
            max_distance_mm: settings.measured_max_distance_mm,
            within_mm: targets::WITHIN_MM,
            ..TurnFitSettings::default()
        };
        let map = self
            .estimators
            .iter_mut()
            .find(|(m, _)| *m == DemoMethod::Map)
            .map(|(_, e)| e)
            .ok_or_else(|| anyhow!("no map estimator"))?;
        map.set_obstacle(obstacle.cloned());
        let fit = fit_section_turn(
            map,
            &case.inner_cloud.positions,
            &case.tags,
            &surface,
            &fit_settings,
        )
        .map_err(|e| anyhow!("fitting the section turn on {}: {e}", case.scenario))?;
        for (_, estimator) in &mut self.estimators {
            estimator.set_section_turn(fit.section_turn);
        }
        Ok(fit)
    }

    pub fn methods(&self) -> Vec<DemoMethod> {
        self.estimators.iter().map(|(m, _)| *m).collect()
    }

    /// The estimate (camera frame, with `u`, `v` fields) standing on `obstacle`, and apply's
    /// notes.
    pub fn estimate(
        &mut self,
        method: DemoMethod,
        cloud: &PointCloud,
        tags: &TagSet,
        obstacle: Option<&Obstacle>,
    ) -> Result<(TriangleMesh, Vec<String>)> {
        let estimator = self
            .estimators
            .iter_mut()
            .find(|(m, _)| *m == method)
            .map(|(_, e)| e)
            .ok_or_else(|| anyhow!("no {} estimator", method.name()))?;
        estimator.set_obstacle(obstacle.cloned());
        let Estimate { mesh, summary, .. } = estimator
            .estimate(&cloud.positions, tags)
            .map_err(|e| anyhow!("{} estimate: {e}", method.name()))?;
        if mesh.faces.is_empty() {
            return Err(anyhow!(
                "{} estimate: no node of the map was found on the measured surface",
                method.name()
            ));
        }
        Ok((mesh, summary_lines(&summary)))
    }
}
