//! Paper case 1 (section 6.1) on the simulated Gantry-Tau: ILC on the motor angle references,
//! `ε = rm − θm` in three SISO loops, L = 0.9 q^5, Q = 2nd-order Butterworth 10 Hz zero-phase,
//! designed on the identified model Gm (eq. 20) and checked with eq. 22 before any trial.
//! The tool error (eq. 18) comes from the simulation's ground truth.
//!
//! `cargo run --release --example gantry_tau_case1 -- --out out/case1 --seed 1`

use gantry_tau::{GantryTauSim, MOTOR_CHANNELS, path};
use ilc::core::report::{Report, RunLabels, SignalCsvWriter, write_iterations_csv};
use ilc::core::*;
use ilc::dsp::{TransferOperator, frequency_grid};
use ilc::learn::{Criterion, QLearning};

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/case1")?;
    let mut robot = GantryTauSim::default_robot(seed);
    let fs = 1.0 / robot.config().sample_time_s;
    let r = path::default_path();
    let rm = robot.motor_reference(&r)?;
    let problem = Problem {
        reference: r.clone(),
        injection: InjectionPoint::MotorReference,
        target: rm.clone(),
        tool_reference: Some(r.select(&["x", "y"])?),
        motor_reference: Some(rm),
    };

    let servo = &robot.config().servo;
    let p = servo.design_pole;
    let gm = TransferOperator::new(&[1.0 - p], &[1.0, -p], -(servo.delay_samples as i64))?;
    let mut law = QLearning::p_type(0.9, 5, Some((2, 10.0)), fs)?;
    let stability = Criterion::siso(law.q(), law.l(), &gm, &frequency_grid(4000, fs), fs).stability(0.95);
    println!(
        "eq. 22 on Gm: max |Q(1 - L Gm)| = {:.4} at {:.2} Hz (< 0.95: {})",
        stability.max_magnitude, stability.argmax_hz, stability.satisfied
    );
    if !stability.satisfied {
        return Err("the design violates eq. 22; refusing to run".into());
    }

    std::fs::create_dir_all(&out)?;
    let mut estimator = MeasuredChannels::same_names(MOTOR_CHANNELS);
    let engine = Engine::new(problem.clone(), EngineConfig::default())?.with_checkpoint(out.join("checkpoint.json"));
    let result = engine.run(&mut robot, &mut estimator, &mut law, &mut SignalCsvWriter::new(&out))?;

    println!("\n  k   cart 1 %   cart 2 %   cart 3 %  (eq. 17)    tool X %   tool Y %  (eq. 18)");
    for rec in &result.records {
        let m = &rec.motor_error_percent;
        let t = &rec.tool_error_percent;
        println!(
            "{:>3} {:>10.2} {:>10.2} {:>10.2} {:>21.2} {:>10.2}",
            rec.k, m[0], m[1], m[2], t["x"], t["y"]
        );
    }
    let labels = RunLabels {
        robot: "gantry-tau".into(),
        case: "case1".into(),
        estimator: estimator.name(),
        learning: law.name(),
        seed,
    };
    let report = Report::new(labels, &problem, &result, Some(stability));
    let file = report.write(&out)?;
    write_iterations_csv(&out, &result.records)?;
    println!(
        "\nTable 3 (mean of eq. 18, iterations 5-10): X {:.1} %, Y {:.1} %   (paper case 1: X 13.3 %, Y 36.1 %)",
        report.table3["x"], report.table3["y"]
    );
    println!("stop: {:?}; report: {}", result.stop, file.display());
    Ok(())
}
