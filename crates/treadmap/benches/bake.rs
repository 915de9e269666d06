//! Ray casting, chart fit and a whole bake at reference size.
//! `cargo bench -p treadmap --bench bake` (`-- raycast` for the ray casting only; the
//! Open3D side of that comparison is `python3 bench/peers/raycast.py`).
//!
//! The ray-casting mesh and rays are the ones `bench/peers/raycast.py` builds with numpy:
//! `common.torus_grid(1000, 1000)` (major 400, minor 140 mm; 2M triangles) and 1M rays from
//! the torus of minor radius 110 along its normals (every hit at 30 mm).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::f64::consts::{PI, TAU};
use treadmap::bake::{BakeInput, BakeParams, RayMesh, bake};
use treadmap::chart::{ChartFitter, ChartNodes, ChartParams, ChartSurface, TagAnchor};
use treadmap::frame::{FrameParams, fit_wheel_frame};
use treadmap::spatial::{Ray, TriangleBvh};
use treadmap::{Point, PointCloud, Tag, TagSet, TriangleMesh, Vector};

/// `common.torus_grid`: `around` × `across` vertices over ψ ∈ ±`psi_max`, radius
/// `minor + offset(i, j)`, two triangles per cell; faces as numpy builds them when
/// `numpy_order`, reversed otherwise.
fn torus_grid(
    around: usize,
    across: usize,
    (major, minor, psi_max): (f64, f64, f64),
    numpy_order: bool,
    offset: impl Fn(usize, usize) -> f64,
) -> TriangleMesh {
    let mut positions = Vec::with_capacity(around * across);
    for i in 0..around {
        let t = TAU * i as f64 / around as f64;
        for j in 0..across {
            let p = -psi_max + 2.0 * psi_max * j as f64 / (across - 1) as f64;
            let m = minor + offset(i, j);
            let r = major + m * p.cos();
            positions.push(Point::new(r * t.cos(), r * t.sin(), m * p.sin()));
        }
    }
    let mut faces = Vec::with_capacity(2 * around * across);
    for i in 0..around {
        for j in 0..across - 1 {
            let a = (i * across + j) as u32;
            let b = (((i + 1) % around) * across + j) as u32;
            if numpy_order {
                faces.push([a, b, a + 1]);
                faces.push([b, b + 1, a + 1]);
            } else {
                faces.push([a, a + 1, b]);
                faces.push([b, a + 1, b + 1]);
            }
        }
    }
    TriangleMesh::new(PointCloud::from_positions(positions), faces)
}

/// The peer script's rays: 1000 × 1000 from the minor-110 torus, between grid lines.
fn peer_rays() -> Vec<(Point, Vector)> {
    let n = 1000;
    let mut rays = Vec::with_capacity(n * n);
    for i in 0..n {
        let t = TAU * (i as f64 + 0.5) / n as f64;
        for j in 0..n {
            let p = -0.44 * PI + 0.88 * PI * (j as f64 + 0.5) / n as f64;
            let r = 400.0 + 110.0 * p.cos();
            rays.push((
                Point::new(r * t.cos(), r * t.sin(), 110.0 * p.sin()),
                Vector::new(p.cos() * t.cos(), p.cos() * t.sin(), p.sin()),
            ));
        }
    }
    rays
}

fn bench_raycast(c: &mut Criterion) {
    let mesh = torus_grid(1000, 1000, (400.0, 140.0, 0.45 * PI), true, |_, _| 0.0);
    let rays = peer_rays();
    let mut group = c.benchmark_group("raycast_torus_2M_triangles");
    group.sample_size(10);
    group.bench_function("build_bvh", |b| b.iter(|| RayMesh::new(&mesh).unwrap()));
    let ray_mesh = RayMesh::new(&mesh).unwrap();
    let hits = ray_mesh.first_hits(&rays, 100.0);
    assert!(
        hits.iter()
            .all(|h| h.is_some_and(|h| (h.distance - 30.0).abs() < 0.1))
    );
    group.bench_function("first_hits_1M_rays", |b| {
        b.iter(|| ray_mesh.first_hits(&rays, 100.0))
    });
    // The crate's own BVH (spatial/, f64 triangles, parallel build), same mesh and rays.
    group.bench_function("spatial_build_bvh", |b| {
        b.iter(|| TriangleBvh::build(&mesh))
    });
    let bvh = TriangleBvh::build(&mesh);
    let spatial_rays: Vec<Ray> = rays
        .iter()
        .map(|(o, d)| Ray {
            origin: *o,
            direction: *d,
            t_max: 100.0,
        })
        .collect();
    assert!(
        bvh.first_hits(&spatial_rays)
            .iter()
            .all(|h| h.is_some_and(|h| (h.t - 30.0).abs() < 0.1))
    );
    group.bench_function("spatial_first_hits_1M_rays", |b| {
        b.iter(|| bvh.first_hits(&spatial_rays))
    });
    group.finish();
}

