//! Signed distance to a triangle mesh: the exact closest point (BVH), signed by the
//! pseudo-normal of the feature it lies on, and flagged when that feature is on the mesh
//! boundary (where a measured surface simply ends, so the distance means nothing).

use super::mesh_topology::{MeshTopology, TopologyCounts};
use super::point_triangle::TriangleFeature;
use super::triangle_bvh::{ClosestPoint, TriangleBvh};
use crate::geometry::{Point, TriangleMesh, Vector};
use rayon::prelude::*;

/// Why a mesh cannot be measured against.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SurfaceError {
    #[error("the mesh has no faces (a point cloud cannot be measured against; mesh it first)")]
    NoFaces,
    #[error("all {faces} faces of the mesh have zero area")]
    NoArea { faces: usize },
    #[error("face {face} uses vertex {index}, but the mesh has only {vertices} vertices")]
    BadIndex {
        face: usize,
        index: u32,
        vertices: usize,
    },
    #[error("vertex {index} has a non-finite coordinate")]
    NonFinite { index: usize },
}

/// Which side of the mesh counts as outside.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Orientation {
    /// Outside is where the face normals point (faces wound counter-clockwise seen from
    /// outside, the usual convention).
    #[default]
    AsWound,
    /// The faces are wound inwards: outside is opposite to the face normals.
    Flipped,
}

/// The closest point of a surface to a query point, with the signed distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceProjection {
    pub point: Point,
    /// Distance to `point` (mm), positive when the query is outside.
    pub signed_distance: f64,
    /// Outward unit pseudo-normal at `point` (the face normal inside a face).
    pub normal: Vector,
    pub face: u32,
    pub feature: TriangleFeature,
    /// The closest point lies on a boundary edge or vertex of the mesh.
    pub on_boundary: bool,
}

/// A mesh prepared for signed distance queries.
#[derive(Clone, Debug)]
pub struct MeshSurface {
    bvh: TriangleBvh,
    topology: MeshTopology,
    faces: Vec<[u32; 3]>,
    /// +1 or −1: multiplies the wound normals into outward ones.
    outward: f64,
}

impl MeshSurface {
    pub fn new(mesh: &TriangleMesh, orientation: Orientation) -> Result<MeshSurface, SurfaceError> {
        if mesh.faces.is_empty() {
            return Err(SurfaceError::NoFaces);
        }
        if let Some((face, index)) = mesh.first_bad_index() {
            return Err(SurfaceError::BadIndex {
                face,
                index,
                vertices: mesh.vertices.len(),
            });
        }
        if let Some(index) = mesh.vertices.first_non_finite() {
            return Err(SurfaceError::NonFinite { index });
        }
        let (bvh, topology) = rayon::join(|| TriangleBvh::build(mesh), || MeshTopology::new(mesh));
        if bvh.is_empty() {
            return Err(SurfaceError::NoArea {
                faces: mesh.faces.len(),
            });
        }
        Ok(MeshSurface {
            bvh,
            topology,
            faces: mesh.faces.clone(),
            outward: match orientation {
                Orientation::AsWound => 1.0,
                Orientation::Flipped => -1.0,
            },
        })
    }

    pub fn bvh(&self) -> &TriangleBvh {
        &self.bvh
    }

    pub fn topology_counts(&self) -> TopologyCounts {
        self.topology.counts()
    }

    /// Faces left out of the queries because they have no area.
    pub fn degenerate_faces(&self) -> usize {
        self.bvh.degenerate_faces()
    }

    /// The signed projection of `p` within `max_distance` (inclusive).
    pub fn project(&self, p: &Point, max_distance: f64) -> Option<SurfaceProjection> {
        self.bvh
            .closest_point(p, max_distance)
            .map(|c| self.signed(p, &c))
    }

    /// Signed projections of many points, in parallel, in the order of `points`.
    pub fn project_all(
        &self,
        points: &[Point],
        max_distance: f64,
    ) -> Vec<Option<SurfaceProjection>> {
        self.project_all_with_hints(points, None, max_distance)
    }

    /// As [`project_all`](Self::project_all) with upper bounds on the distances (see
    /// [`TriangleBvh::closest_points_with_hints`]).
    pub fn project_all_with_hints(
        &self,
        points: &[Point],
        hints: Option<&[f64]>,
        max_distance: f64,
    ) -> Vec<Option<SurfaceProjection>> {
        let closest = self
            .bvh
            .closest_points_with_hints(points, hints, max_distance);
        points
            .par_iter()
            .zip(closest)
            .map(|(p, c)| c.map(|c| self.signed(p, &c)))
            .collect()
    }

    fn signed(&self, p: &Point, c: &ClosestPoint) -> SurfaceProjection {
        let face = c.face as usize;
        let (normal, on_boundary) = match c.feature {
            TriangleFeature::Face => (self.topology.face_normal(face), false),
            TriangleFeature::Edge(k) => (
                self.topology.edge_normal(face, k as usize),
                self.topology.is_boundary_edge(face, k as usize),
            ),
            TriangleFeature::Vertex(k) => {
                let v = self.faces[face][k as usize] as usize;
                (
                    self.topology.vertex_normal(v),
                    self.topology.is_boundary_vertex(v),
                )
            }
        };
        let normal = normal * self.outward;
        let side = (p - c.point).dot(&normal);
        SurfaceProjection {
            point: c.point,
            signed_distance: if side < 0.0 { -c.distance } else { c.distance },
            normal,
            face: c.face,
            feature: c.feature,
            on_boundary,
        }
    }

