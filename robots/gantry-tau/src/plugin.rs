//! The Gantry-Tau as a plugin of the whole workbench: every experiment, estimator and `ilc`
//! subcommand runs on it through [`ilc_experiment`].

use crate::cases::Setup;
use crate::egm;
use crate::{GantryTauConfig, GantryTauSim, MOTOR_CHANNELS, path};
use ilc_core::config::ConfigError;
use ilc_core::file_plant::CommandCheck;
use ilc_core::{
    Channel, InjectionPoint, Kinematics, PerChannel, Plant, PlantError, SignalError, Signals, StreamingPlant,
};
use ilc_egm::{ControllerModel, LoopLaw};
use ilc_estimate::{AxisMode, EkfParams};
use ilc_experiment::{AxisSensors, Controlled, EgmSimulation, IdentPlan, MotorChannel, Robot, RobotPlugin, Sensors};
use std::path::Path;

/// The registry entry: `robot = "gantry-tau"`, parameters from `gantry_tau.toml`.
#[derive(Debug, Clone, Copy, Default)]
pub struct GantryTauPlugin;

impl RobotPlugin for GantryTauPlugin {
    fn name(&self) -> &'static str {
        "gantry-tau"
    }

    fn description(&self) -> &'static str {
        "Gantry-Tau parallel robot (simulated): three carts, closed-form kinematics, flexible structure, accelerometer, length gauges"
    }

    fn load(&self, config: Option<&Path>) -> Result<Box<dyn Robot>, ConfigError> {
        let config = match config {
            Some(p) => GantryTauConfig::from_file(p)?,
            None => GantryTauConfig::default_config(),
        };
        Ok(Box::new(GantryTau::new(config)?))
    }
}

/// The Gantry-Tau with its parameters.
#[derive(Debug, Clone)]
pub struct GantryTau {
    /// The noise-free model (seed 0) for the nominal kinematics, references and checks.
    model: GantryTauSim,
}

/// The dominant mode of the robot's structure along tool axis `axis` (0: X, 1: Y), as the
/// estimators model it: the mode whose base excitation moves the tool most along the axis
/// (participation gain × shape component², the coupling from the rigid acceleration), with
/// its frequency and damping (for the shipped parameters: X 10.5 Hz, Y 11.6 Hz, Table 2).
/// Read off the configuration, so a recalibrated structure is estimated as it is.
pub fn dominant_mode(cfg: &GantryTauConfig, axis: usize) -> Option<AxisMode> {
    cfg.modes
        .iter()
        .map(|m| {
            let norm = m.shape.iter().map(|v| v * v).sum::<f64>().sqrt();
            let c = m.shape[axis] / norm;
            AxisMode {
                frequency_hz: m.frequency_hz,
                damping: m.damping,
                coupling: m.gain * c * c,
            }
        })
        .max_by(|a, b| a.coupling.total_cmp(&b.coupling))
}

impl GantryTau {
    /// The robot with `config` (validated).
    pub fn new(config: GantryTauConfig) -> Result<Self, ConfigError> {
        Ok(Self {
            model: GantryTauSim::new(config, 0)
                .map_err(|e| ConfigError::new(Path::new("<config>"), "robot_config", e.to_string()))?,
        })
    }

    /// The shipped parameters.
    pub fn shipped() -> Self {
        Self::new(GantryTauConfig::default_config()).expect("the shipped config is valid")
    }

    /// The parameters.
    pub fn config(&self) -> &GantryTauConfig {
        self.model.config()
    }

    /// The simulated robot with noise `seed`.
    pub fn sim(&self, seed: u64) -> GantryTauSim {
        GantryTauSim::new(self.config().clone(), seed).expect("validated in new")
    }
}

impl Robot for GantryTau {
    fn name(&self) -> &str {
        "gantry-tau"
    }

    fn sample_time_s(&self) -> f64 {
        self.config().sample_time_s
    }

    fn parameters(&self) -> String {
        serde_json::to_string(self.config()).unwrap_or_default()
    }

    fn plant(&self, seed: u64) -> Result<Box<dyn Plant>, PlantError> {
        Ok(Box::new(self.sim(seed)))
    }

    fn kinematics(&self) -> Box<dyn Kinematics> {
        Box::new(self.model.nominal_kinematics().clone())
    }

    fn channel_descriptions(&self) -> std::collections::BTreeMap<String, String> {
        // The paper's words: motors 1-3 drive the three carts; X, Y, Z the tool position.
        let mut m: std::collections::BTreeMap<String, String> = MOTOR_CHANNELS
            .iter()
            .enumerate()
            .map(|(i, c)| ((*c).to_owned(), format!("motor {}", i + 1)))
            .collect();
        for a in ["x", "y", "z"] {
            m.insert(a.into(), format!("tool position {}", a.to_uppercase()));
            m.insert(format!("acc_{a}"), format!("tool acceleration {}", a.to_uppercase()));
        }
        m
    }

