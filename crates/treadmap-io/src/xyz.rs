//! Point clouds as text columns (.xyz, .csv, .txt): x y z first (or by header name), then
//! optional nx ny nz, then any other columns as scalar fields.

use crate::NonFinitePoints;
use crate::columns::{Row, read_table};
use crate::error::ReadErrorKind;
use crate::ply::write_number;
use std::io::{self, BufRead, Write};
use treadmap::{Point, PointCloud, ScalarField, ScalarType, Vector, is_finite_point};

const COLOUR_NAMES: [&str; 4] = ["red", "green", "blue", "alpha"];

/// Reads a cloud; a point with a NaN or infinite coordinate is refused by the line it is on,
/// or kept (`non_finite`).
pub fn read_xyz<R: BufRead>(
    reader: R,
    non_finite: NonFinitePoints,
) -> Result<PointCloud, ReadErrorKind> {
    let table = read_table(reader)?;
    let width = table
        .header
        .as_ref()
        .map(|h| h.len())
        .or_else(|| table.rows.first().map(|r| r.cells.len()))
        .unwrap_or(0);
    let names: Vec<String> = match &table.header {
        Some(h) => h.clone(),
        None => (0..width)
            .map(|i| match i {
                0 => "x".into(),
                1 => "y".into(),
                2 => "z".into(),
                _ => format!("scalar_{}", i - 2),
            })
            .collect(),
    };
    let find = |n: &str| names.iter().position(|h| h == n);
    let (x, y, z) = match (find("x"), find("y"), find("z")) {
        (Some(x), Some(y), Some(z)) => (x, y, z),
        _ if width >= 3 && table.header.is_none() => (0, 1, 2),
        _ => {
            return Err(ReadErrorKind::line(
                table.header_line.max(1),
                "needs x, y and z columns (a header naming them, or the first three columns)",
            ));
        }
    };
    let normals = match (find("nx"), find("ny"), find("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let used: Vec<usize> = [x, y, z]
        .into_iter()
        .chain(normals.into_iter().flatten())
        .collect();
    let field_columns: Vec<usize> = (0..width).filter(|c| !used.contains(c)).collect();

    let mut positions = Vec::with_capacity(table.rows.len());
    let mut normal_values = normals.map(|_| Vec::with_capacity(table.rows.len()));
    let mut field_values: Vec<Vec<f64>> =
        vec![Vec::with_capacity(table.rows.len()); field_columns.len()];
    for row in &table.rows {
        if row.cells.len() != width {
            return Err(ReadErrorKind::line(
                row.line,
                format!(
                    "has {} columns where the first row has {width}",
                    row.cells.len()
                ),
            ));
        }
        let p = point(row, [x, y, z], ["x", "y", "z"])?;
        if non_finite == NonFinitePoints::Refuse && !is_finite_point(&p) {
            return Err(ReadErrorKind::line(
                row.line,
                "non-finite coordinate (NaN or infinity)",
            ));
        }
        positions.push(p);
        if let (Some(cols), Some(values)) = (normals, normal_values.as_mut()) {
            values.push(point(row, cols, ["nx", "ny", "nz"])?.coords);
        }
        for (values, &c) in field_values.iter_mut().zip(&field_columns) {
            values.push(row.number(c, &names[c])?);
        }
    }
    let mut cloud = PointCloud::from_positions(positions);
    cloud.normals = normal_values.map(|v: Vec<Vector>| v);
    for (values, &c) in field_values.into_iter().zip(&field_columns) {
        let name = names[c].clone();
        let integral = values.iter().all(|v| v.fract() == 0.0);
        let scalar_type = if integral
            && COLOUR_NAMES.contains(&name.as_str())
            && values.iter().all(|v| (0.0..=255.0).contains(v))
        {
            ScalarType::U8
        } else if integral && values.iter().all(|v| v.abs() <= i32::MAX as f64) {
            ScalarType::I32
        } else {
            ScalarType::F64
        };
        cloud.set_field(ScalarField::new(name, scalar_type, values));
    }
    Ok(cloud)
}

fn point(row: &Row, cols: [usize; 3], names: [&str; 3]) -> Result<Point, ReadErrorKind> {
    Ok(Point::new(
        row.number(cols[0], names[0])?,
        row.number(cols[1], names[1])?,
        row.number(cols[2], names[2])?,
    ))
}

/// Writes columns with a header row; `.csv` comma separated, `.xyz`/`.txt` space separated
/// with a CloudCompare-style `//` header.
pub fn write_xyz<W: Write>(w: &mut W, cloud: &PointCloud, comma: bool) -> io::Result<()> {
    let sep: &[u8] = if comma { b"," } else { b" " };
    let mut names: Vec<&str> = vec!["x", "y", "z"];
    if cloud.normals.is_some() {
        names.extend(["nx", "ny", "nz"]);
    }
    names.extend(cloud.fields.iter().map(|f| f.name.as_str()));
    if !comma {
        w.write_all(b"//")?;
    }
    w.write_all(names.join(if comma { "," } else { " " }).as_bytes())?;
    w.write_all(b"\n")?;
    for i in 0..cloud.len() {
        let p = cloud.positions[i];
        write!(w, "{}", p.x)?;
        for v in [p.y, p.z] {
            w.write_all(sep)?;
            write!(w, "{v}")?;
        }
        if let Some(normals) = &cloud.normals {
            for v in normals[i].iter() {
                w.write_all(sep)?;
                write!(w, "{v}")?;
            }
        }
        for f in &cloud.fields {
            w.write_all(sep)?;
            // Text columns carry no type, so floats are written at full precision.
            let ty = if f.scalar_type.is_integer() {
                f.scalar_type
            } else {
                ScalarType::F64
            };
            write_number(w, ty, f.values[i])?;
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}
