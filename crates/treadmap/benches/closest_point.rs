//! Closest points on a 2M-triangle tyre-sized torus grid for 1M points within ±5 mm of it:
//! BVH build, topology, unsigned closest points and signed projections (the `compare` hot
//! path). `cargo bench -p treadmap --bench closest_point`; bench/peers/c2m.py runs the same
//! sizes against CloudCompare and Open3D.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};
use std::hint::black_box;
use treadmap::spatial::{MeshSurface, MeshTopology, Orientation, TriangleBvh};
use treadmap::{Point, PointCloud, TriangleMesh, Vector};

const N_AROUND: usize = 1000;
const N_ACROSS: usize = 1001;
const MAJOR: f64 = 400.0;
const MINOR: f64 = 140.0;
const QUERIES: usize = 1_000_000;

/// The tyre-like torus grid of `bench/peers/common.py` (open at the beads, periodic around).
fn torus_grid() -> TriangleMesh {
    let mut positions = Vec::with_capacity(N_AROUND * N_ACROSS);
    for i in 0..N_AROUND {
        let t = TAU * i as f64 / N_AROUND as f64;
        for j in 0..N_ACROSS {
            let p = -0.45 * PI + 0.9 * PI * j as f64 / (N_ACROSS - 1) as f64;
            let r = MAJOR + MINOR * p.cos();
            positions.push(Point::new(r * t.cos(), r * t.sin(), MINOR * p.sin()));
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

/// Points on the analytic torus moved up to ±5 mm along its normal, in random order.
fn queries() -> Vec<Point> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..QUERIES)
        .map(|_| {
            let t = rng.random_range(0.0..TAU);
            let p = rng.random_range(-0.44 * PI..0.44 * PI);
            let n = Vector::new(p.cos() * t.cos(), p.cos() * t.sin(), p.sin());
            let r = MAJOR + MINOR * p.cos();
            Point::new(r * t.cos(), r * t.sin(), MINOR * p.sin()) + n * rng.random_range(-5.0..5.0)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mesh = torus_grid();
    let points = queries();
    let mut group = c.benchmark_group("closest_point_2M_triangles");
    group.sample_size(10);
    group.bench_function("bvh_build", |b| {
        b.iter(|| black_box(TriangleBvh::build(&mesh)))
    });
    group.bench_function("topology", |b| {
        b.iter(|| black_box(MeshTopology::new(&mesh)))
    });
    group.bench_function("surface_build", |b| {
        b.iter(|| black_box(MeshSurface::new(&mesh, Orientation::AsWound).unwrap()))
    });
    let surface = MeshSurface::new(&mesh, Orientation::AsWound).unwrap();
    group.bench_function("closest_points_1M", |b| {
        b.iter(|| black_box(surface.bvh().closest_points(&points, 10.0)))
    });
    group.bench_function("signed_projections_1M", |b| {
        b.iter(|| black_box(surface.project_all(&points, 10.0)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
