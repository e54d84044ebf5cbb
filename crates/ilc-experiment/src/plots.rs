//! The figures of a run (SVG), drawn from what a run leaves in its folder (`report.json`'s
//! iterations, `design.json`, `signals/`), and its printed table. The same for every robot:
//! channel names, units and rates all come from the files.

use crate::{Design, ExperimentError, RunOutcome};
use ilc_core::report::{Report, ReportError, SignalTable, TableChannel, table3};
use ilc_core::{IterationRecord, PerChannel, StopReason};
use ilc_plot::{Figure, Line, PALETTE, Panel, Scale, channel_label, iteration_color, iteration_width};
use std::path::{Path, PathBuf};

/// The figures a run's folder may hold (SVG; `ilc` renders PNG and PDF beside each on request):
/// - `error_reduction.svg`: eqs. 17/18 per channel over iterations, log axis (Figs. 9/14);
/// - `criterion.svg`: `|1 − L T|` against `|Q⁻¹|` on log axes (Fig. 12) and `|Q(1 − L T)|`
///   with the threshold (eq. 8);
/// - `bode.svg`: the identified design and validation models against the Welch estimate of the
///   validation trials, magnitude (dB), phase and coherence per channel;
/// - `error_time.svg`: the running RMS of `ε = r − ẑ` over the trial for chosen iterations, on
///   a log axis (the error falls by orders of magnitude), coloured light to dark by iteration;
/// - `input.svg`: `u_k(t)` of the same iterations;
/// - `xy_path.svg`: the tool path of iterations 0 and last against the reference, equal aspect,
///   start and direction marked (Figs. 6/10/13), and the tool error over time;
/// - `estimation.svg`: the estimate's error against the truth over time (Fig. 8), only for a
///   run that estimates a channel it has the truth of;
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

/// Writes the figures of a finished run into `out` as SVG; returns each file with its figure
/// (for PNG / PDF renderings beside it).
pub fn write_plots(run: &RunOutcome, out: &Path) -> Result<Vec<(PathBuf, Figure)>, ExperimentError> {
    plots_from(&run.report, &run.design, out)
}

/// What the robot calls each channel, by name ([`crate::Robot::channel_descriptions`]).
type Names = std::collections::BTreeMap<String, String>;

/// A channel's panel title: what the robot calls it and its symbol ("motor 1 (θm1)"), or
/// "channel θm1" when the robot gave no description.
fn channel_title(names: &Names, name: &str) -> String {
    let sym = channel_label(name);
    match names.get(name) {
        // "tool position X" names its symbol already.
        Some(d) if d.split_whitespace().any(|w| w == sym) => d.clone(),
        Some(d) => format!("{d} ({sym})"),
        None => format!("channel {sym}"),
    }
}

/// Writes [`figures`] into `out` as SVG (atomically, one file each): what `ilc report DIR`
/// re-renders. Each file with its figure.
pub fn plots_from(report: &Report, design: &Design, out: &Path) -> Result<Vec<(PathBuf, Figure)>, ExperimentError> {
    figures(report, design, out)?
        .into_iter()
        .map(|(name, fig)| {
            let p = out.join(name);
            ilc_core::folder::write_atomic(&p, fig.to_svg().as_bytes()).map_err(ReportError::from)?;
            Ok((p, fig))
        })
        .collect()
}

/// Every figure of [`PLOT_FILES`] that applies to the run, as (file name, figure), from the
/// report, the design and the signal files of the run folder `dir`.
pub fn figures(report: &Report, design: &Design, dir: &Path) -> Result<Vec<(&'static str, Figure)>, ExperimentError> {
    let mut cache = FigureCache::default();
    cache.read(report, dir)?;
    let mut out = cache.run_figures(report, &design.provenance.channel_labels);
    out.splice(1..1, design_figures(report, design));
    Ok(out)
}

