//! The obstacle as a triangle mesh (`obstacle.ply`), for `treadmap apply --obstacle` and for
//! looking at in a viewer. Flat faces are exact; rounded edges and noses are sampled finely
//! enough that the chord error is a few hundredths of a mm.

use crate::obstacle::{Obstacle, Plane};
use nalgebra::Unit;
use treadmap::{Point, PointCloud, TriangleMesh, Vector};

/// Sample spacing along rounded surfaces (mm): the chord error is spacing² / (8 · radius),
/// 0.025 mm on a 5 mm edge radius.
const ROUNDED_SPACING_MM: f64 = 1.0;
/// Largest triangle edge on flat faces (mm); flat faces are exact at any size, this only
/// keeps triangles of a reasonable shape for viewers.
const FLAT_SPACING_MM: f64 = 20.0;
/// Half the side of the square a plate is written as, around the point it is centred on
/// (mm): wider than any contact patch.
pub const PLATE_HALF_SIZE_MM: f64 = 600.0;

/// The obstacle's surface, wound with its normals out of the obstacle. Plates (and a bar's
/// base plate) become squares of `2 · PLATE_HALF_SIZE_MM` centred on the foot of `centre`.
pub fn obstacle_mesh(obstacle: &Obstacle, centre: &Point) -> TriangleMesh {
    let mut mesh = MeshBuilder::default();
    match obstacle {
        Obstacle::Plate { plane } => mesh.plate(plane, centre),
        Obstacle::Bar {
            centre: bar_centre,
            axes,
            half_extents,
            edge_radius,
            base,
        } => {
            mesh.rounded_box(bar_centre, axes, half_extents, *edge_radius);
            if let Some(base) = base {
                mesh.plate(base, bar_centre);
            }
        }
        Obstacle::Indenter {
            tip,
            axis,
            radius,
            length,
        } => mesh.capsule(tip, axis, *radius, *length),
    }
    mesh.finish()
}

#[derive(Default)]
struct MeshBuilder {
    positions: Vec<Point>,
    faces: Vec<[u32; 3]>,
}

/// Grid values from `-half` to `half`: fine within `fine_reach` of either end, coarse between.
fn axis_grid(half: f64, fine_reach: f64) -> Vec<f64> {
    let fine_reach = fine_reach.min(half);
    let steps = |length: f64, spacing: f64| ((length / spacing).ceil() as usize).max(1);
    let mut values = vec![-half];
    let n_fine = steps(fine_reach, ROUNDED_SPACING_MM);
    for k in 1..=n_fine {
        values.push(-half + fine_reach * k as f64 / n_fine as f64);
    }
    let middle = 2.0 * (half - fine_reach);
    if middle > 0.0 {
        let n_mid = steps(middle, FLAT_SPACING_MM);
        for k in 1..=n_mid {
            values.push(-half + fine_reach + middle * k as f64 / n_mid as f64);
        }
    }
    for k in 1..=n_fine {
        values.push(half - fine_reach + fine_reach * k as f64 / n_fine as f64);
    }
    values
}

impl MeshBuilder {
    /// A grid of `rows × columns` points from `point(row, column)`, two triangles a cell,
    /// wound as (r, c) → (r + 1, c) → (r, c + 1).
    fn grid(&mut self, rows: usize, columns: usize, point: impl Fn(usize, usize) -> Point) {
        let first = self.positions.len() as u32;
        for r in 0..rows {
            for c in 0..columns {
                self.positions.push(point(r, c));
            }
        }
        let at = |r: usize, c: usize| first + (r * columns + c) as u32;
        for r in 0..rows - 1 {
            for c in 0..columns - 1 {
                self.faces.push([at(r, c), at(r + 1, c), at(r, c + 1)]);
                self.faces
                    .push([at(r + 1, c), at(r + 1, c + 1), at(r, c + 1)]);
            }
        }
    }

    fn plate(&mut self, plane: &Plane, centre: &Point) {
        let n = plane.normal.into_inner();
        let foot = centre - n * plane.signed_distance(centre);
        let (x, y) = treadmap::geometry::plane_basis(&n);
        // x × y = n: rows along x, columns along y face +n (into the tyre's side, out of the
        // plate).
        let h = PLATE_HALF_SIZE_MM;
        self.grid(2, 2, |r, c| {
            foot + x * (2.0 * r as f64 - 1.0) * h + y * (2.0 * c as f64 - 1.0) * h
        });
    }

