//! Baking: frame from the tags, chart on the inner surface, a ray from every node along its
//! normal to the outer mesh, holes filled, bead ends cut.

use super::denoise::{DENOISE_RADIUS_MM, NodeField, denoise_map};
use super::holes::fill_holes;
use super::map::{
    CellStatus, MAP_FORMAT_NAME, MAP_FORMAT_VERSION, MapInfo, MapStats, ThicknessMap,
};
use super::raycast::{RayHit, RayMesh};
use super::scan_surface::{ScanSurfaceOffsets, scan_surface_offsets};
use crate::chart::{Chart, ChartError, ChartFitter, ChartParams, ChartSurface, SectionPole};
use crate::frame::{FrameError, FrameParams, WheelFrame, fit_wheel_frame};
use crate::geometry::{Point, TagSet, TriangleMesh, Vector};
use rayon::prelude::*;

/// Default limit on a thickness, as a fraction of the centreline radius: a ray that leaves
/// through a hole in the outer scan and meets the far side of the tyre is longer.
pub const DEFAULT_MAX_THICKNESS_FRACTION: f64 = 0.3;
/// The bead-end cut follows the median of the outermost hits over this many columns on
/// each side, so that one column with a stray miss at its end is filled, not cut.
const BEAD_WINDOW_COLUMNS: usize = 5;
/// Fewer forward hits than this fraction of the nodes: the outer surface does not cover
/// the inner.
const MIN_HIT_FRACTION: f64 = 0.5;
/// More than this fraction of faces (by area or by hits) the wrong way round: flipped.
const FLIPPED_FRACTION: f64 = 0.6;
/// Faces sampled for the inner orientation check.
const ORIENTATION_SAMPLES: usize = 20_000;
/// Half width of the band about the centre plane whose farthest points give a surface's
/// crown radius (mm).
const CROWN_BAND_MM: f64 = 10.0;
/// Half thickness of the section slabs when the inner surface is a cloud (mm): a dense
/// photogrammetry cloud has a point or two per mm², so a 2 mm slab holds hundreds per section.
const CLOUD_SLAB_HALF_WIDTH_MM: f64 = 1.0;
/// Percentile of the distance from the axle taken as the crown radius (robust to strays).
const CROWN_PERCENTILE: f64 = 0.99;

/// Distance from the axle of a surface's crown (wheel frame): a high percentile of the
/// points near the centre plane. `None` when no point is near it.
fn crown_radius(points: &[Point]) -> Option<f64> {
    let mut rho: Vec<f64> = points
        .iter()
        .filter(|p| p.z.abs() < CROWN_BAND_MM)
        .map(|p| p.x.hypot(p.y))
        .collect();
    if rho.is_empty() {
        return None;
    }
    let k = ((rho.len() - 1) as f64 * CROWN_PERCENTILE) as usize;
    Some(*rho.select_nth_unstable_by(k, f64::total_cmp).1)
}

/// Which input a bake error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BakeInputRole {
    Inner,
    Outer,
    Tags,
}

/// Why a map could not be baked. Each variant says how to fix the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BakeError {
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error(transparent)]
    Chart(#[from] ChartError),
    #[error("the outer surface has no faces; the bake casts rays onto it and needs a mesh")]
    OuterNotAMesh,
    #[error(
        "the outer surface lies inside the inner surface (crown {crown_outer_mm:.1} mm from the axle, \
         the inner's {crown_inner_mm:.1} mm); were --inner and --outer swapped?"
    )]
    OuterInsideInner {
        crown_inner_mm: f64,
        crown_outer_mm: f64,
    },
    #[error(
        "the outer surface lies on the cavity side of the inner surface (rays outwards from the inner \
         surface hit it at only {forward:.0} % of the nodes, inwards at {backward:.0} %); were --inner and --outer swapped?"
    )]
    OuterOnCavitySide { forward: f64, backward: f64 },
    #[error(
        "rays from the inner surface reach the outer surface within {max_mm:.0} mm at only {percent:.1} % \
         of the nodes; is it the outer surface of the same tyre, in mm (raise --max-thickness for a thicker tread)?"
    )]
    OuterMissed { percent: f64, max_mm: f64 },
    #[error(
        "the outer surface's faces point into the tyre ({percent:.0} % of the hit faces): flipped normals; \
         reverse the face orientation (MeshLab: Normals › Invert Faces Orientation)"
    )]
    OuterFlipped { percent: f64 },
    #[error(
        "the inner surface's normals point into the rubber ({percent:.0} % of its area), not into the cavity: \
         flipped normals; reverse the face orientation (MeshLab: Normals › Invert Faces Orientation)"
    )]
    InnerFlipped { percent: f64 },
}

