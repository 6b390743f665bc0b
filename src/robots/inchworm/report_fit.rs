//! The inchworm's fit report: fit against data with confidence bands, residuals, the parameter
//! table and foot positions over two periods. It only draws: the curves, bands, predictions and
//! the feet come from the fit stage ([`figures`](super::figures), which says what the bands
//! mean).

use std::path::Path;

use crate::data::Data;
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::{Block, FitOutcome};
use crate::report::parts::{
    chart, data_word, finish_fit_report, residual_figures, series, write_svg, H, W,
};
use crate::report::{chart_svg, Axis, SeriesKind};
use crate::robots::inchworm::figures::{BlockCurves, Curve, Feet, Figures};

/// Writes the fit report of an inchworm experiment into `dir`: `blocks` are the fitted data,
/// `fig` what the fit stage computed of the model.
///
/// # Errors
/// Chart errors, [`crate::Error::Io`] for the files.
pub fn fit_report(
    exp: &Experiment,
    blocks: &[Block],
    outcome: &FitOutcome,
    fig: &Figures,
    dir: &Path,
) -> Result<()> {
    let result = &outcome.result;
    let params = &outcome.params;
    let mut figures = Vec::new();

    for (bi, (b, curves)) in blocks.iter().zip(&fig.curves).enumerate() {
        match (&b.dataset.data, curves) {
            (Data::ForceSpan(fs), BlockCurves::ForceSpan(curve)) => {
                let mut c = chart("Pull test: force against span", "span [mm]", "force [mN]");
                let mut trials: Vec<&String> = fs.trial.iter().collect();
                trials.sort();
                trials.dedup();
                for (ti, tr) in trials.iter().enumerate() {
                    let (x, y): (Vec<f64>, Vec<f64>) = fs
                        .span
                        .iter()
                        .zip(&fs.force)
                        .zip(&fs.trial)
                        .filter(|(_, l)| l == tr)
                        .map(|((s, f), _)| (s * 1e3, f * 1e3))
                        .unzip();
                    let label = if tr.is_empty() {
                        data_word(&b.dataset).to_string()
                    } else {
                        format!("{}, trial {tr}", data_word(&b.dataset))
                    };
                    c.series
                        .push(series(label, ti, SeriesKind::Points { x, y, yerr: None }));
                }
                let (v, hw) = (&curve.y, &curve.half_width);
                let xmm: Vec<f64> = curve.x.iter().map(|s| s * 1e3).collect();
                c.series.push(series(
                    "95 % band",
                    7,
                    SeriesKind::Band {
                        x: xmm.clone(),
                        lo: v.iter().zip(hw).map(|(v, h)| (v - h) * 1e3).collect(),
                        hi: v.iter().zip(hw).map(|(v, h)| (v + h) * 1e3).collect(),
                    },
                ));
                c.series.push(series(
                    format!(
                        "fit: k = {:.3} N/m, rest span = {:.2} mm",
                        params.get("k")?,
                        params.get("rest_span")? * 1e3
                    ),
                    7,
                    SeriesKind::Line {
                        x: xmm,
                        y: v.iter().map(|v| v * 1e3).collect(),
                        dashed: false,
                    },
                ));
                write_svg(
                    dir,
                    &format!("force_span_{bi}.svg"),
                    &chart_svg(&c, W, H)?,
                    &mut figures,
                )?;
            }
            (Data::SpeedSweep(sw), BlockCurves::SpeedSweep(per_volt)) => {
                let mut c = chart(
                    "Speed against drive frequency, one curve per voltage",
                    "frequency [Hz]",
                    "speed [mm/s]",
                );
                c.note = Some(sweep_note(per_volt));
                for (vi, (v, curve)) in per_volt.iter().enumerate() {
                    let sel: Vec<usize> = (0..sw.amplitude.len())
                        .filter(|&i| sw.amplitude[i] == *v)
                        .collect();
                    let yerr = sw
                        .speed_std
                        .as_ref()
                        .map(|sd| sel.iter().map(|&i| sd[i] * 1e3).collect());
                    c.series.push(series(
                        format!("{}, {:.1} kV", data_word(&b.dataset), v / 1e3),
                        vi,
                        SeriesKind::Points {
                            x: sel.iter().map(|&i| sw.frequency[i]).collect(),
                            y: sel.iter().map(|&i| sw.speed[i] * 1e3).collect(),
                            yerr,
                        },
                    ));
                    let (m, hw) = (&curve.y, &curve.half_width);
                    c.series.push(series(
                        "",
                        vi,
                        SeriesKind::Band {
                            x: curve.x.clone(),
                            lo: m.iter().zip(hw).map(|(m, h)| (m - h) * 1e3).collect(),
                            hi: m.iter().zip(hw).map(|(m, h)| (m + h) * 1e3).collect(),
                        },
                    ));
                    c.series.push(series(
                        format!("fit ± 95 %, {:.1} kV", v / 1e3),
                        vi,
                        SeriesKind::Line {
                            x: curve.x.clone(),
                            y: m.iter().map(|m| m * 1e3).collect(),
                            dashed: false,
                        },
                    ));
                }
                write_svg(
                    dir,
                    &format!("speed_sweep_{bi}.svg"),
                    &chart_svg(&c, W, H)?,
                    &mut figures,
                )?;
            }
            _ => {}
        }
    }
    let resid = residual_figures(blocks, &fig.predictions, &outcome.block_sigma);
    write_svg(dir, "feet.svg", &feet_chart(&fig.feet)?, &mut figures)?;
    finish_fit_report(exp, result, &resid, figures, dir)
}

