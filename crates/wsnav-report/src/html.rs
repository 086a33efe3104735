//! One self-contained HTML page (inline SVG and CSS, no script, no network): a title, a verdict,
//! then sections, each a title and blocks (text, tables, charts, definitions). The run report
//! ([`crate::report::Report::page`]), the fleet report ([`crate::fleet::page`]) and any other
//! command's page (the outage sweep) are built from these.
//!
//! ```
//! use wsnav_report::html::{Page, Section, Table};
//! use wsnav_report::svg::{Chart, Style};
//!
//! let mut chart = Chart::new("sweep", "error at 60 s into the outage", 640.0, 300.0);
//! chart.line("fused", &[(10.0, 0.1), (30.0, 0.3), (60.0, 0.6)], Style::solid("#ff7f0e"));
//! let table = Table::new(vec!["filter".into(), "P50 (%)".into()]).row(vec!["fused".into(), "0.21".into()]);
//! let mut page = Page::new("garage.mcap: outage sweep");
//! page.verdict("use fused: P80 of the error at the outage's end, % of distance, 0.21 % ...");
//! page.push(
//!     Section::new("sweep", "Outage sweep")
//!         .text("Outages of 10-120 s slid across the log; errors against the withheld GNSS fixes.")
//!         .table(table)
//!         .svg(chart.render()),
//! );
//! let html = page.render();
//! assert!(html.starts_with("<!DOCTYPE html>") && html.contains("id=\"sweep\""));
//! ```

use std::fmt::Write as _;
use std::path::Path;

use crate::svg::escape;

/// A table: a header row and rows of text cells (escaped when rendered).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Table {
    /// Column headers.
    pub head: Vec<String>,
    /// Rows, each as many cells as `head`.
    pub rows: Vec<Vec<String>>,
    /// Rows to emphasise (the verdict's filter), by index.
    pub highlight: Vec<usize>,
    /// A caption above the table.
    pub caption: Option<String>,
}

impl Table {
    /// A table with these headers.
    pub fn new(head: Vec<String>) -> Self {
        Self { head, ..Self::default() }
    }

    /// With one more row.
    #[must_use]
    pub fn row(mut self, cells: Vec<String>) -> Self {
        self.rows.push(cells);
        self
    }

    /// With a caption.
    #[must_use]
    pub fn caption(mut self, caption: &str) -> Self {
        self.caption = Some(caption.to_owned());
        self
    }

    fn render(&self, out: &mut String) {
        out.push_str("<table>");
        if let Some(c) = &self.caption {
            let _ = write!(out, "<caption>{}</caption>", escape(c));
        }
        out.push_str("<thead><tr>");
        for h in &self.head {
            let _ = write!(out, "<th>{}</th>", escape(h));
        }
        out.push_str("</tr></thead><tbody>");
        for (i, r) in self.rows.iter().enumerate() {
            out.push_str(if self.highlight.contains(&i) { "<tr class=\"chosen\">" } else { "<tr>" });
            for (j, c) in r.iter().enumerate() {
                let numeric = j > 0 && looks_numeric(c);
                let _ = write!(out, "<td{}>{}</td>", if numeric { " class=\"num\"" } else { "" }, escape(c));
            }
            out.push_str("</tr>");
        }
        out.push_str("</tbody></table>");
    }
}

fn looks_numeric(c: &str) -> bool {
    let c = c.trim();
    c == "-"
        || c.parse::<f64>().is_ok()
        || c.trim_end_matches(['%', 'x', 's', 'm', ' ']).parse::<f64>().is_ok()
}

/// One block of a section.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// A paragraph of plain text (escaped).
    Text(String),
    /// Trusted HTML, as given (the page's own markup: emphasis, lists).
    Html(String),
    /// An SVG document, inlined.
    Svg(String),
    /// A table.
    Table(Table),
    /// Terms and what they mean (the metrics' definitions).
    Definitions(Vec<(String, String)>),
    /// A list of lines (escaped), in a monospace box: what a tool printed.
    Pre(String),
}

/// A section of a page: an anchor id, a title and its blocks.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    /// The anchor (`#id`), unique within the page.
    pub id: String,
    /// The heading.
    pub title: String,
    /// What it shows, in order.
    pub blocks: Vec<Block>,
}

impl Section {
    /// An empty section.
    pub fn new(id: &str, title: &str) -> Self {
        Self { id: id.to_owned(), title: title.to_owned(), blocks: Vec::new() }
    }

    /// With a paragraph of text.
    #[must_use]
    pub fn text(mut self, text: &str) -> Self {
        self.blocks.push(Block::Text(text.to_owned()));
        self
    }

    /// With trusted HTML.
    #[must_use]
    pub fn html(mut self, html: &str) -> Self {
        self.blocks.push(Block::Html(html.to_owned()));
        self
    }

    /// With an SVG chart (a [`crate::svg::Chart`]'s render).
    #[must_use]
    pub fn svg(mut self, svg: String) -> Self {
        self.blocks.push(Block::Svg(svg));
        self
    }

    /// With a table.
    #[must_use]
    pub fn table(mut self, table: Table) -> Self {
        self.blocks.push(Block::Table(table));
        self
    }

    /// With definitions.
    #[must_use]
    pub fn definitions(mut self, terms: Vec<(String, String)>) -> Self {
        self.blocks.push(Block::Definitions(terms));
        self
    }

    /// With preformatted text.
    #[must_use]
    pub fn pre(mut self, text: &str) -> Self {
        self.blocks.push(Block::Pre(text.to_owned()));
        self
    }

