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

        // Faces around each vertex (compressed rows, filled in face order), built by counting
        // rather than by sorting the 3F edges: the edge queries below then look only at the
        // handful of faces around one vertex, in parallel.
        let n_vertices = positions.len();
        let mut offsets = vec![0usize; n_vertices + 1];
        for face in &mesh.faces {
            for &i in face {
                offsets[i as usize + 1] += 1;
            }
        }
        for v in 0..n_vertices {
            offsets[v + 1] += offsets[v];
        }
        let mut incident = vec![0u32; offsets[n_vertices]];
        let mut fill = offsets.clone();
        for (f, face) in mesh.faces.iter().enumerate() {
            for &i in face {
                incident[fill[i as usize]] = f as u32;
                fill[i as usize] += 1;
            }
        }
        drop(fill);
        let around = |v: u32| &incident[offsets[v as usize]..offsets[v as usize + 1]];

        // Per face edge: the other faces on it, whether this slot is the one that counts the
        // edge (lowest face index), and whether the two faces wind it the same way.
        let slots: Vec<[(u32, bool, bool); 3]> = mesh
            .faces
            .par_iter()
            .enumerate()
            .map(|(f, face)| {
                let f = f as u32;
                std::array::from_fn(|k| {
                    let (i, j) = (face[k], face[(k + 1) % 3]);
                    if i == j {
                        return (NON_MANIFOLD_EDGE, false, false);
                    }
                    let (mut others, mut lowest, mut last) = (0usize, f, u32::MAX);
                    let mut same_direction = false;
                    let mut neighbour = BOUNDARY_EDGE;
                    for &g in around(i) {
                        // A face listing a vertex twice appears twice in a row.
                        if g == f || g == last {
                            continue;
                        }
                        last = g;
                        let other = &mesh.faces[g as usize];
                        if !other.contains(&j) {
                            continue;
                        }
                        others += 1;
                        lowest = lowest.min(g);
                        neighbour = g;
                        let at = other.iter().position(|&x| x == i).unwrap_or(0);
                        same_direction = other[(at + 1) % 3] == j;
                    }
                    match others {
                        0 => (BOUNDARY_EDGE, true, false),
                        1 => (neighbour, f < neighbour, same_direction),
                        _ => (NON_MANIFOLD_EDGE, lowest == f, false),
                    }
                })
            })
            .collect();

        let mut counts = TopologyCounts::default();
        let mut boundary_vertices = vec![false; n_vertices];
        let mut edge_neighbours = Vec::with_capacity(slots.len());
        for (face, slot) in mesh.faces.iter().zip(&slots) {
            for (k, &(neighbour, counts_edge, same_direction)) in slot.iter().enumerate() {
                if !counts_edge {
                    continue;
                }
                match neighbour {
                    BOUNDARY_EDGE => {
                        counts.boundary_edges += 1;
                        boundary_vertices[face[k] as usize] = true;
                        boundary_vertices[face[(k + 1) % 3] as usize] = true;
                    }
                    NON_MANIFOLD_EDGE => counts.non_manifold_edges += 1,
                    _ => counts.inconsistently_oriented_edges += same_direction as usize,
                }
            }
            edge_neighbours.push(slot.map(|(neighbour, _, _)| neighbour));
        }

        let vertex_normals: Vec<Vector> = (0..n_vertices as u32)
            .into_par_iter()
            .map(|v| {
                let mut sum = Vector::zeros();
                let mut last = u32::MAX;
                for &g in around(v) {
                    if g == last {
                        continue;
                    }
                    last = g;
                    let n = face_normals[g as usize];
                    let face = &mesh.faces[g as usize];
                    let k = face.iter().position(|&x| x == v).unwrap_or(0);
                    let p = positions[v as usize];
                    let e1 = positions[face[(k + 1) % 3] as usize] - p;
                    let e2 = positions[face[(k + 2) % 3] as usize] - p;
                    if let Some(angle) = corner_angle(&e1, &e2) {
                        sum += n * angle;
                    }
                }
                sum.try_normalize(0.0).unwrap_or_else(Vector::zeros)
            })
            .collect();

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
