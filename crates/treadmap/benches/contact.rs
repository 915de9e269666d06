//! The contact measurement at full size: an analytic pressed tread on a 0.5 mm grid (a shell
//! estimate's density), about 0.4 M vertices and 0.8 M triangles, and the print comparison.
//! `cargo bench -p treadmap --bench contact`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Vector3};
use std::hint::black_box;
use treadmap::TriangleMesh;
use treadmap::contact::analytic::{PressedTread, PrintRendering};
use treadmap::contact::{
    ContactOptions, Plane, compare_print, contact_mask, measure_contact, threshold_print,
};

fn tread() -> PressedTread {
    PressedTread {
        half_extent: [150.0, 170.0],
        spacing: 0.5,
        ..PressedTread::agricultural(25.0)
    }
}

fn bench(c: &mut Criterion) {
    let tread = tread();
    let pose = Isometry3::new(
        Vector3::new(10.0, -400.0, 800.0),
        Vector3::new(0.9, 0.3, -0.2),
    );
    let (mesh, plate) = tread.mesh_in(&pose);
    let options = ContactOptions::default();
    let mut group = c.benchmark_group("contact");
    group.sample_size(10);
    group.bench_function("measure_contact_mesh_0.4M_vertices", |b| {
        b.iter(|| measure_contact(black_box(&mesh), &options).unwrap())
    });
    // An estimate without compression: the plate 1 mm into the tread (the tyre is on the
    // positive side of `plate`), the real contact kept to the top face.
    let pressed = Plane::from_coefficients(plate).map(|p| Plane {
        offset: p.offset - 1.0,
        ..p
    });
    let uncompressed = ContactOptions {
        plane: pressed,
        uncompressed: true,
        ..ContactOptions::default()
    };
    group.bench_function("measure_contact_mesh_uncompressed_0.4M_vertices", |b| {
        b.iter(|| measure_contact(black_box(&mesh), &uncompressed).unwrap())
    });
    let cloud = TriangleMesh::from_cloud(mesh.vertices.clone());
    group.bench_function("measure_contact_cloud_0.4M_points", |b| {
        b.iter(|| measure_contact(black_box(&cloud), &options).unwrap())
    });
    let patch = measure_contact(&mesh, &options).unwrap();
    let real = contact_mask(&patch.raster, patch.uncertainty.band_mm);
    let band = contact_mask(&patch.raster, 2.0);
    let rendering = PrintRendering::default();
    let scan = tread.render_print(&rendering);
    group.bench_function("print_threshold_and_align_100dpi", |b| {
        b.iter(|| {
            let mask = threshold_print(black_box(&scan), rendering.dpi).unwrap();
            compare_print(&mask, &patch.raster, &real, &band).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
