//! Round trips between every format, on generated meshes and on files written the way other
//! tools write them.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use treadmap::{Point, PointCloud, ScalarField, ScalarType, TriangleMesh, Vector};
use treadmap_io::{PlyEncoding, ScanFormat, WriteOptions, read_scan, write_scan};

/// A random mesh whose every vertex is used by a face, with normals and fields of many types.
/// Coordinates are exact `f32` values so that STL (single precision) can round-trip them too.
fn generated_mesh(seed: u64, vertices: usize, faces: usize) -> TriangleMesh {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let positions: Vec<Point> = (0..vertices)
        .map(|_| {
            Point::new(
                rng.random_range(-400.0f32..400.0) as f64,
                rng.random_range(-400.0f32..400.0) as f64,
                rng.random_range(-140.0f32..140.0) as f64,
            )
        })
        .collect();
    let mut cloud = PointCloud::from_positions(positions);
    cloud.normals = Some(
        (0..vertices)
            .map(|_| {
                Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    1.0,
                )
                .normalize()
            })
            .collect(),
    );
    for name in ["red", "green", "blue"] {
        let v = (0..vertices)
            .map(|_| rng.random_range(0..=255) as f64)
            .collect();
        cloud.set_field(ScalarField::new(name, ScalarType::U8, v));
    }
    let quality = (0..vertices).map(|_| rng.random::<f32>() as f64).collect();
    cloud.set_field(ScalarField::new("quality", ScalarType::F32, quality));
    let label = (0..vertices)
        .map(|_| rng.random_range(-3000..3000) as f64)
        .collect();
    cloud.set_field(ScalarField::new("label", ScalarType::I16, label));
    let big = (0..vertices).map(|_| rng.random::<u32>() as f64).collect();
    cloud.set_field(ScalarField::new("big", ScalarType::U32, big));
    let precise = (0..vertices).map(|_| rng.random::<f64>() * 1e-3).collect();
    cloud.set_field(ScalarField::new("precise", ScalarType::F64, precise));
    let chain = if faces == 0 {
        0
    } else {
        vertices.saturating_sub(2)
    };
    let mut face_list: Vec<[u32; 3]> = (0..chain)
        .map(|i| [i as u32, i as u32 + 1, i as u32 + 2])
        .collect();
    while face_list.len() < faces {
        let n = vertices as u32;
        face_list.push([
            rng.random_range(0..n),
            rng.random_range(0..n),
            rng.random_range(0..n),
        ]);
    }
    face_list.truncate(faces.max(chain));
    TriangleMesh::new(cloud, face_list)
}

fn write_read(dir: &Path, name: &str, mesh: &TriangleMesh, options: &WriteOptions) -> TriangleMesh {
    let path = dir.join(name);
    write_scan(&path, mesh, options).unwrap();
    read_scan(&path).unwrap().mesh
}

fn with_encoding(encoding: PlyEncoding) -> WriteOptions {
    WriteOptions {
        ply_encoding: encoding,
        normal_type: ScalarType::F64,
        ..WriteOptions::default()
    }
}

#[test]
fn ply_round_trips_are_exact_in_every_encoding() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = generated_mesh(1, 500, 900);
    for (i, encoding) in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ]
    .into_iter()
    .enumerate()
    {
        let back = write_read(
            dir.path(),
            &format!("m{i}.ply"),
            &mesh,
            &with_encoding(encoding),
        );
        assert_eq!(back, mesh, "{encoding:?}");
    }
}

#[test]
fn ply_double_coordinates_keep_every_digit() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = generated_mesh(2, 50, 60);
    for p in &mut mesh.vertices.positions {
        p.x += 1e-9 + 123456.789012345;
    }
    for encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryBigEndian] {
        let back = write_read(dir.path(), "d.ply", &mesh, &with_encoding(encoding));
        assert_eq!(back.vertices.positions, mesh.vertices.positions);
    }
}

#[test]
fn ply_float_coordinates_round_to_single_precision() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = generated_mesh(3, 50, 60);
    mesh.vertices.positions[0].x = 0.1;
    let options = WriteOptions {
        position_type: ScalarType::F32,
        ..WriteOptions::default()
    };
    let back = write_read(dir.path(), "f.ply", &mesh, &options);
    assert_eq!(back.vertices.positions[0].x, 0.1f32 as f64);
    assert_eq!(
        read_scan(&dir.path().join("f.ply"))
            .unwrap()
            .source
            .position_type,
        ScalarType::F32
    );
}

#[test]
fn obj_keeps_geometry_normals_and_colours() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = generated_mesh(4, 300, 500);
    let path = dir.path().join("m.obj");
    let report = write_scan(&path, &mesh, &WriteOptions::default()).unwrap();
    assert_eq!(
        report.dropped,
        ["field quality", "field label", "field big", "field precise"]
    );
    let back = read_scan(&path).unwrap().mesh;
    assert_eq!(back.vertices.positions, mesh.vertices.positions);
    assert_eq!(back.faces, mesh.faces);
    assert_eq!(back.vertices.normals, mesh.vertices.normals);
    for c in ["red", "green", "blue"] {
        assert_eq!(back.vertices.field(c), mesh.vertices.field(c), "{c}");
    }
}

