//! The rubber an obstacle presses out of a lug comes out of its walls.
//!
//! Tread rubber is nearly incompressible (Poisson's ratio ≈ 0.5): a lug pressed in by `δ` at
//! its top keeps its volume, and a block bonded at its base and held by friction at its top
//! bulges out of its free walls with a parabolic profile over its height (zero at both ends).
//! Without it a pressed shell estimate keeps its walls where the unloaded tread had them: on
//! the synthetic suites that was nearly all of the lug walls' error above 3 mm under the
//! cleats and the indenter (up to 5 mm, next to tread pressed in by 2–3.5 mm).
//!
//! The model, on the reference outer mesh in shell coordinates (u, v, h):
//! - each vertex belongs to the column under the top of its lug, found once by walking
//!   uphill in h over the mesh (`top`); the column is pressed in by `δ` where that top meets
//!   the obstacle;
//! - a wall vertex (its normal mostly across the chart) at `η = h / top` moves out along its
//!   wall's normal in the tangent plane by `scale · δ · 4η(1 − η)`, never into the obstacle
//!   (and not at all where its own rubber is on the obstacle, held there by friction); its
//!   `δ` is its column's, or the tread's mean [`BEHIND_WALL_MM`] behind it where that is
//!   more (a wall beside a cleat's edge, whose own column is barely pressed);
//! - `scale` keeps the volume: what the obstacle took from the tops is shared among the
//!   walls with pressed rubber behind them within [`BULGE_REACH_MM`] in proportion to the
//!   room a unit bulge of each would take (about a lug's half-width: the lost volume of a top
//!   comes out of the walls round it, not out of a lug further on), up to [`MAX_SCALE`].
//!
//! The column's own shortening below its top (a vertex at η moving down by η δ) was tried and
//! left out: on the synthetic suites the shell's RMS was 0.01–0.02 mm worse with it under the
//! cleats, and the pressed estimates' walls no longer matched their `compression` field,
//! which `contact --uncompressed` takes back on the tops (the plates' contact areas went
//! from within 10 % to 22–71 % over).

use super::{unwrap_near, wrap_half_turn};
use crate::geometry::Vector;
use rayon::prelude::*;

/// How far the volume a top loses is spread over the walls round it (mm, half-width of
/// the box filter over the chart, applied twice).
pub const BULGE_REACH_MM: f64 = 8.0;
/// How far behind a wall (into its lug, along the wall's inward direction) the tread's
/// compression it answers to is taken, and the half-width of the box filter (applied twice)
/// that takes its mean there (mm): the rubber within a lug's half-width behind the wall, not
/// the lug across the groove.
const BEHIND_WALL_MM: f64 = 4.0;
/// Largest `scale`. A long lug `W` wide with its column `H` tall, pressed evenly, bulges out of
/// its two walls with `scale ≈ 0.75 W / H`; 1.5 is a lug twice as wide as it is tall. Where
/// much lost volume has few pressed walls within reach (the edge of a cleat), the shared
/// volume per unit of room would grow without bound: there the bulge is this lug's.
const MAX_SCALE: f64 = 1.5;
/// Cells of the chart grid the volumes are summed on (mm).
const CELL_MM: f64 = 1.0;
/// A vertex whose normal (in shell coordinates) is at least this far across the chart
/// (sine of its angle from the h axis) is on a wall and bulges; below, it is a top, a floor
/// or a rounded edge's upper part.
const WALL_MIN_SLOPE: f32 = 0.7;
/// Steps of the uphill walk to a vertex's lug top (a 40 mm lug wall at 1.5 mm edges is
/// ~30 steps, then across its top).
const MAX_UPHILL_STEPS: usize = 400;

