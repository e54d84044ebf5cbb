//! System identification: PRBS properties, ARX / output-error recovery of known systems from
//! noisy data, delay estimation, bad data, and the Gantry-Tau cart loops identified from one
//! PRBS trial each (the paper's Gm: delay 5 samples, pole ≈ 0.97).

use gantry_tau::{GantryTauSim, MOTOR_CHANNELS};
use ilc::core::{Channel, InjectionPoint, Signals};
use ilc::dsp::TransferOperator;
use ilc::ident::{
    Experiment, IdentError, Structure, arx, estimate_delay, identify, nrmse_fit, output_error, output_error_pem, prbs,
};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, Normal};

fn noise(n: usize, std: f64, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let d = Normal::new(0.0, std).unwrap();
    (0..n).map(|_| d.sample(&mut rng)).collect()
}

#[test]
fn prbs_is_maximum_length_for_every_register() {
    for bits in 2..=16u32 {
        let s = prbs(bits, 1, 1.0, 12345).unwrap();
        let period = (1usize << bits) - 1;
        assert_eq!(s.len(), period);
        // An m-sequence has 2^(n-1) ones and 2^(n-1) − 1 zeros per period.
        let ones = s.iter().filter(|v| **v > 0.0).count();
        assert_eq!(ones, 1 << (bits - 1), "register {bits}");
    }
    let held = prbs(5, 4, 0.3, 1).unwrap();
    assert_eq!(held.len(), 31 * 4);
    assert!(held.chunks(4).all(|c| c.iter().all(|v| *v == c[0] && v.abs() == 0.3)));
    assert!(prbs(17, 1, 1.0, 1).is_err() && prbs(8, 0, 1.0, 1).is_err() && prbs(8, 1, -1.0, 1).is_err());
}

#[test]
fn arx_recovers_a_second_order_system_from_noisy_prbs_data() {
    // A(q⁻¹) y = q⁻³ B(q⁻¹) u + e: poles 0.9 ± 0.2i, two numerator taps, σ = 0.02.
    let a = [1.0, -1.8, 0.85];
    let b = [0.02, 0.03];
    let u: Vec<f64> = prbs(11, 2, 1.0, 3).unwrap();
    let n = u.len();
    let e = noise(n, 0.02, 9);
    let mut y = vec![0.0; n];
    for t in 0..n {
        let mut v = e[t];
        for (i, ai) in a.iter().enumerate().skip(1) {
            if t >= i {
                v -= ai * y[t - i];
            }
        }
        for (j, bj) in b.iter().enumerate() {
            if t >= 3 + j {
                v += bj * u[t - 3 - j];
            }
        }
        y[t] = v;
    }
    assert_eq!(estimate_delay(&u, &y, 2, 2, 8).unwrap(), 3);
    let fit = arx(&u, &y, Structure { na: 2, nb: 2, nk: 3 }).unwrap();
    for (got, want) in fit.a.iter().zip(&a).chain(fit.b.iter().zip(&b)) {
        assert!((got - want).abs() < 0.01, "{:?} {:?}", fit.a, fit.b);
    }
    assert!(
        (fit.loss - 0.02f64.powi(2)).abs() < 0.1 * 0.02f64.powi(2),
        "loss {}",
        fit.loss
    );
}

#[test]
fn output_error_removes_the_arx_bias_under_white_output_noise() {
    let g = TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap();
    let u: Vec<f64> = prbs(10, 8, 1.0, 5).unwrap();
    let clean = g.apply(&u);
    let y: Vec<f64> = clean.iter().zip(noise(u.len(), 0.05, 4)).map(|(c, e)| c + e).collect();
    let s = Structure { na: 1, nb: 1, nk: 5 };
    let biased = arx(&u, &y, s).unwrap().first_order_pole().unwrap();
    let oe = output_error(&u, &y, s, 50).unwrap();
    let pole = oe.first_order_pole().unwrap();
    assert!((pole - 0.97).abs() < 0.003, "OE pole {pole}");
    assert!((pole - 0.97).abs() < (biased - 0.97).abs(), "ARX {biased} vs OE {pole}");
    assert!((oe.operator().unwrap().dc_gain() - 1.0).abs() < 0.03);
    // Against the noisy data the fit is limited by the noise; against the clean response it is not.
    assert!(oe.fit_percent > 80.0, "{}", oe.fit_percent);
    assert!(nrmse_fit(&clean, &oe.operator().unwrap().apply(&u)) > 98.0);
    assert!((nrmse_fit(&clean, &clean) - 100.0).abs() < 1e-12);
}

/// Σ (y − q^-nk B/F u)² at `theta` = [f₁ …, b₀ …].
fn sim_cost(u: &[f64], y: &[f64], na: usize, nk: usize, theta: &[f64]) -> f64 {
    let mut a = vec![1.0];
    a.extend_from_slice(&theta[..na]);
    let yhat = TransferOperator::new(&theta[na..], &a, -(nk as i64)).unwrap().apply(u);
    y.iter().zip(&yhat).map(|(y, h)| (y - h).powi(2)).sum()
}