impl BakeError {
    /// The input file the error should be reported against.
    pub fn role(&self) -> BakeInputRole {
        match self {
            BakeError::Frame(_) => BakeInputRole::Tags,
            BakeError::Chart(ChartError::TagsOffSurface { .. }) => BakeInputRole::Tags,
            BakeError::Chart(_) | BakeError::InnerFlipped { .. } => BakeInputRole::Inner,
            _ => BakeInputRole::Outer,
        }
    }
}

/// How to bake.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BakeParams {
    pub chart: ChartParams,
    pub frame: FrameParams,
    /// Longest thickness taken as a hit (mm); `None`: 0.3 × the centreline radius.
    pub max_thickness_mm: Option<f64>,
    /// Refit the sections with a smoothing length that follows the scan's noise, as
    /// measured by the first fit's residuals (see [`adaptive_smoothing_mm`]).
    pub noise_adaptive_smoothing: bool,
    /// With that refit, measure the thickness from the first fit's surface (the scan's own)
    /// along the refit's normals, not from the refit's rounder surface (see
    /// [`super::scan_surface`]).
    pub thickness_from_scan_surface: bool,
    /// Take the scan's noise out of the measured thickness (see [`denoise_map`]), with local
    /// fits of this radius (mm); `None` keeps every hit as measured.
    pub denoise_radius_mm: Option<f64>,
}

/// Smoothing length per mm of scan noise. The map is read along the node normals 20–45 mm
/// out, where a noisy normal slides the hit along a lug wall: on the synthetic agri suite
/// (0.2 mm scan noise, first-fit median residual 0.09 mm) a 1 mm smoothing gave the unloaded
/// estimate 0.80 mm RMS against the truth, 6 mm 0.36 mm, 10 mm 0.34 mm (a noise-free scan at
/// 1 mm: 0.10 mm).
const SMOOTHING_PER_NOISE: f64 = 70.0;
/// Upper end of the adaptive smoothing (mm): the liner's tightest bends (≈ 20 mm radius at
/// the bead) start to round beyond it.
const MAX_ADAPTIVE_SMOOTHING_MM: f64 = 8.0;

/// Largest smoothing of the reference surface the map stores (mm). The shell method measures
/// the reference outer mesh's heights from it and carries them on the frame's surface, and the
/// two surfaces' rounding of the liner's bends cancels when this one is fitted at about the
/// 6.2–6.4 mm the synthetic suites' 1.5 mm scans get. A finer scan with the same noise reads a
/// larger residual and gets [`MAX_ADAPTIVE_SMOOTHING_MM`]: on the suv at 0.75 mm the shell's
/// shoulder blocks then stood +0.58 mm out, and its RMS was 0.332 mm against 0.271 with the
/// surface fitted at 6.2 (BENCHMARKS, stop 35). The map's rays keep the smoother chart.
pub const MAX_STORED_SURFACE_SMOOTHING_MM: f64 = 6.5;

/// The section smoothing a scan with first-fit residual `residual_mm` calls for (mm), never
/// below `base_mm`.
pub fn adaptive_smoothing_mm(residual_mm: f64, base_mm: f64) -> f64 {
    (SMOOTHING_PER_NOISE * residual_mm).clamp(base_mm, MAX_ADAPTIVE_SMOOTHING_MM.max(base_mm))
}

