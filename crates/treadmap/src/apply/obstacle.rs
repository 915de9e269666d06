//! A rigid obstacle the estimate may not pass: the tread is pressed onto it.
//!
//! The map holds the unloaded thickness, so where the loaded tyre stands on a plate or a cleat
//! the estimate runs through the obstacle by as much as the rubber is compressed there (up to
//! 3 mm on the synthetic agri plates, 5 mm under a cleat). A test rig knows its obstacle; given
//! it, each node's rubber ends where its normal from the inner surface first meets the obstacle
//! (`compression` = thickness − that distance). The rubber the obstacle displaces bulges out
//! of the lug walls beside it: the shell method moves its walls out by that volume
//! ([`super::bulge`]); the map method's nodes have no walls to move.

use crate::geometry::{Plane, Point, TriangleMesh, Vector};
use crate::parallel::{CHUNK, reduce_in_order};
use crate::spatial::{MeshTopology, Ray, TriangleBvh};
use rayon::prelude::*;
use std::sync::Arc;

/// More than this share of the nodes with their inner surface beyond (or inside) a given
/// obstacle says it is not where the obstacle is (another frame, or other units).
const MAX_INNER_BEYOND_FRACTION: f64 = 0.01;
/// The vertex field of a pressed estimate that says how far the obstacle stopped each vertex
/// short of the unloaded tread (mm, 0 where not reached).
pub const COMPRESSION_FIELD: &str = "compression";

/// What the tread is pressed onto, in the measurement's (output) frame, mm.
#[derive(Clone, Debug)]
pub enum Obstacle {
    /// A flat plate or the ground, either orientation: the tyre's side is the side the inner
    /// surface is on.
    Plane(Plane),
    /// Any surface, closed or open, as a triangle mesh (a cleat, a drum, a scanned road): the
    /// rubber stops at the first face its normal meets, whichever way the face points.
    /// Shared, so that frames standing on the same obstacle share one tree.
    Mesh(Arc<ObstacleMesh>),
}

/// A mesh obstacle: its tree, and each face's normal as wound (to tell which side of the
/// surface a ray comes from).
#[derive(Clone, Debug)]
pub struct ObstacleMesh {
    bvh: TriangleBvh,
    face_normals: Vec<Vector>,
    /// For a closed, consistently wound mesh: the `met_front` of rubber that starts inside
    /// it (its winding faces out when its signed volume is positive). `None` for an open
    /// surface, whose sides only the majority of the nodes can tell.
    inside_meets_front: Option<bool>,
    /// Whether neighbouring faces agree on their winding; if not (a scan's STL, say), which
    /// side a face is met from says nothing.
    consistently_wound: bool,
}

impl ObstacleMesh {
    /// Whether no face of the mesh can be met (all degenerate).
    pub fn is_empty(&self) -> bool {
        self.bvh.is_empty()
    }
}

/// How the obstacle pressed one frame's estimate.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PressSummary {
    /// Nodes (map, constant) or vertices (shell) whose rubber reached the obstacle.
    pub pressed: usize,
    /// The largest and the mean compression over the pressed ones (mm).
    pub max_compression_mm: f64,
    pub mean_compression_mm: f64,
    /// Nodes whose inner surface itself lies beyond the obstacle: beyond a plane (pressed
    /// to zero thickness), or, for a mesh, whose normal meets it from the side most nodes'
    /// normals do not (inside a closed obstacle).
    pub inner_beyond: usize,
}

/// The obstacle cannot be where it was given.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "{inner_beyond} of {nodes} nodes of the measured inner surface lie beyond the obstacle (or \
     inside it): is it given in the measurement's frame, in mm?"
)]
pub struct ObstacleCutsLiner {
    pub inner_beyond: usize,
    pub nodes: usize,
}

/// The obstacle made ready for one frame: a plane turned so that the tyre is on its positive
/// side.
pub(crate) enum Oriented<'a> {
    Plane(Plane),
    Mesh(&'a ObstacleMesh),
}

