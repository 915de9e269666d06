//! `treadmap info FILE…`: what a file holds, as a user checking a scan before a run wants to
//! know it — format, counts, bounds, properties, memory and a units guess.

use anyhow::Result;
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use treadmap::bake::MapInfo;
use treadmap::units::{UnitsGuess, guess_units};
use treadmap::{Bounds, ScalarType, is_finite_point};
use treadmap_io::{FileKind, NonFinitePoints, ply::scalar_type_name};

#[derive(Args)]
pub struct InfoArgs {
    /// Files to describe (PLY, OBJ, STL, XYZ/CSV/TXT clouds, tag lists, curves, maps).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Print one JSON object per file instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct PropertyInfo {
    name: String,
    #[serde(rename = "type")]
    scalar_type: &'static str,
    /// Smallest and largest finite value.
    range: Option<(f64, f64)>,
}

#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum Description {
    Scan {
        file: PathBuf,
        format: &'static str,
        vertices: usize,
        /// Vertices with a NaN or infinite coordinate (an organized cloud's unmatched
        /// pixels), left out of the bounds and the area.
        non_finite_points: usize,
        faces: usize,
        polygons_triangulated: usize,
        degenerate_faces: usize,
        bounds: Option<Bounds>,
        has_normals: bool,
        properties: Vec<PropertyInfo>,
        comments: Vec<String>,
        obj_info: Vec<String>,
        ignored: Vec<String>,
        surface_area_mm2: Option<f64>,
        memory_bytes: usize,
        units: Option<UnitsGuess>,
    },
    Tags {
        file: PathBuf,
        tags: usize,
        ids: Vec<u32>,
        bounds: Option<Bounds>,
        units: Option<UnitsGuess>,
    },
    Curve {
        file: PathBuf,
        points: usize,
        polyline_length_mm: f64,
        bounds: Option<Bounds>,
    },
    Map {
        file: PathBuf,
        format: &'static str,
        metadata: Box<MapInfo>,
    },
}

fn describe(path: &Path) -> Result<Description> {
    Ok(match FileKind::detect(path)? {
        FileKind::Scan => {
            // Described as it is: an organized cloud's NaN points are counted, not refused.
            let scan = treadmap_io::read_scan_with(path, NonFinitePoints::Keep)?;
            let cloud = &scan.mesh.vertices;
            let finite = cloud.positions.iter().filter(|p| is_finite_point(p));
            let bounds = Bounds::of_points(finite.clone());
            let non_finite_points = cloud.len() - finite.count();
            // The area of the faces whose corners are all finite (every face, usually).
            let surface_area = if non_finite_points == 0 {
                scan.mesh.area()
            } else {
                scan.mesh.without_non_finite().area()
            };
            let mut properties = vec![PropertyInfo {
                name: "x y z".into(),
                scalar_type: scalar_type_name(scan.source.position_type),
                range: None,
            }];
            if cloud.normals.is_some() {
                properties.push(PropertyInfo {
                    name: "nx ny nz".into(),
                    scalar_type: scalar_type_name(
                        scan.source.normal_type.unwrap_or(ScalarType::F32),
                    ),
                    range: None,
                });
            }
            properties.extend(cloud.fields.iter().map(|f| PropertyInfo {
                name: f.name.clone(),
                scalar_type: scalar_type_name(f.scalar_type),
                range: f.finite_range(),
            }));
            Description::Scan {
                file: path.to_path_buf(),
                format: scan.source.format.describe(),
                vertices: cloud.len(),
                non_finite_points,
                faces: scan.mesh.faces.len(),
                polygons_triangulated: scan.source.polygons_triangulated,
                degenerate_faces: scan.source.degenerate_faces,
                bounds,
                has_normals: cloud.normals.is_some(),
                properties,
                comments: scan.source.comments.clone(),
                obj_info: scan.source.obj_info.clone(),
                ignored: scan.source.ignored.clone(),
                surface_area_mm2: (!scan.mesh.faces.is_empty()).then_some(surface_area),
                memory_bytes: scan.mesh.memory_bytes(),
                units: bounds.as_ref().map(guess_units),
            }
        }
        FileKind::Tags => {
            let tags = treadmap_io::read_tags(path)?;
            let bounds = tags.bounds();
            Description::Tags {
                file: path.to_path_buf(),
                tags: tags.len(),
                ids: tags.iter().map(|t| t.id).collect(),
                bounds,
                units: bounds.as_ref().map(guess_units),
            }
        }
        FileKind::Map => {
            let map = treadmap_io::map::read_map(path)?;
            Description::Map {
                file: path.to_path_buf(),
                format: "TIFF tread thickness map (float32 mm + status page)",
                metadata: Box::new(map.info),
            }
        }
        FileKind::Curve => {
            let curve = treadmap_io::read_curve(path)?;
            let bounds = Bounds::of_points(
                curve
                    .points
                    .iter()
                    .map(|p| treadmap::Point::new(p.x, p.y, 0.0))
                    .collect::<Vec<_>>()
                    .iter(),
            );
            Description::Curve {
                file: path.to_path_buf(),
                points: curve.len(),
                polyline_length_mm: curve.polyline_length(),
                bounds,
            }
        }
    })
}

