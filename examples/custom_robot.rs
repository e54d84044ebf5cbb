//! A new robot in one file (README "Adding a robot"): the two-link planar arm of
//! `robots/planar-arm/src/lib.rs` — its kinematics, its simulated plant (servo loops, a 9 Hz tip
//! mode, encoders, a tip accelerometer) and its registration — run through the framework's one
//! pipeline: PRBS identification through the complementary filter, L = 0.9 T̂⁻¹, Q the highest
//! cutoff that passes eq. 8 on independent data, ten iterations, the report and the plots.
//! The same robot gets the whole command line from its three-line `main.rs`
//! (`cargo run -p planar-arm -- run robots/planar-arm/experiments/case2.toml`).
//!
//! `cargo run --release --example custom_robot -- --out out/custom_robot --seed 1`

use ilc::experiment::plots::table;
use ilc::experiment::{Controlled, EstimatorChoice, ExperimentSpec, RobotPlugin, RunOptions};
use planar_arm::PlanarArmPlugin;

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/custom_robot")?;
    let robot = PlanarArmPlugin.load(None)?;
    // The crossover fixed at 3 Hz (see robots/planar-arm/experiments/case2.toml for why).
    let controlled = Controlled::Estimate {
        estimator: EstimatorChoice::Complementary { cutoff_hz: Some(3.0) },
    };
    let spec = ExperimentSpec::new(controlled, seed);
    let _folder = ilc::experiment::claim_run_folder(&out, "example custom_robot", spec.engine.iterations)?;
    let run = ilc::experiment::run(
        &spec,
        robot.as_ref(),
        &robot.default_path(),
        &out,
        RunOptions::default(),
        &mut (),
    )?;
    print!("{}", table(&run.result.records, run.result.stop));
    let plots = common::figures(&run, &out)?;
    println!(
        "eq. 8 max {:.3} (Q {:?} Hz); report: {}; {} plots",
        run.design.stability.max_magnitude,
        run.design.q_cutoff_hz,
        out.join("report.json").display(),
        plots
    );
    Ok(())
}