impl Obstacle {
    /// A mesh obstacle (its degenerate faces are left out).
    pub fn from_mesh(mesh: &TriangleMesh) -> Obstacle {
        let positions = mesh.positions();
        let face_normals = mesh
            .faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| positions[i as usize]);
                (b - a).cross(&(c - a))
            })
            .collect();
        let counts = MeshTopology::new(mesh).counts();
        let consistently_wound = counts.inconsistently_oriented_edges == 0;
        let closed = counts.boundary_edges == 0
            && counts.non_manifold_edges == 0
            && consistently_wound
            && !mesh.faces.is_empty();
        let inside_meets_front = closed.then(|| {
            let volume: f64 = mesh
                .faces
                .iter()
                .map(|f| {
                    let [a, b, c] = f.map(|i| positions[i as usize].coords);
                    a.dot(&b.cross(&c))
                })
                .sum();
            volume < 0.0
        });
        Obstacle::Mesh(Arc::new(ObstacleMesh {
            bvh: TriangleBvh::build(mesh),
            face_normals,
            inside_meets_front,
            consistently_wound,
        }))
    }

    /// Orients the obstacle against the inner surface points the estimate starts from (a
    /// plane's tyre side is the side most of them are on).
    pub(crate) fn oriented<'a>(&'a self, inner: impl Iterator<Item = &'a Point>) -> Oriented<'a> {
        match self {
            Obstacle::Plane(plane) => {
                let (mut above, mut below) = (0usize, 0usize);
                for p in inner {
                    if plane.signed_distance(p) >= 0.0 {
                        above += 1;
                    } else {
                        below += 1;
                    }
                }
                Oriented::Plane(if below > above {
                    plane.flipped()
                } else {
                    *plane
                })
            }
            Obstacle::Mesh(mesh) => Oriented::Mesh(mesh),
        }
    }
}

/// One node's rubber against the obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pressed {
    /// How far the rubber reaches from the inner surface along the normal (mm, ≤ the
    /// thickness it was given).
    pub height: f64,
    /// Thickness − height (mm; 0 when the obstacle is not reached).
    pub compression: f64,
    pub inner_beyond: bool,
    /// For a mesh: whether the normal met a face from the side its winding faces (`None`
    /// when nothing was met).
    pub met_front: Option<bool>,
}

impl Oriented<'_> {
    /// The rubber from `inner` along the unit `normal` for `height` mm, stopped at the
    /// obstacle.
    pub(crate) fn press(&self, inner: &Point, normal: &Vector, height: f64) -> Pressed {
        let free = Pressed {
            height,
            compression: 0.0,
            inner_beyond: false,
            met_front: None,
        };
        // Not positive, or NaN where the map has no thickness.
        if height.is_nan() || height <= 0.0 {
            return free;
        }
        let (reach, met_front) = match self {
            Oriented::Plane(plane) => {
                let start = plane.signed_distance(inner);
                if start < 0.0 {
                    return Pressed {
                        height: 0.0,
                        compression: height,
                        inner_beyond: true,
                        met_front: None,
                    };
                }
                let approach = -plane.normal.dot(normal);
                if approach <= 0.0 || start >= height * approach {
                    return free;
                }
                (start / approach, None)
            }
            Oriented::Mesh(mesh) => {
                // A closed mesh is searched the whole way along the normal, so that rubber
                // starting deep inside it is told too.
                let ray = Ray {
                    origin: *inner,
                    direction: *normal,
                    t_max: if mesh.inside_meets_front.is_some() {
                        f64::INFINITY
                    } else {
                        height
                    },
                };
                match mesh.bvh.first_hit(&ray) {
                    Some(hit) => {
                        let front = mesh.face_normals[hit.face as usize].dot(normal) < 0.0;
                        if mesh.inside_meets_front == Some(front) {
                            // Inside a closed obstacle: no rubber is left (and the side
                            // it met is not a vote on which side is out).
                            return Pressed {
                                height: 0.0,
                                compression: height,
                                inner_beyond: true,
                                met_front: None,
                            };
                        }
                        if hit.t >= height {
                            return free;
                        }
                        (hit.t, mesh.consistently_wound.then_some(front))
                    }
                    None => return free,
                }
            }
        };
        Pressed {
            height: reach,
            compression: height - reach,
            inner_beyond: false,
            met_front,
        }
    }
}

/// Tallies of pressed nodes, summed over rayon's pieces.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PressTally {
    pressed: usize,
    sum: f64,
    max: f64,
    inner_beyond: usize,
    /// Mesh faces met from the side they face, and from the other.
    front: usize,
    back: usize,
}

impl PressTally {
    /// One vertex pressed by `compression` mm (0: not reached).
    pub(crate) fn of_compression(compression: f64) -> PressTally {
        PressTally::of(&Pressed {
            height: 0.0,
            compression,
            inner_beyond: false,
            met_front: None,
        })
    }

