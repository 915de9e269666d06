//! The deformed chart carried from the spacing the cloud resolves to the map's finer nodes.
//!
//! The frame's surface is the cloud binned and smoothed on 2 mm cells
//! ([`super::surface_grid::SurfaceGridSettings`]), so a chart found on it at 1 mm samples
//! nothing a 2 mm one does not have, while the node passes (sections, rows, rim normals)
//! cost four times as much: on the synthetic agri frame about 7 ms of a 1 mm map's frame
//! against 2 ms at 2 mm. The map's thickness does have detail at its own spacing (the lug
//! walls), so the chart is found on a coarser grid ([`super::ApplySettings::chart_spacing_mm`])
//! and carried to the map's nodes here, where each is offset by its own thickness.
//!
//! Between two chart nodes, along each axis in turn (v at the coarse stations, then u), a
//! node takes the chord between them raised along their mean normal by
//! `t(1 − t)/2 · (p₁ − p₀)·(n₁ − n₀)`: the quadratic whose turn matches the two normals'
//! (a circular bend to second order; the straight chord misses a bend of radius R by
//! h²/8R, 0.05 mm for a 10 mm bend at 2 mm). Its normal is the two normals' blend, made unit.
//! A fine node needs the chart nodes it lies between (so a hole or the view's edge takes up
//! to one chart spacing less of the map's nodes) and a thickness of its own; its flags and
//! fit residual are those of the nearest chart node.

use super::deformed_chart::{DeformedChart, NodeCounts, NodeGrid, NodeOffset};
use super::estimator::FrameEstimate;
use crate::geometry::{Point, Vector};
use rayon::prelude::*;

/// One node interpolated between chart nodes. Its normal is not yet made unit: a blend of
/// unit normals is shorter by the cosine of half their angle (under 1e-4 between neighbours),
/// which the curvature term below does not feel, so only the last pass normalises.
#[derive(Clone, Copy, Debug)]
struct Carried {
    position: Point,
    normal: Vector,
    valid: bool,
}

impl Default for Carried {
    fn default() -> Self {
        Carried {
            position: Point::origin(),
            normal: Vector::zeros(),
            valid: false,
        }
    }
}

/// Where a fine node lies between two chart nodes: the first one and the share `t ∈ [0, 1]`
/// towards the next.
#[derive(Clone, Copy, Debug)]
struct Between {
    first: usize,
    t: f64,
}

impl Between {
    /// `x` in chart spacings from chart node 0, among `count ≥ 2` chart nodes.
    fn at(x: f64, count: usize) -> Between {
        let first = (x.floor().max(0.0) as usize).min(count - 2);
        Between {
            first,
            t: (x - first as f64).clamp(0.0, 1.0),
        }
    }

    /// The nearer of the two chart nodes.
    fn nearest(&self) -> usize {
        self.first + usize::from(self.t >= 0.5)
    }
}

/// The two nodes `a`, `b` blended at `t` (see the module docs); invalid unless each node
/// with a share in it is valid.
#[inline(always)]
fn carry(a: &Carried, b: &Carried, t: f64) -> Carried {
    let valid = (t == 1.0 || a.valid) && (t == 0.0 || b.valid);
    if !valid {
        return Carried::default();
    }
    let chord = b.position - a.position;
    let turn = chord.dot(&(b.normal - a.normal));
    let bow = 0.25 * t * (1.0 - t) * turn;
    Carried {
        position: a.position + chord * t + (a.normal + b.normal) * bow,
        normal: a.normal * (1.0 - t) + b.normal * t,
        valid,
    }
}

/// Scratch for carrying a chart to a finer grid, reused frame after frame.
#[derive(Clone, Debug, Default)]
pub struct FineNodes {
    /// Per fine column: between which chart columns it lies.
    columns: Vec<Between>,
    /// The chart carried along v: per chart station, per fine column.
    along_v: Vec<Carried>,
    /// Per fine station of the frame: its map station and between which chart stations.
    stations: Vec<(usize, Between)>,
}

