//! The simulated Gantry-Tau: bit-for-bit repeatable per seed, noise with the configured σ,
//! modal frequencies recovered from a pulse response, gauges flagged outside their range,
//! unsafe commands refused (the paper's observations of its robot: `tests/paper.rs`).

use gantry_tau::{GantryTauSim, path};
use ilc_core::*;
use nalgebra::{Matrix3, Vector3};

fn command(k: usize, reference: &Signals) -> TrialCommand {
    TrialCommand {
        iteration: k,
        reference: reference.clone(),
        input: Signals::zeros(reference.sample_time_s(), &[("x", "m"), ("y", "m")], reference.len()).unwrap(),
        injection: InjectionPoint::ToolReference,
    }
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

#[test]
fn same_seed_same_trial_bit_for_bit() {
    let r = path::default_path();
    let a = GantryTauSim::default_robot(9).run_trial(&command(3, &r)).unwrap();
    let b = GantryTauSim::default_robot(9).run_trial(&command(3, &r)).unwrap();
    assert_eq!(a, b);
    let c = GantryTauSim::default_robot(10).run_trial(&command(3, &r)).unwrap();
    assert_ne!(a.measured, c.measured);
}

#[test]
fn sensor_noise_has_the_configured_sigma() {
    let r = path::default_path();
    let mut sim = GantryTauSim::default_robot(4);
    let a = sim.run_trial(&command(0, &r)).unwrap();
    let b = GantryTauSim::default_robot(5).run_trial(&command(0, &r)).unwrap();
    // Two independent trials: the accelerometer difference is noise (σ√2) plus a negligible
    // change of the true acceleration.
    let diff: Vec<f64> = a
        .measured
        .get("acc_y")
        .unwrap()
        .iter()
        .zip(b.measured.get("acc_y").unwrap())
        .map(|(x, y)| x - y)
        .collect();
    let sigma = std_dev(&diff) / 2f64.sqrt();
    assert!((sigma - 0.07).abs() < 0.07 * 0.15, "accelerometer σ = {sigma}");
    // Gauge minus true position is exactly the gauge noise.
    let t = a.truth.as_ref().unwrap();
    let gdiff: Vec<f64> = a
        .measured
        .get("gauge_x")
        .unwrap()
        .iter()
        .zip(t.get("x").unwrap())
        .map(|(g, x)| g - x)
        .collect();
    let sigma = std_dev(&gdiff);
    assert!((sigma - 0.5e-6).abs() < 0.5e-6 * 0.15, "gauge σ = {sigma}");
    // The motor angles are quantised to 2π / 2^17.
    let q = 2.0 * std::f64::consts::PI / 131072.0;
    assert!(
        a.measured
            .get("theta_m1")
            .unwrap()
            .iter()
            .all(|v| ((v / q) - (v / q).round()).abs() < 1e-6)
    );
}

#[test]
fn modal_frequencies_are_recovered_from_a_pulse_response() {
    // A 1-sample spike of the tool reference acts like a hammer blow through the servo loops.
    let mut r = Signals::new(
        0.004,
        vec![
            Channel::new("x", "m", vec![1.367; 1500]),
            Channel::new("y", "m", vec![-0.878; 1500]),
            Channel::new("z", "m", vec![0.55; 1500]),
        ],
    )
    .unwrap();
    for ch in ["x", "y", "z"] {
        r.get_mut(ch).unwrap()[10] += 0.002;
    }
    let mut sim = GantryTauSim::default_robot(1);
    let cfg = sim.config().clone();
    let d = sim.run_trial(&command(0, &r)).unwrap();
    let t = d.truth.unwrap();
    // Project the deflection onto the modal coordinates (mode shapes are independent).
    let shapes = Matrix3::from_columns(
        &cfg.modes
            .iter()
            .map(|m| Vector3::from(m.shape).normalize())
            .collect::<Vec<_>>(),
    );
    let inv = shapes.try_inverse().unwrap();
    let (dx, dy, dz) = (t.get("dx").unwrap(), t.get("dy").unwrap(), t.get("dz").unwrap());
    let start = 60; // after the servo has passed the pulse on
    for (k, mode) in cfg.modes.iter().enumerate() {
        let eta: Vec<f64> = (start..1500)
            .map(|i| (inv * Vector3::new(dx[i], dy[i], dz[i]))[k])
            .collect();
        // Peak of |DFT| on a 0.005 Hz grid from 3 to 20 Hz.
        let peak = (0..3400)
            .map(|j| 3.0 + 0.005 * j as f64)
            .map(|f| {
                let w = 2.0 * std::f64::consts::PI * f * 0.004;
                let (re, im) = eta.iter().enumerate().fold((0.0, 0.0), |(a, b), (i, v)| {
                    (a + v * (w * i as f64).cos(), b - v * (w * i as f64).sin())
                });
                (re * re + im * im, f)
            })
            .fold((0.0, 0.0), |best, x| if x.0 > best.0 { x } else { best })
            .1;
        let rel = (peak - mode.frequency_hz).abs() / mode.frequency_hz;
        assert!(rel < 0.02, "mode {}: {peak} Hz vs {} Hz", k + 1, mode.frequency_hz);
    }
}

#[test]
fn gauges_outside_their_range_read_nan() {
    let mut r = path::default_path();
    // 25 mm off the gauge centre in X: beyond the ±15 mm range; Y stays in range.
    r.get_mut("x").unwrap().iter_mut().for_each(|x| *x += 0.025);
    let d = GantryTauSim::default_robot(1).run_trial(&command(0, &r)).unwrap();
    assert!(d.measured.get("gauge_x").unwrap().iter().all(|v| v.is_nan()));
    assert!(d.measured.get("gauge_y").unwrap().iter().all(|v| v.is_finite()));
    // A case-3 estimator refuses the invalid readings instead of passing them on.
    let mut est = MeasuredChannels::new([("x", "gauge_x"), ("y", "gauge_y")]);
    let err = est.estimate(&command(0, &r), &d.measured).unwrap_err();
    assert!(err.to_string().contains("not finite"), "{err}");
}

#[test]
fn unsafe_commands_are_refused_with_the_sample() {
    let mut r = path::default_path();
    r.get_mut("z").unwrap()[700] = 3.0; // out of reach
    let err = GantryTauSim::default_robot(1).run_trial(&command(0, &r)).unwrap_err();
    match err {
        PlantError::Refused { sample, reason } => {
            assert_eq!(sample, 700);
            assert!(reason.contains("chain 1"), "{reason}");
        }
        other => panic!("{other}"),
    }
    // A motor-reference input that drives cart 3 past its stroke.
    let r = path::default_path();
    let mut u = Signals::zeros(
        0.004,
        &[("theta_m1", "rad"), ("theta_m2", "rad"), ("theta_m3", "rad")],
        r.len(),
    )
    .unwrap();
    u.get_mut("theta_m3").unwrap()[900] = 300.0; // +1.5 m of cart travel
    let cmd = TrialCommand {
        iteration: 0,
        reference: r,
        input: u,
        injection: InjectionPoint::MotorReference,
    };
    let err = GantryTauSim::default_robot(1).run_trial(&cmd).unwrap_err();
    assert!(matches!(err, PlantError::Refused { sample: 900, .. }), "{err}");
    assert!(err.to_string().contains("cart 3"));
}

/// Local maxima of |DFT|² of `x` (mean removed) on a 0.01 Hz grid in 3–20 Hz, largest first.
fn spectral_peaks(x: &[f64], ts: f64) -> Vec<(f64, f64)> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let grid: Vec<f64> = (0..1700).map(|j| 3.0 + 0.01 * j as f64).collect();
    let power: Vec<f64> = grid
        .iter()
        .map(|f| {
            let w = 2.0 * std::f64::consts::PI * f * ts;
            let (re, im) = x.iter().enumerate().fold((0.0, 0.0), |(a, b), (i, v)| {
                (
                    a + (v - mean) * (w * i as f64).cos(),
                    b - (v - mean) * (w * i as f64).sin(),
                )
            });
            re * re + im * im
        })
        .collect();
    let mut peaks: Vec<(f64, f64)> = (1..grid.len() - 1)
        .filter(|&i| power[i] > power[i - 1] && power[i] > power[i + 1])
        .map(|i| (power[i], grid[i]))
        .collect();
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    peaks
}

#[test]
fn hammer_tests_show_the_modal_frequencies_of_table_2() {
    let sim = GantryTauSim::default_robot(3);
    let near = |f: f64, want: f64| (f - want).abs() / want < 0.02;
    // X direction: the 7.4 and 10.5 Hz modes dominate the X acceleration.
    let a = sim.hammer_test([1.0, 0.0, 0.0], 10.0, 1000, 0).unwrap();
    let peaks = spectral_peaks(a.get("acc_x").unwrap(), 0.004);
    let top: Vec<f64> = peaks.iter().take(2).map(|p| p.1).collect();
    assert!(
        top.iter().any(|f| near(*f, 7.4)) && top.iter().any(|f| near(*f, 10.5)),
        "X peaks {top:?}"
    );
    // Y direction: the 11.6 Hz mode dominates.
    let a = sim.hammer_test([0.0, 1.0, 0.0], 10.0, 1000, 1).unwrap();
    let peaks = spectral_peaks(a.get("acc_y").unwrap(), 0.004);
    assert!(near(peaks[0].1, 11.6), "Y peak {:?}", peaks[0]);
    // A zero direction is an error, not NaN.
    assert!(sim.hammer_test([0.0, 0.0, 0.0], 10.0, 100, 0).is_err());
}
