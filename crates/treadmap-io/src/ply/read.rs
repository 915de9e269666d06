//! PLY reader: ascii, binary little and big endian, every scalar type, list faces.
//!
//! Our own rather than `ply-rs`: fixed-stride binary elements decode column by column straight
//! from a streaming buffer, which is what makes a 2M-face mesh read faster than Open3D
//! (BENCHMARKS.md); ply-rs builds a map per element and is ~20× slower on its generic path.

use super::header::{Element, Header, PlyEncoding, PropertyKind, split_header};
use crate::chunks::Chunks;
use crate::error::ReadErrorKind;
use std::io::{BufRead, BufReader, Cursor, Read};
use treadmap::{Point, PointCloud, ScalarField, ScalarType, TriangleMesh, Vector};

/// Records decoded per block in the fixed-stride binary path.
const RECORDS_PER_BLOCK: usize = 1 << 15;
/// Capacity reserved up front at most, so a header that lies about a huge count cannot make
/// us allocate memory the file does not justify; vectors grow past it as records arrive.
const MAX_PREALLOCATED_RECORDS: usize = 1 << 24;
/// Polygons with more corners than this are not faces but garbage.
const MAX_POLYGON_CORNERS: usize = 1 << 16;

/// A PLY file as read: the mesh plus what is needed to describe or rewrite it.
#[derive(Debug)]
pub struct PlyFile {
    pub mesh: TriangleMesh,
    pub header: Header,
    pub position_type: ScalarType,
    pub normal_type: Option<ScalarType>,
    /// Elements and properties that were skipped (`face.red`, `edge`, …).
    pub ignored: Vec<String>,
    /// Faces with more than three corners, split into triangles.
    pub polygons_triangulated: usize,
    /// Faces with fewer than three corners, dropped.
    pub degenerate_faces: usize,
}

/// Where each vertex property goes.
enum Target {
    Position(usize),
    Normal(usize),
    Field(usize),
    Skip,
}

struct VertexPlan {
    targets: Vec<Target>,
    field_templates: Vec<ScalarField>,
    has_normals: bool,
    position_type: ScalarType,
    normal_type: Option<ScalarType>,
}

impl VertexPlan {
    fn new(element: &Element, ignored: &mut Vec<String>) -> Result<VertexPlan, ReadErrorKind> {
        let axis = |n: &str| ["x", "y", "z"].iter().position(|a| *a == n);
        let normal_axis = |n: &str| ["nx", "ny", "nz"].iter().position(|a| *a == n);
        for required in ["x", "y", "z"] {
            if element.property_index(required).is_none() {
                return Err(ReadErrorKind::malformed(format!(
                    "vertex element has no `{required}` property"
                )));
            }
        }
        let has_normals = ["nx", "ny", "nz"]
            .iter()
            .all(|n| element.property_index(n).is_some());
        let mut targets = Vec::new();
        let mut field_templates = Vec::new();
        let mut position_type = ScalarType::F32;
        let mut normal_type = None;
        for p in &element.properties {
            let target = match (&p.kind, axis(&p.name), normal_axis(&p.name)) {
                (PropertyKind::Scalar(t), Some(a), _) => {
                    if a == 0 {
                        position_type = *t;
                    }
                    Target::Position(a)
                }
                (PropertyKind::Scalar(t), _, Some(a)) if has_normals => {
                    normal_type = Some(*t);
                    Target::Normal(a)
                }
                (PropertyKind::Scalar(t), _, _) => {
                    field_templates.push(ScalarField::new(p.name.clone(), *t, Vec::new()));
                    Target::Field(field_templates.len() - 1)
                }
                (PropertyKind::List { .. }, Some(_), _) => {
                    return Err(ReadErrorKind::malformed(format!(
                        "vertex property `{}` is a list, not a coordinate",
                        p.name
                    )));
                }
                (PropertyKind::List { .. }, _, _) => {
                    ignored.push(format!("vertex.{} (list)", p.name));
                    Target::Skip
                }
            };
            targets.push(target);
        }
        Ok(VertexPlan {
            targets,
            field_templates,
            has_normals,
            position_type,
            normal_type,
        })
    }

