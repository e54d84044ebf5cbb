//! The Gantry-Tau parallel robot of the reference paper as an `ilc` plugin.
//!
//! - [`GantryTauKinematics`]: closed-form inverse / forward kinematics, Jacobians, cart rates,
//!   singularity margins.
//! - [`GantryTauConfig`]: every parameter, from `gantry_tau.toml`.

mod config;
mod kinematics;

pub use config::{
    Accelerometer, ConfigError, DEFAULT_TOML, Deviation, GantryTauConfig, Gauges, Geometry, Limits, Mode, Servo,
};
pub use kinematics::{Cluster, GantryTauKinematics, SingularityMargins};
