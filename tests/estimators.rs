//! Estimators: the complementary filter recovers a closed-form signal and satisfies
//! G + (1 − G) = 1 exactly; the Kalman filter keeps its covariance symmetric PSD and rejects
//! invalid covariances; NaN bursts and dropouts never produce NaN; mismatched sample times are
//! errors; on the simulated Gantry-Tau the accelerometer-aided estimates beat `yc` alone.

use gantry_tau::{GantryTauSim, path};
use ilc::core::*;
use ilc::dsp::{BandType, Padding, ZeroPhase};
use ilc::estimate::kalman::{KalmanError, LinearModel, filter};
use ilc::estimate::*;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use std::f64::consts::PI;

const TS: f64 = 0.004;
const N: usize = 1500;

fn cmd_for(measured: &Signals) -> TrialCommand {
    let r = measured.select(&["yc_x"]).unwrap();
    TrialCommand {
        iteration: 0,
        input: r.zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    }
}

/// A closed form: the tool moves slowly (0.5 Hz, 2 mm) and vibrates fast (12 Hz, 0.1 mm); the
/// kinematic estimate sees only the slow part, the accelerometer (with a bias) sees both.
fn closed_form() -> (Signals, Vec<f64>) {
    let t: Vec<f64> = (0..N).map(|i| i as f64 * TS).collect();
    let (wl, wh) = (2.0 * PI * 0.5, 2.0 * PI * 12.0);
    let z: Vec<f64> = t
        .iter()
        .map(|t| 0.002 * (wl * t).sin() + 1e-4 * (wh * t).sin())
        .collect();
    let yc: Vec<f64> = t.iter().map(|t| 0.002 * (wl * t).sin()).collect();
    let a: Vec<f64> = t
        .iter()
        .map(|t| -0.002 * wl * wl * (wl * t).sin() - 1e-4 * wh * wh * (wh * t).sin() + 0.02)
        .collect();
    let measured = Signals::new(
        TS,
        vec![Channel::new("yc_x", "m", yc), Channel::new("acc_x", "m/s^2", a)],
    )
    .unwrap();
    (measured, z)
}

#[test]
fn complementary_filter_recovers_a_closed_form_signal() {
    let (measured, z) = closed_form();
    let mut cf = ComplementaryFilter::new(vec![AxisChannels::new("x", "yc_x", "acc_x")], 2, 3.0, 250.0).unwrap();
    let est = cf.estimate(&cmd_for(&measured), &measured).unwrap();
    let e = est
        .get("x")
        .unwrap()
        .iter()
        .zip(&z)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // yc alone misses the 0.1 mm vibration; the blend recovers it to a few µm (trapezoidal
    // integration at 12 Hz / 250 Hz and |G(12 Hz)| ≈ 0.4 % are what remains). This signal does
    // not start at rest, so the zero-phase filter has an edge transient over the first and last
    // ≈ 0.4 s (real trials start and end with a dwell).
    let e_yc = measured
        .get("yc_x")
        .unwrap()
        .iter()
        .zip(&z)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(e_yc > 9e-5);
    assert!(e < 5e-5, "max error {e} m, edges included");
    let x = est.get("x").unwrap();
    let interior = (100..N - 100).map(|i| (x[i] - z[i]).abs()).fold(0.0, f64::max);
    assert!(interior < 3e-6, "interior max error {interior} m");
}

#[test]
fn g_plus_one_minus_g_is_exactly_one() {
    let mut cf = ComplementaryFilter::new(AxisChannels::xy(), 2, 4.5, 250.0).unwrap();
    let x: Vec<f64> = (0..N).map(|i| ((i * 37 % 101) as f64 - 50.0) * 1e-5).collect();
    assert_eq!(cf.blend(&x, &x).unwrap(), x, "blend(x, x) = x bit for bit");
    // And it is G yc + (1 − G) ya, by linearity of the zero-phase filter.
    let ya: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| v + 1e-4 * (i as f64 * 0.3).sin())
        .collect();
    let mut g = ZeroPhase::butterworth(2, 4.5, BandType::Low, 250.0, Padding::Matlab).unwrap();
    let (gyc, gya) = (g.filter(&x).unwrap(), g.filter(&ya).unwrap());
    let blend = cf.blend(&x, &ya).unwrap();
    for i in 0..N {
        let direct = gyc[i] + ya[i] - gya[i];
        assert!((blend[i] - direct).abs() < 1e-15, "sample {i}");
    }
}

