//! Normals of the nodes at the rim of a hole, from the node positions around them.
//!
//! Next to a hole in the cloud the chart's derivatives of the smoothed surface go wrong: on
//! the synthetic agri plate:40 the normals of the nodes within a few mm of a hole's rim
//! differed from the cloud's own (a plane through its points within 6 mm) by 8–15°, against
//! about 1° elsewhere, and a 30–42 mm lug offset along such a normal landed 3–10 mm off along
//! its wall. The positions of those nodes are right (0.6 mm from the cloud), so their normal
//! is taken from them: the plane through the valid nodes of the window around the node,
//! fitted as a linear function of the grid offsets (two tangents, their cross product).
//!
//! The surface grid now refits the cells at a rim as local planes (`SurfaceGrid`'s
//! lopsided cells), which took most of that tilt out (11.5° → 2.7° within 1.5 mm of the rim
//! on plate:40); this pass still mends what is left: without it the shell's worst lug-wall
//! vertices at rims were 7–8 mm off on the agri lat-cleat:30 and plate:30, against 4–5 mm.

use crate::geometry::{Point, Vector};
use nalgebra::Matrix3;
use rayon::prelude::*;

/// A valid node this many nodes or fewer from an invalid one of the grid, along u or v, is at
/// a rim.
const RIM_REACH: usize = 4;
/// Half-width (nodes) of the window the plane is fitted to: ±3 mm on the 1 mm map grid.
const WINDOW: usize = 3;
/// Fewest valid nodes in the window for a plane.
const MIN_WINDOW_NODES: usize = 8;

/// The nodes of one frame's chart that [`RimNormals::apply`] reads and writes: `stations ×
/// columns`, station-major.
pub struct RimNodes<'a> {
    pub positions: &'a [Point],
    pub normals: &'a mut [Vector],
    pub outer: &'a mut [Point],
    pub thickness: &'a [f32],
    pub valid: &'a [bool],
    pub stations: usize,
    pub columns: usize,
}

/// The pass's buffers, reused frame after frame.
#[derive(Clone, Debug, Default)]
pub struct RimNormals {
    /// Whether each node is at a rim.
    at_rim: Vec<bool>,
    /// Per column, nodes since the last invalid one along u (a sweep's state).
    since_invalid: Vec<u8>,
    fixes: Vec<(usize, Vector)>,
}

impl RimNormals {
    /// Gives every valid node at a rim the normal of the plane through its neighbours and
    /// offsets it again by its thickness. Returns how many nodes it changed.
    pub fn apply(&mut self, nodes: RimNodes) -> usize {
        let (stations, columns) = (nodes.stations, nodes.columns);
        let n = stations * columns;
        if n == 0 || nodes.positions.len() != n {
            return 0;
        }
        self.mark_rims(nodes.valid, stations, columns);
        let at_rim = &self.at_rim;
        let (positions, valid, normals) = (nodes.positions, nodes.valid, &*nodes.normals);
        self.fixes.clear();
        self.fixes.par_extend(
            (0..n)
                .into_par_iter()
                .filter(|&k| at_rim[k])
                .filter_map(|k| {
                    let normal = window_normal(positions, valid, stations, columns, k)?;
                    // Keep the chart's side: inner → outer.
                    let normal = if normal.dot(&normals[k]) < 0.0 {
                        -normal
                    } else {
                        normal
                    };
                    Some((k, normal))
                }),
        );
        for &(k, normal) in &self.fixes {
            nodes.normals[k] = normal;
            nodes.outer[k] = nodes.positions[k] + normal * nodes.thickness[k] as f64;
        }
        self.fixes.len()
    }

    /// `at_rim[k]`: node k is valid and an invalid node lies within [`RIM_REACH`] of it along
    /// its station (v) or its column (u), inside the grid. Four sweeps of the distance to
    /// the last invalid node seen (along the stations and back, then along each station and
    /// back), each a pass over contiguous memory: looking up the 16 neighbours of every node
    /// took twice as long as all the window fits.
    fn mark_rims(&mut self, valid: &[bool], stations: usize, columns: usize) {
        let n = stations * columns;
        self.at_rim.clear();
        self.at_rim.resize(n, false);
        // Along u, over the stations and back, per column.
        self.since_invalid.resize(columns, FAR);
        let rows = || valid.chunks(columns);
        mark_along_u(
            &mut self.since_invalid,
            rows().zip(self.at_rim.chunks_mut(columns)),
        );
        mark_along_u(
            &mut self.since_invalid,
            rows().zip(self.at_rim.chunks_mut(columns)).rev(),
        );
        // Along v, station by station, in parallel.
        self.at_rim
            .par_chunks_mut(columns)
            .zip(valid.par_chunks(columns))
            .for_each(|(rim, valid)| {
                let mut since = FAR;
                for (at_rim, &v) in rim.iter_mut().zip(valid) {
                    step_since_invalid(&mut since, v);
                    *at_rim |= since as usize <= RIM_REACH;
                }
                since = FAR;
                for (at_rim, &v) in rim.iter_mut().zip(valid).rev() {
                    step_since_invalid(&mut since, v);
                    *at_rim = v && (*at_rim || since as usize <= RIM_REACH);
                }
            });
    }
}

