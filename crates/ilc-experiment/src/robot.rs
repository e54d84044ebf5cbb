//! The robot plugin: what a robot offers the workbench so that every experiment, estimator and
//! subcommand is built for it generically.

use crate::IdentPlan;
use ilc_core::config::ConfigError;
use ilc_core::file_plant::CommandCheck;
use ilc_core::{InjectionPoint, Kinematics, Plant, PlantError, PlantInfo, SignalError, Signals, StreamingPlant};
use ilc_egm::{ControllerModel, EgmPlant, EgmSetup, LoopLaw};
use ilc_estimate::{AxisMode, EkfParams};
use std::path::Path;

/// A robot as a registry entry: its name and how to read its parameter file.
///
/// # Implementation
/// `load` reads the robot's own TOML (unknown keys refused, errors naming the file and the key)
/// or, given `None`, the parameters shipped with the plugin. Keep the plugin a unit struct: the
/// `ilc` binary registers it by type (`Registry::new().with(MyRobot)`).
pub trait RobotPlugin: Send + Sync {
    /// The name experiment files use (`robot = "..."`) and reports carry.
    fn name(&self) -> &'static str;
    /// One line for `ilc robots`.
    fn description(&self) -> &'static str;
    /// The robot with the parameters of `config`, or the shipped ones.
    fn load(&self, config: Option<&Path>) -> Result<Box<dyn Robot>, ConfigError>;
}

/// A robot with its parameters: the simulated plant, the kinematics, what its channels mean,
/// its paths and its safety checks.
///
/// # Implementation
/// Everything a run needs about the robot comes from here; the pipeline assumes no sample rate,
/// channel name or axis of its own. `plant(seed)` must be reproducible (see [`Plant`]).
/// `check_command` must refuse anything the robot cannot do safely before it moves: the
/// file workflow and hardware adapters run it before every trial.
pub trait Robot {
    /// The plugin's name.
    fn name(&self) -> &str;
    /// Sample time of commands and measurements, s.
    fn sample_time_s(&self) -> f64;
    /// The parameters as canonical text (a resumed run must have the same: run identity).
    fn parameters(&self) -> String;
    /// The simulated robot with noise `seed`.
    fn plant(&self, seed: u64) -> Result<Box<dyn Plant>, PlantError>;
    /// What the robot's plant accepts and measures (default: the simulated one's description).
    fn plant_info(&self) -> Result<PlantInfo, PlantError> {
        Ok(self.plant(0)?.describe())
    }
    /// The controller's nominal kinematics (what the EKF measures the joints through).
    fn kinematics(&self) -> Box<dyn Kinematics>;
    /// What the measured channels mean.
    fn sensors(&self) -> Sensors;
    /// The shipped reference path (tool channels named after [`Sensors::tool`] axes, m).
    fn default_path(&self) -> Signals;
    /// A reference path from a file (the robot's own format), at its sample time (default:
    /// refused, naming the robot).
    fn read_path(&self, file: &Path) -> Result<Signals, String> {
        Err(format!("{}: {} reads no path files", file.display(), self.name()))
    }
    /// The motor references that put the tool on `path` (default: [`Robot::kinematics`]'
    /// inverse of every sample, each joint divided by its [`MotorChannel::to_joint`]; a path
    /// without a `z` channel lies in z = 0). An unreachable sample is refused, naming it.
    fn motor_reference(&self, path: &Signals) -> Result<Signals, PlantError> {
        let (kin, motors) = (self.kinematics(), self.sensors().motors);
        let zeros = vec![0.0; path.len()];
        let (x, y) = (path.get("x")?, path.get("y")?);
        let z = path.get("z").unwrap_or(&zeros);
        let mut q: Vec<Vec<f64>> = vec![Vec::with_capacity(path.len()); motors.len()];
        for i in 0..path.len() {
            let joints = kin
                .inverse(&nalgebra::Vector3::new(x[i], y[i], z[i]))
                .map_err(|e| PlantError::Refused {
                    sample: i,
                    reason: e.to_string(),
                })?;
            for (c, m) in motors.iter().enumerate() {
                q[c].push(joints[c] / m.to_joint);
            }
        }
        let channels = motors
            .iter()
            .zip(q)
            .map(|(m, v)| ilc_core::Channel::new(m.channel.clone(), "rad", v))
            .collect();
        Ok(Signals::new(path.sample_time_s(), channels)?)
    }
    /// `samples` samples of the tool reference held at the home point, where identification
    /// trials run (default: where the default path starts).
    fn rest_reference(&self, samples: usize) -> Result<Signals, SignalError> {
        let start = self.default_path();
        let channels = start
            .channels()
            .iter()
            .map(|c| ilc_core::Channel::new(c.name.clone(), c.unit.clone(), vec![c.values[0]; samples]))
            .collect();
        Signals::new(start.sample_time_s(), channels)
    }
    /// Checks a path before any trial (reach, strokes, collisions; and the tool sensor's range
    /// when `tool_sensor`, the ILC then feeding on it); a summary line when it passes (default:
    /// every sample reachable by [`Robot::motor_reference`]).
    fn check_path(&self, path: &Signals, tool_sensor: bool) -> Result<String, PlantError> {
        let _ = tool_sensor;
        self.motor_reference(path)?;
        Ok(format!("path of {} samples reachable", path.len()))
    }
    /// The robot's safety check of one command, for plants that run elsewhere.
    fn command_check(&self) -> CommandCheck;
    /// The identification defaults at `injection` (amplitude, PRBS, orders, delays).
    fn identification(&self, injection: InjectionPoint) -> IdentPlan;
    /// The result a publication reports for this robot in case `controlled`, per tool axis, %
    /// of iteration 0 (the mean of eq. 18 over iterations 5–10, like the paper's Table 3), with
    /// where it is from: shown beside a run's own on its page. Default: none.
    fn published_table3(&self, controlled: crate::Controlled) -> Option<(String, ilc_core::PerChannel)> {
        let _ = controlled;
        None
    }
    /// What each channel is, in words a figure's reader knows (`theta_m1` → `motor 1`), by
    /// channel name: panel titles read "motor 1 (θm1)". Channels left out are titled by their
    /// symbol alone. Default: none.
    fn channel_descriptions(&self) -> std::collections::BTreeMap<String, String> {
        std::collections::BTreeMap::new()
    }
    /// The adapter that runs this robot's trials of `path` on its ABB controller over EGM, with
    /// the link of `setup` (`ilc run --egm egm.toml`): its channels, limits, motor references
    /// and workspace check (default: refused, naming the robot).
    fn egm_adapter(&self, path: &Signals, setup: &EgmSetup) -> Result<EgmPlant, PlantError> {
        let _ = (path, setup);
        Err(PlantError::Failed(format!(
            "{} offers no EGM adapter (no mapping of its channels to an ABB controller)",
            self.name()
        )))
    }
    /// The simulated robot (noise `seed`) inside the EGM position loop `law`, played at
    /// `injection`, for `ilc serve` (default: refused, naming the robot: a robot offers it once
    /// its simulation can be played one sample at a time, [`StreamingPlant`]).
    fn egm_simulation(&self, seed: u64, injection: InjectionPoint, law: LoopLaw) -> Result<EgmSimulation, PlantError> {
        let _ = (seed, injection, law);
        Err(PlantError::Failed(format!(
            "{} offers no simulated EGM controller (its simulation does not stream sample by sample)",
            self.name()
        )))
    }
}

