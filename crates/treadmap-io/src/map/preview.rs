//! The map drawn like the paper's figure of it: u across, v up, both in mm at equal scale,
//! thickness colour-mapped, with a colour bar and a scale bar; cut cells grey.

use crate::error::WriteError;
use crate::image::{ColourScale, Heatmap, RenderError, RgbImage, render_heatmap, write_png};
use std::path::Path;
use treadmap::bake::ThicknessMap;

/// Share of cells at each end of the value range left out of the colour scale, so that a
/// few stray cells (a near-zero hit at a bead seat) do not wash out the tread.
const COLOUR_CLIP_FRACTION: f64 = 0.001;

/// The value range between the `COLOUR_CLIP_FRACTION` quantiles of the finite values.
fn colour_range(values: &[f32]) -> Option<(f64, f64)> {
    let mut finite: Vec<f32> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return None;
    }
    let last = finite.len() - 1;
    let lo_k = (last as f64 * COLOUR_CLIP_FRACTION) as usize;
    let hi_k = (last as f64 * (1.0 - COLOUR_CLIP_FRACTION)) as usize;
    let lo = *finite.select_nth_unstable_by(lo_k, f32::total_cmp).1 as f64;
    let hi = *finite.select_nth_unstable_by(hi_k, f32::total_cmp).1 as f64;
    (hi > lo).then_some((lo, hi))
}

/// Renders the preview; `name` (the map's file name) goes into the title.
pub fn render_map_preview(map: &ThicknessMap, name: &str) -> Result<RgbImage, RenderError> {
    let grid = map.info.grid;
    let (v0, v1) = grid.v_range();
    let stats = map.info.stats;
    let title = format!(
        "Tread thickness {name}: {} × {} nodes at {:.2} × {:.2} mm, {} filled, {} cut",
        grid.n_u, grid.n_v, grid.du, grid.dv, stats.filled, stats.cut
    );
    render_heatmap(&Heatmap {
        values: &map.thickness,
        cols: grid.n_u,
        rows: grid.n_v,
        // Cell centres sit on the nodes: the raster reaches half a cell beyond them.
        x_range: (-0.5 * grid.du, grid.circumference - 0.5 * grid.du),
        y_range: (v0 - 0.5 * grid.dv, v1 + 0.5 * grid.dv),
        title,
        x_label: "u along the centreline (mm)".into(),
        y_label: "v (mm)".into(),
        value_label: "thickness (mm)".into(),
        value_range: colour_range(&map.thickness),
        colours: ColourScale::Viridis,
        scale_bar: true,
    })
}

/// Renders and writes the preview PNG atomically.
pub fn write_map_preview(path: &Path, map: &ThicknessMap, name: &str) -> Result<(), WriteError> {
    let image = render_map_preview(map, name)
        .map_err(|e| crate::error::WriteErrorKind::CannotHold(format!("preview: {e}")).at(path))?;
    write_png(path, &image)
}
