//! Wavefront OBJ: `v` (with optional per-vertex colour), `vn` and `f` records; texture
//! coordinates, groups and materials are not geometry and are skipped.
//!
//! Our own rather than `tobj`: tobj re-indexes vertices per group in first-use order and drops
//! vertices no face uses, so a point cloud or a vertex-ordered scan would not survive a round
//! trip, and its errors carry no line numbers.

use crate::error::ReadErrorKind;
use std::io::{self, BufRead, Write};
use treadmap::{Point, PointCloud, ScalarField, ScalarType, TriangleMesh, Vector};

const COLOUR_FIELDS: [&str; 3] = ["red", "green", "blue"];

#[derive(Debug)]
pub struct ObjFile {
    pub mesh: TriangleMesh,
    pub polygons_triangulated: usize,
    pub degenerate_faces: usize,
    /// Record types that were present and skipped (`vt`, `g`, `usemtl`, …).
    pub ignored: Vec<String>,
}

fn parse_f64(token: &str, line: usize) -> Result<f64, ReadErrorKind> {
    fast_float2::parse::<f64, _>(token)
        .map_err(|_| ReadErrorKind::line(line, format!("`{token}` is not a number")))
}

/// Resolves a 1-based (or negative, relative) OBJ index against `count` items so far.
fn resolve_index(
    token: &str,
    count: usize,
    line: usize,
    what: &str,
) -> Result<usize, ReadErrorKind> {
    let raw: i64 = token
        .parse()
        .map_err(|_| ReadErrorKind::line(line, format!("`{token}` is not a {what} index")))?;
    let resolved = if raw > 0 {
        raw - 1
    } else if raw < 0 {
        count as i64 + raw
    } else {
        -1
    };
    if resolved < 0 || resolved as usize >= count {
        return Err(ReadErrorKind::line(
            line,
            format!("{what} index {raw} refers to no {what} ({count} defined so far)"),
        ));
    }
    Ok(resolved as usize)
}

