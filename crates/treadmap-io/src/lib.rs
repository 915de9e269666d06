//! File formats for treadmap: scans (PLY, OBJ, STL, XYZ/CSV/TXT), tag lists and
//! cross-section curves, scanned ink prints. Every reader names the file in its error; every
//! writer is atomic.

mod atomic;
mod chunks;
mod columns;
pub mod curve;
mod error;
pub mod frames;
pub mod image;
pub mod map;
pub mod obj;
pub mod plot;
pub mod ply;
pub mod print;
pub mod profile;
pub mod report;
pub mod scan_image;
mod staging;
pub mod stl;
pub mod tags;
pub mod xyz;

pub use atomic::{write_atomically, write_atomically_with, write_bytes_atomically};
pub use error::{ReadError, ReadErrorKind, WriteError, WriteErrorKind};
pub use ply::PlyEncoding;
pub use profile::{read_profile, write_prediction, write_profile};
pub use scan_image::{ScanImage, read_scan_image, write_grey_png};
pub use staging::{StagedOutput, StagingError};

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;
use treadmap::{Curve2, ScalarType, TagSet, TriangleMesh};

/// Read buffer for text formats.
const TEXT_BUFFER_BYTES: usize = 1 << 20;

/// The kinds of scan file we read and write.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum ScanFormat {
    Ply(PlyEncoding),
    Obj,
    Stl,
    /// Text columns; `comma` for .csv.
    Columns {
        comma: bool,
    },
}

impl ScanFormat {
    /// The format a file name asks for. PLY encoding is decided by the writer's options.
    pub fn from_path(path: &Path) -> Option<ScanFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "ply" => ScanFormat::Ply(PlyEncoding::BinaryLittleEndian),
            "obj" => ScanFormat::Obj,
            "stl" => ScanFormat::Stl,
            "csv" => ScanFormat::Columns { comma: true },
            "xyz" | "txt" | "pts" | "asc" => ScanFormat::Columns { comma: false },
            _ => return None,
        })
    }

    pub fn describe(&self) -> &'static str {
        match self {
            ScanFormat::Ply(PlyEncoding::Ascii) => "PLY ascii",
            ScanFormat::Ply(PlyEncoding::BinaryLittleEndian) => "PLY binary little-endian",
            ScanFormat::Ply(PlyEncoding::BinaryBigEndian) => "PLY binary big-endian",
            ScanFormat::Obj => "Wavefront OBJ",
            ScanFormat::Stl => "STL",
            ScanFormat::Columns { comma: true } => "CSV columns",
            ScanFormat::Columns { comma: false } => "text columns (XYZ)",
        }
    }
}

/// What a scan file held besides its geometry, so it can be described and rewritten alike.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceInfo {
    pub format: ScanFormat,
    pub comments: Vec<String>,
    pub obj_info: Vec<String>,
    /// Storage type the coordinates had (STL is always `F32`, text `F64`).
    pub position_type: ScalarType,
    pub normal_type: Option<ScalarType>,
    /// Parts of the file that were skipped (`face.red`, `texture coordinates (vt)`, …).
    pub ignored: Vec<String>,
    pub polygons_triangulated: usize,
    pub degenerate_faces: usize,
}

/// A scan as read: geometry and where it came from.
#[derive(Clone, Debug)]
pub struct Scan {
    pub mesh: TriangleMesh,
    pub source: SourceInfo,
}

/// Opens a file for reading, with the checks every reader needs.
pub(crate) fn open_input(path: &Path) -> Result<(File, u64), ReadErrorKind> {
    let meta = std::fs::metadata(path)?;
    if meta.is_dir() {
        return Err(ReadErrorKind::IsDirectory);
    }
    if meta.len() == 0 {
        return Err(ReadErrorKind::Empty);
    }
    Ok((File::open(path)?, meta.len()))
}

fn sniff_format(file: &mut File) -> Result<Option<ScanFormat>, ReadErrorKind> {
    use std::io::{Seek, SeekFrom};
    let mut magic = [0u8; 4];
    let n = file.read(&mut magic)?;
    file.seek(SeekFrom::Start(0))?;
    Ok((n >= 3 && &magic[..3] == b"ply").then_some(ScanFormat::Ply(PlyEncoding::Ascii)))
}

/// What a reader does with a point whose coordinates are not all finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NonFinitePoints {
    /// The file is refused, naming the point (SPEC §3: NaN coordinates are bad input).
    Refuse,
    /// The point is kept as it is, for the caller to leave out: an organized camera cloud
    /// (one point per pixel) marks its unmatched pixels with NaN.
    Keep,
}

/// Reads a scan (mesh or cloud) from any supported format, chosen by extension (PLY is also
/// recognised by its magic bytes). A point with a non-finite coordinate is refused.
pub fn read_scan(path: &Path) -> Result<Scan, ReadError> {
    read_scan_with(path, NonFinitePoints::Refuse)
}

