//! The simulated flexible link: its first bending mode matches the lumped model's eigenvalue,
//! it gains no energy and keeps its angular momentum with the motor off and no damping, the hub
//! loop answers a step as the PD law's closed form, the same seed gives the same trial, bad
//! URDFs are refused with the field named, commands past the URDF's limits are refused and a
//! segment bent past its limits aborts the trial, and the kinematics agree with finite
//! differences.

use flexible_link::*;
use ilc_core::{InjectionPoint, Kinematics, Plant, PlantError, TrialCommand};
use nalgebra::{DMatrix, DVector, Vector3};
use std::path::Path;

/// The first natural frequency (Hz) of the lumped chain clamped at the hub, linearised about
/// the straight arm: `M θ̈ + K θ = 0` with M from the segments' masses and inertias.
fn lumped_first_mode(chain: &Chain) -> f64 {
    let segs = chain.segments();
    let n = segs.len();
    let k = chain.settings.flex.stiffness_nm_per_rad;
    // Absolute segment angles φ = S θ; centre of segment i moves by Σ_{j<i} l_j φ_j + c_i φ_i.
    let mut m_phi = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        let mut a = DVector::<f64>::zeros(n);
        for j in 0..i {
            a[j] = segs[j].length;
        }
        a[i] = segs[i].com_x;
        m_phi += segs[i].mass * &a * a.transpose();
        m_phi[(i, i)] += segs[i].izz;
    }
    let s = DMatrix::<f64>::from_fn(n, n, |i, j| if j <= i { 1.0 } else { 0.0 });
    let m = s.transpose() * m_phi * &s;
    // Generalised eigenproblem K v = ω² M v through the Cholesky factor of M.
    let l = m.cholesky().unwrap().l();
    let li = l.clone().try_inverse().unwrap();
    let a = &li * DMatrix::<f64>::identity(n, n) * k * li.transpose();
    let w2 = a.symmetric_eigenvalues().iter().cloned().fold(f64::INFINITY, f64::min);
    w2.sqrt() / (2.0 * std::f64::consts::PI)
}

/// Frequency of the dominant oscillation of `x` (Hz) from its mean-crossings.
fn crossing_frequency(x: &[f64], ts: f64) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let ups: Vec<usize> = (1..x.len()).filter(|&i| x[i - 1] < mean && x[i] >= mean).collect();
    (ups.len() - 1) as f64 / ((ups[ups.len() - 1] - ups[0]) as f64 * ts)
}

#[test]
fn first_bending_mode_matches_the_lumped_model_and_the_beam() {
    let sim = FlexibleLinkSim::default_robot(1);
    let chain = sim.chain().clone();
    // A stiff hub loop stands in for the clamp of the analytic model.
    let mut stiff = chain.clone();
    stiff.settings.motor.kp_nm_per_rad = 1e6;
    stiff.settings.motor.kd_nms_per_rad = 1e3;
    let ring = FlexibleLinkSim::new(stiff, 1).ring_down(Hub::Controlled, 0.01, 500, true);
    let flex: Vec<f64> = ring.iter().map(|r| r.flex_rad).collect();
    let f_sim = crossing_frequency(&flex, chain.settings.sample_time_s);
    let f_lumped = lumped_first_mode(&chain);
    // Euler–Bernoulli cantilever: f1 = 1.875² / (2π) √(EI / (μ L⁴)), EI = k l, μ the bar's mass
    // per length (the segments'; the root piece clamped to the hub has the same).
    let l = chain.segments()[0].length;
    let mu =
        chain.segments().iter().map(|b| b.mass).sum::<f64>() / chain.segments().iter().map(|b| b.length).sum::<f64>();
    let ei = chain.settings.flex.stiffness_nm_per_rad * l;
    let f_beam = 1.875f64.powi(2) / (2.0 * std::f64::consts::PI) * (ei / (mu * chain.length().powi(4))).sqrt();
    assert!(
        (f_sim - f_lumped).abs() < 0.02 * f_lumped,
        "simulated {f_sim} Hz vs lumped {f_lumped} Hz"
    );
    // Hinges at the middles of the bar's pieces: second order in the piece length.
    assert!(
        (f_lumped - f_beam).abs() < 0.02 * f_beam,
        "lumped {f_lumped} Hz vs beam {f_beam} Hz"
    );
    assert!((5.0..15.0).contains(&f_sim), "first mode {f_sim} Hz");
}

