//! Which faces meet at each edge, which edges and vertices lie on the mesh boundary, and the
//! pseudo-normals that sign a distance correctly at edges and vertices too (Bærentzen &
//! Aanæs, "Signed distance computation using the angle weighted pseudonormal", 2005): the
//! normal of a face, the sum of the two face normals at an edge, the angle-weighted sum of the
//! face normals around a vertex.

use crate::geometry::{TriangleMesh, Vector};
use rayon::prelude::*;
use serde::Serialize;

/// Marks a face edge that no other face shares.
pub const BOUNDARY_EDGE: u32 = u32::MAX;
/// Marks a face edge shared by three or more faces, or one with a repeated vertex.
pub const NON_MANIFOLD_EDGE: u32 = u32::MAX - 1;

/// Counts that describe how well-formed the mesh is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct TopologyCounts {
    /// Edges used by one face only (the rim of the mesh and of its holes).
    pub boundary_edges: usize,
    /// Edges used by three or more faces.
    pub non_manifold_edges: usize,
    /// Edges whose two faces run along them in the same direction: their normals disagree
    /// about which side is out.
    pub inconsistently_oriented_edges: usize,
}

/// Edge adjacency, boundary flags and pseudo-normals of a mesh.
#[derive(Clone, Debug)]
pub struct MeshTopology {
    /// Unit normal per face (zero for a face without area).
    face_normals: Vec<Vector>,
    /// Per face and local edge `k` (corner `k` to `k + 1`): the face across it, or
    /// [`BOUNDARY_EDGE`] / [`NON_MANIFOLD_EDGE`].
    edge_neighbours: Vec<[u32; 3]>,
    /// Angle-weighted unit pseudo-normal per vertex (zero for unused vertices).
    vertex_normals: Vec<Vector>,
    boundary_vertices: Vec<bool>,
    counts: TopologyCounts,
}

impl MeshTopology {
    pub fn new(mesh: &TriangleMesh) -> MeshTopology {
        let positions = mesh.positions();
        let face_normals: Vec<Vector> = (0..mesh.faces.len())
            .into_par_iter()
            .map(|f| {
                mesh.face_area_vector(f)
                    .try_normalize(0.0)
                    .unwrap_or_else(Vector::zeros)
            })
            .collect();

        // Every face edge keyed by its (smaller, larger) vertex pair; equal keys are the
        // faces that share an edge.
        let mut keyed: Vec<(u64, u32)> = mesh
            .faces
            .par_iter()
            .enumerate()
            .flat_map_iter(|(f, face)| {
                (0..3).map(move |k| {
                    let (i, j) = (face[k], face[(k + 1) % 3]);
                    let key = ((i.min(j) as u64) << 32) | i.max(j) as u64;
                    (key, (f * 3 + k) as u32)
                })
            })
            .collect();
        keyed.par_sort_unstable();

        let mut edge_neighbours = vec![[BOUNDARY_EDGE; 3]; mesh.faces.len()];
        let mut boundary_vertices = vec![false; positions.len()];
        let mut counts = TopologyCounts::default();
        let mut start = 0;
        while start < keyed.len() {
            let key = keyed[start].0;
            let mut end = start + 1;
            while end < keyed.len() && keyed[end].0 == key {
                end += 1;
            }
            let (i, j) = ((key >> 32) as u32, key as u32);
            let group = &keyed[start..end];
            let slot = |entry: u32| ((entry / 3) as usize, (entry % 3) as usize);
            if i == j {
                for &(_, e) in group {
                    let (f, k) = slot(e);
                    edge_neighbours[f][k] = NON_MANIFOLD_EDGE;
                }
            } else if group.len() == 1 {
                counts.boundary_edges += 1;
                boundary_vertices[i as usize] = true;
                boundary_vertices[j as usize] = true;
            } else if group.len() == 2 {
                let (f0, k0) = slot(group[0].1);
                let (f1, k1) = slot(group[1].1);
                edge_neighbours[f0][k0] = f1 as u32;
                edge_neighbours[f1][k1] = f0 as u32;
                // Consistent winding runs the shared edge in opposite directions.
                if mesh.faces[f0][k0] == mesh.faces[f1][k1] {
                    counts.inconsistently_oriented_edges += 1;
                }
            } else {
                counts.non_manifold_edges += 1;
                for &(_, e) in group {
                    let (f, k) = slot(e);
                    edge_neighbours[f][k] = NON_MANIFOLD_EDGE;
                }
            }
            start = end;
        }

        let mut vertex_normals = vec![Vector::zeros(); positions.len()];
        for (f, face) in mesh.faces.iter().enumerate() {
            let n = face_normals[f];
            if n == Vector::zeros() {
                continue;
            }
            for k in 0..3 {
                let p = positions[face[k] as usize];
                let e1 = positions[face[(k + 1) % 3] as usize] - p;
                let e2 = positions[face[(k + 2) % 3] as usize] - p;
                if let Some(angle) = corner_angle(&e1, &e2) {
                    vertex_normals[face[k] as usize] += n * angle;
                }
            }
        }
        vertex_normals.par_iter_mut().for_each(|n| {
            *n = n.try_normalize(0.0).unwrap_or_else(Vector::zeros);
        });

        MeshTopology {
            face_normals,
            edge_neighbours,
            vertex_normals,
            boundary_vertices,
            counts,
        }
    }

