//! Small charts drawn straight as SVG text for the report: grouped bars (one figure per
//! scenario and method) and overlaid histograms (one step line per method). Vector, a few
//! kilobytes each, and every bar carries its value as a tooltip.

use super::html::escape;
use std::fmt::Write;

const WIDTH: f64 = 760.0;
const HEIGHT: f64 = 320.0;
const MARGIN_LEFT: f64 = 64.0;
const MARGIN_RIGHT: f64 = 16.0;
const MARGIN_TOP: f64 = 34.0;
/// Room for slanted group labels and the legend under the plot.
const MARGIN_BOTTOM: f64 = 86.0;
const FONT: &str = "system-ui, 'DejaVu Sans', sans-serif";
/// About this many ticks on an axis.
const TICKS: f64 = 5.0;
/// Share of a group's width left empty between groups.
const GROUP_GAP: f64 = 0.25;
const MAX_TICK_DECIMALS: usize = 6;

/// One data series: a method, drawn in one colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    pub colour: [u8; 3],
}

/// The bars of one group (a scenario), one value per series (`None`: not measured).
#[derive(Clone, Debug, PartialEq)]
pub struct BarGroup {
    pub label: String,
    pub values: Vec<Option<f64>>,
}

/// A horizontal (bar chart) or vertical (histogram) line at a value: a target, a band edge.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceLine {
    pub at: f64,
    pub label: String,
    pub colour: [u8; 3],
}

/// Bars grouped by scenario, coloured by series.
#[derive(Clone, Debug, PartialEq)]
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub groups: Vec<BarGroup>,
    /// Axis range; `None`: from 0 (or the lowest value, if negative) to the highest value
    /// and reference line. Bars beyond it are cut at the edge and marked with a triangle.
    pub y_range: Option<(f64, f64)>,
    pub lines: Vec<ReferenceLine>,
    /// Decimals of the values in the tooltips.
    pub decimals: usize,
}

/// One histogram: bins of equal width from `lower`.
#[derive(Clone, Debug, PartialEq)]
pub struct HistogramSeries {
    pub series: Series,
    pub lower: f64,
    pub bin_width: f64,
    pub counts: Vec<usize>,
}

/// Histograms drawn over each other as step lines of the share of points per bin, so that
/// series with different point counts compare.
#[derive(Clone, Debug, PartialEq)]
pub struct HistogramChart {
    pub title: String,
    pub x_label: String,
    pub histograms: Vec<HistogramSeries>,
    pub lines: Vec<ReferenceLine>,
}

fn colour([r, g, b]: [u8; 3]) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// A round step giving about [`TICKS`] ticks over `span`.
fn tick_step(span: f64) -> f64 {
    if !(span > 0.0 && span.is_finite()) {
        return 1.0;
    }
    let raw = span / TICKS;
    let power = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * power)
}

/// Ticks at multiples of the step within `[lo, hi]`, with the decimals they need.
fn ticks(lo: f64, hi: f64) -> (Vec<f64>, usize) {
    let step = tick_step(hi - lo);
    let mut decimals = 0;
    while decimals < MAX_TICK_DECIMALS && {
        let scaled = step * 10f64.powi(decimals as i32);
        (scaled - scaled.round()).abs() > 1e-9 * scaled.max(1.0)
    } {
        decimals += 1;
    }
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    ((first..=last).map(|k| k as f64 * step).collect(), decimals)
}

/// Linear map from data to pixels.
#[derive(Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    from: f64,
    to: f64,
}

impl Axis {
    fn at(&self, v: f64) -> f64 {
        self.from + (v - self.lo) / (self.hi - self.lo) * (self.to - self.from)
    }
}

fn open(svg: &mut String, title: &str) {
    let _ = write!(
        svg,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {WIDTH} {HEIGHT}\" \
font-family=\"{FONT}\" font-size=\"12\">\
<rect width=\"{WIDTH}\" height=\"{HEIGHT}\" fill=\"#ffffff\"/>\
<text x=\"{}\" y=\"20\" font-size=\"14\" font-weight=\"600\" text-anchor=\"middle\">{}</text>",
        WIDTH / 2.0,
        escape(title)
    );
}