/// The speed sweep's caption, from the plotted model curves (`per_volt`: voltage in V, speed in
/// m/s): each curve's peak and where above it the curve first falls below half of it and reaches
/// 0, and whether that matches the paper's report of speed vanishing above resonance.
fn sweep_note(per_volt: &[(f64, Curve)]) -> String {
    let range = per_volt
        .first()
        .and_then(|(_, c)| {
            Some(format!(
                " from {:.0} to {:.0} Hz",
                c.x.first()?,
                c.x.last()?
            ))
        })
        .unwrap_or_default();
    let mut parts = Vec::new();
    // Voltages whose curve moves but does not vanish above its peak.
    let mut lasting = Vec::new();
    for (v, curve) in per_volt {
        let kv = format!("{:.1} kV", v / 1e3);
        let fall = Falloff::of(curve);
        let Some(f) = fall else {
            parts.push(format!("at {kv} it is 0 mm/s at every plotted frequency"));
            continue;
        };
        let mut text = format!(
            "at {kv} it peaks at {:.1} mm/s at {:.1} Hz",
            f.peak * 1e3,
            f.peak_at
        );
        match (f.half_at, f.zero_at) {
            (Some(h), Some((z, (fb, vb)))) if h == z => text.push_str(&format!(
                " and drops to 0 at {z:.1} Hz from {:.1} mm/s at {fb:.1} Hz",
                vb * 1e3
            )),
            (Some(h), Some((z, _))) => text.push_str(&format!(
                ", is first below half of it at {h:.1} Hz and 0 from {z:.1} Hz"
            )),
            (half, None) => {
                lasting.push(kv);
                if let Some(h) = half {
                    text.push_str(&format!(", is first below half of it at {h:.1} Hz"));
                }
                text.push_str(&format!(
                    " and keeps {:.0} % of it at {:.1} Hz",
                    100.0 * f.last / f.peak,
                    f.last_at
                ));
            }
            (None, Some(_)) => {}
        }
        parts.push(text);
    }
    let mut note = format!(
        "Model curves at {} frequencies{range}: {}.",
        per_volt.first().map_or(0, |(_, c)| c.x.len()),
        parts.join("; ")
    );
    if lasting.is_empty() {
        note.push_str(
            " As the paper reports, speed vanishes above resonance on every curve that moves.",
        );
    } else {
        note.push_str(&format!(
            " The paper reports speed vanishing above resonance at every voltage; at {} the \
             model's does not (a known discrepancy, see docs/models.md).",
            lasting.join(" and ")
        ));
    }
    note
}

