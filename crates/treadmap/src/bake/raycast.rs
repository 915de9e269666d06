//! First hits of rays on a triangle mesh.
//!
//! The BVH traversal is parry3d's (single precision, glam types); the hit is then
//! recomputed in double precision on the triangle parry found, so thicknesses carry no f32
//! rounding (at 400 mm from the wheel centre an f32 step is 3e-5 mm, and the analytic
//! checks ask for 1e-3 mm). Everything that touches parry is in this file, so the ray
//! caster can be swapped for our own BVH later.

use crate::geometry::{Point, TriangleMesh, Vector};
use parry3d::math::Vector as PVector;
use parry3d::query::Ray;
use parry3d::shape::{CompositeShapeRef, TriMesh, TriMeshFlags};
use rayon::prelude::*;

/// Rays per rayon task: large enough to amortise scheduling, small enough to balance.
const RAYS_PER_TASK: usize = 4096;
/// The f32 traversal may report a hit a hair beyond the limit that the f64 refinement
/// puts inside, and vice versa; it searches this much farther (mm).
const TRAVERSAL_SLACK_MM: f64 = 1e-2;
/// A ray that runs exactly along a mesh edge can slip between its two triangles in single
/// precision; a miss is tried again from origins moved sideways by this much (mm), and the
/// hit triangle is then intersected with the original ray in double precision.
const EDGE_RETRY_OFFSET_MM: f64 = 1e-3;

/// A triangle mesh prepared for ray casting.
pub struct RayMesh {
    bvh: TriMesh,
    vertices: Vec<Point>,
    faces: Vec<[u32; 3]>,
}

/// Why a mesh cannot be ray cast.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RayMeshError {
    #[error("the mesh has no faces (a point cloud cannot be ray cast; give a mesh)")]
    NoFaces,
}

/// The first triangle a ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// Distance along the (unit) ray direction (mm).
    pub distance: f64,
    pub triangle: u32,
    /// The ray leaves through the triangle's front: its normal points along the ray.
    pub exits_front: bool,
}

impl RayMesh {
    pub fn new(mesh: &TriangleMesh) -> Result<RayMesh, RayMeshError> {
        if mesh.faces.is_empty() {
            return Err(RayMeshError::NoFaces);
        }
        let vertices: Vec<PVector> = mesh
            .positions()
            .iter()
            .map(|p| PVector::new(p.x as f32, p.y as f32, p.z as f32))
            .collect();
        // No flags: rays need neither topology nor pseudo-normals, and merging vertices
        // would renumber the triangles we refine against.
        let bvh = TriMesh::with_flags(vertices, mesh.faces.clone(), TriMeshFlags::empty())
            .map_err(|_| RayMeshError::NoFaces)?;
        Ok(RayMesh {
            bvh,
            vertices: mesh.positions().to_vec(),
            faces: mesh.faces.clone(),
        })
    }

    pub fn triangle_count(&self) -> usize {
        self.faces.len()
    }

    /// The f32 traversal: the triangle the ray from `o` first meets, if any.
    fn cast(&self, o: &Point, direction: &Vector, max_distance: f64) -> Option<u32> {
        let ray = Ray::new(
            PVector::new(o.x as f32, o.y as f32, o.z as f32),
            PVector::new(direction.x as f32, direction.y as f32, direction.z as f32),
        );
        CompositeShapeRef(&self.bvh)
            .cast_local_ray(&ray, (max_distance + TRAVERSAL_SLACK_MM) as f32, true)
            .map(|(t, _)| t)
    }

    /// First hit of the ray from `origin` along unit `direction` within `max_distance`.
    pub fn first_hit(
        &self,
        origin: &Point,
        direction: &Vector,
        max_distance: f64,
    ) -> Option<RayHit> {
        let triangle = self.cast(origin, direction, max_distance)?;
        self.refine(triangle, origin, direction, max_distance)
    }

    /// As [`first_hit`](Self::first_hit), but a miss is tried again from origins moved a
    /// hair sideways: for rays that should hit (their neighbours do) and may have slipped
    /// along an edge between two triangles.
    pub fn first_hit_across_edges(
        &self,
        origin: &Point,
        direction: &Vector,
        max_distance: f64,
    ) -> Option<RayHit> {
        let triangle = self.cast(origin, direction, max_distance).or_else(|| {
            let side = direction
                .cross(&Vector::x())
                .try_normalize(1e-6)
                .unwrap_or_else(|| direction.cross(&Vector::y()).normalize());
            let other = direction.cross(&side);
            // Two directions across the ray: an edge cannot lie along both.
            [side, other].into_iter().find_map(|d| {
                self.cast(
                    &(origin + d * EDGE_RETRY_OFFSET_MM),
                    direction,
                    max_distance,
                )
            })
        })?;
        self.refine(triangle, origin, direction, max_distance)
    }

