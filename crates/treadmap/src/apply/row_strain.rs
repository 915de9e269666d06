//! Rows of nodes stretched as the centreline is.
//!
//! The sections put every node of a station on one (turned) meridian plane. A loaded tyre's
//! material does not stay there: flattened on a plate, two meridian planes cut the flat
//! patch a distance apart that does not depend on v, while the carcass keeps about the length
//! each row (line of constant v) had, and the shoulders' rows were shorter (smaller radius). So
//! the shoulders' material is drawn towards the middle of the contact, and the estimate,
//! left on the sections, puts it too far out. On the synthetic agri tyre at plate:40 that was
//! up to 3.5 mm along u at |v| = 120 mm, zero on the centreline (where the tags anchor u),
//! and most of the shell method's error at the lug walls.
//!
//! The liner has no features to see this by, so it is a model: along each row, the strain
//! at every u is the centreline's there (which the tags measure), and the row runs out from
//! its node at the middle of the contact, which stays where the sections put it
//! ([`RowAnchor::Contact`]): a load on the middle leaves that section in place by symmetry.
//! Each node is moved along its row's polyline of measured nodes to the arc length the model
//! gives it. A row with no node near the contact (the view's edge rows can lose theirs across
//! it) takes its anchor from the row beside it, each run between long holes on its own
//! (`borrow_anchors`). Stop 19 anchored each row at its first and last node instead, far out
//! in the camera's view, the model scaled between them ([`RowAnchor::Ends`]); but a load off the
//! middle turns the sections there too, by ±2.6 mm along u at the shoulders of the synthetic
//! suv at long-cleat:30:60 (opposite at the two ends of the view), and anchored at the
//! contact the shell method's RMS there went 0.637 → 0.399 mm. With a map baked on
//! the neutral surface (`--neutral-offset`) the centreline's strain is the neutral surface's,
//! and the rows are measured there too, the reference's and the frame's alike.

use super::deformed_chart::DeformedChart;
use crate::bake::ThicknessMap;
use crate::geometry::{Point, Vector};
use rayon::prelude::*;

/// Columns (v) per parallel task of the first pass (of ~540): a task reads its columns'
/// nodes station by station, side by side. 32 (768 bytes of positions a station) let the
/// prefetcher follow: 16 was latency-bound (26 ns a node on one thread against 14).
const COLUMNS_PER_TASK: usize = 32;
/// Stations per parallel task of the second pass.
const STATIONS_PER_TASK: usize = 8;
/// Fewest measured nodes in a row for it to be moved.
const MIN_ROW_NODES: usize = 3;

/// Which node of each row stays where the sections put it; the rest of the row is laid out
/// from it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RowAnchor {
    /// The node at the middle of the contact (where the centreline came in most towards
    /// the axle); the row runs out from it as the model says, and its ends fall where they
    /// do. A frame without a contact (less than 2 mm) is anchored at the ends.
    #[default]
    Contact,
    /// The first and last measured node of the row, the model scaled between them.
    Ends,
}

/// What [`RowStrain::apply`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowsMoved {
    /// Nodes whose place fell inside a hole of their row or past its ends.
    pub dropped: usize,
    /// The station row (index into the chart's stations) the rows were anchored at; `None`
    /// when they were anchored at their ends.
    pub anchor_station: Option<usize>,
}

/// The reference's length from each map station to the next, per node column (mm),
/// station-major: `[i * columns + j]` is the row `j`'s length from station `i` to `i + 1`
/// (periodic). Where the map has no surface there, the column's mean. Measured on the surface
/// the map's arc lengths were: the inner surface, or the neutral surface `neutral_offset_mm`
/// outside it.
#[derive(Clone, Debug, Default)]
pub struct ReferenceRowLengths {
    by_station: Vec<f32>,
    columns: usize,
    neutral_offset_mm: f64,
}

impl ReferenceRowLengths {
    pub fn of_map(map: &ThicknessMap) -> ReferenceRowLengths {
        let grid = map.info.grid;
        let (stations, columns) = (grid.n_u, grid.n_v);
        let neutral_offset_mm = map.info.neutral_offset_mm;
        let normals = if neutral_offset_mm != 0.0 {
            map.inner_normals()
        } else {
            Vec::new()
        };
        let measured_at = |i: usize, j: usize| {
            let p = map.inner_at(i, j)?;
            if neutral_offset_mm == 0.0 {
                return Some(p);
            }
            // A node without a normal has no point on the neutral surface: its two lengths
            // take the column's mean, as a hole's do.
            normals[grid.index(i, j)].map(|n| p + n * neutral_offset_mm)
        };
        let mut by_station: Vec<f32> = (0..stations * columns)
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k / columns, k % columns);
                match (measured_at(i, j), measured_at((i + 1) % stations, j)) {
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
            neutral_offset_mm,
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

/// Per-task scratch of the first pass: per node of the block (station-major, `[r * width +
/// b]`) the measured and the model's arc length from the column's first measured node (NaN
/// where the node is not measured), then one column's measured stations and lengths.
#[derive(Clone, Debug, Default)]
struct BlockScratch {
    block_measured_s: Vec<f64>,
    block_target_s: Vec<f64>,
    measured: Vec<u32>,
    measured_s: Vec<f64>,
    target_s: Vec<f64>,
    column: Vec<RowSource>,
    /// One walk of a column whose runs are laid out one at a time ([`borrow_anchors`]).
    walked: Vec<RowSource>,
}

/// Where node (station row `r`, column `j` of `columns`) is in [`RowStrain::sources`]:
/// block by block, each station by station (`[r * width + b]`, the last block narrower).
#[inline(always)]
fn source_index(stations: usize, columns: usize, r: usize, j: usize) -> usize {
    let (block, b) = (j / COLUMNS_PER_TASK, j % COLUMNS_PER_TASK);
    let start = block * COLUMNS_PER_TASK;
    let width = COLUMNS_PER_TASK.min(columns - start);
    start * stations + r * width + b
}

/// The nodes whose place fell inside a hole of their row, and how many of them were
/// bridged and beyond a hole: what the chart's counts lose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Dropped {
    nodes: usize,
    bridged: usize,
    beyond_hole: usize,
}

impl Dropped {
    fn add(self, other: Dropped) -> Dropped {
        Dropped {
            nodes: self.nodes + other.nodes,
            bridged: self.bridged + other.bridged,
            beyond_hole: self.beyond_hole + other.beyond_hole,
        }
    }