/// Horizontal grid lines and labels of a value axis.
fn y_axis(svg: &mut String, y: Axis, label: &str) {
    let (values, decimals) = ticks(y.lo, y.hi);
    for v in values {
        let py = y.at(v);
        let _ = write!(
            svg,
            "<line x1=\"{MARGIN_LEFT}\" x2=\"{}\" y1=\"{py:.1}\" y2=\"{py:.1}\" stroke=\"#e3e6ea\"/>\
<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"#444\">{v:.decimals$}</text>",
            WIDTH - MARGIN_RIGHT,
            MARGIN_LEFT - 6.0,
            py + 4.0
        );
    }
    let mid = 0.5 * (y.from + y.to);
    let _ = write!(
        svg,
        "<text transform=\"translate(16 {mid:.1}) rotate(-90)\" text-anchor=\"middle\" \
fill=\"#444\">{}</text><line x1=\"{MARGIN_LEFT}\" x2=\"{MARGIN_LEFT}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#888\"/>",
        escape(label),
        y.to,
        y.from
    );
}

fn legend(svg: &mut String, series: &[Series]) {
    let mut x = MARGIN_LEFT;
    let y = HEIGHT - 12.0;
    for s in series {
        let _ = write!(
            svg,
            "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"12\" height=\"12\" fill=\"{}\"/>\
<text x=\"{:.1}\" y=\"{y:.1}\">{}</text>",
            y - 10.0,
            colour(s.colour),
            x + 16.0,
            escape(&s.name)
        );
        x += 28.0 + 7.0 * s.name.chars().count() as f64;
    }
}

impl BarChart {
    /// The chart as an SVG document.
    pub fn to_svg(&self) -> String {
        let values = self.groups.iter().flat_map(|g| g.values.iter().flatten());
        let (lo, hi) = self.y_range.unwrap_or_else(|| {
            let (mut lo, mut hi) = (0.0f64, f64::NEG_INFINITY);
            for &v in values.chain(self.lines.iter().map(|l| &l.at)) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
                hi = lo + 1.0;
            }
            (lo, hi + 0.05 * (hi - lo))
        });
        let y = Axis {
            lo,
            hi,
            from: HEIGHT - MARGIN_BOTTOM,
            to: MARGIN_TOP,
        };
        let mut svg = String::new();
        open(&mut svg, &self.title);
        y_axis(&mut svg, y, &self.y_label);
        let plot_width = WIDTH - MARGIN_LEFT - MARGIN_RIGHT;
        let group_width = plot_width / self.groups.len().max(1) as f64;
        let n = self.series.len().max(1) as f64;
        let bar_width = group_width * (1.0 - GROUP_GAP) / n;
        let base = y.at(lo.max(0.0).min(hi));
        for (g, group) in self.groups.iter().enumerate() {
            let left = MARGIN_LEFT + g as f64 * group_width + 0.5 * GROUP_GAP * group_width;
            for (k, value) in group.values.iter().enumerate() {
                let Some(v) = value.filter(|v| v.is_finite()) else {
                    continue;
                };
                let s = self.series.get(k).map_or([128; 3], |s| s.colour);
                let x = left + k as f64 * bar_width;
                let top = y.at(v.clamp(lo, hi));
                let (y0, h) = (top.min(base), (top - base).abs().max(1.0));
                let name = self.series.get(k).map_or("", |s| s.name.as_str());
                let _ = write!(
                    svg,
                    "<rect x=\"{x:.1}\" y=\"{y0:.1}\" width=\"{:.1}\" height=\"{h:.1}\" fill=\"{}\">\
<title>{} · {}: {v:.d$}</title></rect>",
                    (bar_width - 1.0).max(1.0),
                    colour(s),
                    escape(&group.label),
                    escape(name),
                    d = self.decimals
                );
                if v > hi || v < lo {
                    // Cut at the axis: a triangle pointing the way the bar goes on.
                    let cx = x + 0.5 * bar_width;
                    let (tip, back) = if v > hi {
                        (y.to - 7.0, y.to - 1.0)
                    } else {
                        (y.from + 7.0, y.from + 1.0)
                    };
                    let _ = write!(
                        svg,
                        "<path d=\"M{:.1} {back:.1} L{cx:.1} {tip:.1} L{:.1} {back:.1} Z\" fill=\"{}\"/>",
                        cx - 4.0,
                        cx + 4.0,
                        colour(s)
                    );
                }
            }
            let cx = MARGIN_LEFT + (g as f64 + 0.5) * group_width;
            let ly = HEIGHT - MARGIN_BOTTOM + 14.0;
            let _ = write!(
                svg,
                "<text transform=\"translate({cx:.1} {ly:.1}) rotate(-20)\" text-anchor=\"end\" fill=\"#333\">{}</text>",
                escape(&group.label)
            );
        }
        for line in &self.lines {
            if line.at < lo || line.at > hi {
                continue;
            }
            let py = y.at(line.at);
            let _ = write!(
                svg,
                "<line x1=\"{MARGIN_LEFT}\" x2=\"{}\" y1=\"{py:.1}\" y2=\"{py:.1}\" stroke=\"{}\" \
stroke-width=\"1.5\" stroke-dasharray=\"6 4\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\" \
fill=\"{}\" font-size=\"11\">{}</text>",
                WIDTH - MARGIN_RIGHT,
                colour(line.colour),
                WIDTH - MARGIN_RIGHT - 2.0,
                py - 4.0,
                colour(line.colour),
                escape(&line.label)
            );
        }
        let _ = write!(
            svg,
            "<line x1=\"{MARGIN_LEFT}\" x2=\"{}\" y1=\"{base:.1}\" y2=\"{base:.1}\" stroke=\"#888\"/>",
            WIDTH - MARGIN_RIGHT
        );
        legend(&mut svg, &self.series);
        svg.push_str("</svg>");
        svg
    }
}