    fn allocate(&self, count: usize) -> PointCloud {
        let count = count.min(MAX_PREALLOCATED_RECORDS);
        PointCloud {
            positions: Vec::with_capacity(count),
            normals: self.has_normals.then(|| Vec::with_capacity(count)),
            fields: self
                .field_templates
                .iter()
                .map(|f| ScalarField::new(f.name.clone(), f.scalar_type, Vec::with_capacity(count)))
                .collect(),
        }
    }
}

/// Reads a whole PLY file from `reader`. `file_len`, when known, lets a truncated binary file
/// be reported before any decoding. Non-finite coordinates are read as they are
/// ([`crate::read_scan`] refuses them).
pub fn read_ply<R: Read>(mut reader: R, file_len: Option<u64>) -> Result<PlyFile, ReadErrorKind> {
    let mut head = Vec::new();
    let mut block = vec![0u8; 1 << 16];
    let (header, body_offset) = loop {
        if let Some(found) = split_header(&head)? {
            break found;
        }
        let n = reader.read(&mut block)?;
        if n == 0 {
            if head.is_empty() {
                return Err(ReadErrorKind::Empty);
            }
            if !head.starts_with(b"ply") {
                return Err(ReadErrorKind::malformed(
                    "does not start with `ply`: not a PLY file",
                ));
            }
            return Err(ReadErrorKind::Truncated(
                "the header has no `end_header`".into(),
            ));
        }
        head.extend_from_slice(&block[..n]);
    };
    let body_start = &head[body_offset..];
    let mut ignored = Vec::new();
    let vertex_index = header
        .elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| ReadErrorKind::malformed("no `vertex` element"))?;
    let plan = VertexPlan::new(&header.elements[vertex_index], &mut ignored)?;
    let face_plan = FacePlan::new(&header, &mut ignored)?;
    for e in &header.elements {
        if e.name != "vertex" && e.name != "face" {
            ignored.push(format!("element {} ({})", e.name, e.count));
        }
    }

    let mut state = ReadState {
        cloud: plan.allocate(header.elements[vertex_index].count),
        faces: Vec::new(),
        polygons_triangulated: 0,
        degenerate_faces: 0,
        raw_face_count: 0,
        vertex_count: header.elements[vertex_index].count,
    };

    match header.encoding {
        PlyEncoding::Ascii => {
            let body = BufReader::with_capacity(1 << 20, Cursor::new(body_start).chain(reader));
            read_ascii_body(body, &header, &plan, face_plan.as_ref(), &mut state)?;
        }
        PlyEncoding::BinaryLittleEndian | PlyEncoding::BinaryBigEndian => {
            let body_len = file_len.map(|len| len.saturating_sub(body_offset as u64));
            if let Some(len) = body_len {
                check_binary_size(&header, len)?;
            }
            let big_endian = header.encoding == PlyEncoding::BinaryBigEndian;
            let mut chunks = Chunks::new(reader, body_start);
            read_binary_body(
                &mut chunks,
                &header,
                &plan,
                face_plan.as_ref(),
                big_endian,
                &mut state,
            )
            .map_err(|e| with_size_hint(e, &header, body_len))?;
            let rest = chunks.rest()?;
            if rest.iter().any(|b| !b.is_ascii_whitespace()) {
                return Err(ReadErrorKind::malformed(format!(
                    "{} bytes after the last element: the header's element counts are wrong",
                    rest.len()
                )));
            }
        }
    }

    let n = state.cloud.len();
    if let Some((face, index)) = state
        .faces
        .iter()
        .enumerate()
        .find_map(|(f, t)| t.iter().find(|&&i| i as usize >= n).map(|&i| (f, i)))
    {
        return Err(ReadErrorKind::FaceIndexOutOfRange {
            face,
            index: index as i64,
            vertices: n,
        });
    }
    Ok(PlyFile {
        mesh: TriangleMesh::new(state.cloud, state.faces),
        header,
        position_type: plan.position_type,
        normal_type: plan.normal_type,
        ignored,
        polygons_triangulated: state.polygons_triangulated,
        degenerate_faces: state.degenerate_faces,
    })
}

