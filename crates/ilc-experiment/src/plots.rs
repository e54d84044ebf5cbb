//! The figures of a run (SVG) and its printed table, from what a run leaves in its folder.

use crate::{Design, ExperimentError, RunOutcome};
use ilc_core::report::{ReportError, read_csv_columns, table3};
use ilc_core::svg::{Series, line_plot};
use ilc_core::{IterationRecord, PerChannel, StopReason};
use std::path::{Path, PathBuf};

/// Writes the paper's figures for a finished run into `out` (SVG): `error_reduction.svg`
/// (eqs. 17/18 vs iteration, Figs. 9/14), `xy_path.svg` (reference and tool path at iteration 0
/// and the last, Figs. 6/10/13, read back from `signals/`), `criterion.svg` (`|1 − L T|` against
/// `|Q⁻¹|` per channel, Fig. 12). Returns the files written.
pub fn write_plots(run: &RunOutcome, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    plots_from(&run.spec.label, &run.result.records, &run.design, out)
}

/// The figures [`write_plots`] writes (SVG; `ilc` renders a PNG beside each).
pub const PLOT_FILES: [&str; 3] = ["error_reduction.svg", "xy_path.svg", "criterion.svg"];

/// [`write_plots`] from the pieces a finished run leaves in its folder (`report.json`'s
/// iterations, `design.json`, `signals/`): what `ilc report DIR` re-renders.
pub fn plots_from(
    label: &str,
    recs: &[IterationRecord],
    design: &Design,
    out: &Path,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let save = |name: &str, svg: String| -> Result<PathBuf, ExperimentError> {
        let p = out.join(name);
        ilc_core::folder::write_atomic(&p, svg.as_bytes()).map_err(ReportError::from)?;
        Ok(p)
    };
    let mut files = Vec::new();
    let k: Vec<f64> = recs.iter().map(|r| r.k as f64).collect();
    let axes: Vec<String> = recs
        .first()
        .map(|r| r.tool_error_percent.keys().cloned().collect())
        .unwrap_or_default();
    let mut curves: Vec<(String, Vec<f64>)> = axes
        .iter()
        .map(|a| {
            (
                format!("tool {} (eq. 18)", a.to_uppercase()),
                recs.iter()
                    .map(|r| r.tool_error_percent.get(a).copied().unwrap_or(f64::NAN))
                    .collect(),
            )
        })
        .collect();
    for c in 0..recs.first().map_or(0, |r| r.motor_error_percent.len()) {
        curves.push((
            format!("motor {} (eq. 17)", c + 1),
            recs.iter().map(|r| r.motor_error_percent[c]).collect(),
        ));
    }
    let series: Vec<Series<'_>> = curves.iter().map(|(l, y)| Series { label: l, x: &k, y }).collect();
    files.push(save(
        "error_reduction.svg",
        line_plot(
            &format!("{label}: error in % of iteration 0"),
            "iteration k",
            "error 2-norm (% of k = 0)",
            &series,
        ),
    )?);
    files.push(save("xy_path.svg", path_plot(label, recs, &axes, out)?)?);

    let mut lines: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for (name, c) in &design.criteria {
        lines.push((
            format!("|1 - L T| {name}"),
            c.freq_hz.clone(),
            c.magnitude_without_q.clone(),
        ));
    }
    if let Some((_, c)) = design.criteria.first() {
        // |Q⁻¹| grows without bound; clip so the crossing stays readable.
        let inv: Vec<f64> = c.q_magnitude.iter().map(|q| (1.0 / q).min(5.0)).collect();
        lines.push(("|1/Q| (clipped at 5)".into(), c.freq_hz.clone(), inv));
    }
    let series: Vec<Series<'_>> = lines.iter().map(|(l, x, y)| Series { label: l, x, y }).collect();
    files.push(save(
        "criterion.svg",
        line_plot(
            &format!(
                "{label}: eq. 8 holds where |1 - L T| < |1/Q| (max |Q(1 - L T)| = {:.3})",
                design.stability.max_magnitude
            ),
            "frequency (Hz)",
            "magnitude (-)",
            &series,
        ),
    )?);
    Ok(files)
}