    /// These less `part`, which they include.
    fn without(self, part: Dropped) -> Dropped {
        Dropped {
            nodes: self.nodes - part.nodes,
            bridged: self.bridged - part.bridged,
            beyond_hole: self.beyond_hole - part.beyond_hole,
        }
    }

    /// The measured nodes of column `j` that `column` (its sources, by station) drops.
    fn of_column(column: &[RowSource], measured: &[u32], nodes: &ChartNodes, j: usize) -> Dropped {
        let mut dropped = Dropped::default();
        for &r in measured {
            if column[r as usize].from == RowSource::NONE {
                let k = r as usize * nodes.columns + j;
                dropped.nodes += 1;
                dropped.bridged += nodes.bridged[k] as usize;
                dropped.beyond_hole += nodes.beyond_hole[k] as usize;
            }
        }
        dropped
    }
}

/// The pass's buffers, reused frame after frame.
#[derive(Clone, Debug, Default)]
pub struct RowStrain {
    /// Per block of [`COLUMNS_PER_TASK`] columns, station by station
    /// ([`source_index`]): each pass reads it in runs of a block's width.
    sources: Vec<RowSource>,
    /// Per column: how many stations its anchor node is from the anchor station
    /// ([`NOT_ANCHORED`] where the column was not anchored at the contact).
    anchor_gap: Vec<u32>,
    /// One column's measured nodes, for the columns that borrow their anchor.
    borrowing: BlockScratch,
    stretch: Vec<f64>,
    positions: Vec<Point>,
    normals: Vec<Vector>,
}

/// What the first pass reads of the chart.
struct ChartNodes<'a> {
    positions: &'a [Point],
    /// The nodes' normals, read only with a `neutral_offset_mm`.
    normals: &'a [Vector],
    /// Where the rows are measured: on the nodes (0), or this far along their normals, on the
    /// neutral surface the map's arc lengths were measured on (mm).
    neutral_offset_mm: f64,
    valid: &'a [bool],
    bridged: &'a [bool],
    beyond_hole: &'a [bool],
    station_index: &'a [usize],
    columns: usize,
}

impl ChartNodes<'_> {
    /// Where node `k`'s row is measured. Computed as each valid node is read (once a
    /// frame), not written out for every slot first: that pass cost about 2.5 % of a 1 mm
    /// frame (BENCHMARKS.md, stop 31).
    #[inline(always)]
    fn measured_at(&self, k: usize) -> Point {
        if self.neutral_offset_mm == 0.0 {
            self.positions[k]
        } else {
            self.positions[k] + self.normals[k] * self.neutral_offset_mm
        }
    }
}

impl RowStrain {
    /// Moves the valid nodes of `chart` along their rows (see the module docs) and offsets
    /// them by their thickness (the chart's `outer`, which the sections then need not write).
    /// `du` is the map's station spacing (mm of reference centreline). Works in whatever
    /// frame the chart wrote its nodes in. The chart's node counts follow the nodes dropped.
    pub fn apply(
        &mut self,
        chart: &mut DeformedChart,
        reference: &ReferenceRowLengths,
        du: f64,
        anchor: RowAnchor,
    ) -> RowsMoved {
        let stations = chart.station_index.len();
        let columns = reference.columns;
        let n = stations * columns;
        if chart.nodes.inner.len() != n {
            // Not this map's chart: nothing moves, but the nodes still get their offset.
            for (k, outer) in chart.nodes.outer.iter_mut().enumerate() {
                if chart.nodes.valid[k] {
                    *outer = chart.nodes.inner[k]
                        + chart.nodes.normals[k] * chart.nodes.thickness[k] as f64;
                }
            }
            return RowsMoved::default();
        }
        // The centreline's stretch from each station to the next.
        self.stretch.clear();
        self.stretch
            .extend(chart.station_s.windows(2).map(|w| (w[1] - w[0]) / du));

        let anchor_station = match anchor {
            RowAnchor::Contact => contact_station(&chart.station_rho),
            RowAnchor::Ends => None,
        };
        // First pass, a block of columns at a time: where each measured node goes. The rows
        // are measured on the surface the centreline's stretch was: with a map baked on the
        // neutral surface, the inner surface's rows stretch where the carcass bends (by
        // −c·Δκ) and the centreline's do not. Measured on the inner nodes against that
        // stretch, the suv's shoulder rows at plate:40 were laid out ±0.8 mm along u.
        self.sources.resize(n, RowSource::default());
        let nodes = ChartNodes {
            positions: &chart.nodes.inner,
            normals: &chart.nodes.normals,
            neutral_offset_mm: reference.neutral_offset_mm,
            valid: &chart.nodes.valid,
            bridged: &chart.nodes.bridged,
            beyond_hole: &chart.nodes.beyond_hole,
            station_index: &chart.station_index,
            columns,
        };
        let stretch = &self.stretch;
        self.anchor_gap.clear();
        self.anchor_gap.resize(columns, NOT_ANCHORED);
        let mut lost = self
            .sources
            .par_chunks_mut(COLUMNS_PER_TASK * stations.max(1))
            .zip(self.anchor_gap.par_chunks_mut(COLUMNS_PER_TASK))
            .enumerate()
            .map_init(BlockScratch::default, |scratch, (task, (sources, gaps))| {
                place_block(
                    scratch,
                    sources,
                    gaps,
                    task * COLUMNS_PER_TASK,
                    &nodes,
                    stretch,
                    reference,
                    anchor_station,
                )
            })
            .reduce(Dropped::default, Dropped::add);
        if let Some(station) = anchor_station {
            let max_gap = (MAX_ANCHOR_GAP_MM / du).ceil() as u32;
            lost = borrow_anchors(
                &mut self.borrowing,
                &mut self.sources,
                &self.anchor_gap,
                max_gap,
                &nodes,
                stretch,
                reference,
                station,
                lost,
            );
        }

        // Second pass, station by station: the nodes at their new places.
        self.positions.resize(n, Point::origin());
        self.normals.resize(n, Vector::zeros());
        let sources = &self.sources;
        let (old_positions, old_normals) = (&chart.nodes.inner, &chart.nodes.normals);
        let chunk = STATIONS_PER_TASK * columns;
        self.positions
            .par_chunks_mut(chunk)
            .zip(self.normals.par_chunks_mut(chunk))
            .zip(chart.nodes.valid.par_chunks_mut(chunk))
            .zip(chart.nodes.outer.par_chunks_mut(chunk))
            .zip(chart.nodes.thickness.par_chunks(chunk))
            .enumerate()
            .for_each(
                |(task, ((((positions, normals), valid), outer), thickness))| {
                    let first_station = task * STATIONS_PER_TASK;
                    let rows = valid.chunks_mut(columns).enumerate();
                    for (row, valid) in rows {
                        let r = first_station + row;
                        for (j, is_valid) in valid.iter_mut().enumerate() {
                            if !*is_valid {
                                continue;
                            }
                            let k = row * columns + j;
                            let source = sources[source_index(stations, columns, r, j)];
                            if source.from == RowSource::NONE {
                                *is_valid = false;
                                continue;
                            }
                            let (a, b) = (
                                source.from as usize * columns + j,
                                source.to as usize * columns + j,
                            );
                            let t = source.t as f64;
                            let p = old_positions[a] + (old_positions[b] - old_positions[a]) * t;
                            // One square root and one division a node: `try_normalize`
                            // divided three times (with two more for r and j, this pass
                            // took 0.5 ms more of the frame).
                            let blend = old_normals[a] * (1.0 - t) + old_normals[b] * t;
                            let length_sq = blend.norm_squared();
                            let normal = if length_sq > 0.0 {
                                blend * length_sq.sqrt().recip()
                            } else {
                                old_normals[a]
                            };
                            positions[k] = p;
                            normals[k] = normal;
                            outer[k] = p + normal * thickness[k] as f64;
                        }
                    }
                },
            );
        std::mem::swap(&mut chart.nodes.inner, &mut self.positions);
        std::mem::swap(&mut chart.nodes.normals, &mut self.normals);
        chart.nodes_valid -= lost.nodes;
        chart.nodes_bridged -= lost.bridged;
        chart.nodes_beyond_holes -= lost.beyond_hole;
        RowsMoved {
            dropped: lost.nodes,
            anchor_station,
        }
    }
}

