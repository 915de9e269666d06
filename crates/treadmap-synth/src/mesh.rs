//! Triangle meshes of the tyre's surfaces, built on the chart and carried as *material*
//! points `(u, v, h)` (reference chart position and height along the reference inner normal),
//! so the same mesh can be placed in the unloaded or any loaded state.
//!
//! A regular grid in `(u, v)` is triangulated along the shorter diagonal of each cell; edges
//! that are still too long in 3D (steep lug walls, the stretched outer shoulder) are split at
//! their chart midpoint, evaluated exactly on the surface, with the usual 1-, 2- and 3-edge
//! templates. Splitting is decided per edge, so neighbouring triangles always agree and the
//! mesh stays conforming. Faces are oriented as the boundary of the rubber solid: the outer
//! surface faces away from the tyre, the inner surface faces into the cavity.

use crate::model::TyreModel;
use rayon::prelude::*;
use treadmap::{Point, PointCloud, TriangleMesh};

/// Edges longer than this many target lengths are split.
const SPLIT_FACTOR: f64 = 1.6;
/// Rounds of edge splitting; each halves the longest edges.
const MAX_SPLIT_ROUNDS: usize = 12;
/// Outer grid rows are this much closer than the target edge, for the stretch of the outer
/// surface over the crown curvature.
const OUTER_ROW_STRETCH: f64 = 1.15;

/// A point of the tyre body in reference coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialPoint {
    /// Chart coordinates of the inner-surface point below it (mm).
    pub u: f64,
    pub v: f64,
    /// Height above the inner surface along the reference inner normal (mm).
    pub h: f64,
}

/// Which surface a mesh vertex lies on; decides where an edge midpoint goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layer {
    /// On the inner surface (`h = 0`).
    Inner,
    /// On the outer surface (`h = t(u, v)`).
    Outer,
    /// Inside the rubber (bead seat between toe and heel): midpoints interpolate `h`.
    Interior,
}

/// A region of the chart: `u` from `u_start` over `u_length` (the whole ring when it equals
/// the circumference), `v` from `v_min` to `v_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChartRegion {
    pub u_start: f64,
    pub u_length: f64,
    pub v_min: f64,
    pub v_max: f64,
}

impl ChartRegion {
    pub fn whole(model: &TyreModel) -> ChartRegion {
        ChartRegion {
            u_start: 0.0,
            u_length: model.circumference(),
            v_min: -model.half_length(),
            v_max: model.half_length(),
        }
    }

    fn is_ring(&self, model: &TyreModel) -> bool {
        (self.u_length - model.circumference()).abs() < 1e-9
    }
}

/// A mesh whose vertices are material points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialMesh {
    pub points: Vec<MaterialPoint>,
    pub layers: Vec<Layer>,
    pub faces: Vec<[u32; 3]>,
}

impl MaterialMesh {
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Places every vertex with `place` (in parallel, order kept).
    pub fn place<F>(&self, place: F) -> Vec<Point>
    where
        F: Fn(&MaterialPoint) -> Point + Sync + Send,
    {
        self.points.par_iter().map(place).collect()
    }

    /// A triangle mesh with these vertex positions and faces.
    pub fn to_triangle_mesh(&self, positions: Vec<Point>) -> TriangleMesh {
        TriangleMesh::new(PointCloud::from_positions(positions), self.faces.clone())
    }

    /// Keeps the faces whose three vertices pass `keep`, and the vertices they use (order
    /// kept). Returns the new mesh and, for each kept vertex, its old index.
    pub fn retain_faces(&self, keep: &[bool]) -> (MaterialMesh, Vec<u32>) {
        let mut used = vec![false; self.points.len()];
        let faces: Vec<[u32; 3]> = self
            .faces
            .iter()
            .filter(|f| f.iter().all(|&i| keep[i as usize]))
            .copied()
            .collect();
        for f in &faces {
            for &i in f {
                used[i as usize] = true;
            }
        }
        let mut new_index = vec![u32::MAX; self.points.len()];
        let mut old = Vec::new();
        for (i, &u) in used.iter().enumerate() {
            if u {
                new_index[i] = old.len() as u32;
                old.push(i as u32);
            }
        }
        let mesh = MaterialMesh {
            points: old.iter().map(|&i| self.points[i as usize]).collect(),
            layers: old.iter().map(|&i| self.layers[i as usize]).collect(),
            faces: faces
                .iter()
                .map(|f| f.map(|i| new_index[i as usize]))
                .collect(),
        };
        (mesh, old)
    }
}

