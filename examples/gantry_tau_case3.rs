//! Paper case 3 (section 6.3) on the simulated Gantry-Tau: ILC on the tool reference driven by
//! the *measured* tool position (length gauges, ±15 mm range, 0.5 µm noise), two SISO loops.
//! Same design procedure as case 2 with the gauges as the output: L = 0.9 T̂⁻¹, Q the highest
//! cutoff up to 30 Hz that keeps eq. 8 below 0.95 on independent data. The path is checked to
//! stay inside the gauges' range before any trial.
//!
//! `cargo run --release --example gantry_tau_case3 -- --out out/case3 --seed 1`

use gantry_tau::cases::{CASE3, shipped};

mod common;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/case3")?;
    common::run_gantry_case(&shipped(CASE3, seed), &out)?;
    println!("\npaper Table 3, case 3: X 10.3 %, Y 24.9 %");
    Ok(())
}