/// Per vertex of the reference outer mesh (the shell's kept vertices): its column and wall.
#[derive(Clone, Debug, Default)]
pub struct LugColumns {
    /// Height of the top of the vertex's lug over the inner surface (mm).
    top: Vec<f32>,
    /// Unit direction across the chart (u, v) the wall faces, and the sine of the wall's
    /// angle from the h axis (0 on a flat top).
    across: Vec<[f32; 2]>,
    slope: Vec<f32>,
    /// The normal's h component (the share of the vertex's area seen from above).
    up: Vec<f32>,
    /// A third of the area of the faces round the vertex, in shell coordinates (mm²).
    area: Vec<f32>,
    /// The chart's length round the tyre (mm): where u wraps.
    circumference: f64,
}

/// One vertex of a frame for [`LugColumns::bulges`]: where it is on the chart, how far its
/// column's top is pressed in and how far its own rubber was stopped (mm).
#[derive(Clone, Copy, Debug, Default)]
pub struct PressedVertex {
    pub u: f64,
    pub v: f64,
    pub column_pressed: f64,
    pub own_compression: f64,
}

impl LugColumns {
    /// The columns of a mesh given in shell coordinates: per vertex `[u, v, h]` (mm; u
    /// unwrapped or not, only neighbours' differences are used) and its faces.
    pub fn new(uvh: &[[f64; 3]], faces: &[[u32; 3]], circumference: f64) -> LugColumns {
        let n = uvh.len();
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut normal = vec![Vector::zeros(); n];
        let mut area = vec![0.0f32; n];
        // Differences in u across the seam of the chart wrap.
        let du = |a: f64, b: f64| wrap_half_turn(b - a, circumference);
        for f in faces {
            let [a, b, c] = f.map(|k| uvh[k as usize]);
            let e1 = Vector::new(du(a[0], b[0]), b[1] - a[1], b[2] - a[2]);
            let e2 = Vector::new(du(a[0], c[0]), c[1] - a[1], c[2] - a[2]);
            let cross = e1.cross(&e2);
            let face_area = 0.5 * cross.norm();
            for (i, &k) in f.iter().enumerate() {
                let k = k as usize;
                normal[k] += cross;
                area[k] += (face_area / 3.0) as f32;
                for (j, &other) in f.iter().enumerate() {
                    if i != j && !neighbours[k].contains(&other) {
                        neighbours[k].push(other);
                    }
                }
            }
        }
        // Outward is where the tops' normals point (h up): a mesh wound the other way round
        // is turned, so that its walls face out of their lugs.
        let outward = normal.iter().map(|n| n.z).sum::<f64>();
        if outward < 0.0 {
            for n in &mut normal {
                *n = -*n;
            }
        }
        let (mut across, mut slope, mut up) =
            (vec![[0.0f32; 2]; n], vec![0.0f32; n], vec![1.0f32; n]);
        for k in 0..n {
            let (x, y, z) = (normal[k].x, normal[k].y, normal[k].z);
            let len = normal[k].norm();
            if len > 0.0 {
                let horizontal = x.hypot(y);
                slope[k] = (horizontal / len) as f32;
                up[k] = (z / len).max(0.0) as f32;
                if horizontal > 0.0 {
                    across[k] = [(x / horizontal) as f32, (y / horizontal) as f32];
                }
            }
        }
        let top: Vec<f32> = (0..n)
            .into_par_iter()
            .map(|k| {
                let mut here = k;
                for _ in 0..MAX_UPHILL_STEPS {
                    let next = neighbours[here]
                        .iter()
                        .map(|&m| m as usize)
                        .max_by(|&a, &b| uvh[a][2].total_cmp(&uvh[b][2]));
                    match next {
                        Some(m) if uvh[m][2] > uvh[here][2] => here = m,
                        _ => break,
                    }
                }
                uvh[here][2] as f32
            })
            .collect();
        LugColumns {
            top,
            across,
            slope,
            up,
            area,
            circumference,
        }
    }

    /// Height of the top of vertex `k`'s lug (mm).
    pub fn top(&self, k: usize) -> f64 {
        self.top[k] as f64
    }

    /// Unit direction across the chart (u, v) that vertex `k` bulges along, if it is on a
    /// wall.
    pub fn wall_direction(&self, k: usize) -> Option<[f64; 2]> {
        (self.slope[k] >= WALL_MIN_SLOPE).then(|| self.across[k].map(|x| x as f64))
    }

