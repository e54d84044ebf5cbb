use crate::{EstimateError, LearnError, PlantError, SignalError};
use std::path::PathBuf;
use thiserror::Error;

/// Why a run stopped with an error (a divergence is not an error: see [`crate::StopReason`]).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EngineError {
    /// The problem's signals are malformed.
    #[error("invalid problem: {0}")]
    Problem(#[source] SignalError),
    /// An engine setting is out of range.
    #[error("invalid engine setting `{field}`: {reason}")]
    Config {
        /// The setting (as named in [`crate::EngineConfig`]).
        field: &'static str,
        /// Why it is refused.
        reason: String,
    },
    /// The plant cannot run this problem, or a trial failed.
    #[error("iteration {k}: plant `{plant}`: {source}")]
    Plant {
        /// Iteration.
        k: usize,
        /// Plant name.
        plant: String,
        /// What the plant said.
        #[source]
        source: PlantError,
    },
    /// The estimator failed.
    #[error("iteration {k}: estimator `{estimator}`: {source}")]
    Estimate {
        /// Iteration.
        k: usize,
        /// Estimator name.
        estimator: String,
        /// What it said.
        #[source]
        source: EstimateError,
    },
    /// The learning filter failed.
    #[error("iteration {k}: learning filter: {source}")]
    Learn {
        /// Iteration.
        k: usize,
        /// What it said.
        #[source]
        source: LearnError,
    },
    /// Signals that must fit together do not (e.g. the estimate lacks a target channel).
    #[error("iteration {k}: {what}: {source}")]
    Signal {
        /// Iteration.
        k: usize,
        /// Which step of the iteration.
        what: &'static str,
        /// The mismatch.
        #[source]
        source: SignalError,
    },
    /// `u_{k+1}` violates a limit and the action is `refuse`.
    #[error("iteration {k}: next input channel `{channel}` sample {sample} = {value} violates {limit_name} = {limit}")]
    InputLimit {
        /// Iteration whose update produced the input.
        k: usize,
        /// Channel of `u`.
        channel: String,
        /// Sample index.
        sample: usize,
        /// The offending value (or step).
        value: f64,
        /// `max_abs` or `max_step`.
        limit_name: &'static str,
        /// The limit.
        limit: f64,
    },
    /// The checkpoint cannot be read, written, or does not belong to this run.
    #[error("checkpoint {}: {reason}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The learning design fails its convergence criterion (eq. 8) and the run was not forced.
    #[error(
        "the learning design violates its convergence criterion: max |Q(1 - L T)| = {max_magnitude:.4} at {argmax_hz:.2} Hz >= {threshold}"
    )]
    UnstableDesign {
        /// The criterion's maximum.
        max_magnitude: f64,
        /// The threshold it had to stay below.
        threshold: f64,
        /// Where the maximum is, Hz.
        argmax_hz: f64,
    },
    /// An observer (progress, CSV writer…) failed.
    #[error("observer: {0}")]
    Observer(String),
}
