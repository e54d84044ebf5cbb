//! The paper's three cases on the flexible link as shipped designs. They run through the
//! framework's one pipeline ([`ilc_experiment::run`]); what is the flexible link's own is only
//! which estimator each case uses and how much the error may fluctuate at convergence.

use crate::FlexibleLink;
use ilc_core::Observer;
use ilc_experiment::{Controlled, EstimatorChoice, ExperimentError, ExperimentSpec, Robot, RunOptions, RunOutcome};
use std::path::Path;

/// The cases this robot ships: motor angle, complementary-filter tip estimate, camera.
pub const CASES: [Controlled; 3] = [
    Controlled::MotorAngles,
    Controlled::Estimate {
        estimator: EstimatorChoice::Complementary { cutoff_hz: None },
    },
    Controlled::ToolMeasurement,
];

/// The shipped design of a case: L = 0.9 Ĝ⁻¹, the highest Q that passes eq. 8 on independent
/// data; the divergence guard at 4× the best error: at convergence the error sits at the
/// estimate's noise floor and fluctuates by up to 2× between trials.
pub fn shipped(controlled: Controlled, seed: u64) -> ExperimentSpec {
    let mut spec = ExperimentSpec::new(controlled, seed);
    spec.engine.divergence_factor = 4.0;
    spec
}

/// Runs the three cases with `seed` on the shipped robot, each into `out/<case>`.
pub fn run_cases(out: &Path, seed: u64) -> Result<Vec<RunOutcome>, ExperimentError> {
    let robot = FlexibleLink::shipped();
    let path = robot.default_path();
    CASES
        .iter()
        .map(|c| {
            let spec = shipped(*c, seed);
            let dir = out.join(c.case());
            // The run's files are claimed, so `ilc report` may re-render the folder later.
            let _folder = ilc_experiment::claim_run_folder(&dir, "flexible-link cases", spec.engine.iterations)?;
            ilc_experiment::run(
                &spec,
                &robot,
                &path,
                &dir,
                RunOptions::default(),
                &mut () as &mut dyn Observer,
            )
        })
        .collect()
}
