//! A list of camera frames for `treadmap apply --frames`: a CSV table with the columns
//! `inner` (the frame's cloud) and `tags` (the tags seen in it), optionally `name` (the
//! estimate's file stem; default: the cloud's file stem) and `obstacle` (what the frame
//! stands on: a mesh file, or a plane as the four numbers A B C D separated by spaces; an
//! empty cell: none, or `--obstacle`'s). Paths are relative to the list's folder. A table is what MATLAB's `writetable` and pandas' `to_csv` write.

use crate::columns::read_table;
use crate::error::ReadErrorKind;
use std::collections::HashMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// What `apply --frames` writes each estimate as.
const ESTIMATE_EXTENSION: &str = ".ply";

/// One frame of the list.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameEntry {
    /// The estimate's file stem (unique in the list).
    pub name: String,
    pub inner: PathBuf,
    pub tags: PathBuf,
    /// What the frame stands on, when the list says.
    pub obstacle: Option<FrameObstacle>,
    /// Line of the list the frame is on, for messages.
    pub line: usize,
}

/// A frame's obstacle cell.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameObstacle {
    /// `A·x + B·y + C·z + D = 0` in the frame's measurement frame.
    Plane([f64; 4]),
    /// A mesh file.
    Mesh(PathBuf),
}

impl FrameObstacle {
    /// Four numbers separated by spaces are a plane; anything else is a file relative to
    /// `folder`.
    fn parse(cell: &str, folder: &Path) -> FrameObstacle {
        let numbers: Option<Vec<f64>> = cell
            .split(char::is_whitespace)
            .filter(|v| !v.is_empty())
            .map(|v| v.parse::<f64>().ok())
            .collect();
        match numbers.as_deref() {
            Some(&[a, b, c, d]) => FrameObstacle::Plane([a, b, c, d]),
            _ => FrameObstacle::Mesh(folder.join(cell)),
        }
    }
}