    /// The hit on `triangle` of the original ray, in f64.
    fn refine(
        &self,
        triangle: u32,
        origin: &Point,
        direction: &Vector,
        max_distance: f64,
    ) -> Option<RayHit> {
        let [a, b, c] = self.faces[triangle as usize].map(|i| self.vertices[i as usize]);
        let (e1, e2) = (b - a, c - a);
        let normal = e1.cross(&e2);
        let denom = direction.dot(&normal);
        if denom == 0.0 {
            return None;
        }
        // Plane of the triangle in f64: exact distance along the ray.
        let distance = (a - origin).dot(&normal) / denom;
        (distance >= 0.0 && distance <= max_distance).then_some(RayHit {
            distance,
            triangle,
            exits_front: denom > 0.0,
        })
    }

    /// First hits of many rays, in parallel; `rays[k]` is (origin, unit direction).
    pub fn first_hits(&self, rays: &[(Point, Vector)], max_distance: f64) -> Vec<Option<RayHit>> {
        let mut hits = vec![None; rays.len()];
        hits.par_chunks_mut(RAYS_PER_TASK)
            .zip(rays.par_chunks(RAYS_PER_TASK))
            .for_each(|(out, chunk)| {
                for (h, (o, d)) in out.iter_mut().zip(chunk) {
                    *h = self.first_hit(o, d, max_distance);
                }
            });
        hits
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PointCloud;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random triangles in a box; rays through it. Brute force over every triangle in f64
    /// is the reference.
    #[test]
    fn first_hits_match_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut points = Vec::new();
        let mut faces = Vec::new();
        for t in 0..300u32 {
            let c = Point::new(
                rng.random_range(300.0..500.0),
                rng.random_range(-100.0..100.0),
                rng.random_range(-100.0..100.0),
            );
            for _ in 0..3 {
                points.push(
                    c + Vector::new(
                        rng.random_range(-20.0..20.0),
                        rng.random_range(-20.0..20.0),
                        rng.random_range(-20.0..20.0),
                    ),
                );
            }
            faces.push([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        let mesh = TriangleMesh::new(PointCloud::from_positions(points), faces);
        let ray_mesh = RayMesh::new(&mesh).unwrap();
        let rays: Vec<(Point, Vector)> = (0..2000)
            .map(|_| {
                let o = Point::new(
                    rng.random_range(250.0..550.0),
                    rng.random_range(-120.0..120.0),
                    rng.random_range(-120.0..120.0),
                );
                let d = Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize();
                (o, d)
            })
            .collect();
        let hits = ray_mesh.first_hits(&rays, 150.0);
        let mut agree = 0;
        let mut hit_count = 0;
        for ((o, d), hit) in rays.iter().zip(&hits) {
            let mut best: Option<f64> = None;
            for f in 0..mesh.faces.len() {
                let [a, b, c] = mesh.triangle(f);
                // Möller–Trumbore in f64.
                let (e1, e2) = (b - a, c - a);
                let p = d.cross(&e2);
                let det = e1.dot(&p);
                if det.abs() < 1e-12 {
                    continue;
                }
                let s = o - a;
                let u = s.dot(&p) / det;
                let q = s.cross(&e1);
                let v = d.dot(&q) / det;
                let t = e2.dot(&q) / det;
                if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && (0.0..=150.0).contains(&t) {
                    best = Some(best.map_or(t, |b: f64| b.min(t)));
                }
            }
            match (best, hit) {
                (Some(t), Some(h)) => {
                    hit_count += 1;
                    if (t - h.distance).abs() < 1e-9 {
                        agree += 1;
                    }
                }
                (None, None) => agree += 1,
                _ => {}
            }
        }
        // f32 traversal may disagree on rays that graze an edge: allow a handful.
        assert!(hit_count > 300, "{hit_count}");
        assert!(agree >= rays.len() - 3, "{agree} of {}", rays.len());
    }
}