/// A `(u, v)` grid: columns (periodic on the ring) × rows, triangulated.
struct Grid {
    columns: usize,
    rows: usize,
    ring: bool,
}

impl Grid {
    fn index(&self, i: usize, j: usize) -> u32 {
        ((i % self.columns) * self.rows + j) as u32
    }

    /// Faces along the shorter 3D diagonal of each cell; `outward` orients them away from
    /// the rubber (outer surface), otherwise into the cavity.
    fn faces(&self, positions: &[Point], outward: bool) -> Vec<[u32; 3]> {
        let cells_u = if self.ring {
            self.columns
        } else {
            self.columns - 1
        };
        (0..cells_u)
            .into_par_iter()
            .flat_map_iter(|i| {
                let mut out = Vec::with_capacity(2 * (self.rows - 1));
                for j in 0..self.rows - 1 {
                    let a = self.index(i, j);
                    let b = self.index(i + 1, j);
                    let c = self.index(i + 1, j + 1);
                    let d = self.index(i, j + 1);
                    let p = |k: u32| positions[k as usize];
                    let tris = if (p(a) - p(c)).norm() <= (p(b) - p(d)).norm() {
                        [[a, b, c], [a, c, d]]
                    } else {
                        [[a, b, d], [b, c, d]]
                    };
                    for t in tris {
                        out.push(if outward { t } else { [t[0], t[2], t[1]] });
                    }
                }
                out.into_iter()
            })
            .collect()
    }
}

/// Number of intervals of at most `step` covering `length` (at least one).
fn intervals(length: f64, step: f64) -> usize {
    ((length / step).ceil() as usize).max(1)
}

fn grid_points(
    region: &ChartRegion,
    ring: bool,
    du: f64,
    dv: f64,
    layer: Layer,
    model: &TyreModel,
) -> (Grid, MaterialMesh) {
    let nu = intervals(region.u_length, du);
    let columns = if ring { nu } else { nu + 1 };
    let nv = intervals(region.v_max - region.v_min, dv);
    let rows = nv + 1;
    let step_u = region.u_length / nu as f64;
    let step_v = (region.v_max - region.v_min) / nv as f64;
    let circumference = model.circumference();
    let points: Vec<MaterialPoint> = (0..columns)
        .into_par_iter()
        .flat_map_iter(|i| {
            let u = crate::pattern::wrap(region.u_start + i as f64 * step_u, circumference);
            (0..rows).map(move |j| {
                let v = if j == nv {
                    region.v_max
                } else {
                    region.v_min + j as f64 * step_v
                };
                let h = match layer {
                    Layer::Outer => model.thickness(u, v).unwrap_or(0.0),
                    _ => 0.0,
                };
                MaterialPoint { u, v, h }
            })
        })
        .collect();
    let layers = vec![layer; points.len()];
    (
        Grid {
            columns,
            rows,
            ring,
        },
        MaterialMesh {
            points,
            layers,
            faces: Vec::new(),
        },
    )
}

/// The inner surface over `region` with about `edge` mm edges.
pub fn inner_mesh(model: &TyreModel, region: &ChartRegion, edge: f64) -> MaterialMesh {
    let ring = region.is_ring(model);
    let (grid, mut mesh) = grid_points(region, ring, edge, edge, Layer::Inner, model);
    let positions = reference_positions(model, &mesh);
    mesh.faces = grid.faces(&positions, false);
    mesh
}

