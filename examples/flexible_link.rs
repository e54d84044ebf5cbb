//! The paper's three cases on a robot that shares nothing with the Gantry-Tau but the traits:
//! the flexible link (`robots/flexible-link`, URDF + rapier3d-f64), where estimation-based ILC
//! began (motor angle + arm acceleration). The tip swings ±0.3 rad twice; the arm bends.
//!
//! - `DIR/case1`: ILC on the motor angle, `ε = θ_ref − θm`;
//! - `DIR/case2`: ILC on the tip position Y estimated by the complementary filter (motor angle
//!   through the rigid kinematics + tip accelerometer, cutoff tuned on a separate trial);
//! - `DIR/case3`: ILC on the tip position Y measured by the camera.
//!
//! Each identifies its loop from PRBS trials (output-error, order by cross-validation), uses
//! L = 0.9 Ĝ⁻¹ and the highest Q cutoff whose eq. 8 stays below 0.95 on an independent
//! identification, and writes the usual `report.json`, CSV and an error-reduction plot.
//!
//! `cargo run --release --example flexible_link -- --out out/flexible_link --seed 1`

use flexible_link::cases::run_cases;
use ilc::core::IterationRecord;
use ilc::core::report::table3;
use ilc::core::svg::{Series, line_plot};
use std::path::Path;

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/flexible_link")?;
    let (cutoff, outcomes) = run_cases(&out, seed)?;
    let chain = flexible_link::Chain::default_chain();
    println!(
        "flexible link: {} segments, {:.3} m; complementary cutoff {cutoff} Hz (tuned on a separate trial)",
        chain.segments().len(),
        chain.length()
    );
    println!("case    identified (order, delay, fit %)   Q (Hz)  eq. 8   tip Y % at k = 10  mean 5-10");
    for c in &outcomes {
        let last = c.result.records.last().ok_or("no iteration")?;
        println!(
            "{:<7} ({}, {}, {:.1})                 {:>6} {:>6.3} {:>12.2} {:>10.2}",
            c.name,
            c.model.a().len() - 1,
            -c.model.shift(),
            c.fit_percent,
            c.q_cutoff_hz,
            c.eq8,
            last.tool_error_percent["y"],
            table3(&c.result.records)["y"]
        );
        plot(&out.join(&c.name), &c.name, &c.result.records)?;
    }
    println!("reports in {}/case{{1,2,3}}/report.json", out.display());
    Ok(())
}

fn plot(dir: &Path, name: &str, records: &[IterationRecord]) -> Result<(), Box<dyn std::error::Error>> {
    let k: Vec<f64> = records.iter().map(|r| r.k as f64).collect();
    let tip: Vec<f64> = records.iter().map(|r| r.tool_error_percent["y"]).collect();
    let motor: Vec<f64> = records
        .iter()
        .map(|r| r.motor_error_percent.first().copied().unwrap_or(f64::NAN))
        .collect();
    let svg = line_plot(
        &format!("flexible link {name}: error in % of iteration 0"),
        "iteration k",
        "error 2-norm (% of k = 0)",
        &[
            Series {
                label: "tip Y (eq. 18)",
                x: &k,
                y: &tip,
            },
            Series {
                label: "motor angle (eq. 17)",
                x: &k,
                y: &motor,
            },
        ],
    );
    std::fs::write(dir.join("error_reduction.svg"), svg)?;
    Ok(())
}
