//! A histogram drawn as bars coloured by their value (the diverging scale of the distance
//! heat map, so the two pictures read alike), with labelled vertical markers.

use crate::image::{ColourScale, FONT_FAMILY, RenderError, RgbImage, register_fonts};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

const WIDTH: u32 = 960;
const HEIGHT: u32 = 580;
/// Strip under the chart for the note.
const FOOTER_HEIGHT: u32 = 26;

/// A labelled vertical line (the ±within band, the mean).
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    pub at: f64,
    pub label: String,
    pub colour: [u8; 3],
}

/// Bins of equal width from `lower`, and how to draw them.
#[derive(Clone, Debug)]
pub struct HistogramPlot<'a> {
    pub lower: f64,
    pub bin_width: f64,
    pub counts: &'a [usize],
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Bars take the colour of their centre on this scale over `colour_range`.
    pub colours: ColourScale,
    pub colour_range: (f64, f64),
    pub markers: Vec<Marker>,
    /// A line of text under the title (counts outside the range, …).
    pub note: Option<String>,
}

fn drawing<E: std::fmt::Debug>(e: E) -> RenderError {
    RenderError::Drawing(format!("{e:?}"))
}

/// Draws the histogram into an RGB picture.
pub fn render_histogram(plot: &HistogramPlot) -> Result<RgbImage, RenderError> {
    if plot.counts.is_empty() {
        return Err(RenderError::Empty { cols: 0, rows: 0 });
    }
    if !(plot.bin_width > 0.0 && plot.bin_width.is_finite() && plot.lower.is_finite()) {
        return Err(RenderError::Drawing(format!(
            "bin width {} from {} is not a range",
            plot.bin_width, plot.lower
        )));
    }
    register_fonts();
    let upper = plot.lower + plot.bin_width * plot.counts.len() as f64;
    let top = plot.counts.iter().copied().max().unwrap_or(0).max(1) as f64 * 1.08;
    let mut image = RgbImage::new(WIDTH, HEIGHT, [255, 255, 255]);
    {
        let root =
            BitMapBackend::with_buffer(&mut image.pixels, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing)?;
        let (main, footer) = root.split_vertically(HEIGHT - FOOTER_HEIGHT);
        let mut chart = ChartBuilder::on(&main)
            .caption(&plot.title, (FONT_FAMILY, 22).into_font())
            .margin(16)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(plot.lower..upper, 0.0..top)
            .map_err(drawing)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(WHITE)
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_desc(&plot.x_label)
            .y_desc(&plot.y_label)
            .label_style((FONT_FAMILY, 14))
            .axis_desc_style((FONT_FAMILY, 16))
            .draw()
            .map_err(drawing)?;
        let span = (plot.colour_range.1 - plot.colour_range.0).max(f64::EPSILON);
        chart
            .draw_series(plot.counts.iter().enumerate().map(|(i, &count)| {
                let x0 = plot.lower + i as f64 * plot.bin_width;
                let x1 = x0 + plot.bin_width;
                let t = (0.5 * (x0 + x1) - plot.colour_range.0) / span;
                let [r, g, b] = plot.colours.rgb(t);
                Rectangle::new([(x0, 0.0), (x1, count as f64)], RGBColor(r, g, b).filled())
            }))
            .map_err(drawing)?;
        // Thin outlines so that near-white bars (around zero) stay visible.
        chart
            .draw_series(plot.counts.iter().enumerate().filter(|(_, c)| **c > 0).map(
                |(i, &count)| {
                    let x0 = plot.lower + i as f64 * plot.bin_width;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + plot.bin_width, count as f64)],
                        RGBColor(90, 90, 90).stroke_width(1),
                    )
                },
            ))
            .map_err(drawing)?;
        for (k, marker) in plot.markers.iter().enumerate() {
            if !(plot.lower..=upper).contains(&marker.at) {
                continue;
            }
            let [r, g, b] = marker.colour;
            let colour = RGBColor(r, g, b);
            chart
                .draw_series(LineSeries::new(
                    [(marker.at, 0.0), (marker.at, top)],
                    colour.stroke_width(2),
                ))
                .map_err(drawing)?;
            // Labels stagger down so that neighbouring markers do not overprint; near the
            // right end they go to the left of their line.
            let y = top * (0.97 - 0.06 * (k % 3) as f64);
            let right_end = marker.at > plot.lower + 0.85 * (upper - plot.lower);
            let (text, anchor) = if right_end {
                (
                    format!("{} ", marker.label),
                    Pos::new(HPos::Right, VPos::Top),
                )
            } else {
                (
                    format!(" {}", marker.label),
                    Pos::new(HPos::Left, VPos::Top),
                )
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    text,
                    (marker.at, y),
                    (FONT_FAMILY, 14).into_font().color(&colour).pos(anchor),
                )))
                .map_err(drawing)?;
        }
        if let Some(note) = &plot.note {
            footer
                .draw(&Text::new(
                    note.clone(),
                    (96, 2),
                    (FONT_FAMILY, 14).into_font().color(&RGBColor(70, 70, 70)),
                ))
                .map_err(drawing)?;
        }
        root.present().map_err(drawing)?;
    }
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_coloured_bars_and_markers() {
        let counts: Vec<usize> = (0..40)
            .map(|i: i64| (400 - (i - 20).pow(2)) as usize)
            .collect();
        let plot = HistogramPlot {
            lower: -4.0,
            bin_width: 0.2,
            counts: &counts,
            title: "Signed distance".into(),
            x_label: "signed distance (mm)".into(),
            y_label: "points".into(),
            colours: ColourScale::Diverging,
            colour_range: (-4.0, 4.0),
            markers: vec![
                Marker {
                    at: -2.5,
                    label: "-2.5".into(),
                    colour: [0, 0, 0],
                },
                Marker {
                    at: 2.5,
                    label: "+2.5".into(),
                    colour: [0, 0, 0],
                },
            ],
            note: Some("3 below, 1 above the range".into()),
        };
        let image = render_histogram(&plot).unwrap();
        assert_eq!((image.width, image.height), (WIDTH, HEIGHT));
        let has = |c: [u8; 3]| image.pixels.chunks(3).any(|p| p == c);
        // The outermost non-empty bars (centres −3.7 and +3.7 mm) carry the blue and red ends.
        assert!(has(ColourScale::Diverging.rgb(0.3 / 8.0)));
        assert!(has(ColourScale::Diverging.rgb(7.7 / 8.0)));
        crate::image::keep_picture("histogram.png", &image);
    }

    #[test]
    fn empty_is_an_error() {
        let plot = HistogramPlot {
            lower: 0.0,
            bin_width: 1.0,
            counts: &[],
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            colours: ColourScale::Diverging,
            colour_range: (0.0, 1.0),
            markers: vec![],
            note: None,
        };
        assert!(render_histogram(&plot).is_err());
    }
}
