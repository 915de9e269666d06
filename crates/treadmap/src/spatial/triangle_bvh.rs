//! A bounding volume hierarchy over the triangles of a mesh, for exact closest-point queries
//! and first-hit ray casts.
//!
//! Why our own and not parry3d's: CRATES.md measured parry3d 0.31 at ~4.7 s for 1M point
//! projections onto a 1M-triangle mesh on this machine, and its projection does not say which
//! feature (vertex, edge, face) the closest point lies on, which the pseudo-normal sign and the
//! boundary test need. This one stores boxes in `f32` (rounded outwards, so pruning stays
//! exact) and triangles in `f64` in leaf order, sorts batch queries along a Morton curve and
//! starts each query with the bound the previous one gives through the triangle inequality
//! (`d(p) ≤ |p − p_prev| + d(p_prev)`), which prunes most of the tree before the first leaf.
//! See BENCHMARKS.md for the figures against CloudCompare and Open3D (Embree).

use super::aabb::{Aabb, StoredAabb};
use super::point_triangle::{TriangleFeature, closest_point_on_triangle};
use super::ray_triangle::ray_triangle;
use crate::geometry::{Point, TriangleMesh, Vector};
use rayon::prelude::*;

/// Triangles per leaf at most (below this, testing them beats another box test).
const MAX_LEAF_TRIANGLES: usize = 4;
/// SAH bins per split.
const SAH_BINS: usize = 16;
/// Subtrees with more triangles than this are built in parallel.
const PARALLEL_BUILD_MIN: usize = 8192;
/// Below this depth splits follow the SAH; deeper ones split at the median, so the tree depth
/// stays bounded (≤ this + 32) on any input and the fixed traversal stack cannot overflow.
const SAH_DEPTH_LIMIT: usize = 48;
const TRAVERSAL_STACK: usize = SAH_DEPTH_LIMIT + 40;
/// Queries per parallel task in batch calls; consecutive queries share the warm-start bound.
const QUERY_CHUNK: usize = 512;
/// Relative slack on a warm-start bound, for the rounding in `|p − p_prev| + d(p_prev)`.
const WARM_START_SLACK: f64 = 1e-9;

/// An inner node holding the boxes of both its children, so that one cache line answers
/// both box tests (a node per child would cost a second, usually distant, load). Child `k`
/// is a leaf of `count[k] > 0` triangles from `first[k]`, an inner node at `first[k]` when
/// `count[k] == 0`, or nothing when `first[k] == EMPTY_CHILD` (only in a one-leaf tree).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node {
    bounds: [StoredAabb; 2],
    first: [u32; 2],
    count: [u32; 2],
}

const EMPTY_CHILD: u32 = u32::MAX;

/// A triangle as stored: one corner and the two edges from it.
#[derive(Clone, Copy, Debug)]
struct StoredTriangle {
    a: Point,
    ab: Vector,
    ac: Vector,
}

/// The closest point of the mesh to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    pub point: Point,
    /// Unsigned distance (mm).
    pub distance: f64,
    /// Index of the face in the mesh the BVH was built from.
    pub face: u32,
    /// Where on that face the point lies.
    pub feature: TriangleFeature,
}

/// The first crossing of a ray with the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// Distance along the ray in units of its direction's length.
    pub t: f64,
    pub point: Point,
    pub face: u32,
    /// Barycentric weights of the face's corners 1 and 2.
    pub u: f64,
    pub v: f64,
}

/// A ray `origin + t·direction`, `0 ≤ t ≤ t_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Point,
    pub direction: Vector,
    pub t_max: f64,
}

/// BVH over the non-degenerate faces of a mesh (positions copied, so the mesh may be dropped).
#[derive(Clone, Debug)]
pub struct TriangleBvh {
    nodes: Vec<Node>,
    triangles: Vec<StoredTriangle>,
    /// Mesh face index of each stored triangle.
    faces: Vec<u32>,
    degenerate_faces: usize,
}

struct BuildPrim {
    bounds: Aabb,
    centroid: [f64; 3],
    face: u32,
}