/// The outer surface over `region` with about `edge` mm edges; with `bead_seats`, closed at
/// each bead toe the region reaches by the bead seat (from the toe to the heel), so that
/// inner and outer together bound the rubber.
pub fn outer_mesh(
    model: &TyreModel,
    region: &ChartRegion,
    edge: f64,
    bead_seats: bool,
) -> MaterialMesh {
    let ring = region.is_ring(model);
    let du = edge * model.centreline_radius() / model.outer_radius_bound();
    let (grid, mut mesh) = grid_points(
        region,
        ring,
        du,
        edge / OUTER_ROW_STRETCH,
        Layer::Outer,
        model,
    );
    let positions = reference_positions(model, &mesh);
    mesh.faces = grid.faces(&positions, true);
    if bead_seats {
        let half = model.half_length();
        for (side, boundary_row) in [(-1.0, 0usize), (1.0, grid.rows - 1)] {
            let v = if side < 0.0 {
                region.v_min
            } else {
                region.v_max
            };
            if (v.abs() - half).abs() > 1e-9 {
                continue;
            }
            add_bead_seat(model, &grid, boundary_row, side, edge, &mut mesh);
        }
    }
    refine(model, mesh, edge * SPLIT_FACTOR)
}

/// A strip from the toe (`h = 0`) to the outer surface (`h = t`) along the end normal,
/// sharing its last row with the outer grid's boundary row.
fn add_bead_seat(
    model: &TyreModel,
    grid: &Grid,
    boundary_row: usize,
    side: f64,
    edge: f64,
    mesh: &mut MaterialMesh,
) {
    let v = side * model.half_length();
    let height = model.spec().thickness.bead_mm;
    let layers_across = intervals(height, edge);
    let first = mesh.points.len() as u32;
    let column_points: Vec<u32> = (0..grid.columns)
        .map(|i| grid.index(i, boundary_row))
        .collect();
    // Rows 0..layers_across (toe to just below the surface); the last row is the outer grid.
    for &top in &column_points {
        let t = mesh.points[top as usize].h;
        let u = mesh.points[top as usize].u;
        for k in 0..layers_across {
            mesh.points.push(MaterialPoint {
                u,
                v,
                h: t * k as f64 / layers_across as f64,
            });
            mesh.layers.push(Layer::Interior);
        }
    }
    let at = |i: usize, k: usize| -> u32 {
        if k == layers_across {
            column_points[i % grid.columns]
        } else {
            first + ((i % grid.columns) * layers_across + k) as u32
        }
    };
    let cells_u = if grid.ring {
        grid.columns
    } else {
        grid.columns - 1
    };
    for i in 0..cells_u {
        for k in 0..layers_across {
            let a = at(i, k);
            let b = at(i + 1, k);
            let c = at(i + 1, k + 1);
            let d = at(i, k + 1);
            // The seat faces the axle: at the +z bead (u, h) runs like (u, v) on the outer
            // surface seen from outside, so the winding flips with the side.
            let tris = [[a, b, c], [a, c, d]];
            for t in tris {
                mesh.faces
                    .push(if side > 0.0 { [t[0], t[2], t[1]] } else { t });
            }
        }
    }
}

fn reference_positions(model: &TyreModel, mesh: &MaterialMesh) -> Vec<Point> {
    mesh.place(|m| model.material_point(m.u, m.v, m.h))
}

/// Chart midpoint of an edge: `u` the short way round the ring.
fn midpoint(model: &TyreModel, a: MaterialPoint, b: MaterialPoint, layer: Layer) -> MaterialPoint {
    let c = model.circumference();
    let mut du = b.u - a.u;
    if du > 0.5 * c {
        du -= c;
    } else if du < -0.5 * c {
        du += c;
    }
    let u = crate::pattern::wrap(a.u + 0.5 * du, c);
    let v = 0.5 * (a.v + b.v);
    let h = match layer {
        Layer::Inner => 0.0,
        Layer::Outer => model.thickness(u, v).unwrap_or(0.0),
        Layer::Interior => 0.5 * (a.h + b.h),
    };
    MaterialPoint { u, v, h }
}

/// The layer of an edge's midpoint: on a surface only if both ends are.
fn edge_layer(a: Layer, b: Layer) -> Layer {
    if a == b { a } else { Layer::Interior }
}

