//! The eq. 8 criterion of the paper's case 1, |Q(1 − L·Gm)| with L = 0.9 q^5 and Q a zero-phase
//! 2nd-order Butterworth at 10 Hz, reproduces SciPy's curve and its maximum 0.921 (eq. 22).

mod common;
use common::{load, vec_f64};
use ilc::dsp::TransferOperator;
use ilc::learn::{Criterion, QLearning};

#[test]
fn case1_criterion_matches_scipy_curve_and_maximum() {
    let d = load("stability_case1.json");
    let fs = d["fs_hz"].as_f64().unwrap();
    let freq = vec_f64(&d["freq_hz"]);
    let reference = vec_f64(&d["magnitude"]);
    let law = QLearning::p_type(
        d["gamma"].as_f64().unwrap(),
        d["delta"].as_i64().unwrap(),
        Some((2, d["q_cutoff_hz"].as_f64().unwrap())),
        fs,
    )
    .unwrap();
    let gm = TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap();
    let c = Criterion::siso(law.q(), law.l(), &gm, &freq, fs);
    for (i, (m, r)) in c.magnitude.iter().zip(&reference).enumerate() {
        assert!(
            (m - r).abs() <= 1e-10 * r.abs().max(1e-3),
            "f = {} Hz: {m} vs {r}",
            freq[i]
        );
    }
    let (max, argmax) = c.max();
    assert!((max - d["max_magnitude"].as_f64().unwrap()).abs() < 1e-12, "max {max}");
    assert!(
        (argmax - d["argmax_hz"].as_f64().unwrap()).abs() < 1e-9,
        "argmax {argmax}"
    );
    let s = c.stability(0.95);
    assert!(s.satisfied && (s.max_magnitude - 0.9214688016739137).abs() < 1e-12);
    // At DC, Q = 1 and L·Gm = 0.9: |1 − 0.9| = 0.1.
    assert!((c.magnitude[0] - 0.1).abs() < 1e-12);
}

#[test]
fn an_over_aggressive_gain_violates_the_criterion() {
    // γ = 2.5 without Q: |1 − 2.5| = 1.5 at DC, so eq. 8 fails.
    let law = QLearning::p_type(2.5, 5, None, 250.0).unwrap();
    let gm = TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap();
    let c = Criterion::siso(law.q(), law.l(), &gm, &ilc::dsp::frequency_grid(500, 250.0), 250.0);
    let s = c.stability(1.0);
    assert!(!s.satisfied && s.max_magnitude > 1.4);
}
