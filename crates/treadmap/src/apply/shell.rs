//! Shell transfer: every vertex of the reference outer mesh expressed once in shell
//! coordinates over the reference inner surface — the grid cell (i, j), the position (s, t)
//! inside it and the height h along the interpolated normal — and carried through each
//! frame's deformation: X' = P'(s, t) + h · N'(s, t) over the deformed nodes. Lug walls and
//! edges stay as sharp as the reference mesh, which a per-node scalar map cannot do. The
//! heights are denoised the way the bake denoised the map (see `bake::denoise`): the mesh
//! carries the reference scan's noise on every vertex.

use super::bulge::{LugColumns, PressedVertex};
use super::estimator::FrameEstimate;
use super::obstacle::{COMPRESSION_FIELD, Obstacle, Oriented, PressSummary, PressTally};
use crate::bake::{DenoiseSummary, ThicknessMap, denoise_scattered};
use crate::chart::ChartGrid;
use crate::geometry::{Point, PointCloud, ScalarField, ScalarType, TriangleMesh, Vector, bilinear};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Isometry3, Matrix3};
use rayon::prelude::*;

/// Newton steps per cell before moving to the neighbouring cell.
const NEWTON_STEPS: usize = 8;
/// Cells a solve may walk through from its start.
const MAX_CELL_MOVES: usize = 12;
/// Converged when the residual is below this (mm).
const TOLERANCE_MM: f64 = 1e-7;
/// A vertex below the inner surface by more than this is not on the outer surface (mm).
const MAX_DEPTH_MM: f64 = 1.0;

/// Why shell coordinates could not be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ShellError {
    #[error("the reference outer mesh has no faces")]
    NoFaces,
    #[error(
        "only {found} of {total} vertices of the reference outer mesh lie over the map's inner surface: \
         is it the outer surface of the reference this map was baked from, in its scanner frame?"
    )]
    NotOverMap { found: usize, total: usize },
}

/// The reference outer mesh in shell coordinates.
#[derive(Clone, Debug)]
pub struct ShellCoordinates {
    /// Per kept vertex: cell column and row (lower-left node), position in the cell, height.
    cell: Vec<[u32; 2]>,
    st: Vec<[f32; 2]>,
    h: Vec<f32>,
    /// Faces of the outer mesh between kept vertices (indices into the kept vertices).
    faces: Vec<[u32; 3]>,
    /// What was done about the reference scan's noise in the heights.
    denoise: Option<DenoiseSummary>,
    /// Each vertex's lug column and wall, for the bulge of pressed lugs.
    lugs: LugColumns,
    /// The kept vertices, and the faces by their first vertex, grouped by their cell's map
    /// column.
    vertices_by_column: ByColumn,
    faces_by_column: ByColumn,
}

/// Ids grouped by the map column (u cell) they lie in, so that a frame visits only what its
/// view covers: a camera's view is a few hundred mm of a tyre's 2–3 m, and walking the
/// whole reference mesh every frame cost more than the rest of the shell's frame.
#[derive(Clone, Debug, Default)]
struct ByColumn {
    /// Ids grouped by column, ascending within each.
    ids: Vec<u32>,
    /// `ids[start[i]..start[i + 1]]` are column i's.
    start: Vec<u32>,
}

impl ByColumn {
    /// `column_of[id]` is id's column, below `columns`.
    fn new(column_of: &[u32], columns: usize) -> ByColumn {
        let mut start = vec![0u32; columns + 1];
        for &c in column_of {
            start[c as usize + 1] += 1;
        }
        for i in 0..columns {
            start[i + 1] += start[i];
        }
        let mut next = start.clone();
        let mut ids = vec![0u32; column_of.len()];
        for (id, &c) in column_of.iter().enumerate() {
            ids[next[c as usize] as usize] = id as u32;
            next[c as usize] += 1;
        }
        ByColumn { ids, start }
    }

