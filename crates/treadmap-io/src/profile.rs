//! Section thickness profiles (`section bake` output) and predicted outer curves (`section
//! apply` output), as CSV a spreadsheet, pandas or MATLAB read directly:
//!
//! ```text
//! # treadmap section profile
//! # spacing_mm = 1
//! # neutral_offset_mm = 0
//! # normals = chords
//! # origin = 12.5,-300
//! # origin_on_curve = 12.47,-300.2
//! # outer_side = right
//! # outer_on_loop_exterior = true
//! # inner_length_mm = 512.3
//! # s_range_mm = -256.1,256.2
//! s_mm,thickness_mm,x,y,nx,ny
//! -256,NaN,…
//! ```
//!
//! `thickness_mm` is `NaN` where the node's normal meets no outer segment (beyond the outer
//! curve's ends): marked, not invented. `dense_range_mm = FROM,TO` and `dense_spacing_mm` are
//! present when part of the curve was sampled more densely.

use crate::atomic::write_atomically;
use crate::columns::read_table;
use crate::error::{ReadError, ReadErrorKind, WriteError};
use std::collections::HashMap;
use std::io::{self, BufRead, BufReader, Write};
use std::path::Path;
use treadmap::section::{
    DenseRange, NodeSpacing, NormalMethod, Profile, ProfileMeta, ProfileNode, Side,
};

/// First comment line of a profile.
const PROFILE_TITLE: &str = "treadmap section profile";
/// Columns of a profile, in order.
const PROFILE_COLUMNS: [&str; 6] = ["s_mm", "thickness_mm", "x", "y", "nx", "ny"];
/// A profile's normals must be unit vectors to this.
const UNIT_NORMAL_TOLERANCE: f64 = 1e-6;

/// Writes a profile atomically.
pub fn write_profile(path: &Path, profile: &Profile) -> Result<(), WriteError> {
    write_atomically(path, |w| write_profile_to(w, profile))
}

fn pair(a: f64, b: f64) -> String {
    format!("{a},{b}")
}

pub fn write_profile_to<W: Write>(w: &mut W, profile: &Profile) -> io::Result<()> {
    let m = &profile.meta;
    writeln!(w, "# {PROFILE_TITLE}")?;
    writeln!(w, "# spacing_mm = {}", m.spacing.spacing)?;
    if let Some(d) = m.spacing.dense {
        writeln!(w, "# dense_range_mm = {}", pair(d.from_s, d.to_s))?;
        writeln!(w, "# dense_spacing_mm = {}", d.spacing)?;
    }
    writeln!(w, "# neutral_offset_mm = {}", m.neutral_offset)?;
    writeln!(w, "# normals = {}", m.normals.name())?;
    writeln!(w, "# origin = {}", pair(m.origin.x, m.origin.y))?;
    writeln!(
        w,
        "# origin_on_curve = {}",
        pair(m.origin_on_curve.x, m.origin_on_curve.y)
    )?;
    writeln!(w, "# outer_side = {}", m.outer_side.name())?;
    let exterior = match m.outer_on_loop_exterior {
        Some(true) => "true",
        Some(false) => "false",
        None => "unknown",
    };
    writeln!(w, "# outer_on_loop_exterior = {exterior}")?;
    writeln!(w, "# smoothing_mm = {}", m.smoothing)?;
    writeln!(w, "# inner_length_mm = {}", m.inner_length)?;
    writeln!(w, "# s_range_mm = {}", pair(m.s_from, m.s_to))?;
    writeln!(w, "{}", PROFILE_COLUMNS.join(","))?;
    for n in &profile.nodes {
        let thickness = if n.thickness.is_finite() {
            n.thickness.to_string()
        } else {
            "NaN".into()
        };
        writeln!(
            w,
            "{},{thickness},{},{},{},{}",
            n.s, n.inner.x, n.inner.y, n.normal.x, n.normal.y
        )?;
    }
    Ok(())
}

/// Reads a profile written by [`write_profile`].
pub fn read_profile(path: &Path) -> Result<Profile, ReadError> {
    (|| {
        let (file, _) = crate::open_input(path)?;
        let text = io::read_to_string(file)?;
        read_profile_from(BufReader::new(text.as_bytes()))
    })()
    .map_err(|k| k.at(path))
}

