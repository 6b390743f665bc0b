//! The layout of a plot, computed before anything is drawn: margins from estimated text sizes,
//! tick counts cut until their labels fit, legend rows and note lines wrapped to the width,
//! iterated to a fixed point with equal aspect (the parent module's docs say why estimated).
//! It also draws what surrounds the plot: mesh, title, legend strip and note.
//!
//! Hand-written because plotters lays out nothing it cannot measure, and without a font it
//! measures nothing.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axes::{equalise, fit_ticks, tick_formatter, tick_labels};
use super::{
    draw_err, font, px, DESC_PX, LEFT_MARGIN, LEGEND_PX, LEGEND_ROW, LEGEND_SAMPLE, MIN_PLOT,
    NOTE_PX, TICK_GAP, TICK_PX, TITLE_PX,
};
use crate::error::{Error, Result};
use crate::report::{text_width, xml_clean};

/// What surrounds a plot: texts whose sizes set the margins. Shared with the heatmap.
pub(in crate::report) struct Frame<'a> {
    pub width: f64,
    pub height: f64,
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub legend: &'a [&'a str],
    pub note: Option<&'a str>,
}

/// Pixel layout and final data ranges of a plot, computed before drawing.
pub(in crate::report) struct Layout {
    top: f64,
    bottom: f64,
    right: f64,
    x_area: f64,
    y_area: f64,
    pub x: (f64, f64),
    pub y: (f64, f64),
    x_ticks: Vec<f64>,
    y_ticks: Vec<f64>,
    legend_rows: Vec<Vec<(usize, f64)>>,
    note_lines: Vec<String>,
}

impl Layout {
    /// Lays out a plot of `frame` with data ranges `x`, `y`; `extra_right` pixels are kept free
    /// on the right (the heatmap's colour bar).
    pub(in crate::report) fn with_reserve(
        frame: &Frame,
        x: (f64, f64),
        y: (f64, f64),
        equal_aspect: bool,
        extra_right: f64,
    ) -> Result<Layout> {
        let top = if frame.title.is_empty() {
            12.0
        } else {
            TITLE_PX * 2.0 + 4.0
        };
        let usable = frame.width - 2.0 * LEFT_MARGIN;
        let legend_rows = legend_rows(frame.legend, usable);
        let note_lines = frame
            .note
            .map(|n| wrap(n, usable, NOTE_PX))
            .unwrap_or_default();
        let bottom = 6.0
            + legend_rows.len() as f64 * LEGEND_ROW
            + note_lines.len() as f64 * NOTE_PX * 1.4
            + if note_lines.is_empty() { 0.0 } else { 4.0 };
        let x_area = TICK_GAP + TICK_PX * 1.2 + 6.0 + DESC_PX * 1.3;
        let mut l = Layout {
            top,
            bottom,
            right: 16.0 + extra_right,
            x_area,
            y_area: 60.0,
            x,
            y,
            x_ticks: Vec::new(),
            y_ticks: Vec::new(),
            legend_rows,
            note_lines,
        };
        // The tick labels set the plot width, which sets the ticks (and with equal aspect the
        // ranges): three passes settle it for any realistic label lengths.
        for _ in 0..3 {
            let (pw, ph) = l.plot_size(frame);
            if pw < MIN_PLOT || ph < MIN_PLOT {
                return Err(Error::Invalid(format!(
                    "chart of {} x {} px leaves a plot area of {pw:.0} x {ph:.0} px; \
                     at least {MIN_PLOT} x {MIN_PLOT} px are needed",
                    frame.width, frame.height
                )));
            }
            if equal_aspect {
                (l.x, l.y) = equalise(x, y, pw, ph);
            }
            l.y_ticks = fit_ticks(l.y, ph, |labels| labels.len() as f64 * TICK_PX * 2.2);
            l.x_ticks = fit_ticks(l.x, pw, |labels| {
                labels.iter().map(|s| text_width(s, TICK_PX) + 14.0).sum()
            });
            let y_labels = tick_labels(&l.y_ticks);
            let widest = y_labels
                .iter()
                .map(|s| text_width(s, TICK_PX))
                .fold(0.0, f64::max);
            l.y_area = DESC_PX * 1.4 + 8.0 + widest + TICK_GAP;
            let last = tick_labels(&l.x_ticks)
                .last()
                .map_or(0.0, |s| text_width(s, TICK_PX));
            l.right = (last / 2.0 + 8.0).max(16.0) + extra_right;
        }
        Ok(l)
    }

    /// [`Layout::with_reserve`] with nothing reserved on the right.
    pub(super) fn new(
        frame: &Frame,
        x: (f64, f64),
        y: (f64, f64),
        equal_aspect: bool,
    ) -> Result<Layout> {
        Layout::with_reserve(frame, x, y, equal_aspect, 0.0)
    }

    /// Width and height in pixels of the plotting area.
    fn plot_size(&self, frame: &Frame) -> (f64, f64) {
        (
            frame.width - LEFT_MARGIN - self.right - self.y_area,
            frame.height - self.top - self.bottom - self.x_area,
        )
    }

