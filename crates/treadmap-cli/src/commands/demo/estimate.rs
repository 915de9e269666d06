//! The estimates: `treadmap apply`'s library, one [`Estimator`] per method built once for the
//! map and reused for every case (as a frame loop would), with the section turn fitted once
//! to one loaded case's measured outside (as `apply --fit-section-turn` does).

use super::results::DemoMethod;
use super::settings::{DemoSettings, targets};
use crate::commands::apply::summary_lines;
use anyhow::{Result, anyhow};
use treadmap::apply::{ApplySettings, Estimate, Estimator, Method};
use treadmap::bake::ThicknessMap;
use treadmap::compare::{IcpParams, TurnFit, TurnFitSettings, fit_section_turn};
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
    /// demo's comparison with it), and sets it on every method's estimator.
    pub fn fit_section_turn(&mut self, case: &Case, settings: &DemoSettings) -> Result<TurnFit> {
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

    /// The estimate (camera frame, with `u`, `v` fields) and apply's notes.
    pub fn estimate(
        &mut self,
        method: DemoMethod,
        cloud: &PointCloud,
        tags: &TagSet,
    ) -> Result<(TriangleMesh, Vec<String>)> {
        let estimator = self
            .estimators
            .iter_mut()
            .find(|(m, _)| *m == method)
            .map(|(_, e)| e)
            .ok_or_else(|| anyhow!("no {} estimator", method.name()))?;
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