/// Figures with their empty panels dropped, and without the figures left with none: a panel
/// saying "no data" is a placeholder, not a figure.
fn tidy(figures: Vec<(&'static str, Figure)>) -> Vec<(&'static str, Figure)> {
    figures
        .into_iter()
        .filter_map(|(name, mut f)| {
            f.panels.retain(Panel::has_data);
            (!f.panels.is_empty()).then_some((name, f))
        })
        .collect()
}

/// [`figures`] as SVG for a page redrawn after every iteration: the signal files read once each
/// and the design's figures drawn once (a run's design does not change).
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

    /// Reads the signal files of the chosen iterations not held yet, drops the others.
    fn read(&mut self, report: &Report, dir: &Path) -> Result<(), ExperimentError> {
        let chosen = chosen_iterations(&report.iterations);
        self.tables.retain(|k, _| chosen.contains(k));
        for &k in &chosen {
            if let std::collections::btree_map::Entry::Vacant(e) = self.tables.entry(k) {
                let p = dir.join("signals").join(ilc_core::report::signal_file(k));
                e.insert(SignalTable::read(&p)?);
            }
        }
        Ok(())
    }

    /// The figures drawn from the records and signals (not the design's).
    fn run_figures(&self, report: &Report, names: &Names) -> Vec<(&'static str, Figure)> {
        let recs = &report.iterations;
        let label = run_label(report);
        let tables: Vec<(usize, &SignalTable)> = self.tables.iter().map(|(k, t)| (*k, t)).collect();
        let mut out = vec![("error_reduction.svg", error_reduction(&label, recs))];
        out.extend([
            ("error_time.svg", error_time(&label, &tables, names)),
            (
                "input.svg",
                over_time(&label, &tables, names, "u", "the learned input u by iteration"),
            ),
            ("xy_path.svg", path(&label, &tables)),
        ]);
        if let Some(f) = estimation(&label, &tables, names) {
            out.push(("estimation.svg", f));
        }
        if recs.iter().any(|r| !r.plant.is_empty()) {
            out.push(("link.svg", link(&label, recs)));
        }
        tidy(out)
    }

    /// Per task axis, the tool error `r − z` of the first and the last iteration held (after
    /// [`FigureCache::figures`]: iterations 0 and last), against the truth where the run has
    /// one, else the estimate; and which of the two it is.
    pub fn tool_errors(&self) -> (Vec<ToolError>, &'static str) {
        let (Some((_, first)), Some((last, end))) = (self.tables.iter().next(), self.tables.iter().next_back()) else {
            return (Vec::new(), "truth");
        };
        let what = if task_axes(first, "truth").is_empty() {
            "zhat"
        } else {
            "truth"
        };
        let stats = |tab: &SignalTable, a: &str| -> Option<(f64, f64)> {
            let r = tab.column(&format!("r.{a} [m]"))?;
            let z = tab.column(&format!("{what}.{a} [m]"))?;
            let e: Vec<f64> = r.iter().zip(z).map(|(r, z)| r - z).collect();
            let rms = (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt();
            Some((rms, peak(e.iter())))
        };
        let errors = task_axes(first, what)
            .into_iter()
            .filter_map(|a| {
                let (rms0, peak0) = stats(first, a)?;
                let (rms, peak) = stats(end, a)?;
                Some(ToolError {
                    axis: a.to_owned(),
                    last_k: *last,
                    first: (rms0, peak0),
                    last: (rms, peak),
                })
            })
            .collect();
        (errors, if what == "truth" { "truth" } else { "estimate" })
    }

    /// The unit of each channel of `group` in the signals held (`u`: the learned input).
    pub fn units(&self, group: &str) -> std::collections::BTreeMap<String, String> {
        self.tables
            .values()
            .next()
            .map(|t| {
                t.group(group)
                    .into_iter()
                    .map(|c| (c.name.to_owned(), c.unit.to_owned()))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// [`figures`] as SVG, reusing what this cache read and drew before.
    pub fn figures(
        &mut self,
        report: &Report,
        design: &Design,
        dir: &Path,
    ) -> Result<Vec<(&'static str, String)>, ExperimentError> {
        self.read(report, dir)?;
        if self.design.is_empty() {
            self.design = design_figures(report, design)
                .into_iter()
                .map(|(n, f)| (n, f.to_svg()))
                .collect();
        }
        let mut out: Vec<(&'static str, String)> = self
            .run_figures(report, &design.provenance.channel_labels)
            .into_iter()
            .map(|(n, f)| (n, f.to_svg()))
            .collect();
        out.splice(1..1, self.design.iter().cloned());
        Ok(out)
    }
}

/// The tool error `r − z` on one task axis at iterations 0 and last (see
/// [`FigureCache::tool_errors`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolError {
    /// The task axis (`x`).
    pub axis: String,
    /// The last iteration.
    pub last_k: usize,
    /// (RMS, peak) at iteration 0, m.
    pub first: (f64, f64),
    /// (RMS, peak) at the last iteration, m.
    pub last: (f64, f64),
}

/// "robot · case": every title names both (two robots' case 2 figures side by side differ).
fn run_label(report: &Report) -> String {
    if report.robot.is_empty() {
        report.case.clone()
    } else {
        format!("{} · {}", report.robot, report.case)
    }
}

fn design_figures(report: &Report, design: &Design) -> Vec<(&'static str, Figure)> {
    let label = run_label(report);
    tidy(vec![
        ("criterion.svg", criterion(&label, design)),
        ("bode.svg", bode(&label, design, 1.0 / report.sample_time)),
    ])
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

fn error_reduction(label: &str, recs: &[IterationRecord]) -> Figure {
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
        panel = panel.line(Line::new(format!("tool {} (eq. 18)", channel_label(a)), k.clone(), y).markers());
    }
    for c in 0..recs.first().map_or(0, |r| r.motor_error_percent.len()) {
        let y = recs.iter().map(|r| r.motor_error_percent[c]).collect();
        panel = panel.line(
            Line::new(format!("motor {} (eq. 17)", c + 1), k.clone(), y)
                .dashed()
                .markers(),
        );
    }
    Figure::new(format!("{label}: error reduction"), 1, (800.0, 420.0), vec![panel])
}

fn criterion(label: &str, design: &Design) -> Figure {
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
        let color = PALETTE[i % PALETTE.len()];
        let name = channel_label(name);
        fig12 = fig12.line(
            Line::new(
                format!("|1 − L T| {name}"),
                c.freq_hz.clone(),
                c.magnitude_without_q.clone(),
            )
            .color(color),
        );
        eq8 = eq8.line(Line::new(name, c.freq_hz.clone(), c.magnitude.clone()).color(color));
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
}

fn bode(label: &str, design: &Design, fs_hz: f64) -> Figure {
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
        // Up to 90 % of the Nyquist frequency: above it the anti-aliasing of the measurement
        // and the excitation's last spectral null leave the Welch estimate to noise, and its
        // coherence falls off a cliff that reads as a property of the robot.
        let keep = f.iter().take_while(|v| **v <= 0.9 * fs_hz / 2.0).count();
        let f: Vec<f64> = f[..keep].to_vec();
        let Some(model) = id.models.get(i).map(|m| m.frequency_response(&f, fs_hz)) else {
            continue;
        };
        let validation = id.validation.get(i).map(|v| v.frequency_response(&f, fs_hz));
        let sym = channel_title(&design.provenance.channel_labels, ch);
        let title = match id.fit_percent.get(i) {
            Some(fit) => format!("{sym}: magnitude (design model fit {fit:.1} %)"),
            None => format!("{sym}: magnitude (the model given, not identified)"),
        };
        // One legend for the figure (`with_legend` below): the panels' lines carry no labels.
        let mut mag = Panel::new(title, "frequency (Hz)", "|T| (dB)").scales(Scale::Log, Scale::Linear);
        let mut phase = Panel::new(format!("{sym}: phase"), "frequency (Hz)", "∠T (deg)")
            .scales(Scale::Log, Scale::Linear)
            .degrees_y();
        if let Some(m) = measured {
            mag = mag.line(
                Line::new("", f.clone(), m.response[..keep].iter().map(db).collect())
                    .color("#999")
                    .width(2.5),
            );
            phase = phase.line(
                Line::new("", f.clone(), unwrap_deg(m.response[..keep].iter().map(deg)))
                    .color("#999")
                    .width(2.5),
            );
        }
        mag = mag.line(Line::new("", f.clone(), model.iter().map(db).collect()).color("#1f77b4"));
        phase = phase.line(Line::new("", f.clone(), unwrap_deg(model.iter().map(deg))).color("#1f77b4"));
        let mut model_db: Vec<f64> = model.iter().map(db).collect();
        if let Some(v) = validation {
            let v_db: Vec<f64> = v.iter().map(db).collect();
            model_db.extend(&v_db);
            mag = mag.line(Line::new("", f.clone(), v_db).color("#d62728").dashed());
            phase = phase.line(
                Line::new("", f.clone(), unwrap_deg(v.iter().map(deg)))
                    .color("#d62728")
                    .dashed(),
            );
        }
        // The models set the range: a Welch bin near the Nyquist frequency can fall to -300 dB.
        let (lo, hi) = model_db
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        if lo.is_finite() {
            mag = mag.y_range(lo - 15.0, hi + 10.0);
        }
        mags.push(mag);
        phases.push(phase);
        if let Some(m) = measured {
            cohs.push(
                Panel::new(
                    format!("{sym}: coherence of the validation trials"),
                    "frequency (Hz)",
                    "coherence (-)",
                )
                .scales(Scale::Log, Scale::Linear)
                .y_range(0.0, 1.05)
                .line(Line::new("", f.clone(), m.coherence[..keep].to_vec()).color("#444")),
            );
        }
    }
    let measured = !id.measured.is_empty();
    panels.extend(mags);
    panels.extend(phases);
    panels.extend(cohs);
    let mut legend = Vec::new();
    if measured {
        legend.push(
            Line::new("Welch estimate (validation trials)", vec![], vec![])
                .color("#999")
                .width(2.5),
        );
    }
    legend.push(Line::new("design model", vec![], vec![]).color("#1f77b4"));
    if !id.validation.is_empty() {
        legend.push(Line::new("validation model", vec![], vec![]).color("#d62728").dashed());
    }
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
    .with_legend(legend)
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

/// The channels of `group` in the first table, each with its series per chosen iteration.
type Series<'a> = Vec<(TableChannel<'a>, Vec<(usize, &'a [f64])>)>;

fn series<'a>(tables: &[(usize, &'a SignalTable)], group: &str) -> Series<'a> {
    let Some((_, first)) = tables.first() else {
        return Vec::new();
    };
    first
        .group(group)
        .into_iter()
        .map(|c| {
            let s = tables
                .iter()
                .filter_map(|(k, tab)| {
                    let ch = tab.group(group).into_iter().find(|x| x.name == c.name)?;
                    Some((*k, ch.values))
                })
                .collect();
            (c, s)
        })
        .collect()
}

/// One prefix per unit for the whole figure (µm in one panel and mm in the next misleads).
fn prefixes(series: &Series<'_>) -> std::collections::BTreeMap<String, (f64, String)> {
    let mut peaks: std::collections::BTreeMap<String, f64> = Default::default();
    for (c, s) in series {
        let p = peak(s.iter().flat_map(|(_, v)| v.iter()));
        let e = peaks.entry(c.unit.to_owned()).or_insert(0.0);
        *e = e.max(p);
    }
    peaks.into_iter().map(|(u, p)| (u.clone(), prefixed(p, &u))).collect()
}

/// The time axis of the first table held, s.
fn time_axis(tables: &[(usize, &SignalTable)]) -> Vec<f64> {
    tables
        .first()
        .and_then(|(_, f)| f.column("t_s"))
        .unwrap_or_default()
        .to_vec()
}

/// A panel per channel of `group`, the chosen iterations overlaid light to dark, each series
/// drawn as `f` makes it (in the figure's unit prefix); `y_label(symbol, unit)`; the legend in
/// the first panel only (the colours are the same in each).
fn iteration_panels(
    tables: &[(usize, &SignalTable)],
    names: &Names,
    group: &str,
    y_label: impl Fn(&str, &str) -> String,
    y_scale: Scale,
    f: impl Fn(&[f64]) -> Vec<f64>,
) -> Vec<Panel> {
    let t = time_axis(tables);
    let series = series(tables, group);
    let units = prefixes(&series);
    series
        .iter()
        .enumerate()
        .map(|(i, (c, s))| {
            let (scale, unit) = units[c.unit].clone();
            let sym = channel_label(c.name);
            let mut p = Panel::new(channel_title(names, c.name), "time (s)", y_label(&sym, &unit))
                .scales(Scale::Linear, y_scale);
            let count = s.len();
            for (rank, (k, v)) in s.iter().enumerate() {
                let name = if i == 0 { format!("k = {k}") } else { String::new() };
                let y = f(v).into_iter().map(|x| x * scale).collect();
                p = p.line(
                    Line::new(name, t.clone(), y)
                        .color(iteration_color(rank, count))
                        .width(iteration_width(rank, count)),
                );
            }
            p
        })
        .collect()
}

/// `group` over the trial for the chosen iterations, a panel per channel.
fn over_time(label: &str, tables: &[(usize, &SignalTable)], names: &Names, group: &str, what: &str) -> Figure {
    let panels = iteration_panels(
        tables,
        names,
        group,
        |sym, unit| format!("{sym} ({unit})"),
        Scale::Linear,
        <[f64]>::to_vec,
    );
    Figure::new(format!("{label}: {what}"), 1, (900.0, 300.0), panels)
}

/// The running RMS of `v` over `w` samples (centred; shorter at the ends).
fn running_rms(v: &[f64], w: usize) -> Vec<f64> {
    let half = w / 2;
    let mut prefix = Vec::with_capacity(v.len() + 1);
    prefix.push(0.0);
    for x in v {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + if x.is_finite() { x * x } else { 0.0 });
    }
    (0..v.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(v.len()));
            ((prefix[b] - prefix[a]) / (b - a) as f64).sqrt()
        })
        .collect()
}

