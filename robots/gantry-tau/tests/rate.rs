//! No sample rate is built in: the Gantry-Tau configured at 500 Hz (a config change only: the
//! sample time, the loop delay in samples, the poles for the same time constants) identifies its
//! loops at that rate, designs Q and checks eq. 8 in Hz at that rate, and runs.

use gantry_tau::{DEFAULT_TOML, GantryTauPlugin};
use ilc_core::StopReason;
use ilc_experiment::{Controlled, ExperimentSpec, LawChoice, RobotPlugin, RunOptions};

#[test]
fn the_robot_at_500_hz_identifies_designs_and_runs() {
    let dir = tempfile::tempdir().unwrap();
    let text = DEFAULT_TOML
        .replace("sample_time_s = 0.004", "sample_time_s = 0.002")
        .replace("delay_samples = 5 ", "delay_samples = 10")
        .replace("design_pole = 0.97 ", "design_pole = 0.98489")
        .replace(
            "true_poles = [0.970, 0.970, 0.970]",
            "true_poles = [0.98489, 0.98489, 0.98489]",
        )
        .replace("feedforward_pole = 0.96782", "feedforward_pole = 0.98378");
    for key in [
        "sample_time_s = 0.002",
        "delay_samples = 10",
        "design_pole = 0.98489",
        "0.98489]",
        "feedforward_pole = 0.98378",
    ] {
        assert!(text.contains(key), "the config change {key} applied");
    }
    let config = dir.path().join("gantry_tau_500hz.toml");
    std::fs::write(&config, text).unwrap();
    let robot = GantryTauPlugin.load(Some(&config)).unwrap();
    assert_eq!(robot.sample_time_s(), 0.002);
    let path = robot.default_path();
    assert_eq!(path.len(), 3000, "6 s at 500 Hz");

    let mut spec = ExperimentSpec::new(Controlled::MotorAngles, 1);
    spec.law = LawChoice::ModelInverse {
        gamma: 0.9,
        q_cutoff_hz: Some(10.0),
    };
    spec.engine.iterations = 3;
    let run = ilc_experiment::run(&spec, robot.as_ref(), &path, dir.path(), RunOptions::default(), &mut ()).unwrap();

    // The loops as configured: 10 samples of delay (20 ms), and each cart loop's response (its
    // true pole: the same time constants as at 250 Hz) up to 5 Hz within 10 % (the 4 s of
    // PRBS at 500 Hz carry little below 1 Hz, where the non-repeatable disturbance of eq. 9
    // lives: 5 % held before it was calibrated on Fig. 7, at a quarter of today's σ).
    for (m, pole) in run.design.identified.models.iter().zip([0.98489; 3]) {
        let design = ilc_dsp::TransferOperator::new(&[1.0 - pole], &[1.0, -pole], -10).unwrap();
        assert_eq!(m.shift(), -10, "{m:?}");
        for f in [0.5, 1.0, 2.0, 5.0] {
            let (got, want) = (m.response_at(f, 500.0), design.response_at(f, 500.0));
            assert!((got - want).norm() < 0.10 * want.norm(), "{f} Hz: {got} vs {want}");
        }
    }
    // eq. 8 over 0..250 Hz, and the zero-phase Q (|B|², 2nd order) at half power at 10 Hz.
    for (_, c) in &run.design.criteria {
        assert!((c.freq_hz.last().unwrap() - 250.0).abs() < 1e-9);
        let i = c.freq_hz.iter().position(|f| *f >= 10.0).unwrap();
        let (f0, f1) = (c.freq_hz[i - 1], c.freq_hz[i]);
        let (q0, q1) = (c.q_magnitude[i - 1], c.q_magnitude[i]);
        let q10 = q0 + (q1 - q0) * (10.0 - f0) / (f1 - f0);
        assert!((q10 - 0.5).abs() < 0.01, "|Q(10 Hz)| = {q10}");
    }
    assert!(run.design.stability.satisfied);
    assert_eq!(run.result.stop, StopReason::Completed);
    assert_eq!(run.report.sample_time, 0.002);
    for (c, m) in run.result.records[3].motor_error_percent.iter().enumerate() {
        assert!(*m < 20.0, "motor {}: {m} % of iteration 0 after 3 iterations", c + 1);
    }
}
