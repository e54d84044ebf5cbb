//! The extended Kalman filter / smoother over a `Kinematics`: on a robot that is not the
//! Gantry-Tau (a two-link planar arm, analytic IK and Jacobian, and a 2-joint variant that
//! takes the finite-difference path) it beats the kinematic estimate; on the Gantry-Tau it
//! beats `yc` by ≥ 40 % in Y RMS; bad channels, NaN bursts and unreachable points are handled.

use gantry_tau::{GantryTauSim, path};
use ilc::core::*;
use ilc::estimate::*;
use nalgebra::{DMatrix, DVector, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, Normal};

const TS: f64 = 0.004;

/// A planar two-link arm in the XY plane (links 1.0 and 0.8 m), elbow down; the tool's z is
/// a third, prismatic joint so the robot has 3 joints like the Gantry-Tau.
#[derive(Debug, Clone)]
struct PlanarArm {
    with_z: bool,
}

impl Kinematics for PlanarArm {
    fn joint_count(&self) -> usize {
        if self.with_z { 3 } else { 2 }
    }
    fn inverse(&self, p: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError> {
        let (l1, l2) = (1.0, 0.8);
        let c2 = (p.x * p.x + p.y * p.y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(-1.0..=1.0).contains(&c2) {
            return Err(KinematicsError::Unreachable {
                x: p.x,
                y: p.y,
                z: p.z,
                chain: 1,
                reason: "outside the annulus".into(),
            });
        }
        let q2 = c2.acos();
        let q1 = p.y.atan2(p.x) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        Ok(if self.with_z {
            DVector::from_vec(vec![q1, q2, p.z])
        } else {
            DVector::from_vec(vec![q1, q2])
        })
    }
    fn forward(&self, q: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
        let (l1, l2) = (1.0, 0.8);
        let z = if self.with_z { q[2] } else { 0.0 };
        Ok(Vector3::new(
            l1 * q[0].cos() + l2 * (q[0] + q[1]).cos(),
            l1 * q[0].sin() + l2 * (q[0] + q[1]).sin(),
            z,
        ))
    }
    fn jacobian(&self, q: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError> {
        let (l1, l2) = (1.0, 0.8);
        let (s1, c1, s12, c12) = (q[0].sin(), q[0].cos(), (q[0] + q[1]).sin(), (q[0] + q[1]).cos());
        let mut j = DMatrix::zeros(3, self.joint_count());
        j[(0, 0)] = -l1 * s1 - l2 * s12;
        j[(0, 1)] = -l2 * s12;
        j[(1, 0)] = l1 * c1 + l2 * c12;
        j[(1, 1)] = l2 * c12;
        if self.with_z {
            j[(2, 2)] = 1.0;
        }
        Ok(j)
    }
}

/// The arm's tool moves along a smooth loop; the joints are measured with noise 2e-4 rad (so
/// FK(q) errs by ≈ 0.3 mm), the accelerometer sees the true acceleration with noise and bias.
fn arm_trial(arm: &PlanarArm, seed: u64) -> (Signals, Vec<Vector3<f64>>) {
    let n = 1500;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let joint_noise = Normal::new(0.0, 2e-4).unwrap();
    let acc_noise = Normal::new(0.0, 0.05).unwrap();
    let p = |t: f64| {
        let s = (std::f64::consts::PI * t / 6.0).sin().powi(2);
        Vector3::new(1.2 + 0.05 * s * (3.0 * t).cos(), 0.6 + 0.05 * s * (3.0 * t).sin(), 0.3)
    };
    let truth: Vec<Vector3<f64>> = (0..n).map(|i| p(i as f64 * TS)).collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(n); arm.joint_count() + 2];
    for (i, point) in truth.iter().enumerate() {
        let q = arm.inverse(point).unwrap();
        for (j, c) in cols.iter_mut().take(arm.joint_count()).enumerate() {
            c.push(q[j] + joint_noise.sample(&mut rng));
        }
        let t = i as f64 * TS;
        let h = 1e-4;
        let acc = (p(t + h) - 2.0 * p(t) + p(t - h)) / (h * h);
        cols[arm.joint_count()].push(acc.x + 0.02 + acc_noise.sample(&mut rng));
        cols[arm.joint_count() + 1].push(acc.y - 0.01 + acc_noise.sample(&mut rng));
    }
    let mut names: Vec<String> = (0..arm.joint_count()).map(|j| format!("q{}", j + 1)).collect();
    names.push("acc_x".into());
    names.push("acc_y".into());
    let channels = names
        .into_iter()
        .zip(cols)
        .map(|(n, v)| {
            let unit = if n.starts_with('q') { "rad" } else { "m/s^2" };
            Channel::new(n, unit, v)
        })
        .collect();
    (Signals::new(TS, channels).unwrap(), truth)
}

fn arm_ekf(arm: &PlanarArm, smooth: bool) -> KinematicEkf<PlanarArm> {
    let channels = EkfChannels {
        joints: (0..arm.joint_count()).map(|j| (format!("q{}", j + 1), 1.0)).collect(),
        accel: [Some("acc_x".into()), Some("acc_y".into()), None],
        outputs: ["x".into(), "y".into(), "z".into()],
    };
    let params = EkfParams {
        joint_std: 3e-4,
        ..EkfParams::default()
    };
    KinematicEkf::new(arm.clone(), channels, [None, None, None], params, smooth).unwrap()
}

fn cmd(measured: &Signals) -> TrialCommand {
    let r = measured.select(&["acc_x"]).unwrap();
    TrialCommand {
        iteration: 0,
        input: r.zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    }
}

fn xy_rms(est: &Signals, truth: &[Vector3<f64>]) -> f64 {
    let (x, y) = (est.get("x").unwrap(), est.get("y").unwrap());
    let s: f64 = truth
        .iter()
        .enumerate()
        .map(|(i, p)| (x[i] - p.x).powi(2) + (y[i] - p.y).powi(2))
        .sum();
    (s / truth.len() as f64).sqrt()
}

#[test]
fn ekf_on_a_planar_arm_beats_forward_kinematics_of_noisy_joints() {
    for with_z in [true, false] {
        let arm = PlanarArm { with_z };
        let (measured, truth) = arm_trial(&arm, 5);
        let fk: Vec<Vector3<f64>> = (0..measured.len())
            .map(|i| {
                let q = DVector::from_iterator(
                    arm.joint_count(),
                    (0..arm.joint_count()).map(|j| measured.get(&format!("q{}", j + 1)).unwrap()[i]),
                );
                arm.forward(&q).unwrap()
            })
            .collect();
        let fk_rms = (fk
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a.x - b.x).powi(2) + (a.y - b.y).powi(2))
            .sum::<f64>()
            / truth.len() as f64)
            .sqrt();
        let c = cmd(&measured);
        let ekf = arm_ekf(&arm, false).estimate(&c, &measured).unwrap();
        let eks = arm_ekf(&arm, true).estimate(&c, &measured).unwrap();
        let (e_f, e_s) = (xy_rms(&ekf, &truth), xy_rms(&eks, &truth));
        assert!(e_f < 0.7 * fk_rms, "with_z {with_z}: EKF {e_f} vs FK {fk_rms}");
        assert!(
            e_s < 0.5 * fk_rms && e_s < e_f,
            "with_z {with_z}: EKS {e_s} vs EKF {e_f}, FK {fk_rms}"
        );
    }
}