    /// The ids in `columns`, ascending: marked in a bit set and read back in order (sorting
    /// them made a frame without an obstacle slower than walking the whole mesh had).
    fn gather(&self, columns: &[usize]) -> Vec<u32> {
        const BITS: usize = u64::BITS as usize;
        let mut marked = vec![0u64; self.ids.len().div_ceil(BITS)];
        let mut count = 0;
        for &i in columns {
            let column = &self.ids[self.start[i] as usize..self.start[i + 1] as usize];
            count += column.len();
            for &id in column {
                marked[id as usize / BITS] |= 1 << (id as usize % BITS);
            }
        }
        let mut ids = Vec::with_capacity(count);
        for (w, &word) in marked.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                ids.push((w * BITS) as u32 + bits.trailing_zeros());
                bits &= bits - 1;
            }
        }
        ids
    }
}

struct Reference<'a> {
    map: &'a ThicknessMap,
    normals: &'a [Option<Vector>],
    grid: ChartGrid,
}

impl Reference<'_> {
    /// Corner positions and normals of cell (i, j), if all four nodes have surface.
    fn cell(&self, i: usize, j: usize) -> Option<([Vector; 4], [Vector; 4])> {
        if j + 1 >= self.grid.n_v {
            return None;
        }
        let i1 = (i + 1) % self.grid.n_u;
        let corners = [(i, j), (i1, j), (i, j + 1), (i1, j + 1)];
        let mut p = [Vector::zeros(); 4];
        let mut n = [Vector::zeros(); 4];
        for (c, &(a, b)) in corners.iter().enumerate() {
            p[c] = self.map.inner_at(a, b)?.coords;
            n[c] = self.normals[self.grid.index(a, b)]?;
        }
        Some((p, n))
    }

    /// Solves X = P(s, t) + h N(s, t) from cell (i, j), walking to neighbouring cells when
    /// (s, t) leaves [0, 1]². Returns the cell, (s, t) and h.
    fn solve(&self, x: &Point, mut i: usize, mut j: usize) -> Option<ShellFoot> {
        let (mut s, mut t) = (0.5, 0.5);
        for _ in 0..MAX_CELL_MOVES {
            let (p, n) = self.cell(i, j)?;
            let mut h = (x.coords - bilinear(p, s, t)).dot(&bilinear(n, s, t));
            let mut converged = false;
            for _ in 0..NEWTON_STEPS {
                let pos = bilinear(p, s, t);
                let nor = bilinear(n, s, t);
                let f = pos + nor * h - x.coords;
                if f.norm() < TOLERANCE_MM {
                    converged = true;
                    break;
                }
                let ds = (p[1] - p[0]) * (1.0 - t) + (p[3] - p[2]) * t;
                let dt = (p[2] - p[0]) * (1.0 - s) + (p[3] - p[1]) * s;
                let dns = (n[1] - n[0]) * (1.0 - t) + (n[3] - n[2]) * t;
                let dnt = (n[2] - n[0]) * (1.0 - s) + (n[3] - n[1]) * s;
                let jac = Matrix3::from_columns(&[ds + dns * h, dt + dnt * h, nor]);
                let step = jac.lu().solve(&(-f))?;
                s += step.x;
                t += step.y;
                h += step.z;
                if !(-0.5..=1.5).contains(&s) || !(-0.5..=1.5).contains(&t) {
                    break;
                }
            }
            let inside = (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t);
            if inside {
                // Inside its own cell: either the answer, or a cell where Newton fails.
                return converged.then_some(ShellFoot {
                    cell: [i as u32, j as u32],
                    st: [s, t],
                    height_mm: h,
                });
            }
            // Move one cell towards where (s, t) points and start again in its middle.
            let n_u = self.grid.n_u;
            if s < 0.0 {
                i = (i + n_u - 1) % n_u;
            } else if s > 1.0 {
                i = (i + 1) % n_u;
            }
            if t < 0.0 {
                j = j.checked_sub(1)?;
            } else if t > 1.0 {
                j += 1;
            }
            s = 0.5;
            t = 0.5;
        }
        None
    }
}

