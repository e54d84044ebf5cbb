//! The figures of a run (SVG), drawn from what a run leaves in its folder (`report.json`'s
//! iterations, `design.json`, `signals/`), and its printed table. The same for every robot:
//! channel names, units and rates all come from the files.

use crate::{Design, ExperimentError, RunOutcome};
use ilc_core::report::{Report, ReportError, SignalTable, TableChannel, table3};
use ilc_core::svg::{Figure, Line, Panel, Scale, ramp};
use ilc_core::{IterationRecord, PerChannel, StopReason};
use std::path::{Path, PathBuf};

/// The figures a run's folder may hold (SVG; `ilc` renders a PNG beside each):
/// - `error_reduction.svg`: eqs. 17/18 per channel over iterations, log axis (Figs. 9/14);
/// - `criterion.svg`: `|1 − L T|` against `|Q⁻¹|` on log axes (Fig. 12) and `|Q(1 − L T)|`
///   with the threshold (eq. 8);
/// - `bode.svg`: the identified design and validation models against the Welch estimate of the
///   validation trials, magnitude (dB), phase and coherence per channel;
/// - `error_time.svg`, `input.svg`: `ε_k(t)` and `u_k(t)` of chosen iterations, coloured by k;
/// - `xy_path.svg`: the tool path of iterations 0 and last against the reference (Figs. 6/10/13);
/// - `estimation.svg`: the estimate's error against the truth over time (Fig. 8);
/// - `link.svg`: the plant's diagnostics per iteration (an EGM link: lost, late, period p99),
///   only for a plant that reports some.
pub const PLOT_FILES: [&str; 8] = [
    "error_reduction.svg",
    "criterion.svg",
    "bode.svg",
    "error_time.svg",
    "input.svg",
    "xy_path.svg",
    "estimation.svg",
    "link.svg",
];

/// Writes the figures of a finished run into `out`; returns the files written.
pub fn write_plots(run: &RunOutcome, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    plots_from(&run.report, &run.design, out)
}

/// Writes [`figures`] into `out` (atomically, one file each): what `ilc report DIR` re-renders.
pub fn plots_from(report: &Report, design: &Design, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    figures(report, design, out)?
        .into_iter()
        .map(|(name, svg)| {
            let p = out.join(name);
            ilc_core::folder::write_atomic(&p, svg.as_bytes()).map_err(ReportError::from)?;
            Ok(p)
        })
        .collect()
}

/// Every figure of [`PLOT_FILES`] that applies to the run, as (file name, SVG), from the report,
/// the design and the signal files of the run folder `dir`.
pub fn figures(report: &Report, design: &Design, dir: &Path) -> Result<Vec<(&'static str, String)>, ExperimentError> {
    FigureCache::default().figures(report, design, dir)
}

/// [`figures`] for a page redrawn after every iteration: the signal files read once each and
/// the design's figures drawn once (a run's design does not change).
#[derive(Debug, Default)]
pub struct FigureCache {
    tables: std::collections::BTreeMap<usize, SignalTable>,
    design: Vec<(&'static str, String)>,
}

impl FigureCache {
    /// Holds iteration `k`'s signals as its file holds them (an observer has them in memory).
    pub fn insert(&mut self, k: usize, table: SignalTable) {
        self.tables.insert(k, table);
    }

