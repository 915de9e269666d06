//! Reading the inputs every command shares, in millimetres: a scan or a tag list in metres is
//! refused with the hint that converts it (SPEC §3), unless `--units` says how to scale it.

use anyhow::{Result, bail};
use std::path::Path;
use treadmap::units::{LengthUnit, guess_units};
use treadmap::{Bounds, TagSet, TriangleMesh};

/// Refuses data whose size says it is not in mm (a tyre 0.8 across is in metres).
pub fn refuse_non_mm(path: &Path, bounds: Option<Bounds>) -> Result<()> {
    if let Some(guess) = bounds.as_ref().map(guess_units)
        && !guess.is_millimetres()
    {
        bail!(
            "{}: is {:.3} across, which looks like {} rather than mm; pass --units {} (or convert it: \
treadmap convert {} OUT --units {})",
            path.display(),
            guess.largest_extent,
            if guess.unit == LengthUnit::Metre {
                "metres".to_string()
            } else {
                guess.unit.to_string()
            },
            guess.unit.symbol(),
            path.display(),
            guess.unit.symbol()
        );
    }
    Ok(())
}

/// A scan in mm: scaled by `units` when given, refused when it looks like metres otherwise.
pub fn read_scan_mm(path: &Path, units: Option<LengthUnit>) -> Result<TriangleMesh> {
    let mut mesh = treadmap_io::read_scan(path)?.mesh;
    if mesh.vertices.is_empty() {
        bail!("{}: no vertices", path.display());
    }
    match units {
        Some(u) => mesh.vertices.scale(u.millimetres_per_unit()),
        None => refuse_non_mm(path, mesh.vertices.bounds())?,
    }
    Ok(mesh)
}

/// A tag list in mm, likewise.
pub fn read_tags_mm(path: &Path, units: Option<LengthUnit>) -> Result<TagSet> {
    let mut tags = treadmap_io::read_tags(path)?;
    match units {
        Some(u) => tags.scale(u.millimetres_per_unit()),
        // A few tags can span little; only a spread that no tyre has in mm is metres.
        None if tags.len() >= 2 => refuse_non_mm(path, tags.bounds())?,
        None => {}
    }
    Ok(tags)
}
