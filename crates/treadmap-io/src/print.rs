//! Scanned ink prints: any PNG (grey, RGB, palette, with or without alpha, 1–16 bits) read as
//! grey levels for thresholding, with the resolution the file records, if any.

use crate::error::{ReadError, ReadErrorKind};
use std::io::BufReader;
use std::path::Path;
use treadmap::contact::PrintScan;

/// Largest decoded image accepted: an A3 sheet scanned at 600 dpi in 16-bit RGB is ~1.3 GB.
const MAX_DECODED_BYTES: usize = 2 << 30;
const INCHES_PER_METRE: f64 = 1.0 / 0.0254;
/// Rec. 709 luma weights.
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// A print scan and what its file says about its resolution.
#[derive(Clone, Debug, PartialEq)]
pub struct PrintImage {
    pub scan: PrintScan,
    /// Dots per inch from the PNG `pHYs` chunk, when it gives them in metres.
    pub recorded_dpi: Option<f64>,
}

/// Reads a PNG print scan as grey levels (transparent pixels count as white paper).
pub fn read_print(path: &Path) -> Result<PrintImage, ReadError> {
    read_print_inner(path).map_err(|k| k.at(path))
}

fn read_print_inner(path: &Path) -> Result<PrintImage, ReadErrorKind> {
    let (file, _) = crate::open_input(path)?;
    let mut decoder = png::Decoder::new_with_limits(
        BufReader::new(file),
        png::Limits {
            bytes: MAX_DECODED_BYTES,
        },
    );
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| match e {
        png::DecodingError::Format(_) => ReadErrorKind::malformed(format!(
            "not a readable PNG image ({e}); save the scan as PNG"
        )),
        other => ReadErrorKind::malformed(format!("cannot decode the PNG: {other}")),
    })?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| ReadErrorKind::malformed("the image is too large to decode"))?;
    let mut buffer = vec![0u8; size];
    let frame = reader
        .next_frame(&mut buffer)
        .map_err(|e| ReadErrorKind::Truncated(format!("cannot decode the PNG image data: {e}")))?;
    let recorded_dpi = reader.info().pixel_dims.and_then(|d| {
        (d.unit == png::Unit::Meter && d.xppu > 0).then(|| d.xppu as f64 / INCHES_PER_METRE)
    });
    let (width, height) = (frame.width as usize, frame.height as usize);
    let channels = frame.color_type.samples();
    let wide = frame.bit_depth == png::BitDepth::Sixteen;
    let max = if wide { 65535.0 } else { 255.0 };
    let data = &buffer[..frame.buffer_size()];
    let stride = frame.line_size;
    let sample = |row: &[u8], i: usize| -> f64 {
        if wide {
            u16::from_be_bytes([row[2 * i], row[2 * i + 1]]) as f64 / max
        } else {
            row[i] as f64 / max
        }
    };
    let mut luminance = Vec::with_capacity(width * height);
    for r in 0..height {
        let row = &data[r * stride..(r + 1) * stride];
        for c in 0..width {
            let base = c * channels;
            let (grey, alpha) = match frame.color_type {
                png::ColorType::Grayscale => (sample(row, base), 1.0),
                png::ColorType::GrayscaleAlpha => (sample(row, base), sample(row, base + 1)),
                png::ColorType::Rgb | png::ColorType::Rgba => {
                    let grey = (0..3).map(|k| LUMA[k] * sample(row, base + k)).sum::<f64>();
                    let alpha = if frame.color_type == png::ColorType::Rgba {
                        sample(row, base + 3)
                    } else {
                        1.0
                    };
                    (grey, alpha)
                }
                // EXPAND turns palettes into RGB(A).
                png::ColorType::Indexed => {
                    return Err(ReadErrorKind::malformed("palette image was not expanded"));
                }
            };
            // Over white paper.
            luminance.push((grey * alpha + (1.0 - alpha)) as f32);
        }
    }
    Ok(PrintImage {
        scan: PrintScan {
            width,
            height,
            luminance,
        },
        recorded_dpi,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_png(
        path: &Path,
        (w, h): (u32, u32),
        colour: png::ColorType,
        depth: png::BitDepth,
        data: &[u8],
        dpi: Option<u32>,
    ) {
        let file = std::fs::File::create(path).unwrap();
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w, h);
        encoder.set_color(colour);
        encoder.set_depth(depth);
        if let Some(dpi) = dpi {
            encoder.set_pixel_dims(Some(png::PixelDimensions {
                xppu: (dpi as f64 * INCHES_PER_METRE).round() as u32,
                yppu: (dpi as f64 * INCHES_PER_METRE).round() as u32,
                unit: png::Unit::Meter,
            }));
        }
        encoder
            .write_header()
            .unwrap()
            .write_image_data(data)
            .unwrap();
    }

    #[test]
    fn grey_rgb_alpha_and_sixteen_bit() {
        let dir = tempfile::tempdir().unwrap();
        let grey = dir.path().join("grey.png");
        write_png(
            &grey,
            (2, 1),
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &[0, 255],
            Some(300),
        );
        let image = read_print(&grey).unwrap();
        assert_eq!(image.scan.luminance, vec![0.0, 1.0]);
        assert!((image.recorded_dpi.unwrap() - 300.0).abs() < 0.1);

        let rgba = dir.path().join("rgba.png");
        write_png(
            &rgba,
            (2, 1),
            png::ColorType::Rgba,
            png::BitDepth::Eight,
            &[0, 0, 0, 255, 0, 0, 0, 0],
            None,
        );
        let image = read_print(&rgba).unwrap();
        assert_eq!(image.scan.luminance, vec![0.0, 1.0], "transparent is paper");
        assert_eq!(image.recorded_dpi, None);

        let wide = dir.path().join("wide.png");
        write_png(
            &wide,
            (1, 1),
            png::ColorType::Grayscale,
            png::BitDepth::Sixteen,
            &[0x80, 0x00],
            None,
        );
        let image = read_print(&wide).unwrap();
        assert!((image.scan.luminance[0] - 0.5).abs() < 1e-4);
    }

    #[test]
    fn not_a_png_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("print.png");
        std::fs::write(&path, b"this is text, not an image").unwrap();
        let err = read_print(&path).unwrap_err().to_string();
        assert!(err.contains("print.png") && err.contains("PNG"), "{err}");
    }
}
