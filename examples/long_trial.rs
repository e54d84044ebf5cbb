//! A long trial end to end: the Gantry-Tau configured at 1 kHz (same loop time constants and
//! 20 ms delay as the paper's 250 Hz loops), a path of many circles lasting `SECONDS` s, and the
//! whole pipeline — identification, norm-optimal design by Riccati, 10 iterations of learning
//! with estimation, checkpoints, CSV and reports — timed per stage, with the peak memory.
//!
//! Run: `cargo run --release --example long_trial [-- SECONDS [CASE]]` (default 100 s, so
//! N = 10⁵ samples; CASE is `case1` (motor angles, default) or `case2` (complementary-filter
//! estimate)). Writes into a temporary folder that it removes.

use gantry_tau::GantryTauPlugin;
use gantry_tau::path::{Profile, circle};
use ilc::experiment::{Controlled, EstimatorChoice, ExperimentSpec, LawChoice, RobotPlugin, RunOptions};
use ilc::learn::NormOptimalWeights;
use std::time::Instant;

mod common;
use common::status_mb;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seconds: f64 = args.next().map_or(Ok(100.0), |s| s.parse())?;
    let case = args.next().unwrap_or_else(|| "case1".into());
    let dir = tempfile::tempdir()?;
    // The shipped robot at 1 kHz: a config change only (poles p^(1/4) keep the time constants).
    let text = gantry_tau::DEFAULT_TOML
        .replace("sample_time_s = 0.004", "sample_time_s = 0.001")
        .replace("delay_samples = 5 ", "delay_samples = 20")
        .replace(
            "design_pole = 0.97 ",
            &format!("design_pole = {:.6}", 0.97f64.powf(0.25)),
        )
        .replace(
            "true_poles = [0.970, 0.970, 0.970]",
            &format!("true_poles = [{0:.6}, {0:.6}, {0:.6}]", 0.97f64.powf(0.25)),
        )
        .replace(
            "feedforward_pole = 0.96782",
            &format!("feedforward_pole = {:.6}", 0.96782f64.powf(0.25)),
        );
    let config = dir.path().join("gantry_tau_1khz.toml");
    std::fs::write(&config, text)?;
    let robot = GantryTauPlugin.load(Some(&config))?;
    let profile = Profile {
        sample_time_s: 0.001,
        duration_s: seconds,
        ..Profile::default()
    };
    // Loops of a 5 mm circle at the paper's speed until the trial is nearly over.
    let loops = ((seconds - 2.0) * 0.1 / (2.0 * std::f64::consts::PI * 0.005) * 0.6).max(1.0) as usize;
    let path = circle([1.367, -0.878], 0.005, 0.55, loops, &profile)?;
    let controlled = match case.as_str() {
        "case2" => Controlled::Estimate {
            estimator: EstimatorChoice::Complementary { cutoff_hz: None },
        },
        _ => Controlled::MotorAngles,
    };
    let mut spec = ExperimentSpec::new(controlled, 1);
    spec.law = LawChoice::NormOptimal {
        weights: NormOptimalWeights {
            error: 1.0,
            input: 1e-2,
            change: 1e-3,
        },
    };
    spec.engine.iterations = 10;
    let rss0 = status_mb("VmRSS");
    let t0 = Instant::now();
    let run = ilc_experiment::run(&spec, robot.as_ref(), &path, dir.path(), RunOptions::default(), &mut ())?;
    let total = t0.elapsed().as_secs_f64();
    let records = &run.result.records;
    println!(
        "{case}, N = {} samples ({seconds} s at 1 kHz, {loops} circles), {} iterations: {total:.2} s in all, peak memory {:.0} MB ({:.0} MB before the run)",
        path.len(),
        records.len() - 1,
        status_mb("VmHWM"),
        rss0
    );
    println!(
        "control error: iteration 0 {:.3e}, iteration {} {:.3e}",
        records[0].total_control_error(),
        records.len() - 1,
        records.last().map_or(f64::NAN, |r| r.total_control_error())
    );
    println!("law: {}", run.report.learning);
    Ok(())
}