impl Default for BakeParams {
    fn default() -> Self {
        BakeParams {
            chart: ChartParams::for_reference_mesh(),
            frame: FrameParams::default(),
            max_thickness_mm: None,
            noise_adaptive_smoothing: true,
            thickness_from_scan_surface: true,
            denoise_radius_mm: Some(DENOISE_RADIUS_MM),
        }
    }
}

/// The reference: inner and outer surfaces and tags, in the scanner frame (mm).
#[derive(Clone, Copy, Debug)]
pub struct BakeInput<'a> {
    /// Inner surface: a mesh, or a cloud (a mesh with no faces).
    pub inner: &'a TriangleMesh,
    pub outer: &'a TriangleMesh,
    pub tags: &'a TagSet,
}

/// A baked map with the frame and chart it was baked in.
#[derive(Clone, Debug)]
pub struct BakeResult {
    pub map: ThicknessMap,
    pub frame: WheelFrame,
    pub chart: Chart,
    /// How far the chart's nodes lay off the scan's surface, which the thickness was
    /// measured from instead (`None` without a refit or with it turned off).
    pub scan_surface: Option<ScanSurfaceOffsets>,
    /// With a chart smoother than [`MAX_STORED_SURFACE_SMOOTHING_MM`]: how far the stored
    /// reference surface (`ThicknessMap::inner`), fitted at that smoothing, lies off the
    /// chart's nodes.
    pub stored_surface: Option<ScanSurfaceOffsets>,
}

fn transformed(mesh: &TriangleMesh, frame: &WheelFrame) -> TriangleMesh {
    let mut m = mesh.clone();
    m.vertices.transform(&frame.wheel_from_scanner);
    m
}

/// Share of the inner surface's area (or points, for a cloud with normals) whose normal
/// points away from the pole, i.e. into the rubber. `None` without normals.
fn inner_flipped_share(inner: &TriangleMesh, pole: &SectionPole) -> Option<f64> {
    let away = |p: &Point, n: &Vector| -> f64 {
        let rho = p.x.hypot(p.y);
        if rho == 0.0 {
            return 0.0;
        }
        let (c, s) = (p.x / rho, p.y / rho);
        let n_rho = n.x * c + n.y * s;
        n_rho * (rho - pole.rho) + n.z * (p.z - pole.z)
    };
    let (mut wrong, mut total) = (0.0, 0.0);
    if !inner.faces.is_empty() {
        let step = (inner.faces.len() / ORIENTATION_SAMPLES).max(1);
        for f in (0..inner.faces.len()).step_by(step) {
            let [a, b, c] = inner.triangle(f);
            let n = (b - a).cross(&(c - a));
            let area = n.norm();
            let centre = Point::from((a.coords + b.coords + c.coords) / 3.0);
            total += area;
            if away(&centre, &n) > 0.0 {
                wrong += area;
            }
        }
    } else if let Some(normals) = &inner.vertices.normals {
        let step = (normals.len() / ORIENTATION_SAMPLES).max(1);
        for k in (0..normals.len()).step_by(step) {
            total += 1.0;
            if away(&inner.vertices.positions[k], &normals[k]) > 0.0 {
                wrong += 1.0;
            }
        }
    } else {
        return None;
    }
    (total > 0.0).then(|| wrong / total)
}

