//! The estimator comparison of the paper's Fig. 8 on any simulated robot: the rigid-body
//! estimate `yc` alone, the complementary filter (eq. 10, cutoff tuned on a separate trial as
//! the paper did), the Kalman filter and RTS smoother on `yc`, and the extended Kalman filter /
//! smoother on the motor angles through the nominal kinematics — each where the robot has the
//! sensors it needs. RMS and max estimation error per learned axis against the ground truth
//! over several seeds, and runtime per trial.

use crate::pipeline::{axis_channels, ekf, tool_kalman, tune_complementary};
use crate::{ExperimentError, Robot};
use ilc_core::report::{ReportError, write_json, write_signals_csv};
use ilc_core::*;
use ilc_estimate::ComplementaryFilter;
use ilc_plot::{Figure, Line, Panel, channel_label};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// One estimator's row of `estimators.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    /// `kinematics`, `complementary`, `kalman`, `rts`, `ekf`, `eks`.
    pub name: String,
    /// RMS estimation error per axis over all seeds, m.
    pub rms_error: BTreeMap<String, f64>,
    /// Largest absolute estimation error per axis, m.
    pub max_error: BTreeMap<String, f64>,
    /// Mean wall time per trial, µs.
    pub runtime_us: f64,
}

/// `estimators.json` (the contract of DESIGN.md plus the tuning facts).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Robot name.
    pub robot: String,
    /// Seeds evaluated.
    pub seeds: Vec<u64>,
    /// Seed of the separate trial the complementary cutoff was tuned on.
    pub tuning_seed: u64,
    /// The tuned cutoff, Hz.
    pub complementary_cutoff_hz: f64,
    /// One row per estimator.
    pub estimators: Vec<Row>,
}

fn trial(robot: &dyn Robot, path: &Signals, seed: u64) -> Result<(TrialCommand, TrialData), ExperimentError> {
    let cmd = TrialCommand {
        iteration: 0,
        input: path.select(&robot.sensors().learned_axes)?.zeros_like(),
        reference: path.clone(),
        injection: InjectionPoint::ToolReference,
    };
    let data = robot.plant(seed)?.run_trial(&cmd)?;
    Ok((cmd, data))
}

