//! Spatial indexes: a BVH over the triangles of a mesh for exact closest points (signed by
//! pseudo-normals, flagged at the mesh boundary) and first-hit ray casts.

mod aabb;
mod mesh_topology;
mod point_triangle;
mod ray_triangle;
mod signed_distance;
mod triangle_bvh;

pub use mesh_topology::{BOUNDARY_EDGE, MeshTopology, NON_MANIFOLD_EDGE, TopologyCounts};
pub use point_triangle::{TriangleFeature, TrianglePoint, closest_point_on_triangle};
pub use ray_triangle::{RayTriangleHit, ray_triangle};
pub use signed_distance::{MeshSurface, Orientation, SurfaceError, SurfaceProjection};
pub use triangle_bvh::{ClosestPoint, Ray, RayHit, TriangleBvh};
