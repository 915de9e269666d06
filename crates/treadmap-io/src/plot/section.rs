//! The section figure: the reference section with its thickness normals, the deformed section
//! with the predicted outer points coloured by their error against the measured outer curve,
//! and below them the thickness profile and the error along s.

use super::PlotError;
use crate::atomic::write_bytes_atomically;
use crate::image::{ColourScale, FONT_FAMILY, RgbImage, encode_png, register_fonts};
use nalgebra::Point2;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

const WIDTH: u32 = 1600;
const HEIGHT: u32 = 1400;
/// Height of the two section panels.
const SECTIONS_HEIGHT: u32 = 800;
/// Width of the colour bar column beside the error panel.
const BAR_WIDTH: u32 = 130;
/// Every how many nodes a thickness normal is drawn in the reference panel (about 60 in all).
const NORMALS_DRAWN: usize = 60;
const BAR_STEPS: usize = 100;
/// Margin around the data in the section panels, as a fraction of the larger extent.
const SECTION_MARGIN: f64 = 0.04;

const INNER_COLOUR: RGBColor = RGBColor(31, 119, 180);
const OUTER_COLOUR: RGBColor = RGBColor(30, 30, 30);
const NORMAL_COLOUR: RGBColor = RGBColor(170, 170, 170);
const PREDICTED_COLOUR: RGBColor = RGBColor(214, 39, 40);
const RIM_COLOUR: RGBColor = RGBColor(90, 90, 90);

/// What the section figure shows (all in mm; each section in its own frame).
#[derive(Clone, Debug, Default)]
pub struct SectionFigure {
    pub title: String,
    /// Reference inner nodes and, for the nodes with a thickness, the outer points they hit.
    pub reference_inner: Vec<Point2<f64>>,
    pub reference_hits: Vec<(Point2<f64>, Point2<f64>)>,
    /// The reference outer curve as given, when known.
    pub reference_outer: Vec<Point2<f64>>,
    /// Deformed inner curve, measured outer curve (may be empty).
    pub deformed_inner: Vec<Point2<f64>>,
    pub measured_outer: Vec<Point2<f64>>,
    /// Predicted outer points with s and signed error (when compared).
    pub predicted: Vec<(f64, Point2<f64>, Option<f64>)>,
    /// Thickness profile: (s, thickness) for the nodes with a thickness.
    pub thickness: Vec<(f64, f64)>,
}

/// Draws the figure as SVG or PNG, chosen by the extension of `path`, and writes it atomically.
pub fn write_section_figure(path: &Path, figure: &SectionFigure) -> Result<(), PlotError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    register_fonts();
    match ext.as_deref() {
        Some("svg") => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
                draw(&root, figure)?;
                root.present().map_err(drawing)?;
            }
            write_bytes_atomically(path, svg.as_bytes())?;
        }
        Some("png") => {
            let image = render_section_figure(figure)?;
            write_bytes_atomically(path, &encode_png(&image))?;
        }
        _ => return Err(PlotError::UnknownFormat(path.to_path_buf())),
    }
    Ok(())
}

/// Draws the figure into an RGB picture.
pub fn render_section_figure(figure: &SectionFigure) -> Result<RgbImage, PlotError> {
    register_fonts();
    let mut image = RgbImage::new(WIDTH, HEIGHT, [255, 255, 255]);
    {
        let root =
            BitMapBackend::with_buffer(&mut image.pixels, (WIDTH, HEIGHT)).into_drawing_area();
        draw(&root, figure)?;
        root.present().map_err(drawing)?;
    }
    Ok(image)
}

fn drawing<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Drawing(format!("{e:?}"))
}

/// Symmetric colour range for the errors: the largest |error|, at least 0.01 mm.
fn error_limit(figure: &SectionFigure) -> f64 {
    figure
        .predicted
        .iter()
        .filter_map(|p| p.2)
        .fold(0.01f64, |m, e| m.max(e.abs()))
}

fn error_colour(error: f64, limit: f64) -> RGBColor {
    let [r, g, b] = ColourScale::Diverging.rgb(0.5 + 0.5 * error / limit);
    RGBColor(r, g, b)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &SectionFigure,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(drawing)?;
    let (top, bottom) = root.split_vertically(SECTIONS_HEIGHT);
    let top = top
        .titled(&figure.title, (FONT_FAMILY, 24))
        .map_err(drawing)?;
    let (left, right) = top.split_horizontally(WIDTH / 2);
    let limit = error_limit(figure);
    draw_reference(&left, figure)?;
    draw_deformed(&right, figure, limit)?;
    let (profiles, bar) = bottom.split_horizontally(WIDTH - BAR_WIDTH);
    let (thickness, errors) = profiles.split_vertically((HEIGHT - SECTIONS_HEIGHT) / 2);
    draw_thickness(&thickness, figure)?;
    draw_errors(&errors, figure, limit)?;
    if figure.predicted.iter().any(|p| p.2.is_some()) {
        draw_colour_bar(&bar, limit)?;
    }
    Ok(())
}