/// `1234567` → `1,234,567`.
pub fn thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn bytes(n: usize) -> String {
    const MB: f64 = 1024.0 * 1024.0;
    if n as f64 >= MB {
        format!("{:.1} MB", n as f64 / MB)
    } else {
        format!("{:.1} kB", n as f64 / 1024.0)
    }
}

fn bounds_lines(bounds: &Option<Bounds>, out: &mut String) {
    if let Some(b) = bounds {
        out.push_str(&format!(
            "  bounds (mm)  x {:.3} … {:.3}   y {:.3} … {:.3}   z {:.3} … {:.3}\n",
            b.min[0], b.max[0], b.min[1], b.max[1], b.min[2], b.max[2]
        ));
        let [sx, sy, sz] = b.size();
        out.push_str(&format!("  size (mm)    {sx:.3} × {sy:.3} × {sz:.3}\n"));
    }
}

fn units_line(units: &Option<UnitsGuess>, out: &mut String) {
    if let Some(u) = units {
        if u.is_millimetres() {
            out.push_str(&format!(
                "  units        millimetres (largest extent {:.1})\n",
                u.largest_extent
            ));
        } else {
            out.push_str(&format!(
                "  units        looks like {} (largest extent {:.3}); treadmap works in mm: \
`treadmap convert IN OUT --units {}`\n",
                match u.unit.symbol() {
                    "m" => "metres",
                    other => other,
                },
                u.largest_extent,
                u.unit.symbol()
            ));
        }
    }
}

fn render_text(d: &Description) -> String {
    let mut out = String::new();
    match d {
        Description::Scan {
            file,
            format,
            vertices,
            non_finite_points,
            faces,
            polygons_triangulated,
            degenerate_faces,
            bounds,
            properties,
            comments,
            obj_info,
            ignored,
            surface_area_mm2,
            memory_bytes,
            units,
            ..
        } => {
            out.push_str(&format!("{}: {format}\n", file.display()));
            out.push_str(&format!("  vertices     {}\n", thousands(*vertices)));
            if *non_finite_points > 0 {
                out.push_str(&format!(
                    "  non-finite   {} vertices (NaN or infinite coordinates, left out of the \
bounds and area; `apply` leaves them out of a camera cloud, `compare` out of a measured mesh \
and `convert --drop-non-finite` out of a copy, other inputs refuse the file)\n",
                    thousands(*non_finite_points)
                ));
            }
            let mut face_line = format!("  faces        {} triangles", thousands(*faces));
            if *polygons_triangulated > 0 {
                face_line.push_str(&format!(
                    " ({} polygons triangulated)",
                    thousands(*polygons_triangulated)
                ));
            }
            if *degenerate_faces > 0 {
                face_line.push_str(&format!(
                    " ({} degenerate dropped)",
                    thousands(*degenerate_faces)
                ));
            }
            out.push_str(&face_line);
            out.push('\n');
            bounds_lines(bounds, &mut out);
            if let Some(area) = surface_area_mm2 {
                out.push_str(&format!("  area (mm²)   {area:.1}\n"));
            }
            let props: Vec<String> = properties
                .iter()
                .map(|p| match p.range {
                    Some((lo, hi)) => format!("{} ({}, {lo} … {hi})", p.name, p.scalar_type),
                    None => format!("{} ({})", p.name, p.scalar_type),
                })
                .collect();
            out.push_str(&format!("  properties   {}\n", props.join(", ")));
            for c in comments {
                out.push_str(&format!("  comment      {c}\n"));
            }
            for c in obj_info {
                out.push_str(&format!("  obj_info     {c}\n"));
            }
            if !ignored.is_empty() {
                out.push_str(&format!("  ignored      {}\n", ignored.join(", ")));
            }
            out.push_str(&format!("  memory       {}\n", bytes(*memory_bytes)));
            units_line(units, &mut out);
        }
        Description::Tags {
            file,
            tags,
            ids,
            bounds,
            units,
        } => {
            out.push_str(&format!("{}: tag list\n", file.display()));
            let range = match (ids.first(), ids.last()) {
                (Some(a), Some(b)) => format!(" (ids {a} … {b})"),
                _ => String::new(),
            };
            out.push_str(&format!("  tags         {tags}{range}\n"));
            bounds_lines(bounds, &mut out);
            units_line(units, &mut out);
        }
        Description::Curve {
            file,
            points,
            polyline_length_mm,
            bounds,
        } => {
            out.push_str(&format!("{}: cross-section curve\n", file.display()));
            out.push_str(&format!("  points       {points}\n"));
            out.push_str(&format!("  length (mm)  {polyline_length_mm:.3}\n"));
            if let Some(b) = bounds {
                out.push_str(&format!(
                    "  bounds (mm)  x {:.3} … {:.3}   y {:.3} … {:.3}\n",
                    b.min[0], b.max[0], b.min[1], b.max[1]
                ));
            }
        }
        Description::Map {
            file,
            format,
            metadata,
        } => map_text(file, format, metadata, &mut out),
    }
    out
}

