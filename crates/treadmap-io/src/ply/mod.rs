//! PLY (Stanford polygon format): the format photogrammetry tools, CloudCompare and MeshLab
//! exchange scans in.

mod header;
mod read;
mod write;

pub use header::{
    Element, Header, PlyEncoding, Property, PropertyKind, parse_scalar_type, scalar_type_name,
};
pub use read::{PlyFile, read_ply};
pub(crate) use write::write_number;
pub use write::{PlyWriteOptions, write_ply};