/// Data ranges padded and widened so that one mm is as long across as up in `area`.
fn equal_aspect<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: impl Iterator<Item = Point2<f64>>,
    label_space: (u32, u32),
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in points {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    if x0 > x1 {
        return (0.0..1.0, 0.0..1.0);
    }
    let pad = SECTION_MARGIN * (x1 - x0).max(y1 - y0).max(1.0);
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let (w, h) = area.dim_in_pixel();
    let plot_w = w.saturating_sub(label_space.0 + 20).max(1) as f64;
    let plot_h = h.saturating_sub(label_space.1 + 50).max(1) as f64;
    let mm_per_px = ((x1 - x0) / plot_w).max((y1 - y0) / plot_h);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hx, hy) = (0.5 * mm_per_px * plot_w, 0.5 * mm_per_px * plot_h);
    ((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))
}

const LABEL_SPACE: (u32, u32) = (60, 40);

fn draw_reference<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: &SectionFigure,
) -> Result<(), PlotError> {
    let all = figure
        .reference_inner
        .iter()
        .chain(&figure.reference_outer)
        .chain(figure.reference_hits.iter().map(|h| &h.1))
        .copied();
    let mut chart = section_panel(
        area,
        "reference section: inner, outer, thickness normals (mm)",
        all,
    )?;
    let step = (figure.reference_hits.len() / NORMALS_DRAWN).max(1);
    chart
        .draw_series(
            figure
                .reference_hits
                .iter()
                .step_by(step)
                .map(|(a, b)| PathElement::new(vec![(a.x, a.y), (b.x, b.y)], NORMAL_COLOUR)),
        )
        .map_err(drawing)?;
    if !figure.reference_outer.is_empty() {
        labelled_line(
            &mut chart,
            figure.reference_outer.iter().map(|p| (p.x, p.y)),
            OUTER_COLOUR.stroke_width(1),
            "outer",
        )?;
    } else {
        labelled_line(
            &mut chart,
            figure.reference_hits.iter().map(|(_, b)| (b.x, b.y)),
            OUTER_COLOUR.stroke_width(1),
            "outer (baked: node + thickness × normal)",
        )?;
    }
    labelled_line(
        &mut chart,
        figure.reference_inner.iter().map(|p| (p.x, p.y)),
        INNER_COLOUR.stroke_width(2),
        "inner",
    )?;
    chart
        .draw_series(std::iter::once(PathElement::new(vec![], NORMAL_COLOUR)))
        .map_err(drawing)?
        .label("normals (every few nodes)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], NORMAL_COLOUR));
    legend(&mut chart)
}

/// Draws a polyline with a legend entry in the same style.
fn labelled_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut SectionChart<'a, DB>,
    points: impl Iterator<Item = (f64, f64)>,
    style: ShapeStyle,
    label: &str,
) -> Result<(), PlotError> {
    chart
        .draw_series(LineSeries::new(points, style))
        .map_err(drawing)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    Ok(())
}

/// A panel for a section drawing: equal aspect, axes in mm, no grid.
fn section_panel<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    points: impl Iterator<Item = Point2<f64>>,
) -> Result<SectionChart<'a, DB>, PlotError> {
    let (xr, yr) = equal_aspect(area, points, LABEL_SPACE);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT_FAMILY, 18))
        .margin(10)
        .x_label_area_size(LABEL_SPACE.1)
        .y_label_area_size(LABEL_SPACE.0)
        .build_cartesian_2d(xr, yr)
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .label_style((FONT_FAMILY, 13))
        .draw()
        .map_err(drawing)?;
    Ok(chart)
}

type SectionChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut SectionChart<'a, DB>) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT_FAMILY, 13))
        .draw()
        .map_err(drawing)
}

fn draw_deformed<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: &SectionFigure,
    limit: f64,
) -> Result<(), PlotError> {
    let all = figure
        .deformed_inner
        .iter()
        .chain(&figure.measured_outer)
        .copied()
        .chain(figure.predicted.iter().map(|p| p.1));
    let mut chart = section_panel(
        area,
        "deformed section: predicted vs measured outer (mm)",
        all,
    )?;
    if !figure.measured_outer.is_empty() {
        labelled_line(
            &mut chart,
            figure.measured_outer.iter().map(|p| (p.x, p.y)),
            OUTER_COLOUR.stroke_width(1),
            "measured outer",
        )?;
    }
    labelled_line(
        &mut chart,
        figure.deformed_inner.iter().map(|p| (p.x, p.y)),
        INNER_COLOUR.stroke_width(2),
        "deformed inner",
    )?;
    labelled_line(
        &mut chart,
        figure.predicted.iter().map(|(_, p, _)| (p.x, p.y)),
        PREDICTED_COLOUR.mix(0.7).stroke_width(1),
        "predicted outer",
    )?;
    // Error-coloured dots with a dark rim, so that near-zero (white) errors still show.
    if figure.predicted.iter().any(|p| p.2.is_some()) {
        chart
            .draw_series(figure.predicted.iter().filter_map(|(_, p, e)| {
                let e = (*e)?;
                Some(Circle::new((p.x, p.y), 3, error_colour(e, limit).filled()))
            }))
            .map_err(drawing)?
            .label("predicted nodes, coloured by error")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, RIM_COLOUR.stroke_width(1)));
        chart
            .draw_series(
                figure
                    .predicted
                    .iter()
                    .filter(|p| p.2.is_some())
                    .map(|(_, p, _)| Circle::new((p.x, p.y), 3, RIM_COLOUR.stroke_width(1))),
            )
            .map_err(drawing)?;
    }
    legend(&mut chart)
}

