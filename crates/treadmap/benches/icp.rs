//! Point-to-plane ICP of a 200k-point estimate onto a lugged 2M-triangle tyre mesh, 1.5° and
//! 5.8 mm off (the data of bench/peers/c2m.py's ICP part).
//! `cargo bench -p treadmap --bench icp`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};
use std::hint::black_box;
use treadmap::compare::{IcpParams, register_point_to_plane};
use treadmap::spatial::{MeshSurface, Orientation};
use treadmap::{Point, PointCloud, TriangleMesh, Vector};

const MAJOR: f64 = 400.0;
const MINOR: f64 = 140.0;
const N_AROUND: usize = 1000;
const N_ACROSS: usize = 1001;
const ESTIMATE_POINTS: usize = 200_000;

/// Chevron lugs 10 mm high, 50 mm pitch, 4 mm drafted walls at (θ, φ).
fn lug_height(t: f64, p: f64) -> f64 {
    let x = t * (MAJOR + MINOR) + 0.7 * (p * MINOR).abs();
    let g = (x / 50.0).rem_euclid(1.0);
    let inside = if g < 0.45 {
        g.min(0.45 - g)
    } else {
        -(g - 0.45).min(1.0 - g)
    } * 50.0;
    10.0 * ((inside + 2.0) / 4.0).clamp(0.0, 1.0)
}

fn tyre_point(t: f64, p: f64) -> Point {
    let n = Vector::new(p.cos() * t.cos(), p.cos() * t.sin(), p.sin());
    Point::new(MAJOR * t.cos(), MAJOR * t.sin(), 0.0) + n * (MINOR + lug_height(t, p))
}

fn lugged_grid() -> TriangleMesh {
    let mut positions = Vec::with_capacity(N_AROUND * N_ACROSS);
    for i in 0..N_AROUND {
        let t = TAU * i as f64 / N_AROUND as f64;
        for j in 0..N_ACROSS {
            positions.push(tyre_point(
                t,
                -0.45 * PI + 0.9 * PI * j as f64 / (N_ACROSS - 1) as f64,
            ));
        }
    }
    let mut faces = Vec::with_capacity(2 * N_AROUND * (N_ACROSS - 1));
    for i in 0..N_AROUND {
        for j in 0..N_ACROSS - 1 {
            let a = (i * N_ACROSS + j) as u32;
            let b = (((i + 1) % N_AROUND) * N_ACROSS + j) as u32;
            faces.push([a, b, a + 1]);
            faces.push([b, b + 1, a + 1]);
        }
    }
    TriangleMesh::new(PointCloud::from_positions(positions), faces)
}

fn bench(c: &mut Criterion) {
    let mesh = lugged_grid();
    let surface = MeshSurface::new(&mesh, Orientation::AsWound).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    // The bottom of the tyre, where an estimate would be (θ within the grid's [0, 2π), so
    // that its lugs are the grid's).
    let truth: Vec<Point> = (0..ESTIMATE_POINTS)
        .map(|_| {
            tyre_point(
                1.5 * PI + rng.random_range(-0.5..0.5),
                rng.random_range(-0.44 * PI..0.44 * PI),
            )
        })
        .collect();
    let centre =
        Point::from(truth.iter().fold(Vector::zeros(), |a, p| a + p.coords) / truth.len() as f64);
    let off: Isometry3<f64> = Translation3::from(centre.coords + Vector::new(3.0, -4.0, 3.0))
        * UnitQuaternion::from_scaled_axis(
            Vector::new(0.3, 0.5, 0.8).normalize() * 1.5f64.to_radians(),
        )
        * Translation3::from(-centre.coords);
    let estimate: Vec<Point> = truth.iter().map(|p| off * p).collect();
    let mut group = c.benchmark_group("icp_200k_points_2M_triangles");
    group.sample_size(10);
    group.bench_function("point_to_plane", |b| {
        b.iter(|| {
            black_box(
                register_point_to_plane(
                    &surface,
                    &estimate,
                    &Isometry3::identity(),
                    &IcpParams::default(),
                )
                .unwrap(),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
