//! STL (ascii and binary) through `stl_io`. STL stores single-precision triangle soup; shared
//! corners are merged back into vertices by their exact bit pattern.

use crate::error::ReadErrorKind;
use std::io::{self, Read, Seek, Write};
use treadmap::{Point, PointCloud, TriangleMesh};

/// Reads an STL file. Non-finite coordinates are read as they are ([`crate::read_scan`]
/// refuses them).
pub fn read_stl<R: Read + Seek>(reader: &mut R) -> Result<TriangleMesh, ReadErrorKind> {
    let indexed = stl_io::read_stl(reader).map_err(|e| match e.kind() {
        io::ErrorKind::UnexpectedEof => {
            ReadErrorKind::Truncated("the file ends inside a triangle".into())
        }
        _ => ReadErrorKind::malformed(format!("not a valid STL file: {e}")),
    })?;
    let positions = indexed
        .vertices
        .iter()
        .map(|v| Point::new(v[0] as f64, v[1] as f64, v[2] as f64))
        .collect();
    let faces = indexed
        .faces
        .iter()
        .map(|f| {
            [
                f.vertices[0] as u32,
                f.vertices[1] as u32,
                f.vertices[2] as u32,
            ]
        })
        .collect();
    Ok(TriangleMesh::new(
        PointCloud::from_positions(positions),
        faces,
    ))
}

/// Writes binary STL (facet normals from the corners).
pub fn write_stl<W: Write>(w: &mut W, mesh: &TriangleMesh) -> io::Result<()> {
    let to_f32 = |p: Point| stl_io::Vector::new([p.x as f32, p.y as f32, p.z as f32]);
    let triangles = (0..mesh.faces.len()).map(|f| {
        let [a, b, c] = mesh.triangle(f);
        let n = mesh.face_area_vector(f);
        let n = if n.norm() > 0.0 { n.normalize() } else { n };
        stl_io::Triangle {
            normal: stl_io::Vector::new([n.x as f32, n.y as f32, n.z as f32]),
            vertices: [to_f32(a), to_f32(b), to_f32(c)],
        }
    });
    stl_io::write_stl(w, triangles)
}
