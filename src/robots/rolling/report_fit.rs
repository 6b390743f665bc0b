//! The rolling robot's fit reports.
//!
//! - Free bending ([`bending_report`]): measured curvature against pressure with the fitted
//!   law's inverse, the knee and its profile interval, the points below the knee and any
//!   unloading rows marked apart (pressures in MPa, the coefficients' unit), the parameter table
//!   and residuals.
//! - Contact law from CoM tracks ([`contact_report`]): per track the measured and simulated CoM
//!   paths with the optimal Fréchet coupling drawn between them (its normalised distance in the
//!   title), a stride/speed table per cycle, each free parameter's objective profile with its
//!   indifference range, and the coupling distances along each track in place of residuals.
//!
//! Both only draw: what they show of the fitted models comes from the fit stage
//! ([`figures`](super::figures)).

use std::path::Path;

use crate::error::Result;
use crate::experiment::Experiment;
use crate::report::parts::{chart, finish_fit_report, series, write_svg, H, W};
use crate::report::{chart_svg, table_svg, FrechetTrack, Residuals, SeriesKind, Shape, Table};
use crate::robots::rolling::bending_fit::BendingFit;
use crate::robots::rolling::contact_fit::{ContactOutcome, Track, NOISE_REALISATIONS};
use crate::robots::rolling::figures::{time_arrows, BendingFigures, ContactFigures};

/// The file name of a dataset path as the experiment wrote it (`../datasets/x.csv` → `x.csv`):
/// the page's provenance gives the path, a legend needs only the name.
fn file_name(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map_or(path.to_string(), |n| n.to_string_lossy().into_owned())
}

/// `v` to three significant digits, in scientific notation outside 1e-3..1e4: enough to place
/// a value on a profile's axis (the page's table has the full precision).
fn sig3(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        format!("{v}")
    } else if (1e-3..1e4).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    }
}