    pub(crate) fn of(pressed: &Pressed) -> PressTally {
        if pressed.compression > 0.0 {
            PressTally {
                pressed: 1,
                sum: pressed.compression,
                max: pressed.compression,
                inner_beyond: usize::from(pressed.inner_beyond),
                front: usize::from(pressed.met_front == Some(true)),
                back: usize::from(pressed.met_front == Some(false)),
            }
        } else {
            PressTally::default()
        }
    }

    pub(crate) fn merge(self, other: PressTally) -> PressTally {
        PressTally {
            pressed: self.pressed + other.pressed,
            sum: self.sum + other.sum,
            max: self.max.max(other.max),
            inner_beyond: self.inner_beyond + other.inner_beyond,
            front: self.front + other.front,
            back: self.back + other.back,
        }
    }

    pub(crate) fn summary(self) -> PressSummary {
        // A surface is met from one side by rubber that starts outside a closed obstacle, or
        // on one side of an open one: the fewer are nodes that start inside (or beyond).
        let inner_beyond = self.inner_beyond + self.front.min(self.back);
        PressSummary {
            pressed: self.pressed,
            max_compression_mm: self.max,
            mean_compression_mm: if self.pressed > 0 {
                self.sum / self.pressed as f64
            } else {
                0.0
            },
            inner_beyond,
        }
    }

    /// The summary, or the error when too much of the liner lies beyond the obstacle.
    pub(crate) fn checked(self, nodes: usize) -> Result<PressSummary, ObstacleCutsLiner> {
        let summary = self.summary();
        if summary.inner_beyond as f64 > MAX_INNER_BEYOND_FRACTION * nodes as f64 {
            return Err(ObstacleCutsLiner {
                inner_beyond: summary.inner_beyond,
                nodes,
            });
        }
        Ok(summary)
    }
}