/// Splits edges longer than `max_edge` until none is left (or the rounds run out).
fn refine(model: &TyreModel, mut mesh: MaterialMesh, max_edge: f64) -> MaterialMesh {
    let mut positions = reference_positions(model, &mesh);
    for _ in 0..MAX_SPLIT_ROUNDS {
        let long_edges: Vec<(u32, u32)> = {
            let mut edges: Vec<(u32, u32)> = mesh
                .faces
                .par_iter()
                .flat_map_iter(|f| {
                    let p = &positions;
                    (0..3).filter_map(move |k| {
                        let (a, b) = (f[k], f[(k + 1) % 3]);
                        ((p[a as usize] - p[b as usize]).norm() > max_edge)
                            .then_some((a.min(b), a.max(b)))
                    })
                })
                .collect();
            edges.par_sort_unstable();
            edges.dedup();
            edges
        };
        if long_edges.is_empty() {
            break;
        }
        let first_new = mesh.points.len() as u32;
        let new_points: Vec<(MaterialPoint, Layer)> = long_edges
            .par_iter()
            .map(|&(a, b)| {
                let la = mesh.layers[a as usize];
                let lb = mesh.layers[b as usize];
                let layer = edge_layer(la, lb);
                (
                    midpoint(
                        model,
                        mesh.points[a as usize],
                        mesh.points[b as usize],
                        layer,
                    ),
                    layer,
                )
            })
            .collect();
        let new_positions: Vec<Point> = new_points
            .par_iter()
            .map(|(m, _)| model.material_point(m.u, m.v, m.h))
            .collect();
        let split = |a: u32, b: u32| -> Option<u32> {
            long_edges
                .binary_search(&(a.min(b), a.max(b)))
                .ok()
                .map(|k| first_new + k as u32)
        };
        for (m, l) in new_points {
            mesh.points.push(m);
            mesh.layers.push(l);
        }
        positions.extend(new_positions);
        let p = &positions;
        let faces: Vec<[u32; 3]> = mesh
            .faces
            .par_iter()
            .flat_map_iter(|&f| {
                split_face(
                    f,
                    [split(f[0], f[1]), split(f[1], f[2]), split(f[2], f[0])],
                    p,
                )
            })
            .collect();
        mesh.faces = faces;
    }
    mesh
}

/// The templates: `mids[k]` is the midpoint of edge `(f[k], f[k+1])` when it was split.
fn split_face(f: [u32; 3], mids: [Option<u32>; 3], p: &[Point]) -> Vec<[u32; 3]> {
    let count = mids.iter().filter(|m| m.is_some()).count();
    match count {
        0 => vec![f],
        1 => {
            let k = mids.iter().position(|m| m.is_some()).unwrap_or(0);
            let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
            let m = mids[k].unwrap_or(a);
            vec![[a, m, c], [m, b, c]]
        }
        2 => {
            // Rotate so that edges k and k+1 are split (edge k+2 is whole).
            let k = (0..3)
                .find(|&k| mids[k].is_some() && mids[(k + 1) % 3].is_some())
                .unwrap_or(0);
            let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
            let m0 = mids[k].unwrap_or(a);
            let m1 = mids[(k + 1) % 3].unwrap_or(b);
            // Corner triangle at b, then the quad a-m0-m1-c along its shorter diagonal.
            let d = |x: u32, y: u32| (p[x as usize] - p[y as usize]).norm();
            if d(a, m1) <= d(m0, c) {
                vec![[m0, b, m1], [a, m0, m1], [a, m1, c]]
            } else {
                vec![[m0, b, m1], [a, m0, c], [m0, m1, c]]
            }
        }
        _ => {
            let (a, b, c) = (f[0], f[1], f[2]);
            let (m0, m1, m2) = (
                mids[0].unwrap_or(a),
                mids[1].unwrap_or(b),
                mids[2].unwrap_or(c),
            );
            vec![[a, m0, m2], [m0, b, m1], [m2, m1, c], [m0, m1, m2]]
        }
    }
}

