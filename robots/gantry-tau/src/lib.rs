//! The Gantry-Tau parallel robot of the reference paper as an `ilc` plugin.
//!
//! - [`GantryTauKinematics`]: closed-form inverse / forward kinematics, Jacobians, cart rates,
//!   singularity margins.
//! - [`GantryTauConfig`]: every parameter, from `gantry_tau.toml`.
//! - [`GantryTauSim`]: the simulated flexible robot, a [`ilc_core::Plant`] that can also be
//!   played sample by sample ([`ilc_core::StreamingPlant`], for the simulated EGM controller).
//! - [`path`]: the paper's test path, a circle, paths from CSV.
//! - [`GantryTauPlugin`] / [`GantryTau`]: the robot as a plugin of the whole workbench
//!   ([`ilc_experiment`]: every experiment, estimator and `ilc` subcommand).
//! - [`cases`]: the paper's three experiments as shipped designs.
//! - [`egm`]: the robot behind ABB EGM (channel map, limits, the simulated controller).
//! - [`evidence`]: the paper's observations of its robot measured on the simulated one.

pub mod cases;
mod check;
mod config;
pub mod egm;
pub mod evidence;
mod kinematics;
pub mod path;
mod plugin;
mod sim;
mod trial;

pub use check::{CollisionChecker, MotionCheck};
pub use config::{
    Accelerometer, Collision, ConfigError, DEFAULT_TOML, Deviation, FrameBox, GantryTauConfig, Gauges, Geometry,
    LAG_TOML, Limits, Mode, Servo,
};
pub use kinematics::{Cluster, GantryTauKinematics, SingularityMargins};
pub use plugin::{GantryTau, GantryTauPlugin, dominant_mode};
pub use sim::{GantryTauSim, MOTOR_CHANNELS};
