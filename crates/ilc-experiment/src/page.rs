//! `report.html`: one self-contained page per run (inline SVG figures, inline CSS, no script,
//! no network), so it opens from a USB stick; and `index.html` over a folder of runs.
//!
//! The page is a function of the folder's state only (the records, the design, the signals,
//! the provenance): no clock, no host name. A run interrupted and resumed therefore ends with
//! the same page as an uninterrupted one.

use crate::plots::FigureCache;
use crate::{Design, ExperimentError};
use ilc_core::report::{Report, ReportError, RunLabels, Stability, table3};
use ilc_core::{
    Checkpoint, IterationRecord, IterationView, Observer, ObserverError, PerChannel, Problem, RunStart, StopReason,
};
use ilc_plot::escape as esc;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The page of a run, in its folder.
pub const PAGE_FILE: &str = "report.html";
/// The page over a folder of runs.
pub const INDEX_FILE: &str = "index.html";

/// Where a run came from: what its page shows so that it can be run again.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The command that started it (as it would start it afresh: without `--resume`).
    pub command: Option<String>,
    /// The files it read, as (path, text): the experiment file, a robot configuration.
    pub files: Vec<(String, String)>,
    /// What defines the run, key by key (the checkpoint's identity: seed, robot digest, law…).
    pub identity: BTreeMap<String, String>,
    /// The robot's published result for this case, per tool axis, % (the paper's Table 3 row
    /// for the Gantry-Tau), with where it is from.
    pub published_table3: Option<(String, PerChannel)>,
    /// What each channel is, by name ([`crate::Robot::channel_descriptions`]), for figure titles.
    #[serde(default)]
    pub channel_labels: BTreeMap<String, String>,
}

/// A run still under way: the last iteration finished and the last planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InProgress {
    /// Iterations finished (the last finished k + 1).
    pub done: usize,
    /// The last iteration planned.
    pub last_k: usize,
}

const STYLE: &str = "body{font-family:system-ui,'DejaVu Sans',sans-serif;margin:0 auto;max-width:1240px;padding:0 16px 40px;color:#222}\
h1{font-size:24px;margin:18px 0 4px}h2{font-size:19px;margin:28px 0 8px;border-bottom:1px solid #ccc}\
.status{font-size:15px;margin:0 0 10px}.ok{color:#17692c}.bad{color:#a31515}.run{color:#8a5a00}\
nav a{margin-right:14px}table{border-collapse:collapse;margin:6px 0;font-size:13px}\
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f3f3f3}td.l,th.l{text-align:left}\
figure{margin:12px 0}figure svg{max-width:100%;height:auto;border:1px solid #eee}figcaption{font-size:13px;color:#555}\
pre{background:#f6f6f6;padding:8px;overflow-x:auto;font-size:12px}\
table{display:block;overflow-x:auto;max-width:100%}figure{overflow-x:auto}\
@media (max-width:700px){figure svg{max-width:none;width:680px}}\
.headline td,.headline th{font-size:14px}details{margin:6px 0}summary{cursor:pointer}";

/// The HTML of the page of the run in `dir` (figures from [`crate::plots::figures`]).
pub fn render(
    report: &Report,
    design: &Design,
    dir: &Path,
    progress: Option<InProgress>,
) -> Result<String, ExperimentError> {
    render_with(&mut FigureCache::default(), report, design, dir, progress)
}

