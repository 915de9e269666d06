//! The tread thickness map: one value per chart node and the chart that says where each
//! node is, so that `apply` can find the same nodes again.

use crate::chart::{ChartGrid, NormalMode, SectionPole, TagChartPosition, nan_as_null};
use crate::geometry::{Point, Vector, bilinear};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Name written in every map's metadata; readers check it.
pub const MAP_FORMAT_NAME: &str = "treadmap thickness map";
/// Bumped when the metadata changes incompatibly.
pub const MAP_FORMAT_VERSION: u32 = 2;

/// What a map cell holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum CellStatus {
    /// Thickness from a ray hit.
    Measured = 0,
    /// Interpolated over a hole (a ray miss, a hit beyond the limit, a hole in the inner
    /// surface).
    Filled = 1,
    /// Beyond the bead ends: no outer surface above. No value (NaN).
    Cut = 2,
}

impl CellStatus {
    pub fn from_code(code: u8) -> Option<CellStatus> {
        match code {
            0 => Some(CellStatus::Measured),
            1 => Some(CellStatus::Filled),
            2 => Some(CellStatus::Cut),
            _ => None,
        }
    }
}

/// One input file of the bake, so that a map can be traced to its sources.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SourceFile {
    /// `inner`, `outer` or `tags`.
    pub role: String,
    pub name: String,
    /// SHA-256 of the file's bytes, hex.
    pub sha256: String,
    pub bytes: u64,
}

/// Counts and range of the baked values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapStats {
    pub measured: usize,
    pub filled: usize,
    pub cut: usize,
    #[serde(with = "nan_as_null")]
    pub min_mm: f64,
    #[serde(with = "nan_as_null")]
    pub max_mm: f64,
    #[serde(with = "nan_as_null")]
    pub mean_mm: f64,
}

/// The map's metadata: the chart, how it was baked, and from what.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapInfo {
    pub format: String,
    pub format_version: u32,
    pub tool_version: String,
    pub units: String,
    pub grid: ChartGrid,
    pub normal_mode: NormalMode,
    pub neutral_offset_mm: f64,
    /// Pole of the section curves, fixed in the wheel frame (apply uses the same one).
    pub section_pole: SectionPole,
    pub smoothing_mm: f64,
    pub knot_spacing_mm: f64,
    pub max_thickness_mm: f64,
    pub centreline_radius_mm: f64,
    pub frame_rms_mm: f64,
    /// The reference scan's `wheel_from_scanner`, row-major 4×4.
    pub wheel_from_scanner: [[f64; 4]; 4],
    pub tags: Vec<TagChartPosition>,
    pub sources: Vec<SourceFile>,
    pub stats: MapStats,
    /// What was done about the scan's noise (`None`: nothing; maps baked before it existed
    /// read as `None`).
    #[serde(default)]
    pub denoise: Option<super::DenoiseSummary>,
}

/// A baked map: thickness per node (mm, NaN where cut) and what each cell is.
#[derive(Clone, Debug, PartialEq)]
pub struct ThicknessMap {
    pub info: MapInfo,
    /// Row-major, `grid.n_v` rows of `grid.n_u`; row 0 is the lowest v. Measured along the
    /// node's normal from the scan's own surface, which a refitted noisy scan's nodes miss by
    /// up to a few tenths of a mm at tight bends (`bake::scan_surface`): `inner + t · n` then
    /// misses the outer surface by as much.
    pub thickness: Vec<f32>,
    pub status: Vec<CellStatus>,
    /// The reference inner surface at every node, in the wheel frame (mm; NaN where the chart
    /// found no surface). `apply` needs it for the shell method (the reference outer mesh is
    /// expressed over it) and to register a measurement on its undeformed part. Fitted no
    /// smoother than `bake::MAX_STORED_SURFACE_SMOOTHING_MM`, so it is the chart's nodes moved
    /// along their normals when the chart is smoother.
    pub inner: Vec<[f32; 3]>,
}

impl ThicknessMap {
    pub fn grid(&self) -> &ChartGrid {
        &self.info.grid
    }

    /// Thickness at column `i` (u = i·du) and row `j`.
    pub fn at(&self, i: usize, j: usize) -> f32 {
        self.thickness[self.info.grid.index(i, j)]
    }

