//! The simulated Gantry-Tau against the paper's observations of its robot, one test each, with
//! the figure and the tolerance (`examples/calibrate.rs` prints the same numbers). Table 3 is
//! not here: it is the prediction these make (`cargo run --release --example table3`).

use gantry_tau::cases::{CASE1, Setup, shipped};
use gantry_tau::{GantryTauConfig, GantryTauSim, LAG_TOML, evidence, path};
use std::path::Path;

fn sim(seed: u64) -> GantryTauSim {
    GantryTauSim::default_robot(seed)
}

/// Section 3.5 / Fig. 6: without ILC "the maximum cart-position error … is of the order of one
/// millimetre" at 100 mm/s (the shipped feedforward pole is calibrated for 1.0 mm; each cart
/// errs, none follows its reference exactly). The loops alone, without the controller's
/// feedforward (the old parameters), lag 8-17 mm behind.
#[test]
fn the_nominal_cart_error_is_of_the_order_of_a_millimetre() {
    let path = path::default_path();
    let e = evidence::nominal_cart_error(&mut sim(1), &path).unwrap();
    let largest = e.iter().copied().fold(0.0, f64::max);
    assert!((0.9e-3..=1.1e-3).contains(&largest), "largest {largest} m");
    assert!(e.iter().all(|v| *v >= 0.3e-3), "every cart errs: {e:?}");
    let lag = GantryTauConfig::from_toml_str(LAG_TOML, Path::new("gantry_tau_lag.toml")).unwrap();
    let e = evidence::nominal_cart_error(&mut GantryTauSim::new(lag, 1).unwrap(), &path).unwrap();
    assert!(
        e.iter().copied().fold(0.0, f64::max) > 5e-3,
        "the lagging variant: {e:?}"
    );
}

/// Eq. 9 / Fig. 7: five identical experiments; of cart 3's deviations from their mean "the
/// majority of samples are within 0.01 mm and the maximum value (0.04 mm)". The simulation
/// reaches the maximum within 25 % on several seeds (σ is calibrated on seed 1).
#[test]
fn five_identical_experiments_repeat_as_in_eq9() {
    let path = path::default_path();
    for seed in [1, 2, 3] {
        let (within, max) = evidence::repeatability(&mut sim(seed), &path, 5, 2).unwrap();
        assert!(within > 0.5, "seed {seed}: only {:.0} % within 0.01 mm", within * 100.0);
        assert!((0.03e-3..=0.05e-3).contains(&max), "seed {seed}: max {max} m");
    }
}

/// Fig. 8: the kinematic estimate `yc` errs by up to ≈ 0.3 mm in Y (the robot's flexible
/// direction), much less in X; the complementary filter (case 2's estimate) errs less than it
/// in Y.
#[test]
fn the_estimation_errors_are_those_of_fig8() {
    let path = path::default_path();
    let [x, y] = evidence::kinematic_estimate_error(&mut sim(1), &path).unwrap();
    assert!((0.25e-3..=0.35e-3).contains(&y), "yc error in Y {y} m");
    assert!(y >= 3.0 * x, "X {x} m against Y {y} m");
    let dir = tempfile::tempdir().unwrap();
    let mut spec = shipped(gantry_tau::cases::CASE2, 1);
    spec.engine.iterations = 1;
    let run = gantry_tau::cases::run_case(&spec, dir.path(), Default::default()).unwrap();
    let k0 = &run.report.iterations[0];
    let rms_y = k0.estimate_error_rms["y"];
    let table = ilc_core::report::SignalTable::read(&dir.path().join("signals/iter_0.csv")).unwrap();
    let (zhat, z) = (
        table.column("zhat.y [m]").unwrap(),
        table.column("truth.y [m]").unwrap(),
    );
    let peak = zhat.iter().zip(z).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(
        peak < 0.5 * y && peak > 0.02e-3,
        "complementary filter peak {peak} m against yc {y} m"
    );
    assert!(rms_y < peak, "RMS {rms_y} m");
}

/// Eq. 20: identified the paper's way (PRBS on the motor references, a first-order model with
/// delay), every motor is `q⁻⁵ 0.03 / (1 − 0.97 q⁻¹)`: delay 5 samples, pole 0.97 ± 0.005,
/// unit DC gain within 3 %. The feedforward changes nothing here: the ILC input, and the
/// identification's PRBS with it, come in after the planner.
#[test]
fn the_motor_loops_identify_as_eq20() {
    let setup = Setup::default();
    let robot = setup.robot().unwrap();
    let (design, _) = ilc_experiment::check(&shipped(CASE1, 1), &robot, &setup.path).unwrap();
    for (name, m) in design.identified.channels.iter().zip(&design.identified.models) {
        assert_eq!(m.shift(), -5, "{name}: delay");
        assert_eq!(m.a().len(), 2, "{name}: first order, {:?}", m.a());
        let pole = -m.a()[1] / m.a()[0];
        assert!((pole - 0.97).abs() <= 0.005, "{name}: pole {pole}");
        let dc = m.b().iter().sum::<f64>() / m.a().iter().sum::<f64>();
        assert!((dc - 1.0).abs() <= 0.03, "{name}: DC gain {dc}");
    }
}

/// Table 2: the estimators model each axis's dominant mode, read off the parameters: X 10.5 Hz
/// (the hammer in Y excites it in X), Y 11.6 Hz (11.4–11.9 Hz), Y far more flexible than X.
#[test]
fn the_estimators_model_the_dominant_modes_of_table2() {
    let cfg = GantryTauConfig::default_config();
    let (x, y) = (
        gantry_tau::dominant_mode(&cfg, 0).unwrap(),
        gantry_tau::dominant_mode(&cfg, 1).unwrap(),
    );
    assert_eq!((x.frequency_hz, y.frequency_hz), (10.5, 11.6));
    assert!(y.coupling > 5.0 * x.coupling, "X {} Y {}", x.coupling, y.coupling);
}
