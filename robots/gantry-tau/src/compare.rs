//! The estimator comparison of the paper's Fig. 8 on the simulated Gantry-Tau: the kinematic
//! estimate `yc` alone, the complementary filter (eq. 10, cutoff tuned on a separate trial as
//! the paper did), the Kalman filter and RTS smoother on `yc`, and the extended Kalman filter /
//! smoother on the motor angles through the nominal kinematics. RMS and max estimation error
//! per axis against the ground truth over several seeds, and runtime per trial. One code path
//! for the `compare_estimators` example and `ilc compare-estimators`.

use crate::cases::{CaseError, Setup, ekf, rts_axes};
use ilc_core::report::{ReportError, write_json, write_signals_csv};
use ilc_core::svg;
use ilc_core::*;
use ilc_estimate::{AxisChannels, ComplementaryFilter, ToolKalman, ToolKalmanParams, tune_cutoff};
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

fn trial(setup: &Setup, seed: u64) -> Result<(TrialCommand, TrialData), CaseError> {
    let r = setup.path.clone();
    let cmd = TrialCommand {
        iteration: 0,
        input: r.select(&["x", "y"])?.zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    };
    let data = setup.robot(seed)?.run_trial(&cmd)?;
    Ok((cmd, data))
}

/// Runs the comparison on `seeds` (tuning on `seed[0] + 1000`), writes `estimators.json`,
/// `estimation_error.csv` (first seed) and `estimation_error_{x,y}.svg` (Fig. 8) into `out`.
pub fn compare_estimators(setup: &Setup, seeds: &[u64], out: &Path) -> Result<Summary, CaseError> {
    let first_seed = *seeds
        .first()
        .ok_or_else(|| CaseError::Spec("no seeds to compare on".into()))?;
    let tuning_seed = first_seed.wrapping_add(1000);
    let axes = AxisChannels::xy();
    let fs = 1.0 / setup.config.sample_time_s;

    let (tcmd, tdata) = trial(setup, tuning_seed)?;
    let candidates: Vec<f64> = (1..=60).map(|i| 0.5 * i as f64).collect();
    let truth = tdata
        .truth
        .as_ref()
        .ok_or_else(|| CaseError::Spec("the simulation has no truth".into()))?;
    let (cutoff, _) = tune_cutoff(&axes, 2, &candidates, &tcmd, &tdata.measured, truth)?;

    let robot = setup.robot(first_seed)?;
    let mut estimators: Vec<Box<dyn Estimator>> = vec![
        Box::new(MeasuredChannels::new([("x", "yc_x"), ("y", "yc_y")])),
        Box::new(ComplementaryFilter::new(axes.clone(), 2, cutoff, fs)?),
        Box::new(ToolKalman::new(
            rts_axes(),
            ToolKalmanParams {
                smooth: false,
                ..Default::default()
            },
        )?),
        Box::new(ToolKalman::new(rts_axes(), ToolKalmanParams::default())?),
        Box::new(ekf(&robot, false)?),
        Box::new(ekf(&robot, true)?),
    ];
    let labels = ["kinematics", "complementary", "kalman", "rts", "ekf", "eks"];
    let mut rows = Vec::new();
    let mut first_errors: Vec<(String, Signals)> = Vec::new();
    let trials: Vec<_> = seeds.iter().map(|s| trial(setup, *s)).collect::<Result<_, _>>()?;
    for (label, est) in labels.iter().zip(estimators.iter_mut()) {
        let (mut sq, mut mx, mut count) = (BTreeMap::new(), BTreeMap::<String, f64>::new(), 0usize);
        let mut elapsed = 0.0;
        for (i, (cmd, data)) in trials.iter().enumerate() {
            let t0 = Instant::now();
            let z = est.estimate(cmd, &data.measured)?;
            elapsed += t0.elapsed().as_secs_f64();
            let truth = data
                .truth
                .as_ref()
                .ok_or_else(|| CaseError::Spec("the simulation has no truth".into()))?;
            let err = z.minus(truth)?.select(&["x", "y"])?;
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
        robot: "gantry-tau".into(),
        seeds: seeds.to_vec(),
        tuning_seed,
        complementary_cutoff_hz: cutoff,
        estimators: rows,
    };
    write_json(&out.join("estimators.json"), &summary)?;
    let groups: Vec<(&str, &Signals)> = first_errors.iter().map(|(n, s)| (n.as_str(), s)).collect();
    write_signals_csv(&out.join("estimation_error.csv"), &groups)?;
    // Paper Fig. 8: the estimation error over time, first seed, per axis.
    let ts = setup.config.sample_time_s;
    let t: Vec<f64> = (0..setup.path.len()).map(|i| i as f64 * ts).collect();
    for axis in ["x", "y"] {
        let um: Vec<(String, Vec<f64>)> = first_errors
            .iter()
            .map(|(n, e)| {
                (
                    n.clone(),
                    e.get(axis)
                        .map(|v| v.iter().map(|x| x * 1e6).collect())
                        .unwrap_or_default(),
                )
            })
            .collect();
        let series: Vec<svg::Series> = um.iter().map(|(n, v)| svg::Series { label: n, x: &t, y: v }).collect();
        let title = format!(
            "Tool position estimation error, {} (seed {first_seed})",
            axis.to_uppercase()
        );
        let doc = svg::line_plot(
            &title,
            "time (s)",
            &format!("estimate − truth, {} (µm)", axis.to_uppercase()),
            &series,
        );
        let file = out.join(format!("estimation_error_{axis}.svg"));
        std::fs::write(&file, doc).map_err(|e| ReportError::at(&file, e))?;
    }
    Ok(summary)
}

/// The comparison as a printed table (µm, µs).
pub fn table(summary: &Summary) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Estimation error on the path, seeds {:?} (complementary cutoff {} Hz, tuned on seed {})",
        summary.seeds, summary.complementary_cutoff_hz, summary.tuning_seed
    );
    let _ = writeln!(
        s,
        "{:<14} {:>10} {:>10} {:>10} {:>10} {:>12}",
        "estimator", "rms X um", "rms Y um", "max X um", "max Y um", "runtime us"
    );
    for r in &summary.estimators {
        let _ = writeln!(
            s,
            "{:<14} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>12.1}",
            r.name,
            r.rms_error["x"] * 1e6,
            r.rms_error["y"] * 1e6,
            r.max_error["x"] * 1e6,
            r.max_error["y"] * 1e6,
            r.runtime_us
        );
    }
    s
}
