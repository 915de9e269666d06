//! PLY writer: the vertex element keeps every field with its own type; faces as
//! `list uchar int vertex_indices`, which CloudCompare, MeshLab and Open3D all read.

use super::header::{PlyEncoding, scalar_type_name};
use std::io::{self, Write};
use treadmap::{ScalarType, TriangleMesh};

/// How to write a PLY file.
#[derive(Clone, Debug)]
pub struct PlyWriteOptions<'a> {
    pub encoding: PlyEncoding,
    /// Storage type of x, y, z.
    pub position_type: ScalarType,
    /// Storage type of nx, ny, nz.
    pub normal_type: ScalarType,
    pub comments: &'a [String],
    pub obj_info: &'a [String],
}

pub fn write_ply<W: Write>(
    w: &mut W,
    mesh: &TriangleMesh,
    options: &PlyWriteOptions,
) -> io::Result<()> {
    let cloud = &mesh.vertices;
    writeln!(w, "ply")?;
    writeln!(w, "format {} 1.0", options.encoding.header_name())?;
    for c in options.comments {
        writeln!(w, "comment {}", single_line(c))?;
    }
    for c in options.obj_info {
        writeln!(w, "obj_info {}", single_line(c))?;
    }
    writeln!(w, "element vertex {}", cloud.len())?;
    let pt = scalar_type_name(options.position_type);
    for axis in ["x", "y", "z"] {
        writeln!(w, "property {pt} {axis}")?;
    }
    if cloud.normals.is_some() {
        let nt = scalar_type_name(options.normal_type);
        for axis in ["nx", "ny", "nz"] {
            writeln!(w, "property {nt} {axis}")?;
        }
    }
    for f in &cloud.fields {
        writeln!(w, "property {} {}", scalar_type_name(f.scalar_type), f.name)?;
    }
    if !mesh.faces.is_empty() {
        writeln!(w, "element face {}", mesh.faces.len())?;
        writeln!(w, "property list uchar int vertex_indices")?;
    }
    writeln!(w, "end_header")?;

    match options.encoding {
        PlyEncoding::Ascii => write_ascii_body(w, mesh, options),
        PlyEncoding::BinaryLittleEndian => write_binary_body(w, mesh, options, false),
        PlyEncoding::BinaryBigEndian => write_binary_body(w, mesh, options, true),
    }
}

/// Header lines cannot hold a newline.
fn single_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ")
}

/// Vertices encoded at a time: their records are filled column by column, so that the type
/// and byte order are decided once per column rather than once per value (value by value,
/// the encoding was two fifths of writing an estimate's PLY; BENCHMARKS, stop 38).
const BLOCK_VERTICES: usize = 8192;

/// Where one vertex property's values come from.
#[derive(Clone, Copy)]
enum Source<'a> {
    Position(usize),
    Normal(usize),
    Field(&'a [f64]),
}

/// Writes `$values` (an iterator of f64) as `$ty` into every `$stride` bytes of `$out` from
/// `$offset`, in the byte order `$big_endian` says.
macro_rules! fill_column {
    ($out:expr, $offset:expr, $stride:expr, $big_endian:expr, $values:expr, $convert:expr) => {{
        for (record, value) in $out[$offset..].chunks_mut($stride).zip($values) {
            let v = $convert(value);
            let bytes = if $big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            record[..bytes.len()].copy_from_slice(&bytes);
        }
    }};
}

/// Encodes `values` as `ty` into the records of `out` (`stride` bytes each, this property
/// `offset` bytes into each): as a value of `ty` reads back (rounded and clamped for integers).
fn fill(
    out: &mut [u8],
    offset: usize,
    stride: usize,
    ty: ScalarType,
    big_endian: bool,
    values: impl Iterator<Item = f64>,
) {
    // Integers as `quantise` stores them: rounded, clamped, NaN as 0.
    let q = |v: f64| ty.quantise(v);
    match ty {
        ScalarType::I8 => fill_column!(out, offset, stride, big_endian, values, |v| q(v) as i8),
        ScalarType::U8 => fill_column!(out, offset, stride, big_endian, values, |v| q(v) as u8),
        ScalarType::I16 => fill_column!(out, offset, stride, big_endian, values, |v| q(v) as i16),
        ScalarType::U16 => fill_column!(out, offset, stride, big_endian, values, |v| q(v) as u16),
        ScalarType::I32 => fill_column!(out, offset, stride, big_endian, values, |v| q(v) as i32),
        ScalarType::U32 => fill_column!(out, offset, stride, big_endian, values, |v| q(v) as u32),
        ScalarType::F32 => fill_column!(out, offset, stride, big_endian, values, |v: f64| v as f32),
        ScalarType::F64 => fill_column!(out, offset, stride, big_endian, values, |v: f64| v),
    }
}