/// The cut rows per column: `(lo, hi)` inclusive, from the outermost hits, median over a
/// window of columns (periodic). `None` for a map with no hit at all.
fn bead_limits(measured: &[bool], n_u: usize, n_v: usize) -> Option<Vec<(usize, usize)>> {
    let ends: Vec<Option<(usize, usize)>> = (0..n_u)
        .map(|i| {
            let rows = (0..n_v).filter(|&j| measured[j * n_u + i]);
            let mut rows = rows.peekable();
            let first = *rows.peek()?;
            let last = rows.last().unwrap_or(first);
            Some((first, last))
        })
        .collect();
    let any: Vec<(usize, usize)> = ends.iter().flatten().copied().collect();
    if any.is_empty() {
        return None;
    }
    let median = |v: &mut Vec<usize>| {
        let mid = v.len() / 2;
        *v.select_nth_unstable(mid).1
    };
    let (mut all_lo, mut all_hi): (Vec<usize>, Vec<usize>) = any.into_iter().unzip();
    let global = (median(&mut all_lo), median(&mut all_hi));
    let w = BEAD_WINDOW_COLUMNS.min(n_u / 2);
    Some(
        (0..n_u)
            .map(|i| {
                let (mut lo, mut hi) = (Vec::new(), Vec::new());
                for d in 0..=2 * w {
                    if let Some((a, b)) = ends[(i + n_u + d - w) % n_u] {
                        lo.push(a);
                        hi.push(b);
                    }
                }
                if lo.is_empty() {
                    global
                } else {
                    (median(&mut lo), median(&mut hi))
                }
            })
            .collect(),
    )
}