#[test]
fn ekf_handles_nan_bursts_and_refuses_bad_setups() {
    let arm = PlanarArm { with_z: true };
    let (mut measured, truth) = arm_trial(&arm, 6);
    measured.get_mut("q1").unwrap()[300..340].fill(f64::NAN);
    measured.get_mut("acc_y").unwrap()[700..900].fill(f64::NAN);
    let c = cmd(&measured);
    let z = arm_ekf(&arm, true).estimate(&c, &measured).unwrap();
    assert!(z.channels().iter().all(|ch| ch.values.iter().all(|v| v.is_finite())));
    assert!(xy_rms(&z, &truth) < 5e-4);
    // Wrong joint count, zero scale, bad noise.
    let ch = |n: usize| EkfChannels {
        joints: (0..n).map(|j| (format!("q{}", j + 1), 1.0)).collect(),
        accel: [None, None, None],
        outputs: ["x".into(), "y".into(), "z".into()],
    };
    assert!(KinematicEkf::new(arm.clone(), ch(2), [None; 3], EkfParams::default(), true).is_err());
    let mut zero = ch(3);
    zero.joints[1].1 = 0.0;
    assert!(KinematicEkf::new(arm.clone(), zero, [None; 3], EkfParams::default(), true).is_err());
    let bad = EkfParams {
        joint_std: -1.0,
        ..EkfParams::default()
    };
    assert!(KinematicEkf::new(arm.clone(), ch(3), [None; 3], bad, true).is_err());
    let bad = EkfParams {
        constraint_std_m: 0.0,
        ..EkfParams::default()
    };
    let e = KinematicEkf::new(arm.clone(), ch(3), [None; 3], bad, true).unwrap_err();
    assert!(e.to_string().contains("constraint_std_m"), "{e}");
    // A missing channel is named.
    let e = arm_ekf(&arm, true).estimate(&c, &measured.select(&["q1", "q2", "acc_x"]).unwrap());
    assert!(e.unwrap_err().to_string().contains("q3"));
    // Joints that put the estimate out of reach: an error naming the sample, never NaN.
    let mut far = measured.clone();
    far.get_mut("q2").unwrap().fill(0.0); // arm stretched: the estimate walks off the annulus
    far.get_mut("acc_x").unwrap().fill(50.0);
    match arm_ekf(&arm, false).estimate(&c, &far) {
        Ok(z) => assert!(z.channels().iter().all(|ch| ch.values.iter().all(|v| v.is_finite()))),
        Err(e) => assert!(e.to_string().contains("EKF sample"), "{e}"),
    }
}

#[test]
fn eks_beats_the_kinematic_estimate_on_the_gantry_tau_by_40_percent_in_y() {
    let (mut sk, mut se, mut n) = (0.0, 0.0, 0.0);
    for seed in [1, 2] {
        let robot = GantryTauSim::default_robot(seed);
        let r = path::default_path();
        let c = TrialCommand {
            iteration: 0,
            input: r.select(&["x", "y"]).unwrap().zeros_like(),
            reference: r,
            injection: InjectionPoint::ToolReference,
        };
        let d = robot.clone().run_trial(&c).unwrap();
        let truth = d.truth.as_ref().unwrap().get("y").unwrap();
        let yc = d.measured.get("yc_y").unwrap();
        let mut eks = ilc::experiment::ekf(&gantry_tau::GantryTau::shipped(), true).unwrap();
        let z = eks.estimate(&c, &d.measured).unwrap();
        let zy = z.get("y").unwrap();
        for i in 0..truth.len() {
            sk += (yc[i] - truth[i]).powi(2);
            se += (zy[i] - truth[i]).powi(2);
        }
        n += truth.len() as f64;
    }
    let (k, e) = ((sk / n).sqrt(), (se / n).sqrt());
    assert!(e < 0.6 * k, "EKS Y RMS {e} vs yc {k}");
}
