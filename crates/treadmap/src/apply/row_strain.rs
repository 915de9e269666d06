//! Rows of nodes stretched as the centreline is.
//!
//! The sections put every node of a station on one (turned) meridian plane. A loaded tyre's
//! material does not stay there: flattened on a plate, two meridian planes cut the flat
//! patch a distance apart that does not depend on v, while the carcass keeps the length each
//! row (line of constant v) had, and the shoulders' rows were shorter (smaller radius). So
//! the shoulders' material is drawn towards the middle of the contact, and the estimate,
//! left on the sections, puts it too far out. On the synthetic agri tyre at plate:40 that was
//! up to 3.5 mm along u at |v| = 120 mm, zero on the centreline (where the tags anchor u),
//! and most of the shell method's error at the lug walls.
//!
//! The liner has no features to see this by, so it is a model: along each row, the strain
//! at every u is the centreline's there (which the tags measure), and the row's length
//! between its first and last measured node is what was measured. Each node is moved along
//! its row's polyline of measured nodes to the arc length the model gives it. The ends of a
//! row, far out in the camera's view, stay where the sections put them.

use super::deformed_chart::DeformedChart;
use crate::bake::ThicknessMap;
use crate::geometry::{Point, Vector};
use rayon::prelude::*;

/// Columns (v) per parallel task of the first pass (of ~540): a task reads its columns'
/// nodes station by station, 16 of them side by side.
const COLUMNS_PER_TASK: usize = 16;
/// Stations per parallel task of the second pass.
const STATIONS_PER_TASK: usize = 8;
/// Fewest measured nodes in a row for it to be moved.
const MIN_ROW_NODES: usize = 3;

/// The reference inner surface's length from each map station to the next, per node column
/// (mm), station-major: `[i * columns + j]` is the row `j`'s length from station `i` to
/// `i + 1` (periodic). Where the map has no surface there, the column's mean.
#[derive(Clone, Debug, Default)]
pub struct ReferenceRowLengths {
    by_station: Vec<f32>,
    columns: usize,
}

impl ReferenceRowLengths {
    pub fn of_map(map: &ThicknessMap) -> ReferenceRowLengths {
        let grid = map.info.grid;
        let (stations, columns) = (grid.n_u, grid.n_v);
        let mut by_station: Vec<f32> = (0..stations * columns)
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k / columns, k % columns);
                match (map.inner_at(i, j), map.inner_at((i + 1) % stations, j)) {
                    (Some(a), Some(b)) => (b - a).norm() as f32,
                    _ => f32::NAN,
                }
            })
            .collect();
        for j in 0..columns {
            let (sum, n) = (0..stations)
                .map(|i| by_station[i * columns + j])
                .filter(|l| l.is_finite())
                .fold((0.0f64, 0usize), |(s, n), l| (s + l as f64, n + 1));
            let fill = if n > 0 {
                (sum / n as f64) as f32
            } else {
                grid.du as f32
            };
            for i in 0..stations {
                let l = &mut by_station[i * columns + j];
                if !l.is_finite() {
                    *l = fill;
                }
            }
        }
        ReferenceRowLengths {
            by_station,
            columns,
        }
    }

    fn at(&self, station: usize, column: usize) -> f64 {
        self.by_station[station * self.columns + column] as f64
    }
}

/// Where a node's new place is: `t` of the way from the measured node at station row `from`
/// to the one at `to`, both in its own column; `from == NONE` drops the node (its place is
/// inside a hole of the row).
#[derive(Clone, Copy, Debug, Default)]
struct RowSource {
    from: u32,
    to: u32,
    t: f32,
}

impl RowSource {
    const NONE: u32 = u32::MAX;

    fn stay(r: usize) -> RowSource {
        RowSource {
            from: r as u32,
            to: r as u32,
            t: 0.0,
        }
    }

    fn dropped() -> RowSource {
        RowSource {
            from: Self::NONE,
            to: Self::NONE,
            t: 0.0,
        }
    }
}

/// Per-column scratch of the first pass.
#[derive(Clone, Debug, Default)]
struct ColumnScratch {
    measured: Vec<u32>,
    measured_s: Vec<f64>,
    target_s: Vec<f64>,
}

/// Nodes valid, bridged and beyond a hole after the rows moved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowStrainCounts {
    pub valid: usize,
    pub bridged: usize,
    pub beyond_hole: usize,
    /// Nodes whose place fell inside a hole of their row, no longer part of the estimate.
    pub dropped: usize,
}

/// The pass's buffers, reused frame after frame.
#[derive(Clone, Debug, Default)]
pub struct RowStrain {
    /// Column-major (`[j * stations + r]`): the first pass walks a column at a time.
    sources: Vec<RowSource>,
    stretch: Vec<f64>,
    positions: Vec<Point>,
    normals: Vec<Vector>,
}

