//! The `LearningFilter` trait: the ILC update law.

use crate::{SignalError, Signals};
use ilc_dsp::DspError;
use thiserror::Error;

/// Why an update could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum LearnError {
    /// Inputs of the wrong shape.
    #[error("{0}")]
    Signal(#[from] SignalError),
    /// A filter could not be applied (e.g. the trial is too short for its padding).
    #[error("{0}")]
    Dsp(#[from] DspError),
    /// Anything else, said in words.
    #[error("{0}")]
    Failed(String),
}

/// Computes `u_{k+1}` from `u_k` and the error `ε_k` (paper eq. 3: `u_{k+1} = Q(u_k + L ε_k)`,
/// or any other law).
///
/// # Implementation
/// `update` must depend only on its arguments and on what was fixed at construction
/// (precomputed factorisations are fine, hidden per-iteration state is not): the engine relies
/// on that to resume a run from a checkpoint. The result has `u`'s layout.
pub trait LearningFilter {
    /// Short description for reports, e.g. `Q(u + 0.9 q^5 e), Q = butter(2, 10 Hz) zero-phase`.
    fn name(&self) -> String;
    /// `u_{k+1}` from `u_k` and `ε_k`.
    fn update(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError>;
}