    /// The box of `half` extents shrunk by `radius` and swept by a sphere of `radius`: each
    /// face of the box is gridded and every grid point moved onto the rounded surface
    /// (clamped into the inner box, then out by `radius`).
    fn rounded_box(
        &mut self,
        centre: &Point,
        axes: &[Unit<Vector>; 3],
        half: &[f64; 3],
        radius: f64,
    ) {
        let inner = half.map(|h| (h - radius).max(0.0));
        let grids: Vec<Vec<f64>> = (0..3).map(|k| axis_grid(half[k], radius)).collect();
        let world = |local: [f64; 3]| {
            let q = [0, 1, 2].map(|k| local[k].clamp(-inner[k], inner[k]));
            let d = Vector::new(local[0] - q[0], local[1] - q[1], local[2] - q[2]);
            let out = d.norm();
            let onto = if out > 0.0 {
                [0, 1, 2].map(|k| q[k] + d[k] / out * radius)
            } else {
                local
            };
            centre
                + axes[0].into_inner() * onto[0]
                + axes[1].into_inner() * onto[1]
                + axes[2].into_inner() * onto[2]
        };
        // Face ±k: the other two axes (a, b) in the order that makes a × b = +k, swapped on
        // the −k face, so every face winds outwards.
        for k in 0..3 {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            for side in [1.0, -1.0] {
                let (ra, rb) = if side > 0.0 { (a, b) } else { (b, a) };
                let (ga, gb) = (&grids[ra], &grids[rb]);
                self.grid(ga.len(), gb.len(), |i, j| {
                    let mut local = [0.0; 3];
                    local[k] = side * half[k];
                    local[ra] = ga[i];
                    local[rb] = gb[j];
                    world(local)
                });
            }
        }
    }

    /// A rod of `radius` with round ends, its nose `tip` and its axis from the tip back for
    /// `length` (the indenter's distance function: a capsule).
    fn capsule(&mut self, tip: &Point, axis: &Unit<Vector>, radius: f64, length: f64) {
        let a = axis.into_inner();
        let nose = tip + a * radius;
        let back = tip + a * length.max(radius);
        let (e1, e2) = treadmap::geometry::plane_basis(&a);
        let around =
            ((2.0 * std::f64::consts::PI * radius / ROUNDED_SPACING_MM).ceil() as usize).max(8);
        let quarter =
            ((0.5 * std::f64::consts::PI * radius / ROUNDED_SPACING_MM).ceil() as usize).max(2);
        let shaft = (((back - nose).norm() / FLAT_SPACING_MM).ceil() as usize).max(1);
        // Rings from the tip (polar angle 0) to the back's pole (π), the shaft between the two
        // hemispheres; a ring's points run about the axis.
        let mut rings: Vec<(Point, f64)> = Vec::new();
        for k in 0..=quarter {
            let polar = 0.5 * std::f64::consts::PI * k as f64 / quarter as f64;
            rings.push((nose - a * radius * polar.cos(), radius * polar.sin()));
        }
        for k in 1..shaft {
            rings.push((nose + (back - nose) * (k as f64 / shaft as f64), radius));
        }
        for k in 0..=quarter {
            let polar = 0.5 * std::f64::consts::PI * k as f64 / quarter as f64;
            rings.push((back + a * radius * polar.sin(), radius * polar.cos()));
        }
        // Rows along the axis, columns round it clockwise about `a` (e1 × e2 = a): then
        // (back along a) × (round) points out of the rod.
        self.grid(rings.len(), around + 1, |r, c| {
            let phi = -2.0 * std::f64::consts::PI * (c % around) as f64 / around as f64;
            let (centre, ring) = rings[r];
            centre + (e1 * phi.cos() + e2 * phi.sin()) * ring
        });
    }

