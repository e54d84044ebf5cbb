//! The `Plant` trait: anything that can execute one trial.

use crate::{InjectionPoint, SignalError, TrialCommand, TrialData};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Name and unit of one channel a plant produces.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChannelSpec {
    /// Channel name.
    pub name: String,
    /// Unit of its samples.
    pub unit: String,
}

impl ChannelSpec {
    /// A channel description.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
        }
    }

    /// Channel descriptions from `(name, unit)` pairs.
    pub fn list(pairs: &[(&str, &str)]) -> Vec<Self> {
        pairs.iter().map(|(n, u)| Self::new(*n, *u)).collect()
    }
}

/// What a plant is and what it accepts and produces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantInfo {
    /// Short identifier, e.g. `gantry-tau`.
    pub name: String,
    /// Sample time of commands and measurements, s.
    pub sample_time_s: f64,
    /// The injection points this plant accepts.
    pub injection_points: Vec<InjectionPoint>,
    /// Channels of [`TrialData::measured`].
    pub measured: Vec<ChannelSpec>,
    /// Channels of [`TrialData::truth`] (empty for real hardware).
    pub truth: Vec<ChannelSpec>,
}

/// Why a trial could not be run or completed.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum PlantError {
    /// The command itself is malformed (wrong channels, lengths, sample time, NaN).
    #[error("bad command: {0}")]
    Signal(#[from] SignalError),
    /// The plant does not accept input at this injection point.
    #[error("this plant does not accept ILC input at the {0}")]
    UnsupportedInjection(InjectionPoint),
    /// A safety check refused the command before anything moved.
    #[error("command refused at sample {sample}: {reason}")]
    Refused {
        /// First offending sample.
        sample: usize,
        /// What was violated (names the limit, link pair, axis…).
        reason: String,
    },
    /// The trial started but was stopped (lost connection, fault, divergence of a simulation).
    #[error("trial aborted at sample {sample}: {reason}")]
    Aborted {
        /// Sample at which it stopped.
        sample: usize,
        /// Why.
        reason: String,
    },
    /// The trial runs outside this process ([`crate::file_plant::FilePlant`]): its command was
    /// written to `command` and the plant waits for the lab's log.
    #[error("trial {iteration} awaits its log: play {} and log the trial", command.display())]
    AwaitingLog {
        /// The trial.
        iteration: usize,
        /// The command file written.
        command: std::path::PathBuf,
    },
    /// Anything else, said in words.
    #[error("{0}")]
    Failed(String),
}

/// Anything that can execute one trial: a simulation, recorded data, or real hardware.
///
/// # Implementation
/// - `run_trial` executes the whole trial and returns measurements with the command's sample
///   time and length.
/// - A simulation must be reproducible: its noise for trial k depends only on its seed and
///   `cmd.iteration` (see [`crate::trial_seed`]), so re-running trial k gives the same bits and
///   a run resumed from a checkpoint equals an uninterrupted one.
/// - Refuse unsafe commands with [`PlantError::Refused`] before moving anything.
pub trait Plant {
    /// What the plant accepts and produces.
    fn describe(&self) -> PlantInfo;
    /// Executes one trial.
    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError>;
}

// A boxed plant is a plant: robot plugins hand out `Box<dyn Plant>` and the engine and the
// simulated controllers take any `P: Plant`.
impl<P: Plant + ?Sized> Plant for Box<P> {
    fn describe(&self) -> PlantInfo {
        (**self).describe()
    }
    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        (**self).run_trial(cmd)
    }
}

/// A simulated plant that can also be played one sample at a time, its reference arriving live
/// (what a simulated controller behind a network link needs: `ilc_egm`'s simulated EGM
/// controller).
///
/// # Implementation
/// Stepping through a whole trial must give the samples [`Plant::run_trial`] gives for the same
/// played reference and iteration: the same model, the same noise. A sample may only depend on
/// the played samples up to its own.
pub trait StreamingPlant: Plant {
    /// Channels of one played sample at `injection` (e.g. tool `x, y, z` in m, or the motor
    /// references in rad), in the order [`StreamingPlant::step`] takes them.
    fn play_channels(&self, injection: InjectionPoint) -> Result<Vec<ChannelSpec>, PlantError>;
    /// Starts trial `iteration` of at most `samples` samples with the robot at rest where
    /// `start` (one sample of the play channels) puts it.
    fn begin(
        &mut self,
        iteration: usize,
        injection: InjectionPoint,
        start: &[f64],
        samples: usize,
    ) -> Result<(), PlantError>;
    /// Plays the next sample of the reference and returns that sample's measurements, in the
    /// order of [`PlantInfo::measured`].
    fn step(&mut self, play: &[f64]) -> Result<Vec<f64>, PlantError>;
    /// Ends the trial and returns what was played of it (measurements and truth), as
    /// [`Plant::run_trial`] would have for those samples.
    fn finish(&mut self) -> Result<TrialData, PlantError>;
}

impl<P: StreamingPlant + ?Sized> StreamingPlant for Box<P> {
    fn play_channels(&self, injection: InjectionPoint) -> Result<Vec<ChannelSpec>, PlantError> {
        (**self).play_channels(injection)
    }
    fn begin(
        &mut self,
        iteration: usize,
        injection: InjectionPoint,
        start: &[f64],
        samples: usize,
    ) -> Result<(), PlantError> {
        (**self).begin(iteration, injection, start, samples)
    }
    fn step(&mut self, play: &[f64]) -> Result<Vec<f64>, PlantError> {
        (**self).step(play)
    }
    fn finish(&mut self) -> Result<TrialData, PlantError> {
        (**self).finish()
    }
}

/// The RNG seed of trial `iteration` of a run seeded with `seed` (SplitMix64 mixing, so nearby
/// seeds and iterations give unrelated streams).
pub fn trial_seed(seed: u64, iteration: usize) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    mix(seed ^ mix(iteration as u64 ^ 0xA5A5_5A5A_C3C3_3C3C))
}

impl From<crate::KinematicsError> for PlantError {
    /// A kinematic map that fails inside a plant (a plugin's own simulation, say).
    fn from(e: crate::KinematicsError) -> Self {
        PlantError::Failed(format!("kinematics: {e}"))
    }
}

impl From<ilc_dsp::DspError> for PlantError {
    /// A filter a plant uses cannot be built or applied.
    fn from(e: ilc_dsp::DspError) -> Self {
        PlantError::Failed(format!("signal processing: {e}"))
    }
}
