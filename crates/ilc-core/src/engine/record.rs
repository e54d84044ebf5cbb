//! What the engine records about each iteration and about the whole run.

use crate::Signals;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Per-channel values keyed by channel name.
pub type PerChannel = BTreeMap<String, f64>;

/// Summary of iteration k. Percentages are relative to iteration 0 of the same run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Iteration index (0 = first trial, `u_0`).
    pub k: usize,
    /// `‖r − z_k‖₂` per tool axis from the plant's truth, m (empty without truth).
    #[serde(with = "crate::nonfinite::map")]
    pub tool_error_norm: PerChannel,
    /// Paper eq. 18: `100 · ‖r − z_k‖₂ / ‖r − z_0‖₂`, % (empty without truth).
    #[serde(with = "crate::nonfinite::map")]
    pub tool_error_percent: PerChannel,
    /// `‖rm − θm,k‖₂` per motor, in the order of the motor reference.
    #[serde(with = "crate::nonfinite::vec")]
    pub motor_error_norm: Vec<f64>,
    /// Paper eq. 17: `100 · ‖rm − θm,k‖₂ / ‖rm − θm,0‖₂` per motor, %.
    #[serde(with = "crate::nonfinite::vec")]
    pub motor_error_percent: Vec<f64>,
    /// RMS of `ẑ_k − truth` for estimate channels the truth also has.
    #[serde(with = "crate::nonfinite::map")]
    pub estimate_error_rms: PerChannel,
    /// `‖ε_k‖₂ = ‖target − ẑ_k‖₂` per channel: the error that drives learning.
    #[serde(with = "crate::nonfinite::map")]
    pub control_error_norm: PerChannel,
    /// `100 · ‖ε_k‖₂ / ‖ε_0‖₂` per channel, %.
    #[serde(with = "crate::nonfinite::map")]
    pub control_error_percent: PerChannel,
    /// RMS of `u_k` per channel.
    #[serde(with = "crate::nonfinite::map")]
    pub input_rms: PerChannel,
    /// Samples of `u_k` that the input limits changed when it was formed.
    pub limited_samples: usize,
    /// The plant's own diagnostics of this trial ([`crate::TrialData::diagnostics`]).
    #[serde(
        default,
        skip_serializing_if = "std::collections::BTreeMap::is_empty",
        with = "crate::nonfinite::map"
    )]
    pub plant: std::collections::BTreeMap<String, f64>,
}

impl IterationRecord {
    /// `√Σ_channels ‖ε_k‖²`: the total error the divergence guard and "best" use.
    pub fn total_control_error(&self) -> f64 {
        self.control_error_norm.values().map(|v| v * v).sum::<f64>().sqrt()
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// All configured iterations ran.
    Completed,
    /// Every channel reached the RMS tolerance.
    Converged,
    /// The divergence guard fired (error grew past the factor, or went non-finite).
    Diverged,
    /// The run goes on outside this process and waits for the next trial (file workflow).
    AwaitingTrial,
}

impl std::fmt::Display for StopReason {
    /// As in `report.json`: `completed`, `converged`, `diverged`, `awaiting_trial`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Completed => "completed",
            Self::Converged => "converged",
            Self::Diverged => "diverged",
            Self::AwaitingTrial => "awaiting_trial",
        })
    }
}

/// The outcome of a run: one record per finished iteration, and the inputs to keep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// One record per finished iteration, k = 0, 1, …
    pub records: Vec<IterationRecord>,
    /// Why the run ended.
    pub stop: StopReason,
    /// Iteration with the smallest total control error.
    pub best_k: usize,
    /// The `u` that produced it: what to use in production, and what a diverged run falls back to.
    pub best_input: Signals,
    /// The last `u` the engine formed (after the last update; equals the last trial's input when
    /// the run stopped without an update).
    pub last_input: Signals,
}
