//! A scalar raster drawn as a picture: the map preview, the (u, v) error heat map, the
//! footprint. Axes are in millimetres with equal aspect, so the picture is also a scale drawing.

use super::colour::ColourScale;
use super::font::{FONT_FAMILY, register_fonts};
use super::png_out::RgbImage;
use plotters::coord::Shift;
use plotters::element::BitMapElement;
use plotters::prelude::*;

/// Widest plot area in pixels; larger rasters are sampled down.
const MAX_PLOT_WIDTH: u32 = 1800;
/// Tallest plot area in pixels.
const MAX_PLOT_HEIGHT: u32 = 1100;
/// Smallest plot side in pixels, so thin strips stay readable.
const MIN_PLOT_SIDE: u32 = 160;
/// Width of the colour bar column (bar, ticks and labels).
const COLOUR_BAR_COLUMN: u32 = 150;
const NO_DATA_GREY: [u8; 3] = [205, 205, 205];
const COLOUR_BAR_STEPS: usize = 256;

/// A raster of values over a rectangle in mm, and how to draw it.
#[derive(Clone, Debug)]
pub struct Heatmap<'a> {
    /// Row-major values, `rows × cols`; row 0 is at `y_range.0` (drawn at the bottom).
    /// NaN marks cells without data (drawn grey).
    pub values: &'a [f32],
    pub cols: usize,
    pub rows: usize,
    /// Extent of the raster along x (columns) in mm.
    pub x_range: (f64, f64),
    /// Extent of the raster along y (rows) in mm.
    pub y_range: (f64, f64),
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Name and unit of the value, for the colour bar (e.g. "thickness (mm)").
    pub value_label: String,
    /// Value range mapped to the ends of the colour scale; `None`: the finite min and max.
    pub value_range: Option<(f64, f64)>,
    pub colours: ColourScale,
    /// Draw a scale bar in the lower left of the plot.
    pub scale_bar: bool,
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    #[error("the picture has no cells ({cols} × {rows})")]
    Empty { cols: usize, rows: usize },
    #[error("{len} values for a {cols} × {rows} raster")]
    SizeMismatch {
        len: usize,
        cols: usize,
        rows: usize,
    },
    #[error("drawing failed: {0}")]
    Drawing(String),
}

fn drawing<E: std::fmt::Debug>(e: E) -> RenderError {
    RenderError::Drawing(format!("{e:?}"))
}

impl Heatmap<'_> {
    fn finite_range(&self) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &v in self.values.iter().filter(|v| v.is_finite()) {
            lo = lo.min(v as f64);
            hi = hi.max(v as f64);
        }
        if lo > hi {
            (0.0, 1.0)
        } else if lo == hi {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi)
        }
    }

    fn plot_size(&self) -> (u32, u32) {
        let span_x = (self.x_range.1 - self.x_range.0).abs().max(f64::EPSILON);
        let span_y = (self.y_range.1 - self.y_range.0).abs().max(f64::EPSILON);
        let aspect = span_x / span_y;
        let mut w =
            (self.cols as f64 * 2.0).clamp(MIN_PLOT_SIDE as f64 * 3.0, MAX_PLOT_WIDTH as f64);
        let mut h = w / aspect;
        if h > MAX_PLOT_HEIGHT as f64 {
            h = MAX_PLOT_HEIGHT as f64;
            w = h * aspect;
        }
        (
            w.clamp(MIN_PLOT_SIDE as f64, MAX_PLOT_WIDTH as f64).round() as u32,
            h.clamp(MIN_PLOT_SIDE as f64, MAX_PLOT_HEIGHT as f64)
                .round() as u32,
        )
    }

    /// The raster resampled (nearest cell) to `w × h` pixels, top row first.
    fn pixels(&self, w: u32, h: u32, range: (f64, f64)) -> Vec<u8> {
        let mut buf = Vec::with_capacity((w * h * 3) as usize);
        let span = (range.1 - range.0).max(f64::EPSILON);
        for py in 0..h {
            let row = ((h - 1 - py) as f64 + 0.5) / h as f64 * self.rows as f64;
            let row = (row as usize).min(self.rows - 1);
            for px in 0..w {
                let col = ((px as f64 + 0.5) / w as f64 * self.cols as f64) as usize;
                let v = self.values[row * self.cols + col.min(self.cols - 1)];
                let rgb = if v.is_finite() {
                    self.colours.rgb((v as f64 - range.0) / span)
                } else {
                    NO_DATA_GREY
                };
                buf.extend_from_slice(&rgb);
            }
        }
        buf
    }
}