enum BuildNode {
    Leaf {
        bounds: Aabb,
        start: usize,
        count: usize,
    },
    Inner {
        bounds: Aabb,
        left: Box<BuildNode>,
        right: Box<BuildNode>,
    },
}

impl BuildNode {
    fn bounds(&self) -> &Aabb {
        match self {
            BuildNode::Leaf { bounds, .. } | BuildNode::Inner { bounds, .. } => bounds,
        }
    }
}

/// Whether a triangle is too thin to have a normal: its area vector is below 1e-14 of the
/// product of its edge lengths (three collinear corners, or a repeated vertex).
pub(crate) fn is_degenerate(ab: &Vector, ac: &Vector) -> bool {
    const DEGENERATE_SINE: f64 = 1e-14;
    let cross = ab.cross(ac).norm_squared();
    cross <= DEGENERATE_SINE * DEGENERATE_SINE * ab.norm_squared() * ac.norm_squared()
}

impl TriangleBvh {
    /// Builds the hierarchy over every face of `mesh` that has an area. Faces must index
    /// existing vertices (the readers check this).
    pub fn build(mesh: &TriangleMesh) -> TriangleBvh {
        let positions = mesh.positions();
        let prims: Vec<Option<BuildPrim>> = mesh
            .faces
            .par_iter()
            .enumerate()
            .map(|(f, face)| {
                let [a, b, c] = face.map(|i| positions[i as usize]);
                if is_degenerate(&(b - a), &(c - a)) {
                    return None;
                }
                let mut bounds = Aabb::EMPTY;
                for p in [&a, &b, &c] {
                    bounds.grow_point(p);
                }
                Some(BuildPrim {
                    centroid: [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0),
                    bounds,
                    face: f as u32,
                })
            })
            .collect();
        let degenerate_faces = prims.iter().filter(|p| p.is_none()).count();
        let mut prims: Vec<BuildPrim> = prims.into_iter().flatten().collect();
        let mut nodes = Vec::with_capacity(prims.len() / 2 + 1);
        if !prims.is_empty() {
            let root = build_node(&mut prims, 0, 0);
            flatten(&root, &mut nodes);
        }
        let triangles = prims
            .par_iter()
            .map(|p| {
                let [a, b, c] = mesh.triangle(p.face as usize);
                StoredTriangle {
                    a,
                    ab: b - a,
                    ac: c - a,
                }
            })
            .collect();
        let faces = prims.iter().map(|p| p.face).collect();
        TriangleBvh {
            nodes,
            triangles,
            faces,
            degenerate_faces,
        }
    }

    /// Triangles in the hierarchy.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Faces left out because they have no area.
    pub fn degenerate_faces(&self) -> usize {
        self.degenerate_faces
    }