impl RowStrain {
    /// Moves the valid nodes of `chart` along their rows (see the module docs) and offsets
    /// them again by their thickness. `du` is the map's station spacing (mm of reference
    /// centreline). Works in whatever frame the chart wrote its nodes in.
    pub fn apply(
        &mut self,
        chart: &mut DeformedChart,
        reference: &ReferenceRowLengths,
        du: f64,
    ) -> RowStrainCounts {
        let stations = chart.station_index.len();
        let columns = reference.columns;
        let n = stations * columns;
        if stations < MIN_ROW_NODES || chart.positions.len() != n {
            return RowStrainCounts {
                valid: chart.nodes_valid,
                bridged: chart.nodes_bridged,
                beyond_hole: chart.nodes_beyond_holes,
                dropped: 0,
            };
        }
        // The centreline's stretch from each station to the next.
        self.stretch.clear();
        self.stretch
            .extend(chart.station_s.windows(2).map(|w| (w[1] - w[0]) / du));

        // First pass: per column, where each measured node goes.
        self.sources.resize(n, RowSource::default());
        let (positions, valid) = (&chart.positions, &chart.valid);
        let (stretch, station_index) = (&self.stretch, &chart.station_index);
        self.sources
            .par_chunks_mut(COLUMNS_PER_TASK * stations)
            .enumerate()
            .for_each_init(ColumnScratch::default, |scratch, (task, sources)| {
                for (k, column_sources) in sources.chunks_mut(stations).enumerate() {
                    let j = task * COLUMNS_PER_TASK + k;
                    place_column(
                        scratch,
                        column_sources,
                        |r| valid[r * columns + j].then(|| positions[r * columns + j]),
                        |r| stretch[r] * reference.at(station_index[r], j),
                    );
                }
            });

        // Second pass, station by station: the nodes at their new places.
        self.positions.resize(n, Point::origin());
        self.normals.resize(n, Vector::zeros());
        let sources = &self.sources;
        let (old_positions, old_normals) = (&chart.positions, &chart.normals);
        let chunk = STATIONS_PER_TASK * columns;
        let counts = self
            .positions
            .par_chunks_mut(chunk)
            .zip(self.normals.par_chunks_mut(chunk))
            .zip(chart.valid.par_chunks_mut(chunk))
            .zip(chart.outer.par_chunks_mut(chunk))
            .zip(chart.thickness.par_chunks(chunk))
            .zip(chart.bridged.par_chunks(chunk))
            .zip(chart.beyond_hole.par_chunks(chunk))
            .enumerate()
            .map(
                |(
                    task,
                    ((((((positions, normals), valid), outer), thickness), bridged), beyond_hole),
                )| {
                    let mut counts = RowStrainCounts::default();
                    for (k, is_valid) in valid.iter_mut().enumerate() {
                        if !*is_valid {
                            continue;
                        }
                        let (r, j) = (task * STATIONS_PER_TASK + k / columns, k % columns);
                        let source = sources[j * stations + r];
                        if source.from == RowSource::NONE {
                            *is_valid = false;
                            counts.dropped += 1;
                            continue;
                        }
                        let (a, b) = (
                            source.from as usize * columns + j,
                            source.to as usize * columns + j,
                        );
                        let t = source.t as f64;
                        let p = old_positions[a] + (old_positions[b] - old_positions[a]) * t;
                        let normal = (old_normals[a] * (1.0 - t) + old_normals[b] * t)
                            .try_normalize(0.0)
                            .unwrap_or(old_normals[a]);
                        positions[k] = p;
                        normals[k] = normal;
                        outer[k] = p + normal * thickness[k] as f64;
                        counts.valid += 1;
                        counts.bridged += bridged[k] as usize;
                        counts.beyond_hole += beyond_hole[k] as usize;
                    }
                    counts
                },
            )
            .reduce(RowStrainCounts::default, |a, b| RowStrainCounts {
                valid: a.valid + b.valid,
                bridged: a.bridged + b.bridged,
                beyond_hole: a.beyond_hole + b.beyond_hole,
                dropped: a.dropped + b.dropped,
            });
        std::mem::swap(&mut chart.positions, &mut self.positions);
        std::mem::swap(&mut chart.normals, &mut self.normals);
        chart.nodes_valid = counts.valid;
        chart.nodes_bridged = counts.bridged;
        chart.nodes_beyond_holes = counts.beyond_hole;
        counts
    }
}

