//! Wall time per stage of the demo, summed over scenarios and methods.

use serde::Serialize;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Synthetic reference scan and every loaded case (mechanics, measurements, truth).
    Synth,
    Bake,
    Apply,
    /// ICP and signed distances against the measured outside.
    CompareMeasured,
    /// Signed distances against the truth, both ways.
    CompareTruth,
    Contact,
    Section,
    /// Heat maps, footprints, the map preview.
    Pictures,
    /// PLY, PNG, TIFF, JSON and the report.
    Writing,
}

impl Stage {
    pub const ALL: [Stage; 9] = [
        Stage::Synth,
        Stage::Bake,
        Stage::Apply,
        Stage::CompareMeasured,
        Stage::CompareTruth,
        Stage::Contact,
        Stage::Section,
        Stage::Pictures,
        Stage::Writing,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Synth => "synth",
            Stage::Bake => "bake",
            Stage::Apply => "apply",
            Stage::CompareMeasured => "compare (measured, ICP)",
            Stage::CompareTruth => "compare (truth, both ways)",
            Stage::Contact => "contact",
            Stage::Section => "2D section",
            Stage::Pictures => "pictures",
            Stage::Writing => "writing files",
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct StageTimes {
    spent: Vec<(Stage, Duration, usize)>,
}

impl StageTimes {
    /// Runs `work`, adding its wall time to `stage`.
    pub fn time<T>(&mut self, stage: Stage, work: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let out = work();
        self.add(stage, start.elapsed());
        out
    }

    pub fn add(&mut self, stage: Stage, elapsed: Duration) {
        match self.spent.iter_mut().find(|(s, _, _)| *s == stage) {
            Some(entry) => {
                entry.1 += elapsed;
                entry.2 += 1;
            }
            None => self.spent.push((stage, elapsed, 1)),
        }
    }

    /// Seconds and number of runs per stage, in pipeline order, stages that ran only.
    pub fn rows(&self) -> Vec<StageTime> {
        Stage::ALL
            .iter()
            .filter_map(|stage| {
                let (_, d, n) = self.spent.iter().find(|(s, _, _)| s == stage)?;
                Some(StageTime {
                    stage: *stage,
                    name: stage.name(),
                    seconds: d.as_secs_f64(),
                    runs: *n,
                })
            })
            .collect()
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct StageTime {
    pub stage: Stage,
    pub name: &'static str,
    pub seconds: f64,
    pub runs: usize,
}