/// Writes the free-bending report into `dir`.
///
/// The main figure shows the fitted points above the knee as dots, the points at or below it
/// (exact zeros and creep readings, which bound the knee and are not cubic residuals) as open
/// rings, unloading rows that were not fitted as crosses, the fitted law's inverse, and the
/// knee as a dashed line inside its shaded profile interval. The numbers go in the legend and the
/// note, not on the plot, so no label covers a point. Pressures are in MPa, the unit of the
/// fitted coefficients in the page's table.
///
/// # Errors
/// [`crate::Error::Io`] for the files.
pub fn bending_report(
    exp: &Experiment,
    fit: &BendingFit,
    fig: &BendingFigures,
    dir: &Path,
) -> Result<()> {
    let (result, cubic) = (&fit.result, &fit.cubic);
    let mut figures = Vec::new();
    let mut c = chart(
        "Free bending: curvature against pressure",
        "pressure [MPa]",
        "curvature [1/m]",
    );
    let ((pmin, _), kmax) = (fig.pressure, fig.kappa_max);
    let knee_p = cubic.knee.as_ref().map(|k| k.pressure);
    if let (Some(k), Some((lo, hi))) = (
        cubic.knee.as_ref(),
        cubic.knee.as_ref().and_then(|k| k.ci95),
    ) {
        // The band is clipped to the plot; the legend states the interval as the JSON has it.
        let (lo, hi) = (lo / 1e6, hi / 1e6);
        c.series.push(series(
            format!(
                "knee {:.4} MPa, 95 % profile interval [{lo:.4}, {hi:.4}] MPa",
                k.pressure / 1e6
            ),
            2,
            SeriesKind::Band {
                x: vec![lo.max(pmin / 1e6), hi],
                lo: vec![0.0; 2],
                hi: vec![kmax; 2],
            },
        ));
    }
    if let Some(kp) = knee_p {
        c.series.push(series(
            if cubic.knee.as_ref().is_some_and(|k| k.ci95.is_none()) {
                format!("knee {:.4} MPa (c0 fixed)", kp / 1e6)
            } else {
                String::new()
            },
            2,
            SeriesKind::Line {
                x: vec![kp / 1e6; 2],
                y: vec![0.0, kmax],
                dashed: true,
            },
        ));
    }
    for set in &fig.sets {
        let (i, spec) = (set.dataset, &exp.data[set.dataset]);
        let above = &set.above;
        c.series.push(series(
            format!(
                "{}: {}",
                result
                    .provenance
                    .datasets
                    .get(i)
                    .and_then(|d| d.synthetic.as_deref())
                    .unwrap_or("measured"),
                file_name(&spec.path_as_written)
            ),
            i,
            SeriesKind::Points {
                x: above.iter().map(|p| p.0).collect(),
                y: above.iter().map(|p| p.1).collect(),
                yerr: None,
            },
        ));
    }
    let (creep_pts, unloading) = (&fig.below, &fig.unloading);
    if !creep_pts.is_empty() {
        let creep = cubic.knee.as_ref().map_or(0.0, |k| k.creep_max);
        c.series.push(series(
            if creep > 0.0 {
                format!(
                    "at or below the knee ({} points, creep ≤ {creep:.2} 1/m): bound the knee only",
                    creep_pts.len()
                )
            } else {
                format!(
                    "at or below the knee ({} point{}, all κ = 0): bound the knee only",
                    creep_pts.len(),
                    if creep_pts.len() == 1 { "" } else { "s" }
                )
            },
            1,
            SeriesKind::Symbols {
                x: creep_pts.iter().map(|p| p.0).collect(),
                y: creep_pts.iter().map(|p| p.1).collect(),
                shape: Shape::Ring,
            },
        ));
    }
    if !unloading.is_empty() {
        c.series.push(series(
            format!("unloading branch ({} rows, not fitted)", unloading.len()),
            4,
            SeriesKind::Symbols {
                x: unloading.iter().map(|p| p.0).collect(),
                y: unloading.iter().map(|p| p.1).collect(),
                shape: Shape::Cross,
            },
        ));
    }
    // The inverse of the fitted law: κ = 0 up to c0 (the knee), then f⁻¹(P).
    c.series.push(series(
        match cubic.kappa_rest {
            Some(r) => format!("fitted law κ = f⁻¹(P); rest curvature {r:.2} 1/m at zero pressure"),
            None => "fitted law κ = f⁻¹(P)".to_string(),
        },
        7,
        SeriesKind::Line {
            x: fig.law_pressure.iter().map(|p| p / 1e6).collect(),
            y: fig.law_curvature.clone(),
            dashed: false,
        },
    ));
    let mut note = format!(
        "f′ ≥ ε enforced on [0, {:.1}] 1/m (minimum slope {:.5} MPa·m at κ = {:.2} 1/m); RMS \
         residual above the knee {:.5} MPa over {} points. ",
        cubic.kappa_max,
        cubic.min_slope.1 / 1e6,
        cubic.min_slope.0,
        cubic.rmse / 1e6,
        cubic.n_used
    );
    match (&cubic.knee, cubic.kappa_rest) {
        (Some(k), _) => note.push_str(&format!(
            "Knee c0 = {:.4} MPa ({}): {} point(s) at or below it ({}) bound it and are not \
             cubic residuals.",
            k.pressure / 1e6,
            k.method,
            k.points_below,
            if k.creep_max > 0.0 {
                format!("creep up to {:.2} 1/m", k.creep_max)
            } else {
                "all read κ = 0".to_string()
            }
        )),
        (None, Some(r)) => note.push_str(&format!(
            "No knee: the actuator is curved at rest (c0 = {:.4} MPa < 0, κ_rest = {r:.2} 1/m).",
            cubic.c[0] / 1e6
        )),
        (None, None) => note.push_str(&format!(
            "No point lies below c0 = {:.4} MPa: the threshold is an extrapolation.",
            cubic.c[0] / 1e6
        )),
    }
    if !fit.loops.is_empty() {
        note.push_str(&format!(
            " Hysteresis in {} trial(s): loading branch fitted; width {} at equal curvature.",
            fit.loops.len(),
            fit.width()
                // The width is in kPa.
                .map_or("not measurable".to_string(), |w| format!(
                    "up to {:.4} MPa",
                    w / 1e3
                ))
        ));
    }
    c.note = Some(note);
    write_svg(dir, "free_bending.svg", &chart_svg(&c, W, H)?, &mut figures)?;
    // The cubic's residuals (kPa) against the applied pressure, σ estimated as the fit does.
    let sets = fig.sets.iter().map(|s| {
        let x = s.above.iter().map(|p| p.0).collect();
        let r = s.residuals.iter().map(|r| r.1).collect();
        (exp.data[s.dataset].path_as_written.clone(), x, r)
    });
    let resid = Residuals::estimated(sets.collect(), "pressure [MPa]", result.cost);
    finish_fit_report(exp, result, &resid, figures, dir)
}

