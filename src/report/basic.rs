//! The smallest pieces of a report figure: the figure size, an empty chart, a series, and writing
//! a figure into its folder. They sit below `parts` and `residuals`, which both build on them.

use std::path::Path;

use super::{Chart, Series, SeriesKind};
use crate::error::Result;
use crate::io::write_atomic;

/// Figure width (pixels) of every report's charts.
pub const W: u32 = 760;
/// Figure height (pixels).
pub const H: u32 = 480;

/// Writes `svg` as `name` into `dir` (atomically) and lists it among the page's `figures`.
///
/// # Errors
/// [`crate::Error::Io`].
pub fn write_svg(dir: &Path, name: &str, svg: &str, figures: &mut Vec<String>) -> Result<()> {
    write_atomic(&dir.join(name), svg.as_bytes())?;
    figures.push(name.to_string());
    Ok(())
}

/// An empty chart with its title and axis labels.
pub fn chart(title: &str, x: &str, y: &str) -> Chart {
    Chart {
        title: title.to_string(),
        x_label: x.to_string(),
        y_label: y.to_string(),
        series: Vec::new(),
        x_range: None,
        y_range: None,
        equal_aspect: false,
        note: None,
    }
}

/// A series of `kind`, labelled, in palette colour `color`.
pub fn series(label: impl Into<String>, color: usize, kind: SeriesKind) -> Series {
    Series {
        label: label.into(),
        color,
        kind,
    }
}
