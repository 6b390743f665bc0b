//! The HTML index page of a report directory.
//!
//! One self-contained file (inline CSS, no scripts, fonts or external assets) so that it opens
//! from disk, from a CI artifact or an archive. Figures are linked, not inlined: `<img>` of the
//! SVG files beside it, each wrapped in a link to open it full size.

use std::fmt::Write as _;

use super::{escape_xml, table_html, Table, WARNING_COLOR};

/// One fitted model's entry in the index.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexEntry {
    /// Display name, e.g. the experiment name.
    pub name: String,
    /// Model name, e.g. `"inchworm"`.
    pub model: String,
    /// Link to the entry's directory, relative to the index, e.g. `"inchworm/"`.
    pub dir: String,
    /// Summary table shown under the heading.
    pub summary: Table,
    /// SVG figures, paths relative to the index (e.g. `"inchworm/fit.svg"`).
    pub figures: Vec<String>,
    /// Warnings shown above the summary in a warning colour.
    pub warnings: Vec<String>,
}

const CSS: &str = "body{font-family:sans-serif;margin:2em auto;max-width:75em;padding:0 1em;\
color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em}\
.model{color:#666;font-weight:normal;font-size:.85em}\
table.sorofit{border-collapse:collapse;margin:.5em 0}\
table.sorofit caption{text-align:left;font-weight:bold;padding:.2em 0}\
table.sorofit th,table.sorofit td{padding:.2em .8em;border-bottom:1px solid #ddd;text-align:left}\
table.sorofit .num{text-align:right;font-variant-numeric:tabular-nums}\
table.sorofit tbody tr:nth-child(even){background:#f4f4f4}\
.figures{display:flex;flex-wrap:wrap;gap:1em}\
.figures img{max-width:100%;border:1px solid #ddd}\
footer{margin-top:3em;color:#666;font-size:.85em}";

/// The index page: a heading, a contents list, one section per entry and `footer`.
pub fn index_html(title: &str, entries: &[IndexEntry], footer: &str) -> String {
    let title = escape_xml(title);
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{title}</title>\n<style>{CSS}\n.warnings{{color:{WARNING_COLOR}}}</style>\n\
         </head>\n<body>\n<h1>{title}</h1>\n"
    );
    if entries.is_empty() {
        h.push_str("<p>No results.</p>\n");
    } else {
        h.push_str("<nav><ul>\n");
        for (i, e) in entries.iter().enumerate() {
            let _ = writeln!(
                h,
                "<li><a href=\"#entry-{i}\">{}</a> <span class=\"model\">{}</span>{}</li>",
                escape_xml(&e.name),
                escape_xml(&e.model),
                match e.warnings.len() {
                    0 => String::new(),
                    n => format!(
                        " <span class=\"warnings\">({n} warning{})</span>",
                        if n == 1 { "" } else { "s" }
                    ),
                }
            );
        }
        h.push_str("</ul></nav>\n");
    }
    for (i, e) in entries.iter().enumerate() {
        let _ = writeln!(
            h,
            "<section id=\"entry-{i}\">\n<h2><a href=\"{}\">{}</a> \
             <span class=\"model\">{}</span></h2>",
            escape_xml(&url_path(&e.dir)),
            escape_xml(&e.name),
            escape_xml(&e.model)
        );
        if !e.warnings.is_empty() {
            h.push_str("<ul class=\"warnings\">\n");
            for w in &e.warnings {
                let _ = writeln!(h, "<li>{}</li>", escape_xml(w));
            }
            h.push_str("</ul>\n");
        }
        h.push_str(&table_html(&e.summary));
        if !e.figures.is_empty() {
            h.push_str("<div class=\"figures\">\n");
            for f in &e.figures {
                let href = escape_xml(&url_path(f));
                let alt = escape_xml(f.rsplit('/').next().unwrap_or(f));
                let _ = writeln!(
                    h,
                    "<a href=\"{href}\"><img src=\"{href}\" alt=\"{alt}\"/></a>"
                );
            }
            h.push_str("</div>\n");
        }
        h.push_str("</section>\n");
    }
    let _ = write!(
        h,
        "<footer>{}</footer>\n</body>\n</html>\n",
        escape_xml(footer)
    );
    h
}

/// `path` as a relative URL: bytes other than unreserved characters and `/` are
/// percent-encoded, so a name with spaces, `#`, `?` or `µ` still links to its file.
fn url_path(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    for b in path.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~' | b'/') {
            out.push(char::from(b));
        } else {
            let _ = write!(out, "%{b:02X}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry() -> IndexEntry {
        IndexEntry {
            name: "worm <A> & B".into(),
            model: "inchworm".into(),
            dir: "worm A/".into(),
            summary: Table {
                title: "Parameters".into(),
                header: vec!["name".into(), "value".into()],
                rows: vec![vec!["k".into(), "12.5 N/m²".into()]],
                notes: vec![],
            },
            figures: vec!["worm A/fit µ#1.svg".into(), "worm A/residuals.svg".into()],
            warnings: vec!["`k` at bound".into()],
        }
    }

    #[test]
    fn index_is_self_contained_and_escaped() {
        let h = index_html("Report <2026> & co", &[entry()], "sorofit 0.1 · µ");
        assert!(h.starts_with("<!DOCTYPE html>"));
        assert!(h.contains("<title>Report &lt;2026&gt; &amp; co</title>"));
        assert!(h.contains("worm &lt;A&gt; &amp; B"));
        assert!(h.contains("<footer>sorofit 0.1 · µ</footer>"));
        assert!(h.contains("<li>`k` at bound</li>"));
        assert!(h.contains("(1 warning)"));
        // Figures are images wrapped in links, with paths percent-encoded (µ is C2 B5).
        assert!(h.contains(
            "<a href=\"worm%20A/fit%20%C2%B5%231.svg\"><img src=\"worm%20A/fit%20%C2%B5%231.svg\" \
             alt=\"fit µ#1.svg\"/></a>"
        ));
        assert!(h.contains("<a href=\"worm%20A/\">"));
        assert!(h.contains("<td class=\"num\">12.5 N/m²</td>"));
        // No external assets: nothing is fetched from another origin.
        assert!(!h.contains("http://") && !h.contains("https://") && !h.contains("<script"));
        assert!(!h.contains("<link"));
    }

    #[test]
    fn index_body_is_well_formed() {
        let h = index_html("t", &[entry(), entry()], "f");
        let body_start = h.find("<body>").unwrap();
        let body_end = h.find("</body>").unwrap() + "</body>".len();
        // The body uses XHTML-compatible markup, so an XML parser checks its nesting.
        let doc = roxmltree::Document::parse(&h[body_start..body_end]).unwrap();
        let imgs = doc.descendants().filter(|n| n.has_tag_name("img")).count();
        assert_eq!(imgs, 4);
        let sections: Vec<_> = doc
            .descendants()
            .filter(|n| n.has_tag_name("section"))
            .filter_map(|n| n.attribute("id"))
            .collect();
        assert_eq!(sections, ["entry-0", "entry-1"]);
    }

    #[test]
    fn empty_index_says_so() {
        let h = index_html("t", &[], "");
        assert!(h.contains("<p>No results.</p>"));
    }

    #[test]
    fn url_path_keeps_safe_characters() {
        assert_eq!(url_path("a-b_c.d~/e.svg"), "a-b_c.d~/e.svg");
        assert_eq!(url_path("a b?"), "a%20b%3F");
    }
}
