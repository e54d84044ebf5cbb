//! The paper's case-1 learning law (eqs. 20–22) on three simulated motor loops whose true poles
//! (0.965, 0.970, 0.975) differ from the identified model Gm (0.97): eq. 8 is checked on the
//! model, then 10 ILC iterations run on the mismatched loops.
//!
//! `cargo run --release --example motor_loops -- --out out/motor_loops --seed 1`

use ilc::core::report::{Report, RunLabels, SignalCsvWriter, write_iterations_csv};
use ilc::core::*;
use ilc::dsp::{TransferOperator, frequency_grid};
use ilc::learn::{Criterion, QLearning};

const TS: f64 = 0.004;
const N: usize = 1500;

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/motor_loops")?;
    let names = ["theta_m1", "theta_m2", "theta_m3"];
    // Motor references of a go-and-return move (rad): cart travel / gear ratio.
    let rm = Signals::new(
        TS,
        names
            .iter()
            .zip([3.2, 3.0, 7.6])
            .map(|(n, amp)| {
                let v = (0..N)
                    .map(|i| amp * (std::f64::consts::PI * i as f64 / (N - 1) as f64).sin().powi(2))
                    .collect();
                Channel::new(*n, "rad", v)
            })
            .collect(),
    )?;
    let mut problem = Problem::tracking(rm.clone(), InjectionPoint::MotorReference);
    problem.motor_reference = Some(rm);

    let model = TransferOperator::new(&[0.03], &[1.0, -0.97], -5)?;
    let mut law = QLearning::p_type(0.9, 5, Some((2, 10.0)), 1.0 / TS)?;
    let stability =
        Criterion::siso(law.q(), law.l(), &model, &frequency_grid(4000, 1.0 / TS), 1.0 / TS).stability(0.95);
    println!(
        "eq. 8 on the model: max |Q(1 - L Gm)| = {:.4} at {:.2} Hz (< {}: {})",
        stability.max_magnitude, stability.argmax_hz, stability.threshold, stability.satisfied
    );
    if !stability.satisfied {
        return Err("the design violates eq. 22".into());
    }

    let loops = [0.965, 0.970, 0.975]
        .iter()
        .map(|p| TransferOperator::new(&[1.0 - p], &[1.0, -p], -5))
        .collect::<Result<Vec<_>, _>>()?;
    let layout = names.iter().map(|n| ChannelSpec::new(*n, "rad")).collect();
    // Encoder-level noise on the measured angles (rad).
    let mut plant = LtiPlant::new(loops, layout, TS, 1e-4, seed);
    let mut estimator = MeasuredChannels::same_names(names);
    std::fs::create_dir_all(&out)?;
    let engine = Engine::new(problem.clone(), EngineConfig::default())?.with_checkpoint(out.join("checkpoint.json"));
    let result = engine.run(&mut plant, &mut estimator, &mut law, &mut SignalCsvWriter::new(&out))?;

    println!("\n  k   motor 1 %   motor 2 %   motor 3 %   (eq. 17)");
    for r in &result.records {
        let m = &r.motor_error_percent;
        println!("{:>3} {:>11.2} {:>11.2} {:>11.2}", r.k, m[0], m[1], m[2]);
    }
    let labels = RunLabels {
        robot: "motor-loops".into(),
        case: "case1".into(),
        estimator: estimator.name(),
        learning: law.name(),
        seed,
    };
    let path = Report::new(labels, &problem, &result, Some(stability)).write(&out)?;
    write_iterations_csv(&out, &result.records)?;
    println!("\nstop: {:?}; report: {}", result.stop, path.display());
    Ok(())
}