fn write_binary_body<W: Write>(
    w: &mut W,
    mesh: &TriangleMesh,
    options: &PlyWriteOptions,
    big_endian: bool,
) -> io::Result<()> {
    let cloud = &mesh.vertices;
    let mut columns: Vec<(Source, ScalarType)> = (0..3)
        .map(|a| (Source::Position(a), options.position_type))
        .collect();
    if cloud.normals.is_some() {
        columns.extend((0..3).map(|a| (Source::Normal(a), options.normal_type)));
    }
    columns.extend(
        cloud
            .fields
            .iter()
            .map(|f| (Source::Field(&f.values), f.scalar_type)),
    );
    let stride: usize = columns.iter().map(|(_, ty)| ty.size()).sum();
    let mut block = Vec::new();
    for first in (0..cloud.len()).step_by(BLOCK_VERTICES) {
        let range = first..(first + BLOCK_VERTICES).min(cloud.len());
        block.clear();
        block.resize(range.len() * stride, 0);
        let mut offset = 0;
        for &(source, ty) in &columns {
            let range = range.clone();
            match source {
                Source::Position(a) => {
                    let values = cloud.positions[range].iter().map(|p| p[a]);
                    fill(&mut block, offset, stride, ty, big_endian, values);
                }
                Source::Normal(a) => {
                    let normals = cloud.normals.as_deref().unwrap_or_default();
                    let values = normals[range].iter().map(|n| n[a]);
                    fill(&mut block, offset, stride, ty, big_endian, values);
                }
                Source::Field(values) => {
                    let values = values[range].iter().copied();
                    fill(&mut block, offset, stride, ty, big_endian, values);
                }
            }
            offset += ty.size();
        }
        w.write_all(&block)?;
    }
    // Faces: a count byte and three `int` indices (clamped as an `int` property would be).
    const FACE_RECORD: usize = 1 + 3 * 4;
    for faces in mesh.faces.chunks(BLOCK_VERTICES) {
        block.clear();
        block.resize(faces.len() * FACE_RECORD, 0);
        for (record, face) in block.chunks_mut(FACE_RECORD).zip(faces) {
            record[0] = 3;
            for (bytes, &index) in record[1..].chunks_mut(4).zip(face) {
                let index = index.min(i32::MAX as u32) as i32;
                bytes.copy_from_slice(&if big_endian {
                    index.to_be_bytes()
                } else {
                    index.to_le_bytes()
                });
            }
        }
        w.write_all(&block)?;
    }
    Ok(())
}

/// Writes a value so that reading it back gives the same number: shortest round-trip decimal
/// for floats, integers for integer types.
pub(crate) fn write_number<W: Write>(w: &mut W, ty: ScalarType, value: f64) -> io::Result<()> {
    match ty {
        ScalarType::F64 => write!(w, "{value}"),
        ScalarType::F32 => write!(w, "{}", value as f32),
        integer => write!(w, "{}", integer.quantise(value) as i64),
    }
}