/// `ε = r − ẑ` per channel over the trial as a running RMS on a log axis: from the second
/// iteration on, a linear axis draws every curve on zero.
fn error_time(label: &str, tables: &[(usize, &SignalTable)], names: &Names) -> Figure {
    let t = time_axis(tables);
    let dt = if t.len() > 1 { t[1] - t[0] } else { 1.0 };
    // 1 % of the trial, at least 5 samples: fast enough to follow a corner of the path.
    let w = (t.len() / 100).max(5) | 1;
    let panels = iteration_panels(
        tables,
        names,
        "eps",
        |sym, unit| format!("RMS of ε {sym} ({unit})"),
        Scale::Log,
        |v| running_rms(v, w),
    );
    Figure::new(
        format!(
            "{label}: tracking error ε = r − ẑ (what ILC learns from), RMS over {:.0} ms",
            w as f64 * dt * 1e3
        ),
        1,
        (900.0, 300.0),
        panels,
    )
}

/// The task axes a path figure can draw: those of the reference `r` in metres that `what`
/// (the truth or the estimate) also has.
fn task_axes<'a>(tab: &'a SignalTable, what: &str) -> Vec<&'a str> {
    tab.group("r")
        .into_iter()
        .filter(|c| c.unit == "m" && tab.column(&format!("{what}.{} [m]", c.name)).is_some())
        .map(|c| c.name)
        .collect()
}