/// An estimator with the name `estimators.json` gives it.
type Named = (&'static str, Box<dyn Estimator>);

/// The estimators the robot's sensors allow, with their names.
fn estimators(robot: &dyn Robot, cutoff: f64) -> Result<Vec<Named>, ExperimentError> {
    let s = robot.sensors();
    let axes = axis_channels(robot);
    let mut out: Vec<Named> = Vec::new();
    if axes.len() == s.learned_axes.len() {
        let rigid = MeasuredChannels::new(axes.iter().map(|a| (a.output.clone(), a.position.clone())));
        out.push(("kinematics", Box::new(rigid)));
        let fs = 1.0 / robot.sample_time_s();
        out.push((
            "complementary",
            Box::new(ComplementaryFilter::new(axes, 2, cutoff, fs)?),
        ));
        out.push(("kalman", Box::new(tool_kalman(robot, false)?)));
        out.push(("rts", Box::new(tool_kalman(robot, true)?)));
    }
    if !s.motors.is_empty() {
        out.push(("ekf", Box::new(ekf(robot, false)?)));
        out.push(("eks", Box::new(ekf(robot, true)?)));
    }
    Ok(out)
}

/// What [`compare_estimators`] found, and its figure (for PNG / PDF renderings).
#[derive(Debug, Clone)]
pub struct Comparison {
    /// `estimators.json`.
    pub summary: Summary,
    /// `estimation_error.svg`: the paper's Fig. 8 per estimator, first seed.
    pub figure: Figure,
}

/// Runs the comparison on `seeds` (tuning on `seeds[0] + 1000`), writes `estimators.json`,
/// `estimation_error.csv` (first seed) and `estimation_error.svg` (Fig. 8) into `out`.
pub fn compare_estimators(
    robot: &dyn Robot,
    path: &Signals,
    seeds: &[u64],
    out: &Path,
) -> Result<Comparison, ExperimentError> {
    let first_seed = *seeds.first().ok_or_else(|| ExperimentError::Unsupported {
        key: "seeds",
        reason: "no seeds to compare on".into(),
    })?;
    let tuning_seed = first_seed.wrapping_add(1000);
    let cutoff = tune_complementary(robot, first_seed, path)?;
    let axes = robot.sensors().learned_axes;
    let no_truth = || ExperimentError::Unsupported {
        key: "robot",
        reason: format!("{}: its plant has no truth to compare estimates with", robot.name()),
    };
    let mut rows = Vec::new();
    let mut first_errors: Vec<(String, Signals)> = Vec::new();
    let trials: Vec<_> = seeds.iter().map(|s| trial(robot, path, *s)).collect::<Result<_, _>>()?;
    for (label, mut est) in estimators(robot, cutoff)? {
        let (mut sq, mut mx, mut count) = (BTreeMap::new(), BTreeMap::<String, f64>::new(), 0usize);
        let mut elapsed = 0.0;
        for (i, (cmd, data)) in trials.iter().enumerate() {
            let t0 = Instant::now();
            let z = est.estimate(cmd, &data.measured)?;
            elapsed += t0.elapsed().as_secs_f64();
            let truth = data.truth.as_ref().ok_or_else(no_truth)?;
            let err = z.select(&axes)?.minus(truth)?;
            for c in err.channels() {
                *sq.entry(c.name.clone()).or_insert(0.0) += c.values.iter().map(|v| v * v).sum::<f64>();
                let m = mx.entry(c.name.clone()).or_insert(0.0);
                *m = c.values.iter().fold(*m, |a, v| a.max(v.abs()));
            }
            count += err.len();
            if i == 0 {
                first_errors.push((label.to_string(), err));
            }
        }
        let rms = sq.into_iter().map(|(k, v)| (k, (v / count as f64).sqrt())).collect();
        rows.push(Row {
            name: label.to_string(),
            rms_error: rms,
            max_error: mx,
            runtime_us: elapsed / trials.len() as f64 * 1e6,
        });
    }

    std::fs::create_dir_all(out).map_err(|e| ReportError::at(out, e))?;
    let summary = Summary {
        robot: robot.name().into(),
        seeds: seeds.to_vec(),
        tuning_seed,
        complementary_cutoff_hz: cutoff,
        estimators: rows,
    };
    write_json(&out.join("estimators.json"), &summary)?;
    let groups: Vec<(&str, &Signals)> = first_errors.iter().map(|(n, s)| (n.as_str(), s)).collect();
    write_signals_csv(&out.join("estimation_error.csv"), &groups)?;
    let ts = robot.sample_time_s();
    let figure = figure(robot.name(), &first_errors, &axes, ts, first_seed);
    let file = out.join("estimation_error.svg");
    ilc_core::folder::write_atomic(&file, figure.to_svg().as_bytes()).map_err(ReportError::from)?;
    Ok(Comparison { summary, figure })
}

/// What a reader calls each estimator.
fn human_name(code: &str) -> &str {
    match code {
        "kinematics" => "rigid kinematics yc (no filter)",
        "complementary" => "complementary filter (eq. 10)",
        "kalman" => "Kalman filter on yc",
        "rts" => "RTS smoother on yc",
        "ekf" => "extended Kalman filter",
        "eks" => "extended Kalman smoother",
        other => other,
    }
}

/// The paper's Fig. 8 for every estimator: one row each, the learned axes side by side, one
/// unit and one symmetric range for all panels so that rows compare at a glance.
fn figure(robot: &str, errors: &[(String, Signals)], axes: &[&str], ts: f64, seed: u64) -> Figure {
    let top = errors
        .iter()
        .flat_map(|(_, e)| axes.iter().filter_map(|a| e.get(a).ok()).flatten())
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let (scale, unit) = if top >= 5e-4 { (1e3, "mm") } else { (1e6, "µm") };
    let mut panels = Vec::new();
    for (name, e) in errors {
        for a in axes {
            let Ok(v) = e.get(a) else { continue };
            let t: Vec<f64> = (0..v.len()).map(|i| i as f64 * ts).collect();
            let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
            let sym = channel_label(a);
            panels.push(
                Panel::new(
                    format!("{}, {sym}: RMS {:.1} {unit}", human_name(name), rms * scale),
                    "time (s)",
                    format!("ẑ − z, {sym} ({unit})"),
                )
                .y_range(-1.1 * top * scale, 1.1 * top * scale)
                .line(Line::new("", t, v.iter().map(|x| x * scale).collect()).color("#1f77b4")),
            );
        }
    }
    Figure::new(
        format!("{robot}: tool position estimation error by estimator (seed {seed}; the table averages every seed)"),
        axes.len().max(1),
        (560.0, 230.0),
        panels,
    )
}

/// The comparison as a printed table (µm, µs).
pub fn table(summary: &Summary) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Estimation error on the path of {}, seeds {:?} (complementary cutoff {} Hz, tuned on seed {})",
        summary.robot, summary.seeds, summary.complementary_cutoff_hz, summary.tuning_seed
    );
    let axes: Vec<String> = summary
        .estimators
        .first()
        .map(|r| r.rms_error.keys().cloned().collect())
        .unwrap_or_default();
    let _ = write!(s, "{:<14}", "estimator");
    for what in ["rms", "max"] {
        for a in &axes {
            let _ = write!(s, " {:>10}", format!("{what} {} um", a.to_uppercase()));
        }
    }
    let _ = writeln!(s, " {:>12}", "runtime us");
    for r in &summary.estimators {
        let _ = write!(s, "{:<14}", r.name);
        for m in [&r.rms_error, &r.max_error] {
            for a in &axes {
                let _ = write!(s, " {:>10.1}", m.get(a).copied().unwrap_or(f64::NAN) * 1e6);
            }
        }
        let _ = writeln!(s, " {:>12.1}", r.runtime_us);
    }
    s
}