fn map_text(file: &Path, format: &str, m: &MapInfo, out: &mut String) {
    let g = &m.grid;
    let (v0, v1) = g.v_range();
    out.push_str(&format!("{}: {format}\n", file.display()));
    out.push_str(&format!(
        "  grid         {} × {} nodes (u × v), du {:.6} mm, dv {} mm\n",
        g.n_u, g.n_v, g.du, g.dv
    ));
    out.push_str(&format!(
        "  u            0 … {:.3} mm, periodic (circumference {:.4} mm)\n",
        g.circumference - g.du,
        g.circumference
    ));
    out.push_str(&format!("  v            {v0:.1} … {v1:.1} mm\n"));
    out.push_str(&format!("  units        {}\n", m.units));
    out.push_str(&format!(
        "  normals      {}, neutral offset {} mm, smoothing {} mm, knots {} mm\n",
        m.normal_mode.name(),
        m.neutral_offset_mm,
        m.smoothing_mm,
        m.knot_spacing_mm
    ));
    out.push_str(&format!(
        "  frame        centreline radius {:.3} mm, tag RMS {:.3} mm, section pole ρ {:.2} z {:.2} mm\n",
        m.centreline_radius_mm, m.frame_rms_mm, m.section_pole.rho, m.section_pole.z
    ));
    let s = &m.stats;
    out.push_str(&format!(
        "  thickness    {:.3} … {:.3} mm (mean {:.3}), max accepted {:.1} mm\n",
        s.min_mm, s.max_mm, s.mean_mm, m.max_thickness_mm
    ));
    out.push_str(&format!(
        "  cells        {} measured, {} filled, {} cut\n",
        thousands(s.measured),
        thousands(s.filled),
        thousands(s.cut)
    ));
    out.push_str(&format!(
        "  denoise      {}\n",
        m.denoise.map_or_else(
            || "none (every hit as measured)".to_string(),
            |d| d.to_string()
        )
    ));
    out.push_str(&format!(
        "  tags         {} ({} used)\n",
        m.tags.len(),
        m.tags.iter().filter(|t| t.used).count()
    ));
    for t in &m.tags {
        out.push_str(&format!(
            "    id {:>4}  u {:>10.3}  v {:>8.3}  off-surface {:>7.3} mm{}\n",
            t.id,
            t.u,
            t.v,
            t.normal_offset_mm,
            if t.used { "" } else { "  (rejected)" }
        ));
    }
    for src in &m.sources {
        out.push_str(&format!(
            "  source       {:<6} {} ({} bytes, sha256 {})\n",
            src.role, src.name, src.bytes, src.sha256
        ));
    }
    out.push_str(&format!(
        "  tool         treadmap {}, map format {} v{}\n",
        m.tool_version, m.format, m.format_version
    ));
}

pub fn run(args: InfoArgs) -> Result<()> {
    // Describe every file before printing, so a bad file fails the command without a
    // half-printed listing.
    let descriptions = args
        .files
        .iter()
        .map(|f| describe(f))
        .collect::<Result<Vec<_>>>()?;
    for d in &descriptions {
        if args.json {
            println!("{}", serde_json::to_string(d)?);
        } else {
            print!("{}", render_text(d));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::thousands;

    #[test]
    fn thousands_separators() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(1234567), "1,234,567");
    }
}
