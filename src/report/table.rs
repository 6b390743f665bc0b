//! Tables of text, as SVG (for figures next to the charts) and as HTML (for the index).
//!
//! The SVG layout is a fixed grid whose column widths come from the estimated width of the
//! longest cell ([`super::text_width`]), with padding for the estimate's error. A column whose
//! body cells all look like numbers is right-aligned so that digits line up.

use std::fmt::Write as _;

use super::{escape_xml, text_width, FONT, WARNING_COLOR};

/// A titled table with optional warning notes below it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Title above the table.
    pub title: String,
    /// Column headings.
    pub header: Vec<String>,
    /// Body rows; a row shorter than the widest one is padded with empty cells.
    pub rows: Vec<Vec<String>>,
    /// Warnings, shown below the table in a warning colour.
    pub notes: Vec<String>,
}

const CELL_PX: f64 = 13.0;
const TITLE_PX: f64 = 15.0;
const ROW_H: f64 = 22.0;
const PAD: f64 = 10.0;
const MARGIN: f64 = 10.0;

impl Table {
    /// Number of columns: the longest of the header and the rows.
    fn columns(&self) -> usize {
        self.rows
            .iter()
            .map(Vec::len)
            .chain(std::iter::once(self.header.len()))
            .max()
            .unwrap_or(0)
    }

    /// Whether column `c` is right-aligned: every non-empty body cell starts like a number.
    fn numeric(&self, c: usize) -> bool {
        let mut cells = self
            .rows
            .iter()
            .filter_map(|r| r.get(c))
            .filter(|s| !s.trim().is_empty())
            .peekable();
        cells.peek().is_some() && cells.all(|s| looks_numeric(s))
    }
}

/// Whether `s` starts like a number ("1.2e3 mm", "-0.5", "−3", "+2 ± 1", ".5").
fn looks_numeric(s: &str) -> bool {
    let mut chars = s.trim_start().chars();
    match chars.next() {
        Some(c) if c.is_ascii_digit() => true,
        Some('-' | '+' | '−' | '.') => {
            chars.next().is_some_and(|c| c.is_ascii_digit() || c == '.')
        }
        _ => false,
    }
}

