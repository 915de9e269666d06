//! Fitting apply's section turn to a measured outside.
//!
//! How far a loaded tyre's material sections turn away from the meridian planes is its own
//! mechanics, and the liner's shape does not show it: a turned section lies on the same
//! surface. What shows it is the outside, where the lugs at the shoulders sit a few mm along u
//! from where meridian sections put them. So one loaded frame with a measured outside (the
//! validation scan of the paper's workflow) fixes the turn for that tyre: the frame is
//! estimated at several turns, each estimate aligned to the measured mesh by ICP and measured
//! against it as `compare` does, and the turn of least RMS is kept.
//!
//! A load off the centre turns the two halves of a section differently; with
//! [`TurnFitSettings::per_side`] each side is then fitted on its own. That turn belongs to
//! the load, not the tyre: on the synthetic plates both sides fit alike.

use super::{DistanceStats, IcpError, IcpParams, register_point_to_plane, signed_distances};
use crate::apply::{ApplyError, Estimator, SectionTurn};
use crate::geometry::{Point, TagSet};
use crate::spatial::MeshSurface;
use nalgebra::Isometry3;
use serde::Serialize;

/// The turns tried first, over the whole range apply accepts (−1: sections perpendicular to
/// the deformed centreline, 0: meridian planes, +1 the other way).
const COARSE_TURNS: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];
/// Most parabolic steps after the coarse turns.
const MAX_PARABOLA_STEPS: usize = 6;
/// The least-RMS turn replaces the meridian sections only if it lowers the RMS by this share.
/// Smaller differences are what changes with the turn for other reasons (which points are
/// compared, where ICP stops): on the synthetic suv, whose measured outside loses the
/// shoulders under the plate and whose sipes it does not resolve, every turn from −1 to 1
/// gives the same RMS to within 1.5 %, and the least-RMS turn wanders from −0.12 to +0.66
/// between load cases; on the agri tyre the fitted turn lowers it by 33–39 %.
const MIN_RELATIVE_GAIN: f64 = 0.05;

/// How the turn is fitted.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TurnFitSettings {
    /// ICP of each estimate onto the measured mesh; `None` keeps the frames as given.
    pub icp: Option<IcpParams>,
    /// Estimate points with no measured surface within this distance are left out (mm).
    pub max_distance_mm: f64,
    /// Band for `fraction_within` (mm).
    pub within_mm: f64,
    /// The fit stops when a step moves the turn by less than half of this, or the turn is
    /// bracketed this closely. Near its minimum the RMS is flat: on the synthetic agri tyre
    /// turns 0.47 and 0.53 differ by 0.002 mm.
    pub tolerance: f64,
    /// After the one turn for the whole section, fit each side of the centreline on its own
    /// (the other side held), as a load off the centre needs ([`SectionTurn`]).
    pub per_side: bool,
}

impl Default for TurnFitSettings {
    fn default() -> Self {
        TurnFitSettings {
            icp: Some(IcpParams::default()),
            max_distance_mm: 10.0,
            within_mm: 2.5,
            tolerance: 0.05,
            per_side: false,
        }
    }
}

/// One estimate of the frame, at one turn, against the measured outside.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TurnTrial {
    pub section_turn: SectionTurn,
    /// RMS of the signed distances (mm) after the alignment.
    pub rms_mm: f64,
    pub fraction_within: f64,
    /// Estimate points with measured surface within `max_distance_mm`.
    pub points_compared: usize,
}

/// The fitted turn, with what the meridian sections (turn 0) gave and every trial.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TurnFit {
    /// The turn to use: `best`'s when it lowers the RMS clearly below the meridian sections',
    /// else 0 (the sections the map was baked with).
    pub section_turn: SectionTurn,
    /// Whether the measured outside told the turns apart (`best` lowers the RMS by at least
    /// 5 % against the meridian sections).
    pub decisive: bool,
    /// The trial of least RMS.
    pub best: TurnTrial,
    pub meridian: TurnTrial,
    /// Every turn tried, in the order tried.
    pub trials: Vec<TurnTrial>,
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TurnFitError {
    #[error(transparent)]
    Apply(#[from] ApplyError),
    #[error("no node of the map was found on the measured surface (section turn {turn})")]
    EmptyEstimate { turn: SectionTurn },
    #[error("aligning the estimate at section turn {turn} to the measured outside: {source}")]
    Icp { turn: SectionTurn, source: IcpError },
    #[error(
        "no estimate point has measured surface within {max_distance_mm} mm: is this the frame's \
         measured outside, in the same frame and units as the cloud?"
    )]
    NoOverlap { max_distance_mm: f64 },
}

