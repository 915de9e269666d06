//! PLY header: format line, comments, `obj_info`, elements and their properties.

use crate::error::ReadErrorKind;
use treadmap::ScalarType;

/// A header longer than this is not a PLY header (guards against reading a huge binary file
/// line by line looking for `end_header`).
const MAX_HEADER_BYTES: usize = 1 << 20;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum PlyEncoding {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

impl PlyEncoding {
    pub fn header_name(self) -> &'static str {
        match self {
            PlyEncoding::Ascii => "ascii",
            PlyEncoding::BinaryLittleEndian => "binary_little_endian",
            PlyEncoding::BinaryBigEndian => "binary_big_endian",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum PropertyKind {
    Scalar(ScalarType),
    List { count: ScalarType, item: ScalarType },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Property {
    pub name: String,
    pub kind: PropertyKind,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    pub name: String,
    pub count: usize,
    pub properties: Vec<Property>,
}

impl Element {
    /// Bytes per record when no property is a list.
    pub fn fixed_stride(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p.kind {
                PropertyKind::Scalar(t) => Some(t.size()),
                PropertyKind::List { .. } => None,
            })
            .sum()
    }

    pub fn property_index(&self, name: &str) -> Option<usize> {
        self.properties.iter().position(|p| p.name == name)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub encoding: PlyEncoding,
    pub comments: Vec<String>,
    pub obj_info: Vec<String>,
    pub elements: Vec<Element>,
    /// Lines in the header, so ASCII errors can give file line numbers.
    pub line_count: usize,
}

impl Header {
    pub fn element(&self, name: &str) -> Option<&Element> {
        self.elements.iter().find(|e| e.name == name)
    }
}

pub fn parse_scalar_type(name: &str) -> Option<ScalarType> {
    Some(match name {
        "char" | "int8" => ScalarType::I8,
        "uchar" | "uint8" => ScalarType::U8,
        "short" | "int16" => ScalarType::I16,
        "ushort" | "uint16" => ScalarType::U16,
        "int" | "int32" => ScalarType::I32,
        "uint" | "uint32" => ScalarType::U32,
        "float" | "float32" => ScalarType::F32,
        "double" | "float64" => ScalarType::F64,
        _ => return None,
    })
}

pub fn scalar_type_name(t: ScalarType) -> &'static str {
    match t {
        ScalarType::I8 => "char",
        ScalarType::U8 => "uchar",
        ScalarType::I16 => "short",
        ScalarType::U16 => "ushort",
        ScalarType::I32 => "int",
        ScalarType::U32 => "uint",
        ScalarType::F32 => "float",
        ScalarType::F64 => "double",
    }
}

/// Splits a PLY header off the front of `bytes`: the header and the offset of the body.
/// `Ok(None)` when `end_header` has not been seen yet (read more and call again).
pub fn split_header(bytes: &[u8]) -> Result<Option<(Header, usize)>, ReadErrorKind> {
    if bytes.len() >= 3 && &bytes[..3] != b"ply" {
        return Err(ReadErrorKind::malformed(
            "does not start with `ply`: not a PLY file",
        ));
    }
    let mut offset = 0;
    let mut lines = Vec::new();
    loop {
        let Some(nl) = bytes[offset..].iter().position(|&b| b == b'\n') else {
            if bytes.len() > MAX_HEADER_BYTES {
                return Err(ReadErrorKind::malformed(
                    "no `end_header` in the first megabyte: not a PLY file",
                ));
            }
            return Ok(None);
        };
        let line = &bytes[offset..offset + nl];
        offset += nl + 1;
        let line = std::str::from_utf8(line)
            .map_err(|_| ReadErrorKind::line(lines.len() + 1, "header is not text"))?
            .trim_end_matches('\r');
        let done = line.trim() == "end_header";
        lines.push(line.to_string());
        if done {
            return parse_header(&lines).map(|h| Some((h, offset)));
        }
    }
}

fn parse_header(lines: &[String]) -> Result<Header, ReadErrorKind> {
    if lines.first().map(|l| l.trim()) != Some("ply") {
        return Err(ReadErrorKind::malformed(
            "does not start with `ply`: not a PLY file",
        ));
    }
    let mut encoding = None;
    let mut comments = Vec::new();
    let mut obj_info = Vec::new();
    let mut elements: Vec<Element> = Vec::new();
    for (i, raw) in lines.iter().enumerate().skip(1) {
        let line_no = i + 1;
        let err = |m: String| ReadErrorKind::line(line_no, m);
        let mut words = raw.split_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        match keyword {
            "format" => {
                let kind = words.next().unwrap_or("");
                encoding = Some(match kind {
                    "ascii" => PlyEncoding::Ascii,
                    "binary_little_endian" => PlyEncoding::BinaryLittleEndian,
                    "binary_big_endian" => PlyEncoding::BinaryBigEndian,
                    other => return Err(err(format!("unknown PLY format `{other}`"))),
                });
            }
            "comment" => comments.push(rest_after_keyword(raw, "comment")),
            "obj_info" => obj_info.push(rest_after_keyword(raw, "obj_info")),
            "element" => {
                let name = words
                    .next()
                    .ok_or_else(|| err("element without a name".into()))?;
                let count = words
                    .next()
                    .and_then(|c| c.parse::<usize>().ok())
                    .ok_or_else(|| err(format!("element `{name}` has no valid count")))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            "property" => {
                let element = elements
                    .last_mut()
                    .ok_or_else(|| err("property before any element".into()))?;
                let first = words.next().unwrap_or("");
                let kind = if first == "list" {
                    let count_name = words.next().unwrap_or("");
                    let item_name = words.next().unwrap_or("");
                    let count = parse_scalar_type(count_name)
                        .ok_or_else(|| err(format!("unknown property type `{count_name}`")))?;
                    let item = parse_scalar_type(item_name)
                        .ok_or_else(|| err(format!("unknown property type `{item_name}`")))?;
                    if !count.is_integer() {
                        return Err(err(format!(
                            "list count type `{count_name}` is not an integer type"
                        )));
                    }
                    PropertyKind::List { count, item }
                } else {
                    PropertyKind::Scalar(
                        parse_scalar_type(first)
                            .ok_or_else(|| err(format!("unknown property type `{first}`")))?,
                    )
                };
                let name = words
                    .next()
                    .ok_or_else(|| err("property without a name".into()))?;
                if element.property_index(name).is_some() {
                    return Err(err(format!(
                        "property `{name}` appears twice in element `{}`",
                        element.name
                    )));
                }
                element.properties.push(Property {
                    name: name.to_string(),
                    kind,
                });
            }
            "end_header" => {}
            other => return Err(err(format!("unknown header keyword `{other}`"))),
        }
    }
    let encoding =
        encoding.ok_or_else(|| ReadErrorKind::malformed("PLY header has no `format` line"))?;
    Ok(Header {
        encoding,
        comments,
        obj_info,
        elements,
        line_count: lines.len(),
    })
}

/// The text after a keyword, with the single separating space removed but other spacing kept.
fn rest_after_keyword(line: &str, keyword: &str) -> String {
    let rest = line.trim_start().strip_prefix(keyword).unwrap_or("");
    rest.strip_prefix(' ').unwrap_or(rest).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_cloudcompare_style_header() {
        let text = "ply\r\nformat binary_little_endian 1.0\r\ncomment Created by CloudCompare v2.11\r\n\
obj_info Generated by CloudCompare!\r\nelement vertex 3\r\nproperty double x\r\nproperty double y\r\n\
property double z\r\nproperty uchar red\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\nBODY";
        let (h, off) = split_header(text.as_bytes()).unwrap().unwrap();
        assert_eq!(&text.as_bytes()[off..], b"BODY");
        assert_eq!(h.encoding, PlyEncoding::BinaryLittleEndian);
        assert_eq!(h.comments, ["Created by CloudCompare v2.11"]);
        assert_eq!(h.obj_info, ["Generated by CloudCompare!"]);
        assert_eq!(h.elements[0].count, 3);
        assert_eq!(h.elements[0].fixed_stride(), Some(25));
        assert_eq!(h.elements[1].fixed_stride(), None);
    }

    #[test]
    fn unknown_type_is_an_error() {
        let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n";
        let err = split_header(text.as_bytes()).unwrap_err();
        assert!(
            err.to_string().contains("unknown property type `float128`"),
            "{err}"
        );
    }

    #[test]
    fn incomplete_header_asks_for_more() {
        assert!(split_header(b"ply\nformat ascii 1.0\n").unwrap().is_none());
    }
}