/// The table as a standalone SVG document laid out as plain `<text>` rows.
pub fn table_svg(t: &Table) -> String {
    let ncol = t.columns();
    let widths: Vec<f64> = (0..ncol)
        .map(|c| {
            let header = t
                .header
                .get(c)
                .map_or(0.0, |h| text_width(h, CELL_PX) * 1.08);
            let body = t
                .rows
                .iter()
                .filter_map(|r| r.get(c))
                .map(|s| text_width(s, CELL_PX))
                .fold(0.0, f64::max);
            header.max(body) + 2.0 * PAD
        })
        .collect();
    let grid: f64 = widths.iter().sum();
    let title_w = text_width(&t.title, TITLE_PX) * 1.08;
    let notes_w = t
        .notes
        .iter()
        .map(|n| text_width(n, CELL_PX) + 14.0)
        .fold(0.0, f64::max);
    let width = (grid.max(title_w).max(notes_w) + 2.0 * MARGIN)
        .ceil()
        .max(40.0);
    let title_h = if t.title.is_empty() {
        0.0
    } else {
        TITLE_PX * 2.0
    };
    let header_h = if t.header.is_empty() { 0.0 } else { ROW_H };
    let body_y = MARGIN + title_h + header_h;
    let notes_y = body_y + t.rows.len() as f64 * ROW_H + 6.0;
    let height = (notes_y + t.notes.len() as f64 * ROW_H + MARGIN).ceil();

    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" \
         viewBox=\"0 0 {width} {height}\" font-family=\"{FONT}\" font-size=\"{CELL_PX}\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    if !t.title.is_empty() {
        let _ = writeln!(
            svg,
            "<text x=\"{MARGIN}\" y=\"{}\" font-size=\"{TITLE_PX}\" font-weight=\"bold\">{}</text>",
            MARGIN + TITLE_PX,
            escape_xml(&t.title)
        );
    }
    let right: Vec<bool> = (0..ncol).map(|c| t.numeric(c)).collect();
    // Baselines sit at 70% of the row so that descenders stay inside it.
    let row_text = |svg: &mut String, cells: &[String], top: f64, bold: bool| {
        let mut x = MARGIN;
        for (c, w) in widths.iter().enumerate() {
            if let Some(cell) = cells.get(c) {
                let (tx, anchor) = if right.get(c).copied().unwrap_or(false) {
                    (x + w - PAD, "end")
                } else {
                    (x + PAD, "start")
                };
                let weight = if bold { " font-weight=\"bold\"" } else { "" };
                let _ = writeln!(
                    svg,
                    "<text x=\"{tx:.1}\" y=\"{:.1}\" text-anchor=\"{anchor}\"{weight}>{}</text>",
                    top + ROW_H * 0.7,
                    escape_xml(cell)
                );
            }
            x += w;
        }
    };
    if !t.header.is_empty() {
        let top = MARGIN + title_h;
        row_text(&mut svg, &t.header, top, true);
        let _ = writeln!(
            svg,
            "<line x1=\"{MARGIN}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#444\"/>",
            MARGIN + grid,
            y = top + ROW_H
        );
    }
    for (i, row) in t.rows.iter().enumerate() {
        let top = body_y + i as f64 * ROW_H;
        if i % 2 == 1 {
            let _ = writeln!(
                svg,
                "<rect x=\"{MARGIN}\" y=\"{top:.1}\" width=\"{grid:.1}\" height=\"{ROW_H}\" \
                 fill=\"#F2F2F2\"/>"
            );
        }
        row_text(&mut svg, row, top, false);
    }
    for (i, note) in t.notes.iter().enumerate() {
        let _ = writeln!(
            svg,
            "<text x=\"{MARGIN}\" y=\"{:.1}\" fill=\"{WARNING_COLOR}\">⚠ {}</text>",
            notes_y + i as f64 * ROW_H + ROW_H * 0.7,
            escape_xml(note)
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// The table as an HTML `<table>` (numeric columns with class `num`), followed by its notes as
/// a `<ul class="warnings">`; all text escaped, colours inline so it reads right anywhere.
pub fn table_html(t: &Table) -> String {
    table_html_linked(t, &[])
}

/// [`table_html`] with the first cell of row `r` a link to `links[r]` (an already encoded
/// relative URL) where there is one.
pub fn table_html_linked(t: &Table, links: &[String]) -> String {
    let ncol = t.columns();
    let class = |c: usize| if t.numeric(c) { " class=\"num\"" } else { "" };
    let mut h = String::from("<table class=\"sorofit\">\n");
    if !t.title.is_empty() {
        let _ = writeln!(h, "<caption>{}</caption>", escape_xml(&t.title));
    }
    if !t.header.is_empty() {
        h.push_str("<thead><tr>");
        for c in 0..ncol {
            let cell = t.header.get(c).map_or(String::new(), |s| escape_xml(s));
            let _ = write!(h, "<th{}>{cell}</th>", class(c));
        }
        h.push_str("</tr></thead>\n");
    }
    h.push_str("<tbody>\n");
    for (r, row) in t.rows.iter().enumerate() {
        h.push_str("<tr>");
        for c in 0..ncol {
            let mut cell = row.get(c).map_or(String::new(), |s| escape_xml(s));
            if let (0, Some(href)) = (c, links.get(r)) {
                cell = format!("<a href=\"{}\">{cell}</a>", escape_xml(href));
            }
            let _ = write!(h, "<td{}>{cell}</td>", class(c));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody>\n</table>\n");
    if !t.notes.is_empty() {
        let _ = writeln!(h, "<ul class=\"warnings\" style=\"color:{WARNING_COLOR}\">");
        for n in &t.notes {
            let _ = writeln!(h, "<li>{}</li>", escape_xml(n));
        }
        h.push_str("</ul>\n");
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Table {
        Table {
            title: "Fit <inchworm> & friends".into(),
            header: vec!["parameter".into(), "value".into(), "unit".into()],
            rows: vec![
                vec!["k".into(), "1.25e3".into(), "N/m".into()],
                vec!["µ_s".into(), "0.31 ± 0.02".into(), "".into()],
                vec!["area".into(), "-2.5".into(), "mm²".into(), "extra".into()],
            ],
            notes: vec!["`k` at its upper bound 1e4 N/m".into()],
        }
    }

    #[test]
    fn svg_parses_and_escapes() {
        let svg = table_svg(&sample());
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let texts: Vec<String> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or("").to_string())
            .collect();
        assert!(texts.contains(&"Fit <inchworm> & friends".to_string()));
        assert!(texts.contains(&"µ_s".to_string()));
        assert!(texts.contains(&"mm²".to_string()));
        assert!(texts.contains(&"extra".to_string()));
        assert!(texts.iter().any(|t| t.contains("upper bound")));
        assert!(svg.contains("&lt;inchworm&gt; &amp;"));
        // The note is in the warning colour.
        let note = doc
            .descendants()
            .find(|n| n.text().is_some_and(|t| t.contains("upper bound")))
            .unwrap();
        assert_eq!(note.attribute("fill"), Some(WARNING_COLOR));
    }

    #[test]
    fn svg_width_follows_the_longest_cell() {
        let mut t = sample();
        let narrow = table_svg(&t);
        t.rows[0][0] = "a much longer parameter name than any other cell".into();
        let wide = table_svg(&t);
        let width = |s: &str| {
            let doc = roxmltree::Document::parse(s).unwrap();
            doc.root_element()
                .attribute("width")
                .unwrap()
                .parse::<f64>()
                .unwrap()
        };
        // Column one was as wide as its bold header "parameter" (9 characters, bold counted 8%
        // wider); now it holds 48 characters at 13 px x 0.62 em. Nothing else sets the width.
        let grown = width(&wide) - width(&narrow);
        let expected = 48.0 * 13.0 * 0.62 - 9.0 * 13.0 * 0.62 * 1.08;
        assert!(
            (grown - expected).abs() < 2.0,
            "grew by {grown}, expected {expected}"
        );
    }

    #[test]
    fn numeric_columns_are_right_aligned() {
        let t = sample();
        assert!(!t.numeric(0));
        assert!(t.numeric(1));
        assert!(!t.numeric(2));
        let svg = table_svg(&t);
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let cell = doc
            .descendants()
            .find(|n| n.text() == Some("1.25e3"))
            .unwrap();
        assert_eq!(cell.attribute("text-anchor"), Some("end"));
        assert!(looks_numeric("−3 mm") && looks_numeric(".5") && !looks_numeric("-x"));
    }

    #[test]
    fn html_escapes_and_pads_rows() {
        let h = table_html(&sample());
        assert!(h.contains("<caption>Fit &lt;inchworm&gt; &amp; friends</caption>"));
        assert!(h.contains("<td>µ_s</td><td class=\"num\">0.31 ± 0.02</td><td></td><td></td>"));
        assert!(h.contains("<li>`k` at its upper bound 1e4 N/m</li>"));
        // Well-formed as XML too (XHTML-compatible markup).
        roxmltree::Document::parse(&format!("<div>{h}</div>")).unwrap();
    }

    #[test]
    fn empty_table_is_valid() {
        let t = Table::default();
        roxmltree::Document::parse(&table_svg(&t)).unwrap();
        assert!(table_html(&t).contains("<tbody>"));
    }
}