    /// Heap bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.triangles.capacity() * std::mem::size_of::<StoredTriangle>()
            + self.faces.capacity() * std::mem::size_of::<u32>()
    }

    /// The closest point of the mesh to `p` within `max_distance` (inclusive), exactly.
    pub fn closest_point(&self, p: &Point, max_distance: f64) -> Option<ClosestPoint> {
        self.closest_within(p, max_distance * max_distance)
    }

    /// Closest points for many queries, in parallel, in the order of `points`.
    pub fn closest_points(&self, points: &[Point], max_distance: f64) -> Vec<Option<ClosestPoint>> {
        self.closest_points_with_hints(points, None, max_distance)
    }

    /// As [`closest_points`](Self::closest_points), with a known upper bound on each point's
    /// distance (`hints[i]`, `f64::INFINITY` for none): ICP passes the last distance plus how
    /// far the point moved since, which confines each query to a few nodes. A hint that is
    /// too small costs a second query, never a wrong answer.
    pub fn closest_points_with_hints(
        &self,
        points: &[Point],
        hints: Option<&[f64]>,
        max_distance: f64,
    ) -> Vec<Option<ClosestPoint>> {
        let order = morton_order(points);
        let max_d2 = max_distance * max_distance;
        let sorted: Vec<Option<ClosestPoint>> = order
            .par_chunks(QUERY_CHUNK)
            .flat_map_iter(|chunk| {
                let mut previous: Option<(Point, f64)> = None;
                chunk.iter().map(move |&i| {
                    let p = points[i as usize];
                    let mut bound = hints.map_or(f64::INFINITY, |h| h[i as usize]);
                    if let Some((q, d)) = previous {
                        bound = bound.min(d + (p - q).norm());
                    }
                    let bound = bound * (1.0 + WARM_START_SLACK);
                    let mut found = None;
                    if bound * bound < max_d2 {
                        found = self.closest_within(&p, bound * bound);
                    }
                    if found.is_none() {
                        found = self.closest_within(&p, max_d2);
                    }
                    previous = found.map(|c| (p, c.distance));
                    found
                })
            })
            .collect();
        let mut out = vec![None; points.len()];
        for (&i, result) in order.iter().zip(sorted) {
            out[i as usize] = result;
        }
        out
    }

    fn closest_within(&self, p: &Point, max_d2: f64) -> Option<ClosestPoint> {
        if self.nodes.is_empty() || max_d2.is_nan() {
            return None;
        }
        let query = [p.x, p.y, p.z];
        let mut best_d2 = max_d2;
        let mut best: Option<(usize, Point, TriangleFeature)> = None;
        let mut stack = [(0u32, 0.0f64); TRAVERSAL_STACK];
        let mut depth = 0usize;
        let mut current = 0usize;
        loop {
            let node = &self.nodes[current];
            let d = [
                node.bounds[0].distance_squared(&query),
                node.bounds[1].distance_squared(&query),
            ];
            let order = if d[0] <= d[1] { [0, 1] } else { [1, 0] };
            let mut next = None;
            for k in order {
                if d[k] > best_d2 || node.first[k] == EMPTY_CHILD {
                    continue;
                }
                if node.count[k] > 0 {
                    let start = node.first[k] as usize;
                    for t in start..start + node.count[k] as usize {
                        let tri = &self.triangles[t];
                        let c = closest_point_on_triangle(p, &tri.a, &tri.ab, &tri.ac);
                        let d2 = (p - c.point).norm_squared();
                        if d2 <= best_d2 {
                            best_d2 = d2;
                            best = Some((t, c.point, c.feature));
                        }
                    }
                } else if next.is_none() {
                    next = Some(node.first[k] as usize);
                } else {
                    stack[depth] = (node.first[k], d[k]);
                    depth += 1;
                }
            }
            if let Some(n) = next {
                current = n;
                continue;
            }
            // Pop the next subtree that can still hold something closer.
            loop {
                if depth == 0 {
                    return best.map(|(t, point, feature)| ClosestPoint {
                        point,
                        distance: best_d2.sqrt(),
                        face: self.faces[t],
                        feature,
                    });
                }
                depth -= 1;
                let (n, d2) = stack[depth];
                if d2 <= best_d2 {
                    current = n as usize;
                    break;
                }
            }
        }
    }

    /// The first crossing of `ray` with the mesh (either side of a face counts).
    pub fn first_hit(&self, ray: &Ray) -> Option<RayHit> {
        if self.nodes.is_empty() {
            return None;
        }
        let origin = [ray.origin.x, ray.origin.y, ray.origin.z];
        let inv_dir = [0, 1, 2].map(|k| 1.0 / ray.direction[k]);
        let mut best_t = ray.t_max;
        let mut best: Option<(usize, f64, f64)> = None;
        let mut stack = [(0u32, 0.0f64); TRAVERSAL_STACK];
        let mut depth = 0usize;
        let mut current = 0usize;
        loop {
            let node = &self.nodes[current];
            let entry = |k: usize| {
                if node.first[k] == EMPTY_CHILD {
                    None
                } else {
                    node.bounds[k].ray_entry(&origin, &inv_dir, best_t)
                }
            };
            let t = [entry(0), entry(1)];
            let order = match t {
                [Some(a), Some(b)] if b < a => [1, 0],
                _ => [0, 1],
            };
            let mut next = None;
            for k in order {
                let Some(t_entry) = t[k] else { continue };
                if t_entry > best_t {
                    continue;
                }
                if node.count[k] > 0 {
                    let start = node.first[k] as usize;
                    for i in start..start + node.count[k] as usize {
                        let tri = &self.triangles[i];
                        if let Some(hit) = ray_triangle(
                            &ray.origin,
                            &ray.direction,
                            best_t,
                            &tri.a,
                            &tri.ab,
                            &tri.ac,
                        ) {
                            best_t = hit.t;
                            best = Some((i, hit.u, hit.v));
                        }
                    }
                } else if next.is_none() {
                    next = Some(node.first[k] as usize);
                } else {
                    stack[depth] = (node.first[k], t_entry);
                    depth += 1;
                }
            }
            if let Some(n) = next {
                current = n;
                continue;
            }
            loop {
                if depth == 0 {
                    return best.map(|(i, u, v)| RayHit {
                        t: best_t,
                        point: ray.origin + ray.direction * best_t,
                        face: self.faces[i],
                        u,
                        v,
                    });
                }
                depth -= 1;
                let (n, t_entry) = stack[depth];
                if t_entry <= best_t {
                    current = n as usize;
                    break;
                }
            }
        }
    }

    /// First hits for many rays, in parallel, in the order of `rays`.
    pub fn first_hits(&self, rays: &[Ray]) -> Vec<Option<RayHit>> {
        rays.par_iter().map(|r| self.first_hit(r)).collect()
    }
}