/// A round length near a fifth of `span` (1, 2 or 5 × a power of ten).
fn scale_bar_length(span: f64) -> f64 {
    let target = span / 5.0;
    let power = 10f64.powf(target.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * power)
        .find(|&l| l <= target)
        .unwrap_or(power)
}

/// Draws the heat map into an RGB picture.
pub fn render_heatmap(map: &Heatmap) -> Result<RgbImage, RenderError> {
    if map.cols == 0 || map.rows == 0 {
        return Err(RenderError::Empty {
            cols: map.cols,
            rows: map.rows,
        });
    }
    if map.values.len() != map.cols * map.rows {
        return Err(RenderError::SizeMismatch {
            len: map.values.len(),
            cols: map.cols,
            rows: map.rows,
        });
    }
    register_fonts();
    let range = map.value_range.unwrap_or_else(|| map.finite_range());
    let (plot_w, plot_h) = map.plot_size();
    let (left, bottom, top, right_pad) = (110u32, 60u32, 50u32, 20u32);
    let width = left + plot_w + right_pad + COLOUR_BAR_COLUMN;
    let height = top + plot_h + bottom;
    let mut image = RgbImage::new(width, height, [255, 255, 255]);
    {
        let root =
            BitMapBackend::with_buffer(&mut image.pixels, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing)?;
        let (main, bar) = root.split_horizontally(width - COLOUR_BAR_COLUMN);
        draw_main(&main, map, range, (left, bottom, top, right_pad))?;
        draw_colour_bar(&bar, map, range, (top, bottom))?;
        root.present().map_err(drawing)?;
    }
    Ok(image)
}

fn draw_main(
    area: &DrawingArea<BitMapBackend, Shift>,
    map: &Heatmap,
    range: (f64, f64),
    (left, bottom, top, right_pad): (u32, u32, u32, u32),
) -> Result<(), RenderError> {
    let (x0, x1) = map.x_range;
    let (y0, y1) = map.y_range;
    let mut chart = ChartBuilder::on(area)
        .caption(&map.title, (FONT_FAMILY, 22).into_font())
        .margin_top(top.saturating_sub(40))
        .margin_right(right_pad)
        .x_label_area_size(bottom)
        .y_label_area_size(left)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(drawing)?;
    let (px, py) = chart.plotting_area().get_pixel_range();
    let (w, h) = ((px.end - px.start) as u32, (py.end - py.start) as u32);
    let raster = map.pixels(w, h, range);
    let element = BitMapElement::with_owned_buffer((x0, y1), (w, h), raster)
        .ok_or_else(|| RenderError::Drawing("raster size mismatch".into()))?;
    chart.plotting_area().draw(&element).map_err(drawing)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(&map.x_label)
        .label_style((FONT_FAMILY, 14))
        .axis_desc_style((FONT_FAMILY, 16))
        .draw()
        .map_err(drawing)?;
    // plotters' bundled-font backend cannot rotate text, so the y label is written
    // horizontally beside the tick labels rather than as a rotated axis title.
    let (_, py) = chart.plotting_area().get_pixel_range();
    area.draw(&Text::new(
        map.y_label.clone(),
        (4, (py.start + py.end) / 2 - 8),
        (FONT_FAMILY, 15).into_font(),
    ))
    .map_err(drawing)?;
    if map.scale_bar {
        let length = scale_bar_length(x1 - x0);
        let bx = x0 + 0.03 * (x1 - x0);
        let by = y0 + 0.06 * (y1 - y0);
        let thickness = 0.015 * (y1 - y0);
        let plot = chart.plotting_area();
        plot.draw(&Rectangle::new(
            [
                (bx - 0.01 * (x1 - x0), by - 2.5 * thickness),
                (bx + length + 0.01 * (x1 - x0), by + 5.5 * thickness),
            ],
            WHITE.mix(0.8).filled(),
        ))
        .map_err(drawing)?;
        plot.draw(&Rectangle::new(
            [(bx, by), (bx + length, by + thickness)],
            BLACK.filled(),
        ))
        .map_err(drawing)?;
        plot.draw(&Text::new(
            format!("{length} mm"),
            (bx, by + 5.0 * thickness),
            (FONT_FAMILY, 14).into_font(),
        ))
        .map_err(drawing)?;
    }
    Ok(())
}

