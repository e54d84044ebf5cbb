//! Paper case 1 (section 6.1) on the simulated Gantry-Tau: ILC on the motor angle references,
//! `ε = rm − θm` in three SISO loops, Q = 2nd-order Butterworth 10 Hz zero-phase as the paper.
//!
//! Two designs on the same seed, both on the cart loops identified from PRBS trials (≈ the
//! paper's Gm, eq. 20) and checked with eq. 22 on independent data before any trial:
//! - `DIR/` (shipped): L = 0.9 Ĝ⁻¹ (stable model inverse): the motor error falls to 6–14 % of
//!   the 1 mm nominal error by iteration 5, where the non-repeatable disturbance of eq. 9 sets
//!   the floor (the paper: "nearly 2 %", Fig. 9, with its P-type law);
//! - `DIR/paper-p-type/`: the paper's L = 0.9 q⁵ (eq. 21). With Gm's time constant of 33 samples
//!   `|1 − 0.9 q⁵ Gm|` is 0.64 at 1 Hz and 0.85 at 2 Hz, where the error of this path lives, so
//!   it converges by ≈ 0.85 per iteration (35–41 % at k = 5): a property of L and Gm, not of the
//!   simulation.
//!
//! `cargo run --release --example gantry_tau_case1 -- --out out/case1 --seed 1`

use gantry_tau::cases::{CASE1, paper_p_type, shipped};

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/case1")?;
    let shipped = common::run_gantry_case(&shipped(CASE1, seed), &out)?;
    let paper = common::run_gantry_case(&paper_p_type(CASE1, seed), &out.join("paper-p-type"))?;
    let k5 = |r: &ilc::experiment::RunOutcome| r.result.records.get(5).map(|r| r.motor_error_percent.clone());
    println!(
        "\nmotor error (eq. 17) at k = 5: model inverse {:.2?} %, paper's P-type {:.2?} % (paper, Fig. 9: nearly 2 %)",
        k5(&shipped).unwrap_or_default(),
        k5(&paper).unwrap_or_default()
    );
    println!("paper Table 3, case 1: X 13.3 %, Y 36.1 %");
    Ok(())
}