    /// How far each of this frame's `vertices` (their ids, and where they are) bulges out of
    /// its wall (mm; 0 off the walls and where its column is not pressed), in their order.
    /// `heights[k]` is vertex k's unloaded height over the inner surface.
    pub fn bulges(&self, heights: &[f32], vertices: &[(u32, PressedVertex)]) -> Vec<f64> {
        let Some(u_reference) = vertices.first().map(|(_, p)| p.u) else {
            return Vec::new();
        };
        // A frame's view is far less than a turn: its u is unwrapped round any one of its
        // vertices, so that a view across the chart's seam (u = 0) is one compact grid whose
        // two sides of the seam share their volumes.
        let unwrapped = |p: &PressedVertex| PressedVertex {
            u: unwrap_near(p.u, u_reference, self.circumference),
            ..*p
        };
        // Unwrapped once, in parallel: the passes below read every vertex of the view four
        // times.
        let unwrapped_vertices: Vec<(usize, PressedVertex)> = vertices
            .par_iter()
            .map(|(k, p)| (*k as usize, unwrapped(p)))
            .collect();
        let placed = || unwrapped_vertices.iter().copied();
        // The cells are laid from the view's lowest (u, v), less a margin; the grid spans
        // only the pressed vertices and that margin round them (the filters' whole reach,
        // so nothing they spread is cut off). Over the whole view it was 2.5× the cells on
        // the synthetic agri plate:30, and its filters most of the bulge's cost.
        type Span = (f64, f64, f64, f64);
        let span = |(a, b, c, d): Span, p: &PressedVertex| {
            (a.min(p.u), b.max(p.u), c.min(p.v), d.max(p.v))
        };
        let empty: Span = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let (view, pressed) = placed().fold((empty, empty), |(view, pressed), (_, p)| {
            let pressed = if p.column_pressed > 0.0 {
                span(pressed, &p)
            } else {
                pressed
            };
            (span(view, &p), pressed)
        });
        if !pressed.0.is_finite() {
            return vec![0.0; vertices.len()];
        }
        let margin = 2.0 * BULGE_REACH_MM;
        let (u0, v0) = (view.0 - margin, view.2 - margin);
        let lattice = |x: f64, origin: f64| ((x - origin) / CELL_MM) as usize;
        let (first_col, first_row) = (
            lattice((pressed.0 - margin).max(u0), u0),
            lattice((pressed.2 - margin).max(v0), v0),
        );
        let cols = lattice(pressed.1 + margin, u0) + 1 - first_col;
        let rows = lattice(pressed.3 + margin, v0) + 1 - first_row;
        // Whether a vertex lies in the grid (every pressed vertex does), and its cell there.
        let inside = |p: &PressedVertex| {
            let (c, r) = ((p.u - u0) / CELL_MM, (p.v - v0) / CELL_MM);
            let (c0, r0) = (first_col as f64, first_row as f64);
            (c0..c0 + cols as f64).contains(&c) && (r0..r0 + rows as f64).contains(&r)
        };
        let cell = |p: &PressedVertex| {
            let c = (lattice(p.u, u0) - first_col).min(cols - 1);
            let r = (lattice(p.v, v0) - first_row).min(rows - 1);
            r * cols + c
        };
        // The tread's mean column compression round each cell. A wall bulges by the more of
        // its own column's compression and this mean [`BEHIND_WALL_MM`] behind it. Beside a
        // cleat's edge the wall of the lug it presses stands on a column pressed barely or
        // not at all, while the rubber pressed out behind it comes out of that wall: on the
        // synthetic agri tyre under a cleat 60 mm off the centre, the shell's worst lug wall
        // went from 3.64 to 2.85 mm with it.
        let behind_reach = (BEHIND_WALL_MM / CELL_MM).round() as usize;
        let (mut pressed_area, mut area) = (vec![0.0f64; rows * cols], vec![0.0f64; rows * cols]);
        for (k, p) in placed() {
            if inside(&p) {
                let c = cell(&p);
                pressed_area[c] += p.column_pressed * self.area[k] as f64;
                area[c] += self.area[k] as f64;
            }
        }
        rayon::join(
            || filter(&mut pressed_area, rows, cols, behind_reach),
            || filter(&mut area, rows, cols, behind_reach),
        );
        let mean_pressed_at = |p: &PressedVertex| {
            if !inside(p) {
                return 0.0;
            }
            let c = cell(p);
            if area[c] > 0.0 {
                pressed_area[c] / area[c]
            } else {
                0.0
            }
        };
        // How far the rubber a vertex's wall answers to is pressed (mm); 0 off the walls.
        let wall_pressed = |k: usize, p: &PressedVertex| match self.wall_direction(k) {
            Some([a, b]) => {
                let behind = PressedVertex {
                    u: p.u - BEHIND_WALL_MM * a,
                    v: p.v - BEHIND_WALL_MM * b,
                    ..*p
                };
                p.column_pressed.max(mean_pressed_at(&behind))
            }
            None => 0.0,
        };
        // Once per vertex, for the room and the bulge alike.
        let walls_pressed: Vec<f64> = unwrapped_vertices
            .par_iter()
            .map(|&(k, p)| wall_pressed(k, &p))
            .collect();
        let (mut lost, mut room) = (vec![0.0f64; rows * cols], vec![0.0f64; rows * cols]);
        for ((k, p), &pressed) in placed().zip(&walls_pressed) {
            if p.column_pressed > 0.0 {
                lost[cell(&p)] += p.own_compression * (self.area[k] * self.up[k]) as f64;
            }
            if pressed > 0.0 {
                let eta = eta(heights[k] as f64, self.top(k));
                room[cell(&p)] += pressed * shape(eta) * (self.area[k] * self.slope[k]) as f64;
            }
        }
        // Each cell's lost volume is shared among the walls within reach in proportion to
        // their room (a symmetric filter K): scale = K * (lost / (K * room)). Summed over
        // the walls, scale × room gives back every cell's lost volume that has walls in
        // reach.
        let reach = (BULGE_REACH_MM / CELL_MM).round() as usize;
        let mut spread = room.clone();
        filter(&mut spread, rows, cols, reach);
        let mut scale: Vec<f64> = lost
            .iter()
            .zip(&spread)
            .map(|(&l, &w)| if w > 0.0 { l / w } else { 0.0 })
            .collect();
        filter(&mut scale, rows, cols, reach);
        placed()
            .zip(walls_pressed)
            .map(|((k, p), pressed)| {
                // Rubber on the obstacle is held there (friction): it does not bulge.
                if pressed > 0.0 && p.own_compression == 0.0 {
                    scale[cell(&p)].min(MAX_SCALE)
                        * pressed
                        * shape(eta(heights[k] as f64, self.top(k)))
                } else {
                    0.0
                }
            })
            .collect()
    }
}