/// The sources of the block of columns `first_column..` that `sources` holds (station by
/// station, [`source_index`]). The chart is read station by station, the block's columns
/// side by side; each column is then walked on its own (`anchor_station`: see
/// [`walk_column`]), and `gaps` gets how far from the anchor station its anchor node was.
/// Returns the nodes dropped.
#[allow(clippy::too_many_arguments)]
fn place_block(
    scratch: &mut BlockScratch,
    sources: &mut [RowSource],
    gaps: &mut [u32],
    first_column: usize,
    nodes: &ChartNodes,
    stretch: &[f64],
    reference: &ReferenceRowLengths,
    anchor_station: Option<usize>,
) -> Dropped {
    let stations = nodes.station_index.len();
    let width = sources.len() / stations;
    let columns = nodes.columns;
    let BlockScratch {
        block_measured_s,
        block_target_s,
        ..
    } = scratch;
    block_measured_s.clear();
    block_measured_s.resize(stations * width, f64::NAN);
    block_target_s.clear();
    block_target_s.resize(stations * width, f64::NAN);
    // Per column of the block: the last measured node, and the arc lengths so far.
    let mut previous = [None::<Point>; COLUMNS_PER_TASK];
    let mut measured_so_far = [0.0f64; COLUMNS_PER_TASK];
    let mut target_so_far = [0.0f64; COLUMNS_PER_TASK];
    for r in 0..stations {
        let row = r * columns + first_column;
        for b in 0..width {
            if r > 0 && previous[b].is_some() {
                target_so_far[b] +=
                    stretch[r - 1] * reference.at(nodes.station_index[r - 1], first_column + b);
            }
            if !nodes.valid[row + b] {
                continue;
            }
            let p = nodes.measured_at(row + b);
            if let Some(q) = previous[b] {
                measured_so_far[b] += (p - q).norm();
            }
            previous[b] = Some(p);
            block_measured_s[r * width + b] = measured_so_far[b];
            block_target_s[r * width + b] = target_so_far[b];
        }
    }
    let mut lost = Dropped::default();
    for b in 0..width {
        scratch.measured.clear();
        scratch.measured_s.clear();
        scratch.target_s.clear();
        for r in 0..stations {
            let s = scratch.block_measured_s[r * width + b];
            if !s.is_nan() {
                scratch.measured.push(r as u32);
                scratch.measured_s.push(s);
                scratch.target_s.push(scratch.block_target_s[r * width + b]);
            }
        }
        scratch.column.resize(stations, RowSource::default());
        let alignment = match anchor_station {
            Some(station) => Alignment::Station(station),
            None => Alignment::Ends,
        };
        walk_column(
            &scratch.measured,
            &scratch.measured_s,
            &scratch.target_s,
            &mut scratch.column,
            alignment,
        );
        if let (Some(station), true) = (anchor_station, scratch.measured.len() >= MIN_ROW_NODES) {
            let k = nearest_measured(&scratch.measured, station);
            gaps[b] = (scratch.measured[k] as usize).abs_diff(station) as u32;
        }
        for (r, &source) in scratch.column.iter().enumerate() {
            sources[r * width + b] = source;
        }
        lost = lost.add(Dropped::of_column(
            &scratch.column,
            &scratch.measured,
            nodes,
            first_column + b,
        ));
    }
    lost
}

