//! `treadmap split`: one photogrammetry mesh of the whole tyre → its inner and outer
//! surfaces (faces seen from the cavity vs the rest), using the frame from the tags.

use crate::inputs::{UnitsFix, refuse_non_mm};
use crate::paths::ensure_not_input;
use anyhow::{Result, anyhow, bail};
use clap::Args;
use std::path::PathBuf;
use treadmap::scan::split_full_tyre;
use treadmap_io::WriteOptions;

#[derive(Args)]
pub struct SplitArgs {
    /// Full-tyre mesh (PLY, OBJ, STL), mm.
    #[arg(long)]
    mesh: PathBuf,
    /// Tag centres on the inner centreline (`id,x,y,z` CSV), mm, same frame as the mesh.
    #[arg(long)]
    tags: PathBuf,
    /// Output inner surface (faces seen from the cavity).
    #[arg(long)]
    inner: PathBuf,
    /// Output outer surface (the rest).
    #[arg(long)]
    outer: PathBuf,
}

pub fn run(args: SplitArgs) -> Result<()> {
    let inputs = [args.mesh.as_path(), args.tags.as_path()];
    ensure_not_input(&args.inner, &inputs)?;
    ensure_not_input(&args.outer, &inputs)?;
    if args.inner == args.outer {
        bail!(
            "{}: --inner and --outer name the same file",
            args.outer.display()
        );
    }
    for out in [&args.inner, &args.outer] {
        if treadmap_io::ScanFormat::from_path(out).is_none() {
            bail!(
                "{}: unknown output type (use .ply, .obj or .stl)",
                out.display()
            );
        }
    }
    let scan = treadmap_io::read_scan(&args.mesh)?;
    let tags = treadmap_io::read_tags(&args.tags)?;
    refuse_non_mm(&args.mesh, scan.mesh.vertices.bounds(), UnitsFix::Convert)?;
    refuse_non_mm(&args.tags, tags.bounds(), UnitsFix::Convert)?;
    let split = split_full_tyre(&scan.mesh, &tags).map_err(|e| {
        let file = if e.is_about_tags() {
            &args.tags
        } else {
            &args.mesh
        };
        anyhow!("{}: {e}", file.display())
    })?;
    let options = WriteOptions::like_source(&scan.source);
    let inner_existed = args.inner.exists();
    treadmap_io::write_scan(&args.inner, &split.inner, &options)?;
    if let Err(e) = treadmap_io::write_scan(&args.outer, &split.outer, &options) {
        // No partial output: a new inner file goes too (an old one was replaced whole).
        if !inner_existed {
            let _ = std::fs::remove_file(&args.inner);
        }
        return Err(e.into());
    }
    let total = scan.mesh.faces.len();
    println!(
        "wrote {}: {} faces ({:.1} %), {}: {} faces",
        args.inner.display(),
        split.inner.faces.len(),
        100.0 * split.inner.faces.len() as f64 / total as f64,
        args.outer.display(),
        split.outer.faces.len()
    );
    println!(
        "  frame: centreline radius {:.2} mm, {} tags used",
        split.frame.centreline_radius,
        split.frame.used_tags().count()
    );
    Ok(())
}
