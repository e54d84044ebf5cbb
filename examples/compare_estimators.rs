//! Compares tool-position estimators on the simulated Gantry-Tau's default path (paper Fig. 8):
//! `yc` alone, the complementary filter (eq. 10, cutoff tuned on a separate trial), the Kalman
//! filter and RTS smoother, and the EKF / EKS through the kinematics — RMS and max error per axis
//! against the truth over seeds N, N+1, N+2, and runtime per trial. Same code path as
//! `ilc compare-estimators` (`ilc::experiment::compare_estimators`, for any robot).
//!
//! `cargo run --release --example compare_estimators -- --out out/estimators --seed 1`

use gantry_tau::GantryTau;
use ilc::experiment::{Robot, compare_estimators, compare_table as table};

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/estimators")?;
    let robot = GantryTau::shipped();
    let comparison = compare_estimators(&robot, &robot.default_path(), &[seed, seed + 1, seed + 2], &out)?;
    print!("{}", table(&comparison.summary));
    println!(
        "wrote {} (+ estimation_error.csv, estimation_error.svg)",
        out.join("estimators.json").display()
    );
    Ok(())
}