/// Fits the estimator's section turn for the frame `cloud`, `tags` (camera frame) against its
/// measured outside, and leaves the estimator set to it (to 0 when the measured outside does
/// not tell the turns apart: [`TurnFit::decisive`]).
///
/// The turns of [`COARSE_TURNS`] are tried first, then successive parabolas through the best
/// one and its neighbours narrow it to `settings.tolerance`: 7–9 estimates in all. With
/// `settings.per_side` the same search then runs for the side v < 0 with the other side at
/// that turn, and for v > 0 with v < 0 at its fitted turn: about twice as many more.
pub fn fit_section_turn(
    estimator: &mut Estimator,
    cloud: &[Point],
    tags: &TagSet,
    measured: &MeshSurface,
    settings: &TurnFitSettings,
) -> Result<TurnFit, TurnFitError> {
    let mut trials: Vec<TurnTrial> = Vec::new();
    // Each alignment starts from the last one: the estimates differ only at the shoulders.
    let mut alignment = Isometry3::identity();
    let mut trial = |turn: SectionTurn| -> Result<TurnTrial, TurnFitError> {
        if let Some(t) = trials.iter().find(|t| t.section_turn == turn) {
            return Ok(*t);
        }
        let t = try_turn(
            estimator,
            cloud,
            tags,
            measured,
            settings,
            turn,
            &mut alignment,
        )?;
        trials.push(t);
        Ok(t)
    };
    let uniform = search_turn(
        |t| trial(SectionTurn::uniform(t)).map(|t| t.rms_mm),
        settings.tolerance,
    )?;
    let meridian = trial(SectionTurn::default())?;
    let mut best = trial(SectionTurn::uniform(uniform))?;
    if settings.per_side {
        let minus_v = search_turn(
            |t| {
                trial(SectionTurn {
                    minus_v: t,
                    plus_v: uniform,
                })
                .map(|t| t.rms_mm)
            },
            settings.tolerance,
        )?;
        let plus_v = search_turn(
            |t| trial(SectionTurn { minus_v, plus_v: t }).map(|t| t.rms_mm),
            settings.tolerance,
        )?;
        let sides = trial(SectionTurn { minus_v, plus_v })?;
        if sides.rms_mm < best.rms_mm {
            best = sides;
        }
    }
    let decisive = best.rms_mm <= (1.0 - MIN_RELATIVE_GAIN) * meridian.rms_mm;
    let section_turn = if decisive {
        best.section_turn
    } else {
        SectionTurn::default()
    };
    estimator.set_section_turn(section_turn);
    Ok(TurnFit {
        section_turn,
        decisive,
        best,
        meridian,
        trials,
    })
}

/// Tries turns with `rms` (the RMS of the estimate at a turn) until the least one is found to
/// within `tolerance`: the coarse turns, then successive parabolas through the best one and
/// its neighbours. Returns the least-RMS turn tried.
fn search_turn<E>(mut rms: impl FnMut(f64) -> Result<f64, E>, tolerance: f64) -> Result<f64, E> {
    let mut least = (f64::INFINITY, 0.0);
    let mut rms = |turn: f64| -> Result<f64, E> {
        let f = rms(turn)?;
        if f < least.0 {
            least = (f, turn);
        }
        Ok(f)
    };
    let mut coarse = Vec::with_capacity(COARSE_TURNS.len());
    for &turn in &COARSE_TURNS {
        coarse.push(rms(turn)?);
    }
    let k = (0..coarse.len())
        .min_by(|&a, &b| coarse[a].total_cmp(&coarse[b]))
        .unwrap_or(0);
    // A bracket (lo, best, hi) with the least RMS in the middle; at either end of the range
    // the half-way turn towards the neighbour decides whether there is one.
    let mut bracket = if k == 0 || k == COARSE_TURNS.len() - 1 {
        let (edge, next) = if k == 0 { (0, 1) } else { (k, k - 1) };
        let mid = 0.5 * (COARSE_TURNS[edge] + COARSE_TURNS[next]);
        let f_mid = rms(mid)?;
        (f_mid < coarse[edge]).then(|| {
            let (lo, hi) = if k == 0 { (edge, next) } else { (next, edge) };
            [
                (COARSE_TURNS[lo], coarse[lo]),
                (mid, f_mid),
                (COARSE_TURNS[hi], coarse[hi]),
            ]
        })
    } else {
        Some([
            (COARSE_TURNS[k - 1], coarse[k - 1]),
            (COARSE_TURNS[k], coarse[k]),
            (COARSE_TURNS[k + 1], coarse[k + 1]),
        ])
    };
    // Successive parabolic interpolation inside the bracket: the RMS is smooth in the turn
    // and close to a parabola near its minimum, so 2–4 steps reach the tolerance.
    let mut steps = 0;
    while let Some([(x0, f0), (x1, f1), (x2, f2)]) = bracket {
        if steps == MAX_PARABOLA_STEPS || x2 - x0 <= tolerance {
            break;
        }
        steps += 1;
        let (d0, d2) = (x1 - x0, x1 - x2);
        let denominator = d0 * (f1 - f2) - d2 * (f1 - f0);
        let vertex = if denominator.abs() > f64::EPSILON {
            x1 - 0.5 * (d0 * d0 * (f1 - f2) - d2 * d2 * (f1 - f0)) / denominator
        } else {
            0.5 * (x0 + x2)
        };
        // Keep the new turn inside the bracket and off its ends and middle.
        let margin = 0.25 * tolerance;
        let mut x = vertex.clamp(x0 + margin, x2 - margin);
        if (x - x1).abs() < margin {
            x = if x1 - x0 > x2 - x1 {
                x1 - margin
            } else {
                x1 + margin
            };
        }
        let f = rms(x)?;
        let done = (x - x1).abs() < 0.5 * tolerance;
        bracket = Some(match (f < f1, x < x1) {
            (true, true) => [(x0, f0), (x, f), (x1, f1)],
            (true, false) => [(x1, f1), (x, f), (x2, f2)],
            (false, true) => [(x, f), (x1, f1), (x2, f2)],
            (false, false) => [(x0, f0), (x1, f1), (x, f)],
        });
        if done {
            break;
        }
    }
    Ok(least.1)
}

