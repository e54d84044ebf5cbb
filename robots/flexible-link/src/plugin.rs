//! The flexible link as a plugin of the whole workbench: every experiment, estimator and `ilc`
//! subcommand runs on it through [`ilc_experiment`].

use crate::{Chain, FlexibleLinkSim, LinkKinematics, path};
use ilc_core::config::ConfigError;
use ilc_core::file_plant::CommandCheck;
use ilc_core::{Channel, InjectionPoint, Kinematics, Plant, PlantError, SignalError, Signals, TrialCommand};
use ilc_estimate::{EkfParams, ToolKalmanParams};
use ilc_experiment::{AxisSensors, IdentPlan, MotorChannel, Robot, RobotPlugin, Sensors};
use std::path::Path;

/// The registry entry: `robot = "flexible-link"`, parameters from `flexible_link.toml` and the
/// URDF it names.
#[derive(Debug, Clone, Copy, Default)]
pub struct FlexibleLinkPlugin;

impl RobotPlugin for FlexibleLinkPlugin {
    fn name(&self) -> &'static str {
        "flexible-link"
    }

    fn description(&self) -> &'static str {
        "flexible link (simulated, rapier3d-f64 from a URDF): PD hub, bending arm, tip accelerometer, camera"
    }

    fn load(&self, config: Option<&Path>) -> Result<Box<dyn Robot>, ConfigError> {
        let chain = match config {
            Some(p) => Chain::from_file(p)?,
            None => Chain::default_chain(),
        };
        Ok(Box::new(FlexibleLink { chain }))
    }
}

/// The flexible link with its chain.
#[derive(Debug, Clone)]
pub struct FlexibleLink {
    /// The validated chain.
    pub chain: Chain,
}

impl FlexibleLink {
    /// The shipped robot.
    pub fn shipped() -> Self {
        Self {
            chain: Chain::default_chain(),
        }
    }

    fn hub_angles(path: &Signals) -> Result<Signals, PlantError> {
        let (x, y) = (path.get("x")?, path.get("y")?);
        Ok(Signals::new(
            path.sample_time_s(),
            vec![Channel::new(
                "theta_m",
                "rad",
                x.iter().zip(y).map(|(x, y)| y.atan2(*x)).collect(),
            )],
        )?)
    }
}

impl Robot for FlexibleLink {
    fn name(&self) -> &str {
        "flexible-link"
    }

    fn sample_time_s(&self) -> f64 {
        self.chain.settings.sample_time_s
    }

    fn parameters(&self) -> String {
        serde_json::to_string(&self.chain).unwrap_or_default()
    }

    fn plant(&self, seed: u64) -> Result<Box<dyn Plant>, PlantError> {
        Ok(Box::new(FlexibleLinkSim::new(self.chain.clone(), seed)))
    }

    fn kinematics(&self) -> Box<dyn Kinematics> {
        Box::new(LinkKinematics {
            length: self.chain.length(),
        })
    }

    fn channel_descriptions(&self) -> std::collections::BTreeMap<String, String> {
        [
            ("theta_m", "hub motor"),
            ("x", "tip position X"),
            ("y", "tip position Y"),
            ("tip_angle", "tip angle"),
            ("hub_angle", "hub angle"),
        ]
        .into_iter()
        .map(|(c, d)| (c.to_owned(), d.to_owned()))
        .collect()
    }

    fn sensors(&self) -> Sensors {
        let axis = |a: &str| AxisSensors {
            rigid: Some(format!("yc_{a}")),
            accel: Some(format!("acc_{a}")),
            measured: Some(format!("cam_{a}")),
            mode: None,
        };
        Sensors {
            motors: vec![MotorChannel {
                channel: "theta_m".into(),
                to_joint: 1.0,
            }],
            tool: [axis("x"), axis("y"), AxisSensors::default()],
            // The tip swings across the arm: Y is where it bends and where ILC learns.
            learned_axes: vec!["y"],
            // The hub angle misses the tip by its deflection (a few mrad): that, not the
            // encoder, is the joint measurement's error.
            ekf: EkfParams {
                axis: ToolKalmanParams {
                    accel_std: self.chain.settings.accelerometer.noise_std,
                    ..ToolKalmanParams::default()
                },
                joint_std: 2e-3,
                ..EkfParams::default()
            },
        }
    }

    fn default_path(&self) -> Signals {
        path::default_path(self.chain.length(), self.sample_time_s())
    }

    fn read_path(&self, file: &Path) -> Result<Signals, String> {
        Err(format!(
            "{}: flexible-link reads no path files: its path is the swing of `flexible_link::path` (edit the chain's files instead)",
            file.display()
        ))
    }

    fn motor_reference(&self, path: &Signals) -> Result<Signals, PlantError> {
        Self::hub_angles(path)
    }

    fn rest_reference(&self, samples: usize) -> Result<Signals, SignalError> {
        Signals::new(
            self.sample_time_s(),
            vec![
                Channel::new("x", "m", vec![self.chain.length(); samples]),
                Channel::new("y", "m", vec![0.0; samples]),
            ],
        )
    }

    fn check_path(&self, path: &Signals, _tool_sensor: bool) -> Result<String, PlantError> {
        let cmd = TrialCommand {
            iteration: 0,
            input: path.select(&["y"])?.zeros_like(),
            reference: path.clone(),
            injection: InjectionPoint::ToolReference,
        };
        FlexibleLinkSim::new(self.chain.clone(), 0).check_command(&cmd)?;
        let (lo, hi) = self.chain.bodies[0].limits_rad;
        Ok(format!(
            "path of {} samples: hub within the URDF's limits [{lo}, {hi}] rad; {} segments, {:.3} m",
            path.len(),
            self.chain.segments().len(),
            self.chain.length()
        ))
    }

    fn command_check(&self) -> CommandCheck {
        let sim = FlexibleLinkSim::new(self.chain.clone(), 0);
        Box::new(move |cmd| sim.check_command(cmd))
    }

    fn identification(&self, _injection: InjectionPoint) -> IdentPlan {
        IdentPlan {
            samples: 2000,
            lead_in: 50,
            // ±0.02 rad of hub or ±20 mm of tip across the arm.
            amplitude: 0.02,
            prbs_bits: 10,
            prbs_hold: 3,
            orders: (1..=6).map(|k| (k, k)).collect(),
            max_delay: 10,
            seeds: [3, 77],
        }
    }
}
