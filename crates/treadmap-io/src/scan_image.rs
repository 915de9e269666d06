//! Scanned pictures of painted sections: PNG in (grey, RGB, with or without alpha, palette;
//! 8 or 16 bit), grey levels out in [0, 1]; the resolution from the file's pHYs chunk when it
//! has one. Grey PNG out, for synthetic scans.

use crate::atomic::write_bytes_atomically;
use crate::error::{ReadError, ReadErrorKind, WriteError};
use std::io::BufReader;
use std::path::Path;
use treadmap::section::extract::GreyImage;

/// Metres per inch, for the pHYs chunk (pixels per metre).
const METRES_PER_INCH: f64 = 0.0254;
/// Rec. 709 luma weights, for colour scans.
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];
/// Largest picture accepted (pixels): a 600 dpi scan of an A3 bed is 70 M.
const MAX_PIXELS: u64 = 400_000_000;

/// A scanned picture and the resolution its file states, if any.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanImage {
    pub image: GreyImage,
    /// Dots per inch from the file (pHYs in pixels per metre), when it gives one.
    pub dpi: Option<f64>,
}

/// Reads a PNG scan as grey levels in [0, 1] (colour is reduced to luma; alpha is ignored).
pub fn read_scan_image(path: &Path) -> Result<ScanImage, ReadError> {
    (|| {
        let (file, _) = crate::open_input(path)?;
        let is_png = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        if !is_png {
            return Err(ReadErrorKind::malformed(
                "scans are read from PNG files (convert TIFF or JPEG scans to PNG first)",
            ));
        }
        decode(BufReader::new(file))
    })()
    .map_err(|k| k.at(path))
}

fn decode<R: std::io::BufRead + std::io::Seek>(reader: R) -> Result<ScanImage, ReadErrorKind> {
    let bad = |e: png::DecodingError| ReadErrorKind::malformed(format!("not a readable PNG: {e}"));
    let mut decoder = png::Decoder::new(reader);
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(bad)?;
    let (w, h) = (reader.info().width as u64, reader.info().height as u64);
    if w * h > MAX_PIXELS {
        return Err(ReadErrorKind::malformed(format!(
            "{w} × {h} pixels is more than this tool reads ({MAX_PIXELS}); scan at a lower dpi"
        )));
    }
    let dpi = reader.info().pixel_dims.and_then(|d| {
        (d.unit == png::Unit::Meter && d.xppu > 0).then_some(d.xppu as f64 * METRES_PER_INCH)
    });
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| ReadErrorKind::malformed("picture too large"))?;
    let mut buf = vec![0u8; size];
    let frame = reader.next_frame(&mut buf).map_err(bad)?;
    let channels = frame.color_type.samples();
    let sixteen = frame.bit_depth == png::BitDepth::Sixteen;
    let (width, height) = (frame.width as usize, frame.height as usize);
    let sample = |row: &[u8], k: usize| -> f64 {
        if sixteen {
            u16::from_be_bytes([row[2 * k], row[2 * k + 1]]) as f64 / 65535.0
        } else {
            row[k] as f64 / 255.0
        }
    };
    let mut pixels = Vec::with_capacity(width * height);
    for y in 0..height {
        let row = &buf[y * frame.line_size..(y + 1) * frame.line_size];
        for x in 0..width {
            let base = x * channels;
            let grey = if channels >= 3 {
                (0..3).map(|c| LUMA[c] * sample(row, base + c)).sum()
            } else {
                sample(row, base)
            };
            pixels.push(grey as f32);
        }
    }
    Ok(ScanImage {
        image: GreyImage {
            width,
            height,
            pixels,
        },
        dpi,
    })
}

/// PNG bytes of a grey picture (8 bit), with its resolution when given.
pub fn encode_grey_png(image: &GreyImage, dpi: Option<f64>) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, image.width as u32, image.height as u32);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        if let Some(dpi) = dpi {
            let ppm = (dpi / METRES_PER_INCH).round() as u32;
            encoder.set_pixel_dims(Some(png::PixelDimensions {
                xppu: ppm,
                yppu: ppm,
                unit: png::Unit::Meter,
            }));
        }
        let bytes: Vec<u8> = image
            .pixels
            .iter()
            .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect();
        // Writing into a Vec cannot fail for a consistent image.
        let mut writer = encoder
            .write_header()
            .expect("PNG header into memory cannot fail");
        writer
            .write_image_data(&bytes)
            .expect("pixel buffer matches the declared size");
    }
    out
}

/// Writes a grey picture as an 8-bit PNG, atomically.
pub fn write_grey_png(path: &Path, image: &GreyImage, dpi: Option<f64>) -> Result<(), WriteError> {
    write_bytes_atomically(path, &encode_grey_png(image, dpi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn grey_png_round_trip_keeps_levels_and_dpi() {
        let image = GreyImage {
            width: 3,
            height: 2,
            pixels: vec![0.0, 0.5, 1.0, 0.25, 0.75, 0.1],
        };
        let bytes = encode_grey_png(&image, Some(300.0));
        let back = decode(Cursor::new(bytes)).unwrap();
        assert_eq!((back.image.width, back.image.height), (3, 2));
        for (a, b) in back.image.pixels.iter().zip(&image.pixels) {
            assert!((a - b).abs() <= 0.5 / 255.0 + 1e-6);
        }
        // 300 dpi is stored as whole pixels per metre: 11811, i.e. 299.9994 dpi.
        assert!((back.dpi.unwrap() - 300.0).abs() < 0.01);
    }

    #[test]
    fn not_a_png_is_refused() {
        let err = decode(Cursor::new(b"GIF89a".to_vec())).unwrap_err();
        assert!(err.to_string().contains("not a readable PNG"), "{err}");
    }
}
