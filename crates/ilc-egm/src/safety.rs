//! Limits a command must respect before anything moves, and that the trial keeps.

use ilc_core::PlantError;
use serde::{Deserialize, Serialize};

/// Limits of one commanded axis (a joint or a tool coordinate), SI units (m or rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisLimits {
    /// Lowest position.
    pub min: f64,
    /// Highest position.
    pub max: f64,
    /// Largest |speed|, per s.
    pub speed: f64,
    /// Largest |acceleration|, per s².
    pub accel: f64,
}

/// What a command may do: per-axis limits (in the order of the played channels), how far the
/// robot may stand from the first commanded sample (no jump at the start), and how far the
/// feedback may lag the command during the trial before it is stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// One entry per played channel.
    pub axes: Vec<AxisLimits>,
    /// Largest |feedback − first command| at the start, SI units.
    pub start_tolerance: f64,
    /// Largest |feedback − command| during the trial, SI units.
    pub max_tracking_error: f64,
}

impl Limits {
    /// Checks the played motion (one column per axis, sample time `ts` s) starting from the
    /// robot at rest at `rest`: positions, speeds (first differences, the first one from the
    /// rest position) and accelerations (second differences). Refusals name the sample, the
    /// axis and the limit.
    pub fn check(&self, names: &[String], columns: &[&[f64]], rest: &[f64], ts: f64) -> Result<(), PlantError> {
        if self.axes.len() != columns.len() || rest.len() != columns.len() {
            return Err(PlantError::Failed(format!(
                "limits give {} axes, the command plays {} ({})",
                self.axes.len(),
                columns.len(),
                names.join(", ")
            )));
        }
        let refuse = |sample: usize, reason: String| Err(PlantError::Refused { sample, reason });
        for (((lim, col), name), &r) in self.axes.iter().zip(columns).zip(names).zip(rest) {
            for (i, &p) in col.iter().enumerate() {
                if !p.is_finite() {
                    return refuse(i, format!("{name} is {p}"));
                }
                if !(lim.min..=lim.max).contains(&p) {
                    return refuse(i, format!("{name} = {p:.6} outside [{}, {}]", lim.min, lim.max));
                }
                let v = (p - if i == 0 { r } else { col[i - 1] }) / ts;
                if v.abs() > lim.speed {
                    let from = if i == 0 { " from the rest position" } else { "" };
                    return refuse(i, format!("{name} speed {v:.6}/s{from} exceeds {}/s", lim.speed));
                }
                if i >= 2 {
                    let a = (p - 2.0 * col[i - 1] + col[i - 2]) / (ts * ts);
                    if a.abs() > lim.accel {
                        return refuse(i, format!("{name} acceleration {a:.6}/s² exceeds {}/s²", lim.accel));
                    }
                }
            }
        }
        Ok(())
    }

    /// The limits themselves are sound: finite, ordered, positive.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.start_tolerance.is_finite() && self.start_tolerance > 0.0) {
            return Err(format!("start_tolerance must be positive, is {}", self.start_tolerance));
        }
        if !(self.max_tracking_error.is_finite() && self.max_tracking_error > 0.0) {
            return Err(format!(
                "max_tracking_error must be positive, is {}",
                self.max_tracking_error
            ));
        }
        for (i, a) in self.axes.iter().enumerate() {
            let ok = a.min.is_finite() && a.max.is_finite() && a.min < a.max && a.speed > 0.0 && a.accel > 0.0;
            if !ok || !a.speed.is_finite() || !a.accel.is_finite() {
                return Err(format!(
                    "axes[{i}]: need min < max and positive finite speed and accel, got {a:?}"
                ));
            }
        }
        Ok(())
    }
}