/// [`render`] reusing what `cache` read and drew for an earlier page of the same run.
pub fn render_with(
    cache: &mut FigureCache,
    report: &Report,
    design: &Design,
    dir: &Path,
    progress: Option<InProgress>,
) -> Result<String, ExperimentError> {
    let figs = cache.figures(report, design, dir)?;
    let mut h = String::with_capacity(1 << 20);
    let title = format!("{} on {}", report.case, report.robot);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
    );
    if progress.is_some() {
        // Reloads itself while the run goes on; a finished page does not.
        h.push_str("<meta http-equiv=\"refresh\" content=\"10\">\n");
    }
    let _ = writeln!(h, "<title>{}</title><style>{STYLE}</style></head><body>", esc(&title));
    let _ = writeln!(h, "<h1>{}</h1>", esc(&title));
    let n = report.iterations.len();
    let (class, status) = match progress {
        Some(p) => (
            "run",
            format!(
                "running: {} of {} iterations done (this page reloads every 10 s)",
                p.done,
                p.last_k + 1
            ),
        ),
        None => match report.stop {
            StopReason::Diverged => (
                "bad",
                format!("diverged after {n} iterations; best k = {}", report.best_k),
            ),
            StopReason::AwaitingTrial => ("run", format!("{n} iterations; waiting for the next trial")),
            s => (
                "ok",
                format!(
                    "{s}: iterations 0–{} ({n} trials); best k = {}",
                    n.saturating_sub(1),
                    report.best_k
                ),
            ),
        },
    };
    let _ = writeln!(h, "<p class=\"status {class}\">{}</p>", esc(&status));
    h.push_str("<nav><a href=\"#summary\">summary</a><a href=\"#design\">identification and design</a><a href=\"#learning\">learning</a><a href=\"#estimation\">estimation</a><a href=\"#iterations\">iterations</a><a href=\"#source\">source</a></nav>\n");

    headline(&mut h, report, cache);
    summary(&mut h, report, design);
    let fig = |h: &mut String, name: &str, caption: &str| {
        if let Some((_, svg)) = figs.iter().find(|(n, _)| *n == name) {
            // The renderings beside the SVG that the folder holds (`--figures`).
            let links: Vec<String> = ["svg", "png", "pdf"]
                .iter()
                .map(|e| name.replace(".svg", &format!(".{e}")))
                .filter(|f| f.ends_with(".svg") || dir.join(f).is_file())
                .map(|f| format!("<a href=\"{f}\">{f}</a>"))
                .collect();
            let _ = writeln!(
                h,
                "<figure id=\"fig-{}\">{svg}<figcaption>{} ({})</figcaption></figure>",
                name.trim_end_matches(".svg"),
                esc(caption),
                links.join(", ")
            );
        }
    };
    h.push_str("<h2 id=\"design\">Identification and design</h2>\n");
    design_section(&mut h, design);
    fig(
        &mut h,
        "bode.svg",
        "The identified map T from the ILC input to the controlled variable (through the estimator): design model, independent validation model and the Welch estimate of the validation trials, with their coherence.",
    );
    fig(
        &mut h,
        "criterion.svg",
        "The convergence criterion: |1 − L T| against |Q⁻¹| (the paper's Fig. 12) and |Q(1 − L T)| against the threshold (eq. 8), on the validation data.",
    );
    h.push_str("<h2 id=\"learning\">Learning</h2>\n");
    fig(
        &mut h,
        "error_reduction.svg",
        "The 2-norm of the error per iteration in % of iteration 0: tool (eq. 18, from the truth or the tool sensor) and motor (eq. 17).",
    );
    fig(
        &mut h,
        "error_time.svg",
        "The error the law learns from, ε_k = r − ẑ_k, of chosen iterations over the trial (dark: early, light: late).",
    );
    fig(&mut h, "input.svg", "The learned input u_k of the same iterations.");
    fig(
        &mut h,
        "xy_path.svg",
        "The tool path of iterations 0 and last against the reference.",
    );
    h.push_str("<h2 id=\"estimation\">Estimation</h2>\n");
    fig(
        &mut h,
        "estimation.svg",
        "The estimate's error against the truth over the trial (the paper's Fig. 8), iterations 0 and last.",
    );
    if figs.iter().any(|(n, _)| *n == "link.svg") {
        h.push_str("<h2 id=\"diagnostics\">Plant diagnostics</h2>\n");
        fig(
            &mut h,
            "link.svg",
            "What the plant reported per trial (an EGM link: messages lost and late, the period's and the reply's 99th percentiles).",
        );
    }
    iterations_table(&mut h, &report.iterations, &cache.units("u"));
    source(&mut h, design, dir);
    h.push_str("</body></html>\n");
    Ok(h)
}

/// What a reader looks for first: the tool error in µm at the start and the end, beside the
/// estimator's own error at the end (learning cannot see below it).
fn headline(h: &mut String, report: &Report, cache: &FigureCache) {
    let (mut errors, source) = cache.tool_errors();
    // The axes eq. 18 reports: those the run learns (a Z the run does not learn is not its result).
    if let Some(first) = report.iterations.first() {
        errors.retain(|e| first.tool_error_percent.contains_key(&e.axis));
    }
    if errors.is_empty() {
        return;
    }
    let last = report.iterations.last();
    let _ = write!(
        h,
        "<table class=\"headline\"><tr><th class=\"l\">tool error r − z ({source})</th><th>k = 0 RMS (µm)</th><th>k = 0 peak (µm)</th><th>k = {k} RMS (µm)</th><th>k = {k} peak (µm)</th><th>estimation error at k = {k}, RMS (µm)</th></tr>",
        k = errors[0].last_k
    );
    let mut floor = Vec::new();
    for e in &errors {
        let est = last
            .and_then(|r| r.estimate_error_rms.get(&e.axis))
            .copied()
            .unwrap_or(f64::NAN);
        let um = |v: f64| {
            if v.is_finite() {
                format!("{:.1}", v * 1e6)
            } else {
                "–".into()
            }
        };
        let _ = write!(
            h,
            "<tr><th class=\"l\">{}</th><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&e.axis.to_uppercase()),
            um(e.first.0),
            um(e.first.1),
            um(e.last.0),
            um(e.last.1),
            um(est)
        );
        // Within 1.5× of what the estimate gets wrong: the rest is invisible to the learning.
        if est.is_finite() && e.last.0 <= 1.5 * est {
            floor.push(e.axis.to_uppercase());
        }
    }
    h.push_str("</table>\n");
    if !floor.is_empty() {
        let _ = writeln!(
            h,
            "<p>{}: the final tool error is within 1.5× of the estimation error — learning has reached the estimator's floor; a better estimate, not more iterations, would lower it.</p>",
            esc(&floor.join(", "))
        );
    }
}