#[test]
fn no_energy_is_gained_with_the_motor_off_and_no_damping() {
    let sim = FlexibleLinkSim::default_robot(1);
    let ring = sim.ring_down(Hub::Free, 0.01, 1000, true);
    // After the push (sample 0) no sample holds more energy than right after it: the implicit
    // spring integration only dissipates (numerically, ≈ ω·dt/2 of damping per mode).
    let e1 = ring[1].energy_j;
    assert!(e1 > 0.0);
    let max = ring[1..].iter().map(|r| r.energy_j).fold(0.0, f64::max);
    assert!(max <= e1 * (1.0 + 1e-3), "energy grew from {e1} to {max} J");
    // Nothing acts on the chain about the hub axis once the push is over, so its angular momentum
    // stays what the push gave it (0.01 N·s at 1 m). A hidden joint damping would bleed it:
    // rapier's default 0.1 N·m·s/rad on the hub would take ~75 % of it in these 4 s.
    let l1 = ring[1].angular_momentum_nms;
    assert!((l1 - 0.01).abs() < 1e-6, "momentum after the push {l1} N·m·s");
    for (k, r) in ring.iter().enumerate().skip(1) {
        let drift = (r.angular_momentum_nms - l1).abs() / l1;
        assert!(
            drift < 1e-5,
            "sample {k}: momentum {} vs {l1} N·m·s",
            r.angular_momentum_nms
        );
    }
    // So the hub turns on: the tip keeps moving away.
    let (y1, y_end) = (ring[1].tip_y_m, ring.last().unwrap().tip_y_m);
    assert!(y_end > 10.0 * y1, "tip y {y1} m then {y_end} m");
}

fn trial(sim: &mut FlexibleLinkSim, k: usize) -> ilc_core::TrialData {
    let r = path::default_path(sim.chain().length(), sim.chain().settings.sample_time_s);
    let cmd = TrialCommand {
        iteration: k,
        input: r.select(&["y"]).unwrap().zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    };
    sim.run_trial(&cmd).unwrap()
}

#[test]
fn same_seed_same_trial_bit_for_bit_and_the_arm_bends() {
    let a = trial(&mut FlexibleLinkSim::default_robot(4), 2);
    let b = trial(&mut FlexibleLinkSim::default_robot(4), 2);
    assert_eq!(a, b);
    let c = trial(&mut FlexibleLinkSim::default_robot(4), 3);
    assert_ne!(a.measured, c.measured, "trial k draws its own noise");
    let truth = a.truth.as_ref().unwrap();
    let (ty, yc) = (truth.get("y").unwrap(), a.measured.get("yc_y").unwrap());
    let deflection = ty.iter().zip(yc).map(|(t, y)| (t - y).abs()).fold(0.0, f64::max);
    assert!(deflection > 1e-3 && deflection < 0.05, "tip deflection {deflection} m");
}

#[test]
fn bad_urdfs_are_refused_naming_the_field() {
    let s = Chain::default_chain().settings;
    let f = Path::new("bad.urdf");
    let t = Path::new("flexible_link.toml");
    let err = |urdf: String| Chain::from_parts(&urdf, f, s.clone(), t).unwrap_err().to_string();
    let e = err(DEFAULT_URDF.replace("<parent link=\"seg3\"/>", "<parent link=\"seg99\"/>"));
    assert!(e.contains("flex4.parent") && e.contains("seg99"), "{e}");
    let e = err(DEFAULT_URDF.replacen("<mass value=\"0.067500\"/>", "<mass value=\"-1\"/>", 1));
    assert!(e.contains("seg1.inertial.mass"), "{e}");
    let e = err(DEFAULT_URDF.replace("<child link=\"hub\"/>", "<child link=\"seg5\"/>"));
    assert!(e.contains("child of two joints") || e.contains("root"), "{e}");
    let e = err(DEFAULT_URDF.replace(
        "<axis xyz=\"0 0 1\"/>\n    <limit lower=\"-0.5\"",
        "<axis xyz=\"1 0 0\"/>\n    <limit lower=\"-0.5\"",
    ));
    assert!(e.contains("axis"), "{e}");
    let e = err(DEFAULT_URDF.replacen("lower=\"-3.14\" upper=\"3.14\"", "lower=\"1\" upper=\"-1\"", 1));
    assert!(e.contains("motor.limit") && e.contains("below"), "{e}");
    assert!(err("<robot name=\"x\"><link".into()).contains("syntax"));
}

