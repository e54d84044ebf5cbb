//! The run state saved after every iteration, from which a run resumes.

use super::EngineError;
use crate::{IterationRecord, Signals, StopReason};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format version written into every checkpoint (2: the run identity).
pub const CHECKPOINT_FORMAT: u32 = 2;

/// Everything needed to continue a run at iteration `next_k` exactly as if it never stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// [`CHECKPOINT_FORMAT`].
    pub format: u32,
    /// Hash of the problem, plant, estimator, learning law and limits: a checkpoint of another
    /// run is refused.
    pub fingerprint: String,
    /// What defines the run beyond the engine's own inputs, key by key (the experiment's seed,
    /// the robot's parameters, the law's coefficients, the estimator's parameters…; see
    /// [`crate::Engine::with_identity`]): a resume that differs in any is refused naming it.
    #[serde(default)]
    pub identity: std::collections::BTreeMap<String, String>,
    /// The next iteration to run.
    pub next_k: usize,
    /// `u_{next_k}`.
    pub next_input: Signals,
    /// Samples of `next_input` changed by the limits.
    pub next_limited: usize,
    /// Iteration with the smallest total control error so far.
    pub best_k: usize,
    /// Its input.
    pub best_input: Signals,
    /// Records of iterations 0..next_k.
    pub records: Vec<IterationRecord>,
    /// Set once the run has ended.
    pub stop: Option<StopReason>,
    /// For a run that completed its iterations: `u` of the iteration after the last, with the
    /// samples the limits changed, so that a resume with a larger `iterations` continues the
    /// run exactly as if it had been asked for more from the start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continuation: Option<Continuation>,
}

/// What a completed run needs to go on: see [`Checkpoint::continuation`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Continuation {
    /// The next input was computed and passed the limits.
    Input {
        /// `u_{next_k}`.
        input: Signals,
        /// Samples of it changed by the limits.
        limited: usize,
    },
    /// The law or the limits refused the next input; the reason.
    Refused(String),
}

impl Checkpoint {
    /// The run so far as a [`crate::RunResult`] (stop: the recorded one, or
    /// [`StopReason::AwaitingTrial`] while the run goes on).
    pub fn result(&self) -> crate::RunResult {
        crate::RunResult {
            records: self.records.clone(),
            stop: self.stop.unwrap_or(StopReason::AwaitingTrial),
            best_k: self.best_k,
            best_input: self.best_input.clone(),
            last_input: self.next_input.clone(),
        }
    }

    /// Reads a checkpoint file.
    pub fn load(path: &Path) -> Result<Self, EngineError> {
        let err = |reason: String| EngineError::Checkpoint {
            path: path.to_owned(),
            reason,
        };
        let text = crate::config::read_text_limited(path, crate::config::MAX_DATA_BYTES).map_err(err)?;
        let c: Checkpoint = serde_json::from_str(&text).map_err(|e| err(format!("corrupt: {e}")))?;
        if c.format != CHECKPOINT_FORMAT {
            return Err(err(format!(
                "format {} (this build reads {CHECKPOINT_FORMAT})",
                c.format
            )));
        }
        if c.records.len() != c.next_k {
            return Err(err(format!(
                "{} records for next iteration {}",
                c.records.len(),
                c.next_k
            )));
        }
        Ok(c)
    }

    /// Writes atomically: a crash leaves either the previous checkpoint or this one, never half.
    pub fn save(&self, path: &Path) -> Result<(), EngineError> {
        let err = |reason: String| EngineError::Checkpoint {
            path: path.to_owned(),
            reason,
        };
        let json = serde_json::to_vec(self).map_err(|e| err(e.to_string()))?;
        crate::folder::write_atomic(path, &json).map_err(|e| err(e.to_string()))
    }
}

/// FNV-1a of `bytes`: a short, stable digest (not for security) for run identities and for
/// recognising a file handed in twice.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    Fnv::new().bytes(bytes).finish()
}

/// FNV-1a: a stable, dependency-free fingerprint (not for security).
pub(crate) struct Fnv(u64);

impl Fnv {
    pub(crate) fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    pub(crate) fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        for b in bytes {
            self.0 = (self.0 ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
        self
    }

    pub(crate) fn str(&mut self, s: &str) -> &mut Self {
        self.bytes(s.as_bytes()).bytes(&[0xff])
    }

    /// Every bit of a signal: sample time, names, units, samples.
    pub(crate) fn signals(&mut self, s: &Signals) -> &mut Self {
        self.bytes(&s.sample_time_s().to_bits().to_le_bytes());
        for c in s.channels() {
            self.str(&c.name).str(&c.unit);
            for v in &c.values {
                self.bytes(&v.to_bits().to_le_bytes());
            }
        }
        self
    }

    pub(crate) fn finish(&self) -> u64 {
        self.0
    }
}