/// A vertex of the reference outer mesh placed in a frame (see [`ShellCoordinates::deform`]).
struct Placed {
    position: Point,
    u: f64,
    v: f64,
    /// How far the obstacle stopped the vertex's own rubber (mm).
    compression: f64,
    /// How far the obstacle presses in the top of the vertex's lug column (mm).
    column_pressed: f64,
    /// Unit direction the vertex's wall bulges along (zero off the walls).
    wall: Vector,
}

/// Halvings of a bulge that would enter the obstacle before it is left out.
const BULGE_HALVINGS: usize = 4;

/// `p` bulged by `bulge` mm along its wall, halved until the rubber stays out of the
/// obstacle (a wall beside a cleat's edge bulges towards the cleat's side).
fn clear_of(obstacle: &Oriented, p: &Placed, bulge: f64) -> Point {
    let mut amount = bulge;
    for _ in 0..=BULGE_HALVINGS {
        let step = p.wall * amount;
        let pressed = obstacle.press(&p.position, &p.wall, amount);
        if pressed.compression <= 0.0 && !pressed.inner_beyond {
            return p.position + step;
        }
        amount *= 0.5;
    }
    p.position
}

/// The derivatives of [`bilinear`] along s (at t) and along t (at s).
fn bilinear_ds(c: [Vector; 4], t: f64) -> Vector {
    (c[1] - c[0]) * (1.0 - t) + (c[3] - c[2]) * t
}

fn bilinear_dt(c: [Vector; 4], s: f64) -> Vector {
    (c[2] - c[0]) * (1.0 - s) + (c[3] - c[1]) * s
}

/// Where a point sits over the reference inner surface: its bilinear cell, the (s, t) in it
/// and the height along the interpolated normal.
struct ShellFoot {
    cell: [u32; 2],
    st: [f64; 2],
    height_mm: f64,
}

