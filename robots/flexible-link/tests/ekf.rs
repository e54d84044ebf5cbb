//! The estimators' EKF runs on the flexible link through its one-joint rigid-chain
//! `LinkKinematics`: fusing the motor angle with the tip accelerometer (and the chain's own
//! constraint for what one joint cannot tell) it tracks the bending tip better than the rigid
//! estimate `yc = FK(θm)`, and as well as the complementary filter of case 2.

use flexible_link::{FlexibleLinkSim, LinkKinematics, path};
use ilc_core::{Estimator, InjectionPoint, Plant, Signals, TrialCommand};
use ilc_estimate::{AxisChannels, ComplementaryFilter, EkfChannels, EkfParams, KinematicEkf, ToolKalmanParams};

/// RMS distance (m) in the plane between the estimate's `(x, y)` channels and the true tip.
fn rms(est: &Signals, xs: &str, ys: &str, truth: &Signals) -> f64 {
    let (x, y) = (est.get(xs).unwrap(), est.get(ys).unwrap());
    let (tx, ty) = (truth.get("x").unwrap(), truth.get("y").unwrap());
    let s: f64 = (0..x.len())
        .map(|i| (x[i] - tx[i]).powi(2) + (y[i] - ty[i]).powi(2))
        .sum();
    (s / x.len() as f64).sqrt()
}

#[test]
fn ekf_on_the_one_joint_chain_tracks_the_bending_tip() {
    let mut sim = FlexibleLinkSim::default_robot(3);
    let settings = sim.chain().settings.clone();
    let r = path::default_path(sim.chain().length(), settings.sample_time_s);
    let cmd = TrialCommand {
        iteration: 0,
        input: r.select(&["y"]).unwrap().zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    };
    let data = sim.run_trial(&cmd).unwrap();
    let truth = data.truth.as_ref().unwrap();
    let channels = EkfChannels {
        joints: vec![("theta_m".into(), 1.0)],
        accel: [Some("acc_x".into()), Some("acc_y".into()), None],
        outputs: ["x".into(), "y".into(), "z".into()],
    };
    // The hub angle misses the tip by its deflection (a few mrad): that, not the encoder, is
    // the joint measurement's error.
    let params = EkfParams {
        axis: ToolKalmanParams {
            accel_std: settings.accelerometer.noise_std,
            ..ToolKalmanParams::default()
        },
        joint_std: 2e-3,
        ..EkfParams::default()
    };
    let kinematics = LinkKinematics {
        length: sim.chain().length(),
    };
    let mut eks = KinematicEkf::new(kinematics, channels, [None, None, None], params, true).unwrap();
    let e_eks = rms(&eks.estimate(&cmd, &data.measured).unwrap(), "x", "y", truth);
    let e_rigid = rms(&data.measured, "yc_x", "yc_y", truth);
    let axes = vec![
        AxisChannels::new("x", "yc_x", "acc_x"),
        AxisChannels::new("y", "yc_y", "acc_y"),
    ];
    let mut cf = ComplementaryFilter::new(axes, 2, 1.5, 1.0 / settings.sample_time_s).unwrap();
    let e_cf = rms(&cf.estimate(&cmd, &data.measured).unwrap(), "x", "y", truth);
    // Measured: EKS 0.61 mm, complementary (1.5 Hz, as case 2 tunes it) 0.63 mm, rigid 0.76 mm.
    // Without the chain's constraint the EKS drifted off along the arm by 61 mm.
    assert!(e_eks < 0.9 * e_rigid, "EKS {e_eks} m vs rigid estimate {e_rigid} m");
    assert!(e_eks < 1.05 * e_cf, "EKS {e_eks} m vs complementary {e_cf} m");
}
