//! The HTML index page of a report directory.
//!
//! One self-contained file (inline CSS, no scripts, fonts or external assets) so that it opens
//! from disk, from a CI artifact or an archive. Figures are linked, not inlined: `<img>` of the
//! SVG files beside it, each wrapped in a link to open it full size.

use std::fmt::Write as _;
use std::path::Path;

use super::{escape_xml, table_html, table_html_linked, Summary, Table, WARNING_COLOR};
use crate::error::{Error, Result};

/// The generator line of every index page sorofit writes; [`check_index`] looks for it.
const GENERATOR: &str = "<meta name=\"generator\" content=\"sorofit";

/// Checks that `dir/index.html` is absent or one sorofit wrote, so that rebuilding it destroys
/// nothing of the user's: `--report ~/site/run1` rebuilds the index of `~/site/`.
///
/// A page is sorofit's when it has the generator line (`<meta name="generator"
/// content="sorofit …">`), or, for pages written before that line existed, the title
/// `sorofit reports` with a footer starting `sorofit`.
///
/// # Errors
/// [`Error::Io`] naming the file when it is someone else's (or a folder), or cannot be read.
pub fn check_index(dir: &Path) -> Result<()> {
    let path = dir.join("index.html");
    let foreign = |why: &str| Error::Io {
        path: path.clone(),
        message: format!(
            "{why}; sorofit rebuilds the index.html of the folder that holds the report \
             folders, and refuses to overwrite one it did not write (move it, or give a \
             report folder inside a folder of its own, e.g. --report runs/NAME)"
        ),
    };
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(_) if path.is_dir() => return Err(foreign("is a folder")),
        Err(e) => return Err(Error::io(&path, &e)),
    };
    let text = String::from_utf8_lossy(&bytes);
    let legacy =
        text.contains("<title>sorofit reports</title>") && text.contains("<footer>sorofit ");
    if text.contains(GENERATOR) || legacy {
        Ok(())
    } else {
        Err(foreign(
            "exists and was not written by sorofit (no generator line)",
        ))
    }
}

/// One run's entry in the overview: its folder and its summary.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexEntry {
    /// Link to the run's folder, relative to the index, e.g. `"inchworm/"`.
    pub dir: String,
    /// What the run wrote of itself.
    pub summary: Summary,
}

const CSS: &str = "body{font-family:sans-serif;margin:2em auto;max-width:75em;padding:0 1em;\
color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em}\
.model{color:#666;font-weight:normal;font-size:.85em}\
table.sorofit{border-collapse:collapse;margin:.5em 0}\
table.sorofit caption{text-align:left;font-weight:bold;padding:.2em 0}\
table.sorofit th,table.sorofit td{padding:.2em .8em;border-bottom:1px solid #ddd;text-align:left;\
vertical-align:top}\
table.sorofit .num{text-align:right;font-variant-numeric:tabular-nums}\
table.sorofit tbody tr:nth-child(even){background:#f4f4f4}\
.notes{color:#555;font-size:.9em}\
.banner{background:#fff4d6;border:1px solid #e0b040;padding:.5em 1em}\
figure{margin:1.5em 0}figure img{max-width:100%;border:1px solid #ddd}\
figcaption{color:#555;font-size:.9em}\
.thumbs{display:flex;flex-wrap:wrap;gap:1em}\
.thumbs figure{margin:0;width:15em}.thumbs img{width:100%;border:1px solid #ddd}\
footer{margin-top:3em;color:#666;font-size:.85em}";

/// The head of a page titled `title`, up to the opening `<body>` and its heading.
fn head(title: &str) -> String {
    let title = escape_xml(title);
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         {GENERATOR} {version}\">\n<title>{title}</title>\n<style>{CSS}\n\
         .warnings{{color:{WARNING_COLOR}}}</style>\n</head>\n<body>\n<h1>{title}</h1>\n",
        version = env!("CARGO_PKG_VERSION")
    )
}

/// `n warning(s)`, `0` for none.
fn warning_count(n: usize) -> String {
    match n {
        0 => "0".into(),
        1 => "1 warning".into(),
        n => format!("{n} warnings"),
    }
}

/// A figure's caption from its file name: `speed_sweep_9.svg` → `speed sweep 9`.
fn caption(file: &str) -> String {
    let stem = file.rsplit('/').next().unwrap_or(file);
    stem.strip_suffix(".svg").unwrap_or(stem).replace('_', " ")
}

