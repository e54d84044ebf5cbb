//! Which measured channels feed the estimate of each tool axis.

use ilc_core::{EstimateError, SignalError, Signals};
use serde::{Deserialize, Serialize};

/// One tool axis: the estimate's channel and the two measurements it fuses.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisChannels {
    /// Output channel, e.g. `x` (m).
    pub output: String,
    /// Kinematic position estimate `yc`, e.g. `yc_x` (m).
    pub position: String,
    /// Tool acceleration, e.g. `acc_x` (m/s²).
    pub acceleration: String,
}

impl AxisChannels {
    /// `output` from `position` and `acceleration`.
    pub fn new(output: &str, position: &str, acceleration: &str) -> Self {
        Self {
            output: output.into(),
            position: position.into(),
            acceleration: acceleration.into(),
        }
    }

    /// The X and Y axes with the Gantry-Tau's channel names (`yc_x`, `acc_x`, …).
    pub fn xy() -> Vec<Self> {
        vec![Self::new("x", "yc_x", "acc_x"), Self::new("y", "yc_y", "acc_y")]
    }
}

/// Copies a measured channel, filling NaN gaps by linear interpolation between the nearest
/// valid samples (held constant before the first and after the last). Errors if every sample
/// is NaN.
pub fn filled(measured: &Signals, name: &str) -> Result<Vec<f64>, EstimateError> {
    let src = measured.get(name)?;
    if src.iter().all(|v| v.is_finite()) {
        return Ok(src.to_vec());
    }
    let valid: Vec<usize> = (0..src.len()).filter(|&i| src[i].is_finite()).collect();
    if valid.is_empty() {
        return Err(EstimateError::Signal(SignalError::NonFinite {
            channel: name.into(),
            sample: 0,
            value: src[0],
        }));
    };
    let mut out = src.to_vec();
    ilc_core::fill_gaps(&mut out, &valid);
    Ok(out)
}