fn write_ascii_body<W: Write>(
    w: &mut W,
    mesh: &TriangleMesh,
    options: &PlyWriteOptions,
) -> io::Result<()> {
    let cloud = &mesh.vertices;
    for i in 0..cloud.len() {
        let p = cloud.positions[i];
        for a in 0..3 {
            if a > 0 {
                w.write_all(b" ")?;
            }
            write_number(w, options.position_type, p[a])?;
        }
        if let Some(normals) = &cloud.normals {
            for &v in normals[i].iter() {
                w.write_all(b" ")?;
                write_number(w, options.normal_type, v)?;
            }
        }
        for f in &cloud.fields {
            w.write_all(b" ")?;
            write_number(w, f.scalar_type, f.values[i])?;
        }
        w.write_all(b"\n")?;
    }
    for [a, b, c] in &mesh.faces {
        writeln!(w, "3 {a} {b} {c}")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use treadmap::{Point, PointCloud, ScalarField, Vector};

    /// One value as a PLY property of `ty` stores it, the obvious way.
    fn encode_one(ty: ScalarType, value: f64, big_endian: bool, out: &mut Vec<u8>) {
        macro_rules! put {
            ($v:expr) => {{
                let v = $v;
                if big_endian {
                    out.extend_from_slice(&v.to_be_bytes())
                } else {
                    out.extend_from_slice(&v.to_le_bytes())
                }
            }};
        }
        let q = ty.quantise(value);
        match ty {
            ScalarType::I8 => put!(q as i8),
            ScalarType::U8 => put!(q as u8),
            ScalarType::I16 => put!(q as i16),
            ScalarType::U16 => put!(q as u16),
            ScalarType::I32 => put!(q as i32),
            ScalarType::U32 => put!(q as u32),
            ScalarType::F32 => put!(value as f32),
            ScalarType::F64 => put!(value),
        }
    }

    /// The binary body vertex by vertex and value by value.
    fn obvious_body(mesh: &TriangleMesh, options: &PlyWriteOptions, big_endian: bool) -> Vec<u8> {
        let cloud = &mesh.vertices;
        let mut out = Vec::new();
        for i in 0..cloud.len() {
            for a in 0..3 {
                encode_one(
                    options.position_type,
                    cloud.positions[i][a],
                    big_endian,
                    &mut out,
                );
            }
            if let Some(normals) = &cloud.normals {
                for &v in normals[i].iter() {
                    encode_one(options.normal_type, v, big_endian, &mut out);
                }
            }
            for f in &cloud.fields {
                encode_one(f.scalar_type, f.values[i], big_endian, &mut out);
            }
        }
        for face in &mesh.faces {
            out.push(3);
            for &index in face {
                encode_one(ScalarType::I32, index as f64, big_endian, &mut out);
            }
        }
        out
    }

    #[test]
    fn binary_body_matches_the_value_by_value_encoding() {
        const TYPES: [ScalarType; 8] = [
            ScalarType::I8,
            ScalarType::U8,
            ScalarType::I16,
            ScalarType::U16,
            ScalarType::I32,
            ScalarType::U32,
            ScalarType::F32,
            ScalarType::F64,
        ];
        // Values every type has to round, clamp or pass through as they are.
        const AWKWARD: [f64; 9] = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -2.5,
            2.5,
            -0.5,
            1e12,
            -1e12,
            0.1,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // More than two blocks, the last one partial.
        let n = 2 * BLOCK_VERTICES + 123;
        let value = |rng: &mut ChaCha8Rng, k: usize| {
            if k % 5 == 0 {
                AWKWARD[k / 5 % AWKWARD.len()]
            } else {
                rng.random_range(-70_000.0..70_000.0)
            }
        };
        let positions = (0..n)
            .map(|k| Point::new(value(&mut rng, k), rng.random(), -rng.random::<f64>()))
            .collect();
        let mut cloud = PointCloud::from_positions(positions);
        for (t, ty) in TYPES.iter().enumerate() {
            let values = (0..n).map(|k| value(&mut rng, k + t)).collect();
            cloud.set_field(ScalarField::new(format!("f{t}"), *ty, values));
        }
        let faces: Vec<[u32; 3]> = (0..n as u32 - 2)
            .map(|i| [i, i + 1, if i == 7 { u32::MAX } else { i + 2 }])
            .collect();
        let bare = TriangleMesh::new(cloud.clone(), faces.clone());
        cloud.normals = Some(
            (0..n)
                .map(|k| Vector::new(value(&mut rng, k), 0.5, 1.0))
                .collect(),
        );
        let with_normals = TriangleMesh::new(cloud, faces);
        for mesh in [&bare, &with_normals] {
            for (position_type, normal_type) in [
                (ScalarType::F32, ScalarType::F32),
                (ScalarType::F64, ScalarType::F64),
            ] {
                let options = PlyWriteOptions {
                    encoding: PlyEncoding::BinaryLittleEndian,
                    position_type,
                    normal_type,
                    comments: &[],
                    obj_info: &[],
                };
                for big_endian in [false, true] {
                    let mut body = Vec::new();
                    write_binary_body(&mut body, mesh, &options, big_endian).unwrap();
                    assert!(
                        body == obvious_body(mesh, &options, big_endian),
                        "{position_type:?} positions, normals {}, big endian {big_endian}",
                        mesh.vertices.normals.is_some()
                    );
                }
            }
        }
    }
}