/// Edges used by exactly one face (the mesh boundary), as sorted vertex pairs.
pub fn boundary_edges(faces: &[[u32; 3]]) -> Vec<(u32, u32)> {
    let mut edges: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|f| (0..3).map(move |k| (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]))))
        .collect();
    edges.sort_unstable();
    let mut out = Vec::new();
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j] == edges[i] {
            j += 1;
        }
        if j - i == 1 {
            out.push(edges[i]);
        }
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::TyreSpec;

    fn small_region() -> ChartRegion {
        ChartRegion {
            u_start: 1500.0,
            u_length: 200.0,
            v_min: -140.0,
            v_max: 140.0,
        }
    }

    /// Every edge inside a consistently oriented mesh is used once in each direction.
    fn assert_consistently_oriented(faces: &[[u32; 3]]) {
        let mut directed: Vec<(u32, u32)> = faces
            .iter()
            .flat_map(|f| (0..3).map(move |k| (f[k], f[(k + 1) % 3])))
            .collect();
        directed.sort_unstable();
        for w in directed.windows(2) {
            assert_ne!(w[0], w[1], "edge used twice in the same direction");
        }
    }

    #[test]
    fn outer_edges_are_short_and_the_mesh_conforms() {
        for spec in [TyreSpec::agri(), TyreSpec::suv()] {
            let model = TyreModel::new(&spec).unwrap();
            let region = small_region();
            let edge = 3.0;
            let mesh = outer_mesh(&model, &region, edge, false);
            let p = reference_positions(&model, &mesh);
            let mut longest: f64 = 0.0;
            for f in &mesh.faces {
                for k in 0..3 {
                    longest = longest.max((p[f[k] as usize] - p[f[(k + 1) % 3] as usize]).norm());
                }
            }
            assert!(
                longest <= edge * SPLIT_FACTOR * 1.01,
                "{} longest {longest}",
                spec.name
            );
            // Conforming: the only boundary is the region's outline (no T-junction cracks).
            let boundary = boundary_edges(&mesh.faces);
            for (a, b) in boundary {
                let (pa, pb) = (mesh.points[a as usize], mesh.points[b as usize]);
                let on_outline = |m: MaterialPoint| {
                    (m.v - region.v_min).abs() < 1e-9
                        || (m.v - region.v_max).abs() < 1e-9
                        || (m.u - region.u_start).abs() < 1e-6
                        || (m.u - region.u_start - region.u_length).abs() < 1e-6
                };
                assert!(
                    on_outline(pa) && on_outline(pb),
                    "inner crack at {pa:?} {pb:?}"
                );
            }
            // Every vertex is on the outer surface at its material point.
            for m in mesh.points.iter().step_by(97) {
                assert!((m.h - model.thickness(m.u, m.v).unwrap()).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn faces_point_out_of_the_rubber() {
        let model = TyreModel::new(&TyreSpec::agri()).unwrap();
        let region = small_region();
        let outer = outer_mesh(&model, &region, 4.0, false);
        let inner = inner_mesh(&model, &region, 4.0);
        for (mesh, sign) in [(&outer, 1.0), (&inner, -1.0)] {
            let p = reference_positions(&model, mesh);
            let tri = TriangleMesh::new(PointCloud::from_positions(p), mesh.faces.clone());
            let mut agree = 0;
            for (f, face) in mesh.faces.iter().enumerate() {
                let m = mesh.points[face[0] as usize];
                let n = model.inner_point(m.u, m.v).normal;
                if tri.face_area_vector(f).dot(&n) * sign > 0.0 {
                    agree += 1;
                }
            }
            // Walls are steep but none faces backwards beyond a few steep cells.
            assert!(
                agree as f64 > 0.97 * mesh.faces.len() as f64,
                "{agree}/{}",
                mesh.faces.len()
            );
        }
    }

    #[test]
    fn whole_tyre_is_closed() {
        let model = TyreModel::new(&TyreSpec::suv()).unwrap();
        let region = ChartRegion::whole(&model);
        let outer = outer_mesh(&model, &region, 8.0, true);
        let inner = inner_mesh(&model, &region, 8.0);
        assert_consistently_oriented(&outer.faces);
        assert_consistently_oriented(&inner.faces);
        // Outer with seats: its boundary is the two toe circles, which the inner surface
        // also ends on.
        for (a, b) in boundary_edges(&outer.faces) {
            for m in [outer.points[a as usize], outer.points[b as usize]] {
                assert!(m.h.abs() < 1e-12 && (m.v.abs() - model.half_length()).abs() < 1e-9);
            }
        }
        for (a, b) in boundary_edges(&inner.faces) {
            for m in [inner.points[a as usize], inner.points[b as usize]] {
                assert!((m.v.abs() - model.half_length()).abs() < 1e-9);
            }
        }
    }
}
