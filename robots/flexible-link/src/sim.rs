//! The flexible link simulated as a rapier3d-f64 multibody: a PD-controlled hub and a chain of
//! rigid segments on spring-damper joints.

use crate::Chain;
use ilc_core::{
    Channel, ChannelSpec, InjectionPoint, Plant, PlantError, PlantInfo, Signals, TrialCommand, TrialData, trial_seed,
};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use rapier3d_f64::prelude::*;
use std::f64::consts::PI;

/// The simulation's truth: tip position, tip angle, hub angle.
const TRUTH: [(&str, &str); 4] = [("x", "m"), ("y", "m"), ("tip_angle", "rad"), ("hub_angle", "rad")];

/// Measured channels: motor angle, tip accelerometer, the rigid-body tip estimate `yc`, camera.
pub const MEASURED: [(&str, &str); 7] = [
    ("theta_m", "rad"),
    ("acc_x", "m/s^2"),
    ("acc_y", "m/s^2"),
    ("yc_x", "m"),
    ("yc_y", "m"),
    ("cam_x", "m"),
    ("cam_y", "m"),
];

/// One sample of a [`FlexibleLinkSim::ring_down`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingSample {
    /// Tip position along world y, m.
    pub tip_y_m: f64,
    /// Sum of the flex joints' angles (the tip's bending angle), rad.
    pub flex_rad: f64,
    /// Mechanical energy: kinetic plus the flex springs' potential, J.
    pub energy_j: f64,
    /// Angular momentum about the hub axis, N·m·s.
    pub angular_momentum_nms: f64,
}

/// How the hub is driven in a trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hub {
    /// The PD loop of the settings follows the reference.
    Controlled,
    /// The motor is off: the hub turns freely.
    Free,
}

/// The rapier world of one trial.
struct World {
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
    islands: IslandManager,
    broad: DefaultBroadPhase,
    narrow: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse: ImpulseJointSet,
    multibody: MultibodyJointSet,
    soft: SoftBodySet,
    ccd: CCDSolver,
    gravity: Vector,
    handles: Vec<RigidBodyHandle>,
    joints: Vec<MultibodyJointHandle>,
}

impl World {
    fn step(&mut self) {
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad,
            &mut self.narrow,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse,
            &mut self.multibody,
            &mut self.soft,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// Generalised angle of joint `i` (0: the motor), rad.
    fn angle(&self, i: usize) -> f64 {
        let (mb, id) = self.multibody.get(self.joints[i]).expect("joint exists");
        mb.link(id).expect("link exists").joint().coords()[3]
    }

    /// Moves the rest angle of the hub's spring, the PD loop's reference (rad), to `target`.
    fn set_hub_target(&mut self, target: f64, kp: f64) {
        let (mb, id) = self.multibody.get_mut(self.joints[0]).expect("joint exists");
        mb.link_mut(id).expect("link exists").joint.set_spring(3, kp, target);
    }
}

/// A simulated flexible link: one [`Plant`] trial is a fresh rapier world stepped once per
/// sample in `internal_steps` substeps (1 kHz by default), from rest with the hub at the first
/// reference.
///
/// Per sample the hub's target is the commanded hub angle (reference, plus the ILC input at the
/// motor, or the tool reference plus the input turned into a hub angle by the rigid
/// kinematics), held over the sample; the PD loop `kp (r − θ) − kd θ̇` drives the hub and each
/// flex joint is a spring `k` with the URDF's damping, all integrated implicitly by rapier's
/// multibody. Measured: the motor angle quantised to
/// the encoder, the tip acceleration (mean over the sample, world X/Y, with noise), the rigid
/// estimate `yc = FK(θm)`, a camera's tip position with noise. Truth: tip `x, y`, tip angle,
/// hub angle. Noise for trial k comes from `(seed, k)`; rapier is deterministic, so a trial is
/// reproducible bit for bit.
#[derive(Debug, Clone)]
pub struct FlexibleLinkSim {
    chain: Chain,
    seed: u64,
}

impl FlexibleLinkSim {
    /// A simulator of `chain`.
    pub fn new(chain: Chain, seed: u64) -> Self {
        Self { chain, seed }
    }

    /// The shipped robot with `seed`.
    pub fn default_robot(seed: u64) -> Self {
        Self::new(Chain::default_chain(), seed)
    }

