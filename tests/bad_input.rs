//! Malformed input is a typed error that names what is wrong, never a panic: empty and
//! mismatched signals, NaN, non-positive sample times, cutoffs at or above Nyquist, signals too
//! short for the zero-phase padding, malformed serialized signals.

use ilc::core::{Channel, SignalError, Signals};
use ilc::dsp::{BandType, DspError, Padding, TransferOperator, ZeroPhase, butter};

#[test]
fn signals_reject_bad_shapes() {
    assert_eq!(Signals::new(0.004, vec![]), Err(SignalError::NoChannels));
    assert!(matches!(
        Signals::new(0.004, vec![Channel::new("x", "m", vec![])]),
        Err(SignalError::NoSamples { .. })
    ));
    let err = Signals::new(
        0.004,
        vec![
            Channel::new("x", "m", vec![0.0; 3]),
            Channel::new("y", "m", vec![0.0; 2]),
        ],
    )
    .unwrap_err();
    assert_eq!(
        err,
        SignalError::LengthMismatch {
            channel: "y".into(),
            expected: 3,
            got: 2
        }
    );
    assert!(err.to_string().contains("`y` has 2 samples, expected 3"));
    for dt in [0.0, -0.004, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Signals::new(dt, vec![Channel::new("x", "m", vec![1.0])]),
            Err(SignalError::BadSampleTime { .. })
        ));
    }
    assert!(matches!(
        Signals::new(
            0.004,
            vec![Channel::new("x", "m", vec![1.0]), Channel::new("x", "m", vec![1.0])]
        ),
        Err(SignalError::DuplicateChannel { .. })
    ));
}

#[test]
fn nan_is_found_and_located() {
    let s = Signals::new(0.004, vec![Channel::new("x", "m", vec![0.0, 1.0, f64::NAN, 2.0])]).unwrap();
    let err = s.check_finite().unwrap_err();
    assert!(matches!(err, SignalError::NonFinite { sample: 2, .. }));
    assert!(err.to_string().contains("`x` sample 2"));
}

#[test]
fn mismatched_signals_cannot_be_combined() {
    let a = Signals::zeros(0.004, &[("x", "m"), ("y", "m")], 10).unwrap();
    let b = Signals::zeros(0.004, &[("x", "m")], 10).unwrap();
    let err = a.minus(&b).unwrap_err();
    assert!(err.to_string().contains("no channel named `y`"), "{err}");
    let c = Signals::zeros(0.002, &[("x", "m"), ("y", "m")], 10).unwrap();
    assert!(matches!(a.minus(&c), Err(SignalError::SampleTimeMismatch { .. })));
    let d = Signals::zeros(0.004, &[("x", "mm"), ("y", "m")], 10).unwrap();
    assert!(matches!(a.minus(&d), Err(SignalError::UnitMismatch { .. })));
}

#[test]
fn deserialized_signals_are_validated() {
    let ok = r#"{"sample_time_s":0.004,"channels":[{"name":"x","unit":"m","values":[1,2]}]}"#;
    assert_eq!(serde_json::from_str::<Signals>(ok).unwrap().len(), 2);
    let bad = r#"{"sample_time_s":-1,"channels":[{"name":"x","unit":"m","values":[1,2]}]}"#;
    let err = serde_json::from_str::<Signals>(bad).unwrap_err();
    assert!(err.to_string().contains("sample time"), "{err}");
    let unknown = r#"{"sample_time_s":0.004,"channels":[],"extra":1}"#;
    assert!(serde_json::from_str::<Signals>(unknown).is_err());
}

#[test]
fn butterworth_rejects_cutoffs_outside_zero_to_nyquist() {
    for cutoff in [0.0, -1.0, 125.0, 130.0, f64::NAN] {
        let err = butter(2, cutoff, BandType::Low, 250.0).unwrap_err();
        assert!(matches!(err, DspError::CutoffOutOfRange { .. }), "{cutoff}: {err}");
    }
    assert!(butter(2, 124.9, BandType::Low, 250.0).is_ok());
    assert_eq!(butter(0, 10.0, BandType::Low, 250.0), Err(DspError::ZeroOrder));
    assert!(matches!(
        butter(2, 10.0, BandType::Low, 0.0),
        Err(DspError::BadSampleRate { .. })
    ));
}

#[test]
fn zero_phase_needs_a_signal_longer_than_its_padding() {
    let mut q = ZeroPhase::butterworth(2, 10.0, BandType::Low, 250.0, Padding::Scipy).unwrap();
    assert_eq!(q.padlen(), 9);
    let err = q.filter(&[1.0; 9]).unwrap_err();
    assert_eq!(err, DspError::SignalTooShort { len: 9, padlen: 9 });
    assert!(q.filter(&[1.0; 10]).is_ok());
    assert!(q.filter(&[]).is_err());
    let mut y = vec![0.0; 5];
    assert!(matches!(
        q.filter_into(&[0.0; 20], &mut y),
        Err(DspError::LengthMismatch { .. })
    ));
}

#[test]
fn transfer_operators_reject_bad_coefficients() {
    assert!(matches!(
        TransferOperator::new(&[1.0], &[0.0, 1.0], 0),
        Err(DspError::BadLeadingCoefficient { .. })
    ));
    assert!(matches!(
        TransferOperator::new(&[], &[1.0], 0),
        Err(DspError::EmptyPolynomial { .. })
    ));
    assert!(matches!(
        TransferOperator::new(&[1.0, f64::NAN], &[1.0], 0),
        Err(DspError::NonFiniteCoefficient { index: 1, .. })
    ));
    // A pure integrator has no step steady state, so it cannot be applied zero-phase.
    assert_eq!(
        ZeroPhase::new(&[1.0], &[1.0, -1.0], Padding::Matlab).unwrap_err(),
        DspError::NoSteadyState
    );
}