/// The symmetric filter the volumes are shared by: a box of half-width `reach` cells, twice.
fn filter(grid: &mut [f64], rows: usize, cols: usize, reach: usize) {
    box_blur(grid, rows, cols, reach);
    box_blur(grid, rows, cols, reach);
}

/// Where a vertex at height `h` is in its column up to `top` (0 at the inner surface, 1 at
/// the top).
pub fn eta(h: f64, top: f64) -> f64 {
    if top > 0.0 {
        (h / top).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// `4η(1 − η)`: the parabolic bulge of a block bonded at both ends, 1 at mid-height.
fn shape(eta: f64) -> f64 {
    4.0 * eta * (1.0 - eta)
}

/// Box filter of half-width `reach` cells along both axes of a row-major grid (sums, not
/// means: the ratio of two filtered grids is what is used).
fn box_blur(grid: &mut [f64], rows: usize, cols: usize, reach: usize) {
    // Along each row, in parallel.
    grid.par_chunks_mut(cols).for_each(|row| {
        let mut prefix = Vec::with_capacity(cols + 1);
        prefix.push(0.0);
        for i in 0..cols {
            prefix.push(prefix[i] + row[i]);
        }
        for (i, x) in row.iter_mut().enumerate() {
            *x = prefix[(i + reach + 1).min(cols)] - prefix[i.saturating_sub(reach)];
        }
    });
    // Across the rows: the same prefix sums down each column, taken a whole row at a time.
    // Walking each column `cols` apart missed the cache at every step: it was the bulge's
    // largest cost per frame.
    let mut prefix = vec![0.0; (rows + 1) * cols];
    for r in 0..rows {
        let (done, next) = prefix.split_at_mut((r + 1) * cols);
        let above = &done[r * cols..];
        for ((p, &a), &x) in next[..cols].iter_mut().zip(above).zip(&grid[r * cols..]) {
            *p = a + x;
        }
    }
    grid.par_chunks_mut(cols).enumerate().for_each(|(r, row)| {
        let (a, b) = (r.saturating_sub(reach), (r + reach + 1).min(rows));
        let (low, high) = (
            &prefix[a * cols..(a + 1) * cols],
            &prefix[b * cols..(b + 1) * cols],
        );
        for ((x, &h), &l) in row.iter_mut().zip(high).zip(low) {
            *x = h - l;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square block `side` wide and `height` tall on a flat carcass `base` thick, as a
    /// mesh in shell coordinates sampled every `step` mm (walls vertical, a ring of vertices
    /// at each level).
    fn block(side: f64, base: f64, height: f64, step: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        // A height field over a fine grid with the walls as near-vertical steps: the grid
        // is dense across the wall (a column of vertices at the wall's foot and at its top
        // 0.01 mm apart), so the walls' faces are steep.
        let half = side / 2.0;
        let extent = side;
        let n = (2.0 * extent / step).round() as usize + 1;
        let mut xs: Vec<f64> = (0..n).map(|i| -extent + i as f64 * step).collect();
        for edge in [-half, half] {
            xs.push(edge - 0.005);
            xs.push(edge + 0.005);
        }
        xs.sort_by(f64::total_cmp);
        xs.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let m = xs.len();
        let h = |x: f64, y: f64| {
            if x.abs() < half && y.abs() < half {
                base + height
            } else {
                base
            }
        };
        let uvh: Vec<[f64; 3]> = (0..m * m)
            .map(|k| {
                let (x, y) = (xs[k % m], xs[k / m]);
                [x, y, h(x, y)]
            })
            .collect();
        let mut faces = Vec::new();
        for j in 0..m - 1 {
            for i in 0..m - 1 {
                let k = (j * m + i) as u32;
                let m = m as u32;
                faces.push([k, k + 1, k + m + 1]);
                faces.push([k, k + m + 1, k + m]);
            }
        }
        (uvh, faces)
    }

    #[test]
    fn a_vertex_on_a_wall_belongs_to_the_column_of_its_lug_top() {
        let (uvh, faces) = block(20.0, 10.0, 30.0, 1.0);
        let lugs = LugColumns::new(&uvh, &faces, 1e6);
        for (k, p) in uvh.iter().enumerate() {
            if p[0].abs() < 12.0 && p[1].abs() < 12.0 {
                // Round the block (its walls and the floor next to them) the walk ends on
                // its top; far out on the floor it stays.
                assert!(lugs.top(k) == 40.0 || lugs.top(k) == 10.0, "{p:?}");
            }
            if p[0].abs() < 9.5 && p[1].abs() < 9.5 {
                assert_eq!(lugs.top(k), 40.0);
            }
        }
    }

    #[test]
    fn the_walls_face_out_of_their_lug() {
        let (uvh, faces) = block(20.0, 10.0, 30.0, 1.0);
        let lugs = LugColumns::new(&uvh, &faces, 1e6);
        let mut walls = 0;
        for (k, p) in uvh.iter().enumerate() {
            if let Some(d) = lugs.wall_direction(k) {
                walls += 1;
                // Outward: along the position from the block's centre, on the side's axis.
                let outward = if p[0].abs() > p[1].abs() {
                    [p[0].signum(), 0.0]
                } else {
                    [0.0, p[1].signum()]
                };
                assert!(d[0] * outward[0] + d[1] * outward[1] > 0.5, "{p:?} {d:?}");
            }
        }
        assert!(walls > 0);
    }

    /// Every vertex of `uvh` placed, the columns of the lug whose top is at `top` pressed in
    /// by `delta`, and that top's own rubber stopped by as much.
    fn pressed_top(
        lugs: &LugColumns,
        uvh: &[[f64; 3]],
        top: f64,
        delta: f64,
    ) -> Vec<(u32, PressedVertex)> {
        uvh.iter()
            .enumerate()
            .map(|(k, p)| {
                let on_top = lugs.top(k) == top;
                let vertex = PressedVertex {
                    u: p[0],
                    v: p[1],
                    column_pressed: if on_top { delta } else { 0.0 },
                    own_compression: if on_top && p[2] == top { delta } else { 0.0 },
                };
                (k as u32, vertex)
            })
            .collect()
    }

    /// The volume the tops of `vertices` lost and the volume their walls' `bulge` gives back
    /// (mm³).
    fn volumes(lugs: &LugColumns, vertices: &[(u32, PressedVertex)], bulge: &[f64]) -> (f64, f64) {
        let lost = (0..vertices.len())
            .map(|k| vertices[k].1.own_compression * (lugs.area[k] * lugs.up[k]) as f64)
            .sum();
        let bulged = (0..vertices.len())
            .map(|k| bulge[k] * (lugs.area[k] * lugs.slope[k]) as f64)
            .sum();
        (lost, bulged)
    }

    #[test]
    fn a_lug_across_the_charts_seam_bulges_as_anywhere_else() {
        // The block centred on u = 0: half of it at u just below the circumference.
        let (base, height, delta, circumference) = (10.0, 30.0, 2.0, 1000.0);
        let (uvh, faces) = block(20.0, base, height, 0.5);
        let across: Vec<[f64; 3]> = uvh
            .iter()
            .map(|&[u, v, h]| [u.rem_euclid(circumference), v, h])
            .collect();
        let heights: Vec<f32> = uvh.iter().map(|p| p[2] as f32).collect();
        let bulges = |uvh: &[[f64; 3]]| {
            let lugs = LugColumns::new(uvh, &faces, circumference);
            lugs.bulges(&heights, &pressed_top(&lugs, uvh, base + height, delta))
        };
        let (here, there) = (bulges(&uvh), bulges(&across));
        assert!(here.iter().any(|&b| b > 0.1));
        for (k, (a, b)) in here.iter().zip(&there).enumerate() {
            assert!(
                (a - b).abs() < 1e-9,
                "{:?}: {a} here, {b} across the seam",
                uvh[k]
            );
        }
    }

    #[test]
    fn the_walls_bulge_by_the_volume_the_top_lost() {
        // A block 20 × 20 mm pressed in by 2 mm at its top: 800 mm³ lost. Its walls are
        // 30 mm of the 40 mm column over the inner surface: their bulge, integrated over
        // their area, gives that volume back.
        let (side, base, height, delta) = (20.0, 10.0, 30.0, 2.0);
        let (uvh, faces) = block(side, base, height, 0.5);
        let lugs = LugColumns::new(&uvh, &faces, 1e6);
        let heights: Vec<f32> = uvh.iter().map(|p| p[2] as f32).collect();
        let vertices = pressed_top(&lugs, &uvh, base + height, delta);
        let bulge = lugs.bulges(&heights, &vertices);
        let (lost, bulged) = volumes(&lugs, &vertices, &bulge);
        assert!(
            (lost - side * side * delta).abs() < 0.05 * lost,
            "lost {lost}"
        );
        assert!(
            (bulged - lost).abs() < 0.02 * lost,
            "bulged {bulged} of {lost}"
        );
        // Mid-wall bulges most: 4 walls × 20 mm × (2/3 of the 30 mm wall) × w = 800 mm³
        // gives w ≈ 0.5 mm at mid-wall, less towards the ends of the wall's height.
        let peak = bulge.iter().copied().fold(0.0, f64::max);
        assert!(peak > 0.3 && peak < 1.0, "peak {peak}");
        // Nothing off the walls, nothing where the column is free.
        for (k, b) in bulge.iter().enumerate() {
            if lugs.wall_direction(k).is_none() || vertices[k].1.column_pressed == 0.0 {
                assert_eq!(*b, 0.0);
            }
        }
    }

    #[test]
    fn a_wall_beside_a_cleat_s_edge_bulges_with_the_rubber_pressed_behind_it() {
        // The block's top pressed in by 2 mm on its half u > 0 only (a cleat's edge along v
        // at u = 0). The walls facing ±v just short of the edge stand on free columns, and
        // still give back some of what was pressed out behind them; the volume stays.
        let (side, base, height, delta) = (20.0, 10.0, 30.0, 2.0);
        let (uvh, faces) = block(side, base, height, 0.5);
        let lugs = LugColumns::new(&uvh, &faces, 1e6);
        let heights: Vec<f32> = uvh.iter().map(|p| p[2] as f32).collect();
        let vertices: Vec<(u32, PressedVertex)> = pressed_top(&lugs, &uvh, base + height, delta)
            .into_iter()
            .map(|(k, p)| {
                let free = PressedVertex {
                    column_pressed: 0.0,
                    own_compression: 0.0,
                    ..p
                };
                (k, if p.u > 0.0 { p } else { free })
            })
            .collect();
        let bulge = lugs.bulges(&heights, &vertices);
        let (lost, bulged) = volumes(&lugs, &vertices, &bulge);
        assert!(
            (bulged - lost).abs() < 0.02 * lost,
            "bulged {bulged} of {lost}"
        );
        // Mid-wall on the +v wall, 1 mm either side of the edge.
        let at = |u: f64| {
            let k = (0..uvh.len())
                .filter(|&k| lugs.wall_direction(k).is_some())
                .min_by(|&a, &b| {
                    let d = |k: usize| {
                        (uvh[k][0] - u).abs() + (uvh[k][1] - 10.0).abs() + (uvh[k][2] - 25.0).abs()
                    };
                    d(a).total_cmp(&d(b))
                })
                .unwrap();
            (vertices[k].1.column_pressed, bulge[k])
        };
        let ((free_column, free_side), (_, pressed_side)) = (at(-1.0), at(1.0));
        assert_eq!(free_column, 0.0);
        assert!(
            free_side > 0.25 * pressed_side && pressed_side > 0.0,
            "{free_side} beside the edge, {pressed_side} under it"
        );
    }

    #[test]
    fn a_mesh_wound_inwards_has_its_walls_facing_out_all_the_same() {
        let (uvh, faces) = block(20.0, 10.0, 30.0, 1.0);
        let reversed: Vec<[u32; 3]> = faces.iter().map(|&[a, b, c]| [a, c, b]).collect();
        let (lugs, turned) = (
            LugColumns::new(&uvh, &faces, 1e6),
            LugColumns::new(&uvh, &reversed, 1e6),
        );
        for k in 0..uvh.len() {
            assert_eq!(lugs.wall_direction(k), turned.wall_direction(k));
        }
    }

    #[test]
    fn box_blur_sums_the_window() {
        let (rows, cols) = (3, 5);
        let mut grid = vec![0.0; rows * cols];
        grid[cols + 2] = 1.0;
        box_blur(&mut grid, rows, cols, 1);
        let expected = [
            0.0, 1.0, 1.0, 1.0, 0.0, //
            0.0, 1.0, 1.0, 1.0, 0.0, //
            0.0, 1.0, 1.0, 1.0, 0.0,
        ];
        assert_eq!(grid, expected);
    }
}