/// Where a run's model is documented: the project's `docs/models.md`, relative to the page.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDoc {
    /// Relative link from the run's page to the document.
    pub href: String,
    /// The section's name, e.g. `docs/models.md §2 Pressure-operated soft snake`.
    pub section: String,
}

impl ModelDoc {
    /// The section of `docs/models.md` whose heading names `model` in backticks, for a page in
    /// `dir` (a report folder two levels below the project, as `reports/NAME/`). `None` when the
    /// document is not there (a report written elsewhere, a robot outside the crate) or has no
    /// such section: a link that would not resolve is worse than none.
    pub fn find(dir: &std::path::Path, model: &str) -> Option<ModelDoc> {
        let href = "../../docs/models.md";
        let text = std::fs::read_to_string(dir.join(href)).ok()?;
        let tag = format!("(`{model}`)");
        let heading = text
            .lines()
            .find(|l| l.starts_with("## ") && l.contains(&tag))?;
        let title = heading.trim_start_matches("## ").replace(&tag, "");
        Some(ModelDoc {
            href: href.into(),
            section: format!("docs/models.md {}", title.trim()),
        })
    }
}

/// The overview page: one row per run (kind, outcome, n, goodness, headline, warnings, a link
/// to its page), then a thumbnail of each run's first figure.
pub fn index_html(title: &str, entries: &[IndexEntry], footer: &str) -> String {
    let mut h = head(title);
    if entries.is_empty() {
        h.push_str("<p>No results.</p>\n");
    } else {
        let rows = entries
            .iter()
            .map(|e| {
                let s = &e.summary;
                vec![
                    s.name.clone(),
                    s.model.clone(),
                    s.job.clone(),
                    s.status.clone(),
                    // An optimisation on the model's defaults has no data to name.
                    match (s.synthetic.is_empty(), s.job.as_str()) {
                        (false, _) => "synthetic".into(),
                        (true, "fit") => "measured".into(),
                        (true, _) => String::new(),
                    },
                    s.n.map_or(String::new(), |n| n.to_string()),
                    s.goodness.clone(),
                    s.headline.clone(),
                    warning_count(s.distinct_warnings().len()),
                ]
            })
            .collect::<Vec<_>>();
        let table = Table {
            title: "Runs".into(),
            header: [
                "run", "model", "job", "outcome", "data", "n", "goodness", "result", "warnings",
            ]
            .map(String::from)
            .to_vec(),
            rows,
            notes: Vec::new(),
        };
        // The run's name, the first cell of its row, links to its page.
        let links: Vec<String> = entries
            .iter()
            .map(|e| format!("{}index.html", url_path(&e.dir)))
            .collect();
        let t = table_html_linked(&table, &links);
        h.push_str(&t);
        h.push_str("<div class=\"thumbs\">\n");
        for e in entries {
            let Some(first) = e.summary.figures.first() else {
                continue;
            };
            let page = escape_xml(&url_path(&format!("{}index.html", e.dir)));
            let src = escape_xml(&url_path(&format!("{}{first}", e.dir)));
            let _ = writeln!(
                h,
                "<figure><a href=\"{page}\"><img src=\"{src}\" alt=\"{}\"/></a>\
                 <figcaption>{}: {}</figcaption></figure>",
                escape_xml(&caption(first)),
                escape_xml(&e.summary.name),
                escape_xml(&caption(first))
            );
        }
        h.push_str("</div>\n");
    }
    let _ = write!(
        h,
        "<footer>{}</footer>\n</body>\n</html>\n",
        escape_xml(footer)
    );
    h
}

