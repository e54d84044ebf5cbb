//! A flexible link robot for `ilc`: a motor-driven hub and a bending arm, described by a URDF
//! (`flexible_link.urdf`, N rigid segments on revolute joints) and `flexible_link.toml`, and
//! simulated as a rapier3d-f64 multibody. It shares nothing with the Gantry-Tau but the traits.
//!
//! - [`Chain`]: the validated URDF chain and the settings.
//! - [`FlexibleLinkSim`]: the simulated robot, a [`ilc_core::Plant`].
//! - [`LinkKinematics`]: the rigid chain's forward / inverse kinematics and Jacobian, an
//!   [`ilc_core::Kinematics`].
//! - [`path`]: the default swing motion of the tip.
//! - [`FlexibleLinkPlugin`] / [`FlexibleLink`]: the robot as a plugin of the whole workbench.
//! - [`cases`]: the paper's three cases on this robot as shipped designs.

pub mod cases;
mod kinematics;
mod model;
pub mod path;
mod plugin;
mod sim;

pub use kinematics::LinkKinematics;
pub use model::{Accelerometer, Body, Camera, Chain, DEFAULT_TOML, DEFAULT_URDF, Flex, Motor, Settings};
pub use plugin::{FlexibleLink, FlexibleLinkPlugin};
pub use sim::{FlexibleLinkSim, Hub, MEASURED, RingSample};