/// [`read_scan`], with non-finite points refused or kept.
pub fn read_scan_with(path: &Path, non_finite: NonFinitePoints) -> Result<Scan, ReadError> {
    read_scan_inner(path, non_finite).map_err(|k| k.at(path))
}

fn read_scan_inner(path: &Path, non_finite: NonFinitePoints) -> Result<Scan, ReadErrorKind> {
    let (mut file, len) = open_input(path)?;
    let format = match ScanFormat::from_path(path) {
        Some(f) => f,
        None => sniff_format(&mut file)?.ok_or(ReadErrorKind::UnknownFormat)?,
    };
    let plain = |format, mesh| Scan {
        mesh,
        source: SourceInfo {
            format,
            comments: Vec::new(),
            obj_info: Vec::new(),
            position_type: ScalarType::F64,
            normal_type: None,
            ignored: Vec::new(),
            polygons_triangulated: 0,
            degenerate_faces: 0,
        },
    };
    let scan = match format {
        ScanFormat::Ply(_) => {
            let ply = ply::read_ply(file, Some(len))?;
            Scan {
                mesh: ply.mesh,
                source: SourceInfo {
                    format: ScanFormat::Ply(ply.header.encoding),
                    comments: ply.header.comments,
                    obj_info: ply.header.obj_info,
                    position_type: ply.position_type,
                    normal_type: ply.normal_type,
                    ignored: ply.ignored,
                    polygons_triangulated: ply.polygons_triangulated,
                    degenerate_faces: ply.degenerate_faces,
                },
            }
        }
        ScanFormat::Obj => {
            let obj = obj::read_obj(BufReader::with_capacity(TEXT_BUFFER_BYTES, file))?;
            let mut scan = plain(format, obj.mesh);
            scan.source.normal_type = scan.mesh.vertices.normals.as_ref().map(|_| ScalarType::F64);
            scan.source.ignored = obj.ignored;
            scan.source.polygons_triangulated = obj.polygons_triangulated;
            scan.source.degenerate_faces = obj.degenerate_faces;
            scan
        }
        ScanFormat::Stl => {
            let mesh = stl::read_stl(&mut BufReader::with_capacity(TEXT_BUFFER_BYTES, file))?;
            let mut scan = plain(format, mesh);
            scan.source.position_type = ScalarType::F32;
            scan
        }
        ScanFormat::Columns { .. } => {
            // Text columns refuse a non-finite point by its line number, in the reader.
            let cloud = xyz::read_xyz(
                BufReader::with_capacity(TEXT_BUFFER_BYTES, file),
                non_finite,
            )?;
            let mut scan = plain(format, TriangleMesh::from_cloud(cloud));
            scan.source.normal_type = scan.mesh.vertices.normals.as_ref().map(|_| ScalarType::F64);
            scan
        }
    };
    if non_finite == NonFinitePoints::Refuse
        && let Some(index) = scan.mesh.vertices.first_non_finite()
    {
        return Err(ReadErrorKind::NonFinite { index });
    }
    Ok(scan)
}

/// What a file holds, as far as treadmap is concerned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// A mesh or point cloud.
    Scan,
    /// A tag list (`id,x,y,z`).
    Tags,
    /// A cross-section curve (`x,y`).
    Curve,
    /// A tread thickness map (`.tif`).
    Map,
}

impl FileKind {
    /// Decides from the extension and, for text tables, the first row: a header with `id` is
    /// a tag list, two columns are a curve, anything else is a cloud; `.tif` is a map.
    pub fn detect(path: &Path) -> Result<FileKind, ReadError> {
        if map::is_map_path(path) {
            return Ok(FileKind::Map);
        }
        let is_table = matches!(
            ScanFormat::from_path(path),
            Some(ScanFormat::Columns { .. })
        );
        if !is_table {
            return Ok(FileKind::Scan);
        }
        (|| {
            let (file, _) = open_input(path)?;
            let mut first = Vec::new();
            for line in std::io::BufRead::lines(BufReader::new(file)) {
                let line = line?;
                let text = line.trim();
                if text.is_empty() || (text.starts_with('#') && !text.starts_with("//")) {
                    continue;
                }
                first = text
                    .trim_start_matches("//")
                    .split([',', ';', '\t', ' '])
                    .filter(|c| !c.trim().is_empty())
                    .map(|c| c.trim().to_lowercase())
                    .collect();
                break;
            }
            Ok(if first.iter().any(|c| c == "id") {
                FileKind::Tags
            } else if first.len() == 2 {
                FileKind::Curve
            } else {
                FileKind::Scan
            })
        })()
        .map_err(|k: ReadErrorKind| k.at(path))
    }
}