/// A column whose nearest measured node to the anchor station is further than this from it
/// (mm of reference centreline) takes its anchor from a column beside it. The rows at the
/// edge of the camera's view can lose their nodes across the contact (on the synthetic agri
/// point:20 the last row had none over the 280 mm round it), and the node nearest the
/// contact, left where its section put it, was 130–150 mm out: on agri plate:30 and
/// long-cleat:30 such rows came out 2–3 mm along u from the truth, the worst lug walls of
/// both methods.
const MAX_ANCHOR_GAP_MM: f64 = 10.0;
/// How many columns (either way) a column looks for one to borrow its anchor from.
const MAX_BORROW_COLUMNS: usize = 8;
/// [`RowStrain::anchor_gap`] of a column not anchored at the contact.
const NOT_ANCHORED: u32 = u32::MAX;

/// Re-walks the columns anchored too far from the anchor station (`gaps` over `max_gap`) so
/// that, in each run of their nodes between holes longer than that, the node nearest the
/// anchor goes where the nearest well-anchored column's node at that station went (the same
/// fraction of the way between stations): neighbouring rows stretch alike. `lost` (the nodes dropped so far) is returned with those columns' drops redone.
#[allow(clippy::too_many_arguments)]
fn borrow_anchors(
    scratch: &mut BlockScratch,
    sources: &mut [RowSource],
    gaps: &[u32],
    max_gap: u32,
    nodes: &ChartNodes,
    stretch: &[f64],
    reference: &ReferenceRowLengths,
    anchor_station: usize,
    mut lost: Dropped,
) -> Dropped {
    let (stations, columns) = (nodes.station_index.len(), nodes.columns);
    let anchored = |j: usize| gaps[j] <= max_gap;
    for j in 0..columns {
        if gaps[j] == NOT_ANCHORED || anchored(j) {
            continue;
        }
        let Some(lender) = (1..=MAX_BORROW_COLUMNS)
            .flat_map(|d| [j.checked_sub(d), Some(j + d)])
            .flatten()
            .find(|&c| c < columns && anchored(c))
        else {
            continue;
        };
        column_lengths(scratch, nodes, stretch, reference, j);
        for r in 0..stations {
            scratch.column[r] = sources[source_index(stations, columns, r, j)];
        }
        let before = Dropped::of_column(&scratch.column, &scratch.measured, nodes, j);
        scratch.walked.resize(stations, RowSource::default());
        // Each run of nodes between holes longer than `max_gap` is laid out from its own
        // node nearest the anchor: across a long hole the polyline's chord is shorter than
        // the row (by 5 mm over the 280 mm of agri point:20's last row), which would shift
        // the run beyond it.
        let measured = &scratch.measured;
        let mut start = 0;
        while start < measured.len() {
            let mut end = start + 1;
            while end < measured.len() && measured[end] - measured[end - 1] <= max_gap {
                end += 1;
            }
            let run = &measured[start..end];
            let k = start + nearest_measured(run, anchor_station);
            let r = measured[k] as usize;
            let lent = sources[source_index(stations, columns, r, lender)];
            if nodes.valid[r * columns + lender] && lent.from != RowSource::NONE {
                let to_station =
                    lent.from as f64 + lent.t as f64 * (lent.to as f64 - lent.from as f64);
                let offset =
                    arc_length_at(measured, &scratch.measured_s, to_station) - scratch.target_s[k];
                walk_column(
                    measured,
                    &scratch.measured_s,
                    &scratch.target_s,
                    &mut scratch.walked,
                    Alignment::Offset(offset),
                );
                for &r in run {
                    scratch.column[r as usize] = scratch.walked[r as usize];
                }
            }
            start = end;
        }
        for (r, &source) in scratch.column.iter().enumerate() {
            sources[source_index(stations, columns, r, j)] = source;
        }
        lost = lost.without(before).add(Dropped::of_column(
            &scratch.column,
            &scratch.measured,
            nodes,
            j,
        ));
    }
    lost
}

/// Column `j`'s measured stations, their arc lengths along its polyline and the model's
/// (both from its first measured node) into `scratch`, as [`place_block`] finds them for a
/// block of columns.
fn column_lengths(
    scratch: &mut BlockScratch,
    nodes: &ChartNodes,
    stretch: &[f64],
    reference: &ReferenceRowLengths,
    j: usize,
) {
    let stations = nodes.station_index.len();
    scratch.measured.clear();
    scratch.measured_s.clear();
    scratch.target_s.clear();
    scratch.column.resize(stations, RowSource::default());
    let (mut previous, mut measured_so_far, mut target_so_far) = (None::<Point>, 0.0, 0.0);
    for r in 0..stations {
        if r > 0 && previous.is_some() {
            target_so_far += stretch[r - 1] * reference.at(nodes.station_index[r - 1], j);
        }
        let k = r * nodes.columns + j;
        if !nodes.valid[k] {
            continue;
        }
        let p = nodes.measured_at(k);
        if let Some(q) = previous {
            measured_so_far += (p - q).norm();
        }
        previous = Some(p);
        scratch.measured.push(r as u32);
        scratch.measured_s.push(measured_so_far);
        scratch.target_s.push(target_so_far);
    }
}

/// The arc length along a column's polyline at fractional station `station`, linear
/// between its measured nodes (and along the end segments past them).
fn arc_length_at(measured: &[u32], measured_s: &[f64], station: f64) -> f64 {
    let after = measured
        .partition_point(|&r| (r as f64) <= station)
        .clamp(1, measured.len() - 1);
    let (r0, r1) = (measured[after - 1] as f64, measured[after] as f64);
    let (s0, s1) = (measured_s[after - 1], measured_s[after]);
    s0 + (s1 - s0) * (station - r0) / (r1 - r0)
}

