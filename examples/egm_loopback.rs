//! Paper case 2 over ABB EGM: the hardware adapter ([`ilc::egm::EgmPlant`]) drives the
//! simulated EGM controller around the simulated Gantry-Tau through real UDP on 127.0.0.1 —
//! one session per trial, 4 ms cycles, the controller's loop `speed = k (pos_ref − pos) +
//! speed_ref`, the accelerometer and gauges on a second UDP stream aligned by time stamps.
//!
//! The law (model inverse, Q 15 Hz: see below) is designed on the same controller model
//! in-process (identifying in real time over the link takes a minute; on hardware,
//! `ilc run robots/gantry-tau/experiments/case2_egm.toml --egm egm.toml` identifies over the
//! link too, see the README's bring-up).
//! The report's true tool error comes from the simulated controller's truth; the adapter never
//! sees it. Each iteration's link statistics (lost, late, p50/p99 cycle) are in `report.json`.
//!
//! `cargo run --release --example egm_loopback -- --out out/egm --seed 1 [--loss 2] [--iterations 10]`

use gantry_tau::cases::{CASE2, Setup, shipped};
use gantry_tau::egm;
use ilc::core::report::{Report, RunLabels};
use ilc::core::{InjectionPoint, Plant};
use ilc::egm::{Faults, LoopLaw};
use ilc::experiment::plots::write_plots;
use ilc::experiment::{LawChoice, Plants, RunOptions};
use std::path::PathBuf;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (mut out, mut seed, mut loss, mut iterations) = (PathBuf::from("out/egm"), 1, 0.0, 10);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--out" => out = PathBuf::from(value()?),
            "--seed" => seed = value()?.parse()?,
            "--loss" => loss = value()?.parse::<f64>()? / 100.0,
            "--iterations" => iterations = value()?.parse()?,
            other => {
                return Err(format!("unknown argument `{other}` (--out DIR --seed N --loss % --iterations K)").into());
            }
        }
    }
    let setup = Setup::default();
    let mut spec = shipped(CASE2, seed);
    spec.engine.iterations = iterations;
    spec.engine.divergence_factor = 4.0;
    let spec = ilc::experiment::ExperimentSpec {
        label: "case2-egm".into(),
        // Over a link that can hold the reference for a few cycles (a descheduled thread), a
        // 30 Hz Q learns those hiccups into sharp inputs that the 200 m/s² limit then refuses:
        // learn up to 15 Hz. A hiccup still costs a trial a few points; the guard is for
        // divergence, not for that.
        law: LawChoice::ModelInverse {
            gamma: 0.9,
            q_cutoff_hz: Some(15.0),
        },
        ..spec
    };
    let mut adapter = egm::adapter(&setup, "127.0.0.1:0", Some("127.0.0.1:0"))?;
    let faults = Faults {
        loss,
        ..Faults::default()
    };
    let controller =
        egm::simulated_controller(&setup, seed, &adapter, InjectionPoint::ToolReference, faults)?.spawn()?;
    println!(
        "adapter on {} (sensor stream {:?}), simulated controller on {}, {:.1} % loss each way",
        adapter.local_addr()?,
        adapter.sensor_addr(),
        controller.addr(),
        loss * 100.0
    );
    let mut design = egm::controller(&setup, seed + 10, LoopLaw::default())?;
    let _folder = ilc::experiment::claim_run_folder(&out, "example egm_loopback", spec.engine.iterations)?;
    let run = ilc::experiment::run_on(
        &spec,
        &setup.robot()?,
        &setup.path,
        Plants {
            trials: &mut adapter,
            identification: Some(&mut design),
        },
        &out,
        RunOptions::default(),
        &mut (),
    );
    // On failure, say how the controller ended too (it may be the cause).
    let (mut run, truth) = match (run, controller.stop()) {
        (Ok(run), Ok(truth)) => (run, truth),
        (Err(e), Err(c)) => return Err(format!("{e} (simulated controller: {c})").into()),
        (Err(e), Ok(_)) => return Err(e.into()),
        (Ok(_), Err(c)) => return Err(format!("simulated controller: {c}").into()),
    };

    let cycle = adapter.describe().sample_time_s;
    egm::fill_tool_error(
        &mut run.result.records,
        &run.problem.reference,
        adapter.sessions(),
        &truth,
        cycle,
    );
    let labels = RunLabels {
        robot: "gantry-tau (EGM)".into(),
        case: spec.label.clone(),
        estimator: run.design.estimator.clone(),
        learning: run.design.learning.clone(),
        seed,
    };
    run.report = Report::new(labels, &run.problem, &run.result, Some(run.design.stability));
    run.report.write(&out)?;
    ilc::core::report::write_iterations_csv(&out, &run.result.records)?;
    let plots = write_plots(&run, &out)?;

    println!(
        "estimator: {}\nlearning:  {}",
        run.design.estimator, run.design.learning
    );
    println!("  k   tool X %   tool Y %   est. X %   est. Y %   lost  late  period p50/p99 ms  reply p99 ms");
    for r in &run.result.records {
        let g = |m: &ilc::core::PerChannel, a: &str| m.get(a).copied().unwrap_or(f64::NAN);
        let p = |k: &str| r.plant.get(k).copied().unwrap_or(f64::NAN);
        println!(
            "{:>3} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>6} {:>5}      {:.3} / {:.3}        {:.3}",
            r.k,
            g(&r.tool_error_percent, "x"),
            g(&r.tool_error_percent, "y"),
            g(&r.control_error_percent, "x"),
            g(&r.control_error_percent, "y"),
            p("egm_lost"),
            p("egm_late_or_duplicate"),
            p("egm_period_p50_ms"),
            p("egm_period_p99_ms"),
            p("egm_reply_p99_ms"),
        );
    }
    let t3 = &run.report.table3;
    println!(
        "Table 3 (mean of eq. 18 over iterations 5-10): X {:.1} %, Y {:.1} %; {} sessions on the controller; stop: {:?}",
        t3.get("x").copied().unwrap_or(f64::NAN),
        t3.get("y").copied().unwrap_or(f64::NAN),
        truth.len(),
        run.result.stop
    );
    println!("report: {}; plots: {}", out.join("report.json").display(), plots.len());
    Ok(())
}