    /// The chain simulated.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The chain straight along x with the hub at 0; `frame` (rad) is the angle of the world's
    /// x axis in the simulation frame, so gravity is turned into it (a trial starting at hub
    /// angle φ simulates in a frame rotated by φ and turns its outputs back).
    fn build(&self, hub: Hub, frame: f64) -> World {
        let s = &self.chain.settings;
        let mut bodies = RigidBodySet::new();
        let mut multibody = MultibodyJointSet::new();
        let base = bodies.insert(RigidBodyBuilder::fixed());
        let mut handles = Vec::new();
        let mut joints = Vec::new();
        let mut along = 0.0;
        let mut parent = base;
        let mut parent_length = 0.0;
        for (i, b) in self.chain.bodies.iter().enumerate() {
            let inertia = Vector::new(b.izz, b.izz, b.izz);
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(along, 0.0, 0.0))
                .additional_mass_properties(MassProperties::new(Vector::new(b.com_x, 0.0, 0.0), b.mass, inertia))
                .can_sleep(false);
            let h = bodies.insert(body);
            let joint = RevoluteJointBuilder::new(Vector::Z)
                .local_anchor1(Vector::new(parent_length, 0.0, 0.0))
                .local_anchor2(Vector::ZERO);
            let jh = multibody.insert(parent, h, joint, true).expect("a chain has no loop");
            // Every joint law is a spring and a damper on the joint coordinate, integrated
            // implicitly by the multibody (a `dt²k` and `dt·d` on the mass matrix): the flex
            // joints' modes are far above what an explicit spring could take at this step
            // (ω·dt > 2), and the hub's PD loop `kp (r − θ) − kd θ̇` is exactly a spring whose
            // rest angle is the reference. No joint is a solver constraint, so the solver has
            // nothing to iterate on.
            let (stiffness, damping) = match (i, hub) {
                (0, Hub::Controlled) => (s.motor.kp_nm_per_rad, s.motor.kd_nms_per_rad + b.damping),
                (0, Hub::Free) => (0.0, b.damping),
                _ => (s.flex.stiffness_nm_per_rad, b.damping),
            };
            let (mb, id) = multibody.get_mut(jh).expect("just inserted");
            let link = mb.link_mut(id).expect("link exists");
            link.joint.set_spring(3, stiffness, 0.0);
            let dof = link.assembly_id();
            // Replaces rapier's default of 0.1 N·m·s/rad on every angular joint: the damping is
            // the URDF's (and the loop's), nothing hidden.
            mb.damping_mut()[dof] = damping;
            handles.push(h);
            joints.push(jh);
            parent = h;
            parent_length = b.length;
            along += b.length;
        }
        // No contacts and no constraints: the joints are exact in reduced coordinates.
        let params = IntegrationParameters {
            // One pipeline step per sample, split by the solver into `internal_steps` substeps
            // of sample_time / internal_steps each, the multibody's dynamics refreshed at every
            // substep: the physics runs at the internal rate while the pipeline's per-step
            // bookkeeping (islands, broad and narrow phase) runs once per sample.
            dt: s.sample_time_s,
            num_solver_iterations: s.internal_steps,
            max_ccd_substeps: 0,
            ..IntegrationParameters::default()
        };
        World {
            pipeline: PhysicsPipeline::new(),
            params,
            islands: IslandManager::new(),
            broad: DefaultBroadPhase::default(),
            narrow: NarrowPhase::new(),
            bodies,
            colliders: ColliderSet::new(),
            impulse: ImpulseJointSet::new(),
            multibody,
            soft: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            gravity: {
                let (c, sn) = (frame.cos(), frame.sin());
                let g = s.gravity;
                Vector::new(c * g[0] + sn * g[1], -sn * g[0] + c * g[1], g[2])
            },
            handles,
            joints,
        }
    }

    /// Tip position (m) and velocity (m/s) in the world.
    fn tip(&self, w: &World) -> (Vector, Vector) {
        let last = *w.handles.last().expect("a segment");
        let b = &w.bodies[last];
        let l = self.chain.bodies.last().expect("a segment").length;
        let p = b.position() * Vector::new(l, 0.0, 0.0);
        (p, b.velocity_at_point(p))
    }