/// A robot's simulation behind a simulated EGM controller ([`Robot::egm_simulation`]).
pub struct EgmSimulation {
    /// The position loop around the streaming simulation.
    pub model: ControllerModel<Box<dyn StreamingPlant + Send>>,
    /// Where the robot rests before a session, in the played channels (m or rad).
    pub start: Vec<f64>,
    /// Cycles of one session: the shipped path's length.
    pub cycles: usize,
}

/// One motor angle channel and the factor that turns it into the kinematics' joint unit
/// (Gantry-Tau: 0.005 m/rad of cart per motor radian; a direct drive: 1).
#[derive(Debug, Clone, PartialEq)]
pub struct MotorChannel {
    /// Measured channel, rad.
    pub channel: String,
    /// Joint units per rad.
    pub to_joint: f64,
}

/// The sensors along one task axis of the tool (X, Y or Z).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AxisSensors {
    /// The rigid-body estimate `yc = FK(θm η)` the controller computes, m.
    pub rigid: Option<String>,
    /// The tool accelerometer along this axis (gravity removed), m/s².
    pub accel: Option<String>,
    /// A measurement of the tool position itself (length gauges, a camera), m; may hold NaN
    /// where out of range.
    pub measured: Option<String>,
    /// The dominant structural mode along this axis (for the Kalman estimators).
    pub mode: Option<AxisMode>,
}

/// What a robot's measured channels mean, so that every estimator is built generically.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensors {
    /// Motor angles, one per joint of [`Robot::kinematics`], in its order.
    pub motors: Vec<MotorChannel>,
    /// Sensors along the task axes X, Y, Z.
    pub tool: [AxisSensors; 3],
    /// The task axes ILC learns on at the tool reference (`x`, `y`, `z`), in order.
    pub learned_axes: Vec<&'static str>,
    /// Noise levels of the EKF on this robot.
    pub ekf: EkfParams,
}

/// Task axis names in the order of [`Sensors::tool`].
pub const AXES: [&str; 3] = ["x", "y", "z"];

impl AxisSensors {
    /// An axis with the rigid estimate `yc_<axis>` and the accelerometer `acc_<axis>`.
    pub fn rigid_and_accel(axis: &str) -> Self {
        Self {
            rigid: Some(format!("yc_{axis}")),
            accel: Some(format!("acc_{axis}")),
            ..Self::default()
        }
    }
}

impl MotorChannel {
    /// A motor channel measured in the kinematics' own joint unit.
    pub fn direct(channel: &str) -> Self {
        Self {
            channel: channel.into(),
            to_joint: 1.0,
        }
    }
}

impl Sensors {
    /// The sensors of a learned axis (`x`, `y` or `z`).
    pub fn axis(&self, name: &str) -> Option<&AxisSensors> {
        AXES.iter().position(|a| *a == name).map(|i| &self.tool[i])
    }
}
