//! The paper's three experiments (section 5) on the Gantry-Tau as shipped designs. They run
//! through the framework's one pipeline ([`ilc_experiment::run`]); what is the Gantry-Tau's
//! own is only here: which law each case ships with, and the robot + path a hardware session
//! is set up with.

use crate::{GantryTau, GantryTauConfig, GantryTauSim, path};
use ilc_core::{Observer, PlantError, Signals};
use ilc_experiment::{Controlled, EstimatorChoice, ExperimentError, ExperimentSpec, LawChoice, RunOptions, RunOutcome};
use std::path::Path;

/// Paper case 1: ILC on the motor angle references, `ε = rm − θm` (three SISO loops).
pub const CASE1: Controlled = Controlled::MotorAngles;
/// Paper case 2: ILC on the tool reference, `ε = r − ẑ` with ẑ from the complementary filter
/// (eq. 10), its cutoff tuned on a separate simulated trial.
pub const CASE2: Controlled = Controlled::Estimate {
    estimator: EstimatorChoice::Complementary { cutoff_hz: None },
};
/// Paper case 3: ILC on the tool reference, `ε = r − z` with z from the length gauges.
pub const CASE3: Controlled = Controlled::ToolMeasurement;

/// The shipped design of a case: L = 0.9 T̂⁻¹ by stable inversion of the identified model; Q
/// 10 Hz in case 1 (as the paper), else the highest cutoff that passes eq. 8.
pub fn shipped(controlled: Controlled, seed: u64) -> ExperimentSpec {
    let mut spec = ExperimentSpec::new(controlled, seed);
    if controlled == CASE1 {
        spec.law = LawChoice::ModelInverse {
            gamma: 0.9,
            q_cutoff_hz: Some(10.0),
        };
    }
    spec
}

/// The paper's exact law (eq. 21: γ = 0.9, δ = 5, Q = 2nd-order Butterworth 10 Hz).
pub fn paper_p_type(controlled: Controlled, seed: u64) -> ExperimentSpec {
    ExperimentSpec {
        law: LawChoice::PType {
            gamma: 0.9,
            delta: Some(5),
            q_cutoff_hz: Some(10.0),
        },
        label: format!("{}-paper-p-type", controlled.case()),
        ..shipped(controlled, seed)
    }
}

/// The robot and the path a session runs on (what a hardware adapter is configured with).
#[derive(Debug, Clone)]
pub struct Setup {
    /// The robot's parameters.
    pub config: GantryTauConfig,
    /// The tool reference path (`x, y, z`, m).
    pub path: Signals,
}

impl Default for Setup {
    /// The shipped `gantry_tau.toml` and the paper's default path.
    fn default() -> Self {
        Self {
            config: GantryTauConfig::default_config(),
            path: path::default_path(),
        }
    }
}

impl Setup {
    /// The robot of this setup, as the workbench sees it.
    pub fn robot(&self) -> Result<GantryTau, PlantError> {
        GantryTau::new(self.config.clone()).map_err(|e| PlantError::Failed(e.to_string()))
    }

    /// The simulated robot of this setup with noise `seed`.
    pub fn sim(&self, seed: u64) -> Result<GantryTauSim, PlantError> {
        GantryTauSim::new(self.config.clone(), seed).map_err(|e| PlantError::Failed(e.to_string()))
    }
}

/// Runs `spec` on the shipped Gantry-Tau and the paper's path into `out`.
pub fn run_case(spec: &ExperimentSpec, out: &Path, options: RunOptions) -> Result<RunOutcome, ExperimentError> {
    run_case_with(spec, &Setup::default(), out, options, &mut ())
}

/// [`run_case`] on any robot configuration and path, with an observer (progress).
pub fn run_case_with(
    spec: &ExperimentSpec,
    setup: &Setup,
    out: &Path,
    options: RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, ExperimentError> {
    ilc_experiment::run(spec, &setup.robot()?, &setup.path, out, options, observer)
}