    /// [`figures`], reusing what this cache read and drew before.
    pub fn figures(
        &mut self,
        report: &Report,
        design: &Design,
        dir: &Path,
    ) -> Result<Vec<(&'static str, String)>, ExperimentError> {
        let recs = &report.iterations;
        let label = report.case.as_str();
        let chosen = chosen_iterations(recs);
        self.tables.retain(|k, _| chosen.contains(k));
        for &k in &chosen {
            if let std::collections::btree_map::Entry::Vacant(e) = self.tables.entry(k) {
                let p = dir.join("signals").join(ilc_core::report::signal_file(k));
                e.insert(SignalTable::read(&p)?);
            }
        }
        let tables: Vec<(usize, &SignalTable)> = self.tables.iter().map(|(k, t)| (*k, t)).collect();
        if self.design.is_empty() {
            self.design = vec![
                ("criterion.svg", criterion(label, design)),
                ("bode.svg", bode(label, design, 1.0 / report.sample_time)),
            ];
        }
        let mut out = vec![("error_reduction.svg", error_reduction(label, recs))];
        out.extend(self.design.iter().cloned());
        out.extend([
            (
                "error_time.svg",
                over_time(label, &tables, "eps", "ε_k = r − ẑ_k (what ILC learns from)"),
            ),
            ("input.svg", over_time(label, &tables, "u", "u_k (the learned input)")),
            ("xy_path.svg", path(label, &tables)),
            ("estimation.svg", estimation(label, &tables)),
        ]);
        if recs.iter().any(|r| !r.plant.is_empty()) {
            out.push(("link.svg", link(label, recs)));
        }
        Ok(out)
    }
}

/// The iterations drawn over time: all of up to 8, else 0, 1, 2, 4, 8, … and the last.
pub fn chosen_iterations(recs: &[IterationRecord]) -> Vec<usize> {
    let Some(last) = recs.last().map(|r| r.k) else {
        return Vec::new();
    };
    if last < 8 {
        return (0..=last).collect();
    }
    let mut ks: Vec<usize> = std::iter::once(0)
        .chain(std::iter::successors(Some(1usize), |k| k.checked_mul(2)).take_while(|k| *k < last))
        .collect();
    ks.push(last);
    ks
}

/// A readable SI prefix for values of magnitude up to `peak` in `unit`: (factor, unit label).
fn prefixed(peak: f64, unit: &str) -> (f64, String) {
    if unit != "m" && unit != "rad" {
        return (1.0, unit.to_owned());
    }
    match peak {
        p if p >= 0.5 => (1.0, unit.to_owned()),
        p if p >= 5e-4 => (1e3, format!("m{unit}")),
        _ => (1e6, format!("µ{unit}")),
    }
}

fn peak<'a>(values: impl Iterator<Item = &'a f64>) -> f64 {
    values.filter(|v| v.is_finite()).fold(0.0, |m: f64, v| m.max(v.abs()))
}

fn error_reduction(label: &str, recs: &[IterationRecord]) -> String {
    let k: Vec<f64> = recs.iter().map(|r| r.k as f64).collect();
    let mut panel = Panel::new(
        "2-norm of the error, relative to iteration 0",
        "iteration k",
        "error (% of k = 0)",
    )
    .scales(Scale::Linear, Scale::Log)
    .integer_x();
    let axes: Vec<String> = recs
        .first()
        .map(|r| r.tool_error_percent.keys().cloned().collect())
        .unwrap_or_default();
    for a in &axes {
        let y = recs
            .iter()
            .map(|r| r.tool_error_percent.get(a).copied().unwrap_or(f64::NAN))
            .collect();
        panel = panel.line(Line::new(format!("tool {} (eq. 18)", a.to_uppercase()), k.clone(), y).markers());
    }
    for c in 0..recs.first().map_or(0, |r| r.motor_error_percent.len()) {
        let y = recs.iter().map(|r| r.motor_error_percent[c]).collect();
        panel = panel.line(
            Line::new(format!("motor {} (eq. 17)", c + 1), k.clone(), y)
                .dashed()
                .markers(),
        );
    }
    Figure::new(format!("{label}: error reduction"), 1, (800.0, 420.0), vec![panel]).to_svg()
}