/// Reads a tag list (`id,x,y,z` CSV).
pub fn read_tags(path: &Path) -> Result<TagSet, ReadError> {
    (|| {
        let (file, _) = open_input(path)?;
        tags::read_tags(BufReader::new(file))
    })()
    .map_err(|k| k.at(path))
}

/// Reads a list of camera frames (`inner,tags[,name]` CSV) for `treadmap apply --frames`;
/// relative paths are taken from the list's folder.
pub fn read_frame_list(path: &Path) -> Result<Vec<frames::FrameEntry>, ReadError> {
    (|| {
        let (file, _) = open_input(path)?;
        // A list in the working folder has the parent "": its paths stay as written.
        let folder = path.parent().unwrap_or(Path::new(""));
        frames::read_frame_list(BufReader::new(file), folder)
    })()
    .map_err(|k| k.at(path))
}

/// Reads a cross-section curve (`x,y` CSV).
pub fn read_curve(path: &Path) -> Result<Curve2, ReadError> {
    (|| {
        let (file, _) = open_input(path)?;
        curve::read_curve(BufReader::new(file))
    })()
    .map_err(|k| k.at(path))
}

/// How to write a scan. The format itself comes from the file extension.
#[derive(Clone, Debug, PartialEq)]
pub struct WriteOptions {
    pub ply_encoding: PlyEncoding,
    /// Storage type of coordinates in PLY (`F64` keeps every digit; `F32` halves the size).
    pub position_type: ScalarType,
    pub normal_type: ScalarType,
    pub comments: Vec<String>,
    pub obj_info: Vec<String>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            ply_encoding: PlyEncoding::BinaryLittleEndian,
            position_type: ScalarType::F64,
            // Unit vectors: single precision is 1e-7, far below any normal we estimate.
            normal_type: ScalarType::F32,
            comments: Vec::new(),
            obj_info: Vec::new(),
        }
    }
}

impl WriteOptions {
    /// Options that rewrite a scan as it was: same PLY encoding, types, comments.
    pub fn like_source(source: &SourceInfo) -> Self {
        let defaults = WriteOptions::default();
        WriteOptions {
            ply_encoding: match source.format {
                ScanFormat::Ply(e) => e,
                _ => defaults.ply_encoding,
            },
            position_type: source.position_type,
            normal_type: source.normal_type.unwrap_or(defaults.normal_type),
            comments: source.comments.clone(),
            obj_info: source.obj_info.clone(),
        }
    }
}

/// What a write could not keep because the target format cannot hold it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WriteReport {
    pub dropped: Vec<String>,
}

/// Writes a scan atomically in the format the extension names.
pub fn write_scan(
    path: &Path,
    mesh: &TriangleMesh,
    options: &WriteOptions,
) -> Result<WriteReport, WriteError> {
    let format =
        ScanFormat::from_path(path).ok_or_else(|| WriteErrorKind::UnknownFormat.at(path))?;
    let cloud = &mesh.vertices;
    let mut report = WriteReport::default();
    let field_names = || cloud.fields.iter().map(|f| format!("field {}", f.name));
    match format {
        ScanFormat::Ply(_) => {
            let ply_options = ply::PlyWriteOptions {
                encoding: options.ply_encoding,
                position_type: options.position_type,
                normal_type: options.normal_type,
                comments: &options.comments,
                obj_info: &options.obj_info,
            };
            write_atomically(path, |w| ply::write_ply(w, mesh, &ply_options))?;
        }
        ScanFormat::Obj => {
            let mut dropped = Vec::new();
            write_atomically(path, |w| {
                dropped = obj::write_obj(w, mesh, &options.comments)?;
                Ok(())
            })?;
            report.dropped = dropped.into_iter().map(|n| format!("field {n}")).collect();
        }
        ScanFormat::Stl => {
            if mesh.faces.is_empty() {
                return Err(WriteErrorKind::CannotHold(
                    "STL holds triangles only and this scan has no faces (write .ply or .xyz)"
                        .into(),
                )
                .at(path));
            }
            write_atomically(path, |w| stl::write_stl(w, mesh))?;
            if cloud.normals.is_some() {
                report.dropped.push("vertex normals".into());
            }
            report.dropped.extend(field_names());
        }
        ScanFormat::Columns { comma } => {
            write_atomically(path, |w| xyz::write_xyz(w, cloud, comma))?;
            if !mesh.faces.is_empty() {
                report.dropped.push(format!("{} faces", mesh.faces.len()));
            }
        }
    }
    Ok(report)
}

/// Writes a tag list atomically.
pub fn write_tags(path: &Path, tags: &TagSet) -> Result<(), WriteError> {
    write_atomically(path, |w| tags::write_tags(w, tags))
}

/// Writes a cross-section curve atomically.
pub fn write_curve(path: &Path, curve: &Curve2) -> Result<(), WriteError> {
    write_atomically(path, |w| curve::write_curve(w, curve))
}