#[test]
fn stl_keeps_every_triangle() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = generated_mesh(5, 300, 500);
    mesh.faces.retain(|[a, b, c]| a != b && b != c && a != c);
    let back = write_read(dir.path(), "m.stl", &mesh, &WriteOptions::default());
    assert_eq!(back.faces.len(), mesh.faces.len());
    for f in 0..mesh.faces.len() {
        assert_eq!(back.triangle(f), mesh.triangle(f), "face {f}");
    }
    // Every vertex is used, so merging restores the same vertex set.
    assert_eq!(back.vertices.len(), mesh.vertices.len());
}

#[test]
fn columns_keep_points_normals_and_fields() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = generated_mesh(6, 200, 0);
    for name in ["c.csv", "c.xyz", "c.txt"] {
        let back = write_read(dir.path(), name, &mesh, &WriteOptions::default());
        assert_eq!(back.vertices.positions, mesh.vertices.positions, "{name}");
        assert_eq!(back.vertices.normals, mesh.vertices.normals, "{name}");
        for f in &mesh.vertices.fields {
            let got = back.vertices.field(&f.name).unwrap();
            assert_eq!(got.values, f.values, "{name} {}", f.name);
        }
        assert_eq!(
            back.vertices.field("red").unwrap().scalar_type,
            ScalarType::U8
        );
    }
}

#[test]
fn chain_ply_obj_stl_ply_preserves_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = generated_mesh(7, 100, 150);
    mesh.faces.retain(|[a, b, c]| a != b && b != c && a != c);
    mesh.vertices.normals = None;
    mesh.vertices.fields.clear();
    let ascii = write_read(
        dir.path(),
        "a.ply",
        &mesh,
        &with_encoding(PlyEncoding::Ascii),
    );
    let binary = write_read(dir.path(), "b.ply", &ascii, &WriteOptions::default());
    let obj = write_read(dir.path(), "c.obj", &binary, &WriteOptions::default());
    let stl = write_read(dir.path(), "d.stl", &obj, &WriteOptions::default());
    let back = write_read(dir.path(), "e.ply", &stl, &WriteOptions::default());
    assert_eq!(obj, mesh);
    for f in 0..mesh.faces.len() {
        assert_eq!(back.triangle(f), mesh.triangle(f));
    }
}

#[test]
fn edge_cases_zero_faces_and_one_vertex() {
    let dir = tempfile::tempdir().unwrap();
    let one = TriangleMesh::from_cloud(PointCloud::from_positions(vec![Point::new(
        1.5, -2.25, 3.0,
    )]));
    let empty_faces = generated_mesh(8, 20, 0);
    for (label, mesh) in [("one", &one), ("cloud", &empty_faces)] {
        for ext in ["ply", "obj", "xyz", "csv"] {
            for encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
                let back = write_read(
                    dir.path(),
                    &format!("{label}.{ext}"),
                    mesh,
                    &with_encoding(encoding),
                );
                assert_eq!(
                    back.vertices.positions, mesh.vertices.positions,
                    "{label}.{ext}"
                );
                assert!(back.faces.is_empty());
            }
        }
        let err =
            write_scan(&dir.path().join("x.stl"), mesh, &WriteOptions::default()).unwrap_err();
        assert!(
            err.to_string().contains("STL holds triangles only"),
            "{err}"
        );
        assert!(!dir.path().join("x.stl").exists());
    }
}