pub fn read_profile_from<R: BufRead>(reader: R) -> Result<Profile, ReadErrorKind> {
    let text = io::read_to_string(reader)?;
    let mut keys: HashMap<String, (usize, String)> = HashMap::new();
    let mut titled = false;
    for (i, line) in text.lines().enumerate() {
        let Some(comment) = line.trim().strip_prefix('#') else {
            continue;
        };
        let comment = comment.trim();
        if comment == PROFILE_TITLE {
            titled = true;
        } else if let Some((k, v)) = comment.split_once('=') {
            keys.insert(k.trim().to_string(), (i + 1, v.trim().to_string()));
        }
    }
    if !titled {
        return Err(ReadErrorKind::malformed(format!(
            "not a section profile (no `# {PROFILE_TITLE}` line); make one with `treadmap \
section bake`"
        )));
    }
    let header = Header { keys };
    let spacing = NodeSpacing {
        spacing: header.number("spacing_mm")?,
        dense: match header.keys.contains_key("dense_range_mm") {
            true => {
                let (from_s, to_s) = header.pair("dense_range_mm")?;
                Some(DenseRange {
                    from_s,
                    to_s,
                    spacing: header.number("dense_spacing_mm")?,
                })
            }
            false => None,
        },
    };
    let normals = match header.text("normals")? {
        "chords" => NormalMethod::AveragedChords,
        "spline" => NormalMethod::SplineTangent,
        other => return Err(header.bad("normals", format!("`{other}` (chords or spline)"))),
    };
    let outer_side = match header.text("outer_side")? {
        "left" => Side::Left,
        "right" => Side::Right,
        other => return Err(header.bad("outer_side", format!("`{other}` (left or right)"))),
    };
    let outer_on_loop_exterior = match header.text("outer_on_loop_exterior")? {
        "true" => Some(true),
        "false" => Some(false),
        "unknown" => None,
        other => {
            return Err(header.bad(
                "outer_on_loop_exterior",
                format!("`{other}` (true, false or unknown)"),
            ));
        }
    };
    let origin = header.pair("origin")?;
    let origin_on_curve = header.pair("origin_on_curve")?;
    let (s_from, s_to) = header.pair("s_range_mm")?;
    let meta = ProfileMeta {
        spacing,
        neutral_offset: header.number("neutral_offset_mm")?,
        normals,
        origin: nalgebra::Point2::new(origin.0, origin.1),
        origin_on_curve: nalgebra::Point2::new(origin_on_curve.0, origin_on_curve.1),
        outer_side,
        outer_on_loop_exterior,
        // Optional: profiles made before smoothing existed were not smoothed.
        smoothing: match header.keys.contains_key("smoothing_mm") {
            true => header.number("smoothing_mm")?,
            false => 0.0,
        },
        inner_length: header.number("inner_length_mm")?,
        s_from,
        s_to,
    };
    let nodes = read_nodes(&text)?;
    Ok(Profile { meta, nodes })
}

fn read_nodes(text: &str) -> Result<Vec<ProfileNode>, ReadErrorKind> {
    let table = read_table(BufReader::new(text.as_bytes()))?;
    let header = table.header.as_ref().ok_or_else(|| {
        ReadErrorKind::malformed(format!(
            "no column header; a profile's columns are {}",
            PROFILE_COLUMNS.join(",")
        ))
    })?;
    let mut column = [0usize; 6];
    for (slot, name) in column.iter_mut().zip(PROFILE_COLUMNS) {
        *slot = header.iter().position(|c| c == name).ok_or_else(|| {
            ReadErrorKind::line(
                table.header_line,
                format!(
                    "no `{name}` column; a profile's columns are {}",
                    PROFILE_COLUMNS.join(",")
                ),
            )
        })?;
    }
    let mut nodes: Vec<ProfileNode> = Vec::with_capacity(table.rows.len());
    for row in &table.rows {
        let mut v = [0.0; 6];
        for (k, name) in PROFILE_COLUMNS.iter().enumerate() {
            v[k] = row.number(column[k], name)?;
        }
        let [s, thickness, x, y, nx, ny] = v;
        let finite = [s, x, y, nx, ny].iter().all(|c| c.is_finite());
        if !finite || thickness.is_infinite() || thickness < 0.0 {
            return Err(ReadErrorKind::line(
                row.line,
                "non-finite value or negative thickness (only thickness_mm may be NaN, for a miss)",
            ));
        }
        if ((nx * nx + ny * ny).sqrt() - 1.0).abs() > UNIT_NORMAL_TOLERANCE {
            return Err(ReadErrorKind::line(
                row.line,
                "normal (nx, ny) is not a unit vector",
            ));
        }
        if nodes.last().is_some_and(|n| n.s >= s) {
            return Err(ReadErrorKind::line(
                row.line,
                "s_mm must increase from row to row",
            ));
        }
        nodes.push(ProfileNode {
            s,
            thickness,
            inner: nalgebra::Point2::new(x, y),
            normal: nalgebra::Vector2::new(nx, ny),
        });
    }
    if nodes.is_empty() {
        return Err(ReadErrorKind::malformed("the profile has no nodes"));
    }
    if !nodes.iter().any(|n| n.thickness.is_finite()) {
        return Err(ReadErrorKind::malformed(
            "every thickness is NaN: the profile has no data",
        ));
    }
    Ok(nodes)
}

