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

fn encode(ty: ScalarType, value: f64, big_endian: bool, out: &mut Vec<u8>) {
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

fn write_binary_body<W: Write>(
    w: &mut W,
    mesh: &TriangleMesh,
    options: &PlyWriteOptions,
    big_endian: bool,
) -> io::Result<()> {
    let cloud = &mesh.vertices;
    let mut record = Vec::with_capacity(256);
    for i in 0..cloud.len() {
        record.clear();
        let p = cloud.positions[i];
        for a in 0..3 {
            encode(options.position_type, p[a], big_endian, &mut record);
        }
        if let Some(normals) = &cloud.normals {
            for &v in normals[i].iter() {
                encode(options.normal_type, v, big_endian, &mut record);
            }
        }
        for f in &cloud.fields {
            encode(f.scalar_type, f.values[i], big_endian, &mut record);
        }
        w.write_all(&record)?;
    }
    for face in &mesh.faces {
        record.clear();
        record.push(3);
        for &index in face {
            encode(ScalarType::I32, index as f64, big_endian, &mut record);
        }
        w.write_all(&record)?;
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