/// Presses every valid node (`outer = inner + normal · thickness`) onto the obstacle, in
/// place: `outer` and `compression` are rewritten where the rubber reaches it. `thickness`
/// stays the map's.
pub(crate) fn press_nodes(
    obstacle: &Obstacle,
    inner: &[Point],
    normals: &[Vector],
    thickness: &[f32],
    valid: &[bool],
    outer: &mut [Point],
    compression: &mut [f32],
) -> Result<PressSummary, ObstacleCutsLiner> {
    let oriented = obstacle.oriented(
        inner
            .iter()
            .zip(valid)
            .filter_map(|(p, &ok)| ok.then_some(p)),
    );
    // Tallied chunk by chunk and the chunks in order, so that the mean compression reported
    // is the same to the bit on every run.
    let partials = outer
        .par_chunks_mut(CHUNK)
        .zip(compression.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(chunk, (outer, compression))| {
            let first = chunk * CHUNK;
            let mut tally = PressTally::default();
            for (i, (outer, compression)) in outer.iter_mut().zip(compression).enumerate() {
                let k = first + i;
                if !valid[k] {
                    continue;
                }
                let pressed = oriented.press(&inner[k], &normals[k], thickness[k] as f64);
                *compression = pressed.compression as f32;
                if pressed.compression > 0.0 {
                    *outer = inner[k] + normals[k] * pressed.height;
                }
                tally = tally.merge(PressTally::of(&pressed));
            }
            tally
        });
    let tally = reduce_in_order(partials, PressTally::default, PressTally::merge);
    tally.checked(valid.iter().filter(|&&v| v).count())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PointCloud;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn plate() -> Plane {
        // z = 10, written with the tyre on the negative side: the orientation is found.
        Plane::from_coefficients([0.0, 0.0, 1.0, -10.0]).expect("plane")
    }

    #[test]
    fn a_plate_stops_the_rubber_where_the_normal_meets_it() {
        let obstacle = Obstacle::Plane(plate());
        let inner = [Point::new(0.0, 0.0, 0.0), Point::new(5.0, 0.0, -1.0)];
        let oriented = obstacle.oriented(inner.iter());
        // Straight at the plate: 12 mm of rubber from z = 0 ends at z = 10.
        let up = oriented.press(&inner[0], &Vector::z(), 12.0);
        assert!((up.height - 10.0).abs() < 1e-12 && (up.compression - 2.0).abs() < 1e-12);
        // At 60° to the plate's normal the path to it is 20 mm long.
        let slanted = Vector::new(3f64.sqrt() / 2.0, 0.0, 0.5);
        let s = oriented.press(&inner[0], &slanted, 25.0);
        assert!((s.height - 20.0).abs() < 1e-9 && (s.compression - 5.0).abs() < 1e-9);
        // Short of it, or away from it: untouched.
        assert_eq!(
            oriented.press(&inner[0], &Vector::z(), 9.0).compression,
            0.0
        );
        assert_eq!(
            oriented.press(&inner[0], &-Vector::z(), 30.0).compression,
            0.0
        );
        // An inner point beyond the plate has no rubber left.
        let beyond = oriented.press(&Point::new(0.0, 0.0, 11.0), &Vector::z(), 4.0);
        assert!(beyond.inner_beyond && beyond.height == 0.0 && beyond.compression == 4.0);
    }

    /// The plate as a mesh (two triangles, far larger than the rays' spread) presses the
    /// same as the plane, ray for ray, for random inner points, normals and thicknesses.
    #[test]
    fn a_plate_given_as_a_mesh_presses_like_the_plane() {
        let half = 1.0e3;
        let corners = [
            Point::new(-half, -half, 10.0),
            Point::new(half, -half, 10.0),
            Point::new(half, half, 10.0),
            Point::new(-half, half, 10.0),
        ];
        let mesh = TriangleMesh::new(
            PointCloud::from_positions(corners.to_vec()),
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let as_mesh = Obstacle::from_mesh(&mesh);
        let as_plane = Obstacle::Plane(plate());
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let inner: Vec<Point> = (0..2000)
            .map(|_| {
                Point::new(
                    rng.random_range(-50.0..50.0),
                    rng.random_range(-50.0..50.0),
                    rng.random_range(-20.0..9.9),
                )
            })
            .collect();
        let (m, p) = (
            as_mesh.oriented(inner.iter()),
            as_plane.oriented(inner.iter()),
        );
        let mut pressed = 0;
        for q in &inner {
            let n = Vector::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.2..1.0),
            )
            .normalize();
            let h = rng.random_range(0.0..30.0);
            let (a, b) = (m.press(q, &n, h), p.press(q, &n, h));
            assert!((a.height - b.height).abs() < 1e-9, "{a:?} against {b:?}");
            pressed += usize::from(b.compression > 0.0);
        }
        assert!(pressed > 200, "only {pressed} rays reached the plate");
    }

    /// `press_nodes` over `inner` (every node valid) with one thickness, for the tests that
    /// look only at the tally.
    fn press_all(
        obstacle: &Obstacle,
        inner: &[Point],
        normals: &[Vector],
        thickness_mm: f32,
    ) -> Result<PressSummary, ObstacleCutsLiner> {
        let n = inner.len();
        let mut outer: Vec<Point> = inner
            .iter()
            .zip(normals)
            .map(|(p, v)| p + v * thickness_mm as f64)
            .collect();
        press_nodes(
            obstacle,
            inner,
            normals,
            &vec![thickness_mm; n],
            &vec![true; n],
            &mut outer,
            &mut vec![0.0f32; n],
        )
    }

    /// The cube [0, 10]³ wound outwards.
    fn cube() -> TriangleMesh {
        let corners: Vec<Point> = (0..8)
            .map(|k| {
                Point::new(
                    10.0 * (k & 1) as f64,
                    10.0 * ((k >> 1) & 1) as f64,
                    10.0 * ((k >> 2) & 1) as f64,
                )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1], // z = 0, facing −z
            [4, 5, 7, 6], // z = 10, facing +z
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = 10
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = 10
        ];
        let faces = quads
            .iter()
            .flat_map(|[a, b, c, d]| [[*a, *b, *c], [*a, *c, *d]])
            .collect();
        TriangleMesh::new(PointCloud::from_positions(corners), faces)
    }

    /// Nodes below the cube pressing up into it, and `inside` more whose inner surface is
    /// within it.
    fn press_into_cube(inside: usize) -> Result<PressSummary, ObstacleCutsLiner> {
        let obstacle = Obstacle::from_mesh(&cube());
        let mut inner: Vec<Point> = (0..100)
            .map(|k| {
                Point::new(
                    1.0 + (k % 10) as f64 * 0.9,
                    1.0 + (k / 10) as f64 * 0.9,
                    -5.0,
                )
            })
            .collect();
        inner.extend((0..inside).map(|k| Point::new(5.0, 2.0 + k as f64, 5.0)));
        let normals = vec![Vector::z(); inner.len()];
        press_all(&obstacle, &inner, &normals, 8.0)
    }

    #[test]
    fn a_closed_mesh_tells_the_liner_inside_it() {
        // From 5 mm below the cube, 8 mm of rubber is pressed by 3 mm.
        let summary = press_into_cube(0).expect("outside");
        assert_eq!((summary.pressed, summary.inner_beyond), (100, 0));
        assert!((summary.max_compression_mm - 3.0).abs() < 1e-9);
        // One node in a hundred and one inside is told, five are refused.
        assert_eq!(press_into_cube(1).expect("one inside").inner_beyond, 1);
        let error = press_into_cube(5).expect_err("five inside");
        assert_eq!((error.inner_beyond, error.nodes), (5, 105));
        // Every node inside a closed mesh, which no majority could tell: its winding does.
        let obstacle = Obstacle::from_mesh(&cube());
        let inner: Vec<Point> = (0..50)
            .map(|k| Point::new(1.0 + 0.15 * k as f64, 5.0, 1.0))
            .collect();
        let error = press_all(&obstacle, &inner, &vec![Vector::z(); inner.len()], 3.0)
            .expect_err("all inside");
        assert_eq!(error.inner_beyond, inner.len());
    }

    /// An open surface has no inside: the fewer nodes that meet it from the other side than
    /// the rest are the ones beyond it.
    #[test]
    fn an_open_mesh_met_from_both_sides_is_refused() {
        let square = TriangleMesh::new(
            PointCloud::from_positions(vec![
                Point::new(-50.0, -50.0, 10.0),
                Point::new(50.0, -50.0, 10.0),
                Point::new(50.0, 50.0, 10.0),
                Point::new(-50.0, 50.0, 10.0),
            ]),
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let obstacle = Obstacle::from_mesh(&square);
        let press = |beyond: usize| {
            // 100 nodes below pressing up into it, `beyond` above pressing down.
            let mut inner: Vec<Point> = (0..100)
                .map(|k| Point::new(k as f64 * 0.5 - 25.0, 0.0, 5.0))
                .collect();
            let mut normals = vec![Vector::z(); 100];
            inner.extend((0..beyond).map(|k| Point::new(k as f64, 5.0, 15.0)));
            normals.extend(std::iter::repeat_n(-Vector::z(), beyond));
            press_all(&obstacle, &inner, &normals, 8.0)
        };
        let summary = press(0).expect("one side");
        assert_eq!((summary.pressed, summary.inner_beyond), (100, 0));
        assert_eq!(press(1).expect("one beyond").inner_beyond, 1);
        assert_eq!(press(5).expect_err("five beyond").inner_beyond, 5);
    }

    #[test]
    fn a_plane_through_the_liner_is_refused() {
        let obstacle = Obstacle::Plane(plate());
        // Half the nodes on either side of z = 10.
        let inner: Vec<Point> = (0..100)
            .map(|k| Point::new(k as f64, 0.0, if k % 2 == 0 { 0.0 } else { 20.0 }))
            .collect();
        let error = press_all(&obstacle, &inner, &vec![Vector::z(); inner.len()], 5.0)
            .expect_err("the plane cuts the liner");
        assert_eq!(error.nodes, 100);
        assert_eq!(error.inner_beyond, 50);
    }

    #[test]
    fn nodes_are_pressed_in_place_and_counted() {
        let obstacle = Obstacle::Plane(plate());
        let inner: Vec<Point> = (0..10).map(|k| Point::new(k as f64, 0.0, 0.0)).collect();
        let normals = vec![Vector::z(); 10];
        // Thickness 6 … 15 mm: the last five reach past z = 10.
        let thickness: Vec<f32> = (0..10).map(|k| 6.0 + k as f32).collect();
        let mut valid = vec![true; 10];
        valid[9] = false;
        let mut outer: Vec<Point> = inner
            .iter()
            .zip(&thickness)
            .map(|(p, &t)| p + Vector::z() * t as f64)
            .collect();
        let mut compression = vec![f32::NAN; 10];
        let summary = press_nodes(
            &obstacle,
            &inner,
            &normals,
            &thickness,
            &valid,
            &mut outer,
            &mut compression,
        )
        .expect("pressed");
        assert_eq!(summary.pressed, 4);
        assert!((summary.max_compression_mm - 4.0).abs() < 1e-6);
        assert!((summary.mean_compression_mm - 2.5).abs() < 1e-6);
        for k in 0..9 {
            assert!((outer[k].z - (6.0 + k as f64).min(10.0)).abs() < 1e-6);
            assert!((compression[k] as f64 - (k as f64 - 4.0).max(0.0)).abs() < 1e-6);
        }
        assert!(compression[9].is_nan() && outer[9].z == 15.0);
    }
}