    fn sensors(&self) -> Sensors {
        let eta = self.config().gear_ratio_m_per_rad;
        let axis = |a: &str, mode: Option<AxisMode>| AxisSensors {
            rigid: Some(format!("yc_{a}")),
            accel: Some(format!("acc_{a}")),
            measured: Some(format!("gauge_{a}")),
            mode,
        };
        Sensors {
            motors: MOTOR_CHANNELS
                .iter()
                .map(|c| MotorChannel {
                    channel: c.to_string(),
                    to_joint: eta,
                })
                .collect(),
            // Z: the accelerometer reads gravity there, and no gauge measures it.
            tool: [
                axis("x", dominant_mode(self.config(), 0)),
                axis("y", dominant_mode(self.config(), 1)),
                AxisSensors {
                    rigid: Some("yc_z".into()),
                    ..AxisSensors::default()
                },
            ],
            learned_axes: vec!["x", "y"],
            ekf: EkfParams::default(),
        }
    }

    fn default_path(&self) -> Signals {
        path::default_path_at(self.sample_time_s())
    }

    fn read_path(&self, file: &Path) -> Result<Signals, String> {
        path::from_csv(file, self.sample_time_s()).map_err(|e| e.to_string())
    }

    fn motor_reference(&self, path: &Signals) -> Result<Signals, PlantError> {
        self.model.motor_reference(path)
    }

    fn rest_reference(&self, samples: usize) -> Result<Signals, SignalError> {
        let home = self.config().limits.home;
        Signals::new(
            self.sample_time_s(),
            ["x", "y", "z"]
                .iter()
                .zip(home)
                .map(|(n, v)| Channel::new(*n, "m", vec![v; samples]))
                .collect(),
        )
    }

    fn check_path(&self, path: &Signals, tool_sensor: bool) -> Result<String, PlantError> {
        let m = self.model.validate_path(path, tool_sensor)?;
        Ok(format!(
            "path of {} samples reachable, within strokes; closest links {:.1} mm, closest frame clearance {:.1} mm",
            path.len(),
            m.min_link_distance_m * 1e3,
            m.min_frame_clearance_m * 1e3
        ))
    }

    fn command_check(&self) -> CommandCheck {
        let model = self.model.clone();
        Box::new(move |cmd| model.check_command(cmd).map(|_| ()))
    }

    fn published_table3(&self, controlled: Controlled) -> Option<(String, PerChannel)> {
        // Wallén Axehill et al. 2014, Table 3: the mean of eq. 18 over iterations 5-10.
        let (x, y) = match controlled {
            Controlled::MotorAngles => (13.3, 36.1),
            Controlled::Estimate { .. } => (12.6, 23.9),
            Controlled::ToolMeasurement => (10.3, 24.9),
        };
        let row = [("x".to_owned(), x), ("y".to_owned(), y)].into_iter().collect();
        Some((format!("the paper, {} (Table 3)", controlled.case()), row))
    }

    fn identification(&self, injection: InjectionPoint) -> IdentPlan {
        let (amplitude, orders) = match injection {
            // ±0.4 rad of motor = ±2 mm of cart; the cart loops are first order.
            InjectionPoint::MotorReference => (0.4, vec![(1, 1), (2, 2)]),
            // ±2 mm of tool reference; the structure adds resonances, so higher orders compete.
            InjectionPoint::ToolReference => (0.002, (1..=6).map(|k| (k, k)).collect()),
        };
        IdentPlan {
            samples: 2000,
            lead_in: 50,
            amplitude,
            prbs_bits: 10,
            prbs_hold: 2,
            orders,
            max_delay: 12,
            seeds: [3, 77],
        }
    }

    fn egm_adapter(&self, path: &Signals, setup: &ilc_egm::EgmSetup) -> Result<ilc_egm::EgmPlant, PlantError> {
        let trial = Setup {
            config: self.config().clone(),
            path: path.clone(),
        };
        egm::adapter_for(&trial, setup)
    }

    fn egm_simulation(&self, seed: u64, injection: InjectionPoint, law: LoopLaw) -> Result<EgmSimulation, PlantError> {
        let setup = Setup {
            config: self.config().clone(),
            path: self.default_path(),
        };
        let sim = self.sim(seed);
        let rm = sim.motor_reference(&setup.path)?;
        let plant: Box<dyn StreamingPlant + Send> = Box::new(sim);
        Ok(EgmSimulation {
            model: ControllerModel::new(plant, law, egm::feedback_map())?.with_motor_reference(rm),
            start: egm::start(&setup, injection)?,
            cycles: setup.path.len(),
        })
    }
}
