//! The map as TIFF: page 1 is the thickness (32-bit float, mm, NaN where cut), page 2 the
//! cell status (8-bit: 0 measured, 1 filled, 2 cut), pages 3–5 the x, y and z of the reference
//! inner surface at each node (32-bit float, mm, wheel frame, NaN where there is none); the
//! chart and provenance are JSON in page 1's ImageDescription. Rows run from the highest v at the top of the image to the
//! lowest at the bottom, so that any image viewer shows the map the way the preview does;
//! columns are u from 0. Both pages are Deflate-compressed; values are stored bit-exact.

use crate::error::{ReadError, ReadErrorKind, WriteError, WriteErrorKind};
use crate::{open_input, write_atomically_with};
use std::io::{BufReader, Seek, Write};
use std::path::Path;
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::encoder::colortype::{Gray8, Gray32Float};
use tiff::encoder::{Compression, DeflateLevel, TiffEncoder};
use tiff::tags::Tag;
use treadmap::bake::{CellStatus, MAP_FORMAT_NAME, MAP_FORMAT_VERSION, MapInfo, ThicknessMap};

/// What the status page's description says, for anyone opening the file elsewhere.
const STATUS_DESCRIPTION: &str =
    "treadmap cell status: 0 measured, 1 filled (interpolated hole), 2 cut (beyond the bead ends)";
/// Descriptions of the reference-surface pages.
const INNER_DESCRIPTIONS: [&str; 3] = [
    "treadmap reference inner surface x (mm, wheel frame)",
    "treadmap reference inner surface y (mm, wheel frame)",
    "treadmap reference inner surface z (mm, wheel frame)",
];

/// Whether a path names a map file (by extension).
pub fn is_map_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "tif" | "tiff"))
}

/// Image rows from the map's rows (row 0 = lowest v → bottom of the image).
fn flip_rows<T: Copy>(values: &[T], n_u: usize) -> Vec<T> {
    values.chunks(n_u).rev().flatten().copied().collect()
}

fn encode<W: Write + Seek>(writer: W, map: &ThicknessMap, metadata: &str) -> tiff::TiffResult<()> {
    let grid = map.info.grid;
    let (w, h) = (grid.n_u as u32, grid.n_v as u32);
    let mut encoder =
        TiffEncoder::new(writer)?.with_compression(Compression::Deflate(DeflateLevel::Fast));
    let software = format!("treadmap {}", map.info.tool_version);
    let mut page = encoder.new_image::<Gray32Float>(w, h)?;
    page.encoder().write_tag(Tag::ImageDescription, metadata)?;
    page.encoder().write_tag(Tag::Software, software.as_str())?;
    page.write_data(&flip_rows(&map.thickness, grid.n_u))?;
    let codes: Vec<u8> = map.status.iter().map(|&s| s as u8).collect();
    let mut page = encoder.new_image::<Gray8>(w, h)?;
    page.encoder()
        .write_tag(Tag::ImageDescription, STATUS_DESCRIPTION)?;
    page.encoder().write_tag(Tag::Software, software.as_str())?;
    page.write_data(&flip_rows(&codes, grid.n_u))?;
    for (axis, description) in INNER_DESCRIPTIONS.iter().enumerate() {
        let values: Vec<f32> = map.inner.iter().map(|p| p[axis]).collect();
        let mut page = encoder.new_image::<Gray32Float>(w, h)?;
        page.encoder()
            .write_tag(Tag::ImageDescription, *description)?;
        page.encoder().write_tag(Tag::Software, software.as_str())?;
        page.write_data(&flip_rows(&values, grid.n_u))?;
    }
    Ok(())
}

/// Writes a map atomically as `.tif`.
pub fn write_map(path: &Path, map: &ThicknessMap) -> Result<(), WriteError> {
    if !is_map_path(path) {
        return Err(WriteErrorKind::CannotHold(
            "a map is written as TIFF: name it .tif (OpenEXR is not supported)".into(),
        )
        .at(path));
    }
    let grid = map.info.grid;
    if grid.n_u == 0
        || grid.n_v == 0
        || map.thickness.len() != grid.len()
        || map.status.len() != grid.len()
        || map.inner.len() != grid.len()
    {
        return Err(WriteErrorKind::CannotHold(format!(
            "map of {} values and {} states does not fit its {} × {} grid",
            map.thickness.len(),
            map.status.len(),
            grid.n_u,
            grid.n_v
        ))
        .at(path));
    }
    let metadata = serde_json::to_string(&map.info)
        .map_err(|e| WriteErrorKind::CannotHold(format!("map metadata: {e}")).at(path))?;
    write_atomically_with(path, |w| {
        encode(w, map, &metadata).map_err(|e| match e {
            tiff::TiffError::IoError(io) => WriteErrorKind::Io(io),
            other => WriteErrorKind::CannotHold(format!("TIFF encoding failed: {other}")),
        })
    })
}