fn summary(h: &mut String, report: &Report, design: &Design) {
    h.push_str("<h2 id=\"summary\">Summary</h2>\n<table>");
    let rows = [
        ("robot", report.robot.clone()),
        ("case", report.case.clone()),
        ("estimator", report.estimator.clone()),
        ("learning law", report.learning.clone()),
        ("seed", report.seed.to_string()),
        (
            "trial",
            format!(
                "{} samples × {} ms = {:.2} s",
                report.samples,
                report.sample_time * 1e3,
                report.samples as f64 * report.sample_time
            ),
        ),
        ("stop", report.stop.to_string()),
        ("best iteration", report.best_k.to_string()),
        ("ilc version", env!("CARGO_PKG_VERSION").to_owned()),
    ];
    for (k, v) in rows {
        let _ = write!(h, "<tr><th class=\"l\">{k}</th><td class=\"l\">{}</td></tr>", esc(&v));
    }
    h.push_str("</table>\n");
    let t3 = &report.table3;
    if !t3.is_empty() {
        h.push_str("<p>Table 3: the mean of eq. 18 over iterations 5–10, % of iteration 0.</p><table><tr><th class=\"l\"></th>");
        for a in t3.keys() {
            let _ = write!(h, "<th>{}</th>", esc(&a.to_uppercase()));
        }
        h.push_str("</tr><tr><th class=\"l\">this run</th>");
        for v in t3.values() {
            let _ = write!(h, "<td>{}</td>", pct(*v));
        }
        h.push_str("</tr>");
        if let Some((from, row)) = &design.provenance.published_table3 {
            let _ = write!(h, "<tr><th class=\"l\">{}</th>", esc(from));
            for a in t3.keys() {
                let _ = write!(h, "<td>{}</td>", row.get(a).map_or("–".into(), |v| pct(*v)));
            }
            h.push_str("</tr>");
        }
        h.push_str("</table>\n");
        if report.iterations.len() < 11 {
            h.push_str("<p>Fewer than 11 iterations: the mean is over the iterations from 5 that ran.</p>\n");
        }
    }
    for note in missing_notes(report) {
        let _ = writeln!(h, "<p class=\"bad\">{}</p>", esc(&note));
    }
}

/// Why a percentage reads "–": the baseline it is a percentage of (iteration 0's error
/// norm) is not a positive number, or the iteration's own norm is not finite.
fn missing_notes(report: &Report) -> Vec<String> {
    let Some(first) = report.iterations.first() else {
        return Vec::new();
    };
    let mut notes = Vec::new();
    for (what, base) in [
        ("tool error (eq. 18)", &first.tool_error_norm),
        ("control error", &first.control_error_norm),
    ] {
        for (ch, v) in base {
            if !v.is_finite() {
                notes.push(format!(
                    "– {what} of {ch}: not computable in % of iteration 0, whose {what} norm is {v} (a NaN or infinite sample in its signals)"
                ));
            } else if *v == 0.0 {
                notes.push(format!(
                    "– {what} of {ch}: not computable in % of iteration 0, whose {what} is zero"
                ));
            }
        }
    }
    for r in &report.iterations[1..] {
        for (ch, v) in &r.tool_error_norm {
            if !v.is_finite() && first.tool_error_norm.get(ch).is_some_and(|b| b.is_finite()) {
                notes.push(format!(
                    "– tool error (eq. 18) of {ch} at k = {}: its norm is {v} (a NaN or infinite sample in the truth)",
                    r.k
                ));
            }
        }
    }
    notes
}

fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1} %")
    } else {
        "–".into()
    }
}

fn design_section(h: &mut String, design: &Design) {
    let id = &design.identified;
    h.push_str("<table><tr><th class=\"l\">channel</th><th>order</th><th>delay (samples)</th><th>cross-validated fit</th><th>max |Q(1 − L T)|</th></tr>");
    for (i, ch) in id.channels.iter().enumerate() {
        let m = &id.models[i];
        let c = design.criteria.iter().find(|(n, _)| n == ch).map(|(_, c)| c);
        let max = c.map_or(f64::NAN, |c| c.magnitude.iter().copied().fold(0.0, f64::max));
        let fit = id
            .fit_percent
            .get(i)
            .map_or("– (given, not identified)".into(), |f| pct(*f));
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{fit}</td><td>{max:.3}</td></tr>",
            esc(ch),
            m.a().len() - 1,
            -m.shift(),
        );
    }
    h.push_str("</table>\n");
    if !id.validation_note.is_empty() {
        h.push_str("<ul class=\"notes\">");
        for (ch, note) in id.channels.iter().zip(&id.validation_note) {
            let _ = write!(h, "<li>{}: validation model: {}</li>", esc(ch), esc(note));
        }
        h.push_str("</ul>\n");
    }
    let s: &Stability = &design.stability;
    let _ = writeln!(
        h,
        "<p>eq. 8 on independent data: max |Q(1 − L T)| = {:.3} at {:.1} Hz, threshold {}: <b class=\"{}\">{}</b>. Q: {}.</p>",
        s.max_magnitude,
        s.argmax_hz,
        s.threshold,
        if s.satisfied { "ok" } else { "bad" },
        if s.satisfied { "passes" } else { "fails" },
        design
            .q_cutoff_hz
            .map_or("none".into(), |f| format!("zero-phase Butterworth, cutoff {f} Hz"))
    );
    lifted_section(h, &design.lifted);
}