    pub fn memory_bytes(&self) -> usize {
        self.bvh.memory_bytes()
            + self.topology.memory_bytes()
            + self.faces.capacity() * std::mem::size_of::<[u32; 3]>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PointCloud;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::TAU;

    /// A closed torus mesh (major radius `big`, minor `small`), outward wound.
    fn torus(n_around: usize, n_across: usize, big: f64, small: f64) -> TriangleMesh {
        let mut positions = Vec::new();
        for i in 0..n_around {
            let theta = TAU * i as f64 / n_around as f64;
            for j in 0..n_across {
                let phi = TAU * j as f64 / n_across as f64;
                let r = big + small * phi.cos();
                positions.push(Point::new(
                    r * theta.cos(),
                    r * theta.sin(),
                    small * phi.sin(),
                ));
            }
        }
        let id = |i: usize, j: usize| ((i % n_around) * n_across + j % n_across) as u32;
        let mut faces = Vec::new();
        for i in 0..n_around {
            for j in 0..n_across {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        TriangleMesh::new(PointCloud::from_positions(positions), faces)
    }

    #[test]
    fn torus_is_outward_wound_and_closed() {
        let mesh = torus(24, 12, 10.0, 3.0);
        let surface = MeshSurface::new(&mesh, Orientation::AsWound).unwrap();
        assert_eq!(surface.topology_counts(), TopologyCounts::default());
        let out = surface.project(&Point::new(20.0, 0.0, 0.0), 100.0).unwrap();
        assert!(out.signed_distance > 0.0);
    }

    /// Inside/outside from the sign agrees with the analytic torus wherever the point is
    /// farther from the analytic surface than the mesh's chord error, including the concave
    /// inner ring (where a face-normal sign goes wrong near edges).
    #[test]
    fn sign_matches_inside_outside_of_a_closed_torus() {
        let (big, small) = (10.0, 3.0);
        let mesh = torus(48, 24, big, small);
        let chord_error = small * (1.0 - (std::f64::consts::PI / 24.0).cos()) + 0.05;
        let surface = MeshSurface::new(&mesh, Orientation::AsWound).unwrap();
        let flipped = MeshSurface::new(&mesh, Orientation::Flipped).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut tested = 0;
        let points: Vec<Point> = (0..4000)
            .map(|_| {
                Point::new(
                    rng.random_range(-15.0..15.0),
                    rng.random_range(-15.0..15.0),
                    rng.random_range(-5.0..5.0),
                )
            })
            .collect();
        let projections = surface.project_all(&points, f64::INFINITY);
        for (p, proj) in points.iter().zip(&projections) {
            let ring = ((p.x * p.x + p.y * p.y).sqrt() - big).hypot(p.z) - small;
            if ring.abs() < chord_error {
                continue;
            }
            tested += 1;
            let proj = proj.unwrap();
            assert!(!proj.on_boundary);
            assert_eq!(proj.signed_distance > 0.0, ring > 0.0, "{p:?}: {proj:?}");
            let back = flipped.project(p, f64::INFINITY).unwrap();
            assert_eq!(back.signed_distance, -proj.signed_distance);
        }
        assert!(tested > 3000);
    }

    /// On an open sheet the boundary flag is set exactly when the closest point is on the rim.
    #[test]
    fn boundary_flag_marks_the_rim() {
        let n = 10;
        let mut positions = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                positions.push(Point::new(i as f64, j as f64, 0.1 * ((i * j) % 3) as f64));
            }
        }
        let id = |i: usize, j: usize| (i * (n + 1) + j) as u32;
        let mut faces = Vec::new();
        for i in 0..n {
            for j in 0..n {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let mesh = TriangleMesh::new(PointCloud::from_positions(positions), faces);
        let surface = MeshSurface::new(&mesh, Orientation::AsWound).unwrap();
        assert_eq!(surface.topology_counts().boundary_edges, 4 * n);
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let (mut rim, mut inside) = (0, 0);
        for _ in 0..4000 {
            let p = Point::new(
                rng.random_range(-3.0..13.0),
                rng.random_range(-3.0..13.0),
                rng.random_range(-2.0..2.0),
            );
            let proj = surface.project(&p, f64::INFINITY).unwrap();
            let q = proj.point;
            let on_rim = [q.x, q.y]
                .iter()
                .any(|&c| c.abs() < 1e-9 || (c - n as f64).abs() < 1e-9);
            // A closest point exactly on the rim from inside the sheet's footprint can only
            // happen on a set of measure zero; elsewhere the flag and the rim agree.
            assert_eq!(proj.on_boundary, on_rim, "{p:?} → {q:?}");
            if on_rim {
                rim += 1;
            } else {
                inside += 1;
            }
        }
        assert!(rim > 500 && inside > 500, "{rim} {inside}");
    }

    #[test]
    fn unusable_meshes_are_refused() {
        let cloud = PointCloud::from_positions(vec![Point::origin(), Point::new(1.0, 0.0, 0.0)]);
        let no_faces = TriangleMesh::from_cloud(cloud.clone());
        assert_eq!(
            MeshSurface::new(&no_faces, Orientation::AsWound).unwrap_err(),
            SurfaceError::NoFaces
        );
        let flat = TriangleMesh::new(cloud.clone(), vec![[0, 1, 1]]);
        assert_eq!(
            MeshSurface::new(&flat, Orientation::AsWound).unwrap_err(),
            SurfaceError::NoArea { faces: 1 }
        );
        let bad = TriangleMesh::new(cloud, vec![[0, 1, 5]]);
        assert!(matches!(
            MeshSurface::new(&bad, Orientation::AsWound),
            Err(SurfaceError::BadIndex { index: 5, .. })
        ));
    }
}
