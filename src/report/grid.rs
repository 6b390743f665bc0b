//! Small multiples: several chart SVGs tiled into one document, row by row.
//!
//! Each panel is a complete document from [`super::chart_svg`] or [`super::heatmap_svg`],
//! nested as an `<svg>` element at its cell. Every panel clips its data layer with the id
//! `plot-area`; ids are document-wide in SVG, so each panel's id is renamed to
//! `plot-area-K`, or every panel would be clipped to the first one's rectangle.

use crate::error::{Error, Result};

/// Tiles `panels` (each `width` × `height` pixels) into `cols` columns.
///
/// # Errors
/// [`Error::Invalid`] when there are no panels, `cols` is 0, or a panel is not an SVG document.
pub fn panel_grid(panels: &[String], cols: usize, width: u32, height: u32) -> Result<String> {
    if panels.is_empty() || cols == 0 {
        return Err(Error::Invalid(
            "a panel grid needs at least one panel and one column".into(),
        ));
    }
    let cols = cols.min(panels.len());
    let rows = panels.len().div_ceil(cols);
    let (tw, th) = (
        cols as u64 * u64::from(width),
        rows as u64 * u64::from(height),
    );
    let mut out = format!(
        "<svg width=\"{tw}\" height=\"{th}\" viewBox=\"0 0 {tw} {th}\" \
         xmlns=\"http://www.w3.org/2000/svg\">\n<rect width=\"{tw}\" height=\"{th}\" fill=\"white\"/>\n"
    );
    for (k, panel) in panels.iter().enumerate() {
        let bad = || Error::Invalid(format!("panel {} is not an SVG document", k + 1));
        let open = panel.find("<svg").ok_or_else(bad)?;
        let body_start = open + panel[open..].find('>').ok_or_else(bad)? + 1;
        let body_end = panel.rfind("</svg>").ok_or_else(bad)?;
        let body = panel.get(body_start..body_end).ok_or_else(bad)?;
        let body = body
            .replace("id=\"plot-area\"", &format!("id=\"plot-area-{k}\""))
            .replace("url(#plot-area)", &format!("url(#plot-area-{k})"));
        let (x, y) = (
            (k % cols) as u64 * u64::from(width),
            (k / cols) as u64 * u64::from(height),
        );
        out.push_str(&format!(
            "<svg x=\"{x}\" y=\"{y}\" width=\"{width}\" height=\"{height}\" \
             viewBox=\"0 0 {width} {height}\">{body}</svg>\n"
        ));
    }
    out.push_str("</svg>\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{chart_svg, Chart};

    fn empty(title: &str) -> String {
        let c = Chart {
            title: title.into(),
            x_label: "t [s]".into(),
            y_label: "x [mm]".into(),
            series: vec![],
            x_range: Some((0.0, 1.0)),
            y_range: Some((0.0, 1.0)),
            equal_aspect: false,
            note: None,
        };
        chart_svg(&c, 300, 200).unwrap()
    }

    #[test]
    fn panels_tile_with_their_own_clips() {
        let panels: Vec<String> = (1..=5).map(|i| empty(&format!("trial {i}"))).collect();
        let svg = panel_grid(&panels, 3, 300, 200).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let root = doc.root_element();
        assert_eq!(root.attribute("viewBox"), Some("0 0 900 400"));
        let nested: Vec<_> = root.children().filter(|n| n.has_tag_name("svg")).collect();
        assert_eq!(nested.len(), 5);
        assert_eq!(nested[4].attribute("x"), Some("300"));
        assert_eq!(nested[4].attribute("y"), Some("200"));
        let ids: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("clipPath"))
            .filter_map(|n| n.attribute("id"))
            .collect();
        assert_eq!(
            ids,
            [
                "plot-area-0",
                "plot-area-1",
                "plot-area-2",
                "plot-area-3",
                "plot-area-4"
            ]
        );
        assert!(!svg.contains("url(#plot-area)"));
    }

    #[test]
    fn nothing_to_tile_is_an_error() {
        assert!(panel_grid(&[], 3, 300, 200).is_err());
        assert!(panel_grid(&[empty("a")], 0, 300, 200).is_err());
        assert!(panel_grid(&["<g/>".into()], 1, 300, 200).is_err());
    }
}