fn draw_colour_bar(
    area: &DrawingArea<BitMapBackend, Shift>,
    map: &Heatmap,
    range: (f64, f64),
    (top, bottom): (u32, u32),
) -> Result<(), RenderError> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(top)
        .margin_bottom(bottom)
        .margin_left(10)
        .margin_right(5)
        .y_label_area_size(0)
        .right_y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, range.0..range.1)
        .map_err(drawing)?;
    let step = (range.1 - range.0) / COLOUR_BAR_STEPS as f64;
    chart
        .draw_series((0..COLOUR_BAR_STEPS).map(|i| {
            let v = range.0 + i as f64 * step;
            let [r, g, b] = map.colours.rgb((i as f64 + 0.5) / COLOUR_BAR_STEPS as f64);
            Rectangle::new([(0.0, v), (1.0, v + step)], RGBColor(r, g, b).filled())
        }))
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .label_style((FONT_FAMILY, 13))
        .draw()
        .map_err(drawing)?;
    let (px, py) = chart.plotting_area().get_pixel_range();
    let (base_x, base_y) = area.get_base_pixel();
    area.draw(&Text::new(
        map.value_label.clone(),
        (px.start - base_x - 5, py.start - base_y - 24),
        (FONT_FAMILY, 14).into_font(),
    ))
    .map_err(drawing)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(cols: usize, rows: usize) -> Vec<f32> {
        (0..rows)
            .flat_map(|r| {
                (0..cols).map(move |c| if r == 0 && c == 0 { f32::NAN } else { c as f32 })
            })
            .collect()
    }

    #[test]
    fn draws_raster_bar_and_no_data() {
        let values = ramp(200, 50);
        let map = Heatmap {
            values: &values,
            cols: 200,
            rows: 50,
            x_range: (0.0, 400.0),
            y_range: (-50.0, 50.0),
            title: "A ramp from 0 to 199 with one cell of no data".into(),
            x_label: "u (mm)".into(),
            y_label: "v (mm)".into(),
            value_label: "value".into(),
            value_range: None,
            colours: ColourScale::Viridis,
            scale_bar: true,
        };
        let image = render_heatmap(&map).unwrap();
        assert!(image.width > 400 && image.height > 100);
        // Somewhere in the plot there are both ends of the colour scale.
        let low = ColourScale::Viridis.rgb(0.0);
        let high = ColourScale::Viridis.rgb(1.0);
        let has = |c: [u8; 3]| image.pixels.chunks(3).any(|p| p == c);
        assert!(has(low) && has(high));
        assert!(has(NO_DATA_GREY));
        crate::image::keep_picture("heatmap_ramp.png", &image);
    }

    #[test]
    fn bad_sizes_are_errors() {
        let values = vec![1.0f32; 3];
        let mut map = Heatmap {
            values: &values,
            cols: 2,
            rows: 2,
            x_range: (0.0, 1.0),
            y_range: (0.0, 1.0),
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            value_label: String::new(),
            value_range: None,
            colours: ColourScale::Ink,
            scale_bar: false,
        };
        assert!(matches!(
            render_heatmap(&map),
            Err(RenderError::SizeMismatch { .. })
        ));
        map.cols = 0;
        assert!(matches!(
            render_heatmap(&map),
            Err(RenderError::Empty { .. })
        ));
    }

    #[test]
    fn scale_bar_lengths_are_round() {
        assert_eq!(scale_bar_length(2000.0), 200.0);
        assert_eq!(scale_bar_length(300.0), 50.0);
        assert_eq!(scale_bar_length(90.0), 10.0);
    }
}