/// The finite-trial check beside eq. 8: eq. 8 is for infinitely long trials, this one for the
/// trial that ran (on the validation models).
fn lifted_section(h: &mut String, lifted: &crate::LiftedSummary) {
    use crate::LiftedSummary as L;
    match lifted {
        L::NotRecorded => {}
        L::ByConstruction => {
            h.push_str("<p>Finite-trial check: norm-optimal ILC is monotone on its model by construction.</p>\n");
        }
        L::Failed(why) => {
            let _ = writeln!(h, "<p class=\"bad\">Finite-trial check: not computed: {}</p>", esc(why));
        }
        L::Checked { samples, channels } => {
            let _ = write!(
                h,
                "<p>Finite-trial check over the {samples} samples of the trial, on the validation models (lifted Q(I − L T)):</p><table><tr><th class=\"l\">channel</th><th>‖Q(I − L T)‖₂ (-)</th><th>upper bound (-)</th><th class=\"l\">2-norm</th><th>ρ(Q(I − L T)) (-)</th><th class=\"l\">in the end</th></tr>"
            );
            for c in channels {
                let _ = write!(
                    h,
                    "<tr><td class=\"l\">{}</td><td>{:.4}</td><td>{:.4}</td><td class=\"l {}\">{}</td><td>{:.4}</td><td class=\"l {}\">{}</td></tr>",
                    esc(&c.channel),
                    c.norm,
                    c.norm_upper,
                    if c.monotone() { "ok" } else { "" },
                    esc(c.norm_verdict()),
                    c.radius,
                    if c.radius < 1.0 { "ok" } else { "bad" },
                    esc(&c.radius_verdict())
                );
            }
            h.push_str("</table>\n");
        }
    }
}