    /// Total mechanical energy of the chain, J: kinetic energy of every body plus the flex
    /// springs' potential energy (gravity acts along the joint axes and does no work).
    fn energy(&self, w: &World) -> f64 {
        let k = self.chain.settings.flex.stiffness_nm_per_rad;
        let kinetic: f64 = w.handles.iter().map(|h| w.bodies[*h].kinetic_energy()).sum();
        let springs: f64 = (1..w.joints.len()).map(|i| 0.5 * k * w.angle(i).powi(2)).sum();
        kinetic + springs
    }

    /// Angular momentum of the chain about the hub axis (world z), N·m·s: `Σ izz ω + m (c × v)`
    /// over the segments and the hub, with `c, v` each body's centre of mass and its velocity.
    fn angular_momentum(&self, w: &World) -> f64 {
        w.handles
            .iter()
            .zip(&self.chain.bodies)
            .map(|(h, b)| {
                let body = &w.bodies[*h];
                let (c, v) = (body.center_of_mass(), body.linvel());
                b.izz * body.angvel().z + body.mass() * (c.x * v.y - c.y * v.x)
            })
            .sum()
    }

    /// A free response: the robot at rest with the hub at 0, an impulse `impulse_ns` (N·s) on
    /// the tip along y during the first sample, then one [`RingSample`] per sample. With
    /// [`Hub::Controlled`] the PD loop holds the hub at 0; with [`Hub::Free`] nothing acts on
    /// the hub. `zero_damping` zeroes every joint's damping. For the mode-frequency, energy and
    /// momentum checks.
    pub fn ring_down(&self, hub: Hub, impulse_ns: f64, samples: usize, zero_damping: bool) -> Vec<RingSample> {
        let mut sim = self.clone();
        if zero_damping {
            for b in sim.chain.bodies.iter_mut() {
                b.damping = 0.0;
            }
        }
        let mut w = sim.build(hub, 0.0);
        let (tip, _) = sim.tip(&w);
        let last = *w.handles.last().expect("a segment");
        // Multibody links take forces, not velocity impulses: the impulse is a constant force
        // over the first sample. Its moment about the segment's centre of mass is added here, not
        // by `add_force_at_point`, because rapier knows a body's centre of mass only after its
        // first step (before, it takes the world origin, and the push turns the arm twice as hard).
        let force = Vector::new(0.0, impulse_ns / sim.chain.settings.sample_time_s, 0.0);
        let com_x = sim.chain.bodies.last().expect("a segment").com_x;
        let com = w.bodies[last].position() * Vector::new(com_x, 0.0, 0.0);
        w.bodies[last].add_force(force, true);
        w.bodies[last].add_torque((tip - com).cross(force), true);
        let mut out = Vec::with_capacity(samples);
        for k in 0..samples {
            if k == 1 {
                w.bodies[last].reset_forces(true);
                w.bodies[last].reset_torques(true);
            }
            w.step();
            let (p, _) = sim.tip(&w);
            out.push(RingSample {
                tip_y_m: p.y,
                flex_rad: (1..w.joints.len()).map(|i| w.angle(i)).sum(),
                energy_j: sim.energy(&w),
                angular_momentum_nms: sim.angular_momentum(&w),
            });
        }
        out
    }

    /// The safety check a trial runs before anything moves: the command's timing and values,
    /// the hub within the URDF's motor limits, no jump of the hub command.
    pub fn check_command(&self, cmd: &TrialCommand) -> Result<(), PlantError> {
        cmd.check_for(self.chain.settings.sample_time_s)?;
        self.hub_command(cmd).map(|_| ())
    }