impl ShellCoordinates {
    /// Shell coordinates of every vertex of `outer` (scanner frame) over the map's reference
    /// inner surface.
    pub fn compute(
        map: &ThicknessMap,
        outer: &TriangleMesh,
        wheel_from_scanner: &Isometry3<f64>,
    ) -> Result<ShellCoordinates, ShellError> {
        if outer.faces.is_empty() {
            return Err(ShellError::NoFaces);
        }
        let grid = map.info.grid;
        let normals = map.inner_normals();
        let reference = Reference {
            map,
            normals: &normals,
            grid,
        };
        let nodes: Vec<usize> = (0..grid.len())
            .filter(|&k| map.inner[k][0].is_finite())
            .collect();
        let entries: Vec<[f64; 3]> = nodes
            .iter()
            .map(|&k| map.inner[k].map(|c| c as f64))
            .collect();
        let tree: ImmutableKdTree<f64, 3> =
            ImmutableKdTree::new_from_slice(&entries).map_err(|_| ShellError::NotOverMap {
                found: 0,
                total: outer.vertices.len(),
            })?;
        let max_height = map.info.max_thickness_mm;
        let solved: Vec<Option<ShellFoot>> = outer
            .vertices
            .positions
            .par_iter()
            .map(|q| {
                let x = wheel_from_scanner * q;
                let nearest = tree
                    .query(&[x.x, x.y, x.z])
                    .nearest_one::<SquaredEuclidean<f64>>()
                    .execute();
                let k = nodes[nearest.item as usize];
                let (i, j) = (k % grid.n_u, k / grid.n_u);
                // The nearest node is at or next to the vertex's foot point: try the four
                // cells around it.
                let starts = [
                    (i, j),
                    ((i + grid.n_u - 1) % grid.n_u, j),
                    (i, j.saturating_sub(1)),
                    ((i + grid.n_u - 1) % grid.n_u, j.saturating_sub(1)),
                ];
                starts
                    .iter()
                    .find_map(|&(a, b)| reference.solve(&x, a, b))
                    .filter(|f| f.height_mm >= -MAX_DEPTH_MM && f.height_mm <= max_height)
            })
            .collect();
        let mut kept = vec![u32::MAX; solved.len()];
        let (mut cell, mut st, mut h) = (Vec::new(), Vec::new(), Vec::new());
        for (v, s) in solved.iter().enumerate() {
            if let Some(foot) = s {
                kept[v] = cell.len() as u32;
                cell.push(foot.cell);
                st.push([foot.st[0] as f32, foot.st[1] as f32]);
                h.push(foot.height_mm as f32);
            }
        }
        // The outer surface over the inner is most of the mesh; the rest is bead seats and
        // the inside of the bead toes.
        const MIN_KEPT_FRACTION: f64 = 0.3;
        if (cell.len() as f64) < MIN_KEPT_FRACTION * solved.len() as f64 {
            return Err(ShellError::NotOverMap {
                found: cell.len(),
                total: solved.len(),
            });
        }
        let faces: Vec<[u32; 3]> = outer
            .faces
            .iter()
            .filter_map(|f| {
                let k = f.map(|v| kept[v as usize]);
                k.iter().all(|&x| x != u32::MAX).then_some(k)
            })
            .collect();
        // The heights carry the reference scan's noise as the map's thickness did before the
        // bake took it out: take it out the same way, over the chart (periodic in u).
        let denoise = map.info.denoise.and_then(|d| {
            let chart: Vec<[f64; 2]> = cell
                .iter()
                .zip(&st)
                .map(|([i, j], [s, t])| {
                    [
                        grid.u(*i as usize) + *s as f64 * grid.du,
                        grid.v(*j as usize) + *t as f64 * grid.dv,
                    ]
                })
                .collect();
            let mut heights: Vec<f64> = h.iter().map(|&x| x as f64).collect();
            let areas = chart_areas(&chart, &faces, grid.circumference);
            let summary = denoise_scattered(
                &chart,
                &mut heights,
                Some(&areas),
                d.radius_mm,
                Some(grid.circumference),
            )?;
            for (out, new) in h.iter_mut().zip(&heights) {
                *out = *new as f32;
            }
            Some(summary)
        });
        let uvh: Vec<[f64; 3]> = cell
            .iter()
            .zip(&st)
            .zip(&h)
            .map(|(([i, j], [s, t]), &h)| {
                [
                    grid.u(*i as usize) + *s as f64 * grid.du,
                    grid.v(*j as usize) + *t as f64 * grid.dv,
                    h as f64,
                ]
            })
            .collect();
        let lugs = LugColumns::new(&uvh, &faces, grid.circumference);
        let column_of: Vec<u32> = cell.iter().map(|c| c[0]).collect();
        let vertices_by_column = ByColumn::new(&column_of, grid.n_u);
        let first_column: Vec<u32> = faces.iter().map(|f| column_of[f[0] as usize]).collect();
        let faces_by_column = ByColumn::new(&first_column, grid.n_u);
        Ok(ShellCoordinates {
            cell,
            st,
            h,
            faces,
            denoise,
            lugs,
            vertices_by_column,
            faces_by_column,
        })
    }

    /// What was done about the reference scan's noise in the heights: the same as the bake
    /// did to the map (`None` when the map was baked without).
    pub fn denoise(&self) -> Option<&DenoiseSummary> {
        self.denoise.as_ref()
    }

    pub fn len(&self) -> usize {
        self.h.len()
    }

    pub fn is_empty(&self) -> bool {
        self.h.is_empty()
    }