fn iterations_table(h: &mut String, recs: &[IterationRecord], input_units: &BTreeMap<String, String>) {
    h.push_str("<h2 id=\"iterations\">Iterations</h2>\n");
    let Some(first) = recs.first() else {
        h.push_str("<p>No iteration has finished yet.</p>\n");
        return;
    };
    let axes: Vec<&String> = first.tool_error_percent.keys().collect();
    let inputs: Vec<&String> = first.input_rms.keys().collect();
    let plant: std::collections::BTreeSet<&String> = recs.iter().flat_map(|r| r.plant.keys()).collect();
    h.push_str("<table><tr><th>k (-)</th>");
    for c in 0..first.motor_error_percent.len() {
        let _ = write!(h, "<th>motor {} (%)</th>", c + 1);
    }
    for a in &axes {
        let _ = write!(h, "<th>tool {} (%)</th>", esc(&a.to_uppercase()));
    }
    for a in &axes {
        let _ = write!(h, "<th>est. error {} RMS (µm)</th>", esc(&a.to_uppercase()));
    }
    for c in &inputs {
        let unit = input_units.get(c.as_str()).map_or("SI", String::as_str);
        let _ = write!(h, "<th>u {} RMS ({})</th>", esc(c), esc(unit));
    }
    h.push_str("<th>limited samples (-)</th>");
    for k in &plant {
        let unit = if k.ends_with("_ms") { "ms" } else { "-" };
        let _ = write!(h, "<th>{} ({unit})</th>", esc(k));
    }
    h.push_str("</tr>\n");
    let num = |v: Option<&f64>, scale: f64, digits: usize| match v {
        Some(v) if v.is_finite() => format!("{:.*}", digits, v * scale),
        _ => "–".into(),
    };
    for r in recs {
        let _ = write!(h, "<tr><td>{}</td>", r.k);
        for m in &r.motor_error_percent {
            let _ = write!(h, "<td>{}</td>", num(Some(m), 1.0, 2));
        }
        for a in &axes {
            let _ = write!(h, "<td>{}</td>", num(r.tool_error_percent.get(*a), 1.0, 2));
        }
        for a in &axes {
            let _ = write!(h, "<td>{}</td>", num(r.estimate_error_rms.get(*a), 1e6, 1));
        }
        for c in &inputs {
            let _ = write!(
                h,
                "<td>{}</td>",
                esc(&format!("{:.4e}", r.input_rms.get(*c).copied().unwrap_or(f64::NAN)))
            );
        }
        let _ = write!(h, "<td>{}</td>", r.limited_samples);
        for k in &plant {
            let _ = write!(h, "<td>{}</td>", num(r.plant.get(*k), 1.0, 3));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
}

fn source(h: &mut String, design: &Design, dir: &Path) {
    let p = &design.provenance;
    h.push_str("<h2 id=\"source\">Source</h2>\n");
    if let Some(c) = &p.command {
        let _ = writeln!(h, "<p>Command:</p><pre>{}</pre>", esc(c));
    }
    for (path, text) in &p.files {
        let _ = writeln!(
            h,
            "<details><summary>{} ({} lines)</summary><pre>{}</pre></details>",
            esc(path),
            text.lines().count(),
            esc(text)
        );
    }
    if !p.identity.is_empty() {
        let _ = write!(
            h,
            "<details><summary>What defines the run ({} keys; a resume that differs in any of them is refused)</summary><table>",
            p.identity.len()
        );
        for (k, v) in &p.identity {
            let _ = write!(
                h,
                "<tr><th class=\"l\">{}</th><td class=\"l\">{}</td></tr>",
                esc(k),
                esc(v)
            );
        }
        h.push_str("</table></details>\n");
    }
    h.push_str("<p>Files of the run: ");
    let files = ["report.json", "design.json", "iterations.csv", "checkpoint.json"];
    let links: Vec<String> = files
        .iter()
        .filter(|f| dir.join(f).exists())
        .map(|f| format!("<a href=\"{f}\">{f}</a>"))
        .chain(std::iter::once(
            "<a href=\"signals/\">signals/</a> (one CSV per iteration)".into(),
        ))
        .collect();
    let _ = writeln!(h, "{}.</p>", links.join(", "));
}

/// Writes the page of the run in `dir` atomically.
pub fn write(
    report: &Report,
    design: &Design,
    dir: &Path,
    progress: Option<InProgress>,
) -> Result<PathBuf, ExperimentError> {
    write_with(&mut FigureCache::default(), report, design, dir, progress)
}

fn write_with(
    cache: &mut FigureCache,
    report: &Report,
    design: &Design,
    dir: &Path,
    progress: Option<InProgress>,
) -> Result<PathBuf, ExperimentError> {
    let html = render_with(cache, report, design, dir, progress)?;
    let path = dir.join(PAGE_FILE);
    ilc_core::folder::write_atomic(&path, html.as_bytes()).map_err(ReportError::from)?;
    Ok(path)
}

/// The report of a run so far (`stop` is not yet known: [`StopReason::AwaitingTrial`]).
fn report_so_far(labels: &RunLabels, problem: &Problem, records: &[IterationRecord], stability: Stability) -> Report {
    let best_k = records
        .iter()
        .filter(|r| r.total_control_error().is_finite())
        .min_by(|a, b| a.total_control_error().total_cmp(&b.total_control_error()))
        .map_or(0, |r| r.k);
    Report {
        robot: labels.robot.clone(),
        case: labels.case.clone(),
        estimator: labels.estimator.clone(),
        learning: labels.learning.clone(),
        sample_time: problem.reference.sample_time_s(),
        samples: problem.reference.len(),
        seed: labels.seed,
        iterations: records.to_vec(),
        table3: table3(records),
        stability: Some(stability),
        stop: StopReason::AwaitingTrial,
        best_k,
    }
}

/// The observer that rewrites the page after every iteration of a run (after the signals of
/// the iteration are written: put it after a [`ilc_core::report::SignalCsvWriter`]).
pub struct PageWriter<'a> {
    dir: PathBuf,
    design: &'a Design,
    labels: RunLabels,
    problem: &'a Problem,
    records: Vec<IterationRecord>,
    last_k: usize,
    cache: FigureCache,
}

impl<'a> PageWriter<'a> {
    /// A writer for the run in `dir`.
    pub fn new(dir: &Path, design: &'a Design, labels: RunLabels, problem: &'a Problem) -> Self {
        Self {
            dir: dir.to_owned(),
            design,
            labels,
            problem,
            records: Vec::new(),
            last_k: 0,
            cache: FigureCache::default(),
        }
    }
}

impl PageWriter<'_> {
    /// Writes the finished run's page (`report`: its final report).
    pub fn finish(&mut self, report: &Report) -> Result<PathBuf, ExperimentError> {
        write_with(&mut self.cache, report, self.design, &self.dir, None)
    }
}

impl Observer for PageWriter<'_> {
    fn on_start(&mut self, s: &RunStart<'_>) -> Result<(), ObserverError> {
        self.last_k = s.last_k;
        if s.first_k > 0 {
            // Resumed: the iterations before come from the checkpoint the engine resumed.
            let c = Checkpoint::load(&self.dir.join("checkpoint.json")).map_err(|e| e.to_string())?;
            self.records = c.records.into_iter().take(s.first_k).collect();
        }
        Ok(())
    }

    fn on_iteration(&mut self, v: &IterationView<'_>) -> Result<(), ObserverError> {
        // An iteration repeated after a crash replaces its first record.
        self.records.retain(|r| r.k < v.record.k);
        self.records.push(v.record.clone());
        let report = report_so_far(&self.labels, self.problem, &self.records, self.design.stability);
        let progress = InProgress {
            done: v.record.k + 1,
            last_k: v.last_k,
        };
        let table = ilc_core::report::SignalTable::from_groups(&ilc_core::report::signal_groups(v));
        self.cache.insert(v.record.k, table);
        write_with(&mut self.cache, &report, self.design, &self.dir, Some(progress)).map_err(|e| e.to_string())?;
        Ok(())
    }
}

/// One run found under a folder of runs, for [`render_index`].
#[derive(Debug, Clone)]
pub struct IndexEntry {
    /// Its folder, relative to the index.
    pub rel: String,
    /// Its report.
    pub report: Report,
    /// What its `design.json` says of the set-up (None: the folder has none).
    pub design: Option<IndexDesign>,
}