/// Range of `values` with a little room, never empty.
fn padded(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
    if lo > hi {
        return 0.0..1.0;
    }
    let pad = 0.05 * (hi - lo).max(1e-3);
    (lo - pad)..(hi + pad)
}

fn s_range(figure: &SectionFigure) -> std::ops::Range<f64> {
    padded(
        figure
            .thickness
            .iter()
            .map(|t| t.0)
            .chain(figure.predicted.iter().map(|p| p.0)),
    )
}

fn draw_thickness<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: &SectionFigure,
) -> Result<(), PlotError> {
    let mut chart = ChartBuilder::on(area)
        .caption(
            "thickness profile: thickness (mm) against s (mm)",
            (FONT_FAMILY, 18),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(LABEL_SPACE.0)
        .build_cartesian_2d(
            s_range(figure),
            padded(figure.thickness.iter().map(|t| t.1)),
        )
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .label_style((FONT_FAMILY, 13))
        .light_line_style(BLACK.mix(0.05))
        .draw()
        .map_err(drawing)?;
    // Break the line at misses (gaps in s wider than twice the local spacing).
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    for w in figure.thickness.iter() {
        match runs.last_mut() {
            Some(run)
                if run.len() >= 2 && {
                    let n = run.len();
                    w.0 - run[n - 1].0 > 2.0 * (run[n - 1].0 - run[n - 2].0) + 1e-9
                } =>
            {
                runs.push(vec![*w])
            }
            Some(run) => run.push(*w),
            None => runs.push(vec![*w]),
        }
    }
    for run in runs {
        chart
            .draw_series(LineSeries::new(run, OUTER_COLOUR.stroke_width(1)))
            .map_err(drawing)?;
    }
    Ok(())
}

fn draw_errors<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: &SectionFigure,
    limit: f64,
) -> Result<(), PlotError> {
    let compared: Vec<(f64, f64)> = figure
        .predicted
        .iter()
        .filter_map(|(s, _, e)| e.map(|e| (*s, e)))
        .collect();
    let caption = if compared.is_empty() {
        "error against s: no measured outer curve given".to_string()
    } else {
        "signed error (mm; + = prediction outside the measured outer) against s (mm)".to_string()
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT_FAMILY, 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(LABEL_SPACE.0)
        .build_cartesian_2d(s_range(figure), -1.1 * limit..1.1 * limit)
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .label_style((FONT_FAMILY, 13))
        .light_line_style(BLACK.mix(0.05))
        .draw()
        .map_err(drawing)?;
    let s = s_range(figure);
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(s.start, 0.0), (s.end, 0.0)],
            BLACK.mix(0.5),
        )))
        .map_err(drawing)?;
    chart
        .draw_series(
            compared
                .iter()
                .map(|&(s, e)| Circle::new((s, e), 3, error_colour(e, limit).filled())),
        )
        .map_err(drawing)?;
    chart
        .draw_series(
            compared
                .iter()
                .map(|&(s, e)| Circle::new((s, e), 3, RIM_COLOUR.mix(0.6).stroke_width(1))),
        )
        .map_err(drawing)?;
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    limit: f64,
) -> Result<(), PlotError> {
    let mut chart = ChartBuilder::on(area)
        .caption("error (mm)", (FONT_FAMILY, 15))
        .margin_top(40)
        .margin_bottom(40)
        .margin_left(10)
        .margin_right(10)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, -limit..limit)
        .map_err(drawing)?;
    let step = 2.0 * limit / BAR_STEPS as f64;
    chart
        .draw_series((0..BAR_STEPS).map(|i| {
            let v = -limit + i as f64 * step;
            Rectangle::new(
                [(0.0, v), (1.0, v + step)],
                error_colour(v + 0.5 * step, limit).filled(),
            )
        }))
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(7)
        .label_style((FONT_FAMILY, 13))
        .draw()
        .map_err(drawing)?;
    Ok(())
}