fn malformed(message: impl std::fmt::Display) -> ReadErrorKind {
    ReadErrorKind::Malformed(message.to_string())
}

fn read_inner(path: &Path) -> Result<ThicknessMap, ReadErrorKind> {
    let (file, _) = open_input(path)?;
    let mut decoder = Decoder::new(BufReader::new(file))
        .map_err(|e| malformed(format!("not a TIFF map ({e})")))?
        .with_limits(Limits::unlimited());
    let description = decoder
        .get_tag_ascii_string(Tag::ImageDescription)
        .map_err(|_| malformed("TIFF without treadmap map metadata (no ImageDescription)"))?;
    let info: MapInfo = serde_json::from_str(&description).map_err(|e| {
        malformed(format!(
            "TIFF is not a treadmap map (metadata does not parse: {e})"
        ))
    })?;
    if info.format != MAP_FORMAT_NAME {
        return Err(malformed(format!(
            "TIFF is not a treadmap map (format `{}`)",
            info.format
        )));
    }
    if info.format_version < MAP_FORMAT_VERSION {
        return Err(malformed(format!(
            "map format version {} is older than this treadmap reads ({MAP_FORMAT_VERSION}): bake it again",
            info.format_version
        )));
    }
    if info.format_version > MAP_FORMAT_VERSION {
        return Err(malformed(format!(
            "map format version {} is newer than this treadmap reads ({MAP_FORMAT_VERSION}); update treadmap",
            info.format_version
        )));
    }
    let grid = info.grid;
    let (w, h) = decoder
        .dimensions()
        .map_err(|e| malformed(format!("TIFF: {e}")))?;
    if (w as usize, h as usize) != (grid.n_u, grid.n_v) {
        return Err(malformed(format!(
            "image is {w} × {h} but the metadata says {} × {}",
            grid.n_u, grid.n_v
        )));
    }
    let thickness = match decoder
        .read_image()
        .map_err(|e| malformed(format!("thickness page: {e}")))?
    {
        DecodingResult::F32(v) if v.len() == grid.len() => flip_rows(&v, grid.n_u),
        _ => return Err(malformed("thickness page is not 32-bit float")),
    };
    if !decoder.more_images() {
        return Err(malformed("the cell status page is missing"));
    }
    decoder
        .next_image()
        .map_err(|e| malformed(format!("status page: {e}")))?;
    let codes = match decoder
        .read_image()
        .map_err(|e| malformed(format!("status page: {e}")))?
    {
        DecodingResult::U8(v) if v.len() == grid.len() => flip_rows(&v, grid.n_u),
        _ => return Err(malformed("status page is not 8-bit")),
    };
    let status = codes
        .iter()
        .map(|&c| {
            CellStatus::from_code(c).ok_or_else(|| malformed(format!("unknown cell status {c}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut axes: Vec<Vec<f32>> = Vec::with_capacity(3);
    for name in ["x", "y", "z"] {
        if !decoder.more_images() {
            return Err(malformed(format!(
                "the reference inner surface page ({name}) is missing"
            )));
        }
        decoder
            .next_image()
            .map_err(|e| malformed(format!("inner surface {name} page: {e}")))?;
        match decoder
            .read_image()
            .map_err(|e| malformed(format!("inner surface {name} page: {e}")))?
        {
            DecodingResult::F32(v) if v.len() == grid.len() => axes.push(flip_rows(&v, grid.n_u)),
            _ => {
                return Err(malformed(format!(
                    "inner surface {name} page is not 32-bit float"
                )));
            }
        }
    }
    let inner = (0..grid.len())
        .map(|k| [axes[0][k], axes[1][k], axes[2][k]])
        .collect();
    Ok(ThicknessMap {
        info,
        thickness,
        status,
        inner,
    })
}

/// Reads a map written by [`write_map`].
pub fn read_map(path: &Path) -> Result<ThicknessMap, ReadError> {
    read_inner(path).map_err(|k| k.at(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use treadmap::bake::{MapStats, SourceFile, map_stats};
    use treadmap::chart::{ChartGrid, NormalMode, SectionPole, TagChartPosition};

    pub(crate) fn sample_map() -> ThicknessMap {
        let grid = ChartGrid {
            du: 0.998,
            dv: 1.0,
            n_u: 37,
            n_v: 11,
            v_first: -5.0,
            circumference: 37.0 * 0.998,
        };
        let status: Vec<CellStatus> = (0..grid.len())
            .map(|k| match k % 7 {
                0 => CellStatus::Filled,
                1 if k / grid.n_u == 0 => CellStatus::Cut,
                _ => CellStatus::Measured,
            })
            .collect();
        let thickness: Vec<f32> = (0..grid.len())
            .map(|k| {
                if status[k] == CellStatus::Cut {
                    f32::NAN
                } else {
                    12.0 + (k as f32 * 0.123_456_7).sin()
                }
            })
            .collect();
        let stats: MapStats = map_stats(&thickness, &status);
        ThicknessMap {
            info: MapInfo {
                format: MAP_FORMAT_NAME.into(),
                format_version: MAP_FORMAT_VERSION,
                tool_version: "0.1.0".into(),
                units: "mm".into(),
                grid,
                normal_mode: NormalMode::InPlane,
                neutral_offset_mm: 4.5,
                section_pole: SectionPole { rho: 250.0, z: 0.0 },
                smoothing_mm: 1.0,
                knot_spacing_mm: 1.0,
                denoise: Some(treadmap::bake::DenoiseSummary {
                    noise_mm: 0.11,
                    radius_mm: 3.0,
                    smoothed: 900,
                    planar: 700,
                    kept: 100,
                    rms_change_mm: 0.1,
                }),
                max_thickness_mm: 99.0,
                centreline_radius_mm: 330.25,
                frame_rms_mm: 0.1,
                wheel_from_scanner: [
                    [1.0, 0.0, 0.0, 5.0],
                    [0.0, 1.0, 0.0, -2.0],
                    [0.0, 0.0, 1.0, 0.5],
                    [0.0, 0.0, 0.0, 1.0],
                ],
                tags: vec![
                    TagChartPosition {
                        id: 0,
                        u: 0.0,
                        v: 0.0,
                        normal_offset_mm: -0.2,
                        used: true,
                        position: [330.25, 0.0, 0.1],
                    },
                    TagChartPosition {
                        id: 1,
                        u: 20.5,
                        v: f64::NAN,
                        normal_offset_mm: f64::NAN,
                        used: false,
                        position: [329.0, 20.5, -0.3],
                    },
                ],
                sources: vec![SourceFile {
                    role: "inner".into(),
                    name: "inner.ply".into(),
                    sha256: "00".repeat(32),
                    bytes: 1234,
                }],
                stats,
            },
            inner: (0..grid.len())
                .map(|k| {
                    if k % 11 == 3 {
                        [f32::NAN; 3]
                    } else {
                        [300.0 + k as f32 * 0.01, -(k as f32) * 0.5, 0.25 * k as f32]
                    }
                })
                .collect(),
            thickness,
            status,
        }
    }

    #[test]
    fn map_round_trips_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.tif");
        let map = sample_map();
        write_map(&path, &map).unwrap();
        let back = read_map(&path).unwrap();
        assert_eq!(back.status, map.status);
        for (a, b) in back.inner.iter().flatten().zip(map.inner.iter().flatten()) {
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        }
        for (a, b) in back.thickness.iter().zip(&map.thickness) {
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        }
        assert_eq!(back.info.grid, map.info.grid);
        assert_eq!(back.info.tags[0], map.info.tags[0]);
        assert!(back.info.tags[1].v.is_nan());
        assert_eq!(back.info.sources, map.info.sources);
        assert_eq!(back.info.wheel_from_scanner, map.info.wheel_from_scanner);
        assert_eq!(back.info.normal_mode, NormalMode::InPlane);
        // The top image row is the highest v: the first value of the file is the map's last row.
        let mut decoder = Decoder::new(std::fs::File::open(&path).unwrap()).unwrap();
        let DecodingResult::F32(raw) = decoder.read_image().unwrap() else {
            panic!("float page")
        };
        let last_row = (map.info.grid.n_v - 1) * map.info.grid.n_u;
        assert_eq!(raw[0].to_bits(), map.thickness[last_row].to_bits());
    }

    #[test]
    fn not_a_map_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("photo.tif");
        let mut bytes = std::io::Cursor::new(Vec::new());
        TiffEncoder::new(&mut bytes)
            .unwrap()
            .write_image::<Gray8>(2, 2, &[0, 1, 2, 3])
            .unwrap();
        std::fs::write(&path, bytes.into_inner()).unwrap();
        let err = read_map(&path).unwrap_err().to_string();
        assert!(
            err.contains("not a treadmap map") || err.contains("no ImageDescription"),
            "{err}"
        );
        std::fs::write(&path, b"II*\0garbage").unwrap();
        assert!(read_map(&path).is_err());
        let exr = dir.path().join("map.exr");
        let err = write_map(&exr, &sample_map()).unwrap_err().to_string();
        assert!(err.contains(".tif"), "{err}");
        assert!(!exr.exists());
    }

    #[test]
    fn preview_is_drawn() {
        let map = sample_map();
        let image = crate::map::render_map_preview(&map, "map.tif").unwrap();
        assert!(image.width > 300 && image.height > 150);
        crate::image::keep_picture("map_preview_sample.png", &image);
    }
}