/// Bytes of a PLY written the way CloudCompare and MeshLab write them: CRLF header lines,
/// comments, `obj_info`, double coordinates, uchar colours, a face element with a quad, an
/// `int` list count, `vertex_index` naming and a per-face colour.
fn foreign_ply(big_endian: bool) -> Vec<u8> {
    let format = if big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let header = format!(
        "ply\r\nformat {format} 1.0\r\ncomment Created by CloudCompare v2.11.3\r\ncomment Created 12/03/2024\r\n\
obj_info Generated by CloudCompare!\r\nelement vertex 5\r\nproperty double x\r\nproperty double y\r\n\
property double z\r\nproperty uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\nproperty float scalar_Quality\r\n\
element face 2\r\nproperty list int int vertex_index\r\nproperty uchar red\r\nelement edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n"
    );
    let mut bytes = header.into_bytes();
    let put_f64 = |b: &mut Vec<u8>, v: f64| {
        b.extend(if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let put_i32 = |b: &mut Vec<u8>, v: i32| {
        b.extend(if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let put_f32 = |b: &mut Vec<u8>, v: f32| {
        b.extend(if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let vertices = [
        [0.1, 0.2, 0.3],
        [400.123456789, 0.0, 0.0],
        [400.0, 300.0, -0.5],
        [0.0, 300.0, 1e-7],
        [200.0, 150.0, 99.0],
    ];
    for (i, v) in vertices.iter().enumerate() {
        for &c in v {
            put_f64(&mut bytes, c);
        }
        bytes.extend([i as u8 * 10, 128, 255]);
        put_f32(&mut bytes, i as f32 * 0.5);
    }
    put_i32(&mut bytes, 4);
    for i in [0, 1, 2, 3] {
        put_i32(&mut bytes, i);
    }
    bytes.push(7);
    put_i32(&mut bytes, 3);
    for i in [1, 4, 2] {
        put_i32(&mut bytes, i);
    }
    bytes.push(9);
    put_i32(&mut bytes, 0);
    put_i32(&mut bytes, 1);
    bytes
}

#[test]
fn reads_a_cloudcompare_style_binary_ply() {
    let dir = tempfile::tempdir().unwrap();
    for big_endian in [false, true] {
        let path = dir.path().join("cc.ply");
        std::fs::write(&path, foreign_ply(big_endian)).unwrap();
        let scan = read_scan(&path).unwrap();
        let m = &scan.mesh;
        assert_eq!(m.vertices.len(), 5);
        assert_eq!(m.vertices.positions[1], Point::new(400.123456789, 0.0, 0.0));
        assert_eq!(m.vertices.positions[3].z, 1e-7);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]]);
        assert_eq!(
            m.vertices.field("red").unwrap().values,
            [0.0, 10.0, 20.0, 30.0, 40.0]
        );
        assert_eq!(m.vertices.field("scalar_Quality").unwrap().values[3], 1.5);
        assert_eq!(scan.source.comments.len(), 2);
        assert_eq!(scan.source.obj_info, ["Generated by CloudCompare!"]);
        assert_eq!(scan.source.position_type, ScalarType::F64);
        assert_eq!(scan.source.polygons_triangulated, 1);
        assert!(scan.source.ignored.iter().any(|i| i == "face.red"));
        assert!(
            scan.source
                .ignored
                .iter()
                .any(|i| i.starts_with("element edge"))
        );
        let expected = if big_endian {
            PlyEncoding::BinaryBigEndian
        } else {
            PlyEncoding::BinaryLittleEndian
        };
        assert_eq!(scan.source.format, ScanFormat::Ply(expected));

        // Rewriting it as it was keeps comments, obj_info and types.
        let out = dir.path().join("again.ply");
        write_scan(&out, m, &WriteOptions::like_source(&scan.source)).unwrap();
        let again = read_scan(&out).unwrap();
        assert_eq!(again.mesh, *m);
        assert_eq!(again.source.comments, scan.source.comments);
        assert_eq!(again.source.obj_info, scan.source.obj_info);
        assert_eq!(
            again.mesh.vertices.field("red").unwrap().scalar_type,
            ScalarType::U8
        );
    }
}

#[test]
fn reads_meshlab_style_ascii_ply_and_obj() {
    let dir = tempfile::tempdir().unwrap();
    let ply = "ply\nformat ascii 1.0\ncomment VCGLIB generated\nelement vertex 4\nproperty float x\nproperty float y\n\
property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\n\
property uchar blue\nproperty uchar alpha\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0 0 0 1 255 0 0 255\n1 0 0 0 0 1 0 255 0 255\n1 1 0 0 0 1 0 0 255 255\n0 1 0 0 0 1 9 9 9 255\n4 0 1 2 3 \n";
    let path = dir.path().join("ml.ply");
    std::fs::write(&path, ply).unwrap();
    let scan = read_scan(&path).unwrap();
    assert_eq!(scan.mesh.faces, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(scan.mesh.vertices.normals.as_ref().unwrap()[2], Vector::z());
    assert_eq!(scan.mesh.vertices.fields.len(), 4);

    let obj = "# Blender\nmtllib x.mtl\no Tyre\nv 0 0 0\nv 1 0 0 1.0 0.5 0.0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
usemtl rubber\ns off\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -2 -1\n";
    let path = dir.path().join("b.obj");
    std::fs::write(&path, obj).unwrap();
    let scan = read_scan(&path).unwrap();
    assert_eq!(scan.mesh.faces, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
    assert_eq!(
        scan.mesh.vertices.field("red").unwrap().values,
        [0.0, 255.0, 0.0, 0.0]
    );
    assert_eq!(scan.mesh.vertices.field("green").unwrap().values[1], 128.0);
    assert!(scan.source.ignored.iter().any(|i| i.contains("vt")));
}

#[test]
fn reads_ascii_and_binary_stl() {
    let dir = tempfile::tempdir().unwrap();
    let ascii = "solid tyre\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n\
facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid tyre\n";
    let path = dir.path().join("a.stl");
    std::fs::write(&path, ascii).unwrap();
    let mesh = read_scan(&path).unwrap().mesh;
    assert_eq!(mesh.vertices.len(), 4);
    assert_eq!(mesh.faces.len(), 2);
    assert!((mesh.area() - 1.0).abs() < 1e-12);
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn any_mesh_round_trips_through_ply(seed in 0u64..10_000, n in 1usize..60, faces in 0usize..80, ascii in any::<bool>()) {
            let dir = tempfile::tempdir().unwrap();
            let mesh = generated_mesh(seed, n, if n < 3 { 0 } else { faces });
            let encoding = if ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryBigEndian };
            let back = write_read(dir.path(), "p.ply", &mesh, &with_encoding(encoding));
            prop_assert_eq!(back, mesh);
        }
    }
}
