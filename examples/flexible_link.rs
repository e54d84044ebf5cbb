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
//! identification, and writes the usual `report.json`, `design.json`, CSV and plots.
//!
//! `cargo run --release --example flexible_link -- --out out/flexible_link --seed 1`

use flexible_link::cases::run_cases;
use ilc::core::report::table3;

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/flexible_link")?;
    let outcomes = run_cases(&out, seed)?;
    let chain = flexible_link::Chain::default_chain();
    println!(
        "flexible link: {} segments, {:.3} m",
        chain.segments().len(),
        chain.length()
    );
    println!("case    identified (order, delay, fit %)   Q (Hz)  eq. 8   tip Y % at k = 10  mean 5-10  estimator");
    for c in &outcomes {
        let name = c.spec.controlled.case();
        let last = c.result.records.last().ok_or("no iteration")?;
        let (m, fit) = (&c.design.identified.models[0], c.design.identified.fit_percent[0]);
        println!(
            "{:<7} ({}, {}, {:.1})                 {:>6} {:>6.3} {:>12.2} {:>10.2}  {}",
            name,
            m.a().len() - 1,
            -m.shift(),
            fit,
            c.design.q_cutoff_hz.map_or("-".into(), |q| q.to_string()),
            c.design.stability.max_magnitude,
            last.tool_error_percent["y"],
            table3(&c.result.records)["y"],
            c.design.estimator
        );
        common::figures(c, &out.join(name))?;
    }
    println!("reports in {}/case{{1,2,3}}/report.json", out.display());
    Ok(())
}
