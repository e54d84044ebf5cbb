//! Compares tool-position estimators on the simulated Gantry-Tau's default path (paper Fig. 8):
//! the kinematic estimate `yc` alone, the complementary filter (eq. 10, cutoff tuned on a
//! separate tuning trial as the paper did), the Kalman filter and the RTS smoother on `yc`, and
//! the extended Kalman filter / smoother on the motor angles through the nominal kinematics. RMS and max
//! estimation error per axis against the ground truth over several seeds, and runtime per trial.
//!
//! `cargo run --release --example compare_estimators -- --out out/estimators --seed 1`
//! (seeds N, N+1, N+2 are evaluated; N − 1 ... is never used: the tuning trial has its own seed).

use gantry_tau::{GantryTauSim, path};
use ilc::core::report::write_signals_csv;
use ilc::core::svg;
use ilc::core::*;
use ilc::estimate::{
    AxisChannels, AxisMode, ComplementaryFilter, KalmanAxis, ToolKalman, ToolKalmanParams, tune_cutoff,
};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

mod common;

#[derive(Serialize)]
struct Row {
    name: String,
    rms_error: BTreeMap<String, f64>,
    max_error: BTreeMap<String, f64>,
    runtime_us: f64,
}

#[derive(Serialize)]
struct Summary {
    robot: String,
    seeds: Vec<u64>,
    tuning_seed: u64,
    complementary_cutoff_hz: f64,
    estimators: Vec<Row>,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn trial(seed: u64) -> Result<(TrialCommand, TrialData), Box<dyn std::error::Error>> {
    let r = path::default_path();
    let cmd = TrialCommand {
        iteration: 0,
        input: r.select(&["x", "y"])?.zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    };
    let data = GantryTauSim::default_robot(seed).run_trial(&cmd)?;
    Ok((cmd, data))
}

/// The dominant mode per axis, as a hammer test shows it (paper Table 2): X 10.5 Hz, Y 11.6 Hz.
/// Couplings are the mode's participation along the axis (g φ² of the robot's config).
fn kalman_axes(axes: &[AxisChannels]) -> Vec<KalmanAxis> {
    let modes = [(10.5, 0.04, 0.12), (11.6, 0.045, 1.47)];
    axes.iter()
        .zip(modes)
        .map(|(c, (f, z, k))| KalmanAxis {
            channels: c.clone(),
            mode: Some(AxisMode {
                frequency_hz: f,
                damping: z,
                coupling: k,
            }),
        })
        .collect()
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/estimators")?;
    let seeds = vec![seed, seed + 1, seed + 2];
    let tuning_seed = seed.wrapping_add(1000);
    let axes = AxisChannels::xy();
    let fs = 250.0;

    let (tcmd, tdata) = trial(tuning_seed)?;
    let candidates: Vec<f64> = (1..=60).map(|i| 0.5 * i as f64).collect();
    let truth = tdata.truth.as_ref().ok_or("the simulation has a truth")?;
    let (cutoff, _) = tune_cutoff(&axes, 2, &candidates, &tcmd, &tdata.measured, truth)?;

    let mut estimators: Vec<Box<dyn Estimator>> = vec![
        Box::new(MeasuredChannels::new([("x", "yc_x"), ("y", "yc_y")])),
        Box::new(ComplementaryFilter::new(axes.clone(), 2, cutoff, fs)?),
        Box::new(ToolKalman::new(
            kalman_axes(&axes),
            ToolKalmanParams {
                smooth: false,
                ..Default::default()
            },
        )?),
        Box::new(ToolKalman::new(kalman_axes(&axes), ToolKalmanParams::default())?),
        Box::new(gantry_tau::cases::ekf(&GantryTauSim::default_robot(seed), false)?),
        Box::new(gantry_tau::cases::ekf(&GantryTauSim::default_robot(seed), true)?),
    ];
    let labels = ["kinematics", "complementary", "kalman", "rts", "ekf", "eks"];
    let mut rows = Vec::new();
    let mut first_errors: Vec<(String, Signals)> = Vec::new();
    let trials: Vec<_> = seeds.iter().map(|s| trial(*s)).collect::<Result<_, _>>()?;
    for (label, est) in labels.iter().zip(estimators.iter_mut()) {
        let (mut sq, mut mx, mut count) = (BTreeMap::new(), BTreeMap::<String, f64>::new(), 0usize);
        let mut elapsed = 0.0;
        for (i, (cmd, data)) in trials.iter().enumerate() {
            let t0 = Instant::now();
            let z = est.estimate(cmd, &data.measured)?;
            elapsed += t0.elapsed().as_secs_f64();
            let truth = data.truth.as_ref().ok_or("truth")?;
            let err = z.minus(truth)?;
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

    println!(
        "Estimation error on the default path, seeds {seeds:?} (complementary cutoff {cutoff} Hz, tuned on seed {tuning_seed})"
    );
    println!(
        "{:<14} {:>10} {:>10} {:>10} {:>10} {:>12}",
        "estimator", "rms X um", "rms Y um", "max X um", "max Y um", "runtime us"
    );
    for r in &rows {
        println!(
            "{:<14} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>12.1}",
            r.name,
            r.rms_error["x"] * 1e6,
            r.rms_error["y"] * 1e6,
            r.max_error["x"] * 1e6,
            r.max_error["y"] * 1e6,
            r.runtime_us
        );
    }
    std::fs::create_dir_all(&out)?;
    let summary = Summary {
        robot: "gantry-tau".into(),
        seeds,
        tuning_seed,
        complementary_cutoff_hz: cutoff,
        estimators: rows,
    };
    std::fs::write(out.join("estimators.json"), serde_json::to_string_pretty(&summary)?)?;
    let groups: Vec<(&str, &Signals)> = first_errors.iter().map(|(n, s)| (n.as_str(), s)).collect();
    write_signals_csv(&out.join("estimation_error.csv"), &groups)?;
    // Paper Fig. 8: the estimation error over time, first seed, per axis.
    let t: Vec<f64> = (0..path::default_path().len()).map(|i| i as f64 * 0.004).collect();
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
            "Tool position estimation error, {} (seed {})",
            axis.to_uppercase(),
            summary.seeds[0]
        );
        let doc = svg::line_plot(
            &title,
            "time (s)",
            &format!("estimate − truth, {} (µm)", axis.to_uppercase()),
            &series,
        );
        std::fs::write(out.join(format!("estimation_error_{axis}.svg")), doc)?;
    }
    println!(
        "wrote {} (+ estimation_error.csv, estimation_error_x/y.svg)",
        out.join("estimators.json").display()
    );
    Ok(())
}