/// Reads an OBJ file. Non-finite coordinates are read as they are ([`crate::read_scan`]
/// refuses them).
pub fn read_obj<R: BufRead>(mut reader: R) -> Result<ObjFile, ReadErrorKind> {
    let mut positions = Vec::new();
    let mut colours: Vec<[f64; 3]> = Vec::new();
    let mut file_normals: Vec<Vector> = Vec::new();
    let mut corner_normals: Vec<(usize, usize)> = Vec::new();
    let mut faces = Vec::new();
    let mut polygons_triangulated = 0;
    let mut degenerate_faces = 0;
    let mut ignored: Vec<String> = Vec::new();
    let mut corners = Vec::with_capacity(8);
    let mut line = String::new();
    let mut line_no = 0;
    loop {
        line.clear();
        if reader.read_line(&mut line)? == 0 {
            break;
        }
        line_no += 1;
        let content = line.split('#').next().unwrap_or("");
        let mut words = content.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        match keyword {
            "v" => {
                let values = words
                    .map(|t| parse_f64(t, line_no))
                    .collect::<Result<Vec<_>, _>>()?;
                match values.len() {
                    3 | 4 => {}
                    6 | 7 => {
                        let c = &values[3..6];
                        // Colours are 0–1 floats by convention; some tools write 0–255.
                        let scale = if c.iter().any(|&v| v > 1.0) {
                            1.0
                        } else {
                            255.0
                        };
                        if colours.len() < positions.len() {
                            colours.resize(positions.len(), [0.0; 3]);
                        }
                        colours.push([
                            (c[0] * scale).round(),
                            (c[1] * scale).round(),
                            (c[2] * scale).round(),
                        ]);
                    }
                    n => {
                        return Err(ReadErrorKind::line(
                            line_no,
                            format!("vertex has {n} values; expected x y z [w] or x y z r g b"),
                        ));
                    }
                }
                positions.push(Point::new(values[0], values[1], values[2]));
            }
            "vn" => {
                let values = words
                    .map(|t| parse_f64(t, line_no))
                    .collect::<Result<Vec<_>, _>>()?;
                if values.len() != 3 {
                    return Err(ReadErrorKind::line(line_no, "normal needs 3 values"));
                }
                file_normals.push(Vector::new(values[0], values[1], values[2]));
            }
            "f" => {
                corners.clear();
                for corner in words {
                    let mut parts = corner.split('/');
                    let v = resolve_index(
                        parts.next().unwrap_or(""),
                        positions.len(),
                        line_no,
                        "vertex",
                    )?;
                    let _texture = parts.next();
                    if let Some(n) = parts.next().filter(|n| !n.is_empty()) {
                        let n = resolve_index(n, file_normals.len(), line_no, "normal")?;
                        corner_normals.push((v, n));
                    }
                    corners.push(v as u32);
                }
                if corners.len() < 3 {
                    degenerate_faces += 1;
                    continue;
                }
                if corners.len() > 3 {
                    polygons_triangulated += 1;
                }
                for k in 1..corners.len() - 1 {
                    faces.push([corners[0], corners[k], corners[k + 1]]);
                }
            }
            other => {
                let name = match other {
                    "vt" => "texture coordinates (vt)",
                    "g" | "o" => "groups (g, o)",
                    "s" => "smoothing groups (s)",
                    "usemtl" | "mtllib" => "materials",
                    "l" | "p" => "lines and points (l, p)",
                    _ => "unknown records",
                };
                if !ignored.iter().any(|i| i == name) {
                    ignored.push(name.to_string());
                }
            }
        }
    }
    let mut cloud = PointCloud::from_positions(positions);
    if !corner_normals.is_empty() {
        let mut normals = vec![Vector::zeros(); cloud.len()];
        for (v, n) in corner_normals {
            normals[v] = file_normals[n];
        }
        cloud.normals = Some(normals);
    } else if !file_normals.is_empty() && file_normals.len() == cloud.len() {
        cloud.normals = Some(file_normals);
    }
    if !colours.is_empty() {
        colours.resize(cloud.len(), [0.0; 3]);
        for (c, name) in COLOUR_FIELDS.iter().enumerate() {
            let values = colours.iter().map(|rgb| rgb[c]).collect();
            cloud.set_field(ScalarField::new(*name, ScalarType::U8, values));
        }
    }
    Ok(ObjFile {
        mesh: TriangleMesh::new(cloud, faces),
        polygons_triangulated,
        degenerate_faces,
        ignored,
    })
}

/// Writes OBJ; returns the names of fields OBJ cannot hold (all but red, green, blue).
pub fn write_obj<W: Write>(
    w: &mut W,
    mesh: &TriangleMesh,
    comments: &[String],
) -> io::Result<Vec<String>> {
    let cloud = &mesh.vertices;
    for c in comments {
        writeln!(w, "# {}", c.replace(['\n', '\r'], " "))?;
    }
    let colour: Option<Vec<&ScalarField>> = COLOUR_FIELDS.iter().map(|n| cloud.field(n)).collect();
    for (i, p) in cloud.positions.iter().enumerate() {
        write!(w, "v {} {} {}", p.x, p.y, p.z)?;
        if let Some(rgb) = &colour {
            write!(
                w,
                " {} {} {}",
                rgb[0].values[i] / 255.0,
                rgb[1].values[i] / 255.0,
                rgb[2].values[i] / 255.0
            )?;
        }
        writeln!(w)?;
    }
    if let Some(normals) = &cloud.normals {
        for n in normals {
            writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
        }
    }
    for [a, b, c] in &mesh.faces {
        let (a, b, c) = (a + 1, b + 1, c + 1);
        if cloud.normals.is_some() {
            writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
        } else {
            writeln!(w, "f {a} {b} {c}")?;
        }
    }
    Ok(cloud
        .fields
        .iter()
        .filter(|f| colour.is_none() || !COLOUR_FIELDS.contains(&f.name.as_str()))
        .map(|f| f.name.clone())
        .collect())
}
