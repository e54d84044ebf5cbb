//! Hooks the engine calls as a run proceeds: progress bars, logs, CSV writers.

use crate::{IterationRecord, PlantInfo, RunResult, Signals, TrialCommand, TrialData};

/// Error type observers return; the engine stops the run with it.
pub type ObserverError = Box<dyn std::error::Error + Send + Sync>;

/// The run as it starts.
#[derive(Debug, Clone)]
pub struct RunStart<'a> {
    /// The plant's description.
    pub plant: &'a PlantInfo,
    /// First iteration this call runs (> 0 when resumed).
    pub first_k: usize,
    /// Last iteration planned.
    pub last_k: usize,
}

/// Iteration k just finished, with everything it produced.
#[derive(Debug, Clone, Copy)]
pub struct IterationView<'a> {
    /// The summary.
    pub record: &'a IterationRecord,
    /// The command of trial k (r, u_k).
    pub command: &'a TrialCommand,
    /// Measurements and truth.
    pub trial: &'a TrialData,
    /// `ẑ_k`.
    pub estimate: &'a Signals,
    /// `ε_k`.
    pub error: &'a Signals,
    /// Last iteration planned.
    pub last_k: usize,
}

/// Called by the engine; every method defaults to doing nothing.
///
/// # Implementation
/// `on_iteration` may be called again for the same k after a resume (the engine calls it
/// before saving the checkpoint, so a crash in between repeats the iteration): write outputs
/// idempotently, e.g. overwrite `signals/iter_K.csv`.
pub trait Observer {
    /// The run starts (or resumes).
    fn on_start(&mut self, _start: &RunStart<'_>) -> Result<(), ObserverError> {
        Ok(())
    }
    /// Iteration `view.record.k` finished.
    fn on_iteration(&mut self, _view: &IterationView<'_>) -> Result<(), ObserverError> {
        Ok(())
    }
    /// The run ended.
    fn on_finish(&mut self, _result: &RunResult) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// No observation.
impl Observer for () {}

/// An observer lent by reference (e.g. `&mut dyn Observer` inside a tuple).
impl<O: Observer + ?Sized> Observer for &mut O {
    fn on_start(&mut self, s: &RunStart<'_>) -> Result<(), ObserverError> {
        (**self).on_start(s)
    }
    fn on_iteration(&mut self, v: &IterationView<'_>) -> Result<(), ObserverError> {
        (**self).on_iteration(v)
    }
    fn on_finish(&mut self, r: &RunResult) -> Result<(), ObserverError> {
        (**self).on_finish(r)
    }
}

/// Both observers, first then second.
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn on_start(&mut self, s: &RunStart<'_>) -> Result<(), ObserverError> {
        self.0.on_start(s)?;
        self.1.on_start(s)
    }
    fn on_iteration(&mut self, v: &IterationView<'_>) -> Result<(), ObserverError> {
        self.0.on_iteration(v)?;
        self.1.on_iteration(v)
    }
    fn on_finish(&mut self, r: &RunResult) -> Result<(), ObserverError> {
        self.0.on_finish(r)?;
        self.1.on_finish(r)
    }
}

/// Any number of observers, in order.
impl Observer for Vec<Box<dyn Observer>> {
    fn on_start(&mut self, s: &RunStart<'_>) -> Result<(), ObserverError> {
        self.iter_mut().try_for_each(|o| o.on_start(s))
    }
    fn on_iteration(&mut self, v: &IterationView<'_>) -> Result<(), ObserverError> {
        self.iter_mut().try_for_each(|o| o.on_iteration(v))
    }
    fn on_finish(&mut self, r: &RunResult) -> Result<(), ObserverError> {
        self.iter_mut().try_for_each(|o| o.on_finish(r))
    }
}