/// The frame estimated at `turn`, aligned (from `alignment`, which it updates) and measured
/// against the measured outside.
fn try_turn(
    estimator: &mut Estimator,
    cloud: &[Point],
    tags: &TagSet,
    measured: &MeshSurface,
    settings: &TurnFitSettings,
    turn: SectionTurn,
    alignment: &mut Isometry3<f64>,
) -> Result<TurnTrial, TurnFitError> {
    estimator.set_section_turn(turn);
    let estimate = estimator.estimate(cloud, tags)?;
    let mut points = estimate.mesh.positions().to_vec();
    if points.is_empty() {
        return Err(TurnFitError::EmptyEstimate { turn });
    }
    if let Some(icp) = &settings.icp {
        let aligned =
            register_point_to_plane(measured, &points, alignment, icp).map_err(|source| {
                match source {
                    IcpError::NoOverlap { cutoff_mm, .. } => TurnFitError::NoOverlap {
                        max_distance_mm: cutoff_mm,
                    },
                    source => TurnFitError::Icp { turn, source },
                }
            })?;
        *alignment = aligned.measured_from_estimate;
        for p in &mut points {
            *p = *alignment * *p;
        }
    }
    let samples = signed_distances(measured, &points, settings.max_distance_mm);
    let stats = DistanceStats::of(&samples, settings.within_mm).ok_or(TurnFitError::NoOverlap {
        max_distance_mm: settings.max_distance_mm,
    })?;
    Ok(TurnTrial {
        section_turn: turn,
        rms_mm: stats.rms_mm,
        fraction_within: stats.fraction_within,
        points_compared: stats.n_compared,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The turns `search_turn` tries on `rms`, and the least one.
    fn search(rms: impl Fn(f64) -> f64) -> (Vec<f64>, f64) {
        let mut tried = Vec::new();
        let best = search_turn(
            |turn| {
                tried.push(turn);
                Ok::<f64, ()>(rms(turn))
            },
            TurnFitSettings::default().tolerance,
        )
        .unwrap();
        let least = *tried
            .iter()
            .min_by(|a, b| rms(**a).total_cmp(&rms(**b)))
            .unwrap();
        assert_eq!(best, least);
        (tried, best)
    }

    #[test]
    fn the_least_turn_is_found_to_the_tolerance_in_a_few_estimates() {
        let tolerance = TurnFitSettings::default().tolerance;
        // A parabola, a skewed valley like the agri tyre's (steeper towards −1) and a
        // minimum at either end of the range.
        let cases: [(f64, &dyn Fn(f64) -> f64); 4] = [
            (0.37, &|x| 0.4 + (x - 0.37).powi(2)),
            (0.52, &|x| {
                0.37 + 0.9 * (x - 0.52).powi(2) + 0.4 * (0.52 - x).max(0.0).powi(3)
            }),
            (1.0, &|x| 1.0 - 0.3 * x),
            (-1.0, &|x| (x + 1.0).sqrt()),
        ];
        for (minimum, rms) in cases {
            let (tried, best) = search(rms);
            assert!(
                (best - minimum).abs() <= tolerance,
                "minimum {minimum}: best {best} of {tried:?}"
            );
            assert!(
                tried.len() <= 12,
                "minimum {minimum}: {} tried",
                tried.len()
            );
            assert!(tried.iter().all(|t| (-1.0..=1.0).contains(t)), "{tried:?}");
        }
        // The coarse turns come first, each once.
        let (tried, _) = search(|x| (x - 0.1).abs());
        assert_eq!(tried[..5], COARSE_TURNS);
    }
}
