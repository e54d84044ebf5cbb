//! Why an experiment cannot run.

use ilc_core::{EngineError, EstimateError, LearnError, PlantError, SignalError};
use ilc_ident::IdentError;
use thiserror::Error;

/// Why an experiment cannot run, said as a sentence.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// A plant refused a trial or the path.
    #[error("{0}")]
    Plant(#[from] PlantError),
    /// The engine stopped with an error (including an unstable design).
    #[error("{0}")]
    Engine(#[from] EngineError),
    /// Identification failed.
    #[error("identification: {0}")]
    Ident(#[from] IdentError),
    /// The law could not be built.
    #[error("learning law: {0}")]
    Learn(#[from] LearnError),
    /// The estimator could not be built or tuned.
    #[error("estimator: {0}")]
    Estimate(#[from] EstimateError),
    /// Signals did not fit together.
    #[error("{0}")]
    Signal(#[from] SignalError),
    /// The robot cannot do what the experiment asks (names the key and the robot).
    #[error("{key}: {reason}")]
    Unsupported {
        /// The experiment key, e.g. `estimator`.
        key: &'static str,
        /// Why, naming the robot.
        reason: String,
    },
    /// No Q cutoff candidate passes eq. 8.
    #[error(
        "no Q cutoff in {} Hz keeps eq. 8 below {threshold} (best {best:.3}); lower γ, add lower cutoffs or allow a failing design",
        hz_list(.candidates)
    )]
    NoStableQ {
        /// The candidates tried.
        candidates: Vec<f64>,
        /// The threshold.
        threshold: f64,
        /// Smallest maximum found.
        best: f64,
    },
    /// Writing or reading outputs failed.
    #[error("{0}")]
    Report(#[from] ilc_core::report::ReportError),
}

impl ExperimentError {
    /// The experiment key the error is about, when one is (`law`, `path`, `estimator`…).
    pub fn key(&self) -> Option<&'static str> {
        match self {
            Self::Engine(EngineError::UnstableDesign { .. }) | Self::NoStableQ { .. } => Some("law"),
            Self::Plant(PlantError::Refused { .. }) => Some("path"),
            Self::Unsupported { key, .. } => Some(key),
            _ => None,
        }
    }
}

fn hz_list(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|c| c.to_string()).collect();
    s.join(", ")
}