/// The set-up of a run as its experiment file named it, from its `design.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexDesign {
    /// The estimator as the experiment file names it (`complementary`, `rts`, `eks`), or what
    /// stands for it in the cases without one (`motor angles`, `tool sensor`).
    pub estimator: String,
    /// The Q cutoff the design chose, Hz (None: no Q).
    pub q_cutoff_hz: Option<f64>,
}

impl IndexEntry {
    /// The run in `dir` (its `report.json`, and its `design.json` when there is one), shown as
    /// `rel` in the index; a file that does not parse is an error naming it.
    pub fn read(dir: &Path, rel: String) -> Result<Self, ExperimentError> {
        let report = Report::load(&dir.join("report.json"))?;
        let design_file = dir.join("design.json");
        let design = if design_file.is_file() {
            let d = Design::load(&design_file)?;
            // The identity holds the experiment's `controlled` as the file gave it.
            let controlled = d
                .provenance
                .identity
                .get("controlled")
                .and_then(|c| serde_json::from_str::<crate::Controlled>(c).ok());
            let estimator = match controlled {
                Some(crate::Controlled::Estimate { estimator }) => estimator.key().to_owned(),
                Some(crate::Controlled::MotorAngles) => "motor angles".to_owned(),
                Some(crate::Controlled::ToolMeasurement) => "tool sensor".to_owned(),
                None => "–".to_owned(),
            };
            Some(IndexDesign {
                estimator,
                q_cutoff_hz: d.q_cutoff_hz,
            })
        } else {
            None
        };
        Ok(Self { rel, report, design })
    }
}

/// How deep [`find_runs`] looks below its root, and how many folders it visits at most: a
/// sweep's runs are two levels down; a tree past these is no folder of runs.
pub const MAX_DEPTH: usize = 8;
/// The most folders [`find_runs`] visits.
pub const MAX_FOLDERS: usize = 100_000;

/// The runs under `root` (its sub-folders, recursively, that hold a `report.json`), sorted by
/// path; a `report.json` that does not parse is an error naming it. Symbolic links are not
/// followed (two links to `.` made the walk endless), and the walk stops with an error past
/// [`MAX_DEPTH`] levels or [`MAX_FOLDERS`] folders.
pub fn find_runs(root: &Path) -> Result<Vec<IndexEntry>, ExperimentError> {
    let mut out = Vec::new();
    let mut stack = vec![(root.to_owned(), 0usize)];
    let mut visited = 0usize;
    while let Some((d, depth)) = stack.pop() {
        visited += 1;
        if visited > MAX_FOLDERS {
            return Err(ReportError::at(
                root,
                format!("more than {MAX_FOLDERS} folders below it: no folder of runs"),
            )
            .into());
        }
        let entries = std::fs::read_dir(&d).map_err(|e| ReportError::at(&d, e))?;
        for e in entries {
            let e = e.map_err(|e| ReportError::at(&d, e))?;
            let p = e.path();
            // The entry's own type: a link is not followed.
            let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
            if is_dir && depth < MAX_DEPTH && e.file_name() != ".ilc" && e.file_name() != "signals" {
                if p.join("report.json").is_file() {
                    let rel = p.strip_prefix(root).unwrap_or(&p).to_string_lossy().replace('\\', "/");
                    out.push(IndexEntry::read(&p, rel)?);
                }
                stack.push((p, depth + 1));
            }
        }
    }
    out.sort_by(|a, b| a.rel.cmp(&b.rel));
    Ok(out)
}

/// A link to `file` inside the folder `rel` (relative, `/`-separated) that a browser can only
/// read as a relative path: `./` first and every byte of the segments but the unreserved ones
/// percent-encoded, so a folder named `javascript:…` or `https://…` is no scheme and a `"` or
/// `<` cannot leave the attribute.
pub fn relative_href(rel: &str, file: &str) -> String {
    let mut out = String::from("./");
    for seg in rel.split('/').filter(|s| !s.is_empty()).chain([file]) {
        for b in seg.bytes() {
            if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
                out.push(b as char);
            } else {
                out.push_str(&format!("%{b:02X}"));
            }
        }
        out.push('/');
    }
    out.pop();
    out
}