/// One column's sources: `node(r)` is the measured node at station row `r` (if any),
/// `reference_step(r)` the model's length of the row from station `r` to `r + 1`.
fn place_column(
    scratch: &mut ColumnScratch,
    sources: &mut [RowSource],
    node: impl Fn(usize) -> Option<Point>,
    reference_step: impl Fn(usize) -> f64,
) {
    let ColumnScratch {
        measured,
        measured_s,
        target_s,
    } = scratch;
    measured.clear();
    measured_s.clear();
    target_s.clear();
    let mut previous: Option<Point> = None;
    for (r, source) in sources.iter_mut().enumerate() {
        *source = RowSource::stay(r);
        if let Some(p) = node(r) {
            let s = match (previous, measured_s.last()) {
                (Some(q), Some(&s)) => s + (p - q).norm(),
                _ => 0.0,
            };
            measured.push(r as u32);
            measured_s.push(s);
            previous = Some(p);
        }
    }
    if measured.len() < MIN_ROW_NODES {
        return;
    }
    // The model's arc length at each measured node, from the first.
    let (first, last) = (
        measured[0] as usize,
        *measured.last().expect("measured") as usize,
    );
    let mut s = 0.0;
    let mut next = 0;
    for r in first..=last {
        if measured[next] as usize == r {
            target_s.push(s);
            next += 1;
        }
        if r < last {
            s += reference_step(r);
        }
    }
    let (measured_length, model_length) = (
        *measured_s.last().expect("measured"),
        *target_s.last().expect("measured"),
    );
    if !(model_length > 0.0 && measured_length > 0.0 && model_length.is_finite()) {
        return;
    }
    let scale = measured_length / model_length;
    // Walk the polyline of measured nodes once: the targets increase along it.
    let mut m = 0;
    for (k, &r) in measured.iter().enumerate() {
        let target = target_s[k] * scale;
        while m + 2 < measured.len() && measured_s[m + 1] < target {
            m += 1;
        }
        let (s0, s1) = (measured_s[m], measured_s[m + 1]);
        let t = if s1 > s0 {
            ((target - s0) / (s1 - s0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (from, to) = (measured[m], measured[m + 1]);
        let across_hole = to - from > 1 && t > 0.0 && t < 1.0;
        sources[r as usize] = if across_hole {
            RowSource::dropped()
        } else {
            RowSource {
                from,
                to,
                t: t as f32,
            }
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A column's sources for measured nodes on a straight line at `positions` (mm along
    /// it, `None` for a hole) and reference steps `steps`.
    fn sources_for(positions: &[Option<f64>], steps: &[f64]) -> Vec<RowSource> {
        let mut sources = vec![RowSource::default(); positions.len()];
        place_column(
            &mut ColumnScratch::default(),
            &mut sources,
            |r| positions[r].map(|x| Point::new(x, 0.0, 0.0)),
            |r| steps[r],
        );
        sources
    }

    fn place(positions: &[Option<f64>], source: RowSource) -> Option<f64> {
        (source.from != RowSource::NONE).then(|| {
            let (a, b) = (
                positions[source.from as usize].expect("measured"),
                positions[source.to as usize].expect("measured"),
            );
            a + (b - a) * source.t as f64
        })
    }

    #[test]
    fn a_row_spaced_as_its_model_stays_put() {
        let positions: Vec<Option<f64>> = (0..20).map(|i| Some(1.5 * i as f64)).collect();
        let sources = sources_for(&positions, &[1.0; 20]);
        for (r, s) in sources.iter().enumerate() {
            let x = place(&positions, *s).expect("kept");
            assert!((x - 1.5 * r as f64).abs() < 1e-9, "node {r} at {x}");
        }
    }

    #[test]
    fn nodes_move_to_the_arc_length_the_model_gives_them() {
        // Measured nodes evenly spaced over 0..=30 mm; the model says the first half of the
        // row is twice as long per station as the second: node r belongs at 2r·k for
        // r ≤ 10, then 20k + (r − 10)k, with k = 30 / 30 = 1.
        let positions: Vec<Option<f64>> = (0..=20).map(|i| Some(1.5 * i as f64)).collect();
        let steps: Vec<f64> = (0..=20).map(|r| if r < 10 { 2.0 } else { 1.0 }).collect();
        let sources = sources_for(&positions, &steps);
        for (r, s) in sources.iter().enumerate() {
            let expected = if r <= 10 {
                2.0 * r as f64
            } else {
                20.0 + (r - 10) as f64
            };
            let x = place(&positions, *s).expect("kept");
            assert!(
                (x - expected).abs() < 1e-6,
                "node {r} at {x}, not {expected}"
            );
        }
    }

    #[test]
    fn a_node_whose_place_is_in_a_hole_is_dropped_and_the_row_spans_the_hole() {
        // Stations 5..=9 are a hole; the model shifts the first half outwards by up to one
        // station, so station 4's node lands inside the hole and is dropped, while the
        // measured length across the hole still counts.
        let positions: Vec<Option<f64>> = (0..20)
            .map(|i| (!(5..10).contains(&i)).then_some(i as f64))
            .collect();
        let steps: Vec<f64> = (0..20).map(|r| if r < 5 { 1.25 } else { 0.85 }).collect();
        let sources = sources_for(&positions, &steps);
        assert_eq!(sources[4].from, RowSource::NONE, "{:?}", sources[4]);
        assert!(place(&positions, sources[3]).expect("kept") > 3.0);
        let last = place(&positions, sources[19]).expect("kept");
        assert!((last - 19.0).abs() < 1e-9, "the row's end stays: {last}");
        assert!((place(&positions, sources[0]).expect("kept")).abs() < 1e-12);
    }

    #[test]
    fn a_row_of_too_few_nodes_is_left_alone() {
        let positions = [Some(0.0), None, None, Some(3.0)];
        let sources = sources_for(&positions, &[1.0, 5.0, 1.0, 1.0]);
        for (r, s) in sources.iter().enumerate() {
            assert_eq!((s.from, s.to), (r as u32, r as u32));
        }
    }
}