    /// The reference outer mesh carried through one frame's deformation (camera frame), with
    /// per-vertex `u`, `v`, `h` and normals; only vertices over measured surface.
    ///
    /// With an `obstacle`, each vertex's rubber stops where its normal from the inner surface
    /// meets it (a `compression` field, and the tally of pressed vertices), and the lug walls
    /// beside pressed tops bulge out by the volume the obstacle took ([`super::bulge`]) unless
    /// `bulge` is `false`.
    pub fn deform(
        &self,
        frame: &FrameEstimate,
        grid: &ChartGrid,
        obstacle: Option<&Obstacle>,
        bulge: bool,
    ) -> (TriangleMesh, Option<PressSummary>) {
        let columns = frame.columns;
        let oriented = obstacle.map(|o| {
            o.oriented(
                frame
                    .nodes
                    .inner
                    .iter()
                    .zip(&frame.nodes.valid)
                    .filter_map(|(p, &ok)| ok.then_some(p)),
            )
        });
        // Which node row holds each map column in this frame.
        let mut row_of_column = vec![u32::MAX; grid.n_u];
        for (r, &i) in frame.stations.iter().enumerate() {
            row_of_column[i] = r as u32;
        }
        // Per vertex in the view's columns (the rest cannot be in it), in the reference mesh's
        // order: where it is, and with an obstacle how far its column's top is pressed and the
        // direction its wall would bulge along on the deformed surface.
        let candidates = self.vertices_by_column.gather(&frame.stations);
        let placed: Vec<(u32, Placed)> = candidates
            .par_iter()
            .filter_map(|&id| {
                let k = id as usize;
                let [i, j] = self.cell[k];
                let (i, j) = (i as usize, j as usize);
                let i1 = (i + 1) % grid.n_u;
                let (r0, r1) = (row_of_column[i], row_of_column[i1]);
                if r0 == u32::MAX || r1 == u32::MAX || j + 1 >= columns {
                    return None;
                }
                let node = |r: u32, jj: usize| r as usize * columns + jj;
                let corners = [node(r0, j), node(r1, j), node(r0, j + 1), node(r1, j + 1)];
                if corners.iter().any(|&c| !frame.nodes.valid[c]) {
                    return None;
                }
                let [s, t] = self.st[k].map(|x| x as f64);
                let inner = corners.map(|c| frame.nodes.inner[c].coords);
                let p = bilinear(inner, s, t);
                let n = bilinear(corners.map(|c| frame.nodes.normals[c]), s, t);
                let u = grid.u(i) + s * grid.du;
                let v = grid.v(j) + t * grid.dv;
                let h = self.h[k] as f64;
                let length = n.norm();
                let free = Placed {
                    position: Point::from(p + n * h),
                    u,
                    v,
                    compression: 0.0,
                    column_pressed: 0.0,
                    wall: Vector::zeros(),
                };
                let Some(obstacle) = oriented.as_ref().filter(|_| length > 0.0) else {
                    return Some((id, free));
                };
                // The interpolated normal is not unit: its length scales h.
                let direction = n / length;
                let base = Point::from(p);
                let own = obstacle.press(&base, &direction, h * length);
                let height = own.height;
                let across = self.lugs.wall_direction(k);
                // Only a wall vertex needs its column's top pressed; the rest are their own
                // column's top, or bulge nowhere.
                let column = match across {
                    Some(_) => {
                        let top = self.lugs.top(k).max(h);
                        obstacle.press(&base, &direction, top * length)
                    }
                    None => own,
                };
                // The wall's direction across the chart, on the deformed surface: the cell's
                // tangents along u and v, with the normal taken out. Every wall's, pressed or
                // not: a wall next to pressed tread bulges too ([`super::bulge`]).
                let wall = match across {
                    Some([a, b]) => {
                        let along_u = bilinear_ds(inner, t) / grid.du;
                        let along_v = bilinear_dt(inner, s) / grid.dv;
                        let w = along_u * a + along_v * b;
                        (w - direction * w.dot(&direction))
                            .try_normalize(0.0)
                            .unwrap_or_else(Vector::zeros)
                    }
                    _ => Vector::zeros(),
                };
                Some((
                    id,
                    Placed {
                        position: Point::from(p + direction * height),
                        compression: own.compression,
                        column_pressed: column.compression,
                        wall,
                        ..free
                    },
                ))
            })
            .collect();
        let bulges = (bulge && oriented.is_some()).then(|| {
            let pressed: Vec<(u32, PressedVertex)> = placed
                .iter()
                .map(|(id, p)| {
                    (
                        *id,
                        PressedVertex {
                            u: p.u,
                            v: p.v,
                            column_pressed: p.column_pressed,
                            own_compression: p.compression,
                        },
                    )
                })
                .collect();
            self.lugs.bulges(&self.h, &pressed)
        });
        let mut index = vec![u32::MAX; self.len()];
        let n = placed.len();
        let mut positions = Vec::with_capacity(n);
        let (mut us, mut vs, mut hs, mut compression) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let mut tally = PressTally::default();
        for (m, (id, p)) in placed.iter().enumerate() {
            let k = *id as usize;
            index[k] = m as u32;
            let bulge = bulges.as_ref().map_or(0.0, |b| b[m]);
            let bulged = match &oriented {
                Some(obstacle) if bulge > 0.0 => clear_of(obstacle, p, bulge),
                _ => p.position,
            };
            positions.push(bulged);
            us.push(p.u);
            vs.push(p.v);
            hs.push(self.h[k] as f64);
            compression.push(p.compression);
            tally = tally.merge(PressTally::of_compression(p.compression));
        }
        // A face is in the view when its vertices are, its first among them.
        let faces: Vec<[u32; 3]> = self
            .faces_by_column
            .gather(&frame.stations)
            .iter()
            .filter_map(|&f| {
                let g = self.faces[f as usize].map(|v| index[v as usize]);
                g.iter().all(|&x| x != u32::MAX).then_some(g)
            })
            .collect();
        let mut cloud = PointCloud::from_positions(positions);
        cloud.set_field(ScalarField::new("u", ScalarType::F32, us));
        cloud.set_field(ScalarField::new("v", ScalarType::F32, vs));
        cloud.set_field(ScalarField::new("h", ScalarType::F32, hs));
        if oriented.is_some() {
            cloud.set_field(ScalarField::new(
                COMPRESSION_FIELD,
                ScalarType::F32,
                compression,
            ));
        }
        let mut mesh = TriangleMesh::new(cloud, faces);
        mesh.vertices.normals = Some(mesh.vertex_normals_from_faces());
        (mesh, oriented.map(|_| tally.summary()))
    }
}