/// Query indices sorted along a Morton (Z-order) curve over the points' bounding box, so that
/// consecutive queries are near each other (warm start, cache reuse).
fn morton_order(points: &[Point]) -> Vec<u32> {
    const BITS: u32 = 21;
    let Some(bounds) = crate::geometry::Bounds::of_points(points) else {
        return Vec::new();
    };
    let extent = bounds.largest_extent().max(f64::MIN_POSITIVE);
    let scale = ((1u64 << BITS) - 1) as f64 / extent;
    let mut keyed: Vec<(u64, u32)> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let cell = |k: usize| {
                let v = ((p[k] - bounds.min[k]) * scale).clamp(0.0, ((1u64 << BITS) - 1) as f64);
                spread_bits(v as u64)
            };
            (cell(0) | (cell(1) << 1) | (cell(2) << 2), i as u32)
        })
        .collect();
    keyed.par_sort_unstable_by_key(|&(key, _)| key);
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// Spreads the low 21 bits of `v` so that there are two zero bits between each.
fn spread_bits(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f00000000ffff;
    x = (x | (x << 16)) & 0x1f0000ff0000ff;
    x = (x | (x << 8)) & 0x100f00f00f00f00f;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3;
    x = (x | (x << 2)) & 0x1249249249249249;
    x
}

fn bounds_of(prims: &[BuildPrim]) -> (Aabb, Aabb) {
    let mut bounds = Aabb::EMPTY;
    let mut centroids = Aabb::EMPTY;
    for p in prims {
        bounds.grow(&p.bounds);
        for k in 0..3 {
            centroids.min[k] = centroids.min[k].min(p.centroid[k]);
            centroids.max[k] = centroids.max[k].max(p.centroid[k]);
        }
    }
    (bounds, centroids)
}

