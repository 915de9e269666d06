//! Tread thickness map files: a 32-bit float TIFF (thickness, mm) with a second page for
//! the cell status, and the chart as JSON in the first page's ImageDescription; plus the
//! colour-mapped PNG preview.

mod hash;
mod preview;
mod tiff_file;

pub use hash::{FileDigest, sha256_file};
pub use preview::{render_map_preview, write_map_preview};
pub use tiff_file::{is_map_path, read_map, write_map};
