//! The simulated Gantry-Tau: servo loops, true (mis-calibrated) kinematics, structural modes,
//! and the sensors of the paper.

use crate::{CollisionChecker, ConfigError, GantryTauConfig, GantryTauKinematics, MotionCheck};
use ilc_core::{
    Channel, ChannelSpec, InjectionPoint, Plant, PlantError, PlantInfo, Signals, TrialCommand, TrialData, trial_seed,
};
use nalgebra::{Matrix2, Matrix3, Rotation3, Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// Motor angle channel names, one per cart.
pub const MOTOR_CHANNELS: [&str; 3] = ["theta_m1", "theta_m2", "theta_m3"];

/// One structural mode discretised exactly for a sample-and-hold base acceleration.
#[derive(Debug, Clone)]
pub(crate) struct DiscreteMode {
    pub(crate) phi: Matrix2<f64>,
    pub(crate) gamma: Vector2<f64>,
    pub(crate) shape: Vector3<f64>,
    pub(crate) gain: f64,
    pub(crate) omega: f64,
    pub(crate) zeta: f64,
}

/// A simulated Gantry-Tau that runs a whole trial at the controller rate.
///
/// Per sample: tool reference (+ u at the tool reference) → nominal IK and gear ratio → motor
/// references (+ u at the motor references) → true cart loops `q^-d (1 − p_i)/(1 − p_i q⁻¹)` with
/// a non-repeatable disturbance → carts → true kinematics → rigid tool point → base-excited
/// structural modes → tool position. Measured: quantised motor angles, accelerometer (noise,
/// bias, misalignment, gravity on Z), length gauges (NaN outside their range), and the derived
/// kinematic estimate `yc = FK_nominal(θm η)`. Truth: tool `x, y, z`, carts `q1..q3` and the
/// structural deflection `dx, dy, dz` (tool minus rigid point).
#[derive(Debug, Clone)]
pub struct GantryTauSim {
    pub(crate) cfg: GantryTauConfig,
    pub(crate) nominal: GantryTauKinematics,
    pub(crate) actual: GantryTauKinematics,
    pub(crate) modes: Vec<DiscreteMode>,
    pub(crate) accel_rotation: Matrix3<f64>,
    pub(crate) collision: CollisionChecker,
    pub(crate) seed: u64,
    /// The trial being played sample by sample ([`ilc_core::StreamingPlant`]).
    pub(crate) stream: Option<Box<crate::trial::TrialState>>,
}

impl GantryTauSim {
    /// A simulator for `cfg`; all randomness derives from `seed` and the iteration.
    pub fn new(cfg: GantryTauConfig, seed: u64) -> Result<Self, ConfigError> {
        cfg.validate(std::path::Path::new("<in memory>"))?;
        let nominal = cfg.nominal_kinematics().expect("validated");
        let actual = cfg.true_kinematics().expect("validated");
        let ts = cfg.sample_time_s;
        let modes = cfg
            .modes
            .iter()
            .map(|m| {
                let omega = 2.0 * PI * m.frequency_hz;
                // exp([[A, B], [0, 0]] Ts) gives Φ = e^{A Ts} and Γ = ∫ e^{Aτ} dτ B.
                let aug = Matrix3::new(
                    0.0,
                    1.0,
                    0.0,
                    -omega * omega,
                    -2.0 * m.damping * omega,
                    1.0,
                    0.0,
                    0.0,
                    0.0,
                ) * ts;
                let e = aug.exp();
                DiscreteMode {
                    phi: e.fixed_view::<2, 2>(0, 0).into_owned(),
                    gamma: e.fixed_view::<2, 1>(0, 2).into_owned(),
                    shape: Vector3::from(m.shape).normalize(),
                    gain: m.gain,
                    omega,
                    zeta: m.damping,
                }
            })
            .collect();
        let mis = Vector3::from(cfg.accelerometer.misalignment_deg).map(f64::to_radians);
        Ok(Self {
            accel_rotation: Rotation3::from_scaled_axis(mis).into_inner(),
            collision: CollisionChecker::new(&cfg, &nominal),
            cfg,
            nominal,
            actual,
            modes,
            seed,
            stream: None,
        })
    }

    /// The shipped configuration with `seed`.
    pub fn default_robot(seed: u64) -> Self {
        Self::new(GantryTauConfig::default_config(), seed).expect("the shipped config is valid")
    }

    /// The configuration in use.
    pub fn config(&self) -> &GantryTauConfig {
        &self.cfg
    }

    /// The controller's (nominal) kinematic model.
    pub fn nominal_kinematics(&self) -> &GantryTauKinematics {
        &self.nominal
    }

    /// Motor references `rm = IK_nominal(r) / η` (rad) for a tool reference with `x, y, z`
    /// channels (m): the target of the paper's case 1. Errors name the first unreachable sample.
    pub fn motor_reference(&self, r: &Signals) -> Result<Signals, PlantError> {
        let (x, y, z) = (r.get("x")?, r.get("y")?, r.get("z")?);
        let eta = self.cfg.gear_ratio_m_per_rad;
        let mut rm: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(r.len()));
        for i in 0..r.len() {
            let q = self
                .nominal
                .inverse3(&Vector3::new(x[i], y[i], z[i]))
                .map_err(|e| PlantError::Refused {
                    sample: i,
                    reason: e.to_string(),
                })?;
            for c in 0..3 {
                rm[c].push(q[c] / eta);
            }
        }
        let channels = MOTOR_CHANNELS
            .iter()
            .zip(rm)
            .map(|(n, v)| Channel::new(*n, "rad", v))
            .collect();
        Ok(Signals::new(r.sample_time_s(), channels)?)
    }

    /// A simulated hammer test (paper Table 2): the robot at rest, a force impulse of
    /// `impulse_ns` N·s along `direction` on the tool plate at sample 10, and the accelerometer
    /// recorded for `samples` samples (m/s², channels `acc_x, acc_y, acc_z`, with the sensor's
    /// noise, bias, misalignment and gravity). The impulse starts every mode with velocity
    /// `φ_kᵀ J / m` (m = `hammer.modal_mass_kg`); noise comes from `(seed, iteration)`.
    pub fn hammer_test(
        &self,
        direction: [f64; 3],
        impulse_ns: f64,
        samples: usize,
        iteration: usize,
    ) -> Result<Signals, PlantError> {
        let dir = Vector3::from(direction);
        if !(dir.norm().is_finite() && dir.norm() > 0.0 && impulse_ns.is_finite()) {
            return Err(PlantError::Failed(
                "hammer direction must be non-zero and the impulse finite".into(),
            ));
        }
        let j = dir.normalize() * impulse_ns;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(self.seed, iteration));
        let mut gauss = move || -> f64 { StandardNormal.sample(&mut rng) };
        let hit = 10.min(samples);
        let mut zdd = vec![Vector3::zeros(); samples];
        for m in &self.modes {
            let mut state = Vector2::new(0.0, m.shape.dot(&j) / self.cfg.hammer.modal_mass_kg);
            for a in zdd.iter_mut().skip(hit) {
                let eta_dd = -2.0 * m.zeta * m.omega * state.y - m.omega * m.omega * state.x;
                *a += m.shape * eta_dd;
                state = m.phi * state;
            }
        }
        let acc = &self.cfg.accelerometer;
        let mut out: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(samples));
        for a in &zdd {
            let m = self.accel_rotation * (a + Vector3::z() * acc.gravity) + Vector3::from(acc.bias);
            for (k, ch) in out.iter_mut().enumerate() {
                ch.push(m[k] + acc.noise_std * gauss());
            }
        }
        let [ax, ay, az] = out;
        Ok(Signals::new(
            self.cfg.sample_time_s,
            vec![
                Channel::new("acc_x", "m/s^2", ax),
                Channel::new("acc_y", "m/s^2", ay),
                Channel::new("acc_z", "m/s^2", az),
            ],
        )?)
    }

    /// The commanded motion of a trial: tool path `r + u` (tool injection) and motor references
    /// `rm + u` (motor injection), both as the controller computes them.
    fn commanded(&self, cmd: &TrialCommand) -> Result<(Signals, Signals), PlantError> {
        cmd.check_for(self.cfg.sample_time_s)?;
        let mut tool = cmd.reference.clone();
        if cmd.injection == InjectionPoint::ToolReference {
            for c in cmd.input.channels() {
                let dst = tool.get_mut(&c.name)?;
                dst.iter_mut().zip(&c.values).for_each(|(d, u)| *d += u);
            }
        }
        let mut rm = self.motor_reference(&tool)?;
        if cmd.injection == InjectionPoint::MotorReference {
            for c in cmd.input.channels() {
                let dst = rm.get_mut(&c.name)?;
                dst.iter_mut().zip(&c.values).for_each(|(d, u)| *d += u);
            }
        }
        Ok((tool, rm))
    }

    /// The safety check a trial runs before anything moves: every commanded sample is reachable,
    /// within the cart strokes, and keeps the links apart and clear of the frame (parry
    /// capsules and boxes). Refusals name the sample and what was violated.
    pub fn check_command(&self, cmd: &TrialCommand) -> Result<MotionCheck, PlantError> {
        let (tool, rm) = self.commanded(cmd)?;
        self.check_motion(&tool, &rm, cmd.injection)
    }

    fn check_motion(&self, tool: &Signals, rm: &Signals, injection: InjectionPoint) -> Result<MotionCheck, PlantError> {
        let eta = self.cfg.gear_ratio_m_per_rad;
        let n = rm.len();
        let mut carts = Vec::with_capacity(n);
        for i in 0..n {
            let q = Vector3::from_fn(|c, _| rm.channels()[c].values[i] * eta);
            for (c, [lo, hi]) in self.cfg.limits.cart_stroke.iter().enumerate() {
                if !(*lo..=*hi).contains(&q[c]) {
                    return Err(PlantError::Refused {
                        sample: i,
                        reason: format!(
                            "cart {} commanded to {:.6} m, outside its stroke [{lo}, {hi}] m",
                            c + 1,
                            q[c]
                        ),
                    });
                }
            }
            carts.push(q);
        }
        let points: Vec<Vector3<f64>> = match injection {
            InjectionPoint::ToolReference => {
                let (x, y, z) = (tool.get("x")?, tool.get("y")?, tool.get("z")?);
                (0..n).map(|i| Vector3::new(x[i], y[i], z[i])).collect()
            }
            // With input at the motors, the commanded tool point is where the carts put it.
            InjectionPoint::MotorReference => carts
                .iter()
                .enumerate()
                .map(|(i, q)| {
                    self.nominal.forward3(q).map_err(|e| PlantError::Refused {
                        sample: i,
                        reason: e.to_string(),
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        self.collision
            .check(&points, &carts)
            .map_err(|(sample, reason)| PlantError::Refused { sample, reason })
    }

    /// Checks a tool path before any trial: reachable, within strokes, collision-free, and, when
    /// `gauges` is set (case 3), inside the length gauges' range on every sample.
    pub fn validate_path(&self, path: &Signals, gauges: bool) -> Result<MotionCheck, PlantError> {
        let cmd = TrialCommand {
            iteration: 0,
            reference: path.clone(),
            input: path.zeros_like(),
            injection: InjectionPoint::ToolReference,
        };
        let check = self.check_command(&cmd)?;
        if gauges {
            let g = &self.cfg.gauges;
            for (axis, name) in ["x", "y"].iter().enumerate() {
                let c = g.center[axis];
                if let Some((i, v)) = path
                    .get(name)?
                    .iter()
                    .enumerate()
                    .find(|(_, v)| (*v - c).abs() > g.range_m / 2.0)
                {
                    return Err(PlantError::Refused {
                        sample: i,
                        reason: format!(
                            "{name} = {v:.6} m is outside the length gauge range {:.6} ± {:.4} m",
                            c,
                            g.range_m / 2.0
                        ),
                    });
                }
            }
        }
        Ok(check)
    }
}

impl Plant for GantryTauSim {
    fn describe(&self) -> PlantInfo {
        let spec = |names: &[&str], unit: &str| names.iter().map(|n| ChannelSpec::new(*n, unit)).collect::<Vec<_>>();
        let mut measured = spec(&MOTOR_CHANNELS, "rad");
        measured.extend(spec(&["acc_x", "acc_y", "acc_z"], "m/s^2"));
        measured.extend(spec(&["gauge_x", "gauge_y", "yc_x", "yc_y", "yc_z"], "m"));
        PlantInfo {
            name: "gantry-tau".into(),
            sample_time_s: self.cfg.sample_time_s,
            injection_points: vec![InjectionPoint::MotorReference, InjectionPoint::ToolReference],
            measured,
            truth: spec(&["x", "y", "z", "q1", "q2", "q3", "dx", "dy", "dz"], "m"),
        }
    }

    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        let (tool, rm) = self.commanded(cmd)?;
        self.check_motion(&tool, &rm, cmd.injection)?;
        // The servo loops start from rest where the robot stands: the first sample of the
        // reference path without the ILC input (an input at sample 0 acts through the loop, it
        // cannot move the robot before the trial starts).
        let start = self.motor_reference(&cmd.reference.slice(0..1)?)?;
        let start = Vector3::from_fn(|c, _| start.channels()[c].values[0]);
        let [a, b, c] = [0, 1, 2].map(|c| &rm.channels()[c].values);
        let rm: Vec<Vector3<f64>> = (0..rm.len()).map(|i| Vector3::new(a[i], b[i], c[i])).collect();
        // The controller plans the path itself and adds the ILC input at its external interface.
        let planned = match self.cfg.servo.feedforward_pole {
            Some(_) => {
                let p = self.motor_reference(&cmd.reference)?;
                let [a, b, c] = [0, 1, 2].map(|c| &p.channels()[c].values);
                Some((0..p.len()).map(|i| Vector3::new(a[i], b[i], c[i])).collect::<Vec<_>>())
            }
            None => None,
        };
        // Checked as a whole above, so the per-sample check of a streamed trial is skipped.
        self.play_checked(cmd.iteration, cmd.injection, start, &rm, planned.as_deref())
    }
}