/// Builds the subtree over `prims`, which start at `offset` in the final triangle order.
fn build_node(prims: &mut [BuildPrim], offset: usize, depth: usize) -> BuildNode {
    let (bounds, centroids) = bounds_of(prims);
    let n = prims.len();
    if n <= MAX_LEAF_TRIANGLES {
        return BuildNode::Leaf {
            bounds,
            start: offset,
            count: n,
        };
    }
    let axis = (0..3)
        .max_by(|&a, &b| {
            (centroids.max[a] - centroids.min[a]).total_cmp(&(centroids.max[b] - centroids.min[b]))
        })
        .unwrap_or(0);
    let extent = centroids.max[axis] - centroids.min[axis];
    let mid = if extent > 0.0 && depth < SAH_DEPTH_LIMIT {
        sah_partition(prims, axis, centroids.min[axis], extent)
    } else {
        None
    }
    .unwrap_or_else(|| {
        // Median split: always progresses, also when every centroid coincides.
        let half = n / 2;
        prims.select_nth_unstable_by(half, |a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
        half
    });
    let (left_prims, right_prims) = prims.split_at_mut(mid);
    let (left, right) = if n > PARALLEL_BUILD_MIN {
        rayon::join(
            || build_node(left_prims, offset, depth + 1),
            || build_node(right_prims, offset + mid, depth + 1),
        )
    } else {
        (
            build_node(left_prims, offset, depth + 1),
            build_node(right_prims, offset + mid, depth + 1),
        )
    };
    BuildNode::Inner {
        bounds,
        left: Box::new(left),
        right: Box::new(right),
    }
}

/// Partitions `prims` at the cheapest of the binned SAH split planes along `axis`; returns
/// the split index, or `None` when every split leaves one side empty.
fn sah_partition(prims: &mut [BuildPrim], axis: usize, lo: f64, extent: f64) -> Option<usize> {
    let scale = SAH_BINS as f64 / extent;
    let bin_of = |c: f64| (((c - lo) * scale) as usize).min(SAH_BINS - 1);
    let mut bin_bounds = [Aabb::EMPTY; SAH_BINS];
    let mut bin_counts = [0usize; SAH_BINS];
    for p in prims.iter() {
        let b = bin_of(p.centroid[axis]);
        bin_bounds[b].grow(&p.bounds);
        bin_counts[b] += 1;
    }
    // Cost of splitting after bin i: area(left) × n_left + area(right) × n_right.
    let mut right_area = [0.0; SAH_BINS];
    let mut right_count = [0usize; SAH_BINS];
    let mut acc = Aabb::EMPTY;
    let mut count = 0;
    for i in (1..SAH_BINS).rev() {
        acc.grow(&bin_bounds[i]);
        count += bin_counts[i];
        right_area[i] = acc.half_area();
        right_count[i] = count;
    }
    let mut best: Option<(f64, usize)> = None;
    let mut left = Aabb::EMPTY;
    let mut left_count = 0;
    for i in 0..SAH_BINS - 1 {
        left = left.union(&bin_bounds[i]);
        left_count += bin_counts[i];
        let right_n = right_count[i + 1];
        if left_count == 0 || right_n == 0 {
            continue;
        }
        let cost = left.half_area() * left_count as f64 + right_area[i + 1] * right_n as f64;
        if best.is_none_or(|(c, _)| cost < c) {
            best = Some((cost, i));
        }
    }
    let (_, split_bin) = best?;
    // In-place partition: bins ≤ split_bin to the front.
    let mut i = 0;
    let mut j = prims.len();
    while i < j {
        if bin_of(prims[i].centroid[axis]) <= split_bin {
            i += 1;
        } else {
            j -= 1;
            prims.swap(i, j);
        }
    }
    (i > 0 && i < prims.len()).then_some(i)
}

/// Writes the inner nodes of the tree under `root` depth first (root at index 0).
fn flatten(root: &BuildNode, nodes: &mut Vec<Node>) {
    match root {
        BuildNode::Leaf { .. } => {
            let (bounds, first, count) = child_slot(root, nodes);
            nodes.push(Node {
                bounds: [bounds, StoredAabb::from_exact(&Aabb::EMPTY)],
                first: [first, EMPTY_CHILD],
                count: [count, 0],
            });
        }
        BuildNode::Inner { left, right, .. } => {
            flatten_inner(left, right, nodes);
        }
    }
}

/// Pushes the node for children `left` and `right`, then their subtrees; returns its index.
fn flatten_inner(left: &BuildNode, right: &BuildNode, nodes: &mut Vec<Node>) -> u32 {
    let index = nodes.len();
    nodes.push(Node {
        bounds: [StoredAabb::from_exact(&Aabb::EMPTY); 2],
        first: [EMPTY_CHILD; 2],
        count: [0; 2],
    });
    for (k, child) in [left, right].into_iter().enumerate() {
        let (bounds, first, count) = child_slot(child, nodes);
        nodes[index].bounds[k] = bounds;
        nodes[index].first[k] = first;
        nodes[index].count[k] = count;
    }
    index as u32
}

/// How a parent refers to `child`: its box, and its triangles or its node.
fn child_slot(child: &BuildNode, nodes: &mut Vec<Node>) -> (StoredAabb, u32, u32) {
    let bounds = StoredAabb::from_exact(child.bounds());
    match child {
        BuildNode::Leaf { start, count, .. } => (bounds, *start as u32, *count as u32),
        BuildNode::Inner { left, right, .. } => (bounds, flatten_inner(left, right, nodes), 0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PointCloud;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A bumpy sheet with some random triangles floating above it (a mix of a regular surface
    /// and clutter, so the tree has both kinds of node).
    fn test_mesh(rng: &mut ChaCha8Rng, n: usize) -> TriangleMesh {
        let mut positions = Vec::new();
        let mut faces = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                let (x, y) = (i as f64, j as f64);
                positions.push(Point::new(x, y, (x * 0.7).sin() * (y * 0.5).cos()));
            }
        }
        let id = |i: usize, j: usize| (i * (n + 1) + j) as u32;
        for i in 0..n {
            for j in 0..n {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        for _ in 0..n * 4 {
            let base = positions.len() as u32;
            let c = Point::new(
                rng.random_range(0.0..n as f64),
                rng.random_range(0.0..n as f64),
                rng.random_range(0.5..4.0),
            );
            for _ in 0..3 {
                positions.push(
                    c + Vector::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ),
                );
            }
            faces.push([base, base + 1, base + 2]);
        }
        // One degenerate face (repeated vertex), which the BVH must skip.
        faces.push([0, 0, 1]);
        TriangleMesh::new(PointCloud::from_positions(positions), faces)
    }

    fn brute_closest(mesh: &TriangleMesh, p: &Point) -> (f64, u32) {
        let mut best = (f64::INFINITY, 0);
        for f in 0..mesh.faces.len() {
            let [a, b, c] = mesh.triangle(f);
            if is_degenerate(&(b - a), &(c - a)) {
                continue;
            }
            let q = closest_point_on_triangle(p, &a, &(b - a), &(c - a));
            let d = (p - q.point).norm();
            if d < best.0 {
                best = (d, f as u32);
            }
        }
        best
    }

    fn random_query(rng: &mut ChaCha8Rng, n: usize) -> Point {
        Point::new(
            rng.random_range(-3.0..n as f64 + 3.0),
            rng.random_range(-3.0..n as f64 + 3.0),
            rng.random_range(-4.0..6.0),
        )
    }

    #[test]
    fn closest_point_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mesh = test_mesh(&mut rng, 24);
        let bvh = TriangleBvh::build(&mesh);
        assert_eq!(bvh.degenerate_faces(), 1);
        assert_eq!(bvh.len(), mesh.faces.len() - 1);
        for _ in 0..3000 {
            let p = random_query(&mut rng, 24);
            let (want, _) = brute_closest(&mesh, &p);
            let got = bvh.closest_point(&p, f64::INFINITY).unwrap();
            assert!(
                (got.distance - want).abs() < 1e-12,
                "{} vs {want}",
                got.distance
            );
            assert!(((got.point - p).norm() - want).abs() < 1e-9);
            // The reported face really holds the point.
            let [a, b, c] = mesh.triangle(got.face as usize);
            let q = closest_point_on_triangle(&p, &a, &(b - a), &(c - a));
            assert!((q.point - got.point).norm() < 1e-9);
        }
    }

    #[test]
    fn batch_with_warm_start_matches_single_queries() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let mesh = test_mesh(&mut rng, 20);
        let bvh = TriangleBvh::build(&mesh);
        let points: Vec<Point> = (0..5000).map(|_| random_query(&mut rng, 20)).collect();
        for max_distance in [0.3, 1.5, f64::INFINITY] {
            let batch = bvh.closest_points(&points, max_distance);
            for (p, got) in points.iter().zip(&batch) {
                let (want, _) = brute_closest(&mesh, p);
                match got {
                    Some(c) => {
                        assert!((c.distance - want).abs() < 1e-12);
                        assert!(c.distance <= max_distance);
                    }
                    None => assert!(want > max_distance * (1.0 - 1e-12), "missed {want}"),
                }
            }
        }
    }

    #[test]
    fn hints_never_change_the_answer() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let mesh = test_mesh(&mut rng, 16);
        let bvh = TriangleBvh::build(&mesh);
        let points: Vec<Point> = (0..3000).map(|_| random_query(&mut rng, 16)).collect();
        let exact = bvh.closest_points(&points, 5.0);
        // Tight, loose, too small (wrong) and absent hints.
        let hints: Vec<f64> = exact
            .iter()
            .enumerate()
            .map(|(i, c)| match (c, i % 4) {
                (Some(c), 0) => c.distance,
                (Some(c), 1) => c.distance + 1.0,
                (Some(c), 2) => c.distance * 0.5,
                _ => f64::INFINITY,
            })
            .collect();
        let hinted = bvh.closest_points_with_hints(&points, Some(&hints), 5.0);
        for (a, b) in exact.iter().zip(&hinted) {
            assert_eq!(a.map(|c| c.distance), b.map(|c| c.distance));
        }
    }

    #[test]
    fn empty_and_degenerate_meshes_find_nothing() {
        let cloud = PointCloud::from_positions(vec![Point::origin(), Point::new(1.0, 0.0, 0.0)]);
        let mesh = TriangleMesh::new(cloud, vec![[0, 1, 1]]);
        let bvh = TriangleBvh::build(&mesh);
        assert!(bvh.is_empty());
        assert!(bvh.closest_point(&Point::origin(), 10.0).is_none());
        assert!(bvh.closest_points(&[Point::origin()], 10.0)[0].is_none());
        let ray = Ray {
            origin: Point::origin(),
            direction: Vector::z(),
            t_max: 1.0,
        };
        assert!(bvh.first_hit(&ray).is_none());
    }

    #[test]
    fn a_tree_of_one_leaf_answers_queries() {
        let cloud = PointCloud::from_positions(vec![
            Point::origin(),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 1.0, 0.0),
            Point::new(1.0, 1.0, 0.0),
        ]);
        let bvh = TriangleBvh::build(&TriangleMesh::new(cloud, vec![[0, 1, 2], [1, 3, 2]]));
        let c = bvh.closest_point(&Point::new(0.9, 0.9, 2.0), 10.0).unwrap();
        assert_eq!(c.face, 1);
        assert!((c.distance - 2.0).abs() < 1e-12);
        let ray = Ray {
            origin: Point::new(0.2, 0.2, 1.0),
            direction: -Vector::z(),
            t_max: 5.0,
        };
        assert_eq!(bvh.first_hit(&ray).unwrap().face, 0);
    }

    #[test]
    fn first_hit_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mesh = test_mesh(&mut rng, 20);
        let bvh = TriangleBvh::build(&mesh);
        let mut hits = 0;
        for _ in 0..3000 {
            let origin = random_query(&mut rng, 20);
            let direction = Vector::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let ray = Ray {
                origin,
                direction,
                t_max: 30.0,
            };
            let mut want: Option<f64> = None;
            for f in 0..mesh.faces.len() {
                let [a, b, c] = mesh.triangle(f);
                if let Some(h) = ray_triangle(&origin, &direction, 30.0, &a, &(b - a), &(c - a)) {
                    want = Some(want.map_or(h.t, |w: f64| w.min(h.t)));
                }
            }
            let got = bvh.first_hit(&ray);
            assert_eq!(got.is_some(), want.is_some());
            if let (Some(g), Some(w)) = (got, want) {
                hits += 1;
                assert!((g.t - w).abs() < 1e-12);
            }
        }
        assert!(hits > 500, "the test rays hit something ({hits})");
        let rays = [Ray {
            origin: Point::new(5.2, 5.3, 20.0),
            direction: -Vector::z(),
            t_max: 100.0,
        }];
        assert!(bvh.first_hits(&rays)[0].is_some());
    }
}
