//! The iteration engine, its settings, records, checkpoints and observer hooks.

mod checkpoint;
mod config;
mod error;
mod observer;
mod problem;
mod record;
mod run;

pub use checkpoint::{CHECKPOINT_FORMAT, Checkpoint, Continuation, fnv1a};
pub use config::{EngineConfig, InputLimits, LimitAction, LimitViolation};
pub use error::EngineError;
pub use observer::{IterationView, Observer, ObserverError, RunStart};
pub use problem::Problem;
pub use record::{IterationRecord, PerChannel, RunResult, StopReason};
pub use run::Engine;