#[test]
fn the_prediction_error_fit_reaches_the_least_squares_minimum_steiglitz_mcbride_stops_short_of() {
    // A resonant OE system (poles 0.9 ± 0.3i) under coloured-looking output noise, short data:
    // where Steiglitz–McBride's fixed point and the minimum differ.
    let (a, b, nk) = ([1.0, -1.8, 0.9], [0.05, 0.04], 2);
    let u: Vec<f64> = prbs(8, 3, 1.0, 5).unwrap();
    let clean = TransferOperator::new(&b, &a, -nk).unwrap().apply(&u);
    let e = noise(u.len(), 0.15, 9);
    let y: Vec<f64> = clean.iter().zip(&e).map(|(c, e)| c + e).collect();
    let s = Structure { na: 2, nb: 2, nk: 2 };
    let sm = output_error(&u, &y, s, 50).unwrap();
    let pem = output_error_pem(&u, &y, s, 100).unwrap();
    let theta = |f: &ilc::ident::Fit| -> Vec<f64> { f.a[1..].iter().chain(&f.b).copied().collect() };
    let (c_sm, c_pem) = (
        sim_cost(&u, &y, 2, 2, &theta(&sm)),
        sim_cost(&u, &y, 2, 2, &theta(&pem)),
    );
    assert!(c_pem < c_sm, "PEM {c_pem} vs Steiglitz–McBride {c_sm}");
    assert!(
        (pem.loss - c_pem / u.len() as f64).abs() <= 1e-12 * pem.loss,
        "loss is the mean square simulation error"
    );
    // A minimum: every central difference of the cost is zero to the step's truncation, and
    // no coordinate step lowers it.
    let t = theta(&pem);
    for i in 0..t.len() {
        let h = 1e-6 * t[i].abs().max(1e-3);
        let (mut up, mut down) = (t.clone(), t.clone());
        up[i] += h;
        down[i] -= h;
        let (cu, cd) = (sim_cost(&u, &y, 2, 2, &up), sim_cost(&u, &y, 2, 2, &down));
        let slope = (cu - cd) / (2.0 * h);
        let curvature = (cu - 2.0 * c_pem + cd) / (h * h);
        assert!(slope.abs() * h < 1e-6 * c_pem, "∂cost/∂θ{i} = {slope} at the minimum");
        assert!(curvature > 0.0 && cu >= c_pem && cd >= c_pem, "θ{i}");
    }
    // Without noise both find the system exactly.
    let exact = output_error_pem(&u, &clean, s, 100).unwrap();
    for (g, w) in theta(&exact).iter().zip([a[1], a[2], b[0], b[1]]) {
        assert!((g - w).abs() < 1e-9, "{g} vs {w}");
    }
}

#[test]
fn bad_identification_data_is_refused_with_a_reason() {
    let u = prbs(8, 1, 1.0, 1).unwrap();
    let s = Structure { na: 1, nb: 1, nk: 2 };
    let mut y = u.clone();
    y[17] = f64::NAN;
    let e = arx(&u, &y, s).unwrap_err();
    assert!(e.to_string().contains("output sample 17"), "{e}");
    assert!(matches!(arx(&u, &u[..100], s), Err(IdentError::Data(_))));
    assert!(arx(&u[..4], &u[..4], s).unwrap_err().to_string().contains("too few"));
    let zero = vec![0.0; u.len()];
    assert!(arx(&zero, &u, s).is_err(), "an unexcited input cannot be fitted");
    assert!(arx(&u, &u, Structure { na: 1, nb: 0, nk: 0 }).is_err());
}

#[test]
fn gantry_tau_cart_loops_identify_as_the_papers_gm() {
    let mut robot = GantryTauSim::default_robot(7);
    let home = robot.config().limits.home;
    let n = 2000;
    let rest = |v: f64| vec![v; n];
    let reference = Signals::new(
        robot.config().sample_time_s,
        vec![
            Channel::new("x", "m", rest(home[0])),
            Channel::new("y", "m", rest(home[1])),
            Channel::new("z", "m", rest(home[2])),
        ],
    )
    .unwrap();
    let layout = robot.motor_reference(&reference).unwrap();
    // ±0.4 rad on the motor = ±2 mm of cart, bits held 6 samples (power below ≈ 20 Hz).
    let mut excitation = vec![0.0; 50];
    excitation.extend(prbs(9, 6, 0.4, 11).unwrap());
    excitation.truncate(n);
    let true_poles = robot.config().servo.true_poles.clone();
    for (c, name) in MOTOR_CHANNELS.iter().enumerate() {
        let exp = Experiment {
            reference: &reference,
            input_layout: &layout,
            injection: InjectionPoint::MotorReference,
            input: name,
            output: name,
            excitation: &excitation,
            iteration: 2 * c,
        };
        let fit = identify(&mut robot, &exp, None, 1, 1, 10).unwrap();
        let pole = fit.first_order_pole().unwrap();
        assert_eq!(fit.nk, 5, "cart {c}: delay");
        assert!(
            (pole - true_poles[c]).abs() < 0.002,
            "cart {c}: pole {pole} vs {}",
            true_poles[c]
        );
        assert!((pole - 0.97).abs() < 0.01, "cart {c}: close to the paper's Gm");
        assert!((fit.operator().unwrap().dc_gain() - 1.0).abs() < 0.02);
        assert!(fit.fit_percent > 95.0, "cart {c}: fit {}", fit.fit_percent);
    }
    let step = vec![0.4; n];
    let exp = Experiment {
        reference: &reference,
        input_layout: &layout,
        injection: InjectionPoint::MotorReference,
        input: "theta_m1",
        output: "theta_m1",
        excitation: &step,
        iteration: 0,
    };
    assert!(
        identify(&mut robot, &exp, None, 1, 1, 10)
            .unwrap_err()
            .to_string()
            .contains("start at 0")
    );
    let short = Experiment {
        excitation: &step[..10],
        ..exp.clone()
    };
    assert!(identify(&mut robot, &short, None, 1, 1, 10).is_err());
}
