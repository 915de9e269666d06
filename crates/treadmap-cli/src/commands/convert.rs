//! `treadmap convert IN OUT`: any scan format to any other, keeping what the target can hold;
//! `--units` rescales to millimetres on the way.

use crate::inputs::finite_only;
use crate::paths::ensure_not_input;
use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use treadmap::ScalarType;
use treadmap::units::{LengthUnit, guess_units};
use treadmap_io::{FileKind, NonFinitePoints, PlyEncoding, WriteOptions};

#[derive(Clone, Copy, ValueEnum)]
enum Encoding {
    Ascii,
    Binary,
    BinaryBe,
}

#[derive(Clone, Copy, ValueEnum)]
enum Precision {
    Float,
    Double,
}

#[derive(Args)]
pub struct ConvertArgs {
    /// Input scan (or tag list).
    input: PathBuf,
    /// Output file; its extension picks the format (.ply, .obj, .stl, .xyz, .csv, .txt).
    output: PathBuf,
    /// Units of the input; coordinates are scaled to millimetres (m, cm, mm, in).
    #[arg(long, value_parser = parse_unit)]
    units: Option<LengthUnit>,
    /// PLY encoding of the output (default: as the input, binary for other inputs).
    #[arg(long, value_enum)]
    ply_encoding: Option<Encoding>,
    /// Coordinate precision in the output PLY (default: as the input).
    #[arg(long, value_enum)]
    precision: Option<Precision>,
    /// Leave out the vertices with a NaN or infinite coordinate (an organized scan's
    /// unmatched pixels) and the faces that use them, instead of refusing the file.
    #[arg(long)]
    drop_non_finite: bool,
}

fn parse_unit(s: &str) -> Result<LengthUnit, String> {
    s.parse()
}

pub fn run(args: ConvertArgs) -> Result<()> {
    ensure_not_input(&args.output, &[&args.input])?;
    let factor = args.units.map_or(1.0, LengthUnit::millimetres_per_unit);
    if FileKind::detect(&args.input)? == FileKind::Tags {
        let mut tags = treadmap_io::read_tags(&args.input)?;
        tags.scale(factor);
        if FileKind::detect(&args.output).ok() != Some(FileKind::Tags)
            && !args
                .output
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        {
            bail!(
                "{}: a tag list converts to a .csv tag list only",
                args.output.display()
            );
        }
        treadmap_io::write_tags(&args.output, &tags)?;
        println!("wrote {}: {} tags", args.output.display(), tags.len());
        return Ok(());
    }
    let non_finite = if args.drop_non_finite {
        NonFinitePoints::Keep
    } else {
        NonFinitePoints::Refuse
    };
    let mut scan = treadmap_io::read_scan_with(&args.input, non_finite)?;
    let (vertices_read, faces_read) = (scan.mesh.vertices.len(), scan.mesh.faces.len());
    if args.drop_non_finite {
        scan.mesh = finite_only(&args.input, std::mem::take(&mut scan.mesh))?;
    }
    if factor != 1.0 {
        scan.mesh.vertices.scale(factor);
    }
    let mut options = WriteOptions::like_source(&scan.source);
    if factor != 1.0 && options.position_type.is_integer() {
        options.position_type = ScalarType::F64;
    }
    if let Some(e) = args.ply_encoding {
        options.ply_encoding = match e {
            Encoding::Ascii => PlyEncoding::Ascii,
            Encoding::Binary => PlyEncoding::BinaryLittleEndian,
            Encoding::BinaryBe => PlyEncoding::BinaryBigEndian,
        };
    }
    if let Some(p) = args.precision {
        options.position_type = match p {
            Precision::Float => ScalarType::F32,
            Precision::Double => ScalarType::F64,
        };
    }
    let report = treadmap_io::write_scan(&args.output, &scan.mesh, &options)?;
    println!(
        "wrote {}: {} vertices, {} faces",
        args.output.display(),
        scan.mesh.vertices.len(),
        scan.mesh.faces.len()
    );
    let dropped_vertices = vertices_read - scan.mesh.vertices.len();
    if dropped_vertices > 0 {
        let faces = match faces_read - scan.mesh.faces.len() {
            0 => String::new(),
            n => format!(", and the {n} faces that used them"),
        };
        println!("  left out {dropped_vertices} vertices with non-finite coordinates{faces}");
    }
    if !report.dropped.is_empty() {
        println!(
            "  not kept (the format cannot hold them): {}",
            report.dropped.join(", ")
        );
    }
    if let Some(guess) = scan.mesh.vertices.bounds().as_ref().map(guess_units)
        && !guess.is_millimetres()
    {
        eprintln!(
            "warning: {}: the result is {:.3} across, which looks like {} rather than mm; \
pass --units {} to convert",
            args.output.display(),
            guess.largest_extent,
            guess.unit,
            guess.unit
        );
    }
    Ok(())
}
