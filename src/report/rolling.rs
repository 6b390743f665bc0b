//! The rolling robot's free-bending report: measured curvature against pressure with the fitted
//! monotone cubic's inverse and its knee, the parameter table and residuals in kPa.

use std::path::Path;

use super::parts::{chart, finish_fit_report, series, write_svg, H, W};
use super::{chart_svg, SeriesKind};
use crate::data::{Data, Dataset};
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::cubic::CubicFit;
use crate::fit::FitResult;

/// Writes the free-bending report into `dir`.
///
/// # Errors
/// [`crate::Error::Io`] for the files.
pub fn bending_report(
    exp: &Experiment,
    result: &FitResult,
    cubic: &CubicFit,
    sets: &[Dataset],
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    let mut c = chart(
        "Free bending: curvature against pressure",
        "pressure [kPa]",
        "curvature [1/m]",
    );
    let mut resid = chart(
        "Residuals of the cubic, f(κ) − P, above the knee",
        "curvature [1/m]",
        "residual [kPa]",
    );
    let mut pmax: f64 = 0.0;
    for (i, (ds, spec)) in sets.iter().zip(&exp.data).enumerate() {
        if let Data::FreeBending(fb) = &ds.data {
            pmax = fb.pressure.iter().fold(pmax, |a, p| a.max(*p));
            c.series.push(series(
                format!("measured: {}", spec.path_as_written),
                i,
                SeriesKind::Points {
                    x: fb.pressure.iter().map(|p| p / 1e3).collect(),
                    y: fb.curvature.clone(),
                    yerr: None,
                },
            ));
            let above: Vec<usize> = (0..fb.curvature.len())
                .filter(|&j| fb.curvature[j] > 0.0)
                .collect();
            resid.series.push(series(
                spec.path_as_written.clone(),
                i,
                SeriesKind::Points {
                    x: above.iter().map(|&j| fb.curvature[j]).collect(),
                    y: above
                        .iter()
                        .map(|&j| (cubic.pressure(fb.curvature[j]) - fb.pressure[j]) / 1e3)
                        .collect(),
                    yerr: None,
                },
            ));
        }
    }
    // The inverse of the fitted law across the measured pressures: κ = 0 up to c0 (the knee),
    // then f⁻¹(P) on the increasing branch.
    let ps: Vec<f64> = (0..=120).map(|i| pmax * f64::from(i) / 120.0).collect();
    let ks: Vec<f64> = ps.iter().map(|p| cubic.curvature(*p)).collect();
    c.series.push(series(
        "fitted cubic (inverse)",
        7,
        SeriesKind::Line {
            x: ps.iter().map(|p| p / 1e3).collect(),
            y: ks,
            dashed: false,
        },
    ));
    c.series.push(series(
        "",
        1,
        SeriesKind::Marker {
            x: cubic.c[0] / 1e3,
            y: 0.0,
            text: format!("knee: c0 = {:.2} kPa", cubic.c[0] / 1e3),
        },
    ));
    c.note = Some(format!(
        "f′ ≥ ε enforced on [0, {:.1}] 1/m (minimum slope {:.3} kPa·m at κ = {:.2} 1/m); \
         {} knee point(s) at κ = 0 bound the threshold and are not cubic residuals.",
        cubic.kappa_max,
        cubic.min_slope.1 / 1e3,
        cubic.min_slope.0,
        cubic.n_knee
    ));
    write_svg(dir, "free_bending.svg", &chart_svg(&c, W, H)?, &mut figures)?;
    finish_fit_report(exp, result, &resid, figures, dir)
}