    /// The reference inner surface at column `i`, row `j` (wheel frame), if the chart has it.
    pub fn inner_at(&self, i: usize, j: usize) -> Option<Point> {
        let [x, y, z] = self.inner[self.info.grid.index(i, j)];
        x.is_finite()
            .then(|| Point::new(x as f64, y as f64, z as f64))
    }

    /// Unit normals of the reference node grid: t_u × t_v from central differences (periodic in
    /// u, one-sided at the ends of v and at holes). t_u spans the columns the bake's normals
    /// spanned ([`ChartGrid::u_tangent_reach`]): a height h over a normal tilted by the sections'
    /// noise would move a wall vertex along the wall by h times the tilt. They point out of
    /// the tyre, towards the tread (the side the map's thickness is measured on); one per node,
    /// indexed as [`ChartGrid::index`].
    pub fn inner_normals(&self) -> Vec<Option<Vector>> {
        let grid = self.info.grid;
        let reach = grid.u_tangent_reach(self.info.smoothing_mm);
        (0..grid.len())
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k % grid.n_u, k / grid.n_u);
                let here = self.inner_at(i, j)?;
                let farthest = |forward: bool| {
                    (1..=reach)
                        .map_while(|step| {
                            let ii = if forward {
                                (i + step) % grid.n_u
                            } else {
                                (i + grid.n_u - step % grid.n_u) % grid.n_u
                            };
                            self.inner_at(ii, j)
                        })
                        .last()
                };
                let (prev_i, next_i) = (farthest(false), farthest(true));
                let prev_j = j.checked_sub(1).and_then(|j| self.inner_at(i, j));
                let next_j = (j + 1 < grid.n_v)
                    .then(|| self.inner_at(i, j + 1))
                    .flatten();
                let diff = |a: Option<Point>, b: Option<Point>| match (a, b) {
                    (Some(a), Some(b)) => Some(b - a),
                    (Some(a), None) => Some(here - a),
                    (None, Some(b)) => Some(b - here),
                    (None, None) => None,
                };
                let n = diff(prev_i, next_i)?.cross(&diff(prev_j, next_j)?);
                let len = n.norm();
                (len > 0.0).then(|| n / len)
            })
            .collect()
    }

    pub fn count(&self, status: CellStatus) -> usize {
        self.status.iter().filter(|&&s| s == status).count()
    }

    /// The same chart on a coarser `grid` (same circumference and v range): the reference
    /// inner surface and the thickness interpolated bilinearly between this map's nodes
    /// (periodic in u; NaN where a node used is NaN), the status of the nearest node.
    /// `apply` finds the deformed chart on such a grid when the map is finer than the cloud
    /// resolves ([`crate::apply::ApplySettings::chart_spacing_mm`]).
    pub fn resampled(&self, grid: ChartGrid) -> ThicknessMap {
        let fine = self.info.grid;
        let last_row = fine.n_v.saturating_sub(1);
        let n = grid.len();
        let mut thickness = Vec::with_capacity(n);
        let mut status = Vec::with_capacity(n);
        let mut inner = Vec::with_capacity(n);
        for j in 0..grid.n_v {
            let y = ((grid.v(j) - fine.v_first) / fine.dv).clamp(0.0, last_row as f64);
            let j0 = (y.floor() as usize).min(last_row.saturating_sub(1));
            let j1 = (j0 + 1).min(last_row);
            let ty = y - j0 as f64;
            for i in 0..grid.n_u {
                let x = grid.u(i) / fine.du;
                let i0 = x.floor() as usize % fine.n_u;
                let i1 = (i0 + 1) % fine.n_u;
                let tx = x - x.floor();
                let corners =
                    [(i0, j0), (i1, j0), (i0, j1), (i1, j1)].map(|(a, b)| fine.index(a, b));
                thickness.push(bilinear(corners.map(|k| self.thickness[k] as f64), tx, ty) as f32);
                let p = bilinear(
                    corners.map(|k| Vector::from(self.inner[k].map(f64::from))),
                    tx,
                    ty,
                );
                inner.push([p.x as f32, p.y as f32, p.z as f32]);
                let nearest = (
                    if tx < 0.5 { i0 } else { i1 },
                    if ty < 0.5 { j0 } else { j1 },
                );
                status.push(self.status[fine.index(nearest.0, nearest.1)]);
            }
        }
        let mut info = self.info.clone();
        info.grid = grid;
        ThicknessMap {
            info,
            thickness,
            status,
            inner,
        }
    }
}