/// A run's own page: outcome, warnings said once, its tables as HTML, every figure with a
/// caption, and where the run came from.
pub fn run_page(s: &Summary, model_doc: Option<&ModelDoc>) -> String {
    let mut h = head(&format!("{} ({} {})", s.name, s.model, s.job));
    let _ = writeln!(
        h,
        "<p><a href=\"../index.html\">all runs</a> · {}{}{}{}{}</p>",
        escape_xml(&s.status),
        s.n.map_or(String::new(), |n| format!(" · {n} data")),
        if s.goodness.is_empty() {
            String::new()
        } else {
            format!(" · {}", escape_xml(&s.goodness))
        },
        s.elapsed_s
            // Two decimals below a second, so a quick run does not read "0.0 s".
            .map_or(String::new(), |t| if t < 1.0 {
                format!(" · ran in {t:.2} s")
            } else {
                format!(" · ran in {t:.1} s")
            }),
        model_doc.map_or(String::new(), |d| format!(
            " · model: <a href=\"{}\">{}</a>",
            escape_xml(&d.href),
            escape_xml(&d.section)
        ))
    );
    if !s.synthetic.is_empty() {
        let _ = writeln!(
            h,
            "<p class=\"banner\"><strong>Synthetic data</strong>, not measurements: {}{}.</p>",
            if s.job == "fit" {
                ""
            } else {
                "the fit this uses is of "
            },
            escape_xml(&s.synthetic.join("; "))
        );
    }
    let warnings = s.distinct_warnings();
    if !warnings.is_empty() {
        let _ = writeln!(
            h,
            "<h2>{}</h2>\n<ul class=\"warnings\">",
            warning_count(warnings.len())
        );
        for w in &warnings {
            let _ = writeln!(h, "<li>{}</li>", escape_xml(w));
        }
        h.push_str("</ul>\n");
    }
    // A fit's parameters (each with its notes below it); else the run's summary table.
    if s.tables.is_empty() {
        h.push_str(&table_html(&Table {
            title: "Result".into(),
            header: s.header.clone(),
            rows: s.rows.clone(),
            notes: Vec::new(),
        }));
    }
    for t in &s.tables {
        h.push_str(&table_html(&Table {
            title: t.title.clone(),
            header: t.header.clone(),
            rows: t.rows.clone(),
            notes: Vec::new(),
        }));
        for n in &t.notes {
            let _ = writeln!(h, "<p class=\"notes\">{}</p>", escape_xml(n));
        }
    }
    // An optimisation's `optimum.svg` is its result table drawn for the SVG-only reader; the
    // page has the table itself.
    let figures: Vec<&String> = s.figures.iter().filter(|f| *f != "optimum.svg").collect();
    if !figures.is_empty() {
        h.push_str("<h2>Figures</h2>\n");
        for f in figures {
            let href = escape_xml(&url_path(f));
            let _ = writeln!(
                h,
                "<figure><a href=\"{href}\"><img src=\"{href}\" alt=\"{c}\"/></a>\
                 <figcaption>{c}</figcaption></figure>",
                c = escape_xml(&caption(f))
            );
        }
    }
    if !s.provenance.is_empty() {
        let table = Table {
            title: "Provenance".into(),
            header: Vec::new(),
            rows: s
                .provenance
                .iter()
                .map(|[a, b]| vec![a.clone(), b.clone()])
                .collect(),
            notes: Vec::new(),
        };
        h.push_str(&table_html(&table));
    }
    let _ = write!(
        h,
        "<footer>sorofit {}</footer>\n</body>\n</html>\n",
        env!("CARGO_PKG_VERSION")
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
            dir: "worm A/".into(),
            summary: Summary {
                name: "worm <A> & B".into(),
                model: "inchworm".into(),
                job: "fit".into(),
                header: vec!["name".into(), "value".into()],
                rows: vec![vec!["k".into(), "12.5 N/m²".into()]],
                figures: vec!["fit µ#1.svg".into(), "residuals.svg".into()],
                warnings: vec!["`k` at bound".into(), "`k` at bound".into()],
                status: "converged".into(),
                n: Some(87),
                goodness: "RMS normalised residual 1.001".into(),
                headline: "k 12.5 N/m²".into(),
                tables: vec![PageTable {
                    title: "Parameters".into(),
                    header: vec!["parameter".into(), "value".into()],
                    rows: vec![vec!["k".into(), "12.5".into()]],
                    notes: vec!["fixed: m = 1 g".into()],
                }],
                provenance: vec![["dataset".into(), "a.csv (sha256 00ff)".into()]],
                elapsed_s: Some(1.25),
                synthetic: vec!["a.csv: synthetic (seed 5)".into()],
            },
        }
    }

    use super::super::summary::PageTable;

    #[test]
    fn index_is_an_overview_self_contained_and_escaped() {
        let h = index_html("Report <2026> & co", &[entry()], "sorofit 0.1 · µ");
        assert!(h.starts_with("<!DOCTYPE html>"));
        assert!(h.contains("<title>Report &lt;2026&gt; &amp; co</title>"));
        assert!(h.contains("<a href=\"worm%20A/index.html\">worm &lt;A&gt; &amp; B</a>"));
        assert!(h.contains("<footer>sorofit 0.1 · µ</footer>"));
        // The warning said twice counts once.
        assert!(h.contains(">1 warning</td>"), "{h}");
        assert!(h.contains("<td class=\"num\">87</td>"), "{h}");
        // The thumbnail is the first figure, percent-encoded (µ is C2 B5), linking to the page.
        assert!(
            h.contains("<img src=\"worm%20A/fit%20%C2%B5%231.svg\""),
            "{h}"
        );
        assert!(!h.contains("residuals.svg"));
        // No external assets: nothing is fetched from another origin.
        assert!(!h.contains("http://") && !h.contains("https://") && !h.contains("<script"));
        assert!(!h.contains("<link"));
    }

    #[test]
    fn pages_are_well_formed() {
        for h in [
            index_html("t", &[entry(), entry()], "f"),
            run_page(&entry().summary, None),
        ] {
            let body_start = h.find("<body>").unwrap();
            let body_end = h.find("</body>").unwrap() + "</body>".len();
            // The body uses XHTML-compatible markup, so an XML parser checks its nesting.
            roxmltree::Document::parse(&h[body_start..body_end]).unwrap();
        }
    }

    #[test]
    fn the_model_doc_is_found_by_its_heading_or_not_linked() {
        let root = std::env::temp_dir().join(format!("sorofit-doc-{}", std::process::id()));
        let page = root.join("reports/snake");
        std::fs::create_dir_all(&page).unwrap();
        assert_eq!(ModelDoc::find(&page, "snake"), None);
        std::fs::create_dir_all(root.join("docs")).unwrap();
        std::fs::write(
            root.join("docs/models.md"),
            "# Models\n## §1 Inchworm (`inchworm`)\n## §2 Soft snake (`snake`)\n",
        )
        .unwrap();
        let d = ModelDoc::find(&page, "snake").unwrap();
        assert_eq!(d.section, "docs/models.md §2 Soft snake");
        assert_eq!(ModelDoc::find(&page, "crawler"), None);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn run_page_has_tables_figures_warnings_once_and_provenance() {
        let doc = ModelDoc {
            href: "../../docs/models.md".into(),
            section: "docs/models.md §1 Inchworm".into(),
        };
        let h = run_page(&entry().summary, Some(&doc));
        assert!(
            h.contains("model: <a href=\"../../docs/models.md\">docs/models.md §1 Inchworm</a>"),
            "{h}"
        );
        assert_eq!(h.matches("`k` at bound").count(), 1, "{h}");
        assert!(h.contains("<caption>Parameters</caption>"));
        assert!(h.contains("fixed: m = 1 g"));
        assert!(h.contains("<figcaption>residuals</figcaption>"));
        assert!(h.contains("<img src=\"fit%20%C2%B5%231.svg\""));
        assert!(h.contains("a.csv (sha256 00ff)"));
        assert!(h.contains("<a href=\"../index.html\">all runs</a>"));
        assert!(h.contains("ran in 1.2 s"), "{h}");
        assert!(
            h.contains(
                "<strong>Synthetic data</strong>, not measurements: a.csv: synthetic (seed 5)."
            ),
            "{h}"
        );
    }

    #[test]
    fn sorofit_recognises_its_own_index_and_refuses_a_foreign_one() {
        let dir = tempfile::tempdir().unwrap();
        check_index(dir.path()).unwrap();
        let page = dir.path().join("index.html");
        std::fs::write(&page, index_html("anything", &[entry()], "")).unwrap();
        check_index(dir.path()).unwrap();
        std::fs::write(&page, run_page(&entry().summary, None)).unwrap();
        check_index(dir.path()).unwrap();
        // A page of an older sorofit, without the generator line.
        std::fs::write(
            &page,
            "<html><title>sorofit reports</title><footer>sorofit 0.1.0</footer></html>",
        )
        .unwrap();
        check_index(dir.path()).unwrap();
        std::fs::write(&page, "<html><title>My lab</title></html>").unwrap();
        let err = check_index(dir.path()).unwrap_err().to_string();
        assert!(
            err.contains("index.html") && err.contains("not written by sorofit"),
            "{err}"
        );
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