/// An analytic reference at bake size: liner (profile radius 120 about ρ 300, ±0.6π)
/// 1000 × 500 vertices (1M triangles), lugged tread 1000 × 1000 (2M triangles), 48 tags,
/// in a tilted scanner frame.
struct Reference {
    inner: TriangleMesh,
    outer: TriangleMesh,
    tags: TagSet,
}

fn reference() -> Reference {
    let pose = Isometry3::from_parts(
        Translation3::new(500.0, -300.0, 1200.0),
        UnitQuaternion::from_euler_angles(0.3, -0.8, 1.9),
    );
    let mut inner = torus_grid(1000, 500, (300.0, 120.0, 0.6 * PI), false, |_, _| 0.0);
    let mut outer = torus_grid(1000, 1000, (300.0, 120.0, 0.5 * PI), true, |i, j| {
        let lug = (i / 12) % 2 == 0 && (300..700).contains(&j);
        12.0 + if lug { 30.0 } else { 0.0 }
    });
    inner.vertices.transform(&pose);
    outer.vertices.transform(&pose);
    let mut tags = TagSet::new(
        (0..48)
            .map(|id| {
                let a = 0.01 + TAU * id as f64 / 48.0;
                Tag {
                    id,
                    centre: Point::new(420.0 * a.cos(), 420.0 * a.sin(), 0.0),
                    normal: None,
                }
            })
            .collect(),
    )
    .unwrap();
    tags.transform(&pose);
    Reference { inner, outer, tags }
}

/// Points on the liner (wheel frame) over θ ∈ ±0.25 rad, ψ ∈ ±0.45π, σ 0.3 mm normal noise
/// and 1 % outliers up to ±20 mm, from a fixed-seed generator.
fn noisy_patch(n: usize) -> Vec<Point> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let theta = -0.25 + 0.5 * uniform();
            let psi = (-0.45 + 0.9 * uniform()) * PI;
            // Box–Muller for the noise.
            let g = (-2.0 * uniform().max(1e-300).ln()).sqrt() * (TAU * uniform()).cos();
            let h = if uniform() < 0.01 {
                40.0 * uniform() - 20.0
            } else {
                0.3 * g
            };
            let rho = 300.0 + (120.0 + h) * psi.cos();
            Point::new(
                rho * theta.cos(),
                rho * theta.sin(),
                (120.0 + h) * psi.sin(),
            )
        })
        .collect()
}

fn bench_chart_and_bake(c: &mut Criterion) {
    let r = reference();
    let mut group = c.benchmark_group("bake_analytic_1M_inner_2M_outer_triangles");
    group.sample_size(10);
    let frame = fit_wheel_frame(&r.tags, &FrameParams::default()).unwrap();
    let mut wheel = r.inner.clone();
    wheel.vertices.transform(&frame.wheel_from_scanner);
    let fitter = ChartFitter::new(ChartParams::for_reference_mesh());
    group.bench_function("chart_fit_reference", |b| {
        b.iter(|| {
            fitter
                .fit_reference(ChartSurface::Mesh(&wheel), &frame)
                .unwrap()
        })
    });
    // What `apply` will call per frame: the same nodes found on a noisy 300k-point patch
    // (±0.25 rad of the crown, σ 0.3 mm, 1 % outliers), anchored at the visible tags.
    let chart = fitter
        .fit_reference(ChartSurface::Mesh(&wheel), &frame)
        .unwrap();
    let patch = noisy_patch(300_000);
    let anchors: Vec<TagAnchor> = chart
        .tags
        .iter()
        .zip(&frame.tags)
        .filter(|(_, f)| {
            let a = (f.angle + PI).rem_euclid(TAU) - PI;
            a.abs() < 0.2
        })
        .map(|(t, f)| TagAnchor {
            id: t.id,
            u: t.u,
            v: t.v,
            position: Point::from(f.position_wheel),
        })
        .collect();
    let cloud_fitter = ChartFitter::new(ChartParams::for_noisy_cloud());
    let mut nodes = ChartNodes::default();
    group.bench_function("chart_fit_nodes_300k_patch", |b| {
        b.iter(|| {
            cloud_fitter
                .fit_nodes(
                    ChartSurface::Cloud(&patch),
                    &chart.grid,
                    chart.pole,
                    &anchors,
                    &mut nodes,
                )
                .unwrap()
        })
    });
    group.bench_function("bake", |b| {
        b.iter(|| {
            bake(
                BakeInput {
                    inner: &r.inner,
                    outer: &r.outer,
                    tags: &r.tags,
                },
                &BakeParams::default(),
            )
            .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench_raycast, bench_chart_and_bake);
criterion_main!(benches);
