//! Tag lists: CSV with a header naming `id,x,y,z` (any order; optional `nx,ny,nz`; other
//! columns ignored; `#` comments and blank lines skipped). Without a header the first four
//! columns are id, x, y, z.

use crate::columns::read_table;
use crate::error::ReadErrorKind;
use std::io::{self, BufRead, Write};
use treadmap::{Point, Tag, TagSet, Vector};

pub fn read_tags<R: BufRead>(reader: R) -> Result<TagSet, ReadErrorKind> {
    let table = read_table(reader)?;
    let find = |n: &str| {
        table
            .header
            .as_ref()
            .and_then(|h| h.iter().position(|c| c == n))
    };
    let columns = match &table.header {
        Some(_) => match (find("id"), find("x"), find("y"), find("z")) {
            (Some(i), Some(x), Some(y), Some(z)) => [i, x, y, z],
            _ => {
                return Err(ReadErrorKind::line(
                    table.header_line,
                    "tag header must name the columns id, x, y and z",
                ));
            }
        },
        None => [0, 1, 2, 3],
    };
    let normal_columns = match (find("nx"), find("ny"), find("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    if table.rows.is_empty() {
        return Err(ReadErrorKind::malformed("no tags in the file"));
    }
    let mut tags = Vec::with_capacity(table.rows.len());
    let mut first_line = std::collections::HashMap::new();
    for row in &table.rows {
        let id_text = row.cells.get(columns[0]).map(String::as_str).unwrap_or("");
        let id: u32 = id_text.parse().map_err(|_| {
            ReadErrorKind::line(
                row.line,
                format!("tag id `{id_text}` is not a whole number ≥ 0"),
            )
        })?;
        if let Some(earlier) = first_line.insert(id, row.line) {
            return Err(ReadErrorKind::line(
                row.line,
                format!("tag id {id} is listed again (first on line {earlier})"),
            ));
        }
        let centre = Point::new(
            row.number(columns[1], "x")?,
            row.number(columns[2], "y")?,
            row.number(columns[3], "z")?,
        );
        if !(centre.x.is_finite() && centre.y.is_finite() && centre.z.is_finite()) {
            return Err(ReadErrorKind::line(
                row.line,
                format!("tag {id} has a non-finite coordinate"),
            ));
        }
        let normal = match normal_columns {
            Some([a, b, c]) => Some(Vector::new(
                row.number(a, "nx")?,
                row.number(b, "ny")?,
                row.number(c, "nz")?,
            )),
            None => None,
        };
        tags.push(Tag { id, centre, normal });
    }
    Ok(TagSet::new(tags)?)
}

pub fn write_tags<W: Write>(w: &mut W, tags: &TagSet) -> io::Result<()> {
    let with_normals = tags.iter().all(|t| t.normal.is_some()) && !tags.is_empty();
    if with_normals {
        writeln!(w, "id,x,y,z,nx,ny,nz")?;
    } else {
        writeln!(w, "id,x,y,z")?;
    }
    for t in tags.iter() {
        write!(w, "{},{},{},{}", t.id, t.centre.x, t.centre.y, t.centre.z)?;
        if let (true, Some(n)) = (with_normals, t.normal) {
            write!(w, ",{},{},{}", n.x, n.y, n.z)?;
        }
        writeln!(w)?;
    }
    Ok(())
}
