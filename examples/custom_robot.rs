//! A new robot in one file (README "Adding a robot"): a two-link planar arm whose joints follow
//! their references through first-order servo loops, with a 9 Hz tip mode; joint encoders and a
//! tip accelerometer; estimation-based ILC (complementary filter, eq. 10) through the engine.
//!
//! `cargo run --release --example custom_robot -- --out out/custom_robot --seed 1`

use ilc::core::report::{Report, RunLabels, write_iterations_csv};
use ilc::core::*;
use ilc::dsp::{TransferOperator, frequency_grid};
use ilc::estimate::{AxisChannels, ComplementaryFilter};
use ilc::learn::{Criterion, QLearning};
use nalgebra::{DMatrix, DVector, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};

mod common;

const TS: f64 = 0.004;
const POLE: f64 = 0.9;
/// Measured channels, then the truth.
const CHANNELS: [(&str, &str); 8] = [
    ("q1", "rad"),
    ("q2", "rad"),
    ("acc_x", "m/s^2"),
    ("acc_y", "m/s^2"),
    ("yc_x", "m"),
    ("yc_y", "m"),
    ("x", "m"),
    ("y", "m"),
];
const DELAY: i64 = 3;

/// 1. The kinematics: elbow-down closed form.
#[derive(Debug, Clone, Copy)]
struct PlanarArm {
    l1: f64,
    l2: f64,
}

