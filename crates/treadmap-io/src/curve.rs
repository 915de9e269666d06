//! Cross-section curves: two columns `x,y` (mm), header optional.

use crate::columns::read_table;
use crate::error::ReadErrorKind;
use nalgebra::Point2;
use std::io::{self, BufRead, Write};
use treadmap::Curve2;

pub fn read_curve<R: BufRead>(reader: R) -> Result<Curve2, ReadErrorKind> {
    let table = read_table(reader)?;
    let (x, y) = match &table.header {
        Some(h) => match (
            h.iter().position(|c| c == "x"),
            h.iter().position(|c| c == "y"),
        ) {
            (Some(x), Some(y)) => (x, y),
            _ => (0, 1),
        },
        None => (0, 1),
    };
    let mut points = Vec::with_capacity(table.rows.len());
    for row in &table.rows {
        let p = Point2::new(row.number(x, "x")?, row.number(y, "y")?);
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(ReadErrorKind::line(
                row.line,
                "non-finite coordinate (NaN or infinity)",
            ));
        }
        points.push(p);
    }
    if points.is_empty() {
        return Err(ReadErrorKind::malformed("no curve points in the file"));
    }
    Ok(Curve2::new(points))
}

pub fn write_curve<W: Write>(w: &mut W, curve: &Curve2) -> io::Result<()> {
    writeln!(w, "x,y")?;
    for p in &curve.points {
        writeln!(w, "{},{}", p.x, p.y)?;
    }
    Ok(())
}