struct FacePlan {
    element_index: usize,
    list_index: usize,
}

impl FacePlan {
    fn new(header: &Header, ignored: &mut Vec<String>) -> Result<Option<FacePlan>, ReadErrorKind> {
        let Some(element_index) = header.elements.iter().position(|e| e.name == "face") else {
            return Ok(None);
        };
        let element = &header.elements[element_index];
        let list_index = ["vertex_indices", "vertex_index"]
            .iter()
            .find_map(|n| element.property_index(n))
            .ok_or_else(|| ReadErrorKind::malformed("face element has no `vertex_indices` list"))?;
        match element.properties[list_index].kind {
            PropertyKind::List { item, .. } if item.is_integer() => {}
            _ => {
                return Err(ReadErrorKind::malformed(
                    "face `vertex_indices` is not a list of integers",
                ));
            }
        }
        for (i, p) in element.properties.iter().enumerate() {
            if i != list_index {
                ignored.push(format!("face.{}", p.name));
            }
        }
        Ok(Some(FacePlan {
            element_index,
            list_index,
        }))
    }
}

struct ReadState {
    cloud: PointCloud,
    faces: Vec<[u32; 3]>,
    polygons_triangulated: usize,
    degenerate_faces: usize,
    raw_face_count: usize,
    /// Vertices the header promises, for error messages.
    vertex_count: usize,
}

impl ReadState {
    /// Adds one polygon (fan-triangulated); `corners` are raw file values.
    fn push_polygon(&mut self, corners: &[i64]) -> Result<(), ReadErrorKind> {
        let face = self.raw_face_count;
        self.raw_face_count += 1;
        if let Some(&bad) = corners.iter().find(|&&i| i < 0 || i > u32::MAX as i64) {
            return Err(ReadErrorKind::FaceIndexOutOfRange {
                face,
                index: bad,
                vertices: self.vertex_count,
            });
        }
        if corners.len() < 3 {
            self.degenerate_faces += 1;
            return Ok(());
        }
        if corners.len() > 3 {
            self.polygons_triangulated += 1;
        }
        for k in 1..corners.len() - 1 {
            self.faces
                .push([corners[0] as u32, corners[k] as u32, corners[k + 1] as u32]);
        }
        Ok(())
    }

    fn push_vertex_value(
        &mut self,
        target: &Target,
        value: f64,
        position: &mut [f64; 3],
        normal: &mut [f64; 3],
    ) {
        match *target {
            Target::Position(a) => position[a] = value,
            Target::Normal(a) => normal[a] = value,
            Target::Field(f) => self.cloud.fields[f].values.push(value),
            Target::Skip => {}
        }
    }

    fn finish_vertex(&mut self, position: [f64; 3], normal: [f64; 3]) {
        self.cloud
            .positions
            .push(Point::new(position[0], position[1], position[2]));
        if let Some(normals) = &mut self.cloud.normals {
            normals.push(Vector::new(normal[0], normal[1], normal[2]));
        }
    }
}

/// Body size if every list property held `items` entries (3: a triangle mesh).
fn body_size_with_lists_of(header: &Header, items: u64) -> u64 {
    header
        .elements
        .iter()
        .map(|e| {
            let per_record: u64 = e
                .properties
                .iter()
                .map(|p| match p.kind {
                    PropertyKind::Scalar(t) => t.size() as u64,
                    PropertyKind::List { count, item } => {
                        count.size() as u64 + items * item.size() as u64
                    }
                })
                .sum();
            per_record.saturating_mul(e.count as u64)
        })
        .fold(0u64, u64::saturating_add)
}