fn criterion(label: &str, design: &Design) -> String {
    let mut fig12 = Panel::new(
        "eq. 8 holds where |1 − L T| lies below |Q⁻¹| (Fig. 12)",
        "frequency (Hz)",
        "magnitude (-)",
    )
    .scales(Scale::Log, Scale::Log);
    let mut eq8 = Panel::new(
        format!(
            "|Q(1 − L T)| on validation data: max {:.3} at {:.1} Hz",
            design.stability.max_magnitude, design.stability.argmax_hz
        ),
        "frequency (Hz)",
        "|Q(1 − L T)| (-)",
    )
    .scales(Scale::Log, Scale::Linear)
    .level(
        design.stability.threshold,
        format!("threshold {}", design.stability.threshold),
    );
    for (i, (name, c)) in design.criteria.iter().enumerate() {
        let color = ilc_core::svg::PALETTE[i % ilc_core::svg::PALETTE.len()];
        fig12 = fig12.line(
            Line::new(
                format!("|1 − L T| {name}"),
                c.freq_hz.clone(),
                c.magnitude_without_q.clone(),
            )
            .color(color),
        );
        eq8 = eq8.line(Line::new(name.clone(), c.freq_hz.clone(), c.magnitude.clone()).color(color));
    }
    if let Some((_, c)) = design.criteria.first() {
        let inv = c.q_magnitude.iter().map(|q| 1.0 / q).collect();
        let inv = Line::new("|Q⁻¹|", c.freq_hz.clone(), inv).color("black").dashed();
        // |Q⁻¹| grows without bound past the cutoff: show the crossing, not the asymptote.
        let top = design
            .criteria
            .iter()
            .flat_map(|(_, c)| c.magnitude_without_q.iter())
            .copied()
            .filter(|v| v.is_finite())
            .fold(1.0, f64::max);
        let bottom = design
            .criteria
            .iter()
            .flat_map(|(_, c)| c.magnitude_without_q.iter())
            .copied()
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold(1.0, f64::min);
        fig12 = fig12.line(inv).y_range(bottom / 2.0, top * 20.0);
    }
    let cutoff = design
        .q_cutoff_hz
        .map_or("no Q".to_owned(), |f| format!("Q cutoff {f} Hz"));
    Figure::new(
        format!("{label}: convergence criterion ({cutoff})"),
        2,
        (560.0, 420.0),
        vec![fig12, eq8],
    )
    .to_svg()
}

fn bode(label: &str, design: &Design, fs_hz: f64) -> String {
    let id = &design.identified;
    let mut panels = Vec::new();
    let db = |z: &ilc_dsp::Complex<f64>| 20.0 * z.norm().log10();
    let deg = |z: &ilc_dsp::Complex<f64>| z.arg().to_degrees();
    let n = id.channels.len();
    let mut mags = Vec::new();
    let mut phases = Vec::new();
    let mut cohs = Vec::new();
    for (i, ch) in id.channels.iter().enumerate() {
        let measured = id.measured.get(i);
        // Without identification trials (`ilc step`: the file's model) the model is drawn on
        // the design grid, and there is nothing measured to compare it with.
        let grid = design
            .criteria
            .iter()
            .find(|(n, _)| n == ch)
            .map(|(_, c)| c.freq_hz.clone())
            .unwrap_or_default();
        let f = measured.map_or(grid, |m| m.freq_hz.clone());
        let Some(model) = id.models.get(i).map(|m| m.frequency_response(&f, fs_hz)) else {
            continue;
        };
        let validation = id.validation.get(i).map(|v| v.frequency_response(&f, fs_hz));
        let title = match id.fit_percent.get(i) {
            Some(fit) => format!("{ch}: magnitude (design model fit {fit:.1} %)"),
            None => format!("{ch}: magnitude (the model given, not identified)"),
        };
        let mut mag = Panel::new(title, "frequency (Hz)", "|T| (dB)").scales(Scale::Log, Scale::Linear);
        let mut phase =
            Panel::new(format!("{ch}: phase"), "frequency (Hz)", "∠T (deg)").scales(Scale::Log, Scale::Linear);
        if let Some(m) = measured {
            mag = mag.line(
                Line::new(
                    "Welch estimate (validation)",
                    f.clone(),
                    m.response.iter().map(db).collect(),
                )
                .color("#999")
                .width(2.5),
            );
            phase = phase.line(
                Line::new("Welch estimate", f.clone(), unwrap_deg(m.response.iter().map(deg)))
                    .color("#999")
                    .width(2.5),
            );
        }
        mag = mag.line(Line::new("design model", f.clone(), model.iter().map(db).collect()).color("#1f77b4"));
        phase = phase.line(Line::new("design model", f.clone(), unwrap_deg(model.iter().map(deg))).color("#1f77b4"));
        let mut model_db: Vec<f64> = model.iter().map(db).collect();
        if let Some(v) = validation {
            let v_db: Vec<f64> = v.iter().map(db).collect();
            model_db.extend(&v_db);
            mag = mag.line(Line::new("validation model", f.clone(), v_db).color("#d62728").dashed());
            phase = phase.line(
                Line::new("validation model", f.clone(), unwrap_deg(v.iter().map(deg)))
                    .color("#d62728")
                    .dashed(),
            );
        }
        // The models set the range: a Welch bin at the Nyquist frequency can fall to -300 dB.
        let (lo, hi) = model_db
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        if lo.is_finite() {
            mag = mag.y_range(lo - 15.0, hi + 10.0);
        }
        mags.push(mag);
        phases.push(phase);
        let mut coh = Panel::new(
            format!("{ch}: coherence of the validation trials"),
            "frequency (Hz)",
            "coherence (-)",
        )
        .scales(Scale::Log, Scale::Linear)
        .y_range(0.0, 1.05);
        match measured {
            Some(m) => coh = coh.line(Line::new("", f.clone(), m.coherence.clone()).color("#444")),
            None => coh.title = format!("{ch}: no identification trials, no coherence"),
        }
        cohs.push(coh);
    }
    panels.extend(mags);
    panels.extend(phases);
    panels.extend(cohs);
    Figure::new(
        format!("{label}: identified T (ILC input → controlled variable) against the measured response"),
        n.max(1),
        (
            match n {
                0 | 1 => 800.0,
                2 => 560.0,
                _ => 460.0,
            },
            300.0,
        ),
        panels,
    )
    .to_svg()
}