impl HistogramChart {
    /// The chart as an SVG document.
    pub fn to_svg(&self) -> String {
        let (mut x_lo, mut x_hi, mut top) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for h in &self.histograms {
            let total: usize = h.counts.iter().sum();
            if total == 0 || h.counts.is_empty() {
                continue;
            }
            x_lo = x_lo.min(h.lower);
            x_hi = x_hi.max(h.lower + h.bin_width * h.counts.len() as f64);
            let peak = h.counts.iter().copied().max().unwrap_or(0) as f64 / total as f64;
            top = top.max(peak);
        }
        if x_hi.partial_cmp(&x_lo) != Some(std::cmp::Ordering::Greater) {
            (x_lo, x_hi) = (-1.0, 1.0);
        }
        let percent_top = if top > 0.0 { 100.0 * top * 1.08 } else { 1.0 };
        let x = Axis {
            lo: x_lo,
            hi: x_hi,
            from: MARGIN_LEFT,
            to: WIDTH - MARGIN_RIGHT,
        };
        let y = Axis {
            lo: 0.0,
            hi: percent_top,
            from: HEIGHT - MARGIN_BOTTOM,
            to: MARGIN_TOP,
        };
        let mut svg = String::new();
        open(&mut svg, &self.title);
        y_axis(&mut svg, y, "share of points per bin (%)");
        let (xs, decimals) = ticks(x_lo, x_hi);
        let axis_y = y.from;
        for v in xs {
            let px = x.at(v);
            let _ = write!(
                svg,
                "<line x1=\"{px:.1}\" x2=\"{px:.1}\" y1=\"{axis_y:.1}\" y2=\"{:.1}\" stroke=\"#888\"/>\
<text x=\"{px:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#444\">{v:.decimals$}</text>",
                axis_y + 4.0,
                axis_y + 17.0
            );
        }
        let _ = write!(
            svg,
            "<line x1=\"{MARGIN_LEFT}\" x2=\"{}\" y1=\"{axis_y:.1}\" y2=\"{axis_y:.1}\" stroke=\"#888\"/>\
<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#444\">{}</text>",
            WIDTH - MARGIN_RIGHT,
            0.5 * (x.from + x.to),
            axis_y + 36.0,
            escape(&self.x_label)
        );
        for line in &self.lines {
            if line.at < x_lo || line.at > x_hi {
                continue;
            }
            let px = x.at(line.at);
            let _ = write!(
                svg,
                "<line x1=\"{px:.1}\" x2=\"{px:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" \
stroke-dasharray=\"5 4\"/><text x=\"{:.1}\" y=\"{:.1}\" fill=\"{}\" font-size=\"11\">{}</text>",
                y.from,
                y.to,
                colour(line.colour),
                px + 3.0,
                y.to + 10.0,
                colour(line.colour),
                escape(&line.label)
            );
        }
        for h in &self.histograms {
            let total: usize = h.counts.iter().sum();
            if total == 0 {
                continue;
            }
            let mut path = format!("M{:.1} {:.1}", x.at(h.lower), y.at(0.0));
            for (i, &c) in h.counts.iter().enumerate() {
                let share = 100.0 * c as f64 / total as f64;
                let (a, b) = (
                    h.lower + i as f64 * h.bin_width,
                    h.lower + (i + 1) as f64 * h.bin_width,
                );
                let py = y.at(share);
                let _ = write!(path, " L{:.1} {py:.1} L{:.1} {py:.1}", x.at(a), x.at(b));
            }
            let end = h.lower + h.counts.len() as f64 * h.bin_width;
            let _ = write!(path, " L{:.1} {:.1}", x.at(end), y.at(0.0));
            let _ = write!(
                svg,
                "<path d=\"{path}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.8\"><title>{}</title></path>",
                colour(h.series.colour),
                escape(&h.series.name)
            );
        }
        let series: Vec<Series> = self.histograms.iter().map(|h| h.series.clone()).collect();
        legend(&mut svg, &series);
        svg.push_str("</svg>");
        svg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(name: &str) -> Series {
        Series {
            name: name.into(),
            colour: [10, 20, 30],
        }
    }

    #[test]
    fn ticks_are_round() {
        let shown = |lo: f64, hi: f64| {
            let (values, decimals) = ticks(lo, hi);
            values
                .iter()
                .map(|v| format!("{v:.decimals$}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        assert_eq!(shown(0.0, 1.0), "0.0 0.2 0.4 0.6 0.8 1.0");
        assert_eq!(shown(90.0, 100.0), "90 92 94 96 98 100");
        assert_eq!(shown(-5.0, 5.0), "-4 -2 0 2 4");
        assert_eq!(shown(0.0, 1.2), "0.00 0.25 0.50 0.75 1.00");
    }

    #[test]
    fn bars_carry_values_and_mark_cut_ones() {
        let chart = BarChart {
            title: "t".into(),
            y_label: "%".into(),
            series: vec![series("map"), series("shell")],
            groups: vec![
                BarGroup {
                    label: "plate:30".into(),
                    values: vec![Some(99.5), Some(80.0)],
                },
                BarGroup {
                    label: "none".into(),
                    values: vec![None, Some(100.0)],
                },
            ],
            y_range: Some((90.0, 100.0)),
            lines: vec![ReferenceLine {
                at: 99.0,
                label: "target 99 %".into(),
                colour: [200, 0, 0],
            }],
            decimals: 1,
        };
        let svg = chart.to_svg();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        assert_eq!(
            svg.matches("<rect x=").count(),
            3 + 2,
            "3 bars and 2 legend keys"
        );
        assert!(svg.contains("<title>plate:30 · shell: 80.0</title>"));
        assert_eq!(
            svg.matches("<path").count(),
            1,
            "one bar cut below the axis"
        );
        assert!(svg.contains("target 99 %"));
    }

    #[test]
    fn histograms_are_shares_of_their_own_points() {
        let chart = HistogramChart {
            title: "h".into(),
            x_label: "mm".into(),
            histograms: vec![
                HistogramSeries {
                    series: series("a"),
                    lower: -1.0,
                    bin_width: 1.0,
                    counts: vec![1, 3],
                },
                HistogramSeries {
                    series: series("b"),
                    lower: -1.0,
                    bin_width: 1.0,
                    counts: vec![10, 30],
                },
            ],
            lines: Vec::new(),
        };
        let svg = chart.to_svg();
        let paths: Vec<&str> = svg
            .match_indices("<path d=\"")
            .map(|(i, _)| &svg[i..])
            .collect();
        assert_eq!(paths.len(), 2);
        let d = |p: &str| p[9..p.find("\" fill").unwrap()].to_string();
        assert_eq!(d(paths[0]), d(paths[1]), "same shares draw the same line");
    }
}