/// Where a speed curve peaks and how it falls off above the peak (frequencies in Hz, speeds in
/// m/s, at the curve's own points).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Falloff {
    peak: f64,
    peak_at: f64,
    /// The first frequency above the peak where the speed is below half of it.
    half_at: Option<f64>,
    /// The first frequency above the peak where the speed is 0, and the point just before it.
    zero_at: Option<(f64, (f64, f64))>,
    /// The speed at the last frequency, and that frequency.
    last: f64,
    last_at: f64,
}

impl Falloff {
    /// The fall-off of `curve`; `None` when it never moves (no positive speed).
    fn of(curve: &Curve) -> Option<Falloff> {
        let pts: Vec<(f64, f64)> = curve
            .x
            .iter()
            .zip(&curve.y)
            .map(|(&f, &v)| (f, v))
            .filter(|(f, v)| f.is_finite() && v.is_finite())
            .collect();
        let (i, &(peak_at, peak)) = pts
            .iter()
            .enumerate()
            .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
        if peak <= 0.0 {
            return None;
        }
        let after = &pts[i..];
        let half_at = after.iter().find(|p| p.1 < 0.5 * peak).map(|p| p.0);
        let zero_at = after
            .windows(2)
            .find(|w| w[1].1 <= 0.0)
            .map(|w| (w[1].0, w[0]));
        let &(last_at, last) = pts.last()?;
        Some(Falloff {
            peak,
            peak_at,
            half_at,
            zero_at,
            last,
            last_at,
        })
    }
}

