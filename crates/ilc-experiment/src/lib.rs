//! The experiment layer of `ilc`: what turns the engine into a workbench for any robot.
//!
//! A robot implements [`RobotPlugin`] (its name, its parameter file) and [`Robot`] (its
//! simulated plant, kinematics, what its channels mean, its paths and safety checks). Every
//! experiment on it then runs through **one pipeline**, written once here:
//!
//! 1. the [`Problem`](ilc_core::Problem) of what is [`Controlled`] (paper cases 1–3) on a path;
//! 2. the estimator, built from the robot's [`Sensors`];
//! 3. PRBS identification at the home point *through the estimator* (the paper's
//!    `T = Fu + Fy Tuy`), a design model and an independent validation model per channel;
//! 4. the design of L and Q, with eq. 8 checked on the independent data (measured response
//!    where coherent) and the lifted `‖Q(I − L T)‖₂`;
//! 5. the engine's iterations with a checkpoint after each, keyed by the run's identity;
//! 6. `report.json`, `design.json`, CSV, the figures ([`plots`]) and one self-contained page,
//!    `report.html`, rewritten after every iteration ([`page`]).
//!
//! Nothing here assumes a sample rate, a channel name or an axis: all come from the robot.

mod compare;
mod error;
pub mod export;
mod file;
pub mod page;
mod pipeline;
pub mod plots;
mod registry;
mod robot;
mod spec;

pub use compare::{Comparison, Row, Summary, compare_estimators, table as compare_table};
pub use error::ExperimentError;
pub use file::{DesignOverrides, ExperimentFile, IdentOverrides, LawKind, LawSpec, Loaded, load, load_text};
pub use pipeline::{
    Design, DesignedLaw, Identified, LiftedSummary, MAX_DESIGN_BYTES, Plants, RunOutcome, TrialCheck, build_estimator,
    check, check_capability, check_validation, claim_run_folder, complementary_candidates, design_grid, design_law,
    design_on_models, ekf, ident_plan, identify, identity, learning_channels, lifted_check, problem, run, run_files,
    run_on, tool_kalman, tune_complementary, worst,
};
pub use registry::Registry;
pub use robot::{AXES, AxisSensors, EgmSimulation, MotorChannel, Robot, RobotPlugin, Sensors};
pub use spec::{
    Controlled, DesignPlan, EngineSettings, EstimatorChoice, ExperimentSpec, IdentPlan, LawChoice, RunOptions,
};