    fn render(&self, out: &mut String) {
        let _ = write!(out, "<section id=\"{}\"><h2>{}</h2>", escape(&self.id), escape(&self.title));
        for b in &self.blocks {
            match b {
                Block::Text(t) => {
                    let _ = write!(out, "<p>{}</p>", escape(t));
                }
                Block::Html(h) => out.push_str(h),
                Block::Svg(s) => {
                    let _ = write!(out, "<figure>{s}</figure>");
                }
                Block::Table(t) => t.render(out),
                Block::Definitions(terms) => {
                    out.push_str("<dl>");
                    for (term, what) in terms {
                        let _ = write!(out, "<dt>{}</dt><dd>{}</dd>", escape(term), escape(what));
                    }
                    out.push_str("</dl>");
                }
                Block::Pre(t) => {
                    let _ = write!(out, "<pre>{}</pre>", escape(t));
                }
            }
        }
        out.push_str("</section>");
    }
}

/// A whole page; see the module docs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Page {
    /// The title (the `<title>` and the `<h1>`).
    pub title: String,
    /// The verdict, shown first, boxed (None: no verdict box).
    pub verdict: Option<String>,
    /// Lines under the title: what was run.
    pub lead: Vec<String>,
    /// The sections, in order.
    pub sections: Vec<Section>,
    /// The footer line (what wrote the page).
    pub footer: String,
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1.5em auto;max-width:1180px;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.2em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}\
.lead{color:#555;margin:.1em 0}\
.verdict{background:#eef6ee;border-left:6px solid #2e7d32;padding:.7em 1em;font-size:1.1em;margin:1em 0}\
.verdict.none{background:#fff6e5;border-left-color:#e69500}\
nav{font-size:.9em;margin:.5em 0}nav a{margin-right:1em;color:#1f5fa8}\
table{border-collapse:collapse;margin:.6em 0;font-size:.92em}caption{text-align:left;color:#555;padding:.2em 0}\
th,td{border:1px solid #ddd;padding:.25em .6em}th{background:#f3f3f3;text-align:left}td.num{text-align:right;font-variant-numeric:tabular-nums}\
tr.chosen td{background:#eef6ee;font-weight:600}\
dl{font-size:.9em;display:grid;grid-template-columns:max-content auto;gap:.2em 1em}dt{font-weight:600}dd{margin:0}\
figure{margin:.8em 0;overflow-x:auto}svg{max-width:100%;height:auto}\
pre{background:#f7f7f7;border:1px solid #e3e3e3;padding:.6em;overflow-x:auto;font-size:.85em}\
footer{color:#777;font-size:.85em;margin-top:2em;border-top:1px solid #ddd;padding-top:.5em}";

impl Page {
    /// An empty page.
    pub fn new(title: &str) -> Self {
        Self {
            title: title.to_owned(),
            footer: format!("wsnav {}", env!("CARGO_PKG_VERSION")),
            ..Self::default()
        }
    }

    /// Set the verdict.
    pub fn verdict(&mut self, text: &str) -> &mut Self {
        self.verdict = Some(text.to_owned());
        self
    }

    /// Add a section at the end.
    pub fn push(&mut self, section: Section) -> &mut Self {
        self.sections.push(section);
        self
    }

    /// The page as HTML.
    pub fn render(&self) -> String {
        let mut out = String::with_capacity(256 * 1024);
        let _ = write!(
            out,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{}</title><style>{STYLE}</style></head><body>",
            escape(&self.title)
        );
        let _ = write!(out, "<h1>{}</h1>", escape(&self.title));
        for l in &self.lead {
            let _ = write!(out, "<p class=\"lead\">{}</p>", escape(l));
        }
        if let Some(v) = &self.verdict {
            let none = if v.starts_with("use ") { "" } else { " none" };
            let _ = write!(out, "<p class=\"verdict{none}\" id=\"verdict\">{}</p>", verdict_html(v));
        }
        if self.sections.len() > 1 {
            out.push_str("<nav>");
            for s in &self.sections {
                let _ = write!(out, "<a href=\"#{}\">{}</a>", escape(&s.id), escape(&s.title));
            }
            out.push_str("</nav>");
        }
        for s in &self.sections {
            s.render(&mut out);
        }
        let _ = writeln!(out, "<footer>{}</footer></body></html>", escape(&self.footer));
        out
    }

    /// Write the page to `path`, staged and renamed into place.
    pub fn write(&self, path: &Path) -> Result<(), wsnav_run::output::OutputError> {
        wsnav_run::output::write_file(path, self.render().as_bytes())
    }
}

/// The verdict with its first words (`use fused:`) in bold.
fn verdict_html(v: &str) -> String {
    match v.split_once(':') {
        Some((head, rest)) if head.starts_with("use ") => {
            format!("<strong>{}:</strong>{}", escape(head), escape(rest))
        }
        _ => escape(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_page_escapes_text_and_keeps_markup() {
        let mut p = Page::new("a <b> & c");
        p.verdict("use gyro: 1 < 2.");
        p.push(
            Section::new("s", "S")
                .text("x < y")
                .html("<em>ok</em>")
                .table(Table::new(vec!["a".into(), "b".into()]).row(vec!["<i>".into(), "1.5".into()])),
        );
        let h = p.render();
        assert!(h.contains("<title>a &lt;b&gt; &amp; c</title>"));
        assert!(h.contains("<strong>use gyro:</strong> 1 &lt; 2."));
        assert!(h.contains("<p>x &lt; y</p><em>ok</em>"));
        assert!(h.contains("<td>&lt;i&gt;</td><td class=\"num\">1.5</td>"));
        assert!(!h.contains("<script") && !h.contains("http"), "no script, nothing fetched");
    }
}