/// How a column's model lengths are laid on its polyline.
#[derive(Clone, Copy, Debug)]
enum Alignment {
    /// Scaled to the measured length between the first and last node.
    Ends,
    /// The measured node nearest this station stays.
    Station(usize),
    /// Shifted by this much (mm) along the polyline.
    Offset(f64),
}

/// One column's sources from its measured stations (increasing), their measured arc
/// lengths along the column's polyline and the model's arc lengths (both from the first).
/// The model's lengths are laid on the polyline as `alignment` says (from a node that
/// stays, shifted, or scaled between the ends). Each node then takes the place on the polyline at its
/// model length, up to [`MAX_EXTRAPOLATION_MM`] past either end along the end segment;
/// further, or inside a hole of the row, it is dropped.
fn walk_column(
    measured: &[u32],
    measured_s: &[f64],
    target_s: &[f64],
    sources: &mut [RowSource],
    alignment: Alignment,
) {
    for (r, source) in sources.iter_mut().enumerate() {
        *source = RowSource::stay(r);
    }
    if measured.len() < MIN_ROW_NODES {
        return;
    }
    let (measured_length, model_length) = (
        *measured_s.last().expect("measured"),
        *target_s.last().expect("measured"),
    );
    if !(model_length > 0.0 && measured_length > 0.0 && model_length.is_finite()) {
        return;
    }
    let (scale, offset) = match alignment {
        Alignment::Ends => (measured_length / model_length, 0.0),
        Alignment::Station(station) => {
            let k = nearest_measured(measured, station);
            (1.0, measured_s[k] - target_s[k])
        }
        Alignment::Offset(offset) => (1.0, offset),
    };
    let last_segment = measured.len() - 2;
    // Walk the polyline once: the targets increase along it.
    let mut m = 0;
    for (k, &r) in measured.iter().enumerate() {
        let target = target_s[k] * scale + offset;
        while m < last_segment && measured_s[m + 1] < target {
            m += 1;
        }
        let (s0, s1) = (measured_s[m], measured_s[m + 1]);
        let before = if m == 0 { MAX_EXTRAPOLATION_MM } else { 0.0 };
        let after = if m == last_segment {
            MAX_EXTRAPOLATION_MM
        } else {
            0.0
        };
        if target < s0 - before || target > s1 + after {
            sources[r as usize] = RowSource::dropped();
            continue;
        }
        let t = if s1 > s0 {
            (target - s0) / (s1 - s0)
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

/// The index in `measured` (increasing stations) of the station nearest `station` (the
/// earlier on a tie).
fn nearest_measured(measured: &[u32], station: usize) -> usize {
    let after = measured.partition_point(|&r| (r as usize) < station);
    match (after.checked_sub(1), measured.get(after)) {
        (Some(before), Some(&next))
            if next as usize - station < station - measured[before] as usize =>
        {
            after
        }
        (Some(before), _) => before,
        (None, _) => 0,
    }
}

/// How far past the first or last measured node of a row a node may be placed, along the
/// row's end segment (mm): a node or two of the 1 mm grid, where the rows anchored at the
/// contact come out a little longer than the view.
const MAX_EXTRAPOLATION_MM: f64 = 2.0;
/// A frame whose centreline came in towards the axle by less than this (mm) has no contact
/// to anchor the rows at: they are anchored at their ends.
const MIN_CONTACT_DEFLECTION_MM: f64 = 2.0;

/// The station row at the middle of the contact: the centroid of the stations whose
/// centreline came in towards the axle by more than half the most any did (against the
/// station farthest from it), `None` when none came in by [`MIN_CONTACT_DEFLECTION_MM`].
fn contact_station(station_rho: &[f64]) -> Option<usize> {
    let far = station_rho
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let near = station_rho.iter().copied().fold(f64::INFINITY, f64::min);
    let most = far - near;
    if most.is_nan() || most <= MIN_CONTACT_DEFLECTION_MM {
        return None;
    }
    let (mut sum, mut weight) = (0.0, 0.0);
    for (r, &rho) in station_rho.iter().enumerate() {
        let w = (far - rho - 0.5 * most).max(0.0);
        sum += w * r as f64;
        weight += w;
    }
    (weight > 0.0).then(|| (sum / weight).round() as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    const NEUTRAL_MM: f64 = 3.0;

    /// The bake tests' torus, baked with its arc lengths `NEUTRAL_MM` outside the liner.
    fn neutral_torus_map() -> ThicknessMap {
        let mut params = crate::bake::BakeParams::default();
        params.chart.neutral_offset_mm = NEUTRAL_MM;
        crate::bake::tests::torus_reference(360, 240)
            .bake_with(&params)
            .expect("bake")
            .map
    }

    /// The bake tests' torus liner (tube radius `LINER_RADIUS` round a circle of radius
    /// `CENTRE_RHO`) under a ring 10 mm thick, baked with its arc lengths on the surface
    /// `NEUTRAL_MM` outside: each row's reference lengths round the tyre add up to the neutral
    /// surface's circle at that v, 2π·c·cos ψ (up to 19 mm) longer than the inner one.
    /// (Station by station they do not: the mesh is a polyhedron of 1° facets, whose normals
    /// turn at the facets' edges.)
    #[test]
    fn rows_of_a_map_baked_on_the_neutral_surface_are_measured_there() {
        let map = neutral_torus_map();
        rows_are_measured_on_the_neutral_surface(&map, 300);
        // So are those of the map resampled at the spacing apply finds its chart at (every
        // 2 mm, not on the map's nodes round the tyre): half as many rows.
        let coarse = map.grid().coarsened(2.0).expect("a 1 mm map");
        assert!(coarse.du > 1.9 && coarse.dv > 1.9, "{coarse:?}");
        rows_are_measured_on_the_neutral_surface(&map.resampled(coarse), 150);
    }

    /// More than `min_rows` rows of `map` are checked.
    fn rows_are_measured_on_the_neutral_surface(map: &ThicknessMap, min_rows: usize) {
        use crate::bake::tests::{CENTRE_RHO, LINER_RADIUS};
        use std::f64::consts::{PI, TAU};
        let rows = ReferenceRowLengths::of_map(map);
        let g = map.grid();
        let (mut worst, mut checked) = (0.0f64, 0);
        for j in 0..g.n_v {
            // v is arc length on the neutral surface: ψ = v / (a + c).
            let psi = g.v(j) / (LINER_RADIUS + NEUTRAL_MM);
            if psi.abs() > 0.5 * PI || (0..g.n_u).any(|i| map.inner_at(i, j).is_none()) {
                continue;
            }
            let round: f64 = (0..g.n_u).map(|i| rows.at(i, j)).sum();
            let neutral = TAU * (CENTRE_RHO + (LINER_RADIUS + NEUTRAL_MM) * psi.cos());
            worst = worst.max((round - neutral).abs());
            checked += 1;
        }
        assert!(checked > min_rows, "{checked} rows of {}", g.n_v);
        // The inner circle's is 2π·c·cos ψ ≥ 0 shorter: 18.8 mm on the crown.
        assert!(
            worst < 0.1,
            "worst {worst} mm off the neutral surface's circle"
        );
    }

    /// A frame that is the reference itself, of a map baked on the neutral surface, its rows
    /// anchored at a contact in the middle: measured on the neutral surface, as the
    /// reference's lengths were, every row keeps its nodes. Measured on the inner nodes (the
    /// fault stop 30 found), the rows read up to 0.7 % shorter than the reference says, and
    /// their nodes move along them away from the anchor (about 0.7 mm at 100 stations).
    #[test]
    fn an_unloaded_frame_of_a_neutral_map_keeps_its_nodes() {
        /// Stations of the frame, from the map's first, and the contact's dip in their middle
        /// (mm towards the axle: only the anchor reads it).
        const STATIONS: usize = 200;
        const DIP_MM: f64 = 5.0;
        let map = neutral_torus_map();
        let g = *map.grid();
        let normals = map.inner_normals();
        let mut chart = DeformedChart::default();
        for i in 0..STATIONS {
            for j in 0..g.n_v {
                let node = map.inner_at(i, j).zip(normals[g.index(i, j)]);
                let (p, n) = node.unwrap_or((Point::origin(), Vector::zeros()));
                chart.nodes.inner.push(p);
                chart.nodes.normals.push(n);
                chart.nodes.valid.push(node.is_some());
            }
        }
        let n = chart.nodes.inner.len();
        chart.nodes_valid = chart.nodes.valid.iter().filter(|v| **v).count();
        (chart.nodes.bridged, chart.nodes.beyond_hole) = (vec![false; n], vec![false; n]);
        (chart.nodes.outer, chart.nodes.thickness) = (vec![Point::origin(); n], vec![0.0; n]);
        chart.station_index = (0..STATIONS).collect();
        chart.station_s = (0..STATIONS).map(|i| i as f64 * g.du).collect();
        let middle = STATIONS / 2;
        chart.station_rho = (0..STATIONS)
            .map(|i| 1000.0 - DIP_MM * (1.0 - (i.abs_diff(middle) as f64 / 20.0)).max(0.0))
            .collect();
        let before = chart.nodes.inner.clone();
        let moved = RowStrain::default().apply(
            &mut chart,
            &ReferenceRowLengths::of_map(&map),
            g.du,
            RowAnchor::Contact,
        );
        assert_eq!(moved.anchor_station, Some(middle));
        assert!(
            chart.nodes_valid > 100 * STATIONS,
            "{} nodes",
            chart.nodes_valid
        );
        let worst = (0..n)
            .filter(|&k| chart.nodes.valid[k])
            .map(|k| (chart.nodes.inner[k] - before[k]).norm())
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-6, "a node moved {worst} mm");
        assert_eq!(moved.dropped, 0);
    }

    /// One column's sources the obvious way: its measured nodes `node(r)`, their chord
    /// lengths summed, the model's steps `step(r)` summed from the first measured node.
    fn column_sources(
        stations: usize,
        node: impl Fn(usize) -> Option<Point>,
        step: impl Fn(usize) -> f64,
        anchor_station: Option<usize>,
    ) -> Vec<RowSource> {
        let measured: Vec<u32> = (0..stations)
            .filter(|&r| node(r).is_some())
            .map(|r| r as u32)
            .collect();
        let point = |k: usize| node(measured[k] as usize).expect("measured");
        let measured_s: Vec<f64> = (0..measured.len())
            .map(|k| (1..=k).map(|i| (point(i) - point(i - 1)).norm()).sum())
            .collect();
        let target_s: Vec<f64> = measured
            .iter()
            .map(|&r| (measured[0]..r).map(|q| step(q as usize)).sum())
            .collect();
        let mut sources = vec![RowSource::default(); stations];
        let alignment = match anchor_station {
            Some(station) => Alignment::Station(station),
            None => Alignment::Ends,
        };
        walk_column(&measured, &measured_s, &target_s, &mut sources, alignment);
        sources
    }

    /// A column's sources for measured nodes on a straight line at `positions` (mm along
    /// it, `None` for a hole) and reference steps `steps`.
    fn sources_for(positions: &[Option<f64>], steps: &[f64]) -> Vec<RowSource> {
        anchored_sources(positions, steps, None)
    }

    fn anchored_sources(
        positions: &[Option<f64>],
        steps: &[f64],
        anchor_station: Option<usize>,
    ) -> Vec<RowSource> {
        column_sources(
            positions.len(),
            |r| positions[r].map(|x| Point::new(x, 0.0, 0.0)),
            |r| steps[r],
            anchor_station,
        )
    }

    #[test]
    fn the_block_pass_places_every_column_as_the_obvious_walk_does() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        let (stations, columns) = (57, 37);
        let mut positions = Vec::with_capacity(stations * columns);
        let mut valid = Vec::with_capacity(stations * columns);
        for r in 0..stations {
            for j in 0..columns {
                // A bent, noisy row with holes.
                let x = r as f64 * (1.0 + 0.002 * j as f64);
                positions.push(Point::new(
                    x + rng.random_range(-0.2..0.2),
                    j as f64,
                    0.01 * x * x + rng.random_range(-0.1..0.1),
                ));
                valid.push(rng.random_bool(0.85) && !(20..26).contains(&r) || j == 5);
            }
        }
        let flags: Vec<bool> = (0..stations * columns).map(|k| k % 7 == 0).collect();
        let station_index: Vec<usize> = (0..stations).map(|r| (r + 40) % 60).collect();
        let stretch: Vec<f64> = (0..stations - 1)
            .map(|_| rng.random_range(0.9..1.1))
            .collect();
        let reference = ReferenceRowLengths {
            by_station: (0..60 * columns)
                .map(|_| rng.random_range(0.8..1.2))
                .collect(),
            columns,
            neutral_offset_mm: 0.0,
        };
        let nodes = ChartNodes {
            positions: &positions,
            normals: &[],
            neutral_offset_mm: 0.0,
            valid: &valid,
            bridged: &flags,
            beyond_hole: &flags,
            station_index: &station_index,
            columns,
        };
        for anchor_station in [None, Some(31)] {
            let mut fast = vec![RowSource::default(); stations * columns];
            let mut lost = Dropped::default();
            let mut gaps = vec![NOT_ANCHORED; columns];
            let blocks = fast
                .chunks_mut(COLUMNS_PER_TASK * stations)
                .zip(gaps.chunks_mut(COLUMNS_PER_TASK));
            for (task, (sources, gaps)) in blocks.enumerate() {
                lost = lost.add(place_block(
                    &mut BlockScratch::default(),
                    sources,
                    gaps,
                    task * COLUMNS_PER_TASK,
                    &nodes,
                    &stretch,
                    &reference,
                    anchor_station,
                ));
            }
            let mut dropped = 0;
            for j in 0..columns {
                let slow = column_sources(
                    stations,
                    |r| valid[r * columns + j].then(|| positions[r * columns + j]),
                    |r| stretch[r] * reference.at(station_index[r], j),
                    anchor_station,
                );
                for r in 0..stations {
                    let (f, s) = (fast[source_index(stations, columns, r, j)], slow[r]);
                    let at = format!("{anchor_station:?}, column {j}, station {r}");
                    assert_eq!((f.from, f.to), (s.from, s.to), "{at}");
                    assert!((f.t - s.t).abs() < 1e-5, "{at}: {f:?} {s:?}");
                    dropped += (valid[r * columns + j] && s.from == RowSource::NONE) as usize;
                }
            }
            assert_eq!(lost.nodes, dropped, "{anchor_station:?}");
            assert!(dropped > 0, "the holes drop some nodes");
        }
    }

    #[test]
    fn a_row_anchored_at_the_contact_runs_out_from_it() {
        // Nodes 1 mm apart over 0..=40 mm, the model 1.2 mm a station: anchored at station
        // 20, node r belongs at 20 + 1.2 (r − 20). Past the row's ends by up to 2 mm a node
        // is placed along the end segment; further, it is dropped.
        let positions: Vec<Option<f64>> = (0..=40).map(|i| Some(i as f64)).collect();
        let sources = anchored_sources(&positions, &[1.2; 41], Some(20));
        for (r, s) in sources.iter().enumerate() {
            let expected = 20.0 + 1.2 * (r as f64 - 20.0);
            match place(&positions, *s) {
                Some(x) => {
                    assert!(
                        (x - expected).abs() < 1e-5,
                        "node {r} at {x}, not {expected}"
                    );
                    assert!((-2.0..=42.0).contains(&x), "node {r} at {x}");
                }
                None => assert!(
                    !(-2.0..=42.0).contains(&expected),
                    "node {r} dropped, its place {expected} is near the row"
                ),
            }
        }
        // Nodes 0 and 1 belong at −4.0 and −2.8 mm, node 2 at −1.6; 40 and 39 at 44.0 and
        // 42.8, 38 at 41.6.
        let kept: Vec<bool> = sources.iter().map(|s| s.from != RowSource::NONE).collect();
        assert_eq!(&kept[..3], &[false, false, true]);
        assert_eq!(&kept[38..], &[true, false, false]);
        // A hole at the anchor: the nearest measured node stays.
        let holed: Vec<Option<f64>> = (0..=40)
            .map(|i| (!(19..=21).contains(&i)).then_some(i as f64))
            .collect();
        let sources = anchored_sources(&holed, &[1.0; 41], Some(20));
        for r in [0, 10, 18, 22, 40] {
            let x = place(&holed, sources[r]).expect("kept");
            assert!((x - r as f64).abs() < 1e-9, "node {r} at {x}");
        }
    }

    /// A chart of `stations` × `columns` nodes at `position(r, j)`, those `missing(r, j)`
    /// left out, and a model of 1.2 mm a station in every row.
    struct BorrowCase {
        stations: usize,
        columns: usize,
        positions: Vec<Point>,
        valid: Vec<bool>,
        flags: Vec<bool>,
        station_index: Vec<usize>,
        stretch: Vec<f64>,
        reference: ReferenceRowLengths,
    }

    impl BorrowCase {
        fn new(
            (stations, columns): (usize, usize),
            position: impl Fn(usize, usize) -> Point,
            missing: impl Fn(usize, usize) -> bool,
        ) -> BorrowCase {
            let cells = (0..stations).flat_map(|r| (0..columns).map(move |j| (r, j)));
            BorrowCase {
                stations,
                columns,
                positions: cells.clone().map(|(r, j)| position(r, j)).collect(),
                valid: cells.map(|(r, j)| !missing(r, j)).collect(),
                flags: vec![false; stations * columns],
                station_index: (0..stations).collect(),
                stretch: vec![1.0; stations - 1],
                reference: ReferenceRowLengths {
                    by_station: vec![1.2; stations * columns],
                    columns,
                    neutral_offset_mm: 0.0,
                },
            }
        }

        fn nodes(&self) -> ChartNodes<'_> {
            ChartNodes {
                positions: &self.positions,
                normals: &[],
                neutral_offset_mm: 0.0,
                valid: &self.valid,
                bridged: &self.flags,
                beyond_hole: &self.flags,
                station_index: &self.station_index,
                columns: self.columns,
            }
        }

        /// The first pass anchored at `anchor`: sources, anchor gaps and the nodes dropped.
        fn place(&self, anchor: usize) -> (Vec<RowSource>, Vec<u32>, Dropped) {
            let mut sources = vec![RowSource::default(); self.stations * self.columns];
            let mut gaps = vec![NOT_ANCHORED; self.columns];
            let lost = place_block(
                &mut BlockScratch::default(),
                &mut sources,
                &mut gaps,
                0,
                &self.nodes(),
                &self.stretch,
                &self.reference,
                Some(anchor),
            );
            (sources, gaps, lost)
        }

        /// [`borrow_anchors`] over the first pass's `sources`, with anchors of up to 10
        /// stations.
        fn borrow(
            &self,
            sources: &mut [RowSource],
            gaps: &[u32],
            anchor: usize,
            lost: Dropped,
        ) -> Dropped {
            borrow_anchors(
                &mut BlockScratch::default(),
                sources,
                gaps,
                10,
                &self.nodes(),
                &self.stretch,
                &self.reference,
                anchor,
                lost,
            )
        }

        /// Where row `j`'s node `r` went, in stations of its own row (mm along it when the
        /// nodes are 1 mm apart).
        fn placed(&self, sources: &[RowSource], r: usize, j: usize) -> Option<f64> {
            let row: Vec<Option<f64>> = (0..self.stations)
                .map(|q| self.valid[q * self.columns + j].then_some(q as f64))
                .collect();
            place(
                &row,
                sources[source_index(self.stations, self.columns, r, j)],
            )
        }
    }

    #[test]
    fn a_row_with_no_node_near_the_contact_is_anchored_as_the_row_beside_it() {
        // Straight rows of nodes 1 mm apart, the model 1.2 mm a station, anchored at station
        // 30: node r belongs at 30 + 1.2 (r − 30) in every row. The first two rows have a hole
        // over stations 20..=45, as the rows at the edge of a view lose their nodes across
        // the contact: left alone, their node 19 would stay put and the rest follow it.
        let (stations, columns, anchor) = (60, 6, 30);
        let hole = |r: usize, j: usize| j < 2 && (20..=45).contains(&r);
        let case = BorrowCase::new(
            (stations, columns),
            |r, j| Point::new(r as f64, j as f64, 0.0),
            hole,
        );
        let (mut sources, gaps, lost) = case.place(anchor);
        assert_eq!(&gaps, &[11, 11, 0, 0, 0, 0]);
        let alone = case.placed(&sources, 10, 0);
        assert!((alone.expect("kept") - 8.2).abs() < 1e-5, "{alone:?}");
        let lost = case.borrow(&mut sources, &gaps, anchor, lost);
        let mut dropped = 0;
        for j in 0..columns {
            for r in (0..stations).filter(|&r| !hole(r, j)) {
                let expected = 30.0 + 1.2 * (r as f64 - 30.0);
                match case.placed(&sources, r, j) {
                    Some(x) => assert!((x - expected).abs() < 1e-5, "row {j} node {r} at {x}"),
                    None => {
                        assert!(!(-2.0..=61.0).contains(&expected), "row {j} node {r}");
                        dropped += 1;
                    }
                }
            }
        }
        // Four nodes past each end of every row.
        assert_eq!((dropped, lost.nodes), (48, 48));
    }

    #[test]
    fn each_run_of_a_row_across_a_long_hole_borrows_its_own_anchor() {
        // Rows bent round a 60 mm radius, nodes 1 mm apart along the arc, the model 1.2 mm a
        // station, anchored at station 30: node r belongs 30 + 1.2 (r − 30) mm along the arc.
        // The first two rows have a hole over stations 12..=50, whose chord is 0.7 mm shorter
        // than the arc: laid out from one node, the run beyond the hole came out that far off.
        let (stations, columns, anchor, radius) = (60, 6, 30, 60.0);
        let hole = |r: usize, j: usize| j < 2 && (12..=50).contains(&r);
        let case = BorrowCase::new(
            (stations, columns),
            |r, j| {
                let angle = r as f64 / radius;
                Point::new(radius * angle.sin(), radius * (1.0 - angle.cos()), j as f64)
            },
            hole,
        );
        let (mut sources, gaps, lost) = case.place(anchor);
        case.borrow(&mut sources, &gaps, anchor, lost);
        for j in 0..2 {
            // Arc length along the row is the station number.
            for r in (0..stations).filter(|&r| !hole(r, j)) {
                let expected = 30.0 + 1.2 * (r as f64 - 30.0);
                if let Some(x) = case.placed(&sources, r, j) {
                    assert!(
                        (x - expected).abs() < 2e-3,
                        "row {j} node {r} at {x}, not {expected}"
                    );
                }
            }
            // The run beyond the hole is there: node 51 belongs at 55.2 mm.
            assert!(case.placed(&sources, 51, j).is_some(), "row {j}");
        }
    }

    #[test]
    fn the_contact_is_where_the_centreline_came_in_most() {
        // A flat patch 40 mm below a 500 mm radius around station 70 of 100, not centred
        // in the view.
        let rho: Vec<f64> = (0..100)
            .map(|r| 500.0 - (40.0 - 0.05 * (r as f64 - 70.0).powi(2)).max(0.0))
            .collect();
        assert_eq!(contact_station(&rho), Some(70));
        // Unloaded (noise well under the 2 mm a contact needs): no anchor.
        let round: Vec<f64> = (0..100).map(|r| 500.0 + 0.3 * (r as f64).sin()).collect();
        assert_eq!(contact_station(&round), None);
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