impl Kinematics for PlanarArm {
    fn joint_count(&self) -> usize {
        2
    }
    fn inverse(&self, p: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError> {
        let c2 = (p.x * p.x + p.y * p.y - self.l1 * self.l1 - self.l2 * self.l2) / (2.0 * self.l1 * self.l2);
        if !(-1.0..=1.0).contains(&c2) {
            let reason = "outside the reachable annulus".into();
            return Err(KinematicsError::Unreachable {
                x: p.x,
                y: p.y,
                z: p.z,
                chain: 1,
                reason,
            });
        }
        let q2 = c2.acos();
        let q1 = p.y.atan2(p.x) - (self.l2 * q2.sin()).atan2(self.l1 + self.l2 * q2.cos());
        Ok(DVector::from_vec(vec![q1, q2]))
    }
    fn forward(&self, q: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
        let (a, b) = (q[0], q[0] + q[1]);
        Ok(Vector3::new(
            self.l1 * a.cos() + self.l2 * b.cos(),
            self.l1 * a.sin() + self.l2 * b.sin(),
            0.0,
        ))
    }
    fn jacobian(&self, q: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError> {
        let (a, b) = (q[0], q[0] + q[1]);
        let (dx2, dy2) = (-self.l2 * b.sin(), self.l2 * b.cos());
        Ok(DMatrix::from_row_slice(
            3,
            2,
            &[-self.l1 * a.sin() + dx2, dx2, self.l1 * a.cos() + dy2, dy2, 0.0, 0.0],
        ))
    }
}

/// 2. The plant: servo loops, the tip mode, the sensors. Noise from (seed, iteration).
struct ArmSim {
    arm: PlanarArm,
    seed: u64,
}

impl Plant for ArmSim {
    fn describe(&self) -> PlantInfo {
        let specs = |v: &[(&str, &str)]| v.iter().map(|(n, u)| ChannelSpec::new(*n, *u)).collect();
        PlantInfo {
            name: "planar-arm".into(),
            sample_time_s: TS,
            injection_points: vec![InjectionPoint::ToolReference],
            measured: specs(&CHANNELS[..6]),
            truth: specs(&CHANNELS[6..]),
        }
    }

    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        let (x, y) = (cmd.reference.get("x")?, cmd.reference.get("y")?);
        let (ux, uy) = (cmd.input.get("x")?, cmd.input.get("y")?);
        let refs = (0..x.len())
            .map(|i| self.arm.inverse(&Vector3::new(x[i] + ux[i], y[i] + uy[i], 0.0)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| PlantError::Refused {
                sample: 0,
                reason: e.to_string(),
            })?;
        let loop_op = TransferOperator::new(&[1.0 - POLE], &[1.0, -POLE], -DELAY)?;
        let q: Vec<Vec<f64>> = (0..2)
            .map(|j| {
                let r0 = refs[0][j];
                let rel: Vec<f64> = refs.iter().map(|r| r[j] - r0).collect();
                loop_op.apply(&rel).iter().map(|v| v + r0).collect()
            })
            .collect();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(self.seed, cmd.iteration));
        let mut gauss = move || -> f64 { StandardNormal.sample(&mut rng) };
        let (w, z) = (2.0 * std::f64::consts::PI * 9.0, 0.03);
        let (mut eta, mut eta_d) = (0.0, 0.0);
        let mut ch: Vec<Vec<f64>> = vec![Vec::new(); 8];
        let fk = |i: usize| self.arm.forward(&DVector::from_vec(vec![q[0][i], q[1][i]]));
        let mut prev = [fk(0)?, fk(0)?];
        for (i, (q1, q2)) in q[0].iter().zip(&q[1]).enumerate() {
            let p = fk(i)?;
            let a_rigid = (p - 2.0 * prev[1] + prev[0]) / (TS * TS);
            // The tip mode along Y, excited by the rigid acceleration (semi-implicit Euler).
            let eta_dd = -a_rigid.y - 2.0 * z * w * eta_d - w * w * eta;
            eta_d += eta_dd * TS;
            eta += eta_d * TS;
            let quant = |v: f64| (v * 1e5).round() / 1e5;
            let vals = [
                quant(*q1),
                quant(*q2),
                a_rigid.x + 0.05 * gauss(),
                a_rigid.y + eta_dd + 0.05 * gauss(),
            ];
            let yc = self.arm.forward(&DVector::from_vec(vec![vals[0], vals[1]]))?;
            for (c, v) in ch.iter_mut().zip(vals.into_iter().chain([yc.x, yc.y, p.x, p.y + eta])) {
                c.push(v);
            }
            prev = [prev[1], p];
        }
        let mut sig: Vec<Channel> = CHANNELS
            .iter()
            .zip(ch)
            .map(|((n, u), v)| Channel::new(*n, *u, v))
            .collect();
        let truth = sig.split_off(6);
        Ok(TrialData::new(Signals::new(TS, sig)?, Some(Signals::new(TS, truth)?)))
    }
}

/// 3. The experiment: a 5 cm circle of the tip, estimation-based ILC through the engine.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (out, seed) = common::parse_args("out/custom_robot")?;
    let n = 1500;
    let circle = |i: usize, f: fn(f64) -> f64| {
        let t = (i as f64 * TS - 0.5).clamp(0.0, 4.0);
        let s = 0.5 - 0.5 * (std::f64::consts::PI * t / 4.0).cos(); // rest to rest, one turn
        f(2.0 * std::f64::consts::PI * s)
    };
    let x: Vec<f64> = (0..n).map(|i| 0.65 + 0.05 * circle(i, f64::cos)).collect();
    let y: Vec<f64> = (0..n).map(|i| 0.30 + 0.05 * circle(i, f64::sin)).collect();
    let r = Signals::new(TS, vec![Channel::new("x", "m", x), Channel::new("y", "m", y)])?;
    let mut problem = Problem::tracking(r.clone(), InjectionPoint::ToolReference);
    problem.tool_reference = Some(r.clone());
    let mut plant = ArmSim {
        arm: PlanarArm { l1: 0.6, l2: 0.4 },
        seed,
    };
    let mut estimator = ComplementaryFilter::new(AxisChannels::xy(), 2, 3.0, 1.0 / TS)?;
    // Q below the 9 Hz tip mode: the design model (the servo loop) does not know the mode.
    let mut law = QLearning::p_type(0.9, DELAY, Some((2, 5.0)), 1.0 / TS)?;
    let model = TransferOperator::new(&[1.0 - POLE], &[1.0, -POLE], -DELAY)?;
    let stability = Criterion::siso(law.q(), law.l(), &model, &frequency_grid(2000, 250.0), 250.0).stability(0.95);
    let engine = Engine::new(problem.clone(), EngineConfig::default())?.with_design_check(stability, false)?;
    let result = engine.run(&mut plant, &mut estimator, &mut law, &mut ())?;
    println!("  k   tool X %   tool Y %   (eq. 18, truth)");
    for rec in &result.records {
        println!(
            "{:>3} {:>10.2} {:>10.2}",
            rec.k, rec.tool_error_percent["x"], rec.tool_error_percent["y"]
        );
    }
    let labels = RunLabels {
        robot: "planar-arm".into(),
        case: "case2".into(),
        estimator: estimator.name(),
        learning: law.name(),
        seed,
    };
    let file = Report::new(labels, &problem, &result, Some(stability)).write(&out)?;
    write_iterations_csv(&out, &result.records)?;
    println!("eq. 8 max {:.3}; report: {}", stability.max_magnitude, file.display());
    Ok(())
}
