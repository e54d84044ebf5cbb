//! What goes into one trial and what comes out of it.

use crate::{PlantError, Signals};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Where the ILC input `u` is added to the commanded motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InjectionPoint {
    /// Added to the motor angle references `rm` (paper case 1): `u` has one channel per motor.
    MotorReference,
    /// Added to the tool position reference `r` (paper cases 2–3): `u` has one channel per axis.
    ToolReference,
}

impl std::fmt::Display for InjectionPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            InjectionPoint::MotorReference => "motor reference",
            InjectionPoint::ToolReference => "tool reference",
        })
    }
}

/// Everything a plant needs to execute trial `iteration`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialCommand {
    /// Iteration index k (0 = the first trial, without learned input). Simulated plants derive
    /// their trial noise from `(seed, iteration)`, so a resumed run repeats it exactly.
    pub iteration: usize,
    /// The tool position reference `r(t)` of the task, the same every trial.
    pub reference: Signals,
    /// The ILC input `u_k(t)`, added at [`TrialCommand::injection`].
    pub input: Signals,
    /// Where `input` is added.
    pub injection: InjectionPoint,
}

impl TrialCommand {
    /// Checks what every plant needs of a command: reference and input on the same timing,
    /// finite, sampled every `sample_time_s` (the plant's rate).
    pub fn check_for(&self, sample_time_s: f64) -> Result<(), PlantError> {
        self.reference.check_same_timing(&self.input)?;
        self.reference.check_finite()?;
        self.input.check_finite()?;
        let ts = sample_time_s;
        if (self.reference.sample_time_s() - ts).abs() > 1e-9 * ts {
            return Err(PlantError::Failed(format!(
                "the robot samples every {ts} s, the command every {} s",
                self.reference.sample_time_s()
            )));
        }
        Ok(())
    }

    /// Where the robot rests before the trial, in `channels`: sample 0 of the reference at the
    /// injection point without the input (the tool reference `r`, or the motor references `rm`).
    /// An input at sample 0 acts through the loops; it does not move the robot beforehand.
    pub fn rest(&self, motor_reference: Option<&Signals>, channels: &[String]) -> Result<Vec<f64>, PlantError> {
        let from = match self.injection {
            InjectionPoint::ToolReference => &self.reference,
            InjectionPoint::MotorReference => motor_reference
                .ok_or_else(|| PlantError::Failed("motor-reference injection needs the motor references rm".into()))?,
        };
        Ok(channels
            .iter()
            .map(|n| from.get(n).map(|c| c[0]))
            .collect::<Result<_, _>>()?)
    }

    /// What the robot's controller follows: `r + u` at the tool reference, `rm + u` at the
    /// motor reference (`motor_reference` being the motor references `rm` of the task).
    /// Input channels are matched by name.
    pub fn play(&self, motor_reference: Option<&Signals>) -> Result<Signals, PlantError> {
        let mut play = match self.injection {
            InjectionPoint::ToolReference => self.reference.clone(),
            InjectionPoint::MotorReference => motor_reference
                .ok_or_else(|| PlantError::Failed("motor-reference injection needs the motor references rm".into()))?
                .clone(),
        };
        self.reference.check_same_timing(&play)?;
        for c in self.input.channels() {
            let dst = play.get_mut(&c.name)?;
            dst.iter_mut().zip(&c.values).for_each(|(d, u)| *d += u);
        }
        Ok(play)
    }
}

/// The [`TrialData::diagnostics`] key under which a plant reports how many samples of the input
/// it did not apply as commanded (positions or speeds: a controller that held a late reply).
/// Identification repeats such trials.
pub const DISTURBED_SAMPLES: &str = "input_disturbed_samples";

/// What one trial produced: the measurements, and for a simulation only, the ground truth.
///
/// The two are separate fields so that the engine hands estimators [`TrialData::measured`]
/// alone: an estimator cannot read the truth by accident.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialData {
    /// Measured channels (motor angles, accelerations, gauges…); NaN marks a missing sample.
    pub measured: Signals,
    /// Ground truth (true tool position, cart positions…), when the plant is a simulation.
    pub truth: Option<Signals>,
    /// What the plant says about how the trial went, beyond the samples (a hardware link's lost
    /// packets and cycle jitter, say): name → value, units in the name. The engine copies it into
    /// the iteration's record and so into `report.json`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub diagnostics: BTreeMap<String, f64>,
    /// The ILC input (the channels of [`TrialCommand::input`], same units) as the plant actually
    /// applied it, when it knows and it can differ from the command: a controller that met no
    /// reply in time holds its previous reference for a cycle, and says so in its feedback.
    /// `None`: applied as commanded. Identification fits against this, not the command.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub applied_input: Option<Signals>,
}

impl TrialData {
    /// Measurements and, for a simulation, the truth; no diagnostics.
    pub fn new(measured: Signals, truth: Option<Signals>) -> Self {
        Self {
            measured,
            truth,
            diagnostics: BTreeMap::new(),
            applied_input: None,
        }
    }
}
