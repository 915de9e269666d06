use crate::atomic::write_bytes_atomically;
use crate::error::WriteError;
use std::path::Path;

/// An 8-bit RGB picture, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    /// `width × height × 3` bytes.
    pub pixels: Vec<u8>,
}

impl RgbImage {
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> RgbImage {
        let mut pixels = Vec::with_capacity(width as usize * height as usize * 3);
        for _ in 0..width as usize * height as usize {
            pixels.extend_from_slice(&background);
        }
        RgbImage {
            width,
            height,
            pixels,
        }
    }

    /// A grey picture from `luminance` (0 black … 1 white, rows top to bottom), e.g. a
    /// scanned ink print.
    pub fn from_luminance(width: usize, height: usize, luminance: &[f32]) -> RgbImage {
        let mut image = RgbImage::new(width as u32, height as u32, [255; 3]);
        for (pixel, &l) in image.pixels.chunks_mut(3).zip(luminance) {
            pixel.fill((l * 255.0).round() as u8);
        }
        image
    }

    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }
}

/// PNG bytes of `image`. Fast compression: the default level took over a second on a
/// 3600×1200 map preview for files only ~10 % smaller (CRATES.md).
pub fn encode_png(image: &RgbImage) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, image.width, image.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        // Writing into a Vec cannot fail for a consistent image.
        let mut writer = encoder
            .write_header()
            .expect("PNG header into memory cannot fail");
        writer
            .write_image_data(&image.pixels)
            .expect("pixel buffer matches the declared size");
    }
    out
}

/// Writes `image` as a PNG, atomically.
pub fn write_png(path: &Path, image: &RgbImage) -> Result<(), WriteError> {
    write_bytes_atomically(path, &encode_png(image))
}