/// Phase in degrees made continuous along frequency (jumps of 360° removed).
fn unwrap_deg(phase: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    let mut offset = 0.0;
    for p in phase {
        if let Some(prev) = out.last() {
            let d = p + offset - prev;
            offset -= 360.0 * (d / 360.0).round();
        }
        out.push(p + offset);
    }
    out
}

/// The colour of the `rank`-th of `count` iterations drawn: evenly spread on the ramp, so
/// neighbouring lines differ even where the iterations drawn are 0, 1, 2, 4, 8.
fn iteration_color(rank: usize, count: usize) -> String {
    ramp(if count <= 1 {
        0.0
    } else {
        rank as f64 / (count - 1) as f64 * 0.92
    })
}

/// A panel per channel of `group`, the chosen iterations overlaid, coloured by iteration.
fn over_time(label: &str, tables: &[(usize, &SignalTable)], group: &str, what: &str) -> String {
    let Some((_, first)) = tables.first() else {
        return Figure::new(format!("{label}: {what}"), 1, (800.0, 300.0), vec![Panel::default()]).to_svg();
    };
    let t = first.column("t_s").unwrap_or_default().to_vec();
    let channels: Vec<TableChannel<'_>> = first.group(group);
    let panels = channels
        .iter()
        .map(|c| {
            let series: Vec<(usize, &[f64])> = tables
                .iter()
                .filter_map(|(k, tab)| {
                    let ch = tab.group(group).into_iter().find(|x| x.name == c.name)?;
                    Some((*k, ch.values))
                })
                .collect();
            let (scale, unit) = prefixed(peak(series.iter().flat_map(|(_, v)| v.iter())), c.unit);
            let mut p = Panel::new(
                format!("channel {}", c.name),
                "time (s)",
                format!("{} ({unit})", c.name),
            );
            let count = series.len();
            for (rank, (k, v)) in series.into_iter().enumerate() {
                p = p.line(
                    Line::new(format!("k = {k}"), t.clone(), v.iter().map(|x| x * scale).collect())
                        .color(iteration_color(rank, count)),
                );
            }
            p
        })
        .collect();
    Figure::new(format!("{label}: {what}"), 1, (900.0, 300.0), panels).to_svg()
}