/// Reads a frame list; relative paths are taken from `folder`.
pub fn read_frame_list<R: BufRead>(
    reader: R,
    folder: &Path,
) -> Result<Vec<FrameEntry>, ReadErrorKind> {
    let table = read_table(reader)?;
    let Some(header) = &table.header else {
        return Err(ReadErrorKind::malformed(
            "a frame list needs a header naming its columns inner and tags (and optionally name)",
        ));
    };
    let find = |n: &str| header.iter().position(|c| c == n);
    let (Some(inner), Some(tags)) = (find("inner"), find("tags")) else {
        return Err(ReadErrorKind::line(
            table.header_line,
            "the header must name the columns inner and tags (and optionally name)",
        ));
    };
    let name = find("name");
    let obstacle = find("obstacle");
    if table.rows.is_empty() {
        return Err(ReadErrorKind::malformed("no frames in the list"));
    }
    let mut frames = Vec::with_capacity(table.rows.len());
    let mut first_line: HashMap<String, usize> = HashMap::new();
    for row in &table.rows {
        let cell = |column: usize, what: &str| -> Result<&str, ReadErrorKind> {
            match row.cells.get(column).map(|c| c.trim_matches('"')) {
                Some(c) if !c.is_empty() => Ok(c),
                _ => Err(ReadErrorKind::line(row.line, format!("has no {what}"))),
            }
        };
        let inner_path = folder.join(cell(inner, "inner cloud")?);
        let tags_path = folder.join(cell(tags, "tags file")?);
        let stem = match name {
            // A name given with the estimate's extension is the file's whole name.
            Some(column) => {
                let given = cell(column, "name")?;
                match given.len().checked_sub(ESTIMATE_EXTENSION.len()) {
                    Some(cut)
                        if given.is_char_boundary(cut)
                            && given[cut..].eq_ignore_ascii_case(ESTIMATE_EXTENSION) =>
                    {
                        given[..cut].to_string()
                    }
                    _ => given.to_string(),
                }
            }
            None => inner_path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        };
        if stem.is_empty()
            || stem.starts_with('.')
            || stem.contains(['/', '\\'])
            || stem == "frames"
        {
            return Err(ReadErrorKind::line(
                row.line,
                format!("`{stem}` cannot name an estimate file (give a name column)"),
            ));
        }
        if let Some(first) = first_line.insert(stem.clone(), row.line) {
            return Err(ReadErrorKind::line(
                row.line,
                format!(
                    "the estimate name `{stem}` is also line {first}'s (give a name column with unique names)"
                ),
            ));
        }
        let obstacle = obstacle
            .and_then(|column| row.cells.get(column))
            .map(|c| c.trim_matches('"').trim())
            .filter(|c| !c.is_empty())
            .map(|c| FrameObstacle::parse(c, folder));
        frames.push(FrameEntry {
            name: stem,
            inner: inner_path,
            tags: tags_path,
            obstacle,
            line: row.line,
        });
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<FrameEntry>, ReadErrorKind> {
        read_frame_list(text.as_bytes(), Path::new("rig"))
    }

    #[test]
    fn a_name_with_the_estimates_extension_is_not_given_it_twice() {
        let frames = read("inner,tags,name\na.ply,a.csv,first.ply\nb.ply,b.csv,second.PLY\nc.ply,c.csv,third.v2\n")
            .unwrap();
        let names: Vec<&str> = frames.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["first", "second", "third.v2"]);
        // `x.ply` and `x` are the same estimate file.
        let twice = read("inner,tags,name\na.ply,a.csv,x.ply\nb.ply,b.csv,x\n").unwrap_err();
        assert!(twice.to_string().contains("`x`"), "{twice}");
    }

    #[test]
    fn reads_paths_relative_to_the_list_and_names_from_the_clouds() {
        let frames =
            read("# two frames\ninner,tags\nf1/inner.ply,f1/tags.csv\nb.xyz,b.csv\n").unwrap();
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].inner, Path::new("rig/f1/inner.ply"));
        assert_eq!(frames[0].tags, Path::new("rig/f1/tags.csv"));
        assert_eq!(frames[0].name, "inner");
        assert_eq!(frames[1].name, "b");
        assert_eq!(frames[1].line, 4);
    }

    #[test]
    fn a_name_column_names_the_estimates() {
        let frames =
            read("tags,name,inner\nt1.csv,frame_001,c.ply\nt2.csv,frame_002,c2.ply\n").unwrap();
        assert_eq!(frames[0].name, "frame_001");
        assert_eq!(frames[1].inner, Path::new("rig/c2.ply"));
    }

    #[test]
    fn an_obstacle_column_gives_each_frame_a_plane_or_a_mesh() {
        let frames = read(
            "inner,tags,obstacle\na.ply,a.csv,0 1 0 -400.5\nb.ply,b.csv,cleat.stl\nc.ply,c.csv,\n",
        )
        .unwrap();
        assert_eq!(
            frames[0].obstacle,
            Some(FrameObstacle::Plane([0.0, 1.0, 0.0, -400.5]))
        );
        assert_eq!(
            frames[1].obstacle,
            Some(FrameObstacle::Mesh(PathBuf::from("rig/cleat.stl")))
        );
        assert_eq!(frames[2].obstacle, None);
    }

    #[test]
    fn bad_lists_are_refused_with_the_line() {
        let message = |text: &str| read(text).unwrap_err().to_string();
        // Without a header the first frame is read as one, and it names no column.
        assert!(message("a.ply,a.csv\n").contains("must name the columns"));
        assert!(message("1,2\n").contains("needs a header"));
        assert!(message("cloud,tags\na.ply,a.csv\n").contains("must name the columns"));
        assert!(message("inner,tags\n").contains("no frames"));
        let clash = message("inner,tags\nf1/inner.ply,a.csv\nf2/inner.ply,b.csv\n");
        assert!(
            clash.contains("line 3") && clash.contains("`inner`"),
            "{clash}"
        );
        assert!(message("inner,tags\na.ply\n").contains("has no tags file"));
        assert!(message("inner,tags,name\na.ply,a.csv,frames\n").contains("cannot name"));
    }
}