/// The HTML of `index.html` over `runs`: a row per run with its Table 3 and a link to its page.
pub fn render_index(title: &str, runs: &[IndexEntry]) -> String {
    let mut h = String::new();
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body><h1>{}</h1>",
        esc(title),
        esc(title)
    );
    let axes: std::collections::BTreeSet<&String> = runs.iter().flat_map(|r| r.report.table3.keys()).collect();
    let _ = write!(
        h,
        "<p>{} runs.</p><table><tr><th class=\"l\">run</th><th class=\"l\">robot</th><th class=\"l\">case</th><th class=\"l\">estimator</th><th class=\"l\">learning</th><th>Q cutoff (Hz)</th><th>seed</th><th>iterations</th><th class=\"l\">stop</th>",
        runs.len()
    );
    for a in &axes {
        let _ = write!(h, "<th>Table 3 {} (%)</th>", esc(&a.to_uppercase()));
    }
    h.push_str("<th>eq. 8 max |Q(1 − L T)| (-)</th></tr>\n");
    for r in runs {
        let rep = &r.report;
        let _ = write!(
            h,
            "<tr><td class=\"l\"><a href=\"{}\">{}</a></td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\" title=\"{}\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td>",
            esc(&relative_href(&r.rel, PAGE_FILE)),
            esc(&r.rel),
            esc(&rep.robot),
            esc(&rep.case),
            esc(&rep.estimator),
            esc(r
                .design
                .as_ref()
                .map_or(rep.estimator.as_str(), |d| d.estimator.as_str())),
            esc(&rep.learning),
            r.design.as_ref().map_or("–".into(), |d| d
                .q_cutoff_hz
                .map_or("none".into(), |f| format!("{f}"))),
            rep.seed,
            rep.iterations.len(),
            rep.stop
        );
        for a in &axes {
            let _ = write!(h, "<td>{}</td>", rep.table3.get(*a).map_or("–".into(), |v| pct(*v)));
        }
        let eq8 = rep.stability.map_or("–".into(), |s| {
            format!(
                "{:.3} {} {}",
                s.max_magnitude,
                if s.satisfied { "<" } else { "≥" },
                s.threshold
            )
        });
        let _ = write!(h, "<td>{}</td>", esc(&eq8));
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    if let Some(fig) = comparison_figure(title, runs) {
        let _ = writeln!(
            h,
            "<figure id=\"fig-comparison\">{}<figcaption>The error of every run over its iterations, % of its iteration 0: the tool error per axis (eq. 18; the paper's Fig. 14) and the motor error per motor (eq. 17; its Fig. 11 for repeated runs).</figcaption></figure>",
            fig.to_svg()
        );
    }
    h.push_str("</body></html>\n");
    h
}

/// The paper's Fig. 14 over a folder of runs: eq. 18 per tool axis over the iterations, a line
/// per run; past [`COMPARED_BY_NAME`] runs (a sweep over seeds: the paper's Fig. 11) the
/// median and the band from the smallest to the largest of the runs at each iteration.
fn comparison_figure(title: &str, runs: &[IndexEntry]) -> Option<ilc_plot::Figure> {
    use ilc_plot::{Figure, Line, PALETTE, Panel, Scale, channel_label};
    let axes: std::collections::BTreeSet<&String> = runs
        .iter()
        .flat_map(|r| r.report.iterations.iter().flat_map(|i| i.tool_error_percent.keys()))
        .collect();
    let motors = runs
        .iter()
        .flat_map(|r| r.report.iterations.iter().map(|i| i.motor_error_percent.len()))
        .max()
        .unwrap_or(0);
    // eq. 18 per tool axis (the paper's Fig. 14), then eq. 17 per motor (its Fig. 11).
    let mut measures: Vec<(String, Measure)> = axes
        .iter()
        .map(|a| {
            let a = (*a).clone();
            let title = format!("tool {} (eq. 18)", channel_label(&a));
            (
                title,
                Box::new(move |r: &IterationRecord| r.tool_error_percent.get(&a).copied()) as Measure,
            )
        })
        .collect();
    for m in 0..motors {
        measures.push((
            format!("motor {} (eq. 17)", m + 1),
            Box::new(move |r: &IterationRecord| r.motor_error_percent.get(m).copied()),
        ));
    }
    let named = runs.len() <= COMPARED_BY_NAME;
    let mut first = true;
    let mut panels = Vec::new();
    for (title, value) in &measures {
        let mut p = Panel::new(title.clone(), "iteration k", "error (% of k = 0)")
            .scales(Scale::Linear, Scale::Log)
            .integer_x();
        // One legend, in the first panel drawn: the runs' colours are the same in each.
        let label = |s: String| if first { s } else { String::new() };
        if named {
            for (i, r) in runs.iter().enumerate() {
                let recs = &r.report.iterations;
                let k = recs.iter().map(|x| x.k as f64).collect();
                let y = recs.iter().map(|x| value(x).unwrap_or(f64::NAN)).collect();
                p = p.line(
                    Line::new(label(r.rel.clone()), k, y)
                        .color(PALETTE[i % PALETTE.len()])
                        .markers(),
                );
            }
        } else {
            let sp = spread(runs, value.as_ref());
            p = p
                .band(
                    label(format!("range of {} runs", runs.len())),
                    sp.k.clone(),
                    (sp.lo, sp.hi),
                    "#1f77b4",
                )
                .line(
                    Line::new(label("mean".into()), sp.k.clone(), sp.mean)
                        .color("#1f77b4")
                        .width(2.0)
                        .markers(),
                )
                .line(
                    Line::new(label("median".into()), sp.k, sp.median)
                        .color("#08306b")
                        .dashed(),
                );
        }
        if p.has_data() {
            first = false;
            panels.push(p);
        }
    }
    if panels.is_empty() {
        return None;
    }
    let cols = panels.len().min(if panels.len() % 3 == 0 { 3 } else { 2 });
    Some(Figure::new(
        format!("{title}: error reduction of each run"),
        cols,
        (if cols == 1 { 800.0 } else { 1120.0 / cols as f64 }, 420.0),
        panels,
    ))
}

