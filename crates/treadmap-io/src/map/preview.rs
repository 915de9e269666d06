//! The map drawn like the paper's figure of it: u across, v up, both in mm at equal scale,
//! thickness colour-mapped, with a colour bar and a scale bar; cut cells grey.

use crate::error::WriteError;
use crate::image::{ColourScale, Heatmap, RenderError, RgbImage, render_heatmap, write_png};
use std::path::Path;
use treadmap::bake::ThicknessMap;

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
        value_range: None,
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