/// A third of the chart area (mm²) of every triangle round each vertex: the share of the
/// chart the vertex stands for. `u` is periodic with `circumference`, so a triangle across
/// the seam has its true area.
fn chart_areas(chart: &[[f64; 2]], faces: &[[u32; 3]], circumference: f64) -> Vec<f64> {
    let wrapped = |d: f64| d - circumference * (d / circumference).round();
    let mut areas = vec![0.0; chart.len()];
    for face in faces {
        let [a, b, c] = face.map(|v| chart[v as usize]);
        let (ab, ac) = (
            [wrapped(b[0] - a[0]), b[1] - a[1]],
            [wrapped(c[0] - a[0]), c[1] - a[1]],
        );
        let third = (ab[0] * ac[1] - ab[1] * ac[0]).abs() / 6.0;
        for v in face {
            areas[*v as usize] += third;
        }
    }
    areas
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_ids_of_some_columns_are_gathered_in_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let columns = 50;
        for n in [0usize, 1, 63, 64, 65, 1000] {
            let column_of: Vec<u32> = (0..n).map(|_| rng.random_range(0..columns)).collect();
            let by_column = ByColumn::new(&column_of, columns as usize);
            // Some columns, out of order, one of them twice.
            let wanted = [31usize, 2, 3, 4, 48, 2];
            let expected: Vec<u32> = (0..n as u32)
                .filter(|&id| wanted.contains(&(column_of[id as usize] as usize)))
                .collect();
            assert_eq!(by_column.gather(&wanted), expected, "{n} ids");
        }
    }
}