    pub fn counts(&self) -> TopologyCounts {
        self.counts
    }

    pub fn face_normal(&self, face: usize) -> Vector {
        self.face_normals[face]
    }

    /// The face across local edge `k` of `face`, `None` at a boundary or non-manifold edge.
    pub fn neighbour(&self, face: usize, k: usize) -> Option<usize> {
        let n = self.edge_neighbours[face][k];
        (n != BOUNDARY_EDGE && n != NON_MANIFOLD_EDGE).then_some(n as usize)
    }

    pub fn is_boundary_edge(&self, face: usize, k: usize) -> bool {
        self.edge_neighbours[face][k] == BOUNDARY_EDGE
    }

    pub fn is_boundary_vertex(&self, vertex: usize) -> bool {
        self.boundary_vertices[vertex]
    }

    /// Unit pseudo-normal of local edge `k` of `face`: the mean of the normals of the faces
    /// that share it (the face's own normal at a boundary or non-manifold edge).
    pub fn edge_normal(&self, face: usize, k: usize) -> Vector {
        let own = self.face_normals[face];
        match self.neighbour(face, k) {
            Some(other) => (own + self.face_normals[other])
                .try_normalize(0.0)
                .unwrap_or(own),
            None => own,
        }
    }

    /// Angle-weighted unit pseudo-normal of a vertex.
    pub fn vertex_normal(&self, vertex: usize) -> Vector {
        self.vertex_normals[vertex]
    }

    pub fn memory_bytes(&self) -> usize {
        self.face_normals.capacity() * std::mem::size_of::<Vector>()
            + self.edge_neighbours.capacity() * std::mem::size_of::<[u32; 3]>()
            + self.vertex_normals.capacity() * std::mem::size_of::<Vector>()
            + self.boundary_vertices.capacity()
    }
}

/// The angle between two edge vectors, `None` when one has no length.
fn corner_angle(e1: &Vector, e2: &Vector) -> Option<f64> {
    let (n1, n2) = (e1.norm(), e2.norm());
    if n1 == 0.0 || n2 == 0.0 {
        return None;
    }
    // atan2 of |cross| and dot is accurate at every angle, unlike acos of the dot.
    Some(e1.cross(e2).norm().atan2(e1.dot(e2)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Point, PointCloud};

    /// A closed unit cube, 12 outward-wound triangles.
    pub(crate) fn cube() -> TriangleMesh {
        let positions = (0..8)
            .map(|i| Point::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        let faces = vec![
            [0, 2, 1],
            [1, 2, 3], // z = 0, normal −z
            [4, 5, 6],
            [5, 7, 6], // z = 1, +z
            [0, 1, 4],
            [1, 5, 4], // y = 0, −y
            [2, 6, 3],
            [3, 6, 7], // y = 1, +y
            [0, 4, 2],
            [2, 4, 6], // x = 0, −x
            [1, 3, 5],
            [3, 7, 5], // x = 1, +x
        ];
        TriangleMesh::new(PointCloud::from_positions(positions), faces)
    }

    #[test]
    fn closed_cube_has_no_boundary_and_diagonal_corner_normals() {
        let mesh = cube();
        let topo = MeshTopology::new(&mesh);
        assert_eq!(topo.counts(), TopologyCounts::default());
        for v in 0..8 {
            assert!(!topo.is_boundary_vertex(v));
            let p = mesh.positions()[v];
            let outward = (p - Point::new(0.5, 0.5, 0.5)).normalize();
            // Angle weighting makes the corner normal the diagonal although the two faces of
            // each side split the corner differently.
            assert!(
                (topo.vertex_normal(v) - outward).norm() < 1e-12,
                "vertex {v}"
            );
        }
        for f in 0..12 {
            for k in 0..3 {
                assert!(topo.neighbour(f, k).is_some());
            }
        }
    }

    #[test]
    fn open_and_misoriented_meshes_are_counted() {
        let mut mesh = cube();
        mesh.faces.truncate(10); // remove the +x side
        let topo = MeshTopology::new(&mesh);
        assert_eq!(topo.counts().boundary_edges, 4);
        assert!(topo.is_boundary_vertex(1) && !topo.is_boundary_vertex(0));

        let mut flipped = cube();
        flipped.faces[0] = [0, 1, 2];
        let topo = MeshTopology::new(&flipped);
        assert_eq!(topo.counts().inconsistently_oriented_edges, 3);

        let mut fin = cube();
        fin.vertices.positions.push(Point::new(0.5, -1.0, 0.0));
        fin.faces.push([0, 1, 8]);
        let topo = MeshTopology::new(&fin);
        assert_eq!(topo.counts().non_manifold_edges, 1);
    }
}
