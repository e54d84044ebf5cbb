//! The `Estimator` trait and the estimator that reads a measured channel as it is.

use crate::{SignalError, Signals, TrialCommand};
use thiserror::Error;

/// Why an estimate could not be formed.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EstimateError {
    /// A required channel is missing, or data is malformed.
    #[error("{0}")]
    Signal(#[from] SignalError),
    /// Anything else, said in words.
    #[error("{0}")]
    Failed(String),
}

/// The estimate `ẑ_k` of the controlled variable from one trial (paper eq. 2:
/// `ẑ = Fr r + Fu u + Fy y`). ILC runs offline between trials, so an estimator may be non-causal.
///
/// # Implementation
/// Return channels named like the run's target (the engine forms `ε = target − ẑ` by name) and
/// never NaN: fill or interpolate missing measurements, or return an error.
pub trait Estimator {
    /// Short name for reports, e.g. `complementary`.
    fn name(&self) -> String;
    /// `ẑ_k` from the command (r, u_k) and the measurements y_k of trial k.
    fn estimate(&mut self, cmd: &TrialCommand, measured: &Signals) -> Result<Signals, EstimateError>;
}

/// `ẑ = y`: takes measured channels as the estimate, renamed (paper case 1: `ẑ = θm`; case 3:
/// `ẑ = z` from the length gauges). A NaN sample (an invalid reading) is an error, never passed on.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredChannels {
    /// `(output name, measured channel name)` pairs.
    pub map: Vec<(String, String)>,
}

impl MeasuredChannels {
    /// Each pair maps an output channel to the measured channel it copies.
    pub fn new<A: Into<String>, B: Into<String>>(pairs: impl IntoIterator<Item = (A, B)>) -> Self {
        Self {
            map: pairs.into_iter().map(|(a, b)| (a.into(), b.into())).collect(),
        }
    }

    /// Copies the named channels under their own names.
    pub fn same_names<S: Into<String> + Clone>(names: impl IntoIterator<Item = S>) -> Self {
        Self::new(names.into_iter().map(|n| (n.clone(), n)))
    }
}

impl Estimator for MeasuredChannels {
    fn name(&self) -> String {
        "measured".into()
    }

    fn estimate(&mut self, _cmd: &TrialCommand, measured: &Signals) -> Result<Signals, EstimateError> {
        let mut channels = Vec::with_capacity(self.map.len());
        for (out, src) in &self.map {
            let mut c = measured.channel(src)?.clone();
            c.name = out.clone();
            channels.push(c);
        }
        let z = Signals::new(measured.sample_time_s(), channels)?;
        z.check_finite()?;
        Ok(z)
    }
}
