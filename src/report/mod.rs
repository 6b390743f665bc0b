//! SVG figures, tables and the HTML index of a report.
//!
//! Two layers. The generic building blocks are [`chart_svg`] (lines, points, error bars, bands),
//! [`heatmap_svg`] (speed maps), [`table_svg`] / [`table_html`] and [`index_html`], with shared
//! pieces (parameter table, residual figures, optimum page) in `parts`; `residuals` draws every
//! fit's misfit (residuals against the physical variable, QQ, autocorrelation, or Fréchet
//! distances against their noise floors). Each robot assembles its
//! own report from them in its folder (`crate::robots::NAME::report_fit`, `report_optimum`).
//! Every report folder gets a `summary.json` ([`Summary`]), and [`write_index`] rebuilds
//! `reports/index.html` from all of them, so `sorofit fit` (one experiment) and `sorofit all`
//! keep one index between them.
//!
//! Choices, and why:
//! - Charts are drawn with plotters' SVG backend into a `String`, without its `ttf` feature (that
//!   needs system font libraries). Text is therefore written as SVG `<text>` and laid out by the
//!   viewer, so every text width here is an *estimate* (0.62 em a character); margins are sized from
//!   the estimate with slack, and tick counts are reduced until the estimated labels fit.
//! - plotters does not clip to the plotting area in the SVG backend, so the data layer of a chart
//!   is drawn into a second document with the same layout and spliced into the first inside an
//!   SVG `<clipPath>`: data outside an explicit range cannot spill over the axes.
//! - Legends are drawn by hand in a strip below the plot, never over the data.
//! - plotters' `colormaps` and `errorbar` features are off, so error bars, confidence bands and
//!   the heatmap colour map (viridis, perceptually uniform and colour-blind safe) are hand-written.
//! - Series colours are the Okabe–Ito palette, distinguishable under the common colour-vision
//!   deficiencies.
//! - Tables and the index are plain string building: a table is a grid of escaped text, which no
//!   crate makes simpler than a loop.

mod basic;
mod chart;
mod grid;
mod heatmap;
mod html;
mod known;
pub(crate) mod optimum;
pub mod parts;
mod residuals;
mod summary;
mod table;
pub mod validation;

pub use chart::{chart_svg, Axis, Chart, Series, SeriesKind, Shape};
pub use grid::panel_grid;
pub use heatmap::{heatmap_svg, Heatmap, MapConstraint, MapMarker};
pub use html::{check_index, index_html, IndexEntry};
pub use residuals::{frechet_floor, FrechetTrack, Residuals};
pub use summary::{write_index, PageTable, Summary};
pub use table::{table_html, table_html_linked, table_svg, Table};

use plotters::style::RGBColor;

/// The Okabe–Ito palette (Okabe & Ito 2008, "Color Universal Design"), black moved last so that
/// index 0 is a colour; [`palette`] cycles through it.
const OKABE_ITO: [RGBColor; 8] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(230, 159, 0),   // orange
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(240, 228, 66),  // yellow
    RGBColor(0, 0, 0),       // black
];

/// The colour of palette index `i` (cycling, so any index is valid).
pub fn palette(i: usize) -> RGBColor {
    OKABE_ITO[i % OKABE_ITO.len()]
}

/// The colour used for warnings in tables and the index (dark vermillion, readable on white).
pub(crate) const WARNING_COLOR: &str = "#A33A00";

/// The font family of every text element.
pub(crate) const FONT: &str = "sans-serif";

/// Estimated rendered width in pixels of `s` at a rendered font size of `px` pixels.
///
/// Digits are 0.556 em wide in Helvetica/Arial and 0.636 em in DejaVu Sans (the usual Linux
/// fallback); 0.62 em per character is near the top of that, so layouts err towards slack.
pub(crate) fn text_width(s: &str, px: f64) -> f64 {
    s.chars().count() as f64 * px * 0.62
}

/// Escapes `s` for XML/HTML text and attribute values.
///
/// `&`, `<`, `>`, `"` and `'` become entities; characters that XML 1.0 forbids (control
/// characters other than tab, newline and carriage return) become U+FFFD so that the document
/// always parses. Everything else, `µ` and `²` included, is kept as UTF-8.
pub fn escape_xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(xml_char(c)),
        }
    }
    out
}

/// `c`, or U+FFFD if XML 1.0 does not allow it in a document.
fn xml_char(c: char) -> char {
    let allowed = matches!(c, '\t' | '\n' | '\r')
        || ('\u{20}'..='\u{D7FF}').contains(&c)
        || ('\u{E000}'..='\u{FFFD}').contains(&c)
        || c >= '\u{10000}';
    if allowed {
        c
    } else {
        '\u{FFFD}'
    }
}

/// `s` with XML-forbidden characters replaced, for text handed to plotters (which escapes the
/// five special characters itself but passes control characters through).
pub(crate) fn xml_clean(s: &str) -> String {
    s.chars().map(xml_char).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_specials_and_keeps_unicode() {
        assert_eq!(
            escape_xml("a<b & \"c\" 'd' > µm²"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos; &gt; µm²"
        );
    }

    #[test]
    fn replaces_forbidden_control_characters() {
        assert_eq!(escape_xml("a\u{1}b\tc\u{FFFF}"), "a\u{FFFD}b\tc\u{FFFD}");
        assert_eq!(xml_clean("x\u{8}<"), "x\u{FFFD}<");
    }

    #[test]
    fn palette_cycles() {
        assert_eq!(palette(0), RGBColor(0, 114, 178));
        assert_eq!(palette(8), palette(0));
        assert_eq!(palette(7), RGBColor(0, 0, 0));
    }

    #[test]
    fn width_counts_characters_not_bytes() {
        assert_eq!(text_width("µm²", 10.0), text_width("abc", 10.0));
        assert!((text_width("abcde", 10.0) - 31.0).abs() < 1e-12);
    }
}
