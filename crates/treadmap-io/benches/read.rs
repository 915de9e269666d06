//! PLY read throughput on a 1M-vertex, 2M-face tyre-like mesh (binary and ascii).
//! `cargo bench -p treadmap-io --bench read`

use criterion::{Criterion, criterion_group, criterion_main};
use std::f64::consts::PI;
use treadmap::{Point, PointCloud, ScalarType, TriangleMesh};
use treadmap_io::{PlyEncoding, WriteOptions, read_scan, write_scan};

/// A periodic torus grid, `around` × `across` vertices, two triangles per cell.
fn torus(around: usize, across: usize) -> TriangleMesh {
    let mut positions = Vec::with_capacity(around * across);
    for i in 0..around {
        let t = 2.0 * PI * i as f64 / around as f64;
        for j in 0..across {
            let p = -0.45 * PI + 0.9 * PI * j as f64 / (across - 1) as f64;
            let r = 400.0 + 140.0 * p.cos();
            positions.push(Point::new(r * t.cos(), r * t.sin(), 140.0 * p.sin()));
        }
    }
    let mut faces = Vec::with_capacity(2 * around * across);
    for i in 0..around {
        for j in 0..across - 1 {
            let a = (i * across + j) as u32;
            let b = (((i + 1) % around) * across + j) as u32;
            faces.push([a, b, a + 1]);
            faces.push([b, b + 1, a + 1]);
        }
    }
    TriangleMesh::new(PointCloud::from_positions(positions), faces)
}

fn bench_read(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let mesh = torus(1000, 1000);
    let mut group = c.benchmark_group("ply_read_1M_vertices_2M_faces");
    group.sample_size(10);
    for (name, encoding) in [
        ("binary", PlyEncoding::BinaryLittleEndian),
        ("ascii", PlyEncoding::Ascii),
    ] {
        let path = dir.path().join(format!("{name}.ply"));
        let options = WriteOptions {
            ply_encoding: encoding,
            position_type: ScalarType::F32,
            ..WriteOptions::default()
        };
        write_scan(&path, &mesh, &options).unwrap();
        group.bench_function(name, |b| b.iter(|| read_scan(&path).unwrap()));
    }
    group.finish();
}

criterion_group!(benches, bench_read);
criterion_main!(benches);