#[test]
fn dropouts_and_nan_bursts_never_give_nan() {
    let (mut measured, z) = closed_form();
    measured.get_mut("acc_x").unwrap()[400..450].fill(f64::NAN); // accelerometer dropout
    measured.get_mut("yc_x").unwrap()[900..920].fill(f64::NAN); // encoder burst
    let cmd = cmd_for(&measured);
    let axes = vec![AxisChannels::new("x", "yc_x", "acc_x")];
    let mut estimators: Vec<Box<dyn Estimator>> = vec![
        Box::new(ComplementaryFilter::new(axes.clone(), 2, 3.0, 250.0).unwrap()),
        Box::new(ToolKalman::rigid(axes.clone(), ToolKalmanParams::default()).unwrap()),
        Box::new(
            ToolKalman::rigid(
                axes,
                ToolKalmanParams {
                    smooth: false,
                    ..Default::default()
                },
            )
            .unwrap(),
        ),
    ];
    for est in estimators.iter_mut() {
        let out = est.estimate(&cmd, &measured).unwrap();
        let x = out.get("x").unwrap();
        assert!(x.iter().all(|v| v.is_finite()), "{}", est.name());
        let e = x.iter().zip(&z).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(e < 5e-4, "{}: max error {e} m across the gaps", est.name());
    }
    // An all-NaN channel cannot be estimated: an error, not NaN.
    measured.get_mut("acc_x").unwrap().fill(f64::NAN);
    let mut cf = ComplementaryFilter::new(vec![AxisChannels::new("x", "yc_x", "acc_x")], 2, 3.0, 250.0).unwrap();
    assert!(cf.estimate(&cmd, &measured).is_err());
}

#[test]
fn mismatched_sample_time_is_an_error() {
    let (m, _) = closed_form();
    let fast = Signals::new(0.001, m.channels().to_vec()).unwrap();
    let mut cf = ComplementaryFilter::new(vec![AxisChannels::new("x", "yc_x", "acc_x")], 2, 3.0, 250.0).unwrap();
    let err = cf.estimate(&cmd_for(&fast), &fast).unwrap_err();
    assert!(err.to_string().contains("sample time"), "{err}");
}

fn model(q: SMatrix<f64, 2, 2>, r: [f64; 1]) -> LinearModel<2, 1> {
    LinearModel {
        f: SMatrix::<f64, 2, 2>::new(1.0, TS, 0.0, 1.0),
        h: SMatrix::<f64, 1, 2>::new(1.0, 0.0),
        q,
        r: SVector::from(r),
        x0: SVector::zeros(),
        p0: SMatrix::identity(),
    }
}