    /// The hub angle commanded at each sample (rad), of a command [`TrialCommand::check_for`]
    /// has passed.
    fn hub_command(&self, cmd: &TrialCommand) -> Result<Vec<f64>, PlantError> {
        let hub_of = |tool: &Signals| -> Result<Vec<f64>, PlantError> {
            let (x, y) = (tool.get("x")?, tool.get("y")?);
            Ok(x.iter().zip(y).map(|(x, y)| y.atan2(*x)).collect())
        };
        let hub = match cmd.injection {
            InjectionPoint::ToolReference => hub_of(&cmd.play(None)?)?,
            // The motor reference rm is the rigid inverse of the tool reference.
            InjectionPoint::MotorReference => {
                let rm = Signals::new(
                    cmd.reference.sample_time_s(),
                    vec![Channel::new("theta_m", "rad", hub_of(&cmd.reference)?)],
                )?;
                cmd.play(Some(&rm))?.get("theta_m")?.to_vec()
            }
        };
        let motor = &self.chain.bodies[0];
        let (lower, upper) = motor.limits_rad;
        if let Some(i) = hub.iter().position(|h| !(lower..=upper).contains(h)) {
            return Err(PlantError::Refused {
                sample: i,
                reason: format!(
                    "hub command {:.3} rad outside the motor joint's limits [{lower}, {upper}] rad (URDF, link {})",
                    hub[i], motor.name
                ),
            });
        }
        if let Some(i) = (1..hub.len()).find(|&i| (hub[i] - hub[i - 1]).abs() > 0.5) {
            return Err(PlantError::Refused {
                sample: i,
                reason: format!("hub command jumps by {:.3} rad in one sample", hub[i] - hub[i - 1]),
            });
        }
        Ok(hub)
    }
}

impl Plant for FlexibleLinkSim {
    fn describe(&self) -> PlantInfo {
        PlantInfo {
            name: "flexible-link".into(),
            sample_time_s: self.chain.settings.sample_time_s,
            injection_points: vec![InjectionPoint::MotorReference, InjectionPoint::ToolReference],
            measured: ChannelSpec::list(&MEASURED),
            truth: ChannelSpec::list(&TRUTH),
        }
    }

    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        let s = self.chain.settings.clone();
        let ts = s.sample_time_s;
        cmd.check_for(ts)?;
        let hub = self.hub_command(cmd)?;
        let n = hub.len();
        let start = cmd.reference.get("y")?[0].atan2(cmd.reference.get("x")?[0]);
        let mut w = self.build(Hub::Controlled, start);
        let (cs, ss) = (start.cos(), start.sin());
        let turn = |v: Vector| Vector::new(cs * v.x - ss * v.y, ss * v.x + cs * v.y, v.z);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(self.seed, cmd.iteration));
        let mut gauss = move || -> f64 { StandardNormal.sample(&mut rng) };
        let quantum = 2.0 * PI / s.motor.encoder_counts_per_rev as f64;
        let length = self.chain.length();
        let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(n); MEASURED.len() + 4];
        let mut v_prev = turn(self.tip(&w).1);
        for (i, target) in hub.iter().enumerate() {
            if i > 0 {
                w.set_hub_target(*target - start, s.motor.kp_nm_per_rad);
                w.step();
            }
            let (p, v) = self.tip(&w);
            let (p, v) = (turn(p), turn(v));
            let a = if i == 0 { Vector::ZERO } else { (v - v_prev) / ts };
            v_prev = v;
            // The motor angle is relative to where the trial started (the joint's coordinate).
            let theta = start + w.angle(0);
            if !(p.is_finite() && theta.is_finite()) {
                return Err(PlantError::Aborted {
                    sample: i,
                    reason: "the simulation became non-finite".into(),
                });
            }
            if let Some((j, b)) = self.chain.segments().iter().enumerate().find(|(j, b)| {
                let bend = w.angle(j + 1);
                !(b.limits_rad.0..=b.limits_rad.1).contains(&bend)
            }) {
                return Err(PlantError::Aborted {
                    sample: i,
                    reason: format!(
                        "segment {} bent {:.3} rad, past its joint's limits [{}, {}] rad (URDF)",
                        b.name,
                        w.angle(j + 1),
                        b.limits_rad.0,
                        b.limits_rad.1
                    ),
                });
            }
            let theta_m = (theta / quantum).round() * quantum;
            let values = [
                theta_m,
                a.x + s.accelerometer.noise_std * gauss(),
                a.y + s.accelerometer.noise_std * gauss(),
                length * theta_m.cos(),
                length * theta_m.sin(),
                p.x + s.camera.noise_std_m * gauss(),
                p.y + s.camera.noise_std_m * gauss(),
                p.x,
                p.y,
                p.y.atan2(p.x),
                theta,
            ];
            for (c, v) in cols.iter_mut().zip(values) {
                c.push(v);
            }
        }
        let truth = cols.split_off(MEASURED.len());
        Ok(TrialData::new(
            Signals::from_columns(ts, &MEASURED, cols)?,
            Some(Signals::from_columns(ts, &TRUTH, truth)?),
        ))
    }
}
