//! Delimited text tables: XYZ/CSV/TXT clouds, tag lists and cross-section curves share the
//! same lexing (comma, semicolon, tab or space separated; optional header row; `#` comments).

use crate::error::ReadErrorKind;
use std::io::BufRead;

/// A table read from a text file: optional header names and numeric rows with line numbers.
pub(crate) struct Table {
    pub header: Option<Vec<String>>,
    /// Header line number, for error messages.
    pub header_line: usize,
    pub rows: Vec<Row>,
}

pub(crate) struct Row {
    pub line: usize,
    pub cells: Vec<String>,
}

fn is_comment(line: &str) -> bool {
    line.starts_with('#')
}

fn split_cells(line: &str) -> Vec<String> {
    let separators: &[char] = if line.contains(',') {
        &[',']
    } else if line.contains(';') {
        &[';']
    } else if line.contains('\t') {
        &['\t']
    } else {
        &[' ']
    };
    line.split(separators)
        .map(|c| c.trim())
        .filter(|c| !c.is_empty() || separators != [' '])
        .map(str::to_string)
        .collect()
}

pub(crate) fn is_number(cell: &str) -> bool {
    fast_float2::parse::<f64, _>(cell).is_ok()
}

/// Reads the table. The first non-comment row is a header when any cell is not a number.
/// A CloudCompare-style `//X,Y,Z` first line is a header too.
pub(crate) fn read_table<R: BufRead>(reader: R) -> Result<Table, ReadErrorKind> {
    let mut header = None;
    let mut header_line = 0;
    let mut rows = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let line_no = i + 1;
        let line = line?;
        let text = line.trim().trim_start_matches('\u{feff}');
        if text.is_empty() {
            continue;
        }
        let cc_header = text.strip_prefix("//");
        if cc_header.is_none() && is_comment(text) {
            continue;
        }
        let cells = split_cells(cc_header.unwrap_or(text));
        if header.is_none()
            && rows.is_empty()
            && (cc_header.is_some() || !cells.iter().all(|c| is_number(c)))
        {
            header = Some(cells.iter().map(|c| c.to_lowercase()).collect());
            header_line = line_no;
            continue;
        }
        rows.push(Row {
            line: line_no,
            cells,
        });
    }
    Ok(Table {
        header,
        header_line,
        rows,
    })
}

impl Row {
    pub fn number(&self, column: usize, what: &str) -> Result<f64, ReadErrorKind> {
        let cell = self.cells.get(column).ok_or_else(|| {
            ReadErrorKind::line(
                self.line,
                format!(
                    "has {} columns, {what} is column {}",
                    self.cells.len(),
                    column + 1
                ),
            )
        })?;
        fast_float2::parse::<f64, _>(cell.as_str())
            .map_err(|_| ReadErrorKind::line(self.line, format!("{what} `{cell}` is not a number")))
    }
}
