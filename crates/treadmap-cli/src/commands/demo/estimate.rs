//! The estimates: `treadmap apply`'s library, one [`Estimator`] per method built once for the
//! map and reused for every case (as a frame loop would).

use super::results::DemoMethod;
use crate::commands::apply::summary_lines;
use anyhow::{Result, anyhow};
use treadmap::apply::{ApplySettings, Estimate, Estimator, Method};
use treadmap::bake::ThicknessMap;
use treadmap::{PointCloud, TagSet, TriangleMesh};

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