/// Bakes the thickness map of a reference.
pub fn bake(input: BakeInput, params: &BakeParams) -> Result<BakeResult, BakeError> {
    let frame = fit_wheel_frame(input.tags, &params.frame)?;
    if input.outer.faces.is_empty() {
        return Err(BakeError::OuterNotAMesh);
    }
    let inner = transformed(input.inner, &frame);
    let outer = transformed(input.outer, &frame);
    let surface = if inner.faces.is_empty() {
        ChartSurface::Cloud(inner.positions())
    } else {
        ChartSurface::Mesh(&inner)
    };
    // Swapped inputs show before anything else: the "outer" crown nearer the axle.
    if let (Some(r_in), Some(r_out)) = (
        crown_radius(inner.positions()),
        crown_radius(outer.positions()),
    ) && r_out < r_in
    {
        return Err(BakeError::OuterInsideInner {
            crown_inner_mm: r_in,
            crown_outer_mm: r_out,
        });
    }
    // A cloud is cut in slabs: make them thick enough to hold points of a dense scan.
    let mut chart_params = params.chart;
    if inner.faces.is_empty() {
        chart_params.slab_half_width_mm = chart_params
            .slab_half_width_mm
            .max(CLOUD_SLAB_HALF_WIDTH_MM);
    }
    // parry builds its BVH on one thread: build it while the (parallel) chart is fitted.
    let (chart, ray_mesh) = rayon::join(
        || ChartFitter::new(chart_params).fit_reference(surface, &frame),
        || RayMesh::new(&outer),
    );
    let mut chart = chart?;
    // Where the smoothed chart's nodes lie off the scan's own surface (a refit only).
    let mut scan_offsets: Option<ScanSurfaceOffsets> = None;
    if params.noise_adaptive_smoothing {
        let mut residuals: Vec<f32> = chart
            .nodes
            .residual_mm
            .iter()
            .copied()
            .filter(|r| r.is_finite())
            .collect();
        if !residuals.is_empty() {
            let mid = residuals.len() / 2;
            residuals.select_nth_unstable_by(mid, f32::total_cmp);
            let base = chart_params.section.smoothing_mm;
            let wanted = adaptive_smoothing_mm(residuals[mid] as f64, base);
            // Refit only when it changes something: a clean mesh keeps its first fit.
            const REFIT_RATIO: f64 = 1.5;
            if wanted > REFIT_RATIO * base {
                chart_params.section.smoothing_mm = wanted;
                let scan_fit = std::mem::replace(
                    &mut chart,
                    ChartFitter::new(chart_params).fit_reference(surface, &frame)?,
                );
                if params.thickness_from_scan_surface {
                    scan_offsets = Some(scan_surface_offsets(&chart, &scan_fit));
                }
            }
        }
    }
    // The surface stored for the shell method, fitted no smoother than it was validated at.
    let stored_surface = if chart.params.section.smoothing_mm > MAX_STORED_SURFACE_SMOOTHING_MM {
        let mut stored_params = chart_params;
        stored_params.section.smoothing_mm = MAX_STORED_SURFACE_SMOOTHING_MM;
        let stored_fit = ChartFitter::new(stored_params).fit_reference(surface, &frame)?;
        Some(scan_surface_offsets(&chart, &stored_fit))
    } else {
        None
    };
    let ray_mesh = ray_mesh.map_err(|_| BakeError::OuterNotAMesh)?;
    let max_thickness = params
        .max_thickness_mm
        .unwrap_or(DEFAULT_MAX_THICKNESS_FRACTION * frame.centreline_radius);

    let grid = chart.grid;
    let nodes = &chart.nodes;
    let with_surface: Vec<usize> = (0..grid.len())
        .filter(|&k| nodes.status[k].has_surface())
        .collect();
    let rays: Vec<(Point, Vector)> = with_surface
        .iter()
        .map(|&k| (nodes.positions[k], nodes.normals[k]))
        .collect();
    let mut hits = ray_mesh.first_hits(&rays, max_thickness);
    // A miss between two hits along u may be a ray that slipped along a mesh edge in single
    // precision: cast it again, nudged.
    let mut node_hit = vec![false; grid.len()];
    for (&k, h) in with_surface.iter().zip(&hits) {
        node_hit[k] = h.is_some();
    }
    let retried: Vec<(usize, Option<RayHit>)> = (0..with_surface.len())
        .into_par_iter()
        .filter(|&r| {
            let k = with_surface[r];
            let (i, j) = (k % grid.n_u, k / grid.n_u);
            hits[r].is_none()
                && node_hit[grid.index((i + 1) % grid.n_u, j)]
                && node_hit[grid.index((i + grid.n_u - 1) % grid.n_u, j)]
        })
        .map(|r| {
            let (o, d) = &rays[r];
            (r, ray_mesh.first_hit_across_edges(o, d, max_thickness))
        })
        .collect();
    for (r, h) in retried {
        hits[r] = h;
    }
    let hit_count = hits.iter().flatten().count();
    let forward = hit_count as f64 / rays.len().max(1) as f64;
    if forward < MIN_HIT_FRACTION {
        let reversed: Vec<(Point, Vector)> = rays.iter().map(|(p, n)| (*p, -n)).collect();
        let back = ray_mesh.first_hits(&reversed, max_thickness);
        let backward = back.iter().flatten().count() as f64 / rays.len().max(1) as f64;
        if backward > forward {
            return Err(BakeError::OuterOnCavitySide {
                forward: 100.0 * forward,
                backward: 100.0 * backward,
            });
        }
        return Err(BakeError::OuterMissed {
            percent: 100.0 * forward,
            max_mm: max_thickness,
        });
    }
    let wrong_way = hits.iter().flatten().filter(|h| !h.exits_front).count();
    if wrong_way as f64 > FLIPPED_FRACTION * hit_count as f64 {
        return Err(BakeError::OuterFlipped {
            percent: 100.0 * wrong_way as f64 / hit_count as f64,
        });
    }
    if let Some(share) = inner_flipped_share(&inner, &chart.pole)
        && share > FLIPPED_FRACTION
    {
        return Err(BakeError::InnerFlipped {
            percent: 100.0 * share,
        });
    }

    let mut values = vec![f64::NAN; grid.len()];
    let mut measured = vec![false; grid.len()];
    for (&k, hit) in with_surface.iter().zip(&hits) {
        if let Some(RayHit { distance, .. }) = hit {
            // From the scan's surface, along the same ray: the outer point stays where it is.
            let from_scan = scan_offsets.as_ref().map_or(0.0, |o| o.offset_mm[k]);
            values[k] = distance
                - if from_scan.is_finite() {
                    from_scan
                } else {
                    0.0
                };
            measured[k] = true;
        }
    }
    let denoise = params.denoise_radius_mm.and_then(|radius| {
        denoise_map(
            &mut NodeField {
                values: &mut values,
                measured: &measured,
                n_u: grid.n_u,
                n_v: grid.n_v,
                du: grid.du,
                dv: grid.dv,
            },
            radius,
        )
    });
    let limits = bead_limits(&measured, grid.n_u, grid.n_v).ok_or(BakeError::OuterMissed {
        percent: 0.0,
        max_mm: max_thickness,
    })?;
    let inside: Vec<bool> = (0..grid.len())
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k % grid.n_u, k / grid.n_u);
            let (lo, hi) = limits[i];
            j >= lo && j <= hi
        })
        .collect();
    let unknown: Vec<bool> = (0..grid.len()).map(|k| !measured[k]).collect();
    fill_holes(&mut values, &inside, &unknown, grid.n_u);
    let status: Vec<CellStatus> = (0..grid.len())
        .map(|k| {
            if !inside[k] || !values[k].is_finite() {
                CellStatus::Cut
            } else if measured[k] {
                CellStatus::Measured
            } else {
                CellStatus::Filled
            }
        })
        .collect();
    let thickness: Vec<f32> = values
        .iter()
        .zip(&status)
        .map(|(&v, &s)| {
            if s == CellStatus::Cut {
                f32::NAN
            } else {
                v as f32
            }
        })
        .collect();
    let stats = map_stats(&thickness, &status);
    let inner_nodes: Vec<[f32; 3]> = (0..grid.len())
        .map(|k| {
            if nodes.status[k].has_surface() {
                let offset = stored_surface
                    .as_ref()
                    .map(|o| o.offset_mm[k])
                    .filter(|o| o.is_finite())
                    .unwrap_or(0.0);
                let p = nodes.positions[k] + nodes.normals[k] * offset;
                [p.x as f32, p.y as f32, p.z as f32]
            } else {
                [f32::NAN; 3]
            }
        })
        .collect();
    let info = MapInfo {
        format: MAP_FORMAT_NAME.into(),
        format_version: MAP_FORMAT_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").into(),
        units: "mm".into(),
        grid,
        normal_mode: params.chart.normal_mode,
        neutral_offset_mm: params.chart.neutral_offset_mm,
        section_pole: chart.pole,
        smoothing_mm: chart.params.section.smoothing_mm,
        knot_spacing_mm: params.chart.section.knot_spacing_mm,
        max_thickness_mm: max_thickness,
        centreline_radius_mm: frame.centreline_radius,
        frame_rms_mm: frame.rms_mm,
        wheel_from_scanner: frame.wheel_from_scanner_matrix(),
        tags: chart.tags.clone(),
        sources: Vec::new(),
        stats,
        denoise,
    };
    Ok(BakeResult {
        map: ThicknessMap {
            info,
            thickness,
            status,
            inner: inner_nodes,
        },
        frame,
        chart,
        scan_surface: scan_offsets,
        stored_surface,
    })
}

/// Counts and range of a map's values.
pub fn map_stats(thickness: &[f32], status: &[CellStatus]) -> MapStats {
    let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
    for (&t, &s) in thickness.iter().zip(status) {
        if s != CellStatus::Cut {
            let t = t as f64;
            min = min.min(t);
            max = max.max(t);
            sum += t;
            n += 1;
        }
    }
    let count = |c| status.iter().filter(|&&s| s == c).count();
    MapStats {
        measured: count(CellStatus::Measured),
        filled: count(CellStatus::Filled),
        cut: count(CellStatus::Cut),
        min_mm: if n > 0 { min } else { f64::NAN },
        max_mm: if n > 0 { max } else { f64::NAN },
        mean_mm: if n > 0 { sum / n as f64 } else { f64::NAN },
    }
}
