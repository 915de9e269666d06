//! Pictures: colour-mapped rasters (maps, heat maps, footprints) with axes in mm, a colour bar
//! and a scale bar, rendered with plotters and a bundled font (no fontconfig, no system fonts),
//! and PNG encoding tuned for speed.

mod colour;
mod font;
mod heatmap;
mod png_out;

pub use colour::ColourScale;
pub use font::{FONT_FAMILY, register_fonts};
pub use heatmap::{Heatmap, RenderError, render_heatmap};
pub use png_out::{RgbImage, encode_png, write_png};

/// Environment variable naming a folder where tests leave the pictures they draw, so they can
/// be looked at (`TREADMAP_KEEP_PICTURES=/tmp/pictures cargo test`).
pub const KEEP_PICTURES_ENV: &str = "TREADMAP_KEEP_PICTURES";

/// Writes `image` into the folder named by [`KEEP_PICTURES_ENV`], when it is set (tests only
/// call this; failures to write are ignored, the picture is a courtesy).
pub fn keep_picture(name: &str, image: &RgbImage) {
    if let Some(dir) = std::env::var_os(KEEP_PICTURES_ENV) {
        let dir = std::path::PathBuf::from(dir);
        let _ = std::fs::create_dir_all(&dir);
        let _ = write_png(&dir.join(name), image);
    }
}
