//! What defines one experiment: what is controlled, the learning law, the identification and
//! design plans, the engine settings, the seed.

use ilc_dsp::TransferOperator;
use ilc_learn::NormOptimalWeights;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What the ILC controls: the paper's three cases as one type, so an estimator can only come
/// with the case that uses one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum Controlled {
    /// The motor angles (paper case 1): `ε = rm − θm`, input at the motor references.
    MotorAngles,
    /// The tool position as estimated from the robot's sensors (paper case 2): `ε = r − ẑ`,
    /// input at the tool reference.
    Estimate {
        /// The estimator of ẑ.
        estimator: EstimatorChoice,
    },
    /// The tool position as measured by a tool sensor (paper case 3: length gauges; a camera):
    /// `ε = r − z`, input at the tool reference.
    ToolMeasurement,
}

impl Controlled {
    /// The paper's case this is: `case1`, `case2`, `case3`.
    pub fn case(&self) -> &'static str {
        match self {
            Self::MotorAngles => "case1",
            Self::Estimate { .. } => "case2",
            Self::ToolMeasurement => "case3",
        }
    }

    /// Where the ILC input enters.
    pub fn injection(&self) -> ilc_core::InjectionPoint {
        match self {
            Self::MotorAngles => ilc_core::InjectionPoint::MotorReference,
            _ => ilc_core::InjectionPoint::ToolReference,
        }
    }
}

/// An estimator of the tool position from the robot's sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "name", deny_unknown_fields)]
pub enum EstimatorChoice {
    /// The paper's complementary filter (eq. 10) of the rigid estimate and the accelerometer.
    Complementary {
        /// Crossover, Hz; `None`: tuned for the smallest max error on a simulated trial of a
        /// separate robot (seed + 1000), as the paper did (needs a simulation with truth).
        cutoff_hz: Option<f64>,
    },
    /// Kalman filter + RTS smoother of the rigid estimate and the accelerometer, with each
    /// axis's dominant structural mode.
    Rts,
    /// Extended Kalman smoother: the motor angles through the nominal kinematics, the
    /// accelerometer, the structural modes.
    Eks,
}

impl EstimatorChoice {
    /// The name experiment files use.
    pub fn key(&self) -> &'static str {
        match self {
            Self::Complementary { .. } => "complementary",
            Self::Rts => "rts",
            Self::Eks => "eks",
        }
    }
}

/// The learning law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum LawChoice {
    /// The paper's `Q(u + γ q^δ ε)` (eq. 21); δ = the identified delay when `delta` is `None`.
    PType {
        /// γ.
        gamma: f64,
        /// δ, samples.
        delta: Option<i64>,
        /// Q cutoff, Hz; `None`: the highest candidate that passes eq. 8.
        q_cutoff_hz: Option<f64>,
    },
    /// `Q(u + γ T̂⁻¹ ε)` with the stable inverse of the identified model per channel.
    ModelInverse {
        /// γ.
        gamma: f64,
        /// Q cutoff, Hz; `None`: the highest candidate that passes eq. 8.
        q_cutoff_hz: Option<f64>,
    },
    /// Gradient ILC `Q(u + γ T̂ᵀ ε)` through the adjoint of the identified model per channel.
    Gradient {
        /// γ, the step (> 0; monotone on the model with Q = 1 when `γ < 2/‖T̂‖²`).
        gamma: f64,
        /// Q cutoff, Hz; `None`: the highest candidate that passes eq. 8.
        q_cutoff_hz: Option<f64>,
    },
    /// Norm-optimal ILC on the identified model per channel, solved by Riccati in O(N).
    NormOptimal {
        /// Cost weights (error weight 1 means metres² or rad²).
        weights: NormOptimalWeights,
    },
    /// Norm-optimal ILC with limits on `u` inside the optimisation (a sparse QP per trial,
    /// [`ilc_learn::ConstrainedNormOptimal`]); the engine then refuses, never clamps, a violation.
    ConstrainedNormOptimal {
        /// Cost weights, as for norm-optimal.
        weights: NormOptimalWeights,
        /// Largest `|u|` (unit of `u`).
        max_abs: Option<f64>,
        /// Largest `|u[t] − u[t−1]|` per sample (unit of `u`), `u[−1] = 0`.
        max_step: Option<f64>,
    },
}

impl LawChoice {
    /// The input limits the law optimises under (none but for the constrained law).
    pub fn input_limits(&self) -> Option<ilc_core::InputLimits> {
        match *self {
            Self::ConstrainedNormOptimal { max_abs, max_step, .. } => Some(ilc_core::InputLimits {
                max_abs,
                max_step,
                action: ilc_core::LimitAction::Refuse,
            }),
            _ => None,
        }
    }
}

