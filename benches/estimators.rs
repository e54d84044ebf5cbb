//! Estimator cost on one 1500-sample trial: the RTS smoother on the pykalman reference model
//! (3 states, 2 measurements), the complementary filter over 2 axes, and on a simulated
//! Gantry-Tau default-path trial the tool RTS smoother (2 axes × 6 states) and the extended
//! Kalman filter / smoother through the kinematics (18 states). Compare with filterpy and
//! pykalman (`benches/peers.py`). The RTS smoother and the complementary filter again over
//! N = 1.5·10³ … 1.5·10⁶ samples, and the EKS over 1.5·10³ … 1.5·10⁵ (long trials: linear in N).
//! Run: `cargo bench --bench estimators`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use ilc::core::{Channel, Estimator, InjectionPoint, Signals, TrialCommand};
use ilc::estimate::kalman::{
    FilterOutput, LinearModel, SmootherOutput, filter, filter_into, smooth_into, smooth_owned,
};
use ilc::estimate::{AxisChannels, ComplementaryFilter};
use nalgebra::{SMatrix, SVector};
use std::hint::black_box;

fn rts_model() -> LinearModel<3, 2> {
    let dt: f64 = 0.004;
    let q: f64 = 50.0;
    #[rustfmt::skip]
    let model = LinearModel::<3, 2> {
        f: SMatrix::<f64, 3, 3>::new(1.0, dt, dt * dt / 2.0, 0.0, 1.0, dt, 0.0, 0.0, 1.0),
        h: SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
        q: SMatrix::<f64, 3, 3>::new(
            q * dt.powi(5) / 20.0, q * dt.powi(4) / 8.0, q * dt.powi(3) / 6.0,
            q * dt.powi(4) / 8.0, q * dt.powi(3) / 3.0, q * dt * dt / 2.0,
            q * dt.powi(3) / 6.0, q * dt * dt / 2.0, q * dt,
        ),
        r: SVector::from([4e-8, 0.0049]),
        x0: SVector::<f64, 3>::zeros(),
        p0: SMatrix::from_diagonal(&SVector::from([1e-6, 1e-4, 1e-2])),
    };
    model
}

fn measurements(n: usize) -> Vec<SVector<f64, 2>> {
    let dt = 0.004;
    (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            SVector::from([
                0.005 * (3.0 * t).sin(),
                -0.045 * (3.0 * t).sin() + 0.07 * ((i * 7919 % 1000) as f64 / 500.0 - 1.0),
            ])
        })
        .collect()
}

/// The complementary filter's inputs over `n` samples and the command they answer.
fn complementary_inputs(n: usize) -> (TrialCommand, Signals) {
    let dt = 0.004;
    let ch = |name: &str, v: Vec<f64>| Channel::new(name, if name.starts_with("acc") { "m/s^2" } else { "m" }, v);
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let measured = Signals::new(
        dt,
        vec![
            ch("yc_x", t.iter().map(|t| 0.005 * (3.0 * t).sin()).collect()),
            ch("yc_y", t.iter().map(|t| 0.005 * (2.0 * t).cos()).collect()),
            ch("acc_x", t.iter().map(|t| -0.045 * (3.0 * t).sin()).collect()),
            ch("acc_y", t.iter().map(|t| -0.02 * (2.0 * t).cos()).collect()),
        ],
    )
    .unwrap();
    let cmd = TrialCommand {
        iteration: 0,
        reference: measured.select(&["yc_x", "yc_y"]).unwrap(),
        input: measured.select(&["yc_x", "yc_y"]).unwrap().zeros_like(),
        injection: InjectionPoint::ToolReference,
    };
    (cmd, measured)
}

