//! The page as HTML text.

use super::{Block, Cell, Figure, Image, Mark, Page, Row, Section, Table};
use base64::Engine;
use std::fmt::Write;

const STYLE: &str = include_str!("style.css");
/// Nothing may be fetched: pictures are `data:` URIs, the style is inline, there are no
/// scripts. The browser enforces it, so a page that looks right offline is self-contained.
const CONTENT_SECURITY_POLICY: &str =
    "default-src 'none'; img-src data:; style-src 'unsafe-inline'";

/// Text made safe for element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Escaped text with `backtick spans` set as code.
fn rich(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for (i, part) in text.split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<code>{}</code>", escape(part));
        } else {
            out.push_str(&escape(part));
        }
    }
    out
}

/// An anchor name from free text.
fn anchor(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// The whole page as one HTML document.
pub fn render_page(page: &Page) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
<meta http-equiv=\"Content-Security-Policy\" content=\"{CONTENT_SECURITY_POLICY}\">\n\
<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
<title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n<header>\n<h1>{}</h1>\n",
        escape(&page.title),
        escape(&page.title)
    );
    if let Some(subtitle) = &page.subtitle {
        let _ = writeln!(out, "<p class=\"subtitle\">{}</p>", rich(subtitle));
    }
    if page.sections.len() > 1 {
        out.push_str("<nav><ol>\n");
        for section in &page.sections {
            let _ = writeln!(
                out,
                "<li><a href=\"#{}\">{}</a></li>",
                anchor(&section.id),
                escape(&section.title)
            );
        }
        out.push_str("</ol></nav>\n");
    }
    out.push_str("</header>\n<main>\n");
    for section in &page.sections {
        render_section(&mut out, section);
    }
    out.push_str("</main>\n");
    if let Some(footer) = &page.footer {
        let _ = writeln!(out, "<footer>{}</footer>", rich(footer));
    }
    out.push_str("</body>\n</html>\n");
    out
}

fn render_section(out: &mut String, section: &Section) {
    let _ = writeln!(
        out,
        "<section id=\"{}\">\n<h2>{}</h2>",
        anchor(&section.id),
        escape(&section.title)
    );
    for block in &section.blocks {
        render_block(out, block);
    }
    out.push_str("</section>\n");
}

fn render_block(out: &mut String, block: &Block) {
    match block {
        Block::Paragraph(text) => {
            let _ = writeln!(out, "<p>{}</p>", rich(text));
        }
        Block::Note(text) => {
            let _ = writeln!(out, "<p class=\"note\">{}</p>", rich(text));
        }
        Block::Subsection { title, blocks } => {
            let _ = writeln!(out, "<div class=\"sub\">\n<h3>{}</h3>", escape(title));
            for b in blocks {
                render_block(out, b);
            }
            out.push_str("</div>\n");
        }
        Block::Table(table) => render_table(out, table),
        Block::Figures(figures) => {
            out.push_str("<div class=\"figures\">\n");
            for figure in figures {
                render_figure(out, figure);
            }
            out.push_str("</div>\n");
        }
        Block::Facts(facts) => {
            out.push_str("<dl class=\"facts\">\n");
            for (name, value) in facts {
                let _ = writeln!(out, "<dt>{}</dt><dd>{}</dd>", escape(name), rich(value));
            }
            out.push_str("</dl>\n");
        }
        Block::Code(text) => {
            let _ = writeln!(out, "<pre>{}</pre>", escape(text));
        }
    }
}

