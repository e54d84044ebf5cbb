//! The task an ILC run solves: what to track, where to inject, how to judge it.

use crate::{InjectionPoint, SignalError, Signals};
use serde::{Deserialize, Serialize};

/// One ILC task. The plant actually run and any design model are separate objects.
///
/// Symbols follow the paper: `r` the tool reference sent to the plant, `u_k` the ILC input at
/// iteration k, `ẑ_k` the estimate of the controlled variable, `ε_k = target − ẑ_k` (eq. 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Problem {
    /// `r(t)`: the reference the plant executes every trial (for the robots, the tool path).
    pub reference: Signals,
    /// Where `u` enters.
    pub injection: InjectionPoint,
    /// What the estimate should follow: `ε_k = target − ẑ_k`. Case 1: the motor references
    /// `rm = η·IK(r)`; cases 2–3: the tool reference `r`. `u` has this layout.
    pub target: Signals,
    /// Tool reference for eq. 18, compared with the plant's truth channels of the same names.
    pub tool_reference: Option<Signals>,
    /// Motor references for eq. 17, compared with measured channels of the same names.
    pub motor_reference: Option<Signals>,
}

impl Problem {
    /// A problem whose target is the reference itself (the estimate tracks `r`).
    pub fn tracking(reference: Signals, injection: InjectionPoint) -> Self {
        Self {
            target: reference.clone(),
            reference,
            injection,
            tool_reference: None,
            motor_reference: None,
        }
    }

    /// Checks that every signal is finite and shares the reference's timing.
    pub fn validate(&self) -> Result<(), SignalError> {
        self.reference.check_finite()?;
        self.target.check_finite()?;
        self.reference.check_same_timing(&self.target)?;
        for s in [&self.tool_reference, &self.motor_reference].into_iter().flatten() {
            s.check_finite()?;
            self.reference.check_same_timing(s)?;
        }
        Ok(())
    }
}