impl FineNodes {
    /// Carries `chart` (found on `coarse`) to the nodes of `fine` into `out`'s per-node
    /// buffers and stations, each node offset by its thickness in `offset`.
    pub fn carry(
        &mut self,
        chart: &DeformedChart,
        coarse: &NodeGrid,
        fine: &NodeGrid,
        offset: NodeOffset,
        out: &mut FrameEstimate,
    ) -> NodeCounts {
        let (chart_rows, chart_columns) = (chart.station_index.len(), coarse.columns);
        let columns = fine.columns;
        out.columns = columns;
        out.stations.clear();
        self.stations.clear();
        if chart_rows >= 2 && chart_columns >= 2 {
            // The chart's stations run on from its first one, round the seam if they cross it.
            let first_u = chart.station_index[0] as f64 * coarse.du;
            let last_u = first_u + (chart_rows - 1) as f64 * coarse.du;
            let slack = 1e-9 * fine.du;
            let from = ((first_u - slack) / fine.du).ceil() as i64;
            let to = ((last_u + slack) / fine.du).floor() as i64;
            for i in from..=to {
                let x = (i as f64 * fine.du - first_u) / coarse.du;
                self.stations.push((
                    i.rem_euclid(fine.stations as i64) as usize,
                    Between::at(x, chart_rows),
                ));
            }
        }
        out.stations.extend(self.stations.iter().map(|s| s.0));
        let n = self.stations.len() * columns;
        out.nodes.resize(n);
        if n == 0 {
            return NodeCounts::default();
        }

        self.columns.clear();
        self.columns.extend((0..columns).map(|j| {
            let v = fine.v_start + j as f64 * fine.dv;
            Between::at((v - coarse.v_start) / coarse.dv, chart_columns)
        }));
        // Along v, at each chart station.
        self.along_v
            .resize(chart_rows * columns, Carried::default());
        let node = |k: usize| Carried {
            position: chart.nodes.inner[k],
            normal: chart.nodes.normals[k],
            valid: chart.nodes.valid[k],
        };
        let between_columns = &self.columns;
        self.along_v
            .par_chunks_mut(columns)
            .enumerate()
            .for_each(|(r, row)| {
                for (c, b) in row.iter_mut().zip(between_columns) {
                    let k = r * chart_columns + b.first;
                    *c = carry(&node(k), &node(k + 1), b.t);
                }
            });
        // Along u, at each fine station, then offset.
        let along_v = &self.along_v;
        let stations = &self.stations;
        out.nodes
            .par_chunks_mut(columns)
            .enumerate()
            .map(|(f, row)| {
                let (station, b) = stations[f];
                let (below, above) = (
                    &along_v[b.first * columns..(b.first + 1) * columns],
                    &along_v[(b.first + 1) * columns..(b.first + 2) * columns],
                );
                let nearest_row = b.nearest() * chart_columns;
                let row_offset = offset.row(station, columns);
                let mut counts = NodeCounts::default();
                for j in 0..columns {
                    let carried = carry(&below[j], &above[j], b.t);
                    let t = row_offset.at(j);
                    let normal = carried.normal.try_normalize(0.0);
                    let (Some(t), Some(normal), true) = (t, normal, carried.valid) else {
                        row.valid[j] = false;
                        row.thickness[j] = f32::NAN;
                        continue;
                    };
                    row.valid[j] = true;
                    row.thickness[j] = t;
                    row.inner[j] = carried.position;
                    row.normals[j] = normal;
                    row.outer[j] = carried.position + normal * t as f64;
                    let k = nearest_row + between_columns[j].nearest();
                    row.bridged[j] = chart.nodes.bridged[k];
                    row.beyond_hole[j] = chart.nodes.beyond_hole[k];
                    row.quality[j] = chart.nodes.quality[k];
                    counts.valid += 1;
                    counts.bridged += usize::from(row.bridged[j]);
                    counts.beyond_hole += usize::from(row.beyond_hole[j]);
                }
                counts
            })
            .reduce(NodeCounts::default, |mut a, b| {
                a += b;
                a
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(position: Point, normal: Vector) -> Carried {
        Carried {
            position,
            normal,
            valid: true,
        }
    }

    #[test]
    fn a_node_between_two_on_a_circle_lies_on_the_circle() {
        // A 10 mm bend, nodes 2 mm apart: the chord is 0.05 mm inside it, the carried node
        // on it to a few µm.
        const RADIUS_MM: f64 = 10.0;
        let half_angle = 1.0 / RADIUS_MM;
        let on_circle = |a: f64| {
            let normal = Vector::new(a.sin(), a.cos(), 0.0);
            node(Point::from(normal * RADIUS_MM), normal)
        };
        let (a, b) = (on_circle(-half_angle), on_circle(half_angle));
        for t in [0.0, 0.1, 0.25, 0.5, 0.8, 1.0] {
            let c = carry(&a, &b, t);
            let off_circle = (c.position.coords.norm() - RADIUS_MM).abs();
            assert!(off_circle < 5e-4, "t {t}: {off_circle} mm off the circle");
            if t == 0.5 {
                let chord = a.position + (b.position - a.position) * t;
                assert!(
                    RADIUS_MM - chord.coords.norm() > 0.04,
                    "the chord is inside"
                );
            }
            let radial = c.position.coords.normalize();
            let normal = c.normal.normalize();
            assert!((normal - radial).norm() < 1e-3, "t {t}: normal {normal}");
        }
    }

    #[test]
    fn a_node_needs_the_nodes_it_lies_between() {
        let p = |x: f64| node(Point::new(x, 0.0, 0.0), Vector::z());
        let mut hole = p(2.0);
        hole.valid = false;
        assert!(!carry(&p(0.0), &hole, 0.5).valid);
        assert!(carry(&p(0.0), &hole, 0.0).valid);
        assert!(!carry(&hole, &p(0.0), 0.0).valid);
        assert!(carry(&hole, &p(0.0), 1.0).valid);
        let c = carry(&p(0.0), &p(2.0), 0.25);
        assert!((c.position - Point::new(0.5, 0.0, 0.0)).norm() < 1e-12);
    }
}
