//! Paper case 2 (section 6.2) on the simulated Gantry-Tau: ILC on the tool reference driven by
//! the tool-position estimate, two SISO loops (X, Y).
//!
//! The design model is the map from the tool reference to the *estimate* (`T = Fu + Fy Tuy`,
//! eq. 8), identified per axis from PRBS trials; L = 0.9 T̂⁻¹ (stable inverse) and Q the highest
//! cutoff up to 30 Hz for which eq. 8 stays below 0.95 on independent data (measured frequency
//! response where coherent). Four runs on the same seed:
//! - `DIR/` (shipped): the paper's complementary filter (eq. 10, cutoff tuned on a separate trial);
//! - `DIR/rts/`: Kalman filter + RTS smoother with each axis's dominant structural mode;
//! - `DIR/eks/`: extended Kalman smoother on the motor angles through the nominal kinematics;
//! - `DIR/norm-optimal/`: complementary filter, lifted norm-optimal ILC on the identified models.
//!
//! `cargo run --release --example gantry_tau_case2 -- --out out/case2 --seed 1`

use gantry_tau::cases::{CASE2, shipped};
use ilc::experiment::{Controlled, EstimatorChoice, ExperimentSpec, LawChoice};
use ilc::learn::NormOptimalWeights;

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/case2")?;
    let t0 = std::time::Instant::now();
    let plain = shipped(CASE2, seed);
    common::run_gantry_case(&plain, &out)?;
    let plain_s = t0.elapsed().as_secs_f64();
    let rts = ExperimentSpec {
        controlled: Controlled::Estimate {
            estimator: EstimatorChoice::Rts,
        },
        label: "case2-rts".into(),
        ..plain.clone()
    };
    common::run_gantry_case(&rts, &out.join("rts"))?;
    let eks = ExperimentSpec {
        controlled: Controlled::Estimate {
            estimator: EstimatorChoice::Eks,
        },
        label: "case2-eks".into(),
        ..plain.clone()
    };
    common::run_gantry_case(&eks, &out.join("eks"))?;
    let norm_optimal = ExperimentSpec {
        law: LawChoice::NormOptimal {
            weights: NormOptimalWeights {
                error: 1.0,
                input: 1e-4,
                change: 1e-3,
            },
        },
        label: "case2-norm-optimal".into(),
        ..plain
    };
    common::run_gantry_case(&norm_optimal, &out.join("norm-optimal"))?;
    println!("\npaper Table 3, case 2: X 12.6 %, Y 23.9 %; plain case 2 took {plain_s:.2} s");
    Ok(())
}
