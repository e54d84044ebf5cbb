//! The evidence behind the simulated Gantry-Tau's calibrated parameters, regenerated: each of
//! the paper's observations of its robot (eq. 20, Fig. 6's nominal error, eq. 9 / Fig. 7,
//! Fig. 8, Table 2) measured on the shipped parameters, and the feedforward pole solved again
//! from the nominal error. Table 3 is not used: it is the prediction (`--example table3`).
//!
//! `cargo run --release --example calibrate`

use gantry_tau::{GantryTauConfig, GantryTauSim, evidence, path};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = GantryTauConfig::default_config();
    let path = path::default_path();
    let mut sim = GantryTauSim::new(cfg.clone(), 1)?;
    let nominal = evidence::nominal_cart_error(&mut sim, &path)?;
    println!(
        "nominal cart error, k = 0 (paper: the largest \"of the order of one millimetre\"): {:.3} / {:.3} / {:.3} mm",
        nominal[0] * 1e3,
        nominal[1] * 1e3,
        nominal[2] * 1e3
    );
    let pff = evidence::calibrate_feedforward_pole(&cfg, &path, 1.0e-3)?;
    println!(
        "feedforward pole for a largest nominal cart error of 1.0 mm: {pff:.5} (shipped {:?})",
        cfg.servo.feedforward_pole
    );
    let (within, max) = evidence::repeatability(&mut sim, &path, 5, 2)?;
    println!(
        "eq. 9, cart 3, five experiments (paper: the majority within 0.01 mm, max 0.04 mm): {:.0} % within 0.01 mm, max {:.4} mm",
        within * 100.0,
        max * 1e3
    );
    let std = evidence::calibrate_disturbance(&cfg, &path, 0.04e-3)?;
    println!(
        "disturbance σ for a largest eq. 9 deviation of 0.04 mm: {std:.6} rad (shipped {})",
        cfg.servo.disturbance_std_rad
    );
    let yc = evidence::kinematic_estimate_error(&mut sim, &path)?;
    println!(
        "Fig. 8, kinematic estimate yc - z (paper: up to ≈ 0.3 mm in Y, less in X): X {:.3} mm, Y {:.3} mm",
        yc[0] * 1e3,
        yc[1] * 1e3
    );
    let scale = evidence::calibrate_mode_gain_scale(&cfg, &path, 0.3e-3)?;
    println!(
        "mode gain factor for a largest yc error in Y of 0.3 mm: {scale:.4} (gains {:?} × it)",
        cfg.modes.iter().map(|m| m.gain).collect::<Vec<_>>()
    );
    Ok(())
}