/// Writes the contact-fit report into `dir`: `tracks` are the measured tracks, `fig` what the fit
/// stage computed beside the outcome.
///
/// # Errors
/// Chart errors; [`crate::Error::Io`] for the files.
pub fn contact_report(
    exp: &Experiment,
    tracks: &[Track],
    outcome: &ContactOutcome,
    fig: &ContactFigures,
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    for (k, (((track, cmp), tr), cp)) in tracks
        .iter()
        .zip(&outcome.comparisons)
        .zip(&outcome.tracks)
        .zip(&fig.couplings)
        .enumerate()
    {
        let step = cp.step;
        let what = if tr.slope_deg == 0.0 {
            "level ground".to_string()
        } else {
            format!("{}° slope", tr.slope_deg)
        };
        let name = file_name(&track.spec.path_as_written);
        let mut c = chart(
            &format!(
                "{name} ({what}): normalised Fréchet distance {:.2} % (diag)",
                tr.frechet_pct
            ),
            "x along the ground [mm]",
            "CoM height y [mm]",
        );
        c.series.push(series(
            format!("coupling (1 pair in {step})"),
            7,
            SeriesKind::Segments {
                pairs: cp.segments.clone(),
            },
        ));
        let (mx, my): (Vec<f64>, Vec<f64>) = track.path.iter().map(|p| (p[0], p[1])).unzip();
        let (sx, sy): (Vec<f64>, Vec<f64>) = cmp.path.iter().map(|p| (p[0], p[1])).unzip();
        c.series.push(series(
            track.synthetic.as_deref().unwrap_or("measured"),
            0,
            SeriesKind::Points {
                x: mx.clone(),
                y: my.clone(),
                yerr: None,
            },
        ));
        c.series.push(series(
            "simulated (fitted)",
            1,
            SeriesKind::Line {
                x: sx.clone(),
                y: sy.clone(),
                dashed: false,
            },
        ));
        let width = sx
            .iter()
            .chain(&mx)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        c.series.push(series(
            "direction of time",
            1,
            SeriesKind::Arrows {
                pairs: time_arrows(&sx, &sy, 6, 0.03 * (width.1 - width.0)),
            },
        ));
        // The longest pair is the Fréchet distance: black and thick over the blue and
        // vermillion paths, ringed at both ends so that a pair of a few pixels still shows.
        let ((x0, y0), (x1, y1)) = cp.longest;
        c.series.push(series(
            format!(
                "longest coupling pair = Fréchet distance {:.2} mm (t = {:.2} s)",
                cp.distance, cp.longest_t
            ),
            7,
            SeriesKind::Line {
                x: vec![x0, x1],
                y: vec![y0, y1],
                dashed: false,
            },
        ));
        c.series.push(series(
            "",
            7,
            SeriesKind::Symbols {
                x: vec![x0, x1],
                y: vec![y0, y1],
                shape: Shape::Ring,
            },
        ));
        let end_t = track.t.last().copied().unwrap_or(0.0);
        for (i, shape, label) in [
            (0, Shape::Ring, format!("start (t = {:.2} s)", track.t[0])),
            (
                mx.len().saturating_sub(1),
                Shape::Triangle,
                format!("end (t = {end_t:.2} s)"),
            ),
        ] {
            if let (Some(&x), Some(&y)) = (mx.get(i), my.get(i)) {
                c.series.push(series(
                    format!("measured {label}"),
                    4,
                    SeriesKind::Symbols {
                        x: vec![x],
                        y: vec![y],
                        shape,
                    },
                ));
            }
        }
        c.note = Some(format!(
            "{} cycles, {} fps; the simulated x is shifted by {:.2} mm (first-sample alignment, \
             then the offset profiled); y not shifted. Tracker σ {:.2} mm ({}); noise floor of \
             this track {:.2} %. Axes not to scale (y stretched).",
            tr.cycles,
            (1.0 / track.dt).round(),
            tr.shift_mm,
            tr.sigma_mm,
            match tr.sigma_source {
                crate::fit::SigmaSource::Given => "given",
                _ => "estimated from the track's second differences",
            },
            tr.noise_floor_pct
        ));
        write_svg(
            dir,
            &format!("track_{}.svg", k + 1),
            &chart_svg(&c, W, H)?,
            &mut figures,
        )?;
    }

    let period = fig.period;
    let mut rows = Vec::new();
    for tr in &outcome.tracks {
        for (c, (m, s)) in tr
            .measured_stride_mm
            .iter()
            .zip(&tr.simulated_stride_mm)
            .enumerate()
        {
            rows.push(vec![
                tr.path.clone(),
                format!("{}", tr.slope_deg),
                format!("{}", c + 1),
                format!("{m:.1}"),
                format!("{s:.1}"),
                format!("{:+.1} %", 100.0 * (s - m) / m),
                format!("{:.1}", m / period),
                format!("{:.1}", s / period),
                if tr.rolled.get(c).copied().unwrap_or(false) {
                    "yes"
                } else {
                    "no"
                }
                .into(),
            ]);
        }
    }
    let table = Table {
        title: format!(
            "{}: stride and mean speed per {period}-s cycle, measured and simulated",
            exp.name
        ),
        header: [
            "track",
            "slope [°]",
            "cycle",
            "measured stride [mm]",
            "simulated [mm]",
            "error",
            "measured speed [mm/s]",
            "simulated [mm/s]",
            "rolled",
        ]
        .map(String::from)
        .to_vec(),
        rows,
        notes: vec![
            "Measured strides from the mean x within 0.1 s of each cycle boundary (the robot is at \
             rest there), so the tracker noise averages down."
                .into(),
        ],
    };
    write_svg(dir, "strides.svg", &table_svg(&table), &mut figures)?;

    let s = &outcome.summary;
    for (prof, &log) in outcome.profiles.iter().zip(&fig.log_axes) {
        let unit = outcome
            .result
            .param(&prof.name)
            .map(|p| p.unit)
            .unwrap_or_default();
        let tx = |v: f64| if log { v.log10() } else { v };
        let x: Vec<f64> = prof.values.iter().map(|v| tx(*v)).collect();
        // A dimensionless parameter gets no unit (a "[–]" reads as missing).
        let dimensionless = unit.is_empty() || unit == "–";
        let label = match (log, dimensionless) {
            (true, true) => format!("log₁₀ {}", prof.name),
            (true, false) => format!("log₁₀ {} [{unit}]", prof.name),
            (false, true) => prof.name.clone(),
            (false, false) => format!("{} [{unit}]", prof.name),
        };
        let with_unit = |v: f64| {
            if dimensionless {
                sig3(v)
            } else {
                format!("{} {unit}", sig3(v))
            }
        };
        let ymin = prof
            .objective
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(f64::INFINITY, f64::min);
        let mut c = chart(
            &format!(
                "Profile of {}: {}",
                prof.name,
                if prof.poorly_determined {
                    "poorly determined (flat within the noise floor)"
                } else {
                    "determined"
                }
            ),
            &label,
            "Σ normalised Fréchet distance [%]",
        );
        // Far-off values (hundreds of %) would flatten the part that matters: show up to four
        // times the threshold; the chart clips the rest.
        c.y_range = Some((0.0, 4.0 * s.threshold_pct));
        let (lo, hi) = (tx(prof.indifference[0]), tx(prof.indifference[1]));
        c.series.push(series(
            format!(
                "indifference range [{}, {}] ({:.0} % of the bounds)",
                sig3(prof.indifference[0]),
                with_unit(prof.indifference[1]),
                100.0 * prof.coverage
            ),
            2,
            SeriesKind::Band {
                x: vec![lo, hi],
                lo: vec![ymin.min(s.threshold_pct); 2],
                hi: vec![s.threshold_pct; 2],
            },
        ));
        c.series.push(series(
            format!("threshold {:.2} %", s.threshold_pct),
            1,
            SeriesKind::Line {
                x: vec![x[0], x[x.len() - 1]],
                y: vec![s.threshold_pct; 2],
                dashed: true,
            },
        ));
        c.series.push(series(
            "objective, others held at the optimum",
            0,
            SeriesKind::Line {
                x: x.clone(),
                y: prof.objective.clone(),
                dashed: false,
            },
        ));
        c.series.push(series(
            "",
            0,
            SeriesKind::Points {
                x,
                y: prof.objective.clone(),
                yerr: None,
            },
        ));
        // An open ring, so the profile's own point at the fit shows through it.
        if let Some(p) = outcome.result.param(&prof.name) {
            c.series.push(series(
                format!(
                    "fitted value {} (objective {:.2} %)",
                    with_unit(p.value),
                    s.optimum_pct
                ),
                7,
                SeriesKind::Symbols {
                    x: vec![tx(p.value)],
                    y: vec![s.optimum_pct],
                    shape: Shape::Ring,
                },
            ));
        }
        c.note = Some(format!(
            "Threshold = max(optimum {:.2} %, noise floor {:.2} %) + 2 × its spread {:.2} %. Not a \
             confidence interval: a Fréchet objective has no likelihood. y clipped at 4 × the \
             threshold.",
            s.optimum_pct, s.noise_floor_pct, s.noise_floor_sd_pct
        ));
        write_svg(
            dir,
            &format!("profile_{}.svg", prof.name),
            &chart_svg(&c, W, H)?,
            &mut figures,
        )?;
    }
    let tracks = outcome.tracks.iter().map(|t| FrechetTrack {
        name: t.path.clone(),
        distance: t.frechet_pct,
        floor: t.noise_floor_pct,
        floor_sd: None,
    });
    let how = format!(
        "noise floor: the fitted simulation against itself plus fresh tracker noise, mean over \
         {NOISE_REALISATIONS} realisations"
    );
    let resid = Residuals::frechet(tracks.collect(), &how);
    finish_fit_report(exp, &outcome.result, &resid, figures, dir)
}

#[cfg(test)]
mod tests {
    #[test]
    fn three_significant_digits() {
        assert_eq!(super::sig3(1.0323e-6), "1.03e-6");
        assert_eq!(super::sig3(0.63221), "0.632");
        assert_eq!(super::sig3(0.0077453), "0.00775");
        assert_eq!(super::sig3(1234.5), "1234");
        assert_eq!(super::sig3(0.0), "0");
    }
}