/// A decoding error in a file whose size does not fit its header is most likely a header
/// that lies about its counts: say so, it is the thing to fix.
fn with_size_hint(error: ReadErrorKind, header: &Header, body_len: Option<u64>) -> ReadErrorKind {
    let Some(actual) = body_len else {
        return error;
    };
    let expected = body_size_with_lists_of(header, 3);
    if expected == actual {
        return error;
    }
    let note = format!(
        " (the header's element counts do not match the file size: {expected} bytes expected for a triangle mesh, {actual} found)"
    );
    match error {
        ReadErrorKind::Truncated(m) => ReadErrorKind::Truncated(m + &note),
        ReadErrorKind::Malformed(m) => ReadErrorKind::Malformed(m + &note),
        other => other,
    }
}

fn check_binary_size(header: &Header, body_len: u64) -> Result<(), ReadErrorKind> {
    // Only a lower bound when some element has lists: each list holds at least its count.
    let minimum = body_size_with_lists_of(header, 0);
    if body_len < minimum {
        let summary: Vec<String> = header
            .elements
            .iter()
            .map(|e| format!("{} {}", e.count, e.name))
            .collect();
        return Err(ReadErrorKind::Truncated(format!(
            "the header promises {} (at least {minimum} bytes) but the file has {body_len} bytes after the header",
            summary.join(" + ")
        )));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Binary

#[inline(always)]
fn decode(ty: ScalarType, bytes: &[u8], big_endian: bool) -> f64 {
    macro_rules! num {
        ($t:ty, $n:expr) => {{
            let b: [u8; $n] = bytes[..$n].try_into().expect("length checked by caller");
            (if big_endian {
                <$t>::from_be_bytes(b)
            } else {
                <$t>::from_le_bytes(b)
            }) as f64
        }};
    }
    match ty {
        ScalarType::I8 => bytes[0] as i8 as f64,
        ScalarType::U8 => bytes[0] as f64,
        ScalarType::I16 => num!(i16, 2),
        ScalarType::U16 => num!(u16, 2),
        ScalarType::I32 => num!(i32, 4),
        ScalarType::U32 => num!(u32, 4),
        ScalarType::F32 => num!(f32, 4),
        ScalarType::F64 => num!(f64, 8),
    }
}

/// Calls `f(record, value)` for one property of every record in a block of fixed-stride records.
#[inline(always)]
fn for_each_in_column(
    block: &[u8],
    stride: usize,
    offset: usize,
    ty: ScalarType,
    big_endian: bool,
    mut f: impl FnMut(usize, f64),
) {
    macro_rules! run {
        ($t:ty, $n:expr) => {
            for (i, rec) in block.chunks_exact(stride).enumerate() {
                let b: [u8; $n] = rec[offset..offset + $n].try_into().expect("stride checked");
                let v = if big_endian {
                    <$t>::from_be_bytes(b)
                } else {
                    <$t>::from_le_bytes(b)
                };
                f(i, v as f64);
            }
        };
    }
    match ty {
        ScalarType::I8 => run!(i8, 1),
        ScalarType::U8 => run!(u8, 1),
        ScalarType::I16 => run!(i16, 2),
        ScalarType::U16 => run!(u16, 2),
        ScalarType::I32 => run!(i32, 4),
        ScalarType::U32 => run!(u32, 4),
        ScalarType::F32 => run!(f32, 4),
        ScalarType::F64 => run!(f64, 8),
    }
}

fn truncated(element: &Element, done: usize) -> ReadErrorKind {
    ReadErrorKind::Truncated(format!(
        "the header promises {} {} records but the file ends after {done}",
        element.count, element.name
    ))
}

fn read_binary_body<R: Read>(
    chunks: &mut Chunks<R>,
    header: &Header,
    plan: &VertexPlan,
    face_plan: Option<&FacePlan>,
    big_endian: bool,
    state: &mut ReadState,
) -> Result<(), ReadErrorKind> {
    for (index, element) in header.elements.iter().enumerate() {
        if element.name == "vertex" {
            match element.fixed_stride() {
                Some(stride) => {
                    read_fixed_vertices(chunks, element, stride, plan, big_endian, state)?
                }
                None => read_record_by_record(chunks, element, big_endian, |values, _| {
                    let (mut p, mut n) = ([0.0; 3], [0.0; 3]);
                    for (target, v) in plan.targets.iter().zip(values) {
                        if let Value::Scalar(v) = v {
                            state.push_vertex_value(target, *v, &mut p, &mut n);
                        }
                    }
                    state.finish_vertex(p, n);
                    Ok(())
                })?,
            }
        } else if face_plan.is_some_and(|f| f.element_index == index) {
            let list_index = face_plan.map_or(0, |f| f.list_index);
            state
                .faces
                .reserve(element.count.min(MAX_PREALLOCATED_RECORDS));
            if element.properties.len() == 1 {
                read_single_list_faces(chunks, element, big_endian, state)?;
            } else {
                read_record_by_record(chunks, element, big_endian, |values, lists| {
                    let Value::List(range) = &values[list_index] else {
                        unreachable!("face plan checked the property is a list")
                    };
                    state.push_polygon(&lists[range.clone()])
                })?;
            }
        } else {
            match element.fixed_stride() {
                Some(stride) => {
                    let total = stride * element.count;
                    let mut skipped = 0;
                    while skipped < total {
                        let step = (total - skipped).min(1 << 20);
                        if !chunks.ensure(step)? {
                            return Err(truncated(
                                element,
                                (skipped / stride.max(1)).min(element.count),
                            ));
                        }
                        chunks.take(step);
                        skipped += step;
                    }
                }
                None => read_record_by_record(chunks, element, big_endian, |_, _| Ok(()))?,
            }
        }
    }
    Ok(())
}

fn read_fixed_vertices<R: Read>(
    chunks: &mut Chunks<R>,
    element: &Element,
    stride: usize,
    plan: &VertexPlan,
    big_endian: bool,
    state: &mut ReadState,
) -> Result<(), ReadErrorKind> {
    let mut offsets = Vec::with_capacity(element.properties.len());
    let mut offset = 0;
    for p in &element.properties {
        offsets.push(offset);
        if let PropertyKind::Scalar(t) = p.kind {
            offset += t.size();
        }
    }
    let mut done = 0;
    while done < element.count {
        let k = (element.count - done).min(RECORDS_PER_BLOCK);
        if !chunks.ensure(k * stride)? {
            let whole = chunks.available() / stride.max(1);
            return Err(truncated(element, done + whole));
        }
        let block = chunks.take(k * stride);
        let base = state.cloud.positions.len();
        state.cloud.positions.resize(base + k, Point::origin());
        if let Some(n) = &mut state.cloud.normals {
            n.resize(base + k, Vector::zeros());
        }
        for f in &mut state.cloud.fields {
            f.values.resize(base + k, 0.0);
        }
        for (pi, (p, target)) in element.properties.iter().zip(&plan.targets).enumerate() {
            let PropertyKind::Scalar(ty) = p.kind else {
                continue;
            };
            let off = offsets[pi];
            match *target {
                Target::Position(a) => {
                    let dst = &mut state.cloud.positions[base..];
                    for_each_in_column(block, stride, off, ty, big_endian, |i, v| dst[i][a] = v);
                }
                Target::Normal(a) => {
                    if let Some(normals) = &mut state.cloud.normals {
                        let dst = &mut normals[base..];
                        for_each_in_column(block, stride, off, ty, big_endian, |i, v| {
                            dst[i][a] = v
                        });
                    }
                }
                Target::Field(fi) => {
                    let dst = &mut state.cloud.fields[fi].values[base..];
                    for_each_in_column(block, stride, off, ty, big_endian, |i, v| dst[i] = v);
                }
                Target::Skip => {}
            }
        }
        done += k;
    }
    Ok(())
}

/// The fast path for the usual face element: one list of indices per record.
fn read_single_list_faces<R: Read>(
    chunks: &mut Chunks<R>,
    element: &Element,
    big_endian: bool,
    state: &mut ReadState,
) -> Result<(), ReadErrorKind> {
    let PropertyKind::List {
        count: count_ty,
        item: item_ty,
    } = element.properties[0].kind
    else {
        unreachable!("face plan checked the property is a list")
    };
    let (cs, is) = (count_ty.size(), item_ty.size());
    let mut corners: Vec<i64> = Vec::with_capacity(8);
    for done in 0..element.count {
        if !chunks.ensure(cs + 3 * is)? && !chunks.ensure(cs)? {
            return Err(truncated(element, done));
        }
        let count = decode(count_ty, chunks.take(cs), big_endian);
        let count = list_len(count, element, done)?;
        if !chunks.ensure(count * is)? {
            return Err(truncated(element, done));
        }
        let bytes = chunks.take(count * is);
        if count == 3 {
            // Common case: a triangle; skip the generic polygon path.
            let a = decode(item_ty, bytes, big_endian);
            let b = decode(item_ty, &bytes[is..], big_endian);
            let c = decode(item_ty, &bytes[2 * is..], big_endian);
            if a >= 0.0 && b >= 0.0 && c >= 0.0 && a.max(b).max(c) <= u32::MAX as f64 {
                state.raw_face_count += 1;
                state.faces.push([a as u32, b as u32, c as u32]);
                continue;
            }
        }
        corners.clear();
        corners.extend(
            bytes
                .chunks_exact(is)
                .map(|b| decode(item_ty, b, big_endian) as i64),
        );
        state.push_polygon(&corners)?;
    }
    Ok(())
}

fn list_len(count: f64, element: &Element, record: usize) -> Result<usize, ReadErrorKind> {
    if count < 0.0 || count > MAX_POLYGON_CORNERS as f64 {
        return Err(ReadErrorKind::malformed(format!(
            "{} record {record} has a list of {count} items: the file is corrupt",
            element.name
        )));
    }
    Ok(count as usize)
}

enum Value {
    Scalar(f64),
    List(std::ops::Range<usize>),
}

/// Generic path: decodes each record's properties in order and hands them to `f`
/// (list items are collected in the second slice).
fn read_record_by_record<R: Read>(
    chunks: &mut Chunks<R>,
    element: &Element,
    big_endian: bool,
    mut f: impl FnMut(&[Value], &[i64]) -> Result<(), ReadErrorKind>,
) -> Result<(), ReadErrorKind> {
    let mut values = Vec::with_capacity(element.properties.len());
    let mut lists: Vec<i64> = Vec::new();
    for done in 0..element.count {
        values.clear();
        lists.clear();
        for p in &element.properties {
            match p.kind {
                PropertyKind::Scalar(t) => {
                    if !chunks.ensure(t.size())? {
                        return Err(truncated(element, done));
                    }
                    values.push(Value::Scalar(decode(t, chunks.take(t.size()), big_endian)));
                }
                PropertyKind::List { count, item } => {
                    if !chunks.ensure(count.size())? {
                        return Err(truncated(element, done));
                    }
                    let n = list_len(
                        decode(count, chunks.take(count.size()), big_endian),
                        element,
                        done,
                    )?;
                    if !chunks.ensure(n * item.size())? {
                        return Err(truncated(element, done));
                    }
                    let bytes = chunks.take(n * item.size());
                    let start = lists.len();
                    lists.extend(
                        bytes
                            .chunks_exact(item.size())
                            .map(|b| decode(item, b, big_endian) as i64),
                    );
                    values.push(Value::List(start..lists.len()));
                }
            }
        }
        f(&values, &lists)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// ASCII

fn parse_number(token: &[u8], line: usize) -> Result<f64, ReadErrorKind> {
    fast_float2::parse::<f64, _>(token).map_err(|_| {
        ReadErrorKind::line(
            line,
            format!("`{}` is not a number", String::from_utf8_lossy(token)),
        )
    })
}

fn read_ascii_body<R: BufRead>(
    mut body: R,
    header: &Header,
    plan: &VertexPlan,
    face_plan: Option<&FacePlan>,
    state: &mut ReadState,
) -> Result<(), ReadErrorKind> {
    let mut line_no = header.line_count;
    let mut line = Vec::with_capacity(256);
    let mut tokens: Vec<f64> = Vec::with_capacity(32);
    let mut corners: Vec<i64> = Vec::with_capacity(8);
    for (index, element) in header.elements.iter().enumerate() {
        let is_vertex = element.name == "vertex";
        let face_list = face_plan
            .filter(|f| f.element_index == index)
            .map(|f| f.list_index);
        if face_list.is_some() {
            state
                .faces
                .reserve(element.count.min(MAX_PREALLOCATED_RECORDS));
        }
        let mut done = 0;
        while done < element.count {
            line.clear();
            if body.read_until(b'\n', &mut line)? == 0 {
                return Err(truncated(element, done));
            }
            line_no += 1;
            tokens.clear();
            for t in line
                .split(|b| b.is_ascii_whitespace())
                .filter(|t| !t.is_empty())
            {
                tokens.push(parse_number(t, line_no)?);
            }
            if is_vertex {
                // A `float` property holds a single-precision value, as in a binary file.
                for (v, p) in tokens.iter_mut().zip(&element.properties) {
                    if p.kind == PropertyKind::Scalar(ScalarType::F32) {
                        *v = *v as f32 as f64;
                    }
                }
            }
            if tokens.is_empty() {
                continue; // blank line
            }
            // Walk the properties over the tokens, noting where each starts.
            let mut cursor = 0;
            let mut list_span = 0..0;
            let mut short = false;
            for (pi, p) in element.properties.iter().enumerate() {
                match p.kind {
                    PropertyKind::Scalar(_) => cursor += 1,
                    PropertyKind::List { .. } => {
                        let Some(&count) = tokens.get(cursor) else {
                            short = true;
                            break;
                        };
                        let n = list_len(count, element, done)?;
                        if Some(pi) == face_list {
                            list_span = cursor + 1..cursor + 1 + n;
                        }
                        cursor += 1 + n;
                    }
                }
            }
            if short || cursor != tokens.len() {
                return Err(ReadErrorKind::line(
                    line_no,
                    format!(
                        "{} record {done} has {} values where the header describes {}",
                        element.name,
                        tokens.len(),
                        if short {
                            "more".to_string()
                        } else {
                            cursor.to_string()
                        }
                    ),
                ));
            }
            if is_vertex {
                let (mut p, mut n) = ([0.0; 3], [0.0; 3]);
                for (target, v) in plan.targets.iter().zip(&tokens) {
                    state.push_vertex_value(target, *v, &mut p, &mut n);
                }
                state.finish_vertex(p, n);
            } else if face_list.is_some() {
                corners.clear();
                for &v in &tokens[list_span.clone()] {
                    if v.fract() != 0.0 {
                        return Err(ReadErrorKind::line(
                            line_no,
                            format!("face index `{v}` is not a whole number"),
                        ));
                    }
                    corners.push(v as i64);
                }
                state.push_polygon(&corners)?;
            }
            done += 1;
        }
    }
    // Anything but blank lines after the last element means the counts were wrong.
    loop {
        line.clear();
        if body.read_until(b'\n', &mut line)? == 0 {
            return Ok(());
        }
        line_no += 1;
        if line.iter().any(|b| !b.is_ascii_whitespace()) {
            return Err(ReadErrorKind::line(
                line_no,
                "data after the last element: the header's element counts are wrong",
            ));
        }
    }
}