fn render_table(out: &mut String, table: &Table) {
    out.push_str("<div class=\"table\"><table>\n");
    if let Some(caption) = &table.caption {
        let _ = writeln!(out, "<caption>{}</caption>", rich(caption));
    }
    out.push_str("<thead><tr>");
    for h in &table.header {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for row in &table.rows {
        render_row(out, row);
    }
    out.push_str("</tbody></table></div>\n");
}

fn render_row(out: &mut String, row: &Row) {
    out.push_str(if row.group_start {
        "<tr class=\"group\">"
    } else {
        "<tr>"
    });
    for (i, cell) in row.cells.iter().enumerate() {
        let tag = if i == 0 { "th" } else { "td" };
        render_cell(out, tag, cell);
    }
    out.push_str("</tr>\n");
}

fn render_cell(out: &mut String, tag: &str, cell: &Cell) {
    let class = match cell.mark {
        Mark::Plain => "",
        Mark::Pass => " class=\"pass\"",
        Mark::Fail => " class=\"fail\"",
        Mark::Muted => " class=\"muted\"",
    };
    let title = cell
        .title
        .as_ref()
        .map(|t| format!(" title=\"{}\"", escape(t)))
        .unwrap_or_default();
    let text = escape(&cell.text);
    let content = match &cell.link {
        Some(href) => format!("<a href=\"{}\">{text}</a>", escape(href)),
        None => text,
    };
    let _ = write!(out, "<{tag}{class}{title}>{content}</{tag}>");
}

fn render_figure(out: &mut String, figure: &Figure) {
    let _ = write!(
        out,
        "<figure{}>",
        if figure.wide { " class=\"wide\"" } else { "" }
    );
    let caption = escape(&figure.caption);
    match &figure.image {
        Image::Png(bytes) => {
            let data = base64::engine::general_purpose::STANDARD.encode(bytes);
            let _ = write!(
                out,
                "<img src=\"data:image/png;base64,{data}\" alt=\"{caption}\">"
            );
        }
        Image::Svg(svg) => out.push_str(&inline_svg(svg)),
    }
    let _ = write!(out, "<figcaption>{}", rich(&figure.caption));
    if let Some(href) = &figure.link {
        let _ = write!(
            out,
            " <a class=\"file\" href=\"{}\">{}</a>",
            escape(href),
            escape(href)
        );
    }
    out.push_str("</figcaption></figure>\n");
}

/// An SVG document ready to sit inside the page: no XML declaration or doctype, and a root
/// element that scales with the page (a `viewBox` instead of fixed width and height).
fn inline_svg(svg: &str) -> String {
    let Some(start) = svg.find("<svg") else {
        return String::new();
    };
    let body = &svg[start..];
    let Some(end) = body.find('>') else {
        return String::new();
    };
    let (root, rest) = body.split_at(end);
    let attribute = |name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let from = root.find(&key)? + key.len();
        let to = root[from..].find('"')? + from;
        Some(root[from..to].to_string())
    };
    let without = |text: &str, name: &str| -> String {
        let key = format!(" {name}=\"");
        match text.find(&key) {
            Some(from) => match text[from + key.len()..].find('"') {
                Some(len) => format!("{}{}", &text[..from], &text[from + key.len() + len + 1..]),
                None => text.to_string(),
            },
            None => text.to_string(),
        }
    };
    let mut new_root = root.to_string();
    let view_box = attribute("viewBox").or_else(|| {
        let w = attribute("width")?;
        let h = attribute("height")?;
        Some(format!("0 0 {w} {h}"))
    });
    if let Some(view_box) = view_box {
        new_root = without(&without(&without(&new_root, "width"), "height"), "viewBox");
        new_root = format!("{new_root} viewBox=\"{view_box}\"");
    }
    format!("{new_root} class=\"inline\"{rest}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Figure, Page, Section};

    #[test]
    fn escapes_markup_and_quotes() {
        assert_eq!(
            escape(r#"<a href="x">'&'</a>"#),
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;"
        );
        assert_eq!(rich("run `a<b` now"), "run <code>a&lt;b</code> now");
        assert_eq!(anchor("plate:30 mm"), "plate-30-mm");
    }

    #[test]
    fn svg_loses_declaration_and_fixed_size() {
        let svg = "<?xml version=\"1.0\"?>\n<svg width=\"1600\" height=\"1400\" \
viewBox=\"0 0 1600 1400\" xmlns=\"http://www.w3.org/2000/svg\"><rect/></svg>";
        let inline = inline_svg(svg);
        assert!(inline.starts_with("<svg"), "{inline}");
        assert!(!inline.contains("width=\"1600\""), "{inline}");
        assert!(inline.contains("viewBox=\"0 0 1600 1400\""), "{inline}");
        assert!(inline.ends_with("<rect/></svg>"), "{inline}");
        let sized = inline_svg("<svg width=\"10\" height=\"20\"><g/></svg>");
        assert!(sized.contains("viewBox=\"0 0 10 20\""), "{sized}");
        assert!(!sized.contains("width="), "{sized}");
    }

    #[test]
    fn page_is_one_document_that_fetches_nothing() {
        let page = Page {
            title: "T <1>".into(),
            subtitle: Some("s".into()),
            sections: vec![
                Section {
                    id: "a b".into(),
                    title: "A".into(),
                    blocks: vec![
                        Block::Paragraph("p `c`".into()),
                        Block::Figures(vec![Figure::png(vec![1, 2, 3], "pic \"q\"")]),
                    ],
                },
                Section {
                    id: "b".into(),
                    title: "B".into(),
                    blocks: vec![Block::Table(Table {
                        caption: None,
                        header: vec!["x".into(), "y".into()],
                        rows: vec![Row {
                            cells: vec![Cell::new("r"), Cell::marked("1", Mark::Fail)],
                            group_start: true,
                        }],
                    })],
                },
            ],
            footer: None,
        };
        let html = render_page(&page);
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.contains("<title>T &lt;1&gt;</title>"));
        assert!(html.contains("<a href=\"#a-b\">A</a>"));
        assert!(html.contains("src=\"data:image/png;base64,AQID\""));
        assert!(html.contains("alt=\"pic &quot;q&quot;\""));
        assert!(html.contains("<td class=\"fail\">1</td>"));
        assert!(html.contains("<p>p <code>c</code></p>"));
        // Nothing that loads from elsewhere.
        for needle in [
            "http://", "https://", "<script", "<link", " src=\"/", "@import",
        ] {
            let found = html
                .match_indices(needle)
                .filter(|(i, _)| !html[..*i].ends_with("xmlns=\""))
                .count();
            assert_eq!(found, 0, "`{needle}` in the page");
        }
    }
}
