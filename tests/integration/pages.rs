//! The shipped report pages (`reports/`, `examples/crawler/reports/`): every page's body is
//! well-formed, every link and image it holds resolves to a file, and every SVG parses with a
//! viewBox and stays under 200 KB.

use std::path::{Path, PathBuf};

/// The largest SVG a report may ship.
const MAX_SVG_BYTES: usize = 200_000;

/// `%XX` escapes of a relative URL decoded.
fn decoded(url: &str) -> String {
    let bytes = url.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).unwrap();
            out.push(u8::from_str_radix(hex, 16).unwrap());
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).unwrap()
}

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

#[test]
fn every_shipped_page_link_and_figure_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for reports in ["reports", "examples/crawler/reports"] {
        let mut pages = Vec::new();
        files(&root.join(reports), "html", &mut pages);
        assert!(pages.len() > 1, "{reports}: {pages:?}");
        for page in &pages {
            let html = std::fs::read_to_string(page).unwrap();
            let body = &html[html.find("<body>").unwrap()..html.find("</body>").unwrap() + 7];
            let doc = roxmltree::Document::parse(body)
                .unwrap_or_else(|e| panic!("{}: {e}", page.display()));
            let mut targets = 0;
            for n in doc.descendants() {
                let url = match n.tag_name().name() {
                    "a" => n.attribute("href"),
                    "img" => n.attribute("src"),
                    _ => None,
                };
                let Some(url) = url else { continue };
                assert!(!url.contains("://"), "{}: external {url}", page.display());
                let target = page.parent().unwrap().join(decoded(url));
                assert!(
                    target.exists(),
                    "{}: {url} does not resolve",
                    page.display()
                );
                targets += 1;
            }
            assert!(targets > 0, "{}: no links", page.display());
        }
        let mut svgs = Vec::new();
        files(&root.join(reports), "svg", &mut svgs);
        for svg in &svgs {
            let text = std::fs::read_to_string(svg).unwrap();
            let doc = roxmltree::Document::parse(&text)
                .unwrap_or_else(|e| panic!("{}: {e}", svg.display()));
            assert!(
                doc.root_element().attribute("viewBox").is_some(),
                "{}: no viewBox",
                svg.display()
            );
            // A figure a browser and a mail attachment can carry: dense data are decimated.
            assert!(
                text.len() < MAX_SVG_BYTES,
                "{}: {} KB, more than {} KB",
                svg.display(),
                text.len() / 1000,
                MAX_SVG_BYTES / 1000
            );
        }
    }
}