    /// The cartesian chart on `root` with this layout (draws nothing).
    pub(in crate::report) fn build<'a, 'b>(
        &self,
        root: &'a DrawingArea<SVGBackend<'b>, Shift>,
    ) -> Result<ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
        let area = root.margin(
            px(self.top),
            px(self.bottom),
            px(LEFT_MARGIN),
            px(self.right),
        );
        ChartBuilder::on(&area)
            .x_label_area_size(px(self.x_area))
            .y_label_area_size(px(self.y_area))
            .build_cartesian_2d(self.x.0..self.x.1, self.y.0..self.y.1)
            .map_err(draw_err)
    }

    /// Grid, axes, tick labels and axis labels.
    pub(in crate::report) fn draw_mesh(
        &self,
        ctx: &mut ChartContext<SVGBackend, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        frame: &Frame,
    ) -> Result<()> {
        let x_fmt = tick_formatter(&self.x_ticks);
        let y_fmt = tick_formatter(&self.y_ticks);
        let x_desc = xml_clean(frame.x_label);
        let y_desc = xml_clean(frame.y_label);
        ctx.configure_mesh()
            .x_labels(self.x_ticks.len().max(1))
            .y_labels(self.y_ticks.len().max(1))
            .max_light_lines(0)
            .bold_line_style(RGBColor(225, 225, 225))
            .axis_style(RGBColor(60, 60, 60))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style(font(TICK_PX, BLACK))
            .axis_desc_style(font(DESC_PX, BLACK))
            .x_desc(x_desc)
            .y_desc(y_desc)
            .draw()
            .map_err(draw_err)
    }

    /// Title, legend strip (each entry's sample drawn by `sample(x, y, index)`) and note.
    pub(in crate::report) fn draw_title_legend_note<F>(
        &self,
        root: &DrawingArea<SVGBackend, Shift>,
        frame: &Frame,
        mut sample: F,
    ) -> Result<()>
    where
        F: FnMut(i32, i32, usize) -> Result<()>,
    {
        if !frame.title.is_empty() {
            let style = font(TITLE_PX, BLACK).pos(Pos::new(HPos::Center, VPos::Center));
            root.draw_text(
                &xml_clean(frame.title),
                &style,
                (px(frame.width / 2.0), px(self.top / 2.0)),
            )
            .map_err(draw_err)?;
        }
        let mut y = frame.height - self.bottom + 4.0 + LEGEND_ROW / 2.0;
        for row in &self.legend_rows {
            let mut x = LEFT_MARGIN;
            for &(i, w) in row {
                sample(px(x), px(y), i)?;
                let label = frame.legend.get(i).copied().unwrap_or_default();
                let style = font(LEGEND_PX, BLACK).pos(Pos::new(HPos::Left, VPos::Center));
                root.draw_text(
                    &xml_clean(label),
                    &style,
                    (px(x + LEGEND_SAMPLE + 4.0), px(y)),
                )
                .map_err(draw_err)?;
                x += w;
            }
            y += LEGEND_ROW;
        }
        let mut y = frame.height - self.bottom
            + 6.0
            + self.legend_rows.len() as f64 * LEGEND_ROW
            + NOTE_PX * 0.7;
        for line in &self.note_lines {
            let style = font(NOTE_PX, RGBColor(70, 70, 70)).pos(Pos::new(HPos::Left, VPos::Center));
            root.draw_text(&xml_clean(line), &style, (px(LEFT_MARGIN), px(y)))
                .map_err(draw_err)?;
            y += NOTE_PX * 1.4;
        }
        Ok(())
    }
}

/// Legend entries `(index, width)` packed into rows no wider than `usable` pixels.
fn legend_rows(labels: &[&str], usable: f64) -> Vec<Vec<(usize, f64)>> {
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut used = 0.0;
    for (i, l) in labels.iter().enumerate() {
        let w = LEGEND_SAMPLE + 4.0 + text_width(l, LEGEND_PX) + 18.0;
        match rows.last_mut() {
            Some(row) if used + w <= usable => row.push((i, w)),
            _ => {
                rows.push(vec![(i, w)]);
                used = 0.0;
            }
        }
        used += w;
    }
    rows
}

/// `text` broken at spaces into lines of at most `usable` estimated pixels (a longer word stays
/// whole on its own line).
fn wrap(text: &str, usable: f64, size: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for para in text.lines() {
        let mut line = String::new();
        for word in para.split_whitespace() {
            let candidate = if line.is_empty() {
                word.to_string()
            } else {
                format!("{line} {word}")
            };
            if text_width(&candidate, size) > usable && !line.is_empty() {
                lines.push(std::mem::take(&mut line));
                line = word.to_string();
            } else {
                line = candidate;
            }
        }
        lines.push(line);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legend_wraps_into_rows() {
        let labels = ["aaaaaaaaaa"; 5];
        // Each entry: 26 + 4 + 10 x 12 x 0.62 + 18 = 122.4 px; 300 px hold two per row.
        let rows = legend_rows(&labels, 300.0);
        assert_eq!(rows.iter().map(Vec::len).collect::<Vec<_>>(), [2, 2, 1]);
        assert_eq!(
            wrap("one two three", 8.0 * 11.0 * 0.62, 11.0),
            ["one two", "three"]
        );
    }
}