/// One error measure of an iteration record, % of iteration 0 (None: the record has none).
type Measure = Box<dyn Fn(&IterationRecord) -> Option<f64>>;

/// Per iteration number any run has, over the runs that have a finite `value` there: the
/// smallest, the mean, the median and the largest (NaN where none has). Over the numbers
/// present, not 0 … the largest: a `report.json` from someone else's folder may claim any `k`.
#[derive(Debug, Clone, PartialEq, Default)]
struct Spread {
    k: Vec<f64>,
    lo: Vec<f64>,
    mean: Vec<f64>,
    median: Vec<f64>,
    hi: Vec<f64>,
}

fn spread(runs: &[IndexEntry], value: &dyn Fn(&IterationRecord) -> Option<f64>) -> Spread {
    let mut at: std::collections::BTreeMap<usize, Vec<f64>> = Default::default();
    for r in runs {
        for x in &r.report.iterations {
            let v = at.entry(x.k).or_default();
            v.extend(value(x).filter(|v| v.is_finite()));
        }
    }
    let mut out = Spread::default();
    for (n, mut v) in at {
        v.sort_by(f64::total_cmp);
        let len = v.len();
        let median = match len {
            0 => f64::NAN,
            _ if len % 2 == 1 => v[len / 2],
            _ => 0.5 * (v[len / 2 - 1] + v[len / 2]),
        };
        out.k.push(n as f64);
        out.lo.push(v.first().copied().unwrap_or(f64::NAN));
        out.mean.push(if len == 0 {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / len as f64
        });
        out.median.push(median);
        out.hi.push(v.last().copied().unwrap_or(f64::NAN));
    }
    out
}

/// How many runs the comparison figure of an index names one by one.
pub const COMPARED_BY_NAME: usize = 10;

#[cfg(test)]
mod tests {
    /// Issue 29.10: two links to `.` made `ilc report` walk forever.
    #[test]
    fn the_walk_over_runs_follows_no_link() {
        let tmp = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(".", tmp.path().join("loop1")).unwrap();
        std::os::unix::fs::symlink(".", tmp.path().join("loop2")).unwrap();
        std::fs::create_dir_all(tmp.path().join("a/b")).unwrap();
        assert!(super::find_runs(tmp.path()).unwrap().is_empty());
    }

    /// The spread of a sweep: smallest, median and largest per iteration, runs of any length.
    #[test]
    fn the_spread_over_runs_is_min_mean_median_max_per_iteration() {
        use ilc_core::IterationRecord;
        let run = |vals: &[f64]| super::IndexEntry {
            rel: String::new(),
            design: None,
            report: ilc_core::report::Report {
                robot: String::new(),
                case: String::new(),
                estimator: String::new(),
                learning: String::new(),
                sample_time: 0.004,
                samples: 1,
                seed: 1,
                iterations: vals
                    .iter()
                    .enumerate()
                    .map(|(k, v)| IterationRecord {
                        k,
                        tool_error_percent: [("x".to_owned(), *v)].into_iter().collect(),
                        ..IterationRecord::default()
                    })
                    .collect(),
                table3: Default::default(),
                stability: None,
                stop: ilc_core::StopReason::Completed,
                best_k: 0,
            },
        };
        let runs = [
            run(&[100.0, 10.0, 2.0]),
            run(&[100.0, 30.0]),
            run(&[100.0, 20.0, 4.0]),
            run(&[100.0, f64::NAN, 3.0]),
        ];
        let sp = super::spread(&runs, &|r| r.tool_error_percent.get("x").copied());
        assert_eq!(sp.k, vec![0.0, 1.0, 2.0]);
        assert_eq!(sp.lo, vec![100.0, 10.0, 2.0]);
        assert_eq!(sp.mean, vec![100.0, 20.0, 3.0]);
        assert_eq!(sp.median, vec![100.0, 20.0, 3.0]);
        assert_eq!(sp.hi, vec![100.0, 30.0, 4.0]);
        // The mean is not the median where the runs are skewed.
        let skewed = [run(&[100.0, 1.0]), run(&[100.0, 2.0]), run(&[100.0, 9.0])];
        let sp = super::spread(&skewed, &|r| r.tool_error_percent.get("x").copied());
        assert_eq!((sp.mean[1], sp.median[1]), (4.0, 2.0));
        // A report claiming k = usize::MAX costs one point, not a loop up to it.
        let mut huge = run(&[100.0, 5.0]);
        huge.report.iterations[1].k = usize::MAX;
        let sp = super::spread(&[huge], &|r| r.tool_error_percent.get("x").copied());
        assert_eq!(sp.k, vec![0.0, usize::MAX as f64]);
        assert_eq!(sp.lo, vec![100.0, 5.0]);
    }

    #[test]
    fn index_links_are_relative_and_encoded() {
        use super::relative_href;
        assert_eq!(
            relative_href("runs/001_seed-1", "report.html"),
            "./runs/001_seed-1/report.html"
        );
        let evil = relative_href("javascript:alert(1)", "report.html");
        assert_eq!(evil, "./javascript%3Aalert%281%29/report.html");
        assert!(!relative_href("a\"><script>", "report.html").contains(['"', '<', '>']));
    }
}