/// The tool path of iterations 0 and last against the reference: in the XY plane where the
/// path has both, else the first learned axis over time. The truth where the run has one (a
/// simulation), else the estimate (hardware, the file workflow).
fn path_plot(label: &str, recs: &[IterationRecord], axes: &[String], out: &Path) -> Result<String, ExperimentError> {
    let last = recs.last().map_or(0, |r| r.k);
    let first_file = out.join("signals/iter_0.csv");
    let last_file = out.join(format!("signals/iter_{last}.csv"));
    let what = if read_csv_columns(&first_file, &["truth.x [m]"]).is_ok()
        || read_csv_columns(&first_file, &["truth.y [m]"]).is_ok()
    {
        "truth"
    } else {
        "estimate"
    };
    let z = if what == "truth" { "truth" } else { "zhat" };
    let col = |group: &str, a: &str| format!("{group}.{a} [m]");
    let mm = |v: &[f64]| v.iter().map(|x| x * 1e3).collect::<Vec<f64>>();
    let last_label = format!("tool, iteration {last}");
    let xy = [col("r", "x"), col("r", "y"), col(z, "x"), col(z, "y")];
    let xy: Vec<&str> = xy.iter().map(String::as_str).collect();
    if let (Ok(first), Ok(end)) = (read_csv_columns(&first_file, &xy), read_csv_columns(&last_file, &xy)) {
        let (rx, ry, x0, y0, xn, yn) = (
            mm(&first[0]),
            mm(&first[1]),
            mm(&first[2]),
            mm(&first[3]),
            mm(&end[2]),
            mm(&end[3]),
        );
        return Ok(line_plot(
            &format!("{label}: tool path ({what})"),
            "X (mm)",
            "Y (mm)",
            &[
                Series {
                    label: "reference r",
                    x: &rx,
                    y: &ry,
                },
                Series {
                    label: "tool, iteration 0",
                    x: &x0,
                    y: &y0,
                },
                Series {
                    label: &last_label,
                    x: &xn,
                    y: &yn,
                },
            ],
        ));
    }
    let axis = axes.first().map_or("y", String::as_str);
    let cols = [col("r", axis), col(z, axis)];
    let cols: Vec<&str> = cols.iter().map(String::as_str).collect();
    let first = read_csv_columns(&first_file, &cols)?;
    let end = read_csv_columns(&last_file, &cols)?;
    let t: Vec<f64> = (0..first[0].len()).map(|i| i as f64).collect();
    let (r, z0, zn) = (mm(&first[0]), mm(&first[1]), mm(&end[1]));
    Ok(line_plot(
        &format!("{label}: tool {} ({what})", axis.to_uppercase()),
        "sample",
        &format!("{} (mm)", axis.to_uppercase()),
        &[
            Series {
                label: "reference r",
                x: &t,
                y: &r,
            },
            Series {
                label: "tool, iteration 0",
                x: &t,
                y: &z0,
            },
            Series {
                label: &last_label,
                x: &t,
                y: &zn,
            },
        ],
    ))
}

/// The per-iteration table the examples and `ilc run` print (eqs. 17 and 18, like the paper's
/// figures): motor error per motor, tool error per axis, the estimate's error against truth.
pub fn table(recs: &[IterationRecord], stop: StopReason) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let motors = recs.first().map_or(0, |r| r.motor_error_percent.len());
    let axes: Vec<String> = recs
        .first()
        .map(|r| r.tool_error_percent.keys().cloned().collect())
        .unwrap_or_default();
    let _ = write!(s, "  k");
    for c in 0..motors {
        let _ = write!(s, "  motor {} %", c + 1);
    }
    for a in &axes {
        let _ = write!(s, "   tool {} %", a.to_uppercase());
    }
    let _ = writeln!(s, "   est. err (µm rms)");
    let g = |m: &PerChannel, a: &str| m.get(a).copied().unwrap_or(f64::NAN);
    for r in recs {
        let _ = write!(s, "{:>3}", r.k);
        for m in &r.motor_error_percent {
            let _ = write!(s, " {m:>10.2}");
        }
        for a in &axes {
            let _ = write!(s, " {:>10.2}", g(&r.tool_error_percent, a));
        }
        // Case 1 estimates motor angles: no tool estimate to compare with the truth.
        let um: Vec<String> = axes
            .iter()
            .map(|a| {
                let v = g(&r.estimate_error_rms, a);
                if v.is_finite() {
                    format!("{:.1}", v * 1e6)
                } else {
                    "-".into()
                }
            })
            .collect();
        let _ = writeln!(s, "   {}", um.join(", "));
    }
    let t3 = table3(recs);
    let cols: Vec<String> = axes
        .iter()
        .map(|a| format!("{} {:.1} %", a.to_uppercase(), g(&t3, a)))
        .collect();
    let _ = writeln!(
        s,
        "Table 3 (mean of eq. 18 over iterations 5-10): {}; stop: {stop}",
        cols.join(", ")
    );
    s
}