/// The default swing as a command with a zero input, its hub angle scaled by `gain` at sample
/// `from` on (a jump there when `gain` is not 1).
fn swing_command(sim: &FlexibleLinkSim, gain: f64, from: usize) -> TrialCommand {
    let mut r = path::swing(sim.chain().length(), 0.3, 0.6, 6.0, sim.chain().settings.sample_time_s).unwrap();
    let (x, y) = (r.get("x").unwrap().to_vec(), r.get("y").unwrap().to_vec());
    let l = sim.chain().length();
    for (i, (x, y)) in x.iter().zip(&y).enumerate().skip(from) {
        let a = gain * y.atan2(*x);
        r.get_mut("x").unwrap()[i] = l * a.cos();
        r.get_mut("y").unwrap()[i] = l * a.sin();
    }
    TrialCommand {
        iteration: 0,
        input: r.select(&["y"]).unwrap().zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    }
}

#[test]
fn commands_past_the_urdf_limits_or_jumping_are_refused_and_overbending_aborts() {
    let mut narrow = Chain::default_chain();
    narrow.bodies[0].limits_rad = (-0.2, 0.2);
    let mut sim = FlexibleLinkSim::new(narrow, 1);
    match sim.run_trial(&swing_command(&sim, 1.0, 0)) {
        Err(PlantError::Refused { sample, reason }) => {
            assert!(reason.contains("limits") && reason.contains("hub"), "{reason}");
            assert!(sample > 0, "the path starts inside the limits");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }

    let mut sim = FlexibleLinkSim::default_robot(1);
    // At 1 s the hub is at 0.28 rad: mirroring the path from there jumps it by 0.56 rad, more
    // than the 0.5 rad one sample may move it.
    match sim.run_trial(&swing_command(&sim, -1.0, 250)) {
        Err(PlantError::Refused { sample, reason }) => {
            assert_eq!(sample, 250, "{reason}");
            assert!(reason.contains("jumps"), "{reason}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }

    let mut stiff_limits = Chain::default_chain();
    stiff_limits.bodies[3].limits_rad = (-1e-4, 1e-4);
    let mut sim = FlexibleLinkSim::new(stiff_limits, 1);
    match sim.run_trial(&swing_command(&sim, 1.0, 0)) {
        Err(PlantError::Aborted { reason, .. }) => assert!(reason.contains("seg3 bent"), "{reason}"),
        other => panic!("expected an abort, got {other:?}"),
    }
}

#[test]
fn kinematics_match_finite_differences_and_invert() {
    let k = LinkKinematics { length: 1.0 };
    for q in [-1.0, -0.2, 0.0, 0.4, 2.0] {
        let j = k.jacobian(&DVector::from_element(1, q)).unwrap();
        let h = 1e-6;
        let d = (k.forward(&DVector::from_element(1, q + h)).unwrap()
            - k.forward(&DVector::from_element(1, q - h)).unwrap())
            / (2.0 * h);
        assert!((Vector3::new(j[(0, 0)], j[(1, 0)], j[(2, 0)]) - d).norm() < 1e-8);
        let p = k.forward(&DVector::from_element(1, q)).unwrap();
        assert!((k.inverse(&p).unwrap()[0] - q).abs() < 1e-12);
    }
    assert!(k.inverse(&Vector3::zeros()).is_err());
}

#[test]
fn hub_loop_is_the_pd_law_a_rigid_arm_step_matches_the_second_order_response() {
    // Flex joints stiff enough that the arm turns as one body of inertia I about the hub; then
    // I θ̈ = kp (r − θ) − kd θ̇ and a step r gives the closed-form second-order response.
    let mut chain = Chain::default_chain();
    chain.settings.flex.stiffness_nm_per_rad = 1e7;
    let (kp, kd) = (chain.settings.motor.kp_nm_per_rad, chain.settings.motor.kd_nms_per_rad);
    let mut along = 0.0;
    let mut inertia = 0.0;
    for b in &chain.bodies {
        inertia += b.izz + b.mass * (along + b.com_x).powi(2);
        along += b.length;
    }
    let ts = chain.settings.sample_time_s;
    let (n, step) = (500, 0.1);
    let angle: Vec<f64> = (0..n).map(|i| if i == 0 { 0.0 } else { step }).collect();
    let len = chain.length();
    let reference = ilc_core::Signals::new(
        ts,
        vec![
            ilc_core::Channel::new("x", "m", angle.iter().map(|a| len * a.cos()).collect()),
            ilc_core::Channel::new("y", "m", angle.iter().map(|a| len * a.sin()).collect()),
        ],
    )
    .unwrap();
    let cmd = TrialCommand {
        iteration: 0,
        input: reference.select(&["y"]).unwrap().zeros_like(),
        reference,
        injection: InjectionPoint::ToolReference,
    };
    let data = FlexibleLinkSim::new(chain, 1).run_trial(&cmd).unwrap();
    let hub = data.truth.as_ref().unwrap().get("hub_angle").unwrap();
    let w = (kp / inertia).sqrt();
    let zeta = kd / (2.0 * (kp * inertia).sqrt());
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let worst = (0..n)
        .map(|i| {
            let t = i as f64 * ts;
            let exact = step * (1.0 - (-zeta * w * t).exp() * ((wd * t).cos() + zeta * w / wd * (wd * t).sin()));
            (hub[i] - exact).abs()
        })
        .fold(0.0, f64::max);
    // Backward Euler at 1 kHz on a 3 Hz loop is off by O(ω·dt): 0.5 % of the step here.
    assert!(
        worst < 0.01 * step,
        "hub off the PD response by {worst} rad of a {step} rad step"
    );
    assert!((hub[n - 1] - step).abs() < 1e-4 * step, "settles at {} rad", hub[n - 1]);
}

#[test]
fn gravity_in_the_plane_sags_the_arm_as_the_lumped_statics_and_the_cantilever_say() {
    // The arm vertical-plane mounted (gravity along −y), the hub held stiffly at 0: once the
    // ring settles, each flex joint carries the moment of the segments beyond it, θj = Mj / k,
    // and the tip sags by Σ θj (L − xj). The Euler–Bernoulli cantilever under its own weight
    // sags w L⁴ / (8 EI).
    let mut chain = Chain::default_chain();
    chain.settings.gravity = [0.0, -9.81, 0.0];
    chain.settings.motor.kp_nm_per_rad = 1e6;
    chain.settings.motor.kd_nms_per_rad = 1e3;
    let (k, g) = (chain.settings.flex.stiffness_nm_per_rad, 9.81);
    let segs = chain.segments().to_vec();
    // Hinge positions along the bar: the first where the hub's clamped root piece ends.
    let joints: Vec<f64> = segs
        .iter()
        .scan(chain.bodies[0].length, |x, b| {
            let at = *x;
            *x += b.length;
            Some(at)
        })
        .collect();
    let len = chain.length();
    let lumped: f64 = (0..segs.len())
        .map(|j| {
            let moment: f64 = (j..segs.len())
                .map(|i| segs[i].mass * g * (joints[i] + segs[i].com_x - joints[j]))
                .sum();
            moment / k * (len - joints[j])
        })
        .sum();
    let mu = segs.iter().map(|b| b.mass).sum::<f64>() / segs.iter().map(|b| b.length).sum::<f64>();
    let ei = k * segs[0].length;
    let beam = mu * g * len.powi(4) / (8.0 * ei);
    let ring = FlexibleLinkSim::new(chain, 1).ring_down(Hub::Controlled, 0.0, 2500, false);
    // The mean over the last second averages out what is left of the first mode's ring.
    let tail = &ring[2250..];
    let sag = -tail.iter().map(|r| r.tip_y_m).sum::<f64>() / tail.len() as f64;
    assert!(
        (sag - lumped).abs() < 0.01 * lumped,
        "sag {sag} m vs lumped statics {lumped} m"
    );
    assert!(
        (lumped - beam).abs() < 0.02 * beam,
        "lumped {lumped} m vs cantilever {beam} m"
    );
}