/// Nodes since the last invalid one, saturating: no invalid node yet, or one further than
/// any reach, is `FAR`.
const FAR: u8 = u8::MAX;

/// One node further along a sweep: its count of nodes since the last invalid one.
fn step_since_invalid(since: &mut u8, valid: bool) {
    *since = if valid { since.saturating_add(1) } else { 0 };
}

/// One sweep along u over `rows` (each station's valid flags and rim marks, in the order
/// given): marks the nodes within [`RIM_REACH`] of the last invalid node of their column
/// before them. `since` holds each column's count.
fn mark_along_u<'a>(since: &mut [u8], rows: impl Iterator<Item = (&'a [bool], &'a mut [bool])>) {
    since.fill(FAR);
    for (valid, rim) in rows {
        for ((since, &v), at_rim) in since.iter_mut().zip(valid).zip(rim) {
            step_since_invalid(since, v);
            *at_rim |= *since as usize <= RIM_REACH;
        }
    }
}

/// The unit normal of the plane through the valid nodes of the window around node `k`:
/// positions fitted as P0 + a·dr + b·dj over the window's station and column offsets,
/// normal a × b (`None` with too few nodes or a degenerate fit). The normal equations are
/// summed as scalars, not as a 3 × 3 outer product per node.
fn window_normal(
    positions: &[Point],
    valid: &[bool],
    stations: usize,
    columns: usize,
    k: usize,
) -> Option<Vector> {
    let (r, j) = (k / columns, k % columns);
    let (r0, r1) = (r.saturating_sub(WINDOW), (r + WINDOW).min(stations - 1));
    let (j0, j1) = (j.saturating_sub(WINDOW), (j + WINDOW).min(columns - 1));
    let origin = positions[k];
    // Sums over the window of 1, dr, dj, dr², dr·dj, dj², and of p, dr·p, dj·p.
    let (mut n, mut sr, mut sj, mut srr, mut srj, mut sjj) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut sp, mut srp, mut sjp) = (Vector::zeros(), Vector::zeros(), Vector::zeros());
    for rr in r0..=r1 {
        let dr = rr as f64 - r as f64;
        for jj in j0..=j1 {
            let m = rr * columns + jj;
            if !valid[m] {
                continue;
            }
            let dj = jj as f64 - j as f64;
            let p = positions[m] - origin;
            n += 1.0;
            sr += dr;
            sj += dj;
            srr += dr * dr;
            srj += dr * dj;
            sjj += dj * dj;
            sp += p;
            srp += p * dr;
            sjp += p * dj;
        }
    }
    if n < MIN_WINDOW_NODES as f64 {
        return None;
    }
    let inverse = Matrix3::new(n, sr, sj, sr, srr, srj, sj, srj, sjj).try_inverse()?;
    // Rows 1 and 2 of the inverse give each axis's coefficients of dr and dj.
    let coefficients =
        |row: usize| sp * inverse[(row, 0)] + srp * inverse[(row, 1)] + sjp * inverse[(row, 2)];
    let (along_u, along_v) = (coefficients(1), coefficients(2));
    along_u.cross(&along_v).try_normalize(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A node grid on the plane z = 0.2·x + 0.1·y (x along stations, y along columns, 1 mm),
    /// with a hole.
    fn tilted_plane(stations: usize, columns: usize) -> (Vec<Point>, Vec<bool>) {
        let mut positions = Vec::new();
        let mut valid = Vec::new();
        for r in 0..stations {
            for j in 0..columns {
                let (x, y) = (r as f64, j as f64);
                positions.push(Point::new(x, y, 0.2 * x + 0.1 * y));
                let in_hole = (x - 15.0).powi(2) + (y - 12.0).powi(2) < 25.0;
                valid.push(!in_hole);
            }
        }
        (positions, valid)
    }

    #[test]
    fn nodes_at_a_rim_get_the_plane_of_their_neighbours() {
        let (stations, columns) = (30, 25);
        let (positions, valid) = tilted_plane(stations, columns);
        let truth = Vector::new(-0.2, -0.1, 1.0).normalize();
        // The chart's normals are 10° off everywhere; only the rim's are mended.
        let wrong =
            nalgebra::Rotation3::from_axis_angle(&Vector::y_axis(), 10f64.to_radians()) * truth;
        let mut normals = vec![wrong; stations * columns];
        let mut outer = vec![Point::origin(); stations * columns];
        let thickness = vec![30.0f32; stations * columns];
        let changed = RimNormals::default().apply(RimNodes {
            positions: &positions,
            normals: &mut normals,
            outer: &mut outer,
            thickness: &thickness,
            valid: &valid,
            stations,
            columns,
        });
        assert!(changed > 20, "{changed} rim nodes");
        let mut rim = 0;
        for k in 0..stations * columns {
            let (r, j) = ((k / columns) as f64, (k % columns) as f64);
            let from_hole = ((r - 15.0).powi(2) + (j - 12.0).powi(2)).sqrt() - 5.0;
            if !valid[k] {
                continue;
            }
            if normals[k] != wrong {
                rim += 1;
                assert!(
                    normals[k].dot(&truth) > 1.0 - 1e-9,
                    "node {k}: {:?}",
                    normals[k]
                );
                let expected = positions[k] + truth * 30.0;
                assert!((outer[k] - expected).norm() < 1e-6, "node {k}");
                assert!(
                    from_hole < RIM_REACH as f64 + 1.0,
                    "node {k} is not at the rim"
                );
            } else {
                assert!(
                    from_hole > 1.0,
                    "node {k}, {from_hole} mm from the hole, was left"
                );
            }
        }
        assert_eq!(rim, changed);
    }

    /// The obvious versions: every node's neighbours within reach looked at one by one, and
    /// the window's least squares as a 3 × 3 system of outer products.
    fn obvious_rims(valid: &[bool], stations: usize, columns: usize) -> Vec<bool> {
        let mut rim = vec![false; stations * columns];
        for r in 0..stations {
            for j in 0..columns {
                let k = r * columns + j;
                if !valid[k] {
                    continue;
                }
                for rr in r.saturating_sub(RIM_REACH)..=(r + RIM_REACH).min(stations - 1) {
                    for jj in j.saturating_sub(RIM_REACH)..=(j + RIM_REACH).min(columns - 1) {
                        let on_a_line = rr == r || jj == j;
                        if on_a_line && !valid[rr * columns + jj] {
                            rim[k] = true;
                        }
                    }
                }
            }
        }
        rim
    }

    fn obvious_window_normal(
        positions: &[Point],
        valid: &[bool],
        stations: usize,
        columns: usize,
        k: usize,
    ) -> Option<Vector> {
        let (r, j) = (k / columns, k % columns);
        let mut design = Matrix3::<f64>::zeros();
        let mut rhs = [nalgebra::Vector3::<f64>::zeros(); 3];
        let mut count = 0;
        for rr in r.saturating_sub(WINDOW)..=(r + WINDOW).min(stations - 1) {
            for jj in j.saturating_sub(WINDOW)..=(j + WINDOW).min(columns - 1) {
                let m = rr * columns + jj;
                if !valid[m] {
                    continue;
                }
                let basis = nalgebra::Vector3::new(1.0, rr as f64 - r as f64, jj as f64 - j as f64);
                design += basis * basis.transpose();
                let p = positions[m] - positions[k];
                for axis in 0..3 {
                    rhs[axis] += basis * p[axis];
                }
                count += 1;
            }
        }
        if count < MIN_WINDOW_NODES {
            return None;
        }
        let inverse = design.try_inverse()?;
        let c = rhs.map(|b| inverse * b);
        let along_u = Vector::new(c[0][1], c[1][1], c[2][1]);
        let along_v = Vector::new(c[0][2], c[1][2], c[2][2]);
        along_u.cross(&along_v).try_normalize(1e-12)
    }

    #[test]
    fn rims_and_window_normals_match_the_obvious_versions() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (stations, columns) = (40, 33);
        for round in 0..5 {
            // Random holes of a few nodes and a rough, curved surface.
            let valid: Vec<bool> = (0..stations * columns)
                .map(|_| rng.random::<f64>() > 0.04 * round as f64)
                .collect();
            let positions: Vec<Point> = (0..stations * columns)
                .map(|k| {
                    let (x, y) = ((k / columns) as f64, (k % columns) as f64);
                    Point::new(x, y, 0.01 * x * x - 0.02 * y + rng.random::<f64>() * 0.3)
                })
                .collect();
            let mut pass = RimNormals::default();
            pass.mark_rims(&valid, stations, columns);
            assert_eq!(
                pass.at_rim,
                obvious_rims(&valid, stations, columns),
                "round {round}"
            );
            for k in 0..stations * columns {
                let fast = window_normal(&positions, &valid, stations, columns, k);
                let slow = obvious_window_normal(&positions, &valid, stations, columns, k);
                match (fast, slow) {
                    (Some(a), Some(b)) => assert!((a - b).norm() < 1e-9, "node {k}: {a} {b}"),
                    (a, b) => assert_eq!(a.is_some(), b.is_some(), "node {k}"),
                }
            }
        }
    }

    #[test]
    fn a_grid_without_holes_is_left_alone() {
        let (stations, columns) = (12, 10);
        let positions: Vec<Point> = (0..stations * columns)
            .map(|k| Point::new((k / columns) as f64, (k % columns) as f64, 0.0))
            .collect();
        let valid = vec![true; stations * columns];
        let mut normals = vec![Vector::new(0.3, 0.0, 1.0).normalize(); stations * columns];
        let before = normals.clone();
        let mut outer = vec![Point::origin(); stations * columns];
        let changed = RimNormals::default().apply(RimNodes {
            positions: &positions,
            normals: &mut normals,
            outer: &mut outer,
            thickness: &vec![1.0; stations * columns],
            valid: &valid,
            stations,
            columns,
        });
        assert_eq!(changed, 0);
        assert_eq!(normals, before);
    }
}
