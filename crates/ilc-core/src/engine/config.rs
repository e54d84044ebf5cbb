//! Stopping rules and input limits of a run.

use serde::{Deserialize, Serialize};

/// How the engine runs: how long, when to stop early, how to bound `u`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineConfig {
    /// Learning updates: trials k = 0..=iterations are run (k = 0 without learned input).
    /// Default: 10, as in the paper.
    pub iterations: usize,
    /// Stop early when every channel's RMS of `ε_k` is at or below this (units of the target).
    /// Default: none.
    pub tolerance_rms: Option<f64>,
    /// Divergence guard: stop when `‖ε_k‖` (all channels) exceeds this factor times the best
    /// `‖ε‖` so far, or is not finite; the best `u` is kept. Default: 2. `None` disables it.
    pub divergence_factor: Option<f64>,
    /// Bounds on `u`.
    pub limits: InputLimits,
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            iterations: 10,
            tolerance_rms: None,
            divergence_factor: Some(2.0),
            limits: InputLimits::default(),
        }
    }
}

/// Bounds on the ILC input, applied to every `u_{k+1}` before it is sent.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputLimits {
    /// Largest `|u|` (units of `u`), every channel. Default: none.
    pub max_abs: Option<f64>,
    /// Largest `|u[t] − u[t−1]|` per sample (units of `u`), with `u[−1] = 0` so the first sample
    /// cannot jump either. Default: none.
    pub max_step: Option<f64>,
    /// What to do with a violation. Default: clamp.
    pub action: LimitAction,
}

/// The first sample of a signal outside [`InputLimits`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitViolation {
    /// Sample index.
    pub sample: usize,
    /// `"max_abs"` or `"max_step"`.
    pub limit_name: &'static str,
    /// `u[t]` for `max_abs`, `u[t] − u[t−1]` for `max_step` (units of `u`).
    pub value: f64,
    /// The limit it exceeds.
    pub limit: f64,
}

impl InputLimits {
    /// The first limit that is set but not finite and > 0, as `(key, value)`.
    pub fn invalid(&self) -> Option<(&'static str, f64)> {
        [("max_abs", self.max_abs), ("max_step", self.max_step)]
            .into_iter()
            .find_map(|(key, v)| v.filter(|x| !(x.is_finite() && *x > 0.0)).map(|x| (key, x)))
    }

    /// Whether any limit is set.
    pub fn any(&self) -> bool {
        self.max_abs.is_some() || self.max_step.is_some()
    }

    /// The first sample of `values` outside the limits (amplitude checked before rate, with
    /// `u[−1] = 0`), or `None`.
    pub fn first_violation(&self, values: &[f64]) -> Option<LimitViolation> {
        let mut prev = 0.0;
        for (sample, &v) in values.iter().enumerate() {
            let abs = self.max_abs.filter(|&l| v.abs() > l).map(|l| ("max_abs", v, l));
            let step = self
                .max_step
                .filter(|&l| (v - prev).abs() > l)
                .map(|l| ("max_step", v - prev, l));
            if let Some((limit_name, value, limit)) = abs.or(step) {
                return Some(LimitViolation {
                    sample,
                    limit_name,
                    value,
                    limit,
                });
            }
            prev = v;
        }
        None
    }
}

/// What the engine does when `u_{k+1}` violates [`InputLimits`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitAction {
    /// Saturate (amplitude first, then rate, forward in time) and count the samples touched.
    #[default]
    Clamp,
    /// Stop the run with an error naming the channel and sample.
    Refuse,
}