/// The tool path of iterations 0 and last against the reference: in the XY plane where the
/// run has both, else each learned axis over time. The truth where the run has one (a
/// simulation), else the estimate (hardware, the file workflow).
fn path(label: &str, tables: &[(usize, &SignalTable)]) -> String {
    let (Some((_, first)), Some((last, end))) = (tables.first(), tables.last()) else {
        return Figure::new(format!("{label}: tool path"), 1, (700.0, 520.0), vec![Panel::default()]).to_svg();
    };
    let what = if first.group("truth").is_empty() {
        "zhat"
    } else {
        "truth"
    };
    let find = |tab: &SignalTable, g: &str, a: &str| tab.column(&format!("{g}.{a} [m]")).map(mm);
    let xy = |tab: &SignalTable, g: &str| Some((find(tab, g, "x")?, find(tab, g, "y")?));
    let name = if what == "truth" {
        "tool (truth)"
    } else {
        "tool (estimate)"
    };
    if let (Some(r), Some(p0), Some(pn)) = (xy(first, "r"), xy(first, what), xy(end, what)) {
        let panel = Panel::new("XY plane", "X (mm)", "Y (mm)")
            .line(Line::new("reference r", r.0, r.1).color("black").dashed())
            .line(Line::new(format!("{name}, k = 0"), p0.0, p0.1).color(iteration_color(0, 1)))
            .line(Line::new(format!("{name}, k = {last}"), pn.0, pn.1).color("#d62728"));
        // On a path much longer than its error the two paths coincide: the error beside it.
        let error = tracking_error(first, *last, end, what);
        return Figure::new(format!("{label}: tool path"), 2, (560.0, 520.0), vec![panel, error]).to_svg();
    }
    // No XY pair: each learned axis (those with an estimate) over time.
    let t = first.column("t_s").unwrap_or_default().to_vec();
    let panels = first
        .group("zhat")
        .iter()
        .filter_map(|c| {
            let r = find(first, "r", c.name)?;
            let p0 = find(first, what, c.name)?;
            let pn = find(end, what, c.name)?;
            Some(
                Panel::new(
                    format!("axis {}", c.name.to_uppercase()),
                    "time (s)",
                    format!("{} (mm)", c.name.to_uppercase()),
                )
                .line(Line::new("reference r", t.clone(), r).color("black").dashed())
                .line(Line::new(format!("{name}, k = 0"), t.clone(), p0).color(iteration_color(0, 1)))
                .line(Line::new(format!("{name}, k = {last}"), t.clone(), pn).color("#d62728")),
            )
        })
        .collect::<Vec<_>>();
    let panels = if panels.is_empty() {
        vec![Panel::default()]
    } else {
        panels
    };
    Figure::new(format!("{label}: tool path"), 1, (900.0, 300.0), panels).to_svg()
}

/// `r − z` per learned axis (those with an estimate) over time, iterations 0 and `last`.
fn tracking_error(first: &SignalTable, last: usize, end: &SignalTable, what: &str) -> Panel {
    let t = first.column("t_s").unwrap_or_default().to_vec();
    let err = |tab: &SignalTable, a: &str| -> Option<Vec<f64>> {
        let r = tab.column(&format!("r.{a} [m]"))?;
        let z = tab.column(&format!("{what}.{a} [m]"))?;
        Some(r.iter().zip(z).map(|(r, z)| r - z).collect())
    };
    let axes: Vec<(String, Vec<f64>, Vec<f64>)> = first
        .group("zhat")
        .iter()
        .filter_map(|c| Some((c.name.to_uppercase(), err(first, c.name)?, err(end, c.name)?)))
        .collect();
    let (scale, unit) = prefixed(peak(axes.iter().flat_map(|(_, a, b)| a.iter().chain(b))), "m");
    let source = if what == "truth" { "truth" } else { "estimate" };
    let mut p = Panel::new(
        format!("tool error r − z ({source})"),
        "time (s)",
        format!("error ({unit})"),
    );
    for (i, (a, e0, en)) in axes.into_iter().enumerate() {
        let color = ilc_core::svg::PALETTE[i % ilc_core::svg::PALETTE.len()];
        let s = |v: Vec<f64>| v.into_iter().map(|x| x * scale).collect();
        p = p
            .line(Line::new(format!("{a}, k = 0"), t.clone(), s(e0)).color(color).dashed())
            .line(
                Line::new(format!("{a}, k = {last}"), t.clone(), s(en))
                    .color(color)
                    .width(1.8),
            );
    }
    p
}

fn mm(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| x * 1e3).collect()
}