/// The tool path of iterations 0 and last against the reference: in the XY plane where the
/// run has both (equal aspect, start and direction marked), else each task axis over time.
/// The truth where the run has one (a simulation), else the estimate (hardware, the file
/// workflow).
fn path(label: &str, tables: &[(usize, &SignalTable)]) -> Figure {
    let (Some((_, first)), Some((last, end))) = (tables.first(), tables.last()) else {
        return Figure::new(format!("{label}: tool path"), 1, (700.0, 520.0), vec![]);
    };
    let what = if task_axes(first, "truth").is_empty() {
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
    // The reference wide and grey underneath: seen where a path covers it, solid because a
    // dash pattern on a path run twice fills in.
    let reference = |x: Vec<f64>, y: Vec<f64>| Line::new("reference r", x, y).color("#9a9a9a").width(3.5);
    let first_color = iteration_color(0, 2);
    let last_color = iteration_color(1, 2);
    if let (Some(r), Some(p0), Some(pn)) = (xy(first, "r"), xy(first, what), xy(end, what)) {
        let panel = Panel::new("XY plane", "X (mm)", "Y (mm)")
            .line(reference(r.0, r.1).start())
            .line(Line::new(format!("{name}, k = 0"), p0.0, p0.1).color(first_color))
            .line(
                Line::new(format!("{name}, k = {last}"), pn.0, pn.1)
                    .color(last_color)
                    .width(1.6),
            )
            .equal_aspect();
        // On a path much longer than its error the two paths coincide: the error beside it.
        let error = tracking_error(first, *last, end, what);
        return Figure::new(format!("{label}: tool path"), 2, (560.0, 520.0), vec![panel, error]);
    }
    // No XY pair: each task axis over time.
    let t = first.column("t_s").unwrap_or_default().to_vec();
    let panels = task_axes(first, what)
        .into_iter()
        .filter_map(|a| {
            let r = find(first, "r", a)?;
            let p0 = find(first, what, a)?;
            let pn = find(end, what, a)?;
            let sym = channel_label(a);
            Some(
                Panel::new(format!("axis {sym}"), "time (s)", format!("{sym} (mm)"))
                    .line(reference(t.clone(), r))
                    .line(Line::new(format!("{name}, k = 0"), t.clone(), p0).color(first_color.clone()))
                    .line(Line::new(format!("{name}, k = {last}"), t.clone(), pn).color(last_color.clone())),
            )
        })
        .collect::<Vec<_>>();
    Figure::new(format!("{label}: tool path"), 1, (900.0, 300.0), panels)
}

/// `r − z` per task axis over time, iterations 0 and `last`.
fn tracking_error(first: &SignalTable, last: usize, end: &SignalTable, what: &str) -> Panel {
    let t = first.column("t_s").unwrap_or_default().to_vec();
    let err = |tab: &SignalTable, a: &str| -> Option<Vec<f64>> {
        let r = tab.column(&format!("r.{a} [m]"))?;
        let z = tab.column(&format!("{what}.{a} [m]"))?;
        Some(r.iter().zip(z).map(|(r, z)| r - z).collect())
    };
    let axes: Vec<(String, Vec<f64>, Vec<f64>)> = task_axes(first, what)
        .into_iter()
        .filter_map(|a| Some((channel_label(a), err(first, a)?, err(end, a)?)))
        .collect();
    let (scale, unit) = prefixed(peak(axes.iter().flat_map(|(_, a, b)| a.iter().chain(b))), "m");
    let source = if what == "truth" { "truth" } else { "estimate" };
    let mut p = Panel::new(
        format!("tool error r − z ({source})"),
        "time (s)",
        format!("error ({unit})"),
    );
    for (i, (a, e0, en)) in axes.into_iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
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

/// `ẑ − z` per estimated channel that has a truth, iterations 0 and last; None where no
/// estimated channel has one (case 1 estimates the motor angles it measures; hardware has no
/// truth): no figure rather than an empty one.
fn estimation(label: &str, tables: &[(usize, &SignalTable)], names: &Names) -> Option<Figure> {
    let (_, first) = tables.first()?;
    let t = first.column("t_s").unwrap_or_default().to_vec();
    let ends = [tables.first(), tables.last()];
    let mut diffs_by_channel = Vec::new();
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
        diffs_by_channel.push((c, diffs));
    }
    // One unit for the figure, and one range: the paper's Fig. 8 stacks X and Y on ±0.4 mm.
    let top = peak(
        diffs_by_channel
            .iter()
            .flat_map(|(_, d)| d.iter().flat_map(|(_, v)| v.iter())),
    );
    let unit = diffs_by_channel.first().map_or("m", |(c, _)| c.unit);
    let (scale, unit) = prefixed(top, unit);
    let mut panels = Vec::new();
    for (c, diffs) in &diffs_by_channel {
        let sym = channel_label(c.name);
        let mut p = Panel::new(
            channel_title(names, c.name),
            "time (s)",
            format!("ẑ − z, {sym} ({unit})"),
        )
        .y_range(-1.1 * top * scale, 1.1 * top * scale);
        let count = if diffs.len() == 2 && diffs[0].0 == diffs[1].0 {
            1
        } else {
            diffs.len()
        };
        for (rank, (k, d)) in diffs.iter().take(count).enumerate() {
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
            p = p.line(
                Line::new(
                    format!("k = {k} (RMS {:.1} {unit})", rms * scale),
                    t.clone(),
                    d.iter().map(|x| x * scale).collect(),
                )
                .color(iteration_color(rank, count))
                .width(iteration_width(rank, count)),
            );
        }
        panels.push(p);
    }
    if panels.is_empty() {
        return None;
    }
    Some(Figure::new(
        format!("{label}: estimation error ẑ − z against the truth (Fig. 8)"),
        1,
        (900.0, 300.0),
        panels,
    ))
}

/// The plant's diagnostics per iteration: times (`*_ms`) in one panel, counts in another.
fn link(label: &str, recs: &[IterationRecord]) -> Figure {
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
    let panels: Vec<Panel> = [counts, times].into_iter().filter(Panel::has_data).collect();
    Figure::new(format!("{label}: plant link statistics"), 2, (560.0, 380.0), panels)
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
    fn the_running_rms_is_exact_on_constant_alternating_and_spike_signals() {
        assert_eq!(running_rms(&[2.0; 9], 3), vec![2.0; 9]);
        let alt: Vec<f64> = (0..10).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        assert!(running_rms(&alt, 5).iter().all(|v| (v - 1.0).abs() < 1e-15));
        // A spike spreads over its window only: energy 9 over 3 samples around it.
        let mut spike = vec![0.0; 7];
        spike[3] = 3.0;
        let r = running_rms(&spike, 3);
        assert!((r[3] - 3f64.sqrt()).abs() < 1e-12 && (r[2] - r[4]).abs() < 1e-15);
        assert_eq!((r[1], r[5]), (0.0, 0.0));
        // NaN samples count as zero energy rather than blank the whole window.
        assert!(running_rms(&[f64::NAN, 1.0, 1.0], 3).iter().all(|v| v.is_finite()));
    }

    #[test]
    fn units_get_a_readable_prefix() {
        assert_eq!(prefixed(3e-5, "m"), (1e6, "µm".into()));
        assert_eq!(prefixed(0.004, "rad"), (1e3, "mrad".into()));
        assert_eq!(prefixed(2.0, "m"), (1.0, "m".into()));
        assert_eq!(prefixed(1e-7, "m/s^2"), (1.0, "m/s^2".into()));
    }
}