/// Foot positions over two periods in the periodic steady state, the voltage-on part of each
/// period shaded.
fn feet_chart(feet: &Feet) -> Result<String> {
    let tt: Vec<f64> = feet.t.iter().map(|t| t * 1e3).collect();
    let mut c = chart(
        &format!(
            "Foot positions over two periods at {:.1} kV, {:.1} Hz (fitted parameters)",
            feet.volts / 1e3,
            feet.frequency
        ),
        "time in the window [ms]",
        "position from the hind foot at the window start [mm]",
    );
    // The window starts at a period's start, where the voltage switches on.
    let (period_ms, on_ms) = (feet.period * 1e3, feet.duty * feet.period * 1e3);
    let end = tt.last().copied().unwrap_or(0.0);
    let mut k = 0.0;
    while k * period_ms < end {
        c.series.push(series(
            if k == 0.0 {
                format!("voltage on ({:.1} kV)", feet.volts / 1e3)
            } else {
                String::new()
            },
            3,
            SeriesKind::Span {
                axis: Axis::X,
                from: k * period_ms,
                to: (k * period_ms + on_ms).min(end),
            },
        ));
        k += 1.0;
    }
    c.series.push(series(
        "front foot",
        0,
        SeriesKind::Line {
            x: tt.clone(),
            y: feet.front.iter().map(|x| x * 1e3).collect(),
            dashed: false,
        },
    ));
    c.series.push(series(
        "hind feet",
        1,
        SeriesKind::Line {
            x: tt,
            y: feet.hind.iter().map(|x| x * 1e3).collect(),
            dashed: false,
        },
    ));
    let window = feet.t.last().copied().unwrap_or(0.0) - feet.t.first().copied().unwrap_or(0.0);
    let advance =
        feet.hind.last().copied().unwrap_or(0.0) - feet.hind.first().copied().unwrap_or(0.0);
    let periods = window / feet.period;
    c.note = Some(format!(
        "Voltage on for the first {:.0} % of each {:.1} ms period (shaded). Over the {:.0} \
         periods shown the hind feet advance {:.1} mm, {:.1} mm a period ({:.1} mm/s); the run's \
         mean speed from rest is {:.1} mm/s.",
        feet.duty * 100.0,
        feet.period * 1e3,
        periods,
        advance * 1e3,
        advance * 1e3 / periods.max(f64::MIN_POSITIVE),
        if window > 0.0 {
            advance / window * 1e3
        } else {
            f64::NAN
        },
        feet.mean_speed * 1e3
    ));
    chart_svg(&c, W, H)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(x: &[f64], y_mm_s: &[f64]) -> Curve {
        Curve {
            x: x.to_vec(),
            y: y_mm_s.iter().map(|v| v * 1e-3).collect(),
            half_width: vec![0.0; x.len()],
        }
    }

    #[test]
    fn the_sweep_caption_states_what_the_curves_do() {
        let f = [10.0, 16.0, 22.0, 27.0, 28.0, 34.0, 40.0];
        let per_volt = vec![
            (7e3, curve(&f, &[0.0; 7])),
            (8e3, curve(&f, &[40.0, 58.0, 50.0, 42.0, 0.0, 0.0, 0.0])),
            (
                9e3,
                curve(&f, &[80.0, 115.0, 112.0, 95.0, 90.0, 70.0, 60.0]),
            ),
        ];
        let note = sweep_note(&per_volt);
        assert!(note.contains("at 7 frequencies from 10 to 40 Hz"), "{note}");
        assert!(
            note.contains("at 7.0 kV it is 0 mm/s at every plotted frequency"),
            "{note}"
        );
        assert!(
            note.contains(
                "at 8.0 kV it peaks at 58.0 mm/s at 16.0 Hz and drops to 0 at 28.0 Hz from \
                 42.0 mm/s at 27.0 Hz"
            ),
            "{note}"
        );
        // 60 of 115 is 52 %, never below half.
        assert!(
            note.contains(
                "at 9.0 kV it peaks at 115.0 mm/s at 16.0 Hz and keeps 52 % of it at 40.0 Hz"
            ),
            "{note}"
        );
        assert!(note.contains("at 9.0 kV the model's does not"), "{note}");
        assert!(!note.contains('§'));
    }

    #[test]
    fn a_curve_that_falls_below_half_then_stops_says_both() {
        let c = curve(&[1.0, 2.0, 3.0, 4.0, 5.0], &[10.0, 100.0, 40.0, 20.0, 0.0]);
        let fall = Falloff::of(&c).unwrap();
        assert_eq!(fall.half_at, Some(3.0));
        assert_eq!(fall.zero_at, Some((5.0, (4.0, 0.02))));
        let note = sweep_note(&[(8e3, c)]);
        assert!(
            note.contains("is first below half of it at 3.0 Hz and 0 from 5.0 Hz"),
            "{note}"
        );
        assert!(note.contains("As the paper reports"), "{note}");
    }

    #[test]
    fn the_feet_caption_is_measured_on_the_plotted_window() {
        let period = 1.0 / 16.0;
        let t: Vec<f64> = (0..=400).map(|i| f64::from(i) * period / 200.0).collect();
        // The hind feet advance 7 mm a period.
        let hind: Vec<f64> = t.iter().map(|t| 7e-3 * t / period).collect();
        let feet = Feet {
            volts: 9e3,
            frequency: 16.0,
            duty: 0.5,
            period,
            front: hind.iter().map(|h| h + 0.04).collect(),
            hind,
            t,
            mean_speed: 0.1,
        };
        let svg = feet_chart(&feet).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let texts: String = doc
            .descendants()
            .filter_map(|n| n.text())
            .map(str::trim)
            .collect::<Vec<_>>()
            .join(" ");
        assert!(texts.contains("voltage on (9.0 kV)"), "{texts}");
        assert!(
            texts.contains("advance 14.0 mm, 7.0 mm a period (112.0 mm/s)"),
            "{texts}"
        );
        assert!(
            texts.contains("mean speed from rest is 100.0 mm/s"),
            "{texts}"
        );
    }
}