/// The PRBS identification at the home point: per learning channel one trial pair for the
/// design model and one independent pair (other PRBS seed, other noise) for validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentPlan {
    /// Samples per trial.
    pub samples: usize,
    /// Samples of rest before the excitation starts.
    pub lead_in: usize,
    /// PRBS amplitude, in the unit of the injection point (rad of motor, m of tool).
    pub amplitude: f64,
    /// PRBS register length, bits (period 2^bits − 1).
    pub prbs_bits: u32,
    /// Samples each PRBS bit is held.
    pub prbs_hold: usize,
    /// Candidate model orders `(na, nb)`, chosen by the fit on the independent trial.
    pub orders: Vec<(usize, usize)>,
    /// Largest delay searched, samples.
    pub max_delay: usize,
    /// PRBS seeds of the design and the validation trials.
    pub seeds: [u64; 2],
}

impl IdentPlan {
    /// A plan with PRBS amplitude `amplitude` (unit of the injection point) and the usual rest:
    /// 2000 samples after 50 of rest, a 10-bit PRBS held 2 samples, orders 1–4, delays up to 12,
    /// seeds 3 and 77.
    pub fn with_amplitude(amplitude: f64) -> Self {
        Self {
            samples: 2000,
            lead_in: 50,
            amplitude,
            prbs_bits: 10,
            prbs_hold: 2,
            orders: (1..=4).map(|k| (k, k)).collect(),
            max_delay: 12,
            seeds: [3, 77],
        }
    }
}

/// The design of Q and L and its eq. 8 check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignPlan {
    /// Q cutoff candidates, Hz, tried from the first on when the law fixes none (those at or
    /// above Nyquist are skipped).
    pub q_cutoffs_hz: Vec<f64>,
    /// eq. 8 must stay below this on the independent data (the paper's eq. 22: 0.95).
    pub threshold: f64,
    /// Points of the frequency grid, 0 to Nyquist.
    pub grid_points: usize,
    /// Coherence from which the measured response replaces the validation model in eq. 8.
    pub min_coherence: f64,
}

impl Default for DesignPlan {
    /// The paper learns up to ≈ 30 Hz; eq. 22's 0.95; 1000 frequencies; coherence 0.5.
    fn default() -> Self {
        Self {
            q_cutoffs_hz: vec![30.0, 25.0, 20.0, 15.0, 12.0, 10.0, 8.0, 6.0, 4.0, 2.0],
            threshold: 0.95,
            grid_points: 1000,
            min_coherence: 0.5,
        }
    }
}

/// The engine's settings an experiment sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineSettings {
    /// Iterations after trial 0 (the paper: 10).
    pub iterations: usize,
    /// Stop when the error exceeds this factor times the best so far (2; more where the error
    /// at convergence fluctuates, as on a noisy estimate or a link with hiccups).
    pub divergence_factor: f64,
    /// Stop when every channel's RMS error is at most this (unit of the target).
    pub tolerance_rms: Option<f64>,
}

impl Default for EngineSettings {
    fn default() -> Self {
        Self {
            iterations: 10,
            divergence_factor: 2.0,
            tolerance_rms: None,
        }
    }
}

/// Everything that defines one experiment on a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentSpec {
    /// What is controlled (the case, and its estimator).
    pub controlled: Controlled,
    /// The learning law.
    pub law: LawChoice,
    /// The identification; `None`: the robot's defaults at the injection point.
    pub identification: Option<IdentPlan>,
    /// Design plan and eq. 8 threshold.
    pub design: DesignPlan,
    /// Engine settings.
    pub engine: EngineSettings,
    /// Seed of the robot's noise (trial k uses `trial_seed(seed, k)`).
    pub seed: u64,
    /// A name for reports (`case2`, `case2-rts`, …).
    pub label: String,
    /// The design model of every learning channel, given instead of identified (the file
    /// workflow runs no identification trials).
    pub model: Option<TransferOperator>,
    /// The reference path file, if not the robot's default (for reports; the path itself is
    /// part of the run's identity through its samples).
    pub path: Option<PathBuf>,
}

impl ExperimentSpec {
    /// An experiment with the paper's law shape: L = γ T̂⁻¹ with γ = 0.9, Q the highest cutoff
    /// that passes eq. 8, 10 iterations, labelled by its case.
    pub fn new(controlled: Controlled, seed: u64) -> Self {
        Self {
            controlled,
            law: LawChoice::ModelInverse {
                gamma: 0.9,
                q_cutoff_hz: None,
            },
            identification: None,
            design: DesignPlan::default(),
            engine: EngineSettings::default(),
            seed,
            label: controlled.case().into(),
            model: None,
            path: None,
        }
    }
}

/// How a run treats its folder and its design check (the two meanings `--force` once had),
/// and where it came from (shown on its page).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// Continue from the checkpoint in the folder (it must be the same run).
    pub resume: bool,
    /// Run a design that fails eq. 8 (a deliberate experiment with an unstable law).
    pub allow_failing_design: bool,
    /// The command that starts this run afresh, for its page (None: a program's own call).
    pub command: Option<String>,
    /// The files the run read, as (path, text), for its page: the experiment file, a robot
    /// configuration.
    pub files: Vec<(String, String)>,
    /// Identification trials rest at the path's first point and last as long as the path, like
    /// the learning trials: for a controller that runs every session from one start for one
    /// length (the shipped RAPID module). Otherwise they rest at the robot's home point.
    pub identify_on_path: bool,
}