/// `ẑ − z` per estimated channel that has a truth, iterations 0 and last.
fn estimation(label: &str, tables: &[(usize, &SignalTable)]) -> String {
    let title = format!("{label}: estimation error ẑ_k − z_k against the truth (Fig. 8)");
    let Some((_, first)) = tables.first() else {
        return Figure::new(title, 1, (900.0, 300.0), vec![Panel::default()]).to_svg();
    };
    let t = first.column("t_s").unwrap_or_default().to_vec();
    let ends = [tables.first(), tables.last()];
    let mut panels = Vec::new();
    for c in first.group("zhat") {
        let truth = format!("truth.{} [{}]", c.name, c.unit);
        if first.column(&truth).is_none() {
            continue;
        }
        let diffs: Vec<(usize, Vec<f64>)> = ends
            .iter()
            .flatten()
            .filter_map(|(k, tab)| {
                let z = tab.column(&format!("zhat.{} [{}]", c.name, c.unit))?;
                let truth = tab.column(&truth)?;
                Some((*k, z.iter().zip(truth).map(|(a, b)| a - b).collect()))
            })
            .collect();
        let (scale, unit) = prefixed(peak(diffs.iter().flat_map(|(_, v)| v.iter())), c.unit);
        let mut p = Panel::new(format!("channel {}", c.name), "time (s)", format!("ẑ − z ({unit})"));
        let last = diffs.last().map_or(0, |d| d.0);
        for (i, (k, d)) in diffs.iter().enumerate() {
            if i == 1 && *k == diffs[0].0 {
                continue;
            }
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
            p = p.line(
                Line::new(
                    format!("k = {k} (rms {:.1} {unit})", rms * scale),
                    t.clone(),
                    d.iter().map(|x| x * scale).collect(),
                )
                .color(if *k == last && i > 0 {
                    "#d62728".into()
                } else {
                    iteration_color(0, 1)
                }),
            );
        }
        panels.push(p);
    }
    if panels.is_empty() {
        // Case 1 estimates what it measures (the motor angles); hardware has no truth.
        panels.push(Panel::new(
            "no ground truth for the estimated channels in this run",
            "time (s)",
            "",
        ));
    }
    Figure::new(title, 1, (900.0, 300.0), panels).to_svg()
}

/// The plant's diagnostics per iteration: times (`*_ms`) in one panel, counts in another.
fn link(label: &str, recs: &[IterationRecord]) -> String {
    let keys: std::collections::BTreeSet<&String> = recs.iter().flat_map(|r| r.plant.keys()).collect();
    let k: Vec<f64> = recs.iter().map(|r| r.k as f64).collect();
    let series = |key: &str| {
        recs.iter()
            .map(|r| r.plant.get(key).copied().unwrap_or(f64::NAN))
            .collect()
    };
    let mut times = Panel::new("times per trial", "iteration k", "time (ms)").integer_x();
    let mut counts = Panel::new("counts per trial", "iteration k", "messages (-)").integer_x();
    let mut zero = Vec::new();
    for key in keys {
        let y: Vec<f64> = series(key);
        // A counter that stayed 0 gets no line of its own: one grey line stands for them all.
        if !key.ends_with("_ms") && y.iter().all(|v| *v == 0.0) {
            zero.push(key.as_str());
            continue;
        }
        let line = Line::new(key.clone(), k.clone(), y).markers();
        if key.ends_with("_ms") {
            times = times.line(line);
        } else {
            counts = counts.line(line);
        }
    }
    if !zero.is_empty() {
        let label = format!("{} more: 0 throughout", zero.len());
        counts = counts.line(Line::new(label, k.clone(), vec![0.0; k.len()]).color("#aaa"));
    }
    Figure::new(
        format!("{label}: plant link statistics"),
        2,
        (560.0, 380.0),
        vec![counts, times],
    )
    .to_svg()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_unwrapping_removes_only_full_turns() {
        let p = unwrap_deg([170.0, -175.0, -160.0, 175.0].into_iter());
        assert_eq!(p, vec![170.0, 185.0, 200.0, 175.0]);
    }

    #[test]
    fn the_chosen_iterations_start_at_zero_and_end_at_the_last() {
        let recs = |n: usize| -> Vec<IterationRecord> {
            (0..n)
                .map(|k| IterationRecord {
                    k,
                    ..IterationRecord::default()
                })
                .collect()
        };
        assert_eq!(chosen_iterations(&recs(0)), Vec::<usize>::new());
        assert_eq!(chosen_iterations(&recs(3)), vec![0, 1, 2]);
        assert_eq!(chosen_iterations(&recs(11)), vec![0, 1, 2, 4, 8, 10]);
        assert_eq!(chosen_iterations(&recs(9)), vec![0, 1, 2, 4, 8]);
    }

    #[test]
    fn units_get_a_readable_prefix() {
        assert_eq!(prefixed(3e-5, "m"), (1e6, "µm".into()));
        assert_eq!(prefixed(0.004, "rad"), (1e3, "mrad".into()));
        assert_eq!(prefixed(2.0, "m"), (1.0, "m".into()));
        assert_eq!(prefixed(1e-7, "m/s^2"), (1.0, "m/s^2".into()));
    }
}