#[test]
fn invalid_covariances_are_refused() {
    let neg = model(SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0), [1.0]); // eigenvalues 3, −1
    assert!(matches!(
        neg.validate(),
        Err(KalmanError::NotCovariance { which: "Q", .. })
    ));
    let asym = model(SMatrix::<f64, 2, 2>::new(1.0, 0.5, 0.0, 1.0), [1.0]);
    assert!(matches!(
        asym.validate(),
        Err(KalmanError::NotCovariance { which: "Q", .. })
    ));
    let r0 = model(SMatrix::identity(), [0.0]);
    assert!(matches!(
        r0.validate(),
        Err(KalmanError::NotCovariance { which: "R", .. })
    ));
    assert!(
        ToolKalman::rigid(
            AxisChannels::xy(),
            ToolKalmanParams {
                accel_std: -1.0,
                ..Default::default()
            }
        )
        .is_err()
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]

    /// The Joseph-form update keeps every filtered covariance symmetric positive semi-definite,
    /// even with a very precise measurement (where the simple form loses definiteness).
    #[test]
    fn joseph_form_keeps_covariances_psd(r in 1e-14..1e-2f64, q in 1e-10..1.0f64, seed in 0u64..1000) {
        let m = model(SMatrix::<f64, 2, 2>::new(q * TS.powi(3) / 3.0, q * TS * TS / 2.0, q * TS * TS / 2.0, q * TS), [r]);
        let ys: Vec<SVector<f64, 1>> = (0..300).map(|i| SVector::from([((i as u64 * 2654435761 + seed) % 1000) as f64 * 1e-6])).collect();
        let out = filter(&m, &ys).unwrap();
        for p in &out.cov {
            prop_assert!((p - p.transpose()).amax() <= 1e-12 * p.amax());
            let e = p.symmetric_eigenvalues();
            prop_assert!(e.min() >= -1e-12 * e.amax(), "eigenvalues {:?}", e);
        }
    }
}

fn rms_error(est: &mut dyn Estimator, seeds: &[u64]) -> (f64, f64) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for &seed in seeds {
        let r = path::default_path();
        let cmd = TrialCommand {
            iteration: 0,
            input: r.select(&["x", "y"]).unwrap().zeros_like(),
            reference: r,
            injection: InjectionPoint::ToolReference,
        };
        let d = GantryTauSim::default_robot(seed).run_trial(&cmd).unwrap();
        let e = est
            .estimate(&cmd, &d.measured)
            .unwrap()
            .minus(d.truth.as_ref().unwrap())
            .unwrap();
        sx += e.get("x").unwrap().iter().map(|v| v * v).sum::<f64>();
        sy += e.get("y").unwrap().iter().map(|v| v * v).sum::<f64>();
        n += e.len() as f64;
    }
    ((sx / n).sqrt(), (sy / n).sqrt())
}

#[test]
fn accelerometer_aided_estimates_beat_kinematics_on_the_gantry_tau() {
    let seeds = [1, 2, 3];
    let (kx, ky) = rms_error(&mut MeasuredChannels::new([("x", "yc_x"), ("y", "yc_y")]), &seeds);
    let mut cf = ComplementaryFilter::new(AxisChannels::xy(), 2, 4.5, 250.0).unwrap();
    let (cx, cy) = rms_error(&mut cf, &seeds);
    // The dominant mode of each axis as the robot's parameters give it (X 10.5 Hz, Y 11.6 Hz).
    let cfg = gantry_tau::GantryTauConfig::default_config();
    let axes = AxisChannels::xy()
        .into_iter()
        .zip([gantry_tau::dominant_mode(&cfg, 0), gantry_tau::dominant_mode(&cfg, 1)])
        .map(|(channels, mode)| KalmanAxis { channels, mode })
        .collect();
    let (rx, ry) = rms_error(&mut ToolKalman::new(axes, ToolKalmanParams::default()).unwrap(), &seeds);
    // Complementary (eq. 10): better in Y (the quasi-static deflection below its crossover
    // stays); the RTS smoother with the dominant mode: better still.
    assert!(cy < 0.7 * ky, "complementary Y {cy} vs yc {ky}");
    assert!(ry < 0.6 * ky, "RTS Y {ry} vs yc {ky}");
    assert!(rx <= cx && ry <= cy, "RTS ({rx}, {ry}) vs complementary ({cx}, {cy})");
    // In the stiff X (Fig. 8: "the accelerometer … provides more additional information [in
    // Y] than for the stiffer X-direction") the RTS smoother still gains; the complementary
    // filter's accelerometer noise above its crossover costs as much as the deflection it
    // removes (≈ 12 µm RMS both).
    assert!(rx < kx, "X: RTS {rx}, yc {kx}");
    assert!(cx < 1.1 * kx, "X: complementary {cx}, yc {kx}");
}
