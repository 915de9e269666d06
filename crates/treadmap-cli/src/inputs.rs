//! Reading the inputs every command shares, in millimetres: a scan or a tag list in metres is
//! refused with the hint that converts it (SPEC §3), unless `--units` says how to scale it.

use anyhow::{Result, bail};
use std::path::Path;
use treadmap::units::{LengthUnit, guess_units};
use treadmap::{Bounds, TagSet, TriangleMesh, is_finite_point};
use treadmap_io::NonFinitePoints;

/// What the user can do about data that is not in mm, as the refusal says it.
#[derive(Clone, Copy, Debug)]
pub enum UnitsFix {
    /// The command takes `--units` (apply, bake).
    PassUnits,
    /// The command has no `--units`: `treadmap convert` first (compare, split).
    Convert,
    /// Not a scan `convert` reads (a section curve): scale it.
    Scale,
}

/// Refuses data whose size says it is not in mm (a tyre 0.8 across is in metres), with the
/// fix that suits the command.
pub fn refuse_non_mm(path: &Path, bounds: Option<Bounds>, fix: UnitsFix) -> Result<()> {
    if let Some(guess) = bounds.as_ref().map(guess_units)
        && !guess.is_millimetres()
    {
        let (file, unit) = (path.display(), guess.unit.symbol());
        let fix = match fix {
            UnitsFix::PassUnits => format!(
                "pass --units {unit} (or convert it: treadmap convert {file} OUT --units {unit})"
            ),
            UnitsFix::Convert => {
                format!("convert it first (treadmap convert {file} OUT.ply --units {unit})")
            }
            UnitsFix::Scale => "scale it to millimetres (treadmap works in mm)".to_string(),
        };
        bail!(
            "{file}: is {:.3} across, which looks like {} rather than mm; {fix}",
            guess.largest_extent,
            guess.unit.plural_name(),
        );
    }
    Ok(())
}

/// The scan at `path`, read with `non_finite`; refused when it has no vertex.
fn read_vertices(path: &Path, non_finite: NonFinitePoints) -> Result<TriangleMesh> {
    let mesh = treadmap_io::read_scan_with(path, non_finite)?.mesh;
    if mesh.vertices.is_empty() {
        bail!("{}: no vertices", path.display());
    }
    Ok(mesh)
}

/// `mesh` scaled to mm by `units` when given; refused when its `bounds` look like another
/// unit otherwise.
fn in_mm(
    path: &Path,
    mut mesh: TriangleMesh,
    bounds: Option<Bounds>,
    units: Option<LengthUnit>,
    fix: UnitsFix,
) -> Result<TriangleMesh> {
    match units {
        Some(u) => mesh.vertices.scale(u.millimetres_per_unit()),
        None => refuse_non_mm(path, bounds, fix)?,
    }
    Ok(mesh)
}

/// A scan in mm: scaled by `units` when given, refused when it looks like metres otherwise.
pub fn read_scan_mm(path: &Path, units: Option<LengthUnit>) -> Result<TriangleMesh> {
    let mesh = read_vertices(path, NonFinitePoints::Refuse)?;
    let bounds = mesh.vertices.bounds();
    in_mm(path, mesh, bounds, units, UnitsFix::PassUnits)
}

/// A camera's cloud in mm, likewise, its points with a NaN or infinite coordinate kept for
/// the estimator to leave out and count: an organized cloud (one point per pixel, as
/// structured-light, stereo and DIC systems export) marks its unmatched pixels so. A cloud
/// without a single finite point is refused.
pub fn read_cloud_mm(path: &Path, units: Option<LengthUnit>) -> Result<TriangleMesh> {
    let mesh = read_vertices(path, NonFinitePoints::Keep)?;
    let Some(bounds) = Bounds::of_points(mesh.positions().iter().filter(|p| is_finite_point(p)))
    else {
        bail!(
            "{}: none of its {} points has finite coordinates (all NaN or infinite)",
            path.display(),
            mesh.vertices.len()
        );
    };
    in_mm(path, mesh, Some(bounds), units, UnitsFix::PassUnits)
}

/// A measured surface of the loaded tyre (a camera's or scanner's view of its outside, to
/// validate against) in mm, likewise: its vertices with a NaN or infinite coordinate (an
/// organized scan's unmatched pixels) are left out, with the faces that use them. Also how
/// many vertices went.
pub fn read_measured_mm(
    path: &Path,
    units: Option<LengthUnit>,
    fix: UnitsFix,
) -> Result<(TriangleMesh, usize)> {
    let mesh = read_vertices(path, NonFinitePoints::Keep)?;
    let given = mesh.vertices.len();
    let mesh = finite_only(path, mesh)?;
    let left_out = given - mesh.vertices.len();
    let bounds = mesh.vertices.bounds();
    Ok((in_mm(path, mesh, bounds, units, fix)?, left_out))
}

/// `mesh` (read from `path`) without its vertices that have a NaN or infinite coordinate and
/// the faces that use them; refused when no vertex is left.
pub fn finite_only(path: &Path, mesh: TriangleMesh) -> Result<TriangleMesh> {
    let given = mesh.vertices.len();
    let mesh = if mesh.vertices.first_non_finite().is_some() {
        mesh.without_non_finite()
    } else {
        mesh
    };
    if mesh.vertices.is_empty() {
        bail!(
            "{}: none of its {given} vertices has finite coordinates",
            path.display()
        );
    }
    Ok(mesh)
}

/// A tag list in mm, likewise.
pub fn read_tags_mm(path: &Path, units: Option<LengthUnit>) -> Result<TagSet> {
    let mut tags = treadmap_io::read_tags(path)?;
    match units {
        Some(u) => tags.scale(u.millimetres_per_unit()),
        // A few tags can span little; only a spread that no tyre has in mm is metres.
        None if tags.len() >= 2 => refuse_non_mm(path, tags.bounds(), UnitsFix::PassUnits)?,
        None => {}
    }
    Ok(tags)
}