fn bench(c: &mut Criterion) {
    let model = rts_model();
    let ys = measurements(1500);
    // One-shot, as `ilc.rts_smoother` from Python runs it: the smoother over the filter's buffers.
    c.bench_function("rts_3state_2meas_1500", |b| {
        b.iter(|| {
            let f = filter(&model, black_box(&ys)).unwrap();
            smooth_owned(&model, f).unwrap()
        })
    });
    let (cmd, measured) = complementary_inputs(1500);
    let mut cf = ComplementaryFilter::new(AxisChannels::xy(), 2, 4.5, 250.0).unwrap();
    c.bench_function("complementary_2axes_1500", |b| {
        b.iter(|| cf.estimate(&cmd, black_box(&measured)).unwrap())
    });
}

/// Long trials: both estimators must stay linear in N.
fn bench_scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("estimators_long_trials");
    g.sample_size(10);
    let model = rts_model();
    for n in [1_500usize, 15_000, 150_000, 1_500_000] {
        let ys = measurements(n);
        // As an estimator runs trial after trial: the buffers of the previous pass reused.
        let (mut f, mut s) = (FilterOutput::default(), SmootherOutput::default());
        g.bench_with_input(BenchmarkId::new("rts_3state_2meas", n), &n, |b, _| {
            b.iter(|| {
                filter_into(&model, black_box(&ys), &mut f).unwrap();
                smooth_into(&model, &f, &mut s).unwrap();
                s.mean.len()
            })
        });
        let (cmd, measured) = complementary_inputs(n);
        let mut cf = ComplementaryFilter::new(AxisChannels::xy(), 2, 4.5, 250.0).unwrap();
        g.bench_with_input(BenchmarkId::new("complementary_2axes", n), &n, |b, _| {
            b.iter(|| cf.estimate(&cmd, black_box(&measured)).unwrap())
        });
    }
    g.finish();
}

/// Iteration 0 on the tool path `r`: no learned input yet.
fn trial_zero(r: Signals) -> TrialCommand {
    TrialCommand {
        iteration: 0,
        input: r.select(&["x", "y"]).unwrap().zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    }
}

fn bench_gantry(c: &mut Criterion) {
    use gantry_tau::{GantryTauSim, path};
    use ilc::core::Plant;
    let robot = GantryTauSim::default_robot(1);
    let model = gantry_tau::GantryTau::shipped();
    let r = path::default_path();
    let cmd = trial_zero(r);
    let data = robot.clone().run_trial(&cmd).unwrap();
    let mut g = c.benchmark_group("gantry_tau_trial");
    g.sample_size(20);
    let mut rts = ilc::experiment::tool_kalman(&model, true).unwrap();
    g.bench_function("tool_rts_2x6", |b| {
        b.iter(|| rts.estimate(&cmd, black_box(&data.measured)).unwrap())
    });
    let mut ekf = ilc::experiment::ekf(&model, false).unwrap();
    g.bench_function("ekf_18", |b| {
        b.iter(|| ekf.estimate(&cmd, black_box(&data.measured)).unwrap())
    });
    let mut eks = ilc::experiment::ekf(&model, true).unwrap();
    g.bench_function("eks_18", |b| {
        b.iter(|| eks.estimate(&cmd, black_box(&data.measured)).unwrap())
    });
    g.finish();

    // The EKS over long trials (5 mm circles at the paper's speed, 250 Hz): linear in N.
    let mut g = c.benchmark_group("eks_long_trials");
    g.sample_size(10);
    for seconds in [6.0, 60.0, 600.0] {
        let profile = path::Profile {
            duration_s: seconds,
            ..path::Profile::default()
        };
        let loops = ((seconds - 2.0) * 0.1 / (2.0 * std::f64::consts::PI * 0.005) * 0.6).max(1.0) as usize;
        let r = path::circle([1.367, -0.878], 0.005, 0.55, loops, &profile).unwrap();
        let cmd = trial_zero(r);
        let data = robot.clone().run_trial(&cmd).unwrap();
        let n = cmd.reference.len();
        g.bench_with_input(BenchmarkId::new("eks_18", n), &n, |b, _| {
            b.iter(|| eks.estimate(&cmd, black_box(&data.measured)).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench, bench_gantry, bench_scaling);
criterion_main!(benches);
