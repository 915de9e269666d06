//! A self-contained HTML report: one file that opens in any browser without a network —
//! pictures as base64 PNG `data:` URIs, charts as inline SVG, the style sheet inline, no
//! scripts. The demo builds one; any command can.
//!
//! The page is a plain tree ([`Page`] → [`Section`] → [`Block`]) rendered by hand rather than
//! by a template crate: a dozen element kinds and one escaping function (tested) do not need a
//! macro language, and everything a caller passes in as text is escaped.

mod chart;
mod html;

pub use chart::{BarChart, BarGroup, HistogramChart, HistogramSeries, ReferenceLine, Series};
pub use html::{escape, render_page};

use crate::atomic::write_bytes_atomically;
use crate::error::WriteError;
use std::path::Path;

/// The whole report.
#[derive(Clone, Debug, Default)]
pub struct Page {
    /// Shown as the heading and in the browser's tab.
    pub title: String,
    /// One line under the title (what was run, when, how long it took).
    pub subtitle: Option<String>,
    pub sections: Vec<Section>,
    /// Small print at the bottom (versions, the command that made the page).
    pub footer: Option<String>,
}

/// A titled part of the page; listed in the contents at the top and linked by `id`.
#[derive(Clone, Debug, Default)]
pub struct Section {
    /// Anchor name: letters, digits, `-` and `_` (anything else is replaced by `-`).
    pub id: String,
    pub title: String,
    pub blocks: Vec<Block>,
}

/// One piece of a section.
#[derive(Clone, Debug)]
pub enum Block {
    /// A paragraph. Text between backticks is set as code.
    Paragraph(String),
    /// A paragraph in small grey type (how a figure was made, caveats).
    Note(String),
    /// A heading inside a section, with its blocks.
    Subsection {
        title: String,
        blocks: Vec<Block>,
    },
    Table(Table),
    /// Figures side by side, wrapping onto more rows on narrow screens.
    Figures(Vec<Figure>),
    /// A two-column list of settings or figures: name, value.
    Facts(Vec<(String, String)>),
    /// Preformatted text (a command line, a terminal table).
    Code(String),
}

/// A picture with its caption.
#[derive(Clone, Debug)]
pub struct Figure {
    pub image: Image,
    pub caption: String,
    /// A file beside the report with the same picture or its data (relative link), if any.
    pub link: Option<String>,
    /// Take the whole width of the row instead of sharing it.
    pub wide: bool,
}

impl Figure {
    pub fn png(bytes: Vec<u8>, caption: impl Into<String>) -> Figure {
        Figure {
            image: Image::Png(bytes),
            caption: caption.into(),
            link: None,
            wide: false,
        }
    }

    pub fn svg(svg: String, caption: impl Into<String>) -> Figure {
        Figure {
            image: Image::Svg(svg),
            caption: caption.into(),
            link: None,
            wide: false,
        }
    }

    pub fn linked(mut self, href: impl Into<String>) -> Figure {
        self.link = Some(href.into());
        self
    }

    pub fn wide(mut self) -> Figure {
        self.wide = true;
        self
    }
}

/// What a figure shows.
#[derive(Clone, Debug)]
pub enum Image {
    /// An encoded PNG file; embedded as a base64 `data:` URI.
    Png(Vec<u8>),
    /// An SVG document (from [`chart`] or plotters); embedded inline. An XML declaration or
    /// doctype at its start is dropped, fixed width and height give way to the page's.
    Svg(String),
}

/// A table; the first column is the row header.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub caption: Option<String>,
    pub header: Vec<String>,
    pub rows: Vec<Row>,
}

#[derive(Clone, Debug, Default)]
pub struct Row {
    pub cells: Vec<Cell>,
    /// Draw a rule above this row (the first row of a group).
    pub group_start: bool,
}

/// One table cell.
#[derive(Clone, Debug, Default)]
pub struct Cell {
    pub text: String,
    pub mark: Mark,
    /// A file beside the report (relative link).
    pub link: Option<String>,
    /// A tooltip (why a cell is marked, what the number is).
    pub title: Option<String>,
}

impl Cell {
    pub fn new(text: impl Into<String>) -> Cell {
        Cell {
            text: text.into(),
            ..Cell::default()
        }
    }

    pub fn marked(text: impl Into<String>, mark: Mark) -> Cell {
        Cell {
            text: text.into(),
            mark,
            ..Cell::default()
        }
    }

    pub fn linked(mut self, href: impl Into<String>) -> Cell {
        self.link = Some(href.into());
        self
    }

    pub fn titled(mut self, title: impl Into<String>) -> Cell {
        self.title = Some(title.into());
        self
    }
}

/// How a cell is set off.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mark {
    #[default]
    Plain,
    /// Meets its target (green).
    Pass,
    /// Misses its target (red).
    Fail,
    /// Not applicable or not measured (grey).
    Muted,
}

/// Renders `page` and writes it atomically.
pub fn write_report(path: &Path, page: &Page) -> Result<(), WriteError> {
    write_bytes_atomically(path, render_page(page).as_bytes())
}