    fn finish(self) -> TriangleMesh {
        TriangleMesh::new(PointCloud::from_positions(self.positions), self.faces)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use treadmap::spatial::{Ray, TriangleBvh};

    /// A long bar turned about the vertical, with rounded edges.
    fn bar() -> Obstacle {
        let x = Unit::new_normalize(Vector::new(1.0, 0.1, 0.0));
        let z = Vector::z_axis();
        Obstacle::Bar {
            centre: Point::new(3.0, -25.0, 1.0),
            axes: [x, Unit::new_normalize(z.cross(&x)), z],
            half_extents: [300.0, 20.0, 25.0],
            edge_radius: 5.0,
            base: None,
        }
    }

    fn indenter() -> Obstacle {
        Obstacle::Indenter {
            tip: Point::new(0.0, -10.0, 5.0),
            axis: Unit::new_normalize(Vector::new(0.1, -1.0, 0.2)),
            radius: 40.0,
            length: 150.0,
        }
    }

    /// Every vertex lies on the distance function's zero set, and rays at the obstacle from
    /// random points around it meet the mesh where sphere tracing meets the function.
    fn matches_the_distance_function(obstacle: &Obstacle, centre: Point, reach: f64) {
        let mesh = obstacle_mesh(obstacle, &centre);
        for p in mesh.positions() {
            let d = obstacle.signed_distance(p);
            assert!(d.abs() < 1e-9, "vertex {p} is {d} mm off the surface");
        }
        // Outward winding: face normals agree with the distance function's gradient.
        for f in &mesh.faces {
            let [a, b, c] = f.map(|i| mesh.positions()[i as usize]);
            let normal = (b - a).cross(&(c - a));
            if normal.norm() < 1e-12 {
                continue;
            }
            let mid = Point::from((a.coords + b.coords + c.coords) / 3.0);
            assert!(
                normal.dot(&obstacle.gradient(&mid)) > 0.0,
                "face {f:?} winds inwards"
            );
        }
        let bvh = TriangleBvh::build(&mesh);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut hits = 0;
        for _ in 0..3000 {
            let origin = centre
                + Vector::new(
                    rng.random_range(-reach..reach),
                    rng.random_range(-reach..reach),
                    rng.random_range(-reach..reach),
                );
            if obstacle.signed_distance(&origin) <= 0.5 {
                continue;
            }
            let toward = (centre
                + Vector::new(
                    rng.random_range(-0.5 * reach..0.5 * reach),
                    rng.random_range(-0.2 * reach..0.2 * reach),
                    rng.random_range(-0.2 * reach..0.2 * reach),
                ))
                - origin;
            let direction = toward.normalize();
            let exact = obstacle.ray_hit(&origin, &direction, 4.0 * reach);
            let meshed = bvh.first_hit(&Ray {
                origin,
                direction,
                t_max: 4.0 * reach,
            });
            match (exact, meshed) {
                (Some(t), Some(hit)) => {
                    // Grazing rays along a rounded edge may differ more along the ray;
                    // what matters is that the points are on the surface, near each other.
                    let gap = (hit.point - (origin + direction * t)).norm();
                    let along = (hit.t - t).abs();
                    assert!(
                        along < 0.05 || gap < 0.5,
                        "ray from {origin}: mesh {} mm, function {t} mm",
                        hit.t
                    );
                    hits += 1;
                }
                (None, None) => {}
                (e, m) => {
                    // Only rays that graze the surface may hit one and miss the other.
                    let t = e.or(m.map(|h| h.t)).expect("one hit");
                    let closest = obstacle.signed_distance(&(origin + direction * t));
                    assert!(
                        closest.abs() < 0.1,
                        "ray from {origin}: {e:?} against {m:?}"
                    );
                }
            }
        }
        assert!(hits > 300, "only {hits} rays reached the obstacle");
    }

    #[test]
    fn a_bar_mesh_is_the_rounded_bar() {
        matches_the_distance_function(&bar(), Point::new(3.0, -25.0, 1.0), 60.0);
    }

    #[test]
    fn an_indenter_mesh_is_the_rounded_rod() {
        matches_the_distance_function(&indenter(), Point::new(0.0, -60.0, 5.0), 100.0);
    }

    #[test]
    fn a_plate_mesh_is_a_square_on_the_plane_facing_the_tyre() {
        let plane = Plane::through(
            Point::new(0.0, -400.0, 0.0),
            Unit::new_normalize(Vector::new(0.1, 1.0, 0.0)),
        );
        let mesh = obstacle_mesh(&Obstacle::Plate { plane }, &Point::origin());
        assert_eq!(mesh.faces.len(), 2);
        for p in mesh.positions() {
            assert!(plane.signed_distance(p).abs() < 1e-9);
        }
        let [a, b, c] = mesh.faces[0].map(|i| mesh.positions()[i as usize]);
        assert!((b - a).cross(&(c - a)).dot(&plane.normal) > 0.0);
        // The wheel centre's foot is the middle of the square.
        let mean = mesh.positions().iter().map(|p| p.coords).sum::<Vector>() / 4.0;
        let foot = -plane.normal.into_inner() * plane.signed_distance(&Point::origin());
        assert!((mean - foot).norm() < 1e-9);
    }
}