/// The `# key = value` lines of a profile.
struct Header {
    keys: HashMap<String, (usize, String)>,
}

impl Header {
    fn text(&self, key: &str) -> Result<&str, ReadErrorKind> {
        self.keys.get(key).map(|(_, v)| v.as_str()).ok_or_else(|| {
            ReadErrorKind::malformed(format!(
                "no `# {key} = …` line; was this profile written by `treadmap section bake`?"
            ))
        })
    }

    fn bad(&self, key: &str, what: String) -> ReadErrorKind {
        let line = self.keys.get(key).map_or(0, |(l, _)| *l);
        ReadErrorKind::line(line, format!("{key}: {what}"))
    }

    fn number(&self, key: &str) -> Result<f64, ReadErrorKind> {
        let text = self.text(key)?;
        text.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| self.bad(key, format!("`{text}` is not a number")))
    }

    fn pair(&self, key: &str) -> Result<(f64, f64), ReadErrorKind> {
        let text = self.text(key)?;
        let parsed = text.split_once(',').and_then(|(a, b)| {
            let (a, b) = (a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?);
            (a.is_finite() && b.is_finite()).then_some((a, b))
        });
        parsed.ok_or_else(|| self.bad(key, format!("`{text}` is not two numbers `A,B`")))
    }
}

/// Writes a predicted outer curve: `s_mm,x,y` (mm), one row per predicted node.
pub fn write_prediction(
    path: &Path,
    points: &[(f64, nalgebra::Point2<f64>)],
) -> Result<(), WriteError> {
    write_atomically(path, |w| {
        writeln!(w, "s_mm,x,y")?;
        for (s, p) in points {
            writeln!(w, "{s},{},{}", p.x, p.y)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point2, Vector2};

    fn profile() -> Profile {
        Profile {
            meta: ProfileMeta {
                spacing: NodeSpacing {
                    spacing: 1.0,
                    dense: Some(DenseRange {
                        from_s: -3.5,
                        to_s: 2.25,
                        spacing: 0.25,
                    }),
                },
                neutral_offset: 4.5,
                normals: NormalMethod::AveragedChords,
                origin: Point2::new(10.0, -0.1),
                origin_on_curve: Point2::new(10.0, 0.1),
                outer_side: Side::Right,
                outer_on_loop_exterior: Some(true),
                smoothing: 2.5,
                inner_length: 123.456_789_012_345,
                s_from: -60.1,
                s_to: 63.356_789,
            },
            nodes: vec![
                ProfileNode {
                    s: -1.0,
                    thickness: f64::NAN,
                    inner: Point2::new(0.1, 0.2),
                    normal: Vector2::new(0.6, 0.8),
                },
                ProfileNode {
                    s: 0.0,
                    thickness: 12.345_678_901_234_5,
                    inner: Point2::new(1.0 / 3.0, 0.2),
                    normal: Vector2::new(0.0, -1.0),
                },
            ],
        }
    }

    #[test]
    fn round_trip_keeps_every_digit_and_the_misses() {
        let mut bytes = Vec::new();
        write_profile_to(&mut bytes, &profile()).unwrap();
        let back = read_profile_from(bytes.as_slice()).unwrap();
        let original = profile();
        assert_eq!(back.meta, original.meta);
        assert!(back.nodes[0].thickness.is_nan());
        assert_eq!(back.nodes[1], original.nodes[1]);
    }

    #[test]
    fn broken_profiles_say_what_is_wrong() {
        let mut bytes = Vec::new();
        write_profile_to(&mut bytes, &profile()).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        let cases = [
            (text.replace("# outer_side = right\n", ""), "outer_side"),
            (
                text.replace("treadmap section profile", "something"),
                "not a section profile",
            ),
            (text.replace("0,-1\n", "0,-2\n"), "unit vector"),
            (text.replace("\n0,12", "\n-2,12"), "increase"),
            (text.replace("s_mm,", "q_mm,"), "no `s_mm` column"),
        ];
        for (broken, needle) in cases {
            let err = read_profile_from(broken.as_bytes())
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "`{err}` should mention `{needle}`");
        }
    }
}
